//! The certified level of the lag-aware law (reports/derivation.md, L1-L4):
//! the region where its rotor-speed commands stay inside the rotor limits.
//!
//! **Theorem.** With `q_d` constant (the reference attitude), `e4 >= 0`, the
//! rotor speeds measured, the nominal model exact (mixer, J, tau_m), no noise
//! and the law in continuous time, commanding the torque rate
//! `nu = tau_des_dot - z2 / gamma - k7 z3` (step L3) through rotor targets
//! `Omega_t = Omega + tau_m y / (2 Omega)` with `M y = [0; nu]` (step L4)
//! gives `V3_dot = -k5/2 |eps|^2 - k6 |z2|^2 - gamma k7 |z3|^2` wherever every
//! target lies inside `[Omega_min, Omega_max]`. The rotor speeds never leave
//! their limits, so if every state of `{V3 < c}` with speeds inside the
//! limits commands targets inside them, that set is forward invariant and
//! every trajectory starting in it converges. `c*_lag` is a certified lower
//! bound of the largest such `c`. As for c*_free, the allocator is taken to
//! deliver `y = M^-1 [0; nu]` where it lies in the box: the exact solver's
//! regulariser (1e-9) moves its unconstrained solution by about 1e-9 of it,
//! which the certificate does not bound.
//!
//! **State.** `x = (e, w, z3)`: `e` and `w` as for V2 ([`super`]), `z3 =
//! tau_r - tau_des` the torque the rotors give minus the corrected law's
//! (N m), so the squared speeds are `u = M^-1 [f; tau_des + z3]` at the
//! thrust `f` (the thrust channel tracks `f` and stays there: its rate is
//! zero). `V3 = V2 + gamma/2 |z3|^2`.
//!
//! **Attainable.** Per rotor: `u_i` inside the squared limits, `Omega_i =
//! sqrt(u_i)` above the allocator's speed floor, and the rate
//! `y = M^-1 [0; nu]` inside the box that keeps the target inside the
//! limits: `2 (Omega_i Omega_min - u_i) <= tau_m y_i <= 2 (Omega_i Omega_max - u_i)`.
//! `w_dot = J^-1 (tau_r - w x Jw)` enters `tau_des_dot` (step L2); `J^-1` is
//! enclosed by Cramer's rule.
//!
//! **Method.** The branch and bound of [`super::bnb`] over 9-dimensional
//! boxes in `(e, z, z3)`, `z = w + k5 e`; a leaf is outside (no state with
//! `|e| <= 1` and speeds inside the limits), attainable, or at `V3 >= level`.

use crate::units::Readable as R;
use serde::{Deserialize, Serialize};

mod certificate;
pub mod reach;
mod saturated;
mod search;

pub use certificate::{LagCertificate, LagChecked, check_lag};
pub use saturated::{
    DEFAULT_BETA, LAG_SAT_KIND, LagSatBox, LagSatCertificate, LagSatChecked, LagSatLevel, LagSatPrepared,
    LagSatProblem, certify_lag_sat, check_lag_sat,
};
pub use search::{LagLevel, certify_lag};

use super::dual::{Dual, Num, centred};
use super::interval::Interval;
use super::v2::problem::cross;
use super::{Claim, Prepared, RoaError, RoaProblem, StateBox};
use crate::allocation::rate::SPEED_FLOOR;
use crate::params::Scenario;

/// A box in `(e1, e2, e3, z1, z2, z3, s1, s2, s3)`: `z = w + k5 e` (rad/s)
/// and `s = z3 = tau_r - tau_des` (N m).
pub type LagBox = [Interval; 9];

/// The kind string of a lag-aware certificate.
pub const LAG_KIND: &str = "quadstep roa c_lag v2";

/// The lag-aware law's problem: the corrected law's (gains, inertia,
/// thrust, mixer, squared limits) and its third step.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LagProblem {
    /// The corrected law's part (V2, tau_des, the mixer and limits).
    pub base: RoaProblem,
    /// k7 (1/s).
    pub k7: f64,
    /// gamma (1/(N m)^2).
    pub gamma: f64,
    /// Motor time constant tau_m (s), the law's and the plant's.
    pub tau_m: f64,
    /// Lowest rotor speed Omega_min (rad/s).
    pub speed_min: f64,
    /// Highest rotor speed Omega_max (rad/s).
    pub speed_max: f64,
}

