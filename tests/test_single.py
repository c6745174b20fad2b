"""The single-sample fast path of Shoulder.fk (shoulder_sym.kinematics.single): the same result
as the general pipeline on every status, numpy and C, the errors policy, and that it is taken.

Speed is measured in benchmarks/ (make bench), never here.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from shoulder_sym.generated import kinematics as gen
from shoulder_sym.generated import schema

from shoulder_sym import FKError, Shoulder, Status
from shoulder_sym.kinematics import cbackend, single
from tests.test_trust import AMBIGUOUS

FIELDS = ("theta", "residual", "redundancy", "status", "raw_theta", "detectable", "method")
BACKENDS = ["numpy", pytest.param("c", marks=pytest.mark.skipif(
    not cbackend.available(), reason="C backend not built"))]


def _mixed(shoulder, n, seed):
    """Seeded samples with every status the closed form gives: noisy poses a little beyond
    the workspace, some with a leg fault of 0.1 mm .. 5 cm, plus the seven known ambiguous
    samples (+-60 deg), non-finite and non-positive legs."""
    rng = np.random.default_rng(seed)
    h = shoulder.half_range
    th = rng.uniform(-1.2 * h, 1.2 * h, (n, 3))
    rho = shoulder.ik(th) + rng.normal(0.0, 1e-5, (n, 4))
    rho[np.arange(n), rng.integers(0, 4, n)] += rng.choice([0, 0, 0, 1e-4, 1e-3, 0.05], n)
    extra = [r for r, _ in AMBIGUOUS] + [
        [np.nan, 0.1, 0.1, 0.1], [0.1, np.inf, 0.1, 0.1], [0.1, 0.1, -0.1, 0.1],
        [0.1, 0.1, 0.1, 0.0], [0.1, 0.1, np.nan, -1.0]]
    return np.vstack([rho, extra])


def _general(shoulder, rho, **kw):
    """Shoulder.fk through the batch pipeline (the fast path switched off)."""
    saved = single.plain_sample
    single.plain_sample = lambda r: None
    try:
        return shoulder.fk(rho, **kw)
    finally:
        single.plain_sample = saved


def _same(a, b) -> bool:
    for f in FIELDS:
        x, y = getattr(a, f), getattr(b, f)
        if f == "method":
            if x != y:
                return False
            continue
        if type(x) is not np.ndarray or x.dtype != y.dtype or x.shape != y.shape \
                or not np.array_equal(x, y, equal_nan=True):
            return False
    return True


#: The 2 of 3e5 noisy poses in +-60 deg (sigma = 10 um, seed 1) that only the ambiguity
#: screen (alt_margin) makes SINGULAR: common branch, within the noise of the maximum-
#: likelihood pose, consistent, inside the workspace.
SCREENED = [[0.0685997441021957, 0.11246579794005784, 0.06874066341947067, 0.10946888551069248],
            [0.11231027675169826, 0.06857903911045274, 0.10986658526651354, 0.068689208282926]]


def _edge_cases(shoulder):
    """Samples that pass every check of the numpy fast path but one: SCREENED; the circle
    branch, OK (noisy poses in +-60 deg, seed 1); INCONSISTENT from a fault of 5-9 sigma
    along the null direction n, within the noise of the maximum-likelihood pose otherwise;
    a leg length negated or zero (the kernel sees only some legs' squares)."""
    rng = np.random.default_rng(1)
    th = rng.uniform(-shoulder.half_range, shoulder.half_range, (20000, 3))
    noisy = shoulder.ik(th) + rng.normal(0.0, 1e-5, (20000, 4))
    amp = rng.uniform(5e-5, 9e-5, 20000)
    fault = shoulder.ik(th) + amp[:, None] * shoulder.null_direction(th)
    signs = shoulder.ik(th[:8]) * np.repeat(np.eye(4) * -2 + 1, 2, axis=0)
    signs[4:] *= 1 - np.repeat(np.eye(4), 2, axis=0)[4:]  # zeros instead of negatives
    return {"screen": np.array(SCREENED), "circle": noisy[[58, 109, 165]],
            "inconsistent": fault[[15, 39, 101]], "sign": signs}


@pytest.mark.parametrize("backend", BACKENDS)
def test_fast_path_gives_the_general_result_on_every_status(backend):
    s = Shoulder.paper(half_range=math.pi / 3)
    edge = _edge_cases(s)
    c = s.coefficient_tuple
    with np.errstate(all="ignore"):
        out = {k: gen.fk_closed(*c, *v.T) for k, v in edge.items()}
    # each edge case is what it says (so the check it exercises cannot be dropped unseen)
    assert np.all(np.nanmin(out["screen"].alt_margin, axis=-1) < schema.ALT_SCREEN * 1e-5)
    assert np.all(_general(s, edge["screen"]).status == Status.SINGULAR)
    assert np.all(out["circle"].branch == 1) and np.all(_general(s, edge["circle"]).ok)
    expl = np.sqrt(4 * out["inconsistent"].residual ** 2 - out["inconsistent"].redundancy ** 2)
    assert np.all(expl <= schema.ACCEPT_FACTOR * 1e-5)
    assert np.all(_general(s, edge["inconsistent"]).status == Status.INCONSISTENT)
    assert np.all(_general(s, edge["sign"]).status == Status.NON_POSITIVE)
    rho = np.vstack([_mixed(s, 400, seed=121), *edge.values()])
    seen, differ = set(), []
    for i, r in enumerate(rho):
        fast = s.fk(r, errors="status", backend=backend)
        ref = _general(s, r, errors="status", backend=backend)
        seen.add(int(ref.status))
        if not _same(fast, ref):
            differ.append(i)
        if i % 3 == 0:  # the other plain inputs: a list and a tuple of floats
            assert _same(s.fk(r.tolist(), errors="status", backend=backend), ref)
            assert _same(s.fk(tuple(r.tolist()), errors="status", backend=backend), ref)
    assert not differ, f"{len(differ)} samples differ, first {differ[:5]}"
    # sigma so large that 2 factor sigma exceeds the common branch's circle_margin (1 m)
    r = s.ik([0.1, -0.2, 0.3])
    big = _general(s, r, sigma=0.1, errors="status", backend=backend)
    assert big.status == Status.SINGULAR
    assert _same(s.fk(r, sigma=0.1, errors="status", backend=backend), big)
    # NOT_CONVERGED of the closed form needs a polish that fails on consistent legs; a
    # gross fault (inconsistent legs) is INCONSISTENT since the candidates decide there
    closed_statuses = {Status.OK, Status.NON_FINITE, Status.NON_POSITIVE, Status.UNREACHABLE,
                       Status.SINGULAR, Status.INCONSISTENT, Status.OUT_OF_WORKSPACE}
    assert seen >= closed_statuses


@pytest.mark.parametrize("backend", BACKENDS)
def test_fast_path_is_taken(backend, monkeypatch):
    """Default options and a plain sample: answered by single.fk_one, never by the batch
    pipeline (strategies.run) where the sample is OK without a second pass, nor ever with
    the C backend; anything else goes through strategies.run."""
    from shoulder_sym.kinematics import strategies

    s = Shoulder.paper()
    rho = s.ik([0.1, -0.2, 0.3])
    runs = []
    real_run = strategies.run
    monkeypatch.setattr(strategies, "run", lambda *a: runs.append(1) or real_run(*a))
    before = single.calls[backend]
    for r in (rho, rho.tolist(), tuple(rho.tolist())):
        s.fk(r, backend=backend)
        s.fk(r, backend=backend, sigma=2e-5, factor=5.0, errors="status")
    assert single.calls[backend] - before == 6 and not runs
    bad = rho.copy()
    bad[1] = np.nan
    s.fk(bad, backend=backend, errors="status")
    assert len(runs) == (1 if backend == "numpy" else 0)
    # not a plain sample or not the default options: the general path
    runs.clear()
    before = single.calls[backend]
    for call in (lambda: s.fk(rho.astype(np.float32), backend=backend),
                 lambda: s.fk(np.repeat(rho, 2)[::2], backend=backend),
                 lambda: s.fk([0.1, 0.1, 0.1, 1], backend=backend, errors="status"),
                 lambda: s.fk(rho[None], backend=backend),
                 lambda: s.fk(rho, backend=backend, theta0=np.zeros(3)),
                 lambda: s.fk(rho, backend=backend, sigma=np.float64(1e-5)),
                 lambda: s.fk(np.empty((0, 4)), backend=backend)):
        call()
    assert single.calls[backend] == before and len(runs) == 7


@pytest.mark.parametrize("backend", BACKENDS)
def test_fast_path_raises_like_the_general_path(backend):
    s = Shoulder.paper()
    rho = s.ik([0.1, -0.2, 0.3])
    cases = {Status.NON_FINITE: [0.1, np.nan, 0.1, 0.1], Status.NON_POSITIVE: [0.1, 0.1, 0.0, 0.1],
             Status.INCONSISTENT: rho + [1e-3, 0, 0, 0],
             Status.OUT_OF_WORKSPACE: s.ik([0.6, 0.0, 0.0])}
    for code, r in cases.items():
        r = np.asarray(r, dtype=np.float64)
        for default in ({}, {"errors": "raise"}):
            with pytest.raises(FKError) as fast:
                s.fk(r, backend=backend, **default)
            with pytest.raises(FKError) as ref:
                _general(s, r, backend=backend, **default)
            assert str(fast.value) == str(ref.value) and "sample ()" in str(fast.value)
            assert fast.value.status == ref.value.status == code
            assert fast.value.index == ref.value.index == ()
        assert s.fk(r, backend=backend, errors="status").status == code


def test_fk_one_refuses_what_it_does_not_handle():
    s = Shoulder.paper()
    c, hr = s.coefficient_tuple, s.half_range
    rho = s.ik([0.1, -0.2, 0.3])
    assert single.fk_one(c, hr, rho, 1e-5, 6.0, None, "fortran") is None
    for r in (rho.astype(np.float32), rho[None], np.repeat(rho, 2)[::2], [0.1, 0.1, 0.1, 1],
              [0.1, 0.1, 0.1], "0123", np.ma.masked_array(rho), rho.astype(">f8")):
        assert single.plain_sample(r) is None
    for x in (1e-5, 6.0):
        assert single.plain_positive(x)
    for x in (0.0, -1.0, math.nan, math.inf, np.float64(1e-5), 1, True, "1e-5"):
        assert not single.plain_positive(x)


def test_scalar_kernel_is_the_array_kernel_bit_for_bit():
    """fk_closed_scalar (Python floats) = fk_closed (numpy) on the common branch, every
    output; common is False exactly where fk_closed takes the circle branch (none of the
    noisy poses in +-30 deg, 6.7 % in +-60 deg).  Where a temporary divides by zero (on
    some of the mixed set: faults, poses beyond the workspace) it raises and the caller
    takes the array kernel."""
    s = Shoulder.paper(half_range=math.pi / 3)
    c = s.coefficient_tuple
    rng = np.random.default_rng(122)
    sets = []
    for half, share in ((math.pi / 6, 1.0), (math.pi / 3, 0.9)):
        th = rng.uniform(-half, half, (1000, 3))
        sets.append((s.ik(th) + rng.normal(0.0, 1e-5, (1000, 4)), share))
    for rho, share in sets + [(_mixed(s, 1000, seed=123)[:-5], 0.6)]:
        with np.errstate(all="ignore"):
            ref = gen.fk_closed(*c, *rho.T)
        n_common = 0
        for i, r in enumerate(rho.tolist()):
            try:
                out = gen.fk_closed_scalar(*c, *r)
            except (ValueError, ZeroDivisionError):
                continue
            assert out[-1] == (ref.branch[i] == 0)
            if not out[-1]:
                continue
            n_common += 1
            for k, name in enumerate(gen.FkClosed._fields):
                got = np.asarray(out[k], dtype=np.float64)
                assert np.array_equal(got, getattr(ref, name)[i], equal_nan=True), (i, name)
        assert n_common >= share * len(rho)
