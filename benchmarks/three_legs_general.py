"""Three legs on a general model, numpy against C, per sample (docs/three_legs.md, "C").

The brief's robot: LegModel.paper() perturbed by N(0, (1 mm)^2) on the attachments and the
offsets (default_rng(3)); 10^4 poses uniform in +-30 deg, legs 1-3 (leg 4 excluded), leg
noise N(0, (10 um)^2), theta0 = truth + N(0, 0.02^2) rad and without theta0; the median of
5 runs of the whole batch per backend.  Run: ``.venv/bin/python benchmarks/three_legs_general.py``.
The same comparison is in ``make bench`` (rows fk_three_legs_general_numpy / _c, 2000
samples of its own 1 mm robot).
"""

import math
import time

import numpy as np

from shoulder_sym import LegModel, Shoulder
from shoulder_sym.model.legmodel import perturbed


def main(n: int = 10_000, repeats: int = 5) -> None:
    s = Shoulder(perturbed(LegModel.paper(), np.random.default_rng(3), 1e-3, 1e-3))
    rng = np.random.default_rng(5)
    th = rng.uniform(-math.pi / 6, math.pi / 6, (n, 3))
    rho = s.ik(th) + rng.normal(0.0, 1e-5, (n, 4))
    t0 = th + rng.normal(0.0, 0.02, th.shape)
    for guess, label in ((t0, "theta0 ~ N(truth, 0.02^2)"), (None, "no theta0")):
        per = {}
        for backend in ("numpy", "c"):
            times = []
            for _ in range(repeats):
                start = time.perf_counter()
                s.fk(rho, legs=(0, 1, 2), theta0=guess, sigma=1e-5, backend=backend)
                times.append(time.perf_counter() - start)
            per[backend] = float(np.median(times)) / n
        print(f"{label}: numpy {per['numpy'] * 1e6:.1f} us/sample, C {per['c'] * 1e6:.1f} "
              f"us/sample (x{per['numpy'] / per['c']:.1f})")


if __name__ == "__main__":
    main()
