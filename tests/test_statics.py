"""Statics (shoulder_sym.statics.forces): angular Jacobian, null direction, leg forces, preload,
torque capacity, stiffness, the maps, and the generated C kernels against numpy.

Oracles are independent of the code under test: finite differences of the IK along base
rotations exp([w]x) S, the torques of the geometry's leg lines, scipy's linprog over the
full force vector, a brute-force direction sweep of the force box's support function, and
SymPy evaluation of the derivation.
"""

from __future__ import annotations

import ctypes
import json
import math
from importlib import resources
from pathlib import Path

import numpy as np
import pytest
from scipy.optimize import linprog
from shoulder_sym.generated import kinematics as gen

from shoulder_sym import Coefficients, InputError, Shoulder
from shoulder_sym.cli import app as cli
from shoulder_sym.kinematics import forward
from shoulder_sym.statics import forces as statics
from shoulder_sym.statics.forces import ForceStatus

from .cbuild import shared_library

PAPER_C = Coefficients.paper().as_tuple()  # A..G (m^2)

HALF = math.pi / 6


def _poses(rng, n, half=HALF):
    return rng.uniform(-half, half, (n, 3))


def _rot(theta) -> np.ndarray:
    """S = Rz Ry Rx written out here (test-side, independent of the generated code)."""
    tx, ty, tz = theta
    cx, sx, cy, sy, cz, sz = (math.cos(tx), math.sin(tx), math.cos(ty), math.sin(ty),
                              math.cos(tz), math.sin(tz))
    Rx = np.array([[1, 0, 0], [0, cx, -sx], [0, sx, cx]])
    Ry = np.array([[cy, 0, sy], [0, 1, 0], [-sy, 0, cy]])
    Rz = np.array([[cz, -sz, 0], [sz, cz, 0], [0, 0, 1]])
    return Rz @ Ry @ Rx


def _angles(S) -> np.ndarray:
    return np.array([math.atan2(S[2, 1], S[2, 2]), math.atan2(-S[2, 0], math.hypot(S[0, 0],
                                                                               S[1, 0])),
                     math.atan2(S[1, 0], S[0, 0])])


def _expm(w) -> np.ndarray:
    """exp([w]x) by Rodrigues."""
    a = np.linalg.norm(w)
    if a == 0:
        return np.eye(3)
    k = np.asarray(w) / a
    K = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
    return np.eye(3) + math.sin(a) * K + (1 - math.cos(a)) * K @ K


def _rate_fd(s: Shoulder, theta, w, h=1e-5) -> np.ndarray:
    """d rho / dt along S(t) = exp([w t]x) S(theta) at t = 0, 4th-order central difference."""
    S = _rot(theta)

    def rho(t):
        return s.ik(_angles(_expm(np.asarray(w) * t) @ S))

    return (8 * (rho(h) - rho(-h)) - (rho(2 * h) - rho(-2 * h))) / (12 * h)


# ----------------------------------------------------------------------------- kinematics


def test_angular_jacobian_is_the_ik_rate_along_base_rotations(paper, rng):
    """J e_j = d rho/dt along exp([e_j t]x) S: omega is the base-frame angular velocity."""
    worst = 0.0
    for th in _poses(rng, 20):
        J = paper.angular_jacobian(th)
        fd = np.stack([_rate_fd(paper, th, e) for e in np.eye(3)], axis=-1)
        worst = max(worst, float(np.max(np.abs(J - fd))))
    assert worst < 1e-10  # |J| ~ 0.05 m/rad; difference error ~ h^4 and 1e-17 / h


def test_euler_rate_map_links_the_two_jacobians(paper, rng):
    th = _poses(rng, 1000)
    E = paper.euler_rate_map(th)
    assert np.max(np.abs(paper.angular_jacobian(th) @ E - paper.jacobian(th))) < 1e-15
    h = 1e-6  # and E's columns are vee(dS/dtheta_j S^T), by central differences
    for i, t in enumerate(th[:5]):
        for j in range(3):
            dt = np.eye(3)[j] * h
            W = (_rot(t + dt) - _rot(t - dt)) / (2 * h) @ _rot(t).T
            assert np.max(np.abs([W[2, 1], W[0, 2], W[1, 0]] - E[i, :, j])) < 1e-9


