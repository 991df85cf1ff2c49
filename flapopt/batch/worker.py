"""Solver sandboxes: one child process that builds problems once and solves many cases.

Every backend (the local pool and each Dask worker thread) runs its solves in a
:class:`Sandbox`, a child Python process started with ``python -m flapopt.batch.worker``
and BLAS/OpenMP threads pinned to 1 *before* it imports NumPy.  The sandbox keeps an LRU
cache of built problems keyed by the problem reference and the fixed settings, so a
worker builds each problem structure once and reuses it for all of its cases.

Running the solve in a separate process is what makes the time limit enforceable (Ipopt
and MUMPS cannot be interrupted from Python; the parent kills the sandbox instead) and a
crash (segfault, ``os._exit``, SIGKILL, out of memory) survivable: the parent sees the
pipe close, reports the case as crashed and starts a fresh sandbox for the next case.

Messages are length-prefixed pickles over the child's stdin and a duplicate of its
original stdout; the child's file descriptor 1 is redirected to ``/dev/null`` so that
solver printing (Ipopt writes to C ``stdout``) cannot corrupt the protocol.

Ctrl-C is the coordinator's business: a sandbox runs in its own process group (the terminal's
SIGINT does not reach it) and ignores SIGINT besides, so an interrupted batch prints one line
from the coordinator, which then kills its sandboxes, instead of a traceback from every worker.
"""

from __future__ import annotations

import os
import pickle
import queue
import socket
import struct
import subprocess
import sys
import threading
import time
import traceback
from collections import OrderedDict
from pathlib import Path

__all__ = ["Sandbox", "THREAD_ENV", "sandbox_env"]

#: Environment that pins native thread pools to one thread per worker process.
THREAD_ENV = {
    "OMP_NUM_THREADS": "1",
    "OPENBLAS_NUM_THREADS": "1",
    "MKL_NUM_THREADS": "1",
    "VECLIB_MAXIMUM_THREADS": "1",
    "NUMEXPR_NUM_THREADS": "1",
}
_CACHE_SIZE = 4
_HEADER = struct.Struct("!Q")
_ROOT = str(Path(__file__).resolve().parents[2])


def sandbox_env() -> dict:
    """Return the environment of a sandbox: this one, one thread per pool, flapopt importable.

    Returns
    -------
    dict
        ``os.environ`` with :data:`THREAD_ENV` applied, ``MALLOC_TRIM_THRESHOLD_``
        removed and this checkout of flapopt first on ``PYTHONPATH``.
    """
    env = dict(os.environ)
    env.update(THREAD_ENV)
    # Dask nannies export MALLOC_TRIM_THRESHOLD_=65536 to their workers; inherited by a
    # sandbox it makes glibc return memory after every free and slows CasADi/Ipopt by ~45 %.
    env.pop("MALLOC_TRIM_THRESHOLD_", None)
    env["PYTHONPATH"] = os.pathsep.join([_ROOT, *filter(None, [env.get("PYTHONPATH")])])
    env.setdefault("PYTHONUNBUFFERED", "1")
    return env


def _send(stream, obj) -> None:
    data = pickle.dumps(obj, protocol=pickle.HIGHEST_PROTOCOL)
    stream.write(_HEADER.pack(len(data)) + data)
    stream.flush()


def _read_exact(stream, size: int) -> bytes:
    chunks, remaining = [], size
    while remaining:
        chunk = stream.read(remaining)
        if not chunk:
            raise EOFError
        chunks.append(chunk)
        remaining -= len(chunk)
    return b"".join(chunks)


def _recv(stream):
    (size,) = _HEADER.unpack(_read_exact(stream, _HEADER.size))
    return pickle.loads(_read_exact(stream, size))


