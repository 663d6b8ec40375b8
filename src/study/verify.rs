//! Verification of a specification set over an uncertainty space: sample
//! the space, fly every point, judge every requirement by its robustness.
//! A point with negative robustness is a counterexample; when every sample
//! meets the set, the samples bound the probability of a violation.
//!
//! Sampling is uniform over the box, point `i` drawn from its own stream
//! (study seed, `i`), so a campaign gives the same result on any number of
//! threads and a point is reproducible alone.

use rand::{RngExt, SeedableRng};
use rand_xoshiro::Xoshiro256PlusPlus;
use rayon::prelude::*;

use super::StudyError;
use crate::control::LawKind;
use crate::params::{Override, Scenario};
use crate::plant::PlantState;
use crate::quat::Quat;
use crate::spec::SignalSource as _;
use crate::spec::{Dim, Monitor, Point, SignalContext, SpecSet};

/// The reference speed (m/s) of a point whose space does not vary it.
pub const NOMINAL_SPEED: f64 = 1.0;

/// One flown point and its robustness per requirement.
#[derive(Debug, Clone, PartialEq)]
pub struct Judged {
    /// Index of the sample.
    pub index: usize,
    /// The point.
    pub point: Point,
    /// Robustness of each requirement, in the spec file's order.
    pub robustness: Vec<f64>,
    /// Why the run stopped early, if it did (judged on its samples up to there).
    pub stopped: Option<String>,
    /// Control steps flown.
    pub steps: u64,
}

impl Judged {
    /// The set's robustness: the lowest over its requirements.
    pub fn worst(&self) -> f64 {
        self.robustness.iter().copied().fold(f64::INFINITY, f64::min)
    }
}

/// What a sampling campaign found.
#[derive(Debug, Clone)]
pub struct Campaign {
    /// Law flown.
    pub law: LawKind,
    /// Samples flown.
    pub samples: usize,
    /// Study seed.
    pub seed: u64,
    /// Per requirement: the lowest robustness seen and the sample it came from.
    pub worst: Vec<Judged>,
    /// Samples with some requirement not met (robustness <= 0).
    pub violations: usize,
    /// Index (0-based, in sampling order) of the first sample with a violation.
    pub first_violation: Option<usize>,
    /// Control steps flown.
    pub steps: u64,
    /// Wall time (s).
    pub wall_seconds: f64,
}

/// The exact (Clopper-Pearson) upper bound on the violation probability at
/// `confidence` after `n` independent samples and no violation:
/// `1 - (1 - confidence)^(1/n)`.
pub fn zero_failure_bound(n: usize, confidence: f64) -> f64 {
    if n == 0 {
        return 1.0;
    }
    1.0 - (1.0 - confidence).powf(1.0 / n as f64)
}

/// Fly `point` with `law` and judge it against `specs`.
pub fn judge(
    scenario: &Scenario,
    specs: &SpecSet,
    law: LawKind,
    index: usize,
    point: Point,
) -> Result<Judged, StudyError> {
    let fail =
        |e: Box<dyn std::error::Error + Send + Sync>| StudyError::Sample { index, point: point.to_string(), source: e };
    let mut o = vec![Override::Law(law)];
    for (dim, v) in &point.values {
        match dim {
            Dim::PsiDeg => o.push(Override::PsiDeg(*v)),
            Dim::TauM => o.push(Override::TauM(*v)),
            Dim::K5 => o.push(Override::K5(*v)),
            Dim::K6 => o.push(Override::K6(*v)),
            _ => {}
        }
    }
    let sc = scenario.with(&o).map_err(|e| fail(Box::new(e)))?;
    let speed = point.get(Dim::Speed).unwrap_or(NOMINAL_SPEED);
    let seed = point.get(Dim::Seed).map_or(0, |s| s as u64);
    let path = sc.path(speed).map_err(|e| fail(Box::new(e)))?;
    let v = sc.vehicle();
    let mut state = PlantState::at_rest(path.position(0.0), v.hover_speed(), v.geometry.len());
    state.q = initial_attitude(&point);
    state.w = nalgebra::Vector3::new(
        point.get(Dim::RateX).unwrap_or(0.0),
        point.get(Dim::RateY).unwrap_or(0.0),
        point.get(Dim::RateZ).unwrap_or(0.0),
    );
    let mut sim = sc.run_builder_with(path).seed(seed).initial_state(state).build().map_err(|e| fail(Box::new(e)))?;
    let mut m = Monitor::new(specs.formulas(), SignalContext::of(&sim), sim.dt());
    let stopped = match sim.run(|s| m.push(s)) {
        Ok(_) => None,
        Err(e @ crate::sim::SimError::Diverged { .. }) => Some(e.to_string()),
        Err(e) => return Err(fail(Box::new(e))),
    };
    let robustness = specs.formulas().map(|f| m.robustness(f)).collect();
    let steps = m.len() as u64;
    Ok(Judged { index, point, robustness, stopped, steps })
}

