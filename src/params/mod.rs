//! Vehicle and scenario parameters: Tables 1 and 2 and section 5 of the paper,
//! read from a TOML file ([`file`]), validated ([`validate`]), converted to SI
//! once and built into the model's own types ([`build`]). This is the only
//! layer that knows the file format: the model (plant, control, allocation,
//! sim) never imports it.
//!
//! A study varies a parameter with a typed [`Override`] (or any typed edit of
//! the file, [`Scenario::edit`]); the result is validated like the file is,
//! and its [`Scenario::source`] and [`Scenario::config_hash`] describe the
//! configuration that actually runs.
//!
//! The paper's scenario is compiled in ([`Scenario::paper`], [`PAPER_TOML`]):
//! every command works from any directory without a file.

pub mod annotate;
pub mod build;
pub mod file;
pub mod overrides;
pub mod validate;

use std::path::Path;

use nalgebra::Vector3;
use thiserror::Error;

use crate::allocation::AllocationParams;
use crate::allocation::geometry::GeometryError;
use crate::control::{AttitudeParams, PositionParams};
use crate::plant::{DisturbanceParams, SensorParams, Vehicle};
use crate::sim::SimulationParams;
pub use file::ScenarioFile;
pub use overrides::Override;

/// The largest scenario file read (bytes): a scenario is a few kilobytes;
/// anything larger is not one.
pub const MAX_FILE_BYTES: u64 = 1 << 20;

/// The most control steps one run may take (2.8 h of flight at 1 kHz): a
/// finite value that asks for more (a tiny speed, a long settle time) is
/// refused instead of running for days.
pub const MAX_RUN_STEPS: u64 = 10_000_000;

/// The most plant integration steps one run may take (control steps times substeps).
pub const MAX_PLANT_STEPS: u64 = 100_000_000;

/// The longest settle time after the reference stops (s).
pub const MAX_SETTLE_S: f64 = 3600.0;

/// The most time bins of Monte Carlo statistics over all speeds (each keeps
/// three exact accumulators in memory, about 150 bytes).
pub const MAX_BINS: usize = 1_000_000;

/// The most Monte Carlo runs over all speeds (one record of each is kept, about 150 bytes).
pub const MAX_TOTAL_RUNS: usize = 10_000_000;

/// The largest gain accepted (k1..k6 and the gain-region ranges).
pub const MAX_GAIN: f64 = 1e6;

/// The largest heading magnitude accepted (deg).
pub const MAX_HEADING_DEG: f64 = 720.0;

/// Why a scenario was refused.
#[derive(Debug, Error)]
pub enum ConfigError {
    /// The file could not be read.
    #[error("cannot read {path}")]
    Io {
        /// The path given.
        path: String,
        /// The OS error.
        source: std::io::Error,
    },
    /// The file is not valid TOML, has an unknown key, or a value of the wrong type.
    #[error("{path}: {message}")]
    Parse {
        /// The path given (or "<string>").
        path: String,
        /// The parser's message, with the key and line.
        message: String,
    },
    /// A value is outside its allowed range.
    #[error("{field} = {value} is not allowed: {allowed}")]
    Invalid {
        /// Dotted key of the field, as in the file.
        field: String,
        /// The value found.
        value: String,
        /// What is allowed.
        allowed: String,
    },
    /// The rotor layout is unusable.
    #[error("vehicle: {0}")]
    Geometry(GeometryError),
    /// The file is larger than any scenario.
    #[error("{path} is larger than {limit} bytes: not a scenario file")]
    TooLarge {
        /// The path given.
        path: String,
        /// The limit (bytes).
        limit: u64,
    },
}

// Not `#[from]`: the message carries the cause, so it is no `source()` and an
// error chain prints it once.
impl From<GeometryError> for ConfigError {
    fn from(e: GeometryError) -> Self {
        ConfigError::Geometry(e)
    }
}

