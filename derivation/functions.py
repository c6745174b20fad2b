"""The generated functions: which derived expressions become code, with what signature.

Argument order is fixed: coefficients A..G (m^2) or geometry l_b, l_p, l_d, l_k (m),
alpha (rad) first, then the pose theta_x, theta_y, theta_z (rad) or the leg lengths
rho_1..rho_4 (m), then any extra unknowns.
"""

from __future__ import annotations

from functools import cache

import sympy as sp

from .closed_form import CIRCLE_SWITCH, alternatives, derive_closed_form, theta_from_rows
from .codegen import FunctionSpec, Output, hoist_constants
from .dynamics import dynamics_specs
from .general_fk import general_fk_specs
from .legmodel import legmodel_specs
from .legmodel_three import legmodel_three_specs
from .model import (
    COEFFICIENT_SYMBOLS,
    GEOMETRY_SYMBOLS,
    S_ENTRIES,
    rho,
    rotation,
    s32,
    s33,
    squared_leg_lengths,
)
from .reduction import derive_eq8, derive_linear_solution
from .statics import statics_specs
from .symmetric import (
    COEFF_IN,
    GEOM_IN,
    RHO_IN,
    THETA_IN,
    ik_expressions,
    ik_jacobian_expressions,
    null_minors,
)


@cache
def gauss_newton_outputs() -> dict:
    """One Gauss-Newton step on the four legs at theta (maximum likelihood under i.i.d. leg
    noise): step = (J^T J)^-1 J^T (rho - ik(theta)) with J = d rho / d theta, the 3x3 normal
    equations solved in closed form (adjugate over determinant).  ik and J come from one
    set of sin/cos (one CSE over all of it).  {"definitions": the placeholder chain,
    "step": the step (rad)}."""
    from .three_legs import Chain

    ch = Chain()
    ik = ik_expressions()
    J = ik_jacobian_expressions()
    Jp = sp.Matrix(4, 3, lambda i, j: ch.let(J[i, j]))
    r = sp.Matrix(ch.vec(rho[i] - ik[i] for i in range(4)))
    normal = Jp.T * Jp
    N = sp.Matrix(3, 3, lambda i, j: ch.let(normal[min(i, j), max(i, j)]))  # symmetric
    g = ch.vec(Jp.T * r)
    adj = N.adjugate()
    adj = sp.Matrix(3, 3, lambda i, j: ch.let(adj[min(i, j), max(i, j)]))  # symmetric
    inv_det = ch.let(1 / sum(N[0, j] * adj[j, 0] for j in range(3)))
    step = tuple(inv_det * sum(adj[i, j] * g[j] for j in range(3)) for i in range(3))
    return {"definitions": ch.definitions, "step": step}


def leg_check(S: sp.Matrix) -> tuple:
    """Leg residuals rho - rho(S), their RMS, the redundancy residual and the unit left-null
    vector n of the leg Jacobian, for an orthonormal S.

    The redundancy residual is n . (rho - rho(S)) with n the unit left-null vector of the
    leg Jacobian at S: the one leg-length combination no rotation can change, so for
    consistent legs it is 0 and under i.i.d. leg noise (sigma) it is N(0, sigma^2) to first
    order.  The Jacobian is taken with respect to body rates w (dS = S [w]x), whose left null
    space equals that of d rho / d theta away from theta_y = +-pi/2.
    """
    P, _, m = null_minors()
    sub = dict(zip(S_ENTRIES, [P[0, 1], P[0, 2], P[1, 1], P[1, 2], P[2, 1], P[2, 2]], strict=True))
    q_hat = [red.subs(sub) for red in derive_eq8().reduced]
    rho_hat = [sp.sqrt(q) for q in q_hat]
    # left null of d rho / dw = diag(1 / (2 rho)) Jq is diag(2 rho) m; rho_hat = rho there.
    n = [2 * rh * mi for rh, mi in zip(rho_hat, m, strict=True)]
    norm = sp.sqrt(sum(v**2 for v in n))
    resid = [r - rh for r, rh in zip(rho, rho_hat, strict=True)]
    redundancy = sum(ni * ri for ni, ri in zip(n, resid, strict=True)) / norm
    rms = sp.sqrt(sum(ri**2 for ri in resid) / 4)
    full = dict(zip(P, S, strict=True))
    null = tuple((ni / norm).xreplace(full) for ni in n)
    return (tuple(r.xreplace(full) for r in resid), rms.xreplace(full),
            redundancy.xreplace(full), null)


