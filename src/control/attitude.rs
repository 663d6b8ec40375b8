//! Attitude laws of section 4.2: the paper's eq. 33 verbatim ([`LawKind::Paper`])
//! and the corrected backstepping law derived and proved in `proofs/`
//! ([`LawKind::Corrected`]). Both evaluate code emitted by `proofs` into
//! [`crate::generated`]; this module only adapts types.
//!
//! Inputs: `q_b` measured attitude, `w` measured body rate (rad/s), `q_d`
//! desired attitude with its sign already chosen
//! ([`crate::control::position::choose_sign`]), `J` the nominal inertia
//! (kg m^2). Output: body torque `tau_b` (N m).
//!
//! * Paper law (eq. 33): `alpha1 = k5 P(q_b)^T Q(conj q_d)^T z1`,
//!   `tau_b = w x Jw + [(0.5 + k5 k6) P^T Q^T + k5 J P_dot^T Q^T] z1
//!   - [k6 I + 0.5 k5 J P^T Q^T Q P] w`, with `P_dot = P(q_b_dot)`.
//! * Corrected law: with `eps = S(q_b)^T q_d` (the body-frame attitude error),
//!   `alpha1 = -k5 eps`, `tau_b = w x Jw - (0.5 + k5 k6) eps - k6 w - k5 J eps_dot`,
//!   `eps_dot = S(q_b_dot)^T q_d`. It gives `V2_dot = -k5/2 |eps|^2 - k6 |z2|^2`
//!   for any constant `q_d` (proved in `reports/derivation.md`).
//! * Lag-aware law ([`LawKind::LagAware`]): the corrected law's torque
//!   `tau_des` is the virtual control of a third backstepping step through
//!   the rotor lag (eq. 16). With the rotor speeds measured, the rotors'
//!   torque `tau_r = M Omega^2` is a state; `z3 = tau_r - tau_des`,
//!   `V3 = V2 + gamma/2 |z3|^2`, and the law commands the torque rate
//!   `nu = tau_des_dot - z2 / gamma - k7 z3` (with `w_dot = J^-1 (tau_r - w x Jw)`)
//!   and the thrust rate `(f_des - f_r) / tau_eff`, which gives
//!   `V3_dot = -k5/2 |eps|^2 - k6 |z2|^2 - gamma k7 |z3|^2` while the
//!   command is attainable (reports/derivation.md, L1-L4). The simulator
//!   allocates that wrench rate ([`crate::allocation::rate`]).

use nalgebra::{Matrix3, Vector3};
use serde::{Deserialize, Serialize};

use crate::allocation::geometry::MixerMatrix;
use crate::allocation::{RotorVector, Wrench};
use crate::generated::{corrected_law, lag_aware_law, paper_law};
use crate::plant::Vehicle;
use crate::quat::Quat;

/// The built-in attitude laws.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[cfg_attr(feature = "cli", derive(clap::ValueEnum))]
#[serde(rename_all = "lowercase")]
pub enum LawKind {
    /// Eq. 33 verbatim.
    Paper,
    /// The law re-derived in `proofs/` (negative V2_dot for any constant q_d).
    Corrected,
    /// The corrected law with a third backstepping step through the rotor
    /// lag (negative V3_dot while the rotor command is attainable).
    #[serde(rename = "lag-aware")]
    LagAware,
}

/// The lag-aware law's default k7 (1/s): z3 decays at 1/(10 ms) while the
/// command is attainable. Chosen on two measures, with the simulator's
/// sampled-data conversion: the gain-region sweep (all-converged cells at
/// tau_m = 10 / 20 / 50 / 100 ms; the corrected law has 288 / 166 / 10 / 0)
/// and the share of 500 random points of specs/paper.toml's space that break
/// its requirements (the corrected law: 0.3 %):
/// k7 = 25: 474 / 395 / 109 / 1 and 59.6 %; 50: 376 / 288 / 101 / 0 and
/// 17.4 %; 100: 369 / 289 / 107 / 5 and 8.2 %. A small k7 tracks tau_des
/// slowly, and the mission's corners (where q_d moves, which the proof does
/// not cover) ring; 100 keeps the sweep's goal (10x the corrected law at 50 ms,
/// no fewer cells at 0-20 ms) and breaks the requirements least.
pub const DEFAULT_K7: f64 = 100.0;
/// The lag-aware law's default gamma (1/(N m)^2).
pub const DEFAULT_GAMMA: f64 = 1.0;

