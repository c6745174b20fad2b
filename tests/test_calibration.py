"""Calibration on seeded simulated robots: attachment errors N(0, 1 mm), offsets
N(0, 0.5 mm), leg noise sigma = 10 um."""

import math

import numpy as np
import pytest
from scipy.stats import chi2 as chi2_dist

from shoulder_sym import Geometry, InputError, Shoulder
from shoulder_sym.calibration import fit as cal
from shoulder_sym.calibration.fit import (
    CalibrationError,
    calibrate,
    design_poses,
    fix_gauge,
    self_calibrate,
)
from shoulder_sym.kinematics.legshoulder import GeneralLegs
from shoulder_sym.model.legmodel import LegModel, perturbed

SIGMA = 1e-5


@pytest.fixture(scope="module")
def nominal():
    return LegModel.paper()


def robot(nominal, seed):
    rng = np.random.default_rng(seed)
    return perturbed(nominal, rng, 1e-3, 5e-4), rng


def param_chi2(estimate, truth, covariance):
    """e^T C^+ e over the covariance's range, and the rank used."""
    lam, V = np.linalg.eigh(covariance)
    keep = lam > 1e-12 * lam.max()
    z = V[:, keep].T @ (estimate - truth) / np.sqrt(lam[keep])
    return float(z @ z), int(keep.sum())


def test_calibrate_within_covariance_and_crlb(nominal):
    true, rng = robot(nominal, 1)
    theta, rho = cal.simulate(true, 100, rng, SIGMA)
    c = calibrate(theta, rho, nominal, SIGMA)
    assert c.rank == 28 and c.covariance.shape == (28, 28) and c.poses is None
    q, k = param_chi2(c.model.parameters, true.parameters, c.covariance)
    assert k == 28 and chi2_dist.ppf(1e-3, 28) < q < chi2_dist.ppf(1 - 1e-3, 28)
    assert c.rms_before > 50 * SIGMA
    assert c.rms_after == pytest.approx(SIGMA * math.sqrt(c.dof / 400), rel=0.1)
    assert abs(c.chi2 - c.dof) < 5 * math.sqrt(2 * c.dof)
    # the documented figures: full rank, weakest direction ~5e-3 of the strongest
    assert 1e-3 < c.singular_values[-1] < 2e-2
    assert len(c.weak_directions) == len(c.weak_std) >= 1
    assert np.allclose(np.linalg.norm(c.weak_directions, axis=1), 1.0)
    assert "std" in c.describe_weak()[0]
    # FK on fresh noisy poses: close to the true robot's Cramer-Rao bound
    th, r = cal.simulate(true, 2000, rng, SIGMA)
    err = Shoulder.from_legs(c.model).fk(r).theta - th
    bound = math.sqrt(np.mean(np.trace(Shoulder.from_legs(true).crlb(th, SIGMA),
                                       axis1=1, axis2=2)) / 3)
    rms = math.sqrt(np.nanmean(err**2))
    assert bound <= 1.1 * rms and rms <= 1.15 * bound
    nominal_err = Shoulder.from_legs(nominal).fk(r, errors="status").raw_theta - th
    assert math.sqrt(np.mean(nominal_err**2)) > 30 * rms
    assert LegModel.from_json(c.model.to_json()) == c.model


def test_self_calibrate_up_to_gauge(nominal):
    true, rng = robot(nominal, 2)
    _, rho = cal.simulate(true, 150, rng, SIGMA)
    c = self_calibrate(rho, nominal, SIGMA)
    assert c.rank == 22 and c.poses.shape == (150, 3) and c.gauge
    # the gauge convention: frames rotated onto the nominal ones (Kabsch gives identity)
    for pts, nom_pts in ((c.model.base, nominal.base), (c.model.platform, nominal.platform)):
        assert np.max(np.abs(cal._kabsch(pts, nom_pts) - np.eye(3))) <= 1e-12
    truth = cal._fix_gauge(true.parameters, nominal.parameters)  # the truth in the gauge
    q, k = param_chi2(c.model.parameters, truth, c.covariance)
    assert k == 22 and chi2_dist.ppf(1e-3, 22) < q < chi2_dist.ppf(1 - 1e-3, 22)
    assert c.rms_before > 20 * SIGMA and c.rms_after < SIGMA
    # the systematic error is gone up to the gauge: FK of the calibrated model matches
    # FK of the (gauge-fixed) true model on fresh legs
    th, r = cal.simulate(true, 1000, rng, 0.0)
    wide = math.pi / 2
    gauged = GeneralLegs(LegModel.from_parameters(truth), half_range=wide).fk(r).theta
    after = GeneralLegs(c.model, half_range=wide).fk(r).theta
    before = GeneralLegs(nominal, half_range=wide).fk(r, errors="status").raw_theta
    e_after = math.sqrt(np.mean((after - gauged) ** 2))
    assert e_after < math.sqrt(np.mean((before - gauged) ** 2)) / 20
    pred = cal.predicted_fk_error(c.model, c.covariance, th)
    assert 0.3 < e_after / math.sqrt(np.mean(pred**2)) < 3
    # the calibrated model explains the fresh legs as well as the truth does
    res = GeneralLegs(c.model, half_range=wide).fk(r)
    assert np.max(np.abs(res.redundancy)) < 3 * SIGMA


