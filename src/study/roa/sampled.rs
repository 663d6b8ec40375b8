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

/// `N` (even) standard normal draws by Box-Muller from uniform draws `next()` in [0, 1).
fn gaussians<const N: usize>(next: &mut impl FnMut() -> f64) -> [f64; N] {
    let mut g = [0.0; N];
    for k in 0..N / 2 {
        let (u1, u2) = (next().max(1e-300), next());
        let r = (-2.0 * u1.ln()).sqrt();
        g[2 * k] = r * (std::f64::consts::TAU * u2).cos();
        g[2 * k + 1] = r * (std::f64::consts::TAU * u2).sin();
    }
    g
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
            let g: [f64; 6] = gaussians(&mut next);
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
    let flight = Flight::new(scenario, crate::control::LawKind::Corrected, horizon, !realistic, realistic)?;
    let v = flight.sc.vehicle();
    let (k5, j) = (flight.sc.attitude().k5, v.inertia);
    states
        .par_iter()
        .enumerate()
        .map(|(i, &x)| {
            let e4 = (1.0 - (x[0] * x[0] + x[1] * x[1] + x[2] * x[2])).max(0.0).sqrt();
            let rotor = PlantState::at_rest(Vector3::zeros(), v.hover_speed(), v.geometry.len()).rotor;
            let converged = flight.converges(&x, rotor, crate::sim::seed::run_seed(seed, 21, i), i)?;
            let z = Vector3::new(x[3] + k5 * x[0], x[4] + k5 * x[1], x[5] + k5 * x[2]);
            let v2 = 1.0 - e4 + 0.5 * z.dot(&(j * z));
            Ok(SampledState { x, v2, converged })
        })
        .collect()
}

/// One flown initial state of the lag-aware law.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct SampledLagState {
    /// `(e1, e2, e3, w1, w2, w3, z3_1, z3_2, z3_3)` at t = 0, `z3` the rotors'
    /// torque minus the corrected law's (N m).
    pub x: [f64; 9],
    /// V3 at t = 0.
    pub v3: f64,
    /// Converged, as for [`SampledState`].
    pub converged: bool,
}

/// Fly `settings.samples` initial states of the lag-aware law at
/// `scenario`'s gains and motor lag (always: the law is made for it), drawn
/// as for [`sampled`] in `(e, z, z3)` (the z3 part scaled by
/// `sqrt(J_max / gamma)`) and binned by V3. The rotors start at the speeds
/// that give the state's torque `tau_des + z3` at hover thrust; a state
/// whose speeds would lie outside the limits is not a state and is dropped.
pub fn sampled_lag(scenario: &Scenario, settings: &SampleSettings) -> Result<Vec<SampledLagState>, StudyError> {
    let flight = Flight::new(scenario, crate::control::LawKind::LagAware, settings.horizon, false, settings.realistic)?;
    let sc = &flight.sc;
    let v = sc.vehicle();
    let a = sc.attitude();
    let (k5, gamma, j) = (a.k5, a.gamma, v.inertia);
    let jmax = j.symmetric_eigenvalues().iter().copied().fold(0.0, f64::max);
    let minv = v.geometry.mixer_f64().fixed_view::<4, 4>(0, 0).into_owned().try_inverse();
    let Some(minv) = minv else { return Err(StudyError::Search("the mixer is singular".into())) };
    let n = v.geometry.len();
    if n != 4 {
        return Err(StudyError::Search(format!("the lag-aware sampled estimate needs 4 rotors, this vehicle has {n}")));
    }
    let v3 = |x: &[f64; 9]| {
        let e = Vector3::new(x[0], x[1], x[2]);
        let z = Vector3::new(x[3], x[4], x[5]) + e * k5;
        let s = Vector3::new(x[6], x[7], x[8]);
        1.0 - (1.0 - e.norm_squared()).max(0.0).sqrt() + 0.5 * z.dot(&(j * z)) + 0.5 * gamma * s.norm_squared()
    };
    let (l0, l1) = (settings.levels.0.ln(), settings.levels.1.ln());
    let mut drawn = Vec::new();
    for i in 0..settings.samples {
        let mut s = crate::sim::seed::run_seed(settings.seed, 22, i);
        let mut next = || {
            s = crate::sim::seed::splitmix64(s);
            (s >> 11) as f64 / (1u64 << 53) as f64
        };
        let level = (l0 + (l1 - l0) * next()).exp();
        let g: [f64; 10] = gaussians(&mut next);
        let sz = (jmax / gamma).sqrt();
        let dir = [g[0] / k5, g[1] / k5, g[2] / k5, g[3], g[4], g[5], g[6] * sz, g[7] * sz, g[8] * sz];
        // In (e, z, z3): scale the direction onto the level set.
        let at = |t: f64| {
            let mut x = dir.map(|d| d * t);
            for k in 0..3 {
                x[3 + k] -= k5 * x[k];
            }
            x
        };
        let inside = |t: f64| {
            let x = at(t);
            x[0] * x[0] + x[1] * x[1] + x[2] * x[2] <= 1.0 && v3(&x) < level
        };
        let (mut lo, mut hi) = (0.0, 1.0);
        while inside(hi) && hi < 1e6 {
            hi *= 2.0;
        }
        for _ in 0..80 {
            let m = 0.5 * (lo + hi);
            if inside(m) { lo = m } else { hi = m }
        }
        let x = at(lo);
        if v3(&x) < level * (1.0 - 1e-6) {
            // The ray left the unit ball of e before its level: dropped, as in [`sampled`].
            continue;
        }
        let Some(rotor) = lag_rotors(sc, &minv, &x) else { continue };
        drawn.push((i, x, rotor));
    }
    drawn
        .par_iter()
        .map(|&(i, x, rotor)| {
            let converged =
                flight.converges(&[x[0], x[1], x[2], x[3], x[4], x[5]], rotor, run_seed_of(settings.seed, i), i)?;
            Ok(SampledLagState { x, v3: v3(&x), converged })
        })
        .collect()
}

