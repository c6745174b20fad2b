/*
 * shoulder_kinematics.c: the public C99 API (hand-written): input checks, the status rules
 * of Shoulder.fk(method="closed"), the three-leg candidate selection and the batch loops,
 * over the generated kernels shoulder_gen_* (generated/shoulder_gen.c).
 */
#include "shoulder_kinematics.h"

#include <math.h>

/* The first status of the input checks (NaN/inf before non-positive), or SHOULDER_OK. */
static int check_legs(const double rho[4], int excluded_leg)
{
    int k;
    for (k = 0; k < 4; ++k) {
        if (k != excluded_leg && !isfinite(rho[k])) {
            return SHOULDER_NON_FINITE;
        }
    }
    for (k = 0; k < 4; ++k) {
        if (k != excluded_leg && !(rho[k] > 0.0)) {
            return SHOULDER_NON_POSITIVE;
        }
    }
    return SHOULDER_OK;
}

static void set_nan(double *x, size_t n)
{
    size_t k;
    for (k = 0; k < n; ++k) {
        x[k] = NAN;
    }
}

void shoulder_ik(const shoulder_coefficients *c, const double theta[3], double rho[4])
{
    shoulder_gen_ik(c, theta, rho);
}

void shoulder_ik_jacobian(const shoulder_coefficients *c, const double theta[3], double jac[12])
{
    shoulder_gen_ik_jacobian(c, theta, jac);
}

/* Shoulder.fk(method="closed", refine=False) check for check; raw (or NULL) gets the angles. */
static int fk_core(const shoulder_coefficients *c, const double rho[4], double sigma,
                   double factor, double half_range, double theta[3], double *raw,
                   double *residual, double *redundancy)
{
    double th[3], det, res, red, branch, reach, sin_angle, disc, margin;
    int status = check_legs(rho, -1);
    int k;
    if (status != SHOULDER_OK) {
        set_nan(theta, 3);
        if (raw) set_nan(raw, 3);
        if (residual) *residual = NAN;
        if (redundancy) *redundancy = NAN;
        return status;
    }
    shoulder_gen_fk_closed(c, rho, th, &det, &res, &red, &branch, &reach, &sin_angle, &disc,
                           &margin);
    (void)det;
    (void)branch;
    (void)sin_angle;
    if (!(reach > 0.0) || !(disc >= 0.0) || !isfinite(th[0]) || !isfinite(th[1])
        || !isfinite(th[2])) {
        status = SHOULDER_UNREACHABLE;
    } else if (margin < 2.0 * factor * sigma) {
        status = SHOULDER_SINGULAR;
    } else if (!(fabs(red) <= factor * sigma)) {
        status = SHOULDER_INCONSISTENT;
    } else {
        for (k = 0; k < 3; ++k) {
            if (fabs(th[k]) > half_range + SHOULDER_WORKSPACE_TOL) {
                status = SHOULDER_OUT_OF_WORKSPACE;
            }
        }
    }
    for (k = 0; k < 3; ++k) {
        if (raw) raw[k] = th[k];
        theta[k] = status == SHOULDER_OK ? th[k] : NAN;
    }
    if (residual) *residual = res;
    if (redundancy) *redundancy = red;
    return status;
}

int shoulder_fk_ex(const shoulder_coefficients *c, const double rho[4], double sigma,
                   double factor, double half_range, double theta[3], double *residual,
                   double *redundancy)
{
    return fk_core(c, rho, sigma, factor, half_range, theta, NULL, residual, redundancy);
}

int shoulder_fk(const shoulder_coefficients *c, const double rho[4], double theta[3],
                double *residual)
{
    return fk_core(c, rho, SHOULDER_DEFAULT_SIGMA, SHOULDER_DEFAULT_FACTOR,
                   SHOULDER_DEFAULT_HALF_RANGE, theta, NULL, residual, NULL);
}

int shoulder_fk_jacobian(const shoulder_coefficients *c, const double rho[4], double jac[12])
{
    int status = check_legs(rho, -1);
    int k;
    if (status == SHOULDER_OK) {
        shoulder_gen_fk_jacobian(c, rho, jac);
        for (k = 0; k < 12; ++k) {
            if (!isfinite(jac[k])) {
                status = SHOULDER_UNREACHABLE;
            }
        }
    }
    if (status != SHOULDER_OK) {
        set_nan(jac, 12);
    }
    return status;
}

