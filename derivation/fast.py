"""The closed form's common (Cramer) branch, lean: fk_closed's checks at a fraction of its cost
(issue 12).

The same pose and the same check values as ``fk_closed`` where ``|sin_angle| >=
CIRCLE_SWITCH`` (every sample of the paper geometry within +-30 deg), written so the
per-sample work is a few square roots, divisions and products:

* Eq 14's matrix is ``M = M' / tau`` with ``tau = sqrt(1 - s12^2)`` and ``M'`` polynomial in
  (s11, s12, s13): ``e1 = e1' / tau``, ``e2 = (-s13, 0, s11) / tau``.  Cramer's rule gives
  ``x = tau u / det M'`` with ``u = adj(M') b``; its direction is ``sign(det M') u / |u|``, so
  the rows of S are ``k (u0 e1' + u1 e2')`` etc. with one scale ``k = sign(det M') / (tau |u|)``
  and ``1 / |x| = k det M'``.
* The residual needs no second IK: the rotation found reproduces eq 12 exactly and both rows
  of eq 14 with right-hand side ``b / |x|``; solving eq 8's linear system for those values
  (:func:`reduced_leg_squares`) gives ``rho_i^2 - rho_hat_i^2 = (1 - 1/|x|) (A - (rho_j^2 +
  rho_k^2) / 2)`` over the pair (j, k) of legs that share leg i's platform point.
* The left-null vector n is leg_check's (minors of d rho^2 / dw at S), times 2 rho_hat.
* The mirror (-theta_x, -theta_y, theta_z) flips the signs of s13, s23, s32 and keeps s12,
  s22, s33 (:func:`mirror_signs`), so its squared legs are eq 8 on the flipped entries: no
  sin/cos; its screen takes a lower bound of the leg gap, with no square root.
* The alternatives are ``closed_form.row_alternatives`` on ``M' / tau``.

Every coefficient-only subexpression is hoisted by the code generator into a constants
vector computed once per model (``fk_fast_constants``), so the per-sample kernel
``fk_fast`` has no division by a constant.  The angles are returned as atan2 arguments:
the runtime computes them in a pass of their own (vector libm in C).
"""

from __future__ import annotations

from functools import cache

import sympy as sp

from .closed_form import circle_row, cross, eq14_matrix, row_alternatives, theta_from_matrix
from .model import S_ENTRIES, S_INDEX, THETA, rho, rotation
from .reduction import derive_eq8, derive_linear_solution

#: The squared leg lengths q_i = rho_i^2 as symbols while deriving.
Q = sp.symbols("q_1:5", positive=True)


def _in_q(expr):
    out = sp.expand(expr).xreplace({r**2: q for r, q in zip(rho, Q, strict=True)})
    if out.free_symbols & set(rho):
        raise AssertionError(f"not a function of the squared leg lengths: {expr}")
    return out


@cache
def mirror_signs() -> tuple:
    """+1 / -1 per entry of S_ENTRIES: S(-theta_x, -theta_y, theta_z) = sign * S(theta)."""
    S, Sm = rotation(), rotation(-THETA[0], -THETA[1], THETA[2])
    out = []
    for i, j in S_INDEX:
        if sp.simplify(Sm[i, j] - S[i, j]) == 0:
            out.append(1)
        elif sp.simplify(Sm[i, j] + S[i, j]) == 0:
            out.append(-1)
        else:
            raise AssertionError(f"mirror entry s{i + 1}{j + 1} is not +-s{i + 1}{j + 1}")
    return tuple(out)


@cache
def reduced_leg_squares() -> tuple:
    """(iota, dq): rho_i^2 - rho_hat_i^2 (m^2) for the rotation that satisfies eq 12 exactly
    and eq 14 with right-hand side iota * (alpha, eta), solved from eq 8's linear system
    (:func:`reduction.derive_linear_solution`); dq is in Q (the squared legs) and A."""
    lin = derive_linear_solution()
    iota = sp.Symbol("iota", positive=True)
    q_hat = sp.symbols("qhat_1:5", positive=True)
    back = {r: sp.sqrt(q) for r, q in zip(rho, Q, strict=True)}
    hat = {r: sp.sqrt(q) for r, q in zip(rho, q_hat, strict=True)}
    eqs = [sp.Eq(e.subs(hat), f * e.subs(back)) for e, f in
           ((lin.s12, 1), (lin.s13, 1), (lin.alpha, iota), (lin.eta, iota))]
    sol = sp.solve(eqs, q_hat, dict=True)
    if len(sol) != 1:
        raise AssertionError("eq 8 does not fix the squared legs of the rotation")
    dq = tuple(sp.factor(q - sol[0][qh]) for q, qh in zip(Q, q_hat, strict=True))
    return iota, dq


