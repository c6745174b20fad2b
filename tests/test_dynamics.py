"""Kinetics (shoulder_sym.dynamics): generated equations of motion against the SymPy
derivation and against an independent Newton-Euler formulation written here; forward vs
inverse dynamics; the regressor; energy conservation under simulation.

The Newton-Euler oracle uses none of the generated code: S from its own rotation
matrices, omega = thz e_z + thy Rz e_y + thx Rz Ry e_x and its time derivative by the
product rule, then T = I_w w_dot + w x I_w w - (S h) x g with I_w = S I S^T.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from shoulder_sym.generated import kinematics as gen

from shoulder_sym import InputError, RigidLoad
from shoulder_sym.dynamics import equations

HALF = math.pi / 6
G = np.array([0.0, 0.0, -9.81])


def _rx(t):
    c, s = math.cos(t), math.sin(t)
    return np.array([[1, 0, 0], [0, c, -s], [0, s, c]])


def _ry(t):
    c, s = math.cos(t), math.sin(t)
    return np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]])


def _rz(t):
    c, s = math.cos(t), math.sin(t)
    return np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])


def _omega(th, td, tdd):
    """Base-frame angular velocity and acceleration of S = Rz Ry Rx (test-side)."""
    ex, ey, ez = np.eye(3)
    Rz, Ry = _rz(th[2]), _ry(th[1])
    a, b = Rz @ ey, Rz @ Ry @ ex
    w = td[2] * ez + td[1] * a + td[0] * b
    w_zy = td[2] * ez + td[1] * a  # the rate of Rz Ry
    wd = (tdd[2] * ez + tdd[1] * a + td[1] * np.cross(td[2] * ez, a)
          + tdd[0] * b + td[0] * np.cross(w_zy, b))
    return w, wd


def newton_euler(th, td, tdd, load, g=G):
    S = _rz(th[2]) @ _ry(th[1]) @ _rx(th[0])
    w, wd = _omega(th, td, tdd)
    Iw = S @ load.inertia @ S.T
    return Iw @ wd + np.cross(w, Iw @ w) - np.cross(S @ load.first_moment, g)


def random_load(rng) -> RigidLoad:
    """A physical load: a box of random size and mass, off-centre, rotated."""
    load = RigidLoad.box(rng.uniform(5, 50), rng.uniform(0.05, 0.4, 3),
                         rng.uniform(-0.2, 0.2, 3))
    q, _ = np.linalg.qr(rng.normal(size=(3, 3)))
    return RigidLoad(q @ load.inertia @ q.T, load.first_moment)


def random_states(rng, n):
    return (rng.uniform(-HALF, HALF, (n, 3)), rng.uniform(-2, 2, (n, 3)),
            rng.uniform(-10, 10, (n, 3)))


# ----------------------------------------------------------------------- the oracle tests


def test_omega_oracle_matches_finite_differences(rng):
    """The test's own omega, omega_dot against central differences of S (so the
    Newton-Euler oracle's kinematics are right)."""
    th, td, tdd = (x[0] for x in random_states(rng, 1))

    def S(t):
        q = th + td * t + 0.5 * tdd * t * t
        return _rz(q[2]) @ _ry(q[1]) @ _rx(q[0])

    def w_at(t):
        h = 1e-6
        W = (S(t + h) - S(t - h)) / (2 * h) @ S(t).T
        return np.array([W[2, 1], W[0, 2], W[1, 0]])

    w, wd = _omega(th, td, tdd)
    np.testing.assert_allclose(w_at(0.0), w, rtol=0, atol=1e-8)
    h = 1e-4
    np.testing.assert_allclose((w_at(h) - w_at(-h)) / (2 * h), wd, rtol=0, atol=1e-5)


def test_inverse_dynamics_matches_newton_euler(rng):
    """Target: 1e-9 relative on random states (measured ~1e-15)."""
    for _ in range(5):
        load = random_load(rng)
        th, td, tdd = random_states(rng, 40)
        g = rng.normal(size=3) * 5
        T = equations.inverse_dynamics(th, td, tdd, load, g)
        ref = np.array([newton_euler(*x, load, g) for x in zip(th, td, tdd, strict=True)])
        err = np.linalg.norm(T - ref, axis=-1) / np.linalg.norm(ref, axis=-1)
        assert err.max() < 1e-12, err.max()


