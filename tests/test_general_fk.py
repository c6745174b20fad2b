"""General-model FK (kinematics/general.py, src/c/general_fk.c) on simulated built robots:
exactness, trust at +-30 and +-60 deg, numpy vs C, and that the candidate stage and the
workspace margin matter (switched off, the wrong answers come back)."""

import math

import numpy as np
import pytest

from shoulder_sym import Shoulder, Status
from shoulder_sym.kinematics import cbackend, general
from shoulder_sym.model.legmodel import LegModel, perturbed

H30, H60 = math.pi / 6, math.pi / 3


def robot(attach, seed=7):
    """LegModel.paper() + N(0, attach^2) attachments, N(0, 1 mm^2) offsets (seeded)."""
    return perturbed(LegModel.paper(), np.random.default_rng(seed), attach, 1e-3)


def poses(n, half, seed=1):
    return np.random.default_rng(seed).uniform(-half, half, (n, 3))


def backends():
    return ["numpy", "c"] if cbackend.available() else ["numpy"]


@pytest.mark.parametrize("attach, k", [(1e-4, 1), (1e-3, 2), (3e-3, 3)])
def test_steps_chosen_when_built(attach, k):
    """The smallest k that leaves at most EXTEND_SHARE of seeded exact poses at +-30 deg
    uncertified (k - 1 leaves more)."""
    sh = Shoulder.from_legs(robot(attach))
    assert sh.steps == k
    assert general.choose_steps(sh.kernels.args, H30) == k
    rho = sh.ik(general._poses(H30, general.BUILD_POSES, 0))

    def share(steps):
        p = general.fast_pass(sh.kernels.args, steps, rho)
        return np.mean(~p.certified[p.cramer])

    assert share(k) <= general.EXTEND_SHARE < share(k - 1)


@pytest.mark.parametrize("half", [H30, H60])
def test_exact_legs_ok_within_1e12(half):
    sh = Shoulder.from_legs(robot(1e-3), half_range=half)
    th = poses(3000 if half == H30 else 1500, half)
    for be in backends():
        res = sh.fk(sh.ik(th), backend=be)
        assert np.max(np.abs(res.theta[res.ok] - th[res.ok])) <= 1e-12
        # a sample that is not OK is SINGULAR (a second pose within the noise), never a
        # solver miss reported as a sensor fault or unreachable legs
        assert set(np.unique(res.status)) <= {Status.OK, Status.SINGULAR}
        assert res.ok.mean() >= (1.0 if half == H30 else 0.99)


def _wrong(sh, th, res, sigma):
    sd = np.sqrt(np.diagonal(sh.crlb(th, sigma), axis1=-2, axis2=-1))
    return int(np.sum(res.ok & (np.max(np.abs(res.theta - th) / sd, axis=-1) > 10)))


@pytest.mark.parametrize("attach", [1e-3, 3e-3])
def test_noisy_trust_and_backends_agree(attach):
    """sigma 100 um: 0 OK-but-wrong at +-30 and +-60 deg, numpy and C statuses identical,
    0 in-range poses withheld as OUT_OF_WORKSPACE at +-30 deg."""
    for half, n in ((H30, 3000), (H60, 800)):
        sh = Shoulder.from_legs(robot(attach), half_range=half)
        th = poses(n, half, seed=2)
        rho = sh.ik(th) + np.random.default_rng(3).normal(0, 1e-4, (n, 4))
        out = {be: sh.fk(rho, sigma=1e-4, backend=be) for be in backends()}
        for res in out.values():
            assert _wrong(sh, th, res, 1e-4) == 0
            if half == H30:
                assert res.ok.mean() >= 0.995
                assert not np.any(res.status == Status.OUT_OF_WORKSPACE)
        if "c" in out:
            assert np.array_equal(out["numpy"].status, out["c"].status)
            both = out["numpy"].ok
            assert np.max(np.abs(out["numpy"].theta[both] - out["c"].theta[both])) <= 1e-10


