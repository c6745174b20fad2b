"""Load identification from the leg force sensors, and the exciting trajectory for it.

Model.  Leg forces f (n, 4) N measured with i.i.d. N(0, sigma^2) noise.  The torque they
apply about the centre is T = J_omega^T f (base frame; the preload p n drops out since
J_omega^T n = 0, so the estimate does not depend on it), and T = Y(theta, theta_dot,
theta_ddot, g) p with the nine parameters p (generated ``dynamics_regressor``).  The
torque noise of sample k is N(0, sigma^2 J_k^T J_k): weighted least squares with weights
(sigma^2 J_k^T J_k)^-1 is the best linear unbiased (and, for Gaussian noise, maximum
likelihood) estimate; its covariance is (sum_k Y_k^T W_k Y_k)^-1.

Only m c, not m, is identifiable (generated/EQUATIONS.md); the motion must excite all
nine parameters: :func:`exciting_trajectory` designs a periodic Fourier-series motion in
the workspace minimising the condition number of the stacked regressor.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .._arrays import as_float_array, as_positive_scalar
from ..errors import InputError
from .equations import GRAVITY, _state, as_gravity, regressor
from .forces import angular_jacobian
from .load import PARAMETER_NAMES, PARAMETER_UNITS, RigidLoad


@dataclass(frozen=True)
class IdentifiedLoad:
    """Result of :func:`identify_load`.

    load: the estimate as a :class:`RigidLoad` (``physical`` False if noise put it outside
        the physical set).
    parameters (9,): I_xx, I_xy, I_xz, I_yy, I_yz, I_zz (kg m^2), m c_x, m c_y, m c_z (kg m).
    covariance (9, 9): their covariance, same order (units squared).
    std (9,): sqrt(diag(covariance)).
    chi2: the weighted residual sum of squares; ~ chi-square with ``dof`` = 3 n - 9
        degrees of freedom when sigma_force is right (chi2 / dof ~ 1).
    condition: condition number of the stacked regressor (3 n x 9, SI units).
    condition_weighted: that of the whitened regressor the estimate solves.
    n: the number of samples used.
    """

    load: RigidLoad
    parameters: np.ndarray
    covariance: np.ndarray
    std: np.ndarray
    chi2: float
    dof: int
    condition: float
    condition_weighted: float
    n: int

    def table(self, truth: RigidLoad | None = None) -> str:
        """A markdown table: parameter, estimate, std (and truth, error / std)."""
        head = "| parameter | unit | estimate | std |"
        rule = "|---|---|---:|---:|"
        if truth is not None:
            head += " truth | (estimate - truth) / std |"
            rule += "---:|---:|"
        lines = [head, rule]
        for k, name in enumerate(PARAMETER_NAMES):
            row = (f"| {name} | {PARAMETER_UNITS[k]} | {self.parameters[k]:.6g} | "
                   f"{self.std[k]:.3g} |")
            if truth is not None:
                t = truth.parameters[k]
                row += f" {t:.6g} | {(self.parameters[k] - t) / self.std[k]:+.2f} |"
            lines.append(row)
        return "\n".join(lines)


def whitened_system(shoulder, theta, theta_dot, theta_ddot, sigma_force, gravity=GRAVITY):
    """(A (n, 3, 9), L (n, 3, 3), Y (n, 3, 9)): Y the regressor and L the Cholesky factor
    of sigma^2 J^T J (the torque noise covariance), A = L^-1 Y: for measured forces f,
    b = L^-1 J^T f and A p ~ b with unit-variance independent residuals."""
    th, td, tdd = _state(theta, theta_dot, theta_ddot)
    s = as_positive_scalar(sigma_force, "sigma_force", "N")
    Y = regressor(th, td, tdd, gravity)
    J = angular_jacobian(shoulder, th)
    L = np.linalg.cholesky(s * s * (np.swapaxes(J, -1, -2) @ J))
    return np.linalg.solve(L, Y), L, Y, J


class LoadEstimator:
    """The weighted least-squares estimator of the nine parameters for one motion: the
    regressor, the leg Jacobians and the whitening computed once, then :meth:`identify`
    for any number of measured force sets on that motion (Monte Carlo studies, repeated
    runs).  Arguments as :func:`identify_load`."""

    def __init__(self, shoulder, theta, theta_dot, theta_ddot, sigma_force, gravity=GRAVITY):
        th, td, tdd = _state(theta, theta_dot, theta_ddot)
        if th.ndim != 2:
            raise InputError(f"theta must be a trajectory of shape (n, 3); got {th.shape}")
        if th.shape[0] < 3:
            raise InputError(f"need at least 3 samples to identify 9 parameters; got "
                             f"{th.shape[0]}")
        g = as_gravity(gravity)
        A, L, Y, J = whitened_system(shoulder, th, td, tdd, sigma_force, g)
        A2 = A.reshape(-1, 9)
        U, sv, Vt = np.linalg.svd(A2, full_matrices=False)
        if sv[-1] <= sv[0] * 1e-12:
            raise InputError("the motion does not excite all nine parameters (the regressor "
                             "is rank-deficient); use exciting_trajectory()")
        self.n = th.shape[0]
        self._L, self._JT = L, np.swapaxes(J, -1, -2)
        self._A, self._U, self._sv, self._Vt = A2, U, sv, Vt
        self.covariance = (Vt.T / sv**2) @ Vt
        self.std = np.sqrt(np.diag(self.covariance))
        self.condition = float(np.linalg.cond(Y.reshape(-1, 9)))
        self.condition_weighted = float(sv[0] / sv[-1])

    def identify(self, leg_forces) -> IdentifiedLoad:
        """The estimate from measured leg forces (n, 4) N."""
        f = as_float_array(leg_forces, "leg_forces", 4, "N", finite=True)
        if f.shape != (self.n, 4):
            raise InputError(f"leg_forces must have shape ({self.n}, 4) (N); got {f.shape}")
        b = np.linalg.solve(self._L, (self._JT @ f[..., None])).reshape(-1)
        p = self._Vt.T @ ((self._U.T @ b) / self._sv)
        r = self._A @ p - b
        try:
            load = RigidLoad.from_parameters(p)
        except InputError:
            load = RigidLoad.from_parameters(p, physical=False)
        return IdentifiedLoad(load=load, parameters=p, covariance=self.covariance.copy(),
                              std=self.std.copy(), chi2=float(r @ r), dof=r.size - 9,
                              condition=self.condition,
                              condition_weighted=self.condition_weighted, n=self.n)


def identify_load(shoulder, theta, theta_dot, theta_ddot, leg_forces, sigma_force,
                  gravity=GRAVITY) -> IdentifiedLoad:
    """The nine inertial parameters of the moving body from measured leg forces.

    theta, theta_dot, theta_ddot (n, 3): the motion (rad, rad/s, rad/s^2); leg_forces
    (n, 4) N as the force sensors read them (any preload); sigma_force (N): their noise
    standard deviation.  See :class:`IdentifiedLoad` and :class:`LoadEstimator`."""
    th = as_float_array(theta, "theta", 3, "rad", finite=True)
    f = as_float_array(leg_forces, "leg_forces", 4, "N", finite=True)
    if th.ndim == 2 and f.shape != (th.shape[0], 4):
        raise InputError(f"leg_forces must have shape ({th.shape[0]}, 4) (N); got {f.shape}")
    return LoadEstimator(shoulder, th, theta_dot, theta_ddot, sigma_force, gravity).identify(f)


# ----------------------------------------------------------------------- exciting motion


@dataclass(frozen=True)
class ExcitingTrajectory:
    """A periodic motion designed for identification (see :func:`exciting_trajectory`).

    times (n,) s; theta, theta_dot, theta_ddot (n, 3) rad, rad/s, rad/s^2;
    offset (3,) rad and coefficients (3, harmonics, 2) rad/s of the Fourier series
    theta_i(t) = offset_i + sum_l (a_il sin(l w t) - b_il cos(l w t)) / (l w),
    w = 2 pi / period; condition: cond of the stacked regressor (3 n x 9) over ``times``;
    condition_start: that of the unoptimised start, for comparison.
    """

    times: np.ndarray
    theta: np.ndarray
    theta_dot: np.ndarray
    theta_ddot: np.ndarray
    offset: np.ndarray
    coefficients: np.ndarray
    period: float
    condition: float
    condition_start: float


def fourier_motion(times, offset, coefficients, period):
    """(theta, theta_dot, theta_ddot) (n, 3) of the Fourier series (ExcitingTrajectory)."""
    t = np.asarray(times, dtype=float)[:, None, None]
    w = 2 * np.pi / period
    lw = w * np.arange(1, coefficients.shape[1] + 1)[None, None, :]
    a, b = coefficients[None, :, :, 0], coefficients[None, :, :, 1]
    s, c = np.sin(lw * t), np.cos(lw * t)
    th = offset + np.sum((a * s - b * c) / lw, axis=-1)
    td = np.sum(a * c + b * s, axis=-1)
    tdd = np.sum((-a * s + b * c) * lw, axis=-1)
    return th, td, tdd


def exciting_trajectory(duration: float = 4.0, rate: float = 1000.0, *, harmonics: int = 3,
                        amplitude: float = 0.8 * np.pi / 6, max_rate: float = 2.0,
                        gravity=GRAVITY, seed: int = 0, starts: int = 4,
                        design_samples: int = 120, maxiter: int = 3000) -> ExcitingTrajectory:
    """A periodic Fourier-series motion (period ``duration`` s, sampled at ``rate`` Hz)
    that keeps |theta_i| <= ``amplitude`` (rad) and |theta_dot_i| <= ``max_rate`` (rad/s)
    and minimises the condition number of the stacked regressor (SI units), by
    Nelder-Mead from ``starts`` seeded random starts on ``design_samples`` samples (the
    bounds as penalties, checked on the design samples and enforced on the result by
    scaling the motion about its offset).  The condition reported is over the returned
    samples.  Deterministic for a given ``seed``."""
    from scipy.optimize import minimize

    T = as_positive_scalar(duration, "duration", "s")
    fs = as_positive_scalar(rate, "rate", "Hz")
    amp = as_positive_scalar(amplitude, "amplitude", "rad")
    vmax = as_positive_scalar(max_rate, "max_rate", "rad/s")
    g = as_gravity(gravity)
    if not isinstance(harmonics, int) or harmonics < 1:
        raise InputError(f"harmonics must be a positive integer; got {harmonics!r}")
    L = harmonics
    td_design = np.linspace(0.0, T, design_samples, endpoint=False)

    def unpack(x):
        return x[:3], x[3:].reshape(3, L, 2)

    def fit(offset, coeffs, times):
        """The motion scaled about its offset into the bounds."""
        th, td, tdd = fourier_motion(times, offset, coeffs, T)
        room = amp - np.abs(offset)
        dev = np.max(np.abs(th - offset), axis=0)
        k = np.min(np.concatenate([np.where(dev > 0, np.maximum(room, 0) / dev, np.inf),
                                   vmax / np.maximum(np.max(np.abs(td), axis=0), 1e-300)]))
        k = min(k, 1.0)
        return offset, coeffs * k

    def cond(offset, coeffs, times):
        th, td, tdd = fourier_motion(times, offset, coeffs, T)
        return float(np.linalg.cond(regressor(th, td, tdd, g).reshape(-1, 9)))

    def cost(x):
        offset, coeffs = unpack(x)
        if np.any(np.abs(offset) >= amp):
            return 1e6 + float(np.sum(np.abs(offset)))
        offset, coeffs = fit(offset, coeffs, td_design)
        c = cond(offset, coeffs, td_design)
        return float(np.log(c)) if np.isfinite(c) else 1e6

    rng = np.random.default_rng(seed)
    best = None
    first = None
    for _ in range(starts):
        x0 = np.concatenate([rng.uniform(-0.3, 0.3, 3) * amp, rng.normal(0, vmax / L, 3 * L * 2)])
        if first is None:
            first = x0
        res = minimize(cost, x0, method="Nelder-Mead",
                       options={"maxiter": maxiter, "xatol": 1e-6, "fatol": 1e-9})
        if best is None or res.fun < best.fun:
            best = res
    times = np.arange(int(round(T * fs))) / fs
    offset, coeffs = fit(*unpack(best.x), times)
    off0, c0 = fit(*unpack(first), times)
    th, td, tdd = fourier_motion(times, offset, coeffs, T)
    return ExcitingTrajectory(times=times, theta=th, theta_dot=td, theta_ddot=tdd,
                              offset=offset, coefficients=coeffs, period=T,
                              condition=cond(offset, coeffs, times),
                              condition_start=cond(off0, c0, times))
