//! Validation of a parsed scenario file: every field checked against its
//! allowed range, then converted to SI and built into the model's own types.
//! A failure names the field as it is written in the file, the value and what
//! is allowed ([`ConfigError::Invalid`]).

use nalgebra::{Matrix3, Vector3};

use super::file::{FlightFile, GainRegionFile, LayoutFile, ProductsConvention, ScenarioFile};
use super::{
    ConfigError, FlightParams, GainRegionParams, MAX_BINS, MAX_GAIN, MAX_HEADING_DEG, MAX_PLANT_STEPS, MAX_RUN_STEPS,
    MAX_SETTLE_S, MAX_TOTAL_RUNS, Mission, MonteCarloParams, Scenario,
};
use crate::allocation::AllocationParams;
use crate::allocation::geometry::{Rotor, RotorGeometry};
use crate::control::{AttitudeParams, PositionParams};
use crate::plant::{DisturbanceParams, SensorParams, Vehicle};
use crate::quat::Quat;
use crate::sim::{SimulationParams, Uncertainty};
use crate::units::RPM_TO_RAD_S;

/// How a value is shown in an error: numbers readably (1e300, not 300 digits).
pub(super) trait Shown {
    /// The text.
    fn shown(&self) -> String;
}

impl Shown for f64 {
    fn shown(&self) -> String {
        let a = self.abs();
        if a.is_finite() && a != 0.0 && !(1e-6..1e15).contains(&a) { format!("{self:e}") } else { format!("{self}") }
    }
}

macro_rules! shown_by_display {
    ($($t:ty),*) => {$(impl Shown for $t { fn shown(&self) -> String { self.to_string() } })*};
}
shown_by_display!(usize, u64, &str, String);

pub(super) fn invalid(field: &str, value: impl Shown, allowed: &str) -> ConfigError {
    ConfigError::Invalid { field: field.to_string(), value: value.shown(), allowed: allowed.to_string() }
}

/// A gain: finite, > 0 and at most [`MAX_GAIN`].
fn gain(field: &str, value: f64) -> Result<f64, ConfigError> {
    if value.is_finite() && value > 0.0 && value <= MAX_GAIN {
        Ok(value)
    } else {
        Err(invalid(field, value, &format!("a number in (0, {MAX_GAIN:e}] (larger gains overflow the control law)")))
    }
}

/// `value` must be finite and > 0.
fn positive(field: &str, value: f64) -> Result<f64, ConfigError> {
    if value.is_finite() && value > 0.0 { Ok(value) } else { Err(invalid(field, value, "a finite number > 0")) }
}

/// `value` must be finite and >= 0.
fn non_negative(field: &str, value: f64) -> Result<f64, ConfigError> {
    if value.is_finite() && value >= 0.0 { Ok(value) } else { Err(invalid(field, value, "a finite number >= 0")) }
}

/// `value` must be finite.
fn finite(field: &str, value: f64) -> Result<f64, ConfigError> {
    if value.is_finite() { Ok(value) } else { Err(invalid(field, value, "a finite number")) }
}