class Sandbox:
    """Parent-side handle of one solver child process.

    Parameters
    ----------
    name : str
        Label recorded with each result (``host:pid`` of the child is appended).
    """

    def __init__(self, name: str = "sandbox") -> None:
        self.name = name
        self._proc: subprocess.Popen | None = None
        self._inbox: queue.Queue = queue.Queue()
        self.info: dict = {}
        self.spawned = 0
        self._lock = threading.Lock()
        self._shut = False

    # -- lifecycle ---------------------------------------------------------------------
    def alive(self) -> bool:
        """Return True if the child process is running."""
        return self._proc is not None and self._proc.poll() is None

    def start(self, timeout: float) -> None:
        """Start the child and wait for its greeting (versions, pid) for up to ``timeout`` s."""
        self.close()
        with self._lock:  # a shutdown() from another thread either precedes this start or kills its child
            if self._shut:
                raise RuntimeError("the backend is shutting down")
            self._inbox = queue.Queue()
            proc = subprocess.Popen(
                [sys.executable, "-m", "flapopt.batch.worker", str(os.getpid())],
                stdin=subprocess.PIPE, stdout=subprocess.PIPE, env=sandbox_env(), bufsize=0, process_group=0,
            )
            self._proc = proc
            self.spawned += 1
        threading.Thread(target=self._reader, args=(proc, self._inbox), daemon=True).start()
        msg = self._get(timeout)
        if msg is None or msg[0] != "hello":
            self.close()
            raise RuntimeError(f"solver sandbox failed to start (exit code {proc.poll()})")
        self.info = msg[1]

    @staticmethod
    def _reader(proc: subprocess.Popen, inbox: queue.Queue) -> None:
        try:
            while True:
                inbox.put(_recv(proc.stdout))
        except (EOFError, OSError, ValueError, pickle.UnpicklingError):
            inbox.put(None)

    def _get(self, timeout: float | None):
        try:
            return self._inbox.get(timeout=timeout)
        except queue.Empty:
            return "timeout"

    def shutdown(self) -> None:
        """Kill the child and refuse to start another (the backend is closing, e.g. after Ctrl-C)."""
        with self._lock:
            self._shut = True
        self.close()

    def close(self) -> None:
        """Kill the child (if any) and reap it."""
        proc, self._proc = self._proc, None
        if proc is None:
            return
        try:
            if proc.poll() is None:
                proc.kill()
            proc.wait(timeout=10)
        except (OSError, subprocess.TimeoutExpired):  # pragma: no cover - best effort
            pass
        for stream in (proc.stdin, proc.stdout):
            try:
                stream.close()
            except OSError:  # pragma: no cover
                pass

    # -- one case ------------------------------------------------------------------------
    def run(self, task: dict, *, time_limit_s: float | None, build_time_limit_s: float) -> dict:
        """Solve one case in the child, enforcing the limits.

        Parameters
        ----------
        task : dict
            ``{"problem": resolved reference, "fixed", "params", "start", "seed",
            "max_iter", "warm_start"}``.
        time_limit_s : float or None
            Wall-clock limit of the solve (from the moment the problem is built).
        build_time_limit_s : float
            Wall-clock limit of starting the child and building the problem.

        Returns
        -------
        dict
            ``{"kind": "result" | "timeout" | "crashed", ...}``; a result carries the
            normalised solve result (or ``status="error"`` with the traceback) and the
            timings ``build_time_s``, ``call_time_s``, ``wall_time_s``.
        """
        t0 = time.perf_counter()
        startup = 0.0
        try:
            if not self.alive():
                self.start(build_time_limit_s)
                startup = time.perf_counter() - t0
            _send(self._proc.stdin, task)
        except (OSError, RuntimeError) as exc:
            self.close()
            return {"kind": "crashed", "error": f"worker could not start or take the case: {exc}",
                    "wall_time_s": time.perf_counter() - t0, "worker": self.name}
        msg = self._get(build_time_limit_s)
        phase, limit = "problem build", build_time_limit_s
        if isinstance(msg, tuple) and msg[0] == "built":
            phase, limit = "solve", time_limit_s
            msg = self._get(time_limit_s)
        worker = f"{self.name}@{self.info.get('host', '?')}:{self.info.get('pid', '?')}"
        wall = time.perf_counter() - t0
        if msg == "timeout":
            self.close()
            return {"kind": "timeout", "error": f"{phase} exceeded {limit:g} s; worker killed",
                    "wall_time_s": wall, "worker": worker, "versions": self.info}
        if msg is None:
            try:
                code = self._proc.wait(timeout=10) if self._proc is not None else None
            except subprocess.TimeoutExpired:  # pipe closed but still running: a dead worker all the same
                code = None
            self.close()
            return {"kind": "crashed", "error": f"worker process died (exit code {code})",
                    "wall_time_s": wall, "worker": worker, "versions": self.info}
        out = dict(msg[1])
        out.update(kind="result", wall_time_s=wall, startup_time_s=startup, worker=worker, versions=self.info)
        return out


