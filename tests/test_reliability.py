"""Bad input, faults and degraded mode (issue 7): statuses, never a wrong pose silently."""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp
from shoulder_sym.generated import schema

from shoulder_sym import InputError, Shoulder, Status
from shoulder_sym.faults import detection_curve
from shoulder_sym.trajectory import default_trajectory

from .conftest import poses

PAPER = Shoulder.paper()


def _check_contract(rho, res, sigma=1e-5, factor=6.0):
    """Either status != OK (and theta NaN) or ik(theta) reproduces rho within the noise:
    the residual is the one reported, its redundancy component within factor sigma, the
    part a pose change explains within ACCEPT_FACTOR sigma (the answer is within the noise
    of the maximum-likelihood pose), and theta inside the workspace up to the noise."""
    ok = res.status == Status.OK
    assert np.all(np.isnan(res.theta[~ok]))
    assert np.all(np.isnan(res.detectable[~ok]))
    if np.any(ok):
        back = PAPER.ik(res.theta[ok])
        r = rho[ok] - back
        rms = np.sqrt(np.mean(r**2, axis=-1))
        np.testing.assert_allclose(rms, res.residual[ok], rtol=1e-6, atol=1e-15)
        assert np.all(np.abs(res.redundancy[ok]) <= factor * sigma)
        n = _null(PAPER.jacobian(res.theta[ok]))
        along = np.sum(r * n, axis=-1)
        np.testing.assert_allclose(np.abs(along), np.abs(res.redundancy[ok]), rtol=1e-6,
                                   atol=1e-15)
        explained = np.linalg.norm(r - along[:, None] * n, axis=-1)
        assert np.all(explained <= schema.ACCEPT_FACTOR * sigma * (1 + 1e-9))
        margin = (factor + schema.ACCEPT_FACTOR) * np.sqrt(
            np.diagonal(PAPER.crlb(res.theta[ok], sigma), axis1=-2, axis2=-1))
        assert np.all(np.abs(res.theta[ok]) <= PAPER.half_range + 1e-9 + margin)


def _null(J):
    """Unit left-null vectors (n, 4) of the leg Jacobians J (n, 4, 3), by SVD (sign free)."""
    u = np.linalg.svd(J)[0]
    return u[..., :, 3]


@settings(max_examples=300, deadline=None)
@given(hnp.arrays(np.float64, hnp.array_shapes(min_dims=1, max_dims=3, max_side=5).map(
    lambda s: s[:-1] + (4,)), elements=st.one_of(
    st.floats(min_value=0.05, max_value=0.2), st.floats(allow_nan=True, allow_infinity=True))))
def test_any_input_array_gives_a_status_or_a_consistent_pose(rho):
    res = PAPER.fk(rho, errors="status")
    assert res.status.shape == rho.shape[:-1]
    _check_contract(rho.reshape(-1, 4), PAPER.fk(rho.reshape(-1, 4)))


def test_a_hundred_thousand_fuzzed_samples(rng):
    """1e5 seeded cases: valid poses, noisy, biased, NaN/inf, negative, tiny, huge, mixed."""
    n = 100_000
    th = rng.uniform(-0.7, 0.7, (n, 3))
    rho = PAPER.ik(th)
    kind = rng.integers(0, 8, n)
    rho[kind == 1] += rng.normal(0, 1e-5, ((kind == 1).sum(), 4))
    rho[kind == 2] += rng.normal(0, 1e-3, ((kind == 2).sum(), 4))
    rho[kind == 3, rng.integers(0, 4)] = np.nan
    rho[kind == 4, rng.integers(0, 4)] = -np.inf
    rho[kind == 5] *= -1
    rho[kind == 6] = rng.uniform(0, 1, ((kind == 6).sum(), 4))
    rho[kind == 7] = 10 ** rng.uniform(-300, 300, ((kind == 7).sum(), 4))
    res = PAPER.fk(rho)
    _check_contract(rho, res)
    assert np.all(res.status[kind == 3] == Status.NON_FINITE)
    assert np.all(res.status[kind == 4] == Status.NON_FINITE)
    assert np.all(res.status[kind == 5] == Status.NON_POSITIVE)
    inside = (kind == 0) & np.all(np.abs(th) <= math.pi / 6 - 1e-6, axis=-1)
    assert np.all(res.ok[inside])
    assert np.max(np.abs(res.theta[inside] - th[inside])) <= 1e-12


def test_inconsistent_tolerance_follows_sigma(rng):
    th = poses(rng, 4000)
    rho = PAPER.ik(th) + rng.normal(0, 1e-4, (4000, 4))
    assert np.mean(PAPER.fk(rho, sigma=1e-4).status == Status.INCONSISTENT) < 1e-3
    assert np.mean(PAPER.fk(rho, sigma=1e-6).status == Status.INCONSISTENT) > 0.9


