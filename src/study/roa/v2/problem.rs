//! The problem a certificate is about (the law's gains, the inertia, the
//! thrust, the rotor limits and the mixer) and its interval evaluation over
//! boxes of states: V2, the corrected law's torque, the rotor speeds it needs.

use serde::{Deserialize, Serialize};

use crate::params::Scenario;
use crate::study::roa::dual::Num;
use crate::study::roa::interval::Interval;
use crate::study::roa::{Claim, RoaError, StateBox};

/// What is certified about a region.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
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

/// `u_k x v` for the unit vector `u_k`: `v` permuted, with signs (exact).
fn unit_cross(k: usize, v: &[Interval; 3]) -> [Interval; 3] {
    let z = Interval::point(0.0);
    match k {
        0 => [z, -v[2], v[1]],
        1 => [v[2], z, -v[0]],
        _ => [-v[1], v[0], z],
    }
}

/// `a x c`.
#[inline]
pub(in crate::study::roa) fn cross<T: Num>(a: &[T; 3], c: &[T; 3]) -> [T; 3] {
    [a[1] * c[2] - a[2] * c[1], a[2] * c[0] - a[0] * c[2], a[0] * c[1] - a[1] * c[0]]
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
                crate::units::readable(self.thrust[0]),
                crate::units::readable(self.thrust[1]),
                crate::units::readable(self.u_min),
                crate::units::readable(self.u_max)
            ));
        }
        // The thrust range must leave the rotors room on both sides: a torque
        // about any axis needs some rotors faster and some slower.
        let k_sum: f64 = self.mixer[0].iter().sum();
        let (f_lo, f_hi) = (k_sum * self.u_min, k_sum * self.u_max);
        if !(self.thrust[0] > f_lo && self.thrust[1] < f_hi) {
            let n = crate::units::readable;
            return bad(format!(
                "thrust [{}, {}] N is not allowed: the rotors give {} to {} N in all, and a torque needs some rotors faster \
                 and some slower, so the range must lie strictly inside",
                n(self.thrust[0]),
                n(self.thrust[1]),
                n(f_lo),
                n(f_hi)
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

impl Prepared {
    /// The problem.
    pub fn problem(&self) -> &RoaProblem {
        &self.p
    }

    /// `|e|^2` over the box.
    #[inline]
    pub(in crate::study::roa) fn e_sq<T: Num>(b: &[T]) -> T {
        b[0].sqr() + b[1].sqr() + b[2].sqr()
    }

    /// `e4 = sqrt(1 - |e|^2)` over the part of the box inside the unit ball
    /// (`None` for a dual that reaches `|e| = 1`).
    pub(in crate::study::roa) fn e4<T: Num>(b: &[T]) -> Option<T> {
        (-Self::e_sq(b)).add_const(Interval::point(1.0)).sqrt()
    }

    #[inline]
    pub(in crate::study::roa) fn jmul<T: Num>(&self, v: &[T; 3]) -> [T; 3] {
        let [xx, yy, zz, xy, xz, yz] = self.p.j;
        [
            v[0].scale(xx) + v[1].scale(xy) + v[2].scale(xz),
            v[0].scale(xy) + v[1].scale(yy) + v[2].scale(yz),
            v[0].scale(xz) + v[1].scale(yz) + v[2].scale(zz),
        ]
    }

    /// The body rate `w = z - k5 e` over the box.
    #[inline]
    pub(in crate::study::roa) fn rate<T: Num>(&self, b: &[T]) -> [T; 3] {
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
        (Interval::point(1.0) - Self::e4(b).unwrap_or(Interval::point(0.0))) + quad.scale(0.5)
    }

    /// The corrected law's torque over the box.
    pub fn tau_b(&self, b: &StateBox) -> [Interval; 3] {
        let e4 = Self::e4(b).unwrap_or(Interval::point(0.0));
        self.tau_b_of(b, e4)
    }

    /// The corrected law's torque over the first six coordinates `(e, z)`
    /// of `b`, with `e4` given, in any [`Num`].
    pub(in crate::study::roa) fn tau_b_of<T: Num>(&self, b: &[T], e4: T) -> [T; 3] {
        let (k5, k6) = (self.p.k5, self.p.k6);
        let e = [b[0], b[1], b[2]];
        let w = self.rate(b);
        let jw = self.jmul(&w);
        let wxjw = cross(&w, &jw);
        let exw = cross(&e, &w);
        let ed = [0, 1, 2].map(|i| (e4 * w[i] + exw[i]).scale(0.5));
        let jed = self.jmul(&ed);
        // The constant 1/2 + k5 k6 is a float product: enclose it.
        let gi = Interval::point(0.5) + Interval::point(k5) * Interval::point(k6);
        [0, 1, 2].map(|i| wxjw[i] - e[i].times(gi) - w[i].scale(k6) - jed[i].scale(k5))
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
        self.apply_inverse(&[Interval::new(self.p.thrust[0], self.p.thrust[1]), tau[0], tau[1], tau[2]])
    }

    /// `M^-1 d` enclosed: the float inverse's product, widened by
    /// `|M^-1 - minv| |d|` (every entry of the difference is at most `minv_err`).
    pub(in crate::study::roa) fn apply_inverse<T: Num>(&self, d: &[T; 4]) -> [T; 4] {
        let slack = T::unknown_row(d, self.minv_err);
        [0, 1, 2, 3].map(|r| {
            let mut s = d[0].scale(self.minv[r][0]);
            for (c, dc) in d.iter().enumerate().skip(1) {
                s = s + dc.scale(self.minv[r][c]);
            }
            s + slack
        })
    }

    /// d tau_b / d (e, z) over the box (3 x 6: columns e1..e3, z1..z3), or
    /// `None` where the box reaches `|e| = 1` (e4's derivative is unbounded there).
    fn tau_jacobian(&self, b: &StateBox) -> Option<[[Interval; 6]; 3]> {
        let (k5, k6) = (self.p.k5, self.p.k6);
        let p = Interval::point;
        let e = [b[0], b[1], b[2]];
        let w = self.rate(b);
        let e4 = Self::e4(b)?;
        let inv_e4 = e4.recip_pos()?;
        let jw = self.jmul(&w);
        let gi = p(0.5) + p(k5) * p(k6);
        let [xx, yy, zz, xy, xz, yz] = self.p.j;
        let j_cols = [[xx, xy, xz], [xy, yy, yz], [xz, yz, zz]];
        let mut jac = [[p(0.0); 6]; 3];
        // The unit vector u_k's products are exact (permutations with signs,
        // J's column k): no interval operation on its zeros and ones.
        for k in 0..3 {
            // e_k: d e4 / d e_k = -e_k / e4.
            let de4 = -(e[k] * inv_e4);
            let uxw = unit_cross(k, &w);
            let ded = [0, 1, 2].map(|i| (de4 * w[i] + uxw[i]).scale(0.5));
            let jded = self.jmul(&ded);
            for i in 0..3 {
                let d = -jded[i].scale(k5);
                jac[i][k] = if i == k { d - gi } else { d };
            }
            // w_k.
            let ju = j_cols[k];
            let a = unit_cross(k, &jw);
            let c = [
                w[1].scale(ju[2]) - w[2].scale(ju[1]),
                w[2].scale(ju[0]) - w[0].scale(ju[2]),
                w[0].scale(ju[1]) - w[1].scale(ju[0]),
            ];
            // e x u_k = -(u_k x e).
            let uxe = unit_cross(k, &e);
            let dedw = [0, 1, 2].map(|i| if i == k { e4.scale(0.5) } else { (-uxe[i]).scale(0.5) });
            let jdedw = self.jmul(&dedw);
            for i in 0..3 {
                let d = a[i] + c[i] - jdedw[i].scale(k5);
                jac[i][3 + k] = if i == k { d - p(k6) } else { d };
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
    ///
    /// `None` too where the centre's squared speeds are proved outside the
    /// limits, before the Jacobian is enclosed: this enclosure holds them
    /// (`b - c` holds 0), so no box whose centre is outside can be proved
    /// attainable with it.
    fn rotor_u_centred(&self, b: &StateBox, slack: f64) -> Option<[Interval; 4]> {
        let c = b.map(|x| Interval::point(x.mid()));
        if Self::e_sq(&c).hi >= 1.0 {
            return None;
        }
        let tc = self.tau_b(&c);
        let d = [Interval::new(self.p.thrust[0], self.p.thrust[1]), tc[0], tc[1], tc[2]];
        // `minv d` at the centre; the exact speeds lie within `slack` of it
        // (`slack` bounds `|M^-1 - minv| |d|` over the box, the centre's `d` included).
        let at_c: [Interval; 4] = [0, 1, 2, 3].map(|r| {
            let mut s = Interval::point(0.0);
            for (col, dc) in d.iter().enumerate() {
                s = s + *dc * Interval::point(self.minv[r][col]);
            }
            s
        });
        let widened = |s: Interval| s + Interval::new(-slack, slack);
        if at_c.iter().any(|&s| widened(s).lo > self.p.u_max || widened(s).hi < self.p.u_min) {
            return None;
        }
        let jac = self.tau_jacobian(b)?;
        let dx: [Interval; 6] = [0, 1, 2, 3, 4, 5].map(|k| b[k] - c[k]);
        Some([0, 1, 2, 3].map(|r| {
            let mut s = at_c[r];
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
    pub(in crate::study::roa) fn bounds(&self, level: f64) -> (f64, f64) {
        let c = Interval::point(level.max(0.0));
        // 1 - e4 < c bounds |e| only while c < 1; at c >= 1 every |e| <= 1 is in the set.
        let e = if level >= 1.0 { 1.0 } else { (c * (Interval::point(2.0) - c)).sqrt_nonneg().hi.min(1.0) };
        let lam = Interval::point(self.lam_min.next_down().max(f64::MIN_POSITIVE));
        let z = (Interval::point(2.0) * c * lam.recip_pos().unwrap_or(Interval::point(f64::INFINITY))).sqrt_nonneg();
        (e * (1.0 + 1e-12), z.hi * (1.0 + 1e-12))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The Jacobian's enclosure over a small box holds the central
    /// differences of the law's torque at its centre, in every entry, and
    /// is narrow there (the unit vectors' products are exact).
    #[test]
    fn the_torque_jacobian_holds_the_finite_differences() {
        let free = RoaProblem::of(&crate::params::Scenario::paper(), None).unwrap().prepare().unwrap();
        let mut seed = 11u64;
        let mut draw = |scale: f64| {
            seed = crate::sim::seed::splitmix64(seed);
            ((seed >> 11) as f64 / (1u64 << 53) as f64 - 0.5) * 2.0 * scale
        };
        let tau = |x: &[f64; 6]| free.tau_b(&x.map(Interval::point)).map(|t| t.mid());
        for _ in 0..200 {
            let x: [f64; 6] = std::array::from_fn(|k| draw(if k < 3 { 0.4 } else { 3.0 }));
            let b = x.map(|v| Interval::new(v - 1e-7, v + 1e-7));
            let jac = free.tau_jacobian(&b).unwrap();
            for k in 0..6 {
                let h = 1e-5;
                let (mut up, mut dn) = (x, x);
                up[k] += h;
                dn[k] -= h;
                let (tu, td) = (tau(&up), tau(&dn));
                for i in 0..3 {
                    let fd = (tu[i] - td[i]) / (2.0 * h);
                    let tol = 1e-5 * (1.0 + fd.abs());
                    let j = jac[i][k];
                    assert!(j.lo - tol <= fd && fd <= j.hi + tol, "d tau_{i} / d x_{k} at {x:?}: {fd} outside {j:?}");
                    assert!(j.hi - j.lo < 1e-3 * (1.0 + fd.abs()), "d tau_{i} / d x_{k}: {j:?} is wide");
                }
            }
        }
    }
}
