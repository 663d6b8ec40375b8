//! The paper's Monte Carlo study (section 5): N runs per reference speed,
//! each with its own seed, model error, sensor bias and noise, and
//! disturbances, run in parallel and reduced to streamed statistics.
//!
//! Run `k` at speed index `s` is seeded by [`run_seed`]`(study seed, s, k)`,
//! so every run replays alone (`quadstep simulate --seed <seed>`), and the
//! statistics ([`ExactMoments`]) merge exactly, so the result is bit-identical
//! for any thread count and for any sharding ([`Shard`], [`StudyResult::merge`]).
//! Memory holds one small record per run and one accumulator per time bin;
//! no trace is kept except a decimated flown path of run 0 at each speed
//! (for Figure 6).

use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use crate::control::{AttitudeDesign, LawKind, LawName};
use crate::params::Scenario;
use crate::sim::seed::run_seed;
use crate::sim::trajectory::Reference as _;
use crate::sim::{Divergence, SimError, Uncertainty};
use crate::study::StudyError;
use crate::study::shard::{MergeError, Shard};
use crate::study::stats::ExactMoments;
use crate::units::RAD_S_TO_RPM;

/// How a run ended.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "outcome", rename_all = "lowercase")]
pub enum RunOutcome {
    /// Flew the whole mission.
    Completed,
    /// Stopped early: the state left the envelope.
    Diverged {
        /// Simulated time (s).
        time: f64,
        /// Which bound it crossed.
        reason: Divergence,
    },
}

/// Per-run figures.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RunRecord {
    /// Index into the study's speeds.
    pub speed_index: usize,
    /// Run number at that speed.
    pub run: usize,
    /// The run's seed (replay with `quadstep simulate --seed`).
    pub seed: u64,
    /// Completed or diverged.
    pub outcome: RunOutcome,
    /// Peak Phi (deg).
    pub peak_phi_deg: f64,
    /// RMS distance from the path polyline (m).
    pub rms_path_deviation: f64,
    /// Largest distance from the path polyline (m).
    pub max_path_deviation: f64,
    /// First time within the arrival radius of P5 (s), if reached.
    pub time_to_p5: Option<f64>,
    /// Time the allocator spent saturated (s).
    pub time_saturated: f64,
    /// Distance to P5 at the end (m).
    pub final_distance: f64,
    /// Lowest and highest rotor speed flown (rpm).
    pub rotor_rpm_range: [f64; 2],
    /// Lowest and highest commanded thrust (N).
    pub thrust_range: [f64; 2],
}

/// Statistics of one time bin over all runs at one speed.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub struct BinStats {
    /// Phi (deg).
    pub phi_deg: ExactMoments,
    /// |r - r_d(t)| (m).
    pub position_error: ExactMoments,
    /// Allocator saturated (0 or 1).
    pub saturated: ExactMoments,
}

impl BinStats {
    /// The three accumulators merged with overflow checks (`None` on overflow,
    /// which only damaged or edited shard files reach).
    pub fn checked_merge(&self, o: &Self) -> Option<Self> {
        Some(Self {
            phi_deg: self.phi_deg.checked_merge(&o.phi_deg)?,
            position_error: self.position_error.checked_merge(&o.position_error)?,
            saturated: self.saturated.checked_merge(&o.saturated)?,
        })
    }
}

/// A decimated flown path for Figure 6.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FlownPath {
    /// Index into the study's speeds.
    pub speed_index: usize,
    /// Run number.
    pub run: usize,
    /// Positions (m), every `decimation` control steps.
    pub points: Vec<[f64; 3]>,
}

/// A study's (or a shard's) result.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct StudyResult {
    /// Hash of the scenario ([`Scenario::config_hash`]).
    pub config_hash: String,
    /// Attitude law flown (a built-in law, or a user design by its name).
    pub law: LawName,
    /// Reference speeds (m/s).
    pub speeds: Vec<f64>,
    /// Runs per speed.
    pub runs_per_speed: usize,
    /// Study seed.
    pub seed: u64,
    /// Bin width (s).
    pub bin_width: f64,
    /// Shards merged into this result (indices), out of `shard_count`.
    pub shards: Vec<usize>,
    /// Total shards of the study.
    pub shard_count: usize,
    /// Per speed, per bin.
    pub bins: Vec<Vec<BinStats>>,
    /// One record per run, sorted by (speed, run).
    pub runs: Vec<RunRecord>,
    /// Flown paths of run 0 per speed.
    pub paths: Vec<FlownPath>,
    /// Control steps simulated.
    pub steps: u64,
    /// Wall time (s) of the runs (summed over merged shards).
    pub wall_seconds: f64,
    /// Worker threads the runs were flown on (0: not recorded, a shard
    /// written before this field; of a merge, the first shard's).
    #[serde(default)]
    pub threads: usize,
}