def test_null_direction_is_unit_left_null_and_the_three_leg_share(paper, rng):
    th = _poses(rng, 20_000)
    n = paper.null_direction(th)
    J = paper.angular_jacobian(th)
    assert np.max(np.abs(np.einsum("...i,...ij->...j", n, J))) < 1e-16
    assert np.max(np.abs(np.linalg.norm(n, axis=-1) - 1)) < 1e-15
    assert np.max(np.abs(paper.null_direction([0.0, 0.0, 0.0]) - 0.5)) < 1e-15
    # |n_k| = |det J3| / sqrt(det J^T J) without leg k (Cauchy-Binet, numpy determinants)
    c = paper.coefficient_tuple
    share = np.stack([forward.three_leg_share(c, th, k) for k in range(4)], axis=-1)
    assert np.max(np.abs(np.abs(n) - np.abs(share))) < 1e-12
    # the redundancy residual of the FK checks projects on this n, with this sign
    rho = paper.ik(th) + rng.normal(0, 1e-4, (len(th), 4))
    _, red, legs, _ = forward.leg_check(paper.coefficient_tuple, rho, th)
    assert np.max(np.abs(red - np.sum(n * legs, axis=-1))) < 1e-16


def test_null_direction_sign_is_continuous_over_the_workspace(paper):
    """On a 2-degree grid of +-30 deg no neighbour pair flips: n . n' > 0.9 along each axis."""
    ax = np.radians(np.arange(-30, 31, 2))
    g = np.stack(np.meshgrid(ax, ax, ax, indexing="ij"), axis=-1)
    n = paper.null_direction(g)
    for k in range(3):
        a = np.take(n, range(len(ax) - 1), axis=k)
        b = np.take(n, range(1, len(ax)), axis=k)
        assert np.min(np.sum(a * b, axis=-1)) > 0.9


def test_angular_velocity_from_leg_rates(paper, rng):
    th = _poses(rng, 500)
    w = rng.normal(0, 1, (500, 3))
    r = rng.normal(0, 1e-3, 500)
    rd = (paper.angular_jacobian(th) @ w[..., None])[..., 0] + r[:, None] * paper.null_direction(th)
    omega, red = paper.angular_velocity(th, rd)
    assert np.max(np.abs(omega - w)) < 1e-12
    assert np.max(np.abs(red - r)) < 1e-15
    # along a real motion the rates are consistent: redundancy ~ 0, omega = E theta_dot
    t0, tdot = th[0], np.array([0.3, -0.2, 0.5])
    h = 1e-5
    rd_fd = (paper.ik(t0 + h * tdot) - paper.ik(t0 - h * tdot)) / (2 * h)
    omega, red = paper.angular_velocity(t0, rd_fd)
    assert np.max(np.abs(omega - paper.euler_rate_map(t0) @ tdot)) < 1e-9
    assert abs(red) < 1e-11


def test_stiffness_is_the_leg_spring_energy(paper, rng):
    k = np.array([1e6, 2e6, 1.5e6, 0.8e6])
    for th in _poses(rng, 10):
        K = paper.stiffness(th, k)
        assert np.max(np.abs(K - K.T)) < 1e-15 * np.max(np.abs(K))
        w = rng.normal(0, 1, 3)
        d = _rate_fd(paper, th, w)  # leg stretch per rad of rotation about w
        assert math.isclose(w @ K @ w, float(np.sum(k * d * d)), rel_tol=1e-9)
    assert np.allclose(paper.stiffness(th, 2e6), 2 * paper.stiffness(th, 1e6), rtol=1e-15)


# ----------------------------------------------------------------------------- forces


def _leg_lines(g, theta):
    """(moment arms (P - centre) and unit leg directions u = (P - A)/|P - A|) of Geometry g."""
    sa, ca = math.sin(g.alpha), math.cos(g.alpha)
    A = np.array([[g.lb * sa, -g.lb * ca, 0], [-g.lb * sa, -g.lb * ca, 0],
                  [-g.lb * sa, g.lb * ca, 0], [g.lb * sa, g.lb * ca, 0]])
    S = _rot(theta)
    P = [S @ np.array([0, -g.ld, -g.lk]), S @ np.array([0, g.ld, -g.lk])]
    arm = np.array([P[0], P[0], P[1], P[1]])
    d = arm + np.array([0, 0, g.lp]) - A
    return arm, d / np.linalg.norm(d, axis=-1, keepdims=True)


