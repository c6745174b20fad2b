/* General four-leg model FK in C99; see legmodel.h. */
#include "legmodel.h"

#include <math.h>
#include <string.h>

void shoulder_legmodel_init(shoulder_legmodel *m, const double parameters[28])
{
    double c[7];
    memmove(m->model, parameters, sizeof m->model); /* parameters may be m->model */
    shoulder_gen_legmodel_nearest_coefficients(m->model, c);
    m->seed.A = c[0];
    m->seed.B = c[1];
    m->seed.C = c[2];
    m->seed.D = c[3];
    m->seed.E = c[4];
    m->seed.F = c[5];
    m->seed.G = c[6];
}

void shoulder_legmodel_ik(const shoulder_legmodel *m, const double theta[3], double rho[4])
{
    const double th[3] = {theta[0], theta[1], theta[2]}; /* rho may overlap theta */
    shoulder_gen_legmodel_ik(m->model, th, rho);
}

void shoulder_legmodel_ik_jacobian(const shoulder_legmodel *m, const double theta[3],
                                   double jac[12])
{
    const double th[3] = {theta[0], theta[1], theta[2]}; /* jac may overlap theta */
    shoulder_gen_legmodel_ik_jacobian(m->model, th, jac);
}

/* 1 if sigma, factor and half_range are each finite and > 0 (else the call is
 * SHOULDER_INVALID_ARGUMENT), the rule of valid_checks in shoulder_kinematics.c. */
static int valid_checks(double sigma, double factor, double half_range)
{
    return sigma > 0.0 && isfinite(sigma) && factor > 0.0 && isfinite(factor)
           && half_range > 0.0 && isfinite(half_range);
}

/* N = J^T J (3x3) and g = J^T r of the 4x3 Jacobian jac and residuals r. */
void shoulder_legmodel_normal_equations_(const double jac[12], const double r[4], double N[9], double g[3])
{
    int i, j, k;
    for (i = 0; i < 3; ++i) {
        g[i] = 0.0;
        for (j = 0; j < 3; ++j) {
            N[3 * i + j] = 0.0;
        }
    }
    for (k = 0; k < 4; ++k) {
        for (i = 0; i < 3; ++i) {
            g[i] += jac[3 * k + i] * r[k];
            for (j = 0; j < 3; ++j) {
                N[3 * i + j] += jac[3 * k + i] * jac[3 * k + j];
            }
        }
    }
}

static double det3(const double a[9])
{
    return a[0] * (a[4] * a[8] - a[5] * a[7]) - a[1] * (a[3] * a[8] - a[5] * a[6])
           + a[2] * (a[3] * a[7] - a[4] * a[6]);
}

/* Solve N x = g (3x3) by Gaussian elimination with partial pivoting. */
static void solve3(const double N[9], const double g[3], double x[3])
{
    double a[3][4];
    int i, j, k;
    for (i = 0; i < 3; ++i) {
        for (j = 0; j < 3; ++j) {
            a[i][j] = N[3 * i + j];
        }
        a[i][3] = g[i];
    }
    for (k = 0; k < 3; ++k) {
        int p = k;
        for (i = k + 1; i < 3; ++i) {
            if (fabs(a[i][k]) > fabs(a[p][k])) {
                p = i;
            }
        }
        if (p != k) {
            for (j = 0; j < 4; ++j) {
                const double t = a[k][j];
                a[k][j] = a[p][j];
                a[p][j] = t;
            }
        }
        for (i = k + 1; i < 3; ++i) {
            const double f = a[i][k] / a[k][k];
            for (j = k; j < 4; ++j) {
                a[i][j] -= f * a[k][j];
            }
        }
    }
    for (i = 2; i >= 0; --i) {
        double s = a[i][3];
        for (j = i + 1; j < 3; ++j) {
            s -= a[i][j] * x[j];
        }
        x[i] = s / a[i][i];
    }
}