/// Decimation of the kept flown paths (control steps).
pub const PATH_DECIMATION: u64 = 20;

struct Partial {
    bins: Vec<Vec<BinStats>>,
    runs: Vec<RunRecord>,
    paths: Vec<FlownPath>,
    steps: u64,
}

impl Partial {
    fn new(nbins: &[usize]) -> Self {
        Self {
            bins: nbins.iter().map(|&n| vec![BinStats::default(); n]).collect(),
            runs: Vec::new(),
            paths: Vec::new(),
            steps: 0,
        }
    }

    fn merge(mut self, o: Self) -> Self {
        for (a, b) in self.bins.iter_mut().zip(&o.bins) {
            for (x, y) in a.iter_mut().zip(b) {
                x.phi_deg.merge(&y.phi_deg);
                x.position_error.merge(&y.position_error);
                x.saturated.merge(&y.saturated);
            }
        }
        self.runs.extend(o.runs);
        self.paths.extend(o.paths);
        self.steps += o.steps;
        self
    }
}

/// Number of time bins of a run at `speed`.
pub fn bin_count(scenario: &Scenario, speed: f64) -> Result<usize, StudyError> {
    let path = scenario.path(speed)?;
    Ok(((path.duration() + scenario.sim().settle_time) / scenario.monte_carlo().bin_width).ceil() as usize + 1)
}

/// Fly one run into `acc`. A divergence is the run's outcome; any other
/// error (the plant or the allocator could not be built, a demand refused)
/// is the study's and stops it.
fn fly<D: AttitudeDesign>(
    scenario: &Scenario,
    design: &D,
    speed_index: usize,
    run: usize,
    acc: &mut Partial,
) -> Result<(), StudyError> {
    let speed = scenario.mission().speeds[speed_index];
    let seed = run_seed(scenario.monte_carlo().seed, speed_index, run);
    let bin_width = scenario.monte_carlo().bin_width;
    let radius = scenario.mission().arrival_radius;
    let mut rec = RunRecord {
        speed_index,
        run,
        seed,
        outcome: RunOutcome::Completed,
        peak_phi_deg: 0.0,
        rms_path_deviation: 0.0,
        max_path_deviation: 0.0,
        time_to_p5: None,
        time_saturated: 0.0,
        final_distance: f64::NAN,
        rotor_rpm_range: [f64::INFINITY, f64::NEG_INFINITY],
        thrust_range: [f64::INFINITY, f64::NEG_INFINITY],
    };
    let law = design.controller(&scenario.attitude().gains_for(design.builtin()), scenario.vehicle());
    let mut sim = scenario
        .run_builder(speed)?
        .attitude(law)
        .uncertainty(Uncertainty::ALL)
        .seed(seed)
        .build()
        .map_err(|source| StudyError::Run { speed_index, run, seed, source })?;
    let end = sim.reference().end();
    let dt = sim.dt();
    let n = sim.n_rotors();
    let path = sim.reference().clone();
    let bins = &mut acc.bins[speed_index];
    let mut sum_dev2 = 0.0;
    let mut steps = 0u64;
    let mut kept: Vec<[f64; 3]> = Vec::new();
    let keep = run == 0;
    let rpm = RAD_S_TO_RPM;
    let result = sim.run(|s| {
        let phi_deg = s.phi.to_degrees();
        let bin = ((s.t / bin_width) as usize).min(bins.len() - 1);
        let b = &mut bins[bin];
        b.phi_deg.push(phi_deg);
        b.position_error.push((s.r - s.r_d).norm());
        b.saturated.push(if s.saturated { 1.0 } else { 0.0 });
        rec.peak_phi_deg = rec.peak_phi_deg.max(phi_deg);
        let dev = path.distance_to_path(&s.r);
        sum_dev2 += dev * dev;
        rec.max_path_deviation = rec.max_path_deviation.max(dev);
        if rec.time_to_p5.is_none() && (s.r - end).norm() <= radius {
            rec.time_to_p5 = Some(s.t);
        }
        if s.saturated {
            rec.time_saturated += dt;
        }
        for i in 0..n {
            rec.rotor_rpm_range[0] = rec.rotor_rpm_range[0].min(s.rotor[i] * rpm);
            rec.rotor_rpm_range[1] = rec.rotor_rpm_range[1].max(s.rotor[i] * rpm);
        }
        rec.thrust_range[0] = rec.thrust_range[0].min(s.f);
        rec.thrust_range[1] = rec.thrust_range[1].max(s.f);
        if keep && steps.is_multiple_of(PATH_DECIMATION) {
            kept.push([s.r.x, s.r.y, s.r.z]);
        }
        steps += 1;
    });
    rec.rms_path_deviation = if steps > 0 { (sum_dev2 / steps as f64).sqrt() } else { 0.0 };
    match result {
        Ok(state) => rec.final_distance = (state.r - end).norm(),
        Err(SimError::Diverged { time, reason, .. }) => {
            rec.outcome = RunOutcome::Diverged { time, reason };
            rec.final_distance = (sim.state().r - end).norm();
        }
        Err(source) => return Err(StudyError::Run { speed_index, run, seed, source }),
    }
    if keep {
        acc.paths.push(FlownPath { speed_index, run, points: kept });
    }
    acc.steps += steps;
    acc.runs.push(rec);
    Ok(())
}

