"""Self-contained HTML report of a stage design (figures as base64 PNG, matplotlib Agg).

Sections (``<h2 id=...>``, see :data:`SECTIONS`): parameters with sources, design method and
targets, gains (SI and drive units), frequency response (Bode, Nyquist, sensitivities), step
response, tracking and error, current and voltage, harmonic spectrum, pass/fail table,
cross-checks, notes on drive units and feed-forward.
"""

from __future__ import annotations

import base64
import html
import io
import math
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from . import drive_units  # noqa: E402
from .evaluate import DEG, AxisReport, parameter_rows  # noqa: E402
from .params import AXIS_NOTES  # noqa: E402

SECTIONS = {
    "parameters": "Plant parameters and sources",
    "method": "Design method and targets",
    "gains": "Gains (SI and drive units)",
    "frequency-response": "Frequency response: Bode, Nyquist, sensitivity",
    "step-response": "Step response",
    "tracking": "Tracking of the 5 Hz trajectories",
    "current-voltage": "Current and voltage",
    "harmonics": "Harmonic spectrum",
    "pass-fail": "Pass/fail against the targets",
    "cross-checks": "Cross-checks",
    "notes": "Drive units and feed-forward notes",
}


def _png(fig) -> str:
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=90, bbox_inches="tight")
    plt.close(fig)
    return '<img alt="figure" src="data:image/png;base64,' + base64.b64encode(buf.getvalue()).decode() + '">'


def _table(rows: list[dict], cols: list[str]) -> str:
    e = html.escape
    out = ["<table><tr>" + "".join(f"<th>{e(c)}</th>" for c in cols) + "</tr>"]
    for r in rows:
        cells = []
        for c in cols:
            v = r.get(c, "")
            if isinstance(v, float):
                v = f"{v:.6g}"
            cells.append(f"<td>{e(str(v))}</td>")
        out.append("<tr>" + "".join(cells) + "</tr>")
    out.append("</table>")
    return "\n".join(out)


def _fig_frequency(r: AxisReport) -> str:
    w, L = r.own["w"], r.own["L"]
    f = w / (2 * math.pi)
    fig, ax = plt.subplots(2, 2, figsize=(11, 7))
    ax[0, 0].semilogx(f, 20 * np.log10(np.abs(L)), label="|L|")
    ax[0, 0].axhline(0, color="k", lw=0.5, label="0 dB")
    fc = r.own["crossover"] / (2 * math.pi)
    ax[0, 0].axvline(fc, color="r", ls="--", lw=0.8, label=f"crossover {fc:.3g} Hz")
    ax[0, 0].set(ylabel="|L| (dB)", title="Bode of L(z)")
    ax[0, 0].legend(fontsize=8)
    ph = np.unwrap(np.angle(L)) * DEG
    ic = int(np.argmin(np.abs(np.abs(L) - 1.0)))
    ph -= 360.0 * np.round((ph[ic] + 180.0) / 360.0)  # phase near −180° at crossover
    ax[1, 0].semilogx(f, ph, label="arg L")
    ax[1, 0].axhline(-180, color="k", lw=0.5, label="−180°")
    ax[1, 0].axvline(fc, color="r", ls="--", lw=0.8, label="crossover")
    ax[1, 0].set(xlabel="frequency (Hz)", ylabel="phase (deg)")
    ax[1, 0].legend(fontsize=8)
    th = np.linspace(0, 2 * np.pi, 200)
    ms = r.axis.design.ms_max
    ax[0, 1].plot(L.real, L.imag, label="L")
    ax[0, 1].plot(-1 + np.cos(th) / ms, np.sin(th) / ms, "r--", label=f"|S| = {ms:g}")
    ax[0, 1].plot(-1, 0, "r+", label="−1")
    ax[0, 1].set(xlim=(-3, 1), ylim=(-3, 1), title="Nyquist", aspect="equal")
    ax[0, 1].legend()
    S = np.abs(1 / (1 + L))
    T = np.abs(L / (1 + L))
    ax[1, 1].semilogx(f, 20 * np.log10(S), label="|S|")
    ax[1, 1].semilogx(f, 20 * np.log10(T), label="|T|")
    ax[1, 1].axhline(20 * np.log10(ms), color="C0", ls=":", label=f"limit |S| ≤ {ms:g}")
    ax[1, 1].axhline(20 * np.log10(r.axis.design.mt_max), color="C1", ls=":",
                     label=f"limit |T| ≤ {r.axis.design.mt_max:g}")
    ax[1, 1].set(xlabel="frequency (Hz)", ylabel="dB", ylim=(-40, 10), title="sensitivities")
    ax[1, 1].legend(fontsize=8)
    fig.tight_layout()
    return _png(fig)


