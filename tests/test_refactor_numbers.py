"""Refactors keep the numbers: the optima of hover and phase transition on the OCP layer equal those of
the code before it (tests/data/reference_optima_pre_ocp.json, recorded at the commit it names).

Objectives to ≤ 1e-8 relative; parameters (in canonical form) to ≤ 1e-6 relative — at a minimum the
objective is quadratic in them, so Ipopt's 1e-10 tolerance leaves them ~1e-5 free along flat
directions. The old problems are reproduced exactly: the hover with its old amplitude bounds (π for
every angle), the phase transition with path constraints at the collocation points only
(``path_at_ends=False``; the new default also bounds the torque at t = 0, see docs/transcription.md).
"""

import json
import math
import pathlib

import pytest

from flapopt.design.hover import HoverProblem, HoverSpec, canonical_harmonic
from flapopt.design.hover_search import global_search
from flapopt.design.phase_transition import PhaseTransitionProblem, TransitionSpec

REF = json.loads((pathlib.Path(__file__).parent / "data" / "reference_optima_pre_ocp.json").read_text())
OLD_BOUNDS = {"amplitude_bound": math.pi, "deviation_bound": math.pi}
START = {"roll_amplitude": math.radians(60), "pitch_amplitude": math.radians(70), "pitch_phase": 1.6,
         "natural_frequency": 2 * math.pi * 84.6}
HOVER_CASES = {
    "harmonic_rms_elastic": ({}, {}),
    "harmonic_rms_rigid": ({"elastic": False}, {}),
    "harmonic_mean_positive": ({"objective": "mean_positive"}, {}),
    "harmonic_peak": ({"objective": "peak"}, {}),
    "fourier2_rms": ({"family": "fourier", "n_harmonics": 2}, {}),
    "harmonic_rms_N20_d2": ({}, {"intervals": 20, "degree": 2}),
}


def _same_parameters(new: dict, old: dict):
    a, b = canonical_harmonic(new), canonical_harmonic(old)
    assert set(a) == set(b)
    for k in a:
        assert a[k] == pytest.approx(b[k], rel=1e-6, abs=1e-7), k


@pytest.mark.parametrize("name", list(HOVER_CASES))
def test_hover_optima_are_unchanged(name):
    spec, grid = HOVER_CASES[name]
    hp = HoverProblem(spec=HoverSpec(**spec, **OLD_BOUNDS), **grid, ipopt_options={"ipopt.max_iter": 300})
    sol = hp.solve(hp.start(**START))
    ref = REF["hover"][name]
    assert sol.converged and ref["status"] == "Solve_Succeeded"
    assert sol.objective == pytest.approx(ref["objective"], rel=1e-8)
    _same_parameters(sol.variables, ref["parameters"])


def test_hover_with_fixed_natural_frequency_is_unchanged():
    hp = HoverProblem(spec=HoverSpec(**OLD_BOUNDS), ipopt_options={"ipopt.max_iter": 300})
    sol = hp.solve(hp.start(**START), natural_frequency=2 * math.pi * 120.0)
    ref = REF["hover"]["harmonic_rms_fixed_120hz"]
    assert sol.objective == pytest.approx(ref["objective"], rel=1e-8)
    _same_parameters(sol.variables, ref["parameters"])


def test_hover_script_optimum_is_unchanged_with_the_new_default_bounds():
    # problems/hover_power.py's best stable optimum, found again with today's defaults (|angles| ≤ 90°)
    hp = HoverProblem(ipopt_options={"ipopt.max_iter": 150})
    best = global_search(hp, starts=6, seed=0).best
    ref = REF["script_hover"]
    assert best.objective == pytest.approx(ref["objective"], rel=1e-8)
    P = canonical_harmonic(best.variables)
    assert math.degrees(P["roll_amplitude"]) == pytest.approx(ref["roll_amplitude_deg"], rel=1e-6)
    assert math.degrees(P["pitch_amplitude"]) == pytest.approx(ref["pitch_amplitude_deg"], rel=1e-6)
    assert P["natural_frequency"] / 2 / math.pi == pytest.approx(ref["natural_frequency_hz"], rel=1e-6)


@pytest.mark.parametrize("name,kind", [("yaw_rate_min_time", "yaw_rate"), ("phase_min_time", "phase"),
                                       ("phase_min_torque_1wb", "phase")])
def test_phase_transition_optima_are_unchanged(name, kind):
    ref = REF["phase_transition"][name]
    pt = PhaseTransitionProblem(TransitionSpec(kind=kind), path_at_ends=False)
    out = pt.solve(**ref["kwargs"])
    assert out["result"].converged
    assert out["result"].objective == pytest.approx(ref["objective"], rel=1e-8)
    assert out["T"] == pytest.approx(ref["T"], rel=1e-8)
    assert out["final_yaw_rate"] == pytest.approx(ref["final_yaw_rate"], rel=1e-6)
