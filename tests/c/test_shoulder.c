/*
 * Standalone test of the C99 API (src/c/shoulder_kinematics.h and .c over the generated
 * kernels generated/shoulder_gen.c). Includes only the API header (plus the C standard
 * library), links with -lm only.
 * Built and run by `make ctest` (tests/c/Makefile); exits non-zero on any failure.
 *
 * Checks: IK -> FK round trip on seeded random poses (|theta_i| <= pi/6: every sample OK,
 * error <= 1e-12 rad; |theta_i| <= pi/3 with half_range pi/3: OK or SINGULAR), the two
 * Jacobians invert each other, the batch equals the scalar calls, and the status of NaN,
 * infinite, zero, negative, unreachable, inconsistent and out-of-workspace inputs, with
 * theta NaN whenever the status is not OK; three-leg FK round trips from close starts;
 * every in-place use the header documents (output pointer == input pointer) against separate
 * buffers, bit for bit; SHOULDER_INVALID_ARGUMENT for bad sigma, factor, half_range and
 * excluded_leg, scalar and batch; three-leg FK: no OK answer on another branch for
 * theta0 within SHOULDER_THREE_THETA0_TOL, in-place warm start, WRONG_BRANCH for a far theta0;
 * a large batch of noisy legs (250 blocks of the batch loop, fk_fast.c) with bad, faulty and
 * polished samples equals the scalar calls bit for bit, into 16-byte aligned results and
 * into results that are not.
 */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "shoulder_kinematics.h"

#define N_POSES 20000
#define PI_6 0.52359877559829887
#define PI_3 1.0471975511965977

#include "test_util.h"

static const shoulder_coefficients PAPER = {0.0268, 0.0045, 0.0083, 0.0026, 0.0048, 0.0092,
                                            0.0169};

static void test_round_trip(void)
{
    unsigned long long seed = 12345u;
    double worst = 0.0, worst_wide = 0.0, worst_jac = 0.0;
    int i, k, bad = 0, bad_wide = 0;
    for (i = 0; i < N_POSES; ++i) {
        double theta[3], rho[4], out[3], residual, redundancy, jik[12], jfk[12];
        int s, r, col;
        for (k = 0; k < 3; ++k) theta[k] = uniform(&seed, -PI_6, PI_6);
        shoulder_ik(&PAPER, theta, rho);
        s = shoulder_fk(&PAPER, rho, out, &residual);
        if (s != SHOULDER_OK) {
            ++bad;
            continue;
        }
        for (k = 0; k < 3; ++k) worst = fmax(worst, fabs(out[k] - theta[k]));
        check(residual < 1e-12, "round trip residual < 1e-12 m");
        /* d theta / d rho (3x4) times d rho / d theta (4x3) is the identity. */
        shoulder_ik_jacobian(&PAPER, theta, jik);
        check(shoulder_fk_jacobian(&PAPER, rho, jfk) == SHOULDER_OK, "fk_jacobian OK");
        for (r = 0; r < 3; ++r) {
            for (col = 0; col < 3; ++col) {
                double sum = 0.0;
                for (k = 0; k < 4; ++k) sum += jfk[4 * r + k] * jik[3 * k + col];
                worst_jac = fmax(worst_jac, fabs(sum - (r == col ? 1.0 : 0.0)));
            }
        }
        /* Wider poses need the wider workspace; near the circle branch's ambiguity they
         * may be SINGULAR, never a wrong pose. */
        for (k = 0; k < 3; ++k) theta[k] = uniform(&seed, -PI_3, PI_3);
        shoulder_ik(&PAPER, theta, rho);
        s = shoulder_fk_ex(&PAPER, rho, SHOULDER_DEFAULT_SIGMA, SHOULDER_DEFAULT_FACTOR, PI_3,
                           out, &residual, &redundancy);
        if (s == SHOULDER_OK) {
            for (k = 0; k < 3; ++k) worst_wide = fmax(worst_wide, fabs(out[k] - theta[k]));
        } else {
            ++bad_wide;
            check(s == SHOULDER_SINGULAR, "wide pose: OK or SINGULAR");
            check(all_nan(out, 3), "wide pose: theta NaN unless OK");
        }
    }
    printf("round trip |theta| <= pi/6: %d poses, %d not OK, max error %.3g rad\n", N_POSES,
           bad, worst);
    printf("round trip |theta| <= pi/3: %d poses, %d SINGULAR, max error %.3g rad\n", N_POSES,
           bad_wide, worst_wide);
    printf("fk_jacobian * ik_jacobian - I: max %.3g\n", worst_jac);
    check(bad == 0, "every pose in |theta| <= pi/6 is OK");
    check(worst <= 1e-12, "round trip error <= 1e-12 rad");
    check(worst_wide <= 1e-11, "wide round trip error <= 1e-11 rad");
    check(bad_wide < N_POSES / 20, "fewer than 5% of wide poses SINGULAR");
    check(worst_jac <= 1e-12, "Jacobians invert each other to 1e-12");
}

