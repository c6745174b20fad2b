"""Bad input, faults and degraded mode: statuses, never a wrong pose silently."""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp
from shoulder_sym.generated import schema

from shoulder_sym import InputError, Shoulder, Status
from shoulder_sym.faults.trust import detection_curve
from shoulder_sym.study.trajectory import default_trajectory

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
    assert np.max(np.abs(res.theta[res.ok] - th[res.ok])) <= 1e-13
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


def _three_leg_set(n, sigma, seed):
    """n poses in +-30 deg, theta0 off by uniform(-0.05, 0.05) rad per angle, legs with
    N(0, sigma^2) noise (sigma = 0: exact)."""
    rng = np.random.default_rng(seed)
    th = poses(rng, n)
    t0 = th + rng.uniform(-0.05, 0.05, th.shape)
    rho = PAPER.ik(th)
    if sigma:
        rho = rho + rng.normal(0.0, sigma, rho.shape)
    return th, t0, rho


def _wrong_ok(res, th, excluded, sigma):
    """Indices of OK samples whose error exceeds 10 sqrt(CRLB_ii) of the three legs at the
    truth (exact data: 1e-9 rad)."""
    from shoulder_sym.generated import kinematics as gen

    err = np.abs(res.theta - th)
    if sigma:
        spread = getattr(gen, f"fk_three_step_{excluded}")(
            *PAPER.coefficient_tuple, *PAPER.ik(th).T, *th.T).spread
        bound = 10 * sigma * spread
    else:
        bound = np.full_like(err, 1e-9)
    return np.flatnonzero(res.ok & np.any(err > bound, axis=-1))


@pytest.mark.parametrize("sigma", [0.0, 1e-5])
def test_three_legs_ok_answers_are_right(sigma):
    """Over 2e4 poses per excluded leg, theta0 off by up to 0.05 rad, no OK
    answer is wrong (checks the ERRORS of the OK samples, not a proxy); measured: 0 of
    8e4 for both, OK share 0.83 (`python -m shoulder_sym.faults --three-legs`)."""
    th, t0, rho = _three_leg_set(20_000, sigma, seed=11)
    for excluded in range(4):
        legs = tuple(k for k in range(4) if k != excluded)
        res = PAPER.fk(rho, legs=legs, theta0=t0, sigma=sigma or 1e-5)
        assert _wrong_ok(res, th, excluded, sigma).size == 0
        assert res.ok.mean() > 0.8  # measured 0.83 (0.88 before the margin rule)
        if not sigma:
            assert np.max(np.abs(res.theta[res.ok] - th[res.ok])) <= 1e-13  # round trip


def test_three_leg_candidates_are_every_solution():
    """Structured coefficients (a real geometry): the real closed-form candidates reproduce
    the three legs to 1e-12 m, include the truth (1e-10 rad), and are every real solution
    (Newton from 400 random rotations finds no other)."""
    from shoulder_sym.generated import kinematics as gen

    from shoulder_sym import Geometry
    from shoulder_sym.kinematics import forward

    s = Shoulder(Geometry(lb=0.0713, lp=0.126, ld=0.0365, lk=0.0672,
                          alpha=math.radians(60)).coefficients())
    c = s.coefficient_tuple
    rng = np.random.default_rng(5)
    th = rng.uniform(-0.5, 0.5, (6, 3))
    rho = s.ik(th)
    starts = np.column_stack([rng.uniform(-math.pi, math.pi, 400),
                              rng.uniform(-1.5, 1.5, 400), rng.uniform(-math.pi, math.pi, 400)])
    total = 0
    for excluded in range(4):
        keep = [k for k in range(4) if k != excluded]
        args, disc = getattr(gen, f"fk_three_candidates_{excluded}")(*c, *rho.T)
        theta = np.arctan2(args[..., 0::2], args[..., 1::2])  # (6, 4, 3)
        real = np.all(disc >= 0, axis=-1)
        for k in range(len(th)):
            cands = theta[k][real[k]]
            back = s.ik(cands)[:, keep]
            assert np.max(np.abs(back - rho[k, keep])) <= 1e-12
            # unpolished seeds: rounding grows with the conditioning (measured 1.6e-12)
            assert np.min(np.max(np.abs(cands - th[k]), axis=-1)) <= 1e-10
            # brute force: polish random rotations; every root found is a candidate
            found = forward.three_leg_candidates(
                c, np.repeat(rho[k:k + 1], 400, axis=0), excluded, starts).theta[:, 4]
            ok = np.all(np.isfinite(found), axis=-1)
            roots = found[ok]
            with np.errstate(all="ignore"):
                good = np.max(np.abs(s.ik(roots)[:, keep] - rho[k, keep]), axis=-1) <= 1e-12
            S = _rotations(roots[good])
            Sc = _rotations(cands)
            dist = np.max(np.abs(S[:, None] - Sc[None]), axis=(-1, -2))
            assert np.all(np.min(dist, axis=-1) <= 1e-9)
            total += len(cands)
    assert total > 2 * 4 * len(th)  # more than two real solutions on average


