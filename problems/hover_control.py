"""Hover stabiliser of the free flier by stroke-deviation actuators: control derivatives, LQR with delay, closed loop.

    python problems/hover_control.py [--preset hawkmoth-ch4] [--intervals 40] [--delay-beats 1] [--beats 50]
                                     [--heave] [--design sampled] [--measurement beat_average] [--json]
                                     [--no-turn] [--no-figures] [--out results/hover_control]

1. The free hover trim (flapopt.design.free_hover.FreeHoverProblem, started from the pinned-body optimum, as
   problems/free_flight.py).
2. Control derivatives (flapopt.analysis.free_flight_control): AD of the cycle-averaged loads and of the averaged
   state derivative in the kinematic inputs, symmetric and asymmetric, and the averaged model's B matrix.
3. Controllability of the averaged model (body states, and with position and heading) from several input sets.
4. The per-beat models: the averaged model discretised at the wingbeat with the quintic blend, and the full
   model's own beat map (monodromy + control sensitivities by CVODES); LQR on each with the delay line, for a
   phase-locked sample of the state and for its mean over a beat; the delay margins; the closed-loop Floquet
   multipliers of the full model with each gain.
5. 50-beat simulations of the full model (CVODES, both wings, body free) from a pitch-rate kick and a lateral
   gust, open vs closed loop.
6. The yaw turn with the body free (flapopt.design.free_turn.yaw_turn_study): the largest yaw rate the
   deviation-phase actuators reach under the torque limit, and the minimum time to the seed's 800 °/s
   (§4.2.6) if reachable, against the pinned-body estimate of Ch. 4 (flapopt.design.phase_transition) on the
   same kinematics and limit; ``--no-turn`` skips it (about 2 minutes).

Writes summary.json, trajectories.csv and figures to --out; ``--json`` prints the summary (progress on stderr).
"""

from __future__ import annotations

import dataclasses
import json
import math
import sys
import time

import numpy as np

from flapopt.analysis import free_flight_closed_loop as cl
from flapopt.analysis import free_flight_control as fc
from flapopt.cli._script import (
    Parser,
    check_intervals,
    figures_flag,
    output_directory,
    run,
    save_figure,
    with_provenance,
    write_text,
)
from flapopt.design.free_hover import FreeHoverProblem, FreeHoverSpec, summarise
from flapopt.design.free_turn import yaw_turn_study
from flapopt.design.hover import HoverProblem, HoverSpec
from flapopt.errors import InputError
from flapopt.model.presets import PRESETS, preset


def parse_args(argv=None):
    p = Parser(description=__doc__.splitlines()[0])
    p.add_argument("--preset", default="hawkmoth-ch4", choices=sorted(PRESETS), help="the flier")
    p.add_argument("--intervals", type=int, default=40, help="collocation intervals of the trim")
    p.add_argument("--degree", type=int, default=3, help="Radau collocation degree (1..9)")
    p.add_argument("--rigid", action="store_true", help="rigid wings even if the preset has modes")
    p.add_argument("--delay-beats", type=int, default=1, help="measurement delay (wingbeats) of the design")
    p.add_argument("--beats", type=int, default=50, help="wingbeats of each simulation")
    p.add_argument("--heave", action="store_true", help="add the symmetric stroke amplitude to the deviation inputs")
    p.add_argument("--design", choices=["sampled", "averaged"], default="sampled",
                   help="the per-beat model whose LQR gain the simulations use")
    p.add_argument("--measurement", choices=["beat_average", "sample"], default="beat_average",
                   help="what the controller reads: the mean of the state over a beat, or its value at a beat start")
    p.add_argument("--pitch-kick", type=float, default=0.01, help="pitch-rate kick / (2 pi f)")
    p.add_argument("--gust", type=float, default=0.02, help="lateral velocity kick / (2 pi f R)")
    p.add_argument("--out", default="results/hover_control", help="output directory")
    p.add_argument("--json", action="store_true", help="print the summary as JSON (progress on stderr)")
    p.add_argument("--no-turn", action="store_true", help="skip the yaw turn (step 6, about 2 minutes)")
    p.add_argument("--turn-intervals-per-beat", type=int, default=20,
                   help="collocation intervals per wingbeat of the yaw turn (4..200)")
    p.add_argument("--turn-horizon-wingbeats", type=float, default=3.0,
                   help="longest yaw turn considered, in wingbeats (0 < . <= 20)")
    figures_flag(p)
    a = p.parse_args(argv)
    check_intervals(p, a.intervals, a.degree)
    if not 0 <= a.delay_beats <= 10:
        p.error(f"--delay-beats must be an integer in 0..10, got {a.delay_beats}")
    if not 1 <= a.beats <= 2000:
        p.error(f"--beats must be an integer in 1..2000, got {a.beats}")
    if not 4 <= a.turn_intervals_per_beat <= 200:
        p.error(f"--turn-intervals-per-beat must be an integer in 4..200, got {a.turn_intervals_per_beat}")
    if not (math.isfinite(a.turn_horizon_wingbeats) and 0 < a.turn_horizon_wingbeats <= 20):
        p.error(f"--turn-horizon-wingbeats must lie in (0, 20], got {a.turn_horizon_wingbeats}")
    for name in ("pitch_kick", "gust"):
        v = getattr(a, name)
        if not (math.isfinite(v) and 0 < v <= 0.2):
            p.error(f"--{name.replace('_', '-')} must lie in (0, 0.2], got {v}")
    return a