@cache
def fk_closed_outputs() -> dict:
    cf = derive_closed_form()
    use_cramer = sp.Abs(cf.sin_angle) >= sp.Float(CIRCLE_SWITCH)
    theta = tuple(sp.Piecewise((a, use_cramer), (b, True))
                  for a, b in zip(cf.theta_cramer, cf.theta_circle, strict=True))
    r1 = sp.Matrix([cf.s11, cf.s12, cf.s13])
    x = [sp.Piecewise((a, use_cramer), (b, True))
         for a, b in zip(cf.x_cramer, cf.x_circle, strict=True)]
    r2 = x[0] * cf.e1 + x[1] * cf.e2
    r3 = x[0] * cf.e2 - x[1] * cf.e1
    S_hat = sp.Matrix([list(r1), list(r2), list(r3)])
    _, rms, redundancy, null = leg_check(S_hat)
    x_alt, alt_margin = alternatives(cf, x)
    return {
        "null": null,
        "alt_margin": tuple(alt_margin),
        "alt_theta": tuple(t for xa in x_alt for t in theta_from_rows(r1, xa, cf.e1, cf.e2)),
        "theta": theta,
        "residual": rms,
        "redundancy": redundancy,
        "det": cf.det,
        "branch": sp.Piecewise((0, use_cramer), (1, True)),
        "reach": cf.reach,
        "sin_angle": cf.sin_angle,
        "circle_disc": sp.Piecewise((1, use_cramer), (cf.circle_disc, True)),
        "circle_margin": sp.Piecewise((1, use_cramer), (cf.circle_margin, True)),
    }


@cache
def fk_jacobian_expressions() -> sp.Matrix:
    theta = fk_closed_outputs()["theta"]
    return sp.Matrix(3, 4, lambda i, j: sp.diff(theta[i], rho[j]))


@cache
def quasi_closed_expressions() -> dict:
    """Eqs 12, 15, 16, 11 and the rotation they define, for the paper's method."""
    lin = derive_linear_solution()
    s22 = lin.alpha + lin.beta * s33  # eq 14
    s23 = lin.gamma * s32 + lin.eta
    col2 = sp.Matrix([lin.s12, s22, s32])
    col3 = sp.Matrix([lin.s13, s23, s33])
    col1 = col2.cross(col3)
    # theta from S (eq 5): theta_x = atan2(s32, s33), theta_y = atan2(-s31, hypot(s11, s21)),
    # theta_z = atan2(s21, s11)
    theta = (sp.atan2(s32, s33), sp.atan2(-col1[2], sp.sqrt(col1[0] ** 2 + col1[1] ** 2)),
             sp.atan2(col1[1], col1[0]))
    residuals = (*lin.conics, lin.orthogonality)
    jac = sp.Matrix(3, 2, lambda i, j: sp.diff(residuals[i], (s32, s33)[j]))
    return {"terms": (lin.s12, lin.s13, lin.alpha, lin.beta, lin.gamma, lin.eta),
            "residuals": residuals, "jacobian": tuple(jac), "theta": theta}


def geometry_leg_lengths() -> tuple:
    """rho_i directly from eqs 1-7 (points and rotation), not through eq 8."""
    return tuple(sp.sqrt(q) for q in squared_leg_lengths(rotation()))


