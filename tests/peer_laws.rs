//! The field's controllers beside the backstepping laws (SE(3), PX4, INDI):
//! each flies the paper's mission to P5 at every speed, and each has the
//! property its design claims.

use nalgebra::{Matrix3, Vector3};
use proptest::prelude::*;
use proptest::test_runner::Config;
use quadstep::allocation::RotorVector;
use quadstep::control::{AttitudeController, AttitudeInput, IndiLaw, LawKind, Px4Law, Se3Law};
use quadstep::params::{Override, Scenario};
use quadstep::quat::{self, Quat};
use quadstep::study::{RunOutcome, Shard, monte_carlo};
use quadstep::testing::{AttitudeCase, check, strategy};

/// PX4's own defaults (MC_ROLL_P 6.5, MC_ROLLRATE_P 0.15) make an attitude
/// loop of about 6.5 rad/s, slower than the paper's horizontal position
/// loop needs (k3 = 20 s^-2): they limit-cycle on the mission. These gains
/// (a hand choice, until `quadstep tune --law px4` chooses them) fly it.
const PX4_FLYING: [f64; 2] = [25.0, 0.5];

/// Four runs per speed of the paper's study (noise, bias, disturbances and
/// the 1 % model error of section 5 included) for `law` with `gains` in
/// its own table: every run completes and ends within the arrival radius.
fn flies_the_mission(law: LawKind, gains: [f64; 2]) {
    let sc = Scenario::paper()
        .with(&[
            Override::Runs(4),
            Override::Law(law),
            Override::primary(Some(law), 0, gains[0]),
            Override::primary(Some(law), 1, gains[1]),
        ])
        .unwrap();
    assert_eq!(sc.attitude().gains().k5, gains[0]);
    let r = monte_carlo(&sc, Shard::ALL, &|| {}).unwrap();
    assert_eq!(r.runs.len(), 4 * sc.mission().speeds.len());
    for x in &r.runs {
        eprintln!(
            "{law}: speed {} run {}: peak Phi {:.2} deg, {:.4} m from P5",
            x.speed_index, x.run, x.peak_phi_deg, x.final_distance
        );
        assert_eq!(x.outcome, RunOutcome::Completed, "{law}: run {} at speed {} diverged", x.run, x.speed_index);
        assert!(x.time_to_p5.is_some(), "{law}: run {} at speed {} never reached P5", x.run, x.speed_index);
        assert!(x.final_distance < 0.05, "{law}: run {} ends {} m from P5", x.run, x.final_distance);
    }
}

/// The gains `quadstep report tuning` chose for each peer law at 20 ms (the
/// committed reports/tuning/<law>-20ms.toml) fly the mission to P5 at every
/// speed too. (At 50 ms they do not all: the report's held-out table says
/// which, and PX4's ends 0.2 m short.)
#[test]
fn the_peers_tuned_gains_at_20_ms_fly_the_mission() {
    for law in LawKind::PEERS {
        let path = format!("{}/reports/tuning/{}-20ms.toml", env!("CARGO_MANIFEST_DIR"), law.name());
        let sc = Scenario::configuration_or_paper(Some(std::path::Path::new(&path)))
            .unwrap()
            .with(&[Override::Runs(2)])
            .unwrap();
        assert_eq!(sc.attitude().law, law, "{path}");
        let r = monte_carlo(&sc, Shard::ALL, &|| {}).unwrap();
        for x in &r.runs {
            assert_eq!(x.outcome, RunOutcome::Completed, "{path}: run {} at speed {}", x.run, x.speed_index);
            assert!(x.final_distance < 0.05, "{path}: run {} ends {} m from P5", x.run, x.final_distance);
        }
    }
}

#[test]
fn se3_flies_the_mission_with_its_hand_gains() {
    flies_the_mission(LawKind::Se3, LawKind::Se3.hand_gains());
}

#[test]
fn indi_flies_the_mission_with_its_hand_gains() {
    flies_the_mission(LawKind::Indi, LawKind::Indi.hand_gains());
}

#[test]
fn px4_flies_the_mission() {
    flies_the_mission(LawKind::Px4, PX4_FLYING);
}

