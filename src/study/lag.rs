//! Where the motor lag bites: the corrected law flies the mission at its
//! fastest speed for a range of motor time constants, and the paper's study
//! is then run for every law at the first lag where that flight degrades
//! (the Monte Carlo report's last section). The same sweep is flown with
//! each allocator, so that what the allocator does under saturation is
//! told apart from what the lag does.

use super::StudyError;
use super::monte_carlo::{StudyResult, monte_carlo};
use super::shard::Shard;
use super::summary::summarise;
use crate::allocation::AllocatorKind;
use crate::control::LawKind;
use crate::params::{Override, Scenario};

/// Motor time constants swept (s): 20 to 200 ms.
pub const LAG_SWEEP: [f64; 11] = [0.02, 0.03, 0.04, 0.05, 0.06, 0.07, 0.08, 0.10, 0.12, 0.15, 0.20];
/// Runs per swept lag.
pub const LAG_SWEEP_RUNS: usize = 20;
/// The flight has degraded when the mean peak Phi exceeds this multiple of
/// its value at the first (shortest) lag, or some run diverges or misses P5.
pub const DEGRADED_FACTOR: f64 = 2.0;

/// One swept lag.
#[derive(Debug, Clone, PartialEq)]
pub struct LagPoint {
    /// Motor time constant (s).
    pub tau_m: f64,
    /// Runs.
    pub runs: usize,
    /// Mean and std of the per-run peak Phi (deg).
    pub peak_phi: (f64, f64),
    /// Largest peak Phi (deg).
    pub peak_phi_max: f64,
    /// Runs that diverged.
    pub diverged: usize,
    /// Runs that reached P5.
    pub reached: usize,
    /// Mean time any rotor was at a limit (s).
    pub time_saturated: f64,
}

/// One law and allocator swept over the lags.
#[derive(Debug, Clone, PartialEq)]
pub struct AllocatorSweep {
    /// The law.
    pub law: LawKind,
    /// The allocator.
    pub allocator: AllocatorKind,
    /// The sweep, shortest lag first.
    pub points: Vec<LagPoint>,
    /// The first swept lag where this flight degraded.
    pub degraded_at: Option<f64>,
}

/// The allocators each law is swept with: the corrected law with the
/// torque-bounded QP, the unbounded QP, clipping and PX4's desaturation; the
/// lag-aware law with the QP and clipping (it allocates a wrench rate, for
/// which the two QPs are one problem and PX4's scheme is not defined, so
/// exact-wls and px4 would repeat exact and clip).
pub const SWEPT_ALLOCATORS: [(LawKind, AllocatorKind); 6] = [
    (LawKind::Corrected, AllocatorKind::Exact),
    (LawKind::Corrected, AllocatorKind::ExactWls),
    (LawKind::Corrected, AllocatorKind::Clip),
    (LawKind::Corrected, AllocatorKind::Px4),
    (LawKind::LagAware, AllocatorKind::Exact),
    (LawKind::LagAware, AllocatorKind::Clip),
];

/// The sweep and the study at the lag where it degrades.
#[derive(Debug, Clone)]
pub struct LagStudy {
    /// The law swept.
    pub law: LawKind,
    /// The scenario's allocator, with which the sweep and the study are flown.
    pub allocator: AllocatorKind,
    /// Every (law, allocator) of [`SWEPT_ALLOCATORS`] swept the same way.
    pub by_allocator: Vec<AllocatorSweep>,
    /// The speed flown in the sweep (m/s).
    pub speed: f64,
    /// The sweep, shortest lag first.
    pub sweep: Vec<LagPoint>,
    /// The first swept lag where the flight degraded.
    pub degraded_at: Option<f64>,
    /// The paper's study at that lag, one result per law.
    pub results: Vec<StudyResult>,
}

/// Sweep `law` over `taus` at `speed` with `runs` runs each (the study's seeds).
pub fn sweep(
    scenario: &Scenario,
    law: LawKind,
    speed: f64,
    taus: &[f64],
    runs: usize,
    progress: &(dyn Fn() + Sync),
) -> Result<Vec<LagPoint>, StudyError> {
    let mut out = Vec::new();
    for &tau in taus {
        let sc = scenario
            .with(&[Override::Law(law), Override::TauM(tau), Override::Runs(runs)])?
            .edit(&format!("mission.speeds = [{speed}]"), |f| f.mission.speeds = vec![speed])?;
        let r = monte_carlo(&sc, Shard::ALL, progress)?;
        let s = summarise(&r, 0);
        out.push(LagPoint {
            tau_m: tau,
            runs: s.runs,
            peak_phi: s.peak_phi,
            peak_phi_max: s.peak_phi_max,
            diverged: s.diverged,
            reached: s.reached,
            time_saturated: s.time_saturated,
        });
    }
    Ok(out)
}

/// The first lag of the sweep where the flight degraded ([`DEGRADED_FACTOR`]).
pub fn degraded_at(sweep: &[LagPoint]) -> Option<f64> {
    let first = sweep.first()?;
    sweep
        .iter()
        .find(|p| p.peak_phi.0 > DEGRADED_FACTOR * first.peak_phi.0 || p.diverged > 0 || p.reached < p.runs)
        .map(|p| p.tau_m)
}

/// The whole study: sweep the corrected law at the mission's fastest speed,
/// then fly the paper's study at the lag where it degrades for each of
/// `laws`; and sweep every pair of [`SWEPT_ALLOCATORS`] the same way.
pub fn lag_study(scenario: &Scenario, laws: &[LawKind], progress: &(dyn Fn() + Sync)) -> Result<LagStudy, StudyError> {
    let speed = scenario.mission().speeds.iter().copied().fold(f64::NAN, f64::max);
    let law = LawKind::Corrected;
    let allocator = scenario.allocation().allocator;
    let points = sweep(scenario, law, speed, &LAG_SWEEP, LAG_SWEEP_RUNS, progress)?;
    let at = degraded_at(&points);
    let mut by_allocator = Vec::new();
    for (l, a) in SWEPT_ALLOCATORS {
        let pts = if l == law && a == allocator {
            points.clone()
        } else {
            sweep(&scenario.with(&[Override::Allocator(a)])?, l, speed, &LAG_SWEEP, LAG_SWEEP_RUNS, progress)?
        };
        let degraded_at = degraded_at(&pts);
        by_allocator.push(AllocatorSweep { law: l, allocator: a, points: pts, degraded_at });
    }
    let mut results = Vec::new();
    if let Some(tau) = at {
        for &l in laws {
            let sc = scenario.with(&[Override::Law(l), Override::TauM(tau)])?;
            results.push(monte_carlo(&sc, Shard::ALL, progress)?);
        }
    }
    Ok(LagStudy { law, allocator, by_allocator, speed, sweep: points, degraded_at: at, results })
}
