"""Hover trade curves: P_RMS versus ω₁ (Fig. 5.6), versus a fixed parameter, and ε-constraint fronts.

Each is one call of :mod:`flapopt.ocp.continuation` (warm-started, primal and dual, from the
optimum outwards, so the curve stays on that optimum's branch) followed by a row per solution
for figures and JSON.
"""

from __future__ import annotations

import math

import numpy as np

from flapopt.design.hover import HoverProblem, canonical_harmonic, summarise
from flapopt.errors import InputError
from flapopt.ocp import Solution, epsilon_constraint, sweep
from flapopt.progress import phase, progress

SWEEPABLE = ("body_mass", "frequency_hz", "damping_ratio")


def _row(problem: HoverProblem, sol: Solution, key: str, value: float) -> dict:
    row = {key: float(value), "success": sol.success, "converged": sol.converged, "stable": sol.stable,
           "objective": sol.objective, "iterations": sol.iterations,
           "solve_s": sol.timings.get("solve_s", float("nan")), "status": sol.status}
    if sol.converged:
        row["power_rms_W"] = problem.power_rms_nlp(sol)
        row["floquet_max_abs"] = sol.floquet_max_abs
        if "natural_frequency" in sol.variables:
            row["natural_frequency_hz"] = sol.variables["natural_frequency"] / 2 / math.pi
        row["parameters"] = canonical_harmonic(sol.variables)
        row["active_bounds"] = [f"{a['name']} ({a['side']})" for a in sol.active_bounds]
    return row


def sweep_natural_frequency(problem: HoverProblem, base: Solution, grid_hz, *, reoptimise: bool = True,
                            with_summary: bool = False, workers: int | None = None) -> list[dict]:
    """P_RMS and Λ versus ω₁ (Fig. 5.6).

    ``reoptimise=False``: kinematics held at ``base``, the collocated periodic wingbeat evaluated at
    each ω₁ (:meth:`flapopt.ocp.Collocation.evaluate`); ``reoptimise=True``: kinematics re-optimised
    with ω₁ fixed at each grid value, by continuation from the optimum outwards in both directions.
    Λ comes from the NLP's quadrature (rigid and elastic power on the same kinematics), or with
    ``with_summary=True`` from the time-domain re-evaluation. The re-optimised sweep's two directions
    run side by side in forked processes when ``workers`` (default
    :func:`flapopt.ocp.parallel.default_workers`) is more than 1; the rows do not depend on it.

    Returns
    -------
    list of dicts sorted by ω₁: ``natural_frequency_hz``, ``power_rms_W``, ``compliance_ratio``,
    ``floquet_max_abs``, ``success``, ``solve_s`` (and ``objective``, ``iterations`` when re-optimised).
    """
    from flapopt.ocp.parallel import default_workers

    workers = default_workers() if workers is None else max(1, int(workers))
    grid = np.sort(np.asarray(grid_hz, float))
    rows = []
    if not reoptimise:  # the collocated periodic wingbeat of base's kinematics at each ω₁ (no optimisation)
        for f1 in progress(grid, "ω₁ sweep, kinematics fixed", unit="point"):
            w = problem.nlp.guess_with(base, {"natural_frequency": 2 * math.pi * f1}, base.parameters)
            ev = problem.nlp.evaluate(w, parameters=base.parameters)
            rows.append({"natural_frequency_hz": float(f1), "power_rms_W": problem.power_rms_nlp(ev),
                         "compliance_ratio": problem.compliance_ratio_nlp(ev), "floquet_max_abs": ev.floquet_max_abs,
                         "success": ev.stable, "solve_s": 0.0})
        return rows
    if "natural_frequency" not in problem.variable_names:
        raise InputError("sweep_natural_frequency needs an elastic wing with ω₁ optimised")
    lo, hi = (b / 2 / math.pi for b in (problem.ocp.declared("natural_frequency").lower[0],
                                        problem.ocp.declared("natural_frequency").upper[0]))
    if grid.min() < lo * (1 - 1e-9) or grid.max() > hi * (1 + 1e-9):
        raise InputError(f"grid_hz must lie within the natural-frequency bounds [{lo:g}, {hi:g}] Hz")
    grid = np.clip(grid, lo, hi)
    vals = 2 * math.pi * grid
    here = base.variables["natural_frequency"]
    anchor = float(vals[np.argmin(np.abs(vals - here))])  # as ocp.sweep picks it

    def branch(values) -> list[dict]:
        # the curve follows the optimum's branch through unstable stretches too (a figure, not a design)
        sols = sweep(problem.nlp, "natural_frequency", values, start=base, how="fix", anchor=anchor,
                     parameters=base.parameters, ok=lambda r: r.converged)
        rows = []
        for sol in sols:
            row = _row(problem, sol, "natural_frequency_hz", sol.sweep_value / 2 / math.pi)
            if sol.converged:
                row["compliance_ratio"] = summarise(problem, sol, n_times=400)["compliance_ratio"] \
                    if with_summary else problem.compliance_ratio_nlp(sol)
            rows.append(row)
        return rows

    # the continuation marches outwards from the anchor, each direction from the anchor's solution: the two
    # directions are independent, so the lower one runs in a forked process beside the upper one (the same
    # solves from the same warm starts as one continuation; workers=1 runs both here)
    below, above = vals[vals <= anchor], vals[vals >= anchor]
    with phase(f"ω₁ sweep, re-optimised ({grid.size} points)"):
        if workers > 1 and below.size > 1 and above.size > 1:
            job = _Forked(lambda: branch(below))
            up = branch(above)
            down = job.result()
        else:
            down, up = [], branch(vals)
    return down[:-1] + up if down else up


