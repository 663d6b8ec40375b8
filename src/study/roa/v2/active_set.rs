//! The allocator's QP enclosed over a box of states through a verified
//! active set: where one set of constraints is active at every demand of the
//! box, the minimiser is affine in the demand, and so is the torque it delivers.
//!
//! The QP is the allocator's (`problem` of the allocation crate), in scaled
//! squared speeds `x`: minimise `1/2 x^T H x - (B d)^T x` over
//! `lower <= x <= upper` and, for the torque-bounded allocator (`exact`),
//! `lo_k(d) <= (A x)_k <= hi_k(d)` on each torque axis `k`, with `A = M S`,
//! `lo_k = min(0, d_k) - t_k`, `hi_k = max(0, d_k) + t_k` and `t_k` half the
//! met tolerance of the axis' full scale. Write every constraint as
//! `n_j^T x >= b_j`. For a set `S` of them taken as equalities, the KKT
//! system `[H, -N_S; N_S^T, 0] [x; lambda] = [B d; b_S]` gives `x` and the
//! multipliers `lambda`, affine in `d` (and in `b_S`). If, over every demand
//! of the box, `lambda >= 0` and every other constraint holds, then `x` is
//! the QP's minimiser there (the KKT conditions are sufficient for a convex
//! QP and `H` is positive definite, so it is the only one).
//!
//! Everything is enclosed in interval arithmetic: the KKT matrix's float
//! inverse `R` with a rigorous bound on `|K^-1 - R|` (from `|I - R K|`, as
//! the mixer's inverse in [`super::problem`]), and each quantity over the box
//! by both its natural extension and its mean-value form around the centre
//! ([`crate::study::roa::dual`]). The active set is guessed from the float
//! solver's minimiser at the box's centre and then proved; a wrong guess
//! only fails the box, which the search then splits.
//!
//! **Switches inside a box.** Where the guessed set `A` fails some
//! conditions over the box, let `F` be the constraints they concern (grown
//! by the constraints the sets below fail, to at most 5). If
//! every set `(A - F) + T`, `T` a subset of `F`, fails no
//! condition but those of `F`, then at every demand of the box one of them
//! is the minimiser's, provided one of them violates no constraint of `F`
//! over the box: then the QP with `A - F` as equalities and `F` as
//! inequalities is feasible at every demand, its minimiser's active part `T` may be taken with
//! independent normals (so at most 4 constraints in all), and that set then
//! meets every condition, those of `F` by the reduced QP's optimality and
//! the others by hypothesis, so it satisfies the full QP's KKT conditions.
//! The bound of the box is the largest of those sets' bounds.
//!
//! Each of those sets is the minimiser only where its own conditions hold,
//! so its bound need only hold there. For a condition `h >= 0` that fails
//! somewhere in the box (a multiplier, or a margin: either of its two forms),
//! weak duality gives, for any `mu >= 0`, `V2_dot <= V2_dot + mu h` wherever
//! it holds, and the enclosure of `V2_dot + mu h` over the whole box bounds
//! that; `mu` is picked where the centred form is least
//! (`BoxContext::where_holds`). Across the switch between a set and the same
//! set without one torque-axis bound, the set without it is evaluated only
//! on its side of the switch. On the paper vehicle, of the boxes around the
//! 300 states of E1's level surface where V2 falls slowest (`V2_dot` -0.18
//! to -0.3, yaw saturated), 104 failed at 1/128 of the domain's `z` width
//! before and 28 after, and at 1/256, 9 before and none after.
//!
//! **Across every switch.** Where the rotors are only just saturated, a
//! cheaper bound needs no active set: the demand scaled down until the
//! rotors can give it is feasible, so the minimiser's weighted torque error
//! is at most that point's ([`ActiveSets::v2_dot_hi_scaled`]).
//!
//! Where the demand `d_k` changes sign inside the box and a bound of axis `k`
//! is active, its right-hand side `min(0, d_k)` (or `max`) is not smooth: it
//! enters as an interval constant `p_k` over its range. The mean-value form
//! stays sound, since for each fixed `p_k` it holds in the state, and the
//! enclosure over every `p_k` of the range contains the value at the state's own.

use nalgebra::SMatrix;

use crate::allocation::{AXIS_TOLERANCE, QpData, TorqueBounds, Wrench};
use crate::study::roa::dual::{Dual, Num};
use crate::study::roa::interval::{Interval, inverse_error};
use crate::study::roa::{Prepared, StateBox};

/// Rotors and torque axes: the seven things a constraint bounds.
const ITEMS: usize = 7;
/// Active-set codes: each item free (0), at its lower bound (1) or at its upper (2).
const CODES: usize = 3usize.pow(ITEMS as u32);

/// One active constraint: item `0..4` a rotor, `4..7` torque axis 1..3; `upper` its upper bound.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
struct Con {
    item: usize,
    upper: bool,
}

/// The KKT system of one active set, with its enclosed inverse.
///
/// With `R` the float inverse of the KKT matrix and `E = K^-1 - R` (every
/// entry at most `err`), the solution is `x = X_d d + X_b b + E_x rhs`,
/// `lambda = L_d d + L_b b + E_l rhs` (`rhs = [B d; b]`), and the torque
/// error `A x - d = T_d d + T_b b + A E_x rhs`. The products are enclosed
/// once here, so the torque error of an axis the QP meets cancels to the
/// regulariser's size instead of to the width of `d`'s enclosure.
#[derive(Debug, Clone)]
struct Entry {
    /// Active constraints, `m` of them.
    cons: [Con; 4],
    m: usize,
    /// A rigorous bound on every entry of `K^-1 - R`.
    err: f64,
    xd: [[Interval; 4]; 4],
    xb: [[Interval; 4]; 4],
    ld: [[Interval; 4]; 4],
    lb: [[Interval; 4]; 4],
    /// `A X_d - I` (wrench rows, wrench columns).
    td: [[Interval; 4]; 4],
    /// `A X_b`.
    tb: [[Interval; 4]; 4],
}

/// What one box's active set proves.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BoxTorque {
    /// An upper bound of `V2_dot` over the box with the QP's minimiser, its
    /// delivered torque widened by the allocator's tolerance.
    pub v2_dot_hi: f64,
}

