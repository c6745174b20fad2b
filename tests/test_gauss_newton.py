"""The fused polish kernels: gauss_newton_step and leg_check_jacobian (derivation/functions.py).

gauss_newton_step is one Gauss-Newton step on the four legs, the 3x3 normal equations in
closed form; leg_check_jacobian is leg_check and ik_jacobian at one pose from one set of
sin/cos.  Checked against a SymPy substitution oracle solved in 40-digit arithmetic, finite
differences, the separate kernels they replace, and their C twins (compiled here).
"""

import ctypes
import math
from pathlib import Path

import numpy as np
import pytest
from shoulder_sym.generated import kinematics as gen

from shoulder_sym import Coefficients, Shoulder
from shoulder_sym.kinematics import forward

from .cbuild import shared_library
from .conftest import poses

ROOT = Path(__file__).resolve().parents[1]
C = Coefficients.paper().as_tuple()


def _near_poses(rng, n, spread):
    """(truth, start, rho): poses, starts off by up to ``spread`` rad, noisy legs."""
    th = poses(rng, n)
    start = th + rng.uniform(-spread, spread, th.shape)
    rho = Shoulder.paper().ik(th) + rng.normal(0.0, 1e-5, (n, 4))
    return th, start, rho


def _step(rho, theta):
    return gen.gauss_newton_step(*C, *rho.T, *theta.T)


