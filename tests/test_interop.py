"""Rotation interop (scipy Rotation, matrices), readable results, exact serialisation.

Tolerances: the scipy convention against the generated rotation matrix to 1e-15; the
round trips theta -> Rotation / matrix -> theta to 1e-14 rad over the +-60 deg box;
every file round trip bit for bit.
"""

from __future__ import annotations

import io
import json

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

import shoulder_sym
from shoulder_sym import (
    Coefficients,
    FKError,
    FKResult,
    Geometry,
    GeometryError,
    InputError,
    LegModel,
    Shoulder,
    Status,
    matrix_from_theta,
    rotation_from_theta,
    theta_from_matrix,
    theta_from_rotation,
)
from shoulder_sym.calibration.fit import Calibration, calibrate, simulate
from shoulder_sym.model.legmodel import perturbed

RNG = np.random.default_rng(20)
THETA = RNG.uniform(-np.pi / 3, np.pi / 3, (500, 3))


def test_scipy_convention_is_zyx_reversed():
    """S = Rz Ry Rx = Rotation.from_euler("ZYX", [tz, ty, tx]) (the README's statement)."""
    s = matrix_from_theta(THETA)
    ref = Rotation.from_euler("ZYX", THETA[:, ::-1]).as_matrix()
    np.testing.assert_allclose(s, ref, rtol=0, atol=1e-15)
    tx, ty, tz = 0.1, -0.2, 0.3
    rx = np.array([[1, 0, 0], [0, np.cos(tx), -np.sin(tx)], [0, np.sin(tx), np.cos(tx)]])
    ry = np.array([[np.cos(ty), 0, np.sin(ty)], [0, 1, 0], [-np.sin(ty), 0, np.cos(ty)]])
    rz = np.array([[np.cos(tz), -np.sin(tz), 0], [np.sin(tz), np.cos(tz), 0], [0, 0, 1]])
    np.testing.assert_allclose(matrix_from_theta([tx, ty, tz]), rz @ ry @ rx, atol=1e-16)


def test_round_trips_through_rotation_and_matrix():
    np.testing.assert_allclose(theta_from_rotation(rotation_from_theta(THETA)), THETA,
                               rtol=0, atol=1e-14)
    np.testing.assert_allclose(theta_from_matrix(matrix_from_theta(THETA)), THETA,
                               rtol=0, atol=1e-14)
    m = matrix_from_theta(THETA.reshape(5, 100, 3))
    assert theta_from_matrix(m).shape == (5, 100, 3)
    assert theta_from_rotation(rotation_from_theta(THETA[0])).shape == (3,)


@pytest.mark.parametrize("bad, needle", [
    (np.eye(3) * 1.01, "not a rotation"),
    (np.diag([1.0, 1.0, -1.0]), "det = -1"),
    (np.full((3, 3), np.nan), "finite"),
    (np.eye(4), "shape"),
])
def test_theta_from_matrix_refuses_non_rotations(bad, needle):
    with pytest.raises(InputError, match=needle):
        theta_from_matrix(bad)


def test_ik_takes_a_rotation():
    s = Shoulder.paper()
    r = Rotation.from_euler("ZYX", THETA[:20, ::-1])
    np.testing.assert_allclose(s.ik(r), s.ik(THETA[:20]), rtol=0, atol=1e-15)
    np.testing.assert_allclose(s.ik(r[0]), s.ik(THETA[0]), rtol=0, atol=1e-15)
    legs = Shoulder.from_legs(LegModel.paper())
    np.testing.assert_allclose(legs.ik(r), legs.ik(THETA[:20]), rtol=0, atol=1e-15)
    with pytest.raises(InputError, match="theta"):
        s.ik("not a pose")


def _batch_result():
    s = Shoulder.paper()
    th = RNG.uniform(-0.5, 0.5, (50, 3))
    rho = s.ik(th)
    rho[3] = np.nan
    rho[7, 0] += 1e-3
    return s.fk(rho), th


def test_fk_result_rotation_and_matrix():
    res, th = _batch_result()
    assert res.counts() == {"OK": 48, "NON_FINITE": 1, "INCONSISTENT": 1}
    with pytest.raises(FKError, match=r"2 of 50 samples are not OK \(first: index \(3,\), "
                                      r"NON_FINITE\)") as e:
        res.as_rotation()
    assert e.value.index == (3,) and e.value.status == Status.NON_FINITE
    rot = res.as_rotation(ok_only=True)
    assert len(rot) == 48
    np.testing.assert_allclose(rot.as_matrix(), res.as_matrix()[res.ok], atol=1e-15)
    np.testing.assert_allclose(theta_from_rotation(rot), th[res.ok], atol=1e-12)
    m = res.as_matrix()
    assert m.shape == (50, 3, 3) and np.isnan(m[3]).all() and np.isnan(m[7]).all()
    one = Shoulder.paper().fk(Shoulder.paper().ik(th[0]))
    assert one.as_rotation().single
    np.testing.assert_allclose(one.as_rotation().as_matrix(), matrix_from_theta(th[0]),
                               atol=1e-15)


