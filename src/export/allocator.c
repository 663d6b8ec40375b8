/* The allocator's per-solve algorithm: a port of quadstep's exact solver
 * (crates/alloc/src/exact.rs, ExactSolver, 4 rotors, TorqueBounds::ZeroToDemand)
 * and of its QP's demand check and result (crates/alloc/src/problem.rs,
 * QpData), operation for operation: the same branches, iteration caps and
 * tie-breaking, and the same order of arithmetic (matrix-vector products
 * summed column by column as nalgebra does; nalgebra's 4-vector dot product
 * pairs (0 + 2) + (1 + 3), its 8-vector one sums in order), so the double
 * build gives the Rust f64 solver's results. It reads the qs_alloc_* tables
 * above. Vectors are qs_real[4]; matrices qs_real[4][4], [row][col], the 4 x 4
 * blocks of the Rust 8 x 8 (8 x 4, 4 x 8) matrices that 4 rotors use.
 *
 * Test hooks (both off by default; never define them in flight code):
 * QS_ALLOC_FORCE_FALLBACK skips the dual method (the primal-dual path, the
 * primal active set and the enumeration decide, as where the Rust solver has
 * no dual tables); QS_ALLOC_FORCE_ENUMERATE solves every demand by the
 * exhaustive enumeration alone. */
#ifdef QS_ALLOC_FORCE_FALLBACK
#define QS_ALLOC_TRY_DUAL 0
#else
#define QS_ALLOC_TRY_DUAL 1
#endif
#ifdef QS_ALLOC_FORCE_ENUMERATE
#define QS_ALLOC_ONLY_ENUMERATE 1
#else
#define QS_ALLOC_ONLY_ENUMERATE 0
#endif

/* The working type's tolerances (crates/alloc/src/real.rs, Real), as doubles;
 * QS_R(..) of them is Rust's T::of(..). */
#if QS_REAL_IS_FLOAT
#define QS_ALLOC_AXIS_TOLERANCE 1e-5
#define QS_ALLOC_AT_BOUND 1e-6
#else
#define QS_ALLOC_AXIS_TOLERANCE 1e-6
#define QS_ALLOC_AT_BOUND 1e-12
#endif
/* BOUNDED_KKT_TOL (exact.rs). */
#define QS_ALLOC_BOUNDED_KKT_TOL 1e-9
/* DUAL_CONSTRAINTS (exact.rs). */
#define QS_ALLOC_NC 14

/* State of one variable in an active set (exact.rs, Bound). */
enum { QS_ALLOC_FREE = 0, QS_ALLOC_LOWER = 1, QS_ALLOC_UPPER = 2 };

/* Port of mul_k, mul_ms and mul_rr, n <= 4 branch (crates/alloc/src/exact.rs):
 * out = m v over the 4 x 4 block, summed column by column (nalgebra's gemv). */
static void qs_alloc_mul(const qs_real m[4][4], const qs_real v[4], qs_real out[4]) {
    qs_real y[4];
    for (int i = 0; i < 4; i++) {
        y[i] = m[i][0] * v[0];
    }
    for (int j = 1; j < 4; j++) {
        for (int i = 0; i < 4; i++) {
            y[i] = m[i][j] * v[j] + y[i];
        }
    }
    for (int i = 0; i < 4; i++) {
        out[i] = y[i];
    }
}

/* Port of nalgebra's dot product of two 4-vectors (Matrix::dotx, the U4 case),
 * as exact.rs's solve_dual uses it: (a0 b0 + a2 b2) + (a1 b1 + a3 b3). */
static qs_real qs_alloc_dot4(const qs_real a[4], const qs_real b[4]) {
    qs_real p0 = a[0] * b[0];
    qs_real p1 = a[1] * b[1];
    qs_real p2 = a[2] * b[2];
    qs_real p3 = a[3] * b[3];
    p0 += p2;
    p1 += p3;
    return p0 + p1;
}

/* Port of nalgebra's dot product of two rotor 8-vectors (Matrix::dotx, the
 * unrolled loop), as exact.rs's solve_primal uses it; entries past the 4
 * rotors are zero, so the sum runs in order from zero. */
static qs_real qs_alloc_dot8(const qs_real a[4], const qs_real b[4]) {
    qs_real res = QS_R(0.0);
    for (int i = 0; i < 4; i++) {
        res += a[i] * b[i];
    }
    return res;
}

/* Port of nalgebra's Matrix::amax over a rotor 8-vector (fold with simba's
 * simd_max, `a >= b ? a : b`, over |v_i|; the 4 entries past the rotors are 0). */
static qs_real qs_alloc_amax8(const qs_real v[4]) {
    qs_real a = fabs(v[0]);
    for (int i = 1; i < 8; i++) {
        qs_real b = i < 4 ? fabs(v[i]) : QS_R(0.0);
        a = a >= b ? a : b;
    }
    return a;
}

/* The working type's zero-torque speeds (ExactSolver::x_zero). */
static const qs_real *qs_alloc_x_zero_start(void) {
    return qs_alloc_x_zero;
}

/* The working type's ExactSolver::zero_torque. */
static int qs_alloc_zero_torque(void) {
    return qs_alloc_zero_torque_ok;
}

/* Port of QpData::axis_bounds (crates/alloc/src/problem.rs), TorqueBounds::ZeroToDemand. */
static void qs_alloc_axis_bounds(const qs_real d[4], qs_real lo[4], qs_real hi[4]) {
    const qs_real inf = QS_R(INFINITY);
    for (int k = 0; k < 4; k++) {
        lo[k] = -inf;
        hi[k] = inf;
    }
    const qs_real tol = QS_R(0.5 * QS_ALLOC_AXIS_TOLERANCE);
    for (int k = 1; k < 4; k++) {
        qs_real t = tol * qs_alloc_axis_scale[k];
        lo[k] = qs_min(d[k], QS_R(0.0)) - t;
        hi[k] = qs_max(d[k], QS_R(0.0)) + t;
    }
}

/* Port of QpData::g (crates/alloc/src/problem.rs): g = B d. */
static void qs_alloc_g(const qs_real d[4], qs_real g[4]) {
    qs_alloc_mul(qs_alloc_b, d, g);
}

/* The pivot tolerance of solve_dense for its argument rel: rel, or a thousand
 * roundings of qs_real if that is larger (exact.rs: T::of(rel.max(1e3 eps))).
 * A constant expression, so that a float build does no double arithmetic. */
