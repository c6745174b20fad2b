"""Kinematics of a general leg model: the engine behind ``Shoulder(LegModel)``
(:class:`GeneralLegs`; users go through :class:`~shoulder_sym.Shoulder`).

No closed form is known for the general model (eq 8 loses its structure: the squared
form involves all nine entries of S).  FK is :func:`shoulder_sym.kinematics.general.
general_fk`: the exact closed form of the nearest symmetric model (A-G fitted by least
squares to the model's squared form, :meth:`LegModel.nearest_coefficients`), one
first-order model correction, ``steps`` Gauss-Newton steps on the rotation matrix and a
check pass that certifies convergence; the symmetric path's trust rules on the general
model for the samples that pass is not certain (docs/general_fk.md).  The answer is the
maximum-likelihood pose under i.i.d. Gaussian leg noise.  Every formula comes from the
generated ``legmodel_*`` and ``general_fk_*`` functions.
"""

from __future__ import annotations

import math
from functools import lru_cache

import numpy as np

from shoulder_sym._arrays import as_float_array, as_positive_scalar
from shoulder_sym.errors import InputError
from shoulder_sym.generated import kinematics as gen
from shoulder_sym.generated import schema
from shoulder_sym.kinematics import cbackend, forward, general, strategies
from shoulder_sym.kinematics.general import gauss_newton  # noqa: F401 (calibration's)
from shoulder_sym.kinematics.result import FKResult
from shoulder_sym.kinematics.strategies import BACKENDS, FKOptions, raise_first, start_poses
from shoulder_sym.model.legmodel import LegModel
from shoulder_sym.status import Status

#: Gauss-Newton stops when every angle moved less than this (rad).
STEP_TOL = schema.LEGMODEL_STEP_TOL
MAX_ITER = schema.LEGMODEL_MAX_ITER
#: J^T J with reciprocal condition number below this at the solution is SINGULAR
#: (the workspace scan's textbook threshold).  All three shared with the C (schema.py).
RCOND_MIN = schema.LEGMODEL_RCOND_MIN
WORKSPACE_TOL = schema.WORKSPACE_TOL


def _use_c(backend: str) -> bool:
    """True for the C backend (src/c/legmodel.c in shoulder_sym._ckin); InputError for an
    unknown backend, BackendError if the extension is not built or is stale."""
    if backend not in BACKENDS:
        raise InputError(f"backend must be one of {BACKENDS}; got {backend!r}")
    if backend == "c":
        cbackend.library()
        return True
    return False


def _rows(x, last: int) -> np.ndarray:
    return np.ascontiguousarray(x, dtype=np.float64).reshape(-1, last)