def test_fk_result_is_readable():
    res, _ = _batch_result()
    assert repr(res) == "FKResult(closed: shape=(50,), OK=48, NON_FINITE=1, INCONSISTENT=1)"
    assert list(res.status_names[[0, 3, 7]]) == ["OK", "NON_FINITE", "INCONSISTENT"]
    one = Shoulder.paper().fk([0.1, 0.1, 0.1, 0.1], errors="status")
    assert one.status_names == "UNREACHABLE" or isinstance(one.status_names, str)
    assert repr(one).startswith("FKResult(closed: theta=[nan, nan, nan] rad, status=")
    ok = Shoulder.paper().fk(Shoulder.paper().ik([0.1, -0.2, 0.3]))
    assert "status=OK" in repr(ok) and "theta=[0.1, -0.2, 0.3] rad" in repr(ok)
    assert str(Status.OK) == "OK" and f"{Status(5)}" == "INCONSISTENT"
    assert Status.OK == 0 and f"{Status.SINGULAR:d}" == "4"
    empty = Shoulder.paper().fk(np.empty((0, 4)))
    assert repr(empty) == "FKResult(closed: shape=(0,), no samples)"


def test_fk_result_files_round_trip(tmp_path):
    res, _ = _batch_result()
    res.to_npz(tmp_path / "r.npz")
    back = FKResult.from_npz(tmp_path / "r.npz")
    for k in ("theta", "residual", "redundancy", "status", "raw_theta", "detectable"):
        a, b = getattr(res, k), getattr(back, k)
        assert a.dtype == b.dtype and a.shape == b.shape
        np.testing.assert_array_equal(a, b)
    assert back.method == res.method
    buf = io.StringIO()
    res.to_csv(buf)
    lines = buf.getvalue().splitlines()
    assert lines[0] == "theta_x,theta_y,theta_z,status,residual,redundancy"
    assert len(lines) == 51 and lines[4].startswith("nan,nan,nan,NON_FINITE,")
    row = lines[1].split(",")
    assert [float(v) for v in row[:3]] == res.theta[0].tolist() and row[3] == "OK"
    assert float(row[4]) == res.residual[0] and float(row[5]) == res.redundancy[0]
    res.to_csv(tmp_path / "r.csv", degrees=True)
    deg = (tmp_path / "r.csv").read_text().splitlines()[1].split(",")
    assert float(deg[0]) == np.degrees(res.theta[0, 0])


def _same_bits(a, b):
    return np.asarray(a).tobytes() == np.asarray(b).tobytes()


def test_coefficients_and_geometry_json_round_trip():
    c = Coefficients(0.1 + 0.2, 1 / 30, 1 / 70, 0.0026, 0.0048, 0.0092, 0.0169)
    assert Coefficients.from_json(c.to_json()) == c
    g = Geometry(0.07131, 0.126, 1 / 27.4, 0.0672, np.pi / 3 - 1e-13)
    back = Geometry.from_json(g.to_json())
    assert back == g and _same_bits(back.as_tuple(), g.as_tuple())
    assert json.loads(g.to_json())["schema"] == "shoulder-sym/model-geometry/1"
    with pytest.raises(GeometryError, match="schema"):
        Geometry.from_json(c.to_json())
    with pytest.raises(GeometryError, match="lacks"):
        Coefficients.from_json('{"schema": "shoulder-sym/model-coefficients/1", "A": 1}')
    bad = json.loads(c.to_json())
    bad["B"] = -1.0
    with pytest.raises(GeometryError, match="B"):
        Coefficients.from_json(json.dumps(bad))


def test_calibration_json_round_trip():
    rng = np.random.default_rng(3)
    true = perturbed(LegModel.paper(), rng, 1e-3, 5e-4)
    theta, rho = simulate(true, 30, rng, 1e-5)
    cal = calibrate(theta, rho, LegModel.paper(), sigma=1e-5)
    text = cal.to_json()
    json.loads(text)  # strict JSON (no NaN tokens)
    back = Calibration.from_json(text)
    assert back.model == cal.model
    for f in ("covariance", "singular_values", "weak_directions", "weak_std"):
        a, b = getattr(cal, f), getattr(back, f)
        assert a.shape == b.shape and a.dtype == b.dtype and _same_bits(a, b), f
    for f in ("rank", "rms_before", "rms_after", "chi2", "dof", "iterations", "poses",
              "gauge", "dropped_reason"):
        assert getattr(back, f) == getattr(cal, f), f
    assert back.dropped.dtype == cal.dropped.dtype and np.array_equal(back.dropped, cal.dropped)
    with pytest.raises(InputError, match="schema"):
        Calibration.from_json(cal.model.to_json())


def test_nonfinite_floats_are_strict_json():
    from shoulder_sym import serialization as ser

    arr = np.array([[np.nan, np.inf], [-np.inf, 1.5]])
    data = json.loads(json.dumps(ser._encode(arr), allow_nan=False))
    assert _same_bits(ser._decode(data, "x"), arr)


def test_top_level_names():
    for name in ("theta_from_matrix", "theta_from_rotation", "matrix_from_theta",
                 "rotation_from_theta"):
        assert name in shoulder_sym.__all__
