/*
 * Timing harness for benchmarks/libm_floor.py (benchmarks only, not part of the package):
 * compiled with src/c/vector_libm.c into one shared library and called through ctypes, so
 * the timed loop has no Python in it.
 */
#define _POSIX_C_SOURCE 199309L
#include <math.h>
#include <stddef.h>
#include <time.h>

#include "shoulder_gen_inline.h"
#include "vector_libm.h"

static double now_ns(void)
{
    struct timespec t;
    clock_gettime(CLOCK_MONOTONIC, &t);
    return (double)t.tv_sec * 1e9 + (double)t.tv_nsec;
}

/* Best over `repeats` of the mean ns per element of shoulder_atan2_n_isa(isa, n, ...) (isa
 * NULL: the dispatched shoulder_atan2_n), each repeat calling it `calls` times on the same
 * inputs (warm caches: blocks of a few thousand doubles stay in L1/L2).  -1 if isa cannot
 * run here. */
double shoulder_bench_atan2_ns(const char *isa, size_t n, const double *y, const double *x,
                               double *out, int calls, int repeats)
{
    double best = -1.0;
    int r, c;
    if (isa != NULL && shoulder_atan2_n_isa(isa, n, y, x, out, 1) != 0) return -1.0;
    for (r = 0; r < repeats; ++r) {
        const double t0 = now_ns();
        double t;
        for (c = 0; c < calls; ++c) {
            if (isa == NULL) {
                shoulder_atan2_n(n, y, x, out, 1);
            } else {
                shoulder_atan2_n_isa(isa, n, y, x, out, 1);
            }
        }
        t = (now_ns() - t0) / ((double)calls * (double)n);
        if (best < 0.0 || t < best) best = t;
    }
    return best;
}

/* Best over `repeats` of the mean ns per angle of s[i] = sin(t[i]), c[i] = cos(t[i]) for
 * i < n (GCC merges the pair into one sincos call, as in the generated IK), each repeat
 * `calls` times on the same inputs: the libm floor of the IK (3 angles per sample). */
double shoulder_bench_sincos_ns(size_t n, const double *t, double *s, double *c, int calls,
                                int repeats)
{
    double best = -1.0;
    int r, k;
    size_t i;
    for (r = 0; r < repeats; ++r) {
        const double t0 = now_ns();
        double dt;
        for (k = 0; k < calls; ++k) {
            for (i = 0; i < n; ++i) {
                s[i] = sin(t[i]);
                c[i] = cos(t[i]);
            }
        }
        dt = (now_ns() - t0) / ((double)calls * (double)n);
        if (best < 0.0 || dt < best) best = dt;
    }
    return best;
}

/* Samples per block of the kernel floor: FAST_BLOCK of src/c/fk_fast.c. */
#define KERNEL_BLOCK 200

/* The arithmetic pass of the C FK batch loop alone: the generated inline kernel
 * shoulder_gen_fk_fast over a block of n <= KERNEL_BLOCK samples of rho (n x 4), every
 * output into arrays of the block, as fk_fast.c's arithmetic_pass (one clone per ISA). */
SHOULDER_TARGET_CLONES
static void kernel_pass(const double *restrict k_in, size_t n, const double *restrict rho,
                        double (*restrict out)[KERNEL_BLOCK])
{
    double k[SHOULDER_GEN_FK_FAST_CONSTANTS_SIZE];
    size_t i;
    int j;
    for (i = 0; i < SHOULDER_GEN_FK_FAST_CONSTANTS_SIZE; ++i) k[i] = k_in[i];
    for (i = 0; i < n; ++i) {
        double r[4], ay[3], ax[3], res, red, nl[4], reach, sa, alt[2], mirror;
        r[0] = rho[4 * i];
        r[1] = rho[4 * i + 1];
        r[2] = rho[4 * i + 2];
        r[3] = rho[4 * i + 3];
        shoulder_gen_fk_fast(k, r, ay, ax, &res, &red, nl, &reach, &sa, alt, &mirror);
        for (j = 0; j < 3; ++j) {
            out[j][i] = ay[j];
            out[3 + j][i] = ax[j];
        }
        out[6][i] = res;
        out[7][i] = red;
        for (j = 0; j < 4; ++j) out[8 + j][i] = nl[j];
        out[12][i] = reach;
        out[13][i] = sa;
        out[14][i] = alt[0];
        out[15][i] = alt[1];
        out[16][i] = mirror;
    }
}

/* Best over `repeats` of the mean ns per sample of kernel_pass on one block (warm caches:
 * the kernel's floor in the batch loop, without the atan2 pass, the rules and the writes
 * of the results), `calls` passes per repeat; -1 if n > KERNEL_BLOCK.  k: the model
 * constants (fk_fast_constants). */
double shoulder_bench_fk_fast_ns(const double *k, size_t n, const double *rho, int calls,
                                 int repeats)
{
    static double out[17][KERNEL_BLOCK];
    double best = -1.0;
    int r, c;
    if (n > KERNEL_BLOCK) return -1.0;
    for (r = 0; r < repeats; ++r) {
        const double t0 = now_ns();
        double t;
        for (c = 0; c < calls; ++c) kernel_pass(k, n, rho, out);
        t = (now_ns() - t0) / ((double)calls * (double)n);
        if (best < 0.0 || t < best) best = t;
    }
    return best;
}
