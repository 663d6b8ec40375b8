//! c*_sat of the lag-aware law: the largest level of `V4` below which `V4`
//! decreases with the rotor-speed rates the allocator actually delivers,
//! saturated where they must be.
//!
//! **State.** Where the rate box is active the delivered `M y` no longer has
//! a zero thrust component, so the rotors' thrust `f_r` leaves the commanded
//! `f`: a tenth state `d = f_r - f` (N). Its channel is commanded at
//! `-d / tau_m` (the simulator's `(f - f_r) / tau`), so with
//! `V4 = V3 + beta/2 d^2` and the delivered rate `M y* = [-d / tau_m; nu] + r`
//! (reports/derivation.md, L3 with the residual `r`):
//!
//! `V4_dot = -k5/2 |eps|^2 - k6 |z2|^2 - gamma k7 |z3|^2 - beta/tau_m d^2 + gamma z3 . r_tau + beta d r_f`.
//!
//! **The residual, from the QP's optimality.** The exact solver returns the
//! minimiser `x*` over the rate box of `Phi(x) = |W^(1/2) (A x - D)|^2 + c
//! rho |x|^2` (`A = M S`, `S` the variables' scale, `D` the demanded rate).
//! The demand's own solution `y_D = M^-1 D` clipped to the box is feasible,
//! so `|r|_W^2 <= Phi(x*) <= Phi(clip) = |M (clip(y_D) - y_D)|_W^2 + c rho
//! |clip(y_D) / S|^2`, and by Cauchy-Schwarz the two residual terms of
//! `V4_dot` are at most `|(beta d, gamma z3)|_(W^-1) |r|_W`. Each rotor's
//! clip is read off the margins c*_lag already encloses, so a box is proved
//! decreasing where the negative terms outweigh that product. The
//! saturation does not need to be small, only outweighed.
//!
//! **Theorem.** Under c*_lag's assumptions (where the targets are
//! attainable the allocator is taken to deliver `y = M^-1 D` exactly, its
//! 1e-9 regulariser not bounded there), and with the solver returning the
//! minimiser of its QP over the rate box (the box as the allocator computes
//! it in floats, a few ulps from the exact one): if every state of `{V4 < c}` with rotor speeds inside the
//! limits other than the equilibrium commands targets inside the limits or
//! has `V4_dot < 0` with the delivered rates, the set (speeds inside the
//! limits) is forward invariant and every trajectory that starts in it
//! converges to the equilibrium (LaSalle, `V4_dot = 0` only there).

use crate::units::Readable as R;
use nalgebra::Vector3;
use serde::{Deserialize, Serialize};

use super::{LagPrepared, LagProblem, Rotors, lag_domain};
use crate::allocation::{Allocator, ExactSolver, RotorVector, TorqueBounds, Wrench};
use crate::params::Scenario;
use crate::study::roa::bnb::{LeafClaims, Prover, SearchSettings, branch_and_bound, size_domain};
use crate::study::roa::dual::{Dual, centred};
use crate::study::roa::interval::Interval;
use crate::study::roa::v2::certificate::MAX_LEVEL;
use crate::study::roa::v2::saturated::{AllocatorModel, qp_of};
use crate::study::roa::{Claim, Prepared, RoaError};

/// A box in `(e, z, z3, d)`: [`super::LagBox`] and the thrust error `d` (N).
pub type LagSatBox = [Interval; 10];

/// The kind string of a lag-aware saturated certificate.
pub const LAG_SAT_KIND: &str = "quadstep roa c_lag_sat v2";

/// The default weight of the thrust error in `V4` (1/N^2): gamma's value,
/// a newton of thrust error weighed as a newton metre of torque error.
pub const DEFAULT_BETA: f64 = 1.0;

/// The lag-aware law's saturated problem: c*_lag's, the allocator's QP and
/// the thrust error's weight.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LagSatProblem {
    /// The law, vehicle, thrust and motor lag.
    pub lag: LagProblem,
    /// The rate allocation's QP (the same as the wrench's, in a moving box).
    pub allocator: AllocatorModel,
    /// beta (1/N^2): the weight of `d^2 / 2` in `V4`.
    pub beta: f64,
}

