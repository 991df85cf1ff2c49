"""Actuator–wing co-design: roll driven by a linear (piezo-class) actuator or the Ch. 3 DC motor + gear.

    python problems/actuator_codesign.py [--intervals 40] [--degree 3] [--sweep-points 9] [--out DIR]
                                         [--json] [--no-figures]

Table 5.1 hawkmoth wing with its pitch axis on the root leading edge, passive pitch hinge, elastic wing.
Linear actuator: transmission T, stiffness k_a, the voltage harmonics, hinge and ω₁ for minimum RMS drive
power (mechanical: Θ V δ̇, see flapopt.design.actuator_codesign); the optimum is a flat ridge k_a ∝ T², so
the reported design is the tie-break's (a second solve: least actuator utilisation within 1e-4 of that
power), with the ridge's reduced Hessian. Baselines: prescribed roll with its best parallel roll spring
(first) and without one; the savings are stated against both, in that order. DC motor (flapopt.stage parameters,
RE 30 + EPOS2, direct drive: N = 1 fixed, the stage's own): parallel spring k_s, voltage, hinge and ω₁ for
minimum mean electrical power.
Continuation sweeps (flapopt.ocp.sweep) of power vs T and vs k_a, with the resonances marked. The
headline (top-level keys) is the linear-actuator optimum; ``dc_motor`` holds the DC one.

For batches (flapopt batch) the module exposes ``build_problem(**settings)``.
"""

from __future__ import annotations

import json
import math
import os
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
    run,
    save_figure,
    with_provenance,
    write_text,
)
from flapopt.design.actuator_codesign import (
    ActuatorCodesignProblem,
    ActuatorSpec,
    ActuatorTieBreakProblem,
    branch_bounds,
    ridge_hessian,
    ridge_samples,
    roll_spring_baseline,
    solve_on_ridge,
    tie_break,
)
from flapopt.design.declarations import Quantity, batch_parameter_info, grid_rules
from flapopt.design.passive_pitch import PassivePitchProblem, PassivePitchSpec, hawkmoth_with_axis, summarise
from flapopt.ocp import continuation
from flapopt.progress import phase, progress
from flapopt.stage.wing_drive import dc_motor_from_stage
from flapopt.studies.runner import TaskFailed, start_forked

KINDS = ("linear", "dc")


def parse_args(argv=None):
    p = Parser(description=__doc__.splitlines()[0])
    p.add_argument("--intervals", type=int, default=40, help="collocation intervals (2..2000)")
    p.add_argument("--degree", type=int, default=3, help="Radau collocation degree (1..9)")
    p.add_argument("--sweep-points", type=int, default=9, help="points per continuation sweep (2..200)")
    p.add_argument("--out", default="results/actuator_codesign", help="output directory")
    figures_flag(p, "skip the sweeps and the figures")
    p.add_argument("--json", action="store_true", help="print the summary as JSON")
    a = p.parse_args(argv)
    check_intervals(p, a.intervals, a.degree)
    if not 2 <= a.sweep_points <= 200:
        p.error(f"--sweep-points must be an integer in 2..200, got {a.sweep_points}")
    return a


PLAIN_START = {"roll_amplitude": math.radians(50), "pitch_amplitude": math.radians(65), "pitch_phase": 1.6,
               "natural_frequency": 2 * math.pi * 84.6}
"""The start of the prescribed-roll (passive-pitch) optimum, the co-designs' start."""


def passive_optimum(intervals: int, degree: int):
    pp = PassivePitchProblem(hawkmoth_with_axis("leading_edge"), PassivePitchSpec(), intervals=intervals, degree=degree,
                             ipopt_options={"ipopt.max_iter": 300})
    return pp, pp.solve(pp.start(**PLAIN_START))


def codesign_problem(kind: str, intervals: int, degree: int) -> ActuatorCodesignProblem:
    """``kind``: "linear", "dc", or "tie_break" (the linear design's second stage)."""
    spec = ActuatorSpec(kind="dc" if kind == "dc" else "linear", motor=dc_motor_from_stage() if kind == "dc" else None)
    cls = ActuatorTieBreakProblem if kind == "tie_break" else ActuatorCodesignProblem
    return cls(hawkmoth_with_axis("leading_edge"), spec, intervals=intervals, degree=degree,
               ipopt_options={"ipopt.max_iter": 500})