def test_joint_jacobian_rank_deficiency_is_six(nominal):
    """Legs only: the Jacobian over (28 parameters, 3 n poses) loses exactly 6 ranks."""
    true, rng = robot(nominal, 3)
    theta, _ = cal.simulate(true, 50, rng, SIGMA)
    x = true.parameters
    Jp, Jt = cal._pjac(x, theta), cal._tjac(x, theta)
    n = theta.shape[0]
    J = np.zeros((4 * n, 28 + 3 * n))
    for k in range(n):
        J[4 * k:4 * k + 4, :28] = Jp[k]
        J[4 * k:4 * k + 4, 28 + 3 * k:31 + 3 * k] = Jt[k]
    s = np.linalg.svd(J, compute_uv=False)
    rank = int(np.sum(s > 1e-10 * s[0]))
    assert J.shape[1] - rank == 6
    # and the six are the frame rotations: each gauge direction (with its pose change)
    G = cal.gauge_directions(x)
    for j in range(6):
        move = np.einsum("nki,i->nk", Jp, G[:, j])
        dth = np.linalg.lstsq(Jt.reshape(-1, 3)[:4], -move[0], rcond=None)[0]
        assert np.max(np.abs(Jt[0] @ dth + move[0])) < 1e-12


def test_design_poses_improve_conditioning(nominal):
    true, rng = robot(nominal, 4)
    d = design_poses(nominal, 30)
    assert d.shape == (30, 3) and len({tuple(p) for p in d}) == 30
    grid = cal.pose_grid()
    rand = grid[rng.choice(len(grid), 30, replace=False)]
    fresh = rng.uniform(-math.pi / 6, math.pi / 6, (500, 3))
    out = {}
    for name, P in (("design", d), ("random", rand)):
        rho = cal._ik(true.parameters, P) + rng.normal(0, SIGMA, (30, 4))
        c = calibrate(P, rho, nominal, SIGMA)
        out[name] = (c.singular_values[-1],
                     np.sqrt(np.mean(cal.predicted_fk_error(c.model, c.covariance, fresh)**2)))
    assert out["design"][0] > 1.5 * out["random"][0]
    assert out["design"][1] < 0.9 * out["random"][1]
    with pytest.raises(InputError, match="n must be"):
        design_poses(nominal, 0)


