"""strategies.run's chunked first pass writes each chunk into arrays of the whole batch:
the result is the one-chunk result exactly, for every method, status and invalid input."""

from __future__ import annotations

import math

import numpy as np
import pytest

from shoulder_sym import Shoulder, Status
from shoulder_sym.kinematics import strategies
from tests.test_single import FIELDS, _mixed, _same


@pytest.mark.parametrize("kw", [{}, {"refine": True}, {"legs": (0, 1, 3)},
                                {"method": "least-squares"}])
def test_chunked_first_pass_is_the_one_chunk_result(kw, monkeypatch):
    s = Shoulder.paper(half_range=math.pi / 3)
    rho = _mixed(s, 300 if kw.get("method") != "least-squares" else 100, seed=131)
    rho[40:45] = rho[-5:]  # invalid rows inside the first chunk, not only at the end
    theta0 = np.random.default_rng(132).uniform(-0.1, 0.1, (len(rho), 3))
    monkeypatch.setattr(strategies, "FK_CHUNK", 10**9)
    whole = s.fk(rho, theta0=theta0, **kw)
    monkeypatch.setattr(strategies, "FK_CHUNK", 64)  # 2-5 chunks, the last one short
    chunked = s.fk(rho, theta0=theta0, **kw)
    assert _same(chunked, whole)
    assert len(set(whole.status.tolist())) >= 4
    assert np.all(whole.status[40:45] != Status.OK)
    # all rows valid: the batch keeps reading the caller's rows (no copy), same result
    good = rho[np.all(np.isfinite(rho) & (rho > 0), axis=-1)]
    monkeypatch.setattr(strategies, "FK_CHUNK", 10**9)
    whole = s.fk(good, theta0=theta0[:len(good)], **kw)
    monkeypatch.setattr(strategies, "FK_CHUNK", 64)
    assert _same(s.fk(good, theta0=theta0[:len(good)], **kw), whole)


def test_first_pass_batch_is_the_one_chunk_batch():
    """Every field of the Batch, also the leg lengths the solver saw (invalid rows -> 1.0),
    which the result does not show."""
    s = Shoulder.paper()
    rho = _mixed(s, 200, seed=133)
    rho[100:105] = rho[-5:]
    opts = strategies.FKOptions.parse()
    t0 = strategies.start_poses(None, rho.shape[:1])
    one = strategies.Batch(*strategies._chunk(s.coefficient_tuple, rho, t0, opts))
    for step in (64, 100, 205):
        got = strategies._first_pass(s.coefficient_tuple, rho, t0, opts, step)
        for name, a, b in zip(strategies.Batch._fields, got, one, strict=True):
            if a is None or b is None:
                assert a is None and b is None, name
            else:
                assert a.dtype == b.dtype and np.array_equal(a, b, equal_nan=True), name
    assert np.all(one.rho[100:105] == 1.0)
    good = rho[:100]
    got = strategies._first_pass(s.coefficient_tuple, good, t0[:100], opts, 32)
    assert got.rho is good  # no copy of valid input


def test_fields_are_compared():
    assert FIELDS == ("theta", "residual", "redundancy", "status", "raw_theta", "detectable",
                      "method")
