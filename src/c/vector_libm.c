/* Batches of atan2 through glibc's vector libm, or the scalar libm; see vector_libm.h. */
#include "vector_libm.h"

#include <math.h>
#include <string.h>

#if SHOULDER_HAVE_VECTOR_LIBM
#include <immintrin.h>
#endif

/* The scalar loop: the portable build's shoulder_atan2_n and the "scalar" reference in
 * every build. */
static void atan2_n_scalar(size_t n, const double *y, const double *x, double *out,
                           size_t out_stride)
{
    size_t i;
    for (i = 0; i < n; ++i) out[i * out_stride] = atan2(y[i], x[i]);
}

#if SHOULDER_HAVE_VECTOR_LIBM

/* glibc's libmvec atan2 variants (glibc >= 2.35), by their vector-function-ABI names:
 * called explicitly, so the vector path does not depend on the compiler vectorising a loop
 * (no `omp simd`, no -fopenmp-simd, any -O level): shoulder_vector_libm() == 1 means
 * these are what shoulder_atan2_n calls. */
__attribute__((target("avx512f"))) extern __m512d _ZGVeN8vv_atan2(__m512d, __m512d);
__attribute__((target("avx2"))) extern __m256d _ZGVdN4vv_atan2(__m256d, __m256d);
__attribute__((target("avx"))) extern __m256d _ZGVcN4vv_atan2(__m256d, __m256d);
extern __m128d _ZGVbN2vv_atan2(__m128d, __m128d);

#define BLOCK SHOULDER_VECTOR_BLOCK

/* One block of BLOCK (8) elements through one ISA's variant: o[k] = atan2(y[k], x[k]);
 * o may be y or x (both are loaded before the store). */
__attribute__((target("avx512f"))) static inline void block_avx512f(const double *y,
                                                                    const double *x, double *o)
{
    _mm512_storeu_pd(o, _ZGVeN8vv_atan2(_mm512_loadu_pd(y), _mm512_loadu_pd(x)));
}

__attribute__((target("avx2"))) static inline void block_avx2(const double *y, const double *x,
                                                              double *o)
{
    const __m256d lo = _ZGVdN4vv_atan2(_mm256_loadu_pd(y), _mm256_loadu_pd(x));
    const __m256d hi = _ZGVdN4vv_atan2(_mm256_loadu_pd(y + 4), _mm256_loadu_pd(x + 4));
    _mm256_storeu_pd(o, lo);
    _mm256_storeu_pd(o + 4, hi);
}

__attribute__((target("avx"))) static inline void block_avx(const double *y, const double *x,
                                                            double *o)
{
    const __m256d lo = _ZGVcN4vv_atan2(_mm256_loadu_pd(y), _mm256_loadu_pd(x));
    const __m256d hi = _ZGVcN4vv_atan2(_mm256_loadu_pd(y + 4), _mm256_loadu_pd(x + 4));
    _mm256_storeu_pd(o, lo);
    _mm256_storeu_pd(o + 4, hi);
}

static inline void block_sse2(const double *y, const double *x, double *o)
{
    __m128d r[BLOCK / 2];
    size_t k;
    for (k = 0; k < BLOCK / 2; ++k)
        r[k] = _ZGVbN2vv_atan2(_mm_loadu_pd(y + 2 * k), _mm_loadu_pd(x + 2 * k));
    for (k = 0; k < BLOCK / 2; ++k) _mm_storeu_pd(o + 2 * k, r[k]);
}

/* Whole blocks straight from the arrays (stride 1) or through a buffer (other strides),
 * then the tail padded to one block with atan2(0, 1): every element goes through the same
 * vector code whatever its position.  out_stride == 0: every iteration writes out[0], so
 * the last one wins (C's sequential meaning). */
#define ATAN2_N_VECTOR(block)                                                                 \
    do {                                                                                      \
        size_t whole, b, k;                                                                   \
        double ty[BLOCK], tx[BLOCK], to[BLOCK];                                               \
        if (out_stride == 0) {                                                                \
            if (n == 0) return;                                                               \
            y += n - 1;                                                                       \
            x += n - 1;                                                                       \
            n = 1;                                                                            \
            out_stride = 1;                                                                   \
        }                                                                                     \
        whole = n - n % BLOCK;                                                                \
        for (b = 0; b < whole; b += BLOCK) {                                                  \
            if (out_stride == 1) {                                                            \
                block(y + b, x + b, out + b);                                                 \
            } else {                                                                          \
                block(y + b, x + b, to);                                                      \
                for (k = 0; k < BLOCK; ++k) out[(b + k) * out_stride] = to[k];                \
            }                                                                                 \
        }                                                                                     \
        if (whole < n) {                                                                      \
            const size_t rest = n - whole;                                                    \
            for (k = 0; k < BLOCK; ++k) {                                                     \
                ty[k] = k < rest ? y[whole + k] : 0.0;                                        \
                tx[k] = k < rest ? x[whole + k] : 1.0;                                        \
            }                                                                                 \
            block(ty, tx, to);                                                                \
            for (k = 0; k < rest; ++k) out[(whole + k) * out_stride] = to[k];                 \
        }                                                                                     \
    } while (0)

