"""``flapopt stage design``: PID + feed-forward synthesis for the two-axis rotation stage.

Usage::

    flapopt stage design [--axis {primary,secondary,both}] [--method {loopshape,convex}]
                         [--config FILE.toml] [--report FILE.html] [--json]

Bad configuration (a missing, non-regular, non-UTF-8 or non-TOML file, a duplicate key, NaN, an
unknown key, a value outside its range, an unknown motor/gear/drive name, impossible targets)
raises :class:`flapopt.errors.InputError`, which the CLI prints as one line with exit status 2.
The ``--report`` path is checked before the design runs and written whole or not at all (a
device such as ``/dev/stdout`` written through; :mod:`flapopt.outputs`). A numerical failure of
the design on allowed input, or a full disk, is a runtime fault: one line, exit status 1.
"""

from __future__ import annotations

import json
import math
import sys

import numpy as np

from flapopt.errors import ComputeError, InputError
from flapopt.outputs import check_output_target, write_text_output


def register(subparsers) -> None:
    p = subparsers.add_parser("stage", help="rotation-stage controller design (seed Ch. 3)")
    sub = p.add_subparsers(dest="stage_command", metavar="SUBCOMMAND")
    p.set_defaults(handler=_no_subcommand)
    d = sub.add_parser("design", help="design PID + feed-forward per axis and evaluate it",
                       description="Design PID + feed-forward per axis and evaluate it. Parameter names, "
                                   "units and ranges: docs/stage.md; a motor/gear/drive 'name' must be a "
                                   "catalogue part (RE 30, RE 65, ...) unless all its values are given.")
    d.add_argument("--axis", choices=("primary", "secondary", "both"), default="both",
                   help="which stage axis to design")
    d.add_argument("--method", choices=("loopshape", "convex"), default=None,
                   help="tuning method (default: each axis's design.method, loopshape)")
    d.add_argument("--config", metavar="FILE.toml", default=None, help="parameter overrides (TOML, UTF-8)")
    d.add_argument("--report", metavar="FILE.html", default=None,
                   help="write the HTML report (the directory must exist)")
    d.add_argument("--json", action="store_true", help="print the per-axis numbers as JSON")
    d.set_defaults(handler=run_design)


def _clean(obj):
    """JSON-safe copy: non-finite floats → strings, numpy scalars → Python."""
    if isinstance(obj, dict):
        return {k: _clean(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [_clean(v) for v in obj]
    if hasattr(obj, "item") and not isinstance(obj, str):
        obj = obj.item()
    if isinstance(obj, float) and not math.isfinite(obj):
        return str(obj)
    return obj


def _no_subcommand(args) -> int:
    raise InputError("a subcommand is required: design (flapopt stage design --help)")


def run_design(args) -> int:
    from flapopt.stage import params

    cfg = params.load_config(args.config, name="--config")  # every message names --config and the file
    if args.report is not None:
        check_output_target("--report", args.report)  # before the design runs: a typo costs nothing
    from flapopt.stage import evaluate, report  # the heavy imports only once the input is known good
    axes = ("primary", "secondary") if args.axis == "both" else (args.axis,)
    reports = []
    for name in axes:
        try:
            reports.append(evaluate.design_axis(cfg, name, args.method))
        except InputError as exc:
            raise InputError(f"{name} axis: {exc}") from exc
        except (np.linalg.LinAlgError, ArithmeticError, ValueError) as exc:  # allowed input, failed numerics
            raise ComputeError(f"{name} axis: the design failed numerically ({type(exc).__name__}: {exc})") from exc
    if args.report is not None:  # whole or not at all; a device or FIFO written through (flapopt.outputs)
        write_text_output("--report", args.report, report.render(reports))
    summary = {r.axis.name: r.summary() for r in reports}
    if args.json:
        sys.stdout.write(json.dumps(_clean(summary), indent=2, allow_nan=False) + "\n")
    else:
        for name, s in summary.items():
            status = "PASS" if s["pass"] else "FAIL: " + ", ".join(s["failed"])
            sys.stdout.write(
                f"{name:9s} {s['method']:9s} PM {s['phase_margin_deg']:.1f} deg  GM {s['gain_margin_db']:.1f} dB"
                f"  Ms {s['ms']:.2f}  Mt {s['mt']:.2f}  fc {s['crossover_hz']:.1f} Hz  "
                f"amp err {s['tracking_amplitude_error_pct']:+.2f} %  phase err "
                f"{s['tracking_phase_error_deg']:+.2f} deg  Ipk {s['peak_current_A']:.2f} A  {status}\n")
        if args.report:
            sys.stdout.write(f"report written to {args.report}\n")
    return 0
