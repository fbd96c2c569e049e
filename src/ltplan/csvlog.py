"""CSV files with units in the header, shared by every command that writes time histories.

Format: one header row, then one row per sample. Every column header is ``name [unit]``
(``t [s]``, ``yaw_rate_8dof [rad/s]``, ``Fz_fl_planner [N]``); a unitless column is
``name [-]``. Floats are written with ``%.9g`` (9 significant digits: a relative rounding error
of at most 5e-9, far below any model error; pass ``float_format="%.17g"`` for bit-exact round
trips of float64). Integers and booleans are written as integers, strings
as they are (quoted by the ``csv`` module when needed), missing values as ``nan``.

:func:`write_csv` writes a whole table at once; :class:`CsvAppender` writes and flushes one row
at a time, so that the log of a long run is on disk up to its last completed step even if the
run is interrupted. A row is formatted completely before it is written (one write, then a
flush), so an interrupted or failed append leaves whole rows only. :func:`read_csv` reads either
back, keyed by the bare column name.

Bad input is rejected with a ValueError that names the column: a cell that is not a scalar
number, bool, string or None; ragged or non-1-D columns; empty or duplicate column names; a unit
containing ``[`` or ``]`` (it would not read back); a ``float_format`` that does not write a
float. An appended row must be a mapping (TypeError) with known keys only (KeyError).
"""

from __future__ import annotations

import csv
import math
import re
from collections.abc import Iterable, Iterator, Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

__all__ = ["write_csv", "read_csv", "read_csv_units", "CsvAppender", "header_name", "split_header"]

#: Default number format for floats.
FLOAT_FORMAT = "%.9g"

_HEADER_RE = re.compile(r"^(?P<name>.*?)\s*\[(?P<unit>[^\[\]]*)\]\s*$")


def header_name(name: str, unit: str | None) -> str:
    """``name [unit]``; an empty or missing unit becomes ``-``."""
    return f"{name} [{unit or '-'}]"


def split_header(header: str) -> tuple[str, str]:
    """``"yaw_rate [rad/s]"`` -> ``("yaw_rate", "rad/s")``; a header without ``[...]`` has unit ``"-"``."""
    match = _HEADER_RE.match(header)
    if match is None:
        return header.strip(), "-"
    return match.group("name").strip(), match.group("unit")


def _format(value: Any, float_format: str) -> str:
    if value is None:
        return "nan"
    if isinstance(value, (bool, np.bool_)):
        return str(int(value))
    if isinstance(value, (int, np.integer)):
        return str(int(value))
    if isinstance(value, (float, np.floating)):
        v = float(value)
        return float_format % v if math.isfinite(v) else str(v)  # nan, inf, -inf
    if isinstance(value, str):
        return value
    arr = np.asarray(value)
    if arr.ndim != 0:
        raise ValueError(f"a CSV cell must be a scalar, got an array of shape {arr.shape}")
    item = arr.item()
    if item is None or isinstance(item, (bool, int, float, str)):
        return _format(item, float_format)
    raise ValueError(f"a CSV cell must be a number, bool, string or None, got {type(value).__name__} {value!r:.40}")


def _check_float_format(float_format: str) -> str:
    """``float_format`` if it writes a float that reads back (``%.9g``, ``%.6f``, ...), else ValueError."""
    try:
        text = float_format % 1.5
        ok = float(text) == 1.5
    except (TypeError, ValueError):
        ok = False
    if not ok:
        raise ValueError(f"float_format {float_format!r} must be a %-format for one float, such as '%.9g' "
                         "(1.5 must be written so that it reads back as 1.5)")
    return float_format


