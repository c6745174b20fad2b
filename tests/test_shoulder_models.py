"""One Shoulder for every leg model: the symmetric eq 8 model and a general LegModel give
the same methods, shapes and meanings; the statics of a general model come from its own
generated kernels (legmodel_angular_jacobian, legmodel_null_direction), checked here
against the Euler-rate Jacobian, against the symmetric model where both describe the same
robot, and by virtual work.  Also: no import circle in the package."""

from __future__ import annotations

import ast
import math
from pathlib import Path

import numpy as np
import pytest

from shoulder_sym import (
    Coefficients,
    GeometryError,
    InputError,
    LegModel,
    Shoulder,
    Status,
    calibrate,
    self_calibrate,
)
from shoulder_sym.model.legmodel import perturbed

ROOT = Path(__file__).resolve().parents[1]
HALF = math.pi / 6


@pytest.fixture(scope="module")
def built():
    """A built robot: attachment points off by N(0, 1 mm), sensor offsets N(0, 0.5 mm)."""
    return Shoulder(perturbed(LegModel.paper(), np.random.default_rng(190), 1e-3, 5e-4))


def _poses(n, seed, half=HALF):
    return np.random.default_rng(seed).uniform(-half, half, (n, 3))


def test_public_api_is_one_class():
    import shoulder_sym

    assert shoulder_sym.calibrate is calibrate and shoulder_sym.self_calibrate is self_calibrate
    assert not hasattr(shoulder_sym, "LegShoulder")
    sym, gen = Shoulder.paper(), Shoulder.from_legs(LegModel.paper())
    assert type(sym) is type(gen) is Shoulder
    assert sym.is_symmetric and not gen.is_symmetric
    assert isinstance(gen.coefficients, Coefficients)  # the seed's: nearest symmetric model
    with pytest.raises(InputError, match="Coefficients .* or a LegModel"):
        Shoulder("paper")
    with pytest.raises(InputError, match="LegModel"):
        Shoulder.from_legs(Coefficients.paper())
    with pytest.raises(InputError, match="half_range"):
        Shoulder(LegModel.paper(), half_range=1.1)  # pi/3 is allowed for every model


def test_paper_models_differ_as_documented():
    """Shoulder.paper() is the printed A-G; LegModel.paper() the geometry nearest to them:
    their legs differ by 0.204 mm at most over +-30 deg (the docstrings say up to 0.21 mm),
    so neither may stand in for the other in a test at sensor precision."""
    g = _poses(4000, 1)
    diff = np.abs(Shoulder.paper().ik(g) - Shoulder(LegModel.paper()).ik(g)).max()
    assert 1.5e-4 < diff <= 2.1e-4, diff


def test_general_angular_jacobian_and_null_direction(built):
    th = _poses(200, 2)
    Jw = built.angular_jacobian(th)
    E = built.euler_rate_map(th)
    assert Jw.shape == (200, 4, 3)
    np.testing.assert_allclose(Jw @ E, built.jacobian(th), rtol=0, atol=1e-15)
    n = built.null_direction(th)
    np.testing.assert_allclose(np.einsum("...ij,...i->...j", Jw, n), 0.0, atol=1e-15)
    np.testing.assert_allclose(np.linalg.norm(n, axis=-1), 1.0, rtol=0, atol=1e-14)
    home = Shoulder(LegModel.paper()).null_direction(np.zeros(3))
    np.testing.assert_allclose(home, 0.5, rtol=0, atol=1e-3)  # (1, 1, 1, 1)/2: legs push
    # the orientation of the seed's (symmetric) null direction, so a preload means the same
    assert np.all(np.sum(n * Shoulder(built.coefficients).null_direction(th), axis=-1) > 0.9)


def test_general_statics_equal_symmetric_on_the_same_robot(paper_geometry):
    """LegModel.from_geometry(g) is the robot of Shoulder.from_geometry(g): the general
    kernels must give its statics to rounding."""
    sym = Shoulder.from_geometry(paper_geometry)
    gen = Shoulder(LegModel.from_geometry(paper_geometry))
    th = _poses(300, 3)
    for name in ("angular_jacobian", "null_direction", "jacobian"):
        np.testing.assert_allclose(getattr(gen, name)(th), getattr(sym, name)(th), rtol=0,
                                   atol=1e-13, err_msg=name)
    K = sym.stiffness(th, 1e6)
    np.testing.assert_allclose(gen.stiffness(th, 1e6), K, rtol=0, atol=1e-12 * np.abs(K).max())


