"""Free flight (flapopt.model.free_flight): conservation, energy, symmetry, the pinned limit, two formulations.

Tolerances: CVODES runs at reltol 1e-10, abstol 1e-12 (flapopt.analysis.periodic.TOL); conserved
quantities must hold to 1e-7 of their scale over three wingbeats (the integrator's accuracy, the drift
seen is ~1e-8). Pointwise identities (energy rate, the two formulations) hold to round-off (≤ 1e-9
relative; the observed error is ~1e-11).
"""

import dataclasses
import math

import casadi as ca
import numpy as np
import pytest
from free_flight_reference import newton_euler

from flapopt.analysis.periodic import integrate
from flapopt.analysis.steering import BODY_FROM_INERTIAL, MIRROR_AXIAL, MIRROR_POLAR
from flapopt.design.passive_pitch import BEAM_MODE_CENTROID as PP_CENTROID
from flapopt.errors import InputError
from flapopt.model.body import (
    BODY_FROM_STROKE,
    HAWKMOTH_FUSELAGE_MASS,
    HAWKMOTH_WING_LENGTH,
    HAWKMOTH_YAW_INERTIA,
    Body,
    body_of,
    spheroid_inertia,
)
from flapopt.model.free_flight import (
    BEAM_MODE_CENTROID,
    FreeFlightModel,
    WingMassData,
    euler_from_quaternion,
    normalise_quaternion,
    quaternion_from_euler,
    quaternion_matrix,
    quaternion_rate,
)
from flapopt.model.kinematics import Kinematics, angular_velocity, rotation_matrix
from flapopt.model.presets import hawkmoth_ch5, preset
from flapopt.model.wing import ModalData
from flapopt.model.wing_model import WingModel

F = 25.0
KIN_R = Kinematics.harmonic(roll_amplitude=1.0, pitch_amplitude=0.8, pitch_phase=1.5, deviation_amplitude=0.2,
                            deviation_phase=0.3, frequency=F)
KIN_L = Kinematics.harmonic(roll_amplitude=0.9, pitch_amplitude=0.7, pitch_phase=1.2, deviation_amplitude=0.1,
                            deviation_phase=2.0, frequency=F)


def _two_mode_wing():
    ins = hawkmoth_ch5()
    m = ins.wing.modes
    modes = ModalData([m.natural_frequency[0], 2.7 * m.natural_frequency[0]], [0.01, 0.02],
                      [m.a[0], [4e-5, 3e-5]])
    return dataclasses.replace(ins.wing, modes=modes)


def _asymmetric_body(ins):
    b = body_of(ins)
    J = b.inertia_body + 2e-9 * np.array([[0, 1, 2], [1, 0, 3], [2, 3, 0]])
    return Body(b.mass, J, b.com_body + [0.0, 1e-3, 2e-3], [1e-3, 2e-3, -1e-3], [2e-3, -3e-3, 1e-3])


@pytest.fixture(scope="module")
def rigid():
    ins = preset("hawkmoth-ch4")
    return ins, FreeFlightModel(ins.wing, body_of(ins))


@pytest.fixture(scope="module")
def modal():
    ins = hawkmoth_ch5()
    return ins, FreeFlightModel(ins.wing, body_of(ins))


def _random_state(m, rng, modes=1e-5):
    n = m.n_modes
    return m.state(position_inertial=rng.normal(size=3) * 0.01, quaternion=rng.normal(size=4),
                   velocity_body=rng.normal(size=3), omega_body=rng.normal(size=3) * 5.0,
                   q_right=rng.normal(size=n) * modes, q_left=rng.normal(size=n) * modes,
                   dq_right=rng.normal(size=n) * 1e-2, dq_left=rng.normal(size=n) * 1e-2)


def _random_kin(rng):
    return rng.normal(size=3), rng.normal(size=3) * 100.0, rng.normal(size=3) * 1e4


def _kin_at(kin, t):
    return tuple(np.asarray(v, float).ravel() for v in kin.function()(t))


