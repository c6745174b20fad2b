"""The general leg model: generated code vs SymPy, symmetric case vs Shoulder, FK on
perturbed models, statuses, Jacobians, LegModel validation and JSON."""

import math

import numpy as np
import pytest
from shoulder_sym.generated import kinematics as gen

from shoulder_sym import BackendError, FKError, GeometryError, InputError, Shoulder, Status
from shoulder_sym.kinematics.legshoulder import GeneralLegs
from shoulder_sym.model.legmodel import PARAMETER_NAMES, LegModel, perturbed

from .conftest import HALF, poses

SIGMA = 1e-5


@pytest.fixture(scope="module")
def nominal():
    return LegModel.paper()


def rotation(t):
    """S = Rz Ry Rx (the test's own, independent of the generated code)."""
    cx, sx, cy, sy, cz, sz = (f(a) for a in t for f in (np.cos, np.sin))
    Rx = np.array([[1, 0, 0], [0, cx, -sx], [0, sx, cx]])
    Ry = np.array([[cy, 0, sy], [0, 1, 0], [-sy, 0, cy]])
    Rz = np.array([[cz, -sz, 0], [sz, cz, 0], [0, 0, 1]])
    return Rz @ Ry @ Rx


def test_ik_matches_sympy_oracle_and_direct_formula(nominal):
    import sympy as sp

    from derivation import legmodel as dl
    from derivation.model import THETA

    rng = np.random.default_rng(3)
    model = perturbed(nominal, rng, 2e-3, 1e-3)
    exprs = dl.ik_expressions()
    for t in poses(rng, 3):
        sub = dict(zip(dl.PARAMETERS, model.parameters.tolist(), strict=True))
        sub.update(zip(THETA, t.tolist(), strict=True))
        oracle = np.array([float(sp.N(e.subs(sub), 30)) for e in exprs])
        got = Shoulder.from_legs(model).ik(t)
        direct = np.linalg.norm(rotation(t) @ model.platform.T - model.base.T, axis=0) \
            + model.offset
        assert np.max(np.abs(got - oracle)) <= 1e-15
        assert np.max(np.abs(got - direct)) <= 1e-15


def test_squared_form_is_linear_in_S(nominal):
    rng = np.random.default_rng(4)
    model = perturbed(nominal, rng, 2e-3, 1e-3)
    const, lin = gen.legmodel_squared_form(*model.parameters.tolist())
    sh = Shoulder.from_legs(model)
    for t in poses(rng, 20):
        q = (sh.ik(t) - model.offset) ** 2
        assert np.max(np.abs(const + lin @ rotation(t).ravel() - q)) <= 1e-16


def test_symmetric_model_is_the_paper_model(paper_geometry, other_geometry, rng):
    for geom in (paper_geometry, other_geometry):
        sym = Shoulder.from_geometry(geom)
        gen_ = Shoulder.from_legs(LegModel.from_geometry(geom))
        for got, want in zip(gen_.coefficients.as_tuple(), geom.coefficients().as_tuple(),
                             strict=True):
            assert got == pytest.approx(want, rel=1e-14)
        th = poses(rng, 2000)
        assert np.max(np.abs(gen_.ik(th) - sym.ik(th))) <= 1e-15
        assert np.max(np.abs(gen_.jacobian(th) - sym.jacobian(th))) <= 1e-14
        rho = sym.ik(th)
        a, b = sym.fk(rho), gen_.fk(rho)
        assert np.array_equal(a.status, b.status) and b.ok.all()
        assert np.max(np.abs(a.theta - b.theta)) <= 1e-14
        # noisy legs: both give the maximum-likelihood pose, the same redundancy residual
        # (the general FK stops once the next Gauss-Newton step is <= GENERAL_CERTIFY_TOL =
        # 1e-10 rad and applies it; with noise the rate is linear, ~1e-3 here: 1e-12 rad)
        noisy = rho + rng.normal(0, SIGMA, rho.shape)
        a, b = sym.fk(noisy, refine=True), gen_.fk(noisy)
        assert np.array_equal(a.status, b.status)
        assert np.nanmax(np.abs(a.raw_theta - b.raw_theta)) <= 1e-12
        assert np.max(np.abs(a.redundancy - b.redundancy)) <= 1e-14
        assert np.max(np.abs(a.residual - b.residual)) <= 1e-14


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_fk_exact_on_perturbed_models(nominal, seed):
    """Attachment errors N(0, (2 mm)^2), offsets N(0, (1 mm)^2): FK error <= 1e-12 rad."""
    rng = np.random.default_rng(100 + seed)
    sh = Shoulder.from_legs(perturbed(nominal, rng, 2e-3, 1e-3))
    th = poses(rng, 3000)
    res = sh.fk(sh.ik(th))
    assert res.ok.all()
    assert np.max(np.abs(res.theta - th)) <= 1e-12
    assert np.max(np.abs(res.redundancy)) <= 1e-15


