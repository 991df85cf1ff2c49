"""``flapopt results``: export a batch results store as CSV or JSON, or plot it.

Examples
--------
::

    flapopt results results/hover.sqlite                 # short table
    flapopt results results/hover.sqlite --csv hover.csv
    flapopt results results/hover.sqlite --json          # {"rows": [{"case": ..., "status": ...}, ...]}
    flapopt results results/hover.sqlite --plot objective --param omega1 --out p.png
"""

from __future__ import annotations

import csv
import json
import os
import sys

from flapopt.errors import InputError

_PLOTS = ("objective", "pareto", "multistart")


def register(subparsers) -> None:
    """Add the ``results`` subcommand to the ``flapopt`` parser."""
    p = subparsers.add_parser("results", help="export or plot a batch results store",
                              description=__doc__.splitlines()[0])
    p.add_argument("store", metavar="STORE.sqlite", help="results store written by `flapopt batch`")
    p.add_argument("--csv", metavar="FILE", help="write the rows as CSV (params.* / outputs.* columns)")
    p.add_argument("--json", action="store_true", help='print {"rows": [...]} as JSON on stdout')
    p.add_argument("--with-x", action="store_true", help="include the solution vectors in --json / --csv")
    p.add_argument("--status", help="only rows with this status")
    p.add_argument("--plot", choices=_PLOTS, help="plot: objective vs --param, Pareto front of --x/--y, "
                   "or the distribution of multi-start optima")
    p.add_argument("--param", help="sweep parameter for --plot objective / multistart")
    p.add_argument("--x", dest="x_key", help="first objective for --plot pareto (objective, outputs.NAME)")
    p.add_argument("--y", dest="y_key", help="second objective for --plot pareto")
    p.add_argument("--out", metavar="FILE.png", help="where to save the plot")
    p.set_defaults(handler=run)


def run(args) -> int:
    """Handle ``flapopt results``; return the exit status."""
    from flapopt.batch.store import ResultsStore, flatten_row

    with ResultsStore(args.store, readonly=True) as db:
        rows = db.rows(with_x=args.with_x or bool(args.plot), status=args.status)
    if args.plot:
        return _plot(args, rows)
    if args.csv:
        flat = [flatten_row(r) for r in rows]
        fields: list[str] = []
        for r in flat:
            fields.extend(k for k in r if k not in fields)
        with open(args.csv, "w", newline="", encoding="utf-8") as fh:
            writer = csv.DictWriter(fh, fieldnames=fields)
            writer.writeheader()
            writer.writerows(flat)
        if not args.json:
            sys.stderr.write(f"wrote {len(flat)} rows to {args.csv}\n")
    try:
        if args.json:
            json.dump({"rows": rows}, sys.stdout)
            sys.stdout.write("\n")
        elif not args.csv:
            _table(rows)
        sys.stdout.flush()
    except BrokenPipeError:  # `flapopt results s.sqlite | head`: stop quietly
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
    return 0


def _table(rows: list[dict]) -> None:
    print(f"{'case':<20}  {'status':<28}  {'objective':>14}  {'iter':>5}  params")
    for r in rows:
        obj = "-" if r["objective"] is None else f"{r['objective']:.8g}"
        it = "-" if r["iterations"] is None else str(r["iterations"])
        print(f"{r['case']:<20}  {r['status'][:28]:<28}  {obj:>14}  {it:>5}  "
              f"{json.dumps(r['params'])} start={r['start']}")
    print(f"{len(rows)} rows, {sum(not r['success'] for r in rows)} failed")


def _plot(args, rows: list[dict]) -> int:
    if not args.out:
        raise InputError("--plot needs --out FILE.png")
    import matplotlib

    matplotlib.use("Agg")
    from flapopt.plotting import batch as plots

    if args.plot == "objective":
        if not args.param:
            raise InputError("--plot objective needs --param NAME")
        ax = plots.plot_objective_vs(rows, args.param)
    elif args.plot == "pareto":
        if not (args.x_key and args.y_key):
            raise InputError("--plot pareto needs --x and --y (objective or outputs.NAME)")
        ax = plots.plot_pareto(rows, args.x_key, args.y_key)
    else:
        ax = plots.plot_multistart(rows, group_by=args.param)
    ax.figure.savefig(args.out, dpi=120, bbox_inches="tight")
    sys.stderr.write(f"wrote {args.out}\n")
    return 0