def _rotations(theta):
    """S = Rz Ry Rx, (n, 3, 3)."""
    cx, cy, cz = (np.cos(theta[:, i]) for i in range(3))
    sx, sy, sz = (np.sin(theta[:, i]) for i in range(3))
    return np.stack([np.stack([cy * cz, cz * sy * sx - sz * cx, cz * sy * cx + sz * sx], -1),
                     np.stack([cy * sz, sz * sy * sx + cz * cx, sz * sy * cx - cz * sx], -1),
                     np.stack([-sy, cy * sx, cy * cx], -1)], -2)


def _synthetic(theta, spread, real=None, converged=None):
    """ThreeLegCandidates for one sample from candidate poses (m, 3) and spreads (m, 3)."""
    from shoulder_sym.kinematics import forward

    theta = np.asarray(theta, float)[None]
    m = theta.shape[1]
    real = np.ones((1, m), bool) if real is None else np.asarray(real)[None]
    conv = np.ones((1, m), bool) if converged is None else np.asarray(converged)[None]
    spread = np.broadcast_to(np.asarray(spread, float), theta.shape).copy()
    return forward.ThreeLegCandidates(theta, real, conv, real | conv, spread)


FAR = [1.0, 1.0, 1.0]


@pytest.mark.parametrize("case, flag", [
    # another candidate within theta0_tol of theta0: ambiguous
    (([[0.0, 0.0, 0.0], [0.06, 0.0, 0.0], FAR, FAR], 10.0, [0.03, 0, 0]), "ambiguous"),
    # the only plausible candidate: factor sigma spread = 6e-5 * 1000 = 0.06 > 0.05
    (([[0.0, 0.0, 0.0], FAR, FAR, FAR], [[1000.0, 10, 10], [10, 10, 10], [10, 10, 10],
                                         [10, 10, 10]], [0.0, 0.0, 0.0]), "ill_conditioned"),
    # a candidate within the two noise radii (0.04 + 0.03) of the chosen one, but further
    # than the margin THREE_MARGIN * theta0_tol + its radius from theta0 (theta0 on the
    # other side)
    (([[0.0, 0.0, 0.0], [0.06, 0.0, 0.0], FAR, FAR],
      [[4e4 / 60, 10, 10], [500.0, 10, 10], [10, 10, 10], [10, 10, 10]], [-0.09, 0, 0]),
     "merging"),
    # nothing within theta0_tol of theta0
    (([[0.0, 0.0, 0.0], FAR, FAR, FAR], 10.0, [0.2, 0.0, 0.0]), "no_candidate"),
    # an odd number of solutions: one (perhaps the truth) was missed
    (([[0.0, 0.0, 0.0], FAR, FAR], 10.0, [0.0, 0.0, 0.0]), "incomplete"),
])
def test_three_leg_rule_flags(case, flag):
    """Each branch check of the rule on synthetic candidates: it raises its flag, no other."""
    from shoulder_sym.kinematics import forward

    theta, spread, t0 = case
    sol = forward.select_candidate(_synthetic(theta, spread), np.array([t0], float), 1e-5, 6.0)
    flags = {"ambiguous", "ill_conditioned", "merging", "no_candidate", "not_converged",
             "incomplete"}
    assert getattr(sol, flag)[0]
    for other in flags - {flag}:
        assert not getattr(sol, other)[0], other
    # and the same candidates with theta0 on the first one and no neighbours are OK
    clean = forward.select_candidate(_synthetic([[0.0, 0.0, 0.0], FAR, FAR, FAR], 10.0),
                                     np.zeros((1, 3)), 1e-5, 6.0)
    assert not any(getattr(clean, f)[0] for f in flags)
    assert np.array_equal(clean.theta[0], [0.0, 0.0, 0.0])


