/* General-model FK in C99; see general_fk.h.  The twin of shoulder_sym/general.py. */
#include "general_fk.h"

#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "fk_internal.h"
#include "shoulder_gen_inline.h"
#include "vector_libm.h"

/* Samples per block: a multiple of the widest vector (8 doubles: no scalar tail in the passes'
 * loops; 72 against 60 measured ~5 % faster), not a power of two (no 4K aliasing); the
 * block's arrays stay in L1, and one block (27 KB) on the stack fits a small thread stack
 * (the lanes block is on the heap). */
#define GENERAL_BLOCK 72
/* The candidate search's grid of starts: home and (+-h/2)^3 (forward.grid_starts). */
#define GENERAL_GRID SHOULDER_INTERNAL_GRID

#if defined(__GNUC__) || defined(__clang__)
#define GENERAL_PASS SHOULDER_TARGET_CLONES __attribute__((noinline))
#else
#define GENERAL_PASS SHOULDER_TARGET_CLONES
#endif

typedef struct {
    double S[9][GENERAL_BLOCK];
    double y[3][GENERAL_BLOCK], x[3][GENERAL_BLOCK], theta[3][GENERAL_BLOCK];
    double step[3][GENERAL_BLOCK], minors[3][GENERAL_BLOCK];
    double residual[GENERAL_BLOCK], redundancy[GENERAL_BLOCK], null[4][GENERAL_BLOCK];
    double mirror[GENERAL_BLOCK], alt[2][GENERAL_BLOCK], qc[4][GENERAL_BLOCK];
    double reach[2][GENERAL_BLOCK], sin_angle[2][GENERAL_BLOCK];
    /* as lanes (a compacted set of samples or candidates): their legs and owners */
    double rho[4 * GENERAL_BLOCK];
    size_t at[GENERAL_BLOCK];
} general_block;

/* What the batch loop does with a sample after a pass (classify). */
enum { GENERAL_ANSWER, GENERAL_EXTEND, GENERAL_SCREEN, GENERAL_RESOLVE };

void shoulder_general_init(shoulder_general *g, const double parameters[28], int steps,
                           double model_err)
{
    shoulder_legmodel_init(&g->legs, parameters);
    shoulder_gen_general_fk_seed_constants(g->legs.model, g->kseed);
    shoulder_gen_general_fk_step_constants(g->legs.model, g->kstep);
    shoulder_gen_general_fk_check_constants(g->legs.model, g->kcheck);
    shoulder_gen_general_fk_newton_constants(g->legs.model, g->knewton);
    g->steps = steps < 0 ? 0 : steps;
    g->model_err = model_err;
}

/* Pass 1: the seed of samples [0, n) into b->S (and its check values). */
GENERAL_PASS
static void seed_pass(const double *restrict k_in, size_t n, const double *restrict rho,
                      general_block *restrict b)
{
    double k[SHOULDER_GEN_GENERAL_FK_SEED_CONSTANTS_SIZE];
    size_t i;
    for (i = 0; i < SHOULDER_GEN_GENERAL_FK_SEED_CONSTANTS_SIZE; ++i) k[i] = k_in[i];
    for (i = 0; i < n; ++i) {
        double r[4], qc[4], reach[2], sa[2], alt[2];
        r[0] = rho[4 * i];
        r[1] = rho[4 * i + 1];
        r[2] = rho[4 * i + 2];
        r[3] = rho[4 * i + 3];
        shoulder_gen_general_fk_seed(k, r, &b->S[0][i], &b->S[1][i], &b->S[2][i], &b->S[3][i],
                                     &b->S[4][i], &b->S[5][i], &b->S[6][i], &b->S[7][i],
                                     &b->S[8][i], qc, reach, sa, alt);
        b->qc[0][i] = qc[0];
        b->qc[1][i] = qc[1];
        b->qc[2][i] = qc[2];
        b->qc[3][i] = qc[3];
        b->reach[0][i] = reach[0];
        b->reach[1][i] = reach[1];
        b->sin_angle[0][i] = sa[0];
        b->sin_angle[1][i] = sa[1];
        b->alt[0][i] = alt[0];
        b->alt[1][i] = alt[1];
    }
}

/* S of the starts theta0 (n x 3) into b->S. */
static void start_pass(size_t n, const double *theta0, general_block *b)
{
    size_t i;
    for (i = 0; i < n; ++i) {
        shoulder_gen_general_fk_rotation(theta0 + 3 * i, &b->S[0][i], &b->S[1][i],
                                         &b->S[2][i], &b->S[3][i], &b->S[4][i], &b->S[5][i],
                                         &b->S[6][i], &b->S[7][i], &b->S[8][i]);
    }
}

/* Pass 2: one Gauss-Newton step on b->S (in place). */
GENERAL_PASS
static void step_pass(const double *restrict k_in, size_t n, const double *restrict rho,
                      general_block *restrict b)
{
    double k[SHOULDER_GEN_GENERAL_FK_STEP_CONSTANTS_SIZE];
    size_t i;
    for (i = 0; i < SHOULDER_GEN_GENERAL_FK_STEP_CONSTANTS_SIZE; ++i) k[i] = k_in[i];
    for (i = 0; i < n; ++i) {
        double r[4], S[9];
        int j;
        r[0] = rho[4 * i];
        r[1] = rho[4 * i + 1];
        r[2] = rho[4 * i + 2];
        r[3] = rho[4 * i + 3];
        for (j = 0; j < 9; ++j) S[j] = b->S[j][i];
        shoulder_gen_general_fk_step(k, r, S, &b->S[0][i], &b->S[1][i], &b->S[2][i],
                                     &b->S[3][i], &b->S[4][i], &b->S[5][i], &b->S[6][i],
                                     &b->S[7][i], &b->S[8][i]);
    }
}

/* The Gauss-Newton check of the polish over samples [lo, n) (the next step, leg check,
 * mirror bound, atan2 arguments); the step is applied: b->S becomes S R(w). */
