"""``flapopt batch``: run a batch spec into a results store (or describe it with ``--dry-run``).

Examples
--------
::

    flapopt batch problems/hover_multistart.toml --store results/hover.sqlite
    flapopt batch spec.toml --store s.sqlite --dask-local 4
    flapopt batch spec.toml --store s.sqlite --scheduler tcp://10.0.0.5:8786
    flapopt batch spec.toml --dry-run --json

Exit status: 0 when the batch ran (failed cases are results, counted in the summary); 2 on
bad input (spec, option, store path, a size above a limit), with one line on stderr; 1 when
the run had to stop (store removed, replaced or full, dispatch fault, a problem script that
fails to import), also with one line: the cases stored before are kept and a rerun resumes;
130 / 143 / 129 after Ctrl-C / SIGTERM / SIGHUP, with one line counting the results kept.
"""

from __future__ import annotations

import json
import signal
import sys

from flapopt.errors import InputError
from flapopt.interrupts import acknowledge, exit_status, handle_termination, signal_name


def register(subparsers) -> None:
    """Add the ``batch`` subcommand to the ``flapopt`` parser."""
    p = subparsers.add_parser("batch", help="run a batch of optimisations from a TOML spec",
                              description=__doc__.splitlines()[0])
    p.add_argument("spec", metavar="SPEC.toml", help="batch specification (see docs/batch.md)")
    p.add_argument("--store", metavar="STORE.sqlite", help="SQLite results store (created; resumed if it exists)")
    where = p.add_mutually_exclusive_group()
    where.add_argument("--workers", type=int, metavar="N", help="local worker processes (default: CPU count)")
    where.add_argument("--dask-local", type=int, metavar="N", help="run on an embedded Dask LocalCluster of N workers")
    where.add_argument("--scheduler", metavar="ADDRESS", help="run on an existing Dask scheduler (tcp://host:8786)")
    p.add_argument("--time-limit-s", type=float, metavar="S",
                   help="wall-clock limit per solve, finite, > 0 (worker is killed; default: [run] time_limit_s, "
                        "else the problem's default_time_limit_s, else 3600)")
    p.add_argument("--retries", type=int, metavar="K", help="retries of a case whose worker died (default 2)")
    p.add_argument("--max-cases", type=int, metavar="N", help="run at most N pending cases (resume later)")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.add_argument("--dry-run", action="store_true", help="expand and validate the spec, solve nothing")
    p.add_argument("--json", action="store_true", help="print the plan / summary as JSON on stdout")
    p.set_defaults(handler=run)


def run(args) -> int:
    """Handle ``flapopt batch``; return the exit status."""
    with handle_termination():  # SIGTERM / SIGHUP raise like Ctrl-C (run_batch holds them while it writes)
        try:
            return _run(args)
        except KeyboardInterrupt as exc:  # BatchInterrupted says what was kept; otherwise nothing ran
            acknowledge()  # reported here, in one line: the boundary in flapopt.cli must not report it again
            name = signal_name(getattr(exc, "signum", signal.SIGINT))
            text = str(exc) if hasattr(exc, "kept") else f"interrupted ({name}) before any case ran; nothing written"
            sys.stderr.write(f"flapopt batch: {text}\n")
            return exit_status(exc)


def _run(args) -> int:
    from flapopt.batch.runner import BatchFault, format_summary, plan, run_batch
    from flapopt.batch.spec import load_spec
    from flapopt.batch.store import StoreError

    spec = load_spec(args.spec)
    options = {"workers": args.workers, "dask_local": args.dask_local, "scheduler": args.scheduler,
               "time_limit_s": args.time_limit_s, "retries": args.retries, "max_cases": args.max_cases}
    if args.dry_run:
        try:
            info = plan(spec, args.store, **options)
        except StoreError as exc:  # a damaged or locked store is a runtime condition (exit 1), not bad input
            sys.stderr.write(f"flapopt batch: error: {' '.join(str(exc).split())}\n")
            return 1
        if args.json:
            print(json.dumps(info))
        else:
            leased = f", {info['leased']} leased by other runners" if info["leased"] else ""
            print(f"{info['cases']} cases ({info['points']} sweep points x {info['starts']} starts) "
                  f"of {info['problem']}; {info['done']} already stored, {info['pending']} pending{leased}; "
                  f"time limit {info['time_limit_s']:g} s per solve ({info['time_limit_source']})")
        return 0
    if not args.store:
        raise InputError("--store STORE.sqlite is required (or use --dry-run)")
    try:
        summary = run_batch(spec, args.store, progress=not args.no_progress, **options)
    except (StoreError, BatchFault) as exc:  # the run had to stop: a runtime fault, not bad input
        sys.stderr.write(f"flapopt batch: error: {' '.join(str(exc).split())}\n")
        return 1
    _record_provenance(args.store)
    if args.json:
        print(json.dumps({"store": args.store, **summary.to_dict()}))
    else:
        print(format_summary(summary, args.store))
    return 0


def _record_provenance(store: str) -> None:
    """Keep this run's provenance in the store's meta table (shown by ``flapopt results``); a store that
    cannot take it now (locked, disk full) keeps its results: one warning line, the run still succeeded."""
    from flapopt.batch.store import ResultsStore, StoreError
    from flapopt.provenance import provenance

    try:
        with ResultsStore(store) as db:
            db.record_run(provenance())
    except (StoreError, OSError) as exc:
        reason = " ".join(str(exc).split())
        sys.stderr.write(f"flapopt batch: warning: the run's provenance was not recorded: {reason}\n")
