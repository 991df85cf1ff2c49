"""Plots from a results store (or from the row-shaped results of :mod:`flapopt.batch.trade`).

* :func:`plot_objective_vs` — objective (or any output) versus a sweep parameter: every
  successful start as a dot, the best start per value as a line, failures marked.
* :func:`plot_pareto` — two objectives against each other with the non-dominated front.
* :func:`plot_multistart` — distribution of the multi-start optima (per sweep value when
  ``group_by`` is given), which shows how many starts reach the best local optimum.

Every function takes a store path or a list of rows and returns the matplotlib ``Axes``; the axes are
labelled in words with units (``params.actuator_stiffness_N_per_m`` -> "actuator stiffness (N/m)",
:func:`flapopt.plotting.axis_label`), legends list only the series drawn, log axes keep their tick
labels apart (:func:`flapopt.plotting.log_axis`).
Nothing to plot (no rows) and a key or parameter that no row has are
:class:`~flapopt.errors.InputError`, raised before a figure is made.
"""

from __future__ import annotations

import math
from collections import defaultdict
from pathlib import Path

from flapopt.batch.trade import get_value, pareto_filter
from flapopt.errors import InputError
from flapopt.plotting import axis_label, label_axis, legend_if_any, log_axis

__all__ = ["plot_objective_vs", "plot_pareto", "plot_multistart", "check_key", "check_param"]


def _rows(source) -> list[dict]:
    if isinstance(source, str | Path):
        from flapopt.batch.store import ResultsStore

        with ResultsStore(source, readonly=True) as db:
            return db.rows(with_x=False)
    return list(source)


def _require_rows(rows: list[dict]) -> None:
    if not rows:
        raise InputError("nothing to plot: there are no cases")


def check_key(rows: list[dict], key: str) -> None:
    """Refuse a key that no row has.

    Parameters
    ----------
    rows : list of dict
        Store rows.
    key : str
        ``objective``, ``iterations``, ``solve_time_s``, ``start``, ``params.NAME``,
        ``outputs.NAME`` or a bare NAME (see :func:`flapopt.batch.trade.get_value`).

    Raises
    ------
    flapopt.errors.InputError
        Listing the keys the rows have.
    """
    known = {"objective", "iterations", "solve_time_s", "start"}
    for r in rows:
        known |= {f"params.{k}" for k in r.get("params") or {}} | {f"outputs.{k}" for k in r.get("outputs") or {}}
    group, dot, _ = key.partition(".")
    bare = not (dot and group in ("params", "outputs"))
    if key in known or (bare and (f"params.{key}" in known or f"outputs.{key}" in known)):
        return
    raise InputError(f"unknown key {key!r}; the cases have: {', '.join(sorted(known))}")


def check_param(rows: list[dict], param: str) -> None:
    """Refuse a parameter name that no row has (message lists those they have).

    Parameters
    ----------
    rows : list of dict
        Store rows.
    param : str
        A parameter name.

    Raises
    ------
    flapopt.errors.InputError
        If no row has ``param`` in its ``params``.
    """
    names = sorted({k for r in rows for k in (r.get("params") or {})})
    if param not in names:
        raise InputError(f"unknown parameter {param!r}; the cases have parameter(s): {', '.join(names) or '(none)'}")


def _axes(ax):
    if ax is None:
        import matplotlib.pyplot as plt

        _, ax = plt.subplots(figsize=(6.0, 4.0))
    return ax


def _autolog(ax, values) -> None:
    """Use a log axis when the values are positive and span more than two decades."""
    vals = [v for v in values if _num(v)]
    if vals and min(vals) > 0 and max(vals) / min(vals) > 100:
        log_axis(ax, "y")


def _num(v) -> bool:
    return isinstance(v, int | float) and not isinstance(v, bool) and math.isfinite(v)


def plot_objective_vs(source, param: str, *, key: str = "objective", ax=None):
    """Plot ``key`` against the sweep parameter ``param``.

    Parameters
    ----------
    source : str, pathlib.Path or list of dict
        A results store or rows.
    param : str
        The sweep parameter on the horizontal axis.
    key : str
        ``"objective"`` or ``"outputs.NAME"``.
    ax : matplotlib.axes.Axes, optional
        Where to draw.

    Returns
    -------
    matplotlib.axes.Axes

    Raises
    ------
    flapopt.errors.InputError
        If there are no rows, or a key or parameter is in none of them.
    """
    rows = _rows(source)
    _require_rows(rows)
    check_param(rows, param)
    check_key(rows, key)
    ax = _axes(ax)
    ok = [(get_value(r, f"params.{param}"), get_value(r, key)) for r in rows if r.get("success")]
    ok = [(p, v) for p, v in ok if _num(p) and _num(v)]
    bad = [get_value(r, f"params.{param}") for r in rows if not r.get("success")]
    bad = [p for p in bad if _num(p)]
    if ok:
        ax.plot([p for p, _ in ok], [v for _, v in ok], "o", ms=3, color="0.6", label="all starts")
        best: dict = {}
        for p, v in ok:
            best[p] = min(v, best.get(p, math.inf))
        xs = sorted(best)
        ax.plot(xs, [best[x] for x in xs], "-o", ms=4, color="C0", label="best start")
        _autolog(ax, [v for _, v in ok])
    if bad:
        lo = min((v for _, v in ok), default=0.0)
        ax.plot(bad, [lo] * len(bad), "x", color="C3", label=f"failed ({len(bad)})")
    label_axis(ax, param, key)
    legend_if_any(ax, loc="best", fontsize="small")
    ax.grid(True, alpha=0.3)
    return ax


