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

use nalgebra::{Matrix3, Vector3};
use serde::{Deserialize, Serialize};

use crate::allocation::RotorVector;
use crate::generated::{corrected_law, paper_law};
use crate::plant::Vehicle;
use crate::quat::Quat;

/// The built-in attitude laws.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum LawKind {
    /// Eq. 33 verbatim.
    Paper,
    /// The law re-derived in `proofs/` (negative V2_dot for any constant q_d).
    Corrected,
}

impl LawKind {
    /// Every built-in law.
    pub const ALL: [LawKind; 2] = [LawKind::Paper, LawKind::Corrected];

    /// The name used in configs, on the CLI and in reports.
    pub fn name(self) -> &'static str {
        match self {
            LawKind::Paper => "paper",
            LawKind::Corrected => "corrected",
        }
    }
}

impl std::str::FromStr for LawKind {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        LawKind::ALL
            .into_iter()
            .find(|l| l.name() == s)
            .ok_or_else(|| format!("unknown attitude law {s:?}; allowed: paper, corrected"))
    }
}

/// The backstepping gains of section 4.2 (both > 0).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AttitudeGains {
    /// k5: scales the virtual control alpha1.
    pub k5: f64,
    /// k6: damps z2.
    pub k6: f64,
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
}

impl AttitudeParams {
    /// The gains alone.
    pub fn gains(&self) -> AttitudeGains {
        AttitudeGains { k5: self.k5, k6: self.k6 }
    }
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
}

impl AttitudeDesign for LawKind {
    type Controller = AttitudeLaw;

    fn name(&self) -> String {
        LawKind::name(*self).to_string()
    }

    fn controller(&self, gains: &AttitudeGains, vehicle: &Vehicle) -> AttitudeLaw {
        AttitudeLaw::new(*self, gains.k5, gains.k6, &vehicle.inertia)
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
    pub fn new(kind: LawKind, k5: f64, k6: f64, j: &Matrix3<f64>) -> Self {
        Self { kind, k5, k6, j: inertia_entries(j) }
    }

    /// Control torque tau_b (body, N m): eq. 33 or the corrected law.
    #[inline]
    pub fn tau_b(&self, q_b: &Quat, w: &Vector3<f64>, q_d: &Quat) -> Vector3<f64> {
        let (qb, wb, qd) = (arr4(q_b), arr3(w), arr4(q_d));
        let t = match self.kind {
            LawKind::Paper => paper_law::tau_b(&qb, &qd, &wb, &self.j, self.k5, self.k6),
            LawKind::Corrected => corrected_law::tau_b(&qb, &qd, &wb, &self.j, self.k5, self.k6),
        };
        Vector3::new(t[0], t[1], t[2])
    }

    /// The virtual control alpha1 (rad/s, body).
    #[inline]
    pub fn alpha1(&self, q_b: &Quat, q_d: &Quat) -> Vector3<f64> {
        let (qb, qd) = (arr4(q_b), arr4(q_d));
        let a = match self.kind {
            LawKind::Paper => paper_law::alpha1(&qb, &qd, self.k5),
            LawKind::Corrected => corrected_law::alpha1(&qb, &qd, self.k5),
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
