"""Figures and CSV of the hover optimum (seed Fig. 5.4–5.6)."""

from __future__ import annotations

import csv
import math
import pathlib

import numpy as np

from flapopt.analysis.wingbeat import evaluate_wingbeat
from flapopt.design.hover import HoverProblem


def optimum_wingbeat(problem: HoverProblem, sol, n_times: int = 1000):
    """(elastic, rigid) :class:`~flapopt.analysis.wingbeat.Wingbeat` at an optimum's kinematics."""
    kin = problem.kinematics_of(sol)
    wing = problem.wing_at(sol)
    kw = {"body_mass": sol.parameters["body_mass"], "n_times": n_times, "added_mass": problem.spec.added_mass,
          "with_rigid_reference": False}
    el = evaluate_wingbeat(wing, kin, problem.insect.coefficients, **kw)
    rg = evaluate_wingbeat(wing.rigid(), kin, problem.insect.coefficients, **kw)
    return el, rg


def write_trajectories(path: pathlib.Path, el, rg) -> None:
    """CSV: t, angles (rad), q, q̇, and the powers of the elastic and the rigid wing (W)."""
    s, r = el.series, rg.series
    cols = {"t_s": el.t, "roll_rad": s["angles"][:, 0], "pitch_rad": s["angles"][:, 1],
            "deviation_rad": s["angles"][:, 2], "q_sqrtkg_m": s["q"][:, 0], "dq_sqrtkg_m_s": s["dq"][:, 0],
            "p_aero_W": s["p_aero"], "p_inertial_rigid_W": s["p_rigid"], "p_inertial_elastic_W": s["p_elastic"],
            "p_damping_W": s["p_damping"], "p_total_W": s["p_total"], "p_total_rigid_wing_W": r["p_total"],
            "force_up_N": -s["force_inertial"][:, 0]}
    with open(path, "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(cols)
        for row in zip(*cols.values(), strict=True):
            w.writerow([f"{v:.10g}" for v in row])


def _spectrum(t, p):
    n = len(t)
    amp = np.abs(np.fft.rfft(p)) / n
    amp[1:] *= 2
    f = np.fft.rfftfreq(n, t[1] - t[0])
    return f, amp


def plot_power(outdir: pathlib.Path, el, rg, frequency_hz: float) -> list[str]:
    """Fig. 5.4 (inertial power, rigid vs elastic) and Fig. 5.5 (aero, rigid and elastic system)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    files = []
    s, r = el.series, rg.series
    panels = (
        ("fig5_4_inertial_power.png", "Inertial power (cf. seed Fig. 5.4)", "power (W)",
         {"rigid (P_rigid)": s["p_rigid"], "elastic (P_elastic)": s["p_elastic"],
          "total inertial": s["p_rigid"] + s["p_elastic"]}),
        ("fig5_5_power.png", "Power of one wing (cf. seed Fig. 5.5)", "P (W)",
         {"aerodynamic": s["p_aero"], "rigid system": r["p_total"], "elastic system": s["p_total"]}),
    )
    for name, title, ylabel, curves in panels:
        fig, ax = plt.subplots(1, 2, figsize=(10, 3.6))
        for label, p in curves.items():
            ax[0].plot(el.t * frequency_hz, p, label=label)
            f, a = _spectrum(el.t, p)
            ax[1].plot(f[:12], a[:12], "o-", label=label)
        ax[0].set(xlabel="t / T", ylabel=ylabel, title=title)
        ax[1].set(xlabel="frequency (Hz)", ylabel="amplitude (W)")
        ax[0].legend(fontsize=8)
        fig.tight_layout()
        files.append(str(outdir / name))
        fig.savefig(files[-1], dpi=120)
        plt.close(fig)
    return files


def plot_sweep(outdir: pathlib.Path, fixed: list[dict], reopt: list[dict], f_opt_hz: float) -> str:
    """Fig. 5.6: P_RMS and Λ versus ω₁, kinematics held at the optimum and re-optimised."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(1, 2, figsize=(10, 3.6))
    for rows, label, style in ((fixed, "kinematics fixed at optimum", "-"), (reopt, "kinematics re-optimised", "--")):
        ok = [r for r in rows if r.get("power_rms_W") is not None and r.get("success", True)]
        f = [r["natural_frequency_hz"] for r in ok]
        ax[0].plot(f, [r["power_rms_W"] for r in ok], style, label=label)
        ax[1].plot(f, [r.get("compliance_ratio", math.nan) for r in ok], style, label=label)
    for a in ax:
        a.axvline(f_opt_hz, color="k", lw=0.6)
        a.set_xscale("log")
        a.set_xlabel("natural frequency ω₁/2π (Hz)")
    ax[0].set_yscale("log")
    ax[0].set(ylabel="P_RMS (W)", title="cf. seed Fig. 5.6")
    ax[1].set(ylabel="Λ")
    ax[1].axhline(1.0, color="k", lw=0.6)
    ax[0].legend(fontsize=8)
    fig.tight_layout()
    path = str(outdir / "fig5_6_natural_frequency_sweep.png")
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path
