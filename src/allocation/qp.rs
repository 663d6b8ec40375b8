//! The allocation QP solved by clarabel (an interior-point reference), with
//! or without the torque bounds of [`TorqueBounds::ZeroToDemand`].
//!
//! One [`DefaultSolver`] is built at construction and reused: each call only
//! updates the linear term `q = -B d` (presolve off, so data updates are
//! allowed; verbose off). Tolerances are tightened to 1e-13 so the reference
//! is accurate enough to validate the exact solver at 1e-6. Any status but
//! `Solved` is returned as [`AllocationError::Solver`]: there is no silent
//! fallback in a reference.

use clarabel::algebra::CscMatrix;
use clarabel::solver::{
    DefaultSettings, DefaultSettingsBuilder, DefaultSolver, IPSolver, SolverStatus, SupportedConeT,
};

use super::geometry::{RotorGeometry, RotorVector, Wrench};
use super::problem::{Allocation, AllocationError, QpData, RotorLimits, TorqueBounds};

/// clarabel-backed solver of the allocation QP.
pub struct ClarabelSolver {
    qp: QpData,
    solver: DefaultSolver<f64>,
    q: Vec<f64>,
}

/// The solved x, or the status as an error.
fn solution(solver: &DefaultSolver<f64>, n: usize) -> Result<RotorVector, AllocationError> {
    let status = solver.solution.status;
    if status != SolverStatus::Solved {
        return Err(AllocationError::Solver(status_name(status)));
    }
    let mut x = RotorVector::zeros();
    for i in 0..n {
        x[i] = solver.solution.x[i];
    }
    Ok(x)
}

/// P: the upper triangle of H, column by column.
fn hessian(qp: &QpData) -> CscMatrix<f64> {
    let n = qp.n;
    let (mut colptr, mut rowval, mut nzval) = (vec![0usize], Vec::new(), Vec::new());
    for j in 0..n {
        for i in 0..=j {
            rowval.push(i);
            nzval.push(qp.h[(i, j)]);
        }
        colptr.push(rowval.len());
    }
    CscMatrix::new(n, n, colptr, rowval, nzval)
}

/// The constraints `A x + s = b`, `s` in the cones: first, with the torque
/// bounds of demand `d`, one zero-cone row `(M S x)_k = 0` per torque axis
/// demanded zero; then the box, `x <= upper` and `-x <= -lower`; then per
/// other torque axis `(M S x)_k <= hi_k` and `-(M S x)_k <= -lo_k`. Without
/// `d`, the box alone.
fn constraints(qp: &QpData, d: Option<&Wrench>) -> (CscMatrix<f64>, Vec<f64>, Vec<SupportedConeT<f64>>) {
    let n = qp.n;
    let (lo, hi) = match d {
        Some(d) => qp.axis_bounds(d),
        None => (Wrench::repeat(f64::NEG_INFINITY), Wrench::repeat(f64::INFINITY)),
    };
    let equal: Vec<usize> = (1..4).filter(|&k| lo[k] == hi[k]).collect();
    let slab: Vec<usize> = (1..4).filter(|&k| lo[k] < hi[k] && lo[k].is_finite() && hi[k].is_finite()).collect();
    let ne = equal.len();
    let rows = ne + 2 * n + 2 * slab.len();
    let ms = |k: usize, j: usize| qp.mixer[(k, j)] * qp.scale[j];
    let (mut colptr, mut rowval, mut nzval) = (vec![0usize], Vec::new(), Vec::new());
    for j in 0..n {
        for (r, &k) in equal.iter().enumerate() {
            rowval.push(r);
            nzval.push(ms(k, j));
        }
        rowval.extend_from_slice(&[ne + j, ne + n + j]);
        nzval.extend_from_slice(&[1.0, -1.0]);
        for (r, &k) in slab.iter().enumerate() {
            rowval.extend_from_slice(&[ne + 2 * n + 2 * r, ne + 2 * n + 2 * r + 1]);
            nzval.extend_from_slice(&[ms(k, j), -ms(k, j)]);
        }
        colptr.push(rowval.len());
    }
    let a = CscMatrix::new(rows, n, colptr, rowval, nzval);
    let mut b = vec![0.0; rows];
    for i in 0..n {
        b[ne + i] = qp.upper[i];
        b[ne + n + i] = -qp.lower[i];
    }
    for (r, &k) in slab.iter().enumerate() {
        b[ne + 2 * n + 2 * r] = hi[k];
        b[ne + 2 * n + 2 * r + 1] = -lo[k];
    }
    let mut cones = Vec::new();
    if ne > 0 {
        cones.push(SupportedConeT::ZeroConeT(ne));
    }
    cones.push(SupportedConeT::NonnegativeConeT(rows - ne));
    (a, b, cones)
}

impl std::fmt::Debug for ClarabelSolver {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("ClarabelSolver").field("n", &self.qp.n).finish()
    }
}

fn settings() -> DefaultSettings<f64> {
    DefaultSettingsBuilder::default()
        .verbose(false)
        .presolve_enable(false)
        .tol_gap_abs(1e-13)
        .tol_gap_rel(1e-13)
        .tol_feas(1e-13)
        .tol_ktratio(1e-11)
        .iterative_refinement_reltol(1e-15)
        .iterative_refinement_abstol(1e-15)
        .max_iter(200)
        .build()
        .expect("static clarabel settings are valid")
}

/// The name of a clarabel status, as its `Debug` form spells it.
fn status_name(status: SolverStatus) -> &'static str {
    match status {
        SolverStatus::Unsolved => "Unsolved",
        SolverStatus::Solved => "Solved",
        SolverStatus::PrimalInfeasible => "PrimalInfeasible",
        SolverStatus::DualInfeasible => "DualInfeasible",
        SolverStatus::AlmostSolved => "AlmostSolved",
        SolverStatus::AlmostPrimalInfeasible => "AlmostPrimalInfeasible",
        SolverStatus::AlmostDualInfeasible => "AlmostDualInfeasible",
        SolverStatus::MaxIterations => "MaxIterations",
        SolverStatus::MaxTime => "MaxTime",
        SolverStatus::NumericalError => "NumericalError",
        SolverStatus::InsufficientProgress => "InsufficientProgress",
        SolverStatus::CallbackTerminated => "CallbackTerminated",
    }
}

impl ClarabelSolver {
    /// A solver for `geometry` with weights `[thrust, roll, pitch, yaw]`,
    /// relative regulariser `rho` and speed limits (rad/s).
    pub fn new(
        geometry: &RotorGeometry,
        weights: [f64; 4],
        rho: f64,
        speed_min: f64,
        speed_max: f64,
    ) -> Result<Self, AllocationError> {
        Self::from_qp(QpData::new(geometry, weights, rho, speed_min, speed_max)?)
    }

    /// A solver with limits of each rotor (a failed rotor at `[0, 0]`).
    pub fn with_limits(
        geometry: &RotorGeometry,
        weights: [f64; 4],
        rho: f64,
        limits: &RotorLimits,
    ) -> Result<Self, AllocationError> {
        Self::from_qp(QpData::with_limits(geometry, weights, rho, limits)?)
    }

    /// A solver of already validated QP data.
    pub fn from_qp(qp: QpData) -> Result<Self, AllocationError> {
        let n = qp.n;
        let p = hessian(&qp);
        let (a, b, cones) = constraints(&qp, None);
        let q = vec![0.0; n];
        let solver = DefaultSolver::new(&p, &q, &a, &b, &cones, settings())
            .map_err(|_| AllocationError::Solver("setup failed"))?;
        Ok(Self { qp, solver, q })
    }

    /// The QP this solver solves.
    pub fn qp(&self) -> &QpData {
        &self.qp
    }

    /// The scaled optimum x for a checked demand.
    pub fn solve_scaled(&mut self, d: &Wrench) -> Result<RotorVector, AllocationError> {
        let g = self.qp.g(d);
        for i in 0..self.qp.n {
            self.q[i] = -g[i];
        }
        if self.qp.torque_bounds == TorqueBounds::ZeroToDemand {
            // The torque rows depend on the demand, and a zero demand makes
            // its axis an equality (a zero cone, which an interior point
            // needs: two opposite inequalities have no interior), so the
            // reference builds its problem afresh for each demand.
            let (a, b, cones) = constraints(&self.qp, Some(d));
            let mut solver = DefaultSolver::new(&hessian(&self.qp), &self.q, &a, &b, &cones, settings())
                .map_err(|_| AllocationError::Solver("setup failed"))?;
            solver.solve();
            return solution(&solver, self.qp.n);
        }
        self.solver.update_q(&self.q).map_err(|_| AllocationError::Solver("data update failed"))?;
        self.solver.solve();
        solution(&self.solver, self.qp.n)
    }

    /// Allocate the demand `[f, tau_x, tau_y, tau_z]` (N, N m, body).
    pub fn allocate(&mut self, d: &Wrench) -> Result<Allocation, AllocationError> {
        self.qp.check_demand(d)?;
        let x = self.solve_scaled(d)?;
        Ok(self.qp.finish(&x, d))
    }
}
