//! The C99 export of a backstepping law: a header with the parameter and
//! input types and one function, and a source file holding the kernels that
//! `proofs` printed (src/control/laws/generated/quadstep_laws.h, verbatim)
//! and the wrapper.

use super::ExportError;
use super::allocator::{self, ALLOCATOR_REALS};
use super::parts::{LawParts, lit};
use super::peers;
use crate::control::LawKind;
use crate::control::laws::inertia_entries;
use crate::params::Scenario;
use crate::report::ReportFile;

/// The kernels as `proofs` printed them.
const KERNELS: &str = include_str!("../control/laws/generated/quadstep_laws.h");

/// `text` made safe inside a C block comment: no `*/` (nor `/*`), only
/// printable ASCII (a path may hold anything).
fn comment_safe(text: &str) -> String {
    let printable: String = text.chars().map(|c| if c == ' ' || c.is_ascii_graphic() { c } else { '?' }).collect();
    printable.replace("*/", "* /").replace("/*", "/ *")
}

/// The law's description in the header: its equation and the derivation's steps.
fn law_text(law: LawKind) -> &'static str {
    match law {
        LawKind::Paper => {
            " * The law: the paper's eq. 33 as printed (Costa & dos Santos), with its\n * alpha1 = k5 P(q_b)^T Q(conj q_d)^T z1 (reports/derivation.md, E26-E33).\n * It is stable only near q_d = +-identity (E33); prefer the corrected law.\n * It has no feed-forward terms: has_rates must be 0.\n"
        }
        LawKind::LagAware => {
            " * The law: the lag-aware law (reports/derivation.md, L1-L4): the corrected\n * law's torque tau_des is the virtual control of a third backstepping step\n * through the rotors' lag (eq. 16); with the rotors' torque tau_r measured,\n * z3 = tau_r - tau_des and V3 = V2 + gamma/2 |z3|^2, it commands the torque\n * rate nu = tau_des_dot - z2 / gamma - k7 z3, which gives\n * V3_dot = -k5/2 |eps|^2 - k6 |z2|^2 - gamma k7 |z3|^2 while the command is\n * attainable. Its feed-forward (T8-T9) is not exported: has_rates must be 0.\n"
        }
        _ => {
            " * The law: the corrected backstepping law (reports/derivation.md, C1-C7),\n *   tau_b = w x Jw - (1/2 + k5 k6) eps - k6 w - k5 J eps_dot,  eps = S(q_b)^T q_d,\n * which gives V2_dot = -1/2 k5 |eps|^2 - k6 |z2|^2 for a constant q_d; with\n * has_rates (a moving q_d, steps T1-T9) it adds\n *   k6 w_r + J w_r_dot - k5 J S(q_b)^T q_d_dot,  w_r = D(q_b) D(q_d)^T w_d.\n"
        }
    }
}