/// Waypoint mission.
#[derive(Debug, Clone, PartialEq)]
pub struct Mission {
    /// Waypoints (m, inertial, z up), at least 2, consecutive ones distinct.
    pub waypoints: Vec<Vector3<f64>>,
    /// Speeds flown (m/s).
    pub speeds: Vec<f64>,
    /// Arrival radius at the last waypoint (m).
    pub arrival_radius: f64,
    /// The reference flown through the waypoints.
    pub reference: crate::sim::ReferenceKind,
    /// The min-snap planner's midpoint velocity bound (m/s).
    pub minsnap_v_max: f64,
}

/// Monte Carlo settings.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MonteCarloParams {
    /// Runs per speed.
    pub runs: usize,
    /// Study seed.
    pub seed: u64,
    /// Time-bin width of the streamed statistics (s).
    pub bin_width: f64,
}

/// Gain-region sweep settings.
#[derive(Debug, Clone, PartialEq)]
pub struct GainRegionParams {
    /// k5 grid bounds.
    pub k5_range: [f64; 2],
    /// k6 grid bounds.
    pub k6_range: [f64; 2],
    /// k5 grid points.
    pub k5_points: usize,
    /// k6 grid points.
    pub k6_points: usize,
    /// Motor time constants (s).
    pub tau_m: Vec<f64>,
    /// Simulated time per initial condition (s).
    pub horizon: f64,
    /// Sensor noise and bias on or off.
    pub noise: bool,
    /// Seed of the initial-condition set.
    pub seed: u64,
    /// Initial conditions per cell.
    pub initial_conditions: usize,
}

impl Default for GainRegionParams {
    fn default() -> Self {
        Self {
            k5_range: [1.0, 150.0],
            k6_range: [0.3, 50.0],
            k5_points: 40,
            k6_points: 40,
            tau_m: vec![0.0, 0.010, 0.020, 0.050, 0.100],
            horizon: 3.0,
            noise: false,
            seed: 7,
            initial_conditions: 8,
        }
    }
}

/// One complete flight of the mission (the file's `[flight]`), SI.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FlightParams {
    /// Reference speed (m/s).
    pub speed: f64,
    /// Seed of the run's draws.
    pub seed: u64,
    /// Initial attitude q_b (unit, scalar last).
    pub initial_attitude: crate::quat::Quat,
    /// Initial body rate (body, rad/s).
    pub initial_body_rate: nalgebra::Vector3<f64>,
    /// Which uncertainties are drawn.
    pub uncertainty: crate::sim::Uncertainty,
    /// Run length in control steps, if not the mission's duration plus the settle time.
    pub steps: Option<u64>,
}

/// A validated scenario, SI throughout. Read-only: vary it with
/// [`Scenario::with`] or [`Scenario::edit`], which validate again.
#[derive(Debug, Clone, PartialEq)]
pub struct Scenario {
    vehicle: Vehicle,
    position: PositionParams,
    attitude: AttitudeParams,
    allocation: AllocationParams,
    disturbance: DisturbanceParams,
    sensors: SensorParams,
    model_error: f64,
    mass_error: f64,
    sim: SimulationParams,
    mission: Mission,
    flight: Option<FlightParams>,
    monte_carlo: MonteCarloParams,
    gain_region: GainRegionParams,
    source: ScenarioFile,
    origin: String,
}

/// Where the built-in scenario says it came from.
pub const PAPER_ORIGIN: &str = "built-in paper scenario (configs/paper.toml)";

impl Scenario {
    /// Read and validate a scenario file.
    pub fn from_file(path: impl AsRef<Path>) -> Result<Self, ConfigError> {
        let path = path.as_ref();
        Self::from_parsed_at(ScenarioFile::read(path)?, &path.display().to_string())
    }

    /// Parse and validate scenario text; `origin` names it in errors.
    pub fn from_toml_str(text: &str, origin: &str) -> Result<Self, ConfigError> {
        Self::from_parsed_at(ScenarioFile::from_toml_str(text, origin)?, origin)
    }