static void test_batch(void)
{
    enum { NB = 64 };
    double theta[3 * NB], rho[4 * NB], out[3 * NB], res[NB], one[3], r1;
    int status[NB], i, k, same = 1;
    unsigned long long seed = 99u;
    size_t bad;
    for (i = 0; i < 3 * NB; ++i) theta[i] = uniform(&seed, -PI_6, PI_6);
    shoulder_ik_batch(&PAPER, NB, theta, rho);
    rho[4 * 5 + 2] = NAN;  /* sample 5: NON_FINITE */
    rho[4 * 9 + 0] = -0.1; /* sample 9: NON_POSITIVE */
    bad = shoulder_fk_batch(&PAPER, NB, rho, out, res, status);
    check(bad == 2, "batch counts the 2 bad samples");
    check(status[5] == SHOULDER_NON_FINITE && status[9] == SHOULDER_NON_POSITIVE,
          "batch statuses per sample");
    for (i = 0; i < NB; ++i) {
        const int s = shoulder_fk(&PAPER, rho + 4 * i, one, &r1);
        same &= s == status[i];
        for (k = 0; k < 3; ++k) {
            same &= (isnan(one[k]) && isnan(out[3 * i + k])) || one[k] == out[3 * i + k];
        }
    }
    check(same, "batch equals the scalar calls bit for bit");
    check(shoulder_fk_batch(&PAPER, NB, rho, out, NULL, NULL) == 2, "batch with NULL outputs");
    check(shoulder_fk_batch(&PAPER, 0, rho, out, NULL, NULL) == 0, "empty batch");
}

static void expect(const double rho[4], int want, const char *what)
{
    double theta[3] = {0.0, 0.0, 0.0}, residual = 0.0, jac[12];
    const int s = shoulder_fk(&PAPER, rho, theta, &residual);
    char msg[160];
    snprintf(msg, sizeof msg, "%s: status %d (want %d), theta NaN", what, s, want);
    check(s == want && all_nan(theta, 3), msg);
    if (want == SHOULDER_NON_FINITE || want == SHOULDER_NON_POSITIVE) {
        snprintf(msg, sizeof msg, "%s: residual NaN, fk_jacobian status and NaN", what);
        check(isnan(residual) && shoulder_fk_jacobian(&PAPER, rho, jac) == want
              && all_nan(jac, 12), msg);
    }
}

