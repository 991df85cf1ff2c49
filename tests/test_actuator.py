"""Actuator–wing coupling: the actuator models against the stage's plant, the co-design optima, the limits."""

import dataclasses
import math

import numpy as np
import pytest

from flapopt.design.actuator_codesign import ActuatorCodesignProblem, ActuatorSpec
from flapopt.design.passive_pitch import PassivePitchProblem, PassivePitchSpec, summarise, wing_with_axis_offset
from flapopt.errors import InputError
from flapopt.model.actuator import DCMotor, LinearActuator, dc_motor_current_rate, dc_motor_joint, linear_actuator_joint
from flapopt.model.presets import hawkmoth_ch5
from flapopt.stage.params import default_primary
from flapopt.stage.plant import AxisPlant
from flapopt.stage.wing_drive import dc_motor_from_stage

RNG = np.random.default_rng(7)


def test_dc_motor_equations_and_parameters_are_the_stage_plant():
    """The co-design's motor equations with the stage's PI current loop closed around them give the
    stage's own state-space model (flapopt.stage.plant.AxisPlant.continuous, "pi" model)."""
    axis = default_primary()
    plant = AxisPlant.from_axis(axis)
    motor = dc_motor_from_stage()
    assert motor.resistance == plant.R and motor.inductance == plant.L and motor.torque_constant == plant.kt
    assert motor.voltage_max == plant.v_max and motor.current_continuous == plant.i_cont
    A, B, _, _ = plant.continuous()
    kp, ki = plant.current_gains
    el_inertia = dc_motor_joint(motor, 1.0, 0.0)["inertia"]
    for _ in range(5):
        th, om, i, z = RNG.normal(size=4) * [1, 50, 2, 1e-3]
        i_ref = RNG.normal()
        V = kp * (i_ref - i) + ki * z
        el = dc_motor_joint(motor, 1.0, i)
        om_dot = (el["torque"] - el["damping"] * om) / (el_inertia + plant.J_load)  # the stage's load on the axis
        ref = A @ np.array([th, om, i, z]) + B @ np.array([i_ref, 0.0])
        assert om_dot == pytest.approx(ref[1], rel=1e-12)
        assert dc_motor_current_rate(motor, V, i, om, 1.0) == pytest.approx(ref[2], rel=1e-12)


def test_reflected_actuator_energies_and_power():
    k, m, c, T, F = 3e3, 1e-4, 0.2, 2500.0, 1.5
    el = linear_actuator_joint(k, m, c, T, F)
    a, da = 0.7, 120.0
    d, dd = a / T, da / T  # tip displacement and speed
    assert 0.5 * el["stiffness"] * a**2 == pytest.approx(0.5 * k * d**2, rel=1e-14)
    assert 0.5 * el["inertia"] * da**2 == pytest.approx(0.5 * m * dd**2, rel=1e-14)
    assert (el["torque"] - el["damping"] * da) * da == pytest.approx((F - c * dd) * dd, rel=1e-14)


def _le_moth():
    moth = hawkmoth_ch5()
    return dataclasses.replace(moth, wing=wing_with_axis_offset(moth.wing, 11.62e-3))


@pytest.fixture(scope="module")
def passive():
    # the start of the co-designs; its stability is not under test here (on the leading edge the Floquet
    # constraint is inactive at this optimum), so it is solved without the constraint's dense rows
    pp = PassivePitchProblem(_le_moth(), PassivePitchSpec(stability_margin=None), ipopt_options={"ipopt.max_iter": 300})
    sol = pp.solve(pp.start(roll_amplitude=math.radians(50), pitch_amplitude=math.radians(65), pitch_phase=1.6,
                            natural_frequency=2 * math.pi * 84.6))
    assert sol.success
    return pp, sol


def test_linear_actuator_codesign_is_a_stable_hover_and_its_elasticity_saves_power(passive):
    pp, ps = passive
    ap = ActuatorCodesignProblem(_le_moth(), ActuatorSpec(kind="linear"), ipopt_options={"ipopt.max_iter": 500})
    sol = ap.solve(ap.start_from(ps, pp))
    assert sol.success, sol.reasons
    s = summarise(ap, sol)
    assert s["lift_to_weight"] == pytest.approx(1.0, abs=1e-8)
    assert sol.checks["resimulation"]["passed"] and sol.checks["resimulation"]["beats"] >= 30
    assert sol.checks["time_domain"]["passed"]
    # the actuator stores no energy over a wingbeat: its mean power is the wing's (= the dissipation)
    assert s["actuator_power_mean_W"] == pytest.approx(s["wing_power_mean_W"], rel=1e-4)
    # coupled oscillators: the drive needs less RMS power than the prescribed-roll optimum's wing root
    assert s["power_rms_W"] < ps.summary["power_rms_W"]
    assert s["voltage_max_V"] <= ap.spec.linear.voltage_max * (1 + 1e-6)
    assert s["stroke_max_m"] <= ap.spec.linear.stroke_max * (1 + 1e-4)
    assert all(isinstance(a, str) for a in s["active_bounds"])
    # the resonance of the coupled system (roll, pitch, mode; air linearised on the orbit) against an
    # independent central-difference Jacobian averaged over the same orbit
    f, _, names, scale = ap.ode(sol)
    o = ap.ocp
    t = float(sol.value(o.at_t0(o.t))) + np.arange(128) * sol.T / 128
    X = np.concatenate([np.asarray(sol.sample(nm, t)[1], float).reshape(128, -1) for nm in names], axis=1)
    A = np.zeros((len(names), len(names)))
    for tk, xk in zip(t, X, strict=True):
        for j in range(len(names)):
            h = 1e-6 * scale[j]
            e = np.zeros(len(names))
            e[j] = h
            A[:, j] += (np.asarray(f(tk, xk + e)).ravel() - np.asarray(f(tk, xk - e)).ravel()) / (2 * h)
    lam = np.linalg.eigvals(A / 128)
    fd = sorted(abs(x) / 2 / math.pi for x in lam if x.imag > 0)
    assert [m["natural_frequency_hz"] for m in s["coupled_modes"]] == pytest.approx(fd, rel=1e-5)
    # the pitch rotation, added mass and the mode load the roll axis: below the roll-axis-alone estimate
    assert s["roll_natural_frequency_coupled_hz"] < s["roll_natural_frequency_hz"]