    /// The paper's scenario, built in (the text of `configs/paper.toml`,
    /// compiled into the binary; a test keeps it valid).
    pub fn paper() -> Self {
        match Self::from_toml_str(PAPER_TOML, PAPER_ORIGIN) {
            Ok(s) => s,
            Err(e) => unreachable!("the built-in paper scenario is valid (tests/config_validation.rs): {e}"),
        }
    }

    /// The scenario file at `path`, or the built-in paper scenario when `None`.
    pub fn from_file_or_paper(path: Option<&Path>) -> Result<Self, ConfigError> {
        match path {
            Some(p) => Self::from_file(p),
            None => Ok(Self::paper()),
        }
    }

    /// The scenario or the paper's, as a configuration: a file with a
    /// `[flight]` or `[replay]` table (a complete, replayable scenario) is
    /// refused, since a command or call that flies its own runs would
    /// silently ignore them; such a file is flown with `--scenario`.
    pub fn configuration_or_paper(path: Option<&Path>) -> Result<Self, ConfigError> {
        let sc = Self::from_file_or_paper(path)?;
        let tables: Vec<&str> =
            [("[flight]", sc.source().flight.is_some()), ("[replay]", sc.source().replay.is_some())]
                .into_iter()
                .filter_map(|(t, present)| present.then_some(t))
                .collect();
        if tables.is_empty() {
            return Ok(sc);
        }
        Err(ConfigError::Invalid {
            field: tables.join(" and "),
            value: format!("a table of {}", sc.origin()),
            allowed: "only in a complete scenario, which is flown as one (`quadstep simulate --scenario FILE`); a \
                      configuration (--config, config=) has no [flight] or [replay]: remove them to use the file as one"
                .into(),
        })
    }

    /// Validate a parsed file (origin "<parsed>").
    pub fn from_parsed(file: ScenarioFile) -> Result<Self, ConfigError> {
        Self::from_parsed_at(file, "<parsed>")
    }

    /// Validate a parsed file that came from `origin`.
    pub fn from_parsed_at(file: ScenarioFile, origin: &str) -> Result<Self, ConfigError> {
        validate::scenario(file, origin.to_string())
    }

    /// This scenario with `overrides` applied to its file, validated again.
    pub fn with(&self, overrides: &[Override]) -> Result<Self, ConfigError> {
        if overrides.is_empty() {
            return Ok(self.clone());
        }
        let mut file = self.source.clone();
        let mut origin = self.origin.clone();
        for o in overrides {
            o.apply(&mut file);
            origin.push_str(&format!(" + {o}"));
        }
        validate::scenario(file, origin)
    }

    /// This scenario with any typed edit of its file, validated again;
    /// `what` describes the edit in [`Scenario::origin`].
    pub fn edit(&self, what: &str, change: impl FnOnce(&mut ScenarioFile)) -> Result<Self, ConfigError> {
        let mut file = self.source.clone();
        change(&mut file);
        validate::scenario(file, format!("{} + {what}", self.origin))
    }

    /// Airframe and rotors.
    pub fn vehicle(&self) -> &Vehicle {
        &self.vehicle
    }

    /// Position controller.
    pub fn position(&self) -> &PositionParams {
        &self.position
    }

    /// Attitude controller (law and gains).
    pub fn attitude(&self) -> &AttitudeParams {
        &self.attitude
    }

    /// Allocation.
    pub fn allocation(&self) -> &AllocationParams {
        &self.allocation
    }

    /// Disturbances.
    pub fn disturbance(&self) -> &DisturbanceParams {
        &self.disturbance
    }

    /// Sensors.
    pub fn sensors(&self) -> &SensorParams {
        &self.sensors
    }

    /// Half-width of the uniform relative model error.
    pub fn model_error(&self) -> f64 {
        self.model_error
    }

    /// Relative error of the plant's mass over the nominal the controllers assume.
    pub fn mass_error(&self) -> f64 {
        self.mass_error
    }

