"""Evaluation of a stage design: margins, sensitivities, step response, nonlinear tracking, limits.

:func:`design_axis` is the whole pipeline for one axis (plant → tuning → feed-forward →
evaluation) and returns an :class:`AxisReport` whose :meth:`AxisReport.summary` is the JSON of
``flapopt stage design --json``.
"""

from __future__ import annotations

import dataclasses
import math

import control as ct
import numpy as np

from . import drive_units, feedforward, loop, pid
from .load import aluminium_wing, combine, core_aero_torque_model, drag_torque_model, gravity_torque_model
from .params import Axis, StageConfig, Trajectory, parameter_table
from .pid import PIDGains
from .plant import AxisPlant
from .simulate import SimResult, fundamental, loop_gain_sweep, simulate
from .tuning import TuningResult, tune

DEG = 180.0 / math.pi


# --------------------------------------------------------------------------------------
# Linear analysis
# --------------------------------------------------------------------------------------

def margins_python_control(plant: AxisPlant, g: PIDGains) -> dict:
    """Gain/phase margins, closed-loop poles and step metrics with python-control."""
    Lsys = loop.loop_tf(plant, g)
    # python-control's polynomial route is numerically unreliable for this loop (triple pole
    # near z = 1, 7th order: it returned PM = inf); its FRD route on a fine grid is not.
    w = loop.freq_grid(plant.Ts, 4000, f_lo=0.01)
    gm, pm, _sm, wpc, wgc, _wms = ct.stability_margins(ct.frd(Lsys, w))
    Tsys = ct.feedback(Lsys, 1)
    t = np.arange(0, 1.5, plant.Ts)
    resp = ct.step_response(Tsys, T=t)
    info = ct.step_info(resp.outputs, T=resp.time)
    try:
        dm = ct.disk_margins(Lsys, w)
        disk_alpha = float(np.min(dm[0]))
    except Exception:  # pragma: no cover - older python-control
        disk_alpha = float("nan")
    return dict(gm_db=float(20 * np.log10(gm)) if np.isfinite(gm) and gm > 0 else float("inf"),
                pm=float(math.radians(pm)), wpc=float(wpc), wgc=float(wgc),
                poles=np.sort_complex(Tsys.poles()), step_t=resp.time, step_y=np.squeeze(resp.outputs),
                rise_time=float(info["RiseTime"]), settling_time=float(info["SettlingTime"]),
                overshoot_pct=float(info["Overshoot"]), disk_alpha=disk_alpha)


def margins_own(plant: AxisPlant, g: PIDGains, n: int = 20000) -> dict:
    """The same quantities from our own frequency grid and closed-loop matrix."""
    w = loop.freq_grid(plant.Ts, n, f_lo=0.01)
    L = loop.loop_response(plant, g, w)
    ms, mt = loop.sensitivity_peaks(L)
    # phase margin: at every downward/upward unity crossing
    m = np.abs(L)
    pms = []
    for i in np.nonzero(np.diff(np.sign(m - 1.0)) != 0)[0]:
        a = (1.0 - m[i]) / (m[i + 1] - m[i])
        Lc = L[i] + a * (L[i + 1] - L[i])
        pms.append(float(np.angle(-Lc)))
    # gain margin: at phase crossings with Re L < 0
    gms = []
    im = L.imag
    for i in np.nonzero(np.diff(np.sign(im)) != 0)[0]:
        a = -im[i] / (im[i + 1] - im[i])
        re = L[i].real + a * (L[i + 1].real - L[i].real)
        if re < 0:
            gms.append(float(-20 * np.log10(-re)))
    gms_pos = [x for x in gms if x > 0]
    T = np.abs(L / (1 + L))
    below = np.nonzero(T < 1 / math.sqrt(2))[0]
    bw = float(w[below[0]]) if below.size else float("nan")
    alpha, dgm, dpm = loop.disk_margin(L)
    poles = np.sort_complex(loop.closed_loop_poles(plant, g))
    return dict(ms=ms, mt=mt, pm=min(pms) if pms else float("inf"),
                gm_db=min(gms_pos) if gms_pos else float("inf"), crossover=loop.crossover(w, L),
                bandwidth=bw, disk_alpha=alpha, disk_gm_db=dgm, disk_pm=dpm, poles=poles, w=w, L=L)


