"""The simulation study (paper section 5): metrics, the study pipeline, the figures.

Tolerances: the metrics are checked exactly on dyadic values (exact in binary floating
point); the closed-form row's Max PE <= 1e-12 rad on noise-free legs (machine precision);
Gauss-Newton and least-squares rows <= 1e-10 rad. Studies use an 11-sample trajectory.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from shoulder_sym import InputError, Shoulder, Status
from shoulder_sym.study import experiment as study
from shoulder_sym.study.trajectory import DEFAULT_KNOTS

FAST = ["closed", "closed+refine", "least-squares"]


@pytest.fixture(scope="module")
def small():
    """Every method on the via trajectory sampled every 1 s (11 samples), short sweep."""
    return study.run_study(period=1.0, sweep_sigmas=(1e-6, 1e-4), sweep_slow_samples=3)


def test_metrics_hand_checked():
    desired = np.array([[1.0, 0.0, -2.0], [1.0, 0.0, -2.0], [1.0, 0.0, -2.0],
                        [1.0, 0.0, -2.0]])
    pe = np.array([[0.5, -1.0, 2.0], [-0.25, 0.0, np.nan], [0.75, 0.0, 0.0],
                   [0.0, 0.0, 0.0]])
    m = study.metrics(desired + pe, desired)
    assert m["theta_x"] == {"max_pe": 0.75, "sse": 0.875, "mse": 0.21875, "mae": 0.375}
    assert m["theta_y"] == {"max_pe": 1.0, "sse": 1.0, "mse": 0.25, "mae": 0.25}
    # the NaN sample is left out of theta_z: three samples
    assert m["theta_z"] == {"max_pe": 2.0, "sse": 4.0, "mse": 4.0 / 3.0, "mae": 2.0 / 3.0}


def test_metrics_sign_and_no_finite():
    m = study.metrics([[0.0, 0.0, np.nan]], [[0.5, -0.5, 0.0]])
    assert m["theta_x"]["max_pe"] == 0.5 and m["theta_y"]["max_pe"] == 0.5
    assert all(math.isnan(v) for v in m["theta_z"].values())
    with pytest.raises(InputError, match="shape"):
        study.metrics(np.zeros((2, 3)), np.zeros((3, 3)))


def test_wrong_branch():
    des = np.zeros((4, 3))
    est = np.array([[0.01, 0, 0], [0, -0.0100001, 0], [0, 0, np.nan], [0.0, 0.0, 0.0]])
    assert study.wrong_branch(est, des).tolist() == [False, True, True, False]


def test_closed_row_machine_precision(small):
    by = {m.spec.key: m for m in small.methods}
    assert [m.spec.key for m in small.methods] == list(study.METHODS)
    assert max(v["max_pe"] for v in by["closed"].metrics.values()) <= 1e-12
    for key in ("closed+refine", "least-squares"):
        assert max(v["max_pe"] for v in by[key].metrics.values()) <= 1e-10
    for m in small.methods:
        assert m.n == 11
        assert sum(m.status_counts.values()) == 11
        assert m.time_per_solve > 0
    assert by["closed"].flagged_share == 0 and by["closed"].wrong_branch_share == 0
    assert by["closed"].max_abs_redundancy <= 1e-15


def test_quasi_closed_rows_flag_exactly_the_wrong_estimates(small):
    """Noise-free legs, 11 samples 1 s apart: the quasi-closed method's OK estimates are
    right to 1e-9 rad (measured 2e-13), every wrong one (|PE| > 0.1 rad; tracking loses the
    fast stretch, restarts from home stop at local minima of eq 16) is NOT_CONVERGED, never
    INCONSISTENT (the legs are consistent) and never OK; measured 3 and 4 of 11."""
    for key in ("quasi-closed-track", "quasi-closed-home"):
        m = next(r for r in small.methods if r.spec.key == key)
        err = np.max(np.abs(m.theta - m.desired), axis=-1)
        ok = m.status == Status.OK
        assert np.max(err[ok]) <= 1e-9, key
        assert np.all(m.status[~ok] == Status.NOT_CONVERGED), key
        assert np.all(err[~ok] > 0.1), key
        assert 1 <= np.sum(~ok) <= 6, key


def test_noise_is_seeded_and_scaled():
    a = study.run_study(methods=["closed"], period=0.1, noise=1e-4, seed=3, sweep=False)
    b = study.run_study(methods=["closed"], period=0.1, noise=1e-4, seed=3, sweep=False)
    c = study.run_study(methods=["closed"], period=0.1, noise=1e-4, seed=4, sweep=False)
    assert np.array_equal(a.rho_measured, b.rho_measured)
    assert not np.array_equal(a.rho_measured, c.rho_measured)
    d = (a.rho_measured - a.rho) / 1e-4
    assert abs(np.mean(d)) < 0.2 and 0.8 < np.std(d) < 1.2  # 404 draws
    assert a.fk_sigma == 1e-4
    assert a.methods[0].metrics["theta_x"]["max_pe"] > 1e-6


def test_sweep_against_crlb(small):
    sw = small.sweep
    assert sw.sigmas.tolist() == [1e-6, 1e-4]
    assert sw.n_samples["closed"] == 11 and sw.n_samples["quasi-closed-home"] == 3
    # the bound scales with sigma exactly
    np.testing.assert_allclose(sw.bound[1], 100 * sw.bound[0], rtol=1e-12)
    # ML (closed+refine) on 11 samples: RMSE within a factor 2 of sqrt(CRLB) (seeded draw)
    ratio = sw.rmse["closed+refine"] / sw.bound
    assert np.all((ratio > 0.5) & (ratio < 2.0))
    for key in study.METHODS:
        assert sw.rmse[key].shape == (2, 3)


def test_window_start():
    th = np.zeros((20, 3))
    th[2] = 1.0
    assert study.window_start(th, 5) == 0
    th[2], th[17] = 0.0, 1.0
    assert study.window_start(th, 5) == 15
    assert study.window_start(th, 30) == 0


def test_cubic_trajectory_and_other_model():
    sh = Shoulder.from_geometry(__import__("shoulder_sym").Geometry(0.09, 0.07, 0.05, 0.03,
                                                                    math.radians(45)))
    r = study.run_study(sh, methods=FAST, trajectory="cubic", period=0.5, sweep=False)
    assert r.trajectory.t[-1] == 5.0 and r.trajectory.t.size == 11
    assert r.knots.times.tolist() == [0.0, 5.0]
    assert max(v["max_pe"] for v in r.methods[0].metrics.values()) <= 1e-12


def test_default_trajectory_size():
    t = study.make_trajectory("via")
    assert t.t.size == 201 and t.t[-1] == DEFAULT_KNOTS.times[-1]
    assert study.make_trajectory("cubic").t.size == 201
    assert study.make_trajectory("via", 0.05).t.size == 201


def test_bad_arguments():
    with pytest.raises(InputError, match="methods"):
        study.run_study(methods=["nope"], sweep=False)
    with pytest.raises(InputError, match="methods"):
        study.run_study(methods=[], sweep=False)
    with pytest.raises(InputError, match="trajectory"):
        study.run_study(trajectory="line", sweep=False)
    with pytest.raises(InputError, match="noise"):
        study.run_study(methods=["closed"], noise=-1.0, sweep=False)
    th = np.zeros((5, 3))
    with pytest.raises(InputError, match="sigmas"):
        study.noise_sweep(Shoulder.paper(), th, [study.METHODS["closed"]], sigmas=[0.0])
    with pytest.raises(InputError, match="slow_samples"):
        study.noise_sweep(Shoulder.paper(), th, [study.METHODS["closed"]], slow_samples=1)


def test_report_and_dict(small):
    text = study.format_report(small)
    for needle in ("Table 1", ".086", "3.6e-5", "8.5e-5", "quasi-closed (from home)",
                   "wrong", "flagged", "Noise sweep", "CRLB", "window"):
        assert needle in text
    d = small.as_dict()
    assert [m["key"] for m in d["methods"]] == list(study.METHODS)
    assert d["paper_table1"]["theta_x"]["max_pe"] == 0.086
    assert set(d["methods"][0]["metrics"]["theta_y"]) == {"max_pe", "sse", "mse", "mae"}
    assert set(d["methods"][0]["status_counts"]) == {s.name for s in Status}
    assert d["sweep"]["methods"][0]["window"] is False
    assert d["sweep"]["methods"][2]["window"] is True


def test_progress_callback():
    calls = []
    study.run_study(methods=["closed", "quasi-closed-home"], period=2.5, sweep=False,
                    progress=lambda *a: calls.append(a))
    assert calls[0] == ("closed", 5, 5)
    assert calls[-1] == ("quasi-closed (from home)", 5, 5)


def test_figures_written(small, tmp_path):
    pytest.importorskip("matplotlib")
    from shoulder_sym.study import plots

    assert plots.available()
    paths = plots.plot_study(small, tmp_path / "figs")
    names = sorted(p.name for p in paths)
    assert names == ["errors.png", "noise_sweep.png", "tracking.png", "trajectory.png"]
    for p in paths:
        data = p.read_bytes()
        assert len(data) > 10_000 and data[:8] == b"\x89PNG\r\n\x1a\n"
