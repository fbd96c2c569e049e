"""What every ``ltplan`` subcommand shares: exit statuses, the parser plumbing (one-line errors),
option helpers and checks, and plain-text output (tables, progress line).

Nothing here imports the numerical packages at module level, so ``ltplan --help`` stays fast.
"""

from __future__ import annotations

import argparse
import math
import os
import sys
import time
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

from ..errors import InputError

PROG = "ltplan"

# Exit statuses.
EXIT_OK = 0
EXIT_FAILURE = 1      # a computation failed (e.g. an integrator); the message says which
EXIT_USAGE = 2        # bad input: options, vehicle or scenario files
EXIT_INTERRUPTED = 130


# -- parser plumbing: one-line errors instead of argparse's usage dump ---------------------------

class UsageError(Exception):
    """An argparse error (unknown option, missing or malformed value), reported as one line."""


class Parser(argparse.ArgumentParser):
    def error(self, message: str):  # type: ignore[override]
        raise UsageError(f"{message} (see '{self.prog} --help')")


class Formatter(argparse.RawDescriptionHelpFormatter):
    """Keeps the description's line breaks and shows each option's default (unless None)."""

    def _get_help_string(self, action: argparse.Action) -> str:
        text = action.help or ""
        if "%(default)" not in text and action.default not in (None, argparse.SUPPRESS) and action.option_strings:
            text += " (default: %(default)s)"
        return text


def make_subparser(subparsers, name: str, help: str, description: str, epilog: str = "") -> argparse.ArgumentParser:
    """A subcommand parser with this CLI's error handling and help layout."""
    parser = subparsers.add_parser(name, help=help, description=description, epilog=epilog,
                                   formatter_class=Formatter, allow_abbrev=False)
    parser.set_defaults(command_prog=parser.prog)
    return parser


def error_line(message: str) -> None:
    print(f"{PROG}: error: {' '.join(str(message).split())}", file=sys.stderr)


# -- option helpers shared by subcommands --------------------------------------------------------

def add_vehicle_options(parser: argparse.ArgumentParser, default: str = "suv") -> None:
    """``--vehicle NAME_OR_FILE`` and ``--cg-factor F``."""
    parser.add_argument("--vehicle", default=default, metavar="NAME_OR_FILE",
                        help="preset vehicle (suv, sedan, van) or a vehicle .toml file")
    add_cg_factor_option(parser)


def add_cg_factor_option(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--cg-factor", type=float, default=1.0, metavar="F",
                        help="scale the CG height, h_cg -> F h_cg (paper: 0.95 and 1.05); "
                             "mass, inertia and roll centres stay")


def add_out_option(parser: argparse.ArgumentParser, default: str) -> None:
    parser.add_argument("--out", default=default, metavar="DIR",
                        help="output directory (created if missing; existing files are overwritten)")


def check_finite(option: str, value: float) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise InputError("", option, "must be a finite number", value)
    return float(value)


def check_positive(option: str, value: float) -> float:
    """``value`` if finite and > 0, else ``InputError('--speed = -3: must be positive')``."""
    value = check_finite(option, value)
    if value <= 0:
        raise InputError("", option, "must be positive", value)
    return value


def check_open_range(option: str, value: float, low: float, high: float, what: str = "") -> float:
    """``value`` if finite and ``low < value < high``; ``what`` describes the bounds (with units)."""
    value = check_finite(option, value)
    if not low < value < high:
        raise InputError("", option, f"must be between {what or f'{low:g} and {high:g}'} (exclusive)", value)
    return value


def as_option_error(exc: InputError, fields: dict[str, str]) -> InputError:
    """An option-level error (no source file) about ``field`` renamed to the option that set it
    (``fields = {"horizon": "--horizon"}``); other errors unchanged."""
    if not exc.source and exc.field in fields:
        return InputError("", fields[exc.field], exc.reason, exc.value)
    return exc


def load_vehicle_option(spec: str, cg_factor: float, option: str = "--vehicle"):
    """Load a vehicle named by an option; option-level problems name the option."""
    from ..vehicle import load_vehicle

    check_positive("--cg-factor", cg_factor)
    try:
        return load_vehicle(spec, cg_factor)
    except InputError as exc:
        raise as_option_error(exc, {"vehicle": option}) from None


def make_out_dir(path: str | Path, option: str = "--out") -> Path:
    out = Path(path)
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise InputError("", option, f"cannot create the directory ({exc.strerror or exc})", str(out)) from None
    if not os.access(out, os.W_OK):
        raise InputError("", option, "directory is not writable", str(out))
    return out


# -- output --------------------------------------------------------------------------------------

def format_table(headers: Sequence[str], rows: Sequence[Sequence[Any]], right: Sequence[bool] | None = None,
                 indent: str = "  ") -> str:
    """Plain-text table; columns right-aligned where ``right[i]`` (default: numbers right)."""
    cells = [[str(c) for c in row] for row in rows]
    if right is None:
        right = [all(isinstance(row[i], (int, float)) for row in rows) if rows else False
                 for i in range(len(headers))]
    widths = [max([len(h)] + [len(r[i]) for r in cells]) for i, h in enumerate(headers)]

    def line(items):
        return indent + "  ".join(s.rjust(w) if r else s.ljust(w) for s, w, r in zip(items, widths, right)).rstrip()

    return "\n".join([line(headers), indent + "  ".join("-" * w for w in widths)] + [line(r) for r in cells])


def pct(x: float | None) -> str:
    return "n/a" if x is None or not math.isfinite(x) else f"{100 * x:.1f} %"


def progress_printer(indent: str) -> Callable[[int, int, dict], None]:
    """A one-line progress display (carriage return), at most about ten updates a second; one
    line per 10 % when stdout is not a terminal."""
    state = {"last": 0.0, "decile": -1}
    tty = sys.stdout.isatty()

    def show(step: int, total: int, row: dict) -> None:
        now = time.perf_counter()
        text = (f"{indent}[{'#' * int(30 * step / total):<30}] step {step}/{total}  t = {row['t']:5.1f} s  "
                f"s = {row['s']:6.1f} m  solve {row['solve_time'] * 1e3:5.1f} ms")
        if tty:
            if step == total or now - state["last"] >= 0.1:
                state["last"] = now
                print("\r" + text, end="", flush=True)
        elif (decile := 10 * step // total) != state["decile"]:
            state["decile"] = decile
            print(text, flush=True)

    return show