def _column_spec(columns: Mapping[str, str] | Sequence[str]) -> tuple[list[str], list[str]]:
    """Bare names and headers from ``{name: unit}`` or a sequence of ``"name [unit]"`` / bare names."""
    if isinstance(columns, (str, bytes)):
        raise ValueError(f"CSV columns must be a {{name: unit}} mapping or a sequence of headers, got {columns!r}")
    if isinstance(columns, Mapping):
        names = list(columns)
        headers = [header_name(n, columns[n]) for n in names]
    else:
        names, headers = [], []
        for col in columns:
            name, unit = split_header(str(col))
            names.append(name)
            headers.append(header_name(name, unit))
    if not names:
        raise ValueError("a CSV file needs at least one column")
    for name, header in zip(names, headers):
        if not isinstance(name, str) or not name or name != name.strip():
            raise ValueError(f"CSV column names must be non-empty strings without leading or trailing "
                             f"spaces, got {name!r}")
        if split_header(header)[0] != name:
            raise ValueError(f"CSV column {name!r}: the unit in {header!r} would not read back "
                             "(a unit must not contain '[' or ']')")
    dup = sorted({n for n in names if names.count(n) > 1})
    if dup:
        raise ValueError(f"duplicate CSV column names: {', '.join(dup)}")
    return names, headers


def write_csv(
    path: str | Path,
    columns: Mapping[str, Iterable[Any]],
    units: Mapping[str, str] | None = None,
    float_format: str = FLOAT_FORMAT,
) -> Path:
    """Write ``columns`` (name -> 1-D array-like, all the same length) to ``path``.

    Parameters
    ----------
    path: output file; its parent directories are created.
    columns: column name -> values, in column order. Names are bare (``"yaw_rate_8dof"``).
    units: column name -> unit (``"rad/s"``); names not in it (or ``units=None``) get ``-``.
    float_format: ``%``-format for floats, default ``%.9g``.

    Returns the path written.
    """
    _check_float_format(float_format)
    units = dict(units or {})
    names, headers = _column_spec({n: units.get(n, "-") for n in columns})
    data = []
    for name in names:
        values = columns[name]
        if isinstance(values, (str, bytes)):
            raise ValueError(f"CSV column {name!r} must be 1-D, got the string {values!r:.40}")
        if isinstance(values, Iterator):  # a generator: read it once
            values = list(values)
        arr = values if isinstance(values, (list, tuple)) else np.asarray(values)
        if isinstance(arr, np.ndarray) and arr.ndim != 1:
            raise ValueError(f"CSV column {name!r} must be 1-D, got shape {arr.shape}")
        data.append(list(arr))
    lengths = {len(col) for col in data}
    if len(lengths) > 1:
        detail = ", ".join(f"{n}: {len(c)}" for n, c in zip(names, data))
        raise ValueError(f"CSV columns differ in length ({detail})")
    formatted = []  # before the file is opened: a bad cell leaves no partial table
    for name, col in zip(names, data):
        try:
            formatted.append([_format(v, float_format) for v in col])
        except ValueError as exc:
            raise ValueError(f"CSV column {name!r}: {exc}") from None
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    with path.open("w", newline="", encoding="utf-8") as fh:
        writer = csv.writer(fh, lineterminator="\n")
        writer.writerow(headers)
        writer.writerows(zip(*formatted))
    return path