GENERAL_PASS
static void check_pass(const double *restrict k_in, size_t lo, size_t n,
                       const double *restrict rho, general_block *restrict b)
{
    double k[SHOULDER_GEN_GENERAL_FK_CHECK_CONSTANTS_SIZE];
    size_t i;
    for (i = 0; i < SHOULDER_GEN_GENERAL_FK_CHECK_CONSTANTS_SIZE; ++i) k[i] = k_in[i];
    for (i = lo; i < n; ++i) {
        double r[4], S[9], w[3], ay[3], ax[3], res, red, nl[4], mb, Sn[9];
        int j;
        r[0] = rho[4 * i];
        r[1] = rho[4 * i + 1];
        r[2] = rho[4 * i + 2];
        r[3] = rho[4 * i + 3];
        for (j = 0; j < 9; ++j) S[j] = b->S[j][i];
        shoulder_gen_general_fk_check(k, r, S, w, ay, ax, &res, &red, nl, &mb, &Sn[0], &Sn[1],
                                      &Sn[2], &Sn[3], &Sn[4], &Sn[5], &Sn[6], &Sn[7], &Sn[8]);
        for (j = 0; j < 3; ++j) {
            b->step[j][i] = w[j];
            b->y[j][i] = ay[j];
            b->x[j][i] = ax[j];
        }
        for (j = 0; j < 4; ++j) b->null[j][i] = nl[j];
        for (j = 0; j < 9; ++j) b->S[j][i] = Sn[j];
        b->residual[i] = res;
        b->redundancy[i] = red;
        b->mirror[i] = mb;
    }
}

/* Pass 3: the Newton check over samples [lo, n) (the step and the Newton matrix's minors,
 * leg check after the step, mirror bound, atan2 arguments); the step is applied: b->S
 * becomes S R(w). */
GENERAL_PASS
static void newton_pass(const double *restrict k_in, size_t lo, size_t n,
                        const double *restrict rho, general_block *restrict b)
{
    double k[SHOULDER_GEN_GENERAL_FK_NEWTON_CONSTANTS_SIZE];
    size_t i;
    for (i = 0; i < SHOULDER_GEN_GENERAL_FK_NEWTON_CONSTANTS_SIZE; ++i) k[i] = k_in[i];
    for (i = lo; i < n; ++i) {
        double r[4], S[9], w[3], ay[3], ax[3], res, red, nl[4], mb, mn[3], Sn[9];
        int j;
        r[0] = rho[4 * i];
        r[1] = rho[4 * i + 1];
        r[2] = rho[4 * i + 2];
        r[3] = rho[4 * i + 3];
        for (j = 0; j < 9; ++j) S[j] = b->S[j][i];
        shoulder_gen_general_fk_newton(k, r, S, w, ay, ax, &res, &red, nl, &mb, mn, &Sn[0],
                                       &Sn[1], &Sn[2], &Sn[3], &Sn[4], &Sn[5], &Sn[6], &Sn[7],
                                       &Sn[8]);
        for (j = 0; j < 3; ++j) {
            b->step[j][i] = w[j];
            b->minors[j][i] = mn[j];
            b->y[j][i] = ay[j];
            b->x[j][i] = ax[j];
        }
        for (j = 0; j < 4; ++j) b->null[j][i] = nl[j];
        for (j = 0; j < 9; ++j) b->S[j][i] = Sn[j];
        b->residual[i] = res;
        b->redundancy[i] = red;
        b->mirror[i] = mb;
    }
}

static int all_finite(const double *x, int n)
{
    int k;
    for (k = 0; k < n; ++k) {
        if (!isfinite(x[k])) return 0;
    }
    return 1;
}

/* The S of sample (or lane) i is finite. */
static int all_finite_col(const general_block *b, size_t i)
{
    int k;
    for (k = 0; k < 9; ++k) {
        if (!isfinite(b->S[k][i])) return 0;
    }
    return 1;
}

/* Every |w_i| <= tol (NaN: no), branch-free. */
static int within3(double w0, double w1, double w2, double tol)
{
    return (fabs(w0) <= tol) & (fabs(w1) <= tol) & (fabs(w2) <= tol);
}

/* general.newton_certified: the Newton step w within SHOULDER_GENERAL_NEWTON_TOL and the
 * Newton matrix positive definite (its leading minors m > 0), branch-free. */
static int newton_certified(double w0, double w1, double w2, double m0, double m1, double m2)
{
    return within3(w0, w1, w2, SHOULDER_GENERAL_NEWTON_TOL) & (m0 > 0.0) & (m1 > 0.0)
           & (m2 > 0.0);
}

/* |J (other - theta)| / sigma with J the general leg Jacobian (4x3) at theta: the
 * operations of general.py's _cr_distance. */
static double cr_distance(const double jac[12], const double theta[3], const double other[3],
                          double sigma)
{
    double dx[3], s = 0.0;
    int i;
    for (i = 0; i < 3; ++i) dx[i] = other[i] - theta[i];
    for (i = 0; i < 4; ++i) {
        const double d = jac[3 * i] * dx[0] + jac[3 * i + 1] * dx[1] + jac[3 * i + 2] * dx[2];
        s += d * d;
    }
    return sqrt(s) / sigma;
}

/* J^T J at theta (general.py's _normal: sums over the legs in order). */
static void normal_at(const shoulder_legmodel *m, const double theta[3], double jac[12],
                      double N[9])
{
    int i, j;
    shoulder_gen_legmodel_ik_jacobian(m->model, theta, jac);
    for (i = 0; i < 3; ++i) {
        for (j = 0; j < 3; ++j) {
            N[3 * i + j] = jac[i] * jac[j] + jac[3 + i] * jac[3 + j] + jac[6 + i] * jac[6 + j]
                           + jac[9 + i] * jac[9 + j];
        }
    }
}

