"""The general-model FK kernels (derivation/general_fk.py): SymPy oracle vs the generated
numpy, the body-rate Jacobian vs finite differences, the Cayley update, the leg check vs
legmodel_leg_check, and convergence to 1e-13 rad on simulated built robots."""

import math

import numpy as np
import pytest
from shoulder_sym.generated import kinematics as gen

from shoulder_sym.model.legmodel import LegModel, perturbed

HALF = math.pi / 6


@pytest.fixture(scope="module")
def robot():
    return perturbed(LegModel.paper(), np.random.default_rng(31), 1e-3, 1e-3)


def _params(model):
    return tuple(model.parameters.tolist())


def _ik(P, th):
    return np.asarray(gen.legmodel_ik(*P, *th.T)).reshape(-1, 4)


def _rot(th):
    return np.stack(gen.general_fk_rotation(*th.T), axis=-1).reshape(-1, 3, 3)


def _steps(P, rho, S, k):
    kst = gen.general_fk_step_constants(*P)
    cols = tuple(np.ascontiguousarray(rho.T))
    for _ in range(k):
        S = gen.general_fk_step(*kst, *cols, *S)
    return S


def _check(P, rho, S):
    return gen.general_fk_check(*gen.general_fk_check_constants(*P),
                                *np.ascontiguousarray(rho.T), *S)


def _seed(P, rho):
    return gen.general_fk_seed(*gen.general_fk_seed_constants(*P), *np.ascontiguousarray(rho.T))


@pytest.fixture(scope="module")
def oracle(robot):
    """Each kernel's outputs at 40 digits (derivation chains evaluated by mpmath) for six
    seeded samples of the 1 mm robot: (rho (6, 4), S (6, 9) inputs of step / check, want
    per kernel)."""
    mpmath = pytest.importorskip("mpmath")
    from derivation import general_fk as dg
    from derivation import legmodel as dl
    from derivation.model import rho as rho_symbols
    from derivation.three_legs import _mp

    P = _params(robot)
    rng = np.random.default_rng(32)
    th = rng.uniform(-HALF, HALF, (6, 3))
    rho = _ik(P, th) + rng.normal(0, 1e-5, (6, 4))
    S = np.stack(gen.general_fk_rotation(*(th + 1e-3).T), axis=-1)

    def chain(definitions, exprs, values):
        env = dict(values)
        with mpmath.workdps(40):
            for sym, expr in definitions:
                env[sym] = _mp(expr, env)
            return [float(_mp(e, env)) for e in exprs]

    seed, step, check = dg.seed_outputs(), dg.step_outputs(), dg.check_outputs()
    want = {"seed": [], "step": [], "check": []}
    for r, s in zip(rho, S, strict=True):
        vals = {sym: mpmath.mpf(v) for sym, v in zip(dl.PARAMETERS, P, strict=True)}
        vals.update({sym: mpmath.mpf(float(v)) for sym, v in zip(rho_symbols, r, strict=True)})
        want["seed"].append(chain(seed["definitions"], seed["rotation"], vals))
        vals.update({sym: mpmath.mpf(float(v)) for sym, v in zip(dg.ROT, s, strict=True)})
        want["step"].append(chain(step["definitions"], step["rotation"], vals))
        want["check"].append(chain(check["definitions"],
                                   (*check["step"], check["residual"], check["redundancy"],
                                    *check["null"], check["mirror_bound"], *check["rotation"]),
                                   vals))
    return rho, S, {k: np.array(v) for k, v in want.items()}


def test_kernels_match_the_sympy_oracle(robot, oracle):
    rho, S, want = oracle
    P = _params(robot)
    seed = np.stack(_seed(P, rho)[:9], axis=-1)
    assert np.max(np.abs(seed - want["seed"])) <= 1e-14
    step = np.stack(_steps(P, rho, tuple(S.T), 1), axis=-1)
    assert np.max(np.abs(step - want["step"])) <= 1e-14
    c = _check(P, rho, tuple(S.T))
    got = np.column_stack([c.step, c.residual, c.redundancy, c.null, c.mirror_bound,
                           *c[-9:]])
    tol = 1e-12 * np.abs(want["check"]) + 1e-16
    assert np.all(np.abs(got - want["check"]) <= tol)


