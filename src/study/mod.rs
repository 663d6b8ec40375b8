//! Studies built from many runs: the paper's Monte Carlo study and the
//! gain-region sweep, with exactly mergeable statistics. A study builds its
//! runs from a validated scenario ([`crate::params`]) and any
//! [`crate::control::AttitudeDesign`], and returns results that reports render.
//! Each command's whole campaign lives here (`campaign` in [`paper`],
//! [`gain_region`], [`roa`], [`verify`], [`tune`]): the command line parses,
//! runs one, renders it and writes the files; any other caller (a script,
//! the Python binding, a downstream crate) calls the same functions.

pub mod allocation;
pub mod comparison;
pub mod gain_region;
pub mod ipop;
pub mod lag;
pub mod linear;
pub mod margins;
pub mod merge;
pub mod monte_carlo;
pub mod paper;
pub mod roa;
pub mod shard;
pub mod stats;
pub mod summary;
pub mod tracking;
pub mod tune;
pub mod verify;

use thiserror::Error;

use crate::params::ConfigError;
use crate::sim::SimError;
pub use monte_carlo::{RunOutcome, RunRecord, StudyResult, monte_carlo, monte_carlo_with};
pub use shard::{MergeError, Shard};
pub use stats::ExactMoments;

/// What a campaign tells its caller while it runs: a stage starts (its name
/// and its number of steps, 0 when not known in advance), a step is done.
/// Steps may finish on any worker thread. `()` is the silent progress.
pub trait Progress: Sync {
    /// A stage starts: `steps` calls of [`Progress::step`] follow (0: unknown).
    fn stage(&self, name: &str, steps: u64);
    /// One step of the current stage is done.
    fn step(&self);
}

impl Progress for () {
    fn stage(&self, _: &str, _: u64) {}
    fn step(&self) {}
}

/// Why a study stopped. A run that diverges is a result, not an error; these
/// are the failures that make the whole study meaningless (a bad override,
/// a plant or allocator that cannot be built, a refused demand).
#[derive(Debug, Error)]
pub enum StudyError {
    /// An override or a derived value is out of range.
    #[error(transparent)]
    Config(#[from] ConfigError),
    /// One Monte Carlo run failed for a reason other than divergence.
    #[error("run {run} at speed index {speed_index} (seed {seed})")]
    Run {
        /// Index into the mission's speeds.
        speed_index: usize,
        /// Run number at that speed.
        run: usize,
        /// The run's seed.
        seed: u64,
        /// The cause.
        source: SimError,
    },
    /// A verification sample could not be built or failed for a reason other than divergence.
    #[error("verification sample {index} ({point})")]
    Sample {
        /// Index of the sample.
        index: usize,
        /// The point, as `name = value` pairs.
        point: String,
        /// The cause.
        source: Box<dyn std::error::Error + Send + Sync>,
    },
    /// A region-of-attraction problem the method does not cover, or a refused certificate.
    #[error(transparent)]
    Roa(#[from] roa::RoaError),
    /// A specification that does not fit the vehicle.
    #[error(transparent)]
    Spec(#[from] crate::spec::SpecError),
    /// An allocation refused (a demand, a layout or weights it cannot serve).
    #[error("allocation")]
    Allocator(#[from] crate::allocation::AllocationError),
    /// A rotor layout that cannot be built.
    #[error("rotor geometry")]
    Geometry(#[from] crate::allocation::geometry::GeometryError),
    /// A named allocator that cannot be built, or refused a demand.
    #[error("allocator {allocator}")]
    Allocation {
        /// The allocator's name.
        allocator: &'static str,
        /// Why.
        source: crate::allocation::AllocationError,
    },
    /// Shard results that cannot be merged, or do not replay.
    #[error(transparent)]
    Merge(#[from] MergeError),
    /// A search could not be set up (an option the method refuses).
    #[error("{0}")]
    Search(String),
    /// One gain-region run failed for a reason other than divergence.
    #[error("gain-region cell k5 = {k5}, k6 = {k6}, initial condition {label:?}")]
    Cell {
        /// k5 of the cell.
        k5: f64,
        /// k6 of the cell.
        k6: f64,
        /// The initial condition.
        label: &'static str,
        /// The cause.
        source: SimError,
    },
}
