/*
 * shoulder_kinematics.c: the public C99 API (hand-written): input checks, the status rules
 * of Shoulder.fk(method="closed"), the three-leg candidate selection and the batch loops,
 * over the generated kernels shoulder_gen_* (generated/shoulder_gen.c).
 */
#include "shoulder_kinematics.h"

#include <math.h>

#include "fk_internal.h"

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

/* |J(theta) (other - theta)| / sigma, jac = J(theta) (ik_jacobian at theta). */
static double cramer_rao_distance(const double jac[12], const double theta[3],
                                  const double other[3], double sigma)
{
    double s = 0.0;
    int i;
    for (i = 0; i < 4; ++i) {
        const double d = jac[3 * i] * (other[0] - theta[0]) + jac[3 * i + 1] * (other[1] - theta[1])
                         + jac[3 * i + 2] * (other[2] - theta[2]);
        s += d * d;
    }
    return sqrt(s) / sigma;
}

/* The answer an ambiguity candidate is polished against (candidates()): theta, within
 * SHOULDER_ACCEPT_FACTOR sigma of its maximum-likelihood pose, and J = ik_jacobian there. */
typedef struct {
    const double *theta, *jac;
    double sigma;
} near_answer;

/* gauss_newton's outcome when it stopped on an iterate near the answer (not converged). */
#define POLISH_NEAR 2

/* Gauss-Newton on rho - ik(theta) from th (updated in place), as forward.refine: at most
 * SHOULDER_REFINE_MAX_ITER steps (the generated gauss_newton_step: the normal equations in
 * closed form), stopping once every |step| < SHOULDER_REFINE_STEP_TOL; converged when that
 * last step (or the SHOULDER_REFINE_MAX_ITER-th) has every |step| <
 * SHOULDER_REFINE_CONVERGED_TOL (far above the step's rounding floor: a start one ulp
 * away, as numpy's atan2 gives, gets the same verdict; see forward.refine).
 * Returns 1 if converged; stops (0) at a step above SHOULDER_REFINE_MAX_STEP in some angle
 * or not finite, th left at the iterate before it (beyond it the iterates are chaotic).
 *
 * near (NULL: none): before each step, an iterate x within SHOULDER_NEAR_FACTOR Cramer-Rao
 * units of near->theta stops the polish (POLISH_NEAR; strategies._polish_candidates, the
 * same rule and operations): the candidate is dropped as not distinct.  Why that cannot
 * change an outcome, in the metric d(a, b) = |J (b - a)| / sigma of candidates() (J at the
 * answer th): th is within ACCEPT_FACTOR = 4 units of its maximum-likelihood pose x_ml (its
 * explained residual is that distance to first order), so d(x, x_ml) < NEAR + 4; any pose
 * x2 that would count as a second solution is more than DISTINCT_FACTOR = 6 units from th,
 * so d(x, x2) > 6 - NEAR.  NEAR_FACTOR = (DISTINCT_FACTOR - ACCEPT_FACTOR) / 2 = 1 makes x
 * strictly nearer x_ml than any such x2: Gauss-Newton, quadratically convergent near a
 * minimum with small residual, goes on to x_ml (<= 4 units from th: not distinct) or does
 * not converge (not accepted), and the candidate is dropped by the full polish too.
 * (Measured on 2.4e6 seeded samples, tests/test_near_stop.py's sets and more: a bound of
 * 2 changes no status, 4 changes 2, where the iterate was 3.3 units from th and the full
 * polish went on to a pose 6.2 units away.) */
static int gauss_newton(const shoulder_coefficients *c, const double rho[4], double th[3],
                        const near_answer *near)
{
    double step[3], big = INFINITY; /* max |step| of the last step */
    int it, i;
    if (!isfinite(th[0]) || !isfinite(th[1]) || !isfinite(th[2])) return 0;
    for (it = 0; it < SHOULDER_REFINE_MAX_ITER; ++it) {
        big = 0.0;
        if (near
            && cramer_rao_distance(near->jac, near->theta, th, near->sigma)
                   < SHOULDER_NEAR_FACTOR) {
            return POLISH_NEAR;
        }
        shoulder_gen_gauss_newton_step(c, rho, th, step);
        for (i = 0; i < 3; ++i) {
            if (!(fabs(step[i]) <= SHOULDER_REFINE_MAX_STEP)) return 0; /* and finite */
        }
        for (i = 0; i < 3; ++i) {
            th[i] += step[i];
            big = fabs(step[i]) > big ? fabs(step[i]) : big; /* finite: no fmax call */
        }
        if (big < SHOULDER_REFINE_STEP_TOL) break;
    }
    return big < SHOULDER_REFINE_CONVERGED_TOL;
}

/* |r - (n.r) n| (m) from the RMS residual and the redundancy n.r (strategies._explained). */
static double explained(double residual, double redundancy)
{
    const double e = 4.0 * residual * residual - redundancy * redundancy;
    return sqrt(e > 0.0 ? e : 0.0);
}

/* A pose polished to the maximum likelihood, with its leg check and the leg Jacobian there
 * (for the Cramer-Rao distances from it). */
typedef struct {
    double theta[3], residual, redundancy, null[4], jac[12];
    int converged;
} polished;

/* a - 2 pi rint(a / 2 pi): into [-pi, pi] (strategies._wrap, the same operations) */
static double wrap(double a)
{
    const double two_pi = 6.283185307179586;
    return a - two_pi * nearbyint(a / two_pi);
}

/* The ZYX angles of the rotation th describes, canonical: theta_x, theta_z in [-pi, pi] and
 * |theta_y| <= pi/2 (the other set, (x + pi, +-pi - y, z + pi), mapped back), so that two
 * polishes that end on one rotation give one pose (strategies._canonical). */
void shoulder_internal_canonical(double th[3])
{
    const double pi = 3.141592653589793;
    int k;
    for (k = 0; k < 3; ++k) th[k] = wrap(th[k]);
    if (fabs(th[1]) > pi / 2) {
        th[0] = wrap(th[0] + pi);
        th[1] = th[1] > 0.0 ? pi - th[1] : -pi - th[1];
        th[2] = wrap(th[2] + pi);
    }
}

