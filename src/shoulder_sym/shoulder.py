"""The public façade: :class:`Shoulder` (IK, FK, Jacobians, CRLB, workspace scan)."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from . import cbackend, forward, strategies
from ._arrays import as_float_array, as_positive_scalar
from .errors import InputError
from .generated import kinematics as gen
from .generated import schema
from .geometry import Coefficients, Geometry
from .status import Status
from .workspace import WorkspaceScan, scan

#: Default leg-length noise level sigma (m): a typical LVDT resolution of 10 um.
#: (This and the next two come from derivation/generate.py CONSTANTS, shared with the C.)
DEFAULT_SIGMA = schema.DEFAULT_SIGMA
#: Default consistency factor: a sample is inconsistent when |redundancy| > FACTOR * sigma.
#: Under i.i.d. N(0, sigma^2) leg noise the redundancy residual is N(0, sigma^2), so 6 sigma
#: gives a false-alarm probability of 2e-9 per sample.
DEFAULT_FACTOR = schema.DEFAULT_FACTOR
#: Tolerance (rad) on the workspace bound, so a pose on the boundary is not flagged.
WORKSPACE_TOL = schema.WORKSPACE_TOL
BACKENDS = strategies.BACKENDS
METHODS = strategies.METHODS
#: Larger numpy batches run FK_CHUNK samples at a time (see strategies.run).
FK_CHUNK = strategies.FK_CHUNK
_use_c = strategies.use_c


@dataclass(frozen=True)
class FKResult:
    """Result of :meth:`Shoulder.fk`.

    theta: (..., 3) ZYX angles (rad), NaN wherever ``status != 0``.
    residual: (...) RMS over the four legs of rho - ik(theta) (m).
    redundancy: (...) fourth-leg consistency residual n . (rho - ik(theta)) (m).
    status: (...) int codes, see :class:`Status`.
    raw_theta: (..., 3) what the solver returned before the status checks (for studies of
        failure; never feed it to a controller).
    """

    theta: np.ndarray
    residual: np.ndarray
    redundancy: np.ndarray
    status: np.ndarray
    raw_theta: np.ndarray
    method: str

    @property
    def ok(self) -> np.ndarray:
        return self.status == Status.OK

    @classmethod
    def _from_flat(cls, shape: tuple, method: str, theta, residual, redundancy, status,
                   raw_theta) -> FKResult:
        """Reshape per-sample arrays (n, ...) to the caller's leading shape."""
        return cls(theta=theta.reshape(shape + (3,)), residual=residual.reshape(shape),
                   redundancy=redundancy.reshape(shape), status=status.reshape(shape),
                   raw_theta=raw_theta.reshape(shape + (3,)), method=method)


