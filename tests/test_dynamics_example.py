"""The kinetics example (docs/dynamics.md): it runs, prints its numbers and, with --plot,
writes the tracking figure (small settings: the figures mean nothing here)."""

from __future__ import annotations

import pytest

from shoulder_sym.study import kinetics as example


def test_example_prints_and_plots(tmp_path, capsys):
    pytest.importorskip("matplotlib")
    rc = example.main(["--quick", "--duration", "0.3", "--points", "7", "--id-duration", "1",
                       "--rate", "200", "--plot", str(tmp_path / "figs")])
    assert rc == 0
    out = capsys.readouterr().out
    for text in ("condition number of the stacked regressor", "| m c_z | kg m |",
                 "max |error| per angle", "minimum time scaling k"):
        assert text in out
    png = tmp_path / "figs" / "dynamics_tracking.png"
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert png.stat().st_size > 10_000
