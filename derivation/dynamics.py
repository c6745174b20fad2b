"""Kinetics of the shoulder: the platform with a rigid load rotating about the fixed centre
of the spherical joint, in the ZYX angles theta (S = Rz Ry Rx, eqs 4-5).

Parameters.  The moving body (platform plus payload) enters only through its inertia
tensor about the rotation centre, I (moving frame, kg m^2, six entries), and its first
moment h = m c about the centre (moving frame, kg m): nine parameters
p = (I_xx, I_xy, I_xz, I_yy, I_yz, I_zz, h_x, h_y, h_z).  The mass m alone never appears:
a rotation about a fixed point moves no translational momentum the legs must supply a
torque for, so torques about that point identify m c but not m (nor c) separately.

Lagrange.  omega_b = E_b(theta) theta_dot is the body (moving-frame) angular velocity,
E_b column j = vee(S^T dS/dtheta_j).  The kinetic energy is K = 1/2 omega_b^T I omega_b
= 1/2 theta_dot^T M(theta) theta_dot with M = E_b^T I E_b, the potential energy
V = -g . (S h) for gravity g (base frame, m/s^2).  Lagrange's equations give the
generalised forces (N m per rad of theta)

    Q = M theta_ddot + c(theta, theta_dot) + G(theta),
    c_i = sum_jk (dM_ij/dtheta_k - 1/2 dM_jk/dtheta_i) theta_dot_j theta_dot_k,
    G_i = dV/dtheta_i.

Torque.  The legs apply a torque T about the centre, base frame (N m).  Its power is
T . omega = T^T E theta_dot (omega = E theta_dot, statics.euler_rate_map), so Q = E^T T
and T = E^-T Q = S E_b^-T Q (E = S E_b).  det E_b = cos(theta_y); the division cancels:
the body torque E_b^-T Q is proved polynomial in the sines and cosines here
(:func:`body_torque`), which the generated code uses.  With the statics' virtual work
(f . rho_dot = T . omega) the leg forces producing T are any f with J_omega^T f = T.

Regressor.  T is linear in p: T = Y(theta, theta_dot, theta_ddot, g) p, Y = dT/dp (3 x 9).
"""

from __future__ import annotations

from functools import cache

import sympy as sp

from .codegen import FunctionSpec, Output
from .model import THETA, rotation

THETA_DOT = sp.symbols("dtheta_x dtheta_y dtheta_z", real=True)
THETA_DDOT = sp.symbols("ddtheta_x ddtheta_y ddtheta_z", real=True)
INERTIA = sp.symbols("I_xx I_xy I_xz I_yy I_yz I_zz", real=True)
FIRST_MOMENT = sp.symbols("h_x h_y h_z", real=True)
LOAD = INERTIA + FIRST_MOMENT
GRAVITY = sp.symbols("g_x g_y g_z", real=True)
TORQUE = sp.symbols("tau_x tau_y tau_z", real=True)

THETA_DOT_IN = ("theta_dot", THETA_DOT, "angle rates d theta / dt (rad/s)")
THETA_DDOT_IN = ("theta_ddot", THETA_DDOT, "angle accelerations d^2 theta / dt^2 (rad/s^2)")
LOAD_IN = ("load", LOAD,
           "inertia about the rotation centre I_xx, I_xy, I_xz, I_yy, I_yz, I_zz (kg m^2) "
           "and first moment h = m c (kg m), both in the moving frame")
GRAVITY_IN = ("gravity", GRAVITY, "gravity acceleration g, base frame (m/s^2)")

# sines and cosines as symbols (the polynomial reduction; the fused C kernel's inputs)
_SC = sp.symbols("sin_x cos_x sin_y cos_y sin_z cos_z", real=True)
TRIG_IN = ("trig", _SC, "sin, cos of theta_x, theta_y, theta_z (in this order)")


def inertia_matrix() -> sp.Matrix:
    xx, xy, xz, yy, yz, zz = INERTIA
    return sp.Matrix([[xx, xy, xz], [xy, yy, yz], [xz, yz, zz]])


