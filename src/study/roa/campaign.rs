//! The region-of-attraction study: both certified levels at one gain cell
//! with their certificates re-checked, the sampled outer estimate, slices of
//! the certified and the sampled regions, and the certified levels across a
//! grid of gains.

use std::time::Instant;

use rayon::prelude::*;

use super::envelope::{
    Envelope, EnvelopeCertificate, EnvelopeChecked, EnvelopeProblem, LargestEnvelope, Z_LEAD, certify_envelope_shard,
    check_envelope, largest_envelope, lowest_rising, merge_envelope,
};
use super::sampled::{self, SampleSettings, SampledLagState, SampledState};
use super::v2::saturated::{AllocatorModel, SatChecked, SatLevel, certify_sat_from, check_sat};
use super::v3::{
    LagChecked, LagLevel, LagProblem, LagSatChecked, LagSatLevel, LagSatProblem, certify_lag, certify_lag_sat,
    check_lag, check_lag_sat,
};
use super::{Checked, FreeLevel, RoaError, RoaProblem, SearchSettings, certify_free_with_lead, check};
use crate::allocation::TorqueBounds;
use crate::params::{Override, Scenario};
use crate::study::StudyError;

/// Both levels at one gain cell, each re-checked, with wall times (s).
#[derive(Debug, Clone)]
pub struct Cell {
    /// The free level's search.
    pub free: FreeLevel,
    /// Its check.
    pub free_check: Checked,
    /// Search and check times (s).
    pub free_seconds: (f64, f64),
    /// The saturated level's search.
    pub sat: SatLevel,
    /// Its check.
    pub sat_check: SatChecked,
    /// Search and check times (s).
    pub sat_seconds: (f64, f64),
    /// The same saturated search with the other QP allocator (the unbounded
    /// `exact-wls` when the scenario's is the bounded `exact`, and the other
    /// way round): its level, check and times.
    pub other: (SatLevel, SatChecked, (f64, f64)),
}

/// Settings of the searches.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CellSettings {
    /// The free search.
    pub free: SearchSettings,
    /// The saturated search.
    pub sat: SearchSettings,
    /// The highest level the saturated search tries (V2).
    pub sat_cap: f64,
    /// How many more times both searches halve each `z_i` than each `e_i`
    /// ([`super::certify_free_with_lead`]; 0 by default: the best lead moves
    /// with the gains, and the gain grid and the report take 0).
    pub z_lead: u32,
}

impl Default for CellSettings {
    fn default() -> Self {
        Self {
            free: SearchSettings { rel_gap: 0.05, max_boxes: 4_000_000 },
            sat: SearchSettings { rel_gap: 0.05, max_boxes: 4_000_000 },
            sat_cap: super::MAX_LEVEL,
            z_lead: 0,
        }
    }
}

/// Refuse a search that certified no level > 0 (its budget is too small to
/// split the domain far enough), saying so rather than handing a level <= 0
/// to the checker.
fn positive(level: f64, what: &str, boxes: usize) -> Result<(), RoaError> {
    if level > 0.0 {
        return Ok(());
    }
    Err(RoaError::Unsupported(format!(
        "{what}: a budget of {boxes} boxes certified no level > 0 (the search needs more boxes to split the domain \
         far enough): raise the box budget (e.g. the default, 4000000 for the corrected law, 1000000 for the lag-aware law)"
    )))
}

/// Certify both levels of the corrected law at `scenario`'s gains (hover
/// thrust, or `thrust`) and re-check both certificates.
pub fn certify_cell(scenario: &Scenario, thrust: Option<[f64; 2]>, s: &CellSettings) -> Result<Cell, RoaError> {
    let problem = RoaProblem::of(scenario, thrust)?;
    let t = Instant::now();
    problem.prepare()?;
    let free = certify_free_with_lead(&problem, &s.free, s.z_lead)?;
    positive(free.certificate.level, "c*_free", s.free.max_boxes)?;
    let t1 = t.elapsed().as_secs_f64();
    let t = Instant::now();
    let free_check = check(&free.certificate)?;
    let t2 = t.elapsed().as_secs_f64();
    let t = Instant::now();
    let model = AllocatorModel::of(scenario);
    let sat = certify_sat_from(&free.certificate, &model, s.sat_cap, &s.sat)?;
    let t3 = t.elapsed().as_secs_f64();
    let t = Instant::now();
    let sat_check = check_sat(&sat.certificate)?;
    let t4 = t.elapsed().as_secs_f64();
    let other_bounds = match model.torque_bounds {
        TorqueBounds::ZeroToDemand => TorqueBounds::Unbounded,
        TorqueBounds::Unbounded => TorqueBounds::ZeroToDemand,
    };
    let t = Instant::now();
    let o = certify_sat_from(&free.certificate, &model.with_torque_bounds(other_bounds), s.sat_cap, &s.sat)?;
    let t5 = t.elapsed().as_secs_f64();
    let t = Instant::now();
    let o_check = check_sat(&o.certificate)?;
    let t6 = t.elapsed().as_secs_f64();
    Ok(Cell {
        free,
        free_check,
        free_seconds: (t1, t2),
        sat,
        sat_check,
        sat_seconds: (t3, t4),
        other: (o, o_check, (t5, t6)),
    })
}

