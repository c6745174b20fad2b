"""Forward kinematics: closed form, the paper's quasi-closed method, least squares, refine."""

import math

import numpy as np
import pytest

from shoulder_sym import FKError, InputError, Shoulder, Status
from shoulder_sym.study.trajectory import default_trajectory

from .conftest import poses


def test_closed_form_round_trip_in_the_paper_workspace(paper, rng):
    th = poses(rng, 100_000)
    res = paper.fk(paper.ik(th))
    assert np.all(res.status == Status.OK)
    assert np.max(np.abs(res.theta - th)) <= 1e-12
    assert np.max(res.residual) <= 1e-12
    assert np.max(np.abs(res.redundancy)) <= 1e-12


def test_closed_form_round_trip_to_pi_over_3(rng):
    """Beyond the paper's workspace the 2x2 of eq 14 nearly vanishes at a few poses; the
    circle branch keeps exact data exact there (measured max error ~2e-13 rad)."""
    wide = Shoulder.paper(half_range=math.pi / 3)
    th = poses(rng, 100_000, half=math.pi / 3)
    res = wide.fk(wide.ik(th), sigma=1e-9)
    ok = res.status == Status.OK
    assert ok.mean() > 0.999
    assert np.max(np.abs(res.theta[ok] - th[ok])) <= 1e-10
    # the samples that are not ok are ambiguous-branch ones, never a wrong pose
    assert set(np.unique(res.status[~ok])) <= {Status.SINGULAR}
    assert np.all(np.isnan(res.theta[~ok]))


def test_near_singular_2x2_pose_is_handled(rng):
    """theta ~ (16.7, -20.2, 56.4) deg: det M ~ 5e-3 there (issue 3), four legs still fine."""
    wide = Shoulder.paper(half_range=math.pi / 3)
    th = np.radians([16.7, -20.2, 56.4])
    res = wide.fk(wide.ik(th), sigma=1e-9)
    assert res.status == Status.OK
    assert np.max(np.abs(res.theta - th)) <= 1e-10
    # with noise the answer is not amplified: error stays at the CRLB scale
    noisy = wide.ik(th) + rng.normal(0, 1e-6, (200, 4))
    r2 = wide.fk(noisy, sigma=1e-6, refine=True)
    bound = math.sqrt(np.max(np.diag(wide.crlb(th, 1e-6))))
    assert np.max(np.abs(r2.theta[r2.ok] - th)) <= 6 * bound


def test_other_geometry(rng, other_geometry):
    s = Shoulder.from_geometry(other_geometry)
    th = poses(rng, 20_000)
    res = s.fk(s.ik(th))
    assert np.all(res.ok)
    assert np.max(np.abs(res.theta - th)) <= 1e-12


def test_scalar_input_gives_scalar_fields(paper):
    th = np.array([0.1, -0.2, 0.3])
    res = paper.fk(paper.ik(th))
    assert res.theta.shape == (3,) and res.status.shape == () and res.residual.shape == ()
    assert bool(res.ok)


def test_batch_shape_is_kept(paper, rng):
    th = poses(rng, 12).reshape(3, 4, 3)
    res = paper.fk(paper.ik(th))
    assert res.theta.shape == (3, 4, 3) and res.status.shape == (3, 4)


def test_bad_samples_get_status_not_exceptions(paper):
    good = paper.ik([0.1, 0.1, 0.1])
    rho = np.array([good, [np.nan, 0.1, 0.1, 0.1], [0.1, -0.2, 0.1, 0.1], [1.0, 1.0, 1.0, 0.01],
                    good + [1e-3, 0, 0, 0], paper.ik([0.6, 0.0, 0.0])])
    res = paper.fk(rho)
    assert res.status.tolist() == [Status.OK, Status.NON_FINITE, Status.NON_POSITIVE,
                                   Status.UNREACHABLE, Status.INCONSISTENT,
                                   Status.OUT_OF_WORKSPACE]
    assert np.all(np.isnan(res.theta[1:]))
    assert np.all(np.isfinite(res.raw_theta[[0, 4, 5]]))
    with pytest.raises(FKError) as e:
        paper.fk(rho, errors="raise")
    assert e.value.index == (1,) and e.value.status == Status.NON_FINITE
    assert "NON_FINITE" in str(e.value)
    with pytest.raises(FKError, match="INCONSISTENT"):
        paper.fk(rho[4])  # a scalar call raises by default


@pytest.mark.parametrize("kw, words", [
    ({"method": "newton"}, "method must be one of"),
    ({"sigma": -1}, "sigma"),
    ({"errors": "ignore"}, "errors"),
    ({"legs": (0, 0, 1)}, "three distinct"),
])
def test_bad_arguments_are_named(paper, kw, words):
    with pytest.raises(InputError, match=words):
        paper.fk([0.2, 0.2, 0.2, 0.2], **kw)


def test_least_squares_from_home_converges(paper, rng):
    th = poses(rng, 50)
    res = paper.fk(paper.ik(th), method="least-squares")
    assert np.all(res.ok)
    assert np.max(np.abs(res.theta - th)) <= 1e-9


def test_quasi_closed_tracks_a_trajectory_from_the_true_start(paper):
    traj = default_trajectory(period=0.05)
    th = traj.theta
    res = paper.fk(paper.ik(th), method="quasi-closed", theta0=th[0], track=True)
    assert np.all(np.isfinite(res.raw_theta))
    assert np.mean(res.ok) > 0.5
    # where it reports ok, it is right
    assert np.max(np.abs(res.theta[res.ok] - th[res.ok])) <= 1e-6


