"""Minimum-time problems solve from ordinary guesses: a cold free-time solve that ends locally infeasible is
continued through fixed horizons (flapopt.ocp.transcription.Collocation._horizon_continuation)."""

from __future__ import annotations

import math

import pytest

from flapopt.ocp import OCP

T_STAR = 1 + math.sqrt(6)  # x'' = u, |u| ≤ 1, from (1, 1) to rest at 0: brake at once, bang-bang


def double_integrator(T_guess: float, consistent: bool) -> OCP:
    ocp = OCP("mt")
    ocp.free_time(guess=T_guess, bounds=(0.1, 20.0))
    g = (lambda t: 1 - t / T_guess) if consistent else (lambda t: 1 - t / 3)
    x = ocp.state("x", start=1.0, end=0.0, guess=g)
    v = ocp.state("v", start=1.0, end=0.0, guess=g)
    u = ocp.control("u", bounds=(-1, 1))
    ocp.set_der(x, v)
    ocp.set_der(v, u)
    ocp.minimize(ocp.T)
    return ocp


@pytest.mark.parametrize("N", [10, 20, 40, 60])
def test_the_double_integrator_reaches_the_minimum_time_from_every_guess(N):
    # 32 cases: 10 of them solved before the continuation (measured), e.g. N = 40, T guess 3: T = 0.1, infeasible
    for T_guess in (1.0, 3.0, 5.0, 10.0):
        for consistent in (False, True):
            sol = double_integrator(T_guess, consistent).transcribe(intervals=N).solve()
            assert sol.converged, (N, T_guess, consistent, sol.status, sol.stats.get("horizon_continuation"))
            assert sol.value("T") == pytest.approx(T_STAR, rel=1e-3 if N < 40 else 2e-4)


def test_the_continuation_is_reported_and_leaves_converged_solves_alone():
    nlp = double_integrator(3.0, False).transcribe(intervals=40)
    sol = nlp.solve()
    trail = sol.stats["horizon_continuation"]
    assert trail[0] == {"T_fixed": 3.0, "status": trail[0]["status"]} and trail[-1]["T_fixed"] is None
    assert trail[-1]["status"] == "Solve_Succeeded"
    again = nlp.solve(warm=sol)  # warm and converged solves take no detour
    assert again.converged and "horizon_continuation" not in again.stats


def test_a_horizon_too_short_for_any_trajectory_stays_a_failure():
    ocp = OCP("mt")
    ocp.free_time(guess=1.0, bounds=(0.1, 2.0))  # T* = 3.45 > 2: infeasible for every horizon
    x = ocp.state("x", start=1.0, end=0.0)
    v = ocp.state("v", start=1.0, end=0.0)
    u = ocp.control("u", bounds=(-1, 1))
    ocp.set_der(x, v)
    ocp.set_der(v, u)
    ocp.minimize(ocp.T)
    sol = ocp.transcribe(intervals=20).solve()
    assert not sol.converged
    assert [t["T_fixed"] for t in sol.stats["horizon_continuation"]] == [1.0, 2.0]
