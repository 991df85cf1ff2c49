"""Writing the files a user names: whole or not at all, and never over something that is not a file.

Every command and script that writes a user-named output goes through :func:`write_output` (or
:func:`check_output_target` first, to refuse a bad path before any work), so the same rules hold
everywhere (``docs/conventions.md``, *Output files*):

* a regular file (or a new name) is written to a temporary file in the target's own folder and
  renamed onto it: a crash or a full disk never leaves half a file, and the old file stays whole
  until the new one is complete;
* a character device (``/dev/stdout``, ``/dev/null``, a terminal) or a FIFO is written *through*,
  never replaced: ``--csv /dev/stdout`` prints, and ``/dev/full`` stays a device (the writer
  writes a temporary file first, copied through once complete: PNG writers need to seek);
* a symbolic link the user gave is written through to its target (a link to ``/dev/stdout``
  prints; a link to a regular file has that file replaced atomically, the link kept);
* a directory, a block device or a socket is refused (:class:`~flapopt.errors.InputError`, exit 2);
* a write error after the input was accepted (``ENOSPC``: disk full, ``EIO``) is an ``OSError``
  naming the path (the CLI: exit status 1, one line), and nothing is left behind.
"""

from __future__ import annotations

import errno
import os
import stat
import tempfile
from collections.abc import Callable
from pathlib import Path

from flapopt.errors import InputError

__all__ = ["check_output_target", "write_output", "write_text_output", "is_stream_target"]


def _resolve(path: Path) -> Path:
    """The path a write really goes to: symlinks followed (to a device, a file or a new name)."""
    try:
        return Path(os.path.realpath(path))
    except OSError:  # pragma: no cover - realpath does not raise on Linux
        return path


def is_stream_target(path) -> bool:
    """Whether ``path`` is (or links to) a character device or a FIFO: written through, never replaced."""
    try:
        mode = os.stat(path).st_mode
    except OSError:
        return False
    return stat.S_ISCHR(mode) or stat.S_ISFIFO(mode)


def check_output_target(option: str, path) -> Path:
    """Refuse an output path that cannot be written, before any work is done.

    Parameters
    ----------
    option : str
        The option that named the path (``"--csv"``), for the message.
    path : str or os.PathLike

    Returns
    -------
    pathlib.Path
        ``path`` as given (not resolved).

    Raises
    ------
    flapopt.errors.InputError
        An empty path, a directory, a block device or socket, a missing or non-directory parent
        folder, or a folder that cannot be written.
    """
    if path is None or str(path).strip() == "":
        raise InputError(f"{option}: an empty path was given; give a file name")
    p = Path(path)
    if is_stream_target(p):
        return p
    real = _resolve(p)
    try:
        st = os.stat(real)
    except FileNotFoundError:
        st = None
    except OSError as exc:
        raise InputError(f"{option} {str(p)!r}: {exc.strerror or exc}") from None
    if st is not None:
        if stat.S_ISDIR(st.st_mode):
            raise InputError(f"{option} {str(p)!r} is a directory; give a file name")
        if not stat.S_ISREG(st.st_mode):
            raise InputError(f"{option} {str(p)!r} is not a regular file, a terminal or a pipe; give a file name")
    parent = real.parent
    if not parent.exists():
        raise InputError(f"{option} {str(p)!r}: folder {str(p.parent)!r} does not exist")
    if not parent.is_dir():
        raise InputError(f"{option} {str(p)!r}: {str(p.parent)!r} is not a folder")
    try:  # a real probe: os.access says yes to root on a read-only file system (/sys, a ro mount)
        fd, probe = tempfile.mkstemp(prefix=f".{real.name}.", suffix=".probe", dir=parent)
        os.close(fd)
        os.unlink(probe)
    except OSError as exc:
        raise InputError(f"{option} {str(p)!r}: folder {str(p.parent)!r} is not writable "
                         f"({exc.strerror or exc})") from None
    return p


def write_output(option: str, path, write: Callable[[Path], None]) -> None:
    """Write a user-named output: ``write(target)`` writes the whole file to the path it is given.

    For a stream target (a character device or FIFO, directly or through a symlink) ``write`` is
    given the path itself and writes through it; otherwise it is given a temporary file in the
    target's folder, which is then renamed onto the (symlink-resolved) target. On any error the
    temporary file is removed and the ``OSError`` is re-raised with the user's path as its
    ``filename`` (the CLI prints ``path: reason``, exit 1).

    Parameters
    ----------
    option : str
        The option that named the path, for the messages.
    path : str or os.PathLike
    write : callable
        ``write(target_path)``; must create or truncate ``target_path`` and write all of it.
    """
    p = check_output_target(option, path)
    if is_stream_target(p):
        _write_through(p, write)
        return
    real = _resolve(p)
    tmp = None
    try:
        fd, tmp = tempfile.mkstemp(prefix=f".{real.name}.", suffix=f".tmp{real.suffix}", dir=real.parent)
        os.close(fd)
        write(Path(tmp))
        with open(tmp, "rb+") as fh:  # flush to the device: a full disk shows here, not after the rename
            os.fsync(fh.fileno())
        try:
            mode = os.stat(real).st_mode & 0o7777 if real.exists() else 0o666 & ~_umask()
            os.chmod(tmp, mode)
        except OSError:  # pragma: no cover - keeps mkstemp's 0600
            pass
        os.replace(tmp, real)
    except OSError as exc:
        if exc.errno is None:  # io.UnsupportedOperation and kin: no errno, no strerror to print
            raise OSError(errno.EIO, f"cannot write ({exc})", str(p)) from exc
        exc.filename = str(p)
        raise
    finally:
        if tmp is not None and os.path.lexists(tmp):
            os.unlink(tmp)


def _write_through(p: Path, write: Callable[[Path], None]) -> None:
    """Write to a device or FIFO: into a temporary file first, then its bytes through ``p``.

    Writers may need a seekable file (matplotlib's PNG writer does; a pipe is not one), and a
    writer that fails leaves nothing half-written on the stream.
    """
    fd, tmp = tempfile.mkstemp(prefix=".flapopt-", suffix=p.suffix)
    os.close(fd)
    try:
        write(Path(tmp))
        with open(tmp, "rb") as src, open(p, "wb", buffering=0) as dst:
            while chunk := src.read(1 << 20):
                view = memoryview(chunk)
                while view:  # a pipe may take fewer bytes than given
                    view = view[dst.write(view):]
    except OSError as exc:
        if exc.errno is not None:
            exc.filename = str(p)
            raise
        raise OSError(errno.EIO, f"cannot write ({exc})", str(p)) from exc
    finally:
        os.unlink(tmp)


def write_text_output(option: str, path, text: str) -> None:
    """:func:`write_output` of a UTF-8 text."""
    def write(target: Path) -> None:
        with open(target, "w", encoding="utf-8", newline="") as fh:
            fh.write(text)
            fh.flush()

    write_output(option, path, write)


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask
