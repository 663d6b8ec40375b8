//! A minimum-snap reference through waypoints (Mellinger and Kumar 2011),
//! ported from RotorPy 3.0.0's `MinSnap` (rotorpy/trajectories/minsnap.py:
//! `MinSnap.__init__`, `get_1d_constraints`, `H_fun`): one 7th-degree
//! polynomial per segment and axis, minimising the integral of the squared
//! snap subject to
//! - the waypoints at the segment ends, the segment durations |P_i+1 - P_i| / v_avg;
//! - velocity, acceleration, jerk and snap continuous at interior waypoints;
//! - rest at both ends: velocity, acceleration and jerk 0 at the start and the end;
//! - per segment and axis, the velocity at the segment's midpoint at most v_max.
//!
//! As RotorPy, waypoints within 0.1 m of the one before are dropped, and the
//! QP is solved per axis with an interior-point solver (RotorPy: cvxopt; here
//! clarabel). Two deviations, neither changing the optimum: each segment's
//! polynomial is written in its normalised time `s = (t - t_i) / T_i` in
//! [0, 1] (RotorPy uses `t - t_i`, whose powers reach `T_i^7`, 2.7e8 for a
//! 16 s segment, and condition the problem badly), and the cost of segment i
//! is weighted by `(T_min / T_i)^7`, the factor the change of variable
//! brings, divided by the constant `T_min^7`. Yaw is not planned: the
//! position loop holds the heading the scenario gives.

use clarabel::algebra::CscMatrix;
use clarabel::solver::{DefaultSettingsBuilder, DefaultSolver, IPSolver, SolverStatus, SupportedConeT};
use nalgebra::Vector3;

use super::trajectory::{Flat, Reference};

/// Polynomial degree per segment (RotorPy supports 7 only).
pub const DEGREE: usize = 7;
const N: usize = DEGREE + 1;
/// Waypoints closer than this to the previous one are dropped (m), as RotorPy's `seg_mask`.
pub const MIN_SEGMENT: f64 = 0.1;
/// RotorPy's default bound on the midpoint velocity of each segment and axis (m/s).
pub const DEFAULT_V_MAX: f64 = 3.0;

/// Why a min-snap reference could not be planned.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum MinSnapError {
    /// A value outside what the planner takes.
    #[error("min-snap reference: {0}")]
    Invalid(String),
    /// The solver did not solve an axis's QP.
    #[error("min-snap reference: the QP of axis {axis} was not solved (clarabel status {status})")]
    Solver {
        /// 0, 1, 2 for x, y, z.
        axis: usize,
        /// The solver's status.
        status: String,
    },
}

/// A minimum-snap trajectory through waypoints, at rest at both ends and
/// holding the last waypoint after it.
#[derive(Debug, Clone, PartialEq)]
pub struct MinSnap {
    /// The waypoints kept (m).
    points: Vec<Vector3<f64>>,
    /// Time at each kept waypoint (s), the first 0.
    times: Vec<f64>,
    /// Per segment, per axis, the coefficients `c_k` of `sum_k c_k s^k`, `s` in [0, 1].
    coeffs: Vec<[[f64; N]; 3]>,
    /// The curve sampled every [`SAMPLE_DT`] (the polyline path deviations are measured from).
    samples: Vec<Vector3<f64>>,
    /// Chunks of [`CHUNK`] sample segments: first sample and bounding box (lo, hi).
    chunks: Vec<(usize, Vector3<f64>, Vector3<f64>)>,
}

/// Sampling of the curve for path deviations (s): a chord of at most 2 cm at 2 m/s.
pub const SAMPLE_DT: f64 = 0.01;
/// Segments per bounding box of the sampled curve.
const CHUNK: usize = 64;

/// Squared distance from `r` to the segment `a`-`b`.
fn segment_d2(r: &Vector3<f64>, a: &Vector3<f64>, b: &Vector3<f64>) -> f64 {
    let d = b - a;
    let l2 = d.norm_squared();
    let t = if l2 > 0.0 { ((r - a).dot(&d) / l2).clamp(0.0, 1.0) } else { 0.0 };
    (r - a - d * t).norm_squared()
}

