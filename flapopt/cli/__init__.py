"""The ``flapopt`` command line.

Each subcommand lives in its own module under :mod:`flapopt.cli` and exposes
``register(subparsers)``; this file only discovers and dispatches them, so adding a
command never touches another command's code.

Exit status: 0 on success, 2 on bad input (one line on stderr), 1 on an internal failure.
"""

from __future__ import annotations

import argparse
import importlib
import pkgutil
import sys

from flapopt.errors import FlapoptRuntimeError, InputError


class _Parser(argparse.ArgumentParser):
    """argparse that reports bad arguments as one clear line and exit status 2."""

    def error(self, message: str) -> None:  # noqa: D401 - argparse API
        sys.stderr.write(f"flapopt: error: {message}\n")
        raise SystemExit(2)


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="flapopt", description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
    sub.required = True
    import flapopt.cli as commands

    for info in sorted(pkgutil.iter_modules(commands.__path__), key=lambda m: m.name):
        if info.name.startswith("_"):
            continue
        module = importlib.import_module(f"flapopt.cli.{info.name}")
        module.register(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return int(args.handler(args) or 0)
    except InputError as exc:
        sys.stderr.write(f"flapopt {args.command}: error: {exc}\n")
        return 2
    except FlapoptRuntimeError as exc:  # accepted input, but the physics or the solver said no
        sys.stderr.write(f"flapopt {args.command}: {exc.kind}: {exc}\n")
        return 1


if __name__ == "__main__":  # pragma: no cover
    raise SystemExit(main())
