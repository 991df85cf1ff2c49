"""Results-store integrity: damage detected at open, never resumed into, salvaged; locks; outputs.

Every damaged store is made from one pristine store of small rows (no overflow pages), so
SQLite's own ``dbstat`` table says which rows each page holds: the count of readable results
that a damaged store reports, and what ``--salvage`` recovers, are checked against it.
"""

from __future__ import annotations

import hashlib
import json
import os
import shutil
import sqlite3
import stat
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

from flapopt.batch import load_spec
from flapopt.batch.integrity import BUSY_ENV
from flapopt.batch.store import APPLICATION_ID, SCHEMA_VERSION, ResultsStore, StoreError
from flapopt.cli import main

PROBLEMS = Path(__file__).with_name("batch_problems.py").resolve()
ROOT = PROBLEMS.parents[1]
N = 90  # rows of the pristine store: about 8 leaf pages of 4096 bytes
SPEC = f'problem = "{PROBLEMS}"\n[sweep.parameters]\na = {{low = 0.5, high = 1.5, num = {N}}}\n'


def _row(case, spec) -> dict:
    return {"case_hash": case.hash, "problem": str(PROBLEMS), "inputs": case.inputs(spec), "params": case.params,
            "start": case.start, "seed": case.seed, "status": "Solve_Succeeded", "success": True,
            "objective": 0.25 * case.params["a"], "x": [case.params["a"]] * 12, "outputs": {"x_first": 1.0},
            "iterations": 17, "attempts": 1}


@pytest.fixture(scope="module")
def pristine(tmp_path_factory) -> dict:
    """A closed store of N finished cases of SPEC, and which page holds how many of them."""
    folder = tmp_path_factory.mktemp("pristine")
    (folder / "spec.toml").write_text(SPEC)
    spec = load_spec(folder / "spec.toml")
    store = folder / "s.sqlite"
    with ResultsStore(store) as db:
        for case in spec.cases():
            db.insert(_row(case, spec))
    with sqlite3.connect(store) as db:
        pages = db.execute("SELECT name, pageno, pagetype, ncell FROM dbstat ORDER BY pageno").fetchall()
        rows = {h: rest for h, *rest in db.execute("SELECT case_hash, inputs, params, objective, x FROM results")}
    assert not [p for p in pages if p[2] == "overflow"] and len(rows) == N
    leaves = {no: n for name, no, kind, n in pages if name == "results" and kind == "leaf"}
    assert len(leaves) >= 5 and sum(leaves.values()) == N
    return {"store": store, "spec": folder / "spec.toml", "pages": pages, "leaves": leaves, "rows": rows,
            "size": store.stat().st_size}


def _copy(pristine: dict, tmp: Path) -> Path:
    (tmp / "spec.toml").write_text(SPEC)
    shutil.copy(pristine["store"], tmp / "s.sqlite")
    return tmp / "s.sqlite"


def _page(pristine: dict, name: str, kind: str) -> int:
    return next(no for n, no, k, _ in pristine["pages"] if n == name and k == kind)


def _overwrite(path: Path, offset: int, data: bytes) -> None:
    with open(path, "r+b") as fh:
        fh.seek(offset)
        fh.write(data)


def _run(capsys, *argv: str) -> tuple[int, str, str]:
    code = main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


def _one_line(err: str) -> str:
    lines = err.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in err, err
    return lines[0]


def _snapshot(folder: Path) -> dict:
    """The folder's files and their content hashes (SQLite's -wal / -shm of a reader aside)."""
    return {p.name: hashlib.sha256(p.read_bytes()).hexdigest() for p in folder.iterdir()
            if p.is_file() and not p.name.endswith(("-wal", "-shm"))}


