"""How :meth:`Shoulder.fk` runs: its options, validated once, and one strategy per method.

:class:`FKOptions` holds every option of ``Shoulder.fk`` after validation.  A strategy
takes the chunk of valid leg lengths and returns an :class:`Estimate` (the pose, the
residuals if it has them, and the flags it raises); :func:`run` applies the shared status
rules, in the order of :class:`Status`, and assembles the :class:`FKResult`.

Strategies: :func:`closed` (exact closed form), :func:`quasi_closed` (the paper's),
:func:`least_squares` (SciPy), :func:`three_legs` (degraded mode); :func:`refine`
(Gauss-Newton, maximum likelihood) runs after any four-leg one.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from . import cbackend, forward
from ._arrays import as_float_array, as_positive_scalar
from .errors import FKError, InputError
from .generated import schema
from .status import Status

METHODS = ("closed", "quasi-closed", "least-squares")
BACKENDS = ("numpy", "c")
#: Samples per pass of the status pipeline: the arrays of a chunk stay in cache and the
#: memory above the inputs stays bounded, whatever the batch size.
FK_CHUNK = forward.CLOSED_CHUNK


def use_c(backend: str) -> bool:
    """True for the C backend; InputError for anything but "numpy" or "c"."""
    if backend not in BACKENDS:
        raise InputError(f"backend must be one of {BACKENDS}; got {backend!r}")
    return backend == "c"


@dataclass(frozen=True)
class FKOptions:
    """The options of :meth:`Shoulder.fk`, validated (see its docstring for meanings)."""

    method: str = "closed"
    refine: bool = False
    sigma: float = schema.DEFAULT_SIGMA
    factor: float = schema.DEFAULT_FACTOR
    track: bool = False
    excluded: int | None = None  # the leg left out in three-leg mode (0-based)
    errors: str | None = None  # None: "raise" for one (4,) sample, "status" for a batch
    backend: str = "numpy"

    @classmethod
    def parse(cls, method="closed", *, refine=False, sigma=schema.DEFAULT_SIGMA,
              factor=schema.DEFAULT_FACTOR, track=False, legs=None, errors=None,
              backend="numpy") -> FKOptions:
        """Validate the keyword arguments of ``Shoulder.fk``; InputError names the bad one."""
        if method not in METHODS:
            raise InputError(f"method must be one of {METHODS}; got {method!r}")
        c_backend = use_c(backend)
        if c_backend and (method != "closed" or refine or legs is not None):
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
        if errors not in (None, "raise", "status"):
            raise InputError(f"errors must be 'raise' or 'status'; got {errors!r}")
        return cls(method=method, refine=bool(refine),
                   sigma=as_positive_scalar(sigma, "sigma", "m"),
                   factor=as_positive_scalar(factor, "factor", "1"), track=bool(track),
                   excluded=excluded, errors=errors, backend=backend)


class Estimate(NamedTuple):
    """What a strategy found for a chunk of n samples.

    theta (n, 3) rad; residual, redundancy (n) m or None (then computed from the legs);
    flags: (mask, Status) pairs in the order they apply; explained_check: also require
    the part of the residual that a pose could explain to vanish (iterative solvers)."""

    theta: np.ndarray
    residual: np.ndarray | None
    redundancy: np.ndarray | None
    flags: tuple
    explained_check: bool


def closed(c: tuple, rho: np.ndarray, theta0: np.ndarray, opts: FKOptions) -> Estimate:
    """The exact closed form (generated ``fk_closed``); UNREACHABLE where no real rotation
    exists, SINGULAR where the circle branch's two candidates fit the noise alike."""
    out = forward.closed(c, rho)
    theta = out.theta
    unreachable = ~((out.reach > 0) & (out.circle_disc >= 0)
                    & forward.rows_all(np.isfinite(theta)))
    singular = out.circle_margin < 2 * opts.factor * opts.sigma
    return Estimate(theta, out.residual, out.redundancy,
                    ((unreachable, Status.UNREACHABLE), (singular, Status.SINGULAR)), False)


