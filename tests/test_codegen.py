"""Tests for the C code-generation cache (ltplan.codegen), always in a temporary cache directory."""

from __future__ import annotations

import json
import logging
import os
import stat
import time
from pathlib import Path

import casadi as ca
import numpy as np
import pytest

from ltplan import codegen
from ltplan.codegen import (CacheEntry, CompileError, cache_dir, cache_entries, cache_size_bytes, clear_cache,
                            compile_library, compile_solver)


@pytest.fixture(autouse=True)
def tmp_cache(tmp_path, monkeypatch) -> Path:
    """Every test gets its own empty cache (never the user's ~/.cache) and the default compiler."""
    root = tmp_path / "cache"
    monkeypatch.setenv("LTPLAN_CACHE", str(root))
    monkeypatch.delenv("CC", raising=False)
    monkeypatch.setenv("LTPLAN_PROGRESS", "0")
    return root / "solvers"


def small_function(scale: float = 1.0) -> ca.Function:
    """f(x, y) = (scale * sin(x0) * y, x' x + y^2, exp(-x1) + y): three inputs' worth of work."""
    x = ca.SX.sym("x", 2)
    y = ca.SX.sym("y")
    return ca.Function("small", [x, y], [scale * ca.sin(x[0]) * y, ca.dot(x, x) + y ** 2, ca.exp(-x[1]) + y],
                       ["x", "y"], ["a", "b", "c"])


def small_nlp():
    """min (x0 - p0)^2 + 10 (x1 - x0^2)^2  s.t.  x0 + x1 >= p1,  x0^2 + x1^2 <= 4 (parametric)."""
    x = ca.SX.sym("x", 2)
    p = ca.SX.sym("p", 2)
    f = (x[0] - p[0]) ** 2 + 10 * (x[1] - x[0] ** 2) ** 2
    g = ca.vertcat(x[0] + x[1] - p[1], x[0] ** 2 + x[1] ** 2)
    return {"x": x, "p": p, "f": f, "g": g}


IPOPT_OPTS = {"ipopt": {"print_level": 0, "tol": 1e-10, "sb": "yes"}, "print_time": False}


def test_reuse_returns_the_cached_library(tmp_cache):
    first = compile_library(small_function(), "t_small")
    assert not first.cached and first.compile_time_s > 0 and first.path.is_file()
    assert first.path.parent == tmp_cache and first.path.name.startswith("t_small_")
    mtime = first.path.stat().st_mtime_ns
    second = compile_library(small_function(), "t_small")
    assert second.cached and second.compile_time_s == 0.0
    assert second.path == first.path and second.source_kb == first.source_kb
    assert first.path.stat().st_mtime_ns == mtime  # not rewritten
    assert [e.path for e in cache_entries()] == [first.path]


def test_a_different_function_or_flags_or_compiler_gets_a_new_library(tmp_cache, tmp_path, monkeypatch):
    base = compile_library(small_function(1.0), "t_small")
    other = compile_library(small_function(2.0), "t_small")  # same name, different code
    assert not other.cached and other.path != base.path
    monkeypatch.setattr(codegen, "CFLAGS", tuple(f if f != "-O1" else "-O0" for f in codegen.CFLAGS))
    flags = compile_library(small_function(1.0), "t_small")
    assert not flags.cached and flags.path not in (base.path, other.path)
    monkeypatch.undo()
    monkeypatch.setenv("LTPLAN_CACHE", str(tmp_cache.parent))
    monkeypatch.setenv("LTPLAN_PROGRESS", "0")
    wrapper = tmp_path / "mycc"
    wrapper.write_text('#!/bin/sh\nexec gcc "$@"\n')
    wrapper.chmod(wrapper.stat().st_mode | stat.S_IXUSR)
    monkeypatch.setenv("CC", str(wrapper))
    compiler = compile_library(small_function(1.0), "t_small")
    assert not compiler.cached and compiler.path not in (base.path, other.path, flags.path)
    monkeypatch.delenv("CC")
    assert compile_library(small_function(1.0), "t_small").path == base.path  # the original is still there
    assert len(cache_entries()) == 4


def test_compiled_function_equals_uncompiled():
    fun = small_function(1.5)
    lib = compile_library(fun, "t_small")
    ext = ca.external("small", str(lib.path))
    rng = np.random.default_rng(3)
    for _ in range(5):
        x, y = rng.normal(size=2), rng.normal()
        for a, b in zip(fun(x, y), ext(x, y)):
            np.testing.assert_allclose(np.array(b), np.array(a), rtol=1e-14, atol=1e-14)


