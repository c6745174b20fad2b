"""Kinetics API: Shoulder.inverse_dynamics / forward_dynamics / trajectory_forces /
identify_load, the exciting trajectory, simulation (energy conservation), the C backend
against numpy, and a general leg model.

Oracles: the torque of leg forces recomputed as J^T f with J from finite differences of
the model's IK along base rotations (independent of the Jacobians under test), energy
from the generated Lagrangian terms (tested against the Newton-Euler oracle in
test_dynamics.py), scipy's chi-square quantile.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.stats import chi2

from shoulder_sym import InputError, LegModel, RigidLoad, Shoulder
from shoulder_sym.dynamics import equations, forces, identification, simulation
from shoulder_sym.kinematics import cbackend
from shoulder_sym.model.legmodel import perturbed

HALF = math.pi / 6
G = np.array([0.0, 0.0, -9.81])
LOAD = RigidLoad.box(25.0, [0.25, 0.2, 0.3], [0.02, -0.01, 0.12])
needs_c = pytest.mark.skipif(not cbackend.available(), reason="C backend not built")


def _expm(w) -> np.ndarray:
    a = np.linalg.norm(w)
    k = np.asarray(w) / a
    K = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
    return np.eye(3) + math.sin(a) * K + (1 - math.cos(a)) * K @ K


def _angles(S) -> np.ndarray:
    return np.array([math.atan2(S[2, 1], S[2, 2]),
                     math.atan2(-S[2, 0], math.hypot(S[0, 0], S[1, 0])),
                     math.atan2(S[1, 0], S[0, 0])])


def fd_angular_jacobian(shoulder, theta, h=1e-6) -> np.ndarray:
    """d rho / d omega by central differences of ik along base rotations exp([w]x) S."""
    from shoulder_sym.generated import kinematics as gen

    S = np.array(gen.rotation_matrix(*theta))
    cols = []
    for e in np.eye(3):
        up = shoulder.ik(_angles(_expm(h * e) @ S))
        dn = shoulder.ik(_angles(_expm(-h * e) @ S))
        cols.append((up - dn) / (2 * h))
    return np.stack(cols, axis=-1)


def _states(rng, n):
    return (rng.uniform(-HALF, HALF, (n, 3)), rng.uniform(-2, 2, (n, 3)),
            rng.uniform(-10, 10, (n, 3)))


@pytest.fixture(scope="module")
def legshoulder():
    return Shoulder.from_legs(perturbed(LegModel.paper(), np.random.default_rng(5), 2e-3, 1e-3))


# ----------------------------------------------------------------------- methods, forces


def test_shoulder_methods_delegate(paper, rng):
    th, td, tdd = _states(rng, 20)
    T = paper.inverse_dynamics(th, td, tdd, LOAD)
    np.testing.assert_array_equal(T, equations.inverse_dynamics(th, td, tdd, LOAD, G))
    np.testing.assert_allclose(paper.forward_dynamics(th, td, T, LOAD), tdd, rtol=0,
                               atol=1e-11)
    with pytest.raises(InputError, match="theta_dot"):
        paper.inverse_dynamics(th, td[:3], tdd, LOAD)
    with pytest.raises(InputError, match="gravity"):
        paper.inverse_dynamics(th, td, tdd, LOAD, gravity=(0, 9.81))


@pytest.mark.parametrize("model", ["paper", "legmodel"])
def test_trajectory_forces_produce_the_torque(model, paper, legshoulder, rng):
    """J^T f = T with J from finite differences of the model's IK, n in J's left null
    space, for the symmetric model and a perturbed general leg model."""
    sh = paper if model == "paper" else legshoulder
    th, td, tdd = _states(rng, 8)
    res = sh.trajectory_forces(th, td, tdd, LOAD, preload=300.0) if model == "paper" else \
        forces.trajectory_forces(sh, th, td, tdd, LOAD, G, preload=300.0)
    f = res.forces.forces
    for k in range(len(th)):
        J = fd_angular_jacobian(sh, th[k])
        np.testing.assert_allclose(J.T @ f[k], res.torque[k], rtol=0,
                                   atol=1e-6 * np.abs(res.torque[k]).max())
        assert np.abs(J.T @ res.forces.direction[k]).max() < 1e-6
    np.testing.assert_allclose(res.forces.preload, 300.0)
    assert res.feasible and res.time_scale == 0.0


def test_symmetric_legmodel_gives_the_symmetric_forces(paper_geometry, rng):
    """The general-model path (jacobian E^-1, SVD null vector) on the symmetric model of a
    geometry gives the symmetric Shoulder's forces (angular_jacobian, null_direction)."""
    sym = Shoulder.from_geometry(paper_geometry)
    sh = Shoulder.from_legs(LegModel.from_geometry(paper_geometry))
    th, td, tdd = _states(rng, 10)
    a = forces.trajectory_forces(sym, th, td, tdd, LOAD, G, preload=100.0)
    b = forces.trajectory_forces(sh, th, td, tdd, LOAD, G, preload=100.0)
    np.testing.assert_allclose(b.forces.forces, a.forces.forces, rtol=0, atol=1e-9)


