/* Evaluates every kernel of src/control/laws/generated/quadstep_laws.h on the
 * cases read from stdin and prints the results (tests/c_kernels.rs compares
 * them with the Rust functions emitted from the same derivation).
 *
 * Each input line: qb[4] qd[4] w[3] wd[3] w_des[3] w_des_dot[3] w_des_ddot[3]
 * j[6] k5 k6 (31 numbers). Each output line: 48 numbers, in the order
 * paper alpha1, alpha1_jacobian, tau_b; corrected alpha1, alpha1_jacobian,
 * tau_b, desired_rate, tau_ff; lag-aware tau_b_dot, tau_b_dot_ff. */
#include <stdio.h>

#include "quadstep_laws.h"

#define N_IN 31

static void put(const qs_real *x, int n) {
    int i;
    for (i = 0; i < n; i++) {
        printf(" %.17g", (double)x[i]);
    }
}

int main(void) {
    double in[N_IN];
    for (;;) {
        qs_real v[N_IN];
        qs_real a[3], m[3][4], t[3];
        int i;
        for (i = 0; i < N_IN; i++) {
            if (scanf("%lf", &in[i]) != 1) {
                return i == 0 ? 0 : 2;
            }
            v[i] = (qs_real)in[i];
        }
        {
            const qs_real *qb = v, *qd = v + 4, *w = v + 8, *wd = v + 11, *wdes = v + 14, *wdes_dot = v + 17,
                          *wdes_ddot = v + 20, *j = v + 23;
            const qs_real k5 = v[29], k6 = v[30];
            qs_paper_law_alpha1(qb, qd, k5, a);
            put(a, 3);
            qs_paper_law_alpha1_jacobian(qb, qd, k5, m);
            put(&m[0][0], 12);
            qs_paper_law_tau_b(qb, qd, w, j, k5, k6, t);
            put(t, 3);
            qs_corrected_law_alpha1(qb, qd, k5, a);
            put(a, 3);
            qs_corrected_law_alpha1_jacobian(qd, k5, m);
            put(&m[0][0], 12);
            qs_corrected_law_tau_b(qb, qd, w, j, k5, k6, t);
            put(t, 3);
            qs_corrected_law_desired_rate(qb, qd, wdes, t);
            put(t, 3);
            qs_corrected_law_tau_ff(qb, qd, w, wdes, wdes_dot, j, k5, k6, t);
            put(t, 3);
            qs_lag_aware_law_tau_b_dot(qb, qd, w, wd, j, k5, k6, t);
            put(t, 3);
            qs_lag_aware_law_tau_b_dot_ff(qb, qd, w, wd, wdes, wdes_dot, wdes_ddot, j, k5, k6, t);
            put(t, 3);
            printf("\n");
        }
    }
}
