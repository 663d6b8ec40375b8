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
//!
//! The law's arithmetic is generic over the scalar type and lives in
//! [`super::portable`], which the Rust export vendors; this module adds the
//! simulator's interface.

use nalgebra::Vector3;

pub use super::portable::{
    PX4_DGYRO_CUTOFF_HZ, PX4_GYRO_CUTOFF_HZ, PX4_INT_LIM, PX4_RATE_MAX, PX4_ROLL_P, PX4_ROLLRATE_D, PX4_ROLLRATE_I,
    PX4_ROLLRATE_P, PX4_YAW_P, PX4_YAW_WEIGHT, PX4_YAWRATE_I, PX4_YAWRATE_P, Px4Law, torque_unit,
};
use super::{AttitudeGains, LawProperties};
use crate::control::{AttitudeController, AttitudeInput};

impl AttitudeController for Px4Law {
    fn torque(&mut self, input: &AttitudeInput) -> Vector3<f64> {
        self.torque_at(input.t, &input.q_b, &input.w, &input.q_d)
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