def test_time_scaling_is_the_feasibility_edge(paper):
    """The reported k: the motion run k (1 + 1e-6) times slower fits the limits, k (1 -
    1e-3) times slower does not; a loose limit reports a speed-up (k < 1)."""
    from shoulder_sym.study import trajectory

    tr = trajectory.paper_cubic(0.01)
    heavy = RigidLoad.box(120.0, [0.4, 0.4, 0.4], [0.0, 0.0, 0.15])
    limits = (-1500.0, 1500.0)
    fast = (tr.theta_dot * 10, tr.theta_ddot * 100)  # the cubic in 0.5 s
    res = paper.trajectory_forces(tr.theta, *fast, heavy, limits=limits, times=tr.t / 10)
    k = res.time_scale
    assert 1.1 < k < 1.5 and not res.feasible
    assert res.exceeded_times().size == res.exceeded.sum() > 0
    for factor, ok in ((k * (1 + 1e-6), True), (k * (1 - 1e-3), False)):
        td, tdd = forces.scale_motion(*fast, factor)
        assert paper.trajectory_forces(tr.theta, td, tdd, heavy, limits=limits).feasible == ok
    slow = paper.trajectory_forces(tr.theta, tr.theta_dot, tr.theta_ddot, heavy,
                                   limits=(-1e5, 1e5))
    assert slow.feasible and slow.time_scale < 1.0
    hold = paper.trajectory_forces(tr.theta, tr.theta_dot, tr.theta_ddot, heavy,
                                   limits=(-10.0, 10.0))
    assert hold.time_scale == math.inf


# ----------------------------------------------------------------------- C backend


@needs_c
def test_c_inverse_dynamics_and_forces_match_numpy(paper, rng):
    th, td, tdd = _states(rng, 1000)  # > one C block of 256
    T = paper.inverse_dynamics(th, td, tdd, LOAD)
    Tc = paper.inverse_dynamics(th, td, tdd, LOAD, backend="c")
    assert np.abs(Tc - T).max() <= 1e-14 * np.abs(T).max()
    torque, f, f0, n = cbackend.inverse_dynamics_forces(
        paper.coefficient_tuple, th, td, tdd, LOAD.parameters, G, 150.0)
    ref = paper.leg_forces(th, T, preload=150.0)
    scale = np.abs(ref.forces).max()
    assert np.abs(torque - T).max() <= 1e-13 * np.abs(T).max()
    assert np.abs(f - ref.forces).max() <= 1e-12 * scale
    assert np.abs(f0 - ref.min_norm).max() <= 1e-12 * scale
    assert np.abs(n - ref.direction).max() <= 1e-13
    a = paper.trajectory_forces(th, td, tdd, LOAD, limits=(-3000, 3000))
    b = paper.trajectory_forces(th, td, tdd, LOAD, limits=(-3000, 3000), backend="c")
    np.testing.assert_array_equal(a.forces.status, b.forces.status)
    assert abs(a.time_scale - b.time_scale) <= 1e-9 * a.time_scale
    with pytest.raises(InputError, match="symmetric model"):
        Shoulder.from_legs(LegModel.paper()).trajectory_forces(th, td, tdd, LOAD, backend="c")


# ----------------------------------------------------------------------- simulation


def test_free_motion_keeps_kinetic_energy():
    """Target: no gravity, no torque: kinetic energy constant to 1e-9 relative over 1 s."""
    sim = simulation.simulate([0.1, -0.2, 0.15], [1.5, -1.0, 2.0], LOAD, 1.0,
                              gravity=(0, 0, 0), rtol=1e-12, atol=1e-13)
    k = sim.kinetic
    assert np.abs(k / k[0] - 1).max() < 1e-9
    assert np.ptp(sim.theta[:, 0]) > 0.5  # it did move


def test_motion_under_gravity_keeps_total_energy():
    sim = simulation.simulate([0.1, -0.2, 0.15], [0.5, -0.3, 0.4], LOAD, 1.0, gravity=G,
                              rtol=1e-12, atol=1e-13)
    e = sim.total_energy
    assert np.abs(e - e[0]).max() < 1e-9 * np.abs(sim.potential).max()
    assert np.ptp(sim.kinetic) > 0.1 * np.abs(sim.kinetic).max()  # energy exchanged


