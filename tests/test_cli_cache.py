"""``ltplan cache``: lists and clears the compiled-solver cache, always in a temporary directory
here (``LTPLAN_CACHE``), never the user's."""

from __future__ import annotations

import os
import re

import pytest

from ltplan.cli import main


@pytest.fixture
def cache(tmp_path, monkeypatch):
    monkeypatch.setenv("LTPLAN_CACHE", str(tmp_path / "cache"))
    solvers = tmp_path / "cache" / "solvers"
    solvers.mkdir(parents=True)
    return solvers


def run(capsys, *argv):
    status = main(list(argv))
    out, err = capsys.readouterr()
    return status, out, err


def test_cache_lists_entries_with_size_and_total(cache, capsys):
    (cache / "ltplan_double_track_N13_abc.so").write_bytes(b"x" * 300_000)
    (cache / "ltplan_particle_N25_def.so").write_bytes(b"x" * 2_000)
    (cache / "ltplan_kinematic_N13_ghi.so.123.tmp").write_bytes(b"x" * 10)
    (cache / "notes.txt").write_text("not ours")
    os.utime(cache / "ltplan_particle_N25_def.so", (1e9, 1e9))  # the oldest is listed first
    status, out, err = run(capsys, "cache")
    assert status == 0 and err == ""
    assert str(cache) in out and "3 entries, 0.3 MB" in out
    names = re.findall(r"^\s+(ltplan_\S+)", out, re.M)
    assert names[0] == "ltplan_particle_N25_def.so" and len(names) == 3
    assert "notes.txt" not in out
    assert re.search(r"ltplan_double_track_N13_abc\.so\s+0\.3 MB", out)


def test_cache_clear_deletes_only_solver_files(cache, capsys):
    (cache / "a.so").write_bytes(b"x" * 1000)
    (cache / "b.so.1.tmp").write_bytes(b"x")
    (cache / "keep.txt").write_text("not ours")
    status, out, _ = run(capsys, "cache", "--clear")
    assert status == 0 and "2 entries" in out
    assert sorted(p.name for p in cache.iterdir()) == ["keep.txt"]
    status, out, _ = run(capsys, "cache")
    assert "0 entries" in out


def test_empty_cache(cache, capsys):
    status, out, _ = run(capsys, "cache")
    assert status == 0 and "0 entries, 0 kB" in out
