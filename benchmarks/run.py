"""Every FK path of shoulder-sym side by side: one machine, one set of seeded inputs.

``make bench`` (= ``python benchmarks/run.py``) writes benchmarks/RESULTS.md and
benchmarks/results.json (``--out DIR`` writes them elsewhere); ``--quick`` is a smoke test
(tiny batches, one repeat: its figures mean nothing; written to a temporary directory
unless ``--out`` is given).  See benchmarks/README.md.

Timings are the median, min and max over the repeats after one warm-up call, per sample
for batches, per solve for the iterative solvers and per call for single-sample calls.
Errors are against the true poses the leg lengths were made from.  Peak memory is the
tracemalloc peak of one extra call (numpy registers its buffers with tracemalloc).  Speed is
never asserted: the targets print as PASS / MISS lines and the exit status stays 0.
"""

from __future__ import annotations

import argparse
import ctypes
import gc
import json
import math
import os
import platform
import shutil
import subprocess
import sys
import tempfile
import time
import tracemalloc
from concurrent.futures import ThreadPoolExecutor
from datetime import datetime, timezone
from pathlib import Path
from types import SimpleNamespace

import libm_floor
import numpy as np
import scipy
from baselines import THREE_LEGS, fsolve_three_legs

from shoulder_sym import Shoulder
from shoulder_sym.kinematics import fast
from shoulder_sym.kinematics.shoulder import DEFAULT_FACTOR, DEFAULT_SIGMA
from shoulder_sym.study import trajectory

try:
    from shoulder_sym.kinematics import cbackend
except ImportError:  # before the C backend landed
    cbackend = None

HERE = Path(__file__).resolve().parent
SEED = 20240611
THREADS = 2
#: fsolve tracks the default trajectory (sampled every 10 ms) every TRAJ_STEP-th sample.
TRAJ_STEP = 3

#: Leg noise (m) of the noisy input set: the acceptance test's sigma.
NOISE = 1e-5
#: Samples per block of the C batch loop (FAST_BLOCK of src/c/fk_fast.c): the floors' block.
FLOOR_BLOCK = 200

#: The speed targets (seconds per unit, or a speed-up factor).
NUMPY_BATCH_MAX = 100e-9
C_PORTABLE_MAX = 60e-9  # the portable scalar build (-DSHOULDER_NO_VECTOR_LIBM), via ctypes
C_VECTOR_MAX = 20e-9  # the extension: vector libm and target_clones, chosen at run time
C_OVER_NUMPY_MIN = 4.0
SCALAR_C_MAX = 3e-6
SCALAR_NUMPY_MAX = 10e-6
SPEEDUP_MIN = 3e4  # C batch per sample vs scipy least_squares per solve
MONITOR_MAX = 3.0  # streaming Monitor.update over a single Shoulder.fk call, same samples
REFINE_MAX = 3.0  # refine=True over the plain closed form, numpy, same n
#: The general model's targets: its cost over the symmetric path's, same run and size.
GENERAL_ATTACH = 1e-3  # m, the built robot's attachment and offset errors
GENERAL_C_MAX = 2.0
GENERAL_NUMPY_MAX = 3.0
GENERAL_SINGLE_MAX = 1.5
GENERAL_BYTES_MAX = 1.5
THREADS_MIN = 1.8  # two threads over one on the same halves


# -- measuring ----------------------------------------------------------------------------
def _timed(fn, repeats: int):
    """(output of the warm-up call, list of wall times in s of ``repeats`` further calls)."""
    out = fn()
    times = []
    gc_was = gc.isenabled()
    gc.disable()
    try:
        for _ in range(repeats):
            t0 = time.perf_counter()
            fn()
            times.append(time.perf_counter() - t0)
    finally:
        if gc_was:
            gc.enable()
    return out, times


def _peak_bytes(fn) -> int:
    gc.collect()
    tracemalloc.start()
    try:
        fn()
        return int(tracemalloc.get_traced_memory()[1])
    finally:
        tracemalloc.stop()


def _fk_error(theta, status, truth):
    """(max |theta - truth| over OK samples in rad, number of OK samples)."""
    ok = np.asarray(status) == 0
    err = np.abs(np.asarray(theta)[ok] - truth[ok])
    return float(np.max(err, initial=0.0)), int(ok.sum())


class Bench:
    """Collects rows: each a path at one size, with times, error and memory."""

    def __init__(self, quick: bool):
        self.quick = quick
        self.rows: list[dict] = []
        self.builds: dict = {}  # the ctypes builds and their agreement with the extension
        self.split: list[dict] = []  # per-sample cost split of the C FK batch
        self.isa = "-"  # the extension's atan2 clone

    def add(self, key, group, path, backend, n, per, fn, check=None, repeats=5, memory=False,
            units=None):
        """Time ``fn`` (one call handles ``units`` = n units of ``per``), then check it.

        ``check(output)`` returns (error, error description, number of OK units) or None.
        """
        row = {"key": key, "group": group, "path": path, "backend": backend, "n": n,
               "per": per, "repeats": 1 if self.quick else repeats}
        print(f"  {path} [{backend}] n={n} ...", end="", flush=True, file=sys.stderr)
        try:
            out, times = _timed(fn, row["repeats"])
        except _Unavailable as exc:
            row.update(available=False, note=str(exc))
            print(f" {exc}", file=sys.stderr)
            self.rows.append(row)
            return row
        units = units or n
        per_unit = np.asarray(times) / units
        row.update(available=True, median_s=float(np.median(per_unit)),
                   min_s=float(per_unit.min()), max_s=float(per_unit.max()))
        if check is not None:
            err, what, n_ok = check(out)
            row.update(error=err, error_what=what, ok=n_ok)
        if memory:
            peak = _peak_bytes(fn)
            row.update(peak_bytes=peak, bytes_per_unit=peak / units)
        print(f" {_fmt_time(row['median_s'])}/{per}", file=sys.stderr)
        self.rows.append(row)
        return row

    def add_per_call(self, key, group, path, backend, calls, check=None, repeats=3):
        """Time each call of ``calls`` (zero-argument callables) on its own, ``repeats``
        times after a warm-up pass: median (and min, max) over every single call, so a
        typical call is not averaged with the rare ones that take a slower path.  Each time
        includes one ``time.perf_counter`` call and the lambda (~0.1 us)."""
        row = {"key": key, "group": group, "path": path, "backend": backend,
               "n": len(calls), "per": "call", "repeats": 1 if self.quick else repeats}
        print(f"  {path} [{backend}] n={len(calls)} ...", end="", flush=True, file=sys.stderr)
        try:
            out = [f() for f in calls]
        except _Unavailable as exc:
            row.update(available=False, note=str(exc))
            print(f" {exc}", file=sys.stderr)
            self.rows.append(row)
            return row
        clock, times = time.perf_counter, []
        gc_was = gc.isenabled()
        gc.disable()
        try:
            for _ in range(row["repeats"]):
                for f in calls:
                    t0 = clock()
                    f()
                    times.append(clock() - t0)
        finally:
            if gc_was:
                gc.enable()
        times = np.asarray(times)
        row.update(available=True, median_s=float(np.median(times)), min_s=float(times.min()),
                   max_s=float(times.max()))
        if check is not None:
            err, what, n_ok = check(out)
            row.update(error=err, error_what=what, ok=n_ok)
        print(f" {_fmt_time(row['median_s'])}/call (median of single calls)", file=sys.stderr)
        self.rows.append(row)
        return row

    def add_measured(self, key, group, path, backend, n, per, per_unit, note=None):
        """A row timed outside Python (``per_unit``: one time per repeat, s per ``per``), or
        unavailable with ``note`` when ``per_unit`` is empty.  Floors: not part of the
        tables' "fastest" (the ratio column), shown beside the rows they bound."""
        row = {"key": key, "group": group, "path": path, "backend": backend, "n": n,
               "per": per, "repeats": len(per_unit), "floor": True}
        if not per_unit:
            row.update(available=False, note=note or "not measured")
        else:
            v = np.asarray(per_unit)
            row.update(available=True, median_s=float(np.median(v)), min_s=float(v.min()),
                       max_s=float(v.max()))
        print(f"  {path} [{backend}]: "
              f"{_fmt_time(row['median_s']) if per_unit else row['note']}", file=sys.stderr)
        self.rows.append(row)
        return row

    def add_interleaved(self, specs, n, per, check=None, repeats=5):
        """Time the callables of ``specs`` ((key, group, path, backend, fn) each) in turn,
        repeat after repeat (A B, B A, A B, ...: a machine whose speed drifts during the run
        slows both alike), after one warm-up call each; one row per spec as :meth:`add`
        makes, and in each row after the first ``paired_ratio``: the median over the
        repeats of the first spec's time over this spec's in the same repeat."""
        reps = 1 if self.quick else repeats
        print(f"  {specs[0][2]} and {len(specs) - 1} more, interleaved, n={n} ...", end="",
              flush=True, file=sys.stderr)
        outs = [spec[4]() for spec in specs]
        times = [[] for _ in specs]
        gc_was = gc.isenabled()
        gc.disable()
        try:
            for r in range(reps):
                order = range(len(specs)) if r % 2 == 0 else reversed(range(len(specs)))
                for k in order:
                    t0 = time.perf_counter()
                    specs[k][4]()
                    times[k].append(time.perf_counter() - t0)
        finally:
            if gc_was:
                gc.enable()
        rows = []
        for k, (key, group, path, backend, _) in enumerate(specs):
            per_unit = np.asarray(times[k]) / n
            row = {"key": key, "group": group, "path": path, "backend": backend, "n": n,
                   "per": per, "repeats": reps, "available": True,
                   "median_s": float(np.median(per_unit)), "min_s": float(per_unit.min()),
                   "max_s": float(per_unit.max())}
            if k > 0:
                row["paired_ratio"] = float(np.median(np.asarray(times[0]) /
                                                      np.asarray(times[k])))
            if check is not None:
                err, what, n_ok = check(outs[k])
                row.update(error=err, error_what=what, ok=n_ok)
            self.rows.append(row)
            rows.append(row)
        print(" " + " / ".join(_fmt_time(r["median_s"]) for r in rows) + f" per {per}",
              file=sys.stderr)
        return rows

    def get(self, key):
        for r in self.rows:
            if r["key"] == key and r.get("available"):
                return r
        return None


