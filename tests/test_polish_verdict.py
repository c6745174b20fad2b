"""The Gauss-Newton polish's verdict (converged or not) on faulty legs, where it converges
only linearly: the same in C and numpy, and unchanged by a one-ulp change of the start.

Seeded set (benchmarks/polish_agreement.py's ``faulty_legs``): poses uniform in
|theta_i| <= 0.5 rad, i.i.d. N(0, sigma^2) noise on the four legs, sigma = 1 mm, and one leg
(uniform) biased by 0.1-20 mm (uniform, either sign).  The verdict used to be "the last step
moved every angle less than REFINE_STEP_TOL = 1e-13 rad", about 1e3 times the step's
rounding floor: after REFINE_MAX_ITER linear steps the last one lands anywhere in
1e-13..1e-2 rad, and on ~1 in 4e4 samples within rounding of 1e-13, so the verdict followed
the last bit of the start (numpy's and C's atan2 differ by an ulp): the statuses differed
(NOT_CONVERGED or OK).  It is now "the last step moved every angle less than
REFINE_CONVERGED_TOL" (1e-10 rad; forward.refine, C's gauss_newton).  Old code, this file's
sets: seed 1 sample 2041 OK in numpy and NOT_CONVERGED in C, seed 2 sample 4017 and seed 4
sample 9679 the reverse; forward.refine from one ulp above the closed form flips the verdict
on 3 of the set's 39,999 finite closed-form poses.
"""

from __future__ import annotations

import numpy as np
import pytest
from polish_agreement import SIGMA, faulty_legs  # benchmarks/, the report's set

from shoulder_sym import Shoulder, Status
from shoulder_sym.kinematics import cbackend, forward

N = 40_000
#: (seed, sample) of the sets whose statuses differed between C and numpy (old rule)
DIFFERED = ((1, 2041), (2, 4017), (4, 9679))


@pytest.fixture(scope="module")
def shoulder():
    return Shoulder.paper()


@pytest.fixture(scope="module")
def legs(shoulder):
    """Seed 1's set and the samples of DIFFERED, (theta, rho)."""
    theta, rho = faulty_legs(shoulder, N, 1)
    for seed, k in DIFFERED[1:]:
        t, r = faulty_legs(shoulder, N, seed)
        theta, rho = np.concatenate([theta, t[k:k + 1]]), np.concatenate([rho, r[k:k + 1]])
    return theta, rho


def test_verdict_ignores_the_last_bit_of_the_start(shoulder, legs):
    """forward.refine from the closed form and from one ulp above and below it: the same
    converged flag on every sample (old rule: 3 of 39,999 flip one ulp up)."""
    c = shoulder.coefficient_tuple
    _, rho = legs
    raw = forward.closed(c, rho).theta
    fin = forward.rows_all(np.isfinite(raw))
    rho, raw = rho[fin], raw[fin]
    _, conv = forward.refine(c, rho, raw)
    assert 0.5 < conv.mean() < 0.95  # many linear, unconverged polishes: the test has teeth
    for direction in (np.inf, -np.inf):
        _, moved = forward.refine(c, rho, np.nextafter(raw, direction))
        assert np.array_equal(conv, moved), np.flatnonzero(conv != moved)


def test_c_and_numpy_statuses_identical(shoulder, legs):
    """Shoulder.fk, numpy and C: every status the same, every OK answer within 1e-9 rad
    (polishes stop within a step of each other; old rule: 3 statuses differ here)."""
    if not cbackend.available():
        pytest.skip("the C extension is not built")
    _, rho = legs
    a = shoulder.fk(rho, sigma=SIGMA, backend="numpy")
    b = shoulder.fk(rho, sigma=SIGMA, backend="c")
    assert np.array_equal(a.status, b.status), np.flatnonzero(a.status != b.status)
    ok = a.status == Status.OK
    assert np.max(np.abs(a.theta[ok] - b.theta[ok])) <= 1e-9
    rows = [DIFFERED[0][1], N, N + 1]  # where DIFFERED's samples are in the set
    assert np.all(a.status[rows] == Status.OK)  # the maximum-likelihood pose, see below


def _std(c: tuple, theta: np.ndarray) -> np.ndarray:
    """Cramer-Rao std (n, 3) rad of each angle at theta (n, 3), sigma SIGMA."""
    J = forward.ik_jacobian(c, theta)
    return SIGMA * np.sqrt(np.diagonal(np.linalg.inv(np.swapaxes(J, -1, -2) @ J),
                                       axis1=-2, axis2=-1))


