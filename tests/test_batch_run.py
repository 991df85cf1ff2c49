"""Batch runs: local pool vs Dask, failure injection, SIGKILL + resume, build-once cache."""

from __future__ import annotations

import os
import signal
import sqlite3
import subprocess
import sys
import time
from pathlib import Path

import pytest

from flapopt.batch import ResultsStore, load_spec, run_batch
from flapopt.errors import InputError

PROBLEMS = Path(__file__).with_name("batch_problems.py").resolve()
ROOT = PROBLEMS.parents[1]


def write_spec(tmp_path: Path, body: str, name: str = "spec.toml") -> Path:
    path = tmp_path / name
    path.write_text(f'problem = "{PROBLEMS}"\n' + body)
    return path


SMALL = """
name = "small"
starts = 3
[fixed]
n = 4
[sweep]
[sweep.parameters]
a = [1.0, 1.5]
b = [50.0, 100.0]
"""

FAILURES = """
name = "failures"
[run]
retries = 1
[[sweep.cases]]
a = 1.0
[[sweep.cases]]
inject = "raise"
[[sweep.cases]]
inject = "hang"
[[sweep.cases]]
inject = "exit"
[[sweep.cases]]
inject = "sigkill"
[[sweep.cases]]
inject = "bad_result"
[[sweep.cases]]
a = 2.0
[[sweep.cases]]
a = 3.0
"""


def _by_case(store) -> dict:
    with ResultsStore(store, readonly=True) as db:
        return {r["case"]: r for r in db.rows()}


def test_local_pool_and_dask_local_cluster_give_identical_results(tmp_path):
    spec = write_spec(tmp_path, SMALL)
    local = run_batch(spec, tmp_path / "local.sqlite", workers=2, progress=False)
    dask = run_batch(spec, tmp_path / "dask.sqlite", dask_local=2, progress=False)
    assert local.ran == dask.ran == 12 and local.failed == dask.failed == 0
    assert "local process pool, 2" in local.backend and "Dask LocalCluster" in dask.backend
    a, b = _by_case(tmp_path / "local.sqlite"), _by_case(tmp_path / "dask.sqlite")
    assert set(a) == set(b) == {c.hash for c in load_spec(spec).cases()}
    for h, ra in a.items():
        rb = b[h]
        for key in ("status", "success", "objective", "x", "iterations", "params", "start", "seed"):
            assert ra[key] == rb[key], (h, key)
    # the starts really differ: several local optima/values of the objective are found
    assert len({round(r["objective"], 6) for r in a.values()}) > 1
    # two distinct worker processes did the work locally, each built the problem once
    workers = {r["worker"] for r in a.values()}
    assert len(workers) == 2
    assert all(r["outputs"]["builds"] == 1 for r in a.values())
    for w in workers:
        assert sum(1 for r in a.values() if r["worker"] == w and r["build_time_s"] > 0) == 1
    assert all(r["outputs"]["omp_threads"] == "1" for r in list(a.values()) + list(b.values()))
    assert all(r["casadi_version"] and r["flapopt_version"] for r in a.values())


@pytest.mark.parametrize("backend", ["local", "dask"])
def test_injected_failures_are_recorded_and_the_rest_complete(tmp_path, backend):
    spec = write_spec(tmp_path, FAILURES)
    kw = {"workers": 2} if backend == "local" else {"dask_local": 2}
    t0 = time.perf_counter()
    summary = run_batch(spec, tmp_path / "f.sqlite", time_limit_s=1.5, progress=False, **kw)
    assert time.perf_counter() - t0 < 40
    rows = list(_by_case(tmp_path / "f.sqlite").values())
    assert len(rows) == 8 == summary.ran
    by_inject = {r["params"].get("inject", "none") + str(r["params"].get("a")): r for r in rows}
    assert by_inject["raiseNone"]["status"] == "error"
    assert "injected failure" in by_inject["raiseNone"]["error"]
    assert by_inject["hangNone"]["status"] == "timeout"
    assert "exceeded 1.5 s" in by_inject["hangNone"]["error"]
    for dead in ("exitNone", "sigkillNone"):
        assert by_inject[dead]["status"] == "crashed"
        assert by_inject[dead]["attempts"] == 2  # first try + 1 retry
    assert "exit code 3" in by_inject["exitNone"]["error"]
    assert by_inject["bad_resultNone"]["status"] == "error"
    assert "misses key(s)" in by_inject["bad_resultNone"]["error"]
    for ok in ("none1.0", "none2.0", "none3.0"):
        assert by_inject[ok]["success"] and by_inject[ok]["objective"] < 1e-8
    assert summary.succeeded == 3 and summary.failed == 5 and summary.retried == 2
    assert summary.statuses["crashed"] == 2


