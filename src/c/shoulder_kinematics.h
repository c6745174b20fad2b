/*
 * shoulder_kinematics.h: the public C99 API of shoulder-sym (hand-written; the kernels it
 * calls and the constants, status codes and coefficient struct it uses are generated into
 * generated/shoulder_gen.h by derivation/generate.py).
 *
 * Kinematics of the actuator-redundant hydraulic shoulder (a 3-DOF spherical parallel
 * manipulator with four legs) in dependency-free C99: <math.h> and <stddef.h> only, no
 * allocation, no global state, re-entrant (every function may run in any thread at once).
 *
 * Units and conventions
 *   theta[3]  ZYX angles (theta_x, theta_y, theta_z) in rad, S = Rz(theta_z) Ry(theta_y) Rx(theta_x).
 *   rho[4]    leg lengths (rho_1, rho_2, rho_3, rho_4) in m; array index k is leg k + 1;
 *             legs 1 and 2 end at P1, legs 3 and 4 at P2.
 *   shoulder_coefficients  the eq 8 coefficients A..G in m^2 (paper: A = 0.0268, B = 0.0045,
 *             C = 0.0083, D = 0.0026, E = 0.0048, F = 0.0092, G = 0.0169).
 *   Jacobians are row-major: ik  jac[3*i + j] = d rho_(i+1) / d theta_j (4x3, m/rad),
 *                            fk  jac[4*j + i] = d theta_j / d rho_(i+1) (3x4, rad/m),
 *             with i = 0..3 the leg index and j = 0, 1, 2 for theta_x, theta_y, theta_z.
 *   Batches are n consecutive samples: rho n x 4, theta n x 3, jac n x 12, row-major.
 *
 * Forward kinematics is the exact closed form from all four legs (Shoulder.fk(method="closed")
 * in Python, same statuses).  On any status other than SHOULDER_OK theta is NaN; NaN, infinite,
 * zero or negative leg lengths never yield a finite pose.  Pointers must be non-NULL unless
 * documented "or NULL"; c must point to positive finite coefficients.
 *
 * Invalid arguments: sigma, factor or half_range not finite and > 0 (a NaN half_range would
 * switch the workspace check off), or excluded_leg outside 0..3, give
 * SHOULDER_INVALID_ARGUMENT (-1, first in shoulder_status) with every output NaN; a batch
 * then gives SHOULDER_INVALID_ARGUMENT to every sample (status[i], outputs NaN) and returns
 * n (every sample is non-OK).
 *
 * Aliasing (each function says which of its outputs may be the same pointer as an input):
 * "in place" means the output pointer equals the input pointer exactly (e.g. theta == theta0,
 * or a rho buffer of 4 doubles reused for theta); every input of a sample is read before
 * any of that sample's outputs is written, and the batches run in the order that keeps an
 * exact alias correct.  Any other overlap (an output starting inside an input, two outputs
 * overlapping each other, status over a double buffer) is undefined.
 *
 * Speed: every forward-kinematics call, single or batch, runs the blocked loop of fk_fast.c
 * (the lean generated kernel over up to 200 samples, vectorised per ISA clone with GCC
 * target_clones; the atan2 calls as one pass through vector_libm.c, glibc's libmvec on
 * x86-64 Linux where available; the full rules of fk_core for the samples not certainly
 * OK): the same statuses as the rules alone, the angles within 2 ulp of the scalar atan2.
 * A single call also computes the model's 33 constants (shoulder_gen_fk_fast_constants);
 * a batch computes them once.
 *
 * Build: cc -std=c99 -O3 -ffp-contract=off -fno-math-errno -fopenmp-simd -Isrc/c -Igenerated
 *        -c src/c/shoulder_kinematics.c src/c/fk_fast.c src/c/vector_libm.c
 *        generated/shoulder_gen.c; link with -lm (which pulls in libmvec where it is used).
 *        -DSHOULDER_NO_VECTOR_LIBM: the portable build (scalar atan2, no clones).
 */
