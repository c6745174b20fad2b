"""Leg forces for a motion: inverse dynamics, then the statics' force distribution with
the preload and the actuator limits, and the slowest time scaling that a planned motion
needs to stay inside the limits.

The torque T (base frame, about the centre) is produced by any f with J_omega^T f = T:
f = J^+T T + p n (n the unit preload direction, J^T n = 0), as :func:`statics.leg_forces`.
Works for every model (a ``Shoulder`` of eq 8 coefficients or of a general LegModel)
through its ``angular_jacobian`` and ``leg_forces``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .._arrays import as_float_array, as_positive_scalar
from ..errors import InputError
from ..statics import forces as statics
from ..statics.forces import ForceStatus, LegForces
from .equations import GRAVITY, _state, as_gravity, inverse_dynamics
from .load import RigidLoad, as_load

#: Largest time-scale speed-up searched (the factor k is reported as >= 1/sqrt of this).
_S_MAX = 2.0 ** 40


def angular_jacobian(shoulder, theta) -> np.ndarray:
    """J_omega = d rho / d omega (..., 4, 3) m/rad of the shoulder's model."""
    return shoulder.angular_jacobian(theta)


def _distribute(f0, n, preload, limits) -> LegForces:
    """statics.leg_forces' preload and limit rules on given min-norm forces and n."""
    shape = f0.shape[:-1]
    status = np.where(np.all(np.isfinite(f0), axis=-1), ForceStatus.OK,
                      ForceStatus.SINGULAR).astype(np.int64)
    pre = None if preload is None else statics._preload(preload)
    if limits is None:
        p = np.broadcast_to(0.0 if pre is None else pre, shape).astype(float)
        low, high = np.full(shape, -np.inf), np.full(shape, np.inf)
        marg = np.full(shape, np.inf)
    else:
        lo_f, hi_f = statics.check_limits(limits)
        low, high = statics.preload_interval(f0, n, lo_f, hi_f)
        if pre is None:
            p, marg = statics.best_preload(f0, n, lo_f, hi_f)
            fits = low <= high
        else:
            p = np.broadcast_to(pre, shape).astype(float)
            marg = statics.margin(f0 + p[..., None] * n, lo_f, hi_f)
            fits = (low <= p) & (p <= high)
        status = np.where((status == ForceStatus.OK) & ~fits, ForceStatus.INFEASIBLE, status)
    f = f0 + p[..., None] * n
    f = np.where((status == ForceStatus.OK)[..., None], f, np.nan)
    return LegForces(forces=f, min_norm=f0, direction=n, preload=p, low=low, high=high,
                     margin=marg, status=status)


def leg_forces(shoulder, theta, torque, *, preload=None, limits=None) -> LegForces:
    """Leg forces (N) producing the base-frame ``torque`` (..., 3) N m: the shoulder's
    ``leg_forces`` (:class:`statics.LegForces`), every model."""
    return shoulder.leg_forces(theta, torque, preload=preload, limits=limits)


@dataclass(frozen=True)
class TrajectoryForces:
    """Result of :func:`trajectory_forces` (leading shape (n,) along the motion).

    torque (n, 3): base-frame torque about the centre (N m) from the inverse dynamics.
    forces: the :class:`statics.LegForces` (forces, preload, margin, status per sample).
    exceeded (n,): True where the planned motion needs forces outside the limits (or no
        preload fits): status INFEASIBLE; all False without limits.
    time_scale: the smallest factor k >= 0 such that the same path run k times slower
        (theta_dot / k, theta_ddot / k^2: the inertial torque scales by 1/k^2, gravity's
        does not) stays inside the limits at every sample with the same preload rule;
        k < 1 means it could run faster; inf if even holding still is infeasible
        somewhere; 0 without limits.
    times (n,) or None: the sample times given (s).
    """

    torque: np.ndarray
    forces: LegForces
    exceeded: np.ndarray
    time_scale: float
    times: np.ndarray | None

    @property
    def feasible(self) -> bool:
        return not bool(np.any(self.exceeded))

    def exceeded_times(self) -> np.ndarray:
        """The sample times (s) where the limits are exceeded (indices if no times)."""
        idx = np.flatnonzero(self.exceeded)
        return idx if self.times is None else self.times[idx]


def trajectory_forces(shoulder, theta, theta_dot, theta_ddot, load: RigidLoad,
                      gravity=GRAVITY, *, preload=None, limits=None, times=None,
                      c_kernel=None) -> TrajectoryForces:
    """Leg forces along a planned motion (n samples of theta, theta_dot, theta_ddot) for
    ``load``: inverse dynamics, then ``leg_forces`` with ``preload`` (N, scalar) and
    ``limits=(f_min, f_max)`` (N); reports where the limits are exceeded and the minimum
    feasible time scaling (see :class:`TrajectoryForces`).  ``c_kernel(theta, theta_dot,
    theta_ddot, load parameters, gravity, preload) -> (torque, forces, min_norm,
    direction)``: the torque and min-norm forces from it instead (the generated C kernel,
    which ``Shoulder.trajectory_forces(backend="c")`` passes for the symmetric model)."""
    th, td, tdd = _state(theta, theta_dot, theta_ddot)
    if th.ndim != 2:
        raise InputError(f"theta must be a trajectory of shape (n, 3); got {th.shape}")
    t = None
    if times is not None:
        t = as_float_array(np.asarray(times, dtype=float)[..., None], "times", 1, "s",
                           finite=True)[..., 0]
        if t.shape != th.shape[:1]:
            raise InputError(f"times must have shape ({th.shape[0]},); got {t.shape}")
    load = as_load(load)
    g = as_gravity(gravity)
    zeros = np.zeros_like(th)
    if c_kernel is not None:
        T, _, f0, n = c_kernel(th, td, tdd, load.parameters, g, 0.0)
        Tg, _, f0g, _ = c_kernel(th, zeros, zeros, load.parameters, g, 0.0)
    else:
        T = inverse_dynamics(th, td, tdd, load, g)
        Tg = inverse_dynamics(th, zeros, zeros, load, g)
        lf = leg_forces(shoulder, th, np.stack([T, Tg]))
        f0, f0g, n = lf.min_norm[0], lf.min_norm[1], lf.direction[0]
    forces = _distribute(f0, n, preload, limits)
    if limits is None:
        return TrajectoryForces(T, forces, np.zeros(len(th), bool), 0.0, t)
    exceeded = forces.status == ForceStatus.INFEASIBLE
    a = f0 - f0g  # the inertial part, scaling with s = 1/k^2

    def ok(s):
        return bool(np.all(_distribute(f0g + s * a, n, preload, limits).status
                           == ForceStatus.OK))

    if not ok(0.0):
        scale = np.inf
    elif ok(_S_MAX):
        scale = 1.0 / np.sqrt(_S_MAX)
    else:
        lo, hi = 0.0, 1.0
        while ok(hi):
            lo, hi = hi, hi * 2
        for _ in range(60):
            mid = 0.5 * (lo + hi)
            lo, hi = (mid, hi) if ok(mid) else (lo, mid)
        scale = 1.0 / np.sqrt(lo) if lo > 0 else np.inf
    return TrajectoryForces(T, forces, exceeded, float(scale), t)


def scale_motion(theta_dot, theta_ddot, k: float):
    """(theta_dot / k, theta_ddot / k^2): the same path run k times slower."""
    k = as_positive_scalar(k, "k", "1")
    return np.asarray(theta_dot) / k, np.asarray(theta_ddot) / k**2