def test_compiled_nlp_solver_equals_uncompiled():
    plain = ca.nlpsol("t_nlp", "ipopt", small_nlp(), IPOPT_OPTS)
    lib = compile_solver(plain, "t_nlp")
    compiled = ca.nlpsol("t_nlp", "ipopt", str(lib.path), IPOPT_OPTS)
    bounds = {"lbg": [0.0, -np.inf], "ubg": [np.inf, 4.0]}
    for p in ([1.0, 0.5], [1.5, 2.5], [-0.5, 1.0]):
        ref = plain(x0=[0.0, 0.0], p=p, **bounds)
        got = compiled(x0=[0.0, 0.0], p=p, **bounds)
        assert plain.stats()["success"] and compiled.stats()["success"]
        np.testing.assert_allclose(np.array(got["x"]).ravel(), np.array(ref["x"]).ravel(), rtol=0, atol=1e-8)
        np.testing.assert_allclose(float(got["f"]), float(ref["f"]), rtol=0, atol=1e-8)
    # the last p makes x0 + x1 >= p1 active (unconstrained optimum (-0.5, 0.25)): constraints are compiled too
    assert float(got["x"][0] + got["x"][1]) == pytest.approx(1.0, abs=1e-7)


def _fake_compiler(tmp_path: Path, body: str) -> Path:
    script = tmp_path / "fakecc"
    script.write_text("#!/bin/sh\n" + body)
    script.chmod(script.stat().st_mode | stat.S_IXUSR)
    return script


def test_failed_compile_names_the_library_and_the_first_errors(tmp_cache, tmp_path, monkeypatch):
    # writes half a library to the -o target, then fails with gcc-like messages
    script = _fake_compiler(tmp_path, 'for a; do out="$a"; done\n'
                            'printf "partial" > "$out"\n'
                            'echo "t_bad.c: In function f:" >&2\n'
                            'echo "t_bad.c:3:5: error: expected ; before }" >&2\n'
                            'echo "t_bad.c:9:1: error: unknown type name foo" >&2\n'
                            'exit 1\n')
    monkeypatch.setenv("CC", str(script))
    with pytest.raises(CompileError) as info:
        compile_library(small_function(), "t_bad")
    msg = str(info.value)
    assert "t_bad" in msg and "exit status 1" in msg
    assert "error: expected ; before }" in msg and "unknown type name foo" in msg
    assert info.value.name == "t_bad" and isinstance(info.value, RuntimeError)
    assert list(tmp_cache.iterdir()) == []  # no partial file, no library


def test_failing_compiler_without_output(tmp_cache, monkeypatch):
    monkeypatch.setenv("CC", "false")
    with pytest.raises(CompileError, match=r"compiling t_small with 'false' failed: exit status 1, no compiler output"):
        compile_library(small_function(), "t_small")
    assert list(tmp_cache.iterdir()) == []


def test_missing_compiler_is_a_clear_error(tmp_cache, tmp_path, monkeypatch):
    monkeypatch.setenv("CC", str(tmp_path / "no-such-cc"))
    with pytest.raises(CompileError, match="not found; install gcc or set CC") as info:
        compile_library(small_function(), "t_small")
    assert info.value.__cause__ is None and info.value.__suppress_context__  # no subprocess traceback
    assert list(tmp_cache.iterdir()) == []


def test_progress_callback_gets_what_and_an_estimate(tmp_cache):
    lines: list[str] = []
    lib = compile_library(small_function(), "t_small", progress=lines.append)
    assert len(lines) == 2
    assert lines[0].startswith("ltplan: compiling t_small (")
    assert f"({lib.source_kb} kB of C, about " in lines[0] and str(tmp_cache) in lines[0]
    assert lines[1].startswith("ltplan: compiled t_small in ") and lines[1].endswith(" s")
    compile_library(small_function(), "t_small", progress=lines.append)
    assert len(lines) == 2  # a cache hit is silent


def test_progress_goes_to_the_logger_and_to_stderr_on_request(monkeypatch, caplog, capsys):
    monkeypatch.setenv("LTPLAN_PROGRESS", "1")
    with caplog.at_level(logging.INFO, logger="ltplan.codegen"):
        compile_solver(ca.nlpsol("t_nlp", "ipopt", small_nlp(), IPOPT_OPTS), "t_nlp")
    logged = [r.getMessage() for r in caplog.records if r.name == "ltplan.codegen" and r.levelno == logging.INFO]
    assert len(logged) == 2 and logged[0].startswith("ltplan: compiling t_nlp (")
    err = capsys.readouterr().err.splitlines()
    assert err == logged
    # LTPLAN_PROGRESS=0: logger only, nothing printed
    monkeypatch.setenv("LTPLAN_PROGRESS", "0")
    caplog.clear()
    with caplog.at_level(logging.INFO, logger="ltplan.codegen"):
        compile_library(small_function(), "t_small")
    assert len([r for r in caplog.records if r.name == "ltplan.codegen"]) == 2
    assert capsys.readouterr().err == ""


