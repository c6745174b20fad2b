/*
 * Batches of libm calls through glibc's vector libm (libmvec), chosen at run time for the
 * CPU, with a portable scalar fallback (pass 2 of the blocked two-pass FK loop).
 *
 * The vector path is compiled in with GCC (>= 8; verified with 12.2) on x86-64 Linux with
 * glibc >= 2.35 (whose libmvec has atan2), unless SHOULDER_NO_VECTOR_LIBM is defined.  It
 * calls libmvec's atan2 variants by name (any -O level, with or without -fopenmp-simd), so
 * shoulder_vector_libm() == 1 means they are used; it needs -lm (glibc's libm.so linker
 * script pulls in libmvec.so.1 AS_NEEDED) and does NOT use -ffast-math.
 * One build serves every x86-64: clones for AVX-512F, AVX2, AVX and SSE2 (the x86-64
 * baseline), picked once, on the first call (not by an ifunc resolver, which would run
 * before AddressSanitizer is initialised).  Anywhere else (other compilers, OS,
 * architectures, or -DSHOULDER_NO_VECTOR_LIBM) the same functions are plain C99 loops over
 * the scalar libm.
 *
 * Accuracy: glibc tests libmvec to a 4-ulp maximum error (sourceware.org/glibc/wiki/libmvec);
 * measured here (glibc 2.36, every clone): <= 2 ulp from the scalar atan2 and from the
 * correctly rounded value (tests/c/test_vector_libm.c, tests/test_vector_libm.py), so results
 * may differ in the last bits from the scalar atan2 (and the AVX/SSE2 clones from the
 * AVX2/AVX-512 ones).  Every element goes through the same vector code whatever its position
 * in the batch (the tail is padded to a full block): one input gives one output at any n and
 * offset.  Special values (NaN in -> NaN out, signed zeros, infinities) equal the scalar
 * atan2 bit for bit in the tests; glibc does not promise C99 floating-point exceptions or
 * errno from libmvec.
 */
#ifndef SHOULDER_VECTOR_LIBM_H
#define SHOULDER_VECTOR_LIBM_H

#include <limits.h> /* with glibc this defines __GLIBC__ and __GLIBC_MINOR__ */
#include <stddef.h>

#if !defined(SHOULDER_NO_VECTOR_LIBM) && defined(__GNUC__) && !defined(__clang__) && \
    !defined(__INTEL_COMPILER) && __GNUC__ >= 8 && defined(__x86_64__) && defined(__linux__) && \
    defined(__GLIBC__) && (__GLIBC__ > 2 || (__GLIBC__ == 2 && __GLIBC_MINOR__ >= 35))
#define SHOULDER_HAVE_VECTOR_LIBM 1
#else
#define SHOULDER_HAVE_VECTOR_LIBM 0
#endif

/*
 * SHOULDER_TARGET_CLONES: put it in front of a function definition to get one clone per ISA
 * (AVX-512F, AVX2, AVX, baseline) chosen at load time, the same set as shoulder_atan2_n;
 * at -O3 each clone vectorises straight-line arithmetic at its own width (sqrt and division
 * stay single instructions with -fno-math-errno; with -ffp-contract=off the clones give
 * bit-identical results).  It expands to nothing in the portable build.  Usage:
 *
 *     SHOULDER_TARGET_CLONES
 *     static void arithmetic_pass(size_t n, const double *restrict a, double *restrict b)
 *     {
 *         size_t i;
 *         for (i = 0; i < n; ++i) b[i] = sqrt(a[i]) / (1.0 + a[i]);
 *     }
 */
#if SHOULDER_HAVE_VECTOR_LIBM
#define SHOULDER_TARGET_CLONES __attribute__((target_clones("avx512f", "avx2", "avx", "default")))
#else
#define SHOULDER_TARGET_CLONES
#endif

/* Elements per vector block: the widest clone (AVX-512, 8 doubles).  Batches whose length
 * is a multiple of it need no padded tail. */
#define SHOULDER_VECTOR_BLOCK 8

#ifdef __cplusplus
extern "C" {
#endif

/* out[i * out_stride] = atan2(y[i], x[i]) (rad) for i < n; y and x contiguous.
 * out_stride >= 1; out may be y or x itself when out_stride == 1 (in place), no other
 * overlap.  out_stride == 0 keeps C's sequential meaning (out[0] = atan2(y[n-1], x[n-1])). */
void shoulder_atan2_n(size_t n, const double *y, const double *x, double *out,
                      size_t out_stride);

/* The same through one named clone: isa is "avx512f", "avx2", "avx", "sse2" (vector build)
 * or "scalar" (the scalar libm loop, in every build).  Returns 0, or -1 (nothing written)
 * when isa is unknown, not compiled in, or not supported by this CPU.  For tests and
 * benchmarks. */
int shoulder_atan2_n_isa(const char *isa, size_t n, const double *y, const double *x,
                         double *out, size_t out_stride);

/* 1 if the vector libm path is compiled in, else 0. */
int shoulder_vector_libm(void);

/* The clone shoulder_atan2_n runs on this CPU: "avx512f", "avx2", "avx", "sse2", or
 * "scalar" in the portable build.  Static string. */
const char *shoulder_vector_libm_isa(void);

#ifdef __cplusplus
}
#endif

#endif /* SHOULDER_VECTOR_LIBM_H */
