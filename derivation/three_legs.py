"""Forward kinematics from three legs: every solution branch in closed form.

Eq 8 reads rho_i^2 = A + sum_r sign * (K_r2 s_r2 +- K_r3 s_r3) over the rows r of S, with
(K_r2, K_r3) = (B, C), (D, E), (F, G).  Writing x, y for columns 2 and 3 of S,

    U_r = K_r2 x_r + K_r3 y_r  (legs 1, 2: the point P1),
    V_r = K_r2 x_r - K_r3 y_r  (legs 3, 4: the point P2),

each leg is one plane: leg 1: A + U1 - U2 - U3, leg 2: A - U1 - U2 - U3,
leg 3: A + V1 - V2 + V3, leg 4: A - V1 - V2 + V3.

**Structured coefficients.** When K_r3 = kappa K_r2 for all three rows (a real geometry:
kappa = l_k / l_d, K_r2 = k_r l_d) the orthonormality of x, y becomes, with u = U / k and
v = V / k row-wise (u = x + kappa y, v = x - kappa y):
|u|^2 = |v|^2 = 1 + kappa^2 (the spheres about the centre) and u . v = 1 - kappa^2 (the fixed
distance |P1 - P2|).  Three legs always contain one full pair, so the pair's point lies on
two planes and a sphere (a line meets a sphere: two mirror candidates) and the other point on
the plane u . v = 1 - kappa^2, the remaining leg's plane and its sphere (two more): at most
four poses, x = (u + v) / 2, y = (u - v) / (2 kappa), column 1 = x cross y.

**General coefficients.** For A..G with different ratios C/B, E/D, G/F (the paper's printed
values differ by 0.5 %) the three legs have up to eight complex solutions and the eliminant
is an irreducible octic (checked with a Groebner basis on rational data): no closed form
exists.  The candidates here are then those of the nearest structured model
(kappa = (C + E + G) / (B + D + F), k_r = the projection of (K_r2, K_r3) on (1, kappa)),
exact when the coefficients are structured; the runtime polishes each by Newton on the real
three legs (generated :func:`step_outputs`) and keeps only what reproduces them.
"""

from __future__ import annotations

from functools import cache

import sympy as sp

from .codegen import Output
from .model import THETA, A, B, C, D, E, F, G, rho
from .reduction import derive_eq8

#: 0-based leg index -> (which point: 0 = P1 / u, 1 = P2 / v, sign vector of the plane).
LEG_PLANES = {0: (0, (1, -1, -1)), 1: (0, (-1, -1, -1)), 2: (1, (1, -1, 1)), 3: (1, (-1, -1, 1))}

#: Candidate order: (first point's sign, second point's sign).
CANDIDATE_SIGNS = ((1, 1), (1, -1), (-1, 1), (-1, -1))


def structured_coefficients():
    """(kappa, (k1, k2, k3)) of the nearest structured model, in A..G; exact (kappa = C/B =
    E/D = G/F, k = (B, D, F)) when the coefficients are structured."""
    kappa = (C + E + G) / (B + D + F)
    rows = ((B, C), (D, E), (F, G))
    k = tuple((k2 + kappa * k3) / (1 + kappa**2) for k2, k3 in rows)
    return kappa, k


class Chain:
    """Intermediate quantities as placeholder symbols p0, p1, ... with their definitions
    (each in the inputs and earlier placeholders), so no SymPy constructor ever sees the
    fully expanded, exponentially large tree; :func:`codegen.cse_chain` prints the chain."""

    def __init__(self):
        self.definitions: list = []

    def let(self, expr) -> sp.Symbol:
        sym = sp.Symbol(f"p{len(self.definitions)}", real=True)
        self.definitions.append((sym, expr))
        return sym

    def vec(self, exprs) -> tuple:
        return tuple(self.let(e) for e in exprs)


def _dot(a, b):
    return sum(ai * bi for ai, bi in zip(a, b, strict=True))


def _cross(a, b):
    return (a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0])


