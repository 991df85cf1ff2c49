"""Stroke-deviation steering (seed Ch. 4): AD order decomposition, averages, symmetry, impulses."""

from __future__ import annotations

import math

import casadi as ca
import numpy as np
import pytest

from flapopt.analysis.steering import (
    GAMMA0_SEED,
    TERMS,
    SteeringModel,
    linearisation_error,
    phase_fraction,
    two_wing_averages,
    unflatten,
    vertical_force_share,
)
from flapopt.analysis.transients import impulse_sweep, transient_impulses, two_wing_yaw_rate
from flapopt.errors import InputError


@pytest.fixture(scope="module")
def model():
    return SteeringModel()


def _random_states(rng, n):
    ang = rng.uniform(-1.0, 1.0, (n, 3)) * [1.0, 0.8, 0.3]
    rate = rng.uniform(-150.0, 150.0, (n, 3))
    acc = rng.uniform(-3e4, 3e4, (n, 3))
    return ang, rate, acc


def test_first_and_second_order_terms_equal_finite_differences_of_the_full_model(model, rng):
    ang, rate, acc = _random_states(rng, 6)
    ev = model.evaluate(ang, rate, acc)
    h = 1e-4
    sc = np.array([1.0, 1.0, 0.0])
    dv = np.array([0.0, 0.0, 1.0])

    def full(e):
        m = sc + e * dv
        return np.asarray(model.terms.map(6)((ang * m).T, (rate * m).T, (acc * m).T)).T

    f_p, f_0, f_m = full(h), full(0.0), full(-h)
    fd1 = unflatten((f_p - f_m) / (2 * h))
    fd2 = unflatten((f_p - 2 * f_0 + f_m) / (2 * h * h))
    zeroth = unflatten(f_0)
    for k in TERMS:
        scale = np.abs(ev["full"][k]).max()
        np.testing.assert_allclose(ev["zeroth"][k], zeroth[k], rtol=0, atol=1e-13 * scale)
        np.testing.assert_allclose(ev["first"][k], fd1[k], rtol=0, atol=1e-6 * scale)
        np.testing.assert_allclose(ev["second"][k], fd2[k], rtol=0, atol=1e-3 * scale)
    # and the first-order term is linear in the deviation state (γ, γ̇, γ̈)
    m2 = np.array([1.0, 1.0, 2.0])
    ev2 = model.evaluate(ang * m2, rate * m2, acc * m2, orders=("first",))
    np.testing.assert_allclose(ev2["first"]["moment_aero"], 2 * ev["first"]["moment_aero"], rtol=1e-10, atol=1e-18)


def test_lagrange_deviation_torque_equals_the_rigid_moment_about_e_z(model, rng):
    """Q_γ from Lagrange (structure.gen_force) = (Ω × I₀Ω + I₀Ω̇)·e_z, since ∂Ω/∂γ̇ = e_z (Eq. 4.2)."""
    ang, rate, acc = _random_states(rng, 20)
    out = model.wing_model.evaluate(ang, rate, acc)
    np.testing.assert_allclose(out["gen_force"][:, 2], out["inertial_moment_wing"][:, 2], rtol=1e-10, atol=1e-16)
    ev = model.evaluate(ang, rate, acc, orders=("full",))["full"]
    np.testing.assert_allclose(ev["actuator_torque"], ev["inertial_torque"] - out["moment_wing"][:, 2], rtol=1e-12)


def test_zeroth_order_does_not_depend_on_the_deviation(model):
    _, a = model.wingbeat(0.3, n_times=64, orders=("zeroth",))
    _, b = model.wingbeat(2.1, 0.05, n_times=64, orders=("zeroth",))
    for k in TERMS:
        np.testing.assert_allclose(a["zeroth"][k], b["zeroth"][k], rtol=1e-13, atol=1e-20)


def test_linearisation_error_at_the_seed_amplitude_is_small_and_second_order(model):
    phases = np.linspace(0, 2 * np.pi, 4, endpoint=False)
    e10 = linearisation_error(model, phases, GAMMA0_SEED, n_times=200)
    e5 = linearisation_error(model, phases, 0.5 * GAMMA0_SEED, n_times=200)
    for k in ("force_aero", "moment_aero", "moment_inertial", "momentum", "actuator_torque"):
        assert e10[k]["rel_total"] < 0.05, (k, e10[k])
        assert e10[k]["rel_deviation"] < 0.25, (k, e10[k])
        # the error of the linearised deviation term is O(γ₀): halving γ₀ halves it
        assert 0.35 < e5[k]["rel_deviation"] / e10[k]["rel_deviation"] < 0.65, k


@pytest.mark.parametrize("phase", [0.0, 0.5 * math.pi, 1.9 * math.pi])
def test_inertial_moments_average_to_zero_over_a_steady_wingbeat(model, phase):
    _, ev = model.wingbeat(phase, n_times=256, orders=("full", "zeroth", "first"))
    for order in ("zeroth", "first", "full"):
        m = ev[order]["moment_inertial"]
        assert np.abs(m.mean(axis=0)).max() < 1e-10 * np.abs(m).max(), order
    # while the first-order aerodynamic moment does not (Fig. 4.6)
    a = ev["first"]["moment_aero"]
    assert np.abs(a.mean(axis=0)[:2]).max() > 1e-3 * np.abs(a).max()


