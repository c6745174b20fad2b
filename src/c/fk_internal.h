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

#endif /* SHOULDER_FK_INTERNAL_H */
