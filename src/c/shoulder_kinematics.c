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

/* J^T J (3x3) of the 4x3 leg Jacobian jac. */
static void normal_matrix(const double jac[12], double jtj[9])
{
    int i, j, k;
    for (i = 0; i < 3; ++i) {
        for (j = 0; j < 3; ++j) {
            double s = 0.0;
            for (k = 0; k < 4; ++k) s += jac[3 * k + i] * jac[3 * k + j];
            jtj[3 * i + j] = s;
        }
    }
}

/* Gauss-Newton on rho - ik(theta) from th (updated in place), as forward.refine: at most
 * SHOULDER_REFINE_MAX_ITER steps, converged when every |step| < SHOULDER_REFINE_STEP_TOL.
 * Returns 1 if converged; stops (0) at a non-finite step. */
static int gauss_newton(const shoulder_coefficients *c, const double rho[4], double th[3])
{
    double rho_hat[4], jac[12], jtj[9], jtr[3], step[3];
    int it, i, k;
    if (!isfinite(th[0]) || !isfinite(th[1]) || !isfinite(th[2])) return 0;
    for (it = 0; it < SHOULDER_REFINE_MAX_ITER; ++it) {
        double big = 0.0;
        shoulder_gen_ik(c, th, rho_hat);
        shoulder_gen_ik_jacobian(c, th, jac);
        normal_matrix(jac, jtj);
        for (i = 0; i < 3; ++i) {
            double s = 0.0;
            for (k = 0; k < 4; ++k) s += jac[3 * k + i] * (rho[k] - rho_hat[k]);
            jtr[i] = s;
        }
        solve3(jtj, jtr, step);
        if (!isfinite(step[0]) || !isfinite(step[1]) || !isfinite(step[2])) return 0;
        for (i = 0; i < 3; ++i) {
            th[i] += step[i];
            big = fmax(big, fabs(step[i]));
        }
        if (big < SHOULDER_REFINE_STEP_TOL) return 1;
    }
    return 0;
}

/* |r - (n.r) n| (m) from the RMS residual and the redundancy n.r (strategies._explained). */
static double explained(double residual, double redundancy)
{
    const double e = 4.0 * residual * residual - redundancy * redundancy;
    return sqrt(e > 0.0 ? e : 0.0);
}

/* A pose polished to the maximum likelihood, with its leg check. */
typedef struct {
    double theta[3], residual, redundancy, null[4];
    int converged;
} polished;

static void polish(const shoulder_coefficients *c, const double rho[4], const double start[3],
                   polished *p)
{
    double legs[4];
    int k;
    for (k = 0; k < 3; ++k) p->theta[k] = start[k];
    p->converged = gauss_newton(c, rho, p->theta);
    shoulder_gen_leg_check(c, rho, p->theta, &p->residual, &p->redundancy, legs, p->null);
}

/* A polished pose passes the acceptance test (strategies._ambiguous "passes"). */
static int accepted(const polished *p, double sigma, double factor)
{
    return p->converged && fabs(p->redundancy) <= factor * sigma
           && explained(p->residual, p->redundancy) <= SHOULDER_ACCEPT_FACTOR * sigma;
}

/* |J(theta) (other - theta)| / sigma. */
static double cramer_rao_distance(const shoulder_coefficients *c, const double theta[3],
                                  const double other[3], double sigma)
{
    double jac[12], s = 0.0;
    int i;
    shoulder_gen_ik_jacobian(c, theta, jac);
    for (i = 0; i < 4; ++i) {
        const double d = jac[3 * i] * (other[0] - theta[0]) + jac[3 * i + 1] * (other[1] - theta[1])
                         + jac[3 * i + 2] * (other[2] - theta[2]);
        s += d * d;
    }
    return sqrt(s) / sigma;
}

/* Beyond the workspace by more than the noise: |theta_i| > half_range + WORKSPACE_TOL +
 * (factor + SHOULDER_ACCEPT_FACTOR) sigma sqrt(CRLB_ii) for some i
 * (strategies._out_of_workspace). */