def spring_problem(intervals: int, degree: int) -> PassivePitchProblem:
    """Prescribed roll with a parallel roll spring (k_r designed); the Floquet margin is checked per start
    (flapopt.design.actuator_codesign.roll_spring_baseline), not constrained."""
    return PassivePitchProblem(hawkmoth_with_axis("leading_edge"), PassivePitchSpec(roll_spring=True,
                               stability_margin=None), intervals=intervals, degree=degree,
                               ipopt_options={"ipopt.max_iter": 300})


def spring_summary(plain, intervals: int, degree: int) -> dict:
    """The best-spring baseline (``summary["baselines"]["prescribed_roll_best_roll_spring"]``): its optimum over
    :data:`~flapopt.design.actuator_codesign.BASELINE_STARTS`, and the same problem at k_r = 0 against ``plain``
    (the prescribed-roll optimum)."""
    qp = spring_problem(intervals, degree)
    qs, rows = roll_spring_baseline(qp, margin=PassivePitchSpec().stability_margin)
    s = summarise(qp, qs)
    k_r = s["roll_spring_stiffness_Nm_per_rad"]
    s["roll_spring_natural_frequency_hz"] = math.sqrt(k_r / qp.model.inertia[0]) / 2 / math.pi  # the roll axis alone
    s["starts"] = rows
    # k_r = 0 from the plain baseline's own start: the same NLP as the plain one (the spring variable aside)
    z = qp.solve(qp.start(**PLAIN_START), fix={"roll_spring_stiffness": 0.0}, recheck=False)
    s["zero_spring_power_rms_W"] = qp.power_rms_nlp(z) if z.converged else None
    s["zero_spring_vs_prescribed_roll_rel"] = (s["zero_spring_power_rms_W"] / plain.summary["power_rms_W"] - 1
                                               if z.converged else None)
    s["objective_kind"] = "RMS of the roll drive's power, prescribed harmonic roll, roll spring k_r in parallel"
    return s


def savings(power_W: float, baselines: dict) -> list[dict]:
    """1 − P / P_baseline against each baseline, in the order given (the best comparable one first)."""
    return [{"against": name, "baseline_power_rms_W": b["power_rms_W"], "power_rms_W": power_W,
             "saving_rel": 1 - power_W / b["power_rms_W"]} for name, b in baselines.items()]


def codesign(kind: str, pp, ps, intervals: int, degree: int):
    ap = codesign_problem(kind, intervals, degree)
    return ap, ap.solve(ap.start_from(ps, pp))


def dc_summary(pp, ps, intervals: int, degree: int) -> dict:
    """The DC-motor co-design's summary (``summary["dc_motor"]``)."""
    dp, dsol = codesign("dc", pp, ps, intervals, degree)
    s = summarise(dp, dsol)
    s["objective_kind"] = "mean electrical power V i (copper loss included, regenerative)"
    s["motor"] = dp.spec.motor.name
    return s


def _compile(kind: str, intervals: int, degree: int) -> None:
    # its kernels land in the on-disk cache (flapopt.cache)
    spring_problem(intervals, degree) if kind == "spring" else codesign_problem(kind, intervals, degree)


def _result(job):
    try:
        return job.result()
    except TaskFailed:  # the cache stays cold: the problem is built (and compiled) where it is needed
        return None


SWEPT = (("transmission", "actuator_stiffness"), ("actuator_stiffness", "transmission"))


