"""Kinematics: rotation matrix vs angular velocity, AD derivatives, profiles."""

import math

import casadi as ca
import numpy as np
import pytest

from flapopt.errors import InputError
from flapopt.model.kinematics import (
    Expression,
    Fourier,
    Harmonic,
    Kinematics,
    angular_acceleration,
    angular_velocity,
    angular_velocity_ch2,
    rotation_matrix,
)


def _skew_inv(W):
    return np.array([W[2, 1], W[0, 2], W[1, 0]])


def test_rotation_matrix_orthonormal_and_consistent_with_eq_4_2(rng):
    th, dth = ca.SX.sym("th", 3), ca.SX.sym("dth", 3)
    R = rotation_matrix(th[0], th[1], th[2])
    # v_wing = R v_inertial  =>  skew(Ω_wing) = R Ṙᵀ
    W = ca.mtimes(R, ca.jtimes(R, th, dth).T)
    f = ca.Function("f", [th, dth], [R, W, angular_velocity(th, dth)])
    for _ in range(20):
        a, b = rng.uniform(-3, 3, 3), rng.uniform(-20, 20, 3)
        Rn, Wn, om = (np.asarray(v) for v in f(a, b))
        np.testing.assert_allclose(Rn @ Rn.T, np.eye(3), atol=1e-14)
        assert np.linalg.det(Rn) == pytest.approx(1.0)
        np.testing.assert_allclose(Wn, -Wn.T, atol=1e-12)
        np.testing.assert_allclose(_skew_inv(Wn), om.ravel(), rtol=1e-12, atol=1e-12)


def test_single_axis_rotations_map_span_as_described():
    # roll about X sweeps the span (wing y) in the inertial Y-Z plane (Eq. 4.3: v_I = Rᵀ v_w)
    a = 0.4
    R = np.asarray(rotation_matrix(a, 0.0, 0.0))
    np.testing.assert_allclose(R.T @ [0, 1, 0], [0, math.cos(a), math.sin(a)], atol=1e-15)


def test_ch2_frame_equals_wing_frame_without_deviation(rng):
    for _ in range(5):
        a, b = rng.uniform(-2, 2, 3), rng.uniform(-10, 10, 3)
        a[2], b[2] = 0.0, 0.0
        np.testing.assert_allclose(np.asarray(angular_velocity_ch2(a, b)), np.asarray(angular_velocity(a, b)),
                                   rtol=1e-14, atol=1e-14)


def test_angular_acceleration_by_finite_difference(rng):
    kin = Kinematics.harmonic(roll_amplitude=1.0, pitch_amplitude=0.8, pitch_phase=1.3,
                              deviation_amplitude=0.2, deviation_phase=0.4, frequency=25.0)
    t = np.array([0.0031, 0.0173])
    h = 1e-6
    k = kin.evaluate(np.r_[t - h, t, t + h])
    om = [np.asarray(angular_velocity(a, r)).ravel() for a, r in zip(k["angles"], k["rates"], strict=True)]
    for i in range(2):
        fd = (om[4 + i] - om[i]) / (2 * h)
        ad = np.asarray(angular_acceleration(k["angles"][2 + i], k["rates"][2 + i], k["accels"][2 + i])).ravel()
        np.testing.assert_allclose(ad, fd, rtol=1e-6, atol=1e-3)


def test_profile_derivatives_by_ad():
    h = Harmonic(0.7, 0.3, 25.0, 0.1)
    t = 0.0123
    w = 2 * math.pi * 25
    f = Kinematics(h, h, h, 25.0).evaluate([t])
    assert f["angles"][0, 0] == pytest.approx(0.1 + 0.7 * math.sin(w * t + 0.3), rel=1e-14)
    assert f["rates"][0, 0] == pytest.approx(0.7 * w * math.cos(w * t + 0.3), rel=1e-13)
    assert f["accels"][0, 0] == pytest.approx(-0.7 * w * w * math.sin(w * t + 0.3), rel=1e-12)


def test_fourier_reproduces_harmonic_and_expression():
    h = Harmonic(0.7, 0.3, 25.0)
    four = Fourier.from_harmonic(h, 3)
    expr = Expression(lambda t: 0.7 * ca.sin(2 * math.pi * 25 * t + 0.3))
    t = np.linspace(0, 0.04, 7)
    a = Kinematics(h, h, h).evaluate(t)
    b = Kinematics(four, four, four).evaluate(t)
    c = Kinematics(expr, expr, expr).evaluate(t)
    for key in ("angles", "rates", "accels"):
        np.testing.assert_allclose(a[key], b[key], rtol=1e-12, atol=1e-9)
        np.testing.assert_allclose(a[key], c[key], rtol=1e-12, atol=1e-9)


def test_bad_profiles_rejected():
    with pytest.raises(InputError, match="frequency"):
        Harmonic(1.0, 0.0, -2.0)
    with pytest.raises(InputError, match="same length"):
        Fourier([1.0], [1.0, 2.0])
    with pytest.raises(InputError, match="amplitude"):
        Harmonic(float("nan"))
