/* quadstep's allocator called from C (built and run by tests/c_api.rs):
 * the paper's + quadrotor, a met demand, a saturating one, a failed rotor,
 * and every class of bad input answered with its error code. */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>

#include "quadstep.h"

static int failures = 0;

#define CHECK(cond, ...)                          \
    do {                                          \
        if (!(cond)) {                            \
            printf("FAILED line %d: ", __LINE__); \
            printf(__VA_ARGS__);                  \
            printf("\n");                         \
            failures++;                           \
        }                                         \
    } while (0)

int main(void) {
    const double l = 0.277, kf = 1.57e-5, kt = 7.6e-6;
    const double wmax = 7000.0 * 3.14159265358979323846 / 30.0;
    /* Rotors 1..4 on +x, -y, -x, +y; 1 and 3 clockwise (the paper's layout). */
    const double pos[12] = {l, 0, 0, 0, -l, 0, -l, 0, 0, 0, l, 0};
    const int8_t spin[4] = {1, -1, 1, -1};
    const double k_f[4] = {kf, kf, kf, kf}, k_tau[4] = {kt, kt, kt, kt};
    double lo[4] = {0, 0, 0, 0}, hi[4] = {wmax, wmax, wmax, wmax};
    const double weights[4] = {10, 100, 100, 1};
    int32_t err = -1;

    QsAllocator *a = qs_allocator_new(4, pos, spin, k_f, k_tau, lo, hi, weights, 1e-9, &err);
    CHECK(a != NULL && err == QS_OK, "create: %s", qs_error_message(err));
    CHECK(qs_allocator_rotors(a) == 4, "rotor count");

    /* Hover with a small roll torque: met, no axis gives way. */
    double speeds[4];
    QsStatus st;
    const double hover[4] = {11.772, 0.1, 0.0, 0.0};
    CHECK(qs_allocate(a, hover, speeds, &st) == QS_OK, "allocate hover");
    CHECK(st.gave_way == 0, "hover gave way: %d", st.gave_way);
    CHECK(fabs(st.achieved[1] - 0.1) < 1e-6 && fabs(st.achieved[0] - 11.772) < 1e-6, "achieved %g %g", st.achieved[0],
          st.achieved[1]);
    for (int i = 0; i < 4; i++) CHECK(speeds[i] > 0 && speeds[i] <= wmax, "speed %d = %g", i, speeds[i]);

    /* Far beyond the rotors: saturated, speeds inside the limits, status says so. */
    const double big[4] = {40.0, 0.0, 0.0, 3.0};
    CHECK(qs_allocate(a, big, speeds, &st) == QS_OK, "allocate big");
    CHECK(st.gave_way & QS_AXIS_THRUST, "thrust gave way");
    CHECK(st.rotors_at_max == 0x0f, "all rotors at max: %d", st.rotors_at_max);
    CHECK(st.demanded[3] == 3.0, "demand recorded");
    for (int i = 0; i < 4; i++) CHECK(speeds[i] >= 0 && speeds[i] <= wmax, "speed %d = %g", i, speeds[i]);
    qs_allocator_free(a);

    /* Rotor 1 failed: held at 0. The default objective invents no torque, and on a
     * + quadrotor only zero speeds give zero torque, so hover's thrust gives way;
     * the unbounded objective keeps thrust and gives up yaw instead. */
    hi[0] = 0.0;
    a = qs_allocator_new(4, pos, spin, k_f, k_tau, lo, hi, weights, 1e-9, &err);
    CHECK(a != NULL, "create with a failed rotor: %s", qs_error_message(err));
    const double still[4] = {11.772, 0.0, 0.0, 0.0};
    CHECK(qs_allocate(a, still, speeds, &st) == QS_OK, "allocate, rotor 1 out");
    CHECK(speeds[0] == 0.0, "failed rotor at %g", speeds[0]);
    CHECK(st.gave_way == QS_AXIS_THRUST, "bounded: only thrust gives way: %d", st.gave_way);
    /* Within the bound's slack: 1e-6 of the yaw full scale (16.3 N m). */
    CHECK(fabs(st.achieved[3]) <= 1.7e-5, "bounded: no yaw invented: %g", st.achieved[3]);
    CHECK((st.rotors_at_min & 1) && (st.rotors_at_max & 1), "a failed rotor is at both limits");
    CHECK(qs_allocator_set_objective(a, QS_OBJECTIVE_WLS) == QS_OK, "set the unbounded objective");
    CHECK(qs_allocator_set_objective(a, 7) == QS_ERR_SETTINGS, "an unknown objective");
    CHECK(qs_allocator_set_objective(NULL, QS_OBJECTIVE_WLS) == QS_ERR_NULL, "NULL allocator, objective");
    CHECK(qs_allocate(a, still, speeds, &st) == QS_OK, "allocate, rotor 1 out, unbounded");
    CHECK(st.gave_way & QS_AXIS_YAW, "unbounded: yaw gives way: %d", st.gave_way);
    CHECK(st.achieved[0] > 11.0, "unbounded: thrust mostly kept: %g", st.achieved[0]);

    /* Bad inputs: an error code, nothing written, nothing crashes. */
    const double nan_demand[4] = {NAN, 0, 0, 0};
    speeds[0] = -1.0;
    CHECK(qs_allocate(a, nan_demand, speeds, &st) == QS_ERR_DEMAND, "NaN demand");
    CHECK(speeds[0] == -1.0, "nothing written on error");
    CHECK(qs_allocate(NULL, still, speeds, &st) == QS_ERR_NULL, "NULL allocator");
    CHECK(qs_allocate(a, still, NULL, NULL) == QS_ERR_NULL, "NULL speeds");
    qs_allocator_free(a);
    qs_allocator_free(NULL);

    CHECK(qs_allocator_new(3, pos, spin, k_f, k_tau, lo, hi, weights, 1e-9, &err) == NULL && err == QS_ERR_ROTORS,
          "3 rotors");
    const int8_t bad_spin[4] = {1, -1, 2, -1};
    CHECK(qs_allocator_new(4, pos, bad_spin, k_f, k_tau, lo, hi, weights, 1e-9, &err) == NULL &&
              err == QS_ERR_GEOMETRY,
          "spin 2");
    hi[0] = -5.0;
    CHECK(qs_allocator_new(4, pos, spin, k_f, k_tau, lo, hi, weights, 1e-9, &err) == NULL && err == QS_ERR_SETTINGS,
          "negative limit");
    CHECK(qs_allocator_new(4, NULL, spin, k_f, k_tau, lo, hi, weights, 1e-9, &err) == NULL && err == QS_ERR_NULL,
          "NULL positions");
    CHECK(qs_allocator_new(4, pos, spin, k_f, k_tau, lo, hi, weights, 1e-9, NULL) == NULL, "NULL error pointer");

    if (failures == 0) printf("all checks passed\n");
    return failures == 0 ? EXIT_SUCCESS : EXIT_FAILURE;
}
