"""The typed result of forward kinematics: :class:`FKResult` (arrays per sample, statuses)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from shoulder_sym.status import Status


@dataclass(frozen=True)
class FKResult:
    """Result of :meth:`Shoulder.fk`.

    theta: (..., 3) ZYX angles (rad), NaN wherever ``status != 0``.
    residual: (...) RMS over the four legs of rho - ik(theta) (m).
    redundancy: (...) fourth-leg consistency residual n . (rho - ik(theta)) (m).
    status: (...) int codes, see :class:`Status`.
    raw_theta: (..., 3) what the solver returned before the status checks (for studies of
        failure; never feed it to a controller).
    detectable: (..., 4) per leg, the sensor bias (m) at which the redundancy test reaches
        its threshold at this pose, factor * sigma / |n_k|: a fault on leg k smaller than
        this is invisible here. NaN where the sample is not OK.
    branches: three-leg mode (``legs=``) only, else None: (..., M, 3) every distinct
        solution of the three legs found (rad), nearest theta0 (home without one) first,
        NaN-padded; where the status is SINGULAR (two branches fit) the caller can choose.
    """

    theta: np.ndarray
    residual: np.ndarray
    redundancy: np.ndarray
    status: np.ndarray
    raw_theta: np.ndarray
    detectable: np.ndarray
    method: str
    branches: np.ndarray | None = None

    @property
    def ok(self) -> np.ndarray:
        return self.status == Status.OK

    @classmethod
    def _direct(cls, theta, residual, redundancy, status, raw_theta, detectable,
                method: str) -> FKResult:
        """The same frozen result, its ``__dict__`` set at once instead of the generated
        ``__init__``'s seven ``object.__setattr__`` calls (~1 us less): the single-sample
        fast path (:mod:`shoulder_sym.kinematics.single`)."""
        r = object.__new__(cls)
        object.__setattr__(r, "__dict__", {
            "theta": theta, "residual": residual, "redundancy": redundancy, "status": status,
            "raw_theta": raw_theta, "detectable": detectable, "method": method,
            "branches": None})
        return r

    @classmethod
    def _from_flat(cls, shape: tuple, method: str, theta, residual, redundancy, status,
                   raw_theta, detectable, branches=None) -> FKResult:
        """Reshape per-sample arrays (n, ...) to the caller's leading shape."""
        return cls(theta=theta.reshape(shape + (3,)), residual=residual.reshape(shape),
                   redundancy=redundancy.reshape(shape), status=status.reshape(shape),
                   raw_theta=raw_theta.reshape(shape + (3,)),
                   detectable=detectable.reshape(shape + (4,)), method=method,
                   branches=None if branches is None
                   else branches.reshape(shape + branches.shape[-2:]))
