"""``shoulder-sym fk/ik --input/--output`` (CSV, .npy, .npz, stdin/stdout) and ``--model``.

Batch results must equal the library's bit for bit (the CSV carries repr floats); error
messages must name the file's line as an editor counts it.
"""

from __future__ import annotations

import io
import subprocess
import sys

import numpy as np
import pytest

from shoulder_sym import FKResult, LegModel, Shoulder
from shoulder_sym.cli import app as cli
from shoulder_sym.model.legmodel import perturbed

RNG = np.random.default_rng(7)
THETA = RNG.uniform(-0.5, 0.5, (25, 3))


def run(capsys, *argv):
    code = cli.main([str(a) for a in argv])
    out, err = capsys.readouterr()
    return code, out, err


def _csv(path, header, rows):
    path.write_text(header + "\n" + "\n".join(",".join(repr(float(v)) for v in r)
                                              for r in rows) + "\n")
    return path


def _read_fk_csv(text):
    lines = text.splitlines()
    assert lines[0] == "theta_x,theta_y,theta_z,status,residual,redundancy"
    rows = [line.split(",") for line in lines[1:]]
    theta = np.array([[float(v) for v in r[:3]] for r in rows])
    return theta, [r[3] for r in rows], np.array([[float(v) for v in r[4:]] for r in rows])


def test_ik_then_fk_files_equal_the_library(capsys, tmp_path):
    s = Shoulder.paper()
    angles = _csv(tmp_path / "angles.csv", "theta_x,theta_y,theta_z", THETA)
    code, _, err = run(capsys, "ik", "--input", angles, "--output", tmp_path / "legs.csv")
    assert code == 0 and "25 rows" in err
    lines = (tmp_path / "legs.csv").read_text().splitlines()
    assert lines[0] == "rho_1,rho_2,rho_3,rho_4" and len(lines) == 26
    rho = np.array([[float(v) for v in line.split(",")] for line in lines[1:]])
    np.testing.assert_array_equal(rho, s.ik(THETA))
    rho[4, 2] = np.nan  # NON_FINITE
    rho[9, 0] += 1e-3  # INCONSISTENT
    legs = _csv(tmp_path / "legs2.csv", "rho_1,rho_2,rho_3,rho_4", rho)
    code, out, err = run(capsys, "fk", "--input", legs)
    assert code == 0 and "OK 23, NON_FINITE 1, INCONSISTENT 1" in err
    theta, status, rest = _read_fk_csv(out)
    ref = s.fk(rho)
    np.testing.assert_array_equal(theta, ref.theta)
    assert status == list(ref.status_names) and status[4] == "NON_FINITE"
    np.testing.assert_array_equal(rest, np.stack([ref.residual, ref.redundancy], -1))
    # degrees in, degrees out; the fk output is a valid ik input (its header names theta_*)
    code, out, _ = run(capsys, "fk", "--input", legs, "--deg", "--output", tmp_path / "d.csv")
    theta_deg, _, _ = _read_fk_csv((tmp_path / "d.csv").read_text())
    np.testing.assert_array_equal(theta_deg, np.degrees(ref.theta))
    ok = _csv(tmp_path / "ok.csv", "theta_x,theta_y,theta_z,status", [])  # header only
    code, _, err = run(capsys, "ik", "--input", ok)
    assert code == 2 and "no data rows" in err


def test_npy_and_npz(capsys, tmp_path):
    s = Shoulder.paper()
    np.save(tmp_path / "t.npy", THETA)
    assert run(capsys, "ik", "--input", tmp_path / "t.npy", "--output", tmp_path / "r.npy")[0] == 0
    rho = np.load(tmp_path / "r.npy")
    np.testing.assert_array_equal(rho, s.ik(THETA))
    assert run(capsys, "fk", "--input", tmp_path / "r.npy", "--output", tmp_path / "a.npy")[0] == 0
    rec = np.load(tmp_path / "a.npy")
    ref = s.fk(rho)
    np.testing.assert_array_equal(np.stack([rec["theta_x"], rec["theta_y"], rec["theta_z"]],
                                           -1), ref.theta)
    assert set(rec["status"]) == {"OK"}
    # the structured output is an ik input by its field names
    assert run(capsys, "ik", "--input", tmp_path / "a.npy", "--output", tmp_path / "b.npy")[0] == 0
    np.testing.assert_allclose(np.load(tmp_path / "b.npy"), rho, rtol=0, atol=1e-15)
    assert run(capsys, "fk", "--input", tmp_path / "r.npy", "--output", tmp_path / "f.npz")[0] == 0
    back = FKResult.from_npz(tmp_path / "f.npz")
    np.testing.assert_array_equal(back.theta, ref.theta)
    np.testing.assert_array_equal(back.detectable, ref.detectable)
    np.save(tmp_path / "bad.npy", np.zeros((3, 5)))
    code, _, err = run(capsys, "fk", "--input", tmp_path / "bad.npy")
    assert code == 2 and "(n, 4)" in err


