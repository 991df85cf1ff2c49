"""The SQLite results store: one row per solved case, crash-safe, resumable, shareable.

Each finished case is one committed transaction in WAL mode, so a batch killed at any
moment (even with SIGKILL) loses at most the cases that were in flight and never leaves
a corrupt file.  The case hash is the primary key, which makes resuming idempotent: a
case is never stored twice.

Several runners may work on one store at the same time (on one machine, see
``docs/batch.md``): a runner *leases* a case in the ``leases`` table before solving it
(an atomic ``BEGIN IMMEDIATE`` transaction), renews its leases while it works, and
deletes the lease in the transaction that stores the result.  A case whose lease has
expired, or whose runner process is known to be dead, is taken over by the next runner.

The store identifies itself by ``PRAGMA application_id`` (:data:`APPLICATION_ID`) and
``PRAGMA user_version`` (:data:`SCHEMA_VERSION`); flapopt refuses to write into any other
database.  A running batch checks before every commit that the path still names the file
it opened (device and inode), so a store that is removed or replaced during a run stops
the run loudly (:class:`StoreError`) instead of writing into a deleted file.

Columns of ``results``: ``case_hash``, ``problem``, ``inputs`` (JSON of problem, fixed
settings, params, start, seed, max_iter), ``params`` (JSON), ``start``, ``seed``,
``status``, ``success``, ``objective``, ``x`` (JSON list), ``outputs`` (JSON),
``iterations``, ``solve_time_s`` (reported by the problem), ``call_time_s`` (the
``solve()`` call in the worker), ``build_time_s``, ``wall_time_s`` (dispatch to result,
seen by the coordinator), ``attempts``, ``error``, ``worker``, ``flapopt_version``,
``casadi_version``, ``created_at`` (UTC, ISO 8601), ``batch``, ``runner`` (the runner
that stored the case, ``host|boot|pid|token``).
"""

from __future__ import annotations

import contextlib
import dataclasses
import datetime as _dt
import json
import os
import socket
import sqlite3
import threading
import time
import urllib.parse
import uuid
from pathlib import Path

from flapopt.errors import InputError

__all__ = ["ResultsStore", "StoreError", "LeaseKeeper", "Claim", "load_results", "flatten_row", "runner_id",
           "owner_is_dead", "check_store_path", "ROW_FIELDS", "APPLICATION_ID", "SCHEMA_VERSION", "MAX_PAGES_ENV"]

#: ``PRAGMA application_id`` of a flapopt store (the bytes "FLAP").
APPLICATION_ID = 0x464C4150
#: ``PRAGMA user_version``: 1 = results + meta (no application id), 2 = + leases, runner.
SCHEMA_VERSION = 2
#: Fault-injection hook: limit the store to this many database pages (``PRAGMA
#: max_page_count``), which makes SQLite report "database or disk is full" portably.
MAX_PAGES_ENV = "FLAPOPT_STORE_MAX_PAGES"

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
_SQLITE_MAGIC = b"SQLite format 3\x00"

#: Keys of a row dict returned by :meth:`ResultsStore.rows` (``x`` only with ``with_x``).
ROW_FIELDS = ["case", "status", "success", "objective", "iterations", "start", "seed", "params", "outputs",
              "problem", "fixed", "max_iter", "solve_time_s", "call_time_s", "build_time_s", "wall_time_s",
              "attempts", "error", "worker", "flapopt_version", "casadi_version", "created_at", "batch", "runner",
              "x"]


class StoreError(RuntimeError):
    """The results store failed during a run: removed, replaced, full or unwritable.

    Attributes
    ----------
    kind : str
        ``"removed"``, ``"replaced"``, ``"full"`` or ``"io"``.
    """

    def __init__(self, message: str, kind: str = "io") -> None:
        super().__init__(message)
        self.kind = kind


