/* Software in the loop: an exported controller (quadstep export --lang c),
 * compiled into this program, answers one control step per line on stdin
 * (tests/export.rs flies quadstep's plant with it). QS_LAW names the law's
 * prefix (qs_corrected), QS_LAW_HEADER its header, QS_PARAMS_INIT and
 * QS_POSITION_PARAMS_INIT its two parameter initialisers.
 *
 * `sil attitude`: prints the export's own law parameters (k5 k6 j[6]), reads
 * the ones to fly with (8 numbers), then per step reads has_rates q_b[4]
 * w[3] q_d[4] w_d[3] w_d_dot[3] (18 numbers) and answers: status tau[3].
 *
 * `sil position`: prints the export's own position parameters (k1 k2 k3 k4
 * f_min f_max sin_phi_max cos_phi_max q_psi[4] mass g, 14 numbers), reads the
 * ones to fly with (14), then per step reads r[3] v[3] r_d[3] and answers:
 * status f n[3] q_d[4] thrust_limited tilt_limited.
 *
 * `sil allocate`: prints the rotor count (4) and reads nothing more, then
 * per step reads f tau[3] and answers: status speeds[4] wrench[4] gave_way
 * rotors_at_min rotors_at_max fell_back.
 *
 * With QS_LAG_AWARE (the lag-aware law's export) `sil attitude` speaks the
 * torque-rate law (see attitude below), and `sil allocate-rate` the rate
 * allocator; with QS_STATEFUL (PX4, INDI: QS_INDI too) a law with memory
 * that flies its own parameters; QS_GAIN_A and QS_GAIN_B name the two gains
 * of a law whose fields are not k5, k6 (SE(3): k_r, k_w). */
#include <stdio.h>
#include <string.h>

#include QS_LAW_HEADER

#define CAT2(a, b) a##b
#define CAT(a, b) CAT2(a, b)

static double rd(int *ok) {
    double x = 0.0;
    if (scanf("%lf", &x) != 1) {
        *ok = 0;
    }
    return x;
}

static void put(const qs_real *x, int n) {
    int i;
    for (i = 0; i < n; i++) {
        printf(" %.17g", (double)x[i]);
    }
}

static void get(qs_real *x, int n, int *ok) {
    int i;
    for (i = 0; i < n; i++) {
        x[i] = (qs_real)rd(ok);
    }
}

#ifdef QS_LAG_AWARE
/* The lag-aware law: parameters k5 k6 k7 gamma tau_m dt j[6]; per step the
 * attitude input and rotor_speeds[4]; the answer status nu[3] tau_des[3]. */
static int attitude(void) {
    CAT(QS_LAW, _params) init = QS_PARAMS_INIT;
    CAT(QS_LAW, _params) p;
    int ok = 1;
    printf("%.17g %.17g %.17g %.17g %.17g %.17g", (double)init.k5, (double)init.k6, (double)init.k7,
        (double)init.gamma, (double)init.tau_m, (double)init.dt);
    put(init.j, 6);
    printf("\n");
    fflush(stdout);
    p.k5 = (qs_real)rd(&ok);
    p.k6 = (qs_real)rd(&ok);
    p.k7 = (qs_real)rd(&ok);
    p.gamma = (qs_real)rd(&ok);
    p.tau_m = (qs_real)rd(&ok);
    p.dt = (qs_real)rd(&ok);
    get(p.j, 6, &ok);
    if (!ok) {
        return 2;
    }
    for (;;) {
        qs_attitude_input in;
        qs_real om[4], nu[3], tau_des[3];
        int status;
        in.has_rates = (int)rd(&ok);
        if (!ok) {
            return 0;
        }
        get(in.q_b, 4, &ok);
        get(in.w, 3, &ok);
        get(in.q_d, 4, &ok);
        get(in.w_d, 3, &ok);
        get(in.w_d_dot, 3, &ok);
        get(om, 4, &ok);
        if (!ok) {
            return 2;
        }
        status = CAT(QS_LAW, _torque_rate)(&p, &in, om, nu, tau_des);
        printf("%d", status);
        put(nu, 3);
        put(tau_des, 3);
        printf("\n");
        fflush(stdout);
    }
}

/* `sil allocate-rate`: per step rate[4] rotor_speeds[4] tau_eff; the answer
 * status targets[4] rate[4] saturated. */
static int allocate_rate(void) {
    int ok = 1;
    printf("4\n");
    fflush(stdout);
    for (;;) {
        qs_real rate[4], om[4], tau_eff;
        qs_rate_allocation a;
        int status;
        rate[0] = (qs_real)rd(&ok);
        if (!ok) {
            return 0;
        }
        get(rate + 1, 3, &ok);
        get(om, 4, &ok);
        tau_eff = (qs_real)rd(&ok);
        if (!ok) {
            return 2;
        }
        status = CAT(QS_LAW, _allocate_rate)(rate, om, tau_eff, &a);
        printf("%d", status);
        put(a.targets, 4);
        put(a.rate, 4);
        printf(" %d\n", a.saturated);
        fflush(stdout);
    }
}
#elif defined(QS_STATEFUL)
/* A law with memory between steps (PX4, INDI): it flies its own PARAMS_INIT
 * (prints 0, reads nothing); per step it reads t and the attitude input and
 * rotor_speeds[4], and answers status tau[3]. The law takes the period dt:
 * the difference of the times, formed in double as the Rust law forms it. */
