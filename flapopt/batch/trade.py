"""Design-trade helpers: continuation sweeps and epsilon-constraint Pareto fronts.

Both run in this process, one solve after the other, because each solve is warm-started
from the previous one; use a batch spec (parallel, cold starts) for independent cases
and these helpers when the solutions must stay on one branch.

Each helper returns *row-shaped* dicts (``params``, ``status``, ``success``,
``objective``, ``x``, ``outputs``, ``iterations``, ...) like the rows of a results store,
so :mod:`flapopt.plotting.batch` draws them the same way.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

from flapopt.batch.problem import build_problem, normalise_result, resolve_reference
from flapopt.errors import InputError
from flapopt.ocp.continuation import continuation

__all__ = ["continuation_sweep", "pareto_front", "pareto_filter", "get_value"]


def _problem(problem, fixed):
    if isinstance(problem, str):
        return build_problem(resolve_reference(problem), dict(fixed or {}))
    if fixed:
        raise InputError("fixed settings are only used with a problem reference; got a built problem")
    return problem


def _solve(problem, params: dict, *, start: int, seed: int, max_iter, warm: dict | None) -> dict:
    try:
        raw = problem.solve(dict(params), start=start, seed=seed, max_iter=max_iter, warm_start=warm)
        res = normalise_result(raw)
    except Exception as exc:  # noqa: BLE001 - a failed step is recorded, the sweep goes on
        return {"params": dict(params), "status": "error", "success": False, "objective": None, "x": [],
                "outputs": {}, "iterations": None, "solve_time_s": None, "start": start, "seed": seed,
                "error": f"{type(exc).__name__}: {exc}", "warm_started": warm is not None}
    extra = res.pop("extra")
    return {**extra, **res, "params": dict(params), "start": start, "seed": seed, "error": None,
            "warm_started": warm is not None}


def _warm(row: dict):
    """The warm start handed to the next solve: the previous Solution itself when the problem returned
    one, else the previous result dict with its extra keys."""
    if row.get("result") is not None:
        return row["result"]
    return {k: v for k, v in row.items() if k not in ("params", "warm_started", "error")}


def get_value(row: dict, key: str):
    """Read ``objective``, ``params.NAME``, ``outputs.NAME`` or a bare NAME from a row.

    Parameters
    ----------
    row : dict
        A store row or a row-shaped trade result.
    key : str
        What to read; a bare name is looked up in ``params`` first, then ``outputs``.

    Returns
    -------
    object or None
    """
    if key in ("objective", "iterations", "solve_time_s", "start"):
        return row.get(key)
    group, dot, name = key.partition(".")
    if dot and group in ("params", "outputs"):
        return (row.get(group) or {}).get(name)
    if key in (row.get("params") or {}):
        return row["params"][key]
    return (row.get("outputs") or {}).get(key)


def continuation_sweep(problem, param: str, values: Sequence[float], *, fixed: dict | None = None,
                       params: dict | None = None, anchor: float | None = None, anchor_starts: int = 1,
                       seed: int = 0, max_iter: int | None = None, refine: int = 3) -> list[dict]:
    """Sweep one parameter with warm starts, following one solution branch.

    The sweep starts at ``anchor`` (solved cold, best of ``anchor_starts`` starts), marches
    up through the larger values, each solve warm-started from its neighbour, then goes
    back to the anchor solution and marches down.  A step that fails is retried from the
    last good solution through up to ``refine`` bisections of the step.

    Parameters
    ----------
    problem : object or str
        A built problem (see ``docs/batch.md``) or a problem reference.
    param : str
        The swept parameter.
    values : sequence of float
        Values of ``param`` (any order; duplicates are dropped).
    fixed : dict, optional
        Factory settings when ``problem`` is a reference.
    params : dict, optional
        Other solve parameters, held constant.
    anchor : float, optional
        Value where the branch is picked (default: the first of ``values``).
    anchor_starts : int
        Cold starts at the anchor; the lowest successful objective is followed.
    seed : int
        Base seed of the anchor starts.
    max_iter : int, optional
        Iteration limit of each solve.
    refine : int
        Maximum number of step bisections after a failed step.

    Returns
    -------
    list of dict
        One row per requested value, sorted by value, with ``step`` (solve order) and
        ``warm_from`` (the value the warm start came from; None at the anchor).
        Intermediate bisection solves are not returned.
    """
    problem = _problem(problem, fixed)
    if param not in problem.parameters:
        raise InputError(f"param: unknown parameter {param!r}; known: {', '.join(sorted(problem.parameters))}")
    vals = {float(v) for v in values}  # the values and the anchor are checked by continuation()
    base = dict(params or {})
    order = []

    def step(v, warm):
        if warm is None:  # the anchor: best of anchor_starts cold starts
            best = None
            for s in range(max(1, anchor_starts)):
                row = _solve(problem, {**base, param: v}, start=s, seed=seed + s, max_iter=max_iter, warm=None)
                if best is None or (row["success"] and (not best["success"] or row["objective"] < best["objective"])):
                    best = row
            row = best
        else:
            row = _solve(problem, {**base, param: v}, start=warm["start"], seed=warm["seed"], max_iter=max_iter,
                         warm=_warm(warm))
            row["warm_from"] = warm["params"][param]
        order.append(row)
        return row

    rows = continuation(step, vals, anchor=anchor, refine=refine)
    requested = [r for r in order if r["params"][param] in vals]  # solve order, bisection steps left out
    out = []
    for _, row in rows:
        row.setdefault("warm_from", None)
        row["step"] = next(i for i, r in enumerate(requested) if r is row)
        out.append(row)
    return out


def pareto_filter(rows: Sequence[dict], x_key: str, y_key: str, *,
                  sense: tuple[str, str] = ("min", "min")) -> list[dict]:
    """Return the non-dominated successful rows, sorted by ``x_key``.

    Parameters
    ----------
    rows : sequence of dict
        Store rows or trade results.
    x_key, y_key : str
        The two objectives (see :func:`get_value`).
    sense : tuple of str
        ``"min"`` or ``"max"`` for each objective.

    Returns
    -------
    list of dict
    """
    sign = []
    for s in sense:
        if s not in ("min", "max"):
            raise InputError(f"sense must be 'min' or 'max', got {s!r}")
        sign.append(1.0 if s == "min" else -1.0)
    pts = []
    for r in rows:
        x, y = get_value(r, x_key), get_value(r, y_key)
        if r.get("success") and _finite(x) and _finite(y):
            pts.append((sign[0] * float(x), sign[1] * float(y), r))
    pts.sort(key=lambda p: (p[0], p[1]))
    front, best_y = [], math.inf
    for _x, y, r in pts:
        if y < best_y:
            front.append(r)
            best_y = y
    return front


def _finite(v) -> bool:
    return isinstance(v, int | float) and not isinstance(v, bool) and math.isfinite(v)


def pareto_front(problem, eps_param: str, eps_values: Sequence[float], *, f2_key: str, sense: str = "le",
                 fixed: dict | None = None, params: dict | None = None, start: int = 0, seed: int = 0,
                 max_iter: int | None = None, warm: bool = True) -> list[dict]:
    """Trace a two-objective Pareto front by the epsilon-constraint method.

    The problem minimises its objective ``f1`` subject to a constraint on a second
    quantity ``f2`` whose bound is the problem parameter ``eps_param``: ``f2 <= eps``
    (``sense="le"``, e.g. RMS power) or ``f2 >= eps`` (``sense="ge"``, e.g. lift
    margin).  ``f2`` must be reported in ``outputs[f2_key]``.  The bounds are solved from
    the loosest to the tightest, each warm-started from the previous one.

    Parameters
    ----------
    problem : object or str
        A built problem or a problem reference.
    eps_param : str
        The problem parameter holding the bound.
    eps_values : sequence of float
        The bounds to solve.
    f2_key : str
        Name of the second objective in ``outputs``.
    sense : {"le", "ge"}
        Direction of the constraint.
    fixed, params : dict, optional
        Factory settings (with a reference) and other solve parameters.
    start, seed : int
        Start and seed of the first (loosest) solve.
    max_iter : int, optional
        Iteration limit.
    warm : bool
        Warm-start along the front (else every point starts cold).

    Returns
    -------
    list of dict
        One row per bound in solve order, with ``eps``, ``f1``, ``f2`` and ``pareto``
        (True for the non-dominated successful points).
    """
    if sense not in ("le", "ge"):
        raise InputError(f"sense must be 'le' or 'ge', got {sense!r}")
    problem = _problem(problem, fixed)
    if eps_param not in problem.parameters:
        raise InputError(f"eps_param: unknown parameter {eps_param!r}; known: {', '.join(sorted(problem.parameters))}")
    order = sorted({float(e) for e in eps_values}, reverse=(sense == "le"))
    if not order:
        raise InputError("eps_values: pareto_front needs at least one bound")
    base = dict(params or {})
    rows = []

    def step(eps, prev):
        row = _solve(problem, {**base, eps_param: eps}, start=start, seed=seed, max_iter=max_iter,
                     warm=_warm(prev) if (warm and prev is not None) else None)
        row.update(eps=eps, f1=row["objective"], f2=(row["outputs"] or {}).get(f2_key))
        if row["success"] and row["f2"] is None:
            raise InputError(f"f2_key: the problem's outputs have no {f2_key!r}; got "
                             f"{', '.join(row['outputs']) or 'none'}")
        rows.append(row)
        return row

    continuation(step, order, anchor=order[0], refine=0)  # loosest first, each warm from the last success
    front = {id(r) for r in pareto_filter(rows, "objective", f"outputs.{f2_key}",
                                          sense=("min", "min" if sense == "le" else "max"))}
    for r in rows:
        r["pareto"] = id(r) in front
    return rows