def test_quasi_closed_depends_on_the_initial_guess(paper):
    """Documented failure of the paper's method: from a poor initial guess SLSQP stops at a
    constrained local minimum of eq 16 (not a solution); the status says NOT_CONVERGED,
    raw_theta keeps it (measured: from home the pose (0.3, 0.2, 0.1) rad comes back as
    about (-0.12, 0.22, 0.03), legs off by 1.1 cm)."""
    th = np.array([0.3, 0.2, 0.1])
    rho = paper.ik(th)
    good = paper.fk(rho, method="quasi-closed", theta0=th + 0.01)
    assert good.ok and np.max(np.abs(good.theta - th)) <= 1e-6
    bad = paper.fk(rho, method="quasi-closed", theta0=[0.0, 0.0, 0.0], errors="status")
    assert np.max(np.abs(bad.raw_theta - th)) > 0.1  # the wrong solution
    assert not bad.ok and np.all(np.isnan(bad.theta))  # ... is never reported as ok
    assert bad.status == Status.NOT_CONVERGED  # a solver failure, not a faulty sensor


def test_fk_jacobian_is_a_left_inverse_and_matches_differences(paper, rng):
    th = poses(rng, 300)
    rho = paper.ik(th)
    Jf = paper.fk_jacobian(rho)
    assert Jf.shape == (300, 3, 4)
    np.testing.assert_allclose(Jf @ paper.jacobian(th), np.broadcast_to(np.eye(3), (300, 3, 3)),
                               atol=1e-10, rtol=0)
    h = 1e-7
    fd = np.stack([(paper.fk(rho + h * e).raw_theta - paper.fk(rho - h * e).raw_theta) / (2 * h)
                   for e in np.eye(4)], axis=-1)
    np.testing.assert_allclose(Jf, fd, rtol=1e-6, atol=1e-6)


def test_fk_jacobian_against_a_high_precision_oracle(rng):
    """The un-CSE'd SymPy closed form evaluated in 40-digit mpmath, differentiated by central
    differences with h = 1e-15 (truncation ~1e-30): an oracle independent of the codegen."""
    sp = pytest.importorskip("sympy")
    import mpmath

    from derivation import model
    from derivation.functions import fk_closed_outputs

    paper = Shoulder.paper()
    lam = sp.lambdify([model.COEFFICIENT_SYMBOLS, model.rho], list(fk_closed_outputs()["theta"]),
                      "mpmath")
    c = [mpmath.mpf(str(v)) for v in paper.coefficients.as_tuple()]
    rho = paper.ik(poses(rng, 5))
    got = paper.fk_jacobian(rho)
    h = mpmath.mpf("1e-15")
    with mpmath.workdps(40):
        for k, r in enumerate(rho):
            base = [mpmath.mpf(float(v)) for v in r]
            for j in range(4):
                up, dn = list(base), list(base)
                up[j] += h
                dn[j] -= h
                col = [(a - b) / (2 * h) for a, b in zip(lam(c, up), lam(c, dn), strict=True)]
                np.testing.assert_allclose(got[k, :, j], [float(v) for v in col], rtol=1e-12,
                                           atol=1e-12)


def test_refine_reaches_the_cramer_rao_bound(paper, rng):
    sigma = 1e-5
    th = poses(rng, 10_000)
    rho = paper.ik(th) + rng.normal(0, sigma, (10_000, 4))
    closed = paper.fk(rho, sigma=sigma)
    refined = paper.fk(rho, sigma=sigma, refine=True)
    assert refined.ok.mean() > 0.999
    ok = refined.ok & closed.ok
    rmse_ref = np.sqrt(np.mean((refined.theta[ok] - th[ok]) ** 2, axis=0))
    rmse_cl = np.sqrt(np.mean((closed.theta[ok] - th[ok]) ** 2, axis=0))
    bound = np.sqrt(np.mean(np.diagonal(paper.crlb(th[ok], sigma), axis1=-2, axis2=-1), axis=0))
    np.testing.assert_allclose(rmse_ref, bound, rtol=0.05)
    assert np.all(rmse_ref <= rmse_cl * (1 + 1e-3))
    # ordinary noise is not flagged as inconsistent
    assert np.mean(closed.status == Status.INCONSISTENT) < 1e-3


def test_a_biased_leg_is_flagged(paper, rng):
    th = poses(rng, 2000)
    rho = paper.ik(th) + rng.normal(0, 1e-5, (2000, 4))
    rho[:, 2] += 20 * 1e-5  # 20 sigma bias on leg 3
    res = paper.fk(rho, sigma=1e-5)
    assert np.mean(res.status == Status.INCONSISTENT) > 0.5


def test_workspace_scan(paper):
    sc = paper.workspace_scan(half_range=math.pi / 6, step=math.radians(5))
    assert sc.max_cond_j < 3  # four legs stay well conditioned in the paper's workspace
    assert sc.min_abs_det > 1.0
    assert sc.max_roundtrip_error < 1e-12
    assert sc.flagged["rcond"].shape == (0, 3)
    wide = paper.workspace_scan(half_range=math.pi / 3, step=math.radians(6))
    assert wide.min_abs_det < sc.min_abs_det
    assert wide.max_roundtrip_error < 1e-9