def test_regressor_times_parameters_is_the_torque(rng):
    load = random_load(rng)
    th, td, tdd = random_states(rng, 50)
    Y = equations.regressor(th, td, tdd, G)
    assert Y.shape == (50, 3, 9)
    T = equations.inverse_dynamics(th, td, tdd, load, G)
    np.testing.assert_allclose(Y @ load.parameters, T, rtol=0,
                               atol=1e-12 * np.abs(T).max())


def test_forward_inverts_inverse(rng):
    """Target: forward(inverse(x)) returns theta_ddot to 1e-10."""
    for _ in range(3):
        load = random_load(rng)
        th, td, tdd = random_states(rng, 200)
        T = equations.inverse_dynamics(th, td, tdd, load, G)
        back = equations.forward_dynamics(th, td, T, load, G)
        err = np.abs(back - tdd).max() / np.abs(tdd).max()
        assert err < 1e-12, err


def test_mass_matrix_and_energy(rng):
    """M symmetric positive definite; kinetic energy 1/2 w^T I_w w (test-side w)."""
    load = random_load(rng)
    th, td, _ = random_states(rng, 20)
    t = equations.terms(th, td, load, G)
    M = t.mass_matrix
    np.testing.assert_allclose(M, np.swapaxes(M, -1, -2), rtol=0, atol=1e-15)
    assert np.all(np.linalg.eigvalsh(M) > 0)
    for k in range(20):
        S = _rz(th[k, 2]) @ _ry(th[k, 1]) @ _rx(th[k, 0])
        w, _ = _omega(th[k], td[k], np.zeros(3))
        ke = 0.5 * w @ (S @ load.inertia @ S.T) @ w
        assert abs(t.kinetic[k] - ke) <= 1e-13 * ke
        assert abs(t.potential[k] + G @ (S @ load.first_moment)) <= 1e-13


def test_generated_matches_sympy_derivation(rng):
    """Generated kernels against the derivation's Lagrangian evaluated by SymPy: M, c, G,
    the energies, and T = E^-T Q, Y = E^-T dQ/dp with Q = M theta_ddot + c + G (the
    generated torque goes through the polynomial reduction, this oracle does not)."""
    import sympy as sp

    from derivation import dynamics as d
    from derivation.model import THETA

    load = random_load(rng)
    th, td, tdd = (x[0] for x in random_states(rng, 1))
    g = rng.normal(size=3)
    vals = dict(zip(THETA + d.THETA_DOT + d.THETA_DDOT + d.LOAD + d.GRAVITY,
                    [sp.Float(v, 30) for v in (*th, *td, *tdd, *load.parameters, *g)],
                    strict=True))

    def ev(exprs):
        return np.array([float(sp.sympify(e).xreplace(vals).evalf(25)) for e in exprs])

    lt = d.lagrange_terms()
    Q = d.generalized_forces()
    # E = S E_b, S test-side
    E = _rz(th[2]) @ _ry(th[1]) @ _rx(th[0]) @ ev(d.body_rate_map()).reshape(3, 3)
    T = equations.inverse_dynamics(th, td, tdd, load, g)
    np.testing.assert_allclose(T, np.linalg.solve(E.T, ev(Q)), rtol=1e-13, atol=1e-13)
    dQ = ev([sp.diff(q, p) for q in Q for p in d.LOAD]).reshape(3, 9)
    Y = equations.regressor(th, td, tdd, g)
    np.testing.assert_allclose(Y, np.linalg.solve(E.T, dQ), rtol=1e-13, atol=1e-13)
    t = equations.terms(th, td, load, g)
    np.testing.assert_allclose(t.mass_matrix.ravel(), ev(lt["M"]), rtol=1e-13, atol=1e-14)
    np.testing.assert_allclose(t.coriolis, ev(lt["c"]), rtol=1e-13, atol=1e-13)
    np.testing.assert_allclose(t.gravity_force, ev(lt["G"]), rtol=1e-13, atol=1e-13)
    np.testing.assert_allclose([t.kinetic, t.potential], ev([lt["K"], lt["V"]]), rtol=1e-13,
                               atol=1e-14)


