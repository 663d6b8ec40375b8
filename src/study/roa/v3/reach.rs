//! Validated reachability of the lag-aware closed loop through the rotors'
//! saturated phase, into the certified level set of V4.
//!
//! **The flow.** In the state `x = (e, z, v)` (`e` the vector part of the
//! attitude error, `z = w + k5 e` with `w` the body rate in rad/s, `v =
//! Omega^2 / S` the squared rotor speeds over the rate QP's scale `S =
//! Omega_max^2`), the lag-aware law in continuous time with the rate
//! allocation's box QP and first-order rotors gives
//! `e_dot = 1/2 (e4 w + e x w)`, `z_dot = w_dot + k5 e_dot`,
//! `w_dot = J^-1 (tau_r - w x Jw)` with `[f_r; tau_r] = M S v`, and
//! `v_dot = x*`, the QP's scaled rate for the demand `[(f - f_r) / tau_m;
//! nu]` (`nu` the law's torque rate, step L3). Where the demand is
//! attainable the allocator is taken to deliver `M^-1` of it, as for c*_lag.
//! `z` rather than `w` keeps the enclosures narrow along the attitude's slow
//! manifold `w = -k5 e`, and `v` rather than `z3` keeps the rotor speeds,
//! which every bound reads, a coordinate. The target is `{V4 < c}` of the
//! saturated level ([`super::LagSatBox`]), checked in its own coordinates
//! `(e, z, z3, d)`.
//!
//! **Where it stands** (measured at this module's introduction, steps of
//! 0.2 ms): at k5 = 17.9, k6 = 2.16, k7 = 27.5, gamma = 0.465 the flow from
//! `{5 deg, 0.2 rad/s}` (rotors within 1 % of hover) never saturates; boxes
//! of 1/20 of each axis reach `{V4 < 5.29e-4}` in about 0.23 s of flight (1 s
//! of computing each, 200 generators), boxes of 1/10 in about 0.4 s with 400
//! generators (2.6 s each; with 200 the reduction's wrapping stops the
//! contraction), and boxes of 1/7 (600 generators) and 1/5 (800) do not. At
//! the paper's gains every state of that envelope starts with the rate box
//! active, the QP's pieces switch inside every affordable box, and most
//! enclosures fail within 5 ms.
//! No envelope certificate is built on it yet.
//!
//! **The rate QP.** `y* = S x*`, `x*` the minimiser of
//! `1/2 x^T H x - (B d)^T x` over the box `lo <= x <= hi` that keeps every
//! target inside the limits (`lo = 2 (Omega Omega_min - u) / (tau_m S)`,
//! `hi` likewise): a continuous, piecewise affine function of the
//! parameters `p = (d, lo, hi)`. Its pieces are the 81 active sets (each
//! rotor free, at `lo` or at `hi`); a piece is the minimiser wherever its
//! KKT conditions hold (free rotors inside the box, multipliers
//! `(H x - B d)_i` of the active ones of the right sign). Over a box of
//! parameters `P` the minimiser is enclosed three ways, tightest first:
//! the free rate where the demand is attainable over the box; the one piece whose
//! conditions hold over all of `P`; or, across switches, the value at the
//! middle `p_c` (the hull of every piece not provably violated there) plus
//! the hull of the Jacobians of every piece not provably violated over `P`
//! times `p - p_c` (the minimiser is a continuous selection of those
//! pieces, so along the segment from `p_c` its derivative is one of theirs
//! almost everywhere).

// Matrix and vector products over fixed dimensions read best with their indices.
#![allow(clippy::needless_range_loop)]

use super::saturated::{LagSatPrepared, LagSatProblem};
use super::{LagPrepared, Rotors};
use crate::allocation::QpData;
use crate::study::roa::dual::{Dual, Num, centred};
use crate::study::roa::interval::{Interval, inverse_error};
use crate::study::roa::v2::saturated::qp_of;
use crate::study::roa::zonotope::{Field, IMatrix, StepFailure, Zonotope, step};
use crate::study::roa::{Prepared, RoaError};

/// Parameters of the rate QP: the demand (4), then `lo` (4), then `hi` (4).
const P: usize = 12;

/// An active set of the box QP: bit `i` of `active` for rotor `i` at a
/// bound, bit `i` of `upper` for that bound being `hi`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
struct Piece {
    active: u8,
    upper: u8,
}

/// The 81 pieces.
fn pieces() -> Vec<Piece> {
    let mut out = Vec::with_capacity(81);
    for active in 0u8..16 {
        for upper in 0u8..16 {
            if upper & !active == 0 {
                out.push(Piece { active, upper });
            }
        }
    }
    out
}