size_t shoulder_fk_batch_ex(const shoulder_coefficients *c, size_t n, const double *rho,
                            double sigma, double factor, double half_range, double *theta,
                            double *residual, double *redundancy, double *raw_theta,
                            int *status)
{
    size_t i, bad = 0;
    for (i = 0; i < n; ++i) {
        const int s = fk_core(c, rho + 4 * i, sigma, factor, half_range, theta + 3 * i,
                              raw_theta ? raw_theta + 3 * i : NULL,
                              residual ? residual + i : NULL,
                              redundancy ? redundancy + i : NULL);
        if (status) status[i] = s;
        if (s != SHOULDER_OK) ++bad;
    }
    return bad;
}

size_t shoulder_fk_batch(const shoulder_coefficients *c, size_t n, const double *rho,
                         double *theta, double *residual, int *status)
{
    return shoulder_fk_batch_ex(c, n, rho, SHOULDER_DEFAULT_SIGMA, SHOULDER_DEFAULT_FACTOR,
                                SHOULDER_DEFAULT_HALF_RANGE, theta, residual, NULL, NULL,
                                status);
}

/* The generated kernels of one excluded leg (0..3): closed-form candidates, Newton step. */
typedef void (*candidates_fn)(const shoulder_coefficients *, const double *, double *,
                              double *);
typedef void (*step_fn)(const shoulder_coefficients *, const double *, const double *,
                        double *, double *, double *);
static const candidates_fn CANDIDATES[4] = {
    shoulder_gen_fk_three_candidates_0, shoulder_gen_fk_three_candidates_1,
    shoulder_gen_fk_three_candidates_2, shoulder_gen_fk_three_candidates_3};
static const step_fn STEPS[4] = {shoulder_gen_fk_three_step_0, shoulder_gen_fk_three_step_1,
                                 shoulder_gen_fk_three_step_2, shoulder_gen_fk_three_step_3};

/* Seeds per sample: the four closed-form candidates and theta0 (forward.M). */
#define THREE_SEEDS 5

static int all_finite3(const double x[3])
{
    return isfinite(x[0]) && isfinite(x[1]) && isfinite(x[2]);
}

/* Polish th[3] by Newton on the three legs (at most SHOULDER_THREE_MAX_ITER steps, until
 * every |step| < SHOULDER_THREE_STEP_TOL; a step above SHOULDER_THREE_MAX_STEP abandons
 * the seed); spread[3] gets sqrt(diag (J3^T J3)^-1) at the
 * final pose (at the last pose tried if not converged).  Returns 1 if converged; th is then
 * the polished pose, else it is left at the seed (forward.three_leg_candidates). */
static int polish(const shoulder_coefficients *c, const double rho[4], int excluded_leg,
                  double th[3], double spread[3])
{
    double x[3], step[3], res[3];
    int it, i;
    for (i = 0; i < 3; ++i) {
        x[i] = th[i];
        spread[i] = NAN;
    }
    if (!all_finite3(x)) return 0;
    for (it = 0; it < SHOULDER_THREE_MAX_ITER; ++it) {
        double big = 0.0;
        STEPS[excluded_leg](c, rho, x, step, res, spread);
        for (i = 0; i < 3; ++i) {
            if (!(fabs(step[i]) <= SHOULDER_THREE_MAX_STEP)) return 0; /* and finite */
        }
        for (i = 0; i < 3; ++i) {
            x[i] += step[i];
            big = fabs(step[i]) > big ? fabs(step[i]) : big;
        }
        if (big < SHOULDER_THREE_STEP_TOL) {
            if (!all_finite3(x)) return 0;
            STEPS[excluded_leg](c, rho, x, step, res, spread);
            for (i = 0; i < 3; ++i) th[i] = x[i];
            return 1;
        }
    }
    return 0;
}

static int within(const double a[3], const double b[3], const double tol[3], double extra)
{
    int i;
    for (i = 0; i < 3; ++i) {
        if (!(fabs(a[i] - b[i]) <= tol[i] + extra)) return 0;
    }
    return 1;
}

