"""Salvage: every row of a results store that can still be read, and a new clean store of them.

:func:`readable_rows` reads a store that may be damaged in two independent ways and keeps
every row that comes out whole (its required fields present, its JSON fields parsing):

* through SQLite, row by row: when the scan breaks on a bad page, the later rows are looked
  up one by one by rowid, so one bad page does not hide the others;
* by decoding the table leaf pages of the file itself (:class:`_Pages`), overlaid with the
  committed frames of a ``-wal`` whose checksums are valid, following overflow chains: rows
  stay readable when an interior page of the table, or page 1 with the schema, is lost.
  Pages on the freelist are not read, so rows deleted on purpose do not come back.

:func:`salvage` writes them into a new store (``flapopt results STORE --salvage NEW``) that a
batch can resume into: the case hashes are the same, so only the lost cases run again.

This module imports only :mod:`flapopt.batch.schema` (the integrity check and the store
import it): it makes the new store with :func:`~flapopt.batch.schema.create`, as the store does.
"""

from __future__ import annotations

import datetime as _dt
import json
import mmap
import os
import sqlite3
import struct
import urllib.parse
from pathlib import Path

from flapopt.batch.schema import (
    _COLUMNS,
    _HEADER,
    _MAGIC,
    _NAMES,
    _WAL_MAGIC,
    _Header,
    _one_line,
    busy_timeout,
    create,
    in_use,
    limit_pages,
    write_error,
)
from flapopt.errors import InputError

__all__ = ["readable_rows", "salvage"]

_TEXT = {"case_hash", "problem", "inputs", "params", "status", "x", "outputs", "error", "worker", "flapopt_version",
         "casadi_version", "created_at", "batch", "runner"}
_INTS = {"start", "seed", "success", "iterations", "attempts"}
_REALS = {"objective", "solve_time_s", "call_time_s", "build_time_s", "wall_time_s"}
_MAX_PROBES = 200_000


def _as_row(values: list) -> dict | None:
    """A results record as a column dict if it is a whole, readable row, else None."""
    names = [n for n, _ in _COLUMNS]
    if len(values) not in (len(names) - 1, len(names)):  # rows from before `runner` was added have one less
        return None
    rec = dict(zip(names, list(values) + [None] * (len(names) - len(values)), strict=True))
    for key, value in rec.items():
        if isinstance(value, bytes):
            if key not in _TEXT:
                return None
            try:
                value = rec[key] = value.decode("utf-8")
            except UnicodeDecodeError:
                return None
        if value is None:
            continue
        if isinstance(value, str) and "\x00" in value:  # flapopt never stores a NUL: zero-filled (lost) bytes
            return None
        if (key in _TEXT and not isinstance(value, str)) or (key in _INTS and not isinstance(value, int)) \
                or (key in _REALS and not isinstance(value, int | float)):
            return None
    if not rec["case_hash"] or not rec["status"] or rec["success"] not in (0, 1):
        return None
    try:
        for key, kind in (("inputs", dict), ("params", dict), ("x", list), ("outputs", dict)):
            if rec[key] is None or (rec[key] == "" and key in ("x", "outputs")):
                if key in ("inputs", "params"):
                    return None
                continue
            if not isinstance(json.loads(rec[key]), kind):
                return None
    except ValueError:
        return None
    return rec


def _uri(path: Path, immutable: bool) -> str:
    return "file:" + urllib.parse.quote(str(path.resolve())) + ("?immutable=1" if immutable else "?mode=ro")


def _sqlite_rows(path: Path, immutable: bool, timeout: float) -> dict[str, tuple[int, dict]]:
    """Rows read through SQLite, row by row past errors: ``case_hash -> (rowid, row)``."""
    found: dict[str, tuple[int, dict]] = {}
    names = [n for n, _ in _COLUMNS]
    try:
        db = sqlite3.connect(_uri(path, immutable), uri=True, timeout=timeout)
    except sqlite3.Error:
        return found
    db.text_factory = bytes  # one undecodable text must not end the scan: rows are decoded one by one
    try:
        try:
            info = db.execute("PRAGMA table_info(results)").fetchall()
            have = [r[1].decode() if isinstance(r[1], bytes) else r[1] for r in info]
        except sqlite3.Error:
            return found
        cols = [n for n in names if n in have]
        sql = f"SELECT rowid, {', '.join(cols)} FROM results"
        last = 0
        try:
            for rowid, *values in db.execute(sql + " ORDER BY rowid"):
                last = rowid
                _keep(found, rowid, cols, values)
            return found
        except sqlite3.Error:
            pass
        try:  # the scan broke on a bad page: look the later rows up one by one
            top = db.execute("SELECT MAX(rowid) FROM results").fetchone()[0] or 0
        except sqlite3.Error:
            return found
        # rowids run 1, 2, ... in the order cases were stored; a damaged tree may report any
        # maximum, so the look-ups are bounded (the page scan reads what lies beyond)
        for rowid in range(last + 1, min(top, last + _MAX_PROBES) + 1):
            try:
                values = db.execute(sql + " WHERE rowid = ?", (rowid,)).fetchone()
            except sqlite3.Error:
                continue
            if values is not None:
                _keep(found, rowid, cols, values[1:])
    finally:
        db.close()
    return found


