"""The generated C (shoulder_sym._ckin) against the numpy module, on seeded random inputs.

Both print the same sympy.cse result with the same operation order and the C is built with
-ffp-contract=off, so IK, both Jacobians, residual and redundancy are bit-identical; FK
angles differ only by numpy's SIMD arctan2 (<= 1 ulp, relative <= 4.5e-16; bound 1e-15).
Statuses are identical.  The three-leg mode takes its seeds' angles with the C library's
atan2 in both and then runs the same generated Newton steps, so it agrees bit for bit too.
"""

from __future__ import annotations

import math
import re
import subprocess
import sys
from importlib import resources

import numpy as np
import pytest
from shoulder_sym.generated import schema

from shoulder_sym import BackendError, FKError, InputError, Shoulder, Status
from shoulder_sym.kinematics import cbackend, forward

N = 100_000
PI3 = math.pi / 3


@pytest.fixture(scope="module")
def wide() -> Shoulder:
    return Shoulder.paper(half_range=PI3)


def _same(a, b) -> bool:
    """Bit-identical, NaN where NaN."""
    return np.array_equal(a, b, equal_nan=True)


def _max_rel(a, b) -> float:
    """max |a - b| / |b| elementwise over finite entries (0 where both are 0)."""
    a, b = np.asarray(a), np.asarray(b)
    m = np.isfinite(a) & np.isfinite(b) & (b != 0)
    assert np.array_equal(a[~m & np.isfinite(b)], b[~m & np.isfinite(b)])
    return float(np.max(np.abs(a[m] - b[m]) / np.abs(b[m]), initial=0.0))


def _poses(rng, n=N, half=PI3):
    return rng.uniform(-half, half, (n, 3))


def _bad_rows(rho: np.ndarray, rng) -> np.ndarray:
    """Rows with NaN, inf, zero, negative, unreachable and inconsistent leg lengths."""
    out = []
    for k in range(4):
        for v in (np.nan, np.inf, -np.inf, 0.0, -0.05):
            r = rho[rng.integers(len(rho))].copy()
            r[k] = v
            out.append(r)
        r = rho[rng.integers(len(rho))].copy()
        r[k] += 0.1  # 10 cm too long: unreachable
        out.append(r)
        r = rho[rng.integers(len(rho))].copy()
        r[k] += 1e-3  # 1 mm sensor fault: inconsistent
        out.append(r)
    return np.array(out)


def test_c_backend_is_built_and_current():
    assert cbackend.available(), "build the C backend: pip install -e . (or make regenerate)"
    lib = cbackend._lib()
    for name in ("DEFAULT_SIGMA", "DEFAULT_FACTOR", "DEFAULT_HALF_RANGE", "WORKSPACE_TOL"):
        assert getattr(lib, name) == getattr(schema, name)


def test_header_status_enum_matches_python():
    text = (resources.files("shoulder_sym.generated") / "shoulder_gen.h").read_text()
    enum = {m[1]: int(m[2]) for m in re.finditer(r"SHOULDER_(\w+) = (-?\d+)", text)}
    # SHOULDER_INVALID_ARGUMENT is in the C enum only: Python raises InputError instead
    assert enum == {s.name: int(s) for s in Status} | {"INVALID_ARGUMENT": -1}
    assert schema.INVALID_ARGUMENT == cbackend._lib().INVALID_ARGUMENT == -1
    assert "INVALID_ARGUMENT" not in Status.__members__
    assert "SHOULDER_INVALID_ARGUMENT" in (Status.__doc__ or "")


def test_ik_and_jacobian_bit_identical():
    rng = np.random.default_rng(401)
    th = _poses(rng)
    s = Shoulder.paper()
    assert _same(s.ik(th, backend="c"), s.ik(th))
    assert _same(s.jacobian(th, backend="c"), s.jacobian(th))
    # broadcasting shapes, non-contiguous and other-dtype input converted once
    th3 = th[:24].reshape(2, 3, 4, 3)
    assert s.ik(th3, backend="c").shape == (2, 3, 4, 4)
    assert s.jacobian(th3, backend="c").shape == (2, 3, 4, 4, 3)
    assert _same(s.ik(th.T.copy().T[::2], backend="c"), s.ik(th[::2]))
    assert _same(s.ik(th.astype(np.float32), backend="c"), s.ik(th.astype(np.float32)))
    assert s.ik([0.0, 0.0, 0.0], backend="c").shape == (4,)


