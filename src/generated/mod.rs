//! Code emitted by `proofs` (TEMPORARY: delegates to the reference until the generator lands).
#![allow(missing_docs)]
pub mod paper_law {
    pub use crate::control::reference::{paper_alpha1 as alpha1, paper_tau_b as tau_b};
}
pub mod corrected_law {
    pub use crate::control::reference::{corrected_alpha1 as alpha1, corrected_tau_b as tau_b};
}
