"""Statuses of the iterative methods (issue 11, items 10 and 11): a solver that did not reach
the pose is NOT_CONVERGED, never INCONSISTENT (which says the legs disagree: a faulty
sensor); every convergence flag is used; ``track=True`` warm-starts each sample from the
previous one.  Exact legs of the default trajectory (41 samples, 0.25 s apart)."""

from __future__ import annotations

import numpy as np
import pytest

from shoulder_sym import Shoulder, Status
from shoulder_sym.kinematics import forward
from shoulder_sym.study.trajectory import default_trajectory


@pytest.fixture(scope="module")
def s():
    return Shoulder.paper()


@pytest.fixture(scope="module")
def traj():
    return default_trajectory(period=0.25).theta  # (41, 3) rad, all three angles to +-0.45


def test_quasi_closed_from_home_stuck_is_not_converged_not_inconsistent(s, traj):
    """From home SLSQP stops at constrained local minima of eq 16 on about half of these
    exact samples: the closed form finds the pose, so the legs are consistent and the
    answer is a solver failure."""
    res = s.fk(s.ik(traj), method="quasi-closed")
    wrong = np.max(np.abs(res.raw_theta - traj), axis=-1) > 0.05
    assert 10 <= wrong.sum() <= 30  # measured 19 of 41
    assert np.all(res.status[wrong] == Status.NOT_CONVERGED)
    assert np.all(res.status[~wrong] == Status.OK)
    assert np.max(np.abs(res.theta[res.ok] - traj[res.ok])) <= 1e-9  # measured 8e-14


@pytest.mark.parametrize("method", ["quasi-closed", "least-squares"])
def test_a_faulty_leg_is_still_inconsistent_for_the_iterative_methods(s, traj, method):
    """1 mm (100 sigma) on leg 3, started at the truth: no pose explains the legs."""
    rho = s.ik(traj[::4])
    rho[:, 2] += 1e-3
    res = s.fk(rho, method=method, theta0=traj[::4])
    assert np.mean(res.status == Status.INCONSISTENT) >= 0.8  # measured 10 of 11
    assert not np.any(res.status == Status.NOT_CONVERGED)


def test_quasi_closed_track_updates_the_warm_start(s, traj):
    """Tracking from the true start solves every sample; without the update (every sample
    from traj[0], what track=True would do if it kept theta0) many fail."""
    rho = s.ik(traj)
    tracked = s.fk(rho, method="quasi-closed", theta0=traj[0], track=True)
    assert np.all(tracked.ok)
    assert np.max(np.abs(tracked.theta - traj)) <= 1e-9  # measured 2.4e-11
    fixed = s.fk(rho, method="quasi-closed", theta0=traj[0])
    assert np.sum(~fixed.ok) >= 5  # measured 19 of 41


def _never_converged(fn):
    def wrapper(*args, **kw):
        out = fn(*args, **kw)
        return out[0], np.zeros_like(out[1])
    return wrapper


@pytest.mark.parametrize("solver, kw", [
    ("quasi_closed", {"method": "quasi-closed"}),
    ("least_squares", {"method": "least-squares"}),
    ("refine", {"refine": True}),
])
def test_every_convergence_flag_is_used(s, monkeypatch, solver, kw):
    """The solvers' answers are right here; only their converged flag is forced False:
    the status must say NOT_CONVERGED (a strategy that ignored the flag reports OK)."""
    th = np.array([[0.1, -0.05, 0.2], [0.0, 0.15, -0.1]])
    rho = s.ik(th)
    assert np.all(s.fk(rho, theta0=th, **kw).ok)
    monkeypatch.setattr(forward, solver, _never_converged(getattr(forward, solver)))
    res = s.fk(rho, theta0=th, **kw)
    assert res.status.tolist() == [Status.NOT_CONVERGED] * 2
    assert np.all(np.isnan(res.theta))


def test_refine_reports_its_own_convergence(s):
    """forward.refine's flag: one Gauss-Newton step from 0.05 rad away does not converge,
    twenty do."""
    th = np.array([[0.1, -0.05, 0.2], [0.3, 0.2, -0.1]])
    rho = s.ik(th)
    _, conv1 = forward.refine(s.coefficient_tuple, rho, th + 0.05, max_iter=1)
    theta, conv = forward.refine(s.coefficient_tuple, rho, th + 0.05)
    assert not conv1.any() and conv.all()
    assert np.max(np.abs(theta - th)) <= 1e-13

