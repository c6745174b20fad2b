"""The libm floor of the FK batch: ns per atan2 and its accuracy, per clone.

Builds src/c/vector_libm.c with setup.py's flags plus the C timing loop libm_floor.c into one
shared library (ctypes), then prints, for blocks of 256 / 1000 / 4096 doubles (in L1/L2, the
blocks of the two-pass FK loop):
- ns per atan2 of the scalar glibc loop, of each vector libm clone this CPU runs, of the
  dispatched shoulder_atan2_n, of _ckin.atan2_n (one Python call per block) and of
  numpy.arctan2(y, x, out=...); ns per angle of a scalar sin + cos pair (the IK's floor);
- the max ulp error of each against math.atan2 (glibc's scalar atan2), numpy.arctan2 and a
  correctly rounded reference (mpmath, 200 bits).
Inputs: seeded angles within +-pi/3 at radii 1e-3..10 (the FK range).  No assertions.

    .venv/bin/python benchmarks/libm_floor.py [--quick]
"""

from __future__ import annotations

import argparse
import ast
import ctypes
import math
import platform
import shutil
import subprocess
import sys
import tempfile
import timeit
from pathlib import Path

import mpmath
import numpy as np

ROOT = Path(__file__).resolve().parents[1]
SIZES = (256, 1000, 4096)
ISAS = ("scalar", "sse2", "avx", "avx2", "avx512f")
P_DOUBLE = ctypes.POINTER(ctypes.c_double)


def setup_flags() -> list[str]:
    """GCC_FLAGS of setup.py: the flags the extension is built with."""
    for node in ast.parse((ROOT / "setup.py").read_text()).body:
        if isinstance(node, ast.Assign) and getattr(node.targets[0], "id", "") == "GCC_FLAGS":
            return list(ast.literal_eval(node.value))
    raise SystemExit("setup.py defines no GCC_FLAGS")


def build(tmp: Path) -> ctypes.CDLL:
    cc = shutil.which("cc") or shutil.which("gcc")
    if cc is None:
        raise SystemExit("libm_floor needs a C compiler (cc or gcc)")
    out = tmp / "liblibm_floor.so"
    subprocess.run([cc, *setup_flags(), "-shared", "-fPIC", f"-I{ROOT / 'src' / 'c'}",
                    f"-I{ROOT / 'generated'}", "-o",
                    str(out), str(ROOT / "src" / "c" / "vector_libm.c"),
                    str(ROOT / "benchmarks" / "libm_floor.c"), "-lm"], check=True)
    lib = ctypes.CDLL(str(out))
    lib.shoulder_bench_atan2_ns.restype = ctypes.c_double
    lib.shoulder_bench_atan2_ns.argtypes = [ctypes.c_char_p, ctypes.c_size_t, P_DOUBLE,
                                            P_DOUBLE, P_DOUBLE, ctypes.c_int, ctypes.c_int]
    lib.shoulder_atan2_n_isa.argtypes = [ctypes.c_char_p, ctypes.c_size_t, P_DOUBLE, P_DOUBLE,
                                         P_DOUBLE, ctypes.c_size_t]
    lib.shoulder_vector_libm_isa.restype = ctypes.c_char_p
    lib.shoulder_bench_fk_fast_ns.restype = ctypes.c_double
    lib.shoulder_bench_fk_fast_ns.argtypes = [P_DOUBLE, ctypes.c_size_t, P_DOUBLE, ctypes.c_int,
                                              ctypes.c_int]
    lib.shoulder_bench_sincos_ns.restype = ctypes.c_double
    lib.shoulder_bench_sincos_ns.argtypes = [ctypes.c_size_t, P_DOUBLE, P_DOUBLE, P_DOUBLE,
                                             ctypes.c_int, ctypes.c_int]
    return lib


def atan2_ns(lib: ctypes.CDLL, isa: str | None, n: int, calls: int, repeats: int) -> list:
    """ns per atan2 of each of ``repeats`` timings (``calls`` calls on one block of ``n``
    seeded inputs) through clone ``isa`` ("scalar", "sse2", ..., None: the dispatched
    shoulder_atan2_n); [] if the clone cannot run here.  For benchmarks/run.py."""
    y, x = inputs(n)
    out = np.empty(n)
    ns = [lib.shoulder_bench_atan2_ns(isa.encode() if isa else None, n, ptr(y), ptr(x),
                                      ptr(out), calls, 1) for _ in range(repeats)]
    return [] if min(ns) < 0 else ns


def sincos_ns(lib: ctypes.CDLL, n: int, calls: int, repeats: int) -> list:
    """ns per angle of a sin and a cos (one sincos) of each of ``repeats`` timings (``calls``
    passes over ``n`` seeded angles within +-pi/3)."""
    t = np.random.default_rng(20261215).uniform(-math.pi / 3, math.pi / 3, n)
    s, c = np.empty(n), np.empty(n)
    return [lib.shoulder_bench_sincos_ns(n, ptr(t), ptr(s), ptr(c), calls, 1)
            for _ in range(repeats)]


