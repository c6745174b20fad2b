"""The general four-leg model: every attachment point and sensor offset a parameter.

A built shoulder is not the symmetric one of the paper: leg i joins a base point a_i
(base frame) to a moving point p_i (moving frame), both relative to the rotation centre,
and its sensor reads rho_i = |S p_i - a_i| + o_i.  The 28 parameters, in the fixed order
used everywhere (generated code, covariances, JSON), are ``base.ravel()`` (a_1x, a_1y,
a_1z, ..., a_4z), ``platform.ravel()`` (p_1x, ..., p_4z), then the offsets o_1..o_4 (m).

With S orthonormal, (rho_i - o_i)^2 = |p_i|^2 + |a_i|^2 - 2 a_i^T S p_i, which is linear
in the nine entries of S: the general form of eq 8.  The paper's model is the case
a_i = A_i - l_p e_z (eq 1 and the translation after eq 5), p_1 = p_2 = P_1, p_3 = p_4 = P_2
(eq 2), o = 0; :func:`verify_legmodel_reduction` proves that this case reduces to eq 8 with
the derived per-leg signs and A-G.
"""

from __future__ import annotations

from functools import cache

import sympy as sp

from .codegen import FunctionSpec, Output
from .model import (
    COEFFICIENT_SYMBOLS,
    LEG_END,
    S_ENTRIES,
    S_INDEX,
    THETA,
    fixed_points,
    generic_rotation,
    l_p,
    moving_points_local,
    rho,
    rotation,
    squared_leg_lengths,
)
from .reduction import derive_eq8
from .symmetric import GEOM_IN, THETA_IN

_AXES = ("x", "y", "z")
#: a_i (base frame, m): rows legs 1..4.
BASE = tuple(tuple(sp.Symbol(f"a{i + 1}{ax}", real=True) for ax in _AXES) for i in range(4))
#: p_i (moving frame, m): rows legs 1..4.
PLATFORM = tuple(tuple(sp.Symbol(f"p{i + 1}{ax}", real=True) for ax in _AXES)
                 for i in range(4))
#: o_i sensor zero offsets (m).
OFFSET = tuple(sp.Symbol(f"o{i + 1}", real=True) for i in range(4))
#: The 28 parameters in their fixed order: base.ravel(), platform.ravel(), offset.
PARAMETERS = tuple(s for row in BASE for s in row) + tuple(
    s for row in PLATFORM for s in row) + OFFSET

MODEL_IN = ("legmodel", PARAMETERS,
            "general leg model (m): a_1..a_4 (base frame), p_1..p_4 (moving frame), "
            "offsets o_1..o_4; in C one array model[28] in this order")
COEFF_IN = ("coefficients", COEFFICIENT_SYMBOLS,
            "eq 8 coefficients A, B, C, D, E, F, G (m^2) of the nearest symmetric model")
RHO_IN = ("rho", rho, "leg lengths rho_1..rho_4 (m) as the sensors read them")


def _vec(row) -> sp.Matrix:
    return sp.Matrix(list(row))


def leg_vectors(S: sp.Matrix) -> list[sp.Matrix]:
    """d_i = S p_i - a_i, the leg vector in the base frame (m)."""
    return [S * _vec(PLATFORM[i]) - _vec(BASE[i]) for i in range(4)]


def general_ik(S: sp.Matrix) -> tuple:
    """rho_i = |S p_i - a_i| + o_i (m)."""
    return tuple(sp.sqrt(d.dot(d)) + o for d, o in zip(leg_vectors(S), OFFSET, strict=True))


def squared_form(S: sp.Matrix) -> tuple:
    """(rho_i - o_i)^2 = |p_i|^2 + |a_i|^2 - 2 a_i^T S p_i: linear in the entries of S."""
    out = []
    for i in range(4):
        a, p = _vec(BASE[i]), _vec(PLATFORM[i])
        out.append(p.dot(p) + a.dot(a) - 2 * (a.T * S * p)[0, 0])
    return tuple(out)


def squared_form_coefficients() -> tuple[tuple, tuple]:
    """Constant terms (4,) and the coefficients (4, 9) of s11, s12, ..., s33 (row-major)."""
    Sg = generic_rotation()
    entries = list(Sg)
    const, lin = [], []
    for q in squared_form(Sg):
        poly = sp.Poly(sp.expand(q), *entries)
        if poly.total_degree() > 1:
            raise AssertionError("the general squared form is not linear in S")
        const.append(poly.coeff_monomial(1))
        lin.append(tuple(poly.coeff_monomial(s) for s in entries))
    return tuple(const), tuple(lin)


