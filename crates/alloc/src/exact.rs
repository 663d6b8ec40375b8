//! The exact box-QP solver: a primal-dual active-set method over precomputed
//! reduced inverses, with an exhaustive fallback that makes it exact.
//!
//! For `n <= 8` rotors every subset of free variables has its reduced
//! Hessian inverse precomputed at construction (computed in `f64`, stored in
//! the working type), so one active-set iteration is two 8 x 8
//! matrix-vector products and no factorisation. The table has an entry per
//! subset, `2^n` of 768 bytes in `f64` (384 in `f32`), held in storage the
//! user chooses ([`Tables`]): a fixed array for firmware (a quadrotor's
//! [`ArraySolver<f32, 16>`] holds 6 KiB of it, 8.3 KiB in all with the dual
//! method's 1 KiB table, no heap) or, with the `alloc`
//! feature, a `Vec` ([`VecSolver`]), so that even an octocopter's 192 KiB
//! never sits on the stack. Inside the attainable set (the common case in flight) the
//! first iterate, `x = H^-1 B d`, is already feasible and the solve is one
//! 8 x 4 product.
//!
//! The iteration is the primal-dual active set method for box constraints
//! (Hintermüller, Ito, Kunisch, SIAM J. Optim. 13(3), 2002): given the sets of
//! variables at their lower and upper bounds, solve for the free ones, then
//! move every variable that violates a bound into the active set and every
//! active variable whose multiplier has the wrong sign out of it. When the
//! sets stop changing, the KKT conditions hold exactly. It converges in a
//! few iterations on these small, well-conditioned problems; if it has not
//! converged after `4 n` iterations (it can cycle on some non-M-matrix
//! Hessians), the solver enumerates all `3^n` active sets and returns the
//! one that satisfies the KKT conditions, which for a strictly convex QP is
//! unique. [`ExactSolver::fallbacks`] counts how often that happened.
//!
//! With [`TorqueBounds::ZeroToDemand`] (each torque axis between zero and
//! its demand) a quadrotor's QP is solved by the dual active-set method of
//! Goldfarb and Idnani (`ExactSolver::solve_dual`): from the unconstrained
//! optimum it adds one violated constraint at a time, its dual objective
//! rises at every step, so it cannot cycle, and its active normals stay
//! independent. It reads a table of `a_j^T H^-1 a_l` over the 14 rotor and
//! axis bounds, built with the solver. With more than 4 rotors (`H^-1` is
//! then `1/rho` along the wrench's null space), or where it does not
//! settle, the primal-dual iteration runs over the rotors' bounds and the
//! torque axes' bounds together (an active axis bound shifts the demand the
//! box QP sees, so the same tables serve). Where that asks for more active
//! bounds than there are free rotors, or does not settle, a primal
//! active-set method from a feasible start decides, and the enumeration of
//! every joint active set is the last resort; leaving the first method
//! counts as a fallback.

use core::fmt;

use nalgebra::{SMatrix, Vector4};

use crate::geometry::{MAX_ROTORS, RotorGeometry, RotorVector, Wrench, mul_rotors};
use crate::problem::{Allocation, AllocationError, QpData, RotorLimits, RotorMatrix, TorqueBounds};
use crate::real::Real;

/// State of one variable in the active-set iteration.
#[derive(Clone, Copy, PartialEq, Eq, Debug)]
enum Bound {
    Free,
    Lower,
    Upper,
}

/// One subset F of free rotors: `K_F = H_FF^-1 B_F` (rows outside F zero),
/// so the free variables are `K_F d + R_F x_A`, and `R_F = I - H_FF^-1 H_F.`
/// (identity on the rows outside F; zero on the columns in F).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Entry<T: Real> {
    k: SMatrix<T, MAX_ROTORS, 4>,
    r: RotorMatrix<T>,
}

impl<T: Real> Entry<T> {
    fn zero() -> Self {
        Self { k: SMatrix::zeros(), r: RotorMatrix::zeros() }
    }

    /// `K_F = H_FF^-1 B_F` (rows outside F zero).
    pub fn k(&self) -> &SMatrix<T, MAX_ROTORS, 4> {
        &self.k
    }

    /// `R_F = I - H_FF^-1 H_F.` (identity on the rows outside F, zero on the columns in F).
    pub fn r(&self) -> &RotorMatrix<T> {
        &self.r
    }
}

/// Storage for a solver's table: one [`Entry`] per subset of free rotors.
pub trait Tables<T: Real>: AsRef<[Entry<T>]> + AsMut<[Entry<T>]> {
    /// Storage for `entries` entries, or `None` when it cannot hold that many.
    fn with_entries(entries: usize) -> Option<Self>
    where
        Self: Sized;
}

impl<T: Real, const N: usize> Tables<T> for [Entry<T>; N] {
    fn with_entries(entries: usize) -> Option<Self> {
        (entries <= N).then(|| [Entry::zero(); N])
    }
}

#[cfg(feature = "alloc")]
impl<T: Real> Tables<T> for alloc::vec::Vec<Entry<T>> {
    fn with_entries(entries: usize) -> Option<Self> {
        Some(alloc::vec![Entry::zero(); entries])
    }
}

/// An exact solver whose table is a fixed array of `MASKS` entries (at least
/// `2^n` for `n` rotors): no heap, for firmware.
pub type ArraySolver<T, const MASKS: usize> = ExactSolver<T, [Entry<T>; MASKS]>;

/// An exact solver whose table is on the heap, sized for its rotor count.
#[cfg(feature = "alloc")]
pub type VecSolver<T> = ExactSolver<T, alloc::vec::Vec<Entry<T>>>;

/// Exact solver of the allocation QP, in `T`, with its table in `S`.
#[derive(Clone)]
pub struct ExactSolver<T: Real, S: Tables<T>> {
    /// `H^-1 B`: the unconstrained optimum is `k d`.
    k: SMatrix<T, MAX_ROTORS, 4>,
    /// The scaled mixer `M S`: the wrench of a scaled x is `ms x`.
    ms: SMatrix<T, 4, MAX_ROTORS>,
    /// Whether some speeds inside the limits give zero torque, so that the
    /// torque bounds always admit a solution.
    zero_torque: bool,
    /// Speeds (scaled) inside the limits that give zero torque, when
    /// `zero_torque`: a feasible start for every demand's bounded QP.
    x_zero: RotorVector<T>,
    /// `H^-1` over the rotors in use (zero elsewhere), for the primal active set.
    h_inv: RotorMatrix<T>,
    /// The bounded QP's constraint data for the dual active set, where it is
    /// used (at most 4 rotors and `H` well conditioned in `T`; see
    /// [`Self::solve_dual`]).
    dual: Option<DualTables<T>>,
    qp: QpData<T>,
    fallbacks: u64,
    /// One entry per free mask.
    tables: S,
}

impl<T: Real, S: Tables<T>> fmt::Debug for ExactSolver<T, S> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("ExactSolver")
            .field("qp", &self.qp)
            .field("entries", &self.tables.as_ref().len())
            .field("fallbacks", &self.fallbacks)
            .finish_non_exhaustive()
    }
}

impl<T: Real, S: Tables<T>> ExactSolver<T, S> {
    /// A solver for `geometry` with weights `[thrust, roll, pitch, yaw]`,
    /// relative regulariser `rho` and speed limits (rad/s).
    pub fn new(
        geometry: &RotorGeometry<T>,
        weights: [T; 4],
        rho: T,
        speed_min: T,
        speed_max: T,
    ) -> Result<Self, AllocationError> {
        Self::from_qp(QpData::new(geometry, weights, rho, speed_min, speed_max)?)
    }

