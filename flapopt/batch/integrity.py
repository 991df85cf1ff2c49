"""Integrity of a results store: what is damaged, and who holds a lock.

A store is checked when it is opened (:class:`~flapopt.batch.store.ResultsStore`, through
:func:`check`), so a batch never resumes into a damaged file and ``flapopt results`` never
prints a traceback for one.  The check has three layers, cheapest first:

1. **The files as bytes**, before SQLite touches them (:func:`raw_problem`,
   :func:`wal_problem`): the 100-byte SQLite header (format string, page size, format
   bytes, encoding) and the file size against the page count the header declares (a store
   truncated in place); the shared-memory index (``-shm``) against the ``-wal`` it
   describes (a ``-wal`` deleted or cut after its runner was killed: SQLite itself would
   silently rebuild the index and forget those commits).  Raw reads are skipped while this
   process has the store open, because closing any descriptor of a file drops the
   process's POSIX locks on it, SQLite's included.
2. **SQLite's own check**, ``PRAGMA quick_check``, in one read snapshot (:func:`inspect`).
3. **The store's invariants**: application id and schema version (also in ``meta``), the
   tables and columns of the schema, the rows of the ``results`` table against its
   primary-key index and against the count the store keeps itself (``meta`` key
   :data:`COUNT_KEY`, kept by triggers in the transaction of every insert and delete), and
   that every row's required fields are present and its JSON fields parse.

A damaged store becomes :class:`~flapopt.batch.store.StoreError` ``kind="damaged"``, whose
one-line message says what is damaged and how many results :mod:`flapopt.batch.salvage`
can still read; a lock held longer than the busy timeout becomes ``kind="locked"``, naming
the holder from ``/proc/locks`` (pid, command line, runner id of its leases).

This module imports :mod:`flapopt.batch.salvage` (to count what is readable) and
:mod:`flapopt.batch.schema` (the store's definition, the settings and the count of this
process's connections, re-exported here); the store imports it, never the reverse.
"""

from __future__ import annotations

import contextlib
import dataclasses
import os
import re
import socket
import sqlite3
import struct
import urllib.parse
from pathlib import Path

from flapopt.batch.salvage import _as_row, readable_rows
from flapopt.batch.schema import (
    _APP_OFFSET,
    _COLUMNS,
    _HEADER,
    _MAGIC,
    _SHM_VERSION,
    APPLICATION_ID,
    BUSY_ENV,
    COUNT_KEY,
    NEWEST_PLAUSIBLE_SCHEMA,
    SCHEMA_VERSION,
    StoreError,
    _Header,
    _one_line,
    busy_timeout,
    in_use,
    is_busy,
    is_corrupt,
    owner_is_dead,
    register,
)
from flapopt.errors import InputError

__all__ = ["Inspection", "check", "diagnose", "busy_timeout", "register", "in_use", "lock_holders", "describe_holders",
           "raw_problem", "wal_problem", "inspect", "looks_like_damaged_store", "locked_error", "damaged_error",
           "is_busy", "is_corrupt", "check_store_path", "connect_readonly", "BUSY_ENV", "COUNT_KEY"]


# -- the files as bytes -------------------------------------------------------------------------
def _read(path: Path, n: int, offset: int = 0) -> bytes:
    fd = os.open(path, os.O_RDONLY)
    try:
        return os.pread(fd, n, offset)
    finally:
        os.close(fd)


def _size(path: Path) -> int | None:
    try:
        return os.stat(path).st_size
    except OSError:
        return None


def _ours(head: bytes) -> bool:
    return len(head) >= 72 and struct.unpack(">I", head[_APP_OFFSET:_APP_OFFSET + 4])[0] == APPLICATION_ID


def looks_like_damaged_store(head: bytes) -> bool:
    """Whether a file that does not start with the SQLite magic is a store with a damaged header.

    True for a proper prefix of the magic (a store truncated to a few bytes) and for a header
    whose magic is broken but whose application id is flapopt's.
    """
    return (0 < len(head) < len(_MAGIC) and _MAGIC.startswith(head)) or (head[:16] != _MAGIC and _ours(head))


