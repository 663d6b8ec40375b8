/* ======== PX4's attitude P and rate PID: a port of src/control/laws/px4.rs ======== */

/* |q| of a 4-vector as nalgebra forms it: its dot product pairs (0 + 2) + (1 + 3). */
static qs_real qs_px4_norm4(const qs_real q[4]) {
    qs_real a = q[0] * q[0], b = q[1] * q[1];
    const qs_real c = q[2] * q[2], d = q[3] * q[3];
    a += c;
    b += d;
    return QS_SQRT(QS_R(0.0) + (a + b));
}

/* shortest_arc: PX4's Quatf(src, dst), the shortest-arc rotation from src to dst, with its 180 deg case. */
static void qs_px4_shortest_arc(const qs_real src[3], const qs_real dst[3], qs_real q[4]) {
    qs_real cr[3], dt, q4, n;
    int i;
    qs_peer_cross(src, dst, cr);
    dt = src[0] * dst[0] + src[1] * dst[1] + src[2] * dst[2];
    if (QS_SQRT(cr[0] * cr[0] + cr[1] * cr[1] + cr[2] * cr[2]) < QS_R(1e-5) && dt < QS_R(0.0)) {
        const qs_real a0 = fabs(src[0]), a1 = fabs(src[1]), a2 = fabs(src[2]);
        qs_real axis[3] = {QS_R(0.0), QS_R(0.0), QS_R(0.0)};
        if (a0 < a1) {
            axis[a0 < a2 ? 0 : 2] = QS_R(1.0);
        } else {
            axis[a1 < a2 ? 1 : 2] = QS_R(1.0);
        }
        qs_peer_cross(src, axis, cr);
        q4 = QS_R(0.0);
    } else {
        const qs_real s2 = src[0] * src[0] + src[1] * src[1] + src[2] * src[2];
        const qs_real d2 = dst[0] * dst[0] + dst[1] * dst[1] + dst[2] * dst[2];
        q4 = dt + QS_SQRT(s2 * d2);
    }
    q[0] = cr[0];
    q[1] = cr[1];
    q[2] = cr[2];
    q[3] = q4;
    n = qs_px4_norm4(q);
    for (i = 0; i < 4; i++) {
        q[i] = q[i] / n;
    }
}

/* z_axis: the body z axis in the reference frame (PX4's dcm_z), the last row of D(q). */
static void qs_px4_z_axis(const qs_real q[4], qs_real z[3]) {
    qs_real d[3][3];
    qs_peer_dcm(q, d);
    z[0] = d[2][0];
    z[1] = d[2][1];
    z[2] = d[2][2];
}

/* Px4Law::rate_setpoint: AttitudeControl::update's rate setpoint (rad/s, body) for q and qd. */
static void qs_px4_rate_setpoint(const qs_px4_params *p, const qs_real q[4], const qs_real qd[4], qs_real sp[3]) {
    qs_real e_z[3], e_z_d[3], qd_red[4], arc[4], conj[4], dyaw[4], scaled[4], qd_w[4], qe[4], gain[3];
    const qs_real w = p->yaw_weight;
    int i;
    qs_px4_z_axis(q, e_z);
    qs_px4_z_axis(qd, e_z_d);
    qs_px4_shortest_arc(e_z, e_z_d, arc);
    if (fabs(arc[0]) > QS_R(1.0) - QS_R(1e-5) || fabs(arc[1]) > QS_R(1.0) - QS_R(1e-5)) {
        /* Thrust axes opposite: full attitude control (PX4's corner case). */
        for (i = 0; i < 4; i++) {
            qd_red[i] = qd[i];
        }
    } else {
        qs_peer_product(arc, q, qd_red);
    }
    qs_peer_conjugate(qd_red, conj);
    qs_peer_product(conj, qd, dyaw);
    qs_peer_canonical(dyaw);
    dyaw[3] = qs_peer_clamp(dyaw[3], QS_R(-1.0), QS_R(1.0));
    dyaw[2] = qs_peer_clamp(dyaw[2], QS_R(-1.0), QS_R(1.0));
    scaled[0] = QS_R(0.0);
    scaled[1] = QS_R(0.0);
    scaled[2] = QS_SIN(w * QS_ASIN(dyaw[2]));
    scaled[3] = QS_COS(w * QS_ACOS(dyaw[3]));
    qs_peer_product(qd_red, scaled, qd_w);
    qs_peer_conjugate(q, conj);
    qs_peer_product(conj, qd_w, qe);
    qs_peer_canonical(qe);
    for (i = 0; i < 3; i++) {
        gain[i] = p->att_p[i];
    }
    if (w > QS_R(1e-4)) {
        gain[2] = gain[2] / w;
    }
    for (i = 0; i < 3; i++) {
        sp[i] = qs_peer_clamp((QS_R(2.0) * qe[i]) * gain[i], -p->rate_max[i], p->rate_max[i]);
    }
}

/* Px4Law::rate_control: RateControl::update and updateIntegral, the normalised
 * torque for rate, setpoint sp and angular acceleration w_dot, advancing the integrator by dt. */