def test_three_leg_rule_unresolved_complex_seed_near_theta0():
    """A complex closed-form seed that did not polish, within 2 THREE_THETA0_TOL of theta0,
    may hide a real pair of the true model there: incomplete (SINGULAR), even though the
    candidates found are even in number and only one is plausible."""
    from shoulder_sym.kinematics import forward

    theta = [[0.0, 0.0, 0.0], FAR, [0.09, 0.0, 0.0], FAR, FAR]
    real = [True, True, False, True, False]
    conv = [True, True, False, True, True]
    sol = forward.select_candidate(_synthetic(theta, 10.0, real, conv), np.zeros((1, 3)),
                                   1e-5, 6.0)
    assert sol.incomplete[0] and not sol.ambiguous[0]
    theta[2] = [0.2, 0.0, 0.0]  # the same seed far from theta0: no flag
    sol = forward.select_candidate(_synthetic(theta, 10.0, real, conv), np.zeros((1, 3)),
                                   1e-5, 6.0)
    assert not sol.incomplete[0]


def test_three_leg_rule_chosen_from_a_complex_seed_is_incomplete():
    """The one plausible solution was reached only from a complex seed (or theta0): the
    closed form does not resolve it and its partner may be missing: incomplete."""
    from shoulder_sym.kinematics import forward

    theta = [[0.0, 0.0, 0.0], FAR, FAR, FAR]
    for real, flagged in (([False, True, True, True], True), ([True, True, True, True], False)):
        sol = forward.select_candidate(_synthetic(theta, 10.0, real, [True] * 4),
                                       np.zeros((1, 3)), 1e-5, 6.0)
        assert sol.incomplete[0] == flagged


def test_three_leg_rule_unconverged_real_seed_counts():
    """A real closed-form seed whose polish did not converge is still a candidate (its root
    is there, unresolved): alone it gives not_converged, beside another it is ambiguous;
    a complex seed that did not converge is no candidate."""
    from shoulder_sym.kinematics import forward

    t0 = np.zeros((1, 3))
    alone = forward.select_candidate(
        _synthetic([[0.0, 0.0, 0.0], FAR], 10.0, converged=[False, True]), t0, 1e-5, 6.0)
    assert alone.not_converged[0] and not alone.ambiguous[0]
    pair = forward.select_candidate(
        _synthetic([[0.0, 0.0, 0.0], [0.01, 0.0, 0.0]], 10.0, converged=[True, False]),
        t0, 1e-5, 6.0)
    assert pair.ambiguous[0]
    cand = forward.three_leg_candidates(PAPER.coefficient_tuple, PAPER.ik(np.zeros((1, 3))), 3,
                                        np.zeros((1, 3)))
    assert np.all(cand.counted <= (cand.converged | cand.real))


def test_three_legs_find_the_other_branch_of_a_close_pair():
    """Where another exact solution lies within 0.1 rad of the truth, theta0 half-way between
    them is ambiguous: SINGULAR, never OK on either."""
    from shoulder_sym.kinematics import forward

    rng = np.random.default_rng(8)
    th = poses(rng, 20_000)
    rho = PAPER.ik(th)
    c = PAPER.coefficient_tuple
    cand = forward.three_leg_candidates(c, rho, 3, th)
    gap = np.max(np.abs(cand.theta - th[:, None]), axis=-1)
    other = cand.counted & cand.converged & (gap > 1e-6) & (gap < 0.1)
    k, j = np.nonzero(other)
    _, first = np.unique(k, return_index=True)
    k, j = k[first], j[first]
    assert k.size > 20
    mid = 0.5 * (th[k] + cand.theta[k, j])
    res = PAPER.fk(rho[k], legs=(0, 1, 2), theta0=mid)
    assert np.all(res.status == Status.SINGULAR)