#ifndef SHOULDER_KINEMATICS_H
#define SHOULDER_KINEMATICS_H

#include <stddef.h>

#include "shoulder_gen.h"

#ifdef __cplusplus
extern "C" {
#endif

/* Inverse kinematics, eq 8: leg lengths rho[4] (m) of the pose theta[3] (rad).
 * In place: rho may be theta (a buffer of 4 doubles holding theta in its first 3). */
void shoulder_ik(const shoulder_coefficients *c, const double theta[3], double rho[4]);

/* Leg Jacobian d rho / d theta at theta[3]: jac[12], 4x3 row-major (m/rad).
 * In place: jac may be theta. */
void shoulder_ik_jacobian(const shoulder_coefficients *c, const double theta[3], double jac[12]);

/* Closed-form forward kinematics with the default checks (sigma SHOULDER_DEFAULT_SIGMA,
 * factor SHOULDER_DEFAULT_FACTOR, workspace SHOULDER_DEFAULT_HALF_RANGE).
 * Returns a shoulder_status; theta[3] (rad) is NaN unless SHOULDER_OK.  residual (or NULL)
 * receives the RMS of rho - ik(theta) over the legs (m), NaN for non-finite/non-positive input.
 * Never SHOULDER_INVALID_ARGUMENT (the defaults are valid).
 * In place: theta may be rho; residual must not overlap rho or theta. */
int shoulder_fk(const shoulder_coefficients *c, const double rho[4], double theta[3],
                double *residual);

/* shoulder_fk with explicit checks, in this order (the first that applies is returned):
 *   SHOULDER_NON_FINITE       a rho is NaN or infinite;
 *   SHOULDER_NON_POSITIVE     a rho is <= 0;
 *   SHOULDER_UNREACHABLE      no real rotation (reach <= 0, circle_disc < 0, theta not finite);
 *   SHOULDER_SINGULAR         circle_margin < 2 * factor * sigma (two poses fit the noise);
 *   SHOULDER_NOT_CONVERGED    the closed form is not within SHOULDER_ACCEPT_FACTOR sigma of
 *                             the maximum-likelihood pose (|r - (n.r) n| of the leg residual r)
 *                             and Gauss-Newton from it (the polish) does not get there;
 *   SHOULDER_SINGULAR         a second pose, more than SHOULDER_DISTINCT_FACTOR noise units
 *                             away, passes the same test (polished from the closed form's
 *                             alternatives whose screen is < SHOULDER_ALT_SCREEN sigma);
 *   SHOULDER_INCONSISTENT     |redundancy| > factor * sigma (legs disagree; a faulty sensor);
 *   SHOULDER_OUT_OF_WORKSPACE |theta_i| > half_range + (factor + SHOULDER_ACCEPT_FACTOR)
 *                             sigma sqrt(CRLB_ii) + SHOULDER_WORKSPACE_TOL (beyond the
 *                             bound by more than the noise can move a pose).
 * Before these: SHOULDER_INVALID_ARGUMENT unless sigma (leg noise level, m), factor and
 * half_range (rad) are each finite and > 0.
 * theta is the polished pose where the closed form was polished, else the closed form's.
 * residual, redundancy (m, each or NULL): as computed, NaN for non-finite/non-positive input
 * and for an invalid argument.
 * In place: theta may be rho; residual and redundancy must not overlap rho, theta or each
 * other. */
int shoulder_fk_ex(const shoulder_coefficients *c, const double rho[4], double sigma,
                   double factor, double half_range, double theta[3], double *residual,
                   double *redundancy);

/* Everything the closed-form FK computes for one sample (12 doubles, in this order). */
typedef struct {
    double theta[3];      /* rad; NaN unless SHOULDER_OK */
    double raw_theta[3];  /* the closed form's angles before the checks and the polish
                           * (for studies of failure, never for control) */
    double residual;      /* RMS over the legs of rho - ik(theta) (m) */
    double redundancy;    /* n . (rho - ik(theta)) (m) */
    double detectable[4]; /* per leg, the sensor bias (m) the redundancy test detects at
                           * this pose, factor * sigma / |n_k|; NaN unless SHOULDER_OK */
} shoulder_fk_result;

/* shoulder_fk_ex with every output in one struct; the same status.  In place: out may
 * overlap rho (rho is read first). */
int shoulder_fk_full(const shoulder_coefficients *c, const double rho[4], double sigma,
                     double factor, double half_range, shoulder_fk_result *out);

/* shoulder_fk_full over n samples: rho n x 4, out n, status n (or NULL).  Returns the count
 * of non-OK samples (n for an invalid argument, every status SHOULDER_INVALID_ARGUMENT).
 * out and status must not overlap rho. */
size_t shoulder_fk_batch_full(const shoulder_coefficients *c, size_t n, const double *rho,
                              double sigma, double factor, double half_range,
                              shoulder_fk_result *out, int *status);

/* Jacobian d theta / d rho of the closed-form map (same branch rule): jac[12], 3x4 row-major
 * (rad/m).  Returns SHOULDER_NON_FINITE / SHOULDER_NON_POSITIVE for bad input and
 * SHOULDER_UNREACHABLE where the map is undefined (a non-finite entry); jac is NaN then.
 * In place: jac may be rho. */
int shoulder_fk_jacobian(const shoulder_coefficients *c, const double rho[4], double jac[12]);

/* shoulder_fk over n samples: rho n x 4, theta n x 3, residual n (or NULL), status n (or NULL).
 * Returns the number of samples whose status is not SHOULDER_OK.
 * In place: theta may be rho (samples run first to last; theta's row i ends before rho's
 * unread row i + 1); residual and status must not overlap rho, theta or each other. */
size_t shoulder_fk_batch(const shoulder_coefficients *c, size_t n, const double *rho,
                         double *theta, double *residual, int *status);

/* shoulder_fk_ex over n samples; residual, redundancy (n), raw_theta (n x 3: the closed form's
 * angles before the checks, NaN for non-finite/non-positive input; for studies of failure,
 * never for control) and status (n) may each be NULL.  Returns the count of non-OK samples;
 * an invalid sigma, factor or half_range makes every status SHOULDER_INVALID_ARGUMENT
 * (outputs NaN) and returns n.
 * In place: theta (or else raw_theta) may be rho, as for shoulder_fk_batch; no other overlap. */
size_t shoulder_fk_batch_ex(const shoulder_coefficients *c, size_t n, const double *rho,
                            double sigma, double factor, double half_range, double *theta,
                            double *residual, double *redundancy, double *raw_theta,
                            int *status);

/* Forward kinematics from the three legs other than excluded_leg (0..3; array index, leg
 * excluded_leg + 1) for when one sensor is known bad; the twin of Python's
 * Shoulder.fk(rho, legs=..., theta0_tol=...) (forward.three_legs), same statuses.
 * Every solution is enumerated: the four closed-form candidates (generated
 * shoulder_gen_fk_three_candidates_k: the full pair's point on a line and a sphere, the
 * other point on a circle and the remaining leg's plane; exact for coefficients with
 * C/B = E/D = G/F, else seeds of the nearest such model), candidate j of the closed form at
 * the legs corrected at candidate j (shoulder_gen_fk_three_corrected_legs: the structured
 * model matched to first order there) and theta0, each polished by at most
 * SHOULDER_THREE_MAX_ITER Newton steps on the three legs (shoulder_gen_fk_three_step_k;
 * |step| < SHOULDER_THREE_STEP_TOL or every used residual within SHOULDER_THREE_RESIDUAL_TOL
 * converged, a step above SHOULDER_THREE_MAX_STEP abandons the seed), then deduplicated
 * (within SHOULDER_THREE_SAME_TOL of an earlier candidate: the same pose).
 * Distances are max-abs over the angles, radius_i = factor * sigma * spread_i (sigma *
 * spread_i the Cramer-Rao standard deviation from the three legs).  With theta0 (rad, the
 * setpoint or the previous pose, within theta0_tol of the truth): a candidate is plausible
 * within theta0_tol + radius of theta0, near within SHOULDER_THREE_MARGIN * theta0_tol +
 * radius; the nearest plausible is chosen and OK only when no other is near (no wrong
 * branch is OK while |theta0 - truth| < SHOULDER_THREE_MARGIN * theta0_tol).  theta0 NULL
 * (shoulder_fk_three_tol only): plausible = in the declared workspace, every |theta_i| <=
 * half_range + SHOULDER_WORKSPACE_TOL + radius_i; OK exactly where one is.
 * Returns, first that applies:
 *   SHOULDER_NON_FINITE       a used rho or theta0 is not finite (the excluded rho is not
 *                             read); SHOULDER_NON_POSITIVE a used rho is <= 0;
 *   SHOULDER_SINGULAR         two or more plausible candidates, or with theta0 a second one
 *                             near, or radius_i > theta0_tol at the chosen one (three legs
 *                             near singular for this noise), or another candidate within
 *                             the sum of the two noise radii, or an odd number of
 *                             candidates (real solutions are even in number: one was
 *                             missed), or a complex seed whose polish failed within
 *                             SHOULDER_THREE_MARGIN * theta0_tol of theta0 (without
 *                             theta0: any complex seed within SHOULDER_THREE_MARGIN *
 *                             theta0_tol of the workspace, polished or not:
 *                             a near-singular pair there that may be real at this noise),
 *                             or the chosen candidate was reached only from a
 *                             complex seed or theta0 (its partner may be missing);
 *   SHOULDER_NOT_CONVERGED    the one plausible candidate's polish did not converge;
 *   SHOULDER_WRONG_BRANCH     theta0 given, no candidate plausible (theta0 too far from every
 *                             solution); without theta0 SHOULDER_OUT_OF_WORKSPACE where
 *                             candidates exist but none in the workspace and
 *                             SHOULDER_UNREACHABLE where there is none;
 *   SHOULDER_NOT_CONVERGED    the RMS of the three leg residuals > factor * sigma;
 *   SHOULDER_OUT_OF_WORKSPACE |theta_i| > half_range + SHOULDER_WORKSPACE_TOL.
 * theta[3] is NaN unless SHOULDER_OK.  Returns SHOULDER_INVALID_ARGUMENT (theta NaN) for
 * excluded_leg outside 0..3, and unless sigma, factor and half_range are each finite and
 * > 0 and 0 < theta0_tol < pi / (2 SHOULDER_THREE_MARGIN).  residual (m, or NULL) gets
 * the RMS of the three used leg residuals, redundancy (m, or NULL) the 4-leg redundancy
 * residual of the pose (informational); both NaN for non-finite/non-positive input (or an
 * invalid argument), set otherwise.
 * In place: theta may be theta0 (the natural warm start) or rho; residual and redundancy
 * must not overlap the others. */
int shoulder_fk_three_tol(const shoulder_coefficients *c, const double rho[4],
                          int excluded_leg, const double *theta0, double theta0_tol,
                          double sigma, double factor, double half_range, double theta[3],
                          double *residual, double *redundancy);

/* shoulder_fk_three_tol with theta0 (not NULL), theta0_tol = SHOULDER_THREE_THETA0_TOL and
 * the defaults SHOULDER_DEFAULT_SIGMA, _FACTOR, _HALF_RANGE.
 * In place: theta may be theta0 (shoulder_fk_three(c, rho, k, t, t) reads t as theta0
 * before writing it) or rho. */
int shoulder_fk_three(const shoulder_coefficients *c, const double rho[4], int excluded_leg,
                      const double theta0[3], double theta[3]);

/* shoulder_fk_three_tol with theta0 (not NULL) and theta0_tol = SHOULDER_THREE_THETA0_TOL,
 * explicit sigma (m), factor and half_range (rad). */
int shoulder_fk_three_ex(const shoulder_coefficients *c, const double rho[4], int excluded_leg,
                         const double theta0[3], double sigma, double factor, double half_range,
                         double theta[3], double *residual, double *redundancy);

/* Everything the three-leg FK gives for one sample (39 doubles, in this order). */
typedef struct {
    double theta[3];      /* rad; NaN unless SHOULDER_OK */
    double raw_theta[3];  /* the chosen candidate before the status (rad); NaN where none
                           * was chosen and for invalid arguments or input */
    double residual;      /* RMS of the three used legs' rho - ik(theta) (m) */
    double redundancy;    /* the four-leg n . (rho - ik(theta)) (m), informational */
    double detectable[4]; /* factor * sigma / |n_k| (m); NaN unless SHOULDER_OK */
    double branches[27];  /* 9 x 3 (rad): every distinct candidate, nearest theta0 (home
                           * without one) first, then NaN rows; NaN for invalid input */
} shoulder_three_result;

/* shoulder_fk_three_tol with every output of Python's Shoulder.fk(rho, legs=...) in one
 * struct (theta, raw_theta: the chosen candidate before the status, residual, redundancy,
 * detectable, branches: every distinct candidate nearest theta0 first), the same status;
 * raw_theta, branches NaN for invalid arguments or input.  out must not overlap rho or
 * theta0. */
int shoulder_fk_three_full(const shoulder_coefficients *c, const double rho[4],
                           int excluded_leg, const double *theta0, double theta0_tol,
                           double sigma, double factor, double half_range,
                           shoulder_three_result *out);

/* Batch loops (n samples, layouts as above; status n, each or NULL where noted).
 * shoulder_ik_batch: in place, rho may be theta (a buffer of 4 n doubles holding theta in
 * its first 3 n; samples run last to first so that rho's row i covers only read rows). */
void shoulder_ik_batch(const shoulder_coefficients *c, size_t n, const double *theta,
                       double *rho);
/* In place: jac (12 n) may be theta (samples run last to first). */
void shoulder_ik_jacobian_batch(const shoulder_coefficients *c, size_t n, const double *theta,
                                double *jac);
/* status may be NULL; returns the count of non-OK samples.
 * In place: jac (12 n) may be rho (samples run last to first); status must not overlap. */
size_t shoulder_fk_jacobian_batch(const shoulder_coefficients *c, size_t n, const double *rho,
                                  double *jac, int *status);
/* theta0 n x 3 (one start per sample); residual, redundancy (n) and status (n) may each be
 * NULL; returns the count of non-OK samples; an invalid excluded_leg, sigma, factor or
 * half_range makes every status SHOULDER_INVALID_ARGUMENT (outputs NaN) and returns n.
 * In place: theta may be theta0 (warm starts overwritten by the poses) or rho; residual,
 * redundancy and status must not overlap the others. */
size_t shoulder_fk_three_batch_ex(const shoulder_coefficients *c, size_t n, const double *rho,
                                  int excluded_leg, const double *theta0, double sigma,
                                  double factor, double half_range, double *theta,
                                  double *residual, double *redundancy, int *status);
/* shoulder_fk_three_batch_ex with the guess tolerance theta0_tol (rad) and theta0 n x 3 or
 * NULL (no guess: the workspace rule of shoulder_fk_three_tol). */
size_t shoulder_fk_three_batch_tol(const shoulder_coefficients *c, size_t n, const double *rho,
                                   int excluded_leg, const double *theta0, double theta0_tol,
                                   double sigma, double factor, double half_range,
                                   double *theta, double *residual, double *redundancy,
                                   int *status);
/* shoulder_fk_three_full over n samples (theta0 n x 3 or NULL); out n, status n (or NULL);
 * returns the count of non-OK samples.  out and status must not overlap the inputs. */
size_t shoulder_fk_three_full_batch(const shoulder_coefficients *c, size_t n,
                                    const double *rho, int excluded_leg, const double *theta0,
                                    double theta0_tol, double sigma, double factor,
                                    double half_range, shoulder_three_result *out,
                                    int *status);

#ifdef __cplusplus
}
#endif

#endif /* SHOULDER_KINEMATICS_H */
