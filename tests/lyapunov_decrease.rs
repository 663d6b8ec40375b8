//! V2 (eq. 31) along sampled closed-loop trajectories of the nominal
//! rotational dynamics: exact model `J w_dot = tau - w x Jw`,
//! `q_dot = -1/2 S(q) w`, no noise, no motor lag or limits, constant `q_d`.
//! The law is evaluated at every RK4 stage (continuous-time control), so the
//! only error is the integrator's.
//!
//! Step h = 1e-4 s. The fastest closed-loop rate is about `k6 / J_min + k5 / 2`
//! <= 20 / 0.01 + 25 = 2025 1/s, so `h lambda <= 0.2` and the RK4 local error
//! is below `(h lambda)^5 / 120 ~ 3e-6` of the state's scale per step; since V2 is
//! quadratic in the state near the equilibrium and V2_dot <= 0, a step may raise
//! V2 by at most that relative amount: the bound used is `5e-6 * V2 + 1e-13`.

use nalgebra::{Matrix3, Vector3};
use proptest::prelude::*;
use proptest::test_runner::{Config, TestCaseError, TestError, TestRunner};
use quadstep::control::{AttitudeLaw, BackstepLaw, LawKind};
use quadstep::quat::{self, Quat};
use quadstep::testing::{AttitudeCase, check};

const H: f64 = 1e-4;
const STEPS: usize = 3000;

// Strategies from the property-testing kit (quadstep::testing, feature `proptest`).
use quadstep::testing::strategy::{inertia as kit_inertia, unit_quat};

fn inertia() -> impl Strategy<Value = Matrix3<f64>> {
    kit_inertia(0.01, 0.05)
}

#[derive(Debug, Clone)]
struct Case {
    q_b: Quat,
    q_d: Quat,
    w: Vector3<f64>,
    k5: f64,
    k6: f64,
    j: Matrix3<f64>,
}

fn case(q_d: impl Strategy<Value = Quat>) -> impl Strategy<Value = Case> {
    (unit_quat(), q_d, (-3.0..3.0f64, -3.0..3.0f64, -3.0..3.0f64), 1.0..50.0f64, 0.5..20.0f64, inertia())
        .prop_map(|(q_b, q_d, w, k5, k6, j)| Case { q_b, q_d, w: Vector3::new(w.0, w.1, w.2), k5, k6, j })
}

fn rate(
    law: &AttitudeLaw,
    j: &Matrix3<f64>,
    jinv: &Matrix3<f64>,
    q: &Quat,
    w: &Vector3<f64>,
    q_d: &Quat,
) -> (Quat, Vector3<f64>) {
    let tau = law.backstep().expect("a backstepping law").tau_b(q, w, q_d);
    (quat::kinematics(q, w), jinv * (tau - w.cross(&(j * w))))
}

/// Integrate and return the first step at which V2 rose beyond the bound, if any.
fn first_rise(kind: LawKind, c: &Case) -> Option<(usize, f64, f64)> {
    let law = AttitudeLaw::new(kind, c.k5, c.k6, &c.j);
    let jinv = c.j.try_inverse().expect("SPD");
    let (mut q, mut w) = (c.q_b, c.w);
    let mut v = law.backstep().expect("a backstepping law").v2(&q, &w, &c.q_d);
    for k in 0..STEPS {
        let (a1, b1) = rate(&law, &c.j, &jinv, &q, &w, &c.q_d);
        let (a2, b2) = rate(&law, &c.j, &jinv, &(q + a1 * (H / 2.0)), &(w + b1 * (H / 2.0)), &c.q_d);
        let (a3, b3) = rate(&law, &c.j, &jinv, &(q + a2 * (H / 2.0)), &(w + b2 * (H / 2.0)), &c.q_d);
        let (a4, b4) = rate(&law, &c.j, &jinv, &(q + a3 * H), &(w + b3 * H), &c.q_d);
        q = quat::normalize(&(q + (a1 + (a2 + a3) * 2.0 + a4) * (H / 6.0)));
        w += (b1 + (b2 + b3) * 2.0 + b4) * (H / 6.0);
        let v_next = law.backstep().expect("a backstepping law").v2(&q, &w, &c.q_d);
        if v_next - v > 5e-6 * v + 1e-13 {
            return Some((k, v, v_next));
        }
        v = v_next;
    }
    None
}

