"""Three legs in C (Shoulder.fk(rho, legs=..., backend="c")): src/c/general_three.c for a
general LegModel and shoulder_fk_three_full for the eq 8 model, against the numpy route
(forward.three_legs) on seeded noisy sets: the same statuses, and every FKResult field and
branch the same (poses within 1e-10 rad; in fact the same bits: both run the same operations
in the same order)."""

import math

import numpy as np
import pytest
from shoulder_sym.generated import schema

from shoulder_sym import InputError, LegModel, Shoulder, Status
from shoulder_sym.kinematics import cbackend
from shoulder_sym.model.legmodel import perturbed

pytestmark = pytest.mark.skipif(not cbackend.available(), reason="C backend not built")

#: A built robot: LegModel.paper() with attachments and offsets off by N(0, (1 mm)^2)
#: (offsets o = (-0.18, 0.54, 1.94, -0.27) mm).
ROBOT = Shoulder(perturbed(LegModel.paper(), np.random.default_rng(3), 1e-3, 1e-3))
PAPER = Shoulder.paper()
LEG_SETS = [(1, 2, 3), (0, 2, 3), (0, 1, 3), (0, 1, 2)]


def _same(a, b, what=""):
    """Statuses identical; OK poses, raw poses and branches within 1e-10 rad with NaN in the
    same places; residual, redundancy within 1e-15 m; detectable within 1e-12 relative."""
    np.testing.assert_array_equal(a.status, b.status, err_msg=what)
    ok = a.ok
    assert np.array_equal(np.isnan(a.theta), np.isnan(b.theta)), what
    assert np.max(np.abs(a.theta[ok] - b.theta[ok]), initial=0.0) <= 1e-10, what
    for name in ("raw_theta", "branches", "residual", "redundancy", "detectable"):
        x, y = getattr(a, name), getattr(b, name)
        assert x.shape == y.shape, (what, name)
        assert np.array_equal(np.isnan(x), np.isnan(y)), (what, name)
        tol = {"residual": 1e-15, "redundancy": 1e-15}.get(name, 1e-10)
        d = np.abs(x - y)[~np.isnan(x)]
        if name == "detectable":
            d = d / np.abs(x[~np.isnan(x)])
            tol = 1e-12
        assert np.max(d, initial=0.0) <= tol, (what, name)


def _noisy(s, n, sigma, seed):
    rng = np.random.default_rng(seed)
    th = rng.uniform(-s.half_range, s.half_range, (n, 3))
    rho = s.ik(th) + rng.normal(0.0, sigma, (n, 4))
    return th, rho, th + rng.normal(0.0, 0.02, th.shape)


@pytest.mark.parametrize("sigma", [1e-5, 1e-4])
@pytest.mark.parametrize("legs", LEG_SETS)
def test_general_model_c_matches_numpy_with_theta0(legs, sigma):
    """Built robot, theta0 = truth + N(0, 0.02^2) rad, noise sigma: C == numpy (statuses,
    fields, branches), with OK, SINGULAR and WRONG_BRANCH samples among them."""
    th, rho, t0 = _noisy(ROBOT, 400, sigma, 7)
    a = ROBOT.fk(rho, legs=legs, theta0=t0, sigma=sigma)
    b = ROBOT.fk(rho, legs=legs, theta0=t0, sigma=sigma, backend="c")
    _same(a, b, f"legs {legs}, sigma {sigma}")
    assert a.ok.mean() > 0.5 and np.any(a.status == Status.SINGULAR)
    # a wrong guess: WRONG_BRANCH in both
    far = ROBOT.fk(rho[:50], legs=legs, theta0=th[:50] + 0.3, sigma=sigma, backend="c")
    _same(ROBOT.fk(rho[:50], legs=legs, theta0=th[:50] + 0.3, sigma=sigma), far)
    assert np.mean(far.status == Status.WRONG_BRANCH) > 0.8


