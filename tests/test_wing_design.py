"""Co-design of the wing structure and the hover kinematics (flapopt.design.wing_design).

Independent computations: the design-variable model against WingModel of the same wing; the abstract
(stiffness-scaled) and rigid designs against HoverProblem, which shares none of the co-design's
declaration; the designed wing re-evaluated from its own definition file (fresh FE) and re-simulated in
the time domain with all its modes (CVODES).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from flapopt.design.hover import HoverProblem, HoverSpec
from flapopt.design.wing_design import DesignSpec, WingDesignProblem
from flapopt.errors import InputError
from flapopt.fem.wing_modes import elastic_wing, wing_insect
from flapopt.model.design_model import DesignWingModel
from flapopt.model.presets import preset_definition
from flapopt.model.wing_model import OUTPUTS, WingModel

KIN = {"roll_amplitude": math.radians(59.0), "pitch_amplitude": math.radians(68.0), "pitch_phase": 1.6}


@pytest.fixture(scope="module")
def hawkmoth():
    return preset_definition("hawkmoth-ch5")


def test_design_model_equals_wing_model_of_the_same_wing(hawkmoth, rng):
    """a_k and the inertia as inputs give WingModel's numbers for that wing, every output (2 FE modes)."""
    wing = elastic_wing(hawkmoth, n_modes=2)
    ref = WingModel(wing, hawkmoth.flier.coefficients)
    dm = DesignWingModel(wing.planform, 2, hawkmoth.flier.coefficients)
    m = wing.mass
    for _ in range(5):
        th, dth, ddth = rng.normal(size=3), 30 * rng.normal(size=3), 3e4 * rng.normal(size=3)
        q, dq = 1e-5 * rng.normal(size=2), 3e-3 * rng.normal(size=2)
        wn, zeta = wing.modes.natural_frequency * (1 + 0.1 * rng.random()), np.array([0.01, 0.03])
        a = ref.function(th, dth, ddth, q, dq, wn, zeta)
        b = dm.function(th, dth, ddth, q, dq, wn, zeta, wing.modes.a.ravel(), [m.I_xx, m.I_yy, m.I_xy, m.I_zz])
        for name, x, y in zip(OUTPUTS, a, b, strict=True):
            x, y = np.asarray(x, float), np.asarray(y, float)
            np.testing.assert_allclose(y, x, rtol=1e-12, atol=1e-13 * max(1.0, np.max(np.abs(x))), err_msg=name)


def test_stiffness_design_is_the_hover_problem(hawkmoth):
    """design='stiffness' (own FE mode, ω₁ free, fuselage + 2 wings = the flier's mass) with the deflection bound
    lifted is the seed's hover problem: HoverProblem on wing_insect(file) gives the same optimum."""
    pb = WingDesignProblem(hawkmoth, design="stiffness", spec=DesignSpec(n_modes=1, deflection_limit=10.0,
                                                                       peak_deflection_limit=10.0),
                           intervals=20)
    sol = pb.solve(pb.start(design={"natural_frequency": 2 * math.pi * 85.0}, **KIN), recheck=True)
    hp = HoverProblem(insect=wing_insect(hawkmoth, n_modes=1), intervals=20)
    ref = hp.solve(hp.start(natural_frequency=2 * math.pi * 85.0, **KIN))
    assert sol.success and ref.converged
    assert pb.power_rms_nlp(sol) == pytest.approx(hp.power_rms_nlp(ref), rel=1e-8)
    for k in ("roll_amplitude", "pitch_amplitude", "pitch_phase", "natural_frequency"):
        assert sol.variables[k] == pytest.approx(ref.variables[k], rel=1e-7), k
    assert pb.total_mass(sol) == pytest.approx(hawkmoth.flier.body_mass, rel=1e-12)
    assert sol.floquet_max_abs == pytest.approx(ref.floquet_max_abs, rel=1e-6)
    # the time-domain re-check of the stiffness-scaled definition (every modulus × κ): fresh FE, CVODES
    chk = sol.checks["as_built"]
    assert chk["passed"] and chk["natural_frequencies_hz_fe"][0] == pytest.approx(
        sol.variables["natural_frequency"] / 2 / math.pi, rel=1e-9)


def test_rigid_design_is_the_rigid_hover_problem(hawkmoth):
    pb = WingDesignProblem(hawkmoth, design="rigid", intervals=20)
    sol = pb.solve(pb.start(**KIN), recheck=True)
    hp = HoverProblem(insect=wing_insect(hawkmoth, rigid=True), spec=HoverSpec(elastic=False), intervals=20)
    ref = hp.solve(hp.start(**KIN))
    assert sol.success and pb.power_rms_nlp(sol) == pytest.approx(hp.power_rms_nlp(ref), rel=1e-8)