@dataclasses.dataclass
class Claim:
    """What :meth:`ResultsStore.claim` found for the hashes it examined.

    Attributes
    ----------
    claimed : list of str
        Now leased by the caller (at most ``n``), in the order given.
    held : list of str
        Leased by another live runner.
    done : list of str
        Already stored.
    unexamined : list of str
        Not looked at because ``n`` cases were claimed already.
    taken_over : int
        How many of ``claimed`` had an expired lease or one of a dead runner.
    """

    claimed: list = dataclasses.field(default_factory=list)
    held: list = dataclasses.field(default_factory=list)
    done: list = dataclasses.field(default_factory=list)
    unexamined: list = dataclasses.field(default_factory=list)
    taken_over: int = 0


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


# -- opening and identifying -------------------------------------------------------------------
def _one_line(text) -> str:
    return " ".join(str(text).split())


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
    if path.is_file() and path.stat().st_size > 0:
        try:
            with open(path, "rb") as fh:
                head = fh.read(len(_SQLITE_MAGIC))
        except OSError as exc:
            raise InputError(f"cannot read results store {str(path)!r}: {exc.strerror or exc}") from exc
        if head != _SQLITE_MAGIC:
            raise InputError(f"{str(path)!r} is not a flapopt results store: it is not an SQLite database")


def _wal_mode(path: Path) -> bool:
    """True if the database header says WAL (file format read/write versions 2)."""
    try:
        with open(path, "rb") as fh:
            head = fh.read(20)
    except OSError:
        return False
    return len(head) == 20 and head[18] == 2 and head[19] == 2


def _identify(db: sqlite3.Connection, path: Path) -> str:
    """Return ``"store"``, ``"v1"`` (flapopt store before application ids) or ``"empty"``; refuse others."""
    own = not db.in_transaction  # one read transaction: one snapshot, even while another runner creates the store
    try:
        if own:
            db.execute("BEGIN")
        app = db.execute("PRAGMA application_id").fetchone()[0]
        version = db.execute("PRAGMA user_version").fetchone()[0]
        tables = sorted(n for (n,) in db.execute("SELECT name FROM sqlite_master WHERE type = 'table'"))
        v1 = (app == 0 and {"results", "meta"} <= set(tables)
              and db.execute("SELECT value FROM meta WHERE key = 'schema_version'").fetchone() == ("1",))
        if own:
            db.execute("COMMIT")
    except sqlite3.DatabaseError as exc:
        if own and db.in_transaction:
            db.execute("ROLLBACK")
        if getattr(exc, "sqlite_errorname", "") in ("SQLITE_NOTADB", "SQLITE_CORRUPT"):
            raise InputError(f"{str(path)!r} is not a flapopt results store: {_one_line(exc)}") from exc
        # cannot open, read-only folder, locked, I/O error: a problem of the path, not the file's kind
        raise InputError(f"cannot open results store {str(path)!r}: {_one_line(exc)}") from exc
    if app == APPLICATION_ID:
        if version > SCHEMA_VERSION:
            raise InputError(f"results store {str(path)!r} has schema version {version}, written by a newer "
                             f"flapopt; this one reads versions up to {SCHEMA_VERSION}")
        return "store" if version == SCHEMA_VERSION else "v1"
    if app == 0 and not tables:
        return "empty"
    if v1:
        return "v1"
    raise InputError(f"{str(path)!r} is not a flapopt results store: it is an SQLite database with table(s) "
                     f"{', '.join(tables) or '(none)'} and application id {app:#x}; flapopt writes only into "
                     f"its own stores (application id {APPLICATION_ID:#x})")


def _connect_readonly(path: Path) -> sqlite3.Connection:
    uri = "file:" + urllib.parse.quote(str(path.resolve()))
    try:
        db = sqlite3.connect(uri + "?mode=ro", uri=True, timeout=30)
        db.execute("PRAGMA schema_version").fetchone()
        return db
    except sqlite3.OperationalError as exc:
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
        db = sqlite3.connect(uri + "?immutable=1", uri=True, timeout=30)
        db.execute("PRAGMA schema_version").fetchone()
        return db
    except sqlite3.OperationalError as exc:
        raise InputError(f"cannot read results store {str(path)!r}: {_one_line(first)}") from exc