def test_general_leg_forces_by_virtual_work(built):
    th = _poses(100, 4)
    tau = np.random.default_rng(5).normal(0, 5.0, (100, 3))
    lf = built.leg_forces(th, tau, limits=(-2000.0, 2000.0))
    assert np.all(lf.status == 0)
    Jw = built.angular_jacobian(th)
    np.testing.assert_allclose(np.einsum("nij,ni->nj", Jw, lf.forces), tau, rtol=0, atol=1e-10)
    cap = built.torque_capacity(th, (-2000.0, 2000.0))
    assert np.all(cap.radius > 0) and cap.three_legs.shape == (100, 4)
    omega, red = built.angular_velocity(th, np.einsum("nij,nj->ni", Jw, tau * 1e-3))
    np.testing.assert_allclose(omega, tau * 1e-3, rtol=0, atol=1e-12)
    np.testing.assert_allclose(red, 0.0, atol=1e-15)


def test_general_methods_match_symmetric_signatures(built):
    th = _poses(50, 6)
    rho = built.ik(th)
    for kw in ({}, {"refine": True}, {"backend": "c"}):
        res = built.fk(rho, **kw)
        assert np.all(res.status == Status.OK), kw
        np.testing.assert_allclose(res.theta, th, rtol=0, atol=1e-12)
    ls = built.fk(rho[:5], method="least-squares", theta0=th[:5] + 0.01)
    np.testing.assert_allclose(ls.theta, th[:5], rtol=0, atol=1e-10)
    assert built.crlb(th, 1e-5).shape == (50, 3, 3)
    assert built.fk_jacobian(rho).shape == (50, 3, 4)
    with pytest.raises(InputError, match="28 parameters"):
        Shoulder.paper().parameter_jacobian(th)


def test_general_workspace_scan(built):
    scan = built.workspace_scan(half_range=HALF, step=math.radians(10))
    assert scan.max_roundtrip_error <= 1e-12
    assert 1 < scan.max_cond_j <= built.condition * 1.01


def test_conditioning_over_the_declared_workspace(built, monkeypatch):
    """The general model's conditioning is checked over its whole declared workspace (the
    9^3 grid), not at home only: a bound below the measured value refuses the model."""
    from shoulder_sym.model import kernels

    ax = np.linspace(-HALF, HALF, 9)
    grid = np.stack(np.meshgrid(ax, ax, ax, indexing="ij"), -1).reshape(-1, 3)
    sv = np.linalg.svd(built.jacobian(grid), compute_uv=False)
    assert built.condition == pytest.approx(np.max(sv[:, 0] / sv[:, -1]), rel=1e-12)
    assert built.condition > 1.05 * (sv[364, 0] / sv[364, -1])  # home is not the worst pose
    monkeypatch.setattr(kernels, "MAX_CONDITION", 0.99 * built.condition)
    with pytest.raises(GeometryError, match="condition number"):
        Shoulder(built.model)


def _import_graph(package: Path, name: str) -> dict:
    mods = {}
    for f in package.rglob("*.py"):
        parts = f.relative_to(package.parent).with_suffix("").parts
        mods[".".join(parts[:-1] if parts[-1] == "__init__" else parts)] = f
    edges = {m: set() for m in mods}
    for m, f in mods.items():
        here = m if f.name == "__init__.py" else m.rpartition(".")[0]
        for node in ast.walk(ast.parse(f.read_text())):
            if isinstance(node, ast.ImportFrom) and node.module is not None or (
                    isinstance(node, ast.ImportFrom) and node.level):
                base = node.module or ""
                if node.level:
                    up = here.split(".")[: len(here.split(".")) - node.level + 1]
                    base = ".".join(up + ([base] if base else []))
                for a in node.names:
                    if f"{base}.{a.name}" in mods:
                        edges[m].add(f"{base}.{a.name}")
                    elif base in mods and not a.name.startswith("_ckin"):
                        edges[m].add(base)
            elif isinstance(node, ast.Import):
                edges[m].update(a.name for a in node.names if a.name in mods)
    return edges