def test_dc_motor_codesign_tunes_the_drive_train_to_resonance(passive):
    pp, ps = passive
    ap = ActuatorCodesignProblem(_le_moth(), ActuatorSpec(kind="dc", motor=dc_motor_from_stage()),
                                 ipopt_options={"ipopt.max_iter": 500})
    sol = ap.solve(ap.start_from(ps, pp))
    assert sol.success, sol.reasons
    s = summarise(ap, sol)
    f = sol.parameters["frequency_hz"]
    # the spring cancels the reflected rotor + wing inertia at the flapping frequency
    assert s["roll_natural_frequency_hz"] == pytest.approx(f, rel=0.1)
    # electrical = wing + losses (copper, friction), all positive on average
    assert s["electrical_power_mean_W"] > s["wing_power_mean_W"] > 0
    assert 0 < s["copper_loss_mean_W"] < s["electrical_power_mean_W"] - s["wing_power_mean_W"] + 1e-12
    assert s["current_rms_A"] <= ap.spec.motor.current_continuous


def test_a_stiff_massless_actuator_is_the_prescribed_roll_problem(passive):
    """Roll through a massless actuator of stiffness k_a with a harmonic drive: the wing-root power
    converges to the prescribed-roll (passive-pitch) optimum as O(1/k_a)."""
    pp, ps = passive
    act = LinearActuator(mass=0.0, damping=0.0, voltage_max=1e7, stroke_max=1.0, stiffness_bounds=(1.0, 1e10))
    ap = ActuatorCodesignProblem(_le_moth(), ActuatorSpec(linear=act, harmonics=1, objective="wing_rms"),
                                 ipopt_options={"ipopt.max_iter": 500})
    T = 2666.0
    k_res = ap.model.inertia[0] * (2 * math.pi * 25.0) ** 2 * T**2  # N/m: rigid roll resonance at 25 Hz
    errors = []
    for r in (40, 160):  # each started from the prescribed-roll optimum, the drive consistent with k_a
        s = ap.solve(ap.start_from(ps, pp, transmission=T, stiffness=r * k_res),
                     fix={"actuator_stiffness": r * k_res, "transmission": T})
        assert s.success, s.reasons
        errors.append(s.summary["power_rms_W"] / ps.summary["power_rms_W"] - 1)
    order = math.log(errors[0] / errors[1]) / math.log(4.0)
    assert 0.8 < order < 1.2 and 0 < errors[1] < 0.02
    assert s.summary["roll_amplitude_deg"] == pytest.approx(math.degrees(abs(ps.variables["roll_amplitude"])), rel=0.02)


@pytest.mark.parametrize("kw,match", [({"kind": "hydraulic"}, "kind must be one of"), ({"kind": "dc"}, "needs motor"),
                                      ({"harmonics": 0}, "harmonics"),
                                      ({"objective": "electrical_mean"}, "needs kind='dc'"),
                                      ({"rest": "harmonic"}, "constant rest angle"),
                                      ({"roll_spring": True}, "the actuator is the roll spring")])
def test_bad_actuator_specs_are_refused(kw, match):
    with pytest.raises(InputError, match=match):
        ActuatorSpec(**kw)


def test_bad_actuator_parameters_are_refused():
    with pytest.raises(InputError, match="force_per_volt"):
        LinearActuator(force_per_volt=0.0)
    with pytest.raises(InputError, match="stiffness_bounds"):
        LinearActuator(stiffness_bounds=(10.0, 1.0))
    with pytest.raises(InputError, match="gear_efficiency"):
        dataclasses.replace(dc_motor_from_stage(), gear_efficiency=1.5)
    with pytest.raises(InputError, match="resistance"):
        DCMotor(resistance=-1.0, inductance=1e-4, torque_constant=0.02, back_emf_constant=0.02, rotor_inertia=1e-6)


def test_actuator_script_rejects_bad_options_in_one_line():
    import pathlib
    import subprocess
    import sys

    script = pathlib.Path(__file__).resolve().parents[1] / "problems" / "actuator_codesign.py"
    bad = subprocess.run([sys.executable, str(script), "--sweep-points", "1"], capture_output=True, text=True,
                         timeout=120)
    assert bad.returncode == 2 and "--sweep-points" in bad.stderr and "Traceback" not in bad.stderr


def test_actuator_batch_factory_solves_one_case():
    import importlib.util
    import pathlib

    path = pathlib.Path(__file__).resolve().parents[1] / "problems" / "actuator_codesign.py"
    spec = importlib.util.spec_from_file_location("actuator_codesign_script", path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    prob = mod.build_problem(intervals=40)
    assert set(prob.parameter_info) == set(prob.parameters) and prob.default_time_limit_s > 0
    sol = prob.solve({"transmission_rad_per_m": 2000.0}, start=0, seed=0)
    assert sol.success, sol.reasons
    assert sol.variables["transmission"] == pytest.approx(2000.0)
    rec = sol.to_record()
    assert rec["success"] and "power_rms_W" in rec["outputs"]
