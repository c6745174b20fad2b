"""Simulation: the forward dynamics integrated by scipy's ``solve_ivp`` under a torque law
or leg forces, and computed-torque tracking of a planned motion.

The state is (theta, theta_dot) (rad, rad/s); the torque is the legs' torque about the
centre, base frame (N m), or leg forces f (N, + = push) turned into it by T = J_omega^T f.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from scipy.integrate import solve_ivp

from .._arrays import as_float_array, as_positive_scalar
from ..errors import InputError
from .equations import GRAVITY, as_gravity, energy, forward_dynamics, inverse_dynamics
from .forces import angular_jacobian, leg_forces
from .load import RigidLoad, as_load


@dataclass(frozen=True)
class Simulation:
    """Result of :func:`simulate`: times (n,) s, theta (n, 3) rad, theta_dot (n, 3) rad/s,
    kinetic and potential energy (n,) J, and the solver's message."""

    times: np.ndarray
    theta: np.ndarray
    theta_dot: np.ndarray
    kinetic: np.ndarray
    potential: np.ndarray
    message: str

    @property
    def total_energy(self) -> np.ndarray:
        return self.kinetic + self.potential


def _vec3(x, name, unit):
    a = as_float_array(x, name, 3, unit, finite=True)
    if a.shape != (3,):
        raise InputError(f"{name} must have shape (3,) ({unit}); got {a.shape}")
    return a


def simulate(theta0, theta_dot0, load: RigidLoad, duration: float, *,
             torque: Callable | None = None, gravity=GRAVITY, t_eval=None,
             rtol: float = 1e-10, atol: float = 1e-12, method: str = "DOP853") -> Simulation:
    """Integrate M theta_ddot + c + G = E^T T from (theta0, theta_dot0) over ``duration`` s.

    torque: ``torque(t, theta, theta_dot) -> (3,)`` base-frame N m (None: free motion).
    t_eval: output times (s; default 201 points).  rtol, atol: solve_ivp tolerances."""
    load = as_load(load)
    g = as_gravity(gravity)
    th0, td0 = _vec3(theta0, "theta0", "rad"), _vec3(theta_dot0, "theta_dot0", "rad/s")
    T = as_positive_scalar(duration, "duration", "s")
    zero = np.zeros(3)

    def rhs(t, y):
        th, td = y[:3], y[3:]
        tau = zero if torque is None else np.asarray(torque(t, th, td), dtype=float)
        return np.concatenate([td, forward_dynamics(th, td, tau, load, g)])

    te = np.linspace(0.0, T, 201) if t_eval is None else np.asarray(t_eval, dtype=float)
    sol = solve_ivp(rhs, (0.0, T), np.concatenate([th0, td0]), method=method, t_eval=te,
                    rtol=rtol, atol=atol)
    if not sol.success:
        raise InputError(f"the integration failed: {sol.message}")
    th, td = sol.y[:3].T, sol.y[3:].T
    k, v = energy(th, td, load, g)
    return Simulation(times=sol.t, theta=th, theta_dot=td, kinetic=k, potential=v,
                      message=sol.message)


def leg_force_law(shoulder, forces: Callable) -> Callable:
    """A torque law from a leg-force law ``forces(t, theta, theta_dot) -> (4,)`` N:
    T = J_omega^T f (for :func:`simulate`)."""
    def law(t, th, td):
        J = angular_jacobian(shoulder, th)
        return J.T @ np.asarray(forces(t, th, td), dtype=float)
    return law


@dataclass(frozen=True)
class Tracking:
    """Result of :func:`computed_torque`.

    times (n,) s; theta, theta_dot (n, 3) the simulated motion; desired (n, 3) rad; error
    (n, 3) rad = theta - desired; forces (n, 4) N the commanded leg forces (NaN where no
    preload fits the limits), preload (n,) N, status (n,) ForceStatus codes, limits."""

    times: np.ndarray
    theta: np.ndarray
    theta_dot: np.ndarray
    desired: np.ndarray
    error: np.ndarray
    forces: np.ndarray
    preload: np.ndarray
    status: np.ndarray
    limits: tuple | None


def computed_torque(shoulder, desired: Callable, load: RigidLoad, duration: float, *,
                    model_load: RigidLoad | None = None, kp: float = 400.0, kd: float = 40.0,
                    gravity=GRAVITY, preload=None, limits=None, theta0=None,
                    t_eval=None, rtol: float = 1e-8, atol: float = 1e-10) -> Tracking:
    """Computed-torque tracking of ``desired(t) -> (theta, theta_dot, theta_ddot)`` (each
    (3,)): the controller commands leg forces for
    T = inverse_dynamics(theta, theta_dot, theta_ddot_d + kd e_dot + kp e, model_load)
    (e = desired - actual; kp 1/s^2, kd 1/s), distributed by ``leg_forces`` with
    ``preload`` / ``limits``; the plant is ``load`` (the model may differ: ``model_load``,
    default the same).  Forces outside the limits are clipped to them (the plant gets
    J^T clip(f)); ``status`` records where no preload fitted."""
    load = as_load(load)
    model = load if model_load is None else as_load(model_load)
    g = as_gravity(gravity)
    kp = as_positive_scalar(kp, "kp", "1/s^2")
    kd = as_positive_scalar(kd, "kd", "1/s")
    lo = hi = None
    if limits is not None:
        from ..statics.forces import check_limits

        lo, hi = check_limits(limits)

    def command(t, th, td):
        thd, tdd_d, tddd = (np.asarray(x, dtype=float) for x in desired(t))
        a = tddd + kd * (tdd_d - td) + kp * (thd - th)
        T = inverse_dynamics(th, td, a, model, g)
        # forces at the pose; without a fitting preload take the best-margin one unclipped
        lf = leg_forces(shoulder, th, T, preload=preload, limits=limits)
        f = lf.min_norm + lf.preload * lf.direction
        if lo is not None:
            f = np.clip(f, lo, hi)
        return f, lf

    def law(t, th, td):
        f, _ = command(t, th, td)
        return angular_jacobian(shoulder, th).T @ f

    th0 = desired(0.0)[0] if theta0 is None else _vec3(theta0, "theta0", "rad")
    sim = simulate(th0, desired(0.0)[1], load, duration, torque=law, gravity=g,
                   t_eval=t_eval, rtol=rtol, atol=atol)
    des = np.array([desired(t)[0] for t in sim.times])
    out = [command(t, th, td) for t, th, td in zip(sim.times, sim.theta, sim.theta_dot,
                                                    strict=True)]
    forces = np.array([o[0] for o in out])
    return Tracking(times=sim.times, theta=sim.theta, theta_dot=sim.theta_dot, desired=des,
                    error=sim.theta - des, forces=forces,
                    preload=np.array([float(o[1].preload) for o in out]),
                    status=np.array([int(o[1].status) for o in out]),
                    limits=None if lo is None else (lo, hi))
