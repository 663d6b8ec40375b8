//! Where the gains (k5, k6) work: a log-spaced grid, for each motor time
//! constant and attitude law, of closed-loop simulations of the full plant
//! (position control holding a point, attitude law, exact allocation, rotor
//! lag and limits; noise optional) from a fixed set of initial attitude
//! errors, beside the hover linearisation ([`crate::study::linear`]).
//!
//! A run counts as converged when Phi stays below 1 degree and |w| below
//! 0.1 rad/s for 0.25 s (it then stops early); its settling time is when Phi
//! last entered the 1 degree band. A run that leaves the simulation envelope,
//! or has not converged at the horizon, has not converged.

use std::ops::ControlFlow;

use nalgebra::Vector3;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use crate::control::{AttitudeDesign, LawKind, LawName};
use crate::params::{Override, Scenario};
use crate::plant::PlantState;
use crate::quat::{self, Quat};
use crate::sim::{Hold, SimError, Uncertainty};
use crate::study::linear::{self, LinearCell};
use crate::study::{Progress, StudyError};

/// The hover point every cell holds (m, inertial).
pub const HOLD_POINT: [f64; 3] = [0.0, 0.0, 10.0];

/// Converged: Phi below this (deg) ...
pub const CONVERGED_PHI_DEG: f64 = 1.0;
/// ... and |w| below this (rad/s) ...
pub const CONVERGED_RATE: f64 = 0.1;
/// ... for this long (s).
pub const CONVERGED_HOLD_S: f64 = 0.25;
/// Overshoot (peak Phi) is taken after this time (s), past the initial error.
pub const OVERSHOOT_AFTER_S: f64 = 0.1;

/// One initial condition: attitude error and rate at t = 0, and the heading.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct InitialCondition {
    /// Short description.
    pub label: &'static str,
    /// Rotation of the body from the desired attitude: axis (body) and angle (deg).
    pub axis: [f64; 3],
    /// Angle (deg).
    pub angle_deg: f64,
    /// Initial body rate (rad/s).
    pub rate: [f64; 3],
    /// Heading psi of the hover point (deg).
    pub psi_deg: f64,
}

/// The fixed set: tilts up to 90 degrees, yaw errors up to 179 degrees,
/// and two at heading 180 degrees (where the paper's law is unstable,
/// derivation step F1). More than 8 are drawn from `seed`.
pub fn initial_conditions(n: usize, seed: u64) -> Vec<InitialCondition> {
    let fixed = [
        InitialCondition { label: "roll 30", axis: [1.0, 0.0, 0.0], angle_deg: 30.0, rate: [0.0; 3], psi_deg: 0.0 },
        InitialCondition { label: "pitch 60", axis: [0.0, 1.0, 0.0], angle_deg: 60.0, rate: [0.0; 3], psi_deg: 0.0 },
        InitialCondition { label: "roll 90", axis: [1.0, 0.0, 0.0], angle_deg: 90.0, rate: [0.0; 3], psi_deg: 0.0 },
        InitialCondition { label: "yaw 150", axis: [0.0, 0.0, 1.0], angle_deg: 150.0, rate: [0.0; 3], psi_deg: 0.0 },
        InitialCondition {
            label: "tilt 45 + yaw 90, spinning",
            axis: [0.5, 0.5, 0.707],
            angle_deg: 100.0,
            rate: [1.0, -1.0, 2.0],
            psi_deg: 0.0,
        },
        InitialCondition { label: "yaw 179", axis: [0.0, 0.0, 1.0], angle_deg: 179.0, rate: [0.0; 3], psi_deg: 0.0 },
        InitialCondition {
            label: "psi 180, level",
            axis: [0.0, 0.0, 1.0],
            angle_deg: 10.0,
            rate: [0.0; 3],
            psi_deg: 180.0,
        },
        InitialCondition {
            label: "psi 180, roll 20",
            axis: [1.0, 0.0, 0.0],
            angle_deg: 20.0,
            rate: [0.0; 3],
            psi_deg: 180.0,
        },
    ];
    let mut out: Vec<InitialCondition> = fixed.iter().copied().take(n).collect();
    let mut s = seed;
    let mut next = || {
        s = crate::sim::seed::splitmix64(s);
        (s >> 11) as f64 / (1u64 << 53) as f64
    };
    while out.len() < n {
        out.push(InitialCondition {
            label: "random",
            axis: [next() - 0.5, next() - 0.5, next() - 0.5],
            angle_deg: 180.0 * next(),
            rate: [2.0 * next() - 1.0, 2.0 * next() - 1.0, 2.0 * next() - 1.0],
            psi_deg: 360.0 * next() - 180.0,
        });
    }
    out
}