def _trig_subs() -> dict:
    sx, cx, sy, cy, sz, cz = _SC
    tx, ty, tz = THETA
    return {sp.sin(tx): sx, sp.cos(tx): cx, sp.sin(ty): sy, sp.cos(ty): cy,
            sp.sin(tz): sz, sp.cos(tz): cz}


def _trig_back() -> dict:
    return {v: k for k, v in _trig_subs().items()}


@cache
def body_rate_map() -> sp.Matrix:
    """E_b(theta), omega_b = E_b theta_dot (moving frame): column j = vee(S^T dS/dtheta_j)
    (each entry reduced modulo sin^2 + cos^2 = 1; AssertionError unless skew)."""
    S = rotation()
    sub, back = _trig_subs(), _trig_back()
    gens = tuple(_SC)
    cols = []
    for t in THETA:
        W = (S.T * sp.diff(S, t)).xreplace(sub)
        W = W.applyfunc(lambda e: _reduce_trig(e, gens).as_expr())
        if W + W.T != sp.zeros(3, 3):
            raise AssertionError("S^T dS/dtheta is not skew-symmetric")
        cols.append([W[2, 1].xreplace(back), W[0, 2].xreplace(back), W[1, 0].xreplace(back)])
    return sp.Matrix(3, 3, lambda i, j: cols[j][i])


@cache
def lagrange_terms() -> dict:
    """{"M": mass matrix (3 x 3, kg m^2), "c": Coriolis/centrifugal (3,), "G": gravity (3,),
    "K": kinetic energy, "V": potential energy} in theta, theta_dot, p, g (Lagrange)."""
    Eb = body_rate_map()
    Ib = inertia_matrix()
    M = (Eb.T * Ib * Eb).applyfunc(sp.expand)
    td = sp.Matrix(THETA_DOT)
    K = sp.expand((td.T * M * td)[0] / 2)
    V = sp.expand(-(sp.Matrix(GRAVITY).T * rotation() * sp.Matrix(FIRST_MOMENT))[0])
    c = []
    for i in range(3):
        ci = 0
        for j in range(3):
            for k in range(3):
                ci += (sp.diff(M[i, j], THETA[k]) - sp.diff(M[j, k], THETA[i]) / 2) \
                    * THETA_DOT[j] * THETA_DOT[k]
        c.append(sp.expand(ci))
    G = [sp.expand(sp.diff(V, t)) for t in THETA]
    return {"M": M, "c": tuple(c), "G": tuple(G), "K": K, "V": V}


def generalized_forces() -> tuple:
    """Q = M theta_ddot + c + G (N m per rad)."""
    t = lagrange_terms()
    M = t["M"]
    return tuple(sum(M[i, j] * THETA_DDOT[j] for j in range(3)) + t["c"][i] + t["G"][i]
                 for i in range(3))


def _reduce_trig(expr, gens):
    """Normal form (a Poly in ``gens``) of a polynomial in the sines/cosines modulo
    s^2 + c^2 = 1 for each angle: every s^2 replaced by 1 - c^2 (the three relations are a
    Groebner basis in lex order with the sines first), so the result is at most linear in
    each sine and unique: zero exactly when the expression vanishes identically."""
    sx, cx, sy, cy, sz, cz = _SC
    basis = [s**2 + c**2 - 1 for s, c in ((sx, cx), (sy, cy), (sz, cz))]
    _, r = sp.reduced(sp.expand(expr), basis, *gens, order="lex")
    return sp.Poly(r, *gens)


