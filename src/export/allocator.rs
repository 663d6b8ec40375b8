//! The allocator of a C export: the scenario's exact solver (the bounded
//! QP of `quadstep_alloc`, `TorqueBounds::ZeroToDemand`) with its tables
//! computed here, at export time, by the Rust solver of each working type
//! (the double build reads the f64 solver's numbers, the float build the f32
//! solver's), and its per-solve algorithm in C (`allocator.c`, a port of
//! crates/alloc/src/exact.rs) reading them.

use quadstep_alloc::{ArraySolver, DUAL_CONSTRAINTS, Entry, ExactSolver, QpData, Tables};

use super::ExportError;
use crate::allocation::{AllocatorKind, TorqueBounds};
use crate::params::Scenario;

/// The per-solve algorithm, ported from crates/alloc/src/exact.rs.
pub(super) const ALGORITHM: &str = include_str!("allocator.c");

/// The rotor count the C allocator is written for.
const ROTORS: usize = 4;

/// How many numbers one build's tables hold: six 4 x 4 matrices, eight
/// 4-vectors (the zero-torque start among them), two tables of 16 4 x 4
/// matrices, and the dual's 14 4-vectors and 14 x 14 Gram matrix.
pub(super) const ALLOCATOR_REALS: usize =
    6 * 16 + 8 * 4 + 2 * 16 * 16 + DUAL_CONSTRAINTS * 4 + DUAL_CONSTRAINTS * DUAL_CONSTRAINTS;

/// A number as a C literal that reads back to the same `f64`, as `QS_R(..)`.
fn r(x: f64) -> String {
    let s = format!("{x:?}");
    let s = if s.contains(['.', 'e', 'E', 'i', 'N']) { s } else { format!("{s}.0") };
    format!("QS_R({s})")
}

fn vector(values: impl IntoIterator<Item = f64>) -> String {
    format!("{{ {} }}", values.into_iter().map(r).collect::<Vec<_>>().join(", "))
}

/// `rows x cols` of `at(i, j)` as a C initialiser, one row per line.
fn matrix(rows: usize, cols: usize, indent: &str, at: impl Fn(usize, usize) -> f64) -> String {
    let lines: Vec<String> =
        (0..rows).map(|i| format!("{indent}    {}", vector((0..cols).map(|j| at(i, j))))).collect();
    format!("{{\n{}\n{indent}}}", lines.join(",\n"))
}

/// The solver the scenario flies, in `T`, or why it cannot be exported.
fn solver<T: quadstep_alloc::Real, S: Tables<T>>(qp: &QpData<f64>) -> Result<ExactSolver<T, S>, ExportError> {
    ExactSolver::<T, S>::from_qp(qp.cast::<T>()).map_err(|e| ExportError::Allocator(e.to_string()))
}

/// The scenario's allocation QP, or why it cannot be exported: the exact
/// bounded QP (allocator exact or clarabel), 4 rotors, and a Hessian the f64
/// solver's dual method takes.
pub(super) fn checked_qp(scenario: &Scenario) -> Result<QpData<f64>, ExportError> {
    let params = scenario.allocation();
    if !matches!(params.allocator, AllocatorKind::Exact | AllocatorKind::Clarabel) {
        return Err(ExportError::Allocator(format!(
            "this config allocates with {}; the export carries the bounded QP of allocator = \"exact\" (or \"clarabel\", which solves the same QP)",
            params.allocator.name()
        )));
    }
    let v = scenario.vehicle();
    let n = v.geometry.len();
    if n != ROTORS {
        return Err(ExportError::Allocator(format!(
            "the vehicle has {n} rotors; the exported allocator is written for {ROTORS}"
        )));
    }
    let qp = QpData::<f64>::new(&v.geometry, params.weights, params.regularization, v.speed_min, v.speed_max)
        .map_err(|e| ExportError::Allocator(e.to_string()))?
        .with_torque_bounds(TorqueBounds::ZeroToDemand);
    let s64: ArraySolver<f64, 16> = solver(&qp)?;
    if s64.dual_tables().is_none() {
        return Err(ExportError::Allocator(
            "allocation.weight_thrust, weight_roll, weight_pitch, weight_yaw and allocation.regularization give a QP Hessian too ill-conditioned for the exact solver's dual method (condition number times 2.2e-16 above 1e-4): give weights of comparable size relative to each axis' full scale (weight = priority / full_scale^2)".into(),
        ));
    }
    Ok(qp)
}

