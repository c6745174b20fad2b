"""Review of the one-Shoulder change: inputs that must give the same clear InputError on
the symmetric (eq 8) and on a general LegModel Shoulder."""

from __future__ import annotations

import numpy as np
import pytest

from shoulder_sym import InputError, LegModel, Shoulder, Status
from shoulder_sym.model.legmodel import perturbed


@pytest.fixture(scope="module", params=["symmetric", "general"])
def shoulder(request):
    if request.param == "symmetric":
        return Shoulder.paper()
    return Shoulder(perturbed(LegModel.paper(), np.random.default_rng(31), 1e-3, 1e-3))


@pytest.mark.parametrize("backend", ["numpy", "c"])
@pytest.mark.parametrize("bad", [np.nan, np.inf])
def test_fk_jacobian_refuses_non_finite_rho_on_both_models(shoulder, backend, bad):
    """fk_jacobian validates rho as finite on both models (the general one returned NaN)."""
    rho = shoulder.ik(np.zeros(3))
    rho[2] = bad
    with pytest.raises(InputError, match="rho must be finite"):
        shoulder.fk_jacobian(rho, backend=backend)
    with pytest.raises(InputError, match="rho must be finite"):
        shoulder.fk_jacobian(np.stack([shoulder.ik(np.zeros(3)), rho]), backend=backend)


@pytest.mark.parametrize("call", [
    lambda s: s.stiffness(np.zeros(3), [[1e6, 1e6, 1e6, 1e6], [1e6]]),
    lambda s: s.torque_capacity(np.zeros(3), ([[-1.0] * 4, [-1.0]], 1.0)),
    lambda s: s.leg_forces(np.zeros(3), np.ones(3), limits=(-1.0, [[1.0] * 4, [1.0]])),
], ids=["leg_stiffness", "capacity limits", "leg_forces limits"])
def test_ragged_per_leg_arguments_give_input_error(shoulder, call):
    """A ragged per-leg argument is an InputError naming it (was numpy's ValueError)."""
    with pytest.raises(InputError, match="leg_stiffness|limits f_m"):
        call(shoulder)


@pytest.fixture(scope="module")
def general():
    return Shoulder(perturbed(LegModel.paper(), np.random.default_rng(32), 3e-3, 1e-3))


def test_general_fk_jacobian_is_nan_where_fk_finds_no_pose(general):
    """Where fk has no pose (here UNREACHABLE: legs 10x too long) the row is NaN; elsewhere
    fk_jacobian is the left inverse of the leg Jacobian (1e-12)."""
    th = np.random.default_rng(33).uniform(-0.5, 0.5, (20, 3))
    rho = general.ik(th)
    rho[::4] *= 10.0
    for backend in ("numpy", "c"):
        fj = general.fk_jacobian(rho, backend=backend)
        assert np.all(np.isnan(fj[::4]))
        good = np.ones(20, bool)
        good[::4] = False
        np.testing.assert_allclose(fj[good] @ general.jacobian(th[good]), np.broadcast_to(
            np.eye(3), (good.sum(), 3, 3)), rtol=0, atol=1e-12)


@pytest.mark.parametrize("backend", ["numpy", "c"])
def test_out_of_workspace_follows_the_declared_half_range(shoulder, backend):
    """A Shoulder declared with half_range=0.3 rad flags a pose at 0.4 rad (both models)."""
    s = Shoulder(shoulder.model, half_range=0.3)
    th = np.array([[0.0, 0.0, 0.0], [0.4, 0.0, 0.0], [0.0, -0.29, 0.1]])
    res = s.fk(s.ik(th), errors="status", backend=backend)
    assert res.status.tolist() == [Status.OK, Status.OUT_OF_WORKSPACE, Status.OK]
    np.testing.assert_allclose(res.raw_theta, th, rtol=0, atol=1e-12)


def test_crlb_is_sigma2_inverse_fisher_of_the_euler_jacobian(shoulder):
    th = np.random.default_rng(34).uniform(-0.5, 0.5, (50, 3))
    J = shoulder.jacobian(th)
    expected = 4e-10 * np.linalg.inv(np.swapaxes(J, -1, -2) @ J)
    np.testing.assert_allclose(shoulder.crlb(th, 2e-5), expected, rtol=1e-10, atol=0)


def test_workspace_scan_of_a_general_model_uses_the_offset_free_seed():
    """Pure sensor offsets change no pose: the scan of a LegModel with 2 mm offsets equals
    the scan of the same legs without them (det M of the seed's closed form on rho - o)."""
    x = LegModel.paper().parameters.copy()
    x[24:] = 0.0
    plain = Shoulder(LegModel.from_parameters(x))
    x[24:] = 2e-3
    offset = Shoulder(LegModel.from_parameters(x))
    a = plain.workspace_scan(half_range=0.4, step=0.1)
    b = offset.workspace_scan(half_range=0.4, step=0.1)
    assert a.min_abs_det == pytest.approx(b.min_abs_det, rel=1e-9)
    assert a.min_rcond == pytest.approx(b.min_rcond, rel=1e-9)
    assert b.max_roundtrip_error < 1e-12
