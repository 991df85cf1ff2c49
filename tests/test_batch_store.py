"""The results store: identity, schema migration, lease claims, read-only media."""

from __future__ import annotations

import json
import shutil
import sqlite3
import subprocess
import time
from pathlib import Path

import pytest

from flapopt.batch import ResultsStore, load_spec, run_batch
from flapopt.batch.store import _COLUMNS, APPLICATION_ID, SCHEMA_VERSION, StoreError, runner_id
from flapopt.errors import InputError

PROBLEMS = Path(__file__).with_name("batch_problems.py").resolve()


def _row(h: str, status: str = "Solve_Succeeded", error: str | None = None) -> dict:
    return {"case_hash": h, "inputs": {}, "params": {}, "status": status, "success": status == "Solve_Succeeded",
            "error": error}


def test_claims_are_exclusive_expire_and_end_with_the_stored_case(tmp_path):
    me, other = runner_id(), "elsewhere|boot|1|x"
    assert me != runner_id()  # every run has its own id, even in one process
    with ResultsStore(tmp_path / "s.sqlite") as db:
        first = db.claim(["a", "b", "c"], 2, other, lease_s=60)
        assert first.claimed == ["a", "b"] and first.unexamined == ["c"]
        second = db.claim(["a", "b", "c", "d"], 5, me, lease_s=60)
        assert second.held == ["a", "b"] and second.claimed == ["c", "d"] and second.taken_over == 0
        assert db.claim(["c"], 1, me, lease_s=60).claimed == ["c"]  # one's own lease is renewable
        assert db.insert(_row("c"), owner=me)
        assert not db.insert(_row("c"), owner=me)  # never stored twice
        assert db.claim(["c"], 1, other, lease_s=60).done == ["c"]
        db._db.execute("UPDATE leases SET expires = ? WHERE owner = ?", (time.time() - 1, other))
        late = db.claim(["a", "b"], 5, me, lease_s=60)
        assert late.claimed == ["a", "b"] and late.taken_over == 2
        assert {lease["case"]: lease["owner"] for lease in db.leases()} == {"a": me, "b": me, "d": me}
        db.release(me)
        assert db.leases() == []


def test_identity_is_checked_before_every_commit(tmp_path):
    folder = tmp_path / "out"
    path = folder / "s.sqlite"
    with ResultsStore(path) as db:
        db.insert(_row("a"))
        folder.rename(tmp_path / "moved")
        with pytest.raises(StoreError, match="was removed during the run") as err:
            db.insert(_row("b"))
        assert err.value.kind == "removed"
        ResultsStore(path).close()  # another store at the same path
        with pytest.raises(StoreError, match="was replaced by another file") as err:
            db.claim(["b"], 1, runner_id(), 60)
        assert err.value.kind == "replaced"
        with pytest.raises(StoreError, match="was replaced"):
            db.verify()
    with ResultsStore(tmp_path / "moved" / "s.sqlite", readonly=True) as db:
        assert db.done() == {"a"}  # nothing was written after the check failed
    with ResultsStore(path, readonly=True) as db:
        assert db.count() == 0


def test_a_schema_1_store_is_migrated_and_its_dispatch_fault_rows_are_solved_again(tmp_path):
    spec = tmp_path / "spec.toml"
    spec.write_text(f'problem = "{PROBLEMS}"\n[sweep.parameters]\na = [1.0, 2.0, 3.0]\n')
    cases = load_spec(spec).cases()
    store = tmp_path / "old.sqlite"
    old_columns = [(n, t) for n, t in _COLUMNS if n != "runner"]
    with sqlite3.connect(store) as db:  # what the previous flapopt wrote, with the infinite-limit bug's rows
        db.execute("PRAGMA journal_mode=WAL")
        db.execute(f"CREATE TABLE results ({', '.join(f'{n} {t}' for n, t in old_columns)})")
        db.execute("CREATE TABLE meta (key TEXT PRIMARY KEY, value TEXT)")
        db.execute("INSERT INTO meta VALUES ('schema_version', '1')")
        for case, status, error in ((cases[0], "Solve_Succeeded", None),
                                    (cases[1], "crashed", "dispatch failed: OverflowError: timeout value is too large"),
                                    (cases[2], "crashed", "worker process died (exit code -9)")):
            db.execute("INSERT INTO results (case_hash, problem, inputs, params, status, success, error) "
                       "VALUES (?, ?, ?, ?, ?, ?, ?)",
                       (case.hash, "p", json.dumps({"fixed": {}}), json.dumps(case.params), status, 0, error))
    with ResultsStore(store, readonly=True) as db:  # readable as it is
        assert len(db.rows()) == 3 and all(r["runner"] is None for r in db.rows())
    summary = run_batch(spec, store, workers=1, progress=False)
    assert summary.skipped == 2 and summary.ran == 1  # only the dispatch fault was not a result
    with sqlite3.connect(store) as db:
        assert db.execute("PRAGMA application_id").fetchone()[0] == APPLICATION_ID
        assert db.execute("PRAGMA user_version").fetchone()[0] == SCHEMA_VERSION
        statuses = dict(db.execute("SELECT case_hash, status FROM results"))
    assert statuses == {cases[0].hash: "Solve_Succeeded", cases[1].hash: "Solve_Succeeded",
                        cases[2].hash: "crashed"}


