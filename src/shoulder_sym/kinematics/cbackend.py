"""The C backend: the C99 API (src/c/, over the generated kernels) via ``_ckin``.

``_ckin`` is a small CPython extension (not cffi: ~0.15 us per scalar call against ~0.9 us
for cffi API mode; the scalar path must stay <= 2 us).  Batches are converted once to
C-contiguous float64 (``np.ascontiguousarray``, a no-op for such input), outputs are
allocated here, and the loops run in C over the buffers with the GIL released.

Every function takes the coefficient tuple ``c = (A..G)`` (m^2) and arrays shaped
(..., 3) for theta (rad) or (..., 4) for rho (m), like :mod:`shoulder_sym.kinematics.forward`.
If the extension was not built (no C compiler at install) every call raises
:class:`BackendError` saying how to build it; ``backend="numpy"`` needs none of this.
"""

from __future__ import annotations

import hashlib
import importlib
import math
from importlib import resources
from typing import NamedTuple

import numpy as np

from shoulder_sym._arrays import as_positive_scalar
from shoulder_sym.errors import BackendError, InputError
from shoulder_sym.generated import schema


def _import_ckin():
    """(the extension module or None, why it is missing: "" if it loaded).  Imported by its
    full name: ``from shoulder_sym import _ckin`` during the package's own import would
    report a missing file as "partially initialized module ... circular import"."""
    try:
        return importlib.import_module("shoulder_sym._ckin"), ""
    except ModuleNotFoundError as exc:
        if exc.name != "shoulder_sym._ckin":  # pragma: no cover - a dependency is missing
            return None, f"{type(exc).__name__}: {exc}"
        return None, ("no compiled shoulder_sym._ckin is installed: the install skipped the "
                      "optional C extension, most likely because no C compiler was found "
                      "(pip prints a warning saying so)")
    except ImportError as exc:  # pragma: no cover - a broken build (e.g. a missing symbol)
        return None, f"shoulder_sym._ckin is installed but does not load: {exc}"


_ckin, _IMPORT_ERROR = _import_ckin()

BUILD_HINT = ("build it with a C compiler: `pip install -e .` (or `pip install .`) from the "
              "source tree, or `make regenerate` after regenerating generated/; "
              "backend='numpy' works without it")

_state = {"checked": False}


def _lib():
    """The extension module, checked once against the generated C source it must match."""
    if _ckin is None:
        raise BackendError(f"the C backend (shoulder_sym._ckin) is not built ({_IMPORT_ERROR}); "
                           f"{BUILD_HINT}")
    if not _state["checked"]:
        try:
            gen_dir = resources.files("shoulder_sym.generated")
            text = ((gen_dir / "shoulder_gen.c").read_bytes()
                    + (gen_dir / "shoulder_gen_inline.h").read_bytes())
        except (FileNotFoundError, OSError):  # pragma: no cover - source not shipped
            text = None
        if text is not None and hashlib.sha256(text).hexdigest() != _ckin.SOURCE_SHA256:
            raise BackendError("the C backend (shoulder_sym._ckin) was built from an older "
                               "generated/shoulder_gen.c or shoulder_gen_inline.h; rebuild "
                               "it: " + BUILD_HINT)
        _state["checked"] = True
    return _ckin


def library():
    """The compiled extension module (``shoulder_sym._ckin``), checked to be current;
    BackendError if it is not built or stale.  For modules with kernels of their own in it
    (the general leg model)."""
    return _lib()


def available() -> bool:
    """True if the C backend is built and current."""
    try:
        _lib()
    except BackendError:
        return False
    return True


def _rows(x, last: int) -> np.ndarray:
    """``x`` as a C-contiguous float64 (n, last) array (one explicit conversion if needed)."""
    return np.ascontiguousarray(x, dtype=np.float64).reshape(-1, last)


def ik(c: tuple, theta) -> np.ndarray:
    """Leg lengths (..., 4) in m of theta (..., 3) in rad (eq 8, generated C)."""
    lib = _lib()
    theta = np.asarray(theta)
    th = _rows(theta, 3)
    rho = np.empty((th.shape[0], 4))
    lib.ik(c, th, rho)
    return rho.reshape(theta.shape[:-1] + (4,))


