"""Continuation and ε-constraint (Pareto) fronts: the one implementation every layer uses.

:func:`continuation` follows one solution branch through a list of values of anything — a fixed
parameter, a fixed variable, a bound — given a ``step(value, warm)`` that solves at one value,
warm-started from the previous result. It knows nothing about what is solved, so the
collocation problems (:func:`sweep`, :func:`epsilon_constraint`) and the batch protocol
(:mod:`flapopt.batch.trade`) share it.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

import numpy as np

from flapopt.errors import InputError
from flapopt.ocp.restoration import give_up_limits

HOW = ("parameter", "fix", "upper", "lower", "abs")


def succeeded(result) -> bool:
    """``result.success`` or ``result["success"]``."""
    if isinstance(result, dict):
        return bool(result.get("success"))
    return bool(getattr(result, "success", False))


def continuation(step: Callable, values: Sequence[float], *, anchor: float | None = None, start=None,
                 refine: int = 3, ok: Callable = succeeded,
                 max_failures: int | None = None) -> list[tuple[float, object]]:
    """Solve at every value, marching outwards from ``anchor`` with warm starts.

    Parameters
    ----------
    step : callable
        ``step(value, warm) -> result``; ``warm`` is the previous accepted result (``start`` at
        the anchor, which may be None).
    values : sequence of float
        Any order; duplicates dropped.
    anchor : float, optional
        Where the branch starts (default: the value nearest to... the first of ``values``).
    start : object, optional
        Warm start of the anchor solve (e.g. an optimum found elsewhere).
    refine : int
        A failed step is retried from the last accepted result through up to ``refine``
        bisections of the step; the intermediate results are not returned.
    ok : callable
        ``ok(result) -> bool``: whether a result is accepted as the next warm start.
    max_failures : int, optional
        Stop marching in a direction after this many consecutive failed values (the branch has
        ended); the values not attempted are left out of the result.

    Returns
    -------
    list of (value, result), sorted by value.
    """
    vals = sorted({float(v) for v in values})
    if not vals:
        raise InputError("continuation needs at least one value")
    anchor = float(values[0] if anchor is None else anchor)
    if anchor not in vals:
        raise InputError(f"anchor {anchor!r} is not one of the values")
    out = {anchor: step(anchor, start)}
    first = out[anchor] if ok(out[anchor]) else start
    i0 = vals.index(anchor)
    for branch in (vals[i0 + 1:], vals[:i0][::-1]):
        prev_v, prev = anchor, first
        fails = 0 if ok(out[anchor]) else 1
        for v in branch:
            if max_failures is not None and fails >= max_failures:
                break
            res = _step(step, prev_v, prev, v, refine, ok)
            out[v] = res
            if ok(res):
                prev_v, prev, fails = v, res, 0
            else:
                fails += 1
    return [(v, out[v]) for v in vals if v in out]


def _step(step, v0, r0, v1, refine, ok):
    res = step(v1, r0)
    if ok(res) or refine <= 0 or r0 is None:
        return res
    mid = 0.5 * (v0 + v1)
    half = _step(step, v0, r0, mid, refine - 1, ok)
    if not ok(half):
        return res
    return _step(step, mid, half, v1, refine - 1, ok)


def _changes(nlp, name: str, how: str, value: float) -> dict:
    o = nlp.ocp
    dcl = o.declared(name)
    if how == "parameter":
        if dcl.kind != "parameter":
            raise InputError(f"{name!r} is a {dcl.kind}, not a parameter")
        return {"parameters": {name: value}}
    if dcl.kind == "parameter":
        raise InputError(f"{name!r} is a parameter: use how='parameter'")
    lo, hi = float(dcl.lower[0]), float(dcl.upper[0])
    if how == "fix":
        return {"fix": {name: value}}
    if how == "upper":
        return {"bounds": {name: (lo, min(hi, value))}}
    if how == "lower":
        return {"bounds": {name: (max(lo, value), hi)}}
    return {"bounds": {name: (max(lo, -value) if lo < 0 else lo, min(hi, value))}}  # abs: |·| <= value


def sweep(nlp, name: str, values: Sequence[float], *, start, how: str | None = None, anchor: float | None = None,
          parameters: dict | None = None, refine: int = 3, max_iter: int | None = None,
          on_solution: Callable | None = None, ok: Callable = succeeded, max_failures: int | None = None,
          give_up: dict | None = None) -> list:
    """Re-solve along ``values`` of a parameter (its value) or a variable (fixed, or bounded).

    Parameters
    ----------
    nlp : Collocation
    name : str
        A parameter (``how="parameter"``, the default for parameters) or a static variable
        (``how="fix"``, the default for variables; or ``"upper"``, ``"lower"``, ``"abs"``:
        the variable's bound set to the value, |·| ≤ value for ``"abs"``).
    values : sequence of float
    start : Solution
        The solution the branch starts from (warm start of the anchor).
    anchor : float, optional
        Default: the value nearest to ``start``'s own value of ``name``.
    parameters : dict, optional
        Other parameter values held for the whole sweep.
    on_solution : callable, optional
        ``on_solution(solution)`` after each solve (e.g. to add checks before acceptance).
    ok, max_failures
        As in :func:`continuation` (default: a solution is followed if it is a success).
    give_up : dict, optional
        ``max_restorations`` / ``max_restoration_iterations`` of every solve (:meth:`Collocation.solve
        <flapopt.ocp.Collocation.solve>`): a branch that runs into an infeasible region fails fast.

    Returns
    -------
    list of Solution, sorted by value (``solution.sweep_value`` holds the value).
    """
    o = nlp.ocp
    dcl = o.declared(name)
    how = how or ("parameter" if dcl.kind == "parameter" else "fix")
    if how not in HOW:
        raise InputError(f"how must be one of {', '.join(HOW)}, got {how!r}")
    vals = np.asarray(values, float)
    if vals.size == 0 or not np.all(np.isfinite(vals)):
        raise InputError("sweep values must be finite numbers")
    if anchor is None:
        here = start.parameters.get(name) if dcl.kind == "parameter" else start.variables.get(name)
        here = vals[0] if here is None else here
        anchor = float(vals[np.argmin(np.abs(vals - np.asarray(here, float)))])
    base = dict(parameters or {})
    limits = give_up_limits(give_up)

    def step(v, warm):
        ch = _changes(nlp, name, how, v)
        pars = {**base, **ch.pop("parameters", {})}
        if getattr(warm, "nlp", None) is nlp and warm.lam_x is not None:  # a solution of this NLP: primal–dual
            sol = nlp.solve(parameters=pars or None, warm=warm, max_iter=max_iter, **ch, **limits)
        else:  # a start vector, a solution of another grid, or nothing
            sol = nlp.solve(parameters=pars or None, guess=warm, max_iter=max_iter, **ch, **limits)
        sol.record_sweep_value(v)
        if on_solution is not None:
            on_solution(sol)
        return sol

    return [s for _, s in continuation(step, vals, anchor=anchor, start=start, refine=refine, ok=ok,
                                       max_failures=max_failures)]


def epsilon_constraint(nlp, name: str, bounds: Sequence[float], *, start, sense: str = "abs",
                       parameters: dict | None = None, max_iter: int | None = None,
                       on_solution: Callable | None = None, give_up: dict | None = None) -> list:
    """Pareto front of (objective, ``name``) by the ε-constraint method.

    ``name`` (a static variable, or a parameter that bounds a constraint of the problem) is
    limited by each ε in turn — |·| ≤ ε (``"abs"``), · ≤ ε (``"upper"``), · ≥ ε (``"lower"``),
    or set to ε (parameters) — from the loosest to the tightest, each solve warm-started from
    the previous one, the first from ``start``.

    ``give_up`` as in :func:`sweep`.

    Returns
    -------
    list of Solution in solve order (loosest first), each with ``sweep_value`` = ε.
    """
    dcl = nlp.ocp.declared(name)
    how = "parameter" if dcl.kind == "parameter" else sense
    eps = sorted({float(e) for e in bounds}, reverse=(sense != "lower"))
    if not eps:
        raise InputError("epsilon_constraint needs at least one bound")
    sols = sweep(nlp, name, eps, start=start, how=how, anchor=eps[0], parameters=parameters, refine=0,
                 max_iter=max_iter, on_solution=on_solution, give_up=give_up)
    order = {e: i for i, e in enumerate(eps)}
    return sorted(sols, key=lambda s: order[s.sweep_value])
