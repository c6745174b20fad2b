/*
 * Forward kinematics of a general four-leg model from three legs, in C99: the twin of
 * Python's Shoulder.from_legs(model).fk(rho, legs=..., theta0=..., theta0_tol=...)
 * (shoulder_sym.kinematics.forward.three_legs with a model; the same rules, statuses,
 * result fields and branches).
 *
 * Per sample, legs rho (m, as the sensors read them), the leg excluded_leg (0..3) known bad:
 * the eight closed-form seeds of the nearest symmetric model (its coefficients m->seed):
 * the four candidates of its three-leg closed form at rho - o, and for each candidate j
 * candidate j of the closed form at the legs corrected there (the general model's squared
 * legs matched to first order, shoulder_gen_legmodel_three_seed_legs, then
 * shoulder_gen_fk_three_corrected_legs), and theta0; each polished by at most
 * SHOULDER_THREE_MAX_ITER Newton steps on the general model's three legs
 * (shoulder_gen_legmodel_three_step_k, derivation/legmodel_three.py; |step| <
 * SHOULDER_THREE_STEP_TOL or every used residual within SHOULDER_THREE_RESIDUAL_TOL
 * converged, a step above SHOULDER_THREE_MAX_STEP abandons the seed), deduplicated
 * (SHOULDER_THREE_SAME_TOL), then chosen by the rule of shoulder_fk_three_tol
 * (shoulder_kinematics.h): with theta0 the nearest, OK only when no other lies within
 * SHOULDER_THREE_MARGIN * theta0_tol (plus noise); without theta0 (NULL) OK exactly where
 * one lies in the declared workspace, with the box-constrained Levenberg-Marquardt search
 * from every complex or unconverged seed (a workspace pose that explains the three legs
 * within factor * sigma and is no candidate makes the sample SINGULAR).
 *
 * Statuses, first that applies: SHOULDER_INVALID_ARGUMENT (excluded_leg outside 0..3;
 * sigma, factor, half_range not finite and > 0; theta0_tol not in (0, pi / (2
 * SHOULDER_THREE_MARGIN))); SHOULDER_NON_FINITE (a used rho or theta0 not finite; the
 * excluded rho is not read by the checks); SHOULDER_NON_POSITIVE (rho_i - o_i <= 0 on a
 * used leg); then those of shoulder_fk_three_tol.
 */
#ifndef SHOULDER_GENERAL_THREE_H
#define SHOULDER_GENERAL_THREE_H

#include <stddef.h>

#include "legmodel.h"
#include "shoulder_gen.h"

#ifdef __cplusplus
extern "C" {
#endif

/* shoulder_three_result: shoulder_kinematics.h (shared with shoulder_fk_three_full). */

/* One sample (see above); theta0 (rad) or NULL; theta0_tol (rad) the guess tolerance
 * (SHOULDER_THREE_THETA0_TOL by default in Python).  Returns the status; *out as described
 * (residual and redundancy NaN for invalid arguments or input).  m->seed must be the
 * nearest symmetric model's coefficients (shoulder_legmodel_init, or the caller's own).
 * out must not overlap rho or theta0. */
int shoulder_general_three(const shoulder_legmodel *m, const double rho[4], int excluded_leg,
                           const double *theta0, double theta0_tol, double sigma,
                           double factor, double half_range, shoulder_three_result *out);

/* shoulder_general_three over n samples: rho n x 4, theta0 n x 3 or NULL, out n, status n
 * (or NULL).  Returns the count of non-OK samples.  out and status must not overlap rho,
 * theta0 or each other. */
size_t shoulder_general_three_batch(const shoulder_legmodel *m, size_t n, const double *rho,
                                    int excluded_leg, const double *theta0, double theta0_tol,
                                    double sigma, double factor, double half_range,
                                    shoulder_three_result *out, int *status);

#ifdef __cplusplus
}
#endif

#endif /* SHOULDER_GENERAL_THREE_H */