impl LawKind {
    /// Every built-in law.
    pub const ALL: [LawKind; 3] = [LawKind::Paper, LawKind::Corrected, LawKind::LagAware];

    /// The name used in configs, on the CLI and in reports.
    pub fn name(self) -> &'static str {
        match self {
            LawKind::Paper => "paper",
            LawKind::Corrected => "corrected",
            LawKind::LagAware => "lag-aware",
        }
    }
}

impl std::str::FromStr for LawKind {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        LawKind::ALL
            .into_iter()
            .find(|l| l.name() == s)
            .ok_or_else(|| format!("unknown attitude law {s:?}; allowed: paper, corrected, lag-aware"))
    }
}

/// The backstepping gains of section 4.2 (both > 0), and the lag-aware law's third step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AttitudeGains {
    /// k5: scales the virtual control alpha1.
    pub k5: f64,
    /// k6: damps z2.
    pub k6: f64,
    /// k7 (1/s): decay of z3 (lag-aware law only).
    pub k7: f64,
    /// gamma (1/(N m)^2): weight of z3 in V3 (lag-aware law only).
    pub gamma: f64,
}

impl AttitudeGains {
    /// k5, k6 with the lag-aware law's defaults for k7 and gamma.
    pub fn new(k5: f64, k6: f64) -> Self {
        Self { k5, k6, k7: DEFAULT_K7, gamma: DEFAULT_GAMMA }
    }
}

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
}

impl AttitudeParams {
    /// The gains alone.
    pub fn gains(&self) -> AttitudeGains {
        AttitudeGains { k5: self.k5, k6: self.k6, k7: self.k7, gamma: self.gamma }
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
}

impl AttitudeDesign for LawKind {
    type Controller = AttitudeLaw;

    fn name(&self) -> String {
        LawKind::name(*self).to_string()
    }

    fn linearisation(&self) -> LawKind {
        *self
    }

    fn controller(&self, gains: &AttitudeGains, vehicle: &Vehicle) -> AttitudeLaw {
        let law = AttitudeLaw::new(*self, gains.k5, gains.k6, &vehicle.inertia);
        match self {
            LawKind::LagAware => law.with_rotors(gains.k7, gains.gamma, vehicle.geometry.mixer(), vehicle.tau_m),
            _ => law,
        }
    }
}

/// Gains and nominal inertia of an attitude law.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AttitudeLaw {
    /// Which law.
    pub kind: LawKind,
    /// k5 > 0 (scales alpha1).
    pub k5: f64,
    /// k6 > 0 (damps z2).
    pub k6: f64,
    /// Nominal inertia tensor entries `[Jxx, Jyy, Jzz, Jxy, Jxz, Jyz]` (kg m^2).
    pub j: [f64; 6],
    /// Lag-aware law: k7 (1/s).
    pub k7: f64,
    /// Lag-aware law: gamma.
    pub gamma: f64,
    /// Lag-aware law: the motor time constant it assumes (s); 0 flies the corrected law.
    pub tau_m: f64,
    /// Lag-aware law: the nominal mixer (wrench of squared rotor speeds).
    pub mixer: MixerMatrix,
    j_matrix: Matrix3<f64>,
    j_inv: Matrix3<f64>,
}

/// The six independent entries of a symmetric inertia matrix, `[xx, yy, zz, xy, xz, yz]`.
pub fn inertia_entries(j: &Matrix3<f64>) -> [f64; 6] {
    [j[(0, 0)], j[(1, 1)], j[(2, 2)], j[(0, 1)], j[(0, 2)], j[(1, 2)]]
}