def test_detection_curve_false_alarms_and_growth():
    rows = detection_curve(PAPER, [0, 10, 50], n=5000, seed=3)
    assert rows[0]["flagged"] < 1e-3  # false alarms at 6 sigma
    assert rows[0]["flagged"] < rows[1]["flagged"] < rows[2]["flagged"]


@pytest.mark.parametrize("excluded", [0, 1, 2, 3])
def test_three_legs_over_the_workspace(rng, excluded):
    legs = tuple(k for k in range(4) if k != excluded)
    th = poses(rng, 20_000)
    rho = PAPER.ik(th)
    rho[:, excluded] += 0.01  # the excluded sensor is badly wrong; it must not matter
    res = PAPER.fk(rho, legs=legs, theta0=th + rng.normal(0, 0.003, th.shape))
    assert res.ok.mean() > 0.8
    assert np.max(np.abs(res.theta[res.ok] - th[res.ok])) <= 1e-9
    # the flagged ones are the three-leg singular neighbourhood, not random failures
    assert set(np.unique(res.status[~res.ok])) <= {Status.SINGULAR, Status.WRONG_BRANCH,
                                                     Status.NOT_CONVERGED,
                                                     Status.OUT_OF_WORKSPACE}


@pytest.mark.parametrize("excluded", [0, 3])
def test_three_legs_along_a_trajectory_warm_started(excluded):
    traj = default_trajectory(period=0.01)
    rho = PAPER.ik(traj.theta)
    legs = tuple(k for k in range(4) if k != excluded)
    # theta0 = the previous sample's setpoint, as a controller in degraded mode would use:
    # a stale pose from before a singular stretch could sit on another branch.
    theta0 = np.vstack([traj.theta[:1], traj.theta[:-1]])
    res = PAPER.fk(rho, legs=legs, theta0=theta0)
    statuses = res.status
    errors = np.max(np.abs(res.theta[res.ok] - traj.theta[res.ok]), axis=-1)
    assert max(errors) <= 1e-9
    assert np.mean(np.array(statuses) == 0) > 0.5


def test_three_legs_never_ok_on_another_branch(rng):
    """Far-off initial guesses: whatever Newton reaches, an ok answer is the true pose or
    at least a pose connected to theta0 without crossing the three-leg singular surface."""
    th = poses(rng, 5000)
    t0 = th + rng.normal(0, 0.05, th.shape)
    res = PAPER.fk(PAPER.ik(th), legs=(0, 1, 2), theta0=t0)
    from shoulder_sym import forward

    ok = res.ok
    share0 = forward.three_leg_share(PAPER.coefficient_tuple, t0[ok], 3)
    share1 = forward.three_leg_share(PAPER.coefficient_tuple, res.theta[ok], 3)
    assert np.all(np.sign(share0) == np.sign(share1))
    assert np.all(np.abs(share1) >= forward.THREE_SHARE_MIN)


def test_three_legs_bad_arguments():
    with pytest.raises(InputError, match="three distinct"):
        PAPER.fk([0.1] * 4, legs=(0, 1))
    with pytest.raises(InputError, match="leave method"):
        PAPER.fk([0.1] * 4, legs=(0, 1, 2), refine=True)


@pytest.mark.parametrize("dead", [np.nan, np.inf, -1.0, 0.0])
def test_three_legs_ignore_the_dead_sensor(dead, rng):
    """A dead excluded sensor (NaN, inf, <= 0) must not block the degraded mode."""
    th = poses(rng, 200) * 0.5
    rho = PAPER.ik(th)
    rho[:, 3] = dead
    res = PAPER.fk(rho, legs=(0, 1, 2), theta0=th + 1e-3)
    assert not np.any(res.status == Status.NON_FINITE)
    assert not np.any(res.status == Status.NON_POSITIVE)
    assert res.ok.mean() > 0.7
    assert np.max(np.abs(res.theta[res.ok] - th[res.ok])) <= 1e-9
    # the four-leg solve still refuses the sample
    assert np.all(PAPER.fk(rho).status == (Status.NON_FINITE if not np.isfinite(dead)
                                           else Status.NON_POSITIVE))


def test_three_leg_conditioning_shows_why_the_fourth_leg_matters():
    from shoulder_sym.faults import three_leg_conditioning

    cond = three_leg_conditioning(PAPER, n=20_000, seed=1)
    assert cond["max_cond_four_legs"] < 3
    assert cond["max_cond_three_legs"] > 1e4
    assert 0 < cond["share_q05"] < cond["share_q25"] < cond["share_median"] < 1
