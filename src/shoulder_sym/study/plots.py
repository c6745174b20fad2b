"""Figures of the study (optional extra ``plot``: ``pip install 'shoulder-sym[plot]'``).

matplotlib is imported lazily and drawn with the Agg canvas (no pyplot, no global backend
change). :func:`plot_study` writes four PNG files:

* ``trajectory.png`` - the angles (rad) and leg lengths (m) over time (paper Fig 4);
* ``tracking.png`` - desired and estimated angle per angle and method (paper Fig 5);
* ``errors.png`` - |PE| (rad, log scale) over time per angle and method;
* ``noise_sweep.png`` - RMSE (rad) against leg noise sigma (m) with sqrt(CRLB).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from shoulder_sym.figures import DPI, INSTALL_HINT, available, new_figure  # noqa: F401
from shoulder_sym.study.experiment import ANGLES, METHODS, WRONG_BRANCH_TOL, StudyResult

#: |PE| below this is drawn at it on the log-scale error plot (exact zeros included).
ERROR_FLOOR = 1e-17
_ANGLE_LABEL = {"theta_x": r"$\theta_x$", "theta_y": r"$\theta_y$", "theta_z": r"$\theta_z$"}


def _colors(result: StudyResult) -> dict[str, str]:
    """One fixed colour per method key (red is kept for the flagged markers)."""
    fixed = dict(zip(METHODS, ["tab:blue", "tab:orange", "tab:green", "tab:purple",
                               "tab:brown"], strict=True))
    return {m.spec.key: fixed.get(m.spec.key, "tab:gray") for m in result.methods}


def _save(fig, path: Path) -> Path:
    fig.savefig(path, dpi=DPI)
    return path


def plot_trajectory(result: StudyResult, path: Path) -> Path:
    t, th = result.trajectory.t, result.trajectory.theta
    fig = new_figure(10, 6.5)
    ax1, ax2 = fig.subplots(2, 1, sharex=True)
    for i, a in enumerate(ANGLES):
        ax1.plot(t, th[:, i], lw=2, label=_ANGLE_LABEL[a])
    if result.knots is not None:
        k = result.knots
        ax1.plot(np.repeat(k.times, 3), k.thetas.reshape(-1), "ko", ms=4, ls="none",
                 label="knots")
    half = result.shoulder.half_range
    for y in (-half, half):
        ax1.axhline(y, color="0.5", ls="--", lw=1)
    ax1.text(t[0], half, rf" workspace $|\theta_i| \leq$ {half:.4g} rad", va="bottom",
             color="0.35")
    ax1.set_ylim(-1.25 * half, 1.25 * half)
    ax1.set_ylabel("angle (rad)")
    ax1.set_title(f"Sample trajectory ({result.trajectory_name}, {t.size} samples), "
                  "cf. paper Fig 4")
    ax1.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0))
    ax1.grid(alpha=0.3)
    for j in range(4):
        ax2.plot(t, result.rho[:, j], lw=2, label=rf"$\rho_{j + 1}$")
    ax2.set_xlabel("time (s)")
    ax2.set_ylabel("leg length (m)")
    ax2.set_title("Leg lengths from the inverse kinematics (eq 8)")
    ax2.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0))
    ax2.grid(alpha=0.3)
    return _save(fig, path)


def plot_tracking(result: StudyResult, path: Path) -> Path:
    t, th = result.trajectory.t, result.trajectory.theta
    n = len(result.methods)
    fig = new_figure(3.3 * n + 0.8, 8)
    axes = np.atleast_2d(fig.subplots(3, n, sharex=True, squeeze=False))
    colors = _colors(result)
    for j, m in enumerate(result.methods):
        flagged = m.status != 0
        for i, a in enumerate(ANGLES):
            ax = axes[i, j]
            ax.plot(t, th[:, i], color="k", lw=3, alpha=0.35, label="desired")
            ax.plot(t, m.theta[:, i], color=colors[m.spec.key], lw=1.2,
                    label="estimate (raw; colour per method)")
            if flagged.any():
                ax.plot(t[flagged], m.theta[flagged, i], "x", color="tab:red", ms=4,
                        label="flagged (status != OK)")
            ax.grid(alpha=0.3)
            if j == 0:
                ax.set_ylabel(f"{_ANGLE_LABEL[a]} (rad)")
            if i == 0:
                ax.set_title(m.spec.label.replace(" (", "\n("), fontsize=10)
            if i == 2:
                ax.set_xlabel("time (s)")
    handles = {}
    for ax in axes.flat:
        for h, lab in zip(*ax.get_legend_handles_labels(), strict=True):
            handles.setdefault(lab, h)
    fig.legend(list(handles.values()), list(handles), loc="outside lower center", ncol=3)
    fig.suptitle("Trajectory tracking per angle and FK method (cf. paper Fig 5)")
    return _save(fig, path)


def plot_errors(result: StudyResult, path: Path) -> Path:
    t, th = result.trajectory.t, result.trajectory.theta
    fig = new_figure(10, 8)
    axes = fig.subplots(3, 1, sharex=True)
    colors = _colors(result)
    for i, a in enumerate(ANGLES):
        ax = axes[i]
        for m in result.methods:
            err = np.abs(m.theta[:, i] - th[:, i])
            ax.semilogy(t, np.maximum(err, ERROR_FLOOR), color=colors[m.spec.key], lw=1.2,
                        label=m.spec.label)
        ax.axhline(WRONG_BRANCH_TOL, color="k", ls="--", lw=1,
                   label=f"wrong branch ({WRONG_BRANCH_TOL} rad)")
        ax.set_ylabel(f"|PE| {_ANGLE_LABEL[a]} (rad)")
        ax.set_ylim(ERROR_FLOOR / 3, 30)
        ax.grid(alpha=0.3, which="major")
    axes[-1].set_xlabel("time (s)")
    axes[0].set_title(f"Prediction error |estimate - desired| (raw output; floor "
                      f"{ERROR_FLOOR:g} rad)")
    handles, labels = axes[0].get_legend_handles_labels()
    fig.legend(handles, labels, loc="outside lower center", ncol=3)
    return _save(fig, path)


def plot_sweep(result: StudyResult, path: Path) -> Path:
    sw = result.sweep
    fig = new_figure(13, 5.2)
    axes = fig.subplots(1, 3, sharey=True)
    colors = _colors(result)
    labels = {m.spec.key: m.spec.label for m in result.methods}
    markers = "os^Dv<>"
    windowed = any(n < sw.n_total for n in sw.n_samples.values())
    for i, a in enumerate(ANGLES):
        ax = axes[i]
        ax.loglog(sw.sigmas, sw.bound[:, i], color="k", lw=2.5,
                  label=f"sqrt(mean diag CRLB), {sw.n_total} samples")
        if windowed:
            ax.loglog(sw.sigmas, sw.bound_window[:, i], color="k", lw=1.5, ls="--",
                      label=f"sqrt(mean diag CRLB), {sw.n_window}-sample window")
        for j, (k, r) in enumerate(sw.rmse.items()):
            n = sw.n_samples[k]
            ax.loglog(sw.sigmas, r[:, i], marker=markers[j % len(markers)], ms=7, lw=1,
                      color=colors.get(k), mfc="none", mew=1.5,
                      label=f"{labels.get(k, k)} ({n} samples)")
        ax.set_xlabel(r"leg noise $\sigma$ (m)")
        ax.set_title(_ANGLE_LABEL[a])
        ax.grid(alpha=0.3, which="both")
    axes[0].set_ylabel("RMSE (rad)")
    handles, lab = axes[0].get_legend_handles_labels()
    fig.legend(handles, lab, loc="outside lower center", ncol=2)
    fig.suptitle("Noise sweep: RMSE of the raw estimate against the Cramer-Rao bound")
    return _save(fig, path)


def plot_study(result: StudyResult, outdir) -> list[Path]:
    """Write the study's PNG figures into ``outdir`` (created); returns their paths."""
    out = Path(outdir)
    out.mkdir(parents=True, exist_ok=True)
    paths = [plot_trajectory(result, out / "trajectory.png"),
             plot_tracking(result, out / "tracking.png"),
             plot_errors(result, out / "errors.png")]
    if result.sweep is not None:
        paths.append(plot_sweep(result, out / "noise_sweep.png"))
    return paths