/* general.py's _outside: beyond the workspace by more than the noise margin. */
static int outside(const shoulder_legmodel *m, const double th[3], double sigma, double factor,
                   double half_range)
{
    double jw[12], N[9], a, b, c, d, e, f, c00, c11, c22, det, diag[3];
    int k, out = 0;
    for (k = 0; k < 3; ++k) {
        if (fabs(th[k]) > half_range + SHOULDER_WORKSPACE_TOL) out = 1;
    }
    if (!out) return 0;
    normal_at(m, th, jw, N);
    a = N[0], b = N[1], c = N[2], d = N[4], e = N[5], f = N[8];
    c00 = d * f - e * e;
    c11 = a * f - c * c;
    c22 = a * d - b * b;
    det = a * c00 + b * (c * e - b * f) + c * (b * e - c * d);
    diag[0] = c00 / det;
    diag[1] = c11 / det;
    diag[2] = c22 / det;
    out = 0;
    for (k = 0; k < 3; ++k) {
        const double margin = (factor + SHOULDER_ACCEPT_FACTOR) * sigma * sqrt(diag[k]);
        if (fabs(th[k]) > half_range + SHOULDER_WORKSPACE_TOL + margin) out = 1;
    }
    return out;
}

/* The current solver (general.py's _solver): Gauss-Newton on the angles from the nearest
 * symmetric model's full closed form on rho - o, or from theta0; canonical. */
static int solver(const shoulder_legmodel *m, const double work[4], const double *theta0,
                  double sigma, double factor, double th[3], int *seed_bad, int *ambiguous)
{
    const double *offset = m->model + 24;
    int k, conv;
    *seed_bad = *ambiguous = 0;
    if (theta0 == NULL) {
        double eff[4], det, cres, cred, branch, reach, sin_angle, disc, margin, cnull[4];
        double am[2];
        for (k = 0; k < 4; ++k) eff[k] = work[k] - offset[k];
        shoulder_gen_fk_closed(&m->seed, eff, th, &det, &cres, &cred, &branch, &reach,
                               &sin_angle, &disc, &margin, cnull, am);
        *seed_bad = !((reach > 0.0) && (disc >= 0.0) && all_finite(th, 3));
        if (*seed_bad) th[0] = th[1] = th[2] = 0.0;
        *ambiguous = margin < 2.0 * factor * sigma;
    } else {
        for (k = 0; k < 3; ++k) th[k] = theta0[k];
    }
    conv = shoulder_legmodel_gauss_newton_(m, work, th);
    if (all_finite(th, 3)) shoulder_internal_canonical(th);
    return conv;
}

/* general.py's polish: Gauss-Newton on the rotation (the check kernel, step by step) from
 * the angles theta (overwritten) until the step certifies, the Newton check from the first
 * uncertified step within SHOULDER_GENERAL_NEWTON_NEAR (certified as the fast pass), or
 * SHOULDER_LEGMODEL_MAX_ITER steps; 1 if it certified (theta, residual, redundancy, null
 * then set). */
static int polish(const shoulder_general *g, const double rho[4], double theta[3],
                  double *residual, double *redundancy, double null[4])
{
    double S[9], w[3], ay[3], ax[3], res, red, nl[4], mb, mn[3], Sn[9];
    int it, k, newton = 0;
    shoulder_gen_general_fk_rotation(theta, &S[0], &S[1], &S[2], &S[3], &S[4], &S[5], &S[6],
                                     &S[7], &S[8]);
    if (!all_finite(S, 9)) return 0;
    for (it = 0; it < SHOULDER_LEGMODEL_MAX_ITER; ++it) {
        int done;
        if (newton) {
            shoulder_gen_general_fk_newton(g->knewton, rho, S, w, ay, ax, &res, &red, nl, &mb, mn,
                                           &Sn[0], &Sn[1], &Sn[2], &Sn[3], &Sn[4], &Sn[5],
                                           &Sn[6], &Sn[7], &Sn[8]);
            done = newton_certified(w[0], w[1], w[2], mn[0], mn[1], mn[2]);
        } else {
            shoulder_gen_general_fk_check(g->kcheck, rho, S, w, ay, ax, &res, &red, nl, &mb,
                                          &Sn[0], &Sn[1], &Sn[2], &Sn[3], &Sn[4], &Sn[5], &Sn[6],
                                          &Sn[7], &Sn[8]);
            done = within3(w[0], w[1], w[2], SHOULDER_GENERAL_CERTIFY_TOL);
            if (!done && within3(w[0], w[1], w[2], SHOULDER_GENERAL_NEWTON_NEAR)) {
                newton = 1; /* from the next step on */
            }
        }
        if (done) {
            for (k = 0; k < 3; ++k) theta[k] = atan2(ay[k], ax[k]);
            for (k = 0; k < 4; ++k) null[k] = nl[k];
            *residual = res;
            *redundancy = red;
            return 1;
        }
        if (!all_finite(Sn, 9)) return 0;
        for (k = 0; k < 9; ++k) S[k] = Sn[k];
    }
    return 0;
}

static double explained_of(double res, double red)
{
    const double e2 = 4.0 * res * res - red * red;
    return sqrt(e2 > 0.0 ? e2 : 0.0);
}

/* A polished candidate: its pose, leg check, and whether it passes and is distinct. */
typedef struct {
    double theta[3], residual, redundancy, null[4];
} candidate;

/* The samples the fast pass does not answer (general.py's _resolve, sample by sample).
 * th, res, red, nl: the fast pass's values in, the answer out. */
