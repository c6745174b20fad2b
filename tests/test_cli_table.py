"""shoulder_sym.cli.table: the one CSV reader of fk/ik --input, calibrate and monitor, one
test per option, and the three callers' rules through it."""

from __future__ import annotations

import io
import math

import numpy as np
import pytest

from shoulder_sym.cli import table
from shoulder_sym.cli.batch import RHO_COLUMNS, read_table
from shoulder_sym.cli.calibration import read_csv
from shoulder_sym.cli.monitor import read_log
from shoulder_sym.errors import InputError


def _file(tmp_path, text, name="t.csv"):
    p = tmp_path / name
    p.write_text(text)
    return str(p)


def test_comments_blank_lines_and_line_numbers(tmp_path):
    p = _file(tmp_path, "# a log\n\n1,2,3,4\n  # more\n5, 6 ,7,8\n")
    data, where = table.read(p, widths=(4,))
    np.testing.assert_array_equal(data, [[1, 2, 3, 4], [5, 6, 7, 8]])
    assert where == ["line 3", "line 5"]
    with pytest.raises(InputError, match=r"t.csv line 5: 'x' is not a number \('1,x,3,4'\)"):
        table.read(_file(tmp_path, "# c\n1,2,3,4\n\n\n1,x,3,4\n"), widths=(4,))
    with pytest.raises(InputError, match="t.csv holds no data rows"):
        table.read(_file(tmp_path, "# only\n\n"), widths=(4,))


def test_option_columns_selects_by_header(tmp_path):
    p = _file(tmp_path, "t,rho_2,rho_1,rho_4,note,rho_3\n0,2,1,4,9,3\n")
    data, _ = table.read(p, widths=(4,), columns=RHO_COLUMNS)
    np.testing.assert_array_equal(data, [[1, 2, 3, 4]])
    with pytest.raises(InputError, match="line 2: the header names no column rho_4"):
        table.read(_file(tmp_path, "# x\nrho_1,rho_2,rho_3\n1,2,3\n"), widths=(4,),
                   columns=RHO_COLUMNS)
    with pytest.raises(InputError, match="line 3: expected 6 comma-separated fields as in "
                                         "the header; got 4"):
        table.read(_file(tmp_path, "t,rho_2,rho_1,rho_4,note,rho_3\n0,2,1,4,9,3\n1,2,3,4\n"),
                   widths=(4,), columns=RHO_COLUMNS)
    # without columns any header line is skipped, whatever it names
    data, where = table.read(_file(tmp_path, "whatever,the,header,says\n1,2,3,4\n"),
                             widths=(4,))
    np.testing.assert_array_equal(data, [[1, 2, 3, 4]])
    assert where == ["line 2"]


def test_option_widths_first_line_picks_the_layout(tmp_path):
    data, _ = table.read(_file(tmp_path, "1,2,3,4,5\n6,7,8,9,10\n"), widths=(4, 5))
    assert data.shape == (2, 5)
    with pytest.raises(InputError, match="line 3: expected 5 comma-separated fields as on "
                                         "line 1; got 4"):
        table.read(_file(tmp_path, "1,2,3,4,5\n\n6,7,8,9\n"), widths=(4, 5))
    with pytest.raises(InputError, match=r"line 2: every row needs 4 columns \(a\) or 5 \(b\);"
                                         " got 3 fields: '1,2,3'"):
        table.read(_file(tmp_path, "h\n1,2,3\n"), widths=(4, 5), layouts="4 columns (a) or 5 (b)")
    with pytest.raises(InputError, match=r"line 1: expected 4 comma-separated fields "
                                         r"\(rho_1,rho_2,rho_3,rho_4\); got 3"):
        table.read(_file(tmp_path, "1,2,3\n"), widths=(4,), columns=RHO_COLUMNS)


def test_option_empty(tmp_path):
    p = _file(tmp_path, "1,,3,4\n")
    with pytest.raises(InputError, match="line 1: '' is not a number"):
        table.read(p, widths=(4,))
    data, _ = table.read(p, widths=(4,), empty="nan")
    assert math.isnan(data[0, 1]) and data[0, 3] == 4
    # nan is a number either way: the callers decide what it means
    data, _ = table.read(_file(tmp_path, "1,nan,3,inf\n"), widths=(4,))
    assert math.isnan(data[0, 1]) and data[0, 3] == math.inf
    with pytest.raises(ValueError, match="empty"):
        table.read(p, widths=(4,), empty="zero")