def cross_checks(plant: AxisPlant, g: PIDGains, pc: dict, own: dict, *, sweep: bool = True) -> dict:
    """Differences between python-control and the independent computations."""
    p1 = pc["poles"]
    p2 = own["poles"]
    # match python-control's poles to ours (ours may contain extra exact zeros from the
    # shift register / derivative-state realisation that python-control cancels)
    dist = max(float(np.min(np.abs(p2 - z))) for z in p1)
    out = dict(pole_mismatch=dist, pm_diff_deg=abs(pc["pm"] - own["pm"]) * DEG,
               gm_diff_db=abs(pc["gm_db"] - own["gm_db"]) if np.isfinite(pc["gm_db"]) else 0.0,
               max_pole_radius=float(np.max(np.abs(p2))))
    if sweep:
        f = np.array([10.0, 25.0, 50.0, 100.0])
        Ls = loop_gain_sweep(plant, g, f, settle=1.0, periods=2)
        Lm = loop.loop_response(plant, g, 2 * np.pi * f)
        out["sweep_frequencies_hz"] = f.tolist()
        out["sweep_rel_error"] = float(np.max(np.abs(Ls / Lm - 1)))
    return out


def robustness(plant: AxisPlant, g: PIDGains) -> list[dict]:
    """PM, GM, Ms of the *fixed* gains on perturbed plants (the uncertain parameters)."""
    jl = plant.J_load / (plant.N**2 * plant.eta)
    cases = [("nominal", {}), ("load inertia x0.5", dict(J=plant.J - 0.5 * jl)),
             ("load inertia x2", dict(J=plant.J + jl)), ("k_t x0.9", dict(kt=0.9 * plant.kt)),
             ("k_t x1.1", dict(kt=1.1 * plant.kt)), ("delay +0.5 sample", dict(delay=plant.delay + 0.5 * plant.Ts)),
             ("current-loop bandwidth x0.5", dict(wc=0.5 * plant.wc))]
    rows = []
    for name, over in cases:
        p = dataclasses.replace(plant, **over)
        m = margins_own(p, g, n=4000)
        rows.append(dict(case=name, pm_deg=m["pm"] * DEG, gm_db=m["gm_db"], ms=m["ms"],
                         stable=bool(np.max(np.abs(m["poles"])) < 1)))
    return rows


# --------------------------------------------------------------------------------------
# Tracking
# --------------------------------------------------------------------------------------

@dataclasses.dataclass
class Tracking:
    trajectory: Trajectory
    sim: SimResult
    sim_noff: SimResult
    window: slice
    metrics: dict


def tracking(axis: Axis, g: PIDGains, trajectory: Trajectory, *, periods_settle: int = 3,
             periods_eval: int = 2, fir: bool = False, load_model: str | None = None) -> Tracking:
    """Nonlinear 5 Hz tracking with and without feed-forward, and the quantisation noise."""
    plant = AxisPlant.from_axis(axis, trajectory)
    f = trajectory.frequency
    ref = feedforward.Sinusoid(trajectory.amplitude, f, ramp=1.0 / f)
    load_model = load_model or axis.load.aero_model
    lt = None
    if load_model == "core":
        lt = core_aero_torque_model(axis, trajectory)
    if load_model == "drag" or (load_model == "core" and lt is None):
        lt = drag_torque_model(axis, trajectory)
    if axis.load.gravity and axis.load.include_wing:
        lt = combine(lt, gravity_torque_model(axis, trajectory))
    ff = feedforward.ideal(plant, lt)
    fir_info = None
    if fir:
        taps, npre, fir_info = feedforward.fir_design(plant, g, f, n_taps=axis.design.fir_taps)
        ff = dataclasses.replace(ff, fir=taps, fir_pre=npre)
    t_end = (1 + periods_settle + periods_eval) / f
    sim = simulate(plant, g, ref, t_end, ff=ff, load_torque=lt)
    sim_nq = simulate(plant, g, ref, t_end, ff=ff, load_torque=lt, quantize=False)
    sim0 = simulate(plant, g, ref, t_end, ff=None, load_torque=lt)
    m = int(round(periods_eval / f / plant.Ts))
    win = slice(sim.t.size - m, sim.t.size)
    ns = plant.substeps
    win_sub = slice(win.start * ns, win.stop * ns)
    tt = sim.t[win]

    def track(s):
        y = s.load_angle[win]
        r = s.load_ref[win]
        Y, R = fundamental(y, tt, f), fundamental(r, tt, f)
        e = r - y
        harm = [abs(fundamental(y, tt, f, k)) for k in range(2, 6)]
        return dict(amplitude_error_pct=(abs(Y) / abs(R) - 1) * 100, phase_error=float(np.angle(Y / R)),
                    rms_error=float(np.sqrt(np.mean(e**2))), max_error=float(np.max(np.abs(e))),
                    harmonics=harm, harmonics_rel_pct=[100 * h / abs(Y) for h in harm],
                    peak_current=float(np.max(np.abs(s.current[win_sub]))),
                    rms_current=float(np.sqrt(np.mean(s.current[win_sub] ** 2))),
                    peak_voltage=float(np.max(np.abs(s.voltage[win_sub]))),
                    rms_voltage=float(np.sqrt(np.mean(s.voltage[win_sub] ** 2))))

    met = track(sim)
    met_noff = track(sim0)
    dq = sim.u[win] - sim_nq.u[win]
    met.update(
        quantization_current_rms=float(np.sqrt(np.mean(dq**2))),
        quantization_current_peak=float(np.max(np.abs(dq))),
        count_current_d_step=float(g.kd / (g.tf + plant.Ts) * plant.q),
        count_current_nyquist=float(pid.nyquist_gain(g, plant.Ts) * plant.q),
        no_ff=met_noff, fir=fir_info,
        limits=dict(peak_current=plant.i_max, rms_current=plant.i_cont, voltage=plant.v_max),
        load_inertia=plant.J_load, motor_side_inertia=plant.J,
        ff_gains=dict(kv=ff.kv, ka=ff.ka, kc=ff.kc, lead=ff.lead),
    )
    return Tracking(trajectory=trajectory, sim=sim, sim_noff=sim0, window=win, metrics=met)


