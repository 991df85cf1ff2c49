"""The co-design search's start box: the abstract ω₁ knob starts on the stiff side of 0.8 ω (as its branch and the
hover global search), a structural box is the design box itself."""

import math

import pytest

from flapopt.design.wing_design import DesignSpec, WingDesignProblem
from flapopt.design.wing_design_search import STIFF_START_RATIO, design_grid, random_designs, start_box
from flapopt.model.presets import preset_definition


@pytest.fixture(scope="module")
def fruitfly_knob():
    return WingDesignProblem(preset_definition("fruitfly"), design="stiffness", spec=DesignSpec(), intervals=8,
                             mesh_size=2e-4, kernels="interpreted")


def test_natural_frequency_starts_are_stiffer_than_the_unstable_side(fruitfly_knob):
    pb = fruitfly_knob
    v = pb.source.variables[0]
    omega = 2 * math.pi * pb.parameters()["frequency_hz"]
    lo, hi = start_box(pb)["natural_frequency"]
    assert v.lower < STIFF_START_RATIO * omega  # the box itself reaches into the unstable side ...
    assert lo == pytest.approx(STIFF_START_RATIO * omega, rel=1e-12) and hi == v.upper  # ... the starts do not
    for levels in (1, 4):
        for d in design_grid(pb, levels):
            assert lo <= d["natural_frequency"] <= hi
    draws = [d["natural_frequency"] for d in random_designs(pb, 50, seed=1)]
    assert min(draws) >= lo and max(draws) <= hi
    # the grid is the log-centre of the start box: one level is its geometric mean
    assert design_grid(pb, 1)[0]["natural_frequency"] == pytest.approx(math.sqrt(lo * hi), rel=1e-12)


def test_a_structural_box_is_the_design_box():
    pb = WingDesignProblem(preset_definition("hawkmoth-ch5"), "mylar+cfrp", spec=DesignSpec(), intervals=8,
                           mesh_size=8e-3, kernels="interpreted", map_options={"fit_tol": 5e-2, "max_nodes": 60})
    box = start_box(pb)
    assert box == {v.name: (v.lower, v.upper) for v in pb.source.variables}