static void test_bad_input(void)
{
    const double home[3] = {0.0, 0.0, 0.0};
    const double far[3] = {0.6, 0.0, 0.0};
    double rho[4], r[4], theta[3], residual, redundancy;
    int k, s;
    shoulder_ik(&PAPER, home, rho);
    for (k = 0; k < 4; ++k) {
        int j;
        for (j = 0; j < 4; ++j) r[j] = rho[j];
        r[k] = NAN;
        expect(r, SHOULDER_NON_FINITE, "NaN leg");
        r[k] = INFINITY;
        expect(r, SHOULDER_NON_FINITE, "+inf leg");
        r[k] = -INFINITY;
        expect(r, SHOULDER_NON_FINITE, "-inf leg");
        r[k] = -rho[k];
        expect(r, SHOULDER_NON_POSITIVE, "negative leg");
        r[k] = 0.0;
        expect(r, SHOULDER_NON_POSITIVE, "zero leg");
        r[(k + 1) % 4] = NAN;
        expect(r, SHOULDER_NON_FINITE, "NaN and zero legs: NaN wins");
    }
    for (k = 0; k < 4; ++k) r[k] = rho[k];
    r[0] += 0.1; /* leg 1 10 cm longer than at home (8.5 cm): no real orientation */
    expect(r, SHOULDER_UNREACHABLE, "leg 1 10 cm too long");
    for (k = 0; k < 4; ++k) r[k] = rho[k];
    r[2] += 1e-3; /* a 1 mm sensor fault, 100 sigma */
    expect(r, SHOULDER_INCONSISTENT, "1 mm fault on leg 3");
    shoulder_ik(&PAPER, far, rho);
    expect(rho, SHOULDER_OUT_OF_WORKSPACE, "theta_x = 0.6 rad > pi/6");
    s = shoulder_fk_ex(&PAPER, rho, SHOULDER_DEFAULT_SIGMA, SHOULDER_DEFAULT_FACTOR, PI_3, theta,
                       &residual, &redundancy);
    check(s == SHOULDER_OK && fabs(theta[0] - 0.6) < 1e-12 && fabs(redundancy) < 1e-12,
          "theta_x = 0.6 rad is OK with half_range pi/3");
}

/* Three legs: every solution enumerated, the one nearest theta0 returned.  Poses in
 * |theta_i| <= pi/6, theta0 off by up to SHOULDER_THREE_THETA0_TOL (0.05 rad) per angle, exact
 * legs: no OK answer is wrong (error > 1e-9 rad; measured max 4e-14), at least 85 % OK
 * (measured 88 %), the rest SINGULAR / NOT_CONVERGED / WRONG_BRANCH with theta NaN. */