def quasi_closed(c: tuple, rho: np.ndarray, theta0: np.ndarray, opts: FKOptions) -> Estimate:
    """The paper's method (eq 12 closed, eq 16 by SLSQP) from ``theta0``."""
    theta, conv = forward.quasi_closed(c, rho, theta0, track=opts.track)
    return Estimate(theta, None, None, ((~conv, Status.NOT_CONVERGED),), True)


def least_squares(c: tuple, rho: np.ndarray, theta0: np.ndarray, opts: FKOptions) -> Estimate:
    """SciPy ``least_squares`` on the four leg residuals from ``theta0``."""
    theta, conv = forward.least_squares(c, rho, theta0)
    return Estimate(theta, None, None, ((~conv, Status.NOT_CONVERGED),), True)


def three_legs(c: tuple, rho: np.ndarray, theta0: np.ndarray, opts: FKOptions) -> Estimate:
    """Degraded mode: every solution of the three legs other than ``opts.excluded``, the one
    nearest ``theta0`` (:func:`forward.three_legs` for the rule): SINGULAR where another
    candidate is as plausible, the three legs are too ill-conditioned for the noise, or an
    odd number of solutions was found (one is missing),
    NOT_CONVERGED where the plausible candidate's polish did not converge, WRONG_BRANCH where
    no candidate is within THREE_THETA0_TOL (plus noise) of theta0.  The residual is the RMS
    over the three legs, the redundancy the (informational) four-leg value."""
    sol = forward.three_legs(c, rho, opts.excluded, theta0, opts.sigma, opts.factor)
    _, redundancy, legs_res = forward.leg_check(c, rho, sol.theta)
    residual = np.sqrt(np.mean(np.delete(legs_res, opts.excluded, axis=-1) ** 2, axis=-1))
    flags = ((sol.ambiguous, Status.SINGULAR), (sol.ill_conditioned, Status.SINGULAR),
             (sol.merging, Status.SINGULAR), (sol.incomplete, Status.SINGULAR),
             (sol.not_converged, Status.NOT_CONVERGED),
             (sol.no_candidate, Status.WRONG_BRANCH))
    return Estimate(sol.theta, residual, redundancy, flags, False)


def refine(c: tuple, rho: np.ndarray, est: Estimate) -> Estimate:
    """Gauss-Newton on the four legs from a strategy's estimate (maximum likelihood)."""
    theta, conv = forward.refine(c, rho, est.theta)
    return Estimate(theta, None, None, est.flags + ((~conv, Status.NOT_CONVERGED),), True)


STRATEGIES = {"closed": closed, "quasi-closed": quasi_closed, "least-squares": least_squares}


def _statuses(c: tuple, rho: np.ndarray, est: Estimate, status: np.ndarray, opts: FKOptions,
              half_range: float):
    """Apply the strategy's flags, then the shared checks, to ``status`` (in place: a code
    is set only where none is yet).  Returns (residual, redundancy)."""

    def flag(mask, code):
        if mask.any():  # usually not: one pass instead of three
            status[(status == Status.OK) & mask] = code

    for mask, code in est.flags:
        flag(mask, code)
    residual, redundancy = est.residual, est.redundancy
    if residual is None:
        residual, redundancy, _ = forward.leg_check(c, rho, est.theta)
    if opts.excluded is None:
        flag(~(np.abs(redundancy) <= opts.factor * opts.sigma), Status.INCONSISTENT)
    else:
        flag(~(residual <= opts.factor * opts.sigma), Status.NOT_CONVERGED)
    if est.explained_check:
        # The part of the residual a pose could explain must vanish at a solution.
        explained = np.sqrt(np.maximum(4 * residual**2 - redundancy**2, 0.0))
        flag(~(explained <= 2 * opts.factor * opts.sigma), Status.NOT_CONVERGED)
    flag(forward.rows_any(np.abs(est.theta) > half_range + schema.WORKSPACE_TOL),
         Status.OUT_OF_WORKSPACE)
    return residual, redundancy


