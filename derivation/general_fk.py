"""Forward kinematics of a general leg model with the closed form's speed: the kernels.

A built shoulder's legs read rho_i = |S p_i - a_i| + o_i (derivation/legmodel.py); its
squared form q_i = (rho_i - o_i)^2 = c_i + L_i . vec(S) is linear in the nine entries of S,
but not in eq 8's six with eq 8's structure, so eq 8's closed form does not solve it.  The
route here:

1. **Seed** (``general_fk_seed``): the exact closed form (derivation/fast.py, the Cramer
   branch) of the nearest symmetric model (A-G of :func:`legmodel.nearest_coefficients`)
   on q gives S0.  The model difference, general minus symmetric squared legs,
   ``delta_i(S) = (c_i - A) + sum_jk (L_i,jk - T_i,jk K_jk) s_jk`` is linear in S (T K:
   eq 8's signed coefficients, 0 for s11, s21, s31): the closed form is solved once more
   on ``q - delta(S0)`` (one first-order model correction), giving S1.
2. **Steps** (``general_fk_step``): Gauss-Newton on the four general leg residuals,
   on the rotation matrix itself: with body rates w (dS = S [w]x) the leg Jacobian is
   ``d rho_i / dw = (b_i x p_i)^T / l_i``, ``b_i = S^T a_i``, ``l_i = |S p_i - a_i|``; the
   3x3 normal equations are solved by cofactors and S is updated by the Cayley rotation
   ``R(v) = I + 2 ([v]x + [v]x^2) / (1 + |v|^2)``, ``v = w / 2`` (an exact rotation to
   first order in w, so Gauss-Newton's fixed point and its rate are unchanged): no
   trigonometry, S stays orthonormal to rounding.
3. **Check** (``general_fk_check``): one Newton step - the normal matrix with the legs'
   second derivatives weighted by their residuals, ``H = J^T J - sum_i r_i d^2 l_i/dw^2``,
   so that convergence is quadratic on noisy legs too (Gauss-Newton alone converges
   linearly there, at a rate ~ |r| l'' / (J^T J): measured 2e-4 at 10 um, 2.5e-3 at
   100 um on a 1 mm robot); its size certifies convergence (the runtime's tolerance: the
   error after it is of order its square), the step is applied, and the leg check (RMS
   residual and redundancy n . r of the residual after the step to first order,
   r - J w, n the unit left-null vector of the leg Jacobian, the sign of
   ``legmodel_leg_check``), a lower bound of the mirror pose's leg gap and the atan2
   arguments of the angles come out of the same pass.

Every model-only subexpression is hoisted into a constants vector (codegen.hoist_constants)
computed once per model, as for the symmetric fast kernel.
"""

from __future__ import annotations

from functools import cache

import sympy as sp

from . import legmodel as lm
from .closed_form import theta_from_matrix
from .codegen import FunctionSpec, Output, hoist_constants
from .model import COEFFICIENT_SYMBOLS, S_INDEX, rho, rotation
from .reduction import derive_eq8

#: The rotation matrix S as nine input symbols, row-major (s11, s12, ..., s33).
ROT = tuple(sp.Symbol(f"S{i + 1}{j + 1}", real=True) for i in range(3) for j in range(3))
ROT_IN = ("rotation", ROT, "rotation matrix S (row-major s11, s12, ..., s33), orthonormal")
ROT_NAMES = tuple(f"s{i + 1}{j + 1}" for i in range(3) for j in range(3))
#: F = diag(1, 1, -1): the mirror pose (-theta_x, -theta_y, theta_z) has S' = F S F.
MIRROR = sp.diag(1, 1, -1)


def _mat(entries) -> sp.Matrix:
    return sp.Matrix(3, 3, list(entries))