/// The rotor speeds that give the state's torque `tau_des + z3` at hover
/// thrust, if they lie inside the limits (`minv` the 4-rotor mixer's inverse).
fn lag_rotors(sc: &Scenario, minv: &nalgebra::Matrix4<f64>, x: &[f64; 9]) -> Option<crate::allocation::RotorVector> {
    let v = sc.vehicle();
    let a = sc.attitude();
    let j = v.inertia;
    let je = [j[(0, 0)], j[(1, 1)], j[(2, 2)], j[(0, 1)], j[(0, 2)], j[(1, 2)]];
    let e4 = (1.0 - (x[0] * x[0] + x[1] * x[1] + x[2] * x[2])).max(0.0).sqrt();
    let t = crate::control::laws::generated::corrected_law::tau_b(
        &[x[0], x[1], x[2], e4],
        &[0.0, 0.0, 0.0, 1.0],
        &[x[3], x[4], x[5]],
        &je,
        a.k5,
        a.k6,
    );
    let u = minv * nalgebra::Vector4::new(v.mass * v.gravity, t[0] + x[6], t[1] + x[7], t[2] + x[8]);
    if u.iter().any(|&ui| !(ui >= v.speed_min * v.speed_min && ui <= v.speed_max * v.speed_max)) {
        return None;
    }
    let mut rotor = crate::allocation::RotorVector::zeros();
    for k in 0..4 {
        rotor[k] = u[k].sqrt();
    }
    Some(rotor)
}

/// Fly each state `(e, w, z3)` for `horizon` s with the lag-aware law and the
/// scenario's motor lag, without noise, the rotors started as in
/// [`sampled_lag`]: converged, or `None` where the rotor speeds would lie
/// outside the limits (not a state).
pub fn fly_lag_states(
    scenario: &Scenario,
    states: &[[f64; 9]],
    horizon: f64,
    seed: u64,
) -> Result<Vec<Option<bool>>, StudyError> {
    let flight = Flight::new(scenario, crate::control::LawKind::LagAware, horizon, false, false)?;
    let v = flight.sc.vehicle();
    if v.geometry.len() != 4 {
        return Err(StudyError::Search(format!(
            "lag-aware flights need 4 rotors, this vehicle has {}",
            v.geometry.len()
        )));
    }
    let minv = v.geometry.mixer_f64().fixed_view::<4, 4>(0, 0).into_owned().try_inverse();
    let Some(minv) = minv else { return Err(StudyError::Search("the mixer is singular".into())) };
    states
        .par_iter()
        .enumerate()
        .map(|(i, x)| match lag_rotors(&flight.sc, &minv, x) {
            Some(rotor) => flight
                .converges(&[x[0], x[1], x[2], x[3], x[4], x[5]], rotor, crate::sim::seed::run_seed(seed, 24, i), i)
                .map(Some),
            None => Ok(None),
        })
        .collect()
}

