"""Baseline FK solvers a user would otherwise pick; benchmarks only, not part of the package.

Every residual comes from the generated inverse kinematics (``shoulder_sym.generated``):
no equation is retyped here.
"""

from __future__ import annotations

import numpy as np
from scipy.optimize import fsolve
from shoulder_sym.generated import kinematics as gen

#: The three legs the textbook-style solve uses (0-based): legs 1, 2, 3, leg 4 ignored.
THREE_LEGS = (0, 1, 2)


def fsolve_three_legs(c: tuple, rho: np.ndarray, theta0, legs=THREE_LEGS,
                      jacobian: bool = True) -> tuple[np.ndarray, np.ndarray]:
    """``scipy.optimize.fsolve`` on three leg equations ik(theta)[legs] = rho[legs].

    What a textbook's MATLAB code does along a trajectory: sample k starts from the solution
    of sample k - 1 (the first from ``theta0``, rad).  ``rho`` (n, 4) in m, ``c`` the eq 8
    coefficients (m^2); ``jacobian`` passes the generated d rho / d theta (the strong
    variant of the baseline; without it fsolve differences numerically).
    Returns theta (n, 3) in rad and whether fsolve reported convergence (n,).
    """
    legs = list(legs)
    theta = np.full((len(rho), 3), np.nan)
    ok = np.zeros(len(rho), dtype=bool)
    x = np.asarray(theta0, dtype=np.float64)
    for k, r in enumerate(np.asarray(rho, dtype=np.float64)):
        target = r[legs]

        def fun(t, target=target):
            return gen.ik(*c, *t)[legs] - target

        def jac(t):
            return gen.ik_jacobian(*c, *t)[legs]

        sol, _, ier, _ = fsolve(fun, x, fprime=jac if jacobian else None, full_output=True,
                                xtol=1e-13)
        theta[k] = sol
        ok[k] = ier == 1
        x = sol
    return theta, ok
