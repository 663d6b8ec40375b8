//! The paper's study as `quadstep monte-carlo` runs it: the Monte Carlo
//! study ([`super::monte_carlo`]) for each law asked for, on the same seeds,
//! and, when the study is whole and the corrected law is among the laws,
//! the lag study ([`super::lag`]) that finds where the motor lag bites, and
//! the tracking study ([`super::tracking`]): the laws on the min-snap
//! trajectory, with and without their feed-forward.
//! `quadstep monte-carlo` runs this campaign; any other caller can too.

use super::lag::{LagStudy, lag_study};
use super::monte_carlo::{StudyResult, monte_carlo};
use super::shard::Shard;
use super::tracking::{TrackingStudy, tracking_study};
use super::{Progress, StudyError};
use crate::control::LawKind;
use crate::params::{Override, Scenario};

/// What the campaign flew.
#[derive(Debug, Clone)]
pub struct Campaign {
    /// One result per law, in the order asked for (a shard's part with a shard).
    pub results: Vec<StudyResult>,
    /// The lag study: run with a whole study whose laws include the corrected law.
    pub lag: Option<LagStudy>,
    /// The tracking study: run with a whole study.
    pub tracking: Option<TrackingStudy>,
}

/// The laws of `laws`, each once, in the order given.
pub fn distinct(laws: &[LawKind]) -> Vec<LawKind> {
    let mut out: Vec<LawKind> = Vec::new();
    for &l in laws {
        if !out.contains(&l) {
            out.push(l);
        }
    }
    out
}

/// Fly the study of `base` for each of `laws` (each once, in the order
/// given), only the runs `shard` owns when one is given; a whole study with
/// the corrected law among `laws` adds the lag study, and every whole study
/// the tracking study. `progress` gets one stage per law (named by it, its
/// runs as steps), a `lag study` stage and the tracking study's stages.
pub fn campaign(
    base: &Scenario,
    laws: &[LawKind],
    shard: Option<Shard>,
    progress: &dyn Progress,
) -> Result<Campaign, StudyError> {
    let laws = distinct(laws);
    if laws.is_empty() {
        return Err(StudyError::Search("no laws given: name at least one".into()));
    }
    if shard.is_none() {
        super::tracking::check(base, &laws)?;
    }
    let part = shard.unwrap_or(Shard::ALL);
    let mut results = Vec::new();
    for &law in &laws {
        let sc = base.with(&[Override::Law(law)])?;
        let total = (0..sc.mission().speeds.len() * sc.monte_carlo().runs).filter(|j| part.owns(*j)).count();
        progress.stage(law.name(), total as u64);
        results.push(monte_carlo(&sc, part, &|| progress.step())?);
    }
    let lag = if shard.is_none() && laws.contains(&LawKind::Corrected) {
        progress.stage("lag study", 0);
        Some(lag_study(base, &laws, &|| progress.step())?)
    } else {
        None
    };
    let tracking = if shard.is_none() { Some(tracking_study(base, &laws, progress)?) } else { None };
    Ok(Campaign { results, lag, tracking })
}
