"""Batches of atan2 through glibc's vector libm (src/c/vector_libm.c).

Both builds are compiled here with ctypes, with setup.py's flags: the default one (on x86-64
glibc >= 2.35 with GCC: libmvec clones for AVX-512F / AVX2 / AVX / SSE2 picked at load time)
and the portable fallback (-DSHOULDER_NO_VECTOR_LIBM, the scalar libm every other platform
gets).  Oracles: math.atan2 (glibc's scalar atan2, <= 1 ulp from the correctly rounded value
here), numpy.arctan2 and a correctly rounded reference from mpmath at 200 bits.  Measured on
x86-64 glibc 2.36 (every clone, FK range and all quadrants): the vector clones <= 2 ulp from
math.atan2, from numpy.arctan2 and from the correctly rounded value; the fallback
bit-identical to math.atan2.  The standalone C test (tests/c/test_vector_libm.c) covers
strides, padded tails and the IEEE special values in both builds as well.
"""

from __future__ import annotations

import ctypes
import math
import shutil
import subprocess
from pathlib import Path

import mpmath
import numpy as np
import pytest

from .cbuild import compiler, setup_flags

ROOT = Path(__file__).resolve().parents[1]
SOURCE = ROOT / "src" / "c" / "vector_libm.c"
VECTOR_ULP = 2  # measured max of every clone over the inputs below (glibc tests to 4)
ISAS = ("avx512f", "avx2", "avx", "sse2")
LIBMVEC = {"avx512f": "_ZGVeN8vv_atan2", "avx2": "_ZGVdN4vv_atan2",
           "avx": "_ZGVcN4vv_atan2", "sse2": "_ZGVbN2vv_atan2"}
P_DOUBLE = ctypes.POINTER(ctypes.c_double)


def _compile(cc: str, out: Path, *extra: str, drop: tuple[str, ...] = ()) -> None:
    flags = [f for f in setup_flags() if f not in drop]
    subprocess.run([cc, *flags, *extra, "-o", str(out), str(SOURCE), "-lm"], check=True)


class Lib:
    """One build of vector_libm.c loaded with ctypes."""

    def __init__(self, path: Path):
        self.dll = ctypes.CDLL(str(path))
        self.dll.shoulder_atan2_n.argtypes = [ctypes.c_size_t, P_DOUBLE, P_DOUBLE, P_DOUBLE,
                                              ctypes.c_size_t]
        self.dll.shoulder_atan2_n.restype = None
        self.dll.shoulder_atan2_n_isa.argtypes = [ctypes.c_char_p, *self.dll.shoulder_atan2_n
                                                  .argtypes]
        self.dll.shoulder_vector_libm_isa.restype = ctypes.c_char_p
        self.vector = bool(self.dll.shoulder_vector_libm())
        self.isa = self.dll.shoulder_vector_libm_isa().decode()

    def atan2(self, y: np.ndarray, x: np.ndarray, isa: str | None = None) -> np.ndarray | None:
        """shoulder_atan2_n (isa None) or one clone; None if that clone cannot run here."""
        y, x = np.ascontiguousarray(y, np.float64), np.ascontiguousarray(x, np.float64)
        out = np.full(y.shape, -7.0)
        args = (y.size, y.ctypes.data_as(P_DOUBLE), x.ctypes.data_as(P_DOUBLE),
                out.ctypes.data_as(P_DOUBLE), 1)
        if isa is None:
            self.dll.shoulder_atan2_n(*args)
        elif self.dll.shoulder_atan2_n_isa(isa.encode(), *args) != 0:
            return None
        return out


@pytest.fixture(scope="module")
def cc():
    return compiler()


@pytest.fixture(scope="module")
def builds(cc, tmp_path_factory):
    """{"default": the build setup.py makes, "portable": -DSHOULDER_NO_VECTOR_LIBM}."""
    tmp = tmp_path_factory.mktemp("vlibm")
    _compile(cc, tmp / "libvlibm.so", "-shared", "-fPIC")
    _compile(cc, tmp / "libvlibm_portable.so", "-shared", "-fPIC", "-DSHOULDER_NO_VECTOR_LIBM")
    return {"default": Lib(tmp / "libvlibm.so"), "portable": Lib(tmp / "libvlibm_portable.so")}


