"""Passive pitch: the AD-derived hinge equation, its energy balance, time integration, and the hover optima.

Independent references: a hand-derived rigid-wing pitch equation with the numpy strip-sum
aerodynamics (``blade_element_loads``), the separately derived modal model
(``structure.modal_functions``, ``WingModel``), scipy's solve_ivp, CVODES shooting, and the
prescribed-pitch hover problem as the stiff-hinge limit.
"""

import dataclasses
import math

import casadi as ca
import numpy as np
import pytest
from scipy.integrate import solve_ivp

from flapopt.analysis.periodic import integrate
from flapopt.design.hover import HoverProblem
from flapopt.design.passive_pitch import PassivePitchProblem, PassivePitchSpec, summarise, wing_with_axis_offset
from flapopt.errors import InputError
from flapopt.model.aero import blade_element_loads
from flapopt.model.hinge import ArticulatedWingModel
from flapopt.model.kinematics import Kinematics
from flapopt.model.presets import hawkmoth_ch4, hawkmoth_ch5
from flapopt.model.structure import modal_functions
from flapopt.model.wing_model import WingModel

RNG = np.random.default_rng(15)
B = 11.62e-3  # m: the Ch. 4 pitch axis on the root leading edge (x_s = b)


def _random_state(n_modes=0, gamma=True):
    th = RNG.uniform(-1.2, 1.2, 3) * np.array([1, 1, 0.4 if gamma else 0.0])
    dth = RNG.uniform(-200, 200, 3) * np.array([1, 1, 0.3 if gamma else 0.0])
    ddth = RNG.uniform(-3e4, 3e4, 3) * np.array([1, 1, 0.3 if gamma else 0.0])
    q, dq = RNG.normal(0, 1e-5, n_modes), RNG.normal(0, 3e-3, n_modes)
    joints = {"joint_stiffness": [0.0, RNG.uniform(1e-5, 1e-3), 0.0], "rest_angle": [0.0, RNG.uniform(-0.5, 0.5), 0.0],
              "rest_rate": [0.0, RNG.uniform(-50, 50), 0.0], "joint_damping": [0.0, RNG.uniform(0, 1e-6), 0.0]}
    return th, dth, ddth, q, dq, joints


def _hand_pitch_acceleration(wing, coeffs, th, dth, alpha_dd, k, r, dr, c):
    """(I_yy + ρ λ_w) β̈ = (I_xy − ρ λ_zw1) α̈ cos β + (I_zz − I_xx) α̇² sin β cos β − k(β − r) − c(β̇ − ṙ) + M_y^qs,
    rigid wing, γ = 0 (derived by hand from T = ½ Ωᵀ I₀ Ω with Ω = (α̇ cos β, β̇, α̇ sin β)); M_y^qs from the
    independent strip sum without added mass, the added-mass moment −ρ(λ_zw1 α̈ cos β + λ_w β̈) of Eq. 4.31–4.32."""
    m = wing.mass
    b, da, db = th[1], dth[0], dth[1]
    om = np.array([da * math.cos(b), db, da * math.sin(b)])
    _, mom = blade_element_loads(wing.planform, coeffs, om[None], np.zeros((1, 3)), n_elements=4000, added_mass=False)
    pf, rho = wing.planform, coeffs.fluid_density
    xs = pf.offset_x
    lam_zw1 = -math.pi / 4 * xs * pf.chord_moment(1, 2)  # ∫ −(π/4) c² x_m r dr
    lam_w = math.pi / 4 * xs**2 * pf.chord_moment(0, 2) + math.pi / 128 * pf.chord_moment(0, 4)
    rhs = ((m.I_xy - rho * lam_zw1) * alpha_dd * math.cos(b) + (m.I_zz - m.I_xx) * da**2 * math.sin(b) * math.cos(b)
           - k * (b - r) - c * (db - dr) + mom[0, 1])
    return rhs / (m.I_yy + rho * lam_w)


def test_ad_pitch_equation_matches_the_hand_derived_one_at_random_states():
    moth = hawkmoth_ch4()  # x_s = b: I_xy ≠ 0 couples roll acceleration into pitch
    model = ArticulatedWingModel(moth.wing, moth.coefficients, free=("pitch",))
    for _ in range(12):
        th, dth, ddth, _, _, j = _random_state(gamma=False)
        out = model.evaluate(theta=th, dtheta=dth, ddtheta=ddth, **j)
        hand = _hand_pitch_acceleration(moth.wing, moth.coefficients, th, dth, ddth[0], j["joint_stiffness"][1],
                                        j["rest_angle"][1], j["rest_rate"][1], j["joint_damping"][1])
        assert out["accelerations"][1] == pytest.approx(hand, rel=1e-5, abs=1e-6 * abs(hand) + 1e-3)
        assert out["accelerations"][[0, 2]] == pytest.approx(ddth[[0, 2]], abs=0)  # prescribed stay as given
        assert out["torque_required"][1] == 0.0


