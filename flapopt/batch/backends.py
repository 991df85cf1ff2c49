"""Execution backends: a local process pool (default) and Dask distributed.

Both run each case in a :class:`~flapopt.batch.worker.Sandbox` child process, so time
limits and crashes are handled the same way everywhere:

* :class:`LocalBackend` keeps ``N`` sandboxes, each fed by a dispatch thread that only
  waits on pipes (the solves run in the sandbox processes, never in threads of the
  coordinator).  ``concurrent.futures.ProcessPoolExecutor`` is not used because it can
  neither kill one hung task nor survive a dead worker (``BrokenProcessPool``).
* :class:`DaskBackend` submits one task per case to a Dask cluster — an embedded
  ``LocalCluster`` (``--dask-local N``) or an existing scheduler (``--scheduler
  ADDRESS``).  Dask does all scheduling; each Dask worker thread owns a sandbox, which
  builds each problem once and reuses it.

A backend has ``submit(key, task)``, ``next_result() -> (key, outcome)``, ``capacity``
(a sensible number of cases in flight) and ``close()``.  A task may carry its own
``time_limit_s`` / ``build_time_limit_s``, which override the backend's (the runner always
sends them, so every case has a finite limit whatever backend object it is given).  An
outcome of ``kind="fault"`` is a failure of the coordinator's own machinery, not of the
case: the runner stops rather than record it.
"""

from __future__ import annotations

import contextlib
import os
import queue
import signal
import threading
import time

from flapopt.batch.stream import ResultChannel, local_address_towards, send
from flapopt.batch.worker import Sandbox

__all__ = ["LocalBackend", "DaskBackend", "run_task_in_sandbox", "run_chunk_in_sandbox", "make_backend",
           "check_backend_options"]


def _limits(task: dict, time_limit_s: float | None, build_time_limit_s: float) -> dict:
    return {"time_limit_s": task.get("time_limit_s", time_limit_s),
            "build_time_limit_s": task.get("build_time_limit_s", build_time_limit_s)}


class LocalBackend:
    """``workers`` sandbox processes on this machine.

    Parameters
    ----------
    workers : int
        Number of worker processes (default: the number of CPUs).
    time_limit_s : float or None
        Per-solve wall-clock limit.
    build_time_limit_s : float
        Limit for starting a worker and building the problem.
    """

    name = "local"

    def __init__(self, workers: int | None = None, *, time_limit_s: float | None = None,
                 build_time_limit_s: float = 600.0) -> None:
        self.workers = max(1, int(workers or os.cpu_count() or 1))
        self.capacity = 2 * self.workers
        self._limits = {"time_limit_s": time_limit_s, "build_time_limit_s": build_time_limit_s}
        self._tasks: queue.Queue = queue.Queue()
        self._results: queue.Queue = queue.Queue()
        self._sandboxes = [Sandbox(f"local-{i}") for i in range(self.workers)]
        self._threads = [threading.Thread(target=self._loop, args=(sb,), daemon=True) for sb in self._sandboxes]
        for t in self._threads:
            t.start()

    def describe(self) -> str:
        """Return a one-line description."""
        return f"local process pool, {self.workers} worker(s)"

    def _loop(self, sandbox: Sandbox) -> None:
        try:
            while True:
                item = self._tasks.get()
                if item is None:
                    return
                key, task = item
                try:
                    outcome = sandbox.run(task, **_limits(task, **self._limits))
                except Exception as exc:  # noqa: BLE001 - reported to the runner, which stops
                    sandbox.close()
                    outcome = {"kind": "fault", "error": f"dispatch failed: {type(exc).__name__}: {exc}"}
                self._results.put((key, outcome))
        finally:
            sandbox.close()

    def submit(self, key: str, task: dict) -> None:
        """Queue one case."""
        self._tasks.put((key, task))

    def next_result(self) -> tuple[str, dict]:
        """Block until a case finishes and return ``(key, outcome)``."""
        return self._results.get()

    def close(self) -> None:
        """Stop the dispatch threads and kill the sandboxes."""
        while True:  # drop queued cases
            try:
                self._tasks.get_nowait()
            except queue.Empty:
                break
        for _ in self._threads:
            self._tasks.put(None)
        for sb in self._sandboxes:  # also after Ctrl-C: no dispatch thread may start a new child now
            sb.shutdown()
        for t in self._threads:
            t.join(timeout=5)


