"""3-D figure of the mechanism at a pose (optional extra ``plot``), to check a model by eye.

One panel per model (e.g. the paper's symmetric model and a calibrated one), side by side
at the same pose theta (rad, S = Rz Ry Rx): the base points a_i (squares, base frame), the
moving points S p_i (circles), the four legs a_i -> S p_i coloured by their reading
rho_i = |S p_i - a_i| + o_i (m, one colour scale for all panels; or by given leg forces,
N, e.g. Shoulder.leg_forces for a torque: ``shoulder-sym draw --color force``), the base
frame (thin
axes) and the moving frame S (thick axes) at the rotation centre (a star at the origin,
where both frames have their origin).  Legs 1, 2 end at P1, legs 3, 4 at P2 in the
symmetric model.  Drawn through :func:`shoulder_sym.figures.new_figure` (Agg canvas).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from shoulder_sym._arrays import as_float_array
from shoulder_sym.errors import InputError
from shoulder_sym.figures import new_figure
from shoulder_sym.generated import kinematics as gen
from shoulder_sym.model.legmodel import LegModel

#: Colour map of the leg readings.
CMAP = "viridis"
#: Colour map of the leg forces (diverging, centred on 0: push red, pull blue).
FORCE_CMAP = "coolwarm"
AXIS_COLOURS = ("tab:red", "tab:green", "tab:blue")


def mechanism_points(model: LegModel, theta) -> dict:
    """The figure's geometry at pose theta (3,) rad: ``base`` (4, 3) a_i, ``moving``
    (4, 3) S p_i (base frame, m), ``rotation`` (3, 3) S and ``legs`` (4,) the readings
    rho_i (m, generated legmodel_ik, offsets included)."""
    th = as_float_array(theta, "theta", 3, "rad", finite=True)
    if th.shape != (3,):
        raise InputError(f"theta must be one pose (3,) rad; got shape {th.shape}")
    S = np.asarray(gen.rotation_matrix(*th)).reshape(3, 3)
    legs = np.asarray(gen.legmodel_ik(*model.parameters.tolist(), *th), dtype=float)
    return {"base": model.base.copy(), "moving": model.platform @ S.T, "rotation": S,
            "legs": legs.reshape(4)}


def _draw_one(ax, g: dict, title: str, norm, cmap, scale: float) -> None:
    a, p, S = g["base"], g["moving"], g["rotation"]
    for k in range(4):
        colour = cmap(norm(g["colour"][k]))
        ax.plot(*np.stack([a[k], p[k]]).T, color=colour, lw=3.0)
        ax.text(*(0.5 * (a[k] + p[k])), f" {k + 1}", fontsize=8)
    ax.scatter(*a.T, marker="s", s=40, color="0.3", label="base points a_i")
    ax.scatter(*p.T, marker="o", s=40, color="tab:orange", label="moving points S p_i")
    ring = [0, 1, 2, 3, 0]  # outline of the base points
    ax.plot(*a[ring].T, color="0.6", lw=0.8, ls=":")
    ax.scatter([0], [0], [0], marker="*", s=160, color="k", label="rotation centre")
    for j in range(3):
        e = np.eye(3)[j] * scale
        ax.plot([0, e[0]], [0, e[1]], [0, e[2]], color=AXIS_COLOURS[j], lw=0.8, ls="--")
        m = S[:, j] * scale
        ax.plot([0, m[0]], [0, m[1]], [0, m[2]], color=AXIS_COLOURS[j], lw=2.0)
    ax.set_title(title, fontsize=9)
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.set_zlabel("z (m)")


def differences(reference: LegModel, model: LegModel, theta) -> dict:
    """How ``model`` differs from ``reference`` at pose theta: largest attachment point
    displacement ``base_m`` / ``platform_m`` (m), ``offset_m`` (largest |o_i| change) and
    ``legs_m`` (4,) the change of the readings there (m)."""
    g0, g1 = mechanism_points(reference, theta), mechanism_points(model, theta)
    return {"base_m": float(np.max(np.linalg.norm(model.base - reference.base, axis=1))),
            "platform_m": float(np.max(np.linalg.norm(model.platform - reference.platform,
                                                       axis=1))),
            "offset_m": float(np.max(np.abs(model.offset - reference.offset))),
            "legs_m": g1["legs"] - g0["legs"]}


def plot_mechanism(models, theta, path, *, exaggerate: float = 1.0,
                   forces=None) -> Path:
    """Write a PNG with one 3-D panel per (label, LegModel) of ``models`` at pose theta
    (3,) rad; returns the path.  Equal axis scales over all panels; a colour bar of the leg
    readings (m); under each panel after the first, how its model differs from the first
    one (:func:`differences`, in mm).  ``exaggerate`` > 1 draws every later model's points
    that many times further from the first model's (calibration changes are ~1 mm on a
    ~0.15 m mechanism; the leg colours and the printed numbers stay true).  ``forces``:
    one (4,) array of leg forces (N) per model (e.g. Shoulder.leg_forces): the legs are
    coloured by them (a diverging scale symmetric about 0, FORCE_CMAP) instead of by their
    readings.  Needs matplotlib (``pip install 'shoulder-sym[plot]'``)."""
    from matplotlib import colormaps
    from matplotlib.cm import ScalarMappable
    from matplotlib.colors import Normalize

    models = list(models)
    if not models:
        raise InputError("plot_mechanism needs at least one (label, LegModel)")
    if not (np.isfinite(exaggerate) and exaggerate >= 1.0):
        raise InputError(f"exaggerate must be a finite number >= 1; got {exaggerate!r}")
    geoms = [mechanism_points(m, theta) for _, m in models]
    for g in geoms[1:]:
        for key in ("base", "moving"):
            g[key] = geoms[0][key] + exaggerate * (g[key] - geoms[0][key])
    if forces is None:
        for g in geoms:
            g["colour"] = g["legs"]
        legs = np.concatenate([g["legs"] for g in geoms])
        lo, hi = float(legs.min()), float(legs.max())
        pad = max(1e-6, 0.05 * (hi - lo))
        norm = Normalize(lo - pad, hi + pad)
        cmap, bar = colormaps[CMAP], "leg reading rho_i (m)"
    else:
        forces = [np.asarray(f, dtype=float).reshape(-1) for f in forces]
        if len(forces) != len(models) or any(f.shape != (4,) for f in forces):
            raise InputError(f"forces must be one (4,) array per model ({len(models)}); got "
                             f"{[f.shape for f in forces]}")
        for g, f in zip(geoms, forces, strict=True):
            g["colour"] = f
        finite = np.concatenate(forces)
        finite = finite[np.isfinite(finite)]
        big = max(1e-9, float(np.max(np.abs(finite), initial=0.0)))
        norm = Normalize(-1.05 * big, 1.05 * big)
        cmap, bar = colormaps[FORCE_CMAP], "leg force f_i (N, + = push)"
    scale = 0.5 * float(np.max(np.linalg.norm(geoms[0]["base"], axis=1)))  # frame axes
    pts = np.concatenate([np.vstack([g["base"], g["moving"], np.zeros((1, 3)),
                                     scale * np.eye(3), scale * g["rotation"].T])
                          for g in geoms])
    centre = 0.5 * (pts.max(axis=0) + pts.min(axis=0))
    half = 0.55 * float(np.max(pts.max(axis=0) - pts.min(axis=0)))
    fig = new_figure(5.0 * len(models) + 1.0, 5.0)
    axes = [fig.add_subplot(1, len(models), k + 1, projection="3d")
            for k in range(len(models))]
    for k, (ax, g, (label, model)) in enumerate(zip(axes, geoms, models, strict=True)):
        if k > 0:
            d = differences(models[0][1], model, theta)
            legs = ", ".join(f"{1e3 * v:+.3f}" for v in d["legs_m"])
            label = (f"{label}\nvs {models[0][0]}: |da| <= {1e3 * d['base_m']:.3f} mm, "
                     f"|dp| <= {1e3 * d['platform_m']:.3f} mm, |do| <= "
                     f"{1e3 * d['offset_m']:.3f} mm\nd rho = ({legs}) mm"
                     + (f"; points drawn x{exaggerate:g}" if exaggerate != 1 else ""))
        _draw_one(ax, g, label, norm, cmap, scale=scale)
        ax.set_xlim(centre[0] - half, centre[0] + half)
        ax.set_ylim(centre[1] - half, centre[1] + half)
        ax.set_zlim(centre[2] - half, centre[2] + half)
        ax.set_box_aspect((1, 1, 1))
        ax.view_init(elev=22, azim=-60)
        ax.locator_params(nbins=4)
    axes[0].legend(loc="upper left", fontsize=7)
    sm = ScalarMappable(norm=norm, cmap=cmap)
    fig.colorbar(sm, ax=axes, shrink=0.6, label=bar)
    pose = ", ".join(f"{np.degrees(t):.4g}" for t in np.asarray(theta, float))
    fig.suptitle(f"pose theta = ({pose}) deg; thin dashed axes: base frame, thick: moving "
                 "frame S", fontsize=9)
    out = Path(path)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out)
    return out
