"""Where a result came from: the versions, the commit, the command line and the times of a run.

:func:`provenance` is what every ``summary.json`` of ``problems/*.py`` and ``flapopt hover``, the
``reproduction.json`` of ``flapopt reproduce`` and the meta table of a batch store carry under the key
``"provenance"``::

    {"flapopt": "0.1.0", "git_commit": "fa8459b…" or None, "git_dirty": False or None,
     "python": "3.12.3", "casadi": "3.7.0", "ipopt": "3.14.19", "numpy": "2.1.0", "scipy": "1.14.1",
     "platform": "Linux-x86_64", "cpu_count": 2, "command": ["problems/hover_power.py", "--starts", "3"],
     "start_time": "2026-12-20T16:40:00.123456+00:00", "end_time": "2026-12-20T16:40:03.2+00:00"}

Text files that cannot hold a JSON key (the ``trajectories.csv`` of ``problems/hover_power.py`` and
``flapopt hover``) start with the same record as ``#`` comment lines, one key a line with its value in
JSON (:func:`comment_header`; read back by :func:`read_comment_header`)::

    # provenance of this file (flapopt; one key a line, values in JSON)
    # flapopt: "0.1.0"
    # git_commit: "fa8459b…"
    # command: ["problems/hover_power.py", "--starts", "3"]
    # …

No host name, user name or path outside the command line is recorded (results get shared). The git
commit is that of the checkout flapopt is imported from, ``None`` outside a git checkout or without git;
asking never fails and never takes more than a few seconds. Only the standard library is imported here
(the versions are read from the installed distributions' metadata), so ``flapopt --version`` stays quick.
"""

from __future__ import annotations

import datetime
import functools
import importlib.metadata
import importlib.util
import json
import os
import pathlib
import platform
import re
import subprocess
import sys

KEYS = ("flapopt", "git_commit", "git_dirty", "python", "casadi", "ipopt", "numpy", "scipy", "platform",
        "cpu_count", "command", "start_time", "end_time")
"""The keys of :func:`provenance`, in order."""

_START = datetime.datetime.now(datetime.UTC)
"""When this process imported flapopt's provenance: the start time of a run unless one is passed."""

_RUN: dict = {}
"""The command line and start time of the run in progress (:func:`begin`)."""


def begin(argv: list[str] | None = None) -> None:
    """Mark the start of a run (a command or a script): its command line (default ``sys.argv``) and now.

    Called by the command line's and the scripts' entry points; :func:`provenance` then reports them.
    """
    _RUN.clear()
    _RUN.update(command=list(sys.argv if argv is None else argv), start_time=now())


def now() -> str:
    """The current time, ISO 8601 in UTC (``2026-12-20T16:40:00.123456+00:00``)."""
    return datetime.datetime.now(datetime.UTC).isoformat()


def _version(dist: str) -> str | None:
    try:
        return importlib.metadata.version(dist)
    except importlib.metadata.PackageNotFoundError:
        return None


@functools.cache
def ipopt_version() -> str | None:
    """The version of the Ipopt shipped with CasADi (from its library's file name), or ``None``."""
    spec = importlib.util.find_spec("casadi")
    folders = list(spec.submodule_search_locations or []) if spec is not None else []
    pattern = re.compile(r"^(?:lib)?ipopt[.-](\d+(?:\.\d+)+)(?:\.dylib)?$|^libipopt\.so\.(\d+\.\d+\.\d+)$")
    for folder in folders:
        try:
            names = sorted(os.listdir(folder))
        except OSError:
            continue
        for name in names:
            m = pattern.match(name)
            if m and "." in (m.group(1) or m.group(2) or ""):
                return m.group(1) or m.group(2)
    return None


_PACKAGE_ROOT = str(pathlib.Path(__file__).resolve().parents[1])


@functools.cache
def git_state(root: str = _PACKAGE_ROOT) -> tuple[str | None, bool | None]:
    """(commit, modified) of the git checkout at ``root`` (default: the one holding the flapopt package),
    or (None, None) outside a checkout, without git, or when git fails; never raises."""
    if not (pathlib.Path(root) / ".git").exists():
        return None, None
    env = {**os.environ, "GIT_OPTIONAL_LOCKS": "0"}
    try:
        head = subprocess.run(["git", "-C", root, "rev-parse", "HEAD"], capture_output=True, text=True,
                              timeout=10, env=env)
        if head.returncode != 0 or not re.fullmatch(r"[0-9a-f]{40}", head.stdout.strip()):
            return None, None
        status = subprocess.run(["git", "-C", root, "status", "--porcelain", "--untracked-files=no"],
                                capture_output=True, text=True, timeout=10, env=env)
        dirty = bool(status.stdout.strip()) if status.returncode == 0 else None
        return head.stdout.strip(), dirty
    except (OSError, subprocess.SubprocessError):
        return None, None


