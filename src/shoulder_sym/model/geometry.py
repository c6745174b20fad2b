"""The shoulder's model: geometry (paper section 3) and the eq 8 coefficients A-G."""

from __future__ import annotations

import math
import sys
from dataclasses import astuple, dataclass, fields

import numpy as np

from shoulder_sym.errors import GeometryError
from shoulder_sym.generated import kinematics as _gen


def _check_positive(name: str, values: dict) -> None:
    for key, v in values.items():
        if not isinstance(v, (int, float, np.floating, np.integer)) or isinstance(v, bool):
            raise GeometryError(f"{name}.{key} must be a real number; got {type(v).__name__}")
        if not math.isfinite(v) or v <= 0:
            raise GeometryError(f"{name}.{key} must be finite and > 0; got {v!r}")


#: Largest angle resolution (rad) that float64 leg lengths of a Coefficients set may have,
#: eps * A / min(B..G) (the paper's: 2.3e-15).
MAX_RESOLUTION = 1e-10


@dataclass(frozen=True)
class Coefficients:
    """Eq 8 coefficients A-G (m^2). The forward and inverse kinematics depend on these only."""

    A: float
    B: float
    C: float
    D: float
    E: float
    F: float
    G: float

    def __post_init__(self):
        _check_positive("Coefficients", {f.name: getattr(self, f.name) for f in fields(self)})
        for f in fields(self):
            object.__setattr__(self, f.name, float(getattr(self, f.name)))
        # A = lb^2 + lp^2 + ld^2 + lk^2 bounds the products (EQUATIONS.md): B^2 + D^2 =
        # (2 lb ld)^2, C^2 + E^2 = (2 lb lk)^2, F = 2 ld lp, G = 2 lk lp are each <= A^2.
        for name, value in (("hypot(B, D)", math.hypot(self.B, self.D)),
                            ("hypot(C, E)", math.hypot(self.C, self.E)),
                            ("F", self.F), ("G", self.G)):
            if not value <= self.A:
                raise GeometryError(f"Coefficients: {name} = {value!r} exceeds A = {self.A!r}; "
                                    "no geometry has these coefficients (2xy <= x^2 + y^2)")
        # rho^2 = A + (terms in B..G): in float64 a pose changes the legs only if those
        # terms are not lost beside A. eps * A / min(B..G) bounds the angle resolution.
        resolution = sys.float_info.epsilon * self.A / min(self.B, self.C, self.D, self.E,
                                                           self.F, self.G)
        if not resolution <= MAX_RESOLUTION:
            raise GeometryError(f"Coefficients: eps * A / min(B..G) = {resolution:.3g} rad, "
                                f"above {MAX_RESOLUTION:g} rad: in float64 the legs cannot "
                                "resolve the pose (A too large against B..G)")

    @classmethod
    def paper(cls) -> Coefficients:
        """The paper's measured values (section 4), given there to 4 decimals."""
        return cls(A=0.0268, B=0.0045, C=0.0083, D=0.0026, E=0.0048, F=0.0092, G=0.0169)

    def as_tuple(self) -> tuple[float, ...]:
        return astuple(self)


@dataclass(frozen=True)
class Geometry:
    """Geometry of paper Fig 2: ``lb = |CA_i|``, ``lp = |CC_1|``, ``ld``, ``lk`` the offsets
    of P_i in the moving frame (eq 2), all in m; ``alpha`` (rad) the angle between CA_4 and
    y_0, in (0, pi/2)."""

    lb: float
    lp: float
    ld: float
    lk: float
    alpha: float

    def __post_init__(self):
        _check_positive("Geometry", {f.name: getattr(self, f.name) for f in fields(self)})
        if self.alpha >= math.pi / 2:
            raise GeometryError(f"Geometry.alpha must be in (0, pi/2) rad; got {self.alpha!r}")
        for f in fields(self):
            object.__setattr__(self, f.name, float(getattr(self, f.name)))

    def as_tuple(self) -> tuple[float, ...]:
        return astuple(self)

    def coefficients(self) -> Coefficients:
        """A-G of this geometry (derived expressions, generated/EQUATIONS.md)."""
        return Coefficients(*(float(v) for v in _gen.coefficients(*self.as_tuple())))


