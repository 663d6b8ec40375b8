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
    /// A shard of a law this build does not have.
    #[error(
        "law {law:?} is not a built-in law (allowed: {allowed}): shards of a user's own law are merged with the library"
    )]
    NotBuiltin {
        /// The shard's law.
        law: String,
        /// The built-in laws.
        allowed: String,
    },
    /// A shard whose runs per speed the scenario refuses.
    #[error("runs_per_speed = {runs} is not allowed for this study: {reason}")]
    Runs {
        /// The shard's runs per speed.
        runs: usize,
        /// Why the scenario refuses it (the override's message).
        reason: String,
    },
    /// A shard whose fields are impossible for the study it names.
    #[error("damaged, or not a shard of this study")]
    Damaged(#[source] Box<MergeError>),
    /// A shard was flown again and its record differs from the flight.
    #[error("the shard does not replay: flown again, its {0} differ from the file's")]
    DoesNotReplay(&'static str),
    /// A shard's scenario is not the one given.
    #[error("{law} law shards were run with configuration {found} but {origin} hashes to {expected}")]
    OtherConfiguration {
        /// The shard's law.
        law: String,
        /// The hash the shard records.
        found: String,
        /// The scenario given.
        origin: String,
        /// Its hash.
        expected: String,
    },
    /// The laws of a merge were flown with different run counts.
    #[error(
        "the {first} law's shards have {first_runs} runs per speed and the {other} law's {other_runs}: one report compares laws on the same runs"
    )]
    UnequalRuns {
        /// The first law.
        first: String,
        /// Its runs per speed.
        first_runs: usize,
        /// A law with another count.
        other: String,
        /// Its runs per speed.
        other_runs: usize,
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

/// `k` distinct positions below `n` (all of them if `k >= n`), picked where
/// no shard writer can predict them: what an audit flies again.
pub fn pick_at_random(k: usize, n: usize) -> Vec<usize> {
    let mut picked: Vec<usize> = Vec::new();
    while picked.len() < k.min(n) {
        let p = (random_u64() % n as u64) as usize;
        if !picked.contains(&p) {
            picked.push(p);
        }
    }
    picked
}

/// A random number no shard writer can predict (the OS-seeded hasher of the
/// standard library).
fn random_u64() -> u64 {
    use std::hash::{BuildHasher, Hasher};
    let mut h = std::collections::hash_map::RandomState::new().build_hasher();
    h.write_u128(std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).map_or(0, |d| d.as_nanos()));
    h.finish()
}
