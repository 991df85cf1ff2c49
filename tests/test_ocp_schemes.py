"""Collocation schemes: exactness of quadrature, differentiation and interpolation, every family and degree."""

import math

import numpy as np
import pytest
from scipy.special import roots_jacobi, roots_legendre

from flapopt.errors import InputError
from flapopt.ocp.schemes import CollocationScheme, lagrange_basis

CASES = [(d, fam) for fam in ("radau", "legendre") for d in range(1, 10)]


@pytest.mark.parametrize("d,family", CASES)
def test_quadrature_is_exact_to_its_degree_and_not_beyond(d, family):
    sch = CollocationScheme(d, family)
    w, tau = sch.weights, sch.points
    assert sch.exactness == (2 * d - 2 if family == "radau" else 2 * d - 1)
    for k in range(sch.exactness + 1):
        assert w @ tau**k == pytest.approx(1.0 / (k + 1), rel=1e-12, abs=1e-14), k
    k = sch.exactness + 1  # one degree more is not integrated exactly
    err = 1.0 / (k + 1) - w @ tau**k
    assert abs(err) > 1e-13
    if family == "legendre":  # the Gauss error term on [0, 1] for x^{2d}: (d!)⁴ / ((2d + 1) ((2d)!)²)
        assert err == pytest.approx(math.factorial(d) ** 4 / ((2 * d + 1) * math.factorial(2 * d) ** 2), rel=1e-4)
    assert w.sum() == pytest.approx(1.0, rel=1e-14) and np.all(w > 0)


@pytest.mark.parametrize("d,family", CASES)
def test_points_against_scipy_roots(d, family):
    sch = CollocationScheme(d, family)
    if family == "legendre":
        ref = 0.5 * (roots_legendre(d)[0] + 1.0)
    else:  # right Radau: roots of P_{d-1}^{(1,0)} mapped to (0, 1), and 1
        ref = np.r_[0.5 * (roots_jacobi(d - 1, 1.0, 0.0)[0] + 1.0), 1.0] if d > 1 else np.array([1.0])
    np.testing.assert_allclose(np.sort(sch.points), np.sort(ref), atol=1e-13)


@pytest.mark.parametrize("d,family", CASES)
def test_differentiation_continuity_and_control_extrapolation_are_exact(d, family):
    sch = CollocationScheme(d, family)
    C, D = sch.C, sch.D
    tau = sch.nodes
    for k in range(d + 1):  # the state polynomial has degree d
        dp = k * tau ** max(k - 1, 0) if k else np.zeros_like(tau)
        np.testing.assert_allclose((tau**k) @ C, dp, atol=1e-10 * max(1, k**2))
        assert (tau**k) @ D == pytest.approx(1.0, abs=1e-12)
    for k in range(d):  # the control polynomial has degree d − 1
        assert (sch.points**k) @ sch.control_at_start == pytest.approx(0.0 ** k, abs=1e-10)


def test_stable_basis_stays_accurate_where_monomials_lose_digits():
    # at degree 9 the monomial construction loses ~1e-7 in C; the barycentric one keeps ~1e-12
    sch = CollocationScheme(9, "legendre")
    tau = sch.nodes
    f, df = np.exp(tau), np.exp(tau)
    err_bary = np.abs(f @ sch.C - df).max()
    # monomial reference construction (what flapopt ≤ 0.1 did)
    C_mono = np.zeros((10, 10))
    for r in range(10):
        p = np.poly1d([1.0])
        for s in range(10):
            if s != r:
                p *= np.poly1d([1.0, -tau[s]]) / (tau[r] - tau[s])
        C_mono[r] = np.polyder(p)(tau)
    err_mono = np.abs(f @ C_mono - df).max()
    assert err_bary < 1e-6  # the interpolation error of exp at degree 9, not round-off
    assert err_bary <= err_mono * (1 + 1e-6)
    L = lagrange_basis(tau, np.linspace(0, 1, 101))
    np.testing.assert_allclose(L.sum(axis=1), 1.0, atol=1e-13)


def test_radau_degree_one_integrates_to_the_full_value():
    # the old transcription dropped the τ₀ weight, which is ½ at Radau d = 1: integrals came out half
    sch = CollocationScheme(1, "radau")
    N, T = 10, 2.0
    h = T / N
    total = sum(h * sch.weights @ np.ones(1) for _ in range(N))
    assert total == pytest.approx(T, rel=1e-14)
    from flapopt.ocp import OCP

    ocp = OCP("constant integrand")
    ocp.set_horizon(T)
    x = ocp.state("x", start=0.0)
    ocp.set_der(x, 1.0)
    ocp.minimize(ocp.integral(x * 0 + 3.0))
    sol = ocp.transcribe(intervals=N, degree=1).solve()
    assert sol.objective == pytest.approx(3.0 * T, rel=1e-12)
    assert sol.integral(x) == pytest.approx(T**2 / 2, rel=0.11)  # first order: (1 + 1/N) T²/2
    assert math.isclose(sol.integral(x), (1 + 1 / N) * T**2 / 2, rel_tol=1e-12)


def test_scheme_validation():
    with pytest.raises(InputError, match="family"):
        CollocationScheme(3, "chebyshev")
    for bad in (0, 10, 2.5, True):
        with pytest.raises(InputError, match="degree"):
            CollocationScheme(bad)