impl LagSatProblem {
    /// At `scenario`'s gains, vehicle, motor lag and allocator, hover thrust
    /// (or over `thrust`, N), with weight `beta`.
    pub fn of(scenario: &Scenario, thrust: Option<[f64; 2]>, beta: f64) -> Result<Self, RoaError> {
        Ok(Self {
            lag: LagProblem::of(scenario, thrust)?,
            allocator: AllocatorModel::of(scenario).with_torque_bounds(TorqueBounds::Unbounded),
            beta,
        })
    }

    /// Check the values and derive the constants.
    pub fn prepare(&self) -> Result<LagSatPrepared, RoaError> {
        let lag = self.lag.prepare()?;
        let beta = self.beta;
        if !(beta.is_finite() && beta > 0.0) {
            return Err(RoaError::Unsupported(format!(
                "beta = {}: the thrust error's weight must be finite and > 0",
                R(beta)
            )));
        }
        let qp = qp_of(&self.lag.base, &self.allocator)?;
        let [s_min, s_max] = self.allocator.speeds;
        if s_min != self.lag.speed_min || s_max != self.lag.speed_max {
            return Err(RoaError::Unsupported(format!(
                "the allocator's speed limits [{}, {}] rad/s are not the problem's [{}, {}]",
                R(s_min),
                R(s_max),
                R(self.lag.speed_min),
                R(self.lag.speed_max)
            )));
        }
        // One scale for every variable (QpData: the top speed squared).
        let scale = qp.scale[0];
        if (1..qp.n).any(|i| qp.scale[i] != scale) || scale <= 0.0 {
            return Err(RoaError::Unsupported("the allocation QP does not scale its variables alike".into()));
        }
        // Phi's regulariser per (rad^2/s^3)^2 of y: c rho / scale^2, rounded up generously.
        let reg = (Interval::point(qp.c)
            * Interval::point(qp.rho)
            * Interval::point(scale)
                .sqr()
                .recip_pos()
                .ok_or_else(|| RoaError::Unsupported("the allocation scale is not finite".into()))?)
        .hi * (1.0 + 1e-6);
        let weights = qp.weights;
        let solver = ExactSolver::from_qp(qp).map_err(|e| RoaError::Unsupported(e.to_string()))?;
        let winv: Option<Vec<Interval>> = weights.iter().map(|&w| Interval::point(w).recip_pos()).collect();
        let winv = winv.ok_or_else(|| RoaError::Unsupported("an allocation weight is not positive".into()))?;
        Ok(LagSatPrepared { p: self.clone(), lag, weights, winv: [winv[0], winv[1], winv[2], winv[3]], reg, solver })
    }
}

/// The saturated problem with its derived constants.
#[derive(Debug, Clone)]
pub struct LagSatPrepared {
    p: LagSatProblem,
    lag: LagPrepared,
    /// The wrench weights W of Phi.
    weights: [f64; 4],
    /// 1 / W, enclosed.
    winv: [Interval; 4],
    /// An upper bound of `c rho / S^2`.
    reg: f64,
    /// The allocator's solver, for float evaluations (probes, tests).
    solver: ExactSolver,
}

/// The nine lag coordinates of a ten-dimensional box or point.
fn head<T: Copy>(b: &[T; 10]) -> [T; 9] {
    std::array::from_fn(|k| b[k])
}

/// The part of an interval of margins below zero, as a positive interval: `max(-m, 0)`.
fn shortfall(m: Interval) -> Interval {
    Interval::new((-m.hi).max(0.0), (-m.lo).max(0.0))
}

impl LagSatPrepared {
    /// The problem.
    pub fn problem(&self) -> &LagSatProblem {
        &self.p
    }

    /// `V4 = V3 + beta/2 d^2` over the box.
    pub fn v4(&self, b: &LagSatBox) -> Interval {
        self.lag.v3(&head(b)) + b[9].sqr() * (Interval::point(0.5) * Interval::point(self.p.beta))
    }

