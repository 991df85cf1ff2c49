"""``flapopt reproduce``: run the seed reproductions and write results/reproduction/.

    flapopt reproduce [--only NAME[,NAME...]] [--fast] [--out DIR] [--no-figures] [--json] [--list]
                      [--progress | --no-progress] [--workers N]

Writes ``REPRODUCTION.md`` (one table, a row per seed claim), ``reproduction.json`` and the
figures. ``--json`` prints the table rows as JSON on stdout (progress bars only ever go to stderr, and
only when stderr is a terminal, ``--progress`` or ``FLAPOPT_PROGRESS=1``). The report is written
at the start and after every study: a run interrupted or killed at any point leaves a
``REPRODUCTION.md`` that marks the studies not finished. The studies run ``--workers`` at a time
in forked processes (default: the machine's cores), the long ones first; the rows do not depend on it.
Exit status 0 when every selected study ran (``skipped`` studies, e.g. a module not yet in the
tree, do not fail the run), 1 when one failed, 2 on bad input. ``--out`` is created (with its
parents) and checked for writing before any study runs: a file, a path under a file or a
read-only directory is refused in one line with exit status 2. ``--list`` (with ``--json``: as JSON)
takes no other option: ``--only``, ``--fast``, ``--out`` or ``--no-figures`` with it are refused.
"""

from __future__ import annotations

import argparse
import json
import math
import pathlib

from flapopt.cli._script import figures_flag
from flapopt.errors import InputError, check_output_dir, naming_path

DEFAULT_OUT = "results/reproduction"


def register(sub) -> None:
    p = sub.add_parser("reproduce", help="reproduce the seed's results and write results/reproduction/",
                       description=__doc__.splitlines()[0])
    p.add_argument("--only", action="append", default=None, metavar="NAME",
                   help="run only these studies (repeat or comma-separate); see --list")
    p.add_argument("--fast", action="store_true", help="coarse CI variants of every study")
    p.add_argument("--out", default=None,
                   help="output directory, created if missing; must be writable (default results/reproduction)")
    figures_flag(p, "skip the figures", aliases=("--no-plots",))
    p.add_argument("--json", action="store_true", help="print the table as JSON")
    p.add_argument("--list", action="store_true", help="list the studies and exit")
    p.add_argument("--progress", action=argparse.BooleanOptionalAction, default=None,
                   help="progress bars on stderr (default: only when stderr is a terminal; FLAPOPT_PROGRESS=1/0 "
                        "forces them on/off)")
    p.add_argument("--workers", type=int, default=None,
                   help="studies run at a time, each in its own process (default: the machine's cores, "
                        "FLAPOPT_WORKERS; 1: one after the other); the results do not depend on it")
    p.set_defaults(handler=run)


def _names(only) -> list[str]:
    from flapopt.studies.reproduce import STUDIES

    if not only:
        return list(STUDIES)
    names = [n.strip() for item in only for n in item.split(",") if n.strip()]
    bad = [n for n in names if n not in STUDIES]
    if bad or not names:
        raise InputError(f"--only must name studies among {', '.join(STUDIES)}; got {', '.join(bad) or 'nothing'}")
    return list(dict.fromkeys(names))


def _json_safe(obj):
    """``obj`` with every non-finite float (and numpy scalar of one) replaced by ``None``."""
    if isinstance(obj, dict):
        return {k: _json_safe(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [_json_safe(v) for v in obj]
    if hasattr(obj, "item") and not isinstance(obj, str):
        obj = obj.item()
    if isinstance(obj, float) and not math.isfinite(obj):
        return None
    return obj


def run(args: argparse.Namespace) -> int:
    from flapopt.studies.reproduce import STUDIES, Context, run_studies, table, write_report

    if args.list:  # options that would do nothing with --list are refused, not silently dropped
        idle = [o for o, given in (("--only", args.only), ("--fast", args.fast), ("--out", args.out is not None),
                                   ("--no-figures", args.no_figures), ("--workers", args.workers is not None),
                                   ("--progress", args.progress is not None)) if given]
        if idle:
            raise InputError(f"--list only lists the studies; {', '.join(idle)} would do nothing with it")
        if args.json:
            print(json.dumps([{"name": k, "title": title} for k, (title, _) in STUDIES.items()], indent=1))
        else:
            for k, (title, _) in STUDIES.items():
                print(f"{k:18s} {title}")
        return 0
    names = _names(args.only)
    if args.workers is not None and not 1 <= args.workers <= 64:
        raise InputError(f"--workers must be an integer in 1..64, got {args.workers}")
    if args.out is None:
        args.out = DEFAULT_OUT
    if not args.out.strip():
        raise InputError("--out must name a directory, got an empty string")
    out = check_output_dir("--out", pathlib.Path(args.out))  # before any study runs: a typo costs nothing
    ctx = Context(fast=args.fast, out=out, figures=not args.no_figures)
    with naming_path(out):  # a full disk while writing the report: one line naming --out, exit 1
        results = run_studies(names, ctx, progress=args.progress, workers=args.workers, report=True)
        md = write_report(results, ctx)
    if args.json:  # strict JSON: a value a study could not compute is null (the table's "n/a"), never NaN
        print(json.dumps(_json_safe(table(results)), indent=1, default=float, allow_nan=False))
    else:
        for r in results:
            print(f"{r.name:18s} {r.status:8s} {r.seconds:7.1f} s  {len(r.rows)} rows  {r.message}")
        print(f"wrote {md}")
    return 1 if any(r.status == "failed" for r in results) else 0