def test_workspace_margin_keeps_boundary_poses():
    """Poses on the boundary with 100 um noise: never OUT_OF_WORKSPACE (the noise margin);
    the plain bound would withhold about half of them."""
    sh = Shoulder.from_legs(robot(1e-3))
    rng = np.random.default_rng(4)
    th = poses(1000, H30, seed=5)
    th[:, 0] = np.where(rng.random(1000) < 0.5, -H30, H30)
    rho = sh.ik(th) + rng.normal(0, 1e-4, (1000, 4))
    for be in backends():
        res = sh.fk(rho, sigma=1e-4, backend=be)
        assert not np.any(res.status == Status.OUT_OF_WORKSPACE)
        assert np.mean(np.abs(res.raw_theta[:, 0]) > H30) > 0.3


def test_candidate_stage_is_what_keeps_wrong_answers_out(monkeypatch):
    """3 mm robot, +-60 deg, exact legs: with the grid of starts the candidate stage finds
    every pose; without it (monkeypatched away) some samples come back OK but wrong or as
    INCONSISTENT / UNREACHABLE although their legs are exact."""
    sh = Shoulder.from_legs(robot(3e-3), half_range=H60)
    th = poses(20000, H60)[[1224, 7577, 10580, 9, 2895, 5376, 125, 1682]]
    rho = sh.ik(th)
    res = sh.fk(rho)
    assert set(np.unique(res.status)) <= {Status.OK, Status.SINGULAR}
    assert np.max(np.abs(res.theta[res.ok] - th[res.ok])) <= 1e-12
    monkeypatch.setattr(general, "grid_starts", lambda half: np.zeros((0, 3)))
    bad = sh.fk(rho)
    wrong = bad.ok & (np.max(np.abs(bad.theta - th), axis=-1) > 1e-6)
    assert wrong.any() or np.isin(bad.status, (Status.INCONSISTENT, Status.UNREACHABLE,
                                               Status.NOT_CONVERGED)).any()


def test_theta0_and_single_sample_paths():
    sh = Shoulder.from_legs(robot(1e-3))
    th = poses(50, H30, seed=6)
    rho = sh.ik(th)
    for be in backends():
        res = sh.fk(rho, theta0=th + 0.02, backend=be)
        assert res.ok.all() and np.max(np.abs(res.theta - th)) <= 1e-12
    batch = sh.fk(rho)
    for i in range(5):
        one = sh.fk(rho[i])
        assert one.status == batch.status[i]
        assert np.array_equal(one.theta, batch.theta[i])
        assert one.residual == batch.residual[i] and one.redundancy == batch.redundancy[i]


def test_second_minimum_within_the_noise_is_not_the_answer():
    """Exact legs at +-60 deg where Gauss-Newton ends in a second minimum 0.02 rad from the
    truth, within the noise of it (Cramer-Rao distance < DISTINCT_FACTOR) but fitting the
    legs worse (residual ~1e-6 m): the candidate that fits better is the answer (found in
    the 1e5-pose trust cells; before this rule these six came back OK 0.012-0.020 rad off).
    One of them (11560 of the 1 mm robot) is SINGULAR where the fast pass does not
    certify: the current solver then ends at the truth, and the two minima are 6.04
    Cramer-Rao units apart measured there (just over DISTINCT_FACTOR = 6): two distinct
    poses within the noise, never an OK answer at the wrong one."""
    cases = ((1e-3, [9047, 11560, 84591]), (3e-3, [21893, 59050, 61361]))
    for attach, idx in cases:
        sh = Shoulder.from_legs(robot(attach), half_range=H60)
        th = poses(100_000, H60, seed=8)[idx]
        for be in backends():
            res = sh.fk(sh.ik(th), backend=be, errors="status")
            assert set(np.unique(res.status)) <= {Status.OK, Status.SINGULAR}
            assert res.ok.sum() >= len(idx) - 1
            assert np.max(np.abs(res.theta[res.ok] - th[res.ok])) <= 1e-12
            assert np.max(np.abs(res.raw_theta - th)) <= 1e-12


