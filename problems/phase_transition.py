"""Minimum-time stroke-deviation phase transitions, and the seed's Ch. 4 steering studies.

    python problems/phase_transition.py [--target-yaw-rate-deg-s 800] [--torque-limit-Nm X]
                                        [--intervals 40] [--free-start] [--single-start]
                                        [--no-seed-studies] [--json]

The Table 4.1 hawkmoth (rigid wings, x_s = b, γ₀ = 10°) with its body pinned about the yaw axis
(I_ZZ,B = 2.43e-7 kg·m²). The full nonlinear two-wing model (flapopt.design.phase_transition) is solved
with free final time for

(a) the minimum time to reach the target body yaw rate and return to a symmetric steady wingbeat;
(b) the minimum time to move the phases from π to 5π/4 (right) and 3π/4 (left), the seed's
    transition, and the minimum peak torque for that transition in the seed's duration (1 wingbeat);

under the deviation-actuator torque bound (default: the peak torque of the seed's quintic), each from
several starts (flapopt.design.transition_search: the best, how many starts reached it, the spread of the
distinct optima; ``--single-start`` for one start). The
seed studies (order decomposition, Fig. 4.5–4.7, 4.9–4.11, the 0.2 % and 800 °/s claims) are
computed on the way. Writes results/phase_transition/: summary.json and the figures.
"""

from __future__ import annotations

import json
import math
import pathlib
import sys

import numpy as np

from flapopt.analysis.steering import (
    SteeringModel,
    body_forces_wingbeat,
    linearisation_error,
    phase_sweep,
    two_wing_averages,
    vertical_force_share,
)
from flapopt.analysis.transients import (
    RAD_S_TO_DEG_S,
    impulse_sweep,
    peak_actuator_torque,
    scaling_study,
    two_wing_yaw_rate,
    yaw_rate_sweep,
)
from flapopt.cli._script import (
    MAX_INTERVALS,
    Parser,
    check_intervals,
    figures_flag,
    output_directory,
    run,
    save_figure,
    with_provenance,
    write_text,
)
from flapopt.design.phase_transition import PhaseTransitionProblem, TransitionSpec, summarise
from flapopt.design.transition_search import multistart, report
from flapopt.model.presets import bumblebee, fruitfly, hawkmoth_ch4


def parse_args(argv=None):
    p = Parser(description=__doc__.splitlines()[0])
    p.add_argument("--target-yaw-rate-deg-s", type=float, default=800.0, help="body yaw rate to reach (0 < |.| <= 1e4)")
    p.add_argument("--torque-limit-Nm", type=float, default=None,
                   help="deviation actuator torque bound (default: peak torque of the seed's quintic)")
    p.add_argument("--intervals", type=int, default=40, help=f"collocation intervals (2..{MAX_INTERVALS})")
    p.add_argument("--degree", type=int, default=3, help="Radau collocation degree (1..9)")
    p.add_argument("--phase-rate-bound-rad-s", type=float, default=None,
                   help="|dphi/dt| bound, finite and > 0 (default omega/2)")
    p.add_argument("--free-start", action="store_true", help="the start instant in the wingbeat is free")
    p.add_argument("--out", default="results/phase_transition", help="output directory")
    figures_flag(p)
    p.add_argument("--no-seed-studies", action="store_true", help="only the optimal-control problems")
    p.add_argument("--single-start", action="store_true",
                   help="solve (a) and (b) from the default start only, instead of the multistart "
                        "(quintics of 1, 2, 3 wingbeats, excursions x0.5, 1, 2; 8 start phases with --free-start)")
    p.add_argument("--json", action="store_true", help="print the summary as JSON")
    a = p.parse_args(argv)
    check_intervals(p, a.intervals, a.degree)
    if a.torque_limit_Nm is not None and not (math.isfinite(a.torque_limit_Nm) and 0 < a.torque_limit_Nm <= 1.0):
        p.error(f"--torque-limit-Nm must be finite and in (0, 1] N·m, got {a.torque_limit_Nm}")
    if not (math.isfinite(a.target_yaw_rate_deg_s) and 0 < abs(a.target_yaw_rate_deg_s) <= 1e4):
        p.error(f"--target-yaw-rate-deg-s must be finite with 0 < |value| <= 1e4, got {a.target_yaw_rate_deg_s}")
    if a.phase_rate_bound_rad_s is not None and not (math.isfinite(a.phase_rate_bound_rad_s)
                                                     and a.phase_rate_bound_rad_s > 0):
        p.error(f"--phase-rate-bound-rad-s must be finite and > 0, got {a.phase_rate_bound_rad_s}")
    return a


