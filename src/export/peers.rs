//! The C99 export of the peer laws (SE(3), PX4, INDI). These laws are
//! hand-written Rust, not derived in `proofs/`, so there is no symbolic
//! expression to print: their C (`se3.c`, `px4.c`, `indi.c` over the shared
//! `peers.c`, `filter.c`) is a port of src/control/laws/{se3,px4,indi,filter}.rs,
//! operation for operation in nalgebra's order of arithmetic, and the
//! software-in-the-loop test holds it to the Rust law (tests/export.rs).
//! Their parameters are read off the Rust law the simulator builds for the
//! scenario, so the export flies the same gains, filters and torque unit.

use super::ExportError;
use super::parts::{LawParts, lit};
use crate::control::laws::{AttitudeLaw, inertia_entries};
use crate::control::{AttitudeDesign, LawKind};
use crate::params::Scenario;

/// The shared helpers (quaternions, the Butterworth filter) and each law's port.
const SHARED: &str = include_str!("peers.c");
const FILTER: &str = include_str!("filter.c");
const SE3: &str = include_str!("se3.c");
const PX4: &str = include_str!("px4.c");
const INDI: &str = include_str!("indi.c");

/// `QS_R(x)` for each of `xs`, comma-separated.
fn reals(xs: &[f64]) -> String {
    xs.iter().map(|x| format!("QS_R({})", lit(*x))).collect::<Vec<_>>().join(", ")
}

/// The filter type the stateful laws share (guarded: two exports link together).
const FILTER_TYPE: &str = "/* A second-order Butterworth low-pass filter's state, per axis of a 3-vector
 * (quadstep's Butterworth2, a port of PX4's LowPassFilter2p). */
#ifndef QS_BUTTERWORTH2_DEFINED
#define QS_BUTTERWORTH2_DEFINED
typedef struct {
    qs_real cutoff_hz; /* Hz; 0 passes the signal through */
    qs_real dt;        /* the sample period the coefficients are for (s; 0: none yet) */
    qs_real b[3], a[2];
    qs_real d1[3], d2[3];
    int started;
} qs_butterworth2;
#endif

";

/// The law's description in the header.
pub(super) fn law_text(law: LawKind) -> &'static str {
    match law {
        LawKind::Se3 => {
            " * The law: geometric attitude control on SO(3) (Lee, Leok and McClamroch,\n * CDC 2010, eqs. 10-16) in RotorPy's form, gains as angular accelerations:\n *   tau = J (-k_R e_R - k_w e_w) + w x Jw,  e_R = 1/2 (R_d^T R - R^T R_d)^vee,\n * with has_rates the feed-forward J (k_w w_r + w_r_dot), w_r = R^T R_d w_d.\n"
        }
        LawKind::Px4 => {
            " * The law: PX4's cascaded attitude P (AttitudeControl::update: tilt first,\n * yaw weighted by MC_YAW_WEIGHT, rates clipped to MC_*RATE_MAX) and rate PID\n * (RateControl::update: P on the rate error, I with PX4's anti-windup factor\n * and limit, D on the filtered angular acceleration), the gyro through a\n * 2nd-order Butterworth at IMU_GYRO_CUTOFF and its difference at\n * IMU_DGYRO_CUTOFF. Its output, a normalised torque, is scaled to N m by\n * torque_unit (the largest torque one rotor at full speed makes per axis).\n * It keeps state between steps (qs_px4_memory) and has no feed-forward:\n * has_rates must be 0.\n"
        }
        _ => {
            " * The law: incremental nonlinear dynamic inversion (Smeur, Chu and de Croon,\n * JGCD 2016, eq. 9, without the adaptation of the control effectiveness):\n *   tau = tau_f + J (nu - w_dot_f),  nu = k_att eq - k_rate w,\n * tau_f the torque of the measured rotor speeds (nominal mixer) and w_dot_f\n * the measured rates' difference, both through the same 2nd-order Butterworth;\n * its first step inverts the model, J nu + w x Jw. It keeps state between\n * steps (qs_indi_memory) and has no feed-forward: has_rates must be 0.\n"
        }
    }
}