def raw_problem(path: Path) -> str | None:
    """What is wrong with the store file as bytes (header, size), or None; opens no database.

    Parameters
    ----------
    path : pathlib.Path
        The store.
    """
    size = _size(path)
    if not size:
        return None
    head = _read(path, _HEADER)
    if len(head) < _HEADER:
        return f"truncated: the file has {size} bytes, less than the {_HEADER}-byte SQLite header"
    if head[:16] != _MAGIC:
        return "its SQLite header is damaged (the 16-byte format string is wrong)"
    hdr = _Header.parse(head)
    if not hdr.page_size_valid():
        return f"its SQLite header is damaged (page size {hdr.page_size})"
    if hdr.write_version not in (1, 2) or hdr.read_version not in (1, 2):
        return f"its SQLite header is damaged (file format versions {hdr.write_version}/{hdr.read_version})"
    # schema format and encoding are 0 in a header written before the first table (the
    # newer page 1 is then in the -wal)
    if hdr.fractions != (64, 32, 32) or hdr.reserved > 64 or hdr.schema_format > 4:
        return "its SQLite header is damaged (payload fractions, reserved bytes or schema format)"
    if _ours(head) and hdr.encoding not in (0, 1):
        return f"its SQLite header is damaged (text encoding {hdr.encoding}; a flapopt store is UTF-8)"
    declared = hdr.pages * hdr.page_size
    if hdr.pages and hdr.change_counter == hdr.valid_for and size < declared:
        return (f"truncated: the file has {size} bytes, its header says {hdr.pages} pages of "
                f"{hdr.page_size} bytes ({declared} bytes)")
    if size % hdr.page_size:
        return f"truncated: the file has {size} bytes, not a whole number of {hdr.page_size}-byte pages"
    return None


def wal_problem(path: Path) -> str | None:
    """What is wrong with the ``-wal`` against its ``-shm`` index, or None.

    Catches a ``-wal`` that was deleted, cut short or swapped after its runner was killed:
    the index still lists commits that are not in the main file.  Call it only while no
    other process holds the store (:func:`lock_holders`): a live writer moves both files.
    """
    shm, wal = Path(f"{path}-shm"), Path(f"{path}-wal")
    if not shm.is_file():
        return None
    try:
        index = _read(shm, 136)
    except OSError:
        return None
    if len(index) < 136 or index[:48] != index[48:96]:
        return None  # no index, or one being written: nothing reliable to compare
    version, = struct.unpack("=I", index[0:4])
    is_init, page_size, frames = index[12], struct.unpack("=H", index[14:16])[0], struct.unpack("=I", index[16:20])[0]
    backfilled, = struct.unpack("=I", index[96:100])
    if version != _SHM_VERSION or not is_init or frames <= backfilled:
        return None  # everything the index lists is in the main file already
    page_size = 65536 if page_size == 1 else page_size
    pending = frames - backfilled
    size = _size(wal)
    if size is None:
        return (f"its -wal file is missing: the index {shm.name!r} lists {pending} committed page write(s) "
                f"that are not in the main file")
    need = 32 + frames * (24 + page_size)
    if size < need:
        return (f"its -wal file is cut short: {size} bytes where the index {shm.name!r} lists commits "
                f"up to byte {need}")
    if _read(wal, 8, 16) != index[32:40]:
        return f"its -wal file is not the one its index {shm.name!r} describes (replaced or restored from elsewhere?)"
    return None


