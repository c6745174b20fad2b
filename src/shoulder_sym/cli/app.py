"""The ``shoulder-sym`` command line (also ``python -m shoulder_sym``); see docs/cli.md.

Exit status: 0 success; 1 forward kinematics returned a non-OK status (``fk``) or another
library error; 2 bad arguments (argparse, or an InputError/GeometryError from the library);
130 interrupted (Ctrl-C).
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
from pathlib import Path

import numpy as np

from shoulder_sym._version import __version__
from shoulder_sym.cli import batch
from shoulder_sym.cli.options import (
    finite_float,
    int_at_least,
    json_option,
    non_negative_float,
    positive_float,
)
from shoulder_sym.errors import InputError, ShoulderError
from shoulder_sym.kinematics import workspace
from shoulder_sym.kinematics.shoulder import DEFAULT_SIGMA, METHODS, Shoulder
from shoulder_sym.model.geometry import Coefficients, Geometry, geometry_from_coefficients
from shoulder_sym.status import Status

PROG = "shoulder-sym"
#: A workspace scan larger than this many poses is refused (the library's bound).
MAX_SCAN_POSES = workspace.MAX_SCAN_POSES
#: A study of more samples than this is refused.
MAX_STUDY_SAMPLES = 100_000


class UsageError(Exception):
    """A bad argument found after parsing: one line on stderr, exit 2."""


# --------------------------------------------------------------------------- argument types


_count = int_at_least(2)
_seed = int_at_least(0)


# --------------------------------------------------------------------------- parser


class _Parser(argparse.ArgumentParser):
    """argparse with a one-line error message (exit status 2)."""

    def error(self, message):
        self.exit(2, f"{self.prog}: error: {message} (see '{self.prog} --help')\n")


class _Formatter(argparse.ArgumentDefaultsHelpFormatter):
    """Shows defaults, except the uninformative None and False."""

    def _get_help_string(self, action):
        if action.default is None or action.default is False:
            return action.help
        return super()._get_help_string(action)


def _model_options(p: argparse.ArgumentParser) -> None:
    g = p.add_argument_group("model (default: the paper's coefficients A-G)")
    m = g.add_mutually_exclusive_group()
    m.add_argument("--geometry", nargs=5, type=finite_float, metavar=("LB", "LP", "LD", "LK",
                                                                  "ALPHA_DEG"),
                   help="geometry of paper Fig 2: lengths in m, alpha in degrees")
    m.add_argument("--coefficients", nargs=7, type=finite_float,
                   metavar=("A", "B", "C", "D", "E", "F", "G"),
                   help="eq 8 coefficients A-G in m^2")
    m.add_argument("--model", metavar="ROBOT.json",
                   help="a general leg model: the LegModel JSON 'calibrate --out' writes "
                        "(not with study)")


def build_parser() -> argparse.ArgumentParser:
    from shoulder_sym.study.experiment import (
        DEFAULT_SWEEP_SIGMAS,
        DEFAULT_SWEEP_SLOW_SAMPLES,
        TRAJECTORIES,
    )
    from shoulder_sym.study.experiment import METHODS as STUDY_METHODS

    fmt = _Formatter
    p = _Parser(
        prog=PROG, formatter_class=fmt,
        description="Kinematics of the actuator-redundant hydraulic shoulder (3-DOF spherical "
                    "parallel manipulator, four legs). Angles theta = (theta_x, theta_y, "
                    "theta_z), S = Rz Ry Rx; leg lengths rho_1..rho_4 in m.",
        epilog="Negative numbers in exponent form (-1e-3) must follow '--'.")
    p.add_argument("--version", action="version", version=f"%(prog)s {__version__}")
    sub = p.add_subparsers(dest="command", metavar="COMMAND", required=True)

    s = sub.add_parser("ik", formatter_class=fmt, help="inverse kinematics: angles -> legs",
                       description="Leg lengths rho (m) of an orientation (eq 8).")
    for name in ("THX", "THY", "THZ"):
        s.add_argument(name, type=finite_float, nargs="?",
                       help=f"theta_{name[-1].lower()} (rad, or degrees with --deg)")
    s.add_argument("--deg", action="store_true", help="angles are in degrees")
    _batch_options(s, "ANGLES.csv", "LEGS.csv")
    _model_options(s)
    json_option(s)

    s = sub.add_parser("fk", formatter_class=fmt, help="forward kinematics: legs -> angles",
                       description="Orientation of four leg lengths; exits 1 with a message on "
                                   "stderr when the status is not OK.")
    for i in range(1, 5):
        s.add_argument(f"R{i}", type=finite_float, nargs="?", help=f"leg length rho_{i} (m)")
    s.add_argument("--method", choices=METHODS, default="closed", help="FK method")
    s.add_argument("--refine", action="store_true",
                   help="polish with Gauss-Newton on the four legs (maximum likelihood)")
    s.add_argument("--sigma", type=positive_float, default=DEFAULT_SIGMA,
                   help="leg noise level (m); |redundancy| > 6 sigma flags INCONSISTENT")
    s.add_argument("--theta0", nargs=3, type=finite_float, metavar=("THX", "THY", "THZ"),
                   help="initial guess of the iterative methods (default home 0 0 0); "
                        "degrees with --deg")
    s.add_argument("--half-range", type=positive_float, default=30.0, metavar="DEG",
                   help="declared workspace |theta_i| <= DEG; poses outside are flagged")
    s.add_argument("--workspace", type=positive_float, dest="half_range",
                   help=argparse.SUPPRESS)  # the old name of --half-range, kept as an alias
    s.add_argument("--deg", action="store_true", help="print (and read --theta0) in degrees")
    _batch_options(s, "LEGS.csv", "ANGLES.csv")
    _model_options(s)
    json_option(s)

    s = sub.add_parser(
        "study", formatter_class=fmt, help="the paper's simulation study (section 5)",
        description="Trajectory -> IK -> (noise) -> every FK method: Table 1 beside the "
                    "paper's, wrong-branch and flagged shares, time per solve, and a noise "
                    "sweep against the Cramer-Rao bound.")
    s.add_argument("--method", nargs="+", action="extend", choices=list(STUDY_METHODS),
                   metavar="M", help=f"methods to run (default all): {', '.join(STUDY_METHODS)}")
    s.add_argument("--trajectory", choices=list(TRAJECTORIES), default="via",
                   help="via: the default via-point trajectory; cubic: one paper-style cubic")
    s.add_argument("--period", type=positive_float, metavar="S",
                   help="sample period (s); default 201 samples (0.05 s via, 0.025 s cubic), "
                        "as the paper's about 200")
    s.add_argument("--noise", type=non_negative_float, default=0.0, metavar="SIGMA",
                   help="i.i.d. Gaussian leg noise sigma (m) for Table 1")
    s.add_argument("--seed", type=_seed, default=0, metavar="N", help="noise seed")
    s.add_argument("--no-sweep", action="store_true", help="skip the noise sweep")
    s.add_argument("--sweep-sigmas", nargs="+", type=positive_float, metavar="S",
                   default=list(DEFAULT_SWEEP_SIGMAS), help="noise levels of the sweep (m)")
    s.add_argument("--sweep-slow-samples", type=_count, default=DEFAULT_SWEEP_SLOW_SAMPLES,
                   metavar="N",
                   help="samples the slow (quasi-closed) methods see per sweep level")
    s.add_argument("--plot", metavar="DIR",
                   help="write the figures (PNG) into DIR (needs matplotlib)")
    _model_options(s)
    json_option(s)

    s = sub.add_parser(
        "coefficients", formatter_class=fmt, help="eq 8 coefficients A-G of a geometry",
        description="A-G of --geometry; otherwise the paper's A-G (or --coefficients) and "
                    "the geometries identified from them, with their residuals.")
    _model_options(s)
    s.add_argument("--starts", type=_count, default=64, metavar="N",
                   help="random starts of the geometry identification")
    json_option(s)

    s = sub.add_parser(
        "workspace", formatter_class=fmt, help="scan the workspace's conditioning",
        description="Grid scan of |theta_i| <= half range: conditioning of the legs and of "
                    "the closed form, and its round-trip error.")
    s.add_argument("--half-range", type=positive_float, default=60.0, metavar="DEG",
                   help="scan |theta_i| <= DEG")
    s.add_argument("--step", type=positive_float, default=3.0, metavar="DEG", help="grid step")
    _workspace_map_options(s)
    _model_options(s)
    json_option(s)
    from shoulder_sym.cli.calibration import add_parsers  # calibrate, calibration-study
    add_parsers(sub, fmt)
    from shoulder_sym.cli.draw import add_parser as add_draw

    add_draw(sub, fmt)
    from shoulder_sym.cli.monitor import add_parser as add_monitor

    add_monitor(sub, fmt)
    return p


def _batch_options(p: argparse.ArgumentParser, source: str, target: str) -> None:
    g = p.add_argument_group("batch files (instead of one sample; see docs/cli.md)")
    g.add_argument("--input", metavar=source,
                   help="one sample per row: CSV (optional header), .npy, or '-' for stdin")
    g.add_argument("--output", metavar=target,
                   help="CSV with a header (default '-': stdout), .npy" +
                        (" or .npz" if target == "ANGLES.csv" else ""))


def _workspace_map_options(p: argparse.ArgumentParser) -> None:
    """``workspace --map ...``: 2-D statics maps on a slice (shoulder_sym.statics.maps)."""
    from shoulder_sym.statics.maps import DEFAULT_LEG_STIFFNESS, DEFAULT_LIMITS, KINDS

    g = p.add_argument_group("statics maps (instead of the scan)")
    g.add_argument("--map", choices=KINDS, metavar="KIND",
                   help=f"map one of {', '.join(KINDS)} over a 2-D slice, four legs against "
                        "the worst three (see shoulder_sym.statics.maps)")
    g.add_argument("--slice", default="theta_z=0", metavar="ANGLE=DEG",
                   help="the fixed angle of the map, e.g. theta_z=0 or theta_x=10")
    g.add_argument("--plot", metavar="FILE", help="write the map as PNG (needs matplotlib)")
    g.add_argument("--limits", nargs=2, type=finite_float, default=list(DEFAULT_LIMITS),
                   metavar=("FMIN", "FMAX"), help="leg force limits (N) for --map capacity")
    g.add_argument("--leg-stiffness", type=positive_float, default=DEFAULT_LEG_STIFFNESS,
                   metavar="K", help="leg stiffness (N/m) for --map stiffness")


# --------------------------------------------------------------------------- helpers


def _model(args) -> tuple[Coefficients, Geometry | None, str]:
    if getattr(args, "model", None) is not None:
        raise UsageError(f"--model (a general leg model) does not work with {args.command}; "
                         f"{args.command} needs the symmetric model (--geometry or "
                         "--coefficients)")
    if args.geometry is not None:
        lb, lp, ld, lk, alpha = args.geometry
        geom = Geometry(lb, lp, ld, lk, math.radians(alpha))
        return geom.coefficients(), geom, "geometry"
    if args.coefficients is not None:
        return Coefficients(*args.coefficients), None, "coefficients"
    return Coefficients.paper(), None, "paper"


def _any_model(args, half_range: float | None = None) -> tuple[Shoulder, dict]:
    """(Shoulder of --model ROBOT.json, --geometry, --coefficients or the paper's A-G, its
    JSON "model" object); half_range (rad) None: the Shoulder's default."""
    kw = {} if half_range is None else {"half_range": half_range}
    if getattr(args, "model", None) is not None:
        model = batch.load_model(args.model)
        return Shoulder.from_legs(model, **kw), batch.model_dict(args.model, model)
    coef, geom, source = _model(args)
    return Shoulder(coef, **kw), _model_dict(coef, geom, source)


