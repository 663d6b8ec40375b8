//! Matrix-form reference implementations of both attitude laws, written
//! straight from the equations with the [`crate::quat`] matrices. They are
//! slower than the straight-line code `proofs` emits into
//! [`crate::control::laws::generated`], and serve as its readable cross-check in tests.

use nalgebra::{Vector3, Vector4};

use crate::control::lyapunov::{inertia_matrix, z1};
use crate::quat::{self, Quat};

fn q4(a: &[f64; 4]) -> Quat {
    Vector4::new(a[0], a[1], a[2], a[3])
}

fn v3(a: &[f64; 3]) -> Vector3<f64> {
    Vector3::new(a[0], a[1], a[2])
}

fn out(v: Vector3<f64>) -> [f64; 3] {
    [v[0], v[1], v[2]]
}

/// Paper law: alpha1 = k5 P(q_b)^T Q(conj q_d)^T z1 (section 4.2, after eq. 29).
pub fn paper_alpha1(qb: &[f64; 4], qd: &[f64; 4], k5: f64) -> [f64; 3] {
    let (qb, qd) = (q4(qb), q4(qd));
    let qm = quat::q_matrix(&quat::conjugate(&qd));
    out(quat::p_matrix(&qb).transpose() * qm.transpose() * z1(&qb, &qd) * k5)
}

/// Paper law: tau_b of eq. 33, verbatim.
pub fn paper_tau_b(qb: &[f64; 4], qd: &[f64; 4], w: &[f64; 3], j: &[f64; 6], k5: f64, k6: f64) -> [f64; 3] {
    let (qb, qd, w) = (q4(qb), q4(qd), v3(w));
    let jm = inertia_matrix(j);
    let qm = quat::q_matrix(&quat::conjugate(&qd));
    let p = quat::p_matrix(&qb);
    let p_dot = quat::p_matrix(&quat::kinematics(&qb, &w));
    let z1 = z1(&qb, &qd);
    let a = p.transpose() * qm.transpose();
    let tau = w.cross(&(jm * w)) + (a * (0.5 + k5 * k6) + jm * p_dot.transpose() * qm.transpose() * k5) * z1
        - (nalgebra::Matrix3::identity() * k6 + jm * a * qm * p * (0.5 * k5)) * w;
    out(tau)
}

/// Corrected law: eps = S(q_b)^T q_d, the body-frame attitude error.
pub fn corrected_eps(qb: &[f64; 4], qd: &[f64; 4]) -> Vector3<f64> {
    quat::s_matrix(&q4(qb)).transpose() * q4(qd)
}

/// Corrected law: alpha1 = -k5 S(q_b)^T q_d.
pub fn corrected_alpha1(qb: &[f64; 4], qd: &[f64; 4], k5: f64) -> [f64; 3] {
    out(-corrected_eps(qb, qd) * k5)
}

/// Corrected law: tau_b = w x Jw - (1/2 + k5 k6) eps - k6 w - k5 J eps_dot.
pub fn corrected_tau_b(qb: &[f64; 4], qd: &[f64; 4], w: &[f64; 3], j: &[f64; 6], k5: f64, k6: f64) -> [f64; 3] {
    let (qbv, qdv, w) = (q4(qb), q4(qd), v3(w));
    let jm = inertia_matrix(j);
    let eps = corrected_eps(qb, qd);
    let eps_dot = quat::s_matrix(&quat::kinematics(&qbv, &w)).transpose() * qdv;
    out(w.cross(&(jm * w)) - eps * (0.5 + k5 * k6) - w * k6 - jm * eps_dot * k5)
}
