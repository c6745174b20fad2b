"""``shoulder-sym calibrate`` and ``shoulder-sym calibration-study`` (see cli.py).

calibrate FILE.csv: columns theta_x, theta_y, theta_z (rad, or degrees with --deg),
rho_1..rho_4 (m) -> calibration from measured poses; or rho_1..rho_4 only (or
--legs-only) -> self-calibration.  An optional header line is skipped.
"""

from __future__ import annotations

import math
import sys
from pathlib import Path

import numpy as np

from shoulder_sym.calibration import fit as cal
from shoulder_sym.cli import table
from shoulder_sym.cli.batch import load_model
from shoulder_sym.errors import InputError
from shoulder_sym.kinematics.legshoulder import GeneralLegs
from shoulder_sym.kinematics.shoulder import DEFAULT_SIGMA
from shoulder_sym.model.legmodel import PARAMETER_NAMES, LegModel


def add_parsers(sub, fmt) -> None:
    """Add the two subcommands to the ``shoulder-sym`` subparsers ``sub``."""
    from shoulder_sym.cli.options import (
        int_at_least,
        json_option,
        non_negative_float,
        positive_float,
    )

    positive, seed, json_option = positive_float, int_at_least(0), json_option
    s = sub.add_parser(
        "calibrate", formatter_class=fmt, help="calibrate the leg model from measurements",
        description="Identify the 28-parameter leg model (attachment points, sensor offsets) "
                    "from FILE.csv: rows theta_x, theta_y, theta_z, rho_1..rho_4 (poses "
                    "measured, >= 10 rows) or rho_1..rho_4 (legs only, self-calibration, "
                    ">= 50 rows). Angles in rad (--deg: degrees), lengths in m.")
    s.add_argument("file", metavar="FILE.csv", help="measurements, comma separated")
    s.add_argument("--nominal", "--model", default="paper", metavar="paper|MODEL.json",
                   help="starting model: the paper's symmetric one or a LegModel JSON")
    s.add_argument("--legs-only", action="store_true",
                   help="self-calibrate from the leg columns even if poses are given")
    s.add_argument("--sigma", type=positive, default=DEFAULT_SIGMA,
                   help="leg noise level (m)")
    s.add_argument("--sigma-theta", type=non_negative_float, default=0.0, metavar="RAD",
                   help="noise of the measured angles (rad; 0: exact poses)")
    s.add_argument("--deg", action="store_true", help="angles in the file are in degrees")
    s.add_argument("--out", metavar="MODEL.json", help="write the calibrated model (JSON)")
    s.add_argument("--plot", metavar="FILE.png",
                   help="figure: FK error of the nominal model over the workspace (taking "
                        "the calibrated one as the truth) and the calibrated model's "
                        "predicted FK error std (needs matplotlib)")
    json_option(s)

    s = sub.add_parser(
        "calibration-study", formatter_class=fmt,
        help="calibration on simulated robots (the README's figures)",
        description="Seeded simulated built robots: FK error of the nominal model, after "
                    "calibration from n measured poses (random and designed) and after "
                    "self-calibration from n leg readings, against the CRLB.")
    s.add_argument("--seed", type=seed, default=0, help="random seed")
    s.add_argument("--trials", type=int_at_least(1), default=3, help="simulated robots")
    s.add_argument("--sigma", type=positive, default=DEFAULT_SIGMA, help="leg noise (m)")
    s.add_argument("--attach", type=positive, default=1e-3,
                   help="attachment error std (m)")
    s.add_argument("--offset", type=positive, default=5e-4, help="sensor offset std (m)")
    s.add_argument("--quick", action="store_true", help="fewer pose counts (smoke test)")
    s.add_argument("--write-csv", metavar="FILE.csv",
                   help="also write 200 simulated measurements of robot 1 (the calibrate "
                        "command's input format) and its true model next to it")
    s.add_argument("--plot", metavar="DIR", help="write the figures (PNG) into DIR")
    json_option(s)


def read_csv(path: str, deg: bool) -> tuple[np.ndarray | None, np.ndarray]:
    """(theta (n, 3) rad or None, rho (n, 4) m) from a 7- or 4-column CSV (cli.table.read:
    a header line is skipped, an empty field is not a number)."""
    data, _ = table.read(path, widths=(7, 4), layouts="7 columns (theta_x, theta_y, theta_z, "
                         "rho_1..rho_4) or 4 (rho_1..rho_4)")
    if data.shape[1] == 4:
        return None, data
    theta = np.radians(data[:, :3]) if deg else data[:, :3]
    return theta, data[:, 3:]


