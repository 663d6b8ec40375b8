//! The attitude-control interface: what a law sees at each control step
//! ([`AttitudeInput`]), what it commands ([`AttitudeCommand`]), the trait a
//! law implements ([`AttitudeController`]) and how a study makes one
//! ([`AttitudeDesign`]). The built-in laws live in [`crate::control::laws`],
//! one type per law.
//!
//! Frames and units: `q_b` maps body to reference (scalar last), `w` is the
//! body rate (rad/s, body frame), torques are N m in the body frame.

use nalgebra::Vector3;

use super::desired::DesiredRates;
use super::laws::{AttitudeGains, LawKind};
use crate::allocation::RotorVector;
use crate::plant::Vehicle;
use crate::quat::Quat;

/// Attitude controller parameters (section 4.2): which built-in law and its gains.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AttitudeParams {
    /// Which law.
    pub law: LawKind,
    /// k5 > 0.
    pub k5: f64,
    /// k6 > 0.
    pub k6: f64,
    /// k7 > 0 (1/s; lag-aware law).
    pub k7: f64,
    /// gamma > 0 (lag-aware law).
    pub gamma: f64,
    /// The peer laws' two gains each (they play the parts of k5 and k6).
    pub peers: PeerGains,
    /// Whether the law is given the rate of `q_d` and its derivatives
    /// ([`AttitudeInput::rates`]) and flies with its feed-forward terms
    /// (only the laws with [`crate::control::LawProperties::FEED_FORWARD`]).
    pub feed_forward: bool,
}

/// The two gains of each peer law, in its own units, that play the parts of
/// k5 and k6 for it (the gain-region sweep and the tuner vary them).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PeerGains {
    /// SE(3): `[k_R (1/s^2), k_w (1/s)]`.
    pub se3: [f64; 2],
    /// PX4: `[MC_ROLL_P (1/s), MC_ROLLRATE_P (normalised torque per rad/s)]`.
    pub px4: [f64; 2],
    /// INDI: `[k_att (1/s^2), k_rate (1/s)]`.
    pub indi: [f64; 2],
}

impl Default for PeerGains {
    /// Each law's hand gains ([`LawKind::hand_gains`]).
    fn default() -> Self {
        Self { se3: LawKind::Se3.hand_gains(), px4: LawKind::Px4.hand_gains(), indi: LawKind::Indi.hand_gains() }
    }
}

impl AttitudeParams {
    /// The gains of the scenario's own law ([`AttitudeParams::gains_for`]).
    pub fn gains(&self) -> AttitudeGains {
        self.gains_for(Some(self.law))
    }

    /// The gains `law` flies with: a peer law's own two in the places of k5
    /// and k6, every other law (and a user's design, `None`) k5 and k6;
    /// k7 and gamma for all.
    pub fn gains_for(&self, law: Option<LawKind>) -> AttitudeGains {
        let [k5, k6] = self.primary(law);
        AttitudeGains { k5, k6, k7: self.k7, gamma: self.gamma }
    }

    /// The two gains that play the parts of k5 and k6 for `law` ([`AttitudeParams::gains_for`]).
    pub fn primary(&self, law: Option<LawKind>) -> [f64; 2] {
        match law {
            Some(LawKind::Se3) => self.peers.se3,
            Some(LawKind::Px4) => self.peers.px4,
            Some(LawKind::Indi) => self.peers.indi,
            _ => [self.k5, self.k6],
        }
    }
}

/// What an attitude law commands for one step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum AttitudeCommand {
    /// A body torque (N m), which the allocator turns into rotor speeds with the thrust.
    Torque(Vector3<f64>),
    /// A torque rate through the rotor lag (the lag-aware law), with the
    /// thrust it should reach: the simulator commands the thrust rate
    /// `(thrust - f_r) / tau_eff` and allocates the wrench rate
    /// ([`crate::allocation::rate`]).
    WrenchRate {
        /// The thrust to reach (N): the position loop's.
        thrust: f64,
        /// `tau_dot` (N m/s, body).
        torque_rate: Vector3<f64>,
        /// The motor time constant the law assumes (s, > 0).
        tau_m: f64,
        /// The torque the law's virtual control asks for (N m; recorded in traces).
        torque: Vector3<f64>,
    },
}

/// What an attitude controller sees at one control step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AttitudeInput {
    /// Time since the start of the run (s).
    pub t: f64,
    /// Measured attitude q_b (body -> reference, scalar last).
    pub q_b: Quat,
    /// Measured body rate w (body frame, rad/s).
    pub w: Vector3<f64>,
    /// Desired attitude q_d, its sign chosen so that `q_d . q_b >= 0`.
    pub q_d: Quat,
    /// Total thrust the position loop commands this step (N).
    pub thrust: f64,
    /// Rotor speeds at the start of the step (rad/s; ESC telemetry,
    /// exact); entries past the rotor count are zero.
    pub rotor_speeds: RotorVector,
    /// The rate of `q_d` and its derivatives, desired-frame axes
    /// (`q_d_dot = -1/2 S(q_d) w_d`), for the laws with feed-forward; `None`
    /// when the run has none (a law then flies as for a constant `q_d`).
    pub rates: Option<DesiredRates>,
}

/// An attitude law: the measured state and the desired attitude in, the body
/// torque `tau_b` (N m, body frame) out. The built-in laws ([`AttitudeLaw`])
/// implement it; a user's own law is one implementation of this trait and
/// flies in the simulator and every study (see [`AttitudeDesign`]).
pub trait AttitudeController {
    /// The body torque tau_b (N m, body frame) for one control step.
    fn torque(&mut self, input: &AttitudeInput) -> Vector3<f64>;

    /// What the law commands for one step: its torque (the default), or a
    /// wrench rate through the rotor lag (the lag-aware law overrides this).
    #[inline]
    fn command(&mut self, input: &AttitudeInput) -> AttitudeCommand {
        AttitudeCommand::Torque(self.torque(input))
    }

    /// The law's Lyapunov function at `(q_b, w)` for the desired `q_d`, if it
    /// has one (recorded in traces as `v2`; NaN when it has none).
    fn lyapunov(&self, _q_b: &Quat, _w: &Vector3<f64>, _q_d: &Quat) -> f64 {
        f64::NAN
    }
}

/// How a study makes a controller: from the vehicle it will fly and a pair of
/// gains (the gain-region sweep varies them; every other study passes the
/// scenario's `k5`, `k6`). A user's design reads the gains as it sees fit.
pub trait AttitudeDesign: Sync {
    /// The controller it makes.
    type Controller: AttitudeController;

    /// Its name in reports and file names (ASCII, no spaces).
    fn name(&self) -> String;

    /// A controller for `vehicle` (nominal values) with `gains`.
    fn controller(&self, gains: &AttitudeGains, vehicle: &Vehicle) -> Self::Controller;

    /// The built-in law whose hover linearisation the gain-region report
    /// shows beside this design's cells ([`crate::study::linear`]): by
    /// default the corrected law's (a PD about hover, as the paper's is too).
    fn linearisation(&self) -> LawKind {
        LawKind::Corrected
    }

    /// The built-in law it is, if it is one (only [`LawKind`] says so): a
    /// user's design is recorded by its name ([`crate::control::LawName`]).
    fn builtin(&self) -> Option<LawKind> {
        None
    }
}