/// `quadstep_<law>.h` and `quadstep_<law>.c` for `law` with `scenario`'s gains.
pub fn c_files(scenario: &Scenario, law: LawKind, command: &str) -> Result<Vec<ReportFile>, ExportError> {
    let (tables, zero_torque) = allocator::tables(scenario)?;
    let zero_torque_note = if zero_torque {
        ""
    } else {
        " * This vehicle's limits leave no speeds that give zero torque: a demand\n * whose torque bounds no speeds meet is allocated by the plain weighted\n * least squares, which may reverse or enlarge an axis (as quadstep's does).\n"
    };
    let command = comment_safe(command);
    let origin = comment_safe(scenario.origin());
    let id = law.name().replace('-', "_");
    let upper = id.to_uppercase();
    // The exported law's own gains, whatever law the scenario flies.
    let gains = scenario.attitude().gains_for(Some(law));
    let j = inertia_entries(&scenario.vehicle().inertia);
    // In the initialisers every number is QS_R(..), so a float build converts none implicitly.
    let j_lits: Vec<String> = j.iter().map(|x| format!("QS_R({})", lit(*x))).collect();
    // The constants the simulator's PositionController precomputes, computed here the same way.
    let pos = scenario.position();
    let pc = scenario.position_controller();
    let (s_max, c_max) = pos.phi_max.sin_cos();
    let q_psi = pc.q_psi();
    let (mass, g) = pc.mass_and_gravity();
    let r = |x: f64| format!("QS_R({})", lit(x));
    let pos_init: Vec<String> = [pos.k1, pos.k2, pos.k3, pos.k4, pos.f_min, pos.f_max, s_max, c_max]
        .iter()
        .map(|x| r(*x))
        .chain(std::iter::once(format!("{{ {} }}", q_psi.iter().map(|x| r(*x)).collect::<Vec<_>>().join(", "))))
        .chain([r(mass), r(g)])
        .collect();
    let parts = match law {
        LawKind::LagAware => lag_aware_parts(scenario, &id, &upper, &j_lits.join(", ")),
        LawKind::Paper | LawKind::Corrected => {
            torque_law_parts(law, &id, &upper, &lit(gains.k5), &lit(gains.k6), &j_lits.join(", "))
        }
        LawKind::Se3 | LawKind::Px4 | LawKind::Indi => peers::peer_parts(scenario, law)?,
    };
    let peer = LawKind::PEERS.contains(&law);
    let provenance = if peer {
        let kernels = if law == LawKind::Se3 {
            "this law uses only qs_corrected_law_desired_rate\n * (for its feed-forward)"
        } else {
            "this law uses none of\n * them"
        };
        format!(
            " * This law is hand-written Rust in quadstep (src/control/laws/{id}.rs), not
 * derived in proofs/: its C (qs_{id}_* in quadstep_{id}.c) is a port of that
 * Rust, operation for operation, which quadstep's software-in-the-loop test
 * holds to the Rust law (equal in double). The backstepping kernels printed
 * by proofs/ are included too; {kernels}.
"
        )
    } else {
        format!(
            " * Its arithmetic is the C that quadstep's proofs/ crate printed from the
 * symbolic derivation (the qs_*_law_* kernels in quadstep_{id}.c), not a
 * re-typing; only the wrapper (input checks, the sign of q_d) is written
 * around it, as quadstep's simulator does.
"
        )
    };
    let libm = match law {
        LawKind::Px4 => "sqrt, fabs, tan, sin, cos, asin and acos",
        LawKind::Indi => "sqrt, fabs and tan",
        LawKind::LagAware => "sqrt, fabs and expm1",
        _ => "sqrt and fabs",
    };
    let header = format!(
        "/* quadstep_{id}.h: the {name} attitude law, exported by quadstep for firmware.
 * Generated by `{command}`: do not edit, export again.
 * Scenario: {origin}; configuration hash {hash}.
 *
{law_text} *
{provenance} *
 * Frames and units (the paper's): quaternions {{q1, q2, q3, q4}}, scalar last;
 * q_b takes reference-frame components to body-frame ones (D(q_b)) and
 * q_dot = -1/2 S(q) w. Body rates in rad/s and torques in N m, body axes (x
 * towards rotor 1, z up, inertial z up); w_d and w_d_dot (rad/s, rad/s^2) in
 * the desired frame's axes, q_d_dot = -1/2 S(q_d) w_d.
 *
 * The position loop (eqs. 18-25: the thrust and q_d from the position
 * error) is qs_{id}_position_command, a port of quadstep's
 * src/control/position.rs (PositionController::law and evaluate), operation
 * for operation.
 *
 * Needs C99 and libm's {libm} (their float
 * forms, sqrtf and so on, in a float build) and memset, nothing else: no
 * heap, no global state (the allocator's tables are const data). qs_real is double unless QS_REAL is
 * defined: -DQS_REAL=float for a single-precision FPU (float and double are
 * the two allowed). Do not build it with -ffast-math: the non-finite checks
 * need IEEE comparisons. For results equal to quadstep's own (bit for bit in
 * double), build with -ffp-contract=off (implied by gcc -std=c99): fused
 * multiply-adds round differently.
 *
 * The allocator (qs_{id}_allocate: rotor speeds from the thrust and the
 * torque) is the vehicle's exact bounded QP, quadstep's default allocator:
 * its tables computed at export time (static const data in quadstep_{id}.c,
 * {alloc_bytes} bytes in float, {alloc_bytes64} in double) and its per-solve
 * algorithm a port of crates/alloc/src/exact.rs. Each torque axis is
 * delivered between zero and its demand (never reversed, never enlarged);
 * what cannot be met is shared by the weights [thrust, roll, pitch, yaw] =
 * {alloc_weights:?}. In float the bounds hold to the float solver's
 * rounding (about 1e-5 of each axis' full scale for demands within reach;
 * demands of 100 times full scale and more can breach them by more).
{zero_torque_note} * The rotors are the scenario's, in its order (the mixer table in
 * quadstep_{id}.c gives each one's thrust and torques per rad^2/s^2).
 *
 * Every function writes zeros to its outputs before it reads its inputs: an
 * output must not alias an input.
 *
 * qs_{id}_control is one whole control step: the position loop, the law
 * (q_d held constant over the step) and the allocator, as quadstep's
 * simulator runs them.
 *
 * Not in this export yet (quadstep issue 33): the desired rates for the
 * feed-forward (has_rates needs w_d, w_d_dot from the caller).
 */
#ifndef QUADSTEP_{upper}_H
#define QUADSTEP_{upper}_H

#ifdef __cplusplus
extern \"C\" {{
#endif

/* The number type, shared with quadstep_laws.h's kernels. */
#ifndef QS_REAL_DEFINED
#define QS_REAL_DEFINED
#ifndef QS_REAL
#define QS_REAL double
#endif
typedef QS_REAL qs_real;
#define QS_R(x) ((qs_real)(x))
#endif

/* 1 when qs_real is float, 0 when double (QS_REAL must be spelled float or double). */
#ifndef QS_REAL_IS_FLOAT
#define QS_REAL_KIND_float 1
#define QS_REAL_KIND_double 0
#define QS_REAL_KIND2(t) QS_REAL_KIND_##t
#define QS_REAL_KIND(t) QS_REAL_KIND2(t)
#define QS_REAL_IS_FLOAT QS_REAL_KIND(QS_REAL)
#endif

/* Return codes of every exported law. */
#ifndef QS_STATUS_DEFINED
#define QS_STATUS_DEFINED
#define QS_OK 0
#define QS_ERR_NULL 1            /* a pointer argument is NULL */
#define QS_ERR_PARAMS 2          /* a parameter out of its range (each struct field says its range) */
#define QS_ERR_NONFINITE 3       /* an input is NaN or infinite */
#define QS_ERR_NOT_UNIT 4        /* |q_b|^2 or |q_d|^2 is outside [0.998, 1.002] */
#define QS_ERR_NO_FEED_FORWARD 5 /* has_rates is set for a law without feed-forward */
#define QS_ERR_RANGE 6           /* the result is not finite: inputs beyond any vehicle's range */
#define QS_ERR_DT 7              /* dt is not > 0 at a step after the first (laws with memory) */
#define QS_ERR_MEMORY 8          /* the memory was not made by the law's reset */
#define QS_ERR_SPEED 9           /* a measured rotor speed is negative (rotors turn one way) */
#endif

/* What an attitude law reads at one control step. */
#ifndef QS_ATTITUDE_INPUT_DEFINED
#define QS_ATTITUDE_INPUT_DEFINED
typedef struct {{
    qs_real q_b[4];     /* measured attitude (unit) */
    qs_real w[3];       /* measured body rate (rad/s, body axes) */
    qs_real q_d[4];     /* desired attitude (unit; either sign) */
    int has_rates;      /* 1: w_d and w_d_dot are q_d's rates (feed-forward); 0: q_d held constant */
    qs_real w_d[3];     /* rad/s, desired-frame axes */
    qs_real w_d_dot[3]; /* rad/s^2, desired-frame axes */
}} qs_attitude_input;
#endif

{params_block}/* The position loop's gains, limits and the nominal vehicle (eqs. 18-25). */
#ifndef QS_POSITION_DEFINED
#define QS_POSITION_DEFINED
typedef struct {{
    qs_real k1, k2;          /* altitude P (1/s^2) and D (1/s) gains, > 0 */
    qs_real k3, k4;          /* horizontal P (1/s^2) and D (1/s) gains, > 0 */
    qs_real f_min, f_max;    /* thrust limits (N), 0 < f_min < f_max */
    qs_real sin_phi_max;     /* the tilt limit phi_max in (0, 90 deg) as its sine ... */
    qs_real cos_phi_max;     /* ... and cosine (both in (0, 1], sin^2 + cos^2 = 1 within 1e-3) */
    qs_real q_psi[4];        /* the heading psi as {{0, 0, sin(psi/2), cos(psi/2)}} (eq. 25; unit) */
    qs_real mass, g;         /* nominal mass (kg, > 0) and gravity (m/s^2) */
}} qs_position_params;

/* What the position loop commands. */
typedef struct {{
    qs_real f;          /* total thrust (N), within [f_min, f_max] */
    qs_real n[3];       /* desired rotor-plane normal (inertial, unit; eq. 18) */
    qs_real q_d[4];     /* desired attitude (eqs. 23-25; sign not chosen: the law chooses it) */
    int thrust_limited; /* the thrust limit acted (eq. 19) */
    int tilt_limited;   /* the tilt limit acted (eq. 21) */
}} qs_position_output;
#endif

/* The position loop of this export: psi = {psi_deg} deg, phi_max = {phi_max_deg} deg. */
#define QS_{upper}_POSITION_PARAMS_INIT {{ {pos_init} }}

/* Eqs. 19-25 for the measured position r and velocity v and the reference
 * r_d (inertial, z up; m, m/s). Returns QS_OK, or a QS_ERR_* code with out
 * zeroed. */
int qs_{id}_position_command(const qs_position_params *params, const qs_real r[3], const qs_real v[3],
    const qs_real r_d[3], qs_position_output *out);

{law_decl}/* One allocation's result. */
#ifndef QS_ALLOCATION_DEFINED
#define QS_ALLOCATION_DEFINED
typedef struct {{
    qs_real speeds[4];  /* rotor speed commands (rad/s), within each rotor's limits */
    qs_real thrusts[4]; /* each rotor's thrust at that speed, k_f speed^2 (N, nominal) */
    qs_real wrench[4];  /* the wrench these speeds give, [f, tau_x, tau_y, tau_z] (N, N m), nominal mixer */
    int gave_way;       /* the axes that gave way (not met to 1e-6 of full scale, 1e-5 in float): thrust 1, roll 2, pitch 4, yaw 8 */
    int rotors_at_min;  /* bit i: rotor i + 1 at its lowest speed */
    int rotors_at_max;  /* bit i: rotor i + 1 at its highest speed */
    int fell_back;      /* 1 when the solve left its first method (rare; exact either way) */
}} qs_allocation;
#endif

/* Rotor speeds for the thrust f (N, >= 0) and torque tau (N m, body axes):
 * the vehicle's allocation QP, solved exactly. Returns QS_OK, or with out
 * zeroed QS_ERR_NULL, QS_ERR_NONFINITE, or QS_ERR_RANGE (f < 0, or an axis
 * beyond 1e6 times what all rotors give on it). */
int qs_{id}_allocate(qs_real f, const qs_real tau[3], qs_allocation *out);

/* The measured state one control step reads. */
#ifndef QS_STATE_DEFINED
#define QS_STATE_DEFINED
typedef struct {{
    qs_real q_b[4]; /* attitude (unit) */
    qs_real w[3];   /* body rate (rad/s, body axes) */
    qs_real r[3];   /* position (m, inertial, z up) */
    qs_real v[3];   /* velocity (m/s, inertial) */
    qs_real rotor_speeds[4]; /* measured rotor speeds (rad/s, >= 0): read by the lag-aware and INDI laws only */
}} qs_state;
#endif

{output_block}#ifdef __cplusplus
}}
#endif