static int resolve(const shoulder_general *g, const double rho_in[4], const double *theta0,
                   const double *seeded, int cert, int cramer, const double alt[2],
                   const double qc[4], double sigma, double factor, double half_range,
                   double th[3], double *res, double *red, double nl[4])
{
    const shoulder_legmodel *m = &g->legs;
    const double *offset = m->model + 24;
    const double fs = factor * sigma;
    double work[4], jac[12], N[9], legres[4];
    int k, status = SHOULDER_OK, conv, seed_bad = 0, ambiguous = 0, fin, explains, consistent;
    int live, every, found, singular = 0;
    double other[3];
    candidate cand[4 + GENERAL_GRID];
    int ncand = 0;
    for (k = 0; k < 4; ++k) {
        if (!isfinite(rho_in[k])) status = SHOULDER_NON_FINITE;
    }
    if (status == SHOULDER_OK) {
        for (k = 0; k < 4; ++k) {
            if (!(rho_in[k] - offset[k] > 0.0)) status = SHOULDER_NON_POSITIVE;
        }
    }
    if (status != SHOULDER_OK) {
        const double zero[3] = {0.0, 0.0, 0.0};
        shoulder_gen_legmodel_ik(m->model, zero, work);
    } else {
        for (k = 0; k < 4; ++k) work[k] = rho_in[k];
    }
    conv = cert && all_finite(th, 3);
    other[0] = other[1] = other[2] = NAN;
    if (!conv || (theta0 == NULL && !cramer)) {
        double sth[3];
        int sb, amb;
        const int cv = solver(m, work, theta0, sigma, factor, sth, &sb, &amb);
        if (!conv) {
            for (k = 0; k < 3; ++k) th[k] = sth[k];
            conv = cv;
            seed_bad = sb;
            ambiguous = amb;
        } else {
            for (k = 0; k < 3; ++k) other[k] = sth[k];
        }
    }
    shoulder_gen_legmodel_leg_check(m->model, work, th, res, red, legres, nl);
    fin = all_finite(th, 3);
    {
        const double zero[3] = {0.0, 0.0, 0.0};
        normal_at(m, fin ? th : zero, jac, N);
    }
    explains = conv && explained_of(*res, *red) <= SHOULDER_ACCEPT_FACTOR * sigma;
    consistent = fabs(*red) <= fs;
    found = explains && consistent;
    live = status == SHOULDER_OK; /* valid input */
    every = live && (!found || g->model_err == INFINITY);
    if (live) {
        double starts[4 + GENERAL_GRID][3];
        int nstart = 0, s;
        if (theta0 == NULL) {
            double eff[4];
            for (k = 0; k < 4; ++k) eff[k] = sqrt(qc[k]);
            for (s = 0; s < 2; ++s) {
                const int screen = (alt[s] < SHOULDER_ALT_SCREEN * sigma + g->model_err) || every;
                if (screen && all_finite(eff, 4)) {
                    if (s == 0) shoulder_gen_fk_alternative_0(&m->seed, eff, starts[nstart]);
                    else shoulder_gen_fk_alternative_1(&m->seed, eff, starts[nstart]);
                    ++nstart;
                }
            }
            if (all_finite(other, 3)) {
                for (k = 0; k < 3; ++k) starts[nstart][k] = other[k];
                ++nstart;
            }
        } else {
            for (k = 0; k < 3; ++k) starts[nstart][k] = seeded[k];
            ++nstart;
        }
        if (fin) {
            double mirror[3], legs[4], gap = 0.0;
            mirror[0] = -th[0];
            mirror[1] = -th[1];
            mirror[2] = th[2];
            shoulder_gen_legmodel_ik(m->model, mirror, legs);
            for (k = 0; k < 4; ++k) {
                const double d = work[k] - legs[k];
                gap += d * d;
            }
            if (sqrt(gap) < SHOULDER_MIRROR_SCREEN * sigma + g->model_err || every) {
                for (k = 0; k < 3; ++k) starts[nstart][k] = mirror[k];
                ++nstart;
            }
        }
        if (every) {
            int j;
            for (j = 0; j < SHOULDER_INTERNAL_GRID; ++j) {
                shoulder_internal_grid_start(j, half_range, starts[nstart++]);
            }
        }
        const double tiny = (1e-3 * sigma) * (1e-3 * sigma);
        double close_cost = 4.0 * (*res) * (*res);
        candidate close;
        int have_close = 0, swapped = 0;
        memset(&close, 0, sizeof close);
        for (s = 0; s < nstart; ++s) {
            candidate c;
            int cv, cfin, passes;
            if (!all_finite(starts[s], 3)) continue;
            for (k = 0; k < 3; ++k) c.theta[k] = starts[s][k];
            cv = polish(g, work, c.theta, &c.residual, &c.redundancy, c.null);
            if (!cv) continue;
            cfin = all_finite(c.theta, 3);
            passes = cv && cfin && fabs(c.redundancy) <= fs
                     && explained_of(c.residual, c.redundancy) <= SHOULDER_ACCEPT_FACTOR * sigma;
            if (!passes) continue;
            if (!found || cr_distance(jac, th, c.theta, sigma) > SHOULDER_DISTINCT_FACTOR) {
                if (!outside(m, c.theta, sigma, factor, half_range)) cand[ncand++] = c;
            } else if (4.0 * c.residual * c.residual + tiny < close_cost) {
                close = c; /* a second minimum within the noise of the answer */
                close_cost = 4.0 * c.residual * c.residual;
                have_close = 1;
            }
        }
        if (ncand) {
            const double limit = (SHOULDER_AMBIGUITY_FACTOR * sigma)
                                 * (SHOULDER_AMBIGUITY_FACTOR * sigma);
            double r2[5 + GENERAL_GRID];
            const double *pose[5 + GENERAL_GRID];
            int pool[5 + GENERAL_GRID], np = 0, best = -1, j, any_singular = 0;
            r2[0] = (*red) * (*red);
            pose[0] = th;
            for (j = 0; j < ncand; ++j) {
                r2[j + 1] = cand[j].redundancy * cand[j].redundancy;
                pose[j + 1] = cand[j].theta;
            }
            if (found) pool[np++] = 0;
            for (j = 1; j <= ncand; ++j) pool[np++] = j;
            for (j = 0; j < np; ++j) {
                if (best < 0 || r2[pool[j]] < r2[best]) best = pool[j];
            }
            for (j = 0; j < np; ++j) {
                const int q = pool[j];
                if (q == best || !(r2[q] <= r2[best] + limit)) continue;
                if (q == 0 || best == 0) {
                    any_singular = 1;
                } else {
                    double jb[12], Nb[9];
                    normal_at(m, pose[best], jb, Nb);
                    if (cr_distance(jb, pose[best], pose[q], sigma) > SHOULDER_DISTINCT_FACTOR) {
                        any_singular = 1;
                    }
                }
            }
            if (any_singular) {
                singular = 1;
            } else if (best != 0) {
                const candidate *c = &cand[best - 1];
                for (k = 0; k < 3; ++k) th[k] = c->theta[k];
                for (k = 0; k < 4; ++k) nl[k] = c->null[k];
                *res = c->residual;
                *red = c->redundancy;
                conv = explains = consistent = 1;
                seed_bad = ambiguous = 0;
                swapped = 1;
            }
        }
        /* that second minimum fits the legs better: the maximum-likelihood pose */
        if (have_close && !singular && !swapped) {
            for (k = 0; k < 3; ++k) th[k] = close.theta[k];
            for (k = 0; k < 4; ++k) nl[k] = close.null[k];
            *res = close.residual;
            *red = close.redundancy;
        }
    }
    {
        const double zero[3] = {0.0, 0.0, 0.0};
        double rc;
        fin = all_finite(th, 3);
        normal_at(m, fin ? th : zero, jac, N);
        rc = fin && all_finite(N, 9) ? shoulder_legmodel_rcond_sym3_(N) : 0.0;
        /* UNREACHABLE not where two accepted poses were found (general.py's _resolve) */
        if (status == SHOULDER_OK && seed_bad && !explains && !singular) {
            status = SHOULDER_UNREACHABLE;
        }
        if (status == SHOULDER_OK
            && (ambiguous || !(rc >= SHOULDER_LEGMODEL_RCOND_MIN) || singular)) {
            status = SHOULDER_SINGULAR;
        }
        if (status == SHOULDER_OK && (!conv || (!explains && consistent))) {
            status = SHOULDER_NOT_CONVERGED;
        }
    }
    if (status == SHOULDER_OK && !consistent) status = SHOULDER_INCONSISTENT;
    if (status == SHOULDER_OK && outside(m, th, sigma, factor, half_range)) {
        status = SHOULDER_OUT_OF_WORKSPACE;
    }
    return status;
}

