//! The verification campaign of `quadstep report verification`: per
//! allocator and law (the allocator a dimension of the report, so that what
//! it does under saturation shows apart from the law),
//! repeated falsification trials of every method (the falsification
//! competition's metrics), one full-budget CMA-ES search for the lowest
//! robustness with its counterexample shrunk and written as a replayable
//! scenario, and an independent random sample for the statistical bound and
//! the robustness distribution.

use super::search::{Method, Search, Stop, falsify, trials};
use super::shrink::{Shrunk, shrink_requirement};
use super::{Judged, Problem, counterexample_toml};
use crate::allocation::AllocatorKind;
use crate::control::LawKind;
use crate::params::{Override, Scenario};
use crate::spec::SpecSet;
use crate::study::StudyError;
use crate::study::shard::Shard;

/// The sizes of a campaign.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Settings {
    /// Independent trials per method and law.
    pub trials: usize,
    /// Simulations per trial, and of the full CMA-ES search.
    pub budget: usize,
    /// Independent random samples for the bound.
    pub samples: usize,
    /// Campaign seed.
    pub seed: u64,
    /// Confidence of the bound.
    pub confidence: f64,
    /// Bisection steps per coordinate when shrinking.
    pub shrink_steps: usize,
    /// Run length (s), if not the whole mission.
    pub horizon: Option<f64>,
}

impl Default for Settings {
    /// 20 trials of 200 simulations per method, 10,000 samples, 99 %.
    fn default() -> Self {
        Self { trials: 20, budget: 200, samples: 10_000, seed: 1, confidence: 0.99, shrink_steps: 8, horizon: None }
    }
}

/// What the campaign found for one law with one allocator.
#[derive(Debug, Clone)]
pub struct LawCampaign {
    /// The law.
    pub law: LawKind,
    /// The allocator it flew with.
    pub allocator: AllocatorKind,
    /// Each requirement's scale in the search objective (its nominal robustness).
    pub scales: Vec<f64>,
    /// Per method, its trials (each stopped at its first counterexample).
    pub trials: Vec<(Method, Vec<Search>)>,
    /// The full-budget CMA-ES search for the lowest robustness.
    pub search: Search,
    /// The independent random sample.
    pub sampling: Search,
    /// Per requirement (spec file order): its lowest point over all searches.
    pub requirements: Vec<Lowest>,
}

/// A requirement's lowest point over all of a law's searches.
#[derive(Debug, Clone)]
pub struct Lowest {
    /// The method of the search that flew it.
    pub method: Method,
    /// The point.
    pub found: Judged,
    /// If it violates the requirement: shrunk toward nominal while it still does.
    pub counterexample: Option<Counterexample>,
}

/// A shrunk counterexample to one requirement and its scenario file.
#[derive(Debug, Clone)]
pub struct Counterexample {
    /// The shrunk point, judged.
    pub shrunk: Shrunk,
    /// File name given by the caller.
    pub file_name: String,
    /// The scenario file's text.
    pub toml: String,
}

impl LawCampaign {
    /// `"corrected law, allocator exact"`.
    pub fn label(&self) -> String {
        format!("{} law, allocator {}", self.law.name(), self.allocator.name())
    }

    /// `"corrected-exact"`: the stem of this campaign's file names.
    pub fn stem(&self) -> String {
        format!("{}-{}", self.law.name(), self.allocator.name())
    }
}

/// What a verification campaign flew, with its wall time and threads.
#[derive(Debug, Clone)]
pub struct VerificationStudy {
    /// One campaign per (allocator, law), allocators outer.
    pub results: Vec<LawCampaign>,
    /// Wall time of the whole campaign (s).
    pub wall_seconds: f64,
    /// Worker threads it ran on.
    pub threads: usize,
}