def test_fk_matches_numpy_on_1e5_samples(wide):
    rng = np.random.default_rng(402)
    th = _poses(rng, half=1.05 * PI3)  # 14 % beyond the bound: OUT_OF_WORKSPACE
    rho = wide.ik(th) + rng.normal(0.0, 2e-6, (N, 4))  # noise: some SINGULAR, polished
    rho = np.concatenate([rho, _bad_rows(rho, rng)])
    ref = wide.fk(rho, errors="status")
    out = wide.fk(rho, errors="status", backend="c")
    assert np.array_equal(out.status, ref.status)
    counts = np.bincount(ref.status, minlength=len(Status))
    for code in (Status.OK, Status.NON_FINITE, Status.NON_POSITIVE, Status.UNREACHABLE,
                 Status.SINGULAR, Status.INCONSISTENT, Status.OUT_OF_WORKSPACE):
        assert counts[code] > 0, f"no {code.name} sample exercised"
    valid = np.where(np.isfinite(rho) & (rho > 0), rho, 1.0)
    branch = forward.closed(wide.coefficient_tuple, valid).branch
    assert np.sum((branch == 1) & (ref.status == Status.OK)) > 1000  # the circle branch
    assert np.array_equal(np.isnan(out.theta), np.isnan(ref.theta))
    assert np.all(np.isnan(out.theta[out.status != 0]))
    # the closed form's own answers: 1 ulp (arctan2); polished ones (Gauss-Newton to steps
    # < 1e-13 rad, LAPACK in numpy, Gaussian elimination in C): 1e-12 rad
    polished = ref.ok & np.any(ref.theta != ref.raw_theta, axis=-1)
    assert polished.sum() > 100
    plain = ref.ok & ~polished
    assert _max_rel(out.theta[plain], ref.theta[plain]) <= 1e-15  # measured 2.2e-16
    assert np.max(np.abs(out.theta[polished] - ref.theta[polished])) <= 1e-12
    assert _same(out.residual[plain], ref.residual[plain])
    assert _same(out.redundancy[plain], ref.redundancy[plain])
    assert np.array_equal(np.isnan(out.residual), np.isnan(ref.residual))
    both = np.isfinite(ref.residual)
    assert np.max(np.abs(out.residual[both] - ref.residual[both])) <= 1e-15
    assert np.max(np.abs(out.redundancy[both] - ref.redundancy[both])) <= 1e-15
    assert _same(out.detectable[plain], ref.detectable[plain])
    assert _max_rel(out.detectable[polished], ref.detectable[polished]) <= 1e-9
    good = np.all(np.isfinite(rho) & (rho > 0), axis=-1)
    assert _max_rel(out.raw_theta[good], ref.raw_theta[good]) <= 1e-15
    assert np.all(np.isnan(out.raw_theta[~good]))


def test_fk_defaults_and_sigma_factor(wide):
    rng = np.random.default_rng(403)
    rho = wide.ik(_poses(rng, 20_000)) + rng.normal(0.0, 1e-5, (20_000, 4))
    s6 = Shoulder.paper()
    for shoulder, kw in ((s6, {}), (wide, {"sigma": 3e-6, "factor": 4.0})):
        ref = shoulder.fk(rho, errors="status", **kw)
        out = shoulder.fk(rho, errors="status", backend="c", **kw)
        assert np.array_equal(out.status, ref.status)
        assert len(set(ref.status.tolist())) >= 3
        plain = ref.ok & np.all(ref.theta == ref.raw_theta, axis=-1)
        assert _max_rel(out.theta[plain], ref.theta[plain]) <= 1e-15
        assert np.max(np.abs(out.theta[ref.ok] - ref.theta[ref.ok])) <= 1e-12  # polished


