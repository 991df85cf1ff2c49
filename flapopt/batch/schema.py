"""What a results store is, shared by the store, its integrity check and its salvage.

:mod:`flapopt.batch.store` (the store), :mod:`flapopt.batch.integrity` (what is damaged,
who holds a lock) and :mod:`flapopt.batch.salvage` (what can still be read) build on this
module, which imports none of them; imports among the four flow one way,
``store -> integrity -> salvage -> schema``.

It holds the store's identity (:data:`APPLICATION_ID`, :data:`SCHEMA_VERSION`), its tables
(the ``results`` columns, ``meta``, ``leases`` and the row count :data:`COUNT_KEY` kept by
triggers) and how a new store file is made (:func:`create`); the SQLite file-format
constants that the raw checks and the page reader use; the error :class:`StoreError` and
the classification of SQLite's errors (:func:`is_busy`, :func:`is_corrupt`); the lease
owner ids of runners (:func:`runner_id`, :func:`owner_is_dead`); the settings read from the
environment (:data:`BUSY_ENV`, :data:`MAX_PAGES_ENV`); and the count of this process's
connections to each store file (:func:`register`, :func:`in_use`).
"""

from __future__ import annotations

import contextlib
import dataclasses
import datetime as _dt
import os
import socket
import sqlite3
import struct
import threading
import uuid
from pathlib import Path

from flapopt.errors import FlapoptRuntimeError, InputError

__all__ = ["StoreError", "APPLICATION_ID", "SCHEMA_VERSION", "COUNT_KEY", "NEWEST_PLAUSIBLE_SCHEMA", "BUSY_ENV",
           "MAX_PAGES_ENV", "busy_timeout", "register", "in_use", "is_busy", "is_corrupt", "runner_id",
           "owner_is_dead", "create", "initialise", "count_rows", "limit_pages", "write_error"]

#: ``PRAGMA application_id`` of a flapopt store (the bytes "FLAP").
APPLICATION_ID = 0x464C4150
#: ``PRAGMA user_version``: 1 = results + meta (no application id), 2 = + leases, runner.
SCHEMA_VERSION = 2
#: ``meta`` key of the row count the store maintains itself (triggers on ``results``).
COUNT_KEY = "results_count"
#: ``PRAGMA user_version`` values above the current schema up to this are "a newer flapopt";
#: anything larger cannot have been written by any flapopt (a damaged header).
NEWEST_PLAUSIBLE_SCHEMA = 1000
#: Seconds to wait for another process's lock on the store before reporting it as locked.
BUSY_ENV = "FLAPOPT_STORE_BUSY_S"
#: Fault-injection hook: limit the store to this many database pages (``PRAGMA
#: max_page_count``), which makes SQLite report "database or disk is full" portably.
MAX_PAGES_ENV = "FLAPOPT_STORE_MAX_PAGES"

# -- the tables --------------------------------------------------------------------------------
_COLUMNS = [
    ("case_hash", "TEXT PRIMARY KEY"), ("problem", "TEXT"), ("inputs", "TEXT NOT NULL"),
    ("params", "TEXT NOT NULL"), ("start", "INTEGER"), ("seed", "INTEGER"), ("status", "TEXT NOT NULL"),
    ("success", "INTEGER NOT NULL"), ("objective", "REAL"), ("x", "TEXT"), ("outputs", "TEXT"),
    ("iterations", "INTEGER"), ("solve_time_s", "REAL"), ("call_time_s", "REAL"), ("build_time_s", "REAL"),
    ("wall_time_s", "REAL"), ("attempts", "INTEGER"), ("error", "TEXT"), ("worker", "TEXT"),
    ("flapopt_version", "TEXT"), ("casadi_version", "TEXT"), ("created_at", "TEXT"), ("batch", "TEXT"),
    ("runner", "TEXT"),
]
_NAMES = [c for c, _ in _COLUMNS]
_JSON_COLUMNS = {"inputs", "params", "x", "outputs"}
_LEASES = ("CREATE TABLE IF NOT EXISTS leases (case_hash TEXT PRIMARY KEY, owner TEXT NOT NULL, "
           "expires REAL NOT NULL, claimed_at REAL NOT NULL)")