def test_forces_produce_the_torque_through_the_leg_lines(other_geometry, rng):
    """Pushing legs along their lines: sum_i f_i (P_i - c) x u_i equals the torque asked for
    (the sign and frame conventions), and J^T f - tau <= 1e-12 |tau|."""
    s = Shoulder.from_geometry(other_geometry)
    th = _poses(rng, 200)
    tau = rng.normal(0, 5, (200, 3))
    p = rng.uniform(-300, 300, 200)
    out = s.leg_forces(th, tau, preload=p)
    assert np.all(out.status == ForceStatus.OK)
    J = s.angular_jacobian(th)
    err = np.linalg.norm(np.einsum("...ij,...i->...j", J, out.forces) - tau, axis=-1)
    assert np.max(err / np.linalg.norm(tau, axis=-1)) < 1e-12
    for i in range(20):
        arm, u = _leg_lines(other_geometry, th[i])
        geo = np.sum(out.forces[i][:, None] * np.cross(arm, u), axis=0)
        assert np.max(np.abs(geo - tau[i])) < 1e-12 * np.linalg.norm(tau[i]) + 1e-13 * abs(p[i])
    # the minimum-norm part is orthogonal to n and the preload is n . f
    assert np.max(np.abs(np.sum(out.min_norm * out.direction, -1))) < 1e-12
    assert np.max(np.abs(np.sum(out.forces * out.direction, -1) - p)) < 1e-11


def test_gravity_torque_holds_the_arm(rng):
    """The legs' torque cancels the weight's moment -(S a d) x m g about the centre."""
    for th in _poses(rng, 5):
        a = rng.normal(0, 1, 3)
        r = _rot(th) @ (a / np.linalg.norm(a)) * 0.3
        tau = statics.gravity_torque(th, 2.0, 0.3, axis=a)
        assert np.max(np.abs(tau + np.cross(r, [0, 0, -2.0 * statics.GRAVITY]))) < 1e-14
    batch = statics.gravity_torque(_poses(rng, 4).reshape(2, 2, 3), 2.0, 0.3)
    assert batch.shape == (2, 2, 3) and np.all(batch[..., 2] == 0)
    with pytest.raises(InputError, match="mass"):
        statics.gravity_torque([0, 0, 0], -1.0, 0.3)
    with pytest.raises(InputError, match="axis"):
        statics.gravity_torque([0, 0, 0], 1.0, 0.3, axis=(0, 0, 0))


def test_virtual_work(paper, rng):
    """f . rho_dot = tau . omega on random motions exp([w t]x) S (rates by differences)."""
    for th in _poses(rng, 20):
        w, tau = rng.normal(0, 1, 3), rng.normal(0, 5, 3)
        f = paper.leg_forces(th, tau, preload=rng.uniform(-100, 100)).forces
        assert math.isclose(f @ _rate_fd(paper, th, w), tau @ w, rel_tol=1e-8, abs_tol=1e-9)


def _random_limits(rng):
    f_min = rng.uniform(-300, 50, 4)
    return f_min, f_min + rng.uniform(50, 600, 4)


