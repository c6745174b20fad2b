"""The rigid body that rotates with the platform: :class:`RigidLoad`.

Everything that moves with the platform (the platform itself and its payload) enters the
equations of motion only through two quantities about the fixed rotation centre, both in
the moving frame: the inertia tensor I (3 x 3, kg m^2) and the first moment h = m c
(3,, kg m; c the centre of mass).  The nine numbers
``parameters = (I_xx, I_xy, I_xz, I_yy, I_yz, I_zz, h_x, h_y, h_z)`` are the order of the
generated kernels, the regressor's columns and :class:`IdentifiedLoad.covariance`.  The
mass alone is not among them: torques about a fixed point do not identify it
(generated/EQUATIONS.md, 'Equations of motion').  Loads add (``platform + payload``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .._arrays import as_float_array, as_positive_scalar
from ..errors import InputError

#: Names of the nine inertial parameters, in their fixed order.
PARAMETER_NAMES = ("I_xx", "I_xy", "I_xz", "I_yy", "I_yz", "I_zz", "m c_x", "m c_y", "m c_z")
#: Their units.
PARAMETER_UNITS = ("kg m^2",) * 6 + ("kg m",) * 3
#: The inertia is accepted as symmetric when |I - I^T| <= SYMMETRY_TOL * max|I|.
SYMMETRY_TOL = 1e-12
_UPPER = ((0, 0), (0, 1), (0, 2), (1, 1), (1, 2), (2, 2))


def _inertia_from(p) -> np.ndarray:
    xx, xy, xz, yy, yz, zz = p[:6]
    return np.array([[xx, xy, xz], [xy, yy, yz], [xz, yz, zz]], dtype=float)


@dataclass(frozen=True, eq=False)
class RigidLoad:
    """A rigid body rotating about the fixed centre of the spherical joint.

    inertia: (3, 3) inertia tensor about the rotation centre, moving frame (kg m^2),
        symmetric (to SYMMETRY_TOL relative; stored symmetrised).
    first_moment: (3,) h = m c, mass times the centre of mass, moving frame (kg m).
    physical: check that the inertia is one of a real body (positive semi-definite with
        principal moments obeying the triangle inequality, to 1e-12 relative); pass False
        for estimates (:func:`identify_load` does), which noise can push outside.

    InputError names the problem (shape, non-finite, asymmetric, not physical).
    """

    inertia: np.ndarray
    first_moment: np.ndarray
    physical: bool = True

    def __post_init__(self):
        I = np.asarray(self.inertia)
        if I.shape != (3, 3):
            raise InputError(f"inertia must have shape (3, 3) (kg m^2); got shape {I.shape}")
        I = as_float_array(I, "inertia", 3, "kg m^2", finite=True)
        h = as_float_array(self.first_moment, "first_moment", 3, "kg m", finite=True)
        if h.shape != (3,):
            raise InputError(f"first_moment must have shape (3,) (kg m); got shape {h.shape}")
        scale = float(np.max(np.abs(I)))
        if np.max(np.abs(I - I.T)) > SYMMETRY_TOL * scale:
            raise InputError(f"inertia must be symmetric (kg m^2); got {I.tolist()}")
        I = (I + I.T) / 2
        if self.physical:
            lam = np.linalg.eigvalsh(I)
            tol = 1e-12 * max(scale, 1e-300)
            if lam[0] < -tol:
                raise InputError(f"inertia must be positive semi-definite (kg m^2); its "
                                 f"principal moments are {lam.tolist()}")
            if lam[0] + lam[1] < lam[2] - tol:
                raise InputError("inertia must have principal moments obeying the triangle "
                                 f"inequality (a real body); got {lam.tolist()}")
        I.setflags(write=False)
        h = h.copy()
        h.setflags(write=False)
        object.__setattr__(self, "inertia", I)
        object.__setattr__(self, "first_moment", h)

    # -- constructors ---------------------------------------------------------------------
    @classmethod
    def from_parameters(cls, parameters, physical: bool = True) -> RigidLoad:
        """From the nine parameters (I_xx, I_xy, I_xz, I_yy, I_yz, I_zz, h_x, h_y, h_z)."""
        p = as_float_array(parameters, "parameters", 9, "kg m^2, kg m", finite=True)
        if p.shape != (9,):
            raise InputError(f"parameters must have shape (9,); got shape {p.shape}")
        return cls(_inertia_from(p), p[6:], physical=physical)

    @classmethod
    def point_mass(cls, mass: float, position) -> RigidLoad:
        """A point mass ``mass`` (kg) at ``position`` (3,) m from the centre, moving frame."""
        m = as_positive_scalar(mass, "mass", "kg")
        c = as_float_array(position, "position", 3, "m", finite=True)
        if c.shape != (3,):
            raise InputError(f"position must have shape (3,) (m); got shape {c.shape}")
        return cls(m * (np.dot(c, c) * np.eye(3) - np.outer(c, c)), m * c)

    @classmethod
    def from_centre_of_mass(cls, mass: float, centre, inertia_at_centre) -> RigidLoad:
        """A body of ``mass`` (kg) with centre of mass ``centre`` (3,) m and inertia about
        its centre of mass ``inertia_at_centre`` (3, 3) kg m^2, moving frame (parallel-axis
        theorem: I = I_c + m (|c|^2 1 - c c^T))."""
        m = as_positive_scalar(mass, "mass", "kg")
        c = as_float_array(centre, "centre", 3, "m", finite=True)
        if c.shape != (3,):
            raise InputError(f"centre must have shape (3,) (m); got shape {c.shape}")
        Ic = cls(inertia_at_centre, np.zeros(3)).inertia
        return cls(Ic + m * (np.dot(c, c) * np.eye(3) - np.outer(c, c)), m * c)

    @classmethod
    def box(cls, mass: float, size, centre) -> RigidLoad:
        """A homogeneous box of ``mass`` (kg), edge lengths ``size`` (3,) m along the moving
        axes, centred at ``centre`` (3,) m."""
        a = as_float_array(size, "size", 3, "m", finite=True)
        if a.shape != (3,) or not np.all(a > 0):
            raise InputError(f"size must be three positive lengths (m); got {size!r}")
        m = as_positive_scalar(mass, "mass", "kg")
        Ic = m / 12 * np.diag([a[1]**2 + a[2]**2, a[0]**2 + a[2]**2, a[0]**2 + a[1]**2])
        return cls.from_centre_of_mass(m, centre, Ic)

    # -- views ----------------------------------------------------------------------------
    @property
    def parameters(self) -> np.ndarray:
        """(9,) I_xx, I_xy, I_xz, I_yy, I_yz, I_zz (kg m^2), h_x, h_y, h_z (kg m)."""
        return np.array([self.inertia[i, j] for i, j in _UPPER] + list(self.first_moment))

    def __add__(self, other: RigidLoad) -> RigidLoad:
        if not isinstance(other, RigidLoad):
            return NotImplemented
        return RigidLoad(self.inertia + other.inertia, self.first_moment + other.first_moment,
                         physical=self.physical and other.physical)

    def __repr__(self) -> str:
        return (f"RigidLoad(inertia={self.inertia.tolist()!r}, "
                f"first_moment={self.first_moment.tolist()!r})")


def as_load(load) -> RigidLoad:
    if not isinstance(load, RigidLoad):
        raise InputError(f"load must be a shoulder_sym.RigidLoad; got {type(load).__name__}")
    return load
