//! A certified region of attraction of the corrected law under rotor
//! saturation (`quadstep roa`).
//!
//! **Theorem** (reports/derivation.md, step C5). With `q_d` constant (by
//! symmetry the reference attitude `[0 0 0 1]`), the sign of `q_d` chosen so
//! that `e4 >= 0`, no motor lag, no noise and the exact model, the corrected
//! law's torque `tau_b` gives `V2_dot = -k5/2 |eps|^2 - k6 |z2|^2` wherever
//! the rotors can deliver it. If every state with `V2 < c` commands an
//! attainable torque, the set `{V2 < c}` is forward invariant (V2 cannot rise
//! inside it) and every trajectory that starts in it converges to the
//! equilibrium. `c*_free` is a certified lower bound of the largest such `c`.
//!
//! **State.** `x = (e, w)`: `e` the vector part of the attitude error
//! quaternion (`e4 = +sqrt(1 - |e|^2)`), `w` the body rate (rad/s). Then
//! `eps = e`, `V1 = 1 - e4`, `z2 = w + k5 e`, `V2 = V1 + 1/2 z2^T J z2`,
//! `e_dot = 1/2 (e4 w + e x w)` and
//! `tau_b = w x Jw - (1/2 + k5 k6) e - k6 w - k5 J e_dot` (eq. 33, corrected).
//!
//! **Attainable.** With 4 rotors the mixer `M` is square and invertible, so
//! the squared speeds that give thrust `f` and torque `tau` are
//! `u = M^-1 [f; tau]`; the torque is attainable exactly when every
//! `u_i` is in `[Omega_min^2, Omega_max^2]`. The thrust is the hover thrust
//! (or every thrust of a stated range).
//!
//! **Method.** Branch and bound over boxes of `x` in interval arithmetic with
//! outward rounding ([`interval`]): a box is a leaf when it lies outside the
//! unit ball of `e`, when every state in it is proved to command an
//! attainable torque, or when `V2 >= c` is proved on it. The search keeps the
//! lowest `V2` at a box centre whose torque is unattainable (an upper bound
//! of the true level) and splits the boxes of lowest `V2` bound first. The
//! partition is written as a [`Certificate`] that [`check`] re-verifies box
//! by box without trusting the search.

pub mod campaign;
pub mod interval;
pub mod sampled;
pub mod saturated;

use std::cmp::Ordering;
use std::collections::BinaryHeap;

use serde::{Deserialize, Serialize};

use interval::Interval;

use super::StudyError;
use crate::params::Scenario;

/// A box of states in the coordinates `(e1, e2, e3, z1, z2, z3)`, with
/// `z = z2 = w + k5 e` (rad/s): V2 separates in them, so its bounds are tight
/// and the level set is nearly a box.
pub type StateBox = [Interval; 6];

/// What is certified about a region.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RoaProblem {
    /// k5 of the corrected law.
    pub k5: f64,
    /// k6.
    pub k6: f64,
    /// Inertia `[xx, yy, zz, xy, xz, yz]` (kg m^2), as the law uses it.
    pub j: [f64; 6],
    /// Thrust range (N) over which attainability must hold.
    pub thrust: [f64; 2],
    /// Lowest squared rotor speed (rad^2/s^2), rounded up.
    pub u_min: f64,
    /// Highest squared rotor speed (rad^2/s^2), rounded down.
    pub u_max: f64,
    /// The mixer `[f; tau] = M u` (rows thrust, tau_x, tau_y, tau_z).
    pub mixer: [[f64; 4]; 4],
}

/// The problem with its derived constants.
#[derive(Debug, Clone)]
pub struct Prepared {
    p: RoaProblem,
    /// A float inverse of the mixer.
    minv: [[f64; 4]; 4],
    /// A rigorous bound on every entry of `M^-1 - minv`.
    minv_err: f64,
    /// A rigorous lower bound of J's smallest eigenvalue (Gershgorin).
    lam_min: f64,
}

/// Why a region cannot be certified for a scenario, or a certificate is refused.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum RoaError {
    /// The vehicle or the law is outside what the method covers.
    #[error("{0}")]
    Unsupported(String),
    /// A certificate does not hold.
    #[error("certificate refused: {0}")]
    Refused(String),
}

impl From<RoaError> for StudyError {
    fn from(e: RoaError) -> Self {
        StudyError::Search(e.to_string())
    }
}