def three_leg_specs() -> list[FunctionSpec]:
    """Per excluded leg k (0-based): its four closed-form candidates and the Newton step."""
    from .three_legs import candidates, corrected_legs, newton_step_specs, step_outputs

    out = []
    for k in range(4):
        cand, step = candidates(k), step_outputs(k)
        legs = ", ".join(str(i + 1) for i in range(4) if i != k)
        out += [
            FunctionSpec(
                f"fk_three_candidates_{k}", (COEFF_IN, RHO_IN),
                (Output("atan2", tuple(e for th in cand["atan2"] for pair in th for e in pair),
                        (4, 6), "the four candidate poses, row j = candidate j as the atan2 "
                        "arguments (y, x) of theta_x, theta_y, theta_z: theta_x = atan2(row[0], "
                        "row[1]) etc. (the runtime calls the C library's atan2 in numpy and C "
                        "alike, so both polish the same seeds)"),
                 Output("disc", tuple(e for d in cand["disc"] for e in d), (4, 2),
                        "their discriminants (first point, second point) / (1 + kappa^2): "
                        "candidate j is real iff both are >= 0 (else its row is the real part "
                        "of a complex pair)")),
                f"Every three-leg solution from legs {legs} (leg {k + 1} unused), in closed "
                "form: the pair's point on a line and a sphere, the other on a circle and "
                "one more plane (derivation/three_legs.py; exact for structured "
                "coefficients, C/B = E/D = G/F, else seeds of the nearest structured model).",
                definitions=tuple(cand["definitions"]),
            ),
            FunctionSpec(
                f"fk_three_step_{k}", (COEFF_IN, RHO_IN, THETA_IN),
                newton_step_specs(step, legs),
                f"One Newton step on legs {legs} (leg {k + 1} unused) and the three-leg "
                "Cramer-Rao spread at theta.",
                definitions=tuple(step["definitions"]),
            ),
        ]
    out.append(FunctionSpec(
        "fk_three_corrected_legs", (COEFF_IN, RHO_IN, THETA_IN),
        (Output("rho_corrected", corrected_legs(), (4,),
                "leg lengths of the nearest structured model whose squared legs match the "
                "model's to first order at theta (m): the closed-form candidates at them are "
                "the model's three-leg solutions near theta to first order"),),
        "The three-leg seed correction (derivation/three_legs.py, corrected_legs): "
        "rho'_i = sqrt(rho_i^2 - q_i(theta) + q'_i(theta)), q the eq 8 squared legs, q' those "
        "of the nearest structured model."))
    return out


def fast_specs() -> list[FunctionSpec]:
    """fk_fast_constants and fk_fast: fk_closed's Cramer branch, lean (derivation/fast.py)."""
    from .fast import fast_outputs

    o = fast_outputs()
    spec = FunctionSpec(
        "fk_fast", (COEFF_IN, RHO_IN),
        (Output("atan2_y", o["atan2"][0::2], (3,),
                "the first atan2 arguments of theta_x, theta_y, theta_z: theta = "
                "atan2(atan2_y, atan2_x) (rad; the runtime calls atan2 in a pass of its own)"),
         Output("atan2_x", o["atan2"][1::2], (3,), "the second atan2 arguments"),
         Output("residual", (o["residual"],), (),
                "RMS over the legs of rho - rho(S) for the rotation found (m)"),
         Output("redundancy", (o["redundancy"],), (),
                "n . (rho - rho(S)), the fourth-leg consistency residual (m)"),
         Output("null", o["null"], (4,),
                "unit left-null vector n of d rho / d theta at the pose found"),
         Output("reach", (o["reach"],), (), "1 - s12^2 - s13^2 = s11^2; < 0: no real rotation"),
         Output("sin_angle", (o["sin_angle"],), (),
                "det M / (|row 1| |row 2|) of eq 14; this kernel is fk_closed only where "
                "|sin_angle| >= CIRCLE_SWITCH (the Cramer branch)"),
         Output("alt_margin", o["alt_margin"], (2,),
                "fk_closed's alt_margin: per row of eq 14 the other row's residual (m of "
                "leg length) at the row's second intersection with |x| = 1 (NaN: none)"),
         Output("mirror_bound", (o["mirror_bound"],), (),
                "a lower bound of |rho - ik(-theta_x, -theta_y, theta_z)|^2 (m^2): the mirror "
                "pose's legs are at least its square root from the readings")),
        "fk_closed's Cramer branch (|sin_angle| >= CIRCLE_SWITCH), lean: the same pose and "
        "checks (residual, redundancy, n, alternatives' margins) plus a bound of the mirror's "
        "leg gap, "
        "with no second IK and no sin/cos (derivation/fast.py; EQUATIONS.md, 'Fast "
        "kernel').  Where |sin_angle| < CIRCLE_SWITCH the outputs are not fk_closed's.",
        definitions=o["definitions"], scalar=True, split=False, inline=True,
    )
    return list(hoist_constants(spec, "fk_fast_constants",
                                "The model constants of fk_fast (coefficient-only "
                                "subexpressions), computed once per model."))