def test_redundancy_is_unit_normal_noise(nominal):
    """n . r with n the unit left-null vector: N(0, sigma^2) under leg noise sigma."""
    rng = np.random.default_rng(5)
    sh = Shoulder.from_legs(perturbed(nominal, rng, 1e-3, 5e-4))
    th = poses(rng, 4000)
    res = sh.fk(sh.ik(th) + rng.normal(0, SIGMA, (4000, 4)))
    assert res.ok.mean() > 0.999
    assert np.std(res.redundancy) == pytest.approx(SIGMA, rel=0.05)
    J = sh.jacobian(res.raw_theta[:5])
    rho = sh.ik(res.raw_theta[:5])
    # the residual left at the solution is orthogonal to the Jacobian's columns (to the
    # certification: |J| |r| ~ 1e-6 here, J^T r within 1e-9 of that)
    noisy = rho + rng.normal(0, SIGMA, rho.shape)
    sol = sh.fk(noisy)
    r = noisy - sh.ik(sol.raw_theta)
    assert np.max(np.abs(np.einsum("nki,nk->ni", sh.jacobian(sol.raw_theta), r))) <= 1e-15
    assert J.shape == (5, 4, 3)


def test_jacobians_against_finite_differences(nominal):
    rng = np.random.default_rng(6)
    model = perturbed(nominal, rng, 2e-3, 1e-3)
    sh = Shoulder.from_legs(model)
    t = poses(rng, 1)[0]
    h = 1e-6
    fd = np.stack([(sh.ik(t + h * e) - sh.ik(t - h * e)) / (2 * h) for e in np.eye(3)], -1)
    assert np.max(np.abs(sh.jacobian(t) - fd)) <= 1e-9
    x = model.parameters
    fdp = np.stack([(GeneralLegs(LegModel.from_parameters(x + h * e)).ik(t)
                     - GeneralLegs(LegModel.from_parameters(x - h * e)).ik(t)) / (2 * h)
                    for e in np.eye(28)], -1)
    assert np.max(np.abs(sh.parameter_jacobian(t) - fdp)) <= 1e-8
    rho = sh.ik(t)
    Jfk = sh.fk_jacobian(rho)
    assert np.max(np.abs(Jfk @ sh.jacobian(t) - np.eye(3))) <= 1e-12
    fdk = np.stack([(sh.fk(rho + 1e-7 * e).raw_theta - sh.fk(rho - 1e-7 * e).raw_theta)
                    / 2e-7 for e in np.eye(4)], -1)
    assert np.max(np.abs(Jfk - fdk)) <= 1e-6
    crlb = sh.crlb(t, SIGMA)
    assert np.allclose(crlb, SIGMA**2 * Jfk @ Jfk.T, rtol=1e-10, atol=0)