/// The gains a scenario file gives a peer law reach it by name, and its
/// table is refused with a clear error when a gain is not positive.
#[test]
fn peer_gains_are_read_from_their_own_table() {
    let text = format!(
        "{}\n[attitude_control.se3]\nk_r = 300.0\nk_w = 30.0\n",
        quadstep::params::PAPER_TOML.replace("law = \"paper\"", "law = \"se3\"")
    );
    let sc = Scenario::from_toml_str(&text, "t.toml").unwrap();
    assert_eq!(sc.attitude().gains().k5, 300.0);
    assert_eq!(sc.attitude().gains().k6, 30.0);
    // The backstepping k5, k6 are untouched, and other peers keep their hand gains.
    assert_eq!(sc.attitude().k5, 12.0);
    assert_eq!(sc.attitude().primary(Some(LawKind::Indi)), LawKind::Indi.hand_gains());
    let bad = text.replace("k_w = 30.0", "k_w = -1.0");
    let e = Scenario::from_toml_str(&bad, "t.toml").unwrap_err().to_string();
    assert!(e.contains("attitude_control.se3.k_w"), "{e}");
    let unknown = text.replace("k_w = 30.0", "k_w = 30.0\nk_x = 1.0");
    let e = Scenario::from_toml_str(&unknown, "t.toml").unwrap_err().to_string();
    assert!(e.contains("k_x"), "{e}");
}

/// A tuned peer gain is written into the law's own table of the file's text.
#[test]
fn a_peer_gain_is_annotated_into_its_table() {
    let out = quadstep::params::annotate::annotated(
        quadstep::params::PAPER_TOML,
        "paper.toml",
        &[(Override::PeerGain(LawKind::Px4, 1, 0.4), "[tuned] test".into())],
    )
    .unwrap();
    let sc = Scenario::from_toml_str(&out, "out.toml").unwrap();
    assert_eq!(sc.attitude().primary(Some(LawKind::Px4)), [LawKind::Px4.hand_gains()[0], 0.4]);
    assert!(out.contains("rollrate_p = 0.4  # [tuned] test"), "{out}");
}

fn j_paper() -> Matrix3<f64> {
    Scenario::paper().vehicle().inertia
}

proptest! {
    #![proptest_config(Config { cases: 64, ..Config::default() })]

    /// SE(3): without saturation (the torque applied exactly, the nominal
    /// inertia), `V = 1/2 |w|^2 + k_R Psi` never rises (`V_dot = -k_w |w|^2`),
    /// from any attitude and rate, for any positive gains.
    #[test]
    fn se3_attitude_error_function_never_rises(
        case in strategy::attitude_case(4.0),
        j in strategy::inertia(0.01, 0.05),
        k_r in 10.0..2000.0f64,
        k_w in 1.0..100.0f64,
    ) {
        let mut law = Se3Law::new(k_r, k_w, &j);
        let v = law;
        let flight = check::Flight { h: 1e-4, steps: 3000, ..check::Flight::default() };
        check::lyapunov_decreases(&mut law, &j, &case, |q, w, q_d| v.lyapunov(q, w, q_d), &flight)?;
    }

    /// PX4: the rate loop's integrator stays within its limit on every
    /// axis, whatever the rates, setpoints, accelerations and steps.
    #[test]
    fn px4_integrator_stays_within_its_limit(
        steps in prop::collection::vec(
            (strategy::vector(20.0), strategy::vector(20.0), strategy::vector(500.0), 1e-4..0.05f64),
            1..200,
        ),
        k5 in 1.0..50.0f64,
        k6 in 0.01..2.0f64,
    ) {
        let mut law = Px4Law::new(k5, k6, &j_paper());
        for (rate, sp, w_dot, dt) in steps {
            let u = law.rate_control(&rate, &sp, &w_dot, dt);
            prop_assert!(u.iter().all(|x| x.is_finite()));
            for i in 0..3 {
                prop_assert!(law.rate_int[i].abs() <= law.int_lim[i], "axis {i}: {} beyond {}", law.rate_int[i], law.int_lim[i]);
            }
        }
    }

    /// INDI with the exact model, no lag and no filter reproduces the
    /// angular acceleration it commands: flown on the rigid body with the
    /// torque held over each 1 ms step and the rotors at the speeds that
    /// give the last command, the measured `w_dot` over each step is the
    /// step's `nu` to within the first-order error of the step (measured: at most 2e-4 relative).
    #[test]
    fn indi_reproduces_the_commanded_angular_acceleration(
        q_d in strategy::unit_quat(),
        axis in strategy::vector(1.0),
        angle in 0.0..0.05f64,
        w0 in strategy::vector(0.3),
        k_att in 50.0..400.0f64,
        k_rate in 5.0..60.0f64,
    ) {
        // Small errors, so that the rotors can give every torque exactly.
        prop_assume!(axis.norm() > 1e-3);
        let case = AttitudeCase { q_b: quat::product(&q_d, &quat::from_axis_angle(&axis, angle)), q_d, w: w0 };
        let v = Scenario::paper().vehicle().clone();
        let (j, m) = (v.inertia, *v.geometry.mixer());
        let j_inv = j.try_inverse().unwrap();
        let pinv = v.geometry.inverse();
        let thrust = v.mass * v.gravity;
        let mut law = IndiLaw::new(k_att, k_rate, &j).with_mixer(&m).with_cutoff(0.0);
        let h = 1e-3;
        let (mut q, mut w) = (case.q_b, case.w);
        let mut tau = Vector3::zeros();
        let mut worst: f64 = 0.0;
        for k in 0..400 {
            // The rotors at the speeds that give the torque of the last step.
            let u = pinv * nalgebra::Vector4::new(thrust, tau[0], tau[1], tau[2]);
            let speeds = RotorVector::from_fn(|i, _| u[i].max(0.0).sqrt());
            prop_assume!((0..v.geometry.len()).all(|i| u[i] > 0.0));
            let input = AttitudeInput { t: k as f64 * h, q_b: q, w, q_d: case.q_d, thrust, rotor_speeds: speeds, rates: None };
            tau = law.torque(&input);
            let nu = law.nu;
            // RK4 over the step with tau held.
            let f = |q: &Quat, w: &Vector3<f64>| (quat::kinematics(q, w), j_inv * (tau - w.cross(&(j * w))));
            let (a1, b1) = f(&q, &w);
            let (a2, b2) = f(&(q + a1 * (h / 2.0)), &(w + b1 * (h / 2.0)));
            let (a3, b3) = f(&(q + a2 * (h / 2.0)), &(w + b2 * (h / 2.0)));
            let (a4, b4) = f(&(q + a3 * h), &(w + b3 * h));
            let q_next = quat::normalize(&(q + (a1 + (a2 + a3) * 2.0 + a4) * (h / 6.0)));
            let w_next = w + (b1 + (b2 + b3) * 2.0 + b4) * (h / 6.0);
            if k > 0 {
                let measured = (w_next - w) / h;
                worst = worst.max((measured - nu).norm() / (1.0 + nu.norm()));
            }
            (q, w) = (q_next, w_next);
        }
        eprintln!("INDI: worst relative |w_dot - nu| {worst:.2e}");
        prop_assert!(worst < 2e-3, "measured w_dot off nu by {worst:.3e} (relative) from {case}");
    }
}

