"""Strict JSON with exact floats (repr) and a ``"schema"`` key: the helpers of
:mod:`shoulder_sym.serialization` and of the models' ``to_json`` (no package imports, so
every layer may use it)."""

from __future__ import annotations

import json
import math

from shoulder_sym.errors import InputError

PREFIX = "shoulder-sym/"


def encode_float(v) -> float | str:
    v = float(v)
    if math.isfinite(v):
        return v
    return "nan" if math.isnan(v) else ("inf" if v > 0 else "-inf")


def decode_float(v, what: str) -> float:
    if isinstance(v, bool) or not isinstance(v, (int, float, str)):
        raise InputError(f"{what} must be a number; got {v!r}")
    if isinstance(v, str):
        if v not in ("nan", "inf", "-inf"):
            raise InputError(f"{what} must be a number or 'nan'/'inf'/'-inf'; got {v!r}")
    return float(v)


def dumps(schema: str, payload: dict) -> str:
    return json.dumps({"schema": PREFIX + schema + "/1", **payload}, indent=2, allow_nan=False)


def loads(text: str, schema: str, error=InputError) -> dict:
    try:
        data = json.loads(text)
    except (TypeError, ValueError) as exc:
        raise error(f"{schema} JSON could not be parsed: {exc}") from None
    want = PREFIX + schema + "/1"
    got = data.get("schema") if isinstance(data, dict) else type(data).__name__
    if got != want:
        raise error(f"expected JSON with schema {want!r}; got {got!r}")
    return data