#define QS_ALLOC_PIVOT_LIM (1e3 * (QS_REAL_IS_FLOAT ? (double)FLT_EPSILON : DBL_EPSILON))
#define QS_ALLOC_PIVOT_TOL(rel) ((qs_real)((rel) > QS_ALLOC_PIVOT_LIM ? (rel) : QS_ALLOC_PIVOT_LIM))

/* Port of solve_dense (crates/alloc/src/exact.rs), m <= 4: Gaussian
 * elimination with partial pivoting; 0 (None) when a pivot is below tol of
 * the largest entry (tol = QS_ALLOC_PIVOT_TOL(rel)), else 1 with the
 * solution in x. */
static int qs_alloc_solve_dense(qs_real a[4][4], qs_real b[4], int m, qs_real tol, qs_real x[4]) {
    qs_real big = QS_R(0.0);
    for (int r = 0; r < m; r++) {
        for (int c = 0; c < m; c++) {
            big = qs_max(big, fabs(a[r][c]));
        }
    }
    for (int i = 0; i < 4; i++) {
        x[i] = QS_R(0.0);
    }
    if (m == 0) {
        return 1;
    }
    if (big <= QS_R(0.0)) {
        return 0;
    }
    /* A pivot within a thousand roundings of qs_real of the largest entry is
     * zero in qs_real (in float the 1e-10 of double passes rounding noise). */
    const qs_real eps = big * tol;
    for (int col = 0; col < m; col++) {
        int piv = col;
        for (int r = col + 1; r < m; r++) {
            if (fabs(a[r][col]) > fabs(a[piv][col])) {
                piv = r;
            }
        }
        if (fabs(a[piv][col]) <= eps) {
            return 0;
        }
        for (int c = 0; c < 4; c++) {
            qs_real v = a[col][c];
            a[col][c] = a[piv][c];
            a[piv][c] = v;
        }
        qs_real bv = b[col];
        b[col] = b[piv];
        b[piv] = bv;
        for (int r = col + 1; r < m; r++) {
            qs_real f = a[r][col] / a[col][col];
            for (int c = col; c < m; c++) {
                qs_real v = a[col][c];
                a[r][c] -= f * v;
            }
            qs_real v = b[col];
            b[r] -= f * v;
        }
    }
    for (int col = m - 1; col >= 0; col--) {
        qs_real s = b[col];
        for (int c = col + 1; c < m; c++) {
            s -= a[col][c] * x[c];
        }
        x[col] = s / a[col][col];
    }
    return 1;
}

/* Port of initial_set (crates/alloc/src/exact.rs): the first active set for x,
 * and whether x is inside the box (the return value). */
static int qs_alloc_initial_set(const qs_real x[4], const qs_real lo[4], const qs_real hi[4], int set[4]) {
    int feasible = 1;
    for (int i = 0; i < 4; i++) {
        set[i] = QS_ALLOC_FREE;
    }
    for (int i = 0; i < 4; i++) {
        if (lo[i] == hi[i]) {
            set[i] = QS_ALLOC_LOWER;
            feasible &= x[i] == lo[i];
        } else if (x[i] < lo[i]) {
            set[i] = QS_ALLOC_LOWER;
            feasible = 0;
        } else if (x[i] > hi[i]) {
            set[i] = QS_ALLOC_UPPER;
            feasible = 0;
        }
    }
    return feasible;
}

/* Port of update_rotor_set (crates/alloc/src/exact.rs): one primal-dual update
 * of the rotors' active set; whether anything changed. */
static int qs_alloc_update_rotor_set(int set[4], const qs_real x[4], const qs_real grad[4], const qs_real lo[4],
                                     const qs_real hi[4]) {
    int changed = 0;
    for (int i = 0; i < 4; i++) {
        if (lo[i] == hi[i]) {
            continue;
        }
        int next = set[i];
        if (set[i] == QS_ALLOC_FREE && x[i] < lo[i]) {
            next = QS_ALLOC_LOWER;
        } else if (set[i] == QS_ALLOC_FREE && x[i] > hi[i]) {
            next = QS_ALLOC_UPPER;
        } else if (set[i] == QS_ALLOC_LOWER && grad[i] < QS_R(0.0)) {
            next = QS_ALLOC_FREE;
        } else if (set[i] == QS_ALLOC_UPPER && grad[i] > QS_R(0.0)) {
            next = QS_ALLOC_FREE;
        }
        changed |= next != set[i];
        set[i] = next;
    }
    return changed;
}

/* Port of rotor_set (crates/alloc/src/exact.rs): the active set numbered code
 * in base 3; 0 (None) when it frees or lifts a fixed rotor. */
static int qs_alloc_rotor_set(int code, const qs_real lo[4], const qs_real hi[4], int set[4]) {
    int c = code;
    for (int i = 0; i < 4; i++) {
        set[i] = QS_ALLOC_FREE;
    }
    for (int i = 0; i < 4; i++) {
        set[i] = c % 3 == 0 ? QS_ALLOC_FREE : (c % 3 == 1 ? QS_ALLOC_LOWER : QS_ALLOC_UPPER);
        if (lo[i] == hi[i] && set[i] != QS_ALLOC_LOWER) {
            return 0;
        }
        c /= 3;
    }
    return 1;
}

/* Port of ExactSolver::solve_with (crates/alloc/src/exact.rs): x of the given
 * active set and the gradient H x - g. */
static void qs_alloc_solve_with(const int set[4], const qs_real d[4], const qs_real g[4], const qs_real lo[4],
                                const qs_real hi[4], qs_real x[4], qs_real grad[4]) {
    qs_real xa[4] = { QS_R(0.0), QS_R(0.0), QS_R(0.0), QS_R(0.0) };
    int mask = 0;
    for (int i = 0; i < 4; i++) {
        if (set[i] == QS_ALLOC_FREE) {
            mask |= 1 << i;
        } else if (set[i] == QS_ALLOC_LOWER) {
            xa[i] = lo[i];
        } else {
            xa[i] = hi[i];
        }
    }
    qs_real kd[4], rx[4], hx[4];
    qs_alloc_mul(qs_alloc_entry_k[mask], d, kd);
    qs_alloc_mul(qs_alloc_entry_r[mask], xa, rx);
    for (int i = 0; i < 4; i++) {
        x[i] = kd[i] + rx[i];
    }
    qs_alloc_mul(qs_alloc_h, x, hx);
    for (int i = 0; i < 4; i++) {
        grad[i] = hx[i] - g[i];
    }
}

