"""Figures and CSV of the hover optimum (seed Fig. 5.4–5.6).

Power signs (seed Eq. 5.2–5.4, :mod:`flapopt.model.power`): P_aero is the work rate of the air on the
wing (negative on average: the wing does work on the air); P = P_aero − P_inertial − P_damping is the
power of the wing on the body, so its mean is negative and the drive supplies −P. The figures say so
in their captions.
"""

from __future__ import annotations

import csv
import io
import math
import pathlib

import numpy as np

from flapopt.analysis.wingbeat import evaluate_wingbeat
from flapopt.design.hover import HoverProblem
from flapopt.plotting import label_axis, legend_if_any, log_axis, pyplot, reference_line, save_figure, stems
from flapopt.provenance import comment_header, read_comment_header

SIGN_CAPTION = (r"Sign convention (Eq. 5.2–5.4): $P_\mathrm{aero}$ is the power of the air on the wing, negative on "
                r"average (the wing does work on the air);" "\n"
                r"$P = P_\mathrm{aero} - P_\mathrm{inertial} - P_\mathrm{damping}$ is the power of the wing on the "
                r"body, so a negative mean $P$ is power the drive supplies ($-P > 0$).")
"""The caption of the power figures: why their mean power is negative."""


def optimum_wingbeat(problem: HoverProblem, sol, n_times: int = 1000):
    """(elastic, rigid) :class:`~flapopt.analysis.wingbeat.Wingbeat` at an optimum's kinematics."""
    kin = problem.kinematics_of(sol)
    wing = problem.wing_at(sol)
    kw = {"body_mass": sol.parameters["body_mass"], "n_times": n_times, "added_mass": problem.spec.added_mass,
          "with_rigid_reference": False}
    el = evaluate_wingbeat(wing, kin, problem.insect.coefficients, **kw)
    rg = evaluate_wingbeat(wing.rigid(), kin, problem.insect.coefficients, **kw)
    return el, rg


def trajectory_columns(el, rg) -> dict:
    """The columns of ``trajectories.csv``.

    Parameters
    ----------
    el, rg : Wingbeat
        The elastic and the rigid wing at the optimum's kinematics.

    Returns
    -------
    dict
        Column name (its unit at the end) -> samples over one wingbeat.
    """
    s, r = el.series, rg.series
    return {"t_s": el.t, "roll_rad": s["angles"][:, 0], "pitch_rad": s["angles"][:, 1],
            "deviation_rad": s["angles"][:, 2], "q_sqrtkg_m": s["q"][:, 0], "dq_sqrtkg_m_s": s["dq"][:, 0],
            "p_aero_W": s["p_aero"], "p_inertial_rigid_W": s["p_rigid"], "p_inertial_elastic_W": s["p_elastic"],
            "p_damping_W": s["p_damping"], "p_total_W": s["p_total"], "p_total_rigid_wing_W": r["p_total"],
            "force_up_N": -s["force_inertial"][:, 0]}


def write_trajectories(path: pathlib.Path, el, rg, *, provenance: dict | None = None,
                       option: str = "--out") -> pathlib.Path:
    """CSV of one wingbeat of the optimum: t, angles (rad), q, q̇, the powers of the elastic and the
    rigid wing (W) and the vertical force (N), written whole or not at all.

    The file starts with the run's provenance as ``#`` comment lines
    (:func:`flapopt.provenance.comment_header`), then one row of column names and the rows:
    ``pandas.read_csv(path, comment="#")`` and ``csv.DictReader`` over the lines not starting with ``#``
    read it; :func:`read_trajectories` gives the columns and the provenance.

    Parameters
    ----------
    path : pathlib.Path
        The file (``trajectories.csv`` of the output folder).
    el, rg : Wingbeat
        The elastic and the rigid wing at the optimum's kinematics (:func:`optimum_wingbeat`).
    provenance : dict, optional
        The record to write (default :func:`flapopt.provenance.provenance` now).
    option : str
        The option that named the folder, for the error messages.

    Returns
    -------
    pathlib.Path
    """
    return write_columns(path, trajectory_columns(el, rg), provenance=provenance, option=option)


def write_columns(path: pathlib.Path, columns: dict, *, provenance: dict | None = None, option: str = "--out",
                  digits: int = 10) -> pathlib.Path:
    """A CSV of named columns (name -> array, all the same length), the run's provenance as ``#`` lines first
    (:func:`flapopt.provenance.comment_header`), ``digits`` significant digits; written whole or not at all.
    :func:`read_trajectories` reads it back."""
    from flapopt.outputs import write_text_output

    buf = io.StringIO(newline="")
    buf.write(comment_header(provenance))
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(columns)
    for row in zip(*columns.values(), strict=True):
        w.writerow([f"{v:.{digits}g}" for v in row])
    write_text_output(option, path, buf.getvalue())
    return pathlib.Path(path)


def read_trajectories(path) -> tuple[dict, dict]:
    """Read a file :func:`write_trajectories` wrote; its ``#`` comment lines are skipped for the data.

    Parameters
    ----------
    path : str or os.PathLike

    Returns
    -------
    columns : dict
        Column name -> array.
    provenance : dict
        The record of its ``#`` header (``{}`` for a file without one).
    """
    from flapopt.inputs import read_input_text

    lines = read_input_text("trajectories", path).splitlines()
    record = read_comment_header(lines)
    body = [line for line in lines if line and not line.startswith("#")]
    rows = list(csv.reader(body))
    names = rows[0]
    data = np.asarray(rows[1:], dtype=float).reshape(-1, len(names))
    return {n: data[:, i] for i, n in enumerate(names)}, record