SLOW = """
name = "slow"
starts = 4
[params]
inject = "sleep"
sleep_s = 0.12
[sweep]
[sweep.parameters]
a = [1.0, 1.25, 1.5, 1.75, 2.0, 2.25, 2.5]
"""


def _count(store: Path) -> int:
    if not store.exists():
        return 0
    try:
        with sqlite3.connect(f"file:{store}?mode=ro", uri=True, timeout=5) as db:
            return db.execute("SELECT COUNT(*) FROM results").fetchone()[0]
    except sqlite3.OperationalError:
        return 0


def test_sigkill_mid_run_then_resume_stores_every_case_exactly_once(tmp_path):
    spec = write_spec(tmp_path, SLOW)
    store = tmp_path / "killed.sqlite"
    total = len(load_spec(spec).cases())
    assert total == 28
    proc = subprocess.Popen([sys.executable, "-m", "flapopt.cli", "batch", str(spec), "--store", str(store),
                             "--workers", "2", "--no-progress"], cwd=ROOT, stdout=subprocess.DEVNULL,
                            stderr=subprocess.PIPE)
    deadline = time.time() + 30
    while _count(store) < 6 and time.time() < deadline and proc.poll() is None:
        time.sleep(0.05)
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait(timeout=10)
    before = _count(store)
    assert 6 <= before < total, f"kill came too late or too early: {before} of {total} stored"
    with sqlite3.connect(store) as db:
        assert db.execute("PRAGMA integrity_check").fetchone()[0] == "ok"
        pids = {w.rsplit(":", 1)[1] for (w,) in db.execute("SELECT worker FROM results")}
    time.sleep(0.5)  # the sandboxes die with their coordinator (no orphans left solving)
    for pid in pids:
        assert not Path(f"/proc/{pid}").exists() or "zombie" in Path(f"/proc/{pid}/status").read_text().lower()
    with ResultsStore(store, readonly=True) as db:  # the dead runner still holds unexpired leases ...
        dead = [lease for lease in db.leases() if lease["owner"].split("|")[2] == str(proc.pid)]
        stored = db.done()
    assert dead and all(lease["expires"] > time.time() + 30 for lease in dead)
    assert not any(lease["live"] for lease in dead)  # ... but it is known to be dead: this host, pid gone
    unfinished = [lease for lease in dead if lease["case"] not in stored]

    summary = run_batch(spec, store, workers=2, progress=False)
    assert summary.skipped == before and summary.ran == total - before
    assert summary.taken_over == len(unfinished)  # taken over at once, not after the 60 s lease
    with sqlite3.connect(store) as db:
        hashes = [h for (h,) in db.execute("SELECT case_hash FROM results")]
    assert len(hashes) == total and set(hashes) == {c.hash for c in load_spec(spec).cases()}

    again = run_batch(spec, store, workers=2, progress=False)  # nothing left to do
    assert again.ran == 0 and again.skipped == total