# -- opening ---------------------------------------------------------------------------------------
def check_store_path(path: str | Path) -> None:
    """Refuse a path that cannot be a store file (a folder, under a file, not SQLite), creating nothing.

    Raises
    ------
    flapopt.errors.InputError
        Naming the path and what is wrong with it.
    """
    path = Path(path)
    if path.is_dir():
        raise InputError(f"results store {str(path)!r} is a directory; give a file such as "
                         f"{str(path / 'results.sqlite')!r}")
    for parent in path.parents:
        if parent.exists():
            if not parent.is_dir():
                raise InputError(f"results store {str(path)!r}: {str(parent)!r} is a file, not a folder")
            break
    if path.exists() and not path.is_file():
        raise InputError(f"results store {str(path)!r} is not a regular file")
    if path.is_file() and path.stat().st_size > 0 and not in_use(path):  # (open in this process: a store)
        try:
            with open(path, "rb") as fh:
                head = fh.read(100)
        except OSError as exc:
            raise InputError(f"cannot read results store {str(path)!r}: {exc.strerror or exc}") from exc
        # a store whose first bytes are damaged is reported as damaged when it is opened
        if head[:len(_MAGIC)] != _MAGIC and not looks_like_damaged_store(head):
            raise InputError(f"{str(path)!r} is not a flapopt results store: it is not an SQLite database")


def _wal_mode(path: Path) -> bool:
    """True if the database header says WAL (file format read/write versions 2)."""
    try:
        with open(path, "rb") as fh:
            head = fh.read(20)
    except OSError:
        return False
    return len(head) == 20 and head[18] == 2 and head[19] == 2


def connect_readonly(path: Path) -> sqlite3.Connection:
    """A read-only connection to a store, also on read-only media (immutable, when safe).

    Raises
    ------
    flapopt.errors.InputError
        If it cannot be opened (and why, for a WAL store on read-only media).
    flapopt.batch.store.StoreError
        ``kind="locked"`` if another process holds it exclusively.
    """
    uri = "file:" + urllib.parse.quote(str(path.resolve()))
    try:
        db = sqlite3.connect(uri + "?mode=ro", uri=True, timeout=busy_timeout())
        db.execute("PRAGMA schema_version").fetchone()
        return db
    except sqlite3.OperationalError as exc:
        if is_busy(exc):  # another process holds it exclusively: never read around its lock
            raise locked_error(path, "reading it") from exc
        first = exc
    # A WAL database can only be opened read-only if SQLite can create (or find) its -shm
    # file; in a read-only folder it cannot.  Without pending WAL content the main file
    # holds everything and can be read as immutable; with it, say what is wrong.
    wal = Path(f"{path}-wal")
    if not _wal_mode(path):
        raise InputError(f"cannot read results store {str(path)!r}: {_one_line(first)}") from first
    if wal.is_file() and wal.stat().st_size > 0:
        raise InputError(f"cannot read results store {str(path)!r}: it is in WAL mode with commits still in "
                         f"{wal.name!r} ({wal.stat().st_size} bytes) and SQLite cannot create its shared-memory "
                         f"file there (read-only folder or media?); copy the store together with its -wal file "
                         f"to writable storage") from first
    try:
        db = sqlite3.connect(uri + "?immutable=1", uri=True, timeout=busy_timeout())
        db.execute("PRAGMA schema_version").fetchone()
        return db
    except sqlite3.OperationalError as exc:
        raise InputError(f"cannot read results store {str(path)!r}: {_one_line(first)}") from exc


# -- who holds a lock ---------------------------------------------------------------------------
_LOCK_LINE = re.compile(r"^\d+:\s+(\S+)\s+\S+\s+(READ|WRITE)\s+(-?\d+)\s+"
                        r"([0-9a-f]+):([0-9a-f]+):(\d+)\s+(\d+)\s+(\d+|EOF)")


def lock_holders(path: Path) -> list[int]:
    """Other processes holding a write lock on the store or its WAL index (``/proc/locks``; Linux).

    Reading ``/proc/locks`` opens neither file, so it cannot disturb SQLite's locks.  Only
    write locks count: every connection of a WAL database holds a read lock on it.
    """
    keys = {}
    for p, kind in ((path, "db"), (Path(f"{path}-shm"), "shm")):
        try:
            st = os.stat(p)
        except OSError:
            continue
        keys[(os.major(st.st_dev), os.minor(st.st_dev), st.st_ino)] = kind
    try:
        lines = Path("/proc/locks").read_text().splitlines()
    except OSError:
        return []
    pids: list[int] = []
    for line in lines:
        m = _LOCK_LINE.match(line)
        if m is None or m.group(2) != "WRITE":
            continue  # "->" lines are waiters, not holders
        pid = int(m.group(3))
        kind = keys.get((int(m.group(4), 16), int(m.group(5), 16), int(m.group(6))))
        start = int(m.group(7))
        # -shm bytes 120..122 are SQLite's WAL write, checkpoint and recovery locks
        if kind == "db" or (kind == "shm" and 120 <= start <= 122):
            if pid > 0 and pid != os.getpid() and pid not in pids:
                pids.append(pid)
    return pids


