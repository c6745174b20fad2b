"""`benchmarks/run.py --quick` runs and writes its JSON and markdown (no speed assertions)."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def test_quick_benchmark_writes_results(tmp_path):
    proc = subprocess.run([sys.executable, str(ROOT / "benchmarks" / "run.py"), "--quick",
                           "--out", str(tmp_path)], cwd=ROOT, capture_output=True, text=True,
                          timeout=300)
    assert proc.returncode == 0, proc.stderr
    data = json.loads((tmp_path / "results.json").read_text())
    assert {"schema", "command", "quick", "seed", "machine", "fastest", "rows",
            "targets"} <= data.keys()
    assert data["quick"] is True
    assert {"cpu", "logical_cpus", "python", "numpy", "blas", "c_backend"} <= data["machine"].keys()
    keys = {r["key"] for r in data["rows"]}
    for key in ("fk_closed_numpy_1000", "fk_closed_c_1000", "fk_scalar_numpy", "fk_scalar_c",
                "fk_closed_refine_numpy", "fk_quasi_closed", "fk_least_squares",
                "fk_fsolve_three_legs", "ik_numpy", "jacobian_numpy", "fk_jacobian_numpy",
                "ik_c", "jacobian_c", "fk_jacobian_c", "fk_three_legs_numpy", "fk_three_legs_c",
                "fk_closed_c_1threads_1000", "fk_closed_c_2threads_1000", "fk_scalar_numpy_each",
                "fk_scalar_c_each", "dynamics_forces_numpy", "dynamics_forces_c",
                "dynamics_fk_c", "monitor_healthy_fk", "monitor_healthy_update",
                "monitor_bias_fk", "monitor_bias_update"):
        assert key in keys, key
    for r in data["rows"]:
        assert {"key", "group", "path", "backend", "n", "per", "available"} <= r.keys()
        if r["available"]:
            assert {"median_s", "min_s", "max_s", "ratio"} <= r.keys()
            assert r["min_s"] <= r["median_s"] <= r["max_s"]
        else:
            # the extension is not built, or no C compiler for the ctypes builds and floors
            assert (r["note"] == "C backend not available" or "no C compiler" in r["note"]
                    or r["note"].startswith("build failed")), r["note"]
    numpy_fk = next(r for r in data["rows"] if r["key"] == "fk_closed_numpy_1000")
    assert numpy_fk["error"] < 1e-12 and numpy_fk["ok"] == 1000 and numpy_fk["peak_bytes"] > 0
    assert len(data["targets"]) == 16  # closed form 9, general model 5, monitor, kinetics
    for t in data["targets"]:
        assert {"target", "row", "limit", "value", "pass", "detail"} <= t.keys()
        assert t["row"] in keys
    text = (tmp_path / "RESULTS.md").read_text()
    assert "## Targets" in text and "closed form, batch" in text
    assert "target or peer" in text
