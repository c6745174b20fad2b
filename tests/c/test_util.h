/* Shared helpers of the C tests (one test executable per .c file includes this once). */
#ifndef SHOULDER_TEST_UTIL_H
#define SHOULDER_TEST_UTIL_H

#include <math.h>
#include <stdio.h>

static int failures = 0;

/* Count and print a failed check. */
static void check(int ok, const char *what)
{
    if (!ok) {
        ++failures;
        printf("FAIL: %s\n", what);
    }
}

/* xorshift64*: a seeded, portable uniform in [lo, hi). */
static double uniform(unsigned long long *state, double lo, double hi)
{
    unsigned long long x = *state;
    x ^= x >> 12;
    x ^= x << 25;
    x ^= x >> 27;
    *state = x;
    return lo + (hi - lo) * (double)((x * 2685821657736338717ULL) >> 11) / 9007199254740992.0;
}

/* 1 where every x[k] is NaN. */
static int all_nan(const double *x, int n)
{
    int k;
    for (k = 0; k < n; ++k) {
        if (!isnan(x[k])) return 0;
    }
    return 1;
}

#endif /* SHOULDER_TEST_UTIL_H */
