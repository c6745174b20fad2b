"""Workspace scan: conditioning of the legs and of the closed form over a grid of poses."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from . import forward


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