def model_difference() -> tuple[tuple, tuple]:
    """(constant (4,), linear (4, 9)): delta_i(S) = constant_i + linear_i . vec(S), the
    general squared legs minus the nearest symmetric model's, in the 28 parameters."""
    const, lin = lm.squared_form_coefficients()
    near = dict(zip(COEFFICIENT_SYMBOLS, lm.nearest_coefficients(), strict=True))
    eq8 = derive_eq8()
    cols = [3 * r + c for r, c in S_INDEX]
    dconst = tuple(sp.expand(c - near[COEFFICIENT_SYMBOLS[0]]) for c in const)
    dlin = []
    for i in range(4):
        row = list(lin[i])
        for j, col in enumerate(cols):
            row[col] = row[col] - eq8.signs[i][j] * near[COEFFICIENT_SYMBOLS[j + 1]]
        dlin.append(tuple(sp.expand(e) for e in row))
    return dconst, tuple(dlin)


def _closed_pass(tag: str, q_exprs) -> tuple[list, dict]:
    """The symmetric fast kernel's definitions (derivation/fast.py) with its squared legs
    q_i = ``q_exprs`` and every placeholder renamed ``<name>_<tag>``, and a dict of its
    values by name (placeholders, or expressions for the outputs it has no placeholder
    for).  The leg lengths enter the kernel through q only (checked)."""
    from .fast import fast_outputs

    o = fast_outputs()
    defs = o["definitions"]
    rename = {sym: sp.Symbol(f"{sym.name}_{tag}", **sym.assumptions0) for sym, _ in defs}
    q_names = {f"q{i + 1}": i for i in range(4)}
    out, by_name = [], {}
    for sym, expr in defs:
        new = rename[sym]
        if sym.name in q_names:
            expr = q_exprs[q_names[sym.name]]
        else:
            expr = expr.xreplace(rename)
            if expr.free_symbols & set(rho):
                # the residual and null parts read rho itself: not needed here
                continue
        out.append((new, expr))
        by_name[sym.name] = new
    keep = {s for s, _ in out}
    values = dict(by_name)
    for key in ("reach", "sin_angle"):
        values[key] = o[key].xreplace(rename)
    alt = tuple(a.xreplace(rename) for a in o["alt_margin"])
    if any(a.free_symbols & set(rho) for a in alt):
        raise AssertionError("the alternatives' margins read rho, not q")
    values["alt_margin"] = alt
    for key in ("reach", "sin_angle"):
        if not values[key].free_symbols <= keep | set(COEFFICIENT_SYMBOLS):
            raise AssertionError(f"{key} needs a dropped definition")
    return out, values


def _prune(defs, outputs) -> list:
    """The definitions the outputs need (transitively), in order."""
    need = set().union(*(sp.sympify(e).free_symbols for e in outputs))
    keep = []
    for sym, expr in reversed(defs):
        if sym in need:
            keep.append((sym, expr))
            need |= expr.free_symbols
    return keep[::-1]


@cache
def seed_outputs() -> dict:
    """Closed form, model correction, closed form again (see the module docstring)."""
    near = dict(zip(COEFFICIENT_SYMBOLS, lm.nearest_coefficients(), strict=True))
    q = [(r - o) ** 2 for r, o in zip(rho, lm.OFFSET, strict=True)]
    defs1, v1 = _closed_pass("a", q)
    S0 = sp.Matrix([[v1["S11"], v1["S12"], v1["S13"]],
                    [v1["S21"], v1["S22"], v1["S23"]],
                    [v1["S31"], v1["S32"], v1["S33"]]])
    dconst, dlin = model_difference()
    vecS = list(S0)
    qa = [v1[f"q{i + 1}"] for i in range(4)]
    delta_defs = []
    corrected = []
    for i in range(4):
        d = sp.Symbol(f"delta{i + 1}", real=True)
        delta_defs.append((d, dconst[i] + sum(c * s for c, s in zip(dlin[i], vecS,
                                                                     strict=True))))
        corrected.append(qa[i] - d)
    defs2, v2 = _closed_pass("b", corrected)
    S1 = [v2[f"S{i + 1}{j + 1}"] for i in range(3) for j in range(3)]
    outputs = {"rotation": tuple(S1),
               "q_corrected": tuple(v2[f"q{i + 1}"] for i in range(4)),
               "reach": (v1["reach"], v2["reach"]),
               "sin_angle": (v1["sin_angle"], v2["sin_angle"]),
               "alt_margin": v2["alt_margin"]}
    flat = [e for v in outputs.values() for e in v]
    defs = _prune(defs1 + delta_defs + defs2, flat)
    sub = {k: v for k, v in near.items()}  # A-G in the 28 parameters
    defs = [(s, e.xreplace(sub)) for s, e in defs]
    outputs = {k: tuple(e.xreplace(sub) for e in v) for k, v in outputs.items()}
    return {"definitions": tuple(defs), **outputs}


