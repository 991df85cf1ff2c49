"""Giving up on hopeless cold starts (flapopt.ocp.restoration) changes nothing else.

* the callback counts the restoration phases Ipopt prints in its own log (independent count);
* a solve within the limits takes exactly the path it takes without them (bit for bit);
* a start that cannot reach a feasible point ends early with a clear status, as a failed result;
* bad limits are refused at the boundary.
"""

import re

import casadi as ca
import numpy as np
import pytest

from flapopt.errors import InputError
from flapopt.ocp.restoration import STOPPED_STATUS, RestorationLimit


def _restoration_runs(log_text: str) -> list[int]:
    """Lengths of the runs of restoration iterations ('r' after the iteration number) in an Ipopt log."""
    flags = "".join(r or "." for _, r in re.findall(r"^\s*(\d+)(r?)\s*[-+]?\d\.\d+e[-+]\d+", log_text, re.M))
    return [len(m) for m in re.findall("r+", flags)]


def test_the_callback_counts_the_phases_of_ipopts_own_log(tmp_path):
    # infeasible: the unit circle never reaches x + y = 3; Ipopt restores twice before it says so
    x = ca.SX.sym("x", 3)
    nlp = {"x": x, "f": ca.sumsqr(x), "g": ca.vertcat(x[0] ** 2 + x[1] ** 2 - 1, x[0] + x[1] - 3)}
    log = tmp_path / "ipopt.txt"
    cb = RestorationLimit(3, 2, 0, phases=100)
    opts = {"iteration_callback": cb, "ipopt.output_file": str(log), "ipopt.file_print_level": 5,
            "ipopt.print_level": 0, "print_time": False, "ipopt.sb": "yes"}
    S = ca.nlpsol("s", "ipopt", nlp, opts)
    S(x0=[0.1, -2.0, 0.0], lbg=0, ubg=0)
    runs = _restoration_runs(log.read_text())
    assert S.stats()["return_status"] == "Infeasible_Problem_Detected"
    assert len(runs) >= 2 and cb.phases_begun == len(runs) and not cb.stopped
    # the limit stops the solve as the second phase begins: after the first phase, before the end
    cb2 = RestorationLimit(3, 2, 0, phases=2)
    S2 = ca.nlpsol("s", "ipopt", nlp, {**opts, "iteration_callback": cb2})
    S2(x0=[0.1, -2.0, 0.0], lbg=0, ubg=0)
    assert cb2.stopped and cb2.phases_begun == 2
    assert S2.stats()["return_status"] == "User_Requested_Stop"
    assert S2.stats()["iter_count"] < S.stats()["iter_count"]


@pytest.fixture(scope="module")
def buildable():
    """The scale study's fast buildable problem of the hawkmoth and its level-2 grid starts."""
    from flapopt.design.wing_design import DesignSpec, WingDesignProblem
    from flapopt.design.wing_design_search import START_KINEMATICS, design_grid
    from flapopt.model.presets import preset_definition
    from flapopt.studies import scale_study as ss

    cfg = ss.settings(True)
    defn = preset_definition("hawkmoth-ch5")
    pb = WingDesignProblem(defn, ss.MATERIALS, spec=DesignSpec(), intervals=cfg["search_intervals"],
                           mesh_size=ss._mesh(defn, cfg["mesh_divisions"]), map_options=cfg["map_options"],
                           kernels="interpreted")
    pars = pb.parameters()
    starts = [pb.start(design=dv, parameters=pars, **START_KINEMATICS[1]) for dv in design_grid(pb, 2, pars)]
    return pb, pars, starts


def test_a_start_within_the_limits_is_solved_bit_for_bit_as_without(buildable):
    from flapopt.design.wing_design_search import START_GIVE_UP

    pb, pars, starts = buildable
    plain = pb.solve(starts[3], parameters=pars, max_iter=400, recheck=False)
    limited = pb.solve(starts[3], parameters=pars, max_iter=400, recheck=False, **START_GIVE_UP)
    assert plain.converged and limited.converged
    assert limited.stats["restoration_phases"] >= 1  # it did pass through a restoration phase
    assert limited.iterations == plain.iterations
    np.testing.assert_array_equal(limited.w, plain.w)
    assert limited.objective == plain.objective


def test_a_hopeless_start_ends_early_as_a_failed_result(buildable):
    from flapopt.design.wing_design_search import START_GIVE_UP

    pb, pars, starts = buildable
    plain = pb.solve(starts[0], parameters=pars, max_iter=400, recheck=False)
    limited = pb.solve(starts[0], parameters=pars, max_iter=400, recheck=False, **START_GIVE_UP)
    assert plain.status == "Infeasible_Problem_Detected"
    assert limited.status == STOPPED_STATUS and not limited.converged and not limited.success
    assert "restoration" in limited.stats["stopped"]
    assert limited.iterations < 0.7 * plain.iterations
    # the phase-length limit alone ends it too, through Ipopt's own max_resto_iter
    by_length = pb.solve(starts[0], parameters=pars, max_iter=400, recheck=False, max_restoration_iterations=1)
    assert by_length.status == STOPPED_STATUS and "more than 1 iterations" in by_length.stats["stopped"]


@pytest.mark.parametrize("bad", [0, -1, 1.5, True, "3"])
def test_bad_limits_are_refused(osc, bad):
    nlp, _ = osc
    with pytest.raises(InputError, match="max_restorations must be None or an integer >= 1"):
        nlp.solve(max_restorations=bad)
    with pytest.raises(InputError, match="max_restoration_iterations must be None or an integer >= 1"):
        nlp.solve(max_restoration_iterations=bad)


def test_limits_are_ipopt_only(osc):
    nlp, _ = osc
    with pytest.raises(InputError, match="Ipopt limits"):
        nlp.solve(solver="fatrop", max_restorations=3)


def test_the_search_finds_the_same_best_design_with_fewer_iterations(buildable):
    from flapopt.design.wing_design_search import START_KINEMATICS, search

    pb, _, _ = buildable
    opts = {"levels": 2, "kinematics": [START_KINEMATICS[1]], "refine": False, "n_times": 200}
    full = search(pb, give_up=None, **opts)
    quick = search(pb, **opts)
    assert full.best is not None and quick.best is not None
    assert quick.best.objective == full.best.objective
    np.testing.assert_array_equal(quick.best.w, full.best.w)
    its = [sum(c["result"].iterations for c in r.candidates) for r in (full, quick)]
    assert its[1] < 0.7 * its[0]
    assert any(c["status"] == STOPPED_STATUS for c in quick.candidates)
    with pytest.raises(InputError, match="give_up takes"):
        search(pb, give_up={"max_iter": 3}, **opts)


def test_sweeps_pass_the_limits_to_every_solve(osc, monkeypatch):
    from flapopt.ocp import sweep

    nlp, sol = osc
    seen = []
    solve = type(nlp).solve

    def spy(self, **kw):
        seen.append((kw.get("max_restorations"), kw.get("max_restoration_iterations")))
        return solve(self, **kw)

    monkeypatch.setattr(type(nlp), "solve", spy)
    plain = sweep(nlp, "amplitude", [0.5, 0.6, 0.7], start=sol)
    limited = sweep(nlp, "amplitude", [0.5, 0.6, 0.7], start=sol, give_up={"max_restorations": 6})
    assert seen[:3] == [(None, None)] * 3 and seen[3:] == [(6, None)] * 3
    assert [s.objective for s in limited] == [s.objective for s in plain]
    with pytest.raises(InputError, match="give_up takes"):
        sweep(nlp, "amplitude", [0.5], start=sol, give_up={"tol": 1})
