"""Three legs on every model: the branch enumeration against a multistart root search, the
margin rule, the mode without theta0, general leg models and the guess tolerance."""

import math

import numpy as np
import pytest
from shoulder_sym.generated import schema

from shoulder_sym import Geometry, InputError, LegModel, Shoulder, Status
from shoulder_sym.faults.trust import three_leg_reliability, three_leg_roots, three_leg_spread
from shoulder_sym.kinematics import forward
from shoulder_sym.model.legmodel import perturbed

PAPER = Shoulder.paper()
#: A structured geometry (C/B = E/D = G/F): the closed form is exact there.
STRUCTURED = Shoulder(Geometry(lb=0.0713, lp=0.126, ld=0.0365, lk=0.0672,
                               alpha=math.radians(60)).coefficients())
#: Poses of default_rng(0).uniform(-pi/6, pi/6, (300, 3)) whose three-leg roots the
#: enumeration of four closed-form seeds and theta0 missed (measured with
#: python -m shoulder_sym.faults --three-leg-roots before the corrected seeds and the
#: residual convergence test): (model, excluded leg, pose index).
HARD = [("paper", 0, 185), ("paper", 0, 209), ("paper", 0, 248), ("paper", 0, 249),
        ("paper", 1, 228), ("paper", 2, 132), ("structured", 0, 189),
        ("structured", 0, 248), ("structured", 2, 256)]


def _robot(seed=3, attach=1e-3, offset=1e-3):
    return Shoulder(perturbed(LegModel.paper(), np.random.default_rng(seed), attach, offset))


def _multistart_missed(s, theta, excluded, starts=300, seed=0):
    """Roots of the three legs at ``theta`` (m, 3) in the workspace that the enumeration
    does not reach (damped Newton from ``starts`` uniform starts per pose)."""
    from shoulder_sym.faults.trust import _newton_roots

    rho = s.ik(theta)
    c = s.coefficient_tuple
    g = s._general
    step = forward.symmetric_step(c, excluded) if g is None else forward.legmodel_step(
        g._m, excluded)
    cand = forward.three_leg_candidates(c, rho, excluded, theta,
                                        None if g is None else (g._m, g._offset))
    found = cand.counted & cand.converged
    rng = np.random.default_rng(seed)
    h = s.half_range
    st = rng.uniform(-h - 0.3, h + 0.3, (len(theta) * starts, 3))
    roots = _newton_roots(step, np.repeat(rho, starts, axis=0), st).reshape(-1, starts, 3)
    missed = total = 0
    for i in range(len(theta)):
        r = roots[i][np.all(np.abs(roots[i]) <= h, axis=-1)]
        f = cand.theta[i][found[i]]
        for x in r:
            total += 1
            missed += not np.any(np.max(np.abs(f - x), axis=-1) <= 1e-7)
    return missed, total


@pytest.mark.parametrize("model, excluded, index", HARD)
def test_enumeration_finds_the_roots_it_used_to_miss(model, excluded, index):
    """Each pose where the old enumeration missed a root in the workspace: the multistart
    search finds no root the enumeration misses now (before the corrected seeds / the
    residual convergence test: 1-2 missed each)."""
    s = PAPER if model == "paper" else STRUCTURED
    theta = np.random.default_rng(0).uniform(-math.pi / 6, math.pi / 6, (300, 3))[[index]]
    missed, total = _multistart_missed(s, theta, excluded)
    assert total >= 2 and missed == 0


@pytest.mark.parametrize("model, most", [("paper", 0), ("robot", 2)])
def test_enumeration_against_a_multistart_search(model, most):
    """Seeded poses, every excluded leg: the roots in the workspace the enumeration misses
    (paper's model: none; a built robot, 1 mm errors: measured 2 of 151, 8 without the
    general model's seed correction; python -m shoulder_sym.faults --three-leg-roots for
    the large count)."""
    s = PAPER if model == "paper" else _robot()
    rows = three_leg_roots(s, n=25, starts=120, seed=4)
    assert sum(r["roots"] for r in rows) > 120
    assert sum(r["missed"] for r in rows) <= most


def _synthetic(theta, spread, real=None, converged=None):
    theta = np.asarray(theta, float)[None]
    m = theta.shape[1]
    real = np.ones((1, m), bool) if real is None else np.asarray(real)[None]
    conv = np.ones((1, m), bool) if converged is None else np.asarray(converged)[None]
    spread = np.broadcast_to(np.asarray(spread, float), theta.shape).copy()
    return forward.ThreeLegCandidates(theta, real, conv, real | conv, spread)


FAR = [1.0, 1.0, 1.0]