def _rel(a, b):
    return float(np.abs(np.asarray(a) - np.asarray(b)).max() / np.abs(np.asarray(b)).max())


# --------------------------------------------------------------------------------------
# (1) momentum conservation in vacuum, no gravity, wings flapping, body free
# --------------------------------------------------------------------------------------


@pytest.mark.parametrize("elastic", [False, True], ids=["rigid", "modal"])
def test_momentum_is_conserved_in_vacuum_without_gravity(elastic):
    ins = hawkmoth_ch5() if elastic else preset("hawkmoth-ch4")
    m = FreeFlightModel(ins.wing, body_of(ins), ins.coefficients.vacuum(), gravity=0.0)
    n = m.n_modes
    x0 = m.state(position_inertial=[0.01, 0.02, -0.03], velocity_body=[0.1, -0.05, 0.2], omega_body=[1.0, -2.0, 3.0],
                 q_right=[2e-5] * n, dq_left=[-1e-2] * n)
    ts = np.linspace(0.0, 3.0 / F, 31)[1:]
    xs = np.vstack([x0, integrate(m.rhs(KIN_R, KIN_L), x0, 0.0, ts)])
    out = [m.evaluate(x, _kin_at(KIN_R, t), _kin_at(KIN_L, t)) for t, x in zip(np.r_[0.0, ts], xs, strict=True)]
    P = np.array([o["momentum_inertial"] for o in out])
    H = np.array([o["angular_momentum_inertial"] for o in out])
    md = m.mass_data
    p_scale = md.mass * ins.wing.planform.span * 2 * math.pi * F  # wing mass × tip speed at 1 rad amplitude
    h_scale = md.inertia[0] * 2 * math.pi * F
    assert np.abs(P - P[0]).max() <= 1e-7 * p_scale
    assert np.abs(H - H[0]).max() <= 1e-7 * h_scale
    assert np.abs(np.linalg.norm(xs[:, 3:7], axis=1) - 1.0).max() <= 1e-9
    # the body really moved: it rolls and yaws in response to the asymmetric wingbeat
    assert np.abs(xs[-1, 10:13] - x0[10:13]).max() > 1.0


# --------------------------------------------------------------------------------------
# (2) energy balance: d/dt (T + V) = P_drive + P_aero − P_damping
# --------------------------------------------------------------------------------------


def _power_sum(o):
    return o["p_drive_right"] + o["p_drive_left"] + o["p_aero_right"] + o["p_aero_left"] - o["p_damping"]


@pytest.mark.parametrize("which", ["rigid", "modal"])
def test_energy_balance_holds_pointwise(which, rigid, modal, rng):
    _, m = rigid if which == "rigid" else modal
    for _ in range(10):
        o = m.evaluate(_random_state(m, rng), _random_kin(rng), _random_kin(rng))
        scale = sum(abs(float(o[k][0])) for k in ("p_drive_right", "p_drive_left", "p_aero_right", "p_aero_left"))
        assert abs(float(o["energy_rate"][0] - _power_sum(o)[0])) <= 1e-10 * scale


def test_energy_balance_holds_integrated(modal):
    ins, m = modal
    t, x = ca.SX.sym("t"), ca.SX.sym("x", m.nx + 1)
    w0, z0 = m.modal_parameters()
    o = m.function(x[:m.nx], *KIN_R.symbolic(t), *KIN_L.symbolic(t), w0, z0)
    o = dict(zip(m.function.name_out(), o, strict=True))
    rhs = ca.Function("rhs", [t, x], [ca.vertcat(o["xdot"], _power_sum(o))])
    x0 = np.r_[m.state(velocity_body=[0.2, 0.0, -0.1], omega_body=[0.5, 1.0, -0.5], q_right=[1e-5]), 0.0]
    ts = np.linspace(0.0, 2.0 / F, 21)[1:]
    xs = integrate(rhs, x0, 0.0, ts)
    E = lambda tt, xx: float(np.sum(m.evaluate(xx[:m.nx], _kin_at(KIN_R, tt), _kin_at(KIN_L, tt))["energy"]))  # noqa: E731
    E0 = E(0.0, x0)
    drive = [abs(float(v)) for v in [m.evaluate(xx[:m.nx], _kin_at(KIN_R, tt), _kin_at(KIN_L, tt))["p_drive_right"][0]
                                     for tt, xx in zip(ts, xs, strict=True)]]
    work_scale = max(drive) * ts[-1]
    for tt, xx in zip(ts, xs, strict=True):
        assert abs(E(tt, xx) - E0 - xx[-1]) <= 1e-7 * work_scale