/// `d^n/ds^n s^k` at `s`, divided by nothing: `k! / (k-n)! s^(k-n)`.
fn dpow(k: usize, n: usize, s: f64) -> f64 {
    if k < n {
        return 0.0;
    }
    let mut f = 1.0;
    for j in 0..n {
        f *= (k - j) as f64;
    }
    f * s.powi((k - n) as i32)
}

/// `int_0^1 (d^4/ds^4 s^a)(d^4/ds^4 s^b) ds` for a, b >= 4 (H_fun at dt = 1).
fn snap_cost(a: usize, b: usize) -> f64 {
    if a < 4 || b < 4 {
        return 0.0;
    }
    let fa: f64 = (0..4).map(|j| (a - j) as f64).product();
    let fb: f64 = (0..4).map(|j| (b - j) as f64).product();
    fa * fb / (a + b - 7) as f64
}

/// Solve one axis: `x` the waypoints' coordinates, `t` the segment durations.
fn solve_axis(x: &[f64], t: &[f64], v_max: f64, axis: usize) -> Result<Vec<[f64; N]>, MinSnapError> {
    let m = t.len();
    let nv = N * m;
    let t_min = t.iter().copied().fold(f64::INFINITY, f64::min);
    // P: upper triangle, column by column.
    let (mut colptr, mut rowval, mut nzval) = (vec![0usize], Vec::new(), Vec::new());
    for (i, ti) in t.iter().enumerate() {
        let w = (t_min / ti).powi(7);
        for b in 0..N {
            for a in 0..=b {
                let v = w * snap_cost(a, b);
                if v != 0.0 {
                    rowval.push(N * i + a);
                    nzval.push(v);
                }
            }
            colptr.push(rowval.len());
        }
    }
    let p = CscMatrix::new(nv, nv, colptr, rowval, nzval);
    // Rows of the constraints, sparse: (column, value) pairs.
    type Row = Vec<(usize, f64)>;
    let row = |entries: &[(usize, usize, f64, f64)]| -> Row {
        // (segment, derivative order, s, factor)
        let mut r = Vec::new();
        for &(i, n, s, f) in entries {
            for k in n..N {
                r.push((N * i + k, f * dpow(k, n, s)));
            }
        }
        r
    };
    let mut eq: Vec<(Row, f64)> = Vec::new();
    for i in 0..m {
        eq.push((row(&[(i, 0, 0.0, 1.0)]), x[i]));
        eq.push((row(&[(i, 0, 1.0, 1.0)]), x[i + 1]));
        if i + 1 < m {
            // T_i^-n x_i^(n)(1) = T_i+1^-n x_i+1^(n)(0), the row scaled by T_i^n.
            for n in 1..=4 {
                let r = (t[i] / t[i + 1]).powi(n as i32);
                eq.push((row(&[(i, n, 1.0, 1.0), (i + 1, n, 0.0, -r)]), 0.0));
            }
        }
    }
    for n in 1..=3 {
        eq.push((row(&[(0, n, 0.0, 1.0)]), 0.0));
        eq.push((row(&[(m - 1, n, 1.0, 1.0)]), 0.0));
    }
    // The midpoint velocity bound: x_i'(1/2) / T_i <= v_max.
    let ineq: Vec<(Row, f64)> = (0..m).map(|i| (row(&[(i, 1, 0.5, 1.0)]), v_max * t[i])).collect();
    let rows: Vec<&(Row, f64)> = eq.iter().chain(&ineq).collect();
    let mut triplets: Vec<(usize, usize, f64)> = Vec::new();
    for (r, (coef, _)) in rows.iter().enumerate() {
        triplets.extend(coef.iter().filter(|(_, v)| *v != 0.0).map(|&(c, v)| (c, r, v)));
    }
    triplets.sort_by_key(|&(c, r, _)| (c, r));
    let (mut colptr, mut rowval, mut nzval) = (vec![0usize], Vec::new(), Vec::new());
    let mut k = 0;
    for j in 0..nv {
        while k < triplets.len() && triplets[k].0 == j {
            rowval.push(triplets[k].1);
            nzval.push(triplets[k].2);
            k += 1;
        }
        colptr.push(rowval.len());
    }
    let a = CscMatrix::new(rows.len(), nv, colptr, rowval, nzval);
    let b: Vec<f64> = rows.iter().map(|(_, v)| *v).collect();
    let cones = [SupportedConeT::ZeroConeT(eq.len()), SupportedConeT::NonnegativeConeT(ineq.len())];
    let settings = DefaultSettingsBuilder::default()
        .verbose(false)
        .tol_gap_abs(1e-12)
        .tol_gap_rel(1e-12)
        .tol_feas(1e-12)
        .max_iter(200)
        .build()
        .map_err(|e| MinSnapError::Invalid(format!("solver settings: {e:?}")))?;
    let q = vec![0.0; nv];
    let mut solver = DefaultSolver::new(&p, &q, &a, &b, &cones, settings)
        .map_err(|e| MinSnapError::Invalid(format!("the QP of axis {axis}: {e:?}")))?;
    solver.solve();
    let status = solver.solution.status;
    if !matches!(status, SolverStatus::Solved | SolverStatus::AlmostSolved) {
        return Err(MinSnapError::Solver { axis, status: format!("{status:?}") });
    }
    let c = &solver.solution.x;
    Ok((0..m).map(|i| std::array::from_fn(|k| c[N * i + k])).collect())
}

