"""Declaration errors of the OCP layer are InputErrors naming what is wrong, before CasADi or Ipopt see them;
active bounds at the horizon ends carry their name and value."""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest

from flapopt.errors import InputError
from flapopt.ocp import OCP


def _integrator_problem():
    ocp = OCP("integrator")
    ocp.set_horizon(1.0)
    return ocp, ocp.state("x"), ocp.control("u")


@pytest.mark.parametrize("where", ["set_der", "integral", "objective", "constraint", "output"])
def test_a_symbol_not_declared_on_the_problem_is_named(where):
    ocp, x, u = _integrator_problem()
    stray = ca.SX.sym("z")
    with pytest.raises(InputError, match="'z', not declared on problem 'integrator'"):
        if where == "set_der":
            ocp.set_der(x, u + stray)
        elif where == "integral":
            ocp.integral(u**2 + stray)
        elif where == "objective":
            ocp.minimize(stray)
        elif where == "constraint":
            ocp.subject_to(u + stray <= 1)
        else:
            ocp.output("y", x * stray)


def test_a_symbol_of_another_problem_is_refused():
    ocp, x, u = _integrator_problem()
    _, x_other, _ = _integrator_problem()
    with pytest.raises(InputError, match="'x', not declared on problem"):
        ocp.set_der(x, u + x_other)


def test_the_declared_symbols_pass():
    ocp, x, u = _integrator_problem()
    k = ocp.variable("k", bounds=(0, 2), guess=1.0)
    p = ocp.parameter("p", value=1.0)
    ocp.set_der(x, -k * x + p * u + ocp.t)
    ocp.minimize(ocp.integral(u**2) + ocp.at_tf(x) ** 2)
    ocp.subject_to(ocp.at_t0(x) == 1.0)
    assert ocp.transcribe(intervals=6).solve().converged


@pytest.mark.parametrize("label", ["start", "end"])
def test_a_start_or_end_outside_the_bounds_is_refused(label):
    ocp = OCP("o")
    with pytest.raises(InputError, match=f"{label} of 'x' = \\[5.0\\] lies outside its bounds \\[0, 1\\]"):
        ocp.state("x", bounds=(0, 1), **{label: 5.0})


@pytest.mark.parametrize("guess", [50.0, 0.05, float("nan"), "3"])
def test_a_free_time_guess_outside_its_bounds_is_refused(guess):
    with pytest.raises(InputError, match="guess of the free time 'T' must be a number in \\(0.1, 20\\]"):
        OCP("o").free_time(guess=guess, bounds=(0.1, 20.0))


@pytest.mark.parametrize("guess, match", [(lambda t: [1, 2, 3], "guess of 'x' must return"),
                                          (lambda t: np.zeros((t.size, 3)), "guess of 'x' must return"),
                                          (lambda t: 1 / 0, "guess of 'x': calling it"),
                                          (lambda t: np.full((t.size, 2), np.nan), "non-finite")])
def test_a_guess_callable_of_the_wrong_shape_names_the_state(guess, match):
    ocp = OCP("o")
    ocp.set_horizon(1.0)
    x = ocp.state("x", 2, guess=guess)
    u = ocp.control("u")
    ocp.set_der(x, ca.vertcat(u, u))
    ocp.minimize(ocp.integral(u**2))
    with pytest.raises(InputError, match=match):
        ocp.transcribe(intervals=5).solve()


@pytest.mark.parametrize("shape", ["rows", "columns"])
def test_a_guess_callable_may_return_either_orientation(shape):
    ocp = OCP("o")
    ocp.set_horizon(1.0)
    f = (lambda t: np.stack([t, 2 * t], axis=1)) if shape == "rows" else (lambda t: np.stack([t, 2 * t]))
    x = ocp.state("x", 2, guess=f)
    u = ocp.control("u")
    ocp.set_der(x, ca.vertcat(u, 2 * u))
    ocp.minimize(ocp.integral(u**2))
    nlp = ocp.transcribe(intervals=4)
    w = nlp.initial_guess()
    t, xs = nlp.evaluate(w).sample("x")
    assert xs.shape[1] == 2


def test_a_control_on_its_bound_at_t0_is_named_with_its_value():
    ocp = OCP("o")
    ocp.set_horizon(1.0)
    x = ocp.state("x", start=0.0)
    u = ocp.control("u", bounds=(-1, 0.5))
    ocp.set_der(x, u)
    ocp.minimize(-ocp.at_tf(x))
    sol = ocp.transcribe(intervals=5).solve()
    at_t0 = [a for a in sol.active_bounds if a["name"] == "u at t0"]
    assert at_t0 and at_t0[0]["bound"] == pytest.approx(0.5) and at_t0[0]["kind"] == "control"
    assert all(a["bound"] is not None for a in sol.active_bounds)
