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

import math
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from shoulder_sym._arrays import as_float_array, as_positive_scalar
from shoulder_sym.errors import FKError, InputError
from shoulder_sym.generated import kinematics as gen
from shoulder_sym.generated import schema
from shoulder_sym.kinematics import cbackend, fast, forward
from shoulder_sym.status import Status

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
    theta0_tol: float = schema.THREE_THETA0_TOL  # three legs: the guess tolerance (rad)
    errors: str | None = None  # None: "raise" for one (4,) sample, "status" for a batch
    backend: str = "numpy"

    @classmethod
    def parse(cls, method="closed", *, refine=False, sigma=schema.DEFAULT_SIGMA,
              factor=schema.DEFAULT_FACTOR, track=False, legs=None, errors=None,
              backend="numpy", theta0_tol=None) -> FKOptions:
        """Validate the keyword arguments of ``Shoulder.fk``; InputError names the bad one."""
        if method not in METHODS:
            raise InputError(f"method must be one of {METHODS}; got {method!r}")
        c_backend = use_c(backend)
        if c_backend and (method != "closed" or refine):
            raise InputError("backend='c' supports method='closed' with refine=False only; "
                             f"got method={method!r}, refine={refine!r}")
        for name, value in (("refine", refine), ("track", track)):
            if not isinstance(value, (bool, np.bool_)):
                raise InputError(f"{name} must be True or False; got {value!r}")
        if track and method != "quasi-closed":
            raise InputError("track=True warm-starts the quasi-closed method only; got "
                             f"method={method!r}")
        excluded = None
        if legs is not None:
            chosen = _leg_indices(legs)
            if method != "closed" or refine:
                raise InputError("legs=... runs its own Newton solve; leave method and refine "
                                 f"at their defaults (got method={method!r}, refine={refine})")
            excluded = ({0, 1, 2, 3} - set(chosen)).pop()
        if theta0_tol is not None and legs is None:
            raise InputError("theta0_tol is the three-leg mode's guess tolerance; give legs= "
                             f"too (got theta0_tol={theta0_tol!r} without legs)")
        tol = (schema.THREE_THETA0_TOL if theta0_tol is None
               else as_positive_scalar(theta0_tol, "theta0_tol", "rad"))
        if not tol < math.pi / (2 * schema.THREE_MARGIN):
            raise InputError(f"theta0_tol must be < pi / {2 * schema.THREE_MARGIN:g} rad (the "
                             "margin THREE_MARGIN * theta0_tol then stays below pi/2); got "
                             f"{theta0_tol!r}")
        if errors not in (None, "raise", "status"):
            raise InputError(f"errors must be 'raise' or 'status'; got {errors!r}")
        return cls(method=method, refine=bool(refine),
                   sigma=as_positive_scalar(sigma, "sigma", "m"),
                   factor=as_positive_scalar(factor, "factor", "1"), track=bool(track),
                   excluded=excluded, theta0_tol=tol, errors=errors, backend=backend)


def _leg_indices(legs) -> list[int]:
    """``legs`` as three distinct sorted ints in 0..3; InputError for anything else (floats
    such as 1.9, bools, strings such as "012" are refused, never truncated)."""
    if isinstance(legs, (str, bytes)) or not hasattr(legs, "__iter__"):
        raise InputError(f"legs must be a sequence of three leg indices (int) in 0..3; "
                         f"got {legs!r}")
    items = list(legs)
    if not all(isinstance(k, (int, np.integer)) and not isinstance(k, (bool, np.bool_))
               for k in items):
        raise InputError(f"legs must hold integers (leg indices 0..3, not floats or bools); "
                         f"got {legs!r}")
    chosen = sorted(int(k) for k in items)
    if len(chosen) != 3 or len(set(chosen)) != 3 or not set(chosen) <= {0, 1, 2, 3}:
        raise InputError(f"legs must be three distinct leg indices in 0..3; got {legs!r}")
    return chosen


def start_poses(theta0, shape: tuple) -> np.ndarray:
    """``theta0`` validated (numeric, finite, (..., 3) rad, broadcast to ``shape`` + (3,)) as
    (n, 3); home (a zero-stride view, no memory per sample) if None.  Validated for every
    method and backend, also where it is not used (method="closed", backend="c")."""
    n = math.prod(shape)
    if theta0 is None:
        return np.broadcast_to(np.zeros(3), (n, 3))
    t = as_float_array(theta0, "theta0", 3, "rad", finite=True)
    try:
        t = np.broadcast_to(t, shape + (3,))
    except ValueError:
        raise InputError(f"theta0 must broadcast to rho's leading shape plus (3,), i.e. "
                         f"{shape + (3,)} (rad); got shape {t.shape}") from None
    return t.reshape(n, 3)


