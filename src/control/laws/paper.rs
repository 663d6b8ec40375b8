//! The paper's law, eq. 33 verbatim ([`super::LawKind::Paper`]):
//! `alpha1 = k5 P(q_b)^T Q(conj q_d)^T z1`,
//! `tau_b = w x Jw + [(0.5 + k5 k6) P^T Q^T + k5 J P_dot^T Q^T] z1
//! - [k6 I + 0.5 k5 J P^T Q^T Q P] w`, with `P_dot = P(q_b_dot)`. Its V2 falls
//! only for `q_d = +-[0 0 0 1]` (reports/derivation.md, E33). The code is
//! emitted by `proofs` into [`crate::control::laws::generated::paper_law`].

use nalgebra::{Matrix3, Vector3};

use super::{BackstepLaw, LawProperties, arr3, arr4, inertia_entries};
use crate::control::laws::generated::paper_law;
use crate::control::{AttitudeController, AttitudeInput};
use crate::quat::Quat;

/// Eq. 33 with gains k5, k6 and the nominal inertia.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PaperLaw {
    /// k5 > 0 (scales alpha1).
    pub k5: f64,
    /// k6 > 0 (damps z2).
    pub k6: f64,
    /// Nominal inertia entries `[Jxx, Jyy, Jzz, Jxy, Jxz, Jyz]` (kg m^2, body).
    pub j: [f64; 6],
}

impl PaperLaw {
    /// The law with gains `k5`, `k6` and nominal inertia `j` (kg m^2, body).
    pub fn new(k5: f64, k6: f64, j: &Matrix3<f64>) -> Self {
        Self { k5, k6, j: inertia_entries(j) }
    }
}

/// Hover linearisation: the backstepping default (derivation F1, C2).
impl LawProperties for PaperLaw {}

impl BackstepLaw for PaperLaw {
    #[inline]
    fn tau_b(&self, q_b: &Quat, w: &Vector3<f64>, q_d: &Quat) -> Vector3<f64> {
        let t = paper_law::tau_b(&arr4(q_b), &arr4(q_d), &arr3(w), &self.j, self.k5, self.k6);
        Vector3::new(t[0], t[1], t[2])
    }

    #[inline]
    fn alpha1(&self, q_b: &Quat, q_d: &Quat) -> Vector3<f64> {
        let a = paper_law::alpha1(&arr4(q_b), &arr4(q_d), self.k5);
        Vector3::new(a[0], a[1], a[2])
    }

    #[inline]
    fn inertia(&self) -> &[f64; 6] {
        &self.j
    }
}

impl AttitudeController for PaperLaw {
    #[inline]
    fn torque(&mut self, input: &AttitudeInput) -> Vector3<f64> {
        self.tau_b(&input.q_b, &input.w, &input.q_d)
    }

    #[inline]
    fn lyapunov(&self, q_b: &Quat, w: &Vector3<f64>, q_d: &Quat) -> f64 {
        self.v2(q_b, w, q_d)
    }
}