class _Forked:
    """``fn()`` in a forked process (its picklable result by ``result()``); here without ``fork``.

    The same pattern as :mod:`flapopt.studies.runner` (which this layer may not import)."""

    def __init__(self, fn):
        import multiprocessing as mp

        self.fn, self.proc = fn, None
        if "fork" in mp.get_all_start_methods():
            ctx = mp.get_context("fork")
            self.recv, send = ctx.Pipe(duplex=False)
            self.proc = ctx.Process(target=self._child, args=(send,), daemon=True)
            self.proc.start()
            send.close()

    def _child(self, conn) -> None:
        import signal

        signal.signal(signal.SIGINT, signal.SIG_IGN)
        try:
            conn.send(("ok", self.fn()))
        except BaseException as exc:  # noqa: BLE001 - re-raised in the parent
            conn.send(("error", f"{type(exc).__name__}: {exc}"))

    def result(self):
        if self.proc is None:
            return self.fn()
        try:
            msg = self.recv.recv()
        except EOFError:
            msg = ("error", f"the sweep's worker process ended without a result (exit code {self.proc.exitcode})")
        finally:
            self.proc.join()
            self.recv.close()
        if msg[0] != "ok":
            raise RuntimeError(msg[1])
        return msg[1]


def sweep_parameter(problem: HoverProblem, base: Solution, name: str, values) -> list[dict]:
    """Re-optimise along a fixed parameter (``"frequency_hz"``, ``"body_mass"`` or ``"damping_ratio"``)."""
    if name not in SWEEPABLE:
        raise InputError(f"name must be one of {', '.join(SWEEPABLE)}, got {name!r}")
    others = {k: v for k, v in base.parameters.items() if k != name}
    with phase(f"{name} sweep"):
        sols = sweep(problem.nlp, name, values, start=base, how="parameter", parameters=others)
    return [_row(problem, s, name, s.sweep_value) for s in sols]


def pareto_bound(problem: HoverProblem, base: Solution, name: str, bounds) -> list[dict]:
    """Pareto front of (objective, |name|) by the ε-constraint method: |name| ≤ ε for each ε, tightening
    from the unconstrained optimum ``base``. Rows have ``epsilon``, ``value`` and the row fields."""
    if name not in problem.variable_names:
        raise InputError(f"name must be one of {', '.join(problem.variable_names)}, got {name!r}")
    with phase(f"ε-constraint front on |{name}|"):
        sols = epsilon_constraint(problem.nlp, name, bounds, start=base, sense="abs", parameters=base.parameters)
    rows = []
    for s in sols:
        row = _row(problem, s, "epsilon", s.sweep_value)
        if s.converged:
            row["value"] = s.variables[name]
        rows.append(row)
    return rows
