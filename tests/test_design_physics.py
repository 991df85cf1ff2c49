"""Physics terms of the design problems (issue 24): gear losses in both power directions, the centripetal
added-mass term of an offset pitch axis, the peak deflection of the modal wing."""

import dataclasses
import math

import casadi as ca
import numpy as np
import pytest

from flapopt.design.passive_pitch import PassivePitchProblem, PassivePitchSpec, wing_with_axis_offset
from flapopt.model.actuator import dc_motor_joint, gear_factor, gear_loss
from flapopt.model.presets import hawkmoth_ch5
from flapopt.stage.wing_drive import dc_motor_from_stage

RNG = np.random.default_rng(24)


def _le_moth():
    """The Table 5.1 hawkmoth with its pitch axis on the root leading edge, x_s = b (as tests/test_actuator.py)."""
    moth = hawkmoth_ch5()
    return dataclasses.replace(moth, wing=wing_with_axis_offset(moth.wing, 11.62e-3))


# -- 1. gear losses ------------------------------------------------------------------------------------
@pytest.mark.parametrize("eta", [0.5, 0.8, 0.95])
def test_gear_loss_is_a_loss_in_both_power_directions_for_random_states(eta):
    motor = dc_motor_from_stage(gear_efficiency=eta)
    w = motor.gear_smoothing
    for _ in range(200):
        N, i, rate = 10 ** RNG.uniform(-1.5, 1.5), RNG.normal() * 3, RNG.normal() * 200
        el = dc_motor_joint(motor, N, i, roll_rate=rate)
        em = float(el["em_power"])
        wing = float(el["torque"]) * rate  # the power the gear delivers to the wing
        loss = float(gear_loss(motor, em))
        assert loss >= 0 and em - wing == pytest.approx(loss, rel=1e-12, abs=1e-18)
        if abs(em) > 20 * w:  # the sharp model away from the switch: η P (drive) or P / η (back-driven)
            assert wing == pytest.approx(eta * em if em > 0 else em / eta, rel=1e-12)
    # both directions sampled, the switch is smooth and the loss vanishes at zero power only
    p = np.linspace(-5 * w, 5 * w, 201)
    losses = np.array([float(gear_loss(motor, x)) for x in p])
    assert np.all(losses >= 0) and losses[100] == 0 and np.all(losses[p != 0] > 0)
    P = ca.SX.sym("P")
    hess = ca.Function("h", [P], [ca.hessian(gear_loss(motor, P), P)[0]])
    assert all(math.isfinite(float(hess(x))) for x in p)


def test_unit_gear_efficiency_is_the_lossless_element_of_before():
    motor = dc_motor_from_stage()  # the stage's direct drive, η = 1
    assert motor.gear_efficiency == 1.0 and gear_factor(motor, 123.0) == 1.0
    for N, i, rate in RNG.normal(size=(10, 3)):
        el = dc_motor_joint(motor, N, i, roll_rate=rate)
        assert el["torque"] == 1.0 * N * motor.torque_constant * i  # bit for bit the old τ = η N k_t i
        assert dc_motor_joint(motor, N, i)["torque"] == el["torque"]


def test_a_lossy_gear_needs_the_power_direction():
    from flapopt.errors import InputError

    with pytest.raises(InputError, match="roll_rate"):
        dc_motor_joint(dc_motor_from_stage(gear_efficiency=0.8), 1.0, 1.0)
    with pytest.raises(InputError, match="gear_smoothing"):
        dc_motor_from_stage(gear_smoothing=0.0)


@pytest.fixture(scope="module")
def le_passive():
    pp = PassivePitchProblem(_le_moth(), PassivePitchSpec(stability_margin=None), ipopt_options={"ipopt.max_iter": 300})
    sol = pp.solve(pp.start(roll_amplitude=math.radians(50), pitch_amplitude=math.radians(65), pitch_phase=1.6,
                            natural_frequency=2 * math.pi * 84.6))
    assert sol.success
    return _le_moth, pp, sol