# The store counts its own rows (meta key ``results_count``) in the transaction of every
# insert and delete, so a file that lost pages but still looks like a valid tree is caught.
_COUNT_TRIGGERS = (
    "CREATE TRIGGER IF NOT EXISTS results_count_insert AFTER INSERT ON results BEGIN "
    "UPDATE meta SET value = CAST(value AS INTEGER) + 1 WHERE key = 'results_count'; END",
    "CREATE TRIGGER IF NOT EXISTS results_count_delete AFTER DELETE ON results BEGIN "
    "UPDATE meta SET value = CAST(value AS INTEGER) - 1 WHERE key = 'results_count'; END",
)

# -- the SQLite file format --------------------------------------------------------------------
_MAGIC = b"SQLite format 3\x00"
_HEADER = 100
_APP_OFFSET = 68
_SHM_VERSION = 3007000  # WALINDEX_MAX_VERSION
_WAL_MAGIC = (0x377F0682, 0x377F0683)


@dataclasses.dataclass
class _Header:
    """The fields of the 100-byte SQLite file header that the checks and the page reader use."""

    page_size: int
    write_version: int
    read_version: int
    reserved: int
    fractions: tuple
    change_counter: int
    pages: int
    freelist_trunk: int
    freelist_count: int
    schema_format: int
    encoding: int
    user_version: int
    application_id: int
    valid_for: int

    @classmethod
    def parse(cls, head: bytes) -> _Header:
        page_size = struct.unpack(">H", head[16:18])[0]
        return cls(page_size=65536 if page_size == 1 else page_size, write_version=head[18], read_version=head[19],
                   reserved=head[20], fractions=tuple(head[21:24]),
                   change_counter=struct.unpack(">I", head[24:28])[0], pages=struct.unpack(">I", head[28:32])[0],
                   freelist_trunk=struct.unpack(">I", head[32:36])[0],
                   freelist_count=struct.unpack(">I", head[36:40])[0],
                   schema_format=struct.unpack(">I", head[44:48])[0], encoding=struct.unpack(">I", head[56:60])[0],
                   user_version=struct.unpack(">I", head[60:64])[0],
                   application_id=struct.unpack(">I", head[68:72])[0], valid_for=struct.unpack(">I", head[92:96])[0])

    def page_size_valid(self) -> bool:
        return 512 <= self.page_size <= 65536 and self.page_size & (self.page_size - 1) == 0


# -- errors -----------------------------------------------------------------------------------
class StoreError(FlapoptRuntimeError):
    """The results store cannot be used as it is: damaged, locked, removed, replaced, full or unwritable.

    A runtime condition, not bad input (the command line: exit status 1, one line).

    Attributes
    ----------
    kind : str
        ``"damaged"``, ``"locked"``, ``"removed"``, ``"replaced"``, ``"full"`` or ``"io"``.
    readable : int or None
        For ``"damaged"``: how many stored results can still be read.
    """

    def __init__(self, message: str, kind: str = "io", readable: int | None = None) -> None:
        super().__init__(message)
        self.kind = kind
        self.readable = readable


def _one_line(text) -> str:
    return " ".join(str(text).split())


def is_busy(exc: BaseException) -> bool:
    """Whether an SQLite error means another connection holds a lock (SQLITE_BUSY / SQLITE_LOCKED)."""
    return isinstance(exc, sqlite3.OperationalError) and (
        getattr(exc, "sqlite_errorname", "").startswith(("SQLITE_BUSY", "SQLITE_LOCKED"))
        or "database is locked" in str(exc))


def is_corrupt(exc: BaseException) -> bool:
    """Whether an SQLite error means the file is damaged (SQLITE_CORRUPT / SQLITE_NOTADB)."""
    return isinstance(exc, sqlite3.DatabaseError) and (
        getattr(exc, "sqlite_errorname", "") in ("SQLITE_CORRUPT", "SQLITE_NOTADB", "SQLITE_IOERR_SHORT_READ")
        or "malformed" in str(exc) or "not a database" in str(exc))


