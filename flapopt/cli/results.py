"""``flapopt results``: export a batch results store as CSV or JSON, plot it, or salvage a damaged one.

Examples
--------
::

    flapopt results results/hover.sqlite                 # short table
    flapopt results results/hover.sqlite --csv hover.csv
    flapopt results results/hover.sqlite --csv /dev/stdout | head
    flapopt results results/hover.sqlite --json          # {"rows": [{"case": ..., "status": ...}, ...]}
    flapopt results results/hover.sqlite --plot objective --param omega1 --out p.png
    flapopt results damaged.sqlite --salvage saved.sqlite  # every readable row into a new store

Exit status 2 with one line on stderr on bad input: a store path that is missing, a folder
or not a flapopt store; a ``--csv`` / ``--out`` / ``--salvage`` path that is empty, in a
missing folder or onto a folder; a ``--salvage`` file that exists; an ``--out`` suffix that
is not an image format; an unknown ``--param`` / ``--x`` / ``--y``; nothing to plot; an
option that does nothing in this combination (``--out``, ``--param``, ``--x``, ``--y``
without ``--plot``; ``--with-x`` without ``--json`` / ``--csv``; ``--plot`` with ``--csv`` /
``--json``; ``--salvage`` with any other option).  Exit status 1 with one line when the
store is damaged (what is damaged, how many results can still be read), locked by another
process (which one), or an output cannot be written (disk full: the path).  Files are
written whole or not at all (temporary file, then rename); a character device, FIFO or
symlink to one (``/dev/stdout``) is written through, never replaced (:mod:`flapopt.outputs`).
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
    p = subparsers.add_parser("results", help="export, plot or salvage a batch results store",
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
    p.add_argument("--out", metavar="FILE.png", help="where to save the plot (with --plot)")
    p.add_argument("--salvage", metavar="NEW.sqlite",
                   help="copy every row that can still be read (also from a damaged store) into a new store, "
                        "which a batch can resume into")
    p.set_defaults(handler=run)


def _check_output(option: str, path: str) -> Path:
    """Refuse an output path that cannot be written, before any work (:func:`flapopt.outputs.check_output_target`)."""
    from flapopt.outputs import check_output_target

    if path and Path(path).is_dir():  # the wording `flapopt results` has always used
        raise InputError(f"{option} {path!r} is a folder; give a file name")
    return check_output_target(option, path)


def _refuse_idle_options(args) -> None:
    """Options that would do nothing in this combination are refused, not silently ignored."""
    given = {"--csv": args.csv is not None, "--json": args.json, "--with-x": args.with_x,
             "--status": args.status is not None, "--plot": args.plot is not None, "--param": args.param is not None,
             "--x": args.x_key is not None, "--y": args.y_key is not None, "--out": args.out is not None}
    if args.salvage is not None:
        others = [name for name, on in given.items() if on]
        if others:
            raise InputError(f"--salvage copies the whole store into a new one; it takes no other option "
                             f"(got {', '.join(others)}); export from the new store afterwards")
        return
    if not args.plot:
        idle = [name for name in ("--out", "--param", "--x", "--y") if given[name]]
        if idle:
            verb = "applies" if len(idle) == 1 else "apply"
            raise InputError(f"{', '.join(idle)} {verb} only with --plot (objective, pareto or multistart); "
                             f"add --plot or drop {', '.join(idle)}")
    elif given["--csv"] or given["--json"]:
        raise InputError("--plot cannot be combined with --csv / --json: run the export and the plot separately")
    if args.with_x and not (given["--csv"] or given["--json"]):
        raise InputError("--with-x adds the solution vectors to --json / --csv output; add one of them")


_IMAGES = ("png", "pdf", "svg", "svgz", "eps", "ps", "jpg", "jpeg", "tif", "tiff", "webp")


def _image_formats() -> set[str]:
    """Image formats this matplotlib can save (not its raw pixel buffers or LaTeX pgf)."""
    from matplotlib.backend_bases import FigureCanvasBase

    return set(_IMAGES) & set(FigureCanvasBase.get_supported_filetypes())


def run(args) -> int:
    """Handle ``flapopt results``; return the exit status."""
    from flapopt.batch.store import StoreError

    _refuse_idle_options(args)
    try:
        if args.salvage is not None:
            return _salvage(args)
        return _export(args)
    except StoreError as exc:  # damaged or locked: a runtime condition, not bad input
        sys.stderr.write(f"flapopt results: error: {' '.join(str(exc).split())}\n")
        return 1


def _export(args) -> int:
    from flapopt.batch.store import ROW_FIELDS, ResultsStore, flatten_row
    from flapopt.outputs import write_output

    csv_out = _check_output("--csv", args.csv) if args.csv is not None else None
    if args.plot:
        if args.out is None:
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
        prov = db.provenance() if not args.plot else None
    if args.plot:
        return _plot(args, rows)
    if csv_out is not None:
        flat = [flatten_row(r) for r in rows]
        fields: list[str] = [] if flat else [f for f in ROW_FIELDS if f not in ("params", "outputs", "fixed", "x")]
        for r in flat:
            fields.extend(k for k in r if k not in fields)

        def write(target: Path) -> None:
            with open(target, "w", newline="", encoding="utf-8") as fh:
                writer = csv.DictWriter(fh, fieldnames=fields)
                writer.writeheader()
                writer.writerows(flat)

        write_output("--csv", csv_out, write)
        if not args.json:
            sys.stderr.write(f"wrote {len(flat)} rows to {args.csv}\n")
    try:
        if args.json:
            json.dump({"provenance": prov, "rows": rows}, sys.stdout)
            sys.stdout.write("\n")
        elif args.csv is None:
            print(provenance_line(prov))
            _table(rows)
        sys.stdout.flush()
    except BrokenPipeError:  # `flapopt results s.sqlite | head`: stop quietly
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
    return 0


def _salvage(args) -> int:
    """``--salvage NEW``: every readable row into a new store; exit 0 if any was recovered."""
    from flapopt.batch import integrity, salvage
    from flapopt.batch.store import StoreError, check_store_path

    out = _check_output("--salvage", args.salvage)
    if os.path.lexists(out):
        raise InputError(f"--salvage {args.salvage!r} exists; give a new file name (a salvage never overwrites)")
    store = Path(args.store).absolute()
    check_store_path(store)
    if not store.is_file():
        raise InputError(f"results store {args.store!r} does not exist")
    if out.absolute() == store:
        raise InputError(f"--salvage {args.salvage!r} is the store itself; give a new file name")
    problem, use_wal, kind = integrity.diagnose(store)
    if kind == "foreign" and problem is None:
        raise InputError(f"{args.store!r} is not a flapopt results store; there is nothing to salvage")
    state = f"the store is damaged: {problem}" if problem else "the store is intact"
    try:
        n = salvage.salvage(store, out, use_wal=use_wal)
    except StoreError as exc:  # writing the new store failed (disk full): name the file the user gave
        raise StoreError(f"cannot write --salvage {args.salvage!r}: {exc}", exc.kind) from exc
    if n == 0:
        sys.stderr.write(f"flapopt results: error: no result could be read from {args.store!r} ({state}); "
                         f"nothing was written\n")
        return 1
    sys.stderr.write(f"flapopt results: salvaged {n} result(s) from {args.store!r} into {args.salvage!r} "
                     f"({' '.join(state.split())}); resume a batch into the new store to run the rest\n")
    return 0


def _describe(p: dict) -> str:
    commit = ""
    if p.get("git_commit"):
        commit = f" (commit {p['git_commit'][:12]}{', modified' if p.get('git_dirty') else ''})"
    return (f"flapopt {p.get('flapopt')}{commit}, CasADi {p.get('casadi')}, Ipopt {p.get('ipopt')}, "
            f"{p.get('cpu_count')} CPUs: `{' '.join(p.get('command') or [])}` {p.get('start_time')}")


def provenance_line(prov: dict) -> str:
    """One line saying where a store's results came from: its creation, then its last run."""
    created, runs = prov.get("created"), prov.get("runs") or []
    if created is None and not runs:
        return "provenance: not recorded (a store written before flapopt recorded it)"
    text = f"provenance: created by {_describe(created)}" if created else "provenance: creation not recorded"
    if runs:
        last = runs[-1]
        same = created and all(last.get(k) == created.get(k) for k in ("flapopt", "git_commit", "casadi", "ipopt"))
        who = f"`{' '.join(last.get('command') or [])}` {last.get('start_time')}" if same else _describe(last)
        text += f"; {len(runs)} run(s), the last {who} to {last.get('end_time')}"
    return text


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
    from flapopt.outputs import write_output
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
    fmt = Path(args.out).suffix.lower().lstrip(".")
    write_output("--out", args.out, lambda target: ax.figure.savefig(target, dpi=120, bbox_inches="tight", format=fmt))
    sys.stderr.write(f"wrote {args.out}\n")
    return 0
