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
from dataclasses import dataclass, field

import numpy as np
from scipy.spatial.transform import Rotation
from scipy.stats import chi2 as _chi2_dist

from shoulder_sym._arrays import as_float_array, as_positive_scalar, is_real_number
from shoulder_sym.errors import InputError, ShoulderError
from shoulder_sym.generated import kinematics as gen
from shoulder_sym.kinematics.legshoulder import GeneralLegs, gauss_newton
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
#: Tail probability of the strict chi-square test, each tail: a fit whose chi-square is
#: above the chi-square(dof) quantile 1 - CHI2_TAIL does not explain the data (or sigma is
#: too small); one below the CHI2_TAIL quantile fits better than the noise allows (sigma,
#: or sigma_theta, too large: the covariance would be too big).  1e-9 ~ 6 sigma.
CHI2_TAIL = 1e-9
#: A self-calibration reading whose own chi-square (its 4 leg residuals at its best pose,
#: whitened) is above the chi-square(1) quantile 1 - OUTLIER_TAIL is dropped as an outlier
#: (1e-7: ~5.3 sigma; a clean set of 10^4 readings loses one with probability ~1e-3).
OUTLIER_TAIL = 1e-7
#: self_calibrate raises instead of dropping more than this fraction of the readings
#: (that many faulty readings mean a wrong nominal or wrong sigma, not a few bad rows).
MAX_DROPPED_FRACTION = 0.2
#: Rounds of refit-and-reclassify after which self_calibrate's outlier set must be stable.
MAX_OUTLIER_ROUNDS = 8
#: Each round drops only readings whose chi-square is within this factor of the worst one
#: (and above the OUTLIER_TAIL quantile): gross outliers go first, then the fit is redone.
OUTLIER_STEP = 100.0
#: Fewest measured poses :func:`fix_gauge` needs: the two frame rotations (6 unknowns)
#: from S_est,k = R_base S_k R_moving^T; two poses leave a rotation about the axis of their
#: relative rotation free, three with non-parallel relative rotation axes fix both.
MIN_GAUGE_POSES = 3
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
    poses: (n, 3) estimated poses (rad) for self-calibration (one row per input reading,
        NaN for dropped ones), None otherwise.
    gauge: the gauge convention (self-calibration), "" otherwise.
    dropped: (k,) indices of the input readings self_calibrate left out, ascending;
        dropped_reason: (k,) why, "no pose" (no pose under the nominal or the calibrated
        model) or "outlier" (chi-square of its legs above OUTLIER_TAIL).
    sigma, sigma_theta: the leg noise (m) and pose-measurement noise (rad) assumed.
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
    dropped: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=np.intp))
    dropped_reason: tuple[str, ...] = ()
    sigma: float = DEFAULT_SIGMA
    sigma_theta: float = 0.0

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

    def to_json(self) -> str:
        """Every field as JSON, covariance included (exact: shoulder_sym.serialization)."""
        from shoulder_sym.serialization import calibration_to_json

        return calibration_to_json(self)

    @classmethod
    def from_json(cls, text: str) -> Calibration:
        from shoulder_sym.serialization import calibration_from_json

        return calibration_from_json(cls, text)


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


def chi2_bounds(dof: int) -> tuple[float, float]:
    """The strict test's acceptance interval (low, high) for a chi-square with ``dof``
    degrees of freedom: its CHI2_TAIL and 1 - CHI2_TAIL quantiles."""
    return float(_chi2_dist.ppf(CHI2_TAIL, dof)), float(_chi2_dist.isf(CHI2_TAIL, dof))


