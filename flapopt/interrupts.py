"""Ctrl-C and ``kill``: one line and the conventional exit status, never a traceback.

SIGINT already raises :class:`KeyboardInterrupt` in Python; :func:`handle_termination` makes SIGTERM
(and SIGHUP) raise :class:`Interrupted`, a ``KeyboardInterrupt`` that remembers its signal, so that
every ``except KeyboardInterrupt`` cleanup (the batch runner's store, the workers' shutdown) runs for
both. The boundaries (``flapopt.cli.main``, ``flapopt.cli._script.run``) print one line and return
:func:`exit_status`: 128 + the signal number (130 for SIGINT, 143 for SIGTERM), as shells expect.
"""

from __future__ import annotations

import contextlib
import signal
import threading

__all__ = ["Interrupted", "handle_termination", "exit_status", "signal_name"]


class Interrupted(KeyboardInterrupt):
    """A termination signal turned into an exception (``signum``: the signal's number)."""

    def __init__(self, signum: int = signal.SIGINT) -> None:
        super().__init__(signal_name(signum))
        self.signum = int(signum)


def signal_name(signum: int) -> str:
    try:
        return signal.Signals(signum).name
    except ValueError:  # pragma: no cover
        return f"signal {signum}"


def exit_status(exc: BaseException) -> int:
    """128 + signal number of an interrupt (130 for a plain ``KeyboardInterrupt``)."""
    return 128 + int(getattr(exc, "signum", signal.SIGINT))


def _raise(signum, _frame):
    raise Interrupted(signum)


@contextlib.contextmanager
def handle_termination(signals=(signal.SIGTERM, signal.SIGHUP)):
    """Within the block, the given signals raise :class:`Interrupted` (main thread only; else a no-op)."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    old = {}
    for s in signals:
        try:
            old[s] = signal.signal(s, _raise)
        except (ValueError, OSError):  # pragma: no cover - not settable here
            pass
    try:
        yield
    finally:
        for s, h in old.items():
            with contextlib.suppress(ValueError, OSError):
                signal.signal(s, h)
