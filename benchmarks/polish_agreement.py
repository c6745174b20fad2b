"""C vs numpy statuses of the symmetric model's four-leg FK on faulty legs, and the
Gauss-Newton polish behind each difference (a report, not a benchmark; docs/failure-modes.md).

    .venv/bin/python benchmarks/polish_agreement.py [--seeds 0 1 2 ...] [-n 40000]

Per seed: Shoulder.paper(), n poses uniform in |theta_i| <= 0.5 rad, i.i.d. N(0, sigma^2)
noise on the four legs (sigma = 1 mm, also the fk sigma) and one leg (uniform) biased by
0.1-20 mm (uniform, either sign): tests/test_polish_verdict.py's set.  It prints the
status counts of both backends and, for every sample whose statuses differ, the two
statuses, the truth, both answers, and every Gauss-Newton polish of numpy's pipeline
(strategies) run twice: from numpy's closed-form angles and from C's (the same pipeline
with the C batch loop's atan2, cbackend's atan2_n); the latter's status, pose, residual and
redundancy are compared bit for bit with the C backend's (they match: the polish is the
same generated step in both, and the two starts differ only by atan2's last bit).
Finally the verdict's sensitivity: forward.refine from the closed form and from one ulp
above, the count of samples whose converged flag differs.
"""

from __future__ import annotations

import argparse
import sys

import numpy as np
from shoulder_sym.generated import kinematics as gen

from shoulder_sym import Shoulder, Status
from shoulder_sym.kinematics import cbackend, fast, forward

SIGMA = 1e-3


def faulty_legs(shoulder: Shoulder, n: int, seed: int) -> tuple[np.ndarray, np.ndarray]:
    """(theta (n, 3) rad, rho (n, 4) m): the module docstring's seeded set (the same draws
    as tests/test_polish_verdict.faulty_legs)."""
    rng = np.random.default_rng(seed)
    theta = rng.uniform(-0.5, 0.5, (n, 3))
    rho = shoulder.ik(theta) + rng.normal(0.0, SIGMA, (n, 4))
    leg = rng.integers(0, 4, n)
    rho[np.arange(n), leg] += rng.uniform(0.1e-3, 20e-3, n) * rng.choice([-1.0, 1.0], n)
    return theta, rho


class _Traced:
    """numpy's Shoulder.fk with every generated Gauss-Newton step recorded, and optionally
    the fast pass's atan2 replaced by the C batch loop's (cbackend atan2_n)."""

    def __init__(self, shoulder: Shoulder):
        self.shoulder = shoulder
        self.log: list = []

    def _step(self, *args):
        out = self._real_step(*args)
        self.log.append((np.array(args[-3:]).T.copy(), np.array(out).copy()))
        return out

    @staticmethod
    def _c_atan2(y, x):
        y = np.ascontiguousarray(y, dtype=np.float64)
        x = np.ascontiguousarray(x, dtype=np.float64)
        out = np.empty_like(y)
        cbackend.library().atan2_n(y.ravel(), x.ravel(), out.ravel())
        return out

    def fk(self, rho: np.ndarray, c_atan2: bool):
        self.log = []
        self._real_step = gen.gauss_newton_step
        real_atan2 = fast.np.arctan2
        forward.gen.gauss_newton_step = self._step
        if c_atan2:
            fast.np.arctan2 = self._c_atan2
        try:
            return self.shoulder.fk(rho, sigma=SIGMA, backend="numpy"), self.log
        finally:
            forward.gen.gauss_newton_step = self._real_step
            fast.np.arctan2 = real_atan2


def _polishes(log: list) -> list:
    """The recorded steps of one sample grouped into polishes (a polish goes on where the
    next start is the previous start plus its step)."""
    out, prev = [], None
    for th, st in log:
        if prev is None or not np.array_equal(th, prev[0] + prev[1]):
            out.append([])
        out[-1].append((th[0], st[0]))
        prev = (th, st)
    return out


def _same(a, b) -> bool:
    """Bit for bit (NaN equal to NaN)."""
    return bool(np.array_equal(np.asarray(a), np.asarray(b), equal_nan=True))


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2, 3, 4])
    ap.add_argument("-n", type=int, default=40_000)
    args = ap.parse_args(argv)
    if not cbackend.available():
        print("the C extension is not built (make venv)", file=sys.stderr)
        return 2
    sh = Shoulder.paper()
    c = sh.coefficient_tuple
    traced = _Traced(sh)
    total = differ = flips = polished = 0
    for seed in args.seeds:
        theta, rho = faulty_legs(sh, args.n, seed)
        a = sh.fk(rho, sigma=SIGMA, backend="numpy")
        b = sh.fk(rho, sigma=SIGMA, backend="c")
        diff = np.flatnonzero(a.status != b.status)
        total += rho.shape[0]
        differ += diff.size
        counts = {be: {Status(int(k)).name: int(v) for k, v in
                       zip(*np.unique(r.status, return_counts=True), strict=True)} for be, r in
                  (("numpy", a), ("c", b))}
        print(f"seed {seed}: {diff.size} of {rho.shape[0]} statuses differ; numpy "
              f"{counts['numpy']}; c {counts['c']}")
        for i in diff:
            print(f"  sample {i}: numpy {Status(int(a.status[i])).name}, "
                  f"C {Status(int(b.status[i])).name}")
            print(f"    truth {theta[i].tolist()}\n    numpy {a.theta[i].tolist()}\n"
                  f"    C     {b.theta[i].tolist()}")
            for use_c in (False, True):
                res, log = traced.fk(rho[i:i + 1], use_c)
                label = "C's" if use_c else "numpy's"
                print(f"    numpy pipeline from {label} closed-form angles "
                      f"{res.raw_theta[0].tolist()}: {Status(int(res.status[0])).name}")
                if use_c:
                    same = (_same(res.status[0], b.status[i]) and _same(res.theta[0], b.theta[i])
                            and _same(res.residual[0], b.residual[i])
                            and _same(res.redundancy[0], b.redundancy[i]))
                    print(f"      status, theta, residual, redundancy bit for bit the C "
                          f"backend's: {same}")
                for p in _polishes(log):
                    last = " ".join(f"{np.max(np.abs(s)):.3e}" for _, s in p[-5:])
                    print(f"      polish from {p[0][0].tolist()}: {len(p)} steps, the last "
                          f"max |step| (rad): {last}")
        raw = forward.closed(c, rho).theta
        fin = forward.rows_all(np.isfinite(raw))
        _, conv = forward.refine(c, rho[fin], raw[fin])
        _, up = forward.refine(c, rho[fin], np.nextafter(raw[fin], np.inf))
        flips += int(np.sum(conv != up))
        polished += int(fin.sum())
    print(f"total: C and numpy statuses differ on {differ} of {total} samples; the polish "
          f"verdict (forward.refine from the closed form) flips one ulp up on {flips} of "
          f"{polished}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
