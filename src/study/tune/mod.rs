//! Gain synthesis against requirements (`quadstep tune`): choose a law's
//! gains so that a specification set holds with the most margin over a set
//! of tuning scenarios drawn from its uncertainty space, subject to
//! constraints, then judge the result on held-out scenarios.
//!
//! - **Decision variables**: the position loop's k1..k4 and the attitude
//!   law's k5, k6 (and the lag-aware law's k7, gamma), each in a stated range,
//!   searched on a logarithmic scale (a gain's relative change is what matters).
//! - **Objective** (maximised): the lowest normalised robustness
//!   ([`super::verify::objective`]: each requirement divided by its robustness
//!   at the nominal point *with the input gains*, so 1 = as safe as the input
//!   nominally, <= 0 = violated) over the nominal mission and the tuning
//!   scenarios.
//! - **Constraints**: on the hover linearisation at the nominal motor lag,
//!   every axis stable with phase margin, gain margin and delay margin at least
//!   the stated ones (the delay margin: a multiple of the control period plus
//!   the motor-lag uncertainty); no rotor commanded at a speed limit for longer
//!   than stated in the nominal mission; the gains inside their ranges. A
//!   candidate that breaks a margin is not flown.
//! - **Optimiser**: CMA-ES (the cmaes crate) on the unit cube of log-gains,
//!   started at the input gains, with IPOP restarts (from uniform points, twice
//!   the population) until the budget is spent; infeasible candidates rank by
//!   how far they are from feasible, behind every feasible one. Seeded; the
//!   scenarios of one candidate are flown in parallel and collected in order,
//!   so the result does not depend on the thread count.
//! - **Held out** ([`held_out`]): the scenarios that judge the result are drawn
//!   with another seed than the tuning scenarios; a random search (independent
//!   samples, so a Clopper-Pearson bound) and a CMA-ES falsification try to
//!   break the gains.
//!
//! The motor lag tuned for is the scenario's (`rotors.tau_m`, or
//! [`TuneSpace::tau_m`]); the space's `tau_m` range is replaced by
//! `tau_m +- tau_m_uncertainty`, so the tuning and the judging scenarios vary
//! the lag around the vehicle's, not over the spec file's range.

use std::cell::RefCell;

use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use super::StudyError;
use super::verify::search::random_point;
use super::verify::{self, Judged, Problem};
use crate::control::LawKind;
use crate::params::annotate::annotated;
use crate::params::{ConfigError, Override, Scenario};
use crate::spec::{Dim, Point, SpecSet};

pub mod case;
pub mod constraints;
pub mod gains;
pub mod held_out;

pub use case::{TuningCase, tuning_case};
pub use constraints::{Constraints, MarginSummary, margin_summary};
pub use gains::{Gain, GainRange, default_ranges};
use gains::{from_unit, to_unit};
pub use held_out::{HeldOut, held_out, held_out_seed};

/// What a tune searches over: the base scenario (law and motor lag set), the
/// specification set with its space made for tuning, the motor lag and its
/// uncertainty. Owned, so a [`Problem`] can borrow it.
#[derive(Debug, Clone)]
pub struct TuneSpace {
    /// The scenario tuned: the input with the law and motor lag written in.
    pub scenario: Scenario,
    /// The requirements, with the space's `tau_m` range replaced.
    pub specs: SpecSet,
    /// The law tuned.
    pub law: LawKind,
    /// The nominal motor lag (s).
    pub tau_m: f64,
    /// Its uncertainty (s): the space varies the lag over `tau_m +- this`.
    pub tau_m_uncertainty: f64,
    /// Run length (s), if not the mission's.
    pub horizon: Option<f64>,
}

/// The most gain evaluations one tune may take.
pub const MAX_BUDGET: usize = 100_000;
/// The most tuning scenarios per candidate.
pub const MAX_SCENARIOS: usize = 10_000;