static int out_of_workspace(const shoulder_coefficients *c, const double th[3], double sigma,
                            double factor, double half_range)
{
    double jac[12], m[9], det;
    int k, beyond = 0;
    for (k = 0; k < 3; ++k) {
        if (fabs(th[k]) > half_range + SHOULDER_WORKSPACE_TOL) beyond = 1;
    }
    if (!beyond) return 0;
    shoulder_gen_ik_jacobian(c, th, jac);
    normal_matrix(jac, m);
    det = m[0] * (m[4] * m[8] - m[5] * m[7]) - m[1] * (m[3] * m[8] - m[5] * m[6])
          + m[2] * (m[3] * m[7] - m[4] * m[6]);
    {
        const double cof[3] = {m[4] * m[8] - m[5] * m[7], m[0] * m[8] - m[2] * m[6],
                               m[0] * m[4] - m[1] * m[3]};
        for (k = 0; k < 3; ++k) {
            const double margin = (factor + SHOULDER_ACCEPT_FACTOR) * sigma * sqrt(cof[k] / det);
            if (fabs(th[k]) > half_range + SHOULDER_WORKSPACE_TOL + margin) return 1;
        }
    }
    return 0;
}

/* Of the answer (th, res, red, null; in the pool if its |red| <= factor sigma) and the
 * accepted candidates cand[0..n) (each distinct from the answer), the one with the smallest
 * |redundancy| wins and replaces the answer; another, distinct one within
 * (SHOULDER_AMBIGUITY_FACTOR sigma)^2 of its squared redundancy: SHOULDER_SINGULAR. */
static int choose(const shoulder_coefficients *c, double sigma, double factor, double th[3],
                  double *res, double *red, double null[4], const polished *cand, int n)
{
    const double limit = (SHOULDER_AMBIGUITY_FACTOR * sigma) * (SHOULDER_AMBIGUITY_FACTOR * sigma);
    double r2[3];
    int in_pool[3], best = -1, k, j;
    r2[0] = (*red) * (*red);
    in_pool[0] = fabs(*red) <= factor * sigma;
    for (k = 0; k < n; ++k) {
        r2[k + 1] = cand[k].redundancy * cand[k].redundancy;
        in_pool[k + 1] = 1;
    }
    for (k = 0; k <= n; ++k) {
        if (in_pool[k] && (best < 0 || r2[k] < r2[best])) best = k;
    }
    for (k = 0; k <= n; ++k) {
        if (!in_pool[k] || k == best || !(r2[k] <= r2[best] + limit)) continue;
        if (k == 0 || best == 0
            || cramer_rao_distance(c, cand[best - 1].theta, cand[k - 1].theta, sigma)
                   > SHOULDER_DISTINCT_FACTOR) {
            return SHOULDER_SINGULAR;
        }
    }
    if (best > 0) {
        const polished *p = &cand[best - 1];
        for (j = 0; j < 3; ++j) th[j] = p->theta[j];
        for (j = 0; j < 4; ++j) null[j] = p->null[j];
        *res = p->residual;
        *red = p->redundancy;
    }
    return SHOULDER_OK;
}

/* Shoulder.fk(method="closed", refine=False), check for check (strategies.py).  rho is
 * copied before any output is written (out may overlap it). */
