/* dynamics.c: the kinetics batch loops (see dynamics.h).
 *
 * shoulder_inverse_dynamics_forces_batch runs blocks of DYN_BLOCK samples in three passes:
 * the inputs transposed into the block (structure of arrays), the sines and cosines of the
 * angles (a loop of sin calls and one of cos calls: with both of one argument in a loop
 * GCC fuses them into sincos, which has no vector variant), then the generated kernel
 * shoulder_gen_inverse_dynamics_forces (static inline, generated/shoulder_gen_inline.h).
 * Each pass is compiled per ISA (SHOULDER_TARGET_CLONES); in the vector build sin and cos
 * are declared simd so the trig pass calls glibc's libmvec (within 4 ulp of the scalar
 * libm), and GCC vectorises the kernel pass across samples. */
#include "dynamics.h"

#include <math.h>

#include "shoulder_gen_inline.h"
#include "vector_libm.h"

#if SHOULDER_HAVE_VECTOR_LIBM
/* glibc declares the libmvec variants only under __FAST_MATH__ (see vector_libm.c). */
__attribute__((simd("notinbranch"))) extern double sin(double);
__attribute__((simd("notinbranch"))) extern double cos(double);
#endif

#if defined(__GNUC__) || defined(__clang__)
#define DYN_PASS SHOULDER_TARGET_CLONES __attribute__((noinline))
#else
#define DYN_PASS SHOULDER_TARGET_CLONES
#endif

#define DYN_BLOCK 256

typedef struct {
    double theta[3][DYN_BLOCK];
    double rates[6][DYN_BLOCK]; /* theta_dot, then theta_ddot */
    double trig[6][DYN_BLOCK];  /* sin, cos of theta_x, theta_y, theta_z */
    double out[11][DYN_BLOCK];  /* torque (3), min_norm (4), direction (4) */
} dyn_block;

void shoulder_inverse_dynamics_batch(size_t n, const double *theta, const double *theta_dot,
                                     const double *theta_ddot, const double load[9],
                                     const double gravity[3], double *torque)
{
    size_t i;
    for (i = 0; i < n; ++i) {
        shoulder_gen_inverse_dynamics(theta + 3 * i, theta_dot + 3 * i, theta_ddot + 3 * i,
                                      load, gravity, torque + 3 * i);
    }
}

DYN_PASS
static void trig_pass(size_t n, dyn_block *restrict b)
{
    size_t i;
    int k;
    for (k = 0; k < 3; ++k) {
        for (i = 0; i < n; ++i) b->trig[2 * k][i] = sin(b->theta[k][i]);
    }
    for (k = 0; k < 3; ++k) {
        for (i = 0; i < n; ++i) b->trig[2 * k + 1][i] = cos(b->theta[k][i]);
    }
}

DYN_PASS
static void kernel_pass(const shoulder_coefficients *restrict c_in, size_t n,
                        const double *restrict load_in, const double *restrict gravity_in,
                        dyn_block *restrict b)
{
    const shoulder_coefficients c = *c_in;
    double load[9], gravity[3];
    size_t i;
    int k;
    /* local copies: loop-invariant loads for the vectoriser */
    for (k = 0; k < 9; ++k) load[k] = load_in[k];
    for (k = 0; k < 3; ++k) gravity[k] = gravity_in[k];
    for (i = 0; i < n; ++i) {
        double tr[6], td[3], tdd[3], t[3], f0[4], dir[4];
        for (k = 0; k < 6; ++k) tr[k] = b->trig[k][i];
        for (k = 0; k < 3; ++k) {
            td[k] = b->rates[k][i];
            tdd[k] = b->rates[3 + k][i];
        }
        shoulder_gen_inverse_dynamics_forces(&c, tr, td, tdd, load, gravity, t, f0, dir);
        for (k = 0; k < 3; ++k) b->out[k][i] = t[k];
        for (k = 0; k < 4; ++k) {
            b->out[3 + k][i] = f0[k];
            b->out[7 + k][i] = dir[k];
        }
    }
}

void shoulder_inverse_dynamics_forces_batch(const shoulder_coefficients *c, size_t n,
                                            const double *theta, const double *theta_dot,
                                            const double *theta_ddot, const double load[9],
                                            const double gravity[3], double preload,
                                            double *torque, double *forces, double *min_norm,
                                            double *direction)
{
    dyn_block b;
    size_t s, i, m;
    int k;
    for (s = 0; s < n; s += m) {
        m = n - s < DYN_BLOCK ? n - s : DYN_BLOCK;
        for (i = 0; i < m; ++i) {
            for (k = 0; k < 3; ++k) {
                b.theta[k][i] = theta[3 * (s + i) + (size_t)k];
                b.rates[k][i] = theta_dot[3 * (s + i) + (size_t)k];
                b.rates[3 + k][i] = theta_ddot[3 * (s + i) + (size_t)k];
            }
        }
        trig_pass(m, &b);
        kernel_pass(c, m, load, gravity, &b);
        for (i = 0; i < m; ++i) {
            for (k = 0; k < 3; ++k) torque[3 * (s + i) + (size_t)k] = b.out[k][i];
            for (k = 0; k < 4; ++k) {
                forces[4 * (s + i) + (size_t)k] = b.out[3 + k][i] + preload * b.out[7 + k][i];
            }
            if (min_norm != NULL) {
                for (k = 0; k < 4; ++k) min_norm[4 * (s + i) + (size_t)k] = b.out[3 + k][i];
            }
            if (direction != NULL) {
                for (k = 0; k < 4; ++k) direction[4 * (s + i) + (size_t)k] = b.out[7 + k][i];
            }
        }
    }
}
