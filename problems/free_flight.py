"""Free hover trim of body + wings at minimum power, and the Floquet stability of its orbit (issue 22, part B).

    python problems/free_flight.py [--preset hawkmoth-ch5] [--intervals 40] [--degree 3] [--rigid] [--json]

1. Today's pinned-body optimum (flapopt.design.hover.HoverProblem) of the preset, on the same grid
   (from its default start; and again from the free trim's kinematics, the pinned optimum of that basin).
2. The free hover trim (flapopt.design.free_hover.FreeHoverProblem): the body free, its state periodic
   over one wingbeat, symmetric kinematics plus a mean stroke angle, started from the pinned optimum,
   re-checked in the time domain (CVODES, full 6-DOF state, both wings).
3. The Floquet multipliers of the orbit (flapopt.analysis.free_flight_stability): CVODES shooting
   monodromy of the full state, the neutral ones (position, heading, quaternion norm) separated, the
   others named (surge/heave/pitch, sway/roll/yaw), time to double; and the collocation's own
   longitudinal multipliers beside them.
4. The wingbeat-averaged body model (AD of the cycle-averaged Jacobian, a control.StateSpace) with its
   eigenvalues beside the Floquet exponents log(mu)/T.

Writes to results/free_flight/ (``--out``): summary.json (``--json`` prints it), trajectories.csv (one
wingbeat of the orbit: body states in N and B, both wings' angles; provenance as ``#`` lines), and the
figures orbit.png (body motion over the beat) and floquet_multipliers.png (on the unit circle, against
exp(λT) of the averaged model); ``--no-figures`` skips the figures.
"""

from __future__ import annotations

import json
import math
import sys
import time

import numpy as np

from flapopt.analysis.free_flight_stability import averaged_model, collocation_longitudinal, floquet_analysis
from flapopt.cli._script import (
    Parser,
    check_intervals,
    figures_flag,
    output_directory,
    run,
    with_provenance,
    write_text,
)
from flapopt.design.free_hover import FreeHoverProblem, FreeHoverSpec, summarise
from flapopt.design.hover import HoverProblem, HoverSpec
from flapopt.model.presets import PRESETS, preset
from flapopt.plotting.free_hover import orbit_columns, plot_multipliers, plot_orbit, write_orbit


def parse_args(argv=None):
    p = Parser(description=__doc__.splitlines()[0])
    p.add_argument("--preset", default="hawkmoth-ch5", choices=sorted(PRESETS), help="the flier")
    p.add_argument("--intervals", type=int, default=40, help="collocation intervals over one wingbeat")
    p.add_argument("--degree", type=int, default=3, help="Radau collocation degree (1..9)")
    p.add_argument("--rigid", action="store_true", help="rigid wings even if the preset has modes")
    p.add_argument("--roll-mean-guess-deg", type=float, default=23.0,
                   help="start of the mean stroke angle (degrees, forward > 0)")
    p.add_argument("--kernels", choices=["compiled", "interpreted", "expanded"], default="interpreted",
                   help="how the NLP is evaluated (interpreted: a 6 s build against ~90 s of C compilation "
                        "for an 8-iteration solve)")
    p.add_argument("--out", default="results/free_flight", help="output directory")
    p.add_argument("--json", action="store_true", help="print the summary as JSON")
    figures_flag(p)
    a = p.parse_args(argv)
    check_intervals(p, a.intervals, a.degree)
    if not (math.isfinite(a.roll_mean_guess_deg) and abs(a.roll_mean_guess_deg) <= 60.0):
        p.error(f"--roll-mean-guess-deg must lie in [-60, 60], got {a.roll_mean_guess_deg}")
    return a


