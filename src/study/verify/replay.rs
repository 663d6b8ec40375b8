//! Counterexamples as scenario files, and their replay.
//!
//! A counterexample file is the point's complete scenario
//! ([`super::Problem::scenario_of`]: the base scenario with the point's
//! values and a `[flight]` table) plus a `[replay]` table with each
//! requirement's formula and the robustness it was judged to have. TOML
//! writes an f64 with every bit, so `quadstep simulate --scenario` flies
//! the same run and compares the robustness to the bit.

use super::{Judged, Problem, fly};
use crate::params::Scenario;
use crate::params::file::{ReplayFile, ReplayRequirement};
use crate::spec::{SpecError, SpecSet};
use crate::study::StudyError;

/// The text of the counterexample file of `judged`: `header` (each line
/// written as a TOML comment), then the scenario with its `[flight]` and
/// `[replay]` tables.
pub fn counterexample_toml(problem: &Problem, judged: &Judged, header: &str) -> Result<String, StudyError> {
    let mut sc = problem.scenario_of(&judged.point)?.source().clone();
    sc.replay = Some(ReplayFile {
        requirement: problem
            .specs
            .requirements
            .iter()
            .zip(&judged.robustness)
            .map(|(r, &rho)| ReplayRequirement { name: r.name.clone(), formula: r.text.clone(), robustness: rho })
            .collect(),
    });
    let body = toml::to_string(&sc).map_err(|e| StudyError::Search(format!("writing the counterexample: {e}")))?;
    let mut text: String = header.lines().map(|l| format!("# {l}\n").replace("# \n", "#\n")).collect();
    text.push('\n');
    text.push_str(&body);
    Ok(text)
}

/// One requirement of a replay: the robustness recorded in the file and the
/// one the replay computed.
#[derive(Debug, Clone, PartialEq)]
pub struct Replayed {
    /// Requirement name.
    pub name: String,
    /// Recorded robustness.
    pub recorded: f64,
    /// Replayed robustness.
    pub replayed: f64,
}

impl Replayed {
    /// Whether the two agree to the bit (NaN with NaN counts as agreeing).
    pub fn identical(&self) -> bool {
        self.recorded.to_bits() == self.replayed.to_bits() || (self.recorded.is_nan() && self.replayed.is_nan())
    }
}

/// Why a scenario cannot be replayed.
#[derive(Debug, thiserror::Error)]
pub enum ReplayError {
    /// No `[flight]` table.
    #[error(
        "{0}: no [flight] table: a replayable scenario names its speed, seed and initial state (quadstep verify writes one)"
    )]
    NoFlight(String),
    /// The `[replay]` requirements do not parse.
    #[error(transparent)]
    Spec(#[from] SpecError),
    /// The run could not be flown.
    #[error("{origin}: {source}")]
    Run {
        /// The file.
        origin: String,
        /// Why.
        source: Box<dyn std::error::Error + Send + Sync>,
    },
}

/// The requirements of the `[replay]` table of `sc` as a specification set
/// (`None` without such a table): what a replay judges its flight by.
pub fn replay_specs(sc: &Scenario) -> Result<Option<SpecSet>, SpecError> {
    let Some(r) = &sc.source().replay else { return Ok(None) };
    SpecSet::from_requirements(
        &format!("{} [replay]", sc.origin()),
        r.requirement.iter().map(|q| (q.name.clone(), q.formula.clone(), String::new())),
    )
    .map(Some)
}

/// The robustness of each `[replay]` requirement of `sc` as recorded beside
/// `replayed`, the values a flight of its `[flight]` computed for
/// [`replay_specs`] (in that order; none without a `[replay]` table).
pub fn compare(sc: &Scenario, replayed: &[f64]) -> Vec<Replayed> {
    let Some(r) = &sc.source().replay else { return Vec::new() };
    r.requirement
        .iter()
        .zip(replayed)
        .map(|(q, &replayed)| Replayed { name: q.name.clone(), recorded: q.robustness, replayed })
        .collect()
}

/// Fly the `[flight]` of `sc` and recompute the robustness of every
/// requirement of its `[replay]` table (none if it has no such table).
pub fn replay(sc: &Scenario) -> Result<Vec<Replayed>, ReplayError> {
    if sc.flight().is_none() {
        return Err(ReplayError::NoFlight(sc.origin().to_string()));
    }
    let Some(specs) = replay_specs(sc)? else { return Ok(Vec::new()) };
    let (robustness, _, _) =
        fly(sc, &specs).map_err(|source| ReplayError::Run { origin: sc.origin().into(), source })?;
    Ok(compare(sc, &robustness))
}