impl RoaProblem {
    /// The corrected law at `scenario`'s gains and vehicle, at hover thrust
    /// (`m g`) or over `thrust` (N).
    pub fn of(scenario: &Scenario, thrust: Option<[f64; 2]>) -> Result<Self, RoaError> {
        let v = scenario.vehicle();
        if v.geometry.len() != 4 {
            return Err(RoaError::Unsupported(format!(
                "the certified region needs a square mixer: 4 rotors, this vehicle has {}",
                v.geometry.len()
            )));
        }
        let m = v.geometry.mixer_f64();
        let mut mixer = [[0.0; 4]; 4];
        for (r, row) in mixer.iter_mut().enumerate() {
            for (c, x) in row.iter_mut().enumerate() {
                *x = m[(r, c)];
            }
        }
        let jm = v.inertia;
        let j = [jm[(0, 0)], jm[(1, 1)], jm[(2, 2)], jm[(0, 1)], jm[(0, 2)], jm[(1, 2)]];
        let hover = v.mass * v.gravity;
        let thrust = thrust.unwrap_or([hover, hover]);
        let a = scenario.attitude();
        Ok(Self {
            k5: a.k5,
            k6: a.k6,
            j,
            thrust,
            u_min: (v.speed_min * v.speed_min).next_up(),
            u_max: (v.speed_max * v.speed_max).next_down(),
            mixer,
        })
    }

    /// Check the values and derive the constants.
    pub fn prepare(&self) -> Result<Prepared, RoaError> {
        let bad = |m: String| Err(RoaError::Unsupported(m));
        let finite = [self.k5, self.k6, self.thrust[0], self.thrust[1], self.u_min, self.u_max]
            .iter()
            .chain(self.j.iter())
            .chain(self.mixer.iter().flatten())
            .all(|x| x.is_finite());
        if !finite || self.k5 <= 0.0 || self.k6 <= 0.0 {
            return bad("k5, k6, J, the thrust, the speed limits and the mixer must be finite, k5 and k6 > 0".into());
        }
        if !(self.thrust[0] <= self.thrust[1] && self.u_min >= 0.0 && self.u_min < self.u_max) {
            return bad(format!(
                "thrust [{}, {}] N and squared speeds [{}, {}]: need lo <= hi and 0 <= u_min < u_max",
                self.thrust[0], self.thrust[1], self.u_min, self.u_max
            ));
        }
        // Gershgorin: every eigenvalue of J is at least J_ii - sum |J_ik| for some i.
        let [xx, yy, zz, xy, xz, yz] = self.j.map(Interval::point);
        let abs = |x: Interval| Interval::point(x.mag());
        let rows = [xx - abs(xy) - abs(xz), yy - abs(xy) - abs(yz), zz - abs(xz) - abs(yz)];
        let lam_min = rows.iter().map(|r| r.lo).fold(f64::INFINITY, f64::min);
        if lam_min <= 0.0 {
            return bad("J must be diagonally dominant with a positive diagonal (Gershgorin bound > 0)".into());
        }
        let mm = nalgebra::Matrix4::from_fn(|r, c| self.mixer[r][c]);
        let inv = mm.try_inverse().ok_or_else(|| RoaError::Unsupported("the mixer is singular".into()))?;
        let mut minv = [[0.0; 4]; 4];
        for (r, row) in minv.iter_mut().enumerate() {
            for (c, x) in row.iter_mut().enumerate() {
                *x = inv[(r, c)];
            }
        }
        // beta >= ||I - minv M||_inf, in interval arithmetic.
        let mut beta: f64 = 0.0;
        for (r, minv_r) in minv.iter().enumerate() {
            let mut row = Interval::point(0.0);
            for c in 0..4 {
                let mut s = Interval::point(if r == c { 1.0 } else { 0.0 });
                for (k, m) in minv_r.iter().enumerate() {
                    s = s - Interval::point(*m) * Interval::point(self.mixer[k][c]);
                }
                row = row + Interval::point(s.mag());
            }
            beta = beta.max(row.hi);
        }
        if beta >= 0.5 {
            return bad(format!("the mixer is too ill-conditioned for a certified inverse (residual {beta:e})"));
        }
        // ||M^-1 - minv||_inf <= beta ||minv||_inf / (1 - beta), which bounds every entry.
        let norm = minv.iter().map(|r| r.iter().map(|x| x.abs()).sum::<f64>()).fold(0.0, f64::max);
        let minv_err = (Interval::point(beta) * Interval::point(norm) * Interval::point(2.0)).hi;
        Ok(Prepared { p: self.clone(), minv, minv_err, lam_min })
    }
}