def describe_holders(pids: list[int], owners: list[str] = ()) -> str:
    """``pid 123 (python -m flapopt.cli batch …, runner host|boot|123|tok)`` for each holder."""
    parts = []
    host = socket.gethostname()
    for pid in pids:
        try:
            raw = Path(f"/proc/{pid}/cmdline").read_bytes().decode("utf-8", "replace")
            cmd = " ".join(raw.replace("\0", " ").split())
        except OSError:
            cmd = ""
        if len(cmd) > 80:
            cmd = cmd[:79] + "…"
        runner = next((o for o in owners if o.split("|")[0] == host and o.split("|")[2:3] == [str(pid)]), None)
        extra = ", ".join(x for x in (cmd, f"runner {runner}" if runner else "") if x)
        parts.append(f"pid {pid}" + (f" ({extra})" if extra else ""))
    return "; ".join(parts)


# -- through SQLite -----------------------------------------------------------------------------
@dataclasses.dataclass
class Inspection:
    """What :func:`inspect` found in one read snapshot.

    Attributes
    ----------
    kind : str
        ``"store"``, ``"v1"`` (a schema-1 store), ``"empty"`` (no tables) or ``"foreign"``.
    problem : str or None
        What is damaged, for a store; None when it is intact.
    rows : int or None
        Rows of the results table, when it could be counted.
    tables : list of str
        The database's tables (for the message about a foreign database).
    application_id : int
    """

    kind: str
    problem: str | None = None
    rows: int | None = None
    tables: list = dataclasses.field(default_factory=list)
    application_id: int = 0


def inspect(db: sqlite3.Connection, path: Path) -> Inspection:
    """Check an open (read-only) connection to a store: ``quick_check`` and the store's invariants.

    Runs in one read transaction, so the counts compare one snapshot even while another
    runner writes.  A database error that means damage (``SQLITE_CORRUPT``, ``SQLITE_NOTADB``)
    becomes ``problem``; others (busy, cannot open) propagate as :class:`sqlite3.Error`.

    Raises
    ------
    flapopt.errors.InputError
        For a store of a newer schema (written by a newer flapopt).
    """
    try:
        db.execute("BEGIN")
        try:
            return _inspect(db, path)
        finally:
            if db.in_transaction:
                db.execute("COMMIT")
    except sqlite3.DatabaseError as exc:
        if not is_corrupt(exc):
            raise
        return Inspection("store", f"SQLite cannot read it ({' '.join(str(exc).split())})")


