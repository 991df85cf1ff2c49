"""Independent pieces of a study in forked processes: results in the parent, in task order, as they finish.

``flapopt reproduce`` runs its studies, and the scale study its insects, through :func:`run_forked`;
:func:`start_forked` runs one task beside the caller's own work (the problem scripts compile one
problem's kernels — into the on-disk cache, :mod:`flapopt.cache` — while they build another, and
draw figures while they sweep).
Each task is a callable without arguments; it runs in a process *forked* from this one (so it
inherits everything built so far and needs nothing picklable but its result), at most ``workers``
at a time, the longest-first order being the caller's. Results are returned in task order whatever
order the processes finish in, so the outcome does not depend on timing or on ``workers``; with
``workers=1`` (or without ``fork``) the tasks run here, one after the other.

The children leave Ctrl-C to the parent (SIGINT ignored), print no progress bars
(``FLAPOPT_PROGRESS=0``) and end when the parent does: an interrupted or failing parent terminates
them (and a terminated child its own children) instead of waiting for them.
"""

from __future__ import annotations

import atexit
import multiprocessing as mp
import os
import signal
import traceback
from collections.abc import Callable, Sequence
from multiprocessing.connection import wait

__all__ = ["Forked", "TaskFailed", "preload", "run_forked", "start_forked"]


class TaskFailed(RuntimeError):
    """A task raised in its child process (the message carries the child's traceback's last line)."""


def _terminated(signum, frame) -> None:  # noqa: ARG001 - signal handler
    """A child ended by its parent ends its own children first (a study's forked insects)."""
    for c in mp.active_children():
        c.terminate()
    os._exit(128 + signum)


def _child(fn: Callable, conn) -> None:
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, _terminated)
    os.environ["FLAPOPT_PROGRESS"] = "0"
    try:
        out = ("ok", fn())
    except BaseException as exc:  # noqa: BLE001 - reported to the parent, which decides
        out = ("error", f"{type(exc).__name__}: {exc}", traceback.format_exc())
    try:
        conn.send(out)
    except Exception as exc:  # noqa: BLE001 - e.g. an unpicklable result
        conn.send(("error", f"result not transferable: {type(exc).__name__}: {exc}", ""))
    conn.close()


def preload(modules: Sequence[str], *, figures: bool = False) -> None:
    """Import ``modules`` here (and matplotlib's pyplot on Agg with ``figures``) before forking: every forked child
    shares them copy-on-write instead of importing them again (casadi, scipy, the model, matplotlib). Measured
    2026-12-21, ``flapopt reproduce --fast`` of seven short studies, warm caches: 9.0 against 11.6 CPU-s, the same
    wall time (6.2 s)."""
    import importlib

    for m in modules:
        importlib.import_module(m)
    if figures:
        from flapopt.plotting import pyplot

        pyplot()


def run_forked(tasks: Sequence[Callable], *, workers: int, on_done: Callable[[int, object], None] | None = None,
               on_start: Callable[[int], None] | None = None, errors: str = "raise") -> list:
    """``[t() for t in tasks]``, at most ``workers`` at a time in forked processes.

    Parameters
    ----------
    tasks : sequence of callables
        Each returns a picklable result.
    workers : int
        Processes at a time; 1 runs the tasks in this process.
    on_done : callable, optional
        ``on_done(index, result)`` in this process as each task finishes (progress, partial reports).
    on_start : callable, optional
        ``on_start(index)`` in this process as each task starts.
    errors : {"raise", "return"}
        A task that raised: raise :class:`TaskFailed` here (the other children are terminated), or
        put the TaskFailed in its place in the results.

    Returns
    -------
    list of the results, in task order.
    """
    n = len(tasks)
    results: list = [None] * n
    if workers <= 1 or n <= 1 or "fork" not in mp.get_all_start_methods():
        for i, t in enumerate(tasks):
            if on_start is not None:
                on_start(i)
            try:
                results[i] = t()
            except Exception as exc:
                if errors == "raise":
                    raise
                results[i] = TaskFailed(f"{type(exc).__name__}: {exc}")
            if on_done is not None:
                on_done(i, results[i])
        return results
    ctx = mp.get_context("fork")
    pending = list(range(n))
    running: dict = {}  # connection -> (index, process)
    try:
        while pending or running:
            while pending and len(running) < workers:
                i = pending.pop(0)
                if on_start is not None:
                    on_start(i)
                recv, send = ctx.Pipe(duplex=False)
                p = ctx.Process(target=_child, args=(tasks[i], send), daemon=False)
                p.start()
                send.close()
                running[recv] = (i, p)
            for conn in wait(list(running)):
                i, p = running.pop(conn)
                try:
                    msg = conn.recv()
                except EOFError:  # the child died without a word (killed, out of memory)
                    msg = ("error", f"the worker process ended without a result (exit code {p.exitcode})", "")
                conn.close()
                p.join()
                if msg[0] == "ok":
                    results[i] = msg[1]
                else:
                    exc = TaskFailed(msg[1])
                    if errors == "raise":
                        raise exc
                    results[i] = exc
                if on_done is not None:
                    on_done(i, results[i])
    finally:
        for conn, (_, p) in running.items():
            if p.is_alive():
                p.terminate()
            p.join()
            conn.close()
    return results


class Forked:
    """A task running in a forked process (:func:`start_forked`); :meth:`result` waits for it."""

    def __init__(self, fn: Callable):
        self._inline = "fork" not in mp.get_all_start_methods()
        self._fn = fn
        if not self._inline:
            ctx = mp.get_context("fork")
            self._recv, send = ctx.Pipe(duplex=False)
            self._proc = ctx.Process(target=_child, args=(fn, send), daemon=False)
            self._proc.start()
            send.close()
            atexit.register(self.cancel)  # a caller that fails or is interrupted does not wait for it

    def result(self):
        """The task's result (computed here if ``fork`` is unavailable); :class:`TaskFailed` if it raised."""
        if self._inline:
            return self._fn()
        try:
            try:
                msg = self._recv.recv()
            except EOFError:
                msg = ("error", f"the worker process ended without a result (exit code {self._proc.exitcode})", "")
            self._proc.join()
        finally:
            self.cancel()
        if msg[0] != "ok":
            raise TaskFailed(msg[1])
        return msg[1]

    def cancel(self) -> None:
        """End the process if it still runs (an interrupted caller)."""
        if self._inline:
            return
        if self._proc.is_alive():
            self._proc.terminate()
        self._proc.join()
        self._recv.close()
        atexit.unregister(self.cancel)


def start_forked(fn: Callable) -> Forked:
    """Start ``fn()`` in a forked process now; ``.result()`` later. Fork before starting threads."""
    return Forked(fn)
