/* ======== Incremental nonlinear dynamic inversion: a port of src/control/laws/indi.rs ======== */

static int qs_indi_params_ok(const qs_indi_params *p) {
    return qs_finite(p->k_att) && qs_finite(p->k_rate) && p->k_att > QS_R(0.0) && p->k_rate > QS_R(0.0)
        && qs_inertia(p->j) && qs_finite(p->cutoff_hz) && p->cutoff_hz >= QS_R(0.0);
}

int qs_indi_reset(const qs_indi_params *params, qs_indi_memory *memory) {
    if (memory == 0) {
        return QS_ERR_NULL;
    }
    memset(memory, 0, sizeof *memory);
    if (params == 0) {
        return QS_ERR_NULL;
    }
    if (!qs_indi_params_ok(params)) {
        return QS_ERR_PARAMS;
    }
    /* IndiLaw::new: the angular acceleration's filter starts at rest, the torque's at its first sample. */
    qs_peer_filter_init(&memory->w_dot_filter, params->cutoff_hz, 1);
    qs_peer_filter_init(&memory->tau_filter, params->cutoff_hz, 0);
    memory->ready = QS_MEMORY_READY;
    return QS_OK;
}

int qs_indi_torque(const qs_indi_params *params, qs_indi_memory *memory, qs_real dt, const qs_attitude_input *input,
    const qs_real rotor_speeds[4], qs_real tau[3]) {
    qs_indi_memory next;
    qs_real qd[4], conj[4], q_e[4], raw_dot[3], om2[4], produced[4], tau_r[3], jm[3][3], out[3], period;
    int i, first;
    if (tau == 0) {
        return QS_ERR_NULL;
    }
    tau[0] = tau[1] = tau[2] = QS_R(0.0);
    if (params == 0 || memory == 0 || input == 0 || rotor_speeds == 0) {
        return QS_ERR_NULL;
    }
    if (!qs_indi_params_ok(params)) {
        return QS_ERR_PARAMS;
    }
    if (memory->ready != QS_MEMORY_READY) {
        return QS_ERR_MEMORY;
    }
    if ((memory->has_last && !qs_finite(dt)) || !qs_all_finite(input->q_b, 4) || !qs_all_finite(input->w, 3)
        || !qs_all_finite(input->q_d, 4) || !qs_all_finite(rotor_speeds, 4)) {
        return QS_ERR_NONFINITE;
    }
    for (i = 0; i < 4; i++) {
        if (rotor_speeds[i] < QS_R(0.0)) {
            return QS_ERR_SPEED;
        }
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
    qs_peer_inertia_matrix(params->j, jm);
    /* IndiLaw::torque, on a copy of the memory that is kept only if the step succeeds. */
    next = *memory;
    period = qs_peer_rate_of_change(next.has_last, next.last_w, dt, input->w, raw_dot);
    first = !next.has_last;
    next.has_last = 1;
    for (i = 0; i < 3; i++) {
        next.last_w[i] = input->w[i];
    }
    /* The torque of the measured rotor speeds through the nominal mixer (the allocator's table). */
    for (i = 0; i < 4; i++) {
        om2[i] = rotor_speeds[i] * rotor_speeds[i];
    }
    qs_alloc_mul(qs_alloc_mixer, om2, produced);
    for (i = 0; i < 3; i++) {
        tau_r[i] = produced[i + 1];
    }
    qs_peer_filter_set_dt(&next.w_dot_filter, period);
    qs_peer_filter_set_dt(&next.tau_filter, period);
    /* The virtual control nu = k_att eq - k_rate w, eq = 2 Im(canonical(q_b^-1 q_d)). */
    qs_peer_conjugate(input->q_b, conj);
    qs_peer_product(conj, qd, q_e);
    qs_peer_canonical(q_e);
    for (i = 0; i < 3; i++) {
        next.nu[i] = params->k_att * (QS_R(2.0) * q_e[i]) - params->k_rate * input->w[i];
    }
    if (first) {
        /* No measured angular acceleration yet: invert the model once, J nu + w x Jw. */
        qs_real jnu[3], c[3];
        qs_peer_mul3(jm, next.nu, jnu);
        qs_peer_gyroscopic(jm, input->w, c);
        for (i = 0; i < 3; i++) {
            out[i] = jnu[i] + c[i];
        }
    } else {
        /* tau_f + J (nu - w_dot_f), both measurements through the same filter. */
        qs_real w_dot_f[3], tau_f[3], diff[3], jd[3];
        qs_peer_filter_apply(&next.w_dot_filter, raw_dot, w_dot_f);
        qs_peer_filter_apply(&next.tau_filter, tau_r, tau_f);
        for (i = 0; i < 3; i++) {
            diff[i] = next.nu[i] - w_dot_f[i];
        }
        qs_peer_mul3(jm, diff, jd);
        for (i = 0; i < 3; i++) {
            out[i] = tau_f[i] + jd[i];
        }
    }
    if (!qs_all_finite(out, 3)) {
        return QS_ERR_RANGE;
    }
    *memory = next;
    for (i = 0; i < 3; i++) {
        tau[i] = out[i];
    }
    return QS_OK;
}