proptest! {
    #![proptest_config(Config { cases: 96, ..Config::default() })]

    /// The corrected law: V2 never rises, for any q_b, q_d, w, gains, inertia.
    #[test]
    fn corrected_law_v2_never_rises(c in case(unit_quat())) {
        // The kit's check, the one a downstream crate runs on its own law.
        let mut law = quadstep::control::CorrectedLaw::new(c.k5, c.k6, &c.j);
        let v2 = law;
        let start = AttitudeCase { q_b: c.q_b, q_d: c.q_d, w: c.w };
        let flight = check::Flight { h: H, steps: STEPS, ..check::Flight::default() };
        check::lyapunov_decreases(&mut law, &c.j, &start, |q, w, q_d| v2.v2(q, w, q_d), &flight)?;
        // And this file's own integration agrees.
        prop_assert_eq!(first_rise(LawKind::Corrected, &c), None);
    }

    /// The paper's law in the region where its derivation holds
    /// (reports/derivation.md, E33): q_d = +-[0 0 0 1].
    #[test]
    fn paper_law_v2_never_rises_for_reference_attitude(c in case(prop_oneof![Just(quat::identity()), Just(-quat::identity())])) {
        prop_assert_eq!(first_rise(LawKind::Paper, &c), None);
    }
}

/// Outside that region the paper's claim fails: searching the same property
/// over general q_d finds a trajectory along which V2 rises. The shrunk
/// counterexample is printed (run with `--nocapture` to see it).
#[test]
fn paper_law_v2_rises_for_general_desired_attitude() {
    let mut runner = TestRunner::new(Config { cases: 256, failure_persistence: None, ..Config::default() });
    let result = runner.run(&case(unit_quat()), |c| match first_rise(LawKind::Paper, &c) {
        None => Ok(()),
        Some((k, v, v_next)) => Err(TestCaseError::fail(format!(
            "V2 rose from {v:.6e} to {v_next:.6e} at step {k} (t = {:.4} s)",
            k as f64 * H
        ))),
    });
    match result {
        Err(TestError::Fail(why, c)) => {
            let v = |x: &[f64]| x.iter().map(|a| format!("{a:.4}")).collect::<Vec<_>>().join(", ");
            println!(
                "paper law counterexample (shrunk): q_b = [{}], q_d = [{}], w = [{}] rad/s, k5 = {}, k6 = {}, J = diag-ish [{}]\n{why}",
                v(c.q_b.as_slice()),
                v(c.q_d.as_slice()),
                v(c.w.as_slice()),
                c.k5,
                c.k6,
                v(c.j.as_slice())
            );
            println!(
                "Phi(q_b, q_d) = {:.2} deg, Phi_d from reference = {:.2} deg",
                quat::phi_quat(&c.q_b, &c.q_d).to_degrees(),
                quat::phi_quat(&quat::identity(), &c.q_d).to_degrees()
            );
            // The counterexample is real: replay it.
            assert!(first_rise(LawKind::Paper, &c).is_some());
        }
        other => panic!("expected the paper law to violate V2 decrease for some q_d, got {other:?}"),
    }
}

/// Double cover: q_d and -q_d are the same attitude. With the sign chosen
/// as the simulator does (q_d . q_b >= 0), the corrected law converges from
/// errors near 180 degrees, for either sign of the given q_d.
#[test]
fn corrected_law_converges_from_near_180_degrees_for_either_sign() {
    let j = Matrix3::from_diagonal(&Vector3::new(0.0226, 0.0222, 0.0376));
    let law = AttitudeLaw::new(LawKind::Corrected, 12.0, 4.0, &j);
    let jinv = j.try_inverse().unwrap();
    for (axis, sign) in [(Vector3::x(), 1.0), (Vector3::new(0.3, -1.0, 0.2), -1.0), (Vector3::z(), 1.0)] {
        let q_d0 = quat::from_axis_angle(&axis, 179.9_f64.to_radians()) * sign;
        let (mut q, mut w) = (quat::identity(), Vector3::zeros());
        let h = 1e-3;
        for _ in 0..4000 {
            let q_d = quadstep::control::choose_sign(&q_d0, &q);
            let (a1, b1) = rate(&law, &j, &jinv, &q, &w, &q_d);
            let (a2, b2) = rate(&law, &j, &jinv, &(q + a1 * (h / 2.0)), &(w + b1 * (h / 2.0)), &q_d);
            let (a3, b3) = rate(&law, &j, &jinv, &(q + a2 * (h / 2.0)), &(w + b2 * (h / 2.0)), &q_d);
            let (a4, b4) = rate(&law, &j, &jinv, &(q + a3 * h), &(w + b3 * h), &q_d);
            q = quat::normalize(&(q + (a1 + (a2 + a3) * 2.0 + a4) * (h / 6.0)));
            w += (b1 + (b2 + b3) * 2.0 + b4) * (h / 6.0);
        }
        let phi = quat::phi_quat(&q, &q_d0).to_degrees();
        assert!(phi < 0.1, "axis {axis:?}, sign {sign}: Phi = {phi} deg after 4 s");
    }
}

