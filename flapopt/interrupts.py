"""Ctrl-C and ``kill``: one line and the conventional exit status, never a traceback.

Within :func:`handle_termination`, SIGINT, SIGTERM and SIGHUP raise :class:`Interrupted`, a
``KeyboardInterrupt`` that remembers its signal, so that every ``except KeyboardInterrupt`` cleanup
(the batch runner's store, the workers' shutdown) runs for all three. CasADi swallows an exception
raised inside an Ipopt or CVODES call (the solve just stops, with a C-level warning): a signal that
arrives there lets the call finish and is raised at the next Python call (:func:`_reraise`; a second
signal raises at once), and :func:`pending` lets a boundary see one that vanished.
The boundaries (``flapopt.cli.main``, ``flapopt.cli._script.run``) print one line and return
:func:`exit_status`: 128 + the signal number (130 for SIGINT, 143 for SIGTERM), as shells expect.
"""

from __future__ import annotations

import contextlib
import os
import signal
import sys
import threading

__all__ = ["Interrupted", "handle_termination", "exit_status", "signal_name", "pending", "acknowledge"]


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


_pending: int | None = None
"""The signal received in the current :func:`handle_termination` block (``None``: none)."""


def pending() -> int | None:
    """The signal received inside :func:`handle_termination` and not yet acknowledged, or ``None``.

    A boundary checks it after its command returned normally: an interrupt that some library
    swallowed completely still ends the run as interrupted.
    """
    return _pending


def acknowledge() -> None:
    """The boundary has reported the interrupt: forget it (and stop re-raising it)."""
    global _pending
    _pending = None
    _disarm()


_previous_trace = None
_armed = False
_depth = 0


def _arm() -> None:
    global _previous_trace, _armed
    if not _armed:
        _previous_trace, _armed = sys.gettrace(), True
        sys.settrace(_reraise)


def _disarm() -> None:
    global _armed
    if _armed:
        _armed = False
        sys.settrace(_previous_trace)


def _reraise(frame, event, arg):
    """Trace function armed by a signal: at the next Python call, raise the interrupt again unless it
    is being handled (an ``except`` / ``finally`` / ``__exit__`` sees it in :func:`sys.exc_info`).

    CasADi turns a ``KeyboardInterrupt`` raised inside an Ipopt or CVODES call into a stopped solve
    ("User_Requested_Stop", a warning on stderr) and returns normally: without this the run would
    carry on as if nothing happened. While a CasADi call is on the stack (a Python callback of a
    solve) it waits; it fires once; cleanup code handling the interrupt is never cut.
    """
    if _pending is None or isinstance(sys.exc_info()[1], KeyboardInterrupt):
        _disarm()  # nothing to raise, or it is being handled: done
        return None
    if _in_casadi(frame.f_back):  # a Python callback inside a CasADi call would be swallowed too: wait
        return None
    _disarm()
    raise Interrupted(_pending)


def _handler(owner: int):
    """The handler for the process ``owner``: raise :class:`Interrupted` there.

    A process forked inside the block (the workers of :func:`flapopt.ocp.parallel.solve_many`)
    inherits the handler; there the signal keeps its default meaning (SIGINT: ``KeyboardInterrupt``,
    SIGTERM: the process ends), so that ``Pool.terminate()`` ends a worker quietly instead of making
    it print an ``Interrupted`` traceback.
    """
    def handle(signum, frame):
        global _pending
        if os.getpid() != owner:
            if signum == signal.SIGINT:
                signal.default_int_handler(signum, frame)
            signal.signal(signum, signal.SIG_DFL)
            os.kill(os.getpid(), signum)
            return
        exc = Interrupted(signum)  # built before arming: its own __init__ is a Python call
        first = _pending is None
        _pending = int(signum)
        _arm()
        if first and _in_casadi(frame):
            # CasADi would swallow the exception (the solve stops with a C-level warning line and
            # returns normally): let the call finish, the armed trace raises at the next Python call.
            # A second signal raises at once.
            return
        raise exc

    return handle


def _in_casadi(frame) -> bool:
    """Whether ``frame`` or a caller of it is in CasADi's Python wrapper: a C++ call (an Ipopt solve,
    a CVODES run) is under way, and an exception raised now would be swallowed by it."""
    casadi = sys.modules.get("casadi")
    where = getattr(casadi, "__file__", None)
    if where is None:
        return False
    folder = os.path.dirname(where)
    while frame is not None:
        if os.path.dirname(frame.f_code.co_filename) == folder:
            return True
        frame = frame.f_back
    return False


@contextlib.contextmanager
def handle_termination(signals=(signal.SIGINT, signal.SIGTERM, signal.SIGHUP)):
    """Within the block, the given signals raise :class:`Interrupted` (main thread only; else a no-op).

    A signal ignored when the block starts stays ignored (``nohup`` ignores SIGHUP on purpose). If
    the interrupt is swallowed on its way up (see :func:`_reraise`) it is raised again at the next
    Python call; :func:`pending` tells a boundary that one arrived.
    """
    global _pending, _depth
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    if _depth == 0:  # a new outermost block: an old, reported interrupt does not count
        _pending = None
    _depth += 1
    old = {}
    handler = _handler(os.getpid())
    for s in signals:
        try:
            if signal.getsignal(s) is signal.SIG_IGN:
                continue
            old[s] = signal.signal(s, handler)
        except (ValueError, OSError):  # pragma: no cover - not settable here
            pass
    try:
        yield
    finally:
        for s, h in old.items():
            with contextlib.suppress(ValueError, OSError):
                signal.signal(s, h)
        _depth -= 1
        if _depth == 0:
            _disarm()
