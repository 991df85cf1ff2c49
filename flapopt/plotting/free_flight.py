"""Figures and CSV of the free-flight hover control (``problems/hover_control.py``).

The runs are the dicts of :func:`flapopt.analysis.free_flight_closed_loop.simulate`; angles are shown in degrees.
"""

from __future__ import annotations

import io
import math

import numpy as np

from flapopt.analysis.free_flight_control import BODY_STATES
from flapopt.plotting import legend_if_any, pyplot, reference_line

CSV_STATES = ("x_N_m", "y_N_m", "z_N_m", "q0", "q1", "q2", "q3", "u_m_s", "v_m_s", "w_m_s", "p_rad_s", "q_rad_s",
              "r_rad_s")


def trajectories_csv(runs: dict, period: float) -> str:
    """CSV text, one row per sample of each run: run name, t (s), beat, the 13 body states, tilt and heading errors
    (deg), both wings' (α, β, γ) (rad). ``runs``: name -> simulate() result."""
    out = io.StringIO()
    head = ["run", "t_s", "beat", *CSV_STATES, "tilt_error_deg", "heading_deg",
            "roll_right_rad", "pitch_right_rad", "deviation_right_rad", "roll_left_rad", "pitch_left_rad",
            "deviation_left_rad"]
    out.write(",".join(head) + "\n")
    for name, run in runs.items():
        t0 = run["t"][0]
        for i in range(len(run["t"])):
            vals = [run["t"][i], (run["t"][i] - t0) / period, *run["states"][i, :13], run["tilt_deg"][i],
                    run["heading_deg"][i], *run["theta_right"][i], *run["theta_left"][i]]
            out.write(name + "," + ",".join(f"{v:.10g}" for v in vals) + "\n")
    return out.getvalue()


def plot_attitude_response(runs: dict, period: float, title: str = ""):
    """Body attitude errors (roll, pitch tilt components, deg) and rates (p, q, r, deg/s) against wingbeats,
    each run a line style (open loop dashed). ``runs``: label -> simulate() result."""
    plt = pyplot()
    fig, axes = plt.subplots(2, 2, figsize=(11, 7), sharex=True)
    panels = [(0, "roll tilt (deg)"), (1, "pitch tilt (deg)"), (5, "roll rate p (deg/s)"), (6, "pitch rate q (deg/s)")]
    for ax, (i, label) in zip(axes.ravel(), panels, strict=True):
        for name, run in runs.items():
            beats = (run["t"] - run["t"][0]) / period
            ls = "--" if not run["closed_loop"] else "-"
            ax.plot(beats, np.degrees(run["xi"][:, i]), ls, lw=1.0, label=name)
        ax.set_ylabel(label)
        ax.grid(True, alpha=0.3)
    for ax in axes[1]:
        ax.set_xlabel("wingbeats")
    axes[0, 0].legend(fontsize=7)
    ymax = max((np.abs(np.degrees(r["xi"][:, :2])).max() for r in runs.values() if r["closed_loop"]), default=1.0)
    for ax in axes[0]:
        ax.set_ylim(-3 * ymax, 3 * ymax)
    fig.suptitle(title or "body attitude and rates, open (dashed) vs closed loop (errors against the trim)")
    fig.tight_layout()
    return fig


def plot_multipliers(sets: dict, title: str = ""):
    """Floquet multipliers on the complex plane with the unit circle. ``sets``: label -> list of [re, im]."""
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(6, 6))
    th = np.linspace(0, 2 * math.pi, 400)
    ax.plot(np.cos(th), np.sin(th), "k-", lw=0.8, label="unit circle |μ| = 1")
    markers = ["x", "o", "s", "^", "d"]
    for k, (label, mus) in enumerate(sets.items()):
        mu = np.asarray(mus, float).reshape(-1, 2)
        ax.plot(mu[:, 0], mu[:, 1], markers[k % len(markers)], mfc="none", label=label)
    ax.set_aspect("equal")
    reference_line(ax, 0.0, "real axis", axis="y", color="0.7", lw=0.5, ls="-")
    ax.set_xlabel("Re μ")
    ax.set_ylabel("Im μ")
    legend_if_any(ax, fontsize=8)
    ax.set_title(title or "Floquet multipliers per wingbeat")
    fig.tight_layout()
    return fig


__all__ = ["BODY_STATES", "plot_attitude_response", "plot_multipliers", "trajectories_csv"]
