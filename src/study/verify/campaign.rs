//! The verification campaign of `quadstep report verification`: per law,
//! repeated falsification trials of every method (the falsification
//! competition's metrics), one full-budget CMA-ES search for the lowest
//! robustness with its counterexample shrunk and written as a replayable
//! scenario, and an independent random sample for the statistical bound and
//! the robustness distribution.

use super::search::{Method, Search, Stop, falsify, trials};
use super::shrink::{Shrunk, shrink};
use super::{Judged, Problem, counterexample_toml};
use crate::control::LawKind;
use crate::params::Scenario;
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

/// What the campaign found for one law.
#[derive(Debug, Clone)]
pub struct LawCampaign {
    /// The law.
    pub law: LawKind,
    /// Each requirement's scale in the search objective (its nominal robustness).
    pub scales: Vec<f64>,
    /// Per method, its trials (each stopped at its first counterexample).
    pub trials: Vec<(Method, Vec<Search>)>,
    /// The full-budget CMA-ES search for the lowest robustness.
    pub search: Search,
    /// The lowest point of all this law's searches, if it is a counterexample:
    /// the method that found it, the point, and the point shrunk toward nominal.
    pub shrunk: Option<(Method, Judged, Shrunk)>,
    /// The shrunk counterexample's scenario file.
    pub counterexample: Option<String>,
    /// The independent random sample.
    pub sampling: Search,
}

/// Run the campaign for each law; `progress(done)` is called with the
/// number of simulations flown so far, roughly.
pub fn campaign(
    scenario: &Scenario,
    specs: &SpecSet,
    laws: &[LawKind],
    s: &Settings,
    cex_name: &dyn Fn(LawKind) -> String,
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
        // The lowest point any search of this law flew.
        let lowest = t
            .iter()
            .flat_map(|(_, ts)| ts.iter())
            .chain([&search, &sampling])
            .filter(|x| x.best.is_some())
            .min_by(|a, b| a.best_objective.total_cmp(&b.best_objective));
        let (shrunk, counterexample) = match lowest.and_then(|x| x.best.as_ref().map(|b| (x, b))) {
            Some((from, b)) if b.violates() => {
                let sh = shrink(&problem, b, s.shrink_steps)?;
                let name = cex_name(law);
                let header = format!(
                    "Counterexample for the {} law, found by a {} search (simulation {} of {}, seed {}) and shrunk \
                     toward the nominal scenario\n({} more simulations); written by `quadstep report verification`.\n\
                     Point: {}\nBreaks: {}\nReplay: quadstep simulate --scenario {name}",
                    law.name(),
                    from.method.name(),
                    b.index + 1,
                    from.simulations,
                    from.seed,
                    sh.simulations,
                    sh.judged.point,
                    sh.judged.broken(specs).join(", "),
                );
                let text = counterexample_toml(&problem, &sh.judged, &header)?;
                (Some((from.method, b.clone(), sh)), Some(text))
            }
            _ => (None, None),
        };
        out.push(LawCampaign { law, scales, trials: t, search, shrunk, counterexample, sampling });
    }
    Ok(out)
}
