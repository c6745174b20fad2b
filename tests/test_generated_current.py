"""generated/ is exactly what the derivation writes (SymForce-style check).

Regenerates into a temporary folder under PYTHONHASHSEED=1 (``make regenerate`` uses 0, so
this also catches output that depends on the hash seed) and fails with a unified diff of
every file that differs; the fix is ``make regenerate``.  About 30 s: it runs first (see
conftest.py) so that ``pytest -n 2`` overlaps it with the rest of the suite.
"""

from __future__ import annotations

import difflib
import os
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
GENERATED = ROOT / "generated"


def _files(folder: Path) -> dict[str, str]:
    return {p.name: p.read_text(encoding="utf-8") for p in sorted(folder.iterdir())
            if p.is_file() and p.suffix in (".py", ".md", ".c", ".h")}


def test_generated_is_current(tmp_path):
    env = dict(os.environ, PYTHONHASHSEED="1")
    proc = subprocess.run([sys.executable, "-m", "derivation.generate", str(tmp_path)],
                          cwd=ROOT, env=env, capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr
    want, have = _files(tmp_path), _files(GENERATED)
    assert sorted(have) == sorted(want), "generated/ holds other files than the derivation writes"
    diff = []
    for name in sorted(want):
        if have[name] != want[name]:
            diff += difflib.unified_diff(have[name].splitlines(True), want[name].splitlines(True),
                                         f"generated/{name}", f"regenerated/{name}", n=2)
    assert not diff, ("generated/ is stale; run `make regenerate`:\n"
                      + "".join(diff[:200]))
