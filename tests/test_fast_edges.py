"""Edges of the fast paths (issue 12): option values at the extremes of what validation
accepts give per-sample statuses on every path (never a raw Python exception), and bad legs
at the C batch loop's block boundaries (FAST_BLOCK = 200 samples, src/c/fk_fast.c) get
the status and outputs that the same sample gets alone."""

import numpy as np
import pytest

from shoulder_sym import Shoulder
from shoulder_sym.kinematics import cbackend, strategies
from shoulder_sym.status import Status

needs_c = pytest.mark.skipif(not cbackend.available(), reason="C extension not built")


def _general_status(sh, rho, sigma, factor):
    opts = strategies.FKOptions.parse(sigma=sigma, factor=factor)
    return strategies._general(sh.coefficient_tuple, sh.half_range, rho,
                               strategies.start_poses(None, (rho.shape[0],)), opts)[3]


# sigma large enough that (MIRROR_SCREEN sigma)**2 or (AMBIGUITY_FACTOR sigma)**2 overflows
# a Python float (OverflowError from `**`, where `x * x` gives inf); factor such that the
# Cramer branch's margin test passes (2 factor sigma <= 1), so the screens are reached
@pytest.mark.parametrize("sigma, factor", [(1e160, 1e-161), (1e200, 6.0)])
def test_huge_sigma_gives_statuses_not_an_overflow(sigma, factor):
    sh = Shoulder.paper()
    rng = np.random.default_rng(1202)
    rho = sh.ik(rng.uniform(-0.4, 0.4, (5, 3)))
    got = sh.fk(rho, sigma=sigma, factor=factor)
    assert np.array_equal(got.status, _general_status(sh, rho, sigma, factor))
    one = sh.fk(rho[0].copy(), sigma=sigma, factor=factor, errors="status")
    assert int(one.status) == got.status[0]
    if cbackend.available():
        c = sh.fk(rho, sigma=sigma, factor=factor, backend="c")
        assert np.array_equal(c.status, got.status)
        assert np.array_equal(np.isnan(c.theta), np.isnan(got.theta))
        ok = got.status == Status.OK
        assert np.all(np.abs(c.theta[ok] - got.theta[ok]) <= 1e-12)  # atan2: libmvec vs numpy


BAD = (np.nan, np.inf, -0.1, 0.0, 1e300, 5e-324)


@needs_c
@pytest.mark.parametrize("n", [199, 200, 201, 401])
def test_bad_legs_at_block_boundaries_match_single_samples(n):
    """A bad leg in the first/last row of a block, or beyond the workspace there, changes
    that sample only: every sample's status and outputs equal its own single call (C) and
    the numpy batch's status."""
    sh = Shoulder.paper()
    rng = np.random.default_rng(n)
    th = rng.uniform(-0.45, 0.45, (n, 3))
    rows = sorted({0, 198, 199, 200, 201, n - 1} & set(range(n)))
    th[rows[::2]] = [0.55, -0.1, 0.2]  # out of the workspace (0.52 rad), otherwise clean
    rho = sh.ik(th) + rng.normal(0.0, 1e-6, (n, 4))
    for k, row in enumerate(rows[1::2]):
        rho[row, k % 4] = BAD[k % len(BAD)]
    c = sh.fk(rho, sigma=1e-5, backend="c")
    assert np.array_equal(c.status, sh.fk(rho, sigma=1e-5).status)
    assert {Status.OK, Status.OUT_OF_WORKSPACE} <= set(c.status.tolist())
    for i in range(n):
        one = sh.fk(rho[i].copy(), sigma=1e-5, backend="c", errors="status")
        assert int(one.status) == c.status[i], i
        for name in ("theta", "residual", "redundancy", "raw_theta", "detectable"):
            assert np.array_equal(getattr(one, name), getattr(c, name)[i], equal_nan=True), \
                (i, name)


@pytest.mark.parametrize("backend", ["numpy", "c"])
def test_single_sample_with_2_factor_sigma_above_1_is_singular_like_the_batch(backend):
    """2 factor sigma > 1: every sample is SINGULAR (the Cramer branch's margin, 1, is
    below it); the single-sample shortcut must not answer OK (sigma small, factor large,
    so that none of its other screens rejects the sample)."""
    if backend == "c" and not cbackend.available():
        pytest.skip("C extension not built")
    sh = Shoulder.paper()
    rho = sh.ik(np.random.default_rng(1203).uniform(-0.4, 0.4, (20, 3)))
    batch = sh.fk(rho, sigma=1e-6, factor=1e6, backend=backend)
    assert np.all(batch.status == Status.SINGULAR)
    for r in rho:
        one = sh.fk(r.copy(), sigma=1e-6, factor=1e6, backend=backend, errors="status")
        assert int(one.status) == Status.SINGULAR