    /// A solver with limits of each rotor (a failed rotor at `[0, 0]`).
    pub fn with_limits(
        geometry: &RotorGeometry<T>,
        weights: [T; 4],
        rho: T,
        limits: &RotorLimits<T>,
    ) -> Result<Self, AllocationError> {
        Self::from_qp(QpData::with_limits(geometry, weights, rho, limits)?)
    }

    /// A solver of already validated QP data; refused only when the table
    /// storage holds fewer than `2^n` entries.
    pub fn from_qp(qp: QpData<T>) -> Result<Self, AllocationError> {
        let n = qp.n.min(MAX_ROTORS);
        let Some(mut tables) = S::with_entries(1 << n) else {
            return Err(AllocationError::TableTooSmall {
                n,
                masks: S::with_entries(0).map_or(0, |t| t.as_ref().len()),
            });
        };
        // The tables are computed in f64 from the f64 Hessian, then rounded once.
        let q64 = qp.to_f64();
        let (h, b, rho) = (q64.h, q64.b, q64.rho);
        // The Hessian's factor: H = A^T A + rho I with A = W^1/2 M S / sqrt(c) (4 x 8).
        let w_half =
            SMatrix::<f64, 4, 4>::from_diagonal(&nalgebra::Vector4::from(q64.weights.map(f64_sqrt))) / f64_sqrt(q64.c);
        let a = w_half * q64.mixer * RotorMatrix::<f64>::from_diagonal(&q64.scale);
        let entries = tables.as_mut();
        let mut k = SMatrix::<T, MAX_ROTORS, 4>::zeros();
        for (mask, entry) in entries.iter_mut().enumerate().take(1usize << n) {
            let mut m = h;
            for i in 0..MAX_ROTORS {
                if i >= n || mask & (1 << i) == 0 {
                    for j in 0..MAX_ROTORS {
                        m[(i, j)] = 0.0;
                        m[(j, i)] = 0.0;
                    }
                    m[(i, i)] = 1.0;
                }
            }
            // QpData checked that H is SPD, so every principal block is;
            // a block rounding made indefinite is never chosen (zero inverse).
            let mut inv = m.cholesky().map(|c| c.inverse()).unwrap_or_else(RotorMatrix::zeros);
            for i in 0..MAX_ROTORS {
                if i >= n || mask & (1 << i) == 0 {
                    inv[(i, i)] = 0.0;
                }
            }
            // Both products are bounded even where H_FF^-1 is not (with more
            // than 4 free rotors it is 1/rho along the wrench's null space, and
            // B and H_F. have no component there): applying them, rather than
            // H_FF^-1 to a rounded right-hand side, keeps f32 accurate. With
            // more than 4 free rotors they are formed by the push-through
            // identity (A^T A + rho I)^-1 A^T = A^T (A A^T + rho I)^-1, whose
            // 4 x 4 inverse is well conditioned, so f64 rounding is not
            // amplified by 1/rho either.
            let (kf, rf) = match (mask.count_ones() > 4).then(|| push_through(&a, &w_half, rho, mask)).flatten() {
                Some(pair) => pair,
                None => (inv * b, RotorMatrix::<f64>::identity() - inv * h),
            };
            if mask == (1 << n) - 1 {
                k = kf.map(T::of);
            }
            *entry = Entry { k: kf.map(T::of), r: rf.map(T::of) };
        }
        let mut ms = q64.mixer;
        for i in 0..MAX_ROTORS {
            ms.column_mut(i).scale_mut(q64.scale[i]);
        }
        // H^-1 over the rotors in use: the full mask's block, computed in f64.
        let mut hn = h;
        for i in n..MAX_ROTORS {
            for j in 0..MAX_ROTORS {
                hn[(i, j)] = 0.0;
                hn[(j, i)] = 0.0;
            }
            hn[(i, i)] = 1.0;
        }
        let mut h_inv = hn.cholesky().map(|c| c.inverse()).unwrap_or_else(RotorMatrix::zeros);
        for i in n..MAX_ROTORS {
            h_inv[(i, i)] = 0.0;
        }
        // The dual method applies H^-1 itself (not the tables' bounded
        // products), so it is used where that is accurate in T: at most 4
        // rotors (with more, H^-1 is 1/rho along the wrench's null space) and
        // a condition number (Frobenius estimate) below 1e-4 / eps of T.
        let condition = hn.norm() * h_inv.norm();
        let eps = T::default_epsilon().to_f64();
        let dual = (qp.torque_bounds == TorqueBounds::ZeroToDemand
            && n <= 4
            && h_inv.norm() > 0.0
            && condition.is_finite()
            && condition * eps < 1e-4)
            .then(|| DualTables::new(&h_inv, &ms));
        let mut solver = Self {
            k,
            ms: ms.map(T::of),
            zero_torque: true,
            x_zero: RotorVector::zeros(),
            h_inv: h_inv.map(T::of),
            dual,
            qp,
            fallbacks: 0,
            tables,
        };
        if solver.qp.torque_bounds == TorqueBounds::ZeroToDemand {
            // Zero torque with any thrust: the bounds' smallest case. When
            // it is feasible every demand's bounds are (they contain zero),
            // and its optimum is a feasible start for all of them.
            let (x, viol) = solver.enumerate_bounded(&Wrench::zeros());
            solver.zero_torque = viol <= T::of(BOUNDED_KKT_TOL);
            solver.x_zero = x;
        }
        Ok(solver)
    }

    /// Whether some speeds inside the limits give zero torque (always with
    /// lower limits 0): then [`TorqueBounds::ZeroToDemand`] admits a
    /// solution for every demand. When not (a rotor out with a positive
    /// idle speed), a demand whose bounds no speeds meet is allocated by the
    /// unbounded objective.
    pub fn zero_torque_attainable(&self) -> bool {
        self.zero_torque
    }

    /// The QP this solver solves.
    pub fn qp(&self) -> &QpData<T> {
        &self.qp
    }

    /// The precomputed table, one [`Entry`] per subset of free rotors
    /// (bit i of the index: rotor i free), `2^n` entries: what a code
    /// generator bakes into firmware (`quadstep export`).
    pub fn entries(&self) -> &[Entry<T>] {
        let n = self.qp.n.min(MAX_ROTORS);
        &self.tables.as_ref()[..1 << n]
    }

    /// The scaled mixer `M S`: the wrench of a scaled `x` is `M S x`.
    pub fn mixer_scaled(&self) -> &SMatrix<T, 4, MAX_ROTORS> {
        &self.ms
    }

    /// `H^-1` over the rotors in use (zero elsewhere).
    pub fn h_inv(&self) -> &RotorMatrix<T> {
        &self.h_inv
    }

    /// The dual active set's table, where this solver uses that method
    /// (torque bounds, at most 4 rotors, `H` well conditioned in `T`).
    pub fn dual_tables(&self) -> Option<&DualTables<T>> {
        self.dual.as_ref()
    }

    /// The zero-torque speeds (scaled) the primal active set starts from,
    /// when [`Self::zero_torque_attainable`].
    pub fn zero_torque_start(&self) -> &RotorVector<T> {
        &self.x_zero
    }

    /// How many solves left their first method: the box QP's primal-dual
    /// iteration for the exhaustive enumeration; with the torque bounds, the
    /// dual active set (where it is used, see [`Self::solve_dual`]) for the
    /// primal-dual path, or that path for the primal active-set method.
    pub fn fallbacks(&self) -> u64 {
        self.fallbacks
    }

    /// Allocate the demand `[f, tau_x, tau_y, tau_z]` (N, N m, body).
    #[inline]
    pub fn allocate(&mut self, d: &Wrench<T>) -> Result<Allocation<T>, AllocationError> {
        self.qp.check_demand(d)?;
        let x = self.solve_scaled(d);
        Ok(self.qp.finish(&x, d))
    }

