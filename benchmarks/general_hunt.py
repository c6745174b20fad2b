"""A sweep for wrong answers of the general model's four-leg FK, beyond the trust table.

Built robots LegModel.paper() + N(0, attach^2) on every attachment coordinate and
N(0, (1 mm)^2) on the offsets (seeded by ``seed``); per workspace +-half and leg noise
sigma, n poses uniform in the workspace (seeded by 1000 seed + int(1e7 sigma) +
int(100 half)), FK with that sigma (exact legs: 10 um) in numpy and C.  Printed per cell:
the statuses, the samples whose C status is not numpy's, the largest OK pose difference,
and the OK-but-wrong samples (OK and an angle more than 10 Cramer-Rao std from the truth,
the std from the general model at the truth; exact legs: more than 1e-12 rad) with their
index and z.
Run: python benchmarks/general_hunt.py [--n 20000] [--attach 1e-3 3e-3 5e-3]
[--seeds 1 2 3] [--sigmas 1e-3 3e-3] [--halves 30 60] (about 1 min for the defaults).
"""

from __future__ import annotations

import argparse
import math
from collections import Counter

import numpy as np

from shoulder_sym import Shoulder, Status
from shoulder_sym.kinematics import cbackend
from shoulder_sym.model.legmodel import LegModel, perturbed


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=20000)
    ap.add_argument("--attach", type=float, nargs="+", default=[1e-3, 3e-3, 5e-3])
    ap.add_argument("--seeds", type=int, nargs="+", default=[1, 2, 3])
    ap.add_argument("--sigmas", type=float, nargs="+", default=[1e-3, 3e-3])
    ap.add_argument("--halves", type=float, nargs="+", default=[30.0, 60.0], help="deg")
    args = ap.parse_args()
    backends = ("numpy", "c") if cbackend.available() else ("numpy",)
    total = Counter()
    for attach in args.attach:
        for seed in args.seeds:
            model = perturbed(LegModel.paper(), np.random.default_rng(seed), attach, 1e-3)
            for half_deg in args.halves:
                half = math.radians(half_deg)
                sh = Shoulder.from_legs(model, half_range=half)
                for sigma in args.sigmas:
                    rng = np.random.default_rng(1000 * seed + int(sigma * 1e7)
                                                + int(half * 100))
                    theta = rng.uniform(-half, half, (args.n, 3))
                    exact = sh.ik(theta)
                    rho = exact + rng.normal(0, sigma, exact.shape) if sigma else exact
                    check = sigma if sigma else 1e-5
                    sd = np.sqrt(np.diagonal(sh.crlb(theta, check), axis1=-2, axis2=-1))
                    res = {be: sh.fk(rho, sigma=check, backend=be, errors="status")
                           for be in backends}
                    a = res["numpy"]
                    line = (f"{attach * 1e3:g} mm, seed {seed}, +-{half_deg:g} deg, sigma "
                            f"{sigma * 1e6:g} um, k {sh.steps}: "
                            f"{dict(Counter(Status(s).name for s in a.status))}")
                    if "c" in res:
                        b = res["c"]
                        both = a.ok & b.ok
                        gap = np.max(np.abs(a.theta[both] - b.theta[both])) if both.any() else 0
                        line += (f"; C != numpy {int(np.sum(a.status != b.status))}, max OK "
                                 f"pose difference {gap:.2e} rad")
                    print(line, flush=True)
                    for be, r in res.items():
                        err = np.abs(r.theta - theta)
                        with np.errstate(invalid="ignore"):
                            z = np.max(err / sd, axis=-1)
                            wrong = r.ok & ((z > 10) if sigma else (np.max(err, axis=-1)
                                                                     > 1e-12))
                        idx = np.flatnonzero(wrong)
                        total[be] += idx.size
                        if idx.size:
                            print(f"  WRONG ({be}): {idx.size} at {idx.tolist()}, z "
                                  f"{np.round(z[idx], 2).tolist()}", flush=True)
    print("OK-but-wrong in all cells: " + ", ".join(f"{be} {v}" for be, v in total.items()))


if __name__ == "__main__":
    main()
