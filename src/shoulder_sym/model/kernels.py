"""A model's generated pose kernels behind one interface: leg lengths, leg Jacobians and the
internal-force direction of the paper's symmetric model (eq 8 coefficients A-G) or of a
general four-leg :class:`~shoulder_sym.model.legmodel.LegModel`.

Statics, maps, calibration and the fault monitor take a :class:`PoseKernels` and so work
on every model; each method evaluates one generated numpy function of ``generated/``.
All take theta (..., 3) in rad (already validated) and broadcast over leading axes.
"""

from __future__ import annotations

import math

import numpy as np

from shoulder_sym.errors import GeometryError
from shoulder_sym.generated import kinematics as gen
from shoulder_sym.model.geometry import Coefficients
from shoulder_sym.model.legmodel import LegModel

#: Largest condition number of the four-leg Jacobian d rho / d theta a Shoulder accepts over
#: its workspace (checked on a 9 x 9 x 9 grid); the paper's is 2.9 within pi/6, 49 within
#: pi/3. Above it noise of sigma moves the pose by more than 1e3 sigma / |J|.
MAX_CONDITION = 1e3


def _stack(out, lead: tuple, trail: tuple) -> np.ndarray:
    """A generated function's (..., trail) result as a float64 array of that shape."""
    return np.asarray(out, dtype=np.float64).reshape(lead + trail)


class PoseKernels:
    """The generated kernels of one model: ``name`` ('symmetric' or 'general'), ``args``
    (the model's arguments of the generated functions: A-G in m^2, or the 28 LegModel
    parameters in m) and the functions themselves."""

    __slots__ = ("name", "args", "_ik", "_jac", "_ang", "_null")

    def __init__(self, name: str, args: tuple, ik, jac, ang, null):
        self.name, self.args = name, args
        self._ik, self._jac, self._ang, self._null = ik, jac, ang, null

    @classmethod
    def of(cls, model) -> PoseKernels:
        """The kernels of a :class:`Coefficients` (eq 8), a :class:`LegModel` or a tuple of
        the seven coefficients A-G (m^2)."""
        if isinstance(model, PoseKernels):
            return model
        if isinstance(model, LegModel):
            return cls("general", tuple(model.parameters.tolist()), gen.legmodel_ik,
                       gen.legmodel_ik_jacobian, gen.legmodel_angular_jacobian,
                       gen.legmodel_null_direction)
        args = model.as_tuple() if isinstance(model, Coefficients) else tuple(model)
        return cls("symmetric", args, gen.ik, gen.ik_jacobian, gen.angular_jacobian,
                   gen.null_direction)

    def _call(self, fn, theta: np.ndarray, trail: tuple) -> np.ndarray:
        th = np.asarray(theta, dtype=np.float64)
        return _stack(fn(*self.args, *np.moveaxis(th, -1, 0)), th.shape[:-1], trail)

    def ik(self, theta) -> np.ndarray:
        """Leg lengths rho (..., 4) in m."""
        return self._call(self._ik, theta, (4,))

    def ik_jacobian(self, theta) -> np.ndarray:
        """d rho / d theta (..., 4, 3) in m/rad."""
        return self._call(self._jac, theta, (4, 3))

    def angular_jacobian(self, theta) -> np.ndarray:
        """d rho / d omega (..., 4, 3) in m/rad, omega the base-frame angular velocity."""
        return self._call(self._ang, theta, (4, 3))

    def null_direction(self, theta) -> np.ndarray:
        """Unit n (..., 4) with J_omega^T n = 0, (1, 1, 1, 1)/2 at home (symmetric)."""
        return self._call(self._null, theta, (4,))


def check_conditioning(model, half_range: float) -> float:
    """The largest cond(d rho / d theta) of ``model`` (as :meth:`PoseKernels.of` takes it)
    over a 9^3 grid of |theta_i| <= half_range (rad), the whole declared workspace;
    GeometryError if it exceeds MAX_CONDITION (the legs cannot tell poses apart)."""
    axis = np.linspace(-half_range, half_range, 9)
    grid = np.stack(np.meshgrid(axis, axis, axis, indexing="ij"), axis=-1).reshape(-1, 3)
    with np.errstate(all="ignore"):
        J = PoseKernels.of(model).ik_jacobian(grid)
        if not np.all(np.isfinite(J)):
            cond = math.inf
        else:
            sv = np.linalg.svd(J, compute_uv=False)
            cond = float(np.max(sv[:, 0] / sv[:, -1]))
    if not cond <= MAX_CONDITION:
        raise GeometryError(f"the four-leg Jacobian of {model!r} has condition number "
                            f"{cond:.3g} within |theta_i| <= {half_range:.4g} rad, above the "
                            f"bound {MAX_CONDITION:g}: the legs cannot resolve the pose")
    return cond