class Estimate(NamedTuple):
    """What a strategy found for a chunk of n samples.

    theta (n, 3) rad; residual, redundancy (n) m and null (n, 4) or None (then computed
    from the legs); closed: the closed form's outputs if the strategy ran it; flags:
    (mask, Status) pairs in the order they apply; polish: Gauss-Newton the samples whose
    answer is not within the noise of the maximum-likelihood pose (the closed form), else
    such samples are NOT_CONVERGED (iterative solvers)."""

    theta: np.ndarray
    residual: np.ndarray | None
    redundancy: np.ndarray | None
    null: np.ndarray | None
    closed: object
    flags: tuple
    branches: np.ndarray | None = None  # three legs: every distinct candidate (n, M, 3)


def closed(c: tuple, rho: np.ndarray, theta0: np.ndarray, opts: FKOptions,
           first=None) -> Estimate:
    """The exact closed form (generated ``fk_closed``, or ``first``: its outputs from the fast
    pass, :class:`fast.FirstPass`); UNREACHABLE where no real rotation exists, SINGULAR
    where the circle branch's two candidates fit the noise alike."""
    out = forward.closed(c, rho) if first is None else first
    theta = out.theta
    unreachable = ~((out.reach > 0) & (out.circle_disc >= 0)
                    & forward.rows_all(np.isfinite(theta)))
    singular = out.circle_margin < 2 * opts.factor * opts.sigma
    return Estimate(theta, out.residual, out.redundancy, out.null, out,
                    ((unreachable, Status.UNREACHABLE), (singular, Status.SINGULAR)))


def quasi_closed(c: tuple, rho: np.ndarray, theta0: np.ndarray, opts: FKOptions) -> Estimate:
    """The paper's method (eq 12 closed, eq 16 by SLSQP) from ``theta0``."""
    theta, conv = forward.quasi_closed(c, rho, theta0, track=opts.track)
    return Estimate(theta, None, None, None, None, ((~conv, Status.NOT_CONVERGED),))


def least_squares(c: tuple, rho: np.ndarray, theta0: np.ndarray, opts: FKOptions) -> Estimate:
    """SciPy ``least_squares`` on the four leg residuals from ``theta0``."""
    theta, conv = forward.least_squares(c, rho, theta0)
    return Estimate(theta, None, None, None, None, ((~conv, Status.NOT_CONVERGED),))


def three_legs(c: tuple, rho: np.ndarray, theta0: np.ndarray, opts: FKOptions,
               half_range: float = math.pi / 6, model=None) -> Estimate:
    """Degraded mode: every solution of the three legs other than ``opts.excluded``, chosen
    by :func:`forward.select_candidate`'s rule (with theta0: the nearest, OK only when no
    other lies within THREE_MARGIN * theta0_tol; without (rows of NaN): the one in the
    declared workspace): SINGULAR where another candidate is as plausible, the three legs
    are too ill-conditioned for the noise, or an odd number of solutions was found (one is
    missing), NOT_CONVERGED where the plausible candidate's polish did not converge,
    WRONG_BRANCH where no candidate is within theta0_tol (plus noise) of theta0,
    OUT_OF_WORKSPACE (no theta0) where no candidate is in the workspace, UNREACHABLE
    (no theta0) where there is none.  The residual is the RMS over the three legs, the
    redundancy the (informational) four-leg value.  ``model``: a general model's
    (parameters, offsets) (its seeds from ``c``, its seed model, at rho - offsets; polished
    on its own legs), None for eq 8."""
    if model is None:
        sol = forward.three_legs(c, rho, opts.excluded, theta0, opts.sigma, opts.factor,
                                 opts.theta0_tol, half_range)
        lc = forward.leg_check(c, rho, sol.theta)
    else:
        m = model[0]
        sol = forward.three_legs(c, rho, opts.excluded, theta0, opts.sigma, opts.factor,
                                 opts.theta0_tol, half_range, model)
        with np.errstate(all="ignore"):  # arrays in, (n, ...) arrays out
            lc = gen.legmodel_leg_check(*m, *np.ascontiguousarray(rho.T),
                                        *np.ascontiguousarray(sol.theta.T))
    residual = np.sqrt(np.mean(np.delete(lc.leg_residuals, opts.excluded, axis=-1) ** 2,
                               axis=-1))
    flags = ((sol.ambiguous, Status.SINGULAR), (sol.ill_conditioned, Status.SINGULAR),
             (sol.merging, Status.SINGULAR), (sol.incomplete, Status.SINGULAR),
             (sol.not_converged, Status.NOT_CONVERGED),
             (sol.no_candidate, Status.WRONG_BRANCH))
    if sol.outside is not None:
        flags += ((sol.outside, Status.OUT_OF_WORKSPACE), (sol.unreachable, Status.UNREACHABLE))
    return Estimate(sol.theta, residual, lc.redundancy, lc.null, None, flags, sol.branches)


