/* Every refusal of the exported C (tests/export.rs builds this against
 * fresh exports of every law, linked into one program): each bad input returns its
 * QS_ERR_* code and zeroes the output; good input returns QS_OK. */
#include <stdio.h>
#include <string.h>

#include "quadstep_corrected.h"
#include "quadstep_indi.h"
#include "quadstep_lag_aware.h"
#include "quadstep_paper.h"
#include "quadstep_px4.h"
#include "quadstep_se3.h"

static int failures = 0;

static void check(int got, int want, const char *what) {
    if (got != want) {
        printf("FAIL %s: returned %d, expected %d\n", what, got, want);
        failures++;
    }
}

/* Whether n bytes are all zero. */
static int zeroed(const void *p, size_t n) {
    const unsigned char *b = (const unsigned char *)p;
    size_t i;
    for (i = 0; i < n; i++) {
        if (b[i] != 0) {
            return 0;
        }
    }
    return 1;
}

static void zero3(const qs_real *x, const char *what) {
    if (x[0] != QS_R(0.0) || x[1] != QS_R(0.0) || x[2] != QS_R(0.0)) {
        printf("FAIL %s: output not zeroed\n", what);
        failures++;
    }
}

int main(void) {
    const qs_corrected_params law = QS_CORRECTED_PARAMS_INIT;
    const qs_paper_params paper = QS_PAPER_PARAMS_INIT;
    const qs_position_params pos = QS_CORRECTED_POSITION_PARAMS_INIT;
    const qs_attitude_input good = {{0.1, 0, 0, 0.99498743710662}, {0.1, -0.2, 0.3}, {0, 0, 0, 1}, 0, {0, 0, 0}, {0, 0, 0}};
    const qs_real r[3] = {0, 0, 0}, v[3] = {0, 0, 0}, r_d[3] = {1, 0, 0};
    const qs_real zero = QS_R(0.0);
    /* Finite, but beyond any vehicle: its products overflow. */
    const qs_real big = (qs_real)(sizeof(qs_real) == sizeof(float) ? 3e38 : 1.7e308);
    qs_attitude_input in;
    qs_corrected_params bad_law;
    qs_position_params bad_pos;
    qs_position_output out;
    qs_real tau[3], nan_r[3];

    check(qs_corrected_torque(&law, &good, tau), QS_OK, "good input");
    if (tau[0] == QS_R(0.0) && tau[1] == QS_R(0.0) && tau[2] == QS_R(0.0)) {
        printf("FAIL good input: zero torque for an attitude error\n");
        failures++;
    }
    check(qs_corrected_torque(0, &good, tau), QS_ERR_NULL, "NULL params");
    zero3(tau, "NULL params");
    check(qs_corrected_torque(&law, 0, tau), QS_ERR_NULL, "NULL input");
    check(qs_corrected_torque(&law, &good, 0), QS_ERR_NULL, "NULL tau");

    bad_law = law;
    bad_law.k5 = -1.0;
    check(qs_corrected_torque(&bad_law, &good, tau), QS_ERR_PARAMS, "k5 < 0");
    zero3(tau, "k5 < 0");
    bad_law = law;
    bad_law.j[2] = zero / zero;
    check(qs_corrected_torque(&bad_law, &good, tau), QS_ERR_PARAMS, "J NaN");

    bad_law = law;
    bad_law.j[0] = -bad_law.j[0];
    check(qs_corrected_torque(&bad_law, &good, tau), QS_ERR_PARAMS, "J not positive definite (Jxx < 0)");
    bad_law = law;
    bad_law.j[3] = bad_law.j[0];
    check(qs_corrected_torque(&bad_law, &good, tau), QS_ERR_PARAMS, "J not positive definite (Jxy = Jxx)");

    in = good;
    in.w[0] = in.w[1] = in.w[2] = big;
    check(qs_corrected_torque(&law, &in, tau), QS_ERR_RANGE, "w beyond any vehicle (the torque overflows)");
    zero3(tau, "w beyond any vehicle");

    in = good;
    in.w[1] = zero / zero;
    check(qs_corrected_torque(&law, &in, tau), QS_ERR_NONFINITE, "w NaN");
    zero3(tau, "w NaN");
    in = good;
    in.q_d[0] = QS_R(1.0) / zero;
    check(qs_corrected_torque(&law, &in, tau), QS_ERR_NONFINITE, "q_d infinite");
    in = good;
    in.has_rates = 1;
    in.w_d_dot[2] = zero / zero;
    check(qs_corrected_torque(&law, &in, tau), QS_ERR_NONFINITE, "w_d_dot NaN with rates");
    in.has_rates = 0;
    check(qs_corrected_torque(&law, &in, tau), QS_OK, "w_d_dot NaN without rates is not read");
    in = good;
    in.q_b[3] = QS_R(0.9);
    check(qs_corrected_torque(&law, &in, tau), QS_ERR_NOT_UNIT, "q_b not unit");
    zero3(tau, "q_b not unit");

    in = good;
    in.has_rates = 1;
    check(qs_paper_torque(&paper, &in, tau), QS_ERR_NO_FEED_FORWARD, "rates for the paper law");
    zero3(tau, "rates for the paper law");
    check(qs_paper_torque(&paper, &good, tau), QS_OK, "the paper law");

    check(qs_corrected_position_command(&pos, r, v, r_d, &out), QS_OK, "good position input");
    if (!(out.f > QS_R(0.0))) {
        printf("FAIL good position input: no thrust\n");
        failures++;
    }
    check(qs_corrected_position_command(0, r, v, r_d, &out), QS_ERR_NULL, "NULL position params");
    zero3(&out.f, "NULL position params (f, n)");
    check(qs_corrected_position_command(&pos, r, v, r_d, 0), QS_ERR_NULL, "NULL position output");
    bad_pos = pos;
    bad_pos.f_min = pos.f_max;
    check(qs_corrected_position_command(&bad_pos, r, v, r_d, &out), QS_ERR_PARAMS, "f_min = f_max");
    bad_pos = pos;
    bad_pos.mass = zero;
    check(qs_corrected_position_command(&bad_pos, r, v, r_d, &out), QS_ERR_PARAMS, "mass 0");
    bad_pos = pos;
    bad_pos.k3 = -pos.k3;
    check(qs_corrected_position_command(&bad_pos, r, v, r_d, &out), QS_ERR_PARAMS, "k3 < 0");
    bad_pos = pos;
    bad_pos.sin_phi_max = QS_R(2.0);
    bad_pos.cos_phi_max = QS_R(2.0);
    check(qs_corrected_position_command(&bad_pos, r, v, r_d, &out), QS_ERR_PARAMS, "sin_phi_max = 2");
    bad_pos = pos;
    bad_pos.sin_phi_max = QS_R(1.0) / zero;
    check(qs_corrected_position_command(&bad_pos, r, v, r_d, &out), QS_ERR_PARAMS, "sin_phi_max infinite");
    bad_pos = pos;
    bad_pos.q_psi[2] = QS_R(5.0);
    check(qs_corrected_position_command(&bad_pos, r, v, r_d, &out), QS_ERR_PARAMS, "q_psi not unit");
    {
        const qs_real far[3] = {big, zero, zero}, far_d[3] = {-big, zero, zero};
        check(qs_corrected_position_command(&pos, far, v, far_d, &out), QS_ERR_RANGE, "r - r_d beyond any vehicle");
    }
    nan_r[0] = zero / zero;
    nan_r[1] = nan_r[2] = zero;
    check(qs_corrected_position_command(&pos, nan_r, v, r_d, &out), QS_ERR_NONFINITE, "r NaN");
    if (out.f != QS_R(0.0) || out.q_d[3] != QS_R(0.0) || out.thrust_limited || out.tilt_limited) {
        printf("FAIL r NaN: output not zeroed\n");
        failures++;
    }

    /* The allocator. */
    {
        const qs_real hover_tau[3] = {0, 0, 0}, big_tau[3] = {0, 0, 1e12};
        qs_real nan_tau[3];
        qs_allocation a;
        check(qs_corrected_allocate(QS_R(11.772), hover_tau, &a), QS_OK, "allocate hover");
        if (!(a.speeds[0] > QS_R(0.0)) || a.gave_way != 0) {
            printf("FAIL allocate hover: speeds %g, gave way %d\n", (double)a.speeds[0], a.gave_way);
            failures++;
        }
        check(qs_corrected_allocate(QS_R(11.772), 0, &a), QS_ERR_NULL, "allocate NULL tau");
        if (!zeroed(&a, sizeof a)) {
            printf("FAIL allocate NULL tau: output not zeroed\n");
            failures++;
        }
        check(qs_corrected_allocate(QS_R(11.772), hover_tau, 0), QS_ERR_NULL, "allocate NULL out");
        check(qs_corrected_allocate(QS_R(-1.0), hover_tau, &a), QS_ERR_RANGE, "allocate f < 0");
        check(qs_corrected_allocate(QS_R(11.772), big_tau, &a), QS_ERR_RANGE, "allocate yaw beyond 1e6 x full scale");
        nan_tau[0] = zero / zero;
        nan_tau[1] = nan_tau[2] = zero;
        check(qs_corrected_allocate(QS_R(11.772), nan_tau, &a), QS_ERR_NONFINITE, "allocate tau NaN");
        if (!zeroed(&a, sizeof a)) {
            printf("FAIL allocate tau NaN: output not zeroed\n");
            failures++;
        }
        check(qs_corrected_allocate(QS_R(1.0) / zero, hover_tau, &a), QS_ERR_NONFINITE, "allocate f infinite");
    }

    /* One control step is the three stages in turn, to the bit, and refuses what they refuse. */
    {
        qs_state st;
        qs_corrected_output o, o_nan;
        qs_position_output po;
        qs_real t[3];
        qs_allocation a;
        int k;
        memcpy(st.q_b, good.q_b, sizeof st.q_b);
        memcpy(st.w, good.w, sizeof st.w);
        for (k = 0; k < 3; k++) {
            st.r[k] = QS_R(0.3) * (qs_real)k;
            st.v[k] = QS_R(-0.2) * (qs_real)k;
        }
        /* Zeroed first, so that padding (if any) compares equal. */
        memset(&po, 0, sizeof po);
        memset(&a, 0, sizeof a);
        check(qs_corrected_control(&law, &pos, &st, r_d, &o), QS_OK, "control step");
        check(qs_corrected_position_command(&pos, st.r, st.v, r_d, &po), QS_OK, "stage 1");
        in = good;
        memcpy(in.q_d, po.q_d, sizeof in.q_d);
        check(qs_corrected_torque(&law, &in, t), QS_OK, "stage 2");
        check(qs_corrected_allocate(po.f, t, &a), QS_OK, "stage 3");
        if (memcmp(&o.position, &po, sizeof po) != 0 || memcmp(o.tau, t, sizeof t) != 0
            || memcmp(&o.allocation, &a, sizeof a) != 0) {
            printf("FAIL control step: not the three stages' results\n");
            failures++;
        }
        if (!(o.allocation.speeds[0] + o.allocation.speeds[1] + o.allocation.speeds[2] + o.allocation.speeds[3]
                > QS_R(0.0))) {
            printf("FAIL control step: no rotor turns\n");
            failures++;
        }
        check(qs_corrected_control(&law, &pos, 0, r_d, &o_nan), QS_ERR_NULL, "control NULL state");
        check(qs_corrected_control(&bad_law, &pos, &st, r_d, &o_nan), QS_ERR_PARAMS, "control bad law params");
        st.w[0] = zero / zero;
        check(qs_corrected_control(&law, &pos, &st, r_d, &o_nan), QS_ERR_NONFINITE, "control w NaN");
        if (!zeroed(&o_nan, sizeof o_nan)) {
            printf("FAIL control w NaN: output not zeroed\n");
            failures++;
        }
    }

    /* The lag-aware law: its torque rate, the rate allocator, one control step. */
    {
        const qs_lag_aware_params lag = QS_LAG_AWARE_PARAMS_INIT;
        qs_lag_aware_params bad_lag = lag;
        const qs_real hover_om[4] = {495.6, 495.6, 495.6, 495.6};
        qs_real om[4], nu[3], td[3], rate[4];
        qs_rate_allocation ra;
        qs_state st;
        qs_lag_aware_output o;
        int k;
        check(qs_lag_aware_torque_rate(&lag, &good, hover_om, nu, td), QS_OK, "lag-aware torque rate");
        if (nu[0] == QS_R(0.0) && nu[1] == QS_R(0.0) && nu[2] == QS_R(0.0)) {
            printf("FAIL lag-aware: zero torque rate for an attitude error\n");
            failures++;
        }
        check(qs_lag_aware_torque_rate(&lag, &good, 0, nu, td), QS_ERR_NULL, "lag-aware NULL rotor speeds");
        zero3(nu, "lag-aware NULL rotor speeds");
        bad_lag.k7 = zero;
        check(qs_lag_aware_torque_rate(&bad_lag, &good, hover_om, nu, td), QS_ERR_PARAMS, "lag-aware k7 = 0");
        bad_lag = lag;
        bad_lag.tau_m = -lag.tau_m;
        check(qs_lag_aware_torque_rate(&bad_lag, &good, hover_om, nu, td), QS_ERR_PARAMS, "lag-aware tau_m < 0");
        memcpy(om, hover_om, sizeof om);
        om[2] = zero / zero;
        check(qs_lag_aware_torque_rate(&lag, &good, om, nu, td), QS_ERR_NONFINITE, "lag-aware rotor speed NaN");
        zero3(td, "lag-aware rotor speed NaN");
        /* Rotors turn one way: a negative measured speed is refused, not squared into a torque. */
        om[2] = -QS_R(1.0);
        /* The outputs hold a step's answer before the refusal, which must zero them. */
        check(qs_lag_aware_torque_rate(&lag, &good, hover_om, nu, td), QS_OK, "lag-aware torque rate again");
        check(qs_lag_aware_torque_rate(&lag, &good, om, nu, td), QS_ERR_SPEED, "lag-aware rotor speed < 0");
        zero3(nu, "lag-aware rotor speed < 0");
        zero3(td, "lag-aware rotor speed < 0");
        om[2] = -zero;
        check(qs_lag_aware_torque_rate(&lag, &good, om, nu, td), QS_OK, "lag-aware rotor speed -0");
        in = good;
        in.has_rates = 1;
        check(qs_lag_aware_torque_rate(&lag, &in, hover_om, nu, td), QS_ERR_NO_FEED_FORWARD, "lag-aware rates");
        for (k = 0; k < 4; k++) {
            rate[k] = QS_R(0.5) * (qs_real)k;
        }
        check(qs_lag_aware_allocate_rate(rate, hover_om, QS_R(0.02), &ra), QS_OK, "rate allocation");
        check(qs_lag_aware_allocate_rate(rate, hover_om, zero, &ra), QS_ERR_PARAMS, "rate allocation tau_eff = 0");
        if (!zeroed(&ra, sizeof ra)) {
            printf("FAIL rate allocation tau_eff = 0: output not zeroed\n");
            failures++;
        }
        rate[1] = QS_R(1.0) / zero;
        check(qs_lag_aware_allocate_rate(rate, hover_om, QS_R(0.02), &ra), QS_ERR_NONFINITE, "rate allocation inf");
        check(qs_lag_aware_allocate_rate(rate, hover_om, QS_R(0.02), 0), QS_ERR_NULL, "rate allocation NULL");
        rate[1] = QS_R(0.5);
        memcpy(om, hover_om, sizeof om);
        om[0] = -QS_R(0.5);
        check(qs_lag_aware_allocate_rate(rate, hover_om, QS_R(0.02), &ra), QS_OK, "rate allocation again");
        check(qs_lag_aware_allocate_rate(rate, om, QS_R(0.02), &ra), QS_ERR_SPEED, "rate allocation speed < 0");
        if (!zeroed(&ra, sizeof ra)) {
            printf("FAIL rate allocation speed < 0: output not zeroed\n");
            failures++;
        }
        /* A non-finite input is named before a negative speed, as the Rust export does. */
        rate[2] = zero / zero;
        check(qs_lag_aware_allocate_rate(rate, om, QS_R(0.02), &ra), QS_ERR_NONFINITE, "rate allocation NaN and speed < 0");
        rate[2] = QS_R(1.0);
        memcpy(st.q_b, good.q_b, sizeof st.q_b);
        memcpy(st.w, good.w, sizeof st.w);
        memcpy(st.rotor_speeds, hover_om, sizeof st.rotor_speeds);
        for (k = 0; k < 3; k++) {
            st.r[k] = st.v[k] = zero;
        }
        check(qs_lag_aware_control(&lag, &pos, &st, r_d, &o), QS_OK, "lag-aware control step");
        if (!(o.allocation.targets[0] + o.allocation.targets[1] + o.allocation.targets[2] + o.allocation.targets[3]
                > QS_R(0.0))) {
            printf("FAIL lag-aware control step: no rotor turns\n");
            failures++;
        }
        st.rotor_speeds[1] = zero / zero;
        check(qs_lag_aware_control(&lag, &pos, &st, r_d, &o), QS_ERR_NONFINITE, "lag-aware control NaN rotor speed");
        if (!zeroed(&o, sizeof o)) {
            printf("FAIL lag-aware control NaN rotor speed: output not zeroed\n");
            failures++;
        }
        st.rotor_speeds[1] = hover_om[1];
        check(qs_lag_aware_control(&lag, &pos, &st, r_d, &o), QS_OK, "lag-aware control step again");
        st.rotor_speeds[1] = -QS_R(10.0);
        check(qs_lag_aware_control(&lag, &pos, &st, r_d, &o), QS_ERR_SPEED, "lag-aware control rotor speed < 0");
        if (!zeroed(&o, sizeof o)) {
            printf("FAIL lag-aware control rotor speed < 0: output not zeroed\n");
            failures++;
        }
    }

    /* The SE(3) law: stateless, with feed-forward. */
    {
        const qs_se3_params se3 = QS_SE3_PARAMS_INIT;
        qs_se3_params bad_se3 = se3;
        qs_se3_output o;
        qs_state st;
        int k;
        check(qs_se3_torque(&se3, &good, tau), QS_OK, "se3 torque");
        if (!(tau[0] < QS_R(0.0))) {
            printf("FAIL se3: a positive roll error (q_b = 0.1 about x) must give a negative roll torque, got %g\n",
                (double)tau[0]);
            failures++;
        }
        bad_se3.k_w = zero;
        check(qs_se3_torque(&bad_se3, &good, tau), QS_ERR_PARAMS, "se3 k_w = 0");
        zero3(tau, "se3 k_w = 0");
        in = good;
        in.q_b[3] = QS_R(0.9);
        check(qs_se3_torque(&se3, &in, tau), QS_ERR_NOT_UNIT, "se3 q_b not unit");
        in = good;
        in.has_rates = 1;
        in.w_d[0] = zero / zero;
        check(qs_se3_torque(&se3, &in, tau), QS_ERR_NONFINITE, "se3 w_d NaN with rates");
        in.w_d[0] = QS_R(0.5);
        check(qs_se3_torque(&se3, &in, tau), QS_OK, "se3 with rates");
        check(qs_se3_torque(&se3, &good, 0), QS_ERR_NULL, "se3 NULL tau");
        memcpy(st.q_b, good.q_b, sizeof st.q_b);
        memcpy(st.w, good.w, sizeof st.w);
        for (k = 0; k < 3; k++) {
            st.r[k] = st.v[k] = zero;
        }
        for (k = 0; k < 4; k++) {
            st.rotor_speeds[k] = zero;
        }
        check(qs_se3_control(&se3, &pos, &st, r_d, &o), QS_OK, "se3 control step");
        check(qs_se3_control(&bad_se3, &pos, &st, r_d, &o), QS_ERR_PARAMS, "se3 control bad params");
        if (!zeroed(&o, sizeof o)) {
            printf("FAIL se3 control bad params: output not zeroed\n");
            failures++;
        }
    }

    /* PX4 and INDI keep memory: a refused step leaves it as it was, and the
     * control step is the three stages in turn to the bit, memory included. */
    {
        const qs_px4_params px4 = QS_PX4_PARAMS_INIT;
        const qs_indi_params indi = QS_INDI_PARAMS_INIT;
        const qs_real hover_om[4] = {495.6, 495.6, 495.6, 495.6};
        qs_px4_params bad_px4 = px4;
        qs_indi_params bad_indi = indi;
        qs_px4_memory m, m_before, m2;
        qs_indi_memory mi, mi_before, mi2;
        qs_px4_output o;
        qs_indi_output oi;
        qs_position_output po;
        qs_allocation a;
        qs_state st;
        qs_real t[3], om[4];
        int k;
        check(qs_px4_reset(&px4, &m), QS_OK, "px4 reset");
        check(qs_px4_reset(0, &m2), QS_ERR_NULL, "px4 reset NULL params");
        bad_px4.yaw_weight = QS_R(2.0);
        check(qs_px4_reset(&bad_px4, &m2), QS_ERR_PARAMS, "px4 reset yaw weight 2");
        check(qs_px4_torque(&bad_px4, &m, QS_R(0.001), &good, tau), QS_ERR_PARAMS, "px4 yaw weight 2");
        bad_px4 = px4;
        bad_px4.torque_unit[1] = zero;
        check(qs_px4_torque(&bad_px4, &m, QS_R(0.001), &good, tau), QS_ERR_PARAMS, "px4 torque unit 0");
        check(qs_px4_torque(&px4, &m, zero, &good, tau), QS_OK, "px4 first step (dt not read)");
        check(qs_px4_torque(&px4, &m, QS_R(0.001), &good, tau), QS_OK, "px4 second step");
        if (!(tau[0] < QS_R(0.0))) {
            printf("FAIL px4: a positive roll error and rate must give a negative roll torque, got %g\n", (double)tau[0]);
            failures++;
        }
        m_before = m;
        in = good;
        in.has_rates = 1;
        check(qs_px4_torque(&px4, &m, QS_R(0.001), &in, tau), QS_ERR_NO_FEED_FORWARD, "px4 rates");
        zero3(tau, "px4 rates");
        check(qs_px4_torque(&px4, &m, zero, &good, tau), QS_ERR_DT, "px4 dt = 0 after the first step");
        check(qs_px4_torque(&px4, &m, -QS_R(0.001), &good, tau), QS_ERR_DT, "px4 dt < 0");
        m2 = m;
        m2.ready = 1;
        check(qs_px4_torque(&px4, &m2, QS_R(0.001), &good, tau), QS_ERR_MEMORY, "px4 memory with a stray ready field");
        check(qs_px4_torque(&px4, &m, zero / zero, &good, tau), QS_ERR_NONFINITE, "px4 dt NaN");
        in = good;
        in.w[2] = QS_R(1.0) / zero;
        check(qs_px4_torque(&px4, &m, QS_R(0.001), &in, tau), QS_ERR_NONFINITE, "px4 w infinite");
        check(qs_px4_torque(&px4, 0, QS_R(0.001), &good, tau), QS_ERR_NULL, "px4 NULL memory");
        if (memcmp(&m, &m_before, sizeof m) != 0) {
            printf("FAIL px4: a refused step changed the memory\n");
            failures++;
        }

        memset(&mi2, 0, sizeof mi2);
        check(qs_indi_torque(&indi, &mi2, QS_R(0.001), &good, hover_om, tau), QS_ERR_MEMORY, "indi memory not reset");
        memset(&m2, 0, sizeof m2);
        check(qs_px4_torque(&px4, &m2, QS_R(0.001), &good, tau), QS_ERR_MEMORY, "px4 memory not reset");
        check(qs_indi_reset(&indi, &mi), QS_OK, "indi reset");
        bad_indi.cutoff_hz = -QS_R(1.0);
        check(qs_indi_reset(&bad_indi, &mi2), QS_ERR_PARAMS, "indi reset cutoff < 0");
        if (!zeroed(&mi2, sizeof mi2)) {
            printf("FAIL indi reset cutoff < 0: memory not zeroed\n");
            failures++;
        }
        check(qs_indi_torque(&indi, &mi, zero, &good, hover_om, tau), QS_OK, "indi first step");
        check(qs_indi_torque(&indi, &mi, QS_R(0.001), &good, hover_om, tau), QS_OK, "indi second step");
        mi_before = mi;
        memcpy(om, hover_om, sizeof om);
        om[3] = zero / zero;
        check(qs_indi_torque(&indi, &mi, QS_R(0.001), &good, om, tau), QS_ERR_NONFINITE, "indi rotor speed NaN");
        zero3(tau, "indi rotor speed NaN");
        om[3] = -QS_R(1.0);
        tau[0] = tau[1] = tau[2] = QS_R(1.0); /* as a step's answer would leave it */
        check(qs_indi_torque(&indi, &mi, QS_R(0.001), &good, om, tau), QS_ERR_SPEED, "indi rotor speed < 0");
        zero3(tau, "indi rotor speed < 0");
        check(qs_indi_torque(&indi, &mi, QS_R(0.001), &good, 0, tau), QS_ERR_NULL, "indi NULL rotor speeds");
        in = good;
        in.q_d[3] = QS_R(0.5);
        check(qs_indi_torque(&indi, &mi, QS_R(0.001), &in, hover_om, tau), QS_ERR_NOT_UNIT, "indi q_d not unit");
        if (memcmp(&mi, &mi_before, sizeof mi) != 0) {
            printf("FAIL indi: a refused step changed the memory\n");
            failures++;
        }

        memcpy(st.q_b, good.q_b, sizeof st.q_b);
        memcpy(st.w, good.w, sizeof st.w);
        memcpy(st.rotor_speeds, hover_om, sizeof st.rotor_speeds);
        for (k = 0; k < 3; k++) {
            st.r[k] = QS_R(0.3) * (qs_real)k;
            st.v[k] = QS_R(-0.2) * (qs_real)k;
        }
        memset(&po, 0, sizeof po);
        memset(&a, 0, sizeof a);
        /* The same two steps through the stages (m2) and through the control step (m). */
        check(qs_px4_reset(&px4, &m), QS_OK, "px4 reset for control");
        check(qs_px4_reset(&px4, &m2), QS_OK, "px4 reset for stages");
        for (k = 0; k < 2; k++) {
            const qs_real tk = QS_R(0.001);
            check(qs_px4_control(&px4, &m, &pos, &st, tk, r_d, &o), QS_OK, "px4 control step");
            check(qs_corrected_position_command(&pos, st.r, st.v, r_d, &po), QS_OK, "px4 stage 1");
            in = good;
            memcpy(in.q_d, po.q_d, sizeof in.q_d);
            check(qs_px4_torque(&px4, &m2, tk, &in, t), QS_OK, "px4 stage 2");
            check(qs_px4_allocate(po.f, t, &a), QS_OK, "px4 stage 3");
            if (memcmp(&o.position, &po, sizeof po) != 0 || memcmp(o.tau, t, sizeof t) != 0
                || memcmp(&o.allocation, &a, sizeof a) != 0 || memcmp(&m, &m2, sizeof m) != 0) {
                printf("FAIL px4 control step %d: not the three stages' results\n", k);
                failures++;
            }
        }
        check(qs_indi_reset(&indi, &mi), QS_OK, "indi reset for control");
        check(qs_indi_reset(&indi, &mi2), QS_OK, "indi reset for stages");
        for (k = 0; k < 2; k++) {
            const qs_real tk = QS_R(0.001);
            check(qs_indi_control(&indi, &mi, &pos, &st, tk, r_d, &oi), QS_OK, "indi control step");
            check(qs_corrected_position_command(&pos, st.r, st.v, r_d, &po), QS_OK, "indi stage 1");
            in = good;
            memcpy(in.q_d, po.q_d, sizeof in.q_d);
            check(qs_indi_torque(&indi, &mi2, tk, &in, st.rotor_speeds, t), QS_OK, "indi stage 2");
            check(qs_indi_allocate(po.f, t, &a), QS_OK, "indi stage 3");
            if (memcmp(&oi.position, &po, sizeof po) != 0 || memcmp(oi.tau, t, sizeof t) != 0
                || memcmp(&oi.allocation, &a, sizeof a) != 0 || memcmp(&mi, &mi2, sizeof mi) != 0) {
                printf("FAIL indi control step %d: not the three stages' results\n", k);
                failures++;
            }
        }
        /* A rate the law takes but whose torque the allocator refuses (beyond 1e6 x full scale). */
        st.w[0] = QS_R(1e9);
        mi2 = mi;
        check(qs_indi_control(&indi, &mi, &pos, &st, QS_R(0.001), r_d, &oi), QS_ERR_RANGE, "indi control torque beyond range");
        if (memcmp(&mi, &mi2, sizeof mi) != 0) {
            printf("FAIL indi control refused by the allocator: memory changed\n");
            failures++;
        }
        m2 = m;
        check(qs_px4_control(&px4, &m, &pos, &st, QS_R(0.001), r_d, &o), QS_ERR_RANGE, "px4 control torque beyond range");
        if (memcmp(&m, &m2, sizeof m) != 0) {
            printf("FAIL px4 control refused by the allocator: memory changed\n");
            failures++;
        }
        st.w[0] = zero / zero;
        check(qs_indi_control(&indi, &mi, &pos, &st, QS_R(0.001), r_d, &oi), QS_ERR_NONFINITE, "indi control w NaN");
        if (!zeroed(&oi, sizeof oi) || memcmp(&mi, &mi2, sizeof mi) != 0) {
            printf("FAIL indi control w NaN: output not zeroed or memory changed\n");
            failures++;
        }
    }

    if (failures == 0) {
        printf("all checks passed\n");
    }
    return failures != 0;
}
