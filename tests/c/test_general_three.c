/*
 * Standalone test of the three-leg FK with every result field (src/c/general_three.h:
 * shoulder_general_three for a general leg model; shoulder_kinematics.h:
 * shoulder_fk_three_full for the eq 8 model), strict C99, -lm only, also under
 * -fsanitize=address,undefined (tests/c/Makefile).  Exits non-zero on any failure.
 *
 * Checks, on a built robot (LegModel.paper()'s 28 parameters with fixed errors of up to
 * 1 mm, offsets included): exact legs from seeded poses and theta0 0.01 rad off: OK answers
 * within 1e-12 rad of the truth, the truth among the branches, the chosen branch first,
 * theta / detectable NaN unless OK, no OK answer on another branch; without theta0 (the
 * workspace rule and its search): no OK answer more than 1e-9 rad wrong on these poses;
 * the batch equals the single calls; NON_FINITE / NON_POSITIVE (rho - o <= 0) and the dead
 * sensor not read; SHOULDER_INVALID_ARGUMENT with every field NaN; the eq 8 model's
 * shoulder_fk_three_full against shoulder_fk_three_tol (the same status and pose bits).
 */
#include <math.h>
#include <stdio.h>

#include "general_three.h"

#include "test_util.h"

/* max |a_i - b_i|; infinite if any is NaN */
static double max_gap(const double *a, const double *b)
{
    double g = 0.0;
    int i;
    for (i = 0; i < 3; ++i) {
        const double d = fabs(a[i] - b[i]);
        if (isnan(d)) return INFINITY;
        g = d > g ? d : g;
    }
    return g;
}

/* LegModel.paper(): a_1..a_4, p_1..p_4 (m), offsets 0. */
static const double PAPER_MODEL[28] = {
    0.061747860577009824, -0.035693032607767794, -0.125983181132474,
    -0.061747860577009824, -0.035693032607767794, -0.125983181132474,
    -0.061747860577009824, 0.035693032607767794, -0.125983181132474,
    0.061747860577009824, 0.035693032607767794, -0.125983181132474,
    0.0, -0.036457578696213695, -0.06717359723162532,
    0.0, -0.036457578696213695, -0.06717359723162532,
    0.0, 0.036457578696213695, -0.06717359723162532,
    0.0, 0.036457578696213695, -0.06717359723162532,
    0.0, 0.0, 0.0, 0.0};

#define N 400