impl TuneSpace {
    /// Tune `law` on `scenario` against `specs` for motor lag `tau_m` (s;
    /// default the scenario's) known to within `tau_m_uncertainty` (s; default
    /// 20 % of the lag). The space must not vary a gain (tune chooses them).
    pub fn new(
        scenario: &Scenario,
        specs: &SpecSet,
        law: LawKind,
        tau_m: Option<f64>,
        tau_m_uncertainty: Option<f64>,
        horizon: Option<f64>,
    ) -> Result<Self, StudyError> {
        for r in &specs.space.ranges {
            if matches!(r.dim, Dim::K5 | Dim::K6) {
                return Err(StudyError::Search(format!(
                    "{}: the space varies {}, which tune chooses: remove it from [space] to tune",
                    specs.origin,
                    r.dim.name()
                )));
            }
        }
        let tau_m = tau_m.unwrap_or(scenario.vehicle().tau_m);
        let scenario = scenario.with(&[Override::Law(law), Override::TauM(tau_m)])?;
        let tau_m = scenario.vehicle().tau_m;
        let du = tau_m_uncertainty.unwrap_or(0.2 * tau_m);
        if !(du.is_finite() && (0.0..=1.0).contains(&du)) {
            return Err(StudyError::Search(format!(
                "tau_m uncertainty {du} s is not allowed: 0 to 1 s (it widens the lag range the gains are tuned over)"
            )));
        }
        if du > tau_m {
            return Err(StudyError::Search(format!(
                "tau_m uncertainty {du} s is not allowed at tau_m = {tau_m} s: at most tau_m, so the lag range tau_m +- \
                 uncertainty stays >= 0 (a lag below zero does not exist)"
            )));
        }
        let mut specs = specs.clone();
        specs.space.ranges.retain(|r| r.dim != Dim::TauM);
        if du > 0.0 {
            specs.space.ranges.push(crate::spec::space::Range {
                dim: Dim::TauM,
                lo: (tau_m - du).max(0.0),
                hi: tau_m + du,
            });
        }
        if specs.space.is_empty() {
            return Err(StudyError::Search(format!(
                "{}: no dimension is left in [space] once tau_m is set to {tau_m} s +- {du} s: add another, or give a \
                 tau_m uncertainty > 0",
                specs.origin
            )));
        }
        let space = Self { scenario, specs, law, tau_m, tau_m_uncertainty: du, horizon };
        // Every corner of the space (the lag band included) must build a run before the first one is flown.
        space.problem().check_space()?;
        Ok(space)
    }

    /// The verification problem of this space with the scenario's gains.
    pub fn problem(&self) -> Problem<'_> {
        Problem::new(&self.scenario, &self.specs, self.law).with_horizon(self.horizon)
    }

    /// The least delay margin the constraints ask for (s).
    pub fn min_delay_margin(&self, c: &Constraints) -> f64 {
        c.delay_periods * self.scenario.sim().control_dt() + self.tau_m_uncertainty
    }
}

/// The options of a tune.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TuneOptions {
    /// The gains tuned and their ranges (the others keep the scenario's values).
    pub ranges: Vec<GainRange>,
    /// The constraints.
    pub constraints: Constraints,
    /// Tuning scenarios drawn from the space, besides the nominal mission.
    pub scenarios: usize,
    /// Gain vectors evaluated.
    pub budget: usize,
    /// Seed of the tuning scenarios and of the optimiser.
    pub seed: u64,
}

/// The figures of one gain vector.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Evaluation {
    /// The gains, in the options' order.
    pub gains: Vec<(Gain, f64)>,
    /// Its margins.
    pub margins: MarginSummary,
    /// Time any rotor was commanded at a speed limit in the nominal mission
    /// (s; `None` when not flown: a candidate short of a margin is not, the
    /// input always is).
    pub pinned_s: Option<f64>,
    /// How far from feasible (0 = feasible): the relative margin shortfalls
    /// (each at most 10), the excess pinned time in s (at most 10), and 100
    /// if the linearisation is unstable.
    pub violation: f64,
    /// Per requirement, the lowest robustness over the nominal mission and
    /// the tuning scenarios (file units; empty when not flown).
    #[serde(with = "super::verify::extended_f64")]
    pub robustness: Vec<f64>,
    /// The objective: the lowest normalised robustness over requirements and
    /// scenarios (-inf when not flown).
    pub objective: f64,
    /// Simulations flown for it.
    pub simulations: usize,
}

impl Evaluation {
    /// Whether it meets every constraint.
    pub fn feasible(&self) -> bool {
        self.violation == 0.0
    }

    /// The value of `gain`, if tuned.
    pub fn gain(&self, gain: Gain) -> Option<f64> {
        self.gains.iter().find(|(g, _)| *g == gain).map(|(_, v)| *v)
    }

    /// The optimiser's cost: lower is better; every feasible candidate ranks
    /// before every infeasible one.
    fn cost(&self) -> f64 {
        if self.feasible() {
            // A diverged run (-inf) is the worst a feasible candidate can be.
            -self.objective.clamp(-1e3, 1e3)
        } else {
            1e4 + self.violation
        }
    }