/// The lag-aware law's certified level at one gain cell, re-checked, with
/// wall times (s), and its sampled estimate.
#[derive(Debug, Clone)]
pub struct LagCell {
    /// The search.
    pub level: LagLevel,
    /// Its check.
    pub check: LagChecked,
    /// Search and check times (s).
    pub seconds: (f64, f64),
    /// The saturated level (of V4, with the thrust error).
    pub sat: LagSatLevel,
    /// Its check.
    pub sat_check: LagSatChecked,
    /// Its search and check times (s).
    pub sat_seconds: (f64, f64),
    /// Slices at `z3 = 0`: roll and yaw near the certified set.
    pub slices: Vec<Slice>,
    /// States drawn inside it in the top quarter of the level: with speeds
    /// inside the limits, and of those with an active rate box.
    pub sat_sampled: (usize, usize),
    /// Sampled states with the motor lag, no noise.
    pub ideal: Vec<SampledLagState>,
    /// Sampled states with the motor lag, sensor noise and disturbances.
    pub realistic: Vec<SampledLagState>,
    /// Their settings.
    pub samples: SampleSettings,
}

/// Certify the lag-aware law's level at `scenario`'s gains and motor lag
/// (hover thrust, or `thrust`) and re-check the certificate: `(search, check,
/// (search s, check s))`.
pub fn certify_lag_cell(
    scenario: &Scenario,
    thrust: Option<[f64; 2]>,
    s: &SearchSettings,
) -> Result<(LagLevel, LagChecked, (f64, f64)), RoaError> {
    let problem = LagProblem::of(scenario, thrust)?;
    let t = Instant::now();
    problem.prepare()?;
    let level = certify_lag(&problem, s)?;
    positive(level.certificate.level, "c*_lag", s.max_boxes)?;
    let t1 = t.elapsed().as_secs_f64();
    let t = Instant::now();
    let checked = check_lag(&level.certificate)?;
    Ok((level, checked, (t1, t.elapsed().as_secs_f64())))
}

/// Certify the lag-aware law's saturated level of `V4 = V3 + beta/2 d^2`
/// (at most `cap`) at `scenario`'s gains, motor lag and allocator (hover
/// thrust, or `thrust`) and re-check the certificate.
pub fn certify_lag_sat_cell(
    scenario: &Scenario,
    thrust: Option<[f64; 2]>,
    beta: f64,
    cap: f64,
    s: &SearchSettings,
) -> Result<(LagSatLevel, LagSatChecked, (f64, f64)), RoaError> {
    let problem = LagSatProblem::of(scenario, thrust, beta)?;
    let t = Instant::now();
    let level = certify_lag_sat(&problem, cap, s)?;
    let t1 = t.elapsed().as_secs_f64();
    let t = Instant::now();
    let checked = check_lag_sat(&level.certificate)?;
    Ok((level, checked, (t1, t.elapsed().as_secs_f64())))
}

/// In plain terms: inside `{V2 < level}`, the largest attitude error from
/// rest (deg) and the largest body rate at zero error (rad/s) that every
/// axis allows (the worst principal axis).
pub fn plain_terms(scenario: &Scenario, level: f64) -> (f64, f64) {
    let j = scenario.vehicle().inertia.symmetric_eigenvalues();
    let jmax = j.iter().copied().fold(0.0, f64::max);
    let k5 = scenario.attitude().k5;
    // At rest about axis a: V2 = 1 - cos(theta/2) + 1/2 J_a k5^2 sin^2(theta/2).
    let v2 = |theta: f64| {
        let s = (0.5 * theta).sin();
        1.0 - (0.5 * theta).cos() + 0.5 * jmax * k5 * k5 * s * s
    };
    let (mut lo, mut hi) = (0.0, std::f64::consts::PI);
    if v2(hi) < level {
        lo = hi;
    } else {
        for _ in 0..80 {
            let m = 0.5 * (lo + hi);
            if v2(m) < level { lo = m } else { hi = m }
        }
    }
    (lo.to_degrees(), (2.0 * level / jmax).sqrt())
}

