"""The public façade: :class:`Shoulder` (IK, FK, Jacobians, CRLB, workspace scan)."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from . import cbackend, forward
from ._arrays import as_float_array, as_positive_scalar
from .errors import FKError, InputError
from .generated import kinematics as gen
from .geometry import Coefficients, Geometry
from .status import Status

#: Default leg-length noise level sigma (m): a typical LVDT resolution of 10 um.
#: (This and the next two come from derivation/generate.py CONSTANTS, shared with the C.)
DEFAULT_SIGMA = gen.DEFAULT_SIGMA
#: Default consistency factor: a sample is inconsistent when |redundancy| > FACTOR * sigma.
#: Under i.i.d. N(0, sigma^2) leg noise the redundancy residual is N(0, sigma^2), so 6 sigma
#: gives a false-alarm probability of 2e-9 per sample.
DEFAULT_FACTOR = gen.DEFAULT_FACTOR
#: Tolerance (rad) on the workspace bound, so a pose on the boundary is not flagged.
WORKSPACE_TOL = gen.WORKSPACE_TOL
BACKENDS = ("numpy", "c")


def _use_c(backend: str) -> bool:
    """True for the C backend; InputError for anything but "numpy" or "c"."""
    if backend not in BACKENDS:
        raise InputError(f"backend must be one of {BACKENDS}; got {backend!r}")
    return backend == "c"

METHODS = ("closed", "quasi-closed", "least-squares")
#: Larger numpy closed-form batches run FK_CHUNK samples at a time (see _fk_in_chunks).
FK_CHUNK = forward.CLOSED_CHUNK


@dataclass(frozen=True)
class FKResult:
    """Result of :meth:`Shoulder.fk`.

    theta: (..., 3) ZYX angles (rad), NaN wherever ``status != 0``.
    residual: (...) RMS over the four legs of rho - ik(theta) (m).
    redundancy: (...) fourth-leg consistency residual n . (rho - ik(theta)) (m).
    status: (...) int codes, see :class:`Status`.
    raw_theta: (..., 3) what the solver returned before the status checks (for studies of
        failure; never feed it to a controller).
    """

    theta: np.ndarray
    residual: np.ndarray
    redundancy: np.ndarray
    status: np.ndarray
    raw_theta: np.ndarray
    method: str

    @property
    def ok(self) -> np.ndarray:
        return self.status == Status.OK

    @classmethod
    def _from_flat(cls, shape: tuple, method: str, theta, residual, redundancy, status,
                   raw_theta) -> FKResult:
        """Reshape per-sample arrays (n, ...) to the caller's leading shape."""
        return cls(theta=theta.reshape(shape + (3,)), residual=residual.reshape(shape),
                   redundancy=redundancy.reshape(shape), status=status.reshape(shape),
                   raw_theta=raw_theta.reshape(shape + (3,)), method=method)