def test_gear_loss_is_non_negative_along_a_geared_dc_optimum_and_closes_the_energy(le_passive):
    from flapopt.design.actuator_codesign import ActuatorCodesignProblem, ActuatorSpec
    from flapopt.design.passive_pitch import summarise

    moth, pp, ps = le_passive
    motor = dc_motor_from_stage(gear_efficiency=0.8, gear_ratio_bounds=(0.05, 50.0))  # a gear to design
    ap = ActuatorCodesignProblem(moth(), ActuatorSpec(kind="dc", motor=motor), ipopt_options={"ipopt.max_iter": 500})
    sol = ap.solve(ap.start_from(ps, pp))
    assert sol.success, sol.reasons
    s = summarise(ap, sol)
    t = np.arange(2048) * sol.T / 2048
    _, loss = sol.sample("gear_loss", t)
    assert np.all(loss >= 0) and s["gear_loss_min_W"] >= 0 and s["gear_loss_mean_W"] > 0
    # electrical = wing + copper + gear + friction (mean over the period)
    _, da = sol.sample("roll_rate", t)
    friction = motor.viscous_friction * sol.variables["gear_ratio"] ** 2 * np.mean(da**2)
    balance = s["wing_power_mean_W"] + s["copper_loss_mean_W"] + s["gear_loss_mean_W"] + friction
    assert s["electrical_power_mean_W"] == pytest.approx(balance, rel=1e-3)


# -- 2. centripetal added mass -------------------------------------------------------------------------
def _rot(a, b, g):
    """Inertial → wing, R = R_z(γ) R_y(β) R_x(α) with passive elementary rotations (numpy, Eq. 4.4–4.5)."""
    ca_, sa, cb, sb, cg, sg = np.cos(a), np.sin(a), np.cos(b), np.sin(b), np.cos(g), np.sin(g)
    Rx = np.array([[1, 0, 0], [0, ca_, sa], [0, -sa, ca_]])
    Ry = np.array([[cb, 0, -sb], [0, 1, 0], [sb, 0, cb]])
    Rz = np.array([[cg, sg, 0], [-sg, cg, 0], [0, 0, 1]])
    return Rz @ Ry @ Rx


def _fd_state(th0, dth0, ddth0, h=1e-6):
    """Ω, Ω̇ (wing components) and the map p_wing → wing components of d²/dt²(Rᵀ p_wing), by finite differences."""
    def R(t):
        return _rot(*(th0 + dth0 * t + 0.5 * ddth0 * t * t))

    def omega(t):
        W = R(t) @ ((R(t + h) - R(t - h)) / (2 * h)).T  # R Ṙᵀ = [Ω]×
        return np.array([W[2, 1], W[0, 2], W[1, 0]])

    om, dom = omega(0.0), (omega(h) - omega(-h)) / (2 * h)
    acc = R(0.0) @ ((R(h) - 2 * R(0.0) + R(-h)) / (h * h)).T  # a_wing = acc @ p_wing
    return om, dom, acc