def plot_pareto(source, x_key: str, y_key: str, *, sense: tuple[str, str] = ("min", "min"), ax=None):
    """Plot two objectives of the successful cases and their non-dominated front.

    Parameters
    ----------
    source : str, pathlib.Path or list of dict
        A results store or rows.
    x_key, y_key : str
        ``"objective"``, ``"outputs.NAME"`` or ``"params.NAME"``.
    sense : tuple of str
        ``"min"`` or ``"max"`` for each objective.
    ax : matplotlib.axes.Axes, optional
        Where to draw.

    Returns
    -------
    matplotlib.axes.Axes

    Raises
    ------
    flapopt.errors.InputError
        If there are no rows, or a key or parameter is in none of them.
    """
    rows = _rows(source)
    _require_rows(rows)
    check_key(rows, x_key)
    check_key(rows, y_key)
    ax = _axes(ax)
    pts = [(get_value(r, x_key), get_value(r, y_key)) for r in rows if r.get("success")]
    pts = [(x, y) for x, y in pts if _num(x) and _num(y)]
    front = pareto_filter(rows, x_key, y_key, sense=sense)
    if pts:
        ax.plot([x for x, _ in pts], [y for _, y in pts], "o", ms=3, color="0.6", label="solutions")
    if front:
        fx = [get_value(r, x_key) for r in front]
        fy = [get_value(r, y_key) for r in front]
        ax.step(fx, fy, "-", where="post", color="C1", alpha=0.6)
        ax.plot(fx, fy, "o", ms=5, color="C1", label=f"Pareto front ({len(front)})")
    label_axis(ax, x_key, y_key)
    legend_if_any(ax, loc="best", fontsize="small")
    ax.grid(True, alpha=0.3)
    return ax


def plot_multistart(source, *, group_by: str | None = None, key: str = "objective", bins: int = 30, ax=None):
    """Plot the distribution of the multi-start optima.

    Parameters
    ----------
    source : str, pathlib.Path or list of dict
        A results store or rows.
    group_by : str, optional
        A sweep parameter: draw one column of optima per value instead of a histogram.
    key : str
        ``"objective"`` or ``"outputs.NAME"``.
    bins : int
        Histogram bins (without ``group_by``).
    ax : matplotlib.axes.Axes, optional
        Where to draw.

    Returns
    -------
    matplotlib.axes.Axes

    Raises
    ------
    flapopt.errors.InputError
        If there are no rows, or a key or parameter is in none of them.
    """
    rows = _rows(source)
    _require_rows(rows)
    check_key(rows, key)
    if group_by is not None:
        check_param(rows, group_by)
    ax = _axes(ax)
    values = [(r, get_value(r, key)) for r in rows if r.get("success")]
    values = [(r, v) for r, v in values if _num(v)]
    failed = sum(not r.get("success") for r in rows)
    if group_by is None:
        ax.hist([v for _, v in values], bins=bins, color="C0", alpha=0.8)
        label_axis(ax, key, "starts")
        ax.set_title(f"{len(values)} successful starts, {failed} failed", fontsize="small")
    else:
        groups: dict = defaultdict(list)
        for r, v in values:
            groups[get_value(r, f"params.{group_by}")].append(v)
        labels = sorted(groups, key=lambda g: (not _num(g), g if _num(g) else str(g)))
        for i, g in enumerate(labels):
            vs = sorted(groups[g])
            jitter = [i + 0.25 * ((j % 7) - 3) / 3 for j in range(len(vs))]
            ax.plot(jitter, vs, "o", ms=3, alpha=0.7, color="C0")
            ax.plot([i - 0.3, i + 0.3], [vs[0], vs[0]], "-", color="C1")
        ax.set_xticks(range(len(labels)), [f"{g:.4g}" if _num(g) else str(g) for g in labels])
        _autolog(ax, [v for _, v in values])
        label_axis(ax, group_by, key)
        ax.set_title(f"multi-start optima per {axis_label(group_by)} (line: best); {failed} failed", fontsize="small")
    ax.grid(True, alpha=0.3)
    return ax