    /// Half-widths `(E, Z, S, D)` of a box outside which `V4 > level`.
    pub fn bounds(&self, level: f64) -> (f64, f64, f64, f64) {
        let (e, z, s) = self.lag.bounds(level);
        let c = Interval::point(level.max(0.0));
        let d = (Interval::point(2.0) * c * Interval::point(self.p.beta).recip_pos().unwrap_or(Interval::point(0.0)))
            .sqrt_nonneg();
        (e, z, s, d.hi * (1.0 + 1e-12))
    }

    /// An upper bound of `V4_dot` over the box with the delivered rates,
    /// from enclosures of the rotors' margins and demanded rates (`r`).
    fn v4_dot_hi(&self, b: &LagSatBox, r: &Rotors<Interval>) -> f64 {
        let lp = &self.lag.p;
        let (k5, k6) = (lp.base.k5, lp.base.k6);
        let inv_tau = -self.lag.neg_inv_tau;
        // clip(y) - y per rotor: raised by the low margin's shortfall, lowered by the high one's (over tau_m).
        let delta: [Interval; 4] = std::array::from_fn(|i| (shortfall(r.lo[i]) - shortfall(r.hi[i])) * inv_tau);
        let m = &lp.base.mixer;
        let mut r2 = Interval::point(0.0);
        for (row, w) in m.iter().zip(self.weights) {
            let mut rk = Interval::point(0.0);
            for (di, mi) in delta.iter().zip(row) {
                rk = rk + di.scale(*mi);
            }
            r2 = r2 + rk.sqr().scale(w);
        }
        let mut y2 = Interval::point(0.0);
        for (yi, di) in r.y.iter().zip(&delta) {
            y2 = y2 + (*yi + *di).sqr();
        }
        let r2 = r2 + y2.scale(self.reg);
        let (beta, gamma) = (Interval::point(self.p.beta), Interval::point(lp.gamma));
        let mut g2 = b[9].sqr() * beta.sqr() * self.winv[0];
        for a in 0..3 {
            g2 = g2 + b[6 + a].sqr() * gamma.sqr() * self.winv[1 + a];
        }
        let cross = g2.sqrt_nonneg() * r2.sqrt_nonneg();
        let e2 = b[0].sqr() + b[1].sqr() + b[2].sqr();
        let z2 = b[3].sqr() + b[4].sqr() + b[5].sqr();
        let s2 = b[6].sqr() + b[7].sqr() + b[8].sqr();
        let n = -(e2.scale(0.5 * k5)
            + z2.scale(k6)
            + s2 * (gamma * Interval::point(lp.k7))
            + b[9].sqr() * (beta * inv_tau));
        (n + cross).hi
    }

    /// Whether the box may be claimed decreasing: every speed above the
    /// allocator's floor (so `u_dot = y`) and `V4_dot < 0` throughout.
    fn decreasing(&self, b: &LagSatBox, r: &Rotors<Interval>) -> bool {
        r.om.iter().all(|o| o.lo >= self.lag.floor) && self.v4_dot_hi(b, r) < 0.0
    }