def test_step_against_sympy_oracle(rng):
    """The closed-form step = the solution of J^T J s = J^T (rho - ik), with ik and J the
    derived expressions substituted and the system solved at 40 digits (mpmath)."""
    sp = pytest.importorskip("sympy")
    mpmath = pytest.importorskip("mpmath")
    from derivation import model
    from derivation.functions import ik_expressions, ik_jacobian_expressions

    syms = [*model.COEFFICIENT_SYMBOLS, *model.THETA]
    f_ik = sp.lambdify(syms, list(ik_expressions()), "mpmath")
    f_jac = sp.lambdify(syms, list(ik_jacobian_expressions()), "mpmath")
    _, start, rho = _near_poses(rng, 40, 0.05)
    got = _step(rho, start)
    with mpmath.workdps(40):
        for k in range(start.shape[0]):
            args = [mpmath.mpf(v) for v in (*C, *start[k])]
            J = mpmath.matrix(4, 3)
            for i, v in enumerate(f_jac(*args)):
                J[i // 3, i % 3] = v
            r = mpmath.matrix([mpmath.mpf(float(rho[k, i])) - v
                               for i, v in enumerate(f_ik(*args))])
            want = mpmath.lu_solve(J.T * J, J.T * r)
            want = np.array([float(want[i]) for i in range(3)])
            # measured 2.3e-14 (LAPACK's solve of the same normal equations: 4.0e-14)
            assert np.max(np.abs(got[k] - want)) <= 1e-13 * np.max(np.abs(want))


def test_step_is_the_least_squares_step_of_finite_differences(rng):
    """A step built from central differences of ik (no derived Jacobian) agrees."""
    _, start, rho = _near_poses(rng, 200, 0.02)
    h = 1e-6
    J = np.stack([(forward.ik(C, start + h * e) - forward.ik(C, start - h * e)) / (2 * h)
                  for e in np.eye(3)], axis=-1)
    r = rho - forward.ik(C, start)
    want = np.stack([np.linalg.lstsq(J[k], r[k], rcond=None)[0] for k in range(len(r))])
    got = _step(rho, start)
    assert np.max(np.abs(got - want)) <= 1e-8 * np.max(np.abs(want))


def test_refine_reaches_the_exact_pose_and_the_noisy_optimum(rng):
    """From 0.05 rad off: exact legs give the pose to 1e-13 rad; noisy legs a pose where
    J^T r = 0 (the maximum-likelihood pose, the normal equations' fixed point)."""
    th, start, rho = _near_poses(rng, 500, 0.05)
    exact = Shoulder.paper().ik(th)
    got, conv = forward.refine(C, exact, start)
    assert conv.all() and np.max(np.abs(got - th)) <= 1e-13
    got, conv = forward.refine(C, rho, start)
    assert conv.all()
    J = forward.ik_jacobian(C, got)
    grad = np.einsum("nij,ni->nj", J, rho - forward.ik(C, got))
    assert np.max(np.abs(grad)) <= 2e-17  # |J| ~ 0.1 m/rad, rho - ik rounds to ~3e-17 m
    assert np.max(np.abs(_step(rho, got))) < forward.REFINE_STEP_TOL


def test_leg_check_jacobian_is_leg_check_and_ik_jacobian(rng):
    _, th, rho = _near_poses(rng, 2000, 0.001)
    got = forward.leg_check_jacobian(C, rho, th)
    lc = forward.leg_check(C, rho, th)
    # rho - ik(theta) of ~0.15 m legs rounds to ~ulp(0.15) = 2.8e-17 m in either kernel
    np.testing.assert_allclose(got.residual, lc.residual, rtol=1e-12, atol=1e-16)
    np.testing.assert_allclose(got.redundancy, lc.redundancy, rtol=1e-12, atol=1e-16)
    np.testing.assert_allclose(got.null, lc.null, rtol=1e-13, atol=1e-15)
    # entries ~0.05 m/rad, one CSE or another: ulps of the largest terms (measured 1.3e-17)
    np.testing.assert_allclose(got.jacobian, forward.ik_jacobian(C, th), rtol=1e-14,
                               atol=1e-16)
    # and the Jacobian against central differences of ik
    h = 1e-6
    fd = np.stack([(forward.ik(C, th + h * e) - forward.ik(C, th - h * e)) / (2 * h)
                   for e in np.eye(3)], axis=-1)
    np.testing.assert_allclose(got.jacobian, fd, rtol=0, atol=1e-9)


class _Coefficients(ctypes.Structure):
    _fields_ = [(name, ctypes.c_double) for name in "ABCDEFG"]


@pytest.fixture(scope="module")
def libgen(tmp_path_factory):
    """generated/shoulder_gen.c compiled on its own (flags as setup.py), via ctypes."""
    out = tmp_path_factory.mktemp("gen") / "libshoulder_gen.so"
    return shared_library(out, {"gen": (ROOT / "generated" / "shoulder_gen.c", [])})


def test_c_kernels_bit_identical_to_numpy(libgen, rng):
    _, th, rho = _near_poses(rng, 300, 0.02)
    c = _Coefficients(*C)
    d3, d4, d12 = ctypes.c_double * 3, ctypes.c_double * 4, ctypes.c_double * 12
    step = _step(rho, th)
    lc = forward.leg_check_jacobian(C, rho, th)
    for k in range(th.shape[0]):
        out = d3()
        libgen.shoulder_gen_gauss_newton_step(ctypes.byref(c), d4(*rho[k]), d3(*th[k]), out)
        assert list(out) == step[k].tolist()
        res, red, null, jac = ctypes.c_double(), ctypes.c_double(), d4(), d12()
        libgen.shoulder_gen_leg_check_jacobian(ctypes.byref(c), d4(*rho[k]), d3(*th[k]),
                                               ctypes.byref(res), ctypes.byref(red), null, jac)
        assert (res.value, red.value) == (lc.residual[k], lc.redundancy[k])
        assert list(null) == lc.null[k].tolist()
        assert list(jac) == lc.jacobian[k].ravel().tolist()


def test_each_alternative_alone_is_fk_alternatives_row(rng):
    """fk_alternative_k (one row's CSE, what the screen needs) = row k of fk_alternatives to
    rounding (measured 4.4e-16 rad), NaN where the row misses the circle, both branches."""
    th = poses(rng, 20000, half=math.pi / 3)
    rho = Shoulder.paper().ik(th) + rng.normal(0.0, 1e-5, (20000, 4))
    with np.errstate(all="ignore"):
        both = gen.fk_alternatives(*C, *rho.T)
        branch = forward.closed(C, rho).branch
        assert 0 < np.sum(branch == 1) < rho.shape[0]  # the circle branch is exercised
        for k, alone in enumerate((gen.fk_alternative_0, gen.fk_alternative_1)):
            got = alone(*C, *rho.T)
            want = both[:, k]
            assert np.array_equal(np.isnan(got), np.isnan(want))
            ok = np.isfinite(want)
            assert ok.mean() > 0.5
            assert np.max(np.abs(got[ok] - want[ok])) <= 4 * np.finfo(float).eps