/// Validate a parsed file read from `origin` and build the scenario.
pub(super) fn scenario(file: ScenarioFile, origin: String) -> Result<Scenario, ConfigError> {
    let vehicle = validate_vehicle(&file)?;
    let pc = &file.position_control;
    let f_min = positive("position_control.f_min", pc.f_min)?;
    let f_max = positive("position_control.f_max", pc.f_max)?;
    if f_min >= f_max {
        return Err(invalid("position_control.f_min", f_min, &format!("less than position_control.f_max = {f_max}")));
    }
    if !(pc.phi_max_deg.is_finite() && pc.phi_max_deg > 0.0 && pc.phi_max_deg < 90.0) {
        return Err(invalid("position_control.phi_max_deg", pc.phi_max_deg, "in (0, 90) degrees"));
    }
    let max_thrust: f64 = vehicle.geometry.rotors().iter().map(|r| r.k_f * vehicle.speed_max * vehicle.speed_max).sum();
    if f_min < vehicle.geometry.rotors().iter().map(|r| r.k_f * vehicle.speed_min.powi(2)).sum::<f64>() {
        return Err(invalid(
            "position_control.f_min",
            f_min,
            "at least the thrust of all rotors at rotors.min_speed_rpm",
        ));
    }
    if f_min > max_thrust {
        return Err(invalid(
            "position_control.f_min",
            f_min,
            &format!("at most the thrust of all rotors at rotors.max_speed_rpm ({max_thrust:.3} N)"),
        ));
    }
    if f_max > max_thrust {
        return Err(invalid(
            "position_control.f_max",
            f_max,
            &format!("at most the thrust of all rotors at rotors.max_speed_rpm ({max_thrust:.3} N)"),
        ));
    }
    let psi_deg = finite("position_control.psi_deg", pc.psi_deg)?;
    if psi_deg.abs() > MAX_HEADING_DEG {
        return Err(invalid(
            "position_control.psi_deg",
            psi_deg,
            &format!(
                "in [-{MAX_HEADING_DEG}, {MAX_HEADING_DEG}] degrees (two turns either way; beyond that a heading loses precision)"
            ),
        ));
    }
    let position = PositionParams {
        k1: gain("position_control.k1", pc.k1)?,
        k2: gain("position_control.k2", pc.k2)?,
        k3: gain("position_control.k3", pc.k3)?,
        k4: gain("position_control.k4", pc.k4)?,
        f_min,
        f_max,
        phi_max: pc.phi_max_deg.to_radians(),
        psi: psi_deg.to_radians(),
    };
    let ac = &file.attitude_control;
    let attitude = AttitudeParams {
        law: ac.law,
        k5: gain("attitude_control.k5", ac.k5)?,
        k6: gain("attitude_control.k6", ac.k6)?,
        k7: gain("attitude_control.k7", ac.k7.unwrap_or(crate::control::laws::DEFAULT_K7))?,
        gamma: gain("attitude_control.gamma", ac.gamma.unwrap_or(crate::control::laws::DEFAULT_GAMMA))?,
        feed_forward: match ac.feed_forward {
            Some(true) if !ac.law.feed_forward() => {
                return Err(invalid(
                    "attitude_control.feed_forward",
                    format!("true with law = \"{}\", which has no feed-forward terms", ac.law.name()),
                    &format!(
                        "feed_forward = true only with the laws that have them ({}), or false",
                        crate::control::LawKind::ALL
                            .iter()
                            .filter(|k| k.feed_forward())
                            .map(|k| k.name())
                            .collect::<Vec<_>>()
                            .join(", ")
                    ),
                ));
            }
            f => f.unwrap_or(false),
        },
        peers: {
            let d = crate::control::PeerGains::default();
            let pair = |law: &str,
                        names: [&str; 2],
                        given: [Option<f64>; 2],
                        hand: [f64; 2]|
             -> Result<[f64; 2], ConfigError> {
                Ok([
                    gain(&format!("attitude_control.{law}.{}", names[0]), given[0].unwrap_or(hand[0]))?,
                    gain(&format!("attitude_control.{law}.{}", names[1]), given[1].unwrap_or(hand[1]))?,
                ])
            };
            crate::control::PeerGains {
                se3: match &ac.se3 {
                    Some(g) => pair("se3", ["k_r", "k_w"], [g.k_r, g.k_w], d.se3)?,
                    None => d.se3,
                },
                px4: match &ac.px4 {
                    Some(g) => pair("px4", ["roll_p", "rollrate_p"], [g.roll_p, g.rollrate_p], d.px4)?,
                    None => d.px4,
                },
                indi: match &ac.indi {
                    Some(g) => pair("indi", ["k_att", "k_rate"], [g.k_att, g.k_rate], d.indi)?,
                    None => d.indi,
                },
            }
        },
    };
    let al = &file.allocation;
    let allocation = AllocationParams {
        allocator: al.allocator,
        weights: [
            positive("allocation.weight_thrust", al.weight_thrust)?,
            positive("allocation.weight_roll", al.weight_roll)?,
            positive("allocation.weight_pitch", al.weight_pitch)?,
            positive("allocation.weight_yaw", al.weight_yaw)?,
        ],
        regularization: non_negative("allocation.regularization", al.regularization)?,
    };
    if allocation.regularization > 1e-2 {
        return Err(invalid("allocation.regularization", allocation.regularization, "in [0, 1e-2]"));
    }
    let d = &file.disturbance;
    let disturbance = DisturbanceParams {
        beta_f: positive("disturbance.beta_f", d.beta_f)?,
        beta_tau: positive("disturbance.beta_tau", d.beta_tau)?,
        alpha_f: non_negative("disturbance.alpha_f", d.alpha_f)?,
        alpha_tau: non_negative("disturbance.alpha_tau", d.alpha_tau)?,
    };
    let s = &file.sensors;
    let sensors = SensorParams {
        gyro_bias: non_negative("sensors.gyro_bias", s.gyro_bias)?,
        gyro_noise_variance: non_negative("sensors.gyro_noise_variance", s.gyro_noise_variance)?,
        euler_bias: non_negative("sensors.euler_bias_deg", s.euler_bias_deg)?.to_radians(),
        euler_noise_variance: non_negative("sensors.euler_noise_variance_deg2", s.euler_noise_variance_deg2)?
            * (std::f64::consts::PI / 180.0).powi(2),
        bias_sign: s.bias_sign,
        position_noise_std: non_negative("sensors.position_noise_std", s.position_noise_std)?,
        velocity_noise_std: non_negative("sensors.velocity_noise_std", s.velocity_noise_std)?,
    };
    let model_error = non_negative("model_error.relative", file.model_error.relative)?;
    if model_error >= 0.5 {
        return Err(invalid("model_error.relative", model_error, "in [0, 0.5)"));
    }
    let mass_error = finite("model_error.mass", file.model_error.mass)?;
    if !(-0.5..=1.0).contains(&mass_error) {
        return Err(invalid("model_error.mass", mass_error, "in [-0.5, 1] (the plant's mass relative to the nominal)"));
    }
    let sim = validate_simulation(&file)?;
    let mission = validate_mission(&file, &sim)?;
    let flight = match &file.flight {
        None => None,
        Some(f) => Some(validate_flight(f, &mission, &sim)?),
    };
    let mc = &file.monte_carlo;
    if mc.runs == 0 || mc.runs.saturating_mul(mission.speeds.len()) > MAX_TOTAL_RUNS {
        return Err(invalid(
            "monte_carlo.runs",
            mc.runs,
            &format!(
                "an integer in 1..={} for {} speeds (at most {MAX_TOTAL_RUNS} runs in all: one record of each is kept)",
                MAX_TOTAL_RUNS / mission.speeds.len(),
                mission.speeds.len()
            ),
        ));
    }
    let bin_width = positive("monte_carlo.bin_width", mc.bin_width)?;
    if bin_width < sim.control_dt() * 0.999 {
        return Err(invalid(
            "monte_carlo.bin_width",
            bin_width,
            &format!("at least one control period ({} s)", sim.control_dt()),
        ));
    }
    let length = mission_length(&mission.waypoints);
    let bins: f64 = mission.speeds.iter().map(|v| ((length / v + sim.settle_time) / bin_width).ceil() + 1.0).sum();
    if bins > MAX_BINS as f64 {
        return Err(invalid(
            "monte_carlo.bin_width",
            bin_width,
            &format!(
                "wide enough for at most {MAX_BINS} time bins over all speeds (this mission needs {bins:.0}; each bin keeps its statistics in memory)"
            ),
        ));
    }
    let monte_carlo = MonteCarloParams { runs: mc.runs, seed: mc.seed, bin_width };
    let gain_region = match &file.gain_region {
        None => GainRegionParams::default(),
        Some(g) => validate_gain_region(g, &sim)?,
    };
    Ok(Scenario {
        vehicle,
        position,
        attitude,
        allocation,
        disturbance,
        sensors,
        model_error,
        mass_error,
        sim,
        mission,
        flight,
        monte_carlo,
        gain_region,
        source: file,
        origin,
    })
}

