"""The README's statics example: leg forces to hold an arm, preload, torque capacity.

Run ``python benchmarks/statics_example.py`` (about a second); every number of the
README's "Statics" section is printed by it.
"""

from __future__ import annotations

import argparse
import json
import sys

import numpy as np

from shoulder_sym.kinematics.shoulder import Shoulder
from shoulder_sym.statics.forces import GRAVITY, ForceStatus, gravity_torque

#: The three poses of the worked example (deg).
POSES_DEG = ((0.0, 0.0, 0.0), (20.0, -15.0, 10.0), (-25.0, 25.0, -25.0))


def pose_rows(s: Shoulder, mass: float, distance: float, limit: float,
              push: tuple) -> list[dict]:
    """Per pose: the holding torque, min-norm forces, the min-max preload under +-limit,
    the push-only preload interval under ``push`` = (f_min, f_max), capacities."""
    rows = []
    sym = (-limit, limit)
    for pose in POSES_DEG:
        th = np.radians(pose)
        tau = gravity_torque(th, mass, distance)
        plain = s.leg_forces(th, tau)
        best = s.leg_forces(th, tau, limits=sym)
        pushed = s.leg_forces(th, tau, limits=push)
        cap = s.torque_capacity(th, sym)
        cap_push = s.torque_capacity(th, push)
        rows.append({
            "theta_deg": pose, "torque_Nm": tau, "n": plain.direction,
            "min_norm_N": plain.forces, "min_norm_peak_N": np.max(np.abs(plain.forces)),
            "best_preload_N": best.preload, "best_forces_N": best.forces,
            "best_peak_N": limit - best.margin,
            "push_interval_N": (pushed.low, pushed.high),
            "push_status": ForceStatus(int(pushed.status)).name,
            "push_preload_N": pushed.preload, "push_forces_N": pushed.forces,
            "capacity_Nm": cap.radius, "capacity_per_axis_Nm": cap.per_axis,
            "capacity_three_Nm": cap.three_legs, "capacity_push_Nm": cap_push.radius,
        })
    return rows


def workspace_summary(s: Shoulder, limit: float, n: int = 20_000, seed: int = 0) -> dict:
    """Over n poses uniform in |theta_i| <= half_range: the capacity with four legs and
    with the worst / best three, and the share of poses where a push-only preload exists
    (every n_i > 0)."""
    rng = np.random.default_rng(seed)
    th = rng.uniform(-s.half_range, s.half_range, (n, 3))
    cap = s.torque_capacity(th, (-limit, limit))
    worst, best = cap.worst_three, cap.best_three
    sv = np.linalg.svd(s.angular_jacobian(th), compute_uv=False)
    q = [0.0, 0.05, 0.5]
    return {
        "n_poses": n, "seed": seed,
        "four_legs_Nm": dict(zip(("min", "q05", "median"), np.quantile(cap.radius, q),
                                 strict=True)),
        "worst_three_Nm": dict(zip(("min", "q05", "median"), np.quantile(worst, q),
                                   strict=True)),
        "best_three_Nm": dict(zip(("min", "q05", "median"), np.quantile(best, q),
                                  strict=True)),
        "ratio_four_over_worst_three_median": float(np.median(cap.radius / worst)),
        "ratio_four_over_best_three_min": float(np.min(cap.radius / best)),
        "ratio_four_over_best_three_median": float(np.median(cap.radius / best)),
        "push_only_share": float(np.mean(np.all(s.null_direction(th) > 0, axis=-1))),
        "max_cond_angular_jacobian": float(np.max(np.divide(*sv[:, [0, -1]].T))),
    }


