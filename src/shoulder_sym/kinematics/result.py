"""The typed result of forward kinematics: :class:`FKResult` (arrays per sample, statuses)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from shoulder_sym.status import Status


@dataclass(frozen=True, repr=False)
class FKResult:
    """Result of :meth:`Shoulder.fk`.

    theta: (..., 3) ZYX angles (rad), NaN wherever ``status != 0``.
    residual: (...) RMS over the four legs of rho - ik(theta) (m).
    redundancy: (...) fourth-leg consistency residual n . (rho - ik(theta)) (m).
    status: (...) int codes, see :class:`Status`.
    raw_theta: (..., 3) what the solver returned before the status checks (for studies of
        failure; never feed it to a controller).
    detectable: (..., 4) per leg k, factor * sigma / |n_k| (m), n the unit null vector at
        this sample's pose: the bias on leg k whose first-order redundancy n_k b sits on
        the INCONSISTENT threshold.  What it guarantees (first order, biases small against
        the legs: tests/test_monitor.py checks it to 0.5 mm): a bias of c times it on leg k
        at this pose is flagged in a share Phi((c - 1) factor) of samples (1.5x: >= 99 %
        with factor 6), and one below it mostly passes (0.5x: <= 1 %).  What it does not
        say: it is evaluated at the pose the readings give, so with a bias already present
        it describes a pose that bias has moved; the curvature matters above ~1 mm; and a
        single sample never says which leg.  For detection over time, isolation and the
        bias estimate use :meth:`Shoulder.monitor`.  NaN where the sample is not OK.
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

    # -- reading it: names, counts, rotations (shoulder_sym.kinematics.rotations) ------------
    @property
    def status_names(self):
        """The status names: a str for one sample, an array of str (same shape) otherwise."""
        names = np.array([s.name for s in Status])[np.asarray(self.status, dtype=np.intp)]
        return str(names) if names.ndim == 0 else names

    def counts(self) -> dict[str, int]:
        """{status name: number of samples} for the statuses that occur, in code order."""
        codes, n = np.unique(np.asarray(self.status), return_counts=True)
        return {Status(int(c)).name: int(k) for c, k in zip(codes, n, strict=True)}

    def __repr__(self) -> str:
        if np.ndim(self.status) == 0:
            th = ", ".join(f"{v:.6g}" for v in np.asarray(self.theta))
            return (f"FKResult({self.method}: theta=[{th}] rad, status={self.status_names}, "
                    f"residual={float(self.residual):.3g} m, "
                    f"redundancy={float(self.redundancy):.3g} m)")
        counts = ", ".join(f"{k}={v}" for k, v in self.counts().items())
        return (f"FKResult({self.method}: shape={np.shape(self.status)}, "
                f"{counts or 'no samples'})")

    def as_matrix(self) -> np.ndarray:
        """Rotation matrices S = Rz Ry Rx (..., 3, 3) of ``theta`` (NaN where not OK)."""
        from shoulder_sym.kinematics.rotations import matrix_from_theta

        return matrix_from_theta(self.theta)

    def as_rotation(self, *, ok_only: bool = False):
        """The poses as a scipy ``Rotation`` (one for a single sample, else a 1-D stack in C
        order).  Raises FKError naming the first sample that is not OK, unless
        ``ok_only=True``: then the OK samples only, in order (their indices are
        ``np.flatnonzero(result.ok)``)."""
        from shoulder_sym.errors import FKError
        from shoulder_sym.kinematics.rotations import rotation_from_theta

        ok = np.asarray(self.ok)
        if ok_only:
            return rotation_from_theta(np.asarray(self.theta).reshape(-1, 3)[ok.ravel()])
        if not ok.all():
            k = int(np.flatnonzero(~ok.ravel())[0])
            idx = tuple(int(i) for i in np.unravel_index(k, ok.shape))
            code = Status(int(np.asarray(self.status).ravel()[k]))
            raise FKError(f"{int((~ok).sum())} of {ok.size} samples are not OK (first: index "
                          f"{idx}, {code.name}): they have no pose; use "
                          "as_rotation(ok_only=True)", idx, int(code))
        return rotation_from_theta(self.theta)

    # -- files ------------------------------------------------------------------------------
    def to_csv(self, file, *, degrees: bool = False) -> None:
        """Write one line per sample (C order) to a path or text file: a header
        ``theta_x,theta_y,theta_z,status,residual,redundancy``, then the angles (rad, or
        degrees with ``degrees=True``; ``nan`` where not OK), the status name and the
        residual and redundancy (m), floats as ``repr`` (exact)."""
        from shoulder_sym.serialization import write_fk_csv

        write_fk_csv(self, file, degrees=degrees)

    def to_npz(self, file) -> None:
        """Every field to a ``.npz`` (:meth:`from_npz` gives it back, bit for bit)."""
        from shoulder_sym.serialization import fk_to_npz

        fk_to_npz(self, file)

    @classmethod
    def from_npz(cls, file) -> FKResult:
        from shoulder_sym.serialization import fk_from_npz

        return fk_from_npz(cls, file)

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
