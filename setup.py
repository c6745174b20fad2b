"""Build hook; all metadata lives in pyproject.toml.

Builds the optional CPython extension ``shoulder_sym._ckin`` from the generated C99 kernels
(generated/shoulder_gen.c), the hand-written C API (src/c/shoulder_kinematics.c,
src/c/vector_libm.c) and the binding (src/shoulder_sym/_ckin.c).  It is
``optional``: without a C compiler the install still succeeds, prints a banner saying the
extension was skipped and how to get it (BuildExt below; SHOULDER_SYM_REQUIRE_C=1 makes
it an error instead), and ``backend="c"`` raises BackendError.
``-ffp-contract=off`` keeps the compiler from fusing a*b + c into an FMA, so the C performs
the numpy module's operations exactly (bit-identical results).
``-fno-math-errno`` lets ``sqrt`` compile to one instruction (results unchanged; the
generated C never reads errno): about 10 % faster FK batches, measured.
``-O3``: GCC 12 vectorises the straight-line arithmetic loops only there, per
``SHOULDER_TARGET_CLONES`` clone (src/c/vector_libm.h).  ``-fopenmp-simd`` honours
``#pragma omp simd`` (no OpenMP runtime; the sources compile clean without it too, and
src/c/vector_libm.c calls glibc's libmvec by name either way); ``-lm`` links libmvec
(glibc's libm.so pulls in libmvec.so.1 as needed).  No
``-ffast-math``: it breaks NaN handling.  ``-std=c99`` keeps the GNU attributes that the
vector path uses (``target``, ``target_clones``, vector types), all behind
compiler/platform guards.
"""

import os
import sys

from setuptools import Extension, setup
from setuptools.command.build_ext import build_ext

GCC_FLAGS = ["-std=c99", "-O3", "-ffp-contract=off", "-fno-math-errno", "-fopenmp-simd"]
MSVC_FLAGS = ["/O2", "/fp:precise"]


SKIPPED = """
************************************************************************************
shoulder-sym: the optional C extension shoulder_sym._ckin was NOT built
({reason}).
The package works without it (backend="numpy", the default); backend="c" and the
C speed-ups raise BackendError until it is built.  To get it: install a C compiler
(Debian/Ubuntu: apt-get install gcc python3-dev; Fedora: dnf install gcc python3-devel;
macOS: xcode-select --install), then reinstall: pip install --force-reinstall .
************************************************************************************
"""


def _tell(message: str) -> None:
    """Print to stderr and, since pip hides a successful build's output, to the terminal
    as well when there is one (pip install -v shows stderr anyway)."""
    print(message, file=sys.stderr, flush=True)
    try:
        with open("/dev/tty", "w") as tty:  # no terminal (CI, pipes): stderr only
            tty.write(message)
    except OSError:
        pass


class BuildExt(build_ext):
    """Pick the flags for the compiler in use (the GCC/Clang ones mean nothing to MSVC);
    if the extension does not build, say so and how to get it (the install continues)."""

    def build_extensions(self):
        msvc = self.compiler.compiler_type == "msvc"
        flags = MSVC_FLAGS if msvc else GCC_FLAGS
        for ext in self.extensions:
            ext.extra_compile_args = list(flags)
            ext.libraries = [] if msvc else ["m"]
            ext.optional = not os.environ.get("SHOULDER_SYM_REQUIRE_C")
        super().build_extensions()

    def run(self):
        try:
            super().run()
        except Exception as exc:  # no compiler at all (DistutilsPlatformError, ...)
            if os.environ.get("SHOULDER_SYM_REQUIRE_C"):
                raise
            _tell(SKIPPED.format(reason=f"{type(exc).__name__}: {exc}"))

    def _reason(self, exc: Exception) -> str:
        cc = getattr(self.compiler, "compiler_so", None) or ["the C compiler"]
        return f"{type(exc).__name__}: {cc[0]} failed"

    def build_extension(self, ext):
        try:
            super().build_extension(ext)
        except Exception as exc:  # the compiler or linker failed (CompileError, LinkError)
            if os.environ.get("SHOULDER_SYM_REQUIRE_C"):
                raise
            _tell(SKIPPED.format(reason=self._reason(exc)))


setup(
    ext_modules=[
        Extension(
            "shoulder_sym._ckin",
            sources=["src/shoulder_sym/_ckin.c", "src/c/shoulder_kinematics.c",
                     "src/c/fk_fast.c", "src/c/legmodel.c", "src/c/general_fk.c",
                     "src/c/general_three.c",
                     "src/c/vector_libm.c", "src/c/dynamics.c",
                     "generated/shoulder_gen.c"],
            include_dirs=["src/c", "generated"],
            depends=["src/c/shoulder_kinematics.h", "src/c/fk_internal.h", "src/c/legmodel.h",
                     "src/c/general_fk.h", "src/c/general_three.h", "src/c/dynamics.h",
                     "src/c/vector_libm.h", "generated/shoulder_gen.h",
                     "generated/shoulder_gen_inline.h"],
            optional=True,  # build_extension above reports the failure itself
        )
    ],
    cmdclass={"build_ext": BuildExt},
)
