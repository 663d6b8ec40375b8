//! The certified region of attraction (src/study/roa/): sampled states
//! inside the certified levels behave as the certificates say (checked with
//! the real allocator and the generated law, not the intervals), the checker
//! accepts the shipped certificates and refuses edited ones, and a coarse
//! search never certifies more than a fine one.

use std::sync::OnceLock;

use proptest::prelude::*;
use quadstep::allocation::{AllocStatus, ExactSolver, QpData, TorqueBounds, Wrench};
use quadstep::control::generated::corrected_law;
use quadstep::params::Scenario;
use quadstep::study::roa::v2::saturated::{AllocatorModel, SatCertificate, certify_sat, certify_sat_from, check_sat};
use quadstep::study::roa::{Certificate, RoaProblem, SearchSettings, certify_free, certify_free_with_lead, check};

fn problem() -> RoaProblem {
    RoaProblem::of(&Scenario::paper(), None).unwrap()
}

/// (c*_free, c*_sat of `exact-wls`, c*_sat of the bounded `exact`) of a modest search, computed once.
fn all_levels() -> (f64, f64, f64) {
    static L: OnceLock<(f64, f64, f64)> = OnceLock::new();
    *L.get_or_init(|| {
        let s = SearchSettings { rel_gap: 0.05, max_boxes: 300_000 };
        let sc = Scenario::paper();
        let f = certify_free(&problem(), &s).unwrap().certificate.level;
        let sat = |b: TorqueBounds| {
            let m = AllocatorModel::of(&sc).with_torque_bounds(b);
            certify_sat(&problem(), &m, quadstep::study::roa::MAX_LEVEL, &s).unwrap().certificate.level
        };
        (f, sat(TorqueBounds::Unbounded), sat(TorqueBounds::ZeroToDemand))
    })
}

/// (c*_free, c*_sat of `exact-wls`).
fn levels() -> (f64, f64) {
    let (f, s, _) = all_levels();
    (f, s)
}

/// V2 at `(e, w)` for the paper's gains, from the law's definitions.
fn v2(x: &[f64; 6]) -> f64 {
    let sc = Scenario::paper();
    let (k5, j) = (sc.attitude().k5, sc.vehicle().inertia);
    let e = nalgebra::Vector3::new(x[0], x[1], x[2]);
    let z = nalgebra::Vector3::new(x[3], x[4], x[5]) + e * k5;
    1.0 - (1.0 - e.norm_squared()).max(0.0).sqrt() + 0.5 * z.dot(&(j * z))
}

/// The state at fraction `f` of `level` along direction `d` (bisection on the scale).
fn at_level(d: [f64; 6], level: f64) -> [f64; 6] {
    let scaled = |s: f64| d.map(|v| v * s);
    let (mut lo, mut hi) = (0.0, 1.0);
    while v2(&scaled(hi)) < level && hi < 1e6 {
        hi *= 2.0;
    }
    for _ in 0..60 {
        let m = 0.5 * (lo + hi);
        let x = scaled(m);
        if x[0] * x[0] + x[1] * x[1] + x[2] * x[2] < 1.0 && v2(&x) < level {
            lo = m;
        } else {
            hi = m;
        }
    }
    scaled(lo)
}

fn law_torque(x: &[f64; 6]) -> [f64; 3] {
    let sc = Scenario::paper();
    let jm = sc.vehicle().inertia;
    let j = [jm[(0, 0)], jm[(1, 1)], jm[(2, 2)], jm[(0, 1)], jm[(0, 2)], jm[(1, 2)]];
    let e4 = (1.0 - (x[0] * x[0] + x[1] * x[1] + x[2] * x[2])).max(0.0).sqrt();
    let (k5, k6) = (sc.attitude().k5, sc.attitude().k6);
    corrected_law::tau_b(&[x[0], x[1], x[2], e4], &[0.0, 0.0, 0.0, 1.0], &[x[3], x[4], x[5]], &j, k5, k6)
}

/// The scenario's allocation QP without torque bounds (`exact-wls`).
fn solver() -> ExactSolver {
    solver_with(TorqueBounds::Unbounded)
}

/// The scenario's allocation QP with torque bounds `b`.
fn solver_with(b: TorqueBounds) -> ExactSolver {
    let sc = Scenario::paper();
    let (v, a) = (sc.vehicle(), sc.allocation());
    let qp = QpData::new(&v.geometry, a.weights, a.regularization, v.speed_min, v.speed_max).unwrap();
    ExactSolver::from_qp(qp.with_torque_bounds(b)).unwrap()
}

