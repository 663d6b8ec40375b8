//! Incremental nonlinear dynamic inversion ([`super::LawKind::Indi`]):
//! Smeur, Chu and de Croon, "Adaptive incremental nonlinear dynamic
//! inversion for attitude control of micro air vehicles" (JGCD 39(3), 2016),
//! its eq. 9 without the adaptation of the control effectiveness (the model
//! is the nominal mixer and inertia, as every law here is given):
//!
//! - the virtual control is an angular acceleration from a PD on the
//!   attitude error, `nu = k_att eq - k_rate w`, with `eq = 2 Im(canonical(
//!   q_b^-1 q_d))` the body-frame rotation vector to the setpoint (small
//!   angles: the error angles);
//! - the increment of torque is found from the angular acceleration
//!   measured now: `tau_c = tau_f + J (nu - w_dot_f)`, where `tau_f` is the
//!   torque of the rotors computed from their measured speeds through the
//!   nominal mixer (ESC telemetry, as the lag-aware law reads it) and
//!   `w_dot_f` the difference of the measured rates; both pass through the
//!   same 2nd-order low-pass filter so that they stay synchronised (Smeur et
//!   al., section III.B).
//!
//! With the exact model, no lag and no filter (cutoff 0), `tau_f` is the
//! torque the rigid body felt over the last step, so `J w_dot_f = tau_f - w
//! x Jw` to first order in the step, `tau_c = J nu + w x Jw` and the vehicle
//! reaches the commanded angular acceleration `nu` (the property suite
//! checks it). With the rotor lag in the loop the measured torque lags the
//! command, and INDI corrects the increment every step from the measurement
//! rather than from a model of the lag: it is the practitioner's answer to
//! what the lag-aware law derives.
//!
//! The gains k5 and k6 of the scenario play the parts of `k_att` (1/s^2)
//! and `k_rate` (1/s).
//!
//! The law's arithmetic is generic over the scalar type and lives in
//! [`super::portable`], which the Rust export vendors; this module adds the
//! simulator's interface.

use nalgebra::Vector3;

pub use super::portable::{INDI_CUTOFF_HZ, IndiLaw};
use super::{AttitudeGains, LawProperties};
use crate::control::{AttitudeController, AttitudeInput};

impl AttitudeController for IndiLaw {
    fn torque(&mut self, input: &AttitudeInput) -> Vector3<f64> {
        self.torque_at(input.t, &input.q_b, &input.w, &input.q_d, &input.rotor_speeds)
    }
}

impl LawProperties for IndiLaw {
    const GAIN_NAMES: [&'static str; 2] = ["k_att", "k_rate"];
    const GAIN_UNITS: [&'static str; 2] = ["1/s^2", "1/s"];
    /// [assumption] The SE(3) law's hand gains, so that the two fly the same
    /// linear loop without lag (17.6 rad/s, damping ratio 1.6).
    const HAND_GAINS: [f64; 2] = [310.0, 57.0];
    /// About hover without the filter: `w_dot = tau_a / j`, so `tau_c =
    /// tau_a + j (nu - tau_a / j) = j nu = j (-k_att theta - k_rate w)` per
    /// axis (the filter's dynamics are left out).
    fn hover_feedback(axis: &super::HoverAxis, g: &AttitudeGains, _tau_m: f64) -> Vector3<f64> {
        Vector3::new(-axis.j * g.k5, -axis.j * g.k6, 0.0)
    }
}