def test_a_store_of_a_newer_schema_is_refused(tmp_path):
    ResultsStore(tmp_path / "s.sqlite").close()
    with sqlite3.connect(tmp_path / "s.sqlite") as db:
        db.execute(f"PRAGMA user_version = {SCHEMA_VERSION + 1}")
    for readonly in (False, True):
        with pytest.raises(InputError, match=f"schema version {SCHEMA_VERSION + 1}, written by a newer flapopt"):
            ResultsStore(tmp_path / "s.sqlite", readonly=readonly)


@pytest.fixture
def read_only_folder(tmp_path):
    """A folder nobody (root included) can create files in: ``chattr +i``, where allowed."""
    folder = tmp_path / "ro"
    folder.mkdir()

    def freeze() -> None:
        if shutil.which("chattr") is None or subprocess.run(["chattr", "+i", str(folder)],
                                                            capture_output=True).returncode != 0:
            pytest.skip("chattr +i is not available here (needs CAP_LINUX_IMMUTABLE on ext4/xfs/btrfs)")

    yield folder, freeze
    subprocess.run(["chattr", "-i", str(folder)], capture_output=True)


def test_a_wal_store_on_read_only_media_is_read_or_the_real_problem_named(tmp_path, read_only_folder):
    folder, freeze = read_only_folder
    with ResultsStore(folder / "clean.sqlite") as db:  # closed cleanly: everything in the main file
        db.insert(_row("a"))
    writer = ResultsStore(tmp_path / "busy.sqlite")
    writer.insert(_row("b"))  # still open: the commit is only in busy.sqlite-wal
    assert (tmp_path / "busy.sqlite-wal").stat().st_size > 0
    for suffix in ("", "-wal"):
        shutil.copy(tmp_path / f"busy.sqlite{suffix}", folder / f"busy.sqlite{suffix}")
    writer.close()
    freeze()
    with ResultsStore(folder / "clean.sqlite", readonly=True) as db:
        assert [r["case"] for r in db.rows()] == ["a"]
    with pytest.raises(InputError, match="WAL mode with commits still in 'busy.sqlite-wal'.*read-only folder"):
        ResultsStore(folder / "busy.sqlite", readonly=True)
    with pytest.raises(InputError, match="cannot open results store .*clean.sqlite"):
        ResultsStore(folder / "clean.sqlite")  # writing there is a bad path, not a foreign file


def _open_at_once(path: str, barrier, errors) -> None:
    barrier.wait()
    try:
        ResultsStore(path).close()
    except Exception as exc:  # noqa: BLE001 - reported to the test
        errors.put(f"{type(exc).__name__}: {exc}")


def test_runners_creating_one_new_store_at_the_same_moment_all_succeed(tmp_path):
    import multiprocessing

    ctx = multiprocessing.get_context("fork")  # the imports are done once; the processes start together
    errors = ctx.Queue()
    for i in range(25):
        barrier = ctx.Barrier(3)
        procs = [ctx.Process(target=_open_at_once, args=(str(tmp_path / f"s{i}.sqlite"), barrier, errors))
                 for _ in range(3)]
        for p in procs:
            p.start()
        for p in procs:
            p.join(timeout=60)
        assert [p.exitcode for p in procs] == [0, 0, 0]
    found = []
    while not errors.empty():
        found.append(errors.get())
    assert found == []
    with sqlite3.connect(tmp_path / "s0.sqlite") as db:
        assert db.execute("PRAGMA application_id").fetchone()[0] == APPLICATION_ID