def _wal(db: sqlite3.Connection, wait_s: float = 30.0) -> None:
    """Switch to WAL mode, retrying: the switch returns SQLITE_BUSY at once (without the
    busy timeout) while another runner is opening or creating the same store."""
    deadline = time.monotonic() + wait_s
    delay = 0.01
    while db.execute("PRAGMA journal_mode").fetchone()[0].lower() != "wal":
        try:
            db.execute("PRAGMA journal_mode=WAL")
        except sqlite3.OperationalError as exc:
            if getattr(exc, "sqlite_errorname", "") != "SQLITE_BUSY" or time.monotonic() > deadline:
                raise
            time.sleep(delay)
            delay = min(2 * delay, 0.2)


class ResultsStore:
    """A results store file.

    Parameters
    ----------
    path : str or pathlib.Path
        The SQLite file; created (with its parent directory) unless ``readonly``.
    readonly : bool
        Open an existing store for reading only (export, plots, dry runs).
    max_pages : int, optional
        Limit the database to this many pages (``PRAGMA max_page_count``; default from
        the environment variable :data:`MAX_PAGES_ENV`), a fault-injection hook that
        makes the store run out of space.

    Raises
    ------
    flapopt.errors.InputError
        If the path is a directory or lies under a file, a read-only store does not
        exist, or the file is not a flapopt results store (an unrelated SQLite database
        is never written into).
    """

    def __init__(self, path: str | Path, *, readonly: bool = False, max_pages: int | None = None) -> None:
        self.path = Path(path).absolute()
        self.readonly = readonly
        check_store_path(self.path)
        if readonly:
            if not self.path.is_file():
                raise InputError(f"results store {str(path)!r} does not exist")
            self._db = _connect_readonly(self.path)
            try:
                self.kind = _identify(self._db, self.path)
                if self.kind == "empty":
                    raise InputError(f"{str(path)!r} is not a flapopt results store: it is an empty database")
            except InputError:
                self._db.close()
                raise
        else:
            self._db = self._open_writable(max_pages)
        st = os.stat(self.path)
        self._identity = (st.st_dev, st.st_ino)

    def _open_writable(self, max_pages: int | None) -> sqlite3.Connection:
        try:
            self.path.parent.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise InputError(f"cannot create the folder of results store {str(self.path)!r}: "
                             f"{exc.strerror or exc}") from exc
        try:
            db = sqlite3.connect(self.path, timeout=30, isolation_level=None)
        except sqlite3.Error as exc:
            raise InputError(f"cannot open results store {str(self.path)!r}: {_one_line(exc)}") from exc
        try:
            _identify(db, self.path)  # refuse a foreign database before changing anything in it
            _wal(db)
            db.execute("PRAGMA synchronous=NORMAL")
            db.execute("BEGIN IMMEDIATE")  # another runner may be creating the same store right now
            try:
                self.kind = _identify(db, self.path)
                if self.kind in ("empty", "v1"):
                    self._initialise(db, self.kind)
                    self.kind = "store"
                db.execute("COMMIT")
            except BaseException:
                db.execute("ROLLBACK")
                raise
        except sqlite3.Error as exc:
            db.close()
            raise InputError(f"cannot open results store {str(self.path)!r}: {_one_line(exc)}") from exc
        except BaseException:
            db.close()
            raise
        limit = max_pages if max_pages is not None else os.environ.get(MAX_PAGES_ENV) or None
        if limit is not None:
            try:
                db.execute(f"PRAGMA max_page_count = {int(limit)}")
            except ValueError:
                db.close()
                raise InputError(f"{MAX_PAGES_ENV} must be an integer number of pages, got {limit!r}") from None
        return db

    @staticmethod
    def _initialise(db: sqlite3.Connection, kind: str) -> None:
        if kind == "empty":
            db.execute(f"CREATE TABLE results ({', '.join(f'{n} {t}' for n, t in _COLUMNS)})")
            db.execute("CREATE TABLE meta (key TEXT PRIMARY KEY, value TEXT)")
            db.execute("INSERT INTO meta VALUES ('created_at', ?)", (_now_iso(),))
        else:  # schema 1 -> 2: add the runner column and the leases
            if "runner" not in {r[1] for r in db.execute("PRAGMA table_info(results)")}:
                db.execute("ALTER TABLE results ADD COLUMN runner TEXT")
            # schema-1 runners recorded their own dispatch faults (e.g. an infinite time
            # limit) as 'crashed' cases; they are not results, so a rerun must solve them
            db.execute("DELETE FROM results WHERE status = 'crashed' AND error LIKE 'dispatch failed:%'")
        db.execute(_LEASES)
        db.execute("INSERT OR REPLACE INTO meta VALUES ('schema_version', ?)", (str(SCHEMA_VERSION),))
        db.execute(f"PRAGMA application_id = {APPLICATION_ID}")
        db.execute(f"PRAGMA user_version = {SCHEMA_VERSION}")

    def close(self) -> None:
        """Close the connection."""
        self._db.close()

    def __enter__(self) -> ResultsStore:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    # -- identity -------------------------------------------------------------------------
    def check_identity(self) -> None:
        """Raise :class:`StoreError` if the path no longer names the file this store opened.

        Raises
        ------
        StoreError
            ``kind="removed"`` if the file (or its folder) is gone, ``"replaced"`` if
            the path now names another file.
        """
        try:
            st = os.stat(self.path)
        except OSError as exc:
            raise StoreError(f"results store {str(self.path)!r} was removed during the run "
                             f"({exc.strerror or exc})", "removed") from exc
        if (st.st_dev, st.st_ino) != self._identity:
            raise StoreError(f"results store {str(self.path)!r} was replaced by another file during the run "
                             f"(device:inode {self._identity[0]}:{self._identity[1]} is now "
                             f"{st.st_dev}:{st.st_ino})", "replaced")

    def verify(self) -> None:
        """Check the path's identity and the open file's application id and schema version."""
        self.check_identity()
        app = self._db.execute("PRAGMA application_id").fetchone()[0]
        version = self._db.execute("PRAGMA user_version").fetchone()[0]
        if not self.readonly and (app, version) != (APPLICATION_ID, SCHEMA_VERSION):
            raise StoreError(f"results store {str(self.path)!r} changed identity during the run (application id "
                             f"{app:#x}, schema version {version})", "replaced")

    @contextlib.contextmanager
    def _write(self, action: str):
        """One write transaction, after the identity check; SQLite failures become StoreError."""
        self.check_identity()
        try:
            self._db.execute("BEGIN IMMEDIATE")
            try:
                yield self._db
                self._db.execute("COMMIT")
            except BaseException:
                if self._db.in_transaction:
                    self._db.execute("ROLLBACK")
                raise
        except sqlite3.Error as exc:
            full = getattr(exc, "sqlite_errorname", "") == "SQLITE_FULL"
            what = "is full" if full else "cannot be written"
            raise StoreError(f"results store {str(self.path)!r} {what} ({_one_line(exc)}) while {action}",
                             "full" if full else "io") from exc

    # -- cases ----------------------------------------------------------------------------
    def done(self) -> set[str]:
        """Return the hashes of the cases already stored."""
        return {h for (h,) in self._db.execute("SELECT case_hash FROM results")}

    def count(self) -> int:
        """Return the number of stored cases."""
        return self._db.execute("SELECT COUNT(*) FROM results").fetchone()[0]

    def insert(self, row: dict, *, owner: str | None = None) -> bool:
        """Store one case (and drop the caller's lease on it) in one transaction.

        Parameters
        ----------
        row : dict
            Column name -> value (see the module docstring); JSON columns may be given
            as Python objects.
        owner : str, optional
            The runner storing the case: its lease on the case is deleted.

        Returns
        -------
        bool
            False if the case was already stored (by another runner).

        Raises
        ------
        StoreError
            If the store was removed or replaced, is full or cannot be written.
        """
        values = []
        for name in _NAMES:
            value = row.get(name, owner if name == "runner" else None)
            if name in _JSON_COLUMNS and value is not None and not isinstance(value, str):
                value = json.dumps(value, separators=(",", ":"))
            if name == "success":
                value = int(bool(value))
            values.append(value)
        if row.get("created_at") is None:
            values[_NAMES.index("created_at")] = _now_iso()
        marks = ", ".join("?" * len(_NAMES))
        with self._write("storing a case") as db:
            cur = db.execute(f"INSERT OR IGNORE INTO results ({', '.join(_NAMES)}) VALUES ({marks})", values)
            if owner is not None:
                db.execute("DELETE FROM leases WHERE case_hash = ? AND owner = ?", (row["case_hash"], owner))
        return cur.rowcount == 1

    # -- leases ---------------------------------------------------------------------------
    def claim(self, hashes: list[str], n: int, owner: str, lease_s: float) -> Claim:
        """Lease up to ``n`` of ``hashes`` for ``owner``, atomically.

        A hash is claimable if it is not stored and not leased, or its lease is the
        caller's, has expired, or belongs to a dead runner of this host.

        Parameters
        ----------
        hashes : list of str
            Candidates, in the order they should be run.
        n : int
            Claim at most this many.
        owner : str
            The claiming runner (:func:`runner_id`).
        lease_s : float
            Lease duration in seconds from now.

        Returns
        -------
        Claim
        """
        out = Claim()
        with self._write("leasing cases") as db:
            now = time.time()
            leases = {h: (o, e) for h, o, e in db.execute("SELECT case_hash, owner, expires FROM leases")}
            dead: dict[str, bool] = {}
            for i, h in enumerate(hashes):
                if len(out.claimed) >= n:
                    out.unexamined = list(hashes[i:])
                    break
                if db.execute("SELECT 1 FROM results WHERE case_hash = ?", (h,)).fetchone():
                    out.done.append(h)
                    continue
                lease = leases.get(h)
                if lease is not None and lease[0] != owner and lease[1] > now:
                    if lease[0] not in dead:
                        dead[lease[0]] = owner_is_dead(lease[0])
                    if not dead[lease[0]]:
                        out.held.append(h)
                        continue
                out.taken_over += lease is not None and lease[0] != owner
                db.execute("INSERT OR REPLACE INTO leases VALUES (?, ?, ?, ?)", (h, owner, now + lease_s, now))
                out.claimed.append(h)
        return out

    def release(self, owner: str) -> None:
        """Delete the leases of ``owner`` (cases it did not finish become claimable at once)."""
        with self._write("releasing leases") as db:
            db.execute("DELETE FROM leases WHERE owner = ?", (owner,))

    def leases(self) -> list[dict]:
        """Return the current leases as ``{"case", "owner", "expires", "claimed_at", "live"}`` dicts."""
        if self.kind == "v1":
            return []
        now = time.time()
        return [{"case": h, "owner": o, "expires": e, "claimed_at": c, "live": e > now and not owner_is_dead(o)}
                for h, o, e, c in self._db.execute("SELECT case_hash, owner, expires, claimed_at FROM leases")]

    # -- reading --------------------------------------------------------------------------
    def rows(self, *, with_x: bool = True, status: str | None = None) -> list[dict]:
        """Return the stored cases as dicts, in the order they were stored.

        Parameters
        ----------
        with_x : bool
            Include the solution vector ``x``.
        status : str, optional
            Only the rows with this status.

        Returns
        -------
        list of dict
            Keys as in :data:`ROW_FIELDS`.
        """
        names = [n for n in _NAMES if n != "runner" or self.kind != "v1"]
        sql = f"SELECT {', '.join(names)} FROM results"
        args: tuple = ()
        if status is not None:
            sql, args = sql + " WHERE status = ?", (status,)
        out = []
        for values in self._db.execute(sql + " ORDER BY rowid", args):
            rec = dict(zip(names, values, strict=True))
            inputs = json.loads(rec["inputs"])
            row = {
                "case": rec["case_hash"], "status": rec["status"], "success": bool(rec["success"]),
                "objective": rec["objective"], "iterations": rec["iterations"], "start": rec["start"],
                "seed": rec["seed"], "params": json.loads(rec["params"]),
                "outputs": json.loads(rec["outputs"]) if rec["outputs"] else {},
                "problem": rec["problem"], "fixed": inputs.get("fixed", {}), "max_iter": inputs.get("max_iter"),
            }
            for key in ("solve_time_s", "call_time_s", "build_time_s", "wall_time_s", "attempts", "error", "worker",
                        "flapopt_version", "casadi_version", "created_at", "batch", "runner"):
                row[key] = rec.get(key)
            if with_x:
                row["x"] = json.loads(rec["x"]) if rec["x"] else []
            out.append(row)
        return out