    /// The scaled optimum x (u = x Omega_max^2) for a checked demand, with
    /// the torque bounds of the solver's QP.
    #[inline]
    pub fn solve_scaled(&mut self, d: &Wrench<T>) -> RotorVector<T> {
        let (x, fell_back) = match self.qp.torque_bounds {
            TorqueBounds::Unbounded => self.solve_box(d, &self.qp.lower, &self.qp.upper),
            TorqueBounds::ZeroToDemand => match &self.dual {
                Some(tables) => match self.solve_dual(tables, d) {
                    Some(x) => (x, false),
                    // Not settled by the dual method: the primal-dual path,
                    // which counts as a fallback whatever path it takes.
                    None => (self.solve_bounded(d).0, true),
                },
                None => self.solve_bounded(d),
            },
        };
        self.fallbacks += u64::from(fell_back);
        x
    }

    /// The scaled optimum without the box: `K d`.
    #[inline]
    pub fn unconstrained_scaled(&self, d: &Wrench<T>) -> RotorVector<T> {
        mul_k(&self.k, d, self.qp.n)
    }

    /// The same least-squares problem (same mixer, weights and regulariser,
    /// never the torque bounds: a rate has no demand to keep the sign of)
    /// in a box given per call: `lo <= x <= hi` entrywise (scaled like x;
    /// `lo_i == hi_i` holds variable i fixed). The tables do not depend on
    /// the box, so any box costs what the solver's own does. For boxes that
    /// move with the state, such as rotor-speed rates (the lag-aware law).
    /// The caller keeps `lo <= hi` and every entry finite.
    #[inline]
    pub fn solve_scaled_within(&mut self, d: &Wrench<T>, lo: &RotorVector<T>, hi: &RotorVector<T>) -> RotorVector<T> {
        let (x, fell_back) = self.solve_box(d, lo, hi);
        self.fallbacks += u64::from(fell_back);
        x
    }

    /// The bounded QP by the dual active-set method of Goldfarb and Idnani
    /// ("A numerically stable dual method for solving strictly convex
    /// quadratic programs", Math. Programming 27, 1983), in its explicit form
    /// for at most 4 rotors; `None` when it reports the problem infeasible
    /// or has not settled in its iteration cap (then the primal-dual path
    /// decides, see [`Self::solve_bounded`]).
    ///
    /// It starts at the unconstrained optimum `K d` (inside the attainable
    /// set that is the answer, one product) and adds one violated
    /// constraint at a time, the most violated (rotor bounds in the scaled
    /// variable, axis bounds relative to the axis' full scale). Adding
    /// constraint `p` (`a_p^T x <= b_p`) moves the point along
    /// `x(t) = x - t z`, `z = H^-1 a_p - H^-1 N r`, and the active
    /// multipliers along `u(t) = u - t r`, `u_p = t`, where
    /// `(N^T H^-1 N) r = N^T H^-1 a_p`: stationarity holds all along and the
    /// active constraints stay active. The step stops where `p` is met (then
    /// it joins the active set) or where an active multiplier reaches zero
    /// (that constraint leaves and the step goes on). The dual objective
    /// rises strictly at every step, so no active set repeats: the method
    /// cannot cycle, and the active normals stay independent, so the
    /// singular systems of the primal-dual iteration never arise. Fixed
    /// rotors (`lo_i == hi_i`) enter first as equalities, whose multipliers
    /// have no sign and which never leave. When every constraint holds to
    /// the met tolerance (rotors within [`Real::AT_BOUND`], axes within a
    /// quarter of [`Real::AXIS_TOLERANCE`] of their slackened bounds) the
    /// point is stationary with non-negative multipliers: the KKT point.
    ///
    /// Per step: products with the inverse of the active normals' Gram
    /// matrix (read from the table of `a_j^T H^-1 a_l`, [`DualTables`], and
    /// updated in place as constraints join and leave), and 4-vector updates.
    fn solve_dual(&self, tab: &DualTables<T>, d: &Wrench<T>) -> Option<RotorVector<T>> {
        let n = self.qp.n;
        let (lo, hi) = (&self.qp.lower, &self.qp.upper);
        let (alo, ahi) = self.qp.axis_bounds(d);
        let x8 = mul_k(&self.k, d, n);
        // Inside the attainable set (the common case) the unconstrained
        // optimum keeps every bound: one product and the comparisons.
        let w8 = mul_ms(&self.ms, &x8, n);
        if (0..n).all(|i| x8[i] >= lo[i] && x8[i] <= hi[i] && (lo[i] != hi[i] || x8[i] == lo[i]))
            && (1..4).all(|k| w8[k] >= alo[k] && w8[k] <= ahi[k])
        {
            return Some(x8);
        }
        let x0: Vector4<T> = x8.fixed_rows::<4>(0).into_owned();
        let mut x = x0;
        let ms = self.ms.fixed_view::<4, 4>(0, 0);
        // b_j of each constraint `a_j^T x <= b_j`, numbered as in [`DualTables`].
        let mut b = [T::zero(); DUAL_CONSTRAINTS];
        for i in 0..n {
            (b[2 * i], b[2 * i + 1]) = (-lo[i], hi[i]);
        }
        for k in 1..4 {
            (b[6 + 2 * k], b[7 + 2 * k]) = (-alo[k], ahi[k]);
        }
        // a_j^T x - b_j: rotors from x, axes from the wrench M S x.
        let slack = |x: &Vector4<T>, j: usize| -> T {
            let along = if j < 8 { x[j / 2] } else { ms.row(1 + (j - 8) / 2).transpose().dot(x) };
            (if j.is_multiple_of(2) { -along } else { along }) - b[j]
        };
        // The active set: constraint numbers and multipliers; the first `eq`
        // are the fixed rotors' equalities. At most 4 entries. `ginv` is the
        // inverse of the active normals' Gram matrix `N^T H^-1 N`, kept up to
        // date by the block-inverse formulas as constraints join and leave
        // (its Schur complement on joining is the step's own `a_p^T z`), so
        // no step factorises anything.
        let mut act = [0usize; 4];
        let mut u = [T::zero(); 4];
        let mut ginv = [[T::zero(); 4]; 4];
        let (mut q, mut eq) = (0usize, 0usize);
        // Bit j: constraint j is active.
        let mut active = 0u16;
        // The step for adding p: (z, r, a_p^T z) with r = (N^T H^-1 N)^-1 N^T H^-1 a_p.
        let direction = |act: &[usize; 4], ginv: &[[T; 4]; 4], q: usize, p: usize| -> (Vector4<T>, [T; 4], T) {
            let mut g = [T::zero(); 4];
            for a in 0..q {
                g[a] = tab.gram[act[a]][p];
            }
            let mut r = [T::zero(); 4];
            let mut z = tab.h_inv_normal[p];
            let mut az = tab.gram[p][p];
            for a in 0..q {
                for c in 0..q {
                    r[a] += ginv[a][c] * g[c];
                }
                z -= tab.h_inv_normal[act[a]] * r[a];
                az -= g[a] * r[a];
            }
            (z, r, az)
        };
        // p joins with Schur complement `az`: the bordered inverse.
        let join = |ginv: &mut [[T; 4]; 4], q: usize, r: &[T; 4], az: T| {
            let inv = T::one() / az;
            for a in 0..q {
                for c in 0..q {
                    ginv[a][c] += r[a] * r[c] * inv;
                }
                ginv[a][q] = -r[a] * inv;
                ginv[q][a] = -r[a] * inv;
            }
            ginv[q][q] = inv;
        };
        for i in 0..n {
            if lo[i] == hi[i] {
                let p = 2 * i;
                let (z, r, az) = direction(&act, &ginv, q, p);
                if az.partial_cmp(&T::zero()) != Some(core::cmp::Ordering::Greater) {
                    return None;
                }
                let t = slack(&x, p) / az;
                x -= z * t;
                for a in 0..q {
                    u[a] -= t * r[a];
                }
                join(&mut ginv, q, &r, az);
                (act[q], u[q]) = (p, t);
                active |= 1 << p;
                q += 1;
                eq += 1;
            }
        }
        // A normal whose H^-1-distance from the active normals' span is below
        // this share of its length is in that span (rounding of T).
        let dependent = T::of(T::AXIS_TOLERANCE);
        let at = T::of(T::AT_BOUND);
        let axis_tol = T::of(0.25 * T::AXIS_TOLERANCE);
        let mut steps = 0;
        loop {
            // The most violated constraint not in the active set.
            let mut pick: Option<(usize, T)> = None;
            let mut consider = |j: usize, s: T, tol: T, scale: T| {
                if s > tol && active & (1 << j) == 0 {
                    let rel = s / scale;
                    if pick.is_none_or(|(_, w)| rel > w) {
                        pick = Some((j, rel));
                    }
                }
            };
            for i in 0..n {
                if lo[i] != hi[i] {
                    consider(2 * i, lo[i] - x[i], at, T::one());
                    consider(2 * i + 1, x[i] - hi[i], at, T::one());
                }
            }
            let w = ms * x;
            for k in 1..4 {
                let scale = self.qp.axis_scale[k];
                consider(6 + 2 * k, alo[k] - w[k], axis_tol * scale, scale);
                consider(7 + 2 * k, w[k] - ahi[k], axis_tol * scale, scale);
            }
            let Some((p, _)) = pick else {
                // Settled: the point of the final active set, computed afresh
                // from the unconstrained optimum so that the rounding of the
                // steps does not stay in the answer: `x = x0 - H^-1 N lambda`,
                // `(N^T H^-1 N) lambda = N^T x0 - b_A`, solved with the updated
                // inverse and one step of iterative refinement against the
                // table's own Gram matrix (so the inverse's rounding is
                // squared, not kept).
                if q > 0 {
                    let mut rhs = [T::zero(); 4];
                    for a in 0..q {
                        rhs[a] = slack(&x0, act[a]);
                    }
                    let apply = |m: &[[T; 4]; 4], v: &[T; 4]| -> [T; 4] {
                        let mut out = [T::zero(); 4];
                        for a in 0..q {
                            for c in 0..q {
                                out[a] += m[a][c] * v[c];
                            }
                        }
                        out
                    };
                    let mut lambda = apply(&ginv, &rhs);
                    let mut gram = [[T::zero(); 4]; 4];
                    for a in 0..q {
                        for c in 0..q {
                            gram[a][c] = tab.gram[act[a]][act[c]];
                        }
                    }
                    let g_lambda = apply(&gram, &lambda);
                    let mut residual = [T::zero(); 4];
                    for a in 0..q {
                        residual[a] = g_lambda[a] - rhs[a];
                    }
                    let correction = apply(&ginv, &residual);
                    let mut refined = x0;
                    for a in 0..q {
                        lambda[a] -= correction[a];
                        refined -= tab.h_inv_normal[act[a]] * lambda[a];
                    }
                    x = refined;
                }
                let mut out = RotorVector::zeros();
                out.fixed_rows_mut::<4>(0).copy_from(&x);
                return Some(out);
            };
            let mut up = T::zero();
            loop {
                steps += 1;
                if steps > 4 * DUAL_CONSTRAINTS {
                    return None;
                }
                let (z, r, az) = direction(&act, &ginv, q, p);
                // Partial step: the first active inequality whose multiplier reaches zero.
                let mut t1: Option<(T, usize)> = None;
                for a in eq..q {
                    if r[a] > T::zero() {
                        let t = u[a] / r[a];
                        if t1.is_none_or(|(c, _)| t < c) {
                            t1 = Some((t, a));
                        }
                    }
                }
                let full = (az > dependent * tab.gram[p][p]).then(|| slack(&x, p) / az);
                let (t, drop) = match (full, t1) {
                    (None, None) => return None,
                    (Some(t2), Some((t1, a))) if t1 < t2 => (t1, Some(a)),
                    (None, Some((t1, a))) => (t1, Some(a)),
                    (Some(t2), _) => (t2, None),
                };
                x -= z * t;
                for a in 0..q {
                    u[a] -= t * r[a];
                }
                up += t;
                match drop {
                    None => {
                        if q == 4 {
                            return None;
                        }
                        join(&mut ginv, q, &r, az);
                        (act[q], u[q]) = (p, up);
                        active |= 1 << p;
                        q += 1;
                        break;
                    }
                    Some(k) => {
                        // k leaves: the inverse of the Gram matrix without
                        // its row and column, then the last entry moves to k.
                        let pivot = ginv[k][k];
                        if pivot.partial_cmp(&T::zero()) != Some(core::cmp::Ordering::Greater) {
                            return None;
                        }
                        for a in 0..q {
                            for c in 0..q {
                                if a != k && c != k {
                                    ginv[a][c] -= ginv[a][k] * ginv[k][c] / pivot;
                                }
                            }
                        }
                        active &= !(1 << act[k]);
                        q -= 1;
                        act[k] = act[q];
                        u[k] = u[q];
                        ginv[k] = ginv[q];
                        for row in ginv.iter_mut().take(q + 1) {
                            row[k] = row[q];
                        }
                        ginv[k][k] = ginv[q][q];
                    }
                }
            }
        }
    }

