"""Argument validation of the Python API (issue 11, item 7): every bad argument is an
InputError naming it, for every batch size, method and backend; an empty batch gives empty
results; nothing is truncated or silently reinterpreted."""

from __future__ import annotations

import math

import numpy as np
import pytest

from shoulder_sym import InputError, Shoulder
from shoulder_sym.kinematics import strategies

BIG = strategies.FK_CHUNK + 5  # above the chunk size: the chunked path


@pytest.fixture(scope="module")
def s():
    return Shoulder.paper()


ALL_PATHS = [{}, {"method": "quasi-closed"}, {"method": "quasi-closed", "track": True},
             {"method": "least-squares"}, {"refine": True}, {"legs": (0, 1, 2)},
             {"backend": "c"}]


@pytest.mark.parametrize("kw", ALL_PATHS)
@pytest.mark.parametrize("shape", [(0, 4), (2, 0, 4)])
def test_empty_batch_gives_empty_results(s, kw, shape):
    res = s.fk(np.zeros(shape), **kw)
    lead = shape[:-1]
    assert res.theta.shape == lead + (3,) and res.raw_theta.shape == lead + (3,)
    assert res.status.shape == res.residual.shape == res.redundancy.shape == lead
    assert res.status.dtype == np.int64
    # theta0 is still validated for an empty batch
    with pytest.raises(InputError, match="theta0"):
        s.fk(np.zeros(shape), theta0="junk", **kw)


@pytest.mark.parametrize("kw", ALL_PATHS)
@pytest.mark.parametrize("n", [4, BIG])
@pytest.mark.parametrize("theta0, words", [
    ("junk", "theta0 must be numeric"),
    (np.zeros((5, 3)), r"theta0 must broadcast to .*\(\d+, 3\).*got shape \(5, 3\)"),
    (np.zeros(4), r"theta0 must have shape \(\.\.\., 3\)"),
    ([0.0, np.nan, 0.0], "theta0 must be finite"),
    (np.array([False, True, False]), "theta0 must be real"),
    (np.ma.masked_array(np.zeros(3), mask=[0, 1, 0]), "theta0 is a numpy masked array"),
])
def test_theta0_is_validated_for_every_size_method_and_backend(s, kw, n, theta0, words):
    if n == BIG and kw.get("method") in ("quasi-closed", "least-squares"):
        n = 6  # the iterative solvers are slow; validation happens before they run anyway
    rho = np.tile(s.ik([0.1, 0.0, 0.0]), (n, 1))
    with pytest.raises(InputError, match=words):
        s.fk(rho, theta0=theta0, **kw)


def test_theta0_broadcasts_over_the_batch(s):
    th = np.array([[0.1, 0.0, 0.0], [0.0, 0.1, 0.0]])
    rho = s.ik(th)
    one = s.fk(rho, method="least-squares", theta0=[0.05, 0.05, 0.0])
    each = s.fk(rho, method="least-squares", theta0=th + 0.01)
    assert one.ok.all() and each.ok.all()
    np.testing.assert_allclose(one.theta, th, atol=1e-12)
    np.testing.assert_allclose(each.theta, th, atol=1e-12)


@pytest.mark.parametrize("legs", [(1.9, 2, 3), "012", b"012", (True, 1, 2), (0, 1),
                                  (0, 1, 2, 3), (0, 0, 1), (1, 2, 4), 3, np.array([0.0, 1, 2]),
                                  (np.bool_(True), 2, 3)])
def test_legs_must_be_three_integers_never_truncated(s, legs):
    with pytest.raises(InputError, match="legs"):
        s.fk(s.ik([0.1, 0.0, 0.0]), legs=legs)


@pytest.mark.parametrize("legs", [(0, 1, 2), [2, 0, 1], np.array([1, 2, 3]),
                                  (np.int32(0), 2, 3)])
def test_legs_as_integers_are_accepted(s, legs):
    res = s.fk(s.ik([0.1, 0.0, 0.05]), legs=legs, theta0=[0.1, 0.0, 0.05])
    assert res.ok and np.max(np.abs(res.theta - [0.1, 0.0, 0.05])) <= 1e-12


