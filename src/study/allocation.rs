//! Allocators judged twice: against the demand (do they reverse or enlarge
//! a torque axis that gives way?) and in the closed loop (how the vehicle
//! flies with each, across motor lags). `reports/allocation.md` renders it.

use rayon::prelude::*;

use nalgebra::Vector3;

use super::StudyError;
use crate::allocation::{
    AXIS_TOLERANCE, AllocStatus, Allocator, AllocatorKind, AttainableRanges, ExactSolver, Rotor, RotorGeometry,
    RotorLimits, RotorVector, Spin, Wrench, ranges, standard_demands,
};
use crate::control::LawKind;
use crate::params::{Override, Scenario};
use crate::sim::SimError;

/// Demands of the sign study: thrust in [2, 30] N, roll and pitch torque in
/// +-4 N m, yaw in +-6 N m, uniform (the ranges of the issue that found the
/// reversals), drawn from a fixed stream so the report is reproducible.
pub const SIGN_DEMANDS: usize = 100_000;

/// What one allocator did to the saturating demands of the sign study.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SignCounts {
    /// The allocator.
    pub kind: AllocatorKind,
    /// Demands it could not meet.
    pub saturating: usize,
    /// Of those, demands where some torque axis that gave way was delivered
    /// with the opposite sign (or, demanded zero, non-zero).
    pub reversed: usize,
    /// Demands where some torque axis that gave way was delivered larger
    /// than demanded, same sign.
    pub enlarged: usize,
    /// Demands with a reversed or enlarged axis (each counted once).
    pub either: usize,
    /// Of `either`, how many had the yaw axis reversed or enlarged.
    pub yaw: usize,
}

/// How a delivered torque component relates to its demand, on an axis that
/// gave way: `None` when it lies between 0 and the demand.
/// The bounded QP's own bounds carry the slack `tol` (`QpData::axis_bounds`)
/// and the delivered wrench is recomputed from u, which rounds by ~1e-16 of
/// it: the bound check allows that rounding on top.
fn axis_fault(d: f64, w: f64, tol: f64) -> Option<bool> {
    if (w - d).abs() <= tol {
        return None;
    }
    let (lo, hi) = (d.min(0.0), d.max(0.0));
    let slack = tol * (1.0 + 1e-9) + 1e-12;
    if w >= lo - slack && w <= hi + slack {
        None
    } else {
        // true: reversed (or invented on a zero demand); false: enlarged.
        Some(w * d < 0.0 || d.abs() <= tol)
    }
}

/// splitmix64 in [0, 1): a fixed stream (the sign study's demands).
fn uniform(state: &mut u64) -> f64 {
    *state = state.wrapping_add(0x9E37_79B9_7F4A_7C15);
    let mut z = *state;
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    ((z ^ (z >> 31)) >> 11) as f64 / (1u64 << 53) as f64
}

/// The sign study's demands.
pub fn sign_demands(count: usize) -> Vec<Wrench> {
    let mut s = 2026u64;
    (0..count)
        .map(|_| {
            Wrench::new(
                2.0 + 28.0 * uniform(&mut s),
                8.0 * uniform(&mut s) - 4.0,
                8.0 * uniform(&mut s) - 4.0,
                12.0 * uniform(&mut s) - 6.0,
            )
        })
        .collect()
}