impl LagProblem {
    /// The lag-aware law at `scenario`'s gains, vehicle and motor time
    /// constant, at hover thrust (or over `thrust`, N).
    pub fn of(scenario: &Scenario, thrust: Option<[f64; 2]>) -> Result<Self, RoaError> {
        let v = scenario.vehicle();
        let a = scenario.attitude();
        Ok(Self {
            base: RoaProblem::of(scenario, thrust)?,
            k7: a.k7,
            gamma: a.gamma,
            tau_m: v.tau_m,
            speed_min: v.speed_min,
            speed_max: v.speed_max,
        })
    }

    /// Check the values and derive the constants.
    pub fn prepare(&self) -> Result<LagPrepared, RoaError> {
        let bad = |m: String| Err(RoaError::Unsupported(m));
        let pr = self.base.prepare()?;
        let (k7, gamma, tau_m) = (self.k7, self.gamma, self.tau_m);
        if !(k7.is_finite() && k7 > 0.0 && gamma.is_finite() && gamma > 0.0) {
            return bad(format!("k7 = {}, gamma = {}: both must be finite and > 0", R(k7), R(gamma)));
        }
        if !(tau_m.is_finite() && tau_m > 0.0) {
            return bad(format!("tau_m = {} s: the lag-aware law needs a motor time constant > 0", R(tau_m)));
        }
        let (smin, smax) = (self.speed_min, self.speed_max);
        if !(smin.is_finite() && smax.is_finite() && 0.0 <= smin && smin < smax) {
            return bad(format!("speed limits [{}, {}] rad/s: need 0 <= min < max, finite", R(smin), R(smax)));
        }
        // The squared limits of the base problem must lie inside the speed limits' squares.
        let (sq_min, sq_max) = (Interval::point(smin).sqr(), Interval::point(smax).sqr());
        if !(self.base.u_min >= sq_min.hi && self.base.u_max <= sq_max.lo) {
            return bad(format!(
                "squared speed limits [{}, {}] do not lie inside the squares of [{}, {}] rad/s",
                R(self.base.u_min),
                R(self.base.u_max),
                R(smin),
                R(smax)
            ));
        }
        let [xx, yy, zz, xy, xz, yz] = self.base.j.map(Interval::point);
        // Cramer: J^-1 = adj(J) / det(J), J symmetric.
        let a00 = yy * zz - yz * yz;
        let a11 = xx * zz - xz * xz;
        let a22 = xx * yy - xy * xy;
        let a01 = xz * yz - xy * zz;
        let a02 = xy * yz - xz * yy;
        let a12 = xy * xz - xx * yz;
        let det = xx * a00 + xy * a01 + xz * a02;
        let Some(inv_det) = det.recip_pos() else {
            return bad("J's determinant is not provably positive".into());
        };
        let jinv = [[a00, a01, a02], [a01, a11, a12], [a02, a12, a22]].map(|r| r.map(|x| x * inv_det));
        let Some(inv_gamma) = Interval::point(gamma).recip_pos() else {
            return bad(format!("gamma = {gamma}: 1 / gamma is not finite"));
        };
        let Some(inv_tau) = Interval::point(tau_m).recip_pos() else {
            return bad(format!("tau_m = {tau_m} s: 1 / tau_m is not finite"));
        };
        Ok(LagPrepared {
            inv_gamma,
            neg_inv_tau: -inv_tau,
            p: self.clone(),
            pr,
            jinv,
            sq_min: sq_min.lo,
            sq_max: sq_max.hi,
            floor: (Interval::point(SPEED_FLOOR) * Interval::point(smax)).hi,
        })
    }
}

/// The problem with its derived constants.
#[derive(Debug, Clone)]
pub struct LagPrepared {
    p: LagProblem,
    pr: Prepared,
    /// An enclosure of J^-1.
    jinv: [[Interval; 3]; 3],
    /// A lower bound of Omega_min^2: below it no rotor turns.
    sq_min: f64,
    /// An upper bound of Omega_max^2.
    sq_max: f64,
    /// An upper bound of the allocator's speed floor (rad/s).
    floor: f64,
    /// 1 / gamma, enclosed.
    inv_gamma: Interval,
    /// -1 / tau_m, enclosed: the thrust channel's rate per newton of thrust error.
    neg_inv_tau: Interval,
}

