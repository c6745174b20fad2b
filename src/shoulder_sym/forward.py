"""Forward kinematics solvers (four leg lengths -> ZYX angles).

* :func:`closed` - exact closed form from all four legs (generated, vectorised).
* :func:`quasi_closed` - the paper's method: eq 12 in closed form, eq 16 by constrained
  optimisation (SciPy SLSQP, eq 11 as the equality constraint), from an initial guess.
* :func:`least_squares` - generic SciPy ``least_squares`` on the four leg residuals.
* :func:`refine` - Gauss-Newton on the four leg residuals (maximum likelihood under
  i.i.d. Gaussian leg noise), with the generated Jacobian.

Each takes the coefficient tuple ``c = (A..G)`` and float64 arrays; ``rho`` is (n, 4).
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from .generated import kinematics as gen
from .generated import schema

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
    temporaries took ~1 kB a sample)."""
    if rho.ndim == 1:
        with np.errstate(all="ignore"):
            return gen.fk_jacobian(*c, *rho)
    return _chunked(gen.fk_jacobian, c, rho, (3, 4))


def leg_check(c: tuple, rho: np.ndarray, theta: np.ndarray):
    """(RMS residual (m), redundancy residual (m), rho - ik(theta) per leg (..., 4) in m)
    of a pose against the legs (generated ``leg_check``)."""
    with np.errstate(all="ignore"):
        return gen.leg_check(*c, *np.moveaxis(rho, -1, 0), *np.moveaxis(theta, -1, 0))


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
    """Gauss-Newton on rho - ik(theta) from ``theta`` (n, 3); returns (theta, converged)."""
    theta = np.array(theta, dtype=np.float64, copy=True)
    active = np.all(np.isfinite(theta), axis=-1)
    converged = np.zeros(theta.shape[:-1], dtype=bool)
    for _ in range(max_iter):
        idx = np.flatnonzero(active & ~converged)
        if idx.size == 0:
            break
        th = theta[idx]
        with np.errstate(all="ignore"):
            r = rho[idx] - ik(c, th)
            J = ik_jacobian(c, th)
            JT = np.swapaxes(J, -1, -2)
            step = np.linalg.solve(JT @ J, (JT @ r[..., None]))[..., 0]
        ok = np.all(np.isfinite(step), axis=-1)
        theta[idx[ok]] = th[ok] + step[ok]
        active[idx[~ok]] = False
        converged[idx[ok]] = np.max(np.abs(step[ok]), axis=-1) < REFINE_STEP_TOL
    return theta, converged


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


# Three-leg Newton settings (iteration cap, step tolerance in rad, singular share, path
# points, max jump in rad) live in the derivation so the C twin uses the same values.
THREE_MAX_ITER = schema.THREE_MAX_ITER
THREE_STEP_TOL = schema.THREE_STEP_TOL
THREE_SHARE_MIN = schema.THREE_SHARE_MIN
THREE_PATH_POINTS = schema.THREE_PATH_POINTS
THREE_MAX_JUMP = schema.THREE_MAX_JUMP


def three_leg_share(c: tuple, theta: np.ndarray, excluded: int) -> np.ndarray:
    """det J3 / sqrt(sum over the four three-leg sets of det^2), signed, in [-1, 1].

    By Cauchy-Binet the denominator is sqrt(det(J^T J)) of all four legs, so this is the
    share of the three legs without ``excluded`` in the 4-leg conditioning (up to sign the
    ``excluded`` component of the unit left-null vector). 0 on the three-leg singular
    surface; its sign tells the three-leg solution branches apart.
    """
    J = ik_jacobian(c, theta)
    dets = np.stack([np.linalg.det(np.delete(J, k, axis=-2)) for k in range(4)], axis=-1)
    return dets[..., excluded] / np.sqrt(np.sum(dets**2, axis=-1))


class ThreeLegs(NamedTuple):
    """Result of :func:`three_legs`, per sample: theta (n, 3) rad and four masks (n)."""

    theta: np.ndarray
    converged: np.ndarray
    singular_start: np.ndarray
    singular_end: np.ndarray
    wrong_branch: np.ndarray


def three_legs(c: tuple, rho: np.ndarray, excluded: int, theta0: np.ndarray) -> ThreeLegs:
    """FK from the three legs other than ``excluded`` (0-based), Newton from ``theta0``.

    Returns a :class:`ThreeLegs` (theta, converged, singular_start, singular_end,
    wrong_branch) per sample.
    Three legs alone are singular on surfaces inside the workspace (:func:`three_leg_share`
    = 0) and their solutions split into branches there. ``singular_start`` /
    ``singular_end``: |share| < THREE_SHARE_MIN at theta0 / at the solution.
    ``wrong_branch``: on the segment theta0 -> theta the share changes sign or comes near 0
    (THREE_PATH_POINTS checks), or the solution is more than THREE_MAX_JUMP from theta0;
    such a pose may be a solution of another branch and is never
    reported as ok. The answer is the solution connected to theta0, which must be close to
    the truth and on its branch: the controller's setpoint or the previous sample's pose,
    not a pose from before a stretch of flagged samples (the truth may have crossed the
    singular surface meanwhile, and three legs cannot tell the two sides apart).
    """
    keep = [k for k in range(4) if k != excluded]
    theta0 = np.asarray(theta0, dtype=np.float64)
    theta = theta0.copy()
    n = theta.shape[0]
    converged = np.zeros(n, dtype=bool)
    active = np.ones(n, dtype=bool)
    with np.errstate(all="ignore"):
        for _ in range(THREE_MAX_ITER):
            idx = np.flatnonzero(active & ~converged)
            if idx.size == 0:
                break
            th = theta[idx]
            r = rho[idx][:, keep] - ik(c, th)[:, keep]
            J3 = ik_jacobian(c, th)[:, keep, :]
            step = np.linalg.solve(J3, r[..., None])[..., 0]
            ok = np.all(np.isfinite(step), axis=-1)
            theta[idx[ok]] = th[ok] + step[ok]
            active[idx[~ok]] = False
            converged[idx[ok]] = np.max(np.abs(step[ok]), axis=-1) < THREE_STEP_TOL
        converged &= np.all(np.isfinite(theta), axis=-1)
        share0 = three_leg_share(c, theta0, excluded)
        share1 = three_leg_share(c, np.where(converged[:, None], theta, theta0), excluded)
        singular_start = ~(np.abs(share0) >= THREE_SHARE_MIN)
        singular_end = ~(np.abs(share1) >= THREE_SHARE_MIN)
        wrong = ~(np.max(np.abs(theta - theta0), axis=-1) <= THREE_MAX_JUMP)
        for a in np.linspace(0.0, 1.0, THREE_PATH_POINTS)[1:-1]:
            sh = three_leg_share(c, theta0 + a * (theta - theta0), excluded)
            wrong |= ~(np.abs(sh) >= THREE_SHARE_MIN) | (np.sign(sh) != np.sign(share0))
        wrong |= np.sign(share1) != np.sign(share0)
    return ThreeLegs(theta, converged, singular_start, singular_end, wrong)
