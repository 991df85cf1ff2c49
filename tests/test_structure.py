"""Modal wing: the AD-derived Lagrange equations equal Eq. 2.14 and Eq. 5.1; energy balance."""

import math

import casadi as ca
import numpy as np
import pytest

from flapopt.analysis.simulate import integrate, periodic_steady_state
from flapopt.model.kinematics import Kinematics, angular_acceleration, angular_velocity, angular_velocity_ch2
from flapopt.model.presets import hawkmoth_ch5
from flapopt.model.structure import forcing_terms, modal_functions, rigid_inertial_moment
from flapopt.model.wing import ModalData
from flapopt.model.wing_model import WingModel


def _eq_5_1(th, dth, ddth, q, dq, wn, zeta, a):
    """Eq. 5.1 as printed, plus modal damping."""
    om = np.asarray(angular_velocity(th, dth)).ravel()
    dom = np.asarray(angular_acceleration(th, dth, ddth)).ravel()
    out = []
    for k in range(len(q)):
        a3 = np.r_[a[k], 0.0]
        b3 = np.r_[-a[k][1], a[k][0], 0.0]
        rhs = dom @ b3 - om[2] * (om @ a3)
        out.append(rhs - (wn[k] ** 2 - (om[0] ** 2 + om[1] ** 2)) * q[k] - 2 * zeta[k] * wn[k] * dq[k])
    return np.array(out)


def _eq_2_14(th, dth, ddth, q, dq, wn, zeta, a):
    """Eq. 2.14 as printed (Ω of Eq. 2.1, γ inside the frame), plus modal damping."""
    b = th[1]
    om = np.array([dth[0] * math.cos(b), dth[1], dth[0] * math.sin(b)])
    dom = np.array([ddth[0] * math.cos(b) - dth[0] * dth[1] * math.sin(b), ddth[1],
                    ddth[0] * math.sin(b) + dth[0] * dth[1] * math.cos(b)])
    g, dg = th[2], dth[2]
    out = []
    for k in range(len(q)):
        a3 = np.r_[a[k], 0.0]
        b3 = np.r_[-a[k][1], a[k][0], 0.0]
        rhs = -dom @ (g * a3 - b3) - om[2] * (om @ (a3 + g * b3)) - 2 * dg * (om @ a3)
        stiff = wn[k] ** 2 - (dth[0] ** 2 * math.cos(b) ** 2 + dth[1] ** 2)
        out.append(rhs - stiff * q[k] - 2 * zeta[k] * wn[k] * dq[k])
    return np.array(out)


@pytest.mark.parametrize("n", [1, 2, 3])
@pytest.mark.parametrize("convention,reference", [("wing", _eq_5_1), ("ch2", _eq_2_14)])
def test_lagrange_by_ad_equals_printed_equations(n, convention, reference, rng):
    f = modal_functions(n, convention)["accel"]
    for _ in range(10):
        th, dth, ddth = rng.uniform(-1.5, 1.5, 3), rng.uniform(-200, 200, 3), rng.uniform(-5e4, 5e4, 3)
        q, dq = rng.uniform(-1e-4, 1e-4, n), rng.uniform(-0.1, 0.1, n)
        wn, zeta = rng.uniform(50, 3000, n), rng.uniform(0, 0.05, n)
        a = rng.uniform(-2e-4, 2e-4, (n, 2))
        inertia = [3e-8, 1.5e-9, 1e-9, 3.2e-8]
        got = np.asarray(f(th, dth, ddth, q, dq, wn, zeta, a.ravel(), inertia)).ravel()
        want = reference(th, dth, ddth, q, dq, wn, zeta, a)
        np.testing.assert_allclose(got, want, rtol=1e-12, atol=1e-12 * np.abs(want).max())


def test_forcing_decomposition_sums_to_the_equation(rng):
    for conv, ref in (("wing", _eq_5_1), ("ch2", _eq_2_14)):
        th, dth, ddth = rng.uniform(-1, 1, 3), rng.uniform(-100, 100, 3), rng.uniform(-1e4, 1e4, 3)
        a = rng.uniform(-2e-4, 2e-4, 2)
        terms = forcing_terms(conv, ca.DM(th), ca.DM(dth), ca.DM(ddth), ca.DM(a))
        total = float(terms["euler"] + terms["centrifugal"] + terms["coriolis"])
        assert total == pytest.approx(ref(th, dth, ddth, [0.0], [0.0], [1.0], [0.0], [a])[0], rel=1e-12)
        om = angular_velocity(th, dth) if conv == "wing" else angular_velocity_ch2(th, dth)
        assert float(terms["softening"]) == pytest.approx(float(om[0] ** 2 + om[1] ** 2), rel=1e-14)