def _keep(found: dict, rowid: int, cols: list[str], values) -> None:
    by_name = dict(zip(cols, values, strict=True))
    names = [n for n, _ in _COLUMNS]
    row = _as_row([by_name.get(n) for n in names])
    if row is not None and row["case_hash"] not in found:
        found[row["case_hash"]] = (rowid, row)


class _Pages:
    """The database's pages as a reader would see them: the main file, overlaid with the
    committed frames of a ``-wal`` whose header and frame checksums are valid."""

    def __init__(self, path: Path, use_wal: bool) -> None:
        self._maps: list[mmap.mmap] = []
        self.main = self._map(path)
        head = bytes(self.main[:_HEADER]) if self.main is not None else b""
        hdr = _Header.parse(head) if len(head) == _HEADER else None
        self.wal = self._map(Path(f"{path}-wal")) if use_wal else None
        wal_size = struct.unpack(">I", self.wal[8:12])[0] if self.wal is not None and len(self.wal) >= 32 else 0
        if hdr is not None and hdr.page_size_valid():
            self.page_size = hdr.page_size
        else:  # a damaged header: the -wal's page size, else SQLite's default
            self.page_size = wal_size if wal_size in {512 << k for k in range(8)} else 4096
        self.usable = self.page_size - (hdr.reserved if hdr is not None and hdr.reserved <= 64 else 0)
        self.frames: dict[int, int] = {}  # page number -> offset of its newest committed copy in the -wal
        if self.wal is not None:
            self._read_wal()
        main_pages = len(self.main) // self.page_size if self.main is not None else 0
        self.count = max([main_pages, *self.frames])
        self.free = self._freelist(hdr)

    def _map(self, path: Path) -> mmap.mmap | None:
        try:
            with open(path, "rb") as fh:
                if os.fstat(fh.fileno()).st_size == 0:
                    return None
                m = mmap.mmap(fh.fileno(), 0, access=mmap.ACCESS_READ)
        except (OSError, ValueError):
            return None
        self._maps.append(m)
        return m

    def close(self) -> None:
        for m in self._maps:
            m.close()

    def _read_wal(self) -> None:
        w = self.wal
        if len(w) < 32:
            return
        magic, _, size, _, salt1, salt2, c1, c2 = struct.unpack(">8I", w[:32])
        if magic not in _WAL_MAGIC or size != self.page_size:
            return
        fmt = ">" if magic & 1 else "<"
        s = _checksum(w[:24], fmt, (0, 0))
        if s != (c1, c2):
            return
        committed: dict[int, int] = {}
        pending: dict[int, int] = {}
        off = 32
        while off + 24 + size <= len(w):
            pgno, commit, f1, f2, k1, k2 = struct.unpack(">6I", w[off:off + 24])
            if (f1, f2) != (salt1, salt2):
                break
            s = _checksum(w[off + 24:off + 24 + size], fmt, _checksum(w[off:off + 8], fmt, s))
            if s != (k1, k2):
                break
            pending[pgno] = off + 24
            if commit:
                committed.update(pending)
                pending.clear()
            off += 24 + size
        self.frames = committed

    def page(self, n: int) -> bytes | None:
        if n < 1:
            return None
        if n in self.frames:
            off = self.frames[n]
            return bytes(self.wal[off:off + self.page_size])
        start = (n - 1) * self.page_size
        if self.main is None or start + self.page_size > len(self.main):
            return None
        return bytes(self.main[start:start + self.page_size])

    def _freelist(self, hdr: _Header | None) -> set[int]:
        """Pages on the freelist (their old content must not be read back as rows)."""
        first = self.page(1)
        if first is not None and len(first) >= _HEADER and first[:16] == _MAGIC:
            hdr = _Header.parse(first[:_HEADER])  # the newest page 1 (it may be in the -wal)
        free: set[int] = set()
        trunk = hdr.freelist_trunk if hdr is not None else 0
        while trunk and trunk not in free and len(free) <= self.count:
            page = self.page(trunk)
            free.add(trunk)
            if page is None:
                break
            nxt, n = struct.unpack(">II", page[:8])
            if n > (self.usable - 8) // 4:
                break
            free.update(struct.unpack(f">{n}I", page[8:8 + 4 * n]))
            trunk = nxt
        return free