/// Count reversed and enlarged axes per allocator on `demands`.
pub fn sign_counts(
    scenario: &Scenario,
    kinds: &[AllocatorKind],
    demands: &[Wrench],
) -> Result<Vec<SignCounts>, StudyError> {
    let v = scenario.vehicle();
    let a = scenario.allocation();
    let mut out = Vec::new();
    for &kind in kinds {
        let mut alloc = Allocator::new(kind, &v.geometry, a.weights, a.regularization, v.speed_min, v.speed_max)
            .map_err(|source| StudyError::Allocation { allocator: kind.name(), source })?;
        let scale = alloc.qp().axis_scale;
        let mut c = SignCounts { kind, saturating: 0, reversed: 0, enlarged: 0, either: 0, yaw: 0 };
        for d in demands {
            let r = alloc.allocate(d).map_err(|source| StudyError::Allocation { allocator: kind.name(), source })?;
            if r.status == AllocStatus::Exact {
                continue;
            }
            c.saturating += 1;
            let faults: Vec<(usize, bool)> = (1..4)
                .filter_map(|k| axis_fault(d[k], r.wrench[k], AXIS_TOLERANCE * scale[k]).map(|f| (k, f)))
                .collect();
            c.reversed += usize::from(faults.iter().any(|&(_, rev)| rev));
            c.enlarged += usize::from(faults.iter().any(|&(_, rev)| !rev));
            c.either += usize::from(!faults.is_empty());
            c.yaw += usize::from(faults.iter().any(|&(k, _)| k == 3));
        }
        out.push(c);
    }
    Ok(out)
}

/// One closed-loop flight of the lag table.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LoopCell {
    /// Peak Phi after the first second (deg); `None` when the run diverged.
    pub peak_phi_deg: Option<f64>,
    /// Time the allocator could not meet the demand (s), up to the end or the divergence.
    pub time_saturated: f64,
    /// Largest |yaw rate| flown (rad/s).
    pub max_yaw_rate: f64,
}

/// The closed-loop table: one law and allocator per row, one motor lag per column.
#[derive(Debug, Clone, PartialEq)]
pub struct LoopTable {
    /// Speed flown (m/s).
    pub speed: f64,
    /// The run's seed.
    pub seed: u64,
    /// Motor time constants (s), the columns.
    pub taus: Vec<f64>,
    /// Rows: law, allocator and one cell per lag.
    pub rows: Vec<(LawKind, AllocatorKind, Vec<LoopCell>)>,
}

/// Fly the paper's mission once per (law, allocator, lag), every
/// uncertainty on, the same seed: the allocator's share of what the lag
/// study measures, apart from the lag's.
pub fn loop_table(
    scenario: &Scenario,
    rows: &[(LawKind, AllocatorKind)],
    taus: &[f64],
    speed: f64,
    seed: u64,
) -> Result<LoopTable, StudyError> {
    let jobs: Vec<(usize, usize)> = (0..rows.len()).flat_map(|r| (0..taus.len()).map(move |t| (r, t))).collect();
    let cells: Vec<Result<LoopCell, StudyError>> = jobs
        .par_iter()
        .map(|&(r, t)| {
            let (law, kind) = rows[r];
            let sc = scenario.with(&[Override::Law(law), Override::Allocator(kind), Override::TauM(taus[t])])?;
            let mut sim = sc.run_builder(speed)?.seed(seed).build().map_err(|e| StudyError::Run {
                speed_index: 0,
                run: 0,
                seed,
                source: e,
            })?;
            let (mut peak, mut pinned, mut yaw) = (0.0_f64, 0u64, 0.0_f64);
            let dt = sim.dt();
            let res = sim.run(|s| {
                if s.t >= 1.0 {
                    peak = peak.max(s.phi);
                }
                pinned += u64::from(s.saturated);
                yaw = yaw.max(s.w.z.abs());
            });
            let peak_phi_deg = match res {
                Ok(_) => Some(peak.to_degrees()),
                Err(SimError::Diverged { .. }) => None,
                Err(e) => return Err(StudyError::Run { speed_index: 0, run: 0, seed, source: e }),
            };
            Ok(LoopCell { peak_phi_deg, time_saturated: pinned as f64 * dt, max_yaw_rate: yaw })
        })
        .collect();
    let cells: Vec<LoopCell> = cells.into_iter().collect::<Result<_, _>>()?;
    let out =
        rows.iter().zip(cells.chunks(taus.len().max(1))).map(|(&(law, kind), row)| (law, kind, row.to_vec())).collect();
    Ok(LoopTable { speed, seed, taus: taus.to_vec(), rows: out })
}