/// The box QP of the rate allocation, in scaled rates.
#[derive(Debug, Clone)]
struct RateQp {
    h: [[f64; 4]; 4],
    b: [[f64; 4]; 4],
    /// Per free set (bit `i` for rotor `i` free): the float inverse of
    /// `H_FF` (zero outside `F`) and a bound on each entry's error.
    inv: [([[f64; 4]; 4], f64); 16],
    pieces: Vec<Piece>,
    /// Per piece: the Jacobian of the minimiser in `p`.
    jac: Vec<[[Interval; P]; 4]>,
}

impl RateQp {
    fn new(qp: &QpData) -> Option<Self> {
        if qp.n != 4 {
            return None;
        }
        let h: [[f64; 4]; 4] = std::array::from_fn(|r| std::array::from_fn(|c| qp.h[(r, c)]));
        let b: [[f64; 4]; 4] = std::array::from_fn(|r| std::array::from_fn(|c| qp.b[(r, c)]));
        let mut inv = [([[0.0; 4]; 4], 0.0); 16];
        for (free, slot) in inv.iter_mut().enumerate() {
            let idx: Vec<usize> = (0..4).filter(|i| free >> i & 1 == 1).collect();
            let k = idx.len();
            if k == 0 {
                continue;
            }
            let m = nalgebra::DMatrix::from_fn(k, k, |r, c| h[idx[r]][idx[c]]);
            let r = m.clone().try_inverse()?;
            let err = inverse_error(k, |i, l| r[(i, l)], |l, c| m[(l, c)]).ok()?;
            let mut full = [[0.0; 4]; 4];
            for (a, &i) in idx.iter().enumerate() {
                for (c, &j) in idx.iter().enumerate() {
                    full[i][j] = r[(a, c)];
                }
            }
            *slot = (full, err);
        }
        let mut s = Self { h, b, inv, pieces: pieces(), jac: Vec::new() };
        s.jac = s.pieces.iter().map(|&pc| s.piece_jacobian(pc)).collect();
        Some(s)
    }

    /// `H_FF^-1` of the piece's free set, entrywise enclosed (zero outside `F`).
    fn inverse(&self, pc: Piece) -> [[Interval; 4]; 4] {
        let free = (!pc.active & 15) as usize;
        let (r, e) = self.inv[free];
        std::array::from_fn(|i| {
            std::array::from_fn(|j| {
                if free >> i & 1 == 1 && free >> j & 1 == 1 {
                    Interval::point(r[i][j]) + Interval::new(-e, e)
                } else {
                    Interval::point(0.0)
                }
            })
        })
    }

    /// `d x / d p` of a piece.
    fn piece_jacobian(&self, pc: Piece) -> [[Interval; P]; 4] {
        let hinv = self.inverse(pc);
        let z = Interval::point(0.0);
        let mut dx = [[z; P]; 4];
        for i in 0..4 {
            if pc.active >> i & 1 == 1 {
                let col = if pc.upper >> i & 1 == 1 { 8 + i } else { 4 + i };
                dx[i][col] = Interval::point(1.0);
                continue;
            }
            // x_F = H_FF^-1 (B_F d - H_FA b_A).
            for c in 0..4 {
                let mut s = z;
                for k in 0..4 {
                    s = s + hinv[i][k] * Interval::point(self.b[k][c]);
                }
                dx[i][c] = s;
            }
            for j in 0..4 {
                if pc.active >> j & 1 == 1 {
                    let col = if pc.upper >> j & 1 == 1 { 8 + j } else { 4 + j };
                    let mut s = z;
                    for k in 0..4 {
                        s = s - hinv[i][k] * Interval::point(self.h[k][j]);
                    }
                    dx[i][col] = s;
                }
            }
        }
        dx
    }

    /// The piece's minimiser and the multipliers `(H x - B d)_i` of its
    /// active rotors (zero for the free ones), in any [`Num`].
    fn solve<T: Num>(&self, pc: Piece, d: &[T; 4], lo: &[T; 4], hi: &[T; 4]) -> ([T; 4], [T; 4]) {
        let zero = T::constant(Interval::point(0.0));
        let g: [T; 4] = std::array::from_fn(|i| {
            let mut s = d[0].scale(self.b[i][0]);
            for c in 1..4 {
                s = s + d[c].scale(self.b[i][c]);
            }
            s
        });
        let bound = |i: usize| if pc.upper >> i & 1 == 1 { hi[i] } else { lo[i] };
        let active = |i: usize| pc.active >> i & 1 == 1;
        // rhs_F = g_F - H_FA b_A.
        let rhs: [T; 4] = std::array::from_fn(|i| {
            if active(i) {
                return zero;
            }
            let mut s = g[i];
            for j in 0..4 {
                if active(j) {
                    s = s - bound(j).scale(self.h[i][j]);
                }
            }
            s
        });
        let free = (!pc.active & 15) as usize;
        let (r, e) = self.inv[free];
        let slack = T::unknown_row(&rhs, e);
        let x: [T; 4] = std::array::from_fn(|i| {
            if active(i) {
                return bound(i);
            }
            let mut s = rhs[0].scale(r[i][0]);
            for k in 1..4 {
                s = s + rhs[k].scale(r[i][k]);
            }
            s + slack
        });
        let mu: [T; 4] = std::array::from_fn(|i| {
            if !active(i) {
                return zero;
            }
            let mut s = x[0].scale(self.h[i][0]);
            for k in 1..4 {
                s = s + x[k].scale(self.h[i][k]);
            }
            s - g[i]
        });
        (x, mu)
    }