def progress(msg: str) -> None:
    sys.stderr.write(f"[hover_control] {msg}\n")


def pairs(values) -> list:
    return [[float(complex(v).real), float(complex(v).imag)] for v in values]


def main(argv=None) -> int:
    args = parse_args(argv)
    out = output_directory(args.out)
    insect = preset(args.preset)
    elastic = insect.wing.modes is not None and not args.rigid

    # 1. the free hover trim, from the pinned-body optimum
    t0 = time.perf_counter()
    pinned = HoverProblem(insect, HoverSpec(elastic=elastic), intervals=args.intervals, degree=args.degree,
                          kernels="interpreted")
    ps = pinned.solve()
    free = FreeHoverProblem(insect, FreeHoverSpec(elastic=elastic, roll_mean_guess=math.radians(23.0)),
                            intervals=args.intervals, degree=args.degree, kernels="interpreted")
    sol = free.solve(free.start(pinned=ps, pinned_problem=pinned))
    trim_summary = summarise(free, sol)
    progress(f"trim {sol.status} in {time.perf_counter() - t0:.1f} s")
    summary = {"preset": args.preset, "elastic": elastic, "intervals": args.intervals, "degree": args.degree,
               "delay_beats": args.delay_beats, "beats": args.beats, "design": args.design,
               "measurement": args.measurement,
               "body": {**free.body.to_dict(), "total_mass_kg": free.model.total_mass,
                        "wing_mass_kg": free.model.mass_data.mass, "weight_N": free.weight,
                        "wing_length_m": insect.wing.planform.span, "frequency_hz": insect.frequency},
               "trim": trim_summary}
    if not sol.converged:
        raise InputError(f"the free trim did not converge ({sol.status}); try more --intervals")
    trim = fc.trim_from_solution(free, sol, 128)
    W, R = free.weight, insect.wing.planform.span

    # 2. control derivatives: AD of the cycle averages along the orbit
    der = fc.control_derivatives(trim)
    summary["control_derivatives"] = {
        "inputs": list(der["inputs"]), "units": "force / weight, moment / (weight R), per rad of the input",
        "force_body_over_weight": (der["force"] / W).T.tolist(),
        "moment_body_over_weight_R": (der["moment"] / (W * R)).T.tolist(),
        "B": der["B"].tolist(), "B_states": list(fc.BODY_STATES), "A": der["A"].tolist(),
        "mean_force_body_over_weight": (der["mean_force_body"] / W).tolist(),
        "mirror_lateral_max_symmetric": float(max(
            np.abs(der["force"][1, i]) / W + np.abs(der["moment"][[0, 2], i]).max() / (W * R)
            for i, n in enumerate(der["inputs"]) if n.endswith("_sym"))),
        "mirror_longitudinal_max_asymmetric": float(max(
            np.abs(der["force"][[0, 2], i]).max() / W + np.abs(der["moment"][1, i]) / (W * R)
            for i, n in enumerate(der["inputs"]) if n.endswith("_asym")))}
    progress("control derivatives done")

    # 3. controllability of the averaged model from several input sets
    sets = {"deviation amplitude + phase": ("deviation_amplitude_sym", "deviation_phase_sym",
                                            "deviation_amplitude_asym", "deviation_phase_asym"),
            "deviation (amplitude, quadrature, mean)": fc.DEVIATION_INPUTS,
            "deviation + stroke amplitude": (*fc.DEVIATION_INPUTS, fc.HEAVE_INPUT),
            "symmetric inputs only": tuple(n for n in fc.ALL_INPUTS if n.endswith("_sym")),
            "all inputs": fc.ALL_INPUTS}
    summary["controllability"] = {}
    for label, names in sets.items():
        B8, B12 = fc.select_inputs(der, names)
        summary["controllability"][label] = {
            "inputs": list(names), "body_states": fc.controllability(trim, der["A"], B8),
            "with_position_and_heading": fc.controllability(trim, der["A_extended"], B12, fc.EXTENDED_STATES)}

    # 4. per-beat models, LQR with the delay line, delay margins, closed-loop Floquet of the full model
    inputs = (*fc.DEVIATION_INPUTS, fc.HEAVE_INPUT) if args.heave else fc.DEVIATION_INPUTS
    B8, _ = fc.select_inputs(der, inputs)
    beat = cl.BeatMap(trim, inputs, samples_per_beat=16)
    t0 = time.perf_counter()
    lin = beat.linearisation()
    progress(f"beat-map sensitivities in {time.perf_counter() - t0:.1f} s")
    models = {"averaged": fc.averaged_discrete(trim, der["A"], B8), "sampled": cl.sampled_discrete(beat, lin)}
    designs, summary["lqr"] = {}, {"inputs": list(inputs), "bryson": {k: v for k, v in fc.BRYSON.items()},
                                   "bryson_note": "angle and input in rad; velocity / (2 pi f R); rate / (2 pi f)",
                                   "selected": f"{args.design}_{args.measurement}"}
    for kind, model in models.items():
        for meas in fc.MEASUREMENTS:
            key = f"{kind}_{meas}"
            des = designs[key] = fc.design_lqr(trim, model, args.delay_beats, measurement=meas)
            full = cl.closed_loop_floquet(beat, des, lin)
            Ky = des["K_y"]
            summary["lqr"][key] = {
                "model": kind, "measurement": meas,
                "K_y_deg_per_scaled_state": (np.degrees(Ky) * trim.state_scale()[None, :]).tolist(),
                "K_y_note": "deg of each input per unit of the scaled measured state: angle rad, velocity / "
                            "(2 pi f R), rate / (2 pi f); u_k = -K_y y - K_mem (u_{k-L}..u_{k-1})",
                "K_y_deg_per_deg_tilt": Ky[:, :2].tolist(),
                "K_y_deg_per_100_deg_s": (Ky[:, 5:8] * math.radians(100.0) * 180.0 / math.pi).tolist(),
                "design_multipliers": pairs(des["closed_loop_multipliers"]),
                "design_max_abs": float(np.abs(des["closed_loop_multipliers"]).max()),
                "delay_margin": fc.delay_margin(des), "full_model_closed_loop": full,
                "verdict_full_model": "stable" if full["stable"] else "unstable"}
            progress(f"{key} design: |mu| max {summary['lqr'][key]['design_max_abs']:.4f} (design model), "
                     f"{full['max_abs']:.4f} (full model)")
    # the largest delay: redesign for each integer delay, the full model's closed loop decides
    summary["redesign_by_delay"] = {}
    for kind, model in models.items():
        rows = []
        for d in range(0, fc.MAX_INTEGER_DELAY + 1):
            des = fc.design_lqr(trim, model, d, measurement=args.measurement)
            mu = cl.closed_loop_floquet(beat, des, lin)["max_abs"]
            rows.append({"delay_beats": d, "full_model_max_abs": mu, "stable": mu < 1.0})
        ok = [r["delay_beats"] for r in rows if r["stable"]]
        summary["redesign_by_delay"][kind] = {"measurement": args.measurement, "designs": rows,
                                              "largest_stable_delay_beats": max(ok) if ok else None}
    summary["model_mismatch"] = {
        "Ad_averaged_vs_sampled": float(np.abs(models["averaged"]["Ad"] - models["sampled"]["Ad"]).max()),
        "B0_averaged_vs_sampled": float(np.abs(models["averaged"]["B0"] - models["sampled"]["B0"]).max()),
        "B0_sampled_max": float(np.abs(models["sampled"]["B0"]).max()),
        "Ad_eigenvalues_averaged": pairs(np.linalg.eigvals(models["averaged"]["Ad"])),
        "Ad_eigenvalues_sampled": pairs(np.linalg.eigvals(models["sampled"]["Ad"]))}
    selected = summary["lqr"]["selected"]
    gain = designs[selected]
    open_floquet = cl.closed_loop_floquet(beat, None, lin)
    summary["floquet"] = {"open_loop": open_floquet, "closed_loop": summary["lqr"][selected]["full_model_closed_loop"]}

    # 5. the full model from two disturbances, open vs closed loop
    om = 2 * math.pi * trim.frequency_hz
    kicks = {"pitch_kick": (11, args.pitch_kick * om), "lateral_gust": (8, args.gust * om * R)}
    runs, summary["simulations"] = {}, {}
    for name, (index, size) in kicks.items():
        x = trim.x0.copy()
        x[index] += size
        entry = {"state_index": index, "kick_SI": size}
        for loop, g in (("open_loop", None), ("closed_loop", gain)):
            t0 = time.perf_counter()
            r = runs[f"{name}_{loop}"] = cl.simulate(beat, x, args.beats, gain=g)
            entry[loop] = {**cl.response_metrics(r, trim), "wall_s": time.perf_counter() - t0}
            progress(f"{name} {loop}: {entry[loop]['verdict']} ({entry[loop]['beats_run']} beats)")
        summary["simulations"][name] = entry

    # 6. the yaw turn with the body free, against the pinned-body estimate of Ch. 4
    if not args.no_turn:
        progress("yaw turn (body free) ...")
        # the turn is solved for rigid wings (the elastic turn is not built: docs/free_turn.md)
        rigid = insect if insect.wing.modes is None else dataclasses.replace(insect, wing=insect.wing.rigid())
        summary["turn"] = {"wing": "rigid", **yaw_turn_study(rigid, intervals_per_beat=args.turn_intervals_per_beat,
                                                              horizon_wingbeats=args.turn_horizon_wingbeats)}

    written = [write_text(out / "trajectories.csv",
                          _csv({k: v for k, v in runs.items() if k.endswith("closed_loop")}, trim.period))]
    if not args.no_figures:
        from flapopt.plotting.free_flight import plot_attitude_response, plot_multipliers

        fig = plot_attitude_response(runs, trim.period, f"{args.preset}: open (dashed) vs closed loop ({selected}), "
                                     f"delay {args.delay_beats} beat(s)")
        written.append(save_figure(fig, out / "attitude.png"))
        other = f"{'averaged' if args.design == 'sampled' else 'sampled'}_{args.measurement}"
        sets_mu = {"open loop": open_floquet["multipliers"],
                   f"closed loop ({selected})": summary["floquet"]["closed_loop"]["multipliers"],
                   f"closed loop ({other})": summary["lqr"][other]["full_model_closed_loop"]["multipliers"],
                   "neutral (position, heading, norm)": list(summary["floquet"]["closed_loop"]["neutral"].values())}
        written.append(save_figure(plot_multipliers(sets_mu, f"{args.preset}: Floquet multipliers"),
                                   out / "multipliers.png"))
    summary["written"] = [p.name for p in written]
    write_text(out / "summary.json", json.dumps(with_provenance(summary), indent=2, default=float))
    if args.json:
        print(json.dumps(summary, indent=2, default=float))
    else:
        for name, entry in summary["simulations"].items():
            c = entry["closed_loop"]
            settle = c.get("settling_beats", float("nan"))
            print(f"{name:14s} open loop {entry['open_loop']['verdict']:9s} closed loop {c['verdict']:9s} "
                  f"peak tilt {c['peak_tilt_deg']:.2f} deg, settles in {settle:.1f} beats")
        dm = summary["lqr"][selected]["delay_margin"]
        print(f"delay margin ({selected}, d = {args.delay_beats}): {dm['lower']} .. {dm['upper']} beats")
        print(f"wrote {out}/summary.json")
    return 0


def _csv(runs, period):
    from flapopt.plotting.free_flight import trajectories_csv

    return trajectories_csv(runs, period)


if __name__ == "__main__":
    sys.exit(run(main))