# --------------------------------------------------------------------------------------
# Whole pipeline
# --------------------------------------------------------------------------------------

@dataclasses.dataclass
class AxisReport:
    axis: Axis
    plant: AxisPlant
    tuning: TuningResult
    pc: dict
    own: dict
    checks: dict
    tracks: list[Tracking]
    targets: dict
    passfail: list[dict]
    drive: dict
    robust: list[dict] = dataclasses.field(default_factory=list)

    def summary(self) -> dict:
        """The per-axis JSON summary: first the numbers the stage's targets judge (margins, Ms, tracking errors,
        peak current), then gains, method and the secondary metrics."""
        tr = self.tracks[0].metrics
        g = self.tuning.gains
        return {
            "phase_margin_deg": self.pc["pm"] * DEG,
            "gain_margin_db": self.pc["gm_db"],
            "ms": self.own["ms"],
            "mt": self.own["mt"],
            "crossover_hz": self.own["crossover"] / (2 * math.pi),
            "tracking_amplitude_error_pct": tr["amplitude_error_pct"],
            "tracking_phase_error_deg": tr["phase_error"] * DEG,
            "peak_current_A": tr["peak_current"],
            "gains": {"si": g.to_dict(), "ff_si": {"kv_A_per_rad_s": tr["ff_gains"]["kv"],
                                                   "ka_A_per_rad_s2": tr["ff_gains"]["ka"],
                                                   "kc_A": tr["ff_gains"]["kc"]},
                      "drive_units": self.drive},
            "method": self.tuning.method,
            "disk_margin_alpha": self.own["disk_alpha"],
            "bandwidth_hz": self.own["bandwidth"] / (2 * math.pi),
            "rise_time_s": self.pc["rise_time"],
            "overshoot_pct": self.pc["overshoot_pct"],
            "settling_time_s": self.pc["settling_time"],
            "trajectories": [
                {"name": t.trajectory.name, "amplitude_deg": t.trajectory.amplitude * DEG,
                 "frequency_hz": t.trajectory.frequency,
                 "amplitude_error_pct": t.metrics["amplitude_error_pct"],
                 "phase_error_deg": t.metrics["phase_error"] * DEG,
                 "rms_error_deg": t.metrics["rms_error"] * DEG,
                 "harmonics_2_5_deg": [h * DEG for h in t.metrics["harmonics"]],
                 "peak_current_A": t.metrics["peak_current"], "rms_current_A": t.metrics["rms_current"],
                 "peak_voltage_V": t.metrics["peak_voltage"],
                 "quantization_current_rms_A": t.metrics["quantization_current_rms"],
                 "no_ff_amplitude_error_pct": t.metrics["no_ff"]["amplitude_error_pct"],
                 "no_ff_phase_error_deg": t.metrics["no_ff"]["phase_error"] * DEG}
                for t in self.tracks],
            "pass": all(r["pass"] for r in self.passfail),
            "failed": [r["name"] for r in self.passfail if not r["pass"]],
        }