/* Port of ExactSolver::enumerate (crates/alloc/src/exact.rs): the box QP's KKT
 * point by exhaustive search over the 3^4 active sets. */
static void qs_alloc_enumerate(const qs_real d[4], const qs_real g[4], const qs_real lo[4], const qs_real hi[4],
                               qs_real out[4]) {
    int found = 0;
    qs_real best_v = QS_R(0.0);
    qs_real best_x[4] = { QS_R(0.0), QS_R(0.0), QS_R(0.0), QS_R(0.0) };
    for (int code = 0; code < 81; code++) {
        int set[4];
        if (!qs_alloc_rotor_set(code, lo, hi, set)) {
            continue;
        }
        qs_real x[4], grad[4];
        qs_alloc_solve_with(set, d, g, lo, hi, x, grad);
        qs_real viol = QS_R(0.0);
        for (int i = 0; i < 4; i++) {
            if (lo[i] == hi[i]) {
                continue;
            }
            qs_real v;
            if (set[i] == QS_ALLOC_FREE) {
                v = qs_max(qs_max(lo[i] - x[i], x[i] - hi[i]), QS_R(0.0));
            } else if (set[i] == QS_ALLOC_LOWER) {
                v = qs_max(-grad[i], QS_R(0.0));
            } else {
                v = qs_max(grad[i], QS_R(0.0));
            }
            viol = qs_max(viol, v);
        }
        if (!found || viol < best_v) {
            found = 1;
            best_v = viol;
            for (int i = 0; i < 4; i++) {
                best_x[i] = x[i];
            }
        }
    }
    for (int i = 0; i < 4; i++) {
        out[i] = best_x[i];
    }
}

/* Port of ExactSolver::solve_box (crates/alloc/src/exact.rs): the box QP by the
 * primal-dual active set; returns 1 when it fell back to enumeration. Here it is
 * only the bounded QP's last resort where zero torque is unattainable. */
static int qs_alloc_solve_box(const qs_real d[4], const qs_real lo[4], const qs_real hi[4], qs_real out[4]) {
    qs_real x[4];
    int set[4];
    qs_alloc_mul(qs_alloc_k, d, x);
    if (qs_alloc_initial_set(x, lo, hi, set)) {
        for (int i = 0; i < 4; i++) {
            out[i] = x[i];
        }
        return 0;
    }
    qs_real g[4];
    qs_alloc_g(d, g);
    for (int it = 0; it < 4 * 4; it++) {
        qs_real grad[4];
        qs_alloc_solve_with(set, d, g, lo, hi, x, grad);
        if (!qs_alloc_update_rotor_set(set, x, grad, lo, hi)) {
            for (int i = 0; i < 4; i++) {
                out[i] = x[i];
            }
            return 0;
        }
    }
    qs_alloc_enumerate(d, g, lo, hi, out);
    return 1;
}

/* Port of ExactSolver::solve_bounded_with (crates/alloc/src/exact.rs): the
 * bounded QP's stationary point for a joint active set (x, grad = H x - B (d +
 * delta), w = M S x, delta); 0 (None) when the active axes' system is singular. */
static int qs_alloc_solve_bounded_with(const int set[4], const int axes[4], const qs_real d[4], const qs_real g[4],
                                       const qs_real alo[4], const qs_real ahi[4], qs_real x[4], qs_real grad[4],
                                       qs_real w[4], qs_real delta[4]) {
    const qs_real *lo = qs_alloc_lower;
    const qs_real *hi = qs_alloc_upper;
    qs_real xa[4] = { QS_R(0.0), QS_R(0.0), QS_R(0.0), QS_R(0.0) };
    int mask = 0;
    for (int i = 0; i < 4; i++) {
        if (set[i] == QS_ALLOC_FREE) {
            mask |= 1 << i;
        } else if (set[i] == QS_ALLOC_LOWER) {
            xa[i] = lo[i];
        } else {
            xa[i] = hi[i];
        }
    }
    const qs_real(*ek)[4] = qs_alloc_entry_k[mask];
    qs_real kd[4], rx[4];
    qs_alloc_mul(ek, d, kd);
    qs_alloc_mul(qs_alloc_entry_r[mask], xa, rx);
    for (int i = 0; i < 4; i++) {
        x[i] = kd[i] + rx[i];
    }
    qs_alloc_mul(qs_alloc_ms, x, w);
    for (int k = 0; k < 4; k++) {
        delta[k] = QS_R(0.0);
    }
    int act[3] = { 0, 0, 0 };
    int m = 0;
    for (int k = 1; k < 4; k++) {
        if (axes[k] != QS_ALLOC_FREE) {
            act[m] = k;
            m++;
        }
    }
    if (m > 0) {
        qs_real p[4][4] = { { QS_R(0.0) } };
        qs_real rhs[4] = { QS_R(0.0), QS_R(0.0), QS_R(0.0), QS_R(0.0) };
        qs_real cols[3][4];
        for (int c = 0; c < m; c++) {
            int k = act[c];
            qs_real pk[4];
            for (int i = 0; i < 4; i++) {
                cols[c][i] = ek[i][k];
            }
            qs_alloc_mul(qs_alloc_ms, cols[c], pk);
            for (int r = 0; r < m; r++) {
                p[r][c] = pk[act[r]];
            }
            qs_real b = axes[k] == QS_ALLOC_UPPER ? ahi[k] : alo[k];
            rhs[c] = b - w[k];
        }
        qs_real sol[4];
        if (!qs_alloc_solve_dense(p, rhs, m, QS_ALLOC_PIVOT_TOL(1e-10), sol)) {
            return 0;
        }
        for (int c = 0; c < m; c++) {
            delta[act[c]] = sol[c];
            for (int i = 0; i < 4; i++) {
                x[i] += cols[c][i] * sol[c];
            }
        }
        qs_alloc_mul(qs_alloc_ms, x, w);
    }
    qs_real hx[4], bd[4];
    qs_alloc_mul(qs_alloc_h, x, hx);
    qs_alloc_mul(qs_alloc_b, delta, bd);
    for (int i = 0; i < 4; i++) {
        grad[i] = hx[i] - g[i] - bd[i];
    }
    return 1;
}