def test_bad_inputs_are_named(nominal):
    true, rng = robot(nominal, 5)
    theta, rho = cal.simulate(true, 60, rng, SIGMA)
    with pytest.raises(InputError, match="too few poses"):
        calibrate(theta[:9], rho[:9], nominal, SIGMA)
    with pytest.raises(InputError, match="too few poses"):
        self_calibrate(rho[:49], nominal, SIGMA)
    bad = rho.copy()
    bad[7, 2] = np.nan
    with pytest.raises(InputError, match="row 7"):
        calibrate(theta, bad, nominal, SIGMA)
    with pytest.raises(InputError, match="row 7"):
        self_calibrate(bad, nominal, SIGMA)
    faulty = rho.copy()
    faulty[:15] *= 3.0  # no orientation has these legs: 15 of 60 is too many to drop
    with pytest.raises(CalibrationError, match="row 0, UNREACHABLE"):
        self_calibrate(faulty, nominal, SIGMA)
    with pytest.raises(InputError, match="same number of rows"):
        calibrate(theta, rho[:-1], nominal, SIGMA)
    same = np.repeat(theta[:1], 20, axis=0)
    with pytest.raises(CalibrationError, match="degenerate pose set"):
        calibrate(same, cal._ik(true.parameters, same), nominal, SIGMA)
    with pytest.raises(InputError, match="nominal must be"):
        calibrate(theta, rho, "paper", SIGMA)
    other = Geometry(lb=0.09, lp=0.07, ld=0.05, lk=0.03, alpha=math.radians(45))
    with pytest.raises(CalibrationError, match="nominal"):
        calibrate(theta, rho, other, SIGMA)
    with pytest.raises(CalibrationError):
        self_calibrate(rho, other, SIGMA)
    # legs wired in another order: no 28-parameter model of this robot explains them
    swapped = rho[:, [1, 0, 2, 3]]
    with pytest.raises(CalibrationError):
        self_calibrate(swapped, nominal, SIGMA)
    # sigma ten times too small: the chi-square test refuses the fit
    with pytest.raises(CalibrationError, match="chi-square"):
        calibrate(theta, rho + rng.normal(0, 10 * SIGMA, rho.shape), nominal, SIGMA)
    with pytest.raises(InputError, match="sigma"):
        calibrate(theta, rho, nominal, -1.0)


def test_cli_calibrate_round_trip(nominal, tmp_path, capsys):
    import json

    from shoulder_sym.cli import app as cli

    true, rng = robot(nominal, 6)
    theta, rho = cal.simulate(true, 60, rng, SIGMA)
    full, legs = tmp_path / "m.csv", tmp_path / "legs.csv"
    full.write_text("theta_x,theta_y,theta_z,rho_1,rho_2,rho_3,rho_4\n" + "\n".join(
        ",".join(repr(float(v)) for v in (*t, *r)) for t, r in zip(theta, rho, strict=True)))
    legs.write_text("\n".join(",".join(repr(float(v)) for v in r) for r in rho))
    out_model, out_json = tmp_path / "model.json", tmp_path / "c.json"
    assert cli.main(["calibrate", str(full), "--out", str(out_model),
                     "--json", str(out_json)]) == 0
    text = capsys.readouterr().out
    assert "rank 28 of 28" in text and "a1x" in text
    model = LegModel.from_json(out_model.read_text())
    direct = calibrate(theta, rho, nominal, SIGMA).model
    assert np.max(np.abs(model.parameters - direct.parameters)) == 0.0
    data = json.loads(out_json.read_text())
    assert data["schema"] == "shoulder-sym/calibrate/1" and data["rank"] == 28
    assert len(data["covariance_m2"]) == 28
    # legs only, from the calibrated model as the nominal
    assert cli.main(["calibrate", str(legs), "--nominal", str(out_model)]) == 0
    assert "rank 22 of 28" in capsys.readouterr().out
    bad = tmp_path / "bad.csv"
    bad.write_text("1,2,3\n4,5,6\n")
    assert cli.main(["calibrate", str(bad)]) == 2
    assert "7 columns" in capsys.readouterr().err
    assert cli.main(["calibrate", str(full), "--nominal", str(bad)]) == 2
    assert "--nominal" in capsys.readouterr().err
    few = tmp_path / "few.csv"
    few.write_text("\n".join(full.read_text().splitlines()[:6]))
    assert cli.main(["calibrate", str(few)]) == 2
    assert "too few poses" in capsys.readouterr().err


def test_study_smoke():
    from shoulder_sym.calibration import study as cs

    res = cs.run(trials=1, poses=(10, 30), self_poses=(50,), test_poses=100,
                 identifiability_poses=(30,))
    assert res.identifiability[30]["joint_rank_deficiency"] == 6
    assert res.identifiability[30]["measured_rank"] == 28
    assert res.nominal_rad > 30 * res.calibrate_rad[30] > 0
    assert res.calibrate_rad[30] > 0.8 * res.crlb_rad
    assert set(res.maps) == {"nominal"} and res.maps["nominal"].shape == (41, 41)
    assert "poses needed" in cs.format_report(res)


