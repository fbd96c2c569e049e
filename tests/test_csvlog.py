"""Tests for the CSV log format (ltplan.csvlog): headers, incremental writes, round trips, bad input."""

from __future__ import annotations

import math
import os
import signal
import subprocess
import sys
import textwrap
import time
from decimal import Decimal

import numpy as np
import pytest

from ltplan.csvlog import CsvAppender, header_name, read_csv, read_csv_units, split_header, write_csv


# -- headers --------------------------------------------------------------------------------------

def test_header_is_name_and_unit():
    assert header_name("t", "s") == "t [s]"
    assert header_name("flag", "") == "flag [-]" and header_name("flag", None) == "flag [-]"
    assert split_header("yaw_rate [rad/s]") == ("yaw_rate", "rad/s")
    assert split_header("  Fz_fl  [N] ") == ("Fz_fl", "N")
    assert split_header("status") == ("status", "-")


def test_headers_written_from_a_mapping_and_from_a_sequence(tmp_path):
    a = tmp_path / "a.csv"
    with CsvAppender(a, {"t": "s", "v": "m/s", "status": ""}):
        pass
    assert a.read_text() == "t [s],v [m/s],status [-]\n"
    b = tmp_path / "b.csv"
    with CsvAppender(b, ["t [s]", "v [m/s]", "status"]) as log:
        assert log.names == ["t", "v", "status"]
    assert b.read_text() == a.read_text()
    assert read_csv_units(b) == {"t": "s", "v": "m/s", "status": "-"}
    write_csv(tmp_path / "c.csv", {"t": [0.0], "n": [1]}, {"t": "s"})
    assert (tmp_path / "c.csv").read_text().splitlines()[0] == "t [s],n [-]"


# -- incremental writes and interruptions ---------------------------------------------------------

def test_rows_are_readable_while_the_appender_is_open(tmp_path):
    path = tmp_path / "log.csv"
    log = CsvAppender(path, {"k": "-", "x": "m"})
    try:
        for k in range(3):
            log.append({"k": k, "x": 0.5 * k})
            back = read_csv(path)  # a second reader sees every completed row
            assert back["k"].tolist() == list(range(k + 1))
            assert log.rows == k + 1
    finally:
        log.close()
    assert log.closed
    with pytest.raises(ValueError, match="closed"):
        log.append({"k": 3})


def test_an_exception_inside_the_block_keeps_the_rows_so_far(tmp_path):
    path = tmp_path / "log.csv"
    with pytest.raises(KeyboardInterrupt):
        with CsvAppender(path, {"k": "-", "x": "m"}) as log:
            for k in range(10):
                if k == 4:
                    raise KeyboardInterrupt
                log.append({"k": k, "x": k / 3})
    assert log.closed
    back = read_csv(path)
    assert back["k"].tolist() == [0, 1, 2, 3]
    np.testing.assert_allclose(back["x"], np.arange(4) / 3, rtol=5e-9)


def test_a_bad_cell_writes_no_part_of_its_row(tmp_path):
    path = tmp_path / "log.csv"
    with CsvAppender(path, {"a": "-", "b": "-", "c": "-"}) as log:
        log.append({"a": 1, "b": 2, "c": 3})
        with pytest.raises(ValueError, match=r"column 'b'.*scalar"):
            log.append({"a": 4, "b": [5, 6], "c": 7})
        log.append({"a": 8, "b": 9, "c": 10})
        assert log.rows == 2
    assert path.read_text() == "a [-],b [-],c [-]\n1,2,3\n8,9,10\n"


def test_a_killed_writer_leaves_whole_rows_only(tmp_path):
    """SIGKILL a process that appends wide rows as fast as it can: every row on disk is complete."""
    path = tmp_path / "log.csv"
    ncol = 300  # ~5-6 kB per row: at most 20 characters a cell with %.17g and a comma
    row_max = 20 * ncol
    script = textwrap.dedent(f"""
        from ltplan.csvlog import CsvAppender
        cols = {{f"c{{j}}": "m" for j in range({ncol})}}
        with CsvAppender({str(path)!r}, cols, float_format="%.17g") as log:
            k = 0
            while True:
                log.append({{f"c{{j}}": k + j / 7 for j in range({ncol})}})
                k += 1
    """)
    proc = subprocess.Popen([sys.executable, "-c", script])
    try:
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline:
            if path.exists() and path.stat().st_size > 201 * row_max:  # (the header and 200 rows at least)
                break
            time.sleep(0.02)
        else:
            pytest.fail("the writer produced too little output")
        proc.send_signal(signal.SIGKILL)
        proc.wait(timeout=10)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    text = path.read_text()
    assert text.endswith("\n")
    back = read_csv(path)  # raises on a row with a missing cell
    n = len(back["c0"])
    assert n >= 200
    expected = np.arange(n)[:, None] + np.arange(ncol)[None, :] / 7
    np.testing.assert_array_equal(np.column_stack([back[f"c{j}"] for j in range(ncol)]), expected)


