"""Kinetics of the shoulder: equations of motion of the platform with a rigid load about
the fixed rotation centre (derived in derivation/dynamics.py, generated), inverse and
forward dynamics, leg forces along a trajectory, load identification from the leg force
sensors, and simulation.

Public entry points: :class:`RigidLoad` (also ``shoulder_sym.RigidLoad``) and the
``Shoulder`` methods ``inverse_dynamics``, ``forward_dynamics``, ``trajectory_forces``,
``identify_load``; the functions here take the shoulder (any model with ``jacobian``)
as their first argument.
"""

from __future__ import annotations

from .equations import GRAVITY, energy, forward_dynamics, inverse_dynamics, regressor, terms
from .forces import TrajectoryForces, leg_forces, trajectory_forces
from .identification import (
    ExcitingTrajectory,
    IdentifiedLoad,
    exciting_trajectory,
    identify_load,
)
from .load import PARAMETER_NAMES, RigidLoad

__all__ = ["GRAVITY", "PARAMETER_NAMES", "ExcitingTrajectory", "IdentifiedLoad", "RigidLoad",
           "Simulation", "Tracking", "TrajectoryForces", "computed_torque", "energy",
           "exciting_trajectory", "forward_dynamics", "identify_load", "inverse_dynamics",
           "leg_forces", "regressor", "simulate", "terms", "trajectory_forces"]


def __getattr__(name):  # the simulation (scipy.integrate) only when used
    if name in ("Simulation", "Tracking", "computed_torque", "simulate"):
        from . import simulation

        return getattr(simulation, name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