/// Seconds each sampled or slice state is flown.
pub const FLIGHT_S: f64 = 4.0;

/// One slice: a grid over (attitude error about a body axis, body rate
/// about the same axis), each point flown and checked.
#[derive(Debug, Clone)]
pub struct Slice {
    /// Body axis (0 roll, 1 pitch, 2 yaw).
    pub axis: usize,
    /// Attitude errors (deg).
    pub angles: Vec<f64>,
    /// Rates (rad/s).
    pub rates: Vec<f64>,
    /// Per (rate, angle), rate-major: converged without noise (and, for the
    /// corrected law, without motor lag; the lag-aware law's slices fly it).
    pub converged: Vec<bool>,
    /// Per point: the law's torque (the lag-aware law: its rotor targets) attainable.
    pub attainable: Vec<bool>,
    /// Per point: a state of the plant (the lag-aware law's slices start the
    /// rotors at the corrected law's torque, which may lie outside the limits).
    pub state: Vec<bool>,
    /// The principal inertia about the axis (kg m^2), for the level curves.
    pub inertia: f64,
}

/// Fly the slice about `axis` over `[0, max_angle]` deg x `[-max_rate, max_rate]` rad/s.
pub fn slice(scenario: &Scenario, axis: usize, max_angle: f64, max_rate: f64, n: usize) -> Result<Slice, StudyError> {
    let (angles, rates, points) = slice_points(axis, max_angle, max_rate, n);
    let flown = sampled::fly_states(scenario, &points, FLIGHT_S, false, 7)?;
    let problem = RoaProblem::of(scenario, None)?;
    let pr = problem.prepare()?;
    let attainable = points.iter().map(|x| pr.attainable_at(x)).collect();
    let jm = scenario.vehicle().inertia;
    Ok(Slice {
        axis,
        angles,
        rates,
        converged: flown.iter().map(|s| s.converged).collect(),
        attainable,
        state: vec![true; points.len()],
        inertia: jm[(axis, axis)],
    })
}

/// [`slice`] for the lag-aware law with the scenario's motor lag, at `z3 = 0`
/// (the rotors at the corrected law's torque), where `V3 = V2`.
pub fn slice_lag(
    scenario: &Scenario,
    axis: usize,
    max_angle: f64,
    max_rate: f64,
    n: usize,
) -> Result<Slice, StudyError> {
    let (angles, rates, points) = slice_points(axis, max_angle, max_rate, n);
    let points9: Vec<[f64; 9]> =
        points.iter().map(|x| std::array::from_fn(|k| if k < 6 { x[k] } else { 0.0 })).collect();
    let flown = sampled::fly_lag_states(scenario, &points9, FLIGHT_S, 8)?;
    let pr = LagProblem::of(scenario, None)?.prepare()?;
    let jm = scenario.vehicle().inertia;
    Ok(Slice {
        axis,
        angles,
        rates,
        converged: flown.iter().map(|f| f.unwrap_or(false)).collect(),
        attainable: points9.iter().map(|x| !pr.unattainable_at(x)).collect(),
        state: flown.iter().map(Option::is_some).collect(),
        inertia: jm[(axis, axis)],
    })
}

/// The grid of a slice: angles (deg), rates (rad/s) and the states `(e, w)`, rate-major.
fn slice_points(axis: usize, max_angle: f64, max_rate: f64, n: usize) -> (Vec<f64>, Vec<f64>, Vec<[f64; 6]>) {
    let angles: Vec<f64> = (0..n).map(|i| max_angle * (i as f64 + 0.5) / n as f64).collect();
    let rates: Vec<f64> = (0..n).map(|i| -max_rate + 2.0 * max_rate * (i as f64 + 0.5) / n as f64).collect();
    let mut points = Vec::with_capacity(n * n);
    for &w in &rates {
        for &a in &angles {
            let mut x = [0.0; 6];
            x[axis] = (0.5 * a.to_radians()).sin();
            x[3 + axis] = w;
            points.push(x);
        }
    }
    (angles, rates, points)
}

/// One cell of the gain grid.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GridCell {
    /// k5.
    pub k5: f64,
    /// k6.
    pub k6: f64,
    /// c*_free.
    pub free: f64,
    /// The lowest V2 found outside it (float, not certified): an upper bound.
    pub free_upper: f64,
    /// c*_sat, on the coarser sub-grid.
    pub sat: Option<f64>,
}