fn validate_vehicle(file: &ScenarioFile) -> Result<Vehicle, ConfigError> {
    let v = &file.vehicle;
    let mass = positive("vehicle.mass", v.mass)?;
    let gravity = positive("vehicle.gravity", v.gravity)?;
    let l = positive("vehicle.arm_length", v.arm_length)?;
    let k_f = positive("vehicle.k_f", v.k_f)?;
    let k_tau = positive("vehicle.k_tau", v.k_tau)?;
    let i = &v.inertia;
    let xx = positive("vehicle.inertia.xx", i.xx)?;
    let yy = positive("vehicle.inertia.yy", i.yy)?;
    let zz = positive("vehicle.inertia.zz", i.zz)?;
    let xy = finite("vehicle.inertia.xy", i.xy)?;
    let xz = finite("vehicle.inertia.xz", i.xz)?;
    let yz = finite("vehicle.inertia.yz", i.yz)?;
    let sign = match i.products {
        ProductsConvention::Integral => -1.0,
        ProductsConvention::Tensor => 1.0,
    };
    let inertia = Matrix3::new(xx, sign * xy, sign * xz, sign * xy, yy, sign * yz, sign * xz, sign * yz, zz);
    if inertia.cholesky().is_none() {
        let eig = inertia.symmetric_eigenvalues();
        return Err(invalid(
            "vehicle.inertia",
            format!("eigenvalues {:.3e}, {:.3e}, {:.3e}", eig[0], eig[1], eig[2]),
            "a positive definite tensor (all eigenvalues > 0)",
        ));
    }
    // Physical inertia also satisfies the triangle inequality on the principal moments.
    let eig = inertia.symmetric_eigenvalues();
    let (a, b, c) = (eig[0], eig[1], eig[2]);
    if a + b < c * (1.0 - 1e-9) || a + c < b * (1.0 - 1e-9) || b + c < a * (1.0 - 1e-9) {
        return Err(invalid(
            "vehicle.inertia",
            format!("principal moments {a:.4e}, {b:.4e}, {c:.4e}"),
            "moments obeying the triangle inequality (J1 + J2 >= J3), as any rigid body does",
        ));
    }
    if v.layout != LayoutFile::Custom && v.rotor.is_some() {
        return Err(invalid(
            "vehicle.rotor",
            "a rotor list",
            "only with vehicle.layout = \"custom\" (plus and x place their rotors themselves)",
        ));
    }
    let geometry = match v.layout {
        LayoutFile::Plus => RotorGeometry::plus(l, k_f, k_tau)?,
        LayoutFile::X => RotorGeometry::x(l, k_f, k_tau)?,
        LayoutFile::Custom => {
            let list = v.rotor.as_ref().ok_or_else(|| {
                invalid("vehicle.rotor", "missing", "4 to 8 [[vehicle.rotor]] tables for layout = \"custom\"")
            })?;
            let rotors = list
                .iter()
                .map(|r| Rotor {
                    position: Vector3::from(r.position),
                    spin: r.spin,
                    k_f: r.k_f.unwrap_or(k_f),
                    k_tau: r.k_tau.unwrap_or(k_tau),
                })
                .collect::<Vec<_>>();
            RotorGeometry::new(&rotors)?
        }
    };
    let r = &file.rotors;
    let min_rpm = non_negative("rotors.min_speed_rpm", r.min_speed_rpm)?;
    let max_rpm = positive("rotors.max_speed_rpm", r.max_speed_rpm)?;
    if min_rpm >= max_rpm {
        return Err(invalid("rotors.min_speed_rpm", min_rpm, &format!("less than rotors.max_speed_rpm = {max_rpm}")));
    }
    let k_m = positive("rotors.k_m", r.k_m)?;
    let tau_m = non_negative("rotors.tau_m", r.tau_m)?;
    if tau_m > 1.0 {
        return Err(invalid("rotors.tau_m", tau_m, "in [0, 1] s"));
    }
    let vehicle = Vehicle {
        mass,
        gravity,
        inertia,
        geometry,
        arm_length: l,
        speed_min: min_rpm * RPM_TO_RAD_S,
        speed_max: max_rpm * RPM_TO_RAD_S,
        k_m,
        tau_m,
    };
    let hover = vehicle.hover_speed();
    if hover >= vehicle.speed_max {
        return Err(invalid(
            "rotors.max_speed_rpm",
            max_rpm,
            &format!("above the hover speed {:.0} rpm, or the vehicle cannot hover", hover / RPM_TO_RAD_S),
        ));
    }
    Ok(vehicle)
}

