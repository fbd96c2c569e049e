"""C code generation of NLP solvers, compiled once and cached on disk.

CasADi writes the NLP's functions and all their derivatives as C (``generate_dependencies``);
gcc compiles them into a shared library that IPOPT then calls instead of CasADi's virtual
machine. The library is cached under ``$LTPLAN_CACHE/solvers`` (default
``~/.cache/ltplan/solvers``), keyed by the SHA-256 of the generated source, the compiler and the
compiler flags, so the compile is paid once per distinct problem, never inside the planning loop.

Compiler: ``$CC`` (default ``gcc``; it may carry arguments, e.g. ``CC="ccache gcc"``).

Progress: a compile of a large NLP takes 30-70 s, so one line is reported before gcc starts and
one after it finishes::

    ltplan: compiling ltplan_double_track_N25 (7151 kB of C, about 32 s; cached afterwards in ~/.cache/ltplan/solvers)
    ltplan: compiled ltplan_double_track_N25 in 31.4 s

Both lines always go to the :mod:`logging` logger ``ltplan.codegen`` (level INFO). They are also
given to the ``progress`` callback when one is passed, or else printed to stderr when stderr is a
terminal; ``LTPLAN_PROGRESS=1`` prints them even when it is not, ``LTPLAN_PROGRESS=0`` never.
A cache hit is silent (a DEBUG log record only).

Estimate: ``t = overhead + rate * size`` with ``size`` the generated source in kB; the rate
[s/kB] per compiler and flags is the one measured on the last large compile, stored in
``compile_rates.json`` in the cache directory (default :data:`DEFAULT_RATE_S_PER_KB`).

A failed compile (the compiler missing, or exiting non-zero) raises :class:`CompileError`,
which names the library and quotes the compiler's first error lines; nothing is left in the cache.
"""

from __future__ import annotations

import hashlib
import json
import logging
import os
import shlex
import subprocess
import sys
import tempfile
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

if TYPE_CHECKING:  # casadi is only needed by the caller's objects: `ltplan cache` stays light
    import casadi as ca

__all__ = ["CFLAGS", "CompiledLibrary", "CompileError", "CacheEntry", "cache_dir", "cache_entries",
           "cache_size_bytes", "clear_cache", "compile_solver", "compile_library", "estimate_compile_s"]

log = logging.getLogger(__name__)

#: gcc flags: -O1 compiles the large derivative code about twice as fast as -O2/-O3 (31 s vs 60-75 s
#: for the new planner at N = 25), which were measured at most 10 % faster per function call.
#: -fno-semantic-interposition lets gcc inline CasADi's small global helpers (``casadi_sq`` is
#: called ~2000 times in that code) instead of calling them through the PLT.
CFLAGS = ("-O1", "-fno-semantic-interposition", "-fPIC", "-shared")

#: Compile rate [s per kB of generated C] used before any compile was measured (gcc -O1 on the
#: 7.2 MB NLP of the new planner at N = 25 in about 31 s on a 2-core machine).
DEFAULT_RATE_S_PER_KB = 0.0045
#: Fixed cost of one compiler run [s] (process start, linking), added to ``rate * size``.
OVERHEAD_S = 0.3
#: Sources smaller than this [kB] do not update the stored rate (their time is mostly overhead).
RATE_MIN_KB = 200
#: A ``*.tmp`` file older than this [s] is a leftover of a killed compile; :func:`clear_cache`
#: removes it (a younger one may be another process's compile in progress).
STALE_TMP_S = 3600.0

RATES_FILE = "compile_rates.json"
Progress = Callable[[str], None]


class CompileError(RuntimeError):
    """A solver library could not be compiled: the compiler is missing or reported errors.

    ``str(exc)`` is the user-facing message; ``name`` is the library, ``compiler`` the command,
    ``details`` the compiler's first error lines (may be empty).
    """

    def __init__(self, name: str, compiler: str, reason: str, details: str = ""):
        self.name, self.compiler, self.reason, self.details = name, compiler, reason, details
        super().__init__(f"compiling {name} with {compiler!r} failed: {reason}"
                         + (f"\n{details}" if details else ""))


@dataclass(frozen=True)
class CompiledLibrary:
    """A compiled solver library: where it is, whether it came from the cache, compile time [s],
    size of the generated C source [kB]."""

    path: Path
    cached: bool
    compile_time_s: float
    source_kb: int


@dataclass(frozen=True)
class CacheEntry:
    """One compiled library in the cache: library ``name`` (without the key), ``path``, file size
    [bytes] and modification time ``mtime`` [s since the epoch, as ``os.stat``]."""

    name: str
    path: Path
    size_bytes: int
    mtime: float


def cache_dir(create: bool = True) -> Path:
    """The solver cache directory: ``$LTPLAN_CACHE/solvers``, else ``$XDG_CACHE_HOME/ltplan/solvers``,
    else ``~/.cache/ltplan/solvers``; created unless ``create=False``."""
    root = os.environ.get("LTPLAN_CACHE") or os.path.join(
        os.environ.get("XDG_CACHE_HOME") or os.path.join(Path.home(), ".cache"), "ltplan")
    path = Path(root) / "solvers"
    if create:
        path.mkdir(parents=True, exist_ok=True)
    return path


