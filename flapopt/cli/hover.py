"""``flapopt hover --wing FILE``: the hover optimisation of the seed's Table 5.2 for any wing definition.

    flapopt hover --wing my-wing.toml [--json] [--starts 20] [--modes 1] [--as-built] [--out DIR] [--no-figures]

The seed's problem (Eq. 5.16–5.19, :mod:`flapopt.design.hover`) for the wing and flier of a definition
file (``docs/wings.md``): harmonic kinematics and ω₁ for minimum RMS power at lift = weight, the wing's own
FE mode shapes (``--modes``), every mode's frequency scaled with ω₁ (ω ∝ √E). ``--as-built`` holds the
frequencies at the file's own FE values (its materials as given) and optimises the kinematics only. The
library calls are those of ``problems/hover_power.py`` (:func:`flapopt.design.hover_search.global_search`,
:func:`flapopt.design.hover.summarise`, the rigid-wing optimum for comparison) and the JSON summary has
its keys. Writes ``summary.json`` and ``solution.json`` into ``--out`` (default
``results/hover/<wing name>``, one folder per variant: ``-as-built``, ``-<objective>``, ``-<N>-modes``
appended; a rerun replaces its own files there), and, unless ``--no-figures``, the trajectories,
Fig. 5.4–5.6 and the ω₁ sweeps.

The summary names ω₁/2π the optimum asks for ``natural_frequency_required_hz`` (also
``natural_frequency_hz``, the key of problems/hover_power.py) and the wing's own first FE frequency
``natural_frequency_as_built_hz``; with ``--as-built`` the two are equal.

ω₁ bounds default to f/25 … 20 f (f the flier's flapping frequency): 1 … 500 Hz for the hawkmoth's 25 Hz,
the seed's Eq. 5.19 with its 0 Hz replaced as in :class:`~flapopt.design.hover.HoverSpec`. Bad files and
options exit with status 2 and one line, before any solve; no file is written then. A run that fails
or is interrupted later removes what it wrote (and the ``--out`` folder, if it created it).
"""

from __future__ import annotations

import argparse
import json
import math
import pathlib

import numpy as np

from flapopt.cli._script import (
    check_intervals_value,
    figures_flag,
    load_wing_file,
    output_directory,
    remove_stale,
    removed_on_error,
    variant_folder,
    with_provenance,
    write_text,
)
from flapopt.errors import ComputeError, InputError, check_finite_result, check_int_range

STARTS_RANGE = (1, 1000)
DEGREE_RANGE = (1, 9)
MODES_RANGE = (1, 12)
OBJECTIVES = ("rms", "mean_positive", "peak")
"""= flapopt.design.hover.OBJECTIVES, kept literal so that ``flapopt --help`` imports no CasADi (a test keeps
the two equal)."""


def register(sub) -> None:
    p = sub.add_parser("hover", help="hover at minimum power (seed Table 5.2) for a wing definition file",
                       description=__doc__.splitlines()[0])
    p.add_argument("--wing", metavar="FILE", required=True, help="wing definition (TOML, docs/wings.md)")
    p.add_argument("--starts", type=int, default=20,
                   help="at most this many omega_1-free solves of the global search (1..1000); it stops early, "
                   "once 3 converged, Floquet-stable solves reach the same best objective (within 1e-6 relative)")
    p.add_argument("--seed", type=int, default=0, help="seed of the random starts (>= 0)")
    p.add_argument("--intervals", type=int, default=40, help="collocation intervals (2..2000)")
    p.add_argument("--degree", type=int, default=3, help="Radau collocation degree (1..9)")
    p.add_argument("--objective", default="rms", choices=OBJECTIVES,
                   help="power to minimise: RMS, mean positive or peak (seed Eq. 5.2-5.6)")
    p.add_argument("--modes", type=int, default=1, help="FE modes of the wing in the dynamics (1..12)")
    p.add_argument("--mesh-size-mm", type=float, default=None,
                   help="FE element size (mm); default min(span, max chord)/12")
    p.add_argument("--as-built", action="store_true",
                   help="hold the natural frequencies at the file's own FE values; optimise the kinematics only")
    p.add_argument("--natural-frequency-bounds-hz", type=float, nargs=2, metavar=("LO", "HI"), default=None,
                   help="bounds of omega_1/2pi (default f/25 and 20 f)")
    p.add_argument("--workers", type=int, default=1, help="worker processes of the global search (1..64)")
    p.add_argument("--out", default=None,
                   help="output directory (default: results/hover/<wing name>, with -as-built, -<objective> or "
                        "-<N>-modes appended for those variants, so that none overwrites another's results)")
    figures_flag(p, "skip trajectories.csv, Fig. 5.4-5.6 and the omega_1 sweeps", aliases=())
    p.add_argument("--figures", action="store_false", dest="no_figures", help=argparse.SUPPRESS)  # the old opt-in
    p.add_argument("--json", action="store_true", help="print the summary as JSON")
    p.set_defaults(handler=run)