fn validate_simulation(file: &ScenarioFile) -> Result<SimulationParams, ConfigError> {
    let s = &file.simulation;
    let control = positive("simulation.control_rate_hz", s.control_rate_hz)?;
    if !(10.0..=100_000.0).contains(&control) {
        return Err(invalid("simulation.control_rate_hz", control, "in [10, 100000] Hz"));
    }
    let plant = positive("simulation.plant_rate_hz", s.plant_rate_hz)?;
    let ratio = plant / control;
    let substeps = ratio.round();
    if !(1.0..=1000.0).contains(&substeps) || (ratio - substeps).abs() > 1e-9 * ratio {
        return Err(invalid(
            "simulation.plant_rate_hz",
            plant,
            &format!("an integer multiple (1 to 1000) of simulation.control_rate_hz = {control}"),
        ));
    }
    Ok(SimulationParams {
        control_rate_hz: control,
        plant_substeps: substeps as usize,
        settle_time: {
            let t = non_negative("simulation.settle_time", s.settle_time)?;
            if t > MAX_SETTLE_S {
                return Err(invalid("simulation.settle_time", t, &format!("in [0, {MAX_SETTLE_S}] s")));
            }
            t
        },
        max_position: positive("simulation.max_position", s.max_position)?,
        max_rate: positive("simulation.max_rate", s.max_rate)?,
        actuator_delay_steps: match s.actuator_delay {
            None => 0,
            Some(d) => {
                let d = non_negative("simulation.actuator_delay", d)?;
                if d > 1.0 {
                    return Err(invalid("simulation.actuator_delay", d, "in [0, 1] s"));
                }
                (d * control).round() as usize
            }
        },
    })
}