#endif /* QUADSTEP_{upper}_H */
",
        name = law.name(),
        origin = origin,
        hash = scenario.config_hash(),
        law_text = if peer { peers::law_text(law) } else { law_text(law) },
        provenance = provenance,
        libm = libm,
        psi_deg = lit(pos.psi.to_degrees()),
        phi_max_deg = lit(pos.phi_max.to_degrees()),
        pos_init = pos_init.join(", "),
        alloc_bytes = ALLOCATOR_REALS * 4,
        alloc_weights = scenario.allocation().weights,
        zero_torque_note = zero_torque_note,
        alloc_bytes64 = ALLOCATOR_REALS * 8,
        params_block = parts.params_block,
        law_decl = parts.law_decl,
        output_block = parts.output_block,
    );
    let source = format!(
        "/* quadstep_{id}.c: the {name} attitude law, exported by quadstep for firmware.
 * Generated by `{command}`: do not edit, export again. See quadstep_{id}.h.
 */
#include <float.h>
#include <string.h>
#include <tgmath.h>

#include \"quadstep_{id}.h\"

/* ======== The kernels, verbatim as quadstep's proofs/ printed them ======== */

{KERNELS}
/* ======== The wrapper ======== */

/* x is neither NaN nor infinite (x - x is NaN for both). */
static int qs_finite(qs_real x) {{
    return (x - x) == (x - x);
}}

static int qs_all_finite(const qs_real *x, int n) {{
    int i;
    for (i = 0; i < n; i++) {{
        if (!qs_finite(x[i])) {{
            return 0;
        }}
    }}
    return 1;
}}

static int qs_unit(const qs_real q[4]) {{
    const qs_real n2 = q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3];
    return n2 >= QS_R(0.998) && n2 <= QS_R(1.002);
}}

/* j = {{Jxx, Jyy, Jzz, Jxy, Jxz, Jyz}} finite and positive definite (its leading minors > 0). */
static inline int qs_inertia(const qs_real j[6]) {{
    qs_real m2, det;
    if (!qs_all_finite(j, 6)) {{
        return 0;
    }}
    m2 = j[0] * j[1] - j[3] * j[3];
    det = j[0] * (j[1] * j[2] - j[5] * j[5]) - j[3] * (j[3] * j[2] - j[5] * j[4]) + j[4] * (j[3] * j[5] - j[1] * j[4]);
    return j[0] > QS_R(0.0) && m2 > QS_R(0.0) && det > QS_R(0.0) && qs_finite(det);
}}