def cache_entries() -> list[CacheEntry]:
    """The compiled libraries (``*.so``) in the cache, sorted by name then age; ``[]`` when the
    directory does not exist. Creates nothing."""
    root = cache_dir(create=False)
    entries = []
    for path in _files(root, "*.so"):
        try:
            st = path.stat()
        except OSError:  # removed meanwhile
            continue
        stem = path.stem
        name = stem.rsplit("_", 1)[0] if "_" in stem else stem  # strip the key suffix
        entries.append(CacheEntry(name, path, st.st_size, st.st_mtime))
    return sorted(entries, key=lambda e: (e.name, e.mtime, e.path.name))


def cache_size_bytes() -> int:
    """Total size [bytes] of the compiled libraries in the cache (0 without a cache directory)."""
    return sum(e.size_bytes for e in cache_entries())


def clear_cache() -> int:
    """Remove the compiled libraries, the stored compile rates and stale partial files
    (``*.tmp`` older than :data:`STALE_TMP_S`) from the cache; returns the number of files
    removed (0 without a cache directory). The directory itself stays."""
    root = cache_dir(create=False)
    now = time.time()
    removed = 0
    candidates = _files(root, "*.so") + _files(root, RATES_FILE)
    for tmp in _files(root, "*.tmp"):
        try:
            if now - tmp.stat().st_mtime > STALE_TMP_S:
                candidates.append(tmp)
        except OSError:
            pass
    for path in candidates:
        try:
            path.unlink()
            removed += 1
        except FileNotFoundError:  # removed by another process meanwhile
            pass
    return removed


def estimate_compile_s(source_kb: float, compiler: str | None = None) -> float:
    """Expected compile time [s] of ``source_kb`` kB of C: ``OVERHEAD_S + rate * source_kb``
    with the rate stored for this compiler and :data:`CFLAGS` (default
    :data:`DEFAULT_RATE_S_PER_KB`)."""
    cc = compiler if compiler is not None else _compiler()
    rate = _load_rates(cache_dir(create=False)).get(_flags_key(cc), DEFAULT_RATE_S_PER_KB)
    return OVERHEAD_S + rate * source_kb


def compile_solver(solver: ca.Function, name: str, progress: Progress | None = None) -> CompiledLibrary:
    """Generate C for an ``nlpsol`` solver's NLP functions (and derivatives) and compile it.

    Load the result with ``ca.nlpsol(name, plugin, str(lib.path), opts)``. ``progress``: called
    with the two progress lines (see the module docstring); default: logger and stderr.
    Raises :class:`CompileError` when the compile fails.
    """
    return _compile(lambda filename: solver.generate_dependencies(filename), name, progress)


def compile_library(function: ca.Function, name: str, progress: Progress | None = None,
                    compile_flags: tuple[str, ...] = (), link_flags: tuple[str, ...] = (),
                    patch: Callable[[str], str] | None = None) -> CompiledLibrary:
    """Generate C for a plain CasADi ``function`` and compile it (load with
    ``ca.external(function.name(), str(lib.path))``). ``progress`` and errors as :func:`compile_solver`.

    ``compile_flags`` (e.g. ``-I`` directories) go before the source, ``link_flags`` (``-L``,
    ``-l``, rpath) after it; both are part of the cache key. ``patch``: applied to the generated
    source before it is hashed and compiled (it may raise :class:`CompileError`)."""
    def generate(filename: str) -> None:
        function.generate(filename)
        if patch is not None:
            path = Path(filename)
            path.write_text(patch(path.read_text(encoding="utf-8")), encoding="utf-8")

    return _compile(generate, name, progress, tuple(compile_flags), tuple(link_flags))


# -- internals ---------------------------------------------------------------------------------

def _compiler() -> str:
    return os.environ.get("CC") or "gcc"


def _flags_key(cc: str) -> str:
    """Compiler and flags as one string; part of the cache key (unchanged format)."""
    return " ".join((cc,) + tuple(CFLAGS))


def _files(root: Path, pattern: str) -> list[Path]:
    try:
        return [p for p in root.glob(pattern) if p.is_file()]
    except OSError:
        return []


