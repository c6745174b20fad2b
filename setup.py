"""Build hook; all metadata lives in pyproject.toml.

Builds the optional CPython extension ``shoulder_sym._ckin`` from the generated C99 kernels
(generated/shoulder_gen.c), the hand-written C API (src/c/shoulder_kinematics.c,
src/c/vector_libm.c) and the binding (src/shoulder_sym/_ckin.c).  It is
``optional``: without a C compiler the install still succeeds and ``backend="c"`` raises
BackendError.  ``-ffp-contract=off`` keeps the compiler from fusing a*b + c into an FMA,
so the C performs the numpy module's operations exactly (bit-identical results).
``-fno-math-errno`` lets ``sqrt`` compile to one instruction (results unchanged; the
generated C never reads errno): about 10 % faster FK batches, measured.
``-O3``: GCC 12 vectorises the straight-line arithmetic loops only there, per
``SHOULDER_TARGET_CLONES`` clone (src/c/vector_libm.h).  ``-fopenmp-simd`` honours
``#pragma omp simd`` (no OpenMP runtime), which the vector libm loops need to call glibc's
libmvec; ``-lm`` links it (glibc's libm.so pulls in libmvec.so.1 as needed).  No
``-ffast-math``: it breaks NaN handling.  ``-std=c99`` keeps the GNU attributes that the
vector path uses (``target``, ``target_clones``, ``ifunc``, ``simd``), all behind
compiler/platform guards.
"""

from setuptools import Extension, setup
from setuptools.command.build_ext import build_ext

GCC_FLAGS = ["-std=c99", "-O3", "-ffp-contract=off", "-fno-math-errno", "-fopenmp-simd"]
MSVC_FLAGS = ["/O2", "/fp:precise"]


class BuildExt(build_ext):
    """Pick the flags for the compiler in use (the GCC/Clang ones mean nothing to MSVC)."""

    def build_extensions(self):
        msvc = self.compiler.compiler_type == "msvc"
        flags = MSVC_FLAGS if msvc else GCC_FLAGS
        for ext in self.extensions:
            ext.extra_compile_args = list(flags)
            ext.libraries = [] if msvc else ["m"]
        super().build_extensions()


setup(
    ext_modules=[
        Extension(
            "shoulder_sym._ckin",
            sources=["src/shoulder_sym/_ckin.c", "src/c/shoulder_kinematics.c",
                     "src/c/fk_fast.c", "src/c/legmodel.c", "src/c/general_fk.c",
                     "src/c/vector_libm.c",
                     "generated/shoulder_gen.c"],
            include_dirs=["src/c", "generated"],
            depends=["src/c/shoulder_kinematics.h", "src/c/fk_internal.h", "src/c/legmodel.h",
                     "src/c/general_fk.h",
                     "src/c/vector_libm.h", "generated/shoulder_gen.h",
                     "generated/shoulder_gen_inline.h"],
            optional=True,
        )
    ],
    cmdclass={"build_ext": BuildExt},
)
