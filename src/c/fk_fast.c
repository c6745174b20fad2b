/*
 * fk_fast.c: the forward-kinematics entry points (shoulder_fk, _ex, _full, and the batches
 * shoulder_fk_batch, _ex, _full; declared in shoulder_kinematics.h) and the blocked loop they
 * all run (hand-written).  It calls the per-sample checks of shoulder_kinematics.c through
 * fk_internal.h; shoulder_kinematics.c does not call this file (no circle).
 *
 * Blocks of FAST_BLOCK samples, in passes over the block:
 *   1. arithmetic: the generated lean kernel shoulder_gen_fk_fast (fk_closed's Cramer branch
 *      with its check values, generated/shoulder_gen_inline.h) on every sample, no calls,
 *      vectorised by the compiler (one clone per ISA);
 *   1b. the status rules that need no angle, as one branch-free "certainly OK" flag;
 *   2. the atan2 calls only (shoulder_atan2_n: glibc's vector libm where available), then
 *      the workspace bound on the angles;
 *   3. the outputs of the flagged samples, and the full rules (polish, candidates, every
 *      status) for the others: from the fast kernel's values where the Cramer branch
 *      applies (shoulder_internal_fk_checks), else from fk_closed (fk_core).
 * A sample is answered in pass 3 only when fk_core would answer it the same way from the
 * same numbers: its input is valid, the Cramer branch applies, the answer is within
 * ACCEPT_FACTOR sigma of the maximum likelihood (no polish), neither alternative nor the
 * mirror passes its screen, the redundancy is within factor sigma and the angles are within
 * the plain workspace bound.  Every other sample takes fk_core.
 */
#include "fk_internal.h"

#include <float.h>
#include <math.h>

#include "shoulder_gen_inline.h"
#include "vector_libm.h"

/* Samples per block: the block's arrays (~35 kB) stay in L1/L2; not a power of two, so that
 * the arrays of one block do not alias in the cache (4K aliasing). */
#define FAST_BLOCK 200

typedef struct {
    double y[3][FAST_BLOCK], x[3][FAST_BLOCK], theta[3][FAST_BLOCK];
    double residual[FAST_BLOCK], redundancy[FAST_BLOCK], detectable[4][FAST_BLOCK];
    double null[4][FAST_BLOCK]; /* for the full checks of the samples the rules reject */
    /* the kernel's check values, for the rule pass */
    double reach[FAST_BLOCK], sin_angle[FAST_BLOCK], alt[2][FAST_BLOCK], mirror[FAST_BLOCK];
    double ok[FAST_BLOCK]; /* 1.0: every rule passes (pass 1b: those that need no angle) */
} fast_block;

/* The passes stay out of line (as the clones are): each is a loop of its own over the
 * block, with restrict arguments, so that GCC 12 vectorises them in every clone and in the
 * portable build (inlined into the block loop it did not, for the latter). */
#if defined(__GNUC__) || defined(__clang__)
#define FAST_PASS SHOULDER_TARGET_CLONES __attribute__((noinline))
#else
#define FAST_PASS SHOULDER_TARGET_CLONES
#endif

/* Pass 1 over samples [0, n) of rho (n <= FAST_BLOCK): the kernel, nothing else (the rules
 * go in a pass of their own: with them in this loop GCC 12 does not vectorise it at baseline
 * x86-64). */