/// The peer laws command zero torque at the equilibrium (q_b = q_d, w = 0,
/// the rotors at hover) and their hover linearisations are the PD they
/// state (SE(3) and INDI: `j k_R`, `j k_w`).
#[test]
fn peer_laws_rest_at_the_equilibrium() {
    let v = Scenario::paper().vehicle().clone();
    let q_d = quat::from_axis_angle(&Vector3::new(0.3, -0.2, 1.0), 0.8);
    let hover = RotorVector::from_fn(|i, _| if i < v.geometry.len() { v.hover_speed() } else { 0.0 });
    for kind in LawKind::PEERS {
        let g = quadstep::control::AttitudeGains::new(kind.hand_gains()[0], kind.hand_gains()[1]);
        let mut law = quadstep::control::AttitudeDesign::controller(&kind, &g, &v);
        for k in 0..50 {
            let input = AttitudeInput {
                t: k as f64 * 1e-3,
                q_b: q_d,
                w: Vector3::zeros(),
                q_d,
                thrust: v.mass * v.gravity,
                rotor_speeds: hover,
                rates: None,
            };
            let tau = law.torque(&input);
            assert!(tau.norm() < 1e-9, "{kind}: {tau}");
        }
    }
    let g = quadstep::control::AttitudeGains::new(310.0, 57.0);
    let axis = quadstep::study::linear::hover_axes(&v)[0];
    for kind in [LawKind::Se3, LawKind::Indi] {
        let f = kind.hover_feedback(&axis, &g, 0.02);
        assert_eq!(f, Vector3::new(-axis.j * 310.0, -axis.j * 57.0, 0.0));
    }
    // PX4's linearisation is in physical units through the axis's torque unit.
    let f = LawKind::Px4.hover_feedback(&axis, &g, 0.02);
    assert!(f.iter().all(|x| x.is_finite() && *x <= 0.0), "{f}");
}
