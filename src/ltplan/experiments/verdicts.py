"""Verdicts on the paper's claims: a measured value against a chosen criterion, in one rounding.

A :class:`Check` compares one measured number with its criterion *after* rounding both to the
digits it reports, so its text and its outcome can never disagree ("2.00x against <= 2.00x" is
met; "2.01x" is not). A :class:`SpreadCheck` judges a quantity measured several times (solve-time
ratios): met if the whole spread of the repeats meets the criterion, missed if none of it does,
undecided if the spread straddles it. :func:`judge` turns a finding's checks into its verdict
and a sentence that gives the reason.
"""

from __future__ import annotations

import math
import operator
from dataclasses import dataclass

import numpy as np

REPRODUCED = "reproduced"
NOT_REPRODUCED = "not reproduced"
UNDECIDED = "undecided"
NOT_CHECKED = "not checked"
VERDICTS = (REPRODUCED, NOT_REPRODUCED, UNDECIDED, NOT_CHECKED)

_OPS = {"<=": operator.le, "<": operator.lt, ">=": operator.ge, ">": operator.gt}


def _num(x: float, digits: int) -> str:
    """``x`` with ``digits`` decimals; never ``-0.00``."""
    text = f"{x:.{digits}f}"
    return text[1:] if text.startswith("-") and float(text) == 0 else text


def _with_unit(text: str, unit: str) -> str:
    return text + ("" if not unit else unit if unit == "x" else f" {unit}")


@dataclass(frozen=True)
class Check:
    """``what`` (measured ``value``) ``op`` ``limit``, both rounded to ``digits`` decimals.

    ``op`` is one of ``<=``, ``<``, ``>=``, ``>``, or ``is`` for a yes/no fact (``value`` and
    ``limit`` booleans, e.g. "collided is False"). ``margin`` is the distance to the limit on the
    side that meets it (negative: missed), in the same rounding.
    """

    what: str
    value: float | bool
    op: str
    limit: float | bool
    unit: str = ""
    digits: int = 2

    def __post_init__(self) -> None:
        if self.op != "is" and self.op not in _OPS:
            raise ValueError(f"unknown comparison {self.op!r}")

    @property
    def passed(self) -> bool:
        if self.op == "is":
            return bool(self.value) == bool(self.limit)
        v = float(self.value)
        if not math.isfinite(v):
            return False
        return _OPS[self.op](round(v, self.digits), round(float(self.limit), self.digits))

    @property
    def margin(self) -> float | None:
        if self.op == "is" or not math.isfinite(float(self.value)):
            return None
        v, lim = round(float(self.value), self.digits), round(float(self.limit), self.digits)
        return round(lim - v if self.op in ("<=", "<") else v - lim, self.digits)

    def measured_text(self) -> str:
        if self.op == "is":
            return "yes" if self.value else "no"
        return _with_unit(_num(float(self.value), self.digits), self.unit)

    def criterion_text(self) -> str:
        if self.op == "is":
            return "yes" if self.limit else "no"
        return _with_unit(f"{self.op} {_num(float(self.limit), self.digits)}", self.unit)

    def margin_text(self) -> str:
        m = self.margin
        if m is None:
            return "-"
        sign = "+" if m > 0 else ("-" if m < 0 else "")
        return _with_unit(sign + _num(abs(m), self.digits), self.unit)

    def text(self) -> str:
        """One clause: ``peak |a_y| of particle 0.29 g against <= 0.30 g (margin +0.01 g): met``."""
        if self.op == "is":
            return f"{self.what}: {self.measured_text()} (criterion: {self.criterion_text()}): " \
                   f"{'met' if self.passed else 'missed'}"
        return (f"{self.what} {self.measured_text()} against {self.criterion_text()} (margin "
                f"{self.margin_text()}): {'met' if self.passed else 'missed'}")

    def as_dict(self) -> dict:
        value = self.value if isinstance(self.value, bool) else float(self.value)
        return {"what": self.what, "value": value, "op": self.op, "limit": self.limit, "unit": self.unit,
                "digits": self.digits, "margin": self.margin, "passed": self.passed, "text": self.text(),
                "measured_text": self.measured_text(), "criterion_text": self.criterion_text(),
                "margin_text": self.margin_text()}


