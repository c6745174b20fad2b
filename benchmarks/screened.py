"""What the acceptance test's slow samples cost: the ambiguity-screened and polished ones.

Seeded poses uniform in |theta_i| <= pi/6 (paper shoulder), sigma = 10 um. Classes, from
the numpy closed form (strategies._chunk / _ambiguous, the same screens):
  clean    no screen passes: the closed form's answer is taken as it is;
  alt      an alternative of the closed form passes the alt screen (alt_margin < ALT_SCREEN
           sigma): fk_alternative_k, a Gauss-Newton polish, its leg check, a Cramer-Rao distance;
  mirror   the mirror pose passes the mirror screen (legs within MIRROR_SCREEN sigma);
  far      (noisy legs) not within ACCEPT_FACTOR sigma of the maximum-likelihood pose:
           polished first, then screened like the others.
Exact legs (alt, mirror) and noisy legs (far, alt, mirror); "extra over clean" compares with
clean samples of the same legs.

Printed, per class, for the C batch (cbackend.fk, what Shoulder.fk(backend="c") runs) and
for numpy (Shoulder.fk): the class alone in one batch, ns per sample (best of --repeats),
and its extra cost over as many clean samples in one batch (the per-call overhead cancels);
then, for C, what these classes add to an average sample of the batch (share times extra).
Run: python benchmarks/screened.py [--n 200000] [--repeats 9].  No assertions: numbers to compare.
"""

from __future__ import annotations

import argparse
import math
import time

import numpy as np
from shoulder_sym.generated import schema

from shoulder_sym import Shoulder
from shoulder_sym.kinematics import cbackend, forward

SIGMA = 1e-5
SEED = 12


def classes(c: tuple, rho: np.ndarray, sigma: float) -> dict:
    """Masks (n) of the screen classes of the closed form's answers (see the docstring)."""
    cf = forward.closed(c, rho)
    with np.errstate(invalid="ignore"):
        alt = np.any(cf.alt_margin < schema.ALT_SCREEN * sigma, axis=-1)
        gap = np.sqrt(np.sum((rho - forward.ik(c, cf.theta * np.array([-1.0, -1.0, 1.0])))
                             ** 2, axis=-1))
        mirror = gap < schema.MIRROR_SCREEN * sigma
        explained = np.sqrt(np.maximum(4 * cf.residual**2 - cf.redundancy**2, 0.0))
        far = ~(explained <= schema.ACCEPT_FACTOR * sigma)
    return {"alt": alt & ~mirror & ~far, "mirror": mirror & ~alt & ~far,
            "far": far, "clean": ~(alt | mirror | far)}


def best(fn, repeats: int) -> float:
    t = math.inf
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        t = min(t, time.perf_counter() - t0)
    return t


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--n", type=int, default=200_000)
    ap.add_argument("--repeats", type=int, default=9)
    args = ap.parse_args(argv)
    s = Shoulder.paper()
    c = s.coefficient_tuple
    rng = np.random.default_rng(SEED)
    theta = rng.uniform(-math.pi / 6, math.pi / 6, (args.n, 3))
    exact = s.ik(theta)
    noisy = exact + rng.normal(0.0, SIGMA, exact.shape)
    have_c = cbackend.available()

    def c_fk(rho):
        return cbackend.fk(c, rho, SIGMA, schema.DEFAULT_FACTOR, schema.DEFAULT_HALF_RANGE)

    def np_fk(rho):
        return s.fk(rho, sigma=SIGMA)

    print(f"{args.n} seeded poses in |theta| <= pi/6, sigma = {SIGMA:g} m, best of "
          f"{args.repeats}; C backend {'built' if have_c else 'NOT built'}")
    print("| legs | class | share | C, the class alone | C, extra over clean | numpy, the "
          "class alone | numpy, extra over clean |")
    print("|---|---|---:|---:|---:|---:|---:|")
    added = {}
    for legs, rho, names in (("exact", exact, ("alt", "mirror")),
                             ("noisy", noisy, ("far", "alt", "mirror"))):
        cls = classes(c, rho, SIGMA)
        clean = rho[cls["clean"]]
        added[legs] = []
        for name in names:
            mask = cls[name]
            m = int(mask.sum())
            if m == 0:
                continue
            sub = np.ascontiguousarray(rho[mask])
            base = np.ascontiguousarray(clean[:m])  # as many clean samples, same batch size
            row = []
            for fk, ok in ((c_fk, have_c), (np_fk, True)):
                if not ok:
                    row += [math.nan, math.nan]
                    continue
                t_sub = best(lambda sub=sub, fk=fk: fk(sub), args.repeats) / m
                t_base = best(lambda base=base, fk=fk: fk(base), args.repeats) / m
                row += [t_sub, t_sub - t_base]
            added[legs].append(m / args.n * row[1])
            print(f"| {legs} | {name} | {m / args.n:.3%} | "
                  + " | ".join(f"{1e9 * v:.0f}" for v in row) + " |")
    print("(ns per sample of the class; extra over clean = the class alone minus as many "
          "clean samples of the same legs, in one batch each)")
    for legs, parts in added.items():
        print(f"C, {legs} legs: these classes add {1e9 * sum(parts):.1f} ns to an average "
              "sample of the batch (share x extra over clean, summed)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
