"""Errors by kind, and input validation at the library boundary.

Every user-facing constructor and command checks its inputs here, before CasADi or
Ipopt see them, and raises :class:`InputError` with what is wrong, which parameter and
what is allowed. Only bad input is an :class:`InputError` (the CLI: exit status 2). What
goes wrong *after* the input was accepted has its own kind (the CLI: exit status 1):

:class:`NoPeriodicSolution`
    The physics has no (unique) periodic solution for these inputs, e.g. a wing at a
    parametric resonance.
:class:`CompilerUnavailable`
    Compiled kernels were requested explicitly (``compiled="required"``) and no C compiler works.
:class:`ComputeError`
    A computation on accepted input failed or went non-finite.

A solve that does not converge is no exception: it returns a :class:`flapopt.ocp.Solution`
with its status, so that a batch or a sweep goes on and the caller decides.
"""

from __future__ import annotations

import contextlib
import functools
import math
import os
import tempfile
from collections.abc import Iterable
from pathlib import Path

import numpy as np


class InputError(ValueError):
    """Bad user input: the message names the parameter, the value and what is allowed."""


class FlapoptRuntimeError(RuntimeError):
    """Something that went wrong after the input was accepted (base of the kinds below)."""

    kind = "runtime error"


class NoPeriodicSolution(FlapoptRuntimeError):
    """The physics has no unique periodic solution (e.g. a Floquet multiplier equals 1)."""

    kind = "no periodic solution"


class CompilerUnavailable(FlapoptRuntimeError):
    """Compiled kernels were required and no working C compiler was found."""

    kind = "no C compiler"


def check_finite(name: str, value, *, allow_symbolic: bool = True):
    """Return ``value`` if it is a finite number (or array, or a CasADi symbol)."""
    if allow_symbolic and _is_symbolic(value):
        return value
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError) as exc:
        raise InputError(f"{name} must be a number, got {value!r}") from exc
    if not np.all(np.isfinite(arr)):
        raise InputError(f"{name} must be finite, got {value!r}")
    return value


def check_positive(name: str, value, *, allow_zero: bool = False, allow_symbolic: bool = True):
    """Return ``value`` if it is finite and > 0 (>= 0 with ``allow_zero``)."""
    if allow_symbolic and _is_symbolic(value):
        return value
    check_finite(name, value, allow_symbolic=False)
    arr = np.asarray(value, dtype=float)
    bad = np.any(arr < 0) if allow_zero else np.any(arr <= 0)
    if bad:
        allowed = ">= 0" if allow_zero else "> 0"
        raise InputError(f"{name} must be {allowed}, got {value!r}")
    return value


def check_choice(name: str, value, choices: Iterable[str]):
    choices = list(choices)
    if value not in choices:
        raise InputError(f"{name} must be one of {', '.join(choices)}; got {value!r}")
    return value


def check_range(name: str, value, lo: float, hi: float):
    check_finite(name, value, allow_symbolic=False)
    if not (lo <= float(value) <= hi):
        raise InputError(f"{name} must lie in [{lo}, {hi}], got {value!r}")
    return value


def _is_symbolic(value) -> bool:
    mod = type(value).__module__
    return mod.startswith("casadi") and type(value).__name__ in {"SX", "MX"}


def is_number(value) -> bool:
    try:
        return math.isfinite(float(value))
    except (TypeError, ValueError):
        return False


class ComputeError(FlapoptRuntimeError):
    """A computation on validated input failed or gave a non-finite result (a runtime fault).

    Distinct from :class:`InputError`: the input was allowed, the numbers went wrong. The CLI
    prints it as one line with exit status 1.
    """

    kind = "computation failed"


def check_int_range(name: str, value, lo: int, hi: int):
    """Return ``value`` if it is an integer in [lo, hi] (bools are not integers here)."""
    if isinstance(value, bool) or not isinstance(value, int | np.integer):
        raise InputError(f"{name} must be an integer, got {value!r}")
    if not lo <= int(value) <= hi:
        raise InputError(f"{name} must be an integer in [{lo}, {hi}], got {value!r}")
    return value


def check_finite_result(what: str, value) -> None:
    """Raise :class:`ComputeError` naming the first non-finite number in ``value``.

    ``value`` is a number, an array, or nested dicts / lists / tuples of them (a summary);
    strings, bools and ``None`` are skipped. Guards every JSON or table a command prints: a NaN
    that reached the output is a fault, not a result.
    """
    bad = _first_non_finite(value, "")
    if bad is not None:
        key, v = bad
        where = f" ({key.lstrip('.')} = {v})" if key else f" ({v})"
        raise ComputeError(f"{what} is not finite{where}: the computation failed numerically")


def _first_non_finite(value, key: str):
    if isinstance(value, dict):
        for k, v in value.items():
            bad = _first_non_finite(v, f"{key}.{k}")
            if bad is not None:
                return bad
        return None
    if isinstance(value, list | tuple):
        for i, v in enumerate(value):
            bad = _first_non_finite(v, f"{key}[{i}]")
            if bad is not None:
                return bad
        return None
    if value is None or isinstance(value, str | bool):
        return None
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        return None
    if not np.all(np.isfinite(arr)):
        return key, arr.ravel()[np.argmax(~np.isfinite(arr.ravel()))]
    return None


def _path_check(check):
    """Let a path check report any OSError of its probes (name too long, a symlink loop, …) as
    :class:`InputError` naming the option and the path, instead of a stray OSError."""
    @functools.wraps(check)
    def wrapped(name: str, path) -> Path:
        try:
            return check(name, path)
        except OSError as exc:
            raise InputError(f"{name} {str(path)!r}: {exc.strerror or exc}") from exc
    return wrapped


@_path_check
def check_output_dir(name: str, path) -> Path:
    """Create the directory ``path`` (with parents) and check a file can be written in it.

    Raises :class:`InputError` naming the option and the path when ``path`` is a file, lies under
    a file, or is not writable (a read-only directory or file system), and an empty value
    (``Path("")`` is the current directory, which nobody means).
    """
    if path is None or not str(path).strip():
        raise InputError(f"{name}: an empty value was given; name an output folder")
    p = Path(path)
    if p.exists() and not p.is_dir():
        raise InputError(f"{name} {str(p)!r} exists and is not a directory")
    for anc in p.parents:
        if anc.exists() and not anc.is_dir():
            raise InputError(f"{name} {str(p)!r}: {str(anc)!r} is a file, not a directory")
    try:
        p.mkdir(parents=True, exist_ok=True)
        fd, probe = tempfile.mkstemp(prefix=".flapopt-write-test-", dir=p)
        os.close(fd)
        os.unlink(probe)
    except OSError as exc:
        raise InputError(f"{name} {str(p)!r}: cannot write there ({exc.strerror or exc})") from exc
    return p


@contextlib.contextmanager
def naming_path(path):
    """Attach ``path`` to an ``OSError`` raised without a file name (a full disk shows on flush).

    The CLI prints an OSError as ``path: reason``; an error from ``close()`` carries no path, so
    the writer names the one it was writing.
    """
    try:
        yield
    except OSError as exc:
        if exc.filename is None:
            exc.filename = str(path)
        raise
