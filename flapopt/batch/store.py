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

Every open checks the store first (:mod:`flapopt.batch.integrity`: the header and file size,
the ``-wal`` against its index, ``PRAGMA quick_check`` and the store's own invariants, such
as its row count kept in ``meta``): a damaged store is never written to, and the error says
what is damaged and how many results can still be read (``flapopt results --salvage``).  A
store another process keeps locked longer than :data:`BUSY_ENV` seconds (default 30) is
reported with the holder's pid and command line, as :class:`StoreError` ``kind="locked"``.
The schema, the error and the runner ids, shared with the integrity check and
:mod:`flapopt.batch.salvage`, are defined in :mod:`flapopt.batch.schema` and importable
from here too.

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
import json
import os
import sqlite3
import threading
import time
from pathlib import Path

from flapopt.batch import integrity
from flapopt.batch.integrity import check_store_path
from flapopt.batch.integrity import connect_readonly as _connect_readonly
from flapopt.batch.schema import (
    _COLUMNS,  # noqa: F401 - importable from here, as before the split
    _JSON_COLUMNS,
    _NAMES,
    APPLICATION_ID,
    BUSY_ENV,
    MAX_PAGES_ENV,
    SCHEMA_VERSION,
    StoreError,
    _now_iso,
    _one_line,
    busy_timeout,
    count_rows,
    create,
    initialise,
    limit_pages,
    owner_is_dead,
    runner_id,
    write_error,
)
from flapopt.errors import InputError

__all__ = ["ResultsStore", "StoreError", "LeaseKeeper", "Claim", "load_results", "flatten_row", "runner_id",
           "owner_is_dead", "check_store_path", "busy_timeout", "ROW_FIELDS", "APPLICATION_ID", "SCHEMA_VERSION",
           "MAX_PAGES_ENV", "BUSY_ENV"]

#: Keys of a row dict returned by :meth:`ResultsStore.rows` (``x`` only with ``with_x``).
ROW_FIELDS = ["case", "status", "success", "objective", "iterations", "start", "seed", "params", "outputs",
              "problem", "fixed", "max_iter", "solve_time_s", "call_time_s", "build_time_s", "wall_time_s",
              "attempts", "error", "worker", "flapopt_version", "casadi_version", "created_at", "batch", "runner",
              "x"]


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


# -- opening and identifying -------------------------------------------------------------------
def _identity_of(path: Path) -> tuple[int, int] | None:
    try:
        st = os.stat(path)
    except OSError:
        return None
    return (st.st_dev, st.st_ino)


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
        if integrity.is_busy(exc):
            raise integrity.locked_error(path, "opening it") from exc
        if integrity.is_corrupt(exc):  # damaged after the open's integrity check (it ran on another connection)
            raise integrity.damaged_error(path, f"SQLite cannot read it ({_one_line(exc)})", scan=False) from exc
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


