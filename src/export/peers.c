/* ======== Shared by the peer laws: ports of src/quat.rs and src/control/laws/filter.rs ========
 * Operation for operation, in nalgebra's order (a matrix-vector product sums
 * column by column; a 3- or 4-vector's dot product in order), so the double
 * build gives the Rust law's numbers. static inline: a law uses some of them. */

/* tan, sin, cos, asin, acos of qs_real: named per precision rather than
 * through tgmath.h (which the file uses for sqrt and fabs), whose
 * trigonometric macros need the complex functions (ctanl, ...) that newlib,
 * the usual microcontroller libc, does not have. */
#if QS_REAL_IS_FLOAT
#define QS_TAN tanf
#define QS_SIN sinf
#define QS_COS cosf
#define QS_ASIN asinf
#define QS_ACOS acosf
#else
#define QS_TAN tan
#define QS_SIN sin
#define QS_COS cos
#define QS_ASIN asin
#define QS_ACOS acos
#endif

/* The value reset writes in a law's memory (its `ready` field): a memory that
 * holds anything else was not made by reset and is refused (QS_ERR_MEMORY). */
#define QS_MEMORY_READY 0x51534d31

/* quat::product (eq. 1): q (x) p. */
static inline void qs_peer_product(const qs_real q[4], const qs_real p[4], qs_real out[4]) {
    const qs_real q1 = q[0], q2 = q[1], q3 = q[2], q4 = q[3];
    const qs_real p1 = p[0], p2 = p[1], p3 = p[2], p4 = p[3];
    out[0] = p4 * q1 + p3 * q2 - p2 * q3 + p1 * q4;
    out[1] = -p3 * q1 + p4 * q2 + p1 * q3 + p2 * q4;
    out[2] = p2 * q1 - p1 * q2 + p4 * q3 + p3 * q4;
    out[3] = -p1 * q1 - p2 * q2 - p3 * q3 + p4 * q4;
}

/* quat::conjugate (eq. 2). */
static inline void qs_peer_conjugate(const qs_real q[4], qs_real out[4]) {
    out[0] = -q[0];
    out[1] = -q[1];
    out[2] = -q[2];
    out[3] = q[3];
}

/* quat::dcm: D(q) = (q4^2 - |v|^2) I + 2 v v^T - 2 q4 [v x] (reference -> body), d[row][col]. */
static inline void qs_peer_dcm(const qs_real q[4], qs_real d[3][3]) {
    const qs_real q4 = q[3];
    const qs_real s = q4 * q4 - (q[0] * q[0] + q[1] * q[1] + q[2] * q[2]);
    const qs_real k[3][3] = {{QS_R(0.0), -q[2], q[1]}, {q[2], QS_R(0.0), -q[0]}, {-q[1], q[0], QS_R(0.0)}};
    int i, j;
    for (i = 0; i < 3; i++) {
        for (j = 0; j < 3; j++) {
            d[i][j] = (i == j ? QS_R(1.0) : QS_R(0.0)) * s + (QS_R(2.0) * q[i]) * q[j] - (QS_R(2.0) * q4) * k[i][j];
        }
    }
}

/* a x b (nalgebra's cross). */
static inline void qs_peer_cross(const qs_real a[3], const qs_real b[3], qs_real out[3]) {
    qs_real c[3];
    c[0] = a[1] * b[2] - a[2] * b[1];
    c[1] = a[2] * b[0] - a[0] * b[2];
    c[2] = a[0] * b[1] - a[1] * b[0];
    out[0] = c[0];
    out[1] = c[1];
    out[2] = c[2];
}

/* The nominal inertia as a matrix, from {Jxx, Jyy, Jzz, Jxy, Jxz, Jyz}. */
static inline void qs_peer_inertia_matrix(const qs_real j[6], qs_real m[3][3]) {
    m[0][0] = j[0];
    m[1][1] = j[1];
    m[2][2] = j[2];
    m[0][1] = m[1][0] = j[3];
    m[0][2] = m[2][0] = j[4];
    m[1][2] = m[2][1] = j[5];
}

/* J v, summed column by column. */
static inline void qs_peer_mul3(qs_real m[3][3], const qs_real v[3], qs_real out[3]) {
    qs_real y[3];
    int i;
    for (i = 0; i < 3; i++) {
        y[i] = m[i][0] * v[0];
        y[i] = m[i][1] * v[1] + y[i];
        y[i] = m[i][2] * v[2] + y[i];
    }
    out[0] = y[0];
    out[1] = y[1];
    out[2] = y[2];
}

/* The gyroscopic term w x (J w). */
static inline void qs_peer_gyroscopic(qs_real jm[3][3], const qs_real w[3], qs_real out[3]) {
    qs_real jw[3];
    qs_peer_mul3(jm, w, jw);
    qs_peer_cross(w, jw, out);
}

/* Rust's f64::clamp (NaN stays NaN). */
static inline qs_real qs_peer_clamp(qs_real x, qs_real lo, qs_real hi) {
    if (x < lo) {
        x = lo;
    }
    if (x > hi) {
        x = hi;
    }
    return x;
}

/* The sign of q with a non-negative scalar part (PX4's canonical; the INDI law's error). */
static inline void qs_peer_canonical(qs_real q[4]) {
    if (q[3] < QS_R(0.0)) {
        q[0] = -q[0];
        q[1] = -q[1];
        q[2] = -q[2];
        q[3] = -q[3];
    }
}

/* The sign of q_d with q_d . q_b >= 0, as quadstep's simulator chooses it
 * (choose_sign: nalgebra sums a 4-vector's dot product (0 + 2) + (1 + 3)). */
static inline void qs_peer_choose_sign(const qs_real q_d[4], const qs_real q_b[4], qs_real out[4]) {
    const qs_real dot = (q_d[0] * q_b[0] + q_d[2] * q_b[2]) + (q_d[1] * q_b[1] + q_d[3] * q_b[3]);
    int i;
    for (i = 0; i < 4; i++) {
        out[i] = dot < QS_R(0.0) ? -q_d[i] : q_d[i];
    }
}

/* The rate of change of the measured rate over the step's period dt
 * (Px4Law::torque, IndiLaw::torque, whose dt is the difference of the steps'
 * times): (w - w0) / dt after the first step; at the first step the period is
 * 0 and the rate of change zero. Returns the period the law uses. */
static inline qs_real qs_peer_rate_of_change(int has_last, const qs_real last_w[3], qs_real dt, const qs_real w[3],
    qs_real raw_dot[3]) {
    const qs_real period = has_last ? dt : QS_R(0.0);
    int i;
    for (i = 0; i < 3; i++) {
        raw_dot[i] = has_last && period > QS_R(0.0) ? (w[i] - last_w[i]) / period : QS_R(0.0);
    }
    return period;
}