def line_sphere(ch: Chain, n1, h1, n2, h2, r2, clamp: bool):
    """Points w with n1.w = h1, n2.w = h2, |w|^2 = r2: w0 +- root d with w0 the least-norm
    point of the line, d = n1 x n2 and root = sqrt(disc / |d|^2); disc = r2 - |w0|^2 (>= 0:
    real).  ``clamp`` takes max(disc, 0), the real part of a complex pair.

    Returns (w0, d, root, disc) as placeholders."""
    a11, a12, a22 = ch.let(_dot(n1, n1)), ch.let(_dot(n1, n2)), ch.let(_dot(n2, n2))
    g = ch.let(a11 * a22 - a12**2)
    alpha = ch.let((h1 * a22 - h2 * a12) / g)
    beta = ch.let((h2 * a11 - h1 * a12) / g)
    w0 = ch.vec(alpha * p + beta * q for p, q in zip(n1, n2, strict=True))
    d = ch.vec(_cross(n1, n2))
    disc = ch.let(r2 - _dot(w0, w0))
    root = ch.let(sp.sqrt((sp.Max(disc, 0) if clamp else disc) / g))
    return w0, d, root, disc


def atan2_arguments(ch: Chain, x, y):
    """The ZYX angles from columns 2 (x) and 3 (y) of S (column 1 = x cross y, eq 5) as
    (y, x) argument pairs of atan2: theta_x = atan2(s32, s33), theta_y = atan2(-s31,
    hypot(s11, s21)), theta_z = atan2(s21, s11)."""
    s11, s21, s31 = ch.vec(_cross(x, y))
    return ((x[2], y[2]), (-s31, sp.sqrt(s11**2 + s21**2)), (s21, s11))


def theta_from_columns(ch: Chain, x, y):
    """ZYX angles from columns 2 (x) and 3 (y) of S."""
    return tuple(sp.atan2(a, b) for a, b in atan2_arguments(ch, x, y))


def pair_of(excluded: int) -> tuple:
    """(the two legs of the full pair, the remaining single leg), 0-based."""
    pair = (0, 1) if excluded in (2, 3) else (2, 3)
    single = ({0, 1, 2, 3} - set(pair) - {excluded}).pop()
    return pair, single


@cache
def candidates(excluded: int, clamp: bool = True) -> dict:
    """The four candidate poses from the three legs other than ``excluded`` (0-based).

    Returns {"definitions": the placeholder chain, "theta": 4 tuples of 3 angles (rad),
    "atan2": the same angles as 4 tuples of 3 (y, x) atan2 argument pairs, "disc": 4 pairs
    (first point, second point) of discriminants divided by 1 + kappa^2}.
    A candidate is a real pose iff both its discriminants are >= 0.  With ``clamp`` (the
    generated kernel) the square roots take max(disc, 0): a complex candidate then gives the
    real part of its pair, where the two branches merge when the discriminant reaches 0.
    """
    ch = Chain()
    kappa_e, k_e = structured_coefficients()
    kappa = ch.let(kappa_e)
    k = ch.vec(k_e)
    r2 = 1 + kappa**2
    pair, single = pair_of(excluded)

    def plane(leg):
        _, sg = LEG_PLANES[leg]
        return tuple(s * kr for s, kr in zip(sg, k, strict=True)), rho[leg] ** 2 - A

    (n1, h1), (n2, h2) = plane(pair[0]), plane(pair[1])
    w0, d, root1, disc1 = line_sphere(ch, n1, h1, n2, h2, r2, clamp)
    n3, h3 = plane(single)
    first_is_u = LEG_PLANES[pair[0]][0] == 0
    out = {"theta": [], "atan2": [], "disc": []}
    for s1, s2 in CANDIDATE_SIGNS:
        w = ch.vec(a + s1 * root1 * b for a, b in zip(w0, d, strict=True))
        # the other point z: w . z = 1 - kappa^2, n3 . z = h3, |z|^2 = 1 + kappa^2
        z0, dz, root2, disc2 = line_sphere(ch, w, 1 - kappa**2, n3, h3, r2, clamp)
        z = tuple(a + s2 * root2 * b for a, b in zip(z0, dz, strict=True))
        u, v = (w, z) if first_is_u else (z, w)
        x = ch.vec((ui + vi) / 2 for ui, vi in zip(u, v, strict=True))
        y = ch.vec((ui - vi) / (2 * kappa) for ui, vi in zip(u, v, strict=True))
        args = atan2_arguments(ch, x, y)
        out["atan2"].append(args)
        out["theta"].append(tuple(sp.atan2(a, b) for a, b in args))
        out["disc"].append((disc1 / r2, disc2 / r2))
    out["definitions"] = ch.definitions
    return out