    /// Whether the piece's KKT conditions are provably violated somewhere
    /// they are all evaluated (`.0`), and whether they provably hold (`.1`).
    fn conditions(&self, pc: Piece, d: &[Interval; 4], lo: &[Interval; 4], hi: &[Interval; 4]) -> (bool, bool) {
        let (x, mu) = self.solve(pc, d, lo, hi);
        let (mut violated, mut holds) = (false, true);
        for i in 0..4 {
            // Each condition as m >= 0.
            let ms: [Interval; 2] = if pc.active >> i & 1 == 0 {
                [x[i] - lo[i], hi[i] - x[i]]
            } else if pc.upper >> i & 1 == 1 {
                [-mu[i], Interval::point(0.0)]
            } else {
                [mu[i], Interval::point(0.0)]
            };
            for m in ms {
                violated |= m.hi < 0.0;
                holds &= m.lo >= 0.0;
            }
        }
        (violated, holds)
    }
}

/// How the rate QP's minimiser is enclosed over a box of states.
#[derive(Debug, Clone)]
enum Mode {
    /// The demand is attainable: the free rate `M^-1 d`.
    Attainable,
    /// One piece is the minimiser over the whole box.
    Piece(Piece),
    /// The value at the parameters `pc` plus the Jacobians' hull times `p - pc`.
    Hull(Box<Hull>),
}

/// The hull enclosure of [`Mode::Hull`].
#[derive(Debug, Clone)]
struct Hull {
    /// The parameters it is taken around.
    pc: [f64; P],
    /// The minimiser there (the hull of every piece not provably violated).
    xc: [Interval; 4],
    /// The hull of the Jacobians of every piece not provably violated over the box.
    k: [[Interval; P]; 4],
}

/// A state's coordinates `(e, z, z3, d)`, `e4`, squared speeds and the rotors' wrench `M u`.
type Coordinates<T> = ([T; 10], T, [T; 4], [T; 4]);

/// The lag-aware closed loop with the rate QP, as a [`Field`] in the state
/// `(e, z, v)`: `e` the vector part of the attitude error, `z = w + k5 e`
/// (rad/s, `w` the body rate), `v = Omega^2 / S` the squared rotor speeds over the QP's scale
/// `S = Omega_max^2`, so that `v_dot = x*`, the QP's scaled rate.
#[derive(Debug, Clone)]
pub struct LagFlow {
    sat: LagSatPrepared,
    lag: LagPrepared,
    qp: RateQp,
    /// `S`.
    scale: f64,
    inv_scale: Interval,
}

/// How a reachability run ended.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Reach {
    /// Every state of the initial set lies in `{V4 < level}` at time `t` (s).
    Reached {
        /// Time (s).
        t: f64,
        /// Steps taken.
        steps: usize,
    },
    /// The enclosure failed at time `t` (s).
    Failed {
        /// Time (s).
        t: f64,
        /// Why.
        why: StepFailure,
    },
    /// The horizon ran out at the last enclosure's `V4` upper bound.
    Horizon {
        /// `V4`'s upper bound over the last enclosure.
        v4_hi: f64,
    },
}

/// A state's parts in any [`Num`]: the rotors' part of the evaluation and
/// the QP's parameters.
struct Parts<T> {
    r: Rotors<T>,
    u: [T; 4],
    q: [T; P],
}

impl LagFlow {
    /// The flow of `problem`'s law, vehicle, motor lag and rate allocation.
    pub fn new(problem: &LagSatProblem) -> Result<Self, RoaError> {
        let sat = problem.prepare()?;
        let lag = problem.lag.prepare()?;
        let qpd = qp_of(&problem.lag.base, &problem.allocator)?;
        let qp = RateQp::new(&qpd)
            .ok_or_else(|| RoaError::Unsupported("the rate QP's free blocks are not provably invertible".into()))?;
        let scale = qpd.scale[0];
        let inv_scale = Interval::point(scale)
            .recip_pos()
            .ok_or_else(|| RoaError::Unsupported("the allocation scale is not finite".into()))?;
        Ok(Self { sat, lag, qp, scale, inv_scale })
    }

    /// The saturated level's problem with its constants (for `V4`).
    pub fn level_set(&self) -> &LagSatPrepared {
        &self.sat
    }

