"""Cubic joint-space trajectories for the shoulder's orientation angles (paper eqs 17-20).

The paper exercises the forward kinematics along a cubic path in the orientation
angles ``theta = (theta_x, theta_y, theta_z)``:

* eq 17: ``theta(0) = theta0`` and ``theta(tf) = thetaf``;
* eq 18: ``theta_dot(0) = theta_dot(tf) = 0``;
* eq 19: ``theta(t) = a0 + a1 t + a2 t^2 + a3 t^3``;
* eq 20: ``a0 = theta0``, ``a1 = 0``, ``a2 = 3 (thetaf - theta0) / tf^2``,
  ``a3 = -2 (thetaf - theta0) / tf^3``.

Units throughout: angles in rad, times in s, velocities in rad/s, accelerations in rad/s^2.

Conventions shared by every evaluator here:

* Clamped hold: for ``t < 0`` the position is ``theta0`` and for ``t > tf`` it is ``thetaf``;
  velocity and acceleration are 0 there. On the closed interval ``[0, tf]`` the cubic is used,
  so the acceleration at ``t = 0`` and ``t = tf`` is the cubic's one-sided value.
* Exact ends: ``t = 0`` returns ``theta0`` and ``t = tf`` returns ``thetaf`` bit for bit, and
  the velocity there is exactly 0.
* Via points: one eq 19/20 cubic per segment, with zero velocity at every knot (eq 18 applied
  to each segment). At an interior knot the acceleration jumps; the value reported is the one
  of the segment that starts at that knot (the last knot uses the last segment).

The workspace bound ``|theta| <= pi/6`` is taken per angle. Each segment is monotone between
its two knots, so a via-point trajectory never leaves the per-angle range of its knots.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

__all__ = [
    "DEFAULT_KNOTS",
    "PAPER_TF",
    "PAPER_THETA0",
    "PAPER_THETAF",
    "Knots",
    "Trajectory",
    "cubic",
    "cubic_coefficients",
    "cubic_derivatives",
    "default_trajectory",
    "evaluate",
    "paper_cubic",
    "via_points",
]

FloatArray = NDArray[np.float64]

# Sample times closer than this fraction of the period to a knot are snapped onto it.
_SNAP_FRACTION = 1e-6


# --------------------------------------------------------------------------- validation


def _finite_array(name: str, value: ArrayLike) -> FloatArray:
    arr = np.asarray(value, dtype=np.float64)
    bad = ~np.isfinite(arr)
    if bad.any():
        idx = tuple(int(i) for i in np.argwhere(bad)[0])
        where = f" at index {idx}" if idx else ""
        raise ValueError(
            f"{name} must contain only finite values; got {float(arr[bad].flat[0])!r}{where}"
        )
    return arr


def _positive_scalar(name: str, value: float, unit: str) -> float:
    arr = np.asarray(value, dtype=np.float64)
    if arr.shape != ():
        raise ValueError(f"{name} must be a scalar ({unit}); got shape {arr.shape}")
    x = float(arr)
    if not (np.isfinite(x) and x > 0.0):
        raise ValueError(f"{name} must be a finite number > 0 ({unit}); got {value!r}")
    return x


def _check_knots(times: ArrayLike, thetas: ArrayLike) -> tuple[FloatArray, FloatArray]:
    t = _finite_array("times", times)
    if t.ndim != 1 or t.size < 2:
        raise ValueError(f"times must be 1-D with at least 2 entries (s); got shape {t.shape}")
    steps = np.diff(t)
    if (steps <= 0.0).any():
        i = int(np.argmax(steps <= 0.0)) + 1
        raise ValueError(
            f"times must be strictly increasing; expected times[{i}] > times[{i - 1}] = "
            f"{float(t[i - 1])!r}, got times[{i}] = {float(t[i])!r} at index {i}"
        )
    th = _finite_array("thetas", thetas)
    n = t.size
    if th.ndim != 2 or th.shape[0] != n:
        raise ValueError(f"thetas must have shape ({n}, 3) or ({n}, k) (rad); got shape {th.shape}")
    return t, th


# --------------------------------------------------------------------------- single cubic


def _check_ends(
    theta0: ArrayLike, thetaf: ArrayLike
) -> tuple[FloatArray, FloatArray, tuple[int, ...]]:
    th0 = _finite_array("theta0", theta0)
    thf = _finite_array("thetaf", thetaf)
    try:
        shape = np.broadcast_shapes(th0.shape, thf.shape)
    except ValueError:
        raise ValueError(
            f"theta0 and thetaf must broadcast together; got shapes {th0.shape} and {thf.shape}"
        ) from None
    return th0, thf, shape


def _cubic_eval(
    theta0: FloatArray, thetaf: FloatArray, tf: FloatArray | float, tau: FloatArray
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Clamped-hold cubic on already broadcast, validated arrays (``tf`` may be an array)."""
    d = thetaf - theta0
    s = np.clip(tau / tf, 0.0, 1.0)
    # theta0 + d (3 s^2 - 2 s^3) is eq 19 with the eq 20 coefficients, written in s = t / tf.
    pos = np.where(s >= 1.0, thetaf, theta0 + d * (s * s * (3.0 - 2.0 * s)))
    vel = d * (6.0 * s * (1.0 - s)) / tf  # exactly 0 for s = 0 and s = 1
    acc = np.where((tau < 0.0) | (tau > tf), 0.0, d * (6.0 * (1.0 - 2.0 * s)) / (tf * tf))
    return pos, vel, acc