/* s and c are a sine and cosine in (0, 1]. */
static int qs_sin_cos(qs_real s, qs_real c) {{
    const qs_real n2 = s * s + c * c;
    return s > QS_R(0.0) && s <= QS_R(1.0) && c > QS_R(0.0) && c <= QS_R(1.0) && n2 >= QS_R(0.999)
        && n2 <= QS_R(1.001);
}}

/* sqrt of tgmath.h is sqrtf on a float and sqrt on a double (C99). */
#define QS_SQRT sqrt

/* Rust's f64::max and min: the other operand when one is NaN. */
static qs_real qs_max(qs_real a, qs_real b) {{
    if (a != a) {{
        return b;
    }}
    if (b != b) {{
        return a;
    }}
    return a > b ? a : b;
}}

static qs_real qs_min(qs_real a, qs_real b) {{
    if (a != a) {{
        return b;
    }}
    if (b != b) {{
        return a;
    }}
    return a < b ? a : b;
}}

/* The attitude law's input at one control step: the measured attitude and
 * rate, the position loop's q_d held constant (no feed-forward). */
static void qs_attitude_input_of(const qs_state *state, const qs_real q_d[4], qs_attitude_input *in) {{
    int i;
    for (i = 0; i < 4; i++) {{
        in->q_b[i] = state->q_b[i];
        in->q_d[i] = q_d[i];
    }}
    for (i = 0; i < 3; i++) {{
        in->w[i] = state->w[i];
        in->w_d[i] = in->w_d_dot[i] = QS_R(0.0);
    }}
    in->has_rates = 0;
}}

/* ======== The allocator: the vehicle's tables, then the solver ======== */

/* QS_REAL is float or double, and QS_REAL_IS_FLOAT says which (else this does not compile). */
typedef char qs_real_is_float_or_double[sizeof(qs_real) == (QS_REAL_IS_FLOAT ? sizeof(float) : sizeof(double)) ? 1 : -1];

{tables}
{ALGORITHM}
int qs_{id}_position_command(const qs_position_params *p, const qs_real r[3], const qs_real v[3],
    const qs_real r_d[3], qs_position_output *out) {{
    qs_real a_z, hx, hy, h_sq, h_norm, f_free, f, nx, ny, n_xy, nz, c, inv, qa[4], qd[4];
    const qs_real *qp;
    int i, tilt_limited = 0;
    if (out == 0) {{
        return QS_ERR_NULL;
    }}
    out->f = QS_R(0.0);
    for (i = 0; i < 3; i++) {{
        out->n[i] = QS_R(0.0);
    }}
    for (i = 0; i < 4; i++) {{
        out->q_d[i] = QS_R(0.0);
    }}
    out->thrust_limited = out->tilt_limited = 0;
    if (p == 0 || r == 0 || v == 0 || r_d == 0) {{
        return QS_ERR_NULL;
    }}
    if (!qs_finite(p->k1) || !qs_finite(p->k2) || !qs_finite(p->k3) || !qs_finite(p->k4) || !(p->k1 > QS_R(0.0))
        || !(p->k2 > QS_R(0.0)) || !(p->k3 > QS_R(0.0)) || !(p->k4 > QS_R(0.0)) || !qs_finite(p->f_min)
        || !qs_finite(p->f_max) || !(p->f_min > QS_R(0.0)) || !(p->f_min < p->f_max) || !(p->mass > QS_R(0.0))
        || !qs_finite(p->mass) || !qs_finite(p->g) || !qs_sin_cos(p->sin_phi_max, p->cos_phi_max)
        || !qs_all_finite(p->q_psi, 4) || !qs_unit(p->q_psi)) {{
        return QS_ERR_PARAMS;
    }}
    if (!qs_all_finite(r, 3) || !qs_all_finite(v, 3) || !qs_all_finite(r_d, 3)) {{
        return QS_ERR_NONFINITE;
    }}
    /* Eqs. 19-20: the demanded acceleration. */
    a_z = p->g - p->k1 * (r[2] - r_d[2]) - p->k2 * v[2];
    hx = -p->k3 * (r[0] - r_d[0]) - p->k4 * v[0];
    hy = -p->k3 * (r[1] - r_d[1]) - p->k4 * v[1];
    h_sq = hx * hx + hy * hy;
    h_norm = QS_SQRT(h_sq);
    /* The unconstrained fixed point of eqs. 20 and 22, then the tilt limit. */
    if (a_z > QS_R(0.0)) {{
        const qs_real total = QS_SQRT(h_norm * h_norm + a_z * a_z);
        if (h_norm > p->sin_phi_max * total) {{
            tilt_limited = 1;
            f_free = p->mass * a_z / p->cos_phi_max;
        }} else {{
            f_free = p->mass * total;
        }}
    }} else {{
        f_free = -HUGE_VAL; /* -infinity, as in the Rust code: f becomes f_min */
    }}
    f = qs_min(qs_max(f_free, p->f_min), p->f_max);
    /* Eqs. 21-22 with the final f. */
    nx = p->mass * hx / f;
    ny = p->mass * hy / f;
    n_xy = QS_SQRT(nx * nx + ny * ny);
    if (n_xy > p->sin_phi_max) {{
        const qs_real scale = p->sin_phi_max / n_xy;
        tilt_limited = 1;
        nx = nx * scale;
        ny = ny * scale;
    }}
    nz = QS_SQRT(qs_max(QS_R(1.0) - (nx * nx + ny * ny), QS_R(0.0)));
    /* Eqs. 23-25: q_d = q_a (x) q_psi, q_a the tilt from k to n. */
    c = QS_SQRT(qs_max(QS_R(0.5) * (QS_R(1.0) + nz), QS_R(0.0)));
    inv = QS_R(0.5) / qs_max(c, QS_R(1e-12));
    qa[0] = -ny * inv;
    qa[1] = nx * inv;
    qa[2] = QS_R(0.0);
    qa[3] = c;
    qp = p->q_psi;
    qd[0] = qp[3] * qa[0] + qp[2] * qa[1] - qp[1] * qa[2] + qp[0] * qa[3];
    qd[1] = -qp[2] * qa[0] + qp[3] * qa[1] + qp[0] * qa[2] + qp[1] * qa[3];
    qd[2] = qp[1] * qa[0] - qp[0] * qa[1] + qp[3] * qa[2] + qp[2] * qa[3];
    qd[3] = -qp[0] * qa[0] - qp[1] * qa[1] - qp[2] * qa[2] + qp[3] * qa[3];
    if (!qs_finite(f) || !qs_finite(nx) || !qs_finite(ny) || !qs_finite(nz) || !qs_all_finite(qd, 4)) {{
        return QS_ERR_RANGE;
    }}
    for (i = 0; i < 4; i++) {{
        out->q_d[i] = qd[i];
    }}
    out->f = f;
    out->n[0] = nx;
    out->n[1] = ny;
    out->n[2] = nz;
    out->thrust_limited = f != f_free;
    out->tilt_limited = tilt_limited;
    return QS_OK;
}}

