"""Where the general model's screened ambiguity candidates go: the near rule's evidence.

The general FK screens a certified, accepted sample whose second closed form's row
alternatives or mirror pose might be a second accepted pose, and polishes those candidates
(shoulder_sym.kinematics.general.screen).  A candidate whose rotation after the
GENERAL_SCREEN_STEPS plain Gauss-Newton steps lies within GENERAL_NEAR_TOL of the answer's
(every entry of the applied rotation) stops there as the answer's own ("returned").  This script measures, on
seeded built robots (LegModel.paper() + N(0, attach^2) attachments, N(0, 1 mm^2) offsets,
the tests' robots) at +-30 deg and legs with noise sigma (the FK's sigma too), over every
screened candidate: its distance to the answer after the plain steps (max entry of the
rotation difference), where its full polish ends (converged to the answer within
GENERAL_SAME_TOL, or elsewhere), and how many are harmful (a second accepted pose).

Printed per cell: candidates, returned, harmful, returned-and-harmful (must be 0), the
smallest distance after the plain steps of a harmful candidate and of any candidate whose
polish does not end at the answer, and the share of candidates ending at the answer that
came within 1e-4 / 1e-3 / 1e-2.
Run: python benchmarks/general_screen.py [--n 40000] (about 1 min per robot).
"""

from __future__ import annotations

import argparse

import numpy as np
from shoulder_sym.generated import kinematics as gen
from shoulder_sym.generated import schema

from shoulder_sym import Shoulder
from shoulder_sym.kinematics import general as G
from shoulder_sym.model.legmodel import LegModel, perturbed

HALF = np.pi / 6


def cell(sh: Shoulder, sigma: float, n: int, seed: int) -> dict:
    e = sh._general
    rng = np.random.default_rng(seed)
    th = rng.uniform(-HALF, HALF, (n, 3))
    rho = sh.ik(th) + rng.normal(0, sigma, (n, 4))
    off = np.asarray(e._m[24:])
    S = np.empty((n, 9))
    p = G.fast_pass(e._m, e.steps, rho, None, S)
    code = G.classify(p, rho, off, sigma, schema.DEFAULT_FACTOR, HALF, e.model_error)
    G.extend(e._m, rho, p, S, code, off, sigma, schema.DEFAULT_FACTOR, HALF, e.model_error,
             True)
    idx = np.flatnonzero(code == G.SCREEN)
    alt = schema.ALT_SCREEN * sigma + e.model_error
    mirror = schema.MIRROR_SCREEN * sigma + e.model_error
    rows, starts = [], []
    for sel, start in G._alternative_starts(e._c, p.q_corrected[idx],
                                            p.alt_margin[idx].T < alt):
        rows.append(idx[sel])
        starts.append(start)
    sel = idx[p.mirror_bound[idx] < mirror * mirror]
    rows.append(sel)
    starts.append(p.theta[sel] * np.array([-1.0, -1.0, 1.0]))
    at, start = np.concatenate(rows), np.concatenate(starts)
    full = G.polish(e._m, rho[at], start, G.SCREEN_STEPS)
    fast = G.polish(e._m, rho[at], start, G.SCREEN_STEPS, S[at])
    kst = G.constants(e._m)[1]
    with np.errstate(all="ignore"):
        Sc = gen.general_fk_rotation(*np.ascontiguousarray(start.T))
        cols = tuple(np.ascontiguousarray(rho[at].T))
        for _ in range(G.SCREEN_STEPS):
            Sc = gen.general_fk_step(*kst, *cols, *Sc)
        d = np.max(np.abs(np.stack(Sc, -1) - S[at]), axis=1)
        explained = np.sqrt(np.maximum(4 * full.residual**2 - full.redundancy**2, 0.0))
        passes = (full.converged & (np.abs(full.redundancy) <= schema.DEFAULT_FACTOR * sigma)
                  & (explained <= schema.ACCEPT_FACTOR * sigma))
    same = np.all(np.abs(full.theta - p.theta[at]) <= G.SAME_TOL, axis=1)
    harmful = passes & ~same

    def least(mask):
        return float(np.nanmin(d[mask])) if mask.any() else float("nan")

    return {"candidates": at.size, "returned": int(fast.returned.sum()),
            "harmful": int(harmful.sum()),
            "returned_harmful": int((fast.returned & harmful).sum()),
            "returned_elsewhere": int((fast.returned & ~same).sum()),
            "min_d_harmful": least(harmful), "min_d_elsewhere": least(~same),
            "near": [float(np.mean(d[same] <= t)) if same.any() else float("nan")
                     for t in (1e-4, 1e-3, 1e-2)]}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=40000, help="poses per cell")
    args = ap.parse_args()
    print(f"GENERAL_NEAR_TOL = {G.NEAR_TOL:g}, {G.SCREEN_STEPS} plain steps, +-30 deg, "
          f"{args.n} poses per cell")
    print("robot | sigma | candidates | returned | harmful | returned & harmful | "
          "returned, not at the answer | min d harmful | min d not at the answer | "
          "at the answer within 1e-4 / 1e-3 / 1e-2")
    total = {"candidates": 0, "returned": 0, "returned_harmful": 0}
    for attach in (1e-4, 1e-3, 3e-3):
        sh = Shoulder.from_legs(perturbed(LegModel.paper(), np.random.default_rng(7), attach,
                                          1e-3))
        for k, sigma in enumerate((1e-5, 1e-4, 1e-3, 3e-3)):
            r = cell(sh, sigma, args.n, seed=100 * k + int(attach * 1e4))
            for key in total:
                total[key] += r[key]
            near = " / ".join(f"{v:.3f}" for v in r["near"])
            print(f"{attach * 1e3:g} mm | {sigma * 1e6:g} um | {r['candidates']} | "
                  f"{r['returned']} | {r['harmful']} | {r['returned_harmful']} | "
                  f"{r['returned_elsewhere']} | {r['min_d_harmful']:.3g} | "
                  f"{r['min_d_elsewhere']:.3g} | {near}")
    print(f"total: {total['candidates']} candidates, {total['returned']} returned, "
          f"{total['returned_harmful']} returned and harmful")


if __name__ == "__main__":
    main()
