//! The certified envelope (src/study/roa/envelope.rs): its bound on V2_dot
//! holds at sampled states with the real allocator, a certificate checks and
//! its edits are refused, shards join into the certificate an unsharded run
//! writes, states of the shipped envelope converge when flown, and a coarse
//! search never certifies more than a fine one.

use std::sync::OnceLock;

use proptest::prelude::*;
use quadstep::params::Scenario;
use quadstep::study::roa::campaign::pilot_lead;
use quadstep::study::roa::envelope::{
    Envelope, EnvelopeCertificate, EnvelopeProblem, EnvelopeShard, MAX_Z_LEAD, Z_LEAD, certify_envelope,
    certify_envelope_shard, check_envelope, check_envelope_part, largest_envelope, merge_envelope,
};
use quadstep::study::roa::interval::Interval;
use quadstep::study::roa::v2::saturated::AllocatorModel;
use quadstep::study::roa::{AnyCertificate, RoaProblem, SearchSettings};
use quadstep::study::shard::Shard;

fn problem() -> RoaProblem {
    RoaProblem::of(&Scenario::paper(), None).unwrap()
}

fn alloc() -> AllocatorModel {
    AllocatorModel::of(&Scenario::paper())
}

/// An envelope just past c*_free (its proof needs decreasing leaves), with a budget that closes it.
const SMALL: Envelope = Envelope { attitude_deg: 2.0, rate: 0.06 };
const BUDGET: usize = 200_000;

fn small() -> &'static EnvelopeCertificate {
    static C: OnceLock<EnvelopeCertificate> = OnceLock::new();
    C.get_or_init(|| certify_envelope(&problem(), &alloc(), &SMALL, BUDGET, Z_LEAD).unwrap().0)
}

#[test]
fn an_envelope_certificate_checks_and_its_edits_are_refused() {
    let c = small();
    let r = check_envelope(c).unwrap();
    assert!(r.claims.decreasing > 0, "the proof needs saturated leaves: {:?}", r.claims);
    assert!(r.containment_leaves[0] > 0);
    let refused = |e: EnvelopeCertificate, what: &str| {
        assert!(check_envelope(&e).is_err(), "an edited certificate ({what}) was accepted");
    };
    refused(
        EnvelopeCertificate { envelope: Envelope { attitude_deg: 4.0, rate: SMALL.rate }, ..c.clone() },
        "a larger attitude",
    );
    refused(
        EnvelopeCertificate { envelope: Envelope { attitude_deg: SMALL.attitude_deg, rate: 0.2 }, ..c.clone() },
        "a larger rate",
    );
    refused(EnvelopeCertificate { level: c.level * 2.0, ..c.clone() }, "a higher level");
    let mut other = c.clone();
    other.problem.k6 = 8.0;
    refused(other, "other gains");
    let mut short = c.clone();
    short.tree.truncate(short.tree.len() / 2);
    refused(short, "a truncated partition");
    let mut coarse = c.clone();
    coarse.tree = "0".into();
    refused(coarse, "one leaf for the whole level set");
    let mut cont = c.clone();
    cont.containment = "0".into();
    refused(cont, "one leaf for the whole envelope");
    // The split rule is the certificate's: the same bits read with another lead are another partition.
    assert_eq!(c.z_lead, Z_LEAD);
    refused(EnvelopeCertificate { z_lead: 0, ..c.clone() }, "the tree read with another split rule");
    let e = check_envelope(&EnvelopeCertificate { z_lead: MAX_Z_LEAD + 1, ..c.clone() }).unwrap_err().to_string();
    assert!(e.contains("z_lead") && e.contains(&MAX_Z_LEAD.to_string()), "{e}");
    // The file round-trips and reads as a certificate of its kind.
    let text = serde_json::to_string(c).unwrap();
    let any = AnyCertificate::from_json(&text).unwrap();
    assert!(any.check().unwrap().claim.contains("converges"));
}

