//! Gain tuning against requirements (src/study/tune/): tuned gains meet the
//! margin constraints and the specs on held-out scenarios, the tune is
//! reproducible on any number of threads, the tuned scenario file carries
//! the tuned gains exactly, and bad options are refused with a clear error.

use quadstep::control::LawKind;
use quadstep::params::{PAPER_TOML, Scenario};
use quadstep::spec::{Dim, SpecSet};
use quadstep::study::tune::{
    Constraints, Gain, GainRange, TuneOptions, TuneSpace, default_ranges, held_out, held_out_seed, margin_summary, tune,
};

/// Attitude requirements over headings, attitude errors and the lag: a run
/// of 8 s is enough to judge them.
const SPECS: &str = r#"
[[requirement]]
name = "tilt"
formula = "always tilt < 30"

[[requirement]]
name = "attitude-error"
formula = "always[2, inf] phi < 25"

[[requirement]]
name = "rate"
formula = "always[2, inf] omega < 3"

[space]
psi_deg = [-90, 90]
attitude_error_deg = [0, 15]
axis_azimuth_deg = [-180, 180]
speed = [0.5, 2.0]
seed = [0, 1000]
"#;

fn specs() -> SpecSet {
    SpecSet::from_toml_str(SPECS, "tuning test specs").unwrap()
}

fn space(law: LawKind) -> TuneSpace {
    TuneSpace::new(&Scenario::paper(), &specs(), law, Some(0.02), None, Some(8.0)).unwrap()
}

fn options(sc: &Scenario, law: LawKind, budget: usize) -> TuneOptions {
    let ranges = default_ranges(sc, law).into_iter().filter(|r| matches!(r.gain, Gain::K5 | Gain::K6)).collect();
    TuneOptions { ranges, constraints: Constraints::default(), scenarios: 5, budget, seed: 3 }
}

#[test]
fn tuned_gains_meet_the_margins_and_the_specs_on_held_out_scenarios() {
    let sp = space(LawKind::Corrected);
    let mut o = options(&sp.scenario, LawKind::Corrected, 60);
    o.scenarios = 12;
    let t = tune(&sp, &o, &|| {}).unwrap();
    // The paper's gains are short of the 45 deg phase margin at 20 ms (22.7 deg).
    assert!(!t.input.feasible(), "{:?}", t.input.margins);
    assert!(t.best.feasible(), "no feasible gains: {:?}", t.best);
    // The constraints hold, recomputed from the tuned scenario itself.
    let tuned = sp.scenario.with(&t.overrides()).unwrap();
    let m = margin_summary(&tuned, LawKind::Corrected);
    assert!(m.stable && m.phase_margin_deg >= 45.0 && m.gain_margin >= 2.0, "{m:?}");
    assert!(m.delay_margin_s >= 2.0 * 1e-3 + 0.004, "{m:?}");
    assert_eq!(m, t.best.margins);
    // Held out: other scenarios, another seed; every requirement is met with margin.
    let h = held_out(&sp, &tuned, &t.scales, 60, 40, held_out_seed(o.seed), &|| {}).unwrap();
    let worst = h.worst();
    // In file units: tilt at least 2 deg inside 30, the attitude error 0.5 deg
    // inside 25, the rate 0.2 rad/s inside 3, on every held-out scenario.
    for (r, (w, want)) in worst.iter().zip([2.0, 0.5, 0.2]).enumerate() {
        assert!(*w >= want, "requirement {r}: held-out robustness {w} < {want}: {worst:?}");
    }
    assert_eq!(h.random.violations, 0);
    assert!(!h.cmaes.falsified());
    // The history is complete and the best-so-far never falls.
    assert_eq!(t.history.len(), o.budget);
    assert!(t.history.windows(2).all(|w| w[1].best >= w[0].best));
    assert_eq!(t.history.last().unwrap().best, t.best.objective);
}