def main(argv=None) -> int:
    args = parse_args(argv)
    out = output_directory(args.out)
    common = {"phase_rate_bound": args.phase_rate_bound_rad_s, "free_start": args.free_start,
              "target_yaw_rate": math.radians(args.target_yaw_rate_deg_s)}

    # 1. the seed's quintic transition (right π → 5π/4, left π → 3π/4, one wingbeat) on the full model
    move = PhaseTransitionProblem(TransitionSpec(kind="phase", **common), intervals=args.intervals,
                                  degree=args.degree)
    prof, T_q = move.quintic_profile(move.T_wb)
    quintic = move.evaluate_profile(prof, T_q)
    limit = args.torque_limit_Nm or quintic["peak_torque"]
    q_json = {"time_s": T_q, "peak_deviation_torque_Nm": quintic["peak_torque"],
              "final_yaw_rate_deg_s": quintic["final_yaw_rate"] * RAD_S_TO_DEG_S}

    # 2. (a) minimum time to the target yaw rate and back to a symmetric steady wingbeat
    grid = {"intervals": args.intervals, "degree": args.degree}
    yaw = PhaseTransitionProblem(TransitionSpec(kind="yaw_rate", **common), **grid)
    search_a = None if args.single_start else multistart(yaw, torque_limit=limit)
    sol_a = yaw.solve(torque_limit=limit) if search_a is None else search_a["best"]
    res_a = summarise(yaw, sol_a)
    if search_a is not None:
        res_a["multistart"] = report(search_a)
    res_a["resimulated_final_yaw_rate_deg_s"] = yaw.resimulate(sol_a)["final_yaw_rate"] * RAD_S_TO_DEG_S
    phi_end = float(sol_a["solution"]["x_start"][-1, 0])
    res_a["final_phase_rad"] = phi_end
    res_a["steady_peak_torque_after_Nm"] = peak_actuator_torque(yaw.model, phi_end, phi_end, 1.0)
    # the same problem with the quintic's own final yaw rate as target: same torque, same yaw rate
    yaw_q = PhaseTransitionProblem(TransitionSpec(kind="yaw_rate", **{**common, "target_yaw_rate":
                                                                      quintic["final_yaw_rate"]}), **grid)
    res_aq = summarise(yaw_q, yaw_q.solve(torque_limit=limit))
    res_aq["shorter_than_quintic_percent"] = 100.0 * (1.0 - res_aq["transition_time_s"] / T_q)

    # 3. (b) minimum time for the seed's phase move, and minimum torque in the seed's duration
    search_b = None if args.single_start else multistart(move, torque_limit=limit)
    sol_b = move.solve(torque_limit=limit) if search_b is None else search_b["best"]
    res_b = summarise(move, sol_b)
    if search_b is not None:
        res_b["multistart"] = report(search_b)
    res_b["resimulated_final_yaw_rate_deg_s"] = move.resimulate(sol_b)["final_yaw_rate"] * RAD_S_TO_DEG_S
    sol_bt = move.solve(duration=T_q)
    res_bt = summarise(move, sol_bt)
    steady = {f"{ph:.4f}": peak_actuator_torque(move.model, ph, ph, 1.0)
              for ph in (move.spec.phi0, move.spec.phif_right, move.spec.phif_left)}
    floor = max(steady.values())  # the steady wingbeats before and after need this torque anyway
    res_b["shorter_than_quintic_percent"] = 100.0 * (1.0 - sol_b["T"] / T_q)
    q_peak = quintic["peak_torque"]
    res_bt["less_torque_than_quintic_percent_transition_window"] = 100.0 * (1.0 - sol_bt["peak_torque"] / q_peak)
    res_bt["less_torque_than_quintic_percent_with_steady_wingbeats"] = 100.0 * (
        1.0 - max(sol_bt["peak_torque"], floor) / max(q_peak, floor))
    res_bt["steady_wingbeat_peak_torque_Nm"] = steady

    summary = {
        "status": res_a["status"], "transition_time_s": res_a["transition_time_s"],
        "transition_wingbeats": res_a["transition_wingbeats"], "target_yaw_rate_deg_s": args.target_yaw_rate_deg_s,
        "final_yaw_rate_deg_s": res_a["final_yaw_rate_deg_s"],
        "peak_deviation_torque_Nm": res_a["peak_deviation_torque_Nm"],
        "torque_limit_Nm": limit, "quintic": q_json, "yaw_rate_problem": res_a,
        "yaw_rate_problem_at_quintic_yaw_rate": res_aq,
        "phase_move_min_time": res_b, "phase_move_min_torque_at_quintic_duration": res_bt,
        "intervals": args.intervals, "degree": args.degree, "phase_rate_bound_rad_s": move.rate_bound,
    }

    # 4. the seed studies (Ch. 4)
    if not args.no_seed_studies:
        summary["seed_studies"] = seed_studies(out, plots=not args.no_figures)
    if not args.no_figures:
        plot_transitions(out, move, yaw, sol_a, sol_b, sol_bt, prof, T_q, limit)
    with_provenance(summary)  # versions, commit, command line, times
    write_text(out / "summary.json", json.dumps(summary, indent=2))  # whole or not at all
    if args.json:
        print(json.dumps(summary, indent=2))
    else:
        print(f"(a) {res_a['status']}: {res_a['transition_wingbeats']:.3f} wingbeats to "
              f"{res_a['final_yaw_rate_deg_s']:.0f} deg/s; quintic: 1 wingbeat, "
              f"{q_json['final_yaw_rate_deg_s']:.0f} deg/s")
        print(f"(b) min time {res_b['transition_wingbeats']:.3f} wingbeats "
              f"({res_b['shorter_than_quintic_percent']:.1f} % shorter); min torque in 1 wingbeat "
              f"{sol_bt['peak_torque']:.3e} N·m vs {q_peak:.3e}")
    ok = all(r["success"] for r in (res_a, res_aq, res_b, res_bt))
    return 0 if ok else 1


