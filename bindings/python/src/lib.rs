//! Python bindings of quadstep (module `quadstep`): the exact rotor
//! allocator over numpy batches, one simulated run as numpy arrays, and the
//! Monte Carlo study as columns ready for pandas.
//!
//! Units are SI throughout (N, N m, rad/s, m, s) except where a name says
//! otherwise (`phi_deg`, `*_rpm`). Every bad input raises `ValueError` with
//! the message the Rust library gives (what was wrong and what is allowed);
//! a batch names the row. Long calls release the GIL.
#![forbid(unsafe_code)]

use std::path::Path;
use std::time::Instant;

use nalgebra::Vector3;
use numpy::ndarray::{Array1, Array2};
use numpy::{AllowTypeChange, IntoPyArray, PyArrayLike2};
use pyo3::exceptions::{PyRuntimeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::PyDict;

use quadstep::allocation::{
    AllocationError, AllocatorKind, ExactSolver, MAX_ROTORS, QpData, Rotor, RotorGeometry, RotorLimits, Spin,
    TorqueBounds, Wrench,
};
use quadstep::control::LawKind;
use quadstep::params::{Override, Scenario};
use quadstep::sim::Uncertainty;
use quadstep::study::{RunOutcome, Shard, monte_carlo as run_monte_carlo};

fn value_error(e: impl std::fmt::Display) -> PyErr {
    PyValueError::new_err(e.to_string())
}

/// A value given once for all rotors or once per rotor.
#[derive(FromPyObject)]
enum PerRotor {
    One(f64),
    Each(Vec<f64>),
}

impl PerRotor {
    fn get(&self, name: &str, n: usize) -> PyResult<Vec<f64>> {
        match self {
            PerRotor::One(v) => Ok(vec![*v; n]),
            PerRotor::Each(v) if v.len() == n => Ok(v.clone()),
            PerRotor::Each(v) => Err(PyValueError::new_err(format!(
                "{name} has {} values: give one number for all rotors or exactly {n}, one per rotor",
                v.len()
            ))),
        }
    }
}

const DEFAULT_WEIGHTS: (f64, f64, f64, f64) = (10.0, 100.0, 100.0, 1.0);

/// The exact box-constrained allocator: from demanded wrenches
/// `[f, tau_x, tau_y, tau_z]` (N, N m, body axes) to rotor speeds (rad/s)
/// inside each rotor's limits, with the saturation status of every solve.
#[pyclass(name = "Allocator", module = "quadstep")]
struct PyAllocator {
    solver: ExactSolver,
    n: usize,
}

impl PyAllocator {
    fn build(
        geometry: RotorGeometry,
        speed_min: Vec<f64>,
        speed_max: Vec<f64>,
        weights: (f64, f64, f64, f64),
        rho: f64,
        objective: &str,
    ) -> PyResult<Self> {
        let bounds = match objective {
            "bounded" => TorqueBounds::ZeroToDemand,
            "wls" => TorqueBounds::Unbounded,
            other => {
                return Err(PyValueError::new_err(format!(
                    "objective = {other:?}: allowed \"bounded\" (each torque axis between zero and its demand, the default) or \"wls\" (weighted least squares without those bounds)"
                )));
            }
        };
        let n = geometry.len();
        let mut limits = RotorLimits::uniform(n, 0.0, 0.0);
        for i in 0..n {
            limits = limits.with_rotor(i, speed_min[i], speed_max[i]);
        }
        let w = [weights.0, weights.1, weights.2, weights.3];
        let qp = QpData::with_limits(&geometry, w, rho, &limits).map_err(value_error)?.with_torque_bounds(bounds);
        let solver = ExactSolver::from_qp(qp).map_err(value_error)?;
        Ok(Self { solver, n })
    }

    /// Allocate every row into `out` (sized for the batch); the first refused
    /// row stops the batch with its index.
    fn solve_all(&mut self, demands: &[[f64; 4]], out: &mut Columns) -> Result<(), (usize, AllocationError)> {
        let n = self.n;
        for (row, d) in demands.iter().enumerate() {
            let a = self.solver.allocate(&Wrench::from(*d)).map_err(|e| (row, e))?;
            let (speeds, at_min, at_max) =
                (&mut out.speeds[row * n..][..n], &mut out.at_min[row * n..][..n], &mut out.at_max[row * n..][..n]);
            for i in 0..n {
                speeds[i] = a.speeds[i];
                at_min[i] = a.rotors_at_min & (1 << i) != 0;
                at_max[i] = a.rotors_at_max & (1 << i) != 0;
            }
            let g = a.gave_way();
            out.gave_way[row * 4..][..4].copy_from_slice(&[g.thrust, g.roll, g.pitch, g.yaw]);
            out.wrench[row * 4..][..4].copy_from_slice(a.wrench.as_slice());
            out.exact[row] = g.none();
        }
        Ok(())
    }
}

/// The outputs of a batch, row-major.
struct Columns {
    speeds: Vec<f64>,
    wrench: Vec<f64>,
    gave_way: Vec<bool>,
    at_min: Vec<bool>,
    at_max: Vec<bool>,
    exact: Vec<bool>,
}

impl Columns {
    fn new(rows: usize, n: usize) -> PyResult<Self> {
        let (rn, r4) = (rows.checked_mul(n), rows.checked_mul(4));
        Ok(Self {
            speeds: buffer(rn, "speeds", rows)?,
            wrench: buffer(r4, "wrench", rows)?,
            gave_way: buffer(r4, "gave_way", rows)?,
            at_min: buffer(rn, "at_min", rows)?,
            at_max: buffer(rn, "at_max", rows)?,
            exact: buffer(Some(rows), "exact", rows)?,
        })
    }
}

fn rows_of(demands: &PyArrayLike2<'_, f64, AllowTypeChange>) -> PyResult<Vec<[f64; 4]>> {
    let view = demands.as_array();
    if view.ncols() != 4 {
        return Err(PyValueError::new_err(format!(
            "demands has shape {:?}: give an (N, 4) array of [f, tau_x, tau_y, tau_z] in N and N m",
            view.shape()
        )));
    }
    // The one copy of the batch: refused with MemoryError, not an abort, if it does not fit.
    let mut rows: Vec<[f64; 4]> = Vec::new();
    rows.try_reserve_exact(view.nrows()).map_err(|_| too_large("demands", view.nrows(), 32))?;
    match view.as_slice() {
        // C-contiguous (what np.asarray gives): one pass over the buffer.
        Some(flat) => rows.extend(flat.chunks_exact(4).map(|r| [r[0], r[1], r[2], r[3]])),
        None => rows.extend(view.rows().into_iter().map(|r| [r[0], r[1], r[2], r[3]])),
    }
    Ok(rows)
}

/// The MemoryError of a batch whose buffers do not fit: names the array and its size.
fn too_large(what: &str, rows: usize, bytes_per_row: usize) -> PyErr {
    pyo3::exceptions::PyMemoryError::new_err(format!(
        "{what}: {rows} rows need {:.3e} bytes, more than this machine can give: allocate in smaller batches",
        rows as f64 * bytes_per_row as f64
    ))
}

/// A zeroed buffer of `len` values, or a MemoryError naming `what`.
fn buffer<T: Clone + Default>(len: Option<usize>, what: &str, rows: usize) -> PyResult<Vec<T>> {
    let len = len.ok_or_else(|| too_large(what, rows, usize::MAX / rows.max(1)))?;
    let mut v = Vec::new();
    v.try_reserve_exact(len).map_err(|_| too_large(what, rows, len / rows.max(1) * std::mem::size_of::<T>()))?;
    v.resize(len, T::default());
    Ok(v)
}

/// The demands a call gives, as rows: an (N, 4) array or one row of 4, of
/// real numbers. A complex or masked array, or one of another shape, is
/// refused with a ValueError naming it (numpy would drop the imaginary part
/// or the mask silently).
fn demand_rows(py: Python<'_>, demands: &Bound<'_, PyAny>) -> PyResult<Vec<[f64; 4]>> {
    let np = py.import("numpy")?;
    if np.getattr("ma")?.call_method1("isMaskedArray", (demands,))?.is_truthy()? {
        return Err(PyValueError::new_err(
            "demands is a masked array: give a plain (N, 4) array (the mask would be dropped); fill or drop the masked rows first",
        ));
    }
    if np.call_method1("iscomplexobj", (demands,))?.is_truthy()? {
        return Err(PyValueError::new_err(
            "demands is complex: give real numbers [f, tau_x, tau_y, tau_z] in N and N m (the imaginary part would be dropped)",
        ));
    }
    let arr = np.call_method1("atleast_2d", (np.call_method1("asarray", (demands, "float64"))?,))?;
    let ndim: usize = arr.getattr("ndim")?.extract()?;
    if ndim != 2 {
        let shape: Vec<usize> = arr.getattr("shape")?.extract()?;
        return Err(PyValueError::new_err(format!(
            "demands has shape {shape:?}: give an (N, 4) array (or one row of 4) of [f, tau_x, tau_y, tau_z] in N and N m"
        )));
    }
    let demands: PyArrayLike2<'_, f64, AllowTypeChange> = arr.extract()?;
    rows_of(&demands)
}

/// A row-major buffer as an (rows, cols) array (its length is rows * cols by construction).
fn grid<T>(v: Vec<T>, rows: usize, cols: usize) -> PyResult<Array2<T>> {
    Array2::from_shape_vec((rows, cols), v)
        .map_err(|e| PyRuntimeError::new_err(format!("internal: a {rows} x {cols} result has the wrong length: {e}")))
}

#[pymethods]
impl PyAllocator {
    /// Allocator(positions, spins, k_f, k_tau, speed_max, speed_min=0.0,
    /// weights=(10, 100, 100, 1), rho=1e-9)
    ///
    /// positions: (n, 3) rotor hub positions in body axes (m), 4 <= n <= 8;
    /// spins: n of "cw"/"ccw" seen from above; k_f (N s^2), k_tau (N m s^2),
    /// speed_min, speed_max (rad/s): one number or one per rotor (a failed
    /// rotor has speed_min = speed_max = 0); weights: [thrust, roll, pitch,
    /// yaw] priorities of the wrench error; rho: relative regulariser;
    /// objective: "bounded" (each torque axis delivered between zero and its
    /// demand, never reversed or enlarged; the default) or "wls" (weighted
    /// least squares without those bounds).
    #[new]
    #[pyo3(signature = (positions, spins, k_f, k_tau, speed_max, speed_min = PerRotor::One(0.0), weights = DEFAULT_WEIGHTS, rho = 1e-9, objective = "bounded"))]
    #[allow(clippy::too_many_arguments)]
    fn new(
        positions: PyArrayLike2<'_, f64, AllowTypeChange>,
        spins: Vec<String>,
        k_f: PerRotor,
        k_tau: PerRotor,
        speed_max: PerRotor,
        speed_min: PerRotor,
        weights: (f64, f64, f64, f64),
        rho: f64,
        objective: &str,
    ) -> PyResult<Self> {
        let p = positions.as_array();
        let n = p.nrows();
        if p.ncols() != 3 || !(4..=MAX_ROTORS).contains(&n) {
            return Err(PyValueError::new_err(format!(
                "positions has shape {:?}: give an (n, 3) array of hub positions in body axes (m), 4 <= n <= {MAX_ROTORS}",
                p.shape()
            )));
        }
        if spins.len() != n {
            return Err(PyValueError::new_err(format!(
                "spins has {} entries: give exactly {n}, one per rotor",
                spins.len()
            )));
        }
        let (kf, kt) = (k_f.get("k_f", n)?, k_tau.get("k_tau", n)?);
        let mut rotors = Vec::with_capacity(n);
        for i in 0..n {
            let spin = match spins[i].to_ascii_lowercase().as_str() {
                "cw" => Spin::Cw,
                "ccw" => Spin::Ccw,
                other => {
                    return Err(PyValueError::new_err(format!(
                        "spins[{i}] = {other:?}: allowed \"cw\" or \"ccw\" (seen from above)"
                    )));
                }
            };
            rotors.push(Rotor {
                position: Vector3::new(p[(i, 0)], p[(i, 1)], p[(i, 2)]),
                spin,
                k_f: kf[i],
                k_tau: kt[i],
            });
        }
        let geometry = RotorGeometry::new(&rotors).map_err(value_error)?;
        Self::build(geometry, speed_min.get("speed_min", n)?, speed_max.get("speed_max", n)?, weights, rho, objective)
    }

    /// The `+` layout (rotor 1 on x_b, numbering clockwise seen from above,
    /// rotors 1 and 3 clockwise): arm length (m), k_f, k_tau, speed limits (rad/s).
    #[staticmethod]
    #[pyo3(signature = (arm_length, k_f, k_tau, speed_max, speed_min = PerRotor::One(0.0), weights = DEFAULT_WEIGHTS, rho = 1e-9, objective = "bounded"))]
    #[allow(clippy::too_many_arguments)] // the Python signature: keyword arguments with defaults
    fn plus(
        arm_length: f64,
        k_f: f64,
        k_tau: f64,
        speed_max: PerRotor,
        speed_min: PerRotor,
        weights: (f64, f64, f64, f64),
        rho: f64,
        objective: &str,
    ) -> PyResult<Self> {
        let g = RotorGeometry::plus(arm_length, k_f, k_tau).map_err(value_error)?;
        Self::build(g, speed_min.get("speed_min", 4)?, speed_max.get("speed_max", 4)?, weights, rho, objective)
    }

    /// The `X` layout (the `+` layout turned by 45 degrees about z_b).
    #[staticmethod]
    #[pyo3(signature = (arm_length, k_f, k_tau, speed_max, speed_min = PerRotor::One(0.0), weights = DEFAULT_WEIGHTS, rho = 1e-9, objective = "bounded"))]
    #[allow(clippy::too_many_arguments)] // the Python signature: keyword arguments with defaults
    fn x(
        arm_length: f64,
        k_f: f64,
        k_tau: f64,
        speed_max: PerRotor,
        speed_min: PerRotor,
        weights: (f64, f64, f64, f64),
        rho: f64,
        objective: &str,
    ) -> PyResult<Self> {
        let g = RotorGeometry::x(arm_length, k_f, k_tau).map_err(value_error)?;
        Self::build(g, speed_min.get("speed_min", 4)?, speed_max.get("speed_max", 4)?, weights, rho, objective)
    }

    /// The vehicle, limits and allocation weights of a scenario file, or of
    /// the built-in paper scenario when `config` is None.
    #[staticmethod]
    #[pyo3(signature = (config = None))]
    fn from_scenario(config: Option<String>) -> PyResult<Self> {
        let sc = Scenario::configuration_or_paper(config.as_deref().map(Path::new)).map_err(value_error)?;
        let (v, a) = (sc.vehicle(), sc.allocation());
        let n = v.geometry.len();
        let w = (a.weights[0], a.weights[1], a.weights[2], a.weights[3]);
        // The scenario's allocator decides the objective (clip and px4 are not the exact solver: refused).
        let objective = match a.allocator {
            AllocatorKind::Exact | AllocatorKind::Clarabel => "bounded",
            AllocatorKind::ExactWls | AllocatorKind::ClarabelWls => "wls",
            AllocatorKind::Clip | AllocatorKind::Px4 => {
                return Err(PyValueError::new_err(format!(
                    "the scenario's allocator is {:?}: Allocator.from_scenario builds the exact solver, so allocation.allocator must be exact, exact-wls, clarabel or clarabel-wls",
                    a.allocator.name()
                )));
            }
        };
        Self::build(v.geometry.clone(), vec![v.speed_min; n], vec![v.speed_max; n], w, a.regularization, objective)
    }

    /// Number of rotors.
    #[getter]
    fn n_rotors(&self) -> usize {
        self.n
    }

    /// Full scale of each wrench axis [f, tau_x, tau_y, tau_z] (all rotors at full speed).
    #[getter]
    fn axis_scale<'py>(&self, py: Python<'py>) -> Bound<'py, numpy::PyArray1<f64>> {
        Array1::from_iter(self.solver.qp().axis_scale.iter().copied()).into_pyarray(py)
    }

    /// Allocate a batch: `demands` is an (N, 4) array (or one row of 4) of
    /// `[f, tau_x, tau_y, tau_z]` (N, N m). Returns a dict of arrays:
    /// `speeds` (N, n) rad/s, `wrench` (N, 4) achieved, `gave_way` (N, 4)
    /// bool per axis [thrust, roll, pitch, yaw], `exact` (N,) bool,
    /// `at_min` / `at_max` (N, n) bool per rotor. The GIL is released while it runs.
    fn allocate<'py>(&mut self, py: Python<'py>, demands: &Bound<'py, PyAny>) -> PyResult<Bound<'py, PyDict>> {
        let rows = demand_rows(py, demands)?;
        let (n, len) = (self.n, rows.len());
        let mut cols = Columns::new(len, n)?;
        let result = py.detach(|| self.solve_all(&rows, &mut cols));
        if let Err((row, e)) = result {
            return Err(PyValueError::new_err(format!("demands row {row}: {e}")));
        }
        let d = PyDict::new(py);
        d.set_item("speeds", grid(cols.speeds, len, n)?.into_pyarray(py))?;
        d.set_item("wrench", grid(cols.wrench, len, 4)?.into_pyarray(py))?;
        d.set_item("gave_way", grid(cols.gave_way, len, 4)?.into_pyarray(py))?;
        d.set_item("exact", Array1::from(cols.exact).into_pyarray(py))?;
        d.set_item("at_min", grid(cols.at_min, len, n)?.into_pyarray(py))?;
        d.set_item("at_max", grid(cols.at_max, len, n)?.into_pyarray(py))?;
        Ok(d)
    }

    /// Benchmark hook: the median over `repeats` of the time (ns per demand)
    /// the Rust solver alone takes for these demands, without numpy in the
    /// loop; the figure `allocate` is compared with.
    #[pyo3(signature = (demands, repeats = 5))]
    fn native_ns_per_demand(&mut self, py: Python<'_>, demands: &Bound<'_, PyAny>, repeats: usize) -> PyResult<f64> {
        let rows = demand_rows(py, demands)?;
        if rows.is_empty() || !(1..=1000).contains(&repeats) {
            return Err(PyValueError::new_err("give at least one demand and repeats in 1..=1000"));
        }
        // A time for demands that are not numbers would time the refusal, not the solver.
        if let Some(i) = rows.iter().position(|r| !r.iter().all(|x| x.is_finite())) {
            return Err(PyValueError::new_err(format!(
                "demands row {i} = {:?} is not finite: the benchmark times the solver on finite demands",
                rows[i]
            )));
        }
        let solver = &mut self.solver;
        let times = py.detach(|| {
            let mut times = Vec::with_capacity(repeats);
            for _ in 0..repeats {
                let start = Instant::now();
                for d in &rows {
                    // The whole allocation, kept (as the criterion bench keeps it).
                    let _ = std::hint::black_box(solver.allocate(std::hint::black_box(&Wrench::from(*d))));
                }
                times.push(start.elapsed().as_secs_f64() * 1e9 / rows.len() as f64);
            }
            times.sort_by(f64::total_cmp);
            times
        });
        Ok(times[times.len() / 2])
    }
}