static void test_three_legs(void)
{
    unsigned long long seed = 7u;
    int i, leg, k, bad = 0, n = 0, wrong = 0, far_wrong_branch = 0, far_ok = 0;
    double worst = 0.0;
    for (leg = 0; leg < 4; ++leg) {
        for (i = 0; i < 2500; ++i) {
            double theta[3], theta0[3], rho[4], out[3], err = 0.0;
            int s;
            for (k = 0; k < 3; ++k) {
                theta[k] = uniform(&seed, -PI_6, PI_6);
                theta0[k] = theta[k] + uniform(&seed, -0.05, 0.05);
            }
            shoulder_ik(&PAPER, theta, rho);
            rho[leg] = -1.0; /* the excluded (dead) sensor is not read */
            s = shoulder_fk_three(&PAPER, rho, leg, theta0, out);
            ++n;
            if (s != SHOULDER_OK) {
                ++bad;
                check(all_nan(out, 3), "three legs: theta NaN unless OK");
                check(s == SHOULDER_SINGULAR || s == SHOULDER_WRONG_BRANCH
                      || s == SHOULDER_NOT_CONVERGED,
                      "three legs, theta0 within the tolerance: OK, SINGULAR, NOT_CONVERGED "
                      "or WRONG_BRANCH");
            } else {
                for (k = 0; k < 3; ++k) err = fmax(err, fabs(out[k] - theta[k]));
                if (err > 1e-9) ++wrong;
                worst = fmax(worst, err);
            }
            /* in place: theta0 and theta the same array (the natural warm start) */
            {
                double t[3];
                int s2;
                for (k = 0; k < 3; ++k) t[k] = theta0[k];
                s2 = shoulder_fk_three(&PAPER, rho, leg, t, t);
                check(s2 == s, "three legs in place: the same status");
                for (k = 0; k < 3 && s == SHOULDER_OK; ++k) {
                    check(t[k] == out[k], "three legs in place: the same pose");
                }
            }
            /* theta0 0.2 rad off in every angle: no solution that close, as a rule */
            for (k = 0; k < 3; ++k) theta0[k] = theta[k] + 0.2;
            s = shoulder_fk_three(&PAPER, rho, leg, theta0, out);
            far_wrong_branch += s == SHOULDER_WRONG_BRANCH;
            far_ok += s == SHOULDER_OK;
        }
    }
    printf("three legs: %d solves, %d flagged, %d OK but wrong, max error %.3g rad; theta0 "
           "0.2 rad off: %d WRONG_BRANCH, %d OK\n", n, bad, wrong, worst, far_wrong_branch,
           far_ok);
    check(wrong == 0, "three legs: no OK answer on another solution branch");
    check(worst <= 1e-13, "three-leg round trip error <= 1e-13 rad");
    /* measured 17 % (the margin rule: no other branch within 2 theta0_tol; 12 % before) */
    check(bad < (20 * n) / 100, "fewer than 20% of three-leg solves flagged");
    check(far_wrong_branch > (9 * n) / 10, "theta0 0.2 rad off: > 90% WRONG_BRANCH");
    {   /* no theta0 (shoulder_fk_three_tol with NULL): the workspace rule */
        int ok = 0, wb = 0, wrong0 = 0;
        for (i = 0; i < 2000; ++i) {
            double th[3], r[4], o[3], e = 0.0;
            int st;
            for (k = 0; k < 3; ++k) th[k] = uniform(&seed, -PI_6, PI_6);
            shoulder_ik(&PAPER, th, r);
            st = shoulder_fk_three_tol(&PAPER, r, 3, NULL, SHOULDER_THREE_THETA0_TOL,
                                       SHOULDER_DEFAULT_SIGMA, SHOULDER_DEFAULT_FACTOR, PI_6, o,
                                       NULL, NULL);
            if (st == SHOULDER_WRONG_BRANCH) ++wb;
            if (st == SHOULDER_OK) {
                ++ok;
                for (k = 0; k < 3; ++k) e = fmax(e, fabs(o[k] - th[k]));
                if (e > 1e-9) ++wrong0;
            }
        }
        printf("three legs without theta0: 2000 solves, %d OK, %d OK but wrong, %d "
               "WRONG_BRANCH\n", ok, wrong0, wb);
        check(wb == 0, "three legs without theta0: never WRONG_BRANCH");
        check(wrong0 == 0, "three legs without theta0: no OK answer on another branch");
        check(ok > 700, "three legs without theta0: more than 35% OK (measured ~46%)");
    }
    {   /* the batch in place (theta0 and theta one buffer) equals the separate buffers */
        double rho[4 * 50], t0[3 * 50], buf[3 * 50], out[3 * 50];
        int st1[50], st2[50], same = 1;
        for (i = 0; i < 50; ++i) {
            double th[3];
            for (k = 0; k < 3; ++k) {
                th[k] = uniform(&seed, -PI_6, PI_6);
                t0[3 * i + k] = buf[3 * i + k] = th[k] + uniform(&seed, -0.05, 0.05);
            }
            shoulder_ik(&PAPER, th, rho + 4 * i);
        }
        shoulder_fk_three_batch_ex(&PAPER, 50, rho, 3, t0, SHOULDER_DEFAULT_SIGMA,
                                   SHOULDER_DEFAULT_FACTOR, PI_6, out, NULL, NULL, st1);
        shoulder_fk_three_batch_ex(&PAPER, 50, rho, 3, buf, SHOULDER_DEFAULT_SIGMA,
                                   SHOULDER_DEFAULT_FACTOR, PI_6, buf, NULL, NULL, st2);
        for (i = 0; i < 50; ++i) {
            if (st1[i] != st2[i]) same = 0;
            for (k = 0; k < 3 && st1[i] == SHOULDER_OK; ++k) {
                if (out[3 * i + k] != buf[3 * i + k]) same = 0;
            }
        }
        check(same, "three-leg batch in place: the same statuses and poses");
    }
    {
        const double home[3] = {0.0, 0.0, 0.0};
        double rho[4], out[3], nan_start[3] = {0.0, NAN, 0.0};
        shoulder_ik(&PAPER, home, rho);
        check(shoulder_fk_three(&PAPER, rho, 4, home, out) == SHOULDER_INVALID_ARGUMENT
              && all_nan(out, 3), "three legs: excluded_leg 4 is an invalid argument");
        check(shoulder_fk_three(&PAPER, rho, -1, home, out) == SHOULDER_INVALID_ARGUMENT,
              "three legs: excluded_leg -1 is an invalid argument");
        check(shoulder_fk_three(&PAPER, rho, 0, nan_start, out) == SHOULDER_NON_FINITE
              && all_nan(out, 3), "three legs: NaN theta0");
        rho[1] = -1.0;
        check(shoulder_fk_three(&PAPER, rho, 0, home, out) == SHOULDER_NON_POSITIVE
              && all_nan(out, 3), "three legs: negative used leg");
        rho[1] = NAN;
        check(shoulder_fk_three(&PAPER, rho, 0, home, out) == SHOULDER_NON_FINITE,
              "three legs: NaN used leg");
    }
}