def seed_studies(out: pathlib.Path, plots: bool = True) -> dict:
    """Order decomposition, Fig. 4.5–4.7, 4.9–4.11, the 0.2 % and 800 °/s checks (JSON numbers)."""
    m = SteeringModel(hawkmoth_ch4())
    phases = np.linspace(0.0, 2.0 * math.pi, 100, endpoint=False)
    lin = linearisation_error(m, np.linspace(0.0, 2.0 * math.pi, 8, endpoint=False))
    share = vertical_force_share(m, phases)
    sweep = phase_sweep(m, phases)
    f45 = body_forces_wingbeat(m)
    bil = two_wing_averages(m, 0.75 * math.pi, 0.75 * math.pi)
    uni = two_wing_averages(m, 1.25 * math.pi, 0.75 * math.pi)
    imp = {n: impulse_sweep(m, 0.0, phases, n, n_sub=100) for n in (1, 5)}
    yaw = {n: yaw_rate_sweep(m, phases, wingbeats=n, n_sub=100) for n in (1, 5)}
    scal = scaling_study([hawkmoth_ch4(), bumblebee(), fruitfly()], phases, n_sub=100)
    chk = two_wing_yaw_rate(m, math.pi, 1.25 * math.pi, 0.75 * math.pi, 1.0)
    at = {n: yaw_rate_sweep(m, [1.25 * math.pi], wingbeats=n) for n in (1, 5)}
    nd_aero = np.abs(m.nondim_moment(sweep["first"]["moment_aero"])).max(0)
    res = {
        "linearisation_error_gamma0_10deg": lin,
        "fig_4_5_mean_force_body_N": {k: f45[k].mean(axis=0).tolist() for k in ("zeroth", "first", "total")},
        "vertical_force_share_max_first_order": share["max_share_first"],
        "vertical_force_share_max_full_model": share["max_share_deviation"],
        "lift_to_weight_zeroth_order_two_wings": share["lift_to_weight_zeroth"],
        "mean_inertial_moment_max_abs_Nm": {o: float(np.abs(sweep[o]["moment_inertial"]).max())
                                            for o in ("zeroth", "first")},
        "mean_aero_moment_first_order_nd_max_abs": nd_aero.tolist(),
        "bilateral_3pi4_mean_moment_body_Nm": bil["moment_aero"].tolist(),
        "unilateral_5pi4_3pi4_mean_moment_body_Nm": uni["moment_aero"].tolist(),
        "fig_4_9_max_abs_nd": {f"N{n}": {k: np.abs(v[k + "_nd"]).max(0).tolist() for k in ("aero", "inertial", "total")}
                               for n, v in imp.items()},
        "fig_4_10": {"names": scal["names"], "R_m": scal["R_m"].tolist(), "max_ratio": scal["max_ratio"].tolist(),
                     "rms_ratio": scal["rms_ratio"].tolist()},
        "fig_4_11_single_wing_deg_s_at_5pi4": {
            f"N{n}": {k: float(v[k][0]) * RAD_S_TO_DEG_S for k in ("aero", "inertial", "total")}
            for n, v in at.items()},
        "yaw_800_check_two_wings_deg_s": {k: v * RAD_S_TO_DEG_S for k, v in chk.items()
                                          if k != "peak_actuator_torque_Nm"},
        "yaw_800_check_peak_torque_Nm": chk["peak_actuator_torque_Nm"],
    }
    if plots:
        plot_seed(out, m, phases, f45, sweep, imp, yaw, scal)
    return res


