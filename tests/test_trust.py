"""status == OK is never wrong (issue 11): the acceptance test, ambiguity, the workspace edge,
per-sample detectability and ill-conditioned models, on seeded noise over the whole
declared workspace, numpy and C.

"Wrong" = some |theta_hat_i - theta_i| > 10 sqrt(CRLB_ii) at the true pose.  The 10^6
sample figures of the README come from ``python -m shoulder_sym.faults --trust``; these
tests run the same check on smaller seeded sets.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from shoulder_sym.generated import schema

from shoulder_sym import (
    Coefficients,
    Geometry,
    GeometryError,
    InputError,
    Shoulder,
    Status,
)
from shoulder_sym.kinematics import cbackend, forward

SIGMA = 1e-5


def _noisy(shoulder, n, seed, half=None):
    rng = np.random.default_rng(seed)
    h = shoulder.half_range if half is None else half
    th = rng.uniform(-h, h, (n, 3))
    return th, shoulder.ik(th) + rng.normal(0.0, SIGMA, (n, 4))


def _z(shoulder, theta_hat, theta):
    """max_i |theta_hat_i - theta_i| / sqrt(CRLB_ii) at the true pose."""
    sd = np.sqrt(np.diagonal(shoulder.crlb(theta, SIGMA), axis1=-2, axis2=-1))
    return np.max(np.abs(theta_hat - theta) / sd, axis=-1)


@pytest.mark.parametrize("half", [math.pi / 6, math.pi / 3])
@pytest.mark.parametrize("kw", [{}, {"refine": True}, {"backend": "c"}])
def test_no_ok_answer_is_wrong(half, kw):
    s = Shoulder.paper(half_range=half)
    th, rho = _noisy(s, 40_000, seed=11)
    res = s.fk(rho, sigma=SIGMA, **kw)
    ok = res.ok
    assert ok.mean() > (0.9999 if half < 1 else 0.99)
    z = _z(s, res.theta[ok], th[ok])
    assert np.max(z) <= 10, f"{np.sum(z > 10)} OK answers are wrong"
    # the closed form alone (the old acceptance) is wrong on this set at +-60 deg
    if half > 1 and not kw:
        z_raw = _z(s, res.raw_theta, th)
        assert np.sum(z_raw > 10) > 1000


def test_closed_form_is_polished_only_where_it_is_not_within_the_noise():
    s = Shoulder.paper()
    th, rho = _noisy(s, 20_000, seed=12)
    res = s.fk(rho)
    polished = np.any(res.theta != res.raw_theta, axis=-1)
    assert 0.005 < polished.mean() < 0.05  # measured 2.4 % at +-30 deg
    ml = s.fk(rho, refine=True)
    # polished samples are the maximum-likelihood pose
    assert np.max(np.abs(res.theta[polished] - ml.theta[polished])) <= 1e-12
    # on exact data nothing is polished and the closed form is exact
    exact = s.fk(s.ik(th))
    assert np.array_equal(exact.theta, exact.raw_theta)
    assert np.max(np.abs(exact.theta - th)) <= 1e-13


def test_the_issue_example_is_no_longer_ok_and_wrong():
    s = Shoulder.paper(half_range=math.pi / 3)
    rho = [0.15159635567968813, 0.12425508449512095, 0.15209738679399634, 0.12385197220306383]
    truth = np.array([-0.85266, -0.89023, -0.58841])
    res = s.fk(rho, errors="status")
    assert res.status == Status.OK
    assert np.max(np.abs(res.theta - truth)) < 1e-3  # polished to the truth (5-digit truth)
    assert np.max(np.abs(res.raw_theta - truth)) > 0.1  # the closed form alone was wrong


def test_redundancy_residual_is_n0_sigma2():
    """At the accepted answer the redundancy residual n . (rho - ik(theta)) is N(0, sigma^2)
    under i.i.d. leg noise: std / sigma within 2 % on 4e4 seeded samples, mean ~ 0."""
    s = Shoulder.paper()
    _, rho = _noisy(s, 40_000, seed=13)
    red = s.fk(rho).redundancy
    assert abs(np.std(red) / SIGMA - 1) < 0.02
    assert abs(np.mean(red)) < 4 * SIGMA / math.sqrt(red.size)


def test_false_alarms_at_the_default_factor():
    """+-30 deg, sigma = 10 um: no good sample flagged in 1e5 (documented <= 1e-6/sample)."""
    s = Shoulder.paper()
    _, rho = _noisy(s, 100_000, seed=14)
    assert np.all(s.fk(rho).ok)


def test_ambiguous_poses_are_singular_never_ok():
    """Two poses 1.7 rad apart that both fit the legs: SINGULAR on both."""
    s = Shoulder.paper(half_range=math.pi / 3)
    th, rho = _noisy(s, 100_000, seed=1)
    res = s.fk(rho)
    amb = res.status == Status.SINGULAR
    assert amb.sum() > 50
    # the second candidate: polishing the other alternatives finds a distinct pose that
    # explains the legs as well, on the flagged samples
    found = 0
    c = s.coefficient_tuple
    idx = np.flatnonzero(amb)[:40]
    with np.errstate(invalid="ignore"):  # a row that misses the circle: NaN alternative
        alts = forward.gen.fk_alternatives(*c, *rho[idx].T)
    for j, i in enumerate(idx):
        fits = []
        for start in (res.raw_theta[i], alts[j, 0], alts[j, 1]):
            if not np.all(np.isfinite(start)):
                continue
            t, conv = forward.refine(c, rho[i:i + 1], start[None])
            r = rho[i] - s.ik(t[0])
            if conv[0] and np.linalg.norm(r) <= 6 * SIGMA:
                fits.append(t[0])
        if len(fits) >= 2 and max(np.max(np.abs(a - fits[0])) for a in fits) > 1e-3:
            found += 1
    assert found >= 30


# (rho, true theta): the 7 samples of 10^6 seeded noisy poses in +-60 deg (seed 1,
# sigma = 10 um) where the closed form, polished, gives an OK answer far from the truth
# unless the ambiguity check runs (found by `python -m shoulder_sym.faults --trust`).
AMBIGUOUS = [
    ([0.11196234245117034, 0.06982342543015878, 0.11206865175117899, 0.06981084972006991],
     [0.07226890293551214, 0.11597930353796682, -1.0164224321555553]),
    ([0.11225858666778177, 0.06903108373031232, 0.11076680701873713, 0.06911646364651175],
     [-0.05271484448591668, -0.06607627937249261, -1.0179986191042194]),
    ([0.15640900567139857, 0.13404184849148293, 0.1611637388237589, 0.13084452844205424],
     [-1.0290046116280704, -0.9764479692629513, -0.3882409327564884]),
    ([0.13594814170535977, 0.14891149236742068, 0.12586400208296888, 0.16515365724273776],
     [-0.9575716994261061, 1.0357549262493604, 0.2981358183183471]),
    ([0.11156259815557479, 0.06891038900301125, 0.11135316799778582, 0.06893651141648813],
     [-0.03792877289862706, -0.058839808543926786, -1.0199089343894838]),
    ([0.10736166640831991, 0.15953811160637932, 0.11882389469281218, 0.1219734783670455],
     [0.32335977244168124, -0.9840111679988814, 0.7034025005932278]),
    ([0.12569458248888324, 0.14541277361216134, 0.12023109486895099, 0.15614887577556952],
     [-0.7888077978164679, 0.94092137921273, 0.5242219894667]),
]


@pytest.mark.parametrize("backend", ["numpy", "c"])
def test_ambiguity_check_catches_the_known_ambiguous_samples(backend, monkeypatch):
    from shoulder_sym.kinematics import strategies

    s = Shoulder.paper(half_range=math.pi / 3)
    rho = np.array([r for r, _ in AMBIGUOUS])
    th = np.array([t for _, t in AMBIGUOUS])
    res = s.fk(rho, backend=backend)
    assert np.all(res.status == Status.SINGULAR)
    if backend == "numpy":  # without the check these come back OK and wrong
        monkeypatch.setattr(strategies, "_ambiguous",
                            lambda c, b, opts, **kw: (np.zeros(len(b.status), dtype=bool),) * 3)
        res = s.fk(rho)
        assert np.sum(res.ok & (_z(s, res.theta, th) > 10)) >= 6


def test_workspace_edge_noise_never_takes_a_pose_out_of_service():
    s = Shoulder.paper()
    rng = np.random.default_rng(15)
    n = 20_000
    th = rng.uniform(-s.half_range, s.half_range, (n, 3))
    th[:, 0] = np.sign(th[:, 0]) * s.half_range  # on the boundary
    rho = s.ik(th) + rng.normal(0, SIGMA, (n, 4))
    assert not np.any(s.fk(rho).status == Status.OUT_OF_WORKSPACE)
    assert not np.any(s.fk(rho, backend="c").status == Status.OUT_OF_WORKSPACE)
    beyond = th.copy()
    beyond[:, 0] = np.sign(th[:, 0]) * (s.half_range + 0.01)  # 10 mrad out: ~100 sigma
    rho = s.ik(beyond) + rng.normal(0, SIGMA, (n, 4))
    assert np.all(s.fk(rho).status == Status.OUT_OF_WORKSPACE)
    assert np.all(s.fk(rho, backend="c").status == Status.OUT_OF_WORKSPACE)


def test_detectable_is_the_bias_the_redundancy_test_sees():
    """To first order in the bias: a bias of 0.9 detectable_k on leg k passes, 1.1 x is
    INCONSISTENT (exact data, samples whose detectable is below 30 sigma, where the pose
    the bias moves to keeps n_k within a few %)."""
    s = Shoulder.paper()
    rng = np.random.default_rng(16)
    th = rng.uniform(-0.45, 0.45, (4000, 3))  # a bias moves the pose: keep it inside
    rho = s.ik(th)
    res = s.fk(rho)
    det = res.detectable
    assert det.shape == (4000, 4) and np.all(np.isfinite(det))
    np.testing.assert_allclose(s.fk(rho, backend="c").detectable, det, rtol=1e-12)
    n = _null(s.jacobian(th))
    np.testing.assert_allclose(det, schema.DEFAULT_FACTOR * SIGMA / np.abs(n), rtol=1e-9)
    leg = rng.integers(0, 4, 4000)
    rows = np.arange(4000)
    small = det[rows, leg] < 30 * SIGMA
    assert small.sum() > 1000
    sign = rng.choice([-1, 1], 4000)
    for scale, want in ((0.9, Status.OK), (1.1, Status.INCONSISTENT)):
        biased = rho.copy()
        biased[rows, leg] += scale * det[rows, leg] * sign
        assert np.all(s.fk(biased).status[small] == want)
    assert np.all(np.isnan(s.fk(np.full((3, 4), np.nan)).detectable))


def _null(J):
    """Unit left-null vectors (n, 4) of J (n, 4, 3), by SVD (sign free)."""
    return np.linalg.svd(J)[0][..., :, 3]


def test_biased_leg_unflagged_samples_are_below_detectable():
    """A bias on leg k goes unflagged only while |bias| is below detectable_k (to first
    order, up to the noise's own redundancy): the OK samples say how large an unseen fault
    can be. Biases 5-40 sigma on one leg; samples whose detectable is below 30 sigma."""
    s = Shoulder.paper()
    rng = np.random.default_rng(17)
    n = 20_000
    th = rng.uniform(-0.45, 0.45, (n, 3))  # a bias moves the pose: keep it inside
    noise = rng.normal(0, SIGMA, (n, 4))
    leg = rng.integers(0, 4, n)
    bias = rng.uniform(5, 40, n) * SIGMA * rng.choice([-1, 1], n)
    rho = s.ik(th) + noise
    rho[np.arange(n), leg] += bias
    res = s.fk(rho)
    ok = res.ok & (res.detectable[np.arange(n), leg] < 30 * SIGMA)
    assert 0.02 < ok.mean() < 0.5
    n_noise = np.abs(s.fk(s.ik(th) + noise).redundancy)
    bound = res.detectable[ok, leg[ok]] * (1 + n_noise[ok] / (6 * SIGMA))
    assert np.all(np.abs(bias[ok]) <= 1.05 * bound)
    # the flagged ones are flagged for the fault, nothing else
    assert set(np.unique(res.status[~res.ok]).tolist()) <= {Status.INCONSISTENT}


@pytest.mark.parametrize("kw", [
    {"B": 1e300}, {"C": 1e300}, {"F": 0.05}, {"G": 0.05},
])
def test_coefficients_beyond_any_geometry_are_rejected(kw):
    base = Coefficients.paper().as_tuple()
    values = dict(zip("ABCDEFG", base, strict=True)) | kw
    with pytest.raises(GeometryError, match="exceeds A"):
        Coefficients(**values)


def test_coefficients_the_float64_legs_cannot_resolve_are_rejected():
    base = dict(zip("ABCDEFG", Coefficients.paper().as_tuple(), strict=True))
    with pytest.raises(GeometryError, match="resolve the pose"):
        Coefficients(**(base | {"A": 1e300}))
    Coefficients(**(base | {"A": 1.0}))  # resolution 4.8e-14 rad: fine


def test_ill_conditioned_models_are_rejected_with_the_measure():
    with pytest.raises(GeometryError, match="resolve the pose"):
        Coefficients(A=0.0268, B=1e-300, C=1e-300, D=0.0026, E=0.0048, F=0.0092, G=0.0169)
    with pytest.raises(GeometryError, match="resolve the pose"):
        Shoulder.from_geometry(Geometry(lb=0.09, lp=0.07, ld=0.05, lk=0.03, alpha=1e-12))
    # resolvable coefficients whose legs still cannot tell poses apart: the conditioning
    flat = Coefficients(A=0.0268, B=1e-7, C=1e-7, D=0.0026, E=0.0048, F=0.0092, G=0.0169)
    with pytest.raises(GeometryError, match="condition number"):
        Shoulder(flat)
    with pytest.raises(GeometryError, match="condition number"):
        Shoulder.from_geometry(Geometry(lb=0.09, lp=0.07, ld=0.05, lk=0.03, alpha=1e-4))
    assert Shoulder.paper().condition < 3
    with pytest.raises(InputError, match="half_range"):
        Shoulder.paper(half_range=1.2)


def test_c_full_struct_matches_numpy():
    s = Shoulder.paper(half_range=math.pi / 3)
    th, rho = _noisy(s, 5000, seed=18)
    ref = s.fk(rho)
    out = cbackend.fk(s.coefficient_tuple, rho, SIGMA, schema.DEFAULT_FACTOR, s.half_range)
    assert np.array_equal(out.status, ref.status)
    np.testing.assert_array_equal(np.isnan(out.detectable), np.isnan(ref.detectable))
    assert np.max(np.abs(out.theta[ref.ok] - ref.theta[ref.ok])) <= 1e-12


@pytest.mark.skipif(not cbackend.available(), reason="C extension not built")
def test_trust_table_counts_and_c_numpy_status_agreement():
    """The command behind the README's Failure modes figures (faults.trust_table) on a small
    seeded set: every path and range, 0 OK-but-wrong, and the C row counts the samples whose
    status is not numpy's: 0 on the paper's A-G (as the README's 10^5 runs)."""
    from shoulder_sym.faults.trust import trust_table

    rows = trust_table(n=4000, n_slow=10, sigma=1e-4, seed=7)
    assert {(r["half_range_deg"], r["path"]) for r in rows} >= {
        (30, "closed"), (60, "closed"), (30, "closed, backend='c'"), (60, "closed, backend='c'")}
    assert all(r["ok_but_wrong"] == 0 for r in rows)
    c_rows = [r for r in rows if r["path"] == "closed, backend='c'"]
    assert [r["status_vs_numpy"] for r in c_rows] == [0, 0]
    assert any(r["not_ok"] > 0 for r in rows if r["half_range_deg"] == 60)  # not trivial


@pytest.mark.skipif(not cbackend.available(), reason="C extension not built")
def test_trust_table_sees_a_c_status_that_is_not_numpys(monkeypatch):
    """status_vs_numpy counts real differences: one C status changed per call -> 1."""
    import dataclasses

    from shoulder_sym.faults.trust import trust_table

    fk = Shoulder.fk

    def one_off(self, rho, *args, backend="numpy", **kw):
        res = fk(self, rho, *args, backend=backend, **kw)
        if backend != "c":
            return res
        status = res.status.copy()
        status[3] = Status.SINGULAR if status[3] == Status.OK else Status.OK
        return dataclasses.replace(res, status=status)

    monkeypatch.setattr(Shoulder, "fk", one_off)
    rows = trust_table(n=500, n_slow=2, sigma=1e-5, seed=3)
    assert [r["status_vs_numpy"] for r in rows if "status_vs_numpy" in r] == [1, 1]
