"""The error boundary of the problem scripts in ``problems/``: one line on stderr, never a traceback.

Exit status 2 for bad input (:class:`~flapopt.errors.InputError`, bad output paths), 1 for faults after
the input was accepted (:class:`~flapopt.errors.FlapoptRuntimeError`, disk full, out of memory, …),
128 + the signal number for Ctrl-C (130) and ``kill`` (SIGTERM: 143).

A script that fails leaves nothing behind: :func:`output_directory` remembers which folders it
created and which entries the output folder held, and :func:`run` removes, on an error or an
interrupt (not on a result that says "failed", exit status 1), the files that appeared in it
during the run and the folders it created (``docs/conventions.md``, *Output files*). Files the
script writes itself go through :func:`write_text` (whole or not at all).
"""

from __future__ import annotations

import argparse
import contextlib
import errno
import os
import pathlib
import re
import sys
from collections.abc import Callable

from flapopt.errors import FlapoptRuntimeError, InputError, check_output_dir
from flapopt.interrupts import Interrupted, acknowledge, exit_status, handle_termination, pending, signal_name

MIN_INTERVALS = 2
"""Fewest collocation intervals of a periodic NLP: one interval has a single state node per
period and its "optimum" is no wingbeat at all (a batch case with one interval stored P_RMS ≈ 1e-11 W)."""
MAX_INTERVALS = 2000
"""Largest collocation grid a script or command accepts: the hover NLP at N = 2000 already needs
~1 min to build (10⁵ intervals would run out of memory)."""
DEGREE_RANGE = (1, 9)
"""Radau collocation degrees offered."""

#: OSErrors that mean "the path you gave is wrong" (exit 2); any other OSError is a runtime fault.
_PATH_ERRNOS = frozenset({errno.ENOENT, errno.EACCES, errno.EISDIR, errno.ENOTDIR, errno.EROFS, errno.ENAMETOOLONG,
                          errno.ELOOP})

_CREATED: list[pathlib.Path] = []
"""Folders :func:`output_directory` created in this run (parents first)."""
_BEFORE: dict[pathlib.Path, set[str]] = {}
"""Output folder -> the names it held before the run."""


def run(main: Callable[[list[str] | None], int], argv: list[str] | None = None) -> int:
    """Call ``main(argv)`` and turn every error into one line and an exit status.

    SIGTERM and SIGHUP are turned into :class:`~flapopt.interrupts.Interrupted` for the run, so a
    ``kill`` ends like Ctrl-C: one line ``interrupted (SIGTERM)``, exit status 143, and what the run
    wrote so far removed.
    """
    from flapopt.provenance import begin

    name = pathlib.Path(sys.argv[0]).name or "script"
    begin(sys.argv if argv is None else [sys.argv[0], *argv])  # the provenance of what the run writes
    code = 1
    _BEFORE.clear()  # only this run's folders are cleaned up (a test may call run() many times)
    _CREATED.clear()
    try:
        with handle_termination():
            try:
                code = int(main(argv) or 0)
                if pending() is None:
                    return _finish(code)  # a result, even a failed one (exit 1), is kept
                raise Interrupted(pending())  # a library swallowed it (a stopped solve): still an interrupt
            except SystemExit as exc:  # argparse: its one line is printed already
                code = exc.code if isinstance(exc.code, int) else 1
            except InputError as exc:
                code = _fail(f"{name}: error: {_one_line(exc)}", 2)
            except FlapoptRuntimeError as exc:
                code = _fail(f"{name}: {exc.kind}: {_one_line(exc)}", 1)
            except OSError as exc:
                where = f" {exc.filename!r}:" if exc.filename else ""
                code = _fail(f"{name}: error:{where} {exc.strerror or exc}", 2 if exc.errno in _PATH_ERRNOS else 1)
            except MemoryError:
                code = _fail(f"{name}: failed: out of memory; try smaller sizes (see --help for the limits)", 1)
            except KeyboardInterrupt as exc:
                acknowledge()
                code = _fail(f"{name}: interrupted ({signal_name(getattr(exc, 'signum', 2))}); "
                             "the partial output was removed", exit_status(exc))
            except Exception as exc:  # noqa: BLE001 - last resort: one line instead of a traceback
                code = _fail(f"{name}: internal error: {type(exc).__name__}: {_one_line(exc)} "
                             "(please report this with the command line)", 1)
    except KeyboardInterrupt as exc:  # a second signal while the first was being handled
        sys.stderr.write(f"{name}: interrupted ({signal_name(getattr(exc, 'signum', 2))})\n")
        code = exit_status(exc)
    _clean_up()
    return code