def test_degenerate_data_and_bad_design_arguments_are_named(nominal):
    true, rng = robot(nominal, 5)
    theta, rho = cal.simulate(true, 100, rng)
    # theta in degrees: the fit diverges to a singular system (was a raw LinAlgError)
    with pytest.raises(CalibrationError, match="degenerate pose set.*rad"):
        calibrate(np.degrees(theta), rho, nominal)
    # 60 identical readings: one pose, not the 22 combinations (was a rank-1 Calibration)
    with pytest.raises(CalibrationError, match="1 distinct rows"):
        self_calibrate(np.repeat(rho[:1], 60, axis=0), nominal, strict=False)
    # 60 distinct readings along one axis (theta_z only): rank 11 (was returned silently)
    tz = np.linspace(-0.4, 0.4, 60)
    line = np.stack([0 * tz, 0 * tz, tz], axis=1)
    rho_line = cal._ik(true.parameters, line) + rng.normal(0, SIGMA, (60, 4))
    with pytest.raises(CalibrationError, match="rank 11 < 22"):
        self_calibrate(rho_line, nominal, SIGMA, strict=False)
    with pytest.raises(InputError, match="points must be"):
        cal.pose_grid(points=10000)
    for bad in (True, 1, 2.0):
        with pytest.raises(InputError, match="points must be"):
            cal.pose_grid(points=bad)
    for bad in (-1, 0.0, np.inf, True, "x"):
        with pytest.raises(InputError, match="half_range"):
            cal.pose_grid(half_range=bad)
    with pytest.raises(InputError, match="n must be"):
        design_poses(nominal, True)
    assert cal.pose_grid(points=cal.MAX_GRID_POINTS).shape == (cal.MAX_GRID_POINTS**3, 3)


def test_self_calibrate_drops_and_reports_faulty_readings(nominal):
    """Among 150 readings: one with no pose (legs x3), a gross outlier (one leg 2 mm off)
    and a 10-sigma one (10 sigma along the legs' left-null direction: chi-square ~100,
    between the OUTLIER_TAIL threshold 28 and 10x it): all three dropped with their reason,
    the fit on the rest the same as without them."""
    true, rng = robot(nominal, 2)
    theta, rho = cal.simulate(true, 150, rng, SIGMA)
    rows = [11, 40, 77]
    clean = self_calibrate(np.delete(rho, rows, axis=0), nominal, SIGMA)
    bad = rho.copy()
    bad[11] *= 3.0
    bad[40, 2] += 2e-3
    U = np.linalg.svd(cal._tjac(true.parameters, theta[77:78])[0])[0]
    bad[77] += 10 * SIGMA * U[:, 3]
    c = self_calibrate(bad, nominal, SIGMA)
    assert c.dropped.tolist() == rows
    assert c.dropped_reason == ("no pose", "outlier", "outlier")
    assert c.poses.shape == (150, 3) and np.isnan(c.poses[rows]).all()
    assert np.isfinite(np.delete(c.poses, rows, axis=0)).all()
    assert c.dof == clean.dof and c.chi2 == pytest.approx(clean.chi2, rel=1e-6)
    np.testing.assert_allclose(c.model.parameters, clean.model.parameters, rtol=0, atol=1e-9)
    assert clean.dropped.size == 0 and clean.dropped_reason == ()


def test_calibrate_models_pose_noise(nominal):
    """Measured poses with 0.2 mrad noise (legs 10 um): with sigma_theta the reported std
    matches the spread over 30 seeded repeats (RMS ratio within 20 %, measured 0.92-1.05
    over three robots) and the strict chi-square test passes; treating the poses as exact
    (sigma_theta=0) reports a std ~1.4-1.7x too small and the strict test refuses it."""
    true, _ = robot(nominal, 11)
    st = 2e-4
    est, std = [], []
    for k in range(30):
        rng = np.random.default_rng(1000 + k)
        th, rho = cal.simulate(true, 60, rng, SIGMA)
        c = calibrate(th + rng.normal(0, st, th.shape), rho, nominal, SIGMA, sigma_theta=st)
        assert c.sigma_theta == st
        est.append(c.model.parameters)
        std.append(c.std)
    ratio = math.sqrt(np.mean((np.std(est, axis=0, ddof=1) / np.mean(std, axis=0)) ** 2))
    assert 0.8 < ratio < 1.2
    thm = th + np.random.default_rng(7).normal(0, st, th.shape)
    with pytest.raises(CalibrationError, match="does not explain"):
        calibrate(thm, rho, nominal, SIGMA)
    naive = calibrate(thm, rho, nominal, SIGMA, strict=False)
    eiv = calibrate(thm, rho, nominal, SIGMA, sigma_theta=st)
    assert np.median(eiv.std / naive.std) > 1.3
    with pytest.raises(InputError, match="sigma_theta"):
        calibrate(thm, rho, nominal, SIGMA, sigma_theta=-1e-4)