def test_preload_interval_and_margin_against_linprog(paper, rng):
    """Over the full force vector f (no parametrisation): min / max of n . f subject to
    J^T f = tau and the box give the preload interval; max t with the box shrunk by t gives
    the margin. Seeded random poses, torques and per-leg limits; both feasible and
    infeasible cases occur."""
    kinds = set()
    for _ in range(60):
        th = _poses(rng, 1)[0]
        tau = rng.normal(0, 8, 3)
        lo, hi = _random_limits(rng)
        out = paper.leg_forces(th, tau, limits=(lo, hi))
        J, n = paper.angular_jacobian(th), paper.null_direction(th)
        bounds = list(zip(lo, hi, strict=True))
        ends = [linprog(sgn * n, A_eq=J.T, b_eq=tau, bounds=bounds, method="highs")
                for sgn in (1, -1)]
        feasible = ends[0].status == 0
        assert ends[0].status in (0, 2)
        marg = linprog(np.r_[0, 0, 0, 0, -1.0], A_eq=np.c_[J.T, np.zeros(3)], b_eq=tau,
                       A_ub=np.r_[np.c_[-np.eye(4), np.ones(4)], np.c_[np.eye(4), np.ones(4)]],
                       b_ub=np.r_[-lo, hi], bounds=[(None, None)] * 5, method="highs")
        assert marg.status == 0
        assert abs(out.margin - (-marg.fun)) < 1e-7
        if abs(marg.fun) < 1e-6:
            continue  # borderline: feasibility is a tie
        kinds.add(feasible)
        assert bool(out.feasible) == feasible
        if feasible:
            assert abs(out.low - ends[0].fun) < 1e-7 and abs(out.high + ends[1].fun) < 1e-7
            f = out.forces
            assert np.all(f >= lo - 1e-9) and np.all(f <= hi + 1e-9)
            assert abs(statics.margin(f, lo, hi) - (-marg.fun)) < 1e-7
        else:
            assert out.low > out.high and np.all(np.isnan(out.forces))
            assert out.status == ForceStatus.INFEASIBLE
    assert kinds == {True, False}


def test_preload_is_vectorised_and_a_given_preload_is_checked(paper, rng):
    th = _poses(rng, 300)
    tau = rng.normal(0, 8, (300, 3))
    lim = (-150.0, np.array([200.0, 150.0, 250.0, 120.0]))
    batch = paper.leg_forces(th, tau, limits=lim)
    one = [paper.leg_forces(th[i], tau[i], limits=lim) for i in range(0, 300, 37)]
    for k, o in zip(range(0, 300, 37), one, strict=True):
        assert o.preload == batch.preload[k] and o.status == batch.status[k]
    assert 0 < np.mean(batch.feasible) < 1
    inside = paper.leg_forces(th, tau, limits=lim, preload=(batch.low + batch.high) / 2)
    assert np.array_equal(inside.feasible, batch.feasible)
    outside = paper.leg_forces(th, tau, limits=lim, preload=batch.high + 1.0)
    assert not np.any(outside.feasible)


@pytest.mark.parametrize("bad", ["x", True, np.bool_(False), [1.0, "a"], np.nan, [0.0, np.inf],
                                 1 + 2j, None])
def test_a_bad_preload_is_an_input_error(paper, bad):
    th, tau = np.array([0.1, 0.0, -0.2]), np.array([1.0, 2.0, 3.0])
    if bad is None:  # the default: no preload
        assert paper.leg_forces(th, tau, preload=bad).preload == 0.0
        return
    with pytest.raises(InputError, match="preload"):
        paper.leg_forces(th, tau, preload=bad)
    assert paper.leg_forces(th, tau, preload=np.int64(3)).preload == 3.0


# ----------------------------------------------------------------------------- capacity


def _fibonacci(n) -> np.ndarray:
    k = np.arange(n) + 0.5
    z = 1 - 2 * k / n
    phi = math.pi * (1 + 5**0.5) * k
    r = np.sqrt(1 - z * z)
    return np.stack([r * np.cos(phi), r * np.sin(phi), z], axis=-1)


def _ray_lp(J, lo, hi, d):
    """max t >= 0 with J^T f = t d and lo <= f <= hi (linprog over (f, t)); 0 when
    tau = 0 is not reachable (then no segment from 0 is)."""
    zero = linprog(np.zeros(4), A_eq=J.T, b_eq=np.zeros(3), bounds=list(zip(lo, hi, strict=True)),
                   method="highs")
    if zero.status == 2:
        return 0.0
    res = linprog(np.r_[0, 0, 0, 0, -1.0], A_eq=np.c_[J.T, -d], b_eq=np.zeros(3),
                  bounds=list(zip(lo, hi, strict=True)) + [(0, None)], method="highs")
    assert res.status == 0
    return -res.fun


