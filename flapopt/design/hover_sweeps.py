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
                            with_summary: bool = False) -> list[dict]:
    """P_RMS and Λ versus ω₁ (Fig. 5.6).

    ``reoptimise=False``: kinematics held at ``base``, the collocated periodic wingbeat evaluated at
    each ω₁ (:meth:`flapopt.ocp.Collocation.evaluate`); ``reoptimise=True``: kinematics re-optimised
    with ω₁ fixed at each grid value, by continuation from the optimum outwards in both directions.
    Λ comes from the NLP's quadrature (rigid and elastic power on the same kinematics), or with
    ``with_summary=True`` from the time-domain re-evaluation.

    Returns
    -------
    list of dicts sorted by ω₁: ``natural_frequency_hz``, ``power_rms_W``, ``compliance_ratio``,
    ``floquet_max_abs``, ``success``, ``solve_s`` (and ``objective``, ``iterations`` when re-optimised).
    """
    grid = np.sort(np.asarray(grid_hz, float))
    rows = []
    if not reoptimise:  # the collocated periodic wingbeat of base's kinematics at each ω₁ (no optimisation)
        for f1 in grid:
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
    # the curve follows the optimum's branch through unstable stretches too (a figure, not a design)
    sols = sweep(problem.nlp, "natural_frequency", 2 * math.pi * grid, start=base, how="fix",
                 parameters=base.parameters, ok=lambda r: r.converged)
    for sol in sols:
        row = _row(problem, sol, "natural_frequency_hz", sol.sweep_value / 2 / math.pi)
        if sol.converged:
            row["compliance_ratio"] = summarise(problem, sol, n_times=400)["compliance_ratio"] if with_summary \
                else problem.compliance_ratio_nlp(sol)
        rows.append(row)
    return rows


def sweep_parameter(problem: HoverProblem, base: Solution, name: str, values) -> list[dict]:
    """Re-optimise along a fixed parameter (``"frequency_hz"``, ``"body_mass"`` or ``"damping_ratio"``)."""
    if name not in SWEEPABLE:
        raise InputError(f"name must be one of {', '.join(SWEEPABLE)}, got {name!r}")
    others = {k: v for k, v in base.parameters.items() if k != name}
    sols = sweep(problem.nlp, name, values, start=base, how="parameter", parameters=others)
    return [_row(problem, s, name, s.sweep_value) for s in sols]


def pareto_bound(problem: HoverProblem, base: Solution, name: str, bounds) -> list[dict]:
    """Pareto front of (objective, |name|) by the ε-constraint method: |name| ≤ ε for each ε, tightening
    from the unconstrained optimum ``base``. Rows have ``epsilon``, ``value`` and the row fields."""
    if name not in problem.variable_names:
        raise InputError(f"name must be one of {', '.join(problem.variable_names)}, got {name!r}")
    sols = epsilon_constraint(problem.nlp, name, bounds, start=base, sense="abs", parameters=base.parameters)
    rows = []
    for s in sols:
        row = _row(problem, s, "epsilon", s.sweep_value)
        if s.converged:
            row["value"] = s.variables[name]
        rows.append(row)
    return rows
