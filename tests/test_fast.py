"""The lean closed-form kernel fk_fast (derivation/fast.py) and the fast paths built on it.

* SymPy substitution oracle: derivation.fast.fast_outputs() evaluated at 40 digits against
  the generated numpy ``fk_fast`` (with ``fk_fast_constants``) and ``fk_fast_scalar``.
* fk_fast = fk_closed on the Cramer branch (|sin_angle| >= CIRCLE_SWITCH), exact and noisy
  legs, +-30 and +-60 deg; the mirror gap = |rho - ik(mirror of fk_closed's theta)|.
* The identities the derivation uses (reduced_leg_squares, mirror_signs), the hoisted
  constants, and no division by a constant in the per-sample kernels (C and numpy).
* C against numpy: the inline kernel through a ctypes shim (tests/c/fk_fast_shim.c) bit for
  bit, ``Shoulder.fk(backend="c")`` against numpy, and the C batch loop's "certainly OK" rule
  against ``fast.screen``'s, sample for sample (which samples reach fk_core).
* The fast path decides like the general path (strategies._general), with every rule of the
  screen exercised alone.
"""

import ast
import ctypes
import inspect
import math
import re
from pathlib import Path

import numpy as np
import pytest
from shoulder_sym.generated import kinematics as gen
from shoulder_sym.generated import schema

from shoulder_sym import Coefficients, Geometry, Shoulder
from shoulder_sym.kinematics import fast, forward, strategies
from shoulder_sym.status import Status

from .cbuild import shared_library

ROOT = Path(__file__).resolve().parents[1]
C = Coefficients.paper().as_tuple()
K = fast.constants(C)
#: fk_fast's outputs flattened per sample: atan2_y (3), atan2_x (3), residual, redundancy,
#: null (4),
#: reach, sin_angle, alt_margin (2), mirror_bound
WIDTH = 17
COLUMNS = {"atan2_y": slice(0, 3), "atan2_x": slice(3, 6), "residual": slice(6, 7),
           "redundancy": slice(7, 8), "null": slice(8, 12), "reach": slice(12, 13),
           "sin_angle": slice(13, 14),
           "alt_margin": slice(14, 16), "mirror_bound": slice(16, 17)}
FLIP = np.array([-1.0, -1.0, 1.0])


def _flat(out, n: int) -> np.ndarray:
    """An FkFast of n samples (or fk_fast_scalar's tuple, n = 1) as (n, WIDTH)."""
    parts = [np.asarray(v, dtype=float).reshape(n, -1) for v in out]
    got = np.concatenate(parts, axis=1)
    assert got.shape == (n, WIDTH)
    return got


def _kernel(rho: np.ndarray, k=K):
    with np.errstate(all="ignore"):
        return gen.fk_fast(*k, *np.ascontiguousarray(rho.T))


def _legs(rng, sh, n, half, sigma):
    th = rng.uniform(-half, half, (n, 3))
    rho = sh.ik(th)
    if sigma:
        rho = rho + rng.normal(0.0, sigma, rho.shape)
    return th, rho


# ---------------------------------------------------------------------------------------
# 1. SymPy substitution oracle

@pytest.fixture(scope="module")
def oracle():
    """20 seeded (coefficients, rho) points and fast_outputs() there at 40 digits:
    (coefficient tuples, rho (20, 4), want (20, WIDTH))."""
    pytest.importorskip("sympy")
    mpmath = pytest.importorskip("mpmath")
    from derivation.fast import fast_outputs
    from derivation.model import COEFFICIENT_SYMBOLS
    from derivation.model import rho as rho_symbols
    from derivation.three_legs import _mp

    def evaluate_chain(definitions, exprs, values, digits):
        """derivation.three_legs.evaluate_chain, with NaN for an output that is not real
        (alt_margin where the row misses the circle: the kernels' NaN)."""
        env = dict(values)
        with mpmath.workdps(digits):
            for sym, expr in definitions:
                env[sym] = _mp(expr, env)
            out = []
            for e in exprs:
                try:
                    out.append(_mp(e, env))
                except TypeError:  # a complex intermediate compared with 0
                    out.append(mpmath.mpf("nan"))
            return out

    o = fast_outputs()
    exprs = []
    for name in COLUMNS:
        # fast_outputs() keeps the atan2 arguments as (y, x) pairs; the kernel splits them
        v = (o["atan2"][0::2] if name == "atan2_y" else o["atan2"][1::2]
             if name == "atan2_x" else o[name])
        exprs += list(v) if isinstance(v, tuple) else [v]
    assert len(exprs) == WIDTH
    other = Shoulder.from_geometry(Geometry(lb=0.09, lp=0.07, ld=0.05, lk=0.03,
                                            alpha=math.radians(45)))
    rng = np.random.default_rng(1201)
    coeffs, rows, want = [], [], []
    for sh in (Shoulder.paper(), other):
        c = sh.coefficient_tuple
        for half, sigma, count in ((math.pi / 6, 0.0, 3), (math.pi / 6, 1e-5, 4),
                                   (math.pi / 3, 1e-4, 3)):
            _, rho = _legs(rng, sh, count, half, sigma)
            for r in rho:
                vals = {s: mpmath.mpf(v) for s, v in zip(COEFFICIENT_SYMBOLS, c, strict=True)}
                vals.update({s: mpmath.mpf(float(v)) for s, v in
                             zip(rho_symbols, r, strict=True)})
                got = evaluate_chain(o["definitions"], exprs, vals, 40)
                coeffs.append(c)
                rows.append(r)
                want.append([float(v) for v in got])
    return coeffs, np.array(rows), np.array(want)


