"""Tests for shoulder_sym.study.trajectory (paper eqs 17-20).

Tolerances: boundary values (positions at knots, zero velocities at knots) are checked for
exact equality. Closed forms are compared to the eq 19 polynomial with rtol 1e-12. Velocity
and acceleration are compared to central finite differences with step 1e-5 s at
rtol 1e-6, atol 1e-8 (truncation error ~1e-10, rounding ~1e-11).
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from shoulder_sym.study.trajectory import (
    DEFAULT_KNOTS,
    PAPER_TF,
    PAPER_THETA0,
    PAPER_THETAF,
    Knots,
    cubic,
    cubic_coefficients,
    cubic_derivatives,
    default_trajectory,
    evaluate,
    paper_cubic,
    via_points,
)

TH0 = np.array([-0.4, 0.3, -0.35])
THF = np.array([0.45, -0.4, 0.4])
TF = 5.0
FD_STEP = 1e-5
FD_TOL = {"rtol": 1e-6, "atol": 1e-8}


# --------------------------------------------------------------------------- single cubic


def test_cubic_boundary_conditions_exact() -> None:
    # eqs 17 and 18, bit for bit.
    pos, vel, _ = cubic_derivatives(TH0, THF, TF, [0.0, TF])
    np.testing.assert_array_equal(pos[0], TH0)
    np.testing.assert_array_equal(pos[1], THF)
    np.testing.assert_array_equal(vel, np.zeros((2, 3)))


def test_cubic_clamped_hold_outside_interval() -> None:
    pos, vel, acc = cubic_derivatives(TH0, THF, TF, [-1.0, TF + 1.0])
    np.testing.assert_array_equal(pos, np.stack([TH0, THF]))
    np.testing.assert_array_equal(vel, 0.0)
    np.testing.assert_array_equal(acc, 0.0)


def test_coefficients_eq20_hand_computation() -> None:
    # theta0 = 0.5, thetaf = 2, tf = 2: d = 1.5, a2 = 3 * 1.5 / 4, a3 = -2 * 1.5 / 8 (exact).
    a0, a1, a2, a3 = cubic_coefficients(0.5, 2.0, 2.0)
    assert (float(a0), float(a1), float(a2), float(a3)) == (0.5, 0.0, 1.125, -0.375)
    a0, a1, a2, a3 = cubic_coefficients(TH0, THF, TF)
    d = np.array([0.85, -0.7, 0.75])
    np.testing.assert_array_equal(a0, TH0)
    np.testing.assert_array_equal(a1, 0.0)
    np.testing.assert_allclose(a2, 3.0 * d / 25.0, rtol=1e-12)
    np.testing.assert_allclose(a3, -2.0 * d / 125.0, rtol=1e-12)


def test_cubic_matches_eq19_polynomial() -> None:
    a0, a1, a2, a3 = cubic_coefficients(TH0, THF, TF)
    t = np.linspace(0.0, TF, 101)[:, None]
    pos, vel, acc = cubic_derivatives(TH0, THF, TF, t[:, 0])
    np.testing.assert_allclose(pos, a0 + a1 * t + a2 * t**2 + a3 * t**3, rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(vel, a1 + 2 * a2 * t + 3 * a3 * t**2, rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(acc, 2 * a2 + 6 * a3 * t, rtol=1e-12, atol=1e-15)


def test_cubic_finite_differences() -> None:
    t = np.linspace(0.1, TF - 0.1, 37)
    _, vel, acc = cubic_derivatives(TH0, THF, TF, t)
    fd_vel = (cubic(TH0, THF, TF, t + FD_STEP) - cubic(TH0, THF, TF, t - FD_STEP)) / (2 * FD_STEP)
    fd_acc = (cubic(TH0, THF, TF, t + FD_STEP, 1) - cubic(TH0, THF, TF, t - FD_STEP, 1)) / (
        2 * FD_STEP
    )
    np.testing.assert_allclose(vel, fd_vel, **FD_TOL)
    np.testing.assert_allclose(acc, fd_acc, **FD_TOL)


def test_cubic_derivative_argument() -> None:
    t = np.linspace(-1.0, TF + 1.0, 9)
    for k, expected in enumerate(cubic_derivatives(TH0, THF, TF, t)):
        np.testing.assert_array_equal(cubic(TH0, THF, TF, t, derivative=k), expected)


@pytest.mark.parametrize(("theta0", "thetaf"), [(-0.3, 0.4), (0.5, -0.2)])
def test_cubic_scalar_segment_monotonic(theta0: float, thetaf: float) -> None:
    t = np.linspace(0.0, 3.0, 1001)
    pos, vel, _ = cubic_derivatives(theta0, thetaf, 3.0, t)
    sign = np.sign(thetaf - theta0)
    assert (sign * np.diff(pos) > 0).all()
    assert (sign * vel[1:-1] > 0).all()
    assert pos.min() == min(theta0, thetaf) and pos.max() == max(theta0, thetaf)


def test_cubic_shapes_broadcast() -> None:
    assert cubic(0.1, 0.2, 1.0, 0.5).shape == ()
    assert cubic(TH0, THF, TF, np.zeros((4, 5))).shape == (4, 5, 3)
    assert cubic(np.zeros((2, 3)), THF, TF, np.zeros(7), 2).shape == (7, 2, 3)
    assert cubic(0.0, THF, TF, 1.0).shape == (3,)
    for arr in cubic_coefficients(np.zeros((2, 1)), THF, TF):
        assert arr.shape == (2, 3)


# --------------------------------------------------------------------------- via points

TIMES = np.array([0.0, 1.0, 2.5, 3.0, 4.2])
THETAS = np.array(
    [
        [0.0, 0.0, 0.0],
        [0.3, -0.2, 0.1],
        [-0.1, 0.4, -0.3],
        [0.2, 0.1, 0.0],
        [-0.35, -0.3, 0.25],
    ]
)


def test_via_points_knots_exact() -> None:
    traj = via_points(TIMES, THETAS, 0.01)
    assert traj.t[0] == TIMES[0] and traj.t[-1] == TIMES[-1]
    for time, theta in zip(TIMES, THETAS, strict=True):
        (i,) = np.flatnonzero(traj.t == time)  # the knot time is a sample exactly, once
        np.testing.assert_array_equal(traj.theta[i], theta)
        np.testing.assert_array_equal(traj.theta_dot[i], 0.0)
    np.testing.assert_allclose(np.diff(traj.t), 0.01, rtol=1e-9)
    assert traj.theta.shape == traj.theta_dot.shape == traj.theta_ddot.shape == (421, 3)


def test_evaluate_knots_exact_and_hold() -> None:
    pos, vel, acc = evaluate(TIMES, THETAS, TIMES)
    np.testing.assert_array_equal(pos, THETAS)
    np.testing.assert_array_equal(vel, 0.0)
    pos, vel, acc = evaluate(TIMES, THETAS, [-2.0, 10.0])
    np.testing.assert_array_equal(pos, THETAS[[0, -1]])
    np.testing.assert_array_equal(vel, 0.0)
    np.testing.assert_array_equal(acc, 0.0)
    assert evaluate(TIMES, THETAS, np.zeros((2, 4)))[0].shape == (2, 4, 3)


def test_evaluate_segments_are_eq20_cubics() -> None:
    for i in range(TIMES.size - 1):
        t = np.linspace(TIMES[i], TIMES[i + 1], 23)[1:-1]
        h = TIMES[i + 1] - TIMES[i]
        expected = cubic_derivatives(THETAS[i], THETAS[i + 1], h, t - TIMES[i])
        for got, want in zip(evaluate(TIMES, THETAS, t), expected, strict=True):
            np.testing.assert_allclose(got, want, rtol=1e-12, atol=1e-15)


def test_evaluate_finite_differences() -> None:
    # Interior points of each segment only: the acceleration jumps at the knots.
    t = np.concatenate(
        [np.linspace(a + 0.05, b - 0.05, 11) for a, b in zip(TIMES[:-1], TIMES[1:], strict=True)]
    )
    _, vel, acc = evaluate(TIMES, THETAS, t)
    up, down = evaluate(TIMES, THETAS, t + FD_STEP), evaluate(TIMES, THETAS, t - FD_STEP)
    np.testing.assert_allclose(vel, (up[0] - down[0]) / (2 * FD_STEP), **FD_TOL)
    np.testing.assert_allclose(acc, (up[1] - down[1]) / (2 * FD_STEP), **FD_TOL)


def test_via_points_span_not_multiple_of_period() -> None:
    traj = via_points([0.0, 0.333, 1.05], np.zeros((3, 2)) + [[0.0], [1.0], [0.0]], 0.1)
    assert traj.t[-1] == 1.05
    np.testing.assert_array_equal(traj.theta[-1], 0.0)
    assert traj.t.size == 12 and math.isclose(traj.t[-1] - traj.t[-2], 0.05, rel_tol=1e-9)
    assert traj.theta.shape == (12, 2)


@settings(max_examples=60, deadline=None)
@given(
    start=st.integers(-500, 500),
    steps=st.lists(st.integers(1, 300), min_size=1, max_size=6),
    period=st.sampled_from([0.001, 0.01, 0.02, 0.05, 0.1, 0.25, 1 / 3]),
)
def test_via_points_grid_knots_land_exactly(start: int, steps: list[int], period: float) -> None:
    # Knot times written as decimal numbers that are multiples of period (up to rounding).
    times = np.round((start + np.cumsum([0, *steps])) * period, 12)
    thetas = np.sin(np.arange(times.size * 3, dtype=float)).reshape(-1, 3) * 0.5
    traj = via_points(times, thetas, period)
    assert traj.t.size == sum(steps) + 1 and traj.t[-1] == times[-1]
    for time, theta in zip(times, thetas, strict=True):
        (i,) = np.flatnonzero(traj.t == time)
        np.testing.assert_array_equal(traj.theta[i], theta)
        np.testing.assert_array_equal(traj.theta_dot[i], 0.0)


def test_knots_copy_inputs() -> None:
    times = TIMES.copy()
    knots = Knots(times, THETAS)
    times[0] = -1.0  # the caller's array stays writable and Knots is unaffected
    assert knots.times[0] == 0.0 and not knots.times.flags.writeable


def test_trajectory_is_immutable() -> None:
    traj = via_points(TIMES, THETAS, 0.1)
    with pytest.raises(dataclasses.FrozenInstanceError):
        traj.t = np.zeros(3)  # type: ignore[misc]
    with pytest.raises(ValueError):
        traj.theta[0, 0] = 1.0


# --------------------------------------------------------------------------- study trajectories


def test_default_trajectory_in_workspace_and_near_home() -> None:
    traj = default_trajectory()
    assert np.abs(traj.theta).max() <= math.pi / 6
    assert np.linalg.norm(traj.theta, axis=1).min() <= 0.05
    # ... and away from the ends too (it passes near home mid-way).
    mid = (traj.t > 1.0) & (traj.t < 9.0)
    assert np.linalg.norm(traj.theta[mid], axis=1).min() <= 0.05
    # Every angle covers most of +-pi/6.
    assert (traj.theta.max(axis=0) >= 0.4).all() and (traj.theta.min(axis=0) <= -0.4).all()
    for time, theta in zip(DEFAULT_KNOTS.times, DEFAULT_KNOTS.thetas, strict=True):
        np.testing.assert_array_equal(traj.theta[traj.t == time], theta[None, :])
    assert traj.t[-1] == DEFAULT_KNOTS.times[-1]


def test_paper_cubic() -> None:
    traj = paper_cubic()
    assert traj.t.size == 501 and traj.t[0] == 0.0 and traj.t[-1] == PAPER_TF
    np.testing.assert_array_equal(traj.theta[0], PAPER_THETA0)
    np.testing.assert_array_equal(traj.theta[-1], PAPER_THETAF)
    np.testing.assert_array_equal(traj.theta_dot[[0, -1]], 0.0)
    np.testing.assert_allclose(
        traj.theta, cubic(PAPER_THETA0, PAPER_THETAF, PAPER_TF, traj.t), rtol=1e-12, atol=1e-15
    )
    assert np.abs(traj.theta).max() <= math.pi / 6


# --------------------------------------------------------------------------- bad input


@pytest.mark.parametrize(
    ("times", "match"),
    [
        ([0.0, 1.0, 1.0, 2.0], r"times\[2\] > times\[1\] = 1\.0, got times\[2\] = 1\.0"),
        ([0.0, 2.0, 1.0, 3.0], r"strictly increasing.*index 2"),
        ([0.0, 1.0, 2.0, -1.0], r"index 3"),
    ],
)
def test_non_increasing_times(times: list[float], match: str) -> None:
    with pytest.raises(ValueError, match=match):
        via_points(times, np.zeros((4, 3)), 0.1)
    with pytest.raises(ValueError, match=match):
        evaluate(times, np.zeros((4, 3)), 0.5)
    with pytest.raises(ValueError, match=match):
        Knots(np.array(times), np.zeros((4, 3)))


@pytest.mark.parametrize(
    ("thetas", "match"),
    [
        (np.zeros(4), r"thetas must have shape \(4, 3\) or \(4, k\).*got shape \(4,\)"),
        (np.zeros((3, 3)), r"thetas must have shape \(4, 3\).*got shape \(3, 3\)"),
        (np.zeros((4, 3, 1)), r"got shape \(4, 3, 1\)"),
    ],
)
def test_wrong_theta_shapes(thetas: np.ndarray, match: str) -> None:
    with pytest.raises(ValueError, match=match):
        via_points([0.0, 1.0, 2.0, 3.0], thetas, 0.1)


def test_wrong_times_shape() -> None:
    with pytest.raises(ValueError, match=r"times must be 1-D.*got shape \(1,\)"):
        via_points([0.0], np.zeros((1, 3)), 0.1)
    with pytest.raises(ValueError, match=r"times must be 1-D.*got shape \(2, 2\)"):
        evaluate(np.zeros((2, 2)), np.zeros((2, 3)), 0.0)


def test_unbroadcastable_cubic_ends() -> None:
    with pytest.raises(ValueError, match=r"theta0 and thetaf.*\(2,\) and \(3,\)"):
        cubic(np.zeros(2), np.zeros(3), 1.0, 0.5)
    with pytest.raises(ValueError, match=r"theta0 and thetaf.*\(2,\) and \(3,\)"):
        cubic_coefficients(np.zeros(2), np.zeros(3), 1.0)


def test_non_finite_rejected() -> None:
    with pytest.raises(ValueError, match=r"theta0 must contain only finite.*nan at index \(1,\)"):
        cubic([0.0, np.nan, 0.0], THF, TF, 1.0)
    with pytest.raises(ValueError, match=r"thetaf must contain only finite.*inf"):
        cubic_derivatives(TH0, [0.0, 0.0, np.inf], TF, 1.0)
    with pytest.raises(ValueError, match=r"^t must contain only finite.*nan"):
        cubic(TH0, THF, TF, [0.0, np.nan])
    with pytest.raises(ValueError, match=r"times must contain only finite.*nan at index \(1,\)"):
        via_points([0.0, np.nan, 2.0], np.zeros((3, 3)), 0.1)
    with pytest.raises(ValueError, match=r"thetas must contain only finite.*at index \(2, 0\)"):
        evaluate(TIMES, np.where(np.arange(15).reshape(5, 3) == 6, -np.inf, THETAS), 0.0)


@pytest.mark.parametrize("tf", [0.0, -1.0, np.nan, np.inf])
def test_bad_tf(tf: float) -> None:
    with pytest.raises(ValueError, match=r"tf must be a finite number > 0 \(s\); got"):
        cubic(TH0, THF, tf, 0.5)
    with pytest.raises(ValueError, match=r"tf must be a finite number > 0"):
        cubic_coefficients(TH0, THF, tf)


def test_tf_must_be_scalar() -> None:
    with pytest.raises(ValueError, match=r"tf must be a scalar \(s\); got shape \(2,\)"):
        cubic(TH0, THF, np.array([1.0, 2.0]), 0.5)  # type: ignore[arg-type]


@pytest.mark.parametrize("period", [0.0, -0.1, np.nan])
def test_bad_period(period: float) -> None:
    with pytest.raises(ValueError, match=r"period must be a finite number > 0 \(s\); got"):
        via_points(TIMES, THETAS, period)
    with pytest.raises(ValueError, match=r"period must be a finite number > 0"):
        default_trajectory(period)


def test_bad_derivative() -> None:
    with pytest.raises(ValueError, match=r"derivative must be 0, 1 or 2; got 3"):
        cubic(TH0, THF, TF, 0.5, derivative=3)  # type: ignore[arg-type]
