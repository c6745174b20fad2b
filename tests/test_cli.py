"""The ``shoulder-sym`` command line: every subcommand, JSON schemas, exit codes.

Round trips through the CLI text are checked to 1e-12 rad (the JSON carries full doubles).
"""

from __future__ import annotations

import json
import math
import subprocess
import sys

import numpy as np
import pytest

from shoulder_sym import Coefficients, Geometry, Shoulder
from shoulder_sym.cli import app as cli

THETA = [0.1, -0.2, 0.15]


def run(capsys, *argv):
    code = cli.main([str(a) for a in argv])
    out, err = capsys.readouterr()
    return code, out, err


def run_json(capsys, tmp_path, *argv):
    path = tmp_path / "out.json"
    code, out, err = run(capsys, *argv, "--json", path)
    return code, json.loads(path.read_text()), out, err


@pytest.mark.parametrize("cmd", [[], ["ik"], ["fk"], ["study"], ["coefficients"],
                                 ["workspace"]])
def test_help(capsys, cmd):
    code, out, _ = run(capsys, *cmd, "--help")
    assert code == 0 and "usage: shoulder-sym" in out


def test_version(capsys):
    code, out, _ = run(capsys, "--version")
    assert code == 0 and "shoulder-sym 0." in out


def test_ik(capsys, tmp_path):
    code, d, out, _ = run_json(capsys, tmp_path, "ik", *THETA)
    assert code == 0 and d["schema"] == "shoulder-sym/ik/1"
    assert set(d) >= {"schema", "version", "model", "theta_rad", "theta_deg", "rho_m"}
    np.testing.assert_array_equal(d["rho_m"], Shoulder.paper().ik(THETA))
    assert "rho_4 = " in out and d["model"]["source"] == "paper"
    code, d2, _, _ = run_json(capsys, tmp_path, "ik", *np.degrees(THETA), "--deg")
    np.testing.assert_allclose(d2["rho_m"], d["rho_m"], rtol=0, atol=1e-15)


def test_ik_model_options(capsys, tmp_path):
    c = Coefficients.paper().as_tuple()
    _, d, _, _ = run_json(capsys, tmp_path, "ik", *THETA, "--coefficients", *c)
    assert d["model"]["source"] == "coefficients"
    np.testing.assert_array_equal(d["rho_m"], Shoulder.paper().ik(THETA))
    g = Geometry(0.09, 0.07, 0.05, 0.03, math.radians(45))
    _, d, _, _ = run_json(capsys, tmp_path, "ik", *THETA, "--geometry", 0.09, 0.07, 0.05,
                          0.03, 45)
    assert d["model"]["geometry"]["alpha_deg"] == pytest.approx(45, abs=1e-12)
    np.testing.assert_allclose(d["rho_m"], Shoulder.from_geometry(g).ik(THETA), rtol=1e-15)


def test_fk_round_trip(capsys, tmp_path):
    rho = Shoulder.paper().ik(THETA)
    for extra in ([], ["--refine"], ["--method", "least-squares"]):
        code, d, out, err = run_json(capsys, tmp_path, "fk", *rho, *extra)
        assert code == 0, err
        assert d["schema"] == "shoulder-sym/fk/1" and d["ok"] is True
        assert d["status"] == 0 and d["status_name"] == "OK"
        np.testing.assert_allclose(d["theta_rad"], THETA, rtol=0, atol=1e-12)
        assert "status = OK" in out and "redundancy" in out and "residual" in out
    code, out, _ = run(capsys, "fk", *rho, "--deg")
    assert code == 0 and "5.72957795" in out  # 0.1 rad in degrees