def cubic_coefficients(
    theta0: ArrayLike, thetaf: ArrayLike, tf: float
) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
    """Coefficients ``(a0, a1, a2, a3)`` of eq 19, from eq 20.

    ``theta0`` and ``thetaf`` (rad) broadcast together; ``tf`` (s) is a scalar > 0.
    Units: ``a0`` rad, ``a1`` rad/s, ``a2`` rad/s^2, ``a3`` rad/s^3. Each has the broadcast
    shape of ``theta0`` and ``thetaf``.
    """
    th0, thf, _ = _check_ends(theta0, thetaf)
    tf_ = _positive_scalar("tf", tf, "s")
    d = thf - th0
    return th0 + np.zeros_like(d), np.zeros_like(d), 3.0 * d / tf_**2, -2.0 * d / tf_**3


def cubic_derivatives(
    theta0: ArrayLike, thetaf: ArrayLike, tf: float, t: ArrayLike
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Position (rad), velocity (rad/s) and acceleration (rad/s^2) of the eq 17-20 cubic.

    ``theta0``/``thetaf`` (rad, any broadcastable shapes, typically ``(..., 3)``) are the
    end orientations, ``tf`` (s, scalar > 0) the duration and ``t`` (s, any shape) the query
    times. Each output has shape ``t.shape + broadcast(theta0, thetaf).shape``.

    Outside ``[0, tf]`` the trajectory is held: position ``theta0`` before 0 and ``thetaf``
    after ``tf``, velocity and acceleration 0. ``t = 0`` and ``t = tf`` give ``theta0`` and
    ``thetaf`` exactly, with velocity exactly 0.
    """
    th0, thf, shape = _check_ends(theta0, thetaf)
    tf_ = _positive_scalar("tf", tf, "s")
    tt = _finite_array("t", t)
    tau = tt.reshape(tt.shape + (1,) * len(shape))
    return _cubic_eval(th0, thf, tf_, tau)


def cubic(
    theta0: ArrayLike,
    thetaf: ArrayLike,
    tf: float,
    t: ArrayLike,
    derivative: Literal[0, 1, 2] = 0,
) -> FloatArray:
    """The eq 17-20 cubic at times ``t`` (s): position (rad) or a time derivative.

    ``derivative`` selects position (0, rad), velocity (1, rad/s) or acceleration
    (2, rad/s^2). Shapes, clamped hold outside ``[0, tf]`` and exact ends are as in
    :func:`cubic_derivatives`.
    """
    if derivative not in (0, 1, 2):
        raise ValueError(f"derivative must be 0, 1 or 2; got {derivative!r}")
    return cubic_derivatives(theta0, thetaf, tf, t)[derivative]


# --------------------------------------------------------------------------- via points


@dataclass(frozen=True, eq=False)
class Knots:
    """Via points: knot ``times`` (s, shape ``(N,)``, strictly increasing, N >= 2) and
    orientations ``thetas`` (rad, shape ``(N, k)``, usually k = 3). Arrays are read-only."""

    times: FloatArray
    thetas: FloatArray

    def __post_init__(self) -> None:
        t, th = (a.copy() for a in _check_knots(self.times, self.thetas))
        t.setflags(write=False)
        th.setflags(write=False)
        object.__setattr__(self, "times", t)
        object.__setattr__(self, "thetas", th)

    def sample(self, period: float = 0.01) -> Trajectory:
        """Shorthand for ``via_points(self.times, self.thetas, period)``."""
        return via_points(self.times, self.thetas, period)


@dataclass(frozen=True, eq=False)
class Trajectory:
    """A sampled trajectory; all arrays are read-only.

    ``t`` (s, shape ``(N,)``), ``theta`` (rad, ``(N, k)``), ``theta_dot`` (rad/s, ``(N, k)``)
    and ``theta_ddot`` (rad/s^2, ``(N, k)``).
    """

    t: FloatArray
    theta: FloatArray
    theta_dot: FloatArray
    theta_ddot: FloatArray

    def __post_init__(self) -> None:
        for name in ("t", "theta", "theta_dot", "theta_ddot"):
            arr = np.array(getattr(self, name), dtype=np.float64)
            arr.setflags(write=False)
            object.__setattr__(self, name, arr)


def evaluate(
    times: ArrayLike, thetas: ArrayLike, t: ArrayLike
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Position (rad), velocity (rad/s), acceleration (rad/s^2) of the via-point trajectory.

    ``times`` (s, ``(N,)``, strictly increasing) and ``thetas`` (rad, ``(N, k)``) are the
    knots; segment ``i`` is the eq 19/20 cubic from ``thetas[i]`` to ``thetas[i + 1]`` over
    ``[times[i], times[i + 1]]`` with zero velocity at both knots (eq 18). ``t`` (s) may have
    any shape; each output has shape ``t.shape + (k,)``.

    At a knot time the position is the knot value exactly and the velocity exactly 0. The
    acceleration at an interior knot is that of the segment starting there. Before
    ``times[0]`` / after ``times[-1]`` the end knot is held (velocity, acceleration 0).
    """
    kt, th = _check_knots(times, thetas)
    tt = _finite_array("t", t)
    idx = np.clip(np.searchsorted(kt, tt, side="right") - 1, 0, kt.size - 2)
    h = (kt[idx + 1] - kt[idx])[..., None]
    tau = (tt - kt[idx])[..., None]
    return _cubic_eval(th[idx], th[idx + 1], h, tau)


def _sample_times(times: FloatArray, period: float) -> FloatArray:
    t0, t1 = float(times[0]), float(times[-1])
    tol = _SNAP_FRACTION * period
    n = int(np.floor((t1 - t0 + tol) / period))
    ts = t0 + np.arange(n + 1) * period
    # Snap samples that fall on a knot (up to rounding) onto the knot time exactly.
    j = np.clip(np.searchsorted(times, ts), 1, times.size - 1)
    nearest = np.where(ts - times[j - 1] < times[j] - ts, times[j - 1], times[j])
    ts = np.where(np.abs(ts - nearest) <= tol, nearest, ts)
    if ts[-1] != t1:
        ts = np.append(ts, t1)
    return ts


def via_points(times: ArrayLike, thetas: ArrayLike, period: float) -> Trajectory:
    """Sample the via-point trajectory (see :func:`evaluate`) every ``period`` seconds.

    Samples run from ``times[0]`` to ``times[-1]`` inclusive: ``times[0] + i * period``,
    with ``times[-1]`` appended if it is not on that grid (the last step is then shorter
    than ``period``). A sample within ``1e-6 * period`` of a knot is set to the knot time
    exactly, so every knot whose offset from ``times[0]`` is a multiple of ``period``
    appears in ``Trajectory.t`` and carries the knot value exactly, with velocity exactly 0.
    """
    kt, th = _check_knots(times, thetas)
    period_ = _positive_scalar("period", period, "s")
    ts = _sample_times(kt, period_)
    pos, vel, acc = evaluate(kt, th, ts)
    return Trajectory(t=ts, theta=pos, theta_dot=vel, theta_ddot=acc)


# --------------------------------------------------------------------------- studies

#: Default study trajectory: 6 knots over 10 s (times in s, angles (theta_x, theta_y,
#: theta_z) in rad). It starts and ends at home (0, 0, 0), swings every angle to about
#: +-0.45 rad (per-angle workspace bound pi/6 = 0.5236 rad, never exceeded because each
#: segment is monotone between its knots) and passes near home at t = 5.5 s.
DEFAULT_KNOTS = Knots(
    times=np.array([0.0, 2.0, 4.0, 5.5, 7.5, 10.0]),
    thetas=np.array(
        [
            [0.00, 0.00, 0.00],
            [0.45, -0.30, 0.20],
            [-0.30, 0.45, -0.45],
            [0.02, -0.02, 0.01],
            [-0.45, -0.40, 0.45],
            [0.00, 0.00, 0.00],
        ]
    ),
)


def default_trajectory(period: float = 0.01) -> Trajectory:
    """:data:`DEFAULT_KNOTS` sampled every ``period`` seconds (see :func:`via_points`)."""
    return DEFAULT_KNOTS.sample(period)


#: Stand-in for the single cubic of the paper's Fig 4, whose end values the text does not
#: give: theta0 and thetaf in rad, tf in s.
PAPER_THETA0 = (-0.4, 0.3, -0.35)
PAPER_THETAF = (0.45, -0.4, 0.4)
PAPER_TF = 5.0


def paper_cubic(period: float = 0.01) -> Trajectory:
    """One eq 17-20 cubic from :data:`PAPER_THETA0` to :data:`PAPER_THETAF` over
    :data:`PAPER_TF` s, sampled every ``period`` seconds; our stand-in for the paper's
    Fig 4 (its values are not given in the text)."""
    return via_points([0.0, PAPER_TF], [PAPER_THETA0, PAPER_THETAF], period)
