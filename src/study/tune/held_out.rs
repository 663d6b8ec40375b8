//! The held-out judgement of a gain vector: scenarios drawn with another
//! seed than the tuning scenarios, searched at random (independent samples,
//! so a Clopper-Pearson bound) and by CMA-ES falsification.

use serde::{Deserialize, Serialize};

use super::TuneSpace;
use crate::params::Scenario;
use crate::study::StudyError;
use crate::study::shard::Shard;
use crate::study::verify::{self, Judged, Method, Problem, Search, Stop};

/// The held-out judgement of one gain vector.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct HeldOut {
    /// The nominal mission.
    pub nominal: Judged,
    /// A random search over the space (independent samples).
    pub random: Search,
    /// A CMA-ES falsification over the space, stopping at its first counterexample.
    pub cmaes: Search,
}

impl HeldOut {
    /// Per requirement, the lowest robustness over the nominal mission and both searches (file units).
    pub fn worst(&self) -> Vec<f64> {
        (0..self.nominal.robustness.len())
            .map(|r| {
                let mut low = self.nominal.robustness[r];
                for s in [&self.random, &self.cmaes] {
                    if let Some(w) = s.worst.get(r) {
                        low = low.min(w.robustness[r]);
                    }
                }
                low
            })
            .collect()
    }
}

/// The held-out seed of a tune seeded `seed`: another stream than the
/// tuning scenarios' and the optimiser's.
pub fn held_out_seed(seed: u64) -> u64 {
    crate::sim::seed::run_seed(seed, 12, 0)
}

/// Judge `scenario`'s gains (the input's or a tuned scenario's) on `space`
/// with held-out scenarios: the nominal mission, `random_budget` random
/// samples and a CMA-ES falsification of `cmaes_budget` simulations, seeded
/// `seed` ([`held_out_seed`] of the tune's seed), normalised by `scales`.
pub fn held_out(
    space: &TuneSpace,
    scenario: &Scenario,
    scales: &[f64],
    random_budget: usize,
    cmaes_budget: usize,
    seed: u64,
    progress: &(dyn Fn() + Sync),
) -> Result<HeldOut, StudyError> {
    let problem = Problem::new(scenario, &space.specs, space.law).with_horizon(space.horizon);
    let nominal = problem.judge(0, problem.nominal_point())?;
    let random =
        verify::falsify(&problem, scales, Method::Random, random_budget, seed, Stop::Never, Shard::ALL, progress)?;
    let cmaes =
        verify::falsify(&problem, scales, Method::Cmaes, cmaes_budget, seed, Stop::AtFirst, Shard::ALL, progress)?;
    Ok(HeldOut { nominal, random, cmaes })
}
