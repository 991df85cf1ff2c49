"""Several starts for the phase transitions: which optimum is the best, how often it is found, the spread.

The minimum-time transition (:mod:`flapopt.design.phase_transition`) is non-convex: with the start
instant in the wingbeat free (``TransitionSpec(free_start=True)``) the hawkmoth's 800 °/s transition has
at least five local optima between 1.61 and 1.70 wingbeats on N = 30 (measured 2026-12-20), and with
the start fixed a start of the wrong duration ends infeasible. (The start phase is unbounded, a periodic
variable; it is reported in (−π, π].) One solve from one start reports one of
them. :func:`multistart` solves from a grid of starts — quintic out-and-back (kind a) or quintic (kind b)
of several durations and excursions, and, with a free start instant, several start phases — and reports
the best, how many starts reached it (``starts_at_best``), the distinct optima found and their spread.

A start "reaches the best" when its objective is within ``rtol`` (relative) of the best and, for a free
start instant, its start phase is within ``phase_tol`` of the best's (on the circle). The best is
*confirmed* when at least two starts reach it.
"""

from __future__ import annotations

import math

import numpy as np

from flapopt.design.phase_transition import PhaseTransitionProblem, summarise
from flapopt.errors import InputError

GUESS_WINGBEATS = (1.0, 2.0, 3.0)
"""Durations of the starting quintics, in wingbeats."""
EXCURSION_SCALES = (0.5, 1.0, 2.0)
"""Multipliers of the out-and-back excursion Δ of kind (a) (kind b has one quintic per duration)."""
START_PHASES = tuple(k * math.pi / 4.0 for k in range(-3, 5))
"""Guesses of the start instant (rad of wingbeat phase) when it is free."""


def _phase_distance(a: float, b: float) -> float:
    return abs(math.remainder(a - b, 2.0 * math.pi))


def multistart(problem: PhaseTransitionProblem, *, torque_limit: float | None = None, duration: float | None = None,
               guess_wingbeats=GUESS_WINGBEATS, excursion_scales=EXCURSION_SCALES, start_phases=None,
               rtol: float = 1e-6, phase_tol: float = 1e-3) -> dict:
    """Solve ``problem`` from a grid of starts; the best optimum, its confirmation and the spread.

    Parameters
    ----------
    problem : PhaseTransitionProblem
    torque_limit, duration : float
        As :meth:`PhaseTransitionProblem.solve` (exactly one): minimum time under the torque limit
        (N·m), or minimum peak torque in a fixed duration (s).
    guess_wingbeats : sequence of float
        Durations of the starting quintics (wingbeats, > 0).
    excursion_scales : sequence of float
        Excursion multipliers of the out-and-back start (kind "yaw_rate" only; > 0).
    start_phases : sequence of float or None
        Start-instant guesses (rad) when the start instant is free; default :data:`START_PHASES`.
        With a fixed start instant only ``start_phase=0`` is solved (it defines the problem).
    rtol, phase_tol : float
        Tolerances of "the same optimum": relative objective, and start phase (rad, on the circle).

    Returns
    -------
    dict
        ``best`` (the :meth:`PhaseTransitionProblem.solve` output of the best start), ``best_summary``
        (:func:`summarise` of it), ``starts_run``, ``starts_converged``, ``starts_at_best``, ``confirmed``
        (≥ 2 starts at the best), ``optima`` (distinct optima, best first: objective, transition
        wingbeats, start phase, peak torque, how many starts), ``spread_percent`` (worst distinct
        optimum over the best, in %), ``starts`` (one record per start: the start and where it ended),
        and the tolerances.
    """
    for name, seq in (("guess_wingbeats", guess_wingbeats), ("excursion_scales", excursion_scales)):
        if not seq or not all(isinstance(v, int | float) and math.isfinite(v) and v > 0 for v in seq):
            raise InputError(f"{name} must be a non-empty sequence of finite numbers > 0, got {seq!r}")
    if not (rtol > 0 and phase_tol > 0):
        raise InputError(f"rtol and phase_tol must be > 0, got {rtol!r}, {phase_tol!r}")
    free = problem.spec.free_start
    phases = (START_PHASES if start_phases is None else tuple(start_phases)) if free else (0.0,)
    if not all(math.isfinite(p) for p in phases):
        raise InputError(f"start_phases must be finite (rad), got {phases!r}")
    scales = excursion_scales if problem.spec.kind == "yaw_rate" else (1.0,)
    records, outs = [], []
    for phase in phases:
        for beats in guess_wingbeats:
            for scale in scales:
                out = problem.solve(torque_limit=torque_limit, duration=duration, start_phase=phase,
                                    guess_duration=beats * problem.T_wb, excursion_scale=scale)
                r = out["result"]
                records.append({"guess_wingbeats": beats, "excursion_scale": scale, "start_phase_guess_rad": phase,
                                "status": r.status, "success": bool(r.success), "objective": r.objective,
                                "transition_wingbeats": out["T"] / problem.T_wb,
                                "start_phase_rad": math.remainder(out["start_phase"], 2.0 * math.pi)
                                if math.isfinite(out["start_phase"]) else out["start_phase"],
                                "peak_deviation_torque_Nm": out["peak_torque"], "iterations": r.iterations})
                outs.append(out)
    ok = [i for i, rec in enumerate(records) if rec["success"]]
    result = {"starts_run": len(records), "starts_converged": len(ok), "rtol": rtol, "phase_tol_rad": phase_tol,
              "starts": records}
    if not ok:
        return {**result, "best": outs[0], "best_summary": summarise(problem, outs[0]), "starts_at_best": 0,
                "confirmed": False, "optima": [], "spread_percent": float("nan")}

    def same(i, j):
        a, b = records[i], records[j]
        close = abs(a["objective"] - b["objective"]) <= rtol * abs(b["objective"])
        return close and (not free or _phase_distance(a["start_phase_rad"], b["start_phase_rad"]) <= phase_tol)

    order = sorted(ok, key=lambda i: records[i]["objective"])
    clusters: list[list[int]] = []
    for i in order:
        for c in clusters:
            if same(i, c[0]):
                c.append(i)
                break
        else:
            clusters.append([i])
    best = clusters[0][0]
    optima = [{"objective": records[c[0]]["objective"], "transition_wingbeats": records[c[0]]["transition_wingbeats"],
               "start_phase_rad": records[c[0]]["start_phase_rad"],
               "peak_deviation_torque_Nm": records[c[0]]["peak_deviation_torque_Nm"], "starts": len(c)}
              for c in clusters]
    objectives = np.array([o["objective"] for o in optima])
    return {**result, "best": outs[best], "best_summary": summarise(problem, outs[best]),
            "starts_at_best": len(clusters[0]), "confirmed": len(clusters[0]) >= 2, "optima": optima,
            "spread_percent": float(100.0 * (objectives.max() / objectives.min() - 1.0))}


def report(search: dict) -> dict:
    """The JSON part of :func:`multistart` (everything but the best solve's arrays)."""
    return {k: v for k, v in search.items() if k != "best"}