@pytest.mark.parametrize("second, ok", [(0.07, False), (0.095, False), (0.105, True),
                                        (0.3, True)])
def test_margin_rule(second, ok):
    """theta0 on the chosen branch: OK only when every other branch is further than
    THREE_MARGIN * theta0_tol = 0.1 rad (plus noise) from theta0; the old rule (another
    branch beyond theta0_tol = 0.05 suffices) said OK for 0.07 and 0.095."""
    cand = _synthetic([[0.0, 0.0, 0.0], [second, 0.0, 0.0], FAR, FAR], 1e-3)
    sol = forward.select_candidate(cand, np.zeros((1, 3)), 1e-5, 6.0)
    assert sol.ambiguous[0] == (not ok)
    assert not (sol.merging[0] or sol.incomplete[0] or sol.no_candidate[0])
    # a caller's tolerance scales the margin
    sol = forward.select_candidate(cand, np.zeros((1, 3)), 1e-5, 6.0, theta0_tol=second)
    assert sol.ambiguous[0]


def test_margin_holds_for_guesses_within_twice_the_tolerance(rng):
    """The rule's promise: with theta0 within THREE_MARGIN * theta0_tol of the truth in
    every angle, no OK answer is a wrong branch (paper's model, exact legs, 4 x 5000
    poses, theta0 off by up to 0.099 rad, theta0_tol default 0.05)."""
    th = rng.uniform(-math.pi / 6, math.pi / 6, (5000, 3))
    t0 = th + rng.uniform(-0.099, 0.099, th.shape)
    rho = PAPER.ik(th)
    for excluded in range(4):
        res = PAPER.fk(rho, legs=tuple(k for k in range(4) if k != excluded), theta0=t0)
        assert np.max(np.abs(res.theta[res.ok] - th[res.ok]), initial=0.0) <= 1e-9
        assert res.ok.mean() > 0.05  # theta0 mostly beyond theta0_tol: WRONG_BRANCH


@pytest.mark.parametrize("model", ["paper", "robot"])
def test_gaussian_guess_no_ok_but_wrong(model):
    """theta0 ~ N(truth, 0.02 rad), sigma 100 um: no OK answer beyond 10 Cramer-Rao std of
    the three legs (seeded; python -m shoulder_sym.faults --three-legs --theta0-sigma 0.02
    for >= 1e5 per cell)."""
    s = PAPER if model == "paper" else _robot(5)
    n = 6000 if model == "paper" else 2500
    rows = three_leg_reliability(s, n, sigma=1e-4, seed=7, theta0_sigma=0.02)
    assert sum(r["ok_but_wrong"] for r in rows) == 0
    assert min(r["ok"] for r in rows) > 0.5


def test_without_theta0_ok_where_one_branch_is_in_the_workspace(rng):
    """No theta0: OK exactly where one solution lies in the workspace (those answers are the
    truth), SINGULAR where several do, never WRONG_BRANCH; legs 1-3 about half OK."""
    th = rng.uniform(-math.pi / 6, math.pi / 6, (4000, 3))
    rho = PAPER.ik(th)
    res = PAPER.fk(rho, legs=(0, 1, 2))
    assert not np.any(res.status == Status.WRONG_BRANCH)
    assert np.max(np.abs(res.theta[res.ok] - th[res.ok])) <= 1e-9
    assert 0.3 < res.ok.mean() < 0.8
    inside = np.all(np.abs(res.branches) <= PAPER.half_range + 1e-9, axis=-1)
    assert np.all(inside[res.ok].sum(axis=-1) == 1)
    several = inside.sum(axis=-1) >= 2
    assert np.all(res.status[several] == Status.SINGULAR)


def test_without_theta0_rule_flags():
    """Synthetic candidates, no guess (theta0 NaN): one in the workspace OK, two SINGULAR,
    none OUT_OF_WORKSPACE, no candidate at all UNREACHABLE."""
    nan = np.full((1, 3), np.nan)
    one = forward.select_candidate(_synthetic([[0.1, 0, 0], FAR], 1.0), nan, 1e-5, 6.0)
    assert one.plausible[0] == 1 and not one.ambiguous[0] and not one.outside[0]
    assert np.array_equal(one.theta[0], [0.1, 0, 0])
    two = forward.select_candidate(_synthetic([[0.1, 0, 0], [-0.2, 0, 0]], 1.0), nan, 1e-5,
                                   6.0)
    assert two.ambiguous[0]
    none = forward.select_candidate(_synthetic([FAR, [2.0, 0, 0]], 1.0), nan, 1e-5, 6.0)
    assert none.outside[0] and not none.unreachable[0] and not none.no_candidate[0]
    empty = forward.select_candidate(_synthetic([FAR, FAR], 1.0, [False] * 2, [False] * 2),
                                     nan, 1e-5, 6.0)
    assert empty.unreachable[0] and not empty.outside[0]