_local = threading.local()


def run_task_in_sandbox(task: dict, time_limit_s: float | None, build_time_limit_s: float) -> dict:
    """Run one case in this thread's sandbox (the function Dask executes on a worker).

    Parameters
    ----------
    task : dict
        The case (see :meth:`flapopt.batch.worker.Sandbox.run`).
    time_limit_s : float or None
        Per-solve wall-clock limit.
    build_time_limit_s : float
        Limit for starting the sandbox and building the problem.

    Returns
    -------
    dict
        The outcome (``kind`` = ``result`` / ``timeout`` / ``crashed``).
    """
    sandbox = getattr(_local, "sandbox", None)
    if sandbox is None:
        sandbox = _local.sandbox = Sandbox(f"dask-{threading.get_ident() % 100000}")
    return sandbox.run(task, **_limits(task, time_limit_s, build_time_limit_s))


#: Dask settings of the embedded LocalCluster: no statistical profiler (a 10 ms stack
#: sampler in every worker), a 1 s event-loop tick instead of 20 ms, slower monitors and
#: no work stealing (the runner keeps only a few chunks per worker in flight).  This cuts
#: the idle CPU of a 2-worker cluster from ~0.11 to ~0.02 cores, which on a small machine
#: would otherwise be taken from the solves.
_QUIET_LOCAL_CLUSTER = {
    "distributed.worker.profile.enabled": False,
    "distributed.worker.memory.monitor-interval": "1s",
    "distributed.admin.system-monitor.interval": "2s",
    "distributed.admin.tick.interval": "1s",
    "distributed.scheduler.work-stealing": False,
}


@contextlib.contextmanager
def _sigint_blocked_in_new_threads():
    """Block SIGINT in this thread while the block starts threads: they, and the processes they
    start, keep it blocked (a signal mask is inherited by threads and across fork and exec).

    Dask's threads (the first of them starts when ``distributed`` is first imported) start the
    LocalCluster's worker processes; with SIGINT blocked there, a Ctrl-C in the terminal (sent to
    the whole process group) reaches only the coordinator, which closes the cluster, instead of
    making every Dask worker print a traceback.  A SIGINT that arrives meanwhile is delivered when
    the block ends.  (Best effort: if ``distributed`` was imported earlier by other code, its
    threads do not block SIGINT.)
    """
    if not hasattr(signal, "pthread_sigmask") or threading.current_thread() is not threading.main_thread():
        yield
        return
    from multiprocessing import resource_tracker

    # Starting the tracker unblocks SIGINT in the starting thread (bpo-33613): start it first, here.
    resource_tracker.ensure_running()
    old = signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGINT})
    try:
        yield
    finally:
        signal.pthread_sigmask(signal.SIG_SETMASK, old)


def run_chunk_in_sandbox(tasks: list, time_limit_s: float | None, build_time_limit_s: float,
                         stream: tuple | None = None) -> list[dict]:
    """Run several cases one after the other in this thread's sandbox (one Dask task).

    A case that times out or crashes only restarts the sandbox; the rest of the chunk
    goes on.  Chunking amortises Dask's per-task cost over cases of a few milliseconds.
    With ``stream = (ticket, chunk_id, keys)`` each outcome is also sent to the
    coordinator as soon as it exists (:mod:`flapopt.batch.stream`).
    """
    out = []
    for i, task in enumerate(tasks):
        outcome = run_task_in_sandbox(task, time_limit_s, build_time_limit_s)
        if stream is not None:
            ticket, chunk_id, keys = stream
            if send(ticket, (chunk_id, keys[i], outcome)):
                outcome = STREAMED  # delivered already: the return value need not carry it again
        out.append(outcome)
    return out


STREAMED = {"kind": "streamed"}
"""Place-holder in a chunk's return value for an outcome already sent on the result channel."""

STREAM_GRACE_S = 60.0
"""How long after its chunk's return a streamed outcome may still be on the way before it counts as
lost (a crashed case, retried like any other)."""


