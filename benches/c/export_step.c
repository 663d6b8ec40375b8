/* The exported controller's cost per control step (reports/performance.md,
 * issue 33 item 4): examples/export/corrected called N times, so that
 * callgrind's instruction count of N = 40000 minus N = 20000, over 20000,
 * is the instructions of one call. Three modes:
 *
 *   step        qs_corrected_control (position loop, law, allocator) on a
 *               state that moves a little each step near the reference
 *               and level, where the demand is met (the allocator's
 *               one-product path);
 *   saturating  the same on a state 60 deg off level, spinning, whose
 *               demand the rotors cannot meet (the dual active set steps);
 *   allocate    qs_corrected_allocate alone on demands of every kind
 *               (thrust 0-45 N, roll and pitch within 4 N m, yaw within
 *               10 N m, every other one five times smaller; most saturate).
 *
 * Build and count (float; the lag-aware export with -DQS_LAG_AWARE and its
 * directory instead, e.g. quadstep export --law lag-aware --lang c --out /tmp/lag,
 * a peer's with -DQS_SE3, -DQS_PX4 or -DQS_INDI):
 *
 *   cc -std=c99 -O2 -DQS_REAL=float -I examples/export/corrected \
 *      benches/c/export_step.c examples/export/corrected/quadstep_corrected.c -lm -o /tmp/export_step
 *   valgrind --tool=callgrind --callgrind-out-file=/dev/null /tmp/export_step step 40000
 */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#ifdef QS_LAG_AWARE
/* The lag-aware export (quadstep export --law lag-aware --lang c): the same
 * modes with qs_lag_aware_control (rotors at hover speed, measured) and, for
 * `allocate`, the rate allocator on the same sequence read as wrench rates. */
#include "quadstep_lag_aware.h"
#define LAW(name) qs_lag_aware_##name
#define PARAMS_INIT QS_LAG_AWARE_PARAMS_INIT
#define POSITION_INIT QS_LAG_AWARE_POSITION_PARAMS_INIT
#elif defined(QS_SE3) || defined(QS_PX4) || defined(QS_INDI)
/* A peer law's export (quadstep export --law se3|px4|indi --lang c): the
 * step modes with its control step (PX4 and INDI with their memory, steps
 * 1 ms apart, rotors at hover speed); `allocate` as for the corrected law. */
#if defined(QS_SE3)
#include "quadstep_se3.h"
#define LAW(name) qs_se3_##name
#define PARAMS_INIT QS_SE3_PARAMS_INIT
#define POSITION_INIT QS_SE3_POSITION_PARAMS_INIT
#elif defined(QS_PX4)
#include "quadstep_px4.h"
#define LAW(name) qs_px4_##name
#define PARAMS_INIT QS_PX4_PARAMS_INIT
#define POSITION_INIT QS_PX4_POSITION_PARAMS_INIT
#define QS_MEMORY 1
#else
#include "quadstep_indi.h"
#define LAW(name) qs_indi_##name
#define PARAMS_INIT QS_INDI_PARAMS_INIT
#define POSITION_INIT QS_INDI_POSITION_PARAMS_INIT
#define QS_MEMORY 1
#endif
#else
#include "quadstep_corrected.h"
#define LAW(name) qs_corrected_##name
#define PARAMS_INIT QS_CORRECTED_PARAMS_INIT
#define POSITION_INIT QS_CORRECTED_POSITION_PARAMS_INIT
#endif

/* The demands of tests/export.rs's allocator test (a 64-bit LCG). */
static unsigned long long lcg = 12345ULL;
static double next(void) {
    lcg = lcg * 6364136223846793005ULL + 1442695040888963407ULL;
    return (double)(lcg >> 11) / 9007199254740992.0;
}