fn direction() -> impl Strategy<Value = [f64; 6]> {
    // e directions scaled by 1/k5 = 1/12, so attitude and rate both matter.
    proptest::array::uniform6(-1.0f64..1.0).prop_map(|d| [d[0] / 12.0, d[1] / 12.0, d[2] / 12.0, d[3], d[4], d[5]])
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 2000, ..ProptestConfig::default() })]

    #[test]
    fn no_state_inside_c_free_commands_an_unattainable_torque(d in direction(), f in 0.0f64..0.999) {
        let (free, _) = levels();
        let x = at_level(d, f * free);
        let tau = law_torque(&x);
        let sc = Scenario::paper();
        let hover = sc.vehicle().mass * sc.vehicle().gravity;
        let a = solver().allocate(&Wrench::new(hover, tau[0], tau[1], tau[2])).unwrap();
        prop_assert_eq!(a.status, AllocStatus::Exact, "state {:?} at V2 = {} < {}", x, v2(&x), free);
    }

    #[test]
    fn no_state_inside_c_sat_has_v2_rising_with_the_allocated_torque(d in direction(), f in 0.001f64..0.999, bounded in any::<bool>()) {
        // Each allocator's c*_sat with that allocator's torque.
        let (_, wls, exact) = all_levels();
        let (sat, b) = if bounded { (exact, TorqueBounds::ZeroToDemand) } else { (wls, TorqueBounds::Unbounded) };
        let x = at_level(d, f * sat);
        let tau_b = law_torque(&x);
        let sc = Scenario::paper();
        let (k5, k6) = (sc.attitude().k5, sc.attitude().k6);
        let hover = sc.vehicle().mass * sc.vehicle().gravity;
        let a = solver_with(b).allocate(&Wrench::new(hover, tau_b[0], tau_b[1], tau_b[2])).unwrap();
        let z = [x[3] + k5 * x[0], x[4] + k5 * x[1], x[5] + k5 * x[2]];
        let e2 = x[0] * x[0] + x[1] * x[1] + x[2] * x[2];
        let z2 = z.iter().map(|v| v * v).sum::<f64>();
        // V2_dot = -k5/2 |e|^2 - k6 |z|^2 + z^T (tau - tau_b), tau the allocator's.
        let v2_dot = -0.5 * k5 * e2 - k6 * z2 + (0..3).map(|k| z[k] * (a.wrench[1 + k] - tau_b[k])).sum::<f64>();
        prop_assert!(v2_dot < 0.0, "state {:?} at V2 = {} < {}: V2_dot = {}", x, v2(&x), sat, v2_dot);
    }
}

fn shipped<T: serde::de::DeserializeOwned>(name: &str) -> T {
    let path = format!("{}/reports/roa/{name}", env!("CARGO_MANIFEST_DIR"));
    serde_json::from_str(&std::fs::read_to_string(&path).unwrap()).unwrap()
}

#[test]
fn the_checker_accepts_the_shipped_certificates_of_the_paper_vehicle() {
    let free: Certificate = shipped("certificate-free.json");
    assert_eq!(free.problem, problem(), "the certificate is for the paper's vehicle and gains");
    let r = check(&free).unwrap();
    assert_eq!(r.level, free.level);
    assert!(r.leaves > 1000 && r.attainable > 0 && r.at_level > 0, "{r:?}");
    // c*_sat of the scenario's allocator (the bounded `exact`) and of `exact-wls`.
    let model = AllocatorModel::of(&Scenario::paper());
    assert_eq!(model.torque_bounds, TorqueBounds::ZeroToDemand);
    for (file, m) in [
        ("certificate-sat.json", model.clone()),
        ("certificate-sat-wls.json", model.clone().with_torque_bounds(TorqueBounds::Unbounded)),
    ] {
        let sat: SatCertificate = shipped(file);
        assert_eq!(sat.problem, problem());
        assert_eq!(sat.allocator, m, "{file}");
        let r = check_sat(&sat).unwrap();
        assert!(r.level >= free.level, "{file}: c*_sat {} < c*_free {}", r.level, free.level);
    }
}