# -- round trips ----------------------------------------------------------------------------------

def test_round_trip_of_floats_ints_bools_strings_and_missing_values(tmp_path):
    path = tmp_path / "mixed.csv"
    rows = [
        {"t": 0.0, "x": 1.234567890123, "n": 7, "ok": True, "status": "ok", "big": 1e300},
        {"t": 0.1, "x": float("nan"), "n": np.int64(-3), "ok": np.bool_(False), "status": 'a, "quoted" text'},
        {"t": 0.2, "x": np.float32(2.5), "n": 0, "ok": False, "status": "multi\nline", "big": -np.inf},
        {"t": 0.3, "x": None, "n": 2 ** 40, "ok": True, "status": "", "big": np.array(3.0)},
    ]
    with CsvAppender(path, {"t": "s", "x": "m", "n": "-", "ok": "-", "status": "-", "big": "N"}) as log:
        for row in rows:
            log.append(row)
    back = read_csv(path)
    assert list(back) == ["t", "x", "n", "ok", "status", "big"]
    np.testing.assert_array_equal(back["t"], [0.0, 0.1, 0.2, 0.3])
    assert back["x"][0] == pytest.approx(1.234567890123, rel=5e-9) and back["x"][0] != 1.234567890123  # %.9g
    assert math.isnan(back["x"][1]) and back["x"][2] == 2.5 and math.isnan(back["x"][3])  # None -> nan
    assert back["n"].dtype == float and back["n"].tolist() == [7, -3, 0, 2 ** 40]
    assert back["ok"].tolist() == [1.0, 0.0, 0.0, 1.0]
    assert back["status"].dtype == object
    assert back["status"].tolist() == ["ok", 'a, "quoted" text', "multi\nline", ""]
    assert back["big"][0] == 1e300 and math.isnan(back["big"][1])  # a missing key -> nan
    assert back["big"][2] == -np.inf and back["big"][3] == 3.0
    assert path.read_text().splitlines()[1:3] == ["0,1.23456789,7,1,ok,1e+300", '0.1,nan,-3,0,"a, ""quoted"" text",nan']


def test_write_csv_round_trip_and_17_digit_exactness(tmp_path):
    rng = np.random.default_rng(7)
    x = rng.normal(size=40) * 10.0 ** rng.integers(-8, 8, size=40)
    cols = {"x": x, "k": np.arange(40), "gen": (float(v) for v in x), "r": range(40)}
    exact = read_csv(write_csv(tmp_path / "exact.csv", cols, {"x": "m"}, float_format="%.17g"))
    np.testing.assert_array_equal(exact["x"], x)
    np.testing.assert_array_equal(exact["gen"], x)  # a generator column is read once
    np.testing.assert_array_equal(exact["r"], np.arange(40))
    rounded = read_csv(write_csv(tmp_path / "nine.csv", {"x": x}))
    np.testing.assert_allclose(rounded["x"], x, rtol=5e-9, atol=0)
    assert not np.array_equal(rounded["x"], x)  # 9 digits really are fewer than 17
    assert read_csv_units(tmp_path / "exact.csv") == {"x": "m", "k": "-", "gen": "-", "r": "-"}


def test_empty_table_round_trip(tmp_path):
    back = read_csv(write_csv(tmp_path / "e.csv", {"a": [], "b": []}, {"a": "s"}))
    assert list(back) == ["a", "b"] and back["a"].size == 0


# -- bad input ------------------------------------------------------------------------------------

@pytest.mark.parametrize("cell, match", [
    (np.array([1.0, 2.0]), "scalar, got an array of shape"),
    (1 + 2j, "number, bool, string or None, got complex"),
    (b"bytes", "got bytes"),
    ({"a": 1}, "got dict"),
    (Decimal("1.5"), "got Decimal"),
])
def test_non_scalar_cells_are_rejected(tmp_path, cell, match):
    with CsvAppender(tmp_path / "log.csv", {"a": "-"}) as log:
        with pytest.raises(ValueError, match=match):
            log.append({"a": cell})
    with pytest.raises(ValueError, match=f"CSV column 'a': .*{match}"):
        write_csv(tmp_path / "t.csv", {"a": [1.0, cell]})
    assert not (tmp_path / "t.csv").exists()  # nothing written for a bad table


