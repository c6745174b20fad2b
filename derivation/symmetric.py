"""The symmetric model's basic derived expressions, shared by every derivation module:
the squared leg lengths of eq 8 in theta, the leg lengths and their Jacobian, the null
vector's minors, and the argument groups of the generated functions (fixed order:
coefficients A..G (m^2) or geometry (m, rad) first, then theta (rad) or rho (m)).

A leaf of the derivation: it imports only the model and the eq 8 reduction, so the modules
that build the generated functions (functions, fast, statics, three_legs, legmodel) import
it and not each other.
"""

from __future__ import annotations

from functools import cache

import sympy as sp

from .model import COEFFICIENT_SYMBOLS, GEOMETRY_SYMBOLS, S_ENTRIES, THETA, A, rho, rotation
from .reduction import derive_eq8

COEFF_IN = ("coefficients", COEFFICIENT_SYMBOLS, "eq 8 coefficients A, B, C, D, E, F, G (m^2)")
GEOM_IN = ("geometry", GEOMETRY_SYMBOLS,
           "geometry l_b, l_p, l_d, l_k (m) and alpha (rad), paper section 3")
THETA_IN = ("theta", THETA, "ZYX angles theta_x, theta_y, theta_z (rad), S = Rz Ry Rx")
RHO_IN = ("rho", rho, "leg lengths rho_1..rho_4 (m); legs 1, 2 end at P1, legs 3, 4 at P2")



def _rotation_subs():
    S = rotation()
    entries = [S[0, 1], S[0, 2], S[1, 1], S[1, 2], S[2, 1], S[2, 2]]
    return dict(zip(S_ENTRIES, entries, strict=True))


@cache
def ik_squared() -> tuple:
    """rho_i^2(theta) from eq 8 with its derived signs, in A..G."""
    sub = _rotation_subs()
    return tuple(r.subs(sub) for r in derive_eq8().reduced)


@cache
def ik_expressions() -> tuple:
    return tuple(sp.sqrt(q) for q in ik_squared())


@cache
def ik_jacobian_expressions() -> sp.Matrix:
    """d rho_i / d theta_j = (d rho_i^2 / d theta_j) / (2 rho_i)."""
    q = ik_squared()
    r = ik_expressions()
    return sp.Matrix(4, 3, lambda i, j: sp.diff(q[i], THETA[j]) / (2 * r[i]))


@cache
def null_minors() -> tuple:
    """(P, Jq, m): a 3 x 3 matrix P of placeholders for the entries of S, the 4 x 3 Jacobian
    Jq = d(rho^2)/dw at S (body rates w, dS = S [w]x) and its signed 3 x 3 minors m_i: the
    left-null vector of Jq (its generalised cross product), polynomial in P."""
    eq8 = derive_eq8()
    P = sp.Matrix(3, 3, lambda i, j: sp.Symbol(f"_S{i + 1}{j + 1}"))
    w = sp.symbols("_w1:4")
    wx = sp.Matrix([[0, -w[2], w[1]], [w[2], 0, -w[0]], [-w[1], w[0], 0]])
    dP = P * wx
    dentries = [dP[0, 1], dP[0, 2], dP[1, 1], dP[1, 2], dP[2, 1], dP[2, 2]]
    dsub = dict(zip(S_ENTRIES, dentries, strict=True))
    # d(rho_i^2) = sum_j T_ij K_j ds_j (eq 8 is linear in s); the constant A drops out.
    dq = [sp.expand(red.subs(dsub) - A) for red in eq8.reduced]
    Jq = sp.Matrix(4, 3, lambda i, j: sp.diff(dq[i], w[j]))
    m = [(-1) ** i * Jq.extract([k for k in range(4) if k != i], [0, 1, 2]).det(method="bareiss")
         for i in range(4)]
    return P, Jq, tuple(m)