def branch(ap, sol, name: str, other: str, n: int) -> list[dict]:
    """Power vs ``name`` (``other`` held at the optimum), the drive, hinge and ω₁ re-optimised: one
    warm-started branch (flapopt.ocp.continuation, as ocp.sweep)."""
    P = sol.variables
    lo, hi = ap.ocp.declared(name).lower[0], ap.ocp.declared(name).upper[0]
    vals = [v for v in P[name] * np.geomspace(0.25, 4.0, n | 1) if lo <= v <= hi]

    def step(v, warm):
        fix = {name: v, other: P[other]}
        return ap.nlp.solve(warm=warm, fix=fix) if warm is not None else ap.nlp.solve(guess=sol, fix=fix)

    res = continuation(step, vals, anchor=vals[len(vals) // 2], start=sol, max_failures=2)
    return [{"value": float(v), "success": s.success,
             "power_rms_W": ap.scales.power_W * math.sqrt(s.objective) if s.converged else None,
             "floquet_max_abs": s.floquet_max_abs if s.converged else None} for v, s in res]


def sweeps(ap, sol, n: int) -> dict:
    """Power vs transmission (k_a held at the optimum) and vs actuator stiffness (T held): :func:`branch`
    each, the first in a forked process beside the second (independent branches: the same points)."""
    first = start_forked(lambda: branch(ap, sol, *SWEPT[0], n))
    out = {}
    with progress(total=len(SWEPT), desc="actuator_codesign: sweeps", unit="branch") as bar:
        second = branch(ap, sol, *SWEPT[1], n)
        bar.update(1)
        try:
            out[SWEPT[0][0]] = first.result()
        except TaskFailed:  # computed here instead
            out[SWEPT[0][0]] = branch(ap, sol, *SWEPT[0], n)
        bar.update(1)
    out[SWEPT[1][0]] = second
    return out


def linear_design(pp, ps, n: int, d: int, ahead: dict) -> tuple:
    """The linear co-design, its tie-break and the ridge: (problem, tie-broken solution, anchor, summary).

    First stage: the optimum from the passive optimum's start, and the other local optimum known, the stiff
    wing (ω₁ at its upper bound, the DC and roll-spring optima's choice; reached with ω₁ held there, then
    freed): the cheaper of the two that succeed (re-checks included). The anchor is the first-stage problem
    re-optimised at the tie-broken (T, k_a): the centre of the reduced Hessian and of the sweeps."""
    if "linear" in ahead:
        _result(ahead.pop("linear"))
    ap, sol = codesign("linear", pp, ps, n, d)
    held = ap.solve(warm=sol, fix={"natural_frequency": 2 * math.pi * ap.spec.natural_frequency_bounds_hz[1]},
                    recheck=False)
    stiff = ap.solve(warm=held) if held.converged else held
    other = {"converged": stiff.converged, "success": stiff.success, "reasons": list(stiff.reasons),
             "power_rms_W": ap.power_rms_nlp(stiff) if stiff.converged else None,
             "natural_frequency_hz": float(stiff.variables["natural_frequency"]) / 2 / math.pi,
             "resimulation_max_drift": stiff.checks.get("resimulation", {}).get("max_drift")}
    other["chosen"] = bool(stiff.success and (not sol.success or other["power_rms_W"] < ap.power_rms_nlp(sol)))
    if other["chosen"]:
        sol = stiff
    if "tie_break" in ahead:
        _result(ahead.pop("tie_break"))
    tb = codesign_problem("tie_break", n, d)
    tsol, info = tie_break(ap, sol, tb)
    first = summarise(ap, sol)
    summary = summarise(tb, tsol)
    summary["objective_kind"] = ("lexicographic: (1) RMS of the actuator drive power Θ V δ̇ (mechanical; no electrical "
                                 "loss model), (2) least actuator utilisation within the power tolerance")
    summary["power_optimum_first_stage"] = {k: first.get(k) for k in (
        "success", "power_rms_W", "transmission_rad_per_m", "actuator_stiffness_N_per_m", "natural_frequency_hz",
        "stroke_max_m", "voltage_max_V", "active_bounds", "floquet_max_abs")}
    summary["power_optimum_first_stage"]["stiff_wing_local_optimum"] = other
    anchor = None
    if tsol.converged:
        P = tsol.variables
        fix = {"transmission": P["transmission"], "actuator_stiffness": P["actuator_stiffness"]}
        anchor = solve_on_ridge(ap, sol, fix, branch_bounds(ap, sol))
        info["ridge_hessian"] = ridge_hessian(ap, anchor) if anchor.converged else None
        # the ridge from the first stage's T (its stroke limit) to beyond the tie-break's
        Ts = np.geomspace(sol.variables["transmission"], 2.5 * P["transmission"], 9)
        info["ridge"] = ridge_samples(ap, sol, Ts, reference_W=info["power_optimum_W"])
        info["ridge_invariant_roll_stiffness_Nm_per_rad"] = P["actuator_stiffness"] / P["transmission"] ** 2
    summary["design_tie_break"] = info
    return ap, tsol, anchor, summary


def main(argv=None) -> int:
    args = parse_args(argv)
    out = output_directory(args.out)
    n, d = args.intervals, args.degree
    # independent pieces in forked processes (the same NLPs and starts, so the same optima): the co-design
    # problems' kernels compile into the on-disk cache while this process finds the passive optimum; then the
    # DC co-design runs beside the linear one and its sweeps, the roll-spring baseline beside the passive optimum
    compiled = os.environ.get("FLAPOPT_KERNELS", "compiled") == "compiled"
    ahead = {k: start_forked(lambda k=k: _compile(k, n, d)) for k in (*KINDS, "tie_break")} if compiled else {}
    with phase("actuator_codesign: passive-pitch optimum"):
        pp, ps = passive_optimum(n, d)
    spring_job = start_forked(lambda: spring_summary(ps, n, d))
    if "dc" in ahead:
        _result(ahead.pop("dc"))
    dc_job = start_forked(lambda: dc_summary(pp, ps, n, d))
    with phase("actuator_codesign: linear-actuator co-design and tie-break"):
        ap, sol, anchor, summary = linear_design(pp, ps, n, d, ahead)
    summary["dc_motor"] = None  # its place in summary.json; filled below
    summary["prescribed_roll_passive_pitch"] = {k: ps.summary[k] for k in ("power_rms_W", "roll_torque_rms_Nm")}
    with phase("actuator_codesign: roll-spring baseline"):
        spring = _result(spring_job)
        spring = spring if spring is not None else spring_summary(ps, n, d)
    plain = {k: summarise(pp, ps)[k] for k in ("success", "power_rms_W", "roll_torque_rms_Nm", "roll_amplitude_deg",
                                                "floquet_max_abs", "active_bounds")} | {"roll_spring": "none"}
    summary["baselines"] = {"prescribed_roll_best_roll_spring": spring, "prescribed_roll": plain}
    summary["savings"] = savings(summary["power_rms_W"], {k: summary["baselines"][k] for k in
                                                          ("prescribed_roll_best_roll_spring", "prescribed_roll")})
    summary["linear_actuator_parameters"] = {"mass_kg": ap.spec.linear.mass, "force_per_volt_N_per_V":
                                             ap.spec.linear.force_per_volt, "voltage_max_V": ap.spec.linear.voltage_max,
                                             "stroke_max_m": ap.spec.linear.stroke_max, "source": ap.spec.linear.source}
    if not args.no_figures and sol.success and anchor is not None and anchor.converged:
        sw = sweeps(ap, anchor, args.sweep_points)
        summary["sweeps"] = sw
        summary["figures"] = [plot(out, ap, anchor, sw)]
    with phase("actuator_codesign: DC-motor co-design"):
        dc = _result(dc_job)
    summary["dc_motor"] = dc if dc is not None else dc_summary(pp, ps, n, d)
    with_provenance(summary)  # versions, commit, command line, times
    write_text(out / "summary.json", json.dumps(summary, indent=2, default=float))  # whole or not at all
    write_text(out / "solution.json", sol.to_json())
    if args.json:
        print(json.dumps(summary, indent=2, default=float))
    else:
        for k in ("status", "success", "power_rms_W", "lift_to_weight", "floquet_max_abs", "transmission_rad_per_m",
                  "actuator_stiffness_N_per_m", "utilisation", "roll_natural_frequency_hz", "natural_frequency_hz",
                  "active_bounds"):
            print(f"{k:32s} {summary.get(k)}")
        for sv in summary["savings"]:
            base = sv["baseline_power_rms_W"]
            print(f"{'saving vs ' + sv['against']:32s} {sv['saving_rel']:.4f} (baseline {base:.6g} W)")
        print(f"{'dc electrical_power_mean_W':32s} {summary['dc_motor'].get('electrical_power_mean_W')}")
        print(f"wrote {out}/summary.json")
    return 0


def plot(out, ap, sol, sw) -> str:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    P = sol.variables
    I_roll = ap.model.inertia[0]
    f, w1 = sol.parameters["frequency_hz"], P.get("natural_frequency", math.nan) / 2 / math.pi
    fig, ax = plt.subplots(1, 2, figsize=(11, 4))
    for a, name, unit in ((ax[0], "transmission", "rad/m"), (ax[1], "actuator_stiffness", "N/m")):
        rows = [r for r in sw[name] if r["success"]]
        a.loglog([r["value"] for r in rows], [r["power_rms_W"] for r in rows], "o-", label="re-optimised")
        a.axvline(P[name], color="k", ls=":", label="tie-broken design")
        # where the actuator-wing roll oscillator sqrt(k_a/T² / I_xx) is at f and at the wing's ω₁
        marks = ((f, "--", f"roll resonance = f ({f:g} Hz)"), (w1, "-.", f"roll resonance = ω₁ ({w1:.0f} Hz)"))
        for freq, style, lab in marks:
            K = I_roll * (2 * math.pi * freq) ** 2
            x = math.sqrt(P["actuator_stiffness"] / K) if name == "transmission" else K * P["transmission"] ** 2
            a.axvline(x, color="r", ls=style, label=lab)
        a.set_xlabel(f"{name} ({unit})")
        a.set_ylabel("RMS drive power (W)")
        a.grid(True, which="both", alpha=0.3)
        a.legend(fontsize=7)
    fig.suptitle("Linear actuator + passive pitch + elastic wing: power vs transmission and stiffness")
    fig.tight_layout()
    path = out / "resonance_sweeps.png"
    save_figure(fig, path, dpi=120)
    plt.close(fig)
    return str(path)


# -- batch interface ---------------------------------------------------------------------------------------

#: The ``[fixed]`` settings of ``build_problem``, checked by flapopt batch before the problem is built.
FIXED_INFO = grid_rules((MIN_INTERVALS, MAX_INTERVALS), DEGREE_RANGE)


class _BatchActuator:
    """The linear-actuator co-design in the batch protocol; ``transmission_rad_per_m`` may be fixed.

    A case succeeds as the script's optimum does, re-checks included (``recheck=True``).
    """

    parameters = {"frequency_hz": 25.0, "body_mass_kg": 1.648e-3, "damping_ratio": 0.01,
                  "transmission_rad_per_m": None}
    # the ranges are the problem's own declarations: the fixed parameters' (flapopt.design.declarations), T's the
    # linear actuator's design range (ActuatorSpec().linear.transmission_bounds)
    parameter_info = batch_parameter_info(
        frequency_hz="frequency_hz", body_mass_kg="body_mass", damping_ratio="damping_ratio",
        transmission_rad_per_m=Quantity(ActuatorSpec().linear.transmission_bounds, "rad/m"))
    default_time_limit_s = 300.0

    def __init__(self, intervals: int = 40, degree: int = 3):
        self.pp, self.ps = passive_optimum(intervals, degree)
        self.ap = ActuatorCodesignProblem(hawkmoth_with_axis("leading_edge"), ActuatorSpec(), intervals=intervals,
                                          degree=degree, ipopt_options={"ipopt.max_iter": 500})

    def solve(self, params: dict, *, start: int = 0, seed: int = 0, max_iter=None, warm_start=None):
        unknown = set(params) - set(self.parameters)
        if unknown:
            raise ValueError(f"unknown parameter(s): {sorted(unknown)}; allowed: {sorted(self.parameters)}")
        pars = self.ap.parameters(body_mass=params.get("body_mass_kg"), frequency_hz=params.get("frequency_hz"),
                                  damping_ratio=params.get("damping_ratio"))
        T = params.get("transmission_rad_per_m")
        rng = np.random.default_rng([seed, start])
        T0 = T or float(rng.uniform(1500, 3500))
        w0 = self.ap.start_from(self.ps, self.pp, transmission=T0, parameters=pars)
        return self.ap.solve(w0, parameters=pars, fix=None if T is None else {"transmission": T}, max_iter=max_iter,
                             recheck=True)


def build_problem(**settings):
    """Factory for ``flapopt batch``: settings ``intervals``, ``degree`` (see :data:`FIXED_INFO`)."""
    return _BatchActuator(**settings)


build_problem.fixed_info = FIXED_INFO


if __name__ == "__main__":
    sys.exit(run(main))