def test_changed_spec_adds_only_new_cases(tmp_path):
    store = tmp_path / "grow.sqlite"
    first = run_batch(write_spec(tmp_path, SMALL), store, workers=1, progress=False)
    assert first.ran == 12
    grown = SMALL.replace("starts = 3", "starts = 4").replace("a = [1.0, 1.5]", "a = [1.0, 1.5, 2.0]")
    second = run_batch(write_spec(tmp_path, grown, "grown.toml"), store, workers=2, progress=False)
    assert second.skipped == 12 and second.ran == 3 * 2 * 4 - 12
    assert len(_by_case(store)) == 24


def test_unknown_parameter_and_broken_factory_are_input_errors(tmp_path):
    bad = write_spec(tmp_path, "[sweep.parameters]\nomega = [1.0]\n")
    with pytest.raises(InputError, match="unknown parameter.*'omega'.*known: a, b"):
        run_batch(bad, tmp_path / "x.sqlite", workers=1, progress=False)
    broken = tmp_path / "broken.toml"
    broken.write_text('problem = "batch_problems:broken_factory"\n[sweep.parameters]\na = [1.0]\n')
    with pytest.raises(InputError, match="cannot build problem.*ValueError"):
        run_batch(broken, tmp_path / "y.sqlite", workers=1, progress=False)
    assert not (tmp_path / "x.sqlite").exists()


def test_build_failure_in_the_workers_is_recorded_per_case(tmp_path):
    (tmp_path / "broken_problem.py").write_text(
        "def build_problem(**settings):\n    raise ValueError(f'cannot build with {settings}')\n")
    spec = tmp_path / "broken.toml"  # a script reference relative to the spec file
    spec.write_text('problem = "broken_problem.py"\nstarts = 3\n[fixed]\nn = 2\n[sweep.parameters]\na = [1.0]\n')
    summary = run_batch(spec, tmp_path / "b.sqlite", workers=1, progress=False, validate=False)
    rows = list(_by_case(tmp_path / "b.sqlite").values())
    assert summary.failed == 3 and len(rows) == 3
    assert all(r["status"] == "error" and "problem build failed: ValueError: cannot build with {'n': 2}" in r["error"]
               for r in rows)
    # the failed build is cached: only the first case paid for it
    assert sum(r["build_time_s"] > 0 for r in rows) <= 1


def _bare_dask_backend(workers: int, case_time: float):
    """A DaskBackend's scheduling state without a cluster (only the chunking logic is exercised)."""
    from flapopt.batch.backends import DaskBackend

    b = DaskBackend.__new__(DaskBackend)
    b.workers, b._fixed_chunk, b._max_chunk, b._target = workers, None, 64, 0.5
    b._futures, b._open, b._buffer, b._case_time, b._remaining = {}, {}, [], case_time, None
    b._running, b._awaited, b._ready, b._channel = set(), {}, [], None
    return b


def test_dask_chunks_are_guided_self_scheduled():
    """At most two tasks per worker thread out; each chunk ≤ unsent / (2 workers); chunks shrink to 1."""
    b = _bare_dask_backend(workers=2, case_time=0.02)  # 25 cases would fill the 0.5 s target
    remaining, sent_sizes = 100, []
    b.set_remaining(remaining)
    while True:  # the runner's submission loop, with tasks completing one at a time once 4 are out
        inflight = sum(map(len, b._open.values())) + len(b._buffer)
        if inflight < b.capacity and inflight < remaining:
            size, n = b.chunk, len(sent_sizes)
            b._futures[f"t{n}"] = (n, [f"c{n}-{i}" for i in range(size)])
            b._open[n] = set(b._futures[f"t{n}"][1])
            sent_sizes.append(size)
            assert len(b._futures) <= 2 * b.workers
            continue
        if not b._futures:
            break
        chunk, _ = b._futures.pop(next(iter(b._futures)))
        remaining -= len(b._open.pop(chunk))
        b.set_remaining(remaining)
    assert sum(sent_sizes) == 100
    assert sent_sizes[:4] == [25, 19, 14, 11]  # ceil(unsent / 4): 100, 75, 56, 42 cases not yet sent
    assert all(a >= b for a, b in zip(sent_sizes, sent_sizes[1:], strict=False))  # never growing
    assert sent_sizes[-3:] == [1, 1, 1]  # the tail is handed out case by case


