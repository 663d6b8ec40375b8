//! The desired attitude's motion as the attitude laws are given it
//! ([`DesiredRates`]: the rate of `q_d` and its derivatives) and the
//! vehicle's measured rotation it is derived with ([`BodyMotion`]); made by
//! [`crate::control::feedforward`], carried by
//! [`crate::control::AttitudeInput::rates`].

use nalgebra::{Matrix4x3, Vector3, Vector4};

use crate::quat::{self, Quat};

/// The desired attitude's rate and its first two derivatives, desired-frame axes.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DesiredRates {
    /// w_d (rad/s): `q_d_dot = -1/2 S(q_d) w_d`.
    pub w_d: Vector3<f64>,
    /// dw_d/dt (rad/s^2).
    pub w_d_dot: Vector3<f64>,
    /// d2w_d/dt2 (rad/s^3).
    pub w_d_ddot: Vector3<f64>,
}

impl DesiredRates {
    /// The rates of a unit quaternion `q` from its first three time
    /// derivatives: `w_d = -2 S(q)^T q'`, `w_d' = -2 S(q)^T q''`,
    /// `w_d'' = -2 (S(q')^T q'' + S(q)^T q''')` (using `S(p)^T p = 0`).
    pub fn of_quaternion(q: &Vector4<f64>, d1: &Vector4<f64>, d2: &Vector4<f64>, d3: &Vector4<f64>) -> Self {
        let s: Matrix4x3<f64> = quat::s_matrix(q);
        let s1: Matrix4x3<f64> = quat::s_matrix(d1);
        DesiredRates {
            w_d: -2.0 * s.transpose() * d1,
            w_d_dot: -2.0 * s.transpose() * d2,
            w_d_ddot: -2.0 * (s1.transpose() * d2 + s.transpose() * d3),
        }
    }
}

/// The vehicle's measured rotation: attitude (body -> reference), body rate
/// (rad/s) and its derivative (rad/s^2; zero when unknown), body frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BodyMotion {
    /// q_b.
    pub q_b: Quat,
    /// w (rad/s, body).
    pub w: Vector3<f64>,
    /// w_dot (rad/s^2, body).
    pub w_dot: Vector3<f64>,
    /// The thrust the rotors deliver (N).
    pub thrust: f64,
    /// The time constant with which it follows the command (s; 0: at once).
    pub thrust_lag: f64,
}