def test_fk_quasi_closed_exit_codes(capsys, tmp_path):
    """From a close start it solves (exit 0); from home the pose (0.3, 0.2, 0.1) rad stops
    at a local minimum of eq 16 (raw about (-0.12, 0.22, 0.03) rad): NOT_CONVERGED, exit 1."""
    rho = Shoulder.paper().ik(THETA)
    code, d, _, err = run_json(capsys, tmp_path, "fk", *rho, "--method", "quasi-closed",
                               "--theta0", *(t + 0.01 for t in THETA))
    assert code == 0 and d["ok"] is True and d["status_name"] == "OK", err
    np.testing.assert_allclose(d["theta_rad"], THETA, rtol=0, atol=1e-9)
    rho = Shoulder.paper().ik([0.3, 0.2, 0.1])
    code, d, _, err = run_json(capsys, tmp_path, "fk", *rho, "--method", "quasi-closed")
    assert code == 1 and d["ok"] is False and d["status_name"] == "NOT_CONVERGED"
    assert d["theta_rad"] == [None, None, None] and "NOT_CONVERGED" in err
    assert abs(d["raw_theta_rad"][0] - 0.3) > 0.1


def test_fk_not_ok_exits_1(capsys, tmp_path):
    rho = Shoulder.paper().ik(THETA)
    rho[3] += 1e-3  # a faulty fourth leg
    code, d, out, err = run_json(capsys, tmp_path, "fk", *rho)
    assert code == 1 and d["status_name"] == "INCONSISTENT" and d["ok"] is False
    assert d["theta_rad"] == [None, None, None]  # NaN -> null
    assert len(err.strip().splitlines()) == 1 and "INCONSISTENT" in err
    code, _, err = run(capsys, "fk", 0.1, 0.1, 0.1, -0.1)
    assert code == 1 and "NON_POSITIVE" in err


@pytest.mark.parametrize("argv", [
    ["fk", "0.1", "0.1"],
    ["ik", "a", "0", "0"],
    ["ik", "nan", "0", "0"],
    ["nope"],
    [],
    ["study", "--method", "nope"],
    ["study", "--trajectory", "line"],
    ["study", "--noise", "-1"],
    ["fk", "0.1", "0.1", "0.1", "0.1", "--method", "newton"],
    ["fk", "0.1", "0.1", "0.1", "0.1", "--sigma", "0"],
    ["workspace", "--step", "0"],
    ["ik", "0", "0", "0", "--geometry", "1", "2"],
    ["ik", "0", "0", "0", "--geometry", "1", "1", "1", "1", "30", "--coefficients",
     "1", "1", "1", "1", "1", "1", "1"],
])
def test_bad_arguments_exit_2(capsys, argv):
    code, _, err = run(capsys, *argv)
    assert code == 2 and "error" in err


@pytest.mark.parametrize("argv", [
    ["ik", "0", "0", "0", "--geometry", "-0.1", "0.1", "0.1", "0.1", "30"],
    ["ik", "0", "0", "0", "--geometry", "0.1", "0.1", "0.1", "0.1", "95"],
    ["coefficients", "--coefficients", "1", "1", "1", "1", "1", "1", "-1"],
    ["workspace", "--half-range", "90", "--step", "0.5"],
    ["study", "--period", "1e-9"],
])
def test_library_errors_are_one_line_exit_2(capsys, argv):
    code, out, err = run(capsys, *argv)
    assert code == 2
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("shoulder-sym ") and "error:" in lines[0]


def test_coefficients(capsys, tmp_path):
    code, d, out, _ = run_json(capsys, tmp_path, "coefficients", "--starts", 8)
    assert code == 0 and d["schema"] == "shoulder-sym/coefficients/1"
    assert d["coefficients_m2"]["A"] == 0.0268
    geoms = d["identified_geometries"]
    assert geoms and set(geoms[0]) >= {"lb_m", "lp_m", "ld_m", "lk_m", "alpha_deg",
                                       "residual", "coefficients_m2"}
    assert geoms[0]["residual"] < 1e-2 and "residual" in out
    code, d, _, _ = run_json(capsys, tmp_path, "coefficients", "--geometry", 0.09, 0.07,
                             0.05, 0.03, 45)
    want = Geometry(0.09, 0.07, 0.05, 0.03, math.radians(45)).coefficients().as_tuple()
    assert list(d["coefficients_m2"].values()) == list(want)
    assert d["identified_geometries"] is None


