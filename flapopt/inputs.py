"""Reading the files a user names: one gate for every text input (wing files, stage parameters, batch
specs, FE meshes, measurement files).

Every reader goes through :func:`read_input_bytes` / :func:`read_input_text` / :func:`load_toml`, so the
same rules hold everywhere and are written once (``docs/conventions.md``, *Input files*):

* only regular files are read: a FIFO, a device (``/dev/zero``), a socket or a directory is refused
  with one line before anything is read (opened non-blocking, so a FIFO with no writer cannot hang);
* a file larger than :data:`MAX_INPUT_BYTES` is refused (a text input of flapopt is kilobytes);
* text is UTF-8; a UTF-8 byte-order mark is accepted and dropped; a UTF-16/32 byte-order mark, or
  any byte sequence that is not UTF-8, is refused naming the file, the line and the byte offset;
* brackets nested deeper than :data:`MAX_NESTING` are refused before parsing (the standard TOML and
  JSON parsers recurse and would end in a ``RecursionError``);
* a TOML error names the file and keeps the parser's line and column ("Cannot overwrite a value"
  is a duplicate key, and said so);
* ``nan`` and ``inf`` in a TOML file are refused naming the key (no flapopt input means them).

All refusals are :class:`~flapopt.errors.InputError` (the CLI: exit status 2, one line).
"""

from __future__ import annotations

import errno
import math
import os
import re
import stat
import tomllib
from pathlib import Path

from flapopt.errors import InputError

__all__ = ["MAX_INPUT_BYTES", "MAX_NESTING", "read_input_bytes", "read_input_text", "strip_bom", "decode_text",
           "check_nesting", "loads_toml", "load_toml", "first_non_finite", "as_path"]

MAX_INPUT_BYTES = 64 * 1024 * 1024
"""Largest input file read (64 MiB): an FE mesh export of 10⁵ nodes is a few MiB."""

MAX_NESTING = 100
"""Deepest bracket nesting accepted in a TOML or JSON input (a wing or batch file nests 3 or 4 deep)."""

_BOMS = {b"\xff\xfe\x00\x00": "UTF-32", b"\x00\x00\xfe\xff": "UTF-32", b"\xff\xfe": "UTF-16",
         b"\xfe\xff": "UTF-16"}


def _kind(mode: int) -> str:
    if stat.S_ISDIR(mode):
        return "a directory"
    if stat.S_ISFIFO(mode):
        return "a FIFO (named pipe)"
    if stat.S_ISCHR(mode):
        return "a character device"
    if stat.S_ISBLK(mode):
        return "a block device"
    if stat.S_ISSOCK(mode):
        return "a socket"
    return "a special file"


def read_input_bytes(name: str, path, *, max_bytes: int = MAX_INPUT_BYTES) -> bytes:
    """The bytes of the regular file ``path``, or :class:`InputError` naming ``name`` and the path.

    Parameters
    ----------
    name : str
        What the file is, for the message ("wing file", "--spec").
    path : str or os.PathLike
    max_bytes : int
        Refuse files larger than this.
    """
    p = str(path)
    if p == "":
        raise InputError(f"{name}: an empty path was given; give a file name")
    try:
        fd = os.open(p, os.O_RDONLY | os.O_NONBLOCK | getattr(os, "O_CLOEXEC", 0))
    except FileNotFoundError:
        raise InputError(f"{name} {p!r}: cannot read: file not found") from None
    except IsADirectoryError:
        raise InputError(f"{name} {p!r} is a directory, not a file") from None
    except ValueError:  # an embedded NUL byte: no file can have that name
        raise InputError(f"{name} {p!r}: not a valid file name (it contains a NUL byte)") from None
    except OSError as exc:
        if exc.errno == errno.ENXIO:  # a socket
            raise InputError(f"{name} {p!r} is a socket, not a regular file") from None
        raise InputError(f"{name} {p!r}: cannot read ({exc.strerror or exc})") from None
    try:
        st = os.fstat(fd)
        if not stat.S_ISREG(st.st_mode):
            raise InputError(f"{name} {p!r} is {_kind(st.st_mode)}, not a regular file; give a file")
        if st.st_size > max_bytes:
            raise InputError(f"{name} {p!r} is {st.st_size} bytes; input files are limited to {max_bytes} bytes")
        os.set_blocking(fd, True)
        chunks, total = [], 0
        while True:
            chunk = os.read(fd, 1 << 20)
            if not chunk:
                break
            total += len(chunk)
            if total > max_bytes:  # grew while being read
                raise InputError(f"{name} {p!r} is larger than the {max_bytes}-byte limit for input files")
            chunks.append(chunk)
        return b"".join(chunks)
    except OSError as exc:
        raise InputError(f"{name} {p!r}: cannot read ({exc.strerror or exc})") from None
    finally:
        os.close(fd)


def strip_bom(where: str, data: bytes) -> bytes:
    """``data`` without a UTF-8 byte-order mark; :class:`InputError` for a UTF-16/32 one."""
    for bom, enc in _BOMS.items():
        if data.startswith(bom):
            raise InputError(f"{where}: not UTF-8 text: the file is {enc} (byte-order mark at offset 0); "
                             "save it as UTF-8")
    return data[3:] if data.startswith(b"\xef\xbb\xbf") else data