def fk_fast_ns(lib: ctypes.CDLL, k: tuple, rho: np.ndarray, calls: int, repeats: int) -> list:
    """ns per sample of each of ``repeats`` timings of the C batch loop's arithmetic pass
    alone (the generated kernel fk_fast, the dispatched clone) on one block of ``rho``
    (<= 200 samples, in cache), ``calls`` passes each; k: fk_fast_constants.  For
    benchmarks/run.py."""
    kk = np.ascontiguousarray(k, dtype=np.float64)
    r = np.ascontiguousarray(rho, dtype=np.float64)
    return [lib.shoulder_bench_fk_fast_ns(ptr(kk), r.shape[0], ptr(r), calls, 1)
            for _ in range(repeats)]


def inputs(n: int, seed: int = 20261214) -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    t = rng.uniform(-math.pi / 3, math.pi / 3, n)
    r = rng.uniform(1e-3, 10.0, n)
    return r * np.sin(t), r * np.cos(t)


def ptr(a: np.ndarray):
    return a.ctypes.data_as(P_DOUBLE)


def ulp(a: np.ndarray, b: np.ndarray) -> int:
    def ordered(v):
        i = np.ascontiguousarray(v, np.float64).view(np.int64)
        return np.where(i < 0, np.int64(-(2 ** 63)) - i, i)

    return int(np.abs(ordered(a) - ordered(b)).max())


def cpu_name() -> str:
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="fewer repeats and samples")
    args = ap.parse_args(argv)
    repeats, n_acc, n_exact = (3, 20_000, 300) if args.quick else (15, 200_000, 3000)
    try:
        from shoulder_sym import _ckin
    except ImportError:
        _ckin = None

    with tempfile.TemporaryDirectory() as tmp:
        lib = build(Path(tmp))
        print(f"libm floor: {cpu_name()}, "
              f"glibc {'.'.join(platform.libc_ver()[1:])}, numpy {np.__version__}, "
              f"dispatched clone {lib.shoulder_vector_libm_isa().decode()}")
        rows: dict[str, dict[int, float]] = {}
        for n in SIZES:
            y, x = inputs(n)
            out = np.empty(n)
            calls = max(1, 2_000_000 // (n * (20 if args.quick else 4)))
            for isa in (*ISAS, None):
                ns = lib.shoulder_bench_atan2_ns(isa.encode() if isa else None, n, ptr(y),
                                                 ptr(x), ptr(out), calls, repeats)
                if ns >= 0:
                    rows.setdefault(isa or "shoulder_atan2_n", {})[n] = ns
            if _ckin is not None:
                t = timeit.Timer(lambda y=y, x=x, out=out: _ckin.atan2_n(y, x, out)).repeat(
                    repeats, calls)
                rows.setdefault("_ckin.atan2_n (Python call)", {})[n] = min(t) / calls / n * 1e9
            t = timeit.Timer(lambda y=y, x=x, out=out: np.arctan2(y, x, out=out)).repeat(
                repeats, calls)
            rows.setdefault("numpy.arctan2(out=)", {})[n] = min(t) / calls / n * 1e9
            rows.setdefault("sincos (sin + cos), per angle", {})[n] = min(
                sincos_ns(lib, n, calls, repeats))

        y, x = inputs(n_acc, seed=1)
        ref = np.array([math.atan2(a, b) for a, b in zip(y, x, strict=True)])
        npy = np.arctan2(y, x)
        with mpmath.workprec(200):
            exact = np.array([float(mpmath.atan2(mpmath.mpf(a), mpmath.mpf(b)))
                              for a, b in zip(y[:n_exact], x[:n_exact], strict=True)])
        errors: dict[str, tuple[int, int, int]] = {}
        for name in rows:
            if name.startswith(("_ckin", "numpy", "sin")):
                continue
            got = np.empty(n_acc)
            if name == "shoulder_atan2_n":
                lib.shoulder_atan2_n(ctypes.c_size_t(n_acc), ptr(y), ptr(x), ptr(got),
                                     ctypes.c_size_t(1))
            else:
                lib.shoulder_atan2_n_isa(name.encode(), n_acc, ptr(y), ptr(x), ptr(got), 1)
            errors[name] = (ulp(got, ref), ulp(got, npy), ulp(got[:n_exact], exact))
        errors["numpy.arctan2(out=)"] = (ulp(npy, ref), 0, ulp(npy[:n_exact], exact))
        errors["math.atan2"] = (0, ulp(ref, npy), ulp(ref[:n_exact], exact))

    head = "".join(f"{f'n={n}':>9}" for n in SIZES)
    print(f"\n{'ns per atan2 (best of ' + str(repeats) + ')':<30}{head}   max ulp vs: math"
          f" numpy correctly-rounded ({n_acc} / {n_exact} samples)")
    for name, per in rows.items():
        err = errors.get(name)
        cells = "".join(f"{per[n]:9.2f}" for n in SIZES)
        name = "scalar (glibc atan2 loop)" if name == "scalar" else name
        tail = f"   {err[0]:>9} {err[1]:>5} {err[2]:>5}" if err else ""
        print(f"{name:<30}{cells}{tail}")
    e = errors["math.atan2"]
    print(f"{'math.atan2 (reference)':<30}{'':{9 * len(SIZES)}}   {e[0]:>9} {e[1]:>5} {e[2]:>5}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
