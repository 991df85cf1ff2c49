"""Figures and CSV of the free hover trim (``problems/free_flight.py``): the body over the orbit, and its
Floquet multipliers against the averaged model's exp(λT).

Body motion is reported in the inertial frame N (Z_N down, :mod:`flapopt.model.free_flight`): the pivot's
position ``position_inertial``, the attitude as a quaternion (scalar first, body → inertial) and as yaw,
pitch, roll (Z-Y-X, reports only), the pivot's velocity and the angular velocity in the body frame B, and
both wings' angles relative to the body (roll, pitch, deviation; rad).
"""

from __future__ import annotations

import math
import pathlib

import numpy as np

from flapopt.model.free_flight import euler_from_quaternion
from flapopt.plotting import label_axis, legend_if_any, pyplot, reference_line, save_figure
from flapopt.plotting.hover import write_columns

_AXES = ("x", "y", "z")


def orbit_columns(problem, sol, n_times: int = 400) -> dict:
    """Columns of ``trajectories.csv`` of a free trim: name with unit -> samples over one wingbeat.

    Parameters
    ----------
    problem : flapopt.design.free_hover.FreeHoverProblem
    sol : flapopt.ocp.Solution
        A converged trim.
    n_times : int
        Samples over the wingbeat (from the grid's start t₀, endpoint excluded).

    Returns
    -------
    dict
        ``t_s``; ``position_inertial_{x,y,z}_m``; ``quaternion_{0..3}``; ``yaw_rad``, ``pitch_rad``,
        ``roll_rad`` (Z-Y-X of the attitude); ``velocity_body_{x,y,z}_m_s``; ``omega_body_{x,y,z}_rad_s``;
        ``{right,left}_{roll,pitch,deviation}_rad`` (each wing relative to the body); and with modes
        ``q_{right,left}_{k}_sqrtkg_m``. Each value an array (n_times,).
    """
    t0 = problem.nlp.grid_offset * sol.T / problem.nlp.N
    t = t0 + np.linspace(0.0, sol.T, n_times, endpoint=False)
    x = problem.state_at(sol, t)
    kin = problem.kinematics_of(sol)
    ang = kin.evaluate(t)["angles"]
    cols = {"t_s": t}
    for i, a in enumerate(_AXES):
        cols[f"position_inertial_{a}_m"] = x[:, i]
    for i in range(4):
        cols[f"quaternion_{i}"] = x[:, 3 + i]
    eul = np.array([euler_from_quaternion(q) for q in x[:, 3:7]])
    cols.update(yaw_rad=eul[:, 0], pitch_rad=eul[:, 1], roll_rad=eul[:, 2])
    for i, a in enumerate(_AXES):
        cols[f"velocity_body_{a}_m_s"] = x[:, 7 + i]
    for i, a in enumerate(_AXES):
        cols[f"omega_body_{a}_rad_s"] = x[:, 10 + i]
    for side in ("right", "left"):  # symmetric kinematics: the same angles on both sides
        for i, name in enumerate(("roll", "pitch", "deviation")):
            cols[f"{side}_{name}_rad"] = ang[:, i]
    sl = problem.model.slices
    for side in ("right", "left") if problem.n_modes else ():
        for k, col in enumerate(range(sl[f"q_{side}"].start, sl[f"q_{side}"].stop)):
            cols[f"q_{side}_{k + 1}_sqrtkg_m"] = x[:, col]
    return cols


def write_orbit(path: pathlib.Path, columns: dict, *, provenance: dict | None = None,
                option: str = "--out") -> pathlib.Path:
    """CSV of :func:`orbit_columns`, the run's provenance as ``#`` lines first; written whole or not at all
    (:func:`flapopt.plotting.hover.write_columns`, 12 digits). ``pandas.read_csv(path, comment="#")`` and
    :func:`flapopt.plotting.hover.read_trajectories` read it."""
    return write_columns(path, columns, provenance=provenance, option=option, digits=12)


def plot_orbit(path: pathlib.Path, columns: dict, *, title: str = "", option: str = "--out") -> str:
    """Body motion over the trim orbit: pivot position, body pitch and pitch rate, both wings' angles."""
    plt = pyplot()
    t = columns["t_s"]
    tau = (t - t[0]) / (t[-1] - t[0] + (t[1] - t[0]))
    fig, ax = plt.subplots(1, 3, figsize=(13, 3.6))
    for a in ("x", "z"):
        ax[0].plot(tau, 1e3 * columns[f"position_inertial_{a}_m"], label=f"${a}_N$")
    label_axis(ax[0], "t/T")
    ax[0].set_ylabel("pivot position (mm, $Z_N$ down)")
    legend_if_any(ax[0])
    ax[1].plot(tau, np.degrees(columns["pitch_rad"]), label="body pitch (deg)")
    ax1 = ax[1].twinx()
    ax1.plot(tau, np.degrees(columns["omega_body_y_rad_s"]), "C1--", label="pitch rate (deg/s)")
    label_axis(ax[1], "t/T", "body pitch (deg, nose up > 0)")
    ax1.set_ylabel("pitch rate $\\omega_{Y,B}$ (deg/s)")
    h0, l0 = ax[1].get_legend_handles_labels()
    h1, l1 = ax1.get_legend_handles_labels()
    ax[1].legend(h0 + h1, l0 + l1, fontsize=8)
    for name in ("roll", "pitch", "deviation"):
        ax[2].plot(tau, np.degrees(columns[f"right_{name}_rad"]), label=f"wing {name}")
    label_axis(ax[2], "t/T", "wing angle relative to the body (deg)")
    legend_if_any(ax[2])
    fig.suptitle(title or "free hover trim: one wingbeat of the periodic orbit")
    fig.tight_layout()
    return save_figure(fig, path, option=option)


def plot_multipliers(path: pathlib.Path, floquet_modes: list[dict], averaged_eigenvalues, period: float, *,
                     title: str = "", option: str = "--out") -> str:
    """Floquet multipliers of the orbit (the physical ones, neutral ones left out) on the unit circle, against
    exp(λT) of the averaged model's eigenvalues λ (1/s) over the period T (s)."""
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(5.4, 5.0))
    th = np.linspace(0.0, 2.0 * math.pi, 400)
    ax.plot(np.cos(th), np.sin(th), color="0.6", lw=0.8, label="unit circle |μ| = 1")
    groups = {}
    for m in floquet_modes:
        groups.setdefault(m["group"], []).append(complex(*m["multiplier"]))
    for i, (group, mus) in enumerate(sorted(groups.items())):
        mus = np.asarray(mus)
        ax.plot(mus.real, mus.imag, "o", color=f"C{i}", mfc="none", ms=7, label=f"Floquet, {group}")
    lam = np.asarray([complex(*e) if not isinstance(e, complex) else e for e in averaged_eigenvalues])
    if lam.size:
        z = np.exp(lam * period)
        ax.plot(z.real, z.imag, "kx", ms=7, label="averaged model, exp(λT)")
    reference_line(ax, 0.0, "real axis", axis="y", lw=0.5)
    ax.set_aspect("equal")
    label_axis(ax, "Re μ", "Im μ")
    legend_if_any(ax, fontsize=8, loc="lower left")
    ax.set_title(title or "Floquet multipliers of the free hover orbit", fontsize=10)
    fig.tight_layout()
    return save_figure(fig, path, option=option)