#: Largest condition number of the four-leg Jacobian d rho / d theta a Shoulder accepts over
#: its workspace (checked on a 9 x 9 x 9 grid); the paper's is 2.9 within pi/6, 49 within
#: pi/3. Above it noise of sigma moves the pose by more than 1e3 sigma / |J|.
MAX_CONDITION = 1e3


def check_conditioning(coefficients: Coefficients, half_range: float) -> float:
    """The largest cond(d rho / d theta) over a 9^3 grid of |theta_i| <= half_range;
    GeometryError if it exceeds MAX_CONDITION (the legs cannot tell poses apart)."""
    axis = np.linspace(-half_range, half_range, 9)
    grid = np.stack(np.meshgrid(axis, axis, axis, indexing="ij"), axis=-1).reshape(-1, 3)
    with np.errstate(all="ignore"):
        J = _gen.ik_jacobian(*coefficients.as_tuple(), grid[:, 0], grid[:, 1], grid[:, 2])
        if not np.all(np.isfinite(J)):
            cond = math.inf
        else:
            sv = np.linalg.svd(J, compute_uv=False)
            cond = float(np.max(sv[:, 0] / sv[:, -1]))
    if not cond <= MAX_CONDITION:
        raise GeometryError(f"the four-leg Jacobian of {coefficients!r} has condition number "
                            f"{cond:.3g} within |theta_i| <= {half_range:.4g} rad, above the "
                            f"bound {MAX_CONDITION:g}: the legs cannot resolve the pose")
    return cond


def geometry_from_coefficients(
    coefficients: Coefficients, starts: int = 64, seed: int = 0
) -> list[tuple[Geometry, float]]:
    """Identify geometries whose A-G match ``coefficients`` in the least-squares sense.

    Seven equations, five unknowns (lb, lp, ld, lk, alpha). Returns every distinct local
    solution found from ``starts`` seeded random starts, as ``(geometry, residual)`` with the
    residual the RMS of the relative misfit of A-G, best first. For the paper's values two
    mirror geometries fit equally well: A-G fix the products lb ld, lb lk, lp ld, lp lk and
    the sum of squares A, so (lb, lp, ld, lk) -> (k lb, k lp, ld/k, lk/k) keeps B-G and two
    values of k keep A. The kinematics depends on A-G only, so both give the same FK and IK.
    """
    from scipy.optimize import least_squares

    target = np.array(coefficients.as_tuple())
    rng = np.random.default_rng(seed)
    scale = math.sqrt(target[0])

    def resid(x):
        return _gen.coefficients(*x) / target - 1.0

    def jac(x):
        return _gen.coefficients_jacobian(*x) / target[:, None]

    found: list[tuple[np.ndarray, float]] = []
    lower = np.array([1e-9] * 4 + [1e-9])
    upper = np.array([np.inf] * 4 + [math.pi / 2 - 1e-9])
    for _ in range(starts):
        x0 = np.concatenate([rng.uniform(0.05, 1.0, 4) * scale, [rng.uniform(0.1, 1.4)]])
        sol = least_squares(resid, x0, jac=jac, bounds=(lower, upper), xtol=1e-15, ftol=1e-15,
                            gtol=1e-15, method="trf")
        r = float(np.sqrt(np.mean(sol.fun**2)))
        if not any(np.allclose(sol.x, x, rtol=1e-6) for x, _ in found):
            found.append((sol.x, r))
    found.sort(key=lambda p: p[1])
    best = found[0][1]
    keep = [(Geometry(*map(float, x)), r) for x, r in found if r <= max(10 * best, 1e-12)]
    return keep