def versions() -> dict:
    """flapopt's, Python's, CasADi's, Ipopt's, numpy's and scipy's versions (``None`` where unknown)."""
    return {"flapopt": _version("flapopt"), "python": platform.python_version(), "casadi": _version("casadi"),
            "ipopt": ipopt_version(), "numpy": _version("numpy"), "scipy": _version("scipy")}


def provenance(argv: list[str] | None = None, start_time: str | None = None) -> dict:
    """The provenance record of this run (keys :data:`KEYS`); ``end_time`` is now.

    ``argv`` is the command line (default: the one given to :func:`begin`, else ``sys.argv``), the
    program first (an absolute path made relative to the working folder, or only its file name when
    outside it); ``start_time`` an ISO time (default: :func:`begin`'s, else when this module was imported).
    """
    commit, dirty = git_state()
    command = list(argv if argv is not None else _RUN.get("command", sys.argv))
    start_time = start_time or _RUN.get("start_time")
    if command and os.path.isabs(command[0]):  # no home folder or user name in a shared result
        try:
            rel = os.path.relpath(command[0])
            command[0] = pathlib.Path(command[0]).name if rel.startswith("..") else rel
        except ValueError:  # another drive (Windows)
            command[0] = pathlib.Path(command[0]).name
    v = versions()
    return {"flapopt": v["flapopt"], "git_commit": commit, "git_dirty": dirty, "python": v["python"],
            "casadi": v["casadi"], "ipopt": v["ipopt"], "numpy": v["numpy"], "scipy": v["scipy"],
            "platform": f"{platform.system()}-{platform.machine()}", "cpu_count": os.cpu_count(),
            "command": [str(a) for a in command], "start_time": start_time or _START.isoformat(),
            "end_time": now()}


def version_text() -> str:
    """``flapopt --version``: flapopt's version (and commit), then CasADi's, Ipopt's, numpy's and scipy's."""
    v = versions()
    commit, dirty = git_state()
    head = f"flapopt {v['flapopt']}"
    if commit:
        head += f" (git {commit[:12]}{', modified' if dirty else ''})"
    rest = ", ".join(f"{k} {v[k] or 'unknown'}" for k in ("casadi", "ipopt", "numpy", "scipy", "python"))
    return f"{head}\n{rest}"


HEADER_TITLE = "provenance of this file (flapopt; one key a line, values in JSON)"
"""The first comment line of :func:`comment_header`."""


def comment_header(record: dict | None = None, prefix: str = "# ") -> str:
    """The provenance ``record`` (default: :func:`provenance` now) as comment lines for a text file.

    Parameters
    ----------
    record : dict, optional
        A provenance record (keys :data:`KEYS`); default ``provenance()``.
    prefix : str
        What starts every line (``"# "``: skipped by ``numpy.loadtxt``, ``pandas.read_csv(comment="#")``).

    Returns
    -------
    str
        ``1 + len(record)`` lines, each ending in a newline: :data:`HEADER_TITLE`, then ``key: value``
        with the value in JSON (one line each, non-ASCII escaped).
    """
    record = provenance() if record is None else record
    lines = [HEADER_TITLE, *(f"{k}: {json.dumps(v, ensure_ascii=True)}" for k, v in record.items())]
    return "".join(f"{prefix}{line}\n" for line in lines)


def read_comment_header(lines, prefix: str = "#") -> dict:
    """The provenance record of a file that :func:`comment_header` started (``{}`` if it has none).

    Parameters
    ----------
    lines : iterable of str
        The file's lines; reading stops at the first line not starting with ``prefix``.
    prefix : str
        The comment character.

    Returns
    -------
    dict
        key -> value (JSON-decoded) of every ``key: value`` comment line after :data:`HEADER_TITLE`.
    """
    record: dict = {}
    seen_title = False
    for line in lines:
        if not line.startswith(prefix):
            break
        text = line[len(prefix):].strip()
        if text == HEADER_TITLE:
            seen_title = True
            continue
        key, sep, value = text.partition(": ")
        if seen_title and sep:
            try:
                record[key] = json.loads(value)
            except ValueError:
                record[key] = value
    return record