def test_fk_jacobian_bit_identical(wide):
    rng = np.random.default_rng(404)
    rho = wide.ik(_poses(rng))
    out = wide.fk_jacobian(rho, backend="c")
    assert _same(out, wide.fk_jacobian(rho))
    jac, status = cbackend.fk_jacobian(wide.coefficient_tuple, np.array([[np.nan, 0.1, 0.1, 0.1],
                                                          [-0.1, 0.1, 0.1, 0.1]]))
    assert status.tolist() == [Status.NON_FINITE, Status.NON_POSITIVE]
    assert np.all(np.isnan(jac))


def test_scalar_fk_raises_like_numpy():
    s = Shoulder.paper()
    rho = s.ik([0.1, -0.2, 0.3])
    res = s.fk(rho, backend="c")
    assert res.theta.shape == (3,) and res.status.shape == ()
    assert np.allclose(res.theta, [0.1, -0.2, 0.3], rtol=0, atol=1e-14)
    bad = rho.copy()
    bad[2] = np.nan
    with pytest.raises(FKError) as c_err:
        s.fk(bad, backend="c")
    with pytest.raises(FKError) as np_err:
        s.fk(bad)
    assert str(c_err.value) == str(np_err.value)
    assert c_err.value.status == Status.NON_FINITE
    out = cbackend.fk_scalar(s.coefficient_tuple, rho, schema.DEFAULT_SIGMA,
                             schema.DEFAULT_FACTOR, s.half_range)
    assert len(out) == 13 and out[12] == 0  # the 12 fields of shoulder_fk_result, status
    assert out[0:3] == tuple(res.theta) and out[3:6] == tuple(res.raw_theta)
    assert out[6:8] == (res.residual, res.redundancy) and out[8:12] == tuple(res.detectable)
    c = s.coefficient_tuple
    assert cbackend.fk_scalar(c, bad, 1e-5, 6.0, s.half_range)[12] == Status.NON_FINITE
    buf = np.zeros(12)
    assert cbackend.fk_into(c, rho, 1e-5, 6.0, s.half_range, buf) == 0
    assert tuple(buf) == out[:12]
    with pytest.raises(ValueError, match="12"):
        cbackend.fk_into(c, rho, 1e-5, 6.0, s.half_range, np.zeros(11))
    with pytest.raises(TypeError):
        cbackend.fk_into(c, rho, 1e-5, 6.0, s.half_range, np.zeros(12, dtype=np.float32))


def test_backend_argument_errors():
    s = Shoulder.paper()
    rho = s.ik([0.0, 0.0, 0.0])
    with pytest.raises(InputError, match="backend"):
        s.fk(rho, backend="fortran")
    with pytest.raises(InputError, match="backend"):
        s.ik([0.0, 0.0, 0.0], backend="C")
    with pytest.raises(InputError, match="method='closed'"):
        s.fk(rho, method="least-squares", backend="c")
    with pytest.raises(InputError, match="refine=False"):
        s.fk(rho, refine=True, backend="c")
    with pytest.raises(InputError, match="excluded"):
        cbackend.fk_three(s.coefficient_tuple, rho, 4, np.zeros(3), 1e-5, 6.0, s.half_range)


def test_missing_extension_raises_backend_error(monkeypatch):
    monkeypatch.setattr(cbackend, "_ckin", None)
    s = Shoulder.paper()
    with pytest.raises(BackendError, match="pip install -e"):
        s.fk(s.ik([0.0, 0.0, 0.0]), backend="c")
    assert not cbackend.available()
    assert s.fk(s.ik([0.0, 0.0, 0.0])).ok  # numpy keeps working


def test_stale_extension_is_detected(monkeypatch):
    class Stale:
        SOURCE_SHA256 = "0" * 64

    monkeypatch.setattr(cbackend, "_ckin", Stale)
    monkeypatch.setitem(cbackend._state, "checked", False)
    with pytest.raises(BackendError, match="older"):
        cbackend.ik((1.0,) * 7, np.zeros(3))