def test_strict_chi_square_has_both_tails(nominal):
    """The right sigma passes; sigma 2x too small (chi-square ~4 dof), 2x too large
    (~dof / 4: a bound 10x looser would pass it) and 100x too large (~1e-4 dof, covariance
    1e4x too big) are refused, in calibrate and self_calibrate."""
    true, rng = robot(nominal, 12)
    theta, rho = cal.simulate(true, 100, rng, SIGMA)
    c = calibrate(theta, rho, nominal, SIGMA)
    low, high = cal.chi2_bounds(c.dof)
    assert low < c.chi2 < high
    with pytest.raises(CalibrationError, match="does not explain"):
        calibrate(theta, rho, nominal, SIGMA / 2)
    with pytest.raises(CalibrationError, match="better than the stated noise"):
        calibrate(theta, rho, nominal, 2 * SIGMA)
    with pytest.raises(CalibrationError, match="better than the stated noise"):
        calibrate(theta, rho, nominal, 100 * SIGMA)
    assert 10 * low > c.dof / 4 and high / 10 < 4 * c.dof  # both 10x looser bounds pass
    _, legs = cal.simulate(true, 80, rng, SIGMA)
    with pytest.raises(CalibrationError, match="better than the stated noise"):
        self_calibrate(legs, nominal, 100 * SIGMA)


def test_fix_gauge_recovers_the_frames_from_three_poses(nominal):
    """A self-calibration result in a known wrong gauge (the true model with its base points
    turned by R_b and platform points by R_m, poses S' = R_b S R_m^T): three exact measured
    poses give back the true model and poses to 1e-12; two, or poses turned about one axis
    only, are refused."""
    from dataclasses import replace

    from scipy.spatial.transform import Rotation

    true, rng = robot(nominal, 13)
    theta, rho = cal.simulate(true, 80, rng, SIGMA)
    c = self_calibrate(rho, nominal, SIGMA)
    Rb = Rotation.from_rotvec([0.01, -0.02, 0.015]).as_matrix()
    Rm = Rotation.from_rotvec([-0.012, 0.005, 0.02]).as_matrix()
    x = true.parameters
    xr = np.concatenate([(x[:12].reshape(4, 3) @ Rb.T).ravel(),
                         (x[12:24].reshape(4, 3) @ Rm.T).ravel(), x[24:]])
    S = Rotation.from_euler("xyz", theta).as_matrix()
    turned = Rotation.from_matrix(Rb @ S @ Rm.T).as_euler("xyz")
    wrong = replace(c, model=LegModel.from_parameters(xr), poses=turned)
    np.testing.assert_allclose(cal._ik(xr, turned), cal._ik(x, theta), atol=1e-15)
    g = fix_gauge(wrong, theta[[3, 17, 40]], rows=[3, 17, 40])
    np.testing.assert_allclose(g.model.parameters, x, rtol=0, atol=1e-12)
    np.testing.assert_allclose(g.poses, theta, rtol=0, atol=1e-12)
    assert "3 measured poses" in g.gauge
    with pytest.raises(CalibrationError, match="at least MIN_GAUGE_POSES = 3"):
        fix_gauge(wrong, theta[:2])
    about_x = np.zeros((4, 3))
    about_x[:, 0] = [0.0, 0.1, 0.2, -0.1]
    with pytest.raises(CalibrationError, match="one axis"):
        fix_gauge(wrong, about_x)
    # on the real result: the measured poses' frames instead of the nominal-nearest gauge
    fixed = fix_gauge(c, theta[:5] + rng.normal(0, 1e-5, (5, 3)))
    before = np.sqrt(np.mean((c.poses - theta) ** 2))
    after = np.sqrt(np.mean((fixed.poses - theta) ** 2))
    assert after < before / 3