# --------------------------------------------------------------------------------------
# (3) mirror symmetry
# --------------------------------------------------------------------------------------


@pytest.mark.parametrize("which", ["rigid", "modal"])
def test_symmetric_kinematics_give_no_lateral_force_roll_or_yaw(which, rigid, modal, rng):
    _, m = rigid if which == "rigid" else modal
    assert m.body.is_symmetric
    n = m.n_modes
    for _ in range(5):
        qm = rng.normal(size=n) * 1e-5
        dqm = rng.normal(size=n) * 1e-2
        pitch = rng.normal()
        x = m.state(position_inertial=[rng.normal(), 0.0, rng.normal()],
                    quaternion=[math.cos(pitch), 0.0, math.sin(pitch), 0.0],
                    velocity_body=[rng.normal(), 0.0, rng.normal()], omega_body=[0.0, 5 * rng.normal(), 0.0],
                    q_right=qm, q_left=qm, dq_right=dqm, dq_left=dqm)
        kin = _random_kin(rng)
        o = m.evaluate(x, kin, kin)
        for key in ("force_body", "force_aero_body", "force_wing_inertial_body", "force_gravity_body"):
            assert abs(o[key][1]) <= 1e-12 * np.abs(o[key]).max()
        for key in ("moment_body", "moment_aero_body", "moment_wing_inertial_body"):
            assert np.abs(o[key][[0, 2]]).max() <= 1e-12 * np.abs(o[key]).max()
        xd = o["xdot"]
        assert np.abs(xd[[1, 4, 6, 8, 10, 12]]).max() <= 1e-12 * np.abs(xd[:13]).max()  # y, q1, q3, v_y, ω_x, ω_z
        assert np.allclose(o["torque_right"], o["torque_left"], rtol=1e-12, atol=0)


# --------------------------------------------------------------------------------------
# (4) a very heavy body at rest = today's pinned-body model
# --------------------------------------------------------------------------------------


def _pinned_reference(wm, kin_r, kin_l):
    """Loads on the body from two pinned WingModels (right, mirrored left), body frame, about O."""
    md = WingMassData.from_wing(wm.wing)
    s = np.array([*md.first_moment, 0.0])
    I0 = wm.wing.mass.tensor
    f_tot, m_tot = np.zeros(3), np.zeros(3)
    for kin, mir_p, mir_a in ((kin_r, np.eye(3), np.eye(3)), (kin_l, MIRROR_POLAR, MIRROR_AXIAL)):
        o = wm.evaluate(*[k[None, :] for k in kin])
        om, omd = o["omega_wing"].ravel(), o["omega_dot_wing"].ravel()
        Rt = np.asarray(rotation_matrix(*kin[0])).T
        ma_cm = np.cross(omd, s) + np.cross(om, np.cross(om, s))  # m_w a_cm of the rigid wing, wing frame
        inert = np.cross(om, I0 @ om) + I0 @ omd  # Eq. 4.9
        f = o["force_inertial"].ravel() - Rt @ ma_cm
        mo = o["moment_inertial"].ravel() - Rt @ inert
        f_tot += BODY_FROM_STROKE @ (mir_p @ f)
        m_tot += BODY_FROM_STROKE @ (mir_a @ mo)
    return f_tot, m_tot