/* The polish's Gauss-Newton check certified lane i. */
static int certified_at(const general_block *b, size_t i)
{
    return within3(b->step[0][i], b->step[1][i], b->step[2][i], SHOULDER_GENERAL_CERTIFY_TOL);
}

/* The Newton check certified sample i (general.newton_certified). */
static int newton_certified_at(const general_block *b, size_t i)
{
    return newton_certified(b->step[0][i], b->step[1][i], b->step[2][i], b->minors[0][i],
                            b->minors[1][i], b->minors[2][i]);
}

/* general.py's classify over samples [0, m) of the block: what each needs after its pass
 * (started: from theta0, not from the seed).  Branch-free (one vector pass). */
GENERAL_PASS
static void classify_pass(const shoulder_general *restrict g, size_t m,
                          const double *restrict r, const general_block *restrict b,
                          int started, double sigma, double factor, double half_range,
                          int *restrict code)
{
    const double o0 = g->legs.model[24], o1 = g->legs.model[25], o2 = g->legs.model[26];
    const double o3 = g->legs.model[27];
    const double alt_screen = SHOULDER_ALT_SCREEN * sigma + g->model_err;
    const double mirror_screen = SHOULDER_MIRROR_SCREEN * sigma + g->model_err;
    const double mirror2 = mirror_screen * mirror_screen;
    const double bound = half_range + SHOULDER_WORKSPACE_TOL;
    const double accept = SHOULDER_ACCEPT_FACTOR * sigma, fs = factor * sigma;
    const double sw = SHOULDER_CIRCLE_SWITCH;
    const int to_screen = started || g->model_err == INFINITY ? GENERAL_RESOLVE : GENERAL_SCREEN;
    size_t i;
    for (i = 0; i < m; ++i) {
        const double *ri = r + 4 * i;
        const double e2 = 4.0 * b->residual[i] * b->residual[i]
                          - b->redundancy[i] * b->redundancy[i];
        const int valid = (ri[0] - o0 > 0.0) & (ri[0] < INFINITY) & (ri[1] - o1 > 0.0)
                          & (ri[1] < INFINITY) & (ri[2] - o2 > 0.0) & (ri[2] < INFINITY)
                          & (ri[3] - o3 > 0.0) & (ri[3] < INFINITY);
        const int cramer = (fabs(b->sin_angle[0][i]) >= sw) & (fabs(b->sin_angle[1][i]) >= sw)
                           & (b->reach[0][i] > 0.0) & (b->reach[1][i] > 0.0);
        const int base = valid & (started | cramer);
        const int cert = newton_certified(b->step[0][i], b->step[1][i], b->step[2][i],
                                          b->minors[0][i], b->minors[1][i], b->minors[2][i]);
        const int core = (sqrt(e2 > 0.0 ? e2 : 0.0) <= accept)
                         & (fabs(b->redundancy[i]) <= fs) & (fabs(b->theta[0][i]) <= bound)
                         & (fabs(b->theta[1][i]) <= bound) & (fabs(b->theta[2][i]) <= bound);
        const int screened = ((!started) & ((b->alt[0][i] < alt_screen)
                                            | (b->alt[1][i] < alt_screen)))
                             | (b->mirror[i] < mirror2);
        const int answered = screened ? to_screen : GENERAL_ANSWER;
        const int certified = core ? answered : GENERAL_RESOLVE;
        const int c = cert ? certified : GENERAL_EXTEND;
        code[i] = base ? c : GENERAL_RESOLVE;
    }
}

