"""Hover at minimum RMS power: kinematics and wing natural frequency together (seed Table 5.2).

    python problems/hover_power.py [--starts 20] [--seed 0] [--intervals 40] [--degree 3] [--objective rms]
                                   [--out DIR] [--no-figures] [--json]

The Table 5.1 hawkmoth (x_s = 0, one bending mode, a₁ = −0.55 √g·cm, ζ = 0.01) flaps at 25 Hz
with harmonic roll, pitch and stroke deviation. flapopt searches for the best *stable* periodic
optimum (continuation in ω₁ + seeded starts, see flapopt.design.hover_search), solves the rigid-wing
problem for comparison, re-evaluates both in the time domain, sweeps ω₁ (Fig. 5.6) and writes
results/hover_power/ (results/hover_power-<objective>/ for another --objective): summary.json
(with the run's provenance), solution.json, trajectories.csv and the figures; a rerun replaces its own
files there, --out chooses another folder.

For batches (flapopt batch) the module exposes ``build_problem(**settings)``.
"""

from __future__ import annotations

import json
import math
import os
import statistics
import sys

import numpy as np

from flapopt.cli._script import (
    DEGREE_RANGE,
    MAX_INTERVALS,
    MIN_INTERVALS,
    Parser,
    check_intervals,
    figures_flag,
    output_directory,
    remove_stale,
    run,
    variant_folder,
    with_provenance,
    write_text,
)
from flapopt.design.declarations import batch_parameter_info, grid_rules
from flapopt.design.hover import OBJECTIVES, HoverProblem, HoverSpec, summarise
from flapopt.design.hover_search import global_search, search_report
from flapopt.design.hover_sweeps import sweep_natural_frequency
from flapopt.errors import check_choice
from flapopt.ocp import Solution
from flapopt.progress import phase
from flapopt.studies.runner import TaskFailed, start_forked

OWN_OUTPUTS = ("summary.json", "solution.json", "trajectories.csv", "sweep.json", "fig5_*.png")
"""What this script writes into its folder: a rerun replaces these (and only these)."""


def parse_args(argv=None):
    p = Parser(description=__doc__.splitlines()[0])
    p.add_argument("--starts", type=int, default=20,
                   help="at most this many omega_1-free solves of the global search (1..1000); it stops early, "
                   "once 3 converged, Floquet-stable solves reach the same best objective (within 1e-6 relative)")
    p.add_argument("--seed", type=int, default=0, help="seed of the random starts (>= 0)")
    p.add_argument("--intervals", type=int, default=40, help=f"collocation intervals (2..{MAX_INTERVALS})")
    p.add_argument("--degree", type=int, default=3, help="Radau collocation degree (1..9)")
    p.add_argument("--objective", default="rms", choices=list(OBJECTIVES),
                   help="power to minimise: RMS, mean positive or peak (seed Eq. 5.2-5.6)")
    p.add_argument("--out", default=None,
                   help="output directory (default: results/hover_power; results/hover_power-<objective> for "
                        "another --objective, so that one never overwrites the other)")
    figures_flag(p, "skip the figures and the omega_1 sweeps")
    p.add_argument("--kernels", choices=["compiled", "interpreted", "expanded"], default=None,
                   help="how the NLP is evaluated (default: compiled per-interval kernels; docs/performance.md)")
    p.add_argument("--json", action="store_true", help="print the summary as JSON")
    a = p.parse_args(argv)
    if not 1 <= a.starts <= 1000:
        p.error(f"--starts must be an integer in 1..1000, got {a.starts}")
    if a.seed < 0:
        p.error(f"--seed must be >= 0, got {a.seed}")
    check_intervals(p, a.intervals, a.degree)
    return a


def rigid_problem(args) -> HoverProblem:
    """The rigid-wing problem of the comparison (step 3; the library's default kernels)."""
    return HoverProblem(spec=HoverSpec(elastic=False, objective=args.objective), intervals=args.intervals,
                        degree=args.degree)


def _compile_rigid(args) -> None:
    rigid_problem(args)  # its kernels land in the on-disk cache (flapopt.cache), keyed by their hash


