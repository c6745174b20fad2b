"""Review of the one-Shoulder change: inputs that must give the same clear InputError on
the symmetric (eq 8) and on a general LegModel Shoulder."""

from __future__ import annotations

import numpy as np
import pytest

from shoulder_sym import InputError, LegModel, Shoulder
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
