//! The lag-aware law ([`super::LawKind::LagAware`]): the corrected law's
//! torque `tau_des` is the virtual control of a third backstepping step
//! through the rotor lag (eq. 16). With the rotor speeds measured, the
//! rotors' torque `tau_r = M Omega^2` is a state; `z3 = tau_r - tau_des`,
//! `V3 = V2 + gamma/2 |z3|^2`, and the law commands the torque rate
//! `nu = tau_des_dot - z2 / gamma - k7 z3` (with `w_dot = J^-1 (tau_r - w x Jw)`)
//! and the thrust rate `(f_des - f_r) / tau_eff`, which gives
//! `V3_dot = -k5/2 |eps|^2 - k6 |z2|^2 - gamma k7 |z3|^2` while the command
//! is attainable (reports/derivation.md, L1-L4). The simulator allocates that
//! wrench rate ([`crate::allocation::rate`]). For a moving `q_d` (the input's
//! rates given) `tau_des` is the corrected law with feed-forward and
//! `tau_des_dot` gains the terms of derivation T8, which need `w_d_ddot`
//! too; V3_dot keeps its form (T9). `tau_des_dot` is emitted by
//! `proofs` into [`crate::control::laws::generated::lag_aware_law`].

use nalgebra::{Matrix3, Vector3};

use super::{AttitudeGains, BackstepLaw, CorrectedLaw, DEFAULT_GAMMA, DEFAULT_K7, LawProperties, arr3, arr4};
use crate::allocation::geometry::MixerMatrix;
use crate::allocation::{RotorVector, Wrench};
use crate::control::laws::generated::{corrected_law, lag_aware_law};
use crate::control::{AttitudeCommand, AttitudeController, AttitudeInput};
use crate::quat::Quat;

/// The corrected law with its third step: k7, gamma, the nominal mixer and
/// the motor time constant it assumes.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LagAwareLaw {
    /// The corrected law whose torque is the virtual control `tau_des`.
    pub corrected: CorrectedLaw,
    /// k7 (1/s): decay of z3.
    pub k7: f64,
    /// gamma (1/(N m)^2): weight of z3 in V3.
    pub gamma: f64,
    /// The motor time constant it assumes (s); 0 flies the corrected law.
    pub tau_m: f64,
    /// The nominal mixer (wrench of squared rotor speeds).
    pub mixer: MixerMatrix,
    j_matrix: Matrix3<f64>,
    j_inv: Matrix3<f64>,
}

impl LagAwareLaw {
    /// The law with gains `k5`, `k6`, nominal inertia `j` (kg m^2, body), the
    /// default k7 and gamma and no rotors (tau_m = 0: it flies the corrected
    /// law until [`LagAwareLaw::with_rotors`]).
    pub fn new(k5: f64, k6: f64, j: &Matrix3<f64>) -> Self {
        Self {
            corrected: CorrectedLaw::new(k5, k6, j),
            k7: DEFAULT_K7,
            gamma: DEFAULT_GAMMA,
            tau_m: 0.0,
            mixer: MixerMatrix::zeros(),
            j_matrix: *j,
            // A J that is not symmetric positive definite has no meaning for
            // the law (scenarios refuse one before any law is made); its
            // inverse is NaN, so that the law commands NaN, which the
            // simulator reports, rather than a zero w_dot that would fly on.
            // (try_inverse, not the Cholesky factor's inverse: the same bits as before.)
            j_inv: j.cholesky().and_then(|_| j.try_inverse()).unwrap_or_else(|| Matrix3::repeat(f64::NAN)),
        }
    }

    /// The third step: gains k7, gamma, the nominal mixer and the motor time
    /// constant it assumes (s).
    pub fn with_rotors(mut self, k7: f64, gamma: f64, mixer: &MixerMatrix, tau_m: f64) -> Self {
        (self.k7, self.gamma, self.mixer, self.tau_m) = (k7, gamma, *mixer, tau_m);
        self
    }