/* Move the check values and the applied rotation of lane j of l into sample i of b. */
static void take_lane(general_block *b, size_t i, const general_block *l, size_t j)
{
    int k;
    for (k = 0; k < 9; ++k) b->S[k][i] = l->S[k][j];
    for (k = 0; k < 3; ++k) {
        b->step[k][i] = l->step[k][j];
        b->minors[k][i] = l->minors[k][j];
        b->y[k][i] = l->y[k][j];
        b->x[k][i] = l->x[k][j];
    }
    for (k = 0; k < 4; ++k) b->null[k][i] = l->null[k][j];
    b->residual[i] = l->residual[j];
    b->redundancy[i] = l->redundancy[j];
    b->mirror[i] = l->mirror[j];
}

static void copy_lane(general_block *l, size_t to, size_t from)
{
    int k;
    for (k = 0; k < 9; ++k) l->S[k][to] = l->S[k][from];
    for (k = 0; k < 4; ++k) l->rho[4 * to + (size_t)k] = l->rho[4 * from + (size_t)k];
    l->at[to] = l->at[from];
}

/* general.py's extend: the samples of b marked GENERAL_EXTEND take up to
 * SHOULDER_GENERAL_EXTEND_ITER more steps (the check kernel from their applied S) until
 * one certifies; those are classified again, the others are GENERAL_RESOLVE. */
static void extend(const shoulder_general *g, general_block *b, size_t m, const double *r,
                   int *code, int started, double sigma, double factor, double half_range,
                   general_block *l)
{
    size_t i, j, nl = 0, nd = 0, done[GENERAL_BLOCK];
    int k, it, again[GENERAL_BLOCK];
    for (i = 0; i < m; ++i) {
        if (code[i] != GENERAL_EXTEND) continue;
        code[i] = GENERAL_RESOLVE;
        if (!(all_finite_col(b, i))) continue;
        for (k = 0; k < 9; ++k) l->S[k][nl] = b->S[k][i];
        for (k = 0; k < 4; ++k) l->rho[4 * nl + (size_t)k] = r[4 * i + (size_t)k];
        l->at[nl++] = i;
    }
    for (it = 0; it < SHOULDER_GENERAL_EXTEND_ITER && nl > 0; ++it) {
        size_t keep = 0;
        newton_pass(g->knewton, 0, nl, l->rho, l);
        for (j = 0; j < nl; ++j) {
            if (newton_certified_at(l, j)) {
                take_lane(b, l->at[j], l, j);
                done[nd++] = l->at[j];
            } else if (all_finite_col(l, j)) {
                copy_lane(l, keep++, j);
            }
        }
        nl = keep;
    }
    if (nd == 0) return;
    for (j = 0; j < nd; ++j) { /* the angles of the certified ones, one vector atan2 pass */
        for (k = 0; k < 3; ++k) {
            l->y[k][j] = b->y[k][done[j]];
            l->x[k][j] = b->x[k][done[j]];
        }
    }
    for (k = 0; k < 3; ++k) shoulder_atan2_n(nd, l->y[k], l->x[k], l->theta[k], 1);
    for (j = 0; j < nd; ++j) {
        i = done[j];
        for (k = 0; k < 3; ++k) b->theta[k][i] = l->theta[k][j];
    }
    classify_pass(g, m, r, b, started, sigma, factor, half_range, again);
    for (j = 0; j < nd; ++j) {
        i = done[j];
        code[i] = again[i] == GENERAL_EXTEND ? GENERAL_RESOLVE : again[i];
    }
}

/* Polish the candidate lanes of l (their S, legs and owners set): SHOULDER_GENERAL_SCREEN_STEPS
 * plain steps (a lane back at its owner's answer stops: returned), then the check kernel
 * until each certifies, LEGMODEL_MAX_ITER steps in all
 * (general.py's polish with plain steps); an owner i of b gets
 * harmful[i] = 1 when one of its candidates certifies, passes the acceptance rules and is
 * not the answer itself (some angle more than SHOULDER_GENERAL_SAME_TOL away). */
/* Lane j of l has come back to its owner's answer in b: every entry of its rotation within
 * SHOULDER_GENERAL_NEAR_TOL of the answer's applied rotation (general.polish's `returned`). */
static int returned(const general_block *b, const general_block *l, size_t j)
{
    const size_t i = l->at[j];
    int k;
    for (k = 0; k < 9; ++k) {
        if (!(fabs(l->S[k][j] - b->S[k][i]) <= SHOULDER_GENERAL_NEAR_TOL)) return 0;
    }
    return 1;
}

