"""Inverse and forward dynamics of the platform with a rigid load about the fixed rotation
centre, the regressor and the energies (formulas: generated from derivation/dynamics.py).

Conventions (generated/EQUATIONS.md, 'Equations of motion').  theta (..., 3) rad (ZYX,
S = Rz Ry Rx), theta_dot rad/s, theta_ddot rad/s^2.  The torque T (..., 3) N m is the
torque about the rotation centre, in the BASE frame, that the legs must apply to the
moving body: by virtual work T = J_omega^T f for leg forces f (N, + = push), J_omega =
``Shoulder.angular_jacobian`` (statics).  Gravity g (3,) m/s^2 is in the base frame,
default (0, 0, -9.81).  The equations: M(theta) theta_ddot + c(theta, theta_dot) + G(theta)
= E(theta)^T T, with E the Euler-rate map (omega = E theta_dot, base frame).
"""

from __future__ import annotations

import numpy as np

from .._arrays import as_float_array
from ..errors import InputError
from ..generated import kinematics as gen
from .load import RigidLoad, as_load

#: Default gravity (m/s^2), base frame: z up.
GRAVITY = (0.0, 0.0, -9.81)


def as_gravity(gravity) -> np.ndarray:
    g = as_float_array(gravity, "gravity", 3, "m/s^2", finite=True)
    if g.shape != (3,):
        raise InputError(f"gravity must have shape (3,) (m/s^2, base frame); got {g.shape}")
    return g


def _state(theta, theta_dot, third=None, third_name="theta_ddot", third_unit="rad/s^2"):
    """Validated, broadcast (theta, theta_dot[, third]) as (..., 3) float64 arrays."""
    arrs = [as_float_array(theta, "theta", 3, "rad", finite=True),
            as_float_array(theta_dot, "theta_dot", 3, "rad/s", finite=True)]
    names = ["theta", "theta_dot"]
    if third is not None:
        arrs.append(as_float_array(third, third_name, 3, third_unit, finite=True))
        names.append(third_name)
    try:
        shape = np.broadcast_shapes(*(a.shape for a in arrs))
    except ValueError:
        desc = ", ".join(f"{n} {a.shape}" for n, a in zip(names, arrs, strict=True))
        raise InputError(f"shapes do not broadcast: {desc}") from None
    return tuple(np.broadcast_to(a, shape) for a in arrs)


def _cols(x):
    return tuple(np.moveaxis(x, -1, 0))


def validated(theta, theta_dot, theta_ddot, load: RigidLoad, gravity=GRAVITY):
    """(theta, theta_dot, theta_ddot (..., 3) broadcast float64, load, gravity (3,)) checked
    (InputError naming the problem): the inputs of the dynamics kernels, for callers that
    run them on another backend."""
    load = as_load(load)
    th, td, tdd = _state(theta, theta_dot, theta_ddot)
    return th, td, tdd, load, as_gravity(gravity)


def inverse_dynamics(theta, theta_dot, theta_ddot, load: RigidLoad,
                     gravity=GRAVITY) -> np.ndarray:
    """Base-frame torque about the rotation centre (..., 3) N m that the legs must apply
    for the motion (theta, theta_dot, theta_ddot) of ``load`` (generated inverse_dynamics:
    T = E^-T (M theta_ddot + c + G)).  ``Shoulder.inverse_dynamics(backend="c")`` runs the
    same generated kernel in C (src/c/dynamics.c)."""
    th, td, tdd, load, g = validated(theta, theta_dot, theta_ddot, load, gravity)
    return gen.inverse_dynamics(*_cols(th), *_cols(td), *_cols(tdd), *load.parameters, *g)


def regressor(theta, theta_dot, theta_ddot, gravity=GRAVITY) -> np.ndarray:
    """Y (..., 3, 9): T = Y p with p = RigidLoad.parameters (columns I_xx, I_xy, I_xz, I_yy,
    I_yz, I_zz in N m per kg m^2, h_x, h_y, h_z in N m per kg m)."""
    th, td, tdd = _state(theta, theta_dot, theta_ddot)
    g = as_gravity(gravity)
    return gen.dynamics_regressor(*_cols(th), *_cols(td), *_cols(tdd), *g)


def terms(theta, theta_dot, load: RigidLoad, gravity=GRAVITY):
    """Lagrange's terms (generated dynamics_terms): mass_matrix (..., 3, 3) kg m^2,
    coriolis (..., 3) and gravity_force (..., 3) N m (generalised, theta coordinates),
    kinetic (...) and potential (...) energy J."""
    load = as_load(load)
    th, td = _state(theta, theta_dot)
    g = as_gravity(gravity)
    return gen.dynamics_terms(*_cols(th), *_cols(td), *load.parameters, *g)


def forward_dynamics(theta, theta_dot, torque, load: RigidLoad, gravity=GRAVITY) -> np.ndarray:
    """theta_ddot (..., 3) rad/s^2 under the base-frame torque ``torque`` (..., 3) N m
    applied by the legs about the centre: solves M theta_ddot = E^T T - c - G."""
    th, td, tau = _state(theta, theta_dot, torque, "torque", "N m")
    t = terms(th, td, load, gravity)
    E = gen.euler_rate_map(*_cols(th))
    rhs = (np.swapaxes(E, -1, -2) @ tau[..., None])[..., 0] - t.coriolis - t.gravity_force
    return np.linalg.solve(t.mass_matrix, rhs[..., None])[..., 0]


def energy(theta, theta_dot, load: RigidLoad, gravity=GRAVITY) -> tuple[np.ndarray, np.ndarray]:
    """(kinetic, potential) energy (...) in J; potential -g . (S h), zero at h = 0."""
    t = terms(theta, theta_dot, load, gravity)
    return t.kinetic, t.potential
