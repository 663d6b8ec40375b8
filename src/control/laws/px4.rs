//! PX4's cascaded attitude and rate control ([`super::LawKind::Px4`]),
//! ported from PX4-Autopilot (not its framework):
//!
//! - **Attitude P** (`src/modules/mc_att_control/AttitudeControl/AttitudeControl.cpp`,
//!   `AttitudeControl::update` and `setProportionalGain`): the reduced
//!   attitude `qd_red` turns the body z axis onto the desired one by the
//!   shortest arc (tilt first); the remaining yaw rotation is scaled by the
//!   yaw weight `MC_YAW_WEIGHT`; the error `eq = 2 Im(canonical(q^-1 qd))`
//!   gives the rate setpoint `eq * [P_roll, P_pitch, P_yaw / yaw_w]`, clipped
//!   to the rate limits `MC_*RATE_MAX`. PX4's current reference model
//!   (`propagateReferenceModel`, which filters the setpoint before this P)
//!   is not ported: the P tracks the setpoint itself, as PX4 did before it.
//! - **Rate PID** (`src/lib/rate_control/rate_control.cpp`,
//!   `RateControl::update`, `RateControl::updateIntegral`): the output is
//!   `u = P (w_sp - w) + I_int - D w_dot`, the D term on the measured angular
//!   acceleration; the integrator advances by `i_factor I (w_sp - w) dt`
//!   with `i_factor = max(0, 1 - (e / 400 deg/s)^2)` and is clipped to
//!   `MC_*R_INT_LIM`. PX4 also stops the integrator on an axis its allocator
//!   reports saturated; the attitude interface here passes no allocator
//!   status, so that anti-windup is not ported and the clip is the only limit.
//! - **Measured signals** (`src/modules/sensors/vehicle_angular_velocity`):
//!   the rate is the gyro through a 2nd-order Butterworth low-pass at
//!   `IMU_GYRO_CUTOFF` (40 Hz) and `w_dot` the raw difference of the gyro
//!   through one at `IMU_DGYRO_CUTOFF` (30 Hz) ([`super::filter`]).
//!
//! **Units.** PX4's rate loop outputs a normalised torque that its control
//! allocator turns into actuator commands through the rotors' effectiveness
//! (`ActuatorEffectivenessRotors`: a unit of torque is what one rotor's full
//! thrust gives on its arm, and for yaw its full drag torque). So here a
//! normalised torque of 1 about axis i is `max_j |M_(i+1) j| w_max^2`, the
//! largest torque one rotor at full speed makes about that axis (the mixer
//! `M`): 2.34 N m in roll and pitch and 4.08 N m in yaw for the paper's
//! vehicle. PX4's parameters then keep their units and defaults.
//!
//! The gains k5 and k6 of the scenario play the parts of `MC_ROLL_P` =
//! `MC_PITCH_P` (1/s) and `MC_ROLLRATE_P` = `MC_PITCHRATE_P` (normalised
//! torque per rad/s). Every other gain keeps its ratio to them from PX4's
//! defaults: yaw P 2.8 / 6.5 of k5, rate I 0.2 / 0.15 and D 0.003 / 0.15 of
//! k6, yaw rate P 0.2 / 0.15 and I 0.1 / 0.15 of k6, yaw rate D 0.

use nalgebra::Vector3;

use super::filter::Butterworth2;
use super::{AttitudeGains, LawProperties};
use crate::allocation::geometry::MixerMatrix;
use crate::control::{AttitudeController, AttitudeInput};
use crate::quat::{self, Quat};

/// PX4's default `MC_ROLL_P` (1/s).
pub const PX4_ROLL_P: f64 = 6.5;
/// PX4's default `MC_YAW_P` (1/s).
pub const PX4_YAW_P: f64 = 2.8;
/// PX4's default `MC_YAW_WEIGHT` (-).
pub const PX4_YAW_WEIGHT: f64 = 0.4;
/// PX4's default `MC_ROLLRATE_P` (normalised torque per rad/s).
pub const PX4_ROLLRATE_P: f64 = 0.15;
/// PX4's default `MC_ROLLRATE_I`.
pub const PX4_ROLLRATE_I: f64 = 0.2;
/// PX4's default `MC_ROLLRATE_D`.
pub const PX4_ROLLRATE_D: f64 = 0.003;
/// PX4's default `MC_YAWRATE_P`.
pub const PX4_YAWRATE_P: f64 = 0.2;
/// PX4's default `MC_YAWRATE_I`.
pub const PX4_YAWRATE_I: f64 = 0.1;
/// PX4's default `MC_RR_INT_LIM`, `MC_PR_INT_LIM` and `MC_YR_INT_LIM` (normalised torque).
pub const PX4_INT_LIM: f64 = 0.3;
/// PX4's default `MC_ROLLRATE_MAX`, `MC_PITCHRATE_MAX`, `MC_YAWRATE_MAX` (rad/s).
pub const PX4_RATE_MAX: [f64; 3] =
    [220.0 * std::f64::consts::PI / 180.0, 220.0 * std::f64::consts::PI / 180.0, 200.0 * std::f64::consts::PI / 180.0];