class _Unavailable(RuntimeError):
    pass


def _c_ready() -> bool:
    return cbackend is not None and cbackend.available()


def _need_c():
    if not _c_ready():
        raise _Unavailable("C backend not available")


# -- the same C sources built here (ctypes) -----------------------------------------------
ROOT = HERE.parent
C_SOURCES = ("src/c/shoulder_kinematics.c", "src/c/fk_fast.c", "src/c/vector_libm.c",
             "generated/shoulder_gen.c")
P_DOUBLE = ctypes.POINTER(ctypes.c_double)
P_INT = ctypes.POINTER(ctypes.c_int)


def compiler() -> str | None:
    return shutil.which("cc") or shutil.which("gcc")


def build_fk_library(tmp: Path, portable: bool) -> ctypes.CDLL:
    """C_SOURCES as one shared library with the extension's flags (setup.py GCC_FLAGS) and
    -fPIC; ``portable``: plus -DSHOULDER_NO_VECTOR_LIBM, which also empties
    SHOULDER_TARGET_CLONES (src/c/vector_libm.h): baseline x86-64 (SSE2) arithmetic and the
    scalar libm atan2, the portable scalar fallback."""
    name = "portable" if portable else "vector"
    out = tmp / f"libshoulder_{name}.so"
    flags = [*libm_floor.setup_flags(), "-fPIC", "-shared",
             *(["-DSHOULDER_NO_VECTOR_LIBM"] if portable else [])]
    subprocess.run([compiler(), *flags, f"-I{ROOT / 'src' / 'c'}", f"-I{ROOT / 'generated'}",
                    "-o", str(out), *(str(ROOT / s) for s in C_SOURCES), "-lm"], check=True)
    lib = ctypes.CDLL(str(out))
    lib.shoulder_fk_batch_full.restype = ctypes.c_size_t
    lib.shoulder_fk_batch_full.argtypes = [P_DOUBLE, ctypes.c_size_t, P_DOUBLE,
                                           ctypes.c_double, ctypes.c_double, ctypes.c_double,
                                           P_DOUBLE, P_INT]
    lib.shoulder_vector_libm_isa.restype = ctypes.c_char_p
    lib.flags = " ".join(flags)
    return lib


def fk_ctypes(lib: ctypes.CDLL, c: tuple, rho: np.ndarray, half_range: float):
    """shoulder_fk_batch_full of ``lib`` on rho (n, 4) C-contiguous, default checks; outputs
    allocated per call as cbackend.fk does.  theta, raw_theta (n, 3), status (n)."""
    n = rho.shape[0]
    out = np.empty((n, 12))
    status = np.empty(n, dtype=np.intc)
    lib.shoulder_fk_batch_full((ctypes.c_double * 7)(*c), n, rho.ctypes.data_as(P_DOUBLE),
                               DEFAULT_SIGMA, DEFAULT_FACTOR, half_range,
                               out.ctypes.data_as(P_DOUBLE), status.ctypes.data_as(P_INT))
    return SimpleNamespace(theta=out[:, 0:3], raw_theta=out[:, 3:6], status=status)


def compare_builds(a, b) -> dict:
    """Statuses of two FK results equal?  Max ulp between their angles where both are OK and
    neither polished (theta = raw_theta: the closed form's own angles, which differ by
    the builds' atan2 only); max rad where both are OK (a polished pose converges from
    starts a few ulp apart to the same pose within ~1e-15 rad, which is many ulp of an
    angle near 0)."""
    sa, sb = np.asarray(a.status), np.asarray(b.status)
    both = (sa == 0) & (sb == 0)
    plain = both & np.all(np.asarray(a.theta) == np.asarray(a.raw_theta), axis=-1) \
        & np.all(np.asarray(b.theta) == np.asarray(b.raw_theta), axis=-1)
    diff = int(np.count_nonzero(sa != sb))
    ta, tb = np.asarray(a.theta), np.asarray(b.theta)
    return {"statuses_equal": diff == 0, "status_differences": diff, "n": int(sa.size),
            "max_ulp": libm_floor.ulp(ta[plain], tb[plain]) if plain.any() else 0,
            "max_abs_rad": float(np.max(np.abs(ta[both] - tb[both]), initial=0.0))}