/// The allocators drawn and tabled (each clarabel variant solves the same
/// problem as its exact one; the page states how closely they agree).
pub const KINDS: [AllocatorKind; 4] =
    [AllocatorKind::Exact, AllocatorKind::ExactWls, AllocatorKind::Clip, AllocatorKind::Px4];
/// Each exact solver with the clarabel reference that checks it.
pub const REFERENCES: [(AllocatorKind, AllocatorKind); 2] =
    [(AllocatorKind::Exact, AllocatorKind::Clarabel), (AllocatorKind::ExactWls, AllocatorKind::ClarabelWls)];

/// One allocator's results: per demand (demanded, achieved, status).
pub type AllocatorRows = (AllocatorKind, Vec<(Wrench, Wrench, AllocStatus)>);

/// Allocation results: per allocator of `kinds`, per standard demand, the achieved wrench.
pub fn evaluate(
    scenario: &Scenario,
    kinds: &[AllocatorKind],
) -> Result<Vec<AllocatorRows>, crate::allocation::AllocationError> {
    let v = scenario.vehicle();
    let a = scenario.allocation();
    let mut out = Vec::new();
    for &kind in kinds {
        let mut alloc = Allocator::new(kind, &v.geometry, a.weights, a.regularization, v.speed_min, v.speed_max)?;
        let mut rows = Vec::new();
        for d in standard_demands() {
            let r = alloc.allocate(&d)?;
            rows.push((d, r.wrench, r.status));
        }
        out.push((kind, rows));
    }
    Ok(out)
}

/// A demand that shows the mechanism, and what each allocator did with it.
pub struct MechanismCase {
    /// What the demand is.
    pub what: String,
    /// The demand.
    pub demand: Wrench,
    /// Per allocator of [`KINDS`]: the delivered wrench and the rotor speeds (rad/s).
    pub delivered: Vec<(AllocatorKind, Wrench, RotorVector)>,
}

/// Everything the page shows, computed: the standard sweeps, the sign
/// study, the closed-loop table.
pub struct AllocationStudy {
    /// Full scale of each wrench axis (N, N m).
    pub axis_scale: Wrench,
    /// Two demands that show the mechanism.
    pub cases: Vec<MechanismCase>,
    /// Per allocator of [`KINDS`], the standard demands.
    pub sweeps: Vec<AllocatorRows>,
    /// Largest |achieved wrench| difference between each exact solver and its
    /// clarabel reference over the standard and the sign-study demands, relative to full scale.
    pub reference_gap: Vec<(AllocatorKind, AllocatorKind, f64)>,
    /// The sign study on the first 400 demands (the size) and on all.
    pub signs_400: Vec<SignCounts>,
    /// The same on [`SIGN_DEMANDS`] demands.
    pub signs: Vec<SignCounts>,
    /// The closed-loop table.
    pub table: LoopTable,
    /// Each single rotor failure of the scenario's vehicle and of a hexa-
    /// and an octocopter ring with its arms and rotors ([`rotor_out`]).
    pub rotor_out: Vec<RotorOutRow>,
    /// Hover's error with rotor 1 of the scenario's vehicle out, with the
    /// scenario's weights and with near-strict ones ([`hover_share`]).
    pub hover_shares: [HoverShare; 2],
    /// Wall time of the whole study (s) and the threads it ran on.
    pub wall: f64,
    /// Worker threads.
    pub threads: usize,
}

/// Motor lags of the closed-loop table (s).
pub const LOOP_TAUS: [f64; 5] = [0.02, 0.05, 0.08, 0.10, 0.15];
/// Speed (m/s) and seed of the closed-loop table: the fastest of the paper's
/// mission, and a seed of the Monte Carlo study's kind.
pub const LOOP_SPEED: f64 = 2.0;
/// Seed of the closed-loop table's runs.
pub const LOOP_SEED: u64 = 5;

