"""Files with an exact round trip: JSON for the models and the calibration result, CSV and
``.npz`` for forward-kinematics results.

JSON floats are written by ``repr`` (Python's shortest round-trip form), so loading gives
the same bits; NaN and infinities are the strings ``"nan"``, ``"inf"``, ``"-inf"`` (the
JSON stays strict).  Every document has a ``"schema"`` key ``shoulder-sym/<kind>/1``:

* ``model-coefficients``: :class:`Coefficients` A-G (m^2) (``Coefficients.to_json``);
* ``model-geometry``: :class:`Geometry` (lengths m, alpha rad) (``Geometry.to_json``);
* ``legmodel``: :class:`LegModel` (its own ``to_json``, written by ``calibrate --out``);
* ``calibration``: the :class:`Calibration` result, every field, its covariance included.
"""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import numpy as np

from shoulder_sym._json import decode_float, dumps, encode_float, loads
from shoulder_sym.errors import InputError
from shoulder_sym.status import Status

FK_CSV_HEADER = ("theta_x", "theta_y", "theta_z", "status", "residual", "redundancy")


def _encode(x):
    """A field value as JSON data, tagged where the type is not plain."""
    from shoulder_sym.model.legmodel import LegModel

    if x is None or isinstance(x, (str, bool)):
        return x
    if isinstance(x, LegModel):
        return {"legmodel": json.loads(x.to_json())}
    if isinstance(x, tuple):
        return {"tuple": [_encode(v) for v in x]}
    if isinstance(x, np.ndarray):
        values = x.ravel().tolist()
        if x.dtype.kind == "f":
            values = [encode_float(v) for v in values]
        return {"array": {"dtype": x.dtype.str, "shape": list(x.shape), "values": values}}
    if isinstance(x, (int, np.integer)):
        return int(x)
    if isinstance(x, (float, np.floating)):
        return encode_float(x)
    raise InputError(f"cannot serialise a {type(x).__name__}")


def _decode(x, what: str):
    from shoulder_sym.model.legmodel import LegModel

    if isinstance(x, dict) and set(x) == {"legmodel"}:
        return LegModel.from_json(json.dumps(x["legmodel"]))
    if isinstance(x, dict) and set(x) == {"tuple"} and isinstance(x["tuple"], list):
        return tuple(_decode(v, what) for v in x["tuple"])
    if isinstance(x, dict) and set(x) == {"array"}:
        a = x["array"]
        try:
            dtype = np.dtype(a["dtype"])
            values = a["values"]
            if dtype.kind == "f":
                values = [decode_float(v, what) for v in values]
            return np.array(values, dtype=dtype).reshape(a["shape"])
        except (KeyError, TypeError, ValueError) as exc:
            raise InputError(f"{what}: bad array ({exc})") from None
    if x in ("nan", "inf", "-inf"):
        return float(x)
    return x


# -- the calibration result ---------------------------------------------------------------------
def calibration_to_json(cal) -> str:
    """JSON of a :class:`~shoulder_sym.calibration.fit.Calibration`: every field (model,
    covariance (28, 28) m^2, rank, residuals, weak directions, poses, gauge, ...)."""
    return dumps("calibration", {"fields": {f.name: _encode(getattr(cal, f.name))
                                             for f in dataclasses.fields(cal)}})


def calibration_from_json(cls, text: str):
    """The ``Calibration`` of :func:`calibration_to_json` text (the same bits)."""
    data = loads(text, "calibration")
    fields = data.get("fields")
    if not isinstance(fields, dict):
        raise InputError("calibration JSON lacks its 'fields' object")
    known = {f.name for f in dataclasses.fields(cls)}
    unknown = sorted(set(fields) - known)
    if unknown:
        raise InputError(f"calibration JSON has unknown fields {unknown}")
    try:
        return cls(**{k: _decode(v, f"calibration field {k}") for k, v in fields.items()})
    except TypeError as exc:
        raise InputError(f"calibration JSON: {exc}") from None


# -- FK results ---------------------------------------------------------------------------------
def _text_target(file):
    """(stream, close) for a path or an open text file."""
    if isinstance(file, (str, Path)):
        return open(file, "w", newline=""), True  # noqa: SIM115 - closed by the caller
    return file, False


def fk_rows(result, degrees: bool = False):
    """The CSV data lines of an FKResult, one per sample in C order."""
    theta = np.asarray(result.theta, dtype=float).reshape(-1, 3)
    if degrees:
        theta = np.degrees(theta)
    status = np.asarray(result.status).ravel()
    residual = np.asarray(result.residual, dtype=float).ravel()
    redundancy = np.asarray(result.redundancy, dtype=float).ravel()
    names = [s.name for s in Status]
    for t, s, r, n in zip(theta.tolist(), status.tolist(), residual.tolist(),
                          redundancy.tolist(), strict=True):
        yield f"{t[0]!r},{t[1]!r},{t[2]!r},{names[s]},{r!r},{n!r}"


def write_fk_csv(result, file, *, degrees: bool = False) -> None:
    stream, close = _text_target(file)
    try:
        stream.write(",".join(FK_CSV_HEADER) + "\n")
        for line in fk_rows(result, degrees):
            stream.write(line + "\n")
    finally:
        if close:
            stream.close()


_FK_FIELDS = ("theta", "residual", "redundancy", "status", "raw_theta", "detectable")


def fk_to_npz(result, file) -> None:
    np.savez(file, method=np.array(result.method),
             **{k: np.asarray(getattr(result, k)) for k in _FK_FIELDS})


def fk_from_npz(cls, file):
    with np.load(file, allow_pickle=False) as z:
        missing = [k for k in (*_FK_FIELDS, "method") if k not in z.files]
        if missing:
            raise InputError(f"{file}: not an FKResult .npz (lacks {missing})")
        return cls(method=str(z["method"]), **{k: z[k] for k in _FK_FIELDS})