#: The samples that were OK but 0.7-0.8 rad wrong without theta0 at sigma = 100 um before the
#: workspace search: (excluded leg, index, truth (rad), legs with N(0, 1e-4^2) noise (m)) of
#: python -m shoulder_sym.faults --three-legs --no-theta0 --sigmas 1e-4 -n 100000
#: --backend c (seed 0).  The truth lies in the workspace near its boundary with a second
#: solution just outside; the noise made the pair complex, so the one real branch in the
#: workspace was the far one.
HIDDEN = [
    (0, 45497, (-0.49860647510823103, 0.2299444371232202, -0.47303551002441396),
     (0.13242400019754452, 0.09053304661739925, 0.07497545483322877, 0.09733671228429976)),
    (0, 91788, (-0.46607388203808453, 0.21233395654940546, -0.5219918539699752),
     (0.13173058188922934, 0.08750540343241073, 0.0757160864015475, 0.09417518512347897)),
    (1, 37588, (-0.4715284740139681, -0.22308907195675792, 0.5140896215661862),
     (0.08797797154294625, 0.13225248784951743, 0.09512184759853014, 0.0751033230227836)),
]


@pytest.mark.parametrize("excluded, index, truth, rho", HIDDEN)
def test_without_theta0_a_pair_made_complex_by_the_noise_is_singular(excluded, index, truth,
                                                                      rho):
    """Each former OK-but-wrong sample is SINGULAR now, in numpy and C: the workspace search
    from the complex seeds finds a workspace pose within factor * sigma of the three legs
    that is no candidate (the truth's neighbourhood); the one real branch in the workspace
    is the far, wrong one.  Without the search (or with the old complex-seed rule) these
    were OK."""
    from shoulder_sym.kinematics import cbackend

    legs = tuple(k for k in range(4) if k != excluded)
    rho = np.array([rho])
    res = PAPER.fk(rho, legs=legs, sigma=1e-4)
    assert res.status[0] == Status.SINGULAR
    out = cbackend.fk_three(PAPER.coefficient_tuple, rho, excluded, None, 1e-4,
                            schema.DEFAULT_FACTOR, PAPER.half_range)
    assert out.status[0] == Status.SINGULAR
    c = PAPER.coefficient_tuple
    cand = forward.three_leg_candidates(c, rho, excluded, np.full((1, 3), np.nan), None,
                                        PAPER.half_range)
    inside = cand.counted[0] & np.all(np.abs(cand.theta[0]) <= PAPER.half_range, axis=-1)
    assert inside.sum() == 1  # the far branch alone: OK under the plain workspace rule
    far = cand.theta[0][inside][0]
    assert np.max(np.abs(far - truth)) > 0.5
    hit = cand.search_residual[0] <= schema.DEFAULT_FACTOR * 1e-4
    assert hit.any()
    # the hidden pose is the truth's pair, near the truth, not the far branch
    near = cand.search[0][hit]
    assert np.min(np.max(np.abs(near - truth), axis=-1)) < 0.06


def test_workspace_search_finds_roots_and_stays_in_the_box(rng):
    """The search from a start near an exact root converges onto a root (|r| <= 1e-14 m),
    that one where the three legs are well conditioned (1e-10 rad), and never leaves the box
    |theta_i| <= bound, also from starts far outside."""
    c = PAPER.coefficient_tuple
    th = rng.uniform(-0.4, 0.4, (500, 3))
    rho = PAPER.ik(th)
    fn = forward.symmetric_residual(c, 3)
    x, r = forward.workspace_search(fn, rho, th + rng.uniform(-0.01, 0.01, th.shape), 0.5)
    assert np.max(r) <= 1e-14
    good = np.max(three_leg_spread(PAPER, th, 3), axis=-1) < 100.0
    assert good.mean() > 0.5 and np.max(np.abs(x - th)[good]) <= 1e-10
    x, r = forward.workspace_search(fn, rho, rng.uniform(-3, 3, th.shape), 0.5)
    assert np.all(np.abs(x) <= 0.5) and np.all(np.isfinite(r))