def write_error(path: Path, action: str, exc: sqlite3.Error) -> StoreError:
    """StoreError ``"damaged"``, ``"full"`` or ``"io"`` for an SQLite failure while writing ``action``."""
    if is_corrupt(exc):
        return StoreError(f"results store {str(path)!r} is damaged ({_one_line(exc)}) while {action}; "
                          f"salvage what is readable with `flapopt results {path} --salvage NEW.sqlite`", "damaged")
    full = getattr(exc, "sqlite_errorname", "") == "SQLITE_FULL"
    what = "is full" if full else "cannot be written"
    return StoreError(f"results store {str(path)!r} {what} ({_one_line(exc)}) while {action}",
                      "full" if full else "io")


# -- settings -----------------------------------------------------------------------------------
def busy_timeout() -> float:
    """Seconds SQLite waits for another connection's lock (:data:`BUSY_ENV`, default 30).

    Raises
    ------
    flapopt.errors.InputError
        If the variable is not a finite number >= 0.
    """
    text = os.environ.get(BUSY_ENV, "").strip()
    if not text:
        return 30.0
    try:
        value = float(text)
    except ValueError:
        value = float("nan")
    if not 0 <= value < float("inf"):
        raise InputError(f"{BUSY_ENV} must be a number of seconds >= 0, got {text!r}")
    return value


def limit_pages(db: sqlite3.Connection, max_pages: int | None = None) -> None:
    """Limit a store's connection to ``max_pages`` pages (default :data:`MAX_PAGES_ENV`, else no limit).

    Raises
    ------
    flapopt.errors.InputError
        If the limit is not an integer.
    """
    limit = max_pages if max_pages is not None else os.environ.get(MAX_PAGES_ENV) or None
    if limit is not None:
        try:
            db.execute(f"PRAGMA max_page_count = {int(limit)}")
        except ValueError:
            raise InputError(f"{MAX_PAGES_ENV} must be an integer number of pages, got {limit!r}") from None


# -- this process's connections -------------------------------------------------------------------
# Open connections of this process, by (device, inode) of the store file.  The integrity
# check reads the files directly only when this process has none: closing any descriptor
# of a file drops all of the process's POSIX locks on it, SQLite's included.
_OPEN: dict[tuple[int, int], int] = {}
_OPEN_LOCK = threading.Lock()


def register(identity: tuple[int, int], step: int) -> None:
    """Count a connection of this process to the store file ``identity`` (+1 open, -1 closed)."""
    with _OPEN_LOCK:
        n = _OPEN.get(identity, 0) + step
        if n > 0:
            _OPEN[identity] = n
        else:
            _OPEN.pop(identity, None)


def in_use(path: Path) -> bool:
    """Whether this process has a connection to the store at ``path``."""
    try:
        st = os.stat(path)
    except OSError:
        return False
    with _OPEN_LOCK:
        return (st.st_dev, st.st_ino) in _OPEN


# -- runner identity -------------------------------------------------------------------------
def _boot_id() -> str:
    try:
        return Path("/proc/sys/kernel/random/boot_id").read_text().strip()[:8]
    except OSError:
        return "-"


def runner_id() -> str:
    """Return a new lease-owner id for this process: ``host|boot|pid|token``."""
    return f"{socket.gethostname()}|{_boot_id()}|{os.getpid()}|{uuid.uuid4().hex[:8]}"


def owner_is_dead(owner: str) -> bool:
    """Return True if ``owner`` is a runner of this host (same boot) whose process has exited.

    Runners of other hosts cannot be checked; their leases end when they expire.  A live
    process that reuses the pid only delays the take-over until the lease expires.
    """
    try:
        host, boot, pid_text, _ = owner.split("|")
        pid = int(pid_text)
    except ValueError:
        return False
    if host != socket.gethostname() or boot != _boot_id() or pid == os.getpid():
        return False
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return True
    except PermissionError:
        return False
    try:  # a killed runner that its parent has not reaped yet is a zombie, not alive
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except (OSError, IndexError):
        return False
    return state in ("Z", "X")