def test_elastic_hinged_wing_agrees_with_the_separately_derived_modal_model():
    """Plug the solved β̈ into modal_functions (derived for prescribed angles): its q̈ must equal ours, and
    its generalised force on β must be what the hinge and the air supply."""
    moth = hawkmoth_ch5()
    wing = wing_with_axis_offset(moth.wing, B)  # a_x ≠ 0 too
    model = ArticulatedWingModel(wing, moth.coefficients, free=("pitch",))
    fns = modal_functions(1, "wing")
    w0, z0 = model.modal_parameters()
    for _ in range(8):
        th, dth, ddth, q, dq, j = _random_state(n_modes=1)
        out = model.evaluate(theta=th, dtheta=dth, ddtheta=ddth, q=q, dq=dq, **j)
        acc = out["accelerations"]
        args = [th, dth, acc, q, dq, w0, z0, np.asarray(wing.modes.a).ravel(), model.inertia]
        assert out["ddq"] == pytest.approx(np.asarray(fns["accel"](*args)).ravel(), rel=1e-8)
        Q = np.asarray(fns["gen_force"](*args)).ravel()
        hinge = (-j["joint_stiffness"][1] * (th[1] - j["rest_angle"][1])
                 - j["joint_damping"][1] * (dth[1] - j["rest_rate"][1]))
        assert Q[1] == pytest.approx(out["gen_force_aero"][1] + hinge, rel=1e-8, abs=1e-12)


def test_all_angles_prescribed_is_the_wing_model():
    moth = hawkmoth_ch5()
    art = ArticulatedWingModel(moth.wing, moth.coefficients, free=())
    wm = WingModel(moth.wing, moth.coefficients)
    w0, z0 = wm.modal_parameters()
    for _ in range(5):
        th, dth, ddth, q, dq, _ = _random_state(n_modes=1)
        a = art.evaluate(theta=th, dtheta=dth, ddtheta=ddth, q=q, dq=dq)
        w = {k: np.asarray(v).ravel() for k, v in wm.function(theta=th, dtheta=dth, ddtheta=ddth, q=q, dq=dq,
                                                             omega_n=w0, zeta=z0).items()}
        assert a["p_drive"][0] == pytest.approx(-w["p_total"][0], rel=1e-10)  # the drive supplies −P (Eq. 5.4)
        assert a["ddq"] == pytest.approx(w["ddq"], rel=1e-10)
        assert a["torque_required"] == pytest.approx(w["gen_force"] - a["gen_force_aero"], rel=1e-9, abs=1e-14)
        assert a["force_inertial"] == pytest.approx(w["force_inertial"], rel=1e-12)


@pytest.mark.parametrize("free", [("pitch",), ("roll", "pitch"), ("pitch", "deviation")])
def test_energy_balance_holds_pointwise(free):
    """P_drive = dE/dt + D − P_aero (signs: drive power in, aero power = work rate of the air on the wing,
    D = modal + joint dissipation); E's rate by AD of the energies, P_drive from the torques."""
    moth = hawkmoth_ch5()
    model = ArticulatedWingModel(wing_with_axis_offset(moth.wing, B), moth.coefficients, free=free)
    for _ in range(6):
        th, dth, ddth, q, dq, j = _random_state(n_modes=1)
        j = {**j, "joint_inertia": RNG.uniform(0, 1e-8, 3), "joint_torque": RNG.uniform(-1e-3, 1e-3, 3)}
        j["joint_stiffness"] = RNG.uniform(0, 1e-3, 3)
        j["joint_damping"] = RNG.uniform(0, 1e-6, 3)
        o = model.evaluate(theta=th, dtheta=dth, ddtheta=ddth, q=q, dq=dq, **j)
        lhs = o["p_drive"][0]
        rhs = o["energy_rate"][0] + o["p_damping"][0] + o["p_joint_damping"][0] - o["p_aero"][0]
        assert lhs == pytest.approx(rhs, rel=1e-9, abs=1e-12)
        assert abs(lhs) > 1e-6  # a non-trivial balance


