"""The single-sample fast path of :meth:`Shoulder.fk` (one (4,) float64 sample, default
method and options).

A call on one sample used to spend ~100 us (numpy) / ~10 us (C) in validation, array
building and the batch pipeline of :mod:`strategies`.  :func:`fk_one` takes the sample as
it is when that is cheap to check (a C-contiguous float64 (4,) ndarray, or a list/tuple of
four Python floats) and the options are the closed form's (no theta0, refine, track or
legs; sigma and factor plain positive floats), and returns the result's parts:

* C backend: one call of ``shoulder_fk_full`` (every check of the batch path, in C) into
  one (12,) array whose views are the result's fields.
* numpy backend: the generated scalar kernel ``fk_fast_scalar`` (the lean closed form,
  Cramer branch, on Python floats: the same operations as the numpy kernel ``fk_fast``,
  its angles by one ``numpy.arctan2`` call, so the results are the batch path's bit for
  bit) and the rule of :func:`fast.screen` in scalar form.  Wherever a sample needs more
  than the first pass (a non-OK status, a polish, an ambiguity screen, a workspace margin,
  the circle branch, a division by zero in the kernel) it returns None and
  :func:`strategies.run` does the work, so the answer is the general path's in every
  case.

On a general model (:func:`general_one`): the C backend makes one call of
``shoulder_general_fk_full`` on the model prepared once (``GeneralLegs.prepared``); numpy
takes general.py's scalar kernels (``general._one``), which answer a sample the fast pass
answers and leave the others to the batch pipeline.

Returns None when the shortcut does not apply; the caller then takes the general path.
"""

from __future__ import annotations

import math

import numpy as np

from shoulder_sym.generated import kinematics as gen
from shoulder_sym.generated import schema
from shoulder_sym.kinematics import cbackend, fast, general, strategies
from shoulder_sym.status import Status

_F64 = np.dtype(np.float64)
_OK = int(Status.OK)
#: 0-d int64 status arrays to copy (cheaper than np.array(st, dtype=np.int64)); the C
#: API's codes, including INVALID_ARGUMENT (-1)
_STATUS = {code: np.array(code, dtype=np.int64)
           for code in [schema.INVALID_ARGUMENT, *(int(v) for v in Status)]}
# the schema's constants as module globals (one lookup each, not two)
_WORKSPACE_TOL, _CIRCLE_SWITCH, _ACCEPT_FACTOR = (schema.WORKSPACE_TOL, schema.CIRCLE_SWITCH,
                                                  schema.ACCEPT_FACTOR)
_ALT_SCREEN, _MIRROR_SCREEN = schema.ALT_SCREEN, schema.MIRROR_SCREEN
#: Counts the calls answered here (tests check that the shortcut is taken).
calls = {"c": 0, "numpy": 0, "general_c": 0, "general_numpy": 0}


def plain_sample(rho):
    """``rho`` itself if it is one sample the kernels read as it is (a C-contiguous float64
    (4,) ndarray, not a subclass, or a list/tuple of four Python floats), else None."""
    t = type(rho)
    if t is np.ndarray:
        if rho.dtype is _F64 and rho.shape == (4,) and rho.flags.c_contiguous:
            return rho
        return None
    if (t is list or t is tuple) and len(rho) == 4:
        a, b, c, d = rho
        if type(a) is float and type(b) is float and type(c) is float and type(d) is float:
            return rho
    return None


def plain_positive(x) -> bool:
    """True for a Python float that is finite and > 0 (sigma, factor)."""
    return type(x) is float and 0.0 < x < math.inf


#: [module, its fk1_into] once cbackend.library() has checked that module (built and
#: current: the check cbackend makes once per process); rebound (and checked) whenever
#: cbackend's module is another one
_fk1_into = [object(), None]  # a module no cbackend._ckin is


_general_into = [object(), None]  # the same for general_fk1_into


def _bind_fk1_into():
    """The extension's fk1_into, checked by cbackend.library() (BackendError if the extension
    is not built or stale)."""
    lib = cbackend.library()
    _fk1_into[:] = [cbackend._ckin, lib.fk1_into]
    return lib.fk1_into


def _bind_general_into():
    lib = cbackend.library()
    _general_into[:] = [cbackend._ckin, lib.general_fk1_into]
    return lib.general_fk1_into


