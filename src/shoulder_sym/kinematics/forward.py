"""Forward kinematics solvers (four leg lengths -> ZYX angles).

* :func:`closed` - exact closed form from all four legs (generated, vectorised).
* :func:`quasi_closed` - the paper's method: eq 12 in closed form, eq 16 by constrained
  optimisation (SciPy SLSQP, eq 11 as the equality constraint), from an initial guess.
* :func:`least_squares` - generic SciPy ``least_squares`` on the four leg residuals.
* :func:`refine` - Gauss-Newton on the four leg residuals (maximum likelihood under
  i.i.d. Gaussian leg noise), with the generated Jacobian.
* :func:`three_legs` - degraded mode: every solution of three legs (closed-form candidates,
  generated, polished by Newton), the one nearest theta0 under a stated rule.

Each takes the coefficient tuple ``c = (A..G)`` and float64 arrays; ``rho`` is (n, 4).
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from shoulder_sym.generated import kinematics as gen
from shoulder_sym.generated import schema

#: Gauss-Newton stops when every angle moved less than this (rad), after at most
#: REFINE_MAX_ITER steps (derivation/schema.py, shared with the C polish step).
REFINE_STEP_TOL = schema.REFINE_STEP_TOL
REFINE_MAX_ITER = schema.REFINE_MAX_ITER


def rows_all(mask: np.ndarray) -> np.ndarray:
    """``np.all(mask, axis=-1)`` for a few columns (numpy's short-axis reduction costs
    ~20 ns a row; column-wise ands cost ~1 ns)."""
    out = mask[..., 0].copy()
    for j in range(1, mask.shape[-1]):
        out &= mask[..., j]
    return out


def rows_any(mask: np.ndarray) -> np.ndarray:
    """``np.any(mask, axis=-1)`` for a few columns, see :func:`rows_all`."""
    out = mask[..., 0].copy()
    for j in range(1, mask.shape[-1]):
        out |= mask[..., j]
    return out


#: Samples per call of the generated closed form in :func:`closed`: its few dozen live
#: array temporaries (64 KiB each) then stay in the L2 cache; one call costs ~0.2 ms of
#: Python overhead, so much smaller chunks pay for that instead.
CLOSED_CHUNK = 8192


def closed(c: tuple, rho: np.ndarray) -> gen.FkClosed:
    """Closed-form FK (generated ``fk_closed``): its outputs (theta, det, residual, ...) as
    a :class:`generated.kinematics.FkClosed` of arrays shaped like ``rho`` without its
    last axis.

    ``rho`` (..., 4) in m; batches larger than CLOSED_CHUNK samples run chunk by chunk
    (contiguous columns per chunk, outputs written into preallocated arrays).
    """
    lead = rho.shape[:-1]
    flat = rho.reshape(-1, 4)
    n = flat.shape[0]
    with np.errstate(all="ignore"):
        if n == 1:  # Python floats: scalar arithmetic, ~3x faster than 1-element arrays
            out = gen.fk_closed(*c, *(float(v) for v in flat[0]))
            return gen.FkClosed(*(v.reshape(lead + v.shape) for v in out))
        if n <= CLOSED_CHUNK:
            out = gen.fk_closed(*c, *np.ascontiguousarray(flat.T))
        else:
            parts = None
            for s in range(0, n, CLOSED_CHUNK):
                e = min(s + CLOSED_CHUNK, n)
                chunk = gen.fk_closed(*c, *np.ascontiguousarray(flat[s:e].T))
                if parts is None:
                    parts = [np.empty((n,) + v.shape[1:], v.dtype) for v in chunk]
                for dst, v in zip(parts, chunk, strict=True):
                    dst[s:e] = v
            out = gen.FkClosed(*parts)
    return gen.FkClosed(*(v.reshape(lead + v.shape[1:]) for v in out))


def _chunked(kernel, c: tuple, x: np.ndarray, tail: tuple) -> np.ndarray:
    """``kernel(*c, *columns)`` over the rows of ``x`` (..., k), CLOSED_CHUNK rows at a
    time, into one preallocated (..., *tail) output: the kernel's temporaries then cost
    CLOSED_CHUNK rows, not the whole batch."""
    lead = x.shape[:-1]
    flat = x.reshape(-1, x.shape[-1])
    n = flat.shape[0]
    out = np.empty((n,) + tail)
    with np.errstate(all="ignore"):
        for s in range(0, n, CLOSED_CHUNK):
            e = min(s + CLOSED_CHUNK, n)
            out[s:e] = kernel(*c, *np.ascontiguousarray(flat[s:e].T))
    return out.reshape(lead + tail)


def fk_jacobian(c: tuple, rho: np.ndarray) -> np.ndarray:
    """d theta / d rho of the closed form (generated ``fk_jacobian``), (..., 3, 4) in rad/m
    for ``rho`` (..., 4) in m, chunk by chunk (over a whole batch at once the kernel's
    temporaries took ~1 kB a sample).  A row whose legs are not all finite and > 0, or
    whose Jacobian is not all finite (the map is undefined there), is all NaN, as in C."""
    if rho.ndim == 1:
        with np.errstate(all="ignore"):
            J = np.asarray(gen.fk_jacobian(*c, *rho), dtype=np.float64)
    else:
        J = _chunked(gen.fk_jacobian, c, rho, (3, 4))
    usable = rows_all(rho > 0) & rows_all(np.isfinite(rho)) \
        & rows_all(np.isfinite(J).reshape(J.shape[:-2] + (12,)))
    J[~usable] = np.nan  # in place: J is this call's own array (no second copy)
    return J


def leg_check(c: tuple, rho: np.ndarray, theta: np.ndarray):
    """(RMS residual (m), redundancy residual (m), rho - ik(theta) per leg (..., 4) in m)
    of a pose against the legs (generated ``leg_check``)."""
    with np.errstate(all="ignore"):
        return gen.leg_check(*c, *np.moveaxis(rho, -1, 0), *np.moveaxis(theta, -1, 0))


def leg_check_jacobian(c: tuple, rho: np.ndarray, theta: np.ndarray):
    """:func:`leg_check`'s residual, redundancy and null with d rho / d theta (..., 4, 3) at
    the same pose, from one generated kernel (``leg_check_jacobian``, as the C polish)."""
    with np.errstate(all="ignore"):
        return gen.leg_check_jacobian(*c, *np.moveaxis(rho, -1, 0), *np.moveaxis(theta, -1, 0))


def ik(c: tuple, theta: np.ndarray) -> np.ndarray:
    """Leg lengths (..., 4) in m of theta (..., 3) in rad (generated ``ik``, eq 8); batches
    above CLOSED_CHUNK samples chunk by chunk (bounded memory)."""
    if theta.ndim > 1 and theta.size > 3 * CLOSED_CHUNK:
        return _chunked(gen.ik, c, theta, (4,))
    return gen.ik(*c, theta[..., 0], theta[..., 1], theta[..., 2])


def ik_jacobian(c: tuple, theta: np.ndarray) -> np.ndarray:
    """d rho / d theta (..., 4, 3) in m/rad (generated ``ik_jacobian``), chunked like ik."""
    if theta.ndim > 1 and theta.size > 3 * CLOSED_CHUNK:
        return _chunked(gen.ik_jacobian, c, theta, (4, 3))
    return gen.ik_jacobian(*c, theta[..., 0], theta[..., 1], theta[..., 2])


def refine(c: tuple, rho: np.ndarray, theta: np.ndarray,
           max_iter: int = REFINE_MAX_ITER) -> tuple[np.ndarray, np.ndarray]:
    """Gauss-Newton on rho - ik(theta) from ``theta`` (n, 3); returns (theta, converged).
    Each step is the generated ``gauss_newton_step`` (the normal equations in closed form,
    as the C polish)."""
    theta, converged, _ = gauss_newton(c, rho, theta, max_iter)
    return theta, converged


def gauss_newton(c: tuple, rho: np.ndarray, theta: np.ndarray, max_iter: int = REFINE_MAX_ITER,
                 stop=None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """:func:`refine`, with an optional early stop: ``stop(idx, theta)`` is called before
    each step on the rows ``idx`` still iterating and returns a mask of those to stop
    there (neither converged nor stepped further).  Returns (theta, converged, stopped)."""
    theta = np.array(theta, dtype=np.float64, copy=True)
    active = np.all(np.isfinite(theta), axis=-1)
    converged = np.zeros(theta.shape[:-1], dtype=bool)
    stopped = np.zeros(theta.shape[:-1], dtype=bool)
    for _ in range(max_iter):
        idx = np.flatnonzero(active & ~converged)
        if stop is not None and idx.size:
            done = stop(idx, theta[idx])
            stopped[idx[done]] = True
            active[idx[done]] = False
            idx = idx[~done]
        if idx.size == 0:
            break
        th = theta[idx]
        with np.errstate(all="ignore"):
            step = gen.gauss_newton_step(*c, *np.ascontiguousarray(rho[idx].T),
                                         *np.ascontiguousarray(th.T))
        ok = np.all(np.isfinite(step), axis=-1)
        theta[idx[ok]] = th[ok] + step[ok]
        active[idx[~ok]] = False
        converged[idx[ok]] = np.max(np.abs(step[ok]), axis=-1) < REFINE_STEP_TOL
    return theta, converged, stopped


def _s_from_theta(theta: np.ndarray) -> tuple[float, float]:
    """(s32, s33) of S(theta), eq 5: cos(ty) sin(tx), cos(ty) cos(tx)."""
    tx, ty = theta[0], theta[1]
    return np.cos(ty) * np.sin(tx), np.cos(ty) * np.cos(tx)


def quasi_closed(c: tuple, rho: np.ndarray, theta0: np.ndarray, track: bool = False):
    """The paper's quasi-closed method, sample by sample; returns (theta, converged).

    eq 12 gives s12, s13 and eq 14 s22, s23 as affine in (s33, s32); (s32, s33) then
    minimise the squared eq 16 residuals subject to eq 11 (SLSQP), from ``theta0`` (n, 3)
    or, with ``track``, from the previous sample's solution.
    """
    from scipy.optimize import minimize

    n = rho.shape[0]
    theta = np.full((n, 3), np.nan)
    converged = np.zeros(n, dtype=bool)
    x0 = np.array(_s_from_theta(theta0[0]))
    for k in range(n):
        r = tuple(rho[k])
        if not track:
            x0 = np.array(_s_from_theta(theta0[k]))

        def fun(x, r=r):
            res, jac = gen.eq16_residuals(*c, *r, x[0], x[1])
            return float(res[0] ** 2 + res[1] ** 2), 2.0 * (res[0] * jac[0] + res[1] * jac[1])

        def orth(x, r=r):
            return gen.eq16_residuals(*c, *r, x[0], x[1])[0][2:3]

        def orth_jac(x, r=r):
            return gen.eq16_residuals(*c, *r, x[0], x[1])[1][2:3]

        with np.errstate(all="ignore"):
            sol = minimize(fun, x0, jac=True, method="SLSQP",
                           constraints=[{"type": "eq", "fun": orth, "jac": orth_jac}],
                           options={"ftol": 1e-15, "maxiter": 100})
            th = gen.quasi_closed_theta(*c, *r, sol.x[0], sol.x[1])
        theta[k] = th
        # Near an exact optimum rounding (~1e-16 in eq 11) stops SLSQP with status 8
        # ("positive directional derivative") or 9 (iteration limit) although the answer is
        # right; Shoulder.fk's leg-residual check is what judges it.
        converged[k] = sol.status in (0, 8, 9) and np.all(np.isfinite(th))
        if track and np.all(np.isfinite(sol.x)):
            x0 = sol.x
    return theta, converged


def least_squares(c: tuple, rho: np.ndarray, theta0: np.ndarray):
    """SciPy ``least_squares`` (trust-region reflective) on rho - ik(theta), per sample."""
    from scipy.optimize import least_squares as scipy_lsq

    n = rho.shape[0]
    theta = np.full((n, 3), np.nan)
    converged = np.zeros(n, dtype=bool)
    for k in range(n):
        r = rho[k]

        def fun(t, r=r):
            return r - gen.ik(*c, *t)

        def jac(t):
            return -gen.ik_jacobian(*c, *t)

        with np.errstate(all="ignore"):
            sol = scipy_lsq(fun, theta0[k], jac=jac, xtol=1e-15, ftol=1e-15, gtol=1e-15)
        theta[k] = sol.x
        converged[k] = sol.status > 0
    return theta, converged


# Three-leg settings (polish steps, step tolerance, theta0 tolerance, same-pose tolerance)
# live in the derivation so the C twin uses the same values.
THREE_MAX_ITER = schema.THREE_MAX_ITER
THREE_STEP_TOL = schema.THREE_STEP_TOL
THREE_MAX_STEP = schema.THREE_MAX_STEP
THREE_THETA0_TOL = schema.THREE_THETA0_TOL
THREE_SAME_TOL = schema.THREE_SAME_TOL


def three_leg_share(c: tuple, theta: np.ndarray, excluded: int) -> np.ndarray:
    """det J3 / sqrt(sum over the four three-leg sets of det^2), signed, in [-1, 1].

    By Cauchy-Binet the denominator is sqrt(det(J^T J)) of all four legs, so this is the
    share of the three legs without ``excluded`` in the 4-leg conditioning (up to sign the
    ``excluded`` component of the unit left-null vector); 0 where those three are singular.
    """
    J = ik_jacobian(c, theta)
    dets = np.stack([np.linalg.det(np.delete(J, k, axis=-2)) for k in range(4)], axis=-1)
    return dets[..., excluded] / np.sqrt(np.sum(dets**2, axis=-1))


#: atan2 of the C library (numpy's SIMD arctan2 differs by an ulp): the seeds, and so every
#: Newton iterate, are then bit-identical in numpy and C (the step kernel uses only +-*/,
#: sqrt, sin and cos, which agree).
_libm_atan2 = np.frompyfunc(math.atan2, 2, 1)


def _atan2(y: np.ndarray, x: np.ndarray) -> np.ndarray:
    return _libm_atan2(y, x).astype(np.float64)


#: Seeds per sample: the four closed-form candidates and theta0.
M = 5


class ThreeLegCandidates(NamedTuple):
    """Every three-leg solution of a batch, per sample and seed (n, M, ...), M = 5.

    theta (n, M, 3) rad: the polished pose, or the seed where the polish did not converge;
    real (n, M): a closed-form seed with both discriminants >= 0; converged (n, M); counted
    (n, M): a distinct candidate (converged, or a real seed; a complex or theta0 seed that
    reached a pose already found is not);
    spread (n, 4, 3) rad/m: sqrt(diag (J3^T J3)^-1) at theta."""

    theta: np.ndarray
    real: np.ndarray
    converged: np.ndarray
    counted: np.ndarray
    spread: np.ndarray


def three_leg_candidates(c: tuple, rho: np.ndarray, excluded: int,
                         theta0: np.ndarray) -> ThreeLegCandidates:
    """All solutions of the three legs other than ``excluded`` (0-based): the four closed-form
    candidates (generated ``fk_three_candidates_k``) and ``theta0`` as a fifth seed, each
    polished by at most THREE_MAX_ITER Newton steps on the three legs (generated
    ``fk_three_step_k``) until every angle moves less than THREE_STEP_TOL; a step larger than
    THREE_MAX_STEP in some angle abandons the seed.  ``rho`` (n, 4) m,
    ``theta0`` (n, 3) rad.

    The closed form is exact for structured coefficients (C/B = E/D = G/F); for others (the
    paper's printed values) its seeds come from the nearest structured model, and near a
    three-leg singularity a real pair of the true model can be a complex pair of that model:
    the theta0 seed then finds the pair when theta0 is near it, or is left unconverged at
    theta0 (and counts as a plausible candidate there)."""
    cand = getattr(gen, f"fk_three_candidates_{excluded}")
    step_fn = getattr(gen, f"fk_three_step_{excluded}")
    n = rho.shape[0]
    cols = [np.ascontiguousarray(rho[:, i]) for i in range(4)]
    with np.errstate(all="ignore"):
        args, disc = cand(*c, *cols)
        args = np.asarray(args).reshape(n, 4, 3, 2)
        seeds = np.concatenate([_atan2(args[..., 0], args[..., 1]), theta0[:, None, :]],
                               axis=1)
        real = np.zeros((n, M), dtype=bool)
        real[:, :4] = rows_all(np.asarray(disc).reshape(n, 4, 2) >= 0)
        theta = seeds.reshape(-1, 3).copy()
        r4 = np.repeat(rho, M, axis=0)
        converged = np.zeros(M * n, dtype=bool)
        spread = np.full((M * n, 3), np.nan)
        active = np.flatnonzero(rows_all(np.isfinite(theta)))
        for _ in range(THREE_MAX_ITER):
            if active.size == 0:
                break
            th, rr = theta[active], r4[active]
            out = step_fn(*c, *rr.T, *th.T)
            step = out.step
            spread[active] = out.spread
            finite = rows_all(np.abs(step) <= THREE_MAX_STEP)  # and finite
            moved = active[finite]
            theta[moved] = th[finite] + step[finite]
            done = finite & (np.max(np.abs(step), axis=-1) < THREE_STEP_TOL)
            converged[active[done]] = True
            active = active[finite & ~done]
        # the spread at the final pose of the converged ones
        conv = np.flatnonzero(converged)
        if conv.size:
            spread[conv] = step_fn(*c, *r4[conv].T, *theta[conv].T).spread
        converged &= rows_all(np.isfinite(theta))
    theta = np.where(converged[:, None], theta, seeds.reshape(-1, 3)).reshape(n, M, 3)
    converged = converged.reshape(n, M)
    spread = spread.reshape(n, M, 3)
    # a candidate: a converged pose, or a real closed-form seed that did not converge (kept at
    # the seed: its root is there but unresolved); a complex or theta0 seed that did not
    # converge carries no pose
    counted = rows_all(np.isfinite(theta)) & (converged | real)
    for j in range(M):  # a complex seed that reached a pose another candidate has: the same
        for i in range(M):
            if i == j:
                continue
            earlier = real[:, i] | (i < j)
            same = rows_all(np.abs(theta[:, j] - theta[:, i]) <= THREE_SAME_TOL)
            counted[:, j] &= ~(~real[:, j] & earlier & counted[:, i] & same)
    return ThreeLegCandidates(theta, real, converged, counted, spread)


class ThreeLegs(NamedTuple):
    """Result of :func:`three_legs`, per sample: theta (n, 3) rad (the nearest candidate to
    theta0), the flags (n) and the number of plausible candidates (n)."""

    theta: np.ndarray
    ambiguous: np.ndarray
    ill_conditioned: np.ndarray
    merging: np.ndarray
    not_converged: np.ndarray
    no_candidate: np.ndarray
    incomplete: np.ndarray
    plausible: np.ndarray


def three_legs(c: tuple, rho: np.ndarray, excluded: int, theta0: np.ndarray, sigma: float,
               factor: float, theta0_tol: float = THREE_THETA0_TOL) -> ThreeLegs:
    """FK from the three legs other than ``excluded`` (0-based): enumerate every solution
    (:func:`three_leg_candidates`), return the one nearest ``theta0`` (max-abs distance).

    A candidate is plausible if every |theta_i - theta0_i| <= theta0_tol + factor * sigma *
    spread_i (spread_i * sigma its Cramer-Rao standard deviation from three legs): the truth
    is, when theta0 is within theta0_tol of it in every angle.  Flags, per sample:
    ``no_candidate`` (none plausible: theta0 is not that close to any solution),
    ``ambiguous`` (two or more plausible: theta0 cannot tell them apart),
    ``not_converged`` (the one plausible candidate is a seed whose polish did not converge),
    ``ill_conditioned`` (factor * sigma * spread_i > theta0_tol for some angle: the noise alone
    moves the pose more than theta0 is known; three legs near singular),
    ``merging`` (another candidate within the sum of the two noise radii factor * sigma *
    spread in every angle: the two candidates are not separable at this noise),
    ``incomplete`` (an odd number of candidates: real solutions come in an even number, so
    one was missed, which may be the truth; or a complex closed-form seed whose polish failed
    lies within 2 theta0_tol of theta0: a near-singular pair there that may be real; or the
    chosen candidate was reached only from a complex seed or theta0, not from a real
    closed-form candidate: its partner may be missing).
    """
    cand = three_leg_candidates(c, rho, excluded, theta0)
    return select_candidate(cand, theta0, sigma, factor, theta0_tol)


def select_candidate(cand: ThreeLegCandidates, theta0: np.ndarray, sigma: float,
                     factor: float, theta0_tol: float = THREE_THETA0_TOL) -> ThreeLegs:
    """The rule of :func:`three_legs` on enumerated candidates (n, M, ...)."""
    n = theta0.shape[0]
    m = cand.theta.shape[1]
    radius = factor * sigma * cand.spread
    radius = np.where(np.isfinite(radius), radius, np.inf)
    gap = np.abs(cand.theta - theta0[:, None, :])
    plausible = cand.counted & rows_all(gap <= theta0_tol + radius)
    dist = np.where(cand.counted, np.max(gap, axis=-1), np.inf)
    near_pl = np.argmin(np.where(plausible, dist, np.inf), axis=-1)
    near_any = np.argmin(np.where(cand.converged, dist, np.inf), axis=-1)
    count = plausible.sum(axis=-1)
    pick = np.where(count > 0, near_pl, near_any)
    rows = np.arange(n)
    theta = cand.theta[rows, pick]
    has = (count > 0) | cand.converged[rows, pick]
    theta = np.where(has[:, None], theta, np.nan)
    r_pick = radius[rows, pick]
    ill = ~rows_all(r_pick <= theta0_tol)
    merging = np.zeros(n, dtype=bool)
    for j in range(m):
        other = cand.counted[:, j] & (pick != j)
        close = rows_all(np.abs(cand.theta[:, j] - theta) <= r_pick + radius[:, j])
        merging |= other & close
    # the real solutions are even in number (eight complex ones, in conjugate pairs): an odd
    # number of candidates means one is missing, perhaps the truth
    odd = (cand.counted.sum(axis=-1) % 2) == 1
    # a complex closed-form seed whose polish failed within 2 theta0_tol of theta0: a pair of
    # the structured model there that may be a real pair of the true one (the seed locates
    # such a pair only to about 0.1 rad)
    unresolved = ~cand.real & ~cand.converged & rows_all(gap <= 2.0 * theta0_tol)
    unresolved[:, 4:] = False
    odd |= rows_any(unresolved)
    # the chosen one reached only from a complex seed or theta0: the closed form does not
    # resolve it, its partner (near-singular solutions come in pairs) may be missing
    odd |= ~cand.real[rows, pick]
    return ThreeLegs(theta, count >= 2, ill & (count > 0), merging & (count > 0),
                     (count == 1) & ~cand.converged[rows, pick], count == 0, odd & (count > 0),
                     count)
