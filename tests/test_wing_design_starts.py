"""The co-design search's start boxes: the grid and random starts span the design box (a start on the soft side can
converge on the stiff side: the hawkmoth's best abstract optimum under the peak bound is reached only from there),
the abstract ω₁ knob's branch stays on the stiff side of 0.8 ω (as the hover global search)."""

import math

import pytest

from flapopt.design.wing_design import DesignSpec, WingDesignProblem
from flapopt.design.wing_design_search import STIFF_START_RATIO, design_grid, random_designs, start_box
from flapopt.model.presets import preset_definition


@pytest.fixture(scope="module")
def fruitfly_knob():
    return WingDesignProblem(preset_definition("fruitfly"), design="stiffness", spec=DesignSpec(), intervals=8,
                             mesh_size=2e-4, kernels="interpreted")


def test_starts_span_the_box_and_the_branch_keeps_to_the_stiff_side(fruitfly_knob):
    pb = fruitfly_knob
    v = pb.source.variables[0]
    omega = 2 * math.pi * pb.parameters()["frequency_hz"]
    assert start_box(pb) == {"natural_frequency": (v.lower, v.upper)}
    lo, hi = start_box(pb, branch=True)["natural_frequency"]
    assert v.lower < STIFF_START_RATIO * omega  # the box reaches into the unstable side ...
    assert lo == pytest.approx(STIFF_START_RATIO * omega, rel=1e-12) and hi == v.upper  # ... the branch does not
    grid = [d["natural_frequency"] for d in design_grid(pb, 4)]
    assert min(grid) < lo < max(grid) and all(v.lower <= g <= v.upper for g in grid)
    assert design_grid(pb, 1)[0]["natural_frequency"] == pytest.approx(math.sqrt(v.lower * v.upper), rel=1e-12)
    draws = [d["natural_frequency"] for d in random_designs(pb, 50, seed=1)]
    assert v.lower <= min(draws) and max(draws) <= v.upper and min(draws) < lo


def test_a_structural_box_is_the_design_box_for_every_start():
    pb = WingDesignProblem(preset_definition("hawkmoth-ch5"), "mylar+cfrp", spec=DesignSpec(), intervals=8,
                           mesh_size=8e-3, kernels="interpreted", map_options={"fit_tol": 5e-2, "max_nodes": 60})
    box = {v.name: (v.lower, v.upper) for v in pb.source.variables}
    assert start_box(pb) == box and start_box(pb, branch=True) == box