def _assert_damaged(capsys, store: Path, spec: Path, words: list[str], readable: int) -> None:
    """`flapopt results` and `flapopt batch` report the damage in one line, exit 1, write nothing."""
    before = _snapshot(store.parent)
    code, out, err = _run(capsys, "results", str(store))
    line = _one_line(err)
    assert code == 1 and out == "", err
    assert line.startswith("flapopt results: error: ") and str(store) in line and "is damaged" in line, line
    for word in words:
        assert word in line, (word, line)
    if readable:
        assert f"{readable} stored result(s) can still be read" in line and "--salvage" in line, line
    else:
        assert "no stored result can be read" in line, line
    code, out, err = _run(capsys, "batch", str(spec), "--store", str(store), "--workers", "1", "--no-progress")
    line = _one_line(err)
    assert code == 1 and "succeeded" not in out, (out, err)
    assert line.startswith("flapopt batch: error: ") and "is damaged" in line and str(store) in line, line
    code, out, err = _run(capsys, "batch", str(spec), "--store", str(store), "--dry-run")
    assert code == 1 and "is damaged" in _one_line(err), err
    assert _snapshot(store.parent) == before  # never resumed into, nothing beside it either


def _assert_salvaged(capsys, pristine: dict, store: Path, expected: int) -> None:
    """`--salvage` exports exactly the rows that survived, unchanged, into a clean store."""
    out = store.with_name("saved.sqlite")
    code, _, err = _run(capsys, "results", str(store), "--salvage", str(out))
    line = _one_line(err)
    if expected == 0:
        assert code == 1 and "no result could be read" in line and not out.exists(), line
        return
    assert code == 0 and f"salvaged {expected} result(s)" in line and "the store is damaged" in line, line
    with sqlite3.connect(out) as db:
        assert db.execute("PRAGMA quick_check").fetchone() == ("ok",)
        assert db.execute("PRAGMA application_id").fetchone()[0] == APPLICATION_ID
        assert db.execute("PRAGMA user_version").fetchone()[0] == SCHEMA_VERSION
        got = {h: rest for h, *rest in db.execute("SELECT case_hash, inputs, params, objective, x FROM results")}
    assert len(got) == expected and all(pristine["rows"][h] == v for h, v in got.items())
    with ResultsStore(out, readonly=True) as db:  # and it passes the integrity check
        assert db.count() == expected


# -- truncated in place ---------------------------------------------------------------------------
def _leaf_rows_below(pristine: dict, pages: int) -> int:
    return sum(n for no, n in pristine["leaves"].items() if no <= pages)