FAST_PASS
static void arithmetic_pass(const double *restrict k_in, size_t n,
                            const double *restrict rho, double fs, fast_block *restrict b)
{
    double k[SHOULDER_GEN_FK_FAST_CONSTANTS_SIZE];
    size_t i;
    /* a local copy: its loads are loop-invariant for the vectoriser (k_in's were not) */
    for (i = 0; i < SHOULDER_GEN_FK_FAST_CONSTANTS_SIZE; ++i) k[i] = k_in[i];
    /* no `omp simd` here: GCC 12 privatises the kernel's output locals into "simd arrays"
     * before inlining and then cannot vectorise their accesses; -O3 with restrict does */
    for (i = 0; i < n; ++i) {
        double r[4], ay[3], ax[3], res, red, nl[4], reach, sin_angle, alt[2], mirror;
        r[0] = rho[4 * i];
        r[1] = rho[4 * i + 1];
        r[2] = rho[4 * i + 2];
        r[3] = rho[4 * i + 3];
        shoulder_gen_fk_fast(k, r, ay, ax, &res, &red, nl, &reach, &sin_angle, alt, &mirror);
        b->y[0][i] = ay[0];
        b->x[0][i] = ax[0];
        b->y[1][i] = ay[1];
        b->x[1][i] = ax[1];
        b->y[2][i] = ay[2];
        b->x[2][i] = ax[2];
        b->residual[i] = res;
        b->redundancy[i] = red;
        b->null[0][i] = nl[0];
        b->null[1][i] = nl[1];
        b->null[2][i] = nl[2];
        b->null[3][i] = nl[3];
        b->detectable[0][i] = fs / fabs(nl[0]);
        b->detectable[1][i] = fs / fabs(nl[1]);
        b->detectable[2][i] = fs / fabs(nl[2]);
        b->detectable[3][i] = fs / fabs(nl[3]);
        b->reach[i] = reach;
        b->sin_angle[i] = sin_angle;
        b->alt[0][i] = alt[0];
        b->alt[1][i] = alt[1];
        b->mirror[i] = mirror;
    }
}

/* Pass 1b: the rules that need no angle, branch-free (1.0 where all pass). */
FAST_PASS
static void rule_pass(size_t n, const double *restrict rho, double sigma, double factor,
                      fast_block *restrict b)
{
    const double fs = factor * sigma, accept = SHOULDER_ACCEPT_FACTOR * sigma;
    const double alt_screen = SHOULDER_ALT_SCREEN * sigma;
    /* the mirror's leg gap is at least sqrt(mirror_bound) */
    const double mirror_screen2 =
        (SHOULDER_MIRROR_SCREEN * sigma) * (SHOULDER_MIRROR_SCREEN * sigma);
    /* fk_core: the Cramer branch's circle_margin is 1, SINGULAR if below 2 factor sigma */
    const double call_ok = 2.0 * fs <= 1.0 ? 1.0 : 0.0;
    size_t i;
    for (i = 0; i < n; ++i) {
        const double *r = rho + 4 * i;
        const double res = b->residual[i], red = b->redundancy[i];
        double e = 4.0 * res * res - red * red; /* explained() of shoulder_kinematics.c */
        double good = call_ok;
        e = sqrt(e > 0.0 ? e : 0.0);
        /* a chain of double selects, no branch and no int: GCC 12 vectorises it at baseline
         * x86-64 too (not the int form: no vector type for the int of a double compare) */
        good = r[0] > 0.0 && r[0] <= DBL_MAX ? good : 0.0;
        good = r[1] > 0.0 && r[1] <= DBL_MAX ? good : 0.0;
        good = r[2] > 0.0 && r[2] <= DBL_MAX ? good : 0.0;
        good = r[3] > 0.0 && r[3] <= DBL_MAX ? good : 0.0;
        good = fabs(b->sin_angle[i]) >= SHOULDER_CIRCLE_SWITCH ? good : 0.0;
        good = b->reach[i] > 0.0 ? good : 0.0;
        good = e <= accept ? good : 0.0;
        good = b->alt[0][i] < alt_screen ? 0.0 : good;
        good = b->alt[1][i] < alt_screen ? 0.0 : good;
        good = b->mirror[i] < mirror_screen2 ? 0.0 : good;
        good = fabs(red) <= fs ? good : 0.0;
        b->ok[i] = good;
    }
}

/* Pass 2b: the plain workspace bound on the angles (1.0 where within). */
FAST_PASS
static void workspace_pass(size_t n, double bound, fast_block *restrict b)
{
    size_t i;
    for (i = 0; i < n; ++i) {
        double in = b->ok[i];
        in = fabs(b->theta[0][i]) <= bound ? in : 0.0;
        in = fabs(b->theta[1][i]) <= bound ? in : 0.0;
        in = fabs(b->theta[2][i]) <= bound ? in : 0.0;
        b->ok[i] = in;
    }
}