/* Port of ExactSolver::enumerate_bounded (crates/alloc/src/exact.rs): the
 * bounded QP's point of least KKT violation over every joint active set (into
 * out), and that violation (the return value). */
static qs_real qs_alloc_enumerate_bounded(const qs_real d[4], qs_real out[4]) {
    const qs_real *lo = qs_alloc_lower;
    const qs_real *hi = qs_alloc_upper;
    qs_real alo[4], ahi[4], g[4];
    qs_alloc_axis_bounds(d, alo, ahi);
    qs_alloc_g(d, g);
    int found = 0;
    qs_real best_v = QS_R(0.0);
    qs_real best_x[4] = { QS_R(0.0), QS_R(0.0), QS_R(0.0), QS_R(0.0) };
    for (int axis_code = 0; axis_code < 27; axis_code++) {
        int axes[4] = { QS_ALLOC_FREE, QS_ALLOC_FREE, QS_ALLOC_FREE, QS_ALLOC_FREE };
        int c = axis_code;
        int skip = 0;
        for (int k = 1; k < 4; k++) {
            axes[k] = c % 3 == 0 ? QS_ALLOC_FREE : (c % 3 == 1 ? QS_ALLOC_LOWER : QS_ALLOC_UPPER);
            /* An unbounded axis is never active; an equality is "lower". */
            skip |= axes[k] != QS_ALLOC_FREE && !(qs_finite(alo[k]) && qs_finite(ahi[k]));
            skip |= axes[k] == QS_ALLOC_UPPER && alo[k] == ahi[k];
            c /= 3;
        }
        if (skip) {
            continue;
        }
        for (int code = 0; code < 81; code++) {
            int set[4];
            if (!qs_alloc_rotor_set(code, lo, hi, set)) {
                continue;
            }
            qs_real x[4], grad[4], w[4], delta[4];
            if (!qs_alloc_solve_bounded_with(set, axes, d, g, alo, ahi, x, grad, w, delta)) {
                continue;
            }
            qs_real viol = QS_R(0.0);
            for (int i = 0; i < 4; i++) {
                if (lo[i] == hi[i]) {
                    continue;
                }
                qs_real v;
                if (set[i] == QS_ALLOC_FREE) {
                    v = qs_max(qs_max(lo[i] - x[i], x[i] - hi[i]), QS_R(0.0));
                } else if (set[i] == QS_ALLOC_LOWER) {
                    v = qs_max(-grad[i], QS_R(0.0));
                } else {
                    v = qs_max(grad[i], QS_R(0.0));
                }
                viol = qs_max(viol, v);
            }
            for (int k = 1; k < 4; k++) {
                qs_real scale = qs_alloc_axis_scale[k];
                qs_real v;
                if (axes[k] == QS_ALLOC_FREE) {
                    v = qs_max(qs_max(alo[k] - w[k], w[k] - ahi[k]), QS_R(0.0));
                } else if (alo[k] == ahi[k]) {
                    v = QS_R(0.0);
                } else if (axes[k] == QS_ALLOC_LOWER) {
                    v = qs_max(-delta[k], QS_R(0.0));
                } else {
                    v = qs_max(delta[k], QS_R(0.0));
                }
                viol = qs_max(viol, v / scale);
            }
            if (!found || viol < best_v) {
                found = 1;
                best_v = viol;
                for (int i = 0; i < 4; i++) {
                    best_x[i] = x[i];
                }
            }
        }
    }
    for (int i = 0; i < 4; i++) {
        out[i] = best_x[i];
    }
    return found ? best_v : QS_R(INFINITY);
}

/* Port of ExactSolver::feasible (crates/alloc/src/exact.rs): whether x keeps its
 * box and the axis bounds to a quarter of the met tolerance. */
static int qs_alloc_feasible(const qs_real x[4], const qs_real alo[4], const qs_real ahi[4]) {
    const qs_real at = QS_R(QS_ALLOC_AT_BOUND);
    int box_ok = 1;
    for (int i = 0; i < 4 && box_ok; i++) {
        box_ok = x[i] >= qs_alloc_lower[i] - at && x[i] <= qs_alloc_upper[i] + at;
    }
    qs_real w[4];
    qs_alloc_mul(qs_alloc_ms, x, w);
    const qs_real q = QS_R(0.25 * QS_ALLOC_AXIS_TOLERANCE);
    if (!box_ok) {
        return 0;
    }
    for (int k = 1; k < 4; k++) {
        qs_real e = q * qs_alloc_axis_scale[k];
        if (!(w[k] >= alo[k] - e && w[k] <= ahi[k] + e)) {
            return 0;
        }
    }
    return 1;
}

/* Port of the `row` closure of ExactSolver::solve_primal (crates/alloc/src/exact.rs):
 * constraint j as c^T x <= b (j < 8 a rotor bound, else an axis bound). */
static qs_real qs_alloc_primal_row(int j, const qs_real alo[4], const qs_real ahi[4], qs_real c[4]) {
    for (int i = 0; i < 4; i++) {
        c[i] = QS_R(0.0);
    }
    if (j < 2 * 4) {
        int i = j / 2;
        if (j % 2 == 0) {
            c[i] = -QS_R(1.0);
            return -qs_alloc_lower[i];
        }
        c[i] = QS_R(1.0);
        return qs_alloc_upper[i];
    }
    int k = 1 + (j - 2 * 4) / 2;
    for (int i = 0; i < 4; i++) {
        c[i] = qs_alloc_ms[k][i];
    }
    if ((j - 2 * 4) % 2 == 0) {
        for (int i = 0; i < 4; i++) {
            c[i] = -c[i];
        }
        return -alo[k];
    }
    return ahi[k];
}

/* Port of ExactSolver::solve_primal (crates/alloc/src/exact.rs): the bounded QP
 * by a primal active-set method from the feasible point nearest guess on the
 * segment from the zero-torque speeds; 0 (None) when it has not settled. */
