//! Verification of a specification set over an uncertainty space: fly
//! points of the space, judge every requirement by its robustness, search
//! for the point of lowest robustness ([`search`]: uniform random, scrambled
//! Sobol, CMA-ES with restarts), shrink a counterexample toward the nominal
//! scenario ([`shrink`]), write it as a scenario file that replays it
//! ([`replay`]), and bound the violation probability from independent
//! samples ([`bound`]).
//!
//! A point of the space becomes a complete scenario file (the base scenario
//! with the point's gains, lag, heading, model and mass error, plus a
//! `[flight]` table with its speed, seed and initial attitude and rate):
//! [`Problem::scenario_of`]. Every judged point is flown from that file's
//! content, and a replay flies the same file, so it gives the same
//! robustness to the bit.

pub mod bound;
pub mod campaign;
pub mod replay;
pub mod search;
pub mod shrink;

use serde::{Deserialize, Serialize};

use super::StudyError;
use crate::control::LawKind;
use crate::params::file::FlightFile;
use crate::params::{Override, Scenario};
use crate::quat::Quat;
use crate::spec::SignalSource as _;
use crate::spec::{Dim, Monitor, Point, SignalContext, SpecSet};

pub use bound::{clopper_pearson_upper, zero_failure_bound};
pub use replay::{ReplayError, Replayed, counterexample_toml, replay};
pub use search::{Method, Search, Stop, falsify, trials};
pub use shrink::{Shrunk, shrink, shrink_requirement};

/// The reference speed (m/s) of a point whose space does not vary it.
pub const NOMINAL_SPEED: f64 = 1.0;

/// What is verified: a base scenario, a specification set with its space,
/// a law, and optionally a shorter run than the mission.
#[derive(Debug, Clone, Copy)]
pub struct Problem<'a> {
    /// The base scenario (vehicle, mission, uncertainties).
    pub scenario: &'a Scenario,
    /// The requirements and the space.
    pub specs: &'a SpecSet,
    /// The attitude law flown.
    pub law: LawKind,
    /// Run length (s), if not the mission's duration plus the settle time.
    pub horizon: Option<f64>,
}

/// One flown point and its robustness per requirement.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Judged {
    /// Index of the point in its search (0-based, in search order).
    pub index: usize,
    /// The point.
    pub point: Point,
    /// Robustness of each requirement, in the spec file's order (-inf where
    /// a signal was not a number: the run diverged).
    #[serde(with = "extended_f64")]
    pub robustness: Vec<f64>,
    /// Why the run stopped early, if it did (judged on its samples up to there).
    pub stopped: Option<String>,
    /// Control steps flown.
    pub steps: u64,
}

/// Whether a robustness means met: > 0 (0, NaN and -inf are not).
fn met(r: f64) -> bool {
    r > 0.0
}

impl Judged {
    /// The set's robustness: the lowest over its requirements.
    pub fn worst(&self) -> f64 {
        self.robustness.iter().copied().fold(f64::INFINITY, f64::min)
    }

    /// Whether some requirement is not met (robustness <= 0 or undefined).
    pub fn violates(&self) -> bool {
        !met(self.worst())
    }

    /// The names of the requirements it does not meet.
    pub fn broken<'s>(&self, specs: &'s SpecSet) -> Vec<&'s str> {
        specs
            .requirements
            .iter()
            .zip(&self.robustness)
            .filter(|(_, r)| !met(**r))
            .map(|(q, _)| q.name.as_str())
            .collect()
    }
}

impl<'a> Problem<'a> {
    /// Verify `specs` over its space for `law`, flying the whole mission.
    pub fn new(scenario: &'a Scenario, specs: &'a SpecSet, law: LawKind) -> Self {
        Self { scenario, specs, law, horizon: None }
    }

    /// Fly only the first `seconds` of every run.
    pub fn with_horizon(mut self, seconds: Option<f64>) -> Self {
        self.horizon = seconds;
        self
    }

    /// The complete, replayable scenario of `point`: the base scenario with
    /// the point's values written into its file and a `[flight]` table.
    pub fn scenario_of(&self, point: &Point) -> Result<Scenario, crate::params::ConfigError> {
        let mut o = vec![Override::Law(self.law)];
        for (dim, v) in &point.values {
            match dim {
                Dim::PsiDeg => o.push(Override::PsiDeg(*v)),
                Dim::TauM => o.push(Override::TauM(*v)),
                Dim::K5 => o.push(Override::K5(*v)),
                Dim::K6 => o.push(Override::K6(*v)),
                Dim::ModelError => o.push(Override::ModelError(*v)),
                Dim::MassError => o.push(Override::MassError(*v)),
                _ => {}
            }
        }
        let q = initial_attitude(point);
        let flight = FlightFile {
            speed: point.get(Dim::Speed).unwrap_or(NOMINAL_SPEED),
            seed: point.get(Dim::Seed).map_or(0, |s| s as u64),
            initial_attitude: [q[0], q[1], q[2], q[3]],
            initial_body_rate: [
                point.get(Dim::RateX).unwrap_or(0.0),
                point.get(Dim::RateY).unwrap_or(0.0),
                point.get(Dim::RateZ).unwrap_or(0.0),
            ],
            ideal: false,
            duration: self.horizon,
        };
        self.scenario.edit(&format!("verification point {point}"), |f| {
            for o in &o {
                o.apply(f);
            }
            f.flight = Some(flight);
        })
    }

