//! The paper's law, eq. 33 verbatim ([`super::LawKind::Paper`]):
//! `alpha1 = k5 P(q_b)^T Q(conj q_d)^T z1`,
//! `tau_b = w x Jw + [(0.5 + k5 k6) P^T Q^T + k5 J P_dot^T Q^T] z1
//! - [k6 I + 0.5 k5 J P^T Q^T Q P] w`, with `P_dot = P(q_b_dot)`. Its V2 falls
//! only for `q_d = +-[0 0 0 1]` (reports/derivation.md, E33). The code is
//! emitted by `proofs` into [`crate::control::laws::generated::paper_law`].

use super::LawProperties;

emitted_law!(
    /// Eq. 33 with gains k5, k6 and the nominal inertia.
    PaperLaw,
    paper_law
);

/// Hover linearisation: the backstepping default (derivation F1, C2).
impl LawProperties for PaperLaw {
    const BACKSTEPPING: bool = true;
    fn as_backstep(&self) -> Option<&dyn super::BackstepLaw> {
        Some(self)
    }
}