/// What the evaluation of a box gives, in plain intervals or duals.
struct Evaluated<T> {
    /// Squared rotor speeds `u = M^-1 [f; tau_des + z3]`.
    u: [T; 4],
    /// Per rotor, the margins `2 (Omega Omega_max - u) - tau_m y` and
    /// `tau_m y - 2 (Omega Omega_min - u)` of the rate `y = M^-1 [0; nu]`
    /// (both `>= 0` when the target is inside the limits), and the speed
    /// `Omega`; `None` where a speed is not provably positive (or `|e| = 1`).
    rotor: Option<Rotors<T>>,
}

/// The rotor part of [`Evaluated`].
struct Rotors<T> {
    /// `2 (Omega Omega_max - u) - tau_m y`.
    hi: [T; 4],
    /// `tau_m y - 2 (Omega Omega_min - u)`.
    lo: [T; 4],
    /// `Omega`.
    om: [T; 4],
    /// The rate `y = M^-1 [f_dot; nu]` (rad^2/s^3).
    y: [T; 4],
    /// The torque rate `nu` the law commands (N m/s).
    nu: [T; 3],
    /// `eps_dot` (1/s).
    ed: [T; 3],
    /// `w_dot = J^-1 (tau_r - w x Jw)` (rad/s^2).
    wd: [T; 3],
}

fn head(b: &LagBox) -> StateBox {
    [b[0], b[1], b[2], b[3], b[4], b[5]]
}

impl LagPrepared {
    /// The problem.
    pub fn problem(&self) -> &LagProblem {
        &self.p
    }

    /// `V3 = V2 + gamma/2 |z3|^2` over the box.
    pub fn v3(&self, b: &LagBox) -> Interval {
        let s2 = b[6].sqr() + b[7].sqr() + b[8].sqr();
        self.pr.v2(&head(b)) + s2 * (Interval::point(0.5) * Interval::point(self.p.gamma))
    }

    /// The squared speeds and the rotors' margins over `x = (e, z, z3)`,
    /// with the rotors' thrust at the problem's (`d = None`, thrust rate
    /// zero) or `d` above it (N), the thrust rate then `-d / tau_m`.
    fn evaluate<T: Num>(&self, x: &[T; 9], d: Option<T>) -> Evaluated<T> {
        let p = &self.p;
        let k = |v: Interval| T::constant(v);
        let (e, z, s) = ([x[0], x[1], x[2]], [x[3], x[4], x[5]], [x[6], x[7], x[8]]);
        let mut thrust = k(Interval::new(p.base.thrust[0], p.base.thrust[1]));
        if let Some(d) = d {
            thrust = thrust + d;
        }
        let Some(e4) = Prepared::e4(x) else {
            // Only a dual reaching |e| = 1 gets here; its u is not needed.
            let zero = k(Interval::point(0.0));
            return Evaluated { u: [zero; 4], rotor: None };
        };
        let w = self.pr.rate(x);
        let tau_des = self.pr.tau_b_of(x, e4);
        let tau_r = [0, 1, 2].map(|i| tau_des[i] + s[i]);
        let u = self.pr.apply_inverse(&[thrust, tau_r[0], tau_r[1], tau_r[2]]);
        self.evaluate_at(&e, &z, &s, e4, &w, &tau_r, u, d)
    }