#[test]
fn the_checker_refuses_edited_certificates() {
    let s = SearchSettings { rel_gap: 0.05, max_boxes: 100_000 };
    let good = certify_free(&problem(), &s).unwrap().certificate;
    check(&good).unwrap();
    let refused = |c: &Certificate| check(c).is_err();
    let mut c = good.clone();
    c.level *= 1.1;
    assert!(refused(&c), "a raised level");
    let mut c = good.clone();
    c.problem.k6 *= 1.5;
    assert!(refused(&c), "another gain");
    let mut c = good.clone();
    // At hover the lower speed limit binds first (u_hover is a third of u_max):
    // a raised idle speed takes roll authority away.
    c.problem.u_min = 0.3 * c.problem.u_max;
    assert!(refused(&c), "a higher idle speed");
    let mut c = good.clone();
    c.e_bound *= 0.5;
    assert!(refused(&c), "a domain too small for the level");
    let mut c = good.clone();
    c.tree.truncate(c.tree.len() / 2);
    assert!(refused(&c), "a truncated tree");
    let mut c = good.clone();
    c.tree.push('f');
    assert!(refused(&c), "bits after the partition");
    let mut c = good.clone();
    // Turn the first split into a leaf: the whole domain as one box proves nothing.
    let first = c.tree.chars().next().unwrap().to_digit(16).unwrap() & 0x7;
    c.tree.replace_range(0..1, &format!("{first:x}"));
    assert!(refused(&c), "a flipped tree bit");
    let mut c = good.clone();
    c.kind = "something else".into();
    assert!(refused(&c), "another kind");
    let mut c = good.clone();
    c.kind = "quadstep roa c_free v1".into();
    let e = check(&c).unwrap_err().to_string();
    assert!(e.contains("earlier build") && e.contains("c_free v2"), "an earlier format: {e}");
    // Above V2 = 1 the sign choice of q_d is no longer guaranteed: such levels are refused outright.
    let mut c = good.clone();
    c.level = 1.5;
    c.e_bound = 1.0;
    c.z_bound = 1e3;
    assert!(refused(&c), "a level above 1");
}

/// A rate lead: at the paper's gains c*_free closes its 5 % gap at lead 3
/// within a budget that lead 0 runs out of, and the certificate states the
/// lead; read with another lead, the same tree builds other boxes and is
/// refused, and a lead past the largest is refused by name. The saturated
/// search from it keeps the lead.
#[test]
fn a_rate_lead_closes_the_free_level_in_fewer_boxes_and_is_stated() {
    let s = SearchSettings { rel_gap: 0.05, max_boxes: 150_000 };
    let led = certify_free_with_lead(&problem(), &s, 3).unwrap();
    let flat = certify_free(&problem(), &s).unwrap();
    assert!(!led.budget_hit, "lead 3 took more than {} boxes", s.max_boxes);
    assert!(flat.budget_hit, "lead 0 closed within {} boxes: {}", s.max_boxes, flat.boxes);
    assert!(flat.certificate.level <= led.certificate.level, "{} > {}", flat.certificate.level, led.certificate.level);
    let c = led.certificate;
    assert_eq!(c.z_lead, 3);
    check(&c).unwrap();
    let text = serde_json::to_string(&c).unwrap();
    assert!(text.contains("\"z_lead\":3"), "the file states the lead");
    assert!(!serde_json::to_string(&flat.certificate).unwrap().contains("z_lead"), "lead 0 is left out of the file");
    for other in [0, 2, 4] {
        let mut d = c.clone();
        d.z_lead = other;
        assert!(check(&d).is_err(), "the tree read at lead {other}");
    }
    let mut d = c.clone();
    d.z_lead = quadstep::study::roa::MAX_Z_LEAD + 1;
    let e = check(&d).unwrap_err().to_string();
    assert!(e.contains("z_lead 17 is not allowed"), "{e}");
    assert!(certify_free_with_lead(&problem(), &s, 17).is_err());
    let m = AllocatorModel::of(&Scenario::paper());
    let sat =
        certify_sat_from(&c, &m, quadstep::study::roa::MAX_LEVEL, &SearchSettings { max_boxes: 100_000, ..s }).unwrap();
    assert_eq!(sat.certificate.z_lead, 3);
    check_sat(&sat.certificate).unwrap();
}

#[test]
fn a_coarse_search_never_certifies_more_than_a_fine_one() {
    let sc = Scenario::paper();
    let coarse = SearchSettings { rel_gap: 0.01, max_boxes: 20_000 };
    let fine = SearchSettings { rel_gap: 0.01, max_boxes: 200_000 };
    let (fc, ff) = (certify_free(&problem(), &coarse).unwrap(), certify_free(&problem(), &fine).unwrap());
    assert!(fc.certificate.level <= ff.certificate.level, "{} > {}", fc.certificate.level, ff.certificate.level);
    assert!(ff.certificate.level <= ff.upper);
    let a = AllocatorModel::of(&sc);
    let (sc_, sf) = (
        certify_sat(&problem(), &a, quadstep::study::roa::MAX_LEVEL, &coarse).unwrap(),
        certify_sat(&problem(), &a, quadstep::study::roa::MAX_LEVEL, &fine).unwrap(),
    );
    assert!(sc_.certificate.level <= sf.certificate.level, "{} > {}", sc_.certificate.level, sf.certificate.level);
}