# -- the paths ----------------------------------------------------------------------------
def run_all(quick: bool, tmp: Path) -> Bench:
    """Every row, in one process; ``tmp`` holds the libraries built here."""
    b = Bench(quick)
    s = Shoulder.paper()
    c = s.coefficient_tuple
    rng = np.random.default_rng(SEED)
    sizes = [100, 1000] if quick else [1_000, 10_000, 100_000, 1_000_000]
    n_max = sizes[-1]
    theta_all = rng.uniform(-math.pi / 6, math.pi / 6, (n_max, 3))
    rho_all = s.ik(theta_all)
    n_solve = 5 if quick else 300
    n_mid = 1000 if quick else 100_000
    n_refine = 100 if quick else 10_000
    n_scalar = 50 if quick else 2000

    print("closed form, batches", file=sys.stderr)
    for backend in ("numpy", "c"):
        for n in sizes:
            rho, truth = rho_all[:n], theta_all[:n]

            def fn(rho=rho, backend=backend):
                if backend == "c":
                    _need_c()
                    return s.fk(rho, backend="c")
                return s.fk(rho)

            def check(res, truth=truth):
                err, ok = _fk_error(res.theta, res.status, truth)
                return err, "rad vs true pose", ok

            b.add(f"fk_closed_{backend}_{n}", "FK", "closed form, batch", backend, n, "sample",
                  fn, check, repeats=9, memory=True)
    general_rows(b, sizes, n_scalar, s)
    rho_noisy = rho_all + np.random.default_rng(SEED + 5).normal(0.0, NOISE, rho_all.shape)
    libs = builds_and_floors(b, s, rho_all, rho_noisy, theta_all, tmp)
    noisy_and_split(b, s, rho_all, rho_noisy, theta_all, libs["portable"])
    print("threads", file=sys.stderr)
    # the same halves through a pool of THREADS threads and of one (the C batch loop runs
    # with the GIL released; numpy's ~300 short ufunc calls per chunk hand it back and forth)
    parts = np.array_split(rho_all, THREADS)

    def threads_check(res):
        theta = np.concatenate([r.theta for r in res])
        status = np.concatenate([r.status for r in res])
        err, ok = _fk_error(theta, status, theta_all)
        return err, "rad vs true pose", ok

    for backend in ("numpy", "c"):
        if backend == "c" and not _c_ready():
            for workers in (1, THREADS):
                b.rows.append({"key": f"fk_closed_c_{workers}threads_{n_max}", "group": "FK",
                               "path": f"closed form, batch, {workers} thread(s)",
                               "backend": "c", "n": n_max, "per": "sample",
                               "available": False, "note": "C backend not available"})
            continue
        # one pool per size, both timed in turn (interleaved: the ratio of each pair)
        with ThreadPoolExecutor(1) as one, ThreadPoolExecutor(THREADS) as many:
            specs = []
            for workers, pool in ((1, one), (THREADS, many)):
                def fn(backend=backend, pool=pool):
                    if backend == "c":
                        return list(pool.map(lambda p: s.fk(p, backend="c"), parts))
                    return list(pool.map(s.fk, parts))

                label = "1 thread" if workers == 1 else f"{workers} threads"
                specs.append((f"fk_closed_{backend}_{workers}threads_{n_max}", "FK",
                              f"closed form, batch, {label} over {THREADS} halves", backend,
                              fn))
            b.add_interleaved(specs, n_max, "sample", threads_check, repeats=9)

    print("single-sample calls", file=sys.stderr)
    rows1 = [np.array(r) for r in rho_all[:n_scalar]]
    truth1 = theta_all[:n_scalar]

    def scalar_check(res):
        theta = np.array([r.theta for r in res])
        status = np.array([int(r.status) for r in res])
        err, ok = _fk_error(theta, status, truth1)
        return err, "rad vs true pose", ok

    b.add("fk_scalar_numpy", "FK", "single-sample Shoulder.fk call", "numpy", n_scalar,
          "call", lambda: [s.fk(r) for r in rows1], scalar_check)

    def scalar_c():
        _need_c()
        return [s.fk(r, backend="c") for r in rows1]

    b.add("fk_scalar_c", "FK", "single-sample Shoulder.fk call", "c", n_scalar, "call",
          scalar_c, scalar_check)
    b.add_per_call("fk_scalar_numpy_each", "FK",
                   "single-sample Shoulder.fk call, median of single calls", "numpy",
                   [lambda r=r: s.fk(r) for r in rows1], scalar_check)

    def no_c():
        raise _Unavailable("C backend not available")

    # availability checked once here, not inside the timed calls
    b.add_per_call("fk_scalar_c_each", "FK",
                   "single-sample Shoulder.fk call, median of single calls", "c",
                   [lambda r=r: s.fk(r, backend="c") for r in rows1] if _c_ready()
                   else [no_c], scalar_check)
    lists1 = [tuple(float(v) for v in r) for r in rho_all[:n_scalar]]

    def scalar_raw():
        _need_c()
        f, sig, fac, hr = cbackend.fk_scalar, DEFAULT_SIGMA, DEFAULT_FACTOR, s.half_range
        return [f(c, r, sig, fac, hr) for r in lists1]

    def raw_check(res):
        theta = np.array([r[:3] for r in res])
        status = np.array([r[12] for r in res])
        err, ok = _fk_error(theta, status, truth1)
        return err, "rad vs true pose", ok

    b.add("fk_scalar_c_raw", "FK", "single-sample cbackend.fk_scalar call", "c", n_scalar,
          "call", scalar_raw, raw_check)

    monitor_rows(b, s, n_scalar)

    print("refined and iterative solvers", file=sys.stderr)
    rho, truth = rho_all[:n_refine], theta_all[:n_refine]
    b.add("fk_closed_refine_numpy", "FK", "closed form + Gauss-Newton refine, batch", "numpy",
          n_refine, "sample", lambda: s.fk(rho, refine=True),
          lambda res, truth=truth: _fk_check_pair(res, truth), repeats=5, memory=True)
    rho, truth = rho_all[:n_solve], theta_all[:n_solve]
    traj = trajectory.default_trajectory().theta[::TRAJ_STEP][:n_solve]
    rho_traj = s.ik(traj)
    b.add("fk_quasi_closed", "FK", "paper's quasi-closed (SLSQP on eq 16), from home", "scipy",
          n_solve, "solve", lambda: s.fk(rho, method="quasi-closed"),
          lambda res, truth=truth: _fk_check_pair(res, truth), repeats=3)
    b.add("fk_quasi_closed_track", "FK",
          "paper's quasi-closed, warm start along the default trajectory", "scipy",
          len(traj), "solve", lambda: s.fk(rho_traj, method="quasi-closed", track=True),
          lambda res: _fk_check_pair(res, traj), repeats=3)
    b.add("fk_least_squares", "FK", "scipy least_squares on the 4 legs, from home", "scipy",
          n_solve, "solve", lambda: s.fk(rho, method="least-squares"),
          lambda res, truth=truth: _fk_check_pair(res, truth), repeats=3)
    legs = "".join(str(k + 1) for k in THREE_LEGS)

    def fsolve_check(out):
        theta, ok = out
        err = np.abs(theta[ok] - traj[ok])
        return float(np.max(err, initial=0.0)), "rad vs true pose", int(ok.sum())

    b.add("fk_fsolve_three_legs", "IK",
          f"scipy fsolve on legs {legs}, warm start along the default trajectory", "scipy",
          len(traj), "solve", lambda: fsolve_three_legs(c, rho_traj, traj[0] * 0.0),
          fsolve_check, repeats=3)

    print("three legs (degraded mode)", file=sys.stderr)
    n3 = n_refine
    rho, truth = rho_all[:n3], theta_all[:n3]
    # warm starts 0.01 rad off the truth (the tracking use; from home most poses are
    # rightly WRONG_BRANCH: Newton may jump to another of the up to four solutions)
    start = truth + np.random.default_rng(SEED + 3).uniform(-0.01, 0.01, truth.shape)
    b.add("fk_three_legs_numpy", "IK",
          f"three legs {legs} (Newton from 0.01 rad off), batch", "numpy", n3, "sample",
          lambda: s.fk(rho, legs=THREE_LEGS, theta0=start),
          lambda res, truth=truth: _fk_check_pair(res, truth), repeats=5, memory=True)
    excluded = ({0, 1, 2, 3} - set(THREE_LEGS)).pop()

    def three_c():
        _need_c()
        return cbackend.fk_three(c, rho, excluded, start, DEFAULT_SIGMA, DEFAULT_FACTOR,
                                 s.half_range)

    b.add("fk_three_legs_c", "IK",
          f"three legs {legs} (Newton from 0.01 rad off), cbackend.fk_three", "c", n3,
          "sample", three_c, lambda res, truth=truth: _fk_check_pair(res, truth), repeats=5,
          memory=True)

    print("IK and Jacobians", file=sys.stderr)
    th, rho = theta_all[:n_mid], rho_all[:n_mid]
    ref = {"ik": s.ik(th), "jacobian": s.jacobian(th)}
    J_ik = ref["jacobian"]
    for backend in ("numpy", "c"):
        for name, label in (("ik", "IK (eq 8), batch"), ("jacobian", "IK Jacobian, batch")):
            def fn(name=name, backend=backend):
                if backend == "c":
                    _need_c()
                    return getattr(s, name)(th, backend="c")
                return getattr(s, name)(th)

            def check(out, name=name, backend=backend):
                if backend == "numpy":
                    return 0.0, "reference", n_mid
                return float(np.max(np.abs(out - ref[name]))), "vs numpy", n_mid

            b.add(f"{name}_{backend}", "IK", label, backend, n_mid, "sample", fn, check,
                  repeats=7, memory=True)

        def fkj(backend=backend):
            if backend == "c":
                _need_c()
                return s.fk_jacobian(rho, backend="c")
            return s.fk_jacobian(rho)

        def fkj_check(out):
            eye = np.abs(out @ J_ik - np.eye(3))
            return float(np.nanmax(eye)), "in J_fk J_ik - I", int(np.sum(np.isfinite(
                out).all(axis=(-1, -2))))

        b.add(f"fk_jacobian_{backend}", "IK", "FK Jacobian (closed form), batch", backend,
              n_mid, "sample", fkj, fkj_check, repeats=7, memory=True)
    kinetics_rows(b, s, theta_all[:n_mid], rho_all[:n_mid])
    return b


