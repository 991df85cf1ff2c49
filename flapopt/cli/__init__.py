"""The ``flapopt`` command line.

Each subcommand lives in its own module under :mod:`flapopt.cli` and exposes
``register(subparsers)``; this file only discovers and dispatches them, so adding a
command never touches another command's code.

Exit status: 0 on success, 2 on bad input (one line on stderr), 1 on an internal failure
(one line on stderr as well; never a traceback). The mapping lives in :func:`main`:

* :class:`~flapopt.errors.InputError` (bad input) and argparse errors: exit 2;
* an ``OSError`` that escaped a command: one line naming the path; exit 2 when the path is
  the user's mistake (missing, is a directory, under a file, permission denied, read-only file
  system, name too long, symlink loop), 1 otherwise (disk full, I/O error);
* :class:`~flapopt.errors.FlapoptRuntimeError` (a computation, the solver or the physics failed
  on accepted input) and any other exception: exit 1;
* Ctrl-C: exit 130, SIGTERM: exit 143 (128 + the signal number), one line ``interrupted (SIGTERM)``.
"""

from __future__ import annotations

import argparse
import errno
import importlib
import pkgutil
import re
import signal
import sys

from flapopt.cli._script import HelpFormatter, figures_flag, plain  # noqa: F401 - figures_flag: the commands'
from flapopt.errors import FlapoptRuntimeError, InputError
from flapopt.interrupts import Interrupted, acknowledge, exit_status, handle_termination, pending, signal_name

#: OSErrors that mean "the path you gave is wrong" (exit 2); any other OSError is a runtime fault.
PATH_ERRORS = (FileNotFoundError, IsADirectoryError, NotADirectoryError, PermissionError)
PATH_ERRNOS = frozenset({errno.ENAMETOOLONG, errno.ELOOP, errno.EROFS})
"""Further errnos of a bad path: a name too long, a symlink loop, a read-only file system."""

_MAX_LINE = 600
_NEGATIVE_NUMBER = re.compile(r"^-(\d+\.?\d*|\.\d+)([eE][-+]?\d+)?$|^-(inf|infinity|nan)$", re.IGNORECASE)


class _Parser(argparse.ArgumentParser):
    """argparse that reports bad arguments as one clear line and exit status 2.

    Also reads ``-1e9``, ``-2.5E-3``, ``-inf`` and ``-nan`` as (negative) option values, so that a
    negative value in scientific notation is refused by the range check that names it instead of
    argparse's "expected one argument" (argparse only knows ``-1`` and ``-0.5``).
    """

    def __init__(self, *args, **kwargs):
        kwargs.setdefault("formatter_class", HelpFormatter)  # defaults shown in every --help
        super().__init__(*args, **kwargs)
        self._negative_number_matcher = _NEGATIVE_NUMBER

    def format_help(self) -> str:
        return plain(super().format_help())  # no docstring markup in --help

    def format_usage(self) -> str:
        return plain(super().format_usage())

    def error(self, message: str) -> None:  # noqa: D401 - argparse API
        sys.stderr.write(f"{self.prog}: error: {one_line(message)}\n")
        raise SystemExit(2)


def one_line(message) -> str:
    """``message`` as a single line: whitespace runs collapsed, cut at a readable length."""
    text = " ".join(str(message).split())
    return text if len(text) <= _MAX_LINE else text[:_MAX_LINE - 1] + "…"


def _commands() -> list[str]:
    import flapopt.cli as commands

    return [m.name for m in sorted(pkgutil.iter_modules(commands.__path__), key=lambda m: m.name)
            if not m.name.startswith("_")]