def test_option_stdin(tmp_path, monkeypatch):
    monkeypatch.setattr("sys.stdin", io.StringIO("rho_1,rho_2,rho_3,rho_4\n1,2,3,4\n1,2\n"))
    with pytest.raises(InputError, match="stdin line 3: expected 4"):
        table.read("-", widths=(4,), columns=RHO_COLUMNS, stdin=True)
    monkeypatch.chdir(tmp_path)
    with pytest.raises(InputError, match="cannot read -: No such file"):
        table.read("-", widths=(4,))


def test_option_npy_and_option_name(tmp_path):
    np.save(tmp_path / "a.npy", np.arange(8.0).reshape(2, 4))
    data, where = table.read(str(tmp_path / "a.npy"), widths=(4,), columns=RHO_COLUMNS,
                             npy=True, option="--input")
    assert data.shape == (2, 4) and where == ["row 0", "row 1"]
    rec = np.zeros(3, dtype=[(c, "f8") for c in ("rho_4", "rho_3", "rho_2", "rho_1")])
    rec["rho_1"] = 1.0
    np.save(tmp_path / "r.npy", rec)
    data, _ = table.read(str(tmp_path / "r.npy"), widths=(4,), columns=RHO_COLUMNS, npy=True)
    assert np.all(data[:, 0] == 1.0) and np.all(data[:, 1:] == 0.0)
    np.save(tmp_path / "b.npy", np.zeros((3, 5)))
    with pytest.raises(InputError, match=r"b.npy: expected a real \(n, 4\) array"):
        table.read(str(tmp_path / "b.npy"), widths=(4,), columns=RHO_COLUMNS, npy=True)
    # without npy a .npy file is just a file: not text
    with pytest.raises(InputError, match="a.npy is not text"):
        table.read(str(tmp_path / "a.npy"), widths=(4,))
    with pytest.raises(InputError, match=r"cannot read --input .*missing.csv: No such file"):
        table.read(str(tmp_path / "missing.csv"), widths=(4,), option="--input")
    with pytest.raises(ValueError, match="npy needs the columns"):
        table.read(str(tmp_path / "a.npy"), widths=(4,), npy=True)


def test_the_three_callers_keep_their_rules(tmp_path):
    # fk/ik --input: a header selects, an empty field is an error, stdin and .npy
    p = _file(tmp_path, "rho_1,rho_2,rho_3,rho_4\n0.1,,0.1,0.1\n")
    with pytest.raises(InputError, match="line 2: '' is not a number"):
        read_table(p, RHO_COLUMNS)
    # monitor: 4 or 5 columns, an empty field is a dropout
    t, rho = read_log(_file(tmp_path, "t,rho_1,rho_2,rho_3,rho_4\n0.0,0.1,,0.1,0.1\n"))
    assert t.tolist() == [0.0] and math.isnan(rho[0, 1])
    with pytest.raises(InputError, match=r"line 2: every row needs 4 columns \(rho_1..rho_4\)"
                                         r" or 5 \(t, rho_1..rho_4\); got 3"):
        read_log(_file(tmp_path, "# log\n1,2,3\n"))
    # calibrate: 7 or 4 columns, degrees converted, an empty field is an error by line
    theta, rho = read_csv(_file(tmp_path, "thx,thy,thz,r1,r2,r3,r4\n90,0,0,1,2,3,4\n"), True)
    assert theta[0, 0] == pytest.approx(math.pi / 2) and rho.tolist() == [[1, 2, 3, 4]]
    with pytest.raises(InputError, match="line 3: '' is not a number"):
        read_csv(_file(tmp_path, "1,2,3,4\n1,2,3,4\n1,2,,4\n"), False)
    # a first line with a number first is data, not a header to skip silently
    with pytest.raises(InputError, match="line 1: 'x' is not a number"):
        read_csv(_file(tmp_path, "1,x,3,4\n1,2,3,4\n"), False)