#[test]
fn shards_join_into_the_certificate_of_one_run() {
    let p = problem();
    let a = alloc();
    let shards: Vec<_> = (0..3)
        .map(|i| certify_envelope_shard(&p, &a, &SMALL, Shard { index: i, count: 3 }, BUDGET, Z_LEAD).unwrap().0)
        .collect();
    let (joined, _) = merge_envelope(&shards).unwrap();
    assert_eq!(&joined, small());
    let err = |s: &[EnvelopeShard]| merge_envelope(s).unwrap_err().to_string();
    assert!(err(&shards[..2]).contains("missing"));
    let twice = [shards[0].clone(), shards[1].clone(), shards[2].clone(), shards[1].clone()];
    assert!(err(&twice).contains("twice"));
    let mut other = shards[2].clone();
    other.envelope.rate = 0.05;
    assert!(err(&[shards[0].clone(), shards[1].clone(), other]).contains("another certification"));
    // Stated values out of range are refused by name before any partition is built:
    // a NaN level would otherwise be searched for a containment first.
    let mut lead = shards.clone();
    lead.iter_mut().for_each(|s| s.z_lead = MAX_Z_LEAD + 1);
    assert!(err(&lead).contains(&format!("z_lead {} is not allowed", MAX_Z_LEAD + 1)), "{}", err(&lead));
    let mut level = shards.clone();
    level.iter_mut().for_each(|s| s.level = f64::NAN);
    assert!(err(&level).contains("level NaN is not allowed"), "{}", err(&level));
    let mut forged = shards.clone();
    forged[1].subtrees[0].tree = "0".into();
    assert!(merge_envelope(&forged).is_err(), "a forged subtree was joined");
    // A shard file is not a certificate.
    let text = serde_json::to_string(&shards[0]).unwrap();
    assert!(AnyCertificate::from_json(&text).unwrap_err().to_string().contains("merge"));
}

#[test]
fn a_coarse_search_never_certifies_a_larger_envelope_than_a_fine_one() {
    let shape = Envelope { attitude_deg: 10.0, rate: 0.3 };
    let run = |boxes| {
        largest_envelope(&problem(), &alloc(), &shape, 1.0, &SearchSettings { rel_gap: 0.02, max_boxes: boxes })
            .unwrap()
    };
    let (coarse, fine) = (run(20_000), run(80_000));
    assert!(coarse.certificate.level <= fine.certificate.level);
    assert!(coarse.scale <= fine.scale);
    check_envelope(&fine.certificate).unwrap();
}

/// The shipped certificate states the paper scenario's problem, and its
/// proof holds on one shard of its level set's subtrees (every other part of
/// the check in full). The whole check of E1's certificate re-proves
/// millions of boxes; `quadstep report roa` runs and times it, and
/// `quadstep roa --check reports/roa/envelope.json` re-runs it.
#[test]
fn the_shipped_envelope_checks_against_the_paper_scenario() {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/reports/roa/envelope.json");
    let text = std::fs::read_to_string(path).unwrap();
    let c = AnyCertificate::from_json(&text).unwrap();
    assert!(c.differences_from(&Scenario::paper(), None, 1.0).unwrap().is_empty());
    let part = check_envelope_part(shipped(), Shard { index: 0, count: 16 }).unwrap();
    assert!(part.claims.decreasing > 0, "{:?}", part.claims);
}

/// The shipped certificate of the tuned gains states the problem of
/// reports/tuning/corrected-20ms.toml (not the paper's), and its proof
/// holds on one shard of its level set's subtrees (every other check in full).
#[test]
fn the_shipped_tuned_envelope_checks_against_the_tuned_scenario() {
    let root = env!("CARGO_MANIFEST_DIR");
    let text = std::fs::read_to_string(format!("{root}/reports/roa/envelope-tuned.json")).unwrap();
    let c = AnyCertificate::from_json(&text).unwrap();
    let toml = format!("{root}/reports/tuning/corrected-20ms.toml");
    let tuned = Scenario::configuration_or_paper(Some(std::path::Path::new(&toml))).unwrap();
    assert!(c.differences_from(&tuned, None, 1.0).unwrap().is_empty());
    assert!(!c.differences_from(&Scenario::paper(), None, 1.0).unwrap().is_empty(), "another problem than the paper's");
    let AnyCertificate::Envelope(e) = &c else { panic!("an envelope certificate: {}", c.kind()) };
    let part = check_envelope_part(e, Shard { index: 0, count: 16 }).unwrap();
    assert!(part.claims.total() > 0, "{:?}", part.claims);
}