def test_rigid_energy_rate_equals_inertial_moment_power(rng):
    fns = modal_functions(1, "wing")
    inertia = np.array([[3e-8, -1e-9, 0], [-1e-9, 1.5e-9, 0], [0, 0, 3.15e-8]])
    for _ in range(5):
        th, dth, ddth = rng.uniform(-1, 1, 3), rng.uniform(-100, 100, 3), rng.uniform(-1e4, 1e4, 3)
        rate = np.asarray(fns["energy_rate"](th, dth, ddth, 0, 0, 500, 0, [0, -1e-4],
                                             [3e-8, 1.5e-9, 1e-9, 3.15e-8])).ravel()
        om, dom = angular_velocity(th, dth), angular_acceleration(th, dth, ddth)
        p = float(ca.dot(rigid_inertial_moment(inertia, om, dom), om))
        assert rate[0] == pytest.approx(p, rel=1e-12)


@pytest.mark.parametrize("convention", ["wing", "ch2"])
def test_energy_rate_equals_generalised_force_power_pointwise(convention, rng):
    """dE/dt from the energies = Σ Q_θ θ̇ − Σ 2ζω q̇² with Q_θ from the θ-equations of Lagrange."""
    n = 2
    fns = modal_functions(n, convention)
    for _ in range(10):
        args = [rng.uniform(-1, 1, 3), rng.uniform(-100, 100, 3), rng.uniform(-1e4, 1e4, 3),
                rng.uniform(-1e-4, 1e-4, n), rng.uniform(-0.1, 0.1, n), rng.uniform(100, 900, n),
                rng.uniform(0, 0.05, n), rng.uniform(-2e-4, 2e-4, 2 * n), [3e-8, 1.5e-9, 1e-9, 3.15e-8]]
        rate = float(ca.sum1(fns["energy_rate"](*args)))
        Q = np.asarray(fns["gen_force"](*args)).ravel()
        damp = float(fns["damping_power"](*args))
        assert rate == pytest.approx(Q @ args[1] - damp, rel=1e-10, abs=1e-12 * abs(Q @ args[1]))


def test_vacuum_periodic_wingbeat_has_zero_mean_inertial_power():
    ins = hawkmoth_ch5(60.0, damping_ratio=0.0)
    kin = Kinematics.harmonic(roll_amplitude=1.0, pitch_amplitude=1.1, pitch_phase=1.5,
                              deviation_amplitude=0.1, deviation_phase=0.3)
    model = WingModel(ins.wing, ins.coefficients.vacuum())
    per = periodic_steady_state(model, kin)
    assert per.floquet_max_abs == pytest.approx(1.0, abs=1e-6)  # undamped: neutral multipliers
    t = np.arange(2000) / 2000 / 25.0
    x = integrate(model, kin, per.x0, t)
    k = kin.evaluate(t)
    out = model.evaluate(k["angles"], k["rates"], k["accels"], x[:, :1], x[:, 1:])
    p = out["p_rigid"] + out["p_elastic"]
    assert np.abs(out["p_aero"]).max() == 0.0
    assert abs(p.mean()) < 1e-9 * np.abs(p).max()
    assert abs(out["p_elastic"].mean()) < 1e-9 * np.abs(out["p_elastic"]).max()


def test_periodic_state_matches_long_damped_integration():
    ins = hawkmoth_ch5(70.0, damping_ratio=0.05)
    kin = ins.kinematics
    model = WingModel(ins.wing, ins.coefficients)
    per = periodic_steady_state(model, kin)
    assert per.stable
    T = kin.period
    n_per = 120
    t = np.array([n_per * T])
    x = integrate(model, kin, np.zeros(2), np.r_[0.0, t])[-1]
    # transient decays like |μ|^n; after 120 periods it is below round-off
    assert per.floquet_max_abs ** n_per < 1e-10
    np.testing.assert_allclose(x, per.x0, rtol=1e-7, atol=1e-9 * np.abs(per.x0).max())


def test_modal_data_validation():
    from flapopt.errors import InputError

    with pytest.raises(InputError, match="shape"):
        ModalData([1.0, 2.0], [0.0, 0.0], [[1.0, 2.0]])
    with pytest.raises(InputError, match="natural_frequency"):
        ModalData([-1.0], [0.0], [[1.0, 2.0]])
    m = ModalData([10.0], [0.01], [[1.0, 2.0]])
    np.testing.assert_allclose(m.b, [[-2.0, 1.0]])