def _full_rules(monkeypatch):
    """general.py with the extension and the screen switched off: every sample the pass does
    not answer takes the full rules (_resolve) - the reference for both stages."""
    def no_extend(params, rho, p, rotation, code, *args):
        code[code == general.EXTEND] = general.RESOLVE

    def no_screen(params, c, rho, p, code, *args):
        code[code == general.SCREEN] = general.RESOLVE

    monkeypatch.setattr(general, "extend", no_extend)
    monkeypatch.setattr(general, "screen", no_screen)


def _count_resolved(monkeypatch):
    seen = []
    full = general._resolve

    def counting(params, c, rho, *args):
        seen.append(rho.shape[0])
        return full(params, c, rho, *args)

    monkeypatch.setattr(general, "_resolve", counting)
    return seen


@pytest.mark.parametrize("sigma", [1e-4, 3e-3])
def test_extension_and_screen_agree_with_the_full_rules(sigma, monkeypatch):
    """The extension (more steps where the pass did not certify) and the screen (only the
    screened candidates polished) give the statuses of the full rules on every sample, the
    same poses within 1e-10 rad, in numpy and C, and leave the full rules almost nothing.
    sigma 100 um: most samples need more steps and many fire a screen (all harmless);
    sigma 3 mm: the loose acceptance makes some screened candidates second accepted poses,
    which the screen must hand to the full rules (some are then SINGULAR)."""
    sh = Shoulder.from_legs(robot(1e-3))
    th = poses(2000, H30, seed=11)
    rho = sh.ik(th)
    if sigma < 1e-3:
        rho = rho + np.random.default_rng(12).normal(0, sigma, rho.shape)
    seen = _count_resolved(monkeypatch)
    out = {be: sh.fk(rho, sigma=sigma, backend=be) for be in backends()}
    assert sum(seen) <= (0.01 if sigma < 1e-3 else 0.05) * len(th)  # numpy's share
    monkeypatch.undo()
    _full_rules(monkeypatch)
    ref = sh.fk(rho, sigma=sigma)
    if sigma > 1e-3:
        assert np.sum(ref.status == Status.SINGULAR) >= 3  # the screen has work to hand on
    for res in out.values():
        assert np.array_equal(res.status, ref.status)
        assert np.max(np.abs(res.theta[ref.ok] - ref.theta[ref.ok])) <= 1e-10


def test_extension_takes_the_steps_a_larger_k_would():
    """A sample the pass leaves uncertified (100 um noise: Gauss-Newton's linear rate) ends
    where one more Newton check from the pass's applied rotation ends (the same kernels),
    bit for bit in numpy; the extension certifies almost all of them."""
    from shoulder_sym.generated import kinematics as gen

    sh = Shoulder.from_legs(robot(1e-3))
    e = sh._general
    rho = sh.ik(poses(3000, H30, seed=13)) + np.random.default_rng(14).normal(0, 1e-4,
                                                                                (3000, 4))
    S = np.empty((3000, 9))
    p = general.fast_pass(e._m, e.steps, rho, None, S)
    off = np.asarray(e._m[24:])
    code = general.classify(p, rho, off, 1e-4, 5.0, H30, e.model_error)
    ext = np.flatnonzero(code == general.EXTEND)
    assert ext.size > 300
    applied = S[ext].copy()
    general.extend(e._m, rho, p, S, code, off, 1e-4, 5.0, H30, e.model_error, True)
    assert np.all(code[ext] != general.EXTEND) and np.mean(code[ext] == general.RESOLVE) < 0.01
    chk = gen.general_fk_newton(*general.constants(e._m)[3],
                                *np.ascontiguousarray(rho[ext].T), *applied.T)
    one = general.newton_certified(chk.step, chk.minors)  # after exactly one more
    assert one.sum() > 0.9 * ext.size
    assert np.array_equal(p.theta[ext[one]], np.arctan2(chk.atan2_y, chk.atan2_x)[one])
    assert np.array_equal(p.residual[ext[one]], chk.residual[one])