def _minimum(c: tuple, rho: np.ndarray, start: np.ndarray) -> np.ndarray:
    """The least-squares pose of ``rho`` reached from ``start`` (n, 3): 200 Gauss-Newton
    steps, SciPy's least_squares (trust region) where those do not converge."""
    theta, conv = forward.refine(c, rho, start, max_iter=200)
    if not conv.all():
        theta[~conv] = forward.least_squares(c, rho[~conv], start[~conv])[0]
    return theta


def test_no_ok_answer_off_the_maximum_likelihood_pose(shoulder, legs):
    """Every OK answer is within 10 Cramer-Rao std, in every angle, of the least-squares
    pose of its legs in the truth's basin (max 3.4 std here); the only exceptions
    (3 of ~29,500 OK samples here, at most 0.1 %) are where that pose does not explain the
    legs (|redundancy| > 6 sigma: a 17-20 mm fault) and another pose 0.35-0.5 rad away
    does: then the answer is that pose (within 10 std of the least-squares pose reached
    from it, which explains the legs); no estimator can tell from these four legs.  Not
    against the truth itself: a fault below FKResult.detectable moves the least-squares
    pose, here by more than 10 std on 25 % of the OK samples."""
    c = shoulder.coefficient_tuple
    theta, rho = legs
    res = shoulder.fk(rho, sigma=SIGMA)
    ok = np.flatnonzero(res.status == Status.OK)
    assert ok.size > 0.7 * rho.shape[0]
    ans, r = res.theta[ok], rho[ok]
    ref = _minimum(c, r, theta[ok])
    off = np.max(np.abs(ans - ref) / _std(c, ref), axis=-1)
    far = off > 10.0
    assert far.sum() <= 1e-3 * ok.size, far.sum()
    explains = np.abs(forward.leg_check(c, r, ref).redundancy) <= 6 * SIGMA
    assert not np.any(far & explains), ok[far & explains]
    other = _minimum(c, r[far], ans[far])
    assert np.all(np.max(np.abs(ans[far] - other) / _std(c, other), axis=-1) <= 10.0)
    assert np.all(np.abs(forward.leg_check(c, r[far], other).redundancy) <= 6 * SIGMA)


#: Trust-table samples (faults.trust_table's draws: seed 1, 10^5 poses in +-60 deg, sigma
#: 100 um) of the g3a10 geometry whose C and numpy statuses differed: with the old verdict
#: (first 9), and with the new verdict but no REFINE_MAX_STEP (the rest, and 1558, 18154,
#: 56240, 63245, 64556, 70140 again).  In each an ambiguity candidate's polish (the mirror
#: or an alternative of the closed form) wanders with steps of 1-1000 rad and, depending on
#: the last bit of its start, lands on a distinct pose that explains the legs (SINGULAR) or
#: does not (OK), or the answer's own polish does (NOT_CONVERGED).
CHAOTIC = (563, 1558, 18154, 32930, 46198, 56240, 63245, 64556, 70140,
           4063, 5441, 6219, 11423, 14476, 33263, 60627, 64926, 67910, 93248, 98263)


def test_c_and_numpy_agree_where_candidate_polishes_were_chaotic():
    """The g3a10 trust samples of CHAOTIC: C and numpy statuses identical (a polish step
    above REFINE_MAX_STEP abandons the polish before the iterates go chaotic); the OK ones
    within 10 Cramer-Rao std of the truth (the trust table's test)."""
    import math

    from shoulder_sym.faults.trust import _trust_shoulder

    if not cbackend.available():
        pytest.skip("the C extension is not built")
    s = _trust_shoulder("g3a10", math.pi / 3)
    rng = np.random.default_rng(1)
    theta = rng.uniform(-math.pi / 3, math.pi / 3, (100_000, 3))
    rho = s.ik(theta) + rng.normal(0.0, 1e-4, (100_000, 4))
    rows = list(CHAOTIC)
    a = s.fk(rho[rows], sigma=1e-4, backend="numpy")
    b = s.fk(rho[rows], sigma=1e-4, backend="c")
    assert np.array_equal(a.status, b.status), np.array(rows)[a.status != b.status]
    sd = np.sqrt(np.diagonal(s.crlb(theta[rows], 1e-4), axis1=-2, axis2=-1))
    assert np.all(np.max(np.abs(a.theta[a.ok] - theta[rows][a.ok]) / sd[a.ok], axis=-1) <= 10)
