//! The sampled outer estimate of the region of attraction: initial states
//! drawn over many V2 levels, each flown on the full attitude plant (rigid
//! body, rotor limits, exact allocation) with `q_d` held at the reference
//! attitude and the hover thrust, binned by their V2 level: the fraction
//! that converges shows how conservative the certified levels are.

use nalgebra::Vector3;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use crate::control::{PositionCommand, PositionControl, PositionInput};
use crate::params::{Override, Scenario};
use crate::plant::PlantState;
use crate::quat::Quat;
use crate::sim::{Hold, SimError, Uncertainty};
use crate::study::StudyError;
use crate::study::gain_region::{CONVERGED_HOLD_S, CONVERGED_PHI_DEG, CONVERGED_RATE};

/// A position loop that holds the desired attitude and thrust constant (the
/// theorem's constant `q_d`), whatever the vehicle does.
#[derive(Debug, Clone, Copy)]
pub struct FixedAttitude {
    /// Thrust (N).
    pub f: f64,
    /// Desired attitude.
    pub q_d: Quat,
}

impl PositionControl for FixedAttitude {
    fn command(&mut self, _input: &PositionInput) -> PositionCommand {
        PositionCommand { f: self.f, n: Vector3::z(), q_d: self.q_d, thrust_limited: false, tilt_limited: false }
    }
}

/// One flown initial state.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct SampledState {
    /// `(e1, e2, e3, w1, w2, w3)` at t = 0.
    pub x: [f64; 6],
    /// V2 at t = 0.
    pub v2: f64,
    /// Converged: Phi < 1 deg and |w| < 0.1 rad/s held for 0.25 s within the horizon.
    pub converged: bool,
}

/// The settings of a sampled estimate.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SampleSettings {
    /// States drawn.
    pub samples: usize,
    /// Seconds flown per state.
    pub horizon: f64,
    /// Lowest and highest V2 level drawn (log-uniform between them).
    pub levels: (f64, f64),
    /// Seed.
    pub seed: u64,
    /// With the scenario's motor lag, sensor noise and disturbances (else none of them).
    pub realistic: bool,
}

/// Draw a state at V2 level `c`: a direction in the `(e, z)` coordinates
/// scaled onto the level set (bisection on the scale).
fn state_at(level: f64, dir: [f64; 6], k5: f64, j: &nalgebra::Matrix3<f64>) -> Option<[f64; 6]> {
    let v2 = |s: f64| {
        let e = Vector3::new(dir[0], dir[1], dir[2]) * s;
        let z = Vector3::new(dir[3], dir[4], dir[5]) * s;
        if e.norm_squared() > 1.0 {
            return f64::INFINITY;
        }
        (1.0 - (1.0 - e.norm_squared()).sqrt()) + 0.5 * z.dot(&(j * z))
    };
    let (mut lo, mut hi) = (0.0, 1.0);
    while v2(hi) < level {
        hi *= 2.0;
        if hi > 1e6 {
            return None;
        }
    }
    for _ in 0..80 {
        let m = 0.5 * (lo + hi);
        if v2(m) < level { lo = m } else { hi = m }
    }
    let s = lo;
    let e = Vector3::new(dir[0], dir[1], dir[2]) * s;
    let z = Vector3::new(dir[3], dir[4], dir[5]) * s;
    if e.norm_squared() > 1.0 {
        return None;
    }
    let w = z - e * k5;
    Some([e.x, e.y, e.z, w.x, w.y, w.z])
}

/// Fly `settings.samples` initial states of the corrected law at `scenario`'s
/// gains. The states' directions in `(e, z)` are Gaussian (the e part scaled
/// by 1/k5, so e and z both matter at every level) and their levels
/// log-uniform; a direction that leaves the unit ball of e before its level
/// is dropped.
pub fn sampled(scenario: &Scenario, settings: &SampleSettings) -> Result<Vec<SampledState>, StudyError> {
    let k5 = scenario.attitude().k5;
    let j = scenario.vehicle().inertia;
    let (l0, l1) = (settings.levels.0.ln(), settings.levels.1.ln());
    let states: Vec<[f64; 6]> = (0..settings.samples)
        .filter_map(|i| {
            let mut s = crate::sim::seed::run_seed(settings.seed, 20, i);
            let mut next = || {
                s = crate::sim::seed::splitmix64(s);
                (s >> 11) as f64 / (1u64 << 53) as f64
            };
            let level = (l0 + (l1 - l0) * next()).exp();
            let mut g = [0.0; 6];
            for k in 0..3 {
                let (u1, u2) = (next().max(1e-300), next());
                let r = (-2.0 * u1.ln()).sqrt();
                g[2 * k] = r * (std::f64::consts::TAU * u2).cos();
                g[2 * k + 1] = r * (std::f64::consts::TAU * u2).sin();
            }
            state_at(level, [g[0] / k5, g[1] / k5, g[2] / k5, g[3], g[4], g[5]], k5, &j)
        })
        .collect();
    fly_states(scenario, &states, settings.horizon, settings.realistic, settings.seed)
}

