/*
 * shoulder_kinematics.c: the public C99 API (hand-written): input checks, the status rules
 * of Shoulder.fk(method="closed"), the three-leg Newton solve and the batch loops, over the
 * generated kernels shoulder_gen_* (generated/shoulder_gen.c).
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

/* Copy n inputs to a local array first, so that an output may overlap them (in place). */
static void copy_in(double *dst, const double *src, int n)
{
    int k;
    for (k = 0; k < n; ++k) {
        dst[k] = src[k];
    }
}

/* 1 if sigma, factor and half_range are each finite and > 0 (else the call is
 * SHOULDER_INVALID_ARGUMENT: a NaN half_range would switch the workspace check off). */
static int valid_checks(double sigma, double factor, double half_range)
{
    return sigma > 0.0 && isfinite(sigma) && factor > 0.0 && isfinite(factor)
           && half_range > 0.0 && isfinite(half_range);
}

void shoulder_ik(const shoulder_coefficients *c, const double theta[3], double rho[4])
{
    double th[3];
    copy_in(th, theta, 3);
    shoulder_gen_ik(c, th, rho);
}

void shoulder_ik_jacobian(const shoulder_coefficients *c, const double theta[3], double jac[12])
{
    double th[3];
    copy_in(th, theta, 3);
    shoulder_gen_ik_jacobian(c, th, jac);
}

/* Shoulder.fk(method="closed", refine=False) check for check; raw (or NULL) gets the angles.
 * rho is copied before any output is written (theta, raw may overlap it). */
