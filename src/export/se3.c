/* ======== The SO(3) law: a port of src/control/laws/se3.rs ======== */

/* Se3Law::e_r: e_R = 1/2 (R_d^T R - R^T R_d)^vee (Lee eq. 10), R = D(q_b)^T, R_d = D(q_d)^T. */
static void qs_se3_e_r(const qs_real q_b[4], const qs_real q_d[4], qs_real e_r[3]) {
    qs_real d_b[3][3], d_d[3][3], m[3][3];
    int i, j;
    qs_peer_dcm(q_b, d_b);
    qs_peer_dcm(q_d, d_d);
    /* m = R_d^T R = D(q_d) D(q_b)^T, each column as nalgebra's gemv sums it. */
    for (j = 0; j < 3; j++) {
        for (i = 0; i < 3; i++) {
            qs_real y = d_d[i][0] * d_b[j][0];
            y = d_d[i][1] * d_b[j][1] + y;
            y = d_d[i][2] * d_b[j][2] + y;
            m[i][j] = y;
        }
    }
    e_r[0] = QS_R(0.5) * (m[2][1] - m[1][2]);
    e_r[1] = QS_R(0.5) * (m[0][2] - m[2][0]);
    e_r[2] = QS_R(0.5) * (m[1][0] - m[0][1]);
}

int qs_se3_torque(const qs_se3_params *params, const qs_attitude_input *input, qs_real tau[3]) {
    qs_real qd[4], jm[3][3], e_r[3], v[3], jv[3], c[3], t[3];
    int i;
    if (tau == 0) {
        return QS_ERR_NULL;
    }
    tau[0] = tau[1] = tau[2] = QS_R(0.0);
    if (params == 0 || input == 0) {
        return QS_ERR_NULL;
    }
    if (!(params->k_r > QS_R(0.0)) || !(params->k_w > QS_R(0.0)) || !qs_finite(params->k_r)
        || !qs_finite(params->k_w) || !qs_inertia(params->j)) {
        return QS_ERR_PARAMS;
    }
    if (!qs_all_finite(input->q_b, 4) || !qs_all_finite(input->w, 3) || !qs_all_finite(input->q_d, 4)) {
        return QS_ERR_NONFINITE;
    }
    if (input->has_rates && (!qs_all_finite(input->w_d, 3) || !qs_all_finite(input->w_d_dot, 3))) {
        return QS_ERR_NONFINITE;
    }
    if (!qs_unit(input->q_b) || !qs_unit(input->q_d)) {
        return QS_ERR_NOT_UNIT;
    }
    /* The law is the same for either sign of q_d; the sign is chosen as the simulator does. */
    qs_peer_choose_sign(input->q_d, input->q_b, qd);
    qs_peer_inertia_matrix(params->j, jm);
    /* Se3Law::tau: tau = J (-k_R e_R - k_w w) + w x Jw. */
    qs_se3_e_r(input->q_b, qd, e_r);
    for (i = 0; i < 3; i++) {
        v[i] = -params->k_r * e_r[i] - params->k_w * input->w[i];
    }
    qs_peer_mul3(jm, v, jv);
    qs_peer_gyroscopic(jm, input->w, c);
    for (i = 0; i < 3; i++) {
        t[i] = jv[i] + c[i];
    }
    if (input->has_rates) {
        /* Se3Law::torque with rates (Lee eq. 16): + J (k_w w_r + w_r_dot), w_r = R^T R_d w_d,
         * w_r_dot = R^T R_d w_d_dot - w x w_r (desired_rate_and_acceleration). */
        qs_real w_r[3], r_dd[3], wxr[3], f[3], jf[3];
        qs_corrected_law_desired_rate(input->q_b, qd, input->w_d, w_r);
        qs_corrected_law_desired_rate(input->q_b, qd, input->w_d_dot, r_dd);
        qs_peer_cross(input->w, w_r, wxr);
        for (i = 0; i < 3; i++) {
            f[i] = params->k_w * w_r[i] + (r_dd[i] - wxr[i]);
        }
        qs_peer_mul3(jm, f, jf);
        for (i = 0; i < 3; i++) {
            t[i] = t[i] + jf[i];
        }
    }
    if (!qs_all_finite(t, 3)) {
        return QS_ERR_RANGE;
    }
    for (i = 0; i < 3; i++) {
        tau[i] = t[i];
    }
    return QS_OK;
}

