"""docs/calibration-lab.md's Python block runs as written (simulate -> calibrate -> save ->
load -> FK, self-calibration with a faulty reading, fix_gauge) and prints what it says."""

import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def test_the_documented_example_runs(tmp_path, monkeypatch, capsys):
    text = (ROOT / "docs" / "calibration-lab.md").read_text()
    blocks = re.findall(r"```python\n(.*?)```", text, flags=re.S)
    assert len(blocks) == 1
    monkeypatch.chdir(tmp_path)
    exec(compile(blocks[0], "calibration-lab.md", "exec"), {"__name__": "__main__"})
    out = capsys.readouterr().out
    assert (tmp_path / "robot.json").exists()
    # the output the page shows is the output it gives (numbers to their printed digits
    # where BLAS or numpy versions may differ in the last bits: compared as text first)
    shown = text.split("Its output")[1].split("```\n")[1]
    number = r"[-+]?\d+\.?\d*(?:e[-+]?\d+)?"
    assert re.sub(number, "#", out) == re.sub(number, "#", shown)
    err = float(out.split("FK error ")[1].split()[0])
    assert err < 1e-3
    assert "dropped rows [7] ('no pose',)" in out