def _oracle_tolerance(want):
    """rtol 1e-12 on every output; residual and redundancy also get an absolute floor of
    2e-16 m: they are differences rho_i - rho_hat_i of ~0.15 m legs, rounded to a few ulp
    (ulp(0.15) = 2.8e-17 m), and on exact legs their true value is ~1e-17 m (the rounding of
    rho itself), so a relative test is meaningless there (measured: 1.3e-16 m absolute,
    relative errors of every other output <= 9e-14)."""
    atol = np.zeros(WIDTH)
    atol[COLUMNS["residual"]] = atol[COLUMNS["redundancy"]] = 2e-16
    return 1e-12 * np.abs(want) + atol


def test_numpy_kernel_matches_the_sympy_oracle(oracle):
    coeffs, rho, want = oracle
    got = np.concatenate([_flat(_kernel(r[None], gen.fk_fast_constants(*c)), 1)
                          for c, r in zip(coeffs, rho, strict=True)])
    assert np.array_equal(np.isnan(got), np.isnan(want))
    assert np.isnan(want).any() and not np.isnan(want[:, :14]).any()
    ratio = np.abs(got - want) / _oracle_tolerance(want)
    assert np.nanmax(ratio) <= 1, np.nanargmax(ratio)


def test_scalar_kernel_matches_the_sympy_oracle_and_numpy_bit_for_bit(oracle):
    coeffs, rho, want = oracle
    for c, r, w in zip(coeffs, rho, want, strict=True):
        k = [float(v) for v in gen.fk_fast_constants(*c)]
        got = _flat(gen.fk_fast_scalar(*k, *(float(v) for v in r)), 1)[0]
        assert np.array_equal(np.isnan(got), np.isnan(w))
        assert np.nanmax(np.abs(got - w) / _oracle_tolerance(w)) <= 1
        assert np.array_equal(got, _flat(_kernel(r[None], k), 1)[0], equal_nan=True)


# ---------------------------------------------------------------------------------------
# 2. fk_fast = fk_closed on the Cramer branch

#: deg -> tolerances over the three noise levels (0, 1e-5, 1e-4 m; 20000 seeded poses each);
#: the measured maxima in the comments.  theta (rad), residual, redundancy (m), null, reach,
#: sin_angle: absolute; alt_margin: |d| <= 1e-9 |alt| + the floor (m); mirror_bound: a lower
#: bound of the mirror's squared leg gap, gap: its smallest ratio to it within 10 screens.
#: +-60 deg is worse conditioned near the Cramer switch (|sin_angle| -> 0.25), and there the
#: reference is the less accurate one: at the worst sample (|sin_angle| = 0.27) the 40-digit
#: oracle puts fk_closed's angles 1.2e-13 rad off and fk_fast's 3.1e-14, fk_closed's
#: residual 8.4e-15 m off and fk_fast's 2.2e-15; the reference mirror gap (the IK of
#: fk_closed's mirrored theta) inherits its theta error.
#: alt_margin: the other row's residual at the row's second intersection is a near-
#: cancellation (~1e-7 m where the row nearly passes through the answer); there both kernels
#: carry ~1e-12 m against the oracle (fk_fast 1.3e-12, fk_closed 3.0e-12 at the worst sample
#: of another seed), far below the ALT_SCREEN sigma = 6e-4 m it is compared with.
#: the per-leg bound is >= 0.98 of the squared gap where the gap is within 10 screens
#: (measured 0.9838 at +-30 deg, 0.9842 at +-60): the screen sends about as many samples to
#: the general path as the exact gap would
GAP_TIGHT = 0.97
CRAMER_TOL = {
    # theta 5.6e-16, res 1.0e-16, red 1.8e-16, null 1.7e-15, reach 3.3e-16, sin 6.7e-16,
    # alt 1.6e-13, gap 5.5e-14
    "30": dict(theta=2e-15, residual=5e-16, redundancy=5e-16, null=5e-15, reach=1e-15,
               sin_angle=2e-15, alt=2e-12, gap=GAP_TIGHT),
    # theta 1.5e-13, res 1.1e-14, red 2.3e-16, null 8.9e-14, reach 6.7e-16, sin 9.8e-14,
    # alt 4.2e-13, gap 2.4e-12
    "60": dict(theta=3e-13, residual=2.5e-14, redundancy=5e-16, null=2e-13, reach=2e-15,
               sin_angle=2e-13, alt=2e-12, gap=GAP_TIGHT),
}
CRAMER_MAX = {}