static int fk_core(const shoulder_coefficients *c, const double rho_in[4], double sigma,
                   double factor, double half_range, shoulder_fk_result *out)
{
    double rho[4], th[3], det, res, red, branch, reach, sin_angle, disc, margin, null[4];
    double alt_margin[2];
    int status;
    int k;
    copy_in(rho, rho_in, 4);
    status = valid_checks(sigma, factor, half_range) ? check_legs(rho, -1)
                                                       : SHOULDER_INVALID_ARGUMENT;
    if (status != SHOULDER_OK) {
        set_nan(out->theta, 3);
        set_nan(out->raw_theta, 3);
        set_nan(out->detectable, 4);
        out->residual = NAN;
        out->redundancy = NAN;
        return status;
    }
    shoulder_gen_fk_closed(c, rho, th, &det, &res, &red, &branch, &reach, &sin_angle, &disc,
                           &margin, null, alt_margin);
    (void)det;
    (void)branch;
    (void)sin_angle;
    for (k = 0; k < 3; ++k) out->raw_theta[k] = th[k];
    if (!(reach > 0.0) || !(disc >= 0.0) || !isfinite(th[0]) || !isfinite(th[1])
        || !isfinite(th[2])) {
        status = SHOULDER_UNREACHABLE;
    } else if (margin < 2.0 * factor * sigma) {
        status = SHOULDER_SINGULAR;
    }
    /* 1. within ACCEPT_FACTOR sigma of the maximum-likelihood pose, else polish */
    if (status == SHOULDER_OK && !(explained(res, red) <= SHOULDER_ACCEPT_FACTOR * sigma)) {
        polished p;
        polish(c, rho, th, &p);
        for (k = 0; k < 3; ++k) th[k] = p.theta[k];
        for (k = 0; k < 4; ++k) null[k] = p.null[k];
        res = p.residual;
        red = p.redundancy;
        if (!p.converged || !(explained(res, red) <= SHOULDER_ACCEPT_FACTOR * sigma)) {
            status = SHOULDER_NOT_CONVERGED;
        }
    }
    /* 2. ambiguity: a second, distinct pose near an alternative of the closed form
     *    (strategies._ambiguous, the same rule) */
    if (status == SHOULDER_OK && (alt_margin[0] < SHOULDER_ALT_SCREEN * sigma
                                  || alt_margin[1] < SHOULDER_ALT_SCREEN * sigma)) {
        double alt[6];
        polished cand[2];
        int n_cand = 0;
        shoulder_gen_fk_alternatives(c, rho, alt);
        for (k = 0; k < 2; ++k) {
            if (!(alt_margin[k] < SHOULDER_ALT_SCREEN * sigma) || !isfinite(alt[3 * k])
                || !isfinite(alt[3 * k + 1]) || !isfinite(alt[3 * k + 2])) {
                continue;
            }
            polish(c, rho, alt + 3 * k, &cand[n_cand]);
            if (accepted(&cand[n_cand], sigma, factor)
                && cramer_rao_distance(c, th, cand[n_cand].theta, sigma)
                       > SHOULDER_DISTINCT_FACTOR) {
                ++n_cand;
            }
        }
        if (n_cand > 0) {
            status = choose(c, sigma, factor, th, &res, &red, null, cand, n_cand);
        }
    }
    /* 3. consistency, 4. the workspace beyond the noise */
    if (status == SHOULDER_OK && !(fabs(red) <= factor * sigma)) {
        status = SHOULDER_INCONSISTENT;
    }
    if (status == SHOULDER_OK && out_of_workspace(c, th, sigma, factor, half_range)) {
        status = SHOULDER_OUT_OF_WORKSPACE;
    }
    for (k = 0; k < 3; ++k) out->theta[k] = status == SHOULDER_OK ? th[k] : NAN;
    for (k = 0; k < 4; ++k) {
        out->detectable[k] = status == SHOULDER_OK ? factor * sigma / fabs(null[k]) : NAN;
    }
    out->residual = res;
    out->redundancy = red;
    return status;
}

int shoulder_fk_full(const shoulder_coefficients *c, const double rho[4], double sigma,
                     double factor, double half_range, shoulder_fk_result *out)
{
    return fk_core(c, rho, sigma, factor, half_range, out);
}

int shoulder_fk_ex(const shoulder_coefficients *c, const double rho[4], double sigma,
                   double factor, double half_range, double theta[3], double *residual,
                   double *redundancy)
{
    shoulder_fk_result r;
    const int status = fk_core(c, rho, sigma, factor, half_range, &r);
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

size_t shoulder_fk_batch_full(const shoulder_coefficients *c, size_t n, const double *rho,
                              double sigma, double factor, double half_range,
                              shoulder_fk_result *out, int *status)
{
    size_t i, bad = 0;
    for (i = 0; i < n; ++i) {
        const int s = fk_core(c, rho + 4 * i, sigma, factor, half_range, out + i);
        if (status) status[i] = s;
        if (s != SHOULDER_OK) ++bad;
    }
    return bad;
}

size_t shoulder_fk_batch_ex(const shoulder_coefficients *c, size_t n, const double *rho,
                            double sigma, double factor, double half_range, double *theta,
                            double *residual, double *redundancy, double *raw_theta,
                            int *status)
{
    size_t i, bad = 0;
    int k;
    for (i = 0; i < n; ++i) {
        shoulder_fk_result r;
        const int s = fk_core(c, rho + 4 * i, sigma, factor, half_range, &r);
        for (k = 0; k < 3; ++k) theta[3 * i + (size_t)k] = r.theta[k];
        if (raw_theta) {
            for (k = 0; k < 3; ++k) raw_theta[3 * i + (size_t)k] = r.raw_theta[k];
        }
        if (residual) residual[i] = r.residual;
        if (redundancy) redundancy[i] = r.redundancy;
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
    double rho[4], theta0[3], th[3], share0, share1, sq = 0.0, res4, red, legs[4], null4[4];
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
    shoulder_gen_leg_check(c, rho, th, &res4, &red, legs, null4);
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
