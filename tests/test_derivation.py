"""The derivation itself: eq 8 and its signs, eqs 12-16, determinism of generated/."""

from pathlib import Path

import numpy as np
import pytest

sp = pytest.importorskip("sympy")

from derivation import model, reduction  # noqa: E402
from derivation.closed_form import derive_closed_form, verify_determinant  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]


def test_eq8_reduced_form_equals_leg_lengths_for_every_rotation():
    reduction.verify_eq8_identity()


def test_sign_table_is_not_the_printed_one_and_matches_the_derivation():
    eq8 = reduction.derive_eq8()
    assert eq8.signs == (
        (1, 1, -1, -1, -1, -1),
        (-1, -1, -1, -1, -1, -1),
        (1, -1, -1, 1, 1, -1),
        (-1, 1, -1, 1, 1, -1),
    )
    assert eq8.signs[0] == reduction.paper_eq8_signs()[0]
    assert eq8.signs != reduction.paper_eq8_signs()


def test_coefficients_in_the_geometry():
    geo = reduction.derive_eq8().geometry_coefficients
    lb, lp, ld, lk, al = model.GEOMETRY_SYMBOLS
    expected = {
        model.A: lb**2 + lp**2 + ld**2 + lk**2,
        model.B: 2 * lb * ld * sp.sin(al), model.C: 2 * lb * lk * sp.sin(al),
        model.D: 2 * lb * ld * sp.cos(al), model.E: 2 * lb * lk * sp.cos(al),
        model.F: 2 * lp * ld, model.G: 2 * lp * lk,
    }
    for k, v in expected.items():
        assert sp.simplify(geo[k] - v) == 0, k


def test_sign_table_reproduces_eqs_12_to_15_exactly():
    reduction.verify_paper_forms()


def test_sign_table_gives_eq12_only_with_legs_1_2_at_p1():
    """Swapping the leg ends (legs 1, 4 at P1) breaks eq 12: the leg numbering matters."""
    S = model.generic_rotation()
    ends = model.moving_points_base(S)
    pts = model.fixed_points()
    swapped = [ends[0], ends[1], ends[0], ends[1]]
    q = [reduction.orthonormal_reduction(sp.expand((e - a).dot(e - a)))
         for e, a in zip(swapped, pts, strict=True)]
    s12_combo = sp.expand(q[0] + q[2] - q[1] - q[3])
    assert sp.Poly(s12_combo, S[0, 1], S[0, 2], S[1, 1], S[1, 2], S[2, 1], S[2, 2]).coeff_monomial(
        S[0, 1]) == 0


def test_eq16_conics_vanish_at_the_true_rotation(rng):
    lin = reduction.derive_linear_solution()
    eq8 = reduction.derive_eq8()
    lengths = map(sp.Rational, ("0.07", "0.12", "0.04", "0.07", "1"))
    vals = dict(zip(model.GEOMETRY_SYMBOLS, lengths, strict=True))
    # 50-digit floats (exact rationals through sin/cos/sqrt take ~30 s for the same check)
    vals = {k: sp.Float(v, 50) for k, v in vals.items()}
    coeffs = {k: v.subs(vals) for k, v in eq8.geometry_coefficients.items()}
    for th in rng.uniform(-0.5, 0.5, (5, 3)):
        S = model.rotation(*(sp.Float(sp.Rational(f"{t:.6f}"), 50) for t in th))
        legs = [sp.sqrt(q.subs(vals)) for q in model.squared_leg_lengths(S)]
        sub = {**coeffs, **dict(zip(model.rho, legs, strict=True)),
               model.s32: S[2, 1], model.s33: S[2, 2]}
        for expr in (*lin.conics, lin.orthogonality):
            assert abs(float(expr.subs(sub).evalf(30))) < 1e-25


def _rotation(tx, ty, tz):
    """S = Rz(tz) Ry(ty) Rx(tx) in numpy, independent of the derivation."""
    cx, sx, cy, sy, cz, sz = np.cos(tx), np.sin(tx), np.cos(ty), np.sin(ty), np.cos(tz), np.sin(tz)
    rx = np.array([[1, 0, 0], [0, cx, -sx], [0, sx, cx]])
    ry = np.array([[cy, 0, sy], [0, 1, 0], [-sy, 0, cy]])
    rz = np.array([[cz, -sz, 0], [sz, cz, 0], [0, 0, 1]])
    return rz @ ry @ rx