def refine(c: tuple, rho: np.ndarray, est: Estimate) -> Estimate:
    """Gauss-Newton on the four legs from a strategy's estimate (maximum likelihood)."""
    theta, conv = forward.refine(c, rho, est.theta)
    return Estimate(theta, None, None, None, est.closed,
                    est.flags + ((~conv, Status.NOT_CONVERGED),))


STRATEGIES = {"closed": closed, "quasi-closed": quasi_closed, "least-squares": least_squares}


def _flag(status: np.ndarray, mask: np.ndarray, code: Status) -> None:
    """Set ``code`` where ``mask`` holds and no code is set yet."""
    if mask.any():  # usually not: one pass instead of three
        status[(status == Status.OK) & mask] = code


def _explained(residual: np.ndarray, redundancy: np.ndarray) -> np.ndarray:
    """|r - (n.r) n| (m): the part of the leg residual r that a change of pose explains
    (r has 4 legs, RMS ``residual``; n.r = ``redundancy``).  0 at the maximum-likelihood
    pose; its square over sigma^2 is the Cramer-Rao distance to it, to first order."""
    return np.sqrt(np.maximum(4 * residual**2 - redundancy**2, 0.0))


class Checked(NamedTuple):
    """A polished four-leg pose with its leg check: theta (n, 3) rad, residual, redundancy
    (n) m, null (n, 4), converged (n)."""

    theta: np.ndarray
    residual: np.ndarray
    redundancy: np.ndarray
    null: np.ndarray
    converged: np.ndarray


_TWO_PI = 6.283185307179586
_PI = 3.141592653589793


def _wrap(a: np.ndarray) -> np.ndarray:
    """a - 2 pi rint(a / 2 pi): into [-pi, pi] (the C polish's wrap, the same operations)."""
    return a - _TWO_PI * np.rint(a / _TWO_PI)


def _canonical(theta: np.ndarray) -> np.ndarray:
    """ZYX angles (n, 3) of the rotations ``theta`` describes, canonical: theta_x, theta_z in
    [-pi, pi] and |theta_y| <= pi/2 (the other set, (x + pi, +-pi - y, z + pi), mapped back),
    so that two polishes that end on one rotation give one pose (as C's canonical)."""
    th = _wrap(theta)
    other = np.abs(th[:, 1]) > _PI / 2
    if np.any(other):
        t = th[other]
        t[:, 0] = _wrap(t[:, 0] + _PI)
        t[:, 1] = np.where(t[:, 1] > 0.0, _PI - t[:, 1], -_PI - t[:, 1])
        t[:, 2] = _wrap(t[:, 2] + _PI)
        th[other] = t
    return th


def _polish(c: tuple, rho: np.ndarray, theta: np.ndarray) -> Checked:
    """Gauss-Newton to the maximum-likelihood pose from ``theta``, with its leg check; the
    polished angles canonical (:func:`_canonical`)."""
    th, conv = forward.refine(c, rho, theta)
    return _checked(c, rho, th, conv)


def _checked(c: tuple, rho: np.ndarray, th: np.ndarray, conv: np.ndarray) -> Checked:
    """Polished poses ``th`` (converged: ``conv``) made canonical, with their leg check."""
    finite = forward.rows_all(np.isfinite(th))  # as C: a non-finite pose is left as it is
    if finite.any():
        th[finite] = _canonical(th[finite])
    lc = forward.leg_check_jacobian(c, rho, th)
    return Checked(th, lc.residual, lc.redundancy, lc.null, conv)


#: Candidates stop their polish within NEAR_FACTOR Cramer-Rao units of the answer
#: (:func:`_polish_candidates`); a module attribute so that a test can switch it off (0).
NEAR_FACTOR = schema.NEAR_FACTOR


def _polish_candidates(c: tuple, rho: np.ndarray, start: np.ndarray, answer: np.ndarray,
                       jac: np.ndarray, near_ml: np.ndarray, sigma: float):
    """:func:`_polish` of ambiguity candidates ``start`` against their samples' answers
    ``answer`` (J there: ``jac``): where the answer is within ACCEPT_FACTOR sigma of its
    maximum-likelihood pose (``near_ml``), a polish stops once an iterate is within
    NEAR_FACTOR Cramer-Rao units of it: it would converge onto that pose, no distinct
    solution (why: shoulder_kinematics.c, gauss_newton; the same rule and operations).
    Returns (Checked, stopped); the rows of stopped candidates hold no pose (NaN)."""
    def stop(idx, th):
        return near_ml[idx] & (_cr_distance(jac[idx], answer[idx], th, sigma) < NEAR_FACTOR)

    th, conv, stopped = forward.gauss_newton(c, rho, start, stop=stop)
    n = th.shape[0]
    got = Checked(np.full((n, 3), np.nan), np.full(n, np.nan), np.full(n, np.nan),
                  np.full((n, 4), np.nan), np.zeros(n, dtype=bool))
    keep = np.flatnonzero(~stopped)
    if keep.size:
        part = _checked(c, rho[keep], th[keep], conv[keep])
        for dst, src in zip(got, part, strict=True):
            dst[keep] = src
    return got, stopped