/// The QP's constraints and the KKT inverses of every active set.
#[derive(Debug, Clone)]
pub struct ActiveSets {
    qp: QpData,
    /// `A = M S` (rows thrust, tau_x, tau_y, tau_z; 4 rotors).
    a: [[f64; 4]; 4],
    /// `B` (rotors by wrench axes).
    b: [[f64; 4]; 4],
    /// `t_k` of each torque axis.
    t: [f64; 3],
    /// The allocator's tolerance per torque axis: its delivered torque is
    /// taken to lie within this of the QP's exact minimiser's (N m).
    delta: [f64; 3],
    entries: Vec<Option<Entry>>,
    /// The hull over every piece of the minimiser of `d(tau - d_tau) / d d_tau`
    /// ([`Self::pieces_jacobian`]); `None` where it cannot be bounded.
    pieces: Option<[[Interval; 3]; 3]>,
}

/// The most constraints that may switch inside one box (`2^5` candidate
/// sets): what a check accepts.
pub const MAX_SWITCHES: usize = 5;

/// The most a search lets switch before it splits the box instead. Measured
/// on subtree 8 of 64 of E1 at the paper's gains: with 5, three quarters of
/// the sets the lemma evaluates belong to boxes it then fails to prove,
/// most of them past 4 switches; with 4 the search takes about 30 % less
/// time for 11 % more boxes (with 3, 23 % more boxes for no further gain).
pub const SEARCH_SWITCHES: usize = 4;

/// The tolerance of the delivered torque, relative to each axis' full scale.
pub const DELIVERY_TOLERANCE: f64 = 1e-9;

/// The constraints of active-set code `c`, if it has at most 4 and only items below `items`.
fn decode(c: usize, items: usize) -> Option<Vec<Con>> {
    let mut cons = Vec::new();
    let mut rest = c;
    for item in 0..ITEMS {
        match rest % 3 {
            1 => cons.push(Con { item, upper: false }),
            2 => cons.push(Con { item, upper: true }),
            _ => {}
        }
        rest /= 3;
    }
    (cons.len() <= 4 && cons.iter().all(|k| k.item < items)).then_some(cons)
}

fn code(cons: &[Con]) -> usize {
    cons.iter().map(|c| (1 + usize::from(c.upper)) * 3usize.pow(c.item as u32)).sum()
}

impl ActiveSets {
    /// Build from a 4-rotor QP: the KKT inverse of every active set of at
    /// most 4 independent constraints (rotor and torque-axis bounds; a
    /// torque axis only with [`TorqueBounds::ZeroToDemand`]).
    pub fn new(qp: &QpData) -> Option<Self> {
        if qp.n != 4 {
            return None;
        }
        let a = std::array::from_fn(|r| std::array::from_fn(|c| qp.mixer[(r, c)] * qp.scale[c]));
        let b = std::array::from_fn(|r| std::array::from_fn(|c| qp.b[(r, c)]));
        let tol = 0.5 * AXIS_TOLERANCE;
        let t = std::array::from_fn(|k| tol * qp.axis_scale[1 + k]);
        let delta = std::array::from_fn(|k| DELIVERY_TOLERANCE * qp.axis_scale[1 + k]);
        let mut s = Self { qp: qp.clone(), a, b, t, delta, entries: vec![None; CODES], pieces: None };
        let items = if qp.torque_bounds == TorqueBounds::ZeroToDemand { ITEMS } else { 4 };
        for c in 0..CODES {
            let Some(cons) = decode(c, items) else { continue };
            s.entries[c] = s.entry(&cons);
        }
        s.pieces = s.pieces_jacobian(items);
        Some(s)
    }

    /// `n_j` of a constraint (`n_j^T x >= b_j`).
    fn normal(&self, c: Con) -> [f64; 4] {
        let sign = if c.upper { -1.0 } else { 1.0 };
        if c.item < 4 {
            std::array::from_fn(|i| if i == c.item { sign } else { 0.0 })
        } else {
            self.a[c.item - 3].map(|x| sign * x)
        }
    }

    // Matrix products read best with their indices.
    #[allow(clippy::needless_range_loop)]
    fn entry(&self, cons: &[Con]) -> Option<Entry> {
        let m = cons.len();
        let q = 4 + m;
        let mut k = SMatrix::<f64, 8, 8>::identity();
        for r in 0..4 {
            for c in 0..4 {
                k[(r, c)] = self.qp.h[(r, c)];
            }
        }
        for (j, con) in cons.iter().enumerate() {
            let n = self.normal(*con);
            for i in 0..4 {
                k[(i, 4 + j)] = -n[i];
                k[(4 + j, i)] = n[i];
            }
            k[(4 + j, 4 + j)] = 0.0;
        }
        let r = k.try_inverse()?;
        // |K^-1 - R| over the q x q block, entrywise.
        let err = inverse_error(q, |i, l| r[(i, l)], |l, c| k[(l, c)]).ok()?;
        let p = Interval::point;
        let mut arr = [Con { item: 0, upper: false }; 4];
        arr[..m].copy_from_slice(cons);
        let z = [[p(0.0); 4]; 4];
        let (mut xd, mut xb, mut ld, mut lb, mut td, mut tb) = (z, z, z, z, z, z);
        for i in 0..4 {
            for w in 0..4 {
                let mut acc = p(0.0);
                for l in 0..4 {
                    acc = acc + p(r[(i, l)]) * p(self.b[l][w]);
                }
                xd[i][w] = acc;
            }
            for j in 0..m {
                xb[i][j] = p(r[(i, 4 + j)]);
            }
        }
        for j in 0..m {
            for w in 0..4 {
                let mut acc = p(0.0);
                for l in 0..4 {
                    acc = acc + p(r[(4 + j, l)]) * p(self.b[l][w]);
                }
                ld[j][w] = acc;
            }
            for l in 0..m {
                lb[j][l] = p(r[(4 + j, 4 + l)]);
            }
        }
        for row in 0..4 {
            for w in 0..4 {
                let mut acc = p(if row == w { -1.0 } else { 0.0 });
                for i in 0..4 {
                    acc = acc + p(self.a[row][i]) * xd[i][w];
                }
                td[row][w] = acc;
            }
            for j in 0..m {
                let mut acc = p(0.0);
                for i in 0..4 {
                    acc = acc + p(self.a[row][i]) * xb[i][j];
                }
                tb[row][j] = acc;
            }
        }
        Some(Entry { cons: arr, m, err, xd, xb, ld, lb, td, tb })
    }