def _validate(args: argparse.Namespace) -> None:
    check_int_range("--starts", args.starts, *STARTS_RANGE)
    if args.seed < 0:
        raise InputError(f"--seed must be >= 0, got {args.seed}")
    check_intervals_value("--intervals", args.intervals)  # the scripts' one check (flapopt.cli._script)
    check_int_range("--degree", args.degree, *DEGREE_RANGE)
    check_int_range("--modes", args.modes, *MODES_RANGE)
    check_int_range("--workers", args.workers, 1, 64)
    if args.mesh_size_mm is not None and not (math.isfinite(args.mesh_size_mm) and args.mesh_size_mm > 0):
        raise InputError(f"--mesh-size-mm must be a finite number > 0, got {args.mesh_size_mm!r}")
    b = args.natural_frequency_bounds_hz
    if b is not None:
        if args.as_built:
            raise InputError("--natural-frequency-bounds-hz bounds an optimised omega_1; --as-built holds it")
        if not (all(math.isfinite(v) for v in b) and 0 < b[0] < b[1] < 1e5):
            raise InputError(f"--natural-frequency-bounds-hz must satisfy 0 < LO < HI < 1e5, got {b}")


OWN_OUTPUTS = ("summary.json", "solution.json", "trajectories.csv", "sweep.json", "fig5_*.png")
"""What ``flapopt hover`` writes into its folder: a rerun replaces these (and only these)."""


def default_out(wing_name: str, args: argparse.Namespace) -> str:
    """``results/hover/<wing name>`` for the default variant; ``-as-built``, ``-<objective>`` and
    ``-<N>-modes`` appended for the others (one folder per variant, never shared)."""
    return variant_folder(f"results/hover/{wing_name}", as_built=bool(args.as_built),
                          objective=None if args.objective == "rms" else args.objective,
                          modes=None if args.modes == 1 else f"{args.modes}-modes")


def run(args: argparse.Namespace) -> int:
    _validate(args)
    defn = load_wing_file("--wing", args.wing)
    with removed_on_error():  # a failed or interrupted run leaves no folder or file behind
        return _run(args, defn)


