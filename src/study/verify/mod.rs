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
pub mod merge;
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
pub use search::{MAX_BUDGET, Method, Search, Stop, falsify, trials};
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
#[serde(deny_unknown_fields)]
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
                // A peer law's own two gains stand in k5's and k6's places.
                Dim::K5 => o.push(Override::primary(Some(self.law), 0, *v)),
                Dim::K6 => o.push(Override::primary(Some(self.law), 1, *v)),
                Dim::ModelError => o.push(Override::ModelError(*v)),
                Dim::MassError => o.push(Override::MassError(*v)),
                Dim::Reference => o.push(Override::Reference(crate::spec::space::reference_of(*v))),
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

    /// Check, before the first simulation, that every point of the space
    /// builds a run that can be flown (with the horizon that will be
    /// flown): every corner of the box (the corners of its first 8
    /// dimensions, the rest at both ends in turn, if it has more), and every
    /// requirement's rotor signals against the vehicle. A value that fails
    /// (a speed whose mission is too long to fly, a lag out of range) is
    /// named with its corner.
    pub fn check_space(&self) -> Result<(), StudyError> {
        self.specs.check_rotors(self.scenario.vehicle().geometry.len())?;
        let ranges = &self.specs.space.ranges;
        let full = ranges.len().min(8);
        let mut corners: Vec<Vec<f64>> = (0..1usize << full)
            .map(|c| (0..ranges.len()).map(|d| if d < full && c >> d & 1 == 1 { 1.0 } else { 0.0 }).collect())
            .collect();
        for d in full..ranges.len() {
            let mut u = vec![0.0; ranges.len()];
            u[d] = 1.0;
            corners.push(u);
        }
        for u in corners {
            let point = self.specs.space.point(&u);
            let built =
                self.scenario_of(&point).map_err(|e| e.to_string()).and_then(|sc| match sc.flight_simulator() {
                    Some(Ok(_)) => Ok(()),
                    Some(Err(e)) => Err(e.to_string()),
                    None => Err("no [flight] table".into()),
                });
            if let Err(e) = built {
                return Err(StudyError::Search(format!(
                    "the space cannot be flown at its corner {point}{}: {e}; narrow the [space] range (nothing was flown)",
                    self.horizon.map(|h| format!(" with a horizon of {h} s")).unwrap_or_default()
                )));
            }
        }
        Ok(())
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

/// A shard of a random search as its file holds it (JSON): the study it
/// belongs to (law, requirements, space, configuration hash, horizon) and
/// the search. Unknown keys are refused.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct VerifyShard {
    /// [`VERIFY_SHARD_KIND`].
    pub kind: String,
    /// The law flown.
    pub law: String,
    /// Where the specification came from.
    pub spec_origin: String,
    /// `name: formula` per requirement: shards of different specs do not merge.
    pub requirements: Vec<String>,
    /// The space's ranges, as text.
    pub space: String,
    /// The configuration's hash ([`Scenario::config_hash`]).
    pub config_hash: String,
    /// Run length (s), if not the mission's.
    pub horizon: Option<f64>,
    /// The search.
    pub search: Search,
}

/// The kind of a verify shard file.
pub const VERIFY_SHARD_KIND: &str = "quadstep verify shard";

impl VerifyShard {
    /// The shard file of `search` on `problem`.
    pub fn new(problem: &Problem, search: Search) -> Self {
        Self {
            kind: VERIFY_SHARD_KIND.into(),
            law: problem.law.name().into(),
            spec_origin: problem.specs.origin.clone(),
            requirements: requirement_lines(problem.specs),
            space: space_text(problem.specs),
            config_hash: problem.scenario.config_hash(),
            horizon: problem.horizon,
            search,
        }
    }

    /// Parse a shard file's text: JSON objects where the file has tables
    /// (serde would also take a struct written as an array of its values in
    /// order: refused, as the writer never writes one), unknown keys refused.
    pub fn read(text: &str) -> Result<Self, String> {
        let v: serde_json::Value = serde_json::from_str(text).map_err(|e| e.to_string())?;
        crate::strict::objects_at(
            &v,
            &[
                "",
                "search",
                "search.shard",
                "search.best",
                "search.best.point",
                "search.worst[]",
                "search.worst[].point",
            ],
        )?;
        serde_json::from_value(v).map_err(|e| e.to_string())
    }