/// Run everything `reports/allocation.md` shows.
pub fn study(scenario: &Scenario) -> Result<AllocationStudy, StudyError> {
    let start = std::time::Instant::now();
    let alloc_err = StudyError::Allocator;
    let sweeps = evaluate(scenario, &KINDS).map_err(alloc_err)?;
    let demands = sign_demands(SIGN_DEMANDS);
    let v = scenario.vehicle();
    let a = scenario.allocation();
    let mk = |k: AllocatorKind| {
        Allocator::new(k, &v.geometry, a.weights, a.regularization, v.speed_min, v.speed_max).map_err(alloc_err)
    };
    let mut reference_gap = Vec::new();
    for (ex, cl) in REFERENCES {
        let mut e = mk(ex)?;
        let mut c = mk(cl)?;
        let scale = e.qp().axis_scale;
        let mut gap = 0.0_f64;
        // clarabel costs ~0.2 ms a solve: every 50th sign-study demand.
        for d in standard_demands().iter().chain(demands.iter().step_by(50)) {
            let (we, wc) = (e.allocate(d).map_err(alloc_err)?.wrench, c.allocate(d).map_err(alloc_err)?.wrench);
            for k in 0..4 {
                gap = gap.max((we[k] - wc[k]).abs() / scale[k]);
            }
        }
        reference_gap.push((ex, cl, gap));
    }
    let signs_400 = sign_counts(scenario, &KINDS, &demands[..400])?;
    let signs = sign_counts(scenario, &KINDS, &demands)?;
    let mut rows: Vec<(LawKind, AllocatorKind)> = KINDS.iter().map(|&k| (LawKind::Corrected, k)).collect();
    rows.push((LawKind::LagAware, AllocatorKind::Exact));
    rows.push((LawKind::LagAware, AllocatorKind::Clip));
    let table = loop_table(scenario, &rows, &LOOP_TAUS, LOOP_SPEED, LOOP_SEED)?;
    let hover = v.mass * v.gravity;
    let mut cases = Vec::new();
    for (what, d) in [
        ("hover, a roll the rotors cannot give", Wrench::new(hover, 3.0, 0.0, 0.0)),
        ("hover, roll at the limit and a positive yaw", Wrench::new(hover, 2.339, -0.062, 2.602)),
    ] {
        let mut rows = Vec::new();
        for k in KINDS {
            let r = mk(k)?.allocate(&d).map_err(alloc_err)?;
            rows.push((k, r.wrench, r.speeds));
        }
        cases.push(MechanismCase { what: what.to_string(), demand: d, delivered: rows });
    }
    Ok(AllocationStudy {
        axis_scale: mk(AllocatorKind::ExactWls)?.qp().axis_scale,
        cases,
        sweeps,
        reference_gap,
        signs_400,
        signs,
        table,
        rotor_out: rotor_out(scenario)?,
        hover_shares: [
            hover_share(scenario, a.weights).map_err(alloc_err)?,
            hover_share(scenario, strict_weights(a.weights)).map_err(alloc_err)?,
        ],
        wall: start.elapsed().as_secs_f64(),
        threads: rayon::current_num_threads(),
    })
}

/// One row of the rotor-out table.
#[derive(Debug, Clone, PartialEq)]
pub struct RotorOutRow {
    /// Which vehicle: the scenario's, or a ring of 6 or 8 rotors.
    pub vehicle: &'static str,
    /// Its rotor count.
    pub rotors: usize,
    /// The rotor held at 0 rpm (0-based), or none.
    pub out: Option<usize>,
    /// What the scenario's allocator can still deliver.
    pub ranges: AttainableRanges,
}

/// A ring of `n` rotors at the scenario's arm length, alternating spins
/// (rotor 1 on x_b, clockwise), with the scenario's coefficients.
pub fn ring(scenario: &Scenario, n: usize) -> Result<RotorGeometry, crate::allocation::geometry::GeometryError> {
    let v = scenario.vehicle();
    let (k_f, k_tau) = (v.geometry.rotors()[0].k_f, v.geometry.rotors()[0].k_tau);
    let rotors = (0..n)
        .map(|i| {
            let a = 2.0 * std::f64::consts::PI * i as f64 / n as f64;
            Rotor {
                position: Vector3::new(v.arm_length * a.cos(), v.arm_length * a.sin(), 0.0),
                spin: if i % 2 == 0 { Spin::Cw } else { Spin::Ccw },
                k_f,
                k_tau,
            }
        })
        .collect::<Vec<_>>();
    RotorGeometry::new(&rotors)
}

