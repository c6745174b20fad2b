"""The public façade: :class:`Shoulder`, one class for every four-leg model (the paper's
symmetric eq 8 model or a built robot's general :class:`LegModel`): IK, FK, Jacobians,
CRLB, statics and the workspace scan."""

from __future__ import annotations

import math

import numpy as np

from shoulder_sym._arrays import as_float_array, as_positive_scalar
from shoulder_sym.errors import InputError
from shoulder_sym.generated import schema
from shoulder_sym.kinematics import cbackend, forward, rotations, single, strategies
from shoulder_sym.kinematics.legshoulder import GeneralLegs
from shoulder_sym.kinematics.result import FKResult
from shoulder_sym.kinematics.workspace import WorkspaceScan, scan
from shoulder_sym.model.geometry import Coefficients, Geometry
from shoulder_sym.model.kernels import PoseKernels, check_conditioning
from shoulder_sym.model.legmodel import LegModel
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
    """The hydraulic shoulder's kinematics and statics for one four-leg model.

    ``model``: a :class:`Coefficients` (the paper's symmetric model, eq 8: the exact
    closed form) or a :class:`LegModel` (a built robot: every attachment point and sensor
    offset, e.g. from :func:`shoulder_sym.calibrate`; FK seeds from the closed form of its
    nearest symmetric model and converges on its own legs).  Every method takes the same
    arguments and returns the same types, with the same status meanings, for both.
    ``half_range`` (rad) declares the workspace |theta_i| <= half_range used to flag
    out-of-workspace poses; the paper's workspace is pi/6 (at most pi/3: the range over which
    the FK acceptance test is verified, for both kinds of model).
    """

    def __init__(self, model, half_range: float = math.pi / 6):
        if not isinstance(model, (Coefficients, LegModel)):
            raise InputError("model must be a Coefficients (the eq 8 model) or a LegModel (a "
                             f"general four-leg model); got {type(model).__name__}")
        self.model = model
        self.half_range = as_positive_scalar(half_range, "half_range", "rad")
        general = isinstance(model, LegModel)
        limit = schema.MAX_HALF_RANGE
        if self.half_range > limit:
            raise InputError(f"half_range must be <= {limit!r} rad (pi/3, the range over "
                             f"which the FK acceptance test is verified); got {half_range!r}")
        #: The model's generated pose kernels (ik, Jacobians, null direction).
        self.kernels = PoseKernels.of(model)
        #: max cond(d rho / d theta) over the workspace (GeometryError above MAX_CONDITION)
        self.condition = check_conditioning(self.kernels, self.half_range)
        self._general = GeneralLegs(model, self.half_range) if general else None
        #: The eq 8 coefficients: the model itself, or for a general model those of its
        #: nearest symmetric model (the seed of its FK; not its exact kinematics).
        self.coefficients = self._general.seed_coefficients if general else model
        self._c = self.coefficients.as_tuple()

    @property
    def is_symmetric(self) -> bool:
        """True for the paper's eq 8 model (exact closed form), False for a LegModel."""
        return self._general is None

    @property
    def steps(self) -> int:
        """Gauss-Newton steps of the general model's fast pass, chosen when the model is
        built (the smallest with no fallback on seeded exact poses); 0 for the symmetric
        model, whose closed form needs none."""
        return 0 if self._general is None else self._general.steps

    @property
    def coefficient_tuple(self) -> tuple[float, ...]:
        """The eq 8 coefficients (A, B, C, D, E, F, G) in m^2, as the generated kernels and
        :mod:`shoulder_sym.kinematics.forward` take them (a general model's: its seed's)."""
        return self._c

    @classmethod
    def paper(cls, **kw) -> Shoulder:
        """The paper's robot as printed: its coefficients A-G (section 4, 4 decimals).

        Not exactly ``Shoulder(LegModel.paper())``: no geometry reproduces the seven rounded
        coefficients, and :meth:`LegModel.paper` is the geometry nearest to them; the two
        robots' legs differ by up to 0.21 mm over |theta_i| <= pi/6 (tests/test_legmodel.py)."""
        return cls(Coefficients.paper(), **kw)

    @classmethod
    def from_geometry(cls, geometry: Geometry, **kw) -> Shoulder:
        """The symmetric model of a paper geometry (its eq 8 coefficients)."""
        return cls(geometry.coefficients(), **kw)

    @classmethod
    def from_legs(cls, model, half_range: float = math.pi / 6) -> Shoulder:
        """``Shoulder(model, half_range)`` for a general :class:`LegModel` (InputError for
        anything else)."""
        if not isinstance(model, LegModel):
            raise InputError(f"model must be a LegModel; got {type(model).__name__}")
        return cls(model, half_range)

    def __repr__(self) -> str:
        return f"Shoulder({self.model!r}, half_range={self.half_range!r})"

    # -- inverse kinematics and Jacobians -------------------------------------------------
    def ik(self, theta, *, backend: str = "numpy") -> np.ndarray:
        """Leg lengths (..., 4) in m from ZYX angles theta (..., 3) in rad (eq 8).
        backend: "numpy" or "c" (the generated C99 via shoulder_sym.kinematics.cbackend).
        theta may be a scipy Rotation (kinematics.rotations; matrices: theta_from_matrix)."""
        theta = rotations.as_theta(theta)
        if self._general is not None:
            return self._general.ik(theta, backend=backend)
        th = as_float_array(theta, "theta", 3, "rad", finite=True)
        if _use_c(backend):
            return cbackend.ik(self._c, th)
        return forward.ik(self._c, th)

    def jacobian(self, theta, *, backend: str = "numpy") -> np.ndarray:
        """d rho / d theta, shape (..., 4, 3) in m/rad (row: leg, column: theta_x, y, z)."""
        if self._general is not None:
            return self._general.jacobian(theta, backend=backend)
        th = as_float_array(theta, "theta", 3, "rad", finite=True)
        if _use_c(backend):
            return cbackend.ik_jacobian(self._c, th)
        return forward.ik_jacobian(self._c, th)

    def fk_jacobian(self, rho, *, backend: str = "numpy") -> np.ndarray:
        """d theta / d rho of the closed-form map, shape (..., 3, 4) in rad/m.
        A row is all NaN where some rho_i <= 0 or the map is undefined (both backends)."""
        if self._general is not None:
            return self._general.fk_jacobian(rho, backend=backend)
        r = as_float_array(rho, "rho", 4, "m", finite=True)
        if _use_c(backend):
            return cbackend.fk_jacobian(self._c, r)[0]
        return forward.fk_jacobian(self._c, r)

    def parameter_jacobian(self, theta) -> np.ndarray:
        """d rho / d (the 28 LegModel parameters), (..., 4, 28) (m/m), columns in
        ``PARAMETER_NAMES`` order: the identification Jacobian of a general model
        (InputError for the symmetric one, whose parameters are A-G: build
        ``Shoulder(LegModel.from_geometry(geometry))`` to identify a symmetric robot)."""
        if self._general is None:
            raise InputError("parameter_jacobian is the Jacobian with respect to a LegModel's "
                             "28 parameters; this Shoulder has the symmetric eq 8 model: use "
                             "Shoulder(LegModel.from_geometry(geometry))")
        return self._general.parameter_jacobian(theta)

    def crlb(self, theta, sigma: float) -> np.ndarray:
        """Cramer-Rao bound sigma^2 (J^T J)^-1 (rad^2), shape (..., 3, 3), for i.i.d. leg
        noise of standard deviation ``sigma`` (m)."""
        s = as_positive_scalar(sigma, "sigma", "m")
        J = self.jacobian(theta)
        return s * s * np.linalg.inv(np.swapaxes(J, -1, -2) @ J)

    # -- forward kinematics ----------------------------------------------------------------
    def fk(self, rho, method: str = "closed", *, theta0=None, refine: bool = False,
           sigma: float = DEFAULT_SIGMA, factor: float = DEFAULT_FACTOR, track: bool = False,
           legs=None, errors: str | None = None, backend: str = "numpy",
           theta0_tol: float | None = None) -> FKResult:
        """Forward kinematics: leg lengths rho (..., 4) in m -> :class:`FKResult`.

        method: "closed" (exact, default), "quasi-closed" (the paper's, from ``theta0``,
            default home; ``track=True`` warm-starts each sample from the previous one),
            "least-squares" (SciPy on the four leg residuals, from ``theta0``).
        refine: polish with Gauss-Newton on the four legs (maximum likelihood).
        sigma: leg noise level (m); |redundancy| > factor * sigma flags INCONSISTENT.
        legs: three distinct leg indices (0-based), e.g. (0, 1, 2) when leg 4's sensor is
            known bad: degraded mode, every solution of those legs enumerated
            (``FKResult.branches``) and one chosen (:func:`forward.select_candidate`):
            with ``theta0`` (the setpoint or the previous pose) the nearest, OK only with a
            margin: it lies within ``theta0_tol`` of theta0 and every other solution further
            than THREE_MARGIN * theta0_tol = 2 theta0_tol (plus noise, max-abs over the
            angles), else SINGULAR (two fit) or WRONG_BRANCH (none near theta0); no wrong
            branch is OK while the guess is within 2 theta0_tol of the truth.  Without
            ``theta0``: OK exactly where one solution lies in the declared workspace
            (|theta_i| <= half_range plus noise), SINGULAR where several do,
            OUT_OF_WORKSPACE where none does.  ``residual`` is then the RMS over those three
            legs and ``redundancy`` the (informational) 4-leg value; no INCONSISTENT check.
            A general LegModel: the symmetric seed model's branches, each polished on the
            model's own three legs, deduplicated; the same rule.
        theta0_tol: legs= mode only: the guess tolerance (rad), the caller's bound on
            |theta0_i - theta_i|; default THREE_THETA0_TOL = 0.05; finite, > 0 and
            < pi/4.
        errors: "status" (per-sample status, never raises for a bad sample) or "raise"
            (FKError naming the first bad sample); default "raise" for a single (4,) input,
            "status" for a batch.
        backend: "numpy" or "c" (generated C99, the same statuses; method="closed" with
            refine=False only; raw_theta is NaN there for non-finite/non-positive input).
            With legs= (either model, with or without theta0) the C twin of the three-leg
            route (src/c/general_three.c, shoulder_fk_three_full): the same statuses, fields
            and branches.

        theta0: (..., 3) rad, broadcast to rho's leading shape; validated (numeric, finite,
            that shape) for every method and backend, also where it is unused
            (method="closed", refine, backend="c").
        Every bad argument raises InputError naming it: bools are not numbers here
        (sigma=True), legs must be integers (1.9 and "012" are refused), masked arrays are
        refused (pass ``rho.filled(np.nan)``: masked legs then come back NON_FINITE).  An
        empty batch (0, 4) gives empty results.

        A general :class:`LegModel`: "closed" seeds from the closed form of its nearest
        symmetric model and converges by Gauss-Newton on its own four legs (the
        maximum-likelihood pose, so ``refine`` changes nothing; ``theta0``, when given,
        replaces the seed); "least-squares" the same from ``theta0``; "quasi-closed"
        raises InputError (no general form); see ``GeneralLegs.solve``.

        The options are validated into a :class:`strategies.FKOptions`, and the method's
        strategy runs in :func:`strategies.run` (chunks of FK_CHUNK samples).  One plain
        sample (a float64 (4,) array or four floats) with the closed form's options takes
        :func:`single.fk_one` first: the same answer, without the batch pipeline.
        """
        if (theta0 is None and method == "closed"
                and refine is False and track is False and legs is None
                and (errors is None or errors == "raise" or errors == "status")
                and (sigma is DEFAULT_SIGMA or single.plain_positive(sigma))
                and (factor is DEFAULT_FACTOR or single.plain_positive(factor))):
            sample = single.plain_sample(rho)
            if sample is not None:
                if self._general is None:
                    parts = single.fk_one(self._c, self.half_range, sample, sigma, factor,
                                          errors, backend)
                else:
                    parts = single.general_one(self._general, sample, sigma, factor, errors,
                                               backend)
                if parts is not None:
                    return FKResult._direct(*parts, method="closed")
        opts = strategies.FKOptions.parse(method, refine=refine, sigma=sigma, factor=factor,
                                          track=track, legs=legs, errors=errors,
                                          backend=backend, theta0_tol=theta0_tol)
        if self._general is not None:
            return self._general.solve(rho, theta0, opts)
        shape, *parts = strategies.run(self._c, self.half_range, rho, theta0, opts)
        return FKResult._from_flat(shape, opts.method, *parts)

    def monitor(self, rho, sigma: float = DEFAULT_SIGMA, **kw):
        """Leg-sensor fault monitor over readings rho (T, 4) in m: per-sample alarm, leg,
        bias and the accommodated pose; see :func:`shoulder_sym.faults.monitor.monitor`."""
        from shoulder_sym.faults.monitor import monitor

        return monitor(self, rho, sigma, **kw)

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

    # -- statics (shoulder_sym.statics.forces; omega in the base frame, forces + = push) ----------
    def angular_jacobian(self, theta) -> np.ndarray:
        """d rho / d omega (..., 4, 3) in m/rad, omega the base-frame angular velocity;
        the legs' torque is J^T f. d rho / d theta = angular_jacobian @ euler_rate_map."""
        return statics.angular_jacobian(self.kernels, theta)

    def euler_rate_map(self, theta) -> np.ndarray:
        """E (..., 3, 3) with omega = E theta_dot (omega in the base frame)."""
        return statics.euler_rate_map(theta)

    def angular_velocity(self, theta, rho_dot) -> tuple[np.ndarray, np.ndarray]:
        """(omega (..., 3) rad/s, redundancy n . rho_dot (...) m/s) from leg rates (m/s)."""
        return statics.angular_velocity(self.kernels, theta, rho_dot)

    def null_direction(self, theta) -> np.ndarray:
        """Unit internal-force direction n (..., 4): J^T n = 0, (1, 1, 1, 1)/2 at home."""
        return statics.null_direction(self.kernels, theta)

    def leg_forces(self, theta, torque, *, preload=None, limits=None) -> statics.LegForces:
        """Leg forces (N, + = push) for ``torque`` (..., 3) N m about the centre, base frame:
        min-norm plus ``preload`` * n, or with ``limits=(f_min, f_max)`` the preload with
        the largest margin; see :func:`statics.leg_forces`."""
        return statics.leg_forces(self.kernels, theta, torque, preload=preload, limits=limits)

    def torque_capacity(self, theta, limits) -> statics.TorqueCapacity:
        """Largest torque norm (N m) available in every direction (and per axis, and for
        each three-leg subset) with forces inside ``limits``; see
        :func:`statics.torque_capacity`."""
        return statics.torque_capacity(self.kernels, theta, limits)

    def stiffness(self, theta, leg_stiffness) -> np.ndarray:
        """K = J^T diag(k) J (..., 3, 3) in N m/rad for leg stiffness k (N/m)."""
        return statics.stiffness(self.kernels, theta, leg_stiffness)

    # -- kinetics (shoulder_sym.dynamics: torque about the centre, base frame, T = J^T f) ---
    def inverse_dynamics(self, theta, theta_dot, theta_ddot, load, gravity=(0.0, 0.0, -9.81),
                         *, backend: str = "numpy") -> np.ndarray:
        """Torque (..., 3) N m about the rotation centre, base frame, that the legs must
        apply to move ``load`` (a RigidLoad) so; gravity (3,) m/s^2, base frame.  See
        :func:`dynamics.inverse_dynamics`."""
        from shoulder_sym.dynamics import equations

        if _use_c(backend):
            th, td, tdd, load, g = equations.validated(theta, theta_dot, theta_ddot, load,
                                                       gravity)
            return cbackend.inverse_dynamics(th, td, tdd, load.parameters, g)
        return equations.inverse_dynamics(theta, theta_dot, theta_ddot, load, gravity)

    def forward_dynamics(self, theta, theta_dot, torque, load, gravity=(0.0, 0.0, -9.81)):
        """theta_ddot (..., 3) rad/s^2 under the legs' base-frame torque (..., 3) N m about
        the centre; see :func:`dynamics.forward_dynamics`."""
        from shoulder_sym.dynamics import equations

        return equations.forward_dynamics(theta, theta_dot, torque, load, gravity)

    def trajectory_forces(self, theta, theta_dot, theta_ddot, load, gravity=(0.0, 0.0, -9.81),
                          *, preload=None, limits=None, times=None, backend: str = "numpy"):
        """Leg forces (N) along a planned motion (n, 3) with ``preload`` / ``limits``: where
        the limits are exceeded and the minimum feasible time scaling; see
        :func:`dynamics.trajectory_forces`.  backend "c" (symmetric model): the torque and
        the min-norm forces from the generated C kernel (src/c/dynamics.c)."""
        from functools import partial

        from shoulder_sym.dynamics import forces

        kernel = None
        if _use_c(backend):
            if not self.is_symmetric:
                raise InputError("backend='c' for the dynamics needs the symmetric model (eq 8 "
                                 "coefficients); use backend='numpy' for a general leg model")
            kernel = partial(cbackend.inverse_dynamics_forces, self._c)
        return forces.trajectory_forces(self, theta, theta_dot, theta_ddot, load, gravity,
                                        preload=preload, limits=limits, times=times,
                                        c_kernel=kernel)

    def identify_load(self, theta, theta_dot, theta_ddot, leg_forces, sigma_force,
                      gravity=(0.0, 0.0, -9.81)):
        """The load's nine inertial parameters (.load, .covariance) from measured leg forces
        (n, 4) N with noise ``sigma_force`` N; see :func:`dynamics.identify_load`."""
        from shoulder_sym.dynamics import identification

        return identification.identify_load(self, theta, theta_dot, theta_ddot, leg_forces,
                                            sigma_force, gravity)