/// Length of the polyline through `points` (m).
fn mission_length(points: &[Vector3<f64>]) -> f64 {
    points.windows(2).map(|w| (w[1] - w[0]).norm()).sum()
}

/// Check that a run of `duration` s fits the step limits; `field`, `value` name what set it.
pub(super) fn check_duration(
    field: &str,
    value: f64,
    duration: f64,
    sim: &SimulationParams,
) -> Result<(), ConfigError> {
    let steps = duration * sim.control_rate_hz;
    if !(steps <= MAX_RUN_STEPS as f64 && steps * sim.plant_substeps as f64 <= MAX_PLANT_STEPS as f64) {
        return Err(invalid(
            field,
            value,
            &format!(
                "a value giving a run of at most {MAX_RUN_STEPS} control steps and {MAX_PLANT_STEPS} plant steps \
                 (this one lasts {duration:.4e} s at {} Hz)",
                sim.control_rate_hz
            ),
        ));
    }
    Ok(())
}

/// The `[flight]` table: a speed the mission can be flown at, a unit
/// initial attitude and a finite initial rate below the divergence bound.
fn validate_flight(f: &FlightFile, mission: &Mission, sim: &SimulationParams) -> Result<FlightParams, ConfigError> {
    let length = mission_length(&mission.waypoints);
    if !(f.speed.is_finite() && f.speed > 0.0 && f.speed <= 50.0) {
        return Err(invalid("flight.speed", f.speed, "a reference speed in (0, 50] m/s"));
    }
    // A flight of a given duration flies that long, however long the mission would take.
    if f.duration.is_none() {
        check_duration("flight.speed", f.speed, length / f.speed + sim.settle_time, sim)?;
    }
    let q = Quat::from(f.initial_attitude);
    if !(q.iter().all(|x| x.is_finite()) && (q.norm() - 1.0).abs() <= 1e-9) {
        return Err(invalid(
            "flight.initial_attitude",
            format!("{:?} (norm {})", f.initial_attitude, q.norm()),
            "a unit quaternion [q1, q2, q3, q4], scalar last, norm within 1e-9 of 1",
        ));
    }
    let w = Vector3::from(f.initial_body_rate);
    if !(w.iter().all(|x| x.is_finite()) && w.norm() < sim.max_rate) {
        return Err(invalid(
            "flight.initial_body_rate",
            format!("{:?}", f.initial_body_rate),
            &format!("finite, with |w| below simulation.max_rate = {} rad/s", sim.max_rate),
        ));
    }
    let uncertainty = if f.ideal { Uncertainty::NONE } else { Uncertainty::ALL };
    let steps = match f.duration {
        None => None,
        Some(d) => {
            let period = 1.0 / sim.control_rate_hz;
            if !(d.is_finite() && d >= period) {
                return Err(invalid(
                    "flight.duration",
                    d,
                    &format!("a run length in seconds, finite and at least one control period ({period} s)"),
                ));
            }
            check_duration("flight.duration", d, d, sim)?;
            Some(((d * sim.control_rate_hz).round() as u64).max(1))
        }
    };
    Ok(FlightParams { speed: f.speed, seed: f.seed, initial_attitude: q, initial_body_rate: w, uncertainty, steps })
}