# -- making a store ----------------------------------------------------------------------------
def _now_iso() -> str:
    return _dt.datetime.now(_dt.UTC).isoformat(timespec="milliseconds")


def _provenance_json() -> str:
    """The creating run's provenance (flapopt.provenance: versions, commit, command line, times) as JSON."""
    import json

    from flapopt.provenance import provenance

    return json.dumps(provenance())


def count_rows(db: sqlite3.Connection) -> None:
    """Start the store's own row count (meta ``results_count``, kept by triggers); in a write transaction."""
    for sql in _COUNT_TRIGGERS:
        db.execute(sql)
    db.execute("INSERT OR REPLACE INTO meta VALUES ('results_count', (SELECT COUNT(*) FROM results))")


def initialise(db: sqlite3.Connection, kind: str) -> None:
    """Make an ``"empty"`` database a store, or upgrade a ``"v1"`` store; in a write transaction."""
    if kind == "empty":
        db.execute(f"CREATE TABLE results ({', '.join(f'{n} {t}' for n, t in _COLUMNS)})")
        db.execute("CREATE TABLE meta (key TEXT PRIMARY KEY, value TEXT)")
        db.execute("INSERT INTO meta VALUES ('created_at', ?)", (_now_iso(),))
        db.execute("INSERT INTO meta VALUES ('provenance', ?)", (_provenance_json(),))
    else:  # schema 1 -> 2: add the runner column and the leases
        if "runner" not in {r[1] for r in db.execute("PRAGMA table_info(results)")}:
            db.execute("ALTER TABLE results ADD COLUMN runner TEXT")
        # schema-1 runners recorded their own dispatch faults (e.g. an infinite time
        # limit) as 'crashed' cases; they are not results, so a rerun must solve them
        db.execute("DELETE FROM results WHERE status = 'crashed' AND error LIKE 'dispatch failed:%'")
    db.execute(_LEASES)
    db.execute("INSERT OR REPLACE INTO meta VALUES ('schema_version', ?)", (str(SCHEMA_VERSION),))
    count_rows(db)
    db.execute(f"PRAGMA application_id = {APPLICATION_ID}")
    db.execute(f"PRAGMA user_version = {SCHEMA_VERSION}")


def create(path: Path) -> None:
    """Create a new, empty store whole (and its folder): built under a temporary name beside it, then linked into place.

    So no runner (and no integrity check) ever sees a half-made store, and an empty
    file at a store's path can only be a truncated one.  If another runner links its
    new store first, that one is used.

    Raises
    ------
    flapopt.errors.InputError
        If the folder or the file cannot be created.
    """
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise InputError(f"cannot create the folder of results store {str(path)!r}: "
                         f"{exc.strerror or exc}") from exc
    if path.exists():
        return
    tmp = path.with_name(f".{path.name}.{os.getpid()}.{uuid.uuid4().hex[:8]}.new")
    try:
        try:
            db = sqlite3.connect(tmp, isolation_level=None)
            try:
                db.execute("PRAGMA journal_mode=WAL")  # persistent: the linked file is in WAL mode
                db.execute("PRAGMA synchronous=NORMAL")
                db.execute("BEGIN IMMEDIATE")
                initialise(db, "empty")
                db.execute("COMMIT")
            finally:
                db.close()  # the last connection checkpoints: all of it is in the main file
        except sqlite3.Error as exc:
            raise InputError(f"cannot create results store {str(path)!r}: {_one_line(exc)}") from exc
        try:
            os.link(tmp, path)  # never replaces: a concurrent runner's new store wins
        except FileExistsError:
            pass
        except OSError:  # no hard links here (FAT, some FUSE): rename, unless a store appeared
            if not path.exists():
                os.replace(tmp, path)
    except OSError as exc:
        raise InputError(f"cannot create results store {str(path)!r}: {exc.strerror or exc}") from exc
    finally:
        for suffix in ("", "-wal", "-shm", "-journal"):
            with contextlib.suppress(OSError):
                os.unlink(f"{tmp}{suffix}")
