"""Errors raised for bad user input.

Every problem with a user-supplied file or option is reported as one line that names the
source (file or option), the field, the offending value and the reason, e.g.::

    suv.toml: mass.total_kg = -5: must be positive

The command-line interface catches :class:`InputError` and prints that line with exit status 2.
"""

from __future__ import annotations


class InputError(ValueError):
    """Invalid user input: a file, a field in it, or a command-line option.

    Parameters
    ----------
    source:
        File name (or ``"--option"``) that holds the problem; may be empty.
    field:
        Dotted field name inside the source (``"mass.total_kg"``); may be empty.
    reason:
        Why the value is rejected, phrased to complete ``"<field> = <value>: <reason>"``.
    value:
        The offending value, if any (shown with ``repr``-like formatting).
    """

    def __init__(self, source: str, field: str, reason: str, value: object = ...):
        self.source = source
        self.field = field
        self.reason = reason
        self.value = value
        super().__init__(self.message)

    @property
    def message(self) -> str:
        parts = []
        if self.source:
            parts.append(self.source)
        if self.field:
            if self.value is ...:
                parts.append(self.field)
            else:
                parts.append(f"{self.field} = {_fmt(self.value)}")
        parts.append(self.reason)
        return ": ".join(parts)


def _fmt(value: object) -> str:
    if isinstance(value, str):
        return repr(value)
    if isinstance(value, float):
        return f"{value:g}"
    return str(value)

