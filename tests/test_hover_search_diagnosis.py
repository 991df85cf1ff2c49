"""When the global search finds no stable hover optimum it says why, from the solves' own statuses."""

from __future__ import annotations

import pytest

from flapopt.design.hover import HoverProblem
from flapopt.design.hover_search import global_search


@pytest.fixture(scope="module")
def hp():
    return HoverProblem()


def test_a_weight_no_wingbeat_can_lift_is_called_infeasible(hp):
    heavy = global_search(hp, starts=4, seed=0, parameters={"body_mass": 50 * 1.648e-3})
    assert heavy.best is None
    line = heavy.diagnosis()
    assert line.startswith("the lift constraint looks infeasible") and "\n" not in line


def test_a_found_optimum_needs_no_diagnosis(hp):
    assert global_search(hp, starts=3, seed=0).diagnosis() == ""
