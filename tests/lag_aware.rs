//! The lag-aware law in the simulator (issue 12): it flies the paper's
//! mission, its rotor commands stay inside the limits, it holds up under a
//! long motor lag, and with tau_m = 0 it is the corrected law. Its lead
//! over the corrected law at 100 ms was mostly the unbounded allocator's
//! doing (issue 28): with the torque-bounded default the corrected law flies
//! that lag too, and the test pins both halves of that.

use quadstep::allocation::AllocatorKind;
use quadstep::control::LawKind;
use quadstep::params::{Override, Scenario};
use quadstep::sim::Uncertainty;

/// Peak Phi (deg) and the final distance to P5 (m) of the mission at `speed`.
fn fly(law: LawKind, tau_m: f64, speed: f64) -> (f64, f64, u64) {
    fly_with(law, AllocatorKind::Exact, tau_m, speed)
}

/// As [`fly`] with the allocator `alloc`.
fn fly_with(law: LawKind, alloc: AllocatorKind, tau_m: f64, speed: f64) -> (f64, f64, u64) {
    let sc = Scenario::paper().with(&[Override::Law(law), Override::TauM(tau_m), Override::Allocator(alloc)]).unwrap();
    let mut sim = sc.run_builder(speed).unwrap().seed(1).build().unwrap();
    let (wmin, wmax) = (sc.vehicle().speed_min, sc.vehicle().speed_max);
    let (mut peak, mut saturated) = (0.0f64, 0u64);
    sim.run(|s| {
        peak = peak.max(s.phi.to_degrees());
        saturated += u64::from(s.saturated);
        for i in 0..4 {
            assert!(
                s.rotor_cmd[i] >= wmin - 1e-9 && s.rotor_cmd[i] <= wmax + 1e-9,
                "rotor {i} command {}",
                s.rotor_cmd[i]
            );
        }
    })
    .unwrap();
    (peak, sim.distance_to_end(), saturated)
}

#[test]
fn the_lag_aware_law_flies_the_mission_and_holds_up_under_a_long_motor_lag() {
    let (lag, lag_end, _) = fly(LawKind::LagAware, 0.1, 2.0);
    let (cor, cor_end, _) = fly(LawKind::Corrected, 0.1, 2.0);
    let (wls, wls_end, _) = fly_with(LawKind::Corrected, AllocatorKind::ExactWls, 0.1, 2.0);
    assert!(lag_end < 0.05 && cor_end < 0.05 && wls_end < 0.05, "all reach P5: {lag_end} m, {cor_end} m, {wls_end} m");
    // At tau_m = 100 ms, seed 1 (measured): the lag-aware law 23.9 deg, the
    // corrected law 24.3 with the bounded default and about 78 with the
    // unbounded QP, whose reversed yaw torques spin the vehicle up.
    assert!(lag < 0.6 * wls, "peak Phi: lag-aware {lag} deg, corrected with exact-wls {wls} deg");
    assert!(cor < lag + 3.0, "peak Phi: corrected with exact {cor} deg, lag-aware {lag} deg");
    // At 150 ms the lag-aware law still flies the corners.
    let (lag150, lag150_end, _) = fly(LawKind::LagAware, 0.15, 2.0);
    assert!(lag150 < 30.0 && lag150_end < 0.05, "lag-aware at 150 ms: {lag150} deg, {lag150_end} m");
}

#[test]
fn with_instant_rotors_the_lag_aware_law_is_the_corrected_law() {
    let sc = |law| Scenario::paper().with(&[Override::Law(law), Override::TauM(0.0)]).unwrap();
    let run = |law| {
        let mut sim =
            sc(law).run_builder(1.0).unwrap().seed(3).uncertainty(Uncertainty::ALL).steps(3000).build().unwrap();
        let mut trace = Vec::new();
        sim.run(|s| trace.push((s.q, s.w, s.rotor_cmd))).unwrap();
        trace
    };
    assert_eq!(run(LawKind::LagAware), run(LawKind::Corrected));
}