class _Version(argparse.Action):
    """``--version``: flapopt's version (and git commit), CasADi's, Ipopt's, numpy's, scipy's; exit 0."""

    def __init__(self, option_strings, dest=argparse.SUPPRESS, default=argparse.SUPPRESS, help=None):  # noqa: A002
        super().__init__(option_strings=option_strings, dest=dest, default=default, nargs=0, help=help)

    def __call__(self, parser, namespace, values, option_string=None):
        from flapopt.provenance import version_text

        sys.stdout.write(version_text() + "\n")
        parser.exit(0)


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="flapopt", description=__doc__.splitlines()[0])
    parser.add_argument("--version", action=_Version,
                        help="print flapopt's version (and git commit) and CasADi's, Ipopt's, numpy's, scipy's; exit")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
    for name in _commands():
        module = importlib.import_module(f"flapopt.cli.{name}")
        module.register(sub)
    return parser


def _os_error_line(exc: OSError) -> str:
    """``path: reason`` for an OSError, naming both paths of a two-path error (rename, copy)."""
    reason = exc.strerror or (errno.errorcode.get(exc.errno, "") if exc.errno else "") or str(exc)
    paths = [p for p in (exc.filename, getattr(exc, "filename2", None)) if p is not None]
    where = " -> ".join(repr(str(p)) for p in paths)
    return f"{where}: {reason}" if where else reason


def main(argv: list[str] | None = None) -> int:
    """Run ``flapopt`` with ``argv`` (default ``sys.argv[1:]``); return the exit status.

    argparse errors raise ``SystemExit(2)`` after printing their one line, as argparse does.
    SIGTERM and SIGHUP end the command like Ctrl-C (:func:`flapopt.interrupts.handle_termination`):
    one line ``interrupted (SIGTERM)`` and exit status 128 + the signal number, never a traceback.
    """
    try:
        with handle_termination():
            return _main(argv)
    except KeyboardInterrupt as exc:  # during parsing, or a second signal while the first was handled
        sys.stderr.write(f"flapopt: interrupted ({signal_name(getattr(exc, 'signum', signal.SIGINT))})\n")
        return exit_status(exc)


def _main(argv: list[str] | None) -> int:
    from flapopt.provenance import begin

    begin(["flapopt", *(sys.argv[1:] if argv is None else argv)])  # the provenance of what the command writes
    parser = build_parser()
    args = parser.parse_args(argv)
    if getattr(args, "handler", None) is None:
        sys.stderr.write(f"flapopt: error: a command is required: one of {', '.join(_commands())} "
                         "(flapopt COMMAND --help for its options)\n")
        return 2
    prog = " ".join(["flapopt", args.command] + ([args.stage_command] if getattr(args, "stage_command", None)
                                                  else []))
    try:
        code = int(args.handler(args) or 0)
        if pending() is not None:  # a library swallowed the interrupt (a stopped solve): still one
            raise Interrupted(pending())
        return code
    except InputError as exc:
        sys.stderr.write(f"{prog}: error: {one_line(exc)}\n")
        return 2
    except FlapoptRuntimeError as exc:  # accepted input, but the physics, the solver or the numbers said no
        sys.stderr.write(f"{prog}: failed: {exc.kind}: {one_line(exc)}\n")
        return 1
    except OSError as exc:
        bad_path = isinstance(exc, PATH_ERRORS) or exc.errno in PATH_ERRNOS
        sys.stderr.write(f"{prog}: {'error' if bad_path else 'failed'}: {one_line(_os_error_line(exc))}\n")
        return 2 if bad_path else 1
    except KeyboardInterrupt as exc:  # Ctrl-C, or SIGTERM / SIGHUP (flapopt.interrupts.Interrupted)
        acknowledge()
        sys.stderr.write(f"{prog}: interrupted ({signal_name(getattr(exc, 'signum', signal.SIGINT))})\n")
        return exit_status(exc)
    except MemoryError:
        sys.stderr.write(f"{prog}: failed: out of memory; try smaller sizes (see --help for the limits)\n")
        return 1
    except Exception as exc:  # noqa: BLE001 - last resort: one line instead of a traceback
        sys.stderr.write(f"{prog}: internal error: {type(exc).__name__}: {one_line(exc)} "
                         "(please report this with the command line)\n")
        return 1


if __name__ == "__main__":  # pragma: no cover
    raise SystemExit(main())