def test_fig_4_6_first_order_mean_yaw_moment_vanishes_and_roll_moment_changes_sign_at_pi(model):
    nd = {}
    for ph in (0.9 * math.pi, math.pi, 1.1 * math.pi, 0.4 * math.pi):
        _, ev = model.wingbeat(ph, n_times=400, orders=("first",))
        nd[ph] = model.nondim_moment(ev["first"]["moment_aero"].mean(axis=0))
    for v in nd.values():
        assert abs(v[2]) < 1e-9 * np.abs(v).max()
    assert nd[0.9 * math.pi][0] * nd[1.1 * math.pi][0] < 0
    assert abs(nd[math.pi][0]) < 0.05 * abs(nd[1.1 * math.pi][0])


def test_stroke_deviation_share_of_the_mean_vertical_force(model):
    sh = vertical_force_share(model, np.linspace(0, 2 * np.pi, 12, endpoint=False), n_times=400)
    assert sh["max_share_first"] < 1e-12  # the first-order mean vertical force vanishes identically
    assert sh["max_share_deviation"] < 0.02  # the nonlinear (second-order) share: ~0.8 %
    assert sh["lift_to_weight_zeroth"] > 1.0


def test_two_wing_symmetry_bilateral_and_unilateral(model):
    bil = two_wing_averages(model, 0.7 * math.pi, 0.7 * math.pi, n_times=256)
    uni = two_wing_averages(model, 1.25 * math.pi, 0.75 * math.pi, n_times=256)
    base = two_wing_averages(model, math.pi, math.pi, n_times=256)
    m = bil["moment_aero"]
    assert abs(m[0]) < 1e-15 and abs(m[2]) < 1e-15  # body roll (X_B) and yaw (Z_B) cancel exactly
    assert abs(m[1] - base["moment_aero"][1]) > 1e-6  # a bilateral change moves the pitch moment
    assert abs(bil["force_aero"][1]) < 1e-15  # no side force
    assert abs(uni["moment_aero"][2]) > 1e-5  # an antisymmetric change yaws the body
    for k in ("moment_inertial",):
        assert np.abs(uni[k]).max() < 1e-15


def test_phase_shapes_and_bad_input():
    s = ca.SX.sym("s")
    q = phase_fraction("quintic", s)
    f = ca.Function("f", [s], [q, ca.jacobian(q, s), ca.jacobian(ca.jacobian(q, s), s)])
    for end, val in ((0.0, 0.0), (1.0, 1.0)):
        v, d, dd = (float(x) for x in f(end))
        assert v == pytest.approx(val) and abs(d) < 1e-14 and abs(dd) < 1e-12
    with pytest.raises(InputError):
        phase_fraction("cubic", s)
    with pytest.raises(InputError):
        transient_impulses(SteeringModel(), 0.0, 1.0, wingbeats=0.0)
    with pytest.raises(InputError):
        transient_impulses(SteeringModel(), 0.0, 1.0, amplitude=2.0)


@pytest.mark.parametrize("shape", ["quintic", "linear", lambda s: s * s])
def test_impulse_momentum_relation_eq_4_10_along_a_transient(model, shape):
    r = transient_impulses(model, 0.3, 2.0, 1.0, shape=shape, n_sub=60)
    tol = 1e-9 * np.abs(r["H0"]["full"]).max()
    for order in ("full", "zeroth", "first"):
        J = r["J"][order]["moment_inertial"]
        np.testing.assert_allclose(J, r["HT_inner"][order] - r["H0_inner"][order], rtol=0, atol=tol)
        # with the steady wingbeats before and after, the ends' impulsive torques are added
        np.testing.assert_allclose(J + r["impulsive_inertial"][order], r["HT"][order] - r["H0"][order],
                                   rtol=0, atol=tol)
    jumps = np.abs(r["impulsive_inertial"]["full"]).max()
    if shape == "quintic":  # zero rate at both ends: no impulsive torque
        assert jumps < tol
    else:
        assert jumps > 1e-3 * np.abs(r["J"]["full"]["moment_inertial"]).max()


def test_inertial_impulse_does_not_depend_on_the_duration_but_aero_does(model):
    phif = [0.5 * math.pi, 1.3 * math.pi]
    a = impulse_sweep(model, 0.0, phif, 1.0, n_sub=60)
    b = impulse_sweep(model, 0.0, phif, 3.0, n_sub=60)
    np.testing.assert_allclose(a["inertial"], b["inertial"], rtol=1e-8, atol=1e-15)
    assert np.abs(a["aero"] - b["aero"]).max() > 0.1 * np.abs(a["aero"]).max()


def test_seed_yaw_transition_yaws_the_body_in_the_advanced_wing_direction(model):
    r = two_wing_yaw_rate(model, math.pi, 1.25 * math.pi, 0.75 * math.pi, 1.0, n_sub=60)
    m = two_wing_yaw_rate(model, math.pi, 0.75 * math.pi, 1.25 * math.pi, 1.0, n_sub=60)
    assert r["total"] > math.radians(300.0)  # several hundred deg/s (the seed: ≈ 800 deg/s)
    assert r["total"] == pytest.approx(r["aero"] + r["inertial"])
    assert m["total"] < 0
    assert r["peak_actuator_torque_Nm"] > 0