/// Run the study (or one shard of it) for `scenario`'s speeds, runs and seed
/// with the scenario's own law; `progress` is called once per finished run.
pub fn monte_carlo(scenario: &Scenario, shard: Shard, progress: &(dyn Fn() + Sync)) -> Result<StudyResult, StudyError> {
    monte_carlo_with(scenario, &scenario.attitude().law, shard, progress)
}

/// The study flown by the attitude controllers `design` makes (a built-in
/// [`LawKind`] or a user's [`AttitudeDesign`]) with the scenario's gains.
pub fn monte_carlo_with<D: AttitudeDesign>(
    scenario: &Scenario,
    design: &D,
    shard: Shard,
    progress: &(dyn Fn() + Sync),
) -> Result<StudyResult, StudyError> {
    let law = LawName::of_design(design).map_err(StudyError::Search)?;
    let speeds = scenario.mission().speeds.clone();
    let runs = scenario.monte_carlo().runs;
    let nbins = speeds.iter().map(|&v| bin_count(scenario, v)).collect::<Result<Vec<usize>, _>>()?;
    let jobs: Vec<(usize, usize)> = (0..speeds.len())
        .flat_map(|s| (0..runs).map(move |r| (s, r)))
        .enumerate()
        .filter(|(j, _)| shard.owns(*j))
        .map(|(_, x)| x)
        .collect();
    let start = std::time::Instant::now();
    let partial = jobs
        .par_iter()
        .try_fold(
            || Partial::new(&nbins),
            |mut acc, &(s, r)| {
                fly(scenario, design, s, r, &mut acc)?;
                progress();
                Ok::<Partial, StudyError>(acc)
            },
        )
        .try_reduce(|| Partial::new(&nbins), |a, b| Ok(a.merge(b)))?;
    let mut result = StudyResult {
        config_hash: scenario.config_hash(),
        law,
        speeds,
        runs_per_speed: runs,
        seed: scenario.monte_carlo().seed,
        bin_width: scenario.monte_carlo().bin_width,
        shards: vec![shard.index],
        shard_count: shard.count,
        bins: partial.bins,
        runs: partial.runs,
        paths: partial.paths,
        steps: partial.steps,
        wall_seconds: start.elapsed().as_secs_f64(),
        threads: rayon::current_num_threads(),
    };
    result.sort();
    Ok(result)
}

/// Fly the run a shard records as `rec` again on `scenario` (the study's
/// scenario with its law) and compare every field of the record with the
/// flight's, to the bit: a shard's runs carry their seeds, so a merge can
/// check any of them. `Err` names the run and the fields that differ.
pub fn audit_run(scenario: &Scenario, rec: &RunRecord, path: Option<&FlownPath>) -> Result<(), StudyError> {
    let speeds = &scenario.mission().speeds;
    if rec.speed_index >= speeds.len() {
        return Err(StudyError::Search(format!(
            "run record at speed index {}: the study has {} speeds",
            rec.speed_index,
            speeds.len()
        )));
    }
    let nbins = speeds.iter().map(|&v| bin_count(scenario, v)).collect::<Result<Vec<usize>, _>>()?;
    let mut acc = Partial::new(&nbins);
    fly(scenario, &scenario.attitude().law, rec.speed_index, rec.run, &mut acc)?;
    let flown = acc.runs.first().ok_or_else(|| StudyError::Search("the audit flew no run".into()))?;
    let (a, b) = (serde_json::to_value(flown), serde_json::to_value(rec));
    let (Ok(serde_json::Value::Object(a)), Ok(serde_json::Value::Object(b))) = (a, b) else {
        return Err(StudyError::Search("a run record that is not an object".into()));
    };
    let differ: Vec<String> = a
        .iter()
        .filter(|(k, v)| b.get(*k) != Some(v))
        .map(|(k, v)| format!("{k} ({} recorded, {v} flown)", b.get(k).map_or("none".into(), |x| x.to_string())))
        .collect();
    let mut differ = differ;
    // The run's path for Figure 6, if the shard records one for it.
    if acc.paths.first().map(|p| &p.points) != path.map(|p| &p.points) {
        differ.push("its path of Figure 6".into());
    }
    if !differ.is_empty() {
        return Err(StudyError::Search(format!(
            "run {} at speed {} m/s (seed {}) does not replay: {}",
            rec.run,
            speeds[rec.speed_index],
            rec.seed,
            differ.join(", ")
        )));
    }
    Ok(())
}