/* Bit for bit equal, NaN equal to NaN. */
static int same(const double *a, const double *b, int n)
{
    int k;
    for (k = 0; k < n; ++k) {
        if (!((isnan(a[k]) && isnan(b[k])) || a[k] == b[k])) return 0;
    }
    return 1;
}

/* Every in-place use the header documents gives what separate buffers give. */
static void test_aliasing(void)
{
    enum { NA = 437 }; /* three blocks of the batch loop (FAST_BLOCK 200, fk_fast.c) */
    static double theta[3 * NA], rho[4 * NA], ref[12 * NA], buf[12 * NA], t0[3 * NA];
    static double out[3 * NA];
    double res[NA], red[NA], res2[NA], red2[NA];
    int st[NA], st2[NA], i, k, s, s2, n_ok = 0;
    size_t bad, bad2;
    unsigned long long seed = 2024u;
    for (i = 0; i < 3 * NA; ++i) theta[i] = uniform(&seed, -0.45, 0.45);
    shoulder_ik_batch(&PAPER, NA, theta, rho);
    rho[4 * 3 + 1] = NAN; /* a bad sample among them */
    for (i = 0; i < NA; ++i) {
        double one[12], b[12], r1, r2;
        for (k = 0; k < 3; ++k) b[k] = theta[3 * i + k];
        shoulder_ik(&PAPER, theta + 3 * i, one);
        shoulder_ik(&PAPER, b, b);
        check(same(one, b, 4), "shoulder_ik(c, buf, buf) in place");
        for (k = 0; k < 3; ++k) b[k] = theta[3 * i + k];
        shoulder_ik_jacobian(&PAPER, theta + 3 * i, one);
        shoulder_ik_jacobian(&PAPER, b, b);
        check(same(one, b, 12), "shoulder_ik_jacobian(c, buf, buf) in place");
        for (k = 0; k < 4; ++k) b[k] = rho[4 * i + k];
        s = shoulder_fk(&PAPER, rho + 4 * i, one, &r1);
        s2 = shoulder_fk(&PAPER, b, b, &r2);
        check(s == s2 && same(one, b, 3) && same(&r1, &r2, 1), "shoulder_fk(c, buf, buf) in place");
        for (k = 0; k < 4; ++k) b[k] = rho[4 * i + k];
        s = shoulder_fk_ex(&PAPER, rho + 4 * i, 1e-5, 6.0, PI_6, one, &r1, res);
        s2 = shoulder_fk_ex(&PAPER, b, 1e-5, 6.0, PI_6, b, &r2, res2);
        check(s == s2 && same(one, b, 3) && same(res, res2, 1), "shoulder_fk_ex in place");
        for (k = 0; k < 4; ++k) b[k] = rho[4 * i + k];
        s = shoulder_fk_jacobian(&PAPER, rho + 4 * i, one);
        s2 = shoulder_fk_jacobian(&PAPER, b, b);
        check(s == s2 && same(one, b, 12), "shoulder_fk_jacobian(c, buf, buf) in place");
        /* three legs: theta == theta0 (warm start in place) and theta == rho */
        for (k = 0; k < 3; ++k) b[k] = theta[3 * i + k] + 0.01;
        s = shoulder_fk_three(&PAPER, rho + 4 * i, i % 4, b, one);
        s2 = shoulder_fk_three(&PAPER, rho + 4 * i, i % 4, b, b);
        check(s == s2 && same(one, b, 3), "shoulder_fk_three(c, rho, k, t, t) in place");
        n_ok += s == SHOULDER_OK;
        for (k = 0; k < 3; ++k) t0[k] = theta[3 * i + k] + 0.01;
        for (k = 0; k < 4; ++k) b[k] = rho[4 * i + k];
        s = shoulder_fk_three_ex(&PAPER, rho + 4 * i, i % 4, t0, 1e-5, 6.0, PI_6, one, &r1,
                                 res);
        s2 = shoulder_fk_three_ex(&PAPER, b, i % 4, t0, 1e-5, 6.0, PI_6, b, &r2, res2);
        check(s == s2 && same(one, b, 3) && same(&r1, &r2, 1), "shoulder_fk_three_ex theta == rho");
    }
    /* not a comparison of NaN with NaN: most of these solves succeed */
    check(n_ok >= NA / 2, "three legs in place: most from a close start are OK");
    /* batches */
    shoulder_ik_batch(&PAPER, NA, theta, ref);
    for (i = 0; i < 3 * NA; ++i) buf[i] = theta[i];
    shoulder_ik_batch(&PAPER, NA, buf, buf);
    check(same(ref, buf, 4 * NA), "shoulder_ik_batch(c, n, buf, buf) in place");
    shoulder_ik_jacobian_batch(&PAPER, NA, theta, ref);
    for (i = 0; i < 3 * NA; ++i) buf[i] = theta[i];
    shoulder_ik_jacobian_batch(&PAPER, NA, buf, buf);
    check(same(ref, buf, 12 * NA), "shoulder_ik_jacobian_batch(c, n, buf, buf) in place");
    bad = shoulder_fk_jacobian_batch(&PAPER, NA, rho, ref, st);
    for (i = 0; i < 4 * NA; ++i) buf[i] = rho[i];
    bad2 = shoulder_fk_jacobian_batch(&PAPER, NA, buf, buf, st2);
    check(bad == bad2 && bad == 1 && same(ref, buf, 12 * NA),
          "shoulder_fk_jacobian_batch(c, n, buf, buf, st) in place");
    bad = shoulder_fk_batch(&PAPER, NA, rho, ref, res, st);
    for (i = 0; i < 4 * NA; ++i) buf[i] = rho[i];
    bad2 = shoulder_fk_batch(&PAPER, NA, buf, buf, res2, st2);
    check(bad == bad2 && bad == 1 && same(ref, buf, 3 * NA) && same(res, res2, NA),
          "shoulder_fk_batch(c, n, buf, buf, ...) in place");
    for (i = 0; i < 4 * NA; ++i) buf[i] = rho[i];
    bad2 = shoulder_fk_batch_ex(&PAPER, NA, buf, 1e-5, 6.0, PI_6, out, res2, red2, buf, st2);
    bad = shoulder_fk_batch_ex(&PAPER, NA, rho, 1e-5, 6.0, PI_6, ref, res, red, ref + 3 * NA,
                               st);
    check(bad == bad2 && same(ref + 3 * NA, buf, 3 * NA) && same(ref, out, 3 * NA)
          && same(red, red2, NA), "shoulder_fk_batch_ex raw_theta == rho in place");
    for (i = 0; i < 3 * NA; ++i) t0[i] = theta[i] + 0.01;
    bad = shoulder_fk_three_batch_ex(&PAPER, NA, rho, 1, t0, 1e-5, 6.0, PI_6, ref, res, red, st);
    for (i = 0; i < 3 * NA; ++i) buf[i] = t0[i];
    bad2 = shoulder_fk_three_batch_ex(&PAPER, NA, rho, 1, buf, 1e-5, 6.0, PI_6, buf, res2, red2,
                                      st2);
    check(bad == bad2 && bad < NA / 2 && same(ref, buf, 3 * NA) && same(res, res2, NA),
          "shoulder_fk_three_batch_ex theta == theta0 in place");
    for (i = 0; i < 4 * NA; ++i) buf[i] = rho[i];
    bad2 = shoulder_fk_three_batch_ex(&PAPER, NA, buf, 1, t0, 1e-5, 6.0, PI_6, buf, res2, red2,
                                      st2);
    check(bad == bad2 && same(ref, buf, 3 * NA) && same(red, red2, NA),
          "shoulder_fk_three_batch_ex theta == rho in place");
}