/// The pilot takes the lead that certified its envelope in the fewest
/// boxes, and a certification at that lead takes exactly those boxes.
#[test]
fn the_pilot_takes_the_lead_of_fewest_boxes() {
    let (p, a) = (problem(), alloc());
    let (lead, counts) = pilot_lead(&p, &a, &SMALL, 0..=4, BUDGET);
    assert_eq!(counts.iter().map(|c| c.0).collect::<Vec<_>>(), vec![0, 1, 2, 3, 4]);
    let fewest = counts.iter().filter_map(|c| c.1).min().expect("a lead closes");
    assert_eq!(counts.iter().find(|c| c.0 == lead).and_then(|c| c.1), Some(fewest), "{counts:?}");
    let (shard, _) = certify_envelope_shard(&p, &a, &SMALL, Shard::ALL, BUDGET, lead).unwrap();
    assert_eq!((shard.boxes(), shard.z_lead), (fewest, lead));
    // A lead the checker would refuse is refused by the search too.
    assert!(certify_envelope_shard(&p, &a, &SMALL, Shard::ALL, BUDGET, MAX_Z_LEAD + 1).is_err());
}

#[test]
fn a_partial_check_proves_exactly_its_shards_leaves() {
    let c = small();
    let whole = check_envelope(c).unwrap().claims;
    let parts: Vec<_> = (0..3).map(|i| check_envelope_part(c, Shard { index: i, count: 3 }).unwrap().claims).collect();
    assert_eq!(parts.iter().map(|p| p.total()).sum::<usize>(), whole.total());
    assert_eq!(parts.iter().map(|p| p.decreasing).sum::<usize>(), whole.decreasing);
}

fn shipped() -> &'static EnvelopeCertificate {
    static C: OnceLock<EnvelopeCertificate> = OnceLock::new();
    C.get_or_init(|| {
        let path = concat!(env!("CARGO_MANIFEST_DIR"), "/reports/roa/envelope.json");
        serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap()
    })
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 24, ..ProptestConfig::default() })]

    /// States of the shipped envelope, flown 4 s on the full attitude plant
    /// (rigid body, rotor limits, the allocator; no lag or noise), converge.
    #[test]
    fn states_of_the_shipped_envelope_converge(
        dirs in prop::collection::vec((prop::array::uniform3(-1.0f64..1.0), 0.0f64..1.0, prop::array::uniform3(-1.0f64..1.0)), 4)
    ) {
        let env = shipped().envelope;
        let r = (env.attitude_deg.to_radians() * 0.5).sin();
        let states: Vec<[f64; 6]> = dirs
            .iter()
            .filter_map(|(n, s, w)| {
                let norm = (n[0] * n[0] + n[1] * n[1] + n[2] * n[2]).sqrt();
                (norm > 1e-3).then(|| {
                    let e = n.map(|x| x / norm * r * s.cbrt());
                    [e[0], e[1], e[2], w[0] * env.rate, w[1] * env.rate, w[2] * env.rate]
                })
            })
            .collect();
        let flown = quadstep::study::roa::sampled::fly_states(&Scenario::paper(), &states, 4.0, false, 7).unwrap();
        for f in &flown {
            prop_assert!(f.converged, "state {:?} of the envelope did not converge", f.x);
        }
    }

    /// Where the enclosure proves a bound of V2_dot over a box, V2_dot with
    /// the real allocator's torque lies below it at sampled states of the box.
    #[test]
    fn the_bound_of_v2_dot_holds_at_sampled_states(
        centre in prop::array::uniform6(-1.0f64..1.0),
        width in 0.002f64..0.15,
        picks in prop::collection::vec(prop::array::uniform6(-1.0f64..1.0), 8),
    ) {
        static P: OnceLock<EnvelopeProblem> = OnceLock::new();
        let mut p = P.get_or_init(|| EnvelopeProblem::new(&problem(), &alloc()).unwrap()).clone();
        let span = [0.06, 0.06, 0.06, 0.8, 0.8, 0.8];
        let b: [Interval; 6] = std::array::from_fn(|k| {
            let c = centre[k] * span[k];
            Interval::new(c - width * span[k], c + width * span[k])
        });
        if let Some(hi) = p.v2_dot_hi(&b) {
            for q in &picks {
                let s: [f64; 6] = std::array::from_fn(|k| b[k].mid() + 0.5 * q[k] * (b[k].hi - b[k].lo));
                let k5 = problem().k5;
                let x = [s[0], s[1], s[2], s[3] - k5 * s[0], s[4] - k5 * s[1], s[5] - k5 * s[2]];
                let v = p.v2_dot_at(&x);
                prop_assert!(v <= hi + 1e-9 * (1.0 + hi.abs()), "V2_dot {v} above the bound {hi} in {b:?}");
            }
        }
    }
}