class Shoulder:
    """The hydraulic shoulder's kinematics for one set of eq 8 coefficients.

    ``half_range`` (rad) declares the workspace |theta_i| <= half_range used to flag
    out-of-workspace poses; the paper's workspace is pi/6.
    """

    def __init__(self, coefficients: Coefficients, half_range: float = math.pi / 6):
        if not isinstance(coefficients, Coefficients):
            raise InputError(f"coefficients must be a Coefficients; got {type(coefficients)}")
        self.coefficients = coefficients
        self.half_range = as_positive_scalar(half_range, "half_range", "rad")
        self._c = coefficients.as_tuple()

    @classmethod
    def paper(cls, **kw) -> Shoulder:
        return cls(Coefficients.paper(), **kw)

    @classmethod
    def from_geometry(cls, geometry: Geometry, **kw) -> Shoulder:
        return cls(geometry.coefficients(), **kw)

    def __repr__(self) -> str:
        return f"Shoulder({self.coefficients!r}, half_range={self.half_range!r})"

    # -- inverse kinematics and Jacobians -------------------------------------------------
    def ik(self, theta, *, backend: str = "numpy") -> np.ndarray:
        """Leg lengths (..., 4) in m from ZYX angles theta (..., 3) in rad (eq 8).
        backend: "numpy" or "c" (the generated C99 via shoulder_sym.cbackend)."""
        th = as_float_array(theta, "theta", 3, "rad", finite=True)
        if _use_c(backend):
            return cbackend.ik(self._c, th)
        return forward.ik(self._c, th)

    def jacobian(self, theta, *, backend: str = "numpy") -> np.ndarray:
        """d rho / d theta, shape (..., 4, 3) in m/rad (row: leg, column: theta_x, y, z)."""
        th = as_float_array(theta, "theta", 3, "rad", finite=True)
        if _use_c(backend):
            return cbackend.ik_jacobian(self._c, th)
        return forward.ik_jacobian(self._c, th)

    def fk_jacobian(self, rho, *, backend: str = "numpy") -> np.ndarray:
        """d theta / d rho of the closed-form map, shape (..., 3, 4) in rad/m.
        backend="c" also gives NaN where rho <= 0 or the map is undefined."""
        r = as_float_array(rho, "rho", 4, "m", finite=True)
        if _use_c(backend):
            return cbackend.fk_jacobian(self._c, r)[0]
        with np.errstate(all="ignore"):
            return gen.fk_jacobian(*self._c, *np.moveaxis(r, -1, 0))

    def crlb(self, theta, sigma: float) -> np.ndarray:
        """Cramer-Rao bound sigma^2 (J^T J)^-1 (rad^2), shape (..., 3, 3), for i.i.d. leg
        noise of standard deviation ``sigma`` (m)."""
        s = as_positive_scalar(sigma, "sigma", "m")
        J = self.jacobian(theta)
        return s * s * np.linalg.inv(np.swapaxes(J, -1, -2) @ J)

    # -- forward kinematics ----------------------------------------------------------------
    def fk(self, rho, method: str = "closed", *, theta0=None, refine: bool = False,
           sigma: float = DEFAULT_SIGMA, factor: float = DEFAULT_FACTOR, track: bool = False,
           legs=None, errors: str | None = None, backend: str = "numpy") -> FKResult:
        """Forward kinematics: leg lengths rho (..., 4) in m -> :class:`FKResult`.

        method: "closed" (exact, default), "quasi-closed" (the paper's, from ``theta0``,
            default home; ``track=True`` warm-starts each sample from the previous one),
            "least-squares" (SciPy on the four leg residuals, from ``theta0``).
        refine: polish with Gauss-Newton on the four legs (maximum likelihood).
        sigma: leg noise level (m); |redundancy| > factor * sigma flags INCONSISTENT.
        legs: three distinct leg indices (0-based), e.g. (0, 1, 2) when leg 4's sensor is
            known bad: degraded mode, Newton on those legs from ``theta0`` (default home;
            warm-start from the previous pose), see :func:`forward.three_legs` for the
            SINGULAR / WRONG_BRANCH rules. ``residual`` is then the RMS over those three
            legs and ``redundancy`` the (informational) 4-leg value; no INCONSISTENT check.
        errors: "status" (per-sample status, never raises for a bad sample) or "raise"
            (FKError naming the first bad sample); default "raise" for a single (4,) input,
            "status" for a batch.
        backend: "numpy" or "c" (generated C99, the same statuses; method="closed" with
            refine=False only; raw_theta is NaN there for non-finite/non-positive input).
        """
        if method not in METHODS:
            raise InputError(f"method must be one of {METHODS}; got {method!r}")
        use_c = _use_c(backend)
        if use_c and (method != "closed" or refine or legs is not None):
            raise InputError("backend='c' supports method='closed' with refine=False and no "
                             f"legs only; got method={method!r}, refine={refine!r}, "
                             f"legs={legs!r}")
        excluded = None
        if legs is not None:
            try:
                chosen = sorted(int(k) for k in legs)
            except (TypeError, ValueError):
                raise InputError(f"legs must be three leg indices in 0..3; got {legs!r}") from None
            if len(chosen) != 3 or len(set(chosen)) != 3 or not set(chosen) <= {0, 1, 2, 3}:
                raise InputError(f"legs must be three distinct leg indices in 0..3; got {legs!r}")
            if method != "closed" or refine:
                raise InputError("legs=... runs its own Newton solve; leave method and refine "
                                 f"at their defaults (got method={method!r}, refine={refine})")
            excluded = ({0, 1, 2, 3} - set(chosen)).pop()
        sigma = as_positive_scalar(sigma, "sigma", "m")
        factor = as_positive_scalar(factor, "factor", "1")
        r = as_float_array(rho, "rho", 4, "m", finite=False)
        if errors is None:
            errors = "raise" if r.ndim == 1 else "status"
        if errors not in ("raise", "status"):
            raise InputError(f"errors must be 'raise' or 'status'; got {errors!r}")
        shape = r.shape[:-1]
        flat = r.reshape(-1, 4)
        n = flat.shape[0]
        if use_c:
            out = cbackend.fk(self._c, flat, sigma, factor, self.half_range)
            if errors == "raise" and out["bad"]:
                _raise_first(out["status"], shape, flat)
            return FKResult._from_flat(shape, method, out["theta"], out["residual"],
                                       out["redundancy"], out["status"], out["raw_theta"])
        if method == "closed" and not refine and excluded is None and n > FK_CHUNK:
            return _fk_in_chunks(self, flat, shape, errors, sigma=sigma, factor=factor)
        if theta0 is None:
            t0 = np.zeros((n, 3))
        else:
            t0 = np.broadcast_to(as_float_array(theta0, "theta0", 3, "rad", finite=True),
                                 shape + (3,)).reshape(-1, 3)

        status = np.zeros(n, dtype=np.int64)
        # in degraded mode the excluded (known bad) sensor is not checked
        used = flat if excluded is None else np.delete(flat, excluded, axis=-1)
        finite_each = np.isfinite(used)
        good = forward.rows_all(finite_each & (used > 0))
        if good.all():  # the common case: no per-sample fix-up passes
            work = flat
        else:
            finite = forward.rows_all(finite_each)
            status[~finite] = Status.NON_FINITE
            status[finite & ~good] = Status.NON_POSITIVE
            work = np.where(good[:, None], flat, 1.0)

        def flag(mask, code):
            if mask.any():  # usually not: one pass instead of three
                status[(status == Status.OK) & mask] = code

        if excluded is not None:
            theta, conv, sing0, sing1, wrong = forward.three_legs(self._c, work, excluded, t0)
            flag(sing0, Status.SINGULAR)
            flag(~conv, Status.NOT_CONVERGED)
            flag(sing1, Status.SINGULAR)
            flag(wrong, Status.WRONG_BRANCH)
            _, redundancy, legs_res = forward.leg_check(self._c, work, theta)
            residual = np.sqrt(np.mean(np.delete(legs_res, excluded, axis=-1) ** 2, axis=-1))
            explained_check = False
        elif method == "closed":
            out = forward.closed(self._c, work)
            theta = out["theta"]
            flag(~((out["reach"] > 0) & (out["circle_disc"] >= 0)
                   & forward.rows_all(np.isfinite(theta))), Status.UNREACHABLE)
            flag(out["circle_margin"] < 2 * factor * sigma, Status.SINGULAR)
            residual, redundancy = out["residual"], out["redundancy"]
            explained_check = False
        else:
            if method == "quasi-closed":
                theta, conv = forward.quasi_closed(self._c, work, t0, track=track)
            else:
                theta, conv = forward.least_squares(self._c, work, t0)
            flag(~conv, Status.NOT_CONVERGED)
            residual = redundancy = None
            explained_check = True
        if refine:
            theta, conv = forward.refine(self._c, work, theta)
            flag(~conv, Status.NOT_CONVERGED)
            residual = redundancy = None
            explained_check = True
        if residual is None:
            residual, redundancy, _ = forward.leg_check(self._c, work, theta)
        if excluded is None:
            flag(~(np.abs(redundancy) <= factor * sigma), Status.INCONSISTENT)
        else:
            flag(~(residual <= factor * sigma), Status.NOT_CONVERGED)
        if explained_check:
            # The part of the residual a pose could explain must vanish at a solution.
            explained = np.sqrt(np.maximum(4 * residual**2 - redundancy**2, 0.0))
            flag(~(explained <= 2 * factor * sigma), Status.NOT_CONVERGED)
        flag(forward.rows_any(np.abs(theta) > self.half_range + WORKSPACE_TOL),
             Status.OUT_OF_WORKSPACE)

        raw = theta.copy()
        ok = status == Status.OK
        if not ok.all():
            theta = np.where(ok[:, None], theta, np.nan)
            if not good.all():
                residual = np.where(good, residual, np.nan)
                redundancy = np.where(good, redundancy, np.nan)
            if errors == "raise":
                _raise_first(status, shape, flat)
        return FKResult._from_flat(shape, method, theta, residual, redundancy, status, raw)

    # -- workspace --------------------------------------------------------------------------
    def workspace_scan(self, half_range: float = math.pi / 3, step: float = math.radians(3),
                       rcond_threshold: float = 1e-8, det_threshold: float = 0.05,
                       error_threshold: float = 1e-10) -> WorkspaceScan:
        """Scan the cube |theta_i| <= half_range (rad) on a grid of spacing ``step`` (rad).

        Reports the minimum reciprocal condition number of J^T J (4-leg Jacobian; below
        ``rcond_threshold`` is singular, the textbook check), the minimum |det M| of the
        closed form's 2x2 (below ``det_threshold`` it uses its circle branch or is close to),
        and the maximum closed-form round-trip error (above ``error_threshold`` rad flagged).
        """
        from .workspace import scan

        return scan(self, half_range, step, rcond_threshold, det_threshold, error_threshold)

    @classmethod
    def from_legs(cls, model, half_range: float = math.pi / 6):
        """The shoulder of a general LegModel (seeded Gauss-Newton FK), see legshoulder."""
        from .legshoulder import LegShoulder

        return LegShoulder(model, half_range=half_range)