    /// `(e, z, z3, d)` and `e4` of the state `(e, w, v)`, with the rotors' wrench `M u`.
    fn coordinates<T: Num>(&self, x: &[T; 10]) -> Option<Coordinates<T>> {
        let base = &self.lag.p.base;
        let e4 = Prepared::e4(&x[..3])?;
        let ez: [T; 6] = std::array::from_fn(|k| x[k]);
        let tau_des = self.lag.pr.tau_b_of(&ez, e4);
        let u: [T; 4] = std::array::from_fn(|i| x[6 + i].scale(self.scale));
        let wrench: [T; 4] = std::array::from_fn(|r| {
            let mut acc = u[0].scale(base.mixer[r][0]);
            for c in 1..4 {
                acc = acc + u[c].scale(base.mixer[r][c]);
            }
            acc
        });
        let thrust = Interval::new(base.thrust[0], base.thrust[1]);
        let out = std::array::from_fn(|k| match k {
            0..6 => ez[k],
            6..9 => wrench[k - 5] - tau_des[k - 6],
            _ => wrench[0].add_const(-thrust),
        });
        Some((out, e4, u, wrench))
    }

    /// The rotors' part of the evaluation and the QP's parameters at `x`.
    fn parts<T: Num>(&self, x: &[T; 10]) -> Option<Parts<T>> {
        let (c, e4, u, wrench) = self.coordinates(x)?;
        let e = [x[0], x[1], x[2]];
        let w = self.lag.pr.rate(&x[..6]);
        let z = [c[3], c[4], c[5]];
        let s = [c[6], c[7], c[8]];
        let tau_r = [wrench[1], wrench[2], wrench[3]];
        let ev = self.lag.evaluate_at(&e, &z, &s, e4, &w, &tau_r, u, Some(c[9]));
        let r = ev.rotor?;
        let d = [c[9].times(self.lag.neg_inv_tau), r.nu[0], r.nu[1], r.nu[2]];
        // The rate box in scaled rates: 2 (Omega Omega_min - u) / (tau_m S), likewise with Omega_max.
        let lp = &self.lag.p;
        let per = Interval::point(2.0) * -self.lag.neg_inv_tau * self.inv_scale;
        let q = std::array::from_fn(|j| match j {
            0..4 => d[j],
            4..8 => (r.om[j - 4].scale(lp.speed_min) - u[j - 4]).times(per),
            _ => (r.om[j - 8].scale(lp.speed_max) - u[j - 8]).times(per),
        });
        Some(Parts { r, u, q })
    }

    /// The field over `x` with the QP's minimiser enclosed by `mode`.
    fn field<T: Num>(&self, parts: &Parts<T>, mode: &Mode) -> [T; 10] {
        let Parts { r, q, .. } = parts;
        let rate: [T; 4] = match mode {
            Mode::Attainable => r.y.map(|y| y.times(self.inv_scale)),
            Mode::Piece(pc) => {
                let (d, lo, hi) = split(q);
                self.qp.solve(*pc, &d, &lo, &hi).0
            }
            Mode::Hull(hull) => std::array::from_fn(|i| {
                let Hull { pc, xc, k } = hull.as_ref();
                let mut s = T::constant(xc[i]);
                for j in 0..P {
                    s = s + q[j].add_const(Interval::point(-pc[j])).times(k[i][j]);
                }
                s
            }),
        };
        std::array::from_fn(|i| match i {
            0..3 => r.ed[i],
            3..6 => r.wd[i - 3] + r.ed[i - 3].scale(self.lag.p.base.k5),
            _ => rate[i - 6],
        })
    }