def _check_fit(chi2: float, dof: int, rms: float, sigma: float, x: np.ndarray,
               x0: np.ndarray) -> None:
    low, high = chi2_bounds(dof) if dof > 0 else (0.0, math.inf)
    if chi2 > high:
        raise CalibrationError(
            f"the calibrated model does not explain the data: chi-square {chi2:.4g} for "
            f"{dof} degrees of freedom (accepted: {low:.4g}..{high:.4g}; RMS leg residual "
            f"{rms:.3g} m = {rms / sigma:.3g} sigma); the nominal is wrong (other robot, "
            "legs in another order), the data hold outliers, or sigma (or sigma_theta) is "
            "too small")
    if chi2 < low:
        raise CalibrationError(
            f"the fit is better than the stated noise allows: chi-square {chi2:.4g} for "
            f"{dof} degrees of freedom (accepted: {low:.4g}..{high:.4g}; RMS leg residual "
            f"{rms:.3g} m = {rms / sigma:.3g} sigma): sigma (or sigma_theta) is too large, "
            "so the covariance would be too large as well; pass the real noise level")
    moved = np.abs(x - x0)
    k = int(np.argmax(moved))
    if moved[k] > MAX_CHANGE:
        raise CalibrationError(
            f"the calibration moved {PARAMETER_NAMES[k]} by {moved[k]:.4g} m from the nominal "
            f"(more than MAX_CHANGE = {MAX_CHANGE} m): the nominal is not this robot")


# -- calibration from measured poses ------------------------------------------------------------
def _pose_weights(x: np.ndarray, theta: np.ndarray, sigma: float,
                  sigma_theta: float) -> np.ndarray:
    """(n, 4, 4) W_k = sigma^2 Sigma_k^-1, Sigma_k = sigma^2 I + sigma_theta^2 J_k J_k^T the
    covariance of rho_k - ik(theta_k) when the measured pose theta_k carries i.i.d.
    N(0, sigma_theta^2) errors (J_k = d rho / d theta there, linearised: errors in
    variables by effective variance).  The identity for sigma_theta = 0."""
    n = theta.shape[0]
    if sigma_theta == 0.0:
        return np.broadcast_to(np.eye(4), (n, 4, 4))
    Jt = _tjac(x, theta)
    cov = np.eye(4) + (sigma_theta / sigma) ** 2 * np.einsum("nki,nli->nkl", Jt, Jt)
    return np.linalg.inv(cov)


