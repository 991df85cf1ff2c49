"""Figures of the reproduction studies (matplotlib, Agg). Each function writes one PNG, returns its path."""

from __future__ import annotations

import math
import pathlib


def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _save(fig, path: pathlib.Path) -> str:
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    _plt().close(fig)
    return str(path)


TERM_COLOURS = {"euler": "C0", "centrifugal": "C1", "coriolis": "C2", "softening": "C3", "total": "k"}


def ch2_figures(res: dict, out: pathlib.Path, *, forcing, omega_1: float, psd) -> list[str]:
    """Fig. 2.5–2.8, 2.10–2.12, 2.15 analogues from :func:`flapopt.studies.ch2_modal.run`.

    ``forcing`` (the names of the forcing terms), ``omega_1`` (rad/s, mode 1) and ``psd``
    (``psd(t, signal) -> (f, p)``) come from the study, so plotting imports no study.
    """
    FORCING = tuple(forcing)
    plt = _plt()
    files = []
    fw = res["forward"]
    tp, ex = fw["excitation_t"], fw["excitation"][0]
    n = int(4 / (25.0 * (tp[1] - tp[0])))
    fig, ax = plt.subplots(2, 1, figsize=(8, 6))
    for k in FORCING:
        ax[0].plot(tp[:n], ex[k][:n], color=TERM_COLOURS[k], label=k)
    ax[0].set(ylabel="forcing, a′ units (1/s²)", title="Fig. 2.5: excitation terms, mode 1, forward flight")
    ax[0].legend(fontsize=8)
    ax[1].plot(tp[:n], omega_1 ** 2 - ex["softening"][:n], color="C3")
    ax[1].set(xlabel="t (s)", ylabel="stiffness ω₁² − (α̇²cos²β + β̇²) (1/s²)")
    files.append(_save(fig, out / "fig2_5_excitation.png"))
    fig, ax = plt.subplots(figsize=(8, 4))
    for k in (*FORCING, "softening"):
        f, p = psd(tp, omega_1 ** 2 - ex[k] if k == "softening" else ex[k])
        ax.semilogy(f / 25.0, p, color=TERM_COLOURS[k], label=k)
    ax.set(xlim=(0, 6), ylim=(1e-2, None), xlabel="f / f_d", ylabel="PSD", title="Fig. 2.6: PSD, mode 1, forward")
    ax.legend(fontsize=8)
    files.append(_save(fig, out / "fig2_6_psd.png"))
    t = res["t"]
    fig, ax = plt.subplots(2, 1, figsize=(8, 6), sharex=True)
    for m in range(2):
        for k in (*FORCING, "total"):
            ax[m].plot(t, fw["responses"][m][k], color=TERM_COLOURS[k], lw=0.8 if k != "total" else 1.2, label=k)
        ax[m].set(ylabel=f"q{m + 1} (a′ units)", title=f"Fig. 2.{7 + m}: responses from rest, mode {m + 1}")
    ax[0].legend(fontsize=8, ncol=4)
    ax[1].set_xlabel("t (s)")
    files.append(_save(fig, out / "fig2_7_8_responses.png"))
    fig, ax = plt.subplots(1, 2, figsize=(10, 4))
    for i, name in enumerate(("hover", "forward")):
        c = res[name]
        for j, k in enumerate(FORCING):
            ax[i].plot(c["gamma0"], c["gamma0_shares"][:, j], color=TERM_COLOURS[k], label=k)
        ax[i].axvline(c["operating_point"] if "operating_point" in c else [0.03, 0.2][i], color="grey", ls=":")
        ax[i].set(xlabel="γ₀ (rad)", ylabel="contribution (%)", title=f"Fig. 2.10: {name}")
    ax[0].legend(fontsize=8)
    files.append(_save(fig, out / "fig2_10_yaw_amplitude.png"))
    fig, ax = plt.subplots(1, 2, figsize=(10, 4))
    for i, name in enumerate(("hover", "forward")):
        ic = res[name]["ic"]
        im = ax[i].pcolormesh(ic["dq0"], ic["q0"], ic["coriolis_share"], vmin=0, vmax=100, shading="auto")
        ax[i].set(xlabel="q̇(0)", ylabel="q(0)", title=f"Fig. 2.11: Coriolis share (%), {name}")
        fig.colorbar(im, ax=ax[i])
    files.append(_save(fig, out / "fig2_11_initial_conditions.png"))
    d = res["damped"]
    fig, ax = plt.subplots(figsize=(8, 3.5))
    ax.plot(d["t"], d["q"], lw=0.5)
    ax.set(xlabel="t (s)", ylabel="q₁ (a′ units)", title="Fig. 2.12: Coriolis response, ζ = 0.01, forward")
    files.append(_save(fig, out / "fig2_12_damped.png"))
    s = res["strain"]
    fig, ax = plt.subplots(figsize=(8, 3.5))
    for j, lab in enumerate(("ε_x", "ε_y", "τ_xy")):
        ax.plot(s["t"], 1e6 * s["eps"][:, j], label=lab, lw=0.8)
    ax.set(xlabel="t (s)", ylabel="strain (με)", title="Fig. 2.15: strain at the Table 2.6 point, forward")
    ax.legend(fontsize=8)
    files.append(_save(fig, out / "fig2_15_strain.png"))
    return files


