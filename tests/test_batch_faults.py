"""Batch faults: the store removed or replaced mid-run, several runners on one store, dead
runners' leases, a full disk, dispatch faults, default time limits."""

from __future__ import annotations

import datetime as dt
import json
import os
import shutil
import sqlite3
import subprocess
import sys
import time
from collections import Counter
from pathlib import Path

import pytest

from flapopt.batch import ResultsStore, load_spec, parse_spec, plan, run_batch
from flapopt.batch.runner import BatchFault
from flapopt.batch.store import MAX_PAGES_ENV

PROBLEMS = Path(__file__).with_name("batch_problems.py").resolve()
ROOT = PROBLEMS.parents[1]


def write_spec(tmp_path: Path, body: str, name: str = "spec.toml") -> Path:
    path = tmp_path / name
    path.write_text(f'problem = "{PROBLEMS}"\n' + body)
    return path


def _count(store: Path) -> int:
    try:
        with sqlite3.connect(f"file:{store}?mode=ro", uri=True, timeout=5) as db:
            return db.execute("SELECT COUNT(*) FROM results").fetchone()[0]
    except sqlite3.OperationalError:
        return 0


def _batch(*args: str, env: dict | None = None) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, "-m", "flapopt.cli", "batch", *args, "--no-progress"], cwd=ROOT,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env)


def _wait_for_rows(store: Path, n: int, proc: subprocess.Popen) -> None:
    deadline = time.time() + 60
    while _count(store) < n and time.time() < deadline and proc.poll() is None:
        time.sleep(0.05)
    assert _count(store) >= n, f"the runner stored only {_count(store)} case(s): {proc.poll()}"


def _one_error_line(stderr: str) -> str:
    lines = stderr.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in stderr, stderr
    assert lines[0].startswith("flapopt batch: error: "), stderr
    return lines[0]


SLOW = """
starts = 2
[params]
inject = "sleep"
sleep_s = 0.15
[sweep.parameters]
a = [1.0, 1.25, 1.5, 1.75, 2.0, 2.25, 2.5, 2.75, 3.0, 3.25]
"""


@pytest.mark.parametrize("how", ["removed", "replaced"])
def test_store_folder_removed_or_replaced_mid_run_stops_loudly(tmp_path, how):
    spec = write_spec(tmp_path, SLOW)
    folder = tmp_path / "out"
    store = folder / "s.sqlite"
    proc = _batch(str(spec), "--store", str(store), "--workers", "1")
    _wait_for_rows(store, 3, proc)
    if how == "removed":
        shutil.rmtree(folder)
    else:  # the folder moved away and a fresh store in its place
        folder.rename(tmp_path / "old")
        folder.mkdir()
        ResultsStore(store).close()
    out, err = proc.communicate(timeout=60)
    assert proc.returncode == 1, (out, err)
    line = _one_error_line(err)
    assert str(store) in line
    assert ("was removed during the run" if how == "removed" else "was replaced by another file") in line
    assert "succeeded" not in out  # no summary that pretends the results are there
    if how == "replaced":
        assert _count(tmp_path / "old" / "s.sqlite") >= 3  # what it stored is in the file it had opened
        assert _count(store) == 0  # and it wrote nothing into the other file


TWO = """
starts = 2
[fixed]
log = "{log}"
[params]
inject = "sleep"
sleep_s = 0.2
[sweep.parameters]
a = [1.0, 1.25, 1.5, 1.75, 2.0, 2.25, 2.5, 2.75, 3.0, 3.25, 3.5, 3.75]
"""


def test_two_runners_on_one_store_split_the_work_and_solve_each_case_once(tmp_path):
    log = tmp_path / "solves.log"
    spec = write_spec(tmp_path, TWO.format(log=log))
    store = tmp_path / "shared.sqlite"
    total = len(load_spec(spec).cases())
    procs = [_batch(str(spec), "--store", str(store), "--workers", "1", "--json") for _ in range(2)]
    outs = [p.communicate(timeout=120) for p in procs]
    assert [p.returncode for p in procs] == [0, 0], outs
    s1, s2 = (json.loads(out) for out, _ in outs)
    assert s1["ran"] + s2["ran"] == total == 24
    assert s1["ran"] >= 1 and s2["ran"] >= 1, (s1["ran"], s2["ran"])  # both did a share
    assert s1["duplicates"] == s2["duplicates"] == 0
    assert s1["done_elsewhere"] + s1["skipped"] + s1["ran"] == total  # each saw the other's cases as done
    # every case was solved exactly once, by one of the two runners' sandboxes
    solves = Counter((json.dumps(e["params"], sort_keys=True), e["start"])
                     for e in map(json.loads, log.read_text().splitlines()))
    assert len(solves) == total and set(solves.values()) == {1}
    with ResultsStore(store, readonly=True) as db:
        rows = db.rows(with_x=False)
        assert db.leases() == []  # both released what they held
    assert len(rows) == total
    by_runner = Counter(r["runner"] for r in rows)
    assert by_runner == {s1["runner"]: s1["ran"], s2["runner"]: s2["ran"]}


FAST = """
[sweep.parameters]
a = [1.0, 1.5, 2.0, 2.5]
"""