    /// Whether it is better than `o` (cost; ties go to `o`, the earlier).
    fn better_than(&self, o: &Evaluation) -> bool {
        self.cost() < o.cost()
    }
}

/// One evaluation of the optimiser's history.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct HistoryPoint {
    /// Evaluations so far (1-based).
    pub evaluation: usize,
    /// Simulations so far.
    pub simulations: usize,
    /// This candidate's objective (-inf when infeasible or not flown).
    pub objective: f64,
    /// The best feasible objective so far (-inf before the first feasible).
    pub best: f64,
}

/// What a tune found.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Tuned {
    /// Law tuned.
    pub law: LawKind,
    /// Nominal motor lag (s).
    pub tau_m: f64,
    /// Its uncertainty (s).
    pub tau_m_uncertainty: f64,
    /// The least delay margin asked for (s).
    pub min_delay_margin_s: f64,
    /// The options.
    pub options: TuneOptions,
    /// The normalising scale of each requirement (its robustness at the
    /// nominal point with the input gains).
    pub scales: Vec<f64>,
    /// The tuning scenarios (the nominal point first).
    pub tuning_points: Vec<Point>,
    /// The input gains' figures on the same scenarios.
    pub input: Evaluation,
    /// The best gains: the best feasible, or the least infeasible if none is.
    pub best: Evaluation,
    /// Every evaluation, in order.
    pub history: Vec<HistoryPoint>,
    /// Simulations flown.
    pub simulations: usize,
    /// Wall time (s).
    pub wall_seconds: f64,
}

impl Tuned {
    /// The overrides that write the best gains into a scenario.
    pub fn overrides(&self) -> Vec<Override> {
        self.best.gains.iter().map(|(g, v)| g.set(*v, self.law)).collect()
    }

    /// The note on every line a tune changes.
    pub fn note(&self) -> String {
        format!(
            "[tuned] quadstep tune --law {} --tau-m {} --seed {}: objective {:.3} -> {:.3} on {} tuning scenarios",
            self.law,
            self.tau_m,
            self.options.seed,
            self.input.objective,
            self.best.objective,
            self.tuning_points.len()
        )
    }

    /// The tuned scenario file: `text` (the input scenario file that `origin`
    /// names and `input` was read from) with the tuned gains written in, and
    /// the law and motor lag tuned for where they differ, each changed line
    /// marked with where its value came from.
    pub fn scenario_file(&self, text: &str, origin: &str, input: &Scenario) -> Result<String, ConfigError> {
        self.scenario_file_by(text, origin, input, &self.note())
    }

    /// The provenance note of a tune run by `command` (the whole command
    /// line that reproduces it): `[tuned] <command>: objective a -> b on n
    /// tuning scenarios`.
    pub fn note_by(&self, command: &str) -> String {
        format!(
            "[tuned] {command}: objective {:.3} -> {:.3} on {} tuning scenarios",
            self.input.objective,
            self.best.objective,
            self.tuning_points.len()
        )
    }

    /// [`Tuned::scenario_file`] with `note` on every tuned gain's line.
    pub fn scenario_file_by(
        &self,
        text: &str,
        origin: &str,
        input: &Scenario,
        note: &str,
    ) -> Result<String, ConfigError> {
        let law = self.law;
        let mut edits: Vec<(Override, String)> = Vec::new();
        if input.attitude().law != law {
            edits.push((Override::Law(law), "[tuned] the law these gains were tuned for".into()));
        }
        if input.vehicle().tau_m != self.tau_m {
            edits.push((Override::TauM(self.tau_m), "[tuned] the motor lag these gains were tuned for".into()));
        }
        edits.extend(self.overrides().into_iter().map(|o| (o, note.to_string())));
        annotated(text, origin, &edits)
    }
}

/// Where the tuned gains are judged.
struct Tuner<'a> {
    space: &'a TuneSpace,
    options: &'a TuneOptions,
    scales: Vec<f64>,
    points: Vec<Point>,
    min_delay: f64,
}

