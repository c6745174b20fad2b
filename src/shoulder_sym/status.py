"""Per-sample status codes of forward kinematics (shared with the C API's shoulder_status)."""

from __future__ import annotations

from enum import IntEnum


class Status(IntEnum):
    """Why a sample has no pose. ``theta`` is NaN wherever ``status != OK``.

    When several apply, the first in this order is reported.
    """

    OK = 0
    NON_FINITE = 1  #: an input leg length is NaN or infinite
    NON_POSITIVE = 2  #: an input leg length is <= 0
    UNREACHABLE = 3  #: no real orientation has these leg lengths (|r1| > 1 or row misses circle)
    SINGULAR = 4  #: two poses fit within the noise (ambiguous branch) or the Jacobian is singular
    INCONSISTENT = 5  #: the four legs disagree by more than the noise allows (a faulty sensor)
    NOT_CONVERGED = 6  #: an iterative method did not converge
    OUT_OF_WORKSPACE = 7  #: the pose found is outside the declared workspace (not clipped)
    WRONG_BRANCH = 8  #: an iterative three-leg solve left the branch of its initial guess

    @property
    def reason(self) -> str:
        return _REASONS[self]


_REASONS = {
    Status.OK: "ok",
    Status.NON_FINITE: "a leg length is NaN or infinite",
    Status.NON_POSITIVE: "a leg length is not positive",
    Status.UNREACHABLE: "no real orientation has these leg lengths",
    Status.SINGULAR: "singular or ambiguous: more than one pose fits the legs within the noise",
    Status.INCONSISTENT: "the legs are inconsistent (redundancy residual above tolerance)",
    Status.NOT_CONVERGED: "the iterative solver did not converge",
    Status.OUT_OF_WORKSPACE: "the pose is outside the declared workspace",
    Status.WRONG_BRANCH: "the iterative solve reached a pose on another branch than theta0",
}