/// What a leaf of the partition proves.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[repr(u8)]
pub enum Claim {
    /// No state in the box: every point has `|e| > 1`.
    Outside,
    /// Every state in the box commands an attainable torque.
    Attainable,
    /// `V2 >= level` everywhere in the box.
    Level,
    /// `V2_dot < 0` everywhere in the box with the allocated torque (c*_sat only).
    Decreasing,
}

impl Prepared {
    /// The problem.
    pub fn problem(&self) -> &RoaProblem {
        &self.p
    }

    /// `|e|^2` over the box.
    fn e_sq(b: &StateBox) -> Interval {
        b[0].sqr() + b[1].sqr() + b[2].sqr()
    }

    /// `e4 = sqrt(1 - |e|^2)` over the part of the box inside the unit ball.
    fn e4(b: &StateBox) -> Interval {
        (Interval::point(1.0) - Self::e_sq(b)).sqrt_nonneg()
    }

    fn jmul(&self, v: &[Interval; 3]) -> [Interval; 3] {
        let [xx, yy, zz, xy, xz, yz] = self.p.j;
        [
            v[0].scale(xx) + v[1].scale(xy) + v[2].scale(xz),
            v[0].scale(xy) + v[1].scale(yy) + v[2].scale(yz),
            v[0].scale(xz) + v[1].scale(yz) + v[2].scale(zz),
        ]
    }

    /// The body rate `w = z - k5 e` over the box.
    fn rate(&self, b: &StateBox) -> [Interval; 3] {
        let k5 = self.p.k5;
        [b[3] - b[0].scale(k5), b[4] - b[1].scale(k5), b[5] - b[2].scale(k5)]
    }

    /// `V2` over the box.
    pub fn v2(&self, b: &StateBox) -> Interval {
        let z = [b[3], b[4], b[5]];
        let [xx, yy, zz, xy, xz, yz] = self.p.j;
        let quad = z[0].sqr().scale(xx)
            + z[1].sqr().scale(yy)
            + z[2].sqr().scale(zz)
            + (z[0] * z[1]).scale(2.0 * xy)
            + (z[0] * z[2]).scale(2.0 * xz)
            + (z[1] * z[2]).scale(2.0 * yz);
        (Interval::point(1.0) - Self::e4(b)) + quad.scale(0.5)
    }

    /// The corrected law's torque over the box.
    pub fn tau_b(&self, b: &StateBox) -> [Interval; 3] {
        let (k5, k6) = (self.p.k5, self.p.k6);
        let e = [b[0], b[1], b[2]];
        let w = self.rate(b);
        let e4 = Self::e4(b);
        let cross = |a: &[Interval; 3], c: &[Interval; 3]| {
            [a[1] * c[2] - a[2] * c[1], a[2] * c[0] - a[0] * c[2], a[0] * c[1] - a[1] * c[0]]
        };
        let jw = self.jmul(&w);
        let wxjw = cross(&w, &jw);
        let exw = cross(&e, &w);
        let ed = [0, 1, 2].map(|i| (e4 * w[i] + exw[i]).scale(0.5));
        let jed = self.jmul(&ed);
        // The constant 1/2 + k5 k6 is a float product: enclose it.
        let gi = Interval::point(0.5) + Interval::point(k5) * Interval::point(k6);
        [0, 1, 2].map(|i| wxjw[i] - gi * e[i] - w[i].scale(k6) - jed[i].scale(k5))
    }

    /// The widening for the float inverse of the mixer: `|M^-1 - minv| |d|`,
    /// with `|d|` bounded over every demand of the box.
    fn slack(&self, tau: &[Interval; 3]) -> f64 {
        let d = [Interval::new(self.p.thrust[0], self.p.thrust[1]), tau[0], tau[1], tau[2]];
        let dmax: f64 = d.iter().map(|x| x.mag()).fold(0.0, |a, b| (Interval::point(a) + Interval::point(b)).hi);
        (Interval::point(self.minv_err) * Interval::point(dmax)).hi
    }

    /// The squared rotor speeds `M^-1 [f; tau]` over the box (every thrust of the range).
    pub fn rotor_u(&self, tau: &[Interval; 3]) -> [Interval; 4] {
        let d = [Interval::new(self.p.thrust[0], self.p.thrust[1]), tau[0], tau[1], tau[2]];
        let slack = self.slack(tau);
        [0, 1, 2, 3].map(|r| {
            let mut s = Interval::point(0.0);
            for (c, dc) in d.iter().enumerate() {
                s = s + *dc * Interval::point(self.minv[r][c]);
            }
            s + Interval::new(-slack, slack)
        })
    }

