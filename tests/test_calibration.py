"""Calibration on seeded simulated robots: attachment errors N(0, 1 mm), offsets
N(0, 0.5 mm), leg noise sigma = 10 um."""

import math

import numpy as np
import pytest
from scipy.stats import chi2 as chi2_dist

from shoulder_sym import Geometry, InputError, Shoulder
from shoulder_sym.calibration import fit as cal
from shoulder_sym.calibration.fit import CalibrationError, calibrate, design_poses, self_calibrate
from shoulder_sym.kinematics.legshoulder import LegShoulder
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
    # the figures: full rank, weakest direction ~5e-3 of the strongest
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
    gauged = LegShoulder(LegModel.from_parameters(truth), half_range=wide).fk(r).theta
    after = LegShoulder(c.model, half_range=wide).fk(r).theta
    before = LegShoulder(nominal, half_range=wide).fk(r, errors="status").raw_theta
    e_after = math.sqrt(np.mean((after - gauged) ** 2))
    assert e_after < math.sqrt(np.mean((before - gauged) ** 2)) / 20
    pred = cal.predicted_fk_error(c.model, c.covariance, th)
    assert 0.3 < e_after / math.sqrt(np.mean(pred**2)) < 3
    # the calibrated model explains the fresh legs as well as the truth does
    res = LegShoulder(c.model, half_range=wide).fk(r)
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
    faulty[11] *= 3.0  # no orientation has these legs
    with pytest.raises(CalibrationError, match="row 11, UNREACHABLE"):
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
