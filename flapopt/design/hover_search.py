"""Global search for the best *stable* hover optimum (one command, deterministic for a seed).

Random starts alone find the best optimum rarely: most land on the stiff-wing optimum at
the ω₁ upper bound, on other branches, or on a periodic solution that is unstable
(Floquet multiplier > 1: no simulation would ever settle on it). The default strategy:

1. **Continuation in ω₁** with the kinematics re-optimised at each ω₁ (ω₁ fixed), from the
   stiff end (500 Hz, where the wing is nearly rigid and the problem nearly convex in
   practice) down a log-spaced grid, each solve warm-started (primal and dual) from the
   previous one — this follows one branch and gives P_RMS(ω₁) with re-optimised kinematics;
2. **Polish**: release ω₁ from every stable local minimum of that curve;
3. **Random starts** (the rest of ``starts``) with ω₁ drawn from the grid, as a safety net;
4. every result is classified by its Floquet multipliers; distinct optima are clustered
   after putting the harmonic parameters in canonical form (amplitudes ≥ 0, phases in
   [0, 2π)); the best stable one is returned.
"""

from __future__ import annotations

import dataclasses
import math
import statistics
import time

import numpy as np

from flapopt.design.hover import HoverProblem, canonical_harmonic
from flapopt.errors import check_choice
from flapopt.ocp import Solution, sweep
from flapopt.ocp.parallel import solve_many

CONTINUATION_MAX_ITER = 15
"""Iteration limit of one warm-started continuation step (converged steps take 4–12)."""


@dataclasses.dataclass
class SearchResult:
    """Outcome of :func:`global_search`: the best stable solve and every candidate."""

    best: Solution | None
    candidates: list  # dicts: objective, parameters, floquet, stable, origin
    optima: list  # distinct local optima (dicts)
    sweep: list  # continuation: (ω₁ Hz, objective, floquet, success)
    starts: int  # ω₁-free solves run (fewer than requested when the best was confirmed early)
    starts_requested: int
    starts_converged: int
    starts_at_best: int
    wall_time_s: float

    def diagnosis(self) -> str:
        """One line on why no stable optimum was found (empty when one was): an infeasible lift
        constraint, only unstable optima, or solves that ended without converging."""
        if self.best is not None:
            return ""
        runs = [c["result"] for c in self.candidates] + [r["result"] for r in self.sweep]
        n = len(runs)
        converged = [r for r in runs if r.converged]
        if converged:
            mu = min(r.floquet_max_abs for r in converged)
            return (f"{len(converged)} of {n} solves converged, every optimum Floquet-unstable (smallest |mu| "
                    f"{mu:.3g}): no stable hover orbit near these starts; try more starts or another "
                    "natural-frequency range")
        infeasible = sum(r.status == "Infeasible_Problem_Detected" for r in runs)
        if infeasible and infeasible >= n / 2:
            return (f"the lift constraint looks infeasible: {infeasible} of {n} solves ended locally infeasible "
                    "(Ipopt found no kinematics within the bounds that lift the weight; check body mass, flapping "
                    f"frequency and wing size), the other {n - infeasible} did not converge")
        statuses = sorted({r.status for r in runs})
        return f"none of {n} solves converged ({', '.join(statuses)}); try more starts or other bounds"


def _record(res: Solution, origin: str) -> dict:
    mu = res.floquet_max_abs if res.converged else float("nan")
    return {"objective": res.objective, "parameters": canonical_harmonic(res.variables), "floquet": mu,
            "stable": bool(res.converged and res.stable), "success": res.converged, "origin": origin,
            "iterations": res.iterations, "solve_s": res.timings.get("solve_s", float("nan")), "result": res}


def distinct_optima(cands: list, rtol: float = 1e-6) -> list:
    """Cluster converged candidates by objective and canonical parameters."""
    out = []
    for cnd in sorted((x for x in cands if x["success"]), key=lambda x: x["objective"]):
        vec = np.array(list(cnd["parameters"].values()))
        for o in out:
            if abs(o["objective"] - cnd["objective"]) <= rtol * abs(o["objective"]) and \
                    np.allclose(o["_vec"], vec, rtol=1e-3, atol=1e-4):
                o["count"] += 1
                break
        else:
            out.append({"objective": cnd["objective"], "parameters": cnd["parameters"], "floquet": cnd["floquet"],
                        "stable": cnd["stable"], "count": 1, "_vec": vec})
    for o in out:
        o.pop("_vec")
    return out


