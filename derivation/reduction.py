"""Eq 8 and the linear algebra that follows from it (paper eqs 8-16).

Each squared leg length is reduced, with the orthonormality of S, to
``A + sum_j T[i, j] * K_j * s_j`` over ``s = (s12, s13, s22, s23, s32, s33)``,
where ``K = (B, C, D, E, F, G)`` are positive geometric coefficients and ``T`` is the
4 x 6 table of signs that the paper's printed eq 8 lost.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cache

import sympy as sp

from .model import (
    COEFFICIENT_SYMBOLS,
    S_ENTRIES,
    A,
    B,
    C,
    D,
    E,
    F,
    G,
    generic_rotation,
    rho,
    rotation,
    s12,
    s13,
    s22,
    s23,
    s32,
    s33,
    squared_leg_lengths,
)


def orthonormal_reduction(expr: sp.Expr) -> sp.Expr:
    """Remove s11, s21, s31 and the quadratic terms using eqs 9-11.

    Columns 2 and 3 of S have unit length (eqs 9, 10) and are orthogonal (eq 11); the
    squared leg lengths only contain quadratic terms through these combinations.
    """
    Sg = generic_rotation()
    rules = {
        Sg[0, 1] ** 2: 1 - Sg[1, 1] ** 2 - Sg[2, 1] ** 2,  # eq 9
        Sg[0, 2] ** 2: 1 - Sg[1, 2] ** 2 - Sg[2, 2] ** 2,  # eq 10
    }
    out = sp.expand(expr).subs(rules)
    out = sp.expand(out).subs(Sg[0, 1] * Sg[0, 2], -Sg[1, 1] * Sg[1, 2] - Sg[2, 1] * Sg[2, 2])
    return sp.expand(sp.trigsimp(sp.expand(out)))


@dataclass(frozen=True)
class Eq8:
    """The reduced eq 8: constants, coefficient expressions and the sign table."""

    geometry_coefficients: dict  # symbol A..G -> expression in the geometry
    signs: tuple  # 4 x 6 tuple of +1/-1, rows legs 1..4, columns S_ENTRIES
    reduced: tuple  # rho_i^2 as A + sum signs * K * s, in the coefficient symbols


@cache
def derive_eq8() -> Eq8:
    """Derive A-G and the per-leg signs of eq 8 from the geometry (eqs 1-7)."""
    Sg = generic_rotation()
    entries = [Sg[0, 1], Sg[0, 2], Sg[1, 1], Sg[1, 2], Sg[2, 1], Sg[2, 2]]
    legs = [orthonormal_reduction(q) for q in squared_leg_lengths(Sg)]
    poly = [sp.Poly(q, *entries) for q in legs]
    for p in poly:
        if p.total_degree() > 1:
            raise AssertionError("eq 8 reduction left a nonlinear term")
    constants = {sp.simplify(p.coeff_monomial(1)) for p in poly}
    if len(constants) != 1:
        raise AssertionError(f"the four legs do not share A: {constants}")
    geo = {A: constants.pop()}
    signs = []
    for i, p in enumerate(poly):
        row = []
        for j, s in enumerate(entries):
            c = sp.factor(p.coeff_monomial(s))
            sign = -1 if sp.Mul.make_args(c)[0] == -1 or c.could_extract_minus_sign() else 1
            magnitude = sp.factor(sign * c)
            key = COEFFICIENT_SYMBOLS[j + 1]
            if key in geo and sp.simplify(geo[key] - magnitude) != 0:
                raise AssertionError(f"leg {i + 1}: |coefficient of {s}| differs between legs")
            geo[key] = magnitude
            row.append(sign)
        signs.append(tuple(row))
    reduced = tuple(
        A + sum(sg * K * s for sg, K, s in zip(row, (B, C, D, E, F, G), S_ENTRIES, strict=True))
        for row in signs
    )
    return Eq8(geometry_coefficients=geo, signs=tuple(signs), reduced=reduced)


def verify_eq8_identity() -> None:
    """Prove symbolically that the reduced eq 8 equals |P - A_i|^2 for every rotation S(theta)."""
    eq8 = derive_eq8()
    S = rotation()
    exact = squared_leg_lengths(S)
    sub = dict(zip(S_ENTRIES, [S[0, 1], S[0, 2], S[1, 1], S[1, 2], S[2, 1], S[2, 2]], strict=True))
    for i, (q, red) in enumerate(zip(exact, eq8.reduced, strict=True)):
        diff = red.subs(sub).subs(eq8.geometry_coefficients) - q
        if sp.simplify(sp.expand_trig(diff)) != 0:
            raise AssertionError(f"eq 8 does not hold for leg {i + 1}")


@dataclass(frozen=True)
class LinearSolution:
    """Eqs 12-15: s12, s13 in closed form, s22 and s23 affine in s33 and s32."""

    s12: sp.Expr
    s13: sp.Expr
    s22: sp.Expr  # in terms of s33 (eq 13)
    s23: sp.Expr  # in terms of s32 (eq 13)
    alpha: sp.Expr  # eq 15 (named alpha in the paper, unrelated to the geometry angle)
    beta: sp.Expr
    gamma: sp.Expr
    eta: sp.Expr
    conics: tuple  # eq 16: the two constraint residuals in (s32, s33), = 0 at the solution
    orthogonality: sp.Expr  # eq 11 in (s32, s33)


@cache
def derive_linear_solution() -> LinearSolution:
    """Solve eq 8 (with q_i = rho_i^2) for s12, s13, s22, s23 given s32, s33 (eqs 12-16)."""
    eq8 = derive_eq8()
    eqs = [sp.Eq(r**2, red) for r, red in zip(rho, eq8.reduced, strict=True)]
    sol = sp.solve(eqs, [s12, s13, s22, s23], dict=True)
    if len(sol) != 1:
        raise AssertionError("eq 8 is not uniquely solvable for s12, s13, s22, s23")
    sol = {k: sp.simplify(v) for k, v in sol[0].items()}
    s22_expr, s23_expr = sol[s22], sol[s23]
    alpha_ = sp.simplify(s22_expr.subs(s33, 0))
    beta_ = sp.simplify(sp.diff(s22_expr, s33))
    eta_ = sp.simplify(s23_expr.subs(s32, 0))
    gamma_ = sp.simplify(sp.diff(s23_expr, s32))
    conics = (
        sp.expand(sol[s12] ** 2 + (alpha_ + beta_ * s33) ** 2 + s32**2 - 1),  # eq 16 / eq 9
        sp.expand(sol[s13] ** 2 + (gamma_ * s32 + eta_) ** 2 + s33**2 - 1),  # eq 16 / eq 10
    )
    orth = sp.expand(sol[s12] * sol[s13] + s22_expr * s23_expr + s32 * s33)  # eq 11
    return LinearSolution(
        s12=sol[s12], s13=sol[s13], s22=s22_expr, s23=s23_expr,
        alpha=alpha_, beta=beta_, gamma=gamma_, eta=eta_, conics=conics, orthogonality=orth,
    )


def paper_printed_forms() -> dict:
    """Eqs 12, 13 and 15 exactly as printed in the paper, for comparison."""
    q1, q2, q3, q4 = (r**2 for r in rho)
    return {
        "s12": (q1 + q3 - q2 - q4) / (4 * B),
        "s13": (q1 + q4 - q2 - q3) / (4 * C),
        "s22": (4 * A - q1 - q2 - q3 - q4 - 4 * G * s33) / (4 * D),
        "s23": (4 * F * s32 + q1 + q2 - q3 - q4) / (-4 * E),
        "alpha": (4 * A - q1 - q2 - q3 - q4) / (4 * D),
        "beta": -G / D,
        "eta": (q1 + q2 - q3 - q4) / (-4 * E),
        "gamma": -F / E,
    }


def verify_paper_forms() -> None:
    """Assert that the derived eqs 12-15 agree with the printed ones."""
    lin = derive_linear_solution()
    printed = paper_printed_forms()
    for name, expr in printed.items():
        if sp.simplify(getattr(lin, name) - expr) != 0:
            raise AssertionError(f"derived {name} differs from the paper's")


def paper_eq8_signs() -> tuple:
    """The single sign pattern eq 8 prints for every leg: + B + C - D - E - F - G."""
    return ((1, 1, -1, -1, -1, -1),) * 4


def coefficient_values_paper() -> dict:
    """The paper's measured coefficients (m^2), section 4."""
    vals = ("0.0268", "0.0045", "0.0083", "0.0026", "0.0048", "0.0092", "0.0169")
    return dict(zip(COEFFICIENT_SYMBOLS, (sp.Rational(v) for v in vals), strict=True))