@pytest.mark.parametrize("text, needle", [
    ("rho_1,rho_2,rho_3,rho_4\n0.09,0.09,0.09,0.09\n# note\n\n0.09,0.09,x,0.09\n",
     "line 5: 'x' is not a number"),
    ("0.09,0.09,0.09,0.09\n0.09,0.09,0.09\n", "line 2: expected 4 comma-separated fields"),
    ("# legs\nrho_1,rho_2,rho_3\n0.1,0.1,0.1\n", "line 2: the header names no column rho_4"),
    ("a,b\n", "line 1: the header names no column rho_1"),
    ("", "no data rows"),
])
def test_errors_name_the_line(capsys, tmp_path, text, needle):
    (tmp_path / "in.csv").write_text(text)
    code, _, err = run(capsys, "fk", "--input", tmp_path / "in.csv")
    assert code == 2 and needle in err, err


def test_ik_refuses_non_finite_rows_by_line(capsys, tmp_path):
    (tmp_path / "a.csv").write_text("theta_x,theta_y,theta_z\n0,0,0\n\n0,nan,0\n")
    code, _, err = run(capsys, "ik", "--input", tmp_path / "a.csv")
    assert code == 2 and "line 4: the angles must be finite" in err


@pytest.mark.parametrize("argv, needle", [
    (["fk", "0.1", "0.1"], "fk needs 4 numbers or --input"),
    (["fk", "0.1", "0.1", "0.1", "0.1", "--input", "x.csv"], "not both"),
    (["ik", "0", "0", "0", "--output", "x.csv"], "--output goes with --input"),
    (["fk", "--input", "x.csv", "--json", "-"], "--json reports one sample"),
    (["study", "--model", "robot.json"], "does not work with study"),
    (["workspace", "--model", "missing.json"], "--model missing.json"),
    (["workspace", "--map", "cond", "--model", "missing.json"], "--model missing.json"),
    (["coefficients", "--model", "missing.json"], "--model missing.json"),
    (["fk", "--model", "missing.json", "0.1", "0.1", "0.1", "0.1"], "missing.json"),
])
def test_usage_errors(capsys, tmp_path, monkeypatch, argv, needle):
    monkeypatch.chdir(tmp_path)
    code, _, err = run(capsys, *argv)
    assert code == 2 and needle in err, err


def test_stdin_stdout_pipe():
    """``ik --input - | fk --input -`` through real processes (the entry point)."""
    s = Shoulder.paper()
    text = "theta_x,theta_y,theta_z\n" + "\n".join(",".join(repr(v) for v in t)
                                                  for t in THETA[:5].tolist()) + "\n"
    ik = subprocess.run([sys.executable, "-m", "shoulder_sym", "ik", "--input", "-"],
                        input=text, capture_output=True, text=True, check=True)
    fk = subprocess.run([sys.executable, "-m", "shoulder_sym", "fk", "--input", "-",
                         "--output", "-"], input=ik.stdout, capture_output=True, text=True,
                        check=True)
    theta, status, _ = _read_fk_csv(fk.stdout)
    np.testing.assert_array_equal(theta, s.fk(s.ik(THETA[:5])).theta)
    assert status == ["OK"] * 5 and "5 rows of - -> -: OK 5" in fk.stderr


