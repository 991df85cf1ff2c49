"""The range check of fixed parameters, shared by the declaration (:mod:`flapopt.ocp.problem`) and every
solve (:mod:`flapopt.ocp.transcription`)."""

from __future__ import annotations

import numpy as np

from flapopt.errors import InputError


def check_parameter_range(name: str, value: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> None:
    """Raise :class:`InputError` unless every entry of ``value`` is finite and within [lo, hi]."""
    if np.any(~np.isfinite(value)):
        raise InputError(f"parameter {name!r} must be finite, got {value.tolist()}")
    if np.any(value < lo) or np.any(value > hi):
        rng = ", ".join(f"[{a:g}, {b:g}]" for a, b in zip(lo, hi, strict=True))
        raise InputError(f"parameter {name!r} = {value.tolist()} is outside its allowed range {rng}")
