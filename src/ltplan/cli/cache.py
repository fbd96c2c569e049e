"""``ltplan cache``: the compiled-solver cache (:func:`ltplan.codegen.cache_dir`): where it is,
its entries and their size; ``--clear`` deletes them. Only the files ltplan writes there
(compiled libraries ``*.so`` and interrupted compiles ``*.tmp``) are listed or deleted."""

from __future__ import annotations

import argparse
import datetime as dt
from pathlib import Path

from ..errors import InputError
from .common import EXIT_OK, format_table, make_subparser

#: The files ltplan's code generation writes into the cache directory.
PATTERNS = ("*.so", "*.tmp")


def add_parser(subparsers) -> None:
    p = make_subparser(
        subparsers, "cache", help="show or clear the cache of compiled planner solvers",
        description=("The planners' NLPs compiled to C are cached (one shared library per problem), so the\n"
                     "compile is paid once. Shows the cache directory, every entry with its size and date,\n"
                     "and the total. The directory is $LTPLAN_CACHE/solvers (default ~/.cache/ltplan/solvers).\n"
                     "--clear deletes the entries; the next run compiles what it needs again."),
        epilog="examples:\n  ltplan cache\n  ltplan cache --clear")
    p.add_argument("--clear", action="store_true", help="delete every cached solver")
    p.set_defaults(handler=cmd_cache)


def entries(directory: Path) -> list[tuple[Path, int, float]]:
    """``(file, size [bytes], modification time [s since the epoch])`` of the cache files in
    ``directory``, oldest first (files removed meanwhile by a concurrent run are left out)."""
    found = []
    for f in {f for pattern in PATTERNS for f in directory.glob(pattern)}:
        try:
            st = f.stat()
        except FileNotFoundError:
            continue
        found.append((f, st.st_size, st.st_mtime))
    return sorted(found, key=lambda e: (e[2], e[0].name))


def _size(n_bytes: int) -> str:
    return f"{n_bytes / 1e6:.1f} MB" if n_bytes >= 1e5 else f"{n_bytes / 1e3:.0f} kB"


def cmd_cache(args: argparse.Namespace) -> int:
    from ..codegen import cache_dir

    directory = cache_dir()
    files = entries(directory)
    total = sum(size for _, size, _ in files)
    if args.clear:
        removed = 0
        for f, _, _ in files:
            try:
                f.unlink()
                removed += 1
            except FileNotFoundError:  # removed by a concurrent run
                pass
            except OSError as exc:
                raise InputError("", "--clear", f"cannot delete {f.name} ({exc.strerror or exc})") from None
        print(f"Cleared {directory}/: {removed} entr{'y' if removed == 1 else 'ies'}, {_size(total)} freed.")
        return EXIT_OK
    print(f"Solver cache {directory}/: {len(files)} entr{'y' if len(files) == 1 else 'ies'}, {_size(total)}")
    if files:
        rows = [(f.name, _size(size), dt.datetime.fromtimestamp(mtime).strftime("%Y-%m-%d %H:%M"))
                for f, size, mtime in files]
        print(format_table(("entry", "size", "written"), rows, right=(False, True, False)))
        print("Clear it with: ltplan cache --clear")
    return EXIT_OK