def main(argv=None) -> int:
    args = parse_args(argv)
    out = output_directory(args.out)
    insect = preset(args.preset)
    elastic = insect.wing.modes is not None and not args.rigid

    # 1. the pinned-body optimum (today's hover problem), on the same grid
    t0 = time.perf_counter()
    pinned = HoverProblem(insect, HoverSpec(elastic=elastic), intervals=args.intervals, degree=args.degree,
                          kernels=args.kernels)
    ps = pinned.solve()
    pinned_s = time.perf_counter() - t0
    pinned_summary = {"status": ps.status, "success": ps.success, "power_rms_W": pinned.power_rms_nlp(ps),
                      "variables": ps.variables, "wall_s": pinned_s, "solve_s": ps.timings.get("solve_s"),
                      "floquet_max_abs": ps.floquet_max_abs}

    # 2. the free hover trim, started from the pinned optimum
    t0 = time.perf_counter()
    spec = FreeHoverSpec(elastic=elastic, roll_mean_guess=math.radians(args.roll_mean_guess_deg))
    free = FreeHoverProblem(insect, spec, intervals=args.intervals, degree=args.degree, kernels=args.kernels)
    sol = free.solve(free.start(pinned=ps, pinned_problem=pinned))
    free_s = time.perf_counter() - t0
    trim = summarise(free, sol)
    trim["wall_s"] = free_s
    summary = {"preset": args.preset, "elastic": elastic, "intervals": args.intervals, "degree": args.degree,
               "body": {**free.body.to_dict(), "total_mass_kg": free.model.total_mass,
                        "wing_mass_kg": free.model.mass_data.mass, "weight_N": free.weight},
               "trim": trim, "pinned_optimum": pinned_summary}
    if not sol.converged:
        summary["classification"] = "no orbit found"
        write_text(out / "summary.json", json.dumps(with_provenance(summary), indent=2, default=float))
        print(json.dumps({"status": sol.status, "classification": "no orbit found"}))
        return 1
    summary["trim_power_over_pinned"] = trim["power_rms_W"] / pinned_summary["power_rms_W"]
    # the pinned problem re-solved from the trim's kinematics: the pinned optimum of the trim's own basin
    back = pinned.solve({k: sol.variables[k] for k in pinned.variable_names})
    summary["pinned_optimum_from_trim"] = {"status": back.status, "power_rms_W": pinned.power_rms_nlp(back),
                                           "variables": back.variables}
    if back.converged:
        summary["trim_power_over_pinned_from_trim"] = trim["power_rms_W"] / pinned.power_rms_nlp(back)

    # 3. Floquet multipliers: CVODES shooting (full state) and the collocation (longitudinal)
    t0 = time.perf_counter()
    kin = free.kinematics_of(sol)
    grid_t0 = free.nlp.grid_offset * sol.T / free.nlp.N
    fa = floquet_analysis(free.model_at(sol), kin, kin, free.initial_state(sol), grid_t0, sol.T)
    col = collocation_longitudinal(free, sol)
    summary["floquet"] = {
        "method": "CVODES shooting with forward sensitivities, full 13 + 4n state, quaternion gain 0",
        "floquet_multipliers": fa["floquet_multipliers"], "neutral": fa["neutral"],
        "neutral_identified": fa["neutral_identified"], "neutral_coupling": fa["coupling"],
        "modes": fa["modes"], "orbit_closure": fa["closure"], "wall_s": time.perf_counter() - t0,
        "collocation_longitudinal": {
            "floquet_multipliers": [[m.real, m.imag] for m in col["longitudinal"]],
            "position": [[m.real, m.imag] for m in col["position"]],
            "quaternion_norm": [col["quaternion_norm"].real, col["quaternion_norm"].imag],
            "quaternion_norm_expected": col["quaternion_norm_expected"]},
    }
    summary["classification"] = fa["classification"]

    # 4. the wingbeat-averaged model (AD of the cycle average of the body Jacobian), beside log(mu)/T
    times = grid_t0 + np.linspace(0.0, sol.T, 128, endpoint=False)
    av = averaged_model(free.model_at(sol), kin, kin, times, free.state_at(sol, times))
    summary["averaged_model"] = {
        "states": list(av["states"]), "A": av["A"].tolist(), "modes": av["modes"],
        "eigenvalues_per_s": [[e.real, e.imag] for e in av["eigenvalues"]],
        "floquet_exponents_per_s": [{"group": m["group"], "motion": m["motion"], "exponent": m["exponent_per_s"]}
                                    for m in fa["modes"]],
        "note": "modes held on their trim motion (quasi-static); B = C = I: the inputs are state disturbances"}
    with_provenance(summary)
    write_text(out / "summary.json", json.dumps(summary, indent=2, default=float))
    cols = orbit_columns(free, sol)
    write_orbit(out / "trajectories.csv", cols, provenance=summary["provenance"])
    if not args.no_figures:
        title = f"{args.preset}: free hover trim, P_RMS {trim['power_rms_W']:.4g} W"
        plot_orbit(out / "orbit.png", cols, title=title)
        plot_multipliers(out / "floquet_multipliers.png", fa["modes"], av["eigenvalues"], sol.T,
                         title=f"{args.preset}: {summary['classification']}")
    if args.json:
        print(json.dumps(summary, indent=2, default=float))
    else:
        print(f"{'classification':28s} {summary['classification']}")
        print(f"{'trim power (W)':28s} {trim['power_rms_W']:.6g}  (pinned {pinned_summary['power_rms_W']:.6g})")
        for m in fa["modes"]:
            if m["group"] != "wing mode":
                print(f"{m['group'] + ' ' + m['motion']:28s} |mu| = {m['abs']:.4f}")
        print(f"wrote {out}/summary.json")
    return 0


if __name__ == "__main__":
    sys.exit(run(main))