def test_single_sample_fast_paths_on_a_general_model():
    """One plain sample takes single.general_one (C: one call on the prepared model; numpy:
    the scalar kernels) and gets the batch answer bit for bit."""
    from shoulder_sym.kinematics import single

    sh = Shoulder.from_legs(robot(1e-3))
    th = poses(40, H30, seed=15)
    rho = sh.ik(th) + np.random.default_rng(16).normal(0, 1e-5, (40, 4))
    for be in backends():
        batch = sh.fk(rho, backend=be)
        before = single.calls[f"general_{be}"]
        for i in range(40):
            one = sh.fk(rho[i], backend=be, errors="status")
            assert one.status == batch.status[i]
            assert np.array_equal(one.theta, batch.theta[i], equal_nan=True)
            assert one.residual == batch.residual[i]
            assert np.array_equal(one.detectable, batch.detectable[i], equal_nan=True)
        assert single.calls[f"general_{be}"] - before >= 30


def test_single_sample_bad_legs_and_prepared_model():
    """Bad legs through the single-sample paths: FKError by default, the batch status with
    errors="status"; the C binding refuses anything but the bytes of general_prepare."""
    from shoulder_sym.errors import FKError

    sh = Shoulder.from_legs(robot(1e-3))
    good = sh.ik(np.zeros(3))
    for bad, st in ((np.array([np.nan, *good[1:]]), Status.NON_FINITE),
                    (np.array([*good[:3], -1.0]), Status.NON_POSITIVE),
                    (good + np.array([0.0, 0.0, 0.0, 5e-3]), Status.INCONSISTENT)):
        for be in backends():
            with pytest.raises(FKError):
                sh.fk(bad, backend=be)
            one = sh.fk(bad, backend=be, errors="status")
            assert one.status == st and np.isnan(one.theta).all()
            assert one.status == sh.fk(bad[None], backend=be).status[0]
    if cbackend.available():
        lib = cbackend.library()
        with pytest.raises(TypeError, match="general_prepare"):
            lib.general_fk1_into(b"not a model", good, 1e-5, 5.0, H30, np.empty(12))
        with pytest.raises(TypeError, match="general_prepare"):
            lib.general_fk(sh._general._m, good[None], None, 1e-5, 5.0, H30, np.empty((1, 12)),
                           np.empty(1, dtype=np.intc))


@pytest.mark.skipif(not cbackend.available(), reason="C backend not built")
def test_c_general_fk_runs_on_a_small_thread_stack():
    """The C general FK keeps one 27 KB block on the stack (its lanes on the heap): it runs
    in a thread with a 64 KiB stack, as the symmetric path does (two 69 KB blocks on the
    stack crashed it below 192 KiB).  In a subprocess: a crash must not take pytest down."""
    import subprocess
    import sys
    import textwrap

    code = textwrap.dedent("""
        import threading, numpy as np
        from shoulder_sym import Shoulder
        from shoulder_sym.model.legmodel import LegModel, perturbed
        sh = Shoulder.from_legs(perturbed(LegModel.paper(), np.random.default_rng(7), 1e-3,
                                          1e-3))
        rho = sh.ik(np.random.default_rng(0).uniform(-0.5, 0.5, (500, 3)))
        rho = rho + np.random.default_rng(1).normal(0, 1e-4, rho.shape)
        ref = sh.fk(rho, sigma=1e-4, backend="c")
        out = {}
        threading.stack_size(64 * 1024)
        t = threading.Thread(target=lambda: out.update(r=sh.fk(rho, sigma=1e-4, backend="c")))
        t.start(); t.join()
        assert np.array_equal(out["r"].theta, ref.theta, equal_nan=True)
        assert np.array_equal(out["r"].status, ref.status)
        print("ok")
    """)
    run = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         timeout=120)
    assert run.returncode == 0 and run.stdout.strip() == "ok", run.stderr[-2000:]