/// Overrides of the scenario a Python call may give, validated like the file.
fn overrides(
    law: Option<&str>,
    k5: Option<f64>,
    k6: Option<f64>,
    psi_deg: Option<f64>,
    tau_m: Option<f64>,
    allocator: Option<&str>,
) -> PyResult<Vec<Override>> {
    let mut o = Vec::new();
    if let Some(l) = law {
        o.push(Override::Law(l.parse::<LawKind>().map_err(value_error)?));
    }
    if let Some(a) = allocator {
        o.push(Override::Allocator(a.parse().map_err(value_error)?));
    }
    o.extend(psi_deg.map(Override::PsiDeg));
    o.extend(tau_m.map(Override::TauM));
    // k5 and k6 are the two gains in their places of the law flown: the
    // backstepping laws' k5, k6, a peer law's own ([`Override::primary`]).
    o.extend(k5.map(Override::K5));
    o.extend(k6.map(Override::K6));
    Ok(o)
}

/// The scenario of `config` (or the paper's) with `o`; `K5` and `K6` go to
/// the gains in k5's and k6's places of the law it then flies.
fn scenario(config: Option<&str>, o: &[Override]) -> PyResult<Scenario> {
    let base = Scenario::configuration_or_paper(config.map(Path::new)).map_err(value_error)?;
    let (gains, rest): (Vec<Override>, Vec<Override>) =
        o.iter().partition(|x| matches!(x, Override::K5(_) | Override::K6(_)));
    let sc = base.with(&rest).map_err(value_error)?;
    let law = Some(sc.attitude().law);
    let gains: Vec<Override> = gains
        .into_iter()
        .map(|x| match x {
            Override::K5(k) => Override::primary(law, 0, k),
            Override::K6(k) => Override::primary(law, 1, k),
            other => other,
        })
        .collect();
    sc.with(&gains).map_err(value_error)
}