    /// The constraints active at the scaled minimiser `x` for demand `d`
    /// (within a small tolerance): a guess the enclosure then proves.
    #[allow(clippy::needless_range_loop)]
    fn guess(&self, x: &[f64; 4], d: &Wrench) -> Option<usize> {
        let mut cons = Vec::new();
        for i in 0..4 {
            if x[i] <= self.qp.lower[i] + 1e-10 {
                cons.push(Con { item: i, upper: false });
            } else if x[i] >= self.qp.upper[i] - 1e-10 {
                cons.push(Con { item: i, upper: true });
            }
        }
        if self.qp.torque_bounds == TorqueBounds::ZeroToDemand {
            for k in 0..3 {
                let tau: f64 = (0..4).map(|i| self.a[1 + k][i] * x[i]).sum();
                let (lo, hi) = (d[1 + k].min(0.0) - self.t[k], d[1 + k].max(0.0) + self.t[k]);
                let tol = 1e-9 * self.qp.axis_scale[1 + k];
                if (tau - lo).abs() <= tol {
                    cons.push(Con { item: 4 + k, upper: false });
                } else if (tau - hi).abs() <= tol {
                    cons.push(Con { item: 4 + k, upper: true });
                }
            }
        }
        (cons.len() <= 4).then(|| code(&cons))
    }

    /// An upper bound of `V2_dot` over box `b` (in `(e, z)`) with the QP's
    /// minimiser for the corrected law's demand at thrust `thrust`, where
    /// the active set guessed from `x_c` (the float minimiser at the
    /// centre's demand `d_c`) is proved over the whole box; `None` where it is not.
    /// At most `switches` constraints may switch inside the box.
    pub fn v2_dot_hi(
        &self,
        free: &Prepared,
        b: &StateBox,
        x_c: &[f64; 4],
        d_c: &Wrench,
        switches: usize,
    ) -> Option<f64> {
        let code = self.guess(x_c, d_c)?;
        let cx = BoxContext::new(free, b)?;
        let (fails, v) = self.try_set(code, &cx)?;
        let v = if fails.is_empty() { v } else { self.switching(code, (fails, v), &cx, switches)? };
        // The allocator's tolerance: |z_k| delta_k on each axis.
        let mut hi = Interval::point(v);
        for k in 0..3 {
            hi = hi + Interval::point(b[3 + k].mag()) * Interval::point(self.delta[k]);
        }
        Some(hi.hi)
    }

    /// Where the guessed set `code` fails the conditions `fails` over the
    /// box, the switching lemma (module docs): with `F` the constraints
    /// they concern, if every set `(A - F) + T` (`T` a subset of `F`)
    /// fails nothing but conditions of `F`, every demand of the box is
    /// served by one of them, and the bound is the largest of theirs.
    /// `None` where `F` would grow past `switches` constraints (at most
    /// [`MAX_SWITCHES`]).
    /// `guessed` is what [`Self::try_set`] found of the set `code` itself,
    /// which is one of the sets `(A - F) + T` (`T` the part of `F` in `A`).
    fn switching(&self, code: usize, guessed: (Vec<Fail>, f64), cx: &BoxContext, switches: usize) -> Option<f64> {
        let con_of = |x: &Fail| match *x {
            Fail::Lambda(c) | Fail::Margin(c) => c,
        };
        let mut f: Vec<Con> = Vec::new();
        for x in &guessed.0 {
            if !f.contains(&con_of(x)) {
                f.push(con_of(x));
            }
        }
        // The item states of A: 0 free, 1 at its lower bound, 2 at its upper.
        let mut state = [0usize; ITEMS];
        let mut r = code;
        for s in state.iter_mut() {
            *s = r % 3;
            r /= 3;
        }
        // Each set's conditions, computed once across the rounds.
        let mut seen: Vec<(usize, Vec<Fail>, f64)> = vec![(code, guessed.0, guessed.1)];
        // Grow F until every set (A - F) + T fails only conditions of F (at most `switches` constraints).
        loop {
            if f.len() > switches.min(MAX_SWITCHES) {
                return None;
            }
            let mut base = state;
            for c in &f {
                if base[c.item] == 1 + usize::from(c.upper) {
                    base[c.item] = 0;
                }
            }
            let mut worst = f64::NEG_INFINITY;
            let mut grown = Vec::new();
            // A set none of whose F-constraints is violated over the box
            // witnesses that the reduced QP is feasible at every demand of it.
            let mut witness = false;
            for mask in 0u32..(1 << f.len()) {
                let mut st = base;
                let mut valid = true;
                for (i, con) in f.iter().enumerate() {
                    if mask & (1 << i) != 0 {
                        // One bound per item, and not an item A - F already holds at a bound.
                        if st[con.item] != 0 {
                            valid = false;
                        }
                        st[con.item] = 1 + usize::from(con.upper);
                    }
                }
                // More than 4 constraints are dependent in R^4: never a minimiser's independent set.
                if !valid || st.iter().filter(|&&x| x != 0).count() > 4 {
                    continue;
                }
                let c: usize = st.iter().enumerate().map(|(i, &x)| x * 3usize.pow(i as u32)).sum();
                let k = match seen.iter().position(|(code, _, _)| *code == c) {
                    Some(k) => k,
                    None => {
                        let (pf, pv) = self.try_set(c, cx)?;
                        seen.push((c, pf, pv));
                        seen.len() - 1
                    }
                };
                let (pf, pv) = (&seen[k].1, seen[k].2);
                // A set whose bound is not negative already decides: the box is not proved decreasing.
                if pv >= 0.0 {
                    return Some(pv);
                }
                witness |= !pf.iter().any(|x| matches!(x, Fail::Margin(c) if f.contains(c)));
                for x in pf {
                    let k = con_of(x);
                    if !f.contains(&k) && !grown.contains(&k) {
                        grown.push(k);
                    }
                }
                worst = worst.max(pv);
            }
            if grown.is_empty() {
                return (witness && worst.is_finite()).then_some(worst);
            }
            f.extend(grown);
        }
    }

