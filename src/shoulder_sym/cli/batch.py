"""Batch files for ``shoulder-sym fk`` / ``ik`` (``--input``, ``--output``) and the model
files of ``--model`` (the LegModel JSON that ``calibrate --out`` writes).

Input: CSV (comma separated; blank lines and ``#`` comments skipped; an optional header
line naming the columns, e.g. ``rho_1,rho_2,rho_3,rho_4`` or the ``theta_x,theta_y,theta_z``
of an fk output: other columns are then ignored), or ``.npy`` ((n, k) floats, or a
structured array with those field names); ``-`` reads CSV from stdin.  Errors name the
file's line (1-based, as an editor counts them) or the ``.npy`` row (0-based).

Output: CSV with a header line (floats as ``repr``: exact), ``.npy`` (ik: (n, 4) floats;
fk: a structured array theta_x, theta_y, theta_z, status (name), residual, redundancy),
``.npz`` (fk: every FKResult field, :meth:`FKResult.from_npz`); ``-`` writes CSV to stdout.
"""

from __future__ import annotations

import io
import sys
from pathlib import Path

import numpy as np

from shoulder_sym.cli import table
from shoulder_sym.errors import GeometryError, InputError
from shoulder_sym.model.legmodel import LegModel
from shoulder_sym.serialization import FK_CSV_HEADER

THETA_COLUMNS = ("theta_x", "theta_y", "theta_z")
RHO_COLUMNS = ("rho_1", "rho_2", "rho_3", "rho_4")


def load_model(path: str, option: str = "--model", paper: bool = False) -> LegModel:
    """The LegModel of a JSON file (``calibrate --out``), or with ``paper`` the word
    "paper" for :meth:`LegModel.paper`; InputError naming the option and the file."""
    if paper and path == "paper":
        return LegModel.paper()
    try:
        text = Path(path).read_text()
    except OSError as exc:
        also = "'paper' or " if paper else ""
        raise InputError(f"{option} {path}: {exc.strerror} (expected {also}a LegModel JSON "
                         "file, as written by 'shoulder-sym calibrate --out')") from None
    try:
        return LegModel.from_json(text)
    except GeometryError as exc:
        raise InputError(f"{option} {path}: {exc}") from None


def model_dict(path: str, model: LegModel) -> dict:
    """The JSON ``"model"`` object of a command run with ``--model``."""
    return {"source": "model", "file": path, "coefficients_m2": None, "geometry": None,
            "legmodel_parameters_m": model.parameters}


# -- reading ------------------------------------------------------------------------------
def read_table(path: str, columns: tuple[str, ...]) -> tuple[np.ndarray, list[str]]:
    """(values (n, k) float64, where[i]: 'line 7' / 'row 3' of row i) from a CSV, ``-``
    (stdin) or ``.npy``; InputError naming the line for anything else (cli.table.read:
    a header selects the named columns, NaN allowed, an empty field is not a number)."""
    return table.read(path, widths=(len(columns),), columns=columns, stdin=True, npy=True,
                      option="--input")


# -- writing ------------------------------------------------------------------------------
def _open_text(path: str):
    if path == "-":
        return sys.stdout, False
    try:
        return open(path, "w", newline=""), True  # noqa: SIM115 - closed by the caller
    except OSError as exc:
        raise InputError(f"cannot write --output {path}: {exc.strerror}") from None


def write_fk(path: str, result, degrees: bool) -> None:
    if path.endswith(".npz") and path != "-":
        result.to_npz(path)
        return
    if path.endswith(".npy") and path != "-":
        theta = np.asarray(result.theta).reshape(-1, 3)
        if degrees:
            theta = np.degrees(theta)
        rec = np.empty(theta.shape[0], dtype=[(c, "f8") for c in FK_CSV_HEADER[:3]]
                       + [("status", "U16"), ("residual", "f8"), ("redundancy", "f8")])
        for j, c in enumerate(THETA_COLUMNS):
            rec[c] = theta[:, j]
        rec["status"] = np.asarray(result.status_names).ravel()
        rec["residual"] = np.asarray(result.residual).ravel()
        rec["redundancy"] = np.asarray(result.redundancy).ravel()
        np.save(path, rec)
        return
    stream, close = _open_text(path)
    try:
        result.to_csv(stream, degrees=degrees)
    finally:
        if close:
            stream.close()
        else:
            stream.flush()


def write_ik(path: str, rho: np.ndarray) -> None:
    if path.endswith(".npy") and path != "-":
        np.save(path, rho)
        return
    buf = io.StringIO()
    buf.write(",".join(RHO_COLUMNS) + "\n")
    for r in rho.tolist():
        buf.write(",".join(repr(v) for v in r) + "\n")
    stream, close = _open_text(path)
    try:
        stream.write(buf.getvalue())
    finally:
        if close:
            stream.close()
        else:
            stream.flush()


# -- the two commands -----------------------------------------------------------------------
def run_fk(args, shoulder, fk_kwargs: dict) -> int:
    """``fk --input``: every row, per-row status; a summary line on stderr; exit 0."""
    rho, _ = read_table(args.input, RHO_COLUMNS)
    res = shoulder.fk(rho, errors="status", **fk_kwargs)
    out = args.output or "-"
    write_fk(out, res, args.deg)
    counts = ", ".join(f"{k} {v}" for k, v in res.counts().items())
    print(f"fk: {rho.shape[0]} rows of {args.input} -> {out}: {counts}", file=sys.stderr)
    return 0


def run_ik(args, shoulder) -> int:
    """``ik --input``: leg lengths of every row; InputError naming a non-finite row."""
    theta, where = read_table(args.input, THETA_COLUMNS)
    bad = np.flatnonzero(~np.isfinite(theta).all(axis=1))
    if bad.size:
        raise InputError(f"{args.input} {where[bad[0]]}: the angles must be finite; got "
                         f"{theta[bad[0]].tolist()} ({bad.size} such rows)")
    if args.deg:
        theta = np.radians(theta)
    rho = shoulder.ik(theta)
    out = args.output or "-"
    write_ik(out, rho)
    print(f"ik: {theta.shape[0]} rows of {args.input} -> {out}", file=sys.stderr)
    return 0
