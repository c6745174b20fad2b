"""Fault detection from the fourth leg: detection and false-alarm rates against bias / sigma.

Run ``python -m shoulder_sym.faults`` for the table quoted in the README.
"""

from __future__ import annotations

import argparse
import json
import math
import sys

import numpy as np

from .shoulder import DEFAULT_FACTOR, DEFAULT_SIGMA, Shoulder
from .status import Status


def detection_curve(shoulder: Shoulder, ratios, sigma: float = DEFAULT_SIGMA,
                    factor: float = DEFAULT_FACTOR, n: int = 20_000, seed: int = 0) -> list[dict]:
    """For each bias ratio delta / sigma: the share of samples flagged INCONSISTENT.

    Poses uniform in the shoulder's declared workspace, i.i.d. N(0, sigma^2) noise on all
    four legs (m), a bias delta = ratio * sigma added to one leg chosen at random per
    sample. Ratio 0 gives the false-alarm rate. The detectable part of a bias on leg k is
    n_k delta (n the unit left-null vector of the leg Jacobian), so the rate also depends on
    how much leg k takes part in the redundancy at that pose.
    """
    rng = np.random.default_rng(seed)
    h = shoulder.half_range
    theta = rng.uniform(-h, h, (n, 3))
    clean = shoulder.ik(theta)
    leg = rng.integers(0, 4, n)
    rows = []
    for ratio in ratios:
        rho = clean + rng.normal(0.0, sigma, clean.shape)
        rho[np.arange(n), leg] += ratio * sigma
        res = shoulder.fk(rho, sigma=sigma, factor=factor)
        flagged = res.status == Status.INCONSISTENT
        rows.append({"bias_over_sigma": float(ratio), "flagged": float(np.mean(flagged)),
                     "other_status": float(np.mean(~flagged & ~res.ok))})
    return rows


def three_leg_conditioning(shoulder: Shoulder, n: int = 100_000, seed: int = 0) -> dict:
    """How much each leg takes part in the redundancy, over poses uniform in the workspace.

    |share_k| = |n_k| (:func:`forward.three_leg_share`): a bias on leg k shows in the
    redundancy residual as n_k * bias, and the other three legs are singular where it is 0.
    Returns its quartiles over all (pose, leg) pairs and the largest condition number of a
    three-leg Jacobian and of the four-leg one.
    """
    from . import forward

    rng = np.random.default_rng(seed)
    h = shoulder.half_range
    theta = rng.uniform(-h, h, (n, 3))
    share = np.abs(np.stack([forward.three_leg_share(shoulder.coefficient_tuple, theta, k)
                             for k in range(4)], axis=-1))
    J = shoulder.jacobian(theta)
    sv4 = np.linalg.svd(J, compute_uv=False)
    cond3 = max(float(np.max(s[:, 0] / s[:, -1])) for s in
                (np.linalg.svd(np.delete(J, k, axis=-2), compute_uv=False) for k in range(4)))
    q = np.quantile(share, [0.05, 0.25, 0.5])
    return {"share_q05": float(q[0]), "share_q25": float(q[1]), "share_median": float(q[2]),
            "max_cond_three_legs": cond3,
            "max_cond_four_legs": float(np.max(sv4[:, 0] / sv4[:, -1]))}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m shoulder_sym.faults", description=__doc__)
    ap.add_argument("--sigma", type=float, default=DEFAULT_SIGMA, help="leg noise (m)")
    ap.add_argument("--factor", type=float, default=DEFAULT_FACTOR)
    ap.add_argument("-n", type=int, default=20_000, help="samples per ratio")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--json", help="also write the rows as JSON to this file")
    args = ap.parse_args(argv)
    ratios = [0, 2, 4, 6, 8, 10, 15, 20, 30, 50]
    rows = detection_curve(Shoulder.paper(), ratios, args.sigma, args.factor, args.n, args.seed)
    print(f"sigma = {args.sigma:g} m, threshold |redundancy| > {args.factor:g} sigma, "
          f"{args.n} poses in |theta| <= {math.degrees(Shoulder.paper().half_range):.0f} deg")
    print("| bias / sigma | flagged INCONSISTENT | other non-ok |")
    print("|---:|---:|---:|")
    for r in rows:
        print(f"| {r['bias_over_sigma']:g} | {r['flagged']:.4f} | {r['other_status']:.4f} |")
    cond = three_leg_conditioning(Shoulder.paper(), seed=args.seed)
    print(f"|n_k| over (pose, leg) pairs: 5 % quantile {cond['share_q05']:.3g}, "
          f"quartile {cond['share_q25']:.3g}, median {cond['share_median']:.3g}; "
          f"max cond J: three legs {cond['max_cond_three_legs']:.3g}, "
          f"four legs {cond['max_cond_four_legs']:.3g}")
    if args.json:
        with open(args.json, "w") as fh:
            json.dump({"schema": "shoulder-sym/faults/1", "sigma": args.sigma,
                       "factor": args.factor, "rows": rows, "conditioning": cond}, fh,
                      indent=2)
    return 0


if __name__ == "__main__":
    sys.exit(main())
