"""The gallery (docs/gallery.md): problems outside flapping flight against closed-form optima.

The code blocks of the page are executed as written; each optimum is checked to ≤ 1e-6 relative
and the observed convergence order of the collocation is measured under grid refinement.
"""

import math
import pathlib
import re

import numpy as np
import pytest
from scipy.optimize import brentq

DOC = pathlib.Path(__file__).resolve().parents[1] / "docs" / "gallery.md"


@pytest.fixture(scope="module")
def gallery():
    ns: dict = {}
    for block in re.findall(r"```python\n(.*?)```", DOC.read_text(), re.S):
        exec(block, ns)  # noqa: S102 - the documentation's own examples
    return ns


def _errors(build, exact, grids, **kw):
    out = []
    for N in grids:
        sol = build().transcribe(intervals=N, **kw).solve()
        assert sol.success, sol.reasons
        out.append(abs(sol.objective - exact) / abs(exact))
    return np.array(out)


def _order(errors, grids):
    return np.log(errors[:-1] / errors[1:]) / np.log(np.asarray(grids[1:]) / np.asarray(grids[:-1]))


def test_declarations_fit_in_15_lines():
    text = DOC.read_text()
    for fn in re.findall(r"```python\n(def .*?)```", text, re.S):
        assert len(fn.strip().splitlines()) <= 15, fn.splitlines()[0]


def test_brachistochrone(gallery):
    phi = brentq(lambda p: (p - math.sin(p)) - 2.0 * (1 - math.cos(p)), 0.1, 2 * math.pi - 1e-9)
    T_star = phi * math.sqrt(5.0 / (1 - math.cos(phi)) / 9.80665)
    assert T_star == pytest.approx(1.8016, abs=5e-5)  # the dymos documentation's value
    grids = (4, 8, 16)
    for d, family, order in ((3, "radau", 5), (2, "radau", 3), (3, "legendre", 6)):
        e = _errors(gallery["brachistochrone"], T_star, grids, degree=d, family=family)
        assert e[-1] <= 1e-6 or d < 3
        assert _order(e, grids).min() == pytest.approx(order, abs=0.3)


def test_double_integrator_bang_bang(gallery):
    build = gallery["double_integrator"]
    sol = build(distance=2.0, u_max=0.5).transcribe(intervals=20).solve()
    assert sol.success
    assert sol.value("T") == pytest.approx(2 * math.sqrt(2.0 / 0.5), rel=1e-6)
    t, u = sol.sample("u")
    assert np.abs(u).max() <= 0.5 * (1 + 1e-7)
    sides = {(a["name"], a["side"]) for a in sol.active_bounds}
    assert ("u", "lower") in sides and ("u", "upper") in sides
    # with the switch off the grid (odd N) the error shrinks at least linearly in h
    grids = (5, 11, 23)
    e = _errors(lambda: build(), 2.0, grids)
    assert np.all(e > 0) and _order(e, grids).min() >= 1.0


def test_bryson_denham(gallery):
    l = 1 / 9
    J = 4 / (9 * l)
    # junctions at 3ℓ = 1/3 and 2/3 on the grid (N divisible by 3): the collocation is exact
    for N in (9, 18):
        sol = gallery["bryson_denham"](l).transcribe(intervals=N).solve()
        assert sol.success and sol.objective == pytest.approx(J, rel=1e-6)
        assert any(a["name"] == "x" and a["side"] == "upper" for a in sol.active_bounds)
    # junctions off the grid: the kink in u limits the order to about one (any degree)
    grids = (10, 20, 40, 80)
    e = _errors(lambda: gallery["bryson_denham"](l), J, grids)
    assert e[-1] < 1e-5 and math.log(e[0] / e[-1]) / math.log(8) >= 1.0


def test_lqr(gallery):
    grids = (4, 8, 16)
    for d, family, order in ((1, "radau", 1), (3, "radau", 5), (1, "legendre", 2), (2, "legendre", 4)):
        e = _errors(gallery["lqr"], math.tanh(1.0), grids, degree=d, family=family)
        assert _order(e, grids).min() == pytest.approx(order, abs=0.3)
    assert _errors(gallery["lqr"], math.tanh(1.0), (16,))[0] <= 1e-6


def test_farthest_reach_mayer_term(gallery):
    # the optimal x is cubic and u linear: degree-3 collocation is exact on any grid
    for N in (1, 3, 10):
        sol = gallery["farthest_reach"]().transcribe(intervals=N).solve()
        assert sol.success and sol.objective == pytest.approx(-1 / 6, rel=1e-6)
        t, x = sol.sample("x")
        np.testing.assert_allclose(x, t**2 / 2 - t**3 / 6, atol=1e-8)


def test_periodic_resonance(gallery):
    zeta, A = 0.05, 0.5
    J = 4 * math.pi * zeta**2 * A**2
    grids = (10, 20, 40)
    e = _errors(gallery["resonance"], J, grids)
    assert e[-1] <= 1e-6
    assert _order(e, grids).min() == pytest.approx(5.0, abs=0.6)
    sol = gallery["resonance"]().transcribe(intervals=40).solve()
    assert sol.value("k") == pytest.approx(1.0, rel=1e-6)
    assert sol.floquet_max_abs == pytest.approx(math.exp(-2 * math.pi * zeta), rel=1e-6)
    assert sol.stable and sol.periodic
