//! A property-testing kit for code built on quadstep (feature `proptest`),
//! in the style of nalgebra's `proptest-support`: strategies that draw the
//! workbench's inputs, and checks that hold for any [`AttitudeController`],
//! each returning a [`TestCaseError`] whose message reads as a
//! counterexample (degrees, rad/s, the step it failed at), so that proptest's
//! shrinking ends at a case a person can replay.
//!
//! ```
//! use proptest::test_runner::{Config, TestRunner};
//! use quadstep::control::{BackstepLaw, CorrectedLaw};
//! use quadstep::testing::{check, strategy};
//!
//! // In a test suite, the same check goes inside `proptest! { ... }`.
//! let mut runner = TestRunner::new(Config { cases: 4, ..Config::default() });
//! runner
//!     .run(&(strategy::attitude_case(3.0), strategy::inertia(0.01, 0.05)), |(case, j)| {
//!         let mut law = CorrectedLaw::new(10.0, 2.0, &j);
//!         let v2 = law;
//!         check::lyapunov_decreases(&mut law, &j, &case, |q, w, q_d| v2.v2(q, w, q_d), &check::Flight::default())
//!     })
//!     .expect("the corrected law's V2 never rises");
//! ```
//!
//! The model the checks fly is the nominal rotational dynamics (eqs. 4 and
//! 9): `J w_dot = tau - w x J w`, `q_dot = -1/2 S(q) w`, exact, no noise, no
//! rotor lag or limits, constant `q_d` (a moving one in
//! [`check::lyapunov_decreases_moving`]), the controller evaluated at every
//! RK4 stage (continuous-time control), so the only error is the
//! integrator's. Frames: `q_b` maps body to reference, `w` is in the body
//! frame (rad/s), `J` in the body frame (kg m^2).

use nalgebra::{Matrix3, Rotation3, Vector3, Vector4};
use proptest::prelude::*;
use proptest::test_runner::TestCaseError;

use crate::allocation::{QpData, Wrench};
use crate::control::{AttitudeController, AttitudeInput, DesiredRates};
use crate::quat::{self, Quat};

/// One attitude problem: the state and the desired attitude.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AttitudeCase {
    /// The vehicle's attitude (body -> reference, scalar last).
    pub q_b: Quat,
    /// The desired attitude, its sign chosen so that `q_d . q_b >= 0`
    /// (what [`AttitudeInput::q_d`] promises a controller).
    pub q_d: Quat,
    /// The body rate (body frame, rad/s).
    pub w: Vector3<f64>,
}

impl std::fmt::Display for AttitudeCase {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let q = |q: &Quat| format!("[{:.6}, {:.6}, {:.6}, {:.6}]", q[0], q[1], q[2], q[3]);
        write!(
            f,
            "q_b = {}, q_d = {}, w = [{:.4}, {:.4}, {:.4}] rad/s (attitude error {:.2} deg)",
            q(&self.q_b),
            q(&self.q_d),
            self.w[0],
            self.w[1],
            self.w[2],
            quat::phi_quat(&self.q_b, &self.q_d).to_degrees()
        )
    }
}

/// Strategies for the workbench's inputs.
pub mod strategy {
    use super::*;

    /// Unit quaternions, uniform in direction (a 4-vector in the cube, away
    /// from zero, normalised); they shrink towards the identity's axes.
    pub fn unit_quat() -> impl Strategy<Value = Quat> {
        (-1.0..1.0f64, -1.0..1.0f64, -1.0..1.0f64, -1.0..1.0f64)
            .prop_filter("away from zero", |(a, b, c, d)| a * a + b * b + c * c + d * d > 1e-2)
            .prop_map(|(a, b, c, d)| quat::normalize(&Vector4::new(a, b, c, d)))
    }

    /// A body vector with each component in `[-max, max]`.
    pub fn vector(max: f64) -> impl Strategy<Value = Vector3<f64>> {
        let max = max.abs();
        (-max..=max, -max..=max, -max..=max).prop_map(|(a, b, c)| Vector3::new(a, b, c))
    }

    /// Inertia tensors (kg m^2, body frame): principal moments in `[lo, hi]`
    /// about principal axes turned by any rotation, so symmetric positive
    /// definite with off-diagonal products. `0 < lo <= hi`.
    pub fn inertia(lo: f64, hi: f64) -> impl Strategy<Value = Matrix3<f64>> {
        let (lo, hi) = (lo.abs().min(hi.abs()), lo.abs().max(hi.abs()));
        (lo..=hi, lo..=hi, lo..=hi, -3.1..3.1f64, -1.5..1.5f64, -3.1..3.1f64).prop_map(|(a, b, c, r, p, y)| {
            let rot = Rotation3::from_euler_angles(r, p, y).into_inner();
            rot * Matrix3::from_diagonal(&Vector3::new(a, b, c)) * rot.transpose()
        })
    }