def _mean_text(p) -> str:
    """The wingbeat mean of ``p`` in W for a legend; 0 when it is round-off (below 1e-6 of the peak)."""
    m, peak = float(np.mean(p)), float(np.max(np.abs(p)))
    return "0 W" if abs(m) <= 1e-6 * peak else f"{m:+.3g} W"


def _spectrum(t, p):
    n = len(t)
    amp = np.abs(np.fft.rfft(p)) / n
    amp[1:] *= 2
    f = np.fft.rfftfreq(n, t[1] - t[0])
    return f, amp


def plot_power(outdir: pathlib.Path, el, rg, frequency_hz: float) -> list[str]:
    """Fig. 5.4 (inertial power, rigid vs elastic) and Fig. 5.5 (aero, rigid and elastic system).

    Each figure: the time series over one wingbeat with their means (left) and their harmonics as
    stems (right), both with legends, and the sign convention (:data:`SIGN_CAPTION`) as caption.

    Parameters
    ----------
    outdir : pathlib.Path
        The output folder.
    el, rg : Wingbeat
        The elastic and the rigid wing at the optimum's kinematics (:func:`optimum_wingbeat`).
    frequency_hz : float
        The flapping frequency (the time axis is t / T).

    Returns
    -------
    list of str
        The two files written (whole or not at all).
    """
    plt = pyplot()
    files = []
    s, r = el.series, rg.series
    panels = (
        ("fig5_4_inertial_power.png", "Inertial power (cf. seed Fig. 5.4)", "inertial power (W)",
         {r"rigid part $P_\mathrm{rigid}$": s["p_rigid"], r"elastic part $P_\mathrm{elastic}$": s["p_elastic"],
          "total inertial": s["p_rigid"] + s["p_elastic"]}),
        ("fig5_5_power.png", "Power of one wing (cf. seed Fig. 5.5)", "power P (W)",
         {r"aerodynamic $P_\mathrm{aero}$": s["p_aero"], "rigid wing P": r["p_total"], "elastic wing P": s["p_total"]}),
    )
    for name, title, ylabel, curves in panels:
        fig, ax = plt.subplots(1, 2, figsize=(10, 4.2))
        spectra = {}
        for label, p in curves.items():
            ax[0].plot(el.t * frequency_hz, p, label=f"{label} (mean {_mean_text(p)})")
            f, a = _spectrum(el.t, p)
            spectra[label] = a
        reference_line(ax[0], 0.0, "zero power", axis="y")
        stems(ax[1], f, spectra, max_harmonics=12)
        ax[0].set(title=title)
        label_axis(ax[0], "t / T", ylabel)
        label_axis(ax[1], "frequency", "harmonic amplitude", x_unit="Hz", y_unit="W")
        ax[1].set_title("harmonics (stems; 0 Hz: the mean)", fontsize=9)
        legend_if_any(ax[0], fontsize=7)
        legend_if_any(ax[1], fontsize=7)
        fig.text(0.01, 0.01, SIGN_CAPTION, fontsize=7, va="bottom")
        fig.tight_layout(rect=(0, 0.08, 1, 1))
        files.append(save_figure(fig, outdir / name, dpi=120))
    return files


def plot_sweep(outdir: pathlib.Path, fixed: list[dict], reopt: list[dict], f_opt_hz: float) -> str:
    """Fig. 5.6: P_RMS and Λ versus ω₁, kinematics held at the optimum and re-optimised.

    The optimum's ω₁ and Λ = 1 are labelled reference lines, each panel has a legend (failed and
    missing points are left out, a series without any is not listed), the log axes keep their tick
    labels apart.

    Parameters
    ----------
    outdir : pathlib.Path
        The output folder.
    fixed, reopt : list of dict
        Rows of :func:`flapopt.design.hover_sweeps.sweep_natural_frequency` (``natural_frequency_hz``,
        ``power_rms_W``, ``compliance_ratio``, ``success``).
    f_opt_hz : float
        ω₁/2π of the optimum.

    Returns
    -------
    str
        The file written.
    """
    plt = pyplot()
    fig, ax = plt.subplots(1, 2, figsize=(10, 3.8))
    for rows, label, style in ((fixed, "kinematics fixed at optimum", "-"), (reopt, "kinematics re-optimised", "--")):
        ok = [r for r in rows if r.get("power_rms_W") is not None and r.get("success", True)]
        f = [r["natural_frequency_hz"] for r in ok]
        ax[0].plot(f, [r["power_rms_W"] for r in ok], style, label=label)
        ax[1].plot(f, [r.get("compliance_ratio", math.nan) for r in ok], style, label=label)
    for a in ax:
        reference_line(a, f_opt_hz, f"optimum ω₁/2π = {f_opt_hz:.4g} Hz", axis="x", ls="-", lw=0.6, color="k")
        label_axis(a, "natural frequency ω₁/2π", x_unit="Hz")
    reference_line(ax[1], 1.0, "Λ = 1 (elastic = rigid)", axis="y")
    label_axis(ax[0], y="RMS power, one wing", y_unit="W")
    ax[0].set_title("cf. seed Fig. 5.6")
    label_axis(ax[1], y="compliance ratio Λ (rigid / elastic RMS power)")
    log_axis(ax[0], "both")
    log_axis(ax[1], "x")
    for a in ax:
        legend_if_any(a, fontsize=7)
    fig.tight_layout()
    return save_figure(fig, outdir / "fig5_6_natural_frequency_sweep.png", dpi=120)