class DaskBackend:
    """Run cases on Dask distributed.

    Cases are sent in chunks (several cases per Dask task) sized from the observed case
    time so that one task takes about ``target_task_s``; with cases of tens of
    milliseconds this keeps the scheduler's per-task cost to a few percent.  Chunks are
    handed out by guided self-scheduling: at most two per worker thread are in flight,
    and each new chunk takes at most ``1 / (2 × workers)`` of the cases not yet sent, so
    chunks shrink towards the end of a batch and the workers finish within about one
    case of each other (a fixed split would leave one worker running a long last chunk
    alone).  Each outcome also comes back on its own as soon as it exists, over a
    :class:`~flapopt.batch.stream.ResultChannel` beside Dask, so a batch killed in the
    middle of a chunk keeps every case already finished; where the workers cannot reach
    this machine, outcomes arrive with their chunk instead.

    Parameters
    ----------
    scheduler : str, optional
        Address of an existing scheduler (``tcp://host:8786``).
    local_workers : int, optional
        Start an embedded ``LocalCluster`` with this many single-threaded worker
        processes (used when ``scheduler`` is not given).
    time_limit_s, build_time_limit_s : float
        As for :class:`LocalBackend`.
    chunk : int, optional
        Fixed number of cases per Dask task (default: adaptive, 1 to 64).
    target_task_s : float
        Wall time aimed at per Dask task by the adaptive chunking.
    stream : bool
        Send each outcome back over the result channel as soon as it exists (default); False:
        outcomes arrive with their chunk only (no listening socket on this machine).
    """

    name = "dask"

    def __init__(self, *, scheduler: str | None = None, local_workers: int | None = None,
                 time_limit_s: float | None = None, build_time_limit_s: float = 600.0, chunk: int | None = None,
                 target_task_s: float = 0.5, stream: bool = True) -> None:
        import logging

        with _sigint_blocked_in_new_threads():  # the first import of distributed starts its threads
            from distributed import Client, LocalCluster, as_completed

        self._cluster = None
        if scheduler:
            try:
                self._client = Client(scheduler, timeout="20s")
            except Exception as exc:  # noqa: BLE001 - OSError, TimeoutError, ValueError, ... all mean "cannot"
                from flapopt.errors import InputError

                text = " ".join(str(exc).split())
                raise InputError(f"cannot connect to Dask scheduler {scheduler!r} (--scheduler): "
                                 f"{type(exc).__name__}: {text}") from exc
        else:
            import dask

            n = max(1, int(local_workers or os.cpu_count() or 1))
            with dask.config.set(_QUIET_LOCAL_CLUSTER), _sigint_blocked_in_new_threads():
                self._cluster = LocalCluster(n_workers=n, threads_per_worker=1, processes=True,
                                             dashboard_address=None, silence_logs=logging.CRITICAL)
            self._client = Client(self._cluster)
        self._address = self._client.scheduler.address
        threads = sum(self._client.nthreads().values()) or 1
        self.workers = threads
        self._fixed_chunk = chunk
        self._max_chunk = 64
        self._target = target_task_s
        self._limits = (time_limit_s, build_time_limit_s)
        self._ac = as_completed()
        self._futures: dict = {}  # Dask key -> (chunk id, case keys)
        self._open: dict = {}  # chunk id -> its case keys not yet delivered
        self._running: set = set()  # chunk ids whose Dask task has not returned
        self._awaited: dict = {}  # case key -> (chunk id, deadline): streamed, returned chunk, not arrived yet
        self._channel = None
        if stream:
            self._channel = ResultChannel(
                "127.0.0.1" if self._cluster is not None else local_address_towards(self._address))
        self._buffer: list = []
        self._ready: list = []
        self._case_time: float | None = None
        self._remaining: int | None = None
        self._n = 0

    def set_remaining(self, n: int) -> None:
        """Tell the backend how many cases are left (pending + in flight) for tail-aware chunking."""
        self._remaining = n

    @property
    def _sent(self) -> int:  # cases in submitted tasks and not delivered yet
        return sum(len(keys) for keys in self._open.values())

    @property
    def chunk(self) -> int:
        """Cases per Dask task now: about ``target_task_s`` of work, smaller towards the end.

        The size is also capped at ``unsent / (2 * workers)`` (guided self-scheduling), where
        ``unsent`` counts the cases the runner still has that are not in a submitted task.
        """
        if self._fixed_chunk:
            return self._fixed_chunk
        if self._case_time is None:
            return 1
        size = round(self._target / max(self._case_time, 1e-4))
        if self._remaining is not None:
            unsent = max(1, self._remaining - self._sent)
            size = min(size, -(-unsent // (2 * self.workers)))
        return int(min(self._max_chunk, max(1, size)))

    @property
    def capacity(self) -> int:
        """Cases the runner may have in flight now: those in submitted tasks plus one more chunk
        while fewer than two tasks per worker thread are out.

        A task counts as out while it has cases not yet delivered: one whose cases have all been
        streamed back has finished its work (only its return value is still on the way), so it
        must not hold a slot — else, with every case streamed, nothing would be in flight and
        nothing could be sent.
        """
        busy = sum(1 for pending in self._open.values() if pending)
        if busy < 2 * self.workers:
            return self._sent + self.chunk
        return self._sent + len(self._buffer)

    def describe(self) -> str:
        """Return a one-line description."""
        kind = "LocalCluster" if self._cluster is not None else "scheduler"
        return f"Dask {kind} {self._address}, {self.workers} worker thread(s)"

    def submit(self, key: str, task: dict) -> None:
        """Queue one case; it is sent with the next full chunk (or when results are awaited)."""
        self._buffer.append((key, task))
        if len(self._buffer) >= self.chunk:
            self._flush()

    def _flush(self) -> None:
        while self._buffer:
            part, self._buffer = self._buffer[: self.chunk], self._buffer[self.chunk:]
            self._n += 1
            keys = [k for k, _ in part]
            fut = self._client.submit(run_chunk_in_sandbox, [t for _, t in part], *self._limits,
                                      stream=(self._channel.ticket, self._n, keys) if self._channel else None,
                                      key=f"flapopt-cases-{part[0][0]}-{self._n}", pure=False, retries=0)
            self._futures[fut.key] = (self._n, keys)
            self._open[self._n] = set(keys)
            self._running.add(self._n)
            self._ac.add(fut)

    def _note_times(self, outcomes: list) -> None:
        walls = [o["wall_time_s"] for o in outcomes if o.get("kind") == "result" and o.get("wall_time_s")]
        if walls:
            t = sum(walls) / len(walls)
            self._case_time = t if self._case_time is None else 0.7 * self._case_time + 0.3 * t

    def next_result(self) -> tuple[str, dict]:
        """Block until a case finishes and return ``(key, outcome)``.

        Outcomes streamed by the workers come first; a finished chunk then supplies those of
        its cases that were not streamed (or all of them, as crashed, if its task failed).
        """
        while not self._ready:
            self._flush()
            if self._awaited:
                self._expire_awaited()
                if self._ready:
                    break
            if self._channel is not None:
                try:
                    chunk, key, outcome = self._channel.inbox.get(timeout=0.0 if self._ac.has_ready() else 0.05)
                except queue.Empty:
                    pass
                else:
                    pending = self._open.get(chunk)
                    if pending is not None and key in pending:
                        pending.discard(key)
                        self._awaited.pop(key, None)
                        if not pending and chunk not in self._running:
                            del self._open[chunk]
                        self._note_times([outcome])
                        return key, outcome
                    continue
                if not self._ac.has_ready():
                    continue
            fut = next(self._ac)
            chunk, keys = self._futures.pop(fut.key)
            try:
                if fut.status == "finished":
                    outcomes = fut.result()
                else:
                    outcomes = _lost(fut.exception(), len(keys))
            except Exception as exc:  # noqa: BLE001 - cancelled, lost worker, ...
                outcomes = _lost(exc, len(keys))
            finally:
                fut.release()
            self._running.discard(chunk)
            pending = self._open.pop(chunk)
            rest = [(k, o) for k, o in zip(keys, outcomes, strict=True) if k in pending and o.get("kind") != "streamed"]
            # streamed outcomes not received yet were sent before the task returned: wait for them
            late = {k for k, o in zip(keys, outcomes, strict=True) if k in pending and o.get("kind") == "streamed"}
            if late:
                self._open[chunk] = late
                deadline = time.monotonic() + STREAM_GRACE_S
                self._awaited.update({k: (chunk, deadline) for k in late})
            self._note_times([o for _, o in rest])
            self._ready.extend(rest)
        return self._ready.pop(0)

    def _expire_awaited(self) -> None:
        """Streamed outcomes overdue by :data:`STREAM_GRACE_S`: lost in transit, reported as crashed."""
        now = time.monotonic()
        for key, (chunk, deadline) in list(self._awaited.items()):
            if now >= deadline:
                del self._awaited[key]
                pending = self._open.get(chunk, set())
                pending.discard(key)
                if not pending:
                    self._open.pop(chunk, None)
                self._ready.append((key, {"kind": "crashed", "error": "its outcome was streamed but never "
                                                                      "arrived (result channel lost)"}))

    def close(self) -> None:
        """Close the client (and the embedded cluster) and the result channel."""
        try:
            self._client.close()
        finally:
            if self._channel is not None:
                self._channel.close()
            if self._cluster is not None:
                self._cluster.close()


def _lost(exc: BaseException, n: int) -> list[dict]:
    return [{"kind": "crashed", "error": f"Dask task failed: {type(exc).__name__}: {exc}"} for _ in range(n)]


def make_backend(*, workers: int | None = None, dask_local: int | None = None, scheduler: str | None = None,
                 time_limit_s: float | None = None, build_time_limit_s: float = 600.0):
    """Create the backend selected by the command-line options.

    Parameters
    ----------
    workers : int, optional
        Local process pool size (the default backend).
    dask_local : int, optional
        Workers of an embedded Dask ``LocalCluster``.
    scheduler : str, optional
        Address of a Dask scheduler.
    time_limit_s, build_time_limit_s : float
        Limits passed to the backend.

    Returns
    -------
    LocalBackend or DaskBackend
    """
    check_backend_options(workers=workers, dask_local=dask_local, scheduler=scheduler)
    limits = {"time_limit_s": time_limit_s, "build_time_limit_s": build_time_limit_s}
    if scheduler is not None or dask_local is not None:
        return DaskBackend(scheduler=scheduler, local_workers=dask_local, **limits)
    return LocalBackend(workers, **limits)


def check_backend_options(*, workers: int | None = None, dask_local: int | None = None,
                          scheduler: str | None = None) -> None:
    """Check the backend options without starting anything.

    Parameters
    ----------
    workers, dask_local : int, optional
        Pool sizes; integers >= 1.
    scheduler : str, optional
        A Dask scheduler address, ``tcp://HOST:PORT`` (or ``tls://``, ``ws://``, ...,
        or ``HOST:PORT``); only its syntax is checked here.

    Raises
    ------
    flapopt.errors.InputError
        If more than one backend is chosen or a value is malformed.
    """
    from flapopt.errors import InputError

    if sum(v is not None for v in (workers, dask_local, scheduler)) > 1:
        raise InputError("give only one of --workers, --dask-local and --scheduler")
    for name, value in (("--workers", workers), ("--dask-local", dask_local)):
        if value is not None and (isinstance(value, bool) or not isinstance(value, int) or value < 1):
            raise InputError(f"{name} must be an integer >= 1, got {value!r}")
    if scheduler is None:
        return
    problem = _address_problem(scheduler) if isinstance(scheduler, str) else "not a string"
    if problem:
        raise InputError(f"--scheduler {scheduler!r} is not a Dask scheduler address ({problem}); "
                         f"expected tcp://HOST:PORT")


def _address_problem(address: str) -> str | None:
    """Return what is wrong with a Dask address, or None (uses Dask's own parser)."""
    from distributed.comm import registry
    from distributed.comm.addressing import parse_address, parse_host_port

    try:
        scheme, location = parse_address(address.strip())
        registry.get_backend(scheme)
        if scheme in ("tcp", "tls", "ws", "wss"):
            host, port = parse_host_port(location)
            if not host or not 0 < int(port) < 65536:
                return "need a host name and a port 1-65535"
    except (ValueError, TypeError, ImportError) as exc:
        return " ".join(str(exc).split())
    return None