def kinetics_only(quick: bool) -> int:
    """``--kinetics``: the kinetics rows alone on 10^5 random poses (10^3 with --quick)."""
    b = Bench(quick)
    s = Shoulder.paper()
    n = 1000 if quick else 100_000
    theta = np.random.default_rng(SEED).uniform(-math.pi / 6, math.pi / 6, (n, 3))
    kinetics_rows(b, s, theta, s.ik(theta))
    for r in b.rows:
        if r.get("available"):
            extra = f", FK over it x{r['paired_ratio']:.2f}" if "paired_ratio" in r else ""
            print(f"{r['key']}: median {_fmt_time(r['median_s'])}/sample [{_fmt_time(r['min_s'])}"
                  f" - {_fmt_time(r['max_s'])}] over {r['repeats']} repeats, n={r['n']:,}"
                  f"{extra}; error {r.get('error', float('nan')):.1e} {r.get('error_what', '')}")
        else:
            print(f"{r['key']}: {r['note']}")
    dyn = b.get("dynamics_forces_c")
    if dyn is not None:
        v = 1.0 / dyn["paired_ratio"]
        print(f"{'PASS' if v <= DYNAMICS_OVER_FK_MAX else 'MISS'}: C inverse dynamics + leg "
              f"forces <= {DYNAMICS_OVER_FK_MAX:g}x one C FK sample (x{v:.2f}, median of the "
              "paired ratios)")
    return 0


#: Kinetics target: inverse dynamics plus leg forces in C per sample over one C FK sample.
DYNAMICS_OVER_FK_MAX = 3.0


def kinetics_rows(b: Bench, s: Shoulder, theta, rho) -> None:
    """Inverse dynamics plus leg forces (preload 100 N) on random states at the poses
    ``theta``: C (generated inverse_dynamics_forces, src/c/dynamics.c) timed in turn with
    the C FK batch on the same poses' legs (the paired ratio is the target's), and numpy
    (generated inverse_dynamics, then Shoulder.leg_forces)."""
    from shoulder_sym import RigidLoad
    from shoulder_sym.dynamics import equations

    print("kinetics", file=sys.stderr)
    n = len(theta)
    rng = np.random.default_rng(SEED + 11)
    td, tdd = rng.uniform(-2, 2, (n, 3)), rng.uniform(-10, 10, (n, 3))
    load = RigidLoad.box(20.0, [0.2, 0.2, 0.3], [0.0, 0.0, 0.1])
    g = np.array(equations.GRAVITY)
    ref = s.leg_forces(theta, equations.inverse_dynamics(theta, td, tdd, load, g),
                       preload=100.0).forces

    def numpy_fn():
        return s.leg_forces(theta, equations.inverse_dynamics(theta, td, tdd, load, g),
                            preload=100.0).forces

    b.add("dynamics_forces_numpy", "KIN", "inverse dynamics + leg forces, batch", "numpy", n,
          "sample", numpy_fn, lambda out: (0.0, "reference", n), repeats=5)
    if not _c_ready():
        b.rows.append({"key": "dynamics_forces_c", "group": "KIN",
                       "path": "inverse dynamics + leg forces, batch", "backend": "c", "n": n,
                       "per": "sample", "available": False, "note": "C backend not available"})
        return
    c, params = s.coefficient_tuple, load.parameters

    def c_fn():
        return cbackend.inverse_dynamics_forces(c, theta, td, tdd, params, g, 100.0)[1]

    def check(out):
        if isinstance(out, np.ndarray):
            return float(np.max(np.abs(out - ref)) / np.max(np.abs(ref))), "rel. vs numpy", n
        return _fk_check_pair(out, theta)

    b.add_interleaved([("dynamics_fk_c", "KIN", "closed-form FK, batch (same run)", "c",
                        lambda: s.fk(rho, backend="c")),
                       ("dynamics_forces_c", "KIN", "inverse dynamics + leg forces, batch",
                        "c", c_fn)], n, "sample", check, repeats=9)
def general_robot():
    """The built robot of the general-model rows: LegModel.paper() with attachment errors
    N(0, (1 mm)^2) and offsets N(0, (1 mm)^2), seeded; its shoulder at +-30 deg."""
    from shoulder_sym.model.legmodel import LegModel, perturbed

    model = perturbed(LegModel.paper(), np.random.default_rng(SEED + 11), GENERAL_ATTACH,
                      GENERAL_ATTACH)
    return Shoulder.from_legs(model, half_range=math.pi / 6)


def general_rows(b: Bench, sizes, n_scalar: int, s: Shoulder) -> None:
    """The general model (Shoulder.from_legs of a 1 mm robot), the same sizes and per-call
    rows as the symmetric ones, in the same run; the batch targets' ratios from the
    general and the symmetric (``s``) batch timed in turn on the same poses (a machine
    whose speed drifts between two separate rows would skew their ratio: measured 1.77
    from two separate rows in one run, 2.5-2.9 interleaved)."""
    g = general_robot()
    rng = np.random.default_rng(SEED + 12)
    theta_all = rng.uniform(-math.pi / 6, math.pi / 6, (sizes[-1], 3))
    rho_all = g.ik(theta_all)
    print(f"general model (1 mm robot, {g.steps} steps), batches", file=sys.stderr)
    rho_sym = s.ik(theta_all)
    for backend in ("numpy", "c"):
        def fk_pair(shoulder, rho, backend=backend):
            def fn():
                if backend == "c":
                    _need_c()
                return shoulder.fk(rho, backend=backend)
            return fn

        def pair_check(res):
            err, ok = _fk_error(res.theta, res.status, theta_all)
            return err, "rad vs true pose", ok

        if backend == "c" and not _c_ready():
            continue
        b.add_interleaved(
            [(f"fk_pair_closed_{backend}", "FK", "closed form, batch, timed in turn with the "
              "general model", backend, fk_pair(s, rho_sym)),
             (f"fk_pair_general_{backend}", "FK", "general model (1 mm robot), batch, timed "
              "in turn with the closed form", backend, fk_pair(g, rho_all))],
            sizes[-1], "sample", pair_check, repeats=9)
    for backend in ("numpy", "c"):
        for n in (sizes[-1],):
            rho, truth = rho_all[:n], theta_all[:n]

            def fn(rho=rho, backend=backend):
                if backend == "c":
                    _need_c()
                return g.fk(rho, backend=backend)

            def check(res, truth=truth):
                err, ok = _fk_error(res.theta, res.status, truth)
                return err, "rad vs true pose", ok

            b.add(f"fk_general_{backend}_{n}", "FK", "general model (1 mm robot), batch",
                  backend, n, "sample", fn, check, repeats=9, memory=True)
    # three legs on the general model (src/c/general_three.c against forward.three_legs):
    # theta0 = truth + N(0, 0.02^2) rad, legs with N(0, (10 um)^2) noise
    n3 = min(sizes[-1], 2000)
    truth3 = theta_all[:n3]
    rho3 = rho_all[:n3] + np.random.default_rng(SEED + 13).normal(0.0, 1e-5, (n3, 4))
    start3 = truth3 + np.random.default_rng(SEED + 14).normal(0.0, 0.02, truth3.shape)
    legs = "".join(str(k + 1) for k in THREE_LEGS)
    for backend in ("numpy", "c"):
        def fn3(backend=backend):
            if backend == "c":
                _need_c()
            return g.fk(rho3, legs=THREE_LEGS, theta0=start3, sigma=1e-5, backend=backend)

        def check3(res):
            err, ok = _fk_error(res.theta, res.status, truth3)
            return err, "rad vs true pose (10 um noise)", ok

        b.add(f"fk_three_legs_general_{backend}", "IK",
              f"three legs {legs}, general model (1 mm robot), theta0 ~ N(truth, 0.02^2), "
              "10 um noise, batch", backend, n3, "sample", fn3, check3, repeats=5)
    rows1 = [np.array(r) for r in rho_all[:n_scalar]]
    truth1 = theta_all[:n_scalar]

    def scalar_check(res):
        theta = np.array([r.theta for r in res])
        status = np.array([int(r.status) for r in res])
        err, ok = _fk_error(theta, status, truth1)
        return err, "rad vs true pose", ok

    b.add_per_call("fk_general_scalar_numpy_each", "FK",
                   "general model, single-sample call, median of single calls", "numpy",
                   [lambda r=r: g.fk(r) for r in rows1], scalar_check)
    b.add_per_call("fk_general_scalar_c_each", "FK",
                   "general model, single-sample call, median of single calls", "c",
                   [lambda r=r: g.fk(r, backend="c") for r in rows1] if _c_ready()
                   else [_no_c], scalar_check)


def _no_c():
    raise _Unavailable("C backend not available")