/* Smallest / largest eigenvalue of a symmetric 3x3 (closed form, trigonometric). */
double shoulder_legmodel_rcond_sym3_(const double a[9])
{
    const double pi = 3.14159265358979323846;
    const double p1 = a[1] * a[1] + a[2] * a[2] + a[5] * a[5];
    const double q = (a[0] + a[4] + a[8]) / 3.0;
    double p2, p, b[9], r, phi, e1, e3;
    int k;
    if (p1 == 0.0) {
        double lo = a[0], hi = a[0];
        if (a[4] < lo) lo = a[4];
        if (a[8] < lo) lo = a[8];
        if (a[4] > hi) hi = a[4];
        if (a[8] > hi) hi = a[8];
        return hi > 0.0 ? lo / hi : 0.0;
    }
    p2 = (a[0] - q) * (a[0] - q) + (a[4] - q) * (a[4] - q) + (a[8] - q) * (a[8] - q) + 2.0 * p1;
    p = sqrt(p2 / 6.0);
    for (k = 0; k < 9; ++k) {
        b[k] = (a[k] - ((k % 4 == 0) ? q : 0.0)) / p;
    }
    r = det3(b) / 2.0;
    phi = r <= -1.0 ? pi / 3.0 : (r >= 1.0 ? 0.0 : acos(r) / 3.0);
    e1 = q + 2.0 * p * cos(phi);
    e3 = q + 2.0 * p * cos(phi + 2.0 * pi / 3.0);
    return e1 > 0.0 ? e3 / e1 : 0.0;
}

static int all_finite(const double *x, int n)
{
    int k;
    for (k = 0; k < n; ++k) {
        if (!isfinite(x[k])) {
            return 0;
        }
    }
    return 1;
}

/* Gauss-Newton from theta (updated in place); returns 1 when converged. */
int shoulder_legmodel_gauss_newton_(const shoulder_legmodel *m, const double rho[4], double theta[3])
{
    double r[4], jac[12], N[9], g[3], step[3];
    int it, k;
    for (it = 0; it < SHOULDER_LEGMODEL_MAX_ITER; ++it) {
        double scale;
        int small = 1;
        shoulder_gen_legmodel_ik(m->model, theta, r);
        shoulder_gen_legmodel_ik_jacobian(m->model, theta, jac);
        for (k = 0; k < 4; ++k) {
            r[k] = rho[k] - r[k];
        }
        shoulder_legmodel_normal_equations_(jac, r, N, g);
        if (!all_finite(N, 9) || !all_finite(g, 3)) {
            return 0;
        }
        scale = (N[0] + N[4] + N[8]) / 3.0;
        if (!(det3(N) > 1e-15 * scale * scale * scale)) {
            return 0;
        }
        solve3(N, g, step);
        for (k = 0; k < 3; ++k) {
            theta[k] += step[k];
            if (!(fabs(step[k]) <= SHOULDER_LEGMODEL_STEP_TOL)) {
                small = 0;
            }
        }
        if (!all_finite(theta, 3)) {
            return 0;
        }
        if (small) {
            return 1;
        }
    }
    return 0;
}

