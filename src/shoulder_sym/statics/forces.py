"""Statics of the four-leg shoulder: leg forces for a torque, the internal preload, force
limits, torque capacity and stiffness (formulas from ``derivation/statics.py``).

Conventions.  omega is the platform's angular velocity in the BASE frame
(dS/dt = [omega]x S); ``J = angular_jacobian(theta)`` is d rho / d omega, (..., 4, 3) in
m/rad.  Leg forces f (N) are positive when the leg pushes (extends); the torque they exert
on the platform about the centre of the spherical joint, in the base frame, is
tau = J^T f (N m), by virtual work: f . rho_dot = tau . omega for every motion.
n (``null_direction``) is the unit left-null vector of J, J^T n = 0: forces p n (p in N,
the *preload*) produce no torque.  n = (1, 1, 1, 1)/2 at home, so a positive preload makes
every leg push there.

Every force solution is f = J^+T tau + p n (J^+T tau the minimum-norm one).  Force limits
f_min <= f <= f_max make the admissible preloads an interval, found in closed form (a
one-dimensional linear program, :func:`preload_interval`).  The torques reachable inside
the limits are the zonotope J^T [f_min, f_max]^4; its inner radius about tau = 0 is the
torque capacity (:func:`torque_capacity`).

Run ``python benchmarks/statics_example.py`` for the README's worked example.
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import IntEnum

import numpy as np

from shoulder_sym._arrays import as_float_array, as_positive_scalar
from shoulder_sym.errors import InputError
from shoulder_sym.generated import kinematics as gen

#: J is treated as rank-deficient (torque not producible, SINGULAR) when
#: sigma_min(J) / sigma_max(J) is below this.
SINGULAR_RCOND = 1e-10
#: Standard gravity (m/s^2) for :func:`gravity_torque`.
GRAVITY = 9.80665
#: The leg pairs (facet normals of the force zonotope) and the three-leg subsets.
_PAIRS4 = tuple((i, j) for i in range(4) for j in range(i + 1, 4))
_SUBSETS3 = tuple(tuple(k for k in range(4) if k != e) for e in range(4))


class ForceStatus(IntEnum):
    """Per-sample status of :func:`leg_forces` (forces are NaN wherever it is not OK)."""

    OK = 0
    INFEASIBLE = 1  #: no preload keeps every leg inside the limits (or the given one does not)
    SINGULAR = 2  #: J is rank-deficient at the pose: not every torque can be produced


# ----------------------------------------------------------------------------- inputs


def _theta(theta) -> np.ndarray:
    return as_float_array(theta, "theta", 3, "rad", finite=True)


def _leading(*pairs) -> tuple:
    """Broadcast leading shape of (name, array, trailing ndim) triples; InputError if not."""
    try:
        return np.broadcast_shapes(*(a.shape[:a.ndim - k] for _, a, k in pairs))
    except ValueError:
        desc = ", ".join(f"{name} {a.shape}" for name, a, _ in pairs)
        raise InputError(f"leading shapes do not broadcast: {desc}") from None


def _preload(x) -> np.ndarray:
    """``preload`` (N): a real number or an array of them broadcastable to the leading
    shape, finite; bools (True is not 1 N) and strings are refused with InputError."""
    if isinstance(x, np.ma.MaskedArray):
        raise InputError("preload is a numpy masked array; the mask would be ignored")
    try:
        arr = np.asarray(x)
    except Exception as exc:  # ragged lists and the like
        raise InputError(f"preload must be a number or an array of numbers (N); "
                         f"could not convert: {exc}") from None
    if arr.dtype == np.bool_ or not (np.issubdtype(arr.dtype, np.integer)
                                     or np.issubdtype(arr.dtype, np.floating)):
        raise InputError(f"preload must be a real number or an array of them (N), not "
                         f"{type(x).__name__} of dtype {arr.dtype}; got {x!r}")
    arr = arr.astype(np.float64)
    if not np.all(np.isfinite(arr)):
        raise InputError(f"preload must be finite (N); got {x!r}")
    return arr if arr.ndim else np.float64(arr)


def _per_leg(x, name: str, unit: str) -> np.ndarray:
    """A scalar or a (4,) array of finite numbers, as (4,) float64."""
    if np.ndim(x) == 0:
        x = np.full(4, x)
    arr = as_float_array(x, name, 4, unit, finite=True)
    if arr.ndim != 1:
        raise InputError(f"{name} must be a scalar or have shape (4,) ({unit}); "
                         f"got shape {arr.shape}")
    return arr


def check_limits(limits) -> tuple[np.ndarray, np.ndarray]:
    """(f_min, f_max) as two (4,) arrays (N); InputError unless f_min < f_max for each leg."""
    try:
        lo, hi = limits
    except (TypeError, ValueError):
        raise InputError(f"limits must be a pair (f_min, f_max) of scalars or (4,) arrays "
                         f"(N); got {limits!r}") from None
    lo = _per_leg(lo, "limits f_min", "N")
    hi = _per_leg(hi, "limits f_max", "N")
    if not np.all(lo < hi):
        k = int(np.flatnonzero(~(lo < hi))[0])
        raise InputError(f"limits must have f_min < f_max for every leg; leg {k + 1} has "
                         f"f_min = {lo[k]!r} N >= f_max = {hi[k]!r} N")
    return lo, hi


# ----------------------------------------------------------------------------- kinematics


def angular_jacobian(c: tuple, theta) -> np.ndarray:
    """J = d rho / d omega (..., 4, 3) in m/rad, omega in the base frame (generated)."""
    th = _theta(theta)
    return gen.angular_jacobian(*c, *np.moveaxis(th, -1, 0))


def euler_rate_map(theta) -> np.ndarray:
    """E(theta) (..., 3, 3) with omega = E theta_dot (base frame); d rho/d theta = J E."""
    th = _theta(theta)
    return gen.euler_rate_map(*np.moveaxis(th, -1, 0))


def null_direction(c: tuple, theta) -> np.ndarray:
    """Unit internal-force direction n (..., 4), J^T n = 0, (1, 1, 1, 1)/2 at home.

    n is the normalised cofactor vector of J's columns, polynomial in S: continuous and of
    constant orientation wherever J has rank 3 (all of the paper's workspace)."""
    th = _theta(theta)
    return gen.null_direction(*c, *np.moveaxis(th, -1, 0))


def angular_velocity(c: tuple, theta, rho_dot) -> tuple[np.ndarray, np.ndarray]:
    """(omega (..., 3) rad/s, redundancy (...) m/s) from four leg rates rho_dot (..., 4) m/s.

    omega is the least-squares solution of J omega = rho_dot; the rates' residual
    rho_dot - J omega is redundancy * n, with redundancy = n . rho_dot (0 for consistent
    rates; the rate analogue of ``FKResult.redundancy``)."""
    th = _theta(theta)
    rd = as_float_array(rho_dot, "rho_dot", 4, "m/s", finite=True)
    shape = _leading(("theta", th, 1), ("rho_dot", rd, 1))
    th, rd = np.broadcast_to(th, shape + (3,)), np.broadcast_to(rd, shape + (4,))
    J = angular_jacobian(c, th)
    n = null_direction(c, th)
    pinvT, _ = _pinv_transpose(J)
    omega = (np.swapaxes(pinvT, -1, -2) @ rd[..., None])[..., 0]
    return omega, np.sum(n * rd, axis=-1)


def stiffness(c: tuple, theta, leg_stiffness) -> np.ndarray:
    """K = J^T diag(k) J (..., 3, 3) in N m/rad for leg stiffnesses k (N/m, scalar or (4,)).

    The active stiffness of the legs only: the load-dependent term d(J^T)/d theta f is
    not included."""
    k = _per_leg(leg_stiffness, "leg_stiffness", "N/m")
    if not np.all(k > 0):
        raise InputError(f"leg_stiffness must be > 0 (N/m); got {k.tolist()}")
    J = angular_jacobian(c, theta)
    return np.swapaxes(J, -1, -2) @ (k[:, None] * J)


def gravity_torque(theta, mass: float, distance: float, axis=(1.0, 0.0, 0.0),
                   gravity: float = GRAVITY) -> np.ndarray:
    """Torque (..., 3) in N m the legs must supply to hold a point mass ``mass`` (kg) at
    ``distance`` (m) from the centre along the body axis ``axis`` (moving frame), gravity
    along -z of the base frame: tau = -(S a d) x (0, 0, -m g)."""
    th = _theta(theta)
    mass = as_positive_scalar(mass, "mass", "kg")
    distance = as_positive_scalar(distance, "distance", "m")
    gravity = as_positive_scalar(gravity, "gravity", "m/s^2")
    a = np.asarray(axis, dtype=float)
    if a.shape != (3,) or not np.all(np.isfinite(a)) or not np.any(a != 0):
        raise InputError(f"axis must be a finite non-zero (3,) vector; got {axis!r}")
    r = gen.rotation_matrix(*np.moveaxis(th, -1, 0)) @ (a / np.linalg.norm(a))
    return -np.cross(distance * r, np.array([0.0, 0.0, -mass * gravity]))


# ----------------------------------------------------------------------------- forces


@dataclass(frozen=True)
class LegForces:
    """Result of :func:`leg_forces` (all in N, leading shape (...)).

    forces (..., 4): min_norm + preload * n; NaN wherever status != OK.
    min_norm (..., 4): J^+T tau, the minimum-norm forces (NaN where SINGULAR).
    direction (..., 4): the unit null direction n.
    preload (...): the preload used: the given one, or with limits and no given preload
        the one with the largest margin (where INFEASIBLE: the one that violates the limits
        least, by -margin).
    low, high (...): the admissible preload interval [low, high] under the limits
        (low > high: empty, INFEASIBLE); (-inf, inf) without limits.
    margin (...): min over legs of the distance of the forces to their nearest limit
        (N; < 0 is a violation); inf without limits.
    status (...): :class:`ForceStatus` codes.
    """

    forces: np.ndarray
    min_norm: np.ndarray
    direction: np.ndarray
    preload: np.ndarray
    low: np.ndarray
    high: np.ndarray
    margin: np.ndarray
    status: np.ndarray

    @property
    def feasible(self) -> np.ndarray:
        return self.status == ForceStatus.OK


def preload_interval(min_norm, direction, f_min, f_max) -> tuple[np.ndarray, np.ndarray]:
    """Exact admissible preloads [low, high] with f_min <= min_norm + p n <= f_max.

    Leg i bounds p from both sides through (f_lim - f0_i) / n_i (order by the sign of n_i);
    a leg with n_i = 0 leaves p free if f0_i is inside its limits and empties the interval
    otherwise.  Vectorised; low > high means no preload fits."""
    f0, n = np.asarray(min_norm), np.asarray(direction)
    with np.errstate(divide="ignore", invalid="ignore"):
        a, b = (f_min - f0) / n, (f_max - f0) / n
    inside = (f0 >= f_min) & (f0 <= f_max)
    zero = n == 0
    lo = np.where(zero, np.where(inside, -np.inf, np.inf), np.minimum(a, b))
    hi = np.where(zero, np.where(inside, np.inf, -np.inf), np.maximum(a, b))
    return lo.max(axis=-1), hi.min(axis=-1)


def margin(forces, f_min, f_max) -> np.ndarray:
    """min over legs of min(f - f_min, f_max - f) (N), (...)."""
    return np.minimum(forces - f_min, f_max - forces).min(axis=-1)


def best_preload(min_norm, direction, f_min, f_max) -> tuple[np.ndarray, np.ndarray]:
    """(p*, margin*): the preload maximising the margin min_i min(f_i - f_min_i,
    f_max_i - f_i) of f = min_norm + p n, and that margin (N).

    The margin is the minimum of lines in p, two per leg with slopes +-|n_i|; its maximum
    is where the lowest rising line meets the lowest falling one, i.e. at one of the 16
    crossings of a rising and a falling line (legs with n_i = 0 only cap the value): all
    are evaluated and the best kept, exactly and vectorised."""
    f0, n = np.asarray(min_norm), np.asarray(direction)
    lo_gap, hi_gap = f0 - f_min, f_max - f0
    s = np.abs(n)
    rise = np.where(n > 0, lo_gap, hi_gap)  # intercept of the rising line of each leg
    fall = np.where(n > 0, hi_gap, lo_gap)  # and of its falling line
    with np.errstate(divide="ignore", invalid="ignore"):
        p = (fall[..., None, :] - rise[..., :, None]) / (s[..., :, None] + s[..., None, :])
    p = p.reshape(p.shape[:-2] + (16,))
    p = np.where(np.isfinite(p), p, np.nan)
    moving = s > 0
    vals = np.minimum(rise[..., None, :] + s[..., None, :] * p[..., :, None],
                      fall[..., None, :] - s[..., None, :] * p[..., :, None])
    vals = np.where(moving[..., None, :], vals, np.inf).min(axis=-1)
    vals = np.where(np.isnan(p), -np.inf, vals)
    k = np.argmax(vals, axis=-1)
    best = np.take_along_axis(p, k[..., None], axis=-1)[..., 0]
    cap = np.where(moving, np.inf, np.minimum(lo_gap, hi_gap)).min(axis=-1)
    return best, np.minimum(np.take_along_axis(vals, k[..., None], axis=-1)[..., 0], cap)


def _pinv_transpose(J: np.ndarray):
    """(J^+T as (..., 4, 3), rcond (...)) from one SVD of J."""
    U, sv, Vt = np.linalg.svd(J, full_matrices=False)
    rcond = sv[..., -1] / sv[..., 0]
    with np.errstate(divide="ignore", invalid="ignore"):
        pinvT = (U / sv[..., None, :]) @ Vt
    return pinvT, rcond


def leg_forces(c: tuple, theta, torque, *, preload=None, limits=None) -> LegForces:
    """Leg forces (N) producing ``torque`` (..., 3) N m at ``theta`` (..., 3) rad.

    f = J^+T tau + p n.  Without ``limits``: p = ``preload`` (N, scalar or (...); default
    0).  With ``limits=(f_min, f_max)`` (N, scalars or (4,)): p = ``preload`` if given,
    checked against the admissible interval; otherwise the preload with the largest margin
    to the limits.  See :class:`LegForces` for the per-sample status."""
    th = _theta(theta)
    tau = as_float_array(torque, "torque", 3, "N m", finite=True)
    pre = None
    if preload is not None:
        pre = _preload(preload)
    pairs = [("theta", th, 1), ("torque", tau, 1)] + ([] if pre is None or pre.ndim == 0
                                                     else [("preload", pre, 0)])
    shape = _leading(*pairs)
    lim = None if limits is None else check_limits(limits)
    th, tau = np.broadcast_to(th, shape + (3,)), np.broadcast_to(tau, shape + (3,))
    J = angular_jacobian(c, th)
    n = null_direction(c, th)
    pinvT, rcond = _pinv_transpose(J)
    f0 = (pinvT @ tau[..., None])[..., 0]
    singular = ~(rcond >= SINGULAR_RCOND)
    f0 = np.where(singular[..., None], np.nan, f0)
    status = np.where(singular, ForceStatus.SINGULAR, ForceStatus.OK).astype(np.int64)
    if lim is None:
        p = np.broadcast_to(0.0 if pre is None else pre, shape).astype(float)
        low, high = np.full(shape, -np.inf), np.full(shape, np.inf)
        marg = np.full(shape, np.inf)
    else:
        lo_f, hi_f = lim
        low, high = preload_interval(f0, n, lo_f, hi_f)
        if pre is None:
            p, marg = best_preload(f0, n, lo_f, hi_f)
            fits = low <= high
        else:
            p = np.broadcast_to(pre, shape).astype(float)
            marg = margin(f0 + p[..., None] * n, lo_f, hi_f)
            fits = (low <= p) & (p <= high)
        status = np.where((status == ForceStatus.OK) & ~fits, ForceStatus.INFEASIBLE, status)
    f = f0 + p[..., None] * n
    f = np.where((status == ForceStatus.OK)[..., None], f, np.nan)
    return LegForces(forces=f, min_norm=f0, direction=n, preload=p, low=low, high=high,
                     margin=marg, status=status)


# ----------------------------------------------------------------------------- capacity


def _support(u, centre, gens) -> np.ndarray:
    """h(u) = u . centre + sum_k |u . g_k| of the zonotope centre + sum_k [-1, 1] g_k."""
    return np.sum(u * centre, -1) + sum(np.abs(np.sum(u * g, -1)) for g in gens)


def _facet_normals(gens: list, legs) -> np.ndarray:
    """Unit normals +-(g_i x g_j) for the leg pairs in ``legs``, (..., 2 m, 3); zero rows
    (parallel generators) stay zero and are ignored by the callers."""
    ns = []
    for i, j in ((a, b) for x, a in enumerate(legs) for b in legs[x + 1:]):
        u = np.cross(gens[i], gens[j])
        norm = np.linalg.norm(u, axis=-1, keepdims=True)
        with np.errstate(divide="ignore", invalid="ignore"):
            u = np.where(norm > 0, u / norm, 0.0)
        ns += [u, -u]
    return np.stack(ns, axis=-2)


def _zonotope(J, f_min, f_max, legs):
    """(centre, generators, unit facet normals) of J_legs^T [f_min, f_max]."""
    fc, fr = (f_min + f_max) / 2, (f_max - f_min) / 2
    centre = sum(J[..., k, :] * fc[k] for k in legs)
    gens = [J[..., k, :] * fr[k] for k in range(J.shape[-2])]
    return centre, [gens[k] for k in legs], _facet_normals(gens, legs)


def _radius(centre, gens, normals) -> np.ndarray:
    """Inner radius about 0: min over facets of the support distance, clipped at 0."""
    h = _support(normals, centre[..., None, :], [g[..., None, :] for g in gens])
    valid = np.any(normals != 0, axis=-1)
    return np.maximum(np.where(valid, h, np.inf).min(axis=-1), 0.0)


def _reach(centre, gens, normals, d) -> np.ndarray:
    """Largest t >= 0 with the segment [0, t d] inside the zonotope (d (..., 3), unit): min
    over facets facing d of h(u) / (u . d); 0 where tau = 0 itself is not reachable."""
    h = _support(normals, centre[..., None, :], [g[..., None, :] for g in gens])
    ud = np.sum(normals * d[..., None, :], -1)
    some = np.any(normals != 0, axis=-1)
    valid = some & (ud > 0)
    with np.errstate(divide="ignore", invalid="ignore"):
        t = np.where(valid, h / ud, np.inf)
    origin_in = np.all(np.where(some, h, 0.0) >= 0, axis=-1)
    return np.where(origin_in, np.maximum(t.min(axis=-1), 0.0), 0.0)


@dataclass(frozen=True)
class TorqueCapacity:
    """Result of :func:`torque_capacity` (N m, leading shape (...)).

    radius (...): the largest |tau| available in every direction with f_min <= f <= f_max
        (four legs, preload free): the inner radius about 0 of the zonotope J^T [f_min, f_max].
    per_axis (..., 3): the largest torque about base x, y, z available in both senses.
    three_legs (..., 4): ``radius`` with leg k removed (column k), i.e. what the other
        three legs alone give (no preload: their forces are fixed by the torque).
    """

    radius: np.ndarray
    per_axis: np.ndarray
    three_legs: np.ndarray

    @property
    def worst_three(self) -> np.ndarray:
        return self.three_legs.min(axis=-1)

    @property
    def best_three(self) -> np.ndarray:
        return self.three_legs.max(axis=-1)


def torque_capacity(c: tuple, theta, limits) -> TorqueCapacity:
    """Torque capacity at ``theta`` (..., 3) rad under leg force ``limits`` (N).

    Reachable torques are Z = J^T B, B the force box: with the preload free, f = J^+T tau +
    p n covers every solution of J^T f = tau, so Z is the box projected to torque space, a
    zonotope with generators g_k = J_k (f_max - f_min)_k / 2 (J_k row k of J).  Its facets
    are normal to the cross products g_i x g_j, so the distance from 0 to its boundary is
    min over the 12 signed pair normals u of h(u) (support function, exact; 0 if 0 is not
    inside).  Three legs: the same with the three pairs of the remaining legs."""
    lo, hi = check_limits(limits)
    J = angular_jacobian(c, theta)
    centre, gens, normals = _zonotope(J, lo, hi, range(4))
    radius = _radius(centre, gens, normals)
    ends = [_reach(centre, gens, normals, np.broadcast_to(sign * e, centre.shape))
            for e in np.eye(3) for sign in (1, -1)]
    per_axis = np.stack([np.minimum(ends[2 * k], ends[2 * k + 1]) for k in range(3)], axis=-1)
    three = np.stack([_radius(*_zonotope(J, lo, hi, legs)) for legs in _SUBSETS3], axis=-1)
    return TorqueCapacity(radius=radius, per_axis=per_axis, three_legs=three)


def torque_reach(c: tuple, theta, direction, limits, legs=(0, 1, 2, 3)) -> np.ndarray:
    """Largest t (N m) such that every torque s * direction/|direction|, 0 <= s <= t, is
    reachable by the legs ``legs`` (the others at 0 N) inside ``limits``; (...)."""
    lo, hi = check_limits(limits)
    d = as_float_array(direction, "direction", 3, "1", finite=True)
    d = d / np.linalg.norm(d, axis=-1, keepdims=True)
    J = angular_jacobian(c, theta)
    shape = np.broadcast_shapes(J.shape[:-2], d.shape[:-1])
    J, d = np.broadcast_to(J, shape + (4, 3)), np.broadcast_to(d, shape + (3,))
    return _reach(*_zonotope(J, lo, hi, tuple(legs)), d)