def _cayley(w):
    """R(w) of derivation/general_fk.py (v = w / 2), an independent numpy form."""
    v = np.asarray(w, dtype=float) / 2
    V = np.array([[0, -v[2], v[1]], [v[2], 0, -v[0]], [-v[1], v[0], 0]])
    return np.eye(3) + 2 * (V + V @ V) / (1 + v @ v)


def _cost(model, rho, S, w):
    """|rho - o - |S R(w) p_i - a_i||^2 / 2, from the model's points (an oracle)."""
    R = S @ _cayley(w)
    legs = np.linalg.norm(model.platform @ R.T - model.base, axis=-1)
    return 0.5 * np.sum((rho - model.offset - legs) ** 2)


def test_newton_check_is_newtons_step_on_the_leg_cost():
    """The check kernel's step is the Newton step of |r|^2 / 2 in body rates: against a
    central-difference gradient and Hessian of the cost from the model's points (h = 1e-4
    rad, relative error ~1e-8), at poses 2e-3 rad off the truth with 1 mm of leg noise
    (where Newton and Gauss-Newton differ by ~1e-2 of the step); its minors are H's
    leading principal minors."""
    from shoulder_sym.generated import kinematics as gen

    sh = Shoulder.from_legs(robot(1e-3))
    model, e = sh.model, sh._general
    rng = np.random.default_rng(21)
    th = poses(20, H30, seed=22)
    rho = sh.ik(th) + rng.normal(0, 1e-3, (20, 4))
    kn = general.constants(e._m)[3]
    h = 1e-4
    eye = np.eye(3)
    worst = gap = 0.0
    for t, r in zip(th + rng.normal(0, 2e-3, th.shape), rho, strict=True):
        S = np.stack(gen.general_fk_rotation(*t)).reshape(3, 3)
        chk = gen.general_fk_newton_scalar(*kn, *r, *S.ravel())
        def f(w, r=r, S=S):
            return _cost(model, r, S, w)

        g = np.array([(f(h * d) - f(-h * d)) / (2 * h) for d in eye])
        H = np.array([[(f(h * (a + b)) - f(h * (a - b)) - f(h * (b - a)) + f(-h * (a + b)))
                       / (4 * h * h) for b in eye] for a in eye])
        w = -np.linalg.solve(H, g)
        worst = max(worst, np.max(np.abs(np.array(chk[0]) - w)) / np.max(np.abs(w)))
        minors = (H[0, 0], np.linalg.det(H[:2, :2]), np.linalg.det(H))
        np.testing.assert_allclose(chk[7], minors, rtol=1e-5)
        gn = np.linalg.solve(sum(np.outer(j, j) for j in _fd_jac(model, S, h)),
                             _fd_jac(model, S, h).T @ (r - model.offset - _legs(model, S)))
        gap = max(gap, np.max(np.abs(gn - w)) / np.max(np.abs(w)))
    assert worst <= 1e-5
    assert gap > 1e-3  # the test tells Newton from Gauss-Newton here


def _legs(model, S):
    return np.linalg.norm(model.platform @ S.T - model.base, axis=-1)


def _fd_jac(model, S, h):
    """d legs / dw (4, 3) by central differences."""
    return np.stack([(_legs(model, S @ _cayley(h * d)) - _legs(model, S @ _cayley(-h * d)))
                     / (2 * h) for d in np.eye(3)], axis=-1)


@pytest.mark.parametrize("noise", [0.0, 1e-4, 1e-3])
def test_certified_answers_converged_quadratically(noise):
    """A certified fast-pass answer is the minimum to ~1e-14 rad also on noisy legs (where
    Gauss-Newton's rate is linear: 2.5e-3 at 100 um): one more Newton step from its
    applied rotation is below 1e-13 rad."""
    from shoulder_sym.generated import kinematics as gen

    sh = Shoulder.from_legs(robot(1e-3))
    e = sh._general
    rho = sh.ik(poses(4000, H30, seed=23)) + np.random.default_rng(24).normal(0, noise,
                                                                                (4000, 4))
    S = np.empty((4000, 9))
    p = general.fast_pass(e._m, e.steps, rho, None, S)
    assert p.certified.mean() > 0.1
    chk = gen.general_fk_newton(*general.constants(e._m)[3],
                                *np.ascontiguousarray(rho[p.certified].T), *S[p.certified].T)
    assert np.max(np.abs(chk.step)) <= 1e-13