#[test]
fn the_cli_flies_the_lag_aware_law_and_names_it() {
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_quadstep"))
        .args(["simulate", "--law", "lag-aware", "--speed", "2", "--seed", "1"])
        .output()
        .unwrap();
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    assert!(text.contains("law lag-aware"), "{text}");
    let sc = Scenario::paper().edit("k7", |f| f.attitude_control.k7 = Some(-1.0));
    let msg = sc.unwrap_err().to_string();
    assert!(msg.contains("attitude_control.k7"), "{msg}");
}

/// The delay margin of the hover linearisation, flown: with a transport
/// delay of 80 % of it in the actuator path (simulation.actuator_delay) a
/// small attitude error dies out on the full nonlinear plant; with 130 % it
/// does not (it grows into a limit cycle the rotor limits bound). For the
/// corrected and the lag-aware law at tau_m = 20 ms. Measured: peak Phi in
/// the second second and in the last two of six.
#[test]
fn the_delay_margin_holds_in_simulation() {
    use nalgebra::Vector3;
    use quadstep::plant::PlantState;
    use quadstep::quat;
    use quadstep::sim::Hold;
    for law in [LawKind::Corrected, LawKind::LagAware] {
        let base = Scenario::paper().with(&[Override::Law(law), Override::TauM(0.02)]).unwrap();
        let m = quadstep::study::gain_region::scenario_margins(&base, law, 0.02);
        let dm = m.iter().map(|x| x.delay_margin_s).fold(f64::INFINITY, f64::min);
        assert!(dm.is_finite() && dm > 0.002, "{law:?}: delay margin {dm}");
        // Peak Phi (deg) in [1, 2) s and in [4, 6) s.
        let peaks = |delay: f64| {
            let sc = base.with(&[Override::ActuatorDelay(delay)]).unwrap();
            let hold = Vector3::new(0.0, 0.0, 10.0);
            let mut state = PlantState::at_rest(hold, sc.vehicle().hover_speed(), 4);
            state.q = quat::from_axis_angle(&Vector3::new(1.0, 0.3, 0.0), 2f64.to_radians());
            let mut sim = sc
                .run_builder_with(Hold(hold))
                .uncertainty(Uncertainty::NONE)
                .steps(6000)
                .initial_state(state)
                .build()
                .unwrap();
            let (mut early, mut late) = (0.0f64, 0.0f64);
            sim.run(|s| {
                let phi = s.phi.to_degrees();
                if (1.0..2.0).contains(&s.t) {
                    early = early.max(phi);
                } else if s.t >= 4.0 {
                    late = late.max(phi);
                }
            })
            .unwrap();
            (early, late)
        };
        let ((e1, l1), (e2, l2)) = (peaks(0.8 * dm), peaks(1.3 * dm));
        assert!(
            l1 < 0.5 * e1,
            "{law:?}: 0.8 x the delay margin ({:.1} ms): peak Phi {e1} deg, then {l1} deg",
            0.8 * dm * 1e3
        );
        assert!(
            l2 > 0.5 * e2,
            "{law:?}: 1.3 x the delay margin ({:.1} ms): peak Phi {e2} deg, then {l2} deg",
            1.3 * dm * 1e3
        );
    }
}

/// Found by `quadstep report verification` (its lowest point shrank to
/// tau_m = 8 us): a motor far faster than the control period must not break
/// the law. The rate is converted with the sampled-data time constant
/// h / (1 - e^(-h/tau_m)), not tau_m, so over one held period the rotors
/// move as commanded (with tau_m alone a 8 us motor moved 1/125 of it).
#[test]
fn a_motor_much_faster_than_the_control_period_does_not_break_the_law() {
    for tau_m in [1e-5, 1e-4, 1e-3] {
        let (peak, end, _) = fly(LawKind::LagAware, tau_m, 2.0);
        assert!(end < 0.05 && peak < 40.0, "tau_m = {tau_m}: peak Phi {peak} deg, {end} m from P5");
    }
}
