/*
 * fk_internal.h: the per-sample checks of shoulder_kinematics.c that the FK loop and entry
 * points (fk_fast.c) call, and general_fk.c's canonical angles; shoulder_kinematics.c
 * does not call fk_fast.c.
 * Not part of the public API.
 */
#ifndef SHOULDER_FK_INTERNAL_H
#define SHOULDER_FK_INTERNAL_H

#include <stddef.h>

#include "shoulder_kinematics.h"

/* Every check of shoulder_fk_full for one sample (the full rules, including the polish and
 * the ambiguity candidates); the status. */
int shoulder_internal_fk_core(const shoulder_coefficients *c, const double rho[4], double sigma,
                              double factor, double half_range, shoulder_fk_result *out);

/* What the closed form gives the checks: fk_closed's outputs (theta rad, residual and
 * redundancy m, the unit null vector, reach, the circle branch's disc and margin (1 on the
 * Cramer branch), the alternatives' margins m). */
typedef struct {
    double theta[3], residual, redundancy, null[4], reach, disc, margin, alt_margin[2];
} shoulder_internal_first_pass;

/* shoulder_internal_fk_core from the closed form's outputs f instead of fk_closed (the batch
 * loop passes its fast kernel's, Cramer branch: the same values to rounding): the same input
 * checks, then every other check.  f may not overlap out. */
int shoulder_internal_fk_checks(const shoulder_coefficients *c, const double rho[4],
                                double sigma, double factor, double half_range,
                                const shoulder_internal_first_pass *f, shoulder_fk_result *out);

/* The ZYX angles th (rad) of the rotation they describe, canonical: theta_x, theta_z in
 * [-pi, pi], |theta_y| <= pi/2 (strategies._canonical); in place.  Also general_fk.c's. */
void shoulder_internal_canonical(double th[3]);

/* Start j (0 <= j < SHOULDER_INTERNAL_GRID) of a search over the workspace |theta_i| <=
 * half_range: home, then the eight points (+-h/2, +-h/2, +-h/2), x slowest
 * (forward.grid_starts). */
#define SHOULDER_INTERNAL_GRID 9
void shoulder_internal_grid_start(int j, double half_range, double out[3]);

/* 1 if sigma, factor and half_range are each finite and > 0. */
int shoulder_internal_valid_checks(double sigma, double factor, double half_range);

/* Receives the results and statuses of samples [start, start + m), in sample order. */
typedef void (*shoulder_internal_sink)(void *ctx, size_t start, size_t m,
                                       const shoulder_fk_result *r, const int *status);

/* shoulder_internal_fk_core over n samples of rho (n x 4), blocked (fk_fast.c): the same
 * results and statuses.  With ``direct`` (n long, not overlapping rho; ``direct_status``
 * n long or NULL) the results are written there; else each block's go to ``sink``, after
 * all of the block's rows of rho were read: a sink that writes sample i's result over rows
 * <= i of rho only is safe (the in-place rules of the batch functions).  Returns the count
 * of non-OK samples. */
size_t shoulder_internal_fk_fast_batch(const shoulder_coefficients *c, size_t n,
                                       const double *rho, double sigma, double factor,
                                       double half_range, shoulder_fk_result *direct,
                                       int *direct_status, shoulder_internal_sink sink,
                                       void *ctx);

/* ---- The three-leg solve, on any model (shoulder_kinematics.c; the eq 8 model there,
 * the general leg model in general_three.c): forward.three_leg_candidates and
 * forward.select_candidate, the same rules and operations. */

/* Seeds per sample: the four closed-form candidates, each re-solved at its corrected legs,
 * and theta0 (forward.M, forward.CLOSED_SEEDS). */
#define SHOULDER_INTERNAL_THREE_SEEDS 9
#define SHOULDER_INTERNAL_THREE_CLOSED 8

