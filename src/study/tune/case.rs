//! One case of the tuning report: tune a law for one motor lag, judge the
//! input and the tuned gains on the same held-out scenarios, fly the paper's
//! Monte Carlo study with both, and sweep the gain region around the tuned
//! gains (the heatmap the tuned point sits on).

use serde::{Deserialize, Serialize};

use super::{Gain, HeldOut, TuneOptions, TuneSpace, Tuned, held_out, held_out_seed, tune};
use crate::control::LawKind;
use crate::params::Scenario;
use crate::spec::SpecSet;
use crate::study::gain_region::{self, Sweep};
use crate::study::shard::Shard;
use crate::study::{StudyError, StudyResult, monte_carlo};

/// Everything the report shows for one (law, motor lag).
#[derive(Debug, Clone)]
pub struct TuningCase {
    /// The space tuned over (the input scenario with the law and lag written in).
    pub space: TuneSpace,
    /// The tune.
    pub tuned: Tuned,
    /// The tuned scenario (the space's scenario with the tuned gains).
    pub tuned_scenario: Scenario,
    /// The input gains on the held-out scenarios.
    pub held_input: HeldOut,
    /// The tuned gains on the same held-out scenarios.
    pub held_tuned: HeldOut,
    /// The Monte Carlo study with the input gains.
    pub mc_input: StudyResult,
    /// The Monte Carlo study with the tuned gains.
    pub mc_tuned: StudyResult,
    /// The gain-region sweep over (k5, k6) with the tuned scenario's other gains.
    pub sweep: Sweep,
}

/// Budgets of the held-out judgement.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct HeldOutBudget {
    /// Random samples per gain vector.
    pub random: usize,
    /// CMA-ES falsification simulations per gain vector.
    pub cmaes: usize,
}

/// Tune `law` at motor lag `tau_m` (s) on `scenario` against `specs` with
/// `options`, and judge the result ([`TuningCase`]). `progress` is called
/// once per gain evaluation, held-out simulation, Monte Carlo run and sweep cell.
pub fn tuning_case(
    scenario: &Scenario,
    specs: &SpecSet,
    law: LawKind,
    tau_m: f64,
    options: &TuneOptions,
    budget: HeldOutBudget,
    progress: &(dyn Fn() + Sync),
) -> Result<TuningCase, StudyError> {
    let space = TuneSpace::new(scenario, specs, law, Some(tau_m), None, None)?;
    let tuned = tune(&space, options, progress)?;
    let tuned_scenario = space.scenario.with(&tuned.overrides())?;
    let seed = held_out_seed(options.seed);
    let held_input = held_out(&space, &space.scenario, &tuned.scales, budget.random, budget.cmaes, seed, progress)?;
    let held_tuned = held_out(&space, &tuned_scenario, &tuned.scales, budget.random, budget.cmaes, seed, progress)?;
    let mc_input = monte_carlo(&space.scenario, Shard::ALL, progress)?;
    let mc_tuned = monte_carlo(&tuned_scenario, Shard::ALL, progress)?;
    let sweep = gain_region::sweep(&tuned_scenario, &law, tau_m, progress)?;
    Ok(TuningCase { space, tuned, tuned_scenario, held_input, held_tuned, mc_input, mc_tuned, sweep })
}

/// The cases of `quadstep report tuning`, with the wall time and threads.
#[derive(Debug, Clone)]
pub struct TuningStudy {
    /// One case per (law, tau_m), laws outer.
    pub cases: Vec<TuningCase>,
    /// Wall time of the whole study (s).
    pub wall_seconds: f64,
    /// Worker threads it ran on.
    pub threads: usize,
}

/// Tune and judge every law of `laws` at every motor lag of `taus` (s)
/// ([`tuning_case`]), each law over its default ranges on `scenario`
/// ([`crate::study::tune::default_ranges`]) and `effort`'s scenarios,
/// budget and seed (its ranges are replaced per law).
pub fn campaign(
    scenario: &Scenario,
    specs: &SpecSet,
    laws: &[LawKind],
    taus: &[f64],
    effort: &TuneOptions,
    budget: HeldOutBudget,
    progress: &(dyn Fn() + Sync),
) -> Result<TuningStudy, StudyError> {
    let start = std::time::Instant::now();
    let mut cases = Vec::new();
    for &law in laws {
        for &t in taus {
            let options = TuneOptions { ranges: crate::study::tune::default_ranges(scenario, law), ..effort.clone() };
            cases.push(tuning_case(scenario, specs, law, t, &options, budget, progress)?);
        }
    }
    Ok(TuningStudy { cases, wall_seconds: start.elapsed().as_secs_f64(), threads: rayon::current_num_threads() })
}

/// The lowest robustness over requirements, each divided by its scale
/// (-inf where one is undefined).
pub fn normalised(robustness: &[f64], scales: &[f64]) -> f64 {
    let o = robustness.iter().zip(scales).map(|(r, s)| r / s).fold(f64::INFINITY, f64::min);
    if o.is_nan() { f64::NEG_INFINITY } else { o }
}

/// Held-out violations: random samples that violate, plus one if the CMA-ES
/// falsification found a counterexample, plus one if the nominal mission violates.
pub fn violations(h: &HeldOut) -> usize {
    h.random.violations + usize::from(h.cmaes.falsified()) + usize::from(h.nominal.violates())
}

/// How the tuned gains compare with the input on the held-out scenarios.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Verdict {
    /// Higher lowest normalised robustness and no more violations, or fewer
    /// violations and no lower robustness.
    TunedBetter,
    /// The same the other way round.
    InputBetter,
    /// Better on one measure, worse on the other (or equal on both).
    Mixed,
}

impl TuningCase {
    /// The verdict on the held-out scenarios.
    pub fn verdict(&self) -> Verdict {
        let s = &self.tuned.scales;
        let (ri, rt) = (normalised(&self.held_input.worst(), s), normalised(&self.held_tuned.worst(), s));
        let (vi, vt) = (violations(&self.held_input), violations(&self.held_tuned));
        if (rt > ri && vt <= vi) || (vt < vi && rt >= ri) {
            Verdict::TunedBetter
        } else if (rt < ri && vt >= vi) || (vi < vt && ri >= rt) {
            Verdict::InputBetter
        } else {
            Verdict::Mixed
        }
    }

    /// The tuned gains that sit at an edge of their range (within 0.1 % on the log scale).
    pub fn at_edge(&self) -> Vec<Gain> {
        self.tuned
            .best
            .gains
            .iter()
            .filter(|(g, v)| {
                self.tuned
                    .options
                    .ranges
                    .iter()
                    .any(|r| r.gain == *g && ((v / r.lo).ln().abs() < 1e-3 || (v / r.hi).ln().abs() < 1e-3))
            })
            .map(|(g, _)| *g)
            .collect()
    }
}
