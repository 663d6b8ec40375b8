//! The corrected backstepping law, derived and proved in `proofs/`
//! ([`super::LawKind::Corrected`]): with `eps = S(q_b)^T q_d` (the
//! body-frame attitude error), `alpha1 = -k5 eps`,
//! `tau_b = w x Jw - (0.5 + k5 k6) eps - k6 w - k5 J eps_dot`,
//! `eps_dot = S(q_b_dot)^T q_d`. It gives `V2_dot = -k5/2 |eps|^2 - k6 |z2|^2`
//! for any constant `q_d` (reports/derivation.md, C1-C7). The code is emitted
//! by `proofs` into [`crate::control::laws::generated::corrected_law`].

use super::LawProperties;

emitted_law!(
    /// The corrected law with gains k5, k6 and the nominal inertia.
    CorrectedLaw,
    corrected_law
);

/// Hover linearisation: the backstepping default (derivation F1, C2).
impl LawProperties for CorrectedLaw {
    const BACKSTEPPING: bool = true;
    fn as_backstep(&self) -> Option<&dyn super::BackstepLaw> {
        Some(self)
    }
}
