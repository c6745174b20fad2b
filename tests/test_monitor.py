"""The leg-sensor fault monitor (shoulder_sym.faults.monitor): seeded short scenarios.

The large-sample figures (1e6 healthy samples, 48 runs per bias size) are in
``python -m shoulder_sym.faults --monitor`` (docs/monitor.md); these are the cheap checks.
"""

from __future__ import annotations

import math
import tracemalloc

import numpy as np
import pytest

from shoulder_sym import InputError, LegModel, Shoulder, Status
from shoulder_sym.cli.app import main as cli_main
from shoulder_sym.faults.evaluation import path
from shoulder_sym.faults.monitor import Monitor, MonitorStatus, monitor
from shoulder_sym.model.legmodel import perturbed

SIGMA = 1e-5
S = Shoulder.paper()


def _three_leg_z(shoulder, est, truth, leg):
    """|J_3 (theta_hat - theta)| / sigma: the pose error in the three used legs' noise
    units (each ~N(0, 1) for the right three-leg solution)."""
    keep = [k for k in range(4) if k != leg]
    J = shoulder.jacobian(truth)[..., keep, :]
    return np.max(np.abs(np.einsum("nki,ni->nk", J, est - truth))) / SIGMA


def _readings(seed, T=2000, kind="via"):
    rng = np.random.default_rng(seed)
    theta = path(kind, T, rng)
    return theta, S.ik(theta) + rng.normal(0.0, SIGMA, (T, 4))


def test_step_bias_detected_named_estimated_accommodated():
    """1 mm on each leg in turn: detected within 200 samples, never a wrong leg, the right
    one named, the bias within 1 % and 5 std, the accommodated pose (bias subtracted,
    re-solved) within 1.1x the RMS error of four healthy legs (pooled over the runs)."""
    acc = ref = 0.0
    for leg in range(4):
        theta, healthy = _readings(10 + leg)
        rho = healthy.copy()
        onset, b = 300, 1e-3
        rho[onset:, leg] += b
        res = S.monitor(rho, SIGMA)
        assert not res.alarm[:onset].any()
        assert res.alarm[onset:onset + 200].any()
        assert set(np.unique(res.leg)) <= {-1, leg}
        assert res.leg[-1] == leg
        assert abs(res.bias[-1] - b) <= 0.01 * b
        assert abs(res.bias[-1] - b) <= 5 * res.bias_std[-1]
        use = res.status == MonitorStatus.BIAS
        th_h = S.fk(healthy[use], errors="status").raw_theta
        acc += np.sum((res.theta[use] - theta[use]) ** 2)
        ref += np.sum((th_h - theta[use]) ** 2)
    assert math.sqrt(acc / ref) <= 1.1


@pytest.mark.parametrize("leg", (0, 2))
def test_hold_never_names_a_leg(leg):
    """In a stationary hold every leg with n_j != 0 explains a bias: undecided throughout,
    even with a loose likelihood-ratio threshold (isolation_error 0.05: lambda = 3, which
    the lead's random walk crosses within the hold; the identifiability gate blocks)."""
    _, rho = _readings(30 + leg, T=2000, kind="hold")
    rho[200:, leg] += 1e-3
    res = S.monitor(rho, SIGMA, isolation_error=0.05)
    assert not res.alarm[:200].any() and res.alarm[-1000:].all()
    assert (res.leg == -1).all()
    assert (res.status[res.alarm] == MonitorStatus.UNDECIDED).all()
    assert np.isnan(res.bias).all()


@pytest.mark.parametrize("bias", (1e-3, 3e-3))
def test_hold_identifiability_gate(bias):
    """A 0.4 s hold with a bias on leg 2 at a loose threshold (lambda = 3): leg 3's
    likelihood lead crosses lambda, and it is named (wrongly: every leg explains a hold)
    at sample 398 (1 mm) / 286 (3 mm) when the gate D_ij >= 2 lambda is removed, and at
    the same samples with the gate but without its pose-noise discount (the signatures'
    jitter alone gives D ~ beta^2 N var(delta n)).  As built, no leg is named."""
    _, rho = _readings(5, T=600, kind="hold")
    rho[200:, 1] += bias
    res = S.monitor(rho, SIGMA, isolation_error=0.05)
    assert (res.leg == -1).all(), [(k, res.leg[k]) for k in np.flatnonzero(res.leg >= 0)[:1]]
    assert res.alarm[-300:].all()


