"""C code generation of NLP solvers, compiled once and cached on disk.

CasADi writes the NLP's functions and all their derivatives as C (``generate_dependencies``);
gcc compiles them into a shared library that IPOPT then calls instead of CasADi's virtual
machine. The library is cached under ``$LTPLAN_CACHE`` (default ``~/.cache/ltplan``), keyed by
the SHA-256 of the generated source and the compiler flags, so the compile is paid once per
distinct problem (and reported), never inside the planning loop.
"""

from __future__ import annotations

import hashlib
import os
import subprocess
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

import casadi as ca

#: gcc flags: -O1 compiles the large derivative code about twice as fast as -O2/-O3 (31 s vs 60-75 s
#: for the new planner at N = 25), which were measured at most 10 % faster per function call.
#: -fno-semantic-interposition lets gcc inline CasADi's small global helpers (``casadi_sq`` is
#: called ~2000 times in that code) instead of calling them through the PLT.
CFLAGS = ("-O1", "-fno-semantic-interposition", "-fPIC", "-shared")


@dataclass(frozen=True)
class CompiledLibrary:
    """A compiled solver library: where it is, whether it came from the cache, compile time."""

    path: Path
    cached: bool
    compile_time_s: float
    source_kb: int


def cache_dir() -> Path:
    root = os.environ.get("LTPLAN_CACHE") or os.path.join(
        os.environ.get("XDG_CACHE_HOME") or os.path.join(Path.home(), ".cache"), "ltplan")
    path = Path(root) / "solvers"
    path.mkdir(parents=True, exist_ok=True)
    return path


def compile_solver(solver: ca.Function, name: str) -> CompiledLibrary:
    """Generate C for an ``nlpsol`` solver's NLP functions (and derivatives) and compile it."""
    return _compile(lambda filename: solver.generate_dependencies(filename), name)


def compile_library(function: ca.Function, name: str) -> CompiledLibrary:
    """Generate C for a plain CasADi ``function`` and compile it (load with ``ca.external``)."""
    return _compile(lambda filename: function.generate(filename), name)


def _compile(generate, name: str) -> CompiledLibrary:
    cc = os.environ.get("CC", "gcc")
    with tempfile.TemporaryDirectory(prefix="ltplan-cg-") as tmp:
        cwd = os.getcwd()
        try:
            os.chdir(tmp)  # CasADi writes generated code into the working directory
            generate(f"{name}.c")
        finally:
            os.chdir(cwd)
        src = Path(tmp) / f"{name}.c"
        text = src.read_bytes()
        digest = hashlib.sha256(text + " ".join((cc,) + CFLAGS).encode()).hexdigest()[:20]
        target = cache_dir() / f"{name}_{digest}.so"
        if target.exists():
            return CompiledLibrary(target, True, 0.0, len(text) // 1024)
        t0 = time.perf_counter()
        partial = target.with_suffix(f".{os.getpid()}.tmp")
        proc = subprocess.run([cc, *CFLAGS, str(src), "-o", str(partial)], capture_output=True, text=True)
        if proc.returncode != 0:
            partial.unlink(missing_ok=True)
            raise RuntimeError(f"compiling {name} failed: {proc.stderr.strip()[:500]}")
        os.replace(partial, target)  # atomic: concurrent runs never load a half-written file
        return CompiledLibrary(target, False, time.perf_counter() - t0, len(text) // 1024)