def _sweep_min(h_of, U):
    """min over unit directions of h: a 20 000-direction sweep, refined four times around its
    ten best directions (cones of 3, 0.3, 0.03 and 0.003 sweep spacings)."""
    best = h_of(U)
    cands, vals = [U], [best]
    for width in (0.08, 0.008, 0.0008, 0.00008):
        top = cands[-1][np.argsort(vals[-1])[:10]]
        rng = np.random.default_rng(7)
        V = (top[:, None, :] + width * rng.normal(0, 1, (10, 2000, 3))).reshape(-1, 3)
        V /= np.linalg.norm(V, axis=-1, keepdims=True)
        cands.append(V)
        vals.append(h_of(V))
    return max(min(float(v.min()) for v in vals), 0.0)


CAP_LIMITS = [(np.full(4, -400.0), np.full(4, 400.0)),
              (np.array([-200.0, -300, -100, -250]), np.array([350.0, 150, 400, 300])),
              (np.full(4, 20.0), np.full(4, 400.0))]


@pytest.mark.parametrize("which", range(len(CAP_LIMITS)))
def test_capacity_against_a_direction_sweep_and_linprog(paper, rng, which):
    """radius = min over 20 000 directions u of max_{f in box} (J u) . f (brute force, the
    box's support written per leg) within the sweep's resolution, never above it; the ray
    lengths of torque_reach and the per-axis values equal linprog's."""
    lo, hi = CAP_LIMITS[which]
    U = _fibonacci(20_000)
    ths = [np.zeros(3), *_poses(rng, 2)]
    for th in ths:
        cap = paper.torque_capacity(th, (lo, hi))
        J = paper.angular_jacobian(th)

        def h4(V, J=J, lo=lo, hi=hi):  # support of J^T box: max over f of (J u) . f
            Ju = V @ J.T
            return np.sum(np.maximum(Ju * lo, Ju * hi), axis=-1)

        sweep = _sweep_min(h4, U)
        assert sweep >= cap.radius - 1e-12
        assert sweep <= cap.radius * 1.001 + 1e-9
        for d in rng.normal(0, 1, (4, 3)):
            d /= np.linalg.norm(d)
            t = _ray_lp(J, lo, hi, d)
            assert abs(float(statics.torque_reach(PAPER_C, th, d, (lo, hi))) - t) \
                < 1e-7 * max(t, 1)
            assert t >= cap.radius - 1e-9
        for k in range(3):
            e = np.eye(3)[k]
            t = min(_ray_lp(J, lo, hi, e), _ray_lp(J, lo, hi, -e))
            assert abs(cap.per_axis[k] - t) < 1e-7 * max(t, 1)
        for e in range(4):  # three legs: leg e's force held at 0
            lo3, hi3 = lo.copy(), hi.copy()
            lo3[e] = hi3[e] = 0.0
            sweep3 = _sweep_min(lambda V, e=e, J=J: h4(V, np.delete(J, e, 0), np.delete(lo, e),
                                                       np.delete(hi, e)), U)
            assert sweep3 >= cap.three_legs[e] - 1e-12
            assert sweep3 <= cap.three_legs[e] * 1.001 + 1e-9
            d = rng.normal(0, 1, 3)
            d /= np.linalg.norm(d)
            t3 = _ray_lp(J, lo3, hi3, d)
            legs = tuple(k for k in range(4) if k != e)
            assert abs(float(statics.torque_reach(PAPER_C, th, d, (lo, hi), legs)) - t3) \
                < 1e-7 * max(t3, 1)
        assert np.all(cap.three_legs <= cap.radius + 1e-12)


def test_capacity_push_only_needs_the_fourth_leg(paper):
    """One-sided limits: only the preload (four legs) reaches tau = 0, at home."""
    cap = paper.torque_capacity(np.zeros(3), (20.0, 400.0))
    assert cap.radius > 10 and np.all(cap.three_legs == 0)


def test_capacity_is_vectorised(paper, rng):
    th = _poses(rng, 50).reshape(5, 10, 3)
    cap = paper.torque_capacity(th, (-400, 400))
    assert cap.radius.shape == (5, 10) and cap.three_legs.shape == (5, 10, 4)
    assert cap.per_axis.shape == (5, 10, 3)
    one = paper.torque_capacity(th[2, 3], (-400, 400))
    assert one.radius == cap.radius[2, 3]