    /// The QP with the torque axes bounded between zero and the demand: a
    /// primal-dual active set over the rotors' bounds and the axes' bounds
    /// together; true when it fell back to enumeration.
    ///
    /// An active axis bound `(M S x)_k = b_k` enters the stationarity
    /// condition as `nu_k (M S)_k^T`, and `(M S)_k^T = c / W_k B e_k`, so the
    /// bounded QP's optimum is the box QP's optimum for the shifted demand
    /// `d' = d + delta` with `delta_k = -c nu_k / W_k` on the active axes (of
    /// the sign that pushes the axis back inside its bound). For a set of
    /// free rotors F the box QP's free variables are affine in the demand
    /// (`K_F d' + R_F x_A`), so the shift that puts each active axis on its
    /// bound solves `P_AA delta_A = b_A - w0_A`, `P = M S K_F`: a system of
    /// at most 3 equations. The same tables as the unbounded solver, no
    /// more storage.
    #[inline]
    fn solve_bounded(&self, d: &Wrench<T>) -> (RotorVector<T>, bool) {
        let n = self.qp.n;
        let (lo, hi) = (&self.qp.lower, &self.qp.upper);
        let (alo, ahi) = self.qp.axis_bounds(d);
        let x = mul_k(&self.k, d, n);
        let (mut set, mut feasible) = initial_set(&x, lo, hi, n);
        let mut axes = [Bound::Free; 4];
        let w = mul_ms(&self.ms, &x, n);
        for k in 1..4 {
            if w[k] > ahi[k] {
                axes[k] = Bound::Upper;
                feasible = false;
            } else if w[k] < alo[k] {
                axes[k] = Bound::Lower;
                feasible = false;
            }
        }
        if feasible {
            return (x, false);
        }
        let g = self.qp.g(d);
        let mut guess = x;
        let mut retried = 0;
        // `retried` counts the singular restarts only, not the iterations.
        #[allow(clippy::explicit_counter_loop)]
        for _ in 0..4 * (n + 3) {
            let Some(s) = self.solve_bounded_with(&set, &axes, d, &g, &alo, &ahi) else {
                // More active bounds than the free rotors can hold: free every
                // rotor that is not fixed and let the iteration pick again (up
                // to three times; measured on random saturating demands of the
                // paper's vehicle this leaves 11 % to the primal method, 27 %
                // without it).
                if retried >= 3 {
                    break;
                }
                retried += 1;
                for i in 0..n {
                    if lo[i] != hi[i] {
                        set[i] = Bound::Free;
                    }
                }
                continue;
            };
            guess = s.x;
            let mut changed = update_rotor_set(&mut set, &s.x, &s.grad, lo, hi, n);
            for k in 1..4 {
                let equality = alo[k] == ahi[k];
                let next = match axes[k] {
                    Bound::Free if s.w[k] > ahi[k] => Bound::Upper,
                    Bound::Free if s.w[k] < alo[k] => Bound::Lower,
                    Bound::Upper if !equality && s.delta[k] > T::zero() => Bound::Free,
                    Bound::Lower if !equality && s.delta[k] < T::zero() => Bound::Free,
                    b => b,
                };
                changed |= next != axes[k];
                axes[k] = next;
            }
            if !changed {
                return (s.x, false);
            }
        }
        // The primal-dual iteration can ask for more active bounds than free
        // rotors (a singular system) or cycle: a primal active-set method
        // from a feasible start settles it exactly.
        if self.zero_torque
            && let Some(x) = self.solve_primal(d, &guess)
        {
            return (x, true);
        }
        let (x, viol) = self.enumerate_bounded(d);
        if viol <= T::of(BOUNDED_KKT_TOL) || self.zero_torque {
            (x, true)
        } else {
            // No speeds meet these bounds (zero torque unattainable): the
            // unbounded objective, as the solver's docs say.
            (self.solve_box(d, lo, hi).0, true)
        }
    }