static int qs_alloc_solve_primal(const qs_real d[4], const qs_real guess[4], qs_real out[4]) {
    const qs_real *lo = qs_alloc_lower;
    const qs_real *hi = qs_alloc_upper;
    const qs_real *xz = qs_alloc_x_zero_start();
    qs_real alo[4], ahi[4], g[4];
    qs_alloc_axis_bounds(d, alo, ahi);
    qs_alloc_g(d, g);
    const int m = 2 * 4 + 6;
    qs_real dx[4];
    for (int i = 0; i < 4; i++) {
        dx[i] = guess[i] - xz[i];
    }
    qs_real reach = QS_R(1.0);
    for (int j = 0; j < m; j++) {
        qs_real c[4];
        qs_real b = qs_alloc_primal_row(j, alo, ahi, c);
        qs_real cd = qs_alloc_dot8(c, dx);
        if (cd > QS_R(0.0)) {
            reach = qs_min(reach, qs_max((b - qs_alloc_dot8(c, xz)) / cd, QS_R(0.0)));
        }
    }
    qs_real x[4];
    for (int i = 0; i < 4; i++) {
        x[i] = xz[i] + dx[i] * reach;
    }
    int work[4] = { -1, -1, -1, -1 };
    int nw = 0;
    for (int i = 0; i < 4; i++) {
        if (lo[i] == hi[i]) {
            work[nw] = 2 * i;
            nw++;
        }
    }
    const qs_real tiny = QS_R(QS_ALLOC_AT_BOUND);
    for (int it = 0; it < 8 * (4 + 3); it++) {
        qs_real hx[4], q[4], hq[4];
        qs_alloc_mul(qs_alloc_h, x, hx);
        for (int i = 0; i < 4; i++) {
            q[i] = hx[i] - g[i];
        }
        qs_alloc_mul(qs_alloc_h_inv, q, hq);
        qs_real cw[4][4] = { { QS_R(0.0) } };
        qs_real hc[4][4] = { { QS_R(0.0) } };
        for (int a = 0; a < nw; a++) {
            (void)qs_alloc_primal_row(work[a], alo, ahi, cw[a]);
            qs_alloc_mul(qs_alloc_h_inv, cw[a], hc[a]);
        }
        qs_real sys[4][4] = { { QS_R(0.0) } };
        qs_real rhs[4] = { QS_R(0.0), QS_R(0.0), QS_R(0.0), QS_R(0.0) };
        for (int a = 0; a < nw; a++) {
            for (int b = 0; b < nw; b++) {
                sys[a][b] = qs_alloc_dot8(cw[a], hc[b]);
            }
            rhs[a] = -qs_alloc_dot8(cw[a], hq);
        }
        qs_real lambda[4];
        if (!qs_alloc_solve_dense(sys, rhs, nw, QS_ALLOC_PIVOT_TOL(1e-12), lambda)) {
            return 0;
        }
        qs_real p[4];
        for (int i = 0; i < 4; i++) {
            p[i] = -hq[i];
        }
        for (int a = 0; a < nw; a++) {
            for (int i = 0; i < 4; i++) {
                p[i] -= hc[a][i] * lambda[a];
            }
        }
        if (qs_alloc_amax8(p) <= tiny) {
            int worst = -1;
            qs_real worst_l = QS_R(0.0);
            for (int a = 0; a < nw; a++) {
                int fixed = work[a] < 2 * 4 && lo[work[a] / 2] == hi[work[a] / 2];
                if (!fixed && lambda[a] < QS_R(0.0) && (worst < 0 || lambda[a] < worst_l)) {
                    worst = a;
                    worst_l = lambda[a];
                }
            }
            if (worst < 0) {
                if (!qs_alloc_feasible(x, alo, ahi)) {
                    return 0;
                }
                for (int i = 0; i < 4; i++) {
                    out[i] = x[i];
                }
                return 1;
            }
            work[worst] = work[nw - 1];
            nw--;
            continue;
        }
        qs_real alpha = QS_R(1.0);
        int block = -1;
        for (int j = 0; j < m; j++) {
            int in_work = 0;
            for (int a = 0; a < nw; a++) {
                in_work |= work[a] == j;
            }
            if (in_work) {
                continue;
            }
            qs_real c[4];
            qs_real b = qs_alloc_primal_row(j, alo, ahi, c);
            qs_real cp = qs_alloc_dot8(c, p);
            if (cp > tiny) {
                qs_real t = qs_max((b - qs_alloc_dot8(c, x)) / cp, QS_R(0.0));
                if (t < alpha) {
                    alpha = t;
                    block = j;
                }
            }
        }
        for (int i = 0; i < 4; i++) {
            x[i] += p[i] * alpha;
        }
        if (block >= 0) {
            if (nw == 4) {
                return 0;
            }
            work[nw] = block;
            nw++;
        }
    }
    return 0;
}

/* Port of ExactSolver::solve_bounded (crates/alloc/src/exact.rs): the bounded QP
 * by the primal-dual active set over the rotors' and the axes' bounds, then the
 * primal method, then the enumeration; returns 1 when it left the first. */