    /// What can be proved of box `b` at level `level`: outside, attainable
    /// (c*_lag's claim, now at thrust error `d`), at `V4 >= level`, or
    /// decreasing; the natural interval form first, then the mean-value form.
    pub fn classify(&self, b: &LagSatBox, level: f64) -> Option<Claim> {
        if Prepared::e_sq(b).lo > 1.0 {
            return Some(Claim::Outside);
        }
        let x = head(b);
        let ev = self.lag.evaluate(&x, Some(b[9]));
        if ev.u.iter().any(|u| u.hi < self.lag.sq_min || u.lo > self.lag.sq_max) {
            return Some(Claim::Outside);
        }
        if let Some(r) = &ev.rotor
            && self.lag.attainable(&ev.u, &r.hi, &r.lo, &r.om)
        {
            return Some(Claim::Attainable);
        }
        if self.v4(b).lo >= level {
            return Some(Claim::Level);
        }
        if let Some(r) = &ev.rotor
            && self.decreasing(b, r)
        {
            return Some(Claim::Decreasing);
        }
        // The mean-value form around the centre, met with the natural one.
        let c = b.map(|v| v.mid());
        let at_c = self.lag.evaluate(&head(&c).map(Interval::point), Some(Interval::point(c[9])));
        let duals: [Dual<10>; 10] = std::array::from_fn(|k| Dual::variable(b[k], k));
        let over = self.lag.evaluate(&head(&duals), Some(duals[9]));
        let (Some(rc), Some(rd)) = (&at_c.rotor, &over.rotor) else { return None };
        let mv = |fc: &[Interval; 4], df: &[Dual<10>; 4], natural: Option<&[Interval; 4]>| {
            [0, 1, 2, 3].map(|i| {
                let m = centred(fc[i], &df[i], b, &c);
                natural.map_or(m, |n| m.meet(n[i]))
            })
        };
        let nat = ev.rotor.as_ref();
        let u = mv(&at_c.u, &over.u, Some(&ev.u));
        let r = Rotors {
            hi: mv(&rc.hi, &rd.hi, nat.map(|r| &r.hi)),
            lo: mv(&rc.lo, &rd.lo, nat.map(|r| &r.lo)),
            om: mv(&rc.om, &rd.om, nat.map(|r| &r.om)),
            y: mv(&rc.y, &rd.y, nat.map(|r| &r.y)),
            // Enclosures over the box (the duals' values), though no bound reads them.
            nu: rd.nu.map(|x| x.v),
            ed: rd.ed.map(|x| x.v),
            wd: rd.wd.map(|x| x.v),
        };
        if self.lag.attainable(&u, &r.hi, &r.lo, &r.om) {
            return Some(Claim::Attainable);
        }
        self.decreasing(b, &r).then_some(Claim::Decreasing)
    }

    /// The box coordinates `(e, z, z3, d)` of the state `(e, w, z3, d)`.
    pub fn coordinates(&self, x: &[f64; 10]) -> [f64; 10] {
        let c = self.lag.coordinates(&head(x));
        std::array::from_fn(|k| if k < 9 { c[k] } else { x[9] })
    }

    /// V4 at the state `(e, w, z3, d)` (float).
    pub fn v4_at(&self, x: &[f64; 10]) -> f64 {
        self.v4(&self.coordinates(x).map(Interval::point)).mid()
    }

    /// At the state `(e, w, z3, d)`: its rotor speeds, the rate it demands,
    /// and `V4_dot` with the rates the real rate allocation
    /// (`Allocator::allocate_rate`, continuous time) delivers; `None` where
    /// the speeds lie outside the limits or below the floor (float
    /// evaluation, not certified).
    pub fn rate_at(&self, x: &[f64; 10]) -> Option<RateAt> {
        self.rate_with(x, &mut self.allocator())
    }

    /// The allocator whose rate allocation the law's command goes through.
    pub fn allocator(&self) -> Allocator {
        Allocator::Exact(self.solver.clone())
    }

    /// [`Self::rate_at`] through `alloc` (one of [`Self::allocator`]).
    fn rate_with(&self, x: &[f64; 10], alloc: &mut Allocator) -> Option<RateAt> {
        let lp = &self.lag.p;
        if x[0] * x[0] + x[1] * x[1] + x[2] * x[2] > 1.0 {
            return None;
        }
        let c = self.coordinates(x);
        let ev = self.lag.evaluate(&head(&c).map(Interval::point), Some(Interval::point(c[9])));
        let u = ev.u.map(|v| v.mid());
        if u.iter().any(|&v| v < lp.base.u_min || v > lp.base.u_max) {
            return None;
        }
        let r = ev.rotor?;
        let mut om = RotorVector::zeros();
        for i in 0..4 {
            om[i] = u[i].sqrt();
            if om[i] < self.lag.floor {
                return None;
            }
        }
        let nu = r.nu.map(|v| v.mid());
        let demand = Wrench::new(-c[9] / lp.tau_m, nu[0], nu[1], nu[2]);
        let a = alloc.allocate_rate(&demand, &om, lp.tau_m).ok()?;
        let res = a.rate - demand;
        let (e, z, s) =
            (Vector3::new(c[0], c[1], c[2]), Vector3::new(c[3], c[4], c[5]), Vector3::new(c[6], c[7], c[8]));
        let (beta, gamma) = (self.p.beta, lp.gamma);
        let v4_dot = -0.5 * lp.base.k5 * e.norm_squared()
            - lp.base.k6 * z.norm_squared()
            - gamma * lp.k7 * s.norm_squared()
            - beta / lp.tau_m * c[9] * c[9]
            + gamma * s.dot(&Vector3::new(res[1], res[2], res[3]))
            + beta * c[9] * res[0];
        Some(RateAt { speeds: om, demand, v4_dot, saturated: a.saturated })
    }