def test_ruled_out_legs_are_refitted_before_a_leg_is_named():
    """A hypothesis can die of its linearisation (started at a wrong root of its
    redundancy equation where the biased pose gives its leg a signature ~0: the full
    evaluation had one such run at sigma 100 um, 5 mm, before the detection used a
    predictable signature).  Here the true leg's hypothesis (leg 2, 1 mm) is forced out
    while undecided: the monitor must not name the survivor.  Without the refit of the
    ruled-out legs leg 1 was named (in 6 of 6 seeded runs)."""
    rng = np.random.default_rng(0)
    theta = path("via", 2000, rng)
    rho = S.ik(theta) + rng.normal(0.0, SIGMA, (2000, 4))
    rho[300:, 1] += 1e-3
    m = Monitor(S, SIGMA)
    legs = []
    for r in rho:
        if m.mode == "bias" and m.leg < 0:
            m._live[1] = m._plausible[1] = False
        legs.append(m.update(r).leg)
    assert set(legs) == {-1}, sorted(set(legs))


def test_false_alarm_rate_bound_at_a_loose_configured_rate():
    """Mean false alarms per healthy sample <= the configured rate (here 0.05 so a short
    run measures it).  The bound (h = ln(K / rate) over the K CUSUMs) is conservative:
    these seeded runs give 8 alarms in 8000 samples, and a threshold without the K tests
    (ln(1 / rate)) gives 55, so the second assertion (<= a tenth of the bound) catches it.
    Each false alarm is withdrawn (healthy again) within ~CLEAR_SAMPLES samples."""
    alarms = samples = busy = 0
    for seed in range(2):
        _, rho = _readings(50 + seed, T=4000, kind="smooth")
        res = S.monitor(rho, SIGMA, false_alarm_rate=0.05)
        alarms += int(np.sum(np.diff(np.concatenate([[0], res.alarm.astype(int)])) == 1))
        samples += len(rho)
        busy += int(res.alarm.sum())
    assert alarms <= 0.05 * samples
    assert alarms <= 0.005 * samples
    assert busy <= 300 * max(alarms, 1)


def test_detection_uses_a_predictable_signature():
    """Healthy readings at sigma 100 um, the same unit noise as at 10 um: the detection
    statistic stays at its 10 um level (max 0.67 of the threshold here).  With the
    signature n evaluated at the sample's own noisy pose (correlated with z through the
    noise: the CUSUM with design bias 64 sigma on a leg with n ~ 0 picks it up) it crossed
    the threshold at sample 771 (the full evaluation measured 30 false alarms per 1e6 at
    100 um against the configured bound 1e-6)."""
    rng = np.random.default_rng(1103)
    theta = path("via", 10_000, rng)[:1500]
    u = rng.normal(0.0, 1.0, (10_000, 4))[:1500]
    stats = []
    for sigma in (1e-5, 1e-4):
        res = S.monitor(S.ik(theta) + sigma * u, sigma)
        assert not res.alarm.any()
        stats.append(np.nanmax(res.statistic))
    assert stats[1] < 0.8 and abs(stats[1] - stats[0]) < 0.05, stats


def _noisy_leg(seed, kind, leg, T, T_used):
    """Readings with leg ``leg``'s noise std 5 sigma from sample 500 (as the evaluation)."""
    rng = np.random.default_rng(seed)
    theta = path(kind, T, rng)
    rho = S.ik(theta) + rng.normal(0.0, SIGMA, (T, 4))
    rho[500:, leg] += rng.normal(0.0, SIGMA * math.sqrt(24.0), T - 500)
    return rho[:T_used]


def test_noise_increase_names_its_leg():
    """Leg 2's noise std 5x from sample 500 of a smooth path: NOISE declared, leg 2 named
    (sample ~1018: the evaluation's run with seed 1436), never another leg, kept to the
    end (the recovery test uses the named leg's variance model)."""
    res = S.monitor(_noisy_leg(1436, "smooth", 1, 3000, 1800), SIGMA)
    assert not res.alarm[:500].any()
    named = np.flatnonzero(res.leg >= 0)
    assert named.size and named[0] < 1200
    assert (res.leg[named] == 1).all() and (res.leg[named[0]:] == 1).all()
    assert (res.status[named] == MonitorStatus.NOISE).all() and np.isnan(res.bias).all()