@pytest.mark.parametrize("cut", ["empty", "60 bytes", "page 1", "half", "last page", "16 bytes"])
def test_a_store_truncated_in_place_is_reported_never_resumed_and_salvaged(tmp_path, capsys, pristine, cut):
    store = _copy(pristine, tmp_path)
    size, total_pages = pristine["size"], pristine["size"] // 4096
    keep = {"empty": 0, "60 bytes": 60, "page 1": 4096, "half": total_pages // 2 * 4096,
            "last page": size - 4096, "16 bytes": size - 16}[cut]
    os.truncate(store, keep)
    # rows on whole pages survive; cutting 16 bytes off the last page loses the row stored at its end
    # (a page fills from its end; the lost bytes read as zeros, and flapopt never stores a NUL)
    readable = _leaf_rows_below(pristine, keep // 4096) if keep >= 4096 else 0
    if cut == "16 bytes":
        readable = N - (total_pages in pristine["leaves"])
    words = ["empty (0 bytes" if keep == 0 else "truncated", f"{keep} bytes" if keep else "0 bytes"]
    _assert_damaged(capsys, store, tmp_path / "spec.toml", words, readable)
    _assert_salvaged(capsys, pristine, store, readable)


# -- flipped bytes --------------------------------------------------------------------------------
@pytest.mark.parametrize(("offset", "data", "words"), [
    (3, b"X", ["SQLite header is damaged", "format string"]),
    (16, b"\x03\x00", ["page size 768"]),
    (18, b"\x07", ["file format versions 7/2"]),
    (28, b"\x00\x00\x10\x00", ["truncated", "4096 pages"]),  # the declared page count, not the file
    (56, b"\x00\x00\x00\x02", ["text encoding 2"]),
], ids=["magic", "page-size", "format-version", "page-count", "encoding"])
def test_flipped_header_bytes_are_reported_and_every_row_salvaged(tmp_path, capsys, pristine, offset, data, words):
    store = _copy(pristine, tmp_path)
    _overwrite(store, offset, data)
    _assert_damaged(capsys, store, tmp_path / "spec.toml", words, N)
    _assert_salvaged(capsys, pristine, store, N)  # the data pages are untouched: all of it comes back


def test_a_destroyed_leaf_page_loses_exactly_its_rows(tmp_path, capsys, pristine):
    store = _copy(pristine, tmp_path)
    page = sorted(pristine["leaves"])[2]  # a full page in the middle of the table
    _overwrite(store, (page - 1) * 4096, b"\xff" * 64)  # its header and cell pointers
    _assert_damaged(capsys, store, tmp_path / "spec.toml", ["SQLite"],  # its check reports it, or raises
                    N - pristine["leaves"][page])
    _assert_salvaged(capsys, pristine, store, N - pristine["leaves"][page])


@pytest.mark.parametrize("which", ["table-root", "index"])
def test_a_destroyed_root_or_index_page_spares_every_row(tmp_path, capsys, pristine, which):
    store = _copy(pristine, tmp_path)
    page = _page(pristine, "results", "internal") if which == "table-root" else \
        _page(pristine, "sqlite_autoindex_results_1", "leaf")
    _overwrite(store, (page - 1) * 4096, b"\x00" * 4096)
    # the table is unreachable through SQLite, but every leaf page is intact: all rows are read
    _assert_damaged(capsys, store, tmp_path / "spec.toml", [], N)
    _assert_salvaged(capsys, pristine, store, N)


def test_a_flipped_byte_in_one_row_is_found_though_the_tree_is_valid(tmp_path, capsys, pristine):
    store = _copy(pristine, tmp_path)
    victim = sorted(pristine["rows"])[7]
    data = bytearray(store.read_bytes())
    leaves = [(no - 1) * 4096 for no in pristine["leaves"]]
    at = next(i for i in range(len(data)) if data.startswith(victim.encode(), i)
              and any(s <= i < s + 4096 for s in leaves))
    brace = data.index(b'{"', at)  # the start of its inputs JSON
    _overwrite(store, brace, b"\xff")
    with sqlite3.connect(f"file:{store}?immutable=1", uri=True) as db:
        assert db.execute("PRAGMA quick_check").fetchone() == ("ok",)  # SQLite alone sees nothing wrong
    _assert_damaged(capsys, store, tmp_path / "spec.toml", ["1 of its 90 rows have missing or unreadable fields"],
                    N - 1)
    _assert_salvaged(capsys, pristine, store, N - 1)


# -- the store's own invariants -------------------------------------------------------------------
@pytest.mark.parametrize(("sql", "words"), [
    ("PRAGMA application_id = 4660", ["application id is 0x1234", "tables are a flapopt store's"]),
    ("PRAGMA user_version = 0", ["schema version (PRAGMA user_version) is 0"]),
    ("PRAGMA user_version = 2130706434", ["is 2130706434, which no flapopt writes"]),
    ("UPDATE meta SET value = '7' WHERE key = 'schema_version'", ["meta table says schema version '7'"]),
    ("UPDATE meta SET value = value + 3 WHERE key = 'results_count'", [f"holds {N} results but its own count "
                                                                        f"says {N + 3}"]),
], ids=["application-id", "schema-version-0", "schema-version-absurd", "meta-version", "row-count"])
def test_a_broken_identity_or_row_count_is_damage_not_a_foreign_file(tmp_path, capsys, pristine, sql, words):
    store = _copy(pristine, tmp_path)
    with sqlite3.connect(store) as db:
        db.execute(sql)
    db.close()
    _assert_damaged(capsys, store, tmp_path / "spec.toml", words, N)
    _assert_salvaged(capsys, pristine, store, N)


def test_a_schema_2_store_without_the_row_count_is_read_and_gets_one(tmp_path, pristine):
    """Stores written before the row count are accepted as they are and counted on the next write."""
    store = _copy(pristine, tmp_path)
    with sqlite3.connect(store) as db:
        db.execute("DROP TRIGGER results_count_insert")
        db.execute("DROP TRIGGER results_count_delete")
        db.execute("DELETE FROM meta WHERE key = 'results_count'")
    db.close()
    with ResultsStore(store, readonly=True) as db:
        assert db.count() == N
    with ResultsStore(store) as db:
        db.insert({"case_hash": "extra", "inputs": {}, "params": {}, "status": "error", "success": False})
    with sqlite3.connect(store) as db:
        assert db.execute("SELECT value FROM meta WHERE key = 'results_count'").fetchone() == (str(N + 1),)
    db.close()


# -- the -wal -------------------------------------------------------------------------------------
_WRITER = textwrap.dedent("""
    import os, sys
    from flapopt.batch.store import ResultsStore
    db = ResultsStore(sys.argv[1])
    for i in range(int(sys.argv[2])):
        db.insert({"case_hash": f"late{i}", "inputs": {}, "params": {"i": i}, "status": "ok", "success": True,
                   "x": [0.5] * 12})
    os._exit(0)  # killed, as by SIGKILL: its commits stay in the -wal
""")


def _killed_writer(store: Path, n: int) -> None:
    subprocess.run([sys.executable, "-c", _WRITER, str(store), str(n)], check=True, cwd=ROOT, timeout=120)
    assert Path(f"{store}-wal").stat().st_size > 0 and Path(f"{store}-shm").exists()


@pytest.mark.parametrize("how", ["deleted", "cut"])
def test_a_dropped_or_cut_wal_is_reported_and_the_main_file_salvaged(tmp_path, capsys, pristine, how):
    store = _copy(pristine, tmp_path)
    _killed_writer(store, 30)
    with ResultsStore(store, readonly=True) as db:  # intact as left: the 30 commits are read from the -wal
        assert db.count() == N + 30
    wal = Path(f"{store}-wal")
    if how == "deleted":
        wal.unlink()
    else:
        os.truncate(wal, wal.stat().st_size // 2)
    words = ["-wal file is missing", "s.sqlite-shm"] if how == "deleted" else ["-wal file is cut short"]
    for _ in range(2):  # the evidence is not consumed by the first look
        _assert_damaged(capsys, store, tmp_path / "spec.toml", words, N)
    _assert_salvaged(capsys, pristine, store, N)


@pytest.mark.parametrize("how", ["clean-backup", "new-store-with-its-wal"])
def test_closing_a_replaced_store_leaves_the_new_store_and_its_wal_intact(tmp_path, how):
    """Regression: the old connection's -wal, found by name, was replayed into (or deleted from) the new file."""
    path = tmp_path / "s.sqlite"
    old = ResultsStore(path)
    for i in range(20):
        old.insert({"case_hash": f"old{i}", "inputs": {}, "params": {}, "status": "ok", "success": True,
                    "x": [1.0] * 50})
    new = tmp_path / "new.sqlite"
    if how == "clean-backup":
        with ResultsStore(new) as db:
            for i in range(3):
                db.insert({"case_hash": f"new{i}", "inputs": {}, "params": {}, "status": "ok", "success": True})
        os.replace(new, path)
    else:
        _killed_writer(new, 3)
        new_wal = os.stat(f"{new}-wal")
        for suffix in ("", "-wal", "-shm"):
            os.replace(f"{new}{suffix}", f"{path}{suffix}")
    old.close()
    if how == "new-store-with-its-wal":
        wal = os.stat(f"{path}-wal")  # the new store's -wal survived, whole
        assert (wal.st_ino, wal.st_size) == (new_wal.st_ino, new_wal.st_size)
    with ResultsStore(path, readonly=True) as db:
        assert db.done() == ({f"new{i}" for i in range(3)} if how == "clean-backup" else
                             {f"late{i}" for i in range(3)})


# -- locks ----------------------------------------------------------------------------------------
_HOLDER = textwrap.dedent("""
    import sqlite3, sys, time
    db = sqlite3.connect(sys.argv[1], isolation_level=None)
    owner = "-"
    if sys.argv[2] == "runner":  # a runner with a lease on a case, as `flapopt batch` holds them
        from flapopt.batch.store import runner_id
        owner = runner_id()
        db.execute("INSERT INTO leases VALUES ('some-case', ?, ?, ?)", (owner, time.time() + 600, time.time()))
    if sys.argv[2] == "exclusive":
        db.execute("PRAGMA locking_mode=EXCLUSIVE")
    db.execute("BEGIN EXCLUSIVE" if sys.argv[2] == "exclusive" else "BEGIN IMMEDIATE")
    db.execute("UPDATE meta SET value = value WHERE key = 'created_at'")
    print("holding", owner, flush=True)
    sys.stdin.read()  # until the test closes our stdin
""")


@pytest.fixture
def holder():
    procs = []

    def start(store: Path, mode: str) -> tuple[subprocess.Popen, str]:
        proc = subprocess.Popen([sys.executable, "-c", _HOLDER, str(store), mode], stdin=subprocess.PIPE,
                                stdout=subprocess.PIPE, text=True, cwd=ROOT)
        procs.append(proc)
        word, owner = proc.stdout.readline().split()
        assert word == "holding"
        return proc, owner

    yield start
    for proc in procs:
        proc.stdin.close()
        proc.wait(timeout=30)


@pytest.mark.parametrize("mode", ["write", "exclusive", "runner"])
def test_a_store_locked_by_another_process_exits_1_naming_it(tmp_path, capsys, pristine, holder, monkeypatch, mode):
    monkeypatch.setenv(BUSY_ENV, "0.3")
    store = _copy(pristine, tmp_path)
    proc, owner = holder(store, mode)
    argv = ["batch", str(tmp_path / "spec.toml"), "--store", str(store), "--workers", "1", "--no-progress"]
    for command in (argv, ["results", str(store)]):
        code, out, err = _run(capsys, *command)
        if command[0] == "results" and mode != "exclusive":  # WAL readers are not blocked by a writer
            assert code == 0 and f"{N} rows" in out, err
            continue
        line = _one_line(err)
        assert code == 1 and line.startswith(f"flapopt {command[0]}: error: "), err
        assert f"results store {str(store)!r} is locked by" in line and BUSY_ENV in line, line
        if Path("/proc/locks").exists():
            assert f"pid {proc.pid}" in line and "python" in line, line
            if mode == "runner":  # named by its runner id too, from its lease
                assert f"runner {owner}" in line, line


def test_a_bad_busy_timeout_is_bad_input(tmp_path, capsys, pristine, monkeypatch):
    monkeypatch.setenv(BUSY_ENV, "soon")
    code, _, err = _run(capsys, "results", str(_copy(pristine, tmp_path)))
    assert code == 2 and BUSY_ENV in _one_line(err) and "'soon'" in err


# -- salvage and resume ---------------------------------------------------------------------------
def test_a_batch_resumes_into_the_salvaged_store_and_runs_only_the_lost_cases(tmp_path, capsys, pristine):
    store = _copy(pristine, tmp_path)
    os.truncate(store, pristine["size"] // 2 // 4096 * 4096)
    saved = tmp_path / "saved.sqlite"
    assert _run(capsys, "results", str(store), "--salvage", str(saved))[0] == 0
    with ResultsStore(saved, readonly=True) as db:
        kept = db.count()
    assert 0 < kept < N
    code, out, err = _run(capsys, "batch", str(tmp_path / "spec.toml"), "--store", str(saved), "--workers", "1",
                          "--no-progress", "--max-cases", "2", "--json")
    summary = json.loads(out)
    assert code == 0 and summary["skipped"] == kept and summary["ran"] == 2, err


def test_salvage_of_an_intact_store_copies_it_and_never_overwrites(tmp_path, capsys, pristine):
    store = _copy(pristine, tmp_path)
    code, _, err = _run(capsys, "results", str(store), "--salvage", str(tmp_path / "copy.sqlite"))
    assert code == 0 and f"salvaged {N} result(s)" in err and "the store is intact" in err
    before = _snapshot(tmp_path)
    code, _, err = _run(capsys, "results", str(store), "--salvage", str(tmp_path / "copy.sqlite"))
    assert code == 2 and "exists; give a new file name" in _one_line(err)
    assert _snapshot(tmp_path) == before


# -- options that do nothing ----------------------------------------------------------------------
@pytest.mark.parametrize(("extra", "words"), [
    (["--out", "p.png"], ["--out applies only with --plot"]),
    (["--param", "a"], ["--param applies only with --plot"]),
    (["--x", "objective", "--y", "objective"], ["--x, --y apply only with --plot"]),
    (["--with-x"], ["--with-x adds the solution vectors to --json / --csv"]),
    (["--plot", "multistart", "--out", "p.png", "--csv", "r.csv"], ["--plot cannot be combined with --csv"]),
    (["--salvage", "n.sqlite", "--json"], ["--salvage", "takes no other option", "--json"]),
    (["--salvage", ""], ["--salvage: an empty path"]),
    (["--csv", ""], ["--csv: an empty path"]),
], ids=["out", "param", "x-y", "with-x", "plot-and-csv", "salvage-and-json", "salvage-empty", "csv-empty"])
def test_options_that_would_do_nothing_are_refused(tmp_path, capsys, pristine, monkeypatch, extra, words):
    store = _copy(pristine, tmp_path)
    monkeypatch.chdir(tmp_path)
    before = _snapshot(tmp_path)
    code, out, err = _run(capsys, "results", str(store), *extra)
    line = _one_line(err)
    assert code == 2 and out == "" and line.startswith("flapopt results: error: "), err
    for word in words:
        assert word in line, (word, line)
    assert _snapshot(tmp_path) == before


# -- --csv to devices and links -------------------------------------------------------------------
def _char_device(path: Path, minor: int) -> Path:
    """A private copy of /dev/null (minor 3) or /dev/full (minor 7), or skip where that is not allowed."""
    try:
        os.mknod(path, stat.S_IFCHR | 0o600, os.makedev(1, minor))
        with open(path, "wb"):  # a nodev mount refuses to open device nodes
            pass
    except OSError as exc:
        pytest.skip(f"cannot make a private character device here: {exc.strerror or exc}")
    return path


def test_csv_writes_through_a_private_device_and_a_link_to_it(tmp_path, capsys, pristine):
    store = _copy(pristine, tmp_path)
    null = _char_device(tmp_path / "null", 3)
    link = tmp_path / "link.csv"
    link.symlink_to(null)
    for target in (null, link):
        code, _, err = _run(capsys, "results", str(store), "--csv", str(target))
        assert code == 0 and f"wrote {N} rows to {target}" in err, err
    assert stat.S_ISCHR(os.lstat(null).st_mode) and os.readlink(link) == str(null)  # nothing replaced


def test_csv_to_a_full_device_exits_1_naming_it_and_keeps_the_device(tmp_path, capsys, pristine):
    store = _copy(pristine, tmp_path)
    full = _char_device(tmp_path / "full", 7)
    code, _, err = _run(capsys, "results", str(store), "--csv", str(full))
    line = _one_line(err)
    assert code == 1 and str(full) in line and "No space left on device" in line, err
    assert stat.S_ISCHR(os.lstat(full).st_mode)


def test_csv_through_a_link_to_stdout_prints_the_rows(tmp_path, pristine):
    store = _copy(pristine, tmp_path)
    link = tmp_path / "out.csv"
    link.symlink_to("/dev/stdout")
    res = subprocess.run([sys.executable, "-m", "flapopt.cli", "results", str(store), "--csv", str(link)],
                         cwd=ROOT, capture_output=True, text=True, timeout=120)
    assert res.returncode == 0, res.stderr
    lines = res.stdout.splitlines()
    assert lines[0].startswith("case,status,") and len(lines) == N + 1
    assert link.is_symlink() and os.readlink(link) == "/dev/stdout"


def test_a_damaged_store_as_a_real_command_prints_one_line(tmp_path, pristine):
    store = _copy(pristine, tmp_path)
    os.truncate(store, pristine["size"] - 4096)
    for argv in (["results", str(store), "--json"],
                 ["batch", str(tmp_path / "spec.toml"), "--store", str(store), "--no-progress"]):
        res = subprocess.run([sys.executable, "-m", "flapopt.cli", *argv], cwd=ROOT, capture_output=True,
                             text=True, timeout=120)
        line = _one_line(res.stderr)
        assert res.returncode == 1 and res.stdout == "" and "is damaged: truncated" in line, res.stderr


def test_store_error_is_a_runtime_error_of_flapopt():
    from flapopt.errors import FlapoptRuntimeError

    err = StoreError("x", "damaged", readable=3)
    assert isinstance(err, FlapoptRuntimeError) and err.kind == "damaged" and err.readable == 3
