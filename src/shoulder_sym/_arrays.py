"""Input checking shared by every public function (shapes, dtypes, finiteness)."""

from __future__ import annotations

import numbers

import numpy as np

from shoulder_sym.errors import InputError


def as_float_array(x, name: str, last: int, unit: str, *, finite: bool) -> np.ndarray:
    """``x`` as a float64 array shaped (..., last); raise InputError naming the problem.

    Masked arrays are refused (their mask would be lost silently): fill them first, e.g.
    ``rho.filled(np.nan)``, so a masked leg comes back NON_FINITE."""
    if isinstance(x, np.ma.MaskedArray):
        raise InputError(f"{name} is a numpy masked array; the mask would be ignored: pass "
                         f"{name}.filled(np.nan) (masked values then count as non-finite)")
    try:
        arr = np.asarray(x)
    except Exception as exc:  # ragged lists and the like
        raise InputError(f"{name} must be an array of shape (..., {last}) in {unit}; "
                         f"could not convert: {exc}") from None
    if arr.dtype == object or not (np.issubdtype(arr.dtype, np.number)
                                   or arr.dtype == np.bool_):
        raise InputError(f"{name} must be numeric, shape (..., {last}) in {unit}; "
                         f"got dtype {arr.dtype}")
    if arr.dtype == np.bool_ or np.issubdtype(arr.dtype, np.complexfloating):
        raise InputError(f"{name} must be real numbers, shape (..., {last}) in {unit}; "
                         f"got dtype {arr.dtype}")
    if arr.ndim == 0 or arr.shape[-1] != last:
        raise InputError(f"{name} must have shape (..., {last}) ({unit}); got shape {arr.shape}")
    arr = np.asarray(arr, dtype=np.float64)
    if finite and not np.all(np.isfinite(arr)):
        bad = np.argwhere(~np.isfinite(arr))[0]
        raise InputError(f"{name} must be finite; got {arr[tuple(bad)]!r} at index "
                         f"{tuple(int(i) for i in bad)}")
    return arr


def is_real_number(x) -> bool:
    """True for a real, non-boolean number (int, float, numpy scalar or 0-d array); False for
    bools (``True`` is not 1.0 here), strings, complex and anything else."""
    if isinstance(x, np.ndarray) and x.ndim == 0:
        x = x[()]
    return isinstance(x, (numbers.Real, np.integer, np.floating)) \
        and not isinstance(x, (bool, np.bool_))


def as_positive_scalar(x, name: str, unit: str) -> float:
    """``x`` as a float, finite and > 0, else InputError naming ``name``."""
    if not is_real_number(x):
        raise InputError(f"{name} must be a positive number ({unit}), not "
                         f"{type(x).__name__}; got {x!r}")
    v = float(x)
    if not np.isfinite(v) or v <= 0:
        raise InputError(f"{name} must be finite and > 0 ({unit}); got {x!r}")
    return v
