"""Leg forces for a motion: inverse dynamics, then the statics' force distribution with
the preload and the actuator limits, and the slowest time scaling that a planned motion
needs to stay inside the limits.

The torque T (base frame, about the centre) is produced by any f with J_omega^T f = T:
f = J^+T T + p n (n the unit preload direction, J^T n = 0), as :func:`statics.leg_forces`.
Works for any shoulder model: the symmetric :class:`Shoulder` (its ``leg_forces``, or
the generated C kernel with ``backend="c"``) and a general leg model (``jacobian`` only:
J_omega = (d rho / d theta) E^-1, n the unit left-null vector of J_omega, oriented so
that its legs sum > 0, i.e. a positive preload pushes).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .. import statics
from .._arrays import as_float_array, as_positive_scalar
from ..errors import InputError
from ..generated import kinematics as gen
from ..statics import ForceStatus, LegForces
from .equations import GRAVITY, _cols, _state, as_gravity, inverse_dynamics
from .load import RigidLoad, as_load

#: Largest time-scale speed-up searched (the factor k is reported as >= 1/sqrt of this).
_S_MAX = 2.0 ** 40


def angular_jacobian(shoulder, theta) -> np.ndarray:
    """J_omega = d rho / d omega (..., 4, 3) m/rad of any model: its own
    ``angular_jacobian`` if it has one, else ``jacobian(theta) @ E(theta)^-1``."""
    f = getattr(shoulder, "angular_jacobian", None)
    if f is not None:
        return f(theta)
    th = as_float_array(theta, "theta", 3, "rad", finite=True)
    E = gen.euler_rate_map(*_cols(th))
    return shoulder.jacobian(th) @ np.linalg.inv(E)


def _null(J) -> np.ndarray:
    """Unit left-null vector of J (..., 4, 3), oriented with a positive leg sum."""
    U, _, _ = np.linalg.svd(J, full_matrices=True)
    n = U[..., :, 3]
    return n * np.where(n.sum(axis=-1) < 0, -1.0, 1.0)[..., None]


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
    """Leg forces (N) producing the base-frame ``torque`` (..., 3) N m, any model (see the
    module doc); the same :class:`statics.LegForces` as ``Shoulder.leg_forces``."""
    f = getattr(shoulder, "leg_forces", None)
    if f is not None:
        return f(theta, torque, preload=preload, limits=limits)
    th = as_float_array(theta, "theta", 3, "rad", finite=True)
    tau = as_float_array(torque, "torque", 3, "N m", finite=True)
    shape = np.broadcast_shapes(th.shape[:-1], tau.shape[:-1])
    th, tau = np.broadcast_to(th, shape + (3,)), np.broadcast_to(tau, shape + (3,))
    J = angular_jacobian(shoulder, th)
    pinvT, rcond = statics._pinv_transpose(J)
    f0 = (pinvT @ tau[..., None])[..., 0]
    f0 = np.where((rcond >= statics.SINGULAR_RCOND)[..., None], f0, np.nan)
    return _distribute(f0, _null(J), preload, limits)


def c_inverse_dynamics_forces(shoulder, theta, theta_dot, theta_ddot, load, gravity,
                              preload=0.0):
    """(torque (..., 3), forces (..., 4), min_norm (..., 4), direction (..., 4)) from the
    generated C kernel ``inverse_dynamics_forces`` (src/c/dynamics.c), symmetric model;
    forces = min_norm + preload * direction with a scalar ``preload`` (N)."""
    from .. import cbackend

    c = getattr(shoulder, "coefficient_tuple", None)
    if c is None:
        raise InputError("backend='c' for the dynamics needs the symmetric model (a Shoulder "
                         "with eq 8 coefficients); use backend='numpy' for a general model")
    th, td, tdd = _state(theta, theta_dot, theta_ddot)
    g = as_gravity(gravity)
    p = float(statics._preload(preload)) if np.ndim(preload) == 0 else None
    if p is None:
        raise InputError("backend='c': preload must be a scalar (N)")
    return cbackend.inverse_dynamics_forces(c, th, td, tdd, as_load(load).parameters, g, p)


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
                      backend: str = "numpy") -> TrajectoryForces:
    """Leg forces along a planned motion (n samples of theta, theta_dot, theta_ddot) for
    ``load``: inverse dynamics, then ``leg_forces`` with ``preload`` (N, scalar) and
    ``limits=(f_min, f_max)`` (N); reports where the limits are exceeded and the minimum
    feasible time scaling (see :class:`TrajectoryForces`).  backend "c": torque and
    min-norm forces from the generated C kernel (symmetric model)."""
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
    if backend == "c":
        T, _, f0, n = c_inverse_dynamics_forces(shoulder, th, td, tdd, load, g)
        Tg, _, f0g, _ = c_inverse_dynamics_forces(shoulder, th, zeros, zeros, load, g)
    elif backend == "numpy":
        T = inverse_dynamics(th, td, tdd, load, g)
        Tg = inverse_dynamics(th, zeros, zeros, load, g)
        lf = leg_forces(shoulder, th, np.stack([T, Tg]))
        f0, f0g, n = lf.min_norm[0], lf.min_norm[1], lf.direction[0]
    else:
        raise InputError(f"backend must be 'numpy' or 'c'; got {backend!r}")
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
