//! The comparison of `quadstep report comparison`: every law, each with the
//! gains `quadstep tune` chose for a motor lag (and the backstepping laws
//! with the paper's hand gains beside), judged on the same work: the paper's
//! Monte Carlo study, falsification trials of every method and independent
//! samples over the tuned space (the spec set's space with the lag at
//! tau_m +- 20 %, as the tune saw it), the hover margins, the cost of one
//! control step, the certified level where the region-of-attraction prover
//! covers the law, and the mean peak Phi across motor lags.

use std::time::Instant;

use super::lag::{LagPoint, sweep};
use super::monte_carlo::{StudyResult, monte_carlo};
use super::roa::campaign::{certify_lag_cell, plain_terms};
use super::roa::v2::saturated::{AllocatorModel, certify_sat_from, check_sat};
use super::roa::{MAX_LEVEL, RoaError, RoaProblem, SearchSettings, certify_free, check};
use super::shard::Shard;
use super::tune::TuneSpace;
use super::tune::constraints::{MarginSummary, margin_summary};
use super::verify::{Judged, Method, Problem, Search, Stop, falsify, trials};
use super::{StudyError, summary};
use crate::control::LawKind;
use crate::params::Scenario;
use crate::spec::SpecSet;

/// Where a row's gains come from.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum GainSource {
    /// The input scenario's (the paper's k5 = 12, k6 = 4 for the backstepping laws).
    Hand,
    /// A scenario file written by `quadstep tune` (its path as given).
    Tuned(String),
}

/// One row of the comparison: a law, its gains and the motor lag it flies with.
#[derive(Debug, Clone)]
pub struct Entry {
    /// The law.
    pub law: LawKind,
    /// Where its gains come from.
    pub gains: GainSource,
    /// The motor lag (s), the plant's and, for the laws that model it, the law's.
    pub tau_m: f64,
    /// The scenario flown: the law, its gains and the lag written in.
    pub scenario: Scenario,
}

impl Entry {
    /// `"corrected, tuned"`, `"corrected, hand"`.
    pub fn label(&self) -> String {
        format!("{}, {}", self.law.name(), if self.gains == GainSource::Hand { "hand" } else { "tuned" })
    }
}

/// The sizes of the comparison.
#[derive(Debug, Clone, PartialEq)]
pub struct Settings {
    /// Falsification trials per method and row, each stopping at its first counterexample.
    pub trials: usize,
    /// Simulations per trial.
    pub budget: usize,
    /// Independent random samples per row for the Clopper-Pearson bound.
    pub samples: usize,
    /// Seed of the trials and the samples (streams apart from the tune's).
    pub seed: u64,
    /// Confidence of the bound.
    pub confidence: f64,
    /// Motor lags of the peak-Phi sweep (s).
    pub sweep_taus: Vec<f64>,
    /// Runs per swept lag (the study's first seeds, at the fastest speed).
    pub sweep_runs: usize,
    /// Control steps timed per repeat of the control-step timing (5 repeats).
    pub timing_steps: usize,
    /// Box budgets of the certified levels: c*_free, c*_sat (corrected law), c*_lag (lag-aware law).
    pub boxes: (usize, usize, usize),
}

impl Default for Settings {
    /// 10 trials of 200 simulations per method, 10,000 samples at 99 %, lags 0 to 150 ms with 20 runs each.
    fn default() -> Self {
        Self {
            trials: 10,
            budget: 200,
            samples: 10_000,
            seed: 1,
            confidence: 0.99,
            sweep_taus: vec![0.0, 0.01, 0.02, 0.03, 0.05, 0.07, 0.10, 0.15],
            sweep_runs: 20,
            timing_steps: 20_000,
            boxes: (30_000, 300_000, 100_000),
        }
    }
}

/// The most samples, trial budget or trials a comparison may take per row.
pub const MAX_SAMPLES: usize = 10_000_000;