def ik_jacobian(c: tuple, theta) -> np.ndarray:
    """d rho / d theta, (..., 4, 3) in m/rad (generated C)."""
    lib = _lib()
    theta = np.asarray(theta)
    th = _rows(theta, 3)
    jac = np.empty((th.shape[0], 4, 3))
    lib.ik_jacobian(c, th, jac)
    return jac.reshape(theta.shape[:-1] + (4, 3))


class FK(NamedTuple):
    """Result of :func:`fk`: theta (..., 3) rad (NaN unless status 0), residual and
    redundancy (...) m (NaN for non-finite/non-positive input), raw_theta (..., 3) rad
    (before the checks), detectable (..., 4) m (NaN unless status 0), status (...) int64,
    bad (the count of non-OK samples)."""

    theta: np.ndarray
    residual: np.ndarray
    redundancy: np.ndarray
    raw_theta: np.ndarray
    detectable: np.ndarray
    status: np.ndarray
    bad: int


class FKThree(NamedTuple):
    """Result of :func:`fk_three`: theta (..., 3) rad (NaN unless status 0), residual (...)
    m (RMS of the three used legs), redundancy (...) m (4-leg, informational), status
    (...) int64, bad (the count of non-OK samples)."""

    theta: np.ndarray
    residual: np.ndarray
    redundancy: np.ndarray
    status: np.ndarray
    bad: int


def _checks(sigma, factor, half_range) -> tuple[float, float, float]:
    """sigma (m), factor, half_range (rad) as floats, each finite and > 0, else InputError
    (the C API would give every sample SHOULDER_INVALID_ARGUMENT)."""
    return (as_positive_scalar(sigma, "sigma", "m"), as_positive_scalar(factor, "factor", "1"),
            as_positive_scalar(half_range, "half_range", "rad"))


def fk(c: tuple, rho, sigma: float, factor: float, half_range: float) -> FK:
    """Closed-form FK with the checks of ``Shoulder.fk(method="closed")``, in C.
    InputError unless sigma, factor, half_range are finite and > 0."""
    sigma, factor, half_range = _checks(sigma, factor, half_range)
    lib = _lib()
    rho = np.asarray(rho)
    shape = rho.shape[:-1]
    r = _rows(rho, 4)
    n = r.shape[0]
    out = np.empty((n, 12))  # the fields of shoulder_fk_result, in order
    status = np.empty(n, dtype=np.intc)
    bad = lib.fk(c, r, sigma, factor, half_range, out, status)
    return FK(out[:, 0:3].reshape(shape + (3,)), out[:, 6].reshape(shape),
              out[:, 7].reshape(shape), out[:, 3:6].reshape(shape + (3,)),
              out[:, 8:12].reshape(shape + (4,)), status.astype(np.int64).reshape(shape), bad)


def fk_scalar(c: tuple, rho, sigma: float, factor: float, half_range: float) -> tuple:
    """One sample, no arrays out: rho (4 numbers or a float64 (4,) array, m) ->
    (theta_x, theta_y, theta_z, raw_x, raw_y, raw_z, residual, redundancy, detectable_1..4,
    status): the 12 fields of ``shoulder_fk_result`` (rad, rad, m, m, m) as Python floats,
    then the status int.  One C call (``shoulder_fk_full``), no validation beyond the C
    status checks (status ``schema.INVALID_ARGUMENT`` = -1, every field NaN, if sigma,
    factor or half_range is not finite and > 0)."""
    return _lib().fk1(c, rho, sigma, factor, half_range)


def fk_into(c: tuple, rho, sigma: float, factor: float, half_range: float,
            out: np.ndarray) -> int:
    """One sample into ``out``, a C-contiguous float64 (12,) array (the fields of
    ``shoulder_fk_result``: theta, raw_theta rad, residual, redundancy m, detectable m);
    returns the status.  rho as for :func:`fk_scalar`; no validation beyond the C status
    checks (the single-sample fast path of ``Shoulder.fk``)."""
    return _lib().fk1_into(c, rho, sigma, factor, half_range, out)