class CsvAppender:
    """Write a CSV log one row at a time, flushing after each row.

    Parameters
    ----------
    path: output file (parent directories are created; an existing file is replaced).
    column_names_with_units: ``{name: unit}`` or a sequence of ``"name [unit]"`` headers (a bare
        name gets ``[-]``). Rows are dicts keyed by the bare names.
    float_format: ``%``-format for floats, default ``%.9g``.

    Example::

        with CsvAppender(out / "log.csv", {"t": "s", "v": "m/s", "status": ""}) as log:
            for k in range(n):
                log.append({"t": k * dt, "v": v[k], "status": "ok"})

    A row's missing keys are written as ``nan``; an unknown key is an error (a typo would otherwise
    silently drop data).
    """

    def __init__(self, path: str | Path, column_names_with_units: Mapping[str, str] | Sequence[str],
                 float_format: str = FLOAT_FORMAT):
        self.names, self.headers = _column_spec(column_names_with_units)
        self._known = set(self.names)
        self.float_format = _check_float_format(float_format)
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._fh = self.path.open("w", newline="", encoding="utf-8")
        self._writer = csv.writer(self._fh, lineterminator="\n")
        self._writer.writerow(self.headers)
        self._fh.flush()
        self.rows = 0

    @property
    def closed(self) -> bool:
        return self._fh.closed

    def append(self, row: Mapping[str, Any]) -> None:
        """Write one row (``{bare name: scalar}``) and flush it to disk."""
        if self._fh.closed:
            raise ValueError(f"CsvAppender for {self.path} is closed")
        if not isinstance(row, Mapping):
            raise TypeError(f"a CSV row for {self.path.name} must be a mapping {{column name: value}}, "
                            f"got {type(row).__name__}")
        unknown = [k for k in row if k not in self._known]
        if unknown:
            raise KeyError(f"unknown CSV column(s) {', '.join(map(repr, unknown))} for {self.path.name}; "
                           f"columns are {', '.join(self.names)}")
        cells = []
        for n in self.names:  # every cell formatted before anything is written: whole rows only
            try:
                cells.append(_format(row.get(n), self.float_format))
            except ValueError as exc:
                raise ValueError(f"{self.path.name}: column {n!r}: {exc}") from None
        self._writer.writerow(cells)
        self._fh.flush()
        self.rows += 1

    def close(self) -> None:
        if not self._fh.closed:
            self._fh.close()

    def __enter__(self) -> "CsvAppender":
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def __del__(self) -> None:  # pragma: no cover - best effort
        try:
            self.close()
        except Exception:
            pass


def _header(path: Path, reader: Iterator[list[str]]) -> tuple[list[str], list[str]]:
    """Bare names and units of the header row; ValueError for a missing or duplicated header."""
    headers = next(reader, [])
    if not headers:
        raise ValueError(f"{path.name}: empty CSV file (no header row)")
    names, units = (list(t) for t in zip(*(split_header(h) for h in headers)))
    dup = sorted({n for n in names if names.count(n) > 1})
    if dup:
        raise ValueError(f"{path.name}: duplicate CSV column names: {', '.join(dup)}")
    return names, units


def _read(path: str | Path) -> tuple[list[str], list[str], dict[str, np.ndarray]]:
    path = Path(path)
    with path.open(newline="", encoding="utf-8") as fh:
        reader = csv.reader(fh)
        names, units = _header(path, reader)
        rows = []
        for row in reader:
            if not row:  # a blank line
                continue
            if len(row) != len(names):
                raise ValueError(f"{path.name}: line {reader.line_num} has {len(row)} cells, "
                                 f"the header has {len(names)}")
            rows.append(row)
    cols: dict[str, np.ndarray] = {}
    for j, name in enumerate(names):
        cells = [r[j] for r in rows]
        try:
            cols[name] = np.array([float(c) for c in cells], dtype=float)
        except ValueError:
            cols[name] = np.array(cells, dtype=object)
    return names, units, cols


def read_csv(path: str | Path) -> dict[str, np.ndarray]:
    """Read a CSV written by :func:`write_csv` / :class:`CsvAppender`.

    Returns bare column name (unit stripped) -> array, in file order: float arrays for numeric
    columns (``nan``/``inf`` included), object arrays of strings for any column with a
    non-numeric cell. ValueError (naming the file) for an empty file, duplicate column names or a
    row whose number of cells differs from the header's; blank lines are skipped.
    """
    return _read(path)[2]


def read_csv_units(path: str | Path) -> dict[str, str]:
    """Bare column name -> unit string (``"-"`` for unitless) of a CSV file's header
    (ValueError as :func:`read_csv` for an empty file or duplicate names)."""
    path = Path(path)
    with path.open(newline="", encoding="utf-8") as fh:
        names, units = _header(path, csv.reader(fh))
    return dict(zip(names, units))
