//! The scenario file as written (`configs/*.toml`): plain serde structs, units
//! as in the file (rpm and degrees where the field name says so). Unknown keys
//! are refused. [`super::Scenario::from_file`] validates these and converts
//! them to SI once.

use serde::{Deserialize, Serialize};

use crate::allocation::AllocatorKind;
use crate::allocation::geometry::Spin;
use crate::control::LawKind;
use crate::plant::BiasSign;

/// The whole file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ScenarioFile {
    /// Airframe (Table 1).
    pub vehicle: VehicleFile,
    /// Rotor speed limits and motor model (eq. 16, section 5).
    pub rotors: RotorsFile,
    /// Position controller (section 4.1, Table 2).
    pub position_control: PositionControlFile,
    /// Attitude controller (section 4.2, Table 2).
    pub attitude_control: AttitudeControlFile,
    /// Rotor-speed allocation.
    pub allocation: AllocationFile,
    /// Gauss-Markov disturbances (eqs. 12-13, Table 2).
    pub disturbance: DisturbanceFile,
    /// Sensor errors (Table 2).
    pub sensors: SensorsFile,
    /// Model error drawn per run (section 5).
    pub model_error: ModelErrorFile,
    /// Rates, integration and divergence bounds.
    pub simulation: SimulationFile,
    /// Waypoint mission (section 5).
    pub mission: MissionFile,
    /// Monte Carlo study settings.
    pub monte_carlo: MonteCarloFile,
    /// Gain-region sweep settings (optional; defaults apply when absent).
    #[serde(default)]
    pub gain_region: Option<GainRegionFile>,
    /// One flight to replay (`quadstep simulate --scenario`): what a
    /// counterexample file written by `quadstep verify` adds to the scenario.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub flight: Option<FlightFile>,
    /// What the flight was judged to give when it was written: requirements
    /// and their robustness, which a replay recomputes and compares.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub replay: Option<ReplayFile>,
}

/// One flight of the mission, complete: with the rest of the file it is a
/// replayable scenario.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FlightFile {
    /// Reference speed along the path (m/s).
    pub speed: f64,
    /// Seed of the run's draws (model error, sensor bias and noise, disturbances).
    pub seed: u64,
    /// Initial attitude q_b (unit quaternion, scalar last).
    #[serde(deserialize_with = "crate::strict::array")]
    pub initial_attitude: [f64; 4],
    /// Initial body rate (body, rad/s).
    #[serde(deserialize_with = "crate::strict::array")]
    pub initial_body_rate: [f64; 3],
    /// Turn off model error, sensor errors and disturbances.
    #[serde(default)]
    pub ideal: bool,
    /// Run length (s) instead of the mission's duration plus the settle time.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub duration: Option<f64>,
}

/// The robustness a flight was judged to have when its file was written.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ReplayFile {
    /// The requirements, in the order they were judged.
    pub requirement: Vec<ReplayRequirement>,
}

/// One requirement of a [`ReplayFile`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ReplayRequirement {
    /// Its name in the specification file.
    pub name: String,
    /// Its STL formula.
    pub formula: String,
    /// The robustness recorded (exact: TOML keeps every bit of an f64).
    pub robustness: f64,
}

/// Airframe.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct VehicleFile {
    /// kg
    pub mass: f64,
    /// m/s^2
    pub gravity: f64,
    /// m
    pub arm_length: f64,
    /// Rotor layout.
    pub layout: LayoutFile,
    /// N s^2
    pub k_f: f64,
    /// N m s^2
    pub k_tau: f64,
    /// kg m^2
    pub inertia: InertiaFile,
    /// Rotors of a `layout = "custom"` vehicle, one `[[vehicle.rotor]]` table each.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub rotor: Option<Vec<RotorFile>>,
}

/// One rotor of a custom layout (body axes, x_b towards rotor 1).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RotorFile {
    /// Position [x, y, z] (m, body axes).
    #[serde(deserialize_with = "crate::strict::array")]
    pub position: [f64; 3],
    /// "cw" or "ccw" seen from above.
    pub spin: Spin,
    /// Thrust coefficient (N s^2); defaults to vehicle.k_f.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub k_f: Option<f64>,
    /// Reaction torque coefficient (N m s^2); defaults to vehicle.k_tau.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub k_tau: Option<f64>,
}