/// PX4's default `IMU_GYRO_CUTOFF` (Hz).
pub const PX4_GYRO_CUTOFF_HZ: f64 = 40.0;
/// PX4's default `IMU_DGYRO_CUTOFF` (Hz).
pub const PX4_DGYRO_CUTOFF_HZ: f64 = 30.0;

/// PX4's attitude P and rate PID with their filters and state.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Px4Law {
    /// Attitude P gains (1/s), roll, pitch, yaw (yaw before the yaw weight's compensation).
    pub att_p: Vector3<f64>,
    /// Yaw weight (-, in [0, 1]).
    pub yaw_weight: f64,
    /// Rate P gains (normalised torque per rad/s).
    pub rate_p: Vector3<f64>,
    /// Rate I gains (normalised torque per rad).
    pub rate_i: Vector3<f64>,
    /// Rate D gains (normalised torque per rad/s^2).
    pub rate_d: Vector3<f64>,
    /// Integrator limits (normalised torque).
    pub int_lim: Vector3<f64>,
    /// Rate limits (rad/s).
    pub rate_max: Vector3<f64>,
    /// A normalised torque of 1 per axis (N m): see the module doc.
    pub torque_unit: Vector3<f64>,
    /// The rate integrator (normalised torque).
    pub rate_int: Vector3<f64>,
    gyro: Butterworth2,
    dgyro: Butterworth2,
    last: Option<(f64, Vector3<f64>)>,
}

/// `Quatf(src, dst)` of PX4's matrix library: the shortest-arc rotation
/// taking `src` to `dst` (scalar last here), with its 180-degree case.
fn shortest_arc(src: &Vector3<f64>, dst: &Vector3<f64>) -> Quat {
    let mut cr = src.cross(dst);
    let dt = src.dot(dst);
    let q4 = if cr.norm() < 1e-5 && dt < 0.0 {
        let a = src.abs();
        let axis = if a[0] < a[1] {
            if a[0] < a[2] { Vector3::x() } else { Vector3::z() }
        } else if a[1] < a[2] {
            Vector3::y()
        } else {
            Vector3::z()
        };
        cr = src.cross(&axis);
        0.0
    } else {
        dt + (src.norm_squared() * dst.norm_squared()).sqrt()
    };
    quat::normalize(&Quat::new(cr[0], cr[1], cr[2], q4))
}

/// The sign of `q` that has a non-negative scalar part (PX4's `canonical`).
#[inline]
fn canonical(q: &Quat) -> Quat {
    if q[3] < 0.0 { -q } else { *q }
}

/// The body z axis in the reference frame (PX4's `dcm_z`).
#[inline]
fn z_axis(q: &Quat) -> Vector3<f64> {
    quat::dcm(q).transpose().column(2).into_owned()
}

impl Px4Law {
    /// The law with `MC_ROLL_P = MC_PITCH_P = k5` (1/s), `MC_ROLLRATE_P =
    /// MC_PITCHRATE_P = k6`, PX4's ratios for every other gain and no torque
    /// unit yet (NaN, so that it commands NaN until [`Px4Law::with_mixer`]).
    pub fn new(k5: f64, k6: f64, _j: &nalgebra::Matrix3<f64>) -> Self {
        let s = k6 / PX4_ROLLRATE_P;
        Self {
            att_p: Vector3::new(k5, k5, k5 * PX4_YAW_P / PX4_ROLL_P),
            yaw_weight: PX4_YAW_WEIGHT,
            rate_p: Vector3::new(k6, k6, PX4_YAWRATE_P * s),
            rate_i: Vector3::new(PX4_ROLLRATE_I * s, PX4_ROLLRATE_I * s, PX4_YAWRATE_I * s),
            rate_d: Vector3::new(PX4_ROLLRATE_D * s, PX4_ROLLRATE_D * s, 0.0),
            int_lim: Vector3::repeat(PX4_INT_LIM),
            rate_max: Vector3::from(PX4_RATE_MAX),
            torque_unit: Vector3::repeat(f64::NAN),
            rate_int: Vector3::zeros(),
            gyro: Butterworth2::new(PX4_GYRO_CUTOFF_HZ),
            dgyro: Butterworth2::at_rest(PX4_DGYRO_CUTOFF_HZ),
            last: None,
        }
    }

    /// The torque unit from the nominal mixer and the top rotor speed `speed_max` (rad/s).
    pub fn with_mixer(mut self, mixer: &MixerMatrix, speed_max: f64) -> Self {
        self.torque_unit = torque_unit(mixer, speed_max);
        self
    }

    /// The cutoffs (Hz) of the gyro's filter and of the angular acceleration's.
    pub fn filter_cutoffs_hz(&self) -> (f64, f64) {
        (self.gyro.cutoff_hz, self.dgyro.cutoff_hz)
    }

