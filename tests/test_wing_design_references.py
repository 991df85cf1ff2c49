"""The three rigid references of a co-designed wing and the reproducible co-design search
(flapopt.design.wing_design_search.references, search(confirm=...), search_report).

Independent computations: the same-mass rigid reference against HoverProblem on the rigid wing of the designed
definition (shares none of the co-design's declaration); the frozen-kinematics reference against a time-domain
evaluation of the rigid wing on the designed kinematics; the ordering from a feasibility argument (the designed
kinematics lift the same weight with the rigid wing, so they are a feasible point of the same-mass problem).
"""

from __future__ import annotations

import math

import pytest

from flapopt.design.wing_design import DesignSpec, WingDesignProblem
from flapopt.design.wing_design_search import (
    REFERENCES,
    SAME_DESIGN_RTOL,
    START_KINEMATICS,
    _at_best,
    references,
    same_design,
    search,
    search_report,
)
from flapopt.model.presets import preset_definition

BOX = {"membrane_thickness": (45e-6, 95e-6), "strut_diameter": (0.65e-3, 1.05e-3)}
"""The small box of tests/test_wing_design.py (a search domain, not an answer): the map builds in about a second."""
H = 5e-3
START = ({"roll_amplitude": math.radians(59.0), "pitch_amplitude": math.radians(68.0), "pitch_phase": 1.6},)


@pytest.fixture(scope="module")
def hawkmoth():
    return preset_definition("hawkmoth-ch5")


@pytest.fixture(scope="module")
def problem(hawkmoth):
    """Mylar on CFRP in the small box with ``deflection_bound="rms"`` passed explicitly (the RMS bound, 0.15 R, the
    references and the search were recorded with; the default is the peak bound)."""
    return WingDesignProblem(hawkmoth, "mylar+cfrp", box=BOX, intervals=20, mesh_size=H,
                             spec=DesignSpec(deflection_bound="rms"))


@pytest.fixture(scope="module")
def design(problem):
    return search(problem, levels=1, kinematics=START, refine=False, n_times=400)


@pytest.fixture(scope="module")
def refs(hawkmoth, design):
    rigid = search(WingDesignProblem(hawkmoth, design="rigid", intervals=20), levels=1, kinematics=START, n_times=400)
    return references(design, rigid, kinematics=START, n_times=400)


def test_three_named_references_with_their_compliance_ratios(design, refs, hawkmoth):
    """Three entries, each named and described, Λ = P_RMS,reference / P_RMS of the design (as built); the masses are
    the reference definition's and the designed wing's."""
    assert design.success and tuple(refs) == REFERENCES
    p = design.summary["power_rms_W"]
    for name, r in refs.items():
        assert r["name"] == name and r["description"] and r["success"]
        assert r["compliance_ratio"] == pytest.approx(r["power_rms_W"] / p, rel=1e-12)
    m_design = design.summary["wing_mass_kg"]
    assert refs["reference_rigid"]["wing_mass_kg"] == pytest.approx(hawkmoth.mass_properties().mass, rel=1e-12)
    assert refs["same_mass_rigid"]["wing_mass_kg"] == pytest.approx(m_design, rel=1e-12)
    assert refs["frozen_rigid"]["wing_mass_kg"] == pytest.approx(m_design, rel=1e-12)
    assert refs["frozen_rigid"]["compliance_ratio"] == pytest.approx(design.summary["compliance_ratio"], rel=1e-12)


def test_frozen_kinematics_are_feasible_so_reoptimised_is_no_worse(design, refs):
    """The designed kinematics lift the same weight with the rigid twin (re-simulated: lift = weight to the
    re-check's 1e-4), so they are a feasible point of the same-mass rigid problem: its optimum needs no more power
    (the NLP's values, one grid)."""
    frozen, same = refs["frozen_rigid"], refs["same_mass_rigid"]
    assert abs(frozen["lift_to_weight"] - 1.0) <= design.problem.spec.lift_atol
    assert frozen["intervals"] == same["intervals"] == design.problem.nlp.N
    assert same["power_rms_nlp_W"] <= frozen["power_rms_nlp_W"] * (1 + 1e-9)
    assert same["power_rms_W"] <= frozen["power_rms_W"] * (1 + 1e-3)  # time domain: the 1 % re-check scale


def test_frozen_reference_against_a_time_domain_rigid_wing(design, refs):
    """The frozen reference's power is that of the designed definition's rigid wing simulated on the designed
    kinematics (evaluate_wingbeat of a Wing without modes)."""
    from flapopt.analysis.wingbeat import evaluate_wingbeat
    from flapopt.model.wing import Wing

    pb, sol = design.problem, design.best
    defn = pb.definition_at(sol)
    wb = evaluate_wingbeat(Wing(defn.planform, defn.mass_properties(), None, defn.name), pb.kinematics_of(sol),
                           defn.flier.coefficients, body_mass=design.summary["total_mass_kg"], n_times=400)
    assert refs["frozen_rigid"]["power_rms_W"] == pytest.approx(wb.summary["power_rms_W"], rel=1e-6)