@cache
def fast_outputs() -> dict:
    """The lean kernel: placeholder definitions (in Q... and earlier placeholders) and its
    outputs, keyed like FunctionSpec fields (see :func:`fast_spec_parts`)."""
    from .symmetric import null_minors

    lin = derive_linear_solution()
    eq8 = derive_eq8()
    defs: list = []

    def let(name, expr, **assume):
        sym = sp.Symbol(name, real=True, **assume)
        defs.append((sym, expr))
        return sym

    q = [let(f"q{i + 1}", r**2, positive=True) for i, r in enumerate(rho)]
    to_q = dict(zip(Q, q, strict=True))
    s12, s13, alpha, eta = (let(name, sp.factor(_in_q(e)).xreplace(to_q)) for name, e in
                            (("S12", lin.s12), ("S13", lin.s13), ("alpha", lin.alpha),
                             ("eta", lin.eta)))
    b = sp.Matrix([alpha, eta])
    reach = 1 - s12**2 - s13**2
    s11 = let("S11", sp.sqrt(reach), nonnegative=True)
    # (not declared positive: SymPy would split sqrt(tau2 x) into two roots)
    tau2 = let("tau2", 1 - s12**2)
    r1 = sp.Matrix([s11, s12, s13])
    # e1, e2 of closed_form with the common factor 1 / tau taken out
    e1 = (sp.Matrix([0, 1, 0]) - s12 * r1) / sp.sqrt(1 - s12**2)
    e2 = cross(r1, e1)
    e1p, e2p = (sp.simplify(v * sp.sqrt(1 - s12**2)).xreplace({1 - s12**2: tau2})
                for v in (e1, e2))
    Mp = eq14_matrix(e1p, e2p, lin.beta, lin.gamma)
    Mp = sp.Matrix(2, 2, [let(f"m{i}{j}", Mp[i, j]) for i in range(2) for j in range(2)])
    det = let("det", Mp[0, 0] * Mp[1, 1] - Mp[0, 1] * Mp[1, 0])
    u = Mp.adjugate() * b
    u = [let("u0", u[0]), let("u1", u[1])]
    sg = let("sg", sp.sign(det))
    usq = let("usq", u[0] ** 2 + u[1] ** 2)  # a placeholder: one root of tau2 usq, not two
    k = let("k", sg / sp.sqrt(tau2 * usq))
    # rows of S: r2 = c e1 + s e2, r3 = c e2 - s e1 with (c, s) / tau = k u
    r2 = u[0] * e1p + u[1] * e2p
    r3 = u[0] * e2p - u[1] * e1p
    S = sp.Matrix([list(r1), [let(f"S2{j + 1}", k * r2[j]) for j in range(3)],
                   [let(f"S3{j + 1}", k * r3[j]) for j in range(3)]])
    atan2_args = tuple(a for th in theta_from_matrix(S) for a in th.args)
    # residual: rho_i^2 - rho_hat_i^2 from (1 - 1/|x|), no second IK
    iota, dq = reduced_leg_squares()
    inv_norm = let("inv_norm", k * det)  # 1 / |x|
    dq = [let(f"dq{i + 1}", e.xreplace(to_q).xreplace({iota: inv_norm}))
          for i, e in enumerate(dq)]
    rho_hat = [let(f"rho_hat{i + 1}", sp.sqrt(qq - d)) for i, (qq, d) in
               enumerate(zip(q, dq, strict=True))]
    res = [let(f"r{i + 1}", r - rh) for i, (r, rh) in enumerate(zip(rho, rho_hat, strict=True))]
    # the left-null vector at S: leg_check's minors, through eq 8's sign combinations
    P, Jq, _ = null_minors()
    H, X = sign_combinations()
    at_S = {P[i, j]: S[i, j] for i in range(3) for j in range(3)}
    X = X.xreplace(at_S)
    X = sp.Matrix(4, 3, [let(f"h{i}{j}", X[i, j]) if X[i, j] != 0 else 0
                         for i in range(4) for j in range(3)])
    v = [let(f"v{i}", e) for i, e in enumerate(_minors(X))]
    m = H.T * sp.Matrix(v) / H.det()
    n = [let(f"n{i + 1}", 2 * rh * mi) for i, (rh, mi) in enumerate(zip(rho_hat, m, strict=True))]
    inv_n = let("inv_n", 1 / sp.sqrt(sum(e**2 for e in n)))
    redundancy = inv_n * sum(e * r for e, r in zip(n, res, strict=True))
    residual = sp.sqrt(sum(r**2 for r in res)) / 2  # the RMS over the four legs
    # the mirror's legs: eq 8 on the flipped entries.  Its screen needs a lower bound of
    # |rho - rho'|^2 only: (rho_i - rho'_i)^2 = d_i^2 / (rho_i + rho'_i)^2 with d_i = rho_i^2 -
    # rho'_i^2 and (rho_i + rho'_i)^2 <= 2 (rho_i^2 + rho'_i^2) (no square root; tight where
    # the mirror is close, rho' ~ rho; no max over the legs either: a select that GCC does
    # not vectorise at baseline x86-64)
    signs = mirror_signs()
    entries = {e: S[i, j] for e, (i, j) in zip(S_ENTRIES, S_INDEX, strict=True)}
    flipped = {e: sign * entries[e] for e, sign in zip(S_ENTRIES, signs, strict=True)}
    mirror_q = [let(f"mirror_q{i + 1}", red.xreplace(flipped))
                for i, red in enumerate(eq8.reduced)]
    d = [let(f"mirror_d{i + 1}", qq - mq) for i, (qq, mq) in enumerate(zip(q, mirror_q,
                                                                            strict=True))]
    mirror_bound = sum(e**2 / (2 * (qq + mq))
                       for e, qq, mq in zip(d, q, mirror_q, strict=True))
    # the alternatives of the rows of eq 14: M x = b is M' x = tau b (one scale less), so the
    # other row's residual is tau times fk_closed's: 1 / (tau scale) = ts sqrt(sum q) / scale
    tau = sp.sqrt(tau2)
    b_rho = sp.Matrix([lin.alpha, lin.eta])
    sumq = let("sumq", sum(q))
    ts = let("ts", 1 / sp.sqrt(tau2 * sumq))
    nn = [let(f"nn{row}", Mp[row, 0] ** 2 + Mp[row, 1] ** 2) for row in (0, 1)]
    inv_norms = let("inv_norms", 1 / (nn[0] * nn[1]))
    inv_scale = []
    for row in (0, 1):
        scale = _in_q(circle_row(Mp, tau * b, row, b_rho).scale ** 2)
        ratio = sp.simplify(sp.sqrt(sum(Q) / scale))
        if ratio.free_symbols & set(Q):
            raise AssertionError(f"the scale of row {row} is not a multiple of |rho|")
        inv_scale.append(ts * ratio)
    _, alt_margin = row_alternatives(Mp, tau * b, (sg * u[0], sg * u[1]), b_rho=b_rho,
                                     inv_scale=inv_scale,
                                     inv_nn=(nn[1] * inv_norms, nn[0] * inv_norms))
    return {
        "definitions": tuple(defs),
        "atan2": atan2_args,
        "residual": residual,
        "redundancy": redundancy,
        "null": tuple(v * inv_n for v in n),
        "reach": reach,
        "sin_angle": det * sp.sqrt(inv_norms),
        "alt_margin": tuple(alt_margin),
        "mirror_bound": mirror_bound,
    }