    /// The bounded QP by a primal active-set method (Nocedal and Wright,
    /// Numerical Optimization, 2nd ed., algorithm 16.3) from the feasible
    /// zero-torque speeds: every iterate is feasible, each step solves the
    /// equality-constrained problem of the working set through `H^-1`, a
    /// blocking constraint joins the working set (its gradient is never in
    /// the span of the others', so the set stays independent) and a
    /// constraint with a negative multiplier leaves it. Constraints: each
    /// rotor's two bounds and each torque axis' two bounds; a fixed rotor is
    /// in the working set throughout. `None` when it has not settled in its
    /// iteration cap (then the caller enumerates). It starts from the
    /// feasible point nearest `guess` on the segment from the zero-torque
    /// speeds (the last primal-dual iterate, usually close to the optimum).
    fn solve_primal(&self, d: &Wrench<T>, guess: &RotorVector<T>) -> Option<RotorVector<T>> {
        let n = self.qp.n;
        let (lo, hi) = (&self.qp.lower, &self.qp.upper);
        let (alo, ahi) = self.qp.axis_bounds(d);
        let g = self.qp.g(d);
        // Constraint j as `s_j c_j^T x <= s_j b_j`: j < 2n a rotor bound
        // (j = 2i lower, 2i + 1 upper), else an axis bound (2n + 2(k - 1)
        // lower, + 1 upper).
        let m = 2 * n + 6;
        let row = |j: usize| -> (RotorVector<T>, T) {
            let mut c = RotorVector::zeros();
            if j < 2 * n {
                let i = j / 2;
                if j.is_multiple_of(2) {
                    c[i] = -T::one();
                    (c, -lo[i])
                } else {
                    c[i] = T::one();
                    (c, hi[i])
                }
            } else {
                let k = 1 + (j - 2 * n) / 2;
                for i in 0..n {
                    c[i] = self.ms[(k, i)];
                }
                if (j - 2 * n).is_multiple_of(2) { (-c, -alo[k]) } else { (c, ahi[k]) }
            }
        };
        // The feasible set is convex and holds x_zero: go from there towards
        // the guess as far as every constraint allows.
        let dx = guess - self.x_zero;
        let mut reach = T::one();
        for j in 0..m {
            let (c, b) = row(j);
            let cd = c.dot(&dx);
            if cd > T::zero() {
                reach = reach.min(((b - c.dot(&self.x_zero)) / cd).max(T::zero()));
            }
        }
        let mut x = self.x_zero + dx * reach;
        let mut work = [usize::MAX; MAX_ROTORS];
        let mut nw = 0;
        for i in 0..n {
            if lo[i] == hi[i] {
                work[nw] = 2 * i;
                nw += 1;
            }
        }
        // A step this short (scaled variable) is no step: rounding of the working type.
        let tiny = T::of(T::AT_BOUND);
        for _ in 0..8 * (n + 3) {
            // Step p: H p = -(H x - g) - C_W^T lambda, C_W p = 0.
            let q = mul_rr(&self.qp.h, &x, n) - g;
            let hq = mul_rr(&self.h_inv, &q, n);
            let mut cw = [RotorVector::<T>::zeros(); MAX_ROTORS];
            let mut hc = [RotorVector::<T>::zeros(); MAX_ROTORS];
            for a in 0..nw {
                cw[a] = row(work[a]).0;
                hc[a] = mul_rr(&self.h_inv, &cw[a], n);
            }
            // (C_W H^-1 C_W^T) lambda = -C_W H^-1 q.
            let mut sys = [[T::zero(); MAX_ROTORS]; MAX_ROTORS];
            let mut rhs = [T::zero(); MAX_ROTORS];
            for a in 0..nw {
                for b in 0..nw {
                    sys[a][b] = cw[a].dot(&hc[b]);
                }
                rhs[a] = -cw[a].dot(&hq);
            }
            let lambda = solve_dense(&mut sys, &mut rhs, nw, T::of(pivot_tolerance(1e-12, T::EPSILON)))?;
            let mut p = -hq;
            for a in 0..nw {
                p -= hc[a] * lambda[a];
            }
            if p.amax() <= tiny {
                // Stationary on the working set: optimal when no inequality's
                // multiplier is negative (fixed rotors are equalities).
                let mut worst: Option<(usize, T)> = None;
                for a in 0..nw {
                    let fixed = work[a] < 2 * n && lo[work[a] / 2] == hi[work[a] / 2];
                    if !fixed && lambda[a] < T::zero() && worst.is_none_or(|(_, l)| lambda[a] < l) {
                        worst = Some((a, lambda[a]));
                    }
                }
                match worst {
                    None => return self.feasible(&x, &alo, &ahi).then_some(x),
                    Some((a, _)) => {
                        work[a] = work[nw - 1];
                        nw -= 1;
                    }
                }
                continue;
            }
            // The longest step along p that keeps every constraint.
            let mut alpha = T::one();
            let mut block = None;
            for j in 0..m {
                if work[..nw].contains(&j) {
                    continue;
                }
                let (c, b) = row(j);
                let cp = c.dot(&p);
                if cp > tiny {
                    let t = ((b - c.dot(&x)) / cp).max(T::zero());
                    if t < alpha {
                        alpha = t;
                        block = Some(j);
                    }
                }
            }
            x += p * alpha;
            if let Some(j) = block {
                if nw == MAX_ROTORS.min(n) {
                    return None;
                }
                work[nw] = j;
                nw += 1;
            }
        }
        None
    }

    /// Whether `x` keeps its box and the axis bounds `[alo, ahi]` to a quarter
    /// of the met tolerance (the primal method's answer is only taken then:
    /// in `f32` its steps can drift off a working constraint).
    fn feasible(&self, x: &RotorVector<T>, alo: &Wrench<T>, ahi: &Wrench<T>) -> bool {
        let n = self.qp.n;
        let at = T::of(T::AT_BOUND);
        let box_ok = (0..n).all(|i| x[i] >= self.qp.lower[i] - at && x[i] <= self.qp.upper[i] + at);
        let w = mul_ms(&self.ms, x, n);
        let q = T::of(0.25 * T::AXIS_TOLERANCE);
        box_ok
            && (1..4).all(|k| {
                let e = q * self.qp.axis_scale[k];
                w[k] >= alo[k] - e && w[k] <= ahi[k] + e
            })
    }