def _ordered(a: np.ndarray) -> np.ndarray:
    i = np.ascontiguousarray(a, np.float64).view(np.int64)
    return np.where(i < 0, np.int64(-(2 ** 63)) - i, i)


def ulp(a: np.ndarray, b: np.ndarray) -> int:
    """Max distance in ulp between two arrays of finite doubles."""
    return int(np.abs(_ordered(a) - _ordered(b)).max())


def _inputs(rng, n=8003):
    """(y, x): angles within +-pi/3 at radii 1e-3..10 (the FK range), then all quadrants."""
    t = rng.uniform(-math.pi / 3, math.pi / 3, n)
    r = rng.uniform(1e-3, 10.0, n)
    return (np.concatenate([r * np.sin(t), rng.uniform(-2, 2, n)]),
            np.concatenate([r * np.cos(t), rng.uniform(-2, 2, n)]))


def _clones(lib: Lib):
    return [None, "scalar", *(isa for isa in ISAS if lib.vector)]


def test_the_default_build_has_the_vector_libm_where_it_exists(builds):
    default, portable = builds["default"], builds["portable"]
    assert not portable.vector and portable.isa == "scalar"
    assert default.vector == (default.isa in ISAS)
    if default.vector:  # this CPU runs the dispatched clone and every narrower one
        runs = [default.atan2(np.zeros(1), np.ones(1), isa) is not None for isa in ISAS]
        assert runs == [i >= ISAS.index(default.isa) for i in range(len(ISAS))]
    for isa in ISAS:
        assert portable.atan2(np.zeros(1), np.ones(1), isa) is None


@pytest.mark.parametrize("build", ["default", "portable"])
def test_against_math_atan2_and_numpy(builds, build, rng):
    """Vector clones within VECTOR_ULP of math.atan2 and numpy.arctan2; scalar ones exact."""
    lib = builds[build]
    y, x = _inputs(rng)
    ref = np.array([math.atan2(a, b) for a, b in zip(y, x, strict=True)])
    npy = np.arctan2(y, x)
    for isa in _clones(lib):
        out = lib.atan2(y, x, isa)
        if out is None:
            continue
        vector = lib.vector and isa != "scalar"
        if vector:
            assert 0 < ulp(out, ref) <= VECTOR_ULP, isa  # > 0: libmvec, not the scalar libm
            assert ulp(out, npy) <= VECTOR_ULP, isa
        else:
            np.testing.assert_array_equal(out, ref)


def test_against_a_correctly_rounded_reference(builds, rng):
    """<= VECTOR_ULP (vector) and <= 1 ulp (scalar glibc) from mpmath's atan2 at 200 bits."""
    y, x = _inputs(rng, 400)
    with mpmath.workprec(200):
        exact = np.array([float(mpmath.atan2(mpmath.mpf(a), mpmath.mpf(b)))
                          for a, b in zip(y, x, strict=True)])
    for build, lib in builds.items():
        for isa in _clones(lib):
            out = lib.atan2(y, x, isa)
            if out is not None:
                bound = VECTOR_ULP if lib.vector and isa != "scalar" else 1
                assert ulp(out, exact) <= bound, (build, isa)


def test_nan_in_nan_out_and_special_values(builds):
    """NaN in -> NaN out; infinities and signed zeros as math.atan2, in both builds."""
    special = [math.nan, -math.nan, math.inf, -math.inf, 0.0, -0.0, 1.0, -1.0, 5e-324, 1e308]
    y = np.repeat(np.array(special), len(special))
    x = np.tile(np.array(special), len(special))
    ref = np.array([math.atan2(a, b) for a, b in zip(y, x, strict=True)])
    for lib in builds.values():
        for isa in _clones(lib):
            out = lib.atan2(y, x, isa)
            if out is None:
                continue
            np.testing.assert_array_equal(np.isnan(out), np.isnan(ref))
            np.testing.assert_array_equal(np.signbit(out[~np.isnan(ref)]),
                                          np.signbit(ref[~np.isnan(ref)]))
            np.testing.assert_array_equal(out, ref)