def _c_parts(out: np.ndarray, st: int, rho, errors) -> tuple:
    """The result's parts as views of one shoulder_fk_result ``out`` (12,) and its status;
    FKError naming the sample unless it is OK or ``errors`` is "status"."""
    parts = (out[0:3], out[6, ...], out[7, ...], _STATUS[st].copy(), out[3:6], out[8:12])
    if st != _OK and errors != "status":
        strategies.raise_first(parts[3].reshape(1), (),
                               np.array(rho, dtype=np.float64).reshape(1, 4))
    return parts


def fk_one(c: tuple, half_range: float, rho, sigma: float, factor: float, errors,
           backend: str):
    """(theta, residual, redundancy, status, raw_theta, detectable) of one plain sample
    (see :func:`plain_sample`), shaped as :func:`strategies.run` shapes a (4,) input, or
    None where the general path must answer.  ``errors`` None or "raise": FKError naming
    the sample when it is not OK (the general path's message)."""
    if backend == "c":
        out = np.empty(12)  # the fields of shoulder_fk_result, in order
        fk1 = _fk1_into[1] if _fk1_into[0] is cbackend._ckin else _bind_fk1_into()
        calls["c"] += 1
        return _c_parts(out, fk1(c, rho, sigma, factor, half_range, out), rho, errors)
    if backend == "numpy":
        return _numpy_ok(c, half_range, rho, sigma, factor)
    return None


def _numpy_ok(c, half_range, rho, sigma, factor):
    """The numpy answer where the sample passes every check in the first pass (OK, no
    second pass needed), else None."""
    r1, r2, r3, r4 = rho.tolist() if type(rho) is np.ndarray else rho
    # the input checks: a non-finite or non-positive leg is not OK (the general path)
    if not (0.0 < r1 < math.inf and 0.0 < r2 < math.inf and 0.0 < r3 < math.inf
            and 0.0 < r4 < math.inf):
        return None
    try:
        (ys, xs, residual, redundancy, (n1, n2, n3, n4), reach, sin_angle, (alt1, alt2),
         mirror) = gen.fk_fast_scalar(*fast.constants(c), r1, r2, r3, r4)
    except (ValueError, ZeroDivisionError, OverflowError):  # a NaN or inf temporary
        return None
    # one numpy.arctan2 call, as fast.screen's over a chunk: the same bits
    theta = np.arctan2(ys, xs)
    tx, ty, tz = theta.tolist()
    lim = half_range + _WORKSPACE_TOL
    fs = factor * sigma
    mirror_screen = _MIRROR_SCREEN * sigma  # squared by * (inf, never OverflowError)
    explained = 4 * residual * residual - redundancy * redundancy
    explained = math.sqrt(explained) if explained > 0.0 else 0.0
    # fast.screen's rule (every check of the general path passes, none needs more work)
    if not (abs(sin_angle) >= _CIRCLE_SWITCH and reach > 0 and 2.0 * fs <= 1.0
            and explained <= _ACCEPT_FACTOR * sigma
            and not alt1 < _ALT_SCREEN * sigma and not alt2 < _ALT_SCREEN * sigma
            and not mirror < mirror_screen * mirror_screen and abs(redundancy) <= fs
            and abs(tx) <= lim and abs(ty) <= lim and abs(tz) <= lim
            and n1 != 0.0 and n2 != 0.0 and n3 != 0.0 and n4 != 0.0):
        return None
    calls["numpy"] += 1
    return (theta, np.array(residual), np.array(redundancy), _STATUS[_OK].copy(),
            theta.copy(), np.array((fs / abs(n1), fs / abs(n2), fs / abs(n3), fs / abs(n4))))


def general_one(engine, rho, sigma: float, factor: float, errors, backend: str):
    """:func:`fk_one` on a general model (``engine``: the Shoulder's GeneralLegs): the parts
    of one plain sample's result, or None where the batch pipeline must answer."""
    if backend == "c":
        out = np.empty(12)  # the fields of shoulder_fk_result, in order
        fk1 = _general_into[1] if _general_into[0] is cbackend._ckin else _bind_general_into()
        calls["general_c"] += 1
        st = fk1(engine.prepared(), rho, sigma, factor, engine.half_range, out)
        return _c_parts(out, st, rho, errors)
    if backend != "numpy":
        return None
    r = rho.tolist() if type(rho) is np.ndarray else list(rho)
    one = general._one(engine._m, engine.steps, r, sigma, factor,
                       engine.half_range, engine.model_error)
    if one is None:
        return None
    calls["general_numpy"] += 1
    theta, residual, redundancy, status, raw, detectable = one
    return (theta[0], residual.reshape(()), redundancy.reshape(()), status.reshape(()),
            raw[0], detectable[0])