@cache
def body_torque() -> tuple:
    """tau_b = E_b^-T Q (moving frame, N m) as polynomials in the sines/cosines (and the
    rates, accelerations, parameters, gravity).

    E_b^-T = adj(E_b)^T / det E_b with det E_b = cos(theta_y): the numerator, reduced
    modulo sin^2 + cos^2 = 1, is proved divisible by cos(theta_y) (AssertionError
    otherwise), so the generated torque has no division.
    """
    Eb = body_rate_map()
    sub = _trig_subs()
    sx, cx, sy, cy, sz, cz = _SC
    gens = (sx, sy, sz, cx, cy, cz) + THETA_DOT + THETA_DDOT + LOAD + GRAVITY
    det = _reduce_trig(Eb.det().xreplace(sub), gens).as_expr()
    if det != cy:
        raise AssertionError(f"det E_b = {det}, expected cos(theta_y)")
    adjT = Eb.adjugate().T.xreplace(sub)
    Q = [q.xreplace(sub) for q in generalized_forces()]
    out = []
    for i in range(3):
        num = _reduce_trig(sum(adjT[i, j] * Q[j] for j in range(3)), gens)
        quo, rem = sp.div(num, sp.Poly(cy, *gens))
        if not rem.is_zero:
            raise AssertionError(f"body torque {i}: numerator not divisible by cos(theta_y)")
        out.append(quo.as_expr())
    return tuple(out)


@cache
def regressor_expressions() -> sp.Matrix:
    """Y = dT/dp (3 x 9), T = S tau_b the base-frame torque: T = Y p."""
    S = rotation()
    back = _trig_back()
    tb = body_torque()
    Yb = sp.Matrix(3, 9, lambda i, k: sp.diff(tb[i], LOAD[k]).xreplace(back))
    return S * Yb


@cache
def torque_expressions() -> tuple:
    """T = S tau_b (base frame, N m), in the angles, rates, accelerations, p and g."""
    back = _trig_back()
    tb = sp.Matrix([sp.collect(t, LOAD).xreplace(back) for t in body_torque()])
    return tuple(rotation() * tb)


def verify_regressor() -> None:
    """T is linear in p (T = Y p exactly) and E^T T = Q (symbolic, after the reduction)."""
    Y = regressor_expressions()
    T = torque_expressions()
    sub = _trig_subs()
    gens = tuple(_SC) + THETA_DOT + THETA_DDOT + LOAD + GRAVITY
    for i in range(3):
        d = sum(Y[i, k] * LOAD[k] for k in range(9)) - T[i]
        if not _reduce_trig(d.xreplace(sub), gens).is_zero:
            raise AssertionError(f"T_{i} != (Y p)_{i}")
    from .statics import euler_rate_map

    E = euler_rate_map()
    Q = generalized_forces()
    for i in range(3):
        d = sum(E[j, i] * T[j] for j in range(3)) - Q[i]
        if not _reduce_trig(sp.expand(d.xreplace(sub)), gens).is_zero:
            raise AssertionError(f"E^T T != Q in row {i}")