def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def plot_seed(out, m, phases, f45, sweep, imp, yaw, scal):
    plt = _plt()
    lab = ("$X_B$", "$Y_B$", "$Z_B$")
    fig, ax = plt.subplots(1, 3, figsize=(12, 3.5))
    for i in range(3):
        for k in ("zeroth", "first", "total"):
            ax[i].plot(f45["t_over_T"], f45[k][:, i], label=k)
        ax[i].set(xlabel="t/T", ylabel=f"F {lab[i]} (N)")
    ax[0].legend()
    fig.suptitle("Fig. 4.5: one-wing aerodynamic force, body frame, $\\phi_\\gamma = \\pi/2$")
    fig.tight_layout()
    save_figure(fig, out / "fig_4_5_forces.png", dpi=120)
    plt.close(fig)
    fig, ax = plt.subplots(1, 2, figsize=(10, 3.5))
    for i, a in enumerate("XYZ"):
        ax[0].plot(phases, m.nondim_moment(sweep["first"]["moment_aero"])[:, i], label=f"$\\tilde M_{a}$")
        ax[1].plot(phases, m.nondim_momentum(sweep["first"]["momentum"])[:, i], label=f"$\\tilde H_{a}$ (1st)")
        ax[1].plot(phases, m.nondim_momentum(sweep["full"]["momentum"])[:, i], "--", label=f"$\\tilde H_{a}$ (full)")
    ax[0].set(xlabel="$\\phi_\\gamma$ (rad)", title="Fig. 4.6: first-order mean aero moments")
    ax[1].set(xlabel="$\\phi_\\gamma$ (rad)", title="Fig. 4.7: mean wing angular momentum")
    ax[0].legend()
    ax[1].legend(fontsize=7)
    fig.tight_layout()
    save_figure(fig, out / "fig_4_6_4_7_averages.png", dpi=120)
    plt.close(fig)
    fig, ax = plt.subplots(2, 3, figsize=(12, 6), sharex=True)
    for r, n in enumerate((1, 5)):
        for i, a in enumerate("XYZ"):
            for k in ("aero", "inertial", "total"):
                ax[r, i].plot(phases, imp[n][k + "_nd"][:, i], label=k)
            ax[r, i].set(title=f"$\\tilde J_{a}$, N = {n}", xlabel="$\\phi_f$ (rad)")
    ax[0, 0].legend()
    fig.tight_layout()
    save_figure(fig, out / "fig_4_9_impulses.png", dpi=120)
    plt.close(fig)
    fig, ax = plt.subplots(1, 2, figsize=(10, 3.5))
    for i, a in enumerate("XYZ"):
        ax[0].plot(scal["R_m"] * 1e3, scal["max_ratio"][:, i], "o-", label=a)
        ax[1].plot(scal["R_m"] * 1e3, scal["rms_ratio"][:, i], "o-", label=a)
    ax[0].set(xlabel="R (mm)", ylabel="max|J_in| / max|J_aero|", xscale="log")
    ax[1].set(xlabel="R (mm)", ylabel="rms J_in / rms J_aero", xscale="log")
    ax[0].legend()
    fig.tight_layout()
    save_figure(fig, out / "fig_4_10_scaling.png", dpi=120)
    plt.close(fig)
    fig, ax = plt.subplots(1, 2, figsize=(10, 3.5))
    for c, n in enumerate((1, 5)):
        for k in ("aero", "inertial", "total"):
            ax[c].plot(phases, yaw[n][k] * RAD_S_TO_DEG_S, label=k)
        ax[c].axhline(800, color="k", lw=0.5)
        ax[c].set(title=f"Fig. 4.11: one-wing $\\omega_{{Z,B}}$, N = {n}", xlabel="$\\phi_f$ (rad)", ylabel="deg/s")
    ax[0].legend()
    fig.tight_layout()
    save_figure(fig, out / "fig_4_11_yaw_rate.png", dpi=120)
    plt.close(fig)


