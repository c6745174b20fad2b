"""The README's examples run as written: its ```python blocks in order in one namespace,
its command-line block in bash (-e, pipefail), its C program compiled with the command line
in its own comment and run; the docs' python blocks too; the README stays a front door
(<= 300 lines, links that resolve, no internal tracker references)."""

from __future__ import annotations

import os
import re
import shlex
import subprocess
import sys
from pathlib import Path

import pytest

from tests.cbuild import compiler

ROOT = Path(__file__).resolve().parents[1]
README = (ROOT / "README.md").read_text()


def _blocks(text: str, lang: str) -> list[str]:
    return re.findall(rf"^```{lang}\n(.*?)^```", text, re.S | re.M)


def _section(title: str) -> str:
    start = README.index(f"\n## {title}\n")
    end = README.find("\n## ", start + 1)
    return README[start:end if end >= 0 else None]


def test_python_blocks_run_in_order(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    blocks = _blocks(README, "python")
    assert len(blocks) >= 3
    ns: dict = {"__name__": "__readme__"}
    for k, block in enumerate(blocks):
        exec(compile(block, f"README.md python block {k + 1}", "exec"), ns)
    # what the comments claim
    assert repr(ns["res"]).startswith("FKResult(closed: theta=[0.1, -0.2, 0.3] rad, status=OK")
    assert repr(ns["r"]) == "FKResult(closed: shape=(1000,), OK=999, INCONSISTENT=1)"
    assert ns["model"].fk(ns["rho"]).counts() == {"OK": 100}
    assert (tmp_path / "robot.json").exists() and (tmp_path / "angles.csv").exists()


@pytest.mark.parametrize("page", ["statics.md", "calibration.md"])
def test_docs_python_blocks_run(tmp_path, monkeypatch, page):
    monkeypatch.chdir(tmp_path)
    ns: dict = {"__name__": "__docs__"}
    for k, block in enumerate(_blocks((ROOT / "docs" / page).read_text(), "python")):
        exec(compile(block, f"docs/{page} python block {k + 1}", "exec"), ns)


def test_command_line_block_runs(tmp_path):
    (block,) = _blocks(_section("Command line"), "sh")
    prelude = f'shoulder-sym() {{ {shlex.quote(sys.executable)} -m shoulder_sym "$@"; }}\n'
    r = subprocess.run(["bash", "-e", "-o", "pipefail", "-c", prelude + block], cwd=tmp_path,
                       capture_output=True, text=True, env={**os.environ, "PYTHONPATH": ""})
    assert r.returncode == 0, r.stderr[-2000:]
    solved = (tmp_path / "solved.csv").read_text().splitlines()
    assert solved[0] == "theta_x,theta_y,theta_z,status,residual,redundancy"
    assert [line.split(",")[3] for line in solved[1:]] == ["OK"] * 3
    fk = (tmp_path / "meas_fk.csv").read_text().splitlines()
    assert len(fk) == 201 and all(line.split(",")[3] == "OK" for line in fk[1:])


def test_c_example_compiles_and_runs(tmp_path):
    (code,) = _blocks(_section("C"), "c")
    comment = re.match(r"/\*(.*?)\*/", code, re.S).group(1)
    argv = shlex.split(comment.replace("\\\n *", " "))
    assert argv[0] == "cc" and "app.c" in argv
    (tmp_path / "app.c").write_text(code)
    exe = tmp_path / "app"
    argv = [compiler()] + [str(tmp_path / "app.c") if a == "app.c" else a for a in argv[1:]]
    subprocess.run([*argv, "-o", str(exe)], cwd=ROOT, check=True)
    r = subprocess.run([str(exe)], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    assert r.stdout.startswith("theta = 0.100000000000 -0.200000000000 0.300000000000 rad")


def test_front_door_is_short_and_its_links_resolve():
    assert len(README.splitlines()) <= 300
    for target in re.findall(r"\]\(([^)#]+)(?:#[^)]*)?\)", README):
        assert (ROOT / target).exists(), target
    for page in (ROOT / "docs").glob("*.md"):
        for target in re.findall(r"\]\(([^)#:]+)(?:#[^)]*)?\)", page.read_text()):
            assert (page.parent / target).exists(), (page.name, target)


def test_no_internal_tracker_references():
    pattern = re.compile(r"issue[- ]?[0-9]+|#[0-9]{2}\b", re.I)
    files = [ROOT / "README.md", *(ROOT / "docs").glob("*.md")]
    for folder in ("src", "derivation", "tests", "benchmarks", "generated"):
        files += [p for p in (ROOT / folder).rglob("*")
                  if p.suffix in (".py", ".md", ".c", ".h", ".in") and p.is_file()]
    hits = [f"{p.relative_to(ROOT)}:{n}" for p in files
            for n, line in enumerate(p.read_text(errors="replace").splitlines(), 1)
            if pattern.search(line) and p.name != "test_readme.py"]
    assert not hits, hits