    /// Whether the normals of `cons` are proved linearly dependent, in
    /// exact arithmetic: with `R` the rotors at a bound and `F` the others,
    /// the set is dependent exactly when the rows `a_k` of its torque axes,
    /// restricted to `F`, are (more rows than `|F|`; one row all zero; two
    /// rows whose 2 x 2 minors on `F` all vanish, each product compared
    /// exactly by its error-free split `x y = p + e`). Three rows are never
    /// proved dependent here.
    fn proved_dependent(&self, cons: &[Con]) -> bool {
        let free: Vec<usize> = (0..4).filter(|i| !cons.iter().any(|c| c.item == *i)).collect();
        let rows: Vec<&[f64; 4]> = cons.iter().filter(|c| c.item >= 4).map(|c| &self.a[c.item - 3]).collect();
        if rows.len() > free.len() {
            return true;
        }
        let exact = |x: f64, y: f64| {
            let p = x * y;
            (p, x.mul_add(y, -p))
        };
        match rows.len() {
            1 => free.iter().all(|&i| rows[0][i] == 0.0),
            2 => free.iter().enumerate().all(|(n, &i)| {
                free[n + 1..].iter().all(|&j| exact(rows[0][i], rows[1][j]) == exact(rows[0][j], rows[1][i]))
            }),
            _ => false,
        }
    }

    /// The hull, over every piece of the QP's minimiser, of the derivative
    /// of the torque error `tau - d_tau` in the torque demand `d_tau`
    /// (rows and columns the torque axes). The minimiser at any demand is
    /// the KKT solution of a set of active constraints with independent
    /// normals and multipliers `>= 0` (Caratheodory), so it is a continuous
    /// selection of those sets' affine pieces (with `min(0, d_k)` as `d_k` or
    /// `0` for an active torque-axis bound), and along any segment of
    /// demands its derivative is one of theirs almost everywhere: the
    /// difference of two delivered torques lies in this hull times the
    /// difference of their demands. `None` where a set of at most four
    /// constraints has no verified KKT inverse and is not proved dependent.
    #[allow(clippy::needless_range_loop)]
    fn pieces_jacobian(&self, items: usize) -> Option<[[Interval; 3]; 3]> {
        let p = Interval::point;
        let mut hull: Option<[[Interval; 3]; 3]> = None;
        for c in 0..CODES {
            let Some(cons) = decode(c, items) else { continue };
            let Some(entry) = self.entries[c].as_ref() else {
                if self.proved_dependent(&cons) {
                    continue;
                }
                return None;
            };
            let torque: Vec<usize> = (0..entry.m).filter(|&j| entry.cons[j].item >= 4).collect();
            for mask in 0u32..(1 << torque.len()) {
                // d b_j / d d_l for each active constraint j and torque axis l.
                let mut db = [[0.0f64; 3]; 4];
                for (n, &j) in torque.iter().enumerate() {
                    if mask & (1 << n) != 0 {
                        let con = entry.cons[j];
                        db[j][con.item - 4] = if con.upper { -1.0 } else { 1.0 };
                    }
                }
                let mut d = [[p(0.0); 3]; 3];
                for k in 0..3 {
                    let a1: f64 = self.a[1 + k].iter().map(|v| v.abs()).sum::<f64>() * (1.0 + 1e-12);
                    for l in 0..3 {
                        let mut acc = entry.td[1 + k][1 + l];
                        // |d rhs / d d_l|_1 bounds what the inverse's error adds.
                        let mut s1 = p(0.0);
                        for i in 0..4 {
                            s1 = s1 + p(self.b[i][1 + l].abs());
                        }
                        for j in 0..entry.m {
                            if db[j][l] != 0.0 {
                                acc = acc + entry.tb[1 + k][j].scale(db[j][l]);
                                s1 = s1 + p(1.0);
                            }
                        }
                        let slack = (p(entry.err) * s1 * p(a1)).hi;
                        d[k][l] = acc + Interval::new(-slack, slack);
                    }
                }
                hull = Some(match hull {
                    None => d,
                    Some(h) => std::array::from_fn(|k| std::array::from_fn(|l| h[k][l].hull(d[k][l]))),
                });
            }
        }
        hull
    }

    /// The hull of every piece's derivative of the torque error in the
    /// torque demand ([`Self::pieces_jacobian`]), if it is bounded.
    pub fn pieces_hull(&self) -> Option<&[[Interval; 3]; 3]> {
        self.pieces.as_ref()
    }

    /// An upper bound of `V2_dot` over box `b` with the QP's minimiser that
    /// holds through any number of switches of its active set inside the
    /// box: the torque error at the box's centre `c`, proved by its active
    /// set there (guessed from `x_c`, the float minimiser at `d_c`), plus
    /// the hull of every piece's derivative times the demand's change,
    /// `r(x) in r(c) + D (tau_b(x) - tau_b(c))` ([`Self::pieces_jacobian`]).
    /// `None` where the hull is not available or the centre's set is not proved.
    pub fn v2_dot_hi_pieces(&self, free: &Prepared, b: &StateBox, x_c: &[f64; 4], d_c: &Wrench) -> Option<f64> {
        let dj = self.pieces.as_ref()?;
        let code = self.guess(x_c, d_c)?;
        let c = b.map(|x| x.mid());
        let (rc, tb_c) = self.error_at(free, code, &c)?;
        let cx = BoxContext::new(free, b)?;
        let p = Interval::point;
        let dd: [Interval; 3] = std::array::from_fn(|k| cx.tau_b[k] - tb_c[k]);
        let pr = free.problem();
        let e2 = Prepared::e_sq(b);
        let mut hi = -(e2 * p(0.5 * pr.k5));
        for k in 0..3 {
            // -k6 z^2 + r_c z is concave in z: its largest value over z's
            // interval is at an end or at the vertex r_c / (2 k6).
            let (z, rck) = (b[3 + k], rc[k]);
            let at = |zz: f64| -(p(zz).sqr() * p(pr.k6)) + rck * p(zz);
            let mut q = at(z.lo).hi.max(at(z.hi).hi);
            let two_k6 = p(2.0) * p(pr.k6);
            let vertex = rck * two_k6.recip_pos()?;
            if vertex.hi >= z.lo && vertex.lo <= z.hi {
                q = q.max((rck.sqr() * (p(2.0) * two_k6).recip_pos()?).hi);
            }
            let mut r = p(0.0);
            for l in 0..3 {
                r = r + dj[k][l] * dd[l];
            }
            hi = hi + p(q) + z * r + p(z.mag()) * p(self.delta[k]);
        }
        Some(hi.hi)
    }