@pytest.mark.parametrize("sigma", [0.0, 1e-5, 1e-4])
@pytest.mark.parametrize("deg", ["30", "60"])
def test_fast_kernel_is_fk_closed_on_the_cramer_branch(paper, deg, sigma):
    tol = CRAMER_TOL[deg]
    rng = np.random.default_rng(20261214 + int(deg) + int(sigma * 1e6))
    _, rho = _legs(rng, paper, 20000, math.radians(int(deg)), sigma)
    f = _kernel(rho)
    with np.errstate(all="ignore"):
        cl = forward.closed(C, rho)
    # the kernel's own branch test picks exactly fk_closed's Cramer samples
    cramer = np.abs(f.sin_angle) >= schema.CIRCLE_SWITCH
    assert np.array_equal(cramer, cl.branch == 0)
    assert cramer.mean() > (0.999 if deg == "30" else 0.9)
    ok = cramer & forward.rows_all(np.isfinite(cl.theta))
    assert ok.mean() > 0.9
    theta = np.arctan2(f.atan2_y, f.atan2_x)

    def dmax(a, b):
        return float(np.max(np.abs(a[ok] - b[ok])))

    got = {"theta": dmax(theta, cl.theta), "residual": dmax(f.residual, cl.residual),
           "redundancy": dmax(f.redundancy, cl.redundancy), "null": dmax(f.null, cl.null),
           "reach": dmax(f.reach, cl.reach), "sin_angle": dmax(f.sin_angle, cl.sin_angle)}
    a, b = f.alt_margin[ok], cl.alt_margin[ok]
    assert np.array_equal(np.isnan(a), np.isnan(b))  # the same rows miss the circle
    fin = np.isfinite(b)
    got["alt"] = float(np.max(np.abs(a[fin] - b[fin])))
    assert np.all(np.abs(a[fin] - b[fin]) <= 1e-9 * np.abs(b[fin]) + tol["alt"])
    gap2 = np.sum((rho[ok] - paper.ik(cl.theta[ok] * FLIP)) ** 2, axis=-1)
    bound = f.mirror_bound[ok]
    # a lower bound of the mirror's squared leg gap (to rounding), tight where it is small
    assert np.all(bound <= gap2 * (1 + 1e-12) + 1e-30)
    near = gap2 < (10 * schema.MIRROR_SCREEN * 1e-5) ** 2
    got["gap"] = float(np.min(bound[near] / gap2[near])) if near.any() else 1.0
    CRAMER_MAX[(deg, sigma)] = got
    for key, value in got.items():
        assert key in ("alt", "gap") or value <= tol[key], (key, value)
    assert got["gap"] >= tol["gap"], got["gap"]  # the bound's tightness near the mirror


# ---------------------------------------------------------------------------------------
# 3. The identities of the derivation, the hoisting

@pytest.fixture(scope="module")
def fast_derivation():
    pytest.importorskip("sympy")
    from derivation import fast as dfast

    return dfast


def _numeric_chain(definitions, values: dict, wanted) -> dict:
    """The placeholders ``wanted`` of a definitions chain, in numpy (lambdified one by
    one), at ``values`` (symbol -> array)."""
    import sympy as sp

    env = dict(values)
    for sym, expr in definitions:
        args = sorted(expr.free_symbols, key=lambda s: s.name)
        with np.errstate(all="ignore"):
            env[sym] = sp.lambdify(args, expr, "numpy")(*(env[a] for a in args))
        if all(w in env for w in wanted):
            break
    return {w: env[w] for w in wanted}


def test_reduced_leg_squares_against_the_ik_of_the_closed_form(paper, fast_derivation):
    """rho_i^2 - ik_i(theta)^2 at fk_closed's theta (noisy legs, so 1/|x| != 1) equals
    reduced_leg_squares' (1 - 1/|x|)(A - (q_j + q_k)/2), 1/|x| = k det from the chain."""
    import sympy as sp

    from derivation.model import COEFFICIENT_SYMBOLS
    from derivation.model import rho as rho_symbols

    rng = np.random.default_rng(31)
    _, rho = _legs(rng, paper, 2000, math.pi / 6, 1e-4)
    theta = forward.closed(C, rho).theta
    lhs = rho**2 - paper.ik(theta) ** 2
    o = fast_derivation.fast_outputs()
    values = dict(zip(COEFFICIENT_SYMBOLS, C, strict=True))
    values.update(zip(rho_symbols, rho.T, strict=True))
    inv_norm = next(s for s, _ in o["definitions"] if s.name == "inv_norm")
    iota_val = _numeric_chain(o["definitions"], values, [inv_norm])[inv_norm]
    assert np.min(np.abs(1 - iota_val)) > 0  # noisy legs: |x| != 1, the identity has content
    iota, dq = fast_derivation.reduced_leg_squares()
    Q = fast_derivation.Q
    f = sp.lambdify([iota, *Q, *COEFFICIENT_SYMBOLS], list(dq), "numpy")
    rhs = np.stack(f(iota_val, *(rho**2).T, *C), axis=-1)
    # |rho^2 - ik^2| up to 1.2e-4 m^2; both sides round to ~1e-17 m^2 (q ~ 0.02 m^2) plus
    # fk_closed's theta error (~5e-16 rad x 2 rho |J| ~ 1e-17 m^2); measured 1.5e-17 m^2
    assert np.max(np.abs(lhs - rhs)) <= 5e-17
    assert np.max(np.abs(lhs)) > 1e-6


