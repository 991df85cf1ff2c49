"""Free-body yaw turn (flapopt.design.free_turn): convergence, CVODES re-check, target and torque bound, the
pinned limit, the mirror symmetry. One small grid, rigid Ch. 4 hawkmoth, one OCP build (module fixture).

The limit: the pinned problem (Ch. 4, Eq. 4.10) depends on the body only through I_ZZ,B · ω_target (the yaw
momentum the aerodynamic impulse must supply). A free body k × heavier in mass and every inertia, its CoM at
the pivot (so it neither translates nor rolls nor pitches), asked for ω_target / k, needs the same
momentum; as k → ∞ its yaw rate → 0, so the wings no longer see the body's rotation and carry no momentum
with it — the free problem becomes the pinned one, with an O(1/k) difference.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from flapopt.analysis.periodic import integrate
from flapopt.design import free_turn as ft
from flapopt.errors import InputError
from flapopt.model.body import body_of
from flapopt.model.free_flight import FreeFlightModel
from flapopt.model.presets import hawkmoth_ch4

HEAVY = 1e3
INTERVALS = 12
ORDER = 4  # strips of the NLP's aerodynamics (the re-check model has 24)
RTOL = 5e-2  # re-check tolerance on this coarse grid (5 intervals per wingbeat, 4 strips); 20/beat, 6 strips: 1e-3


@pytest.fixture(scope="module")
def setup():
    """The seed's Table 4.1 kinematics with γ₀ = 10° (no trim: the limit and the mirror need none)."""
    insect = hawkmoth_ch4()
    kin = insect.kinematics
    limit = ft.deviation_torque_limit(insect, kin)
    body = body_of(insect)
    full = FreeFlightModel(insect.wing, body, insect.coefficients, order=8)
    fns = ft.turn_functions(full, kin, amplitude=ft.GAMMA0_SEED, frequency=insect.frequency)
    return {"insect": insect, "kin": kin, "limit": limit, "x0": full.state(), "full": full, "fns": fns}


@pytest.fixture(scope="module")
def heavy(setup):
    s, insect = setup, setup["insect"]
    body = dataclasses.replace(body_of(insect).scaled(HEAVY), com_body=np.zeros(3))
    g = insect.weight / (body.mass + 2 * insect.wing.mass.mass)
    model = FreeFlightModel(insect.wing, body, insect.coefficients, gravity=g, order=ORDER)
    full = FreeFlightModel(insect.wing, body, insect.coefficients, gravity=g)
    spec = ft.TurnSpec(kind="yaw_rate", target_yaw_rate=ft.TARGET_YAW_RATE / HEAVY, max_wingbeats=6)
    prob = ft.FreeTurnProblem(model, s["kin"], model.state(), s["limit"], spec, frequency=insect.frequency,
                              intervals=INTERVALS, recheck_model=full)
    D = 2.0 / insect.frequency
    sol = prob.solve(guess=prob.simulated_guess(ft._quintic_out_and_back(math.pi, 0.25 * math.pi, D), D),
                     recheck_rtol=RTOL)
    pinned = ft.pinned_estimate(insect, s["kin"], torque_limit=s["limit"], intervals=INTERVALS)
    return {"prob": prob, "sol": sol, "pinned": pinned, "summary": ft.summarise(prob, sol, pinned)}


def test_the_turn_converges_reaches_the_target_and_respects_the_torque_bound(setup, heavy):
    prob, sol = heavy["prob"], heavy["sol"]
    assert sol.converged, sol.status
    target = prob.spec.target_yaw_rate
    t, w = sol.sample("yaw_rate")
    assert w[-1] == pytest.approx(target, rel=1e-6)
    assert w[0] == pytest.approx(0.0, abs=1e-9 * target)
    tau = np.abs(sol.sample("deviation_torque")[1])
    assert tau.max() <= setup["limit"] * (1 + 1e-6)
    assert tau.max() >= 0.99 * setup["limit"]  # a minimum-time optimum uses its torque
    phi = prob.states_of(sol, [sol.T])[0, -4:]
    assert phi[0] == pytest.approx(phi[2], abs=1e-8) and abs(phi[1]) < 1e-6 and abs(phi[3]) < 1e-6