def calibrate(theta, rho, nominal, sigma: float = DEFAULT_SIGMA, *, sigma_theta: float = 0.0,
              max_iter: int = 50, strict: bool = True) -> Calibration:
    """Identify the 28 parameters from measured poses theta (n, 3) rad and leg readings
    rho (n, 4) m, n >= MIN_POSES, starting from ``nominal`` (LegModel or Geometry).

    Maximum likelihood under i.i.d. N(0, sigma^2) leg noise (m) and i.i.d.
    N(0, sigma_theta^2) errors of the measured angles (rad; 0: exact poses): Gauss-Newton
    (with step halving) on rho - ik(theta; x), each pose's four residuals weighted by the
    inverse of their covariance sigma^2 I + sigma_theta^2 J J^T (J = d rho / d theta; errors
    in variables, linearised).  With the right sigma_theta the covariance and the
    chi-square are honest; with sigma_theta = 0 and noisy poses the covariance is too small
    and the strict test rejects large pose sets.  Raises CalibrationError for a degenerate
    pose set (rank < 28) and, if ``strict``, for a fit outside the two-sided chi-square
    test (chi2_bounds: noise larger, or smaller, than sigma / sigma_theta say) or that
    moves a parameter by more than MAX_CHANGE (a wrong nominal).
    """
    th = _rows(theta, "theta", 3, "rad", MIN_POSES)
    r = _rows(rho, "rho", 4, "m", MIN_POSES)
    if th.shape[0] != r.shape[0]:
        raise InputError(f"theta and rho must have the same number of rows; got "
                         f"{th.shape[0]} and {r.shape[0]}")
    sigma = as_positive_scalar(sigma, "sigma", "m")
    sigma_theta = _non_negative(sigma_theta, "sigma_theta", "rad")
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
    res = r - _ik(x, th)
    rms_before = float(np.sqrt(np.mean(res**2)))
    it = 0
    # the weights depend (weakly) on x through J: fixed within a Gauss-Newton run, then
    # recomputed at its result and the run repeated (it converges in a step or two)
    for _ in range(2 if sigma_theta > 0 else 1):
        W = _pose_weights(x, th, sigma, sigma_theta)
        cost = float(np.einsum("nk,nkl,nl->", res, W, res))
        run = 0
        while run < max_iter:
            run += 1
            it += 1
            # normal equations (28 x 28, cond ~ 4e4): einsum and a small solve, no threaded
            # BLAS call on the tall 4n x 28 matrix (which costs 100x on a loaded 2-core host)
            J = _pjac(x, th)
            WJ = W @ J
            try:
                step = np.linalg.solve(np.einsum("nki,nkj->ij", J, WJ),
                                       np.einsum("nki,nk->i", WJ, res))
            except np.linalg.LinAlgError:
                step = np.full(N_PARAMETERS, np.nan)
            if not np.all(np.isfinite(step)):
                raise CalibrationError(
                    f"degenerate pose set / data: the Gauss-Newton normal equations became "
                    f"singular at iteration {it} (the fit diverged); check that theta is in "
                    f"rad (max |theta| = {np.max(np.abs(th)):.3g}; degrees? use np.radians), "
                    "that theta and rho rows belong together, and that the poses are spread "
                    "over the workspace (see design_poses)")
            t = 1.0
            while True:
                xn = x + t * step
                rn = r - _ik(xn, th)
                cn = float(np.einsum("nk,nkl,nl->", rn, W, rn))
                if cn <= cost or t < 1e-6:
                    break
                t *= 0.5
            small = np.max(np.abs(t * step)) <= 1e-13 or cost - cn <= 1e-15 * cost
            x, res, cost = xn, rn, cn
            if small:
                break
    W = _pose_weights(x, th, sigma, sigma_theta)
    cost = float(np.einsum("nk,nkl,nl->", res, W, res))
    J = _pjac(x, th)
    cov, rank, svr, weak, wstd = _information(np.einsum("nki,nkj->ij", J, W @ J),
                                              np.eye(N_PARAMETERS), sigma)
    dof = res.size - N_PARAMETERS
    chi2 = float(cost / sigma**2)
    rms_after = float(np.sqrt(np.mean(res**2)))
    if strict:
        _check_fit(chi2, dof, rms_after, sigma, x, x0)
    return Calibration(model=LegModel.from_parameters(x), covariance=cov, rank=rank,
                       rms_before=rms_before, rms_after=rms_after, singular_values=svr,
                       weak_directions=weak, weak_std=wstd, chi2=chi2, dof=dof, iterations=it,
                       sigma=sigma, sigma_theta=sigma_theta)


def _non_negative(value, name: str, unit: str) -> float:
    """A finite float >= 0 (0 allowed, unlike as_positive_scalar)."""
    if is_real_number(value) and float(value) == 0.0:
        return 0.0
    try:
        return as_positive_scalar(value, name, unit)
    except InputError:
        raise InputError(f"{name} must be a finite number >= 0 ({unit}); got {value!r}") \
            from None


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


def _self_fit(x: np.ndarray, th: np.ndarray, r: np.ndarray, max_iter: int,
              progress: Callable[[int, float], None] | None, it0: int):
    """Gauss-Newton over (parameters, poses) from (x, th) on readings r; gauge directions
    removed from every step.  Returns (x, th, iterations so far)."""
    res = r - _ik(x, th)
    cost = float(np.sum(res**2))
    it = it0
    for _ in range(max_iter):
        it += 1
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
    return x, th, it


def _self_rank(H: np.ndarray, n: int) -> int:
    """Rank of the reduced identification matrix H; CalibrationError below SELF_RANK."""
    full = np.linalg.eigvalsh(0.5 * (H + H.T))[::-1]
    rank = int(np.sum(_relative_sv(full) > RANK_RTOL))
    if rank < SELF_RANK:
        raise CalibrationError(f"degenerate readings: the identification matrix over these "
                               f"{n} readings has rank {rank} < {SELF_RANK} (the "
                               "poses do not span enough of the workspace); take readings "
                               "spread over the workspace")
    return rank