    /// The torque error `tau - tau_b` at the state `c` (in `(e, z)`) of
    /// active set `code`, proved the minimiser there (every multiplier
    /// `>= 0`, every inactive constraint met), with the law's torque `tau_b`
    /// at `c`: both enclosed in plain intervals (at a point the natural
    /// extension is the enclosure; no gradient is needed). Where an active
    /// torque-axis bound's demand is not proved of one sign, the hull over
    /// both of its pieces. `None` where the set is not proved at `c`.
    fn error_at(&self, free: &Prepared, code: usize, c: &[f64; 6]) -> Option<([Interval; 3], [Interval; 3])> {
        let entry = self.entries.get(code)?.as_ref()?;
        let cb = c.map(Interval::point);
        let tb = free.tau_b_of(&cb, Prepared::e4(&cb)?);
        let pr = free.problem();
        let thrust = Interval::new(pr.thrust[0], pr.thrust[1]);
        let base = Self::rhs(entry, &tb);
        let kkt = self.evaluate(entry, &tb, thrust, &base);
        if kkt.lambda[..entry.m].iter().any(|l| l.lo < 0.0)
            || kkt.margins.iter().any(|(_, m)| m[0].lo < 0.0 && m[1].lo < 0.0)
        {
            return None;
        }
        let ranges: Vec<usize> = (0..3).filter(|&k| matches!(base[k], Rhs::Range(_))).collect();
        if ranges.is_empty() {
            return Some((kkt.err, tb));
        }
        let mut out: Option<[Interval; 3]> = None;
        for mask in 0u32..(1 << ranges.len()) {
            let mut p = base;
            for (i, &k) in ranges.iter().enumerate() {
                p[k] = if mask & (1 << i) != 0 { Rhs::Demand } else { Rhs::Zero };
            }
            let e = self.evaluate(entry, &tb, thrust, &p).err;
            out = Some(match out {
                None => e,
                Some(o) => std::array::from_fn(|k| o[k].hull(e[k])),
            });
        }
        Some((out?, tb))
    }

    /// An upper bound of `V2_dot` over box `b` with the QP's minimiser,
    /// from a feasible point rather than an active set, so it holds across
    /// every switch of the active set inside the box: the demand scaled by
    /// the largest `s` in `[0, 1]` whose squared speeds
    /// `M^-1 [f; s tau_b]` lie inside the limits at every state of the box
    /// is feasible (each torque axis `s d_k` lies between zero and `d_k`;
    /// thrust met), so the minimiser's objective is at most its,
    /// `|A x* - d|_W^2 <= (1 - s)^2 |tau_b|_W^2 + rho c |x|^2` (`x` in `[0, 1]^4`),
    /// and `z . (tau - tau_b) <= |z|_(W^-1) |A x* - d|_W` (Cauchy-Schwarz).
    /// Tight where the rotors are just saturated; useless where `s` is small.
    pub fn v2_dot_hi_scaled(&self, free: &Prepared, b: &StateBox) -> f64 {
        let p = Interval::point;
        let pr = free.problem();
        let tau_b = free.tau_b(b);
        let f = Interval::new(pr.thrust[0], pr.thrust[1]);
        let u0 = free.apply_inverse(&[f, p(0.0), p(0.0), p(0.0)]);
        let v = free.apply_inverse(&[p(0.0), tau_b[0], tau_b[1], tau_b[2]]);
        let mut s_lo: f64 = 1.0;
        for i in 0..4 {
            let room_up = p(pr.u_max) - u0[i];
            let room_down = u0[i] - p(pr.u_min);
            if room_up.lo <= 0.0 || room_down.lo <= 0.0 {
                return f64::INFINITY;
            }
            if v[i].hi > 0.0 {
                s_lo = s_lo.min((Interval::point(room_up.lo) * p(v[i].hi).recip_pos().unwrap_or(p(0.0))).lo);
            }
            if v[i].lo < 0.0 {
                s_lo = s_lo.min((Interval::point(room_down.lo) * p(-v[i].lo).recip_pos().unwrap_or(p(0.0))).lo);
            }
        }
        let s = s_lo.clamp(0.0, 1.0);
        let w = self.qp.weights;
        let mut tw = p(0.0);
        let mut zw = p(0.0);
        for k in 0..3 {
            tw = tw + tau_b[k].sqr() * p(w[1 + k]);
            zw = zw + b[3 + k].sqr() * p(w[1 + k]).recip_pos().unwrap_or(p(f64::INFINITY));
        }
        let one_minus_s = p(1.0) - p(s);
        let j2 = one_minus_s.sqr() * tw + p(self.qp.rho) * p(self.qp.c) * p(4.0);
        let e2 = Prepared::e_sq(b);
        let z2 = b[3].sqr() + b[4].sqr() + b[5].sqr();
        let mut hi = -(e2 * p(0.5 * pr.k5)) - z2 * p(pr.k6) + zw.sqrt_nonneg() * j2.sqrt_nonneg();
        for k in 0..3 {
            hi = hi + p(b[3 + k].mag()) * p(self.delta[k]);
        }
        hi.hi
    }

    /// The right-hand sides of `entry`'s active torque-axis bounds over the box.
    fn rhs(entry: &Entry, tau_b: &[Interval; 3]) -> [Rhs; 3] {
        // The right-hand side `min(0, d_k)` (lower bound) or `max(0, d_k)`
        // (upper) of each active torque-axis bound: the demand or zero where
        // `d_k` keeps its sign over the box, else an interval constant.
        let mut p = [Rhs::Zero; 3];
        for con in &entry.cons[..entry.m] {
            if con.item >= 4 {
                let k = con.item - 4;
                let d = tau_b[k];
                p[k] = if d.lo >= 0.0 {
                    if con.upper { Rhs::Demand } else { Rhs::Zero }
                } else if d.hi <= 0.0 {
                    if con.upper { Rhs::Zero } else { Rhs::Demand }
                } else if con.upper {
                    Rhs::Range(Interval::new(0.0, d.hi))
                } else {
                    Rhs::Range(Interval::new(d.lo, 0.0))
                };
            }
        }
        p
    }