int shoulder_legmodel_fk(const shoulder_legmodel *m, const double rho_in[4],
                         const double *theta0, double sigma, double factor, double half_range,
                         double theta[3], double *raw, double *residual, double *redundancy)
{
    const double *offset = m->model + 24;
    double rho[4], t0[3], th[3], res, red, legres[4], null[4], jac[12], N[9], g[3];
    double zero[4] = {0.0, 0.0, 0.0, 0.0};
    int seed_bad = 0, ambiguous = 0, conv, explains, k;
    int status = SHOULDER_OK;
    /* inputs copied first: the outputs may overlap rho_in and theta0 (in place) */
    for (k = 0; k < 4; ++k) {
        rho[k] = rho_in[k];
    }
    for (k = 0; k < 3; ++k) {
        t0[k] = theta0 ? theta0[k] : 0.0;
    }
    if (!valid_checks(sigma, factor, half_range)) {
        status = SHOULDER_INVALID_ARGUMENT;
    }
    for (k = 0; status == SHOULDER_OK && k < 4; ++k) {
        if (!isfinite(rho[k])) {
            status = SHOULDER_NON_FINITE;
            break;
        }
    }
    if (status == SHOULDER_OK) {
        for (k = 0; k < 4; ++k) {
            if (!(rho[k] - offset[k] > 0.0)) {
                status = SHOULDER_NON_POSITIVE;
            }
        }
    }
    if (status != SHOULDER_OK) {
        for (k = 0; k < 3; ++k) {
            theta[k] = NAN;
            if (raw) raw[k] = NAN;
        }
        if (residual) *residual = NAN;
        if (redundancy) *redundancy = NAN;
        return status;
    }
    if (theta0 == NULL) {
        double eff[4], det, cres, cred, branch, reach, sin_angle, disc, margin, cnull[4];
        double alt_margin[2];
        for (k = 0; k < 4; ++k) {
            eff[k] = rho[k] - offset[k];
        }
        shoulder_gen_fk_closed(&m->seed, eff, th, &det, &cres, &cred, &branch, &reach,
                               &sin_angle, &disc, &margin, cnull, alt_margin);
        (void)det;
        (void)cres;
        (void)cred;
        (void)branch;
        (void)sin_angle;
        seed_bad = !(reach > 0.0) || !(disc >= 0.0) || !all_finite(th, 3);
        if (seed_bad) {
            th[0] = th[1] = th[2] = 0.0;
        }
        ambiguous = margin < 2.0 * factor * sigma;
    } else {
        for (k = 0; k < 3; ++k) {
            th[k] = t0[k];
        }
    }
    conv = shoulder_legmodel_gauss_newton_(m, rho, th);
    shoulder_gen_legmodel_leg_check(m->model, rho, th, &res, &red, legres, null);
    shoulder_gen_legmodel_ik_jacobian(m->model, th, jac);
    shoulder_legmodel_normal_equations_(jac, zero, N, g);
    {
        const double e2 = 4.0 * res * res - red * red;
        const double explained = sqrt(e2 > 0.0 ? e2 : 0.0);
        const double rc = all_finite(N, 9) ? shoulder_legmodel_rcond_sym3_(N) : 0.0;
        explains = conv && explained <= SHOULDER_ACCEPT_FACTOR * sigma;
        if (seed_bad && !explains) {
            status = SHOULDER_UNREACHABLE;
        } else if (ambiguous || !(rc >= SHOULDER_LEGMODEL_RCOND_MIN)) {
            status = SHOULDER_SINGULAR;
        } else if (!conv) {
            status = SHOULDER_NOT_CONVERGED; /* before INCONSISTENT, as in Shoulder.fk */
        } else if (!(fabs(red) <= factor * sigma)) {
            status = SHOULDER_INCONSISTENT;
        } else if (!explains) {
            status = SHOULDER_NOT_CONVERGED;
        } else {
            for (k = 0; k < 3; ++k) {
                if (!(fabs(th[k]) <= half_range + SHOULDER_WORKSPACE_TOL)) {
                    status = SHOULDER_OUT_OF_WORKSPACE;
                }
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

size_t shoulder_legmodel_fk_batch(const shoulder_legmodel *m, size_t n, const double *rho,
                                  const double *theta0, double sigma, double factor,
                                  double half_range, double *theta, double *raw,
                                  double *residual, double *redundancy, int *status)
{
    size_t i, bad = 0;
    for (i = 0; i < n; ++i) {
        const int s = shoulder_legmodel_fk(m, rho + 4 * i, theta0 ? theta0 + 3 * i : NULL,
                                           sigma, factor, half_range, theta + 3 * i,
                                           raw ? raw + 3 * i : NULL,
                                           residual ? residual + i : NULL,
                                           redundancy ? redundancy + i : NULL);
        if (status) status[i] = s;
        if (s != SHOULDER_OK) ++bad;
    }
    return bad;
}