def _cr_distance(jac: np.ndarray, theta: np.ndarray, other: np.ndarray,
                 sigma: float) -> np.ndarray:
    """|J (other - theta)| / sigma with J = J(theta) (n, 4, 3) given: the operations of C's
    cramer_rao_distance, in its order."""
    dx = other - theta
    s = np.zeros(theta.shape[0])
    for i in range(4):
        d = jac[:, i, 0] * dx[:, 0] + jac[:, i, 1] * dx[:, 1] + jac[:, i, 2] * dx[:, 2]
        s += d * d
    return np.sqrt(s) / sigma


def _cramer_rao_distance(c: tuple, theta: np.ndarray, other: np.ndarray,
                         sigma: float) -> np.ndarray:
    """|J(theta) (other - theta)| / sigma: how many noise units apart two poses are."""
    th = np.atleast_2d(theta)
    return _cr_distance(forward.ik_jacobian(c, th), th, np.atleast_2d(other),
                        sigma).reshape(np.shape(theta)[:-1])


class Batch(NamedTuple):
    """Per-sample arrays of a whole batch after the first (chunked) pass of :func:`run`.

    rho: the leg lengths the solver saw (invalid rows replaced by 1.0); theta, raw_theta
    (n, 3) rad; residual, redundancy (n) m; null (n, 4); status (n); valid (n): the input
    was finite and positive; far (n): the answer is not within ACCEPT_FACTOR sigma of the
    maximum-likelihood pose; screen (n, 2): the closed form's alternatives to test;
    closed_theta (n, 3): the closed form's answer, a candidate for the iterative methods
    (None for the closed form itself)."""

    rho: np.ndarray
    theta: np.ndarray
    raw_theta: np.ndarray
    residual: np.ndarray
    redundancy: np.ndarray
    null: np.ndarray
    status: np.ndarray
    valid: np.ndarray
    far: np.ndarray
    screen: np.ndarray
    closed_theta: np.ndarray | None


def _chunk(c: tuple, flat: np.ndarray, theta0: np.ndarray, opts: FKOptions,
           first=None) -> tuple:
    """First pass over rows ``flat`` (n, 4): input checks, the strategy, its flags and the
    leg check; the fields of :class:`Batch` in order.  ``first``: the closed form's outputs
    for these rows (valid legs, method "closed"), not recomputed."""
    n = flat.shape[0]
    status = np.zeros(n, dtype=np.int64)
    work, good = _checked_legs(flat, status, opts.excluded)
    if first is not None:
        est = closed(c, work, theta0, opts, first)
    else:
        est = STRATEGIES[opts.method](c, work, theta0, opts)
        if opts.refine:
            est = refine(c, work, est)
    for mask, code in est.flags:
        _flag(status, mask, code)
    theta, residual, redundancy, null = est.theta, est.residual, est.redundancy, est.null
    if residual is None:
        lc = forward.leg_check(c, work, theta)
        residual, redundancy, null = lc.residual, lc.redundancy, lc.null
    cf = est.closed if est.closed is not None else forward.closed(c, work)
    with np.errstate(invalid="ignore"):
        far = ~(_explained(residual, redundancy) <= schema.ACCEPT_FACTOR * opts.sigma)
        screen = cf.alt_margin < schema.ALT_SCREEN * opts.sigma
    return (work, theta, theta.copy(), residual, redundancy, null, status, good, far, screen,
            None if est.closed is not None else cf.theta)


def _checked_legs(flat: np.ndarray, status: np.ndarray, excluded: int | None,
                  offset=0.0) -> tuple[np.ndarray, np.ndarray]:
    """The input checks of rows ``flat`` (n, 4) m: NON_FINITE / NON_POSITIVE into ``status``
    (rho - ``offset`` <= 0: a general model's sensor offsets); in degraded mode the excluded
    (known bad) sensor is not checked.  Returns (the rows with invalid ones replaced by
    offset + 1.0, valid (n))."""
    shifted = flat if isinstance(offset, float) and offset == 0.0 else flat - offset
    used = shifted if excluded is None else np.delete(shifted, excluded, axis=-1)
    finite_each = np.isfinite(used)
    good = forward.rows_all(finite_each & (used > 0))
    if good.all():  # the common case: no per-sample fix-up passes
        return flat, good
    finite = forward.rows_all(finite_each)
    status[~finite] = Status.NON_FINITE
    status[finite & ~good] = Status.NON_POSITIVE
    return np.where(good[:, None], flat, offset + 1.0), good