def test_newton_certification_needs_a_minimum():
    """The Newton check certifies only where the Newton matrix is positive definite (a
    minimum, not a saddle that Newton's step also leads to): every leading minor > 0."""
    step = np.zeros((4, 3))
    minors = np.array([[1.0, 1.0, 1.0], [-1.0, 1.0, 1.0], [1.0, -1.0, 1.0], [1.0, 1.0, 0.0]])
    assert general.newton_certified(step, minors).tolist() == [True, False, False, False]
    step[0, 2] = 2 * general.NEWTON_TOL
    assert not general.newton_certified(step, minors)[0]


def test_newton_check_does_not_certify_a_saddle_started_at():
    """Exact legs at +-60 deg on a 1 mm robot where the leg cost has a saddle 0.02 rad from
    the truth whose residual is all redundancy (3.5e-5 m, within factor * sigma at
    sigma = 10 um): started there (theta0), Gauss-Newton and Newton both stay (zero
    gradient); the answer must still be the truth, in numpy and C.  Three rules stand
    between: the Newton matrix's minors, the full rules' own certification and the
    second-minimum-within-the-noise rule (the saddle is 2.9e-5 m of legs from the truth,
    not distinct at 10 um); dropping the minors from C's classify_pass or from
    newton_certified_at alone does not make this fail (measured)."""
    from shoulder_sym.generated import kinematics as gen

    sh = Shoulder.from_legs(robot(1e-3, seed=1), half_range=H60)
    truth = np.array([-0.12073089090739686, -0.08661499387747174, 1.0317795616849132])
    r = sh.ik(truth)
    kn = general.constants(sh._general._m)[3]
    S = np.stack(gen.general_fk_rotation(-0.11051068296194438, -0.10398992742792341,
                                         1.030039430553269))
    for _ in range(20):  # Newton to the saddle (Newton converges to any stationary point)
        chk = gen.general_fk_newton_scalar(*kn, *r, *S)
        S = chk[-9:]
    chk = gen.general_fk_newton_scalar(*kn, *r, *S)
    saddle = np.arctan2(chk[1], chk[2])
    assert max(abs(v) for v in chk[0]) <= 1e-13 and min(chk[7]) < 0  # stationary, not a min
    assert abs(chk[4]) <= 5.0 * 1e-5 and np.max(np.abs(saddle - truth)) > 0.01
    for be in backends():
        res = sh.fk(r[None], theta0=saddle[None], sigma=1e-5, backend=be)
        assert res.status[0] == Status.OK and np.max(np.abs(res.theta[0] - truth)) <= 1e-12, be


