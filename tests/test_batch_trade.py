"""Design-trade helpers (continuation, epsilon-constraint Pareto front), plots and the Python API."""

from __future__ import annotations

import importlib.util
import math

import batch_problems as bp  # tests/ is on sys.path under pytest
import matplotlib
import pytest

from flapopt.batch import ResultsStore, load_results, trade
from flapopt.errors import InputError
from flapopt.plotting import batch as plots


@pytest.fixture(autouse=True)
def _agg_backend():
    matplotlib.use("Agg")


def test_continuation_follows_one_branch_where_cold_starts_jump():
    problem = bp.tilted_double_well()
    values = [-0.3, -0.2, -0.1, 0.0, 0.1, 0.2, 0.3]
    rows = trade.continuation_sweep(problem, "c", values, anchor=-0.3, anchor_starts=5)
    assert [r["params"]["c"] for r in rows] == values
    assert all(r["success"] for r in rows)
    # the anchor picks the global minimum near x = +1; continuation stays on that branch
    assert all(r["x"][0] > 0.8 for r in rows)
    assert rows[0]["warm_from"] is None and rows[1]["warm_from"] == -0.3 and rows[-1]["warm_from"] == 0.2
    assert [r["step"] for r in rows] == list(range(7))
    # ... although at c = +0.3 that branch is only a local minimum: cold starts find the other one
    cold = [problem.solve({"c": 0.3}, start=s, seed=s, max_iter=None, warm_start=None) for s in range(8)]
    assert min(c["objective"] for c in cold) < rows[-1]["objective"] - 0.1
    # warm starts need fewer iterations than a cold start from the same seed
    assert sum(r["iterations"] for r in rows[1:]) < sum(c["iterations"] for c in cold[:6])


def test_continuation_marches_both_ways_from_an_interior_anchor():
    rows = trade.continuation_sweep(bp.tilted_double_well(), "c", [0.2, -0.2, 0.0, 0.1, -0.1], anchor=0.0)
    assert [r["params"]["c"] for r in rows] == [-0.2, -0.1, 0.0, 0.1, 0.2]
    assert {r["params"]["c"]: r["warm_from"] for r in rows} == {0.0: None, 0.1: 0.0, 0.2: 0.1, -0.1: 0.0,
                                                                -0.2: -0.1}
    with pytest.raises(InputError, match="unknown parameter"):
        trade.continuation_sweep(bp.tilted_double_well(), "k", [1.0])


def test_epsilon_constraint_front_matches_the_analytic_one():
    eps = [0.1, 0.4, 0.8, 1.2, 1.6]
    rows = trade.pareto_front(bp.circle_tradeoff(), "eps", eps, f2_key="f2")
    assert [r["eps"] for r in rows] == sorted(eps, reverse=True)  # loosest first
    for r in rows:
        t = math.sqrt(r["eps"] / 2)
        assert r["success"] and r["pareto"]
        assert r["f1"] == pytest.approx(2 * (1 - t) ** 2, abs=1e-6)
        assert r["f2"] == pytest.approx(r["eps"], abs=1e-6)
    assert all(r["warm_started"] for r in rows[1:])


def test_pareto_filter_drops_dominated_and_failed_points():
    rows = [{"success": True, "objective": o, "outputs": {"p": p}} for o, p in [(1, 5), (2, 3), (3, 4), (4, 1)]]
    rows.append({"success": False, "objective": 0.0, "outputs": {"p": 0.0}})
    front = trade.pareto_filter(rows, "objective", "outputs.p")
    assert [r["objective"] for r in front] == [1, 2, 4]
    front = trade.pareto_filter(rows, "objective", "p", sense=("min", "max"))
    assert [r["objective"] for r in front] == [1]


@pytest.fixture()
def store(tmp_path):
    path = tmp_path / "plots.sqlite"
    with ResultsStore(path) as db:
        i = 0
        for a in (1.0, 2.0, 3.0):
            for start in range(4):
                ok = not (a == 3.0 and start == 3)
                obj = (a + 0.5 * (start % 2)) if ok else None
                inserted = db.insert({"case_hash": f"c{i}", "inputs": {"params": {"a": a}}, "params": {"a": a},
                                      "start": start, "seed": start, "status": "ok" if ok else "error",
                                      "success": ok, "objective": obj, "outputs": {"p": 10 - obj if ok else None},
                                      "x": [a, start]})
                assert inserted
                i += 1
        assert not db.insert({"case_hash": "c0", "inputs": {}, "params": {}, "status": "dup", "success": True})
        assert db.count() == 12
    return path


def test_plots_from_a_store(store, tmp_path):
    ax = plots.plot_objective_vs(store, "a")
    best = ax.lines[1]
    assert list(best.get_xdata()) == [1.0, 2.0, 3.0] and list(best.get_ydata()) == [1.0, 2.0, 3.0]
    assert "failed (1)" in [t.get_text() for t in ax.get_legend().get_texts()]
    ax.figure.savefig(tmp_path / "obj.png")
    ax = plots.plot_pareto(store, "objective", "outputs.p", sense=("min", "max"))
    assert len(ax.lines[-1].get_xdata()) == 1  # p = 10 - objective: the lowest objective dominates
    ax = plots.plot_multistart(store, group_by="a")
    assert [t.get_text() for t in ax.get_xticklabels()] == ["1", "2", "3"]
    ax = plots.plot_multistart(store)
    assert "11 successful starts, 1 failed" in ax.get_title()
    assert (tmp_path / "obj.png").stat().st_size > 1000


def test_results_api_rows(store):
    rows = load_results(store, as_frame=False)
    assert len(rows) == 12 and rows[0]["case"] == "c0" and rows[0]["x"] == [1.0, 0]
    assert [r["status"] for r in load_results(store, as_frame=False, status="error")] == ["error"]
    if importlib.util.find_spec("pandas") is None:
        assert isinstance(load_results(store), list)
        with pytest.raises(ImportError, match="pandas"):
            load_results(store, as_frame=True)
    else:  # pragma: no cover - pandas not installed in CI
        frame = load_results(store)
        assert len(frame) == 12 and "params.a" in frame.columns