# -- child side ------------------------------------------------------------------------------
def _die_with_parent(parent_pid: int) -> None:
    """Make the child exit when the coordinator dies, even when it is killed with SIGKILL."""
    if sys.platform.startswith("linux"):
        try:
            import ctypes
            import signal

            libc = ctypes.CDLL("libc.so.6", use_errno=True)
            libc.prctl(1, int(signal.SIGKILL))  # PR_SET_PDEATHSIG
        except (OSError, AttributeError):  # pragma: no cover
            pass
    if os.getppid() != parent_pid:
        os._exit(0)

    def watch() -> None:  # portable fallback while Python code runs
        while True:
            time.sleep(1.0)
            if os.getppid() != parent_pid:
                os._exit(0)

    threading.Thread(target=watch, daemon=True).start()


def _versions() -> dict:
    info = {"pid": os.getpid(), "host": socket.gethostname(), "python": sys.version.split()[0]}
    try:
        import importlib.metadata as md

        info["flapopt"] = md.version("flapopt")
    except Exception:  # noqa: BLE001 - not installed: a source checkout
        try:
            import flapopt

            info["flapopt"] = getattr(flapopt, "__version__", "unknown")
        except ImportError:  # pragma: no cover
            info["flapopt"] = "unknown"
    try:
        import casadi

        info["casadi"] = casadi.__version__
    except ImportError:  # pragma: no cover
        info["casadi"] = None
    return info


def _solve_one(task: dict, cache: OrderedDict, out) -> dict:
    from flapopt.batch.problem import build_problem, normalise_result
    from flapopt.batch.spec import canonical_json

    key = task["problem"]["key"] + "|" + canonical_json(task["fixed"])
    build_time = 0.0
    if key in cache:
        cache.move_to_end(key)
        entry = cache[key]
    else:
        t = time.perf_counter()
        try:
            entry = (build_problem(task["problem"], task["fixed"]), None)
        except Exception as exc:  # noqa: BLE001 - reported per case, cached so it is not rebuilt
            entry = (None, f"problem build failed: {type(exc).__name__}: {exc}\n{traceback.format_exc(limit=8)}")
        build_time = time.perf_counter() - t
        cache[key] = entry
        while len(cache) > _CACHE_SIZE:
            cache.popitem(last=False)
    _send(out, ("built", build_time))
    problem, build_error = entry
    if build_error is not None:
        return {"status": "error", "success": False, "error": build_error, "build_time_s": build_time}
    t = time.perf_counter()
    try:
        raw = problem.solve(dict(task["params"]), start=task["start"], seed=task["seed"],
                            max_iter=task["max_iter"], warm_start=task.get("warm_start"))
        call_time = time.perf_counter() - t
        result = normalise_result(raw)
    except SystemExit as exc:  # the problem's own sys.exit is its failure, not the worker's death
        return {"status": "error", "success": False, "build_time_s": build_time,
                "call_time_s": time.perf_counter() - t, "error": f"solve() called sys.exit({exc.code!r})"}
    except Exception as exc:  # noqa: BLE001 - a failing case is a recorded result
        return {"status": "error", "success": False, "build_time_s": build_time,
                "call_time_s": time.perf_counter() - t,
                "error": f"{type(exc).__name__}: {exc}\n{traceback.format_exc(limit=8)}"}
    result.pop("extra", None)  # warm-start data is not stored (and may not pickle)
    result.update(build_time_s=build_time, call_time_s=call_time)
    return result


def main(argv: list[str] | None = None) -> int:
    """Entry point of the sandbox child: greet, then solve cases until stdin closes."""
    argv = sys.argv[1:] if argv is None else argv
    import signal

    signal.signal(signal.SIGINT, signal.SIG_IGN)  # see the module docstring: the coordinator handles Ctrl-C
    _die_with_parent(int(argv[0]) if argv else os.getppid())
    out = os.fdopen(os.dup(1), "wb", buffering=0)
    devnull = os.open(os.devnull, os.O_WRONLY)
    os.dup2(devnull, 1)
    sys.stdout = open(os.devnull, "w")  # noqa: SIM115 - lives as long as the process
    inp = os.fdopen(os.dup(0), "rb", buffering=0)
    _send(out, ("hello", _versions()))
    cache: OrderedDict = OrderedDict()
    while True:
        try:
            task = _recv(inp)
        except EOFError:
            return 0
        _send(out, ("result", _solve_one(task, cache, out)))


if __name__ == "__main__":
    raise SystemExit(main())