@pytest.mark.parametrize("kwargs, needle", [
    ({"materials": "balsa+steel"}, "material pair"),
    ({"materials": ("kapton-hn", "unobtainium")}, "strut material"),
    ({"design": "magic"}, "design"),
    ({"design": "stiffness", "materials": "mylar+cfrp"}, "design='structure'"),
    ({"box": {"membrane_youngs_modulus": (1e9, 2e9)}, "materials": "mylar+cfrp"}, "material"),
    ({"box": {"strut_diameter": (10e-6, 50e-6)}, "materials": "mylar+cfrp"}, "manufacturing minimum"),
    ({}, "materials"),  # the Table 5.1 membrane is an inline material, not a table row
])
def test_bad_problem_arguments_are_refused(hawkmoth, kwargs, needle):
    with pytest.raises(InputError, match=needle):
        WingDesignProblem(hawkmoth, intervals=4, **kwargs)


def test_a_flier_lighter_than_its_wings_is_refused(hawkmoth):
    import dataclasses

    light = dataclasses.replace(hawkmoth, flier=dataclasses.replace(hawkmoth.flier, body_mass=50e-6))
    with pytest.raises(InputError, match="body mass"):
        WingDesignProblem(light, design="rigid", intervals=4)


@pytest.mark.parametrize("field, value", [("n_modes", 0), ("n_modes", 7), ("strain_limit_factor", 1.5),
                                          ("deflection_limit", 0.0), ("objective", "energy"),
                                          ("amplitude_bound", 4.0), ("power_rtol", -1.0)])
def test_bad_spec_fields_are_refused(field, value):
    with pytest.raises(InputError, match=field):
        DesignSpec(**{field: value})


# ---------------------------------------------------------------------------------------------
# The co-design as built: two material pairs ranked, the best re-built from its own file
# ---------------------------------------------------------------------------------------------
BOX = {"membrane_thickness": (45e-6, 95e-6), "strut_diameter": (0.65e-3, 1.05e-3)}
"""A small design box (the search domain, not an answer) so that the maps build in about a second."""
H = 5e-3  # FE element size (m): coarse, the same for the map and the fresh-FE re-check
START = ({"roll_amplitude": math.radians(59.0), "pitch_amplitude": math.radians(68.0), "pitch_phase": 1.6},)


@pytest.fixture(scope="module")
def ranking(hawkmoth):
    """Kapton and Mylar on CFRP in the small box, ranked with ``deflection_bound="rms"`` passed explicitly: the RMS
    bound (0.15 R) these rankings were recorded with, not the default peak bound (0.1 R), under which no Kapton
    wing of this box is feasible."""
    from flapopt.design.wing_design_search import rank_materials

    return rank_materials(hawkmoth, ["kapton+cfrp", "mylar+cfrp"],
                          problem_options={"box": BOX, "intervals": 20, "mesh_size": H,
                                           # the RMS bound these rankings were recorded with: in this small box
                                           # no Kapton wing meets the default peak bound (0.1 R; infeasible)
                                           "spec": DesignSpec(deflection_bound="rms")},
                          levels=1, kinematics=START,
                          refine_factor=1.15)


def test_per_material_ranking_is_computed(ranking):
    """The ranking follows the computed, re-checked powers; each result is its own material's design."""
    assert [r.material for r in ranking] != [] and {r.material for r in ranking} == {"kapton+cfrp", "mylar+cfrp"}
    powers = [r.summary["power_rms_W"] for r in ranking if r.success]
    assert powers == sorted(powers) and len(powers) == 2
    for r in ranking:
        mem, strut = r.summary["membrane_material"], r.summary["strut_material"]
        assert (mem, strut) == tuple({"kapton+cfrp": ("kapton-hn", "cfrp-ud-t300"),
                                      "mylar+cfrp": ("mylar-pet", "cfrp-ud-t300")}[r.material])
        for k, (lo, hi) in BOX.items():
            assert lo * (1 - 1e-7) <= r.summary["design"][f"{k}_m"] <= hi * (1 + 1e-7)  # Ipopt relaxes bounds by 1e-8