{law_source}int qs_{id}_allocate(qs_real f, const qs_real tau[3], qs_allocation *out) {{
    qs_real d[4];
    if (out == 0) {{
        return QS_ERR_NULL;
    }}
    memset(out, 0, sizeof *out);
    if (tau == 0) {{
        return QS_ERR_NULL;
    }}
    d[0] = f;
    d[1] = tau[0];
    d[2] = tau[1];
    d[3] = tau[2];
    return qs_alloc_allocate(d, out);
}}

{control_source}",
        name = law.name(),
        tables = tables,
        ALGORITHM = allocator::ALGORITHM,
        law_source = parts.law_source,
        control_source = parts.control_source,
    );
    Ok(vec![ReportFile::text(format!("quadstep_{id}.h"), header), ReportFile::text(format!("quadstep_{id}.c"), source)])
}

/// The parts of a law that commands a torque (paper, corrected).
fn torque_law_parts(law: LawKind, id: &str, upper: &str, k5: &str, k6: &str, j_list: &str) -> LawParts {
    let has_ff = law == LawKind::Corrected;
    let ff_line = if has_ff {
        "with has_rates, the feed-forward terms for a moving q_d are added"
    } else {
        "has_rates must be 0 (this law has no feed-forward)"
    };
    let ff_block = if has_ff {
        format!(
            "    if (input->has_rates) {{
        /* Derivation T6: the feed-forward terms for a moving q_d, added as the Rust law adds them. */
        qs_real f[3];
        qs_{id}_law_tau_ff(input->q_b, qd, input->w, input->w_d, input->w_d_dot, params->j, params->k5, params->k6, f);
        for (i = 0; i < 3; i++) {{
            t[i] = t[i] + f[i];
        }}
    }}
"
        )
    } else {
        "    if (input->has_rates) {
        return QS_ERR_NO_FEED_FORWARD;
    }
"
        .to_string()
    };
    let rates_checked = if has_ff {
        "    if (input->has_rates && (!qs_all_finite(input->w_d, 3) || !qs_all_finite(input->w_d_dot, 3))) {
        return QS_ERR_NONFINITE;
    }
"
    } else {
        ""
    };
    LawParts {
        params_block: format!(
            "/* The law's gains and the nominal inertia it assumes. */
typedef struct {{
    qs_real k5;   /* > 0: scales alpha1 = -k5 eps */
    qs_real k6;   /* > 0: damps z2 = w - alpha1 */
    qs_real j[6]; /* nominal inertia Jxx, Jyy, Jzz, Jxy, Jxz, Jyz (kg m^2, body; positive definite) */
}} qs_{id}_params;

/* The values this export was made with: k5 = {k5}, k6 = {k6}, J of the scenario's vehicle. */
#define QS_{upper}_PARAMS_INIT {{ QS_R({k5}), QS_R({k6}), {{ {j_list} }} }}

"
        ),
        law_decl: format!(
            "/* tau_b (N m, body axes) for one control step; {ff_line}.
 * Returns QS_OK, or a QS_ERR_* code with tau set to zero. */
int qs_{id}_torque(const qs_{id}_params *params, const qs_attitude_input *input, qs_real tau[3]);

"
        ),
        output_block: format!(
            "/* What one control step commands. */
typedef struct {{
    qs_position_output position; /* the thrust and q_d, and whether a limit acted */
    qs_real tau[3];              /* the law's torque (N m, body axes) */
    qs_allocation allocation;    /* the rotor speed commands and the saturation status */
}} qs_{id}_output;

/* One control step: the position loop for the reference r_d (m, inertial),
 * the law with q_d held constant, the allocator. Returns QS_OK, or the first
 * stage's QS_ERR_* code with out zeroed. */
int qs_{id}_control(const qs_{id}_params *law, const qs_position_params *position, const qs_state *state,
    const qs_real r_d[3], qs_{id}_output *out);

"
        ),
        law_source: format!(
            "int qs_{id}_torque(const qs_{id}_params *params, const qs_attitude_input *input, qs_real tau[3]) {{
    qs_real qd[4];
    qs_real t[3];
    qs_real dot;
    int i;
    if (tau == 0) {{
        return QS_ERR_NULL;
    }}
    tau[0] = tau[1] = tau[2] = QS_R(0.0);
    if (params == 0 || input == 0) {{
        return QS_ERR_NULL;
    }}
    if (!(params->k5 > QS_R(0.0)) || !(params->k6 > QS_R(0.0)) || !qs_finite(params->k5) || !qs_finite(params->k6)
        || !qs_inertia(params->j)) {{
        return QS_ERR_PARAMS;
    }}
    if (!qs_all_finite(input->q_b, 4) || !qs_all_finite(input->w, 3) || !qs_all_finite(input->q_d, 4)) {{
        return QS_ERR_NONFINITE;
    }}
{rates_checked}    if (!qs_unit(input->q_b) || !qs_unit(input->q_d)) {{
        return QS_ERR_NOT_UNIT;
    }}
    /* The sign of q_d with q_d . q_b >= 0, as quadstep's simulator chooses it (choose_sign). */
    /* q_d . q_b summed as nalgebra sums a 4-vector's dot product, (0 + 2) + (1 + 3). */
    dot = (input->q_d[0] * input->q_b[0] + input->q_d[2] * input->q_b[2])
        + (input->q_d[1] * input->q_b[1] + input->q_d[3] * input->q_b[3]);
    for (i = 0; i < 4; i++) {{
        qd[i] = dot < QS_R(0.0) ? -input->q_d[i] : input->q_d[i];
    }}
    qs_{id}_law_tau_b(input->q_b, qd, input->w, params->j, params->k5, params->k6, t);
{ff_block}    if (!qs_all_finite(t, 3)) {{
        return QS_ERR_RANGE;
    }}
    for (i = 0; i < 3; i++) {{
        tau[i] = t[i];
    }}
    return QS_OK;
}}