/// Rotor layout choice.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum LayoutFile {
    /// The paper's `+` layout.
    Plus,
    /// The `X` layout.
    X,
    /// Any 4 to 8 rotors listed as `[[vehicle.rotor]]` tables.
    Custom,
}

/// Inertia entries (kg m^2) and the sign convention of the products.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct InertiaFile {
    /// J_xx
    pub xx: f64,
    /// J_yy
    pub yy: f64,
    /// J_zz
    pub zz: f64,
    /// J_xy
    pub xy: f64,
    /// J_xz
    pub xz: f64,
    /// J_yz
    pub yz: f64,
    /// How the products enter the tensor.
    pub products: ProductsConvention,
}

/// Sign convention of the products of inertia.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum ProductsConvention {
    /// `J_xy = integral of x y dm`, entering the tensor negated.
    Integral,
    /// The values are the tensor's off-diagonal entries as they stand.
    Tensor,
}

/// Rotor speed limits (rpm) and motor model.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RotorsFile {
    /// rpm
    pub min_speed_rpm: f64,
    /// rpm
    pub max_speed_rpm: f64,
    /// Motor DC gain (-), eq. 16.
    pub k_m: f64,
    /// Motor time constant (s), eq. 16; 0 means no lag.
    pub tau_m: f64,
}

/// Position controller.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PositionControlFile {
    /// s^-2
    pub k1: f64,
    /// s^-1
    pub k2: f64,
    /// s^-2
    pub k3: f64,
    /// s^-1
    pub k4: f64,
    /// N
    pub f_min: f64,
    /// N
    pub f_max: f64,
    /// deg
    pub phi_max_deg: f64,
    /// deg
    pub psi_deg: f64,
}

/// Attitude controller.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct AttitudeControlFile {
    /// Which law.
    pub law: LawKind,
    /// k5 (-)
    pub k5: f64,
    /// k6 (-)
    pub k6: f64,
    /// k7 (1/s): the lag-aware law's decay rate of z3 = tau_rotors - tau_des
    /// (and of the thrust error); default [`crate::control::laws::DEFAULT_K7`].
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub k7: Option<f64>,
    /// gamma (1/(N m)^2 in V3 = V2 + gamma/2 |z3|^2): the lag-aware law's
    /// weight of z3; default [`crate::control::laws::DEFAULT_GAMMA`].
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub gamma: Option<f64>,
    /// Feed the law the desired attitude's rate and its derivatives, from the
    /// position loop's derivative (default false: the paper's setting, every
    /// law derived for a constant q_d). Only for the laws with feed-forward
    /// terms: corrected, lag-aware, se3.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub feed_forward: Option<bool>,
    /// `[attitude_control.se3]`: the SE(3) law's gains (default: its hand gains).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub se3: Option<Se3GainsFile>,
    /// `[attitude_control.px4]`: PX4's gains (default: PX4's defaults).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub px4: Option<Px4GainsFile>,
    /// `[attitude_control.indi]`: INDI's gains (default: its hand gains).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub indi: Option<IndiGainsFile>,
}

/// `[attitude_control.se3]`: the gains of `law = "se3"`.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Se3GainsFile {
    /// k_R (1/s^2); default the law's hand gain.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub k_r: Option<f64>,
    /// k_w (1/s); default the law's hand gain.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub k_w: Option<f64>,
}

/// `[attitude_control.px4]`: the gains of `law = "px4"`.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Px4GainsFile {
    /// MC_ROLL_P = MC_PITCH_P (1/s); default the law's hand gain.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub roll_p: Option<f64>,
    /// MC_ROLLRATE_P = MC_PITCHRATE_P (normalised torque per rad/s); default the law's hand gain.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub rollrate_p: Option<f64>,
}

/// `[attitude_control.indi]`: the gains of `law = "indi"`.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct IndiGainsFile {
    /// k_att (1/s^2); default the law's hand gain.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub k_att: Option<f64>,
    /// k_rate (1/s); default the law's hand gain.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub k_rate: Option<f64>,
}

