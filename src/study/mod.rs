//! Studies built from many runs: the paper's Monte Carlo study and the
//! gain-region sweep, with exactly mergeable statistics.

pub mod gain_region;
pub mod linear;
pub mod monte_carlo;
pub mod stats;

pub use monte_carlo::{RunOutcome, RunRecord, Shard, StudyResult, monte_carlo};
pub use stats::ExactMoments;
