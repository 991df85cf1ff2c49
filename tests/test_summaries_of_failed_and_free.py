"""Summaries work for every solve a script may meet: a non-converged passive-pitch solve and the hover problem's
free family (angles as controls: numbers from the collocated trajectory, said so)."""

from __future__ import annotations

import dataclasses
import math

import pytest

from flapopt.design.hover import HoverProblem, HoverSpec, summarise
from flapopt.design.passive_pitch import PassivePitchProblem, PassivePitchSpec, wing_with_axis_offset
from flapopt.design.passive_pitch import summarise as summarise_pitch
from flapopt.model.presets import hawkmoth_ch5

B = 11.62e-3  # m: the Ch. 4 pitch axis on the root leading edge (x_s = b)


def test_a_failed_passive_pitch_solve_is_summarised():
    moth = hawkmoth_ch5()
    moth = dataclasses.replace(moth, wing=wing_with_axis_offset(moth.wing, B))
    pp = PassivePitchProblem(moth, PassivePitchSpec(elastic=False, stability_margin=None),
                             ipopt_options={"ipopt.max_iter": 5})
    w0 = pp.start(roll_amplitude=-math.radians(50), pitch_amplitude=math.radians(65), pitch_phase=1.6)
    sol = pp.solve(w0, fix={"hinge_stiffness": 1e-2}, recheck=False)
    assert not sol.converged
    s = summarise_pitch(pp, sol)
    assert s["success"] is False and s["status"] == sol.status
    assert s["roll_amplitude_deg"] >= 0


def test_the_free_family_is_summarised_from_its_collocated_trajectory():
    hp = HoverProblem(spec=HoverSpec(family="free", elastic=False), intervals=20)
    sol = hp.solve(hp.start(roll_amplitude=math.radians(60), pitch_amplitude=math.radians(60), pitch_phase=1.6))
    s = summarise(hp, sol)
    assert s["numbers_from"].startswith("collocation")
    assert s["power_rms_W"] == pytest.approx(hp.power_rms_nlp(sol), rel=1e-3)
    assert s["lift_to_weight"] == pytest.approx(1.0, abs=1e-6) if sol.converged else True
