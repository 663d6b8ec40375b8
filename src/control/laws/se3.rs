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

use nalgebra::{Matrix3, Vector3};

use super::AttitudeGains;
use super::LawProperties;
use crate::control::{AttitudeController, AttitudeInput};
use crate::quat::{self, Quat};

/// The SO(3) attitude law with gains `k_R`, `k_w` and the nominal inertia.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Se3Law {
    /// k_R (1/s^2): angular acceleration per unit of `e_R`.
    pub k_r: f64,
    /// k_w (1/s): angular acceleration per rad/s of `e_w`.
    pub k_w: f64,
    /// The nominal inertia J (kg m^2, body).
    pub j: Matrix3<f64>,
}

/// The vee map of a skew-symmetric matrix: `S = [v x]` gives `v`.
#[inline]
pub(crate) fn vee(s: &Matrix3<f64>) -> Vector3<f64> {
    Vector3::new(s[(2, 1)], s[(0, 2)], s[(1, 0)])
}

impl Se3Law {
    /// The law with `k_R = k5` (1/s^2), `k_w = k6` (1/s) and nominal inertia `j` (kg m^2, body).
    pub fn new(k5: f64, k6: f64, j: &Matrix3<f64>) -> Self {
        Self { k_r: k5, k_w: k6, j: *j }
    }

    /// `e_R = 1/2 (R_d^T R - R^T R_d)^vee` (Lee eq. 10), body frame.
    #[inline]
    pub fn e_r(q_b: &Quat, q_d: &Quat) -> Vector3<f64> {
        let (r, r_d) = (quat::dcm(q_b).transpose(), quat::dcm(q_d).transpose());
        let m = r_d.transpose() * r;
        0.5 * vee(&(m - m.transpose()))
    }

    /// `Psi = 1/2 tr(I - R_d^T R)` (Lee eq. 8), in [0, 2].
    #[inline]
    pub fn psi(q_b: &Quat, q_d: &Quat) -> f64 {
        let (r, r_d) = (quat::dcm(q_b).transpose(), quat::dcm(q_d).transpose());
        0.5 * (3.0 - (r_d.transpose() * r).trace())
    }

    /// The torque `tau = J (-k_R e_R - k_w w) + w x J w` (N m, body) for a constant `q_d`.
    #[inline]
    pub fn tau(&self, q_b: &Quat, w: &Vector3<f64>, q_d: &Quat) -> Vector3<f64> {
        let e_r = Self::e_r(q_b, q_d);
        self.j * (-self.k_r * e_r - self.k_w * w) + w.cross(&(self.j * w))
    }
}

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
        tau + self.j * (self.k_w * w_r + w_r_dot)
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