impl Tuner<'_> {
    /// Evaluate `gains` (aligned with the options' ranges); a candidate short
    /// of a margin is flown only if `always_fly`.
    fn evaluate(&self, gains: &[f64], always_fly: bool) -> Result<Evaluation, StudyError> {
        let o: Vec<Override> =
            self.options.ranges.iter().zip(gains).map(|(r, &v)| r.gain.set(v, self.space.law)).collect();
        let sc = self.space.scenario.with(&o)?;
        let margins = margin_summary(&sc, self.space.law);
        let c = &self.options.constraints;
        let short = |have: f64, want: f64| if have >= want { 0.0 } else { ((want - have) / want).min(10.0) };
        // An unstable candidate ranks behind every stable one: each other term is at most 10.
        let mut violation = if margins.stable { 0.0 } else { 100.0 };
        violation += short(margins.phase_margin_deg, c.min_phase_margin_deg);
        violation += short(margins.gain_margin, c.min_gain_margin);
        violation += short(margins.delay_margin_s, self.min_delay);
        let mut e = Evaluation {
            gains: self.options.ranges.iter().zip(gains).map(|(r, &v)| (r.gain, v)).collect(),
            margins,
            pinned_s: None,
            violation,
            robustness: Vec::new(),
            objective: f64::NEG_INFINITY,
            simulations: 0,
        };
        if violation > 0.0 && !always_fly {
            return Ok(e);
        }
        let problem = Problem::new(&sc, &self.space.specs, self.space.law).with_horizon(self.space.horizon);
        let flown: Vec<(Judged, f64)> = self
            .points
            .par_iter()
            .enumerate()
            .map(|(i, p)| judge_pinned(&problem, i, p.clone()))
            .collect::<Result<_, _>>()?;
        let pinned = flown[0].1;
        e.pinned_s = Some(pinned);
        e.simulations = flown.len();
        e.violation += (pinned - c.max_pinned_s).clamp(0.0, 10.0);
        let n = self.space.specs.requirements.len();
        e.robustness =
            (0..n).map(|r| flown.iter().map(|(j, _)| j.robustness[r]).fold(f64::INFINITY, f64::min)).collect();
        e.objective = flown.iter().map(|(j, _)| verify::objective(j, &self.scales)).fold(f64::INFINITY, f64::min);
        Ok(e)
    }
}

/// Judge `point` of `problem` and give the time (s) any rotor was commanded
/// at a speed limit.
fn judge_pinned(problem: &Problem, index: usize, point: Point) -> Result<(Judged, f64), StudyError> {
    let fail =
        |e: Box<dyn std::error::Error + Send + Sync>| StudyError::Sample { index, point: point.to_string(), source: e };
    let sc = problem.scenario_of(&point).map_err(|e| fail(Box::new(e)))?;
    let dt = sc.sim().control_dt();
    let mut pinned = 0.0;
    let (robustness, stopped, steps) = verify::fly_observed(&sc, problem.specs, &mut |s, ctx| {
        if ctx.value(crate::spec::Signal::Pinned, s) > 0.5 {
            pinned += dt;
        }
    })
    .map_err(fail)?;
    Ok((Judged { index, point, robustness, stopped, steps }, pinned))
}

/// Check the options against the space.
fn check(space: &TuneSpace, o: &TuneOptions) -> Result<(), StudyError> {
    let bad = |m: String| Err(StudyError::Search(m));
    if !(1..=MAX_BUDGET).contains(&o.budget) {
        return bad(format!("budget {} is not allowed: 1 to {MAX_BUDGET} gain evaluations", o.budget));
    }
    if o.scenarios > MAX_SCENARIOS {
        return bad(format!("{} tuning scenarios is not allowed: 0 to {MAX_SCENARIOS}", o.scenarios));
    }
    if o.ranges.is_empty() {
        return bad("no gain to tune: give at least one".into());
    }
    let law_gains = Gain::of_law(space.law);
    for (i, r) in o.ranges.iter().enumerate() {
        let name = r.gain.name();
        if !law_gains.contains(&r.gain) {
            return bad(format!(
                "{name} is not a gain of the {} law: it has {}",
                space.law.name(),
                law_gains.iter().map(|g| g.name()).collect::<Vec<_>>().join(", ")
            ));
        }
        if o.ranges[..i].iter().any(|q| q.gain == r.gain) {
            return bad(format!(
                "{name} is tuned twice (named twice in --gains or given two ranges): name each gain once"
            ));
        }
        if !(r.lo.is_finite() && r.hi.is_finite() && r.lo > 0.0 && r.lo <= r.hi && r.hi <= crate::params::MAX_GAIN) {
            return bad(format!(
                "{name} range [{}, {}] is not allowed: 0 < lo <= hi <= {:e} (searched on a log scale)",
                r.lo,
                r.hi,
                crate::params::MAX_GAIN
            ));
        }
    }
    let c = &o.constraints;
    let ok = |v: f64, lo: f64, hi: f64| v.is_finite() && (lo..=hi).contains(&v);
    if !ok(c.min_phase_margin_deg, 0.0, 180.0) {
        return bad(format!("least phase margin {} deg is not allowed: 0 to 180", c.min_phase_margin_deg));
    }
    if !ok(c.min_gain_margin, 1.0, 1e6) {
        return bad(format!("least gain margin {} is not allowed: a factor 1 to 1e6", c.min_gain_margin));
    }
    if !ok(c.delay_periods, 0.0, 1e6) {
        return bad(format!("delay margin of {} control periods is not allowed: 0 to 1e6", c.delay_periods));
    }
    if !ok(c.max_pinned_s, 0.0, 1e6) {
        return bad(format!("longest pinned time {} s is not allowed: 0 to 1e6 s", c.max_pinned_s));
    }
    Ok(())
}

