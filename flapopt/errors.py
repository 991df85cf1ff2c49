"""Errors by kind, and input validation at the library boundary.

Every user-facing constructor and command checks its inputs here, before CasADi or
Ipopt see them, and raises :class:`InputError` with what is wrong, which parameter and
what is allowed. Only bad input is an :class:`InputError` (the CLI: exit status 2). What
goes wrong *after* the input was accepted has its own kind (the CLI: exit status 1):

:class:`NoPeriodicSolution`
    The physics has no (unique) periodic solution for these inputs, e.g. a wing at a
    parametric resonance.
:class:`SolverFailure`
    A solve that had to converge did not (a failed solve inside a batch or a sweep is a
    :class:`flapopt.ocp.Solution` with its status instead, never an exception).
:class:`CompilerUnavailable`
    Compiled kernels were requested explicitly (``compiled="required"``) and no C compiler works.
"""

from __future__ import annotations

import math
from collections.abc import Iterable

import numpy as np


class InputError(ValueError):
    """Bad user input: the message names the parameter, the value and what is allowed."""


class FlapoptRuntimeError(RuntimeError):
    """Something that went wrong after the input was accepted (base of the kinds below)."""

    kind = "runtime error"


class NoPeriodicSolution(FlapoptRuntimeError):
    """The physics has no unique periodic solution (e.g. a Floquet multiplier equals 1)."""

    kind = "no periodic solution"


class SolverFailure(FlapoptRuntimeError):
    """A solve that had to converge did not."""

    kind = "solver failure"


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