fn run_seed_of(seed: u64, i: usize) -> u64 {
    crate::sim::seed::run_seed(seed, 23, i)
}

/// What every sampled flight shares: the scenario edited for it, the law,
/// the horizon and the uncertainty.
struct Flight {
    sc: Scenario,
    law: crate::control::LawKind,
    steps: u64,
    hold_steps: u64,
    unc: Uncertainty,
}

impl Flight {
    fn new(
        scenario: &Scenario,
        law: crate::control::LawKind,
        horizon: f64,
        no_lag: bool,
        noisy: bool,
    ) -> Result<Self, StudyError> {
        let mut o = vec![Override::Law(law)];
        if no_lag {
            o.push(Override::TauM(0.0));
        }
        let sc = scenario.edit("roa sample", |f| {
            for x in &o {
                x.apply(f);
            }
            // The vehicle may fall while its attitude recovers: only the attitude is judged.
            f.simulation.max_position = 1e7;
        })?;
        let dt = sc.sim().control_dt();
        Ok(Self {
            law,
            steps: (horizon / dt).round() as u64,
            hold_steps: (CONVERGED_HOLD_S / dt).round() as u64,
            unc: Uncertainty { model_error: false, sensors: noisy, disturbances: noisy },
            sc,
        })
    }

    /// Fly the state `(e, w)` with the rotors at `rotor`: converged within the horizon?
    fn converges(
        &self,
        x: &[f64; 6],
        rotor: crate::allocation::RotorVector,
        seed: u64,
        i: usize,
    ) -> Result<bool, StudyError> {
        let v = self.sc.vehicle();
        let e4 = (1.0 - (x[0] * x[0] + x[1] * x[1] + x[2] * x[2])).max(0.0).sqrt();
        let hold = Vector3::new(0.0, 0.0, 10.0);
        let mut state = PlantState::at_rest(hold, v.hover_speed(), v.geometry.len());
        state.q = Quat::new(x[0], x[1], x[2], e4);
        state.w = Vector3::new(x[3], x[4], x[5]);
        state.rotor = rotor;
        let law =
            crate::control::AttitudeDesign::controller(&self.law, &self.sc.attitude().gains_for(Some(self.law)), v);
        let mut sim = self
            .sc
            .run_builder_with(Hold(hold))
            .attitude(law)
            .position(FixedAttitude { f: v.mass * v.gravity, q_d: Quat::new(0.0, 0.0, 0.0, 1.0) })
            .uncertainty(self.unc)
            .seed(seed)
            .steps(self.steps)
            .initial_state(state)
            .build()
            .map_err(|source| StudyError::Search(format!("roa sample {i}: {source}")))?;
        let mut since: Option<u64> = None;
        let mut k = 0u64;
        let mut converged = false;
        let hold_steps = self.hold_steps;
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
            Ok(_) | Err(SimError::Diverged { .. }) => Ok(converged),
            Err(e) => Err(StudyError::Search(format!("roa sample {i}: {e}"))),
        }
    }
}

/// Bin sampled states, given as `(level, converged)`, by their level on a
/// log scale: `(low edge, high edge, flown, converged)`.
pub fn bins(
    states: impl IntoIterator<Item = (f64, bool)>,
    levels: (f64, f64),
    n: usize,
) -> Vec<(f64, f64, usize, usize)> {
    let (l0, l1) = (levels.0.ln(), levels.1.ln());
    let mut out: Vec<(f64, f64, usize, usize)> = (0..n)
        .map(|b| {
            ((l0 + (l1 - l0) * b as f64 / n as f64).exp(), (l0 + (l1 - l0) * (b + 1) as f64 / n as f64).exp(), 0, 0)
        })
        .collect();
    for (level, converged) in states {
        let t = ((level.ln() - l0) / (l1 - l0) * n as f64).floor();
        if t >= 0.0 && (t as usize) < n {
            out[t as usize].2 += 1;
            out[t as usize].3 += usize::from(converged);
        }
    }
    out
}