"
        ),
        control_source: format!(
            "int qs_{id}_control(const qs_{id}_params *law, const qs_position_params *position, const qs_state *state,
    const qs_real r_d[3], qs_{id}_output *out) {{
    qs_attitude_input in;
    int status;
    if (out == 0) {{
        return QS_ERR_NULL;
    }}
    memset(out, 0, sizeof *out);
    if (state == 0) {{
        return QS_ERR_NULL;
    }}
    status = qs_{id}_position_command(position, state->r, state->v, r_d, &out->position);
    if (status == QS_OK) {{
        qs_attitude_input_of(state, out->position.q_d, &in);
        status = qs_{id}_torque(law, &in, out->tau);
    }}
    if (status == QS_OK) {{
        status = qs_{id}_allocate(out->position.f, out->tau, &out->allocation);
    }}
    if (status != QS_OK) {{
        memset(out, 0, sizeof *out);
    }}
    return status;
}}
"
        ),
    }
}

/// The parts of the lag-aware law, which commands a torque rate through the
/// rotors' lag (derivation L1-L4), allocated as a wrench rate.
fn lag_aware_parts(scenario: &Scenario, id: &str, upper: &str, j_list: &str) -> LawParts {
    let g = scenario.attitude().gains_for(Some(LawKind::LagAware));
    let (k5, k6, k7, gamma) = (lit(g.k5), lit(g.k6), lit(g.k7), lit(g.gamma));
    let tau_m = lit(scenario.vehicle().tau_m);
    let dt = lit(scenario.sim().control_dt());
    LawParts {
        params_block: format!(
            "/* The law's gains, the nominal inertia, and the rotors' lag it steps through. */
typedef struct {{
    qs_real k5;    /* > 0: scales alpha1 = -k5 eps */
    qs_real k6;    /* > 0: damps z2 = w - alpha1 */
    qs_real k7;    /* > 0 (1/s): the decay rate of z3 = tau_r - tau_des */
    qs_real gamma; /* > 0: the weight of z3 in V3 */
    qs_real tau_m; /* > 0 (s): the rotors' first-order time constant (eq. 16) */
    qs_real dt;    /* > 0 (s): the control period, over which each command is held */
    qs_real j[6];  /* nominal inertia Jxx, Jyy, Jzz, Jxy, Jxz, Jyz (kg m^2, body; positive definite) */
}} qs_{id}_params;

/* The values this export was made with: k5 = {k5}, k6 = {k6}, k7 = {k7}, gamma = {gamma},
 * the vehicle's tau_m and the scenario's control period. */
#define QS_{upper}_PARAMS_INIT {{ QS_R({k5}), QS_R({k6}), QS_R({k7}), QS_R({gamma}), QS_R({tau_m}), QS_R({dt}), {{ {j_list} }} }}

"
        ),
        law_decl: format!(
            "/* The torque rate nu (N m/s, body axes) and the desired torque tau_des (N m)
 * for one control step (derivation L1-L4): nu = tau_des_dot - z2 / gamma - k7 z3,
 * z3 = tau_r - tau_des, tau_r the torque the measured rotor speeds (rad/s, the
 * export's rotor order) give, w_dot = J^-1 (tau_r - w x Jw). has_rates must be
 * 0: this law's feed-forward needs w_d_ddot, not exported. Returns QS_OK, or a
 * QS_ERR_* code with nu and tau_des zeroed (QS_ERR_SPEED: a rotor speed < 0). */
int qs_{id}_torque_rate(const qs_{id}_params *params, const qs_attitude_input *input, const qs_real rotor_speeds[4],
    qs_real nu[3], qs_real tau_des[3]);

/* One rate allocation's result. */
#ifndef QS_RATE_ALLOCATION_DEFINED
#define QS_RATE_ALLOCATION_DEFINED
typedef struct {{
    qs_real targets[4]; /* rotor speed commands (rad/s), within each rotor's limits */
    qs_real rate[4];    /* the wrench rate they give, [f_dot, tau_x_dot, tau_y_dot, tau_z_dot] (N/s, N m/s) */
    int saturated;      /* some rotor's rate sits at a bound the unconstrained one passes */
}} qs_rate_allocation;
#endif

/* Rotor speed commands for the wrench rate `rate` (N/s, N m/s) at the measured
 * rotor speeds (rad/s, >= 0), for commands that act with time constant tau_eff (s,
 * > 0): the allocation QP's weighted least squares in the box of rotor-speed
 * rates the limits leave (quadstep's Allocator::allocate_rate, the exact
 * solver's box QP). Returns QS_OK, or with out zeroed QS_ERR_NULL,
 * QS_ERR_NONFINITE, QS_ERR_SPEED (a rotor speed < 0), QS_ERR_PARAMS
 * (tau_eff not > 0) or QS_ERR_RANGE (a target or rate not finite). */
int qs_{id}_allocate_rate(const qs_real rate[4], const qs_real rotor_speeds[4], qs_real tau_eff,
    qs_rate_allocation *out);

"
        ),
        output_block: format!(
            "/* What one control step commands. */
typedef struct {{
    qs_position_output position;   /* the thrust and q_d, and whether a limit acted */
    qs_real tau[3];                /* tau_des (N m, body axes) */
    qs_real torque_rate[3];        /* nu (N m/s, body axes) */
    qs_rate_allocation allocation; /* the rotor speed commands */
}} qs_{id}_output;

/* One control step: the position loop for the reference r_d (m, inertial),
 * the law with q_d held constant, then the wrench rate [(f - f_r) / tau_eff,
 * nu] allocated, f_r the thrust of the measured rotor speeds and tau_eff =
 * dt / (1 - exp(-dt / tau_m)) (the time constant that makes the period's
 * mean rate the commanded one), as quadstep's simulator does. Returns QS_OK,
 * or the first stage's QS_ERR_* code with out zeroed. */
int qs_{id}_control(const qs_{id}_params *law, const qs_position_params *position, const qs_state *state,
    const qs_real r_d[3], qs_{id}_output *out);

"
        ),
        law_source: format!(
            "int qs_{id}_torque_rate(const qs_{id}_params *p, const qs_attitude_input *input, const qs_real rotor_speeds[4],
    qs_real nu[3], qs_real tau_des[3]) {{
    qs_real qd[4], om2[4], produced[4], tau_r[3], jm[3][3], ji[3][3], jw[3], c[3], rhs[3], wd[3];
    qs_real t[3], a[3], d[3], det, m12_23, m11_23, m11_22, dot;
    int i;
    if (nu == 0 || tau_des == 0) {{
        return QS_ERR_NULL;
    }}
    nu[0] = nu[1] = nu[2] = tau_des[0] = tau_des[1] = tau_des[2] = QS_R(0.0);
    if (p == 0 || input == 0 || rotor_speeds == 0) {{
        return QS_ERR_NULL;
    }}
    if (!(p->k5 > QS_R(0.0)) || !(p->k6 > QS_R(0.0)) || !(p->k7 > QS_R(0.0)) || !(p->gamma > QS_R(0.0))
        || !(p->tau_m > QS_R(0.0)) || !(p->dt > QS_R(0.0)) || !qs_finite(p->k5) || !qs_finite(p->k6)
        || !qs_finite(p->k7) || !qs_finite(p->gamma) || !qs_finite(p->tau_m) || !qs_finite(p->dt)
        || !qs_inertia(p->j)) {{
        return QS_ERR_PARAMS;
    }}
    if (!qs_all_finite(input->q_b, 4) || !qs_all_finite(input->w, 3) || !qs_all_finite(input->q_d, 4)
        || !qs_all_finite(rotor_speeds, 4)) {{
        return QS_ERR_NONFINITE;
    }}
    for (i = 0; i < 4; i++) {{
        if (rotor_speeds[i] < QS_R(0.0)) {{
            return QS_ERR_SPEED;
        }}
    }}
    if (input->has_rates) {{
        return QS_ERR_NO_FEED_FORWARD;
    }}
    if (!qs_unit(input->q_b) || !qs_unit(input->q_d)) {{
        return QS_ERR_NOT_UNIT;
    }}
    /* q_d . q_b summed as nalgebra sums a 4-vector's dot product, (0 + 2) + (1 + 3). */
    dot = (input->q_d[0] * input->q_b[0] + input->q_d[2] * input->q_b[2])
        + (input->q_d[1] * input->q_b[1] + input->q_d[3] * input->q_b[3]);
    for (i = 0; i < 4; i++) {{
        qd[i] = dot < QS_R(0.0) ? -input->q_d[i] : input->q_d[i];
        om2[i] = rotor_speeds[i] * rotor_speeds[i];
    }}
    /* The rotors' wrench M Omega^2 (nominal mixer), its torque tau_r. */
    qs_alloc_mul(qs_alloc_mixer, om2, produced);
    for (i = 0; i < 3; i++) {{
        tau_r[i] = produced[i + 1];
    }}
    /* w_dot = J^-1 (tau_r - w x Jw): J and its inverse as nalgebra's try_inverse forms it (cofactors). */
    jm[0][0] = p->j[0];
    jm[1][1] = p->j[1];
    jm[2][2] = p->j[2];
    jm[0][1] = jm[1][0] = p->j[3];
    jm[0][2] = jm[2][0] = p->j[4];
    jm[1][2] = jm[2][1] = p->j[5];
    m12_23 = jm[1][1] * jm[2][2] - jm[2][1] * jm[1][2];
    m11_23 = jm[1][0] * jm[2][2] - jm[2][0] * jm[1][2];
    m11_22 = jm[1][0] * jm[2][1] - jm[2][0] * jm[1][1];
    det = jm[0][0] * m12_23 - jm[0][1] * m11_23 + jm[0][2] * m11_22;
    ji[0][0] = m12_23 / det;
    ji[0][1] = (jm[0][2] * jm[2][1] - jm[2][2] * jm[0][1]) / det;
    ji[0][2] = (jm[0][1] * jm[1][2] - jm[1][1] * jm[0][2]) / det;
    ji[1][0] = -m11_23 / det;
    ji[1][1] = (jm[0][0] * jm[2][2] - jm[2][0] * jm[0][2]) / det;
    ji[1][2] = (jm[0][2] * jm[1][0] - jm[1][2] * jm[0][0]) / det;
    ji[2][0] = m11_22 / det;
    ji[2][1] = (jm[0][1] * jm[2][0] - jm[2][1] * jm[0][0]) / det;
    ji[2][2] = (jm[0][0] * jm[1][1] - jm[1][0] * jm[0][1]) / det;
    for (i = 0; i < 3; i++) {{
        jw[i] = jm[i][0] * input->w[0] + jm[i][1] * input->w[1] + jm[i][2] * input->w[2];
    }}
    c[0] = input->w[1] * jw[2] - input->w[2] * jw[1];
    c[1] = input->w[2] * jw[0] - input->w[0] * jw[2];
    c[2] = input->w[0] * jw[1] - input->w[1] * jw[0];
    for (i = 0; i < 3; i++) {{
        rhs[i] = tau_r[i] - c[i];
    }}
    for (i = 0; i < 3; i++) {{
        wd[i] = ji[i][0] * rhs[0] + ji[i][1] * rhs[1] + ji[i][2] * rhs[2];
    }}
    /* The corrected law's tau_des and alpha1, and tau_des_dot (derivation L2). */
    qs_corrected_law_tau_b(input->q_b, qd, input->w, p->j, p->k5, p->k6, t);
    qs_corrected_law_alpha1(input->q_b, qd, p->k5, a);
    qs_{id}_law_tau_b_dot(input->q_b, qd, input->w, wd, p->j, p->k5, p->k6, d);
    for (i = 0; i < 3; i++) {{
        const qs_real z2 = input->w[i] - a[i];
        const qs_real z3 = tau_r[i] - t[i];
        tau_des[i] = t[i];
        nu[i] = d[i] - z2 / p->gamma - z3 * p->k7;
    }}
    if (!qs_all_finite(nu, 3) || !qs_all_finite(tau_des, 3)) {{
        nu[0] = nu[1] = nu[2] = tau_des[0] = tau_des[1] = tau_des[2] = QS_R(0.0);
        return QS_ERR_RANGE;
    }}
    return QS_OK;
}}

int qs_{id}_allocate_rate(const qs_real rate[4], const qs_real rotor_speeds[4], qs_real tau_eff,
    qs_rate_allocation *out) {{
    /* Port of Allocator::allocate_rate (src/allocation/rate.rs) with the exact solver. */
    qs_real lo[4], hi[4], om[4], x[4], xfree[4], y[4], floor_speed, top = QS_R(0.0);
    int i;
    if (out == 0) {{
        return QS_ERR_NULL;
    }}
    memset(out, 0, sizeof *out);
    if (rate == 0 || rotor_speeds == 0) {{
        return QS_ERR_NULL;
    }}
    if (!qs_all_finite(rate, 4) || !qs_all_finite(rotor_speeds, 4)) {{
        return QS_ERR_NONFINITE;
    }}
    for (i = 0; i < 4; i++) {{
        if (rotor_speeds[i] < QS_R(0.0)) {{
            return QS_ERR_SPEED;
        }}
    }}
    if (!(tau_eff > QS_R(0.0)) || !qs_finite(tau_eff)) {{
        return QS_ERR_PARAMS;
    }}
    for (i = 0; i < 4; i++) {{
        top = qs_max(top, qs_alloc_speed_max[i]);
    }}
    /* SPEED_FLOOR (rate.rs) of the top speed: below it a rotor's rate of u = Omega^2 is taken at the floor. */
    floor_speed = QS_R(1e-3) * top;
    for (i = 0; i < 4; i++) {{
        const qs_real sc = qs_alloc_scale[i];
        om[i] = qs_max(rotor_speeds[i], floor_speed);
        lo[i] = qs_min(QS_R(2.0) * om[i] * (qs_alloc_speed_min[i] - rotor_speeds[i]) / tau_eff / sc, QS_R(0.0));
        hi[i] = qs_max(QS_R(2.0) * om[i] * (qs_alloc_speed_max[i] - rotor_speeds[i]) / tau_eff / sc, QS_R(0.0));
        if (qs_alloc_speed_min[i] == qs_alloc_speed_max[i]) {{
            lo[i] = hi[i] = QS_R(0.0);
        }}
    }}
    (void)qs_alloc_solve_box(rate, lo, hi, x);
    qs_alloc_mul(qs_alloc_k, rate, xfree);
    for (i = 0; i < 4; i++) {{
        qs_real target;
        y[i] = x[i] * qs_alloc_scale[i];
        target = rotor_speeds[i] + tau_eff * y[i] / (QS_R(2.0) * om[i]);
        out->targets[i] = target < qs_alloc_speed_min[i] ? qs_alloc_speed_min[i]
            : target > qs_alloc_speed_max[i]            ? qs_alloc_speed_max[i]
                                                        : target;
        if (fabs(x[i] - xfree[i]) > QS_R(1e-9) * (QS_R(1.0) + fabs(xfree[i]))) {{
            out->saturated = 1;
        }}
    }}
    qs_alloc_mul(qs_alloc_mixer, y, out->rate);
    if (!qs_all_finite(out->targets, 4) || !qs_all_finite(out->rate, 4)) {{
        memset(out, 0, sizeof *out);
        return QS_ERR_RANGE;
    }}
    return QS_OK;
}}

"
        ),
        control_source: format!(
            "int qs_{id}_control(const qs_{id}_params *law, const qs_position_params *position, const qs_state *state,
    const qs_real r_d[3], qs_{id}_output *out) {{
    qs_attitude_input in;
    qs_real om2[4], produced[4], rate[4], tau_eff;
    int i, status;
    if (out == 0) {{
        return QS_ERR_NULL;
    }}
    memset(out, 0, sizeof *out);
    if (state == 0 || law == 0) {{
        return QS_ERR_NULL;
    }}
    status = qs_{id}_position_command(position, state->r, state->v, r_d, &out->position);
    if (status == QS_OK) {{
        qs_attitude_input_of(state, out->position.q_d, &in);
        status = qs_{id}_torque_rate(law, &in, state->rotor_speeds, out->torque_rate, out->tau);
    }}
    if (status == QS_OK) {{
        /* The thrust rate that closes the thrust error within the rotors' lag, as the simulator forms it. */
        tau_eff = law->dt / -expm1(-law->dt / law->tau_m);
        for (i = 0; i < 4; i++) {{
            om2[i] = state->rotor_speeds[i] * state->rotor_speeds[i];
        }}
        qs_alloc_mul(qs_alloc_mixer, om2, produced);
        rate[0] = (out->position.f - produced[0]) / tau_eff;
        for (i = 0; i < 3; i++) {{
            rate[i + 1] = out->torque_rate[i];
        }}
        status = qs_{id}_allocate_rate(rate, state->rotor_speeds, tau_eff, &out->allocation);
    }}
    if (status != QS_OK) {{
        memset(out, 0, sizeof *out);
    }}
    return status;
}}
"
        ),
    }
}