def test_heavy_body_at_rest_reproduces_the_pinned_model_rigid(rigid):
    ins, _ = rigid
    heavy = body_of(ins).scaled(1e9)
    m = FreeFlightModel(ins.wing, heavy, gravity=0.0, order=32)
    wm = WingModel(ins.wing)
    for t in np.linspace(0.0, 1.0 / F, 12, endpoint=False) + 1e-4:
        kr, kl = _kin_at(KIN_R, t), _kin_at(KIN_L, t)
        o = m.evaluate(m.state(), kr, kl)
        f_ref, m_ref = _pinned_reference(wm, kr, kl)
        assert _rel(o["force_body"], f_ref) <= 1e-6
        assert _rel(o["moment_body"], m_ref) <= 1e-6
        for side, k in (("right", kr), ("left", kl)):  # drive torques: Eq. 4.9 and the aero moment on the joints
            ref = wm.evaluate(*[v[None, :] for v in k])
            J = np.column_stack([np.asarray(angular_velocity(k[0], e)).ravel() for e in np.eye(3)])
            tau = ref["gen_force"].ravel() - J.T @ ref["moment_wing"].ravel()
            assert _rel(o[f"torque_{side}"], tau) <= 1e-6


def test_heavy_body_at_rest_reproduces_the_pinned_modal_wing(modal):
    ins, _ = modal
    m = FreeFlightModel(ins.wing, body_of(ins).scaled(1e9), gravity=0.0, order=32)
    wm = WingModel(ins.wing)
    for t in np.linspace(0.0, 1.0 / F, 6, endpoint=False) + 1e-4:
        kr, kl = _kin_at(KIN_R, t), _kin_at(KIN_L, t)
        x = m.state(q_right=[1e-5], dq_right=[3e-3], q_left=[-2e-5], dq_left=[1e-3])
        o = m.evaluate(x, kr, kl)
        for side, k, q, dq in (("right", kr, 1e-5, 3e-3), ("left", kl, -2e-5, 1e-3)):
            ref = wm.evaluate(*[v[None, :] for v in k], q=[[q]], dq=[[dq]])
            sl = m.slices[f"dq_{side}"]
            assert o["xdot"][sl][0] == pytest.approx(float(ref["ddq"][0]), rel=1e-6)
            J = np.column_stack([np.asarray(angular_velocity(k[0], e)).ravel() for e in np.eye(3)])
            assert _rel(o[f"torque_{side}"], ref["gen_force"].ravel() - J.T @ ref["moment_wing"].ravel()) <= 1e-6


# --------------------------------------------------------------------------------------
# (5) Lagrangian (AD, CasADi) = Newton–Euler with explicit momentum rates (numpy)
# --------------------------------------------------------------------------------------


@pytest.mark.parametrize("which", ["rigid", "modal", "two-modes", "offset-reference"])
def test_lagrangian_and_newton_euler_agree_at_random_states(which, rng):
    ins = preset("hawkmoth-ch4") if which in ("rigid", "offset-reference") else hawkmoth_ch5()
    wing = _two_mode_wing() if which == "two-modes" else ins.wing
    kw = {"reference_x": 3e-3} if which == "offset-reference" else {}
    m = FreeFlightModel(wing, _asymmetric_body(ins), ins.coefficients, **kw)
    w0, z0 = m.modal_parameters()
    for _ in range(5):
        x, kr, kl = _random_state(m, rng), _random_kin(rng), _random_kin(rng)
        o = m.evaluate(x, kr, kl)
        ne = newton_euler(m, x, kr, kl, w0, z0)
        for key in ("xdot", "force_body", "moment_body", "torque_right", "torque_left"):
            assert _rel(o[key], ne[key]) <= 1e-9, key
        for side in ("right", "left"):
            Fa, Ma = ne[f"aero_{side}"]
            assert _rel(o[f"force_aero_{side}_wing"], Fa) <= 1e-9
            assert _rel(o[f"moment_aero_{side}_wing"], Ma) <= 1e-9