def test_statuses(nominal):
    rng = np.random.default_rng(7)
    m = perturbed(nominal, rng, 1e-3, 5e-4)
    sh = Shoulder.from_legs(LegModel(m.base, m.platform, [0.0, 2e-3, 0.0, 0.0]))
    th = np.array([[0.1, -0.2, 0.3]] * 6 + [[0.0, 0.0, math.radians(35)]])
    rho = sh.ik(th)
    rho[1, 2] = np.nan
    rho[2, 0] = -0.1
    rho[3, 3] += 100 * SIGMA  # a faulty sensor
    rho[4] *= 3.0  # no orientation is that long
    rho[5, 1] = 1e-3  # positive, but below the 2 mm offset: negative geometric length
    res = sh.fk(rho)
    assert res.status.tolist() == [Status.OK, Status.NON_FINITE, Status.NON_POSITIVE,
                                   Status.INCONSISTENT, Status.UNREACHABLE,
                                   Status.NON_POSITIVE, Status.OUT_OF_WORKSPACE]
    assert np.isnan(res.theta[1:]).all() and np.max(np.abs(res.theta[0] - th[0])) <= 1e-12
    with pytest.raises(FKError, match="INCONSISTENT"):
        sh.fk(rho[3])
    with pytest.raises(InputError, match="quasi-closed.*no such form"):
        sh.fk(rho, method="quasi-closed")
    three = sh.fk(rho, legs=(0, 1, 2), theta0=th)  # the three-leg mode runs (test_three_legs)
    assert three.branches.shape == (len(rho), 9, 3) and sh.fk(rho).branches is None
    with pytest.raises(InputError, match="method must be one of"):
        sh.fk(rho, method="gauss-newton")
    with pytest.raises(InputError, match="backend"):
        sh.ik(th, backend="fortran")
    wide = GeneralLegs(sh.model, half_range=math.radians(40))
    assert wide.fk(rho[6]).ok


def test_theta0_start_and_shapes(nominal):
    rng = np.random.default_rng(8)
    sh = Shoulder.from_legs(perturbed(nominal, rng, 1e-3, 5e-4))
    th = poses(rng, 12).reshape(3, 4, 3)
    res = sh.fk(sh.ik(th), theta0=th + 0.01)
    assert res.theta.shape == (3, 4, 3) and res.status.shape == (3, 4)
    assert np.max(np.abs(res.theta - th)) <= 1e-12


def test_legmodel_validation_and_json(nominal, tmp_path):
    rng = np.random.default_rng(9)
    model = perturbed(nominal, rng, 1e-3, 5e-4)
    again = LegModel.from_json(model.to_json())
    assert again == model and np.array_equal(again.parameters, model.parameters)
    assert len(PARAMETER_NAMES) == 28 and PARAMETER_NAMES[24] == "o1"
    base, plat = model.base.copy(), model.platform.copy()
    with pytest.raises(GeometryError, match="shape"):
        LegModel(base[:3], plat)
    bad = base.copy()
    bad[2, 1] = np.nan
    with pytest.raises(GeometryError, match="finite"):
        LegModel(bad, plat)
    bad = plat.copy()
    bad[0] = 0.0
    with pytest.raises(GeometryError, match="rotation centre"):
        LegModel(base, bad)
    with pytest.raises(GeometryError, match="cannot determine"):
        LegModel(np.tile(base[0], (4, 1)), np.tile(plat[0], (4, 1)))
    with pytest.raises(GeometryError, match="offset"):
        LegModel(base, plat, [0, 0, 1.0, 0])
    with pytest.raises(GeometryError, match="real"):
        LegModel(base.astype(complex), plat)
    with pytest.raises(GeometryError, match="schema"):
        LegModel.from_json('{"base": []}')
    with pytest.raises(GeometryError, match="parsed"):
        LegModel.from_json("not json")
    with pytest.raises(AttributeError):
        model.base = base
    with pytest.raises(ValueError):
        model.base[0, 0] = 1.0
    with pytest.raises(InputError, match="LegModel"):
        Shoulder.from_legs("paper")


