"""Rotation interop: scipy ``Rotation`` objects and rotation matrices <-> ZYX angles.

The package's convention (paper eq 4) is ``theta = (theta_x, theta_y, theta_z)`` rad with
``S = Rz(theta_z) Ry(theta_y) Rx(theta_x)``, S mapping moving-frame vectors to the base
frame.  In scipy that is ``Rotation.from_euler("ZYX", [theta_z, theta_y, theta_x])``
(capital letters: intrinsic axes, the angles in the order of the letters), so
``S == Rotation.from_euler("ZYX", theta[::-1]).as_matrix()`` (tested to 1e-15).

theta -> S is the generated ``rotation_matrix`` (derivation/statics.py); S -> theta and
the scipy conversions are scipy's (no formula typed here).  Angles coming back from a
matrix or a ``Rotation`` are canonical: theta_x, theta_z in [-pi, pi], |theta_y| <= pi/2.
"""

from __future__ import annotations

import numpy as np

from shoulder_sym._arrays import as_float_array
from shoulder_sym.errors import InputError
from shoulder_sym.generated import kinematics as gen

#: A matrix given as a rotation may differ from an orthonormal one with det +1 by at most
#: this much (max |S^T S - I|): scipy would otherwise orthonormalise it silently.
ORTHONORMAL_TOL = 1e-6


def _rotation_class():
    from scipy.spatial.transform import Rotation

    return Rotation


def is_rotation(x) -> bool:
    """True for a scipy ``Rotation`` (single or a stack)."""
    try:
        return isinstance(x, _rotation_class())
    except ImportError:  # pragma: no cover - scipy is a dependency
        return False


def theta_from_rotation(rotation) -> np.ndarray:
    """ZYX angles (..., 3) rad of a scipy ``Rotation`` ((3,) for a single one)."""
    if not is_rotation(rotation):
        raise InputError(f"rotation must be a scipy.spatial.transform.Rotation; got "
                         f"{type(rotation).__name__}")
    return np.ascontiguousarray(rotation.as_euler("ZYX")[..., ::-1])


def theta_from_matrix(matrix) -> np.ndarray:
    """ZYX angles (..., 3) rad of rotation matrices S (..., 3, 3) (base <- moving frame).

    InputError unless every matrix is finite, orthonormal within ORTHONORMAL_TOL and has
    determinant +1 (a reflection or a scaled matrix is not a pose)."""
    m = as_float_array(matrix, "matrix", 3, "1", finite=True)
    if m.ndim < 2 or m.shape[-2] != 3:
        raise InputError(f"matrix must have shape (..., 3, 3); got shape {m.shape}")
    flat = m.reshape(-1, 3, 3)
    err = np.abs(np.swapaxes(flat, -1, -2) @ flat - np.eye(3)).max(axis=(-2, -1))
    det = np.linalg.det(flat)
    bad = np.flatnonzero(~((err <= ORTHONORMAL_TOL) & (det > 0)))
    if bad.size:
        k = int(bad[0])
        idx = np.unravel_index(k, m.shape[:-2]) if m.ndim > 2 else ()
        raise InputError(f"matrix {tuple(int(i) for i in idx)} is not a rotation: "
                         f"max |S^T S - I| = {err[k]:.3g} (tolerance {ORTHONORMAL_TOL:g}), "
                         f"det = {det[k]:.6g} (must be +1)")
    theta = _rotation_class().from_matrix(flat).as_euler("ZYX")[:, ::-1]
    return np.ascontiguousarray(theta).reshape(m.shape[:-2] + (3,))


def matrix_from_theta(theta) -> np.ndarray:
    """S = Rz Ry Rx (..., 3, 3) of theta (..., 3) rad (the generated ``rotation_matrix``;
    NaN angles give NaN matrices)."""
    th = as_float_array(theta, "theta", 3, "rad", finite=False)
    return np.asarray(gen.rotation_matrix(*np.moveaxis(th, -1, 0)))


def rotation_from_theta(theta):
    """A scipy ``Rotation`` of theta (..., 3) rad: a single one for (3,), otherwise a
    1-D stack over the samples in C order (InputError for non-finite angles)."""
    th = as_float_array(theta, "theta", 3, "rad", finite=True)
    flat = th if th.ndim == 1 else th.reshape(-1, 3)
    return _rotation_class().from_euler("ZYX", flat[..., ::-1])


def as_theta(theta):
    """``theta`` itself, or the angles of a scipy ``Rotation`` (for ``Shoulder.ik``)."""
    return theta_from_rotation(theta) if is_rotation(theta) else theta