def test_buffer_validation_in_the_extension():
    lib = cbackend._lib()
    c = Shoulder.paper().coefficient_tuple
    th = np.zeros((5, 3))
    with pytest.raises(ValueError, match="rho must hold 20"):
        lib.ik(c, th, np.empty((4, 4)))
    with pytest.raises(TypeError, match="float64"):
        lib.ik(c, th.astype(np.float32), np.empty((5, 4)))
    with pytest.raises(ValueError, match="contiguous"):
        lib.ik(c, th, np.empty((4, 5)).T)
    with pytest.raises(TypeError, match="7 floats"):
        lib.ik(c[:6], th, np.empty((5, 4)))


THREE_NAMES = ("THREE_MAX_ITER", "THREE_MAX_STEP", "THREE_STEP_TOL", "THREE_THETA0_TOL",
               "THREE_SAME_TOL", "THREE_RESIDUAL_TOL", "THREE_MARGIN", "THREE_SEARCH_ITER",
               "THREE_SEARCH_LAMBDA", "THREE_SEARCH_STEP_TOL")


@pytest.mark.parametrize("sigma, half, guess", [
    (0.0, 0.5, "uniform"), (1e-5, 0.5, "uniform"), (0.0, PI3, "uniform"),
    (1e-4, 0.5, "normal"), (1e-5, 0.5, "none"), (1e-4, 0.5, "tol"), (1e-4, 0.5, "none")])
def test_fk_three_matches_numpy(sigma, half, guess):
    """The same seeds (libm atan2 in both), the same generated Newton steps and the same
    rule: statuses identical, angles and residuals equal (measured: bit for bit; bound
    1e-12 rad), with theta0 off by uniform(+-0.05) or N(0, 0.02) rad, without theta0 (the
    workspace rule and its workspace search; at sigma = 100 um checked with that sigma, so
    the search's noise bound decides samples) and with a caller's theta0_tol."""
    for name in THREE_NAMES:  # the C header takes these from derivation/schema.py too
        assert getattr(forward, name) == getattr(schema, name), name
    s = Shoulder.paper(half_range=max(half, math.pi / 6))
    rng = np.random.default_rng(405)
    n = 20_000 if guess == "uniform" else 5_000
    th = rng.uniform(-half, half, (n, 3))
    t0 = th + (rng.normal(0.0, 0.02, (n, 3)) if guess == "normal"
               else rng.uniform(-0.05, 0.05, (n, 3)))
    t0 = None if guess == "none" else t0
    tol = 0.03 if guess == "tol" else None
    rho = s.ik(th) + rng.normal(0.0, sigma, (n, 4))
    rho[::997, 1] = np.nan
    rho[5::1009, 2] = -0.1
    check = 1e-4 if (guess, sigma) == ("none", 1e-4) else schema.DEFAULT_SIGMA
    for excluded in range(4):
        legs = tuple(k for k in range(4) if k != excluded)
        ref = s.fk(rho, legs=legs, theta0=t0, errors="status", theta0_tol=tol, sigma=check)
        out = cbackend.fk_three(s.coefficient_tuple, rho, excluded, t0, check,
                                schema.DEFAULT_FACTOR, s.half_range, tol)
        assert np.array_equal(out.status, ref.status)
        ok = ref.status == Status.OK
        assert np.mean(ok) > {"uniform": 0.8, "normal": 0.75, "tol": 0.15}.get(guess, 0.3)
        assert np.max(np.abs(out.theta[ok] - ref.theta[ok])) <= 1e-12
        assert np.all(np.isnan(out.theta[~ok]))
        assert np.array_equal(np.isnan(out.residual), np.isnan(ref.residual))
        both = np.isfinite(ref.residual)
        assert np.max(np.abs(out.residual[both] - ref.residual[both])) <= 1e-14


def test_fk_three_ignores_the_dead_sensor_like_numpy():
    s = Shoulder.paper()
    th = np.array([[0.1, -0.1, 0.2], [0.05, 0.2, -0.1]])
    rho = s.ik(th)
    rho[0, 2] = np.nan
    rho[1, 2] = -1.0
    out = cbackend.fk_three(s.coefficient_tuple, rho, 2, th + 1e-3, schema.DEFAULT_SIGMA,
                            schema.DEFAULT_FACTOR, s.half_range)
    ref = s.fk(rho, legs=(0, 1, 3), theta0=th + 1e-3)
    assert out.status.tolist() == ref.status.tolist() == [Status.OK, Status.OK]
    assert np.max(np.abs(out.theta - th)) <= 1e-12


