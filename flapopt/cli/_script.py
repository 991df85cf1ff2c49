"""The error boundary of the problem scripts in ``problems/``: one line on stderr, never a traceback.

Exit status 2 for bad input (:class:`~flapopt.errors.InputError`, bad output paths), 1 for faults after
the input was accepted (:class:`~flapopt.errors.FlapoptRuntimeError`, disk full, …).
"""

from __future__ import annotations

import argparse
import errno
import pathlib
import sys
from collections.abc import Callable

from flapopt.errors import FlapoptRuntimeError, InputError, check_output_dir

MAX_INTERVALS = 2000
"""Largest collocation grid a script accepts: the hover NLP at N = 2000 already needs ~1 min to build."""


def run(main: Callable[[list[str] | None], int], argv: list[str] | None = None) -> int:
    """Call ``main(argv)`` and turn every error into one line and an exit status."""
    name = pathlib.Path(sys.argv[0]).name or "script"
    try:
        return int(main(argv) or 0)
    except InputError as exc:
        sys.stderr.write(f"{name}: error: {exc}\n")
        return 2
    except FlapoptRuntimeError as exc:
        sys.stderr.write(f"{name}: {exc.kind}: {exc}\n")
        return 1
    except OSError as exc:
        where = f" {exc.filename}" if exc.filename else ""
        sys.stderr.write(f"{name}: error:{where}: {exc.strerror or exc}\n")
        return 2 if exc.errno in (errno.ENOENT, errno.EACCES, errno.EISDIR, errno.ENOTDIR, errno.EROFS) else 1
    except KeyboardInterrupt:
        sys.stderr.write(f"{name}: interrupted\n")
        return 130


def output_directory(path: str, option: str = "--out") -> pathlib.Path:
    """Create (if needed) and check a writable output directory, or raise InputError naming it."""
    return check_output_dir(option, path)


class Parser(argparse.ArgumentParser):
    """argparse with one-line errors (exit status 2) naming the script."""

    def error(self, message: str) -> None:  # noqa: D401 - argparse API
        sys.stderr.write(f"{self.prog}: error: {message}\n")
        raise SystemExit(2)


def check_intervals(parser: argparse.ArgumentParser, intervals: int, degree: int) -> None:
    if not 2 <= intervals <= MAX_INTERVALS:
        parser.error(f"--intervals must be an integer in 2..{MAX_INTERVALS}, got {intervals}")
    if not 1 <= degree <= 9:
        parser.error(f"--degree must be an integer in 1..9, got {degree}")