/// Sampled figures of one grid cell.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Cell {
    /// k5.
    pub k5: f64,
    /// k6.
    pub k6: f64,
    /// Initial conditions that converged.
    pub converged: usize,
    /// Of how many.
    pub total: usize,
    /// Bit i set when initial condition i converged (first 64).
    pub converged_mask: u64,
    /// Mean settling time of the converged runs (s; NaN if none).
    pub settling_time: f64,
    /// Largest settling time of the converged runs (s).
    pub settling_time_max: f64,
    /// Peak Phi after the first 0.1 s, over all runs (deg): overshoot.
    pub peak_phi_deg: f64,
    /// Largest fraction of rotors at a speed limit at one step.
    pub peak_saturation: f64,
    /// Total time any rotor was at a limit, summed over runs (s).
    pub saturated_time: f64,
    /// Control effort: integral of |tau_b|^2 (N^2 m^2 s), mean over runs.
    pub effort: f64,
    /// Fraction of steps at which V2 rose.
    pub v2_rise_fraction: f64,
    /// Hover linearisation of the same gains.
    pub linear_stable: bool,
    /// Its slowest decay rate (1/s).
    pub linear_decay: f64,
}

/// A full sweep for one (law, tau_m).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Sweep {
    /// Law (a built-in law, or a user design by its name).
    pub law: LawName,
    /// Motor time constant of the plant (s).
    pub tau_m: f64,
    /// Motor time constant the law was made for (s; the plant's unless the sweep is mismatched).
    pub assumed_tau_m: f64,
    /// k5 grid.
    pub k5: Vec<f64>,
    /// k6 grid.
    pub k6: Vec<f64>,
    /// Cells, k6-major: index = i6 * k5.len() + i5.
    pub cells: Vec<Cell>,
}

/// The sweep's k5 and k6 ranges for `law`: the scenario's `[gain_region]`
/// ranges for the backstepping laws (and a user's design, `None`); for a
/// peer law the same factors about its own hand gains as those ranges span
/// about the paper's k5 = 12, k6 = 4.
pub fn law_ranges(g: &crate::params::GainRegionParams, law: Option<LawKind>) -> ([f64; 2], [f64; 2]) {
    match law {
        Some(l) if !l.backstepping() => {
            let ([h5, h6], [p5, p6]) = (l.hand_gains(), LawKind::Corrected.hand_gains());
            ([g.k5_range[0] * h5 / p5, g.k5_range[1] * h5 / p5], [g.k6_range[0] * h6 / p6, g.k6_range[1] * h6 / p6])
        }
        _ => (g.k5_range, g.k6_range),
    }
}

/// `n` log-spaced points over `[lo, hi]`.
pub fn log_grid(lo: f64, hi: f64, n: usize) -> Vec<f64> {
    (0..n).map(|i| (lo.ln() + (hi.ln() - lo.ln()) * i as f64 / (n - 1) as f64).exp()).collect()
}

struct RunFigures {
    converged: bool,
    settling: f64,
    peak_phi: f64,
    peak_sat: f64,
    sat_time: f64,
    effort: f64,
    v2_rises: u64,
    steps: u64,
}

