//! Slices of a study for a batch scheduler: which runs a shard owns, what its
//! result file is called, and why shard results cannot be merged.

use serde::{Deserialize, Serialize};
use thiserror::Error;

/// A deterministic slice of a study: runs `i` of every `count`-th block.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Shard {
    /// 0-based index, `< count`.
    pub index: usize,
    /// Number of shards, >= 1.
    pub count: usize,
}

impl Shard {
    /// The whole study.
    pub const ALL: Self = Self { index: 0, count: 1 };

    /// Parse `i/N` (1-based `i` as a batch scheduler numbers array tasks: `1/4` .. `4/4`).
    pub fn parse(s: &str) -> Result<Self, String> {
        let (i, n) = s.split_once('/').ok_or_else(|| format!("shard {s:?}: expected i/N, e.g. 3/16"))?;
        let i: usize = i.trim().parse().map_err(|e| format!("shard index {i:?}: {e}"))?;
        let n: usize = n.trim().parse().map_err(|e| format!("shard count {n:?}: {e}"))?;
        if n == 0 || i == 0 || i > n {
            return Err(format!("shard {s:?}: need 1 <= i <= N"));
        }
        Ok(Self { index: i - 1, count: n })
    }

    /// Does this shard own global job number `job`?
    pub fn owns(&self, job: usize) -> bool {
        job % self.count == self.index
    }

    /// How many of the jobs `0..jobs` this shard owns.
    pub fn jobs(&self, jobs: usize) -> usize {
        if self.index >= jobs { 0 } else { (jobs - self.index).div_ceil(self.count) }
    }

    /// The file a Monte Carlo shard's result for `law` is written to: `shard-<i>-of-<N>-<law>.json`.
    pub fn file_name(&self, law: &str) -> String {
        format!("shard-{}-of-{}-{law}.json", self.index + 1, self.count)
    }

    /// The file a verification shard's result for `law` is written to:
    /// `verify-shard-<i>-of-<N>-<law>.json`, never a Monte Carlo shard's name.
    pub fn verify_file_name(&self, law: &str) -> String {
        format!("verify-{}", self.file_name(law))
    }
}

/// Why shard results could not be merged.
#[derive(Debug, Error, PartialEq)]
pub enum MergeError {
    /// Nothing to merge.
    #[error("no shard results given")]
    Empty,
    /// Results from different studies.
    #[error("shard results disagree on {0}: they come from different studies")]
    Mismatch(&'static str),
    /// The same shard twice.
    #[error("shard {0} appears twice")]
    Duplicate(usize),
    /// A field of a shard result is impossible for the study it names.
    #[error("shard result field {field} = {found} is not possible for this study: expected {expected}")]
    Invalid {
        /// The field (JSON path).
        field: String,
        /// What the file holds.
        found: String,
        /// What the study implies.
        expected: String,
    },
    /// Some shards of a verification search are missing.
    #[error("shards {missing} of {count} are missing")]
    Missing {
        /// The missing shards, 1-based, comma separated.
        missing: String,
        /// Shards in the search.
        count: usize,
    },
    /// Some shards of a study are missing.
    #[error("{law} law: shards {missing} of {count} are missing")]
    Incomplete {
        /// The law of the incomplete study.
        law: String,
        /// The missing shards, 1-based, comma separated.
        missing: String,
        /// Shards in the study.
        count: usize,
    },
}