# ----------------------------------------------------------------------------- bad input


@pytest.mark.parametrize("call, match", [
    (lambda s: s.leg_forces([0, 0], [0, 0, 1]), "theta"),
    (lambda s: s.leg_forces([0, 0, 0], [0, 1]), "torque"),
    (lambda s: s.leg_forces([0, 0, np.nan], [0, 0, 1]), "theta must be finite"),
    (lambda s: s.leg_forces([0, 0, 0], [np.nan, 0, 1]), "torque must be finite"),
    (lambda s: s.leg_forces(np.zeros((2, 3)), np.zeros((3, 3))), "broadcast"),
    (lambda s: s.leg_forces([0, 0, 0], [0, 0, 1], preload=np.nan), "preload"),
    (lambda s: s.leg_forces([0, 0, 0], [0, 0, 1], limits=(10, 10)), "f_min < f_max"),
    (lambda s: s.leg_forces([0, 0, 0], [0, 0, 1], limits=(0, [1, 2, -1, 3])), "leg 3"),
    (lambda s: s.leg_forces([0, 0, 0], [0, 0, 1], limits=(np.nan, 10)), "f_min must be finite"),
    (lambda s: s.leg_forces([0, 0, 0], [0, 0, 1], limits=5.0), "pair"),
    (lambda s: s.leg_forces([0, 0, 0], [0, 0, 1], limits=(0, [1, 2, 3])), "f_max"),
    (lambda s: s.torque_capacity([0, 0, 0], (100, -100)), "f_min < f_max"),
    (lambda s: s.torque_capacity([0, 0, 0, 0], (-1, 1)), "theta"),
    (lambda s: s.stiffness([0, 0, 0], 0.0), "leg_stiffness"),
    (lambda s: s.stiffness([0, 0, 0], [1, 2]), "leg_stiffness"),
    (lambda s: s.angular_velocity([0, 0, 0], [0, 0, 0]), "rho_dot"),
    (lambda s: s.angular_velocity([0, 0, 0], [0, 0, np.inf, 0]), "rho_dot must be finite"),
    (lambda s: s.angular_jacobian("abc"), "theta"),
    (lambda s: s.null_direction([[0, 0]]), "theta"),
])
def test_bad_inputs_are_named(paper, call, match):
    with pytest.raises(InputError, match=match):
        call(paper)


def test_singular_pose_is_flagged_not_solved(paper):
    """J loses rank on surfaces far outside the workspace, e.g. near this pose (found by
    minimising sigma_min / sigma_max from a random search); there the forces are NaN with
    status SINGULAR, never a wrong answer. (theta_y = 90 deg is only an Euler-angle
    singularity: J, in omega, stays regular there.)"""
    th = np.array([[0.0, 0.0, 0.0], [1.7894223320912346, 0.27608032495899026, math.pi / 2],
                   [0.3, math.pi / 2, 0.2]])
    sv = np.linalg.svd(paper.angular_jacobian(th), compute_uv=False)
    assert sv[1, -1] / sv[1, 0] < statics.SINGULAR_RCOND and sv[2, -1] / sv[2, 0] > 0.01
    out = paper.leg_forces(th, [1.0, 2.0, 3.0], limits=(-400, 400))
    assert out.status.tolist() == [ForceStatus.OK, ForceStatus.SINGULAR, ForceStatus.OK]
    assert np.all(np.isnan(out.forces[1])) and np.all(np.isfinite(out.forces[[0, 2]]))


# ----------------------------------------------------------------------------- C and SymPy


@pytest.fixture(scope="module")
def clib(tmp_path_factory):
    """The generated C compiled on its own (as setup.py builds it) and loaded by ctypes."""
    src = Path(str(resources.files("shoulder_sym.generated") / "shoulder_gen.c"))
    out = tmp_path_factory.mktemp("cstatics") / "libshoulder.so"
    return shared_library(out, {"gen": (src, [])})


