"""``shoulder-sym monitor LOG.csv``: the leg-sensor fault monitor over a log (see
shoulder_sym.faults.monitor).

LOG.csv: rows rho_1..rho_4 (m) or t, rho_1..rho_4 (t in s), in time order; an optional
header line is skipped; an empty field or "nan" is a dropout of that leg.
"""

from __future__ import annotations

import math

import numpy as np

from shoulder_sym.cli import table
from shoulder_sym.errors import InputError

COLUMNS = ("sample", "t_s", "alarm", "leg", "bias_m", "bias_std_m", "theta_x_rad",
           "theta_y_rad", "theta_z_rad", "status")


def add_parser(sub, fmt) -> None:
    from shoulder_sym.cli.options import json_option, positive_float
    from shoulder_sym.kinematics.shoulder import DEFAULT_SIGMA

    s = sub.add_parser(
        "monitor", formatter_class=fmt, help="leg-sensor fault monitor over a log",
        description="Detect, isolate, estimate and accommodate a leg sensor fault over a "
                    "log of leg readings: LOG.csv rows rho_1..rho_4 (m) or t, rho_1..rho_4; "
                    "an empty field or nan is a dropout. Prints the faults found (kind, "
                    "leg, onset, bias +- std); --out writes the per-sample table.")
    s.add_argument("file", metavar="LOG.csv", help="leg readings, comma separated")
    s.add_argument("--model", metavar="ROBOT.json",
                   help="calibrated leg model (LegModel JSON, as `calibrate --out` writes); "
                        "default the paper's symmetric model")
    s.add_argument("--sigma", type=positive_float, default=DEFAULT_SIGMA,
                   help="healthy leg noise std (m)")
    s.add_argument("--false-alarm-rate", type=positive_float, default=1e-6,
                   help="configured mean false alarms per healthy sample")
    s.add_argument("--out", metavar="TABLE.csv", help="write the per-sample table (CSV)")
    json_option(s)


def read_log(path: str) -> tuple[np.ndarray | None, np.ndarray]:
    """(t (T,) s or None, rho (T, 4) m) of a 4- or 5-column CSV log (cli.table.read: a
    header line is skipped, an empty field is a dropout: NaN)."""
    data, _ = table.read(path, widths=(4, 5), empty="nan",
                         layouts="4 columns (rho_1..rho_4) or 5 (t, rho_1..rho_4)")
    if data.shape[1] == 5:
        return data[:, 0], data[:, 1:]
    return None, data


def _shoulder(model: str | None):
    from shoulder_sym.cli.batch import load_model
    from shoulder_sym.kinematics.shoulder import Shoulder

    if model is None:
        return Shoulder.paper(), "paper"
    return Shoulder.from_legs(load_model(model)), model


def run_monitor(args, out) -> int:
    from shoulder_sym.faults.monitor import MonitorStatus, monitor

    t, rho = read_log(args.file)
    shoulder, name = _shoulder(args.model)
    res = monitor(shoulder, rho, args.sigma, false_alarm_rate=args.false_alarm_rate)
    T = rho.shape[0]
    when = (lambda k: f"sample {k} (t = {t[k]:g} s)") if t is not None else (
        lambda k: f"sample {k}")
    out.print(f"{args.file}: {T} samples, model {name}, sigma = {args.sigma:g} m, "
              f"configured false-alarm rate {args.false_alarm_rate:g} per sample")
    events = res.events()
    if not events:
        out.print("no fault: every sample consistent with healthy legs")
    for e in events:
        kinds = ", ".join(k.lower() for k in e["kinds"])
        line = f"fault ({kinds}) from {when(e['start'])} to {when(e['end'] - 1)}"
        if e["leg"] >= 0:
            line += f": leg {e['leg'] + 1}"
            if e["named_at"] is not None:
                line += f" named at {when(e['named_at'])}"
            if math.isfinite(e["bias"]):
                line += (f", bias {e['bias'] * 1e3:+.4f} +- {e['bias_std'] * 1e3:.4f} mm "
                         "(at the end of the episode)")
        else:
            line += ": leg not identified (the motion did not separate the legs' "\
                    "signatures, or the fault is not a bias)"
        out.print(line)
    counts = np.bincount(res.status, minlength=len(MonitorStatus))
    out.print("samples per status: " + ", ".join(
        f"{s.name.lower()} {counts[s]}" for s in MonitorStatus if counts[s]))
    if args.out is not None:
        tt = t if t is not None else np.full(T, np.nan)
        try:
            with open(args.out, "w") as fh:
                fh.write(",".join(COLUMNS) + "\n")
                for k in range(T):
                    leg = "" if res.leg[k] < 0 else str(res.leg[k] + 1)
                    vals = [str(k), repr(float(tt[k])), str(int(res.alarm[k])), leg,
                            repr(float(res.bias[k])), repr(float(res.bias_std[k])),
                            *(repr(float(v)) for v in res.theta[k]),
                            MonitorStatus(int(res.status[k])).name]
                    fh.write(",".join(vals) + "\n")
        except OSError as exc:
            raise InputError(f"cannot write --out {args.out}: {exc.strerror}") from None
        out.print(f"wrote {args.out} (leg 1-4, empty when none; bias NaN when none)")
    out.write_json("monitor", {"file": args.file, "samples": T, "sigma_m": args.sigma,
                               "model": name, "events": events,
                               "status_counts": {s.name: int(counts[s]) for s in
                                                 MonitorStatus}})
    return 0
