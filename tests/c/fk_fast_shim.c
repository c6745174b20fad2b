/*
 * fk_fast_shim.c: ctypes entry points for tests/test_fast.py (not part of the library, not
 * built by tests/c/Makefile: the test compiles it with the C sources into a shared object).
 *
 * shim_fk_fast: the static inline kernel shoulder_gen_fk_fast over n samples, every output
 *   into one row of FK_FAST_WIDTH doubles (the fields of the numpy kernel's FkFast, in order
 *   and flattened: atan2_y 3, atan2_x 3, residual, redundancy, null 4, reach, sin_angle, alt_margin 2,
 *   mirror_bound).
 * shim_counting_fk_core, shim_counting_fk_checks: the test compiles src/c/fk_fast.c with
 *   -Dshoulder_internal_fk_core=shim_counting_fk_core and
 *   -Dshoulder_internal_fk_checks=shim_counting_fk_checks, so every sample the blocked batch
 *   loop does not answer itself comes through one of them; shim_watch marks its row in a
 *   flag array (which samples the C fast rule sent to the full rules): 1 through fk_core
 *   (from fk_closed), 2 through fk_checks (from the fast kernel's values).
 */
#include <stddef.h>

#include "fk_internal.h"
#include "shoulder_gen.h"
#include "shoulder_gen_inline.h"

#define FK_FAST_WIDTH 17

void shim_fk_fast(const double *k, size_t n, const double *rho, double *out)
{
    size_t i;
    for (i = 0; i < n; ++i) {
        double *o = out + FK_FAST_WIDTH * i;
        shoulder_gen_fk_fast(k, rho + 4 * i, o, o + 3, o + 6, o + 7, o + 8, o + 12, o + 13,
                             o + 14, o + 16);
    }
}

int shim_counting_fk_core(const shoulder_coefficients *c, const double rho[4], double sigma,
                          double factor, double half_range, shoulder_fk_result *out);

static const double *watch_base;
static size_t watch_n;
static unsigned char *watch_flags;

/* Mark flags[i] = 1 for each row i of base (n x 4) that reaches fk_core; NULL: stop. */
void shim_watch(const double *base, size_t n, unsigned char *flags)
{
    watch_base = base;
    watch_n = n;
    watch_flags = flags;
}

static void mark(const double rho[4], unsigned char how)
{
    if (watch_flags != NULL && rho >= watch_base && rho < watch_base + 4 * watch_n) {
        watch_flags[(size_t)(rho - watch_base) / 4] = how;
    }
}

int shim_counting_fk_core(const shoulder_coefficients *c, const double rho[4], double sigma,
                          double factor, double half_range, shoulder_fk_result *out)
{
    mark(rho, 1);
    return shoulder_internal_fk_core(c, rho, sigma, factor, half_range, out);
}

int shim_counting_fk_checks(const shoulder_coefficients *c, const double rho[4], double sigma,
                            double factor, double half_range,
                            const shoulder_internal_first_pass *f, shoulder_fk_result *out);

int shim_counting_fk_checks(const shoulder_coefficients *c, const double rho[4], double sigma,
                            double factor, double half_range,
                            const shoulder_internal_first_pass *f, shoulder_fk_result *out)
{
    mark(rho, 2);
    return shoulder_internal_fk_checks(c, rho, sigma, factor, half_range, f, out);
}
