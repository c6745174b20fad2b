"""FK on the general leg model (Shoulder.from_legs): error and speed, numpy and C.

Run: ``.venv/bin/python benchmarks/legmodel.py`` (about 30 s; ``--quick``: a smoke test).
Prints a markdown report: the max FK error over seeded poses uniform in |theta_i| <= 30 deg
with their exact leg lengths, for seeded perturbed robots (attachment errors N(0, e^2),
offsets N(0, (e/2)^2)); the difference from Shoulder.from_geometry on the symmetric model;
and the time per sample (median of the repeats after a warm-up) for both backends.
Speed is never asserted.
"""

from __future__ import annotations

import argparse
import json
import math
import time

import numpy as np

from shoulder_sym import Shoulder
from shoulder_sym.kinematics import cbackend
from shoulder_sym.model.geometry import Coefficients, geometry_from_coefficients
from shoulder_sym.model.legmodel import LegModel, perturbed

SEED = 20261214


def _median_time(fn, repeats: int) -> float:
    fn()
    ts = []
    for _ in range(repeats):
        t = time.perf_counter()
        fn()
        ts.append(time.perf_counter() - t)
    return float(np.median(ts))


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--json", metavar="FILE", help="also write the figures as JSON")
    args = ap.parse_args(argv)
    n = 2000 if args.quick else 20000
    robots = 2 if args.quick else 10
    repeats = 1 if args.quick else 5
    rng = np.random.default_rng(SEED)
    nominal = LegModel.paper()
    backends = ["numpy"] + (["c"] if cbackend.available() else [])
    out: dict = {"seed": SEED, "poses": n, "robots": robots, "errors": {}, "speed": {}}
    lines = [f"# General leg model FK (seed {SEED}, {n} poses in +-30 deg, exact legs)", "",
             "| attachment error | robots | backend | max error (rad) | all OK |",
             "|---|---|---|---|---|"]
    for e in (0.5e-3, 1e-3, 2e-3):
        for be in backends:
            worst, ok = 0.0, True
            r2 = np.random.default_rng(SEED + int(e * 1e6))
            for _ in range(robots):
                sh = Shoulder.from_legs(perturbed(nominal, r2, e, e / 2))
                th = r2.uniform(-math.pi / 6, math.pi / 6, (n, 3))
                res = sh.fk(sh.ik(th), backend=be)
                ok &= bool(res.ok.all())
                worst = max(worst, float(np.nanmax(np.abs(res.theta - th))))
            out["errors"][f"{e * 1e3:g}mm_{be}"] = {"max_error_rad": worst, "all_ok": ok}
            lines.append(f"| {e * 1e3:g} mm | {robots} | {be} | {worst:.2e} | {ok} |")
    geom = geometry_from_coefficients(Coefficients.paper())[0][0]
    sym, gen_ = Shoulder.from_geometry(geom), Shoulder.from_legs(LegModel.from_geometry(geom))
    th = rng.uniform(-math.pi / 6, math.pi / 6, (n, 3))
    rho = sym.ik(th)
    noisy = rho + rng.normal(0, 1e-5, rho.shape)
    d_exact = float(np.nanmax(np.abs(sym.fk(rho).theta - gen_.fk(rho).theta)))
    d_noisy = float(np.nanmax(np.abs(sym.fk(noisy, refine=True).raw_theta
                                     - gen_.fk(noisy).raw_theta)))
    out["symmetric"] = {"exact_vs_closed_rad": d_exact, "noisy_vs_refine_rad": d_noisy}
    lines += ["", f"Symmetric LegModel vs Shoulder.from_geometry: exact legs {d_exact:.2e} rad "
                  f"(vs closed form), noisy legs (sigma 10 um) {d_noisy:.2e} rad "
                  "(vs closed form + refine, both maximum likelihood)", "",
              "| path | n | backend | time per sample |", "|---|---|---|---|"]
    sh = Shoulder.from_legs(perturbed(nominal, rng, 1e-3, 5e-4))
    th = rng.uniform(-math.pi / 6, math.pi / 6, (100_000, 3))
    rho = sh.ik(th)
    for size in (1, 1000, 100_000):
        for be in backends:
            r = rho[0] if size == 1 else rho[:size]
            t = _median_time(lambda r=r, be=be: sh.fk(r, backend=be), repeats) / size
            out["speed"][f"fk_{be}_{size}"] = t
            lines.append(f"| Shoulder.from_legs(model).fk | {size} | {be} | {t * 1e6:.3g} us |")
        if size == 100_000:
            c = Shoulder.from_geometry(geom)
            t = _median_time(lambda c=c: c.fk(rho), repeats) / size
            out["speed"]["closed_numpy_100000"] = t
            lines.append(f"| Shoulder.from_geometry(g).fk (closed form, symmetric) | {size} | "
                         f"numpy | {t * 1e6:.3g} us |")
    print("\n".join(lines))
    if args.json:
        with open(args.json, "w") as f:
            json.dump(out, f, indent=2)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