static int qs_alloc_solve_bounded(const qs_real d[4], qs_real out[4]) {
    const qs_real *lo = qs_alloc_lower;
    const qs_real *hi = qs_alloc_upper;
    qs_real alo[4], ahi[4];
    qs_alloc_axis_bounds(d, alo, ahi);
    qs_real x[4];
    qs_alloc_mul(qs_alloc_k, d, x);
    int set[4];
    int feasible = qs_alloc_initial_set(x, lo, hi, set);
    int axes[4] = { QS_ALLOC_FREE, QS_ALLOC_FREE, QS_ALLOC_FREE, QS_ALLOC_FREE };
    qs_real w0[4];
    qs_alloc_mul(qs_alloc_ms, x, w0);
    for (int k = 1; k < 4; k++) {
        if (w0[k] > ahi[k]) {
            axes[k] = QS_ALLOC_UPPER;
            feasible = 0;
        } else if (w0[k] < alo[k]) {
            axes[k] = QS_ALLOC_LOWER;
            feasible = 0;
        }
    }
    if (feasible) {
        for (int i = 0; i < 4; i++) {
            out[i] = x[i];
        }
        return 0;
    }
    qs_real g[4];
    qs_alloc_g(d, g);
    qs_real guess[4];
    for (int i = 0; i < 4; i++) {
        guess[i] = x[i];
    }
    int retried = 0;
    for (int it = 0; it < 4 * (4 + 3); it++) {
        qs_real sx[4], grad[4], w[4], delta[4];
        if (!qs_alloc_solve_bounded_with(set, axes, d, g, alo, ahi, sx, grad, w, delta)) {
            /* More active bounds than the free rotors can hold: free every
             * rotor that is not fixed and let the iteration pick again. */
            if (retried >= 3) {
                break;
            }
            retried++;
            for (int i = 0; i < 4; i++) {
                if (lo[i] != hi[i]) {
                    set[i] = QS_ALLOC_FREE;
                }
            }
            continue;
        }
        for (int i = 0; i < 4; i++) {
            guess[i] = sx[i];
        }
        int changed = qs_alloc_update_rotor_set(set, sx, grad, lo, hi);
        for (int k = 1; k < 4; k++) {
            int equality = alo[k] == ahi[k];
            int next = axes[k];
            if (axes[k] == QS_ALLOC_FREE && w[k] > ahi[k]) {
                next = QS_ALLOC_UPPER;
            } else if (axes[k] == QS_ALLOC_FREE && w[k] < alo[k]) {
                next = QS_ALLOC_LOWER;
            } else if (axes[k] == QS_ALLOC_UPPER && !equality && delta[k] > QS_R(0.0)) {
                next = QS_ALLOC_FREE;
            } else if (axes[k] == QS_ALLOC_LOWER && !equality && delta[k] < QS_R(0.0)) {
                next = QS_ALLOC_FREE;
            }
            changed |= next != axes[k];
            axes[k] = next;
        }
        if (!changed) {
            for (int i = 0; i < 4; i++) {
                out[i] = sx[i];
            }
            return 0;
        }
    }
    if (qs_alloc_zero_torque() && qs_alloc_solve_primal(d, guess, out)) {
        return 1;
    }
    qs_real ex[4];
    qs_real viol = qs_alloc_enumerate_bounded(d, ex);
    if (viol <= QS_R(QS_ALLOC_BOUNDED_KKT_TOL) || qs_alloc_zero_torque()) {
        for (int i = 0; i < 4; i++) {
            out[i] = ex[i];
        }
        return 1;
    }
    /* No speeds meet these bounds (zero torque unattainable): the unbounded objective. */
    (void)qs_alloc_solve_box(d, lo, hi, out);
    return 1;
}

/* Port of the `slack` closure of ExactSolver::solve_dual (crates/alloc/src/exact.rs):
 * a_j^T x - b_j, rotors from x, axes from the wrench M S x. */
static qs_real qs_alloc_dual_slack(const qs_real x[4], int j, const qs_real b[QS_ALLOC_NC]) {
    qs_real along = j < 8 ? x[j / 2] : qs_alloc_dot4(qs_alloc_ms[1 + (j - 8) / 2], x);
    return (j % 2 == 0 ? -along : along) - b[j];
}

/* Port of the `direction` closure of ExactSolver::solve_dual (crates/alloc/src/exact.rs):
 * the step for adding p, z, r = (N^T H^-1 N)^-1 N^T H^-1 a_p, and a_p^T z (returned). */
static qs_real qs_alloc_dual_direction(const int act[4], qs_real ginv[4][4], int q, int p, qs_real z[4],
                                       qs_real r[4]) {
    qs_real g[4] = { QS_R(0.0), QS_R(0.0), QS_R(0.0), QS_R(0.0) };
    for (int a = 0; a < q; a++) {
        g[a] = qs_alloc_gram[act[a]][p];
    }
    for (int a = 0; a < 4; a++) {
        r[a] = QS_R(0.0);
    }
    for (int i = 0; i < 4; i++) {
        z[i] = qs_alloc_h_inv_normal[p][i];
    }
    qs_real az = qs_alloc_gram[p][p];
    for (int a = 0; a < q; a++) {
        for (int c = 0; c < q; c++) {
            r[a] += ginv[a][c] * g[c];
        }
        for (int i = 0; i < 4; i++) {
            z[i] -= qs_alloc_h_inv_normal[act[a]][i] * r[a];
        }
        az -= g[a] * r[a];
    }
    return az;
}

/* Port of the `join` closure of ExactSolver::solve_dual (crates/alloc/src/exact.rs):
 * the bordered inverse when p joins with Schur complement az. */
static void qs_alloc_dual_join(qs_real ginv[4][4], int q, const qs_real r[4], qs_real az) {
    qs_real inv = QS_R(1.0) / az;
    for (int a = 0; a < q; a++) {
        for (int c = 0; c < q; c++) {
            ginv[a][c] += r[a] * r[c] * inv;
        }
        ginv[a][q] = -r[a] * inv;
        ginv[q][a] = -r[a] * inv;
    }
    ginv[q][q] = inv;
}

/* Port of the `apply` closure of ExactSolver::solve_dual (crates/alloc/src/exact.rs):
 * out = m v over the first q rows and columns. */
static void qs_alloc_dual_apply(qs_real m[4][4], const qs_real v[4], int q, qs_real out[4]) {
    for (int a = 0; a < 4; a++) {
        out[a] = QS_R(0.0);
    }
    for (int a = 0; a < q; a++) {
        for (int c = 0; c < q; c++) {
            out[a] += m[a][c] * v[c];
        }
    }
}

/* Port of the `consider` closure of ExactSolver::solve_dual (crates/alloc/src/exact.rs):
 * constraint j, violated by s, becomes the pick (*p, relative violation *pick)
 * when beyond tol, not active and more violated relative to scale. */
static void qs_alloc_dual_consider(int j, qs_real s, qs_real tol, qs_real scale, unsigned active, int *p,
                                   qs_real *pick) {
    if (s > tol && (active & (1u << j)) == 0u) {
        qs_real rel = s / scale;
        if (*p < 0 || rel > *pick) {
            *p = j;
            *pick = rel;
        }
    }
}

/* Port of ExactSolver::solve_dual (crates/alloc/src/exact.rs): the bounded QP by
 * the dual active-set method of Goldfarb and Idnani; 0 (None) when it reports
 * the problem infeasible or has not settled in its iteration cap. */
