"""The mechanism figure (shoulder_sym.model.drawing) and ``shoulder-sym draw``."""

import math

import numpy as np
import pytest

from shoulder_sym import InputError
from shoulder_sym.cli.app import main
from shoulder_sym.model.legmodel import LegModel, perturbed


def test_mechanism_points_are_the_legs(rng):
    """The drawn legs join a_i to S p_i and their colour value is the reading:
    |S p_i - a_i| + o_i equals the generated legmodel_ik (1e-15 m), S orthonormal."""
    from shoulder_sym.model.drawing import mechanism_points

    model = perturbed(LegModel.paper(), rng, 1e-3, 5e-4)
    for th in rng.uniform(-0.5, 0.5, (10, 3)):
        g = mechanism_points(model, th)
        S = g["rotation"]
        assert np.max(np.abs(S @ S.T - np.eye(3))) <= 1e-15
        np.testing.assert_allclose(g["moving"], model.platform @ S.T, rtol=0, atol=1e-15)
        length = np.linalg.norm(g["moving"] - g["base"], axis=1) + model.offset
        np.testing.assert_allclose(g["legs"], length, rtol=0, atol=1e-15)
    with pytest.raises(InputError, match="one pose"):
        mechanism_points(model, np.zeros((2, 3)))


def test_mechanism_figure_written(tmp_path, rng):
    pytest.importorskip("matplotlib")
    from shoulder_sym.model import drawing

    model = perturbed(LegModel.paper(), rng, 1e-3, 5e-4)
    th = np.radians([10.0, -15.0, 20.0])
    p = drawing.plot_mechanism([("paper", LegModel.paper()), ("calibrated", model)], th,
                               tmp_path / "fig" / "mechanism.png", exaggerate=10)
    data = p.read_bytes()
    assert len(data) > 10_000 and data[:8] == b"\x89PNG\r\n\x1a\n"
    d = drawing.differences(LegModel.paper(), model, th)
    assert 0 < d["base_m"] < 0.01 and d["legs_m"].shape == (4,)
    with pytest.raises(InputError, match="exaggerate"):
        drawing.plot_mechanism([("m", model)], th, tmp_path / "x.png", exaggerate=0.5)


def test_cli_draw(tmp_path, capsys, rng):
    pytest.importorskip("matplotlib")
    robot = tmp_path / "robot.json"
    model = perturbed(LegModel.paper(), rng, 1e-3, 5e-4)
    robot.write_text(model.to_json())
    png = tmp_path / "draw.png"
    assert main(["draw", "--model", str(robot), "--pose", "10", "-15", "20",
                 "--exaggerate", "5", "--out", str(png)]) == 0
    text = capsys.readouterr().out
    assert "pose theta = (10, -15, 20) deg" in text and f"wrote {png}" in text
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    legs = [float(v) for v in text.split("rho_1..rho_4: ")[1].split(" m")[0].split(", ")]
    from shoulder_sym.model.drawing import mechanism_points

    ref = mechanism_points(model, np.radians([10.0, -15.0, 20.0]))["legs"]
    assert np.allclose(legs, ref, atol=1e-6)
    assert main(["draw", "--reference", "none", "--out", str(tmp_path / "one.png")]) == 0
    capsys.readouterr()
    assert main(["draw", "--model", str(tmp_path / "missing.json"), "--out",
                 str(png)]) == 2
    assert "--model" in capsys.readouterr().err
    assert main(["draw", "--pose", "1", "2", "--out", str(png)]) == 2
    assert math.isfinite(legs[0])


def test_cli_draw_colour_by_force(tmp_path, capsys, rng):
    """draw --color force: the legs' forces at the pose for --torque and --preload, printed
    and in the JSON, equal Shoulder.leg_forces of the model; the torque options without
    --color force, and forces of the wrong shape, are refused."""
    pytest.importorskip("matplotlib")
    import json

    from shoulder_sym import Shoulder
    from shoulder_sym.model import drawing

    robot = tmp_path / "robot.json"
    model = perturbed(LegModel.paper(), rng, 1e-3, 5e-4)
    robot.write_text(model.to_json())
    png = tmp_path / "force.png"
    assert main(["draw", "--model", str(robot), "--pose", "10", "-15", "20", "--color",
                 "force", "--torque", "10", "-5", "2", "--preload", "50", "--out", str(png),
                 "--json", str(tmp_path / "d.json")]) == 0
    text = capsys.readouterr().out
    th = np.radians([10.0, -15.0, 20.0])
    want = Shoulder.from_legs(model).leg_forces(th, [10.0, -5.0, 2.0], preload=50.0).forces
    data = json.loads((tmp_path / "d.json").read_text())
    np.testing.assert_array_equal(data["forces_n"], want)
    assert data["color"] == "force" and data["torque_nm"] == [10.0, -5.0, 2.0]
    assert "leg forces f_1..f_4 (torque 10, -5, 2 N m, preload 50 N)" in text
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    # a preload alone moves every force along the null direction
    from shoulder_sym.cli.draw import leg_forces

    f0 = leg_forces(model, th, [0.0, 0.0, 0.0], 0.0)
    f1 = leg_forces(model, th, [0.0, 0.0, 0.0], 50.0)
    np.testing.assert_allclose(f0, 0.0, atol=1e-9)
    np.testing.assert_allclose(np.abs(f1), 50.0 * np.abs(Shoulder.from_legs(model)
                                                         .null_direction(th)), rtol=1e-9)
    assert main(["draw", "--torque", "1", "0", "0", "--out", str(png)]) == 2
    assert "--color force" in capsys.readouterr().err
    with pytest.raises(InputError, match="one \\(4,\\) array per model"):
        drawing.plot_mechanism([("m", model)], th, tmp_path / "x.png", forces=[np.zeros(3)])
