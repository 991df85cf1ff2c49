"""Rotation-stage model: parameters/TOML validation, wing inertia, discretisation, PID, simulation."""

import dataclasses
import math

import control as ct
import numpy as np
import pytest
from scipy.integrate import solve_ivp

from flapopt.errors import InputError
from flapopt.stage import feedforward, load, params, pid, plant, simulate


def _write(tmp_path, text):
    p = tmp_path / "c.toml"
    p.write_text(text)
    return p


# -- parameters -------------------------------------------------------------------------

def test_toml_override_converts_units_and_replaces_trajectories(tmp_path):
    p = _write(tmp_path, """
[primary.motor]
resistance_ohm = 0.7
[primary.drive]
current_loop_bandwidth_hz = 500.0
[secondary.gear]
ratio = 3.8
[[secondary.trajectory]]
name = "pitch"
amplitude_deg = 20.0
frequency_hz = 3.0
wing_axis = "y"
[targets]
phase_margin_min_deg = 40.0
""")
    cfg = params.load_config(p)
    assert cfg.primary.motor.resistance == 0.7
    assert cfg.primary.drive.current_loop_bandwidth == pytest.approx(2 * math.pi * 500.0)
    assert cfg.secondary.gear.ratio == 3.8
    assert len(cfg.secondary.trajectories) == 1
    assert cfg.secondary.trajectories[0].amplitude == pytest.approx(math.radians(20.0))
    assert cfg.targets.phase_margin_min == pytest.approx(math.radians(40.0))
    # untouched values keep their defaults
    assert cfg.primary.motor.torque_constant == params.default_primary().motor.torque_constant


@pytest.mark.parametrize("text, words", [
    ("[primary.motor]\nrotor_inertia_kgm2 = -1e-6\n", ["rotor_inertia_kgm2", "> 0"]),
    ("[primary.motor]\nresistnce_ohm = 1.0\n", ["unknown key", "resistnce_ohm"]),
    ("[tertiary]\nx = 1\n", ["unknown section", "tertiary"]),
    ("[primary.drive]\nmax_duty = 1.5\n", ["max_duty", "<="]),
    ("[primary.load]\nwing_axis = \"q\"\n", ["wing_axis", "one of"]),
    ("[primary.gear]\nratio = \"3.7\"\n", ["ratio", "number"]),
    ("[targets]\nms_max = 1.0\n", ["ms_max"]),
    ("[primary.design]\nphase_margin_deg = 95\n", ["phase_margin_deg"]),
    ("[primary.design]\nmt_max = 0.9\n", ["mt_max"]),
    ("not toml = = 1", ["not valid TOML"]),
])
def test_bad_config_is_rejected_with_the_key_named(tmp_path, text, words):
    with pytest.raises(InputError) as exc:
        params.load_config(_write(tmp_path, text))
    for w in words:
        assert w in str(exc.value)


def test_missing_config_file():
    with pytest.raises(InputError, match="not found"):
        params.load_config("/nonexistent/stage.toml")


def test_every_numeric_default_is_documented():
    ax = params.default_primary()
    for group in (ax.motor, ax.gear, ax.load, ax.drive, ax.encoder):
        for row in params.parameter_table(group):
            assert row["source"] and row["uncertainty"], row["key"]


# -- wing ---------------------------------------------------------------------------------

def test_wing_inertia_matches_closed_form_and_grid():
    w = load.aluminium_wing()
    W, L, t, rho = load.WING_CHORD, load.WING_SPAN, load.WING_THICKNESS, load.WING_DENSITY
    sigma = rho * t
    assert w.mass == pytest.approx(sigma * W * L / 2, rel=1e-9)
    assert w.about("x") == pytest.approx(sigma * W * L**3 / 12, rel=1e-6)  # ∫ y² c(y) dy
    # independent brute-force grid over the triangle for an offset pitch axis
    n = 1500
    x = (np.arange(n) + 0.5) / n * W
    y = (np.arange(n) + 0.5) / n * L
    X, Y = np.meshgrid(x, y)
    inside = X <= W * (1 - Y / L)
    dA = (W / n) * (L / n)
    dx, dy = 0.025, -0.01
    Iy = sigma * np.sum(((X + dx) ** 2)[inside]) * dA
    Iz = sigma * np.sum(((X + dx) ** 2 + (Y + dy) ** 2)[inside]) * dA
    assert w.about("y", dx, dy) == pytest.approx(Iy, rel=2e-3)
    assert w.about("z", dx, dy) == pytest.approx(Iz, rel=2e-3)


def test_drag_model_opposes_motion_and_core_model_agrees_in_sign():
    ax = params.default_primary()
    tr = ax.trajectories[0]
    t = np.linspace(0.01, 0.19, 37)
    rate = np.cos(2 * np.pi * tr.frequency * t)
    d = load.drag_torque_model(ax, tr)(t)
    assert np.all(d * rate <= 0) and np.max(np.abs(d)) > 1e-5
    core = load.core_aero_torque_model(ax, tr)
    if core is not None:
        c = core(t)
        big = np.abs(rate) > 0.5
        assert np.all(np.sign(c[big]) == np.sign(d[big]))