def symmetric_substitution() -> dict:
    """The paper's model as a LegModel: a_i = A_i - l_p e_z, p_i = P_{end(i)}, o = 0."""
    ez = sp.Matrix([0, 0, 1])
    sub = {}
    for i, A_i in enumerate(fixed_points()):
        a = A_i - l_p * ez
        P = moving_points_local()[LEG_END[i]]
        for k in range(3):
            sub[BASE[i][k]] = a[k]
            sub[PLATFORM[i][k]] = P[k]
        sub[OFFSET[i]] = 0
    return sub


def verify_legmodel_reduction() -> None:
    """Prove the general model symbolically.

    1. |S p - a|^2 - squared_form = p^T (S^T S - I) p for a generic 3x3 S (a polynomial
       identity), and S(theta)^T S(theta) = I: so the squared form is exact for every pose.
    2. With the symmetric substitution, the general IK squared equals eqs 1-7's
       |P - A_i|^2 identically in S, and the squared form equals the reduced eq 8 (derived
       per-leg signs, A-G from the geometry) identically in the nine entries of S: the
       s11, s21, s31 terms vanish and every other coefficient matches; the
       nearest-coefficients fit returns eq 8's A-G exactly.
    """
    Sg = generic_rotation()
    eye = sp.eye(3)
    for i, (d, q) in enumerate(zip(leg_vectors(Sg), squared_form(Sg), strict=True)):
        p = _vec(PLATFORM[i])
        gap = sp.expand(d.dot(d) - q - (p.T * (Sg.T * Sg - eye) * p)[0, 0])
        if gap != 0:
            raise AssertionError(f"leg {i + 1}: squared form differs from |S p - a|^2")
    S = rotation()
    pythagoras = {sp.sin(t) ** 2: 1 - sp.cos(t) ** 2 for t in THETA}

    def reduce_trig(e):  # sin^2 = 1 - cos^2 until nothing changes: a polynomial identity
        e, prev = sp.expand(e), None
        while e != prev:
            e, prev = sp.expand(e.subs(pythagoras)), e
        return e

    ortho = (S.T * S - eye).applyfunc(reduce_trig)
    if ortho != sp.zeros(3, 3):
        raise AssertionError("S(theta) is not orthonormal")
    sym = symmetric_substitution()
    exact = squared_leg_lengths(Sg)
    for i, d in enumerate(leg_vectors(Sg)):
        if sp.expand(d.dot(d).subs(sym) - exact[i]) != 0:
            raise AssertionError(f"leg {i + 1}: symmetric general IK differs from eqs 1-7")
    eq8 = derive_eq8()
    entry_sub = dict(zip(S_ENTRIES, [Sg[0, 1], Sg[0, 2], Sg[1, 1], Sg[1, 2], Sg[2, 1],
                                     Sg[2, 2]], strict=True))
    for i, q in enumerate(squared_form(Sg)):
        red = eq8.reduced[i].subs(entry_sub).subs(eq8.geometry_coefficients)
        gap = sp.expand(sp.expand(q.subs(sym)) - sp.expand(red))
        if sp.simplify(gap) != 0:
            raise AssertionError(f"leg {i + 1}: symmetric squared form is not eq 8: {gap}")
    for sym_k, fit in zip(COEFFICIENT_SYMBOLS, nearest_coefficients(), strict=True):
        if sp.simplify(fit.subs(sym) - eq8.geometry_coefficients[sym_k]) != 0:
            raise AssertionError(f"nearest-symmetric fit of {sym_k} is not exact on eq 8")


def nearest_coefficients() -> tuple:
    """A-G of the symmetric model nearest to a general one, by least squares on the squared
    form: minimise sum_i (c_i - A)^2 + sum_ij (L_ij - T_ij K_j)^2 over the constant c_i and
    the coefficients L_ij of the six entries s_j of eq 8 (T the derived sign table).  The
    s11, s21, s31 coefficients (zero in the symmetric model) and the offsets (the caller
    subtracts them from rho) do not enter.  Solution: A = mean_i c_i, K_j = mean_i T_ij L_ij.
    """
    const, lin = squared_form_coefficients()
    eq8 = derive_eq8()
    col = [3 * r + c for r, c in S_INDEX]
    A_fit = sum(const) / 4
    K_fit = [sum(eq8.signs[i][j] * lin[i][col[j]] for i in range(4)) / 4 for j in range(6)]
    return (A_fit, *K_fit)


