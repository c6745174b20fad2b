"""The public façade: :class:`Shoulder` (IK, FK, Jacobians, CRLB, workspace scan)."""

from __future__ import annotations

import math

import numpy as np

from shoulder_sym._arrays import as_float_array, as_positive_scalar
from shoulder_sym.errors import InputError
from shoulder_sym.generated import schema
from shoulder_sym.kinematics import cbackend, forward, single, strategies
from shoulder_sym.kinematics.result import FKResult
from shoulder_sym.kinematics.workspace import WorkspaceScan, scan
from shoulder_sym.model.geometry import Coefficients, Geometry, check_conditioning
from shoulder_sym.statics import forces as statics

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
        if self.half_range > schema.MAX_HALF_RANGE:
            raise InputError(f"half_range must be <= {schema.MAX_HALF_RANGE!r} rad (pi/3), the "
                             "range over which the FK acceptance test is verified; got "
                             f"{half_range!r}")
        #: max cond(d rho / d theta) over the workspace (GeometryError above MAX_CONDITION)
        self.condition = check_conditioning(coefficients, self.half_range)
        self._c = coefficients.as_tuple()

    @property
    def coefficient_tuple(self) -> tuple[float, ...]:
        """The eq 8 coefficients (A, B, C, D, E, F, G) in m^2, as the generated kernels and
        :mod:`shoulder_sym.kinematics.forward` take them."""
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
        backend: "numpy" or "c" (the generated C99 via shoulder_sym.kinematics.cbackend)."""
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
        A row is all NaN where some rho_i <= 0 or the map is undefined (both backends)."""
        r = as_float_array(rho, "rho", 4, "m", finite=True)
        if _use_c(backend):
            return cbackend.fk_jacobian(self._c, r)[0]
        return forward.fk_jacobian(self._c, r)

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

        theta0: (..., 3) rad, broadcast to rho's leading shape; validated (numeric, finite,
            that shape) for every method and backend, also where it is unused
            (method="closed", refine, backend="c").
        Every bad argument raises InputError naming it: bools are not numbers here
        (sigma=True), legs must be integers (1.9 and "012" are refused), masked arrays are
        refused (pass ``rho.filled(np.nan)``: masked legs then come back NON_FINITE).  An
        empty batch (0, 4) gives empty results.

        The options are validated into a :class:`strategies.FKOptions`, and the method's
        strategy runs in :func:`strategies.run` (chunks of FK_CHUNK samples).  One plain
        sample (a float64 (4,) array or four floats) with the closed form's options takes
        :func:`single.fk_one` first: the same answer, without the batch pipeline.
        """
        if (theta0 is None and method == "closed" and refine is False and track is False
                and legs is None and (errors is None or errors == "raise"
                                      or errors == "status")
                and (sigma is DEFAULT_SIGMA or single.plain_positive(sigma))
                and (factor is DEFAULT_FACTOR or single.plain_positive(factor))):
            sample = single.plain_sample(rho)
            if sample is not None:
                parts = single.fk_one(self._c, self.half_range, sample, sigma, factor,
                                      errors, backend)
                if parts is not None:
                    return FKResult._direct(*parts, method="closed")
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
        InputError for a non-positive or non-finite argument and for a grid of more than
        :data:`workspace.MAX_SCAN_POSES` poses (every pose is held at once, ~350 B each).
        """
        return scan(self, half_range, step, rcond_threshold, det_threshold, error_threshold)

    @classmethod
    def from_legs(cls, model, half_range: float = math.pi / 6):
        """The shoulder of a general LegModel (general.py: the nearest symmetric model's
        closed form, one model correction, Gauss-Newton on the rotation, the symmetric
        path's checks), see legshoulder; half_range <= pi/3 (InputError beyond), and the
        model's four-leg Jacobian must have cond <= MAX_CONDITION over the declared
        workspace (GeometryError).  ``LegShoulder`` itself takes any half_range and
        checks no conditioning, for studies."""
        from shoulder_sym.kinematics.general import check_conditioning
        from shoulder_sym.kinematics.legshoulder import LegShoulder

        h = as_positive_scalar(half_range, "half_range", "rad")
        if h > schema.MAX_HALF_RANGE:
            raise InputError(f"half_range must be <= {schema.MAX_HALF_RANGE!r} rad (pi/3) "
                             "for a general leg model: the range over which its FK is "
                             f"verified; got {half_range!r}")
        out = LegShoulder(model, half_range=h)
        check_conditioning(out._m, h)
        return out

    # -- statics (shoulder_sym.statics.forces; omega in the base frame, forces + = push) ----------
    def angular_jacobian(self, theta) -> np.ndarray:
        """d rho / d omega (..., 4, 3) in m/rad, omega the base-frame angular velocity;
        the legs' torque is J^T f. d rho / d theta = angular_jacobian @ euler_rate_map."""
        return statics.angular_jacobian(self._c, theta)

    def euler_rate_map(self, theta) -> np.ndarray:
        """E (..., 3, 3) with omega = E theta_dot (omega in the base frame)."""
        return statics.euler_rate_map(theta)

    def angular_velocity(self, theta, rho_dot) -> tuple[np.ndarray, np.ndarray]:
        """(omega (..., 3) rad/s, redundancy n . rho_dot (...) m/s) from leg rates (m/s)."""
        return statics.angular_velocity(self._c, theta, rho_dot)

    def null_direction(self, theta) -> np.ndarray:
        """Unit internal-force direction n (..., 4): J^T n = 0, (1, 1, 1, 1)/2 at home."""
        return statics.null_direction(self._c, theta)

    def leg_forces(self, theta, torque, *, preload=None, limits=None) -> statics.LegForces:
        """Leg forces (N, + = push) for ``torque`` (..., 3) N m about the centre, base frame:
        min-norm plus ``preload`` * n, or with ``limits=(f_min, f_max)`` the preload with
        the largest margin; see :func:`statics.leg_forces`."""
        return statics.leg_forces(self._c, theta, torque, preload=preload, limits=limits)

    def torque_capacity(self, theta, limits) -> statics.TorqueCapacity:
        """Largest torque norm (N m) available in every direction (and per axis, and for
        each three-leg subset) with forces inside ``limits``; see
        :func:`statics.torque_capacity`."""
        return statics.torque_capacity(self._c, theta, limits)

    def stiffness(self, theta, leg_stiffness) -> np.ndarray:
        """K = J^T diag(k) J (..., 3, 3) in N m/rad for leg stiffness k (N/m)."""
        return statics.stiffness(self._c, theta, leg_stiffness)