    /// d tau_b / d (e, z) over the box (3 x 6: columns e1..e3, z1..z3), or
    /// `None` where the box reaches `|e| = 1` (e4's derivative is unbounded there).
    fn tau_jacobian(&self, b: &StateBox) -> Option<[[Interval; 6]; 3]> {
        let (k5, k6) = (self.p.k5, self.p.k6);
        let p = Interval::point;
        let e = [b[0], b[1], b[2]];
        let w = self.rate(b);
        let e4 = Self::e4(b);
        let inv_e4 = e4.recip_pos()?;
        let cross = |a: &[Interval; 3], c: &[Interval; 3]| {
            [a[1] * c[2] - a[2] * c[1], a[2] * c[0] - a[0] * c[2], a[0] * c[1] - a[1] * c[0]]
        };
        let unit = |k: usize| [0, 1, 2].map(|i| p(if i == k { 1.0 } else { 0.0 }));
        let jw = self.jmul(&w);
        let gi = p(0.5) + p(k5) * p(k6);
        let mut jac = [[p(0.0); 6]; 3];
        for k in 0..3 {
            let uk = unit(k);
            // e_k: d e4 / d e_k = -e_k / e4.
            let de4 = -(e[k] * inv_e4);
            let uxw = cross(&uk, &w);
            let ded = [0, 1, 2].map(|i| (de4 * w[i] + uxw[i]).scale(0.5));
            let jded = self.jmul(&ded);
            for i in 0..3 {
                jac[i][k] = -(gi * uk[i]) - jded[i].scale(k5);
            }
            // w_k.
            let ju = self.jmul(&uk);
            let a = cross(&uk, &jw);
            let c = cross(&w, &ju);
            let exu = cross(&e, &uk);
            let dedw = [0, 1, 2].map(|i| (e4 * uk[i] + exu[i]).scale(0.5));
            let jdedw = self.jmul(&dedw);
            for i in 0..3 {
                jac[i][3 + k] = a[i] + c[i] - uk[i].scale(k6) - jdedw[i].scale(k5);
            }
        }
        // Columns in (e, w) so far; in (e, z) with w = z - k5 e: d/de|z = d/de|w - k5 d/dw.
        for row in jac.iter_mut() {
            for k in 0..3 {
                row[k] = row[k] - row[3 + k].scale(k5);
            }
        }
        Some(jac)
    }

    /// The squared rotor speeds over the box by the mean-value form around
    /// the box centre (second-order tight), or `None` where it does not apply.
    fn rotor_u_centred(&self, b: &StateBox, slack: f64) -> Option<[Interval; 4]> {
        let jac = self.tau_jacobian(b)?;
        let c = b.map(|x| Interval::point(x.mid()));
        if Self::e_sq(&c).hi >= 1.0 {
            return None;
        }
        let tc = self.tau_b(&c);
        let d = [Interval::new(self.p.thrust[0], self.p.thrust[1]), tc[0], tc[1], tc[2]];
        let dx: [Interval; 6] = [0, 1, 2, 3, 4, 5].map(|k| b[k] - c[k]);
        Some([0, 1, 2, 3].map(|r| {
            let mut s = Interval::point(0.0);
            for (col, dc) in d.iter().enumerate() {
                s = s + *dc * Interval::point(self.minv[r][col]);
            }
            for (k, dxk) in dx.iter().enumerate() {
                let mut g = Interval::point(0.0);
                for (j, row) in jac.iter().enumerate() {
                    g = g + row[k] * Interval::point(self.minv[r][1 + j]);
                }
                s = s + g * *dxk;
            }
            s + Interval::new(-slack, slack)
        }))
    }

    /// What can be proved of box `b` at level `level` (`None`: nothing yet).
    pub fn classify(&self, b: &StateBox, level: f64) -> Option<Claim> {
        if Self::e_sq(b).lo > 1.0 {
            return Some(Claim::Outside);
        }
        let tau = self.tau_b(b);
        let inside = |u: &[Interval; 4]| u.iter().all(|x| x.lo >= self.p.u_min && x.hi <= self.p.u_max);
        let u = self.rotor_u(&tau);
        if inside(&u) {
            return Some(Claim::Attainable);
        }
        if let Some(uc) = self.rotor_u_centred(b, self.slack(&tau))
            && inside(&[0, 1, 2, 3].map(|r| u[r].meet(uc[r])))
        {
            return Some(Claim::Attainable);
        }
        if self.v2(b).lo >= level {
            return Some(Claim::Level);
        }
        None
    }