def _run(args: argparse.Namespace, defn) -> int:
    from flapopt.design.declarations import natural_frequency_bounds_hz
    from flapopt.design.hover import HoverProblem, HoverSpec, summarise

    f = defn.flier.frequency
    lo, hi = args.natural_frequency_bounds_hz or natural_frequency_bounds_hz(f)
    from flapopt.design.hover_search import global_search, search_report
    from flapopt.fem.wing_modes import check_mesh_size, wing_insect

    h = None if args.mesh_size_mm is None else args.mesh_size_mm * 1e-3
    check_mesh_size(defn, h, "--mesh-size-mm")  # element count and thin plate, before any FE work
    if args.out is not None and not args.out.strip():
        raise InputError("--out: an empty value was given; name an output folder (default results/hover/<wing name>)")
    out = output_directory(args.out or default_out(defn.name, args))  # before any solve
    try:
        insect = wing_insect(defn, n_modes=args.modes, mesh_size=h)
    except InputError as exc:
        raise InputError(f"--modes / --mesh-size-mm: {exc}") from None
    spec = HoverSpec(objective=args.objective, optimise_natural_frequency=not args.as_built,
                     natural_frequency_bounds_hz=(lo, hi))
    elastic = HoverProblem(insect, spec, intervals=args.intervals, degree=args.degree,
                           ipopt_options={"ipopt.max_iter": 150})
    search = global_search(elastic, starts=args.starts, seed=args.seed, workers=args.workers,
                           grid_hz=np.geomspace(min(hi, 20.0 * f), max(lo, 0.8 * f), 12))
    best = search.best
    extra = []
    if args.as_built:  # no ω₁ continuation to follow: add the seed's start kinematics to the random ones
        for pitch in (45.0, 60.0):
            s = elastic.solve(elastic.start(pitch_amplitude=math.radians(pitch)))
            extra.append(s)
            if s.converged and s.stable and (best is None or s.objective < best.objective):
                best = s
    if best is None:  # say why: an infeasible lift constraint is not cured by more --starts
        raise ComputeError(f"no stable hover optimum found for {defn.name!r} in {search.starts} starts: "
                           f"{search.diagnosis()}")
    summary = summarise(elastic, best)
    rigid = HoverProblem(insect, HoverSpec(elastic=False, objective=args.objective), intervals=args.intervals,
                         degree=args.degree)
    rig = rigid.solve({k: best.variables[k] for k in rigid.variable_names})
    rig_summary = summarise(rigid, rig)
    summary.update({
        "wing": defn.name,
        "wing_file": str(args.wing),
        "as_built": bool(args.as_built),
        "n_modes": insect.wing.modes.n_modes,
        "natural_frequencies_hz": (elastic.wing_at(best).modes.natural_frequency_hz).tolist(),
        # ω₁/2π the optimum asks for (optimised, or held at the as-built value with --as-built) beside the
        # wing's own as built (its file's materials): a stiffer or softer wing is needed when they differ
        "natural_frequency_required_hz": summary["natural_frequency_hz"],
        "natural_frequency_as_built_hz": float(insect.wing.modes.natural_frequency_hz[0]),
        "wing_mass_kg": insect.wing.mass.mass,
        "body_mass_kg": insect.body_mass,
        "natural_frequency_bounds_hz": [lo, hi],
        **search_report(search, elastic, rig_summary, summary["power_rms_W"]),
        "intervals": args.intervals, "degree": args.degree, "objective_kind": args.objective,
    })
    if not args.no_figures:
        summary["figures"] = _figures(out, elastic, best, summary, args.as_built)
    check_finite_result("the hover summary", {k: v for k, v in summary.items() if k in (
        "power_rms_W", "power_rms_rigid_W", "compliance_ratio", "lift_to_weight")})
    with_provenance(summary)  # versions, commit, command line, times
    text = json.dumps(summary, indent=2, default=float)
    write_text(out / "summary.json", text)  # each whole or not at all (flapopt.outputs)
    write_text(out / "solution.json", best.to_json())
    written = {"summary.json", "solution.json", *summary.get("figures", [])}
    if summary.get("figures"):
        written |= {"trajectories.csv", "sweep.json"}
    remove_stale(out, OWN_OUTPUTS, written)  # a rerun replaces its own results (no stale figures)
    if args.json:
        print(text)
    else:
        keys = ("status", "success", "roll_amplitude_deg", "pitch_amplitude_deg", "pitch_phase_rad",
                "deviation_amplitude_deg", "natural_frequency_required_hz", "natural_frequency_as_built_hz",
                "power_rms_W", "power_rms_rigid_W",
                "compliance_ratio", "peak_power_per_mass_W_per_kg", "lift_to_weight", "floquet_max_abs",
                "active_bounds", "compliance_ratio_vs_rigid_optimum", "starts", "starts_at_best")
        for k in keys:
            print(f"{k:34s} {summary[k]}")
        print(f"wrote {out}/summary.json")
    return 0


def _figures(out: pathlib.Path, problem, best, summary: dict, as_built: bool) -> list[str]:
    from flapopt.design.hover_sweeps import sweep_natural_frequency
    from flapopt.plotting.hover import optimum_wingbeat, plot_power, plot_sweep, write_trajectories

    el, rg = optimum_wingbeat(problem, best)
    write_trajectories(out / "trajectories.csv", el, rg)
    figs = plot_power(out, el, rg, best.parameters["frequency_hz"])
    if not as_built:
        lo, hi = problem.spec.natural_frequency_bounds_hz
        f = best.parameters["frequency_hz"]
        grid = np.geomspace(max(lo, 1.2 * f), min(hi, 20 * f), 40)
        fixed = sweep_natural_frequency(problem, best, grid, reoptimise=False)
        reopt = sweep_natural_frequency(problem, best, grid, reoptimise=True)
        figs.append(plot_sweep(out, fixed, reopt, summary["natural_frequency_hz"]))
        write_text(out / "sweep.json", json.dumps({"fixed_kinematics": fixed, "reoptimised": reopt}, indent=1,
                                                  default=float))
    return figs