static void polish_lanes(const shoulder_general *g, const general_block *b, general_block *l,
                         size_t nl, double sigma, double factor, unsigned char *harmful)
{
    double py[3][GENERAL_BLOCK], px[3][GENERAL_BLOCK], pt[3][GENERAL_BLOCK];
    struct {
        double S[9][GENERAL_BLOCK], rho[4 * GENERAL_BLOCK];
        size_t at[GENERAL_BLOCK];
    } tmp;
    size_t j, ng, owner[GENERAL_BLOCK];
    int it, k;
    if (nl) { /* the plain steps; a candidate back at its answer stops there, harmless */
        size_t keep = 0;
        for (it = 0; it < SHOULDER_GENERAL_SCREEN_STEPS; ++it) step_pass(g->kstep, nl, l->rho, l);
        for (j = 0; j < nl; ++j) {
            if (all_finite_col(l, j) && !returned(b, l, j)) copy_lane(l, keep++, j);
        }
        nl = keep;
    }
    ng = nl;
    /* lanes [0, ng): Gauss-Newton checks; [ng, nl): Newton checks (general.polish) */
    for (it = SHOULDER_GENERAL_SCREEN_STEPS; it < SHOULDER_LEGMODEL_MAX_ITER && nl > 0; ++it) {
        size_t keep = 0, np = 0, nn = 0;
        check_pass(g->kcheck, 0, ng, l->rho, l);
        newton_pass(g->knewton, ng, nl, l->rho, l);
        for (j = 0; j < nl; ++j) {
            const int gn = j < ng;
            if (gn ? certified_at(l, j) : newton_certified_at(l, j)) {
                if (fabs(l->redundancy[j]) <= factor * sigma
                    && explained_of(l->residual[j], l->redundancy[j])
                           <= SHOULDER_ACCEPT_FACTOR * sigma) { /* its angles, below */
                    for (k = 0; k < 3; ++k) {
                        py[k][np] = l->y[k][j];
                        px[k][np] = l->x[k][j];
                    }
                    owner[np++] = l->at[j];
                }
            } else if (all_finite_col(l, j)) {
                const int near = within3(l->step[0][j], l->step[1][j], l->step[2][j],
                                         SHOULDER_GENERAL_NEWTON_NEAR);
                if (gn && !near) {
                    copy_lane(l, keep++, j); /* stays Gauss-Newton */
                } else { /* Newton from now on: kept aside, placed after the others */
                    for (k = 0; k < 9; ++k) tmp.S[k][nn] = l->S[k][j];
                    for (k = 0; k < 4; ++k) tmp.rho[4 * nn + (size_t)k] = l->rho[4 * j + (size_t)k];
                    tmp.at[nn++] = l->at[j];
                }
            }
        }
        ng = keep;
        for (j = 0; j < nn; ++j) {
            for (k = 0; k < 9; ++k) l->S[k][keep] = tmp.S[k][j];
            for (k = 0; k < 4; ++k) l->rho[4 * keep + (size_t)k] = tmp.rho[4 * j + (size_t)k];
            l->at[keep++] = tmp.at[j];
        }
        if (np) {
            for (k = 0; k < 3; ++k) shoulder_atan2_n(np, py[k], px[k], pt[k], 1);
            for (j = 0; j < np; ++j) {
                const size_t i = owner[j];
                int same = 1;
                for (k = 0; k < 3; ++k) {
                    same = same && fabs(pt[k][j] - b->theta[k][i]) <= SHOULDER_GENERAL_SAME_TOL;
                }
                if (!same) harmful[i] = 1;
            }
        }
        nl = keep;
    }
}

/* A candidate start (angles) for owner i as lane nl of l; 1 if it was added. */
static int add_start(general_block *l, size_t nl, size_t i, const double start[3],
                     const double ri[4])
{
    double S[9];
    int k;
    if (!all_finite(start, 3)) return 0;
    shoulder_gen_general_fk_rotation(start, &S[0], &S[1], &S[2], &S[3], &S[4], &S[5], &S[6],
                                     &S[7], &S[8]);
    if (!all_finite(S, 9)) return 0;
    for (k = 0; k < 9; ++k) l->S[k][nl] = S[k];
    for (k = 0; k < 4; ++k) l->rho[4 * nl + (size_t)k] = ri[k];
    l->at[nl] = i;
    return 1;
}

/* general.py's screen: the samples of b marked GENERAL_SCREEN (certified, accepted, in the
 * plain workspace, but an ambiguity screen fired) polish the screened candidates only -
 * the second closed form's row alternatives and the mirror, as _resolve would - and are
 * answered where none of them is a second accepted pose (else GENERAL_RESOLVE). */
static void screen(const shoulder_general *g, general_block *b, size_t m, const double *r,
                   int *code, double sigma, double factor, general_block *l)
{
    const shoulder_legmodel *md = &g->legs;
    const double alt_screen = SHOULDER_ALT_SCREEN * sigma + g->model_err;
    const double mirror_screen = SHOULDER_MIRROR_SCREEN * sigma + g->model_err;
    unsigned char harmful[GENERAL_BLOCK];
    size_t i, nl = 0;
    int k, any = 0;
    for (i = 0; i < m; ++i) {
        const double *ri = r + 4 * i;
        double eff[4], start[3];
        int s;
        harmful[i] = 0;
        if (code[i] != GENERAL_SCREEN) continue;
        any = 1;
        for (k = 0; k < 4; ++k) eff[k] = sqrt(b->qc[k][i]);
        for (s = 0; s < 2; ++s) {
            if (b->alt[s][i] < alt_screen && all_finite(eff, 4)) {
                if (s == 0) shoulder_gen_fk_alternative_0(&md->seed, eff, start);
                else shoulder_gen_fk_alternative_1(&md->seed, eff, start);
                nl += (size_t)add_start(l, nl, i, start, ri);
            }
        }
        if (b->mirror[i] < mirror_screen * mirror_screen) {
            start[0] = -b->theta[0][i];
            start[1] = -b->theta[1][i];
            start[2] = b->theta[2][i];
            nl += (size_t)add_start(l, nl, i, start, ri);
        }
        if (nl + 3 > GENERAL_BLOCK) {
            polish_lanes(g, b, l, nl, sigma, factor, harmful);
            nl = 0;
        }
    }
    if (!any) return;
    if (nl) polish_lanes(g, b, l, nl, sigma, factor, harmful);
    for (i = 0; i < m; ++i) {
        if (code[i] == GENERAL_SCREEN) code[i] = harmful[i] ? GENERAL_RESOLVE : GENERAL_ANSWER;
    }
}

/* The seeded answer of one sample (seed, the steps, the check, atan2): the passes' operations
 * on one sample (the same generated inline kernels), for the candidates of a sample started
 * from theta0. */
static void seeded_answer(const shoulder_general *g, const double r[4], double th[3])
{
    double S[9], T[9], qc[4], reach[2], sa[2], alt[2], w[3], ay[3], ax[3], res, red, nl[4], mb;
    double mn[3];
    int j, k;
    shoulder_gen_general_fk_seed(g->kseed, r, &S[0], &S[1], &S[2], &S[3], &S[4], &S[5], &S[6],
                                 &S[7], &S[8], qc, reach, sa, alt);
    for (j = 0; j < g->steps; ++j) {
        shoulder_gen_general_fk_step(g->kstep, r, S, &T[0], &T[1], &T[2], &T[3], &T[4], &T[5],
                                     &T[6], &T[7], &T[8]);
        for (k = 0; k < 9; ++k) S[k] = T[k];
    }
    shoulder_gen_general_fk_newton(g->knewton, r, S, w, ay, ax, &res, &red, nl, &mb, mn, &T[0],
                                   &T[1], &T[2], &T[3], &T[4], &T[5], &T[6], &T[7], &T[8]);
    for (k = 0; k < 3; ++k) th[k] = atan2(ay[k], ax[k]);
}

