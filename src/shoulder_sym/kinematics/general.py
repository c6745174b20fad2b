"""Forward kinematics of a general leg model at the symmetric closed form's speed, with its
trust (functions on arrays; the model is its 28 parameters).

The route (kernels: derivation/general_fk.py):

1. ``general_fk_seed``: the exact closed form of the nearest symmetric model on
   (rho - o)^2, the modelled squared-leg difference general - symmetric (linear in S) at
   that pose subtracted, the closed form again;
2. ``k`` x ``general_fk_step``: Gauss-Newton on the rotation matrix (analytic Jacobian in
   body rates, 3x3 normal equations by cofactors, Cayley update: no trigonometry);
3. ``general_fk_newton``: a Newton step (Gauss-Newton's normal matrix plus the legs'
   second derivatives weighted by their residuals: quadratic on noisy legs too, where
   Gauss-Newton converges linearly); its size certifies convergence (every component
   <= :data:`NEWTON_TOL` rad, and the Newton matrix positive definite: a minimum), the
   step is applied, and the leg check (after the step), the mirror's leg-gap bound and
   the atan2 arguments come out of the same pass; one atan2 pass.  The polish of
   candidates (:func:`polish`) starts with ``general_fk_check`` instead, Gauss-Newton
   certified at :data:`CERTIFY_TOL` (a descent from far starts, where Newton may head for
   a saddle), and takes the Newton check once its step is within :data:`NEWTON_NEAR`.

``k`` is chosen when the model is built (:func:`choose_steps`: the smallest k that
certifies all but EXTEND_SHARE of seeded exact poses over the declared workspace).  After
the pass (:func:`classify`) a sample is answered when it certainly passes every check; a
sample that only missed the certification takes up to EXTEND_ITER more steps
(:func:`extend`, those samples only); a certified, accepted sample whose ambiguity screen
fired polishes the screened candidates only and is answered when none of them is a second
accepted pose (:func:`screen`: in practice the screened alternatives of a built robot
converge back to the answer itself).  The others go to :func:`_resolve`: the current
solver (Gauss-Newton on the angles from the nearest symmetric model's full closed form,
gauss_newton) where the pass did not certify, then the symmetric path's trust rules on the
general model:

* acceptance over all four legs: converged and the explained part of the leg residual
  within ACCEPT_FACTOR sigma (else NOT_CONVERGED), |n . r| <= factor sigma (else
  INCONSISTENT);
* ambiguity: the second closed form's two row alternatives (screened by ALT_SCREEN sigma
  plus the model error: the alternatives come from the nearest symmetric model) and the
  mirror pose (screened on the general model, MIRROR_SCREEN sigma), each polished on the
  general model and accepted like an answer; a distinct accepted pose about as good is
  SINGULAR, a clearly better one is the answer.  Where the answer is inconsistent all
  three are tried, so that a Gauss-Newton run that ended in a wrong minimum finds the
  pose that explains the legs (a solver miss is never INCONSISTENT);
* the workspace bound with its noise margin (factor + ACCEPT_FACTOR) sqrt(CRLB_ii).

The C twin is src/c/general_fk.c (the same rules and operations).
"""

from __future__ import annotations

import math
from functools import lru_cache
from typing import NamedTuple

import numpy as np

from shoulder_sym.generated import kinematics as gen
from shoulder_sym.generated import schema
from shoulder_sym.kinematics import cbackend, forward
from shoulder_sym.kinematics.strategies import _canonical
from shoulder_sym.status import Status

#: Gauss-Newton on the angles (the current solver) stops when every angle moved less than
#: this (rad), or fails after MAX_ITER steps.
STEP_TOL = schema.LEGMODEL_STEP_TOL
MAX_ITER = schema.LEGMODEL_MAX_ITER

#: A sample's pass certifies convergence when every component of the next Gauss-Newton
#: step is at most this (rad): far below any leg noise, and the step is applied.
CERTIFY_TOL = schema.GENERAL_CERTIFY_TOL
#: The fast pass's Newton check certifies at this step size (rad).
NEWTON_TOL = schema.GENERAL_NEWTON_TOL
#: A sample the fast pass did not certify takes up to this many more steps (:func:`extend`).
EXTEND_ITER = schema.GENERAL_EXTEND_ITER
#: A polished screen candidate this close (rad, every angle) to the answer is the answer's
#: own minimum (:func:`screen`).
SAME_TOL = schema.GENERAL_SAME_TOL
#: A screened candidate this close to the answer after its plain steps is the answer's.
NEAR_TOL = schema.GENERAL_NEAR_TOL
#: A polished candidate whose Gauss-Newton step is this small continues with Newton.
NEWTON_NEAR = schema.GENERAL_NEWTON_NEAR
#: Plain steps of a screened candidate before its polish checks each step (:func:`screen`).
SCREEN_STEPS = schema.GENERAL_SCREEN_STEPS
#: :func:`choose_steps` tries k = 1..MAX_STEPS.
MAX_STEPS = 20
#: :func:`choose_steps`: the smallest k that leaves at most this share of seeded exact poses
#: to :func:`extend` (one or two more steps each there, on those samples only).
EXTEND_SHARE = 0.1
#: What the pass leaves for a sample (:func:`classify`): answered, more steps, the screened
#: candidates only, the full rules (:func:`_resolve`).
ANSWER, EXTEND, SCREEN, RESOLVE = 0, 1, 2, 3
#: Samples per pass (the kernels' temporaries of a chunk stay in cache).
CHUNK = 8192
#: Poses :func:`choose_steps` and :func:`model_error` sample in the declared workspace.
BUILD_POSES = 4000
#: Up to this half range (rad, +-30 deg) the ambiguity candidates are screened (symmetric
#: screens plus :func:`model_error`); beyond, every sample's candidates are polished.
SCREENED_HALF_RANGE = schema.DEFAULT_HALF_RANGE
#: :func:`model_error`'s factor on the sampled range (the sample's range is below the
#: workspace's).
MODEL_ERROR_MARGIN = 1.25


@lru_cache(maxsize=64)
def constants(params: tuple) -> tuple:
    """(seed, step, check, newton) model constants of the generated kernels, once per
    model."""
    return tuple(tuple(float(v) for v in f(*params)) for f in
                 (gen.general_fk_seed_constants, gen.general_fk_step_constants,
                  gen.general_fk_check_constants, gen.general_fk_newton_constants))


