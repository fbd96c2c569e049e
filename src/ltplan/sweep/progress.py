"""A progress line for a sweep: cases done / failed / total, throughput and ETA.

On a terminal the line is redrawn in place; otherwise one line is printed per finished case.
ETA = remaining cases / (cases finished per second since the first case was handed out).
"""

from __future__ import annotations

import sys
import time


def _duration(seconds: float) -> str:
    seconds = max(0, int(round(seconds)))
    h, rest = divmod(seconds, 3600)
    m, s = divmod(rest, 60)
    return f"{h}h{m:02d}m" if h else (f"{m}m{s:02d}s" if m else f"{s}s")


class Progress:
    """Counts finished cases of ``total`` (``done`` of them finished before this run)."""

    def __init__(self, total: int, done: int = 0, stream=None):
        self.total, self.done, self.failed = total, done, 0
        self.start_done = done
        self.stream = stream or sys.stderr
        self.tty = bool(getattr(self.stream, "isatty", lambda: False)())
        self.t0 = time.perf_counter()

    def eta_s(self) -> float | None:
        ran = self.done - self.start_done
        if ran <= 0:
            return None
        rate = ran / (time.perf_counter() - self.t0)
        return (self.total - self.done) / rate

    def line(self, last: str = "") -> str:
        elapsed = time.perf_counter() - self.t0
        eta = self.eta_s()
        text = (f"[{self.done}/{self.total}] {self.failed} failed, {_duration(elapsed)} elapsed, "
                f"ETA {'?' if eta is None else _duration(eta)}")
        return text + (f" | {last}" if last else "")

    def update(self, row: dict, label: str) -> None:
        self.done += 1
        self.failed += row.get("outcome") == "failed"
        last = f"{label} -> {row.get('outcome')}"
        if self.tty:
            width = 160
            self.stream.write("\r" + self.line(last)[:width].ljust(width))
            if self.done == self.total:
                self.stream.write("\n")
        else:
            self.stream.write(self.line(last) + "\n")
        self.stream.flush()