def _vec(v, fmt="{:7.1f}") -> str:
    return "(" + ", ".join(fmt.format(float(x)) for x in np.atleast_1d(v)) + ")"


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python benchmarks/statics_example.py",
                                 description=__doc__)
    ap.add_argument("--mass", type=float, default=2.0, help="arm mass (kg)")
    ap.add_argument("--distance", type=float, default=0.3,
                    help="distance of the mass from the centre along the body x axis (m)")
    ap.add_argument("--limit", type=float, default=400.0, help="symmetric limits +-F (N)")
    ap.add_argument("--push", nargs=2, type=float, default=(20.0, 400.0),
                    metavar=("FMIN", "FMAX"), help="push-only limits (N)")
    ap.add_argument("-n", type=int, default=20_000, help="poses of the workspace summary")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--json", metavar="FILE", help="also write the numbers as JSON")
    args = ap.parse_args(argv)
    s = Shoulder.paper()
    rows = pose_rows(s, args.mass, args.distance, args.limit, tuple(args.push))
    summary = workspace_summary(s, args.limit, args.n, args.seed)
    L, (p0, p1) = args.limit, args.push
    print(f"{args.mass:g} kg at {args.distance:g} m along the body x axis, gravity -z (base), "
          f"g = {GRAVITY} m/s^2; paper coefficients; forces in N, + = the leg pushes")
    for r in rows:
        print(f"\ntheta = {_vec(r['theta_deg'], '{:g}')} deg   torque = "
              f"{_vec(r['torque_Nm'], '{:.3f}')} N m   n = {_vec(r['n'], '{:.3f}')}")
        print(f"  minimum norm, no preload   f = {_vec(r['min_norm_N'])}  "
              f"peak {r['min_norm_peak_N']:.1f}")
        print(f"  +-{L:g} N, best preload {float(r['best_preload_N']):6.1f}  f = "
              f"{_vec(r['best_forces_N'])}  peak {float(r['best_peak_N']):.1f}")
        lo, hi = (float(v) for v in r["push_interval_N"])
        what = (f"preload {float(r['push_preload_N']):.1f}  f = {_vec(r['push_forces_N'])}"
                if r["push_status"] == "OK" else "no preload fits")
        print(f"  push-only [{p0:g}, {p1:g}] N: admissible preloads [{lo:.1f}, {hi:.1f}]: "
              f"{r['push_status']}, {what}")
        print(f"  capacity +-{L:g} N: {float(r['capacity_Nm']):.2f} N m in every direction, "
              f"per axis {_vec(r['capacity_per_axis_Nm'], '{:.2f}')}; three legs without leg "
              f"1, 2, 3, 4: {_vec(r['capacity_three_Nm'], '{:.2f}')}; push-only: "
              f"{float(r['capacity_push_Nm']):.2f} N m (three legs: 0)")
    w = summary
    print(f"\nworkspace |theta_i| <= {np.degrees(s.half_range):.0f} deg, {w['n_poses']} "
          f"random poses (seed {w['seed']}), limits +-{L:g} N, capacity in N m "
          "(min / 5 % / median):")
    for key, label in (("four_legs_Nm", "four legs"), ("best_three_Nm", "best three"),
                       ("worst_three_Nm", "worst three")):
        v = w[key]
        print(f"  {label:12s} {v['min']:.3g} / {v['q05']:.3g} / {v['median']:.3g}")
    print(f"  four legs / worst three: median x{w['ratio_four_over_worst_three_median']:.3g}; "
          f"four legs / best three: min x{w['ratio_four_over_best_three_min']:.4f}, median "
          f"x{w['ratio_four_over_best_three_median']:.3g}")
    print(f"  push-only preload possible (every n_i > 0) at {100 * w['push_only_share']:.1f} % "
          f"of the poses; max cond J (four legs) {w['max_cond_angular_jacobian']:.3g}")
    if args.json:
        from shoulder_sym.cli.app import json_ready

        with open(args.json, "w") as fh:
            json.dump(json_ready({"schema": "shoulder-sym/statics-example/1", "poses": rows,
                              "workspace": summary}), fh, indent=2)
    return 0


if __name__ == "__main__":
    sys.exit(main())