def test_function_evaluates_on_sx_mx_and_dm(rigid):
    _, m = rigid
    args = [ca.DM(m.state(velocity_body=[0.1, 0.2, 0.3]))] + [ca.DM([0.3, 0.2, 0.1])] * 3 + [ca.DM([0.1, 0.2, 0.3])] * 3
    args += [ca.DM(0, 1), ca.DM(0, 1)]
    ref = np.asarray(m.dynamics(*args)).ravel()
    for sym in (ca.SX, ca.MX):
        syms = [sym.sym(f"a{i}", a.shape[0]) for i, a in enumerate(args)]
        f = ca.Function("f", syms, [m.dynamics(*syms)])
        assert np.allclose(np.asarray(f(*args)).ravel(), ref, rtol=1e-14, atol=0)


# --------------------------------------------------------------------------------------
# attitude, body data
# --------------------------------------------------------------------------------------


def test_quaternion_kinematics_and_helpers(rng):
    q = ca.SX.sym("q", 4)
    w = ca.SX.sym("w", 3)
    C = quaternion_matrix(q)
    # Ċ = C [ω]× along q̇ = ½ q ⊗ (0, ω): differentiate C by AD
    Cdot = ca.reshape(ca.jtimes(ca.vec(C), q, quaternion_rate(q, w)), 3, 3)
    f = ca.Function("f", [q, w], [C, Cdot])
    for _ in range(5):
        qq, ww = rng.normal(size=4) * 2.0, rng.normal(size=3)
        Cn, Cd = (np.asarray(v) for v in f(qq, ww))
        K = np.array([[0, -ww[2], ww[1]], [ww[2], 0, -ww[0]], [-ww[1], ww[0], 0]])
        assert np.allclose(Cn.T @ Cn, np.eye(3), atol=1e-14) and np.linalg.det(Cn) == pytest.approx(1.0)
        assert np.allclose(Cd, Cn @ K, atol=1e-13)
        ypr = rng.uniform(-1.2, 1.2, 3)
        assert np.allclose(euler_from_quaternion(quaternion_from_euler(*ypr)), ypr, atol=1e-13)
    # the derivative keeps the norm; the gain pulls it back to 1
    g = ca.Function("g", [q, w], [ca.dot(q, quaternion_rate(q, w)), ca.dot(q, quaternion_rate(q, w, 10.0))])
    a, b = g([0.0, 0.0, 0.0, 2.0], [1.0, 2.0, 3.0])
    assert abs(float(a)) <= 1e-15 and float(b) < 0
    assert np.allclose(normalise_quaternion([-2, 0, 0, 0]), [1, 0, 0, 0])
    # yaw by 90°: body X_B points along inertial Y_N
    Cy = np.asarray(ca.Function("c", [q], [C])(quaternion_from_euler(0.5 * math.pi, 0.0, 0.0)))
    assert np.allclose(Cy @ [1, 0, 0], [0, 1, 0], atol=1e-15)


def test_body_data_of_the_presets():
    ins = preset("hawkmoth-ch4")
    b = body_of(ins)
    assert b.inertia_body[2, 2] == pytest.approx(HAWKMOTH_YAW_INERTIA, rel=1e-14)  # seed §4.2.6
    assert b.inertia_body[1, 1] == pytest.approx(HAWKMOTH_YAW_INERTIA, rel=1e-14)
    assert b.com_body == pytest.approx([-0.25 * ins.wing.planform.span, 0.0, 0.0])  # seed §4.2.3
    assert b.mass == pytest.approx(ins.body_mass - 2 * ins.wing.mass.mass, rel=1e-14)
    assert HAWKMOTH_FUSELAGE_MASS == pytest.approx(b.mass, rel=1e-14)
    assert HAWKMOTH_WING_LENGTH == ins.wing.planform.span
    assert b.is_symmetric
    back = Body.from_dict(b.to_dict())
    assert back.mass == b.mass and np.array_equal(back.inertia_body, b.inertia_body)
    assert np.array_equal(back.com_body, b.com_body) and back.source == b.source
    for name in ("bumblebee", "fruitfly"):
        other = body_of(preset(name))
        assert other.mass == pytest.approx(preset(name).body_mass - 2 * preset(name).wing.mass.mass)
        assert "assumed" in other.source and other.is_symmetric
    # the body axes are those of the steering analysis; the default modal first moment that of passive pitch
    assert np.array_equal(BODY_FROM_STROKE, BODY_FROM_INERTIAL)
    assert BEAM_MODE_CENTROID == PP_CENTROID
    J = spheroid_inertia(1e-3, 0.05, 0.01, inclination=0.4)
    assert np.allclose(J, J.T) and np.linalg.eigvalsh(J) == pytest.approx(
        sorted([0.4e-3 * 0.005**2, 0.2e-3 * (0.025**2 + 0.005**2), 0.2e-3 * (0.025**2 + 0.005**2)]))