def test_determinant_is_basis_free(rng):
    """The closed form's basis-free det M (the hand formula eq14_determinant, as a function
    of the legs through eq 12) against det M built numerically from the rotation itself:
    rows r2 = c e1 + s e2, r3 = c e2 - s e1 in an orthonormal basis (e1, e2 = r1 x e1) of the
    plane orthogonal to the first row r1, turned by a random angle; eq 14's two rows
    s22 - beta s33 and s23 - gamma s32 are linear in (c, s) and their 2x2 determinant must
    not depend on that angle.  Seeded poses in +-0.5 rad, relative agreement 1e-12."""
    verify_determinant()  # symbolic, in derive_closed_form's own basis
    from shoulder_sym import Shoulder

    cf = derive_closed_form()
    pv = reduction.coefficient_values_paper()
    lin = reduction.derive_linear_solution()
    beta, gamma = float(lin.beta.subs(pv)), float(lin.gamma.subs(pv))
    det_of_legs = sp.lambdify(model.rho, cf.det_invariant.subs(pv), "math")
    shoulder = Shoulder.paper()
    for th in rng.uniform(-0.5, 0.5, (20, 3)):
        S = _rotation(*th)
        r1 = S[0]
        u = rng.normal(size=3)
        e1 = u - u.dot(r1) * r1
        e1 /= np.linalg.norm(e1)
        e2 = np.cross(r1, e1)

        def rows(c, s, e1=e1, e2=e2):
            r2, r3 = c * e1 + s * e2, c * e2 - s * e1
            return np.array([r2[1] - beta * r3[2], r2[2] - gamma * r3[1]])

        M = np.column_stack([rows(1.0, 0.0), rows(0.0, 1.0)])
        numeric = np.linalg.det(M)
        formula = det_of_legs(*shoulder.ik(th))
        assert abs(formula - numeric) <= 1e-12 * max(1.0, abs(numeric)), (th, formula, numeric)


# Hash-seed determinism: `make regenerate` writes generated/ under PYTHONHASHSEED=0 and
# `make check-generated` (part of `make test`) regenerates under PYTHONHASHSEED=1 and diffs.


def test_generated_files_have_the_header():
    for p in (ROOT / "generated").iterdir():
        if p.suffix in (".py", ".md", ".c", ".h"):
            text = p.read_text()
            head = text[:400]
            assert "derivation/generate.py" in head or p.name == "__init__.py", p.name
            assert "do not edit" in head.lower(), p.name
            assert "sympy" not in head.lower().replace("sympy derivation", ""), p.name
            assert not any(ch.isdigit() for ch in "".join(
                w for w in head.split() if w.startswith("20") and len(w) == 10)), p.name


def test_numeric_oracle_paths_agree(rng):
    """PyDy-style: the CSE'd generated code, the non-CSE lambdified expression and exact
    SymPy substitution agree."""
    from shoulder_sym.generated import kinematics as gen

    from derivation.functions import ik_expressions

    c = (0.0268, 0.0045, 0.0083, 0.0026, 0.0048, 0.0092, 0.0169)
    exprs = ik_expressions()
    lam = sp.lambdify([model.COEFFICIENT_SYMBOLS, model.THETA], list(exprs), "numpy")
    th = rng.uniform(-0.6, 0.6, (1000, 3))
    want = np.array(lam(c, th.T)).T
    got = gen.ik(*c, th[:, 0], th[:, 1], th[:, 2])
    np.testing.assert_allclose(got, want, rtol=1e-12, atol=0)
    for t in th[:20]:
        sub = {**dict(zip(model.COEFFICIENT_SYMBOLS, map(sp.Float, c), strict=True)),
               **dict(zip(model.THETA, map(sp.Float, t), strict=True))}
        exact = np.array([float(e.evalf(30, subs=sub)) for e in exprs])
        np.testing.assert_allclose(gen.ik(*c, *t), exact, rtol=1e-14, atol=0)


def test_three_leg_eliminant_is_quadratic_only_for_structured_coefficients():
    """Why the three-leg closed form needs C/B = E/D = G/F: then P1 has two candidates (a
    quadratic), for general A-G the eliminant is an irreducible octic (no closed form)."""
    from derivation.three_legs import eliminant

    R = sp.Rational
    h = (R(-1, 10), R(-3, 10), R(1, 5))
    structured = ((R(9, 2), R(17, 2)), (R(3), R(17, 3)), (R(5), R(85, 9)))
    general = ((R(9, 2), R(17, 2)), (R(3), R(5)), (R(7), R(10)))
    assert eliminant(structured, *h).degree() == 2
    octic = eliminant(general, *h)
    assert octic.degree() == 8
    assert len(octic.factor_list()[1]) == 1 and octic.factor_list()[1][0][1] == 1


def test_three_leg_candidate_oracle_can_fail(monkeypatch):
    """verify_candidates (run by the generator, so `make check-generated` shows it passes)
    fails when a leg's plane has a wrong sign."""
    from derivation import three_legs

    monkeypatch.setitem(three_legs.LEG_PLANES, 3, (1, (-1, 1, 1)))
    three_legs.candidates.cache_clear()
    try:
        with pytest.raises(AssertionError, match="three legs without"):
            three_legs.verify_candidates(digits=30)
    finally:
        monkeypatch.undo()
        three_legs.candidates.cache_clear()