    /// The rate setpoint of `AttitudeControl::update` (rad/s, body) for attitude `q` and setpoint `qd`.
    pub fn rate_setpoint(&self, q: &Quat, qd: &Quat) -> Vector3<f64> {
        let (e_z, e_z_d) = (z_axis(q), z_axis(qd));
        let mut qd_red = shortest_arc(&e_z, &e_z_d);
        if qd_red[0].abs() > 1.0 - 1e-5 || qd_red[1].abs() > 1.0 - 1e-5 {
            // Thrust axes opposite: full attitude control (PX4's corner case).
            qd_red = *qd;
        } else {
            qd_red = quat::product(&qd_red, q);
        }
        let mut dyaw = canonical(&quat::product(&quat::conjugate(&qd_red), qd));
        dyaw[3] = dyaw[3].clamp(-1.0, 1.0);
        dyaw[2] = dyaw[2].clamp(-1.0, 1.0);
        let w = self.yaw_weight;
        let scaled = Quat::new(0.0, 0.0, (w * dyaw[2].asin()).sin(), (w * dyaw[3].acos()).cos());
        let qd_w = quat::product(&qd_red, &scaled);
        let qe = canonical(&quat::product(&quat::conjugate(q), &qd_w));
        let eq = 2.0 * quat::vector_part(&qe);
        let mut gain = self.att_p;
        if w > 1e-4 {
            gain[2] /= w;
        }
        let sp = eq.component_mul(&gain);
        Vector3::from_fn(|i, _| sp[i].clamp(-self.rate_max[i], self.rate_max[i]))
    }

    /// One step of `RateControl::update` and `updateIntegral`: the
    /// normalised torque for rate `rate`, setpoint `rate_sp` and angular
    /// acceleration `w_dot`, advancing the integrator by `dt` (s).
    pub fn rate_control(
        &mut self,
        rate: &Vector3<f64>,
        rate_sp: &Vector3<f64>,
        w_dot: &Vector3<f64>,
        dt: f64,
    ) -> Vector3<f64> {
        let e = rate_sp - rate;
        let u = self.rate_p.component_mul(&e) + self.rate_int - self.rate_d.component_mul(w_dot);
        for i in 0..3 {
            let f = e[i] / 400f64.to_radians();
            let i_factor = (1.0 - f * f).max(0.0);
            let next = self.rate_int[i] + i_factor * self.rate_i[i] * e[i] * dt;
            if next.is_finite() {
                self.rate_int[i] = next.clamp(-self.int_lim[i], self.int_lim[i]);
            }
        }
        u
    }
}

/// A normalised torque of 1 per axis (N m): the largest torque one rotor at
/// `speed_max` (rad/s) makes about that axis through `mixer`.
pub fn torque_unit(mixer: &MixerMatrix, speed_max: f64) -> Vector3<f64> {
    let s2 = speed_max * speed_max;
    Vector3::from_fn(|i, _| (0..mixer.ncols()).map(|j| mixer[(i + 1, j)].abs()).fold(0.0, f64::max) * s2)
}

impl AttitudeController for Px4Law {
    fn torque(&mut self, input: &AttitudeInput) -> Vector3<f64> {
        let dt = self.last.map_or(0.0, |(t, _)| input.t - t);
        let raw_dot = match self.last {
            Some((_, w0)) if dt > 0.0 => (input.w - w0) / dt,
            _ => Vector3::zeros(),
        };
        self.last = Some((input.t, input.w));
        self.gyro.set_dt(dt);
        self.dgyro.set_dt(dt);
        let rate = self.gyro.apply(&input.w);
        let w_dot = self.dgyro.apply(&raw_dot);
        let sp = self.rate_setpoint(&input.q_b, &input.q_d);
        let u = self.rate_control(&rate, &sp, &w_dot, dt);
        u.component_mul(&self.torque_unit)
    }
}

impl LawProperties for Px4Law {
    const GAIN_NAMES: [&'static str; 2] = ["roll_p", "rollrate_p"];
    const GAIN_UNITS: [&'static str; 2] = ["1/s", "unit torque s/rad"];
    /// PX4's defaults `MC_ROLL_P = 6.5`, `MC_ROLLRATE_P = 0.15`.
    const HAND_GAINS: [f64; 2] = [PX4_ROLL_P, PX4_ROLLRATE_P];
    /// About hover (filters and integrator left out: the integrator's corner
    /// I/P = 1.3 rad/s lies far below the loop's crossover), per axis:
    /// `u = unit (P_r (-P_a theta - w) - D w_dot)` with `w_dot = tau_a / j`
    /// and the axis's own gains (yaw's P over the yaw weight, its rate gains).
    fn hover_feedback(axis: &super::HoverAxis, g: &AttitudeGains, _tau_m: f64) -> Vector3<f64> {
        let law = Px4Law::new(g.k5, g.k6, &nalgebra::Matrix3::identity());
        let b = axis.body.min(2);
        let p_a = if b == 2 && law.yaw_weight > 1e-4 { law.att_p[b] / law.yaw_weight } else { law.att_p[b] };
        let (p_r, d) = (law.rate_p[b], law.rate_d[b]);
        let u = axis.torque_unit;
        Vector3::new(-u * p_r * p_a, -u * p_r, -u * d / axis.j)
    }
}