impl StudyResult {
    fn sort(&mut self) {
        self.runs.sort_by_key(|r| (r.speed_index, r.run));
        self.paths.sort_by_key(|p| (p.speed_index, p.run));
    }

    /// Combine shard results of one study exactly (check each with
    /// [`StudyResult::check_shard`] first when they come from files).
    pub fn merge(parts: Vec<StudyResult>) -> Result<StudyResult, MergeError> {
        let mut it = parts.into_iter();
        let mut acc = it.next().ok_or(MergeError::Empty)?;
        for p in it {
            if p.config_hash != acc.config_hash {
                return Err(MergeError::Mismatch("config_hash"));
            }
            if p.law != acc.law {
                return Err(MergeError::Mismatch("law"));
            }
            if p.shard_count != acc.shard_count || p.bins.len() != acc.bins.len() {
                return Err(MergeError::Mismatch("shard count"));
            }
            for s in &p.shards {
                if acc.shards.contains(s) {
                    return Err(MergeError::Duplicate(*s + 1));
                }
            }
            if p.bins.iter().map(Vec::len).ne(acc.bins.iter().map(Vec::len)) {
                return Err(MergeError::Mismatch("bins per speed"));
            }
            for (a, b) in acc.bins.iter_mut().zip(&p.bins) {
                for (x, y) in a.iter_mut().zip(b) {
                    *x = x.checked_merge(y).ok_or(MergeError::Mismatch("statistics (sums overflow)"))?;
                }
            }
            acc.runs.extend(p.runs);
            acc.paths.extend(p.paths);
            acc.steps = acc.steps.checked_add(p.steps).ok_or(MergeError::Mismatch("steps (overflow)"))?;
            acc.shards.extend(p.shards);
            acc.wall_seconds += p.wall_seconds;
        }
        acc.shards.sort_unstable();
        acc.sort();
        Ok(acc)
    }

    /// True when every shard of the study is present.
    pub fn is_complete(&self) -> bool {
        self.shards.len() == self.shard_count
    }

    /// Merge shard results of one or more laws: grouped by law, each group
    /// merged exactly and checked complete. The laws come out in the order of
    /// [`LawKind::ALL`] (the order of an unsharded run's default `--laws`),
    /// other designs after them by name, whatever the order of `parts`.
    pub fn merge_studies(parts: Vec<StudyResult>) -> Result<Vec<StudyResult>, MergeError> {
        if parts.is_empty() {
            return Err(MergeError::Empty);
        }
        let mut by_law: Vec<(LawName, Vec<StudyResult>)> = Vec::new();
        for r in parts {
            match by_law.iter_mut().find(|(l, _)| *l == r.law) {
                Some((_, v)) => v.push(r),
                None => by_law.push((r.law.clone(), vec![r])),
            }
        }
        let rank = |law: &LawName| LawKind::ALL.iter().position(|l| law == l).unwrap_or(LawKind::ALL.len());
        by_law.sort_by(|a, b| (rank(&a.0), a.0.as_str()).cmp(&(rank(&b.0), b.0.as_str())));
        let mut merged = Vec::new();
        for (law, group) in by_law {
            let r = StudyResult::merge(group)?;
            if !r.is_complete() {
                let missing: Vec<String> =
                    (0..r.shard_count).filter(|i| !r.shards.contains(i)).map(|i| format!("{}", i + 1)).collect();
                return Err(MergeError::Incomplete {
                    law: law.to_string(),
                    missing: missing.join(","),
                    count: r.shard_count,
                });
            }
            merged.push(r);
        }
        Ok(merged)
    }

    /// Records of the runs at speed index `s`.
    pub fn runs_at(&self, s: usize) -> impl Iterator<Item = &RunRecord> {
        self.runs.iter().filter(move |r| r.speed_index == s)
    }

    /// Equal in everything but wall time (for determinism tests).
    pub fn same_statistics(&self, o: &Self) -> bool {
        let mut a = self.clone();
        let mut b = o.clone();
        a.wall_seconds = 0.0;
        b.wall_seconds = 0.0;
        a.threads = 0;
        b.threads = 0;
        a.shards = vec![];
        b.shards = vec![];
        a.shard_count = 0;
        b.shard_count = 0;
        a == b
    }
}