def test_mirror_signs_against_scipy_rotation(fast_derivation):
    """S(-theta_x, -theta_y, theta_z) = sign * S(theta) entry by entry (S_ENTRIES), with S =
    Rz Ry Rx from scipy (intrinsic ZYX); s13, s23, s32 flip, s12, s22, s33 do not."""
    from scipy.spatial.transform import Rotation

    from derivation.model import S_ENTRIES, S_INDEX

    signs = fast_derivation.mirror_signs()
    assert [str(e) for e, s in zip(S_ENTRIES, signs, strict=True) if s < 0] == \
        ["s13", "s23", "s32"]
    th = np.random.default_rng(32).uniform(-math.pi / 3, math.pi / 3, (500, 3))

    def S(t):
        return Rotation.from_euler("ZYX", t[:, ::-1]).as_matrix()

    S0, S1 = S(th), S(th * FLIP)
    rows, cols = zip(*S_INDEX, strict=True)
    assert np.allclose(S1[:, rows, cols], np.array(signs) * S0[:, rows, cols], rtol=0,
                       atol=1e-15)
    # and it is not trivially so: the flipped entries are not ~0
    assert np.min(np.max(np.abs(S0[:, rows, cols]), axis=0)) > 0.3


def test_hoisted_constants_are_the_hoisted_expressions(fast_derivation):
    """fk_fast_constants(A..G) = the coefficient-only subexpressions the generator hoisted,
    evaluated at 40 digits (each one rounding or two: <= 1 ulp; measured 0, every constant
    correctly rounded); the kernel spec reads no coefficient."""
    import mpmath
    import sympy as sp

    from derivation.functions import fast_specs
    from derivation.model import COEFFICIENT_SYMBOLS

    constants, kernel = fast_specs()
    exprs = constants.outputs[0].exprs
    assert len(exprs) == gen.fk_fast_constants(*C).shape[-1]
    got = gen.fk_fast_constants(*C)
    f = sp.lambdify(COEFFICIENT_SYMBOLS, list(exprs), "mpmath")
    with mpmath.workdps(40):
        want = np.array([float(v) for v in f(*(mpmath.mpf(v) for v in C))])
    assert np.all(np.abs(got - want) <= np.spacing(np.abs(want)))
    used = set().union(*(e.free_symbols for _, e in kernel.definitions),
                       *(e.free_symbols for o in kernel.outputs for e in o.exprs))
    assert not used & set(COEFFICIENT_SYMBOLS)


def _c_function_body(text: str, name: str) -> str:
    start = text.index("{", re.search(rf"\b{name}\(", text).start())
    depth = 0
    for i in range(start, len(text)):
        depth += {"{": 1, "}": -1}.get(text[i], 0)
        if depth == 0:
            return text[start + 1:i]
    raise AssertionError(f"unbalanced body of {name}")


_LITERAL = r"\d+(?:\.\d*)?(?:[eE][-+]?\d+)?"


def _group(s: str, j: int, step: int) -> int:
    """The index of the parenthesis that closes (step 1) or opens (step -1) the one at j."""
    depth = 0
    while True:
        depth += {"(": 1, ")": -1}[s[j]] * step if s[j] in "()" else 0
        if depth == 0:
            return j
        j += step


def _operand(s: str, i: int, step: int) -> str:
    """The operand of a '/' next to s[i], to the right (step 1) or left (step -1): a
    parenthesised group, or an identifier / literal / constants[...] read, each with the
    call it names (sqrt(...))."""
    word = set("abcdefghijklmnopqrstuvwxyzABCDEFGHIJKLMNOPQRSTUVWXYZ0123456789_.[]")
    j = i
    while s[j] == " ":
        j += step
    first = j
    if step > 0:
        if s[j] in word:
            while s[j + 1] in word:
                j += 1
            if s[j + 1] == "(":  # a call
                j = _group(s, j + 1, 1)
        else:
            j = _group(s, j, 1)
        return s[first:j + 1]
    if s[j] == ")":
        j = _group(s, j, -1)
    while j - 1 >= 0 and s[j - 1] in word:  # a literal, or the name of a call
        j -= 1
    return s[j:first + 1]