    /// The command: the torque rate `nu = tau_des_dot - z2 / gamma - k7 z3`
    /// (step L3) and the position loop's thrust, which the simulator
    /// reaches at the rotors' own rate as when a thrust is allocated
    /// directly (the position loop is not part of the attitude proof).
    #[inline]
    pub fn lag_aware(&self, input: &AttitudeInput) -> AttitudeCommand {
        let c = &self.corrected;
        let (qb, wb, qd) = (arr4(&input.q_b), arr3(&input.w), arr4(&input.q_d));
        let om = &input.rotor_speeds;
        let produced: Wrench = self.mixer * om.component_mul(om);
        let tau_r = Vector3::new(produced[1], produced[2], produced[3]);
        // w_dot from the measured rotor speeds: J w_dot = tau_r - w x Jw (nominal J, no disturbance).
        let wd = self.j_inv * (tau_r - input.w.cross(&(self.j_matrix * input.w)));
        let t = corrected_law::tau_b(&qb, &qd, &wb, &c.j, c.k5, c.k6);
        let mut tau_des = Vector3::new(t[0], t[1], t[2]);
        let a = corrected_law::alpha1(&qb, &qd, c.k5);
        let mut alpha1 = Vector3::new(a[0], a[1], a[2]);
        let d = lag_aware_law::tau_b_dot(&qb, &qd, &wb, &arr3(&wd), &c.j, c.k5, c.k6);
        let mut tau_des_dot = Vector3::new(d[0], d[1], d[2]);
        // Without rates nothing is added: the constant-q_d law bit for bit.
        if let Some(r) = &input.rates {
            // Derivation T6-T9: tau_des, alpha1 and tau_des_dot for a moving q_d.
            tau_des += c.feed_forward_torque(input, r);
            alpha1 += super::desired_rate(&input.q_b, &input.q_d, &r.w_d);
            let e = lag_aware_law::tau_b_dot_ff(
                &qb,
                &qd,
                &wb,
                &arr3(&wd),
                &arr3(&r.w_d),
                &arr3(&r.w_d_dot),
                &arr3(&r.w_d_ddot),
                &c.j,
                c.k5,
                c.k6,
            );
            tau_des_dot += Vector3::new(e[0], e[1], e[2]);
        }
        let z2 = input.w - alpha1;
        let z3 = tau_r - tau_des;
        let nu = tau_des_dot - z2 / self.gamma - z3 * self.k7;
        AttitudeCommand::WrenchRate { thrust: input.thrust, torque_rate: nu, tau_m: self.tau_m, torque: tau_des }
    }

    /// V3 = V2 + gamma/2 |tau_r - tau_des|^2 at rotor speeds `rotor_speeds` (rad/s).
    pub fn v3(&self, q_b: &Quat, w: &Vector3<f64>, q_d: &Quat, rotor_speeds: &RotorVector) -> f64 {
        let produced: Wrench = self.mixer * rotor_speeds.component_mul(rotor_speeds);
        let z3 = Vector3::new(produced[1], produced[2], produced[3]) - self.tau_b(q_b, w, q_d);
        self.v2(q_b, w, q_d) + 0.5 * self.gamma * z3.norm_squared()
    }
}

impl LawProperties for LagAwareLaw {
    const EXTRA_GAINS: &'static [&'static str] = &["k7", "gamma"];
    const COMMANDS_RATES: bool = true;
    const BACKSTEPPING: bool = true;
    const FEED_FORWARD: bool = true;

    fn as_backstep(&self) -> Option<&dyn BackstepLaw> {
        Some(self)
    }

    /// With motor lag `tau_m > 0` the law commands the torque rate
    /// `nu = tau_des_dot - z2 / gamma - k7 z3` through the lag, i.e. the
    /// torque target `u = tau_a + tau_m nu`; linearised (`tau_des = -K_p
    /// theta - K_d w`, `z2 = w + k5 theta / 2`, `z3 = tau_a - tau_des`,
    /// `w_dot = tau_a / j`) that is `F = [tau_m a_theta, tau_m a_w, 1 + tau_m
    /// a_tau]` with `a_theta = -k5 / (2 gamma) - k7 K_p`, `a_w = -K_p - 1 /
    /// gamma - k7 K_d`, `a_tau = -K_d / j - k7`. Without lag it flies the
    /// corrected law.
    fn hover_feedback(axis: &super::HoverAxis, g: &AttitudeGains, tau_m: f64) -> Vector3<f64> {
        let j = axis.j;
        if tau_m <= 0.0 {
            return super::backstep_hover_feedback(j, g);
        }
        let kp = 0.5 * (0.5 + g.k5 * g.k6);
        let kd = g.k6 + 0.5 * g.k5 * j;
        let a_theta = -g.k5 / (2.0 * g.gamma) - g.k7 * kp;
        let a_w = -kp - 1.0 / g.gamma - g.k7 * kd;
        let a_tau = -kd / j - g.k7;
        Vector3::new(tau_m * a_theta, tau_m * a_w, 1.0 + tau_m * a_tau)
    }
}

impl BackstepLaw for LagAwareLaw {
    /// The virtual control `tau_des`: the corrected law's torque.
    #[inline]
    fn tau_b(&self, q_b: &Quat, w: &Vector3<f64>, q_d: &Quat) -> Vector3<f64> {
        self.corrected.tau_b(q_b, w, q_d)
    }

    #[inline]
    fn alpha1(&self, q_b: &Quat, q_d: &Quat) -> Vector3<f64> {
        self.corrected.alpha1(q_b, q_d)
    }

    #[inline]
    fn inertia(&self) -> &[f64; 6] {
        &self.corrected.j
    }
}

impl AttitudeController for LagAwareLaw {
    /// The corrected law's torque, with its feed-forward terms for a moving `q_d`.
    #[inline]
    fn torque(&mut self, input: &AttitudeInput) -> Vector3<f64> {
        self.corrected.torque(input)
    }

    #[inline]
    fn command(&mut self, input: &AttitudeInput) -> AttitudeCommand {
        if self.tau_m > 0.0 { self.lag_aware(input) } else { AttitudeCommand::Torque(self.corrected.torque(input)) }
    }

    #[inline]
    fn lyapunov(&self, q_b: &Quat, w: &Vector3<f64>, q_d: &Quat) -> f64 {
        self.v2(q_b, w, q_d)
    }
}