    /// The law of a shard of a search of `specs` on `scenario`, once its
    /// kind, requirements, space, configuration and horizon are checked to
    /// be that search's; `Err` names what differs.
    pub fn law_of(&self, scenario: &Scenario, specs: &SpecSet) -> Result<LawKind, String> {
        if self.kind != VERIFY_SHARD_KIND {
            return Err(format!("kind {:?}, expected {VERIFY_SHARD_KIND:?}", self.kind));
        }
        if self.requirements != requirement_lines(specs) || self.space != space_text(specs) {
            return Err(format!(
                "the shard was run on other requirements or another space than {} (it names {})",
                specs.origin, self.spec_origin
            ));
        }
        if self.config_hash != scenario.config_hash() {
            return Err(format!(
                "the shard was run with configuration {} but {} hashes to {}",
                self.config_hash,
                scenario.origin(),
                scenario.config_hash()
            ));
        }
        if let Some(h) = self.horizon
            && !(h.is_finite() && h > 0.0)
        {
            return Err(format!("horizon {h} is not allowed: a run length in seconds, finite and > 0"));
        }
        self.law.parse()
    }
}

fn requirement_lines(specs: &SpecSet) -> Vec<String> {
    specs.requirements.iter().map(|r| format!("{}: {}", r.name, r.text)).collect()
}

fn space_text(specs: &SpecSet) -> String {
    specs.space.ranges.iter().map(|r| format!("{} = [{}, {}]", r.dim.name(), r.lo, r.hi)).collect::<Vec<_>>().join(", ")
}

/// Fly a recorded point again (from its index and point, as the search did)
/// and compare what the record says with what the flight gives, bit for
/// bit: robustness, why it stopped, steps. `Err` names the first field that
/// differs; a record read from a file is believed only after this.
pub fn check_record(problem: &Problem, j: &Judged) -> Result<(), StudyError> {
    let again = problem.judge(j.index, j.point.clone())?;
    let differs = |field: &str, recorded: String, flown: String| {
        Err(StudyError::Search(format!(
            "the record of sample {} ({}) does not replay: {field} is {recorded} in the record but {flown} when flown again",
            j.index, j.point
        )))
    };
    let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
    let show = |v: &[f64]| format!("[{}]", v.iter().map(|&x| crate::units::readable(x)).collect::<Vec<_>>().join(", "));
    if bits(&again.robustness) != bits(&j.robustness) {
        return differs("robustness", show(&j.robustness), show(&again.robustness));
    }
    if again.stopped != j.stopped {
        return differs("stopped", format!("{:?}", j.stopped), format!("{:?}", again.stopped));
    }
    if again.steps != j.steps {
        return differs("steps", j.steps.to_string(), again.steps.to_string());
    }
    Ok(())
}

/// Fly sample `position` (0-based, in the shard's own order) of a random
/// search's shard again and compare it with the shard's per-sample record
/// (each requirement's histogram bin and the verdict). `Err` names the sample.
pub fn audit_sample(problem: &Problem, search: &Search, position: usize) -> Result<(), StudyError> {
    let index = search.shard.index + position * search.shard.count;
    let point = problem.specs.space.point(&search::random_point(search.seed, index, problem.specs.space.len()));
    let j = problem.judge(index, point)?;
    let width = problem.specs.requirements.len() + 1;
    let flown: Vec<u8> = search::sample_record(&j).collect();
    let recorded = search.samples.get(position * width..(position + 1) * width);
    if recorded != Some(&flown[..]) {
        return Err(StudyError::Search(format!(
            "sample {index} ({}) does not replay: its record {recorded:?} (bins and verdict) but {flown:?} when flown again",
            j.point
        )));
    }
    Ok(())
}

/// Fly the sample of improvement `(at, objective)` (1-based) of a random
/// search seeded `seed` again: its objective must be the recorded one to the bit.
pub fn audit_improvement(problem: &Problem, scales: &[f64], seed: u64, at: usize, o: f64) -> Result<(), StudyError> {
    let index = at.checked_sub(1).ok_or_else(|| StudyError::Search("an improvement at simulation 0".into()))?;
    let point = problem.specs.space.point(&search::random_point(seed, index, problem.specs.space.len()));
    let j = problem.judge(index, point)?;
    let flown = objective(&j, scales);
    if flown.to_bits() != o.to_bits() {
        return Err(StudyError::Search(format!(
            "the improvement at simulation {at} does not replay: objective {} in the record but {} when flown again",
            crate::units::readable(o),
            crate::units::readable(flown)
        )));
    }
    Ok(())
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
/// model error and reference, no mass error, [`NOMINAL_SPEED`]). `None` for the seed and
/// the error axis, which have no nominal value.
pub fn nominal(scenario: &Scenario, dim: Dim) -> Option<f64> {
    Some(match dim {
        Dim::PsiDeg => scenario.position().psi.to_degrees(),
        Dim::AttitudeErrorDeg | Dim::RateX | Dim::RateY | Dim::RateZ => 0.0,
        Dim::TauM => scenario.vehicle().tau_m,
        Dim::K5 => scenario.attitude().gains().k5,
        Dim::K6 => scenario.attitude().gains().k6,
        Dim::Speed => NOMINAL_SPEED,
        Dim::ModelError => scenario.model_error(),
        Dim::MassError => scenario.mass_error(),
        Dim::Reference => crate::spec::space::reference_index(scenario.mission().reference),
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