def _geometry_dict(g: Geometry) -> dict:
    return {"lb_m": g.lb, "lp_m": g.lp, "ld_m": g.ld, "lk_m": g.lk,
            "alpha_deg": math.degrees(g.alpha)}


def _abc(values) -> dict:
    """{"A": .., ..., "G": ..} from seven coefficients (m^2)."""
    return dict(zip("ABCDEFG", values, strict=True))


def _model_dict(coef: Coefficients, geom: Geometry | None, source: str) -> dict:
    return {"source": source, "coefficients_m2": _abc(coef.as_tuple()),
            "geometry": None if geom is None else _geometry_dict(geom)}


def json_ready(x):
    """JSON-safe: numpy to Python, NaN and infinities to None."""
    if isinstance(x, dict):
        return {str(k): json_ready(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [json_ready(v) for v in x]
    if isinstance(x, np.ndarray):
        return json_ready(x.tolist())
    if isinstance(x, (np.bool_, bool)):
        return bool(x)
    if isinstance(x, (np.integer, int)):
        return int(x)
    if isinstance(x, (np.floating, float)):
        return float(x) if math.isfinite(x) else None
    return x


class _Output:
    """Text goes to stdout, unless the JSON does (``--json -``): then text goes to stderr."""

    def __init__(self, args):
        self.json_target = getattr(args, "json", None)
        self.text = sys.stderr if self.json_target == "-" else sys.stdout

    def print(self, *a) -> None:
        print(*a, file=self.text)

    def write_json(self, schema: str, payload: dict) -> None:
        if self.json_target is None:
            return
        data = json_ready({"schema": f"{PROG}/{schema}/1", "version": __version__, **payload})
        text = json.dumps(data, indent=2, allow_nan=False) + "\n"
        if self.json_target == "-":
            sys.stdout.write(text)
        else:
            try:
                Path(self.json_target).write_text(text)
            except OSError as exc:
                raise UsageError(f"cannot write --json {self.json_target}: "
                                 f"{exc.strerror}") from None
            self.print(f"wrote {self.json_target}")


class _Progress:
    """A simple counter on stderr: rewritten in place on a terminal, one line per task
    otherwise."""

    def __init__(self, stream=None):
        self.stream = stream or sys.stderr
        self.tty = bool(getattr(self.stream, "isatty", lambda: False)())
        self.open = False

    def __call__(self, label: str, done: int, total: int) -> None:
        if self.tty:
            self.stream.write(f"\r\033[K[{done}/{total}] {label}")
            self.open = True
            if done == total:
                self.stream.write("\n")
                self.open = False
        elif done == total:
            self.stream.write(f"[{done}/{total}] {label}\n")
        self.stream.flush()

    def close(self) -> None:
        if self.open:
            self.stream.write("\n")
            self.open = False


def _fmt(v: float, deg: bool = False) -> str:
    return f"{math.degrees(v) if deg else v:.12g}"


# --------------------------------------------------------------------------- commands


def cmd_ik(args, out: _Output) -> int:
    theta = [args.THX, args.THY, args.THZ]
    shoulder, model = _shoulder(args, theta, math.pi / 6)
    if args.input is not None:
        return batch.run_ik(args, shoulder)
    th = np.radians(theta) if args.deg else np.array(theta, dtype=float)
    rho = shoulder.ik(th)
    unit = "deg" if args.deg else "rad"
    out.print("theta = " + ", ".join(_fmt(v) for v in theta) + f" {unit}")
    for i, r in enumerate(rho, 1):
        out.print(f"rho_{i} = {_fmt(r)} m")
    out.write_json("ik", {"model": model, "theta_rad": th,
                          "theta_deg": theta if args.deg else np.degrees(th), "rho_m": rho})
    return 0


def _shoulder(args, values: list, half_range: float):
    """(Shoulder or the general model's shoulder, its JSON "model" object); UsageError
    unless exactly one of the positional sample or --input is given."""
    given = [v is not None for v in values]
    if args.input is None and not all(given):
        raise UsageError(f"{args.command} needs {len(values)} numbers or --input FILE")
    if args.input is not None and any(given):
        raise UsageError(f"{args.command}: give the sample on the command line or --input, "
                         "not both")
    if args.output is not None and args.input is None:
        raise UsageError(f"{args.command}: --output goes with --input")
    if args.input is not None and args.json is not None:
        raise UsageError(f"{args.command}: --json reports one sample; with --input the "
                         "results go to --output (CSV, .npy or .npz)")
    return _any_model(args, half_range)


def cmd_fk(args, out: _Output) -> int:
    from shoulder_sym.kinematics import forward

    values = [args.R1, args.R2, args.R3, args.R4]
    sh, model = _shoulder(args, values, math.radians(args.half_range))
    theta0 = None
    if args.theta0 is not None:
        theta0 = np.radians(args.theta0) if args.deg else np.array(args.theta0, dtype=float)
    kw = {"method": args.method, "theta0": theta0, "refine": args.refine, "sigma": args.sigma}
    if args.input is not None:
        return batch.run_fk(args, sh, kw)
    rho = np.array(values, dtype=float)
    res = sh.fk(rho, errors="status", **kw)
    code = Status(int(res.status))
    unit = "deg" if args.deg else "rad"
    raw = res.raw_theta
    raw_res = raw_red = math.nan
    if np.all(np.isfinite(raw)) and np.all(rho > 0) and args.model is None:
        raw_res, raw_red = (float(v) for v in forward.leg_check(sh.coefficient_tuple, rho,
                                                                 raw)[:2])
    out.print(f"method = {res.method}{' + refine' if args.refine else ''}")
    out.print("theta = " + ", ".join(_fmt(v, args.deg) for v in res.theta) + f" {unit}")
    out.print(f"status = {code.name} ({code.reason})")
    out.print(f"residual = {_fmt(float(res.residual))} m (RMS over the legs)")
    out.print(f"redundancy = {_fmt(float(res.redundancy))} m (consistency residual)")
    out.write_json("fk", {
        "model": model,
        "input": {"rho_m": rho, "method": args.method, "refine": args.refine,
                  "sigma_m": args.sigma, "theta0_rad": theta0,
                  "workspace_half_range_deg": args.half_range},
        "ok": code == Status.OK, "status": int(code), "status_name": code.name,
        "status_reason": code.reason, "theta_rad": res.theta,
        "theta_deg": np.degrees(res.theta), "residual_m": float(res.residual),
        "redundancy_m": float(res.redundancy), "raw_theta_rad": raw,
        "raw_residual_m": raw_res, "raw_redundancy_m": raw_red,
    })
    if code != Status.OK:
        solver = ", ".join(_fmt(v, args.deg) for v in raw)
        print(f"{PROG}: fk: {code.name}: {code.reason} (the solver returned {solver} {unit}, "
              f"redundancy {raw_red:.3g} m; no pose is reported)", file=sys.stderr)
        return 1
    return 0


def cmd_study(args, out: _Output) -> int:
    from shoulder_sym.study import experiment as study

    coef, geom, source = _model(args)
    sh = Shoulder(coef)
    if args.period is not None:
        n = study.make_trajectory(args.trajectory).t
        if (n[-1] - n[0]) / args.period > MAX_STUDY_SAMPLES:
            raise UsageError(f"--period {args.period:g} s gives more than {MAX_STUDY_SAMPLES} "
                             "samples; expected a larger period")
    plots = None
    if args.plot is not None:
        from shoulder_sym.study import plots as plots_mod

        plots = plots_mod if plots_mod.available() else None
    progress = _Progress()
    try:
        res = study.run_study(sh, args.method, args.trajectory, args.noise, args.seed,
                              args.period, not args.no_sweep, args.sweep_sigmas,
                              args.sweep_slow_samples, progress)
    finally:
        progress.close()
    out.print(study.format_report(res))
    figures = []
    if args.plot is not None:
        if plots is None:
            out.print(f"figures: matplotlib is not installed; no plots written to {args.plot}. "
                      "Get them with: pip install 'shoulder-sym[plot]'")
        else:
            try:
                figures = [str(f) for f in plots.plot_study(res, args.plot)]
            except OSError as exc:
                raise UsageError(f"cannot write figures to {args.plot}: {exc}") from None
            out.print("figures: " + ", ".join(figures))
    out.write_json("study", {"model": _model_dict(coef, geom, source), **res.as_dict(),
                             "figures": figures})
    return 0


def cmd_coefficients(args, out: _Output) -> int:
    if args.model is not None:  # the nearest symmetric model's A-G
        shoulder, model_json = _any_model(args)
        coef, geom = shoulder.coefficients, None
        out.print(f"coefficients (m^2) of the symmetric model nearest to {args.model} "
                  "(legmodel_nearest_coefficients)")
    else:
        coef, geom, source = _model(args)
        model_json = _model_dict(coef, geom, source)
        out.print(f"coefficients (m^2) of the {source}" + (
            ": " + ", ".join(f"{k} = {_fmt(v)}" for k, v in _geometry_dict(geom).items())
            if geom is not None else ""))
    for k, v in _abc(coef.as_tuple()).items():
        out.print(f"  {k} = {v:.10g}")
    identified = None
    if geom is None:
        identified = []
        out.print("geometries identified from A-G (geometry_from_coefficients; residual = RMS "
                  "relative misfit of A-G):")
        for g, r in geometry_from_coefficients(coef, starts=args.starts):
            d = _geometry_dict(g)
            back = g.coefficients().as_tuple()
            identified.append({**d, "residual": r, "coefficients_m2": _abc(back)})
            out.print("  " + ", ".join(f"{k} = {v:.6g}" for k, v in d.items())
                      + f"; residual {r:.3g}")
    out.write_json("coefficients", {"model": model_json,
                                    "coefficients_m2": _abc(coef.as_tuple()),
                                    "identified_geometries": identified})
    return 0


def cmd_workspace(args, out: _Output) -> int:
    if args.map is not None:
        return cmd_workspace_map(args, out)
    shoulder, model_json = _any_model(args)
    poses = workspace.grid_size(args.half_range, args.step)
    if poses > MAX_SCAN_POSES:
        raise UsageError(f"--half-range {args.half_range:g} with --step {args.step:g} gives "
                         f"{poses} poses; expected at most {MAX_SCAN_POSES} (larger step)")
    print(f"scanning {poses} poses ...", file=sys.stderr)
    w = shoulder.workspace_scan(math.radians(args.half_range), math.radians(args.step))

    def pose(p) -> str:
        return "(" + ", ".join(f"{v:.4g}" for v in np.degrees(p)) + ") deg"

    t = w.thresholds
    out.print(f"workspace |theta_i| <= {args.half_range:g} deg, step {args.step:g} deg: "
              f"{w.n_poses} poses")
    out.print(f"min rcond(J^T J)    = {w.min_rcond:.4g} at {pose(w.min_rcond_pose)}")
    out.print(f"max cond J          = {w.max_cond_j:.4g}")
    out.print(f"min |det M|         = {w.min_abs_det:.4g} at {pose(w.min_abs_det_pose)}")
    out.print(f"max round-trip err  = {w.max_roundtrip_error:.4g} rad at "
              f"{pose(w.max_roundtrip_pose)}")
    out.print(f"flagged poses: rcond < {t['rcond']:g}: {len(w.flagged['rcond'])}; "
              f"|det| < {t['det']:g}: {len(w.flagged['det'])}; "
              f"round-trip error > {t['error']:g} rad: {len(w.flagged['error'])}")
    out.write_json("workspace", {
        "model": model_json, "half_range_deg": args.half_range,
        "step_deg": args.step, "n_poses": w.n_poses,
        "min_rcond": {"value": w.min_rcond, "pose_deg": np.degrees(w.min_rcond_pose)},
        "max_cond_j": w.max_cond_j,
        "min_abs_det": {"value": w.min_abs_det, "pose_deg": np.degrees(w.min_abs_det_pose)},
        "max_roundtrip_error_rad": {"value": w.max_roundtrip_error,
                                    "pose_deg": np.degrees(w.max_roundtrip_pose)},
        "thresholds": {"rcond": t["rcond"], "det": t["det"], "error_rad": t["error"]},
        "flagged_counts": {k: len(v) for k, v in w.flagged.items()},
        "flagged_poses_deg": {k: np.degrees(v) for k, v in w.flagged.items()},
    })
    return 0


def _parse_slice(text: str) -> tuple[int, float]:
    """'theta_z=0' -> (2, 0.0 rad); UsageError otherwise."""
    from shoulder_sym.statics.maps import ANGLE_NAMES

    name, sep, value = text.partition("=")
    name = name.strip()
    if name in ("x", "y", "z"):
        name = "theta_" + name
    try:
        deg = float(value)
    except ValueError:
        deg = math.nan
    if not sep or name not in ANGLE_NAMES or not math.isfinite(deg):
        raise UsageError(f"--slice must be ANGLE=DEG with ANGLE one of {', '.join(ANGLE_NAMES)}"
                         f" and a finite DEG; got {text!r}")
    return ANGLE_NAMES.index(name), math.radians(deg)


def cmd_workspace_map(args, out: _Output) -> int:
    from shoulder_sym.statics.maps import ANGLE_NAMES, compute_map, plot_map
    from shoulder_sym.study import plots

    shoulder, model_json = _any_model(args)
    axis, value = _parse_slice(args.slice)
    n_axis = 2 * int(math.floor(args.half_range / args.step + 1e-9)) + 1
    if n_axis**2 > MAX_SCAN_POSES:
        raise UsageError(f"--half-range {args.half_range:g} with --step {args.step:g} gives "
                         f"{n_axis**2} poses; expected at most {MAX_SCAN_POSES} (larger step)")
    if abs(math.degrees(value)) > args.half_range:
        raise UsageError(f"--slice {args.slice}: the value must lie in the scanned range "
                         f"+-{args.half_range:g} deg (--half-range)")
    if args.plot:
        if not plots.available():
            raise UsageError(f"--plot needs matplotlib: {plots.INSTALL_HINT}")
        target = Path(args.plot)
        if target.suffix.lower() != ".png":
            raise UsageError(f"--plot {args.plot}: the map is written as PNG; give a file name "
                             "ending in .png")
        if not target.parent.is_dir():
            raise UsageError(f"--plot {args.plot}: directory {str(target.parent)!r} does not "
                             "exist")
    m = compute_map(shoulder, args.map, axis, value, math.radians(args.half_range),
                    math.radians(args.step), limits=tuple(args.limits),
                    leg_stiffness=args.leg_stiffness)
    summary = m.summary()
    free = ", ".join(ANGLE_NAMES[k] for k in m.free_axes)
    unit = "dimensionless" if m.unit == "1" else m.unit
    out.print(f"map {args.map}: {m.label} ({unit}); slice {ANGLE_NAMES[axis]} = "
              f"{math.degrees(value):g} deg, {free} in +-{args.half_range:g} deg, step "
              f"{args.step:g} deg: {m.four.size} poses")
    for key, stats in summary.items():
        who, region = key.rsplit("_", 1) if not key.endswith("paper_box") else \
            (key[:-len("_paper_box")], "paper_box")
        where = "inside +-30 deg" if region == "paper_box" else "whole slice"
        out.print(f"  {who.replace('_', ' '):11s} {where:15s} min {stats['min']:.4g}  "
                  f"median {stats['median']:.4g}  max {stats['max']:.4g}")
    if args.plot:
        try:
            plot_map(m, args.plot)
        except OSError as exc:
            raise UsageError(f"--plot: cannot write {args.plot}: {exc}") from None
        out.print(f"wrote {args.plot}")
    out.write_json("workspace-map", {
        "model": model_json, "kind": args.map, "label": m.label,
        "unit": m.unit, "slice": {"angle": ANGLE_NAMES[axis], "deg": math.degrees(value)},
        "axes": [ANGLE_NAMES[k] for k in m.free_axes], "half_range_deg": args.half_range,
        "step_deg": args.step, "grid_deg": np.degrees(m.first), "params": m.params,
        "summary": summary, "four_legs": m.four,
        "worst_three": None if m.three is None else m.three,
    })
    return 0
def cmd_calibrate(args, out: _Output) -> int:
    from shoulder_sym.cli.calibration import run_calibrate

    return run_calibrate(args, out)


def cmd_monitor(args, out: _Output) -> int:
    from shoulder_sym.cli.monitor import run_monitor

    return run_monitor(args, out)


def cmd_calibration_study(args, out: _Output) -> int:
    from shoulder_sym.cli.calibration import run_study

    return run_study(args, out, _Progress)


def cmd_draw(args, out: _Output) -> int:
    from shoulder_sym.cli.draw import run_draw

    return run_draw(args, out)


COMMANDS = {"ik": cmd_ik, "fk": cmd_fk, "study": cmd_study, "coefficients": cmd_coefficients,
            "workspace": cmd_workspace, "calibrate": cmd_calibrate,
            "calibration-study": cmd_calibration_study, "draw": cmd_draw,
            "monitor": cmd_monitor}


def main(argv=None) -> int:
    """Run the command line with ``argv`` (default ``sys.argv[1:]``); returns the exit status."""
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
    except SystemExit as exc:  # --help, --version (0) and usage errors (2)
        return int(exc.code or 0)
    try:
        return COMMANDS[args.command](args, _Output(args))
    except KeyboardInterrupt:
        print(f"{PROG}: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:  # the reader of stdout stopped early (| head): no traceback
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 1
    except (InputError, UsageError) as exc:
        print(f"{PROG} {args.command}: error: {_one_line(exc)}", file=sys.stderr)
        return 2
    except ShoulderError as exc:
        print(f"{PROG} {args.command}: {_one_line(exc)}", file=sys.stderr)
        return 1


def _one_line(exc: Exception) -> str:
    return " ".join(str(exc).split())