    /// [`Self::evaluate`] from the state's parts: `e`, `z`, `z3 = s`, `e4`,
    /// `w`, the rotors' torque `tau_r`, their squared speeds `u` and the
    /// thrust error `d` (the thrust rate then `-d / tau_m`; `None`: zero).
    #[allow(clippy::too_many_arguments)]
    fn evaluate_at<T: Num>(
        &self,
        e: &[T; 3],
        z: &[T; 3],
        s: &[T; 3],
        e4: T,
        w: &[T; 3],
        tau_r: &[T; 3],
        u: [T; 4],
        d: Option<T>,
    ) -> Evaluated<T> {
        let p = &self.p;
        let (k5, k6) = (p.base.k5, p.base.k6);
        let k = |v: Interval| T::constant(v);
        let (e, z, s, w, tau_r) = (*e, *z, *s, *w, *tau_r);
        if u.iter().any(|x| x.value().lo <= 0.0) {
            return Evaluated { u, rotor: None };
        }
        let Some(om) = u.iter().map(|x| x.sqrt()).collect::<Option<Vec<T>>>() else {
            return Evaluated { u, rotor: None };
        };
        let om = [om[0], om[1], om[2], om[3]];
        // w_dot = J^-1 (tau_r - w x Jw).
        let jw = self.pr.jmul(&w);
        let wxjw = cross(&w, &jw);
        let rhs = [0, 1, 2].map(|i| tau_r[i] - wxjw[i]);
        let ji = |r: usize, c: usize| k(self.jinv[r][c]);
        let wd = [0, 1, 2].map(|r| ji(r, 0) * rhs[0] + ji(r, 1) * rhs[1] + ji(r, 2) * rhs[2]);
        // eps = e, eps_dot = 1/2 (e4 w + e x w), e4_dot = -1/2 e.w (q_d = identity).
        let exw = cross(&e, &w);
        let ed = [0, 1, 2].map(|i| (e4 * w[i] + exw[i]).scale(0.5));
        let e4d = -(e[0] * w[0] + e[1] * w[1] + e[2] * w[2]).scale(0.5);
        let edxw = cross(&ed, &w);
        let exwd = cross(&e, &wd);
        let edd = [0, 1, 2].map(|i| (e4d * w[i] + e4 * wd[i] + edxw[i] + exwd[i]).scale(0.5));
        // Step L2: tau_des_dot = w_dot x Jw + w x J w_dot - (1/2 + k5 k6) eps_dot - k6 w_dot - k5 J eps_ddot.
        let jwd = self.pr.jmul(&wd);
        let jedd = self.pr.jmul(&edd);
        let a = cross(&wd, &jw);
        let c = cross(&w, &jwd);
        let gi = k(Interval::point(0.5) + Interval::point(k5) * Interval::point(k6));
        let inv_gamma = k(self.inv_gamma);
        // Step L3: nu = tau_des_dot - z2 / gamma - k7 z3 (z2 = w + k5 e = z).
        let nu = [0, 1, 2].map(|i| {
            a[i] + c[i] - gi * ed[i] - wd[i].scale(k6) - jedd[i].scale(k5) - z[i] * inv_gamma - s[i].scale(p.k7)
        });
        let f_rate = d.map_or(k(Interval::point(0.0)), |d| d * k(self.neg_inv_tau));
        let y = self.pr.apply_inverse(&[f_rate, nu[0], nu[1], nu[2]]);
        let tau = k(Interval::point(p.tau_m));
        let hi = [0, 1, 2, 3].map(|i| (om[i].scale(p.speed_max) - u[i]).scale(2.0) - tau * y[i]);
        let lo = [0, 1, 2, 3].map(|i| tau * y[i] - (om[i].scale(p.speed_min) - u[i]).scale(2.0));
        Evaluated { u, rotor: Some(Rotors { hi, lo, om, y, nu, ed, wd }) }
    }

    /// Whether every state of the box commands targets inside the limits,
    /// from enclosures of `u`, the margins and the speeds.
    fn attainable(&self, u: &[Interval; 4], hi: &[Interval; 4], lo: &[Interval; 4], om: &[Interval; 4]) -> bool {
        let b = &self.p.base;
        (0..4).all(|i| {
            u[i].lo >= b.u_min && u[i].hi <= b.u_max && om[i].lo >= self.floor && hi[i].lo >= 0.0 && lo[i].lo >= 0.0
        })
    }

    /// What can be proved of box `b` at level `level`: the natural interval
    /// extension first, then the mean-value form around the box centre.
    pub fn classify(&self, b: &LagBox, level: f64) -> Option<Claim> {
        if Prepared::e_sq(b).lo > 1.0 {
            return Some(Claim::Outside);
        }
        let ev = self.evaluate(b, None);
        // No rotor turns outside its limits: a box whose speeds lie outside them holds no state.
        if ev.u.iter().any(|x| x.hi < self.sq_min || x.lo > self.sq_max) {
            return Some(Claim::Outside);
        }
        if let Some(r) = &ev.rotor
            && self.attainable(&ev.u, &r.hi, &r.lo, &r.om)
        {
            return Some(Claim::Attainable);
        }
        if self.v3(b).lo >= level {
            return Some(Claim::Level);
        }
        // Where some rotor provably fails everywhere in the box, no form can prove it attainable.
        let hopeless = |r: &Rotors<Interval>| (0..4).any(|i| r.hi[i].hi < 0.0 || r.lo[i].hi < 0.0);
        if ev.u.iter().any(|x| x.hi < self.p.base.u_min || x.lo > self.p.base.u_max)
            || ev.rotor.as_ref().is_some_and(hopeless)
        {
            return None;
        }
        // The mean-value form: the value at the centre plus the gradient over the box times the offset.
        let c = b.map(|x| x.mid());
        let at_c = self.evaluate(&c.map(Interval::point), None);
        let duals: [Dual<9>; 9] = std::array::from_fn(|k| Dual::variable(b[k], k));
        let over = self.evaluate(&duals, None);
        if let (Some(rc), Some(rd)) = (&at_c.rotor, &over.rotor) {
            let mv = |fc: &[Interval; 4], df: &[Dual<9>; 4], natural: Option<&[Interval; 4]>| {
                [0, 1, 2, 3].map(|i| {
                    let m = centred(fc[i], &df[i], b, &c);
                    natural.map_or(m, |n| m.meet(n[i]))
                })
            };
            let nat = ev.rotor.as_ref();
            let u = mv(&at_c.u, &over.u, Some(&ev.u));
            let hi = mv(&rc.hi, &rd.hi, nat.map(|r| &r.hi));
            let lo = mv(&rc.lo, &rd.lo, nat.map(|r| &r.lo));
            let om = mv(&rc.om, &rd.om, nat.map(|r| &r.om));
            if self.attainable(&u, &hi, &lo, &om) {
                return Some(Claim::Attainable);
            }
        }
        None
    }

