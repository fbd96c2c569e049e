"""Ctrl-C and SIGTERM that survive CasADi: signals are noted and re-raised at safe points."""

from __future__ import annotations

import contextlib
import signal
import threading


class InterruptLatch:
    """Notes every Ctrl-C (SIGINT) or SIGTERM while it is active (``hit``), so that none is lost.

    CasADi can swallow the :class:`KeyboardInterrupt` a Python signal handler raises: inside
    IPOPT's callbacks (IPOPT then stops with ``NonIpopt_Exception_Thrown`` and the solve returns
    as if it had merely failed), and in its argument conversion (an overload that "fails" is
    silently tried with the next). The latch wraps the Python-level handlers (Ctrl-C's default
    one, and the CLI's SIGTERM handler) so that the caller can re-raise the interrupt at a safe
    point (:meth:`check`). With ``defer=True`` the first signal is only noted (the caller checks
    at its next safe point, e.g. the end of a simulation step) and a second one goes to the
    wrapped handler at once. The latch does nothing outside the main thread or for handlers that
    are not Python callables (SIG_DFL, SIG_IGN).

    Latches nest (a simulation inside an experiment): a signal noted by any active latch is seen
    by every active latch's :meth:`check`, and is forgotten only when the outermost one exits.
    """

    _depth = 0  # active latches in this process
    _pending = False  # a signal was noted while a latch was active

    SIGNALS = tuple(getattr(signal, name) for name in ("SIGINT", "SIGTERM") if hasattr(signal, name))

    def __init__(self, defer: bool = False) -> None:
        self.defer = defer
        self._previous: dict[int, object] = {}

    @property
    def hit(self) -> bool:
        return InterruptLatch._pending

    @classmethod
    def active(cls) -> bool:
        """True while any latch is active in this process."""
        return cls._depth > 0

    def __enter__(self) -> "InterruptLatch":
        InterruptLatch._depth += 1
        if threading.current_thread() is not threading.main_thread():
            return self
        for sig in self.SIGNALS:
            previous = signal.getsignal(sig)
            if not callable(previous):
                continue

            def handler(signum, frame, previous=previous):
                first = not InterruptLatch._pending
                InterruptLatch._pending = True
                if not (first and self.defer):
                    previous(signum, frame)

            with contextlib.suppress(ValueError, OSError):
                signal.signal(sig, handler)
                self._previous[sig] = previous
        return self

    def __exit__(self, *exc: object) -> None:
        for sig, previous in self._previous.items():
            with contextlib.suppress(ValueError, OSError):
                signal.signal(sig, previous)
        self._previous.clear()
        InterruptLatch._depth -= 1
        if InterruptLatch._depth <= 0:
            InterruptLatch._depth = 0
            InterruptLatch._pending = False

    def check(self) -> None:
        """Raise :class:`KeyboardInterrupt` if a signal was noted."""
        if self.hit:
            raise KeyboardInterrupt