/// The parts of a peer law's export.
pub(super) fn peer_parts(scenario: &Scenario, law: LawKind) -> Result<LawParts, ExportError> {
    let gains = scenario.attitude().gains_for(Some(law));
    let built = law.controller(&gains, scenario.vehicle());
    let j = reals(&inertia_entries(&scenario.vehicle().inertia));
    let state_note = "/* The law's memory between control steps: qs_<law>_reset before the first
 * step (and after any gap in the steps; the filters' cutoffs are read there);
 * each step with QS_OK advances it, a refused step (the control step's too)
 * leaves it as it was, a memory whose ready field reset did not set is
 * refused (QS_ERR_MEMORY; a zeroed or stray one, not every garbage one).
 * Each step takes dt (s, > 0), the time since the last step: the law
 * differentiates the rate over it and runs its filters at 1/dt (dt is not read
 * at the first step after a reset). Give dt from the step's own clock rather
 * than as a difference of float times: a float time of an hour rounds to
 * 0.2 ms. */
";
    Ok(match (law, built) {
        (LawKind::Se3, AttitudeLaw::Se3(l)) => LawParts {
            params_block: format!(
                "/* The law's gains and the nominal inertia it assumes. */
typedef struct {{
    qs_real k_r;  /* > 0 (1/s^2): angular acceleration per unit of e_R */
    qs_real k_w;  /* > 0 (1/s): angular acceleration per rad/s of e_w */
    qs_real j[6]; /* nominal inertia Jxx, Jyy, Jzz, Jxy, Jxz, Jyz (kg m^2, body; positive definite) */
}} qs_se3_params;

/* The values this export was made with: k_R = {kr}, k_w = {kw}, J of the scenario's vehicle. */
#define QS_SE3_PARAMS_INIT {{ QS_R({kr}), QS_R({kw}), {{ {j} }} }}

",
                kr = lit(l.k_r),
                kw = lit(l.k_w),
            ),
            law_decl: "/* tau (N m, body axes) for one control step; with has_rates, the feed-forward
 * terms for a moving q_d are added. Returns QS_OK, or a QS_ERR_* code with tau
 * set to zero. */
int qs_se3_torque(const qs_se3_params *params, const qs_attitude_input *input, qs_real tau[3]);

"
            .into(),
            output_block: output_block("se3", "the law's torque (N m, body axes)", false),
            law_source: format!("{SHARED}{SE3}"),
            control_source: control_source("se3", "qs_se3_torque(law, &in, out->tau)", false),
        },
        (LawKind::Px4, AttitudeLaw::Px4(l)) => {
            let (gyro, dgyro) = l.filter_cutoffs_hz();
            let v = |x: nalgebra::Vector3<f64>| format!("{{ {} }}", reals(x.as_slice()));
            LawParts {
                params_block: format!(
                    "/* PX4's gains and limits as quadstep sets them from the scenario's k5, k6
 * (MC_ROLL_P = MC_PITCH_P and MC_ROLLRATE_P = MC_PITCHRATE_P, the other gains
 * in PX4's default ratios to them), and the torque unit of the vehicle. */
typedef struct {{
    qs_real att_p[3];       /* > 0 (1/s): MC_ROLL_P, MC_PITCH_P, MC_YAW_P */
    qs_real yaw_weight;     /* in [0, 1]: MC_YAW_WEIGHT */
    qs_real rate_p[3];      /* > 0 (normalised torque per rad/s): MC_*RATE_P */
    qs_real rate_i[3];      /* >= 0 (per rad): MC_*RATE_I */
    qs_real rate_d[3];      /* >= 0 (per rad/s^2): MC_*RATE_D */
    qs_real int_lim[3];     /* >= 0 (normalised torque): MC_*R_INT_LIM */
    qs_real rate_max[3];    /* > 0 (rad/s): MC_*RATE_MAX */
    qs_real torque_unit[3]; /* > 0 (N m): a normalised torque of 1 per axis */
    qs_real gyro_cutoff_hz;  /* >= 0 (Hz): IMU_GYRO_CUTOFF (0: no filter) */
    qs_real dgyro_cutoff_hz; /* >= 0 (Hz): IMU_DGYRO_CUTOFF (0: no filter) */
}} qs_px4_params;

/* The values this export was made with (k5 = {k5}, k6 = {k6}). */
#define QS_PX4_PARAMS_INIT {{ {att_p}, QS_R({yw}), {rate_p}, {rate_i}, {rate_d}, {int_lim}, {rate_max}, {unit}, QS_R({gyro}), QS_R({dgyro}) }}

{FILTER_TYPE}{state_note}typedef struct {{
    qs_real rate_int[3];   /* the rate integrator (normalised torque) */
    qs_butterworth2 gyro;  /* the gyro's filter */
    qs_butterworth2 dgyro; /* the angular acceleration's filter */
    qs_real last_w[3];     /* the last step's rate (rad/s) */
    int has_last;          /* a step has been taken */
    int ready;             /* QS_MEMORY_READY when made by qs_px4_reset */
}} qs_px4_memory;

",
                    k5 = lit(gains.k5),
                    k6 = lit(gains.k6),
                    att_p = v(l.att_p),
                    yw = lit(l.yaw_weight),
                    rate_p = v(l.rate_p),
                    rate_i = v(l.rate_i),
                    rate_d = v(l.rate_d),
                    int_lim = v(l.int_lim),
                    rate_max = v(l.rate_max),
                    unit = v(l.torque_unit),
                    gyro = lit(gyro),
                    dgyro = lit(dgyro),
                ),
                law_decl: "/* Clear the memory for a first step. Returns QS_OK, or QS_ERR_NULL or
 * QS_ERR_PARAMS with the memory zeroed. */
int qs_px4_reset(const qs_px4_params *params, qs_px4_memory *memory);

/* tau (N m, body axes) for one control step dt (s) after the last one.
 * Returns QS_OK, or a QS_ERR_* code with tau set to zero and the memory
 * unchanged. */
int qs_px4_torque(const qs_px4_params *params, qs_px4_memory *memory, qs_real dt, const qs_attitude_input *input,
    qs_real tau[3]);

"
                .into(),
                output_block: output_block("px4", "the law's torque (N m, body axes)", true),
                law_source: format!("{SHARED}{FILTER}{PX4}"),
                control_source: control_source("px4", "qs_px4_torque(law, memory, dt, &in, out->tau)", true),
            }
        }
        (LawKind::Indi, AttitudeLaw::Indi(l)) => LawParts {
            params_block: format!(
                "/* The law's gains, the nominal inertia and its filter's cutoff (the nominal
 * mixer is the allocator's table). */
typedef struct {{
    qs_real k_att;     /* > 0 (1/s^2): angular acceleration per rad of attitude error */
    qs_real k_rate;    /* > 0 (1/s): angular acceleration per rad/s of rate */
    qs_real j[6];      /* nominal inertia Jxx, Jyy, Jzz, Jxy, Jxz, Jyz (kg m^2, body; positive definite) */
    qs_real cutoff_hz; /* >= 0 (Hz): the filter on both measurements (0: no filter) */
}} qs_indi_params;

/* The values this export was made with. */
#define QS_INDI_PARAMS_INIT {{ QS_R({ka}), QS_R({kr}), {{ {j} }}, QS_R({cut}) }}

{FILTER_TYPE}{state_note}typedef struct {{
    qs_real nu[3];                /* the last step's virtual control (rad/s^2, body) */
    qs_butterworth2 w_dot_filter; /* the angular acceleration's filter */
    qs_butterworth2 tau_filter;   /* the rotors' torque's filter */
    qs_real last_w[3];            /* the last step's rate (rad/s) */
    int has_last;                 /* a step has been taken */
    int ready;                    /* QS_MEMORY_READY when made by qs_indi_reset */
}} qs_indi_memory;

",
                ka = lit(l.k_att),
                kr = lit(l.k_rate),
                cut = lit(l.cutoff_hz()),
            ),
            law_decl: "/* Clear the memory for a first step. Returns QS_OK, or QS_ERR_NULL or
 * QS_ERR_PARAMS with the memory zeroed. */
int qs_indi_reset(const qs_indi_params *params, qs_indi_memory *memory);

/* tau (N m, body axes) for one control step dt (s) after the last one, from
 * the measured rotor speeds (rad/s, >= 0, the export's rotor order). Returns
 * QS_OK, or a QS_ERR_* code with tau set to zero and the memory unchanged
 * (QS_ERR_SPEED: a rotor speed < 0). */
int qs_indi_torque(const qs_indi_params *params, qs_indi_memory *memory, qs_real dt, const qs_attitude_input *input,
    const qs_real rotor_speeds[4], qs_real tau[3]);

"
            .into(),
            output_block: output_block("indi", "the law's torque (N m, body axes)", true),
            law_source: format!("{SHARED}{FILTER}{INDI}"),
            control_source: control_source(
                "indi",
                "qs_indi_torque(law, memory, dt, &in, state->rotor_speeds, out->tau)",
                true,
            ),
        },
        // A law that is not a peer, or a peer the scenario builds as another law.
        _ => return Err(ExportError::Law { law: law.name(), allowed: super::allowed() }),
    })
}

/// The output of one control step and the control step's declaration.
fn output_block(id: &str, tau: &str, stateful: bool) -> String {
    let (memory_arg, t_arg, extra) = if stateful {
        (format!(" qs_{id}_memory *memory,"), " qs_real dt,", " dt (s) after the last one")
    } else {
        (String::new(), "", "")
    };
    format!(
        "/* What one control step commands. */
typedef struct {{
    qs_position_output position; /* the thrust and q_d, and whether a limit acted */
    qs_real tau[3];              /* {tau} */
    qs_allocation allocation;    /* the rotor speed commands and the saturation status */
}} qs_{id}_output;

/* One control step{extra}: the position loop for the reference r_d (m, inertial),
 * the law with q_d held constant, the allocator. Returns QS_OK, or the first
 * stage's QS_ERR_* code with out zeroed (and the memory, if any, unchanged). */
int qs_{id}_control(const qs_{id}_params *law,{memory_arg} const qs_position_params *position, const qs_state *state,
   {t_arg} const qs_real r_d[3], qs_{id}_output *out);

"
    )
}

/// The control step's definition: position loop, `torque_call`, allocator.
fn control_source(id: &str, torque_call: &str, stateful: bool) -> String {
    let (memory_arg, t_arg) =
        if stateful { (format!(" qs_{id}_memory *memory,"), " qs_real dt,") } else { (String::new(), "") };
    // A step the allocator refuses leaves the memory as it was, like one the law refuses.
    let (keep, memory_check, restore) = if stateful {
        (
            format!("    qs_{id}_memory before;\n"),
            "    if (memory == 0) {\n        return QS_ERR_NULL;\n    }\n    before = *memory;\n",
            "        *memory = before;\n",
        )
    } else {
        (String::new(), "", "")
    };
    format!(
        "int qs_{id}_control(const qs_{id}_params *law,{memory_arg} const qs_position_params *position, const qs_state *state,
   {t_arg} const qs_real r_d[3], qs_{id}_output *out) {{
    qs_attitude_input in;
{keep}    int status;
    if (out == 0) {{
        return QS_ERR_NULL;
    }}
    memset(out, 0, sizeof *out);
    if (state == 0) {{
        return QS_ERR_NULL;
    }}
{memory_check}    status = qs_{id}_position_command(position, state->r, state->v, r_d, &out->position);
    if (status == QS_OK) {{
        qs_attitude_input_of(state, out->position.q_d, &in);
        status = {torque_call};
    }}
    if (status == QS_OK) {{
        status = qs_{id}_allocate(out->position.f, out->tau, &out->allocation);
    }}
    if (status != QS_OK) {{
        memset(out, 0, sizeof *out);
{restore}    }}
    return status;
}}
"
    )
}

#[cfg(test)]
mod tests {
    use std::f64::consts::{FRAC_PI_4, PI};

    use super::*;

    /// The constants the C writes as literals, with the Rust values they stand for.
    fn literals() -> [(&'static str, f64); 3] {
        [
            ("QS_R(3.141592653589793)", PI),
            ("QS_R(1.4142135623730951)", 2.0 * FRAC_PI_4.cos()),
            ("QS_R(6.981317007977318)", 400f64.to_radians()),
        ]
    }

    #[test]
    fn the_c_literals_are_the_rust_constants() {
        let c = format!("{SHARED}{FILTER}{SE3}{PX4}{INDI}");
        for (text, value) in literals() {
            assert_eq!(text, format!("QS_R({})", lit(value)), "{text}");
            assert!(c.contains(text), "{text} is not in the C");
        }
    }
}
