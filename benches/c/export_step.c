/* The exported controller's cost per control step (reports/performance.md,
 * issue 33 item 4): the position loop and the attitude law of
 * examples/export/corrected, called N times on a moving state, so that
 * callgrind's instruction count of N = 40000 minus N = 20000, over 20000,
 * is the instructions of one step. Build and count (float):
 *
 *   cc -std=c99 -O2 -DQS_REAL=float -I examples/export/corrected \
 *      benches/c/export_step.c examples/export/corrected/quadstep_corrected.c -lm -o /tmp/export_step
 *   valgrind --tool=callgrind --callgrind-out-file=/dev/null /tmp/export_step 40000
 */
#include <stdio.h>
#include <stdlib.h>

#include "quadstep_corrected.h"

int main(int argc, char **argv) {
    const qs_corrected_params law = QS_CORRECTED_PARAMS_INIT;
    const qs_position_params pos = QS_CORRECTED_POSITION_PARAMS_INIT;
    long n = argc > 1 ? atol(argv[1]) : 1000;
    long k;
    qs_real sum = QS_R(0.0);
    int bad = 0;
    for (k = 0; k < n; k++) {
        /* A state that moves a little each step (no branch of the limits is favoured). */
        const qs_real s = QS_R(1e-4) * (qs_real)(k % 1000);
        const qs_real r[3] = {QS_R(0.1) + s, QS_R(-0.2) * s, QS_R(1.0) + s};
        const qs_real v[3] = {QS_R(0.3) * s, QS_R(0.1), QS_R(-0.05) + s};
        const qs_real r_d[3] = {QS_R(1.0), QS_R(0.5), QS_R(2.0)};
        qs_position_output out;
        qs_attitude_input in;
        qs_real tau[3];
        int i;
        bad |= qs_corrected_position_command(&pos, r, v, r_d, &out);
        in.q_b[0] = QS_R(0.01) + s;
        in.q_b[1] = QS_R(-0.02);
        in.q_b[2] = QS_R(0.005);
        in.q_b[3] = QS_R(1.0) - QS_R(0.5) * (in.q_b[0] * in.q_b[0] + QS_R(0.000425));
        in.w[0] = QS_R(0.2) * s;
        in.w[1] = QS_R(-0.1);
        in.w[2] = QS_R(0.05);
        for (i = 0; i < 4; i++) {
            in.q_d[i] = out.q_d[i];
        }
        in.has_rates = 0;
        bad |= qs_corrected_torque(&law, &in, tau);
        sum += out.f + tau[0] + tau[1] + tau[2];
    }
    printf("%g %d\n", (double)sum, bad);
    return bad != 0;
}