@cache
def corrected_legs() -> tuple:
    """Leg lengths (4) of the nearest structured model that match the true model's squared
    legs to first order at a pose theta: rho'_i = sqrt(rho_i^2 - q_i(theta) + q'_i(theta)),
    q the squared legs of eq 8 in A..G and q' those of the structured model
    (:func:`structured_coefficients`).  q - q' is linear in S (0.5 % of the legs' terms for
    the paper's printed A..G); the closed-form candidates at rho' are the true model's
    solutions near theta to first order: a real pair of the true model that is a complex pair
    of the structured one (near a three-leg singularity) becomes a real pair there."""
    from .symmetric import ik_squared

    kappa, k = structured_coefficients()
    q = ik_squared()
    sub = {B: k[0], C: kappa * k[0], D: k[1], E: kappa * k[1], F: k[2], G: kappa * k[2]}
    return tuple(sp.sqrt(rho[i] ** 2 - q[i] + q[i].subs(sub, simultaneous=True))
                 for i in range(4))


def newton_outputs(ik, J, excluded: int) -> dict:
    """Newton on the three legs other than ``excluded`` of the legs ``ik`` (4) with the
    Jacobian ``J`` (4 x 3) at theta: {"definitions": the placeholder chain, "step": J3^-1
    (rho3 - ik3(theta)) (rad), "residual": rho3 - ik3(theta) (m), "spread":
    sqrt(diag (J3^T J3)^-1) (rad/m; sigma * spread is the Cramer-Rao standard deviation of
    each angle from three legs with i.i.d. noise sigma)}, J3^-1 = adj(J3) / det(J3)."""
    ch = Chain()
    keep = [i for i in range(4) if i != excluded]
    J3 = sp.Matrix([[ch.let(J[i, j]) for j in range(3)] for i in keep])
    res = ch.vec(rho[i] - ik[i] for i in keep)
    adj = J3.adjugate()
    adj = sp.Matrix(3, 3, lambda i, j: ch.let(adj[i, j]))
    det = ch.let(sum(J3[0, j] * adj[j, 0] for j in range(3)))
    step = tuple(sum(adj[i, j] * res[j] for j in range(3)) / det for i in range(3))
    spread = tuple(sp.sqrt(sum(adj[i, j] ** 2 for j in range(3)) / det**2) for i in range(3))
    return {"definitions": ch.definitions, "step": step, "residual": res, "spread": spread}


def newton_step_specs(step: dict, legs: str, model: str = "") -> tuple:
    """The Outputs (step, residual, spread) of a :func:`newton_outputs` kernel on the legs
    ``legs`` (e.g. "234"); ``model``: the legs' model in words ("" for eq 8's)."""
    on = f" on the {model}'s three legs" if model else " on the three legs"
    under = f" under the {model}" if model else ""
    return (Output("step", step["step"], (3,),
                   f"Newton step J3^-1 (rho3 - ik3(theta)){on} (rad)"),
            Output("residual", step["residual"], (3,),
                   f"rho - ik(theta) of legs {legs}{under} (m)"),
            Output("spread", step["spread"], (3,),
                   "sqrt(diag (J3^T J3)^-1) (rad/m): sigma * spread is the Cramer-Rao "
                   "standard deviation of each angle from these three legs"))


@cache
def step_outputs(excluded: int) -> dict:
    """:func:`newton_outputs` of the symmetric model's legs (eq 8)."""
    from .symmetric import ik_expressions, ik_jacobian_expressions

    return newton_outputs(ik_expressions(), ik_jacobian_expressions(), excluded)


def evaluate_chain(definitions, exprs, values: dict, digits: int):
    """``exprs`` at ``values`` (symbol -> number) with the chain's placeholders, at ``digits``
    significant digits (mpmath); the high-precision oracle of the tests and the generator."""
    import mpmath

    env = dict(values)
    with mpmath.workdps(digits):
        for sym, expr in definitions:
            env[sym] = _mp(expr, env)
        return [_mp(e, env) for e in exprs]


