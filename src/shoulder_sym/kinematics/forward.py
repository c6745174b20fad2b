"""Forward kinematics solvers (four leg lengths -> ZYX angles).

* :func:`closed` - exact closed form from all four legs (generated, vectorised).
* :func:`quasi_closed` - the paper's method: eq 12 in closed form, eq 16 by constrained
  optimisation (SciPy SLSQP, eq 11 as the equality constraint), from an initial guess.
* :func:`least_squares` - generic SciPy ``least_squares`` on the four leg residuals.
* :func:`refine` - Gauss-Newton on the four leg residuals (maximum likelihood under
  i.i.d. Gaussian leg noise), with the generated Jacobian.
* :func:`three_legs` - degraded mode: every solution of three legs (closed-form candidates
  and their first-order corrections,
  generated, polished by Newton), the one nearest theta0 under a stated rule.

Each takes the coefficient tuple ``c = (A..G)`` and float64 arrays; ``rho`` is (n, 4).
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from shoulder_sym.generated import kinematics as gen
from shoulder_sym.generated import schema

#: Gauss-Newton stops when every angle moved less than REFINE_STEP_TOL (rad), after at
#: most REFINE_MAX_ITER steps; it has converged when its last step moved every angle less
#: than REFINE_CONVERGED_TOL (derivation/schema.py, shared with the C polish).
REFINE_STEP_TOL = schema.REFINE_STEP_TOL
REFINE_CONVERGED_TOL = schema.REFINE_CONVERGED_TOL
#: A step larger than REFINE_MAX_STEP (rad, any angle) abandons the polish (not converged).
REFINE_MAX_STEP = schema.REFINE_MAX_STEP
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
    as the C polish).  It stops once a step moved every angle less than REFINE_STEP_TOL
    (rad), after at most ``max_iter`` steps, and has converged when that last step moved
    every angle less than REFINE_CONVERGED_TOL: a loose verdict on a tight iteration.  With
    large residuals (a faulty leg) Gauss-Newton converges only linearly, and its last step
    after REFINE_MAX_ITER steps spreads over every scale; tested against REFINE_STEP_TOL,
    ~1e3 times its rounding floor, that verdict flipped with the last bit of the start (C
    and numpy, whose atan2 differ by an ulp, gave different statuses on ~1 in 4e4 faulty
    samples, tests/test_polish_verdict.py); at REFINE_CONVERGED_TOL the window is ~1e-6 of
    the threshold.  A step larger than REFINE_MAX_STEP in some angle (or not finite)
    abandons the polish, not converged, at the iterate before it: beyond it the iterates
    are chaotic, so a start one ulp away ends elsewhere.  The same rule as C's
    gauss_newton (shoulder_kinematics.c)."""
    theta, converged, _ = gauss_newton(c, rho, theta, max_iter)
    return theta, converged