def _passfail(cfg: StageConfig, pc: dict, own: dict, tracks: list[Tracking]) -> list[dict]:
    t = cfg.targets
    rows = [
        dict(name="phase margin", value=pc["pm"] * DEG, limit=f">= {t.phase_margin_min * DEG:.1f} deg",
             ok=pc["pm"] >= t.phase_margin_min, why="more delay/lag at crossover than the PID lead provides"),
        dict(name="gain margin", value=pc["gm_db"], limit=f">= {t.gain_margin_min_db:.1f} dB",
             ok=pc["gm_db"] >= t.gain_margin_min_db, why="loop gain too high near the phase crossover"),
        dict(name="Ms", value=own["ms"], limit=f"<= {t.ms_max:.2f}", ok=own["ms"] <= t.ms_max,
             why="Nyquist curve too close to −1"),
    ]
    for tr in tracks:
        m, nm = tr.metrics, tr.trajectory.name
        lim = m["limits"]
        rows += [
            dict(name=f"{nm}: amplitude error", value=abs(m["amplitude_error_pct"]),
                 limit=f"<= {t.amplitude_error_max_pct:.2f} %", ok=abs(m["amplitude_error_pct"])
                 <= t.amplitude_error_max_pct, why="feed-forward/plant mismatch not removed by feedback"),
            dict(name=f"{nm}: phase error", value=abs(m["phase_error"]) * DEG,
                 limit=f"<= {t.phase_error_max * DEG:.2f} deg", ok=abs(m["phase_error"]) <= t.phase_error_max,
                 why="uncompensated lag (delay, current loop, friction)"),
            dict(name=f"{nm}: peak current", value=m["peak_current"], limit=f"<= {lim['peak_current']:.2f} A",
                 ok=m["peak_current"] <= lim["peak_current"], why="trajectory needs more torque than the drive gives"),
            dict(name=f"{nm}: RMS current", value=m["rms_current"], limit=f"<= {lim['rms_current']:.2f} A",
                 ok=m["rms_current"] <= lim["rms_current"], why="thermal limit of motor/drive exceeded"),
            dict(name=f"{nm}: peak voltage", value=m["peak_voltage"], limit=f"<= {lim['voltage']:.2f} V",
                 ok=m["peak_voltage"] <= lim["voltage"], why="back-EMF + R·I exceed the supply"),
        ]
    for r in rows:
        r["pass"] = bool(r.pop("ok"))
        if r["pass"]:
            r["why"] = ""
    return rows


def design_axis(cfg: StageConfig, name: str, method: str | None = None, *, sweep: bool = True,
                periods_settle: int = 3, periods_eval: int = 2, load_model: str | None = None) -> AxisReport:
    """Design and evaluate one axis ("primary" or "secondary")."""
    axis = cfg.axis(name)
    plant = AxisPlant.from_axis(axis)
    res = tune(plant, axis.design, method)
    g = res.gains
    pc = margins_python_control(plant, g)
    own = margins_own(plant, g)
    checks = cross_checks(plant, g, pc, own, sweep=sweep)
    tracks = [tracking(axis, g, tr, periods_settle=periods_settle, periods_eval=periods_eval,
                       fir=axis.design.fir_feedforward, load_model=load_model)
              for tr in axis.trajectories]
    kv, ka = tracks[0].metrics["ff_gains"]["kv"], tracks[0].metrics["ff_gains"]["ka"]
    dr = axis.drive
    drive = drive_units.to_drive_units(g, kv, ka, axis.encoder.counts_per_rev,
                                       (dr.register_scale_p, dr.register_scale_i, dr.register_scale_d))
    return AxisReport(axis=axis, plant=plant, tuning=res, pc=pc, own=own, checks=checks, tracks=tracks,
                      targets=dataclasses.asdict(cfg.targets), passfail=_passfail(cfg, pc, own, tracks),
                      drive=drive, robust=robustness(plant, g))


def parameter_rows(axis: Axis) -> list[dict]:
    """All documented parameters of an axis, grouped."""
    rows = []
    for group in ("motor", "gear", "load", "drive", "encoder", "design"):
        for r in parameter_table(getattr(axis, group)):
            rows.append(dict(group=group, **r))
    w = aluminium_wing()
    rows.append(dict(group="wing", key="mass_kg", value=w.mass, unit="kg",
                     source="Table 3.2: ρ t A of the right triangle 3.8 × 11.4 cm, 0.42 mm",
                     uncertainty="±5 % (thickness)"))
    for ax_ in "xyz":
        rows.append(dict(group="wing", key=f"I_{ax_}{ax_}_kgm2", value=getattr(w.props, f"I_{ax_}{ax_}"),
                         unit="kg·m²", source="MassProperties.from_planform (about the root corner)",
                         uncertainty="planform shape assumed (straight leading edge)"))
    return rows