def _load_rates(root: Path) -> dict[str, float]:
    try:
        data = json.loads((root / RATES_FILE).read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return {}
    if not isinstance(data, dict):
        return {}
    return {k: float(v) for k, v in data.items()
            if isinstance(v, (int, float)) and not isinstance(v, bool) and 0 < v < 10}


def _store_rate(root: Path, key: str, seconds: float, source_kb: float) -> None:
    """Remember ``(seconds - overhead) / kB`` for this compiler and flags (best effort)."""
    if source_kb < RATE_MIN_KB or seconds <= OVERHEAD_S:
        return
    rates = _load_rates(root)
    rates[key] = (seconds - OVERHEAD_S) / source_kb
    tmp = root / f"{RATES_FILE}.{os.getpid()}.tmp"
    try:
        tmp.write_text(json.dumps(rates, indent=1) + "\n", encoding="utf-8")
        os.replace(tmp, root / RATES_FILE)
    except OSError:
        tmp.unlink(missing_ok=True)


def _reporter(progress: Progress | None) -> Progress:
    """Send a progress line to the logger and to ``progress`` (or stderr, see the module doc)."""
    setting = os.environ.get("LTPLAN_PROGRESS", "").strip().lower()
    if progress is None:
        if setting in ("1", "yes", "true", "on"):
            to_stderr = True
        elif setting in ("0", "no", "false", "off"):
            to_stderr = False
        else:
            to_stderr = bool(getattr(sys.stderr, "isatty", lambda: False)())
        if to_stderr:
            def progress(msg: str) -> None:
                print(msg, file=sys.stderr, flush=True)

    def report(msg: str) -> None:
        log.info(msg)
        if progress is not None:
            progress(msg)

    return report


def _short_path(path: Path) -> str:
    home = str(Path.home())
    s = str(path)
    return "~" + s[len(home):] if home not in ("", "/") and s.startswith(home + os.sep) else s


def _first_errors(stderr: str, max_lines: int = 6) -> str:
    """The compiler's first error lines: from the first line with ``error`` on, else its start."""
    lines = [ln.rstrip() for ln in stderr.splitlines() if ln.strip()]
    start = next((i for i, ln in enumerate(lines) if "error" in ln.lower()), 0)
    picked = [ln if len(ln) <= 300 else ln[:297] + "..." for ln in lines[start:start + max_lines]]
    more = len(lines) - start - len(picked)
    return "\n".join(["  " + ln for ln in picked] + ([f"  ... ({more} more lines)"] if more > 0 else []))


#: Serialises code generation (it changes the working directory); compilers run in parallel.
_GENERATE_LOCK = threading.Lock()


def _compile(generate, name: str, progress: Progress | None, compile_flags: tuple[str, ...] = (),
             link_flags: tuple[str, ...] = ()) -> CompiledLibrary:
    cc = _compiler()
    report = _reporter(progress)
    try:
        argv0 = shlex.split(cc)
    except ValueError as exc:
        raise CompileError(name, cc, f"cannot parse $CC ({exc})") from None
    if not argv0:
        raise CompileError(name, cc, "$CC is empty")
    with tempfile.TemporaryDirectory(prefix="ltplan-cg-") as tmp:
        with _GENERATE_LOCK:  # the working directory is the process's: one generation at a time
            cwd = os.getcwd()
            try:
                os.chdir(tmp)  # CasADi writes generated code into the working directory
                generate(f"{name}.c")
            finally:
                os.chdir(cwd)
        src = Path(tmp) / f"{name}.c"
        text = src.read_bytes()
        source_kb = len(text) // 1024
        key = _flags_key(cc)
        extra = " ".join(compile_flags + link_flags)
        digest = hashlib.sha256(text + key.encode() + (f" {extra}".encode() if extra else b"")).hexdigest()[:20]
        try:
            root = cache_dir()
        except OSError as exc:
            raise CompileError(name, cc, f"cannot create the cache directory {cache_dir(create=False)} "
                                         f"({exc.strerror or exc}); set LTPLAN_CACHE to a writable directory") from None
        target = root / f"{name}_{digest}.so"
        if target.exists():
            log.debug("using cached %s (%s)", name, target)
            return CompiledLibrary(target, True, 0.0, source_kb)
        estimate = estimate_compile_s(source_kb, cc)
        report(f"ltplan: compiling {name} ({source_kb} kB of C, about {max(1, round(estimate))} s; "
               f"cached afterwards in {_short_path(root)})")
        partial = target.with_suffix(f".{os.getpid()}.tmp")
        t0 = time.perf_counter()
        try:
            proc = subprocess.run([*argv0, *CFLAGS, *compile_flags, str(src), "-o", str(partial), *link_flags],
                                  capture_output=True, text=True, errors="replace")
        except FileNotFoundError:
            raise CompileError(name, cc, f"compiler {argv0[0]!r} not found; install gcc or set CC "
                                         "to a C compiler") from None
        except PermissionError:
            raise CompileError(name, cc, f"compiler {argv0[0]!r} is not executable") from None
        except BaseException:  # Ctrl-C / SIGTERM during the compile: leave no partial file
            partial.unlink(missing_ok=True)
            raise
        elapsed = time.perf_counter() - t0
        if proc.returncode != 0 or not partial.is_file():
            partial.unlink(missing_ok=True)
            status = (f"exit status {proc.returncode}" if proc.returncode >= 0
                      else f"killed by signal {-proc.returncode}")
            if proc.returncode == 0:
                status = "exit status 0 but no library was written"
            details = _first_errors(proc.stderr or proc.stdout or "")
            raise CompileError(name, cc, status + ("" if details else ", no compiler output"), details)
        os.replace(partial, target)  # atomic: concurrent runs never load a half-written file
        _store_rate(root, key, elapsed, source_kb)
        report(f"ltplan: compiled {name} in {elapsed:.1f} s")
        return CompiledLibrary(target, False, elapsed, source_kb)