/// The paper's law at a desired attitude 180 degrees from the reference
/// (heading psi = 180 deg) does not converge even from a small error: the
/// linearisation (derivation step F1) has a positive eigenvalue there.
#[test]
fn paper_law_is_unstable_at_heading_180_degrees() {
    let j = Matrix3::from_diagonal(&Vector3::new(0.0226, 0.0222, 0.0376));
    let law = AttitudeLaw::new(LawKind::Paper, 12.0, 4.0, &j);
    let jinv = j.try_inverse().unwrap();
    let q_d = quat::from_axis_angle(&Vector3::z(), std::f64::consts::PI);
    let mut q = quat::product(&quat::from_axis_angle(&Vector3::z(), 0.01), &q_d);
    let mut w = Vector3::zeros();
    let h = 1e-3;
    for _ in 0..3000 {
        let q_dd = quadstep::control::choose_sign(&q_d, &q);
        let (a1, b1) = rate(&law, &j, &jinv, &q, &w, &q_dd);
        let (a2, b2) = rate(&law, &j, &jinv, &(q + a1 * (h / 2.0)), &(w + b1 * (h / 2.0)), &q_dd);
        let (a3, b3) = rate(&law, &j, &jinv, &(q + a2 * (h / 2.0)), &(w + b2 * (h / 2.0)), &q_dd);
        let (a4, b4) = rate(&law, &j, &jinv, &(q + a3 * h), &(w + b3 * h), &q_dd);
        q = quat::normalize(&(q + (a1 + (a2 + a3) * 2.0 + a4) * (h / 6.0)));
        w += (b1 + (b2 + b3) * 2.0 + b4) * (h / 6.0);
    }
    let phi = quat::phi_quat(&q, &q_d).to_degrees();
    assert!(phi > 10.0, "paper law at psi = 180 deg: the 0.57 deg error grew only to {phi} deg");
}

/// The lag-aware law (reports/derivation.md, L1-L4): V3 = V2 + gamma/2 |z3|^2
/// along sampled trajectories of the nominal model *with* rotor dynamics
/// (eq. 16, `tau_m Omega_dot = k_m u - Omega`): the paper's vehicle, the law
/// and its wrench-rate allocation (the exact solver in the moving box)
/// evaluated at every RK4 stage, constant q_d. The proof holds while the
/// command is attainable, so a trajectory is checked until a rotor target
/// reaches a limit; most sampled ones never do (asserted, so the test
/// cannot pass vacuously). The sampled errors are small (up to 3 deg, 0.2
/// rad/s, rotors within 1 % of hover, k5 k6 up to 60, k7 10 to 100) because
/// the torque the law asks for grows with k5 k6 and the rotors give at most
/// about 2.3 N m.
mod lag_aware {
    use super::*;
    use quadstep::allocation::{Allocator, RotorVector};
    use quadstep::control::{AttitudeCommand, AttitudeController, AttitudeDesign, AttitudeGains, AttitudeInput};
    use quadstep::params::Scenario;

    #[derive(Debug, Clone)]
    pub struct LagCase {
        q_d: Quat,
        error_axis: Vector3<f64>,
        error_deg: f64,
        w: Vector3<f64>,
        rotor_scale: [f64; 4],
        tau_m: f64,
        k5: f64,
        k6: f64,
        k7: f64,
    }

    pub fn lag_case() -> impl Strategy<Value = LagCase> {
        (
            unit_quat(),
            (-1.0..1.0f64, -1.0..1.0f64, 0.1..1.0f64),
            0.0..3.0f64,
            (-0.2..0.2f64, -0.2..0.2f64, -0.2..0.2f64),
            prop::array::uniform4(0.99..1.01f64),
            0.01..0.1f64,
            (2.0..12.0f64, 1.0..5.0f64, 10.0..100.0f64),
        )
            .prop_map(|(q_d, a, error_deg, w, rotor_scale, tau_m, (k5, k6, k7))| LagCase {
                q_d,
                error_axis: Vector3::new(a.0, a.1, a.2),
                error_deg,
                w: Vector3::new(w.0, w.1, w.2),
                rotor_scale,
                tau_m,
                k5,
                k6,
                k7,
            })
    }

