"""Typed, validated access to TOML tables, shared by the vehicle and scenario loaders.

A :class:`Table` wraps one TOML table (a ``dict``) with the file name and the dotted path of the
table, so that every error names ``file: table.key = value: reason``. Unknown keys are errors:
after reading, :meth:`Table.finish` rejects any key that was not asked for, with a "did you
mean" hint for near misses. Numbers must be finite and at most :data:`MAX_MAGNITUDE` in
magnitude; strings must not contain NUL characters.
"""

from __future__ import annotations

import difflib
import math
import re
import tomllib
from pathlib import Path
from typing import Any

from .errors import InputError


def load_toml(path: Path) -> dict[str, Any]:
    """Read a TOML file; a syntax error or unreadable file becomes an :class:`InputError`."""
    try:
        text = Path(path).read_text(encoding="utf-8")
    except FileNotFoundError:
        raise InputError(str(path), "", "file not found") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise InputError(str(path), "", f"cannot read file ({exc})") from None
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise InputError(Path(path).name, "", f"malformed TOML: {exc}") from None


#: Largest magnitude a number in a vehicle or scenario file may have. Far beyond every
#: physical value the files hold (the largest are powers ~1e5 W and stiffnesses ~1e6 N m/rad),
#: it keeps products and squares of inputs far from floating-point overflow.
MAX_MAGNITUDE = 1e12

_BARE_KEY = re.compile(r"[A-Za-z0-9_-]+")


def key_name(key: object) -> str:
    """A key as it is written in TOML: bare if it can be, else quoted (so that a key with
    spaces, control characters or line breaks cannot break the one-line message)."""
    text = str(key)
    if _BARE_KEY.fullmatch(text):
        return text
    return '"' + text.encode("unicode_escape").decode("ascii").replace('"', '\\"') + '"'