    /// Whether the state is a counterexample: speeds inside the limits, not
    /// the equilibrium, and `V4_dot >= 0` with the rates `alloc` delivers.
    fn rises_with(&self, x: &[f64; 10], alloc: &mut Allocator) -> bool {
        x.iter().any(|&v| v != 0.0) && self.rate_with(x, alloc).is_some_and(|r| r.v4_dot >= 0.0)
    }

    /// Draw `samples` states in `{V4 < level}` (directions uniform over the
    /// level set's bounding box in `(e, z, z3, d)`, each scaled to a V4
    /// uniform in `[3/4, 1)` of the level, where saturation is likeliest): how
    /// many have speeds inside the limits, and how many of those have an
    /// active rate box (float evaluation, not certified).
    pub fn saturated_share(&self, level: f64, samples: usize, seed: u64) -> (usize, usize) {
        let mut s = seed;
        let mut next = || {
            s = crate::sim::seed::splitmix64(s);
            (s >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0
        };
        let k5 = self.lag.p.base.k5;
        // Directions spread over the level set's bounding box in (e, z, z3, d), as states (e, w, z3, d).
        let (eb, zb, sb, db) = self.bounds(level);
        let mut alloc = self.allocator();
        let (mut inside, mut saturated) = (0, 0);
        for _ in 0..samples {
            let mut dir: [f64; 10] = std::array::from_fn(|k| match k {
                0..=2 => eb * next(),
                3..=5 => zb * next(),
                6..=8 => sb * next(),
                _ => db * next(),
            });
            for i in 0..3 {
                dir[3 + i] -= k5 * dir[i];
            }
            let target = level * (0.75 + 0.25 * next());
            let v = self.v4_at(&dir);
            if !(v > 0.0 && v.is_finite()) {
                continue;
            }
            let x = dir.map(|c| c * (target / v).sqrt());
            if self.v4_at(&x) >= level {
                continue;
            }
            if let Some(r) = self.rate_with(&x, &mut alloc) {
                inside += 1;
                saturated += usize::from(r.saturated);
            }
        }
        (inside, saturated)
    }
}

/// The rate allocation at one state of the saturated problem.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RateAt {
    /// Rotor speeds (rad/s).
    pub speeds: RotorVector,
    /// The rate demanded, `[-d / tau_m; nu]` (N/s, N m/s).
    pub demand: Wrench,
    /// `V4_dot` with the delivered rate.
    pub v4_dot: f64,
    /// Whether the rate box is active (the demand is not met).
    pub saturated: bool,
}

/// The domain box `|e_i| <= e`, `|z_i| <= z`, `|z3_i| <= s`, `|d| <= d`.
pub(super) fn lag_sat_domain(e: f64, z: f64, s: f64, d: f64) -> LagSatBox {
    let h = lag_domain(e, z, s);
    std::array::from_fn(|k| if k < 9 { h[k] } else { Interval::new(-d, d) })
}

/// What the search found.
#[derive(Debug, Clone, PartialEq)]
pub struct LagSatLevel {
    /// The certificate (its `level` is c*_sat of the lag-aware law).
    pub certificate: LagSatCertificate,
    /// The lowest V4 found at a state where `V4` rises (float, not
    /// certified), or the search cap if none was found below it.
    pub upper: f64,
    /// That state `(e, w, z3, d)`, if one was found.
    pub counterexample: Option<[f64; 10]>,
    /// Boxes evaluated, the short searches that sized the domain included.
    pub boxes: usize,
    /// Of those, the short searches' ([`crate::study::roa::bnb::SIZING_BOXES`] each).
    pub sizing_boxes: usize,
    /// Leaves by claim: outside, attainable, level, decreasing.
    pub claims: LeafClaims,
    /// Whether the search stopped on its box budget before the gap closed.
    pub budget_hit: bool,
}

