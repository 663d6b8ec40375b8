//! The backstepping states and Lyapunov candidates of section 4.2.

use nalgebra::{Matrix3, Vector3, Vector4};

use crate::quat::{self, Quat};

/// z1 = [e1 e2 e3 1 - e4] with e = q_b (x) conj(q_d) (eqs. 5 and 26).
#[inline]
pub fn z1(q_b: &Quat, q_d: &Quat) -> Vector4<f64> {
    let e = quat::product(q_b, &quat::conjugate(q_d));
    Vector4::new(e[0], e[1], e[2], 1.0 - e[3])
}

/// V1 = 1/2 z1^T z1 (eq. 26); for unit quaternions this equals `1 - e4`.
#[inline]
pub fn v1(q_b: &Quat, q_d: &Quat) -> f64 {
    0.5 * z1(q_b, q_d).norm_squared()
}

/// Symmetric inertia from `[xx, yy, zz, xy, xz, yz]`.
#[inline]
pub fn inertia_matrix(j: &[f64; 6]) -> Matrix3<f64> {
    Matrix3::new(j[0], j[3], j[4], j[3], j[1], j[5], j[4], j[5], j[2])
}

/// V2 = 1/2 z1^T z1 + 1/2 z2^T J z2 with z2 = w - alpha1 (eq. 31).
#[inline]
pub fn v2(q_b: &Quat, w: &Vector3<f64>, q_d: &Quat, alpha1: &Vector3<f64>, j: &[f64; 6]) -> f64 {
    let z2 = w - alpha1;
    v1(q_b, q_d) + 0.5 * z2.dot(&(inertia_matrix(j) * z2))
}