def _poses_under(x: np.ndarray, r: np.ndarray):
    """(theta (n, 3), has_pose (n,)) of readings r under parameters x: the gauss-newton FK
    over |theta_i| <= pi; a wrong model leaves legs INCONSISTENT, but each must have a pose."""
    res = GeneralLegs(LegModel.from_parameters(x), half_range=math.pi).fk(r, errors="status")
    th = res.raw_theta.copy()
    found = np.isin(res.status, (Status.OK, Status.INCONSISTENT, Status.OUT_OF_WORKSPACE))
    return th, found & np.isfinite(th).all(axis=1), res


def self_calibrate(rho, nominal, sigma: float = DEFAULT_SIGMA, *, max_iter: int = 100,
                   strict: bool = True,
                   progress: Callable[[int, float], None] | None = None) -> Calibration:
    """Identify the model from leg readings rho (n, 4) m alone, n >= MIN_POSES_SELF.

    Unknowns: the 28 parameters and the n poses; maximum likelihood by Gauss-Newton on
    the 4 n leg residuals, the poses eliminated by a Schur complement (3 x 3 per pose).
    The joint Jacobian has rank 28 + 3 n - 6: the 6 gauge directions (gauge_directions)
    are removed from every step and finally fixed by GAUGE_CONVENTION (or, from a few
    measured poses, by :func:`fix_gauge`); ``rank`` reports the 22 identifiable
    combinations and ``covariance`` is in that gauge.

    Faulty readings are left out, not fatal: a reading with no pose under the nominal
    model is left out of the first fit; after each fit every reading is re-classified under
    the calibrated model (its best pose; "no pose" if FK finds none, "outlier" if the
    chi-square of its four leg residuals exceeds the chi-square(1) quantile
    1 - OUTLIER_TAIL) and the fit is repeated on the others until that set is stable
    (at most MAX_OUTLIER_ROUNDS).  ``dropped`` / ``dropped_reason`` report them; their
    ``poses`` rows are NaN.  ``progress(iteration, rms)`` is called after each iteration.
    Raises CalibrationError for degenerate readings (fewer than MIN_DISTINCT_SELF = 23
    distinct rows, or an identification rank below SELF_RANK = 22 at the solution), when
    more than MAX_DROPPED_FRACTION of the readings would be dropped (a wrong nominal or
    sigma), and (strict) for a fit that does not explain the data or a wrong nominal, as
    :func:`calibrate`.
    """
    r = _rows(rho, "rho", 4, "m", MIN_POSES_SELF)
    n = r.shape[0]
    distinct = np.unique(r, axis=0).shape[0]
    if distinct < MIN_DISTINCT_SELF:
        raise CalibrationError(f"degenerate readings: only {distinct} distinct rows of rho "
                               f"among {n}; self-calibration needs at least "
                               f"{MIN_DISTINCT_SELF} distinct poses to identify the "
                               f"{SELF_RANK} combinations (MIN_DISTINCT_SELF)")
    sigma = as_positive_scalar(sigma, "sigma", "m")
    nom = _nominal(nominal)
    x0 = nom.parameters
    th_all, keep, start = _poses_under(x0, r)
    no_pose = ~keep
    first_bad = int(np.flatnonzero(no_pose)[0]) if no_pose.any() else -1

    def too_many(kept: np.ndarray, why: str) -> None:
        if n - kept.sum() > MAX_DROPPED_FRACTION * n or kept.sum() < MIN_POSES_SELF:
            raise CalibrationError(
                f"{n - int(kept.sum())} of {n} leg readings {why} (more than "
                f"MAX_DROPPED_FRACTION = {MAX_DROPPED_FRACTION}): the nominal is wrong (other "
                "robot, legs in another order), sigma is too small, or the readings are faulty"
                + (f" (first without a pose: row {first_bad}, "
                   f"{Status(int(start.status[first_bad])).name})" if first_bad >= 0 else ""))

    too_many(keep, "have no pose under the nominal model")
    rms_before = float(np.sqrt(np.mean(start.residual[keep] ** 2)))
    x, th = x0.copy(), th_all.copy()
    it = 0
    threshold = float(_chi2_dist.isf(OUTLIER_TAIL, 1))
    reason = np.full(n, "", dtype=object)
    reason[~keep] = "no pose"
    for _ in range(MAX_OUTLIER_ROUNDS):
        xk, thk, it = _self_fit(x, th[keep], r[keep], max_iter, progress, it)
        x = xk
        th[keep] = thk
        _self_rank(_reduced_system(x, thk, r[keep] - _ik(x, thk))[0], int(keep.sum()))
        # re-classify every reading under the calibrated model
        th_new, has_pose, _ = _poses_under(x, r)
        th_new[keep], _, _ = _best_poses(x, r[keep], thk)  # the fitted ones, polished
        chi2_each = np.sum((r - _ik(x, np.where(has_pose[:, None], th_new, 0.0))) ** 2,
                           axis=1) / sigma**2
        # gross outliers first: a fit they spoiled makes good readings look bad too, so
        # each round drops only those within a factor OUTLIER_STEP of the worst
        # (the worst of the readings still kept; one dropped before comes back only
        # below the threshold itself)
        kept = keep & has_pose
        worst = float(np.max(chi2_each[kept])) if kept.any() else 0.0
        cut = max(threshold, worst / OUTLIER_STEP)
        new_keep = has_pose & ((chi2_each <= threshold) | (keep & (chi2_each <= cut)))
        reason = np.where(~has_pose, "no pose", np.where(new_keep, "", "outlier"))
        th = np.where(has_pose[:, None], th_new, th)
        if np.array_equal(new_keep, keep):
            break
        keep = new_keep
    else:  # not stable after MAX_OUTLIER_ROUNDS: fit the last set once more
        x, th[keep], it = _self_fit(x, th[keep], r[keep], max_iter, progress, it)
    too_many(keep, "have no pose or are outliers under the calibrated model")
    # the gauge: rotate the frames onto the nominal ones, then re-solve the poses exactly
    x = _fix_gauge(x, x0)
    rk = r[keep]
    thk, _, _ = _best_poses(x, rk, th[keep])
    res = rk - _ik(x, thk)
    cost = float(np.sum(res**2))
    H, _, _, _, _ = _reduced_system(x, thk, res)
    Z = _null(gauge_directions(x0))
    cov, _, svr, weak, wstd = _information(H, Z, sigma)  # rank: of the full H, below
    rank = _self_rank(H, rk.shape[0])
    dof = res.size - 3 * rk.shape[0] - rank
    chi2 = cost / sigma**2
    rms_after = float(np.sqrt(np.mean(res**2)))
    if strict:
        _check_fit(chi2, dof, rms_after, sigma, x, x0)
    poses = np.full((n, 3), np.nan)
    poses[keep] = thk
    dropped = np.flatnonzero(~keep)
    return Calibration(model=LegModel.from_parameters(x), covariance=cov, rank=rank,
                       rms_before=rms_before, rms_after=rms_after, singular_values=svr,
                       weak_directions=weak, weak_std=wstd, chi2=chi2, dof=dof, iterations=it,
                       poses=poses, gauge=GAUGE_CONVENTION, dropped=dropped,
                       dropped_reason=tuple(str(reason[k]) for k in dropped), sigma=sigma)