    /// The box coordinates `(e, z)` of the state `(e, w)`.
    pub fn coordinates(&self, x: &[f64; 6]) -> [f64; 6] {
        let k5 = self.p.k5;
        [x[0], x[1], x[2], x[3] + k5 * x[0], x[4] + k5 * x[1], x[5] + k5 * x[2]]
    }

    /// The state `(e, w)` at the centre of box `b` (in `(e, z)`).
    pub fn state_at_centre(&self, b: &StateBox) -> [f64; 6] {
        let c = b.map(|x| x.mid());
        let k5 = self.p.k5;
        [c[0], c[1], c[2], c[3] - k5 * c[0], c[4] - k5 * c[1], c[5] - k5 * c[2]]
    }

    /// Whether the torque at the state `(e, w)` (floats, `|e| <= 1`) is attainable, by float arithmetic.
    pub fn attainable_at(&self, x: &[f64; 6]) -> bool {
        let b = self.coordinates(x).map(Interval::point);
        let tau = self.tau_b(&b).map(|t| t.mid());
        let d = [0.5 * (self.p.thrust[0] + self.p.thrust[1]), tau[0], tau[1], tau[2]];
        (0..4).all(|r| {
            let u: f64 = (0..4).map(|c| self.minv[r][c] * d[c]).sum();
            u >= self.p.u_min && u <= self.p.u_max
        })
    }

    /// V2 at the state `(e, w)` (float).
    pub fn v2_at(&self, x: &[f64; 6]) -> f64 {
        self.v2(&self.coordinates(x).map(Interval::point)).mid()
    }

    /// Half-widths `(E, Z)` of a box outside which `V2 > level`: `V2 >= 1 - e4`
    /// gives `|e|^2 <= level (2 - level)`, and `V2 >= lam_min / 2 |z|^2`.
    pub(super) fn bounds(&self, level: f64) -> (f64, f64) {
        let c = Interval::point(level.max(0.0));
        // 1 - e4 < c bounds |e| only while c < 1; at c >= 1 every |e| <= 1 is in the set.
        let e = if level >= 1.0 { 1.0 } else { (c * (Interval::point(2.0) - c)).sqrt_nonneg().hi.min(1.0) };
        let lam = Interval::point(self.lam_min.next_down().max(f64::MIN_POSITIVE));
        let z = (Interval::point(2.0) * c * lam.recip_pos().unwrap_or(Interval::point(f64::INFINITY))).sqrt_nonneg();
        (e * (1.0 + 1e-12), z.hi * (1.0 + 1e-12))
    }
}

/// The domain box of a certificate: `|e_i| <= e`, `|z_i| <= z`.
pub(super) fn domain(e: f64, z: f64) -> StateBox {
    let ei = Interval::new(-e, e);
    let zi = Interval::new(-z, z);
    [ei, ei, ei, zi, zi, zi]
}

/// The split of a box: the dimension widest relative to the domain, at its
/// midpoint (ties to the lowest index). Shared by the search and the checker.
pub(super) fn split(b: &StateBox, dom: &StateBox) -> (StateBox, StateBox) {
    let mut d = 0;
    let mut best = -1.0;
    for (i, (x, y)) in b.iter().zip(dom).enumerate() {
        let rel = (x.hi - x.lo) / (y.hi - y.lo);
        if rel > best {
            best = rel;
            d = i;
        }
    }
    let m = b[d].mid();
    let (mut l, mut r) = (*b, *b);
    l[d].hi = m;
    r[d].lo = m;
    (l, r)
}

/// A partition of the state domain and what each leaf proves: anyone can
/// re-check it with [`check`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Certificate {
    /// What it certifies.
    pub kind: String,
    /// The problem.
    pub problem: RoaProblem,
    /// The certified level: every state with `V2 < level` commands an attainable torque.
    pub level: f64,
    /// Half-width of the domain in each `e_i`; outside it `V2 > level`.
    pub e_bound: f64,
    /// Half-width of the domain in each `z_i = w_i + k5 e_i` (rad/s); outside it `V2 > level`.
    pub z_bound: f64,
    /// The partition tree in preorder, one bit per node (1 = split, 0 =
    /// leaf), packed most significant bit first, as hex. Every leaf must be
    /// proved outside the unit ball of `e`, attainable, or at `V2 >= level`.
    pub tree: String,
}