def test_screened_candidates_come_back_to_the_answer():
    """The near rule does its work: on the 1 mm robot at +-30 deg with 10 um of leg noise,
    most screened candidates are within GENERAL_NEAR_TOL of the answer's applied rotation
    after the GENERAL_SCREEN_STEPS plain steps (returned: 98.6 % in
    benchmarks/general_screen.py; > 90 % of 3000 poses here), and every returned one,
    polished in full, converges to the answer (within GENERAL_SAME_TOL).  (Comparing the
    candidate's start instead of its rotation after the plain steps returns almost none.)"""
    from shoulder_sym.generated import schema

    sigma = 1e-5
    sh = Shoulder.from_legs(robot(1e-3))
    e = sh._general
    rho = sh.ik(poses(3000, H30, seed=31)) + np.random.default_rng(32).normal(0, sigma,
                                                                                (3000, 4))
    off = np.asarray(e._m[24:])
    S = np.empty((3000, 9))
    p = general.fast_pass(e._m, e.steps, rho, None, S)
    code = general.classify(p, rho, off, sigma, 5.0, H30, e.model_error)
    general.extend(e._m, rho, p, S, code, off, sigma, 5.0, H30, e.model_error, True)
    idx = np.flatnonzero(code == general.SCREEN)
    rows, starts = [], []
    for sel, start in general._alternative_starts(
            e._c, p.q_corrected[idx],
            p.alt_margin[idx].T < schema.ALT_SCREEN * sigma + e.model_error):
        rows.append(idx[sel])
        starts.append(start)
    sel = idx[p.mirror_bound[idx] < (schema.MIRROR_SCREEN * sigma + e.model_error) ** 2]
    rows.append(sel)
    starts.append(p.theta[sel] * np.array([-1.0, -1.0, 1.0]))
    at, start = np.concatenate(rows), np.concatenate(starts)
    assert at.size > 100
    fast = general.polish(e._m, rho[at], start, general.SCREEN_STEPS, S[at])
    assert fast.returned.mean() > 0.9
    assert not (fast.returned & fast.converged).any()
    full = general.polish(e._m, rho[at], start, general.SCREEN_STEPS)
    back = fast.returned
    assert full.converged[back].all()
    assert np.max(np.abs(full.theta[back] - p.theta[at[back]])) <= general.SAME_TOL


def test_unconverged_competitor_is_not_harmless_at_3mm():
    """+-30 deg, 1 mm robot (seed 1), sigma 3 mm: the Newton extension certifies a local
    minimum 0.38 rad (10.6 Cramer-Rao std) from the truth (leg cost 1.057e-4 m^2), a screen
    fires, and every screened candidate's Gauss-Newton polish fails to certify (rate ~0.65
    a step near the truth), so the sample is answered OK; the truth's own minimum fits
    better (1.022e-4 m^2, |n . r| = 1.0e-2 <= factor sigma, found by Newton or SciPy from the
    truth): SINGULAR (or that pose) is due.  Before the Newton check (c5e45a4) this sample
    was NOT_CONVERGED.  The polish now finishes a candidate with Newton checks once its
    Gauss-Newton step is within GENERAL_NEWTON_NEAR: the competitor certifies and the sample
    is no longer OK at the wrong minimum (found by the adversarial review; this test failed
    on the Gauss-Newton-only polish)."""
    sh = Shoulder.from_legs(robot(1e-3, seed=1))
    truth = np.array([0.4634075965329444, 0.17596756279626835, 0.3892798120111606])
    rho = np.array([0.0973983401183374, 0.08037728299770605, 0.08105352294971388,
                    0.12335862029688015])
    sd = np.sqrt(np.diag(sh.crlb(truth, 3e-3)))
    for be in backends():
        res = sh.fk(rho[None], sigma=3e-3, backend=be)
        assert not (res.ok[0] and np.max(np.abs(res.theta[0] - truth) / sd) > 10), be


def test_two_accepted_poses_are_singular_not_unreachable():
    """+-60 deg, 0.1 mm robot (seed 2), sigma 3 mm, at the workspace's edge: the closed
    form has no seed, and the current solver from home (Gauss-Newton at a rate near 1
    there) converged in numpy but not in C (3e-6 rad apart after its 30 steps).  The grid's
    candidates find two accepted poses (|n . r| 4.8 and 8.4 mm, within the ambiguity
    limit): SINGULAR in both backends.  Before, C's unconverged answer made it UNREACHABLE
    ("no rotation has these lengths") while numpy said SINGULAR (found by the adversarial
    review; this test failed on the C backend)."""
    sh = Shoulder.from_legs(robot(1e-4, seed=2), half_range=H60)
    rho = np.array([0.1589728040141461, 0.11579111351734155, 0.15475590873084352,
                    0.12725394723574202])
    for be in backends():
        assert sh.fk(rho[None], sigma=3e-3, backend=be).status[0] == Status.SINGULAR, be