def builds_and_floors(b: Bench, s: Shoulder, rho_all, rho_noisy, theta_all,
                      tmp: Path) -> dict:
    """The portable scalar build (and, unless quick, the vector build) of the same C sources
    via ctypes on the 10^6 inputs, their agreement with the extension, and the libm floors
    (3 atan2 per FK sample, 3 sincos per IK sample) timed in C in this run.  Returns
    {build name: ctypes library, or (None, why not)}."""
    c, n, hr = s.coefficient_tuple, rho_all.shape[0], s.half_range
    b.isa = cbackend.library().VECTOR_LIBM_ISA if _c_ready() else "-"
    cc = compiler()
    print("the same C sources built here (ctypes)", file=sys.stderr)
    libs = {}
    for name in ("portable",) if b.quick else ("portable", "vector"):
        lib, note = None, None
        if cc is None:
            note = "no C compiler (cc or gcc) to build it"
        else:
            try:
                lib = build_fk_library(tmp, portable=name == "portable")
            except (OSError, subprocess.CalledProcessError) as exc:
                note = f"build failed: {exc}"
        libs[name] = lib or (None, note)
        if lib is not None:
            b.builds[name] = {"flags": lib.flags,
                              "atan2": lib.shoulder_vector_libm_isa().decode()}
        label = ("portable scalar build (-DSHOULDER_NO_VECTOR_LIBM: SSE2, scalar atan2)"
                 if name == "portable" else "vector build (target_clones, libmvec)")

        def fn(lib=lib, note=note):
            if lib is None:
                raise _Unavailable(note)
            return fk_ctypes(lib, c, rho_all, hr)

        def check(res):
            err, ok = _fk_error(res.theta, res.status, theta_all)
            return err, "rad vs true pose", ok

        b.add(f"fk_closed_c_{name}_{n}", "FK", f"closed form, batch, {label}, via ctypes",
              "c", n, "sample", fn, check, repeats=9)
    lib = libs["portable"]
    if not isinstance(lib, tuple) and _c_ready():
        for inputs, rho in (("exact", rho_all), ("noisy", rho_noisy)):
            b.builds[f"portable_vs_extension_{inputs}"] = compare_builds(
                fk_ctypes(lib, c, rho, hr), s.fk(rho, backend="c"))

    print("libm floors", file=sys.stderr)
    calls, repeats = (20, 3) if b.quick else (2000, 7)
    floor = None
    if cc is not None:
        try:
            floor = libm_floor.build(tmp)
        except (OSError, subprocess.CalledProcessError):
            floor = None
    note = "no C compiler (cc or gcc) to build benchmarks/libm_floor.c"
    per = f"block of {FLOOR_BLOCK}"
    for key, isa, what in (("floor_atan2_scalar", "scalar", "scalar glibc atan2 loop"),
                           ("floor_atan2_vector", None, "vector libm, dispatched clone "
                            + (floor.shoulder_vector_libm_isa().decode() if floor else "-"))):
        ns = libm_floor.atan2_ns(floor, isa, FLOOR_BLOCK, calls, repeats) if floor else []
        b.add_measured(key, "FK", f"floor: 3 atan2 per sample, {what} ({per})", "c",
                       FLOOR_BLOCK * calls // 3, "sample", [3e-9 * v for v in ns], note)
    # the arithmetic pass alone (in cache), the floor of the fast-pass samples' kernel
    ns = (libm_floor.fk_fast_ns(floor, fast.constants(s.coefficient_tuple),
                                rho_all[:FLOOR_BLOCK], calls, repeats) if floor else [])
    b.add_measured("floor_fk_fast_kernel", "FK", "floor: the C loop's arithmetic pass alone "
                   f"(generated fk_fast, dispatched clone, {per}, in cache)", "c",
                   FLOOR_BLOCK * calls, "sample", [1e-9 * v for v in ns], note)
    m, chunk = 8192, np.random.default_rng(SEED + 7).uniform(-1, 1, (3, 8192))
    k = max(1, n // m)

    def numpy_atan2(y=chunk[0], x=chunk[1], out=chunk[2]):
        for _ in range(k):
            np.arctan2(y, x, out=out)

    b.add("floor_atan2_numpy", "FK", f"floor: 3 numpy.arctan2 per sample (chunks of {m})",
          "numpy", k * m // 3, "sample", numpy_atan2, repeats=repeats, units=k * m / 3)
    b.rows[-1]["floor"] = True
    ns = libm_floor.sincos_ns(floor, FLOOR_BLOCK, calls, repeats) if floor else []
    b.add_measured("floor_sincos", "IK",
                   f"floor: 3 sincos (6 sin/cos) per sample, scalar glibc ({per})", "c",
                   FLOOR_BLOCK * calls // 3, "sample", [3e-9 * v for v in ns], note)
    return libs


def noisy_and_split(b: Bench, s: Shoulder, rho_all, rho_noisy, theta_all, portable) -> None:
    """The 10^6 FK batch rows on legs with NOISE m of Gaussian noise, and the per-sample
    cost split of the C batch (fast-pass samples, the others) on both input sets.
    ``portable``: the portable build's library, or (None, why not)."""
    c, n, hr = s.coefficient_tuple, rho_all.shape[0], s.half_range
    print(f"noisy legs (sigma = {NOISE} m)", file=sys.stderr)

    def check(res):
        err, ok = _fk_error(res.theta, res.status, theta_all)
        return err, "rad vs true pose (noisy legs)", ok

    def c_noisy():
        _need_c()
        return s.fk(rho_noisy, backend="c")

    def portable_noisy():
        if isinstance(portable, tuple):
            raise _Unavailable(portable[1])
        return fk_ctypes(portable, c, rho_noisy, hr)

    noisy = f"noisy legs (sigma {NOISE * 1e6:g} um)"
    b.add(f"fk_closed_numpy_noisy_{n}", "FK", f"closed form, batch, {noisy}", "numpy", n,
          "sample", lambda: s.fk(rho_noisy), check, repeats=9)
    b.add(f"fk_closed_c_noisy_{n}", "FK", f"closed form, batch, {noisy}", "c", n, "sample",
          c_noisy, check, repeats=9)
    b.add(f"fk_closed_c_portable_noisy_{n}", "FK",
          f"closed form, batch, portable scalar build via ctypes, {noisy}", "c", n, "sample",
          portable_noisy, check, repeats=9)

    if not _c_ready():
        return
    print("cost split of the C batch", file=sys.stderr)
    n_fast = 1000 if b.quick else 200_000
    for inputs, rho in (("exact legs", rho_all), (noisy, rho_noisy)):
        ok = fast.screen(c, rho, DEFAULT_SIGMA, DEFAULT_FACTOR, hr).ok
        share = float(ok.mean())
        row = {"inputs": inputs, "n": int(rho.shape[0]), "fast_share": share,
               "others": int((~ok).sum())}
        for part, sub in (("fast", rho[ok][:n_fast]), ("others", rho[~ok])):
            if sub.shape[0] == 0:
                row[f"{part}_s"] = None
                continue
            sub = np.ascontiguousarray(sub)
            _, times = _timed(lambda sub=sub: s.fk(sub, backend="c"), 1 if b.quick else 5)
            row[f"{part}_s"] = float(np.median(times)) / sub.shape[0]
            row[f"{part}_n"] = int(sub.shape[0])
        f_s, o_s = row["fast_s"] or 0.0, row["others_s"] or 0.0
        row["others_add_s"] = (1 - share) * o_s
        row["estimate_s"] = share * f_s + (1 - share) * o_s
        b.split.append(row)


def monitor_rows(b: Bench, s: Shoulder, n: int) -> None:
    """The streaming fault monitor (shoulder_sym.faults.monitor.Monitor.update) against a
    single Shoulder.fk call on the same samples of a 1 kHz via-point trajectory (sigma
    10 um): each sample timed once for each, in turn (fk, update, fk, ...: a machine whose
    speed drifts slows both alike), after a warm-up pass; medians of single calls.  Rows:
    healthy readings, and a 1 mm bias on leg 2 (the monitor re-solving its leg hypotheses:
    undecided, then the named leg)."""
    from shoulder_sym.faults.evaluation import path
    from shoulder_sym.faults.monitor import Monitor

    print("fault monitor (streaming)", file=sys.stderr)
    rng = np.random.default_rng(SEED + 7)
    T = max(n, 200)
    theta = path("via", T, rng)
    healthy = s.ik(theta) + rng.normal(0.0, NOISE, (T, 4))
    faulty = healthy.copy()
    faulty[T // 10:, 1] += 1e-3
    reps = 1 if b.quick else 3
    clock = time.perf_counter
    for label, rho in (("healthy legs", healthy), ("1 mm bias on leg 2 from sample "
                                                   f"{T // 10}", faulty)):
        rows = [np.array(r) for r in rho]
        key = "healthy" if rho is healthy else "bias"
        fk_t, mon_t, statuses = [], [], []
        for rep in range(reps + 1):
            m = Monitor(s, NOISE)
            for r in rows:
                t0 = clock()
                s.fk(r, errors="status")
                t1 = clock()
                out = m.update(r)
                t2 = clock()
                if rep:
                    fk_t.append(t1 - t0)
                    mon_t.append(t2 - t1)
                else:
                    statuses.append(out.status)
        for k, (path_label, times) in enumerate(
                (("single-sample Shoulder.fk call on the monitor's samples", fk_t),
                 ("streaming Monitor.update, " + label, mon_t))):
            v = np.asarray(times)
            row = {"key": f"monitor_{key}_fk" if k == 0 else f"monitor_{key}_update",
                   "group": "monitor", "path": path_label + ("" if k else f" ({label})"),
                   "backend": "numpy", "n": T, "per": "call", "repeats": reps,
                   "available": True, "median_s": float(np.median(v)),
                   "min_s": float(v.min()), "max_s": float(v.max())}
            if k:
                row["statuses"] = {str(int(c)): int(np.sum(np.array(statuses) == c))
                                   for c in np.unique(statuses)}
            b.rows.append(row)
            print(f"  {row['path']}: {_fmt_time(row['median_s'])}/call", file=sys.stderr)


def _fk_check_pair(res, truth):
    err, ok = _fk_error(res.theta, res.status, truth)
    return err, "rad vs true pose", ok


# -- targets, machine, output -------------------------------------------------------------
def targets(b: Bench) -> list[dict]:
    """The speed targets, each tied to the row it judges ("row"; shown beside it)."""
    big = max(r["n"] for r in b.rows if r["key"].startswith("fk_closed_numpy_"))
    out = []

    def add(name, key, limit, value, ok, detail):
        out.append({"target": name, "row": key, "limit": limit, "value": value,
                    "pass": None if value is None else bool(ok), "detail": detail})

    def per_sample(name, key, limit, missing="C backend not available"):
        r = b.get(key)
        v = r and r["median_s"]
        add(name, key, limit, v, v is not None and v <= limit,
            f"median {_fmt_time(v)}" if r else missing)

    def ratio(name, key, num, den, limit, at_least=True):
        a, d = b.get(num), b.get(den)
        v = a["median_s"] / d["median_s"] if (a and d) else None
        ok = v is not None and (v >= limit if at_least else v <= limit)
        add(name, key, limit, v, ok, f"x{v:,.2f}" if v is not None else "row not available")

    per_sample(f"numpy Shoulder.fk <= 100 ns/sample at n={big}", f"fk_closed_numpy_{big}",
               NUMPY_BATCH_MAX)
    r = b.get(f"fk_closed_c_{big}")
    v = r and r["median_s"]
    vector = b.isa not in ("-", "scalar")
    add(f"C batch Shoulder.fk(backend='c') <= 20 ns/sample at n={big} with the vector libm "
        f"(extension, clone in use: {b.isa})", f"fk_closed_c_{big}", C_VECTOR_MAX, v,
        v is not None and vector and v <= C_VECTOR_MAX,
        (f"median {_fmt_time(v)}" + ("" if vector else "; this extension has no vector "
                                     "libm (portable build)")) if r
        else "C backend not available")
    port = next((x for x in b.rows if x["key"] == f"fk_closed_c_portable_{big}"), None)
    per_sample(f"C batch <= 60 ns/sample at n={big}, portable scalar build (ctypes, same "
               "sources, -DSHOULDER_NO_VECTOR_LIBM)", f"fk_closed_c_portable_{big}",
               C_PORTABLE_MAX, missing=(port or {}).get("note", "not built"))
    ratio(f"C backend >= 4x faster than numpy at n={big}, same run", f"fk_closed_c_{big}",
          f"fk_closed_numpy_{big}", f"fk_closed_c_{big}", C_OVER_NUMPY_MIN)
    two = b.get(f"fk_closed_c_{THREADS}threads_{big}")
    v = two and two.get("paired_ratio")
    add(f"C batch on {THREADS} threads >= 1.8x one thread (same halves, timed in turn: "
        "median of the paired ratios)", f"fk_closed_c_{THREADS}threads_{big}", THREADS_MIN,
        v, v is not None and v >= THREADS_MIN,
        f"x{v:,.2f}" if v is not None else "row not available")
    # a typical call (median of single calls); the mean rows include the ~1 % of samples
    # that need the second pass (polish, ambiguity screen) of the batch pipeline
    per_sample("single-sample Shoulder.fk(rho, backend='c') <= 3 us (median call)",
               "fk_scalar_c_each", SCALAR_C_MAX)
    per_sample("single-sample Shoulder.fk(rho) (numpy) <= 10 us (median call)",
               "fk_scalar_numpy_each", SCALAR_NUMPY_MAX)
    refine = b.get("fk_closed_refine_numpy")
    plain = refine and b.get(f"fk_closed_numpy_{refine['n']}")
    ratio("refine=True <= 3x the plain closed form (numpy, same n)", "fk_closed_refine_numpy",
          "fk_closed_refine_numpy", plain["key"] if plain else "-", REFINE_MAX,
          at_least=False)
    ratio("streaming Monitor.update <= 3x a single Shoulder.fk call (numpy, the same healthy "
          "samples, medians of single calls)", "monitor_healthy_update",
          "monitor_healthy_update", "monitor_healthy_fk", MONITOR_MAX, at_least=False)
    ratio(f"C batch (n={big}) >= 3e4x faster per sample than least_squares per solve",
          "fk_least_squares", "fk_least_squares", f"fk_closed_c_{big}", SPEEDUP_MIN)
    dyn = b.get("dynamics_forces_c")
    v = dyn and dyn.get("paired_ratio") and 1.0 / dyn["paired_ratio"]
    add("C inverse dynamics + leg forces <= 3x one C FK sample (same poses, timed in turn: "
        "median of the paired ratios)", "dynamics_forces_c", DYNAMICS_OVER_FK_MAX, v,
        v is not None and v <= DYNAMICS_OVER_FK_MAX,
        f"x{v:,.2f}" if v is not None else "C backend not available")
    # the general model (a 1 mm robot at +-30 deg) against the symmetric path: the two
    # batches timed in turn, the median of the paired ratios
    for be, what, limit in (("c", "C", GENERAL_C_MAX), ("numpy", "numpy", GENERAL_NUMPY_MAX)):
        pair = b.get(f"fk_pair_general_{be}")
        v = pair and pair.get("paired_ratio") and 1.0 / pair["paired_ratio"]
        add(f"general model {what} batch <= {limit:g}x the symmetric {what} batch per sample "
            f"(n={big}; timed in turn: median of the paired ratios)",
            f"fk_pair_general_{be}", limit, v, v is not None and v <= limit,
            f"x{v:,.2f}" if v is not None else "row not available")
    for be in ("numpy", "c"):
        ratio(f"general model single call ({be}) <= 1.5x a symmetric one (median calls)",
              f"fk_general_scalar_{be}_each", f"fk_general_scalar_{be}_each",
              f"fk_scalar_{be}_each", GENERAL_SINGLE_MAX, at_least=False)
    a, d = b.get(f"fk_general_numpy_{big}"), b.get(f"fk_closed_numpy_{big}")
    v = (a["bytes_per_unit"] / d["bytes_per_unit"]) if (a and d and "bytes_per_unit" in a
                                                         and "bytes_per_unit" in d) else None
    add(f"general model numpy bytes/sample <= 1.5x the symmetric path's (n={big})",
        f"fk_general_numpy_{big}", GENERAL_BYTES_MAX, v,
        v is not None and v <= GENERAL_BYTES_MAX,
        f"x{v:,.2f}" if v is not None else "row not available")
    return out


def calibration() -> float:
    """Median time (s) of one numpy multiply of two 8192-double arrays: a yardstick for
    comparing runs on a machine whose speed varies with the load of its host."""
    a, b = np.random.default_rng(0).random((2, 8192))
    times = []
    for _ in range(21):
        t0 = time.perf_counter()
        for _ in range(200):
            a * b
        times.append((time.perf_counter() - t0) / 200)
    return float(np.median(times))


def machine() -> dict:
    cpu = platform.processor() or platform.machine()
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    info = {"cpu": cpu, "logical_cpus": os.cpu_count(),
            "usable_cpus": len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity")
            else os.cpu_count(),
            "platform": platform.platform(), "python": platform.python_version(),
            "numpy": np.__version__, "scipy": scipy.__version__,
            "env": {k: os.environ[k] for k in sorted(os.environ)
                    if k.startswith(("OPENBLAS", "OMP_", "MKL_"))}}
    try:
        cfg = np.show_config(mode="dicts")
        blas = cfg["Build Dependencies"]["blas"]
        info["blas"] = (f"{blas.get('name')} {blas.get('version')} "
                        f"({blas.get('openblas configuration', '').strip()})").strip()
        simd = cfg.get("SIMD Extensions", {})
        info["numpy_simd"] = " ".join(simd.get("found", [])) or "none found"
    except Exception as exc:  # numpy < 1.26 has no dict mode
        info["blas"] = f"unknown ({type(exc).__name__})"
    try:
        import threadpoolctl

        info["threadpools"] = [{k: p.get(k) for k in ("internal_api", "version",
                                                       "num_threads", "architecture")}
                               for p in threadpoolctl.threadpool_info()]
    except ImportError:
        pass
    info["c_backend"] = "available" if _c_ready() else "not available"
    info["glibc"] = " ".join(platform.libc_ver()) or "none"
    cc = compiler()
    if cc:
        try:
            info["cc"] = subprocess.run([cc, "--version"], capture_output=True, text=True,
                                        check=True).stdout.splitlines()[0]
        except (OSError, subprocess.CalledProcessError, IndexError):
            info["cc"] = cc

    try:
        head = subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=HERE,
                              capture_output=True, text=True, check=True).stdout.strip()
        dirty = subprocess.run(["git", "status", "--porcelain", "--untracked-files=no"],
                               cwd=HERE, capture_output=True, text=True).stdout.strip()
        info["git"] = head + (" (with uncommitted changes)" if dirty else "")
    except (OSError, subprocess.CalledProcessError):
        info["git"] = "unknown"
    return info


def _fmt_time(t) -> str:
    if t is None:
        return "-"
    if t < 1e-6:
        return f"{t * 1e9:.1f} ns"
    if t < 1e-3:
        return f"{t * 1e6:.2f} us"
    return f"{t * 1e3:.2f} ms"


def _fmt_bytes(x) -> str:
    return f"{x / 2**20:.1f} MiB" if x >= 2**20 else f"{x / 2**10:.1f} KiB"


GROUPS = {"FK": "Forward kinematics",
          "IK": "Inverse kinematics, Jacobians and three-leg mode",
          "monitor": "Fault monitor (streaming update against a single FK call)",
          "KIN": "Kinetics: inverse dynamics and leg forces"}


def peers(big: int) -> dict:
    """{row key: [(other row key, label, invert)]}: each row's floor or peer, shown as its
    median over the other's (``invert``: the other's over its own), so every row has its
    floor or peer beside it.  ``big``: the largest batch size."""
    fk_c, fk_np = f"fk_closed_c_{big}", f"fk_closed_numpy_{big}"
    vec, sca = "floor_atan2_vector", "floor_atan2_scalar"
    return {
        fk_c: [(vec, "over its floor, 3 vector-libm atan2", False),
               (sca, "over 3 scalar atan2", False),
               ("floor_fk_fast_kernel", "over the arithmetic pass alone", False)],
        fk_np: [("floor_atan2_numpy", "over its floor, 3 numpy.arctan2", False)],
        f"fk_closed_c_portable_{big}": [(sca, "over its floor, 3 scalar atan2", False),
                                        (fk_c, "over the extension (vector build)", False)],
        f"fk_closed_c_vector_{big}": [(vec, "over its floor, 3 vector-libm atan2", False),
                                      (fk_c, "over the extension (same flags)", False)],
        f"fk_closed_numpy_noisy_{big}": [(fk_np, "over exact legs", False)],
        f"fk_closed_c_noisy_{big}": [(fk_c, "over exact legs", False),
                                     (vec, "over its floor, 3 vector-libm atan2", False)],
        f"fk_closed_c_portable_noisy_{big}": [(f"fk_closed_c_portable_{big}",
                                               "over exact legs", False)],
        "fk_quasi_closed": [(fk_c, "per solve over the C closed form per sample", False)],
        "fk_quasi_closed_track": [(fk_c, "per solve over the C closed form per sample",
                                   False)],
        "monitor_bias_update": [("monitor_bias_fk", "over a single Shoulder.fk call on "
                                 "the same samples", False)],
        "fk_scalar_c_raw": [("fk_scalar_c_each", "over a median Shoulder.fk(rho, backend='c')",
                             False)],
        "fk_scalar_numpy": [("fk_scalar_numpy_each", "mean over median call", False)],
        "fk_scalar_c": [("fk_scalar_c_each", "mean over median call", False)],
        f"fk_closed_numpy_1threads_{big}": [(fk_np, "over one plain call", False)],
        f"fk_closed_numpy_2threads_{big}": [(f"fk_closed_numpy_1threads_{big}",
                                             "over 1 thread, same halves", False)],
        "ik_c": [("floor_sincos", "over its floor, 3 sincos", False),
                 ("fk_closed_c_100000", "over the C closed-form FK (same n)", False)],
        "ik_numpy": [("ik_c", "over C", False), ("floor_sincos", "over 3 C sincos", False)],
        "jacobian_c": [("ik_c", "over C IK", False)],
        "jacobian_numpy": [("jacobian_c", "over C", False), ("ik_numpy", "over numpy IK",
                                                              False)],
        "fk_jacobian_c": [("ik_c", "over C IK", False),
                          ("fk_closed_c_100000", "over the C closed-form FK (same n)", False)],
        "fk_jacobian_numpy": [("fk_jacobian_c", "over C", False),
                              ("ik_numpy", "over numpy IK", False)],
        "fk_three_legs_c": [("fk_fsolve_three_legs",
                             "scipy fsolve per solve over this per sample", True),
                            ("ik_c", "over C IK", False)],
        "fk_three_legs_numpy": [("fk_three_legs_c", "over C", False),
                                ("fk_fsolve_three_legs",
                                 "scipy fsolve per solve over this per sample", True)],
        "fk_fsolve_three_legs": [("fk_three_legs_c", "over the C three-leg Newton", False)],
        "fk_three_legs_general_numpy": [("fk_three_legs_general_c", "over C", False)],
        "dynamics_forces_c": [("dynamics_fk_c", "over the C FK on the same poses", False)],
        "dynamics_forces_numpy": [("dynamics_forces_c", "over C", False)],
    }


def ratios(b: Bench) -> dict:
    """Set each row's ``ratio`` (median over the fastest median of its group, floors not
    counted as the fastest); {group: key}."""
    fastest = {}
    for g in GROUPS:
        rows = [r for r in b.rows if r["group"] == g and r.get("available")]
        paths = [r for r in rows if not r.get("floor")]
        if not paths:
            continue
        fast = min(paths, key=lambda r: r["median_s"])
        fastest[g] = fast["key"]
        for r in rows:
            r["ratio"] = r["median_s"] / fast["median_s"]
    return fastest


def _load_note(info: dict) -> str:
    """Whether other jobs shared the machine (the 1-minute load average before the run)."""
    load, cpus = info.get("loadavg_before"), info.get("usable_cpus") or 1
    if not load:
        return "load unknown"
    if load[0] >= 0.5 * cpus:
        return (f"SHARED machine: a load of {load[0]} on {cpus} CPUs before the run (other "
                "jobs running): timings are slower and noisier than on an idle machine, and "
                "the two-thread rows cannot get two idle cores")
    return f"quiet machine: load {load[0]} on {cpus} CPUs before the run"


def markdown(b: Bench, tg: list[dict], info: dict, command: str, fastest: dict) -> str:
    quick = " (QUICK: a smoke test, the figures mean nothing)" if b.quick else ""
    env = f"; env {info['env']}" if info["env"] else "; no OPENBLAS_/OMP_/MKL_ variables set"
    lines = ["# shoulder-sym benchmarks", "",
             f"Produced by `{command}` on {info['date']} in {info['wall_s']} s{quick}.", "",
             f"- CPU: {info['cpu']}; {info['logical_cpus']} logical CPUs "
             f"({info['usable_cpus']} usable)",
             f"- {info['platform']}; Python {info['python']}; numpy {info['numpy']} "
             f"(SIMD: {info.get('numpy_simd', '?')}); scipy {info['scipy']}",
             f"- BLAS: {info['blas']}{env}",
             f"- C backend: {info['c_backend']}; git {info['git']}; load average (1, 5, 15 min) "
             f"before the run {info.get('loadavg_before', '?')}",
             f"- clone in use (extension): atan2 pass {b.isa} (`_ckin.VECTOR_LIBM_ISA`); "
             "arithmetic pass: target_clones avx512f/avx2/avx/default, resolved by GCC in "
             "the same order (so the same ISA); "
             f"{info.get('glibc', '?')}; {info.get('cc', 'no C compiler')} for the ctypes "
             "builds",
             f"- yardstick: one numpy multiply of two 8192-double arrays takes "
             f"{_fmt_time(info['yardstick_s'])} (median; before the run)",
             f"- {_load_note(info)}", "",
             "Time per sample (batches), per solve (iterative solvers) or per call (single "
             "samples): median and [min - max] over the repeats after one warm-up call. "
             "Ratio: median over the fastest median of the same table. Error: max abs "
             "error over the OK samples. Memory: tracemalloc peak of one call (bytes per "
             "sample in brackets). Inputs: poses uniform in |theta_i| <= pi/6 (seed "
             f"{SEED}) and their exact leg lengths.", ""]
    verdicts = {True: "PASS", False: "MISS", None: "N/A"}
    big = max(r["n"] for r in b.rows if r["key"].startswith("fk_closed_numpy_"))
    table = peers(big)

    def beside(r):
        cells = [f"{verdicts[t['pass']]}: {t['target']} ({t['detail']})" for t in tg
                 if t["row"] == r["key"]]
        for key, label, invert in table.get(r["key"], []):
            other = b.get(key)
            if other:
                v = (other["median_s"] / r["median_s"] if invert
                     else r["median_s"] / other["median_s"])
                cells.append(f"{label}: x{v:,.2f}")
        return "; ".join(cells) or "-"

    for g, title in GROUPS.items():
        rows = [r for r in b.rows if r["group"] == g]
        if not rows:
            continue
        lines += [f"## {title}", "",
                  "| path | backend | n | per | median | [min - max] | max error | ok "
                  "| peak memory | ratio | target or peer |",
                  "|---|---|---:|---|---:|---:|---|---:|---:|---:|---|"]
        for r in rows:
            head = f"| {r['path']} | {r['backend']} | {r['n']:,} | {r['per']} |"
            if not r.get("available"):
                lines.append(f"{head} {r['note']} | | | | | | |")
                continue
            if "error" not in r:
                err = "-"
            elif r["error_what"] == "reference":
                err = "(reference)"
            else:
                err = f"{r['error']:.1e} {r['error_what']}"
            mem = (f"{_fmt_bytes(r['peak_bytes'])} ({r['bytes_per_unit']:.0f} B)"
                   if "peak_bytes" in r else "-")
            ok = f"{r['ok']:,}" if "ok" in r else "-"
            lines.append(f"{head} {_fmt_time(r['median_s'])} | [{_fmt_time(r['min_s'])} - "
                         f"{_fmt_time(r['max_s'])}] | {err} | {ok} | {mem} | "
                         f"{'(floor)' if r.get('floor') else 'x' + format(r['ratio'], ',.1f')} | "
                         f"{beside(r)} |")
        lines.append("")
    lines += builds_markdown(b) + split_markdown(b, big)
    lines += ["## Targets", ""]
    for t in tg:
        lines.append(f"- {verdicts[t['pass']]}: {t['target']} ({t['detail']})")
    return "\n".join(lines) + "\n"


def builds_markdown(b: Bench) -> list[str]:
    lines = ["## Portable scalar build vs the extension (vector build)", ""]
    if "portable" not in b.builds:
        return lines + ["Not built (no C compiler, or the build failed: see the FK table).",
                        ""]
    lines.append(f"- portable: {' '.join(C_SOURCES)} built with `{b.builds['portable']['flags']}`"
                 f" (atan2: {b.builds['portable']['atan2']}; no target_clones: baseline "
                 "x86-64 SSE2), called via ctypes (`shoulder_fk_batch_full`)")
    if "vector" in b.builds:
        lines.append(f"- vector (same harness): `{b.builds['vector']['flags']}` (atan2: "
                     f"{b.builds['vector']['atan2']})")
    lines.append(f"- extension: `shoulder_sym._ckin` (setup.py), atan2 clone {b.isa}")
    for inputs in ("exact", "noisy"):
        cmp = b.builds.get(f"portable_vs_extension_{inputs}")
        if cmp is None:
            lines.append(f"- {inputs} legs: not compared (C backend not available)")
            continue
        legs = "exact legs" if inputs == "exact" else f"noisy legs (sigma {NOISE * 1e6:g} um)"
        same = ("statuses equal" if cmp["statuses_equal"] else
                f"statuses DIFFER on {cmp['status_differences']:,}")
        lines.append(f"- {legs}, {cmp['n']:,} samples: {same}; max |theta| difference "
                     f"{cmp['max_ulp']} ulp over the samples OK and unpolished in both, "
                     f"{cmp['max_abs_rad']:.1e} rad over those OK in both")
    return lines + [""]


def split_markdown(b: Bench, big: int) -> list[str]:
    if not b.split:
        return []
    lines = ["## Per-sample cost split of the C FK batch (`Shoulder.fk(rho, backend='c')`)", "",
             "Share: samples the fast pass answers "
             "(`shoulder_sym.kinematics.fast.screen(...).ok`, the numpy screen of the same "
             "rules); each class timed alone in one batch (median "
             "of the repeats; fast-pass class: its first "
             f"{b.split[0].get('fast_n', 0):,} samples).", "",
             "| inputs | fast pass answers | fast-pass samples alone | the others alone | "
             "others add per sample | share-weighted sum | measured batch |",
             "|---|---:|---:|---:|---:|---:|---:|"]
    for r in b.split:
        key = f"fk_closed_c_{big}" if r["inputs"] == "exact legs" else f"fk_closed_c_noisy_{big}"
        meas = b.get(key)
        lines.append(f"| {r['inputs']} | {100 * r['fast_share']:.2f} % ({r['others']:,} "
                     f"others) | {_fmt_time(r['fast_s'])} | {_fmt_time(r['others_s'])} | "
                     f"{_fmt_time(r['others_add_s'])} | {_fmt_time(r['estimate_s'])} | "
                     f"{_fmt_time(meas and meas['median_s'])} |")
    return lines + [""]


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--quick", action="store_true", help="smoke test: tiny n, one repeat")
    ap.add_argument("--out", type=Path, default=None,
                    help="directory for RESULTS.md and results.json (default: benchmarks/, "
                         "or a temporary directory with --quick, so a smoke test never "
                         "overwrites the committed results)")
    ap.add_argument("--kinetics", action="store_true",
                    help="only the kinetics rows (inverse dynamics + leg forces, C and numpy, "
                         "and the C FK on the same poses) and their target; prints them, "
                         "writes nothing")
    args = ap.parse_args(argv)
    if args.kinetics:
        return kinetics_only(args.quick)
    if args.out is None:
        args.out = Path(tempfile.gettempdir()) / "shoulder-sym-bench-quick" if args.quick \
            else HERE
    command = "python benchmarks/run.py" + (" --quick" if args.quick else "")
    load = [round(x, 2) for x in os.getloadavg()] if hasattr(os, "getloadavg") else None
    yardstick = calibration()
    t0 = time.perf_counter()
    with tempfile.TemporaryDirectory(prefix="shoulder-bench-") as tmp:
        b = run_all(args.quick, Path(tmp))
    tg = targets(b)
    info = machine()
    info["loadavg_before"] = load
    info["yardstick_s"] = yardstick
    info["date"] = datetime.now(timezone.utc).strftime("%Y-%m-%d %H:%M UTC")
    info["wall_s"] = round(time.perf_counter() - t0, 1)
    fastest = ratios(b)
    text = markdown(b, tg, info, command, fastest)
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / "RESULTS.md").write_text(text, encoding="utf-8")
    data = {"schema": 1, "command": command, "quick": args.quick, "seed": SEED,
            "machine": info, "fastest": fastest, "rows": b.rows, "targets": tg,
            "builds": b.builds, "cost_split": b.split}
    (args.out / "results.json").write_text(json.dumps(data, indent=1) + "\n", encoding="utf-8")
    print(text)
    print(f"wrote {args.out / 'RESULTS.md'} and results.json in {info['wall_s']} s",
          file=sys.stderr)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