def ch2_analytic_figure(res: dict, out: pathlib.Path) -> list[str]:
    plt = _plt()
    fig, ax = plt.subplots(2, 1, figsize=(8, 6))
    for i, name in enumerate(("forward", "hover")):
        r = res[name]
        ax[i].plot(r["t"], r["numeric"], "k", lw=1.0, label="numeric (Eq. 2.14)")
        ax[i].plot(r["t"], r["analytic"], "C3--", lw=1.0, label="Appendix B")
        ax[i].set(ylabel="q₁ (a′ units)", title=f"Fig. 2.9: analytic vs numeric, {name} "
                                               f"(peak ratio {r['peak_ratio']:.3f}, NRMSE {r['nrmse']:.3f})")
    ax[0].legend(fontsize=8)
    ax[1].set_xlabel("t (s)")
    return [_save(fig, out / "fig2_9_analytic_vs_numeric.png")]


def ch3_figures(res: dict, out: pathlib.Path) -> list[str]:
    plt = _plt()
    names = ["pitch", "roll", "pitch_roll", "roll_yaw", "pitch_yaw"]
    fig, ax = plt.subplots(2, 3, figsize=(12, 7))
    for a, name in zip(ax.flat, names, strict=False):
        s = res["sweeps"][name]
        for j, lab in enumerate(("ω", "2ω", "3ω")):
            a.plot(s["amplitude_deg"], s["magnitude_ue"][:, j], "o-", ms=3, label=f"{lab} steady")
        if name in res.get("sweeps_seed_method", {}):
            ss = res["sweeps_seed_method"][name]
            for j in range(2):
                a.plot(ss["amplitude_deg"], ss["magnitude_ue"][:, j], "x:", color=f"C{j}",
                       label=f"{('ω', '2ω')[j]} seed")
        a.set(xlabel=f"{s['axis']} amplitude (deg)", ylabel="|ε_y| (με)", title=name.replace("_", "–"))
    ax.flat[0].legend(fontsize=7)
    ax.flat[-1].axis("off")
    files = [_save(fig, out / "fig3_9_13_stage_predictions.png")]
    fig, ax = plt.subplots(1, 2, figsize=(10, 4))
    for a, name in zip(ax, ("split_roll_yaw", "split_pitch_yaw"), strict=True):
        s = res["sweeps"][name]
        for j, f in enumerate(s["frequencies_hz"]):
            a.plot(s["amplitude_deg"], s["magnitude_ue"][:, j], "o-", ms=3, label=f"{f:g} Hz")
        a.set(xlabel="yaw amplitude (deg)", ylabel="|ε_y| (με)", title=f"Fig. 3.16: {name[6:]}, yaw 3 Hz, other 5 Hz")
        a.legend(fontsize=7)
    files.append(_save(fig, out / "fig3_16_split_frequency.png"))
    return files


def ch5_figures(res: dict, out: pathlib.Path) -> list[str]:
    plt = _plt()
    s = res["sweep"]
    fig, ax = plt.subplots(2, 2, figsize=(11, 7))
    for col, (lo, hi) in enumerate(((0.0, 0.6), (0.0, 5.0))):
        for m, st in (("avg", "C0--"), ("pert", "C1-."), ("numeric", "k-")):
            for kind, lw in (("exact", 1.2), ("truncated", 0.7)):
                y = s["rms"][m][kind]
                ax[0, col].semilogy(s["phi"], y, st, lw=lw, label=f"{m} ({kind})")
                ax[1, col].plot(s["phi"], s["lam"][m][kind], st, lw=lw)
        ax[0, col].set(xlim=(lo, hi), ylabel="P_RMS / ω³ (kg·m²)", title="Fig. 5.2: RMS inertial power")
        ax[1, col].set(xlim=(lo, hi), xlabel="Φ = ω₁/ω", ylabel="Λ", yscale="log")
    ax[0, 0].legend(fontsize=7)
    files = [_save(fig, out / "fig5_2_rms_power.png")]
    c = res["components"]
    fig, ax = plt.subplots(figsize=(8, 4))
    for k in ("rigid", "elastic", "total"):
        ax.plot(c["tau"], c[k], label=k)
    ax.set(xlabel="τ", ylabel="P / ω³ (kg·m²)", xlim=(0, 2 * math.pi),
           title=f"Fig. 5.3: inertial power at the global minimum (exact power, Φ = {res['minima_used']:.3f})")
    ax.legend(fontsize=8)
    files.append(_save(fig, out / "fig5_3_power_components.png"))
    return files