    /// Attitude problems from anywhere: any `q_b`, any `q_d` (its sign
    /// chosen so that `q_d . q_b >= 0`), body rates within `max_rate` rad/s
    /// on each axis.
    pub fn attitude_case(max_rate: f64) -> impl Strategy<Value = AttitudeCase> {
        attitude_case_with(unit_quat(), max_rate)
    }

    /// [`attitude_case`] with `q_d` drawn from `q_d`.
    pub fn attitude_case_with(q_d: impl Strategy<Value = Quat>, max_rate: f64) -> impl Strategy<Value = AttitudeCase> {
        (unit_quat(), q_d, vector(max_rate)).prop_map(|(q_b, q_d, w)| {
            let q_d = if q_d.dot(&q_b) < 0.0 { -q_d } else { q_d };
            AttitudeCase { q_b, q_d, w }
        })
    }

    /// Attitude problems inside the level set `{v(case) <= level}` of a
    /// Lyapunov function (rejection sampling from [`attitude_case`]; keep
    /// the level large enough that a good share of that strategy lies inside).
    pub fn within_level(
        v: impl Fn(&AttitudeCase) -> f64 + 'static,
        level: f64,
        max_rate: f64,
    ) -> impl Strategy<Value = AttitudeCase> {
        attitude_case(max_rate).prop_filter("inside the level set", move |c| v(c) <= level)
    }

    /// Demands `[f, tau_x, tau_y, tau_z]` (N, N m) that the rotors of `qp`
    /// can meet: the wrench of speeds drawn inside the limits (squared
    /// speeds `u` uniform between the limits' squares).
    pub fn demand_inside(qp: &QpData) -> impl Strategy<Value = Wrench> + use<> {
        let (n, mixer, lo, hi) = (qp.n, qp.mixer, qp.lower.component_mul(&qp.scale), qp.upper.component_mul(&qp.scale));
        proptest::collection::vec(0.0..=1.0f64, n).prop_map(move |s| {
            let mut w = Wrench::zeros();
            for i in 0..n {
                let u = lo[i] + s[i] * (hi[i] - lo[i]);
                w += mixer.column(i) * u;
            }
            w
        })
    }

    /// Demands beyond what the rotors of `qp` can give on at least one axis
    /// (`outside` times the largest attainable thrust or axis torque, with
    /// `outside > 1`, on a random axis; the other axes anywhere within their
    /// full scale).
    pub fn demand_saturating(qp: &QpData, outside: f64) -> impl Strategy<Value = Wrench> + use<> {
        let scale = qp.axis_scale;
        let outside = outside.abs().max(1.0 + 1e-9);
        (0usize..4, proptest::collection::vec(-1.0..=1.0f64, 4), 1.0..=outside).prop_map(move |(axis, s, beyond)| {
            let mut w = Wrench::zeros();
            for k in 0..4 {
                let v = if k == axis { beyond.copysign(s[k]) } else { s[k] };
                // Thrust is never negative.
                w[k] = if k == 0 { v.abs() * scale[0] } else { v * scale[k] };
            }
            w
        })
    }

    /// Points of a specification's space, uniform in each range (the seed's
    /// range too, as a real number the scenario rounds).
    pub fn space_point(space: &crate::spec::space::Space) -> impl Strategy<Value = crate::spec::space::Point> + use<> {
        let ranges = space.ranges.clone();
        proptest::collection::vec(0.0..=1.0f64, ranges.len()).prop_map(move |u| crate::spec::space::Point {
            values: ranges.iter().zip(&u).map(|(r, u)| (r.dim, r.lo + u * (r.hi - r.lo))).collect(),
        })
    }
}

/// Checks that hold for any [`AttitudeController`], on the nominal model.
pub mod check {
    use super::*;

    /// How the checks fly: RK4 step (s), steps, and the rounding allowance
    /// for a Lyapunov function: a step may raise `V` by `relative * V + absolute`.
    #[derive(Debug, Clone, Copy, PartialEq)]
    pub struct Flight {
        /// Step (s).
        pub h: f64,
        /// Steps.
        pub steps: usize,
        /// Relative rise allowed per step (the integrator's local error).
        pub relative: f64,
        /// Absolute rise allowed per step (rounding near the equilibrium).
        pub absolute: f64,
    }

