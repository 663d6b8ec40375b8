//! The qualitative claims of the paper's section 5, on a reduced study
//! (8 runs per speed, the paper's seeds scheme; the full 100-run study is
//! `quadstep monte-carlo`, reports/monte-carlo/README.md).

use quadstep::control::LawKind;
use quadstep::params::{Override, Scenario};
use quadstep::study::summary::summarise;
use quadstep::study::{RunOutcome, Shard, monte_carlo};
use quadstep::units::RAD_S_TO_RPM;

/// Tolerance on the final distance to P5: the arrival radius of the
/// configuration (0.05 m). Runs observed here end within ~0.005 m.
const END_TOLERANCE: f64 = 0.05;

fn study(law: LawKind) -> (Scenario, quadstep::study::StudyResult) {
    let sc = Scenario::paper().with(&[Override::Runs(8), Override::Law(law)]).unwrap();
    let r = monte_carlo(&sc, Shard::ALL, &|| {}).unwrap();
    (sc, r)
}

#[test]
fn section_5_claims_hold_for_both_laws() {
    for law in [LawKind::Paper, LawKind::Corrected] {
        let (sc, r) = study(law);
        let s: Vec<_> = (0..sc.mission().speeds.len()).map(|i| summarise(&r, i)).collect();
        for w in s.windows(2) {
            assert!(w[1].peak_phi.0 > w[0].peak_phi.0, "{law:?}: peak Phi must grow with speed: {s:?}");
            assert!(w[1].rms_dev > w[0].rms_dev, "{law:?}: RMS path deviation must grow with speed");
            assert!(w[1].max_dev > w[0].max_dev, "{law:?}: max path deviation must grow with speed");
        }
        let (f_min, f_max) = (sc.position().f_min, sc.position().f_max);
        let rpm_max = sc.vehicle().speed_max * RAD_S_TO_RPM;
        for x in &r.runs {
            assert_eq!(x.outcome, RunOutcome::Completed, "{law:?}: run {} (seed {}) diverged", x.run, x.seed);
            assert!(x.thrust_range[0] >= f_min && x.thrust_range[1] <= f_max, "thrust {:?}", x.thrust_range);
            assert!(
                x.rotor_rpm_range[0] >= 0.0 && x.rotor_rpm_range[1] <= rpm_max + 1e-9,
                "rpm {:?}",
                x.rotor_rpm_range
            );
            assert!(x.final_distance < END_TOLERANCE, "run {} ends {} m from P5", x.run, x.final_distance);
            assert!(x.time_to_p5.is_some());
        }
    }
}