def global_search(problem: HoverProblem, *, starts: int = 20, seed: int = 0, parameters: dict | None = None,
                  grid_hz: np.ndarray | None = None, strategy: str = "seeded", max_iter: int = 150,
                  confirm: int | None = 3, workers: int | None = None, solver: str = "auto") -> SearchResult:
    """Find the best stable hover optimum (see module docstring).

    Parameters
    ----------
    starts : int
        Number of ω₁-free solves (polishes from the continuation first, then random starts).
    seed : int
        Seed of the random starts: the search is deterministic for a given seed.
    grid_hz : array, optional
        Continuation grid of ω₁ (Hz), default 12 log-spaced values from 500 Hz down to 20 Hz.
    strategy : {"seeded", "random"}
        ``"seeded"``: starts are the continuation's kinematics at the grid values of ω₁,
        perturbed (σ = 4° on amplitudes, 0.15 rad on phases, 15 % on ω₁), with ω₁ released;
        ``"random"``: uniform random kinematics and a random grid ω₁, zero modal states
        (the seed's approach, for comparison).
    max_iter : int
        Ipopt iteration limit per solve.
    confirm : int or None
        Stop once the best stable optimum has been reached by this many of the ω₁-free solves (in
        their deterministic order); None runs all ``starts``.
    workers : int, optional
        Worker processes for the ω₁-free solves (:func:`flapopt.ocp.parallel.solve_many`); the
        result does not depend on it.
    solver : {"auto", "ipopt", "fatrop"}
        Solver of the ω₁-free (cold) solves. ``"auto"`` (the default) is Ipopt: the search's answer
        is then the same on every machine (``docs/developer.md``, *Machine independence*).
        ``"fatrop"`` opts in to fatrop on the stage-wise form, ≈ 2× faster per cold solve
        (``docs/performance.md``): every fatrop optimum is verified by Ipopt, and a start fatrop does
        not converge from is solved again by Ipopt — but fatrop's iterates depend on the CPU's
        linear-algebra kernels, so a start may end in another local optimum on another machine, and
        the search's best (and how many starts it runs before it is confirmed) can differ. The
        continuation's warm steps always use Ipopt (primal–dual warm starts, which fatrop has not).
    """
    check_choice("strategy", strategy, ("seeded", "random"))
    check_choice("solver", solver, ("auto", "ipopt", "fatrop"))
    t_start = time.perf_counter()
    pars = problem.parameters(**(parameters or {}))
    rng = np.random.default_rng(seed)
    sweep_rows = []
    elastic = problem.n_modes > 0 and "natural_frequency" in problem.variable_names
    lo, hi = problem.spec.natural_frequency_bounds_hz
    grid = np.geomspace(min(hi, 500.0), max(lo, 20.0), 12) if grid_hz is None else np.asarray(grid_hz, float)
    polish_from = []
    if elastic:
        # continuation down the ω₁ grid with the kinematics re-optimised (ω₁ fixed), following the
        # branch through unstable stretches too; two failures in a row end it (a parametric resonance below)
        w = problem.start(natural_frequency=2 * math.pi * grid[0], parameters=pars)
        # a warm-started step that needs more than CONTINUATION_MAX_ITER iterations has left the branch
        branch = sweep(problem.nlp, "natural_frequency", 2 * math.pi * grid, start=w, how="fix",
                       anchor=2 * math.pi * float(grid[0]), parameters=pars, refine=0,
                       max_iter=min(max_iter, CONTINUATION_MAX_ITER), ok=lambda r: r.converged, max_failures=2)
        for res in sorted(branch, key=lambda r: -r.sweep_value):
            mu = res.floquet_max_abs if res.converged else float("nan")
            sweep_rows.append({"natural_frequency_hz": res.sweep_value / 2 / math.pi, "objective": res.objective,
                               "floquet": mu, "success": res.converged, "result": res})
        # stable interior local minima of the sweep, best first
        ok = [s for s in sweep_rows if s["success"] and s["floquet"] <= 1.0]
        for i, s in enumerate(ok):
            left = ok[i - 1]["objective"] if i > 0 else np.inf
            right = ok[i + 1]["objective"] if i + 1 < len(ok) else np.inf
            if s["objective"] <= left and s["objective"] <= right:
                polish_from.append(s["result"])
        polish_from.sort(key=lambda r: r.objective)
    # the ω₁-free solves: polishes of the continuation's minima, then starts — independent of each other,
    # drawn here in order (deterministic for the seed) and solved in worker processes
    tasks = [("continuation", r0.w) for r0 in polish_from[:starts]]
    # seeded starts alternate between perturbations of the continuation's stable local minima (the
    # promising basins, confirmed quickly) and of all its other solutions (the safety net), best first
    others = sorted((s["result"] for s in sweep_rows
                     if s["success"] and all(s["result"] is not r for r in polish_from)), key=lambda r: r.objective)
    pools = [p for p in (polish_from, others) if p]
    n = len(tasks)
    while n < starts or (not elastic and n < max(starts, 1)):
        if strategy == "seeded" and pools:
            # kinematics of the continuation at a grid ω₁, perturbed; ω₁ released
            pool = pools[n % len(pools)]
            r0 = pool[(n // len(pools)) % len(pool)]
            P = dict(r0.variables)
            for k in P:
                if k == "natural_frequency":
                    P[k] *= math.exp(rng.normal(0.0, 0.15))
                elif k.endswith("phase"):
                    P[k] += rng.normal(0.0, 0.15)
                else:
                    P[k] += math.radians(rng.normal(0.0, 4.0))
            tasks.append(("seeded", problem.nlp.guess_with(r0, P, pars)))
        else:
            kin = {"roll_amplitude": math.radians(rng.uniform(30, 85)),
                   "pitch_amplitude": math.radians(rng.uniform(10, 85)),
                   "pitch_phase": rng.uniform(0.8, 2.4), "deviation_amplitude": math.radians(rng.uniform(-8, 8)),
                   "deviation_phase": rng.uniform(0, 2 * math.pi)}
            f1 = float(rng.choice(grid)) if elastic else 100.0
            tasks.append(("random", {"natural_frequency": 2 * math.pi * f1, **kin}))
        n += 1

    def solve(task):  # the candidates are compared by objective and stability; the caller re-checks the best
        origin, start = task
        w0 = problem.start(parameters=pars, **start) if origin == "random" else start
        sol = problem.solve(w0, parameters=pars, max_iter=max_iter, solver=solver, recheck=False)
        if solver == "fatrop" and not sol.converged:  # never worse than Ipopt from the same start
            sol = problem.solve(w0, parameters=pars, max_iter=max_iter, recheck=False)
        return sol

    def confirmed(sols) -> bool:  # the best stable optimum reached by `confirm` of the solves so far
        objs = [s.objective for s in sols if s.converged and s.stable]
        if confirm is None or len(objs) < confirm:
            return False
        best = min(objs)
        return sum(abs(o - best) <= 1e-6 * abs(best) for o in objs) >= confirm

    if solver == "auto":
        solver = "ipopt"
    if solver == "fatrop":
        problem.nlp.stagewise().solver(max_iter)  # built here once, inherited by the forked workers
    sols = solve_many(solve, tasks, nlp=problem.nlp, workers=workers, stop=confirmed)
    cands = [_record(s, origin) for s, (origin, _) in zip(sols, tasks, strict=False)]
    stable = [x for x in cands if x["stable"]]
    best = min(stable, key=lambda x: x["objective"]) if stable else None
    at_best = sum(1 for x in stable
                  if best and abs(x["objective"] - best["objective"]) <= 1e-6 * abs(best["objective"]))
    return SearchResult(best=best["result"] if best else None, candidates=cands, optima=distinct_optima(cands),
                        sweep=sweep_rows, starts=len(cands), starts_requested=len(tasks),
                        starts_converged=sum(x["success"] for x in cands),
                        starts_at_best=at_best, wall_time_s=time.perf_counter() - t_start)


RIGID_KEYS = ("status", "success", "power_rms_W", "roll_amplitude_deg", "pitch_amplitude_deg", "pitch_phase_rad",
              "lift_to_weight", "peak_power_per_mass_W_per_kg", "active_bounds")


def search_report(search: SearchResult, problem: HoverProblem, rigid_summary: dict, power_rms_W: float) -> dict:
    """The search's numbers for a summary (the ``--json`` keys of ``problems/hover_power.py`` and
    ``flapopt hover``): starts, distinct optima, timings, and the rigid-wing optimum it is compared with."""
    solves = [x for x in search.candidates if x["success"]]
    return {
        "starts": search.starts,
        "starts_converged": search.starts_converged,
        "starts_at_best": search.starts_at_best,
        "distinct_optima": [{k: v for k, v in o.items() if k != "parameters"}
                            | {"natural_frequency_hz": o["parameters"].get("natural_frequency", 0) / 2 / math.pi}
                            for o in search.optima],
        "solve_time_median_s": statistics.median(x["solve_s"] for x in solves) if solves else None,
        "iterations_median": statistics.median(x["iterations"] for x in solves) if solves else None,
        "build_time_s": problem.nlp.build_time,
        "search_wall_time_s": search.wall_time_s,
        "rigid_optimum": {k: rigid_summary[k] for k in RIGID_KEYS},
        "compliance_ratio_vs_rigid_optimum": rigid_summary["power_rms_W"] / power_rms_W,
    }