def test_the_cvodes_recheck_agrees_with_the_collocation(heavy):
    r = heavy["sol"].checks["time_domain"]
    assert r["passed"], r
    assert r["final_yaw_rate_rad_s"] == pytest.approx(heavy["prob"].spec.target_yaw_rate, rel=RTOL)
    assert r["relative_error"]["position"] < 1e-3 and r["relative_error"]["phases"] < 1e-6


def test_a_heavy_body_turns_in_the_pinned_time(heavy):
    pinned = heavy["pinned"]
    assert pinned["success"], pinned["status"]
    assert heavy["summary"]["time_free_over_pinned"] == pytest.approx(1.0, abs=0.02)


def test_the_torque_limit_is_the_pinned_rule(setup):
    # the peak |τ_γ| of the seed quintic, recomputed here on a coarser time grid by the pinned problem's own
    # profile evaluation (flapopt.design.phase_transition), with the Table 4.1 kinematics
    from flapopt.design.phase_transition import PhaseTransitionProblem, TransitionSpec

    mv = PhaseTransitionProblem(TransitionSpec(kind="phase"), setup["insect"], intervals=2, coarse_intervals=None)
    prof, T_q = mv.quintic_profile(mv.T_wb)
    assert setup["limit"] == pytest.approx(mv.evaluate_profile(prof, T_q, n=4001)["peak_torque"], rel=1e-9)


def _simulate(setup, delta_right, delta_left, beats=1.5):
    """CVODES, full model, body free from rest; phases quintic from π by Δ over one wingbeat."""
    f = setup["insect"].frequency
    fns, nx = setup["fns"], setup["full"].nx
    import casadi as ca

    t, z = ca.SX.sym("t"), ca.SX.sym("z", nx + 4)
    x = (t * f)
    s = ca.fmin(ca.fmax(x, 0), 1)
    ds = ca.if_else(x < 1, f, 0)
    a = 10 * s**3 - 15 * s**4 + 6 * s**5
    da = (30 * s**2 - 60 * s**3 + 30 * s**4) * ds
    dda = (60 * s - 180 * s**2 + 120 * s**3) * ds**2
    zz = ca.vertcat(z[:nx], math.pi + delta_right * a, delta_right * da, math.pi + delta_left * a, delta_left * da)
    u = ca.vertcat(delta_right * dda, delta_left * dda)
    rhs = ca.Function("r", [t, z[:nx]], [fns["rhs"](t, zz, u)[:nx]])
    times = np.linspace(0.0, beats / f, 31)[1:]
    return integrate(rhs, setup["x0"], 0.0, times)


LATERAL = [1, 4, 6, 8, 10, 12]  # y_N, q1, q3, v_y, ω_x, ω_z


def test_zero_deviation_change_gives_no_yaw(setup):
    X = _simulate(setup, 0.0, 0.0)
    assert np.abs(X[:, LATERAL]).max() <= 1e-10
    assert np.abs(X[:, 11]).max() > 1.0  # the body pitches (rad/s): the check is not vacuous


def test_the_mirrored_phase_change_gives_the_mirrored_turn(setup):
    d = 0.25 * math.pi
    A, B = _simulate(setup, d, -d), _simulate(setup, -d, d)
    assert np.abs(A[:, 12]).max() > math.radians(50)  # it turns
    scale = np.abs(A).max(axis=0) + 1e-300
    longitudinal = [0, 2, 3, 5, 7, 9, 11]
    assert np.max(np.abs(A[:, longitudinal] - B[:, longitudinal]) / scale[longitudinal]) <= 1e-7
    assert np.max(np.abs(A[:, LATERAL] + B[:, LATERAL]) / scale[LATERAL]) <= 1e-7


def test_bad_inputs_are_refused_before_casadi(setup, heavy):
    with pytest.raises(InputError):
        ft.TurnSpec(kind="loop")
    with pytest.raises(InputError):
        ft.TurnSpec(heading_change=4.0)
    with pytest.raises(InputError):
        ft.TurnSpec(max_tilt=2.0)
    m = heavy["prob"].model
    with pytest.raises(InputError):
        ft.FreeTurnProblem(m, setup["kin"], np.zeros(3), setup["limit"], frequency=25.0)
    with pytest.raises(InputError):
        ft.FreeTurnProblem(m, setup["kin"], m.state(), -1.0, frequency=25.0)
    with pytest.raises(InputError):
        ft.yaw_turn_study(intervals_per_beat=0)