    /// The mode over the box `b` (a point where `b`'s bounds meet), or
    /// `None` where its speeds are not provably inside the limits and above
    /// the allocator's floor.
    /// `nat` is the box's natural evaluation; `around`, the evaluations at
    /// its centre `c` and in duals over it, for the mean-value forms (`None`
    /// for a point).
    fn mode(
        &self,
        b: &[Interval; 10],
        nat: &Parts<Interval>,
        around: Option<(&[f64; 10], &Parts<Interval>, &Parts<Dual<10>>)>,
    ) -> Option<Mode> {
        let (mut q, mut u) = (nat.q, nat.u);
        let (mut hi, mut lo, mut om) = (nat.r.hi, nat.r.lo, nat.r.om);
        // The mean-value forms around the box's centre, met with the natural ones.
        if let Some((c, pc, pd)) = around {
            let mv = |fc: Interval, df: &Dual<10>, n: Interval| centred(fc, df, b, c).meet(n);
            q = std::array::from_fn(|j| mv(pc.q[j], &pd.q[j], q[j]));
            u = std::array::from_fn(|i| mv(pc.u[i], &pd.u[i], u[i]));
            hi = std::array::from_fn(|i| mv(pc.r.hi[i], &pd.r.hi[i], hi[i]));
            lo = std::array::from_fn(|i| mv(pc.r.lo[i], &pd.r.lo[i], lo[i]));
            om = std::array::from_fn(|i| mv(pc.r.om[i], &pd.r.om[i], om[i]));
        }
        let base = &self.lag.p.base;
        if u.iter().any(|u| u.lo < base.u_min || u.hi > base.u_max) || om.iter().any(|o| o.lo < self.lag.floor) {
            return None;
        }
        if (0..4).all(|i| hi[i].lo >= 0.0 && lo[i].lo >= 0.0) {
            return Some(Mode::Attainable);
        }
        let (d, lo, hi) = split(&q);
        let mut candidates = Vec::new();
        for (n, &pc) in self.qp.pieces.iter().enumerate() {
            let (violated, holds) = self.qp.conditions(pc, &d, &lo, &hi);
            if holds {
                return Some(Mode::Piece(pc));
            }
            if !violated {
                candidates.push(n);
            }
        }
        let pc: [f64; P] = q.map(|v| v.mid());
        let qc = pc.map(Interval::point);
        let (dc, loc, hic) = split(&qc);
        let mut xc: Option<[Interval; 4]> = None;
        for &n in &candidates {
            let piece = self.qp.pieces[n];
            if self.qp.conditions(piece, &dc, &loc, &hic).0 {
                continue;
            }
            let (xv, _) = self.qp.solve(piece, &dc, &loc, &hic);
            xc = Some(match xc {
                None => xv,
                Some(h) => std::array::from_fn(|i| h[i].hull(xv[i])),
            });
        }
        let xc = xc?;
        let mut k = self.qp.jac[candidates[0]];
        for &n in &candidates[1..] {
            let j = &self.qp.jac[n];
            for i in 0..4 {
                for c in 0..P {
                    k[i][c] = k[i][c].hull(j[i][c]);
                }
            }
        }
        Some(Mode::Hull(Box::new(Hull { pc, xc, k })))
    }

    /// An upper bound of `V4` over the zonotope: the zonotope mapped to
    /// `(e, z, z3, d)` by the mean-value form around its centre, its hull
    /// there, and `V4` over that box.
    pub fn v4_hi(&self, z: &Zonotope<10>) -> f64 {
        let hull = z.hull();
        let Some((cc, ..)) = self.coordinates(&z.c.map(Interval::point)) else { return f64::INFINITY };
        let duals: [Dual<10>; 10] = std::array::from_fn(|k| Dual::variable(hull[k], k));
        let Some((cd, ..)) = self.coordinates(&duals) else { return f64::INFINITY };
        let b: [Interval; 10] = std::array::from_fn(|i| {
            let mut s = cc[i];
            for g in &z.g {
                let mut dot = Interval::point(0.0);
                for k in 0..10 {
                    dot = dot + cd[i].g[k] * Interval::point(g[k]);
                }
                s = s + Interval::new(-dot.mag(), dot.mag());
            }
            s
        });
        self.sat.v4(&b).hi
    }

    /// Fly the zonotope `z0` (in `(e, z, v)`) with steps of `h` s until
    /// it lies in `{V4 < level}`, for at most `horizon` s (at most a million
    /// steps); refused before any step where `h` or `horizon` is not a
    /// positive finite number of seconds or asks for more steps.
    pub fn reach(
        &self,
        z0: &Zonotope<10>,
        h: f64,
        horizon: f64,
        level: f64,
        max_gens: usize,
    ) -> Result<Reach, RoaError> {
        let steps = horizon / h;
        if !(h.is_finite() && h > 0.0 && horizon.is_finite() && horizon > 0.0 && steps <= 1e6) {
            return Err(RoaError::Unsupported(format!(
                "a step of {h} s over a horizon of {horizon} s: both must be finite and > 0, with at most 1e6 steps"
            )));
        }
        let mut z = z0.clone();
        let n = steps.ceil() as usize;
        let mut v4_hi = f64::INFINITY;
        for k in 0..n {
            v4_hi = self.v4_hi(&z);
            if v4_hi < level {
                return Ok(Reach::Reached { t: k as f64 * h, steps: k });
            }
            match step(self, &z, h, max_gens) {
                Ok((next, _)) => z = next,
                Err(why) => return Ok(Reach::Failed { t: k as f64 * h, why }),
            }
        }
        Ok(Reach::Horizon { v4_hi })
    }