def _inspect(db: sqlite3.Connection, path: Path) -> Inspection:
    app = db.execute("PRAGMA application_id").fetchone()[0]
    version = db.execute("PRAGMA user_version").fetchone()[0]
    tables = sorted(n for (n,) in db.execute("SELECT name FROM sqlite_master WHERE type = 'table'"))
    if not tables:
        if app == 0:
            return Inspection("empty", tables=tables)
        return Inspection("store", "it has no tables (its schema page is lost)", tables=tables, application_id=app)
    columns = {r[1] for r in db.execute("PRAGMA table_info(results)")} if "results" in tables else set()
    core = {n for n, _ in _COLUMNS if n != "runner"}
    meta_version = None
    if "meta" in tables:
        row = db.execute("SELECT value FROM meta WHERE key = 'schema_version'").fetchone()
        meta_version = row[0] if row else None
    shaped = core <= columns and meta_version is not None  # a flapopt store by its tables, whatever its header says
    check = [r[0] for r in db.execute("PRAGMA quick_check(20)")]
    found = Inspection("store", tables=tables, application_id=app)
    if check != ["ok"]:
        if app != APPLICATION_ID and not shaped:
            found.kind = "foreign"
        more = f" and {len(check) - 1} more" if len(check) > 1 else ""
        found.problem = f"SQLite's integrity check reports {' '.join(check[0].split())!r}{more}"
        return found
    if app == APPLICATION_ID:
        if SCHEMA_VERSION < version <= NEWEST_PLAUSIBLE_SCHEMA:
            raise InputError(f"results store {str(path)!r} has schema version {version}, written by a newer "
                             f"flapopt; this one reads versions up to {SCHEMA_VERSION}")
        if version != SCHEMA_VERSION:
            found.problem = (f"its schema version (PRAGMA user_version) is {version}, which no flapopt writes "
                             f"(its meta table says {meta_version})")
            return found
        if meta_version != str(SCHEMA_VERSION):
            found.problem = f"its meta table says schema version {meta_version!r}, its header {version}"
            return found
    elif app == 0 and meta_version == "1" and "leases" not in tables and core <= columns:
        found.kind = "v1"
    elif shaped:
        found.problem = (f"its application id is {app:#x}, not flapopt's {APPLICATION_ID:#x} "
                         f"(its tables are a flapopt store's)")
        return found
    else:
        found.kind = "foreign"
        return found
    missing = sorted({"results", "meta"} - set(tables)) + (["leases"] if found.kind == "store"
                                                           and "leases" not in tables else [])
    want = core | ({"runner"} if found.kind == "store" else set())
    if missing or not want <= columns:
        what = f"table(s) {', '.join(missing)}" if missing else f"column(s) {', '.join(sorted(want - columns))}"
        found.problem = f"its schema lacks {what}"
        return found
    n = db.execute("SELECT COUNT(*) FROM results NOT INDEXED").fetchone()[0]
    found.rows = n
    try:
        indexed = db.execute("SELECT COUNT(*) FROM results INDEXED BY sqlite_autoindex_results_1").fetchone()[0]
    except sqlite3.OperationalError:  # no such index: a store made by hand
        indexed = n
    if indexed != n:
        found.problem = f"its results table holds {n} rows but its case index lists {indexed}"
        return found
    row = db.execute("SELECT value FROM meta WHERE key = ?", (COUNT_KEY,)).fetchone()
    if row is not None and str(row[0]) != str(n):
        found.problem = f"it holds {n} results but its own count says {row[0]} (pages lost or from another state)"
        return found
    bad = _bad_rows(db)
    if bad:
        found.problem = f"{bad} of its {n} rows have missing or unreadable fields"
    return found


def _bad_rows(db: sqlite3.Connection) -> int:
    """Rows whose required fields are missing or whose JSON does not parse (SQL first, else Python)."""
    checks = ("case_hash IS NULL OR typeof(case_hash) != 'text' OR status IS NULL OR success NOT IN (0, 1) "
              "OR inputs IS NULL OR params IS NULL OR json_valid(inputs) = 0 OR json_valid(params) = 0 "
              "OR (x IS NOT NULL AND x != '' AND json_valid(x) = 0) "
              "OR (outputs IS NOT NULL AND outputs != '' AND json_valid(outputs) = 0)")
    try:
        return db.execute(f"SELECT COUNT(*) FROM results WHERE {checks}").fetchone()[0]
    except sqlite3.OperationalError as exc:
        if "json_valid" not in str(exc):  # an SQLite without JSON functions (before 3.38): decode here
            raise
    names = [n for n, _ in _COLUMNS if n != "runner"]
    return sum(_as_row(list(values)) is None for values in db.execute(f"SELECT {', '.join(names)} FROM results"))