impl Settings {
    /// Refuse sizes that cannot give a result, naming what is allowed.
    pub fn check(&self) -> Result<(), StudyError> {
        let bad = |m: String| Err(StudyError::Search(m));
        if self.samples == 0 || self.samples > MAX_SAMPLES {
            return bad(format!(
                "{} samples is not allowed: 1 to {MAX_SAMPLES} (the bound needs samples)",
                self.samples
            ));
        }
        if self.trials > 1000 || self.budget > MAX_SAMPLES || (self.trials > 0 && self.budget == 0) {
            return bad(format!(
                "{} trials of {} simulations is not allowed: 0 to 1000 trials, each of 1 to {MAX_SAMPLES} simulations",
                self.trials, self.budget
            ));
        }
        if !(self.confidence > 0.0 && self.confidence < 1.0) {
            return bad(format!("confidence {} is not allowed: in (0, 1)", self.confidence));
        }
        if self.sweep_runs == 0 || self.sweep_runs > 10_000 {
            return bad(format!("{} runs per swept lag is not allowed: 1 to 10000", self.sweep_runs));
        }
        if self.sweep_taus.is_empty() || self.sweep_taus.len() > 64 {
            return bad(format!("{} swept lags is not allowed: 1 to 64", self.sweep_taus.len()));
        }
        if let Some(t) = self.sweep_taus.iter().find(|t| !(t.is_finite() && (0.0..=1.0).contains(*t))) {
            return bad(format!("swept lag {t} s is not allowed: motor time constants in [0, 1] s"));
        }
        if !self.sweep_taus.windows(2).all(|w| w[0] < w[1]) {
            return bad("the swept lags must increase strictly".into());
        }
        if self.timing_steps == 0 || self.timing_steps > 10_000_000 {
            return bad(format!("{} timed steps is not allowed: 1 to 10000000", self.timing_steps));
        }
        let (f, s, l) = self.boxes;
        if [f, s, l].iter().any(|&b| b == 0 || b > 100_000_000) {
            return bad(format!("box budgets {f}, {s}, {l} are not allowed: 1 to 100000000 each"));
        }
        Ok(())
    }
}