class _Chain:
    def __init__(self, prefix: str):
        self.prefix, self.definitions = prefix, []

    def let(self, expr, name: str | None = None, **assume):
        sym = sp.Symbol(f"{self.prefix}{name or len(self.definitions)}", real=True, **assume)
        self.definitions.append((sym, expr))
        return sym


def _leg_terms(ch: _Chain, S: sp.Matrix) -> tuple:
    """Per leg at S: b_i = S^T a_i, l_i, k_i = b_i x p_i, residual r_i = rho_i - o_i - l_i,
    J_i = k_i / l_i (d rho_i / dw), b_i and 1 / l_i."""
    ls, ks, rs, Js, bs, ils = [], [], [], [], [], []
    for i in range(4):
        a = sp.Matrix(list(lm.BASE[i]))
        p = sp.Matrix(list(lm.PLATFORM[i]))
        b = sp.Matrix([ch.let(e, f"b{i}{j}") for j, e in enumerate(S.T * a)])
        c = p.dot(p) + a.dot(a)
        ll = ch.let(sp.sqrt(c - 2 * b.dot(p)), f"l{i}", positive=True)
        inv = ch.let(1 / ll, f"il{i}")
        k = b.cross(p)
        kk = [ch.let(e, f"k{i}{j}") for j, e in enumerate(k)]
        r = ch.let(rho[i] - lm.OFFSET[i] - ll, f"r{i}")
        J = [ch.let(e * inv, f"J{i}{j}") for j, e in enumerate(kk)]
        ls.append(ll)
        ks.append(kk)
        rs.append(r)
        Js.append(J)
        bs.append(list(b))
        ils.append(inv)
    return ls, ks, rs, Js, bs, ils


def _symmetric(ch: _Chain, M: sp.Matrix, name: str) -> sp.Matrix:
    """A symmetric 3x3 as six placeholders (the upper triangle)."""
    upper = {(i, j): ch.let(M[i, j], f"{name}{i}{j}") for i in range(3) for j in range(i, 3)}
    return sp.Matrix(3, 3, lambda i, j: upper[min(i, j), max(i, j)])


def _step(ch: _Chain, Js, rs) -> tuple:
    """w = (J^T J)^-1 J^T r by cofactors (symmetric N, its adjugate, one division)."""
    J = sp.Matrix(Js)
    r = sp.Matrix(rs)
    normal = J.T * J
    N = _symmetric(ch, normal, "N")
    g = [ch.let(e, f"g{i}") for i, e in enumerate(J.T * r)]
    adj = _symmetric(ch, N.adjugate(), "adj")
    inv_det = ch.let(1 / sum(N[0, j] * adj[j, 0] for j in range(3)), "inv_det")
    return tuple(ch.let(inv_det * sum(adj[i, j] * g[j] for j in range(3)), f"w{i}")
                 for i in range(3))


def cayley(w) -> sp.Matrix:
    """R(v) = I + 2 ([v]x + [v]x^2) / (1 + |v|^2), v = w / 2: the rotation by about w."""
    v = sp.Matrix(w) / 2
    vx = sp.Matrix([[0, -v[2], v[1]], [v[2], 0, -v[0]], [-v[1], v[0], 0]])
    return sp.eye(3) + 2 * (vx + vx * vx) / (1 + v.dot(v))


def _update(ch: _Chain, S: sp.Matrix, w) -> sp.Matrix:
    v = [ch.let(wi / 2, f"v{i}") for i, wi in enumerate(w)]
    f = ch.let(2 / (1 + sum(e**2 for e in v)), "f")
    vx = sp.Matrix([[0, -v[2], v[1]], [v[2], 0, -v[0]], [-v[1], v[0], 0]])
    R = sp.eye(3) + f * (vx + vx * vx)
    return (S * R).applyfunc(sp.expand)