impl MinSnap {
    /// Plan through `points` (m) at average speed `v_avg` (m/s, > 0; the
    /// segment durations are their lengths over it) with the midpoint
    /// velocity bound `v_max` (m/s, > 0; RotorPy's default [`DEFAULT_V_MAX`]).
    pub fn new(points: &[Vector3<f64>], v_avg: f64, v_max: f64) -> Result<Self, MinSnapError> {
        if points.is_empty() {
            return Err(MinSnapError::Invalid("no waypoints: give at least one".into()));
        }
        if let Some(p) = points.iter().find(|p| !p.iter().all(|x| x.is_finite())) {
            return Err(MinSnapError::Invalid(format!("waypoint {:?} is not finite", p.as_slice())));
        }
        if !(v_avg.is_finite() && v_avg > 0.0 && v_max.is_finite() && v_max > 0.0) {
            return Err(MinSnapError::Invalid(format!(
                "average speed {v_avg} m/s and midpoint bound {v_max} m/s: both must be finite and > 0"
            )));
        }
        // RotorPy's seg_mask: keep the first point and every point more than
        // MIN_SEGMENT from the one given before it.
        let mut kept = vec![points[0]];
        for w in points.windows(2) {
            if (w[1] - w[0]).norm() > MIN_SEGMENT {
                kept.push(w[1]);
            }
        }
        let durations: Vec<f64> = kept.windows(2).map(|w| (w[1] - w[0]).norm() / v_avg).collect();
        let mut times = vec![0.0];
        for d in &durations {
            times.push(times[times.len() - 1] + d);
        }
        let mut coeffs = vec![[[0.0; N]; 3]; durations.len()];
        if !durations.is_empty() {
            for axis in 0..3 {
                let x: Vec<f64> = kept.iter().map(|p| p[axis]).collect();
                for (i, c) in solve_axis(&x, &durations, v_max, axis)?.into_iter().enumerate() {
                    coeffs[i][axis] = c;
                }
            }
        }
        let mut ms = Self { points: kept, times, coeffs, samples: Vec::new(), chunks: Vec::new() };
        ms.samples = ms.sampled(SAMPLE_DT);
        for start in (0..ms.samples.len().saturating_sub(1).max(1)).step_by(CHUNK) {
            let end = (start + CHUNK).min(ms.samples.len() - 1);
            let pts = &ms.samples[start..=end];
            let lo = pts.iter().fold(pts[0], |a, p| a.inf(p));
            let hi = pts.iter().fold(pts[0], |a, p| a.sup(p));
            ms.chunks.push((start, lo, hi));
        }
        Ok(ms)
    }

