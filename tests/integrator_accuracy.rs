//! The plant's integrator against a fine-step reference: the paper's mission
//! (1 m/s, no noise, no disturbances, no model error) flown with one RK4 step
//! per 1 kHz control period, as every study does, and with 64 (the
//! reference), the same controller samples and zero-order hold. The figures
//! `cargo test --release --test integrator_accuracy -- --nocapture` prints
//! are the ones reports/performance.md quotes.

use quadstep::control::LawKind;
use quadstep::params::{Override, Scenario};
use quadstep::sim::Uncertainty;

/// Every sample's (r, q, w) of the ideal mission with `substeps` plant steps per control period.
fn fly(law: LawKind, substeps: usize) -> Vec<[f64; 10]> {
    let mut o = vec![Override::Law(law)];
    if law == LawKind::Px4 {
        // PX4's default gains limit-cycle on the paper's position loop
        // (tests/peer_laws.rs), which would measure the cycle's sensitivity
        // rather than the integrator: fly the gains that track the mission.
        o.extend([Override::PeerGain(law, 0, 25.0), Override::PeerGain(law, 1, 0.5)]);
    }
    let sc = Scenario::paper().with(&o).unwrap();
    let builder = sc.run_builder(1.0).unwrap();
    let timing = quadstep::sim::SimulationParams { plant_substeps: substeps, ..*builder.timing_params() };
    let mut sim = builder.uncertainty(Uncertainty::NONE).timing(timing).build().unwrap();
    let mut out = Vec::new();
    sim.run(|s| out.push([s.r.x, s.r.y, s.r.z, s.q[0], s.q[1], s.q[2], s.q[3], s.w.x, s.w.y, s.w.z])).unwrap();
    out
}

#[test]
fn one_rk4_step_per_control_period_matches_a_64_step_reference() {
    for law in LawKind::ALL {
        let (coarse, fine) = (fly(law, 1), fly(law, 64));
        assert_eq!(coarse.len(), fine.len());
        let (mut dr, mut dq, mut dw) = (0.0f64, 0.0f64, 0.0f64);
        for (a, b) in coarse.iter().zip(&fine) {
            let d = |k: usize| (a[k] - b[k]).abs();
            dr = dr.max(((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) + (a[2] - b[2]).powi(2)).sqrt());
            dq = dq.max(d(3).max(d(4)).max(d(5)).max(d(6)));
            dw = dw.max(d(7).max(d(8)).max(d(9)));
        }
        eprintln!(
            "{:>9} law, {} samples: max |r - r_ref| = {dr:.2e} m, max |q - q_ref|_inf = {dq:.2e}, max |w - w_ref|_inf = {dw:.2e} rad/s",
            law.name(),
            coarse.len()
        );
        // Bounds about ten times what was measured when this test was written
        // (1.5e-11 m, 4.9e-11, 2.3e-9 rad/s).
        assert!(dr < 2e-10, "{}: position error {dr:e} m", law.name());
        assert!(dq < 5e-10, "{}: attitude error {dq:e}", law.name());
        assert!(dw < 3e-8, "{}: rate error {dw:e} rad/s", law.name());
        // And the coarse run really differs from the reference (the test would be empty otherwise).
        assert!(dw > 0.0, "{}: the two integrations are identical", law.name());
    }
}