def test_body_rate_jacobian_and_cayley_update(robot):
    """The step is (J^T J)^-1 J^T r with J = d rho / dw, dS = S [w]x: checked by finite
    differences of legmodel_ik along S expm([w]x) (a solve against the FD Jacobian),
    and the Cayley update keeps S orthonormal."""
    from scipy.linalg import expm

    P = _params(robot)
    rng = np.random.default_rng(33)
    th = rng.uniform(-HALF, HALF, (5, 3))
    rho = _ik(P, th + rng.normal(0, 2e-3, (5, 3)))
    base, plat, off = np.array(P[:12]).reshape(4, 3), np.array(P[12:24]).reshape(4, 3), \
        np.array(P[24:])

    def legs(R):
        return np.linalg.norm(plat @ R.T - base, axis=1) + off

    for t, r in zip(th, rho, strict=True):
        S = _rot(t[None])[0]
        h = 1e-7

        J = np.empty((4, 3))
        for j, e in enumerate(np.eye(3)):
            wx = np.array([[0, -e[2], e[1]], [e[2], 0, -e[0]], [-e[1], e[0], 0]])
            J[:, j] = (legs(S @ expm(h * wx)) - legs(S @ expm(-h * wx))) / (2 * h)
        w_fd = np.linalg.solve(J.T @ J, J.T @ (r - legs(S)))
        c = _check(P, r[None], tuple(S.ravel()[:, None]))
        assert np.max(np.abs(c.step[0] - w_fd)) <= 1e-7 * max(1.0, np.max(np.abs(w_fd)))
        Sn = np.array([v[0] for v in c[-9:]]).reshape(3, 3)
        assert np.max(np.abs(Sn @ Sn.T - np.eye(3))) <= 1e-15
        # Cayley R(w) = S^T Sn agrees with expm([w]x) to third order
        w = c.step[0]
        wx = np.array([[0, -w[2], w[1]], [w[2], 0, -w[0]], [-w[1], w[0], 0]])
        assert np.max(np.abs(S.T @ Sn - expm(wx))) <= np.linalg.norm(w) ** 3 + 1e-15


def test_leg_check_matches_legmodel_leg_check(robot):
    P = _params(robot)
    rng = np.random.default_rng(34)
    th = rng.uniform(-HALF, HALF, (200, 3))
    rho = _ik(P, th) + rng.normal(0, 1e-5, (200, 4))
    S = gen.general_fk_rotation(*th.T)
    c = _check(P, rho, S)
    lc = gen.legmodel_leg_check(*P, *rho.T, *th.T)
    assert np.max(np.abs(c.residual - lc.residual)) <= 1e-16
    assert np.max(np.abs(c.redundancy - lc.redundancy)) <= 1e-16
    assert np.max(np.abs(c.null - lc.null)) <= 1e-12
    # the mirror bound is a lower bound of the mirror's squared leg gap
    mirror = _ik(P, th * [-1, -1, 1])
    gap2 = np.sum((rho - mirror) ** 2, axis=-1)
    assert np.all(c.mirror_bound <= gap2 * (1 + 1e-9)) and np.all(c.mirror_bound > 0.2 * gap2)


def test_symmetric_model_seed_is_exact():
    """For a symmetric model the model difference is zero: the seed is the closed form."""
    model = LegModel.paper()
    P = _params(model)
    rng = np.random.default_rng(35)
    th = rng.uniform(-HALF, HALF, (500, 3))
    rho = _ik(P, th)
    S = np.stack(_seed(P, rho)[:9], axis=-1)
    assert np.max(np.abs(S - np.stack(gen.general_fk_rotation(*th.T), axis=-1))) <= 1e-13


@pytest.mark.parametrize("attach, k", [(1e-4, 2), (1e-3, 3), (3e-3, 4)])
def test_correction_and_steps_converge_to_1e13(attach, k):
    """Built robots (attachments N(0, attach^2), offsets N(0, 1 mm^2)), exact legs in
    +-30 deg: the corrected seed is better than the plain closed form, and k steps reach
    1e-13 rad with the check's next step below 1e-10 rad."""
    rng = np.random.default_rng(36)
    model = perturbed(LegModel.paper(), rng, attach, 1e-3)
    P = _params(model)
    th = rng.uniform(-HALF, HALF, (3000, 3))
    rho = _ik(P, th)
    c = model.nearest_coefficients().as_tuple()
    plain = np.arctan2(*np.asarray(gen.fk_fast(*gen.fk_fast_constants(*c),
                                                 *(rho - model.offset).T)[:2]))
    seed = _seed(P, rho)
    S = seed[:9]
    first = np.arctan2(*_check(P, rho, S)[1:3])
    assert np.median(np.abs(first - th)) < 0.2 * np.median(np.abs(plain - th))
    chk = _check(P, rho, _steps(P, rho, S, k))
    theta = np.arctan2(chk.atan2_y, chk.atan2_x)
    assert np.max(np.abs(chk.step)) <= 1e-10
    assert np.max(np.abs(theta - th)) <= 1e-13