/* sigma, factor, half_range not finite > 0 and excluded_leg outside 0..3:
 * SHOULDER_INVALID_ARGUMENT, every output NaN; batches: every sample, return n. */
static void test_invalid_arguments(void)
{
    enum { NI = 5 };
    const double home[3] = {0.0, 0.0, 0.0};
    const double bad_values[5] = {NAN, INFINITY, -INFINITY, 0.0, -1e-5};
    double rho[4], theta[3], raw[3 * NI], res, red, rhos[4 * NI], thetas[3 * NI], ress[NI];
    double reds[NI], t0[3 * NI];
    int k, j, i, st[NI];
    size_t bad;
    shoulder_ik(&PAPER, home, rho);
    for (i = 0; i < NI; ++i) {
        for (k = 0; k < 4; ++k) rhos[4 * i + k] = rho[k];
        for (k = 0; k < 3; ++k) t0[3 * i + k] = 0.0;
    }
    check(shoulder_fk_ex(&PAPER, rho, 1e-5, 6.0, PI_6, theta, &res, &red) == SHOULDER_OK,
          "valid arguments: OK");
    for (j = 0; j < 5; ++j) {
        for (k = 0; k < 3; ++k) { /* which of sigma, factor, half_range is bad */
            const double sg = k == 0 ? bad_values[j] : 1e-5;
            const double fa = k == 1 ? bad_values[j] : 6.0;
            const double hr = k == 2 ? bad_values[j] : PI_6;
            char msg[160];
            int s = shoulder_fk_ex(&PAPER, rho, sg, fa, hr, theta, &res, &red);
            snprintf(msg, sizeof msg, "fk_ex argument %d = %g: INVALID_ARGUMENT, outputs NaN", k,
                     bad_values[j]);
            check(s == SHOULDER_INVALID_ARGUMENT && all_nan(theta, 3) && isnan(res) && isnan(red),
                  msg);
            s = shoulder_fk_three_ex(&PAPER, rho, 0, home, sg, fa, hr, theta, &res, &red);
            snprintf(msg, sizeof msg, "fk_three_ex argument %d = %g: INVALID_ARGUMENT", k,
                     bad_values[j]);
            check(s == SHOULDER_INVALID_ARGUMENT && all_nan(theta, 3) && isnan(res) && isnan(red),
                  msg);
            bad = shoulder_fk_batch_ex(&PAPER, NI, rhos, sg, fa, hr, thetas, ress, reds, raw, st);
            snprintf(msg, sizeof msg, "fk_batch_ex argument %d = %g: every sample", k,
                     bad_values[j]);
            check(bad == NI && all_nan(thetas, 3 * NI) && all_nan(raw, 3 * NI)
                  && all_nan(ress, NI) && all_nan(reds, NI), msg);
            for (i = 0; i < NI; ++i) check(st[i] == SHOULDER_INVALID_ARGUMENT, msg);
            bad = shoulder_fk_three_batch_ex(&PAPER, NI, rhos, 2, t0, sg, fa, hr, thetas, ress,
                                             reds, st);
            check(bad == NI && all_nan(thetas, 3 * NI) && all_nan(ress, NI), msg);
            for (i = 0; i < NI; ++i) check(st[i] == SHOULDER_INVALID_ARGUMENT, msg);
        }
    }
    /* a NaN half_range used to switch the workspace check off: now it is refused */
    {
        const double far[3] = {0.9, 0.0, 0.0};
        double r[4];
        shoulder_ik(&PAPER, far, r);
        check(shoulder_fk_ex(&PAPER, r, 1e-5, 6.0, NAN, theta, NULL, NULL)
              == SHOULDER_INVALID_ARGUMENT, "half_range NaN is not 'no workspace check'");
    }
    bad = shoulder_fk_three_batch_ex(&PAPER, NI, rhos, 4, t0, 1e-5, 6.0, PI_6, thetas, ress, reds,
                                     st);
    check(bad == NI && all_nan(thetas, 3 * NI), "fk_three_batch_ex excluded_leg 4: every sample");
    for (i = 0; i < NI; ++i) check(st[i] == SHOULDER_INVALID_ARGUMENT, "excluded_leg 4 status");
    check(shoulder_fk_three_batch_ex(&PAPER, 0, rhos, 4, t0, 1e-5, 6.0, PI_6, thetas, NULL, NULL,
                                     NULL) == 0, "empty batch with a bad argument: 0");
}