def newton_certified(step: np.ndarray, minors: np.ndarray) -> np.ndarray:
    """(n) bool: the Newton check certifies - every |step_i| <= NEWTON_TOL rad (n, 3) and
    every leading minor of the Newton matrix > 0 (n, 3)."""
    return forward.rows_all(np.abs(step) <= NEWTON_TOL) & forward.rows_all(minors > 0)


class Pass(NamedTuple):
    """The fast pass over n samples: theta (n, 3) rad, residual, redundancy (n) m, null
    (n, 4), certified (n), cramer (n: both closed forms on their Cramer branch with a real
    rotation), alt_margin (n, 2) m, q_corrected (n, 4) m^2, mirror_bound (n) m^2."""

    theta: np.ndarray
    residual: np.ndarray
    redundancy: np.ndarray
    null: np.ndarray
    certified: np.ndarray
    cramer: np.ndarray
    alt_margin: np.ndarray
    q_corrected: np.ndarray
    mirror_bound: np.ndarray


def fast_pass(params: tuple, k: int, rho: np.ndarray, theta0=None, rotation=None) -> Pass:
    """The seed (or ``theta0``), ``k`` steps and the check on rows ``rho`` (n, 4) m;
    ``rotation`` (n, 9), when given, receives the applied S of the check (row-major)."""
    n = rho.shape[0]
    out = Pass(np.empty((n, 3)), np.empty(n), np.empty(n), np.empty((n, 4)),
               np.empty(n, dtype=bool), np.empty(n, dtype=bool), np.empty((n, 2)),
               np.empty((n, 4)), np.empty(n))
    ks, kst, _, kn = constants(params)
    for s in range(0, n, CHUNK):
        e = min(n, s + CHUNK)
        cols = tuple(np.ascontiguousarray(rho[s:e].T))
        with np.errstate(all="ignore"):
            seed = gen.general_fk_seed(*ks, *cols)
            if theta0 is None:
                S = seed[:9]
            else:
                S = gen.general_fk_rotation(*np.ascontiguousarray(theta0[s:e].T))
            for _ in range(k):
                S = gen.general_fk_step(*kst, *cols, *S)
            chk = gen.general_fk_newton(*kn, *cols, *S)
            out.theta[s:e] = np.arctan2(chk.atan2_y, chk.atan2_x)
            cert = newton_certified(chk.step, chk.minors)
            sw = schema.CIRCLE_SWITCH
            cramer = (np.abs(seed.sin_angle[:, 0]) >= sw) & (np.abs(seed.sin_angle[:, 1]) >= sw)
            cramer &= (seed.reach[:, 0] > 0) & (seed.reach[:, 1] > 0)
        out.residual[s:e] = chk.residual
        out.redundancy[s:e] = chk.redundancy
        out.null[s:e] = chk.null
        out.certified[s:e] = cert
        out.cramer[s:e] = cramer
        out.alt_margin[s:e] = seed.alt_margin
        out.q_corrected[s:e] = seed.q_corrected
        out.mirror_bound[s:e] = chk.mirror_bound
        if rotation is not None:
            for j, v in enumerate(chk[-9:]):
                rotation[s:e, j] = v
    return out


def classify(p: Pass, rho: np.ndarray, offset: np.ndarray, sigma: float, factor: float,
             half_range: float, model_err: float, seeded: bool = True) -> np.ndarray:
    """What each sample needs after the pass ``p`` (int8 codes): ANSWER where it certainly
    passes every check (valid legs, certified, both closed forms on their Cramer branch when
    ``seeded`` from them, within ACCEPT_FACTOR sigma of the maximum-likelihood pose,
    consistent, in the plain workspace, no ambiguity screen fired); EXTEND where only the
    certification is missing; SCREEN where only a screen fired (seeded, finite model_err);
    RESOLVE otherwise.  src/c/general_fk.c's classify, the same rules."""
    n = rho.shape[0]
    code = np.full(n, RESOLVE, dtype=np.int8)
    with np.errstate(invalid="ignore"):
        base = np.ones(n, dtype=bool)
        for i in range(4):
            leg = rho[:, i]
            base &= (leg - offset[i] > 0) & (leg < np.inf)
        if seeded:
            base &= p.cramer
        explained = np.sqrt(np.maximum(4 * p.residual * p.residual
                                       - p.redundancy * p.redundancy, 0.0))
        core = base & p.certified & (explained <= schema.ACCEPT_FACTOR * sigma)
        core &= np.abs(p.redundancy) <= factor * sigma
        bound = half_range + schema.WORKSPACE_TOL
        for j in range(3):
            core &= np.abs(p.theta[:, j]) <= bound
        mirror = schema.MIRROR_SCREEN * sigma + model_err
        screened = p.mirror_bound < mirror * mirror
        if seeded:
            alt = schema.ALT_SCREEN * sigma + model_err
            screened |= (p.alt_margin[:, 0] < alt) | (p.alt_margin[:, 1] < alt)
    code[base & ~p.certified] = EXTEND
    code[core & ~screened] = ANSWER
    if seeded and model_err != math.inf:
        code[core & screened] = SCREEN
    return code


