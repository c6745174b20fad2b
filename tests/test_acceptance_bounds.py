"""The acceptance bounds of the C forward kinematics at their edges, against numpy.

Seeded random leg readings almost never put a sample next to a bound, so a C rule
loosened tenfold (src/c/shoulder_kinematics.c accepted(), src/c/general_fk.c the
candidates' "passes" and the fast pass's consistency) went unnoticed by the 1e5-sample
comparisons.  Here the readings are built to sit just inside or just outside a bound:

* an exact pair: two distinct poses a, b with ik(a) == ik(b) to 1e-14 m (solved by least
  squares from a pose and its mirror (-theta_x, -theta_y, theta_z)), plus a leg error eps
  with null(a).eps = 4.5 u and null(b).eps = 6.5 u (u = 10 um): one pose consistent, the
  other |redundancy| = 6.5 u.  With factor 6: sigma = u rejects b (6.5 u > 6 sigma) and the
  answer is OK; sigma = 1.1 u accepts b (5.9 sigma) and, its squared redundancy within
  (AMBIGUITY_FACTOR sigma)^2 of a's, the sample is SINGULAR.  A redundancy bound ten times
  looser accepts b at sigma = u: SINGULAR there too.
* a pure redundancy: exact legs plus eps along the null vector, |eps| = 7 sigma (just
  outside factor 6: INCONSISTENT) and 5 sigma (just inside: OK, the pose unchanged).

The explained-residual bound (|r - (n.r) n| <= ACCEPT_FACTOR sigma) of a pose after a
converged polish cannot be brought near its edge at any physical sigma: a converged
Gauss-Newton pose is a stationary point, where the explained part is |J step| <=
|J| * 1e-13 rad (below 1e-12 m, measured below, where the rounding of
sqrt(4 res^2 - red^2) sets the floor); docs/c-api.md says which mutants of
that bound are equivalent for that reason.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.optimize import least_squares

from shoulder_sym import Shoulder, Status
from shoulder_sym.kinematics import cbackend
from shoulder_sym.model.legmodel import LegModel, perturbed

pytestmark = pytest.mark.skipif(not cbackend.available(), reason="C backend not built")

U = 1e-5  # m: the redundancy unit of the constructed readings
FLIP = np.array([-1.0, -1.0, 1.0])


def _null(sh, theta) -> np.ndarray:
    """The unit vector orthogonal to the columns of d rho / d theta at theta."""
    u, _, _ = np.linalg.svd(sh.jacobian(theta))
    return u[:, 3]


def _exact_pairs(sh, seed: int, tries: int) -> list:
    """Distinct poses (a, b), |theta_i| < 1.04 rad, with |ik(a) - ik(b)| <= 1e-14 m."""
    rng = np.random.default_rng(seed)
    pairs = []
    for _ in range(tries):
        ta = rng.uniform(-1.0, 1.0, 3)
        start = np.r_[ta[1], ta * FLIP + rng.normal(0.0, 0.05, 3)]

        def gap(x, ta=ta):
            return sh.ik(np.array([ta[0], x[0], ta[2]])) - sh.ik(x[1:])

        r = least_squares(gap, start, xtol=1e-15, ftol=1e-15, gtol=1e-15)
        a, b = np.array([ta[0], r.x[0], ta[2]]), r.x[1:]
        if (np.max(np.abs(gap(r.x))) <= 1e-14 and np.max(np.abs(a - b)) > 0.05
                and np.all(np.abs(a) < 1.04) and np.all(np.abs(b) < 1.04)):
            pairs.append((a, b))
    return pairs


def _pair_readings(sh, pairs) -> np.ndarray:
    """ik(a) + eps with null(a).eps = 4.5 U, null(b).eps = 6.5 U (minimum-norm eps)."""
    rows = []
    for a, b in pairs:
        m = np.array([_null(sh, a), _null(sh, b)])
        eps = np.linalg.lstsq(m, np.array([4.5 * U, 6.5 * U]), rcond=None)[0]
        rows.append(sh.ik(a) + eps)
    return np.array(rows)


def _statuses(sh, rho, sigma):
    ref = sh.fk(rho, errors="status", sigma=sigma)
    out = sh.fk(rho, errors="status", sigma=sigma, backend="c")
    assert np.array_equal(out.status, ref.status), (sigma, ref.status, out.status)
    both = ref.ok & out.ok
    assert np.max(np.abs(out.theta[both] - ref.theta[both]), initial=0.0) <= 1e-10
    return ref.status


@pytest.fixture(scope="module")
def symmetric():
    return Shoulder.paper(half_range=math.pi / 3)


@pytest.fixture(scope="module")
def general():
    legs = perturbed(LegModel.paper(), np.random.default_rng(7), 1e-3, 1e-3)
    return Shoulder.from_legs(legs, half_range=math.pi / 3)


@pytest.mark.parametrize("model", ["symmetric", "general"])
def test_second_pose_just_outside_the_redundancy_bound_is_not_accepted(model, request):
    """The pair readings: OK at sigma = U (b rejected: 6.5 sigma > 6 sigma), SINGULAR at
    1.1 U (b accepted); C equals numpy at both and on a sweep around them.  Kills the
    candidate redundancy bound loosened 10x in accepted() (shoulder_kinematics.c) and in
    the general model's candidate test (general_fk.c)."""
    sh = request.getfixturevalue(model)
    pairs = _exact_pairs(sh, seed=1, tries=40 if model == "symmetric" else 12)
    assert len(pairs) >= 3
    rho = _pair_readings(sh, pairs)
    inside = _statuses(sh, rho, 1.1 * U)
    outside = _statuses(sh, rho, U)
    assert np.all(inside == Status.SINGULAR)
    flips = outside == Status.OK
    assert flips.sum() >= 3  # the rest: SINGULAR on a third pose or the closed form's margin
    assert set(outside[~flips].tolist()) <= {Status.SINGULAR}
    # the OK answer is pose a (the consistent one), redundancy 4.5 sigma
    ok = sh.fk(rho[flips], sigma=U, backend="c")
    assert np.allclose(np.abs(ok.redundancy), 4.5 * U, rtol=0.01)
    for sigma in U * np.array([0.8, 0.9, 1.05, 1.2, 1.4]):
        _statuses(sh, rho, sigma)