/* Each leg finite and > 0. */
static int valid_legs(const double r[4])
{
    return r[0] > 0.0 && r[0] <= DBL_MAX && r[1] > 0.0 && r[1] <= DBL_MAX && r[2] > 0.0
           && r[2] <= DBL_MAX && r[3] > 0.0 && r[3] <= DBL_MAX;
}

size_t shoulder_internal_fk_fast_batch(const shoulder_coefficients *c, size_t n, const double *rho,
                                       double sigma, double factor, double half_range,
                                       shoulder_fk_result *direct, int *direct_status,
                                       shoulder_internal_sink sink, void *ctx)
{
    double k[SHOULDER_GEN_FK_FAST_CONSTANTS_SIZE];
    fast_block b;
    shoulder_fk_result block[FAST_BLOCK];
    int block_status[FAST_BLOCK];
    size_t start, bad = 0;
    /* an invalid argument: every sample takes fk_core, which reports it */
    const int valid = shoulder_internal_valid_checks(sigma, factor, half_range);
    shoulder_gen_fk_fast_constants(c, k);
    for (start = 0; start < n; start += FAST_BLOCK) {
        const size_t m = n - start < FAST_BLOCK ? n - start : FAST_BLOCK;
        shoulder_fk_result *res = direct ? direct + start : block;
        int *st = direct && direct_status ? direct_status + start : block_status;
        size_t i;
        int j;
        arithmetic_pass(k, m, rho + 4 * start, factor * sigma, &b);
        rule_pass(m, rho + 4 * start, sigma, factor, &b);
        for (j = 0; j < 3; ++j) {
            shoulder_atan2_n(m, b.y[j], b.x[j], b.theta[j], 1);
        }
        workspace_pass(m, half_range + SHOULDER_WORKSPACE_TOL, &b);
        for (i = 0; i < m; ++i) {
            shoulder_fk_result *r = res + i;
            if (valid && b.ok[i] != 0.0) {
                r->theta[0] = r->raw_theta[0] = b.theta[0][i];
                r->theta[1] = r->raw_theta[1] = b.theta[1][i];
                r->theta[2] = r->raw_theta[2] = b.theta[2][i];
                r->residual = b.residual[i];
                r->redundancy = b.redundancy[i];
                for (j = 0; j < 4; ++j) r->detectable[j] = b.detectable[j][i];
                st[i] = SHOULDER_OK;
            } else if (fabs(b.sin_angle[i]) >= SHOULDER_CIRCLE_SWITCH && b.reach[i] > 0.0
                       && valid_legs(rho + 4 * (start + i))) {
                /* the Cramer branch: the checks from the fast kernel's values (fk_closed's
                 * to rounding), not a second closed form (fast.screen's first_index) */
                shoulder_internal_first_pass f;
                f.theta[0] = b.theta[0][i];
                f.theta[1] = b.theta[1][i];
                f.theta[2] = b.theta[2][i];
                f.residual = b.residual[i];
                f.redundancy = b.redundancy[i];
                for (j = 0; j < 4; ++j) f.null[j] = b.null[j][i];
                f.reach = b.reach[i];
                f.disc = f.margin = 1.0;
                f.alt_margin[0] = b.alt[0][i];
                f.alt_margin[1] = b.alt[1][i];
                st[i] = shoulder_internal_fk_checks(c, rho + 4 * (start + i), sigma, factor,
                                                    half_range, &f, r);
                if (st[i] != SHOULDER_OK) ++bad;
            } else {
                st[i] = shoulder_internal_fk_core(c, rho + 4 * (start + i), sigma, factor,
                                                  half_range, r);
                if (st[i] != SHOULDER_OK) ++bad;
            }
        }
        if (!direct) sink(ctx, start, m, res, st);
    }
    return bad;
}

/* ---- The FK entry points of shoulder_kinematics.h: every call, single or batch, runs the
 * blocked loop above (so shoulder_kinematics.c never calls into this file: the API's
 * checks are below this file, the entry points above them). */

