"""Minimum-time stroke-deviation phase transitions (free final time) on the full two-wing model."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from flapopt.analysis.transients import two_wing_yaw_rate
from flapopt.design.phase_transition import PhaseTransitionProblem, TransitionSpec
from flapopt.errors import InputError


@pytest.fixture(scope="module")
def move():
    """Kind (b), the seed's transition π → 5π/4 (right), π → 3π/4 (left), N = 20 intervals."""
    return PhaseTransitionProblem(TransitionSpec(kind="phase"), intervals=20)


@pytest.fixture(scope="module")
def quintic(move):
    prof, T = move.quintic_profile(move.T_wb)
    return {"T": T, **move.evaluate_profile(prof, T)}


@pytest.fixture(scope="module")
def move_min_time(move, quintic):
    return move.solve(torque_limit=quintic["peak_torque"])


@pytest.fixture(scope="module")
def yaw():
    """Kind (a): 800 deg/s and back to a symmetric wingbeat, N = 30 intervals."""
    return PhaseTransitionProblem(TransitionSpec(kind="yaw_rate"), intervals=30)


@pytest.fixture(scope="module")
def yaw_min_time(yaw, quintic):
    return yaw.solve(torque_limit=quintic["peak_torque"])


def test_quintic_evaluation_agrees_with_the_impulse_computation(move, quintic):
    ref = two_wing_yaw_rate(move.model, math.pi, 1.25 * math.pi, 0.75 * math.pi, 1.0, n_sub=100)
    assert quintic["final_yaw_rate"] == pytest.approx(ref["total"], rel=1e-4)
    assert quintic["peak_torque"] == pytest.approx(ref["peak_actuator_torque_Nm"], rel=1e-3)


def test_min_time_with_the_quintic_peak_torque_is_no_longer_than_the_quintic(move_min_time, quintic):
    assert move_min_time["success"]
    assert move_min_time["T"] <= quintic["T"] * (1 + 1e-9)
    assert move_min_time["peak_torque"] <= quintic["peak_torque"] * (1 + 1e-6)


def test_torque_bound_is_active_and_binding(move, move_min_time, quintic):
    lim = quintic["peak_torque"]
    tau = np.abs(move_min_time["node_torque"])
    assert tau.max() == pytest.approx(lim, rel=1e-6)  # touched ...
    assert tau.max() <= lim * (1 + 1e-6)  # ... never exceeded at the nodes
    looser = move.solve(torque_limit=1.1 * lim)
    tighter = move.solve(torque_limit=0.97 * lim)
    assert looser["success"] and tighter["success"]
    assert looser["T"] < move_min_time["T"] < tighter["T"]  # binding: the optimal time moves with the bound


def test_free_time_solution_converges_under_mesh_refinement(quintic, move_min_time):
    Ts = {}
    for n in (10, 40):
        pb = PhaseTransitionProblem(TransitionSpec(kind="phase"), intervals=n)
        out = pb.solve(torque_limit=quintic["peak_torque"])
        assert out["success"]
        Ts[n] = out["T"]
    Ts[20] = move_min_time["T"]
    e1, e2 = abs(Ts[10] - Ts[20]), abs(Ts[20] - Ts[40])
    assert e2 < 0.5 * e1
    assert e2 / Ts[40] < 2e-3


@pytest.mark.parametrize("case", ["move", "yaw"])
def test_resimulating_the_optimal_control_reproduces_the_final_yaw_rate(case, move, move_min_time, yaw,
                                                                        yaw_min_time):
    pb, out = (move, move_min_time) if case == "move" else (yaw, yaw_min_time)
    sim = pb.resimulate(out)
    # phases are integrated exactly; the yaw rate from the body-rate form by an adaptive integrator
    np.testing.assert_allclose(sim["x"][:, :4], out["solution"]["x_start"][:, :4], rtol=0, atol=1e-6)
    scale = max(abs(out["final_yaw_rate"]), 1.0)
    assert abs(sim["final_yaw_rate"] - out["final_yaw_rate"]) < 5e-3 * scale


def test_yaw_rate_problem_reaches_the_target_and_returns_to_a_symmetric_wingbeat(yaw, yaw_min_time):
    out = yaw_min_time
    assert out["success"]
    xT = out["solution"]["x_start"][-1]
    assert out["final_yaw_rate"] == pytest.approx(math.radians(800.0), rel=1e-7)
    assert xT[0] == pytest.approx(xT[2], abs=1e-8) and abs(xT[1]) < 1e-6 and abs(xT[3]) < 1e-6
    # symmetric end: the wings' net yaw momentum is zero, so ℓ (body + wings) equals ω_B
    assert xT[4] == pytest.approx(out["final_yaw_rate"], rel=1e-9)
    assert np.abs(out["node_torque"]).max() <= out["torque_max"] * (1 + 1e-6)
    assert 0.05 < out["T"] / yaw.T_wb < yaw.spec.max_wingbeats


def test_min_peak_torque_in_the_quintic_duration_needs_no_more_than_the_quintic(move, quintic):
    out = move.solve(duration=quintic["T"])
    assert out["success"]
    assert out["T"] == pytest.approx(quintic["T"])
    assert out["peak_torque"] <= quintic["peak_torque"] * (1 + 1e-6)
    assert out["torque_max"] == pytest.approx(np.abs(out["node_torque"]).max(), rel=1e-6)