def test_branches_in_the_result(rng):
    """legs= mode: FKResult.branches holds every distinct solution, nearest theta0 first
    (the chosen one where OK, the truth among them); None in four-leg mode."""
    th = rng.uniform(-0.5, 0.5, (300, 3))
    rho = PAPER.ik(th)
    res = PAPER.fk(rho, legs=(0, 1, 3), theta0=th)
    assert res.branches.shape == (300, forward.M, 3)
    np.testing.assert_array_equal(res.branches[res.ok, 0], res.theta[res.ok])
    gap = np.max(np.abs(res.branches - th[:, None]), axis=-1)
    assert np.all(np.nanmin(gap, axis=-1) <= 1e-9)
    sing = res.status == Status.SINGULAR
    assert sing.any() and np.all(np.sum(np.isfinite(res.branches[sing, :, 0]), axis=-1) >= 1)
    assert PAPER.fk(rho).branches is None
    one = PAPER.fk(rho[0], legs=(0, 1, 3), theta0=th[0], errors="status")
    assert one.branches.shape == (forward.M, 3)


@pytest.mark.parametrize("bad", [0.0, -0.01, np.nan, np.inf, True, "0.05", math.pi / 4])
def test_theta0_tol_is_validated(bad):
    with pytest.raises(InputError, match="theta0_tol"):
        PAPER.fk(PAPER.ik(np.zeros(3)), legs=(0, 1, 2), theta0_tol=bad)


def test_theta0_tol_needs_legs():
    with pytest.raises(InputError, match="theta0_tol.*legs"):
        PAPER.fk(PAPER.ik(np.zeros(3)), theta0_tol=0.05)


def test_general_model_three_legs(rng):
    """A built robot (1 mm): the seed model's branches polished on its own legs reproduce
    its three legs, the OK answers are the truth to 1e-12 rad on exact legs, and within
    10 Cramer-Rao std (its own Jacobian) at sigma 10 um; a wrong theta0 is WRONG_BRANCH."""
    s = _robot(11)
    th = rng.uniform(-math.pi / 6, math.pi / 6, (3000, 3))
    rho = s.ik(th)
    t0 = th + rng.uniform(-0.03, 0.03, th.shape)
    for excluded in (0, 3):
        legs = tuple(k for k in range(4) if k != excluded)
        res = s.fk(rho, legs=legs, theta0=t0)
        assert res.ok.mean() > 0.7  # measured 0.78 (the paper's model: 0.80)
        assert np.max(np.abs(res.theta[res.ok] - th[res.ok])) <= 1e-12
        assert np.all(res.residual[res.ok] <= 1e-14)
        noisy = rho + rng.normal(0.0, 1e-5, rho.shape)
        res = s.fk(noisy, legs=legs, theta0=t0, sigma=1e-5)
        z = np.abs(res.theta - th) / (1e-5 * three_leg_spread(s, th, excluded))
        assert np.all(z[res.ok] <= 10) and res.ok.mean() > 0.7
    far = s.fk(rho[:200], legs=(0, 1, 2), theta0=th[:200] + 0.3)
    assert not np.any(far.ok)
    assert np.mean(far.status == Status.WRONG_BRANCH) > 0.9
    # the dead sensor's reading does not matter; the others' offsets are checked
    dead = rho[:50].copy()
    dead[:, 3] = np.nan
    assert np.array_equal(s.fk(dead, legs=(0, 1, 2), theta0=t0[:50]).status,
                          s.fk(rho[:50], legs=(0, 1, 2), theta0=t0[:50]).status)


def test_residual_convergence_resolves_ill_conditioned_roots():
    """An exact root where the three legs are nearly singular (spread ~ 6e3 rad/m): Newton's
    step stalls at ~2e-13 rad, above THREE_STEP_TOL, while the residual is at rounding; the
    polish converges on the residual test (structured geometry, legs 1, 2, 4)."""
    theta = np.random.default_rng(0).uniform(-math.pi / 6, math.pi / 6, (300, 3))[[256]]
    cand = forward.three_leg_candidates(STRUCTURED.coefficient_tuple, STRUCTURED.ik(theta), 2,
                                        theta)
    assert np.all(cand.converged[0, :4])  # before: seeds 0, 1 not converged (stall)
    assert np.max(cand.spread[0, :4]) > 5e3
    assert schema.THREE_RESIDUAL_TOL == forward.THREE_RESIDUAL_TOL


def test_three_leg_table_command_line(capsys):
    """python -m shoulder_sym.faults --three-legs --no-theta0 --sigmas ... --backend c runs
    (the three-leg options were once added after the first parse, which rejected them)."""
    from shoulder_sym.faults import trust

    assert trust.main(["--three-legs", "--no-theta0", "--sigmas", "1e-4", "-n", "40",
                       "--backend", "c"]) == 0
    out = capsys.readouterr().out
    assert "no theta0" in out and "| paper | 123 | 0.0001 |" in out