class Shoulder:
    """The hydraulic shoulder's kinematics for one set of eq 8 coefficients.

    ``half_range`` (rad) declares the workspace |theta_i| <= half_range used to flag
    out-of-workspace poses; the paper's workspace is pi/6.
    """

    def __init__(self, coefficients: Coefficients, half_range: float = math.pi / 6):
        if not isinstance(coefficients, Coefficients):
            raise InputError(f"coefficients must be a Coefficients; got {type(coefficients)}")
        self.coefficients = coefficients
        self.half_range = as_positive_scalar(half_range, "half_range", "rad")
        self._c = coefficients.as_tuple()

    @property
    def coefficient_tuple(self) -> tuple[float, ...]:
        """The eq 8 coefficients (A, B, C, D, E, F, G) in m^2, as the generated kernels and
        :mod:`shoulder_sym.forward` take them."""
        return self._c

    @classmethod
    def paper(cls, **kw) -> Shoulder:
        return cls(Coefficients.paper(), **kw)

    @classmethod
    def from_geometry(cls, geometry: Geometry, **kw) -> Shoulder:
        return cls(geometry.coefficients(), **kw)

    def __repr__(self) -> str:
        return f"Shoulder({self.coefficients!r}, half_range={self.half_range!r})"

    # -- inverse kinematics and Jacobians -------------------------------------------------
    def ik(self, theta, *, backend: str = "numpy") -> np.ndarray:
        """Leg lengths (..., 4) in m from ZYX angles theta (..., 3) in rad (eq 8).
        backend: "numpy" or "c" (the generated C99 via shoulder_sym.cbackend)."""
        th = as_float_array(theta, "theta", 3, "rad", finite=True)
        if _use_c(backend):
            return cbackend.ik(self._c, th)
        return forward.ik(self._c, th)

    def jacobian(self, theta, *, backend: str = "numpy") -> np.ndarray:
        """d rho / d theta, shape (..., 4, 3) in m/rad (row: leg, column: theta_x, y, z)."""
        th = as_float_array(theta, "theta", 3, "rad", finite=True)
        if _use_c(backend):
            return cbackend.ik_jacobian(self._c, th)
        return forward.ik_jacobian(self._c, th)

    def fk_jacobian(self, rho, *, backend: str = "numpy") -> np.ndarray:
        """d theta / d rho of the closed-form map, shape (..., 3, 4) in rad/m.
        backend="c" also gives NaN where rho <= 0 or the map is undefined."""
        r = as_float_array(rho, "rho", 4, "m", finite=True)
        if _use_c(backend):
            return cbackend.fk_jacobian(self._c, r)[0]
        with np.errstate(all="ignore"):
            return gen.fk_jacobian(*self._c, *np.moveaxis(r, -1, 0))

    def crlb(self, theta, sigma: float) -> np.ndarray:
        """Cramer-Rao bound sigma^2 (J^T J)^-1 (rad^2), shape (..., 3, 3), for i.i.d. leg
        noise of standard deviation ``sigma`` (m)."""
        s = as_positive_scalar(sigma, "sigma", "m")
        J = self.jacobian(theta)
        return s * s * np.linalg.inv(np.swapaxes(J, -1, -2) @ J)

    # -- forward kinematics ----------------------------------------------------------------
    def fk(self, rho, method: str = "closed", *, theta0=None, refine: bool = False,
           sigma: float = DEFAULT_SIGMA, factor: float = DEFAULT_FACTOR, track: bool = False,
           legs=None, errors: str | None = None, backend: str = "numpy") -> FKResult:
        """Forward kinematics: leg lengths rho (..., 4) in m -> :class:`FKResult`.

        method: "closed" (exact, default), "quasi-closed" (the paper's, from ``theta0``,
            default home; ``track=True`` warm-starts each sample from the previous one),
            "least-squares" (SciPy on the four leg residuals, from ``theta0``).
        refine: polish with Gauss-Newton on the four legs (maximum likelihood).
        sigma: leg noise level (m); |redundancy| > factor * sigma flags INCONSISTENT.
        legs: three distinct leg indices (0-based), e.g. (0, 1, 2) when leg 4's sensor is
            known bad: degraded mode, every solution of those legs enumerated and the one
            nearest ``theta0`` returned (default home; give the setpoint or the previous
            pose, within THREE_THETA0_TOL = 0.05 rad of the truth in every angle), see
            :func:`forward.three_legs` for the SINGULAR / WRONG_BRANCH rules.
            ``residual`` is then the RMS over those three legs and ``redundancy`` the
            (informational) 4-leg value; no INCONSISTENT check.
        errors: "status" (per-sample status, never raises for a bad sample) or "raise"
            (FKError naming the first bad sample); default "raise" for a single (4,) input,
            "status" for a batch.
        backend: "numpy" or "c" (generated C99, the same statuses; method="closed" with
            refine=False only; raw_theta is NaN there for non-finite/non-positive input).

        The options are validated into a :class:`strategies.FKOptions`, and the method's
        strategy runs in :func:`strategies.run` (chunks of FK_CHUNK samples).
        """
        opts = strategies.FKOptions.parse(method, refine=refine, sigma=sigma, factor=factor,
                                          track=track, legs=legs, errors=errors,
                                          backend=backend)
        shape, *parts = strategies.run(self._c, self.half_range, rho, theta0, opts)
        return FKResult._from_flat(shape, opts.method, *parts)

    # -- workspace --------------------------------------------------------------------------
    def workspace_scan(self, half_range: float = math.pi / 3, step: float = math.radians(3),
                       rcond_threshold: float = 1e-8, det_threshold: float = 0.05,
                       error_threshold: float = 1e-10) -> WorkspaceScan:
        """Scan the cube |theta_i| <= half_range (rad) on a grid of spacing ``step`` (rad).

        Reports the minimum reciprocal condition number of J^T J (4-leg Jacobian; below
        ``rcond_threshold`` is singular, the textbook check), the minimum |det M| of the
        closed form's 2x2 (below ``det_threshold`` it uses its circle branch or is close to),
        and the maximum closed-form round-trip error (above ``error_threshold`` rad flagged).
        """
        return scan(self, half_range, step, rcond_threshold, det_threshold, error_threshold)
