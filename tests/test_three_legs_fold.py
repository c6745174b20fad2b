"""Three-leg FK near a fold of the three legs: two real roots close together, every seed
(theta0 too) polished onto one of them.  Without the local root search
(forward.local_root_hidden, src/c's local_root_hidden) the lone branch found was OK
although the truth is the other root; found by a sweep of 1e5 samples per cell on
simulated built robots (up to 6 OK-but-wrong per 1e5 with theta0 ~ N(truth, 0.02 rad),
up to 25 without theta0, 3 mm robots).  Each case here was OK-but-wrong in numpy and C
before; SINGULAR is due (the three legs cannot tell the two roots apart from theta0)."""

import math

import numpy as np
import pytest

from shoulder_sym import Shoulder, Status
from shoulder_sym.kinematics import cbackend, forward
from shoulder_sym.model.legmodel import LegModel, perturbed

BACKENDS = ["numpy", "c"] if cbackend.available() else ["numpy"]


def robot(error, seed, half=math.pi / 6):
    """Robot 1 of the faults three-leg table: --robot-error error --seed seed."""
    m = perturbed(LegModel.paper(), np.random.default_rng(1000 + seed), error, 1e-3)
    return Shoulder.from_legs(m, half_range=half)


CASES = {
    # 1 mm robot, legs 134, exact legs, theta0 0.009 rad from the truth: Newton from theta0
    # lands on the partner 0.015 rad away
    "exact_theta0": (1e-3, 1, math.pi / 6, (0, 2, 3),
                     [-0.2826627707711087, 0.4782986127798573, -0.12018448638371443],
                     [0.12369702273031259, 0.08351317096932565, 0.06962403209202497,
                      0.11167352858169366],
                     [-0.2918408636685633, 0.47711589790601877, -0.11276755740058356]),
    # 3 mm robot, legs 124, 10 um noise, theta0 0.024 rad off: OK 0.049 rad (z 26) away
    "noisy_theta0": (3e-3, 1, math.pi / 6, (0, 1, 3),
                     [0.15677100585647996, 0.4080690638188502, 0.06732560826922696],
                     [0.11235400452879184, 0.07055994188246639, 0.07931130319113514,
                      0.11348598997770769],
                     [0.18049674270454227, 0.42826306602101827, 0.0506696473731957]),
    # 3 mm robot (seed 2), legs 134, 10 um, no theta0: the one workspace branch found was
    # 0.6 rad (z 1455) from the truth; the missed root is 0.25-0.6 rad from every branch
    "noisy_no_theta0": (3e-3, 2, math.pi / 6, (0, 2, 3),
                        [-0.448767240754647, -0.2905207403699118, 0.26070198927844845],
                        [0.0876333871711594, 0.11804279414423435, 0.09564843559580137,
                         0.07185774608252873], None),
    # 1 mm robot at +-60 deg, legs 124, 10 um, theta0 0.047 rad off (z 41)
    "noisy_theta0_60": (1e-3, 1, math.pi / 3, (0, 1, 3),
                        [0.6645702858869873, 0.6704565812327845, 0.7528970057699182],
                        [0.1257856749480724, 0.07122184338436338, 0.10238575415069838,
                         0.15931167263193838],
                        [0.6802308954956509, 0.6382048798889391, 0.705773407023486]),
}


@pytest.mark.parametrize("name", sorted(CASES))
def test_fold_partner_found_singular(name):
    error, seed, half, legs, truth, rho, theta0 = CASES[name]
    sh = robot(error, seed, half)
    t0 = None if theta0 is None else np.array([theta0])
    for be in BACKENDS:
        res = sh.fk(np.array([rho]), legs=legs, theta0=t0, sigma=1e-5, backend=be)
        assert res.status[0] == Status.SINGULAR, (be, Status(res.status[0]).name)


def test_local_starts_order_and_grid():
    """forward.local_starts: +d then -d along x, y, z, d doubling from THREE_LOCAL_STEP (the
    C loop's order); grid_starts: home then (+-h/2)^3, x slowest."""
    from shoulder_sym.generated import schema

    th = np.array([[0.1, -0.2, 0.3]])
    st = forward.local_starts(th)
    assert st.shape == (1, 6 * schema.THREE_LOCAL_SCALES, 3)
    d = schema.THREE_LOCAL_STEP
    np.testing.assert_array_equal(st[0, 0], th[0] + [d, 0, 0])
    np.testing.assert_array_equal(st[0, 4], th[0] - [0, d, 0])
    np.testing.assert_array_equal(st[0, 6], th[0] + [2 * d, 0, 0])
    g = forward.grid_starts(0.5)
    np.testing.assert_array_equal(g[0], [0, 0, 0])
    np.testing.assert_array_equal(g[1], [-0.25, -0.25, -0.25])
    np.testing.assert_array_equal(g[2], [-0.25, -0.25, 0.25])
    np.testing.assert_array_equal(g[8], [0.25, 0.25, 0.25])