fn validate_mission(file: &ScenarioFile, sim: &SimulationParams) -> Result<Mission, ConfigError> {
    let m = &file.mission;
    if m.waypoints.len() < 2 {
        return Err(invalid("mission.waypoints", format!("{} waypoint(s)", m.waypoints.len()), "at least 2 waypoints"));
    }
    let mut waypoints = Vec::with_capacity(m.waypoints.len());
    for (i, w) in m.waypoints.iter().enumerate() {
        for (axis, value) in w.iter().enumerate() {
            finite(&format!("mission.waypoints[{i}][{axis}]"), *value)?;
        }
        let p = Vector3::new(w[0], w[1], w[2]);
        if p.norm() > sim.max_position {
            return Err(invalid(
                &format!("mission.waypoints[{i}]"),
                format!("{w:?} (|r| = {} m)", p.norm().shown()),
                &format!("a point within simulation.max_position = {} m of the origin", sim.max_position),
            ));
        }
        if let Some(prev) = waypoints.last() {
            let gap: Vector3<f64> = p - prev;
            if gap.norm() < 1e-6 {
                return Err(invalid(
                    &format!("mission.waypoints[{i}]"),
                    format!("{w:?}"),
                    "a point distinct from the previous waypoint",
                ));
            }
        }
        waypoints.push(p);
    }
    if m.speeds.is_empty() {
        return Err(invalid("mission.speeds", "[]", "at least one speed"));
    }
    let length = mission_length(&waypoints);
    for (i, s) in m.speeds.iter().enumerate() {
        let s = positive(&format!("mission.speeds[{i}]"), *s)?;
        if s > 50.0 {
            return Err(invalid(&format!("mission.speeds[{i}]"), s, "in (0, 50] m/s"));
        }
        check_duration(&format!("mission.speeds[{i}]"), s, length / s + sim.settle_time, sim)?;
    }
    let reference = m.reference.unwrap_or_default();
    let minsnap_v_max =
        positive("mission.minsnap_v_max", m.minsnap_v_max.unwrap_or(crate::sim::minsnap::DEFAULT_V_MAX))?;
    if reference == crate::sim::ReferenceKind::MinSnap {
        for (i, w) in waypoints.windows(2).enumerate() {
            let gap = (w[1] - w[0]).norm();
            if gap <= crate::sim::minsnap::MIN_SEGMENT {
                return Err(invalid(
                    &format!("mission.waypoints[{}]", i + 1),
                    format!("{} m from the previous waypoint", gap.shown()),
                    &format!(
                        "with mission.reference = \"minsnap\", a point more than {} m from the previous one (the \
                         planner, as RotorPy's, would drop it)",
                        crate::sim::minsnap::MIN_SEGMENT
                    ),
                ));
            }
        }
        // Plan every speed now, so that a bound no plan meets is refused before any run.
        for (i, &s) in m.speeds.iter().enumerate() {
            if let Err(e) = crate::sim::minsnap::MinSnap::new(&waypoints, s, minsnap_v_max) {
                return Err(invalid(
                    &format!("mission.speeds[{i}]"),
                    format!("{s} m/s with mission.minsnap_v_max = {minsnap_v_max} m/s ({e})"),
                    "a speed the min-snap planner can plan under its midpoint velocity bound (raise \
                     mission.minsnap_v_max)",
                ));
            }
        }
    }
    Ok(Mission {
        waypoints,
        speeds: m.speeds.clone(),
        arrival_radius: positive("mission.arrival_radius", m.arrival_radius)?,
        reference,
        minsnap_v_max,
    })
}