/* Where the batch loop's blocks go for shoulder_fk_batch_ex (each array may be NULL but
 * theta). */
typedef struct {
    double *theta, *residual, *redundancy, *raw_theta;
    int *status;
} batch_arrays;

static void to_arrays(void *ctx, size_t start, size_t m, const shoulder_fk_result *r,
                      const int *s)
{
    const batch_arrays *dst = ctx;
    size_t i;
    int k;
    for (i = 0; i < m; ++i) {
        const size_t j = start + i;
        for (k = 0; k < 3; ++k) dst->theta[3 * j + (size_t)k] = r[i].theta[k];
        if (dst->raw_theta) {
            for (k = 0; k < 3; ++k) dst->raw_theta[3 * j + (size_t)k] = r[i].raw_theta[k];
        }
        if (dst->residual) dst->residual[j] = r[i].residual;
        if (dst->redundancy) dst->redundancy[j] = r[i].redundancy;
        if (dst->status) dst->status[j] = s[i];
    }
}

/* One sample through the batch loop (fk_fast.c), so that a single call and a batch give the
 * same bits (the loop's atan2 is the vector libm's where it exists). */
static int fk_one(const shoulder_coefficients *c, const double rho[4], double sigma,
                  double factor, double half_range, shoulder_fk_result *out)
{
    shoulder_fk_result r;
    int status;
    shoulder_internal_fk_fast_batch(c, 1, rho, sigma, factor, half_range, &r, &status, NULL,
                                    NULL);
    *out = r;
    return status;
}

int shoulder_fk_full(const shoulder_coefficients *c, const double rho[4], double sigma,
                     double factor, double half_range, shoulder_fk_result *out)
{
    return fk_one(c, rho, sigma, factor, half_range, out);
}

int shoulder_fk_ex(const shoulder_coefficients *c, const double rho[4], double sigma,
                   double factor, double half_range, double theta[3], double *residual,
                   double *redundancy)
{
    shoulder_fk_result r;
    const int status = fk_one(c, rho, sigma, factor, half_range, &r);
    int k;
    for (k = 0; k < 3; ++k) theta[k] = r.theta[k];
    if (residual) *residual = r.residual;
    if (redundancy) *redundancy = r.redundancy;
    return status;
}

int shoulder_fk(const shoulder_coefficients *c, const double rho[4], double theta[3],
                double *residual)
{
    return shoulder_fk_ex(c, rho, SHOULDER_DEFAULT_SIGMA, SHOULDER_DEFAULT_FACTOR,
                          SHOULDER_DEFAULT_HALF_RANGE, theta, residual, NULL);
}

size_t shoulder_fk_batch_full(const shoulder_coefficients *c, size_t n, const double *rho,
                              double sigma, double factor, double half_range,
                              shoulder_fk_result *out, int *status)
{
    return shoulder_internal_fk_fast_batch(c, n, rho, sigma, factor, half_range, out, status,
                                           NULL, NULL);
}

size_t shoulder_fk_batch_ex(const shoulder_coefficients *c, size_t n, const double *rho,
                            double sigma, double factor, double half_range, double *theta,
                            double *residual, double *redundancy, double *raw_theta,
                            int *status)
{
    batch_arrays dst;
    dst.theta = theta;
    dst.residual = residual;
    dst.redundancy = redundancy;
    dst.raw_theta = raw_theta;
    dst.status = status;
    return shoulder_internal_fk_fast_batch(c, n, rho, sigma, factor, half_range, NULL, NULL,
                                           to_arrays,
                                           &dst);
}

size_t shoulder_fk_batch(const shoulder_coefficients *c, size_t n, const double *rho,
                         double *theta, double *residual, int *status)
{
    return shoulder_fk_batch_ex(c, n, rho, SHOULDER_DEFAULT_SIGMA, SHOULDER_DEFAULT_FACTOR,
                                SHOULDER_DEFAULT_HALF_RANGE, theta, residual, NULL, NULL,
                                status);
}