@cache
def step_outputs() -> dict:
    """One Gauss-Newton step on the rotation: S -> S R(w)."""
    ch = _Chain("_")
    S = _mat(ROT)
    _, _, rs, Js, _, _ = _leg_terms(ch, S)
    w = _step(ch, Js, rs)
    Sn = _update(ch, S, w)
    return {"definitions": tuple(ch.definitions), "rotation": tuple(Sn)}


def _minors(K) -> list:
    return [(-1) ** i * K.extract([k for k in range(4) if k != i], [0, 1, 2]).det()
            for i in range(4)]


def leg_curvature(b, p) -> sp.Matrix:
    """Q (3x3, m^2/rad^2): l^2 = E(w) = |R(w) p - b|^2 = l^2 + 2 k . w + w^T Q w + O(w^3),
    b = S^T a, k = b x p, R(w) = I + [w]x + [w]x^2 / 2 + O(w^3) (exp or the Cayley rotation:
    equal to second order).  Derived from E by differentiation (Q = E_jk / 2) and returned
    in its compact form Q = (b . p) I - (b p^T + p b^T) / 2 (the identity is checked here).
    The leg's second derivative follows: d^2 l / dw^2 = E_jk / (2 l) - J_j J_k / l =
    (Q - J J^T) / l, J = k / l."""
    w = sp.symbols("_w0:3", real=True)
    W = sp.Matrix([[0, -w[2], w[1]], [w[2], 0, -w[0]], [-w[1], w[0], 0]])
    bv, pv = sp.Matrix(b), sp.Matrix(p)
    u = (sp.eye(3) + W + W * W / 2) * pv - bv
    E = u.dot(u)
    zero = dict.fromkeys(w, 0)
    derived = sp.Matrix(3, 3, lambda j, k: sp.diff(E, w[j], w[k]).subs(zero) / 2)
    compact = bv.dot(pv) * sp.eye(3) - (bv * pv.T + pv * bv.T) / 2
    if (derived - compact).applyfunc(sp.expand) != sp.zeros(3, 3):
        raise AssertionError("the legs' curvature Q is not (b . p) I - sym(b p^T)")
    return compact


def _newton_step(ch: _Chain, Js, rs, ils, bs) -> tuple:
    """(w, minors): w = H^-1 J^T r with the full Hessian of |r|^2 / 2,
    H = J^T J - sum_i r_i d^2 l_i / dw^2 = sum_i (1 + c_i) J_i J_i^T - sum_i c_i Q_i,
    c_i = r_i / l_i (:func:`leg_curvature`): Newton, quadratic also with noisy legs, where
    Gauss-Newton is linear at a rate ~ |r| l'' / (J^T J); by cofactors.  minors: H's
    leading principal minors (H_00, H_00 H_11 - H_01^2, det H), all > 0 where H is
    positive definite."""
    J = sp.Matrix(Js)
    r = sp.Matrix(rs)
    H = sp.zeros(3, 3)
    for i in range(4):
        c = ch.let(rs[i] * ils[i], f"c{i}")
        Ji = sp.Matrix(Js[i])
        H += (1 + c) * (Ji * Ji.T) - c * leg_curvature(bs[i], lm.PLATFORM[i])
    N = _symmetric(ch, H, "H")
    g = [ch.let(e, f"g{i}") for i, e in enumerate(J.T * r)]
    adj = _symmetric(ch, N.adjugate(), "adj")
    det = ch.let(sum(N[0, j] * adj[j, 0] for j in range(3)), "det")
    inv_det = ch.let(1 / det, "inv_det")
    w = tuple(ch.let(inv_det * sum(adj[i, j] * g[j] for j in range(3)), f"w{i}")
              for i in range(3))
    return w, (N[0, 0], adj[2, 2], det)