struct LagSatProver<'a> {
    pr: &'a LagSatPrepared,
    alloc: Allocator,
    at: Option<[f64; 10]>,
}

impl LagSatProver<'_> {
    fn consider(&mut self, x: [f64; 10], upper: &mut f64) {
        if self.pr.rises_with(&x, &mut self.alloc) {
            let v = self.pr.v4_at(&x);
            if v < *upper {
                *upper = v;
                self.at = Some(x);
            }
        }
    }
}

impl Prover<10> for LagSatProver<'_> {
    fn classify(&mut self, b: &LagSatBox, level: f64) -> Option<Claim> {
        self.pr.classify(b, level)
    }

    fn probe(&mut self, b: &LagSatBox, upper: &mut f64) {
        let k5 = self.pr.lag.p.base.k5;
        let mut x = b.map(|v| v.mid());
        for i in 0..3 {
            x[3 + i] -= k5 * x[i];
        }
        self.consider(x, upper);
    }

    fn v_lo(&self, b: &LagSatBox) -> f64 {
        self.pr.v4(b).lo
    }

    fn counterexample(&self) -> Option<[f64; 10]> {
        self.at
    }

    fn batch(&self) -> usize {
        256
    }

    fn classify_batch(&mut self, boxes: &[LagSatBox], level: f64) -> Vec<Option<Claim>> {
        use rayon::prelude::*;
        let pr = self.pr;
        boxes.par_iter().map(|b| pr.classify(b, level)).collect()
    }
}

/// Search for the lag-aware law's c*_sat (at most `cap`): the largest level
/// below which `V4` decreases with the delivered rates, certified.
pub fn certify_lag_sat(problem: &LagSatProblem, cap: f64, settings: &SearchSettings) -> Result<LagSatLevel, RoaError> {
    let pr = problem.prepare()?;
    let mut prover = LagSatProver { pr: &pr, alloc: pr.allocator(), at: None };
    let mut upper = cap.min(MAX_LEVEL);
    // A first upper bound: along the axes, then random states.
    for d in 0..10 {
        let step = match d {
            0..=2 => 1.0 / 400.0,
            3..=5 => 0.25,
            6..=8 => 0.005,
            _ => 0.05,
        };
        for sign in [-1.0, 1.0] {
            for k in 1..=400 {
                let mut x = [0.0; 10];
                x[d] = sign * k as f64 * step;
                prover.consider(x, &mut upper);
            }
        }
    }
    let mut seed = 0x1a95_u64;
    let mut next = || {
        seed = crate::sim::seed::splitmix64(seed);
        (seed >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0
    };
    // And random directions, each scaled to a V4 level log-uniform in [1e-6, 1].
    let k5 = pr.lag.p.base.k5;
    for _ in 0..20_000 {
        let dir: [f64; 10] = std::array::from_fn(|k| match k {
            0..=2 => next() / k5,
            3..=5 => next(),
            _ => 0.15 * next(),
        });
        let level = 10f64.powf(-6.0 * 0.5 * (1.0 + next()));
        let v = pr.v4_at(&dir);
        if v > 0.0 && v.is_finite() {
            let t = (level / v).sqrt();
            prover.consider(dir.map(|c| c * t), &mut upper);
        }
    }
    // The domain is sized for the upper bound; where short searches find a
    // state where V4 rises far below it, size it for that, so the boxes near
    // the equilibrium are not spent on a level set far larger than the
    // certified one.
    let (sized, best, first_boxes) = size_domain(&mut prover, upper, settings, |l| {
        let (e, z, s, d) = pr.bounds(l);
        lag_sat_domain(e, z, s, d)
    });
    if sized < upper {
        upper = sized;
    }
    let (eb, zb, sb, db) = pr.bounds(upper);
    let dom = lag_sat_domain(eb, zb, sb, db);
    let found = branch_and_bound(&mut prover, &dom, &mut upper, settings);
    if found.level <= 0.0 {
        return Err(RoaError::Unsupported(format!(
            "{} boxes certified no level above 0 (the boxes around the equilibrium are still too wide): give a larger budget",
            found.boxes
        )));
    }
    if let Some((u, x)) = best
        && u < upper
    {
        upper = u;
        prover.at = Some(x);
    }
    let boxes = first_boxes + found.boxes;
    let certificate = LagSatCertificate {
        kind: LAG_SAT_KIND.into(),
        problem: problem.clone(),
        level: crate::study::roa::bnb::stated_level(found.level),
        e_bound: eb,
        z_bound: zb,
        s_bound: sb,
        d_bound: db,
        tree: found.tree,
    };
    Ok(LagSatLevel {
        certificate,
        upper,
        counterexample: prover.at,
        boxes,
        sizing_boxes: first_boxes,
        claims: found.claims,
        budget_hit: found.budget_hit,
    })
}

/// A partition of the lag-aware law's ten-dimensional domain and what each
/// leaf proves: anyone can re-check it with [`check_lag_sat`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LagSatCertificate {
    /// What it certifies ([`LAG_SAT_KIND`]).
    pub kind: String,
    /// The problem.
    pub problem: LagSatProblem,
    /// The certified level: every state with `V4 < level` (speeds inside
    /// the limits) but the equilibrium commands targets inside the limits
    /// or has `V4_dot < 0` with the delivered rates.
    pub level: f64,
    /// Half-width of the domain in each `e_i`.
    pub e_bound: f64,
    /// Half-width in each `z_i = w_i + k5 e_i` (rad/s).
    pub z_bound: f64,
    /// Half-width in each `z3_i` (N m).
    pub s_bound: f64,
    /// Half-width in the thrust error `d` (N).
    pub d_bound: f64,
    /// The partition tree (preorder bits, 1 = split, hex), as for c*_free.
    pub tree: String,
}

