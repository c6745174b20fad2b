"""Per-sample status codes of forward kinematics (generated from derivation/schema.py,
shared with the C API's ``shoulder_status``)."""

from __future__ import annotations

from shoulder_sym.generated.schema import ACTIONS, REASONS, Status

__all__ = ["ACTIONS", "REASONS", "Status"]