@pytest.mark.parametrize("sigma", [1e-5, 1e-4])
@pytest.mark.parametrize("legs", LEG_SETS)
def test_general_model_c_matches_numpy_without_theta0(legs, sigma):
    """No theta0 (the workspace rule and the box-constrained Levenberg-Marquardt search):
    C == numpy, also with a theta0_tol other than the default."""
    _, rho, _ = _noisy(ROBOT, 300, sigma, 8)
    a = ROBOT.fk(rho, legs=legs, sigma=sigma, theta0_tol=0.03)
    b = ROBOT.fk(rho, legs=legs, sigma=sigma, theta0_tol=0.03, backend="c")
    _same(a, b, f"legs {legs}, sigma {sigma}")
    assert a.ok.mean() > 0.2 and np.any(a.status == Status.SINGULAR)


def test_symmetric_model_c_matches_numpy():
    """The eq 8 model through the same C core (shoulder_fk_three_full): C == numpy, and its
    statuses and poses are those of the older shoulder_fk_three_tol (cbackend.fk_three)."""
    for legs in LEG_SETS:
        excluded = ({0, 1, 2, 3} - set(legs)).pop()
        _, rho, t0 = _noisy(PAPER, 200, 1e-4, 9)
        for guess in (t0, None):
            a = PAPER.fk(rho, legs=legs, theta0=guess, sigma=1e-4)
            b = PAPER.fk(rho, legs=legs, theta0=guess, sigma=1e-4, backend="c")
            _same(a, b, f"paper, legs {legs}")
            old = cbackend.fk_three(PAPER.coefficient_tuple, rho, excluded, guess, 1e-4,
                                    schema.DEFAULT_FACTOR, PAPER.half_range)
            np.testing.assert_array_equal(old.status, b.status)
            np.testing.assert_array_equal(old.theta[b.ok], b.theta[b.ok])


def test_bad_legs_same_statuses():
    """NaN, inf, zero and negative used legs, and a leg below its sensor offset (rho_i > 0
    but rho_i - o_i <= 0: legs 2 and 3 have positive offsets): the same NON_FINITE /
    NON_POSITIVE statuses in C and numpy, every pose field and branch NaN; the dead (excluded)
    sensor's reading is not checked."""
    rng = np.random.default_rng(10)
    th = rng.uniform(-0.4, 0.4, (12, 3))
    rho = ROBOT.ik(th)
    off = ROBOT.model.offset
    rho[0, 0] = np.nan
    rho[1, 1] = np.inf
    rho[2, 2] = 0.0
    rho[3, 1] = -0.01
    rho[4, 2] = 0.5 * off[2]  # > 0, below the offset
    rho[5, 1] = off[1]  # rho - o = 0
    rho[6, 3] = np.nan  # the excluded leg below: not read
    rho[7, 0], rho[7, 2] = -1.0, np.nan  # NaN first
    t0 = th + 0.01
    for guess in (t0, None):
        a = ROBOT.fk(rho, legs=(0, 1, 2), theta0=guess)
        b = ROBOT.fk(rho, legs=(0, 1, 2), theta0=guess, backend="c")
        _same(a, b)
        expect = [Status.NON_FINITE, Status.NON_FINITE, Status.NON_POSITIVE,
                  Status.NON_POSITIVE, Status.NON_POSITIVE, Status.NON_POSITIVE]
        np.testing.assert_array_equal(b.status[:6], expect)
        assert b.status[7] == Status.NON_FINITE
        assert b.status[6] not in (Status.NON_FINITE, Status.NON_POSITIVE)
        bad = [0, 1, 2, 3, 4, 5, 7]
        for field in (b.theta, b.raw_theta, b.branches, b.residual, b.redundancy):
            assert np.all(np.isnan(field[bad]))
    clean = ROBOT.fk(ROBOT.ik(th[6]), legs=(0, 1, 2), theta0=t0[6], backend="c",
                     errors="status")
    assert clean.status == ROBOT.fk(rho[6], legs=(0, 1, 2), theta0=t0[6], backend="c",
                                    errors="status").status