def main(argv=None) -> int:
    args = parse_args(argv)
    out = output_directory(args.out if args.out is not None else
                           variant_folder("results/hover_power", objective=None if args.objective == "rms"
                                          else args.objective))
    # the rigid problem's kernels compile in a forked process (into the on-disk cache) while this one
    # builds the elastic problem: two compilers at once on a multi-core machine, the same NLPs
    compiled = os.environ.get("FLAPOPT_KERNELS", "compiled") == "compiled"
    ahead = start_forked(lambda: _compile_rigid(args)) if compiled else None

    # 1. the elastic-wing problem (Table 5.1 hawkmoth), built once
    with phase("hover_power: building the elastic problem"):
        elastic = HoverProblem(spec=HoverSpec(objective=args.objective), intervals=args.intervals,
                               degree=args.degree, ipopt_options={"ipopt.max_iter": 150}, kernels=args.kernels)

    # 2. global search for the best stable optimum, re-checked in the time domain
    with phase("hover_power: global search"):
        search = global_search(elastic, starts=args.starts, seed=args.seed)
    if search.best is None:  # a result (exit 1), with the reason: an infeasible lift constraint needs no more starts
        if ahead is not None:
            ahead.cancel()
        print(json.dumps({"status": "no stable optimum found", "starts": search.starts,
                          "diagnosis": search.diagnosis()}))
        return 1
    best = search.best
    summary = summarise(elastic, best)

    # 3. the rigid-wing problem, started from the elastic optimum's kinematics
    with phase("hover_power: rigid wing"):
        if ahead is not None:
            try:
                ahead.result()
            except TaskFailed:  # the cache stays cold: built (and compiled) here instead
                pass
        rigid = rigid_problem(args)
        rig = rigid.solve({k: best.variables[k] for k in rigid.variable_names})
        rig_summary = summarise(rigid, rig)

    summary.update({
        **search_report(search, elastic, rig_summary, summary["power_rms_W"]),
        "intervals": args.intervals, "degree": args.degree, "objective_kind": args.objective,
    })

    # 4. figures, trajectories and the ω₁ sweeps (Fig. 5.4–5.6): the Fig. 5.4/5.5 figures and the
    # fixed-kinematics sweep in forked processes while this one runs the re-optimised sweep
    if not args.no_figures:
        from flapopt.plotting.hover import optimum_wingbeat, plot_power, plot_sweep, write_trajectories

        el, rg = optimum_wingbeat(elastic, best)
        write_trajectories(out / "trajectories.csv", el, rg)
        grid = np.geomspace(30.0, 500.0, 60)
        with phase("hover_power: figures and ω₁ sweeps"):
            figures = start_forked(lambda: plot_power(out, el, rg, best.parameters["frequency_hz"]))
            fixed_job = start_forked(lambda: sweep_natural_frequency(elastic, best, grid, reoptimise=False))
            reopt = sweep_natural_frequency(elastic, best, grid, reoptimise=True)
            fixed = fixed_job.result()
            figs = figures.result()
        figs.append(plot_sweep(out, fixed, reopt, summary["natural_frequency_hz"]))
        summary["figures"] = figs
        summary["sweep_warm_solve_time_median_s"] = statistics.median(r["solve_s"] for r in reopt if r["success"])
        write_text(out / "sweep.json", json.dumps({"fixed_kinematics": fixed, "reoptimised": reopt}, indent=1,
                                                  default=float))
    with_provenance(summary)  # versions, commit, command line, times
    write_text(out / "summary.json", json.dumps(summary, indent=2, default=float))  # whole or not at all
    write_text(out / "solution.json", best.to_json())
    # a rerun replaces its own results: no figures of an earlier run left beside a --no-figures summary
    remove_stale(out, OWN_OUTPUTS, {"summary.json", "solution.json", *summary.get("figures", []),
                                    *(("trajectories.csv", "sweep.json") if summary.get("figures") else ())})
    if args.json:
        print(json.dumps(summary, indent=2, default=float))
    else:
        keys = ("status", "success", "roll_amplitude_deg", "pitch_amplitude_deg", "pitch_phase_rad",
                "deviation_amplitude_deg", "natural_frequency_hz", "power_rms_W", "power_rms_rigid_W",
                "compliance_ratio", "peak_power_per_mass_W_per_kg", "lift_to_weight", "floquet_max_abs",
                "active_bounds", "starts", "starts_at_best", "solve_time_median_s", "build_time_s")
        for k in keys:
            print(f"{k:32s} {summary[k]}")
        print(f"wrote {out}/summary.json")
    return 0


# -- batch interface (flapopt batch): build once per worker, solve many ------------------------------

#: The ``[fixed]`` settings of ``build_problem``, checked by flapopt batch before the problem is built
#: (docs/batch.md): the same grid sizes as the script's own --intervals / --degree, the objectives of HoverSpec.
FIXED_INFO = {
    **grid_rules((MIN_INTERVALS, MAX_INTERVALS), DEGREE_RANGE),
    "objective": {"type": "string", "choices": list(OBJECTIVES)},
    "solver": {"type": "string", "choices": ["ipopt", "fatrop"]},
    "recheck_rtol": {"type": "number", "gt": 0.0, "lt": 1.0,
                     "doc": "tolerance of the time-domain re-check on lift and P_RMS (HoverSpec.recheck_rtol)"},
}