def test_three_legs_theta0_far_from_every_solution_is_wrong_branch(rng):
    """theta0 further than THREE_THETA0_TOL (plus noise) from every solution: WRONG_BRANCH."""
    from shoulder_sym.kinematics import forward

    th = poses(rng, 2000) * 0.5
    rho = PAPER.ik(th)
    t0 = th + 0.2
    cand = forward.three_leg_candidates(PAPER.coefficient_tuple, rho, 3, t0)
    near = np.any(cand.counted & np.all(np.abs(cand.theta - t0[:, None]) <= 0.1, axis=-1),
                  axis=-1)
    res = PAPER.fk(rho, legs=(0, 1, 2), theta0=t0)
    assert not np.any(res.ok[~near])
    # the rest: a candidate so ill-conditioned that its noise radius reaches theta0
    assert np.mean(res.status[~near] == Status.WRONG_BRANCH) > 0.95
    assert (~near).sum() > 1000


def test_three_legs_ill_conditioned_is_singular(rng):
    """Exact data, theta0 = truth: wherever the chosen pose's noise radius factor * sigma *
    spread exceeds THREE_THETA0_TOL the sample is SINGULAR (three legs near singular)."""
    from shoulder_sym.generated import kinematics as gen

    from shoulder_sym.kinematics import forward

    th = poses(rng, 20_000)
    rho = PAPER.ik(th)
    spread = gen.fk_three_step_3(*PAPER.coefficient_tuple, *rho.T, *th.T).spread
    ill = np.any(6.0 * 1e-5 * spread > forward.THREE_THETA0_TOL, axis=-1)
    assert ill.sum() > 50
    res = PAPER.fk(rho, legs=(0, 1, 2), theta0=th)
    assert not np.any(res.ok[ill])
    # SINGULAR, or WRONG_BRANCH where the polish stalls at rounding level (the root is
    # nearly double) so no candidate is left
    assert np.mean(res.status[ill] == Status.SINGULAR) > 0.95
    assert res.ok[~ill].mean() > 0.85  # measured 0.878 (> 0.9 before the margin rule)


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
    from shoulder_sym.faults.trust import three_leg_conditioning

    cond = three_leg_conditioning(PAPER, n=20_000, seed=1)
    assert cond["max_cond_four_legs"] < 3
    assert cond["max_cond_three_legs"] > 1e4
    assert 0 < cond["share_q05"] < cond["share_q25"] < cond["share_median"] < 1


def test_three_leg_flags_map_to_their_statuses(monkeypatch):
    """Shoulder.fk(legs=...) turns each flag of forward.three_legs into its status:
    ambiguous, ill-conditioned, merging, incomplete -> SINGULAR, not_converged ->
    NOT_CONVERGED, no_candidate -> WRONG_BRANCH; none -> OK."""
    from shoulder_sym.kinematics import forward

    th = np.zeros((7, 3))
    rho = PAPER.ik(th)
    eye = np.vstack([np.eye(6, dtype=bool), np.zeros((1, 6), bool)])

    def fake(c, r, excluded, theta0, sigma, factor, *args):
        return forward.ThreeLegs(th.copy(), *eye.T, np.ones(7, int),
                                 branches=np.full((7, forward.M, 3), np.nan))

    monkeypatch.setattr(forward, "three_legs", fake)
    res = PAPER.fk(rho, legs=(0, 1, 2), theta0=th)
    assert res.status.tolist() == [Status.SINGULAR, Status.SINGULAR, Status.SINGULAR,
                                   Status.NOT_CONVERGED, Status.WRONG_BRANCH,
                                   Status.SINGULAR, Status.OK]


def test_three_leg_candidates_include_the_truth_near_theta0():
    """With the paper's (unstructured) A-G the closed-form seeds come from the nearest
    structured model and miss some near-singular solutions; the theta0 seed finds them:
    with theta0 = truth every sample whose theta0 polish converges has the truth among its
    candidates (exact legs, 2e4 poses)."""
    from shoulder_sym.kinematics import forward

    th = poses(np.random.default_rng(12), 20_000)
    rho = PAPER.ik(th)
    cand = forward.three_leg_candidates(PAPER.coefficient_tuple, rho, 3, th)
    hit = cand.counted & cand.converged & np.all(np.abs(cand.theta - th[:, None]) <= 1e-9,
                                                 axis=-1)
    assert np.all(np.any(hit, axis=-1) | ~cand.converged[:, 4])
    assert np.mean(cand.converged[:, 4]) > 0.99
    missed_by_closed_form = ~np.any(hit[:, :4], axis=-1)
    assert 0 < missed_by_closed_form.sum() < 0.03 * len(th)  # measured 1.3 %