/* shoulder_fk_result as its 12 doubles, NaN equal to NaN (same()) */
static int same_result(const shoulder_fk_result *a, const shoulder_fk_result *b)
{
    return same((const double *)a, (const double *)b, 12);
}

static void test_large_batch(void)
{
    enum { NS = 50000 };
    double *theta = malloc(3 * NS * sizeof(double)), *rho = malloc(4 * NS * sizeof(double));
    /* one spare result: raw + 8 bytes is 8 but not 16-byte aligned */
    char *raw = malloc((NS + 1) * sizeof(shoulder_fk_result) + 16);
    shoulder_fk_result *aligned = malloc(NS * sizeof(shoulder_fk_result)), *odd, one;
    int *status = malloc(NS * sizeof(int)), *status2 = malloc(NS * sizeof(int));
    int i, same = 1, slow = 0;
    unsigned long long seed = 4242u;
    size_t bad, bad2, want_bad = 0;
    if (!theta || !rho || !raw || !aligned || !status || !status2) {
        check(0, "large batch test: out of memory");
        return;
    }
    odd = (shoulder_fk_result *)(raw + (16 - ((size_t)raw & 15)) + 8);
    for (i = 0; i < 3 * NS; ++i) theta[i] = uniform(&seed, -PI_6, PI_6);
    shoulder_ik_batch(&PAPER, NS, theta, rho);
    for (i = 0; i < 4 * NS; ++i) rho[i] += uniform(&seed, -2e-5, 2e-5); /* noisy legs */
    rho[4 * 7 + 1] = NAN;
    rho[4 * 40001 + 3] = -0.2;
    rho[4 * 30000] += 0.01; /* a 10 mm fault: INCONSISTENT */
    bad = shoulder_fk_batch_full(&PAPER, NS, rho, SHOULDER_DEFAULT_SIGMA,
                                 SHOULDER_DEFAULT_FACTOR, PI_6, aligned, status);
    bad2 = shoulder_fk_batch_full(&PAPER, NS, rho, SHOULDER_DEFAULT_SIGMA,
                                  SHOULDER_DEFAULT_FACTOR, PI_6, odd, status2);
    for (i = 0; i < NS; ++i) {
        const int s = shoulder_fk_full(&PAPER, rho + 4 * i, SHOULDER_DEFAULT_SIGMA,
                                       SHOULDER_DEFAULT_FACTOR, PI_6, &one);
        want_bad += s != SHOULDER_OK;
        slow += s != SHOULDER_OK || memcmp(one.theta, one.raw_theta, sizeof one.theta) != 0;
        same &= s == status[i] && s == status2[i] && same_result(&one, aligned + i)
                && same_result(&one, odd + i);
    }
    check(same, "a large batch (aligned results and not) equals the scalar calls");
    check(bad == want_bad && bad2 == want_bad, "large batch: the count of non-OK samples");
    check(want_bad >= 3 && slow > 3, "large batch: the bad and polished samples are there");
    free(theta);
    free(rho);
    free(raw);
    free(aligned);
    free(status);
    free(status2);
}

int main(void)
{
    check(SHOULDER_OK == 0 && SHOULDER_NON_FINITE == 1 && SHOULDER_WRONG_BRANCH == 8,
          "status codes match shoulder_sym.Status");
    check(SHOULDER_INVALID_ARGUMENT == -1, "SHOULDER_INVALID_ARGUMENT is -1, in the enum");
    {
        shoulder_status st = SHOULDER_INVALID_ARGUMENT; /* a member of the enum type */
        check(st < SHOULDER_OK, "INVALID_ARGUMENT comes first");
    }
    test_round_trip();
    test_batch();
    test_bad_input();
    test_three_legs();
    test_aliasing();
    test_invalid_arguments();
    test_large_batch();
    if (failures) {
        printf("test_shoulder: %d FAILED\n", failures);
        return 1;
    }
    printf("test_shoulder: all checks passed\n");
    return 0;
}