@pytest.mark.parametrize("drop", [(), ("-fopenmp-simd",)], ids=["setup-flags", "no-openmp-simd"])
def test_each_clone_calls_its_libmvec_variant(cc, builds, tmp_path, drop):
    """objdump of the object setup.py compiles (and of the same without -fopenmp-simd, which
    must compile clean under -Werror and still use libmvec, as shoulder_vector_libm()
    claims): every vector clone calls its own libmvec variant and never the scalar atan2
    (no scalar epilogue); the scalar loop only atan2."""
    objdump = shutil.which("objdump")
    if objdump is None or not builds["default"].vector:
        pytest.skip("no objdump" if objdump is None else "no vector libm on this platform")
    obj = tmp_path / "vector_libm.o"
    _compile(cc, obj, "-c", "-fPIC", "-Wall", "-Wextra", "-Werror", drop=drop)
    listing = subprocess.run([objdump, "-dr", str(obj)], check=True, capture_output=True,
                             text=True).stdout
    calls: dict[str, set[str]] = {}
    function = None
    for line in listing.splitlines():
        if line.endswith(">:"):
            function = line.split("<")[1][:-2]
        elif "R_X86_64_PLT32" in line and function is not None:
            calls.setdefault(function, set()).add(line.split()[-1].split("-")[0])
    for isa, variant in LIBMVEC.items():
        assert {c for c in calls[f"atan2_n_{isa}"] if "atan2" in c} == {variant}, isa
    assert calls["atan2_n_scalar"] == {"atan2"}


def test_the_extension_uses_the_same_code():
    """_ckin.atan2_n is shoulder_atan2_n: its clone, in place allowed, libmvec loaded."""
    ckin = pytest.importorskip("shoulder_sym._ckin")
    y = np.linspace(-3.0, 3.0, 1001)
    x = np.cos(y) - 0.2
    ref = np.array([math.atan2(a, b) for a, b in zip(y, x, strict=True)])
    out = np.empty_like(y)
    ckin.atan2_n(y, x, out)
    assert ulp(out, ref) <= (VECTOR_ULP if ckin.VECTOR_LIBM_ISA in ISAS else 0)
    inplace = y.copy()
    ckin.atan2_n(inplace, x, inplace)
    np.testing.assert_array_equal(inplace, out)
    with pytest.raises(ValueError, match="x must hold 1001 values"):
        ckin.atan2_n(y, x[:-1], out)
    maps = Path("/proc/self/maps")
    if ckin.VECTOR_LIBM_ISA in ISAS and maps.exists():
        assert "libmvec.so" in maps.read_text()


def test_target_clones_macro_vectorises_an_arithmetic_pass(cc, builds, tmp_path):
    """SHOULDER_TARGET_CLONES on a loop with sqrt and divisions (tests/c/target_clones_probe.c)
    gives an AVX-512F, AVX2, AVX and baseline clone, each with packed sqrt and division at its
    width and no call to sqrt."""
    objdump = shutil.which("objdump")
    if objdump is None or not builds["default"].vector:
        pytest.skip("no objdump" if objdump is None else "no vector libm on this platform")
    obj = tmp_path / "probe.o"
    subprocess.run([cc, *setup_flags(), "-c", "-fPIC", f"-I{SOURCE.parent}", "-o", str(obj),
                    str(ROOT / "tests" / "c" / "target_clones_probe.c")], check=True)
    listing = subprocess.run([objdump, "-dr", str(obj)], check=True, capture_output=True,
                             text=True).stdout
    bodies: dict[str, str] = {}
    function = None
    for line in listing.splitlines():
        if line.endswith(">:"):
            function = line.split("<")[1][:-2]
        elif function is not None:
            bodies[function] = bodies.get(function, "") + line + "\n"
    widths = {"avx512f": "%zmm", "avx2": "%ymm", "avx": "%ymm", "default": "%xmm"}
    for clone, register in widths.items():
        body = bodies.get(f"probe_arithmetic_pass.{clone}", "")
        assert "sqrt" not in "".join(ln for ln in body.splitlines() if "R_X86_64" in ln)
        for op in ("sqrtpd", "divpd"):
            assert any(op in ln and register in ln for ln in body.splitlines()), (clone, op)