def symmetric_parameters() -> tuple:
    """The 28 parameters of the paper's symmetric model, in the geometry (eqs 1-2)."""
    sub = symmetric_substitution()
    return tuple(sp.sympify(sub[s]) for s in PARAMETERS)


@cache
def ik_expressions() -> tuple:
    return general_ik(rotation())


@cache
def ik_jacobian_expressions() -> sp.Matrix:
    r = ik_expressions()
    return sp.Matrix(4, 3, lambda i, j: sp.diff(r[i], THETA[j]))


@cache
def parameter_jacobian_expressions() -> sp.Matrix:
    r = ik_expressions()
    return sp.Matrix(4, 28, lambda i, j: sp.diff(r[i], PARAMETERS[j]))


@cache
def angular_jacobian_expressions() -> tuple:
    """d rho_i / d omega_j (m/rad), omega the base-frame angular velocity (dS = [omega]x S,
    as :mod:`derivation.statics`): the general IK differentiated along S -> (I + [w]x) S at
    w = 0, row-major 4 x 3.  d rho / d theta = J_omega E (E the Euler-rate map)."""
    S = rotation()
    w = sp.symbols("_w1:4", real=True)
    skew = sp.Matrix([[0, -w[2], w[1]], [w[2], 0, -w[0]], [-w[1], w[0], 0]])
    r = general_ik((sp.eye(3) + skew) * S)
    at0 = dict.fromkeys(w, 0)
    return tuple(sp.diff(r[i], w[j]).subs(at0) for i in range(4) for j in range(3))


@cache
def leg_check_expressions() -> tuple:
    """Leg residuals rho - rho(theta), their RMS, and the redundancy residual n . r.

    n is the unit left-null vector of the general leg Jacobian taken with respect to body
    rates w (dS = S [w]x): d rho_i / dw = -(p_i x S^T a_i)^T / |d_i|, whose left null space
    is that of d rho / d theta away from theta_y = +-pi/2.  With k_i = p_i x S^T a_i and m
    the signed 3x3 cofactors of K = (k_1..k_4), n is proportional to -diag(|d_i|) m (the
    sign of the symmetric model's leg_check, so both report the same redundancy).
    Under i.i.d. leg noise sigma, n . r is N(0, sigma^2) to first order.
    """
    S = rotation()
    d = leg_vectors(S)
    lengths = [sp.sqrt(v.dot(v)) for v in d]
    k = [_vec(PLATFORM[i]).cross(S.T * _vec(BASE[i])) for i in range(4)]
    # cofactors on placeholders, then the entries put in (keeps the tree small for cse)
    K = sp.Matrix(4, 3, lambda i, j: sp.Symbol(f"_K{i}{j}"))
    m = [(-1) ** i * K.extract([r for r in range(4) if r != i], [0, 1, 2]).det(method="bareiss")
         for i in range(4)]
    fill = {K[i, j]: k[i][j] for i in range(4) for j in range(3)}
    m = [mi.xreplace(fill) for mi in m]
    # sign: d rho^2/dw = -2 K in the symmetric case, so this n equals leg_check's there
    n = [-ln * mi for ln, mi in zip(lengths, m, strict=True)]
    norm = sp.sqrt(sum(v**2 for v in n))
    resid = [r - (ln + o) for r, ln, o in zip(rho, lengths, OFFSET, strict=True)]
    redundancy = sum(ni * ri for ni, ri in zip(n, resid, strict=True)) / norm
    null = tuple(ni / norm for ni in n)
    rms = sp.sqrt(sum(ri**2 for ri in resid) / 4)
    return tuple(resid), rms, redundancy, null


@cache
def three_seed_legs() -> tuple:
    """Leg lengths (4) of the nearest symmetric model (coefficients A..G) that match the
    general model's squared legs to first order at a pose theta: rho'_i = sqrt((rho_i -
    o_i)^2 - |S p_i - a_i|^2 + q_i(theta)), q the eq 8 squared legs.  Both squared forms are
    linear in S (:func:`squared_form`, eq 8), so the symmetric model's three-leg solutions at
    rho' are the general model's near theta to first order: the three-leg seeds of a general
    model (the runtime's forward.three_leg_seeds)."""
    from .symmetric import ik_squared

    S = rotation()
    q = ik_squared()
    return tuple(sp.sqrt((rho[i] - OFFSET[i]) ** 2 - g + q[i])
                 for i, g in enumerate(squared_form(S)))