def specs() -> list[FunctionSpec]:
    geo = derive_eq8().geometry_coefficients
    coeffs = tuple(geo[s] for s in COEFFICIENT_SYMBOLS)
    cjac = tuple(sp.diff(c, g) for c in coeffs for g in GEOMETRY_SYMBOLS)
    fk = fk_closed_outputs()
    qc = quasi_closed_expressions()
    check = leg_check(rotation())
    gn = gauss_newton_outputs()
    return [
        FunctionSpec(
            "coefficients", (GEOM_IN,),
            (Output("coefficients", coeffs, (7,), "A, B, C, D, E, F, G (m^2)"),),
            "Eq 8 coefficients A-G from the geometry (derived, see EQUATIONS.md).",
        ),
        FunctionSpec(
            "coefficients_jacobian", (GEOM_IN,),
            (Output("jacobian", cjac, (7, 5), "d(A..G)/d(l_b, l_p, l_d, l_k, alpha)"),),
            "Jacobian of A-G with respect to the geometry (for geometry identification).",
        ),
        FunctionSpec(
            "ik", (COEFF_IN, THETA_IN),
            (Output("rho", ik_expressions(), (4,), "leg lengths rho_1..rho_4 (m)"),),
            "Inverse kinematics from the coefficients: eq 8 with its derived per-leg signs.",
        ),
        FunctionSpec(
            "ik_geometry", (GEOM_IN, THETA_IN),
            (Output("rho", geometry_leg_lengths(), (4,), "leg lengths rho_1..rho_4 (m)"),),
            "Inverse kinematics straight from the geometry, eqs 1-7 (no eq 8 reduction).",
        ),
        FunctionSpec(
            "ik_jacobian", (COEFF_IN, THETA_IN),
            (Output("jacobian", tuple(ik_jacobian_expressions()), (4, 3),
                    "d rho_i / d theta_j (m/rad), row i = leg, column j = theta_x, y, z"),),
            "Leg Jacobian d rho / d theta of eq 8.",
        ),
        FunctionSpec(
            "fk_closed", (COEFF_IN, RHO_IN),
            (
                Output("theta", fk["theta"], (3,), "ZYX angles theta_x, theta_y, theta_z (rad)"),
                Output("det", (fk["det"],), (), "det M of eq 14 (dimensionless), basis-free"),
                Output("residual", (fk["residual"],), (),
                       "RMS over the legs of rho - rho(S) for the rotation found (m)"),
                Output("redundancy", (fk["redundancy"],), (),
                       "n . (rho - rho(S)), the fourth-leg consistency residual (m)"),
                Output("branch", (fk["branch"],), (),
                       "0: Cramer's rule on eq 14, 1: circle branch (near det M = 0)"),
                Output("reach", (fk["reach"],), (),
                       "1 - s12^2 - s13^2 = s11^2; < 0 means no real rotation"),
                Output("sin_angle", (fk["sin_angle"],), (),
                       "det M / (|row 1| |row 2|) of eq 14 in (cos phi, sin phi)"),
                Output("circle_disc", (fk["circle_disc"],), (),
                       "circle branch: 1 - |p|^2, < 0 means the row misses |x| = 1 (1 for Cramer)"),
                Output("circle_margin", (fk["circle_margin"],), (),
                       "circle branch: gap (m of leg length) between the other-row residuals of "
                       "its two candidates; below a few sigma the branch is ambiguous "
                       "(1 for Cramer)"),
                Output("null", fk["null"], (4,),
                       "unit left-null vector n of d rho / d theta at the pose found "
                       "(redundancy = n . (rho - rho(S)); a bias b on leg k moves it by n_k b)"),
                Output("alt_margin", fk["alt_margin"], (2,),
                       "for each row of eq 14, the other row's residual (m of leg length) at "
                       "the row's second intersection with |x| = 1 (the alternative pose; NaN "
                       "where the row misses the circle)"),
            ),
            "Exact closed-form forward kinematics from all four legs "
            "(EQUATIONS.md, 'Closed form').",
            scalar=True,  # fk_closed_scalar: Shoulder.fk's single-sample numpy path
        ),
        FunctionSpec(
            "fk_alternatives", (COEFF_IN, RHO_IN),
            (Output("theta", fk["alt_theta"], (2, 3),
                    "ZYX angles (rad) of the alternative pose of each row of eq 14"),),
            "The two alternative poses of the closed form (see fk_closed's alt_margin): each "
            "row's second intersection with the unit circle, for the ambiguity check.",
        ),
        *(FunctionSpec(
            f"fk_alternative_{k}", (COEFF_IN, RHO_IN),
            (Output("theta", fk["alt_theta"][3 * k:3 * k + 3], (3,),
                    f"ZYX angles (rad) of the alternative pose of row {k} of eq 14"),),
            f"fk_alternatives' row {k} alone (its own CSE): the runtime needs only the rows "
            "whose alt_margin passes the screen, rarely both.",
        ) for k in (0, 1)),
        FunctionSpec(
            "leg_check", (COEFF_IN, RHO_IN, THETA_IN),
            (Output("residual", (check[1],), (), "RMS over the legs of rho - ik(theta) (m)"),
             Output("redundancy", (check[2],), (),
                    "n . (rho - ik(theta)), the fourth-leg consistency residual (m)"),
             Output("leg_residuals", check[0], (4,), "rho - ik(theta) per leg (m)"),
             Output("null", check[3], (4,),
                    "unit left-null vector n of d rho / d theta at theta (the redundancy "
                    "direction; a bias b on leg k moves the redundancy by n_k b)")),
            "How well a pose explains the legs: the residuals and their redundancy component.",
        ),
        FunctionSpec(
            "gauss_newton_step", (COEFF_IN, RHO_IN, THETA_IN),
            (Output("step", gn["step"], (3,),
                    "(J^T J)^-1 J^T (rho - ik(theta)), J = d rho / d theta (rad)"),),
            "One Gauss-Newton step on the four legs (forward.refine, the C polish): the "
            "normal equations in closed form, ik and its Jacobian from one set of sin/cos.",
            definitions=tuple(gn["definitions"]),
        ),
        FunctionSpec(
            "leg_check_jacobian", (COEFF_IN, RHO_IN, THETA_IN),
            (Output("residual", (check[1],), (), "RMS over the legs of rho - ik(theta) (m)"),
             Output("redundancy", (check[2],), (),
                    "n . (rho - ik(theta)), the fourth-leg consistency residual (m)"),
             Output("null", check[3], (4,),
                    "unit left-null vector n of d rho / d theta at theta (as leg_check)"),
             Output("jacobian", tuple(ik_jacobian_expressions()), (4, 3),
                    "d rho_i / d theta_j (m/rad) at theta, as ik_jacobian")),
            "leg_check's residual, redundancy and null with the leg Jacobian at the same pose, "
            "from one set of sin/cos: the check of a polished pose and the Cramer-Rao metric "
            "there.",
        ),
        FunctionSpec(
            "fk_jacobian", (COEFF_IN, RHO_IN),
            (Output("jacobian", tuple(fk_jacobian_expressions()), (3, 4),
                    "d theta_i / d rho_j (rad/m), row i = theta_x, y, z, column j = leg"),),
            "Jacobian of the closed-form map fk_closed (same branch rule).",
        ),
        FunctionSpec(
            "quasi_closed_terms", (COEFF_IN, RHO_IN),
            (Output("terms", qc["terms"], (6,),
                    "s12, s13 (eq 12), alpha, beta, gamma, eta (eq 15)"),),
            "The closed-form part of the paper's quasi-closed method (eqs 12 and 15).",
            c=False,
        ),
        FunctionSpec(
            "eq16_residuals", (COEFF_IN, RHO_IN, ("unknowns", (s32, s33), "s32, s33")),
            (Output("residuals", qc["residuals"], (3,),
                    "eq 16 first and second conic (eqs 9, 10) and eq 11, all = 0 at a solution"),
             Output("jacobian", qc["jacobian"], (3, 2), "d residuals / d (s32, s33)")),
            "The paper's two-equation system in (s32, s33) (eq 16) and the orthogonality "
            "constraint (eq 11).",
            c=False,
        ),
        FunctionSpec(
            "quasi_closed_theta", (COEFF_IN, RHO_IN, ("unknowns", (s32, s33), "s32, s33")),
            (Output("theta", qc["theta"], (3,),
                    "ZYX angles (rad) from columns 2, 3 of S (eqs 12, 14) and "
                    "col1 = col2 x col3"),),
            "Angles from the quasi-closed method's (s32, s33).",
            c=False,
        ),
        *fast_specs(),  # the lean closed form (derivation/fast.py)
        *statics_specs(),
        *legmodel_specs(),  # the general leg model (derivation/legmodel.py)
        *general_fk_specs(),  # its fast FK kernels (derivation/general_fk.py)
        *three_leg_specs(),
        *dynamics_specs(),  # kinetics: equations of motion (derivation/dynamics.py)
        *legmodel_three_specs(),  # the general model's three-leg step (legmodel_three.py)
    ]