def test_noise_increase_in_a_hold_names_no_leg():
    """In a hold n_i / n_j is constant and every leg's variance model explains a noise
    increase.  At isolation_error 0.3 (lambda = 1.2) the likelihood lead alone names a
    leg (leg 3 at sample 295 for noise on leg 2 without the expected-lead gate); with the
    gate none."""
    rng = np.random.default_rng(5)
    theta = path("hold", 2000, rng)
    rho = S.ik(theta) + rng.normal(0.0, SIGMA, (2000, 4))
    rho[200:, 1] += rng.normal(0.0, SIGMA * math.sqrt(24), 1800)
    res = S.monitor(rho[:900], SIGMA, isolation_error=0.3)
    assert (res.status[400:] == MonitorStatus.NOISE).all()
    assert (res.leg == -1).all(), [(k, res.leg[k]) for k in np.flatnonzero(res.leg >= 0)[:1]]


def test_dropout_and_stuck_give_three_leg_poses_and_recover():
    theta, rho = _readings(60)
    r = rho.copy()
    r[400:500, 2] = np.nan
    r[1200:1400, 0] = r[1200, 0]
    res = S.monitor(r, SIGMA)
    # DROPOUT, or NO_POSE where the other three legs are (near) singular: |n_3| < 0.05
    assert np.isin(res.status[400:500], (MonitorStatus.DROPOUT, MonitorStatus.NO_POSE)).all()
    drop = np.flatnonzero(res.status == MonitorStatus.DROPOUT)
    assert drop.size >= 60 and (res.leg[drop] == 2).all()
    k = Monitor(S, SIGMA).stuck_samples
    assert (res.status[1200 + k - 1:1400] == MonitorStatus.STUCK).all()
    assert (res.leg[1200 + k - 1:1400] == 0).all()
    assert _three_leg_z(S, res.theta[drop], theta[drop], 2) < 6
    assert _three_leg_z(S, res.theta[1210:1400], theta[1210:1400], 0) < 6
    assert (res.status[520:1200] == MonitorStatus.HEALTHY).all()
    assert (res.status[1420:] == MonitorStatus.HEALTHY).all()


def test_stuck_leg_through_a_three_leg_singularity():
    """Leg 2 stuck from 0.5 s of a via-point path that passes where the other three legs
    are singular (n_2 ~ 3e-4 at sample ~1724): the three-leg pose is given only where it
    is trusted (NO_POSE near the singularity, re-acquired after it where one three-leg
    solution lies in the workspace: STUCK again from sample 1914).  Every STUCK pose
    within 0.01 rad of the truth (the earlier Newton tracker without trust checks left on
    the other branch: 0.83 rad off; without only the |n_leg| check: 0.0107 rad)."""
    from shoulder_sym.faults.evaluation import inject

    rng = np.random.default_rng(1375)
    theta = path("via", 3000, rng)[:2200]
    rho = inject(S.ik(theta) + rng.normal(0.0, SIGMA, (2200, 4)), "stuck", 1, 0.0, rng)
    res = S.monitor(rho, SIGMA)
    stuck = res.status == MonitorStatus.STUCK
    assert np.max(np.abs(res.theta[stuck] - theta[stuck])) < 0.01
    assert np.isin(res.status[510:], (MonitorStatus.STUCK, MonitorStatus.NO_POSE)).all()
    assert stuck[510:1650].all() and stuck[1950:].all()  # NO_POSE only near sample 1724


def test_recovery_when_the_bias_clears():
    _, rho = _readings(70, T=1800)
    rho[300:1200, 1] += 1e-3
    res = S.monitor(rho, SIGMA)
    assert (res.leg[300:1200] == 1).any()
    assert not res.alarm[1300:].any()