def fk_jacobian(c: tuple, rho) -> tuple[np.ndarray, np.ndarray]:
    """(d theta / d rho (..., 3, 4) in rad/m, status (...) int64); NaN where status != 0."""
    lib = _lib()
    rho = np.asarray(rho)
    shape = rho.shape[:-1]
    r = _rows(rho, 4)
    jac = np.empty((r.shape[0], 3, 4))
    status = np.empty(r.shape[0], dtype=np.intc)
    lib.fk_jacobian(c, r, jac, status)
    return jac.reshape(shape + (3, 4)), status.astype(np.int64).reshape(shape)


def fk_three(c: tuple, rho, excluded: int, theta0, sigma: float, factor: float,
             half_range: float, theta0_tol: float | None = None) -> FKThree:
    """FK from the three legs other than ``excluded`` (0..3): every solution enumerated and
    chosen by the rule of ``Shoulder.fk(rho, legs=..., theta0_tol=...)``
    (:func:`forward.three_legs`), the C twin with the same statuses and poses.

    rho (..., 4) m (the three used legs must be finite and > 0; the excluded one is not
    checked, as in Python), theta0 broadcast to (..., 3) rad, or None (no guess: OK where one
    solution lies in the workspace); theta0_tol (rad) default THREE_THETA0_TOL.
    """
    if isinstance(excluded, (bool, np.bool_)) or not isinstance(excluded, (int, np.integer)) \
            or not 0 <= int(excluded) <= 3:
        raise InputError(f"excluded must be a leg index 0..3 (int); got {excluded!r}")
    sigma, factor, half_range = _checks(sigma, factor, half_range)
    tol = schema.THREE_THETA0_TOL if theta0_tol is None else float(theta0_tol)
    lib = _lib()
    rho = np.asarray(rho)
    shape = rho.shape[:-1]
    r = _rows(rho, 4)
    n = r.shape[0]
    t0 = None if theta0 is None else _rows(
        np.broadcast_to(np.asarray(theta0, dtype=np.float64), shape + (3,)), 3)
    theta = np.empty((n, 3))
    residual, redundancy = np.empty(n), np.empty(n)
    status = np.empty(n, dtype=np.intc)
    bad = lib.fk_three(c, r, int(excluded), t0, tol, sigma, factor, half_range, theta,
                       residual, redundancy, status)
    return FKThree(theta.reshape(shape + (3,)), residual.reshape(shape),
                   redundancy.reshape(shape), status.astype(np.int64).reshape(shape), bad)


# ----------------------------------------------------------------------------- kinetics
def _state_rows(theta, theta_dot, theta_ddot):
    shape = np.broadcast_shapes(np.shape(theta), np.shape(theta_dot), np.shape(theta_ddot))
    return shape[:-1], [_rows(np.broadcast_to(x, shape), 3)
                        for x in (theta, theta_dot, theta_ddot)]


def inverse_dynamics(theta, theta_dot, theta_ddot, load, gravity) -> np.ndarray:
    """Base-frame torque about the centre (..., 3) N m (generated C, src/c/dynamics.c);
    load (9,) kg m^2 / kg m, gravity (3,) m/s^2."""
    lib = _lib()
    shape, rows = _state_rows(theta, theta_dot, theta_ddot)
    out = np.empty((rows[0].shape[0], 3))
    lib.inverse_dynamics(*rows, _rows(load, 9), _rows(gravity, 3), out)
    return out.reshape(shape + (3,))


def inverse_dynamics_forces(c: tuple, theta, theta_dot, theta_ddot, load, gravity,
                            preload: float) -> tuple:
    """(torque (..., 3) N m, forces (..., 4) N, min_norm (..., 4) N, direction (..., 4)):
    the inverse dynamics and the leg forces min_norm + preload * direction (generated C,
    src/c/dynamics.c)."""
    lib = _lib()
    shape, rows = _state_rows(theta, theta_dot, theta_ddot)
    n = rows[0].shape[0]
    torque = np.empty((n, 3))
    forces, min_norm, direction = np.empty((n, 4)), np.empty((n, 4)), np.empty((n, 4))
    lib.inverse_dynamics_forces(c, *rows, _rows(load, 9), _rows(gravity, 3), float(preload),
                                torque, forces, min_norm, direction)
    return (torque.reshape(shape + (3,)), forces.reshape(shape + (4,)),
            min_norm.reshape(shape + (4,)), direction.reshape(shape + (4,)))