def constant_divisions(body: str) -> list:
    """The divisions in a generated C body whose denominator reads only model constants
    (constants[...], locals defined from them) and numeric literals, except literal /
    literal (folded by the compiler); and every coefficient read c->..."""
    consts = set()
    bad = [m.group(0) for m in re.finditer(r"c->\w+", body)]
    for stmt in body.split(";"):
        m = re.match(r"\s*const double (\w+) = (.*)", stmt, re.S)
        if not m:
            continue
        name, expr = m.groups()
        names = set(re.findall(r"\b[A-Za-z_]\w*\b", expr)) - {"sqrt", "fabs"}
        reads_constants = "constants[" in expr or (names and names <= consts)
        if reads_constants and (names - {"constants"}) <= consts:
            consts.add(name)
        for d in [i for i, ch in enumerate(expr) if ch == "/"]:
            den = _operand(expr, d + 1, 1)
            num = _operand(expr, d - 1, -1)
            den_names = set(re.findall(r"\b[A-Za-z_]\w*\b", den)) - {"sqrt", "fabs"}
            num_names = set(re.findall(r"\b[A-Za-z_]\w*\b", num))
            literal_only = not num_names and not den_names
            if den_names <= consts | {"constants"} and not literal_only:
                bad.append(f"{name}: {num}/{den}")
    return bad


def test_c_kernel_has_no_division_by_a_constant():
    body = _c_function_body((ROOT / "generated" / "shoulder_gen_inline.h").read_text(),
                            "shoulder_gen_fk_fast")
    assert body.count("/") >= 10  # the parser sees the kernel's divisions
    assert constant_divisions(body) == []
    # the checker itself catches what it guards against
    assert constant_divisions("const double k3 = constants[3];\n"
                              "const double x = rho_1/(k3);") == ["x: rho_1/(k3)"]
    assert constant_divisions("const double k3 = constants[3];\nconst double x15 = -k3;\n"
                              "const double x = sqrt(rho_1)*(1.0/(2.0*x15));")
    assert constant_divisions("const double x = rho_1/c->A;")
    assert not constant_divisions("const double x = rho_1*(1.0/2.0);")


def test_numpy_kernel_has_no_division_by_a_constant():
    """The same on the generated numpy fk_fast (its AST): no a / b with b made only of the
    constant arguments k0..k32, locals computed from them and numbers."""
    tree = ast.parse(inspect.getsource(gen.fk_fast))
    fn = tree.body[0]
    consts = {a.arg for a in fn.args.args if re.fullmatch(r"k\d+", a.arg)}
    assert len(consts) == len(K)

    def names(node):
        return {n.id for n in ast.walk(node) if isinstance(n, ast.Name)} - {"numpy"}

    bad = []
    for node in ast.walk(fn):
        if isinstance(node, ast.Assign) and len(node.targets) == 1 and \
                isinstance(node.targets[0], ast.Name) and names(node.value) and \
                names(node.value) <= consts:
            consts.add(node.targets[0].id)
    for node in ast.walk(fn):
        if isinstance(node, ast.BinOp) and isinstance(node.op, ast.Div):
            den = names(node.right)
            if den <= consts and (den or names(node.left)):
                bad.append(ast.unparse(node))
    assert sum(isinstance(n, ast.BinOp) and isinstance(n.op, ast.Div)
               for n in ast.walk(fn)) >= 10
    assert bad == []


# ---------------------------------------------------------------------------------------
# 4. C against numpy

class _Coefficients(ctypes.Structure):
    _fields_ = [(name, ctypes.c_double) for name in "ABCDEFG"]


class _Result(ctypes.Structure):
    _fields_ = [("theta", ctypes.c_double * 3), ("raw_theta", ctypes.c_double * 3),
                ("residual", ctypes.c_double), ("redundancy", ctypes.c_double),
                ("detectable", ctypes.c_double * 4)]


@pytest.fixture(scope="module", params=["vector", "portable"])
def libfast(request, tmp_path_factory):
    """tests/c/fk_fast_shim.c with the library's C sources (flags as setup.py), fk_fast.c
    compiled with its fk_core calls routed through the shim's counter, via ctypes; as the
    extension is built ("vector": libmvec where it exists) and as the portable fallback
    (-DSHOULDER_NO_VECTOR_LIBM: scalar atan2, no clones)."""
    tmp = tmp_path_factory.mktemp(f"fast_{request.param}")
    extra = ["-DSHOULDER_NO_VECTOR_LIBM"] if request.param == "portable" else []
    sources = {"fk_fast": (ROOT / "src/c/fk_fast.c",
                           ["-Dshoulder_internal_fk_core=shim_counting_fk_core",
                            "-Dshoulder_internal_fk_checks=shim_counting_fk_checks"]),
               "kin": (ROOT / "src/c/shoulder_kinematics.c", []),
               "gen": (ROOT / "generated/shoulder_gen.c", []),
               "vlibm": (ROOT / "src/c/vector_libm.c", []),
               "shim": (ROOT / "tests/c/fk_fast_shim.c", [])}
    lib = shared_library(tmp / "libfast.so", sources, *extra)
    lib.shoulder_fk_batch_full.restype = ctypes.c_size_t
    return lib