def test_arguments_and_the_c_api_checks():
    """Shoulder.fk validates legs, theta0_tol and theta0 alike for both backends; the C
    function itself answers SHOULDER_INVALID_ARGUMENT (every field NaN) for a bad excluded
    leg's neighbours: theta0_tol outside (0, pi/4), sigma <= 0; and NON_FINITE for a
    non-finite theta0 (which Shoulder.fk refuses before)."""
    rho = ROBOT.ik(np.zeros((2, 3)))
    for kw in ({"theta0_tol": 0.0}, {"theta0_tol": math.pi / 4}, {"legs": (0, 1, 1)},
               {"theta0": [np.nan, 0.0, 0.0]}, {"method": "least-squares"}):
        args = {"legs": (0, 1, 2), **kw}
        with pytest.raises(InputError):
            ROBOT.fk(rho, backend="c", **args)
    lib = cbackend.library()
    g = ROBOT._general
    out = np.empty((2, cbackend.THREE_RESULT_DOUBLES))
    status = np.empty(2, dtype=np.intc)
    for model in (g._m, None):
        for tol, sigma in ((0.0, 1e-5), (math.pi / 4, 1e-5), (0.05, -1.0), (0.05, np.nan)):
            assert lib.fk_three_full(model, g._c, rho, 3, None, tol, sigma, 6.0, 0.5, out,
                                     status) == 2
            assert np.all(status == schema.INVALID_ARGUMENT) and np.all(np.isnan(out))
        t0 = np.array([[0.0, np.nan, 0.0], [0.0, 0.0, 0.0]])
        lib.fk_three_full(model, g._c, rho, 3, t0, 0.05, 1e-5, 6.0, 0.5, out, status)
        assert status[0] == Status.NON_FINITE and status[1] == Status.OK
    with pytest.raises(ValueError, match="excluded_leg"):
        lib.fk_three_full(g._m, g._c, rho, 4, None, 0.05, 1e-5, 6.0, 0.5, out, status)


def test_single_sample_and_empty_batch():
    """One (4,) sample gives the (3,) / (M, 3) fields and raises FKError like numpy under
    errors="raise"; an empty batch gives empty results."""
    th = np.array([0.1, -0.2, 0.15])
    rho = ROBOT.ik(th)
    a = ROBOT.fk(rho, legs=(0, 1, 3), theta0=th + 0.01)
    b = ROBOT.fk(rho, legs=(0, 1, 3), theta0=th + 0.01, backend="c")
    assert b.branches.shape == (9, 3) and b.theta.shape == (3,)
    np.testing.assert_allclose(b.theta, th, atol=1e-12)
    np.testing.assert_array_equal(a.branches, b.branches)
    with pytest.raises(Exception) as e_np:
        ROBOT.fk(rho, legs=(0, 1, 3), theta0=th + 0.3)
    with pytest.raises(Exception) as e_c:
        ROBOT.fk(rho, legs=(0, 1, 3), theta0=th + 0.3, backend="c")
    assert type(e_np.value) is type(e_c.value) and str(e_np.value) == str(e_c.value)
    empty = ROBOT.fk(np.empty((0, 4)), legs=(0, 1, 2), backend="c")
    assert empty.theta.shape == (0, 3) and empty.branches.shape == (0, 9, 3)