/// Allocation settings.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct AllocationFile {
    /// Which allocator the simulator uses.
    pub allocator: AllocatorKind,
    /// Priority weight of the thrust error.
    pub weight_thrust: f64,
    /// Priority weight of the roll-torque error.
    pub weight_roll: f64,
    /// Priority weight of the pitch-torque error.
    pub weight_pitch: f64,
    /// Priority weight of the yaw-torque error.
    pub weight_yaw: f64,
    /// Relative Tikhonov regulariser on u.
    pub regularization: f64,
}

/// Gauss-Markov disturbance parameters.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DisturbanceFile {
    /// s^-1
    pub beta_f: f64,
    /// s^-1
    pub beta_tau: f64,
    /// N^2/s^2
    pub alpha_f: f64,
    /// N^2 m^2/s^2
    pub alpha_tau: f64,
}

/// Sensor errors.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SensorsFile {
    /// rad/s
    pub gyro_bias: f64,
    /// rad^2/s^2
    pub gyro_noise_variance: f64,
    /// deg
    pub euler_bias_deg: f64,
    /// deg^2
    pub euler_noise_variance_deg2: f64,
    /// Sign of the biases.
    pub bias_sign: BiasSign,
    /// m
    pub position_noise_std: f64,
    /// m/s
    pub velocity_noise_std: f64,
}

/// Model error.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ModelErrorFile {
    /// Half-width of the uniform relative error (-).
    pub relative: f64,
    /// Relative error of the plant's mass over the nominal mass the
    /// controllers assume (-; 0.1 flies a vehicle 10 % heavier than designed for).
    #[serde(default, skip_serializing_if = "is_zero")]
    pub mass: f64,
}

fn is_zero(x: &f64) -> bool {
    *x == 0.0
}

/// Rates and bounds.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SimulationFile {
    /// Hz
    pub control_rate_hz: f64,
    /// Hz
    pub plant_rate_hz: f64,
    /// s
    pub settle_time: f64,
    /// m
    pub max_position: f64,
    /// rad/s
    pub max_rate: f64,
    /// s: transport delay in the actuator path, rounded to whole control
    /// periods (rotor commands reach the motors this late; default none).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub actuator_delay: Option<f64>,
}

/// Waypoint mission.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MissionFile {
    /// m, inertial, z up
    #[serde(deserialize_with = "crate::strict::vec_of_arrays")]
    pub waypoints: Vec<[f64; 3]>,
    /// m/s
    pub speeds: Vec<f64>,
    /// m
    pub arrival_radius: f64,
    /// The reference flown through the waypoints: "linear" (the paper's,
    /// constant speed along the polyline; the default) or "minsnap".
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub reference: Option<crate::sim::ReferenceKind>,
    /// m/s: the min-snap planner's bound on each segment's midpoint velocity
    /// per axis (default 3, RotorPy's).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub minsnap_v_max: Option<f64>,
}

/// Monte Carlo study.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MonteCarloFile {
    /// Runs per speed.
    pub runs: usize,
    /// Study seed.
    pub seed: u64,
    /// s
    pub bin_width: f64,
}

/// Gain-region sweep.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GainRegionFile {
    /// Smallest and largest k5 of the log-spaced grid.
    #[serde(deserialize_with = "crate::strict::array")]
    pub k5_range: [f64; 2],
    /// Smallest and largest k6 of the log-spaced grid.
    #[serde(deserialize_with = "crate::strict::array")]
    pub k6_range: [f64; 2],
    /// Grid points along k5.
    pub k5_points: usize,
    /// Grid points along k6.
    pub k6_points: usize,
    /// Motor time constants swept (s).
    pub tau_m: Vec<f64>,
    /// Simulated time per initial condition (s).
    pub horizon: f64,
    /// Whether sensor noise and bias are on in the sweep.
    pub noise: bool,
    /// Seed of the initial-condition set (and the noise, when on).
    pub seed: u64,
    /// Number of initial attitude errors per cell.
    pub initial_conditions: usize,
}
