//! The exact box-QP solver: a primal-dual active-set method over precomputed
//! reduced inverses, with an exhaustive fallback that makes it exact.
//!
//! For `n <= 8` rotors every subset of free variables has its reduced
//! Hessian inverse precomputed at construction (at most 256 matrices of 8 x 8),
//! so one active-set iteration is two 8 x 8 matrix-vector products and no
//! factorisation. Inside the attainable set (the common case in flight) the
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

use super::geometry::{MAX_ROTORS, RotorGeometry, RotorVector, Wrench};
use super::problem::{Allocation, AllocationError, QpData, RotorLimits, RotorMatrix};
use nalgebra::SMatrix;

/// State of one variable in the active-set iteration.
#[derive(Clone, Copy, PartialEq, Eq, Debug)]
enum Bound {
    Free,
    Lower,
    Upper,
}

/// Exact solver of the allocation QP.
#[derive(Debug, Clone)]
pub struct ExactSolver {
    qp: QpData,
    /// `H^-1 B`: the unconstrained optimum is `k d`.
    k: SMatrix<f64, MAX_ROTORS, 4>,
    /// Reduced inverses indexed by free mask: rows/cols outside the mask are zero.
    hinv: Vec<RotorMatrix>,
    fallbacks: u64,
}

impl ExactSolver {
    /// A solver for `geometry` with weights `[thrust, roll, pitch, yaw]`,
    /// relative regulariser `rho` and speed limits (rad/s).
    pub fn new(
        geometry: &RotorGeometry,
        weights: [f64; 4],
        rho: f64,
        speed_min: f64,
        speed_max: f64,
    ) -> Result<Self, AllocationError> {
        Ok(Self::from_qp(QpData::new(geometry, weights, rho, speed_min, speed_max)?))
    }

    /// A solver with limits of each rotor (a failed rotor at `[0, 0]`).
    pub fn with_limits(
        geometry: &RotorGeometry,
        weights: [f64; 4],
        rho: f64,
        limits: &RotorLimits,
    ) -> Result<Self, AllocationError> {
        Ok(Self::from_qp(QpData::with_limits(geometry, weights, rho, limits)?))
    }

    /// A solver of already validated QP data.
    pub fn from_qp(qp: QpData) -> Self {
        let n = qp.n;
        let mut hinv = Vec::with_capacity(1 << n);
        for mask in 0..(1usize << n) {
            let mut m = qp.h;
            for i in 0..MAX_ROTORS {
                if i >= n || mask & (1 << i) == 0 {
                    for j in 0..MAX_ROTORS {
                        m[(i, j)] = 0.0;
                        m[(j, i)] = 0.0;
                    }
                    m[(i, i)] = 1.0;
                }
            }
            // QpData::new checked that H is SPD, so every principal block is;
            // a block rounding made indefinite is never chosen (zero inverse).
            let mut inv = m.cholesky().map(|c| c.inverse()).unwrap_or_else(RotorMatrix::zeros);
            for i in 0..MAX_ROTORS {
                if i >= n || mask & (1 << i) == 0 {
                    inv[(i, i)] = 0.0;
                }
            }
            hinv.push(inv);
        }
        let full = hinv[(1 << n) - 1];
        let k = full * qp.b;
        Self { qp, k, hinv, fallbacks: 0 }
    }

    /// The QP this solver solves.
    pub fn qp(&self) -> &QpData {
        &self.qp
    }

    /// How many solves needed the exhaustive fallback.
    pub fn fallbacks(&self) -> u64 {
        self.fallbacks
    }

    /// Allocate the demand `[f, tau_x, tau_y, tau_z]` (N, N m, body).
    #[inline]
    pub fn allocate(&mut self, d: &Wrench) -> Result<Allocation, AllocationError> {
        self.qp.check_demand(d)?;
        let x = self.solve_scaled(d);
        Ok(self.qp.finish(&x, d))
    }

    /// The scaled optimum x (u = x Omega_max^2) for a checked demand.
    #[inline]
    pub fn solve_scaled(&mut self, d: &Wrench) -> RotorVector {
        let n = self.qp.n;
        let x = self.k * d;
        let (lo, hi) = (&self.qp.lower, &self.qp.upper);
        let mut set = [Bound::Free; MAX_ROTORS];
        let mut feasible = true;
        for i in 0..n {
            if lo[i] == hi[i] {
                // A fixed rotor (failed, or held at one speed) is never free.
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
        if feasible {
            return x;
        }
        let g = self.qp.g(d);
        for _ in 0..4 * n {
            let (x, grad) = self.solve_with(&set, &g);
            let mut changed = false;
            for i in 0..n {
                if lo[i] == hi[i] {
                    continue;
                }
                let next = match set[i] {
                    Bound::Free if x[i] < lo[i] => Bound::Lower,
                    Bound::Free if x[i] > hi[i] => Bound::Upper,
                    Bound::Lower if grad[i] < 0.0 => Bound::Free,
                    Bound::Upper if grad[i] > 0.0 => Bound::Free,
                    s => s,
                };
                if next != set[i] {
                    set[i] = next;
                    changed = true;
                }
            }
            if !changed {
                return x;
            }
        }
        self.fallbacks += 1;
        self.enumerate(&g)
    }

    /// Solve with the given active set: returns x and the gradient H x - g.
    #[inline]
    fn solve_with(&self, set: &[Bound; MAX_ROTORS], g: &RotorVector) -> (RotorVector, RotorVector) {
        let mut xa = RotorVector::zeros();
        let mut mask = 0usize;
        for i in 0..self.qp.n {
            match set[i] {
                Bound::Free => mask |= 1 << i,
                Bound::Lower => xa[i] = self.qp.lower[i],
                Bound::Upper => xa[i] = self.qp.upper[i],
            }
        }
        let rhs = g - self.qp.h * xa;
        let x = self.hinv[mask] * rhs + xa;
        let grad = self.qp.h * x - g;
        (x, grad)
    }

    /// Exhaustive search over all 3^n active sets for the KKT point (a
    /// fixed rotor only at its bound).
    fn enumerate(&self, g: &RotorVector) -> RotorVector {
        let n = self.qp.n;
        let total = 3usize.pow(n as u32);
        let mut best: Option<(f64, RotorVector)> = None;
        for code in 0..total {
            let mut set = [Bound::Free; MAX_ROTORS];
            let mut c = code;
            let mut skip = false;
            for (i, s) in set.iter_mut().enumerate().take(n) {
                *s = match c % 3 {
                    0 => Bound::Free,
                    1 => Bound::Lower,
                    _ => Bound::Upper,
                };
                skip |= self.qp.lower[i] == self.qp.upper[i] && *s != Bound::Lower;
                c /= 3;
            }
            if skip {
                continue;
            }
            let (x, grad) = self.solve_with(&set, g);
            // KKT violation of this candidate.
            let mut viol: f64 = 0.0;
            for i in 0..n {
                if self.qp.lower[i] == self.qp.upper[i] {
                    continue; // a fixed rotor has no multiplier sign to respect
                }
                viol = viol.max(match set[i] {
                    Bound::Free => (self.qp.lower[i] - x[i]).max(x[i] - self.qp.upper[i]).max(0.0),
                    Bound::Lower => (-grad[i]).max(0.0),
                    Bound::Upper => grad[i].max(0.0),
                });
            }
            if best.as_ref().is_none_or(|(v, _)| viol < *v) {
                best = Some((viol, x));
            }
        }
        best.map(|(_, x)| x).unwrap_or_else(RotorVector::zeros)
    }
}