    impl Default for Flight {
        /// 0.3 s at h = 1e-4 s. With closed-loop rates up to about 2000 1/s
        /// (`k6 / J_min + k5 / 2` for gains up to 20 and 50 and `J_min =
        /// 0.01`), `h lambda <= 0.2`, and RK4's local error is below
        /// `(h lambda)^5 / 120 ~ 3e-6` of the state's scale: a step may
        /// raise a quadratic `V` by `5e-6 V + 1e-13`.
        fn default() -> Self {
            Self { h: 1e-4, steps: 3000, relative: 5e-6, absolute: 1e-13 }
        }
    }

    /// One RK4 step of the nominal rotational dynamics under `law`
    /// (evaluated at every stage), renormalising `q`.
    #[allow(clippy::too_many_arguments)] // the state, the model and the step, each named
    fn rk4_step<C: AttitudeController>(
        law: &mut C,
        j: &Matrix3<f64>,
        j_inv: &Matrix3<f64>,
        q_d: &Quat,
        t: f64,
        h: f64,
        q: &Quat,
        w: &Vector3<f64>,
    ) -> (Quat, Vector3<f64>) {
        let mut rate = |dt: f64, q: &Quat, w: &Vector3<f64>| {
            let input = AttitudeInput {
                t: t + dt,
                q_b: *q,
                w: *w,
                q_d: *q_d,
                thrust: 0.0,
                rotor_speeds: Default::default(),
                rates: None,
            };
            let tau = law.torque(&input);
            (quat::kinematics(q, w), j_inv * (tau - w.cross(&(j * w))))
        };
        let (a1, b1) = rate(0.0, q, w);
        let (a2, b2) = rate(h / 2.0, &(q + a1 * (h / 2.0)), &(w + b1 * (h / 2.0)));
        let (a3, b3) = rate(h / 2.0, &(q + a2 * (h / 2.0)), &(w + b2 * (h / 2.0)));
        let (a4, b4) = rate(h, &(q + a3 * h), &(w + b3 * h));
        (quat::normalize(&(q + (a1 + (a2 + a3) * 2.0 + a4) * (h / 6.0))), w + (b1 + (b2 + b3) * 2.0 + b4) * (h / 6.0))
    }

    fn inverse(j: &Matrix3<f64>) -> Result<Matrix3<f64>, TestCaseError> {
        j.cholesky()
            .map(|c| c.inverse())
            .ok_or_else(|| TestCaseError::fail(format!("the inertia is not symmetric positive definite: {j:?}")))
    }

    /// `v` never rises along the closed loop from `case` (beyond the
    /// integrator's allowance of `flight`): the Lyapunov claim of a law.
    /// The failure names the case, the step, its time and both values.
    pub fn lyapunov_decreases<C: AttitudeController>(
        law: &mut C,
        j: &Matrix3<f64>,
        case: &AttitudeCase,
        v: impl Fn(&Quat, &Vector3<f64>, &Quat) -> f64,
        flight: &Flight,
    ) -> Result<(), TestCaseError> {
        let j_inv = inverse(j)?;
        let (mut q, mut w) = (case.q_b, case.w);
        let mut value = v(&q, &w, &case.q_d);
        for k in 0..flight.steps {
            (q, w) = rk4_step(law, j, &j_inv, &case.q_d, k as f64 * flight.h, flight.h, &q, &w);
            let next = v(&q, &w, &case.q_d);
            if !next.is_finite() || next - value > flight.relative * value + flight.absolute {
                return Err(TestCaseError::fail(format!(
                    "V rose from {value:.9e} to {next:.9e} at step {} (t = {:.4} s) from {case}",
                    k + 1,
                    (k + 1) as f64 * flight.h
                )));
            }
            value = next;
        }
        Ok(())
    }