/* One clone per ISA; the unattributed one is the x86-64 baseline (SSE2). */
__attribute__((target("avx512f"))) static void atan2_n_avx512f(size_t n, const double *y,
                                                               const double *x, double *out,
                                                               size_t out_stride)
{
    ATAN2_N_VECTOR(block_avx512f);
}

__attribute__((target("avx2"))) static void atan2_n_avx2(size_t n, const double *y,
                                                         const double *x, double *out,
                                                         size_t out_stride)
{
    ATAN2_N_VECTOR(block_avx2);
}

__attribute__((target("avx"))) static void atan2_n_avx(size_t n, const double *y,
                                                       const double *x, double *out,
                                                       size_t out_stride)
{
    ATAN2_N_VECTOR(block_avx);
}

static void atan2_n_sse2(size_t n, const double *y, const double *x, double *out,
                         size_t out_stride)
{
    ATAN2_N_VECTOR(block_sse2);
}

typedef void atan2_n_fn(size_t, const double *, const double *, double *, size_t);

static const struct {
    const char *isa;
    atan2_n_fn *fn;
} CLONES[] = {{"avx512f", atan2_n_avx512f}, {"avx2", atan2_n_avx2}, {"avx", atan2_n_avx},
              {"sse2", atan2_n_sse2}, {"scalar", atan2_n_scalar}};

#define N_CLONES (sizeof CLONES / sizeof CLONES[0])

/* May clone i run on this CPU?  __builtin_cpu_supports also checks that the OS saves the
 * AVX / AVX-512 registers. */
static int clone_supported(size_t i)
{
    __builtin_cpu_init();
    switch (i) {
    case 0: return __builtin_cpu_supports("avx512f");
    case 1: return __builtin_cpu_supports("avx2");
    case 2: return __builtin_cpu_supports("avx");
    default: return 1;
    }
}

/* The widest supported clone, in the order GCC's target_clones resolver uses. */
static size_t best_clone(void)
{
    size_t i = 0;
    while (!clone_supported(i)) ++i;
    return i;
}

/* The clone is picked on the first call, not by a GNU ifunc resolver: a resolver runs
 * during relocation, before AddressSanitizer / UBSan are initialised, and crashed the
 * sanitizer builds.  Threads racing on the first call all store the same pointer (atomic
 * accesses, so there is no data race). */
static atan2_n_fn *chosen_clone;

void shoulder_atan2_n(size_t n, const double *y, const double *x, double *out,
                      size_t out_stride)
{
    atan2_n_fn *fn = __atomic_load_n(&chosen_clone, __ATOMIC_RELAXED);
    if (fn == NULL) {
        fn = CLONES[best_clone()].fn;
        __atomic_store_n(&chosen_clone, fn, __ATOMIC_RELAXED);
    }
    fn(n, y, x, out, out_stride);
}

int shoulder_vector_libm(void)
{
    return 1;
}

const char *shoulder_vector_libm_isa(void)
{
    return CLONES[best_clone()].isa;
}

int shoulder_atan2_n_isa(const char *isa, size_t n, const double *y, const double *x,
                         double *out, size_t out_stride)
{
    size_t i;
    for (i = 0; i < N_CLONES; ++i) {
        if (strcmp(isa, CLONES[i].isa) == 0) {
            if (!clone_supported(i)) return -1;
            CLONES[i].fn(n, y, x, out, out_stride);
            return 0;
        }
    }
    return -1;
}

#else /* portable build: the scalar libm */

void shoulder_atan2_n(size_t n, const double *y, const double *x, double *out,
                      size_t out_stride)
{
    atan2_n_scalar(n, y, x, out, out_stride);
}

int shoulder_vector_libm(void)
{
    return 0;
}

const char *shoulder_vector_libm_isa(void)
{
    return "scalar";
}

int shoulder_atan2_n_isa(const char *isa, size_t n, const double *y, const double *x,
                         double *out, size_t out_stride)
{
    if (strcmp(isa, "scalar") != 0) return -1;
    atan2_n_scalar(n, y, x, out, out_stride);
    return 0;
}

#endif