def _chunk(c: tuple, flat: np.ndarray, theta0: np.ndarray, opts: FKOptions,
           half_range: float) -> tuple:
    """(theta, residual, redundancy, status, raw_theta) of rows ``flat`` (n, 4) on numpy."""
    n = flat.shape[0]
    status = np.zeros(n, dtype=np.int64)
    # in degraded mode the excluded (known bad) sensor is not checked
    used = flat if opts.excluded is None else np.delete(flat, opts.excluded, axis=-1)
    finite_each = np.isfinite(used)
    good = forward.rows_all(finite_each & (used > 0))
    if good.all():  # the common case: no per-sample fix-up passes
        work = flat
    else:
        finite = forward.rows_all(finite_each)
        status[~finite] = Status.NON_FINITE
        status[finite & ~good] = Status.NON_POSITIVE
        work = np.where(good[:, None], flat, 1.0)
    if opts.excluded is not None:
        est = three_legs(c, work, theta0, opts)
    else:
        est = STRATEGIES[opts.method](c, work, theta0, opts)
        if opts.refine:
            est = refine(c, work, est)
    residual, redundancy = _statuses(c, work, est, status, opts, half_range)
    theta, raw = est.theta, est.theta.copy()
    if not (status == Status.OK).all():
        theta = np.where((status == Status.OK)[:, None], theta, np.nan)
        if not good.all():
            residual = np.where(good, residual, np.nan)
            redundancy = np.where(good, redundancy, np.nan)
    return theta, residual, redundancy, status, raw


def run(c: tuple, half_range: float, rho, theta0, opts: FKOptions):
    """``Shoulder.fk``: validate the arrays, run the strategy chunk by chunk (one pass
    for quasi-closed tracking, whose warm start runs through the whole batch), apply the
    ``errors`` policy.  Returns (shape, theta, residual, redundancy, status, raw_theta) with
    per-sample arrays flattened to (n, ...)."""
    r = as_float_array(rho, "rho", 4, "m", finite=False)
    errors = opts.errors or ("raise" if r.ndim == 1 else "status")
    shape = r.shape[:-1]
    flat = r.reshape(-1, 4)
    n = flat.shape[0]
    if opts.backend == "c":
        out = cbackend.fk(c, flat, opts.sigma, opts.factor, half_range)
        parts = (out.theta, out.residual, out.redundancy, out.status, out.raw_theta)
    else:
        if theta0 is None:
            t0 = np.zeros((n, 3))
        else:
            t0 = np.broadcast_to(as_float_array(theta0, "theta0", 3, "rad", finite=True),
                                 shape + (3,)).reshape(-1, 3)
        step = n if (opts.track or n <= FK_CHUNK) else FK_CHUNK
        if step == n:
            parts = _chunk(c, flat, t0, opts, half_range)
        else:
            parts = (np.empty((n, 3)), np.empty(n), np.empty(n), np.empty(n, dtype=np.int64),
                     np.empty((n, 3)))
            for s in range(0, n, step):
                e = min(s + step, n)
                for dst, src in zip(parts, _chunk(c, flat[s:e], t0[s:e], opts, half_range),
                                    strict=True):
                    dst[s:e] = src
    if errors == "raise":
        status = parts[3]
        if np.any(status != Status.OK):
            raise_first(status, shape, flat)
    return (shape, *parts)


def raise_first(status: np.ndarray, shape: tuple, flat: np.ndarray):
    """Raise FKError naming the first sample whose status is not OK."""
    k = int(np.flatnonzero(status != Status.OK)[0])
    idx = np.unravel_index(k, shape) if shape else ()
    code = Status(int(status[k]))
    raise FKError(f"fk failed for sample {tuple(int(i) for i in idx)}: "
                  f"{code.name} ({code.reason}); rho = {flat[k].tolist()} m",
                  index=tuple(int(i) for i in idx), status=int(code))
