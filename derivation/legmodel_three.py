"""The general leg model's Newton step on three legs: the twin of ``fk_three_step_k``
(derivation/three_legs.py, ``step_outputs``) on the general model's own legs
rho_i = |S p_i - a_i| + o_i (derivation/legmodel.py).

One kernel per excluded leg gives the step J3^-1 (rho3 - ik3(theta)), the three used legs'
residuals and the three-leg Cramer-Rao spread sqrt(diag (J3^T J3)^-1), with J3 the general
leg Jacobian's rows of the used legs: the polish of a general model's three-leg seeds
(runtime ``forward.legmodel_step``, C ``general_step`` in src/c/general_three.c), the same
generated operations in numpy and C.
"""

from __future__ import annotations

from functools import cache

from .codegen import FunctionSpec
from .legmodel import MODEL_IN, RHO_IN, ik_expressions, ik_jacobian_expressions
from .symmetric import THETA_IN
from .three_legs import newton_outputs, newton_step_specs


@cache
def legmodel_step_outputs(excluded: int) -> dict:
    """three_legs.newton_outputs of the general model's legs: {"definitions", "step" (rad),
    "residual" (m), "spread" (rad/m)}."""
    return newton_outputs(ik_expressions(), ik_jacobian_expressions(), excluded)


def legmodel_three_specs() -> list[FunctionSpec]:
    """``legmodel_three_step_k`` for k = 0..3 (the excluded leg, 0-based)."""
    out = []
    for k in range(4):
        legs = "".join(str(i + 1) for i in range(4) if i != k)
        step = legmodel_step_outputs(k)
        out.append(FunctionSpec(
            f"legmodel_three_step_{k}", (MODEL_IN, RHO_IN, THETA_IN),
            newton_step_specs(step, legs, "general model"),
            f"One Newton step on legs {legs} (leg {k + 1} unused) of a general leg model and "
            "the three-leg Cramer-Rao spread at theta (derivation/legmodel_three.py).",
            definitions=tuple(step["definitions"]),
        ))
    return out