# --------------------------------------------------------------------------------------
# (6) input validation
# --------------------------------------------------------------------------------------


@pytest.mark.parametrize("kwargs, word", [
    ({"mass": -1.0}, "mass"), ({"mass": float("nan")}, "mass"),
    ({"inertia_body": np.eye(2)}, "inertia_body"), ({"inertia_body": [[1, 2, 0], [0, 1, 0], [0, 0, 1]]}, "symmetric"),
    ({"inertia_body": np.diag([1.0, -1.0, 1.0])}, "positive definite"),
    ({"inertia_body": np.diag([1.0, 1.0, 3.0])}, "I1 \\+ I2"),
    ({"com_body": [0.0, 0.0]}, "com_body"), ({"hinge_right_body": [0, float("inf"), 0]}, "hinge_right_body"),
    ({"hinge_left_body": "left"}, "hinge_left_body"),
])
def test_bad_body_data_are_input_errors_naming_the_field(kwargs, word):
    args = {"mass": 1e-3, "inertia_body": np.diag([1e-8, 2e-8, 2e-8])} | kwargs
    with pytest.raises(InputError, match=word):
        Body(**args)


def test_bad_model_options_are_input_errors(rigid, modal):
    ins, m = rigid
    b = body_of(ins)
    cases = [
        (lambda: FreeFlightModel("wing", b), "wing"),
        (lambda: FreeFlightModel(ins.wing, {"mass": 1}), "body"),
        (lambda: FreeFlightModel(ins.wing, b, gravity=-9.81), "gravity"),
        (lambda: FreeFlightModel(ins.wing, b, order=1), "order"),
        (lambda: FreeFlightModel(ins.wing, b, quaternion_gain=float("nan")), "quaternion_gain"),
        (lambda: FreeFlightModel(ins.wing, b, first_moment=[1.0]), "first_moment"),
        (lambda: FreeFlightModel(modal[0].wing, b, modal_first_moment=[1e-3, 1e-3]), "modal_first_moment"),
        (lambda: FreeFlightModel(modal[0].wing, b, modal_first_moment=[1.0]), "exceeds the wing mass"),
        (lambda: m.state(quaternion=[0, 0, 0, 0]), "quaternion"),
        (lambda: m.state(velocity_body=[1, 2]), "velocity_body"),
        (lambda: m.evaluate(np.zeros(5), *[(np.zeros(3),) * 3] * 2), "x must have"),
        (lambda: m.evaluate(m.state(), (np.zeros(3),) * 2, (np.zeros(3),) * 3), "right"),
        (lambda: m.rhs(KIN_R, "left"), "Kinematics"),
        (lambda: body_of("hawkmoth"), "body_of"),
        (lambda: Body(1e-3, np.eye(3) * 1e-8).scaled(0.0), "mass_factor"),
        (lambda: spheroid_inertia(1e-3, 0.01, 0.02), "diameter"),
    ]
    for make, word in cases:
        with pytest.raises(InputError, match=word):
            make()