    /// The conditions active set `code` fails over the box (multipliers
    /// below zero, inactive constraints violated) and the upper bound of
    /// `V2_dot` with its minimiser; `None` where the set has no entry.
    fn try_set(&self, code: usize, cx: &BoxContext) -> Option<(Vec<Fail>, f64)> {
        let entry = self.entries.get(code)?.as_ref()?;
        let p = Self::rhs(entry, &cx.tau_b);
        let ec = self.evaluate(entry, &cx.tb_c, cx.thrust, &p);
        let eb = self.evaluate(entry, &cx.tb_b, cx.thrust, &p);
        // V2_dot = base + z . (tau - tau_b): the base is the box's, the
        // rates `z` are the dual variables 3..6.
        let (mut v2c, mut v2b) = (cx.v2_base_c, cx.v2_base_b);
        for ax in 0..3 {
            v2c = v2c + cx.cb[3 + ax] * ec.err[ax];
            v2b = v2b + eb.err[ax].times_variable(cx.b[3 + ax], 3 + ax);
        }
        let mut fails = Vec::new();
        let mut v = cx.enclose(v2c, &v2b).hi;
        // Where a condition fails somewhere in the box, the set is the
        // minimiser only where it holds: V2_dot needs bounding only there.
        let mut restricted = f64::INFINITY;
        for j in 0..entry.m {
            if cx.enclose(ec.lambda[j], &eb.lambda[j]).lo < 0.0 {
                fails.push(Fail::Lambda(entry.cons[j]));
                restricted = restricted.min(cx.where_holds(v2c, &v2b, ec.lambda[j], &eb.lambda[j]));
            }
        }
        for ((con, mc), (_, mb)) in ec.margins.iter().zip(&eb.margins) {
            let ok = |i: usize| cx.enclose(mc[i], &mb[i]).lo >= 0.0;
            if !(ok(0) || ok(1)) {
                fails.push(Fail::Margin(*con));
                // Feasible where either form is >= 0: the larger of the two parts' bounds.
                let part = |i: usize| cx.where_holds(v2c, &v2b, mc[i], &mb[i]);
                restricted = restricted.min(part(0).max(part(1)));
            }
        }
        v = v.min(restricted);
        Some((fails, v))
    }

    /// The KKT solution of `entry` for the demand `[thrust; tau_b]`, in any
    /// [`Num`]: the multipliers, the margins of the inactive constraints
    /// (each a pair, one of which must be `>= 0`) and the torque error
    /// (`V2_dot` is [`v2_dot_base`] plus the rates times that error).
    fn evaluate<T: Num>(&self, entry: &Entry, tau_b: &[T; 3], thrust: Interval, p: &[Rhs; 3]) -> Kkt<T> {
        let k = |x: f64| T::constant(Interval::point(x));
        // Right-hand sides: B d (d = [thrust; tau_b]), then each active constraint's b_j.
        let mut rhs = [k(0.0); 8];
        for (i, r) in rhs.iter_mut().enumerate().take(4) {
            // The thrust is a constant: B's first column adds to the value only.
            let mut acc = tau_b[0].scale(self.b[i][1]);
            for (w, dw) in tau_b.iter().enumerate().skip(1) {
                acc = acc + dw.scale(self.b[i][1 + w]);
            }
            *r = acc.add_const(thrust.scale(self.b[i][0]));
        }
        for (j, con) in entry.cons[..entry.m].iter().enumerate() {
            rhs[4 + j] = if con.item < 4 {
                let i = con.item;
                if con.upper { k(-self.qp.upper[i]) } else { k(self.qp.lower[i]) }
            } else {
                let ax = con.item - 4;
                let pk = match p[ax] {
                    Rhs::Demand => tau_b[ax],
                    Rhs::Zero => k(0.0),
                    Rhs::Range(range) => T::constant(range),
                };
                let t = Interval::point(self.t[ax]);
                if con.upper { (-pk).add_const(-t) } else { pk.add_const(-t) }
            };
        }
        let m = entry.m;
        let q = 4 + m;
        let slack = T::unknown_row(&rhs[..q], entry.err);
        // Each active constraint's `b_j` as `s_j tau_b[a_j] + c_j` (`s_j` in
        // {-1, 0, 1}, `c_j` a constant interval), so that `X_d d + X_b b`
        // gathers one coefficient per torque axis: `(X_d)_k + sum s_j (X_b)_j`
        // cancels where an active axis bound ties the delivered torque to
        // the demand, and three dual products replace up to eight.
        let affine: [(Option<usize>, bool, Interval); 4] = std::array::from_fn(|j| {
            let Some(con) = entry.cons[..m].get(j) else {
                return (None, false, Interval::point(0.0));
            };
            if con.item < 4 {
                let i = con.item;
                return (None, false, Interval::point(if con.upper { -self.qp.upper[i] } else { self.qp.lower[i] }));
            }
            let ax = con.item - 4;
            let t = Interval::point(self.t[ax]);
            // Lower: p - t; upper: -(p + t) = -p - t.
            match p[ax] {
                Rhs::Demand => (Some(ax), con.upper, -t),
                Rhs::Zero => (None, false, -t),
                Rhs::Range(range) => (None, false, if con.upper { -range - t } else { range - t }),
            }
        });
        let lin = |md: &[Interval; 4], mb: &[Interval; 4]| {
            let mut c0 = thrust * md[0];
            let mut ck = [md[1], md[2], md[3]];
            for (j, &(axis, negative, c)) in affine.iter().enumerate().take(m) {
                c0 = c0 + c * mb[j];
                if let Some(ax) = axis {
                    ck[ax] = if negative { ck[ax] - mb[j] } else { ck[ax] + mb[j] };
                }
            }
            (tau_b[0].times(ck[0]) + tau_b[1].times(ck[1]) + tau_b[2].times(ck[2])).add_const(c0)
        };
        let x: [T; 4] = std::array::from_fn(|i| lin(&entry.xd[i], &entry.xb[i]) + slack);
        let lambda: [T; 4] =
            std::array::from_fn(|j| if j < m { lin(&entry.ld[j], &entry.lb[j]) + slack } else { k(0.0) });
        // The torque error `tau - d` per torque axis, its unknown part `A E_x rhs` at most `|A_k|_1` times x's.
        let err: [T; 3] = std::array::from_fn(|ax| {
            let a1: f64 = self.a[1 + ax].iter().map(|v| v.abs()).sum::<f64>() * (1.0 + 1e-12);
            lin(&entry.td[1 + ax], &entry.tb[1 + ax]) + slack.scale(a1)
        });
        let tau: [T; 3] = std::array::from_fn(|ax| tau_b[ax] + err[ax]);
        // Inactive constraints: rotors inside their bounds, torque axes inside theirs.
        let mut margins = Vec::with_capacity(ITEMS);
        let active = |item: usize| entry.cons[..entry.m].iter().find(|c| c.item == item).map(|c| c.upper);
        for (i, xi) in x.iter().enumerate() {
            if active(i).is_none() {
                let (lo, hi) = (
                    xi.add_const(Interval::point(-self.qp.lower[i])),
                    (-*xi).add_const(Interval::point(self.qp.upper[i])),
                );
                margins.push((Con { item: i, upper: false }, [lo, lo]));
                margins.push((Con { item: i, upper: true }, [hi, hi]));
            }
        }
        if self.qp.torque_bounds == TorqueBounds::ZeroToDemand {
            for ax in 0..3 {
                if active(4 + ax).is_some() {
                    continue;
                }
                // tau_k >= min(0, d_k) - t: either tau_k + t >= 0 or tau_k - d_k + t >= 0 suffices.
                let t = Interval::point(self.t[ax]);
                margins.push((Con { item: 4 + ax, upper: false }, [tau[ax].add_const(t), err[ax].add_const(t)]));
                // tau_k <= max(0, d_k) + t: either t - tau_k >= 0 or d_k + t - tau_k >= 0.
                margins.push((Con { item: 4 + ax, upper: true }, [(-tau[ax]).add_const(t), (-err[ax]).add_const(t)]));
            }
        }
        Kkt { lambda, margins, err }
    }
}