int shoulder_fk_three_ex(const shoulder_coefficients *c, const double rho[4], int excluded_leg,
                         const double theta0[3], double sigma, double factor, double half_range,
                         double theta[3], double *residual, double *redundancy)
{
    double t0[3], args[24], disc[8], th[THREE_SEEDS][3], spread[THREE_SEEDS][3];
    double radius[THREE_SEEDS][3], dist[THREE_SEEDS], best[3], sq = 0.0, res4, red, legs[4];
    const double zero[3] = {0.0, 0.0, 0.0};
    int real[THREE_SEEDS], conv[THREE_SEEDS], counted[THREE_SEEDS], plaus[THREE_SEEDS];
    int status, i, j, k, count = 0, pick = -1, ill = 0, merging = 0, found = 0, unresolved = 0;
    for (i = 0; i < 3; ++i) t0[i] = theta0[i]; /* theta0 may alias theta */
    set_nan(theta, 3);
    if (residual) *residual = NAN;
    if (redundancy) *redundancy = NAN;
    if (excluded_leg < 0 || excluded_leg > 3) {
        return SHOULDER_INVALID_ARGUMENT;
    }
    status = check_legs(rho, excluded_leg); /* the excluded sensor is known bad */
    if (status == SHOULDER_OK && !all_finite3(t0)) {
        status = SHOULDER_NON_FINITE;
    }
    if (status != SHOULDER_OK) {
        return status;
    }
    /* every solution: the closed-form candidates and theta0, each polished */
    CANDIDATES[excluded_leg](c, rho, args, disc);
    for (j = 0; j < THREE_SEEDS; ++j) {
        for (i = 0; i < 3; ++i) {
            th[j][i] = j < 4 ? atan2(args[6 * j + 2 * i], args[6 * j + 2 * i + 1]) : t0[i];
        }
        real[j] = j < 4 && disc[2 * j] >= 0.0 && disc[2 * j + 1] >= 0.0;
        conv[j] = polish(c, rho, excluded_leg, th[j], spread[j]);
        counted[j] = all_finite3(th[j]) && (conv[j] || real[j]);
        for (i = 0; i < 3; ++i) {
            const double r = factor * sigma * spread[j][i];
            radius[j][i] = isfinite(r) ? r : INFINITY;
        }
    }
    /* a complex-seeded candidate that reached a pose another one has is the same pose */
    for (j = 0; j < THREE_SEEDS; ++j) {
        if (real[j]) continue;
        for (k = 0; k < THREE_SEEDS; ++k) {
            if (k != j && counted[k] && (real[k] || k < j)
                && within(th[j], th[k], zero, SHOULDER_THREE_SAME_TOL)) {
                counted[j] = 0;
            }
        }
    }
    /* plausible: within THREE_THETA0_TOL + factor * sigma * spread of theta0 */
    for (j = 0; j < THREE_SEEDS; ++j) {
        dist[j] = INFINITY;
        if (counted[j]) {
            dist[j] = 0.0;
            for (i = 0; i < 3; ++i) {
                const double g = fabs(th[j][i] - t0[i]);
                dist[j] = g > dist[j] ? g : dist[j];
            }
        }
        plaus[j] = counted[j] && within(th[j], t0, radius[j], SHOULDER_THREE_THETA0_TOL);
        count += plaus[j];
        found += counted[j];
        /* a complex seed whose polish failed near theta0: a pair that may be real there */
        if (j < 4 && !real[j] && !conv[j]
            && within(th[j], t0, zero, 2.0 * SHOULDER_THREE_THETA0_TOL)) {
            unresolved = 1;
        }
    }
    for (j = 0; j < THREE_SEEDS; ++j) { /* the nearest plausible, else the nearest converged */
        if (count > 0 ? plaus[j] : conv[j]) {
            if (pick < 0 || dist[j] < dist[pick]) pick = j;
        }
    }
    if (pick < 0 || (count == 0 && !conv[pick])) {
        for (i = 0; i < 3; ++i) best[i] = NAN;
    } else {
        for (i = 0; i < 3; ++i) best[i] = th[pick][i];
    }
    if (count > 0) {
        for (i = 0; i < 3; ++i) {
            if (!(radius[pick][i] <= SHOULDER_THREE_THETA0_TOL)) ill = 1;
        }
        for (j = 0; j < THREE_SEEDS; ++j) {
            double both[3];
            for (i = 0; i < 3; ++i) both[i] = radius[pick][i] + radius[j][i];
            if (j != pick && counted[j] && within(th[j], best, both, 0.0)) merging = 1;
        }
    }
    shoulder_gen_leg_check(c, rho, best, &res4, &red, legs);
    (void)res4;
    for (i = 0; i < 4; ++i) {
        if (i != excluded_leg) sq += legs[i] * legs[i];
    }
    if (residual) *residual = sqrt(sq / 3.0);
    if (redundancy) *redundancy = red;
    /* real solutions are even in number (eight complex, conjugate pairs): an odd count means
     * one was missed, perhaps the truth */
    /* ... or the chosen one was reached only from a complex seed or theta0 (not resolved by
     * the closed form: its partner may be missing) */
    if (count >= 2 || ill || merging
        || (count > 0 && (found % 2 == 1 || unresolved || !real[pick]))) {
        status = SHOULDER_SINGULAR;
    } else if (count == 1 && !conv[pick]) {
        status = SHOULDER_NOT_CONVERGED;
    } else if (count == 0) {
        status = SHOULDER_WRONG_BRANCH;
    } else if (!(sqrt(sq / 3.0) <= factor * sigma)) {
        status = SHOULDER_NOT_CONVERGED;
    } else {
        for (i = 0; i < 3; ++i) {
            if (fabs(best[i]) > half_range + SHOULDER_WORKSPACE_TOL) {
                status = SHOULDER_OUT_OF_WORKSPACE;
            }
        }
    }
    if (status == SHOULDER_OK) {
        for (i = 0; i < 3; ++i) theta[i] = best[i];
    }
    return status;
}

