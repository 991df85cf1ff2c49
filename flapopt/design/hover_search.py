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
import time

import numpy as np

from flapopt.design.hover import HoverProblem, canonical_harmonic
from flapopt.errors import check_choice
from flapopt.ocp import Solution


@dataclasses.dataclass
class SearchResult:
    """Outcome of :func:`global_search`: the best stable solve and every candidate."""

    best: Solution | None
    candidates: list  # dicts: objective, parameters, floquet, stable, origin
    optima: list  # distinct local optima (dicts)
    sweep: list  # continuation: (ω₁ Hz, objective, floquet, success)
    starts: int
    starts_converged: int
    starts_at_best: int
    wall_time_s: float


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
                  grid_hz: np.ndarray | None = None, strategy: str = "seeded", max_iter: int = 150) -> SearchResult:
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
    """
    check_choice("strategy", strategy, ("seeded", "random"))
    t_start = time.perf_counter()
    pars = problem.parameters(**(parameters or {}))
    rng = np.random.default_rng(seed)
    cands, sweep = [], []
    elastic = problem.n_modes > 0 and "natural_frequency" in problem.variable_names
    lo, hi = problem.spec.natural_frequency_bounds_hz
    grid = np.geomspace(min(hi, 500.0), max(lo, 20.0), 12) if grid_hz is None else np.asarray(grid_hz, float)
    polish_from = []
    if elastic:
        prev, fails = None, 0
        w = problem.start(natural_frequency=2 * math.pi * grid[0], parameters=pars)
        for f1 in grid:
            if fails >= 2:  # the branch has ended (parametric resonance below): stop descending
                break
            res = problem.solve(w if prev is None else prev, parameters=pars, natural_frequency=2 * math.pi * f1,
                                warm=prev, max_iter=max_iter)
            fails = 0 if res.converged else fails + 1
            mu = res.floquet_max_abs if res.converged else float("nan")
            sweep.append({"natural_frequency_hz": float(f1), "objective": res.objective, "floquet": mu,
                          "success": res.converged, "result": res})
            if res.converged:
                prev = res
        # stable interior local minima of the sweep, best first
        ok = [s for s in sweep if s["success"] and s["floquet"] <= 1.0]
        for i, s in enumerate(ok):
            left = ok[i - 1]["objective"] if i > 0 else np.inf
            right = ok[i + 1]["objective"] if i + 1 < len(ok) else np.inf
            if s["objective"] <= left and s["objective"] <= right:
                polish_from.append(s["result"])
        polish_from.sort(key=lambda r: r.objective)
    n_done = 0
    for r0 in polish_from[:starts]:
        res = problem.solve(r0, parameters=pars, max_iter=max_iter)
        cands.append(_record(res, "continuation"))
        n_done += 1
    base = [s["result"] for s in sweep if s["success"]]
    while n_done < starts or (not elastic and n_done < max(starts, 1)):
        if strategy == "seeded" and base:
            # kinematics of the continuation at a grid ω₁, perturbed; ω₁ released
            r0 = base[n_done % len(base)]
            P = dict(r0.variables)
            for k in P:
                if k == "natural_frequency":
                    P[k] *= math.exp(rng.normal(0.0, 0.15))
                elif k.endswith("phase"):
                    P[k] += rng.normal(0.0, 0.15)
                else:
                    P[k] += math.radians(rng.normal(0.0, 4.0))
            w0 = problem.nlp.guess_with(r0, P, pars)
            origin = "seeded"
        else:
            kin = {"roll_amplitude": math.radians(rng.uniform(30, 85)),
                   "pitch_amplitude": math.radians(rng.uniform(10, 85)),
                   "pitch_phase": rng.uniform(0.8, 2.4), "deviation_amplitude": math.radians(rng.uniform(-8, 8)),
                   "deviation_phase": rng.uniform(0, 2 * math.pi)}
            f1 = float(rng.choice(grid)) if elastic else 100.0
            w0 = problem.start(natural_frequency=2 * math.pi * f1, parameters=pars, **kin)
            origin = "random"
        res = problem.solve(w0, parameters=pars, max_iter=max_iter)
        cands.append(_record(res, origin))
        n_done += 1
    stable = [x for x in cands if x["stable"]]
    best = min(stable, key=lambda x: x["objective"]) if stable else None
    at_best = sum(1 for x in stable
                  if best and abs(x["objective"] - best["objective"]) <= 1e-6 * abs(best["objective"]))
    return SearchResult(best=best["result"] if best else None, candidates=cands, optima=distinct_optima(cands),
                        sweep=sweep, starts=len(cands), starts_converged=sum(x["success"] for x in cands),
                        starts_at_best=at_best, wall_time_s=time.perf_counter() - t_start)
