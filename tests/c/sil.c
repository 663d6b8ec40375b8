/* Software in the loop: an exported law (quadstep export --lang c), compiled
 * into this program, answers one control step per line on stdin
 * (tests/export.rs flies quadstep's plant with it).
 *
 * First it prints the export's own parameters (QS_<LAW>_PARAMS_INIT): k5 k6
 * j[6]. Then it reads the parameters to fly with (k5 k6 j[6]) and, per step,
 * has_rates q_b[4] w[3] q_d[4] w_d[3] w_d_dot[3] (18 numbers), and answers
 * status tau[3]. QS_LAW names the law's prefix (qs_corrected). */
#include <stdio.h>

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

int main(void) {
    CAT(QS_LAW, _params) init = QS_PARAMS_INIT;
    CAT(QS_LAW, _params) p;
    int i, ok = 1;
    printf("%.17g %.17g", (double)init.k5, (double)init.k6);
    for (i = 0; i < 6; i++) {
        printf(" %.17g", (double)init.j[i]);
    }
    printf("\n");
    fflush(stdout);
    p.k5 = (qs_real)rd(&ok);
    p.k6 = (qs_real)rd(&ok);
    for (i = 0; i < 6; i++) {
        p.j[i] = (qs_real)rd(&ok);
    }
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
        for (i = 0; i < 4; i++) in.q_b[i] = (qs_real)rd(&ok);
        for (i = 0; i < 3; i++) in.w[i] = (qs_real)rd(&ok);
        for (i = 0; i < 4; i++) in.q_d[i] = (qs_real)rd(&ok);
        for (i = 0; i < 3; i++) in.w_d[i] = (qs_real)rd(&ok);
        for (i = 0; i < 3; i++) in.w_d_dot[i] = (qs_real)rd(&ok);
        if (!ok) {
            return 2;
        }
        status = CAT(QS_LAW, _torque)(&p, &in, tau);
        printf("%d %.17g %.17g %.17g\n", status, (double)tau[0], (double)tau[1], (double)tau[2]);
        fflush(stdout);
    }
}