def _three_legs_run(c: tuple, half_range: float, flat: np.ndarray, t0: np.ndarray,
                    opts: FKOptions, model=None) -> tuple:
    """Degraded mode over rows ``flat`` (n, 4), FK_CHUNK rows at a time: the input checks,
    :func:`three_legs` and its flags, then :func:`_finish`'s three-leg checks.  Returns the
    parts of :func:`run` and the branches (n, M, 3) rad.  ``model``: see :func:`three_legs`."""
    n = flat.shape[0]
    offset = 0.0 if model is None else model[1]
    work = flat  # the caller's rows (read only) unless a chunk replaced invalid ones
    theta, null = np.empty((n, 3)), np.empty((n, 4))
    residual, redundancy = np.empty(n), np.empty(n)
    status = np.zeros(n, dtype=np.int64)
    valid = np.empty(n, dtype=bool)
    branches = np.empty((n, forward.M, 3))
    for s in range(0, n, FK_CHUNK):
        e = min(s + FK_CHUNK, n)
        st = status[s:e]
        chunk = flat[s:e]
        rows, valid[s:e] = _checked_legs(chunk, st, opts.excluded, offset)
        est = three_legs(c, rows, t0[s:e], opts, half_range, model)
        for mask, code in est.flags:
            _flag(st, mask, code)
        if rows is not chunk:  # invalid rows were replaced
            if work is flat:
                work = flat.copy()
            work[s:e] = rows
        theta[s:e], residual[s:e] = est.theta, est.residual
        redundancy[s:e], null[s:e], branches[s:e] = est.redundancy, est.null, est.branches
        del est, rows  # not held while the next chunk runs
    if not valid.all():  # no pose from the placeholder legs (as the C backend: NaN)
        theta[~valid] = np.nan
        branches[~valid] = np.nan
    none = np.zeros(n, dtype=bool)
    batch = Batch(work, theta, theta.copy(), residual, redundancy, null, status, valid, none,
                  np.zeros((n, 2), dtype=bool), None)
    return (*_finish(c, batch, opts, half_range), branches)


#: The per-sample fields of :class:`Batch` after ``rho`` and their trailing shape and
#: dtype, as :func:`_chunk` returns them (closed_theta: only for the iterative methods).
BATCH_LAYOUT = ((3,), np.float64), ((3,), np.float64), ((), np.float64), ((), np.float64), \
    ((4,), np.float64), ((), np.int64), ((), np.bool_), ((), np.bool_), ((2,), np.bool_), \
    ((3,), np.float64)


def _first_pass(c: tuple, flat: np.ndarray, theta0: np.ndarray, opts: FKOptions,
                step: int, first=None) -> Batch:
    """:func:`_chunk` over ``flat`` ``step`` rows at a time, each chunk's fields written
    into arrays of the whole batch (BATCH_LAYOUT, allocated before the first chunk so that
    the peak memory is the batch plus one chunk's work; no pieces kept and concatenated).
    The leg lengths stay the caller's rows (read only) unless a chunk replaced invalid
    ones."""
    n = flat.shape[0]
    out = [flat] + [np.empty((n,) + shape, dtype=dtype) for shape, dtype in BATCH_LAYOUT]
    if opts.method == "closed":
        out[-1] = None  # closed_theta: the closed form is the answer itself
    for s in range(0, n, step):
        rows = flat[s:s + step]
        part = _chunk(c, rows, theta0[s:s + step], opts,
                      None if first is None else first.rows(s, s + step))
        if part[0] is not rows:  # invalid rows were replaced by 1.0
            if out[0] is flat:
                out[0] = flat.copy()
            out[0][s:s + step] = part[0]
        for k in range(1, len(part)):
            if (part[k] is None) != (out[k] is None) or (
                    part[k] is not None and part[k].dtype != out[k].dtype):  # never cast
                raise TypeError(f"Batch field {Batch._fields[k]} is not as BATCH_LAYOUT")
            if part[k] is not None:
                out[k][s:s + step] = part[k]
        del part  # not held while the next chunk runs
    return Batch(*out)