def run_calibrate(args, out) -> int:
    theta, rho = read_csv(args.file, args.deg)
    nominal = load_model(args.nominal, "--nominal", paper=True)
    legs_only = args.legs_only or theta is None
    if legs_only:
        def tick(it: int, rms: float) -> None:
            print(f"self-calibration iteration {it}: RMS leg residual {rms:.4e} m",
                  file=sys.stderr, flush=True)

        c = cal.self_calibrate(rho, nominal, args.sigma, progress=tick)
        mode = "self-calibration from the legs alone"
    else:
        c = cal.calibrate(theta, rho, nominal, args.sigma, sigma_theta=args.sigma_theta)
        mode = "calibration from measured poses"
    x0, x = nominal.parameters, c.model.parameters
    out.print(f"{mode}: {rho.shape[0]} rows of {args.file}, sigma = {args.sigma:g} m")
    out.print(f"rank {c.rank} of 28" + (f" (gauge: {c.gauge})" if c.gauge else ""))
    out.print(f"RMS leg residual: nominal {c.rms_before:.4g} m -> calibrated "
              f"{c.rms_after:.4g} m; chi-square {c.chi2:.4g} for {c.dof} dof; "
              f"{c.iterations} iterations")
    if c.dropped.size:
        out.print(f"dropped {c.dropped.size} readings (data rows counted from 0): "
                  + ", ".join(f"{k} ({why})" for k, why in zip(c.dropped.tolist(),
                                                               c.dropped_reason, strict=True)))
    out.print("parameter     nominal (m)      calibrated (m)   change (mm)  std (mm)")
    for k, name in enumerate(PARAMETER_NAMES):
        out.print(f"  {name:4s}  {x0[k]:+.9f}    {x[k]:+.9f}    {(x[k] - x0[k]) * 1e3:+8.4f}"
                  f"   {c.std[k] * 1e3:8.4f}")
    if len(c.weak_std):
        out.print(f"weakly identified directions (singular value < {cal.WEAK_RELATIVE:g} of "
                  "the largest):")
        for line in c.describe_weak():
            out.print("  " + line)
    figures = []
    if args.plot is not None:
        figures.append(_plot(args.plot, nominal, c, out))
    if args.out is not None:
        try:
            Path(args.out).write_text(c.model.to_json() + "\n")
        except OSError as exc:
            raise InputError(f"cannot write --out {args.out}: {exc.strerror}") from None
        out.print(f"wrote {args.out}")
    out.write_json("calibrate", {
        "mode": "self_calibrate" if legs_only else "calibrate", "rows": rho.shape[0],
        "sigma_m": args.sigma, "rank": c.rank, "rms_before_m": c.rms_before,
        "rms_after_m": c.rms_after, "chi2": c.chi2, "dof": c.dof, "gauge": c.gauge,
        "sigma_theta_rad": c.sigma_theta, "dropped_rows": c.dropped,
        "dropped_reason": list(c.dropped_reason),
        "parameter_names": list(PARAMETER_NAMES), "nominal_m": x0, "calibrated_m": x,
        "std_m": c.std, "covariance_m2": c.covariance,
        "singular_values_relative": c.singular_values,
        "weak_directions": c.weak_directions, "weak_std_m": c.weak_std,
        "poses_rad": c.poses, "figures": figures})
    return 0


def _plot(path: str, nominal: LegModel, c, out) -> str:
    from shoulder_sym import figures as plots

    if not plots.available():
        out.print(f"figure: matplotlib is not installed; {path} not written "
                  f"({plots.INSTALL_HINT})")
        return ""
    from shoulder_sym.calibration.plots import plot_maps

    axis = np.linspace(-math.pi / 6, math.pi / 6, 41)
    grid = np.stack(np.meshgrid(axis, axis, [0.0], indexing="ij"), -1).reshape(-1, 3)
    wide = math.pi / 2
    rho = GeneralLegs(c.model, half_range=wide).ik(grid)
    before = np.linalg.norm(GeneralLegs(nominal, half_range=wide).fk(rho).raw_theta - grid,
                            axis=1)
    after = cal.predicted_fk_error(c.model, c.covariance, grid) * math.sqrt(3)
    try:
        f = plot_maps(axis, {"nominal model (calibrated taken as truth)": before.reshape(41, 41),
                             "calibrated: predicted 1-sigma error": after.reshape(41, 41)},
                      path, r"FK error over the workspace at $\theta_z = 0$")
    except OSError as exc:
        raise InputError(f"cannot write --plot {path}: {exc}") from None
    out.print(f"figure: {f}")
    return str(f)


def run_study(args, out, progress_cls) -> int:
    from shoulder_sym.calibration import study as cs

    kw = {}
    if args.quick:
        kw = {"poses": (10, 30, 100), "self_poses": (50, 200), "test_poses": 300,
              "identifiability_poses": (30,)}
    prog = progress_cls()
    try:
        res = cs.run(seed=args.seed, trials=args.trials, sigma=args.sigma, attach=args.attach,
                     offset=args.offset, progress=prog, **kw)
    finally:
        prog.close()
    out.print(cs.format_report(res))
    figures = []
    if args.plot is not None:
        from shoulder_sym import figures as plots

        if not plots.available():
            out.print(f"figures: matplotlib is not installed ({plots.INSTALL_HINT})")
        else:
            from shoulder_sym.calibration.plots import plot_study

            figures = [str(f) for f in plot_study(res, args.plot)]
            out.print("figures: " + ", ".join(figures))
    if args.write_csv is not None:
        _write_csv(args, out)
    out.write_json("calibration-study", {**res.as_dict(), "figures": figures})
    return 0


def _write_csv(args, out) -> None:
    from shoulder_sym.model.legmodel import perturbed

    rng = np.random.default_rng(args.seed)
    true = perturbed(LegModel.paper(), rng, args.attach, args.offset)
    theta, rho = cal.simulate(true, 200, rng, args.sigma)
    path = Path(args.write_csv)
    rows = ["theta_x,theta_y,theta_z,rho_1,rho_2,rho_3,rho_4"]
    rows += [",".join(repr(float(v)) for v in (*t, *r)) for t, r in zip(theta, rho,
                                                                         strict=True)]
    try:
        path.write_text("\n".join(rows) + "\n")
        truth = path.with_suffix(".true.json")
        truth.write_text(true.to_json() + "\n")
    except OSError as exc:
        raise InputError(f"cannot write --write-csv {path}: {exc.strerror}") from None
    print(f"wrote {path} and {truth}", file=sys.stderr)