def test_codesigned_wing_as_built_agrees_with_the_optimiser(ranking):
    """Re-built from its own definition (fresh FE on the map's mesh, both modes, the definition's mass) and
    re-simulated in the time domain (CVODES periodic steady state): P_RMS within 1 %, lift = weight within 1e-4,
    strains within the limits; the orbit is Floquet-stable in the collocation and in the time domain."""
    best = ranking[0]
    sol, s = best.best, best.summary
    chk = sol.checks["as_built"]
    assert best.success and sol.converged and sol.stable and chk["passed"]
    assert abs(chk["power_rms_W"] / chk["power_rms_nlp_W"] - 1.0) <= 0.01
    assert abs(chk["lift_to_weight"] - 1.0) <= 1e-4
    assert len(chk["natural_frequencies_hz_fe"]) == 2 == best.problem.n_modes
    np.testing.assert_allclose(chk["natural_frequencies_hz_fe"], chk["natural_frequencies_hz_nlp"], rtol=1e-3)
    assert chk["wing_mass_kg_definition"] == pytest.approx(chk["wing_mass_kg_nlp"], rel=1e-9)
    assert chk["floquet_max_abs_time_domain"] < 1.0 and sol.floquet_max_abs < 1.0  # stable in both
    # the body carries two designed wings: total mass = fuselage + 2 m_w, lift = that weight
    assert s["total_mass_kg"] == pytest.approx(s["fuselage_mass_kg"] + 2 * s["wing_mass_kg"], rel=1e-12)
    assert s["fuselage_mass_kg"] == pytest.approx(1.648e-3 - 2 * s["reference_wing_mass_kg"], rel=1e-9)
    for part, lim in s["strain_limit"].items():
        assert s["peak_strain"][part] <= lim * 1.01
    # Λ against the same wing made rigid: that wing's own time-domain power on the same kinematics
    assert s["compliance_ratio"] == pytest.approx(s["power_rms_rigid_W"] / s["power_rms_W"], rel=1e-12)


def test_strain_constraint_binds_when_the_limit_is_tightened(ranking):
    """Half of the optimum's strain utilisation: the strain constraint is active (reported), the peak strain
    sits on the tightened limit, and the power rises."""
    best = ranking[0]
    pb, sol = best.problem, best.best
    peaks = pb.peak_strain_nlp(sol)
    use = {k: peaks[k] / pb.strain_limits[k] for k in peaks}
    part = max(use, key=use.get)
    f = 0.5 * use[part]
    tight = pb.solve(warm=sol, parameters={**sol.parameters, "strain_limit_factor": f}, recheck=True)
    assert tight.success, tight.reasons
    names = {a["name"].split("[")[0] for a in tight.active_bounds}
    assert f"{part} strain <= limit" in names
    assert pb.peak_strain_nlp(tight)[part] == pytest.approx(f * pb.strain_limits[part], rel=1e-5)
    assert pb.power_rms_nlp(tight) > pb.power_rms_nlp(sol)
    s = summarise_of(pb, tight)
    assert any(b.startswith(f"{part} strain <= limit") for b in s["active_bounds"])


def summarise_of(problem, sol):
    from flapopt.design.wing_design import summarise

    return summarise(problem, sol, n_times=400)


def test_strain_pareto_front_is_monotone(ranking):
    """ε-constraint on the strain-limit factor: tighter limits give larger margins and never less power."""
    from flapopt.design.wing_design_search import strain_front

    best = ranking[0]
    rows = strain_front(best.problem, best.best, fractions=(1.0, 0.8, 0.6), recheck=False)
    assert [r["strain_limit_factor"] for r in rows] == sorted((r["strain_limit_factor"] for r in rows), reverse=True)
    ok = [r for r in rows if "power_rms_W" in r]
    assert len(ok) == 3
    for a, b in zip(ok, ok[1:], strict=False):
        assert b["strain_margin"] > a["strain_margin"] and b["power_rms_W"] >= a["power_rms_W"] * (1 - 1e-9)