def test_aerodynamic_generalised_forces_have_the_aerodynamic_power():
    moth = hawkmoth_ch5()
    model = ArticulatedWingModel(moth.wing, moth.coefficients, free=("pitch",))
    for _ in range(5):
        th, dth, ddth, q, dq, j = _random_state(n_modes=1)
        o = model.evaluate(theta=th, dtheta=dth, ddtheta=ddth, q=q, dq=dq, **j)
        assert o["gen_force_aero"] @ dth == pytest.approx(o["p_aero"][0], rel=1e-10)
        # the pitch share: Q_β β̇ = M_aero · (∂Ω/∂β̇) β̇, ∂Ω/∂β̇ = (sin γ, cos γ, 0) (Eq. 4.2)
        g = th[2]
        share = o["moment_wing"] @ np.array([math.sin(g), math.cos(g), 0.0]) * dth[1]
        assert o["gen_force_aero"][1] * dth[1] == pytest.approx(share, rel=1e-10)


def test_time_integration_of_the_ad_equation_matches_scipy_on_the_hand_derived_one():
    """Two wingbeats of passive pitch under prescribed harmonic roll: CVODES on the AD equation vs
    solve_ivp (RK45) on the hand-derived one."""
    moth = hawkmoth_ch4()
    model = ArticulatedWingModel(moth.wing, moth.coefficients, free=("pitch",))
    kin = Kinematics.harmonic(roll_amplitude=math.radians(50), pitch_amplitude=0.0, frequency=25.0)
    k, c, r = 4e-4, 2e-8, 0.0
    t, x = ca.SX.sym("t"), ca.SX.sym("x", 2)
    ang, rate, acc = kin.symbolic(t)
    o = model.function(theta=ca.vertcat(ang[0], x[0], 0), dtheta=ca.vertcat(rate[0], x[1], 0),
                       ddtheta=ca.vertcat(acc[0], 0, 0), q=ca.SX(0, 1), dq=ca.SX(0, 1), omega_n=ca.SX(0, 1),
                       zeta=ca.SX(0, 1), joint_inertia=ca.DM.zeros(3), joint_stiffness=ca.DM([0, k, 0]),
                       rest_angle=ca.DM([0, r, 0]), rest_rate=ca.DM.zeros(3), joint_damping=ca.DM([0, c, 0]),
                       joint_torque=ca.DM.zeros(3))
    rhs = ca.Function("rhs", [t, x], [ca.vertcat(x[1], o["accelerations"][1])])
    times = np.linspace(0.004, 0.08, 20)
    x0 = [0.3, 0.0]
    ad = integrate(rhs, x0, 0.0, times)

    def hand(tt, y):
        e = kin.evaluate([tt])
        th = np.array([e["angles"][0, 0], y[0], 0.0])
        dth = np.array([e["rates"][0, 0], y[1], 0.0])
        return [y[1], _hand_pitch_acceleration(moth.wing, moth.coefficients, th, dth, e["accels"][0, 0], k, r, 0.0, c)]

    ref = solve_ivp(hand, (0.0, times[-1]), x0, t_eval=times, rtol=1e-8, atol=1e-9, method="RK45")
    assert ref.success
    assert np.max(np.abs(ad[:, 0] - ref.y[0])) < 1e-5  # rad
    assert np.max(np.abs(ad[:, 1] - ref.y[1])) < 1e-2  # rad/s (peaks ~ 200 rad/s)
    assert np.ptp(ad[:, 0]) > 0.5  # it pitches


# -- the hover optima ------------------------------------------------------------------------------------


def _leading_edge_moth():
    moth = hawkmoth_ch5()
    return dataclasses.replace(moth, wing=wing_with_axis_offset(moth.wing, B))


@pytest.fixture(scope="module")
def passive_le():
    pp = PassivePitchProblem(_leading_edge_moth(), PassivePitchSpec(), ipopt_options={"ipopt.max_iter": 300})
    w0 = pp.start(roll_amplitude=math.radians(50), pitch_amplitude=math.radians(65), pitch_phase=1.6,
                  natural_frequency=2 * math.pi * 84.6)
    return pp, pp.solve(w0)


def test_passive_pitch_optimum_is_a_stable_hover_that_stays_on_its_orbit(passive_le):
    pp, sol = passive_le
    assert sol.success, sol.reasons
    s = summarise(pp, sol)
    assert s["lift_to_weight"] == pytest.approx(1.0, abs=1e-8)
    assert sol.checks["time_domain"]["lift_to_weight"] == pytest.approx(1.0, rel=1e-3)
    assert sol.checks["resimulation"]["beats"] >= 30 and sol.checks["resimulation"]["passed"]
    assert s["floquet_max_abs"] < 1 and sol.checks["time_domain"]["floquet_max_abs"] == pytest.approx(
        s["floquet_max_abs"], rel=1e-2, abs=1e-3)
    # the pitch emerges: feathered at mid-stroke, ~90° ahead of roll, within the hinge stops
    assert 40 < s["pitch_amplitude_deg"] < 90 and abs(s["pitch_mean_deg"]) < 1.0
    assert 1.2 < s["pitch_phase_rad"] < 2.4
    assert s["hinge_stiffness_Nm_per_rad"] > 0
    # an optimum on a bound is reported: the hinge damping goes to zero (it only dissipates)
    assert "hinge_damping (lower)" in s["active_bounds"]


