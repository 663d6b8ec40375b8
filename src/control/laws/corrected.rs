//! The corrected backstepping law, derived and proved in `proofs/`
//! ([`super::LawKind::Corrected`]): with `eps = S(q_b)^T q_d` (the
//! body-frame attitude error), `alpha1 = -k5 eps`,
//! `tau_b = w x Jw - (0.5 + k5 k6) eps - k6 w - k5 J eps_dot`,
//! `eps_dot = S(q_b_dot)^T q_d`. It gives `V2_dot = -k5/2 |eps|^2 - k6 |z2|^2`
//! for any constant `q_d` (reports/derivation.md, C1-C7). The code is emitted
//! by `proofs` into [`crate::control::laws::generated::corrected_law`].

use nalgebra::{Matrix3, Vector3};

use super::{BackstepLaw, LawProperties, arr3, arr4, inertia_entries};
use crate::control::laws::generated::corrected_law;
use crate::control::{AttitudeController, AttitudeInput};
use crate::quat::Quat;

/// The corrected law with gains k5, k6 and the nominal inertia.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CorrectedLaw {
    /// k5 > 0 (scales alpha1).
    pub k5: f64,
    /// k6 > 0 (damps z2).
    pub k6: f64,
    /// Nominal inertia entries `[Jxx, Jyy, Jzz, Jxy, Jxz, Jyz]` (kg m^2, body).
    pub j: [f64; 6],
}

impl CorrectedLaw {
    /// The law with gains `k5`, `k6` and nominal inertia `j` (kg m^2, body).
    pub fn new(k5: f64, k6: f64, j: &Matrix3<f64>) -> Self {
        Self { k5, k6, j: inertia_entries(j) }
    }
}

/// Hover linearisation: the backstepping default (derivation F1, C2).
impl LawProperties for CorrectedLaw {}

impl BackstepLaw for CorrectedLaw {
    #[inline]
    fn tau_b(&self, q_b: &Quat, w: &Vector3<f64>, q_d: &Quat) -> Vector3<f64> {
        let t = corrected_law::tau_b(&arr4(q_b), &arr4(q_d), &arr3(w), &self.j, self.k5, self.k6);
        Vector3::new(t[0], t[1], t[2])
    }

    #[inline]
    fn alpha1(&self, q_b: &Quat, q_d: &Quat) -> Vector3<f64> {
        let a = corrected_law::alpha1(&arr4(q_b), &arr4(q_d), self.k5);
        Vector3::new(a[0], a[1], a[2])
    }

    #[inline]
    fn inertia(&self) -> &[f64; 6] {
        &self.j
    }
}

impl AttitudeController for CorrectedLaw {
    #[inline]
    fn torque(&mut self, input: &AttitudeInput) -> Vector3<f64> {
        self.tau_b(&input.q_b, &input.w, &input.q_d)
    }

    #[inline]
    fn lyapunov(&self, q_b: &Quat, w: &Vector3<f64>, q_d: &Quat) -> f64 {
        self.v2(q_b, w, q_d)
    }
}
