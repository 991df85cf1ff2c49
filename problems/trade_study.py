"""Design trades for the hover-power problem: what stiffness, frequency and pitch cost in power.

    python problems/trade_study.py [--json] [--out results/trade_study]

1. Hawkmoth (Table 5.1 wing, one mode): the best stable optimum, then P_RMS versus the wing's
   natural frequency and versus the flapping frequency, kinematics (and ω₁) re-optimised at each
   point by warm-started continuation along the branch of the optimum.
2. Pareto front of P_RMS against the maximum pitch amplitude (ε-constraint).
3. The three insect presets side by side (rigid wings, Ch. 4 planforms): minimum-power hover
   kinematics, power per body mass.
"""

from __future__ import annotations

import json
import math

import numpy as np

from flapopt.cli._script import Parser, figures_flag, output_directory, run, save_figure, with_provenance, write_text
from flapopt.design.hover import HoverProblem, HoverSpec, summarise
from flapopt.design.hover_search import global_search
from flapopt.design.hover_sweeps import pareto_bound, sweep_natural_frequency, sweep_parameter
from flapopt.model.presets import preset


def main(argv=None) -> int:
    ap = Parser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default="results/trade_study", help="output directory")
    figures_flag(ap, "skip the figure (trade_study.png)", aliases=())
    ap.add_argument("--json", action="store_true", help="print the summary as JSON")
    args = ap.parse_args(argv)
    out = output_directory(args.out)

    # 1. hawkmoth: optimum, then sweeps along its branch
    moth = HoverProblem(ipopt_options={"ipopt.max_iter": 150})
    best = global_search(moth, starts=8, seed=0).best
    base = summarise(moth, best)
    vs_w1 = sweep_natural_frequency(moth, best, np.geomspace(60.0, 400.0, 16), with_summary=True)
    vs_f = sweep_parameter(moth, best, "frequency_hz", np.linspace(18.0, 36.0, 10))

    # 2. Pareto front: power against the largest pitch amplitude allowed
    front = pareto_bound(moth, best, "pitch_amplitude", np.radians(np.linspace(40.0, 68.0, 8)))

    # 3. the three presets side by side (rigid wings: the seed gives modes only for the hawkmoth)
    presets = {}
    for name in ("hawkmoth-ch4", "bumblebee", "fruitfly"):
        insect = preset(name)
        hp = HoverProblem(insect, HoverSpec(elastic=False), intervals=30)
        r = hp.solve(hp.start(roll_amplitude=math.radians(60), pitch_amplitude=math.radians(45)))
        s = summarise(hp, r)
        presets[name] = {k: s[k] for k in ("status", "success", "roll_amplitude_deg", "pitch_amplitude_deg",
                                           "pitch_phase_rad", "power_rms_W", "lift_to_weight", "active_bounds")}
        presets[name]["power_rms_per_body_mass_W_per_kg"] = 2 * s["power_rms_W"] / insect.body_mass
        presets[name]["wing_length_mm"] = insect.wing.planform.span * 1e3

    summary = {"hawkmoth_optimum": {k: base[k] for k in ("natural_frequency_hz", "power_rms_W", "compliance_ratio")},
               "power_vs_natural_frequency": vs_w1, "power_vs_flapping_frequency": vs_f,
               "pareto_power_vs_pitch_amplitude": front, "presets": presets}
    if not args.no_figures:
        _plot(out, vs_w1, vs_f, front)
    with_provenance(summary)  # versions, commit, command line, times
    write_text(out / "summary.json", json.dumps(summary, indent=1, default=float))  # whole or not at all
    if args.json:
        print(json.dumps(summary, indent=1, default=float))
    else:
        print(f"hawkmoth optimum: {summary['hawkmoth_optimum']}")
        for name, row in presets.items():
            print(f"{name:14s} P_RMS/m = {row['power_rms_per_body_mass_W_per_kg']:.1f} W/kg, "
                  f"alpha0 = {row['roll_amplitude_deg']:.1f} deg, beta0 = {row['pitch_amplitude_deg']:.1f} deg")
        print(f"wrote {out}/summary.json")
    return 0


def _plot(out, vs_w1, vs_f, front):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(1, 3, figsize=(13, 3.6))
    ok = [r for r in vs_w1 if r["success"]]
    ax[0].plot([r["natural_frequency_hz"] for r in ok], [r["power_rms_W"] for r in ok], "o-")
    ax[0].set(xscale="log", xlabel="ω₁/2π (Hz)", ylabel="P_RMS (W)", title="re-optimised kinematics")
    ok = [r for r in vs_f if r["success"]]
    ax[1].plot([r["frequency_hz"] for r in ok], [r["power_rms_W"] for r in ok], "o-")
    ax[1].set(xlabel="flapping frequency (Hz)", ylabel="P_RMS (W)", title="kinematics and ω₁ re-optimised")
    ok = [r for r in front if r["success"]]
    ax[2].plot([math.degrees(r["value"]) for r in ok], [r["power_rms_W"] for r in ok], "o-")
    ax[2].set(xlabel="max pitch amplitude (deg)", ylabel="P_RMS (W)", title="Pareto front (ε-constraint)")
    fig.tight_layout()
    save_figure(fig, out / "trade_study.png", dpi=120)
    plt.close(fig)


if __name__ == "__main__":
    raise SystemExit(run(main))
