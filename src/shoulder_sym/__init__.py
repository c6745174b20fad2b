"""shoulder-sym: derived, generated, exact kinematics of the hydraulic shoulder.

Conventions: ``theta = (theta_x, theta_y, theta_z)`` in rad with
``S = Rz(theta_z) Ry(theta_y) Rx(theta_x)``; ``rho = (rho_1..rho_4)`` in m, legs 1 and 2
end at P1, legs 3 and 4 at P2; arrays broadcast over leading axes.
"""

from __future__ import annotations

from shoulder_sym._version import __version__
from shoulder_sym.calibration.fit import calibrate, self_calibrate
from shoulder_sym.errors import BackendError, FKError, GeometryError, InputError, ShoulderError
from shoulder_sym.kinematics.result import FKResult
from shoulder_sym.kinematics.shoulder import Shoulder
from shoulder_sym.model.geometry import Coefficients, Geometry, geometry_from_coefficients
from shoulder_sym.model.legmodel import LegModel
from shoulder_sym.status import Status

__all__ = [
    "BackendError", "Coefficients", "FKError", "FKResult", "Geometry", "GeometryError",
    "InputError", "LegModel", "Shoulder", "ShoulderError", "Status", "calibrate",
    "geometry_from_coefficients", "self_calibrate", "__version__",
]
