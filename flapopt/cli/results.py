"""``flapopt results``: export a batch results store as CSV or JSON, or plot it.

Examples
--------
::

    flapopt results results/hover.sqlite                 # short table
    flapopt results results/hover.sqlite --csv hover.csv
    flapopt results results/hover.sqlite --json          # {"rows": [{"case": ..., "status": ...}, ...]}
    flapopt results results/hover.sqlite --plot objective --param omega1 --out p.png

Exit status 2 with one line on stderr on bad input: a store path that is missing, a folder
or not a flapopt store; a ``--csv`` / ``--out`` path in a missing folder or onto a folder;
an ``--out`` suffix that is not an image format; an unknown ``--param`` / ``--x`` /
``--y``; nothing to plot.  Files are written whole or not at all (temporary file, then
rename).
"""

from __future__ import annotations

import csv
import json
import os
import sys
from pathlib import Path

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


def _check_output(option: str, path: str) -> Path:
    """Refuse an output path onto a folder or into a missing folder, before any work."""
    out = Path(path)
    if out.is_dir():
        raise InputError(f"{option} {path!r} is a folder; give a file name")
    parent = out.parent
    if not parent.exists():
        raise InputError(f"{option} {path!r}: folder {str(parent)!r} does not exist")
    if not parent.is_dir():
        raise InputError(f"{option} {path!r}: {str(parent)!r} is a file, not a folder")
    return out


def _write_atomically(option: str, out: Path, write) -> None:
    """Call ``write(tmp_path)`` and rename the result onto ``out``: no half-written file is left."""
    tmp = out.with_name(f".{out.name}.{os.getpid()}.tmp{out.suffix}")
    try:
        write(tmp)
        os.replace(tmp, out)
    except OSError as exc:
        raise InputError(f"cannot write {option} {str(out)!r}: {exc.strerror or exc}") from exc
    finally:
        if tmp.exists():
            tmp.unlink()


_IMAGES = ("png", "pdf", "svg", "svgz", "eps", "ps", "jpg", "jpeg", "tif", "tiff", "webp")


def _image_formats() -> set[str]:
    """Image formats this matplotlib can save (not its raw pixel buffers or LaTeX pgf)."""
    from matplotlib.backend_bases import FigureCanvasBase

    return set(_IMAGES) & set(FigureCanvasBase.get_supported_filetypes())


def run(args) -> int:
    """Handle ``flapopt results``; return the exit status."""
    from flapopt.batch.store import ROW_FIELDS, ResultsStore, flatten_row

    csv_out = _check_output("--csv", args.csv) if args.csv else None
    if args.plot:
        if not args.out:
            raise InputError("--plot needs --out FILE.png")
        out = _check_output("--out", args.out)
        formats = _image_formats()
        if out.suffix.lower().lstrip(".") not in formats:
            raise InputError(f"--out {args.out!r} must end in an image format: {', '.join(sorted(formats))}")
        if args.plot == "objective" and not args.param:
            raise InputError("--plot objective needs --param NAME")
        if args.plot == "pareto" and not (args.x_key and args.y_key):
            raise InputError("--plot pareto needs --x and --y (objective or outputs.NAME)")
    with ResultsStore(args.store, readonly=True) as db:
        rows = db.rows(with_x=args.with_x or bool(args.plot), status=args.status)
    if args.plot:
        return _plot(args, rows)
    if csv_out is not None:
        flat = [flatten_row(r) for r in rows]
        fields: list[str] = [] if flat else [f for f in ROW_FIELDS if f not in ("params", "outputs", "fixed", "x")]
        for r in flat:
            fields.extend(k for k in r if k not in fields)

        def write(tmp: Path) -> None:
            with open(tmp, "w", newline="", encoding="utf-8") as fh:
                writer = csv.DictWriter(fh, fieldnames=fields)
                writer.writeheader()
                writer.writerows(flat)

        _write_atomically("--csv", csv_out, write)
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
    if not rows:
        which = f" with status {args.status!r}" if args.status else ""
        raise InputError(f"nothing to plot: store {args.store!r} has no cases{which}")
    import matplotlib

    matplotlib.use("Agg")
    from flapopt.plotting import batch as plots

    def option(name: str, value):  # put the option's name in front of the plot's message
        try:
            return plots.check_param(rows, value) if name == "--param" else plots.check_key(rows, value)
        except InputError as exc:
            raise InputError(f"{name}: {exc}") from None

    if args.plot == "objective":
        option("--param", args.param)
        ax = plots.plot_objective_vs(rows, args.param)
    elif args.plot == "pareto":
        option("--x", args.x_key)
        option("--y", args.y_key)
        ax = plots.plot_pareto(rows, args.x_key, args.y_key)
    else:
        if args.param:
            option("--param", args.param)
        ax = plots.plot_multistart(rows, group_by=args.param)
    out = Path(args.out)
    _write_atomically("--out", out, lambda tmp: ax.figure.savefig(tmp, dpi=120, bbox_inches="tight",
                                                                  format=out.suffix.lower().lstrip(".")))
    sys.stderr.write(f"wrote {args.out}\n")
    return 0
