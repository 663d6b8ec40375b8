//! Attitude laws of section 4.2: the paper's eq. 33 verbatim ([`LawKind::Paper`])
//! and the corrected backstepping law derived and proved in `proofs/`
//! ([`LawKind::Corrected`]). Both evaluate code emitted by `proofs` into
//! [`crate::generated`]; this module only adapts types.
//!
//! Inputs: `q_b` measured attitude, `w` measured body rate (rad/s), `q_d`
//! desired attitude with its sign already chosen
//! ([`crate::control::position::choose_sign`]), `J` the nominal inertia
//! (kg m^2). Output: body torque `tau_b` (N m).
//!
//! * Paper law (eq. 33): `alpha1 = k5 P(q_b)^T Q(conj q_d)^T z1`,
//!   `tau_b = w x Jw + [(0.5 + k5 k6) P^T Q^T + k5 J P_dot^T Q^T] z1
//!   - [k6 I + 0.5 k5 J P^T Q^T Q P] w`, with `P_dot = P(q_b_dot)`.
//! * Corrected law: with `eps = S(q_b)^T q_d` (the body-frame attitude error),
//!   `alpha1 = -k5 eps`, `tau_b = w x Jw - (0.5 + k5 k6) eps - k6 w - k5 J eps_dot`,
//!   `eps_dot = S(q_b_dot)^T q_d`. It gives `V2_dot = -k5/2 |eps|^2 - k6 |z2|^2`
//!   for any constant `q_d` (proved in `reports/derivation.md`).

use nalgebra::{Matrix3, Vector3};

use crate::generated::{corrected_law, paper_law};
pub use crate::params::LawKind;
use crate::quat::Quat;

/// Gains and nominal inertia of an attitude law.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AttitudeLaw {
    /// Which law.
    pub kind: LawKind,
    /// k5 > 0 (scales alpha1).
    pub k5: f64,
    /// k6 > 0 (damps z2).
    pub k6: f64,
    /// Nominal inertia tensor entries `[Jxx, Jyy, Jzz, Jxy, Jxz, Jyz]` (kg m^2).
    pub j: [f64; 6],
}

/// The six independent entries of a symmetric inertia matrix, `[xx, yy, zz, xy, xz, yz]`.
pub fn inertia_entries(j: &Matrix3<f64>) -> [f64; 6] {
    [j[(0, 0)], j[(1, 1)], j[(2, 2)], j[(0, 1)], j[(0, 2)], j[(1, 2)]]
}

#[inline]
fn arr4(q: &Quat) -> [f64; 4] {
    [q[0], q[1], q[2], q[3]]
}

#[inline]
fn arr3(w: &Vector3<f64>) -> [f64; 3] {
    [w[0], w[1], w[2]]
}

impl AttitudeLaw {
    /// A law with the nominal inertia `j`.
    pub fn new(kind: LawKind, k5: f64, k6: f64, j: &Matrix3<f64>) -> Self {
        Self { kind, k5, k6, j: inertia_entries(j) }
    }

    /// Control torque tau_b (body, N m).
    #[inline]
    pub fn torque(&self, q_b: &Quat, w: &Vector3<f64>, q_d: &Quat) -> Vector3<f64> {
        let (qb, wb, qd) = (arr4(q_b), arr3(w), arr4(q_d));
        let t = match self.kind {
            LawKind::Paper => paper_law::tau_b(&qb, &qd, &wb, &self.j, self.k5, self.k6),
            LawKind::Corrected => corrected_law::tau_b(&qb, &qd, &wb, &self.j, self.k5, self.k6),
        };
        Vector3::new(t[0], t[1], t[2])
    }

    /// The virtual control alpha1 (rad/s, body).
    #[inline]
    pub fn alpha1(&self, q_b: &Quat, q_d: &Quat) -> Vector3<f64> {
        let (qb, qd) = (arr4(q_b), arr4(q_d));
        let a = match self.kind {
            LawKind::Paper => paper_law::alpha1(&qb, &qd, self.k5),
            LawKind::Corrected => corrected_law::alpha1(&qb, &qd, self.k5),
        };
        Vector3::new(a[0], a[1], a[2])
    }

    /// The Lyapunov function V2 = 1/2 |z1|^2 + 1/2 z2^T J z2 (eq. 31), with
    /// this law's alpha1 in `z2 = w - alpha1`.
    #[inline]
    pub fn v2(&self, q_b: &Quat, w: &Vector3<f64>, q_d: &Quat) -> f64 {
        crate::control::lyapunov::v2(q_b, w, q_d, &self.alpha1(q_b, q_d), &self.j)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::quat;

    /// At the equilibrium (q_b = q_d, w = 0) both laws command zero torque,
    /// for either sign of q_d and any desired attitude.
    #[test]
    fn zero_torque_at_equilibrium() {
        let j = Matrix3::new(0.0226, 0.0, 0.0, 0.0, 0.0222, 0.0, 0.0, 0.0, 0.0376);
        for kind in [LawKind::Paper, LawKind::Corrected] {
            let law = AttitudeLaw::new(kind, 12.0, 4.0, &j);
            for q_d in [quat::identity(), quat::from_axis_angle(&Vector3::new(0.2, -0.4, 1.0), 0.7)] {
                for sign in [1.0, -1.0] {
                    let t = law.torque(&(q_d * sign), &Vector3::zeros(), &(q_d * sign));
                    // z1 = 0 up to rounding of a unit-quaternion product (~1e-16),
                    // scaled by gains up to k5 k6 = 48: 1e-13 is the rounding bound.
                    assert!(t.norm() < 1e-13, "{kind:?}: {t}");
                    assert!(law.v2(&(q_d * sign), &Vector3::zeros(), &(q_d * sign)).abs() < 1e-15);
                }
            }
        }
    }
}