class GeneralLegs:
    """The kinematics engine of a general :class:`LegModel` (``Shoulder`` delegates here):
    ik, jacobian, fk_jacobian, parameter_jacobian and fk with statuses and
    :class:`FKResult`; ``half_range`` (rad) declares the workspace |theta_i| <= half_range
    for OUT_OF_WORKSPACE.  backend: "numpy" (generated numpy) or "c" (the generated C
    kernels and src/c/legmodel.c through shoulder_sym._ckin).
    """

    def __init__(self, model: LegModel, half_range: float = math.pi / 6):
        if not isinstance(model, LegModel):
            raise InputError(f"model must be a LegModel; got {type(model).__name__}")
        self.model = model
        self.half_range = as_positive_scalar(half_range, "half_range", "rad")
        self._m = tuple(model.parameters.tolist())
        self._offset = model.offset.copy()
        self.seed_coefficients = model.nearest_coefficients()
        self._c = self.seed_coefficients.as_tuple()
        #: fast-pass Gauss-Newton steps, screen allowance for the model error (m) and the
        #: largest condition number over the declared workspace (general.build)
        self.steps, self.model_error, self.condition = _build(self._m, self._c,
                                                              self.half_range)
        self._prepared = None  # the C backend's prepared model, on first use

    def prepared(self) -> bytes:
        """The model prepared for the C backend (cbackend.general_prepare), made once."""
        if self._prepared is None:
            self._prepared = cbackend.general_prepare(self._m, self.steps, self.model_error)
        return self._prepared

    # -- inverse kinematics and Jacobians -------------------------------------------------
    def ik(self, theta, *, backend: str = "numpy") -> np.ndarray:
        """Leg lengths (..., 4) in m, rho_i = |S p_i - a_i| + o_i, from theta (..., 3) rad."""
        return self._pose_map("legmodel_ik", theta, backend, (4,))

    def jacobian(self, theta, *, backend: str = "numpy") -> np.ndarray:
        """d rho / d theta, shape (..., 4, 3) in m/rad (row: leg, column: theta_x, y, z)."""
        return self._pose_map("legmodel_ik_jacobian", theta, backend, (4, 3))

    def _pose_map(self, name: str, theta, backend: str, trail: tuple) -> np.ndarray:
        """The generated ``name`` (numpy kernel or the binding's function of that name) of
        theta (..., 3) rad, shaped (...) + ``trail``."""
        use_c = _use_c(backend)
        th = as_float_array(theta, "theta", 3, "rad", finite=True)
        if use_c:
            flat = _rows(th, 3)
            out = np.empty((flat.shape[0], math.prod(trail)))
            getattr(cbackend.library(), name)(self._m, flat, out)
            return out.reshape(th.shape[:-1] + trail)
        return _stack(getattr(gen, name)(*self._m, *np.moveaxis(th, -1, 0)), th.shape[:-1],
                      trail)

    def parameter_jacobian(self, theta) -> np.ndarray:
        """d rho / d (28 parameters), shape (..., 4, 28) (m/m), columns in
        :data:`PARAMETER_NAMES` order: the identification Jacobian."""
        th = as_float_array(theta, "theta", 3, "rad", finite=True)
        return _stack(gen.legmodel_parameter_jacobian(*self._m, *np.moveaxis(th, -1, 0)),
                      th.shape[:-1], (4, 28))

    def fk_jacobian(self, rho, *, backend: str = "numpy") -> np.ndarray:
        """d theta / d rho of the FK map (the least-squares pose), shape (..., 3, 4) rad/m:
        pinv(J) = (J^T J)^-1 J^T at the solution, exact where the legs are consistent
        (a curvature term of the order of the residual is neglected elsewhere).  NaN where
        fk finds no pose (statuses other than OK, INCONSISTENT, OUT_OF_WORKSPACE);
        InputError for non-finite rho, as for the symmetric model."""
        rho = as_float_array(rho, "rho", 4, "m", finite=True)
        res = self.fk(rho, errors="status", backend=backend)
        usable = np.isin(res.status, (Status.OK, Status.INCONSISTENT, Status.OUT_OF_WORKSPACE))
        th = np.where(usable[..., None], res.raw_theta, 0.0)
        J = self.jacobian(th, backend=backend)
        Jt = np.swapaxes(J, -1, -2)
        out = np.linalg.solve(Jt @ J, Jt)
        return np.where(usable[..., None, None], out, np.nan)

    # -- forward kinematics ----------------------------------------------------------------
    def fk(self, rho, method: str = "closed", *, theta0=None, **options) -> FKResult:
        """:meth:`solve` with the keyword options of :meth:`Shoulder.fk` (validated)."""
        return self.solve(rho, theta0, FKOptions.parse(method, **options))

    def solve(self, rho, theta0, opts: FKOptions) -> FKResult:
        """Forward kinematics on the general model: rho (..., 4) in m -> :class:`FKResult`,
        with the options of :meth:`Shoulder.fk` already validated (``opts``).

        method "closed": kinematics/general.py: the nearest symmetric model's closed form,
            one model correction, Gauss-Newton on the rotation, certified convergence, and
            the symmetric path's checks (the maximum-likelihood pose, so ``refine`` changes
            nothing); ``theta0``, when given, starts the Gauss-Newton steps (the seeded
            answer is then one more ambiguity candidate).
        method "least-squares": SciPy ``least_squares`` on the four general leg residuals
            from ``theta0`` (default home); its answer starts the same solver and checks.
        Statuses, first applicable in this order (kinematics/general.py):
          NON_FINITE / NON_POSITIVE: a leg reading is NaN/inf, or rho_i - o_i <= 0;
          UNREACHABLE: the nearest symmetric model has no real pose for rho - o, and
            neither Gauss-Newton from there nor any candidate explains the legs;
          SINGULAR: the seed's circle branch is ambiguous (circle_margin < 2 factor sigma),
            J^T J has rcond < RCOND_MIN at the answer, or a second, distinct pose in the
            workspace is accepted about as well (the ambiguity candidates);
          NOT_CONVERGED: no pose found that is within ACCEPT_FACTOR sigma of the
            maximum-likelihood pose although the legs may be consistent (a solver miss,
            never reported as INCONSISTENT);
          INCONSISTENT: |n . r| > factor sigma at the best pose found (and every candidate),
            n the unit left-null vector of the general leg Jacobian, r = rho - ik(theta);
          OUT_OF_WORKSPACE: |theta_i| > half_range + (factor + ACCEPT_FACTOR) sqrt(CRLB_ii)
            (the noise margin).
        """
        if opts.method == "quasi-closed":
            raise InputError("method='quasi-closed' is the paper's method for the symmetric "
                             "model (eqs 13-16, in the coefficients A-G); a general LegModel "
                             "has no such form: use method='closed' (closed-form seed and "
                             "Gauss-Newton on the general legs) or 'least-squares'")
        if opts.excluded is not None:  # three legs: the seed model's branches, polished
            shape, *parts = strategies.run(self._c, self.half_range, rho, theta0, opts,
                                           (self._m, self._offset))
            return FKResult._from_flat(shape, opts.method, *parts)
        method, sigma, factor, errors = opts.method, opts.sigma, opts.factor, opts.errors
        use_c = opts.backend == "c"
        if use_c:
            cbackend.library()
        r = as_float_array(rho, "rho", 4, "m", finite=False)
        if errors is None:
            errors = "raise" if r.ndim == 1 else "status"
        shape = r.shape[:-1]
        flat = r.reshape(-1, 4)
        if theta0 is not None:  # numeric, finite, broadcast to shape + (3,): (n, 3) rad
            theta0 = start_poses(theta0, shape)
        elif method == "least-squares":
            theta0 = start_poses(None, shape)
        if use_c:
            return self._fk_c(flat, shape, theta0, sigma, factor, errors, method)
        if method == "least-squares":
            start = np.where(forward.rows_all(np.isfinite(flat))[:, None], flat,
                             self.ik(np.zeros(3)))
            t, _ = forward.least_squares(self._m, start, np.array(theta0), gen.legmodel_ik,
                                         gen.legmodel_ik_jacobian)
            theta0 = np.where(np.isfinite(t), t, 0.0)
        theta, residual, redundancy, status, raw, detectable = general.general_fk(
            self._m, self._c, self.steps, self.half_range, flat, theta0, sigma, factor,
            self.model_error)
        if errors == "raise" and not (status == Status.OK).all():
            raise_first(status, shape, flat)
        return FKResult._from_flat(shape, method, theta, residual, redundancy, status, raw,
                                   detectable)

    def _fk_c(self, flat, shape, theta0, sigma, factor, errors, method) -> FKResult:
        """fk through src/c/general_fk.c (the same rules as general.general_fk)."""
        theta, residual, redundancy, status, raw, detectable = cbackend.general_fk(
            self.prepared(), self.half_range, flat, theta0, sigma, factor)
        if errors == "raise" and not (status == Status.OK).all():
            raise_first(status, shape, flat)
        return FKResult._from_flat(shape, method, theta, residual, redundancy, status, raw,
                                   detectable)


@lru_cache(maxsize=64)
def _build(m: tuple, c: tuple, half_range: float) -> tuple:
    """(steps, model_error, condition) of a model and workspace, once (general.py)."""
    cond = general.condition_number(m, half_range)
    return (general.choose_steps(m, half_range), general.model_error(m, c, half_range),
            cond)


def _stack(out, lead: tuple, trail: tuple) -> np.ndarray:
    """A generated function's (..., trail) result as a float64 array of that shape."""
    return np.asarray(out, dtype=np.float64).reshape(lead + trail)