    /// The states with attitude error vector in `e`, body rates in `w`
    /// (rad/s) and rotor speeds in `omega` (rad/s), as a zonotope in
    /// `(e, z, v)`: `z = w + k5 e` is linear in them, `v = Omega^2 / S`
    /// monotone in each speed.
    pub fn initial(&self, e: &[Interval; 3], w: &[Interval; 3], omega: &[Interval; 4]) -> Zonotope<10> {
        let k5 = self.lag.p.base.k5;
        let v = omega.map(|o| o.sqr() * self.inv_scale);
        let mid = |x: Interval| x.mid();
        let rad = |x: Interval| (x - Interval::point(x.mid())).mag();
        let mut c = [0.0; 10];
        let mut g: Vec<[f64; 10]> = Vec::new();
        let mut err = [0.0f64; 10];
        for k in 0..3 {
            c[k] = mid(e[k]);
            // z_k = w_k + k5 e_k at the centres, its rounding to the error box.
            let zc = Interval::point(mid(w[k])) + Interval::point(k5) * Interval::point(c[k]);
            c[3 + k] = zc.mid();
            err[3 + k] = rad(zc);
            let re = rad(e[k]);
            let kz = Interval::point(k5) * Interval::point(re);
            let mut ge = [0.0; 10];
            ge[k] = re;
            ge[3 + k] = kz.mid();
            err[3 + k] = (Interval::point(err[3 + k]) + Interval::point(rad(kz))).hi;
            g.push(ge);
            let mut gw = [0.0; 10];
            gw[3 + k] = rad(w[k]);
            g.push(gw);
        }
        for i in 0..4 {
            c[6 + i] = mid(v[i]);
            let mut gv = [0.0; 10];
            gv[6 + i] = rad(v[i]);
            g.push(gv);
        }
        for i in 0..10 {
            if err[i] > 0.0 {
                g.push(std::array::from_fn(|j| if j == i { err[i] } else { 0.0 }));
            }
        }
        Zonotope { c, g }
    }
}

fn split<T: Copy>(q: &[T; P]) -> ([T; 4], [T; 4], [T; 4]) {
    (std::array::from_fn(|i| q[i]), std::array::from_fn(|i| q[4 + i]), std::array::from_fn(|i| q[8 + i]))
}

impl Field<10> for LagFlow {
    fn at_point(&self, x: &[f64; 10]) -> Option<([Interval; 10], [[f64; 10]; 10])> {
        let b = x.map(Interval::point);
        let nat = self.parts(&b)?;
        let mode = self.mode(&b, &nat, None)?;
        let duals: [Dual<10>; 10] = std::array::from_fn(|k| Dual::variable(b[k], k));
        let j = self.field(&self.parts(&duals)?, &mode);
        Some((self.field(&nat, &mode), std::array::from_fn(|i| std::array::from_fn(|k| j[i].g[k].mid()))))
    }