    /// `v` never rises along the closed loop from `case` while `q_d` moves
    /// from `case.q_d` at the rates `motion(t)` (`w_d` and its two derivatives,
    /// desired-frame axes; `q_d_dot = -1/2 S(q_d) w_d`,
    /// integrated with the plant in the same RK4 step) and the law is given
    /// those rates ([`AttitudeInput::rates`]): the Lyapunov claim of a law
    /// with feed-forward. `v` takes `(q_b, w, q_d, rates)`. The failure names
    /// the case, the step and both values.
    pub fn lyapunov_decreases_moving<C: AttitudeController>(
        law: &mut C,
        j: &Matrix3<f64>,
        case: &AttitudeCase,
        motion: impl Fn(f64) -> DesiredRates,
        v: impl Fn(&Quat, &Vector3<f64>, &Quat, &DesiredRates) -> f64,
        flight: &Flight,
    ) -> Result<(), TestCaseError> {
        let j_inv = inverse(j)?;
        let (mut q, mut w, mut q_d) = (case.q_b, case.w, case.q_d);
        let mut value = v(&q, &w, &q_d, &motion(0.0));
        let h = flight.h;
        for k in 0..flight.steps {
            let t = k as f64 * h;
            let mut rate = |dt: f64, q: &Quat, w: &Vector3<f64>, q_d: &Quat| {
                let rates = motion(t + dt);
                let input = AttitudeInput {
                    t: t + dt,
                    q_b: *q,
                    w: *w,
                    q_d: *q_d,
                    thrust: 0.0,
                    rotor_speeds: Default::default(),
                    rates: Some(rates),
                };
                let tau = law.torque(&input);
                (quat::kinematics(q, w), j_inv * (tau - w.cross(&(j * w))), quat::kinematics(q_d, &rates.w_d))
            };
            let (a1, b1, c1) = rate(0.0, &q, &w, &q_d);
            let (a2, b2, c2) = rate(h / 2.0, &(q + a1 * (h / 2.0)), &(w + b1 * (h / 2.0)), &(q_d + c1 * (h / 2.0)));
            let (a3, b3, c3) = rate(h / 2.0, &(q + a2 * (h / 2.0)), &(w + b2 * (h / 2.0)), &(q_d + c2 * (h / 2.0)));
            let (a4, b4, c4) = rate(h, &(q + a3 * h), &(w + b3 * h), &(q_d + c3 * h));
            q = quat::normalize(&(q + (a1 + (a2 + a3) * 2.0 + a4) * (h / 6.0)));
            w += (b1 + (b2 + b3) * 2.0 + b4) * (h / 6.0);
            q_d = quat::normalize(&(q_d + (c1 + (c2 + c3) * 2.0 + c4) * (h / 6.0)));
            let next = v(&q, &w, &q_d, &motion(t + h));
            if !next.is_finite() || next - value > flight.relative * value + flight.absolute {
                return Err(TestCaseError::fail(format!(
                    "V rose from {value:.9e} to {next:.9e} at step {} (t = {:.4} s) from {case}",
                    k + 1,
                    t + h
                )));
            }
            value = next;
        }
        Ok(())
    }

    /// The attitude stays a unit quaternion, and the torque finite, along
    /// the closed loop from `case` (to 1e-12 before each renormalisation:
    /// the RK4 step of a unit quaternion under `q_dot = -1/2 S(q) w` keeps
    /// its norm to the integrator's error).
    pub fn quaternion_stays_unit<C: AttitudeController>(
        law: &mut C,
        j: &Matrix3<f64>,
        case: &AttitudeCase,
        flight: &Flight,
    ) -> Result<(), TestCaseError> {
        let j_inv = inverse(j)?;
        let (mut q, mut w) = (case.q_b, case.w);
        for k in 0..flight.steps {
            let (q_next, w_next) = rk4_step(law, j, &j_inv, &case.q_d, k as f64 * flight.h, flight.h, &q, &w);
            let norm = q_next.norm();
            if !q_next.iter().chain(w_next.iter()).all(|x| x.is_finite()) || (norm - 1.0).abs() > 1e-12 {
                return Err(TestCaseError::fail(format!(
                    "|q| = {norm:.15}, w = {w_next:?} at step {} (t = {:.4} s) from {case}",
                    k + 1,
                    (k + 1) as f64 * flight.h
                )));
            }
            (q, w) = (q_next, w_next);
        }
        Ok(())
    }

    /// Every requirement of `specs` holds (robustness > 0) when `law` flies
    /// `scenario` at `point` of the specs' space: the whole mission, the
    /// scenario's vehicle, allocator, noise and disturbances. The failure
    /// names the point and each broken requirement with its robustness.
    pub fn requirements_hold(
        scenario: &crate::params::Scenario,
        specs: &crate::spec::SpecSet,
        law: crate::control::LawKind,
        point: &crate::spec::space::Point,
    ) -> Result<(), TestCaseError> {
        let problem = crate::study::verify::Problem::new(scenario, specs, law);
        let judged = problem.judge(0, point.clone()).map_err(|e| TestCaseError::fail(format!("{point}: {e}")))?;
        if judged.violates() {
            let broken: Vec<String> = judged
                .broken(specs)
                .into_iter()
                .map(|name| {
                    let at = specs.requirements.iter().position(|r| r.name == name);
                    let r = at.and_then(|i| judged.robustness.get(i)).copied().unwrap_or(f64::NAN);
                    format!("{name} (robustness {r:.4e})")
                })
                .collect();
            return Err(TestCaseError::fail(format!("at {point}: broken {}", broken.join(", "))));
        }
        Ok(())
    }
}
