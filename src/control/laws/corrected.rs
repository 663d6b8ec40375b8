//! The corrected backstepping law, derived and proved in `proofs/`
//! ([`super::LawKind::Corrected`]): with `eps = S(q_b)^T q_d` (the
//! body-frame attitude error), `alpha1 = -k5 eps`,
//! `tau_b = w x Jw - (0.5 + k5 k6) eps - k6 w - k5 J eps_dot`,
//! `eps_dot = S(q_b_dot)^T q_d`. It gives `V2_dot = -k5/2 |eps|^2 - k6 |z2|^2`
//! for any constant `q_d` (reports/derivation.md, C1-C7). The code is emitted
//! by `proofs` into [`crate::control::laws::generated::corrected_law`].
//!
//! For a moving `q_d` (the input's [`crate::control::AttitudeInput::rates`]
//! given) it adds the feed-forward terms `tau_ff = k6 w_r + J w_r_dot -
//! k5 J S(q_b)^T q_d_dot` (`w_r = D(q_b) D(q_d)^T w_d`, the desired rate in
//! body axes): then `alpha1 = w_r - k5 eps` and `V2_dot = -k5/2 |eps|^2 - k6
//! |z2|^2` still holds (derivation T3-T6), provided the rates are those of
//! the `q_d` it is given.

use nalgebra::Vector3;

use super::{LawProperties, arr3, arr4};
use crate::control::laws::generated::corrected_law;
use crate::control::{AttitudeInput, DesiredRates};

emitted_law!(
    /// The corrected law with gains k5, k6 and the nominal inertia.
    CorrectedLaw,
    corrected_law,
    feed_forward = feed_forward_torque
);

impl CorrectedLaw {
    /// The feed-forward terms `k6 w_r + J w_r_dot - k5 J S(q_b)^T q_d_dot`
    /// (N m, body; derivation T6) for the desired attitude's rates `r`.
    #[inline]
    pub fn feed_forward_torque(&self, input: &AttitudeInput, r: &DesiredRates) -> Vector3<f64> {
        let f = corrected_law::tau_ff(
            &arr4(&input.q_b),
            &arr4(&input.q_d),
            &arr3(&input.w),
            &arr3(&r.w_d),
            &arr3(&r.w_d_dot),
            &self.j,
            self.k5,
            self.k6,
        );
        Vector3::new(f[0], f[1], f[2])
    }
}

/// Hover linearisation: the backstepping default (derivation F1, C2).
impl LawProperties for CorrectedLaw {
    const BACKSTEPPING: bool = true;
    const FEED_FORWARD: bool = true;
    fn as_backstep(&self) -> Option<&dyn super::BackstepLaw> {
        Some(self)
    }
}