#: Samples of the built robot without theta0 at sigma = 100 um where the workspace search
#: decides (SINGULAR with it, OK without: a workspace pose explains the three legs within
#: the noise and is no branch): (excluded leg, truth (rad), legs (m)), found by comparing
#: forward.select_candidate with and without the search on default_rng(0)'s 2e4 noisy poses.
SEARCHED = [
    (0, (0.05374286184435384, 0.3308959858023265, 0.17429191531424815),
     (0.10023863421088088, 0.0764418531932334, 0.07668299696415042, 0.11129477700500401)),
    (0, (0.09633684639762174, 0.3729410521910336, 0.2010000679523649),
     (0.10218160367494843, 0.07471296249411521, 0.07730226804144574, 0.11573966754141853)),
    (1, (0.10494364392307332, -0.3689219737145657, -0.1404605172194236),
     (0.07240166206634686, 0.1031405523877148, 0.11774822603226932, 0.07592964640220377)),
    (1, (0.37680485832335553, -0.3960554928872193, -0.09957944542261615),
     (0.06961871244750407, 0.10966481628813615, 0.12490547087365227, 0.09224447305751218)),
    (2, (-0.13677594995793801, -0.3630956240692973, 0.1673261913035684),
     (0.07520125460285272, 0.11459193043027818, 0.10657036092553498, 0.07328094572046165)),
    (2, (-0.5107571749924186, -0.36378653033427333, 0.13453312003194295),
     (0.09893999342004269, 0.12533564418599322, 0.11429921143846267, 0.07327346965643629)),
    (3, (-0.4607237177082174, 0.43763025027720803, -0.2308961178719401),
     (0.1304950714001759, 0.09367663270561315, 0.07332921864683165, 0.1127986617624307)),
    (3, (-0.2932855301742269, 0.39833925935893966, -0.09861537334004156),
     (0.11855017414058497, 0.08620100851101593, 0.07277317258385299, 0.10837507393690922)),
]


@pytest.mark.parametrize("excluded, truth, rho", SEARCHED)
def test_general_model_workspace_search_decides_in_c_too(excluded, truth, rho):
    """Where the search decides, C is SINGULAR like numpy (the same fields); without the
    search's flag the sample would be OK (checked on numpy's candidates)."""
    from shoulder_sym.kinematics import forward

    legs = tuple(k for k in range(4) if k != excluded)
    r = np.array([rho])
    a = ROBOT.fk(r, legs=legs, sigma=1e-4)
    b = ROBOT.fk(r, legs=legs, sigma=1e-4, backend="c")
    _same(a, b)
    assert b.status[0] == Status.SINGULAR
    g = ROBOT._general
    nan = np.full((1, 3), np.nan)
    cand = forward.three_leg_candidates(ROBOT._c, r, excluded, nan, (g._m, g._offset),
                                        ROBOT.half_range)
    plain = forward.select_candidate(cand._replace(search=None, search_residual=None), nan,
                                     1e-4, schema.DEFAULT_FACTOR, schema.THREE_THETA0_TOL,
                                     ROBOT.half_range)
    assert plain.plausible[0] == 1 and not (plain.ambiguous | plain.incomplete)[0]



def test_twin_of_a_split_pair_is_searched():
    """A built robot (1 mm, the faults command's --seed 3) where the seed model's
    near-double pair becomes two roots of the general model 0.055-0.066 rad apart and every
    closed-form seed polishes to the one that is not the truth: without theta0 the
    workspace search from each resolved seed's twin start (2 seed - root) finds the other,
    so the sample is SINGULAR (two roots in the workspace) - before, these six came back OK
    at the wrong root, in numpy and C alike."""
    from shoulder_sym.model.legmodel import LegModel, perturbed

    model = perturbed(LegModel.paper(), np.random.default_rng(1003), 1e-3, 1e-3)
    sh = Shoulder(model, half_range=math.pi / 6)
    theta = np.random.default_rng(3).uniform(-math.pi / 6, math.pi / 6, (10000, 3))
    theta = theta[[95, 1528, 3398, 6070, 6266, 9299]]
    rho = sh.ik(theta)
    for backend in ("numpy", "c"):
        res = sh.fk(rho, legs=(0, 1, 3), sigma=1e-5, errors="status", backend=backend)
        assert np.all(res.status == Status.SINGULAR)