def _shim_fk_fast(lib, rho: np.ndarray, k=K) -> np.ndarray:
    rho = np.ascontiguousarray(rho, dtype=float)
    out = np.empty((rho.shape[0], WIDTH))
    kk = (ctypes.c_double * len(k))(*k)
    lib.shim_fk_fast(kk, ctypes.c_size_t(rho.shape[0]), rho.ctypes.data_as(ctypes.c_void_p),
                     out.ctypes.data_as(ctypes.c_void_p))
    return out


def _c_batch(lib, rho, sigma, factor=schema.DEFAULT_FACTOR, half_range=math.pi / 6):
    """shoulder_fk_batch_full on the ctypes build: (status, theta, residual, redundancy,
    to_core): to_core (n) marks the samples the blocked loop sent to the full rules, 1
    through fk_core (fk_closed), 2 through fk_checks (the fast kernel's values), else 0."""
    rho = np.ascontiguousarray(rho, dtype=float)
    n = rho.shape[0]
    res = (_Result * n)()
    status = (ctypes.c_int * n)()
    flags = np.zeros(n, dtype=np.uint8)
    ptr = rho.ctypes.data_as(ctypes.c_void_p)
    lib.shim_watch(ptr, ctypes.c_size_t(n), flags.ctypes.data_as(ctypes.c_void_p))
    try:
        lib.shoulder_fk_batch_full(ctypes.byref(_Coefficients(*C)), ctypes.c_size_t(n), ptr,
                                   ctypes.c_double(sigma), ctypes.c_double(factor),
                                   ctypes.c_double(half_range), res, status)
    finally:
        lib.shim_watch(None, ctypes.c_size_t(0), None)
    arr = np.frombuffer(res, dtype=np.float64).reshape(n, 12)
    return (np.array(status, dtype=np.int64), arr[:, 0:3].copy(), arr[:, 6].copy(),
            arr[:, 7].copy(), flags.astype(np.int64))


def test_c_kernel_bit_identical_to_numpy(libfast):
    """Every output of the inline C kernel = the numpy kernel's bits (both branches, bad
    rows included); the atan2 arguments too (no call of atan2 in the kernel)."""
    rng = np.random.default_rng(41)
    sh = Shoulder.paper()
    rows = [_legs(rng, sh, 3000, half, sigma)[1] for half, sigma in
            ((math.pi / 6, 0.0), (math.pi / 6, 1e-5), (math.pi / 3, 1e-4))]
    bad = np.array([[np.nan, 0.15, 0.15, 0.15], [0.15, -0.1, 0.15, 0.15],
                    [0.15, 0.15, np.inf, 0.15], [0.15, 0.15, 0.15, 0.0], [0.3, 0.01, 0.2, 0.1]])
    rho = np.concatenate(rows + [bad])
    got = _shim_fk_fast(libfast, rho)
    want = _flat(_kernel(rho), rho.shape[0])
    assert np.mean(np.abs(want[:, 13]) < schema.CIRCLE_SWITCH) > 0.01  # circle samples too
    assert np.array_equal(got, want, equal_nan=True)
    body = _c_function_body((ROOT / "generated" / "shoulder_gen_inline.h").read_text(),
                            "shoulder_gen_fk_fast")
    assert "atan2(" not in body and "asin(" not in body


def _noisy_sets(sh_half, seed):
    rng = np.random.default_rng(seed)
    out = []
    for half, sigma in ((math.pi / 6, 1e-5), (math.pi / 3, 1e-5), (math.pi / 3, 1e-4)):
        if half <= sh_half.half_range + 1e-12:
            out.append((sigma, _legs(rng, sh_half, 4000, half, sigma)[1]))
    return out


C_NUMPY_MAX = {}


