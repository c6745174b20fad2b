"""Kinematic calibration of the general leg model (28 parameters, see legmodel).

* :func:`calibrate` - from measured pose / leg-length pairs (an external tracker or
  encoder gives theta): all 28 parameters are identifiable.
* :func:`self_calibrate` - from leg readings alone (poses unknown): the fourth, redundant
  leg makes 22 parameter combinations identifiable; the other 6 are the orientation of
  the base frame and of the moving frame (rotate every a_i, or every p_i, and absorb it in
  S), fixed here by a stated gauge convention.
* :func:`design_poses` - greedy D-optimal choice of the poses to measure.

Both estimators are maximum likelihood under i.i.d. N(0, sigma^2) leg noise (Gauss-Newton
on the leg residuals with the generated identification Jacobian
``legmodel_parameter_jacobian``); covariances are the Cramer-Rao bound sigma^2 (J^T J)^-1
at the solution.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from shoulder_sym._arrays import as_float_array, as_positive_scalar
from shoulder_sym.errors import InputError, ShoulderError
from shoulder_sym.generated import kinematics as gen
from shoulder_sym.kinematics.legshoulder import LegShoulder, gauss_newton
from shoulder_sym.kinematics.shoulder import DEFAULT_SIGMA
from shoulder_sym.model.geometry import Geometry
from shoulder_sym.model.legmodel import N_PARAMETERS, PARAMETER_NAMES, LegModel
from shoulder_sym.status import Status

#: Fewest pose / leg pairs :func:`calibrate` accepts (4 n equations for 28 unknowns).
MIN_POSES = 10
#: Fewest leg readings :func:`self_calibrate` accepts (n - 22 degrees of freedom).
MIN_POSES_SELF = 50
#: Combinations :func:`self_calibrate` identifies (28 parameters less the 6 gauge ones).
SELF_RANK = N_PARAMETERS - 6
#: Fewest *distinct* leg readings :func:`self_calibrate` accepts: each pose adds 4
#: equations and 3 unknowns, so 22 combinations need more than 22 distinct poses.
MIN_DISTINCT_SELF = SELF_RANK + 1
#: Largest ``points`` :func:`pose_grid` accepts (41^3 = 68921 candidate poses; the 4 x 28
#: identification Jacobians of design_poses then take 62 MB).
MAX_GRID_POINTS = 41
#: A direction whose singular value is below this fraction of the largest is "weak".
WEAK_RELATIVE = 0.05
#: Singular values below this fraction of the largest count as zero (rank).
RANK_RTOL = 1e-6
#: A fit whose chi-square exceeds dof + CHI2_SIGMAS sqrt(2 dof) does not explain the data.
CHI2_SIGMAS = 8.0
#: A calibrated point or offset further than this (m) from the nominal: wrong nominal.
MAX_CHANGE = 0.02
GAUGE_CONVENTION = (
    "base and moving frames as close as possible to the nominal ones in the least-squares "
    "sense: the calibrated a_i are rotated so that sum |a_i - a_i,nominal|^2 is minimal "
    "over rotations (Kabsch), likewise the p_i; the poses absorb both rotations")


class CalibrationError(ShoulderError):
    """Calibration cannot give a trustworthy model (degenerate poses, wrong nominal, ...)."""


@dataclass(frozen=True)
class Calibration:
    """Result of :func:`calibrate` / :func:`self_calibrate`.

    model: the calibrated :class:`LegModel`.
    covariance: (28, 28) m^2, order base.ravel(), platform.ravel(), offset (for
        self-calibration: in the gauge of ``gauge``, rank 22).
    rank: number of identifiable parameter combinations (28 with poses, 22 without).
    rms_before / rms_after: RMS leg residual (m) of the nominal / calibrated model (at the
        measured poses, or at each model's best poses for self-calibration).
    singular_values: relative singular values of the (gauge-fixed) identification problem,
        largest first.
    weak_directions: (k, 28) unit parameter directions whose singular value is below
        WEAK_RELATIVE of the largest (worst first); weak_std (k,) their std (m).
    chi2, dof: sum of squared residuals / sigma^2 and its degrees of freedom.
    poses: (n, 3) estimated poses (rad) for self-calibration, None otherwise.
    gauge: the gauge convention (self-calibration), "" otherwise.
    """

    model: LegModel
    covariance: np.ndarray
    rank: int
    rms_before: float
    rms_after: float
    singular_values: np.ndarray
    weak_directions: np.ndarray
    weak_std: np.ndarray
    chi2: float
    dof: int
    iterations: int
    poses: np.ndarray | None = None
    gauge: str = ""

    @property
    def std(self) -> np.ndarray:
        """(28,) standard deviations (m) of the calibrated parameters."""
        return np.sqrt(np.clip(np.diag(self.covariance), 0.0, None))

    def describe_weak(self, top: int = 3) -> list[str]:
        """One line per weak direction: its std and the parameters it mostly moves."""
        lines = []
        for v, s in zip(self.weak_directions, self.weak_std, strict=True):
            idx = np.argsort(-np.abs(v))[:top]
            terms = " ".join(f"{v[i]:+.2f} {PARAMETER_NAMES[i]}" for i in idx)
            lines.append(f"std {s:.2e} m along {terms} ...")
        return lines


# -- input checks ----------------------------------------------------------------------------
def _nominal(nominal) -> LegModel:
    if isinstance(nominal, LegModel):
        return nominal
    if isinstance(nominal, Geometry):
        return LegModel.from_geometry(nominal)
    raise InputError(f"nominal must be a LegModel or Geometry; got {type(nominal).__name__}")


def _rows(x, name: str, last: int, unit: str, minimum: int) -> np.ndarray:
    arr = as_float_array(x, name, last, unit, finite=False)
    if arr.ndim != 2:
        raise InputError(f"{name} must have shape (n, {last}) ({unit}); got {arr.shape}")
    bad = ~np.isfinite(arr).all(axis=1)
    if bad.any():
        rows = np.flatnonzero(bad)
        raise InputError(f"{name} has NaN or infinite values in {rows.size} rows (first: row "
                         f"{int(rows[0])}); drop those samples before calibrating")
    if arr.shape[0] < minimum:
        raise InputError(f"too few poses: {arr.shape[0]} rows of {name}; at least {minimum} "
                         "are needed")
    return arr


# -- shared linear algebra ----------------------------------------------------------------------
def _ik(x: np.ndarray, theta: np.ndarray) -> np.ndarray:
    return np.asarray(gen.legmodel_ik(*x.tolist(), *theta.T))


def _pjac(x: np.ndarray, theta: np.ndarray) -> np.ndarray:
    return np.asarray(gen.legmodel_parameter_jacobian(*x.tolist(), *theta.T))


def _tjac(x: np.ndarray, theta: np.ndarray) -> np.ndarray:
    return np.asarray(gen.legmodel_ik_jacobian(*x.tolist(), *theta.T))


def _relative_sv(lam: np.ndarray) -> np.ndarray:
    """Relative singular values sqrt(lam / lam[0]) of J from the eigenvalues lam of J^T J,
    largest first (round-off negatives count as 0); rank = count above RANK_RTOL."""
    return np.sqrt(np.clip(lam, 0.0, None) / lam[0])


def _information(H: np.ndarray, Z: np.ndarray, sigma: float):
    """Covariance, rank, relative singular values, weak directions and their std from the
    information matrix H = J^T J (28 x 28) restricted to the columns of Z."""
    Hz = Z.T @ H @ Z
    lam, V = np.linalg.eigh(0.5 * (Hz + Hz.T))
    lam, V = lam[::-1], V[:, ::-1]
    sv = _relative_sv(lam)
    rank = int(np.sum(sv > RANK_RTOL))
    with np.errstate(divide="ignore"):
        inv = np.where(sv > RANK_RTOL, 1.0 / np.where(lam > 0, lam, 1.0), 0.0)
    cov = sigma**2 * (Z @ V) @ np.diag(inv) @ (Z @ V).T
    weak = np.flatnonzero((sv < WEAK_RELATIVE) & (sv > RANK_RTOL))[::-1]
    directions = (Z @ V[:, weak]).T
    std = sigma / np.sqrt(lam[weak])
    return cov, rank, sv, directions, std


def _check_fit(chi2: float, dof: int, rms: float, sigma: float, x: np.ndarray,
               x0: np.ndarray) -> None:
    if dof > 0 and chi2 > dof + CHI2_SIGMAS * math.sqrt(2 * dof):
        raise CalibrationError(
            f"the calibrated model does not explain the data: chi-square {chi2:.4g} for "
            f"{dof} degrees of freedom (RMS leg residual {rms:.3g} m = {rms / sigma:.3g} "
            "sigma); the nominal is wrong (other robot, legs in another order), the data "
            "hold outliers, or sigma is too small")
    moved = np.abs(x - x0)
    k = int(np.argmax(moved))
    if moved[k] > MAX_CHANGE:
        raise CalibrationError(
            f"the calibration moved {PARAMETER_NAMES[k]} by {moved[k]:.4g} m from the nominal "
            f"(more than MAX_CHANGE = {MAX_CHANGE} m): the nominal is not this robot")


# -- calibration from measured poses ------------------------------------------------------------
def calibrate(theta, rho, nominal, sigma: float = DEFAULT_SIGMA, *, max_iter: int = 50,
              strict: bool = True) -> Calibration:
    """Identify the 28 parameters from measured poses theta (n, 3) rad and leg readings
    rho (n, 4) m, n >= MIN_POSES, starting from ``nominal`` (LegModel or Geometry).

    Maximum likelihood under i.i.d. N(0, sigma^2) leg noise: Gauss-Newton (with step
    halving) on rho - ik(theta; x).  Poses are taken as exact (their error must be small
    next to sigma / |d rho / d theta|).  Raises CalibrationError for a degenerate pose set
    (rank < 28) and, if ``strict``, for a fit that does not explain the data (chi-square
    test) or that moves a parameter by more than MAX_CHANGE (a wrong nominal).
    """
    th = _rows(theta, "theta", 3, "rad", MIN_POSES)
    r = _rows(rho, "rho", 4, "m", MIN_POSES)
    if th.shape[0] != r.shape[0]:
        raise InputError(f"theta and rho must have the same number of rows; got "
                         f"{th.shape[0]} and {r.shape[0]}")
    sigma = as_positive_scalar(sigma, "sigma", "m")
    nom = _nominal(nominal)
    x0 = nom.parameters
    J = _pjac(x0, th)
    lam = np.linalg.eigvalsh(np.einsum("nki,nkj->ij", J, J))[::-1]
    rank0 = int(np.sum(_relative_sv(lam) > RANK_RTOL))
    if rank0 < N_PARAMETERS:
        raise CalibrationError(f"degenerate pose set: the identification Jacobian over these "
                               f"{th.shape[0]} poses has rank {rank0} < 28 (too few distinct "
                               "poses); measure poses spread over the workspace "
                               "(see design_poses)")
    x = x0.copy()
    res = (r - _ik(x, th)).ravel()
    rms_before = float(np.sqrt(np.mean(res**2)))
    cost = res @ res
    it = 0
    while it < max_iter:
        it += 1
        # normal equations (28 x 28, cond ~ 4e4): einsum and a small solve, no threaded
        # BLAS call on the tall 4n x 28 matrix (which costs 100x on a loaded 2-core host)
        J = _pjac(x, th)
        try:
            step = np.linalg.solve(np.einsum("nki,nkj->ij", J, J),
                                   np.einsum("nki,nk->i", J, res.reshape(-1, 4)))
        except np.linalg.LinAlgError:
            step = np.full(N_PARAMETERS, np.nan)
        if not np.all(np.isfinite(step)):
            raise CalibrationError(
                f"degenerate pose set / data: the Gauss-Newton normal equations became "
                f"singular at iteration {it} (the fit diverged); check that theta is in rad "
                f"(max |theta| = {np.max(np.abs(th)):.3g}; degrees? use np.radians), that "
                "theta and rho rows belong together, and that the poses are spread over the "
                "workspace (see design_poses)")
        t = 1.0
        while True:
            xn = x + t * step
            rn = (r - _ik(xn, th)).ravel()
            cn = rn @ rn
            if cn <= cost or t < 1e-6:
                break
            t *= 0.5
        small = np.max(np.abs(t * step)) <= 1e-13 or cost - cn <= 1e-15 * cost
        x, res, cost = xn, rn, cn
        if small:
            break
    J = _pjac(x, th)
    cov, rank, svr, weak, wstd = _information(np.einsum("nki,nkj->ij", J, J),
                                              np.eye(N_PARAMETERS), sigma)
    dof = res.size - N_PARAMETERS
    chi2 = float(cost / sigma**2)
    rms_after = float(np.sqrt(np.mean(res**2)))
    if strict:
        _check_fit(chi2, dof, rms_after, sigma, x, x0)
    return Calibration(model=LegModel.from_parameters(x), covariance=cov, rank=rank,
                       rms_before=rms_before, rms_after=rms_after, singular_values=svr,
                       weak_directions=weak, weak_std=wstd, chi2=chi2, dof=dof, iterations=it)


# -- self-calibration from the legs alone --------------------------------------------------------
def gauge_directions(x: np.ndarray) -> np.ndarray:
    """(28, 6) parameter directions that change no leg length once the poses adapt:
    columns 0-2 rotate every a_i about the base axes (delta a_i = e_k x a_i), columns 3-5
    every p_i about the moving axes (delta p_i = e_k x p_i)."""
    a, p = x[:12].reshape(4, 3), x[12:24].reshape(4, 3)
    G = np.zeros((N_PARAMETERS, 6))
    for k in range(3):
        e = np.eye(3)[k]
        G[:12, k] = np.cross(e, a).ravel()
        G[12:24, 3 + k] = np.cross(e, p).ravel()
    return G


def _kabsch(points: np.ndarray, target: np.ndarray) -> np.ndarray:
    """The rotation R minimising sum |R points_i - target_i|^2."""
    U, _, Vt = np.linalg.svd(target.T @ points)
    d = np.sign(np.linalg.det(U @ Vt))
    return U @ np.diag([1.0, 1.0, d]) @ Vt


def _fix_gauge(x: np.ndarray, x0: np.ndarray) -> np.ndarray:
    """``x`` with its base and moving points rotated onto the nominal ones (Kabsch)."""
    a, p = x[:12].reshape(4, 3), x[12:24].reshape(4, 3)
    Ra = _kabsch(a, x0[:12].reshape(4, 3))
    Rp = _kabsch(p, x0[12:24].reshape(4, 3))
    return np.concatenate([(a @ Ra.T).ravel(), (p @ Rp.T).ravel(), x[24:]])


def _null(G: np.ndarray) -> np.ndarray:
    """Orthonormal basis (28, 28 - rank G) of the complement of G's columns."""
    U, s, _ = np.linalg.svd(G, full_matrices=True)
    return U[:, int(np.sum(s > 1e-12 * s[0])):]


def _reduced_system(x, th, r):
    """Schur complement over the poses: H (28, 28), g (28,), and the per-pose blocks."""
    Jp = _pjac(x, th)  # (n, 4, 28)
    Jt = _tjac(x, th)  # (n, 4, 3)
    U = np.einsum("nki,nkj->nij", Jt, Jt)
    Uinv = np.linalg.inv(U)
    W = np.einsum("nki,nkj->nij", Jp, Jt)  # (n, 28, 3)
    WUi = W @ Uinv
    H = np.einsum("nki,nkj->ij", Jp, Jp) - np.einsum("nij,nkj->ik", WUi, W)
    bt = np.einsum("nki,nk->ni", Jt, r)
    g = np.einsum("nki,nk->i", Jp, r) - np.einsum("nij,nj->i", WUi, bt)
    return H, g, Uinv, W, bt


def self_calibrate(rho, nominal, sigma: float = DEFAULT_SIGMA, *, max_iter: int = 100,
                   strict: bool = True,
                   progress: Callable[[int, float], None] | None = None) -> Calibration:
    """Identify the model from leg readings rho (n, 4) m alone, n >= MIN_POSES_SELF.

    Unknowns: the 28 parameters and the n poses; maximum likelihood by Gauss-Newton on
    the 4 n leg residuals, the poses eliminated by a Schur complement (3 x 3 per pose).
    The joint Jacobian has rank 28 + 3 n - 6: the 6 gauge directions (gauge_directions)
    are removed from every step and finally fixed by GAUGE_CONVENTION; ``rank`` reports
    the 22 identifiable combinations and ``covariance`` is in that gauge.
    ``progress(iteration, rms)`` is called after each iteration (for long runs).
    Raises CalibrationError for degenerate readings (fewer than MIN_DISTINCT_SELF = 23
    distinct rows, or an identification rank below SELF_RANK = 22 at the solution), where
    no initial pose exists under the nominal, and (strict)
    for a fit that does not explain the data or a wrong nominal, as :func:`calibrate`.
    """
    r = _rows(rho, "rho", 4, "m", MIN_POSES_SELF)
    distinct = np.unique(r, axis=0).shape[0]
    if distinct < MIN_DISTINCT_SELF:
        raise CalibrationError(f"degenerate readings: only {distinct} distinct rows of rho "
                               f"among {r.shape[0]}; self-calibration needs at least "
                               f"{MIN_DISTINCT_SELF} distinct poses to identify the "
                               f"{SELF_RANK} combinations (MIN_DISTINCT_SELF)")
    sigma = as_positive_scalar(sigma, "sigma", "m")
    nom = _nominal(nominal)
    x0 = nom.parameters
    start = LegShoulder(nom, half_range=math.pi).fk(r, errors="status")
    th = start.raw_theta.copy()
    # a wrong nominal leaves the legs INCONSISTENT, but each must still have a pose
    found = np.isin(start.status, (Status.OK, Status.INCONSISTENT, Status.OUT_OF_WORKSPACE))
    bad = ~found | ~np.isfinite(th).all(axis=1)
    if bad.any():
        k = int(np.flatnonzero(bad)[0])
        raise CalibrationError(f"{int(bad.sum())} leg readings have no pose under the nominal "
                               f"model (first: row {k}, {Status(int(start.status[k])).name}); "
                               "the nominal is wrong or those readings are faulty")
    rms_before = float(np.sqrt(np.mean(start.residual**2)))
    x = x0.copy()
    res = r - _ik(x, th)
    cost = float(np.sum(res**2))
    it = 0
    for it in range(1, max_iter + 1):
        try:
            H, g, Uinv, W, bt = _reduced_system(x, th, res)
            N = _null(gauge_directions(x))
            dx = N @ np.linalg.solve(N.T @ H @ N, N.T @ g)
        except np.linalg.LinAlgError:
            raise CalibrationError(f"degenerate readings: the Gauss-Newton system became "
                                   f"singular at iteration {it}; take readings spread over "
                                   "the workspace") from None
        dth = np.einsum("nij,nj->ni", Uinv, bt - np.einsum("nji,j->ni", W, dx))
        t = 1.0
        while True:
            xn, thn = x + t * dx, th + t * dth
            rn = r - _ik(xn, thn)
            cn = float(np.sum(rn**2))
            if cn <= cost or t < 1e-6:
                break
            t *= 0.5
        small = (np.max(np.abs(t * dx)) <= 1e-12 and np.max(np.abs(t * dth)) <= 1e-12) \
            or cost - cn <= 1e-10 * cost
        x, th, res, cost = xn, thn, rn, cn
        if progress is not None:
            progress(it, math.sqrt(cost / res.size))
        if small:
            break
    # the gauge: rotate the frames onto the nominal ones, then re-solve the poses exactly
    x = _fix_gauge(x, x0)
    th, _, _ = _best_poses(x, r, th)
    res = r - _ik(x, th)
    cost = float(np.sum(res**2))
    H, _, _, _, _ = _reduced_system(x, th, res)
    Z = _null(gauge_directions(x0))
    cov, _, svr, weak, wstd = _information(H, Z, sigma)  # rank: of the full H, below
    full = np.linalg.eigvalsh(0.5 * (H + H.T))[::-1]
    rank = int(np.sum(_relative_sv(full) > RANK_RTOL))
    if rank < SELF_RANK:
        raise CalibrationError(f"degenerate readings: the identification matrix over these "
                               f"{r.shape[0]} readings has rank {rank} < {SELF_RANK} (the "
                               "poses do not span enough of the workspace); take readings "
                               "spread over the workspace")
    dof = res.size - 3 * r.shape[0] - rank
    chi2 = cost / sigma**2
    rms_after = float(np.sqrt(np.mean(res**2)))
    if strict:
        _check_fit(chi2, dof, rms_after, sigma, x, x0)
    return Calibration(model=LegModel.from_parameters(x), covariance=cov, rank=rank,
                       rms_before=rms_before, rms_after=rms_after, singular_values=svr,
                       weak_directions=weak, weak_std=wstd, chi2=chi2, dof=dof, iterations=it,
                       poses=th, gauge=GAUGE_CONVENTION)


def _best_poses(x: np.ndarray, rho: np.ndarray, theta: np.ndarray):
    """Least-squares poses of ``rho`` under parameters ``x`` from ``theta`` (Gauss-Newton)."""
    return gauss_newton(tuple(x.tolist()), rho, theta)


# -- simulation and experiment design ----------------------------------------------------------
def simulate(model: LegModel, n: int, rng: np.random.Generator, sigma: float = DEFAULT_SIGMA,
             half_range: float = math.pi / 6):
    """n seeded random poses, uniform in |theta_i| <= half_range (rad), and their leg
    readings under ``model`` with i.i.d. N(0, sigma^2) noise: (theta (n, 3), rho (n, 4))."""
    theta = rng.uniform(-half_range, half_range, (n, 3))
    rho = _ik(model.parameters, theta) + rng.normal(0.0, sigma, (n, 4))
    return theta, rho


def pose_grid(half_range: float = math.pi / 6, points: int = 7) -> np.ndarray:
    """Candidate poses: a points^3 grid over |theta_i| <= half_range (rad), half_range
    finite and > 0, points an integer in 2..MAX_GRID_POINTS."""
    half_range = as_positive_scalar(half_range, "half_range", "rad")
    if not _is_count(points) or not 2 <= points <= MAX_GRID_POINTS:
        raise InputError(f"points must be an integer in 2..{MAX_GRID_POINTS} (MAX_GRID_POINTS; "
                         f"points^3 poses); got {points!r}")
    g = np.linspace(-half_range, half_range, points)
    return np.stack(np.meshgrid(g, g, g, indexing="ij"), axis=-1).reshape(-1, 3)


def _is_count(n) -> bool:
    """An int or numpy integer, not a bool (True is not a count)."""
    return isinstance(n, (int, np.integer)) and not isinstance(n, (bool, np.bool_))


def design_poses(nominal, n: int, candidates=None, half_range: float = math.pi / 6) -> np.ndarray:
    """Pick n distinct poses (n, 3) rad from ``candidates`` (default :func:`pose_grid`)
    that make calibration from measured poses well conditioned: greedy D-optimal design,
    each step adding the pose that most increases log det(sum J_k^T J_k) (J_k the 4 x 28
    identification Jacobian of pose k under ``nominal``), via the determinant lemma."""
    nom = _nominal(nominal)
    cand = pose_grid(half_range) if candidates is None else as_float_array(
        candidates, "candidates", 3, "rad", finite=True).reshape(-1, 3)
    if not _is_count(n) or n < 1 or n > cand.shape[0]:
        raise InputError(f"n must be an integer in 1..{cand.shape[0]} (the candidates); "
                         f"got {n!r}")
    J = _pjac(nom.parameters, cand)  # (m, 4, 28)
    scale = np.einsum("mki,mki->", J, J) / (cand.shape[0] * N_PARAMETERS)
    Minv = np.eye(N_PARAMETERS) / (1e-6 * scale)
    chosen: list[int] = []
    free = np.ones(cand.shape[0], dtype=bool)
    eye4 = np.eye(4)
    for _ in range(n):
        B = eye4 + np.einsum("mki,ij,mlj->mkl", J, Minv, J)
        gain = np.linalg.slogdet(B)[1]
        gain[~free] = -np.inf
        k = int(np.argmax(gain))
        chosen.append(k)
        free[k] = False
        Jk = J[k]
        MJ = Minv @ Jk.T
        Minv = Minv - MJ @ np.linalg.solve(eye4 + Jk @ MJ, MJ.T)
    return cand[chosen]


def predicted_fk_error(model: LegModel, covariance: np.ndarray, theta) -> np.ndarray:
    """RMS over the three angles (rad) of the FK error that the parameter uncertainty
    ``covariance`` (28 x 28, m^2) causes at poses theta (..., 3): the std of
    d theta = -pinv(J_theta) J_x dx."""
    th = as_float_array(theta, "theta", 3, "rad", finite=True)
    flat = th.reshape(-1, 3)
    x = model.parameters
    Jt, Jp = _tjac(x, flat), _pjac(x, flat)
    Jtt = np.swapaxes(Jt, -1, -2)
    D = -np.linalg.solve(Jtt @ Jt, Jtt @ Jp)  # (n, 3, 28)
    var = np.einsum("nik,kl,nil->n", D, covariance, D)
    return np.sqrt(np.clip(var, 0, None) / 3).reshape(th.shape[:-1])