def general_prepare(params: tuple, steps: int, model_err: float) -> bytes:
    """A general model (28 parameters, m), its fast-pass steps and screen allowance (m)
    prepared for :func:`general_fk` (src/c/general_fk.c's shoulder_general_init, whose
    constants are computed here once per model)."""
    return _lib().general_prepare(tuple(float(v) for v in params), int(steps),
                                  float(model_err))


def general_fk(prepared: bytes, half_range: float, rho, theta0, sigma: float,
               factor: float) -> tuple:
    """General-model FK in C (src/c/general_fk.c), the twin of
    :func:`shoulder_sym.general.general_fk`, on a model from :func:`general_prepare`.
    Returns (theta, residual, redundancy, status, raw_theta, detectable) over the rows of
    ``rho`` (n, 4) m: views of one (n, 12) result array (shoulder_fk_result's fields)."""
    if not (type(sigma) is float and type(factor) is float and type(half_range) is float
            and 0.0 < sigma < math.inf and 0.0 < factor < math.inf
            and 0.0 < half_range < math.inf):  # validated floats skip the generic checks
        sigma, factor, half_range = _checks(sigma, factor, half_range)
    lib = _lib()
    r = _rows(rho, 4)
    n = r.shape[0]
    t0 = None if theta0 is None else _rows(theta0, 3)
    out = np.empty((n, 12))
    status = np.empty(n, dtype=np.intc)
    lib.general_fk(prepared, r, t0, sigma, factor, half_range, out, status)
    return (out[:, 0:3], out[:, 6], out[:, 7], status.astype(np.int64), out[:, 3:6],
            out[:, 8:12])


def general_fk_into(prepared: bytes, rho, sigma: float, factor: float, half_range: float,
                    out: np.ndarray) -> int:
    """One sample into ``out`` (a C-contiguous float64 (12,) array: the fields of
    shoulder_fk_result); returns the status.  No validation beyond the C status checks
    (the single-sample fast path of ``Shoulder.fk`` on a general model)."""
    return _lib().general_fk1_into(prepared, rho, sigma, factor, half_range, out)


#: Doubles per sample of :func:`fk_three_full`'s result (shoulder_three_result: theta 3,
#: raw_theta 3, residual, redundancy, detectable 4, branches 9 x 3).
THREE_RESULT_DOUBLES = 39


def fk_three_full(params, c: tuple, rho, excluded: int, theta0, theta0_tol: float,
                  sigma: float, factor: float, half_range: float) -> tuple:
    """FK from the three legs other than ``excluded`` in C with every field of
    ``Shoulder.fk(rho, legs=..., theta0=..., theta0_tol=...)`` (forward.three_legs): the
    same statuses, fields and branches.  ``params`` None: the eq 8 model ``c``
    (shoulder_fk_three_full in src/c/shoulder_kinematics.c); else a general model's 28
    parameters (m) with ``c`` its seed model's coefficients (A..G, m^2; src/c/
    general_three.c).  rho (n, 4) m; theta0 (n, 3) rad or None (no guess: the workspace
    rule, with the workspace search).  Returns (theta, residual, redundancy, status,
    raw_theta, detectable, branches (n, 9, 3)): views of one (n, 39) result array."""
    sigma, factor, half_range = _checks(sigma, factor, half_range)
    lib = _lib()
    r = _rows(rho, 4)
    n = r.shape[0]
    t0 = None if theta0 is None else _rows(theta0, 3)
    out = np.empty((n, THREE_RESULT_DOUBLES))
    status = np.empty(n, dtype=np.intc)
    lib.fk_three_full(None if params is None else tuple(float(v) for v in params),
                      tuple(float(v) for v in c), r, int(excluded), t0, float(theta0_tol),
                      sigma, factor, half_range, out, status)
    return (out[:, 0:3], out[:, 6], out[:, 7], status.astype(np.int64), out[:, 3:6],
            out[:, 8:12], out[:, 12:39].reshape(n, 9, 3))