def test_streaming_matches_batch_and_does_not_grow():
    _, rho = _readings(80, T=1200)
    rho[400:, 3] += 5e-4
    batch = monitor(S, rho, SIGMA)
    m = Monitor(S, SIGMA)
    out = [m.update(r) for r in rho]
    assert [o.status for o in out] == batch.status.tolist()
    assert [o.leg for o in out] == batch.leg.tolist()
    np.testing.assert_allclose([o.theta for o in out], batch.theta, atol=1e-9)
    # fixed memory: 600 more updates allocate no lasting memory beyond a few KiB
    tracemalloc.start()
    before = tracemalloc.get_traced_memory()[0]
    for r in rho[600:]:
        m.update(r)
    grown = tracemalloc.get_traced_memory()[0] - before
    tracemalloc.stop()
    assert grown < 8192


def test_general_leg_model():
    """Shoulder.from_legs (its null_direction, or the SVD fallback where a model has
    none): J^T n = 0 and the FK's own |redundancy|; a dropout is carried by three legs."""
    rng = np.random.default_rng(5)
    L = Shoulder.from_legs(perturbed(LegModel.paper(), rng))
    m = Monitor(L, SIGMA)
    theta = path("via", 300, rng)
    rho = L.ik(theta) + rng.normal(0.0, SIGMA, (300, 4))
    th, red, n, ok = m.kin.batch(rho[:20])
    assert ok.all()
    assert np.max(np.abs(np.einsum("nk,nki->ni", n, L.jacobian(th)))) < 1e-12
    fk = L.fk(rho[:20], errors="status", sigma=SIGMA)
    np.testing.assert_allclose(np.abs(red), np.abs(fk.redundancy), atol=1e-12)
    rho[100:110, 1] = np.nan
    res = monitor(L, rho, SIGMA)
    assert not res.alarm[:100].any() and not res.alarm[120:].any()
    assert (res.status[100:110] == MonitorStatus.DROPOUT).all()
    assert _three_leg_z(L, res.theta[100:110], theta[100:110], 1) < 6


def test_bad_input_is_named():
    with pytest.raises(InputError, match="sigma"):
        Monitor(S, -1.0)
    with pytest.raises(InputError, match="false_alarm_rate"):
        Monitor(S, SIGMA, false_alarm_rate=2.0)
    with pytest.raises(InputError, match="rho"):
        Monitor(S, SIGMA).update([0.1, 0.1, 0.1])
    with pytest.raises(InputError, match="rho"):
        S.monitor(np.ones(4), SIGMA)


def test_cli_monitor_summary_and_table(tmp_path, capsys):
    _, rho = _readings(90, T=1500)
    rho[300:, 2] += 1e-3
    log = tmp_path / "log.csv"
    log.write_text("rho_1,rho_2,rho_3,rho_4\n"
                   + "".join(",".join(repr(float(v)) for v in r) + "\n" for r in rho))
    table = tmp_path / "table.csv"
    assert cli_main(["monitor", str(log), "--sigma", "1e-5", "--out", str(table)]) == 0
    text = capsys.readouterr().out
    assert "from sample 300" in text and "leg 3 named" in text
    lines = table.read_text().splitlines()
    assert len(lines) == 1501 and lines[0].startswith("sample,")
    assert lines[-1].split(",")[3] == "3" and lines[-1].endswith("BIAS")
    assert cli_main(["monitor", str(tmp_path / "missing.csv")]) == 2


def test_detectable_is_the_first_order_threshold_bias():
    """FKResult.detectable = factor sigma / |n_k| at the sample's pose: a bias of 1.5x it
    on leg k is flagged INCONSISTENT in >= 99 % of samples, one of 0.5x it in <= 1 %
    (first order: biases <= 0.5 mm here)."""
    rng = np.random.default_rng(3)
    theta = rng.uniform(-0.45, 0.45, (4000, 3))
    clean = S.ik(theta)
    det = S.fk(clean, sigma=SIGMA).detectable
    leg = rng.integers(0, 4, 4000)
    d = det[np.arange(4000), leg]
    for c, lo, hi in ((1.5, 0.99, 1.0), (0.5, 0.0, 0.01)):
        use = np.isfinite(d) & (c * d <= 5e-4)
        rho = clean + rng.normal(0.0, SIGMA, clean.shape)
        rho[np.arange(4000), leg] += c * d * rng.choice((-1.0, 1.0), 4000)
        flagged = S.fk(rho[use], sigma=SIGMA).status == Status.INCONSISTENT
        assert lo <= flagged.mean() <= hi, (c, flagged.mean(), use.sum())
        assert use.sum() > 1000
    assert math.isfinite(float(np.nanmax(det)))
