/* src/c/dynamics.c on its own (strict C99, -lm): the batch of inverse dynamics and leg
 * forces against the generated per-sample kernels, J^T f = torque with the generated
 * angular Jacobian, J^T n = 0, the preload along n, a batch longer than one block with a
 * partial tail, NULL optional outputs, and n = 0. */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>

#include "dynamics.h"

static int failures = 0;

static void check(int ok, const char *what)
{
    if (!ok) {
        printf("FAIL: %s\n", what);
        ++failures;
    }
}

static double uniform(unsigned *state, double lo, double hi)
{
    *state = *state * 1103515245u + 12345u;
    return lo + (hi - lo) * (double)((*state >> 8) & 0xFFFFFFu) / 16777216.0;
}

#define N 600 /* two blocks of 256 and a tail */

int main(void)
{
    static double theta[3 * N], td[3 * N], tdd[3 * N], torque[3 * N], torque2[3 * N];
    static double forces[4 * N], forces2[4 * N], f0[4 * N], dir[4 * N];
    const shoulder_coefficients c = {0.0268, 0.0045, 0.0083, 0.0026, 0.0048, 0.0092, 0.0169};
    const double load[9] = {1.2, 0.05, -0.02, 0.9, 0.01, 0.7, 0.4, -0.1, 2.5};
    const double gravity[3] = {0.0, 0.0, -9.81};
    const double preload = 250.0;
    unsigned state = 12345u;
    double worst_torque = 0.0, worst_jt = 0.0, worst_null = 0.0, worst_pre = 0.0, scale = 0.0;
    size_t i;
    int j, k;
    for (i = 0; i < 3 * N; ++i) {
        theta[i] = uniform(&state, -0.5, 0.5);
        td[i] = uniform(&state, -2.0, 2.0);
        tdd[i] = uniform(&state, -10.0, 10.0);
    }
    shoulder_inverse_dynamics_forces_batch(&c, N, theta, td, tdd, load, gravity, preload,
                                           torque, forces, f0, dir);
    shoulder_inverse_dynamics_batch(N, theta, td, tdd, load, gravity, torque2);
    for (i = 0; i < N; ++i) {
        double J[12];
        for (k = 0; k < 3; ++k) {
            double d = fabs(torque[3 * i + (size_t)k] - torque2[3 * i + (size_t)k]);
            worst_torque = d > worst_torque ? d : worst_torque;
            scale = fabs(torque2[3 * i + (size_t)k]) > scale ? fabs(torque2[3 * i + (size_t)k])
                                                             : scale;
        }
        shoulder_gen_angular_jacobian(&c, theta + 3 * i, J);
        for (j = 0; j < 3; ++j) {
            double jt = 0.0, jn = 0.0;
            for (k = 0; k < 4; ++k) {
                jt += J[3 * k + j] * forces[4 * i + (size_t)k];
                jn += J[3 * k + j] * dir[4 * i + (size_t)k];
            }
            worst_jt = fabs(jt - torque[3 * i + (size_t)j]) > worst_jt
                           ? fabs(jt - torque[3 * i + (size_t)j]) : worst_jt;
            worst_null = fabs(jn) > worst_null ? fabs(jn) : worst_null;
        }
        for (k = 0; k < 4; ++k) {
            double d = fabs(forces[4 * i + (size_t)k] - f0[4 * i + (size_t)k]
                            - preload * dir[4 * i + (size_t)k]);
            worst_pre = d > worst_pre ? d : worst_pre;
        }
    }
    check(scale > 1.0, "the torques are not trivial");
    check(worst_torque <= 1e-12 * scale, "fused torque == shoulder_gen_inverse_dynamics");
    check(worst_jt <= 1e-10 * scale, "J^T forces == torque");
    check(worst_null <= 1e-13, "J^T direction == 0");
    check(worst_pre <= 1e-12 * preload, "forces == min_norm + preload * direction");
    /* the optional outputs may be NULL; one sample gives the batch's row */
    shoulder_inverse_dynamics_forces_batch(&c, 1, theta + 3 * (N - 1), td + 3 * (N - 1),
                                           tdd + 3 * (N - 1), load, gravity, preload,
                                           torque2, forces2, NULL, NULL);
    for (k = 0; k < 4; ++k) {
        check(fabs(forces2[k] - forces[4 * (N - 1) + (size_t)k]) <= 1e-9, "single == batch");
    }
    shoulder_inverse_dynamics_forces_batch(&c, 0, theta, td, tdd, load, gravity, preload,
                                           torque2, forces2, NULL, NULL);
    if (failures) {
        printf("test_dynamics: %d FAILED\n", failures);
        return EXIT_FAILURE;
    }
    printf("test_dynamics: all passed (max |J^T f - T| %.2e N m)\n", worst_jt);
    return EXIT_SUCCESS;
}