def _fk_in_chunks(shoulder: Shoulder, flat: np.ndarray, shape: tuple, errors: str,
                  **kw) -> FKResult:
    """``shoulder.fk`` (closed form, numpy) over rows ``flat`` (n, 4), FK_CHUNK at a time,
    so every pass of the status pipeline runs on cache-resident arrays."""
    n = flat.shape[0]
    theta, raw = np.empty((n, 3)), np.empty((n, 3))
    residual, redundancy, status = np.empty(n), np.empty(n), np.empty(n, dtype=np.int64)
    for s in range(0, n, FK_CHUNK):
        e = min(s + FK_CHUNK, n)
        r = shoulder.fk(flat[s:e], errors="status", **kw)
        theta[s:e], raw[s:e], status[s:e] = r.theta, r.raw_theta, r.status
        residual[s:e], redundancy[s:e] = r.residual, r.redundancy
    if errors == "raise" and np.any(status != Status.OK):
        _raise_first(status, shape, flat)
    return FKResult._from_flat(shape, "closed", theta, residual, redundancy, status, raw)


def _raise_first(status: np.ndarray, shape: tuple, flat: np.ndarray):
    """Raise FKError naming the first sample whose status is not OK."""
    k = int(np.flatnonzero(status != Status.OK)[0])
    idx = np.unravel_index(k, shape) if shape else ()
    code = Status(int(status[k]))
    raise FKError(f"fk failed for sample {tuple(int(i) for i in idx)}: "
                  f"{code.name} ({code.reason}); rho = {flat[k].tolist()} m",
                  index=tuple(int(i) for i in idx), status=int(code))


from .workspace import WorkspaceScan  # noqa: E402  (circular-import-safe: type only)