def test_inverse_dynamics_forces_kernel(rng, paper):
    """The fused kernel: the same torque, forces with J^T f = T, the statics' n."""
    load = random_load(rng)
    th, td, tdd = random_states(rng, 30)
    c = paper.coefficient_tuple
    trig = [f(t) for t in th.T for f in (np.sin, np.cos)]
    out = gen.inverse_dynamics_forces(*c, *trig, *td.T, *tdd.T, *load.parameters, *G)
    T = equations.inverse_dynamics(th, td, tdd, load, G)
    np.testing.assert_allclose(out.torque, T, rtol=0, atol=1e-13 * np.abs(T).max())
    J = paper.angular_jacobian(th)
    np.testing.assert_allclose((np.swapaxes(J, -1, -2) @ out.min_norm[..., None])[..., 0], T,
                               rtol=0, atol=1e-11 * np.abs(T).max())
    np.testing.assert_allclose(out.direction, paper.null_direction(th), rtol=0, atol=1e-14)
    ref = paper.leg_forces(th, T).forces
    np.testing.assert_allclose(out.min_norm, ref, rtol=0, atol=1e-10 * np.abs(ref).max())


# ----------------------------------------------------------------------- the load


def test_rigid_load_validation():
    with pytest.raises(InputError, match="shape"):
        RigidLoad(np.eye(2), np.zeros(3))
    with pytest.raises(InputError, match="symmetric"):
        RigidLoad([[1, 0.1, 0], [0, 1, 0], [0, 0, 1]], np.zeros(3))
    with pytest.raises(InputError, match="semi-definite"):
        RigidLoad(np.diag([1, 1, -1.0]), np.zeros(3))
    with pytest.raises(InputError, match="triangle"):
        RigidLoad(np.diag([1, 1, 3.0]), np.zeros(3))
    with pytest.raises(InputError, match="finite"):
        RigidLoad(np.eye(3), [0, np.nan, 0])
    with pytest.raises(InputError, match="first_moment"):
        RigidLoad(np.eye(3), np.zeros(4))
    RigidLoad(np.diag([1, 1, 3.0]), np.zeros(3), physical=False)
    with pytest.raises(InputError, match="RigidLoad"):
        equations.inverse_dynamics(np.zeros(3), np.zeros(3), np.zeros(3), "load")


def test_rigid_load_constructors():
    p = RigidLoad.point_mass(2.0, [0.0, 0.0, 0.5])
    np.testing.assert_allclose(p.inertia, np.diag([0.5, 0.5, 0.0]))
    np.testing.assert_allclose(p.first_moment, [0, 0, 1.0])
    q = RigidLoad.from_parameters(p.parameters)
    np.testing.assert_array_equal(q.inertia, p.inertia)
    both = p + q
    np.testing.assert_allclose(both.parameters, 2 * p.parameters)
    b = RigidLoad.box(12.0, [0.1, 0.2, 0.3], [0, 0, 0])
    np.testing.assert_allclose(np.diag(b.inertia), [0.13, 0.1, 0.05])


def test_gravity_torque_matches_statics(paper, rng):
    """A point mass held still: the dynamics' torque is statics.gravity_torque's."""
    from shoulder_sym.statics import forces as statics

    th = rng.uniform(-HALF, HALF, (10, 3))
    load = RigidLoad.point_mass(3.0, [0.4, 0.0, 0.0])
    T = equations.inverse_dynamics(th, np.zeros(3), np.zeros(3), load,
                                   (0, 0, -statics.GRAVITY))
    np.testing.assert_allclose(T, statics.gravity_torque(th, 3.0, 0.4), rtol=0, atol=1e-13)