    /// The bounded QP's stationary point for a joint active set (rotors at
    /// their bounds, axes at theirs); `None` when the active axes' system is
    /// singular (the free rotors cannot move those axes independently).
    #[inline]
    fn solve_bounded_with(
        &self,
        set: &[Bound; MAX_ROTORS],
        axes: &[Bound; 4],
        d: &Wrench<T>,
        g: &RotorVector<T>,
        alo: &Wrench<T>,
        ahi: &Wrench<T>,
    ) -> Option<BoundedPoint<T>> {
        let n = self.qp.n;
        let (lo, hi) = (&self.qp.lower, &self.qp.upper);
        let mut xa = RotorVector::zeros();
        let mut mask = 0usize;
        for i in 0..n {
            match set[i] {
                Bound::Free => mask |= 1 << i,
                Bound::Lower => xa[i] = lo[i],
                Bound::Upper => xa[i] = hi[i],
            }
        }
        let e = &self.tables.as_ref()[mask];
        let mut x = mul_k(&e.k, d, n) + mul_rr(&e.r, &xa, n);
        let mut w = mul_ms(&self.ms, &x, n);
        let mut delta = Wrench::zeros();
        // Active axes and their targets.
        let mut act = [0usize; 3];
        let mut m = 0;
        for (k, a) in axes.iter().enumerate().skip(1) {
            if *a != Bound::Free {
                act[m] = k;
                m += 1;
            }
        }
        if m > 0 {
            // Columns of P = M S K_F for the active axes.
            let mut p = [[T::zero(); MAX_ROTORS]; MAX_ROTORS];
            let mut rhs = [T::zero(); MAX_ROTORS];
            let mut cols = [RotorVector::<T>::zeros(); 3];
            for (c, &k) in act.iter().enumerate().take(m) {
                cols[c] = e.k.column(k).into_owned();
                let pk = mul_ms(&self.ms, &cols[c], n);
                for (r, &kr) in act.iter().enumerate().take(m) {
                    p[r][c] = pk[kr];
                }
                let b = if axes[k] == Bound::Upper { ahi[k] } else { alo[k] };
                rhs[c] = b - w[k];
            }
            let sol = solve_dense(&mut p, &mut rhs, m, T::of(pivot_tolerance(1e-10, T::EPSILON)))?;
            for c in 0..m {
                delta[act[c]] = sol[c];
                x += cols[c] * sol[c];
            }
            w = mul_ms(&self.ms, &x, n);
        }
        let grad = mul_rr(&self.qp.h, &x, n) - g - mul_k(&self.qp.b, &delta, n);
        Some(BoundedPoint { x, grad, w, delta })
    }

    /// Exhaustive search over every joint active set (`3^n` for the rotors
    /// times at most `3^3` for the axes) for the bounded QP's KKT point:
    /// the point of least KKT violation and that violation (rotor terms in
    /// the scaled variable, axis terms relative to the axis' full scale).
    fn enumerate_bounded(&self, d: &Wrench<T>) -> (RotorVector<T>, T) {
        let n = self.qp.n;
        let (lo, hi) = (&self.qp.lower, &self.qp.upper);
        let (alo, ahi) = self.qp.axis_bounds(d);
        let g = self.qp.g(d);
        let total = 3usize.pow(n as u32);
        let mut best: Option<(T, RotorVector<T>)> = None;
        for axis_code in 0..27usize {
            let mut axes = [Bound::Free; 4];
            let mut c = axis_code;
            let mut skip = false;
            for (k, a) in axes.iter_mut().enumerate().skip(1) {
                *a = match c % 3 {
                    0 => Bound::Free,
                    1 => Bound::Lower,
                    _ => Bound::Upper,
                };
                // An unbounded axis is never active; an equality is "lower".
                skip |= *a != Bound::Free && !(alo[k].is_finite() && ahi[k].is_finite());
                skip |= *a == Bound::Upper && alo[k] == ahi[k];
                c /= 3;
            }
            if skip {
                continue;
            }
            for code in 0..total {
                let Some(set) = rotor_set(code, n, lo, hi) else {
                    continue;
                };
                let Some(s) = self.solve_bounded_with(&set, &axes, d, &g, &alo, &ahi) else {
                    continue;
                };
                let mut viol = T::zero();
                for i in 0..n {
                    if lo[i] == hi[i] {
                        continue;
                    }
                    viol = viol.max(match set[i] {
                        Bound::Free => (lo[i] - s.x[i]).max(s.x[i] - hi[i]).max(T::zero()),
                        Bound::Lower => (-s.grad[i]).max(T::zero()),
                        Bound::Upper => s.grad[i].max(T::zero()),
                    });
                }
                for k in 1..4 {
                    let scale = self.qp.axis_scale[k];
                    let v = match axes[k] {
                        Bound::Free => (alo[k] - s.w[k]).max(s.w[k] - ahi[k]).max(T::zero()),
                        _ if alo[k] == ahi[k] => T::zero(),
                        Bound::Lower => (-s.delta[k]).max(T::zero()),
                        Bound::Upper => s.delta[k].max(T::zero()),
                    };
                    viol = viol.max(v / scale);
                }
                if best.as_ref().is_none_or(|(v, _)| viol < *v) {
                    best = Some((viol, s.x));
                }
            }
        }
        match best {
            Some((v, x)) => (x, v),
            None => (RotorVector::zeros(), T::of(f64::INFINITY)),
        }
    }

    /// The active-set iteration in the box `[lo, hi]`; true when it fell
    /// back to enumeration.
    #[inline]
    fn solve_box(&self, d: &Wrench<T>, lo: &RotorVector<T>, hi: &RotorVector<T>) -> (RotorVector<T>, bool) {
        let n = self.qp.n;
        let x = mul_k(&self.k, d, n);
        let (mut set, feasible) = initial_set(&x, lo, hi, n);
        if feasible {
            return (x, false);
        }
        let g = self.qp.g(d);
        for _ in 0..4 * n {
            let (x, grad) = self.solve_with(&set, d, &g, lo, hi);
            let changed = update_rotor_set(&mut set, &x, &grad, lo, hi, n);
            if !changed {
                return (x, false);
            }
        }
        (self.enumerate(d, &g, lo, hi), true)
    }

    /// Solve with the given active set: returns x and the gradient H x - g,
    /// g = B d. The free variables are `K_F d + R_F x_A`, the stationary
    /// point of the QP with the active ones held at their bounds.
    #[inline]
    fn solve_with(
        &self,
        set: &[Bound; MAX_ROTORS],
        d: &Wrench<T>,
        g: &RotorVector<T>,
        lo: &RotorVector<T>,
        hi: &RotorVector<T>,
    ) -> (RotorVector<T>, RotorVector<T>) {
        let mut xa = RotorVector::zeros();
        let mut mask = 0usize;
        for i in 0..self.qp.n {
            match set[i] {
                Bound::Free => mask |= 1 << i,
                Bound::Lower => xa[i] = lo[i],
                Bound::Upper => xa[i] = hi[i],
            }
        }
        // mask < 2^n <= the table's length, checked in from_qp.
        let e = &self.tables.as_ref()[mask];
        let n = self.qp.n;
        let x = mul_k(&e.k, d, n) + mul_rr(&e.r, &xa, n);
        let grad = mul_rr(&self.qp.h, &x, n) - g;
        (x, grad)
    }

