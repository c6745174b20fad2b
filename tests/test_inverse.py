"""Inverse kinematics and its Jacobian against independent evaluations."""

import math
import subprocess
import sys

import numpy as np
import pytest
from scipy.spatial.transform import Rotation
from shoulder_sym.generated import kinematics as gen

from shoulder_sym import Coefficients, Geometry, InputError, Shoulder, geometry_from_coefficients

from .conftest import poses


def direct_ik(geometry: Geometry, theta: np.ndarray) -> np.ndarray:
    """Eqs 1-7 evaluated independently: points as vectors, rotation from SciPy."""
    lb, lp, ld, lk, al = geometry.as_tuple()
    sa, ca = math.sin(al), math.cos(al)
    A = np.array([[lb * sa, -lb * ca, 0], [-lb * sa, -lb * ca, 0], [-lb * sa, lb * ca, 0],
                  [lb * sa, lb * ca, 0]])
    P = np.array([[0, -ld, -lk], [0, ld, -lk]])
    # intrinsic-free: S = Rz(tz) Ry(ty) Rx(tx) is the extrinsic "xyz" sequence
    S = Rotation.from_euler("xyz", theta).as_matrix()
    ends = np.einsum("nij,kj->nki", S, P) + np.array([0, 0, lp])
    legs = ends[:, [0, 0, 1, 1], :] - A[None]
    return np.linalg.norm(legs, axis=-1)


@pytest.mark.parametrize("which", ["paper", "other"])
def test_ik_matches_direct_evaluation(rng, which, paper_geometry, other_geometry):
    geom = paper_geometry if which == "paper" else other_geometry
    th = poses(rng, 2000, half=0.9)
    want = direct_ik(geom, th)
    s = Shoulder.from_geometry(geom)
    assert np.max(np.abs(s.ik(th) - want)) <= 1e-13
    got_geo = gen.ik_geometry(*geom.as_tuple(), th[:, 0], th[:, 1], th[:, 2])
    assert np.max(np.abs(got_geo - want)) <= 1e-13


def test_ik_broadcasts_and_scalar_shape(paper, rng):
    th = poses(rng, 24).reshape(2, 3, 4, 3)
    rho = paper.ik(th)
    assert rho.shape == (2, 3, 4, 4)
    assert paper.ik(th[0, 0, 0]).shape == (4,)
    np.testing.assert_array_equal(paper.ik(th[1, 2, 3]), rho[1, 2, 3])
    assert paper.ik([0, 0, 0]).dtype == np.float64


@pytest.mark.parametrize("bad, words", [
    (np.zeros(4), "shape (..., 3)"),
    (np.zeros((5, 2)), "got shape (5, 2)"),
    (["a", "b", "c"], "numeric"),
    ([0.0, np.nan, 0.0], "finite"),
    ([0.0, np.inf, 0.0], "finite"),
    ([1 + 1j, 0, 0], "real"),
    (0.3, "shape (..., 3)"),
])
def test_ik_rejects_bad_input_with_a_named_error(paper, bad, words):
    with pytest.raises(InputError) as e:
        paper.ik(bad)
    assert words in str(e.value)
    assert "theta" in str(e.value)
    assert isinstance(e.value, ValueError)


def test_paper_coefficients_round_trip_through_the_geometry():
    paper = Coefficients.paper()
    sols = geometry_from_coefficients(paper)
    assert len(sols) == 2  # two mirror geometries
    for geom, resid in sols:
        assert abs(math.degrees(geom.alpha) - 60.0) < 0.1
        back = geom.coefficients().as_tuple()
        # the paper prints 4 decimals: every coefficient must agree within 5e-5 m^2
        assert max(abs(a - b) for a, b in zip(back, paper.as_tuple(), strict=True)) <= 5e-5
        assert resid < 2e-3
    a, b = (g for g, _ in sols)
    assert a.lb * a.ld == pytest.approx(b.lb * b.ld, rel=1e-9)
    assert a.lb != pytest.approx(b.lb, rel=1e-3)


def test_geometry_rejects_nonphysical_values():
    from shoulder_sym import GeometryError

    with pytest.raises(GeometryError, match="lb"):
        Geometry(lb=-1, lp=1, ld=1, lk=1, alpha=1)
    with pytest.raises(GeometryError, match="alpha"):
        Geometry(lb=1, lp=1, ld=1, lk=1, alpha=2)
    with pytest.raises(GeometryError, match="G"):
        Coefficients(1, 1, 1, 1, 1, 1, float("nan"))


def test_runtime_imports_and_works_without_sympy():
    code = (
        "import sys; sys.modules['sympy'] = None\n"
        "import shoulder_sym\n"
        "s = shoulder_sym.Shoulder.paper()\n"
        "r = s.ik([0.1, -0.2, 0.3]); f = s.fk(r)\n"
        "assert abs(f.theta - [0.1, -0.2, 0.3]).max() < 1e-12\n"
        "assert 'sympy' not in [m for m in sys.modules if sys.modules[m] is not None]\n"
        "print('ok')\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == "ok"


def test_ik_jacobian_against_central_differences(paper, rng):
    th = poses(rng, 200)
    J = paper.jacobian(th)
    h = 1e-6
    fd = np.stack([(paper.ik(th + h * e) - paper.ik(th - h * e)) / (2 * h)
                   for e in np.eye(3)], axis=-1)
    np.testing.assert_allclose(J, fd, rtol=1e-6, atol=1e-10)


def test_ik_jacobian_against_symbolic_oracle(rng):
    sp = pytest.importorskip("sympy")
    from derivation import model
    from derivation.functions import ik_jacobian_expressions

    c = Coefficients.paper().as_tuple()
    lam = sp.lambdify([model.COEFFICIENT_SYMBOLS, model.THETA],
                      list(ik_jacobian_expressions()), "numpy")
    th = poses(rng, 500)
    want = np.array(lam(c, th.T)).T.reshape(-1, 4, 3)
    np.testing.assert_allclose(Shoulder.paper().jacobian(th), want, rtol=1e-12, atol=1e-15)


def test_crlb_shape_and_symmetry(paper, rng):
    th = poses(rng, 10)
    P = paper.crlb(th, 1e-5)
    assert P.shape == (10, 3, 3)
    np.testing.assert_allclose(P, np.swapaxes(P, -1, -2), rtol=1e-12)
    assert np.all(np.linalg.eigvalsh(P) > 0)
