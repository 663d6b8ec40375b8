//! `proofs`: the symbolic side of quadstep.
//!
//! It states section 4.2 of Costa & dos Santos with general symbols, checks
//! every step as an identity modulo the unit-norm constraints ([`steps`]),
//! derives the corrected law and its feed-forward form for a moving desired
//! attitude ([`tracking`]), and emits both laws as plain Rust into
//! `src/control/laws/generated/` ([`generate`]). `cargo run -p proofs --release` rewrites
//! those files and `reports/derivation.md`; `cargo test -p proofs` fails when
//! the checked-in files differ from a fresh derivation.
//!
//! Built on Symbolica (source-available; its free tier is non-commercial and
//! single-threaded). The `quadstep` library does not depend on it.
#![forbid(unsafe_code)]

pub mod codegen;
pub mod generate;
pub mod reduce;
pub mod report;
pub mod steps;
pub mod sym;
pub mod tracking;

/// Every step, in the order of the report: section 4.2 and the corrected and
/// lag-aware laws for a constant q_d ([`steps`]), then for a moving one ([`tracking`]).
pub fn all_steps(c: &steps::Ctx) -> Vec<steps::Step> {
    let mut out = steps::constant_qd_steps(c);
    out.extend(tracking::tracking_steps(c));
    out
}