static void qs_px4_rate_control(const qs_px4_params *p, qs_px4_memory *m, const qs_real rate[3], const qs_real sp[3],
    const qs_real w_dot[3], qs_real dt, qs_real u[3]) {
    int i;
    for (i = 0; i < 3; i++) {
        const qs_real e = sp[i] - rate[i];
        u[i] = p->rate_p[i] * e + m->rate_int[i] - p->rate_d[i] * w_dot[i];
    }
    for (i = 0; i < 3; i++) {
        const qs_real e = sp[i] - rate[i];
        const qs_real f = e / QS_R(6.981317007977318); /* 400 deg/s in rad/s, as 400f64.to_radians() */
        const qs_real i_factor = qs_max(QS_R(1.0) - f * f, QS_R(0.0));
        const qs_real next = m->rate_int[i] + i_factor * p->rate_i[i] * e * dt;
        if (qs_finite(next)) {
            m->rate_int[i] = qs_peer_clamp(next, -p->int_lim[i], p->int_lim[i]);
        }
    }
}

/* Every gain finite and in its range. */
static int qs_px4_params_ok(const qs_px4_params *p) {
    int i;
    if (!qs_all_finite(p->att_p, 3) || !qs_all_finite(p->rate_p, 3) || !qs_all_finite(p->rate_i, 3)
        || !qs_all_finite(p->rate_d, 3) || !qs_all_finite(p->int_lim, 3) || !qs_all_finite(p->rate_max, 3)
        || !qs_all_finite(p->torque_unit, 3) || !qs_finite(p->yaw_weight) || !qs_finite(p->gyro_cutoff_hz)
        || !qs_finite(p->dgyro_cutoff_hz)) {
        return 0;
    }
    for (i = 0; i < 3; i++) {
        if (!(p->att_p[i] > QS_R(0.0)) || !(p->rate_p[i] > QS_R(0.0)) || p->rate_i[i] < QS_R(0.0)
            || p->rate_d[i] < QS_R(0.0) || p->int_lim[i] < QS_R(0.0) || !(p->rate_max[i] > QS_R(0.0))
            || !(p->torque_unit[i] > QS_R(0.0))) {
            return 0;
        }
    }
    return p->yaw_weight >= QS_R(0.0) && p->yaw_weight <= QS_R(1.0) && p->gyro_cutoff_hz >= QS_R(0.0)
        && p->dgyro_cutoff_hz >= QS_R(0.0);
}

int qs_px4_reset(const qs_px4_params *params, qs_px4_memory *memory) {
    if (memory == 0) {
        return QS_ERR_NULL;
    }
    memset(memory, 0, sizeof *memory);
    if (params == 0) {
        return QS_ERR_NULL;
    }
    if (!qs_px4_params_ok(params)) {
        return QS_ERR_PARAMS;
    }
    /* Px4Law::new: the gyro filter starts at its first sample, the angular acceleration's at rest. */
    qs_peer_filter_init(&memory->gyro, params->gyro_cutoff_hz, 0);
    qs_peer_filter_init(&memory->dgyro, params->dgyro_cutoff_hz, 1);
    memory->ready = QS_MEMORY_READY;
    return QS_OK;
}

int qs_px4_torque(const qs_px4_params *params, qs_px4_memory *memory, qs_real dt, const qs_attitude_input *input,
    qs_real tau[3]) {
    qs_px4_memory next;
    qs_real qd[4], raw_dot[3], rate[3], w_dot[3], sp[3], u[3], period;
    int i;
    if (tau == 0) {
        return QS_ERR_NULL;
    }
    tau[0] = tau[1] = tau[2] = QS_R(0.0);
    if (params == 0 || memory == 0 || input == 0) {
        return QS_ERR_NULL;
    }
    if (!qs_px4_params_ok(params)) {
        return QS_ERR_PARAMS;
    }
    if (memory->ready != QS_MEMORY_READY) {
        return QS_ERR_MEMORY;
    }
    if ((memory->has_last && !qs_finite(dt)) || !qs_all_finite(input->q_b, 4) || !qs_all_finite(input->w, 3)
        || !qs_all_finite(input->q_d, 4)) {
        return QS_ERR_NONFINITE;
    }
    if (memory->has_last && !(dt > QS_R(0.0))) {
        return QS_ERR_DT;
    }
    if (input->has_rates) {
        return QS_ERR_NO_FEED_FORWARD;
    }
    if (!qs_unit(input->q_b) || !qs_unit(input->q_d)) {
        return QS_ERR_NOT_UNIT;
    }
    qs_peer_choose_sign(input->q_d, input->q_b, qd);
    /* Px4Law::torque, on a copy of the memory that is kept only if the step succeeds. */
    next = *memory;
    period = qs_peer_rate_of_change(next.has_last, next.last_w, dt, input->w, raw_dot);
    next.has_last = 1;
    for (i = 0; i < 3; i++) {
        next.last_w[i] = input->w[i];
    }
    qs_peer_filter_set_dt(&next.gyro, period);
    qs_peer_filter_set_dt(&next.dgyro, period);
    qs_peer_filter_apply(&next.gyro, input->w, rate);
    qs_peer_filter_apply(&next.dgyro, raw_dot, w_dot);
    qs_px4_rate_setpoint(params, input->q_b, qd, sp);
    qs_px4_rate_control(params, &next, rate, sp, w_dot, period, u);
    for (i = 0; i < 3; i++) {
        u[i] = u[i] * params->torque_unit[i];
    }
    if (!qs_all_finite(u, 3)) {
        return QS_ERR_RANGE;
    }
    *memory = next;
    for (i = 0; i < 3; i++) {
        tau[i] = u[i];
    }
    return QS_OK;
}