def decode_text(where: str, data: bytes) -> str:
    """``data`` as UTF-8 text (a UTF-8 BOM dropped), or :class:`InputError` naming line and byte offset."""
    data = strip_bom(where, data)
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError as exc:
        line = data.count(b"\n", 0, exc.start) + 1
        raise InputError(f"{where}, line {line}: not UTF-8 text (byte 0x{data[exc.start]:02x} at offset "
                         f"{exc.start}); save the file as UTF-8") from None


def read_input_text(name: str, path, *, max_bytes: int = MAX_INPUT_BYTES) -> str:
    """The UTF-8 text of the regular file ``path`` (see the module docstring for the rules)."""
    data = read_input_bytes(name, path, max_bytes=max_bytes)
    return decode_text(f"{name} {str(path)!r}", data)


def check_nesting(where: str, text: str, *, max_depth: int = MAX_NESTING, comment: str | None = "#") -> None:
    """Refuse ``text`` whose ``[`` / ``{`` brackets nest deeper than ``max_depth`` (strings skipped).

    A linear scan, so a 20 000-deep array costs microseconds instead of a ``RecursionError`` in the
    parser. Quotes ``"`` and ``'`` (TOML's literal strings) delimit strings; ``comment`` starts a
    comment to the end of the line (``None`` for JSON).
    """
    special = _SPECIAL if comment == "#" else re.compile(r"[\"'\[\]{}" + re.escape(comment or "") + "]")
    depth, i, n = 0, 0, len(text)
    while i < n:
        m = special.search(text, i)  # jump to the next character that matters: megabytes in milliseconds
        if m is None:
            return
        i = m.start()
        ch = text[i]
        if ch in "\"'":
            if text.startswith(ch * 3, i):
                j = text.find(ch * 3, i + 3)
                i = n if j < 0 else j + 3
                continue
            body = (_BASIC if ch == '"' else _LITERAL).match(text, i + 1)
            i = body.end() + 1
            continue
        if comment is not None and ch == comment:
            j = text.find("\n", i)
            i = n if j < 0 else j
            continue
        if ch in "[{":
            depth += 1
            if depth > max_depth:
                line = text.count("\n", 0, i) + 1
                raise InputError(f"{where}, line {line}: brackets nested more than {max_depth} deep; "
                                 "flapopt's input files nest a few levels")
        else:  # ] or }
            depth = max(depth - 1, 0)
        i += 1


_SPECIAL = re.compile(r"[\"'\[\]{}#]")
_BASIC = re.compile(r'(?:[^"\\\n]|\\.)*')
"""The body of a one-line basic string: anything but a quote or newline, escapes skipped."""
_LITERAL = re.compile(r"[^'\n]*")


def loads_toml(where: str, text: str, *, finite: bool = True) -> dict:
    """Parse TOML ``text``; errors name ``where`` (the file) and keep the parser's line and column.

    Parameters
    ----------
    where : str
        Names the input in every message (``"--spec 'runs/a.toml'"``).
    text : str
    finite : bool
        Refuse ``nan`` and ``inf`` values (TOML has both literals), naming the key: no input of
        flapopt means them, and a NaN that got through would surface much later as an unrelated
        error (a JSON writer's "Out of range float values are not JSON compliant").
    """
    check_nesting(where, text)
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        msg = str(exc)
        if msg.startswith("Cannot overwrite a value") or msg.startswith("Cannot declare"):
            msg += " (a key or table defined twice)"
        raise InputError(f"{where}: not valid TOML: {msg}") from None
    except RecursionError:  # pragma: no cover - check_nesting refuses this first
        raise InputError(f"{where}: nested too deeply to parse") from None
    if finite:
        bad = first_non_finite(data)
        if bad is not None:
            key, value = bad
            raise InputError(f"{where}: {key} = {value}: not a finite number (nan and inf are not allowed)")
    return data


def first_non_finite(data, _table: tuple = (), _key: str = ""):
    """``(key, value)`` of the first NaN or infinite float in parsed TOML/JSON data, or ``None``.

    The key is named as in a TOML file, table and key: ``[run] time_limit_s``, ``[planform]
    r_mm[3]``, ``x`` at the top level. The walk is recursive, which is safe: :func:`check_nesting`
    bounded the depth before parsing.
    """
    if isinstance(data, float):
        if math.isfinite(data):
            return None
        table = f"[{'.'.join(_table)}] " if _table else ""
        return f"{table}{_key or 'value'}", data
    if isinstance(data, dict):
        inner = (*_table, _key) if _key else _table
        items = ((inner, str(k), v) for k, v in data.items())
    elif isinstance(data, list):
        items = ((_table, f"{_key}[{i}]", v) for i, v in enumerate(data))
    else:
        return None
    for table, key, value in items:
        bad = first_non_finite(value, table, key)
        if bad is not None:
            return bad
    return None


def load_toml(name: str, path, *, finite: bool = True) -> dict:
    """Read and parse the TOML file ``path`` under the rules of this module (see :func:`loads_toml`)."""
    return loads_toml(f"{name} {str(path)!r}", read_input_text(name, path), finite=finite)


def as_path(name: str, path) -> Path:
    """``path`` as a Path, refusing an empty string (``Path("")`` is the current directory)."""
    if path is None or str(path).strip() == "":
        raise InputError(f"{name}: an empty path was given; give a file or folder name")
    return Path(path)
