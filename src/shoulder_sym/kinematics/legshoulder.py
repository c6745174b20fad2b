"""Kinematics of a general leg model: the engine behind ``Shoulder(LegModel)``
(:class:`GeneralLegs`; users go through :class:`~shoulder_sym.Shoulder`).

No closed form is known for the general model (eq 8 loses its structure: the squared
form involves all nine entries of S).  FK therefore seeds from the exact closed form of
the nearest symmetric model (A-G fitted by least squares to the model's squared form,
:meth:`LegModel.nearest_coefficients`, applied to rho - o) and runs Gauss-Newton on the
four general leg residuals to convergence: the maximum-likelihood pose under i.i.d.
Gaussian leg noise.  Every formula comes from the generated ``legmodel_*`` functions.
"""

from __future__ import annotations

import math

import numpy as np

from shoulder_sym._arrays import as_float_array, as_positive_scalar
from shoulder_sym.errors import InputError
from shoulder_sym.generated import kinematics as gen
from shoulder_sym.generated import schema
from shoulder_sym.kinematics import cbackend, forward, strategies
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
        fk finds no pose (statuses other than OK, INCONSISTENT, OUT_OF_WORKSPACE)."""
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

        method "closed": the exact closed form of the nearest symmetric model (eq 12 and
            its reduction, on rho - o) as the seed, then Gauss-Newton on the four general
            leg residuals to convergence: the maximum-likelihood pose, so ``refine`` changes
            nothing; ``theta0``, when given, replaces the seed (a warm start).
        method "least-squares": SciPy ``least_squares`` on the four general leg residuals
            from ``theta0`` (default home), then the same checks.
        Statuses, first applicable in this order:
          NON_FINITE / NON_POSITIVE: a leg reading is NaN/inf, or rho_i - o_i <= 0;
          UNREACHABLE: the nearest symmetric model has no real pose for rho - o and
            Gauss-Newton from home explains no pose either;
          SINGULAR: the seed's circle branch is ambiguous (circle_margin < 2 factor sigma,
            the rule of Shoulder.fk) or J^T J has rcond < RCOND_MIN at the solution;
          NOT_CONVERGED: no step below STEP_TOL within MAX_ITER (checked before
            INCONSISTENT, as Shoulder.fk does for its iterative methods);
          INCONSISTENT: |n . r| > factor sigma, n the unit left-null vector of the
            general leg Jacobian, r = rho - ik(theta);
          NOT_CONVERGED: the explained part of the residual sqrt(|r|^2 - (n . r)^2)
            exceeds ACCEPT_FACTOR sigma (the answer is not the maximum-likelihood pose);
          OUT_OF_WORKSPACE: |theta_i| > half_range.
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
        n = flat.shape[0]
        if theta0 is not None:  # numeric, finite, broadcast to shape + (3,): (n, 3) rad
            theta0 = start_poses(theta0, shape)
        elif method == "least-squares":
            theta0 = start_poses(None, shape)
        if use_c:
            return self._fk_c(flat, shape, theta0, sigma, factor, errors, method)
        status = np.zeros(n, dtype=np.int64)
        finite = forward.rows_all(np.isfinite(flat))
        good = finite & forward.rows_all(flat - self._offset > 0)
        status[~finite] = Status.NON_FINITE
        status[finite & ~good] = Status.NON_POSITIVE
        work = np.where(good[:, None], flat, self.ik(np.zeros(3)))

        def flag(mask, code):
            if mask.any():
                status[(status == Status.OK) & mask] = code

        if theta0 is None:
            out = forward.closed(self._c, work - self._offset)
            seed = out.theta
            seed_bad = ~((out.reach > 0) & (out.circle_disc >= 0)
                         & forward.rows_all(np.isfinite(seed)))
            seed = np.where(seed_bad[:, None], 0.0, seed)
            ambiguous = out.circle_margin < 2 * factor * sigma
        else:
            seed = np.array(theta0)
            seed_bad = ambiguous = np.zeros(n, dtype=bool)
        if method == "least-squares":
            theta, conv = forward.least_squares(self._m, work, seed, gen.legmodel_ik,
                                                gen.legmodel_ik_jacobian)
            rcond = _rcond(self._m, theta)
        else:
            theta, conv, rcond = gauss_newton(self._m, work, seed)
        with np.errstate(all="ignore"):
            cols = (*work[0].tolist(), *theta[0].tolist()) if n == 1 else (*work.T, *theta.T)
            lc = gen.legmodel_leg_check(*self._m, *cols)
            residual = np.asarray(lc.residual, dtype=np.float64).reshape(n)
            redundancy = np.asarray(lc.redundancy, dtype=np.float64).reshape(n)
            null = np.asarray(lc.null, dtype=np.float64).reshape(n, 4)
            explained = np.sqrt(np.maximum(4 * residual**2 - redundancy**2, 0.0))
        explains = conv & (explained <= schema.ACCEPT_FACTOR * sigma)
        flag(seed_bad & ~explains, Status.UNREACHABLE)
        flag(ambiguous | ~(rcond >= RCOND_MIN), Status.SINGULAR)
        flag(~conv, Status.NOT_CONVERGED)  # before INCONSISTENT, as in Shoulder.fk
        flag(~(np.abs(redundancy) <= factor * sigma), Status.INCONSISTENT)
        flag(~explains, Status.NOT_CONVERGED)
        flag(forward.rows_any(~(np.abs(theta) <= self.half_range + WORKSPACE_TOL)),
             Status.OUT_OF_WORKSPACE)
        raw = theta.copy()
        ok = status == Status.OK
        with np.errstate(divide="ignore"):
            detectable = np.where(ok[:, None], factor * sigma / np.abs(null), np.nan)
        if not ok.all():
            theta = np.where(ok[:, None], theta, np.nan)
            residual = np.where(good, residual, np.nan)
            redundancy = np.where(good, redundancy, np.nan)
            if errors == "raise":
                raise_first(status, shape, flat)
        return FKResult._from_flat(shape, method, theta, residual, redundancy, status, raw,
                                   detectable)

    def _fk_c(self, flat, shape, theta0, sigma, factor, errors, method) -> FKResult:
        """fk through src/c/legmodel.c (the same rules; raw_theta NaN for NON_FINITE and
        NON_POSITIVE input)."""
        n = flat.shape[0]
        rho = np.ascontiguousarray(flat, dtype=np.float64)
        t0 = None if theta0 is None else _rows(theta0, 3)  # validated by fk (start_poses)
        theta, raw = np.empty((n, 3)), np.empty((n, 3))
        residual, redundancy = np.empty(n), np.empty(n)
        status = np.empty(n, dtype=np.intc)
        bad = cbackend.library().legmodel_fk(self._m, rho, t0, sigma, factor, self.half_range,
                                          theta, raw, residual, redundancy, status)
        status = status.astype(np.int64)
        if bad and errors == "raise":
            raise_first(status, shape, flat)
        ok = status == Status.OK
        detectable = np.full((n, 4), np.nan)
        if ok.any():  # n from the generated numpy kernel at the C answer
            with np.errstate(all="ignore"):
                lc = gen.legmodel_leg_check(*self._m, *rho[ok].T, *theta[ok].T)
                detectable[ok] = factor * sigma / np.abs(np.asarray(lc.null).reshape(-1, 4))
        return FKResult._from_flat(shape, method, theta, residual, redundancy, status, raw,
                                   detectable)


def gauss_newton(m: tuple, rho: np.ndarray, theta: np.ndarray, max_iter: int = MAX_ITER,
                 tol: float = STEP_TOL):
    """Gauss-Newton on rho (n, 4) - legmodel_ik(theta) from theta (n, 3) (rad).

    Returns (theta, converged, rcond of J^T J at the result); each sample stops once
    its step is below ``tol`` (rad) in every angle, so converged samples stop costing.
    """
    theta = np.array(theta, dtype=np.float64)
    n = theta.shape[0]
    conv = np.zeros(n, dtype=bool)
    active = np.arange(n)
    with np.errstate(all="ignore"):
        for _ in range(max_iter):
            th = theta[active]
            k = active.size
            # one sample: Python floats (scalar arithmetic, ~10x faster than 1-element arrays)
            args = (*m, *(th[0].tolist() if k == 1 else (th[:, 0], th[:, 1], th[:, 2])))
            resid = rho[active] - np.reshape(gen.legmodel_ik(*args), (k, 4))
            J = np.reshape(gen.legmodel_ik_jacobian(*args), (k, 4, 3))
            JtJ = np.einsum("nki,nkj->nij", J, J)
            Jtr = np.einsum("nki,nk->ni", J, resid)
            fin = np.isfinite(JtJ).all(axis=(1, 2)) & np.isfinite(Jtr).all(axis=1)
            JtJ[~fin] = np.eye(3)
            Jtr[~fin] = 0.0
            scale = np.trace(JtJ, axis1=1, axis2=2) / 3
            solvable = fin & (np.linalg.det(JtJ) > 1e-15 * scale**3)
            step = np.full_like(Jtr, np.nan)
            step[solvable] = np.linalg.solve(JtJ[solvable], Jtr[solvable][..., None])[..., 0]
            theta[active] = th + np.where(solvable[:, None], step, 0.0)
            done = solvable & (np.abs(step) <= tol).all(axis=1)
            failed = ~solvable | ~np.isfinite(theta[active]).all(axis=1)
            conv[active[done]] = True
            active = active[~done & ~failed]
            if active.size == 0:
                break
    return theta, conv, _rcond(m, theta)


def _rcond(m: tuple, theta: np.ndarray) -> np.ndarray:
    """Reciprocal condition number of J^T J (n) at theta (n, 3) rad; 0 where not finite."""
    n = theta.shape[0]
    with np.errstate(all="ignore"):
        last = theta[0].tolist() if n == 1 else (theta[:, 0], theta[:, 1], theta[:, 2])
        J = np.reshape(gen.legmodel_ik_jacobian(*m, *last), (n, 4, 3))
        JtJ = np.einsum("nki,nkj->nij", J, J)
        fin = np.isfinite(JtJ).all(axis=(1, 2))
        JtJ[~fin] = 0.0
        ev = np.linalg.eigvalsh(JtJ)
        return np.where(fin, ev[:, 0] / ev[:, -1], 0.0)


def _stack(out, lead: tuple, trail: tuple) -> np.ndarray:
    """A generated function's (..., trail) result as a float64 array of that shape."""
    return np.asarray(out, dtype=np.float64).reshape(lead + trail)