def _accept(c: tuple, b: Batch, opts: FKOptions) -> None:
    """Second pass, four legs, on the samples that need it (in place on ``b``'s arrays).

    1. The explained part of the leg residual must be within ACCEPT_FACTOR sigma (the
       answer is then within that many noise units of the maximum-likelihood pose): the
       closed form is polished by Gauss-Newton where it is not; where it still is not
       (or for an iterative method) NOT_CONVERGED, unless the legs are inconsistent there
       (|redundancy| > factor sigma): then step 2 decides.
    2. Candidates: where a second, distinct pose passes the same test about as well,
       SINGULAR; where it passes clearly better, the closed form takes it and an
       iterative method is NOT_CONVERGED (it missed the pose); where no pose passes and
       the legs are inconsistent, INCONSISTENT.
    3. Consistency: |n . r| <= factor sigma, else INCONSISTENT.
    """
    status, far = b.status, b.far
    idx = np.flatnonzero(far & (status == Status.OK))
    if idx.size and opts.method == "closed" and not opts.refine:
        got = _polish(c, b.rho[idx], b.theta[idx])
        b.theta[idx], b.residual[idx] = got.theta, got.residual
        b.redundancy[idx], b.null[idx] = got.redundancy, got.null
        with np.errstate(invalid="ignore"):
            far[idx] = ~got.converged | ~(_explained(got.residual, got.redundancy)
                                          <= schema.ACCEPT_FACTOR * opts.sigma)
    # Off the maximum-likelihood pose although the legs may be consistent: the solver did
    # not get there. Where they are not (|redundancy| > factor sigma) the candidates below
    # decide: another pose may explain them (then it is the answer, or the iterative
    # method missed it), else INCONSISTENT.
    with np.errstate(invalid="ignore"):
        _flag(status, far & (np.abs(b.redundancy) <= opts.factor * opts.sigma),
              Status.NOT_CONVERGED)
    singular, missed, swapped = _ambiguous(c, b, opts)
    if swapped.any():  # a new answer has its own mirror: one more round for those
        singular |= _ambiguous(c, b, opts, only=swapped, swap=False)[0]
    _flag(status, singular, Status.SINGULAR)
    _flag(status, missed, Status.NOT_CONVERGED)
    _flag(status, far & ~(np.abs(b.redundancy) <= opts.factor * opts.sigma),
          Status.INCONSISTENT)
    _flag(status, ~(np.abs(b.redundancy) <= opts.factor * opts.sigma), Status.INCONSISTENT)


def _ambiguous(c: tuple, b: Batch, opts: FKOptions, only=None, swap: bool = True) -> tuple:
    """Where a second, distinct pose explains the legs about as well (n) -> SINGULAR.

    Candidates, for the samples still OK: the closed form's two alternatives (each row of
    eq 14 meets the unit circle twice; another pose can fit the legs only near the second
    point of a row, see derivation.closed_form.alternatives) where the other row's
    residual there is below ALT_SCREEN sigma; the mirror (-theta_x, -theta_y, theta_z) of
    the answer where its legs are within MIRROR_SCREEN sigma of the readings (beyond +-30
    deg the polish of a poor closed-form answer can land on the mirror of the truth); and
    for the iterative methods the closed form's own answer.  Each is polished by
    Gauss-Newton and accepted like an answer
    (converged, |redundancy| <= factor sigma, explained part within ACCEPT_FACTOR sigma);
    it counts when it is more than DISTINCT_FACTOR noise units from the answer.  Of the
    accepted poses (the answer too, if its redundancy passes) the one with the smallest
    |redundancy| wins; another distinct one within (AMBIGUITY_FACTOR sigma)^2 of its
    squared redundancy makes the sample SINGULAR.  Where a candidate wins, the closed form
    takes it as its answer (in place on ``b``); an iterative method missed it (e.g.
    quasi-closed stopping at a local minimum of eq 16): NOT_CONVERGED, never INCONSISTENT
    (which means that no pose explains the legs).  ``only``: restrict to these samples;
    ``swap=False``: flag only (the second round, for answers that a swap replaced).
    Returns (singular, missed, swapped) masks."""
    n = b.status.shape[0]
    out = np.zeros(n, dtype=bool)
    missed = np.zeros(n, dtype=bool)
    swapped = np.zeros(n, dtype=bool)
    ok = b.status == Status.OK
    if only is not None:
        ok &= only
    rows, starts = [], []
    for k, alternative in enumerate((gen.fk_alternative_0, gen.fk_alternative_1)):
        sel = np.flatnonzero(ok & b.screen[:, k])  # each row's alternative where it is needed
        if sel.size:
            with np.errstate(all="ignore"):
                rows.append(sel)
                starts.append(alternative(*c, *np.ascontiguousarray(b.rho[sel].T)))
    idx = np.flatnonzero(ok)
    flip = np.array([-1.0, -1.0, 1.0])
    for s in range(0, idx.size, FK_CHUNK):  # the mirror pair of assembly modes, by chunks
        part = idx[s:s + FK_CHUNK]
        mirror = b.theta[part] * flip  # (-theta_x, -theta_y, theta_z)
        with np.errstate(invalid="ignore"):
            gap = np.sqrt(np.sum((b.rho[part] - forward.ik(c, mirror)) ** 2, axis=-1))
        near = gap < schema.MIRROR_SCREEN * opts.sigma
        rows.append(part[near])
        starts.append(mirror[near])
    if b.closed_theta is not None:
        rows.append(idx)
        starts.append(b.closed_theta[idx])
    if not rows:
        return out, missed, swapped
    at = np.concatenate(rows)
    start = np.concatenate(starts)
    keep = forward.rows_all(np.isfinite(start))
    at, start = at[keep], start[keep]
    if at.size == 0:
        return out, missed, swapped
    sig = opts.sigma
    answer = b.theta[at]
    jac = forward.ik_jacobian(c, answer)
    with np.errstate(invalid="ignore"):
        near_ml = _explained(b.residual[at], b.redundancy[at]) <= schema.ACCEPT_FACTOR * sig
    got, stopped = _polish_candidates(c, b.rho[at], start, answer, jac, near_ml, sig)
    with np.errstate(invalid="ignore"):
        passes = (~stopped & got.converged & (np.abs(got.redundancy) <= opts.factor * sig)
                  & (_explained(got.residual, got.redundancy) <= schema.ACCEPT_FACTOR * sig))
        distinct = _cr_distance(jac, answer, got.theta, sig) > schema.DISTINCT_FACTOR
    cand = np.flatnonzero(passes & distinct)
    limit = (schema.AMBIGUITY_FACTOR * sig) * (schema.AMBIGUITY_FACTOR * sig)  # inf, never
    # OverflowError (** on a Python float), however large sigma is
    for i in np.unique(at[cand]):  # rare: samples with a second accepted pose
        sel = cand[at[cand] == i]
        thetas = [b.theta[i], *got.theta[sel]]
        r2 = [b.redundancy[i] ** 2, *got.redundancy[sel] ** 2]
        pool = ([0] if abs(b.redundancy[i]) <= opts.factor * sig else []) + list(
            range(1, len(thetas)))
        best = min(pool, key=lambda k: r2[k])
        near = [k for k in pool if k != best and r2[k] <= r2[best] + limit]
        if any(k == 0 or best == 0 or _cramer_rao_distance(c, thetas[best], thetas[k], sig)
               > schema.DISTINCT_FACTOR for k in near):
            out[i] = True
        elif best != 0 and b.closed_theta is not None:
            missed[i] = True
        elif best != 0 and swap:  # the closed form: a clearly better pose is the answer
            j = sel[best - 1]
            b.theta[i], b.residual[i] = got.theta[j], got.residual[j]
            b.redundancy[i], b.null[i] = got.redundancy[j], got.null[j]
            swapped[i] = True
    return out, missed, swapped


