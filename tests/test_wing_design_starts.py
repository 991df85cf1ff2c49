"""The co-design search's start boxes: the grid and random starts span the design box (a start on the soft side can
converge on the stiff side: the hawkmoth's best abstract optimum under the peak bound is reached only from there),
the abstract ω₁ knob's branch stays on the stiff side of 0.8 ω (as the hover global search); ``min_frequency_ratio``
leaves out the start designs below a multiple of the wingbeat frequency, judged against the designs' own ω₁."""

import math

import pytest

from flapopt.design.wing_design import DesignSpec, WingDesignProblem
from flapopt.design.wing_design_search import (
    START_KINEMATICS,
    STIFF_START_RATIO,
    design_grid,
    random_designs,
    search,
    start_box,
    stiff_designs,
)
from flapopt.errors import InputError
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


def test_stiff_designs_keep_the_designs_above_the_ratio_and_never_none(fruitfly_knob):
    """The knob's design value is its ω₁ (rad/s), so the kept set is known without the design map."""
    pb = fruitfly_knob
    omega = 2 * math.pi * pb.parameters()["frequency_hz"]
    grid = design_grid(pb, 6)
    w1 = [d["natural_frequency"] for d in grid]
    for ratio in (0.5, 1.0, 2.0):
        assert stiff_designs(pb, grid, ratio) == [i for i, w in enumerate(w1) if w >= ratio * omega]
    assert 0 < len(stiff_designs(pb, grid, 1.0)) < len(grid)  # the test box straddles the resonance
    assert stiff_designs(pb, grid, None) == list(range(len(grid)))
    assert stiff_designs(pb, grid, 1e9) == [max(range(len(grid)), key=w1.__getitem__)]  # the stiffest still runs
    for bad in (-1.0, math.inf, math.nan, True, "1"):
        with pytest.raises(InputError, match="min_frequency_ratio must be"):
            stiff_designs(pb, grid, bad)
    rigid = WingDesignProblem(preset_definition("fruitfly"), design="rigid", intervals=8)
    with pytest.raises(InputError, match="elastic modes"):
        stiff_designs(rigid, [{}], 1.0)


def test_search_runs_only_the_stiff_starts_and_counts_the_others(fruitfly_knob):
    pb = fruitfly_knob
    omega = 2 * math.pi * pb.parameters()["frequency_hz"]
    kin = START_KINEMATICS[:1]
    res = search(pb, levels=2, kinematics=kin, refine=False, n_times=200, branch_points=2, min_frequency_ratio=1.0)
    grid = design_grid(pb, 2)
    below = [d for d in grid if d["natural_frequency"] < omega]
    assert below and res.starts_skipped == len(below) * len(kin)
    grid_starts = res.candidates[:res.starts_planned]  # the branch's points follow the grid starts
    assert res.starts_planned == (len(grid) - len(below)) * len(kin) == len(grid_starts)
    assert all(c["start_design"]["natural_frequency"] >= omega for c in grid_starts)