def extend(params: tuple, rho: np.ndarray, p: Pass, rotation: np.ndarray, code: np.ndarray,
           offset, sigma, factor, half_range, model_err, seeded: bool) -> None:
    """The samples marked EXTEND take up to EXTEND_ITER more steps (the Newton check from
    their applied S) until one certifies; ``p`` and ``rotation`` (their applied S) are
    updated there and they are classified again, the others are RESOLVE (in place)."""
    kn = constants(params)[3]
    idx = np.flatnonzero(code == EXTEND)
    code[idx] = RESOLVE
    idx = idx[forward.rows_all(np.isfinite(rotation[idx]))]
    S = rotation[idx]
    cols = np.ascontiguousarray(rho[idx].T)
    done = []
    with np.errstate(all="ignore"):
        for _ in range(EXTEND_ITER):
            if idx.size == 0:
                break
            chk = gen.general_fk_newton(*kn, *cols, *S.T)
            cert = newton_certified(chk.step, chk.minors)
            if cert.any():
                i = idx[cert]
                p.theta[i] = np.arctan2(chk.atan2_y[cert], chk.atan2_x[cert])
                p.residual[i], p.redundancy[i] = chk.residual[cert], chk.redundancy[cert]
                p.null[i], p.mirror_bound[i] = chk.null[cert], chk.mirror_bound[cert]
                p.certified[i] = True
                rotation[i] = np.stack(chk[-9:], axis=-1)[cert]
                done.append(i)
            Sn = np.stack(chk[-9:], axis=-1)
            alive = ~cert & forward.rows_all(np.isfinite(Sn))
            idx, S, cols = idx[alive], Sn[alive], cols[:, alive]
    if done:
        i = np.concatenate(done)
        again = classify(p, rho, offset, sigma, factor, half_range, model_err, seeded)[i]
        code[i] = np.where(again == EXTEND, RESOLVE, again)


def _alternative_starts(c: tuple, q_corrected: np.ndarray, wanted) -> list:
    """[(rows, starts (m, 3) rad)] of the second closed form's two row alternatives on the
    corrected squared legs ``q_corrected`` (n, 4) m^2, where ``wanted[kk]`` (n) and those
    legs are finite (the ambiguity candidates of :func:`screen` and :func:`_resolve`)."""
    out = []
    with np.errstate(invalid="ignore"):
        eff = np.sqrt(q_corrected)
        fin = forward.rows_all(np.isfinite(eff))
        for kk, alternative in enumerate((gen.fk_alternative_0, gen.fk_alternative_1)):
            sel = np.flatnonzero(wanted[kk] & fin)
            if sel.size:
                out.append((sel, np.asarray(alternative(*c, *eff[sel].T)).reshape(-1, 3)))
    return out


def screen(params: tuple, c: tuple, rho: np.ndarray, p: Pass, rotation: np.ndarray,
           code: np.ndarray, sigma: float, factor: float, model_err: float) -> None:
    """The samples marked SCREEN (certified, accepted, in the plain workspace, but an
    ambiguity screen fired) polish the screened candidates only - the second closed form's
    row alternatives and the mirror, as :func:`_resolve` would - and are answered where
    none of them is a second accepted pose, i.e. each either does not certify, fails the
    acceptance rules, or is the answer itself (every angle within SAME_TOL); else RESOLVE
    (in place)."""
    idx = np.flatnonzero(code == SCREEN)
    if idx.size == 0:
        return
    rows, starts = [], []
    alt = schema.ALT_SCREEN * sigma + model_err
    mirror = schema.MIRROR_SCREEN * sigma + model_err
    with np.errstate(invalid="ignore"):
        for sel, start in _alternative_starts(c, p.q_corrected[idx],
                                              p.alt_margin[idx].T < alt):
            rows.append(idx[sel])
            starts.append(start)
        sel = idx[p.mirror_bound[idx] < mirror * mirror]
        rows.append(sel)
        starts.append(p.theta[sel] * np.array([-1.0, -1.0, 1.0]))
    at, start = np.concatenate(rows), np.concatenate(starts)
    harmful = np.zeros(rho.shape[0], dtype=bool)
    if at.size:
        cth, ccv, cres, cred, _, back = polish(params, rho[at], start, SCREEN_STEPS,
                                               rotation[at])
        with np.errstate(invalid="ignore"):
            passes = ccv & (np.abs(cred) <= factor * sigma) & (
                np.sqrt(np.maximum(4 * cres**2 - cred**2, 0.0))
                <= schema.ACCEPT_FACTOR * sigma)
            same = forward.rows_all(np.abs(cth - p.theta[at]) <= SAME_TOL)
        harmful[at[passes & ~same & ~back]] = True
    code[idx] = np.where(harmful[idx], RESOLVE, ANSWER)