/// Whether the f32 solver of the scenario's QP has its dual method (else its
/// fallback paths decide, which are not checked in that precision).
pub(super) fn f32_has_dual(qp: &QpData<f64>) -> Result<bool, ExportError> {
    let s32: ArraySolver<f32, 16> = solver::<f32, [Entry<f32>; 16]>(qp)?;
    Ok(s32.dual_tables().is_some())
}

/// The C declarations of the scenario's allocator tables (`static const`
/// data of the source file), for both precisions where they differ, and
/// whether some speeds within the limits give zero torque (in double).
pub(super) fn tables(scenario: &Scenario) -> Result<(String, bool), ExportError> {
    let qp = checked_qp(scenario)?;
    let s64: ArraySolver<f64, 16> = solver(&qp)?;
    let s32: ArraySolver<f32, 16> = solver::<f32, [Entry<f32>; 16]>(&qp)?;
    let (params, v) = (scenario.allocation(), scenario.vehicle());
    let text = format!(
        "/* The allocation QP of this vehicle (crates/alloc/src/problem.rs, QpData), scaled
 * variable x = Omega^2 / Omega_max^2, and the exact solver's tables
 * (crates/alloc/src/exact.rs, ExactSolver::from_qp), computed at export time
 * by the Rust solver of the working type: in double, and in float as the
 * Rust f32 solver computes them (from the QP rounded to float, in double,
 * rounded once), so each build reads the numbers its Rust twin reads.
 * Weights [thrust, roll, pitch, yaw] = {weights:?}, rho = {rho:e}, speeds
 * [{smin}, {smax}] rad/s. */
#define QS_ALLOC_N 4
#define QS_ALLOC_CONSTRAINTS {DUAL_CONSTRAINTS}
#if QS_REAL_IS_FLOAT
{float}#else
{double}#endif
",
        weights = params.weights,
        rho = params.regularization,
        smin = v.speed_min,
        smax = v.speed_max,
        float = block(&s32),
        double = block(&s64),
    );
    Ok((text, s64.zero_torque_attainable()))
}

