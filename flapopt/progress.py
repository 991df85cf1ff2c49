"""Progress bars for work that takes more than a few seconds: tqdm on stderr, never on stdout.

The rule, in one place (:func:`enabled`): a bar is shown when ``sys.stderr`` is a terminal;
``FLAPOPT_PROGRESS=1`` forces it on (e.g. in a log file), ``FLAPOPT_PROGRESS=0`` forces it off; a
caller's explicit ``enabled=True/False`` (a ``--progress`` flag) wins over both. Bars write to
``sys.stderr`` only, so ``--json`` output on stdout stays valid JSON whatever the setting.

The whole API::

    from flapopt.progress import progress, phase

    for point in progress(points, "ω₁ sweep"):        # a loop with a known length
        ...
    with progress(total=n, desc="starts") as bar:    # counted by hand (callbacks, workers)
        ...; bar.update(1)
    with phase("global search"):                     # one step of unknown length: a line naming it
        ...                                          # while it runs, removed on exit

Nested bars stack (tqdm positions); a bar is removed when it ends (``leave=False``) so a run leaves
no clutter on the terminal. This module imports nothing from flapopt: every layer may use it.
"""

from __future__ import annotations

import contextlib
import os
import sys
from collections.abc import Iterable, Iterator

__all__ = ["enabled", "phase", "progress"]

ENV = "FLAPOPT_PROGRESS"


def enabled(explicit: bool | None = None) -> bool:
    """Whether a bar is shown: ``explicit`` if given, else ``FLAPOPT_PROGRESS`` (1/0), else stderr is a tty."""
    if explicit is not None:
        return bool(explicit)
    env = os.environ.get(ENV, "").strip()
    if env in ("0", "1"):
        return env == "1"
    try:
        return sys.stderr.isatty()
    except (AttributeError, ValueError):  # closed or replaced stderr
        return False


def progress(iterable: Iterable | None = None, desc: str = "", total: int | None = None, *,
             enabled: bool | None = None, unit: str = "it", **kw):
    """A tqdm bar on stderr over ``iterable`` (or, without one, a bar to ``update()`` by hand).

    Parameters
    ----------
    iterable : iterable, optional
        Iterated through unchanged.
    desc : str
        Label shown before the bar.
    total : int, optional
        Length, when ``len(iterable)`` does not give it.
    enabled : bool, optional
        Force on/off; None follows :func:`enabled` (the tty / ``FLAPOPT_PROGRESS`` rule).
    unit : str
        What one step is ("study", "point", "start").
    **kw
        Further tqdm options (``postfix``, ``leave``, ...).

    Returns
    -------
    tqdm
        Iterable and usable as a context manager; ``set_postfix_str``, ``update`` work when disabled too.
    """
    from tqdm import tqdm

    on = globals()["enabled"](enabled)
    return tqdm(iterable, desc=desc, total=total, unit=unit, file=sys.stderr, disable=not on,
                leave=kw.pop("leave", False), dynamic_ncols=True, **kw)


@contextlib.contextmanager
def phase(desc: str, *, enabled: bool | None = None) -> Iterator[None]:
    """A one-line bar for one step of unknown length: shows ``desc`` while the block runs.

    No thread refreshes it (a phase may fork worker processes, and a fork must not copy a thread
    holding tqdm's lock): the line names what is running; nested :func:`progress` bars count
    inside it.

    Parameters
    ----------
    desc : str
        What is running ("global search", "ω₁ sweeps").
    enabled : bool, optional
        As for :func:`progress`.
    """
    with progress(None, desc, total=None, enabled=enabled, unit="", bar_format="{desc} …") as bar:
        bar.refresh()
        yield
