//! Geometric attitude control on SO(3) ([`super::LawKind::Se3`]): the
//! attitude part of Lee, Leok and McClamroch, "Geometric tracking control of
//! a quadrotor UAV on SE(3)" (CDC 2010), in the form RotorPy ships as
//! `SE3Control` (rotorpy/controllers/quadrotor_control.py, `SE3Control.update`),
//! whose gains are angular accelerations per unit error, so that they do not
//! depend on the vehicle:
//!
//! - `R = D(q_b)^T`, `R_d = D(q_d)^T` (body -> reference, Lee's `R`);
//! - `e_R = 1/2 (R_d^T R - R^T R_d)^vee` (Lee eq. 10), `e_w = w - R^T R_d w_d`
//!   (eq. 11; `w_d = 0` unless the run feeds the rates of `q_d` forward,
//!   [`crate::control::AttitudeInput::rates`]);
//! - `tau = J (-k_R e_R - k_w e_w) + w x J w` (RotorPy; Lee's eq. 16 writes
//!   `-k_R e_R - k_w e_w + w x J w` with gains in N m, the same law with
//!   `k_R J` and `k_w J` in place of scalar gains when J is diagonal).
//!
//! Lee's claim (Prop. 1 of the paper, for the attitude subsystem): for
//! positive gains the zero equilibrium of `(e_R, e_w)` is exponentially
//! stable, with a region of attraction that reaches almost every attitude
//! (`Psi = 1/2 tr(I - R_d^T R) < 2`, i.e. every attitude error below 180
//! deg), if the torque is delivered exactly: no rotor saturation, no lag,
//! the nominal inertia. Here `V = 1/2 |w|^2 + k_R Psi` has
//! `V_dot = -k_w |w|^2` under those assumptions (constant `q_d`), which the
//! property suite checks along flown trajectories.
//!
//! The gains k5 and k6 of the scenario play the parts of `k_R` (1/s^2) and
//! `k_w` (1/s).
//!
//! The law's arithmetic is generic over the scalar type and lives in
//! [`super::portable`], which the Rust export vendors; this module adds the
//! simulator's interface.

use nalgebra::Vector3;

use super::AttitudeGains;
use super::LawProperties;
pub use super::portable::Se3Law;
use crate::control::{AttitudeController, AttitudeInput};
use crate::quat::Quat;

impl AttitudeController for Se3Law {
    /// For a moving `q_d` (rates given) Lee's eq. 16 in full: `e_w = w -
    /// w_r` and the feed-forward `J (w_r_dot)` with `w_r = R^T R_d w_d` and
    /// `w_r_dot = -w x w_r + R^T R_d w_d_dot`, i.e. `tau + J (k_w w_r + w_r_dot)`.
    #[inline]
    fn torque(&mut self, input: &AttitudeInput) -> Vector3<f64> {
        let tau = self.tau(&input.q_b, &input.w, &input.q_d);
        let Some(rates) = &input.rates else {
            return tau;
        };
        let (w_r, w_r_dot) = super::desired_rate_and_acceleration(&input.q_b, &input.w, &input.q_d, rates);
        tau + self.feed_forward(&w_r, &w_r_dot)
    }

    /// `V = 1/2 |w|^2 + k_R Psi` (1/s^2), non-increasing while the torque is delivered.
    fn lyapunov(&self, q_b: &Quat, w: &Vector3<f64>, q_d: &Quat) -> f64 {
        0.5 * w.norm_squared() + self.k_r * Self::psi(q_b, q_d)
    }
}

impl LawProperties for Se3Law {
    const GAIN_NAMES: [&'static str; 2] = ["k_r", "k_w"];
    const GAIN_UNITS: [&'static str; 2] = ["1/s^2", "1/s"];
    /// RotorPy 3.0.0's: `SE3Control` reads `kp_att = 310`, `kd_att = 57`
    /// from its vehicle parameters (rotorpy/vehicles/crazyflie_params.py),
    /// angular accelerations per unit error as here: a natural frequency of
    /// 17.6 rad/s, damping ratio 1.6.
    const HAND_GAINS: [f64; 2] = [310.0, 57.0];
    const FEED_FORWARD: bool = true;
    /// About hover `e_R = theta` and `tau = j (-k_R theta - k_w w)` per axis.
    fn hover_feedback(axis: &super::HoverAxis, g: &AttitudeGains, _tau_m: f64) -> Vector3<f64> {
        Vector3::new(-axis.j * g.k5, -axis.j * g.k6, 0.0)
    }
}