static int attitude(void) {
    const CAT(QS_LAW, _params) p = QS_PARAMS_INIT;
    CAT(QS_LAW, _memory) m;
    double last_t = 0.0;
    int ok = 1, first = 1;
    if (CAT(QS_LAW, _reset)(&p, &m) != QS_OK) {
        return 3;
    }
    printf("0\n");
    fflush(stdout);
    for (;;) {
        qs_attitude_input in;
        qs_real dt, om[4], tau[3];
        double t;
        int status;
        t = rd(&ok);
        if (!ok) {
            return 0;
        }
        dt = first ? QS_R(0.0) : (qs_real)(t - last_t);
        first = 0;
        last_t = t;
        in.has_rates = (int)rd(&ok);
        get(in.q_b, 4, &ok);
        get(in.w, 3, &ok);
        get(in.q_d, 4, &ok);
        get(in.w_d, 3, &ok);
        get(in.w_d_dot, 3, &ok);
        get(om, 4, &ok);
        if (!ok) {
            return 2;
        }
#ifdef QS_INDI
        status = qs_indi_torque(&p, &m, dt, &in, om, tau);
#else
        (void)om;
        status = CAT(QS_LAW, _torque)(&p, &m, dt, &in, tau);
#endif
        printf("%d", status);
        put(tau, 3);
        printf("\n");
        fflush(stdout);
    }
}
#else
/* The two gains' names (k5, k6; the SE(3) law's k_r, k_w). */
#ifndef QS_GAIN_A
#define QS_GAIN_A k5
#define QS_GAIN_B k6
#endif
static int attitude(void) {
    CAT(QS_LAW, _params) init = QS_PARAMS_INIT;
    CAT(QS_LAW, _params) p;
    int ok = 1;
    printf("%.17g %.17g", (double)init.QS_GAIN_A, (double)init.QS_GAIN_B);
    put(init.j, 6);
    printf("\n");
    fflush(stdout);
    p.QS_GAIN_A = (qs_real)rd(&ok);
    p.QS_GAIN_B = (qs_real)rd(&ok);
    get(p.j, 6, &ok);
    if (!ok) {
        return 2;
    }
    for (;;) {
        qs_attitude_input in;
        qs_real tau[3];
        int status;
        in.has_rates = (int)rd(&ok);
        if (!ok) {
            return 0;
        }
        get(in.q_b, 4, &ok);
        get(in.w, 3, &ok);
        get(in.q_d, 4, &ok);
        get(in.w_d, 3, &ok);
        get(in.w_d_dot, 3, &ok);
        if (!ok) {
            return 2;
        }
        status = CAT(QS_LAW, _torque)(&p, &in, tau);
        printf("%d", status);
        put(tau, 3);
        printf("\n");
        fflush(stdout);
    }
}

#endif

static int position(void) {
    qs_position_params init = QS_POSITION_PARAMS_INIT;
    qs_position_params p;
    qs_real *fields[] = {&p.k1, &p.k2, &p.k3, &p.k4, &p.f_min, &p.f_max, &p.sin_phi_max, &p.cos_phi_max};
    const qs_real *init_fields[] = {&init.k1, &init.k2, &init.k3, &init.k4, &init.f_min, &init.f_max,
                                    &init.sin_phi_max, &init.cos_phi_max};
    int i, ok = 1;
    for (i = 0; i < 8; i++) {
        put(init_fields[i], 1);
    }
    put(init.q_psi, 4);
    put(&init.mass, 1);
    put(&init.g, 1);
    printf("\n");
    fflush(stdout);
    for (i = 0; i < 8; i++) {
        *fields[i] = (qs_real)rd(&ok);
    }
    get(p.q_psi, 4, &ok);
    p.mass = (qs_real)rd(&ok);
    p.g = (qs_real)rd(&ok);
    if (!ok) {
        return 2;
    }
    for (;;) {
        qs_real r[3], v[3], r_d[3];
        qs_position_output out;
        int status;
        r[0] = (qs_real)rd(&ok);
        if (!ok) {
            return 0;
        }
        get(r + 1, 2, &ok);
        get(v, 3, &ok);
        get(r_d, 3, &ok);
        if (!ok) {
            return 2;
        }
        status = CAT(QS_LAW, _position_command)(&p, r, v, r_d, &out);
        printf("%d", status);
        put(&out.f, 1);
        put(out.n, 3);
        put(out.q_d, 4);
        printf(" %d %d\n", out.thrust_limited, out.tilt_limited);
        fflush(stdout);
    }
}

static int allocate(void) {
    int ok = 1;
    printf("4\n");
    fflush(stdout);
    for (;;) {
        qs_real f, tau[3];
        qs_allocation a;
        int status;
        f = (qs_real)rd(&ok);
        if (!ok) {
            return 0;
        }
        get(tau, 3, &ok);
        if (!ok) {
            return 2;
        }
        status = CAT(QS_LAW, _allocate)(f, tau, &a);
        printf("%d", status);
        put(a.speeds, 4);
        put(a.wrench, 4);
        printf(" %d %d %d %d\n", a.gave_way, a.rotors_at_min, a.rotors_at_max, a.fell_back);
        fflush(stdout);
    }
}

int main(int argc, char **argv) {
    if (argc == 2 && strcmp(argv[1], "attitude") == 0) {
        return attitude();
    }
    if (argc == 2 && strcmp(argv[1], "position") == 0) {
        return position();
    }
    if (argc == 2 && strcmp(argv[1], "allocate") == 0) {
        return allocate();
    }
#ifdef QS_LAG_AWARE
    if (argc == 2 && strcmp(argv[1], "allocate-rate") == 0) {
        return allocate_rate();
    }
#endif
    fprintf(stderr, "usage: sil attitude|position|allocate\n");
    return 2;
}
