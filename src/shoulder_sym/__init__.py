"""shoulder-sym: derived, generated, exact kinematics of the hydraulic shoulder.

Conventions: ``theta = (theta_x, theta_y, theta_z)`` in rad with
``S = Rz(theta_z) Ry(theta_y) Rx(theta_x)``; ``rho = (rho_1..rho_4)`` in m, legs 1 and 2
end at P1, legs 3 and 4 at P2; arrays broadcast over leading axes.
"""

from __future__ import annotations

from .dynamics.load import RigidLoad
from .errors import BackendError, FKError, GeometryError, InputError, ShoulderError
from .geometry import Coefficients, Geometry, geometry_from_coefficients
from .shoulder import FKResult, Shoulder
from .status import Status

__version__ = "0.1.0"

__all__ = [
    "BackendError", "Coefficients", "FKError", "FKResult", "Geometry", "GeometryError",
    "InputError", "RigidLoad", "Shoulder", "ShoulderError", "Status", "geometry_from_coefficients",
    "__version__",
]