def _now_iso() -> str:
    return _dt.datetime.now(_dt.UTC).isoformat(timespec="milliseconds")


class LeaseKeeper:
    """A thread that renews a runner's leases every ``lease_s / 3`` seconds.

    It has its own connection, so leases stay alive however long one solve blocks the
    coordinator.  A failure is kept in :attr:`error` for the coordinator to raise.

    Parameters
    ----------
    path : pathlib.Path
        The store.
    owner : str
        The runner whose leases are renewed.
    lease_s : float
        Lease duration.
    """

    def __init__(self, path: Path, owner: str, lease_s: float) -> None:
        self.path, self.owner, self.lease_s = path, owner, lease_s
        self.error: BaseException | None = None
        self.renewals = 0
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True, name="flapopt-lease-keeper")

    def start(self) -> LeaseKeeper:
        """Start renewing."""
        self._thread.start()
        return self

    def _run(self) -> None:
        try:
            db = sqlite3.connect(self.path, timeout=30, isolation_level=None)
        except sqlite3.Error as exc:
            self.error = exc
            return
        try:
            while not self._stop.wait(self.lease_s / 3):
                db.execute("UPDATE leases SET expires = ? WHERE owner = ?", (time.time() + self.lease_s, self.owner))
                self.renewals += 1
        except sqlite3.Error as exc:
            self.error = exc
        finally:
            db.close()

    def check(self) -> None:
        """Raise :class:`StoreError` if renewing failed."""
        if self.error is not None:
            raise StoreError(f"cannot renew leases in results store {str(self.path)!r}: {_one_line(self.error)}")

    def stop(self) -> None:
        """Stop renewing (and wait for the thread)."""
        self._stop.set()
        self._thread.join(timeout=10)


