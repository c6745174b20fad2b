"""The ambiguity candidates' early stop (issue 12, slow samples): a candidate's polish stops
once an iterate is within NEAR_FACTOR Cramer-Rao units of an answer that is within
ACCEPT_FACTOR sigma of its maximum-likelihood pose (strategies._polish_candidates, C's
gauss_newton).  It must never change a status or an answer: here against the full polish
(NEAR_FACTOR = 0 switches the stop off in numpy), numpy and C, on seeded noisy and exact
sets up to +-60 deg and sigma 1e-4 where candidates decide thousands of statuses.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from shoulder_sym.generated import schema

from shoulder_sym import Geometry, Shoulder, Status
from shoulder_sym.kinematics import cbackend, strategies

#: (geometry (lb, lp, ld, lk m, alpha deg) or None for the paper's, half range, sigma m)
SETS = [(None, math.pi / 3, 1e-4), ((0.09, 0.07, 0.05, 0.03, 20.0), math.pi / 3, 1e-4),
        ((0.11, 0.05, 0.06, 0.02, 10.0), math.pi / 3, 1e-5),
        ((0.11, 0.05, 0.06, 0.02, 10.0), math.pi / 6, 1e-4), (None, math.pi / 6, 1e-5)]
N = 20_000


def _shoulder(geometry, half):
    if geometry is None:
        return Shoulder.paper(half_range=half)
    return Shoulder.from_geometry(Geometry(*geometry[:4], alpha=math.radians(geometry[4])),
                                  half_range=half)


def _legs(shoulder, sigma, seed):
    """Noisy legs, then the same poses' exact legs, (2 N, 4) m."""
    rng = np.random.default_rng(seed)
    h = shoulder.half_range
    th = rng.uniform(-h, h, (N, 3))
    exact = shoulder.ik(th)
    return np.concatenate([exact + rng.normal(0.0, sigma, exact.shape), exact])


@pytest.fixture
def stops(monkeypatch):
    """Counts the candidates polished and those stopped near the answer."""
    count = {"candidates": 0, "stopped": 0}
    inner = strategies._polish_candidates

    def spy(*args):
        got, stopped = inner(*args)
        count["candidates"] += stopped.size
        count["stopped"] += int(stopped.sum())
        return got, stopped

    monkeypatch.setattr(strategies, "_polish_candidates", spy)
    return count


def _fk(shoulder, rho, sigma, monkeypatch, near=None, **kw):
    if near is not None:
        monkeypatch.setattr(strategies, "NEAR_FACTOR", near)
    out = shoulder.fk(rho, sigma=sigma, **kw)
    monkeypatch.setattr(strategies, "NEAR_FACTOR", schema.NEAR_FACTOR)
    return out


@pytest.mark.parametrize("k", range(len(SETS)))
def test_the_stop_changes_no_status_and_no_answer(k, stops, monkeypatch):
    geometry, half, sigma = SETS[k]
    s = _shoulder(geometry, half)
    rho = _legs(s, sigma, seed=50 + k)
    full = _fk(s, rho, sigma, monkeypatch, near=0.0)  # every candidate polished in full
    stops["candidates"] = stops["stopped"] = 0
    got = _fk(s, rho, sigma, monkeypatch)
    assert stops["stopped"] > 0.2 * stops["candidates"] > 50  # the stop does the work
    assert np.array_equal(got.status, full.status)
    assert np.array_equal(got.theta, full.theta, equal_nan=True)  # bit for bit
    assert np.array_equal(got.residual, full.residual, equal_nan=True)
    assert np.array_equal(got.redundancy, full.redundancy, equal_nan=True)
    if cbackend.available():
        c = s.fk(rho, sigma=sigma, backend="c")
        assert np.array_equal(c.status, full.status)
        assert np.nanmax(np.abs(c.theta - full.theta)) <= 1e-12


def test_these_sets_catch_a_wrong_bound(monkeypatch):
    """A bound beyond (DISTINCT - ACCEPT) / 2 drops second solutions: on the +-60 deg sets
    statuses change (SINGULAR samples become OK), so the test above can fail."""
    changed = 0
    for k in (0, 1):
        geometry, half, sigma = SETS[k]
        s = _shoulder(geometry, half)
        rho = _legs(s, sigma, seed=50 + k)
        full = _fk(s, rho, sigma, monkeypatch, near=0.0)
        wrong = _fk(s, rho, sigma, monkeypatch, near=16.0)
        changed += int(np.sum(wrong.status != full.status))
        assert np.sum(full.status == Status.SINGULAR) > 100
    assert changed > 10


def test_near_factor_is_half_the_gap_between_accept_and_distinct():
    assert schema.NEAR_FACTOR == (schema.DISTINCT_FACTOR - schema.ACCEPT_FACTOR) / 2
    assert strategies.NEAR_FACTOR == schema.NEAR_FACTOR
