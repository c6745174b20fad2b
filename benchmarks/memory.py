"""Peak memory per sample of each batch path, above its inputs (tracemalloc).

Run ``python benchmarks/memory.py`` (default 10^6 samples) for the figures quoted in the
README's "Failure modes".  The inputs (poses in +-0.5 rad, noisy legs, sigma 10 um) are made
before tracing starts, so the peak counts what the call allocates: its outputs and its
temporaries.  Every numpy batch path runs in chunks of ``FK_CHUNK`` samples, so the peak is
the outputs (72 B a sample for ``fk``: theta, raw_theta, residual, redundancy, status) plus
a fixed amount per chunk; the target is <= 150 B a sample.  The SciPy methods
(quasi-closed, least-squares) loop in Python sample by sample (about 1-15 ms each) and are
not measured here: their temporaries are per sample, their outputs those of ``fk``.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
import tracemalloc

import numpy as np

from shoulder_sym.kinematics.shoulder import Shoulder

#: Target peak memory above the inputs, bytes per sample (issue 11).
TARGET_BYTES_PER_SAMPLE = 150.0


def peak_bytes(fn) -> tuple[int, float]:
    """(peak bytes tracemalloc saw while ``fn()`` ran, seconds); its result is dropped."""
    tracemalloc.start()
    try:
        t = time.perf_counter()
        out = fn()
        dt = time.perf_counter() - t
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    del out
    return peak, dt


def paths(shoulder: Shoulder, rho: np.ndarray, theta0: np.ndarray, c_backend: bool) -> dict:
    """name -> a call of one batch path on ``rho`` (n, 4) m (``theta0`` (n, 3) rad for the
    three-leg mode)."""
    out = {
        "fk closed (numpy)": lambda: shoulder.fk(rho),
        "fk closed + refine (numpy)": lambda: shoulder.fk(rho, refine=True),
        "fk three legs (legs=(0, 1, 2))": lambda: shoulder.fk(rho, legs=(0, 1, 2),
                                                              theta0=theta0),
        "fk_jacobian (numpy)": lambda: shoulder.fk_jacobian(rho),
        "ik (numpy)": lambda: shoulder.ik(theta0),
        "jacobian (numpy)": lambda: shoulder.jacobian(theta0),
    }
    if c_backend:
        out["fk closed (C)"] = lambda: shoulder.fk(rho, backend="c")
        out["fk_jacobian (C)"] = lambda: shoulder.fk_jacobian(rho, backend="c")
    return out


def measure(n: int = 1_000_000, seed: int = 0, only=None) -> list[dict]:
    """Peak bytes per sample above the inputs for each path of :func:`paths` (or the names
    in ``only``), on n seeded samples; rows {path, bytes_per_sample, seconds, n}."""
    from shoulder_sym.kinematics import cbackend

    s = Shoulder.paper()
    rng = np.random.default_rng(seed)
    theta = rng.uniform(-0.5, 0.5, (n, 3))
    rho = s.ik(theta) + rng.normal(0.0, 1e-5, (n, 4))
    theta0 = theta + rng.uniform(-0.01, 0.01, (n, 3))
    rows = []
    for name, fn in paths(s, rho, theta0, cbackend.available()).items():
        if only is not None and name not in only:
            continue
        peak, dt = peak_bytes(fn)
        rows.append({"path": name, "bytes_per_sample": peak / n, "seconds": dt, "n": n})
    return rows


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python benchmarks/memory.py", description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("-n", type=float, default=1e6, help="samples (default 1e6)")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--json", help="also write the rows as JSON to this file")
    args = ap.parse_args(argv)
    n = int(args.n)
    if n < 1:
        ap.error("-n must be >= 1")
    rows = measure(n, args.seed)
    print(f"peak memory above the inputs, {n} samples (tracemalloc; target "
          f"<= {TARGET_BYTES_PER_SAMPLE:g} B/sample)")
    print("| path | B/sample | time (s) |")
    print("|---|---:|---:|")
    for r in rows:
        print(f"| {r['path']} | {r['bytes_per_sample']:.0f} | {r['seconds']:.2f} |")
    if args.json:
        with open(args.json, "w") as fh:
            json.dump({"schema": "shoulder-sym/memory/1", "rows": rows}, fh, indent=2)
    return 0 if all(r["bytes_per_sample"] <= TARGET_BYTES_PER_SAMPLE for r in rows) else 1


if __name__ == "__main__":
    sys.exit(main())