def test_estimate_uses_the_rate_measured_on_the_last_compile(tmp_cache, monkeypatch):
    assert codegen.estimate_compile_s(1000) == pytest.approx(codegen.OVERHEAD_S + 1000 * codegen.DEFAULT_RATE_S_PER_KB)
    # let a tiny compile count as a rate measurement
    monkeypatch.setattr(codegen, "RATE_MIN_KB", 0)
    monkeypatch.setattr(codegen, "OVERHEAD_S", 0.0)
    lib = compile_library(small_function(), "t_small")
    rates = json.loads((tmp_cache / codegen.RATES_FILE).read_text())
    key = " ".join(("gcc",) + codegen.CFLAGS)
    assert rates[key] == pytest.approx(lib.compile_time_s / lib.source_kb)
    assert codegen.estimate_compile_s(1000) == pytest.approx(1000 * rates[key])
    # the next compile announces that estimate
    (tmp_cache / codegen.RATES_FILE).write_text(json.dumps({key: 0.5}))
    lines: list[str] = []
    compile_library(small_function(3.0), "t_other", progress=lines.append)
    assert f"about {max(1, round(0.5 * lib.source_kb))} s" in lines[0]
    # a corrupt rates file falls back to the default
    (tmp_cache / codegen.RATES_FILE).write_text("{not json")
    assert codegen.estimate_compile_s(1000) == pytest.approx(1000 * codegen.DEFAULT_RATE_S_PER_KB)


def test_cache_helpers_without_a_cache_directory(tmp_cache):
    assert not tmp_cache.exists()
    assert cache_entries() == [] and cache_size_bytes() == 0 and clear_cache() == 0
    assert not tmp_cache.exists()  # none of them creates it


def test_cache_helpers_list_size_and_clear(tmp_cache, monkeypatch):
    a = compile_library(small_function(1.0), "t_alpha")
    b = compile_solver(ca.nlpsol("t_nlp", "ipopt", small_nlp(), IPOPT_OPTS), "t_nlp")
    (tmp_cache / codegen.RATES_FILE).write_text("{}")
    stale = tmp_cache / "t_gone_0123.999.tmp"
    fresh = tmp_cache / "t_busy_0123.998.tmp"
    stale.write_text("x")
    fresh.write_text("x")
    old = time.time() - codegen.STALE_TMP_S - 10
    os.utime(stale, (old, old))
    entries = cache_entries()
    assert [e.name for e in entries] == ["t_alpha", "t_nlp"]
    assert all(isinstance(e, CacheEntry) for e in entries)
    assert [e.path for e in entries] == [a.path, b.path]
    assert [e.size_bytes for e in entries] == [a.path.stat().st_size, b.path.stat().st_size]
    assert entries[0].mtime == a.path.stat().st_mtime
    assert cache_size_bytes() == a.path.stat().st_size + b.path.stat().st_size
    assert clear_cache() == 4  # two libraries, the rates file, the stale partial file
    assert sorted(p.name for p in tmp_cache.iterdir()) == [fresh.name]  # a compile in progress is kept
    assert cache_entries() == [] and cache_size_bytes() == 0
    assert not compile_library(small_function(1.0), "t_alpha").cached  # really gone


def test_cache_location_follows_ltplan_cache(tmp_path, monkeypatch):
    monkeypatch.setenv("LTPLAN_CACHE", str(tmp_path / "elsewhere"))
    assert cache_dir(create=False) == tmp_path / "elsewhere" / "solvers"
    lib = compile_library(small_function(), "t_small")
    assert lib.path.parent == tmp_path / "elsewhere" / "solvers"
    monkeypatch.delenv("LTPLAN_CACHE")
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "xdg"))
    assert cache_dir(create=False) == tmp_path / "xdg" / "ltplan" / "solvers"


def test_interrupted_compile_leaves_no_partial_file(tmp_cache, tmp_path, monkeypatch):
    import signal

    # the fake compiler has written half a library when Ctrl-C arrives
    script = _fake_compiler(tmp_path, 'for a; do out="$a"; done\nprintf "partial" > "$out"\nexec sleep 10\n')
    monkeypatch.setenv("CC", str(script))

    def interrupt(signum, frame):
        raise KeyboardInterrupt

    previous = signal.signal(signal.SIGALRM, interrupt)
    try:
        signal.setitimer(signal.ITIMER_REAL, 0.5)
        t0 = time.monotonic()
        with pytest.raises(KeyboardInterrupt):
            compile_library(small_function(), "t_small")
        assert time.monotonic() - t0 < 5  # the compiler was stopped, not waited for
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, previous)
    assert list(tmp_cache.iterdir()) == []


def test_progress_is_printed_by_default_only_on_a_terminal(monkeypatch):
    import io

    class Terminal(io.StringIO):
        def isatty(self) -> bool:
            return True

    monkeypatch.delenv("LTPLAN_PROGRESS")
    tty, pipe = Terminal(), io.StringIO()
    monkeypatch.setattr("sys.stderr", tty)
    compile_library(small_function(1.0), "t_small")
    monkeypatch.setattr("sys.stderr", pipe)
    compile_library(small_function(2.0), "t_small")
    lines = tty.getvalue().splitlines()
    assert len(lines) == 2 and lines[0].startswith("ltplan: compiling t_small (") and "compiled t_small in" in lines[1]
    assert pipe.getvalue() == ""
