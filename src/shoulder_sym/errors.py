"""One small hierarchy of errors; every one is a ``ValueError``."""

from __future__ import annotations


class ShoulderError(ValueError):
    """Base class of every error this package raises on bad input or failed solves."""


class InputError(ShoulderError):
    """An argument has the wrong shape, dtype or value."""


class GeometryError(InputError):
    """A geometry or coefficient set is not physical (non-positive or non-finite)."""


class BackendError(ShoulderError):
    """The requested backend is not available (e.g. the C extension was not built)."""


class FKError(ShoulderError):
    """Forward kinematics failed for a sample; ``index`` and ``status`` say which and why."""

    def __init__(self, message: str, index: tuple = (), status: int = 0):
        super().__init__(message)
        self.index = index
        self.status = status
