//! A user's own attitude law, as a downstream crate writes it: a quaternion
//! PD law with gyroscopic compensation (Wie, Weiss and Arapostathis, "Quaternion
//! feedback regulator for spacecraft eigenaxis rotations", J. Guidance 12(3),
//! 1989, in the paper's conventions). Its tests (`tests/properties.rs`) use
//! quadstep's property-testing kit; `cargo test --workspace` runs them.
//!
//! With the error quaternion `q_e = q_d^* (x) q_b` (eq. 3's product), its
//! vector part `e` and scalar part `e4`, the law is
//! `tau = -k_p sign(e4) e - k_d w + w x J w` (N m, body frame) and its
//! Lyapunov function `V = 2 k_p (1 - |e4|) + 1/2 w^T J w`, whose derivative
//! along the nominal rotational dynamics is `-k_d |w|^2 <= 0` wherever
//! `e4 != 0`.

use nalgebra::{Matrix3, Vector3};
use quadstep::control::{AttitudeController, AttitudeInput};
use quadstep::quat::{self, Quat};

/// The quaternion PD law with gains `k_p` (N m) and `k_d` (N m s).
#[derive(Debug, Clone)]
pub struct QuaternionPd {
    /// Attitude gain (N m).
    pub k_p: f64,
    /// Rate gain (N m s).
    pub k_d: f64,
    /// The nominal inertia (kg m^2, body frame).
    pub j: Matrix3<f64>,
}

impl QuaternionPd {
    /// The error quaternion's vector part `e`, signed for the shorter
    /// rotation, and `|e4|`.
    pub fn attitude_error(q_b: &Quat, q_d: &Quat) -> (Vector3<f64>, f64) {
        let q_e = quat::product(&quat::conjugate(q_d), q_b);
        let sign = if q_e[3] < 0.0 { -1.0 } else { 1.0 };
        (quat::vector_part(&q_e) * sign, q_e[3].abs())
    }

    /// Its Lyapunov function `V = 2 k_p (1 - |e4|) + 1/2 w^T J w` (J).
    pub fn lyapunov(&self, q_b: &Quat, w: &Vector3<f64>, q_d: &Quat) -> f64 {
        let (_, e4) = Self::attitude_error(q_b, q_d);
        2.0 * self.k_p * (1.0 - e4) + 0.5 * w.dot(&(self.j * w))
    }
}

impl AttitudeController for QuaternionPd {
    fn torque(&mut self, input: &AttitudeInput) -> Vector3<f64> {
        let (e, _) = Self::attitude_error(&input.q_b, &input.q_d);
        let w = input.w;
        -self.k_p * e - self.k_d * w + w.cross(&(self.j * w))
    }

    fn lyapunov(&self, q_b: &Quat, w: &Vector3<f64>, q_d: &Quat) -> f64 {
        QuaternionPd::lyapunov(self, q_b, w, q_d)
    }
}