@pytest.mark.parametrize("deg", [30, 60])
def test_c_backend_matches_numpy(deg):
    """Shoulder.fk(backend="c") = numpy: identical statuses.  Samples the fast paths answer
    (numpy fast.screen ok): theta within 4 ulp (C's atan2 pass is glibc's libmvec, numpy's
    arctan2 its own SIMD loop; measured <= 2 ulp), residual, redundancy, detectable bit for
    bit (the same kernel, -ffp-contract=off).  The others (fk_core in C, the general path in
    numpy: polish, candidates): theta within 4e-15 rad (measured 1.2e-15), residual and
    redundancy within 1e-15 relative + 1e-16 m (~ulp of the legs; measured 3.4e-17 m),
    detectable 5e-12 relative (the null vector at a polished pose; measured 1.1e-12)."""
    from shoulder_sym.kinematics import cbackend

    if not cbackend.available():
        pytest.skip("C extension not built")
    sh = Shoulder.paper(half_range=math.radians(deg))
    for sigma, rho in _noisy_sets(sh, 50 + deg):
        a = sh.fk(rho, sigma=sigma)
        b = sh.fk(rho, sigma=sigma, backend="c")
        assert np.array_equal(a.status, b.status)
        ok = a.status == Status.OK
        assert ok.mean() > 0.9
        answered = fast.screen(C, rho, sigma, schema.DEFAULT_FACTOR, sh.half_range).ok
        assert answered.mean() > 0.5
        q, g = ok & answered, ok & ~answered
        ulps = np.abs(a.theta[q] - b.theta[q]) / np.spacing(np.abs(a.theta[q]))
        C_NUMPY_MAX[(deg, sigma, "ulp")] = float(np.max(ulps))
        assert np.max(ulps) <= 4
        for name in ("residual", "redundancy", "detectable"):
            assert np.array_equal(getattr(a, name)[q], getattr(b, name)[q]), name
        assert np.max(np.abs(a.theta[g] - b.theta[g])) <= 4e-15
        for name in ("residual", "redundancy"):
            x, y = getattr(a, name)[g], getattr(b, name)[g]
            C_NUMPY_MAX[(deg, sigma, name)] = float(np.max(np.abs(x - y)))
            assert np.all(np.abs(x - y) <= 1e-15 * np.abs(x) + 1e-16), name
        x, y = a.detectable[g], b.detectable[g]
        assert np.all(np.abs(x - y) <= 5e-12 * np.abs(x))


# ---------------------------------------------------------------------------------------
# 5. The fast path decides exactly like the general path

RULES = ("input", "cramer", "explained", "alt", "mirror", "redundancy", "workspace")


def screen_rules(rho, sigma, factor, half_range) -> dict:
    """Each rule of the fast pass's "certainly OK" mask (fast.py's docstring) on its own,
    True where the rule sends the sample to the general path."""
    f = _kernel(rho)
    with np.errstate(all="ignore"):
        theta = np.arctan2(f.atan2_y, f.atan2_x)
        explained = np.sqrt(np.maximum(4 * f.residual**2 - f.redundancy**2, 0.0))
        return {
            "input": ~forward.rows_all(np.isfinite(rho) & (rho > 0)),
            "cramer": ~((np.abs(f.sin_angle) >= schema.CIRCLE_SWITCH) & (f.reach > 0)),
            "explained": ~(explained <= schema.ACCEPT_FACTOR * sigma),
            "alt": forward.rows_any(f.alt_margin < schema.ALT_SCREEN * sigma),
            "mirror": f.mirror_bound < (schema.MIRROR_SCREEN * sigma) ** 2,
            "redundancy": ~(np.abs(f.redundancy) <= factor * sigma),
            "workspace": ~forward.rows_all(np.abs(theta) <= half_range + schema.WORKSPACE_TOL),
        }


def _batch(paper_like, rng, half, sigma, check_sigma, n):
    """n seeded poses in +-half with noise sigma, plus constructed rows: invalid input, a
    1 mm bias on one leg or 7.5 check_sigma along the null vector (INCONSISTENT), poses near
    theta_x = theta_y = 0 (mirror screen), at and beyond the workspace bound."""
    _, rho = _legs(rng, paper_like, n, half, sigma)
    hr = paper_like.half_range
    special = np.array([[1e-4, -2e-4, 0.3], [3e-5, 1e-5, -0.2],  # the mirror is near
                        [hr + 1e-6, 0.1, -0.1], [0.05, -hr - 2e-7, 0.2],  # at the bound
                        [hr + 0.02, 0.1, 0.0], [0.1, 0.0, -hr - 0.03]])  # beyond it
    extra = paper_like.ik(special) + rng.normal(0.0, sigma, (special.shape[0], 4))
    biased = rho[:8].copy()
    biased[:, 1] += 1e-3
    # 7.5 sigma of inconsistency along the left-null vector at the pose: the closed form's
    # answer moves by ~0.35..1.8 of it, so for some poses only the redundancy test (6
    # sigma) fails, not the explained one (4 sigma); a bias on one leg fails both
    th = rng.uniform(-half, half, (20, 3))
    exact = paper_like.ik(th)
    along = exact + 7.5 * check_sigma * forward.leg_check(C, exact, th).null
    bad = np.array([[np.nan, 0.15, 0.15, 0.15], [0.15, -0.1, 0.15, 0.15],
                    [0.15, 0.15, np.inf, 0.15], [0.15, 0.15, 0.15, 0.0]])
    return np.concatenate([rho, extra, biased, along, bad])


BATCHES = [(30, 0.0, 1e-5), (30, 1e-5, 1e-5), (60, 1e-5, 1e-5), (60, 1e-4, 1e-4)]