@pytest.fixture(scope="module")
def general30():
    """The general model at +-30 deg, where most exact samples take its fast pass (at +-60
    deg every sample's candidates are polished)."""
    legs = perturbed(LegModel.paper(), np.random.default_rng(7), 1e-3, 1e-3)
    return Shoulder.from_legs(legs, half_range=math.pi / 6)


@pytest.mark.parametrize("model", ["symmetric", "general", "general30"])
def test_redundancy_just_outside_the_consistency_bound(model, request):
    """Exact legs plus a leg error along the null vector of 7 sigma (factor 6): INCONSISTENT
    in both backends; 5 sigma: OK.  Kills the fast pass's and the final consistency bound
    loosened 10x."""
    sh = request.getfixturevalue(model)
    rng = np.random.default_rng(11)
    th = rng.uniform(-0.5, 0.5, (400, 3))
    null = np.array([_null(sh, t) for t in th])
    sigma = 1e-6
    for k, want in ((7.0, Status.INCONSISTENT), (5.0, Status.OK)):
        rho = sh.ik(th) + k * sigma * null
        status = _statuses(sh, rho, sigma)
        assert np.all(status == want), (k, np.bincount(status))


def test_converged_polish_leaves_no_explained_residual(symmetric):
    """Why the explained-residual bound of a polished pose is not tested at its edge: after
    a converged polish it is below 1e-12 m (here on noisy legs, sigma 10 um, at +-60 deg;
    the floor is sqrt(4 res^2 - red^2)'s rounding, ~1e-8 |r|), seven orders under
    ACCEPT_FACTOR sigma = 4e-5 m."""
    rng = np.random.default_rng(12)
    th = rng.uniform(-math.pi / 3, math.pi / 3, (2000, 3))
    rho = symmetric.ik(th) + rng.normal(0.0, 1e-5, (2000, 4))
    res = symmetric.fk(rho, errors="status", refine=True)
    fine = res.ok
    explained = np.sqrt(np.maximum(4 * res.residual[fine] ** 2 - res.redundancy[fine] ** 2, 0))
    assert fine.sum() > 1500
    assert np.max(explained) <= 1e-12


def test_certified_fast_pass_leaves_no_explained_residual(general30):
    """The general model's fast pass certifies at a Newton step |step_i| <= NEWTON_TOL =
    3e-8 rad, applied, its leg check the residual after the step to first order (the
    null vector at the pose before it): the explained residual of a certified sample is
    below 5e-11 m (20 000 poses at +-30 deg, leg noise 0, 10 and 100 um; measured
    3.2e-11 m), so a bound of ACCEPT_FACTOR sigma on it binds only for sigma below
    ~1e-11 m."""
    from shoulder_sym.kinematics import general as gk

    g = general30._general
    rng = np.random.default_rng(5)
    th = rng.uniform(-math.pi / 6, math.pi / 6, (20000, 3))
    worst, certified = 0.0, 0
    for noise in (0.0, 1e-5, 1e-4):
        rho = general30.ik(th) + rng.normal(0.0, noise, th.shape[:1] + (4,))
        p = gk.fast_pass(g._m, g.steps, rho, None)
        e = np.sqrt(np.maximum(4 * p.residual**2 - p.redundancy**2, 0.0))[p.certified]
        worst, certified = max(worst, float(e.max())), certified + int(p.certified.sum())
    assert certified > 20000
    assert worst <= 5e-11