def _fig_step(r: AxisReport) -> str:
    fig, ax = plt.subplots(figsize=(7, 3.5))
    ax.step(r.pc["step_t"] * 1e3, r.pc["step_y"], where="post")
    ax.set(xlabel="time (ms)", ylabel="θ / θ_ref", title="closed-loop step (sampled, with delay)",
           xlim=(0, 300))
    ax.grid(alpha=0.3)
    return _png(fig)


def _fig_tracking(r: AxisReport) -> str:
    n = len(r.tracks)
    fig, ax = plt.subplots(n, 2, figsize=(11, 3.2 * n), squeeze=False)
    for i, tr in enumerate(r.tracks):
        s, s0 = tr.sim, tr.sim_noff
        ax[i, 0].plot(s.t, s.load_ref * DEG, "k", lw=1, label="reference")
        ax[i, 0].plot(s.t, s.load_angle * DEG, "C0", lw=1, label="with FF")
        ax[i, 0].plot(s0.t, s0.load_angle * DEG, "C1", lw=1, label="PID only")
        ax[i, 0].set(ylabel=f"{tr.trajectory.name} (deg)", xlabel="time (s)")
        ax[i, 0].legend(fontsize=8)
        ax[i, 1].plot(s.t, (s.load_ref - s.load_angle) * DEG, "C0", lw=1, label="error with FF")
        ax[i, 1].plot(s0.t, (s0.load_ref - s0.load_angle) * DEG, "C1", lw=0.8, label="error PID only")
        ax[i, 1].axvspan(s.t[tr.window][0], s.t[tr.window][-1], color="0.9", label="evaluation window")
        ax[i, 1].set(ylabel="error (deg)", xlabel="time (s)")
        ax[i, 1].legend(fontsize=8)
    fig.tight_layout()
    return _png(fig)


def _fig_current(r: AxisReport) -> str:
    n = len(r.tracks)
    fig, ax = plt.subplots(n, 2, figsize=(11, 3.2 * n), squeeze=False)
    for i, tr in enumerate(r.tracks):
        s, lim = tr.sim, tr.metrics["limits"]
        ax[i, 0].plot(s.t_sub, s.current, lw=0.6, label="current")
        for k, v in enumerate((lim["peak_current"], -lim["peak_current"])):
            ax[i, 0].axhline(v, color="r", ls="--", lw=0.8, label="peak-current limit" if k == 0 else None)
        for k, v in enumerate((lim["rms_current"], -lim["rms_current"])):
            ax[i, 0].axhline(v, color="orange", ls=":", lw=0.8, label="RMS-current limit" if k == 0 else None)
        ax[i, 0].set(ylabel="current (A)", xlabel="time (s)", title=f"{tr.trajectory.name}: current")
        ax[i, 0].legend(fontsize=8)
        ax[i, 1].plot(s.t_sub, s.voltage, lw=0.6, label="voltage")
        for k, v in enumerate((lim["voltage"], -lim["voltage"])):
            ax[i, 1].axhline(v, color="r", ls="--", lw=0.8, label="voltage limit" if k == 0 else None)
        ax[i, 1].set(ylabel="voltage (V)", xlabel="time (s)", title=f"{tr.trajectory.name}: voltage")
        ax[i, 1].legend(fontsize=8)
    fig.tight_layout()
    return _png(fig)


def _fig_harmonics(r: AxisReport) -> str:
    fig, ax = plt.subplots(figsize=(7, 3.5))
    width = 0.8 / max(len(r.tracks), 1)
    for i, tr in enumerate(r.tracks):
        amp = tr.trajectory.amplitude * (1 + tr.metrics["amplitude_error_pct"] / 100)
        vals = [amp * DEG] + [h * DEG for h in tr.metrics["harmonics"]]
        ax.bar(np.arange(1, 6) + i * width, vals, width, label=tr.trajectory.name, log=True)
    ax.set(xlabel="harmonic k (k·ω)", ylabel="position amplitude (deg)", title="position spectrum")
    ax.legend()
    return _png(fig)