int main(int argc, char **argv) {
    const LAW(params) law = PARAMS_INIT;
    const qs_position_params pos = POSITION_INIT;
    const char *mode = argc > 1 ? argv[1] : "step";
    const long n = argc > 2 ? atol(argv[2]) : 1000;
    const int saturating = strcmp(mode, "saturating") == 0;
    long k;
    qs_real sum = QS_R(0.0);
    int bad = 0, gave = 0;
#ifdef QS_MEMORY
    LAW(memory) memory;
    bad |= LAW(reset)(&law, &memory);
#endif
    if (!saturating && strcmp(mode, "step") != 0 && strcmp(mode, "allocate") != 0) {
        fprintf(stderr, "usage: export_step step|saturating|allocate [N]\n");
        return 2;
    }
    for (k = 0; k < n; k++) {
        const qs_real s = QS_R(1e-4) * (qs_real)(k % 1000);
        if (strcmp(mode, "allocate") == 0) {
            const double m = (k % 2 == 0) ? 1.0 : 0.2;
            const qs_real f = (qs_real)(45.0 * next());
            qs_real tau[3];
            tau[0] = (qs_real)(m * 8.0 * (next() - 0.5));
            tau[1] = (qs_real)(m * 8.0 * (next() - 0.5));
            tau[2] = (qs_real)(m * 20.0 * (next() - 0.5));
#ifdef QS_LAG_AWARE
            {
                const qs_real om[4] = {QS_R(495.6), QS_R(495.6), QS_R(495.6), QS_R(495.6)};
                const qs_real rate[4] = {f, tau[0], tau[1], tau[2]};
                qs_rate_allocation a;
                bad |= qs_lag_aware_allocate_rate(rate, om, QS_R(0.0205), &a);
                gave += a.saturated;
                sum += a.targets[0] + a.targets[1] + a.targets[2] + a.targets[3];
            }
#else
            {
                qs_allocation a;
                bad |= LAW(allocate)(f, tau, &a);
                gave += a.gave_way != 0;
                sum += a.speeds[0] + a.speeds[1] + a.speeds[2] + a.speeds[3];
            }
#endif
        } else {
            /* Near hover, or 60 deg about x (sin 30, cos 30) and spinning. */
            qs_state st;
            int i;
            /* 1 cm from the reference, 1 cm/s, 0.1 deg off level and slowly turning: the demand is met. */
            const qs_real r_d[3] = {QS_R(1.0), QS_R(0.5), QS_R(2.0)};
            LAW(output) out;
            st.r[0] = QS_R(0.99) + QS_R(0.01) * s;
            st.r[1] = QS_R(0.5) - QS_R(0.01) * s;
            st.r[2] = QS_R(1.99) + QS_R(0.01) * s;
            st.v[0] = QS_R(0.01) * s;
            st.v[1] = QS_R(0.01);
            st.v[2] = QS_R(-0.005) + QS_R(0.01) * s;
            st.q_b[0] = saturating ? QS_R(0.5) : QS_R(0.001) + QS_R(0.01) * s;
            st.q_b[1] = saturating ? QS_R(-0.02) : QS_R(-0.0005);
            st.q_b[2] = QS_R(0.0005);
            st.q_b[3] = saturating ? QS_R(0.8657) : QS_R(1.0) - QS_R(0.5) * (st.q_b[0] * st.q_b[0] + QS_R(0.0000005));
            st.w[0] = saturating ? QS_R(3.0) + s : QS_R(0.01) * s;
            st.w[1] = saturating ? QS_R(-0.1) : QS_R(-0.01);
            st.w[2] = saturating ? QS_R(0.05) : QS_R(0.005);
            for (i = 0; i < 4; i++) {
                st.rotor_speeds[i] = QS_R(495.6); /* hover speed of the paper's vehicle (rad/s) */
            }
#ifdef QS_MEMORY
            bad |= LAW(control)(&law, &memory, &pos, &st, QS_R(0.001), r_d, &out);
#else
            bad |= LAW(control)(&law, &pos, &st, r_d, &out);
#endif
#ifdef QS_LAG_AWARE
            gave += out.allocation.saturated;
            sum += out.allocation.targets[0] + out.allocation.targets[1] + out.allocation.targets[2]
                + out.allocation.targets[3];
#else
            gave += out.allocation.gave_way != 0;
            sum += out.allocation.speeds[0] + out.allocation.speeds[1] + out.allocation.speeds[2]
                + out.allocation.speeds[3];
#endif
        }
    }
    printf("%g %d, %d of %ld gave way\n", (double)sum, bad, gave, n);
    return bad != 0;
}