def _checksum(data: bytes, fmt: str, seed: tuple[int, int]) -> tuple[int, int]:
    s0, s1 = seed
    for x0, x1 in struct.iter_unpack(fmt + "II", data):
        s0 = (s0 + x0 + s1) & 0xFFFFFFFF
        s1 = (s1 + x1 + s0) & 0xFFFFFFFF
    return s0, s1


def _varint(buf: bytes, i: int) -> tuple[int, int]:
    v = 0
    for k in range(8):
        b = buf[i + k]
        v = (v << 7) | (b & 0x7F)
        if b < 0x80:
            return v, i + k + 1
    return (v << 8) | buf[i + 8], i + 9


_INT_SIZES = {1: 1, 2: 2, 3: 3, 4: 4, 5: 6, 6: 8}


def _record(payload: bytes) -> list | None:
    """Decode an SQLite record (header of serial types, then the values); None if malformed."""
    try:
        size, i = _varint(payload, 0)
        if size > len(payload):
            return None
        types = []
        while i < size:
            t, i = _varint(payload, i)
            types.append(t)
        pos, out = size, []
        for t in types:
            if t == 0:
                out.append(None)
                continue
            if t in (8, 9):
                out.append(t - 8)
                continue
            if t in _INT_SIZES:
                n = _INT_SIZES[t]
                value = int.from_bytes(payload[pos:pos + n], "big", signed=True)
            elif t == 7:
                n = 8
                value = struct.unpack(">d", payload[pos:pos + 8])[0]
            elif t >= 12:
                n = (t - 12) // 2
                value = bytes(payload[pos:pos + n])  # text stays bytes until _as_row decodes it
                if t % 2 == 0:
                    value = memoryview(value)  # a blob: no results column holds one
            else:
                return None
            if pos + n > len(payload):
                return None
            out.append(value)
            pos += n
        return out
    except (IndexError, struct.error):
        return None