# -- discretisation -----------------------------------------------------------------------

@pytest.mark.parametrize("delay_samples", [0.0, 1.0, 0.3, 1.7])
def test_discretize_with_delay_matches_fine_ode_integration(delay_samples):
    ax = params.default_primary()
    p = plant.AxisPlant.from_axis(ax)
    A, B, C, _ = p.continuous()
    Ts = p.Ts
    delay = delay_samples * Ts
    Ad, Bd, Cd, _ = plant.discretize(A, B[:, :1], C[:1], Ts, delay)
    rng = np.random.default_rng(1)
    u = rng.normal(size=12)
    # discrete recursion
    xs = np.zeros(Ad.shape[0])
    yd = []
    for k in range(u.size):
        yd.append((Cd @ xs)[0])
        xs = Ad @ xs + Bd[:, 0] * u[k]
    # continuous reference: piecewise-constant input shifted by the delay
    def uc(t):
        k = int(math.floor((t - delay) / Ts + 1e-12))
        return u[k] if 0 <= k < u.size else 0.0
    yc = [0.0]
    x = np.zeros(A.shape[0])
    edges = sorted(set([k * Ts for k in range(u.size)] + [k * Ts + delay for k in range(u.size)]))
    t_now = 0.0
    for k in range(1, u.size):
        for e in [e for e in edges if t_now + 1e-9 * Ts < e < k * Ts - 1e-9 * Ts] + [k * Ts]:
            um = uc(0.5 * (t_now + e))
            sol = solve_ivp(lambda _t, xx, um=um: A @ xx + B[:, 0] * um, (t_now, e), x,
                            rtol=1e-11, atol=1e-14, method="LSODA")
            x = sol.y[:, -1]
            t_now = e
        yc.append((C[:1] @ x)[0])
    np.testing.assert_allclose(yd, yc, rtol=1e-6, atol=1e-10 * max(1.0, np.max(np.abs(yc))))


def test_discrete_without_delay_equals_python_control_c2d():
    p = plant.AxisPlant.from_axis(params.default_secondary())
    p0 = dataclasses.replace(p, delay=0.0)
    A, B, C, D = p0.continuous()
    ref = ct.c2d(ct.ss(A, B[:, :1], C[:1], D[:1, :1]), p0.Ts, "zoh")
    w = 2 * np.pi * np.array([1.0, 10.0, 100.0, 400.0])
    np.testing.assert_allclose(p0.frequency_response(w), np.squeeze(ref(np.exp(1j * w * p0.Ts))),
                               rtol=1e-9)


# -- PID -----------------------------------------------------------------------------------

def test_discrete_pid_matches_its_transfer_function_and_antiwindup():
    g = pid.PIDGains(kp=2.0, ki=30.0, kd=0.05, tf=7e-4)
    Ts = 1e-3
    e = np.sin(np.arange(200) * 0.05) + (np.arange(200) > 50)
    c = pid.DiscretePID(g, Ts)
    u = np.array([c.step(x) for x in e])
    ref = ct.forced_response(pid.transfer_function(g, Ts), T=np.arange(200) * Ts, U=e)
    np.testing.assert_allclose(u, np.squeeze(ref.outputs), rtol=1e-9, atol=1e-9)
    # clipped: the integrator must stop growing while saturated
    c = pid.DiscretePID(g, Ts, u_max=1.0)
    for _ in range(500):
        c.step(1.0)
    assert c.integ < 1.0 + g.ki * Ts
    c_free = pid.DiscretePID(g, Ts)
    for _ in range(500):
        c_free.step(1.0)
    assert c_free.integ == pytest.approx(500 * g.ki * Ts)


# -- simulation ----------------------------------------------------------------------------

def _ideal_error(Ts):
    ax = params.default_primary()
    p = plant.AxisPlant.from_axis(ax)
    p = dataclasses.replace(p.idealized(), Ts=Ts, wc=1e3 / Ts)
    g = pid.PIDGains(kp=1.0, ki=5.0, kd=0.02, tf=1e-3)
    tr = ax.trajectories[0]
    ref = feedforward.Sinusoid(tr.amplitude, tr.frequency, ramp=1 / tr.frequency)
    ff = feedforward.ideal(p, coulomb=False)
    res = simulate.simulate(p, g, ref, 0.6, ff=ff, quantize=False, saturate=False)
    res0 = simulate.simulate(p, g, ref, 0.6, ff=None, quantize=False, saturate=False)
    e = res.load_ref - res.load_angle
    e0 = res0.load_ref - res0.load_angle
    return np.sqrt(np.mean(e[-200:] ** 2)), np.sqrt(np.mean(e0[-200:] ** 2)), tr.amplitude


def test_ideal_feedforward_on_ideal_plant_drives_error_to_zero():
    e1, e1_noff, amp = _ideal_error(1e-3)
    e2, _, _ = _ideal_error(0.5e-3)
    assert e1 < 1e-4 * amp  # already tiny at 1 kHz
    assert e1 < 1e-3 * e1_noff  # feed-forward does the work, not feedback
    assert e2 < 0.35 * e1  # and it vanishes as T_s → 0 (O(T²))