    /// Exhaustive search over all 3^n active sets for the KKT point (a
    /// fixed rotor only at its bound).
    fn enumerate(&self, d: &Wrench<T>, g: &RotorVector<T>, lo: &RotorVector<T>, hi: &RotorVector<T>) -> RotorVector<T> {
        let n = self.qp.n;
        let total = 3usize.pow(n as u32);
        let mut best: Option<(T, RotorVector<T>)> = None;
        for code in 0..total {
            let Some(set) = rotor_set(code, n, lo, hi) else {
                continue;
            };
            let (x, grad) = self.solve_with(&set, d, g, lo, hi);
            // KKT violation of this candidate.
            let mut viol = T::zero();
            for i in 0..n {
                if lo[i] == hi[i] {
                    continue; // a fixed rotor has no multiplier sign to respect
                }
                viol = viol.max(match set[i] {
                    Bound::Free => (lo[i] - x[i]).max(x[i] - hi[i]).max(T::zero()),
                    Bound::Lower => (-grad[i]).max(T::zero()),
                    Bound::Upper => grad[i].max(T::zero()),
                });
            }
            if best.as_ref().is_none_or(|(v, _)| viol < *v) {
                best = Some((viol, x));
            }
        }
        best.map(|(_, x)| x).unwrap_or_else(RotorVector::zeros)
    }
}

/// Constraints of the bounded QP for at most 4 rotors, as `a_j^T x <= b_j`:
/// `j = 2i` rotor i's lower bound (`a = -e_i`), `2i + 1` its upper (`+e_i`),
/// for i < 4 (unused past the rotor count); `6 + 2k` torque axis k's lower
/// bound (`a = -(M S)_k`), `7 + 2k` its upper, for k = 1..3.
pub const DUAL_CONSTRAINTS: usize = 14;

/// What the dual active set reads: `H^-1 a_j` and `a_j^T H^-1 a_l` for every
/// pair of constraints (computed in f64, rounded once). They do not depend
/// on the demand, which only moves the `b_j`.
#[derive(Clone, Debug)]
pub struct DualTables<T: Real> {
    h_inv_normal: [Vector4<T>; DUAL_CONSTRAINTS],
    gram: [[T; DUAL_CONSTRAINTS]; DUAL_CONSTRAINTS],
}

impl<T: Real> DualTables<T> {
    fn new(h_inv: &RotorMatrix<f64>, ms: &SMatrix<f64, 4, MAX_ROTORS>) -> Self {
        let normal = |j: usize| -> Vector4<f64> {
            let mut a = Vector4::zeros();
            if j < 8 {
                a[j / 2] = 1.0;
            } else {
                a = ms.fixed_view::<1, 4>(1 + (j - 8) / 2, 0).transpose();
            }
            if j.is_multiple_of(2) { -a } else { a }
        };
        let h4 = h_inv.fixed_view::<4, 4>(0, 0).into_owned();
        let hn: [Vector4<f64>; DUAL_CONSTRAINTS] = core::array::from_fn(|j| h4 * normal(j));
        Self {
            h_inv_normal: hn.map(|v| v.map(T::of)),
            gram: core::array::from_fn(|j| core::array::from_fn(|l| T::of(normal(j).dot(&hn[l])))),
        }
    }

    /// `H^-1 a_j` for each constraint `j` (numbered as [`DUAL_CONSTRAINTS`] says).
    pub fn h_inv_normal(&self) -> &[Vector4<T>; DUAL_CONSTRAINTS] {
        &self.h_inv_normal
    }

    /// `a_j^T H^-1 a_l` for each pair of constraints.
    pub fn gram(&self) -> &[[T; DUAL_CONSTRAINTS]; DUAL_CONSTRAINTS] {
        &self.gram
    }
}

/// KKT violation (scaled variable; axes relative to full scale) below which
/// an enumerated point of the bounded QP counts as its optimum. The axis
/// bounds already carry the 1e-6 slack at which an axis counts as met, so a
/// point outside them by more than rounding is not feasible.
const BOUNDED_KKT_TOL: f64 = 1e-9;

/// A stationary point of the bounded QP for one joint active set.
#[derive(Clone, Copy)]
struct BoundedPoint<T: Real> {
    /// The scaled rotor variables.
    x: RotorVector<T>,
    /// The box multipliers' sign test: `H x - B (d + delta)`.
    grad: RotorVector<T>,
    /// The wrench `M S x`.
    w: Wrench<T>,
    /// The demand shift of the active axes (zero on the others).
    delta: Wrench<T>,
}

/// `M S x` over the rotors in use: with at most 4 rotors the 4 x 4 block.
#[inline(always)]
fn mul_ms<T: Real>(ms: &SMatrix<T, 4, MAX_ROTORS>, x: &RotorVector<T>, n: usize) -> Wrench<T> {
    if n <= 4 { ms.fixed_view::<4, 4>(0, 0) * x.fixed_rows::<4>(0) } else { mul_rotors(ms, x, n) }
}

/// The pivot tolerance of [`solve_dense`] relative to the largest entry:
/// `rel`, or a thousand roundings of a type of machine epsilon `eps` if that
/// is larger (the rows are not independent in that type: in `f32` a singular
/// active set's rounding noise, 1e-7 of its entries, passed the 1e-10 of
/// `f64` as a pivot, and its huge multipliers gave a reversed roll; found by
/// hostile testing of the C export). A `const fn` of constants, so the
/// caller's `T::of(pivot_tolerance(..))` folds to a constant and an `f32`
/// solve does no `f64` arithmetic.
const fn pivot_tolerance(rel: f64, eps: f64) -> f64 {
    if rel > 1e3 * eps { rel } else { 1e3 * eps }
}

/// Solve the `m x m` system (`m <= 8`) by Gaussian elimination with partial
/// pivoting; `None` when a pivot is below `tol` of the largest entry
/// ([`pivot_tolerance`]).
/// Index loops: the elimination reads clearest so.
#[allow(clippy::needless_range_loop)]
fn solve_dense<T: Real>(
    a: &mut [[T; MAX_ROTORS]; MAX_ROTORS],
    b: &mut [T; MAX_ROTORS],
    m: usize,
    tol: T,
) -> Option<[T; MAX_ROTORS]> {
    let mut big = T::zero();
    for row in a.iter().take(m) {
        for v in row.iter().take(m) {
            big = big.max(v.abs());
        }
    }
    let mut x = [T::zero(); MAX_ROTORS];
    if m == 0 {
        return Some(x);
    }
    if big <= T::zero() {
        return None;
    }
    // A pivot within a thousand roundings of T of the largest entry is zero in T
    // (in f32 the 1e-10 of f64 passes rounding noise as a pivot).
    let eps = big * tol;
    for col in 0..m {
        let mut piv = col;
        for r in col + 1..m {
            if a[r][col].abs() > a[piv][col].abs() {
                piv = r;
            }
        }
        if a[piv][col].abs() <= eps {
            return None;
        }
        a.swap(col, piv);
        b.swap(col, piv);
        for r in col + 1..m {
            let f = a[r][col] / a[col][col];
            for c in col..m {
                let v = a[col][c];
                a[r][c] -= f * v;
            }
            let v = b[col];
            b[r] -= f * v;
        }
    }
    for col in (0..m).rev() {
        let mut s = b[col];
        for c in col + 1..m {
            s -= a[col][c] * x[c];
        }
        x[col] = s / a[col][col];
    }
    Some(x)
}

/// The primal-dual iteration's first active set for the unconstrained
/// optimum `x`: a rotor below (above) its box at its lower (upper) bound, a
/// fixed rotor (failed, or held at one speed) always at its bound, never
/// free; and whether `x` is already inside the box.
#[inline(always)]
fn initial_set<T: Real>(
    x: &RotorVector<T>,
    lo: &RotorVector<T>,
    hi: &RotorVector<T>,
    n: usize,
) -> ([Bound; MAX_ROTORS], bool) {
    let mut set = [Bound::Free; MAX_ROTORS];
    let mut feasible = true;
    for i in 0..n {
        if lo[i] == hi[i] {
            set[i] = Bound::Lower;
            feasible &= x[i] == lo[i];
        } else if x[i] < lo[i] {
            set[i] = Bound::Lower;
            feasible = false;
        } else if x[i] > hi[i] {
            set[i] = Bound::Upper;
            feasible = false;
        }
    }
    (set, feasible)
}