def general_fk(params, seed_coeffs, k: int, half_range: float, rho, theta0, sigma: float,
               factor: float, model_err: float, backend: str = "numpy",
               prepared: bytes | None = None) -> tuple:
    """FK of the general model ``params`` (28, m) over rows ``rho`` (n, 4) m.

    seed_coeffs: A-G (m^2) of the nearest symmetric model (``legmodel_nearest_coefficients``);
    k: Gauss-Newton steps of the fast pass (:func:`choose_steps`); half_range (rad): the
    declared workspace; theta0: (n, 3) rad starts instead of the seed, or None; sigma (m),
    factor: the noise level and the consistency factor; model_err (m): the screen
    allowance for the nearest symmetric model's error (:func:`model_error`); backend
    "numpy" or "c" (src/c/general_fk.c, validated by the caller; ``prepared``: the model's
    :func:`cbackend.general_prepare`, made here when not given).
    Returns (theta, residual, redundancy, status, raw_theta, detectable), flat (n, ...),
    theta and detectable NaN unless OK (statuses: module docstring and LegShoulder.fk).
    """
    if type(params) is not tuple:  # LegShoulder passes tuples of floats already
        params = tuple(float(v) for v in params)
    c = seed_coeffs if type(seed_coeffs) is tuple else tuple(float(v) for v in seed_coeffs)
    rho = np.ascontiguousarray(rho, dtype=np.float64)
    if backend == "c":
        if prepared is None:
            prepared = cbackend.general_prepare(params, k, model_err)
        return cbackend.general_fk(prepared, half_range, rho, theta0, sigma, factor)
    n = rho.shape[0]
    if n == 1 and theta0 is None:
        one = _one(params, k, rho[0].tolist(), sigma, factor, half_range, model_err)
        if one is not None:
            return one
    offset = np.asarray(params[24:])
    out = np.empty((n, 12))  # the C backend's layout: theta, raw, residual, redundancy, detectable
    theta, raw, residual, redundancy = out[:, 0:3], out[:, 3:6], out[:, 6], out[:, 7]
    detectable = out[:, 8:12]
    status = np.zeros(n, dtype=np.int64)
    rest, parts = [], []  # the samples for the full rules
    pending = []  # (index, Pass, rotation, code) left over by chunks, not yet settled
    fs = factor * sigma
    seeded = theta0 is None

    def settle():
        """Extension and screen over the pending samples of several chunks together (large
        arrays); answered ones written out, the others kept for the full rules."""
        at = np.concatenate([v[0] for v in pending])
        p = Pass(*(np.concatenate(v) for v in zip(*(v[1] for v in pending), strict=True)))
        code, r = np.concatenate([v[3] for v in pending]), rho[at]
        rot = np.concatenate([v[2] for v in pending])
        if (code == EXTEND).any():
            extend(params, r, p, rot, code, offset, sigma, factor, half_range, model_err,
                   seeded)
        if seeded:
            screen(params, c, r, p, rot, code, sigma, factor, model_err)
        pending.clear()
        ok = code == ANSWER
        j = at[ok]
        theta[j], residual[j], redundancy[j] = p.theta[ok], p.residual[ok], p.redundancy[ok]
        with np.errstate(divide="ignore"):
            detectable[j] = fs / np.abs(p.null[ok])
        if not ok.all():
            rest.append(at[~ok])
            parts.append(Pass(*(v[~ok] for v in p)))

    waiting = 0
    for s in range(0, n, CHUNK):  # chunk by chunk: only the samples left over are kept
        e = min(n, s + CHUNK)
        r = rho[s:e]
        S = np.empty((e - s, 9))
        p = fast_pass(params, k, r, None if seeded else theta0[s:e], S)
        code = classify(p, r, offset, sigma, factor, half_range, model_err, seeded)
        theta[s:e], residual[s:e], redundancy[s:e] = p.theta, p.residual, p.redundancy
        with np.errstate(divide="ignore"):
            np.divide(fs, np.abs(p.null), out=detectable[s:e])
        i = np.flatnonzero(code != ANSWER)
        if i.size:
            pending.append((s + i, Pass(*(v[i] for v in p)), S[i], code[i]))
            waiting += i.size
        if waiting >= CHUNK or (e == n and pending):
            settle()
            waiting = 0
    if rest:
        rest = np.concatenate(rest)
        p = Pass(*(np.concatenate(v) for v in zip(*parts, strict=True)))
        r = rho[rest]
        seeded_pass = None
        if theta0 is not None:  # the seeded answer is one more candidate
            seeded_pass = fast_pass(params, k, r)
        got = _resolve(params, c, r, p, None if theta0 is None else theta0[rest],
                       seeded_pass, sigma, factor, half_range, model_err)
        th, res, red, null, st = got
        theta[rest], residual[rest], redundancy[rest], status[rest] = th, res, red, st
        with np.errstate(divide="ignore"):
            detectable[rest] = fs / np.abs(null)
        raw[:] = theta
        bad = rest[st != Status.OK]
        theta[bad] = np.nan
        detectable[bad] = np.nan
        invalid = rest[np.isin(st, (Status.NON_FINITE, Status.NON_POSITIVE))]
        residual[invalid] = np.nan
        redundancy[invalid] = np.nan
        raw[invalid] = np.nan
    else:
        raw[:] = theta
    return theta, residual, redundancy, status, raw, detectable


def _one(params, k, r, sigma, factor, half_range, model_err):
    """One sample through the scalar kernels (Python floats, the same operations as the
    array kernels, bit for bit; :func:`extend`'s steps where the pass did not certify):
    general_fk's outputs where :func:`classify` would answer it, else None (the caller
    takes the array path)."""
    ks, kst, _, kn = constants(params)
    try:
        seed = gen.general_fk_seed_scalar(*ks, *r)
        S = seed[:9]
        for _ in range(k):
            S = gen.general_fk_step_scalar(*kst, *r, *S)
        chk = gen.general_fk_newton_scalar(*kn, *r, *S)
        tol, sw = NEWTON_TOL, schema.CIRCLE_SWITCH
        for _ in range(EXTEND_ITER + 1):  # extend's steps, as on an array
            step, mn = chk[0], chk[7]
            if (abs(step[0]) <= tol and abs(step[1]) <= tol and abs(step[2]) <= tol
                    and mn[0] > 0 and mn[1] > 0 and mn[2] > 0):
                break
            S = chk[-9:]
            if not all(math.isfinite(v) for v in S):
                return None
            chk = gen.general_fk_newton_scalar(*kn, *r, *S)
        else:
            return None
    except (ZeroDivisionError, OverflowError):
        return None
    step, ay, ax, res, red, null, mirror_bound = chk[:7]
    reach, sin_angle, alt = seed[10], seed[11], seed[12]
    if not (abs(sin_angle[0]) >= sw and abs(sin_angle[1]) >= sw and reach[0] > 0
            and reach[1] > 0):
        return None
    e2 = 4 * res * res - red * red
    if not (math.sqrt(e2 if e2 > 0.0 else 0.0) <= schema.ACCEPT_FACTOR * sigma
            and abs(red) <= factor * sigma):
        return None
    screen = schema.ALT_SCREEN * sigma + model_err
    mirror = schema.MIRROR_SCREEN * sigma + model_err
    if alt[0] < screen or alt[1] < screen or mirror_bound < mirror * mirror:
        return None
    for leg, o in zip(r, params[24:], strict=True):
        if not (leg - o > 0 and leg < math.inf):
            return None
    theta = np.arctan2(np.array([ay]), np.array([ax]))
    bound = half_range + schema.WORKSPACE_TOL
    if not (abs(theta[0, 0]) <= bound and abs(theta[0, 1]) <= bound
            and abs(theta[0, 2]) <= bound):
        return None
    with np.errstate(divide="ignore"):
        detectable = factor * sigma / np.abs(np.array([null]))
    return (theta, np.array([res]), np.array([red]), np.zeros(1, dtype=np.int64),
            theta.copy(), detectable)


def _flag(status, mask, code) -> None:
    if mask.any():
        status[(status == Status.OK) & mask] = code


def _leg_check(params, rho, theta):
    """(residual, redundancy, null) of the general model at theta (rows)."""
    with np.errstate(all="ignore"):
        lc = gen.legmodel_leg_check(*params, *rho.T, *theta.T)
    m = rho.shape[0]
    return (np.asarray(lc.residual, dtype=np.float64).reshape(m),
            np.asarray(lc.redundancy, dtype=np.float64).reshape(m),
            np.asarray(lc.null, dtype=np.float64).reshape(m, 4))