/// Run the campaign for each allocator and law (allocators outer, every
/// allocator on the same seeds); `progress(done)` is called with the number
/// of simulations flown so far, roughly.
pub fn campaign(
    scenario: &Scenario,
    specs: &SpecSet,
    allocators: &[AllocatorKind],
    laws: &[LawKind],
    s: &Settings,
    cex_name: &dyn Fn(LawKind, AllocatorKind, &str) -> String,
    progress: &(dyn Fn() + Sync),
) -> Result<VerificationStudy, StudyError> {
    let start = std::time::Instant::now();
    let mut out = Vec::new();
    for &allocator in allocators {
        let sc = scenario.with(&[Override::Allocator(allocator)])?;
        out.extend(law_campaigns(&sc, specs, allocator, laws, s, cex_name, progress)?);
    }
    Ok(VerificationStudy {
        results: out,
        wall_seconds: start.elapsed().as_secs_f64(),
        threads: rayon::current_num_threads(),
    })
}

/// The campaigns of one allocator.
fn law_campaigns(
    scenario: &Scenario,
    specs: &SpecSet,
    allocator: AllocatorKind,
    laws: &[LawKind],
    s: &Settings,
    cex_name: &dyn Fn(LawKind, AllocatorKind, &str) -> String,
    progress: &(dyn Fn() + Sync),
) -> Result<Vec<LawCampaign>, StudyError> {
    let mut out = Vec::new();
    for &law in laws {
        let problem = Problem::new(scenario, specs, law).with_horizon(s.horizon);
        let scales = problem.scales()?;
        let mut t = Vec::new();
        for (k, m) in Method::ALL.into_iter().enumerate() {
            let seed = crate::sim::seed::run_seed(s.seed, 10 + k, 0);
            t.push((m, trials(&problem, &scales, m, s.budget, s.trials, seed, progress)?));
        }
        let search = falsify(
            &problem,
            &scales,
            Method::Cmaes,
            s.budget,
            crate::sim::seed::run_seed(s.seed, 20, 0),
            Stop::Never,
            Shard::ALL,
            progress,
        )?;
        let sampling = falsify(
            &problem,
            &scales,
            Method::Random,
            s.samples,
            crate::sim::seed::run_seed(s.seed, 30, 0),
            Stop::Never,
            Shard::ALL,
            progress,
        )?;
        // Per requirement: the lowest point any search of this law flew
        // (first in the order full search, samples, trials on a tie).
        let all: Vec<&Search> =
            [&search, &sampling].into_iter().chain(t.iter().flat_map(|(_, ts)| ts.iter())).collect();
        let mut requirements = Vec::new();
        for (r, q) in specs.requirements.iter().enumerate() {
            let Some((from, found)) = all
                .iter()
                .filter_map(|x| x.worst.get(r).map(|j| (*x, j)))
                .reduce(|a, b| if b.1.robustness[r] < a.1.robustness[r] { b } else { a })
            else {
                continue;
            };
            let counterexample = if found.robustness[r] > 0.0 {
                None
            } else {
                let shrunk = shrink_requirement(&problem, found, r, s.shrink_steps)?;
                let name = cex_name(law, allocator, &q.name);
                let header = format!(
                    "Counterexample to requirement {:?} ({}) for the {} law with allocator {}: the lowest point a {} \
                     search flew\n\
                     (simulation {} of {}, seed {}), shrunk toward the nominal scenario in {} more simulations;\n\
                     written by `quadstep report verification`.\nPoint: {}\nBreaks: {}\n\
                     Replay: quadstep simulate --scenario <this file>",
                    q.name,
                    q.text,
                    law.name(),
                    allocator.name(),
                    from.method.name(),
                    found.index + 1,
                    from.simulations,
                    from.seed,
                    shrunk.simulations,
                    shrunk.judged.point,
                    shrunk.judged.broken(specs).join(", "),
                );
                let text = counterexample_toml(&problem, &shrunk.judged, &header)?;
                Some(Counterexample { shrunk, file_name: name, toml: text })
            };
            requirements.push(Lowest { method: from.method, found: found.clone(), counterexample });
        }
        out.push(LawCampaign { law, allocator, scales, trials: t, search, sampling, requirements });
    }
    Ok(out)
}