@pytest.mark.parametrize("offset", [11.62e-3, -5e-3])
def test_added_mass_uses_the_finite_difference_acceleration_of_the_mid_chord_point(offset):
    """The added mass (plate at the mid-chord point, πρ(c/2)² per span) with centripetal_added_mass=True
    against the same loads from the mid-chord points' acceleration, their inertial position
    differentiated twice in time (numpy, rotation matrix), strip-integrated; the seed's form misses it."""
    from flapopt.model.aero import ShapeIntegrals, aero_loads, blade_element_loads

    moth = hawkmoth_ch5()
    pf = wing_with_axis_offset(moth.wing, offset).planform
    co = moth.coefficients
    rho = co.fluid_density
    sh = ShapeIntegrals.from_planform(pf)
    worst_seed = 0.0
    for _ in range(6):
        th0, dth0, ddth0 = RNG.uniform(-1, 1, 3), RNG.normal(size=3) * 200, RNG.normal(size=3) * 1e5
        om, dom, acc = _fd_state(th0, dth0, ddth0)

        def a_z(r, acc=acc):
            return acc[2, 0] * pf.mid_chord(r) + acc[2, 1] * r  # normal acceleration of (x_m(r), r, 0)

        lam = math.pi / 4 * rho
        fz = -lam * pf.integrate(lambda r, a_z=a_z: pf.chord(r) ** 2 * a_z(r))
        mx = -lam * pf.integrate(lambda r, a_z=a_z: r * pf.chord(r) ** 2 * a_z(r))
        my = lam * pf.integrate(lambda r, a_z=a_z: pf.mid_chord(r) * pf.chord(r) ** 2 * a_z(r)) \
            - math.pi * rho / 128 * pf.integrate(lambda r: pf.chord(r) ** 4) * dom[1]
        ref = np.array([fz, mx, my])

        def am(om=om, dom=dom, **kw):
            F1, M1 = aero_loads(ca.DM(om), ca.DM(dom), sh, co, **kw)
            F0, M0 = aero_loads(ca.DM(om), ca.DM(dom), sh, co, added_mass=False)
            return np.array([float(F1[2] - F0[2]), float(M1[0] - M0[0]), float(M1[1] - M0[1])])

        scale = np.abs(ref) + 1e-3 * np.max(np.abs(ref))
        err = np.abs(am(centripetal_added_mass=True) - ref) / scale
        assert np.all(err <= 1e-4), (err, ref)
        worst_seed = max(worst_seed, float(np.max(np.abs(am() - ref) / scale)))
        # the explicit strip sum agrees with the factorised loads (both forms)
        for cent in (False, True):
            Fs, Ms = blade_element_loads(pf, co, om, dom, centripetal_added_mass=cent, n_elements=4000)
            Fa, Ma = aero_loads(ca.DM(om), ca.DM(dom), sh, co, centripetal_added_mass=cent)
            assert float(Fa[2]) == pytest.approx(Fs[0, 2], rel=2e-4, abs=1e-9)
            assert float(Ma[1]) == pytest.approx(Ms[0, 1], rel=2e-4, abs=1e-12)
    assert worst_seed > 1e-2  # the seed's form drops x_m Ω_x Ω_z: visibly off on an offset axis


def test_the_centripetal_term_vanishes_on_the_mid_chord_axis():
    from flapopt.model.aero import ShapeIntegrals, aero_loads

    moth = hawkmoth_ch5()
    sh = ShapeIntegrals.from_planform(moth.wing.planform)  # Table 5.1: x_s = 0, x_m ≡ 0
    for _ in range(5):
        om, dom = ca.DM(RNG.normal(size=3) * 200), ca.DM(RNG.normal(size=3) * 1e5)
        a = [np.array(ca.vertcat(*aero_loads(om, dom, sh, moth.coefficients, centripetal_added_mass=c))).ravel()
             for c in (False, True)]
        np.testing.assert_array_equal(a[0], a[1])


def test_the_centripetal_term_is_an_option_of_the_passive_pitch_problem():
    """Rigid leading-edge passive optimum, seed form (default) and with the centripetal term: the numbers
    recorded in docs/conventions.md ("Centripetal added mass")."""
    from flapopt.design.passive_pitch import hawkmoth_with_axis, summarise

    moth = hawkmoth_with_axis("leading_edge")
    assert PassivePitchSpec().centripetal_added_mass is False
    out = {}
    for cent in (False, True):
        spec = PassivePitchSpec(elastic=False, centripetal_added_mass=cent, stability_margin=None)
        pp = PassivePitchProblem(moth, spec, ipopt_options={"ipopt.max_iter": 300})
        sol = pp.solve(pp.start(roll_amplitude=math.radians(50), pitch_amplitude=math.radians(65), pitch_phase=1.6))
        assert sol.success, sol.reasons
        out[cent] = summarise(pp, sol)
    assert out[False]["power_rms_W"] == pytest.approx(0.051639, rel=1e-4)
    assert out[True]["power_rms_W"] == pytest.approx(0.048259, rel=1e-4)
    assert out[False]["time_domain_floquet_max_abs"] == pytest.approx(0.0522, abs=1e-3)
    assert out[True]["time_domain_floquet_max_abs"] == pytest.approx(0.0675, abs=1e-3)


