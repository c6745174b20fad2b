"""The shoulder's geometry and inverse kinematics, built symbolically (paper eqs 1-7).

Everything else in ``derivation/`` starts from the expressions defined here.
"""

from __future__ import annotations

import sympy as sp

# Geometry (paper section 3): lengths in metres, alpha in radians.
l_b, l_p, l_d, l_k, alpha = sp.symbols("l_b l_p l_d l_k alpha", positive=True)
GEOMETRY_SYMBOLS = (l_b, l_p, l_d, l_k, alpha)

# Orientation: S = Rz(theta_z) Ry(theta_y) Rx(theta_x) (eq 4).
theta_x, theta_y, theta_z = sp.symbols("theta_x theta_y theta_z", real=True)
THETA = (theta_x, theta_y, theta_z)

# Leg lengths (m) and their squares.
rho = sp.symbols("rho_1:5", positive=True)

# Coefficients of eq 8 (m^2).
A, B, C, D, E, F, G = sp.symbols("A B C D E F G", positive=True)
COEFFICIENT_SYMBOLS = (A, B, C, D, E, F, G)

# The six rotation entries that appear in eq 8, in the order used throughout.
s12, s13, s22, s23, s32, s33 = sp.symbols("s12 s13 s22 s23 s32 s33", real=True)
S_ENTRIES = (s12, s13, s22, s23, s32, s33)
S_INDEX = ((0, 1), (0, 2), (1, 1), (1, 2), (2, 1), (2, 2))


def rot_x(t):
    c, s = sp.cos(t), sp.sin(t)
    return sp.Matrix([[1, 0, 0], [0, c, -s], [0, s, c]])


def rot_y(t):
    c, s = sp.cos(t), sp.sin(t)
    return sp.Matrix([[c, 0, s], [0, 1, 0], [-s, 0, c]])


def rot_z(t):
    c, s = sp.cos(t), sp.sin(t)
    return sp.Matrix([[c, -s, 0], [s, c, 0], [0, 0, 1]])


def rotation(tx=theta_x, ty=theta_y, tz=theta_z) -> sp.Matrix:
    """S = Rz(tz) Ry(ty) Rx(tx), eq 4; its entries are eq 5."""
    return rot_z(tz) * rot_y(ty) * rot_x(tx)


def fixed_points() -> list[sp.Matrix]:
    """A_1..A_4 in the base frame, eq 1."""
    sa, ca = sp.sin(alpha), sp.cos(alpha)
    return [
        sp.Matrix([l_b * sa, -l_b * ca, 0]),
        sp.Matrix([-l_b * sa, -l_b * ca, 0]),
        sp.Matrix([-l_b * sa, l_b * ca, 0]),
        sp.Matrix([l_b * sa, l_b * ca, 0]),
    ]


def moving_points_local() -> list[sp.Matrix]:
    """P_1, P_2 in the moving frame, eq 2."""
    return [sp.Matrix([0, -l_d, -l_k]), sp.Matrix([0, l_d, -l_k])]


# Leg i (1-based) joins A_i to P_{LEG_END[i-1]}: legs 1, 2 end at P1 and legs 3, 4 at P2.
LEG_END = (0, 0, 1, 1)


def moving_points_base(S: sp.Matrix) -> list[sp.Matrix]:
    """P_i^0 = S P_i^1 + l_p e_z, eq 3 and the translation note after eq 5."""
    ez = sp.Matrix([0, 0, 1])
    return [S * p + l_p * ez for p in moving_points_local()]


def squared_leg_lengths(S: sp.Matrix) -> list[sp.Expr]:
    """rho_i^2 = |P - A_i|^2 for the rotation matrix S (eqs 6-7)."""
    ends = moving_points_base(S)
    out = []
    for i, a in enumerate(fixed_points()):
        d = ends[LEG_END[i]] - a
        out.append(sp.expand(d.dot(d)))
    return out


def generic_rotation() -> sp.Matrix:
    """A matrix of nine free symbols s11..s33 standing for the entries of S."""
    return sp.Matrix(3, 3, lambda i, j: sp.Symbol(f"s{i + 1}{j + 1}", real=True))