    /// Distance from `r` to the curve (m), measured to its polyline sampled
    /// every [`SAMPLE_DT`] (off the curve by at most a chord's sagitta, below
    /// 0.1 mm on the paper's mission).
    pub fn distance_to_path(&self, r: &Vector3<f64>) -> f64 {
        let n = self.samples.len();
        if n == 1 {
            return (r - self.samples[0]).norm();
        }
        let gap2 = |&(_, lo, hi): &(usize, Vector3<f64>, Vector3<f64>)| {
            (lo - r).sup(&(r - hi)).sup(&Vector3::zeros()).norm_squared()
        };
        let scan = |start: usize, best: f64| {
            (start..(start + CHUNK).min(n - 1))
                .fold(best, |b, k| b.min(segment_d2(r, &self.samples[k], &self.samples[k + 1])))
        };
        // The chunk whose box is nearest first: its distance prunes most of the others
        // (the minimum over the same segments, whatever the order).
        let first = (0..self.chunks.len()).min_by(|&a, &b| gap2(&self.chunks[a]).total_cmp(&gap2(&self.chunks[b])));
        let mut best = first.map_or(f64::INFINITY, |i| scan(self.chunks[i].0, f64::INFINITY));
        for (i, c) in self.chunks.iter().enumerate() {
            if Some(i) != first && gap2(c) < best {
                best = scan(c.0, best);
            }
        }
        best.sqrt()
    }

    /// The waypoints kept (m).
    pub fn points(&self) -> &[Vector3<f64>] {
        &self.points
    }

    /// The time at each kept waypoint (s).
    pub fn times(&self) -> &[f64] {
        &self.times
    }

    /// The reference and its derivatives at `t` (s): the first segment's
    /// polynomial before 0 is clamped to 0, and after the end the reference
    /// holds the last waypoint at rest.
    pub fn flat(&self, t: f64) -> Flat {
        let end = self.times[self.times.len() - 1];
        if self.coeffs.is_empty() || t.is_nan() {
            return Flat::at_rest(self.points[0]);
        }
        // At the end itself the last polynomial's (as RotorPy's `update`,
        // which clips t to the end): its snap is not constrained to 0.
        if t > end {
            return Flat::at_rest(self.points[self.points.len() - 1]);
        }
        let t = t.max(0.0);
        // The segment holding t: the last whose start is <= t.
        let i = self.times[1..self.times.len() - 1].partition_point(|&ti| ti <= t);
        let dur = self.times[i + 1] - self.times[i];
        let s = ((t - self.times[i]) / dur).clamp(0.0, 1.0);
        let mut d = [Vector3::zeros(); 5];
        for (n, dn) in d.iter_mut().enumerate() {
            let scale = dur.powi(-(n as i32));
            for axis in 0..3 {
                let c = &self.coeffs[i][axis];
                dn[axis] = scale * (n..N).map(|k| c[k] * dpow(k, n, s)).sum::<f64>();
            }
        }
        Flat { position: d[0], velocity: d[1], acceleration: d[2], jerk: d[3], snap: d[4] }
    }

    /// The curve sampled every `dt` (s) from start to end, both included.
    pub fn sampled(&self, dt: f64) -> Vec<Vector3<f64>> {
        let end = self.times[self.times.len() - 1];
        let n = if dt > 0.0 && end > 0.0 { (end / dt).ceil().min(1e7) as usize } else { 0 };
        let mut out: Vec<Vector3<f64>> = (0..n).map(|k| self.flat(k as f64 * dt).position).collect();
        out.push(self.points[self.points.len() - 1]);
        out
    }
}

impl Reference for MinSnap {
    fn position(&self, t: f64) -> Vector3<f64> {
        self.flat(t).position
    }

    fn duration(&self) -> f64 {
        self.times[self.times.len() - 1]
    }

    fn end(&self) -> Vector3<f64> {
        self.points[self.points.len() - 1]
    }

