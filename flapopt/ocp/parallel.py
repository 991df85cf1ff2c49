"""Many independent solves of one built NLP in worker processes, deterministic, with early stopping.

MUMPS (Ipopt's linear solver) is not thread-safe, so independent solves — multi-starts, polishing,
branches — run in processes. The workers are *forked* from the process that built the NLP, so they
inherit it (and its compiled kernels) instead of importing and building again: a pool starts in
tens of milliseconds. Results come back in task order, whatever order the workers finish in, and
``stop`` is evaluated on that ordered prefix, so the outcome depends only on the tasks — never on
timing — and is the same for any number of workers.

Where ``fork`` is not available (Windows, and macOS by default) the tasks run in this process.
"""

from __future__ import annotations

import multiprocessing as mp
import os
import signal
from collections.abc import Callable, Sequence

from flapopt.ocp.solution import Solution

_JOB: dict = {}


def default_workers() -> int:
    """Worker processes for parallel solves: the cores of this machine (env ``FLAPOPT_WORKERS`` overrides)."""
    env = os.environ.get("FLAPOPT_WORKERS")
    if env:
        return max(1, int(env))
    n = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else (os.cpu_count() or 1)
    return max(1, n)


def _run(i: int) -> dict:
    return _JOB["fn"](_JOB["tasks"][i]).to_dict(with_trajectories=False)


def worker_signals() -> None:
    """The signal dispositions of a pool worker (the ``initializer`` of every forked pool of flapopt).

    * SIGINT ignored: workers leave Ctrl-C to the parent. A terminal sends SIGINT to the whole process
      group, and a worker that raised KeyboardInterrupt would print its own traceback; the parent's
      interrupt terminates the pool (and so the workers) when it leaves the ``with`` block.
    * SIGTERM at its default (the kernel ends the process). A worker forked from a process that
      installed a Python SIGTERM handler (a study's forked process, :mod:`flapopt.studies.runner`)
      would otherwise inherit it, and a Python handler only runs when the interpreter next checks for
      signals: a SIGTERM from ``Pool.terminate()`` that lands between the worker's non-blocking and
      blocking attempts at the task queue's lock is handled in C, the blocking ``sem_wait`` then never
      returns, and ``terminate()`` waits forever for that worker (seen as an intermittent hang of
      ``flapopt reproduce``'s hover study, whose global search stops its pool early).
    """
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)


def solve_many(fn: Callable, tasks: Sequence, *, nlp, workers: int | None = None,
               stop: Callable[[list], bool] | None = None) -> list[Solution]:
    """``[fn(task) for task in tasks]`` in worker processes, results in task order.

    Parameters
    ----------
    fn : callable
        ``fn(task) -> Solution`` of ``nlp`` (it runs in the workers; it may use anything built
        before this call).
    tasks : sequence
        Picklable is not required: the workers are forked and read them from memory.
    nlp : Collocation
        The NLP the solutions belong to (they are re-attached to it in this process).
    workers : int, optional
        Default :func:`default_workers`; 1 runs in this process.
    stop : callable, optional
        ``stop(results) -> bool`` on the ordered results so far: when true, the remaining tasks
        are cancelled (their results are not returned).

    Returns
    -------
    list of Solution (a prefix of the tasks when ``stop`` fired).
    """
    workers = default_workers() if workers is None else max(1, int(workers))
    out: list = []
    if workers == 1 or len(tasks) <= 1 or "fork" not in mp.get_all_start_methods():
        for t in tasks:
            out.append(fn(t))
            if stop is not None and stop(out):
                break
        return out
    _JOB.update(fn=fn, tasks=list(tasks))
    ctx = mp.get_context("fork")
    try:
        with ctx.Pool(min(workers, len(tasks)), initializer=worker_signals) as pool:
            for d in pool.imap(_run, range(len(tasks))):
                out.append(Solution.from_dict(d, nlp))
                if stop is not None and stop(out):
                    pool.terminate()
                    break
    finally:
        _JOB.clear()
    return out