def dynamics_specs() -> list[FunctionSpec]:
    """The generated kinetics kernels (numpy and C), appended to ``functions.specs()``."""
    from .statics import angular_jacobian_expressions, null_direction_expressions
    from .symmetric import COEFF_IN, THETA_IN
    from .three_legs import Chain

    verify_regressor()
    t = lagrange_terms()
    Y = regressor_expressions()
    T = torque_expressions()
    # inverse dynamics and the leg forces in one kernel, on the sines and cosines (the C
    # loop computes them in a vector pass of their own): f0 = J (J^T J)^-1 T, the
    # minimum-norm forces (J = d rho / d omega), and the preload direction n
    sub = _trig_subs()
    ch = Chain()
    Jw = [e.xreplace(sub) for e in angular_jacobian_expressions()]
    J = sp.Matrix(4, 3, lambda i, j: ch.let(Jw[3 * i + j]))
    Tp = ch.vec(e.xreplace(sub) for e in T)
    N = J.T * J
    N = sp.Matrix(3, 3, lambda i, j: ch.let(N[min(i, j), max(i, j)]))
    adj = N.adjugate()
    adj = sp.Matrix(3, 3, lambda i, j: ch.let(adj[min(i, j), max(i, j)]))
    inv_det = ch.let(1 / sum(N[0, j] * adj[j, 0] for j in range(3)))
    u = ch.vec(inv_det * sum(adj[i, j] * Tp[j] for j in range(3)) for i in range(3))
    f0 = tuple(sum(J[i, j] * u[j] for j in range(3)) for i in range(4))
    null = tuple(e.xreplace(sub) for e in null_direction_expressions())
    ins = (THETA_IN, THETA_DOT_IN, THETA_DDOT_IN, LOAD_IN, GRAVITY_IN)
    return [
        FunctionSpec(
            "inverse_dynamics", ins,
            (Output("torque", T, (3,),
                    "torque about the rotation centre, base frame, that the legs must apply "
                    "(N m): T = E^-T (M theta_ddot + c + G); leg forces f with "
                    "J_omega^T f = T"),),
            "Inverse dynamics of the platform and a rigid load about the fixed rotation "
            "centre (Lagrange in the ZYX angles; EQUATIONS.md, 'Equations of motion').",
        ),
        FunctionSpec(
            "dynamics_regressor", (THETA_IN, THETA_DOT_IN, THETA_DDOT_IN, GRAVITY_IN),
            (Output("regressor", tuple(Y), (3, 9),
                    "Y = dT/dp (N m per unit of p), row = base-frame torque component, "
                    "column = I_xx, I_xy, I_xz, I_yy, I_yz, I_zz (kg m^2), h_x, h_y, h_z "
                    "(kg m): T = Y p"),),
            "Linear-in-parameters regressor of the inverse dynamics (load identification).",
        ),
        FunctionSpec(
            "dynamics_terms", (THETA_IN, THETA_DOT_IN, LOAD_IN, GRAVITY_IN),
            (Output("mass_matrix", tuple(t["M"]), (3, 3),
                    "M = E_b^T I E_b (kg m^2 per rad^2), symmetric, generalised (theta) "
                    "coordinates"),
             Output("coriolis", t["c"], (3,),
                    "Coriolis and centrifugal generalised forces c(theta, theta_dot) (N m)"),
             Output("gravity_force", t["G"], (3,),
                    "gravity generalised forces G = dV/dtheta (N m)"),
             Output("kinetic", (t["K"],), (), "kinetic energy 1/2 theta_dot^T M theta_dot (J)"),
             Output("potential", (t["V"],), (), "potential energy -g . (S h) (J)")),
            "Lagrange's terms in the ZYX angles: M theta_ddot + c + G = E^T T (forward "
            "dynamics solves this for theta_ddot), and the energies.",
        ),
        FunctionSpec(
            "inverse_dynamics_forces", (COEFF_IN, TRIG_IN, *ins[1:]),
            (Output("torque", Tp, (3,), "base-frame torque about the centre (N m), as "
                    "inverse_dynamics"),
             Output("min_norm", f0, (4,),
                    "minimum-norm leg forces J (J^T J)^-1 T (N, + = push), J = d rho / d omega"),
             Output("direction", null, (4,),
                    "unit preload direction n, J^T n = 0 (as null_direction)")),
            "Inverse dynamics and the leg forces that produce it, in one pass, from the sines "
            "and cosines of the angles (src/c/dynamics.c computes them in a vector pass): "
            "the forces are min_norm + p direction for a preload p (N).",
            definitions=tuple(ch.definitions), inline=True,
        ),
    ]