static int qs_alloc_solve_dual(const qs_real d[4], qs_real out[4]) {
    const qs_real *lo = qs_alloc_lower;
    const qs_real *hi = qs_alloc_upper;
    qs_real alo[4], ahi[4];
    qs_alloc_axis_bounds(d, alo, ahi);
    qs_real x0[4], w8[4];
    qs_alloc_mul(qs_alloc_k, d, x0);
    /* Inside the attainable set the unconstrained optimum keeps every bound. */
    qs_alloc_mul(qs_alloc_ms, x0, w8);
    int inside = 1;
    for (int i = 0; i < 4 && inside; i++) {
        inside = x0[i] >= lo[i] && x0[i] <= hi[i] && (lo[i] != hi[i] || x0[i] == lo[i]);
    }
    for (int k = 1; k < 4 && inside; k++) {
        inside = w8[k] >= alo[k] && w8[k] <= ahi[k];
    }
    if (inside) {
        for (int i = 0; i < 4; i++) {
            out[i] = x0[i];
        }
        return 1;
    }
    qs_real x[4];
    for (int i = 0; i < 4; i++) {
        x[i] = x0[i];
    }
    /* b_j of each constraint a_j^T x <= b_j, numbered as qs_alloc_gram. */
    qs_real b[QS_ALLOC_NC];
    for (int j = 0; j < QS_ALLOC_NC; j++) {
        b[j] = QS_R(0.0);
    }
    for (int i = 0; i < 4; i++) {
        b[2 * i] = -lo[i];
        b[2 * i + 1] = hi[i];
    }
    for (int k = 1; k < 4; k++) {
        b[6 + 2 * k] = -alo[k];
        b[7 + 2 * k] = ahi[k];
    }
    /* The active set (the first eq the fixed rotors' equalities), its
     * multipliers and the inverse of its normals' Gram matrix. */
    int act[4] = { 0, 0, 0, 0 };
    qs_real u[4] = { QS_R(0.0), QS_R(0.0), QS_R(0.0), QS_R(0.0) };
    qs_real ginv[4][4] = { { QS_R(0.0) } };
    int q = 0, eq = 0;
    unsigned active = 0u;
    qs_real z[4], r[4];
    for (int i = 0; i < 4; i++) {
        if (lo[i] == hi[i]) {
            int p = 2 * i;
            qs_real az = qs_alloc_dual_direction(act, ginv, q, p, z, r);
            if (!(az > QS_R(0.0))) {
                return 0;
            }
            qs_real t = qs_alloc_dual_slack(x, p, b) / az;
            for (int c = 0; c < 4; c++) {
                x[c] -= z[c] * t;
            }
            for (int a = 0; a < q; a++) {
                u[a] -= t * r[a];
            }
            qs_alloc_dual_join(ginv, q, r, az);
            act[q] = p;
            u[q] = t;
            active |= 1u << p;
            q++;
            eq++;
        }
    }
    const qs_real dependent = QS_R(QS_ALLOC_AXIS_TOLERANCE);
    const qs_real at = QS_R(QS_ALLOC_AT_BOUND);
    const qs_real axis_tol = QS_R(0.25 * QS_ALLOC_AXIS_TOLERANCE);
    int steps = 0;
    for (;;) {
        /* The most violated constraint not in the active set (the first on ties). */
        int p = -1;
        qs_real pick = QS_R(0.0);
        for (int i = 0; i < 4; i++) {
            if (lo[i] != hi[i]) {
                qs_alloc_dual_consider(2 * i, lo[i] - x[i], at, QS_R(1.0), active, &p, &pick);
                qs_alloc_dual_consider(2 * i + 1, x[i] - hi[i], at, QS_R(1.0), active, &p, &pick);
            }
        }
        qs_real w[4];
        qs_alloc_mul(qs_alloc_ms, x, w);
        for (int k = 1; k < 4; k++) {
            qs_real scale = qs_alloc_axis_scale[k];
            qs_alloc_dual_consider(6 + 2 * k, alo[k] - w[k], axis_tol * scale, scale, active, &p, &pick);
            qs_alloc_dual_consider(7 + 2 * k, w[k] - ahi[k], axis_tol * scale, scale, active, &p, &pick);
        }
        if (p < 0) {
            /* Settled: the final active set's point afresh from x0, with one
             * step of iterative refinement against the table's Gram matrix. */
            if (q > 0) {
                qs_real rhs[4] = { QS_R(0.0), QS_R(0.0), QS_R(0.0), QS_R(0.0) };
                for (int a = 0; a < q; a++) {
                    rhs[a] = qs_alloc_dual_slack(x0, act[a], b);
                }
                qs_real lambda[4], g_lambda[4], residual[4], correction[4];
                qs_alloc_dual_apply(ginv, rhs, q, lambda);
                qs_real gram[4][4] = { { QS_R(0.0) } };
                for (int a = 0; a < q; a++) {
                    for (int c = 0; c < q; c++) {
                        gram[a][c] = qs_alloc_gram[act[a]][act[c]];
                    }
                }
                qs_alloc_dual_apply(gram, lambda, q, g_lambda);
                for (int a = 0; a < 4; a++) {
                    residual[a] = QS_R(0.0);
                }
                for (int a = 0; a < q; a++) {
                    residual[a] = g_lambda[a] - rhs[a];
                }
                qs_alloc_dual_apply(ginv, residual, q, correction);
                qs_real refined[4];
                for (int i = 0; i < 4; i++) {
                    refined[i] = x0[i];
                }
                for (int a = 0; a < q; a++) {
                    lambda[a] -= correction[a];
                    for (int i = 0; i < 4; i++) {
                        refined[i] -= qs_alloc_h_inv_normal[act[a]][i] * lambda[a];
                    }
                }
                for (int i = 0; i < 4; i++) {
                    x[i] = refined[i];
                }
            }
            for (int i = 0; i < 4; i++) {
                out[i] = x[i];
            }
            return 1;
        }
        qs_real up = QS_R(0.0);
        for (;;) {
            steps++;
            if (steps > 4 * QS_ALLOC_NC) {
                return 0;
            }
            qs_real az = qs_alloc_dual_direction(act, ginv, q, p, z, r);
            /* Partial step: the first active inequality whose multiplier reaches zero. */
            int t1_a = -1;
            qs_real t1 = QS_R(0.0);
            for (int a = eq; a < q; a++) {
                if (r[a] > QS_R(0.0)) {
                    qs_real t = u[a] / r[a];
                    if (t1_a < 0 || t < t1) {
                        t1 = t;
                        t1_a = a;
                    }
                }
            }
            int full = az > dependent * qs_alloc_gram[p][p];
            qs_real t2 = full ? qs_alloc_dual_slack(x, p, b) / az : QS_R(0.0);
            qs_real t;
            int drop;
            if (!full && t1_a < 0) {
                return 0;
            } else if (full && t1_a >= 0 && t1 < t2) {
                t = t1;
                drop = t1_a;
            } else if (!full) {
                t = t1;
                drop = t1_a;
            } else {
                t = t2;
                drop = -1;
            }
            for (int i = 0; i < 4; i++) {
                x[i] -= z[i] * t;
            }
            for (int a = 0; a < q; a++) {
                u[a] -= t * r[a];
            }
            up += t;
            if (drop < 0) {
                if (q == 4) {
                    return 0;
                }
                qs_alloc_dual_join(ginv, q, r, az);
                act[q] = p;
                u[q] = up;
                active |= 1u << p;
                q++;
                break;
            }
            /* drop leaves: the inverse of the Gram matrix without its row and
             * column, then the last entry moves to drop. */
            int k = drop;
            qs_real pivot = ginv[k][k];
            if (!(pivot > QS_R(0.0))) {
                return 0;
            }
            for (int a = 0; a < q; a++) {
                for (int c = 0; c < q; c++) {
                    if (a != k && c != k) {
                        ginv[a][c] -= ginv[a][k] * ginv[k][c] / pivot;
                    }
                }
            }
            active &= ~(1u << act[k]);
            q--;
            act[k] = act[q];
            u[k] = u[q];
            for (int c = 0; c < 4; c++) {
                ginv[k][c] = ginv[q][c];
            }
            for (int a = 0; a < q + 1; a++) {
                ginv[a][k] = ginv[a][q];
            }
            ginv[k][k] = ginv[q][q];
        }
    }
}