def test_computed_torque_tracks(paper):
    from shoulder_sym.study import trajectory

    knots = trajectory.DEFAULT_KNOTS

    def desired(t):
        return (x[0] for x in trajectory.evaluate(knots.times, knots.thetas, [t]))

    out = simulation.computed_torque(paper, lambda t: tuple(desired(t)), LOAD, 0.5,
                                     limits=(-4000, 4000), t_eval=np.linspace(0, 0.5, 11),
                                     rtol=1e-7, atol=1e-9)
    assert np.abs(out.error).max() < 1e-6  # exact model: only the integrator's error
    assert np.all(out.status == 0)
    wrong = simulation.computed_torque(
        paper, lambda t: tuple(desired(t)), LOAD, 0.5, limits=(-4000, 4000),
        model_load=RigidLoad(LOAD.inertia * 0.8, LOAD.first_moment * 0.9),
        t_eval=np.linspace(0, 0.5, 11), rtol=1e-7, atol=1e-9)
    assert 1e-5 < np.abs(wrong.error).max() < 0.05


# ----------------------------------------------------------------------- identification


@pytest.fixture(scope="module")
def exciting():
    return identification.exciting_trajectory(3.0, 1000.0, starts=1, maxiter=300,
                                              design_samples=60)


def test_exciting_trajectory_design(exciting):
    e = exciting
    assert e.theta.shape == (3000, 3)
    assert np.abs(e.theta).max() <= 0.8 * HALF + 1e-12
    assert np.abs(e.theta_dot).max() <= 2.0 + 1e-12
    assert e.condition < e.condition_start
    assert e.condition < 30
    # the derivatives are those of the positions (central differences)
    dt = e.times[1] - e.times[0]
    np.testing.assert_allclose((e.theta[2:] - e.theta[:-2]) / (2 * dt), e.theta_dot[1:-1],
                               rtol=0, atol=1e-5)


def test_identification_within_covariance(paper, exciting):
    """Target: 1 N force noise; chi-square of the error at 99.9 %; the reported std within
    20 % of the empirical std over seeded repeats; the estimate does not see the preload."""
    e = exciting
    lf = paper.trajectory_forces(e.theta, e.theta_dot, e.theta_ddot, LOAD, preload=500.0)
    f_true = lf.forces.forces
    truth = LOAD.parameters
    for seed in range(5):
        noise = np.random.default_rng(seed).normal(0.0, 1.0, f_true.shape)
        res = paper.identify_load(e.theta, e.theta_dot, e.theta_ddot, f_true + noise, 1.0)
        d = res.parameters - truth
        assert d @ np.linalg.solve(res.covariance, d) < chi2.ppf(0.999, 9)
        assert 0.9 < res.chi2 / res.dof < 1.1
    estimator = identification.LoadEstimator(paper, e.theta, e.theta_dot, e.theta_ddot, 1.0)
    est = np.array([estimator.identify(
        f_true + np.random.default_rng(100 + seed).normal(0.0, 1.0, f_true.shape)).parameters
        for seed in range(200)])
    np.testing.assert_allclose(estimator.covariance, res.covariance, rtol=1e-12, atol=0)
    ratio = est.std(axis=0, ddof=1) / res.std
    assert np.all(np.abs(ratio - 1) < 0.2), ratio
    assert res.covariance.shape == (9, 9)
    assert isinstance(res.load, RigidLoad)
    # preload: another one changes nothing but rounding
    other = paper.trajectory_forces(e.theta, e.theta_dot, e.theta_ddot, LOAD, preload=-200.0)
    a = paper.identify_load(e.theta, e.theta_dot, e.theta_ddot, f_true, 1.0)
    b = paper.identify_load(e.theta, e.theta_dot, e.theta_ddot, other.forces.forces, 1.0)
    np.testing.assert_allclose(a.parameters, truth, rtol=0, atol=1e-9)
    np.testing.assert_allclose(b.parameters, a.parameters, rtol=0, atol=1e-9)


def test_identification_rejects_a_motion_that_does_not_excite(paper):
    th = np.zeros((50, 3))
    with pytest.raises(InputError, match="excite"):
        paper.identify_load(th, th, th, np.zeros((50, 4)), 1.0)
    with pytest.raises(InputError, match="leg_forces"):
        paper.identify_load(th, th, th, np.zeros((49, 4)), 1.0)