    fn over_box(&self, b: &[Interval; 10]) -> Option<([Interval; 10], IMatrix<10>)> {
        // Each evaluation once: the mode and the field read the same parts.
        let nat = self.parts(b)?;
        let c = b.map(|v| v.mid());
        let at_c = self.parts(&c.map(Interval::point))?;
        let duals: [Dual<10>; 10] = std::array::from_fn(|k| Dual::variable(b[k], k));
        let over = self.parts(&duals)?;
        let mode = self.mode(b, &nat, Some((&c, &at_c, &over)))?;
        let (fn_, fc, j) = (self.field(&nat, &mode), self.field(&at_c, &mode), self.field(&over, &mode));
        let f = std::array::from_fn(|i| {
            let mut s = fc[i];
            for k in 0..10 {
                s = s + j[i].g[k] * (b[k] - Interval::point(c[k]));
            }
            s.meet(fn_[i])
        });
        Some((f, std::array::from_fn(|i| j[i].g)))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::allocation::{Allocator, RotorVector, Wrench};
    use crate::control::{AttitudeCommand, AttitudeController, AttitudeInput, AttitudeLaw, LawKind};
    use crate::params::{Override, Scenario};
    use crate::quat::Quat;
    use crate::study::roa::v3::DEFAULT_BETA;
    use nalgebra::{Matrix3, Vector3};

    fn rotors(v: &[f64; 4]) -> RotorVector {
        let mut r = RotorVector::zeros();
        for i in 0..4 {
            r[i] = v[i];
        }
        r
    }

    fn flow_of(sc: &Scenario) -> LagFlow {
        LagFlow::new(&LagSatProblem::of(sc, None, DEFAULT_BETA).unwrap()).unwrap()
    }

    fn lag_scenario(gains: &[Override]) -> Scenario {
        let mut o = vec![Override::Law(LawKind::LagAware)];
        o.extend_from_slice(gains);
        Scenario::paper().with(&o).unwrap()
    }

    /// At random parameters, the pieces not provably violated hold the
    /// exact solver's minimiser of the same box QP.
    #[test]
    fn the_pieces_hold_the_solvers_minimiser() {
        let flow = flow_of(&lag_scenario(&[]));
        let Allocator::Exact(mut solver) = flow.sat.allocator() else { panic!("the exact solver") };
        let mut seed = 5u64;
        let mut next = || {
            seed = crate::sim::seed::splitmix64(seed);
            (seed >> 11) as f64 / (1u64 << 53) as f64
        };
        let mut constrained = 0;
        for _ in 0..2000 {
            let d = [300.0 * (next() - 0.5), 600.0 * (next() - 0.5), 600.0 * (next() - 0.5), 200.0 * (next() - 0.5)];
            let lo: [f64; 4] = std::array::from_fn(|_| -40.0 * next());
            let hi: [f64; 4] = std::array::from_fn(|_| 40.0 * next());
            let x = solver.solve_scaled_within(&Wrench::new(d[0], d[1], d[2], d[3]), &rotors(&lo), &rotors(&hi));
            let (di, loi, hii) = (d.map(Interval::point), lo.map(Interval::point), hi.map(Interval::point));
            let mut hull: Option<[Interval; 4]> = None;
            for &pc in &flow.qp.pieces {
                if flow.qp.conditions(pc, &di, &loi, &hii).0 {
                    continue;
                }
                constrained += usize::from(pc.active != 0);
                let (xv, _) = flow.qp.solve(pc, &di, &loi, &hii);
                hull = Some(hull.map_or(xv, |h| std::array::from_fn(|i| h[i].hull(xv[i]))));
            }
            let hull = hull.expect("some piece is the minimiser");
            for i in 0..4 {
                let tol = 1e-7 * (1.0 + x[i].abs());
                assert!(
                    hull[i].lo - tol <= x[i] && x[i] <= hull[i].hi + tol,
                    "rotor {i}: {} outside {:?}",
                    x[i],
                    hull[i]
                );
            }
        }
        assert!(constrained > 1000, "the draws rarely saturate: {constrained}");
    }

    /// The lag-aware loop in floats, independently of the enclosures: the
    /// law's own command (generated code), the real rate allocation and the
    /// first-order rotors, flown by RK4.
    struct FloatLoop {
        law: AttitudeLaw,
        alloc: Allocator,
        mixer: crate::allocation::geometry::MixerMatrix,
        j: Matrix3<f64>,
        jinv: Matrix3<f64>,
        thrust: f64,
        tau_m: f64,
    }

    impl FloatLoop {
        fn new(sc: &Scenario) -> Self {
            let v = sc.vehicle();
            // The scenario's own law (its gains, nominal inertia, rotors and tau_m).
            let law = sc.attitude_law();
            let alloc = Allocator::from_params(sc.allocation(), &v.geometry, v.speed_min, v.speed_max).unwrap();
            Self {
                law,
                alloc,
                mixer: *v.geometry.mixer_f64(),
                j: v.inertia,
                jinv: v.inertia.try_inverse().unwrap(),
                thrust: v.mass * v.gravity,
                tau_m: v.tau_m,
            }
        }

        /// `(q, w, Omega)` as 11 numbers, and its derivative.
        fn rate(&mut self, x: &[f64; 11]) -> [f64; 11] {
            let q = Quat::new(x[0], x[1], x[2], x[3]);
            let w = Vector3::new(x[4], x[5], x[6]);
            let om = rotors(&[x[7], x[8], x[9], x[10]]);
            let input = AttitudeInput {
                t: 0.0,
                q_b: q,
                w,
                q_d: crate::quat::identity(),
                thrust: self.thrust,
                rotor_speeds: om,
                rates: None,
            };
            let AttitudeCommand::WrenchRate { torque_rate, .. } = self.law.command(&input) else {
                panic!("a rate law")
            };
            let wr = self.mixer * om.component_mul(&om);
            let demand = Wrench::new((self.thrust - wr[0]) / self.tau_m, torque_rate.x, torque_rate.y, torque_rate.z);
            let ra = self.alloc.allocate_rate(&demand, &om, self.tau_m).unwrap();
            let omd = (ra.targets - om) / self.tau_m;
            let wd = self.jinv * (Vector3::new(wr[1], wr[2], wr[3]) - w.cross(&(self.j * w)));
            let qd = crate::quat::kinematics(&q, &w);
            [qd[0], qd[1], qd[2], qd[3], wd.x, wd.y, wd.z, omd[0], omd[1], omd[2], omd[3]]
        }

        fn fly(&mut self, x: &mut [f64; 11], t: f64, n: usize) {
            let h = t / n as f64;
            for _ in 0..n {
                let k1 = self.rate(x);
                let at =
                    |x: &[f64; 11], k: &[f64; 11], s: f64| -> [f64; 11] { std::array::from_fn(|i| x[i] + s * k[i]) };
                let k2 = self.rate(&at(x, &k1, 0.5 * h));
                let k3 = self.rate(&at(x, &k2, 0.5 * h));
                let k4 = self.rate(&at(x, &k3, h));
                for i in 0..11 {
                    x[i] += h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]);
                }
            }
        }
    }

    /// The corner box `(e, w)` of `{deg, rate}` of relative size `frac`, rotors within `band` of hover.
    fn corner(deg: f64, rate: f64, frac: f64, band: f64, hover: f64) -> ([Interval; 3], [Interval; 3], [Interval; 4]) {
        let ec = (deg.to_radians() / 2.0).sin() / 3f64.sqrt();
        let iv = |m: f64| Interval::new(m * (1.0 - 2.0 * frac), m);
        ([iv(ec); 3], [iv(rate); 3], [Interval::new(hover * (1.0 - band), hover * (1.0 + band)); 4])
    }

    /// States of an initial box, flown in floats, stay inside every step's
    /// enclosure: through the rotors' saturated phase (the paper's gains,
    /// where the rate QP's pieces and their hull carry the steps) and
    /// through the attainable flow (gentler gains).
    #[test]
    fn the_enclosures_hold_flown_states() {
        let gentle = [Override::K5(17.88), Override::K6(2.158), Override::K7(27.5), Override::Gamma(0.465)];
        for (gains, frac, h, steps) in [(&[][..], 0.02, 1e-4, 12), (&gentle[..], 0.05, 2e-4, 150)] {
            let sc = lag_scenario(gains);
            let flow = flow_of(&sc);
            let mut fl = FloatLoop::new(&sc);
            let k5 = sc.attitude().k5;
            let (e, w, om) = corner(5.0, 0.2, frac, 0.01, sc.vehicle().hover_speed());
            let mut z = flow.initial(&e, &w, &om);
            let mut seed = 3u64;
            let mut next = || {
                seed = crate::sim::seed::splitmix64(seed);
                (seed >> 11) as f64 / (1u64 << 53) as f64
            };
            let mut states: Vec<[f64; 11]> = (0..12)
                .map(|k| {
                    let mut pick = |b: Interval, k: usize, i: usize| {
                        let t = if k < 8 { f64::from(u8::from(k >> (i % 3) & 1 == 1)) } else { next() };
                        b.lo + t * (b.hi - b.lo)
                    };
                    let ev: [f64; 3] = std::array::from_fn(|i| pick(e[i], k, i));
                    let e4 = (1.0 - ev.iter().map(|x| x * x).sum::<f64>()).sqrt();
                    let mut x = [ev[0], ev[1], ev[2], e4, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0];
                    for i in 0..3 {
                        x[4 + i] = pick(w[i], k, i + 1);
                    }
                    for i in 0..4 {
                        x[7 + i] = pick(om[i], k, i);
                    }
                    x
                })
                .collect();
            for step_k in 0..steps {
                z = step(&flow, &z, h, 200).unwrap_or_else(|f| panic!("step {step_k}: {f:?}")).0;
                let hull = z.hull();
                for x in states.iter_mut() {
                    fl.fly(x, h, 20);
                    let mut s = [0.0; 10];
                    for i in 0..3 {
                        s[i] = x[i];
                        s[3 + i] = x[4 + i] + k5 * x[i];
                    }
                    for i in 0..4 {
                        s[6 + i] = x[7 + i] * x[7 + i] / flow.scale;
                    }
                    for i in 0..10 {
                        let slack = 1e-9 + 1e-6 * hull[i].width();
                        assert!(
                            hull[i].lo - slack <= s[i] && s[i] <= hull[i].hi + slack,
                            "gains {gains:?}, step {step_k}, coordinate {i}: {} outside {:?}",
                            s[i],
                            hull[i]
                        );
                    }
                }
            }
        }
    }

    /// With gentler gains the attainable flow carries a corner box of
    /// `{5 deg, 0.2 rad/s}` (a twentieth of each axis, rotors within 1 %
    /// of hover) into the certified `{V4 < c*_sat}`.
    #[test]
    fn a_corner_box_reaches_the_certified_level() {
        let gentle = [Override::K5(17.88), Override::K6(2.158), Override::K7(27.5), Override::Gamma(0.465)];
        let sc = lag_scenario(&gentle);
        let problem = LagSatProblem::of(&sc, None, DEFAULT_BETA).unwrap();
        let settings = crate::study::roa::bnb::SearchSettings { rel_gap: 0.01, max_boxes: 200_000 };
        let level = super::super::certify_lag_sat(&problem, 1.0, &settings).unwrap().certificate.level;
        let flow = LagFlow::new(&problem).unwrap();
        let (e, w, om) = corner(5.0, 0.2, 0.025, 0.01, sc.vehicle().hover_speed());
        let r = flow.reach(&flow.initial(&e, &w, &om), 2e-4, 0.4, level, 200).unwrap();
        assert!(matches!(r, Reach::Reached { .. }), "{r:?} (level {level:e})");
        // Steps that are not positive finite seconds are refused before any work.
        for (h, t) in [(0.0, 0.4), (-1e-4, 0.4), (f64::NAN, 0.4), (2e-4, f64::INFINITY), (1e-9, 10.0)] {
            assert!(flow.reach(&flow.initial(&e, &w, &om), h, t, level, 200).is_err(), "h {h}, horizon {t}");
        }
    }
}