/// The part of `V2_dot` no active set changes, `-k5/2 |e|^2 - k6 |z|^2`,
/// at the state `s` (in `(e, z)`), in any [`Num`]: reports/derivation.md
/// L1 (from eq. 32) without its `z . (tau - tau_b)` term.
fn v2_dot_base<T: Num>(s: &[T; 6], (k5, k6): (f64, f64)) -> T {
    // k5 / 2 is exact in floats (a halving).
    let half_k5 = Interval::point(0.5 * k5);
    let e2 = s[0].sqr() + s[1].sqr() + s[2].sqr();
    let z2 = s[3].sqr() + s[4].sqr() + s[5].sqr();
    -e2.times(half_k5) - z2.scale(k6)
}

/// The right-hand side `min(0, d_k)` or `max(0, d_k)` of an active torque-axis bound over a box.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Rhs {
    /// It is `d_k` (the demand keeps the sign that makes it so).
    Demand,
    /// It is zero.
    Zero,
    /// `d_k` changes sign: some value of this range (an interval constant).
    Range(Interval),
}

/// The KKT solution's quantities over a box or at a point.
struct Kkt<T> {
    lambda: [T; 4],
    /// Each inactive constraint with its margin in two forms, one of which must be `>= 0`.
    margins: Vec<(Con, [T; 2])>,
    /// The torque error `tau - tau_b` per torque axis.
    err: [T; 3],
}

/// A condition of the KKT certificate that fails over a box.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Fail {
    /// An active constraint's multiplier may be negative.
    Lambda(Con),
    /// An inactive constraint may be violated.
    Margin(Con),
}

/// A box's centre and dual variables, and the law's torque over it.
struct BoxContext {
    b: StateBox,
    cb: [Interval; 6],
    tb_c: [Interval; 3],
    tb_b: [Dual<6>; 3],
    tau_b: [Interval; 3],
    thrust: Interval,
    /// [`v2_dot_base`] at the centre and over the box.
    v2_base_c: Interval,
    v2_base_b: Dual<6>,
    /// The largest `|b_k - c_k|`, per variable (rounded up).
    radius: [f64; 6],
}

impl BoxContext {
    fn new(free: &Prepared, b: &StateBox) -> Option<Self> {
        let c = b.map(|x| x.mid());
        let cb = c.map(Interval::point);
        let e4_c = Prepared::e4(&cb)?;
        let duals: [Dual<6>; 6] = std::array::from_fn(|k| Dual::variable(b[k], k));
        let e4_b = Prepared::e4(&duals)?;
        let tb_c = free.tau_b_of(&cb, e4_c);
        let tb_b = free.tau_b_of(&duals, e4_b);
        let p = free.problem();
        let mut cx = Self {
            b: *b,
            cb,
            tb_c,
            tb_b,
            tau_b: [Interval::point(0.0); 3],
            thrust: Interval::new(p.thrust[0], p.thrust[1]),
            v2_base_c: v2_dot_base(&cb, (p.k5, p.k6)),
            v2_base_b: v2_dot_base(&duals, (p.k5, p.k6)),
            radius: std::array::from_fn(|k| (b[k] - Interval::point(c[k])).mag()),
        };
        cx.tau_b = std::array::from_fn(|k| cx.enclose(tb_c[k], &tb_b[k]));
        Some(cx)
    }

    /// The natural and the mean-value enclosures met (the mean-value form
    /// as [`crate::study::roa::dual::centred`], with the box's offsets from its centre computed once).
    fn enclose(&self, fc: Interval, fb: &Dual<6>) -> Interval {
        // `g_k (b_k - c_k)` lies in `+-|g_k| r_k`, `r_k` the radius.
        let r = Interval::radius_sum(&fb.g, &self.radius);
        fb.v.meet(fc + Interval::new(-r, r))
    }