    /// The file's `[flight]`, if it has one.
    pub fn flight(&self) -> Option<&FlightParams> {
        self.flight.as_ref()
    }

    /// Rates and bounds.
    pub fn sim(&self) -> &SimulationParams {
        &self.sim
    }

    /// Mission.
    pub fn mission(&self) -> &Mission {
        &self.mission
    }

    /// Monte Carlo settings.
    pub fn monte_carlo(&self) -> &MonteCarloParams {
        &self.monte_carlo
    }

    /// Gain-region settings.
    pub fn gain_region(&self) -> &GainRegionParams {
        &self.gain_region
    }

    /// The file as validated (after any overrides): what actually runs.
    pub fn source(&self) -> &ScenarioFile {
        &self.source
    }

    /// Where it came from, with the overrides applied since.
    pub fn origin(&self) -> &str {
        &self.origin
    }

    /// The scenario file text as TOML (for reports), canonically serialised.
    pub fn source_toml(&self) -> String {
        toml::to_string(&self.source).unwrap_or_default()
    }

    /// A 64-bit FNV-1a hash of the canonical TOML, printed in hex in reports so
    /// a reader can tell which configuration produced them.
    pub fn config_hash(&self) -> String {
        fnv1a_hex(self.source_toml().as_bytes())
    }
}

/// The 64-bit FNV-1a hash of `bytes` as 16 hex digits: the identity a
/// configuration (and a certificate's problem) is named by.
pub fn fnv1a_hex(bytes: &[u8]) -> String {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for &b in bytes {
        h ^= u64::from(b);
        h = h.wrapping_mul(0x0000_0100_0000_01b3);
    }
    format!("{h:016x}")
}

impl ScenarioFile {
    /// Read a scenario file without validating its values.
    pub fn read(path: impl AsRef<Path>) -> Result<Self, ConfigError> {
        use std::io::Read as _;
        let path = path.as_ref();
        let io = |source| ConfigError::Io { path: path.display().to_string(), source };
        let file = std::fs::File::open(path).map_err(io)?;
        let mut text = String::new();
        file.take(MAX_FILE_BYTES + 1).read_to_string(&mut text).map_err(io)?;
        if text.len() as u64 > MAX_FILE_BYTES {
            return Err(ConfigError::TooLarge { path: path.display().to_string(), limit: MAX_FILE_BYTES });
        }
        Self::from_toml_str(&text, &path.display().to_string())
    }

    /// Parse scenario text; `origin` names it in errors.
    pub fn from_toml_str(text: &str, origin: &str) -> Result<Self, ConfigError> {
        toml::from_str(text).map_err(|e| ConfigError::Parse { path: origin.to_string(), message: e.to_string() })
    }
}

/// The text of `configs/paper.toml`, compiled in.
pub const PAPER_TOML: &str = include_str!("../../configs/paper.toml");

#[cfg(test)]
mod tests {
    use super::*;
    use crate::units::RPM_TO_RAD_S;

    #[test]
    fn paper_scenario_is_valid_and_in_si() {
        let s = Scenario::paper();
        assert!((s.vehicle().speed_max - 7000.0 * RPM_TO_RAD_S).abs() < 1e-12);
        assert!((s.position().phi_max - 25f64.to_radians()).abs() < 1e-15);
        // Integral convention: the tensor's off-diagonal entries are the negated products.
        assert_eq!(s.vehicle().inertia[(1, 2)], 70.249e-6);
        assert_eq!(s.vehicle().inertia[(0, 1)], -0.284e-6);
        assert_eq!(s.sim().plant_substeps, 1);
        assert_eq!(s.mission().waypoints.len(), 5);
        // Hover needs about 4133 rpm, inside 0..7000 rpm.
        let hover_rpm = s.vehicle().hover_speed() / RPM_TO_RAD_S;
        assert!((hover_rpm - 4133.0).abs() < 5.0, "{hover_rpm}");
    }
}