def test_model_file(capsys, tmp_path):
    """--model ROBOT.json (what calibrate --out writes) on ik and fk, batch and single."""
    model = perturbed(LegModel.paper(), np.random.default_rng(1), 1e-3, 5e-4)
    (tmp_path / "robot.json").write_text(model.to_json() + "\n")
    sh = Shoulder.from_legs(model)
    angles = _csv(tmp_path / "angles.csv", "theta_x,theta_y,theta_z", THETA[:8])
    assert run(capsys, "ik", "--model", tmp_path / "robot.json", "--input", angles,
               "--output", tmp_path / "legs.csv")[0] == 0
    lines = (tmp_path / "legs.csv").read_text().splitlines()[1:]
    rho = np.array([[float(v) for v in line.split(",")] for line in lines])
    np.testing.assert_array_equal(rho, sh.ik(THETA[:8]))
    code, out, _ = run(capsys, "fk", "--model", tmp_path / "robot.json", "--input",
                       tmp_path / "legs.csv")
    theta, status, _ = _read_fk_csv(out)
    np.testing.assert_array_equal(theta, sh.fk(rho).theta)
    np.testing.assert_allclose(theta, THETA[:8], rtol=0, atol=1e-12)
    code, out, _ = run(capsys, "fk", "--model", tmp_path / "robot.json", *rho[0])
    assert code == 0 and "status = OK" in out
    code, _, err = run(capsys, "fk", "--model", tmp_path / "robot.json", "--method",
                       "quasi-closed", *rho[0])
    assert code == 2 and "symmetric model" in err


def test_model_file_on_workspace_maps_and_coefficients(capsys, tmp_path):
    """--model ROBOT.json on workspace (the scan), workspace --map and coefficients: the
    general model's numbers, equal to the library's, and its file in the JSON "model"."""
    import json

    from shoulder_sym.statics.maps import compute_map

    model = perturbed(LegModel.paper(), np.random.default_rng(1), 1e-3, 5e-4)
    path = tmp_path / "robot.json"
    path.write_text(model.to_json() + "\n")
    sh = Shoulder.from_legs(model)
    code, out, _ = run(capsys, "workspace", "--model", path, "--half-range", 20, "--step", 10,
                       "--json", "-")
    data = json.loads(out)
    w = sh.workspace_scan(np.radians(20), np.radians(10))
    assert code == 0 and data["n_poses"] == w.n_poses == 125
    assert data["min_rcond"]["value"] == w.min_rcond
    assert data["model"]["file"] == str(path) and data["model"]["source"] == "model"
    assert data["model"]["legmodel_parameters_m"] == list(model.parameters)
    paper = json.loads(run(capsys, "workspace", "--half-range", 20, "--step", 10,
                           "--json", "-")[1])
    assert paper["min_rcond"]["value"] != w.min_rcond  # the model file is used
    code, out, _ = run(capsys, "workspace", "--map", "capacity", "--model", path,
                       "--half-range", 20, "--step", 10, "--json", "-")
    data = json.loads(out)
    m = compute_map(sh, "capacity", 2, 0.0, np.radians(20), np.radians(10))
    assert code == 0 and data["summary"] == json.loads(json.dumps(m.summary()))
    assert data["model"]["file"] == str(path)
    code, out, _ = run(capsys, "coefficients", "--model", path, "--starts", 4, "--json", "-")
    data = json.loads(out)
    assert code == 0 and data["model"]["file"] == str(path)
    assert list(data["coefficients_m2"].values()) == list(sh.coefficients.as_tuple())
    assert data["identified_geometries"]  # geometries of the nearest A-G
    (tmp_path / "bad.json").write_text("{}")
    code, _, err = run(capsys, "workspace", "--model", tmp_path / "bad.json")
    assert code == 2 and "bad.json" in err


def test_half_range_and_its_old_name(capsys):
    rho = Shoulder.paper(half_range=np.pi / 3).ik([0.7, 0.0, 0.0])
    code, _, err = run(capsys, "fk", *rho, "--half-range", 30)
    assert code == 1 and "OUT_OF_WORKSPACE" in err
    code, out, _ = run(capsys, "fk", *rho, "--workspace", 45)  # deprecated alias
    assert code == 0 and "status = OK" in out
    code, out, _ = run(capsys, "fk", "--help")
    assert "--half-range" in out and "--workspace" not in out


def test_ik_echoes_degrees_as_given(capsys):
    code, out, _ = run(capsys, "ik", "10", "-20", "30.5", "--deg")
    assert code == 0 and out.splitlines()[0] == "theta = 10, -20, 30.5 deg"


def test_fk_csv_is_exact():
    """FKResult.to_csv floats parse back to the same bits (repr)."""
    s = Shoulder.paper()
    res = s.fk(s.ik(THETA))
    buf = io.StringIO()
    res.to_csv(buf)
    theta, _, rest = _read_fk_csv(buf.getvalue())
    assert theta.tobytes() == res.theta.tobytes()
    assert rest[:, 0].tobytes() == res.residual.tobytes()