def test_bad_input_is_rejected(move):
    with pytest.raises(InputError):
        TransitionSpec(kind="roll")
    with pytest.raises(InputError):
        move.solve(torque_limit=1e-3, duration=0.04)
    with pytest.raises(InputError):
        move.solve(torque_limit=-1.0)


def test_problem_json_has_the_issue_keys(tmp_path, capsys):
    import importlib.util
    import pathlib

    path = pathlib.Path(__file__).resolve().parents[1] / "problems" / "phase_transition.py"
    spec = importlib.util.spec_from_file_location("problem_phase_transition", path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    rc = mod.main(["--json", "--no-plots", "--no-seed-studies", "--intervals", "16",
                   "--target-yaw-rate-deg-s", "600", "--out", str(tmp_path)])
    d = json.loads(capsys.readouterr().out)
    assert rc == 0
    for k in ("status", "transition_time_s", "transition_wingbeats", "target_yaw_rate_deg_s",
              "final_yaw_rate_deg_s", "peak_deviation_torque_Nm", "torque_limit_Nm", "quintic"):
        assert k in d
    assert set(d["quintic"]) >= {"time_s", "peak_deviation_torque_Nm", "final_yaw_rate_deg_s"}
    assert d["final_yaw_rate_deg_s"] == pytest.approx(600.0, rel=1e-6)
    assert (tmp_path / "summary.json").exists()


def test_the_coarse_grid_start_reaches_the_same_optimum_as_the_quintic_start(move_min_time, quintic):
    """The default start (the N = 10 optimum sampled onto the grid) only changes the path, not the answer."""
    json.dumps(move_min_time["coarse"])  # JSON-friendly
    assert move_min_time["coarse"]["intervals"] == 10 and move_min_time["coarse"]["used"]
    assert move_min_time["solve_s"] >= move_min_time["result"].timings["solve_s"]
    plain = PhaseTransitionProblem(TransitionSpec(kind="phase"), intervals=20, coarse_intervals=None)
    assert plain.coarse_nlp is None
    direct = plain.solve(torque_limit=quintic["peak_torque"])
    assert direct["coarse"] is None and direct["success"]
    assert direct["result"].objective == pytest.approx(move_min_time["result"].objective, rel=1e-8)
    assert direct["result"].iterations > move_min_time["result"].iterations  # the point of the coarse start


def test_coarse_grid_is_skipped_on_small_grids_and_checked():
    assert PhaseTransitionProblem(TransitionSpec(kind="phase"), intervals=15).coarse_nlp is None
    for bad in (1, 2.5, "10"):
        with pytest.raises(InputError, match="coarse_intervals"):
            PhaseTransitionProblem(TransitionSpec(kind="phase"), intervals=20, coarse_intervals=bad)


def test_multistart_reports_the_best_its_confirmation_and_the_spread(quintic):
    """Free start instant: several local optima; the best is the minimum over the starts, and the
    default single start's optimum is one of the optima found (or worse than the best)."""
    from flapopt.design.transition_search import multistart, report

    p = PhaseTransitionProblem(TransitionSpec(kind="yaw_rate", free_start=True), intervals=16)
    s = multistart(p, torque_limit=quintic["peak_torque"], guess_wingbeats=(1.0, 2.0, 3.0),
                   start_phases=(0.0, 0.5 * math.pi, math.pi, -0.5 * math.pi))
    r = report(s)
    json.dumps(r)  # JSON-friendly
    assert r["starts_run"] == 4 * 3 * 3 and r["starts_converged"] >= 2
    conv = [x for x in r["starts"] if x["success"]]
    best = min(x["objective"] for x in conv)
    assert r["optima"][0]["objective"] == pytest.approx(best, rel=1e-12)
    assert s["best"]["result"].objective == pytest.approx(best, rel=1e-12)
    assert sum(o["starts"] for o in r["optima"]) == r["starts_converged"]
    assert r["starts_at_best"] == r["optima"][0]["starts"] and r["confirmed"] == (r["starts_at_best"] >= 2)
    objs = [o["objective"] for o in r["optima"]]
    assert objs == sorted(objs)
    assert r["spread_percent"] == pytest.approx(100 * (objs[-1] / objs[0] - 1), rel=1e-9)
    assert all(-math.pi <= x["start_phase_rad"] <= math.pi for x in conv)
    single = p.solve(torque_limit=quintic["peak_torque"])
    assert single["success"] and single["result"].objective >= best * (1 - 1e-9)
    # each reported optimum is a converged point reaching the target
    assert abs(s["best"]["final_yaw_rate"] - p.spec.target_yaw_rate) <= 1e-6 * p.spec.target_yaw_rate


def test_multistart_rejects_bad_starts(move):
    from flapopt.design.transition_search import multistart

    with pytest.raises(InputError, match="guess_wingbeats"):
        multistart(move, torque_limit=1e-3, guess_wingbeats=(0.0,))
    with pytest.raises(InputError, match="excursion_scales"):
        multistart(move, torque_limit=1e-3, excursion_scales=())