/* A model of the three-leg solve: ctx is passed to every function.
 *   seeds      the eight closed-form seeds th[8][3] (rad) and their real flags real[8];
 *   step       the Newton step on the three legs other than excluded_leg at theta: step[3]
 *              (rad), the used legs' residuals res[3] (m), spread[3] = sqrt(diag
 *              (J3^T J3)^-1) (rad/m);
 *   residual   the used legs' residual r[3] (m) and Jacobian J[3][3] (m/rad) at theta;
 *              returns |r|^2 ((r0^2 + r1^2) + r2^2);
 *   leg_check  the four-leg redundancy n . r (m), r = rho - ik(theta) per leg legs[4] (m)
 *              and the unit null vector null[4] at theta. */
typedef struct {
    const void *ctx;
    void (*seeds)(const void *ctx, const double rho[4], int excluded_leg, double th[][3],
                  int real[]);
    void (*step)(const void *ctx, const double rho[4], int excluded_leg, const double theta[3],
                 double step[3], double res[3], double spread[3]);
    double (*residual)(const void *ctx, const double rho[4], int excluded_leg,
                       const double theta[3], double r[3], double J[3][3]);
    void (*leg_check)(const void *ctx, const double rho[4], const double theta[3],
                      double *redundancy, double legs[4], double null[4]);
} shoulder_internal_three_model;

/* What the three-leg solve found for one sample: pose[3] the chosen candidate before the
 * status (rad; NaN where none was chosen), residual the RMS of the three used legs' residuals
 * there (m), redundancy the four-leg value (m, informational), null[4] the unit null vector
 * there, branches[9][3] every distinct candidate nearest theta0 (home without one) first,
 * NaN rows after them (rad). */
typedef struct {
    double pose[3], residual, redundancy, null[4];
    double branches[SHOULDER_INTERNAL_THREE_SEEDS][3];
} shoulder_internal_three_out;

/* The three-leg solve of a sample whose inputs were checked (valid arguments, the used legs
 * finite and positive, theta0 finite or NULL: no guess, the workspace rule): the status of
 * shoulder_fk_three_tol's rules after its input checks, and *out. */
int shoulder_internal_three(const shoulder_internal_three_model *m, const double rho[4],
                            int excluded_leg, const double *theta0, double theta0_tol,
                            double sigma, double factor, double half_range,
                            shoulder_internal_three_out *out);

/* The legs rho_seed[4] of the eq 8 seed model that match a general model's squared legs
 * to first order at theta (from the sensors' rho). */
typedef void (*shoulder_internal_seed_legs)(const void *ctx, const double rho[4],
                                            const double theta[3], double rho_seed[4]);

/* The eight closed-form seeds of the three legs other than excluded_leg
 * (forward.three_leg_seeds) of the eq 8 model c: the four candidates at the legs base[4],
 * then, for each candidate j, candidate j of the closed form at the legs corrected there
 * (shoulder_gen_fk_three_corrected_legs of base, or with seed_legs of seed_legs(ctx, rho,
 * candidate j): a general model's). */
void shoulder_internal_three_seeds(const shoulder_coefficients *c, const double base[4],
                                   shoulder_internal_seed_legs seed_legs, const void *ctx,
                                   const double rho[4], int excluded_leg, double th[][3],
                                   int real[]);

/* A^-1 b by Cramer's rule (forward._solve3, the same order of operations); a not changed. */
void shoulder_internal_solve3(double a[3][3], const double b[3], double x[3]);

/* The fields of shoulder_three_result from the solve's *got and status: theta, detectable
 * NaN unless SHOULDER_OK (detectable factor * sigma / |n_k|). */
void shoulder_internal_three_result(const shoulder_internal_three_out *got, int status,
                                    double factor, double sigma, shoulder_three_result *out);

/* 1 if 0 < theta0_tol < pi / (2 SHOULDER_THREE_MARGIN). */
int shoulder_internal_valid_tol(double theta0_tol);

#endif /* SHOULDER_FK_INTERNAL_H */