def _c_call(lib, name, c, theta, size, coefficients=True):
    fn = getattr(lib, f"shoulder_gen_{name}")
    out = np.empty((len(theta), size))
    coef = (ctypes.c_double * 7)(*c)
    buf = (ctypes.c_double * size)()
    for i, t in enumerate(theta):
        th = (ctypes.c_double * 3)(*t)
        fn(*((coef, th, buf) if coefficients else (th, buf)))
        out[i] = buf[:]
    return out


def test_generated_c_statics_kernels_match_numpy(paper, clib, rng):
    """Same CSE, -ffp-contract=off: bit-identical to the numpy module."""
    th = _poses(rng, 3000, half=math.pi / 3)
    c = paper.coefficient_tuple
    cases = [("angular_jacobian", 12, True, gen.angular_jacobian(*c, *th.T).reshape(-1, 12)),
             ("null_direction", 4, True, gen.null_direction(*c, *th.T)),
             ("euler_rate_map", 9, False, gen.euler_rate_map(*th.T).reshape(-1, 9)),
             ("rotation_matrix", 9, False, gen.rotation_matrix(*th.T).reshape(-1, 9))]
    for name, size, coef, ref in cases:
        got = _c_call(clib, name, c, th, size, coef)
        assert np.array_equal(got, ref), name


def test_generated_statics_against_sympy(paper, rng):
    sp = pytest.importorskip("sympy")
    from derivation import statics as dstat
    from derivation.model import COEFFICIENT_SYMBOLS, THETA

    mpmath = pytest.importorskip("mpmath")
    J, n = dstat.angular_jacobian_expressions(), dstat.null_direction_expressions()
    E = tuple(dstat.euler_rate_map())
    exact = sp.lambdify(COEFFICIENT_SYMBOLS + THETA, [*J, *n, *E], modules="mpmath", cse=True)
    with mpmath.workdps(30):
        for th in _poses(rng, 5):
            ref = np.array([float(v) for v in exact(*map(mpmath.mpf, [*PAPER_C, *th]))])
            got = np.r_[paper.angular_jacobian(th).ravel(), paper.null_direction(th),
                        paper.euler_rate_map(th).ravel()]
            assert np.max(np.abs(got - ref)) < 1e-15


# ----------------------------------------------------------------------------- CLI, example


@pytest.mark.parametrize("kind", ["cond", "capacity", "detectable", "stiffness"])
def test_workspace_map_cli(tmp_path, kind, paper):
    js = tmp_path / "map.json"
    png = tmp_path / "map.png"
    args = ["workspace", "--map", kind, "--slice", "theta_x=5", "--half-range", "40",
            "--step", "10", "--json", str(js)]
    if kind == "capacity":
        args += ["--plot", str(png)]
    assert cli.main(args) == 0
    data = json.loads(js.read_text())
    assert data["schema"] == "shoulder-sym/workspace-map/1"
    assert data["axes"] == ["theta_y", "theta_z"]
    assert np.allclose(data["grid_deg"], np.arange(-40, 41, 10), rtol=0, atol=1e-12)
    four = np.array(data["four_legs"])
    assert four.shape == (9, 9)
    th = np.radians([5.0, -40.0, 30.0])  # grid point (0, 7)
    if kind == "capacity":
        cap = paper.torque_capacity(th, (-400, 400))
        assert four[0, 7] == pytest.approx(cap.radius, rel=1e-14)
        assert data["worst_three"][0][7] == pytest.approx(cap.three_legs.min(), rel=1e-14)
        assert png.stat().st_size > 10_000
    if kind == "detectable":
        assert data["worst_three"] is None
        assert four[0, 7] == pytest.approx(np.min(np.abs(paper.null_direction(th))), rel=1e-14)
    else:  # the worst three legs are never better than all four
        three = np.array(data["worst_three"])
        assert np.all(three >= four) if kind == "cond" else np.all(three <= four)


def test_workspace_map_bad_slice(capsys):
    assert cli.main(["workspace", "--map", "cond", "--slice", "phi=3"]) == 2
    assert "--slice" in capsys.readouterr().err


def test_statics_example_runs(capsys):
    import statics_example

    assert statics_example.main(["-n", "500"]) == 0
    text = capsys.readouterr().out
    assert "INFEASIBLE" in text and "torque = (0.000, -5.884, -0.000) N m" in text