def _page_rows(pages: _Pages, pgno: int, page: bytes) -> list[tuple[int, list]]:
    """The records of one table leaf page (``(rowid, values)``), following overflow chains."""
    off = 100 if pgno == 1 else 0
    if len(page) < off + 8 or page[off] != 0x0D:
        return []
    usable = pages.usable
    ncell = struct.unpack(">H", page[off + 3:off + 5])[0]
    out = []
    for k in range(min(ncell, (usable - off - 8) // 2)):
        ptr = struct.unpack(">H", page[off + 8 + 2 * k:off + 10 + 2 * k])[0]
        if not off + 8 <= ptr < usable:
            continue
        try:
            total, i = _varint(page, ptr)
            rowid, i = _varint(page, i)
        except IndexError:
            continue
        most = usable - 35
        if total <= most:
            local = total
        else:
            least = (usable - 12) * 32 // 255 - 23
            local = least + (total - least) % (usable - 4)
            local = local if local <= most else least
        if i + local > usable:
            continue
        payload = bytearray(page[i:i + local])
        if local < total:
            if i + local + 4 > usable:
                continue
            nxt = struct.unpack(">I", page[i + local:i + local + 4])[0]
            seen: set[int] = set()
            while len(payload) < total and nxt and nxt not in seen:
                seen.add(nxt)
                chunk = pages.page(nxt)
                if chunk is None:
                    break
                payload += chunk[4:usable][:total - len(payload)]
                nxt = struct.unpack(">I", chunk[:4])[0]
        if len(payload) != total:
            continue
        values = _record(bytes(payload))
        if values is not None:
            out.append((rowid, values))
    return out


def _scanned_rows(path: Path, use_wal: bool) -> dict[str, tuple[int, dict]]:
    """Rows found by decoding every table leaf page of the file (and a valid ``-wal``)."""
    found: dict[str, tuple[int, dict]] = {}
    pages = _Pages(path, use_wal)
    try:
        for n in range(1, pages.count + 1):
            if n in pages.free:
                continue
            page = pages.page(n)
            if page is None:
                continue
            for rowid, values in _page_rows(pages, n, page):
                row = _as_row(values)
                if row is not None and row["case_hash"] not in found:
                    found[row["case_hash"]] = (rowid, row)
    finally:
        pages.close()
    return found


def readable_rows(path: str | Path, *, use_wal: bool = True, scan: bool = True, timeout: float = 5.0) -> list[dict]:
    """Every results row of a store that can still be read whole, in the order they were stored.

    Parameters
    ----------
    path : str or pathlib.Path
        The store (possibly damaged); nothing is written to it or next to it beyond what a
        read-only SQLite connection writes (its ``-shm``), and with ``use_wal=False`` not even that.
    use_wal : bool
        Read the commits of its ``-wal`` file too.  False for a ``-wal`` that does not match
        its index (the main file alone is then what is left).
    scan : bool
        Also decode the file's pages directly.  False while this process has the store open
        (reading its files directly would drop the process's locks on them).
    timeout : float
        How long SQLite waits for a lock.

    Returns
    -------
    list of dict
        Column name -> stored value (JSON columns as text), as in the ``results`` table.
        Rows left by the schema-1 upgrade's cleanup (``crashed`` with ``dispatch failed:``)
        are left out, as the upgrade left them out.
    """
    path = Path(path)
    # without a -wal there is nothing SQLite must coordinate: read immutably, creating no -wal / -shm
    immutable = not use_wal or not Path(f"{path}-wal").exists()
    found = _sqlite_rows(path, immutable=immutable, timeout=timeout)
    if scan:
        for key, value in _scanned_rows(path, use_wal).items():
            found.setdefault(key, value)
    rows = [row for _, row in sorted(found.values(), key=lambda item: item[0])]
    return [r for r in rows if not (r["status"] == "crashed" and (r["error"] or "").startswith("dispatch failed:"))]


def salvage(path: str | Path, out: str | Path, *, use_wal: bool = True) -> int:
    """Write every readable row of ``path`` into a new store ``out``; return how many.

    The new store is built under a temporary name in ``out``'s folder, closed (so all of it is
    in the main file) and then linked to ``out``, which must not exist: a salvage never
    overwrites a file, and a failed or empty salvage leaves nothing behind.

    Parameters
    ----------
    path : str or pathlib.Path
        The store, possibly damaged (see :func:`readable_rows`).
    out : str or pathlib.Path
        The new store; its folder must exist.
    use_wal : bool
        As for :func:`readable_rows`.

    Returns
    -------
    int
        Rows written (0: nothing was readable, and nothing was written).

    Raises
    ------
    FileExistsError
        If ``out`` appeared meanwhile.
    """
    path, out = Path(path).absolute(), Path(out).absolute()
    rows = readable_rows(path, use_wal=use_wal, scan=not in_use(path))
    if not rows:
        return 0
    tmp = out.with_name(f".{out.name}.{os.getpid()}.salvage")
    for suffix in ("", "-wal", "-shm", "-journal"):
        Path(f"{tmp}{suffix}").unlink(missing_ok=True)
    try:
        _write_new(tmp, rows, meta={"salvaged_from": str(path),
                                    "salvaged_at": _dt.datetime.now(_dt.UTC).isoformat(timespec="seconds")})
        try:
            os.link(tmp, out)  # raises FileExistsError if `out` exists: never replaces a file
        except FileExistsError:
            raise
        except OSError:  # a file system without hard links (FAT, some FUSE)
            if out.exists():
                raise FileExistsError(17, "File exists", str(out)) from None
            os.replace(tmp, out)
    finally:
        for suffix in ("", "-wal", "-shm", "-journal"):
            Path(f"{tmp}{suffix}").unlink(missing_ok=True)
    return len(rows)


def _write_new(path: Path, rows: list[dict], meta: dict) -> None:
    """Make a new store at ``path`` and store ``rows`` (column dicts, JSON as text) and ``meta`` in one transaction.

    As :class:`~flapopt.batch.store.ResultsStore` makes and writes one (this module cannot
    import the store, which imports it): its folder created, the page limit of
    :data:`~flapopt.batch.schema.MAX_PAGES_ENV` applied, SQLite failures as StoreError.
    """
    create(path)
    try:
        db = sqlite3.connect(path, timeout=busy_timeout(), isolation_level=None)
    except sqlite3.Error as exc:
        raise InputError(f"cannot open results store {str(path)!r}: {_one_line(exc)}") from exc
    try:
        db.execute("PRAGMA synchronous=NORMAL")
        limit_pages(db)
        marks = ", ".join("?" * len(_NAMES))
        db.execute("BEGIN IMMEDIATE")
        try:
            for row in rows:
                db.execute(f"INSERT OR IGNORE INTO results ({', '.join(_NAMES)}) VALUES ({marks})",
                           [row.get(name) for name in _NAMES])
            for key, value in meta.items():
                db.execute("INSERT OR REPLACE INTO meta VALUES (?, ?)", (key, str(value)))
            db.execute("COMMIT")
        except BaseException:
            if db.in_transaction:
                db.execute("ROLLBACK")
            raise
    except sqlite3.Error as exc:
        raise write_error(path, "storing the salvaged cases", exc) from exc
    finally:
        db.close()
