"""The one CSV (and ``.npy``) reader of the command line: ``fk``/``ik --input``
(:func:`shoulder_sym.cli.batch.read_table`), ``calibrate FILE.csv``
(:func:`shoulder_sym.cli.calibration.read_csv`) and ``monitor LOG.csv``
(:func:`shoulder_sym.cli.monitor.read_log`).

Rules common to all: comma separated; blank lines and lines starting with ``#`` skipped;
fields stripped of blanks; ``nan``/``inf`` are numbers (the caller decides what they mean);
the first other line is a header when its first field is not a number (or, with
``columns``, when it names one of them); every error is an :class:`InputError` naming the
file and the line (1-based, as an editor counts them; ``.npy``: the row, 0-based).

The options (keyword arguments of :func:`read`):

* ``columns``: names the header may give; with a header that names them, exactly those
  columns are read, in that order (others ignored) and every line must have the header's
  number of fields; without ``columns`` a header is skipped, whatever it says.
* ``widths``: the numbers of fields a line may have without a header (the first data line
  picks one, every later line must have the same); ``layouts`` describes them in messages
  (one width: the columns, e.g. "(rho_1,...)"; several: "7 columns (...) or 4 (...)").
* ``empty``: ``"error"`` (an empty field is not a number) or ``"nan"`` (an empty field is a
  dropout: NaN).
* ``stdin``: ``-`` reads standard input; ``npy``: a name ending in ``.npy`` is read as a
  NumPy array ((n, len(columns)) numbers, or a structured array with the ``columns`` as
  fields).
* ``option``: the command-line option the file came from (``--input``), for messages.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

from shoulder_sym.errors import InputError


def read(path: str, *, widths: tuple[int, ...], columns: tuple[str, ...] | None = None,
         layouts: str | None = None, empty: str = "error", stdin: bool = False,
         npy: bool = False, option: str | None = None) -> tuple[np.ndarray, list[str]]:
    """(values (n, w) float64, where[i]: 'line 7' (CSV) or 'row 3' (.npy) of row i).

    w: len(columns) when a header names them (or for ``.npy``), else the width of the
    first data line (one of ``widths``).  See the module docstring for the options."""
    if empty not in ("error", "nan"):
        raise ValueError(f"empty must be 'error' or 'nan'; got {empty!r}")
    label = f"{option} {path}" if option else str(path)
    if npy and columns is None:
        raise ValueError("npy needs the columns (the fields of a structured array)")
    if npy and path != "-" and str(path).endswith(".npy"):
        return _read_npy(path, label, columns)
    if stdin and path == "-":
        text, name = sys.stdin.read(), "stdin"
    else:
        try:
            text = Path(path).read_text()
        except OSError as exc:
            raise InputError(f"cannot read {label}: {exc.strerror}") from None
        except UnicodeDecodeError:
            raise InputError(f"{label} is not text (CSV)" + (
                "; binary input must be a .npy file" if npy else "")) from None
        name = str(path)
    return parse(text, name, widths=widths, columns=columns, layouts=layouts, empty=empty)


def parse(text: str, name: str, *, widths: tuple[int, ...],
          columns: tuple[str, ...] | None = None, layouts: str | None = None,
          empty: str = "error") -> tuple[np.ndarray, list[str]]:
    """:func:`read` on the text of file ``name`` (named in the messages)."""
    if layouts is None:
        layouts = (f"({','.join(columns)})" if columns is not None and len(widths) == 1
                   else " or ".join(str(w) for w in widths) + " columns")
    pick: list[int] | None = None  # the columns read, once a header or first line is seen
    width = 0  # fields every data line must have
    first = 0  # the line that fixed it
    by_header = False
    rows, where = [], []
    for n, line in enumerate(text.splitlines(), 1):
        s = line.strip()
        if not s or s.startswith("#"):
            continue
        fields = [f.strip() for f in s.split(",")]
        if pick is None:
            header = [f.lower() for f in fields]
            named = columns is not None and any(c in header for c in columns)
            if named or not _number(fields[0], empty):
                if columns is None:  # a header, skipped
                    pick = []
                    continue
                missing = [c for c in columns if c not in header]
                if missing:
                    raise InputError(f"{name} line {n}: the header names no column "
                                     f"{', '.join(missing)} (expected {','.join(columns)})")
                pick, width, first, by_header = ([header.index(c) for c in columns],
                                                 len(fields), n, True)
                continue
            pick = []
        if not width:  # the first data line picks the layout
            if len(fields) not in widths:
                if len(widths) == 1:
                    raise InputError(f"{name} line {n}: expected {widths[0]} comma-separated "
                                     f"fields {layouts}; got {len(fields)}: {s!r}")
                raise InputError(f"{name} line {n}: every row needs {layouts}; got "
                                 f"{len(fields)} fields: {s!r}")
            width, first, pick = len(fields), n, list(range(len(fields)))
        elif len(fields) != width:
            what = ("as in the header" if by_header else
                    f"{layouts}" if len(widths) == 1 else f"as on line {first}")
            raise InputError(f"{name} line {n}: expected {width} comma-separated fields "
                             f"{what}; got {len(fields)}: {s!r}")
        try:
            rows.append([_value(fields[i], empty) for i in pick])
        except ValueError:
            bad = next(fields[i] for i in pick if not _number(fields[i], empty))
            raise InputError(f"{name} line {n}: {bad!r} is not a number ({s!r})") from None
        where.append(f"line {n}")
    if not rows:
        expected = f" (expected {','.join(columns)})" if columns is not None else ""
        raise InputError(f"{name} holds no data rows{expected}")
    return np.array(rows, dtype=np.float64), where


def _value(text: str, empty: str) -> float:
    if not text and empty == "nan":
        return float("nan")
    return float(text)


def _number(text: str, empty: str) -> bool:
    try:
        _value(text, empty)
    except ValueError:
        return False
    return True


def _read_npy(path: str, label: str, columns: tuple[str, ...]):
    try:
        a = np.load(path, allow_pickle=False)
    except (OSError, ValueError) as exc:
        raise InputError(f"cannot read {label}: {exc}") from None
    k = len(columns)
    if a.dtype.names:
        missing = [c for c in columns if c not in a.dtype.names]
        if missing:
            raise InputError(f"{path}: the structured array has no field {', '.join(missing)}")
        a = np.stack([np.asarray(a[c], dtype=np.float64) for c in columns], axis=-1)
    if a.ndim != 2 or a.shape[1] != k or not np.issubdtype(a.dtype, np.number) \
            or np.issubdtype(a.dtype, np.complexfloating):
        raise InputError(f"{path}: expected a real (n, {k}) array ({','.join(columns)}); "
                         f"got {a.dtype} {a.shape}")
    return np.asarray(a, dtype=np.float64), [f"row {i}" for i in range(a.shape[0])]