size_t shoulder_general_fk_full(const shoulder_general *g, size_t n, const double *rho,
                                const double *theta0, double sigma, double factor,
                                double half_range, shoulder_fk_result *out, int *status)
{
    general_block b, *lanes = NULL; /* lanes: on the heap, on first use */
    size_t s, bad = 0;
    const int started = theta0 != NULL; /* from theta0, not the seed */
    const int valid_args = sigma > 0.0 && isfinite(sigma) && factor > 0.0 && isfinite(factor)
                           && half_range > 0.0 && isfinite(half_range);
    const double fs = factor * sigma;
    if (!valid_args) {
        size_t i;
        int k;
        for (i = 0; i < n; ++i) {
            for (k = 0; k < 3; ++k) out[i].theta[k] = out[i].raw_theta[k] = NAN;
            for (k = 0; k < 4; ++k) out[i].detectable[k] = NAN;
            out[i].residual = out[i].redundancy = NAN;
            status[i] = SHOULDER_INVALID_ARGUMENT;
        }
        return n;
    }
    for (s = 0; s < n; s += GENERAL_BLOCK) {
        const size_t m = n - s < GENERAL_BLOCK ? n - s : GENERAL_BLOCK;
        const double *r = rho + 4 * s;
        int code[GENERAL_BLOCK], any_extend = 0, any_screen = 0;
        size_t i;
        int j;
        seed_pass(g->kseed, m, r, &b);
        if (theta0) start_pass(m, theta0 + 3 * s, &b);
        for (j = 0; j < g->steps; ++j) step_pass(g->kstep, m, r, &b);
        newton_pass(g->knewton, 0, m, r, &b);
        for (j = 0; j < 3; ++j) shoulder_atan2_n(m, b.y[j], b.x[j], b.theta[j], 1);
        classify_pass(g, m, r, &b, started, sigma, factor, half_range, code);
        for (i = 0; i < m; ++i) any_extend |= code[i] == GENERAL_EXTEND;
        if (any_extend && lanes == NULL) lanes = malloc(sizeof *lanes);
        if (any_extend && lanes) {
            extend(g, &b, m, r, code, started, sigma, factor, half_range, lanes);
        }
        for (i = 0; i < m; ++i) any_screen |= code[i] == GENERAL_SCREEN;
        if (any_screen && lanes == NULL) lanes = malloc(sizeof *lanes);
        if (any_screen && lanes) screen(g, &b, m, r, code, sigma, factor, lanes);
        for (i = 0; i < m; ++i) { /* no memory for the lanes: the full rules (same answers) */
            if (code[i] == GENERAL_EXTEND || code[i] == GENERAL_SCREEN) code[i] = GENERAL_RESOLVE;
        }
        /* every sample as answered (one straight pass), then the others redone */
        for (i = 0; i < m; ++i) {
            shoulder_fk_result *o = &out[s + i];
            o->theta[0] = o->raw_theta[0] = b.theta[0][i];
            o->theta[1] = o->raw_theta[1] = b.theta[1][i];
            o->theta[2] = o->raw_theta[2] = b.theta[2][i];
            o->residual = b.residual[i];
            o->redundancy = b.redundancy[i];
            o->detectable[0] = fs / fabs(b.null[0][i]);
            o->detectable[1] = fs / fabs(b.null[1][i]);
            o->detectable[2] = fs / fabs(b.null[2][i]);
            o->detectable[3] = fs / fabs(b.null[3][i]);
            status[s + i] = SHOULDER_OK;
        }
        for (i = 0; i < m; ++i) {
            const double *ri = r + 4 * i;
            double th[3], res = b.residual[i], red = b.redundancy[i], nl[4], alt[2], qc[4];
            int st, k;
            if (code[i] == GENERAL_ANSWER) continue;
            for (k = 0; k < 3; ++k) th[k] = b.theta[k][i];
            for (k = 0; k < 4; ++k) nl[k] = b.null[k][i];
            {
                double seeded_th[3] = {0.0, 0.0, 0.0};
                const int cramer = fabs(b.sin_angle[0][i]) >= SHOULDER_CIRCLE_SWITCH
                                   && fabs(b.sin_angle[1][i]) >= SHOULDER_CIRCLE_SWITCH
                                   && b.reach[0][i] > 0.0 && b.reach[1][i] > 0.0;
                alt[0] = b.alt[0][i];
                alt[1] = b.alt[1][i];
                for (k = 0; k < 4; ++k) qc[k] = b.qc[k][i];
                if (theta0) seeded_answer(g, ri, seeded_th); /* one more candidate */
                st = resolve(g, ri, theta0 ? theta0 + 3 * (s + i) : NULL, seeded_th,
                             newton_certified_at(&b, i), cramer, alt, qc, sigma, factor,
                             half_range, th, &res, &red, nl);
            }
            {
                shoulder_fk_result *o = &out[s + i];
                const int invalid = st == SHOULDER_NON_FINITE || st == SHOULDER_NON_POSITIVE;
                for (k = 0; k < 3; ++k) {
                    o->raw_theta[k] = invalid ? NAN : th[k];
                    o->theta[k] = st == SHOULDER_OK ? th[k] : NAN;
                }
                o->residual = invalid ? NAN : res;
                o->redundancy = invalid ? NAN : red;
                for (k = 0; k < 4; ++k) o->detectable[k] = st == SHOULDER_OK ? fs / fabs(nl[k]) : NAN;
            }
            status[s + i] = st;
            if (st != SHOULDER_OK) ++bad;
        }
    }
    free(lanes);
    return bad;
}