/// The tables of one solver, as `static const` C arrays.
fn block<T: quadstep_alloc::Real, S: Tables<T>>(s: &ExactSolver<T, S>) -> String {
    let f = |x: T| x.to_f64();
    let q = s.qp();
    let ms = s.mixer_scaled();
    let (h, b, k, h_inv) = (&q.h, &q.b, s.entries()[(1 << ROTORS) - 1].k(), s.h_inv());
    let entries = s.entries();
    let entry_k: Vec<String> = entries.iter().map(|e| matrix(4, 4, "    ", |i, j| f(e.k()[(i, j)]))).collect();
    let entry_r: Vec<String> = entries.iter().map(|e| matrix(4, 4, "    ", |i, j| f(e.r()[(i, j)]))).collect();
    let v4 = |x: &quadstep_alloc::RotorVector<T>| vector((0..4).map(|i| f(x[i])));
    let (hn, gram) = match s.dual_tables() {
        Some(t) => (
            matrix(DUAL_CONSTRAINTS, 4, "", |j, i| f(t.h_inv_normal()[j][i])),
            matrix(DUAL_CONSTRAINTS, DUAL_CONSTRAINTS, "", |j, l| f(t.gram()[j][l])),
        ),
        None => {
            (matrix(DUAL_CONSTRAINTS, 4, "", |_, _| 0.0), matrix(DUAL_CONSTRAINTS, DUAL_CONSTRAINTS, "", |_, _| 0.0))
        }
    };
    // Where the working type's solver has no dual method (in float, an ill-conditioned
    // QP), its fallback paths are not reliable in that precision: the build is refused.
    let refuse = if s.dual_tables().is_none() {
        "#error \"quadstep export: this vehicle's allocation QP is too ill-conditioned for the float solver (condition number times float's epsilon above 1e-4): build with QS_REAL=double, or give allocation weights relative to each axis' full scale and export again\"\n"
    } else {
        ""
    };
    format!(
        "{refuse}/* The mixer M: [f, tau_x, tau_y, tau_z] = M u, u = Omega^2 (N, N m per rad^2/s^2). */
static const qs_real qs_alloc_mixer[4][4] = {mixer};
/* M S, S = diag(Omega_max^2): the wrench of a scaled x. */
static const qs_real qs_alloc_ms[4][4] = {ms};
/* The scaled Hessian H and the gradient map B (g = B d). */
static const qs_real qs_alloc_h[4][4] = {h};
static const qs_real qs_alloc_b[4][4] = {b};
/* K = H^-1 B: the unconstrained optimum is K d. */
static const qs_real qs_alloc_k[4][4] = {k};
/* H^-1. */
static const qs_real qs_alloc_h_inv[4][4] = {h_inv};
/* The box of x, the scale of each variable (u = scale x), each axis' full scale, the demand limit. */
static const qs_real qs_alloc_lower[4] = {lower};
static const qs_real qs_alloc_upper[4] = {upper};
static const qs_real qs_alloc_scale[4] = {scale};
static const qs_real qs_alloc_axis_scale[4] = {axis_scale};
static const qs_real qs_alloc_demand_limit[4] = {demand_limit};
/* Speed limits of each rotor (rad/s). */
static const qs_real qs_alloc_speed_min[4] = {speed_min};
static const qs_real qs_alloc_speed_max[4] = {speed_max};
/* Per subset F of free rotors (bit i: rotor i free): K_F = H_FF^-1 B_F and R_F = I - H_FF^-1 H_F. */
static const qs_real qs_alloc_entry_k[16][4][4] = {{
{entry_k}
}};
static const qs_real qs_alloc_entry_r[16][4][4] = {{
{entry_r}
}};
/* The dual active set's tables (DualTables): H^-1 a_j and a_j^T H^-1 a_l over the 14
 * constraints a_j^T x <= b_j (2i, 2i + 1: rotor i's lower and upper bound; 6 + 2k,
 * 7 + 2k: torque axis k's). */
static const qs_real qs_alloc_h_inv_normal[{DUAL_CONSTRAINTS}][4] = {hn};
static const qs_real qs_alloc_gram[{DUAL_CONSTRAINTS}][{DUAL_CONSTRAINTS}] = {gram};
/* Whether zero torque is attainable, and the zero-torque speeds the primal active set starts from. */
static const int qs_alloc_zero_torque_ok = {zt};
static const qs_real qs_alloc_x_zero[4] = {x_zero};
/* Whether the dual method is used (H well conditioned in this type). */
static const int qs_alloc_use_dual = {dual};
",
        mixer = matrix(4, 4, "", |i, j| f(q.mixer[(i, j)])),
        ms = matrix(4, 4, "", |i, j| f(ms[(i, j)])),
        h = matrix(4, 4, "", |i, j| f(h[(i, j)])),
        b = matrix(4, 4, "", |i, j| f(b[(i, j)])),
        k = matrix(4, 4, "", |i, j| f(k[(i, j)])),
        h_inv = matrix(4, 4, "", |i, j| f(h_inv[(i, j)])),
        lower = v4(&q.lower),
        upper = v4(&q.upper),
        scale = v4(&q.scale),
        axis_scale = vector((0..4).map(|i| f(q.axis_scale[i]))),
        demand_limit = vector((0..4).map(|i| f(q.demand_limit[i]))),
        speed_min = v4(&q.limits.min),
        speed_max = v4(&q.limits.max),
        entry_k = entry_k.join(",\n"),
        entry_r = entry_r.join(",\n"),
        zt = i32::from(s.zero_torque_attainable()),
        x_zero = v4(s.zero_torque_start()),
        dual = i32::from(s.dual_tables().is_some()),
    )
}
