"""Kinetics of the shoulder: equations of motion of the platform with a rigid load about
the fixed rotation centre (derived in derivation/dynamics.py, generated), inverse and
forward dynamics.

Public entry point: :class:`RigidLoad` (also ``shoulder_sym.RigidLoad``).
"""

from __future__ import annotations

from .equations import GRAVITY, energy, forward_dynamics, inverse_dynamics, regressor, terms
from .load import PARAMETER_NAMES, RigidLoad

__all__ = ["GRAVITY", "PARAMETER_NAMES", "RigidLoad", "energy", "forward_dynamics",
           "inverse_dynamics", "regressor", "terms"]