/// Fly one initial condition of one cell. `cell` is the scenario with the
/// cell's gains and motor lag; the heading of the initial condition is one
/// more validated override. Divergence means "not converged"; any other
/// error is the sweep's.
fn fly<D: AttitudeDesign>(
    cell: &Scenario,
    design: &D,
    assumed_tau_m: f64,
    ic: &InitialCondition,
    seed: u64,
    noise: bool,
) -> Result<RunFigures, StudyError> {
    let sc = cell.with(&[Override::PsiDeg(ic.psi_deg)])?;
    let hold = Vector3::from(HOLD_POINT);
    let unc = Uncertainty { model_error: false, sensors: noise, disturbances: noise };
    let mut fig = RunFigures {
        converged: false,
        settling: f64::NAN,
        peak_phi: 0.0,
        peak_sat: 0.0,
        sat_time: 0.0,
        effort: 0.0,
        v2_rises: 0,
        steps: 0,
    };
    // The law is made for the motor lag it assumes; the plant flies the cell's.
    let mut assumed = sc.vehicle().clone();
    assumed.tau_m = assumed_tau_m;
    let law = design.controller(&sc.attitude().gains_for(design.builtin()), &assumed);
    let dt = sc.sim().control_dt();
    let horizon_steps = (sc.gain_region().horizon / dt).round() as u64;
    // The hover attitude the position controller will ask for at this heading.
    let q_d = crate::control::desired_attitude(&Vector3::z(), sc.position().psi);
    let axis = Vector3::from(ic.axis);
    let err: Quat = quat::from_axis_angle(&axis, ic.angle_deg.to_radians());
    let n_rotors = sc.vehicle().geometry.len();
    let mut state = PlantState::at_rest(hold, sc.vehicle().hover_speed(), n_rotors);
    state.q = quat::product(&err, &q_d);
    state.w = Vector3::from(ic.rate);
    let build = sc
        .run_builder_with(Hold(hold))
        .attitude(law)
        .uncertainty(unc)
        .seed(seed)
        .steps(horizon_steps)
        .initial_state(state)
        .build();
    let ([k5, k6], label) = (sc.attitude().primary(design.builtin()), ic.label);
    let mut sim = build.map_err(|source| StudyError::Cell { k5, k6, label, source })?;
    let n = sim.n_rotors() as f64;
    let (wmin, wmax) = (sc.vehicle().speed_min, sc.vehicle().speed_max);
    let hold_steps = (CONVERGED_HOLD_S / dt).round() as u64;
    let mut in_band_since: Option<u64> = None;
    let mut last_v2 = f64::INFINITY;
    let n_rotors = sim.n_rotors();
    let result = sim.run_until(|s| {
        let k = fig.steps;
        fig.steps += 1;
        let phi_deg = s.phi.to_degrees();
        if s.t > OVERSHOOT_AFTER_S {
            fig.peak_phi = fig.peak_phi.max(phi_deg);
        }
        let at_limit = (0..n_rotors).filter(|&i| s.rotor[i] <= wmin + 1e-6 || s.rotor[i] >= wmax - 1e-6).count() as f64;
        fig.peak_sat = fig.peak_sat.max(at_limit / n);
        if at_limit > 0.0 {
            fig.sat_time += dt;
        }
        fig.effort += s.tau.norm_squared() * dt;
        if s.v2 > last_v2 * (1.0 + 1e-12) {
            fig.v2_rises += 1;
        }
        last_v2 = s.v2;
        if phi_deg < CONVERGED_PHI_DEG && s.w.norm() < CONVERGED_RATE {
            let since = *in_band_since.get_or_insert(k);
            if k - since >= hold_steps {
                fig.converged = true;
                fig.settling = since as f64 * dt;
                return ControlFlow::Break(());
            }
        } else {
            in_band_since = None;
        }
        ControlFlow::Continue(())
    });
    match result {
        // A divergence means "not converged".
        Ok(_) | Err(SimError::Diverged { .. }) => {}
        Err(source) => return Err(StudyError::Cell { k5, k6, label, source }),
    }
    Ok(fig)
}

/// The stability margins of `law` at the scenario's gains with motor lag
/// `tau_m` (s), per principal axis (src/study/margins.rs).
pub fn scenario_margins(scenario: &Scenario, law: LawKind, tau_m: f64) -> [crate::study::margins::Margins; 3] {
    let h = scenario.sim().control_dt();
    crate::study::margins::margins(
        law,
        crate::study::linear::hover_axes(scenario.vehicle()),
        &scenario.attitude().gains_for(Some(law)),
        tau_m,
        tau_m,
        h,
    )
}