def _cycle(edges: dict):
    state, stack = {}, []

    def visit(u):
        state[u] = 1
        stack.append(u)
        for v in sorted(edges.get(u, ())):
            if state.get(v) == 1:
                return stack[stack.index(v):] + [v]
            if v not in state and (c := visit(v)):
                return c
        state[u] = 2
        stack.pop()
        return None

    for u in sorted(edges):
        if u not in state and (c := visit(u)):
            return c
    return None


def test_no_import_circles_in_the_derivation():
    """derivation/: every module imports the shared expressions (symmetric.py), not the
    module that assembles the generated functions (functions.py)."""
    edges = _import_graph(ROOT / "derivation", "derivation")
    assert _cycle(edges) is None, _cycle(edges)


def test_no_import_circles():
    """Every import (module level and inside functions) of src/shoulder_sym forms no
    circle between modules, and the model is the base layer."""
    edges = _import_graph(ROOT / "src" / "shoulder_sym", "shoulder_sym")
    assert _cycle(edges) is None, _cycle(edges)

    # the base layer: the model imports nothing of kinematics or the applications (the
    # Shoulder facade delegates to statics, dynamics and faults modules that do not import
    # it back, so those packages may meet in both directions, never the modules)
    model = {b for a, bs in edges.items() if a.startswith("shoulder_sym.model") for b in bs}
    assert all(b.startswith(("shoulder_sym.model", "shoulder_sym.generated", "shoulder_sym.figures",
                             "shoulder_sym.errors", "shoulder_sym._")) for b in model), model


def test_study_and_fault_tables_on_a_built_robot(built):
    """The paper's study (eqs 17-20) and the fault tables run on a general model and use
    its own kinematics: exact legs give the trajectory back at machine precision and a zero
    redundancy; the three-leg shares are |n| of the general model."""
    from shoulder_sym.faults.trust import three_leg_conditioning
    from shoulder_sym.study import experiment

    r = experiment.run_study(built, methods=["closed", "least-squares"], trajectory="cubic",
                             period=0.2, sweep=False)
    for m in r.methods:
        err = np.abs(m.theta - m.desired)
        assert np.all(m.status == Status.OK) and err.max() <= 1e-11, (m.spec.key, err.max())
        assert np.nanmax(np.abs(m.redundancy)) <= 1e-15
    t = three_leg_conditioning(built, n=2000)
    assert 0 < t["share_q05"] < t["share_median"] < 1
    assert t["max_cond_four_legs"] <= built.condition * 1.05


def test_no_call_circle_in_the_c_sources():
    """src/c: fk_fast.c (the FK entry points and their blocked loop) calls the per-sample
    checks of shoulder_kinematics.c, which calls nothing defined in fk_fast.c."""
    import re

    c_dir = ROOT / "src" / "c"
    defined = set(re.findall(r"^(?:[a-z_]+\s+\**)+(shoulder_\w+)\(", (c_dir / "fk_fast.c")
                             .read_text(), flags=re.M))
    assert {"shoulder_fk_batch_ex", "shoulder_internal_fk_fast_batch"} <= defined
    api = (c_dir / "shoulder_kinematics.c").read_text()
    called = {name for name in defined if re.search(rf"\b{name}\s*\(", api)}
    assert not called, f"shoulder_kinematics.c calls back into fk_fast.c: {sorted(called)}"


def test_faults_command_line_builds_and_runs_on_a_built_robot(capsys):
    """python -m shoulder_sym.faults: every option parses (two tables once declared the
    same flag), and the built-robot trust table runs through both backends."""
    from shoulder_sym.faults import trust

    with pytest.raises(SystemExit) as exc:
        trust.main(["--help"])
    assert exc.value.code == 0 and "--robot-error" in capsys.readouterr().out
    assert trust.main(["--trust", "--robot-error", "1e-3", "--trust-n", "300"]) == 0
    out = capsys.readouterr().out
    assert "OK" in out and "1" in out