def _wal(db: sqlite3.Connection, wait_s: float | None = None) -> None:
    """Switch to WAL mode, retrying: the switch returns SQLITE_BUSY at once (without the
    busy timeout) while another runner is opening or creating the same store."""
    deadline = time.monotonic() + (busy_timeout() if wait_s is None else wait_s)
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
    StoreError
        ``kind="damaged"`` if the store fails its integrity check (it is then not written
        to; the message says what is damaged and how many results can still be read),
        ``kind="locked"`` if another process holds it locked for longer than
        :func:`busy_timeout`.
    """

    def __init__(self, path: str | Path, *, readonly: bool = False, max_pages: int | None = None) -> None:
        self.path = Path(path).absolute()
        self.readonly = readonly
        self._db = None
        check_store_path(self.path)
        if readonly and not self.path.is_file():
            raise InputError(f"results store {str(path)!r} does not exist")
        if self.path.is_file():
            integrity.check(self.path)  # before anything writes: a damaged store is never resumed into
        if readonly:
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
        integrity.register(self._identity, +1)

    def _open_writable(self, max_pages: int | None) -> sqlite3.Connection:
        create(self.path)  # (and its folder), unless it exists
        try:
            db = sqlite3.connect(self.path, timeout=busy_timeout(), isolation_level=None)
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
                    initialise(db, self.kind)
                    self.kind = "store"
                elif not db.execute("SELECT 1 FROM meta WHERE key = 'results_count'").fetchone():
                    count_rows(db)  # a schema-2 store from before the store counted its rows
                db.execute("COMMIT")
            except BaseException:
                if db.in_transaction:
                    db.execute("ROLLBACK")
                raise
        except sqlite3.Error as exc:
            locked = integrity.locked_error(self.path, "opening it for writing", db) if integrity.is_busy(exc) else None
            db.close()
            if locked is not None:
                raise locked from exc
            if integrity.is_corrupt(exc):
                raise integrity.damaged_error(self.path, f"SQLite cannot read it ({_one_line(exc)})") from exc
            raise InputError(f"cannot open results store {str(self.path)!r}: {_one_line(exc)}") from exc
        except BaseException:
            db.close()
            raise
        try:
            limit_pages(db, max_pages)
        except InputError:
            db.close()
            raise
        return db

    def close(self) -> None:
        """Close the connection, without harming a file that now sits at the store's path.

        SQLite does not checkpoint a database whose path names another file by the time it
        closes (it was moved or replaced), so its last commits would stay in the ``-wal``
        file, which SQLite finds *by name*: the next reader of the file now at the path
        would replay them into it.  So when the path no longer names the file this store
        opened, its commits are checkpointed into its own file first and its ``-wal`` is
        truncated (through the open descriptors, never by path).
        """
        if self._db is None:
            return
        try:
            if not self.readonly and _identity_of(self.path) != self._identity:
                with contextlib.suppress(sqlite3.Error):
                    self._db.execute("PRAGMA wal_checkpoint(TRUNCATE)").fetchall()
        finally:
            self._db.close()
            self._db = None
            integrity.register(self._identity, -1)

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
            if integrity.is_busy(exc):
                raise integrity.locked_error(self.path, action, self._db) from exc
            raise write_error(self.path, action, exc) from exc

    @contextlib.contextmanager
    def _read(self, action: str):
        """SQLite failures of a read become StoreError ``"locked"`` / ``"damaged"``, not tracebacks."""
        try:
            yield self._db
        except (sqlite3.DatabaseError, ValueError, TypeError, AttributeError) as exc:
            if isinstance(exc, sqlite3.DatabaseError) and integrity.is_busy(exc):
                raise integrity.locked_error(self.path, action, self._db) from exc
            if isinstance(exc, sqlite3.DatabaseError) and not integrity.is_corrupt(exc) and not isinstance(
                    exc, sqlite3.OperationalError):
                raise
            # damaged after the open's check, or a row that decodes wrong (bad UTF-8 or JSON)
            problem = f"{action} failed ({type(exc).__name__}: {_one_line(exc)})"
            raise integrity.damaged_error(self.path, problem, scan=False) from exc

    # -- provenance -----------------------------------------------------------------------
    def record_run(self, record: dict) -> None:
        """Keep the provenance of a batch run (flapopt.provenance.provenance) in ``meta`` as ``run:N``."""
        with self._write("recording the run's provenance") as db:
            n = db.execute("SELECT COUNT(*) FROM meta WHERE key LIKE 'run:%'").fetchone()[0]
            db.execute("INSERT INTO meta VALUES (?, ?)", (f"run:{n + 1}", json.dumps(record)))

    def provenance(self) -> dict:
        """``{"created": <the creating run's provenance> or None, "runs": [<each batch run's>, ...]}``
        (a store made before provenance was recorded has ``None`` and no runs)."""
        with self._read("reading the provenance") as db:
            meta = dict(db.execute("SELECT key, value FROM meta WHERE key = 'provenance' OR key LIKE 'run:%'"))
        runs = sorted((k for k in meta if k.startswith("run:")), key=lambda k: int(k[4:]) if k[4:].isdigit() else 0)
        created = meta.get("provenance")
        return {"created": json.loads(created) if created else None, "runs": [json.loads(meta[k]) for k in runs]}

    # -- cases ----------------------------------------------------------------------------
    def done(self) -> set[str]:
        """Return the hashes of the cases already stored."""
        with self._read("reading the stored cases") as db:
            return {h for (h,) in db.execute("SELECT case_hash FROM results")}

    def count(self) -> int:
        """Return the number of stored cases."""
        with self._read("counting the stored cases") as db:
            return db.execute("SELECT COUNT(*) FROM results").fetchone()[0]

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
        with self._read("reading the stored cases"):
            return self._rows(sql + " ORDER BY rowid", args, names, with_x)

    def _rows(self, sql: str, args: tuple, names: list[str], with_x: bool) -> list[dict]:
        out = []
        for values in self._db.execute(sql, args):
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


class LeaseKeeper:
    """A thread that renews a runner's leases every ``lease_s / 3`` seconds.

    It has its own connection, so leases stay alive however long one solve blocks the
    coordinator.  A failure is kept in :attr:`error` for the coordinator to raise.  The
    connection is bound to the file the path named when the keeper was made (SQLite opens
    the ``-wal`` by name on first use), and the path is checked before every renewal, so a
    store replaced during the run is never written to by the keeper.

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
        self.identity = _identity_of(Path(path))
        self.error: BaseException | None = None
        self.renewals = 0
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True, name="flapopt-lease-keeper")

    def start(self) -> LeaseKeeper:
        """Start renewing."""
        self._thread.start()
        return self

    def _moved(self) -> bool:
        if _identity_of(Path(self.path)) == self.identity:
            return False
        self.error = StoreError(f"results store {str(self.path)!r} was removed or replaced during the run", "replaced")
        return True

    def _run(self) -> None:
        if self.identity is None or self._moved():
            return
        try:
            db = sqlite3.connect(self.path, timeout=busy_timeout(), isolation_level=None)
        except sqlite3.Error as exc:
            self.error = exc
            return
        integrity.register(self.identity, +1)
        try:
            db.execute("SELECT COUNT(*) FROM leases").fetchone()  # opens the -wal while the path is still ours
            while not self._moved() and not self._stop.wait(self.lease_s / 3):
                if self._moved():  # replaced while waiting: never write into the file now at the path
                    break
                db.execute("UPDATE leases SET expires = ? WHERE owner = ?", (time.time() + self.lease_s, self.owner))
                self.renewals += 1
        except sqlite3.Error as exc:
            self.error = exc
        finally:
            db.close()
            integrity.register(self.identity, -1)

    def check(self) -> None:
        """Raise :class:`StoreError` if renewing failed."""
        if isinstance(self.error, StoreError):
            raise self.error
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