fn validate_gain_region(g: &GainRegionFile, sim: &SimulationParams) -> Result<GainRegionParams, ConfigError> {
    for (name, r) in [("gain_region.k5_range", g.k5_range), ("gain_region.k6_range", g.k6_range)] {
        gain(name, r[0])?;
        gain(name, r[1])?;
        if r[0] >= r[1] {
            return Err(invalid(name, format!("{r:?}"), "[low, high] with 0 < low < high"));
        }
    }
    for (name, n) in [("gain_region.k5_points", g.k5_points), ("gain_region.k6_points", g.k6_points)] {
        if !(2..=400).contains(&n) {
            return Err(invalid(name, n, "an integer in 2..=400"));
        }
    }
    if g.tau_m.is_empty() {
        return Err(invalid("gain_region.tau_m", "[]", "at least one motor time constant"));
    }
    for (i, t) in g.tau_m.iter().enumerate() {
        let t = non_negative(&format!("gain_region.tau_m[{i}]"), *t)?;
        if t > 1.0 {
            return Err(invalid(&format!("gain_region.tau_m[{i}]"), t, "in [0, 1] s"));
        }
        // Heatmaps are named by the whole millisecond: two values there would overwrite each other.
        if g.tau_m[..i].iter().any(|u| (u * 1000.0).round() == (t * 1000.0).round()) {
            return Err(invalid(
                &format!("gain_region.tau_m[{i}]"),
                t,
                "a motor time constant at least 1 ms away from the others listed",
            ));
        }
    }
    let horizon = positive("gain_region.horizon", g.horizon)?;
    if horizon > 600.0 {
        return Err(invalid("gain_region.horizon", horizon, "in (0, 600] s"));
    }
    check_duration("gain_region.horizon", horizon, horizon, sim)?;
    if !(1..=1000).contains(&g.initial_conditions) {
        return Err(invalid("gain_region.initial_conditions", g.initial_conditions, "an integer in 1..=1000"));
    }
    Ok(GainRegionParams {
        k5_range: g.k5_range,
        k6_range: g.k6_range,
        k5_points: g.k5_points,
        k6_points: g.k6_points,
        tau_m: g.tau_m.clone(),
        horizon,
        noise: g.noise,
        seed: g.seed,
        initial_conditions: g.initial_conditions,
    })
}
