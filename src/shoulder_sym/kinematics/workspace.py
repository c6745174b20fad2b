"""Workspace scan: conditioning of the legs and of the closed form over a grid of poses."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from shoulder_sym._arrays import as_positive_scalar
from shoulder_sym.errors import InputError
from shoulder_sym.kinematics import forward

#: A scan of more poses than this is refused: it holds every pose at once, about 350 bytes
#: a pose (tracemalloc peak at 68,921 and 531,441 poses), so 2e6 poses take about 0.7 GB.
MAX_SCAN_POSES = 2_000_000


def grid_size(half_range: float, step: float) -> int:
    """Poses on the grid: (2 floor(half_range / step) + 1)^3 (rad, rad; both checked > 0)."""
    return (2 * int(math.floor(half_range / step + 1e-9)) + 1) ** 3


@dataclass(frozen=True)
class WorkspaceScan:
    """Result of :meth:`Shoulder.workspace_scan` (angles in rad)."""

    half_range: float
    step: float
    n_poses: int
    min_rcond: float  # min over the grid of 1 / cond(J^T J)
    min_rcond_pose: np.ndarray
    max_cond_j: float  # max cond(J) of the 4 x 3 leg Jacobian
    min_abs_det: float  # min |det M| of the closed form's 2 x 2 (eq 14 in cos/sin phi)
    min_abs_det_pose: np.ndarray
    max_roundtrip_error: float  # max |fk(ik(theta)) - theta| (rad), closed form
    max_roundtrip_pose: np.ndarray
    thresholds: dict
    flagged: dict  # name -> (k, 3) poses crossing each threshold

    def as_dict(self) -> dict:
        d = {k: (v.tolist() if isinstance(v, np.ndarray) else v)
             for k, v in self.__dict__.items() if k != "flagged"}
        d["flagged"] = {k: v.tolist() for k, v in self.flagged.items()}
        return d


def scan(shoulder, half_range, step, rcond_threshold, det_threshold, error_threshold):
    """:meth:`Shoulder.workspace_scan`; InputError for a non-positive or non-finite
    half_range, step or threshold, and for a grid of more than MAX_SCAN_POSES poses."""
    half_range = as_positive_scalar(half_range, "half_range", "rad")
    step = as_positive_scalar(step, "step", "rad")
    for name, value in (("rcond_threshold", rcond_threshold), ("det_threshold", det_threshold),
                        ("error_threshold", error_threshold)):
        as_positive_scalar(value, name, "1")
    poses = grid_size(half_range, step)
    if poses > MAX_SCAN_POSES:
        raise InputError(f"workspace_scan: half_range {half_range:g} rad with step {step:g} rad "
                         f"gives {poses:.3g} poses (about {poses * 350 / 1e9:.3g} GB); at most "
                         f"{MAX_SCAN_POSES} poses (~0.7 GB): use a larger step")
    n = int(np.floor(half_range / step + 1e-9))
    axis = np.arange(-n, n + 1) * step
    grid = np.stack(np.meshgrid(axis, axis, axis, indexing="ij"), axis=-1).reshape(-1, 3)
    c = shoulder.coefficient_tuple
    J = forward.ik_jacobian(c, grid)
    sv = np.linalg.svd(J, compute_uv=False)
    cond_j = sv[:, 0] / sv[:, -1]
    rcond = 1.0 / cond_j**2
    out = forward.closed(c, forward.ik(c, grid))
    err = np.max(np.abs(out.theta - grid), axis=-1)
    err = np.where(np.isfinite(err), err, np.inf)
    adet = np.abs(out.det)
    i, j, k = int(np.argmin(rcond)), int(np.argmin(adet)), int(np.argmax(err))
    return WorkspaceScan(
        half_range=float(half_range), step=float(step), n_poses=int(grid.shape[0]),
        min_rcond=float(rcond[i]), min_rcond_pose=grid[i], max_cond_j=float(cond_j.max()),
        min_abs_det=float(adet[j]), min_abs_det_pose=grid[j],
        max_roundtrip_error=float(err[k]), max_roundtrip_pose=grid[k],
        thresholds={"rcond": rcond_threshold, "det": det_threshold, "error": error_threshold},
        flagged={"rcond": grid[rcond < rcond_threshold], "det": grid[adet < det_threshold],
                 "error": grid[err > error_threshold]},
    )