/* Port of ExactSolver::solve_scaled (crates/alloc/src/exact.rs), ZeroToDemand:
 * the scaled optimum x; *fell_back is 1 when the solve left its first method. */
static void qs_alloc_solve_scaled(const qs_real d[4], qs_real x[4], int *fell_back) {
    const int use_dual = qs_alloc_use_dual;
    if (QS_ALLOC_ONLY_ENUMERATE) {
        /* Test hook: the enumeration alone. */
        (void)qs_alloc_enumerate_bounded(d, x);
        *fell_back = 1;
    } else if (QS_ALLOC_TRY_DUAL && use_dual) {
        if (qs_alloc_solve_dual(d, x)) {
            *fell_back = 0;
        } else {
            /* Not settled by the dual method: the primal-dual path, a fallback
             * whatever path it takes. */
            (void)qs_alloc_solve_bounded(d, x);
            *fell_back = 1;
        }
    } else {
        *fell_back = qs_alloc_solve_bounded(d, x);
    }
}

/* Port of Axes::bits (crates/alloc/src/problem.rs) and QpData::finish: speeds,
 * the wrench of u (nominal mixer), the axes that gave way, the rotors at a limit. */
static void qs_alloc_finish(const qs_real x[4], const qs_real d[4], qs_allocation *out) {
    qs_real u[4];
    int at_min = 0, at_max = 0;
    const qs_real at_bound = QS_R(QS_ALLOC_AT_BOUND);
    for (int i = 0; i < 4; i++) {
        qs_real xi = qs_min(qs_max(x[i], qs_alloc_lower[i]), qs_alloc_upper[i]);
        u[i] = xi * qs_alloc_scale[i];
        out->speeds[i] = qs_min(qs_max(QS_SQRT(u[i]), qs_alloc_speed_min[i]), qs_alloc_speed_max[i]);
        if (xi <= qs_alloc_lower[i] + at_bound) {
            at_min |= 1 << i;
        }
        if (xi >= qs_alloc_upper[i] - at_bound) {
            at_max |= 1 << i;
        }
    }
    qs_alloc_mul(qs_alloc_mixer, u, out->wrench);
    /* Each rotor's thrust, the mixer's thrust row on its u (not in QpData::finish). */
    for (int i = 0; i < 4; i++) {
        out->thrusts[i] = qs_alloc_mixer[0][i] * u[i];
    }
    const qs_real tol = QS_R(QS_ALLOC_AXIS_TOLERANCE);
    int bits = 0;
    for (int k = 0; k < 4; k++) {
        qs_real e = out->wrench[k] - d[k];
        if (fabs(e) > tol * qs_alloc_axis_scale[k]) {
            bits |= 1 << k;
        }
    }
    out->gave_way = bits;
    out->rotors_at_min = at_min;
    out->rotors_at_max = at_max;
}

/* Zero every field of an allocation. */
static void qs_alloc_zero(qs_allocation *out) {
    for (int i = 0; i < 4; i++) {
        out->speeds[i] = QS_R(0.0);
        out->thrusts[i] = QS_R(0.0);
        out->wrench[i] = QS_R(0.0);
    }
    out->gave_way = 0;
    out->rotors_at_min = 0;
    out->rotors_at_max = 0;
    out->fell_back = 0;
}

/* Allocate the demand d = [f, tau_x, tau_y, tau_z] (N, N m, body axes): port of
 * ExactSolver::allocate (crates/alloc/src/exact.rs) with QpData::check_demand
 * and QpData::finish (crates/alloc/src/problem.rs). *out is zeroed first, and
 * stays zeroed on an error: QS_ERR_NONFINITE for a NaN or infinite component,
 * QS_ERR_RANGE for |d_k| beyond the demand limit, d_0 < 0, or (never expected)
 * non-finite speeds or wrench. The caller checks the pointers. */
static int qs_alloc_allocate(const qs_real d[4], qs_allocation *out) {
    qs_alloc_zero(out);
    for (int k = 0; k < 4; k++) {
        if (!qs_finite(d[k])) {
            return QS_ERR_NONFINITE;
        }
        if (fabs(d[k]) > qs_alloc_demand_limit[k]) {
            return QS_ERR_RANGE;
        }
    }
    if (d[0] < QS_R(0.0)) {
        return QS_ERR_RANGE;
    }
    qs_real x[4];
    int fell_back = 0;
    qs_alloc_solve_scaled(d, x, &fell_back);
    qs_alloc_finish(x, d, out);
    out->fell_back = fell_back;
    for (int i = 0; i < 4; i++) {
        if (!qs_finite(out->speeds[i]) || !qs_finite(out->thrusts[i]) || !qs_finite(out->wrench[i])) {
            qs_alloc_zero(out);
            return QS_ERR_RANGE;
        }
    }
    return QS_OK;
}
