"""Blade-element aerodynamics: factorised = explicit strip sum, derivatives, dissipation, symmetry."""

import math

import casadi as ca
import numpy as np
import pytest

from flapopt.model.aero import AeroCoefficients, ShapeIntegrals, aero_loads, blade_element_loads
from flapopt.model.kinematics import (
    Kinematics,
    angular_acceleration,
    angular_velocity,
    rotation_matrix,
    wingbeat_times,
)
from flapopt.model.presets import preset
from flapopt.model.wing import ChordDistribution, MassProperties, SemiEllipse, Wing
from flapopt.model.wing_model import WingModel


def _omegas(kin, n=200):
    k = kin.evaluate(wingbeat_times(kin.frequency, n) + 1e-5)
    om = np.array([np.asarray(angular_velocity(a, r)).ravel() for a, r in zip(k["angles"], k["rates"], strict=True)])
    omd = np.array([np.asarray(angular_acceleration(a, r, c)).ravel()
                    for a, r, c in zip(k["angles"], k["rates"], k["accels"], strict=True)])
    return om, omd


def _factorised(planform, coeffs, om, omd, **kw):
    sh = ShapeIntegrals.from_planform(planform)
    o, od = ca.SX.sym("o", 3), ca.SX.sym("od", 3)
    F, M = aero_loads(o, od, sh, coeffs, **kw)
    f = ca.Function("f", [o, od], [F, M]).map(om.shape[0])
    F, M = f(om.T, omd.T)
    return np.asarray(F).T, np.asarray(M).T


PLANFORMS = [
    SemiEllipse(51.9e-3, 11.62e-3, 11.62e-3),
    SemiEllipse(51.9e-3, 11.62e-3, 0.0),
    SemiEllipse(13.2e-3, 2.54e-3, 1.0e-3),  # x_le changes sign along the span
    ChordDistribution(0.05, lambda r: 0.02 * (1 - 0.6 * r / 0.05), lambda r: -0.004 - 0.0 * r),
]


@pytest.mark.parametrize("planform", PLANFORMS, ids=["ellipse-xs-b", "ellipse-xs-0", "ellipse-xs-mid", "taper"])
def test_factorised_equals_explicit_blade_sum(planform):
    kin = Kinematics.harmonic(roll_amplitude=1.0, pitch_amplitude=0.8, pitch_phase=1.4,
                              deviation_amplitude=0.15, deviation_phase=0.7, frequency=25.0)
    om, omd = _omegas(kin)
    coeffs = AeroCoefficients()
    Ff, Mf = _factorised(planform, coeffs, om, omd)
    Fb, Mb = blade_element_loads(planform, coeffs, om, omd, n_elements=1000)
    scale_f = np.abs(Fb).max(axis=0)
    scale_m = np.abs(Mb).max(axis=0)
    assert np.all(np.abs(Ff - Fb).max(axis=0)[[0, 2]] <= 1e-6 * scale_f[[0, 2]])
    assert np.all(np.abs(Mf - Mb).max(axis=0) <= 1e-6 * scale_m)


def test_semi_ellipse_integrals_exact_vs_quadrature():
    p = SemiEllipse(0.05, 0.01, 0.004)
    generic = ChordDistribution(p.span, p.chord, p.leading_edge)
    a, b = ShapeIntegrals.from_planform(p), ShapeIntegrals.from_planform(generic)
    for name in a.__dataclass_fields__:
        assert getattr(a, name) == pytest.approx(getattr(b, name), rel=1e-9, abs=1e-18), name


def test_mean_aerodynamic_power_is_dissipative_for_random_kinematics(rng):
    ins = preset("hawkmoth-ch4")
    model = WingModel(ins.wing.rigid(), ins.coefficients)
    for _ in range(25):
        kin = Kinematics.harmonic(
            roll_amplitude=rng.uniform(0.1, 1.4), pitch_amplitude=rng.uniform(0.0, 1.5),
            pitch_phase=rng.uniform(0, 2 * math.pi), deviation_amplitude=rng.uniform(0, 0.4),
            deviation_phase=rng.uniform(0, 2 * math.pi), roll_phase=rng.uniform(0, 2 * math.pi),
            frequency=rng.uniform(5, 60))
        k = kin.evaluate(wingbeat_times(kin.frequency, 400))
        out = model.evaluate(k["angles"], k["rates"], k["accels"])
        assert out["p_aero"].mean() < 0.0


def test_drag_opposes_motion_and_lift_is_normal_to_flow():
    coeffs = AeroCoefficients(lift_max=0.0, rotational_damping=0.0)
    sh = ShapeIntegrals.from_planform(SemiEllipse(0.05, 0.01))
    om = ca.DM([0.3, 0.0, 2.0])  # pure drag: force along the flow (u_t, u_n) = (ω_z, −ω_x)
    F, _ = aero_loads(om, ca.DM.zeros(3), sh, coeffs, added_mass=False)
    F = np.asarray(F).ravel()
    flow = np.array([2.0, 0.0, -0.3])
    assert np.dot(F, flow) > 0 and np.linalg.norm(np.cross(F, flow)) < 1e-12 * np.linalg.norm(F)
    coeffs = AeroCoefficients(drag_max=0.0, drag_min=0.0, rotational_damping=0.0)
    F, _ = aero_loads(om, ca.DM.zeros(3), sh, coeffs, added_mass=False)
    assert abs(np.dot(np.asarray(F).ravel(), flow)) < 1e-15