@cache
def check_outputs(newton: bool = False) -> dict:
    """One more step at S, applied (its size certifies convergence), the leg check, the
    mirror's leg-gap bound at S and the atan2 arguments at the updated S.

    newton=False (the polish of candidates): a Gauss-Newton step, the leg check at S.
    newton=True (the fast pass): a Newton step (quadratic: the error after it is of order
    |w|^2, also on noisy legs; trusted only where H is positive definite, the minors out),
    the leg check of the residual after the step to first order, r - J w (the null
    vector at S)."""
    ch = _Chain("_")
    S = _mat(ROT)
    ls, ks, rs, Js, bs, ils = _leg_terms(ch, S)
    minors = ()
    if newton:
        w, minors = _newton_step(ch, Js, rs, ils, bs)
        # to first order: the second-order term |w^T l'' w| / 2 is below 2e-16 m for a
        # certified step (|w_i| <= GENERAL_NEWTON_TOL = 3e-8 rad, |l''| < 0.2 m)
        after = [ch.let(rs[i] - sum(Js[i][j] * w[j] for j in range(3)), f"ra{i}")
                 for i in range(4)]
    else:
        w = _step(ch, Js, rs)
        after = rs
    Sn = _update(ch, S, w)
    Sn = _mat([ch.let(e, f"Sn{k}") for k, e in enumerate(Sn)])
    # left null of J = diag(1/l) K: n_i = l_i m_i, m the signed minors of K (rows k_i);
    # legmodel_leg_check's K has rows p_i x S^T a_i = -k_i: its n = -l (-m) = l m
    K = sp.Matrix(4, 3, lambda i, j: sp.Symbol(f"_KK{i}{j}"))
    m = [e.xreplace({K[i, j]: ks[i][j] for i in range(4) for j in range(3)})
         for e in _minors(K)]
    n = [ch.let(ll * mi, f"n{i}") for i, (ll, mi) in enumerate(zip(ls, m, strict=True))]
    inv_n = ch.let(1 / sp.sqrt(sum(e**2 for e in n)), "inv_n")
    redundancy = inv_n * sum(e * r for e, r in zip(n, after, strict=True))
    residual = sp.sqrt(sum(r**2 for r in after)) / 2
    # the mirror F S F: its squared legs c_i - 2 a_i . (F S F) p_i; a lower bound of its
    # leg gap sum_i (rho_i - rho'_i)^2 >= sum_i d_i^2 / (2 (q_i + q'_i)), d_i = q_i - q'_i
    Sm = MIRROR * S * MIRROR
    bound = 0
    for i in range(4):
        a = sp.Matrix(list(lm.BASE[i]))
        p = sp.Matrix(list(lm.PLATFORM[i]))
        qm = ch.let(p.dot(p) + a.dot(a) - 2 * (a.T * Sm * p)[0, 0], f"qm{i}")
        qr = ch.let((rho[i] - lm.OFFSET[i]) ** 2, f"qr{i}")
        d = ch.let(qr - qm, f"dm{i}")
        bound += d**2 / (2 * (qr + qm))
    atan2_args = tuple(a for th in theta_from_matrix(Sn) for a in th.args)
    return {"definitions": tuple(ch.definitions), "step": w, "atan2": atan2_args,
            "residual": residual, "redundancy": redundancy, "minors": minors,
            "null": tuple(e * inv_n for e in n), "mirror_bound": bound,
            "rotation": tuple(Sn)}


LEGMODEL_GROUP = "legmodel"