    /// Fly `point` and judge it against the specification set.
    pub fn judge(&self, index: usize, point: Point) -> Result<Judged, StudyError> {
        let fail = |e: Box<dyn std::error::Error + Send + Sync>| StudyError::Sample {
            index,
            point: point.to_string(),
            source: e,
        };
        let sc = self.scenario_of(&point).map_err(|e| fail(Box::new(e)))?;
        let (robustness, stopped, steps) = fly(&sc, self.specs).map_err(fail)?;
        Ok(Judged { index, point, robustness, stopped, steps })
    }

    /// The nominal point: every varied quantity at its nominal value
    /// ([`nominal`]); the seed and the error axis, which have none, at the
    /// low end of their range.
    pub fn nominal_point(&self) -> Point {
        let values = self
            .specs
            .space
            .ranges
            .iter()
            .map(|r| (r.dim, nominal(self.scenario, r.dim).unwrap_or(r.lo).clamp(r.lo, r.hi)))
            .collect();
        Point { values }
    }

    /// The scale of each requirement in the search objective: its
    /// robustness at the nominal point if that is finite and > 0, else 1.
    /// Dividing by it makes requirements in different units comparable
    /// (1 = as safe as nominal, 0 = on the boundary).
    pub fn scales(&self) -> Result<Vec<f64>, StudyError> {
        let j = self.judge(0, self.nominal_point())?;
        Ok(j.robustness.iter().map(|&r| if r.is_finite() && r > 0.0 { r } else { 1.0 }).collect())
    }
}

/// The search objective of a judged point: the lowest robustness over the
/// requirements, each divided by its scale ([`Problem::scales`]); <= 0
/// exactly when the point is a counterexample.
pub fn objective(j: &Judged, scales: &[f64]) -> f64 {
    let o = j.robustness.iter().zip(scales).map(|(r, s)| r / s).fold(f64::INFINITY, f64::min);
    if o.is_nan() { f64::NEG_INFINITY } else { o }
}

/// A run's failure that is not a divergence.
type RunFailure = Box<dyn std::error::Error + Send + Sync>;

/// Fly the `[flight]` of a complete scenario and give each requirement's
/// robustness, why the run stopped early (if it diverged) and the steps flown.
pub(crate) fn fly(sc: &Scenario, specs: &SpecSet) -> Result<(Vec<f64>, Option<String>, u64), RunFailure> {
    fly_observed(sc, specs, &mut |_, _| {})
}

/// [`fly`], handing `observe` every sample with the run's signal context
/// (a study's own figure of the same run, e.g. the time a rotor is pinned).
pub(crate) fn fly_observed(
    sc: &Scenario,
    specs: &SpecSet,
    observe: &mut dyn FnMut(&crate::sim::Sample, &SignalContext),
) -> Result<(Vec<f64>, Option<String>, u64), RunFailure> {
    let mut sim = sc.flight_simulator().ok_or("the scenario has no [flight] table")??;
    let context = SignalContext::of(&sim);
    let mut m = Monitor::new(specs.formulas(), context.clone(), sim.dt());
    let stopped = match sim.run(|s| {
        m.push(s);
        observe(s, &context);
    }) {
        Ok(_) => None,
        Err(e @ crate::sim::SimError::Diverged { .. }) => Some(e.to_string()),
        Err(e) => return Err(Box::new(e)),
    };
    let robustness = specs.formulas().map(|f| m.robustness(f)).collect();
    Ok((robustness, stopped, m.len() as u64))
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

/// The nominal value of `dim`: what the scenario flies when the space does
/// not vary it (no initial error or rate, the file's heading, lag, gains and
/// model error, no mass error, [`NOMINAL_SPEED`]). `None` for the seed and
/// the error axis, which have no nominal value.
pub fn nominal(scenario: &Scenario, dim: Dim) -> Option<f64> {
    Some(match dim {
        Dim::PsiDeg => scenario.position().psi.to_degrees(),
        Dim::AttitudeErrorDeg | Dim::RateX | Dim::RateY | Dim::RateZ => 0.0,
        Dim::TauM => scenario.vehicle().tau_m,
        Dim::K5 => scenario.attitude().k5,
        Dim::K6 => scenario.attitude().k6,
        Dim::Speed => NOMINAL_SPEED,
        Dim::ModelError => scenario.model_error(),
        Dim::MassError => scenario.mass_error(),
        Dim::AxisAzimuthDeg | Dim::AxisElevationDeg | Dim::Seed => return None,
    })
}

/// Serde for robustness vectors: JSON has no infinities, so a non-finite
/// value is written as the string "inf", "-inf" or "nan".
pub(crate) mod extended_f64 {
    use serde::{Deserialize, Deserializer, Serialize, Serializer};

    #[derive(Serialize, Deserialize)]
    #[serde(untagged)]
    enum Value {
        Number(f64),
        Text(String),
    }

    fn to_value(x: f64) -> Value {
        if x.is_finite() {
            Value::Number(x)
        } else if x.is_nan() {
            Value::Text("nan".into())
        } else if x > 0.0 {
            Value::Text("inf".into())
        } else {
            Value::Text("-inf".into())
        }
    }

    pub fn serialize<S: Serializer>(v: &[f64], s: S) -> Result<S::Ok, S::Error> {
        v.iter().map(|&x| to_value(x)).collect::<Vec<_>>().serialize(s)
    }

    pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<Vec<f64>, D::Error> {
        Vec::<Value>::deserialize(d)?
            .into_iter()
            .map(|v| match v {
                Value::Number(x) => Ok(x),
                Value::Text(t) => match t.as_str() {
                    "inf" => Ok(f64::INFINITY),
                    "-inf" => Ok(f64::NEG_INFINITY),
                    "nan" => Ok(f64::NAN),
                    _ => {
                        Err(serde::de::Error::custom(format!("{t:?}: expected a number, \"inf\", \"-inf\" or \"nan\"")))
                    }
                },
            })
            .collect()
    }
}