/// The initial attitude of a point: a rotation by the attitude error angle
/// about the axis of the given azimuth and elevation (body axes), from level
/// (scalar last, as the paper writes quaternions).
pub fn initial_attitude(point: &Point) -> Quat {
    let angle = point.get(Dim::AttitudeErrorDeg).unwrap_or(0.0).to_radians();
    let (az, el) = (
        point.get(Dim::AxisAzimuthDeg).unwrap_or(0.0).to_radians(),
        point.get(Dim::AxisElevationDeg).unwrap_or(0.0).to_radians(),
    );
    let axis = nalgebra::Vector3::new(el.cos() * az.cos(), el.cos() * az.sin(), el.sin());
    let (s, c) = (0.5 * angle).sin_cos();
    Quat::new(axis.x * s, axis.y * s, axis.z * s, c)
}

/// Sample the space `samples` times (uniformly, seeded) and judge every
/// point; `progress` is called once per point.
pub fn sample(
    scenario: &Scenario,
    specs: &SpecSet,
    law: LawKind,
    samples: usize,
    seed: u64,
    progress: &(dyn Fn() + Sync),
) -> Result<Campaign, StudyError> {
    let start = std::time::Instant::now();
    let dims = specs.space.len();
    let judged: Vec<Judged> = (0..samples)
        .into_par_iter()
        .map(|i| {
            let mut rng = Xoshiro256PlusPlus::seed_from_u64(crate::sim::seed::run_seed(seed, 0, i));
            let u: Vec<f64> = (0..dims).map(|_| rng.random::<f64>()).collect();
            let j = judge(scenario, specs, law, i, specs.space.point(&u));
            progress();
            j
        })
        .collect::<Result<_, _>>()?;
    let n_req = specs.requirements.len();
    let mut worst: Vec<Option<Judged>> = vec![None; n_req];
    let (mut violations, mut first_violation, mut steps) = (0, None, 0u64);
    for j in &judged {
        // Not met (robustness <= 0, or undefined) counts as a violation: the
        // bound errs on the safe side at the boundary.
        let met = j.worst() > 0.0;
        if !met {
            violations += 1;
            first_violation = first_violation.or(Some(j.index));
        }
        for (r, w) in worst.iter_mut().enumerate() {
            if w.as_ref().is_none_or(|w| j.robustness[r] < w.robustness[r]) {
                *w = Some(j.clone());
            }
        }
        steps += j.steps;
    }
    Ok(Campaign {
        law,
        samples,
        seed,
        worst: worst.into_iter().flatten().collect(),
        violations,
        first_violation,
        steps,
        wall_seconds: start.elapsed().as_secs_f64(),
    })
}

/// The nominal value of `dim`: what the scenario flies when the space does
/// not vary it (no initial error or rate, the file's heading, lag and gains,
/// [`NOMINAL_SPEED`]). `None` for the seed and the error axis, which have no
/// nominal value (they are kept as found).
pub fn nominal(scenario: &Scenario, dim: Dim) -> Option<f64> {
    Some(match dim {
        Dim::PsiDeg => scenario.position().psi.to_degrees(),
        Dim::AttitudeErrorDeg | Dim::RateX | Dim::RateY | Dim::RateZ => 0.0,
        Dim::TauM => scenario.vehicle().tau_m,
        Dim::K5 => scenario.attitude().k5,
        Dim::K6 => scenario.attitude().k6,
        Dim::Speed => NOMINAL_SPEED,
        Dim::AxisAzimuthDeg | Dim::AxisElevationDeg | Dim::Seed => return None,
    })
}

/// A counterexample moved toward the nominal scenario while it stays one.
#[derive(Debug, Clone, PartialEq)]
pub struct Shrunk {
    /// The shrunk counterexample, judged.
    pub judged: Judged,
    /// Simulations the shrinking flew.
    pub simulations: usize,
}

/// Shrink the counterexample `cex` (set robustness <= 0), as proptest
/// shrinks: each coordinate in turn goes to its nominal value if the point
/// stays a counterexample there, otherwise as close to it as `steps`
/// bisections find while it stays one. Every accepted point was flown and
/// judged, so the result is a counterexample by construction.
pub fn shrink(
    scenario: &Scenario,
    specs: &SpecSet,
    law: LawKind,
    cex: &Judged,
    steps: usize,
) -> Result<Shrunk, StudyError> {
    let mut best = cex.clone();
    let mut simulations = 0;
    let fails = |j: &Judged| j.worst() <= 0.0 || j.worst().is_nan();
    if !fails(&best) {
        return Ok(Shrunk { judged: best, simulations });
    }
    for k in 0..best.point.values.len() {
        let (dim, from) = best.point.values[k];
        let Some(to) = nominal(scenario, dim) else { continue };
        if from == to {
            continue;
        }
        let at = |v: f64, best: &Judged| {
            let mut p = best.point.clone();
            p.values[k].1 = v;
            p
        };
        // Straight to nominal first.
        let j = judge(scenario, specs, law, cex.index, at(to, &best))?;
        simulations += 1;
        if fails(&j) {
            best = j;
            continue;
        }
        // Bisect between the failing value (nearer `from`) and the passing one (`to`).
        let (mut bad, mut good) = (from, to);
        for _ in 0..steps {
            let mid = 0.5 * (bad + good);
            let j = judge(scenario, specs, law, cex.index, at(mid, &best))?;
            simulations += 1;
            if fails(&j) {
                bad = mid;
                best = j;
            } else {
                good = mid;
            }
        }
    }
    Ok(Shrunk { judged: best, simulations })
}