/// The gain grid: the certified levels on every cell of the gain-region
/// sweep's grid, beside that sweep (the corrected law without motor lag,
/// the theorem's setting) so that they can be overlaid on its heatmap.
#[derive(Debug, Clone)]
pub struct GainGrid {
    /// Cells, k6-major as the sweep's: index = i6 * k5 points + i5.
    pub cells: Vec<GridCell>,
    /// The sub-grid step of c*_sat (every `sat_every`-th point of each axis).
    pub sat_every: usize,
    /// Wall time of the certified levels (s).
    pub seconds: f64,
    /// The gain-region sweep of the corrected law at tau_m = 0 on the same grid.
    pub sweep: crate::study::gain_region::Sweep,
    /// Its wall time (s).
    pub sweep_seconds: f64,
    /// The lag-aware law's level on the same sub-grid (`None` without motor lag).
    pub lag: Option<LagGainGrid>,
}

/// The lag-aware law's certified level c*_lag on the sub-grid, beside its
/// gain-region sweep at the scenario's motor lag.
#[derive(Debug, Clone)]
pub struct LagGainGrid {
    /// Per cell of the grid (k6-major), c*_lag on the sub-grid points
    /// (0 where the budget certified no positive level), `None` elsewhere.
    pub levels: Vec<Option<f64>>,
    /// Wall time of the levels (s).
    pub seconds: f64,
    /// The gain-region sweep of the lag-aware law at the scenario's motor lag.
    pub sweep: crate::study::gain_region::Sweep,
    /// Its wall time (s).
    pub sweep_seconds: f64,
}

/// The certified levels on every cell of the scenario's gain-region grid
/// (c*_free; c*_sat on every `sat_every`-th point of each axis), each search
/// with `settings`, and the gain-region sweep of the corrected law at
/// tau_m = 0 on the same grid. Cells run in parallel; `progress` is called
/// once per certified cell and once per swept cell.
pub fn grid(
    scenario: &Scenario,
    sat_every: usize,
    settings: &CellSettings,
    lag: &SearchSettings,
    progress: &(dyn Fn() + Sync),
) -> Result<GainGrid, StudyError> {
    let g = scenario.gain_region();
    let k5s = crate::study::gain_region::log_grid(g.k5_range[0], g.k5_range[1], g.k5_points);
    let k6s = crate::study::gain_region::log_grid(g.k6_range[0], g.k6_range[1], g.k6_points);
    let sat_every = sat_every.max(1);
    let t = Instant::now();
    let sweep = crate::study::gain_region::sweep(scenario, &crate::control::LawKind::Corrected, 0.0, progress)?;
    let sweep_seconds = t.elapsed().as_secs_f64();
    let at: Vec<(usize, usize)> = (0..k6s.len()).flat_map(|b| (0..k5s.len()).map(move |a| (a, b))).collect();
    let t = Instant::now();
    let cells = at
        .par_iter()
        .map(|&(a, b)| {
            let sc = scenario.with(&[Override::K5(k5s[a]), Override::K6(k6s[b])])?;
            let problem = RoaProblem::of(&sc, None)?;
            let free = certify_free_with_lead(&problem, &settings.free, settings.z_lead)?;
            let sat = if a % sat_every == 0 && b % sat_every == 0 {
                Some(
                    certify_sat_from(&free.certificate, &AllocatorModel::of(&sc), settings.sat_cap, &settings.sat)?
                        .certificate
                        .level,
                )
            } else {
                None
            };
            progress();
            Ok(GridCell { k5: k5s[a], k6: k6s[b], free: free.certificate.level, free_upper: free.upper, sat })
        })
        .collect::<Result<Vec<GridCell>, StudyError>>()?;
    let seconds = t.elapsed().as_secs_f64();
    let tau_m = scenario.vehicle().tau_m;
    let lag_grid = if tau_m > 0.0 {
        let t = Instant::now();
        let sweep = crate::study::gain_region::sweep(scenario, &crate::control::LawKind::LagAware, tau_m, progress)?;
        let sweep_seconds = t.elapsed().as_secs_f64();
        let t = Instant::now();
        let levels = at
            .par_iter()
            .map(|&(a, b)| {
                if a % sat_every != 0 || b % sat_every != 0 {
                    return Ok(None);
                }
                let sc = scenario.with(&[Override::K5(k5s[a]), Override::K6(k6s[b])])?;
                let level = match certify_lag(&LagProblem::of(&sc, None)?, lag) {
                    Ok(l) => l.certificate.level,
                    // The budget certified no positive level: 0 is the lower bound it proves.
                    Err(RoaError::Unsupported(_)) => 0.0,
                    Err(e) => return Err(e.into()),
                };
                progress();
                Ok(Some(level))
            })
            .collect::<Result<Vec<Option<f64>>, StudyError>>()?;
        Some(LagGainGrid { levels, seconds: t.elapsed().as_secs_f64(), sweep, sweep_seconds })
    } else {
        None
    };
    Ok(GainGrid { cells, sat_every, seconds, sweep, sweep_seconds, lag: lag_grid })
}

