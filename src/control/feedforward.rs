//! The desired attitude's rate and its derivatives (`w_d`, `w_d_dot`,
//! `w_d_ddot`, rad/s, rad/s^2, rad/s^3, in desired-frame axes:
//! `q_d_dot = -1/2 S(q_d) w_d`, eq. 10 for `q_d`), by the analytic time
//! derivative of the position loop (eqs. 19-25) along the flight it commands.
//!
//! `q_d` is a function of the measured position and velocity and of the
//! reference: `q_d = q_a(n(r, v, r_d)) (x) q_psi`. Its time derivatives
//! follow by the chain rule once the derivatives of `r` and `v` are known,
//! and those come from the translational model with the vehicle's measured
//! attitude: `r_ddot = (f / m) b3 - g e3`, `b3 = D(q_b)^T e3` the thrust
//! axis, `b3_dot = D(q_b)^T (w x e3)`, `b3_ddot = D(q_b)^T (w x (w x e3) +
//! w_dot x e3)`, with `f` the thrust the rotors deliver (measured from their
//! speeds), which follows the loop's command `f_c` through the rotors' lag,
//! `f_dot = (f_c - f) / tau_m` (`f = f_c` without lag); nominal mass, no
//! drag, no wind. The derivatives are propagated as Taylor jets
//! ([`crate::control::jet`]) through the same code that computes the
//! command, four passes of the law: pass k makes the acceleration exact to
//! order k - 1, so the fourth gives `n` and `q_d` exact to order 3.
//!
//! The measured attitude matters: a model that let the vehicle accelerate
//! along `n` (ideal attitude tracking) would make `w_d` the rate of a `q_d`
//! other than the one commanded, off by `k4` times the attitude error, a
//! positive feedback that outruns the attitude loop's `k5 / 2` at the
//! paper's gains (k4 = 10 1/s, k5 / 2 = 6 1/s).
//!
//! What this leaves out, stated:
//! - the rotor lag is taken as first order on the thrust (it is first order
//!   on each rotor's speed, and the thrust goes with its square), the model
//!   errors, wind and sensor noise;
//! - `w_dot` enters only `w_d_ddot`; a law that does not know it (every law
//!   but the lag-aware one, which does not use `w_d_ddot` otherwise either)
//!   passes zero;
//! - where a limit acts (thrust clamped, tilt at `phi_max`), the derivative
//!   is that of the limited branch (a clamped thrust has zero derivative, a
//!   tilt at its limit turns only about the vertical); at the switching
//!   instant it is one-sided.

use nalgebra::{Vector3, Vector4};

use super::desired::{BodyMotion, DesiredRates};
use super::jet::{Jet, Real};
use super::position::{PositionController, PositionInput, tilt_quaternion};
use crate::quat;

impl PositionController {
    /// `w_d`, `w_d_dot` and `w_d_ddot` of the `q_d` this controller commands
    /// for `input` (its reference derivatives `v_d`, `a_d`, `j_d` are used)
    /// while the vehicle turns as `body` (module docs). Independent of the
    /// sign later chosen for `q_d`.
    pub fn desired_rates(&self, input: &PositionInput, body: &BodyMotion) -> DesiredRates {
        let (mass, g) = self.mass_and_gravity();
        let (r, v) = (input.r, input.v);
        let r_d: [Jet; 3] = std::array::from_fn(|i| Jet::new(input.r_d[i], [input.v_d[i], input.a_d[i], input.j_d[i]]));
        // The thrust axis b3 and its first two derivatives, inertial.
        let e3 = Vector3::z();
        let dt = quat::dcm(&body.q_b).transpose();
        let w_e3 = body.w.cross(&e3);
        let b3 = [dt * e3, dt * w_e3, dt * (body.w.cross(&w_e3) + body.w_dot.cross(&e3))];
        // The vehicle's acceleration and its first two derivatives; zero until the first pass.
        let mut acc = [[0.0; 3]; 3];
        let mut n = [Jet::cst(0.0); 3];
        for pass in 0..4 {
            let rj: [Jet; 3] = std::array::from_fn(|i| Jet::new(r[i], [v[i], acc[i][0], acc[i][1]]));
            let vj: [Jet; 3] = std::array::from_fn(|i| Jet::new(v[i], acc[i]));
            let (f_c, nn, _, _) = self.law(rj, vj, r_d);
            n = nn;
            if pass < 3 {
                let f = if body.thrust_lag > 0.0 {
                    // f^(k+1) = (f_c^(k) - f^(k)) / tau.
                    let mut d = [body.thrust, 0.0, 0.0, 0.0];
                    for k in 0..3 {
                        d[k + 1] = (f_c.0[k] - d[k]) / body.thrust_lag;
                    }
                    Jet(d)
                } else {
                    f_c
                };
                acc = std::array::from_fn(|i| {
                    let axis = Jet([b3[0][i], b3[1][i], b3[2][i], 0.0]);
                    let a = f * axis * (1.0 / mass) - Jet::cst(if i == 2 { g } else { 0.0 });
                    [a.0[0], a.0[1], a.0[2]]
                });
            }
        }
        let q_a = tilt_quaternion(&n);
        // q_d = q_a (x) q_psi = Q(q_psi) q_a (eq. 3), order by order.
        let qm = quat::q_matrix(self.q_psi());
        let order = |k: usize| qm * Vector4::new(q_a[0].0[k], q_a[1].0[k], q_a[2].0[k], q_a[3].0[k]);
        DesiredRates::of_quaternion(&order(0), &order(1), &order(2), &order(3))
    }
}
