"""The one on-disk cache of flapopt: ``$FLAPOPT_CACHE`` or ``~/.cache/flapopt``.

Compiled NLP kernels live in ``kernels/`` (keyed by a hash of the kernels), design maps in
``design_maps/`` (keyed by a hash of the wing definition, the box and the settings). Everything
in it can be deleted at any time: it is rebuilt on first use.
"""

from __future__ import annotations

import os
import pathlib


def cache_root() -> pathlib.Path:
    """The cache directory (not created)."""
    base = os.environ.get("FLAPOPT_CACHE")
    return pathlib.Path(base) if base else pathlib.Path.home() / ".cache" / "flapopt"


def cache_dir(kind: str) -> pathlib.Path:
    """``cache_root() / kind``, created."""
    d = cache_root() / kind
    d.mkdir(parents=True, exist_ok=True)
    return d