def test_dask_chunk_follows_the_case_time_and_fixed_chunk():
    b = _bare_dask_backend(workers=2, case_time=0.1)
    b.set_remaining(1000)
    assert b.chunk == 5  # 0.5 s target / 0.1 s per case
    b._case_time = None
    assert b.chunk == 1  # nothing measured yet
    b._fixed_chunk = 7
    assert b.chunk == 7


STREAMED = """
name = "streamed"
[run]
time_limit_s = 120
[[sweep.cases]]
a = 1.0
[[sweep.cases]]
a = 1.5
[[sweep.cases]]
inject = "sleep"
sleep_s = 60
"""

_DASK_RUNNER = """
import sys
from flapopt.batch import run_batch
from flapopt.batch.backends import DaskBackend
if __name__ == "__main__":
    run_batch(sys.argv[1], sys.argv[2], backend=DaskBackend(local_workers=1, chunk=3), progress=False)
"""


def test_killed_dask_batch_keeps_the_cases_finished_inside_a_running_chunk(tmp_path):
    """One Dask task holds all three cases; the first two are stored while the third still runs,
    so killing everything then (coordinator, cluster, sandboxes) loses no finished case."""
    spec = write_spec(tmp_path, STREAMED)
    store = tmp_path / "streamed.sqlite"
    script = tmp_path / "run_dask.py"
    script.write_text(_DASK_RUNNER)
    proc = subprocess.Popen([sys.executable, str(script), str(spec), str(store)], cwd=ROOT,
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, start_new_session=True)
    try:
        deadline = time.time() + 50  # well before the third case's 60 s sleep ends its chunk
        while _count(store) < 2 and time.time() < deadline and proc.poll() is None:
            time.sleep(0.05)
        stored_while_running = _count(store)
        alive = proc.poll() is None
    finally:
        os.killpg(proc.pid, signal.SIGKILL)
        proc.wait(timeout=10)
    assert alive, proc.stderr.read().decode()[-2000:]
    assert stored_while_running == 2
    rows = _by_case(store)
    assert sorted(r["params"]["a"] for r in rows.values()) == [1.0, 1.5]
    assert all(r["success"] for r in rows.values())


def test_existing_dask_scheduler_runs_the_batch_and_streams_per_case(tmp_path):
    """``--scheduler ADDRESS``: an existing cluster (started here), the same results as the local pool,
    and the outcomes come back over the result channel (not only with their chunks)."""
    from distributed import LocalCluster

    from flapopt.batch.backends import DaskBackend

    spec = write_spec(tmp_path, SMALL)
    local = run_batch(spec, tmp_path / "local.sqlite", workers=1, progress=False)
    with LocalCluster(n_workers=1, threads_per_worker=1, processes=True, dashboard_address=None) as cluster:
        backend = DaskBackend(scheduler=cluster.scheduler_address, chunk=4)
        try:
            streamed = []
            channel_get = backend._channel.inbox.get

            def spy(*args, **kwargs):
                item = channel_get(*args, **kwargs)
                streamed.append(item[1])
                return item

            backend._channel.inbox.get = spy
            summary = run_batch(spec, tmp_path / "remote.sqlite", backend=backend, progress=False)
        finally:
            backend.close()
    assert summary.ran == local.ran == 12 and summary.failed == 0
    assert "Dask scheduler" in summary.backend
    a, b = _by_case(tmp_path / "local.sqlite"), _by_case(tmp_path / "remote.sqlite")
    assert set(a) == set(b)
    for h, ra in a.items():
        assert (ra["objective"], ra["x"], ra["status"]) == (b[h]["objective"], b[h]["x"], b[h]["status"])
    assert len(set(streamed)) == 12  # every case came back on its own