/// One simulated run's samples, one row per control step.
#[derive(Default)]
struct TraceColumns {
    t: Vec<f64>,
    r: Vec<f64>,
    v: Vec<f64>,
    q: Vec<f64>,
    w: Vec<f64>,
    rotor: Vec<f64>,
    rotor_cmd: Vec<f64>,
    r_d: Vec<f64>,
    q_d: Vec<f64>,
    phi_deg: Vec<f64>,
    f: Vec<f64>,
    tau: Vec<f64>,
    v2: Vec<f64>,
    saturated: Vec<bool>,
}

/// simulate(speed, seed=0, config=None, ideal=False, law=None, k5=None,
/// k6=None, psi_deg=None, tau_m=None, allocator=None)
///
/// Fly the scenario's waypoint mission at `speed` (m/s) with run seed
/// `seed`; `ideal` switches off model error, sensor noise and disturbances.
/// `k5`, `k6` are the law's two gains in k5's and k6's places: a peer law's
/// own (se3: k_r, k_w; px4: roll_p, rollrate_p; indi: k_att, k_rate).
/// Returns a dict of numpy arrays, one row per control step: `t` (s), `r`,
/// `v`, `r_d` (inertial, m, m/s), `q`, `q_d` ([q1 q2 q3 q4], scalar last),
/// `w` (body, rad/s), `rotor`, `rotor_cmd` (rad/s), `phi_deg`, `f` (N), `tau`
/// (N m), `v2`, `saturated`; and `outcome`: "completed", or why the run
/// stopped (its samples up to then are kept).
#[pyfunction]
#[pyo3(signature = (speed, seed = 0, config = None, ideal = false, law = None, k5 = None, k6 = None, psi_deg = None, tau_m = None, allocator = None))]
#[allow(clippy::too_many_arguments)]
fn simulate<'py>(
    py: Python<'py>,
    speed: f64,
    seed: u64,
    config: Option<String>,
    ideal: bool,
    law: Option<String>,
    k5: Option<f64>,
    k6: Option<f64>,
    psi_deg: Option<f64>,
    tau_m: Option<f64>,
    allocator: Option<String>,
) -> PyResult<Bound<'py, PyDict>> {
    let o = overrides(law.as_deref(), k5, k6, psi_deg, tau_m, allocator.as_deref())?;
    let sc = scenario(config.as_deref(), &o)?;
    let unc = if ideal { Uncertainty::NONE } else { Uncertainty::ALL };
    let builder = sc.run_builder(speed).map_err(|e| PyValueError::new_err(format!("speed: {e}")))?;
    let mut sim = builder.uncertainty(unc).seed(seed).build().map_err(value_error)?;
    let n = sim.n_rotors();
    let (cols, outcome) = py.detach(move || {
        let mut c = TraceColumns::default();
        let result = sim.run(|s| {
            c.t.push(s.t);
            c.r.extend_from_slice(s.r.as_slice());
            c.v.extend_from_slice(s.v.as_slice());
            c.q.extend_from_slice(s.q.as_slice());
            c.w.extend_from_slice(s.w.as_slice());
            c.rotor.extend_from_slice(&s.rotor.as_slice()[..n]);
            c.rotor_cmd.extend_from_slice(&s.rotor_cmd.as_slice()[..n]);
            c.r_d.extend_from_slice(s.r_d.as_slice());
            c.q_d.extend_from_slice(s.q_d.as_slice());
            c.phi_deg.push(s.phi.to_degrees());
            c.f.push(s.f);
            c.tau.extend_from_slice(s.tau.as_slice());
            c.v2.push(s.v2);
            c.saturated.push(s.saturated);
        });
        let outcome = match result {
            Ok(_) => "completed".to_string(),
            Err(e) => e.to_string(),
        };
        (c, outcome)
    });
    let len = cols.t.len();
    let d = PyDict::new(py);
    d.set_item("t", Array1::from(cols.t).into_pyarray(py))?;
    for (name, v, k) in [
        ("r", cols.r, 3),
        ("v", cols.v, 3),
        ("q", cols.q, 4),
        ("w", cols.w, 3),
        ("rotor", cols.rotor, n),
        ("rotor_cmd", cols.rotor_cmd, n),
        ("r_d", cols.r_d, 3),
        ("q_d", cols.q_d, 4),
        ("tau", cols.tau, 3),
    ] {
        d.set_item(name, grid(v, len, k)?.into_pyarray(py))?;
    }
    d.set_item("phi_deg", Array1::from(cols.phi_deg).into_pyarray(py))?;
    d.set_item("f", Array1::from(cols.f).into_pyarray(py))?;
    d.set_item("v2", Array1::from(cols.v2).into_pyarray(py))?;
    d.set_item("saturated", Array1::from(cols.saturated).into_pyarray(py))?;
    d.set_item("outcome", outcome)?;
    Ok(d)
}