/* Polish start into p (with its leg check), or stop near the answer `near` (NULL: never):
 * then 0, p holds no pose (see gauss_newton); else 1. */
static int polish(const shoulder_coefficients *c, const double rho[4], const double start[3],
                  const near_answer *near, polished *p)
{
    int k;
    for (k = 0; k < 3; ++k) p->theta[k] = start[k];
    p->converged = gauss_newton(c, rho, p->theta, near);
    if (p->converged == POLISH_NEAR) return 0;
    if (isfinite(p->theta[0]) && isfinite(p->theta[1]) && isfinite(p->theta[2])) {
        shoulder_internal_canonical(p->theta);
    }
    shoulder_gen_leg_check_jacobian(c, rho, p->theta, &p->residual, &p->redundancy, p->null,
                                    p->jac);
    return 1;
}

/* A polished pose passes the acceptance test (strategies._ambiguous "passes"). */
static int accepted(const polished *p, double sigma, double factor)
{
    return p->converged && fabs(p->redundancy) <= factor * sigma
           && explained(p->residual, p->redundancy) <= SHOULDER_ACCEPT_FACTOR * sigma;
}

/* Beyond the workspace by more than the noise: |theta_i| > half_range + WORKSPACE_TOL +
 * (factor + SHOULDER_ACCEPT_FACTOR) sigma sqrt(CRLB_ii) for some i
 * (strategies._out_of_workspace); jac_th: J at th if known, else NULL. */
static int out_of_workspace(const shoulder_coefficients *c, const double th[3],
                            const double *jac_th, double sigma, double factor, double half_range)
{
    double jac[12], m[9], det;
    int k, beyond = 0;
    for (k = 0; k < 3; ++k) {
        if (fabs(th[k]) > half_range + SHOULDER_WORKSPACE_TOL) beyond = 1;
    }
    if (!beyond) return 0;
    if (jac_th) {
        copy_in(jac, jac_th, 12);
    } else {
        shoulder_gen_ik_jacobian(c, th, jac);
    }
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
static int choose(double sigma, double factor, double th[3], double *res, double *red,
                  double null[4], double jac_th[12], const polished *cand, int n)
{
    const double limit = (SHOULDER_AMBIGUITY_FACTOR * sigma) * (SHOULDER_AMBIGUITY_FACTOR * sigma);
    double r2[4];
    int in_pool[4], best = -1, k, j;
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
            || cramer_rao_distance(cand[best - 1].jac, cand[best - 1].theta,
                                   cand[k - 1].theta, sigma)
                   > SHOULDER_DISTINCT_FACTOR) {
            return SHOULDER_SINGULAR;
        }
    }
    if (best > 0) {
        const polished *p = &cand[best - 1];
        for (j = 0; j < 3; ++j) th[j] = p->theta[j];
        for (j = 0; j < 4; ++j) null[j] = p->null[j];
        for (j = 0; j < 12; ++j) jac_th[j] = p->jac[j];
        *res = p->residual;
        *red = p->redundancy;
    }
    return SHOULDER_OK;
}

/* Step 2 of the acceptance (strategies._ambiguous): the closed form's alternatives screened
 * by alt_margin and the mirror (-theta_x, -theta_y, theta_z) of the answer screened by its
 * legs, polished; choose() decides.  A new answer (swap) gets one more round (its own
 * mirror) while rounds > 0.  jac_th: J at th if known (*have_jac), else computed here when
 * first needed; on a swap it becomes the new answer's. */
static int candidates(const shoulder_coefficients *c, const double rho[4], double sigma,
                      double factor, const double alt_margin[2], double th[3], double *res,
                      double *red, double null[4], double jac_th[12], int *have_jac,
                      int rounds)
{
    double seeds[9], mirror_legs[4], gap = 0.0, before[3];
    polished cand[3];
    near_answer answer;
    const near_answer *near = NULL;
    int n_seeds = 0, n_cand = 0, k, status = SHOULDER_OK;
    for (k = 0; k < 2; ++k) { /* only the rows that pass the screen (rarely both) */
        double alt[3];
        if (!(alt_margin[k] < SHOULDER_ALT_SCREEN * sigma)) continue;
        if (k == 0) {
            shoulder_gen_fk_alternative_0(c, rho, alt);
        } else {
            shoulder_gen_fk_alternative_1(c, rho, alt);
        }
        if (isfinite(alt[0]) && isfinite(alt[1]) && isfinite(alt[2])) {
            copy_in(seeds + 3 * n_seeds++, alt, 3);
        }
    }
    seeds[3 * n_seeds] = -th[0];
    seeds[3 * n_seeds + 1] = -th[1];
    seeds[3 * n_seeds + 2] = th[2];
    shoulder_gen_ik(c, seeds + 3 * n_seeds, mirror_legs);
    for (k = 0; k < 4; ++k) gap += (rho[k] - mirror_legs[k]) * (rho[k] - mirror_legs[k]);
    if (sqrt(gap) < SHOULDER_MIRROR_SCREEN * sigma) ++n_seeds;
    /* an answer within ACCEPT_FACTOR sigma of its maximum likelihood: a candidate's polish
     * stops once it is certainly converging onto that pose (gauss_newton) */
    if (n_seeds > 0 && explained(*res, *red) <= SHOULDER_ACCEPT_FACTOR * sigma) {
        if (!*have_jac) {
            shoulder_gen_ik_jacobian(c, th, jac_th);
            *have_jac = 1;
        }
        answer.theta = th;
        answer.jac = jac_th;
        answer.sigma = sigma;
        near = &answer;
    }
    for (k = 0; k < n_seeds; ++k) {
        if (!polish(c, rho, seeds + 3 * k, near, &cand[n_cand])) continue;
        if (!accepted(&cand[n_cand], sigma, factor)) continue;
        if (!*have_jac) {
            shoulder_gen_ik_jacobian(c, th, jac_th);
            *have_jac = 1;
        }
        if (cramer_rao_distance(jac_th, th, cand[n_cand].theta, sigma) > SHOULDER_DISTINCT_FACTOR) {
            ++n_cand;
        }
    }
    if (n_cand == 0) return SHOULDER_OK;
    copy_in(before, th, 3);
    status = choose(sigma, factor, th, res, red, null, jac_th, cand, n_cand);
    if (status == SHOULDER_OK && rounds > 0
        && (th[0] != before[0] || th[1] != before[1] || th[2] != before[2])) {
        double r2 = *res, d2 = *red, t2[3], n2[4], j2[12];
        int have2 = 1;
        copy_in(t2, th, 3);
        copy_in(n2, null, 4);
        copy_in(j2, jac_th, 12);
        status = candidates(c, rho, sigma, factor, alt_margin, t2, &r2, &d2, n2, j2, &have2, 0);
        if (status != SHOULDER_OK) return status; /* the second round only flags */
    }
    return status;
}