/// The highest level certified: `V2 < 1` implies `1 - e4 < 1`, so `e4 > 0`
/// and the sign choice of `q_d` (`e4 >= 0`) is never crossed.
pub const MAX_LEVEL: f64 = 1.0;

/// The kind string of a free-level certificate.
pub const FREE_KIND: &str = "quadstep roa c_free v1";

/// What the search found.
#[derive(Debug, Clone, PartialEq)]
pub struct FreeLevel {
    /// The certificate (its `level` is c*_free).
    pub certificate: Certificate,
    /// The lowest V2 found at a state whose torque is unattainable: the
    /// true largest level is at most this (float evaluation, not certified).
    pub upper: f64,
    /// The state where it was found.
    pub upper_state: [f64; 6],
    /// Boxes evaluated.
    pub boxes: usize,
    /// Leaves of the partition.
    pub leaves: usize,
    /// Leaves by claim: outside, attainable, level.
    pub claims: [usize; 3],
    /// Whether the search stopped on its box budget before the gap closed.
    pub budget_hit: bool,
}

/// Settings of the search.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SearchSettings {
    /// Stop when the certified level is within this fraction of the upper bound.
    pub rel_gap: f64,
    /// The most boxes evaluated.
    pub max_boxes: usize,
}

impl Default for SearchSettings {
    fn default() -> Self {
        Self { rel_gap: 0.01, max_boxes: 4_000_000 }
    }
}

/// A node of the partition tree: split (into `kids`, `kids + 1`) or a leaf.
#[derive(Clone, Copy)]
pub(super) struct Node {
    /// Split into `kids`, `kids + 1`.
    pub(super) split: bool,
    /// The first child.
    pub(super) kids: u32,
}

/// An open box: its V2 lower bound, its node, the box.
pub(super) struct Open(pub(super) f64, pub(super) u32, pub(super) StateBox);

impl PartialEq for Open {
    fn eq(&self, o: &Self) -> bool {
        self.cmp(o) == Ordering::Equal
    }
}

impl Eq for Open {}
impl PartialOrd for Open {
    fn partial_cmp(&self, o: &Self) -> Option<Ordering> {
        Some(self.cmp(o))
    }
}
impl Ord for Open {
    /// Lowest V2 bound first in a max-heap; ties to the lower node index.
    fn cmp(&self, o: &Self) -> Ordering {
        o.0.total_cmp(&self.0).then(o.1.cmp(&self.1))
    }
}

/// Search for c*_free: the largest level below which every state commands
/// an attainable torque, certified.
pub fn certify_free(problem: &RoaProblem, settings: &SearchSettings) -> Result<FreeLevel, RoaError> {
    let pr = problem.prepare()?;
    // An upper bound to start: the lowest V2 among unattainable states at
    // rest along rays of e, and at zero error along rays of w.
    let mut upper = f64::INFINITY;
    let mut upper_state = [0.0; 6];
    let consider = |x: [f64; 6], upper: &mut f64, at: &mut [f64; 6]| {
        if x[0] * x[0] + x[1] * x[1] + x[2] * x[2] <= 1.0 && !pr.attainable_at(&x) {
            let v = pr.v2_at(&x);
            if v < *upper {
                *upper = v;
                *at = x;
            }
        }
    };
    for d in 0..6 {
        for s in [-1.0, 1.0] {
            for k in 1..=400 {
                let mut x = [0.0; 6];
                x[d] = s * k as f64 * if d < 3 { 1.0 / 400.0 } else { 0.25 };
                consider(x, &mut upper, &mut upper_state);
            }
        }
    }
    if !upper.is_finite() {
        return Err(RoaError::Unsupported(
            "no unattainable state found along the axes up to 100 rad/s: the rotors never saturate here".into(),
        ));
    }
    let mut upper = upper.min(MAX_LEVEL);
    let (eb, zb) = pr.bounds(upper);
    let dom = domain(eb, zb);
    let mut prover = FreeProver { pr: &pr, at: upper_state };
    let found = branch_and_bound(&mut prover, &dom, &mut upper, settings);
    // The domain was sized for the first `upper`, and the level is below it, so it holds {V2 < level}.
    let certificate = Certificate {
        kind: FREE_KIND.into(),
        problem: problem.clone(),
        level: found.level,
        e_bound: eb,
        z_bound: zb,
        tree: found.tree,
    };
    Ok(FreeLevel {
        certificate,
        upper,
        upper_state: prover.at,
        boxes: found.boxes,
        leaves: found.claims.iter().sum(),
        claims: [found.claims[0], found.claims[1], found.claims[2]],
        budget_hit: found.budget_hit,
    })
}

