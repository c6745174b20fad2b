/*
 * Forward kinematics of the general four-leg model in C99, hand-written over
 * the generated kernels of generated/shoulder_kinematics.h (shoulder_gen_legmodel_*):
 * the twin of Python's Shoulder.from_legs(model).fk (shoulder_sym/kinematics/legshoulder.py).
 *
 * Leg i joins a_i (base frame) to p_i (moving frame) and reads rho_i = |S p_i - a_i| + o_i;
 * the 28 parameters are ordered a_1..a_4 (x, y, z each), p_1..p_4, o_1..o_4 (m).
 * FK: seed from the exact closed form of the nearest symmetric model (A-G fitted by least
 * squares to the squared form, shoulder_gen_legmodel_nearest_coefficients) applied to
 * rho - o, then Gauss-Newton on the four general leg residuals.
 */
#ifndef SHOULDER_LEGMODEL_H
#define SHOULDER_LEGMODEL_H

#include <stddef.h>

#include "shoulder_kinematics.h"

#ifdef __cplusplus
extern "C" {
#endif

/* A general model with its seed coefficients; fill with shoulder_legmodel_init. */
typedef struct {
    double model[28];
    shoulder_coefficients seed;
} shoulder_legmodel;

/* Copy the 28 parameters (m) and fit the seed coefficients.  parameters may be m->model
 * itself (copied with memmove). */
void shoulder_legmodel_init(shoulder_legmodel *m, const double parameters[28]);

/* Leg lengths rho[4] (m) and the leg Jacobian jac[12] (4x3 row-major, m/rad) at theta[3].
 * theta is copied first: rho / jac may overlap it (in place allowed); they must not overlap
 * *m. */
void shoulder_legmodel_ik(const shoulder_legmodel *m, const double theta[3], double rho[4]);
void shoulder_legmodel_ik_jacobian(const shoulder_legmodel *m, const double theta[3],
                                   double jac[12]);

/* Forward kinematics, statuses in this order (the first that applies is returned):
 *   SHOULDER_INVALID_ARGUMENT sigma, factor or half_range is not finite and > 0 (as
 *                             shoulder_fk_ex; every output NaN);
 *   SHOULDER_NON_FINITE       a rho is NaN or infinite;
 *   SHOULDER_NON_POSITIVE     rho_i - o_i <= 0;
 *   SHOULDER_UNREACHABLE      the seed model has no real pose for rho - o and Gauss-Newton
 *                             from home explains no pose either;
 *   SHOULDER_SINGULAR         the seed's circle branch is ambiguous (circle_margin <
 *                             2 factor sigma) or rcond(J^T J) < SHOULDER_LEGMODEL_RCOND_MIN;
 *   SHOULDER_NOT_CONVERGED    no step below SHOULDER_LEGMODEL_STEP_TOL within
 *                             SHOULDER_LEGMODEL_MAX_ITER (before INCONSISTENT, as
 *                             Python's Shoulder.fk does for its iterative methods);
 *   SHOULDER_INCONSISTENT     |redundancy| > factor * sigma;
 *   SHOULDER_NOT_CONVERGED    the explained residual sqrt(4 residual^2 - redundancy^2)
 *                             > SHOULDER_ACCEPT_FACTOR * sigma;
 *   SHOULDER_OUT_OF_WORKSPACE |theta_i| > half_range + SHOULDER_WORKSPACE_TOL.
 * theta0 (rad) or NULL: start Gauss-Newton there instead of the seed.
 * theta[3] is NaN unless SHOULDER_OK; raw (or NULL) gets the angles before the checks (NaN
 * for invalid arguments and non-finite/non-positive input); residual, redundancy (m, or
 * NULL) as computed (NaN in those cases).
 * Aliasing: rho and theta0 are copied first, so theta, raw, residual and redundancy may
 * overlap them (in place allowed); the outputs must not overlap each other or *m. */
int shoulder_legmodel_fk(const shoulder_legmodel *m, const double rho[4], const double *theta0,
                         double sigma, double factor, double half_range, double theta[3],
                         double *raw, double *residual, double *redundancy);

/* shoulder_legmodel_fk over n samples (theta0 n x 3 or NULL); returns the non-OK count
 * (invalid sigma, factor or half_range: every sample SHOULDER_INVALID_ARGUMENT).
 * Aliasing: the output arrays (theta, raw, residual, redundancy, status) must not overlap
 * rho, theta0, *m or each other (no in-place batch). */
size_t shoulder_legmodel_fk_batch(const shoulder_legmodel *m, size_t n, const double *rho,
                                  const double *theta0, double sigma, double factor,
                                  double half_range, double *theta, double *raw,
                                  double *residual, double *redundancy, int *status);

/* Internal, shared with src/c/general_fk.c (not API): N = J^T J and g = J^T r of a 4x3
 * Jacobian; rcond of a symmetric 3x3 (smallest / largest eigenvalue, 0 if not positive);
 * Gauss-Newton on the four general leg residuals from theta (in place), 1 if converged
 * (every step component <= SHOULDER_LEGMODEL_STEP_TOL within SHOULDER_LEGMODEL_MAX_ITER). */
void shoulder_legmodel_normal_equations_(const double jac[12], const double r[4], double N[9],
                                         double g[3]);
double shoulder_legmodel_rcond_sym3_(const double a[9]);
int shoulder_legmodel_gauss_newton_(const shoulder_legmodel *m, const double rho[4],
                                    double theta[3]);

#ifdef __cplusplus
}
#endif

#endif /* SHOULDER_LEGMODEL_H */