def _finish(code: int) -> int:
    _BEFORE.clear()
    _CREATED.clear()
    return code


def _fail(line: str, code: int) -> int:
    sys.stderr.write(line + "\n")
    return code


def _one_line(message) -> str:
    text = " ".join(str(message).split())
    return text if len(text) <= 600 else text[:599] + "…"


def _clean_up() -> None:
    """Remove what a failed run wrote: new entries of its output folders, then the folders it created."""
    for folder, before in _BEFORE.items():
        try:
            entries = list(os.scandir(folder))
        except OSError:
            continue
        for e in entries:
            if e.name not in before and (e.is_file(follow_symlinks=False) or e.is_symlink()):
                try:
                    os.unlink(e.path)
                except OSError:  # pragma: no cover - best effort; the error line is printed already
                    pass
    for folder in reversed(_CREATED):
        try:
            folder.rmdir()  # only if empty: a folder someone else filled meanwhile stays
        except OSError:
            pass
    _BEFORE.clear()
    _CREATED.clear()


@contextlib.contextmanager
def removed_on_error():
    """Within the block, an exception (or an interrupt) removes what :func:`output_directory` folders
    gained and the folders it created, then propagates: the commands' form of :func:`run`'s clean-up."""
    _BEFORE.clear()
    _CREATED.clear()
    try:
        yield
        if pending() is not None:  # an interrupt a library swallowed: the boundary reports it
            _clean_up()
    except BaseException:
        _clean_up()
        raise
    finally:
        _BEFORE.clear()
        _CREATED.clear()


def output_directory(path: str, option: str = "--out") -> pathlib.Path:
    """Create (if needed) and check a writable output directory, or raise InputError naming it.

    An empty (or blank) value is refused: ``Path("")`` is the current folder, which nobody means.
    What the folder holds now is remembered, so that a failed run can remove what it added.
    """
    if path is None or not str(path).strip():
        raise InputError(f"{option}: an empty value was given; name an output folder")
    p = pathlib.Path(path)
    missing = [q for q in (p, *p.parents) if not os.path.lexists(q)]
    out = check_output_dir(option, p)
    _CREATED.extend(reversed(missing))
    _BEFORE[out] = {e.name for e in os.scandir(out)}
    return out


def with_provenance(summary: dict) -> dict:
    """``summary`` with its ``"provenance"`` (:func:`flapopt.provenance.provenance`: versions, commit,
    command line, start and end time) set now, just before it is written; returns it."""
    from flapopt.provenance import provenance

    summary["provenance"] = provenance()
    return summary


def variant_folder(base: str, **variant) -> str:
    """The default output folder of one variant of a command: ``base`` for the default variant, else
    ``base-<name>[-<name>...]`` from the settings that differ (``True`` -> the name, a value -> the value),
    so that another variant never overwrites this one's results (``--out`` always wins over it)."""
    parts = []
    for name, value in variant.items():
        if value is True:
            parts.append(name.replace("_", "-"))
        elif value not in (None, False, ""):
            parts.append(str(value).replace("_", "-").replace("/", "-"))
    return "-".join([base, *parts])


def remove_stale(out: pathlib.Path, patterns: tuple[str, ...], written) -> list[str]:
    """After a successful run: remove the files of ``out`` that match one of this command's own output
    ``patterns`` but were not written now (a rerun replaces its own results, e.g. the figures of an
    earlier run without ``--no-figures``); other files are never touched. Returns the removed names."""
    keep = {pathlib.Path(w).name for w in written}
    removed = []
    for pattern in patterns:
        for f in sorted(out.glob(pattern)):
            if f.name not in keep and (f.is_file() or f.is_symlink()):
                f.unlink()
                removed.append(f.name)
    return removed


def write_text(path: pathlib.Path, text: str, option: str = "--out") -> pathlib.Path:
    """Write one output file of a script whole or not at all (:func:`flapopt.outputs.write_text_output`)."""
    from flapopt.outputs import write_text_output

    write_text_output(option, path, text)
    return path


def save_figure(fig, path: pathlib.Path, dpi: int = 120, option: str = "--out") -> pathlib.Path:
    """Save a script's figure whole or not at all (:func:`flapopt.outputs.write_output`); the format
    is the path's suffix (the temporary file's name would not say it)."""
    from flapopt.outputs import write_output

    fmt = pathlib.Path(path).suffix.lstrip(".") or "png"
    write_output(option, path, lambda target: fig.savefig(target, dpi=dpi, format=fmt))
    return path