def gauss_newton(c: tuple, rho: np.ndarray, theta: np.ndarray, max_iter: int = REFINE_MAX_ITER,
                 stop=None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """:func:`refine`, with an optional early stop: ``stop(idx, theta)`` is called before
    each step on the rows ``idx`` still iterating and returns a mask of those to stop
    there (neither converged nor stepped further).  Returns (theta, converged, stopped)."""
    theta = np.array(theta, dtype=np.float64, copy=True)
    active = np.all(np.isfinite(theta), axis=-1)  # stepping, or stopped at a tiny step
    done = np.zeros(theta.shape[:-1], dtype=bool)  # stopped by a step below REFINE_STEP_TOL
    last = np.full(theta.shape[:-1], np.inf)  # max |component| of the last step (rad)
    stopped = np.zeros(theta.shape[:-1], dtype=bool)
    for _ in range(max_iter):
        idx = np.flatnonzero(active & ~done)
        if stop is not None and idx.size:
            halt = stop(idx, theta[idx])
            stopped[idx[halt]] = True
            active[idx[halt]] = False
            idx = idx[~halt]
        if idx.size == 0:
            break
        th = theta[idx]
        with np.errstate(all="ignore"):
            step = gen.gauss_newton_step(*c, *np.ascontiguousarray(rho[idx].T),
                                         *np.ascontiguousarray(th.T))
        ok = rows_all(np.abs(step) <= REFINE_MAX_STEP)  # and finite
        theta[idx[ok]] = th[ok] + step[ok]
        active[idx[~ok]] = False
        big = np.max(np.abs(step[ok]), axis=-1)
        last[idx[ok]] = big
        done[idx[ok]] = big < REFINE_STEP_TOL
    converged = active & (last < REFINE_CONVERGED_TOL)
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


def least_squares(c: tuple, rho: np.ndarray, theta0: np.ndarray, ik=gen.ik,
                  ik_jacobian=gen.ik_jacobian):
    """SciPy ``least_squares`` (trust-region reflective) on rho - ik(theta), per sample.

    ``ik``, ``ik_jacobian``: the model's generated functions of (*c, theta_x, theta_y,
    theta_z) (default eq 8 with c = A-G; a general model passes ``legmodel_ik`` and
    ``legmodel_ik_jacobian`` with its 28 parameters)."""
    from scipy.optimize import least_squares as scipy_lsq

    n = rho.shape[0]
    theta = np.full((n, 3), np.nan)
    converged = np.zeros(n, dtype=bool)
    for k in range(n):
        r = rho[k]

        def fun(t, r=r):
            return r - np.asarray(ik(*c, *t), dtype=np.float64)

        def jac(t):
            return -np.asarray(ik_jacobian(*c, *t), dtype=np.float64).reshape(4, 3)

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
THREE_RESIDUAL_TOL = schema.THREE_RESIDUAL_TOL
THREE_MARGIN = schema.THREE_MARGIN
THREE_SEARCH_ITER = schema.THREE_SEARCH_ITER
THREE_SEARCH_LAMBDA = schema.THREE_SEARCH_LAMBDA
THREE_SEARCH_STEP_TOL = schema.THREE_SEARCH_STEP_TOL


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


#: Seeds per sample: the four closed-form candidates (columns 0-3), each re-solved once at
#: its corrected legs (columns 4-7, generated ``fk_three_corrected_legs``), and theta0 (8).
M = 9
#: The closed-form columns (real or complex seeds of the structured model).
CLOSED_SEEDS = 8


class ThreeLegCandidates(NamedTuple):
    """Every three-leg solution of a batch, per sample and seed (n, M, ...), M = 9.

    theta (n, M, 3) rad: the polished pose, or the seed where the polish did not converge;
    real (n, M): a closed-form seed with both discriminants >= 0 (after deduplication: the
    candidate was reached from such a seed); converged (n, M); counted (n, M): a distinct
    candidate (converged, or a real seed; a seed that reached a pose an earlier column has is
    not counted); spread (n, M, 3) rad/m: sqrt(diag (J3^T J3)^-1) at theta; seed (n, M, 3)
    rad: the seeds themselves."""

    theta: np.ndarray
    real: np.ndarray
    converged: np.ndarray
    counted: np.ndarray
    spread: np.ndarray
    seed: np.ndarray | None = None  # (n, M, 3) the seeds (rad); None: theta
    #: (n, CLOSED_SEEDS, 3) rad: without a guess, the local minimum of the three legs'
    #: residual in the workspace found from each complex or unconverged closed-form seed
    #: (:func:`workspace_search`), NaN where not searched; None: no search
    search: np.ndarray | None = None
    #: (n, CLOSED_SEEDS) m: |rho3 - ik3(search)| (2-norm over the three used legs)
    search_residual: np.ndarray | None = None


def symmetric_step(c: tuple, excluded: int):
    """The Newton step on the three legs other than ``excluded`` of the eq 8 model
    (generated ``fk_three_step_k``): a function of (rho (k, 4) m, theta (k, 3) rad) ->
    (step (k, 3) rad, residual (k, 3) m, spread (k, 3) rad/m)."""
    fn = getattr(gen, f"fk_three_step_{excluded}")

    def step(rho, theta):
        out = fn(*c, *rho.T, *theta.T)
        return out.step, out.residual, out.spread
    return step


def _inverse3(J: np.ndarray) -> np.ndarray:
    """Inverses of 3x3 matrices (k, 3, 3) by cofactors (elementwise numpy, no LAPACK or
    threaded BLAS): column j of J^-1 is the cross product of rows j+1 and j+2 (cyclic) / det,
    each product and sum in one fixed order (not np.cross or np.sum, whose order may depend
    on the platform's SIMD width).  The three-leg spread of trust.three_leg_spread."""
    r = [J[:, i] for i in range(3)]
    cols = []
    for j in range(3):
        a, b = r[(j + 1) % 3], r[(j + 2) % 3]
        cols.append(np.stack([a[:, 1] * b[:, 2] - a[:, 2] * b[:, 1],
                              a[:, 2] * b[:, 0] - a[:, 0] * b[:, 2],
                              a[:, 0] * b[:, 1] - a[:, 1] * b[:, 0]], axis=-1))
    c0 = cols[0]
    det = (r[0][:, 0] * c0[:, 0] + r[0][:, 1] * c0[:, 1]) + r[0][:, 2] * c0[:, 2]
    return np.stack(cols, axis=-1) / det[:, None, None]


def legmodel_step(m: tuple, excluded: int):
    """:func:`symmetric_step` for a general leg model (parameters ``m``): the generated
    ``legmodel_three_step_k`` (derivation/legmodel_three.py; C: general_step in
    src/c/general_three.c calls the same kernel): a function of (rho (k, 4) m, theta (k, 3)
    rad) -> (step (k, 3) rad, residual (k, 3) m, spread (k, 3) rad/m)."""
    fn = getattr(gen, f"legmodel_three_step_{excluded}")

    def step(rho, theta):
        out = fn(*m, *rho.T, *theta.T)
        return out.step, out.residual, out.spread
    return step


def _three_residual(ik, ik_jacobian, params: tuple, excluded: int):
    """The three used legs' residual and Jacobian of the legs ``ik`` (generated, with its
    Jacobian ``ik_jacobian``) of the model ``params``: a function of (rho (k, 4) m, theta
    (k, 3) rad) -> (rho3 - ik3(theta) (k, 3) m, d ik3 / d theta (k, 3, 3) m/rad)."""
    keep = [i for i in range(4) if i != excluded]

    def residual(rho, theta):
        k = theta.shape[0]
        cols = theta[0].tolist() if k == 1 else tuple(np.ascontiguousarray(theta.T))
        ik4 = np.reshape(ik(*params, *cols), (k, 4))
        J = np.reshape(ik_jacobian(*params, *cols), (k, 4, 3))[:, keep]
        return rho[:, keep] - ik4[:, keep], J
    return residual


def symmetric_residual(c: tuple, excluded: int):
    """:func:`_three_residual` of the eq 8 model (generated ``ik`` and ``ik_jacobian``)."""
    return _three_residual(gen.ik, gen.ik_jacobian, c, excluded)


def legmodel_residual(m: tuple, excluded: int):
    """:func:`_three_residual` of a general leg model (parameters ``m``, generated
    ``legmodel_ik`` and ``legmodel_ik_jacobian``)."""
    return _three_residual(gen.legmodel_ik, gen.legmodel_ik_jacobian, m, excluded)


def _clip(x: np.ndarray, bound: float) -> np.ndarray:
    """x clipped to [-bound, bound], NaN kept (as the C ternary)."""
    return np.where(x < -bound, -bound, np.where(x > bound, bound, x))


def workspace_search(residual, rho: np.ndarray, start: np.ndarray, bound: float):
    """A local minimum of |rho3 - ik3(theta)| over the box |theta_i| <= ``bound`` from each
    ``start`` (k, 3) rad: the start clipped into the box, then at most THREE_SEARCH_ITER
    steps of Levenberg-Marquardt (J^T J + lambda diag(J^T J)) d = J^T r on the angles not
    held at a bound (an angle at a bound whose gradient points out is held there), each
    step clipped into the box and kept only if it lowers |r| (lambda / 10, else
    lambda * 10, from THREE_SEARCH_LAMBDA); a start stops once a trial step moves every
    angle less than THREE_SEARCH_STEP_TOL or |r| <= THREE_RESIDUAL_TOL (a root).
    ``residual``: :func:`symmetric_residual` or :func:`legmodel_residual`.  Elementwise
    arithmetic in the C twin's order (``workspace_search`` in src/c/shoulder_kinematics.c),
    so both give the same bits.
    Returns (theta (k, 3) rad, |r| (k) m)."""
    x = _clip(start, bound)
    r, J = residual(rho, x)
    f = (r[:, 0] * r[:, 0] + r[:, 1] * r[:, 1]) + r[:, 2] * r[:, 2]
    lam = np.full(x.shape[0], THREE_SEARCH_LAMBDA)
    active = np.flatnonzero(np.isfinite(f) & ~(f <= THREE_RESIDUAL_TOL**2))
    for _ in range(THREE_SEARCH_ITER):
        if active.size == 0:
            break
        xa, ra, Ja, fa, la = x[active], r[active], J[active], f[active], lam[active]
        xn, rn, Jn, fn = _search_step(residual, rho[active], xa, ra, Ja, la, bound)
        small = rows_all(np.abs(xn - xa) < THREE_SEARCH_STEP_TOL)
        better = fn < fa
        x[active] = np.where(better[:, None], xn, xa)
        r[active] = np.where(better[:, None], rn, ra)
        J[active] = np.where(better[:, None, None], Jn, Ja)
        f[active] = np.where(better, fn, fa)
        lam[active] = np.where(better, la * 0.1, la * 10.0)
        stop = small | (f[active] <= THREE_RESIDUAL_TOL**2)
        active = active[~stop]
    return x, np.sqrt(f)


def _search_step(residual, rho, x, r, J, lam, bound):
    """One trial step of :func:`workspace_search` from x (k, 3) with residual r (k, 3) and
    Jacobian J (k, 3, 3): (x_new, r_new, J_new, |r_new|^2)."""
    g = (J[:, 0, :] * r[:, 0, None] + J[:, 1, :] * r[:, 1, None]) + J[:, 2, :] * r[:, 2, None]
    held = ((x >= bound) & (g > 0)) | ((x <= -bound) & (g < 0))
    A = np.empty((x.shape[0], 3, 3))
    for i in range(3):
        for j in range(3):
            A[:, i, j] = (J[:, 0, i] * J[:, 0, j] + J[:, 1, i] * J[:, 1, j]) \
                + J[:, 2, i] * J[:, 2, j]
    for i in range(3):
        A[:, i, i] = A[:, i, i] + lam * A[:, i, i]
    for i in range(3):  # a held angle: its row and column of the identity, no step
        A[:, i, :] = np.where(held[:, i, None], 0.0, A[:, i, :])
        A[:, :, i] = np.where(held[:, i, None], 0.0, A[:, :, i])
        A[:, i, i] = np.where(held[:, i], 1.0, A[:, i, i])
    g = np.where(held, 0.0, g)
    xn = _clip(x + _solve3(A, g), bound)
    rn, Jn = residual(rho, xn)
    return xn, rn, Jn, (rn[:, 0] * rn[:, 0] + rn[:, 1] * rn[:, 1]) + rn[:, 2] * rn[:, 2]


def _solve3(A: np.ndarray, b: np.ndarray) -> np.ndarray:
    """A^-1 b for (k, 3, 3) and (k, 3) by Cramer's rule, elementwise in the C twin's order
    (``solve3`` in src/c/shoulder_kinematics.c)."""
    a = [[A[:, i, j] for j in range(3)] for i in range(3)]
    c00 = a[1][1] * a[2][2] - a[1][2] * a[2][1]
    c01 = a[1][2] * a[2][0] - a[1][0] * a[2][2]
    c02 = a[1][0] * a[2][1] - a[1][1] * a[2][0]
    det = (a[0][0] * c00 + a[0][1] * c01) + a[0][2] * c02
    c10 = a[0][2] * a[2][1] - a[0][1] * a[2][2]
    c11 = a[0][0] * a[2][2] - a[0][2] * a[2][0]
    c12 = a[0][1] * a[2][0] - a[0][0] * a[2][1]
    c20 = a[0][1] * a[1][2] - a[0][2] * a[1][1]
    c21 = a[0][2] * a[1][0] - a[0][0] * a[1][2]
    c22 = a[0][0] * a[1][1] - a[0][1] * a[1][0]
    b0, b1, b2 = b[:, 0], b[:, 1], b[:, 2]
    return np.stack([((c00 * b0 + c10 * b1) + c20 * b2) / det,
                     ((c01 * b0 + c11 * b1) + c21 * b2) / det,
                     ((c02 * b0 + c12 * b1) + c22 * b2) / det], axis=-1)


def three_leg_seeds(c: tuple, rho: np.ndarray, excluded: int,
                    model=None) -> tuple[np.ndarray, np.ndarray]:
    """The closed-form seeds (n, 8, 3) rad and their real flags (n, 8) from the legs ``rho``
    (n, 4) m: the four candidates of the eq 8 model ``c`` (generated
    ``fk_three_candidates_k``) and, for each, candidate j of the closed form at its
    corrected legs (the structured model matched to first order at candidate j: generated
    ``fk_three_corrected_legs``).  The correction resolves the solutions that the nearest
    structured model misplaces: a real pair of the true model that is a complex pair of the
    structured one near a three-leg singularity (its clamped real part is the pose the
    correction starts from).  ``model``: a general model's (parameters, offsets), ``c`` its
    seed model: the candidates at rho - offsets, the correction from the general model's
    squared legs (generated ``legmodel_three_seed_legs``, then ``fk_three_corrected_legs``)."""
    cand = getattr(gen, f"fk_three_candidates_{excluded}")
    n = rho.shape[0]
    with np.errstate(all="ignore"):
        base = rho if model is None else rho - model[1]
        args, disc = cand(*c, *(np.ascontiguousarray(base[:, i]) for i in range(4)))
        args = np.asarray(args).reshape(n, 4, 3, 2)
        first = _atan2(args[..., 0], args[..., 1])
        real = rows_all(np.asarray(disc).reshape(n, 4, 2) >= 0)
        th = np.ascontiguousarray(first.reshape(-1, 3).T)
        r4 = np.ascontiguousarray(np.repeat(rho, 4, axis=0).T)
        if model is not None:
            r4 = np.ascontiguousarray(np.reshape(
                gen.legmodel_three_seed_legs(*model[0], *c, *r4, *th), (4 * n, 4)).T)
        rp = np.reshape(gen.fk_three_corrected_legs(*c, *r4, *th), (4 * n, 4))
        args2, disc2 = cand(*c, *(np.ascontiguousarray(rp[:, i]) for i in range(4)))
        j = np.tile(np.arange(4), n)
        rows = np.arange(4 * n)
        args2 = np.asarray(args2).reshape(4 * n, 4, 3, 2)[rows, j]
        real2 = rows_all(np.asarray(disc2).reshape(4 * n, 4, 2)[rows, j] >= 0)
        second = _atan2(args2[..., 0], args2[..., 1]).reshape(n, 4, 3)
    return (np.concatenate([first, second], axis=1),
            np.concatenate([real, real2.reshape(n, 4)], axis=1))


def _three_step(c: tuple, excluded: int, model):
    """The Newton step on the three legs other than ``excluded``: :func:`symmetric_step` of
    ``c``, or :func:`legmodel_step` of a general ``model`` (parameters, offsets)."""
    return symmetric_step(c, excluded) if model is None else legmodel_step(model[0], excluded)


def _polish_three(step, r4: np.ndarray, start: np.ndarray) -> tuple:
    """(theta, converged, spread) of Newton on the three legs (``step``) from each row of
    ``start`` (m, 3) rad with legs ``r4`` (m, 4) m: at most THREE_MAX_ITER steps, until every
    angle moves less than THREE_STEP_TOL or every used leg's residual is within
    THREE_RESIDUAL_TOL; a step larger than THREE_MAX_STEP in some angle abandons the row.
    ``spread`` (m, 3) is the step's at the final pose of the converged rows (src/c's
    polish_three)."""
    theta = start.copy()
    m = theta.shape[0]
    converged = np.zeros(m, dtype=bool)
    spread = np.full((m, 3), np.nan)
    with np.errstate(all="ignore"):
        active = np.flatnonzero(rows_all(np.isfinite(theta)))
        for _ in range(THREE_MAX_ITER):
            if active.size == 0:
                break
            th, rr = theta[active], r4[active]
            st, res, spr = step(rr, th)
            spread[active] = spr
            finite = rows_all(np.abs(st) <= THREE_MAX_STEP)  # and finite
            moved = active[finite]
            theta[moved] = th[finite] + st[finite]
            done = finite & ((np.max(np.abs(st), axis=-1) < THREE_STEP_TOL)
                             | rows_all(np.abs(res) <= THREE_RESIDUAL_TOL))
            converged[active[done]] = True
            active = active[finite & ~done]
        conv = np.flatnonzero(converged)  # the spread at the final pose of the converged
        if conv.size:
            spread[conv] = step(r4[conv], theta[conv])[2]
        converged &= rows_all(np.isfinite(theta))
    return theta, converged, spread


def three_leg_candidates(c: tuple, rho: np.ndarray, excluded: int, theta0: np.ndarray,
                         model=None, half_range: float | None = None) -> ThreeLegCandidates:
    """All solutions of the three legs other than ``excluded`` (0-based): the eight
    closed-form seeds (:func:`three_leg_seeds`) and ``theta0`` as a ninth (a row of NaN:
    none), each polished by at most THREE_MAX_ITER Newton steps on the three legs
    (:func:`symmetric_step` of ``c``; :func:`legmodel_step` for a general ``model``, its
    (parameters, offsets) with ``c`` its seed model's coefficients) until every angle moves
    less than THREE_STEP_TOL or every used leg's residual is within THREE_RESIDUAL_TOL (a root to
    rounding: an ill-conditioned step stalls above THREE_STEP_TOL there); a step larger
    than THREE_MAX_STEP in some angle abandons the seed; then deduplicated (a candidate
    within THREE_SAME_TOL of an earlier counted one is the same pose).  ``rho`` (n, 4) m,
    ``theta0`` (n, 3) rad.

    The closed form is exact for structured coefficients (C/B = E/D = G/F); for others (the
    paper's printed values) its seeds come from the nearest structured model and the
    corrected seeds from that model matched to first order at each candidate
    (tests/test_three_legs.py measures the enumeration against a multistart root search).

    With ``half_range`` (rad), on the samples without a guess: from every complex or
    unconverged closed-form seed, and from every other one's twin start 2 seed - root,
    :func:`workspace_search` in the workspace |theta_i| <= half_range + WORKSPACE_TOL
    (``search``, ``search_residual``): a pair of solutions there that the noise made
    complex has no root to polish, but a pose that explains the legs within the noise; a
    pair the seed model has as a near-double root may come out of the polish as one root,
    its twin on the far side."""
    step = _three_step(c, excluded, model)
    n = rho.shape[0]
    seeds, real8 = three_leg_seeds(c, rho, excluded, model)
    seeds = np.concatenate([seeds, theta0[:, None, :]], axis=1)
    real = np.zeros((n, M), dtype=bool)
    real[:, :CLOSED_SEEDS] = real8
    theta, converged, spread = _polish_three(step, np.repeat(rho, M, axis=0),
                                             seeds.reshape(-1, 3))
    theta = np.where(converged[:, None], theta, seeds.reshape(-1, 3)).reshape(n, M, 3)
    converged = converged.reshape(n, M)
    spread = spread.reshape(n, M, 3)
    # a candidate: a converged pose, or a real closed-form seed that did not converge (kept at
    # the seed: its root is there but unresolved); a complex or theta0 seed that did not
    # converge carries no pose
    counted = rows_all(np.isfinite(theta)) & (converged | real)
    search = search_residual = None
    if half_range is not None:
        search = np.full((n, CLOSED_SEEDS, 3), np.nan)
        search_residual = np.full((n, CLOSED_SEEDS), np.nan)
        free = ~rows_all(np.isfinite(theta0))[:, None]
        resolved = real[:, :CLOSED_SEEDS] & converged[:, :CLOSED_SEEDS]
        # a resolved seed searches from its twin start 2 seed - root, the far side of its
        # root: where the general model splits a near-double pair of the seed model into two
        # roots, its seeds may all reach one of them (measured: 0.055-0.066 rad apart on a
        # 1 mm robot); the search finds the other
        with np.errstate(all="ignore"):
            start = np.where(resolved[..., None],
                             2.0 * seeds[:, :CLOSED_SEEDS] - theta[:, :CLOSED_SEEDS],
                             seeds[:, :CLOSED_SEEDS])
        rows, cols = np.nonzero(np.broadcast_to(free, resolved.shape))
        if rows.size:
            fn = (symmetric_residual(c, excluded) if model is None
                  else legmodel_residual(model[0], excluded))
            with np.errstate(all="ignore"):
                search[rows, cols], search_residual[rows, cols] = workspace_search(
                    fn, rho[rows], start[rows, cols], half_range + schema.WORKSPACE_TOL)
    for j in range(1, M):  # a pose an earlier candidate has: the same (its realness too)
        for i in range(j):
            same = counted[:, i] & counted[:, j] & rows_all(
                np.abs(theta[:, j] - theta[:, i]) <= THREE_SAME_TOL)
            real[:, i] |= same & real[:, j]
            counted[:, j] &= ~same
    return ThreeLegCandidates(theta, real, converged, counted, spread, seeds, search,
                              search_residual)


class ThreeLegs(NamedTuple):
    """Result of :func:`three_legs`, per sample: theta (n, 3) rad (the chosen candidate),
    the flags (n), the number of plausible candidates (n) and every distinct candidate
    ``branches`` (n, M, 3) rad, nearest theta0 (home without one) first, NaN-padded."""

    theta: np.ndarray
    ambiguous: np.ndarray
    ill_conditioned: np.ndarray
    merging: np.ndarray
    not_converged: np.ndarray
    no_candidate: np.ndarray
    incomplete: np.ndarray
    plausible: np.ndarray
    outside: np.ndarray | None = None
    unreachable: np.ndarray | None = None
    branches: np.ndarray | None = None


def three_legs(c: tuple, rho: np.ndarray, excluded: int, theta0: np.ndarray, sigma: float,
               factor: float, theta0_tol: float = THREE_THETA0_TOL,
               half_range: float = math.pi / 6, model=None) -> ThreeLegs:
    """FK from the three legs other than ``excluded`` (0-based): enumerate every solution
    (:func:`three_leg_candidates`) and choose by :func:`select_candidate`'s rule.
    ``theta0`` (n, 3) rad; a row of NaN: no guess (the workspace rule); ``model``: a general
    model's (parameters, offsets), see :func:`three_leg_candidates`."""
    cand = three_leg_candidates(c, rho, excluded, theta0, model, half_range)
    sol = select_candidate(cand, theta0, sigma, factor, theta0_tol, half_range)
    # a lone plausible branch, about to be OK: its near partner may be missing
    alone = np.flatnonzero((sol.plausible == 1) & ~sol.ambiguous & ~sol.ill_conditioned
                           & ~sol.merging & ~sol.incomplete)
    if alone.size:
        step = _three_step(c, excluded, model)
        incomplete = sol.incomplete.copy()
        for a in range(0, alone.size, LOCAL_BLOCK):  # its starts' arrays stay small
            i = alone[a:a + LOCAL_BLOCK]
            incomplete[i] |= local_root_hidden(step, rho[i], sol.theta[i], cand.theta[i],
                                               cand.counted[i], theta0[i], sigma, factor,
                                               theta0_tol, half_range)
        sol = sol._replace(incomplete=incomplete)
    return sol


#: Samples per block of :func:`local_root_hidden` in :func:`three_legs` (27 starts each).
LOCAL_BLOCK = 512


def grid_starts(half_range: float) -> np.ndarray:
    """Starts of a search over the workspace (9, 3) rad: home and the eight points
    (+-h/2, +-h/2, +-h/2), h = half_range, x slowest (src/c's shoulder_internal_grid_start;
    the general model's candidate search: with the alternatives and the mirror they find
    every pose of exact legs at +-60 deg on 3 mm robots, 243 of 243 missed by the seed)."""
    h = 0.5 * float(half_range)
    corners = [(x, y, z) for x in (-h, h) for y in (-h, h) for z in (-h, h)]
    return np.array([(0.0, 0.0, 0.0), *corners])


def local_starts(theta: np.ndarray) -> np.ndarray:
    """(n, 6 THREE_LOCAL_SCALES, 3) rad: ``theta`` (n, 3) displaced by +d and -d along each
    angle, d = THREE_LOCAL_STEP * 2^k for k < THREE_LOCAL_SCALES (src/c's order)."""
    out = []
    for k in range(schema.THREE_LOCAL_SCALES):
        d = schema.THREE_LOCAL_STEP * 2.0**k
        for sign in (1.0, -1.0):
            for axis in range(3):
                x = theta.copy()
                x[:, axis] += sign * d
                out.append(x)
    return np.stack(out, axis=1)


def local_root_hidden(step, rho: np.ndarray, pick: np.ndarray, cand_theta: np.ndarray,
                      counted: np.ndarray, theta0: np.ndarray, sigma: float, factor: float,
                      theta0_tol: float, half_range: float) -> np.ndarray:
    """(n) bool: Newton on the three legs (``step``) from :func:`local_starts` of the chosen
    branch ``pick`` (n, 3) rad (without a guess also from :func:`grid_starts`) reaches a
    root that is none of the candidates (further than THREE_SAME_TOL from every counted
    one; ``cand_theta`` (n, M, 3), ``counted`` (n, M): a distinct root within the chosen
    one's noise radius is one the noise cannot tell from it) and that matters: within
    THREE_MARGIN * theta0_tol plus its noise radius of theta0, or, without a guess (a row
    of NaN), in the declared workspace.  Near a fold of the three legs two real roots lie
    close together (measured on built robots: 0.015-0.066 rad apart), and every seed,
    theta0 too, may polish onto the same one: without this the other, perhaps the truth,
    goes unseen and the lone branch is OK (measured before: up to 6 OK-but-wrong per 1e5
    samples with theta0, 25 without, on 1 and 3 mm robots; without a guess the missed
    root lay 0.25-0.6 rad from every branch found, hence the grid)."""
    n = pick.shape[0]
    starts = local_starts(pick)
    guess = rows_all(np.isfinite(theta0))
    if not guess.all():  # without a guess also the workspace grid: a missed root lies
        # anywhere in the workspace (measured: 0.25-0.6 rad from every branch found)
        grid = np.where(guess[:, None, None], np.nan, grid_starts(half_range)[None])
        starts = np.concatenate([starts, grid], axis=1)
    s = starts.shape[1]
    x, conv, spr = _polish_three(step, np.repeat(rho, s, axis=0), starts.reshape(-1, 3))
    x, conv, spr = x.reshape(n, s, 3), conv.reshape(n, s), spr.reshape(n, s, 3)
    with np.errstate(invalid="ignore"):
        rad = factor * sigma * spr
        rad = np.where(np.isfinite(rad), rad, np.inf)
        new = conv.copy()
        for j in range(cand_theta.shape[1]):
            same = counted[:, j, None] & rows_all(
                np.abs(x - cand_theta[:, j, None, :]) <= THREE_SAME_TOL)
            new &= ~same
        g = guess[:, None]
        t0 = np.where(g, theta0, 0.0)[:, None, :]
        near = np.where(g, rows_all(np.abs(x - t0) <= THREE_MARGIN * theta0_tol + rad),
                        rows_all(np.abs(x) <= half_range + schema.WORKSPACE_TOL + rad))
    return rows_any(new & near)


def select_candidate(cand: ThreeLegCandidates, theta0: np.ndarray, sigma: float,
                     factor: float, theta0_tol: float = THREE_THETA0_TOL,
                     half_range: float = math.pi / 6) -> ThreeLegs:
    """The branch rule on enumerated candidates (n, M, ...).  Distances are max-abs over the
    angles; a candidate's noise radius is factor * sigma * spread_i (spread_i * sigma its
    Cramer-Rao standard deviation from three legs).

    With a guess theta0 (the setpoint or the previous pose, within ``theta0_tol`` of the
    truth in every angle): a candidate is plausible within theta0_tol + radius of theta0;
    the nearest plausible one is chosen, and it is OK only with a margin: every other
    candidate further than THREE_MARGIN * theta0_tol + radius from theta0.  So no wrong
    branch is OK while |theta0 - truth| < THREE_MARGIN * theta0_tol (the truth would be
    within that distance: the chosen one, or a second near candidate: SINGULAR).
    Without a guess (a row of NaN): a candidate is plausible when every |theta_i| <=
    half_range + WORKSPACE_TOL + radius_i (in the declared workspace); OK exactly where one
    is.

    Flags, per sample: ``no_candidate`` (a guess, none plausible: WRONG_BRANCH),
    ``outside`` (no guess, candidates but none in the workspace: OUT_OF_WORKSPACE),
    ``unreachable`` (no guess, no candidate at all), ``ambiguous`` (a second candidate
    plausible, or with a guess within the margin), ``not_converged`` (the one plausible
    candidate is a seed whose polish did not converge), ``ill_conditioned``
    (radius_i > theta0_tol for some angle at the chosen one: three legs near singular),
    ``merging`` (another candidate within the sum of the two noise radii in every angle),
    ``incomplete`` (an odd number of candidates: real solutions come in an even number, so
    one was missed; or a complex closed-form seed whose polish failed lies within
    THREE_MARGIN * theta0_tol of theta0 (in the workspace without a guess): a near-singular
    pair there that may be real; or, without a guess, the workspace search from a complex
    or unconverged seed (``cand.search``, :func:`workspace_search`) found a workspace pose
    that explains the three legs within the noise, |rho3 - ik3| <= factor * sigma, and is
    not within a candidate's noise radius: a pair of solutions that the noise made complex,
    one of them perhaps the truth; or the chosen candidate was reached only from a complex
    seed or theta0: its partner may be missing)."""
    n = theta0.shape[0]
    m = cand.theta.shape[1]
    guess = rows_all(np.isfinite(theta0))
    t0 = np.where(guess[:, None], theta0, 0.0)
    radius = factor * sigma * cand.spread
    radius = np.where(np.isfinite(radius), radius, np.inf)
    with np.errstate(invalid="ignore"):
        gap = np.abs(cand.theta - t0[:, None, :])
        inside = rows_all(np.abs(cand.theta) <= half_range + schema.WORKSPACE_TOL + radius)
        g = guess[:, None]
        plausible = cand.counted & np.where(g, rows_all(gap <= theta0_tol + radius), inside)
        near = cand.counted & np.where(g, rows_all(gap <= THREE_MARGIN * theta0_tol + radius),
                                       plausible)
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
    found = cand.counted.sum(axis=-1)
    # the real solutions are even in number (eight complex ones, in conjugate pairs): an odd
    # number of candidates means one is missing, perhaps the truth
    odd = (found % 2) == 1
    # a complex closed-form seed whose polish failed near theta0 (in the workspace without
    # one): a pair of the structured model there that may be a real pair of the true one
    with np.errstate(invalid="ignore"):
        unresolved = ~cand.real & ~cand.converged & np.where(
            g, rows_all(gap <= THREE_MARGIN * theta0_tol),
            rows_all(np.abs(cand.theta) <= half_range))
    unresolved[:, CLOSED_SEEDS:] = False
    odd |= rows_any(unresolved)
    if cand.search is not None:
        # without a guess: a workspace pose found from a complex or unconverged seed that
        # explains the three legs within the noise and is none of the candidates (not within
        # a candidate's noise radius): a solution may be hidden there
        hidden = cand.search_residual <= factor * sigma
        for j in range(m):
            same = cand.counted[:, j, None] & rows_all(
                np.abs(cand.search - cand.theta[:, j, None, :])
                <= radius[:, j, None, :] + THREE_SAME_TOL)
            hidden &= ~same
        odd |= ~guess & rows_any(hidden)
    # the chosen one reached only from a complex seed or theta0: the closed form does not
    # resolve it, its partner (near-singular solutions come in pairs) may be missing
    odd |= ~cand.real[rows, pick]
    some = count > 0
    order = np.argsort(dist, axis=-1, kind="stable")
    branches = np.take_along_axis(np.where(cand.counted[..., None], cand.theta, np.nan),
                                  order[..., None], axis=1)
    return ThreeLegs(theta, (count >= 2) | (some & (near.sum(axis=-1) >= 2)), ill & some,
                     merging & some, (count == 1) & ~cand.converged[rows, pick],
                     guess & ~some, odd & some, count, ~guess & ~some & (found > 0),
                     ~guess & (found == 0), branches)