/// Run the sweep of the scenario's `[gain_region]` for the controllers
/// `design` makes (a built-in [`crate::control::LawKind`] or a user's
/// design) at motor time constant `tau_m` (s); `progress` is called once per
/// finished cell. Every cell is the scenario with validated overrides of
/// `k5`, `k6`, `tau_m` and, per initial condition, the heading.
pub fn sweep<D: AttitudeDesign>(
    scenario: &Scenario,
    design: &D,
    tau_m: f64,
    progress: &(dyn Fn() + Sync),
) -> Result<Sweep, StudyError> {
    sweep_mismatched(scenario, design, tau_m, tau_m, progress)
}

/// [`sweep`] with the controllers made for motor lag `assumed_tau_m` (s)
/// while the plant's is `tau_m`: how a law that uses the motor time
/// constant (the lag-aware law) degrades when it is wrong. The sweep's
/// `tau_m` is the plant's; the linearisation uses both.
pub fn sweep_mismatched<D: AttitudeDesign>(
    scenario: &Scenario,
    design: &D,
    assumed_tau_m: f64,
    tau_m: f64,
    progress: &(dyn Fn() + Sync),
) -> Result<Sweep, StudyError> {
    let law = LawName::of_design(design).map_err(StudyError::Search)?;
    let g = scenario.gain_region();
    let base = scenario.with(&[Override::TauM(tau_m)])?;
    let (k5_range, k6_range) = law_ranges(g, design.builtin());
    let k5s = log_grid(k5_range[0], k5_range[1], g.k5_points);
    let k6s = log_grid(k6_range[0], k6_range[1], g.k6_points);
    let ics = initial_conditions(g.initial_conditions, g.seed);
    let axes = linear::hover_axes(scenario.vehicle());
    let h = scenario.sim().control_dt();
    let grid: Vec<(f64, f64)> = k6s.iter().flat_map(|&k6| k5s.iter().map(move |&k5| (k5, k6))).collect();
    let cells = grid
        .par_iter()
        .map(|&(k5, k6)| -> Result<Cell, StudyError> {
            let gains = crate::control::AttitudeGains { k5, k6, ..scenario.attitude().gains_for(design.builtin()) };
            let lin: LinearCell =
                linear::analyse_mismatched(design.linearisation(), axes, &gains, assumed_tau_m, tau_m, h);
            let cell =
                base.with(&[Override::primary(design.builtin(), 0, k5), Override::primary(design.builtin(), 1, k6)])?;
            let runs = ics
                .iter()
                .enumerate()
                .map(|(i, ic)| fly(&cell, design, assumed_tau_m, ic, g.seed ^ i as u64, g.noise))
                .collect::<Result<Vec<RunFigures>, StudyError>>()?;
            let conv: Vec<&RunFigures> = runs.iter().filter(|r| r.converged).collect();
            let steps: u64 = runs.iter().map(|r| r.steps).sum();
            progress();
            Ok(Cell {
                k5,
                k6,
                converged: conv.len(),
                total: runs.len(),
                converged_mask: runs
                    .iter()
                    .enumerate()
                    .filter(|(i, r)| r.converged && *i < 64)
                    .fold(0u64, |m, (i, _)| m | (1 << i)),
                settling_time: if conv.is_empty() {
                    f64::NAN
                } else {
                    conv.iter().map(|r| r.settling).sum::<f64>() / conv.len() as f64
                },
                settling_time_max: conv.iter().map(|r| r.settling).fold(f64::NAN, f64::max),
                peak_phi_deg: runs.iter().map(|r| r.peak_phi).fold(0.0, f64::max),
                peak_saturation: runs.iter().map(|r| r.peak_sat).fold(0.0, f64::max),
                saturated_time: runs.iter().map(|r| r.sat_time).sum(),
                effort: runs.iter().map(|r| r.effort).sum::<f64>() / runs.len() as f64,
                v2_rise_fraction: runs.iter().map(|r| r.v2_rises).sum::<u64>() as f64 / steps.max(1) as f64,
                linear_stable: lin.stable(),
                linear_decay: lin.decay_rate,
            })
        })
        .collect::<Result<Vec<Cell>, StudyError>>()?;
    Ok(Sweep { law, tau_m, assumed_tau_m, k5: k5s, k6: k6s, cells })
}