def check_png_target(option: str, path: str) -> None:
    """A figure path must end in .png, unless it is a device or FIFO (``/dev/stdout``): written through."""
    from flapopt.outputs import check_output_target, is_stream_target

    check_output_target(option, path)  # empty, a directory, a missing folder: before any work
    if not (path.lower().endswith(".png") or is_stream_target(path)):
        raise InputError(f"{option} must name a .png file, got {path!r}")


def write_png(option: str, fig, path: str, dpi: int = 110) -> None:
    """Save ``fig`` as PNG through :func:`flapopt.outputs.write_output`: a regular file whole or not at
    all, a device written through; a full disk is an ``OSError`` naming ``path`` (exit 1)."""
    from flapopt.outputs import write_output

    write_output(option, path, lambda target: fig.savefig(target, dpi=dpi, format="png"))


_MARKUP = re.compile(r":[a-z]+:`(~?)([^`]+)`|``([^`]+)``|\*\*([^*]+)\*\*")


def plain(text: str) -> str:
    """``text`` without reStructuredText markup: ``x`` -> x, :func:`~a.b` -> b, **x** -> x."""
    def repl(m):
        if m.group(2) is not None:
            return m.group(2).rsplit(".", 1)[-1] if m.group(1) else m.group(2)
        return m.group(3) if m.group(3) is not None else m.group(4)

    return _MARKUP.sub(repl, text)


class HelpFormatter(argparse.ArgumentDefaultsHelpFormatter):
    """Every option's default in its help ("(default: 20)"), except where there is nothing to say
    (a flag off by default, no default at all) or the help already names it."""

    def _get_help_string(self, action):
        text = action.help or ""
        default = action.default
        if ("default" in text or default is None or default is False or default is argparse.SUPPRESS
                or not action.option_strings):
            return text
        return super()._get_help_string(action)


def figures_flag(parser: argparse.ArgumentParser, help: str = "skip the figures", *,  # noqa: A002
                 aliases: tuple[str, ...] = ("--no-plots",), dest: str = "no_figures") -> None:
    """The one figures switch of every command and script: ``--no-figures``; the old spellings
    (``aliases``) are still accepted but not shown in ``--help``."""
    parser.add_argument("--no-figures", action="store_true", dest=dest, help=help)
    for alias in aliases:
        parser.add_argument(alias, action="store_true", dest=dest, help=argparse.SUPPRESS)


class Parser(argparse.ArgumentParser):
    """argparse with one-line errors (exit status 2) naming the script, defaults shown in --help."""

    def __init__(self, *args, **kwargs):
        kwargs.setdefault("formatter_class", HelpFormatter)
        super().__init__(*args, **kwargs)

    def format_help(self) -> str:
        return plain(super().format_help())

    def format_usage(self) -> str:
        return plain(super().format_usage())

    def error(self, message: str) -> None:  # noqa: D401 - argparse API
        sys.stderr.write(f"{self.prog}: error: {_one_line(message)}\n")
        raise SystemExit(2)


def intervals_error(option: str, intervals) -> str | None:
    """Why ``intervals`` is not a collocation grid size (``None`` if it is one); ``option`` names it.

    The one check of :data:`MIN_INTERVALS` … :data:`MAX_INTERVALS` shared by every script and by
    ``flapopt hover``.
    """
    if isinstance(intervals, bool) or not isinstance(intervals, int) or not MIN_INTERVALS <= intervals <= MAX_INTERVALS:
        return f"{option} must be an integer in {MIN_INTERVALS}..{MAX_INTERVALS}, got {intervals!r}"
    return None


def check_intervals_value(option: str, intervals) -> int:
    """:func:`intervals_error` as an :class:`InputError`; returns ``intervals``."""
    msg = intervals_error(option, intervals)
    if msg is not None:
        raise InputError(msg)
    return intervals


def check_intervals(parser: argparse.ArgumentParser, intervals: int, degree: int, option: str = "--intervals") -> None:
    """Refuse a grid size or degree outside the ranges above through ``parser`` (one line, exit 2)."""
    msg = intervals_error(option, intervals)
    if msg is not None:
        parser.error(msg)
    lo, hi = DEGREE_RANGE
    if not lo <= degree <= hi:
        parser.error(f"--degree must be an integer in {lo}..{hi}, got {degree}")


def load_wing_file(option: str, path):
    """The :class:`~flapopt.model.wing_definition.WingDefinition` of ``path``; every message names ``option``."""
    from flapopt.model.wing_file import load_wing_definition

    try:
        return load_wing_definition(path, name=option)
    except InputError as exc:
        msg = str(exc)
        raise InputError(msg if msg.startswith(option) else f"{option} {msg}") from None