/// The whole study.
#[derive(Debug, Clone)]
pub struct RoaStudy {
    /// The scenario's gain cell.
    pub cell: Cell,
    /// Sampled states without lag or noise.
    pub ideal: Vec<SampledState>,
    /// Sampled states with the scenario's motor lag, noise and disturbances.
    pub realistic: Vec<SampledState>,
    /// Their settings.
    pub samples: SampleSettings,
    /// Slices: roll and yaw, each near the certified set and over the full range.
    pub slices: Vec<Slice>,
    /// The gain grid.
    pub grid: GainGrid,
    /// The settings it ran with.
    pub settings: StudySettings,
    /// The lag-aware law at the scenario's gains (`None` when the scenario has no motor lag).
    pub lag: Option<LagCell>,
    /// The certified envelope of the corrected law at the scenario's gains.
    pub envelope: EnvelopeCell,
    /// The envelope of the tuned gains (`None`: no tuned scenario was given).
    pub tuned: Option<TunedEnvelope>,
    /// The worker threads it ran on (what the report prints beside its times).
    pub threads: usize,
    /// Wall time of the whole study (s).
    pub wall_seconds: f64,
}

/// The first envelope: 10 deg of attitude error, 0.3 rad/s per axis.
pub const E1: Envelope = Envelope { attitude_deg: 10.0, rate: 0.3 };
/// Its aim: 30 deg, 1 rad/s.
pub const E2: Envelope = Envelope { attitude_deg: 30.0, rate: 1.0 };

/// E1 certified at the scenario's gains (or, where that is refused, the
/// largest envelope of its shape a best-first search certifies), its
/// re-check, and flights from inside it and from E1.
#[derive(Debug, Clone)]
pub struct EnvelopeCell {
    /// The certificate and its search's figures.
    pub largest: LargestEnvelope,
    /// Why E1 itself was refused at the level that holds it (`None`: it is certified).
    pub e1_refused: Option<String>,
    /// The box budget of each of E1's subtrees.
    pub e1_boxes: usize,
    /// The certificate's re-check.
    pub checked: EnvelopeChecked,
    /// Search and check wall times (s).
    pub seconds: (f64, f64),
    /// The largest V2 over E1 and over E2 (estimated from their extreme points).
    pub v2_needed: (f64, f64),
    /// States drawn inside the certified envelope, flown.
    pub flown: Vec<SampledState>,
    /// States drawn inside E1, flown.
    pub flown_e1: Vec<SampledState>,
    /// [`EnvelopeProblem::yaw_coupling`].
    pub yaw_coupling: Option<f64>,
}