/// One primal-dual update of the rotors' active set (Hintermüller, Ito,
/// Kunisch): a free rotor outside its box goes to that bound, a bound one
/// whose multiplier (`grad`) has the wrong sign is freed; fixed rotors stay.
/// Whether anything changed.
#[inline(always)]
fn update_rotor_set<T: Real>(
    set: &mut [Bound; MAX_ROTORS],
    x: &RotorVector<T>,
    grad: &RotorVector<T>,
    lo: &RotorVector<T>,
    hi: &RotorVector<T>,
    n: usize,
) -> bool {
    let mut changed = false;
    for i in 0..n {
        if lo[i] == hi[i] {
            continue;
        }
        let next = match set[i] {
            Bound::Free if x[i] < lo[i] => Bound::Lower,
            Bound::Free if x[i] > hi[i] => Bound::Upper,
            Bound::Lower if grad[i] < T::zero() => Bound::Free,
            Bound::Upper if grad[i] > T::zero() => Bound::Free,
            b => b,
        };
        changed |= next != set[i];
        set[i] = next;
    }
    changed
}

/// The rotors' active set numbered `code` in base 3 (digit i: rotor i free,
/// at its lower or at its upper bound); `None` when it frees or lifts a
/// fixed rotor (`lo_i == hi_i`), which is only ever at its bound.
fn rotor_set<T: Real>(code: usize, n: usize, lo: &RotorVector<T>, hi: &RotorVector<T>) -> Option<[Bound; MAX_ROTORS]> {
    let mut set = [Bound::Free; MAX_ROTORS];
    let mut c = code;
    for (i, s) in set.iter_mut().enumerate().take(n) {
        *s = match c % 3 {
            0 => Bound::Free,
            1 => Bound::Lower,
            _ => Bound::Upper,
        };
        if lo[i] == hi[i] && *s != Bound::Lower {
            return None;
        }
        c /= 3;
    }
    Some(set)
}

/// `k d` for a rotor-by-wrench matrix (rows past `n` zero): with at most 4
/// rotors only its top 4 x 4 block is formed, half the work of the 8 x 4
/// product for a quadrotor and the same to the bit in the rows in use
/// (nalgebra sums column by column either way).
#[inline(always)]
fn mul_k<T: Real>(k: &SMatrix<T, MAX_ROTORS, 4>, d: &Wrench<T>, n: usize) -> RotorVector<T> {
    if n <= 4 {
        let mut out = RotorVector::zeros();
        out.fixed_rows_mut::<4>(0).copy_from(&(k.fixed_view::<4, 4>(0, 0) * d));
        out
    } else {
        k * d
    }
}

/// `m v` for a rotor-by-rotor matrix and a rotor vector (both zero past
/// `n`): with at most 4 rotors its top 4 x 4 block, else the first `n`
/// columns ([`mul_rotors`]); the same to the bit in the rows in use.
#[inline(always)]
fn mul_rr<T: Real>(m: &RotorMatrix<T>, v: &RotorVector<T>, n: usize) -> RotorVector<T> {
    if n <= 4 {
        let mut out = RotorVector::zeros();
        out.fixed_rows_mut::<4>(0).copy_from(&(m.fixed_view::<4, 4>(0, 0) * v.fixed_rows::<4>(0)));
        out
    } else {
        mul_rotors(m, v, n)
    }
}

/// `K_F = H_FF^-1 B_F` and `R_F = I - H_FF^-1 H_F.` for the free mask F by
/// the push-through identity (`H = A^T A + rho I`, `B = A^T W^1/2 / sqrt(c)`);
/// `None` when `A_F A_F^T + rho I` is not positive definite.
fn push_through(
    a: &SMatrix<f64, 4, MAX_ROTORS>,
    w_half: &SMatrix<f64, 4, 4>,
    rho: f64,
    mask: usize,
) -> Option<(SMatrix<f64, MAX_ROTORS, 4>, RotorMatrix<f64>)> {
    let mut af = *a;
    for j in 0..MAX_ROTORS {
        if mask & (1 << j) == 0 {
            af.column_mut(j).fill(0.0);
        }
    }
    let s = (af * af.transpose() + SMatrix::<f64, 4, 4>::identity() * rho).cholesky()?.inverse();
    let k = af.transpose() * s * w_half;
    let mut r = RotorMatrix::<f64>::identity() - af.transpose() * s * a;
    // Columns of free variables multiply zeros (x_A is zero there): clear them,
    // as the direct formula does.
    for j in 0..MAX_ROTORS {
        if mask & (1 << j) != 0 {
            r.column_mut(j).fill(0.0);
        }
    }
    Some((k, r))
}

fn f64_sqrt(x: f64) -> f64 {
    <f64 as nalgebra::ComplexField>::sqrt(x)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::problem::RotorLimits;

    /// Demands from a fixed linear congruential sequence: thrust 0-45 N,
    /// roll and pitch within 4 N m, yaw within 10 N m (most saturate).
    fn demands(count: usize) -> impl Iterator<Item = Wrench<f64>> {
        let mut state = 0x2545_f491_4f6c_dd1d_u64;
        let mut next = move || {
            state = state.wrapping_mul(6_364_136_223_846_793_005).wrapping_add(1_442_695_040_888_963_407);
            (state >> 11) as f64 / (1u64 << 53) as f64
        };
        (0..count)
            .map(move |_| Wrench::new(45.0 * next(), 8.0 * next() - 4.0, 8.0 * next() - 4.0, 20.0 * next() - 10.0))
    }

    /// The dual active set and the primal-dual path solve the same strictly
    /// convex QP, so they agree on its unique optimum: plus and x quadrotors,
    /// healthy, with a rotor out, with idle speeds (zero torque then
    /// unattainable with a rotor out) and uneven limits.
    #[test]
    fn dual_active_set_agrees_with_the_primal_dual_path() {
        let wmax = 733.0;
        for geometry in [RotorGeometry::plus(0.277, 1.57e-5, 7.6e-6), RotorGeometry::x(0.2, 1.2e-5, 3e-7)] {
            let g = geometry.unwrap();
            let cases = [
                RotorLimits::uniform(4, 0.0, wmax),
                RotorLimits::uniform(4, 0.0, wmax).with_failed(1),
                RotorLimits::uniform(4, 150.0, wmax),
                RotorLimits::uniform(4, 150.0, wmax).with_failed(3),
                RotorLimits::uniform(4, 0.0, wmax).with_rotor(2, 100.0, 500.0),
            ];
            for limits in cases {
                let qp = QpData::with_limits(&g, [10.0, 100.0, 100.0, 1.0], 1e-9, &limits)
                    .unwrap()
                    .with_torque_bounds(TorqueBounds::ZeroToDemand);
                let solver = ArraySolver::<f64, 16>::from_qp(qp).unwrap();
                let tables = solver.dual.as_ref().expect("a quadrotor's H is well conditioned");
                let (mut settled, mut total) = (0, 0);
                for d in demands(20_000) {
                    total += 1;
                    let Some(x) = solver.solve_dual(tables, &d) else {
                        continue;
                    };
                    settled += 1;
                    let (y, _) = solver.solve_bounded(&d);
                    let (jx, jy) = (solver.qp.objective(&x, &d), solver.qp.objective(&y, &d));
                    assert!((x - y).amax() < 1e-7, "{d:?}: dual {x:?} against {y:?}");
                    assert!(jx <= jy * (1.0 + 1e-9) + 1e-12, "{d:?}: objective {jx} against {jy}");
                }
                // Where zero torque is attainable every demand is feasible and
                // the dual method settles it; where not, it leaves the
                // infeasible ones (and only those, by the agreement above) to
                // the primal-dual path.
                if solver.zero_torque {
                    assert_eq!(settled, total, "{limits:?}");
                }
            }
        }
    }
}
