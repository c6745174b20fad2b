import math
import sys
from pathlib import Path

import numpy as np
import pytest

from shoulder_sym import Coefficients, Geometry, Shoulder

HALF = math.pi / 6
#: The report scripts (memory, statics example) live in benchmarks/, outside the library.
sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))


@pytest.fixture
def rng():
    return np.random.default_rng(20261214)


@pytest.fixture(scope="session")
def paper():
    return Shoulder.paper()


@pytest.fixture(scope="session")
def other_geometry():
    """A geometry unlike the paper's: alpha = 45 deg and different proportions."""
    return Geometry(lb=0.09, lp=0.07, ld=0.05, lk=0.03, alpha=math.radians(45))


@pytest.fixture(scope="session")
def paper_geometry():
    from shoulder_sym import geometry_from_coefficients

    return geometry_from_coefficients(Coefficients.paper())[0][0]


def poses(rng, n, half=HALF):
    return rng.uniform(-half, half, (n, 3))


def pytest_collection_modifyitems(items):
    """Run the slow regeneration check first, so that under ``pytest -n 2`` (``make test``)
    one worker regenerates while the other runs the rest of the suite."""
    items.sort(key=lambda item: item.nodeid.split("::")[0] != "tests/test_generated_current.py")