/// `n` states drawn uniformly in `env` (the ball of attitude errors times the box of rates).
pub fn envelope_states(env: &Envelope, n: usize, seed: u64) -> Vec<[f64; 6]> {
    let r = (env.attitude_deg.to_radians() * 0.5).sin();
    let mut s = seed;
    let mut next = || {
        s = crate::sim::seed::splitmix64(s);
        (s >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0
    };
    let mut out = Vec::with_capacity(n);
    while out.len() < n {
        let e = [next(), next(), next()];
        if e[0] * e[0] + e[1] * e[1] + e[2] * e[2] > 1.0 {
            continue;
        }
        out.push([e[0] * r, e[1] * r, e[2] * r, next() * env.rate, next() * env.rate, next() * env.rate]);
    }
    out
}

/// Certify E1 at the level that holds it, every subtree with at most
/// `e1_boxes` boxes; where that is refused, the largest envelope of its
/// shape a best-first search certifies (`settings`). Then fly states from it and from E1.
pub fn envelope_cell(
    scenario: &Scenario,
    e1_boxes: usize,
    settings: &SearchSettings,
) -> Result<EnvelopeCell, StudyError> {
    let problem = RoaProblem::of(scenario, None)?;
    let alloc = AllocatorModel::of(scenario);
    let t = Instant::now();
    let certified = certify_envelope_shard(&problem, &alloc, &E1, crate::study::shard::Shard::ALL, e1_boxes, Z_LEAD);
    let search = t.elapsed().as_secs_f64();
    let (largest, e1_refused, checked, seconds) = match certified {
        Ok((shard, claims)) => {
            // The merge joins the subtrees and re-checks the joined certificate: that check is the one timed.
            let t = Instant::now();
            let (certificate, checked) = merge_envelope(&[shard])?;
            let check = t.elapsed().as_secs_f64();
            let boxes = certificate.boxes();
            let (upper, counterexample) = lowest_rising(&EnvelopeProblem::new(&problem, &alloc)?, super::MAX_LEVEL);
            let largest =
                LargestEnvelope { certificate, scale: 1.0, upper, counterexample, boxes, claims, budget_hit: false };
            (largest, None, checked, (search, check))
        }
        Err(e) => {
            let t = Instant::now();
            let largest = largest_envelope(&problem, &alloc, &E1, super::MAX_LEVEL, settings)?;
            let search = t.elapsed().as_secs_f64();
            let t = Instant::now();
            let checked = check_envelope(&largest.certificate)?;
            (largest, Some(e.to_string()), checked, (search, t.elapsed().as_secs_f64()))
        }
    };
    let p = EnvelopeProblem::new(&problem, &alloc)?;
    let v2_needed = (p.v2_max_estimate(&E1), p.v2_max_estimate(&E2));
    let flown =
        sampled::fly_states(scenario, &envelope_states(&largest.certificate.envelope, 500, 11), FLIGHT_S, false, 11)?;
    let flown_e1 = sampled::fly_states(scenario, &envelope_states(&E1, 500, 12), FLIGHT_S, false, 12)?;
    let yaw_coupling = p.yaw_coupling();
    Ok(EnvelopeCell { largest, e1_refused, e1_boxes, checked, seconds, v2_needed, flown, flown_e1, yaw_coupling })
}

/// The leads a pilot compares ([`pilot_lead`]): 0 to the paper's.
pub const PILOT_LEADS: std::ops::RangeInclusive<u32> = 0..=Z_LEAD;
/// The pilot's envelope: E1 at this scale, every subtree with at most [`PILOT_BOXES`] boxes.
pub const PILOT_SCALE: f64 = 0.5;
/// The pilot's budget per subtree.
pub const PILOT_BOXES: usize = 200_000;
/// The scales of E1 the envelope of other gains is tried at, largest first.
pub const TRIED_SCALES: [f64; 6] = [1.0, 0.9, 0.8, 0.7, 0.6, 0.5];

/// The envelope of E1's shape certified for another scenario's gains (the
/// corrected law tuned in reports/tuning), with the split rule's lead chosen
/// by a pilot: the synthesis beside the certificate.
#[derive(Debug, Clone)]
pub struct TunedEnvelope {
    /// The gains' source, as given.
    pub source: String,
    /// Its gains.
    pub k5: f64,
    /// Its gains.
    pub k6: f64,
    /// The pilot: per lead, the boxes that certified [`PILOT_SCALE`] times E1 (`None`: not within the budget).
    pub pilot: Vec<(u32, Option<usize>)>,
    /// The lead taken: the pilot's fewest boxes.
    pub z_lead: u32,
    /// The lowest V2 of a state where V2 rises with the allocator's torque, found by rays and random states.
    pub rising: f64,
    /// That state (e, w in rad/s), where one was found.
    pub rising_at: Option<[f64; 6]>,
    /// The level that holds E1 at these gains.
    pub e1_level: f64,
    /// The box budget of each subtree.
    pub max_boxes: usize,
    /// The scales of E1 tried, largest first, each with why it was refused (`None`: certified).
    pub tried: Vec<(f64, Option<String>)>,
    /// The largest certified: its certificate, re-check, search and check times (s) and states drawn in it, flown.
    pub certified: Option<TunedCertified>,
}

/// The largest envelope certified for the tuned gains.
#[derive(Debug, Clone)]
pub struct TunedCertified {
    /// The certificate (merged, re-checked).
    pub certificate: EnvelopeCertificate,
    /// Its re-check.
    pub checked: EnvelopeChecked,
    /// Search and check wall times (s).
    pub seconds: (f64, f64),
    /// Its boxes.
    pub boxes: usize,
    /// States drawn inside it, flown on the full attitude plant.
    pub flown: Vec<SampledState>,
}

/// The lead of the split rule that certifies `envelope` in the fewest
/// boxes among `leads` (each subtree at most `max_boxes`), with every
/// lead's count (`None`: not within the budget); [`Z_LEAD`] where none closes.
pub fn pilot_lead(
    problem: &RoaProblem,
    alloc: &AllocatorModel,
    envelope: &Envelope,
    leads: std::ops::RangeInclusive<u32>,
    max_boxes: usize,
) -> (u32, Vec<(u32, Option<usize>)>) {
    let counts: Vec<(u32, Option<usize>)> = leads
        .map(|lead| {
            let n = certify_envelope_shard(problem, alloc, envelope, crate::study::shard::Shard::ALL, max_boxes, lead)
                .ok()
                .map(|(shard, _)| shard.boxes());
            (lead, n)
        })
        .collect();
    let best = counts.iter().filter_map(|&(l, n)| n.map(|n| (n, l))).min().map_or(Z_LEAD, |(_, l)| l);
    (best, counts)
}

/// Certify the largest of [`TRIED_SCALES`] times E1 for `scenario`'s gains
/// (the corrected law), each subtree with at most `max_boxes` boxes, at the
/// lead [`pilot_lead`] chooses; a scale whose level reaches a state where V2
/// rises is refused without a search.
pub fn tuned_envelope(scenario: &Scenario, source: &str, max_boxes: usize) -> Result<TunedEnvelope, StudyError> {
    let problem = RoaProblem::of(scenario, None)?;
    let alloc = AllocatorModel::of(scenario);
    let (z_lead, pilot) = pilot_lead(&problem, &alloc, &E1.scaled(PILOT_SCALE), PILOT_LEADS, PILOT_BOXES);
    let p = EnvelopeProblem::new(&problem, &alloc)?;
    let (rising, rising_at) = lowest_rising(&p, super::MAX_LEVEL);
    let (e1_level, _) = p.envelope_level(&E1);
    let mut tried = Vec::new();
    let mut certified = None;
    for scale in TRIED_SCALES {
        let env = E1.scaled(scale);
        let (level, _) = p.envelope_level(&env);
        if level >= rising {
            tried.push((
                scale,
                Some(format!("its level V2 < {level:.4e} holds a state where V2 rises (V2 = {rising:.4e})")),
            ));
            continue;
        }
        let t = Instant::now();
        match certify_envelope_shard(&problem, &alloc, &env, crate::study::shard::Shard::ALL, max_boxes, z_lead) {
            Ok((shard, _)) => {
                let search = t.elapsed().as_secs_f64();
                let t = Instant::now();
                let (certificate, checked) = merge_envelope(&[shard])?;
                let check = t.elapsed().as_secs_f64();
                let flown = sampled::fly_states(scenario, &envelope_states(&env, 500, 13), FLIGHT_S, false, 13)?;
                let boxes = certificate.boxes();
                tried.push((scale, None));
                certified = Some(TunedCertified { certificate, checked, seconds: (search, check), boxes, flown });
                break;
            }
            Err(e) => tried.push((scale, Some(e.to_string()))),
        }
    }
    let g = scenario.attitude().gains();
    Ok(TunedEnvelope {
        source: source.into(),
        k5: g.k5,
        k6: g.k6,
        pilot,
        z_lead,
        rising,
        rising_at,
        e1_level,
        max_boxes,
        tried,
        certified,
    })
}

/// Settings of the whole study.
#[derive(Debug, Clone, Copy)]
pub struct StudySettings {
    /// The scenario cell's searches.
    pub cell: CellSettings,
    /// The grid's searches (smaller budgets).
    pub grid: CellSettings,
    /// The c*_sat sub-grid step (every so many points of each axis of the gain-region grid).
    pub sat_every: usize,
    /// Sampled states per estimate.
    pub samples: usize,
    /// The lag-aware law's search.
    pub lag: SearchSettings,
    /// Its saturated search.
    pub lag_sat: SearchSettings,
    /// Its searches on the gain sub-grid.
    pub grid_lag: SearchSettings,
    /// The weight beta of the thrust error in V4 (1/N^2).
    pub beta: f64,
    /// E1's certification: the box budget of each of its subtrees.
    pub e1_boxes: usize,
    /// Where E1 is refused, the search for the largest envelope of its shape (best first, for the largest level).
    pub envelope: SearchSettings,
    /// The tuned gains' envelope: the box budget of each subtree.
    pub tuned_boxes: usize,
}

impl Default for StudySettings {
    fn default() -> Self {
        Self {
            cell: CellSettings::default(),
            // Coarse budgets: a coarse search's level is a lower bound of a
            // fine one's (tests/roa.rs), and the grid has 1,600 cells.
            grid: CellSettings {
                free: SearchSettings { rel_gap: 0.05, max_boxes: 30_000 },
                sat: SearchSettings { rel_gap: 0.05, max_boxes: 300_000 },
                sat_cap: super::MAX_LEVEL,
                z_lead: 0,
            },
            sat_every: 4,
            samples: 4000,
            lag: SearchSettings { rel_gap: 0.05, max_boxes: 1_000_000 },
            lag_sat: SearchSettings { rel_gap: 0.05, max_boxes: 1_000_000 },
            grid_lag: SearchSettings { rel_gap: 0.05, max_boxes: 20_000 },
            beta: super::v3::DEFAULT_BETA,
            e1_boxes: 8_000_000,
            envelope: SearchSettings { rel_gap: 0.02, max_boxes: 1_000_000 },
            tuned_boxes: 2_000_000,
        }
    }
}

/// Run the study on `scenario` (the corrected law at its gains).
///
/// With `tuned` (a scenario of tuned gains and where it came from), the
/// largest envelope of E1's shape for those gains too ([`tuned_envelope`]).
pub fn roa_study(
    scenario: &Scenario,
    tuned: Option<(&Scenario, &str)>,
    s: &StudySettings,
    progress: &(dyn Fn() + Sync),
) -> Result<RoaStudy, StudyError> {
    let start = Instant::now();
    let cell = certify_cell(scenario, None, &s.cell)?;
    progress();
    let samples =
        SampleSettings { samples: s.samples, horizon: FLIGHT_S, levels: (1e-4, 1e2), seed: 1, realistic: false };
    let ideal = sampled::sampled(scenario, &samples)?;
    let realistic = sampled::sampled(scenario, &SampleSettings { realistic: true, ..samples })?;
    progress();
    let (a_free, w_free) = plain_terms(scenario, cell.sat.certificate.level);
    let mut slices = Vec::new();
    for axis in [0, 2] {
        slices.push(slice(scenario, axis, 4.0 * a_free.max(0.5), 4.0 * w_free.max(0.05), 32)?);
        slices.push(slice(scenario, axis, 180.0, 20.0, 32)?);
        progress();
    }
    let grid = grid(scenario, s.sat_every, &s.grid, &s.grid_lag, progress)?;
    let envelope = envelope_cell(scenario, s.e1_boxes, &s.envelope)?;
    progress();
    let tuned = tuned.map(|(sc, source)| tuned_envelope(sc, source, s.tuned_boxes)).transpose()?;
    progress();
    let lag = if scenario.vehicle().tau_m > 0.0 {
        let (level, check, seconds) = certify_lag_cell(scenario, None, &s.lag)?;
        let (sat, sat_check, sat_seconds) = certify_lag_sat_cell(scenario, None, s.beta, super::MAX_LEVEL, &s.lag_sat)?;
        let samples = SampleSettings { levels: (1e-5, 1e2), seed: 2, ..samples };
        let ideal = sampled::sampled_lag(scenario, &samples)?;
        let realistic = sampled::sampled_lag(scenario, &SampleSettings { realistic: true, ..samples })?;
        progress();
        let sat_sampled =
            LagSatProblem::of(scenario, None, s.beta)?.prepare()?.saturated_share(sat.certificate.level, 20_000, 3);
        let (a_lag, w_lag) = plain_terms(scenario, level.certificate.level);
        let mut slices = Vec::new();
        for axis in [0, 2] {
            slices.push(slice_lag(scenario, axis, 4.0 * a_lag.max(0.1), 4.0 * w_lag.max(0.01), 32)?);
        }
        progress();
        Some(LagCell {
            level,
            check,
            seconds,
            sat,
            sat_check,
            sat_seconds,
            sat_sampled,
            slices,
            ideal,
            realistic,
            samples,
        })
    } else {
        None
    };
    Ok(RoaStudy {
        cell,
        ideal,
        realistic,
        samples,
        slices,
        grid,
        settings: *s,
        lag,
        envelope,
        tuned,
        threads: rayon::current_num_threads(),
        wall_seconds: start.elapsed().as_secs_f64(),
    })
}

/// The largest roll (or pitch) torque at hover with the other axes at zero
/// (N m): the hover squared speed can move by at most its distance to the
/// nearer speed limit on the two rotors of the roll pair.
pub fn roll_authority(scenario: &Scenario) -> f64 {
    let v = scenario.vehicle();
    let g = &v.geometry;
    let k_f = g.rotors().first().map_or(0.0, |r| r.k_f);
    let u_hover = v.mass * v.gravity / (g.len() as f64 * k_f);
    let (umin, umax) = (v.speed_min * v.speed_min, v.speed_max * v.speed_max);
    v.arm_length * k_f * 2.0 * (u_hover - umin).min(umax - u_hover)
}
