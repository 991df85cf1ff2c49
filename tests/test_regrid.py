"""Multipliers carried from one collocation grid to another (``flapopt.ocp.regrid``): they converge to the
target grid's own multipliers as the source grid is refined, and a primal–dual start from another grid
reaches the same optimum in fewer iterations than the primal start alone."""

from __future__ import annotations

import numpy as np
import pytest
from test_ocp_layer import oscillator, path_at_t0_problem

from flapopt.design.phase_transition import PhaseTransitionProblem, TransitionSpec
from flapopt.errors import InputError
from flapopt.ocp.regrid import transfer_multipliers

FINE = 80


def _blocks(nlp, lam_x, lam_g) -> dict:
    """The multipliers by kind of row: defects, continuity, accumulators, statics links + point rows, bounds."""
    R = nlp.layout.rows
    return {"defects": lam_g[R.rows("defects")], "continuity": lam_g[R.rows("continuity")],
            "accumulators": lam_g[R.rows("accumulators")],
            "links_and_points": lam_g[np.r_[R.rows("links").ravel(), R.rows("ends"), R.rows("points")]],
            "bounds": lam_x}


@pytest.fixture(scope="module")
def osc_grids():
    ocp = oscillator()
    fine = ocp.transcribe(intervals=FINE)
    coarse = {n: ocp.transcribe(intervals=n).solve() for n in (10, 20, 40)}
    return fine, fine.solve(), coarse


def test_carried_multipliers_converge_to_the_target_grids_own(osc_grids):
    """Second order in the source grid, like the collocated trajectories themselves: every kind of row
    (each with its own grid factor) gets at least 3× closer to the N = 80 multipliers per halving of h."""
    fine, ref, coarse = osc_grids
    own = _blocks(fine, ref.lam_x, ref.lam_g)
    errors = {}
    for n, sol in coarse.items():
        got = _blocks(fine, *transfer_multipliers(fine, sol))
        errors[n] = {k: np.linalg.norm(got[k] - own[k]) / np.linalg.norm(own[k]) for k in own}
    for k in own:
        assert errors[20][k] < errors[10][k] / 3 and errors[40][k] < errors[20][k] / 3, (k, errors)
        assert errors[40][k] < 1e-2, (k, errors[40])


def test_a_start_from_another_grid_keeps_the_optimum_and_saves_iterations(osc_grids):
    fine, ref, coarse = osc_grids
    for sol in coarse.values():
        primal = fine.solve(guess=sol)
        both = fine.solve(warm=sol)
        assert both.converged and both.objective == pytest.approx(ref.objective, rel=1e-10)
        assert both.iterations < primal.iterations
        assert both.value("k") == pytest.approx(ref.value("k"), rel=1e-8)


def test_an_active_path_constraint_start_from_another_grid():
    """u ≤ 1 active near t₀: the end-point row carries the whole constraint on the coarse grid and shares
    it with the collocation points on the fine one; the start still saves iterations, same optimum
    (compared absolutely: the objective is 4e-4 and Ipopt's tolerance 1e-10 is on the KKT error)."""
    ocp = path_at_t0_problem()
    fine = ocp.transcribe(intervals=40)
    cold = fine.solve()
    coarse = ocp.transcribe(intervals=10).solve()
    primal, both = fine.solve(guess=coarse), fine.solve(warm=coarse)
    assert both.converged and abs(both.objective - cold.objective) <= 1e-9
    assert both.iterations < primal.iterations < cold.iterations
    assert any(a["name"] == "u <= 1 at t0" for a in both.active_bounds)


def test_the_phase_move_fine_solve_starts_from_the_coarse_multipliers():
    """The default start of the phase transition: the N = 10 optimum, primal and dual.

    One case's iteration count moves by one or two between CPUs (measured: 20 vs 22 on one machine, 22
    vs 22 on another), so the saving is asserted over four torque limits, with margin: the same optimum
    in every case and at most 95 % of the primal start's iterations in total (84 of 100 measured).
    """
    pb = PhaseTransitionProblem(TransitionSpec(kind="phase"), intervals=40)
    prof, T = pb.quintic_profile(pb.T_wb)
    limit0 = pb.evaluate_profile(prof, T)["peak_torque"]
    dual_start, primal_start = 0, 0
    for factor in (0.8, 1.0, 1.25, 1.6):
        limit = factor * limit0
        out = pb.solve(torque_limit=limit)
        assert out["coarse"]["used"] and out["success"]
        fix = {"start_phase": 0.0, "torque_max": limit}
        weights = {"w_time": 1.0, "w_torque": 0.0}
        coarse = pb.coarse_nlp.solve(guess=pb.initial_guess(pb.T_wb, limit), fix=fix, parameters=weights)
        primal = pb.nlp.solve(guess=coarse, fix=fix, parameters=weights)
        assert primal.converged and primal.objective == pytest.approx(out["result"].objective, rel=1e-8)
        dual_start += out["result"].iterations
        primal_start += primal.iterations
    assert dual_start <= 0.95 * primal_start


def test_multipliers_only_move_between_grids_of_one_ocp(osc_grids):
    fine, _, coarse = osc_grids
    other = oscillator().transcribe(intervals=10).solve()  # the same equations, another OCP object
    with pytest.raises(InputError, match="same OCP"):
        transfer_multipliers(fine, other)
    with pytest.raises(InputError, match="same OCP on another grid"):
        fine.solve(warm=other)
    failed = coarse[10].nlp.solve(max_iter=0)
    failed.lam_g = np.full_like(failed.lam_g, np.nan)
    with pytest.raises(InputError, match="finite multipliers"):
        transfer_multipliers(fine, failed)