/// What a successful check verified: the level and the leaves by claim
/// (outside, attainable, level, decreasing).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LagSatChecked {
    /// The level certified.
    pub level: f64,
    /// Leaves: outside, attainable, at level, decreasing.
    pub claims: LeafClaims,
}

/// Re-verify a lag-aware saturated certificate without trusting the search.
pub fn check_lag_sat(c: &LagSatCertificate) -> Result<LagSatChecked, RoaError> {
    let refuse = |m: String| Err(RoaError::Refused(m));
    if c.kind != LAG_SAT_KIND {
        return refuse(crate::study::roa::wrong_kind(&c.kind, LAG_SAT_KIND));
    }
    let pr = c.problem.prepare()?;
    if !(c.level.is_finite() && c.level > 0.0 && c.level <= MAX_LEVEL) {
        return refuse(format!(
            "level {} is not allowed: in (0, {MAX_LEVEL}] (V4 < 1 keeps e4 > 0, where the sign choice of q_d holds)",
            R(c.level)
        ));
    }
    let (eb, zb, sb, db) = pr.bounds(c.level);
    let given = [c.e_bound, c.z_bound, c.s_bound, c.d_bound];
    if !(given.iter().all(|x| x.is_finite())
        && c.e_bound >= eb
        && c.z_bound >= zb
        && c.s_bound >= sb
        && c.d_bound >= db)
    {
        return refuse(format!(
            "domain |e_i| <= {}, |z_i| <= {}, |z3_i| <= {}, |d| <= {} is smaller than the level set needs ({}, {}, {}, {})",
            R(c.e_bound),
            R(c.z_bound),
            R(c.s_bound),
            R(c.d_bound),
            R(eb),
            R(zb),
            R(sb),
            R(db)
        ));
    }
    let dom = lag_sat_domain(c.e_bound, c.z_bound, c.s_bound, c.d_bound);
    let claims = crate::study::roa::bnb::prove_leaves(&c.tree, &dom, |b| pr.classify(b, c.level), "V4", c.level, true)
        .map_err(RoaError::Refused)?;
    Ok(LagSatChecked { level: c.level, claims })
}