/// Motor time constants (s) the lag-aware law is made for in the campaign's
/// sensitivity sweeps, each flown on plants with [`MISMATCH_RATIOS`] times it.
pub const MISMATCH_ASSUMED: [f64; 2] = [0.02, 0.05];
/// True/assumed motor-lag ratios of the sensitivity sweeps.
pub const MISMATCH_RATIOS: [f64; 5] = [0.5, 0.75, 1.0, 1.5, 2.0];

/// What `quadstep gain-region` flew: every (tau_m, law) sweep, the
/// lag-aware law's sensitivity to a wrong tau_m, and the margins.
#[derive(Debug, Clone)]
pub struct GainRegionStudy {
    /// One sweep per (tau_m of the scenario, law), tau_m-major.
    pub sweeps: Vec<Sweep>,
    /// With the lag-aware law among the laws: per (assumed, true) pair of
    /// [`MISMATCH_ASSUMED`] x [`MISMATCH_RATIOS`], the lag-aware law made
    /// for the assumed lag, then the corrected law, both on the true plant.
    pub mismatch: Vec<Sweep>,
    /// Stability margins at the scenario's gains per (law, tau_m).
    pub margins: Vec<(LawKind, f64, [crate::study::margins::Margins; 3])>,
    /// Sensitivity sweeps that repeat a sweep already flown (same law, plant
    /// and assumed lag: the same deterministic computation), reused.
    pub reused: usize,
    /// Cells of all the sweeps, reused ones included.
    pub cells: u64,
    /// Wall time of the sweeps (s).
    pub wall_seconds: f64,
    /// Worker threads they ran on.
    pub threads: usize,
}

/// The campaign of `quadstep gain-region`: the scenario's `[gain_region]`
/// for every tau_m and law of `laws` (each once), and with the lag-aware law
/// its sensitivity sweeps. `progress` gets one `gain region` stage whose
/// steps are cells.
pub fn campaign(scenario: &Scenario, laws: &[LawKind], progress: &dyn Progress) -> Result<GainRegionStudy, StudyError> {
    let laws = crate::study::paper::distinct(laws);
    if laws.is_empty() {
        return Err(StudyError::Search("no laws given: name at least one".into()));
    }
    let g = scenario.gain_region();
    let cells = (g.k5_points * g.k6_points) as u64;
    let mismatched: Vec<(f64, f64)> = if laws.contains(&LawKind::LagAware) {
        MISMATCH_ASSUMED.iter().flat_map(|&a| MISMATCH_RATIOS.iter().map(move |&r| (a, a * r))).collect()
    } else {
        Vec::new()
    };
    let total = cells * (g.tau_m.len() * laws.len() + 2 * mismatched.len()) as u64;
    progress.stage("gain region", total);
    let step = || progress.step();
    let start = std::time::Instant::now();
    let mut sweeps = Vec::new();
    for &tau in &g.tau_m {
        for law in &laws {
            sweeps.push(sweep(scenario, law, tau, &step)?);
        }
    }
    let mut mismatch: Vec<Sweep> = Vec::new();
    let mut reused = 0usize;
    for &(assumed, truth) in &mismatched {
        for (law, assumed) in [(LawKind::LagAware, assumed), (LawKind::Corrected, truth)] {
            let same = |s: &&Sweep| s.law == law && s.tau_m == truth && s.assumed_tau_m == assumed;
            let done = sweeps.iter().chain(mismatch.iter()).find(same).cloned();
            let s = match done {
                Some(s) => {
                    reused += 1;
                    (0..cells).for_each(|_| progress.step());
                    s
                }
                None => sweep_mismatched(scenario, &law, assumed, truth, &step)?,
            };
            mismatch.push(s);
        }
    }
    let wall_seconds = start.elapsed().as_secs_f64();
    let margins = laws
        .iter()
        .flat_map(|&law| g.tau_m.iter().map(move |&tau| (law, tau, scenario_margins(scenario, law, tau))))
        .collect();
    Ok(GainRegionStudy {
        sweeps,
        mismatch,
        margins,
        reused,
        cells: total,
        wall_seconds,
        threads: rayon::current_num_threads(),
    })
}