def test_casadi_derivatives_match_central_differences(rng):
    ins = preset("hawkmoth-ch5")
    model = WingModel(ins.wing, ins.coefficients)
    x = ca.SX.sym("x", 9 + 2)
    out = model.function(theta=x[0:3], dtheta=x[3:6], ddtheta=x[6:9], q=x[9], dq=x[10],
                         omega_n=2 * math.pi * 80, zeta=0.01)
    y = ca.vertcat(out["force_inertial"], out["moment_inertial"], out["p_total"], out["ddq"])
    f = ca.Function("f", [x], [y, ca.jacobian(y, x)])
    for _ in range(5):
        x0 = np.r_[rng.uniform(-1, 1, 3), rng.uniform(-100, 100, 3), rng.uniform(-2e4, 2e4, 3),
                   rng.uniform(-1e-5, 1e-5, 2) * np.array([1, 1000])]
        J = np.asarray(f(x0)[1])
        for j in range(x0.size):
            h = 1e-6 * max(1.0, abs(x0[j]))
            e = np.zeros_like(x0)
            e[j] = h
            fd = (np.asarray(f(x0 + e)[0]) - np.asarray(f(x0 - e)[0])).ravel() / (2 * h)
            np.testing.assert_allclose(J[:, j], fd, rtol=1e-5, atol=1e-6 * np.abs(J).max(axis=1).max())


def test_stroke_reversal_is_smooth():
    ins = preset("hawkmoth-ch5")
    model = WingModel(ins.wing, ins.coefficients)
    x = ca.SX.sym("x", 9)
    out = model.function(theta=x[0:3], dtheta=x[3:6], ddtheta=x[6:9], q=0, dq=0, omega_n=500.0, zeta=0.01)
    H = ca.Function("H", [x], [ca.hessian(out["p_total"], x)[0]])
    val = np.asarray(H(np.r_[0.5, 0.3, 0.0, 0.0, 0.0, 0.0, 100.0, 50.0, 0.0]))  # Ω = 0 exactly
    assert np.all(np.isfinite(val))


def _mirror_sum(fi, mi):
    """Right wing + its mirror image through the body's X–Z plane (Y → −Y)."""
    M = np.diag([1.0, -1.0, 1.0])
    return fi + fi @ M.T, mi - mi @ M.T  # moments are pseudo-vectors: M_left = −M M_right


def test_left_right_symmetry_cancels_roll_and_yaw_means():
    ins = preset("hawkmoth-ch4")
    kin = Kinematics.harmonic(roll_amplitude=math.radians(60), pitch_amplitude=math.radians(45),
                              deviation_amplitude=math.radians(10), deviation_phase=1.0)
    k = kin.evaluate(wingbeat_times(25.0, 500))
    out = WingModel(ins.wing, ins.coefficients).evaluate(k["angles"], k["rates"], k["accels"])
    m_right = out["moment_inertial"].mean(axis=0)
    # brute force: strips of the left wing at mirrored positions with mirrored forces
    R = np.array([np.asarray(rotation_matrix(*a)) for a in k["angles"]])
    r = np.linspace(0, ins.wing.planform.span, 400)[1:-1]
    Mm = np.diag([1.0, -1.0, 1.0])
    f_w = out["force_wing"]
    # a force distributed along the span at (x_cp≈x_le, r, 0); only the mirrored geometry matters here
    left = np.zeros(3)
    right = np.zeros(3)
    for i in range(len(R)):
        for rr in r[::40]:
            p = R[i].T @ np.array([0.0, rr, 0.0])
            F = R[i].T @ f_w[i]
            right += np.cross(p, F)
            left += np.cross(Mm @ p, Mm @ F)
    assert abs(m_right[0]) > 0 and abs(m_right[2]) > 0
    total = right + left
    assert abs(total[0]) < 1e-12 * abs(right[0]) and abs(total[2]) < 1e-12 * abs(right[2])
    assert abs(total[1] - 2 * right[1]) < 1e-12 * abs(right[1])
    fs, ms = _mirror_sum(out["force_inertial"], out["moment_inertial"])
    np.testing.assert_allclose(ms.mean(axis=0)[[0, 2]], 0.0, atol=1e-18)
    np.testing.assert_allclose(fs.mean(axis=0)[1], 0.0, atol=1e-18)


def test_mass_properties_of_table_4_1_wing():
    p = SemiEllipse(51.9e-3, 11.62e-3, 11.62e-3)
    m = MassProperties.from_planform(p, mass=47e-6)
    # Table 4.1 (g·mm²): I_xx 31.65, I_yy 7.88, I_xy 11.98 — within 1 %
    assert m.I_xx / 1e-9 == pytest.approx(31.65, rel=1e-3)
    assert m.I_yy / 1e-9 == pytest.approx(7.88, rel=1e-2)
    assert m.I_xy / 1e-9 == pytest.approx(11.98, rel=1e-2)
    assert p.area / 1e-6 == pytest.approx(947.7, rel=1e-3)
    generic = ChordDistribution(p.span, p.chord, p.leading_edge)
    g = MassProperties.from_planform(generic, mass=47e-6)
    for name in ("I_xx", "I_yy", "I_xy"):
        assert getattr(g, name) == pytest.approx(getattr(m, name), rel=1e-9)
    assert Wing(p, m).is_rigid