def test_same_mass_reference_is_the_rigid_hover_problem_of_that_wing(design, refs):
    """HoverProblem on the rigid wing of the designed definition (its flier: the fuselage + two designed wings)
    gives the same-mass reference's optimum."""
    from flapopt.design.hover import HoverProblem, HoverSpec
    from flapopt.fem.wing_modes import wing_insect

    defn = design.problem.definition_at(design.best)
    hp = HoverProblem(insect=wing_insect(defn, rigid=True), spec=HoverSpec(elastic=False), intervals=20)
    ref = hp.solve(hp.start(**START[0]))
    assert ref.converged and hp.insect.body_mass == pytest.approx(design.summary["total_mass_kg"], rel=1e-12)
    assert refs["same_mass_rigid"]["power_rms_nlp_W"] == pytest.approx(hp.power_rms_nlp(ref), rel=1e-6)


# ---------------------------------------------------------------------------------------------
# The search: stopped when its best is confirmed, the same best design from two seeds
# ---------------------------------------------------------------------------------------------
KIN2 = START_KINEMATICS[1:3]


@pytest.fixture(scope="module")
def seeded(problem):
    return {seed: search(problem, levels=2, kinematics=KIN2, confirm=2, seed=seed, refine=False, n_times=400)
            for seed in (0, 1)}


def test_two_seeds_find_the_same_best_design(seeded):
    """Different random design starts (seeds 0 and 1), the same best design to SAME_DESIGN_RTOL."""
    a, b = (search_report(seeded[s]) for s in (0, 1))
    starts = [[c["start_design"] for c in seeded[s].candidates] for s in (0, 1)]
    assert starts[0][0] != starts[1][0]  # the seeds do start elsewhere
    da, db = a["best_designs"][0], b["best_designs"][0]
    rec = [{"power_rms_nlp_W": d["power_rms_nlp_W"], "design": {k[:-2]: v for k, v in d["design"].items()
                                                               if k.endswith("_m")}} for d in (da, db)]
    assert same_design(rec[0], rec[1], SAME_DESIGN_RTOL)
    for rep in (a, b):
        assert rep["starts_at_best"] >= 2 and rep["starts_run"] <= rep["starts_planned"] == 2 ** 2 * len(KIN2)


def test_the_search_stops_at_the_first_confirmation(seeded):
    """The stopping rule: the run prefix confirms the best (confirm starts at it) and the prefix one start shorter
    does not (or is shorter than one start per start kinematics); the convergence curve is the running best."""
    for res in seeded.values():
        cands = res.candidates
        assert _at_best(cands) >= res.confirm
        assert len(cands) - 1 < len(KIN2) or _at_best(cands[:-1]) < res.confirm
        curve = search_report(res)["best_power_by_start"]
        assert len(curve) == len(cands)
        finite = [x for x in curve if x == x]
        assert finite == sorted(finite, reverse=True)
        best = min(c["power_rms_nlp_W"] for c in cands if c["stable"])
        assert finite[-1] == pytest.approx(best, rel=SAME_DESIGN_RTOL["power"])


def test_mass_curves_in_parallel_are_the_sequential_curve(design):
    """Both directions of the mass curve from the anchor, run in two workers, give the sequential continuation's
    rows (each direction warm-starts from the same anchor solve)."""
    from flapopt.design.wing_design_search import mass_curve, mass_curves

    pb, sol = design.coarse_problem, design.coarse
    seq = mass_curve(pb, sol, points=4)
    par = mass_curves({"m": (pb, sol)}, workers=2, points=4)["m"]
    assert [r["membrane_thickness_m"] for r in par] == [r["membrane_thickness_m"] for r in seq]
    for a, b in zip(par, seq, strict=True):
        assert a["converged"] == b["converged"] and a["stable"] == b["stable"]
        if a["converged"]:
            assert a["power_rms_W"] == pytest.approx(b["power_rms_W"], rel=1e-12)
            assert a["design"] == pytest.approx(b["design"], rel=1e-12)


def test_the_refinement_solves_with_interpreted_kernels_unless_the_problem_names_its_own(hawkmoth, design):
    """Each refined box is a new NLP solved one to three times: no C compile for it (the default); a problem that
    names its kernels keeps them."""
    from flapopt.design.wing_design_search import _refine

    assert design.best is not None
    pars = dict(design.best.parameters)
    sol, prob, n = _refine(design.problem, design.best, pars, 1.3, 400, None)
    assert n >= 1 and prob is not design.problem and prob.nlp.mode == "interpreted"
    d0, d1 = design.problem.design_of(design.best), prob.design_of(sol)
    f = 1.3 ** n  # each refinement moves at most one box half-width
    assert sol.converged and all(d0[k] / f <= d1[k] <= d0[k] * f for k in d0)
    own = WingDesignProblem(hawkmoth, "mylar+cfrp", box=BOX, intervals=20, mesh_size=H,
                            spec=DesignSpec(deflection_bound="rms"), kernels="expanded")
    _, prob2, _ = _refine(own, design.best, pars, 1.3, 400, None)
    assert prob2.nlp.mode == "expanded"


def test_a_mass_curve_point_is_solved_within_its_iteration_limit(design, monkeypatch):
    """Every point's solve is held to MASS_CURVE_MAX_ITER: with a limit of 2 the points away from the anchor cannot
    converge (a warm start at another thickness needs more), with the default they do."""
    import flapopt.design.wing_design_search as wds

    pb, sol = design.coarse_problem, design.coarse
    full = wds.mass_curve(pb, sol, points=4)
    monkeypatch.setattr(wds, "MASS_CURVE_MAX_ITER", 2)
    held = wds.mass_curve(pb, sol, points=4)
    assert sum(r["converged"] for r in held) < sum(r["converged"] for r in full)