def _out_of_workspace(c: tuple, b: Batch, opts: FKOptions, half_range: float) -> np.ndarray:
    """Beyond the declared bound by more than the noise: |theta_i| > half_range +
    (factor + ACCEPT_FACTOR) sqrt(CRLB_ii) (+ WORKSPACE_TOL): the maximum-likelihood pose
    is within factor sqrt(CRLB_ii) of the truth, an accepted answer within ACCEPT_FACTOR
    noise units of it; so noise never takes a pose out of service (four legs; the
    three-leg mode keeps the plain bound)."""
    with np.errstate(invalid="ignore"):
        out = forward.rows_any(np.abs(b.theta) > half_range + schema.WORKSPACE_TOL)
    idx = np.flatnonzero(out & (b.status == Status.OK))
    if idx.size and opts.excluded is None:  # three legs: the plain bound
        J = forward.ik_jacobian(c, b.theta[idx])
        cov = np.linalg.inv(np.swapaxes(J, -1, -2) @ J)
        margin = ((opts.factor + schema.ACCEPT_FACTOR) * opts.sigma
                  * np.sqrt(np.diagonal(cov, axis1=-2, axis2=-1)))
        out[idx] = forward.rows_any(np.abs(b.theta[idx])
                                    > half_range + schema.WORKSPACE_TOL + margin)
    return out


def _finish(c: tuple, b: Batch, opts: FKOptions, half_range: float) -> tuple:
    """The shared checks after the first pass; (theta, residual, redundancy, status,
    raw_theta, detectable) with theta NaN where not OK."""
    status = b.status
    if opts.excluded is None:
        _accept(c, b, opts)
    else:
        _flag(status, ~(b.residual <= opts.factor * opts.sigma), Status.NOT_CONVERGED)
    _flag(status, _out_of_workspace(c, b, opts, half_range), Status.OUT_OF_WORKSPACE)
    # in place on the batch's own arrays (the strategies' fresh outputs, never the
    # caller's; null is not returned): no per-sample copies
    ok = status == Status.OK
    detectable = np.abs(b.null, out=b.null)  # factor sigma / |n_k|, NaN unless OK
    with np.errstate(divide="ignore"):
        np.divide(opts.factor * opts.sigma, detectable, out=detectable)
    theta, residual, redundancy = b.theta, b.residual, b.redundancy
    if not ok.all():
        bad = ~ok
        detectable[bad] = np.nan
        theta[bad] = np.nan
        if not b.valid.all():
            invalid = ~b.valid
            residual[invalid] = np.nan
            redundancy[invalid] = np.nan
    return theta, residual, redundancy, status, b.raw_theta, detectable