def test_dask_batch_completes_when_the_workers_cannot_reach_the_result_channel(tmp_path):
    """The chunk's return value is the fallback: with the channel closed every outcome still arrives."""
    from flapopt.batch.backends import DaskBackend

    spec = write_spec(tmp_path, SMALL)
    backend = DaskBackend(local_workers=1, chunk=5)
    try:
        backend._channel.close()  # connections are refused from now on
        summary = run_batch(spec, tmp_path / "fallback.sqlite", backend=backend, progress=False)
    finally:
        backend.close()
    assert summary.ran == 12 and summary.failed == 0 and summary.duplicates == 0
    assert backend._channel.inbox.empty()


def test_dask_without_the_result_channel(tmp_path):
    """``stream=False``: no listening socket; outcomes arrive per chunk."""
    from flapopt.batch.backends import DaskBackend

    spec = write_spec(tmp_path, SMALL)
    backend = DaskBackend(local_workers=1, chunk=5, stream=False)
    try:
        assert backend._channel is None
        summary = run_batch(spec, tmp_path / "chunks.sqlite", backend=backend, progress=False)
    finally:
        backend.close()
    assert summary.ran == 12 and summary.failed == 0 and summary.duplicates == 0


def test_dask_tasks_whose_cases_were_all_streamed_do_not_hold_slots():
    """Regression: with every case of the out tasks streamed back, capacity must allow a new chunk
    (else the runner sees nothing in flight and stops with cases left)."""
    b = _bare_dask_backend(workers=1, case_time=0.1)
    b._fixed_chunk = 4
    b._futures = {"t0": (0, ["a", "b", "c", "d"]), "t1": (1, ["e", "f", "g", "h"])}
    b._open = {0: {"d"}, 1: {"e", "f"}}
    assert b.capacity == 3  # two tasks still working: no new chunk
    b._open = {0: set(), 1: set()}  # everything streamed, return values not processed yet
    assert b.capacity == 4


class _FakeFuture:
    def __init__(self, key, outcomes):
        self.key, self.status, self._out = key, "finished", outcomes

    def result(self):
        return self._out

    def release(self):
        pass


class _FakeCompleted:
    def __init__(self, futures):
        self._f = list(futures)

    def has_ready(self):
        return bool(self._f)

    def __next__(self):
        return self._f.pop(0)


def test_dask_streamed_outcome_arriving_after_its_chunk_is_awaited_not_lost(monkeypatch):
    """A chunk's return value carries a place-holder for each outcome it streamed; one that has not
    arrived yet when the chunk returns is waited for, and reported as crashed only after the grace."""
    import queue
    import types

    from flapopt.batch import backends

    b = _bare_dask_backend(workers=1, case_time=0.1)
    b._channel = types.SimpleNamespace(inbox=queue.Queue())
    done = {"kind": "result", "objective": 1.0, "wall_time_s": 0.1}
    b._ac = _FakeCompleted([_FakeFuture("t0", [dict(backends.STREAMED), done])])
    b._futures, b._open, b._running = {"t0": (0, ["a", "b"])}, {0: {"a", "b"}}, {0}
    assert b.next_result() == ("b", done)  # the chunk's own outcome; "a" is still on its way
    assert b._open == {0: {"a"}} and "a" in b._awaited
    late = {"kind": "result", "objective": 2.0, "wall_time_s": 0.1}
    b._channel.inbox.put((0, "a", late))
    assert b.next_result() == ("a", late)
    assert b._open == {} and b._awaited == {}
    # one that never arrives: crashed after the grace (the runner retries crashed cases)
    b._ac = _FakeCompleted([_FakeFuture("t1", [dict(backends.STREAMED)])])
    b._futures, b._open, b._running = {"t1": (1, ["c"])}, {1: {"c"}}, {1}
    monkeypatch.setattr(backends, "STREAM_GRACE_S", 0.0)
    key, outcome = b.next_result()
    assert key == "c" and outcome["kind"] == "crashed" and "never arrived" in outcome["error"]
    assert b._open == {} and b._awaited == {}