    /// `Err(k)` if V3 rose beyond the integrator bound at step k; `Ok(true)`
    /// if the whole trajectory stayed unsaturated, `Ok(false)` if it was
    /// checked up to its first saturated stage.
    pub fn v3_check(c: &LagCase) -> Result<bool, (usize, f64, f64)> {
        let sc = Scenario::paper();
        let mut v = sc.vehicle().clone();
        v.tau_m = c.tau_m;
        let gains = AttitudeGains { k7: c.k7, ..AttitudeGains::new(c.k5, c.k6) };
        let mut law = LawKind::LagAware.controller(&gains, &v);
        let a = sc.allocation();
        let mut alloc = Allocator::new(a.allocator, &v.geometry, a.weights, a.regularization, v.speed_min, v.speed_max)
            .expect("paper allocator");
        let (j, jinv) = (v.inertia, v.inertia.try_inverse().expect("SPD"));
        let mixer = *v.geometry.mixer();
        let thrust = v.mass * v.gravity;
        let mut q = quat::product(&quat::from_axis_angle(&c.error_axis, c.error_deg.to_radians()), &c.q_d);
        let mut w = c.w;
        let mut om = RotorVector::zeros();
        for i in 0..4 {
            om[i] = v.hover_speed() * c.rotor_scale[i];
        }
        // The rate of (q, w, Omega), or None where the command saturates.
        let mut rate = |q: &Quat, w: &Vector3<f64>, om: &RotorVector| -> Option<(Quat, Vector3<f64>, RotorVector)> {
            let input = AttitudeInput { t: 0.0, q_b: *q, w: *w, q_d: c.q_d, thrust, rotor_speeds: *om, rates: None };
            let AttitudeCommand::WrenchRate { thrust, torque_rate, tau_m, .. } = law.command(&input) else {
                return None;
            };
            // Continuous time: the thrust reached at the rotors' rate, the torque rate as commanded.
            let produced = mixer * om.component_mul(om);
            let rate = quadstep::allocation::Wrench::new(
                (thrust - produced[0]) / tau_m,
                torque_rate.x,
                torque_rate.y,
                torque_rate.z,
            );
            let r = alloc.allocate_rate(&rate, om, tau_m).ok()?;
            if r.saturated {
                return None;
            }
            let produced = mixer * om.component_mul(om);
            let tau = Vector3::new(produced[1], produced[2], produced[3]);
            Some((quat::kinematics(q, w), jinv * (tau - w.cross(&(j * w))), (r.targets - om) / c.tau_m))
        };
        // The lag-aware law's own type carries V3.
        let law2 = quadstep::control::LagAwareLaw::new(c.k5, c.k6, &v.inertia).with_rotors(
            gains.k7,
            gains.gamma,
            v.geometry.mixer(),
            v.tau_m,
        );
        let v3 = |q: &Quat, w: &Vector3<f64>, om: &RotorVector| law2.v3(q, w, &c.q_d, om);
        let mut val = v3(&q, &w, &om);
        for k in 0..STEPS {
            let Some((a1, b1, c1)) = rate(&q, &w, &om) else { return Ok(false) };
            let h2 = H / 2.0;
            let Some((a2, b2, c2)) = rate(&(q + a1 * h2), &(w + b1 * h2), &(om + c1 * h2)) else { return Ok(false) };
            let Some((a3, b3, c3)) = rate(&(q + a2 * h2), &(w + b2 * h2), &(om + c2 * h2)) else { return Ok(false) };
            let Some((a4, b4, c4)) = rate(&(q + a3 * H), &(w + b3 * H), &(om + c3 * H)) else { return Ok(false) };
            q = quat::normalize(&(q + (a1 + (a2 + a3) * 2.0 + a4) * (H / 6.0)));
            w += (b1 + (b2 + b3) * 2.0 + b4) * (H / 6.0);
            om += (c1 + (c2 + c3) * 2.0 + c4) * (H / 6.0);
            let next = v3(&q, &w, &om);
            if next - val > 5e-6 * val + 1e-12 {
                return Err((k, val, next));
            }
            val = next;
        }
        Ok(true)
    }
}

#[test]
fn lag_aware_law_v3_never_rises_while_the_rotors_are_inside_their_limits() {
    let mut runner = TestRunner::new(Config { cases: 64, failure_persistence: None, ..Config::default() });
    let unsaturated = std::cell::Cell::new(0usize);
    let result = runner.run(&lag_aware::lag_case(), |c| match lag_aware::v3_check(&c) {
        Ok(whole) => {
            unsaturated.set(unsaturated.get() + usize::from(whole));
            Ok(())
        }
        Err((k, v, next)) => Err(TestCaseError::fail(format!(
            "V3 rose from {v:.6e} to {next:.6e} at step {k} (t = {:.4} s)",
            k as f64 * H
        ))),
    });
    assert!(result.is_ok(), "{result:?}");
    assert!(unsaturated.get() >= 32, "only {} of 64 trajectories stayed inside the limits", unsaturated.get());
}