def test_workspace(capsys, tmp_path):
    code, d, out, err = run_json(capsys, tmp_path, "workspace", "--half-range", 30,
                                 "--step", 10)
    assert code == 0 and d["schema"] == "shoulder-sym/workspace/1"
    assert d["n_poses"] == 7**3 and "scanning 343 poses" in err
    assert set(d) >= {"min_rcond", "max_cond_j", "min_abs_det", "max_roundtrip_error_rad",
                      "flagged_counts", "flagged_poses_deg", "thresholds"}
    assert len(d["min_rcond"]["pose_deg"]) == 3
    assert d["max_roundtrip_error_rad"]["value"] < 1e-10
    assert "min rcond(J^T J)" in out and "deg" in out


def test_study_json_stdout(capsys):
    code, out, err = run(capsys, "study", "--period", 2, "--method", "closed",
                         "closed+refine", "--no-sweep", "--json", "-")
    assert code == 0
    d = json.loads(out)  # stdout is the JSON only; the report went to stderr
    assert d["schema"] == "shoulder-sym/study/1" and "Table 1" in err
    assert set(d) >= {"model", "trajectory", "noise", "methods", "paper_table1", "sweep",
                      "figures", "fk_sigma_m"}
    assert [m["key"] for m in d["methods"]] == ["closed", "closed+refine"]
    assert d["sweep"] is None and d["trajectory"]["n_samples"] == 6
    assert d["methods"][0]["metrics"]["theta_x"]["max_pe"] <= 1e-12


def test_study_sweep_and_plots(capsys, tmp_path):
    pytest.importorskip("matplotlib")
    code, d, out, err = run_json(capsys, tmp_path, "study", "--period", 2, "--method",
                                 "closed", "quasi-closed-track", "--sweep-sigmas", 1e-5,
                                 "--sweep-slow-samples", 2, "--plot", tmp_path / "figs",
                                 "--trajectory", "cubic", "--noise", 1e-6)
    assert code == 0, err
    assert d["sweep"]["sigmas_m"] == [1e-5] and len(d["figures"]) == 4
    assert d["noise"] == {"sigma_m": 1e-6, "seed": 0}
    for f in d["figures"]:
        assert (tmp_path / "figs").joinpath(f.split("/")[-1]).stat().st_size > 10_000
    assert "[4/4] quasi-closed (tracking from true initial pose)" in err  # progress


def test_study_without_matplotlib(capsys, monkeypatch, tmp_path):
    from shoulder_sym.study import plots

    monkeypatch.setattr(plots, "available", lambda: False)
    code, out, _ = run(capsys, "study", "--period", 5, "--method", "closed", "--no-sweep",
                       "--plot", tmp_path / "figs")
    assert code == 0 and "pip install 'shoulder-sym[plot]'" in out
    assert not (tmp_path / "figs").exists()


def test_interrupt_exits_130(capsys, monkeypatch):
    from shoulder_sym.study import experiment as study

    def boom(*a, **k):
        raise KeyboardInterrupt

    monkeypatch.setattr(study, "run_study", boom)
    code, _, err = run(capsys, "study")
    assert code == 130 and err.strip() == "shoulder-sym: interrupted"


def test_python_m_subprocess():
    r = subprocess.run([sys.executable, "-m", "shoulder_sym", "--help"], capture_output=True,
                       text=True, timeout=60)
    assert r.returncode == 0 and "study" in r.stdout and "workspace" in r.stdout
    r = subprocess.run([sys.executable, "-m", "shoulder_sym", "fk", "1", "2"],
                       capture_output=True, text=True, timeout=60)
    assert r.returncode == 2 and "error" in r.stderr


@pytest.mark.parametrize("extra, needle", [
    (["--plot", "/nonexistent/dir/x.png"], "does not exist"),
    (["--plot", "{tmp}/x.txt"], ".png"),
    (["--slice", "theta_z=1000"], "scanned range"),
    (["--slice", "theta_x=-61"], "scanned range"),
])
def test_workspace_map_bad_plot_path_and_slice_exit_2(capsys, tmp_path, extra, needle):
    pytest.importorskip("matplotlib")
    extra = [a.replace("{tmp}", str(tmp_path)) for a in extra]
    argv = ["workspace", "--map", "cond", "--slice", "theta_z=0", "--step", "20", *extra]
    assert cli.main(argv) == 2
    err = capsys.readouterr().err
    assert needle in err and "Traceback" not in err
    assert not list(tmp_path.iterdir())