/// Initial CMA-ES step size in the unit cube of log-gains.
const SIGMA: f64 = 0.15;

/// Tune: maximise the worst-case normalised robustness of `space`'s
/// specification set over its nominal mission and `options.scenarios` tuning
/// scenarios, subject to the constraints. `progress` is called once per
/// gain vector evaluated.
pub fn tune(space: &TuneSpace, options: &TuneOptions, progress: &(dyn Fn() + Sync)) -> Result<Tuned, StudyError> {
    let start = std::time::Instant::now();
    check(space, options)?;
    let problem = space.problem();
    let scales = problem.scales()?;
    let dims = space.specs.space.len();
    let tuning_seed = crate::sim::seed::run_seed(options.seed, 8, 0);
    let mut points = vec![problem.nominal_point()];
    points.extend((0..options.scenarios).map(|i| space.specs.space.point(&random_point(tuning_seed, i, dims))));
    let tuner = Tuner {
        space,
        options,
        scales: scales.clone(),
        points,
        min_delay: space.min_delay_margin(&options.constraints),
    };
    let input_gains: Vec<f64> = options.ranges.iter().map(|r| r.gain.value(&space.scenario)).collect();
    let input = tuner.evaluate(&input_gains, true)?;

    struct State {
        best: Option<Evaluation>,
        history: Vec<HistoryPoint>,
        simulations: usize,
        error: Option<StudyError>,
    }
    let state = RefCell::new(State { best: None, history: Vec::new(), simulations: input.simulations, error: None });
    let done = |s: &State| s.error.is_some() || s.history.len() >= options.budget;
    let ipop = super::ipop::Ipop {
        dims: options.ranges.len(),
        sigma: SIGMA,
        seed: options.seed,
        mean_stream: 10,
        cmaes_stream: 11,
        first_mean: Some(
            options.ranges.iter().zip(&input_gains).map(|(r, &v)| to_unit(r, v).clamp(0.0, 1.0)).collect(),
        ),
    };
    let cost = |inside: &[f64]| -> Option<f64> {
        let mut s = state.borrow_mut();
        let gains: Vec<f64> = options.ranges.iter().zip(inside).map(|(r, &u)| from_unit(r, u)).collect();
        match tuner.evaluate(&gains, false) {
            Ok(e) => {
                s.simulations += e.simulations;
                let c = e.cost();
                let improves = s.best.as_ref().is_none_or(|b| e.better_than(b));
                let objective = if e.feasible() { e.objective } else { f64::NEG_INFINITY };
                if improves {
                    s.best = Some(e);
                }
                let best = s.best.as_ref().filter(|b| b.feasible()).map_or(f64::NEG_INFINITY, |b| b.objective);
                let (evaluation, simulations) = (s.history.len() + 1, s.simulations);
                s.history.push(HistoryPoint { evaluation, simulations, objective, best });
                progress();
                Some(c)
            }
            Err(err) => {
                s.error = Some(err);
                None
            }
        }
    };
    ipop.minimise(&|| done(&state.borrow()), &cost)?;
    let s = state.into_inner();
    if let Some(e) = s.error {
        return Err(e);
    }
    // The input gains compete too: a tune never returns worse than it was given
    // when the input is feasible and inside the ranges.
    let inside = options.ranges.iter().zip(&input_gains).all(|(r, &v)| (r.lo..=r.hi).contains(&v));
    let mut best = s.best.unwrap_or_else(|| input.clone());
    if inside && input.better_than(&best) {
        best = input.clone();
    }
    Ok(Tuned {
        law: space.law,
        tau_m: space.tau_m,
        tau_m_uncertainty: space.tau_m_uncertainty,
        min_delay_margin_s: tuner.min_delay,
        options: options.clone(),
        scales,
        tuning_points: tuner.points,
        input,
        best,
        history: s.history,
        simulations: s.simulations,
        wall_seconds: start.elapsed().as_secs_f64(),
    })
}