# -- 3. peak deflection ---------------------------------------------------------------------------------
def test_design_map_peak_deflection_is_the_fe_modes_largest_deflection():
    """The map's ``deflection`` output (max over the vertices of |φ_k| per unit q_k) against fresh FE modes at
    random points of the box; the other outputs are those of the map without it (same function)."""
    from flapopt.fem.design_map import build_design_map
    from flapopt.fem.strut_study import with_strut
    from flapopt.fem.wing_modes import wing_modes
    from flapopt.model.presets import preset_definition

    wing = with_strut(preset_definition("hawkmoth-ch5"), "cfrp-ud-t300", 0.8e-3)
    box = {"membrane_thickness": (45e-6, 95e-6), "strut_diameter": (0.65e-3, 1.05e-3)}
    h = 5e-3
    m = build_design_map(wing, box, n_modes=2, mesh_size=h, cache=False)
    assert m.deflection_function.name_out() == ["deflection"] and "deflection" in m.report["fit_history"][-1]
    rng = np.random.default_rng(3)
    for _ in range(4):
        v = {k: math.exp(rng.uniform(math.log(lo), math.log(hi))) for k, (lo, hi) in box.items()}
        fe = wing_modes(m.definition_at(**v), n_modes=2, mesh_size=h, cache=False)
        np.testing.assert_allclose(m.evaluate(**v)["deflection"], np.max(np.abs(fe.nodal_shape), axis=0), rtol=2e-2)


def test_a_saved_map_keeps_its_peak_deflection(tmp_path):
    from flapopt.fem.design_map import DesignMap, build_design_map
    from flapopt.model.presets import preset_definition

    m = build_design_map(preset_definition("hawkmoth-ch5"), {"membrane_thickness": (30e-6, 60e-6)}, n_modes=2,
                         mesh_size=5e-3, cache=False)
    back = DesignMap.load(m.save(tmp_path / "m.npz"))
    np.testing.assert_array_equal(back.evaluate(membrane_thickness=41e-6)["deflection"],
                                  m.evaluate(membrane_thickness=41e-6)["deflection"])


@pytest.fixture(scope="module")
def codesign_pair():
    """One mode, mylar on CFRP, the small box of tests/test_wing_design.py: the RMS-bounded optimum (the option
    ``deflection_bound="rms"``, the default of before) and the peak-bounded one (the default, asked for explicitly
    here so that the pair stays the same if the default moves)."""
    from flapopt.design.wing_design import DesignSpec, WingDesignProblem, summarise
    from flapopt.model.presets import preset_definition

    hm = preset_definition("hawkmoth-ch5")
    box = {"membrane_thickness": (45e-6, 95e-6), "strut_diameter": (0.65e-3, 1.05e-3)}
    kin = {"roll_amplitude": math.radians(59.0), "pitch_amplitude": math.radians(68.0), "pitch_phase": 1.6}
    out = {}
    for kind in ("rms", "peak"):
        pb = WingDesignProblem(hm, "mylar+cfrp", box=box, intervals=20, mesh_size=5e-3,
                               spec=DesignSpec(n_modes=1, deflection_bound=kind))
        sol = pb.solve(pb.start(**kin))
        out[kind] = (pb, sol, summarise(pb, sol, n_times=400))
    return out


def test_the_peak_deflection_bound_is_active_where_the_rms_optimum_exceeds_it(codesign_pair):
    from flapopt.design.wing_design import PEAK_DEFLECTION_LIMIT, DesignSpec

    # the default is the peak bound, the modal model's small-deflection validity limit (docs/conventions.md)
    assert DesignSpec().deflection_bound == "peak" and PEAK_DEFLECTION_LIMIT == 0.1
    assert DesignSpec().peak_deflection_limit == PEAK_DEFLECTION_LIMIT
    pb, sol, s = codesign_pair["rms"]
    R = pb.definition.planform.span
    assert sol.success and s["deflection_peak_m"] > 2 * PEAK_DEFLECTION_LIMIT * R  # the RMS bound lets it through
    pb, sol, s = codesign_pair["peak"]
    assert sol.success, sol.reasons
    assert any(b.startswith("peak deflection <= limit") for b in s["active_bounds"])
    assert pb.peak_deflection_nlp(sol) == pytest.approx(PEAK_DEFLECTION_LIMIT * R, rel=1e-6)
    # the time domain (fresh FE of the designed wing, CVODES, max over the FE vertices) agrees with the NLP's peak
    assert s["deflection_peak_m"] == pytest.approx(s["deflection_peak_nlp_m"], rel=0.02)
    assert s["power_rms_W"] > codesign_pair["rms"][2]["power_rms_W"]  # the bound costs power