#[inline]
fn arr4(q: &Quat) -> [f64; 4] {
    [q[0], q[1], q[2], q[3]]
}

#[inline]
fn arr3(w: &Vector3<f64>) -> [f64; 3] {
    [w[0], w[1], w[2]]
}

impl AttitudeLaw {
    /// A law with the nominal inertia `j`.
    /// The lag-aware law needs [`AttitudeLaw::with_rotors`] too; without
    /// it (tau_m = 0) it flies the corrected law.
    pub fn new(kind: LawKind, k5: f64, k6: f64, j: &Matrix3<f64>) -> Self {
        Self {
            kind,
            k5,
            k6,
            j: inertia_entries(j),
            k7: DEFAULT_K7,
            gamma: DEFAULT_GAMMA,
            tau_m: 0.0,
            mixer: MixerMatrix::zeros(),
            j_matrix: *j,
            // A J that is not symmetric positive definite has no meaning for
            // the law (scenarios refuse one before any law is made); its
            // inverse is NaN, so that a law built on it commands NaN, which
            // the simulator reports, rather than a zero w_dot that would fly on.
            // (try_inverse, not the Cholesky factor's inverse: the same bits as before.)
            j_inv: j.cholesky().and_then(|_| j.try_inverse()).unwrap_or_else(|| Matrix3::repeat(f64::NAN)),
        }
    }

    /// The lag-aware law's third step: gains k7, gamma, the nominal mixer
    /// and the motor time constant it assumes (s).
    pub fn with_rotors(mut self, k7: f64, gamma: f64, mixer: &MixerMatrix, tau_m: f64) -> Self {
        (self.k7, self.gamma, self.mixer, self.tau_m) = (k7, gamma, *mixer, tau_m);
        self
    }

    /// The lag-aware law's command: the torque rate `nu = tau_des_dot -
    /// z2 / gamma - k7 z3` (step L3) and the position loop's thrust, which
    /// the simulator reaches at the rotors' own rate as when a thrust is
    /// allocated directly (the position loop is not part of the attitude proof).
    #[inline]
    pub fn lag_aware(&self, input: &AttitudeInput) -> AttitudeCommand {
        let (qb, wb, qd) = (arr4(&input.q_b), arr3(&input.w), arr4(&input.q_d));
        let om = &input.rotor_speeds;
        let produced: Wrench = self.mixer * om.component_mul(om);
        let tau_r = Vector3::new(produced[1], produced[2], produced[3]);
        // w_dot from the measured rotor speeds: J w_dot = tau_r - w x Jw (nominal J, no disturbance).
        let wd = self.j_inv * (tau_r - input.w.cross(&(self.j_matrix * input.w)));
        let t = corrected_law::tau_b(&qb, &qd, &wb, &self.j, self.k5, self.k6);
        let tau_des = Vector3::new(t[0], t[1], t[2]);
        let a = corrected_law::alpha1(&qb, &qd, self.k5);
        let z2 = input.w - Vector3::new(a[0], a[1], a[2]);
        let z3 = tau_r - tau_des;
        let d = lag_aware_law::tau_b_dot(&qb, &qd, &wb, &arr3(&wd), &self.j, self.k5, self.k6);
        let nu = Vector3::new(d[0], d[1], d[2]) - z2 / self.gamma - z3 * self.k7;
        AttitudeCommand::WrenchRate { thrust: input.thrust, torque_rate: nu, tau_m: self.tau_m, torque: tau_des }
    }

    /// The lag-aware law's V3 = V2 + gamma/2 |tau_r - tau_des|^2 at rotor speeds `rotor_speeds`.
    pub fn v3(&self, q_b: &Quat, w: &Vector3<f64>, q_d: &Quat, rotor_speeds: &RotorVector) -> f64 {
        let produced: Wrench = self.mixer * rotor_speeds.component_mul(rotor_speeds);
        let z3 = Vector3::new(produced[1], produced[2], produced[3]) - self.tau_b(q_b, w, q_d);
        self.v2(q_b, w, q_d) + 0.5 * self.gamma * z3.norm_squared()
    }