def equations_section() -> list[str]:
    """The 'Equations of motion' section of generated/EQUATIONS.md."""
    Eb = body_rate_map()
    t = lagrange_terms()
    back = _trig_back()
    Yb = sp.Matrix(3, 9, lambda i, k: sp.factor_terms(
        sp.collect(sp.diff(body_torque()[i], LOAD[k]), THETA_DDOT + GRAVITY).xreplace(back)))
    names = {**{d: f"\\dot\\theta_{ax}" for d, ax in zip(THETA_DOT, "xyz", strict=True)},
             **{d: f"\\ddot\\theta_{ax}" for d, ax in zip(THETA_DDOT, "xyz", strict=True)}}

    def tex(e):
        return sp.latex(e, symbol_names=names)

    p = ", ".join(tex(s) for s in LOAD)
    out = [
        "## Equations of motion (derivation/dynamics.py)", "",
        "The moving body (platform and rigid load) rotates about the fixed centre of the "
        "spherical joint. It enters only through its inertia tensor about the centre $I$ "
        "and its first moment $h = m c$ about the centre, both in the moving frame: the "
        f"nine parameters $p = ({p})$ "
        "(kg m$^2$, kg m). **The mass $m$ alone is not identifiable from torques about a "
        "fixed point**: it appears only in $h = m c$ (and inside $I$), so leg-force data "
        "identify $m c$ but not $m$ and $c$ separately.", "",
        "Body angular velocity $\\omega_b = E_b\\,\\dot\\theta$ (column $j$ of $E_b$: "
        "$\\mathrm{vee}(S^T \\partial S/\\partial\\theta_j)$), base-frame "
        "$\\omega = S\\omega_b = E\\dot\\theta$:", "",
        f"$$E_b = {tex(Eb)}.$$", "",
        "Kinetic energy $K = \\tfrac12 \\dot\\theta^T M \\dot\\theta$ with "
        "$M = E_b^T I E_b$, potential energy $V = -g \\cdot (S h)$ (gravity $g$ in the base "
        "frame). Lagrange's equations, generalised forces:", "",
        "$$Q = M(\\theta)\\ddot\\theta + c(\\theta, \\dot\\theta) + G(\\theta),\\quad "
        "c_i = \\sum_{jk}\\Big(\\frac{\\partial M_{ij}}{\\partial\\theta_k} - \\frac12 "
        "\\frac{\\partial M_{jk}}{\\partial\\theta_i}\\Big)\\dot\\theta_j\\dot\\theta_k,\\quad "
        "G_i = \\frac{\\partial V}{\\partial\\theta_i}.$$", "",
        "Mass matrix (generated `dynamics_terms`, with $c$, $G$, $K$, $V$):", "",
    ]
    for i in range(3):
        for j in range(i, 3):
            out.append(f"$$M_{{{i + 1}{j + 1}}} = {tex(sp.factor_terms(t['M'][i, j]))}$$")
    out += ["", "Gravity generalised force:", ""]
    for i in range(3):
        out.append(f"$$G_{{{i + 1}}} = {tex(sp.collect(t['G'][i], FIRST_MOMENT))}$$")
    out += [
        "", "**Torque computed** (generated `inverse_dynamics`): the torque $T$ about the "
        "rotation centre, in the base frame, that the legs must apply. Its power is "
        "$T\\cdot\\omega = T^T E\\dot\\theta$, so $Q = E^T T$ and "
        "$T = E^{-T} Q = S\\,E_b^{-T} Q$. $\\det E_b = \\cos\\theta_y$, and the derivation "
        "proves the body torque $\\tau_b = E_b^{-T} Q$ polynomial in the sines and cosines "
        "(the numerator, reduced modulo $\\sin^2 + \\cos^2 = 1$, is divisible by "
        "$\\cos\\theta_y$), so the generated code has no division. The leg forces follow "
        "from the statics: $T = J_\\omega^T f$ ($J_\\omega = \\partial\\rho/\\partial\\omega$, "
        "generated `angular_jacobian`; $f$ in N, positive when a leg pushes), "
        "$f = J_\\omega (J_\\omega^T J_\\omega)^{-1} T + p\\,n$ for a preload $p$ "
        "(generated `inverse_dynamics_forces`).", "",
        "Forward dynamics solves $M\\ddot\\theta = E^T T - c - G$.", "",
        "**Regressor** (generated `dynamics_regressor`): $T = Y(\\theta, \\dot\\theta, "
        "\\ddot\\theta, g)\\,p$ with $Y = S\\,Y_b$; the columns of the body-frame regressor "
        "$Y_b$ (rows: body torque components):", "",
    ]
    for k in range(9):
        col = ",\\ ".join(tex(Yb[i, k]) for i in range(3))
        out.append(f"$${tex(LOAD[k])}:\\quad ({col})$$")
    out += ["", "Checked symbolically when generating (`verify_regressor`): $T = Y p$ "
            "exactly and $E^T T = Q$.", ""]
    return out