def test_the_designed_wing_file_round_trips(ranking, tmp_path, capsys):
    """Written back as a definition file, the designed wing is read by `flapopt wing show` (the same ω₁ and
    mass), `flapopt wingbeat --wing` at the optimal kinematics gives the optimiser's power and lift = weight,
    and `flapopt hover --wing` accepts it (JSON keys of problems/hover_power.py, exit 0)."""
    import json

    from flapopt.cli import main
    from flapopt.model.wing_file import load_wing_definition, write_wing_definition

    best = ranking[0]
    pb, sol, s = best.problem, best.best, best.summary
    path = write_wing_definition(pb.definition_at(sol), tmp_path / "designed.toml")
    defn = load_wing_definition(path)
    assert defn.membrane.material_ref == "kapton-hn" or defn.membrane.material_ref == "mylar-pet"
    assert defn.flier.body_mass == pytest.approx(s["total_mass_kg"], rel=1e-12)
    mm = f"{H * 1e3:g}"
    assert main(["wing", "show", str(path), "--json", "--modes", "2", "--mesh-size-mm", mm]) == 0
    shown = json.loads(capsys.readouterr().out)
    assert shown["natural_frequencies_hz"][0] == pytest.approx(s["natural_frequencies_hz"][0], rel=1e-9)
    assert shown["mass_kg"] == pytest.approx(s["wing_mass_kg"], rel=1e-12)
    kin = [x for k in ("roll_amplitude_deg", "pitch_amplitude_deg", "pitch_phase_rad", "deviation_amplitude_deg",
                       "deviation_phase_rad") for x in ("--" + k.replace("_", "-"), repr(s[k]))]
    assert main(["wingbeat", "--wing", str(path), "--modes", "2", "--mesh-size-mm", mm, "--json", *kin]) == 0
    wb = json.loads(capsys.readouterr().out)
    assert wb["power_rms_W"] == pytest.approx(s["power_rms_W"], rel=1e-9)
    assert abs(wb["lift_to_weight"] - 1.0) <= 1e-4
    assert main(["hover", "--wing", str(path), "--modes", "2", "--mesh-size-mm", mm, "--intervals", "20",
                 "--starts", "2", "--json", "--out", str(tmp_path / "hover")]) == 0
    hv = json.loads(capsys.readouterr().out)
    from test_cli_hover import HOVER_POWER_KEYS

    assert HOVER_POWER_KEYS <= set(hv) and hv["success"]
    assert hv["wing_mass_kg"] == pytest.approx(s["wing_mass_kg"], rel=1e-12)


def test_the_deflection_bound_admits_the_seeds_own_optimum():
    """DEFLECTION_LIMIT (the RMS option's mass-weighted RMS deflection / span) lies above the seed's Table 5.2
    optimum, with a margin under 25 % (docs/conventions.md): with ``deflection_bound="rms"`` the co-design may deform
    as much as the seed's wing, not more."""
    from flapopt.design.wing_design import DEFLECTION_LIMIT

    hp = HoverProblem(intervals=20)
    sol = hp.solve(hp.start(natural_frequency=2 * math.pi * 85.0, **KIN))
    assert sol.converged and sol.stable and 80 < sol.variables["natural_frequency"] / 2 / math.pi < 86
    _, q = sol.sample("q")
    w = hp.insect.wing
    delta = float(np.max(np.abs(q))) / math.sqrt(w.mass.mass) / w.planform.span
    assert 1.0 < DEFLECTION_LIMIT / delta < 1.25


# ---------------------------------------------------------------------------------------------
# problems/wing_design.py: one-line errors and the batch factory
# ---------------------------------------------------------------------------------------------
SCRIPT = __import__("pathlib").Path(__file__).resolve().parents[1] / "problems" / "wing_design.py"


@pytest.mark.parametrize("args, needle", [
    (["--levels", "0"], "--levels"),
    (["--materials", "balsa+steel"], "--materials"),
    (["--modes", "9"], "--modes"),
    (["--intervals", "1"], "--intervals"),
    (["--mesh-size-mm", "nan"], "--mesh-size-mm"),
    (["--deflection-limit", "0"], "deflection_limit"),
    (["--strain-limit-factor", "2"], "strain_limit_factor"),
    (["--wing", "missing.toml"], "--wing"),
    (["--deflection-bound", "both"], "--deflection-bound"),
    (["--peak-deflection-limit-over-span", "0"], "--peak-deflection-limit-over-span"),
    (["--confirm", "-1"], "--confirm"),
])
def test_script_bad_input_is_one_line_exit_2(args, needle, tmp_path):
    import subprocess
    import sys

    p = subprocess.run([sys.executable, str(SCRIPT), "--out", str(tmp_path / "out"), *args], capture_output=True,
                       text=True, cwd=tmp_path, timeout=120)
    assert p.returncode == 2, p.stderr
    line, = p.stderr.strip().splitlines()
    assert needle in line and "Traceback" not in p.stderr
    assert not (tmp_path / "out").exists()


def test_batch_factory_solves_a_case():
    import importlib.util

    spec = importlib.util.spec_from_file_location("wing_design_script", SCRIPT)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    prob = mod.build_problem(materials="mylar+cfrp", intervals=20, mesh_size_mm=H * 1e3,
                             box={k: list(v) for k, v in BOX.items()})
    assert set(prob.parameter_info) == set(prob.parameters)
    sol = prob.solve({"strain_limit_factor": 0.9}, start=0, seed=1)
    assert sol.converged and sol.parameters["strain_limit_factor"] == 0.9
    with pytest.raises(ValueError, match="unknown"):
        prob.solve({"mass": 1.0})


