//! What the C exporters of the backstepping laws (c.rs) and of the peer laws
//! (peers.rs) share: the law-dependent parts of an export and how a number
//! is written, so that c.rs uses peers.rs and not the other way round.

/// A number as a C (and Rust) literal that reads back to the same `f64`.
pub(super) fn lit(x: f64) -> String {
    let s = format!("{x:?}");
    if s.contains(['.', 'e', 'E']) { s } else { format!("{s}.0") }
}

/// The parts of an export that depend on the law: the parameter struct and
/// its initialiser, the law's declarations, the output of one step and the
/// control step's declaration, and their definitions.
pub(super) struct LawParts {
    pub(super) params_block: String,
    pub(super) law_decl: String,
    pub(super) output_block: String,
    pub(super) law_source: String,
    pub(super) control_source: String,
}
