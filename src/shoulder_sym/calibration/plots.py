"""Figures of calibration (optional extra ``plot``), drawn like plots.py (Agg, no pyplot).

* :func:`plot_maps` - |FK error| (rad, log colour) over theta_x, theta_y at theta_z = 0,
  one panel per model;
* :func:`plot_study` - the study's maps (``calibration_maps.png``) and FK error against
  the number of poses with the CRLB (``calibration_poses.png``).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from shoulder_sym.figures import DPI, new_figure

FLOOR = 1e-9  # |error| below this is drawn at it on the log colour scale


def plot_maps(axis_rad: np.ndarray, maps: dict, path, title: str) -> Path:
    from matplotlib.colors import LogNorm

    fig = new_figure(4.2 * len(maps) + 0.8, 4.0)
    deg = np.degrees(axis_rad)
    lo = max(FLOOR, min(float(np.nanmin(m)) for m in maps.values()))
    hi = max(float(np.nanmax(m)) for m in maps.values())
    axes = fig.subplots(1, len(maps), squeeze=False)[0]
    for ax, (name, m) in zip(axes, maps.items(), strict=True):
        im = ax.pcolormesh(deg, deg, np.maximum(m, FLOOR).T, norm=LogNorm(lo, hi),
                           shading="nearest", cmap="viridis")
        ax.set_title(f"{name}\nmax {np.nanmax(m):.2e} rad")
        ax.set_xlabel(r"$\theta_x$ (deg)")
        ax.set_ylabel(r"$\theta_y$ (deg)")
        ax.set_aspect("equal")
    fig.colorbar(im, ax=list(axes), label="|FK error| (rad)")
    fig.suptitle(title)
    out = Path(path)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=DPI)
    return out


def plot_study(res, outdir) -> list[Path]:
    outdir = Path(outdir)
    files = [plot_maps(res.map_axis_rad, res.maps, outdir / "calibration_maps.png",
                       r"systematic FK error at $\theta_z = 0$ (noiseless legs), robot 1")]
    fig = new_figure(6.4, 4.2)
    ax = fig.subplots()
    for label, data, mark in (("calibrate (random poses)", res.calibrate_rad, "o-"),
                              ("calibrate (designed poses)", res.designed_rad, "s--"),
                              ("self-calibrate (legs only, in gauge)", res.self_rad, "^-")):
        n = sorted(data)
        ax.loglog(n, [data[k] for k in n], mark, label=label)
    ax.axhline(res.crlb_rad, color="k", lw=1, label="CRLB of the true robot")
    ax.axhline(res.nominal_rad, color="r", lw=1, ls=":", label="nominal model")
    ax.set_xlabel("number of poses")
    ax.set_ylabel("RMS FK error (rad)")
    ax.set_title(f"FK error on fresh poses, sigma = {res.sigma * 1e6:g} um, "
                 f"median of {res.trials} robots")
    ax.legend(fontsize=8)
    ax.grid(True, which="both", alpha=0.3)
    path = outdir / "calibration_poses.png"
    fig.savefig(path, dpi=DPI)
    files.append(path)
    return files