def _axis_block(r: AxisReport, section: str) -> str:
    e = html.escape
    ax = r.axis
    name = ax.name
    h = f"<h3>{e(name)} axis</h3>\n"
    if section == "parameters":
        note = "".join(f"<p class='note'>{e(v)}</p>" for (a, _g), v in AXIS_NOTES.items() if a == name)
        lp = r.plant
        derived = [dict(key="J_motor_side_kgm2", value=lp.J, source="J_rotor + J_gear + J_load/(N²η)"),
                   dict(key="J_load_kgm2", value=lp.J_load, source="wing + clamp + carried stage"),
                   dict(key="current_loop_kp_V_per_A", value=lp.current_gains[0], source="L ω_c"),
                   dict(key="current_loop_ki_V_per_As", value=lp.current_gains[1], source="R ω_c"),
                   dict(key="delay_s", value=lp.delay, source="computation delay (rounded to T_s/substeps)"),
                   dict(key="encoder_quantum_rad", value=lp.q, source="2π / counts")]
        return (h + f"<p>Motor: {e(ax.motor.name)}; gear: {e(ax.gear.name)}; drive: {e(ax.drive.name)}</p>"
                + note + _table(parameter_rows(ax), ["group", "key", "value", "unit", "source", "uncertainty"])
                + "<p>Derived:</p>" + _table(derived, ["key", "value", "source"]))
    if section == "method":
        info = {k: v for k, v in r.tuning.info.items() if not isinstance(v, list | np.ndarray)}
        rows = [dict(item=k, value=v if not isinstance(v, float) else float(v)) for k, v in info.items()]
        d = ax.design
        rows += [dict(item="design phase margin (deg)", value=d.phase_margin * DEG),
                 dict(item="design crossover (Hz, 0 = auto)", value=d.crossover / (2 * math.pi)),
                 dict(item="convex bounds Ms / Mt", value=f"{d.ms_max:g} / {d.mt_max:g}"),
                 dict(item="noise bound: |C(−1)|·q (A)", value=d.max_count_current)]
        t = r.targets
        rows += [dict(item="target: phase margin ≥ (deg)", value=t["phase_margin_min"] * DEG),
                 dict(item="target: gain margin ≥ (dB)", value=t["gain_margin_min_db"]),
                 dict(item="target: Ms ≤", value=t["ms_max"]),
                 dict(item="target: 5 Hz amplitude error ≤ (%)", value=t["amplitude_error_max_pct"]),
                 dict(item="target: 5 Hz phase error ≤ (deg)", value=t["phase_error_max"] * DEG),
                 dict(item="target: currents/voltage", value="within drive peak, continuous and V_max")]
        return h + f"<p>Method: <b>{e(r.tuning.method)}</b></p>" + _table(rows, ["item", "value"])
    if section == "gains":
        g = r.tuning.gains
        m = r.tracks[0].metrics["ff_gains"]
        rows = [dict(gain="k_p", SI=g.kp, unit="A/rad"), dict(gain="k_i", SI=g.ki, unit="A/(rad·s)"),
                dict(gain="k_d", SI=g.kd, unit="A·s/rad"), dict(gain="T_f", SI=g.tf, unit="s"),
                dict(gain="K_v (velocity FF)", SI=m["kv"], unit="A/(rad/s)"),
                dict(gain="K_a (acceleration FF)", SI=m["ka"], unit="A/(rad/s²)"),
                dict(gain="K_c (Coulomb FF)", SI=m["kc"], unit="A"),
                dict(gain="FF lead", SI=m["lead"], unit="s")]
        drows = [dict(quantity=k, value=v) for k, v in r.drive.items()]
        return (h + _table(rows, ["gain", "SI", "unit"]) + "<p>Drive units (motor shaft, 1 A = 1000 mA):</p>"
                + _table(drows, ["quantity", "value"]))
    if section == "frequency-response":
        o = r.own
        rows = [dict(metric="phase margin (deg)", value=r.pc["pm"] * DEG),
                dict(metric="gain margin (dB)", value=r.pc["gm_db"]),
                dict(metric="crossover (Hz)", value=o["crossover"] / (2 * math.pi)),
                dict(metric="Ms", value=o["ms"]), dict(metric="Mt", value=o["mt"]),
                dict(metric="disk margin α (balanced)", value=o["disk_alpha"]),
                dict(metric="disk gain margin (dB)", value=o["disk_gm_db"]),
                dict(metric="disk phase margin (deg)", value=o["disk_pm"] * DEG),
                dict(metric="closed-loop bandwidth |T| = −3 dB (Hz)", value=o["bandwidth"] / (2 * math.pi))]
        rob = ("<p>Robustness of the fixed gains to the uncertain parameters:</p>"
               + _table(r.robust, ["case", "pm_deg", "gm_db", "ms", "stable"])) if r.robust else ""
        return h + _table(rows, ["metric", "value"]) + rob + _fig_frequency(r)
    if section == "step-response":
        rows = [dict(metric="rise time (s)", value=r.pc["rise_time"]),
                dict(metric="overshoot (%)", value=r.pc["overshoot_pct"]),
                dict(metric="settling time 2 % (s)", value=r.pc["settling_time"])]
        return h + _table(rows, ["metric", "value"]) + _fig_step(r)
    if section == "tracking":
        rows = []
        for tr in r.tracks:
            for label, m in (("with FF", tr.metrics), ("PID only", tr.metrics["no_ff"])):
                rows.append(dict(trajectory=tr.trajectory.name, amplitude_deg=tr.trajectory.amplitude * DEG,
                                 mode=label, amplitude_error_pct=m["amplitude_error_pct"],
                                 phase_error_deg=m["phase_error"] * DEG, rms_error_deg=m["rms_error"] * DEG,
                                 max_error_deg=m["max_error"] * DEG))
        return (h + _table(rows, ["trajectory", "amplitude_deg", "mode", "amplitude_error_pct",
                                  "phase_error_deg", "rms_error_deg", "max_error_deg"]) + _fig_tracking(r))
    if section == "current-voltage":
        rows = []
        for tr in r.tracks:
            m = tr.metrics
            rows.append(dict(trajectory=tr.trajectory.name, peak_current_A=m["peak_current"],
                             rms_current_A=m["rms_current"], peak_voltage_V=m["peak_voltage"],
                             rms_voltage_V=m["rms_voltage"], limit_peak_A=m["limits"]["peak_current"],
                             limit_rms_A=m["limits"]["rms_current"], limit_V=m["limits"]["voltage"],
                             quant_noise_rms_A=m["quantization_current_rms"],
                             quant_noise_peak_A=m["quantization_current_peak"],
                             one_count_D_kick_A=m["count_current_d_step"]))
        cols = list(rows[0]) if rows else []
        return (h + _table(rows, cols) + "<p>Quantisation noise = command current with encoder quantisation "
                "minus the same run without it; one-count D kick = k_d q/(T_f+T_s).</p>" + _fig_current(r))
    if section == "harmonics":
        rows = []
        for tr in r.tracks:
            m = tr.metrics
            row = dict(trajectory=tr.trajectory.name)
            for k, (hd, hr) in enumerate(zip(m["harmonics"], m["harmonics_rel_pct"], strict=True), start=2):
                row[f"{k}ω (deg)"] = hd * DEG
                row[f"{k}ω (% of 1ω)"] = hr
            rows.append(row)
        cols = list(rows[0]) if rows else []
        return (h + _table(rows, cols) + "<p>2ω matters for the seed's strain analysis; the wing's first "
                "bending mode (20 Hz) sits on 4ω.</p>" + _fig_harmonics(r))
    if section == "pass-fail":
        rows = [dict(check=x["name"], value=x["value"], target=x["limit"], result="PASS" if x["pass"] else "FAIL",
                     why=x["why"]) for x in r.passfail]
        return h + _table(rows, ["check", "value", "target", "result", "why"])
    if section == "cross-checks":
        rows = [dict(check=k, value=v) for k, v in r.checks.items()]
        return (h + _table(rows, ["check", "value"]) + "<p>pole_mismatch: python-control closed-loop poles vs "
                "eigenvalues of our own sampled closed-loop matrix; pm/gm diff: python-control (FRD) vs our "
                "grid; sweep_rel_error: loop gain measured by injecting sinusoids into the time simulation vs "
                "the discrete model.</p>")
    raise KeyError(section)