@pytest.mark.parametrize("kw, words", [
    ({"sigma": True}, "sigma must be a positive number .*bool"),
    ({"sigma": np.bool_(True)}, "sigma must be a positive number"),
    ({"sigma": "1e-5"}, "sigma must be a positive number .*str"),
    ({"sigma": 1e-5 + 0j}, "sigma must be a positive number .*complex"),
    ({"factor": True}, "factor must be a positive number"),
    ({"factor": np.inf}, "factor must be finite"),
    ({"refine": "no"}, "refine must be True or False"),
    ({"track": 1}, "track must be True or False"),
])
def test_scalar_options_are_numbers_not_bools(s, kw, words):
    with pytest.raises(InputError, match=words):
        s.fk(s.ik([0.1, 0.0, 0.0]), **kw)


def test_numpy_scalars_are_numbers(s):
    res = s.fk(s.ik([0.1, 0.0, 0.0]), sigma=np.float32(1e-5), factor=np.int64(6),
               refine=np.bool_(True))
    assert res.ok


def test_half_range_must_be_a_number():
    for bad in (True, "0.5", math.nan, 0.0):
        with pytest.raises(InputError, match="half_range"):
            Shoulder.paper(half_range=bad)


@pytest.mark.parametrize("backend", ["numpy", "c"])
def test_masked_arrays_are_refused_by_name(s, backend):
    rho = np.ma.masked_array(np.tile(s.ik([0.1, 0.0, 0.0]), (3, 1)))
    rho[1, 2] = np.ma.masked
    with pytest.raises(InputError, match=r"rho is a numpy masked array.*filled\(np.nan\)"):
        s.fk(rho, backend=backend)
    with pytest.raises(InputError, match="theta is a numpy masked array"):
        s.ik(np.ma.masked_array(np.zeros((2, 3))), backend=backend)
    with pytest.raises(InputError, match="rho is a numpy masked array"):
        s.fk_jacobian(rho, backend=backend)
    # the documented way: masked legs come back NON_FINITE
    res = s.fk(rho.filled(np.nan), backend=backend)
    assert res.status.tolist() == [0, 1, 0]


@pytest.mark.parametrize("kw, words", [
    ({"step": 0}, "step must be finite and > 0"),
    ({"step": -0.1}, "step must be finite and > 0"),
    ({"step": math.nan}, "step must be finite and > 0"),
    ({"step": True}, "step must be a positive number"),
    ({"step": 1e-4}, r"9\.19e\+12 poses .* at most 2000000 poses"),
    ({"half_range": 0}, "half_range must be finite and > 0"),
    ({"half_range": math.inf}, "half_range must be finite and > 0"),
    ({"det_threshold": math.nan}, "det_threshold"),
])
def test_workspace_scan_arguments_and_size_bound(s, kw, words):
    with pytest.raises(InputError, match=words):
        s.workspace_scan(**kw)


def test_workspace_scan_at_the_bound_is_counted_not_allocated(s):
    from shoulder_sym.kinematics import workspace

    # 125^3 = 1.95e6 poses is allowed, 127^3 is not; the count is exact
    assert workspace.grid_size(62.0, 1.0) == 125**3 <= workspace.MAX_SCAN_POSES
    assert workspace.grid_size(63.0, 1.0) == 127**3 > workspace.MAX_SCAN_POSES
    with pytest.raises(InputError, match="2048383 poses|2.05e\\+06 poses"):
        s.workspace_scan(half_range=63.0, step=1.0)


def test_fk_jacobian_nan_rows_match_c(s):
    """Legs <= 0 (or a map undefined there) give an all-NaN row in numpy as in C (numpy
    used to return finite numbers, zeros for rho = 0)."""
    rng = np.random.default_rng(21)
    rho = s.ik(rng.uniform(-0.4, 0.4, (7, 3)))
    rho[1, 2] = 0.0
    rho[2, 0] *= -1
    rho[3] *= 3.0  # unreachable
    rho[5] = 0.0
    rho[6, 3] = -0.0
    a, c = s.fk_jacobian(rho), s.fk_jacobian(rho, backend="c")
    bad = np.array([False, True, True, True, False, True, True])
    for J in (a, c):
        assert np.array_equal(np.isnan(J).all(axis=(1, 2)), bad)
        assert np.array_equal(np.isnan(J).any(axis=(1, 2)), bad)
    assert np.max(np.abs(a[~bad] - c[~bad])) <= 1e-12 * np.max(np.abs(c[~bad]))
    for k in range(7):  # the single-sample path
        assert np.array_equal(np.isnan(s.fk_jacobian(rho[k])), np.isnan(c[k]))