@pytest.fixture(scope="module")
def decided():
    """For each batch of BATCHES (pose range deg = workspace, noise, sigma of the checks):
    (shoulder, sigma, rho, the fast path's FKResult, the general path's parts, screen)."""
    out = []
    rng = np.random.default_rng(60)
    for deg, noise, sigma in BATCHES:
        sh = Shoulder.paper(half_range=math.radians(deg))
        rho = _batch(sh, rng, math.radians(deg), noise, sigma, 3000)
        got = sh.fk(rho, sigma=sigma)
        opts = strategies.FKOptions.parse(sigma=sigma)
        general = strategies._general(C, sh.half_range, rho,
                                      strategies.start_poses(None, (rho.shape[0],)), opts)
        sc = fast.screen(C, rho, sigma, opts.factor, sh.half_range)
        out.append((sh, sigma, rho, got, general, sc))
    return out


def test_fast_path_statuses_and_angles_are_the_general_paths(decided):
    for _, _, _, got, general, sc in decided:
        assert np.array_equal(got.status, general[3])
        ok = got.status == Status.OK
        # fk_fast's theta vs fk_closed's (the general path's): measured 1.9e-15 rad here,
        # up to 1.5e-13 near the Cramer switch at +-60 deg (test above)
        assert np.max(np.abs(got.theta[ok] - general[0][ok])) <= 1e-13
        assert np.array_equal(np.isnan(got.theta), np.isnan(general[0]))
        for k, name in ((1, "residual"), (2, "redundancy")):
            x, y = getattr(got, name)[ok], general[k][ok]
            assert np.max(np.abs(x - y)) <= 5e-16, name  # measured 1.5e-16 m
        # the rejected samples are the general path's answers: bit for bit where it starts
        # from fk_closed, and from the fast pass's values (fast.Screened.first) on the
        # Cramer branch: there as above, and the same statuses (first assert)
        rest = np.setdiff1d(np.flatnonzero(~sc.ok), sc.first_index)
        assert np.array_equal(got.theta[rest], general[0][rest], equal_nan=True)
        first = sc.first_index
        assert np.array_equal(np.isnan(got.theta[first]), np.isnan(general[0][first]))
        fin = np.isfinite(general[0][first])
        assert np.max(np.abs(got.theta[first][fin] - general[0][first][fin])) <= 1e-13
        assert first.size > 0 and rest.size > 0
        # every status the constructed rows should produce is there
        seen = set(np.unique(got.status).tolist())
        assert {Status.OK, Status.NON_FINITE, Status.NON_POSITIVE, Status.INCONSISTENT,
                Status.OUT_OF_WORKSPACE} <= seen


def test_screen_answers_most_samples(decided):
    sh, sigma, rho, got, general, sc = decided[0]  # exact legs, +-30 deg
    assert sc.ok[:3000].mean() > 0.95  # measured 0.987 (0.972 with 1e-5 noise)


def test_screen_is_exactly_its_rules_and_each_rule_rejects_alone(decided):
    """fast.screen answers a sample iff it passes every rule of its docstring; each rule is
    the only one failing for some sample of the seeded batches; the general path gives
    those samples the status of the full run, run on them alone too."""
    alone = dict.fromkeys(RULES, 0)
    for sh, sigma, rho, got, _, sc in decided:
        rules = screen_rules(rho, sigma, schema.DEFAULT_FACTOR, sh.half_range)
        any_rule = np.any(np.stack(list(rules.values())), axis=0)
        assert np.array_equal(sc.ok, ~any_rule)
        count = np.sum(np.stack(list(rules.values())), axis=0)
        opts = strategies.FKOptions.parse(sigma=sigma)
        for name, mask in rules.items():
            sel = np.flatnonzero(mask & (count == 1))
            alone[name] += sel.size
            if sel.size:
                part = strategies._general(C, sh.half_range, rho[sel],
                                           strategies.start_poses(None, (sel.size,)), opts)
                assert np.array_equal(part[3], got.status[sel]), name
    # an invalid leg fails the others too (NaN or a far residual): never alone
    assert all(v > 0 for k, v in alone.items() if k != "input"), str(alone)


def test_c_batch_loop_sends_exactly_the_screens_rejects_to_fk_core(libfast, decided):
    """The C "certainly OK" rule (src/c/fk_fast.c) = fast.screen's, sample for sample: the
    samples that reach fk_core are exactly those the numpy screen rejects; and the C
    statuses are numpy's, its answers of the fast samples numpy's (theta <= 4 ulp)."""
    for sh, sigma, rho, got, _, sc in decided:
        status, theta, residual, redundancy, to_core = _c_batch(libfast, rho, sigma,
                                                                half_range=sh.half_range)
        assert np.array_equal(to_core > 0, ~sc.ok)
        # the checks start from the fast kernel's values for exactly the samples numpy
        # starts from its fast pass's (fast.Screened.first_index), from fk_closed otherwise
        assert np.array_equal(np.flatnonzero(to_core == 2), sc.first_index)
        assert 0 < sc.first_index.size < np.sum(~sc.ok)
        assert np.array_equal(status, got.status)
        q = sc.ok
        assert np.all(np.abs(theta[q] - got.theta[q]) <= 4 * np.spacing(np.abs(got.theta[q])))
        assert np.array_equal(residual[q], got.residual[q])
        assert np.array_equal(redundancy[q], got.redundancy[q])