int main(void)
{
    shoulder_legmodel m;
    double params[28], theta[N][3], rho[N][4], t0[N][3];
    unsigned long long state = 0x5eed3ULL;
    shoulder_three_result out, batch[N];
    int status[N];
    int i, k, ok = 0, wrong = 0, truth_missing = 0, first = 1, ok0 = 0, wrong0 = 0;
    double worst = 0.0;
    for (k = 0; k < 28; ++k) params[k] = PAPER_MODEL[k] + 1e-3 * sin(1.7 * (double)k + 0.3);
    shoulder_legmodel_init(&m, params);
    for (i = 0; i < N; ++i) {
        for (k = 0; k < 3; ++k) {
            theta[i][k] = uniform(&state, -0.5, 0.5);
            t0[i][k] = theta[i][k] + uniform(&state, -0.01, 0.01);
        }
        shoulder_legmodel_ik(&m, theta[i], rho[i]);
    }
    for (i = 0; i < N; ++i) {
        const int excluded = i % 4;
        int s = shoulder_general_three(&m, rho[i], excluded, t0[i], SHOULDER_THREE_THETA0_TOL,
                                       1e-5, 6.0, 0.6, &out);
        int found = 0;
        for (k = 0; k < 9; ++k) {
            if (!isnan(out.branches[3 * k]) && max_gap(out.branches + 3 * k, theta[i]) <= 1e-9) {
                found = 1;
            }
        }
        if (s == SHOULDER_OK) {
            const double g = max_gap(out.theta, theta[i]);
            ++ok;
            worst = g > worst ? g : worst;
            if (g > 1e-9) ++wrong;
            if (!found) ++truth_missing;
            for (k = 0; k < 3; ++k) {
                if (!(out.branches[k] == out.theta[k])) first = 0;
            }
            check(!all_nan(out.detectable, 4) && out.residual <= 1e-14,
                  "general three: detectable and residual set where OK");
        } else {
            check(all_nan(out.theta, 3) && all_nan(out.detectable, 4),
                  "general three: theta and detectable NaN unless OK");
        }
        /* the batch call of one sample equals the single call */
        {
            int sb;
            shoulder_general_three_batch(&m, 1, rho[i], excluded, t0[i],
                                         SHOULDER_THREE_THETA0_TOL, 1e-5, 6.0, 0.6, batch,
                                         &sb);
            check(sb == s && (s != SHOULDER_OK || max_gap(batch[0].theta, out.theta) == 0.0),
                  "general three: batch == single");
        }
        /* without theta0: the workspace rule and the search (run under the sanitizers) */
        s = shoulder_general_three(&m, rho[i], excluded, NULL, SHOULDER_THREE_THETA0_TOL, 1e-5,
                                   6.0, 0.6, &out);
        check(s != SHOULDER_WRONG_BRANCH, "general three without theta0: never WRONG_BRANCH");
        if (s == SHOULDER_OK) {
            ++ok0;
            if (max_gap(out.theta, theta[i]) > 1e-9) ++wrong0;
        }
    }
    printf("general three legs: %d solves, %d OK, %d OK but wrong, max error %.3g rad; "
           "without theta0 %d OK, %d OK but wrong\n", N, ok, wrong, worst, ok0, wrong0);
    check(ok > N / 2, "general three: more than half OK from theta0 0.01 rad off");
    check(wrong == 0 && worst <= 1e-12, "general three: OK answers are the truth (1e-12)");
    check(truth_missing == 0 && first, "general three: the truth among the branches, first");
    check(ok0 > N / 5 && wrong0 == 0, "general three without theta0: OK answers right");
    /* the batch over all samples equals the single calls */
    {
        size_t bad = shoulder_general_three_batch(&m, N, &rho[0][0], 2, &t0[0][0],
                                                  SHOULDER_THREE_THETA0_TOL, 1e-5, 6.0, 0.6,
                                                  batch, status);
        size_t count = 0;
        for (i = 0; i < N; ++i) {
            const int s = shoulder_general_three(&m, rho[i], 2, t0[i],
                                                 SHOULDER_THREE_THETA0_TOL, 1e-5, 6.0, 0.6,
                                                 &out);
            check(s == status[i], "general three batch: the single call's status");
            for (k = 0; k < 27; ++k) {
                check(isnan(out.branches[k]) ? isnan(batch[i].branches[k])
                                             : out.branches[k] == batch[i].branches[k],
                      "general three batch: the single call's branches");
            }
            count += s != SHOULDER_OK;
        }
        check(bad == count, "general three batch: the non-OK count");
    }
    /* bad input: NaN / inf first, then rho - o <= 0; the dead sensor not read */
    {
        double r[4];
        int s_clean, s;
        for (k = 0; k < 4; ++k) r[k] = rho[0][k];
        s_clean = shoulder_general_three(&m, r, 3, t0[0], 0.05, 1e-5, 6.0, 0.6, &out);
        r[3] = NAN;
        s = shoulder_general_three(&m, r, 3, t0[0], 0.05, 1e-5, 6.0, 0.6, &out);
        check(s == s_clean, "general three: the excluded sensor's NaN is not read");
        r[0] = -1.0;
        r[1] = INFINITY;
        s = shoulder_general_three(&m, r, 3, t0[0], 0.05, 1e-5, 6.0, 0.6, &out);
        check(s == SHOULDER_NON_FINITE && all_nan((const double *)&out, 39),
              "general three: NON_FINITE first, every field NaN");
        r[1] = rho[0][1];
        s = shoulder_general_three(&m, r, 3, t0[0], 0.05, 1e-5, 6.0, 0.6, &out);
        check(s == SHOULDER_NON_POSITIVE && all_nan((const double *)&out, 39),
              "general three: NON_POSITIVE, every field NaN");
        r[0] = rho[0][0];
        check(params[26] > 0.0, "general three: the test robot's o_3 > 0");
        r[2] = 0.5 * params[26]; /* > 0 but below the offset */
        s = shoulder_general_three(&m, r, 3, t0[0], 0.05, 1e-5, 6.0, 0.6, &out);
        check(s == SHOULDER_NON_POSITIVE, "general three: rho - o <= 0 is NON_POSITIVE");
        r[2] = rho[0][2];
        {
            const double bad_t0[3] = {0.0, NAN, 0.0};
            s = shoulder_general_three(&m, r, 3, bad_t0, 0.05, 1e-5, 6.0, 0.6, &out);
            check(s == SHOULDER_NON_FINITE, "general three: a NaN theta0 is NON_FINITE");
        }
        /* invalid arguments */
        {
            const double args[6][4] = {{-1.0, 1e-5, 6.0, 0.6}, {0.05, 0.0, 6.0, 0.6},
                                       {0.05, 1e-5, NAN, 0.6}, {0.05, 1e-5, 6.0, INFINITY},
                                       {0.8, 1e-5, 6.0, 0.6}, {0.05, 1e-5, 6.0, -0.1}};
            for (k = 0; k < 6; ++k) {
                s = shoulder_general_three(&m, rho[0], 3, t0[0], args[k][0], args[k][1],
                                           args[k][2], args[k][3], &out);
                check(s == SHOULDER_INVALID_ARGUMENT && all_nan((const double *)&out, 39),
                      "general three: INVALID_ARGUMENT, every field NaN");
            }
            s = shoulder_general_three(&m, rho[0], 4, t0[0], 0.05, 1e-5, 6.0, 0.6, &out);
            check(s == SHOULDER_INVALID_ARGUMENT, "general three: excluded_leg 4 is invalid");
        }
    }
    /* the eq 8 model: shoulder_fk_three_full == shoulder_fk_three_tol */
    {
        const shoulder_coefficients paper = {0.0268, 0.0045, 0.0083, 0.0026, 0.0048, 0.0092,
                                             0.0169};
        int same = 1;
        for (i = 0; i < N; ++i) {
            double r[4], th[3], res, red;
            int s1, s2, g;
            shoulder_ik(&paper, theta[i], r);
            for (g = 0; g < 2; ++g) {
                const double *guess = g ? NULL : t0[i];
                s1 = shoulder_fk_three_tol(&paper, r, i % 4, guess, 0.05, 1e-5, 6.0, 0.6, th,
                                           &res, &red);
                s2 = shoulder_fk_three_full(&paper, r, i % 4, guess, 0.05, 1e-5, 6.0, 0.6,
                                            &out);
                if (s1 != s2 || (s1 == SHOULDER_OK && max_gap(th, out.theta) != 0.0)
                    || !(res == out.residual || (isnan(res) && isnan(out.residual)))) {
                    same = 0;
                }
            }
        }
        check(same, "eq 8: shoulder_fk_three_full == shoulder_fk_three_tol");
    }
    if (failures) {
        printf("test_general_three: %d FAILED\n", failures);
        return 1;
    }
    printf("test_general_three: all checks passed\n");
    return 0;
}