class Table:
    """One TOML table with validated getters.

    Parameters
    ----------
    data: the table's contents.
    source: file name used in messages.
    path: dotted name of this table inside the file ("" for the top level).
    """

    def __init__(self, data: Any, source: str, path: str = ""):
        if not isinstance(data, dict):
            raise InputError(source, path or "(top level)", "must be a table", type(data).__name__)
        self.data = data
        self.source = source
        self.path = path
        self._used: set[str] = set()

    # -- helpers -----------------------------------------------------------------------
    def field(self, key: str) -> str:
        return f"{self.path}.{key}" if self.path else key

    def error(self, key: str, reason: str, value: object = ...) -> InputError:
        return InputError(self.source, self.field(key), reason, value)

    def has(self, key: str) -> bool:
        return key in self.data

    def _get(self, key: str, default: Any) -> Any:
        self._used.add(key)
        if key not in self.data:
            if default is _REQUIRED:
                raise self.error(key, "missing required field")
            return default
        return self.data[key]

    def expect(self, keys: tuple[str, ...]) -> "Table":
        """Declare the keys this table may hold and reject any other at once.

        Checking before reading means a misspelt required key is reported as unknown (with a
        "did you mean"), not as missing.
        """
        for key in self.data:
            if key not in keys:
                hint = difflib.get_close_matches(key, keys, n=1)
                reason = "unknown key" + (f" (did you mean '{hint[0]}'?)" if hint else "")
                raise InputError(self.source, self.field(key_name(key)),
                                 f"{reason}; known keys: {', '.join(sorted(keys))}")
        return self

    # -- typed getters -----------------------------------------------------------------
    def number(
        self,
        key: str,
        default: Any = ...,
        *,
        positive: bool = False,
        nonnegative: bool = False,
        lo: float | None = None,
        hi: float | None = None,
    ) -> float:
        """A finite real number, optionally with sign or range checks."""
        value = self._get(key, _REQUIRED if default is ... else default)
        if key not in self.data:
            return value
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise self.error(key, f"must be a number, not {type(value).__name__}", value)
        try:
            value = float(value)
        except OverflowError:  # an integer beyond the float range
            raise self.error(key, "is out of range (too large for a number)", value) from None
        if not math.isfinite(value):
            raise self.error(key, "must be a finite number", value)
        if abs(value) > MAX_MAGNITUDE:
            raise self.error(key, f"is implausibly large (the limit is {MAX_MAGNITUDE:g} in magnitude)", value)
        if positive and value <= 0:
            raise self.error(key, "must be positive", value)
        if nonnegative and value < 0:
            raise self.error(key, "must not be negative", value)
        if lo is not None and value < lo:
            raise self.error(key, f"must be >= {lo:g}", value)
        if hi is not None and value > hi:
            raise self.error(key, f"must be <= {hi:g}", value)
        return value

    def integer(self, key: str, default: Any = ..., *, lo: int | None = None, hi: int | None = None) -> int:
        value = self._get(key, _REQUIRED if default is ... else default)
        if key not in self.data:
            return value
        if isinstance(value, bool) or not isinstance(value, int):
            raise self.error(key, f"must be an integer, not {type(value).__name__}", value)
        if lo is not None and value < lo:
            raise self.error(key, f"must be >= {lo}", value)
        if hi is not None and value > hi:
            raise self.error(key, f"must be <= {hi}", value)
        return value

    def string(self, key: str, default: Any = ..., *, choices: tuple[str, ...] | None = None) -> str:
        value = self._get(key, _REQUIRED if default is ... else default)
        if key not in self.data:
            return value
        if not isinstance(value, str):
            raise self.error(key, f"must be a string, not {type(value).__name__}", value)
        if "\x00" in value:  # never meaningful; a path with one cannot be opened
            raise self.error(key, "must not contain NUL characters", value)
        if choices is not None and value not in choices:
            raise self.error(key, f"must be one of {', '.join(choices)}", value)
        return value

    def boolean(self, key: str, default: Any = ...) -> bool:
        value = self._get(key, _REQUIRED if default is ... else default)
        if key not in self.data:
            return value
        if not isinstance(value, bool):
            raise self.error(key, f"must be true or false, not {type(value).__name__}", value)
        return value

    def numbers(self, key: str, default: Any = ..., *, length: int | None = None) -> tuple[float, ...]:
        """A list of finite numbers (optionally of a fixed length)."""
        value = self._get(key, _REQUIRED if default is ... else default)
        if key not in self.data:
            return value
        if not isinstance(value, list):
            raise self.error(key, f"must be a list of numbers, not {type(value).__name__}", value)
        out = []
        for item in value:
            if isinstance(item, bool) or not isinstance(item, (int, float)) or not _finite_float(item):
                raise self.error(key, "must be a list of finite numbers", value)
            if abs(float(item)) > MAX_MAGNITUDE:
                raise self.error(key, f"holds an implausibly large number (the limit is {MAX_MAGNITUDE:g})", value)
            out.append(float(item))
        if length is not None and len(out) != length:
            raise self.error(key, f"must have {length} entries, not {len(out)}", value)
        return tuple(out)

    def table(self, key: str, required: bool = True, keys: tuple[str, ...] | None = None) -> "Table | None":
        """A sub-table; with ``keys``, its allowed keys are checked at once (see :meth:`expect`)."""
        self._used.add(key)
        if key not in self.data:
            if required:
                raise self.error(key, "missing required table")
            return None
        sub = Table(self.data[key], self.source, self.field(key))
        return sub.expect(keys) if keys is not None else sub

    def tables(self, key: str) -> list["Table"]:
        """An array of tables (``[[key]]``); empty if absent."""
        self._used.add(key)
        value = self.data.get(key, [])
        if not isinstance(value, list):
            raise self.error(key, "must be an array of tables ([[...]])", value)
        return [Table(item, self.source, f"{self.field(key)}[{i}]") for i, item in enumerate(value)]

    def finish(self) -> None:
        """Reject keys that no getter asked for (typos, unknown options)."""
        for key in self.data:
            if key not in self._used:
                hint = difflib.get_close_matches(key, sorted(self._used), n=1)
                reason = "unknown key" + (f" (did you mean '{hint[0]}'?)" if hint else "")
                known = ", ".join(sorted(self._used))
                raise InputError(self.source, self.field(key_name(key)), f"{reason}; known keys: {known}")


def _finite_float(value: int | float) -> bool:
    try:
        return math.isfinite(float(value))
    except OverflowError:
        return False


_REQUIRED = object()