/// monte_carlo(config=None, law=None, runs=None, seed=None, k5=None, k6=None, tau_m=None)
///
/// The scenario's Monte Carlo study (every speed, `runs` runs each, seeded,
/// on all cores). Returns a dict: `runs`, a dict of equal-length columns
/// (one row per run: `speed`, `run`, `seed`, `outcome`, `peak_phi_deg`,
/// `rms_path_deviation`, `max_path_deviation`, `time_to_p5` (NaN if never),
/// `time_saturated`, `final_distance`, `rpm_min`, `rpm_max`, `thrust_min`,
/// `thrust_max`) ready for `pandas.DataFrame(result["runs"])`; and
/// `config_hash`, `law`, `speeds`, `steps`, `wall_seconds`.
#[pyfunction]
#[pyo3(signature = (config = None, law = None, runs = None, seed = None, k5 = None, k6 = None, tau_m = None))]
#[allow(clippy::too_many_arguments)]
fn monte_carlo<'py>(
    py: Python<'py>,
    config: Option<String>,
    law: Option<String>,
    runs: Option<usize>,
    seed: Option<u64>,
    k5: Option<f64>,
    k6: Option<f64>,
    tau_m: Option<f64>,
) -> PyResult<Bound<'py, PyDict>> {
    let mut o = overrides(law.as_deref(), k5, k6, None, tau_m, None)?;
    o.extend(runs.map(Override::Runs));
    o.extend(seed.map(Override::MonteCarloSeed));
    let sc = scenario(config.as_deref(), &o)?;
    let res =
        py.detach(|| run_monte_carlo(&sc, Shard::ALL, &|| {})).map_err(|e| PyRuntimeError::new_err(e.to_string()))?;
    let rows = &res.runs;
    let col = |f: &dyn Fn(&quadstep::study::RunRecord) -> f64| Array1::from_iter(rows.iter().map(f));
    let runs = PyDict::new(py);
    runs.set_item("speed", col(&|r| res.speeds[r.speed_index]).into_pyarray(py))?;
    runs.set_item("run", Array1::from_iter(rows.iter().map(|r| r.run as u64)).into_pyarray(py))?;
    runs.set_item("seed", Array1::from_iter(rows.iter().map(|r| r.seed)).into_pyarray(py))?;
    let outcome: Vec<String> = rows
        .iter()
        .map(|r| match &r.outcome {
            RunOutcome::Completed => "completed".to_string(),
            RunOutcome::Diverged { time, reason } => format!("diverged at t = {time:.3} s: {reason}"),
        })
        .collect();
    runs.set_item("outcome", outcome)?;
    runs.set_item("peak_phi_deg", col(&|r| r.peak_phi_deg).into_pyarray(py))?;
    runs.set_item("rms_path_deviation", col(&|r| r.rms_path_deviation).into_pyarray(py))?;
    runs.set_item("max_path_deviation", col(&|r| r.max_path_deviation).into_pyarray(py))?;
    runs.set_item("time_to_p5", col(&|r| r.time_to_p5.unwrap_or(f64::NAN)).into_pyarray(py))?;
    runs.set_item("time_saturated", col(&|r| r.time_saturated).into_pyarray(py))?;
    runs.set_item("final_distance", col(&|r| r.final_distance).into_pyarray(py))?;
    runs.set_item("rpm_min", col(&|r| r.rotor_rpm_range[0]).into_pyarray(py))?;
    runs.set_item("rpm_max", col(&|r| r.rotor_rpm_range[1]).into_pyarray(py))?;
    runs.set_item("thrust_min", col(&|r| r.thrust_range[0]).into_pyarray(py))?;
    runs.set_item("thrust_max", col(&|r| r.thrust_range[1]).into_pyarray(py))?;
    let d = PyDict::new(py);
    d.set_item("runs", runs)?;
    d.set_item("config_hash", &res.config_hash)?;
    d.set_item("law", res.law.as_str())?;
    d.set_item("speeds", res.speeds.clone())?;
    d.set_item("steps", res.steps)?;
    d.set_item("wall_seconds", res.wall_seconds)?;
    Ok(d)
}

/// quadstep: quadrotor attitude-control workbench (rotor allocation under
/// limits, simulation, Monte Carlo).
#[pymodule(name = "quadstep")]
fn quadstep_module(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<PyAllocator>()?;
    m.add_function(wrap_pyfunction!(simulate, m)?)?;
    m.add_function(wrap_pyfunction!(monte_carlo, m)?)?;
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    Ok(())
}