/* Shoulder.fk(method="closed", refine=False), check for check (strategies.py), from the
 * closed form's outputs f (fk_closed's, or the fast kernel's on the Cramer branch) for the
 * valid input rho (a copy: out may overlap the caller's). */
static int fk_checks(const shoulder_coefficients *c, const double rho[4], double sigma,
                     double factor, double half_range, const shoulder_internal_first_pass *f,
                     shoulder_fk_result *out)
{
    double th[3], res = f->residual, red = f->redundancy, null[4], jac[12];
    int status = SHOULDER_OK, have_jac = 0;
    int k;
    for (k = 0; k < 3; ++k) out->raw_theta[k] = th[k] = f->theta[k];
    for (k = 0; k < 4; ++k) null[k] = f->null[k];
    if (!(f->reach > 0.0) || !(f->disc >= 0.0) || !isfinite(th[0]) || !isfinite(th[1])
        || !isfinite(th[2])) {
        status = SHOULDER_UNREACHABLE;
    } else if (f->margin < 2.0 * factor * sigma) {
        status = SHOULDER_SINGULAR;
    }
    /* 1. within ACCEPT_FACTOR sigma of the maximum-likelihood pose, else polish */
    if (status == SHOULDER_OK && !(explained(res, red) <= SHOULDER_ACCEPT_FACTOR * sigma)) {
        polished p;
        polish(c, rho, th, NULL, &p);
        for (k = 0; k < 3; ++k) th[k] = p.theta[k];
        for (k = 0; k < 4; ++k) null[k] = p.null[k];
        for (k = 0; k < 12; ++k) jac[k] = p.jac[k];
        have_jac = 1;
        res = p.residual;
        red = p.redundancy;
        /* off the ML pose with consistent legs: not converged; with inconsistent legs the
         * candidates below decide (another pose may explain them), else INCONSISTENT */
        if ((!p.converged || !(explained(res, red) <= SHOULDER_ACCEPT_FACTOR * sigma))
            && fabs(red) <= factor * sigma) {
            status = SHOULDER_NOT_CONVERGED;
        }
    }
    /* 2. ambiguity: a second, distinct pose near an alternative of the closed form
     *    (strategies._ambiguous, the same rule) */
    if (status == SHOULDER_OK) {
        status = candidates(c, rho, sigma, factor, f->alt_margin, th, &res, &red, null, jac,
                            &have_jac, 1);
    }
    /* 3. consistency, 4. the workspace beyond the noise */
    if (status == SHOULDER_OK && !(fabs(red) <= factor * sigma)) {
        status = SHOULDER_INCONSISTENT;
    }
    if (status == SHOULDER_OK && out_of_workspace(c, th, have_jac ? jac : NULL, sigma, factor, half_range)) {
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

/* The input checks of fk_core: the status (OK: go on), every output NaN otherwise. */
static int fk_input(const double rho[4], double sigma, double factor, double half_range,
                    shoulder_fk_result *out)
{
    const int status = valid_checks(sigma, factor, half_range) ? check_legs(rho, -1)
                                                                 : SHOULDER_INVALID_ARGUMENT;
    if (status != SHOULDER_OK) {
        set_nan(out->theta, 3);
        set_nan(out->raw_theta, 3);
        set_nan(out->detectable, 4);
        out->residual = NAN;
        out->redundancy = NAN;
    }
    return status;
}

/* Every check from the closed form fk_closed.  rho is copied before any output is written
 * (out may overlap it). */
static int fk_core(const shoulder_coefficients *c, const double rho_in[4], double sigma,
                   double factor, double half_range, shoulder_fk_result *out)
{
    double rho[4], det, branch, sin_angle;
    shoulder_internal_first_pass f;
    int status;
    copy_in(rho, rho_in, 4);
    status = fk_input(rho, sigma, factor, half_range, out);
    if (status != SHOULDER_OK) return status;
    shoulder_gen_fk_closed(c, rho, f.theta, &det, &f.residual, &f.redundancy, &branch,
                           &f.reach, &sin_angle, &f.disc, &f.margin, f.null, f.alt_margin);
    (void)det;
    (void)branch;
    (void)sin_angle;
    return fk_checks(c, rho, sigma, factor, half_range, &f, out);
}

int shoulder_internal_fk_core(const shoulder_coefficients *c, const double rho[4], double sigma,
                              double factor, double half_range, shoulder_fk_result *out)
{
    return fk_core(c, rho, sigma, factor, half_range, out);
}

int shoulder_internal_fk_checks(const shoulder_coefficients *c, const double rho_in[4],
                                double sigma, double factor, double half_range,
                                const shoulder_internal_first_pass *f, shoulder_fk_result *out)
{
    double rho[4];
    int status;
    copy_in(rho, rho_in, 4);
    status = fk_input(rho, sigma, factor, half_range, out);
    if (status != SHOULDER_OK) return status;
    return fk_checks(c, rho, sigma, factor, half_range, f, out);
}

int shoulder_internal_valid_checks(double sigma, double factor, double half_range)
{
    return valid_checks(sigma, factor, half_range);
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

/* The generated kernels of one excluded leg (0..3): closed-form candidates, Newton step. */
typedef void (*candidates_fn)(const shoulder_coefficients *, const double *, double *,
                              double *);
typedef void (*step_fn)(const shoulder_coefficients *, const double *, const double *,
                        double *, double *, double *);
static const candidates_fn CANDIDATES[4] = {
    shoulder_gen_fk_three_candidates_0, shoulder_gen_fk_three_candidates_1,
    shoulder_gen_fk_three_candidates_2, shoulder_gen_fk_three_candidates_3};
static const step_fn STEPS[4] = {shoulder_gen_fk_three_step_0, shoulder_gen_fk_three_step_1,
                                 shoulder_gen_fk_three_step_2, shoulder_gen_fk_three_step_3};

/* Seeds per sample: the four closed-form candidates, each re-solved at its corrected legs,
 * and theta0 (forward.M, forward.CLOSED_SEEDS). */
#define THREE_SEEDS SHOULDER_INTERNAL_THREE_SEEDS
#define THREE_CLOSED SHOULDER_INTERNAL_THREE_CLOSED

static int all_finite3(const double x[3])
{
    return isfinite(x[0]) && isfinite(x[1]) && isfinite(x[2]);
}

/* Polish th[3] by Newton on the three legs (at most SHOULDER_THREE_MAX_ITER steps of the
 * model's step, until every |step| < SHOULDER_THREE_STEP_TOL or every used leg's residual
 * is within SHOULDER_THREE_RESIDUAL_TOL; a step above SHOULDER_THREE_MAX_STEP abandons the
 * seed); spread[3] gets sqrt(diag (J3^T J3)^-1) at the final pose (at the last pose tried
 * if not converged).  Returns 1 if converged; th is then the polished pose, else it is left
 * at the seed (forward.three_leg_candidates). */
static int polish_three(const shoulder_internal_three_model *m, const double rho[4],
                        int excluded_leg, double th[3], double spread[3])
{
    double x[3], step[3], res[3];
    int it, i;
    for (i = 0; i < 3; ++i) {
        x[i] = th[i];
        spread[i] = NAN;
    }
    if (!all_finite3(x)) return 0;
    for (it = 0; it < SHOULDER_THREE_MAX_ITER; ++it) {
        double big = 0.0;
        int small = 1;
        m->step(m->ctx, rho, excluded_leg, x, step, res, spread);
        for (i = 0; i < 3; ++i) {
            if (!(fabs(step[i]) <= SHOULDER_THREE_MAX_STEP)) return 0; /* and finite */
        }
        for (i = 0; i < 3; ++i) {
            x[i] += step[i];
            big = fabs(step[i]) > big ? fabs(step[i]) : big;
            if (!(fabs(res[i]) <= SHOULDER_THREE_RESIDUAL_TOL)) small = 0;
        }
        if (big < SHOULDER_THREE_STEP_TOL || small) {
            if (!all_finite3(x)) return 0;
            m->step(m->ctx, rho, excluded_leg, x, step, res, spread);
            for (i = 0; i < 3; ++i) th[i] = x[i];
            return 1;
        }
    }
    return 0;
}

static int within(const double a[3], const double b[3], const double tol[3], double extra)
{
    int i;
    for (i = 0; i < 3; ++i) {
        if (!(fabs(a[i] - b[i]) <= tol[i] + extra)) return 0;
    }
    return 1;
}

void shoulder_internal_three_seeds(const shoulder_coefficients *c, const double base[4],
                                   shoulder_internal_seed_legs seed_legs, const void *ctx,
                                   const double rho[4], int excluded_leg, double th[][3],
                                   int real[])
{
    double args[24], disc[8], args2[24], disc2[8], rs[4], rp[4];
    int i, j;
    CANDIDATES[excluded_leg](c, base, args, disc);
    for (j = 0; j < 4; ++j) {
        for (i = 0; i < 3; ++i) th[j][i] = atan2(args[6 * j + 2 * i], args[6 * j + 2 * i + 1]);
        real[j] = disc[2 * j] >= 0.0 && disc[2 * j + 1] >= 0.0;
    }
    for (j = 0; j < 4; ++j) {
        if (seed_legs) {
            seed_legs(ctx, rho, th[j], rs);
            shoulder_gen_fk_three_corrected_legs(c, rs, th[j], rp);
        } else {
            shoulder_gen_fk_three_corrected_legs(c, base, th[j], rp);
        }
        CANDIDATES[excluded_leg](c, rp, args2, disc2);
        for (i = 0; i < 3; ++i) {
            th[4 + j][i] = atan2(args2[6 * j + 2 * i], args2[6 * j + 2 * i + 1]);
        }
        real[4 + j] = disc2[2 * j] >= 0.0 && disc2[2 * j + 1] >= 0.0;
    }
}

/* The eight closed-form seeds of the eq 8 model (forward.three_leg_seeds): the four
 * candidates, then candidate j of the closed form at the legs corrected at candidate j. */
static void sym_seeds(const void *ctx, const double rho[4], int excluded_leg,
                      double th[][3], int real[])
{
    shoulder_internal_three_seeds((const shoulder_coefficients *)ctx, rho, NULL, NULL, rho,
                                  excluded_leg, th, real);
}

/* The eq 8 model's Newton step on three legs (forward.symmetric_step). */
static void sym_step(const void *ctx, const double rho[4], int excluded_leg,
                     const double theta[3], double step[3], double res[3], double spread[3])
{
    STEPS[excluded_leg]((const shoulder_coefficients *)ctx, rho, theta, step, res, spread);
}

/* x clipped to [-bound, bound], NaN kept (forward._clip). */
static double clip_box(double x, double bound)
{
    return x < -bound ? -bound : (x > bound ? bound : x);
}

/* The three used legs' residual rho - ik(theta) r[3] (m) and Jacobian J[3][3] (m/rad, leg
 * by angle) at theta (forward.symmetric_residual); returns |r|^2. */
static double sym_residual(const void *ctx, const double rho[4], int excluded_leg,
                           const double theta[3], double r[3], double J[3][3])
{
    const shoulder_coefficients *c = (const shoulder_coefficients *)ctx;
    double ik[4], jac[12];
    int i, k, m = 0;
    shoulder_gen_ik(c, theta, ik);
    shoulder_gen_ik_jacobian(c, theta, jac);
    for (k = 0; k < 4; ++k) {
        if (k == excluded_leg) continue;
        r[m] = rho[k] - ik[k];
        for (i = 0; i < 3; ++i) J[m][i] = jac[3 * k + i];
        ++m;
    }
    return (r[0] * r[0] + r[1] * r[1]) + r[2] * r[2];
}

/* The eq 8 leg check (forward.leg_check): redundancy, rho - ik per leg, the unit null. */
static void sym_leg_check(const void *ctx, const double rho[4], const double theta[3],
                          double *redundancy, double legs[4], double null4[4])
{
    double res4;
    shoulder_gen_leg_check((const shoulder_coefficients *)ctx, rho, theta, &res4, redundancy,
                           legs, null4);
}

void shoulder_internal_solve3(double a[3][3], const double b[3], double x[3])
{
    const double c00 = a[1][1] * a[2][2] - a[1][2] * a[2][1];
    const double c01 = a[1][2] * a[2][0] - a[1][0] * a[2][2];
    const double c02 = a[1][0] * a[2][1] - a[1][1] * a[2][0];
    const double det = (a[0][0] * c00 + a[0][1] * c01) + a[0][2] * c02;
    const double c10 = a[0][2] * a[2][1] - a[0][1] * a[2][2];
    const double c11 = a[0][0] * a[2][2] - a[0][2] * a[2][0];
    const double c12 = a[0][1] * a[2][0] - a[0][0] * a[2][1];
    const double c20 = a[0][1] * a[1][2] - a[0][2] * a[1][1];
    const double c21 = a[0][2] * a[1][0] - a[0][0] * a[1][2];
    const double c22 = a[0][0] * a[1][1] - a[0][1] * a[1][0];
    x[0] = ((c00 * b[0] + c10 * b[1]) + c20 * b[2]) / det;
    x[1] = ((c01 * b[0] + c11 * b[1]) + c21 * b[2]) / det;
    x[2] = ((c02 * b[0] + c12 * b[1]) + c22 * b[2]) / det;
}

/* forward.workspace_search from one seed: a local minimum of |rho3 - ik3(theta)| over the
 * box |theta_i| <= bound by Levenberg-Marquardt (at most SHOULDER_THREE_SEARCH_ITER trial
 * steps; an angle at a bound whose gradient points out is held there; a step is clipped
 * into the box and kept only if it lowers |r|; stop once a trial step moves every angle
 * less than SHOULDER_THREE_SEARCH_STEP_TOL or |r| <= SHOULDER_THREE_RESIDUAL_TOL).  x[3]
 * gets the pose; returns |r| (m), NaN where the seed is not finite. */
static double workspace_search(const shoulder_internal_three_model *m, const double rho[4],
                               int excluded_leg, const double seed[3], double bound,
                               double x[3])
{
    double r[3], J[3][3], f, lam = SHOULDER_THREE_SEARCH_LAMBDA;
    int it, i, j, k;
    for (i = 0; i < 3; ++i) x[i] = clip_box(seed[i], bound);
    f = m->residual(m->ctx, rho, excluded_leg, x, r, J);
    if (!isfinite(f)) return NAN;
    for (it = 0; it < SHOULDER_THREE_SEARCH_ITER
                 && !(f <= SHOULDER_THREE_RESIDUAL_TOL * SHOULDER_THREE_RESIDUAL_TOL); ++it) {
        double g[3], a[3][3], d[3], xn[3], rn[3], Jn[3][3], fn;
        int held[3], small = 1;
        for (i = 0; i < 3; ++i) {
            g[i] = (J[0][i] * r[0] + J[1][i] * r[1]) + J[2][i] * r[2];
            held[i] = (x[i] >= bound && g[i] > 0.0) || (x[i] <= -bound && g[i] < 0.0);
        }
        for (i = 0; i < 3; ++i) {
            for (j = 0; j < 3; ++j) {
                a[i][j] = (J[0][i] * J[0][j] + J[1][i] * J[1][j]) + J[2][i] * J[2][j];
            }
        }
        for (i = 0; i < 3; ++i) a[i][i] = a[i][i] + lam * a[i][i];
        for (i = 0; i < 3; ++i) {
            if (!held[i]) continue;
            for (j = 0; j < 3; ++j) {
                a[i][j] = 0.0;
                a[j][i] = 0.0;
            }
            a[i][i] = 1.0;
            g[i] = 0.0;
        }
        shoulder_internal_solve3(a, g, d);
        for (i = 0; i < 3; ++i) {
            xn[i] = clip_box(x[i] + d[i], bound);
            if (!(fabs(xn[i] - x[i]) < SHOULDER_THREE_SEARCH_STEP_TOL)) small = 0;
        }
        fn = m->residual(m->ctx, rho, excluded_leg, xn, rn, Jn);
        if (fn < f) {
            for (i = 0; i < 3; ++i) {
                x[i] = xn[i];
                r[i] = rn[i];
                for (k = 0; k < 3; ++k) J[i][k] = Jn[i][k];
            }
            f = fn;
            lam = lam * 0.1;
        } else {
            lam = lam * 10.0;
        }
        if (small) break;
    }
    return sqrt(f);
}

void shoulder_internal_grid_start(int j, double half_range, double out[3])
{
    const double h = 0.5 * half_range;
    if (j == 0) {
        out[0] = out[1] = out[2] = 0.0;
        return;
    }
    --j;
    out[0] = (j & 4) ? h : -h;
    out[1] = (j & 2) ? h : -h;
    out[2] = (j & 1) ? h : -h;
}

/* Whether the root Newton reaches from x[3] is a new one that matters (local_root_hidden). */
static int hidden_from(const shoulder_internal_three_model *m, const double rho[4],
                       int excluded_leg, double x[3], double th[][3], const int counted[],
                       int guess, const double t0[3], double theta0_tol, double sigma,
                       double factor, double half_range)
{
    const double zero[3] = {0.0, 0.0, 0.0};
    double spread[3], rad[3];
    int i, j;
    if (!polish_three(m, rho, excluded_leg, x, spread)) return 0;
    for (i = 0; i < 3; ++i) {
        const double r = factor * sigma * spread[i];
        rad[i] = isfinite(r) ? r : INFINITY;
    }
    for (j = 0; j < THREE_SEEDS; ++j) {
        if (counted[j] && within(x, th[j], zero, SHOULDER_THREE_SAME_TOL)) return 0;
    }
    if (guess) return within(x, t0, rad, SHOULDER_THREE_MARGIN * theta0_tol);
    for (i = 0; i < 3; ++i) {
        if (!(fabs(x[i]) <= half_range + SHOULDER_WORKSPACE_TOL + rad[i])) return 0;
    }
    return 1;
}

/* forward.local_root_hidden: Newton on the three legs from the chosen branch pick[3]
 * displaced by +d and -d along each angle (d = SHOULDER_THREE_LOCAL_STEP * 2^k, k <
 * SHOULDER_THREE_LOCAL_SCALES; forward.local_starts' order; without a guess also from the
 * workspace grid) reaches a root that is none of the counted candidates (further than
 * SHOULDER_THREE_SAME_TOL from each) and lies within the margin of theta0 (in the workspace
 * without one): a near partner of a fold that every seed polished past. */
static int local_root_hidden(const shoulder_internal_three_model *m, const double rho[4],
                             int excluded_leg, const double pick[3], double th[][3],
                             const int counted[], int guess, const double t0[3],
                             double theta0_tol, double sigma, double factor, double half_range)
{
    int k, sg, ax, i;
    double d = SHOULDER_THREE_LOCAL_STEP, x[3];
    for (k = 0; k < SHOULDER_THREE_LOCAL_SCALES; ++k, d *= 2.0) {
        for (sg = 0; sg < 2; ++sg) {
            for (ax = 0; ax < 3; ++ax) {
                for (i = 0; i < 3; ++i) x[i] = pick[i];
                x[ax] += sg ? -d : d;
                if (hidden_from(m, rho, excluded_leg, x, th, counted, guess, t0, theta0_tol,
                                sigma, factor, half_range)) {
                    return 1;
                }
            }
        }
    }
    /* without a guess also the workspace grid: a missed root lies anywhere there */
    for (k = 0; !guess && k < SHOULDER_INTERNAL_GRID; ++k) {
        shoulder_internal_grid_start(k, half_range, x);
        if (hidden_from(m, rho, excluded_leg, x, th, counted, guess, t0, theta0_tol, sigma,
                        factor, half_range)) {
            return 1;
        }
    }
    return 0;
}

int shoulder_internal_three(const shoulder_internal_three_model *m, const double rho[4],
                            int excluded_leg, const double *theta0, double theta0_tol,
                            double sigma, double factor, double half_range,
                            shoulder_internal_three_out *out)
{
    double t0[3] = {0.0, 0.0, 0.0}, th[THREE_SEEDS][3], spread[THREE_SEEDS][3];
    double radius[THREE_SEEDS][3], dist[THREE_SEEDS], best[3], sq = 0.0, red, legs[4];
    double null4[4], best_d, seed[THREE_CLOSED][3], search[THREE_CLOSED][3];
    double search_res[THREE_CLOSED];
    const double zero[3] = {0.0, 0.0, 0.0};
    int real[THREE_SEEDS], conv[THREE_SEEDS], counted[THREE_SEEDS], plaus[THREE_SEEDS];
    int order[THREE_SEEDS];
    int status = SHOULDER_OK, i, j, k, count = 0, nnear = 0, pick = 0, ill = 0, merging = 0;
    int found = 0, unresolved = 0, has;
    const int guess = theta0 != NULL;
    if (guess) copy_in(t0, theta0, 3);
    /* every solution: the closed-form seeds and theta0, each polished */
    m->seeds(m->ctx, rho, excluded_leg, th, real);
    for (i = 0; i < 3; ++i) th[THREE_CLOSED][i] = guess ? t0[i] : NAN;
    real[THREE_CLOSED] = 0;
    for (j = 0; j < THREE_CLOSED; ++j) {
        for (i = 0; i < 3; ++i) seed[j][i] = th[j][i];
    }
    for (j = 0; j < THREE_SEEDS; ++j) {
        conv[j] = polish_three(m, rho, excluded_leg, th[j], spread[j]);
        counted[j] = all_finite3(th[j]) && (conv[j] || real[j]);
        for (i = 0; i < 3; ++i) {
            const double r = factor * sigma * spread[j][i];
            radius[j][i] = isfinite(r) ? r : INFINITY;
        }
    }
    /* without a guess: the workspace search from every complex or unconverged closed-form
     * seed, and from every other one's twin start 2 seed - root (the far side of its root:
     * a near-double pair of the seed model may polish to one root of the general model's
     * two), before the deduplication changes real[] */
    for (j = 0; j < THREE_CLOSED; ++j) {
        search_res[j] = NAN;
        if (!guess) {
            double start[3];
            const int resolved = real[j] && conv[j];
            for (i = 0; i < 3; ++i) start[i] = resolved ? 2.0 * seed[j][i] - th[j][i] : seed[j][i];
            search_res[j] = workspace_search(m, rho, excluded_leg, start,
                                             half_range + SHOULDER_WORKSPACE_TOL, search[j]);
        }
    }
    /* a pose an earlier candidate has is the same one (its realness too) */
    for (j = 1; j < THREE_SEEDS; ++j) {
        for (k = 0; k < j; ++k) {
            if (counted[k] && counted[j] && within(th[j], th[k], zero, SHOULDER_THREE_SAME_TOL)) {
                real[k] = real[k] || real[j];
                counted[j] = 0;
            }
        }
    }
    /* plausible: within theta0_tol + radius of theta0 (in the workspace without one); near:
     * within the margin THREE_MARGIN * theta0_tol + radius */
    for (j = 0; j < THREE_SEEDS; ++j) {
        int inside = 1, nearj;
        dist[j] = INFINITY;
        if (counted[j]) {
            dist[j] = 0.0;
            for (i = 0; i < 3; ++i) {
                const double g = fabs(th[j][i] - t0[i]);
                dist[j] = g > dist[j] ? g : dist[j];
            }
        }
        for (i = 0; i < 3; ++i) {
            if (!(fabs(th[j][i]) <= half_range + SHOULDER_WORKSPACE_TOL + radius[j][i])) {
                inside = 0;
            }
        }
        plaus[j] = counted[j] && (guess ? within(th[j], t0, radius[j], theta0_tol) : inside);
        nearj = counted[j] && (guess ? within(th[j], t0, radius[j],
                                              SHOULDER_THREE_MARGIN * theta0_tol)
                                     : plaus[j]);
        count += plaus[j];
        nnear += nearj;
        found += counted[j];
    }
    /* a complex seed whose polish failed near theta0 (in the workspace without one): a pair
     * that may be real there */
    for (j = 0; j < THREE_CLOSED; ++j) {
        if (!real[j] && !conv[j]) {
            int in = 1;
            for (i = 0; i < 3; ++i) {
                if (guess ? !(fabs(th[j][i] - t0[i]) <= SHOULDER_THREE_MARGIN * theta0_tol)
                          : !(fabs(th[j][i]) <= half_range)) {
                    in = 0;
                }
            }
            if (in) unresolved = 1;
        }
    }
    /* a workspace pose found by the search that explains the three legs within the noise
     * and is none of the candidates: a solution may be hidden there */
    for (j = 0; j < THREE_CLOSED; ++j) {
        if (search_res[j] <= factor * sigma) {
            int same = 0;
            for (k = 0; k < THREE_SEEDS; ++k) {
                if (counted[k] && within(search[j], th[k], radius[k], SHOULDER_THREE_SAME_TOL)) {
                    same = 1;
                }
            }
            if (!same) unresolved = 1;
        }
    }
    /* the nearest plausible, else the nearest converged (numpy's argmin: the first least,
     * index 0 when none qualifies) */
    best_d = (count > 0 ? plaus[0] : conv[0]) ? dist[0] : INFINITY;
    for (j = 1; j < THREE_SEEDS; ++j) {
        const double d = (count > 0 ? plaus[j] : conv[j]) ? dist[j] : INFINITY;
        if (d < best_d) {
            best_d = d;
            pick = j;
        }
    }
    has = count > 0 || conv[pick];
    for (i = 0; i < 3; ++i) best[i] = has ? th[pick][i] : NAN;
    if (count > 0) {
        for (i = 0; i < 3; ++i) {
            if (!(radius[pick][i] <= theta0_tol)) ill = 1;
        }
        for (j = 0; j < THREE_SEEDS; ++j) {
            double both[3];
            for (i = 0; i < 3; ++i) both[i] = radius[pick][i] + radius[j][i];
            if (j != pick && counted[j] && within(th[j], best, both, 0.0)) merging = 1;
        }
    }
    m->leg_check(m->ctx, rho, best, &red, legs, null4);
    for (i = 0; i < 4; ++i) {
        if (i != excluded_leg) sq += legs[i] * legs[i];
    }
    /* real solutions are even in number (eight complex, conjugate pairs): an odd count means
     * one was missed, perhaps the truth; or the chosen one was reached only from a complex
     * seed or theta0 (its partner may be missing) */
    if (count >= 2 || (count > 0 && nnear >= 2) || ill || merging
        || (count > 0 && (found % 2 == 1 || unresolved || !real[pick]))
        || (count == 1
            && local_root_hidden(m, rho, excluded_leg, best, th, counted, guess, t0,
                                 theta0_tol, sigma, factor, half_range))) {
        status = SHOULDER_SINGULAR;
    } else if (count == 1 && !conv[pick]) {
        status = SHOULDER_NOT_CONVERGED;
    } else if (count == 0) {
        status = guess ? SHOULDER_WRONG_BRANCH
                       : (found > 0 ? SHOULDER_OUT_OF_WORKSPACE : SHOULDER_UNREACHABLE);
    } else if (!(sqrt(sq / 3.0) <= factor * sigma)) {
        status = SHOULDER_NOT_CONVERGED;
    } else {
        for (i = 0; i < 3; ++i) {
            if (fabs(best[i]) > half_range + SHOULDER_WORKSPACE_TOL) {
                status = SHOULDER_OUT_OF_WORKSPACE;
            }
        }
    }
    for (i = 0; i < 3; ++i) out->pose[i] = best[i];
    out->residual = sqrt(sq / 3.0);
    out->redundancy = red;
    for (i = 0; i < 4; ++i) out->null[i] = null4[i];
    /* every distinct candidate, nearest theta0 (home without one) first: a stable sort by
     * dist (numpy's argsort kind="stable"), NaN rows for the others */
    for (j = 0; j < THREE_SEEDS; ++j) {
        int at = j;
        while (at > 0 && dist[order[at - 1]] > dist[j]) {
            order[at] = order[at - 1];
            --at;
        }
        order[at] = j;
    }
    for (j = 0; j < THREE_SEEDS; ++j) {
        for (i = 0; i < 3; ++i) {
            out->branches[j][i] = counted[order[j]] ? th[order[j]][i] : NAN;
        }
    }
    return status;
}

/* The three-leg entry points' input checks (the symmetric model): the arguments, then the
 * legs other than the excluded one (that sensor is known bad), then theta0 (t0: zeros
 * without one). */
static int three_inputs(const double rho[4], int excluded_leg, const double t0[3],
                        double theta0_tol, double sigma, double factor, double half_range)
{
    int status;
    if (excluded_leg < 0 || excluded_leg > 3 || !valid_checks(sigma, factor, half_range)
        || !shoulder_internal_valid_tol(theta0_tol)) {
        return SHOULDER_INVALID_ARGUMENT;
    }
    status = check_legs(rho, excluded_leg);
    if (status == SHOULDER_OK && !all_finite3(t0)) status = SHOULDER_NON_FINITE;
    return status;
}

int shoulder_fk_three_tol(const shoulder_coefficients *c, const double rho_in[4],
                          int excluded_leg, const double *theta0, double theta0_tol,
                          double sigma, double factor, double half_range, double theta[3],
                          double *residual, double *redundancy)
{
    const shoulder_internal_three_model model = {c, sym_seeds, sym_step, sym_residual,
                                                 sym_leg_check};
    shoulder_internal_three_out out;
    double rho[4], t0[3] = {0.0, 0.0, 0.0};
    int status, i;
    const int guess = theta0 != NULL;
    /* Inputs first: theta may be theta0 (the warm start in place) or overlap rho. */
    copy_in(rho, rho_in, 4);
    if (guess) copy_in(t0, theta0, 3);
    set_nan(theta, 3);
    if (residual) *residual = NAN;
    if (redundancy) *redundancy = NAN;
    status = three_inputs(rho, excluded_leg, t0, theta0_tol, sigma, factor, half_range);
    if (status != SHOULDER_OK) {
        return status;
    }
    status = shoulder_internal_three(&model, rho, excluded_leg, guess ? t0 : NULL, theta0_tol,
                                     sigma, factor, half_range, &out);
    if (residual) *residual = out.residual;
    if (redundancy) *redundancy = out.redundancy;
    if (status == SHOULDER_OK) {
        for (i = 0; i < 3; ++i) theta[i] = out.pose[i];
    }
    return status;
}

void shoulder_internal_three_result(const shoulder_internal_three_out *got, int status,
                                    double factor, double sigma, shoulder_three_result *out)
{
    int i, k;
    for (i = 0; i < 3; ++i) {
        out->raw_theta[i] = got->pose[i];
        out->theta[i] = status == SHOULDER_OK ? got->pose[i] : NAN;
    }
    out->residual = got->residual;
    out->redundancy = got->redundancy;
    for (k = 0; k < 4; ++k) {
        out->detectable[k] = status == SHOULDER_OK ? factor * sigma / fabs(got->null[k]) : NAN;
    }
    for (k = 0; k < THREE_SEEDS; ++k) {
        for (i = 0; i < 3; ++i) out->branches[3 * k + i] = got->branches[k][i];
    }
}

int shoulder_fk_three_full(const shoulder_coefficients *c, const double rho_in[4],
                           int excluded_leg, const double *theta0, double theta0_tol,
                           double sigma, double factor, double half_range,
                           shoulder_three_result *out)
{
    const shoulder_internal_three_model model = {c, sym_seeds, sym_step, sym_residual,
                                                 sym_leg_check};
    shoulder_internal_three_out got;
    double rho[4], t0[3] = {0.0, 0.0, 0.0};
    int status;
    const int guess = theta0 != NULL;
    copy_in(rho, rho_in, 4);
    if (guess) copy_in(t0, theta0, 3);
    set_nan((double *)out, sizeof(*out) / sizeof(double));
    status = three_inputs(rho, excluded_leg, t0, theta0_tol, sigma, factor, half_range);
    if (status != SHOULDER_OK) {
        return status;
    }
    status = shoulder_internal_three(&model, rho, excluded_leg, guess ? t0 : NULL, theta0_tol,
                                     sigma, factor, half_range, &got);
    shoulder_internal_three_result(&got, status, factor, sigma, out);
    return status;
}

size_t shoulder_fk_three_full_batch(const shoulder_coefficients *c, size_t n,
                                    const double *rho, int excluded_leg, const double *theta0,
                                    double theta0_tol, double sigma, double factor,
                                    double half_range, shoulder_three_result *out,
                                    int *status)
{
    size_t i, bad = 0;
    for (i = 0; i < n; ++i) {
        const int s = shoulder_fk_three_full(c, rho + 4 * i, excluded_leg,
                                             theta0 ? theta0 + 3 * i : NULL, theta0_tol,
                                             sigma, factor, half_range, out + i);
        if (status) status[i] = s;
        if (s != SHOULDER_OK) ++bad;
    }
    return bad;
}

int shoulder_internal_valid_tol(double theta0_tol)
{
    return theta0_tol > 0.0 && theta0_tol < 3.141592653589793 / (2.0 * SHOULDER_THREE_MARGIN);
}

int shoulder_fk_three_ex(const shoulder_coefficients *c, const double rho[4], int excluded_leg,
                         const double theta0[3], double sigma, double factor,
                         double half_range, double theta[3], double *residual,
                         double *redundancy)
{
    double t0[3];
    copy_in(t0, theta0, 3); /* theta may be theta0 */
    return shoulder_fk_three_tol(c, rho, excluded_leg, t0, SHOULDER_THREE_THETA0_TOL, sigma,
                                 factor, half_range, theta, residual, redundancy);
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
    return shoulder_fk_three_batch_tol(c, n, rho, excluded_leg, theta0,
                                       SHOULDER_THREE_THETA0_TOL, sigma, factor, half_range,
                                       theta, residual, redundancy, status);
}

size_t shoulder_fk_three_batch_tol(const shoulder_coefficients *c, size_t n, const double *rho,
                                   int excluded_leg, const double *theta0, double theta0_tol,
                                   double sigma, double factor, double half_range,
                                   double *theta, double *residual, double *redundancy,
                                   int *status)
{
    size_t i, bad = 0;
    for (i = 0; i < n; ++i) {
        const int s = shoulder_fk_three_tol(c, rho + 4 * i, excluded_leg,
                                            theta0 ? theta0 + 3 * i : NULL, theta0_tol, sigma,
                                            factor, half_range, theta + 3 * i,
                                            residual ? residual + i : NULL,
                                            redundancy ? redundancy + i : NULL);
        if (status) status[i] = s;
        if (s != SHOULDER_OK) ++bad;
    }
    return bad;
}