def test_bad_rows_are_rejected(tmp_path):
    with CsvAppender(tmp_path / "log.csv", {"t": "s", "v": "m/s"}) as log:
        with pytest.raises(KeyError, match="unknown CSV column.*'vv'.*columns are t, v"):
            log.append({"t": 0.0, "vv": 1.0})
        with pytest.raises(TypeError, match="must be a mapping"):
            log.append([0.0, 1.0])  # type: ignore[arg-type]
        assert log.rows == 0
    assert (tmp_path / "log.csv").read_text() == "t [s],v [m/s]\n"


@pytest.mark.parametrize("columns, match", [
    ({}, "at least one column"),
    ([], "at least one column"),
    (["t [s]", "t [ms]"], "duplicate CSV column names: t"),
    ({"": "s"}, "non-empty strings"),
    ({" v": "m/s"}, "without leading or trailing spaces"),
    ({1: "s"}, "non-empty strings"),
    ({"x": "[m]"}, "would not read back"),
    ({"x": "m]"}, "would not read back"),
    ("t [s]", "mapping or a sequence"),
])
def test_bad_columns_are_rejected(tmp_path, columns, match):
    with pytest.raises(ValueError, match=match):
        CsvAppender(tmp_path / "log.csv", columns)
    assert not (tmp_path / "log.csv").exists()


def test_bad_tables_and_formats_are_rejected(tmp_path):
    with pytest.raises(ValueError, match=r"differ in length \(a: 2, b: 1\)"):
        write_csv(tmp_path / "x.csv", {"a": [1.0, 2.0], "b": [1.0]})
    with pytest.raises(ValueError, match=r"'a' must be 1-D, got shape \(2, 2\)"):
        write_csv(tmp_path / "x.csv", {"a": np.ones((2, 2))})
    with pytest.raises(ValueError, match="'a' must be 1-D, got the string"):
        write_csv(tmp_path / "x.csv", {"a": "abc"})
    with pytest.raises(ValueError, match="would not read back"):
        write_csv(tmp_path / "x.csv", {"a": [1.0]}, {"a": "[m]"})
    for fmt in ("%d", "%.0f", "abc", "%s %s"):
        with pytest.raises(ValueError, match="float_format"):
            write_csv(tmp_path / "x.csv", {"a": [1.5]}, float_format=fmt)
        with pytest.raises(ValueError, match="float_format"):
            CsvAppender(tmp_path / "y.csv", {"a": "-"}, float_format=fmt)
    assert not (tmp_path / "x.csv").exists() and not (tmp_path / "y.csv").exists()


def test_malformed_files_are_rejected_by_the_reader(tmp_path):
    empty = tmp_path / "empty.csv"
    empty.write_text("")
    for reader in (read_csv, read_csv_units):
        with pytest.raises(ValueError, match="empty.csv: empty CSV file"):
            reader(empty)
    dup = tmp_path / "dup.csv"
    dup.write_text("a [m],a [s]\n1,2\n")
    with pytest.raises(ValueError, match="dup.csv: duplicate CSV column names: a"):
        read_csv(dup)
    short = tmp_path / "short.csv"
    short.write_text("a [m],b [s]\n1,2\n3\n")
    with pytest.raises(ValueError, match="short.csv: line 3 has 1 cells, the header has 2"):
        read_csv(short)
    long = tmp_path / "long.csv"
    long.write_text("a [m],b [s]\n1,2,3\n")
    with pytest.raises(ValueError, match="long.csv: line 2 has 3 cells"):
        read_csv(long)
    blank = tmp_path / "blank.csv"
    blank.write_text("a [m],b [s]\n1,2\n\n3,4\n\n")
    assert read_csv(blank)["b"].tolist() == [2.0, 4.0]


def test_existing_file_is_replaced_and_parents_created(tmp_path):
    path = tmp_path / "deep" / "er" / "log.csv"
    write_csv(path, {"a": [1, 2, 3]})
    with CsvAppender(path, {"b": "s"}) as log:
        log.append({"b": 9})
    assert path.read_text() == "b [s]\n9\n"
    assert os.path.isdir(tmp_path / "deep" / "er")