    /// Control torque tau_b (body, N m): eq. 33 or the corrected law.
    #[inline]
    pub fn tau_b(&self, q_b: &Quat, w: &Vector3<f64>, q_d: &Quat) -> Vector3<f64> {
        let (qb, wb, qd) = (arr4(q_b), arr3(w), arr4(q_d));
        let t = match self.kind {
            LawKind::Paper => paper_law::tau_b(&qb, &qd, &wb, &self.j, self.k5, self.k6),
            LawKind::Corrected | LawKind::LagAware => corrected_law::tau_b(&qb, &qd, &wb, &self.j, self.k5, self.k6),
        };
        Vector3::new(t[0], t[1], t[2])
    }

    /// The virtual control alpha1 (rad/s, body).
    #[inline]
    pub fn alpha1(&self, q_b: &Quat, q_d: &Quat) -> Vector3<f64> {
        let (qb, qd) = (arr4(q_b), arr4(q_d));
        let a = match self.kind {
            LawKind::Paper => paper_law::alpha1(&qb, &qd, self.k5),
            LawKind::Corrected | LawKind::LagAware => corrected_law::alpha1(&qb, &qd, self.k5),
        };
        Vector3::new(a[0], a[1], a[2])
    }

    /// The Lyapunov function V2 = 1/2 |z1|^2 + 1/2 z2^T J z2 (eq. 31), with
    /// this law's alpha1 in `z2 = w - alpha1`.
    #[inline]
    pub fn v2(&self, q_b: &Quat, w: &Vector3<f64>, q_d: &Quat) -> f64 {
        crate::control::lyapunov::v2(q_b, w, q_d, &self.alpha1(q_b, q_d), &self.j)
    }
}

impl AttitudeController for AttitudeLaw {
    #[inline]
    fn torque(&mut self, input: &AttitudeInput) -> Vector3<f64> {
        self.tau_b(&input.q_b, &input.w, &input.q_d)
    }

    #[inline]
    fn command(&mut self, input: &AttitudeInput) -> AttitudeCommand {
        if self.kind == LawKind::LagAware && self.tau_m > 0.0 {
            self.lag_aware(input)
        } else {
            AttitudeCommand::Torque(self.tau_b(&input.q_b, &input.w, &input.q_d))
        }
    }

    #[inline]
    fn lyapunov(&self, q_b: &Quat, w: &Vector3<f64>, q_d: &Quat) -> f64 {
        self.v2(q_b, w, q_d)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::quat;

    /// At the equilibrium (q_b = q_d, w = 0) both laws command zero torque,
    /// for either sign of q_d and any desired attitude.
    #[test]
    fn zero_torque_at_equilibrium() {
        let j = Matrix3::new(0.0226, 0.0, 0.0, 0.0, 0.0222, 0.0, 0.0, 0.0, 0.0376);
        for kind in [LawKind::Paper, LawKind::Corrected] {
            let law = AttitudeLaw::new(kind, 12.0, 4.0, &j);
            for q_d in [quat::identity(), quat::from_axis_angle(&Vector3::new(0.2, -0.4, 1.0), 0.7)] {
                for sign in [1.0, -1.0] {
                    let t = law.tau_b(&(q_d * sign), &Vector3::zeros(), &(q_d * sign));
                    // z1 = 0 up to rounding of a unit-quaternion product (~1e-16),
                    // scaled by gains up to k5 k6 = 48: 1e-13 is the rounding bound.
                    assert!(t.norm() < 1e-13, "{kind:?}: {t}");
                    assert!(law.v2(&(q_d * sign), &Vector3::zeros(), &(q_d * sign)).abs() < 1e-15);
                }
            }
        }
    }
}