/// Fly each state `(e, w)` for `horizon` s with the corrected law, `q_d` the
/// reference attitude and the hover thrust; without motor lag, noise and
/// disturbances unless `realistic`.
pub fn fly_states(
    scenario: &Scenario,
    states: &[[f64; 6]],
    horizon: f64,
    realistic: bool,
    seed: u64,
) -> Result<Vec<SampledState>, StudyError> {
    let mut o = vec![Override::Law(crate::control::LawKind::Corrected)];
    if !realistic {
        o.push(Override::TauM(0.0));
    }
    let sc = scenario.edit("roa sample", |f| {
        for x in &o {
            x.apply(f);
        }
        // The vehicle may fall while its attitude recovers: only the attitude is judged.
        f.simulation.max_position = 1e7;
    })?;
    let v = sc.vehicle();
    let k5 = sc.attitude().k5;
    let j = v.inertia;
    let dt = sc.sim().control_dt();
    let steps = (horizon / dt).round() as u64;
    let hold_steps = (CONVERGED_HOLD_S / dt).round() as u64;
    let unc = Uncertainty { model_error: false, sensors: realistic, disturbances: realistic };
    states
        .par_iter()
        .enumerate()
        .map(|(i, &x)| {
            let e4 = (1.0 - (x[0] * x[0] + x[1] * x[1] + x[2] * x[2])).max(0.0).sqrt();
            let hold = Vector3::new(0.0, 0.0, 10.0);
            let mut state = PlantState::at_rest(hold, v.hover_speed(), v.geometry.len());
            state.q = Quat::new(x[0], x[1], x[2], e4);
            state.w = Vector3::new(x[3], x[4], x[5]);
            let law = crate::control::AttitudeDesign::controller(
                &crate::control::LawKind::Corrected,
                &sc.attitude().gains(),
                v,
            );
            let mut sim = sc
                .run_builder_with(Hold(hold))
                .attitude(law)
                .position(FixedAttitude { f: v.mass * v.gravity, q_d: Quat::new(0.0, 0.0, 0.0, 1.0) })
                .uncertainty(unc)
                .seed(crate::sim::seed::run_seed(seed, 21, i))
                .steps(steps)
                .initial_state(state)
                .build()
                .map_err(|source| StudyError::Search(format!("roa sample {i}: {source}")))?;
            let mut since: Option<u64> = None;
            let mut k = 0u64;
            let mut converged = false;
            let r = sim.run_until(|s| {
                k += 1;
                if s.phi.to_degrees() < CONVERGED_PHI_DEG && s.w.norm() < CONVERGED_RATE {
                    let at = *since.get_or_insert(k);
                    if k - at >= hold_steps {
                        converged = true;
                        return std::ops::ControlFlow::Break(());
                    }
                } else {
                    since = None;
                }
                std::ops::ControlFlow::Continue(())
            });
            match r {
                Ok(_) | Err(SimError::Diverged { .. }) => {}
                Err(e) => return Err(StudyError::Search(format!("roa sample {i}: {e}"))),
            }
            let z = Vector3::new(x[3] + k5 * x[0], x[4] + k5 * x[1], x[5] + k5 * x[2]);
            let v2 = 1.0 - e4 + 0.5 * z.dot(&(j * z));
            Ok(SampledState { x, v2, converged })
        })
        .collect()
}

/// Bin sampled states by V2 on a log scale: `(low edge, high edge, flown, converged)`.
pub fn bins(states: &[SampledState], levels: (f64, f64), n: usize) -> Vec<(f64, f64, usize, usize)> {
    let (l0, l1) = (levels.0.ln(), levels.1.ln());
    let mut out: Vec<(f64, f64, usize, usize)> = (0..n)
        .map(|b| {
            ((l0 + (l1 - l0) * b as f64 / n as f64).exp(), (l0 + (l1 - l0) * (b + 1) as f64 / n as f64).exp(), 0, 0)
        })
        .collect();
    for s in states {
        let t = ((s.v2.ln() - l0) / (l1 - l0) * n as f64).floor();
        if t >= 0.0 && (t as usize) < n {
            out[t as usize].2 += 1;
            out[t as usize].3 += usize::from(s.converged);
        }
    }
    out
}