def _rotations(theta: np.ndarray) -> np.ndarray:
    """(n, 3, 3) S(theta) from the generated rotation_matrix."""
    return np.asarray(gen.rotation_matrix(*theta.T)).reshape(-1, 3, 3)


def _polar(M: np.ndarray) -> np.ndarray:
    """The rotation nearest M (maximises tr(R^T M))."""
    U, _, Vt = np.linalg.svd(M)
    return U @ np.diag([1.0, 1.0, np.sign(np.linalg.det(U @ Vt))]) @ Vt


def _gauge_sensitivity(x: np.ndarray, Se: np.ndarray, th: np.ndarray, Rb: np.ndarray,
                       Rm: np.ndarray) -> np.ndarray:
    """(28, 3m) d x_fixed / d theta_measured of :func:`fix_gauge`, linearised at its
    solution (Rb, Rm): small rotations Rb exp([b]), Rm exp([m]) (b, m rotation vectors);
    the residuals S'_k - Rb S_k(theta_k) Rm^T, linear in (b, m, theta), give
    d(b, m) = -pinv(J_bm) J_theta d theta (Gauss-Newton), and the fixed parameters
    (R_b^T a_i, R_m^T p_i) follow (central differences, step 1e-7 rad)."""
    h = 1e-7
    m = th.shape[0]

    def resid(bm: np.ndarray, t: np.ndarray) -> np.ndarray:
        B = Rb @ Rotation.from_rotvec(bm[:3]).as_matrix()
        M = Rm @ Rotation.from_rotvec(bm[3:]).as_matrix()
        return (Se - np.einsum("ij,njk,lk->nil", B, _rotations(t), M)).ravel()

    def fixed(bm: np.ndarray) -> np.ndarray:
        B = Rb @ Rotation.from_rotvec(bm[:3]).as_matrix()
        M = Rm @ Rotation.from_rotvec(bm[3:]).as_matrix()
        return np.concatenate([(x[:12].reshape(4, 3) @ B).ravel(),
                               (x[12:24].reshape(4, 3) @ M).ravel(), x[24:]])

    zero = np.zeros(6)
    J_bm = np.empty((9 * m, 6))
    J_x = np.empty((N_PARAMETERS, 6))
    for j in range(6):
        e = np.zeros(6)
        e[j] = h
        J_bm[:, j] = (resid(e, th) - resid(-e, th)) / (2 * h)
        J_x[:, j] = (fixed(e) - fixed(-e)) / (2 * h)
    J_th = np.empty((9 * m, 3 * m))
    flat = th.ravel()
    for j in range(3 * m):
        e = np.zeros(3 * m)
        e[j] = h
        J_th[:, j] = (resid(zero, (flat + e).reshape(m, 3))
                      - resid(zero, (flat - e).reshape(m, 3))) / (2 * h)
    return -J_x @ np.linalg.lstsq(J_bm, J_th, rcond=None)[0]