    fn waypoint_times(&self) -> Vec<f64> {
        self.times.clone()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn paper() -> Vec<Vector3<f64>> {
        [[0.0, 0.0, 0.0], [0.0, 0.0, 8.0], [8.0, 0.0, 8.0], [8.0, 8.0, 8.0], [8.0, 8.0, 0.0]]
            .iter()
            .map(|p| Vector3::from(*p))
            .collect()
    }

    #[test]
    fn snap_cost_is_h_fun_at_unit_duration() {
        // RotorPy's seventh_order_cost at dt = 1.
        let h = [
            [576.0, 1440.0, 2880.0, 5040.0],
            [1440.0, 4800.0, 10800.0, 20160.0],
            [2880.0, 10800.0, 25920.0, 50400.0],
            [5040.0, 20160.0, 50400.0, 100800.0],
        ];
        for (a, row) in h.iter().enumerate() {
            for (b, &v) in row.iter().enumerate() {
                assert_eq!(snap_cost(a + 4, b + 4), v, "{a} {b}");
            }
        }
    }

    #[test]
    fn passes_the_waypoints_at_rest_at_both_ends_and_is_smooth_inside() {
        for v in [0.5, 1.0, 2.0] {
            let ms = MinSnap::new(&paper(), v, DEFAULT_V_MAX).unwrap();
            assert_eq!(ms.times().len(), 5);
            assert!((ms.duration() - 32.0 / v).abs() < 1e-12);
            for (p, &t) in ms.points().iter().zip(ms.times()) {
                assert!((ms.flat(t).position - p).norm() < 1e-7, "v {v} t {t}: {:?}", ms.flat(t).position);
            }
            let (a, b) = (ms.flat(0.0), ms.flat(ms.duration() - 1e-12));
            for n in 1..=3 {
                assert!(a.derivative(n).norm() < 1e-6 && b.derivative(n).norm() < 1e-5, "v {v} n {n}");
            }
            let eps = 1e-7;
            for &t in &ms.times()[1..4] {
                let (l, r) = (ms.flat(t - eps), ms.flat(t + eps));
                for n in 0..=4 {
                    let scale = 1.0 + l.derivative(n).norm();
                    assert!(
                        (l.derivative(n) - r.derivative(n)).norm() < 1e-4 * scale,
                        "v {v}: derivative {n} jumps at t = {t}: {:?} -> {:?}",
                        l.derivative(n),
                        r.derivative(n)
                    );
                }
            }
        }
    }

    #[test]
    fn derivatives_are_those_of_the_position() {
        let ms = MinSnap::new(&paper(), 1.0, DEFAULT_V_MAX).unwrap();
        let h = 1e-5;
        for k in 1..300 {
            let t = k as f64 * 0.107;
            let (m, p) = (ms.flat(t - h), ms.flat(t + h));
            let f = ms.flat(t);
            for n in 1..=4 {
                let fd = (p.derivative(n - 1) - m.derivative(n - 1)) / (2.0 * h);
                assert!((fd - f.derivative(n)).norm() < 1e-4 * (1.0 + f.derivative(n).norm()), "t {t} n {n}");
            }
        }
    }

    #[test]
    fn refuses_bad_input_and_holds_a_single_point() {
        assert!(MinSnap::new(&[], 1.0, 3.0).is_err());
        assert!(MinSnap::new(&paper(), 0.0, 3.0).is_err());
        assert!(MinSnap::new(&paper(), 1.0, f64::NAN).is_err());
        assert!(MinSnap::new(&[Vector3::new(f64::INFINITY, 0.0, 0.0)], 1.0, 3.0).is_err());
        let one = MinSnap::new(&[Vector3::new(1.0, 2.0, 3.0), Vector3::new(1.0, 2.0, 3.05)], 1.0, 3.0).unwrap();
        assert_eq!(one.duration(), 0.0);
        assert_eq!(one.flat(5.0), Flat::at_rest(Vector3::new(1.0, 2.0, 3.0)));
    }
}