def test_simulated_current_respects_the_drive_limit():
    ax = params.default_primary()
    p = plant.AxisPlant.from_axis(ax)
    p = dataclasses.replace(p, i_max=0.2)
    g = pid.PIDGains(kp=1.7, ki=12.0, kd=0.05, tf=7e-4)
    ref = feedforward.Sinusoid(math.radians(60), 5.0, ramp=0.2)
    res = simulate.simulate(p, g, ref, 0.6, ff=feedforward.ideal(p))
    assert np.max(np.abs(res.u)) <= 0.2 + 1e-12
    assert np.max(np.abs(res.current)) <= 0.2 * 1.2  # current loop overshoot only


def test_load_inertia_composition():
    sec = params.default_secondary()
    j = load.load_inertia(sec.load)
    no_stage = dataclasses.replace(sec.load, carries_primary_stage=False)
    assert j - load.load_inertia(no_stage) == pytest.approx(sec.load.primary_stage_inertia)
    no_wing = dataclasses.replace(sec.load, include_wing=False)
    assert j - load.load_inertia(no_wing) == pytest.approx(load.aluminium_wing().about("y", 0.025))
    p = plant.AxisPlant.from_axis(sec)
    g = sec.gear
    assert p.J == pytest.approx(sec.motor.rotor_inertia + g.inertia + j / (g.ratio**2 * g.efficiency))


def test_core_aero_load_model_runs_in_tracking():
    from flapopt.stage import evaluate, tuning
    ax = params.default_primary()
    ax = dataclasses.replace(ax, load=dataclasses.replace(ax.load, aero_model="core"))
    p = plant.AxisPlant.from_axis(ax)
    g = tuning.shape(p, 2 * math.pi * 15.0, math.radians(55.0))
    tr = evaluate.tracking(ax, g, ax.trajectories[0], periods_settle=1, periods_eval=1)
    assert abs(tr.metrics["amplitude_error_pct"]) < 1.0


def test_drive_unit_conversion_factors():
    from flapopt.stage import drive_units
    g = pid.PIDGains(kp=2.0, ki=40.0, kd=0.06, tf=7e-4)
    d = drive_units.to_drive_units(g, kv=5e-5, ka=4.5e-4, counts_per_rev=2000, scales=(10.0, 1.0, 1000.0))
    qc_per_rad = 2000 / (2 * math.pi)
    assert d["kp_mA_per_qc"] == pytest.approx(2000.0 / qc_per_rad)
    assert d["kd_mA_s_per_qc"] == pytest.approx(60.0 / qc_per_rad)
    assert d["register_p"] == round(10 * 2000.0 / qc_per_rad)
    assert d["register_d"] == round(1000 * 60.0 / qc_per_rad)
    assert d["register_velocity_ff"] == 50  # µA/(rad/s), maxon app note
    assert d["register_scaling_verified"] is False


def test_gravity_load_is_fed_forward(tmp_path):
    from flapopt.stage import evaluate, tuning
    cfg = params.load_config(_write(tmp_path, "[primary.load]\ngravity = true\n"))
    ax = cfg.primary
    tr = ax.trajectories[0]
    w = load.aluminium_wing()
    tq = load.gravity_torque_model(ax, tr)
    t_peak = 0.25 / tr.frequency  # θ_ref = +A
    d = w.first_moment[1] / w.mass  # centre of mass along the span (L/3 for the triangle)
    assert d == pytest.approx(load.WING_SPAN / 3, rel=1e-6)
    assert tq(np.array([t_peak]))[0] == pytest.approx(w.mass * 9.81 * d * math.sin(tr.amplitude), rel=1e-9)
    p = plant.AxisPlant.from_axis(ax)
    g = tuning.shape(p, 2 * math.pi * 15.0, math.radians(55.0))
    with_g = evaluate.tracking(ax, g, tr, periods_settle=1, periods_eval=1).metrics
    assert abs(with_g["amplitude_error_pct"]) < 0.1 and abs(with_g["phase_error"]) < math.radians(0.1)


def test_inertial_torque_is_the_axis_component_of_the_core_eq_4_9():
    structure = pytest.importorskip("flapopt.model.structure")
    w = load.aluminium_wing()
    I0 = w.props.tensor
    for i, axis in enumerate("xyz"):
        tr = params.Trajectory(name=axis, amplitude=math.radians(40.0), frequency=5.0, wing_axis=axis)
        t = np.array([0.013, 0.071, 0.152])
        ours = load.inertial_torque_model(w.about(axis), tr)(t)
        wf = 2 * np.pi * tr.frequency
        for k, tk in enumerate(t):
            om = np.zeros(3)
            omd = np.zeros(3)
            om[i] = tr.amplitude * wf * np.cos(wf * tk)
            omd[i] = -tr.amplitude * wf**2 * np.sin(wf * tk)
            M = np.asarray(structure.rigid_inertial_moment(I0, om, omd)).ravel()
            assert M[i] == pytest.approx(ours[k], rel=1e-9, abs=1e-15)
