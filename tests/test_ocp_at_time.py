"""Point evaluations inside the horizon (OCP.at_time / at_fraction): a state at a measurement time in the
objective, e.g. parameter estimation from sampled data."""

from __future__ import annotations

import math

import numpy as np
import pytest

from flapopt.errors import InputError
from flapopt.ocp import OCP

K_TRUE, X0 = 2.5, 1.0
TIMES = np.linspace(0.1, 2.9, 15)


def estimation_problem():
    """x'' = −k x, x(0) = 1, x'(0) = 0, data x(tᵢ) = cos(√k tᵢ): find k."""
    ocp = OCP("estimate")
    ocp.set_horizon(3.0)
    k = ocp.variable("k", bounds=(0.5, 6.0), guess=1.5)
    x = ocp.state("x", start=X0, guess=1.0)
    v = ocp.state("v", start=0.0)
    ocp.set_der(x, v)
    ocp.set_der(v, -k * x)
    data = X0 * np.cos(math.sqrt(K_TRUE) * TIMES)
    ocp.minimize(sum((ocp.at_time(x, float(t)) - d) ** 2 for t, d in zip(TIMES, data, strict=True)))
    return ocp, x


def test_the_parameter_is_recovered_from_sampled_data():
    ocp, x = estimation_problem()
    sol = ocp.transcribe(intervals=60).solve()
    assert sol.converged
    assert sol.variables["k"] == pytest.approx(K_TRUE, rel=1e-6)
    assert sol.objective < 1e-10
    assert ocp.sample_fractions == tuple(float(t) / 3.0 for t in TIMES)


def test_the_value_is_the_interpolated_trajectory():
    ocp, x = estimation_problem()
    sol = ocp.transcribe(intervals=20).solve()
    for t in (0.0, 0.37, 1.5, 3.0):
        expr = ocp.at_time(x, t) ** 2 + 1.0
        assert sol.value(expr) == pytest.approx(float(sol.sample("x", np.array([t]))[1][0]) ** 2 + 1.0, rel=1e-12)


def test_at_fraction_works_with_a_free_horizon():
    ocp = OCP("mt")
    T = ocp.free_time(guess=4.0, bounds=(0.5, 20.0))
    x = ocp.state("x", start=1.0, end=0.0)
    v = ocp.state("v", start=1.0, end=0.0)
    u = ocp.control("u", bounds=(-1, 1))
    ocp.set_der(x, v)
    ocp.set_der(v, u)
    ocp.subject_to(ocp.at_fraction(v, 0.5) <= 0.0)  # moving back by half time
    ocp.minimize(T)
    sol = ocp.transcribe(intervals=40).solve()
    assert sol.converged
    assert float(sol.sample("v", np.array([0.5 * sol.T]))[1][0]) <= 1e-7
    with pytest.raises(InputError, match="needs a fixed horizon"):
        ocp.at_time(x, 1.0)
    with pytest.raises(InputError, match="fatrop"):
        ocp.transcribe(intervals=10).solve(solver="fatrop")


@pytest.mark.parametrize("t", [-0.1, 3.5, float("nan"), "1"])
def test_times_outside_the_horizon_are_refused(t):
    ocp, x = estimation_problem()
    with pytest.raises(InputError, match=r"t must be a number of seconds in \[0, 3\]"):
        ocp.at_time(x, t)