def _minors(X):
    """Signed 3 x 3 minors of a 4 x 3 matrix: its left-null vector (generalised cross)."""
    return [(-1) ** i * X.extract([k for k in range(4) if k != i], [0, 1, 2]).det()
            for i in range(4)]


@cache
def sign_combinations() -> tuple:
    """(H, H Jq): H, 4 x 4 with orthogonal rows, the distinct sign columns of eq 8's table
    (each combination of the squared legs isolates one or two coefficients, as eqs 12 and
    15 do), and H Jq, whose rows are sparse.  The left-null vector of Jq is
    H^T minors(H Jq) / det H (checked against the minors of Jq itself)."""
    from .symmetric import null_minors

    cols = []
    for col in zip(*derive_eq8().signs, strict=True):
        col = col if col[0] > 0 else tuple(-c for c in col)
        if col not in cols:
            cols.append(col)
    H = sp.Matrix(cols)
    if H.shape != (4, 4) or H * H.T != 4 * sp.eye(4):
        raise AssertionError(f"eq 8's sign columns are not four orthogonal combinations: {H}")
    _, Jq, m = null_minors()
    X = (H * Jq).applyfunc(sp.expand)
    check = H.T * sp.Matrix(_minors(X)) / H.det()
    if any(sp.expand(a - b) != 0 for a, b in zip(check, m, strict=True)):
        raise AssertionError("H^T minors(H Jq) / det H is not the left-null vector of Jq")
    return H, X
