"""Stopping a running batch on Ctrl-C, SIGTERM or SIGHUP: at once while it waits, never half-way
through writing the store.

While :meth:`StopSignals.installed` is active (in the main thread), those signals raise
:class:`flapopt.interrupts.Interrupted` — a ``KeyboardInterrupt`` that remembers its signal — so
every ``finally`` of the coordinator (leases released, sandboxes killed, store closed) runs for
all three.  Inside :meth:`StopSignals.held` (a store transaction) a signal is only noted and is
raised when the block ends, so a result the workers delivered is either committed or not
claimed at all.  After the first signal, further ones are noted and dropped: the clean-up that
follows takes a moment and must not be cut short (SIGKILL still ends the process, and a resume
after it is still safe).  A signal that was ignored when the batch started (``nohup`` ignores
SIGHUP, a shell's background job SIGINT) stays ignored.  The handlers this replaces (those of
:func:`flapopt.interrupts.handle_termination`, installed by the command line) are restored when
the run ends.
"""

from __future__ import annotations

import contextlib
import signal
import threading

from flapopt.interrupts import Interrupted

__all__ = ["StopSignals", "STOP_SIGNALS"]

STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM, signal.SIGHUP)
"""The signals that stop a batch (exit status 128 + the signal number)."""


class StopSignals:
    """The coordinator's signal handling (see the module docstring).

    Attributes
    ----------
    received : int or None
        The first signal received while installed (None: none).
    """

    def __init__(self, signals=STOP_SIGNALS) -> None:
        self.signals = tuple(signals)
        self.received: int | None = None
        self._depth = 0
        self._pending: int | None = None

    def _handler(self, signum, _frame) -> None:
        if self.received is not None:  # stopping already: let the clean-up finish
            return
        if self._depth:
            self._pending = signum
            return
        self.received = signum
        raise Interrupted(signum)

    @contextlib.contextmanager
    def installed(self):
        """Handle the signals within the block (main thread only; elsewhere a no-op)."""
        if threading.current_thread() is not threading.main_thread():
            yield self
            return
        old = {}
        for s in self.signals:
            try:
                current = signal.getsignal(s)
                if current is signal.SIG_IGN:  # the user asked for this signal to be ignored
                    continue
                old[s] = signal.signal(s, self._handler)
            except (ValueError, OSError):  # pragma: no cover - not settable on this platform
                continue
        try:
            yield self
        finally:
            for s, h in old.items():
                with contextlib.suppress(ValueError, OSError, TypeError):
                    signal.signal(s, h if h is not None else signal.SIG_DFL)

    @contextlib.contextmanager
    def held(self):
        """Within the block, a signal is noted and raised when the block ends (not inside it)."""
        self._depth += 1
        try:
            yield
        finally:
            self._depth -= 1
        if not self._depth and self._pending is not None and self.received is None:
            self.received, self._pending = self._pending, None
            raise Interrupted(self.received)