def fix_gauge(calibration: Calibration, theta, rows=None, *,
              sigma_theta: float = 0.0) -> Calibration:
    """Fix the self-calibration gauge (the orientation of the base and moving frames) from
    measured poses: ``theta`` (m, 3) rad, measured (tracker, encoder) at the readings
    ``rows`` (m,) of the rho given to :func:`self_calibrate` (default: rows 0..m-1).

    Legs alone cannot tell the frames' orientation: a_i -> R_b a_i, p_i -> R_m p_i with
    S -> R_b S R_m^T leaves every leg length unchanged.  The measured poses S_k and the
    self-calibrated ones S'_k satisfy S'_k = R_b S_k R_m^T; the two rotations are the least
    squares solution of sum_k |S'_k - R_b S_k R_m^T|_F^2 (alternating polar decompositions
    from the identity).  The maths needs MIN_GAUGE_POSES = 3 poses: one fixes R_b given R_m,
    a second fixes R_m up to a rotation about the axis of S_1^T S_2, a third whose relative
    rotation has another axis removes that; fewer raise CalibrationError (and so do poses
    whose relative rotations are all about one axis).  Returns the calibration in the
    measured poses' frames: model, poses and covariance rotated, ``gauge`` saying so.

    sigma_theta (rad, >= 0): the std of each measured angle (i.i.d. N(0, sigma_theta^2),
    the tracker's or encoders' noise).  The rotations fitted to noisy poses are off by
    about sigma_theta / sqrt(m), which turns every base and platform point: the covariance
    adds G G^T sigma_theta^2, G = d parameters / d theta (linearised at the solution, see
    :func:`_gauge_sensitivity`).  0 (the default): the measured poses are taken as exact.
    Not included: the estimated poses' own errors (from the leg noise, correlated with the
    parameters), which also enter the fitted rotations.
    """
    sigma_theta = _non_negative(sigma_theta, "sigma_theta", "rad")
    if calibration.poses is None:
        raise InputError("fix_gauge needs a self_calibrate result (with estimated poses); "
                         "calibrate() with measured poses has no free gauge")
    th = as_float_array(theta, "theta", 3, "rad", finite=True).reshape(-1, 3)
    m = th.shape[0]
    idx = np.arange(m) if rows is None else np.asarray(rows)
    n = calibration.poses.shape[0]
    if idx.shape != (m,) or idx.dtype.kind not in "iu" or (idx < 0).any() or (idx >= n).any():
        raise InputError(f"rows must be {m} integer indices in 0..{n - 1} (one per row of "
                         f"theta) into the readings given to self_calibrate; got {rows!r}")
    est = calibration.poses[idx]
    ok = np.isfinite(est).all(axis=1)
    if not ok.all():
        raise InputError(f"rows {idx[~ok].tolist()} were dropped by self_calibrate "
                         "(calibration.dropped): they have no estimated pose")
    if m < MIN_GAUGE_POSES:
        raise CalibrationError(f"fix_gauge needs at least MIN_GAUGE_POSES = {MIN_GAUGE_POSES} "
                               f"measured poses (two frame rotations); got {m}")
    Sm, Se = _rotations(th), _rotations(est)
    # identifiability: the relative rotations S_1^T S_k must not all share one axis
    rel = Rotation.from_matrix(np.einsum("ji,njk->nik", Sm[0], Sm[1:])).as_rotvec()
    if np.linalg.matrix_rank(rel, tol=1e-3 * max(np.max(np.abs(rel)), 1e-300)) < 2:
        raise CalibrationError("fix_gauge: the measured poses' relative rotations are all "
                               "about one axis (or zero), which leaves the moving frame's "
                               "rotation about it free; measure poses turned about two axes")
    Rb, Rm = np.eye(3), np.eye(3)
    for _ in range(500):
        Rb_new = _polar(np.einsum("nij,jk,nlk->il", Se, Rm, Sm))  # sum S'_k R_m S_k^T
        Rm_new = _polar(np.einsum("nji,jk,nkl->il", Se, Rb_new, Sm))  # sum S'_k^T R_b S_k
        change = max(np.max(np.abs(Rb_new - Rb)), np.max(np.abs(Rm_new - Rm)))
        Rb, Rm = Rb_new, Rm_new
        if change <= 1e-15:
            break
    x = calibration.model.parameters
    a, p = x[:12].reshape(4, 3), x[12:24].reshape(4, 3)
    xn = np.concatenate([(a @ Rb).ravel(), (p @ Rm).ravel(), x[24:]])  # R_b^T a_i, R_m^T p_i
    T = np.eye(N_PARAMETERS)
    for k in range(4):
        T[3 * k:3 * k + 3, 3 * k:3 * k + 3] = Rb.T
        T[12 + 3 * k:15 + 3 * k, 12 + 3 * k:15 + 3 * k] = Rm.T
    cov = T @ calibration.covariance @ T.T
    if sigma_theta > 0.0:
        G = _gauge_sensitivity(x, Se, th, Rb, Rm)
        cov = cov + sigma_theta**2 * (G @ G.T)
    poses = np.full_like(calibration.poses, np.nan)
    have = np.isfinite(calibration.poses).all(axis=1)
    S_all = np.einsum("ji,njk,kl->nil", Rb, _rotations(calibration.poses[have]), Rm)
    poses[have] = Rotation.from_matrix(S_all).as_euler("xyz")  # S = Rz Ry Rx
    weak = calibration.weak_directions @ T.T
    gauge = (f"frames fixed from {m} measured poses (fix_gauge): base frame rotated by "
             f"{np.degrees(Rotation.from_matrix(Rb).magnitude()):.4g} deg, moving frame by "
             f"{np.degrees(Rotation.from_matrix(Rm).magnitude()):.4g} deg from the "
             "self-calibration gauge")
    from dataclasses import replace

    return replace(calibration, model=LegModel.from_parameters(xn), covariance=cov,
                   weak_directions=weak, poses=poses, gauge=gauge)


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