@dataclass(frozen=True)
class SpreadCheck:
    """A criterion on a quantity measured ``len(samples)`` times (>= ``min_samples`` to decide).

    The median is reported, and the spread is the middle half of the samples (25th to 75th
    percentile, linear interpolation), with the full range beside it. ``passed``: True if the
    whole middle half meets the criterion, False if none of it does, None (undecided) if it
    straddles the criterion or there are too few samples. Rounded to ``digits`` throughout.
    """

    what: str
    samples: tuple[float, ...]
    op: str
    limit: float
    unit: str = ""
    digits: int = 2
    min_samples: int = 5

    def __post_init__(self) -> None:
        if self.op not in _OPS:
            raise ValueError(f"unknown comparison {self.op!r}")

    def _r(self, x: float) -> float:
        return round(float(x), self.digits)

    @property
    def median(self) -> float:
        return float(np.median(self.samples))

    @property
    def spread(self) -> tuple[float, float]:
        return float(np.percentile(self.samples, 25)), float(np.percentile(self.samples, 75))

    @property
    def passed(self) -> bool | None:
        if len(self.samples) < self.min_samples or not all(math.isfinite(x) for x in self.samples):
            return None
        ok = _OPS[self.op]
        lo, hi = self.spread
        lim = self._r(self.limit)
        results = {ok(self._r(lo), lim), ok(self._r(hi), lim)}
        return results.pop() if len(results) == 1 else None

    @property
    def margin(self) -> float:
        """Margin of the median (positive: on the side that meets the criterion)."""
        m, lim = self._r(self.median), self._r(self.limit)
        return round(lim - m if self.op in ("<=", "<") else m - lim, self.digits)

    def _f(self, x: float) -> str:
        return _with_unit(_num(x, self.digits), self.unit)

    def measured_text(self) -> str:
        lo, hi = self.spread
        return f"median {self._f(self.median)} (middle half {self._f(lo)} to {self._f(hi)}, {len(self.samples)} passes)"

    def criterion_text(self) -> str:
        return f"{self.op} {self._f(self.limit)}"

    def margin_text(self) -> str:
        m = self.margin
        return _with_unit(("+" if m > 0 else "-" if m < 0 else "") + _num(abs(m), self.digits), self.unit)

    def text(self) -> str:
        n, f = len(self.samples), self._f
        lo, hi = self.spread
        head = (f"{self.what}: median {f(self.median)} over {n} repeat{'s' if n != 1 else ''} (middle half "
                f"{f(lo)} to {f(hi)}, range {f(min(self.samples))} to {f(max(self.samples))}) against "
                f"{self.criterion_text()} (margin of the median {self.margin_text()})")
        if n < self.min_samples:
            return head + f": undecided, {n} of the {self.min_samples} repeats needed"
        verdict = {True: "met by the whole middle half", False: "missed by the whole middle half",
                   None: "undecided, the middle half straddles the criterion"}[self.passed]
        return f"{head}: {verdict}"

    def as_dict(self) -> dict:
        lo, hi = self.spread
        return {"what": self.what, "samples": [float(x) for x in self.samples], "median": self.median,
                "spread_25_75": [lo, hi], "range": [float(min(self.samples)), float(max(self.samples))],
                "op": self.op, "limit": self.limit, "unit": self.unit, "digits": self.digits,
                "margin": self.margin, "passed": self.passed, "text": self.text(),
                "measured_text": self.measured_text(), "criterion_text": self.criterion_text(),
                "margin_text": self.margin_text()}


def judge(checks: list[Check | SpreadCheck]) -> tuple[str, str]:
    """``(verdict, reason)`` of a finding from its checks.

    Reproduced if every check is met; not reproduced if any is missed; otherwise undecided. The
    reason is one sentence naming the missed (or undecided) checks, or saying that all were met.
    """
    if not checks:
        return NOT_CHECKED, "No run to check it on."
    missed = [c for c in checks if c.passed is False]
    open_ = [c for c in checks if c.passed is None]
    if missed:
        return NOT_REPRODUCED, (f"{len(missed)} of {len(checks)} checks missed: "
                                + "; ".join(c.text() for c in missed) + ".")
    if open_:
        return UNDECIDED, "Undecided: " + "; ".join(c.text() for c in open_) + "."
    if len(checks) == 1:
        return REPRODUCED, f"The check is met: {checks[0].text()}."
    return REPRODUCED, f"All {len(checks)} checks are met."
