/*
 * general_three.c: three-leg forward kinematics of a general leg model (hand-written), the
 * twin of Python's forward.three_legs with a model: the general model's seeds, Newton step,
 * workspace-search residual and leg check over the generated kernels shoulder_gen_legmodel_*
 * and shoulder_gen_fk_three_*, the selection rule of shoulder_kinematics.c
 * (shoulder_internal_three, shared with the symmetric model's shoulder_fk_three_tol).
 */
#include "general_three.h"

#include <math.h>

#include "fk_internal.h"

static void set_nan(double *x, size_t n)
{
    size_t k;
    for (k = 0; k < n; ++k) {
        x[k] = NAN;
    }
}

/* The legs of the seed model that match the general model's squared legs to first order
 * at theta (generated legmodel_three_seed_legs). */
static void general_seed_legs(const void *ctx, const double rho[4], const double theta[3],
                              double rho_seed[4])
{
    const shoulder_legmodel *m = (const shoulder_legmodel *)ctx;
    shoulder_gen_legmodel_three_seed_legs(m->model, &m->seed, rho, theta, rho_seed);
}

/* The eight closed-form seeds of a general model (forward.three_leg_seeds with a model):
 * the seed model's candidates at rho - o, then each re-solved at the seed model's legs
 * corrected at it from the general model's squared legs. */
static void general_seeds(const void *ctx, const double rho[4], int excluded_leg,
                          double th[][3], int real[])
{
    const shoulder_legmodel *m = (const shoulder_legmodel *)ctx;
    double base[4];
    int i;
    for (i = 0; i < 4; ++i) base[i] = rho[i] - m->model[24 + i];
    shoulder_internal_three_seeds(&m->seed, base, general_seed_legs, ctx, rho, excluded_leg,
                                  th, real);
}

/* The general model's three used legs: rho - ik (m) r[3] and the Jacobian J[3][3] (m/rad)
 * at theta (forward.legmodel_residual); returns |r|^2. */
static double general_residual(const void *ctx, const double rho[4], int excluded_leg,
                               const double theta[3], double r[3], double J[3][3])
{
    const shoulder_legmodel *m = (const shoulder_legmodel *)ctx;
    double ik[4], jac[12];
    int i, k, row = 0;
    shoulder_gen_legmodel_ik(m->model, theta, ik);
    shoulder_gen_legmodel_ik_jacobian(m->model, theta, jac);
    for (k = 0; k < 4; ++k) {
        if (k == excluded_leg) continue;
        r[row] = rho[k] - ik[k];
        for (i = 0; i < 3; ++i) J[row][i] = jac[3 * k + i];
        ++row;
    }
    return (r[0] * r[0] + r[1] * r[1]) + r[2] * r[2];
}

/* The generated Newton step of the general model on the three legs other than k
 * (derivation/legmodel_three.py; forward.legmodel_step). */
typedef void (*general_step_fn)(const double *, const double *, const double *, double *,
                                double *, double *);
static const general_step_fn GENERAL_STEPS[4] = {
    shoulder_gen_legmodel_three_step_0, shoulder_gen_legmodel_three_step_1,
    shoulder_gen_legmodel_three_step_2, shoulder_gen_legmodel_three_step_3};

static void general_step(const void *ctx, const double rho[4], int excluded_leg,
                         const double theta[3], double step[3], double res[3],
                         double spread[3])
{
    const shoulder_legmodel *m = (const shoulder_legmodel *)ctx;
    GENERAL_STEPS[excluded_leg](m->model, rho, theta, step, res, spread);
}

/* The general leg check (generated legmodel_leg_check). */
static void general_leg_check(const void *ctx, const double rho[4], const double theta[3],
                              double *redundancy, double legs[4], double null4[4])
{
    const shoulder_legmodel *m = (const shoulder_legmodel *)ctx;
    double res4;
    shoulder_gen_legmodel_leg_check(m->model, rho, theta, &res4, redundancy, legs, null4);
}

int shoulder_general_three(const shoulder_legmodel *m, const double rho_in[4],
                           int excluded_leg, const double *theta0, double theta0_tol,
                           double sigma, double factor, double half_range,
                           shoulder_three_result *out)
{
    const shoulder_internal_three_model model = {m, general_seeds, general_step,
                                                 general_residual, general_leg_check};
    shoulder_internal_three_out got;
    double rho[4], t0[3];
    int k, i, status;
    for (k = 0; k < 4; ++k) rho[k] = rho_in[k];
    if (theta0) {
        for (i = 0; i < 3; ++i) t0[i] = theta0[i];
    }
    set_nan((double *)out, sizeof(*out) / sizeof(double));
    if (excluded_leg < 0 || excluded_leg > 3
        || !shoulder_internal_valid_checks(sigma, factor, half_range)
        || !shoulder_internal_valid_tol(theta0_tol)) {
        return SHOULDER_INVALID_ARGUMENT;
    }
    /* the input checks on rho - o (strategies._checked_legs); the excluded sensor is
     * known bad and not read */
    for (k = 0; k < 4; ++k) {
        if (k != excluded_leg && !isfinite(rho[k] - m->model[24 + k])) {
            return SHOULDER_NON_FINITE;
        }
    }
    for (k = 0; k < 4; ++k) {
        if (k != excluded_leg && !(rho[k] - m->model[24 + k] > 0.0)) {
            return SHOULDER_NON_POSITIVE;
        }
    }
    if (theta0 && !(isfinite(t0[0]) && isfinite(t0[1]) && isfinite(t0[2]))) {
        return SHOULDER_NON_FINITE;
    }
    status = shoulder_internal_three(&model, rho, excluded_leg, theta0 ? t0 : NULL,
                                     theta0_tol, sigma, factor, half_range, &got);
    shoulder_internal_three_result(&got, status, factor, sigma, out);
    return status;
}

size_t shoulder_general_three_batch(const shoulder_legmodel *m, size_t n, const double *rho,
                                    int excluded_leg, const double *theta0, double theta0_tol,
                                    double sigma, double factor, double half_range,
                                    shoulder_three_result *out, int *status)
{
    size_t i, bad = 0;
    for (i = 0; i < n; ++i) {
        const int s = shoulder_general_three(m, rho + 4 * i, excluded_leg,
                                             theta0 ? theta0 + 3 * i : NULL, theta0_tol,
                                             sigma, factor, half_range, out + i);
        if (status) status[i] = s;
        if (s != SHOULDER_OK) ++bad;
    }
    return bad;
}
