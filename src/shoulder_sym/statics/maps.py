"""Workspace maps of the statics on a 2-D slice: four legs against the worst three.

``shoulder-sym workspace --map cond|capacity|detectable|stiffness --slice theta_z=0
--plot out.png`` (see :func:`compute_map`, :func:`plot_map`).  Kinds, per pose:

* ``cond``: cond(J) of the angular leg Jacobian (4 legs) and the largest cond of a
  three-leg J3 (the worst three); 1 is isotropic, inf singular.
* ``capacity``: torque capacity (N m) under the force limits (``statics.torque_capacity``):
  four legs with the preload free, and the worst three-leg subset.
* ``detectable``: min_k |n_k|, the share of a bias on the least visible leg that shows in
  the redundancy residual (four legs only: three legs detect nothing).
* ``stiffness``: the smallest eigenvalue of K = J^T diag(k) J (N m/rad), four legs and the
  worst three.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from shoulder_sym.statics import forces as statics

KINDS = ("cond", "capacity", "detectable", "stiffness")
ANGLE_NAMES = ("theta_x", "theta_y", "theta_z")
#: Defaults of the CLI: force limits (N) for ``capacity`` and leg stiffness (N/m) for
#: ``stiffness``; illustrative values (the paper gives neither).
DEFAULT_LIMITS = (-400.0, 400.0)
DEFAULT_LEG_STIFFNESS = 1.0e6
#: The paper's workspace box drawn on the maps (rad).
PAPER_HALF_RANGE = math.pi / 6
_LABELS = {
    "cond": ("cond J (angular leg Jacobian)", "1"),
    "capacity": ("torque capacity |tau| in every direction", "N m"),
    "detectable": ("min_k |n_k| (detectable share of a leg bias)", "1"),
    "stiffness": ("smallest eigenvalue of K = J^T diag(k) J", "N m/rad"),
}


@dataclass(frozen=True)
class WorkspaceMap:
    """A map over the two free angles of a slice (rad); ``four`` and ``three`` are
    (len(first), len(second)) arrays, ``three`` None where three legs have no value."""

    kind: str
    slice_axis: int
    slice_value: float
    free_axes: tuple
    first: np.ndarray
    second: np.ndarray
    four: np.ndarray
    three: np.ndarray | None
    label: str
    unit: str
    params: dict

    def summary(self, half_range: float = PAPER_HALF_RANGE) -> dict:
        """min / median / max of both maps over the slice and inside |theta| <= half_range."""
        a, b = np.meshgrid(self.first, self.second, indexing="ij")
        inside = (np.abs(a) <= half_range + 1e-12) & (np.abs(b) <= half_range + 1e-12)
        out = {}
        for name, m in (("four_legs", self.four), ("worst_three", self.three)):
            if m is None:
                continue
            for region, mask in (("slice", np.ones_like(inside)), ("paper_box", inside)):
                v = m[mask]
                out[f"{name}_{region}"] = {"min": float(np.min(v)),
                                           "median": float(np.median(v)),
                                           "max": float(np.max(v))}
        return out


def _three_leg_jacobians(J: np.ndarray):
    return [np.delete(J, k, axis=-2) for k in range(4)]


def compute_map(shoulder, kind: str, slice_axis: int = 2, slice_value: float = 0.0,
                half_range: float = math.radians(60), step: float = math.radians(3),
                limits=DEFAULT_LIMITS, leg_stiffness=DEFAULT_LEG_STIFFNESS) -> WorkspaceMap:
    """The ``kind`` map on the slice theta[slice_axis] = slice_value over the other two
    angles in [-half_range, half_range] (rad), grid spacing ``step`` (rad)."""
    if kind not in KINDS:
        raise ValueError(f"kind must be one of {KINDS}; got {kind!r}")
    n = int(np.floor(half_range / step + 1e-9))
    axis = np.arange(-n, n + 1) * step
    free = tuple(k for k in range(3) if k != slice_axis)
    a, b = np.meshgrid(axis, axis, indexing="ij")
    theta = np.empty(a.shape + (3,))
    theta[..., slice_axis] = slice_value
    theta[..., free[0]], theta[..., free[1]] = a, b
    c = shoulder.coefficient_tuple
    three = None
    params: dict = {}
    if kind == "cond":
        J = statics.angular_jacobian(c, theta)

        def cond(M):
            sv = np.linalg.svd(M, compute_uv=False)
            with np.errstate(divide="ignore"):
                return sv[..., 0] / sv[..., -1]

        four = cond(J)
        three = np.max([cond(J3) for J3 in _three_leg_jacobians(J)], axis=0)
    elif kind == "capacity":
        cap = statics.torque_capacity(c, theta, limits)
        four, three = cap.radius, cap.worst_three
        params["limits_N"] = [np.broadcast_to(v, (4,)).tolist() for v in limits]
    elif kind == "detectable":
        four = np.abs(statics.null_direction(c, theta)).min(axis=-1)
    else:
        k = np.broadcast_to(np.asarray(leg_stiffness, dtype=float), (4,))
        K = statics.stiffness(c, theta, k)
        four = np.linalg.eigvalsh(K)[..., 0]
        J = statics.angular_jacobian(c, theta)
        three = np.min([np.linalg.eigvalsh(np.swapaxes(J3, -1, -2) @ (np.delete(k, e)[:, None]
                                                                      * J3))[..., 0]
                        for e, J3 in enumerate(_three_leg_jacobians(J))], axis=0)
        params["leg_stiffness_N_per_m"] = k.tolist()
    label, unit = _LABELS[kind]
    return WorkspaceMap(kind=kind, slice_axis=slice_axis, slice_value=float(slice_value),
                        free_axes=free, first=axis, second=axis, four=four, three=three,
                        label=label, unit=unit, params=params)


def plot_map(m: WorkspaceMap, path) -> None:
    """Write the map as a PNG: one panel per leg set on one colour scale (log for cond),
    the paper's +-30 deg box dashed, the worst pose marked (max for cond, else min)."""
    from matplotlib.colors import LogNorm, Normalize
    from matplotlib.patches import Rectangle

    from shoulder_sym.figures import DPI, new_figure

    panels = [("four legs", m.four)] + ([] if m.three is None else
                                        [("worst of the four three-leg subsets", m.three)])
    finite = np.concatenate([p[np.isfinite(p)].ravel() for _, p in panels])
    if m.kind == "cond":
        norm = LogNorm(vmin=max(float(finite.min()), 1.0), vmax=float(finite.max()))
    else:
        norm = Normalize(vmin=0.0, vmax=float(finite.max()))
    fig = new_figure(5.2 * len(panels) + 1.2, 4.8)
    axes = np.atleast_1d(fig.subplots(1, len(panels), sharey=True, squeeze=False)[0])
    x, y = np.degrees(m.first), np.degrees(m.second)
    d = PAPER_HALF_RANGE * 180 / math.pi
    names = [ANGLE_NAMES[k] for k in m.free_axes]
    for ax, (title, data) in zip(axes, panels, strict=True):
        mesh = ax.pcolormesh(x, y, data.T, norm=norm, cmap="viridis", shading="nearest")
        ax.add_patch(Rectangle((-d, -d), 2 * d, 2 * d, fill=False, ls="--", lw=1.5,
                               ec="white", label=r"paper's workspace $\pm 30°$"))
        worst, pick = ("max", np.nanargmax) if m.kind == "cond" else ("min", np.nanargmin)
        i, j = np.unravel_index(pick(data), data.shape)
        unit = "" if m.unit == "1" else f" {m.unit}"
        ax.plot(x[i], y[j], "rx", ms=9, mew=2, label=f"{worst} {data[i, j]:.3g}{unit}")
        ax.set_title(title)
        ax.set_xlabel(rf"$\{names[0]}$ (deg)")
        ax.set_aspect("equal")
        ax.legend(loc="lower left", fontsize=8, framealpha=0.8)
    axes[0].set_ylabel(rf"$\{names[1]}$ (deg)")
    fig.colorbar(mesh, ax=list(axes), label=m.label + ("" if m.unit == "1" else f" ({m.unit})"),
                 shrink=0.9)
    fig.suptitle(f"{m.label}: slice {ANGLE_NAMES[m.slice_axis]} = "
                 f"{math.degrees(m.slice_value):g} deg")
    fig.savefig(path, dpi=DPI)