    /// An upper bound of `f` over the part of the box where `h >= 0` (`f`
    /// and `h` at the centre and as duals over the box), by weak duality:
    /// there `f <= f + mu h` for any `mu >= 0`, and the enclosure of
    /// `f + mu h` over the whole box bounds that. `mu` is chosen (in floats:
    /// any choice is sound) at the breakpoint of the centred form's
    /// piecewise-linear dependence on it that makes it least; `-inf` where
    /// `h < 0` is proved on the whole box.
    fn where_holds(&self, fc: Interval, fb: &Dual<6>, hc: Interval, hb: &Dual<6>) -> f64 {
        if self.enclose(hc, hb).hi < 0.0 {
            return f64::NEG_INFINITY;
        }
        let half: [f64; 6] = std::array::from_fn(|i| 0.5 * (self.b[i].hi - self.b[i].lo));
        let estimate = |mu: f64| {
            let mut s = fc.hi + mu * hc.hi;
            for ((h, g), gh) in half.iter().zip(&fb.g).zip(&hb.g) {
                let (lo, hi) = (g.lo + mu * gh.lo, g.hi + mu * gh.hi);
                s += h * lo.abs().max(hi.abs());
            }
            s
        };
        let mut best = (0.0, estimate(0.0));
        for i in 0..6 {
            // Where an end of `G_i + mu H_i` crosses zero, or the two ends' magnitudes meet.
            let mid = (fb.g[i].lo + fb.g[i].hi, hb.g[i].lo + hb.g[i].hi);
            for (g, h) in [(fb.g[i].lo, hb.g[i].lo), (fb.g[i].hi, hb.g[i].hi), mid] {
                let mu = -g / h;
                if mu.is_finite() && mu > 0.0 {
                    let e = estimate(mu);
                    if e < best.1 {
                        best = (mu, e);
                    }
                }
            }
        }
        if best.0 == 0.0 {
            return self.enclose(fc, fb).hi;
        }
        let m = Interval::point(best.0);
        let comb_c = fc + hc * m;
        let comb_b = *fb + hb.times(m);
        self.enclose(comb_c, &comb_b).hi
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::study::roa::RoaProblem;
    use crate::study::roa::v2::saturated::{AllocatorModel, Saturated};

    /// Weak duality bounds a function over the part of the box where a
    /// condition holds, tighter than over the whole box, and not below the
    /// function's largest value there.
    #[test]
    fn a_bound_where_a_condition_holds_bounds_that_part_only() {
        let free = RoaProblem::of(&crate::params::Scenario::paper(), None).unwrap().prepare().unwrap();
        let i = Interval::new;
        let b: StateBox = [i(-0.1, 0.1), i(0.0, 0.05), i(0.0, 0.05), i(-1.0, 1.0), i(0.0, 0.5), i(0.0, 0.5)];
        let cx = BoxContext::new(&free, &b).unwrap();
        let (e1, z1) = (Dual::<6>::variable(b[0], 0), Dual::<6>::variable(b[3], 3));
        // f = e1 + z1 over the part where h = -e1 >= 0: its largest value there is 1 (e1 = 0, z1 = 1).
        let (f, h) = (e1 + z1, -e1);
        let (fc, hc) = (Interval::point(0.0), Interval::point(0.0));
        let whole = cx.enclose(fc, &f).hi;
        let part = cx.where_holds(fc, &f, hc, &h);
        assert!(whole >= 1.1 && (1.0..1.0 + 1e-12).contains(&part), "whole box {whole}, where e1 <= 0: {part}");
        // A condition that holds nowhere in the box leaves nothing to bound.
        let never = e1 - Dual::constant(Interval::point(1.0));
        assert_eq!(cx.where_holds(fc, &f, Interval::point(-1.0), &never), f64::NEG_INFINITY);
    }

    /// The lemma [`ActiveSets::v2_dot_hi_pieces`] rests on: between any two
    /// demands, saturated or not, the change of the allocator's torque error
    /// lies in the hull of the pieces' derivatives times the change of the
    /// demand (to the solver's tolerance).
    #[test]
    fn the_pieces_hull_holds_the_allocators_torque_changes() {
        let sc = crate::params::Scenario::paper();
        let problem = RoaProblem::of(&sc, None).unwrap();
        let mut sat = Saturated::new(&problem, &AllocatorModel::of(&sc)).unwrap();
        let sets = ActiveSets::new(sat.qp()).unwrap();
        let hull = sets.pieces.expect("the paper vehicle's pieces are all bounded");
        let f = problem.thrust[0];
        let mut error = |t: [f64; 3]| -> [f64; 3] {
            let x = sat.minimiser(&Wrench::new(f, t[0], t[1], t[2]));
            std::array::from_fn(|k| (0..4).map(|i| sets.a[1 + k][i] * x[i]).sum::<f64>() - t[k])
        };
        // A fixed xorshift: the same demands every run.
        let mut s = 0x9e37_79b9_7f4a_7c15u64;
        let mut uniform = move || {
            s ^= s << 13;
            s ^= s >> 7;
            s ^= s << 17;
            (s >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0
        };
        let (mut saturated, mut checked) = (0, 0);
        for n in 0..4000 {
            // Demands up to twice what the rotors give about roll and pitch, steps small and large.
            let t1: [f64; 3] = [3.0 * uniform(), 3.0 * uniform(), 0.4 * uniform()];
            let step = if n % 2 == 0 { 0.05 } else { 1.0 };
            let t2: [f64; 3] = std::array::from_fn(|k| t1[k] + step * uniform() * if k == 2 { 0.2 } else { 1.0 });
            let (r1, r2) = (error(t1), error(t2));
            if r1.iter().chain(&r2).any(|r| r.abs() > 1e-6) {
                saturated += 1;
            }
            for k in 0..3 {
                let mut band = Interval::point(0.0);
                for l in 0..3 {
                    band = band + hull[k][l] * Interval::point(t2[l] - t1[l]);
                }
                let tol = 4.0 * AXIS_TOLERANCE * sets.qp.axis_scale[1 + k];
                let change = r2[k] - r1[k];
                assert!(
                    change >= band.lo - tol && change <= band.hi + tol,
                    "axis {k}: the torque error changed by {change} from {t1:?} to {t2:?}, outside the hull's [{}, {}]",
                    band.lo,
                    band.hi
                );
                checked += 1;
            }
        }
        assert!(saturated > 1000, "only {saturated} of the pairs saturate");
        assert_eq!(checked, 12_000);
    }
}