def test_expired_lease_of_a_runner_elsewhere_is_taken_over_after_expiry(tmp_path):
    spec = write_spec(tmp_path, FAST)
    store = tmp_path / "s.sqlite"
    cases = load_spec(spec).cases()
    expires = time.time() + 2.0
    ResultsStore(store).close()
    with sqlite3.connect(store) as db:  # a runner on another host claimed two cases, then vanished
        db.executemany("INSERT INTO leases VALUES (?, ?, ?, ?)",
                       [(c.hash, "otherhost|boot|4242|dead", expires, time.time()) for c in cases[:2]])
    assert plan(load_spec(spec), store)["leased"] == 2
    summary = run_batch(spec, store, workers=1, progress=False)
    assert summary.ran == 4 and summary.taken_over == 2 and summary.failed == 0
    with ResultsStore(store, readonly=True) as db:
        rows = {r["case"]: r for r in db.rows(with_x=False)}
        assert db.leases() == []
    assert set(rows) == {c.hash for c in cases}
    for c in cases[:2]:  # they were solved only after the foreign lease had expired
        stored_at = dt.datetime.fromisoformat(rows[c.hash]["created_at"]).timestamp()
        assert stored_at >= expires - 1e-3, (stored_at, expires)  # created_at has millisecond resolution


def test_disk_full_keeps_finished_cases_exits_1_and_resume_completes(tmp_path):
    spec = write_spec(tmp_path, "starts = 4\n[fixed]\nn = 30\n[sweep.parameters]\n"
                                "a = [1.0, 1.25, 1.5, 1.75, 2.0, 2.25]\n")
    store = tmp_path / "s.sqlite"
    total = len(load_spec(spec).cases())
    ResultsStore(store).close()
    with sqlite3.connect(store) as db:
        pages = db.execute("PRAGMA page_count").fetchone()[0]
    env = {**os.environ, MAX_PAGES_ENV: str(pages + 3)}  # room for a few rows only
    proc = _batch(str(spec), "--store", str(store), "--workers", "1", env=env)
    out, err = proc.communicate(timeout=120)
    assert proc.returncode == 1, (out, err)
    line = _one_error_line(err)
    assert str(store) in line and "is full" in line and "rerun" in line
    kept = _count(store)
    assert 0 < kept < total, kept
    with sqlite3.connect(store) as db:
        assert db.execute("PRAGMA integrity_check").fetchone()[0] == "ok"
        assert db.execute("SELECT COUNT(*) FROM leases").fetchone()[0] == 0
    proc = _batch(str(spec), "--store", str(store), "--workers", "1", "--json")
    out, err = proc.communicate(timeout=120)
    assert proc.returncode == 0, err
    summary = json.loads(out)
    assert summary["skipped"] == kept and summary["ran"] == total - kept
    with ResultsStore(store, readonly=True) as db:
        assert sorted(r["case"] for r in db.rows(with_x=False)) == sorted(c.hash for c in load_spec(spec).cases())


class _FaultyBackend:
    """A backend whose dispatch fails, as the local pool's did on an infinite time limit."""

    capacity = 2

    def __init__(self) -> None:
        self._keys: list = []

    def describe(self) -> str:
        return "faulty"

    def submit(self, key, task) -> None:
        assert task["time_limit_s"] > 0 and task["time_limit_s"] < float("inf")  # every case has a finite limit
        self._keys.append(key)

    def next_result(self):
        return self._keys.pop(0), {"kind": "fault", "error": "dispatch failed: OverflowError: timeout too large"}


def test_a_dispatch_fault_stops_the_run_and_records_nothing(tmp_path):
    spec = write_spec(tmp_path, FAST)
    store = tmp_path / "s.sqlite"
    with pytest.raises(BatchFault, match="could not be dispatched.*OverflowError.*not recorded"):
        run_batch(spec, store, backend=_FaultyBackend(), progress=False)
    with ResultsStore(store, readonly=True) as db:
        assert db.count() == 0 and db.leases() == []
    summary = run_batch(spec, store, workers=1, progress=False)  # nothing was marked done
    assert summary.skipped == 0 and summary.ran == 4 and summary.succeeded == 4


def test_every_case_has_a_time_limit_the_problems_default_unless_set(tmp_path):
    body = "[fixed]\ndefault_time_limit_s = 1.0\n[[sweep.cases]]\na = 1.0\n[[sweep.cases]]\ninject = \"hang\"\n"
    spec = load_spec(write_spec(tmp_path, body))
    info = plan(spec)
    assert (info["time_limit_s"], info["time_limit_source"]) == (1.0, "problem default_time_limit_s")
    info = plan(spec, time_limit_s=2.5)
    assert (info["time_limit_s"], info["time_limit_source"]) == (2.5, "--time-limit-s")
    well = parse_spec({"problem": "batch_problems:tilted_double_well", "sweep": {"cases": [{}]}})
    info = plan(well)  # a problem that declares nothing gets the documented default
    assert (info["time_limit_s"], info["time_limit_source"]) == (3600.0, "flapopt default")
    summary = run_batch(spec, tmp_path / "s.sqlite", workers=1, progress=False)
    assert summary.time_limit_s == 1.0 and summary.statuses == {"Solve_Succeeded": 1, "timeout": 1}
    with ResultsStore(tmp_path / "s.sqlite", readonly=True) as db:
        hung = db.rows(status="timeout")[0]
    assert "solve exceeded 1 s" in hung["error"]
