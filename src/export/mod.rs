//! Export a law for firmware (issue 33): `quadstep export` writes a
//! self-contained controller for one built-in law with the scenario's gains
//! and nominal inertia.
//!
//! For the backstepping laws (paper, corrected, lag-aware) the law's
//! arithmetic is not re-typed: it is the C the `proofs` crate printed from
//! the same symbolic derivation as the Rust law
//! ([`crate::control::generated`], `quadstep_laws.h` beside it), embedded as
//! it is; only the wrapper (input checks, the sign of `q_d`, the sum of the
//! feed-forward terms) is written here, and it mirrors the simulator's. The
//! peer laws (SE(3), PX4, INDI) are hand-written Rust with no derivation to
//! print: their C is a port of that Rust, operation for operation
//! (`peers.c`, `se3.c`, `px4.c`, `indi.c`), held to it by the
//! software-in-the-loop test.
//!
//! Built so far: C99 for every built-in law: the attitude law (torque out;
//! the lag-aware law's torque rate; PX4's and INDI's memory between steps in
//! a caller-owned struct), the position loop (eqs. 18-25, thrust and q_d
//! out), the vehicle's allocator (the exact bounded QP: its tables computed
//! here by the Rust solver of each precision, its per-solve algorithm
//! `allocator.c`, a port of crates/alloc/src/exact.rs; for the lag-aware law
//! also the rate allocator) and one whole control step over them. Not yet:
//! the desired rates for the feed-forward. In no_std Rust (`rust.rs`) every
//! built-in law, the allocators being quadstep-alloc's own (the rate
//! allocator of the lag-aware law included), vendored.

mod allocator;
mod c;
mod parts;
mod peers;
mod rust;

use thiserror::Error;

use crate::control::LawKind;
use crate::params::Scenario;
use crate::report::ReportFile;

pub use c::c_files;
pub use rust::{RUST_EXPORTABLE, rust_files};

/// The language of an export.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[cfg_attr(feature = "cli", derive(clap::ValueEnum))]
pub enum Language {
    /// C99: one header and one source file, `float` or `double` by `QS_REAL`.
    C,
    /// A no_std Rust crate generic over `f32`/`f64`, with quadstep-alloc vendored.
    Rust,
}

impl Language {
    /// The name `--lang` takes.
    pub fn name(self) -> &'static str {
        match self {
            Language::C => "c",
            Language::Rust => "rust",
        }
    }
}

/// Why an export was refused.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum ExportError {
    /// The law has no exporter.
    #[error("law {law} cannot be exported: exportable laws are {allowed}")]
    Law {
        /// The law asked for.
        law: &'static str,
        /// The laws that can be.
        allowed: String,
    },
    /// The law has no exporter in this language yet.
    #[error(
        "law {law} cannot be exported as {language} yet: --lang {language} writes {allowed} (--lang c writes every law)"
    )]
    Language {
        /// The law asked for.
        law: &'static str,
        /// The language asked for.
        language: &'static str,
        /// The laws it writes.
        allowed: String,
    },
    /// The scenario's allocator cannot be exported.
    #[error("the allocator cannot be exported: {0}")]
    Allocator(String),
}

/// The laws [`export`] writes.
pub const EXPORTABLE: [LawKind; 6] = LawKind::ALL;

/// The names of the laws [`export`] writes, comma-separated.
fn allowed() -> String {
    EXPORTABLE.iter().map(|l| l.name()).collect::<Vec<_>>().join(", ")
}

/// The files of `law`'s controller in `language`, with `scenario`'s gains
/// and nominal inertia; `command` is the command line recorded in them.
pub fn export(
    scenario: &Scenario,
    law: LawKind,
    language: Language,
    command: &str,
) -> Result<Vec<ReportFile>, ExportError> {
    if !EXPORTABLE.contains(&law) {
        return Err(ExportError::Law { law: law.name(), allowed: allowed() });
    }
    match language {
        Language::C => c_files(scenario, law, command),
        Language::Rust => rust_files(scenario, law, command),
    }
}