int shoulder_fk_three(const shoulder_coefficients *c, const double rho[4], int excluded_leg,
                      const double theta0[3], double theta[3])
{
    return shoulder_fk_three_ex(c, rho, excluded_leg, theta0, SHOULDER_DEFAULT_SIGMA,
                                SHOULDER_DEFAULT_FACTOR, SHOULDER_DEFAULT_HALF_RANGE, theta,
                                NULL, NULL);
}

void shoulder_ik_batch(const shoulder_coefficients *c, size_t n, const double *theta,
                       double *rho)
{
    size_t i;
    for (i = 0; i < n; ++i) {
        shoulder_gen_ik(c, theta + 3 * i, rho + 4 * i);
    }
}

void shoulder_ik_jacobian_batch(const shoulder_coefficients *c, size_t n, const double *theta,
                                double *jac)
{
    size_t i;
    for (i = 0; i < n; ++i) {
        shoulder_gen_ik_jacobian(c, theta + 3 * i, jac + 12 * i);
    }
}

size_t shoulder_fk_jacobian_batch(const shoulder_coefficients *c, size_t n, const double *rho,
                                  double *jac, int *status)
{
    size_t i, bad = 0;
    for (i = 0; i < n; ++i) {
        const int s = shoulder_fk_jacobian(c, rho + 4 * i, jac + 12 * i);
        if (status) status[i] = s;
        if (s != SHOULDER_OK) ++bad;
    }
    return bad;
}

size_t shoulder_fk_three_batch_ex(const shoulder_coefficients *c, size_t n, const double *rho,
                                  int excluded_leg, const double *theta0, double sigma,
                                  double factor, double half_range, double *theta,
                                  double *residual, double *redundancy, int *status)
{
    size_t i, bad = 0;
    for (i = 0; i < n; ++i) {
        const int s = shoulder_fk_three_ex(c, rho + 4 * i, excluded_leg, theta0 + 3 * i, sigma,
                                           factor, half_range, theta + 3 * i,
                                           residual ? residual + i : NULL,
                                           redundancy ? redundancy + i : NULL);
        if (status) status[i] = s;
        if (s != SHOULDER_OK) ++bad;
    }
    return bad;
}
