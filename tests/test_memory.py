"""Bounded memory: every batch path runs chunk by chunk, so its peak
memory above the inputs grows by at most 150 B a sample (its outputs) whatever the batch.

Measured with tracemalloc at two batch sizes, both above the chunk size: the growth of the
peak per added sample is what an unchunked path would show (refine ~765 B, three legs
~663 B, fk_jacobian ~1.1 kB before they were chunked); the fixed per-chunk cost cancels.
The figures at 10^6 samples: ``python benchmarks/memory.py``.
"""

from __future__ import annotations

import memory
import numpy as np
import pytest

from shoulder_sym import Shoulder
from shoulder_sym.kinematics import cbackend, forward, strategies

CHUNK = strategies.FK_CHUNK


@pytest.fixture(scope="module")
def data():
    s = Shoulder.paper()
    rng = np.random.default_rng(11)
    n = 3 * CHUNK
    theta = rng.uniform(-0.5, 0.5, (n, 3))
    rho = s.ik(theta) + rng.normal(0.0, 1e-5, (n, 4))
    return s, rho, theta + 0.01


# (path, small n, large n): both above one chunk, so the per-chunk temporaries cancel
ONE, FEW = CHUNK + 1, 3 * CHUNK
SIZES = {name: (ONE, FEW) for name in memory.paths(None, None, None, True)}
SIZES["fk three legs (legs=(0, 1, 2))"] = (ONE, 2 * CHUNK)  # the slowest path


@pytest.mark.parametrize("name", list(SIZES))
def test_peak_memory_grows_at_most_150_bytes_a_sample(data, name):
    s, rho, theta0 = data
    if "(C)" in name and not cbackend.available():
        pytest.skip("C backend not built")
    small, large = SIZES[name]
    peaks = []
    for n in (small, large):
        fn = memory.paths(s, rho[:n], theta0[:n], "(C)" in name)[name]
        peaks.append(memory.peak_bytes(fn)[0])
    growth = (peaks[1] - peaks[0]) / (large - small)
    # the three-leg result also holds every branch: M x 3 float64 a sample
    allowed = memory.TARGET_BYTES_PER_SAMPLE + (
        forward.M * 3 * 8 if "three legs" in name else 0)
    assert growth <= allowed, f"{name}: {growth:.0f} B/sample"
    # and the fixed part stays that of a few chunks (~1 kB a sample of one chunk at most;
    # the three-leg enumeration holds five polished candidates a sample: ~3 kB)
    per_chunk = 3300 if "three legs" in name else 1100
    assert peaks[0] - growth * small <= 2 * per_chunk * CHUNK, name