def _mp(expr, env):
    import mpmath

    args = sorted(expr.free_symbols, key=lambda s: s.name)
    f = sp.lambdify(args, expr, "mpmath")
    return mpmath.mpf(f(*(env[a] for a in args))) if args else mpmath.mpf(sp.N(expr, 60))


def verify_candidates(digits: int = 40) -> None:
    """For structured coefficients (a real geometry) and a few poses: every real candidate
    reproduces the three legs to ``digits - 8`` digits and the true pose is among them, for
    each excluded leg (the derived expressions evaluated at ``digits`` digits, mpmath)."""
    import mpmath

    from .model import COEFFICIENT_SYMBOLS, GEOMETRY_SYMBOLS
    from .symmetric import ik_squared

    geo = derive_eq8().geometry_coefficients
    values = dict(zip(GEOMETRY_SYMBOLS, (sp.Rational(71, 1000), sp.Rational(126, 1000),
                                         sp.Rational(37, 1000), sp.Rational(67, 1000),
                                         sp.pi / 3), strict=True))
    ik2 = sp.lambdify(COEFFICIENT_SYMBOLS + THETA, ik_squared(), "mpmath")
    with mpmath.workdps(digits):
        coeffs = [mpmath.mpf(str(sp.N(geo[s].subs(values), digits + 5)))
                  for s in COEFFICIENT_SYMBOLS]
        tol = mpmath.mpf(10) ** (8 - digits)
        for excluded in range(4):
            cands = candidates(excluded)  # clamped: equal where real
            flat = [e for th in cands["theta"] for e in th] + [e for d in cands["disc"] for e in d]
            for pose in (("0.1", "-0.2", "0.3"), ("-0.4", "0.1", "-0.05"), ("0.5", "0.45", "0.2")):
                pose = [mpmath.mpf(p) for p in pose]
                q = ik2(*coeffs, *pose)
                vals = dict(zip(COEFFICIENT_SYMBOLS, coeffs, strict=True))
                vals.update({r: mpmath.sqrt(qi) for r, qi in zip(rho, q, strict=True)})
                out = evaluate_chain(cands["definitions"], flat, vals, digits)
                found = False
                for j in range(4):
                    th, disc = out[3 * j:3 * j + 3], out[12 + 2 * j:14 + 2 * j]
                    if min(disc) < 0:
                        continue
                    back = ik2(*coeffs, *th)
                    for i in range(4):
                        if i != excluded and abs(back[i] - q[i]) > tol:
                            raise AssertionError(f"three legs without {excluded + 1}: "
                                                 f"candidate {j} misses leg {i + 1}")
                    found |= max(abs(a - b) for a, b in zip(th, pose, strict=True)) < tol
                if not found:
                    raise AssertionError(f"three legs without {excluded + 1}: the true pose "
                                         "is not a candidate")


def eliminant(K, h1: sp.Rational, h2: sp.Rational, h3: sp.Rational) -> sp.Poly:
    """The univariate eliminant of legs 1, 2, 3 for rational row coefficients
    K = ((B, C), (D, E), (F, G)) and plane right-hand sides h_i = rho_i^2 - A: a lex
    Groebner basis of the orthonormality of x, y in (U = t-line of legs 1, 2, V = plane of
    leg 3), its last polynomial in t.  Degree 2 (P1's two candidates) for structured K,
    an irreducible octic for general K (tests/test_derivation.py)."""
    t, v1, v2 = sp.symbols("t v1 v2")
    # legs 1, 2: U1 = (h1 - h2) / 2, U2 + U3 = -(h1 + h2) / 2; leg 3: V1 - V2 + V3 = h3
    u = ((h1 - h2) / 2, -(h1 + h2) / 4 + t, -(h1 + h2) / 4 - t)
    v = (v1, v2, h3 - v1 + v2)
    x = [(u[r] + v[r]) / (2 * K[r][0]) for r in range(3)]
    y = [(u[r] - v[r]) / (2 * K[r][1]) for r in range(3)]
    eqs = [sp.expand(_dot(x, x) - 1), sp.expand(_dot(y, y) - 1), sp.expand(_dot(x, y))]
    basis = sp.groebner(eqs, v1, v2, t, order="lex")
    return sp.Poly(basis.exprs[-1], t)