# -- the check at open, and its errors --------------------------------------------------------
def diagnose(path: Path) -> tuple[str | None, bool, str]:
    """Run the integrity check of an existing store without raising for damage; read-only.

    Parameters
    ----------
    path : pathlib.Path
        The store (absolute).

    Returns
    -------
    problem : str or None
        What is damaged, or None for an intact store.
    use_wal : bool
        Whether its ``-wal`` may be read (False when it does not match its index).
    kind : str
        As :attr:`Inspection.kind` (``"foreign"`` for another database).

    Raises
    ------
    flapopt.batch.store.StoreError
        ``kind="locked"``.
    flapopt.errors.InputError
        A store of a newer schema, or a file SQLite cannot open at all (permissions).
    """
    raw = not in_use(path)  # this process has it open: its files were checked then
    problem = wal = None
    if raw and not _size(path):
        # flapopt creates a store whole (built aside, then linked into place), so an empty
        # file at a store's path is one that was truncated
        problem = "the file is empty (0 bytes; truncated in place?)"
    elif raw:
        problem = raw_problem(path)
        holders = lock_holders(path)
        # a live checkpoint writes page 1 (the new page count) before it grows the file page by
        # page (SQLite pre-sizes only with a chunk size), so a short file with a checkpointer at
        # work, or one that changed since the first look, is not a truncated one
        if problem is not None and problem.startswith("truncated") and (holders or raw_problem(path) != problem):
            problem = None
        if problem is None and not holders:  # a live writer moves its -wal and index
            wal = wal_problem(path)
    if problem or wal:
        return problem or wal, wal is None, "store"
    try:
        db = connect_readonly(path)
    except sqlite3.DatabaseError as exc:
        if not is_corrupt(exc):
            raise InputError(f"cannot open results store {str(path)!r}: {_one_line(exc)}") from exc
        return f"SQLite cannot read it ({_one_line(exc)})", True, "store"
    try:
        found = inspect(db, path)
    except sqlite3.Error as exc:
        if is_busy(exc):
            raise locked_error(path, "checking it", db) from exc
        raise InputError(f"cannot open results store {str(path)!r}: {_one_line(exc)}") from exc
    finally:
        db.close()
    return found.problem, True, found.kind


def check(path: Path) -> None:
    """The integrity check at open (:func:`diagnose`), raising StoreError ``"damaged"``.

    A foreign database passes: opening it names what it is.
    """
    problem, use_wal, _ = diagnose(path)
    if problem:
        # a -wal that does not match its index is not read (SQLite would rebuild the index
        # from it and lose the evidence): the main file alone is what is left
        raise damaged_error(path, problem, use_wal=use_wal, scan=not in_use(path))


def locked_error(path: Path, action: str = "", db: sqlite3.Connection | None = None):
    """StoreError ``"locked"`` naming the processes that hold the lock (and their runner ids)."""
    owners: list[str] = []
    if db is not None:
        with contextlib.suppress(sqlite3.Error):
            owners = [o for (o,) in db.execute("SELECT DISTINCT owner FROM leases")]
    who = describe_holders(lock_holders(path), owners)
    if not who:
        live = [o for o in owners if not owner_is_dead(o)]
        who = "another process" + (f" (runners with leases on it: {', '.join(live)})" if live else
                                   " (not identified)")
    return StoreError(f"results store {str(path)!r} is locked by {who}{' while ' + action if action else ''}; "
                         f"waited {busy_timeout():g} s ({BUSY_ENV}); let it finish or stop it, then rerun",
                         "locked")


def damaged_error(path: Path, problem: str, *, use_wal: bool = True, scan: bool = True):
    """StoreError ``"damaged"``: what is damaged and how many results can still be read."""
    try:
        n = len(readable_rows(path, use_wal=use_wal, scan=scan, timeout=min(busy_timeout(), 5.0)))
    except Exception:  # noqa: BLE001 - counting is best effort: the damage is what must be reported
        n = None
    if n is None:
        can = "its results could not be counted"
    elif n == 0:
        can = "no stored result can be read from it; move it away to start a new store"
    else:
        can = (f"{n} stored result(s) can still be read: recover them with `flapopt results {path} --salvage "
               f"NEW.sqlite` and resume into NEW.sqlite")
    return StoreError(f"results store {str(path)!r} is damaged: {_one_line(problem)}; nothing was written to "
                         f"it; {can}", "damaged", readable=n)
