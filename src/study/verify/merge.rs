//! The merge of `verify --shard` results into one search. A shard file is
//! untrusted: each is checked to be a shard of this search (kind,
//! requirements, space, configuration, horizon, law) and its search record
//! against the problem; after the merge, what the result reports is flown
//! again (the best point, each requirement's worst, every improvement of the
//! best), and `audit` samples per shard picked where no shard writer could
//! predict them.

use super::search::Search;
use super::{Problem, VerifyShard, audit_improvement, audit_sample, check_record};
use crate::control::LawKind;
use crate::params::Scenario;
use crate::spec::SpecSet;
use crate::study::StudyError;
use crate::study::shard::{MergeError, pick_at_random};

/// The merged search and what was flown again to believe it.
#[derive(Debug, Clone)]
pub struct MergedSearch {
    /// The law the shards flew.
    pub law: LawKind,
    /// Their run length (s), if not the mission's.
    pub horizon: Option<f64>,
    /// The merged search.
    pub search: Search,
    /// Shards merged.
    pub shards: usize,
    /// Recorded points flown again (the best and each requirement's worst).
    pub flown: usize,
    /// Samples picked at random and flown again.
    pub audited: usize,
}

/// Why shards do not merge, naming the shard.
#[derive(Debug, thiserror::Error)]
pub enum ShardError {
    /// The shard is not one of this search.
    #[error("{origin}: {message}")]
    Foreign {
        /// The shard (its file).
        origin: String,
        /// What differs.
        message: String,
    },
    /// The shard's record does not hold when checked or flown again.
    #[error("{origin}: refused")]
    Refused {
        /// The shard (its file).
        origin: String,
        /// Why.
        source: Box<StudyError>,
    },
    /// The merge itself, or the problem, failed.
    #[error(transparent)]
    Study(#[from] StudyError),
}

/// Merge `shards` (each with its origin, named in errors) of one search of
/// `specs` on `scenario`, and fly again what the merge reports and `audit`
/// samples per shard picked at random.
pub fn merge_shards(
    scenario: &Scenario,
    specs: &SpecSet,
    shards: &[(String, VerifyShard)],
    audit: usize,
) -> Result<MergedSearch, ShardError> {
    let mut law = None;
    let mut horizon = None;
    let mut scales: Option<Vec<f64>> = None;
    for (origin, s) in shards {
        let foreign = |message: String| ShardError::Foreign { origin: origin.clone(), message };
        let l = s.law_of(scenario, specs).map_err(foreign)?;
        if law.is_some_and(|x| x != l) || (law.is_some() && horizon != s.horizon) {
            return Err(foreign("shards of different laws or horizons do not merge".into()));
        }
        law = Some(l);
        horizon = s.horizon;
        let problem = Problem::new(scenario, specs, l).with_horizon(s.horizon);
        if scales.is_none() {
            problem.check_space()?;
            scales = Some(problem.scales()?);
        }
        let sc = scales.as_deref().unwrap_or_default();
        s.search
            .check_shard(&problem, sc)
            .map_err(|e| ShardError::Refused { origin: origin.clone(), source: Box::new(StudyError::Merge(e)) })?;
    }
    let law = law.ok_or(StudyError::Merge(MergeError::Empty))?;
    let searches: Vec<Search> = shards.iter().map(|(_, s)| s.search.clone()).collect();
    let merged = Search::merge(&searches).map_err(StudyError::Merge)?;
    let problem = Problem::new(scenario, specs, law).with_horizon(horizon);
    // The shard that owns a sample, as errors name it.
    let origin_of = |index: usize| {
        shards.iter().find(|(_, s)| s.search.shard.owns(index)).map_or_else(
            || "(no shard)".to_string(),
            |(o, s)| format!("{o} (shard {}/{})", s.search.shard.index + 1, s.search.shard.count),
        )
    };
    let refused = |origin: String| move |source: StudyError| ShardError::Refused { origin, source: Box::new(source) };
    // What is reported is flown again: the best point and each requirement's worst.
    let mut flown = Vec::new();
    for j in merged.best.iter().chain(&merged.worst) {
        if flown.contains(&j.index) {
            continue;
        }
        flown.push(j.index);
        check_record(&problem, j).map_err(refused(origin_of(j.index)))?;
    }
    // What the records say of the improvements, and of samples picked at random where no one could know which.
    let scales = scales.unwrap_or_default();
    for &(at, o) in &merged.improvements {
        audit_improvement(&problem, &scales, merged.seed, at, o).map_err(refused(origin_of(at.saturating_sub(1))))?;
    }
    let mut audited = 0;
    for (origin, s) in shards {
        for p in pick_at_random(audit, s.search.simulations) {
            audit_sample(&problem, &s.search, p).map_err(refused(origin.clone()))?;
            audited += 1;
        }
    }
    Ok(MergedSearch { law, horizon, search: merged, shards: shards.len(), flown: flown.len(), audited })
}
