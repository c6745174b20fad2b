"""``shoulder-sym draw``: a 3-D figure of the mechanism at a pose (shoulder_sym.model.drawing).

The model (a LegModel JSON, e.g. the one ``calibrate --out`` writes) next to a reference
(default: the paper's symmetric model), so a calibrated model can be checked by eye.
"""

from __future__ import annotations

import math

import numpy as np

from shoulder_sym.cli.batch import load_model
from shoulder_sym.errors import InputError


def add_parser(sub, fmt) -> None:
    """Add ``draw`` to the ``shoulder-sym`` subparsers ``sub``."""
    from shoulder_sym.cli.options import finite_float, json_option, positive_float

    s = sub.add_parser(
        "draw", formatter_class=fmt, help="3-D figure of the mechanism at a pose",
        description="Draw the mechanism at a pose: base points a_i, moving points S p_i, the "
                    "legs coloured by their reading (or force), the base and moving frames "
                    "and the "
                    "rotation centre; the model next to a reference (default: the paper's "
                    "symmetric model), with how they differ. Needs matplotlib.")
    s.add_argument("--model", default="paper", metavar="paper|ROBOT.json",
                   help="the model to draw: a LegModel JSON (calibrate --out) or 'paper'")
    s.add_argument("--reference", default="paper", metavar="paper|none|MODEL.json",
                   help="drawn next to it ('none': the model alone)")
    s.add_argument("--pose", nargs=3, type=finite_float, default=[0.0, 0.0, 0.0],
                   metavar=("TX", "TY", "TZ"), help="theta_x theta_y theta_z in degrees")
    s.add_argument("--exaggerate", type=positive_float, default=1.0, metavar="K",
                   help="draw the model's points K times further from the reference's "
                        "(K >= 1; leg colours and printed numbers stay true)")
    s.add_argument("--color", "--colour", choices=("length", "force"), default="length",
                   help="colour the legs by their reading (length) or by their force (N) "
                        "holding --torque with --preload")
    s.add_argument("--torque", nargs=3, type=finite_float, default=[0.0, 0.0, 0.0],
                   metavar=("TX", "TY", "TZ"),
                   help="with --color force: torque (N m) about the centre, base frame")
    s.add_argument("--preload", type=finite_float, default=0.0, metavar="N",
                   help="with --color force: preload (N) along the legs' null direction")
    s.add_argument("--out", required=True, metavar="FILE.png", help="the figure to write")
    json_option(s)


def leg_forces(model, theta, torque, preload: float) -> np.ndarray:
    """(4,) leg forces (N, + = push) of the LegModel ``model`` at pose theta (3,) rad
    holding ``torque`` (3,) N m about the centre (base frame) with ``preload`` (N) along the
    null direction: Shoulder.leg_forces (min-norm + preload n); NaN where singular."""
    from shoulder_sym.kinematics.shoulder import Shoulder

    res = Shoulder.from_legs(model).leg_forces(theta, np.asarray(torque, dtype=float),
                                               preload=float(preload))
    return np.asarray(res.forces, dtype=float).reshape(4)


def run_draw(args, out) -> int:
    from shoulder_sym.figures import INSTALL_HINT, available
    from shoulder_sym.model import drawing

    if not available():
        raise InputError(f"draw needs matplotlib: {INSTALL_HINT}")
    if args.exaggerate < 1.0:
        raise InputError(f"--exaggerate must be >= 1; got {args.exaggerate:g}")
    model = load_model(args.model, "--model", paper=True)
    theta = np.radians(np.asarray(args.pose, dtype=float))
    models = [] if args.reference == "none" else [
        ("reference: symmetric (paper)" if args.reference == "paper"
         else f"reference: {args.reference}",
         load_model(args.reference, "--reference", paper=True))]
    models.append(("model: symmetric (paper)" if args.model == "paper"
                   else f"model: {args.model}", model))
    forces = None
    if args.color == "force":
        forces = [leg_forces(m, theta, args.torque, args.preload) for _, m in models]
    elif args.torque != [0.0, 0.0, 0.0] or args.preload != 0.0:
        raise InputError("--torque and --preload go with --color force")
    try:
        path = drawing.plot_mechanism(models, theta, args.out, exaggerate=args.exaggerate,
                                      forces=forces)
    except OSError as exc:
        raise InputError(f"--out: cannot write {args.out}: {exc.strerror}") from None
    pose = ", ".join(f"{v:g}" for v in args.pose)
    g = drawing.mechanism_points(model, theta)
    out.print(f"pose theta = ({pose}) deg")
    out.print("leg readings rho_1..rho_4: " + ", ".join(f"{v:.6f}" for v in g["legs"]) + " m")
    payload = {"pose_deg": list(args.pose), "model": args.model, "reference": args.reference,
               "legs_m": g["legs"], "figure": str(path), "exaggerate": args.exaggerate,
               "color": args.color}
    if forces is not None:
        out.print(f"leg forces f_1..f_4 (torque {', '.join(f'{v:g}' for v in args.torque)} "
                  f"N m, preload {args.preload:g} N): "
                  + ", ".join(f"{v:.6g}" for v in forces[-1]) + " N")
        payload.update({"torque_nm": list(args.torque), "preload_n": args.preload,
                        "forces_n": forces[-1]})
    if len(models) == 2:
        d = drawing.differences(models[0][1], model, theta)
        out.print(f"vs the reference: attachment points moved <= {1e3 * d['base_m']:.4g} mm "
                  f"(base), {1e3 * d['platform_m']:.4g} mm (moving), offsets <= "
                  f"{1e3 * d['offset_m']:.4g} mm; readings differ by "
                  + ", ".join(f"{1e3 * v:+.4g}" for v in d["legs_m"]) + " mm")
        payload["difference"] = d
    out.print(f"wrote {path}")
    out.write_json("draw", payload)
    return 0 if all(math.isfinite(v) for v in g["legs"]) else 1