def plot_transitions(out, move, yaw, sol_a, sol_b, sol_bt, prof, T_q, limit):
    plt = _plt()
    fig, ax = plt.subplots(5, 1, figsize=(8, 12), sharex=True)
    qe = move.evaluate_profile(prof, T_q)
    cases = [("(a) yaw-rate min time", yaw, sol_a), ("(b) phase min time", move, sol_b),
             ("(b) min torque, 1 wingbeat", move, sol_bt)]
    for name, pb, s in cases:
        sol = s["solution"]
        t = sol["t"] / pb.T_wb
        ax[0].plot(t, sol["x"][:, 0], label=f"{name} R")
        ax[0].plot(t, sol["x"][:, 2], "--", label=f"{name} L")
        gam = pb.spec.amplitude * np.sin(pb.omega * sol["t"] + s["start_phase"] + sol["x"][:, 0])
        ax[1].plot(t, np.degrees(gam), label=name)
        ax[2].plot(t, s["node_torque"][:, 0] * 1e3, label=f"{name} R")
        ax[3].plot(t, sol["yaw_rate"] * 180 / math.pi, label=name)
        # yaw impulses on the body from t = 0: aerodynamic I_B ℓ, inertial I_B (ω_B − ℓ) = −ΔH_wings
        ib = pb.spec.body_inertia
        ax[4].plot(t, ib * sol["x"][:, 4] * 1e6, label=f"{name} aero")
        ax[4].plot(t, ib * (sol["yaw_rate"] - sol["x"][:, 4]) * 1e6, "--", label=f"{name} inertial")
    ax[0].plot(qe["t"] / move.T_wb, qe["phi"][:, 0], "k:", label="quintic R")
    ax[0].plot(qe["t"] / move.T_wb, qe["phi"][:, 1], "k-.", label="quintic L")
    ax[2].plot(qe["t"] / move.T_wb, qe["torque"][:, 0] * 1e3, "k:", label="quintic R")
    ax[3].plot(qe["t"] / move.T_wb, qe["yaw_rate"] * 180 / math.pi, "k:", label="quintic")
    for sgn in (1, -1):
        ax[2].axhline(sgn * limit * 1e3, color="r", lw=0.8)
    ax[0].set(ylabel="$\\phi_\\gamma$ (rad)")
    ax[1].set(ylabel="$\\gamma_R$ (deg)")
    ax[2].set(ylabel="$\\tau_\\gamma$ (mN·m)")
    ax[3].set(ylabel="$\\omega_{Z,B}$ (deg/s)")
    ax[4].set(ylabel="$J_{Z_B}$ on body (µN·m·s)", xlabel="t / T_wb")
    for a in ax:
        a.legend(fontsize=6)
    fig.tight_layout()
    save_figure(fig, out / "phase_transitions.png", dpi=120)
    plt.close(fig)


if __name__ == "__main__":
    sys.exit(run(main))