def _check_spec(check: dict, name: str, newton: bool) -> FunctionSpec:
    """The FunctionSpec of a check kernel (:func:`check_outputs`)."""
    kind = "Newton" if newton else "Gauss-Newton"
    where = ("after the step to first order (r - J w, r = rho - ik(S))" if newton
             else "at S")
    extra = ((Output("minors", check["minors"], (3,),
                     "leading principal minors of the Newton matrix H (m^2/rad^2, m^4/rad^4, "
                     "m^6/rad^6): all > 0 where H is positive definite (a minimum)"),)
             if newton else ())
    return FunctionSpec(
        name, (lm.MODEL_IN, lm.RHO_IN, ROT_IN),
        (Output("step", check["step"], (3,),
                f"the {kind} step w at S (rad, body rates): its size certifies "
                "convergence"),
         Output("atan2_y", check["atan2"][0::2], (3,),
                "first atan2 arguments of theta_x, theta_y, theta_z at S R(w)"),
         Output("atan2_x", check["atan2"][1::2], (3,), "the second atan2 arguments"),
         Output("residual", (check["residual"],), (),
                f"RMS over the legs of rho - ik {where} (m)"),
         Output("redundancy", (check["redundancy"],), (),
                f"n . (rho - ik) {where}, n the unit left-null vector of the leg Jacobian "
                "at S (m)"),
         Output("null", check["null"], (4,), "the unit left-null vector n at S"),
         Output("mirror_bound", (check["mirror_bound"],), (),
                "a lower bound of |rho - ik(F S F)|^2 (m^2), F = diag(1, 1, -1): the "
                "mirror pose (-theta_x, -theta_y, theta_z)"),
         *extra,
         *(Output(rn, (e,), (), f"entry {rn} of S R(w)")
           for rn, e in zip(ROT_NAMES, check["rotation"], strict=True))),
        (f"A check pass of general-model FK at S: one {kind} step "
         + ("(H = J^T J - sum_i r_i d^2 l_i / dw^2, quadratic on noisy legs too) "
            if newton else "")
         + "(its size certifies convergence), applied; the leg check "
         + ("after it" if newton else "at S")
         + " and the mirror's leg-gap bound at S; the angles' atan2 arguments at S R(w)."),
        definitions=check["definitions"], split=False, inline=True, scalar=True,
    )


def general_fk_specs() -> list[FunctionSpec]:
    """The general FK kernels, each with its per-model constants hoisted."""
    seed = seed_outputs()
    step = step_outputs()
    rot_outs = tuple(Output(name, (e,), (), f"entry {name} of the new S")
                     for name, e in zip(ROT_NAMES, seed["rotation"], strict=True))
    seed_spec = FunctionSpec(
        "general_fk_seed", (lm.MODEL_IN, lm.RHO_IN),
        (*rot_outs,
         Output("q_corrected", seed["q_corrected"], (4,),
                "(rho_i - o_i)^2 - delta_i(S0) (m^2): the corrected squared legs the "
                "second closed form solved"),
         Output("reach", seed["reach"], (2,),
                "1 - s12^2 - s13^2 of the first and second closed form (< 0: no real "
                "rotation)"),
         Output("sin_angle", seed["sin_angle"], (2,),
                "fk_fast's sin_angle of both closed forms (the Cramer branch is fk_closed's "
                "where |sin_angle| >= CIRCLE_SWITCH)"),
         Output("alt_margin", seed["alt_margin"], (2,),
                "fk_fast's alt_margin (m of leg length) of the second closed form")),
        "Seed of general-model FK: the nearest symmetric model's closed form (Cramer "
        "branch) on (rho - o)^2, the model difference delta(S0) (linear in S) subtracted, "
        "and the closed form again (derivation/general_fk.py).",
        definitions=seed["definitions"], split=False, inline=True, scalar=True,
    )
    step_spec = FunctionSpec(
        "general_fk_step", (lm.MODEL_IN, lm.RHO_IN, ROT_IN),
        tuple(Output(name, (e,), (), f"entry {name} of S R(w)")
              for name, e in zip(ROT_NAMES, step["rotation"], strict=True)),
        "One Gauss-Newton step of general-model FK on the rotation matrix: w = (J^T J)^-1 "
        "J^T r with J = d rho / dw (body rates), cofactors; S R(w) with R the Cayley "
        "rotation (no trigonometry).",
        definitions=step["definitions"], split=False, inline=True, scalar=True,
    )
    check_spec = _check_spec(check_outputs(), "general_fk_check", False)
    newton_spec = _check_spec(check_outputs(newton=True), "general_fk_newton", True)
    out = []
    for spec in (seed_spec, step_spec, check_spec, newton_spec):
        out += list(hoist_constants(spec, f"{spec.name}_constants",
                                    f"The model constants of {spec.name}, computed once "
                                    "per model.", group=LEGMODEL_GROUP))
    out.append(FunctionSpec(
        "general_fk_rotation", (lm.THETA_IN,),
        tuple(Output(name, (e,), (), f"entry {name} of S(theta)")
              for name, e in zip(ROT_NAMES, tuple(rotation()), strict=True)),
        "S = Rz(theta_z) Ry(theta_y) Rx(theta_x) (eq 4): a start of the general FK steps.",
    ))
    return out