def test_fix_gauge_covariance_includes_the_measured_poses_noise(nominal):
    """fix_gauge(..., sigma_theta=s): the measured poses' noise turns the fitted frames and
    with them every point; the covariance it adds (over sigma_theta=0) matches the spread of
    the fixed parameters over 60 seeded draws of that noise (one self-calibration, 8
    measured poses, s = 0.2 mrad): RMS std ratio within 20 % (measured 1.003; per parameter
    0.77-1.23), about 0.1 of the self-calibration's own std."""
    true, rng = robot(nominal, 13)
    theta, rho = cal.simulate(true, 80, rng, SIGMA)
    c = self_calibrate(rho, nominal, SIGMA)
    rows = [3, 11, 17, 25, 40, 52, 61, 77]
    st = 2e-4
    noise = np.random.default_rng(99)
    est = []
    for k in range(60):
        measured = theta[rows] + noise.normal(0, st, (len(rows), 3))
        g = fix_gauge(c, measured, rows=rows, sigma_theta=st)
        est.append(g.model.parameters)
        if k == 0:
            g0 = fix_gauge(c, measured, rows=rows)
            extra = np.diag(g.covariance) - np.diag(g0.covariance)
    spread = np.std(est, axis=0, ddof=1)[:24]  # the offsets do not turn
    assert np.all(extra[:24] > 0) and np.all(extra[24:] == 0)
    predicted = np.sqrt(extra[:24])
    ratio = math.sqrt(np.mean((spread / predicted) ** 2))
    assert 0.8 < ratio < 1.2, ratio
    assert np.median(predicted / g0.std[:24]) > 0.05  # not negligible beside the rest
    with pytest.raises(InputError, match="sigma_theta"):
        fix_gauge(c, theta[rows], rows=rows, sigma_theta=-1.0)


def test_outlier_threshold_at_its_edge(nominal):
    """A reading whose own chi-square (after the fit it is part of) is 30.6, between the
    OUTLIER_TAIL = 1e-7 threshold 28.4 and the 1e-8 one 32.8, is dropped; at 26.5 it is
    kept.  The error along its legs' left-null direction is found from three kept ones:
    the fit is linear in the data, so that chi-square is a quadratic in the error's size."""
    true, rng = robot(nominal, 2)
    theta, rho = cal.simulate(true, 150, rng, SIGMA)
    U = np.linalg.svd(cal._tjac(true.parameters, theta[77:78])[0])[0][:, 3]

    def fitted(k):
        r = rho.copy()
        r[77] += k * SIGMA * U
        c = self_calibrate(r, nominal, SIGMA)
        if 77 in c.dropped:
            return None, c
        res = r[77] - cal._ik(c.model.parameters, c.poses[77:78])[0]
        return float(res @ res) / SIGMA**2, c

    ks = [3.0, 3.5, 4.0]
    chi = [fitted(k)[0] for k in ks]
    assert all(v is not None and v < 28 for v in chi)
    poly = np.polyfit(ks, chi, 2)

    def size_for(target):
        roots = np.roots(poly - np.array([0.0, 0.0, target]))
        return float(max(r.real for r in roots if abs(r.imag) < 1e-9))

    got, c = fitted(size_for(26.5))
    assert got == pytest.approx(26.5, abs=0.3) and c.dropped.size == 0
    _, c = fitted(size_for(30.6))
    assert c.dropped.tolist() == [77] and c.dropped_reason == ("outlier",)


def test_strict_chi_square_at_its_edges(nominal):
    """The fit does not depend on sigma (no pose noise), chi-square = cost / sigma^2: a
    sigma that puts it midway between the CHI2_TAIL = 1e-9 quantile and the 1e-10 one (on
    either side) is refused; one that puts it just inside the 1e-9 bounds passes."""
    true, rng = robot(nominal, 12)
    theta, rho = cal.simulate(true, 100, rng, SIGMA)
    c = calibrate(theta, rho, nominal, SIGMA)
    cost, dof = c.chi2 * SIGMA**2, c.dof
    low, high = chi2_dist.ppf(1e-9, dof), chi2_dist.isf(1e-9, dof)
    for target, refused in (
            (0.5 * (high + chi2_dist.isf(1e-10, dof)), "does not explain"),
            (0.5 * (low + chi2_dist.ppf(1e-10, dof)), "better than the stated noise"),
            (0.98 * high, None), (1.02 * low, None)):
        sigma = math.sqrt(cost / target)
        if refused is None:
            assert calibrate(theta, rho, nominal, sigma).chi2 == pytest.approx(target)
        else:
            with pytest.raises(CalibrationError, match=refused):
                calibrate(theta, rho, nominal, sigma)