def test_hinge_stops_are_reported_when_active(passive_le):
    _, sol = passive_le
    # without the Floquet constraint (inactive at this optimum, |μ| = 0.11; with it the solve is ~20× dearer)
    pp = PassivePitchProblem(_leading_edge_moth(), PassivePitchSpec(stability_margin=None),
                             ipopt_options={"ipopt.max_iter": 300})
    stop = math.radians(50.0)
    res = pp.solve(sol, bounds={"pitch": (-stop, stop)})
    assert res.converged
    assert any(a["name"] == "pitch" for a in res.active_bounds)
    _, beta = res.sample("pitch")  # the bound holds at the nodes; between them the polynomial may overshoot
    assert np.max(np.abs(beta)) <= stop + 1e-7  # Ipopt relaxes bounds by 1e-8 (relative)
    assert res.summary["pitch_max_deg"] == pytest.approx(50.0, abs=0.05)
    assert res.summary["power_rms_W"] > sol.summary["power_rms_W"]


def test_mid_chord_axis_passive_optimum_is_unstable_and_no_success():
    """Table 5.1's axis (x_s = 0) lies ahead of the centre of pressure: the flow pitches the wing
    broadside, and the optimiser's orbit, unless told to be stable, is Floquet-unstable — the
    re-simulation leaves it (the constrained optimum: tests/test_floquet_constraint.py)."""
    pp = PassivePitchProblem(spec=PassivePitchSpec(elastic=False, stability_margin=None),
                             ipopt_options={"ipopt.max_iter": 300})
    sol = pp.solve(pp.start(roll_amplitude=math.radians(60), pitch_amplitude=math.radians(65), pitch_phase=1.6))
    assert sol.converged and not sol.stable and not sol.success
    assert sol.floquet_max_abs > 1.5
    assert not sol.checks["resimulation"]["passed"]
    assert any("unstable" in r for r in sol.reasons)


def test_a_stiff_hinge_with_a_moving_rest_angle_is_the_prescribed_pitch_problem():
    """β_r(t) = β₀ sin(ωt + φ) through a hinge of stiffness k: the optimum converges to the hover optimum
    (prescribed pitch, Table 5.2 problem) as k grows, in power and in the design variables."""
    hp = HoverProblem(ipopt_options={"ipopt.max_iter": 300})
    h = hp.solve(hp.start(roll_amplitude=math.radians(60), pitch_amplitude=math.radians(68), pitch_phase=1.6,
                          natural_frequency=2 * math.pi * 84.6))
    p_hover = hp.power_rms_nlp(h)
    # a stiff hinge is stable (|μ| ≪ 1): the Floquet constraint would be inactive, and is left out
    pp = PassivePitchProblem(spec=PassivePitchSpec(rest="harmonic", stability_margin=None),
                             ipopt_options={"ipopt.max_iter": 300})
    inertia = 1.85e-9  # kg·m²: I_yy + added pitch inertia of the Table 5.1 wing
    errors = []
    P = h.variables
    for k in (0.008, 0.032, 0.1):
        c = math.sqrt(k * inertia)  # pitch-mode damping ratio 0.5
        w0 = pp.start(roll_amplitude=P["roll_amplitude"], pitch_amplitude=P["pitch_amplitude"],
                      pitch_phase=P["pitch_phase"], natural_frequency=P["natural_frequency"], hinge_stiffness=k,
                      hinge_damping=c)
        s = pp.solve(w0, fix={"hinge_stiffness": k, "hinge_damping": c})
        assert s.success, s.reasons
        errors.append(abs(s.summary["power_rms_W"] / p_hover - 1))
    assert errors[0] > errors[1] > errors[2] and errors[2] < 2e-3
    assert s.variables["roll_amplitude"] == pytest.approx(P["roll_amplitude"], rel=2e-3)
    assert s.variables["rest_amplitude"] == pytest.approx(P["pitch_amplitude"], rel=2e-3)
    assert s.variables["rest_phase"] == pytest.approx(P["pitch_phase"], abs=2e-3)
    assert s.variables["natural_frequency"] == pytest.approx(P["natural_frequency"], rel=1e-3)