    /// The box coordinates `(e, z, z3)` of the state `(e, w, z3)`.
    pub fn coordinates(&self, x: &[f64; 9]) -> [f64; 9] {
        let k5 = self.p.base.k5;
        let mut c = *x;
        for i in 0..3 {
            c[3 + i] = x[3 + i] + k5 * x[i];
        }
        c
    }

    /// The state `(e, w, z3)` at the centre of box `b`.
    pub fn state_at_centre(&self, b: &LagBox) -> [f64; 9] {
        let k5 = self.p.base.k5;
        let mut x = b.map(|v| v.mid());
        for i in 0..3 {
            x[3 + i] -= k5 * x[i];
        }
        x
    }

    /// Whether the state `(e, w, z3)` is a counterexample: its speeds are
    /// inside the limits but a target is not (float evaluation, not certified).
    pub fn unattainable_at(&self, x: &[f64; 9]) -> bool {
        if x[0] * x[0] + x[1] * x[1] + x[2] * x[2] > 1.0 {
            return false;
        }
        let b = self.coordinates(x).map(Interval::point);
        let ev = self.evaluate(&b, None);
        let u = ev.u.map(|v| v.mid());
        if u.iter().any(|&v| v < self.p.base.u_min || v > self.p.base.u_max) {
            return false;
        }
        let Some(r) = ev.rotor else { return true };
        (0..4).any(|i| r.hi[i].mid() < 0.0 || r.lo[i].mid() < 0.0 || r.om[i].mid() < self.floor)
    }

    /// V3 at the state `(e, w, z3)` (float).
    pub fn v3_at(&self, x: &[f64; 9]) -> f64 {
        self.v3(&self.coordinates(x).map(Interval::point)).mid()
    }

    /// Half-widths `(E, Z, S)` of a box outside which `V3 > level`.
    pub(super) fn bounds(&self, level: f64) -> (f64, f64, f64) {
        let (e, z) = self.pr.bounds(level);
        let c = Interval::point(level.max(0.0));
        let s = (Interval::point(2.0) * c * self.inv_gamma).sqrt_nonneg();
        (e, z, s.hi * (1.0 + 1e-12))
    }
}

