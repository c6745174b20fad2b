"""setup.py without a working C compiler: the build goes on without the extension and says
so, with how to get it (pip shows the banner on a terminal, and with -v)."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def test_build_without_a_compiler_says_the_extension_was_skipped(tmp_path):
    env = dict(os.environ, CC="/bin/false")
    env.pop("SHOULDER_SYM_REQUIRE_C", None)
    run = subprocess.run([sys.executable, "setup.py", "-q", "build_ext", "--build-lib",
                          str(tmp_path / "lib"), "--build-temp", str(tmp_path / "tmp")],
                         cwd=ROOT, env=env, capture_output=True, text=True)
    assert run.returncode == 0, run.stderr
    assert "C extension shoulder_sym._ckin was NOT built" in run.stderr
    assert "/bin/false failed" in run.stderr
    assert "install a C compiler" in run.stderr and "pip install" in run.stderr
    assert not list(tmp_path.rglob("_ckin*.so"))
    # SHOULDER_SYM_REQUIRE_C=1 turns the skip into an error (for CI and packagers)
    run = subprocess.run([sys.executable, "setup.py", "-q", "build_ext", "--build-lib",
                          str(tmp_path / "lib"), "--build-temp", str(tmp_path / "tmp")],
                         cwd=ROOT, env=dict(env, SHOULDER_SYM_REQUIRE_C="1"),
                         capture_output=True, text=True)
    assert run.returncode != 0