def test_bad_parameters_perturbation_and_json_values_are_named(nominal):
    with pytest.raises(GeometryError, match="parameters must be real"):
        LegModel.from_parameters("x" * 28)
    with pytest.raises(GeometryError, match="parameters must be real"):
        LegModel.from_parameters(["x"] * 28)
    with pytest.raises(GeometryError, match=r"parameters must have shape \(28,\)"):
        LegModel.from_parameters(nominal.parameters[:27])
    rng = np.random.default_rng(10)
    for kw in ({"attach": -1}, {"offset": -1e-3}, {"attach": np.nan}, {"offset": True},
               {"attach": "1e-3"}):
        with pytest.raises(InputError, match=next(iter(kw))):
            perturbed(nominal, rng, **kw)
    with pytest.raises(InputError, match="rng"):
        perturbed(nominal, 3)
    assert perturbed(nominal, rng, 0, 0) == nominal
    import json

    data = json.loads(nominal.to_json())
    for key, value in (("base", [[True, 0.0, 0.1]] + data["base"][1:]),
                       ("platform", [data["platform"][0][:2] + [False]] + data["platform"][1:]),
                       ("offset", [True, 0, 0, 0]), ("offset", None), ("base", None)):
        bad = dict(data, **{key: value})
        with pytest.raises(GeometryError, match=f"JSON {key} (holds a boolean|is null)"):
            LegModel.from_json(json.dumps(bad))
    del data["offset"]
    with pytest.raises(GeometryError, match="lacks"):
        LegModel.from_json(json.dumps(data))


def test_from_geometry_points(paper_geometry):
    g = paper_geometry
    m = LegModel.from_geometry(g)
    sa, ca = math.sin(g.alpha), math.cos(g.alpha)
    assert np.allclose(m.base[3], [g.lb * sa, g.lb * ca, -g.lp], rtol=0, atol=1e-16)
    assert np.allclose(m.platform[0], [0, -g.ld, -g.lk], rtol=0, atol=1e-16)
    assert np.array_equal(m.platform[0], m.platform[1]) and not m.offset.any()
    assert HALF == pytest.approx(math.pi / 6)


def test_symbolic_reduction_proof_and_that_it_can_fail(monkeypatch):
    """The generator's proof that the symmetric case is eq 8; a wrong leg map breaks it."""
    from derivation import legmodel as dl

    dl.verify_legmodel_reduction()
    right = dl.symmetric_substitution()

    def swapped():  # legs 3 and 4 attached to P1 instead of P2
        sub = dict(right)
        for i in (2, 3):
            sub[dl.PLATFORM[i][1]] = -sub[dl.PLATFORM[i][1]]
        return sub

    monkeypatch.setattr(dl, "symmetric_substitution", swapped)
    with pytest.raises(AssertionError, match="leg 3"):
        dl.verify_legmodel_reduction()


def test_c_backend_matches_numpy(nominal, monkeypatch):
    """src/c/legmodel.c through _ckin: the same statuses, angles within 1e-14 rad."""
    from shoulder_sym.kinematics import cbackend

    if not cbackend.available():
        pytest.skip("C backend not built")
    rng = np.random.default_rng(10)
    sh = Shoulder.from_legs(perturbed(nominal, rng, 2e-3, 1e-3))
    th = poses(rng, 3000, half=0.6)
    assert np.array_equal(sh.ik(th, backend="c"), sh.ik(th))
    assert np.array_equal(sh.jacobian(th, backend="c"), sh.jacobian(th))
    rho = sh.ik(th) + rng.normal(0, SIGMA, (3000, 4))
    rho[:5] = [np.nan, 0.1, 0.1, 0.1], [-1, 0.1, 0.1, 0.1], rho[5] * 3, rho[6] + [0, 0, 1e-3, 0], \
        rho[7]
    for theta0 in (None, th + 1e-3):
        a, b = sh.fk(rho, theta0=theta0), sh.fk(rho, theta0=theta0, backend="c")
        assert np.array_equal(a.status, b.status)
        assert {int(s) for s in a.status} >= {Status.OK, Status.NON_FINITE, Status.NON_POSITIVE,
                                              Status.INCONSISTENT, Status.OUT_OF_WORKSPACE}
        assert np.nanmax(np.abs(a.theta - b.theta)) <= 1e-14
        assert np.array_equal(np.isnan(a.theta), np.isnan(b.theta))
        # where a pose was found (diverged iterates of unreachable legs are not compared)
        usable = np.isin(a.status, (Status.OK, Status.INCONSISTENT, Status.OUT_OF_WORKSPACE))
        assert np.max(np.abs(a.raw_theta[usable] - b.raw_theta[usable])) <= 1e-14
        assert np.max(np.abs(a.redundancy[usable] - b.redundancy[usable])) <= 1e-16
    exact = sh.ik(th)
    assert np.max(np.abs(sh.fk(exact, backend="c").theta[np.abs(th).max(1) < HALF] -
                         th[np.abs(th).max(1) < HALF])) <= 1e-12
    assert np.allclose(sh.fk_jacobian(exact[:10], backend="c"), sh.fk_jacobian(exact[:10]),
                       rtol=0, atol=1e-12)
    with pytest.raises(FKError, match="INCONSISTENT"):
        sh.fk(rho[3], backend="c")
    monkeypatch.setattr(cbackend, "_ckin", None)
    with pytest.raises(BackendError, match="not built"):
        sh.fk(rho, backend="c")


