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

use nalgebra::{Matrix3, Vector3};

use super::filter::Butterworth2;
use super::{AttitudeGains, LawProperties};
use crate::allocation::Wrench;
use crate::allocation::geometry::MixerMatrix;
use crate::control::{AttitudeController, AttitudeInput};
use crate::quat;

/// [assumption] The cutoff of INDI's filter (Hz): PX4's `IMU_DGYRO_CUTOFF`,
/// the filter a flight stack puts on the same gyro difference.
pub const INDI_CUTOFF_HZ: f64 = 30.0;

/// INDI with its gains, the nominal mixer and inertia, and its filter state.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct IndiLaw {
    /// k_att (1/s^2): angular acceleration per rad of attitude error.
    pub k_att: f64,
    /// k_rate (1/s): angular acceleration per rad/s of rate.
    pub k_rate: f64,
    /// The nominal inertia J (kg m^2, body).
    pub j: Matrix3<f64>,
    /// The nominal mixer (wrench of squared rotor speeds); zero until
    /// [`IndiLaw::with_mixer`], which makes the law command NaN.
    pub mixer: MixerMatrix,
    /// The virtual control `nu` of the last step (rad/s^2, body).
    pub nu: Vector3<f64>,
    mixer_set: bool,
    w_dot_filter: Butterworth2,
    tau_filter: Butterworth2,
    last: Option<(f64, Vector3<f64>)>,
}

impl IndiLaw {
    /// The law with `k_att = k5` (1/s^2), `k_rate = k6` (1/s), nominal inertia
    /// `j` (kg m^2, body) and the default filter; it needs
    /// [`IndiLaw::with_mixer`] before it flies.
    pub fn new(k5: f64, k6: f64, j: &Matrix3<f64>) -> Self {
        Self {
            k_att: k5,
            k_rate: k6,
            j: *j,
            mixer: MixerMatrix::zeros(),
            nu: Vector3::zeros(),
            mixer_set: false,
            w_dot_filter: Butterworth2::at_rest(INDI_CUTOFF_HZ),
            tau_filter: Butterworth2::new(INDI_CUTOFF_HZ),
            last: None,
        }
    }

    /// The nominal mixer that turns the measured rotor speeds into torque.
    pub fn with_mixer(mut self, mixer: &MixerMatrix) -> Self {
        (self.mixer, self.mixer_set) = (*mixer, true);
        self
    }

    /// The filter's cutoff (Hz; 0: no filter), the same for both measurements.
    pub fn cutoff_hz(&self) -> f64 {
        self.w_dot_filter.cutoff_hz
    }

    /// The filter's cutoff (Hz; 0: no filter).
    pub fn with_cutoff(mut self, cutoff_hz: f64) -> Self {
        self.w_dot_filter = Butterworth2::at_rest(cutoff_hz);
        self.tau_filter = Butterworth2::new(cutoff_hz);
        self
    }
}

impl AttitudeController for IndiLaw {
    fn torque(&mut self, input: &AttitudeInput) -> Vector3<f64> {
        if !self.mixer_set {
            return Vector3::repeat(f64::NAN);
        }
        let dt = self.last.map_or(0.0, |(t, _)| input.t - t);
        let raw_dot = match self.last {
            Some((_, w0)) if dt > 0.0 => (input.w - w0) / dt,
            _ => Vector3::zeros(),
        };
        let first = self.last.is_none();
        self.last = Some((input.t, input.w));
        let om = &input.rotor_speeds;
        let produced: Wrench = self.mixer * om.component_mul(om);
        let tau_r = Vector3::new(produced[1], produced[2], produced[3]);
        self.w_dot_filter.set_dt(dt);
        self.tau_filter.set_dt(dt);
        let q_e = quat::product(&quat::conjugate(&input.q_b), &input.q_d);
        let q_e = if q_e[3] < 0.0 { -q_e } else { q_e };
        let eq = 2.0 * quat::vector_part(&q_e);
        self.nu = self.k_att * eq - self.k_rate * input.w;
        if first {
            // No measured angular acceleration yet: invert the model once.
            return self.j * self.nu + input.w.cross(&(self.j * input.w));
        }
        let w_dot_f = self.w_dot_filter.apply(&raw_dot);
        let tau_f = self.tau_filter.apply(&tau_r);
        tau_f + self.j * (self.nu - w_dot_f)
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