#[test]
fn the_held_out_scenarios_are_not_the_tuning_scenarios() {
    let sp = space(LawKind::Corrected);
    let o = options(&sp.scenario, LawKind::Corrected, 3);
    let t = tune(&sp, &o, &|| {}).unwrap();
    let h = held_out(&sp, &sp.scenario, &t.scales, 20, 0, held_out_seed(o.seed), &|| {}).unwrap();
    let held: Vec<_> = h.random.worst.iter().map(|j| j.point.clone()).collect();
    for p in &held {
        assert!(!t.tuning_points[1..].contains(p), "{p} is a tuning scenario");
    }
    // The space's lag range is tau_m +- 20 %.
    let r = sp.specs.space.ranges.iter().find(|r| r.dim == Dim::TauM).unwrap();
    assert!((r.lo - 0.016).abs() < 1e-12 && (r.hi - 0.024).abs() < 1e-12, "{r:?}");
}

#[test]
fn a_tune_is_the_same_on_one_thread_and_on_two() {
    let sp = space(LawKind::LagAware);
    let mut o = options(&sp.scenario, LawKind::LagAware, 12);
    o.ranges.push(GainRange { gain: Gain::K7, lo: 20.0, hi: 500.0 });
    let run = |threads| {
        rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap().install(|| tune(&sp, &o, &|| {}).unwrap())
    };
    let (mut a, mut b) = (run(1), run(2));
    a.wall_seconds = 0.0;
    b.wall_seconds = 0.0;
    assert_eq!(a, b);
}

#[test]
fn the_tuned_file_carries_the_tuned_gains_exactly_and_marks_its_lines() {
    let sp = space(LawKind::Corrected);
    let o = options(&sp.scenario, LawKind::Corrected, 6);
    let t = tune(&sp, &o, &|| {}).unwrap();
    let text = t.scenario_file(PAPER_TOML, "configs/paper.toml", &Scenario::paper()).unwrap();
    let back = Scenario::from_toml_str(&text, "tuned").unwrap();
    assert_eq!(back.attitude().law, LawKind::Corrected);
    assert_eq!(back.vehicle().tau_m, 0.02);
    for (g, v) in &t.best.gains {
        assert_eq!(g.value(&back), *v, "{}", g.name());
    }
    let marked = text.lines().filter(|l| l.contains("[tuned]")).count();
    assert_eq!(marked, t.best.gains.len() + 1, "the gains and the law line:\n{text}");
}

#[test]
fn constraints_no_gain_can_meet_are_reported_not_hidden() {
    let sp = space(LawKind::Corrected);
    let mut o = options(&sp.scenario, LawKind::Corrected, 8);
    o.constraints.min_phase_margin_deg = 179.0;
    let t = tune(&sp, &o, &|| {}).unwrap();
    assert!(!t.best.feasible() && t.best.violation > 0.0, "{:?}", t.best);
    assert!(t.history.iter().all(|h| h.best == f64::NEG_INFINITY));
}

#[test]
fn bad_options_are_refused_with_what_is_allowed() {
    let sp = space(LawKind::Corrected);
    let base = options(&sp.scenario, LawKind::Corrected, 5);
    let err = |o: &TuneOptions| tune(&sp, o, &|| {}).unwrap_err().to_string();
    let mut o = base.clone();
    o.ranges[0].lo = 10.0;
    o.ranges[0].hi = 1.0;
    assert!(err(&o).contains("0 < lo <= hi"), "{}", err(&o));
    let mut o = base.clone();
    o.ranges.push(GainRange { gain: Gain::K7, lo: 1.0, hi: 10.0 });
    assert!(err(&o).contains("not a gain of the corrected law"), "{}", err(&o));
    let mut o = base.clone();
    o.ranges.push(o.ranges[0]);
    assert!(err(&o).contains("two ranges"), "{}", err(&o));
    let mut o = base.clone();
    o.budget = 0;
    assert!(err(&o).contains("budget 0"), "{}", err(&o));
    let mut o = base.clone();
    o.constraints.min_gain_margin = f64::NAN;
    assert!(err(&o).contains("gain margin"), "{}", err(&o));
    // A space that varies a gain the tune chooses.
    let varied = SpecSet::from_toml_str(&format!("{SPECS}k5 = [1, 20]\n"), "varied").unwrap();
    let e = TuneSpace::new(&Scenario::paper(), &varied, LawKind::Corrected, None, None, None).unwrap_err();
    assert!(e.to_string().contains("varies k5, which tune chooses"), "{e}");
}