/// What one branch and bound proves of a box, and how it looks for counterexamples.
pub(super) trait Prover {
    /// The claim proved on `b` at `level`, if any.
    fn classify(&mut self, b: &StateBox, level: f64) -> Option<Claim>;
    /// Test the state at the centre of `b`; lower `upper` to its V2 if it is a counterexample.
    fn probe(&mut self, b: &StateBox, upper: &mut f64);
    /// A lower bound of V2 on `b`.
    fn v2_lo(&self, b: &StateBox) -> f64;
}

/// What a branch and bound found.
pub(super) struct Found {
    /// The partition tree (hex preorder bits).
    pub(super) tree: String,
    /// The certified level: the lowest V2 bound of the boxes left open, at most `upper`.
    pub(super) level: f64,
    /// Leaves by claim (outside, attainable, level, decreasing).
    pub(super) claims: [usize; 4],
    /// Nodes of the tree.
    pub(super) boxes: usize,
    /// Whether the box budget stopped it.
    pub(super) budget_hit: bool,
}

/// Best-first branch and bound over `dom`: split the open box of lowest V2
/// bound until that bound is within `rel_gap` of `upper` (the lowest V2 of
/// a counterexample found, lowered by the prover's probes) or the box budget
/// is spent. Every box left open becomes a level leaf.
pub(super) fn branch_and_bound(p: &mut impl Prover, dom: &StateBox, upper: &mut f64, s: &SearchSettings) -> Found {
    let mut nodes = vec![Node { split: false, kids: 0 }];
    let mut heap = BinaryHeap::new();
    let mut claims = [0usize; 4];
    visit(p, 0, *dom, &mut heap, upper, &mut claims);
    let mut budget_hit = false;
    while let Some(Open(lo, i, b)) = heap.pop() {
        if lo >= *upper * (1.0 - s.rel_gap) {
            heap.push(Open(lo, i, b));
            break;
        }
        if nodes.len() + 2 > s.max_boxes {
            heap.push(Open(lo, i, b));
            budget_hit = true;
            break;
        }
        let (l, r) = split(&b, dom);
        let k = nodes.len() as u32;
        nodes[i as usize] = Node { split: true, kids: k };
        nodes.push(Node { split: false, kids: 0 });
        nodes.push(Node { split: false, kids: 0 });
        visit(p, k, l, &mut heap, upper, &mut claims);
        visit(p, k + 1, r, &mut heap, upper, &mut claims);
    }
    let level = heap.iter().map(|o| o.0).fold(*upper, f64::min);
    claims[Claim::Level as usize] += heap.len();
    Found { tree: encode(&nodes), level, claims, boxes: nodes.len(), budget_hit }
}

/// Classify a new box: a leaf with its claim, or open (probed, and queued by its V2 bound).
fn visit<P: Prover>(
    p: &mut P,
    i: u32,
    b: StateBox,
    heap: &mut BinaryHeap<Open>,
    upper: &mut f64,
    claims: &mut [usize; 4],
) {
    match p.classify(&b, *upper) {
        Some(c) => claims[c as usize] += 1,
        None => {
            p.probe(&b, upper);
            heap.push(Open(p.v2_lo(&b), i, b));
        }
    }
}

/// The free search's prover: attainability; a counterexample is a state
/// whose torque is not attainable.
struct FreeProver<'a> {
    pr: &'a Prepared,
    /// The counterexample of lowest V2 so far, `(e, w)`.
    at: [f64; 6],
}

impl Prover for FreeProver<'_> {
    fn classify(&mut self, b: &StateBox, level: f64) -> Option<Claim> {
        self.pr.classify(b, level)
    }

    fn probe(&mut self, b: &StateBox, upper: &mut f64) {
        let x = self.pr.state_at_centre(b);
        if x[0] * x[0] + x[1] * x[1] + x[2] * x[2] <= 1.0 && !self.pr.attainable_at(&x) {
            let v = self.pr.v2_at(&x);
            if v < *upper {
                *upper = v;
                self.at = x;
            }
        }
    }

    fn v2_lo(&self, b: &StateBox) -> f64 {
        self.pr.v2(b).lo
    }
}