@pytest.mark.parametrize("bad", [{"sigma": np.nan}, {"sigma": True}, {"factor": 0.0},
                                 {"factor": -1.0}, {"half_range": np.nan},
                                 {"half_range": np.inf}])
def test_invalid_check_arguments(bad):
    """cbackend raises InputError naming the argument; the extension itself (no Python
    checks) gives every sample SHOULDER_INVALID_ARGUMENT with NaN outputs and counts n."""
    s = Shoulder.paper()
    c = s.coefficient_tuple
    rho = s.ik(np.array([[0.1, 0.0, 0.0], [0.9, 0.0, 0.0], [0.0, 0.2, -0.1]]))
    args = {"sigma": 1e-5, "factor": 6.0, "half_range": s.half_range} | bad
    name = next(iter(bad))
    with pytest.raises(InputError, match=name):
        cbackend.fk(c, rho, **args)
    with pytest.raises(InputError, match=name):
        cbackend.fk_three(c, rho, 0, np.zeros(3), **args)
    if isinstance(bad[name], bool):
        return
    lib = cbackend._lib()
    theta = np.zeros((3, 3))
    res, red, st = np.zeros(3), np.zeros(3), np.zeros(3, dtype=np.intc)
    full = np.zeros((3, 12))  # the fields of shoulder_fk_result
    assert lib.fk(c, rho, args["sigma"], args["factor"], args["half_range"], full, st) == 3
    assert st.tolist() == [schema.INVALID_ARGUMENT] * 3
    assert np.isnan(full).all()
    assert lib.fk_three(c, rho, 1, np.zeros((3, 3)), 0.05, args["sigma"], args["factor"],
                        args["half_range"], theta, res, red, st) == 3
    assert st.tolist() == [schema.INVALID_ARGUMENT] * 3 and np.isnan(theta).all()
    out = cbackend.fk_scalar(c, rho[1], args["sigma"], args["factor"], args["half_range"])
    assert out[12] == schema.INVALID_ARGUMENT and all(math.isnan(v) for v in out[:12])


def test_fk_three_warm_start_in_place_through_the_binding():
    """theta0 and theta the same array: the C API reads each warm start before writing."""
    s = Shoulder.paper()
    c = s.coefficient_tuple
    rng = np.random.default_rng(407)
    th = rng.uniform(-0.4, 0.4, (200, 3))
    rho = s.ik(th)
    t0 = th + 0.01
    ref = cbackend.fk_three(c, rho, 3, t0, 1e-5, 6.0, s.half_range)
    buf = t0.copy()
    res, red, st = np.empty(200), np.empty(200), np.empty(200, dtype=np.intc)
    bad = cbackend._lib().fk_three(c, rho, 3, buf, schema.THREE_THETA0_TOL, 1e-5, 6.0,
                                   s.half_range, buf, res, red, st)
    assert bad == ref.bad < 100
    assert st.tolist() == ref.status.tolist()
    np.testing.assert_array_equal(buf, ref.theta)


def test_missing_extension_message_names_what_is_missing(tmp_path):
    """With the compiled file hidden (a fresh interpreter whose import system finds no
    shoulder_sym._ckin, as after an install without a C compiler), backend='c' says the
    extension was not built and how to build it, and nothing about circular imports."""
    script = (
        "import sys\n"
        "class Hide:\n"
        "    def find_spec(self, name, path=None, target=None):\n"
        "        if name == 'shoulder_sym._ckin':\n"
        "            raise ModuleNotFoundError(\"No module named 'shoulder_sym._ckin'\", "
        "name=name)\n"
        "sys.meta_path.insert(0, Hide())\n"
        "from shoulder_sym import BackendError, Shoulder\n"
        "s = Shoulder.paper()\n"
        "try:\n"
        "    s.fk(s.ik([0.0, 0.0, 0.0]), backend='c')\n"
        "except BackendError as e:\n"
        "    print(e)\n")
    out = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True,
                         check=True).stdout
    assert "no compiled shoulder_sym._ckin" in out and "C compiler" in out
    assert "pip install" in out and "circular" not in out