def legmodel_specs() -> list[FunctionSpec]:
    """The general model's generated functions (after proving the reduction to eq 8)."""
    verify_legmodel_reduction()
    const, lin = squared_form_coefficients()
    resid, rms, redundancy, null = leg_check_expressions()
    return [
        FunctionSpec(
            "legmodel_from_geometry", (GEOM_IN,),
            (Output("model", symmetric_parameters(), (28,),
                    "a_i = A_i - l_p e_z, p_1 = p_2 = P_1, p_3 = p_4 = P_2, o = 0 (m)"),),
            "The paper's symmetric model (eqs 1-2) as the 28 general-model parameters.",
        ),
        FunctionSpec(
            "legmodel_nearest_coefficients", (MODEL_IN,),
            (Output("coefficients", nearest_coefficients(), (7,),
                    "A-G (m^2) of the nearest symmetric model (least squares on the "
                    "squared form)"),),
            "Eq 8 coefficients nearest to a general model: the seed of its forward "
            "kinematics.",
        ),
        FunctionSpec(
            "legmodel_three_seed_legs", (MODEL_IN, COEFF_IN, RHO_IN, THETA_IN),
            (Output("rho_seed", three_seed_legs(), (4,),
                    "leg lengths of the nearest symmetric model whose squared legs match the "
                    "general model's to first order at theta (m)"),),
            "The three-leg seed correction of a general model (derivation/legmodel.py, "
            "three_seed_legs): rho'_i = sqrt((rho_i - o_i)^2 - |S p_i - a_i|^2 + q_i(theta)), "
            "q the eq 8 squared legs of the coefficients given (its nearest symmetric model).",
        ),
        FunctionSpec(
            "legmodel_ik", (MODEL_IN, THETA_IN),
            (Output("rho", ik_expressions(), (4,), "leg lengths rho_i = |S p_i - a_i| + o_i (m)"),),
            "Inverse kinematics of the general leg model (no symmetry assumed).",
        ),
        FunctionSpec(
            "legmodel_ik_jacobian", (MODEL_IN, THETA_IN),
            (Output("jacobian", tuple(ik_jacobian_expressions()), (4, 3),
                    "d rho_i / d theta_j (m/rad), row i = leg, column j = theta_x, y, z"),),
            "Leg Jacobian d rho / d theta of the general leg model.",
        ),
        FunctionSpec(
            "legmodel_parameter_jacobian", (MODEL_IN, THETA_IN),
            (Output("jacobian", tuple(parameter_jacobian_expressions()), (4, 28),
                    "d rho_i / d parameter_j (1), columns base.ravel(), platform.ravel(), "
                    "offset"),),
            "Identification Jacobian: d rho / d (the 28 model parameters).",
        ),
        FunctionSpec(
            "legmodel_squared_form", (MODEL_IN,),
            (Output("constant", const, (4,), "|p_i|^2 + |a_i|^2 (m^2)"),
             Output("linear", tuple(c for row in lin for c in row), (4, 9),
                    "coefficient of s_jk (m^2), columns s11, s12, ..., s33 (row-major): "
                    "-2 a_ij p_ik")),
            "(rho_i - o_i)^2 = constant_i + sum_jk linear_i,jk s_jk, the general eq 8.",
        ),
        FunctionSpec(
            "legmodel_leg_check", (MODEL_IN, RHO_IN, THETA_IN),
            (Output("residual", (rms,), (), "RMS over the legs of rho - ik(theta) (m)"),
             Output("redundancy", (redundancy,), (),
                    "n . (rho - ik(theta)), n the unit left-null vector of the leg "
                    "Jacobian (m)"),
             Output("leg_residuals", resid, (4,), "rho - ik(theta) per leg (m)"),
             Output("null", null, (4,), "the unit left-null vector n of the leg Jacobian")),
            "How well a pose explains the legs under the general model: residuals and their "
            "redundancy component.",
        ),
        FunctionSpec(
            "legmodel_angular_jacobian", (MODEL_IN, THETA_IN),
            (Output("jacobian", angular_jacobian_expressions(), (4, 3),
                    "d rho_i / d omega_j (m/rad), omega in the base frame; row i = leg, "
                    "column j = omega_x, y, z; tau = J^T f"),),
            "Leg Jacobian of the general model with respect to the base-frame angular "
            "velocity; d rho / d theta = J E.",
        ),
        FunctionSpec(
            "legmodel_null_direction", (MODEL_IN, THETA_IN),
            (Output("direction", null, (4,),
                    "unit internal-force direction n (dimensionless), J_omega^T n = 0, the "
                    "orientation of the symmetric model's null_direction"),),
            "Unit left-null vector of the general model's leg Jacobian (the preload "
            "direction and the redundancy's projection).",
        ),
    ]