/// The tree's preorder bits (1 = split), packed most significant bit first, as hex.
pub(super) fn encode(nodes: &[Node]) -> String {
    let mut hex = String::with_capacity(nodes.len() / 4 + 1);
    let (mut v, mut k) = (0u32, 0);
    let mut stack = vec![0u32];
    while let Some(i) = stack.pop() {
        let n = nodes[i as usize];
        if n.split {
            v |= 8 >> k;
            stack.push(n.kids + 1);
            stack.push(n.kids);
        }
        k += 1;
        if k == 4 {
            hex.push(char::from_digit(v, 16).unwrap_or('0'));
            (v, k) = (0, 0);
        }
    }
    if k > 0 {
        hex.push(char::from_digit(v, 16).unwrap_or('0'));
    }
    hex
}

/// Rebuild every leaf box of a preorder tree (hex bits, 1 = split) from the
/// domain, splitting as the search does, and hand each to `leaf`. Refuses a
/// tree that is not hexadecimal, ends early, or has bits left over.
pub(super) fn walk(
    tree: &str,
    dom: &StateBox,
    mut leaf: impl FnMut(&StateBox) -> Result<(), String>,
) -> Result<(), String> {
    let mut bits = tree.chars().flat_map(|h| {
        let v = h.to_digit(16).map_or(16, |v| v as u8);
        (0..4).map(move |k| if v > 15 { None } else { Some(v & (8 >> k) != 0) })
    });
    let mut stack = vec![*dom];
    while let Some(b) = stack.pop() {
        let Some(bit) = bits.next() else { return Err("the tree ends before the partition closes".into()) };
        let Some(split_here) = bit else { return Err("the tree is not hexadecimal".into()) };
        if split_here {
            let (l, r) = split(&b, dom);
            stack.push(r);
            stack.push(l);
        } else {
            leaf(&b)?;
        }
    }
    // Padding bits of the last hex digit must be zero.
    if bits.any(|b| b != Some(false)) {
        return Err("bits left after the partition closes".into());
    }
    Ok(())
}

/// What a successful check verified.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Checked {
    /// The level certified.
    pub level: f64,
    /// Leaves verified.
    pub leaves: usize,
    /// Of which: attainable, level, outside.
    pub attainable: usize,
    /// See `attainable`.
    pub at_level: usize,
    /// See `attainable`.
    pub outside: usize,
}

/// Re-verify a certificate without trusting the search: rebuild every box
/// of the partition from the domain and the tree, and prove each leaf's
/// claim again in interval arithmetic; check that the rate box bounds the
/// level set. Any failure refuses the certificate.
pub fn check(c: &Certificate) -> Result<Checked, RoaError> {
    let refuse = |m: String| Err(RoaError::Refused(m));
    if c.kind != FREE_KIND {
        return refuse(format!("kind {:?}: expected {FREE_KIND:?}", c.kind));
    }
    let pr = c.problem.prepare()?;
    if !(c.level.is_finite() && c.level > 0.0 && c.level <= MAX_LEVEL) {
        return refuse(format!(
            "level {} is not allowed: in (0, {MAX_LEVEL}] (V2 < 1 keeps e4 > 0, where the sign choice of q_d holds)",
            c.level
        ));
    }
    let (eb, zb) = pr.bounds(c.level);
    if !(c.e_bound >= eb && c.z_bound >= zb && c.e_bound.is_finite() && c.z_bound.is_finite()) {
        return refuse(format!(
            "domain |e_i| <= {}, |z_i| <= {} is smaller than the level set needs ({eb}, {zb}): states outside it could lie below the level",
            c.e_bound, c.z_bound
        ));
    }
    let dom = domain(c.e_bound, c.z_bound);
    let mut out = Checked { level: c.level, leaves: 0, attainable: 0, at_level: 0, outside: 0 };
    walk(&c.tree, &dom, |b| {
        out.leaves += 1;
        match pr.classify(b, c.level) {
            Some(Claim::Outside) => out.outside += 1,
            Some(Claim::Attainable) => out.attainable += 1,
            Some(Claim::Level) => out.at_level += 1,
            _ => {
                return Err(format!(
                    "leaf {} (box {:?}) is neither outside, attainable nor at V2 >= {}",
                    out.leaves,
                    b.map(|x| [x.lo, x.hi]),
                    c.level
                ));
            }
        }
        Ok(())
    })
    .map_err(RoaError::Refused)?;
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_split_covers_its_box() {
        let dom = domain(1.0, 10.0);
        let (l, r) = split(&dom, &dom);
        assert_eq!(l[0].lo, -1.0);
        assert_eq!(l[0].hi, r[0].lo);
        assert_eq!(r[0].hi, 1.0);
    }
}
