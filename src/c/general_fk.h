/*
 * Forward kinematics of a general four-leg model at the closed form's speed, in C99: the
 * twin of Python's shoulder_sym.general.general_fk (the same rules and operations).
 *
 * Per sample: the generated seed (closed form of the nearest symmetric model, one model
 * correction, closed form again), `steps` generated Gauss-Newton steps on the rotation
 * matrix, the generated Newton check pass (its step certifies convergence, <=
 * SHOULDER_GENERAL_NEWTON_TOL rad with a positive definite Newton matrix; the leg check;
 * the mirror's leg-gap bound), atan2.
 * A sample that certainly passes every check is answered there; the others take the
 * current solver (src/c/legmodel.c) where the pass did not certify, and the symmetric
 * path's trust rules on the general model: acceptance over the four legs, the ambiguity
 * candidates (the second closed form's row alternatives, screened with the model error,
 * and the mirror pose), each polished on the general model, and the workspace bound with
 * its noise margin.  Statuses: see shoulder_sym/general.py and LegShoulder.fk.
 */
#ifndef SHOULDER_GENERAL_FK_H
#define SHOULDER_GENERAL_FK_H

#include <stddef.h>

#include "legmodel.h"
#include "shoulder_gen.h"
#include "shoulder_kinematics.h"

#ifdef __cplusplus
extern "C" {
#endif

/* A general model prepared for FK: fill with shoulder_general_init. */
typedef struct {
    shoulder_legmodel legs; /* the 28 parameters and the nearest symmetric A-G */
    double kseed[SHOULDER_GEN_GENERAL_FK_SEED_CONSTANTS_SIZE];
    double kstep[SHOULDER_GEN_GENERAL_FK_STEP_CONSTANTS_SIZE];
    double kcheck[SHOULDER_GEN_GENERAL_FK_CHECK_CONSTANTS_SIZE];
    double knewton[SHOULDER_GEN_GENERAL_FK_NEWTON_CONSTANTS_SIZE];
    int steps;        /* Gauss-Newton steps of the fast pass (>= 0) */
    double model_err; /* screen allowance for the nearest symmetric model's error (m) */
} shoulder_general;

/* Prepare parameters[28] (m; a_1..a_4, p_1..p_4, o_1..o_4) with `steps` fast-pass steps and
 * the screen allowance model_err (m): shoulder_sym.general.choose_steps / model_error. */
void shoulder_general_init(shoulder_general *g, const double parameters[28], int steps,
                           double model_err);

/* FK over n samples rho (n x 4, m); theta0 (n x 3, rad) or NULL: start there instead of the
 * seed (the seeded answer is then one more ambiguity candidate).  out[n]: the fields of
 * shoulder_fk_result (theta NaN unless OK; raw_theta the angles before the checks;
 * residual, redundancy m, NaN with raw_theta for NON_FINITE / NON_POSITIVE input;
 * detectable factor * sigma / |n_k|, NaN unless OK), status[n].  Returns the non-OK
 * count; sigma, factor, half_range not finite and > 0: every sample
 * SHOULDER_INVALID_ARGUMENT, outputs NaN.  out and status must not overlap rho, theta0 or
 * each other. */
size_t shoulder_general_fk_full(const shoulder_general *g, size_t n, const double *rho,
                                const double *theta0, double sigma, double factor,
                                double half_range, shoulder_fk_result *out, int *status);

#ifdef __cplusplus
}
#endif

#endif /* SHOULDER_GENERAL_FK_H */
