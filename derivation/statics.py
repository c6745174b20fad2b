"""Statics of the actuator-redundant shoulder: the angular-velocity leg Jacobian, the
Euler-rate map and the internal-force (null) direction, derived from eq 8.

Angular velocity omega is in the BASE frame: dS/dt = [omega]x S.  Then
rho_dot = J_omega(theta) omega, and by virtual work (f . rho_dot = tau . omega for every
motion) the leg forces f (N, positive = the leg pushes, i.e. extends) produce the torque
tau = J_omega^T f (N m) on the platform about the centre of the spherical joint, in the
base frame.  With omega = E(theta) theta_dot (E derived from S = Rz Ry Rx, eqs 4-5) the
Euler-rate Jacobian d rho / d theta of ``symmetric.ik_jacobian_expressions`` is J_omega E.

The fourth leg makes J_omega 4 x 3: its unit left-null vector n (J_omega^T n = 0) is the
internal preload direction (forces that produce no torque) and the same direction the
redundancy residual of ``functions.leg_check`` projects on.
"""

from __future__ import annotations

from functools import cache

import sympy as sp

from .codegen import FunctionSpec, Output
from .model import S_ENTRIES, S_INDEX, THETA, A, rotation
from .reduction import derive_eq8


def _placeholders() -> sp.Matrix:
    return sp.Matrix(3, 3, lambda i, j: sp.Symbol(f"_S{i + 1}{j + 1}"))


def _skew(w) -> sp.Matrix:
    return sp.Matrix([[0, -w[2], w[1]], [w[2], 0, -w[0]], [-w[1], w[0], 0]])


@cache
def euler_rate_map() -> sp.Matrix:
    """E(theta), omega = E theta_dot (base frame): column j is vee(dS/dtheta_j S^T)."""
    S = rotation()
    cols = []
    for t in THETA:
        W = (sp.diff(S, t) * S.T).applyfunc(lambda e: sp.trigsimp(sp.expand(e)))
        if (W + W.T).applyfunc(sp.simplify) != sp.zeros(3, 3):
            raise AssertionError("dS/dtheta S^T is not skew-symmetric")
        cols.append([W[2, 1], W[0, 2], W[1, 0]])
    return sp.Matrix(3, 3, lambda i, j: cols[j][i])


@cache
def _squared_rate_jacobian() -> tuple:
    """(Jq, P): d(rho_i^2)/d omega_j in the placeholder entries P of S (4 x 3, m^2/rad).

    Eq 8 is A + linear in the six entries of S, so d(rho^2) follows from dS = [omega]x S.
    """
    P = _placeholders()
    w = sp.symbols("_w1:4")
    dP = _skew(w) * P
    dsub = dict(zip(S_ENTRIES, [dP[i, j] for i, j in S_INDEX], strict=True))
    dq = [sp.expand(red.subs(dsub) - A) for red in derive_eq8().reduced]
    return sp.Matrix(4, 3, lambda i, j: sp.diff(dq[i], w[j])), P


def _rho_hat(P: sp.Matrix) -> list:
    sub = dict(zip(S_ENTRIES, [P[i, j] for i, j in S_INDEX], strict=True))
    return [sp.sqrt(red.subs(sub)) for red in derive_eq8().reduced]


def _to_theta(exprs, P: sp.Matrix) -> tuple:
    full = dict(zip(P, rotation(), strict=True))
    return tuple(e.xreplace(full) for e in exprs)


@cache
def angular_jacobian_expressions() -> tuple:
    """d rho_i / d omega_j = (d rho_i^2 / d omega_j) / (2 rho_i), row-major 4 x 3 (m/rad)."""
    Jq, P = _squared_rate_jacobian()
    r = _rho_hat(P)
    J = [Jq[i, j] / (2 * r[i]) for i in range(4) for j in range(3)]
    return _to_theta(J, P)


@cache
def null_direction_expressions() -> tuple:
    """Unit n with J_omega^T n = 0: n_i proportional to 2 rho_i m_i, m the signed 3 x 3
    minors (cofactors) of Jq = diag(2 rho) J_omega.

    m is polynomial in the entries of S, so n is continuous (and keeps its sign) wherever
    J_omega has rank 3, which holds over the whole workspace (cond J < 3 there, README).
    With this orientation n = (1, 1, 1, 1) / 2 at home: a positive preload makes every leg
    push.
    """
    Jq, P = _squared_rate_jacobian()
    m = [(-1) ** i * Jq.extract([k for k in range(4) if k != i], [0, 1, 2]).det(method="bareiss")
         for i in range(4)]
    r = _rho_hat(P)
    v = [2 * ri * mi for ri, mi in zip(r, m, strict=True)]
    norm = sp.sqrt(sum(x**2 for x in v))
    return _to_theta([x / norm for x in v], P)


def statics_specs() -> list[FunctionSpec]:
    """The generated statics kernels (numpy and C), appended to ``functions.specs()``."""
    from .symmetric import COEFF_IN, THETA_IN

    S = rotation()
    return [
        FunctionSpec(
            "rotation_matrix", (THETA_IN,),
            (Output("rotation", tuple(S), (3, 3),
                    "S = Rz(theta_z) Ry(theta_y) Rx(theta_x), row-major: moving-frame "
                    "vectors to the base frame"),),
            "The rotation S of eqs 4-5 (for loads given in the moving frame).",
        ),
        FunctionSpec(
            "euler_rate_map", (THETA_IN,),
            (Output("rate_map", tuple(euler_rate_map()), (3, 3),
                    "E with omega = E theta_dot, omega the angular velocity in the base frame "
                    "(rad/s per rad/s), row i = omega_x, y, z, column j = theta_x, y, z"),),
            "Euler-rate map of S = Rz Ry Rx (eqs 4-5): dS/dt S^T = [E theta_dot]x.",
        ),
        FunctionSpec(
            "angular_jacobian", (COEFF_IN, THETA_IN),
            (Output("jacobian", angular_jacobian_expressions(), (4, 3),
                    "d rho_i / d omega_j (m/rad), omega in the base frame; row i = leg, "
                    "column j = omega_x, y, z; tau = J^T f"),),
            "Leg Jacobian with respect to the base-frame angular velocity (eq 8 with "
            "dS = [omega]x S); d rho / d theta = J E.",
        ),
        FunctionSpec(
            "null_direction", (COEFF_IN, THETA_IN),
            (Output("direction", null_direction_expressions(), (4,),
                    "unit internal-force direction n (dimensionless), J_omega^T n = 0, "
                    "(1, 1, 1, 1)/2 at home, continuous over the workspace"),),
            "Unit left-null vector of the angular leg Jacobian (the preload direction).",
        ),
    ]