def render(reports: list[AxisReport], title: str = "flapopt rotation-stage controller design") -> str:
    """The whole HTML document as a string."""
    e = html.escape
    parts = ["<!DOCTYPE html>", "<html lang='en'><head><meta charset='utf-8'>", f"<title>{e(title)}</title>",
             "<style>body{font-family:sans-serif;max-width:1200px;margin:auto}table{border-collapse:collapse;"
             "font-size:12px;margin:6px 0}td,th{border:1px solid #bbb;padding:2px 6px}th{background:#eee}"
             ".note{font-size:12px;color:#444}img{max-width:100%}</style>", "</head><body>",
             f"<h1>{e(title)}</h1>", "<p>Seed Ch. 3 §3.1 two-axis rotation stage; issue 7. All quantities SI on the "
             "motor shaft unless a name says otherwise.</p>", "<ul>"]
    parts += [f"<li><a href='#{k}'>{e(v)}</a></li>" for k, v in SECTIONS.items()]
    parts.append("</ul>")
    overall = all(all(x["pass"] for x in r.passfail) for r in reports)
    parts.append(f"<p>Overall: <b>{'all targets met' if overall else 'some targets NOT met (see pass/fail)'}</b></p>")
    for key, heading in SECTIONS.items():
        parts.append(f"<section><h2 id='{key}'>{e(heading)}</h2>")
        if key == "notes":
            parts.append("<pre>" + e(drive_units.__doc__ or "") + "</pre>")
            parts.append(_table([dict(item=k, status=v) for k, v in drive_units.VERIFIED.items()],
                                ["item", "status"]))
        else:
            for r in reports:
                parts.append(_axis_block(r, key))
        parts.append("</section>")
    parts.append("</body></html>")
    return "\n".join(parts)


def write(reports: list[AxisReport], path: str | Path) -> Path:
    """Write the report to ``path`` and return it."""
    p = Path(path)
    p.write_text(render(reports), encoding="utf-8")
    return p