def test_from_legs_refuses_an_unverified_workspace():
    """Up to pi/3 the general model has the symmetric path's checks (general.py); beyond,
    Shoulder.from_legs refuses, naming half_range; a model whose legs cannot resolve the
    pose somewhere in the declared workspace is refused too (GeometryError)."""
    from shoulder_sym import InputError

    assert Shoulder.from_legs(LegModel.paper(), half_range=math.pi / 3).half_range == \
        math.pi / 3
    with pytest.raises(InputError, match="half_range"):
        Shoulder.from_legs(LegModel.paper(), half_range=1.1)
    m = LegModel.paper()
    platform = m.platform.copy()
    platform[2:, 1] = platform[0, 1] + 1e-3  # P2 1 mm from P1: cond 357 at +-30, 1698 at 60
    narrow = LegModel(m.base, platform, m.offset)
    assert Shoulder.from_legs(narrow).condition < 1e3
    with pytest.raises(GeometryError, match="condition number"):
        Shoulder.from_legs(narrow, half_range=math.pi / 3)


@pytest.mark.parametrize("backend", ["numpy", "c"])
@pytest.mark.parametrize("bad", [np.zeros((0, 3)), np.zeros((1, 1, 1, 1, 3))])
def test_theta0_that_does_not_broadcast_is_an_input_error(nominal, backend, bad):
    sh = Shoulder.from_legs(nominal)
    rho = sh.ik(np.array([0.1, -0.05, 0.2]))
    with pytest.raises(InputError, match="theta0"):
        sh.fk(rho, theta0=bad, backend=backend)


def test_c_legmodel_fk_refuses_invalid_sigma_factor_half_range(nominal):
    """The C API gives SHOULDER_INVALID_ARGUMENT and NaN outputs for sigma, factor or
    half_range not finite and > 0 (half_range = inf used to pass 1.2 rad as OK, sigma = inf
    gave SINGULAR), as shoulder_fk_ex does."""
    from shoulder_sym.generated import schema

    from shoulder_sym.kinematics import cbackend

    lib = cbackend.library()
    sh = Shoulder.from_legs(nominal)
    rho = np.ascontiguousarray(sh.ik(np.array([[0.1, -0.2, 0.3], [1.2, 0.0, 0.0]])))
    good = (SIGMA, 3.0, HALF)

    def call(sigma, factor, half_range):
        out = [np.full((2, 3), 7.0), np.full((2, 3), 7.0), np.full(2, 7.0), np.full(2, 7.0)]
        status = np.zeros(2, dtype=np.intc)
        bad = lib.legmodel_fk(tuple(nominal.parameters.tolist()), rho, None, sigma, factor,
                              half_range, *out, status)
        return bad, status, out

    bad, status, _ = call(*good)
    assert bad == 1 and status.tolist() == [Status.OK, Status.OUT_OF_WORKSPACE]
    for k in range(3):
        for v in (np.inf, -np.inf, np.nan, 0.0, -1.0):
            args = list(good)
            args[k] = v
            bad, status, out = call(*args)
            assert bad == 2 and np.all(status == schema.INVALID_ARGUMENT), (k, v)
            assert all(np.all(np.isnan(o)) for o in out), (k, v)