class _BatchHover:
    """The hover problem in the batch protocol: ``solve(params, start=, seed=, ...) -> Solution``.

    A case succeeds as the script's optimum does: converged, Floquet-stable and confirmed by the
    time-domain re-check (``HoverProblem.solve(..., recheck=True)``); the re-check's numbers are in
    the stored outputs (``time_domain_passed``, ``time_domain_lift_to_weight``, ...).
    """

    parameters = {"natural_frequency_hz": None, "frequency_hz": 25.0, "body_mass_kg": 1.648e-3,
                  "damping_ratio": 0.01}
    # checked by flapopt batch for every expanded case before any solve (docs/batch.md); the ranges are the
    # problem's own declarations (flapopt.design.declarations): ω₁ within HoverSpec's default bounds
    parameter_info = batch_parameter_info(
        natural_frequency_hz=("natural_frequency_hz", "fixed first natural frequency (None: optimised)"),
        frequency_hz="frequency_hz", body_mass_kg="body_mass", damping_ratio="damping_ratio")
    default_time_limit_s = 120.0  # a cold hover solve takes ~0.1 s and its re-check ~0.1 s; 150 iterations a few s

    def __init__(self, intervals: int = 40, degree: int = 3, objective: str = "rms", solver: str = "ipopt",
                 recheck_rtol: float = 1e-3):
        self.solver = check_choice("solver", solver, ("ipopt", "fatrop"))
        self.problem = HoverProblem(spec=HoverSpec(objective=objective, recheck_rtol=recheck_rtol),
                                    intervals=intervals, degree=degree, ipopt_options={"ipopt.max_iter": 150})

    def solve(self, params: dict, *, start: int = 0, seed: int = 0, max_iter=None, warm_start=None):
        unknown = set(params) - set(self.parameters)
        if unknown:
            raise ValueError(f"unknown hover parameter(s): {sorted(unknown)}; allowed: {sorted(self.parameters)}")
        hp = self.problem
        pars = hp.parameters(body_mass=params.get("body_mass_kg"), frequency_hz=params.get("frequency_hz"),
                             damping_ratio=params.get("damping_ratio"))
        f1 = params.get("natural_frequency_hz")
        warm = warm_start if isinstance(warm_start, Solution) and warm_start.nlp is hp.nlp else None
        w0 = None
        if warm is None:
            rng = np.random.default_rng([seed, start])
            w0 = hp.start(roll_amplitude=math.radians(rng.uniform(45, 75)),
                          pitch_amplitude=math.radians(rng.uniform(40, 75)), pitch_phase=rng.uniform(1.3, 1.9),
                          natural_frequency=2 * math.pi * (f1 or rng.uniform(60, 150)), parameters=pars)
        fix = None if f1 is None else 2 * math.pi * f1
        sol = None
        if warm is None and self.solver == "fatrop":  # cold solves on fatrop; Ipopt where it does not converge
            sol = hp.solve(w0, parameters=pars, natural_frequency=fix, max_iter=max_iter, solver="fatrop",
                           recheck=True)
        if sol is None or not sol.converged:
            sol = hp.solve(w0, parameters=pars, natural_frequency=fix, max_iter=max_iter, warm=warm, recheck=True)
        return _with_recheck_outputs(sol)


def _with_recheck_outputs(sol: Solution) -> Solution:
    """Copy the time-domain re-check's verdict and numbers into the summary, which the store keeps."""
    check = sol.checks.get("time_domain")
    if check is not None:
        sol.summary["time_domain_passed"] = bool(check["passed"])
        for key in ("rtol", "lift_to_weight", "power_rms_W", "lift_to_weight_nlp"):
            if isinstance(check.get(key), float):
                sol.summary[f"time_domain_{key}"] = check[key]
    return sol


def build_problem(**settings):
    """Factory for ``flapopt batch``: settings ``intervals``, ``degree``, ``objective``, ``solver``
    (``"fatrop"``: cold solves on fatrop, see docs/performance.md), ``recheck_rtol`` (see
    :data:`FIXED_INFO`, which flapopt batch checks before building)."""
    return _BatchHover(**settings)


build_problem.fixed_info = FIXED_INFO


if __name__ == "__main__":
    sys.exit(run(main))