def run(c: tuple, half_range: float, rho, theta0, opts: FKOptions, model=None):
    """``Shoulder.fk``: validate the arrays; a first pass chunk by chunk (the strategy and
    its flags, FK_CHUNK samples at a time so the kernels' temporaries stay in cache; one
    pass for quasi-closed tracking, whose warm start runs through the whole batch); the
    acceptance checks over the whole batch, on the samples that need them; the ``errors``
    policy.  Returns (shape, theta, residual, redundancy, status, raw_theta, detectable)
    with per-sample arrays flattened to (n, ...), and in three-leg mode the branches
    (n, M, 3) too.  Three-leg mode without theta0 passes rows of NaN (no guess: the
    workspace rule); ``model``: a general model's (parameters, offsets), three legs only."""
    r = as_float_array(rho, "rho", 4, "m", finite=False)
    errors = opts.errors or ("raise" if r.ndim == 1 else "status")
    shape = r.shape[:-1]
    flat = r.reshape(-1, 4)
    n = flat.shape[0]
    t0 = start_poses(theta0, shape)
    if theta0 is None and opts.excluded is not None:
        t0 = np.broadcast_to(np.full(3, np.nan), (n, 3))
    if n == 0 and opts.excluded is not None:
        parts = (np.empty((0, 3)), np.empty(0), np.empty(0), np.empty(0, dtype=np.int64),
                 np.empty((0, 3)), np.empty((0, 4)), np.empty((0, forward.M, 3)))
    elif n == 0:  # an empty batch: empty results for every method and backend
        parts = (np.empty((0, 3)), np.empty(0), np.empty(0), np.empty(0, dtype=np.int64),
                 np.empty((0, 3)), np.empty((0, 4)))
    elif opts.backend == "c" and opts.excluded is not None:  # the C twin of three legs
        parts = cbackend.fk_three_full(None if model is None else model[0], c, flat,
                                       opts.excluded, None if theta0 is None else t0,
                                       opts.theta0_tol, opts.sigma, opts.factor, half_range)
    elif opts.backend == "c":
        out = cbackend.fk(c, flat, opts.sigma, opts.factor, half_range)
        parts = (out.theta, out.residual, out.redundancy, out.status, out.raw_theta,
                 out.detectable)
    elif opts.excluded is not None:
        parts = _three_legs_run(c, half_range, flat, t0, opts, model)
    elif opts.method == "closed" and not opts.refine:
        parts = _fast_then_general(c, half_range, flat, t0, opts)
    else:
        parts = _general(c, half_range, flat, t0, opts)
    if errors == "raise":
        status = parts[3]
        if np.any(status != Status.OK):
            raise_first(status, shape, flat)
    return (shape, *parts)


def _general(c: tuple, half_range: float, flat: np.ndarray, t0: np.ndarray,
             opts: FKOptions, first=None) -> tuple:
    """The first pass (chunked) and :func:`_finish` over rows ``flat``: the parts of
    :func:`run`.  ``first``: the closed form's outputs for these rows (see :func:`_chunk`)."""
    n = flat.shape[0]
    step = n if (opts.track or n <= FK_CHUNK) else FK_CHUNK
    if step == n:
        batch = Batch(*_chunk(c, flat, t0, opts, first))
    else:
        batch = _first_pass(c, flat, t0, opts, step, first)
    return _finish(c, batch, opts, half_range)


def _fast_then_general(c: tuple, half_range: float, flat: np.ndarray, t0: np.ndarray,
                       opts: FKOptions) -> tuple:
    """The closed form: :func:`fast.screen` answers the samples that certainly pass every
    check, :func:`_general` the others (the same answer, sample for sample), from the fast
    pass's values where the Cramer branch applies (as the C batch loop)."""
    sc = fast.screen(c, flat, opts.sigma, opts.factor, half_range)
    n = flat.shape[0]
    status = np.zeros(n, dtype=np.int64)
    parts = (sc.theta, sc.residual, sc.redundancy, status, sc.theta.copy(), sc.detectable)
    bad = np.flatnonzero(~sc.ok)
    rest = np.setdiff1d(bad, sc.first_index, assume_unique=True)
    for idx, first in ((sc.first_index, sc.first), (rest, None)):
        if idx.size:  # the general path's parts, in the same order
            for dst, src in zip(parts, _general(c, half_range, flat[idx], t0[idx], opts,
                                                first), strict=True):
                dst[idx] = src
    return parts


def raise_first(status: np.ndarray, shape: tuple, flat: np.ndarray):
    """Raise FKError naming the first sample whose status is not OK."""
    k = int(np.flatnonzero(status != Status.OK)[0])
    idx = np.unravel_index(k, shape) if shape else ()
    code = Status(int(status[k]))
    raise FKError(f"fk failed for sample {tuple(int(i) for i in idx)}: "
                  f"{code.name} ({code.reason}); rho = {flat[k].tolist()} m",
                  index=tuple(int(i) for i in idx), status=int(code))