/// The certified level of a row, where the prover covers its law.
#[derive(Debug, Clone, PartialEq)]
pub enum Certified {
    /// The corrected law: c*_free and c*_sat of V2 (no motor lag: the
    /// theorem's setting), each certificate re-checked; `(deg, rad/s)` the
    /// plain terms of c*_sat.
    V2 {
        /// c*_free.
        free: f64,
        /// c*_sat.
        sat: f64,
        /// Attitude error from rest inside c*_sat (deg, worst axis).
        deg: f64,
        /// Body rate at zero error inside c*_sat (rad/s, worst axis).
        rad_s: f64,
        /// Wall time of both searches and checks (s).
        seconds: f64,
    },
    /// The lag-aware law: c*_lag of V3 at the row's lag, re-checked.
    V3 {
        /// c*_lag.
        level: f64,
        /// Attitude error from rest at z3 = 0 (deg, worst axis).
        deg: f64,
        /// Body rate at zero error and z3 = 0 (rad/s, worst axis).
        rad_s: f64,
        /// Wall time of the search and check (s).
        seconds: f64,
    },
    /// The prover covers the law but certified nothing at this budget or these gains: why.
    None(String),
    /// The prover does not cover the law: why.
    NotSupported(&'static str),
}

/// Everything the comparison measured for one row.
#[derive(Debug, Clone)]
pub struct Row {
    /// The row.
    pub entry: Entry,
    /// The paper's Monte Carlo study with its gains.
    pub mc: StudyResult,
    /// The nominal point of the tuned space.
    pub nominal: Judged,
    /// Per method, its falsification trials.
    pub trials: Vec<(Method, Vec<Search>)>,
    /// The independent random samples.
    pub sampling: Search,
    /// The worst hover margins over the three axes.
    pub margins: MarginSummary,
    /// Median wall time of one closed-loop control step (ns), 5 repeats.
    pub control_step_ns: f64,
    /// The certified level.
    pub certified: Certified,
}

/// One law and gain source swept over the motor lags.
#[derive(Debug, Clone)]
pub struct LagSeries {
    /// The row whose scenario is swept (its gains; the lag replaced).
    pub label: String,
    /// The law.
    pub law: LawKind,
    /// Whether its gains are the hand gains.
    pub hand: bool,
    /// The motor lag its gains were tuned for (s).
    pub tuned_for: f64,
    /// The sweep, shortest lag first.
    pub points: Vec<LagPoint>,
}

/// What the comparison flew.
#[derive(Debug, Clone)]
pub struct Comparison {
    /// One per entry, in the entries' order.
    pub rows: Vec<Row>,
    /// The peak-Phi sweep of the rows at the first lag.
    pub sweeps: Vec<LagSeries>,
    /// The speed of the sweep (m/s): the mission's fastest.
    pub speed: f64,
    /// Its settings.
    pub settings: Settings,
    /// Wall time (s).
    pub wall_seconds: f64,
    /// Worker threads.
    pub threads: usize,
}

/// The median over 5 repeats of the wall time of one closed-loop control
/// step (ns) of `scenario` at 1 m/s, flown 3 s into the mission first (as
/// benches/step.rs does), `steps` steps per repeat. A run that stops (it
/// diverged) is started again, untimed.
pub fn time_control_step(scenario: &Scenario, steps: usize) -> Result<f64, StudyError> {
    let start = || -> Result<_, StudyError> {
        let fail = |source| StudyError::Run { speed_index: 0, run: 0, seed: 7, source };
        let mut sim = scenario.run_builder(1.0)?.seed(7).steps(u64::MAX).build().map_err(fail)?;
        for _ in 0..3000 {
            sim.step().map_err(fail)?;
        }
        Ok(sim)
    };
    let mut sim = start()?;
    let mut times = Vec::new();
    while times.len() < 5 {
        let t = Instant::now();
        let mut ok = true;
        for _ in 0..steps {
            if std::hint::black_box(sim.step()).is_err() {
                ok = false;
                break;
            }
        }
        let dt = t.elapsed().as_secs_f64();
        if ok {
            times.push(dt * 1e9 / steps as f64);
        } else {
            sim = start()?;
        }
    }
    times.sort_by(f64::total_cmp);
    Ok(times[2])
}

/// The certified level of `scenario`'s law at its gains (cached by problem in `cache`).
fn certified(
    scenario: &Scenario,
    law: LawKind,
    boxes: (usize, usize, usize),
    cache: &mut Vec<(String, Certified)>,
) -> Result<Certified, StudyError> {
    let settings = |n| SearchSettings { rel_gap: 0.05, max_boxes: n };
    let key = match law {
        LawKind::Corrected => format!("{:?} {:?}", RoaProblem::of(scenario, None)?, AllocatorModel::of(scenario)),
        LawKind::LagAware => format!("{:?}", super::roa::v3::LagProblem::of(scenario, None)?),
        LawKind::Paper => {
            return Ok(Certified::NotSupported(
                "eq. 33 as printed: V2 does not decrease under it for every constant q_d (reports/derivation.md)",
            ));
        }
        _ => {
            return Ok(Certified::NotSupported(
                "the prover certifies level sets of the backstepping laws' V2 and V3 only; this law's own Lyapunov \
                 function is not in it",
            ));
        }
    };
    if let Some((_, c)) = cache.iter().find(|(k, _)| *k == key) {
        return Ok(c.clone());
    }
    let none = |e: RoaError| match e {
        RoaError::Unsupported(m) => Ok(Certified::None(m)),
        e => Err(StudyError::from(e)),
    };
    let t = Instant::now();
    let c = match law {
        LawKind::Corrected => {
            let problem = RoaProblem::of(scenario, None)?;
            let free = match certify_free(&problem, &settings(boxes.0)) {
                Ok(f) if f.certificate.level > 0.0 => f,
                Ok(_) => return Ok(Certified::None(format!("c*_free: no level > 0 in {} boxes", boxes.0))),
                Err(e) => return none(e),
            };
            check(&free.certificate)?;
            let model = AllocatorModel::of(scenario);
            let sat = match certify_sat_from(&free.certificate, &model, MAX_LEVEL, &settings(boxes.1)) {
                Ok(s) => s,
                Err(e) => return none(e),
            };
            check_sat(&sat.certificate)?;
            let (deg, rad_s) = plain_terms(scenario, sat.certificate.level);
            Certified::V2 {
                free: free.certificate.level,
                sat: sat.certificate.level,
                deg,
                rad_s,
                seconds: t.elapsed().as_secs_f64(),
            }
        }
        _ => match certify_lag_cell(scenario, None, &settings(boxes.2)) {
            Ok((level, _, _)) => {
                let (deg, rad_s) = plain_terms(scenario, level.certificate.level);
                Certified::V3 { level: level.certificate.level, deg, rad_s, seconds: t.elapsed().as_secs_f64() }
            }
            Err(e) => none(e)?,
        },
    };
    cache.push((key, c.clone()));
    Ok(c)
}

/// Judge every entry ([`Row`]) and sweep the entries at the first entry's
/// lag over [`Settings::sweep_taus`]. Every row at one lag flies the same
/// samples, trials and Monte Carlo seeds. `progress` is called once per
/// simulation, roughly.
pub fn compare(
    entries: &[Entry],
    specs: &SpecSet,
    s: &Settings,
    progress: &(dyn Fn() + Sync),
) -> Result<Comparison, StudyError> {
    s.check()?;
    let Some(first) = entries.first() else {
        return Err(StudyError::Search("no laws to compare".into()));
    };
    let start = Instant::now();
    // Timed first and one after another, while nothing else runs.
    let mut steps = Vec::new();
    for e in entries {
        steps.push(time_control_step(&e.scenario, s.timing_steps)?);
    }
    let mut cache = Vec::new();
    let mut rows = Vec::new();
    for (e, control_step_ns) in entries.iter().zip(steps) {
        let space = TuneSpace::new(&e.scenario, specs, e.law, Some(e.tau_m), None, None)?;
        let problem = Problem::new(&space.scenario, &space.specs, e.law);
        problem.check_space()?;
        let nominal = problem.judge(0, problem.nominal_point())?;
        let scales = problem.scales()?;
        let mut t = Vec::new();
        for (k, m) in Method::ALL.into_iter().enumerate() {
            let seed = crate::sim::seed::run_seed(s.seed, 40 + k, 0);
            t.push((m, trials(&problem, &scales, m, s.budget, s.trials, seed, progress)?));
        }
        let seed = crate::sim::seed::run_seed(s.seed, 50, 0);
        let sampling = falsify(&problem, &scales, Method::Random, s.samples, seed, Stop::Never, Shard::ALL, progress)?;
        let mc = monte_carlo(&e.scenario, Shard::ALL, progress)?;
        let margins = margin_summary(&e.scenario, e.law);
        let certified = certified(&e.scenario, e.law, s.boxes, &mut cache)?;
        rows.push(Row { entry: e.clone(), mc, nominal, trials: t, sampling, margins, control_step_ns, certified });
    }
    let speed = first.scenario.mission().speeds.iter().copied().fold(f64::NAN, f64::max);
    let mut sweeps = Vec::new();
    for e in entries.iter().filter(|e| e.tau_m == first.tau_m) {
        let points = sweep(&e.scenario, e.law, speed, &s.sweep_taus, s.sweep_runs, progress)?;
        sweeps.push(LagSeries {
            label: e.label(),
            law: e.law,
            hand: e.gains == GainSource::Hand,
            tuned_for: e.tau_m,
            points,
        });
    }
    Ok(Comparison {
        rows,
        sweeps,
        speed,
        settings: s.clone(),
        wall_seconds: start.elapsed().as_secs_f64(),
        threads: rayon::current_num_threads(),
    })
}

impl Row {
    /// The Monte Carlo summary at speed index `i`.
    pub fn at_speed(&self, i: usize) -> summary::SpeedSummary {
        summary::summarise(&self.mc, i)
    }

    /// Trials per method that found a counterexample, and the mean simulations to it (NaN if none).
    pub fn falsification(&self, m: Method) -> (usize, usize, f64) {
        let ts = self.trials.iter().find(|(x, _)| *x == m).map(|(_, t)| t.as_slice()).unwrap_or(&[]);
        let hits: Vec<usize> = ts.iter().filter_map(|t| t.first_falsified).collect();
        let mean = if hits.is_empty() { f64::NAN } else { hits.iter().sum::<usize>() as f64 / hits.len() as f64 };
        (hits.len(), ts.len(), mean)
    }
}