def flatten_row(row: dict) -> dict:
    """Flatten a row for tables: ``params.NAME`` and ``outputs.NAME`` columns, ``x`` as JSON.

    Parameters
    ----------
    row : dict
        A row from :meth:`ResultsStore.rows`.

    Returns
    -------
    dict
        Scalar values only.
    """
    flat = {}
    for key, value in row.items():
        if key in ("params", "outputs", "fixed"):
            for name, v in value.items():
                flat[f"{key}.{name}"] = json.dumps(v) if isinstance(v, list | dict) else v
        elif key == "x":
            flat[key] = json.dumps(value, separators=(",", ":"))
        else:
            flat[key] = value
    return flat


def load_results(store: str | Path, *, as_frame: bool | None = None, with_x: bool = True, status: str | None = None):
    """Read a results store.

    Parameters
    ----------
    store : str or pathlib.Path
        The SQLite results file.
    as_frame : bool, optional
        Return a :class:`pandas.DataFrame` (flattened with :func:`flatten_row`, but ``x``
        kept as a list).  Default: a DataFrame when pandas is installed, else a list.
    with_x : bool
        Include the solution vectors.
    status : str, optional
        Only rows with this status.

    Returns
    -------
    pandas.DataFrame or list of dict
        One entry per stored case.
    """
    with ResultsStore(store, readonly=True) as db:
        rows = db.rows(with_x=with_x, status=status)
    if as_frame is False:
        return rows
    try:
        import pandas as pd
    except ImportError:
        if as_frame:
            raise ImportError("as_frame=True needs pandas; install it or use as_frame=False") from None
        return rows
    flat = []
    for row in rows:
        f = flatten_row({k: v for k, v in row.items() if k != "x"})
        if with_x:
            f["x"] = row["x"]
        flat.append(f)
    return pd.DataFrame(flat)