static int fk_core(const shoulder_coefficients *c, const double rho_in[4], double sigma,
                   double factor, double half_range, double theta[3], double *raw,
                   double *residual, double *redundancy)
{
    double rho[4], th[3], det, res, red, branch, reach, sin_angle, disc, margin;
    int status;
    int k;
    copy_in(rho, rho_in, 4);
    status = valid_checks(sigma, factor, half_range) ? check_legs(rho, -1)
                                                       : SHOULDER_INVALID_ARGUMENT;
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

int shoulder_fk_jacobian(const shoulder_coefficients *c, const double rho_in[4], double jac[12])
{
    double rho[4];
    int status, k;
    copy_in(rho, rho_in, 4);
    status = check_legs(rho, -1);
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

/* The four 3x3 minors of the leg Jacobian at theta: dets[k] = det(J without row k). */
static void three_leg_dets(const shoulder_coefficients *c, const double theta[3], double dets[4])
{
    double jac[12];
    int k;
    shoulder_gen_ik_jacobian(c, theta, jac);
    for (k = 0; k < 4; ++k) {
        const double *a = jac + 3 * (k == 0 ? 1 : 0);
        const double *b = jac + 3 * (k <= 1 ? 2 : 1);
        const double *d = jac + 3 * (k <= 2 ? 3 : 2);
        dets[k] = a[0] * (b[1] * d[2] - b[2] * d[1]) - a[1] * (b[0] * d[2] - b[2] * d[0])
                  + a[2] * (b[0] * d[1] - b[1] * d[0]);
    }
}

/* det J3 / sqrt(sum of the four dets^2): the signed share of the three legs without
 * excluded_leg in the 4-leg conditioning (forward.three_leg_share). */
static double three_leg_share(const shoulder_coefficients *c, const double theta[3],
                              int excluded_leg)
{
    double dets[4];
    three_leg_dets(c, theta, dets);
    return dets[excluded_leg]
           / sqrt(dets[0] * dets[0] + dets[1] * dets[1] + dets[2] * dets[2] + dets[3] * dets[3]);
}

/* The sign as numpy.sign: -1, 0, 1, NaN for NaN (so a NaN never matches). */
static double sign_of(double x)
{
    return x > 0.0 ? 1.0 : (x < 0.0 ? -1.0 : (x == 0.0 ? 0.0 : x));
}

/* Solve m x = b (3x3, row-major) by Gaussian elimination with partial pivoting. */
static void solve3(const double m_in[9], const double b_in[3], double x[3])
{
    double m[9], b[3];
    int i, j, k;
    for (i = 0; i < 9; ++i) m[i] = m_in[i];
    for (i = 0; i < 3; ++i) b[i] = b_in[i];
    for (k = 0; k < 3; ++k) {
        int p = k;
        for (i = k + 1; i < 3; ++i) {
            if (fabs(m[3 * i + k]) > fabs(m[3 * p + k])) p = i;
        }
        if (p != k) {
            double t;
            for (j = 0; j < 3; ++j) {
                t = m[3 * k + j];
                m[3 * k + j] = m[3 * p + j];
                m[3 * p + j] = t;
            }
            t = b[k];
            b[k] = b[p];
            b[p] = t;
        }
        for (i = k + 1; i < 3; ++i) {
            const double f = m[3 * i + k] / m[3 * k + k];
            for (j = k; j < 3; ++j) {
                m[3 * i + j] -= f * m[3 * k + j];
            }
            b[i] -= f * b[k];
        }
    }
    for (i = 2; i >= 0; --i) {
        double s = b[i];
        for (j = i + 1; j < 3; ++j) {
            s -= m[3 * i + j] * x[j];
        }
        x[i] = s / m[3 * i + i];
    }
}

/* Newton on the three legs without excluded_leg from theta0; returns 1 if converged. */
static int three_leg_newton(const shoulder_coefficients *c, const double rho[4],
                            int excluded_leg, const double theta0[3], double th[3])
{
    double jac[12], j3[9], rho_hat[4], r3[3], step[3];
    int it, i, j, r;
    for (i = 0; i < 3; ++i) th[i] = theta0[i];
    for (it = 0; it < SHOULDER_THREE_MAX_ITER; ++it) {
        double big = 0.0;
        shoulder_gen_ik(c, th, rho_hat);
        shoulder_gen_ik_jacobian(c, th, jac);
        for (i = 0, r = 0; i < 4; ++i) {
            if (i == excluded_leg) continue;
            r3[r] = rho[i] - rho_hat[i];
            for (j = 0; j < 3; ++j) j3[3 * r + j] = jac[3 * i + j];
            ++r;
        }
        solve3(j3, r3, step);
        if (!isfinite(step[0]) || !isfinite(step[1]) || !isfinite(step[2])) {
            return 0;
        }
        for (i = 0; i < 3; ++i) {
            th[i] += step[i];
            big = fmax(big, fabs(step[i]));
        }
        if (big < SHOULDER_THREE_STEP_TOL) {
            return isfinite(th[0]) && isfinite(th[1]) && isfinite(th[2]);
        }
    }
    return 0;
}

int shoulder_fk_three_ex(const shoulder_coefficients *c, const double rho_in[4],
                         int excluded_leg, const double theta0_in[3], double sigma,
                         double factor, double half_range, double theta[3], double *residual,
                         double *redundancy)
{
    double rho[4], theta0[3], th[3], share0, share1, sq = 0.0, res4, red, legs[4];
    int status, converged, singular, wrong = 0, i, k;
    /* Inputs first: theta may be theta0 (the warm start in place) or overlap rho. */
    copy_in(rho, rho_in, 4);
    copy_in(theta0, theta0_in, 3);
    set_nan(theta, 3);
    if (residual) *residual = NAN;
    if (redundancy) *redundancy = NAN;
    if (excluded_leg < 0 || excluded_leg > 3 || !valid_checks(sigma, factor, half_range)) {
        return SHOULDER_INVALID_ARGUMENT;
    }
    status = check_legs(rho, excluded_leg); /* the excluded sensor is known bad */
    if (status == SHOULDER_OK
        && (!isfinite(theta0[0]) || !isfinite(theta0[1]) || !isfinite(theta0[2]))) {
        status = SHOULDER_NON_FINITE;
    }
    if (status != SHOULDER_OK) {
        return status;
    }
    converged = three_leg_newton(c, rho, excluded_leg, theta0, th);
    share0 = three_leg_share(c, theta0, excluded_leg);
    share1 = converged ? three_leg_share(c, th, excluded_leg) : share0;
    singular = !(fabs(share0) >= SHOULDER_THREE_SHARE_MIN)
               || !(fabs(share1) >= SHOULDER_THREE_SHARE_MIN);
    for (i = 0; i < 3; ++i) {
        if (!(fabs(th[i] - theta0[i]) <= SHOULDER_THREE_MAX_JUMP)) wrong = 1;
    }
    for (k = 1; k < SHOULDER_THREE_PATH_POINTS - 1; ++k) {
        const double a = (double)k / (double)(SHOULDER_THREE_PATH_POINTS - 1);
        double p[3], sh;
        for (i = 0; i < 3; ++i) p[i] = theta0[i] + a * (th[i] - theta0[i]);
        sh = three_leg_share(c, p, excluded_leg);
        if (!(fabs(sh) >= SHOULDER_THREE_SHARE_MIN) || sign_of(sh) != sign_of(share0)) wrong = 1;
    }
    if (sign_of(share1) != sign_of(share0)) wrong = 1;
    shoulder_gen_leg_check(c, rho, th, &res4, &red, legs);
    (void)res4;
    for (i = 0; i < 4; ++i) {
        if (i != excluded_leg) sq += legs[i] * legs[i];
    }
    if (residual) *residual = sqrt(sq / 3.0);
    if (redundancy) *redundancy = red;
    if (!(fabs(share0) >= SHOULDER_THREE_SHARE_MIN)) {
        status = SHOULDER_SINGULAR;
    } else if (!converged) {
        status = SHOULDER_NOT_CONVERGED;
    } else if (singular) {
        status = SHOULDER_SINGULAR;
    } else if (wrong) {
        status = SHOULDER_WRONG_BRANCH;
    } else if (!(sqrt(sq / 3.0) <= factor * sigma)) {
        status = SHOULDER_NOT_CONVERGED;
    } else {
        for (i = 0; i < 3; ++i) {
            if (fabs(th[i]) > half_range + SHOULDER_WORKSPACE_TOL) {
                status = SHOULDER_OUT_OF_WORKSPACE;
            }
        }
    }
    if (status == SHOULDER_OK) {
        for (i = 0; i < 3; ++i) theta[i] = th[i];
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

/* The batches whose output rows are wider than their input rows (ik, ik_jacobian,
 * fk_jacobian) run from the last sample to the first: with the output at the input's
 * address, sample i's output then only covers input rows already read (j >= i). */
void shoulder_ik_batch(const shoulder_coefficients *c, size_t n, const double *theta,
                       double *rho)
{
    size_t i;
    for (i = n; i-- > 0;) {
        shoulder_ik(c, theta + 3 * i, rho + 4 * i);
    }
}

void shoulder_ik_jacobian_batch(const shoulder_coefficients *c, size_t n, const double *theta,
                                double *jac)
{
    size_t i;
    for (i = n; i-- > 0;) {
        shoulder_ik_jacobian(c, theta + 3 * i, jac + 12 * i);
    }
}

size_t shoulder_fk_jacobian_batch(const shoulder_coefficients *c, size_t n, const double *rho,
                                  double *jac, int *status)
{
    size_t i, bad = 0;
    for (i = n; i-- > 0;) {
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