def _normal(params, theta):
    """J^T J (m, 3, 3) of the general leg Jacobian d rho / d theta at theta (rows)."""
    with np.errstate(all="ignore"):
        J = np.asarray(gen.legmodel_ik_jacobian(*params, *theta.T)).reshape(-1, 4, 3)
    N = np.zeros((J.shape[0], 3, 3))
    for i in range(3):
        for j in range(3):
            N[:, i, j] = sum(J[:, leg, i] * J[:, leg, j] for leg in range(4))
    return J, N


def _inverse_diagonal(N):
    """diag(N^-1) (m, 3) of symmetric 3x3 N by cofactors (elementwise, no LAPACK)."""
    a, b, c = N[:, 0, 0], N[:, 0, 1], N[:, 0, 2]
    d, e, f = N[:, 1, 1], N[:, 1, 2], N[:, 2, 2]
    c00, c11, c22 = d * f - e * e, a * f - c * c, a * d - b * b
    det = a * c00 + b * (c * e - b * f) + c * (b * e - c * d)
    with np.errstate(all="ignore"):
        return np.stack([c00, c11, c22], axis=-1) / det[:, None]


def _rcond(N):
    """Smallest / largest eigenvalue of each symmetric J^T J (m, 3, 3), in closed form
    (trigonometric, elementwise: no LAPACK per sample), the operations of legmodel.c's
    rcond_sym3; 0 where it is not finite or not positive."""
    a = [N[:, i // 3, i % 3] for i in range(9)]
    with np.errstate(all="ignore"):
        p1 = a[1] * a[1] + a[2] * a[2] + a[5] * a[5]
        q = (a[0] + a[4] + a[8]) / 3.0
        p2 = (a[0] - q) * (a[0] - q) + (a[4] - q) * (a[4] - q) + (a[8] - q) * (a[8] - q) \
            + 2.0 * p1
        p = np.sqrt(p2 / 6.0)
        b = [(a[k] - (q if k % 4 == 0 else 0.0)) / p for k in range(9)]
        r = (b[0] * (b[4] * b[8] - b[5] * b[7]) - b[1] * (b[3] * b[8] - b[5] * b[6])
             + b[2] * (b[3] * b[7] - b[4] * b[6])) / 2.0
        phi = np.where(r <= -1.0, np.pi / 3.0, np.where(r >= 1.0, 0.0,
                                                        np.arccos(np.clip(r, -1, 1)) / 3.0))
        e1 = q + 2.0 * p * np.cos(phi)
        e3 = q + 2.0 * p * np.cos(phi + 2.0 * np.pi / 3.0)
        out = np.where(e1 > 0.0, e3 / e1, 0.0)
        lo = np.minimum(np.minimum(a[0], a[4]), a[8])
        hi = np.maximum(np.maximum(a[0], a[4]), a[8])
        diag = np.where(hi > 0.0, lo / hi, 0.0)
        out = np.where(p1 == 0.0, diag, out)
    return np.where(np.isfinite(N).all(axis=(1, 2)), out, 0.0)


def _cr_distance(J, theta, other, sigma):
    """|J (other - theta)| / sigma: Cramer-Rao (Mahalanobis) distance of two poses."""
    dx = other - theta
    s = np.zeros(theta.shape[0])
    for i in range(4):
        d = J[:, i, 0] * dx[:, 0] + J[:, i, 1] * dx[:, 1] + J[:, i, 2] * dx[:, 2]
        s += d * d
    return np.sqrt(s) / sigma


def _outside(params, theta, sigma, factor, half_range):
    """OUT_OF_WORKSPACE by the noise-margin rule: some |theta_i| > half_range +
    WORKSPACE_TOL + (factor + ACCEPT_FACTOR) sigma sqrt(CRLB_ii / sigma^2) (rows)."""
    with np.errstate(invalid="ignore"):
        out = forward.rows_any(np.abs(theta) > half_range + schema.WORKSPACE_TOL)
    idx = np.flatnonzero(out)
    if idx.size:
        _, Nw = _normal(params, theta[idx])
        with np.errstate(invalid="ignore"):
            margin = (factor + schema.ACCEPT_FACTOR) * sigma * np.sqrt(_inverse_diagonal(Nw))
            out[idx] = forward.rows_any(np.abs(theta[idx]) > half_range
                                        + schema.WORKSPACE_TOL + margin)
    return out


def _solver(params, c, work, offset, theta0, sigma, factor):
    """The current solver: Gauss-Newton on the angles (gauss_newton) from the
    nearest symmetric model's full closed form on rho - o (or from theta0), canonical.
    Returns (theta, converged, seed_bad, ambiguous)."""
    m = work.shape[0]
    seed_bad = np.zeros(m, dtype=bool)
    ambiguous = np.zeros(m, dtype=bool)
    if theta0 is None:
        with np.errstate(all="ignore"):
            out = forward.closed(c, work - offset)
        seed = out.theta
        seed_bad = ~((out.reach > 0) & (out.circle_disc >= 0)
                     & forward.rows_all(np.isfinite(seed)))
        seed = np.where(seed_bad[:, None], 0.0, seed)
        ambiguous = out.circle_margin < 2 * factor * sigma
    else:
        seed = theta0
    th, cv, _ = gauss_newton(params, work, seed)
    fin = forward.rows_all(np.isfinite(th))
    if fin.any():
        th[fin] = _canonical(th[fin])
    return th, cv, seed_bad, ambiguous


def _resolve(params, c, rho, p: Pass, theta0, seeded, sigma, factor, half_range,
             model_err) -> tuple:
    """The samples the fast pass does not answer: (theta, residual, redundancy, null,
    status) under the rules of the module docstring."""
    m = rho.shape[0]
    offset = np.asarray(params[24:])
    status = np.zeros(m, dtype=np.int64)
    finite = forward.rows_all(np.isfinite(rho))
    valid = finite & forward.rows_all(rho - offset > 0)
    status[~finite] = Status.NON_FINITE
    status[finite & ~valid] = Status.NON_POSITIVE
    home = np.asarray(gen.legmodel_ik(*params, 0.0, 0.0, 0.0), dtype=np.float64)
    work = np.where(valid[:, None], rho, home)
    theta = p.theta.copy()
    conv = p.certified & forward.rows_all(np.isfinite(theta))
    seed_bad = np.zeros(m, dtype=bool)
    ambiguous = np.zeros(m, dtype=bool)
    # the current solver where the fast pass did not certify; where it did but the seed
    # was off its Cramer branch, the current solver's answer is one more candidate
    other = np.full((m, 3), np.nan)
    redo = np.flatnonzero(~conv | ((~p.cramer) if theta0 is None else False))
    if redo.size:
        th, cv, sb, amb = _solver(params, c, work[redo], offset,
                                  None if theta0 is None else theta0[redo], sigma, factor)
        mine = ~conv[redo]
        theta[redo[mine]], conv[redo[mine]] = th[mine], cv[mine]
        seed_bad[redo[mine]], ambiguous[redo[mine]] = sb[mine], amb[mine]
        other[redo[~mine]] = th[~mine]
    residual, redundancy, null = _leg_check(params, work, theta)
    fin = forward.rows_all(np.isfinite(theta))
    J, _ = _normal(params, np.where(fin[:, None], theta, 0.0))
    with np.errstate(invalid="ignore"):
        explained = np.sqrt(np.maximum(4 * residual**2 - redundancy**2, 0.0))
        explains = conv & (explained <= schema.ACCEPT_FACTOR * sigma)
        consistent = np.abs(redundancy) <= factor * sigma
    found = explains & consistent
    # ambiguity candidates for every valid sample: screened ones; all of them, with the
    # grid of starts, where the answer does not explain the legs (a wrong minimum of
    # Gauss-Newton, or no seed, must not read as a faulty sensor or unreachable legs) or
    # where the screens are off (model_err = inf: workspaces beyond +-30 deg)
    live = valid
    every = live & (~found | (model_err == math.inf))
    rows, starts = [], []
    if theta0 is None:
        with np.errstate(invalid="ignore"):
            screen = (p.alt_margin.T < schema.ALT_SCREEN * sigma + model_err) | every
            for sel, start in _alternative_starts(c, p.q_corrected, live & screen):
                rows.append(sel)
                starts.append(start)
        sel = np.flatnonzero(live & forward.rows_all(np.isfinite(other)))
        rows.append(sel)
        starts.append(other[sel])
    else:
        rows.append(np.flatnonzero(live))
        starts.append(seeded.theta[live])
    sel = np.flatnonzero(live & fin)
    if sel.size:
        mirror = theta[sel] * np.array([-1.0, -1.0, 1.0])
        with np.errstate(invalid="ignore"):
            gap = np.sqrt(np.sum((work[sel] - np.asarray(
                gen.legmodel_ik(*params, *mirror.T)).reshape(-1, 4)) ** 2, axis=-1))
        near = (gap < schema.MIRROR_SCREEN * sigma + model_err) | every[sel]
        rows.append(sel[near])
        starts.append(mirror[near])
    sel = np.flatnonzero(every)
    for g in grid_starts(half_range):
        rows.append(sel)
        starts.append(np.broadcast_to(g, (sel.size, 3)))
    at = np.concatenate(rows) if rows else np.empty(0, dtype=np.intp)
    start = np.concatenate(starts) if rows else np.empty((0, 3))
    keep = forward.rows_all(np.isfinite(start))
    at, start = at[keep], start[keep]
    singular = np.zeros(m, dtype=bool)
    swapped = np.zeros(m, dtype=bool)
    if at.size:
        cth, ccv, cres, cred, cnull, _ = polish(params, work[at], start)
        cfin = forward.rows_all(np.isfinite(cth))
        with np.errstate(invalid="ignore"):
            passes = (ccv & cfin & (np.abs(cred) <= factor * sigma)
                      & (np.sqrt(np.maximum(4 * cres**2 - cred**2, 0.0))
                         <= schema.ACCEPT_FACTOR * sigma))
            distinct = ~found[at] | (_cr_distance(J[at], theta[at], cth, sigma)
                                     > schema.DISTINCT_FACTOR)
        # a pose outside the declared workspace (by the noise-margin rule) competes with none
        idx = np.flatnonzero(passes & distinct)
        inside = np.zeros(at.size, dtype=bool)
        inside[idx] = ~_outside(params, cth[idx], sigma, factor, half_range)
        cand = np.flatnonzero(passes & distinct & inside)
        limit = (schema.AMBIGUITY_FACTOR * sigma) * (schema.AMBIGUITY_FACTOR * sigma)
        Jc = np.empty((at.size, 4, 3))
        Jc[cand] = _normal(params, cth[cand])[0]  # at each accepted candidate
        order = np.argsort(at[cand], kind="stable")
        groups = np.split(cand[order], np.flatnonzero(np.diff(at[cand][order])) + 1)
        for sel_i in groups if cand.size else ():  # samples with a second accepted pose
            i = at[sel_i[0]]
            thetas = [theta[i], *cth[sel_i]]
            r2 = [redundancy[i] ** 2, *cred[sel_i] ** 2]
            pool = ([0] if found[i] else []) + list(range(1, len(thetas)))
            best = min(pool, key=lambda j: r2[j])
            near = [j for j in pool if j != best and r2[j] <= r2[best] + limit]

            def apart(j, best=best, sel_i=sel_i, thetas=thetas):
                jb = Jc[sel_i[best - 1]][None]
                return bool(_cr_distance(jb, thetas[best][None], thetas[j][None], sigma)[0]
                            > schema.DISTINCT_FACTOR)

            if near and any(j == 0 or best == 0 or apart(j) for j in near):
                singular[i] = True
            elif best != 0:  # a clearly better pose is the answer
                j = sel_i[best - 1]
                theta[i], residual[i], redundancy[i], null[i] = cth[j], cres[j], cred[j], \
                    cnull[j]
                conv[i] = explains[i] = consistent[i] = True
                seed_bad[i] = ambiguous[i] = False
                swapped[i] = True
        # a second minimum within the noise of the answer (not distinct) that fits the legs
        # better is the maximum-likelihood pose: Gauss-Newton ended in the other one
        close = np.flatnonzero(passes & ~distinct & found[at])
        tiny = (1e-3 * sigma) * (1e-3 * sigma)
        for j in close[np.argsort(at[close], kind="stable")]:
            i = at[j]
            if singular[i] or swapped[i]:
                continue
            if 4 * cres[j] * cres[j] + tiny < 4 * residual[i] * residual[i]:
                theta[i], residual[i], redundancy[i], null[i] = cth[j], cres[j], cred[j], \
                    cnull[j]
    fin = forward.rows_all(np.isfinite(theta))
    _, N = _normal(params, np.where(fin[:, None], theta, 0.0))
    rcond = np.where(fin, _rcond(N), 0.0)
    # no seed and an answer that does not explain the legs - unless two accepted poses were
    # found (SINGULAR: the legs are reachable; the current solver, not converged there in
    # one backend and converged in the other, must not decide between the two statuses)
    _flag(status, seed_bad & ~explains & ~singular, Status.UNREACHABLE)
    _flag(status, ambiguous | ~(rcond >= schema.LEGMODEL_RCOND_MIN) | singular,
          Status.SINGULAR)
    _flag(status, ~conv, Status.NOT_CONVERGED)
    _flag(status, ~explains & consistent, Status.NOT_CONVERGED)
    _flag(status, ~consistent, Status.INCONSISTENT)
    ok = np.flatnonzero(status == Status.OK)
    if ok.size:
        _flag(status, np.isin(np.arange(m), ok[_outside(params, theta[ok], sigma, factor,
                                                         half_range)]),
              Status.OUT_OF_WORKSPACE)
    return theta, residual, redundancy, null, status


#: Gauss-Newton steps on the rotation at most, polishing a candidate (:func:`polish`).
POLISH_MAX_ITER = schema.LEGMODEL_MAX_ITER


class Polished(NamedTuple):
    """:func:`polish`'s result over m candidates: theta (m, 3) rad, converged (m),
    residual, redundancy (m) m, null (m, 4), returned (m): came back within NEAR_TOL of
    its ``home`` after the plain steps (not polished further, not converged)."""

    theta: np.ndarray
    converged: np.ndarray
    residual: np.ndarray
    redundancy: np.ndarray
    null: np.ndarray
    returned: np.ndarray


def polish(params: tuple, rho: np.ndarray, theta: np.ndarray, plain: int = 0,
           home: np.ndarray | None = None) -> Polished:
    """Gauss-Newton on the rotation from ``theta`` (m, 3) rad: ``plain`` steps of the step
    kernel, then the check kernel step by step until the step certifies (<= CERTIFY_TOL);
    a candidate whose Gauss-Newton step is within NEWTON_NEAR rad (every angle) but not
    certified takes the Newton check from then on, certified like the fast pass
    (:func:`newton_certified`): on noisy legs Gauss-Newton converges linearly, at 3 mm of
    noise about 0.65x per step, and would not certify a competitor of a Newton-certified
    answer in POLISH_MAX_ITER steps in all; the leg check of the certifying kernel.  ``home``
    (m, 9) rotations (row-major), with plain > 0: a candidate whose rotation after the
    plain steps is within NEAR_TOL of its home in every entry has returned to that pose's
    basin and stops there (``returned``)."""
    m = rho.shape[0]
    _, kst, kc, kn = constants(params)
    out_theta = np.full((m, 3), np.nan)
    conv = np.zeros(m, dtype=bool)
    back = np.zeros(m, dtype=bool)
    res, red, null = np.full(m, np.nan), np.full(m, np.nan), np.full((m, 4), np.nan)
    with np.errstate(all="ignore"):
        S = np.stack(gen.general_fk_rotation(*np.ascontiguousarray(theta.T)), axis=-1)
        active = np.flatnonzero(forward.rows_all(np.isfinite(S)))
        S = S[active]
        cols = np.ascontiguousarray(rho[active].T)
        if plain and active.size:
            Sc = tuple(np.ascontiguousarray(S.T))
            for _ in range(plain):
                Sc = gen.general_fk_step(*kst, *cols, *Sc)
            S = np.stack(Sc, axis=-1)
            alive = forward.rows_all(np.isfinite(S))
            if home is not None:
                near = forward.rows_all(np.abs(S - home[active]) <= NEAR_TOL)
                back[active[near]] = True
                alive &= ~near
            active, S, cols = active[alive], S[alive], cols[:, alive]
        newton = np.zeros(active.size, dtype=bool)  # the lanes past NEWTON_NEAR
        for _ in range(POLISH_MAX_ITER - plain):
            if active.size == 0:
                break
            Sn = np.empty_like(S)
            done = np.zeros(active.size, dtype=bool)
            switch = np.zeros(active.size, dtype=bool)
            for use_newton in (False, True):
                lane = np.flatnonzero(newton == use_newton)
                if lane.size == 0:
                    continue
                args = (*cols[:, lane], *S[lane].T)
                if use_newton:
                    chk = gen.general_fk_newton(*kn, *args)
                    ok = newton_certified(chk.step, chk.minors)
                else:
                    chk = gen.general_fk_check(*kc, *args)
                    step = np.abs(chk.step)
                    ok = (step[:, 0] <= CERTIFY_TOL) & (step[:, 1] <= CERTIFY_TOL) \
                        & (step[:, 2] <= CERTIFY_TOL)
                    switch[lane] = ~ok & forward.rows_all(step <= NEWTON_NEAR)
                Sn[lane] = np.stack(chk[-9:], axis=-1)
                done[lane] = ok
                if ok.any():
                    i = active[lane[ok]]
                    out_theta[i] = np.arctan2(chk.atan2_y[ok], chk.atan2_x[ok])
                    conv[i] = True
                    res[i], red[i], null[i] = chk.residual[ok], chk.redundancy[ok], \
                        chk.null[ok]
            alive = forward.rows_all(np.isfinite(Sn)) & ~done
            newton |= switch
            active, S, cols, newton = active[alive], Sn[alive], cols[:, alive], newton[alive]
    return Polished(out_theta, conv, res, red, null, back)


#: The extra starts of the candidate search (forward.grid_starts, shared with three legs).
grid_starts = forward.grid_starts


# -- building a model ---------------------------------------------------------------------

def _poses(half_range: float, n: int, seed: int) -> np.ndarray:
    return np.random.default_rng(seed).uniform(-half_range, half_range, (n, 3))


def _ik(params: tuple, theta: np.ndarray) -> np.ndarray:
    return np.asarray(gen.legmodel_ik(*params, *theta.T), dtype=np.float64).reshape(-1, 4)


def choose_steps(params, half_range: float, n: int = BUILD_POSES, seed: int = 0) -> int:
    """The smallest k in 1..MAX_STEPS for which the fast pass certifies all but at most
    EXTEND_SHARE of ``n`` seeded exact poses uniform in |theta_i| <= half_range whose closed
    forms are on their Cramer branch (the others take the current solver whatever k), and
    the pass plus :func:`extend`'s EXTEND_ITER steps certifies every one; MAX_STEPS if
    none.  Fewer steps for all and one or two more on a few samples costs less than one
    more step for all."""
    params = tuple(float(v) for v in params)
    theta = _poses(half_range, n, seed)
    rho = _ik(params, theta)
    for k in range(1, MAX_STEPS + 1):
        p = fast_pass(params, k, rho)
        cert = p.certified[p.cramer]
        if cert.size == 0 or np.mean(~cert) > EXTEND_SHARE:
            continue
        q = fast_pass(params, k + EXTEND_ITER, rho)
        if np.all(q.certified[q.cramer]):
            return k
    return MAX_STEPS


def model_error(params, seed_coeffs, half_range: float, n: int = BUILD_POSES,
                seed: int = 0) -> float:
    """The screen allowance (m) for the nearest symmetric model's error: MODEL_ERROR_MARGIN
    times the largest range, over ``n`` seeded poses in the declared workspace, of a leg's
    difference (rho_i - o_i) - rho_sym_i.  An alternative (or the mirror) comes from the
    symmetric model corrected at the answer, and a second pose of the general model meets
    that correction's error at another pose: the difference of the model error at two
    poses of the workspace, at most its range there (its constant part cancels).
    ``inf`` (no screens: every sample's candidates are polished) for half_range >
    SCREENED_HALF_RANGE: beyond +-30 deg the general model's second solutions lie anywhere
    relative to the screens (measured on a 1 mm robot at +-60 deg: alternatives up to 9,
    mirrors up to 19 times twice the largest leg difference)."""
    if half_range > SCREENED_HALF_RANGE + schema.WORKSPACE_TOL:
        return math.inf
    params = tuple(float(v) for v in params)
    theta = _poses(half_range, n, seed)
    rho = _ik(params, theta) - np.asarray(params[24:])
    sym = np.asarray(gen.ik(*tuple(seed_coeffs), *theta.T)).reshape(-1, 4)
    d = rho - sym
    return float(MODEL_ERROR_MARGIN * np.max(np.max(d, axis=0) - np.min(d, axis=0)))


def condition_number(params, half_range: float) -> float:
    """The largest cond(d rho / d theta) of the general model over a 9^3 grid of
    |theta_i| <= half_range (inf where the Jacobian is not finite)."""
    params = tuple(float(v) for v in params)
    axis = np.linspace(-half_range, half_range, 9)
    grid = np.stack(np.meshgrid(axis, axis, axis, indexing="ij"), axis=-1).reshape(-1, 3)
    with np.errstate(all="ignore"):
        J = np.asarray(gen.legmodel_ik_jacobian(*params, *grid.T)).reshape(-1, 4, 3)
        if not np.all(np.isfinite(J)):
            return math.inf
        sv = np.linalg.svd(J, compute_uv=False)
        return float(np.max(sv[:, 0] / sv[:, -1]))


def gauss_newton(m: tuple, rho: np.ndarray, theta: np.ndarray, max_iter: int = MAX_ITER,
                 tol: float = STEP_TOL):
    """Gauss-Newton on rho (n, 4) - legmodel_ik(theta) from theta (n, 3) (rad).

    Returns (theta, converged, rcond of J^T J at the result); each sample stops once
    its step is below ``tol`` (rad) in every angle, so converged samples stop costing.
    """
    theta = np.array(theta, dtype=np.float64)
    n = theta.shape[0]
    conv = np.zeros(n, dtype=bool)
    active = np.arange(n)
    with np.errstate(all="ignore"):
        for _ in range(max_iter):
            th = theta[active]
            k = active.size
            # one sample: Python floats (scalar arithmetic, ~10x faster than 1-element arrays)
            args = (*m, *(th[0].tolist() if k == 1 else (th[:, 0], th[:, 1], th[:, 2])))
            resid = rho[active] - np.reshape(gen.legmodel_ik(*args), (k, 4))
            J = np.reshape(gen.legmodel_ik_jacobian(*args), (k, 4, 3))
            JtJ = np.einsum("nki,nkj->nij", J, J)
            Jtr = np.einsum("nki,nk->ni", J, resid)
            fin = np.isfinite(JtJ).all(axis=(1, 2)) & np.isfinite(Jtr).all(axis=1)
            JtJ[~fin] = np.eye(3)
            Jtr[~fin] = 0.0
            scale = np.trace(JtJ, axis1=1, axis2=2) / 3
            solvable = fin & (np.linalg.det(JtJ) > 1e-15 * scale**3)
            step = np.full_like(Jtr, np.nan)
            step[solvable] = np.linalg.solve(JtJ[solvable], Jtr[solvable][..., None])[..., 0]
            theta[active] = th + np.where(solvable[:, None], step, 0.0)
            done = solvable & (np.abs(step) <= tol).all(axis=1)
            failed = ~solvable | ~np.isfinite(theta[active]).all(axis=1)
            conv[active[done]] = True
            active = active[~done & ~failed]
            if active.size == 0:
                break
        last = theta[0].tolist() if n == 1 else (theta[:, 0], theta[:, 1], theta[:, 2])
        J = np.reshape(gen.legmodel_ik_jacobian(*m, *last), (n, 4, 3))
        JtJ = np.einsum("nki,nkj->nij", J, J)
        fin = np.isfinite(JtJ).all(axis=(1, 2))
        JtJ[~fin] = 0.0
        ev = np.linalg.eigvalsh(JtJ)
        rcond = np.where(fin, ev[:, 0] / ev[:, -1], 0.0)
    return theta, conv, rcond