/// Each single rotor failure (held at 0 rpm, `RotorLimits::with_failed`, the
/// others at the scenario's speed range) of the scenario's vehicle and of a
/// hexa- and an octocopter ring: the thrust and torque ranges left at the
/// hover thrust ([`ranges`]) with the scenario's allocator's objective.
pub fn rotor_out(scenario: &Scenario) -> Result<Vec<RotorOutRow>, StudyError> {
    let v = scenario.vehicle();
    let a = scenario.allocation();
    let hover = v.mass * v.gravity;
    let geometry_err = StudyError::Geometry;
    let layouts = [
        ("scenario's vehicle", v.geometry.clone()),
        ("hexacopter", ring(scenario, 6).map_err(geometry_err)?),
        ("octocopter", ring(scenario, 8).map_err(geometry_err)?),
    ];
    let mut rows = Vec::new();
    for (vehicle, g) in &layouts {
        let all = RotorLimits::uniform(g.len(), v.speed_min, v.speed_max);
        for out in std::iter::once(None).chain((0..g.len()).map(Some)) {
            let limits = out.map_or(all, |i| all.with_failed(i));
            let r = ranges(g, a.weights, a.regularization, &limits, a.allocator.torque_bounds(), hover)
                .map_err(StudyError::Allocator)?;
            rows.push(RotorOutRow { vehicle, rotors: g.len(), out, ranges: r });
        }
    }
    Ok(rows)
}

/// Hover's error on each axis with one rotor out, relative to the axis' full scale.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HoverShare {
    /// The weights `[thrust, roll, pitch, yaw]` of the `exact-wls` objective.
    pub weights: [f64; 4],
    /// |achieved - demanded| per axis, % of full scale.
    pub percent: [f64; 4],
}

/// Near-strict priorities: thrust x10, roll and pitch x100, yaw x0.01.
pub fn strict_weights(w: [f64; 4]) -> [f64; 4] {
    [w[0] * 10.0, w[1] * 100.0, w[2] * 100.0, w[3] * 0.01]
}

/// Which axis carries the loss at hover with rotor 1 of the scenario's
/// vehicle out, for the unbounded objective (`exact-wls`) with `weights`.
pub fn hover_share(scenario: &Scenario, weights: [f64; 4]) -> Result<HoverShare, crate::allocation::AllocationError> {
    let v = scenario.vehicle();
    let a = scenario.allocation();
    let hover = v.mass * v.gravity;
    let all = RotorLimits::uniform(v.geometry.len(), v.speed_min, v.speed_max).with_failed(0);
    let mut s = ExactSolver::with_limits(&v.geometry, weights, a.regularization, &all)?;
    let r = s.allocate(&Wrench::new(hover, 0.0, 0.0, 0.0))?;
    let e = r.wrench - r.demanded;
    Ok(HoverShare { weights, percent: std::array::from_fn(|k| 100.0 * e[k].abs() / s.qp().axis_scale[k]) })
}

#[cfg(test)]
mod tests {
    use super::axis_fault;

    #[test]
    fn axis_faults_are_classified() {
        let tol = 1e-6;
        assert_eq!(axis_fault(2.0, 2.0, tol), None, "met");
        assert_eq!(axis_fault(2.0, 1.0, tol), None, "gave way, same sign, smaller");
        assert_eq!(axis_fault(2.0, -0.5, tol), Some(true), "reversed");
        assert_eq!(axis_fault(0.0, -0.5, tol), Some(true), "invented");
        assert_eq!(axis_fault(-1.0, -1.5, tol), Some(false), "enlarged");
    }
}