@pytest.mark.parametrize("kw,match", [({"rest": "sometimes"}, "rest must be one of"),
                                      ({"pitch_bound": 0.0}, "pitch_bound"),
                                      ({"hinge_stiffness_bounds": (0.0, 1.0)}, "lo > 0"),
                                      ({"hinge_damping_bounds": (1.0, 0.5)}, "hinge_damping_bounds"),
                                      ({"drift_tol": -1.0}, "drift_tol"),
                                      ({"stability_margin": 1.0}, "stability_margin"),
                                      ({"stability_margin": -0.1}, "stability_margin")])
def test_bad_specs_are_refused_naming_the_setting(kw, match):
    with pytest.raises(InputError, match=match):
        PassivePitchSpec(**kw)


def test_bad_axis_offset_and_parameters_are_refused():
    with pytest.raises(InputError, match="offset_x"):
        wing_with_axis_offset(hawkmoth_ch5().wing, 1.0)
    pp = PassivePitchProblem(spec=PassivePitchSpec(elastic=False), intervals=4)
    with pytest.raises(InputError, match="frequency_hz"):
        pp.parameters(frequency_hz=-3.0)
    with pytest.raises(InputError, match="fix= takes"):
        pp.solve(fix={"span": 1.0})


def test_passive_pitch_script_json_and_bad_option(tmp_path):
    import json
    import pathlib
    import subprocess
    import sys

    script = pathlib.Path(__file__).resolve().parents[1] / "problems" / "passive_pitch.py"
    # without the Floquet constraint (the fast rows; the constrained optimum: tests/test_floquet_constraint.py)
    p = subprocess.run([sys.executable, str(script), "--json", "--no-plots", "--no-stability-constraint", "--out",
                        str(tmp_path)], capture_output=True, text=True, timeout=600)
    assert p.returncode == 0, p.stderr
    out = json.loads(p.stdout)
    for k in ("status", "success", "power_rms_W", "lift_to_weight", "floquet_max_abs", "active_bounds",
              "hinge_stiffness_Nm_per_rad", "hinge_damping_Nms_per_rad", "rest_angle_deg", "pitch_amplitude_deg",
              "pitch_phase_rad", "roll_torque_rms_Nm", "comparison"):
        assert k in out, k
    assert out["success"] and len(out["comparison"]) == 9 and out["stability_margin"] is None
    mid = [r for r in out["comparison"] if r["configuration"].startswith("passive pitch, mid-chord")]
    assert len(mid) == 2 and all(not r["success"] and r["floquet_max_abs"] > 1 for r in mid)
    bad = subprocess.run([sys.executable, str(script), "--stability-margin", "1.5"], capture_output=True, text=True,
                         timeout=120)
    assert bad.returncode == 2 and "--stability-margin" in bad.stderr and "Traceback" not in bad.stderr
    bad = subprocess.run([sys.executable, str(script), "--intervals", "1"], capture_output=True, text=True, timeout=120)
    assert bad.returncode == 2 and "--intervals" in bad.stderr and "Traceback" not in bad.stderr


def test_the_fe_mode_centroid_moves_a_x_with_the_axis_by_the_fe_first_moment():
    """a_x' = a_x + Δx ∫φ dm: with the FE mode's own ∫φ dm (wing_modes.first_moment) instead of the beam-mode
    assumption a_y / (0.6554 R), the shift term scales by 0.6554 / centroid_FE; the FE centroid is that of the
    wing's FE mode."""
    from flapopt.design.passive_pitch import BEAM_MODE_CENTROID, fe_mode_centroid, hawkmoth_with_axis
    from flapopt.fem.wing_modes import wing_modes
    from flapopt.model.presets import hawkmoth_ch5, preset_definition

    base = hawkmoth_ch5().wing.modes.a[0]
    beam = hawkmoth_with_axis("leading_edge").wing.modes.a[0]
    fe = hawkmoth_with_axis("leading_edge", mode_centroid="fe").wing.modes.a[0]
    c_fe = fe_mode_centroid()
    m = wing_modes(preset_definition("hawkmoth-ch5"), n_modes=1)
    assert c_fe == pytest.approx(m.a[0, 1] / (m.first_moment[0] * m.definition.planform.span), rel=1e-12)
    assert fe[1] == beam[1] == base[1]
    assert (fe[0] - base[0]) / (beam[0] - base[0]) == pytest.approx(BEAM_MODE_CENTROID / c_fe, rel=1e-12)
    with pytest.raises(InputError, match="mode_centroid"):
        hawkmoth_with_axis("leading_edge", mode_centroid="guess")