/// The domain box `|e_i| <= e`, `|z_i| <= z`, `|z3_i| <= s`.
fn lag_domain(e: f64, z: f64, s: f64) -> LagBox {
    let (ei, zi, si) = (Interval::new(-e, e), Interval::new(-z, z), Interval::new(-s, s));
    [ei, ei, ei, zi, zi, zi, si, si, si]
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::control::{AttitudeCommand, AttitudeController, AttitudeInput, LawKind};
    use crate::params::Override;
    use nalgebra::Vector3;

    /// Over small boxes, the mean-value enclosures (duals) of the squared
    /// speeds, the margins and the speeds contain the values at sample points
    /// of the box: a wrong partial derivative would show here.
    #[test]
    fn the_mean_value_form_encloses_sampled_points() {
        let sc = Scenario::paper();
        let pr = LagProblem::of(&sc, None).unwrap().prepare().unwrap();
        let mut seed = 11u64;
        let mut next = || {
            seed = crate::sim::seed::splitmix64(seed);
            (seed >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0
        };
        let scale = [0.01, 0.01, 0.01, 0.1, 0.1, 0.1, 0.01, 0.01, 0.01];
        for _ in 0..200 {
            let c: [f64; 9] = std::array::from_fn(|k| scale[k] * next());
            let half: [f64; 9] = std::array::from_fn(|k| 0.05 * scale[k] * (1.0 + next()));
            let b: LagBox = std::array::from_fn(|k| Interval::new(c[k] - half[k], c[k] + half[k]));
            let mid = b.map(|x| x.mid());
            let at_c = pr.evaluate(&mid.map(Interval::point), None);
            let duals: [Dual<9>; 9] = std::array::from_fn(|k| Dual::variable(b[k], k));
            let over = pr.evaluate(&duals, None);
            let (Some(rc), Some(rd)) = (&at_c.rotor, &over.rotor) else { continue };
            let enclose =
                |fc: &[Interval; 4], df: &[Dual<9>; 4]| [0, 1, 2, 3].map(|i| centred(fc[i], &df[i], &b, &mid));
            let (u, hi, lo, om) =
                (enclose(&at_c.u, &over.u), enclose(&rc.hi, &rd.hi), enclose(&rc.lo, &rd.lo), enclose(&rc.om, &rd.om));
            for _ in 0..20 {
                let x: [f64; 9] = std::array::from_fn(|k| c[k] + half[k] * next());
                let ev = pr.evaluate(&x.map(Interval::point), None);
                let Some(r) = &ev.rotor else { continue };
                for i in 0..4 {
                    for (name, e, v) in
                        [("u", u[i], ev.u[i]), ("hi", hi[i], r.hi[i]), ("lo", lo[i], r.lo[i]), ("om", om[i], r.om[i])]
                    {
                        assert!(e.lo <= v.hi && v.lo <= e.hi, "{name}[{i}] at {x:?}: {v:?} outside {e:?}");
                    }
                }
            }
        }
    }

    /// At points, the interval evaluation of `nu` encloses the law's own
    /// torque rate (generated code, `AttitudeLaw::lag_aware`).
    #[test]
    fn nu_encloses_the_generated_law() {
        let sc = Scenario::paper().with(&[Override::Law(LawKind::LagAware)]).unwrap();
        let lp = LagProblem::of(&sc, None).unwrap();
        let pr = lp.prepare().unwrap();
        let mut law = sc.attitude_law();
        for k in 0..40 {
            let t = k as f64 * 0.731;
            // Small states: every rotor well inside its limits.
            let x = [
                0.05 * t.sin(),
                -0.04 * (1.3 * t).cos(),
                0.03 * (0.7 * t).sin(),
                0.3 * (2.1 * t).cos(),
                -0.2 * t.sin(),
                0.1 * (0.4 * t).cos(),
                0.02 * (1.7 * t).sin(),
                -0.03 * (0.9 * t).cos(),
                0.01 * (t + 1.0).sin(),
            ]
            .map(|v| v * 0.1);
            let b = pr.coordinates(&x).map(Interval::point);
            let ev = pr.evaluate(&b, None);
            let y = ev.rotor.expect("speeds above the floor").y;
            // The law at the same state: rotor speeds from u, q_b = [e, e4], q_d = identity.
            let mut om = crate::allocation::RotorVector::zeros();
            for i in 0..4 {
                om[i] = ev.u[i].mid().sqrt();
            }
            let e4 = (1.0 - (x[0] * x[0] + x[1] * x[1] + x[2] * x[2])).sqrt();
            let input = AttitudeInput {
                t: 0.0,
                q_b: crate::quat::Quat::new(x[0], x[1], x[2], e4),
                w: Vector3::new(x[3], x[4], x[5]),
                q_d: crate::quat::identity(),
                thrust: lp.base.thrust[0],
                rotor_speeds: om,
                rates: None,
            };
            let AttitudeCommand::WrenchRate { torque_rate, .. } = law.command(&input) else { panic!("not a rate law") };
            // y = M^-1 [0; nu] from the law's nu.
            let m = nalgebra::Matrix4::from_fn(|r, c| lp.base.mixer[r][c]);
            let y_law =
                m.try_inverse().unwrap() * nalgebra::Vector4::new(0.0, torque_rate.x, torque_rate.y, torque_rate.z);
            for i in 0..4 {
                let scale = 1.0 + y_law[i].abs();
                assert!(
                    y[i].lo - 1e-9 * scale <= y_law[i] && y_law[i] <= y[i].hi + 1e-9 * scale,
                    "state {k}, rotor {i}: law {} not in [{}, {}]",
                    y_law[i],
                    y[i].lo,
                    y[i].hi
                );
            }
        }
    }
}