def test_the_scripts_default_deflection_bound_is_the_specs_peak_bound():
    """problems/wing_design.py bounds the peak deflection by default, as DesignSpec; the RMS option of before writes
    its own folder (-rms) so that neither overwrites the other."""
    import importlib.util

    spec = importlib.util.spec_from_file_location("wing_design_script_bound", SCRIPT)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    assert mod.DEFLECTION_BOUND == DesignSpec().deflection_bound == "peak"
    defn = preset_definition("hawkmoth-ch5")
    default, rms = mod.parse_args([]), mod.parse_args(["--deflection-bound", "rms"])
    assert default.deflection_bound == "peak" and rms.deflection_bound == "rms"
    assert mod.default_out(defn, default) == "results/wing_design"
    assert mod.default_out(defn, rms) == "results/wing_design-rms"


def test_ranking_with_workers_is_the_serial_ranking(hawkmoth, ranking):
    """Two workers: the caches warmed in parallel (:func:`warm_caches`, tested on an empty cache below) and the
    as-built re-checks run in parallel; every number and verdict is the serial ranking's."""
    from flapopt.design.wing_design_search import rank_materials

    par = rank_materials(hawkmoth, ["kapton+cfrp", "mylar+cfrp"],
                         problem_options={"box": BOX, "intervals": 20, "mesh_size": H,
                                          "spec": DesignSpec(deflection_bound="rms")},
                         levels=1, kinematics=START, refine_factor=1.15, workers=2)
    assert [r.material for r in par] == [r.material for r in ranking]
    for a, b in zip(ranking, par, strict=True):
        assert a.success == b.success and a.summary == b.summary
        assert a.best.objective == b.best.objective and a.best.checks == b.best.checks
        assert a.best.warnings == b.best.warnings
        assert [c["objective"] for c in a.candidates] == [c["objective"] for c in b.candidates]


def test_warm_caches_leave_nothing_to_build(hawkmoth, tmp_path, monkeypatch):
    """After :func:`warm_caches` with two workers, building the problems here runs no FE and no C compiler."""
    import flapopt.fem.design_map as dmap
    import flapopt.ocp.kernels as kernels
    from flapopt.design.wing_design_search import warm_caches

    monkeypatch.setenv("FLAPOPT_CACHE", str(tmp_path))
    opts = [{"materials": m, "box": BOX, "intervals": 8, "mesh_size": H} for m in ("kapton+cfrp", "mylar+cfrp")]
    warm_caches(hawkmoth, opts, workers=2)
    assert len(list((tmp_path / "design_maps").glob("*.npz"))) == 2  # one map per material, built by the workers

    def fail(*a, **k):
        raise AssertionError("built again")

    monkeypatch.setattr(dmap, "_build", fail)
    monkeypatch.setattr(kernels.subprocess, "run", fail)
    monkeypatch.setattr(kernels.subprocess, "Popen", fail)
    for o in opts:
        assert WingDesignProblem(hawkmoth, **o).nlp.kernels.mode == "compiled"


def test_the_compact_design_map_keeps_the_optima(hawkmoth, monkeypatch):
    """Refactors keep the numbers: the co-design with the design map's polynomial as a compact call (the default)
    reaches the optimum it reached with the series inlined into the SX graph term by term, from the same start."""
    from conftest import casadi_has_call_nodes

    from flapopt.fem import design_map

    def solve():
        pb = WingDesignProblem(hawkmoth, "kapton+cfrp", box=BOX, intervals=20, mesh_size=H,
                               spec=DesignSpec(deflection_bound="rms"))
        pars = pb.parameters()
        design = {"membrane_thickness": 60e-6, "strut_diameter": 0.8e-3}
        return pb, pb.solve(pb.start(design=design, parameters=pars, **START[0]), parameters=pars, recheck=False)

    pb, compact = solve()
    calls = pb.source.map.function.n_instructions()  # the call, not the series
    series = design_map._polynomial
    monkeypatch.setattr(design_map, "_polynomial", lambda *a, **k: series(*a, **{**k, "inline": True}))
    pb, inline = solve()
    assert pb.source.map.function.n_instructions() > 10 * calls or not casadi_has_call_nodes()
    assert compact.converged and inline.converged
    assert compact.objective == pytest.approx(inline.objective, rel=1e-8)
    for k in ("membrane_thickness", "strut_diameter", "frequency_hz"):
        assert compact.variables.get(k, compact.parameters.get(k)) == pytest.approx(
            inline.variables.get(k, inline.parameters.get(k)), rel=1e-6), k
