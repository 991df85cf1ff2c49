"""Finding the best co-designed wing: multi-start search, map refinement, per-material ranking, trade curves.

The co-design landscape (:mod:`flapopt.design.wing_design`) has many local optima — soft wings whose first
mode lies below the flapping frequency, designs that put the second mode just above the 3ω resonance,
stiff heavy wings — and unstable periodic orbits that look better than all of them. :func:`search`:

1. solves from a grid of designs over the box (log-spaced, the centres of ``levels`` equal cells per
   variable) × a list of start kinematics, in worker processes (:func:`flapopt.ocp.parallel.solve_many`);
   with one design variable (the abstract ω₁ knob) it first follows the branch from the stiff end down a
   log grid with the variable fixed and the kinematics re-optimised, and releases the variable from every
   stable local minimum of that curve (as :func:`flapopt.design.hover_search.global_search`);
2. keeps the best *stable* converged solution;
3. **refines** (``design="structure"``): the design map is rebuilt on a box ``refine_factor`` around that
   design (inside the original box) — the map's polynomial over the whole box may carry 1e-2 errors in a_k
   near mode veerings, a small box 1e-5 — and the problem re-solved from the solution; if the refined optimum
   sits on a bound of the small box that is not one of the original box, the box is re-centred (up to three
   times);
4. re-checks the result as built (fresh FE from its own definition, CVODES; ``checks["as_built"]``).

:func:`rank_materials` does this for every material pair and ranks them (successful designs by P_RMS first).
:func:`strain_front` (ε-constraint on ``strain_limit_factor``, :func:`flapopt.ocp.epsilon_constraint`) and
:func:`mass_curve` (membrane thickness fixed along a grid, :func:`flapopt.ocp.sweep`) are the trade curves
of ``problems/wing_design.py``.
"""

from __future__ import annotations

import dataclasses
import itertools
import math
import time

import numpy as np

from flapopt.design.skeleton import DEG
from flapopt.design.wing_design import WingDesignProblem, summarise
from flapopt.design.wing_structure import MATERIAL_PAIRS
from flapopt.errors import InputError
from flapopt.ocp import Solution, epsilon_constraint, sweep
from flapopt.ocp.parallel import solve_many

START_KINEMATICS = ({"roll_amplitude": 60 * DEG, "pitch_amplitude": 45 * DEG, "pitch_phase": math.pi / 2},
                    {"roll_amplitude": 60 * DEG, "pitch_amplitude": 60 * DEG, "pitch_phase": math.pi / 2},
                    {"roll_amplitude": 59 * DEG, "pitch_amplitude": 68 * DEG, "pitch_phase": 1.6},
                    {"roll_amplitude": 75 * DEG, "pitch_amplitude": 70 * DEG, "pitch_phase": 1.75})
"""Default start kinematics (rad): Table 4.1's, Table 4.1's stroke with a 60° pitch amplitude, the Table 5.2
optimum, and a wider stroke (the small insects' optima lie there: 75°, 70°)."""


@dataclasses.dataclass
class DesignResult:
    """The outcome of :func:`search` for one problem (one material pair).

    Attributes
    ----------
    material : str
    problem : WingDesignProblem
        The problem the best solution belongs to (the refined one, if refined).
    best : Solution or None
        The best stable solution, re-checked as built (None if no start converged to a stable orbit).
    summary : dict or None
        :func:`flapopt.design.wing_design.summarise` of ``best``.
    candidates : list of dict
        Every start: design, objective, P_RMS (NLP), ω (Hz), wing mass, Floquet, stable, status.
    refinements : int
        Map refinements done.
    wall_time_s : float
    """

    material: str
    problem: WingDesignProblem
    best: Solution | None
    summary: dict | None
    candidates: list
    refinements: int
    wall_time_s: float
    coarse: Solution | None = None
    coarse_problem: WingDesignProblem | None = None

    @property
    def success(self) -> bool:
        return bool(self.best is not None and self.best.success)


def design_grid(problem: WingDesignProblem, levels: int) -> list[dict]:
    """Designs at the centres of ``levels`` equal log-cells per design variable (SI)."""
    if isinstance(levels, bool) or int(levels) != levels or not 1 <= levels <= 12:
        raise InputError(f"levels must be an integer in 1..12, got {levels!r}")
    var = problem.source.variables
    fr = (np.arange(levels) + 0.5) / levels
    pts = []
    for combo in itertools.product(fr, repeat=len(var)):
        pts.append({v.name: float(v.lower * (v.upper / v.lower) ** c) for v, c in zip(var, combo, strict=True)})
    return pts or [{}]


def frequencies_hz(sol: Solution) -> list[float]:
    """ω_k/2π (Hz) of a converged co-design solution (empty for the rigid wing)."""
    return (np.atleast_1d(np.asarray(sol.variables.get("omega", []), float)) / 2 / math.pi).tolist()


def _record(problem: WingDesignProblem, sol: Solution, design: dict, kin: dict) -> dict:
    rec = {"start_design": design, "start_kinematics": kin, "status": sol.status, "converged": sol.converged,
           "stable": bool(sol.converged and sol.stable), "objective": sol.objective,
           "floquet_max_abs": sol.floquet_max_abs if sol.converged else None, "result": sol}
    if sol.converged:
        rec.update(design=problem.design_of(sol), power_rms_nlp_W=problem.power_rms_nlp(sol),
                   wing_mass_kg=float(sol.variables["wing_mass"]),
                   natural_frequencies_hz=frequencies_hz(sol),
                   active_bounds=[f"{a['name']} ({a['side']})" for a in sol.active_bounds])
    return rec


def search(problem: WingDesignProblem, *, levels: int = 3, kinematics=START_KINEMATICS, parameters: dict | None = None,
           refine: bool = True, refine_factor: float = 1.3, refine_intervals: int | None = None, max_iter: int = 400,
           workers: int | None = 1, n_times: int = 1000, branch_points: int | None = None,
           branch_kinematics=None) -> DesignResult:
    """The best stable co-designed wing of one problem (see the module notes).

    Parameters
    ----------
    problem : WingDesignProblem
    levels : int
        Grid levels per design variable (``levels``ⁿᵛ design starts).
    kinematics : sequence of dict
        Start kinematics (``roll_amplitude``, ``pitch_amplitude``, ``pitch_phase``, ... in rad).
    parameters : dict, optional
        Fixed parameters (``strain_limit_factor``, ``deflection_limit``, ``damping_ratio``, ...).
    refine : bool
        Rebuild the map on a small box around the best design and re-solve (``design="structure"``).
    refine_factor : float
        Half-width of the refined box as a factor (×/÷) around the design.
    refine_intervals : int, optional
        Collocation intervals of the refined problem (default the problem's): search coarse, finish fine.
    max_iter : int
        Ipopt iterations per solve.
    workers : int, optional
        Worker processes (default 1; None: every core).
    n_times : int
        Samples of the time-domain re-check.
    branch_points : int, optional
        One design variable: points of the branch continuation (default max(12, 3 levels)).
    branch_kinematics : sequence of dict, optional
        One design variable: start kinematics of the branches (default ``kinematics``).
    """
    if not refine_factor > 1.0:
        raise InputError(f"refine_factor must be > 1, got {refine_factor!r}")
    t0 = time.perf_counter()
    pars = problem.parameters(**(parameters or {}))
    tasks = [(dv, dict(k)) for dv in design_grid(problem, levels) for k in kinematics]

    def solve(task):  # the starts are compared by objective and stability; the best is re-checked below
        dv, kin = task
        return problem.solve(problem.start(design=dv, parameters=pars, **kin), parameters=pars, max_iter=max_iter,
                             recheck=False)

    sols = solve_many(solve, tasks, nlp=problem.nlp, workers=workers)
    cands = [_record(problem, s, dv, kin) for s, (dv, kin) in zip(sols, tasks, strict=True)]
    if len(problem.source.variables) == 1:
        for kin in (kinematics if branch_kinematics is None else branch_kinematics):
            cands += _branch(problem, pars, dict(kin), branch_points or max(12, 3 * levels), max_iter)
    stable = [c for c in cands if c["stable"]]
    if not stable:
        return DesignResult(problem.material, problem, None, None, cands, 0, time.perf_counter() - t0)
    best_c = min(stable, key=lambda c: c["objective"])
    best, prob, n_ref = best_c["result"], problem, 0
    coarse = best
    if refine and problem.design == "structure":
        best, prob, n_ref = _refine(problem, best, pars, refine_factor, max_iter, refine_intervals)
    summary = summarise(prob, best, n_times=n_times)
    return DesignResult(problem.material, prob, best, summary, cands, n_ref, time.perf_counter() - t0, coarse,
                        problem)


def _branch(problem: WingDesignProblem, pars: dict, kin: dict, points: int, max_iter: int) -> list[dict]:
    """The one design variable fixed along a log grid from its upper end down (kinematics re-optimised,
    warm-started), then released from every stable local minimum of that curve."""
    v = problem.source.variables[0]
    low = v.lower
    if v.name == "natural_frequency":  # as global_search: from the stiff end down to 0.8 ω (softer orbits are unstable)
        low = max(low, 0.8 * 2 * math.pi * pars["frequency_hz"])
    grid = np.geomspace(v.upper, low, points)
    w = problem.start(design={v.name: float(grid[0])}, parameters=pars, **kin)
    branch = sweep(problem.nlp, v.name, grid, start=w, how="fix", anchor=float(grid[0]), parameters=pars,
                   refine=0, max_iter=min(max_iter, 30), ok=lambda r: r.converged, max_failures=2)
    ok = [r for r in sorted(branch, key=lambda r: -r.sweep_value) if r.converged and r.stable]
    out = []
    for i, r in enumerate(ok):
        left = ok[i - 1].objective if i else math.inf
        right = ok[i + 1].objective if i + 1 < len(ok) else math.inf
        if r.objective <= left and r.objective <= right:
            sol = problem.solve(r, parameters=pars, max_iter=max_iter, recheck=False)
            out.append(_record(problem, sol, {v.name: r.sweep_value}, {"from": "branch"}))
    return out


def _refine(problem: WingDesignProblem, sol: Solution, pars: dict, factor: float, max_iter: int,
            intervals: int | None):
    """Re-solve on a design map of a small box around ``sol``'s design (re-centred if it hits its edge)."""
    full = {v.name: (v.lower, v.upper) for v in problem.source.variables}
    cur, prob, n = sol, problem, 0
    extra = {} if intervals is None else {"intervals": int(intervals)}
    for _ in range(3):
        design = prob.design_of(cur)
        box = {k: (max(lo, design[k] / factor), min(hi, design[k] * factor)) for k, (lo, hi) in full.items()}
        new = problem.with_box(box, **extra)
        res = new.solve(cur, parameters=pars, max_iter=max_iter, recheck=False)
        n += 1
        if not (res.converged and res.stable):
            return cur, prob, n  # keep the last good optimum (its grid is problem.nlp.N): the refined solve failed
        cur, prob = res, new
        d = new.design_of(res)
        edge = [k for k, (lo, hi) in box.items()
                if (abs(d[k] - lo) <= 1e-6 * lo and lo > full[k][0] * (1 + 1e-9))
                or (abs(d[k] - hi) <= 1e-6 * hi and hi < full[k][1] * (1 - 1e-9))]
        if not edge:
            break
    return cur, prob, n


def rank_materials(definition, pairs=None, *, problem_options: dict | None = None, **search_options) -> list:
    """:func:`search` for every material pair (default all of :data:`MATERIAL_PAIRS`), ranked.

    Returns
    -------
    list of DesignResult: successful designs by increasing P_RMS (time domain), then the rest.
    """
    pairs = list(MATERIAL_PAIRS) if pairs is None else list(pairs)
    if not pairs:
        raise InputError("rank_materials needs at least one material pair")
    out = []
    for pair in pairs:
        prob = WingDesignProblem(definition, pair, **(problem_options or {}))
        out.append(search(prob, **search_options))
    return ranked(out)


def ranked(results: list) -> list:
    """Successful results by increasing P_RMS, then the others (each keeps its own verdict)."""
    def key(r):
        p = r.summary["power_rms_W"] if r.summary is not None else math.inf
        return (not r.success, p)

    return sorted(results, key=key)


def strain_front(problem: WingDesignProblem, sol: Solution, fractions=(1.0, 0.9, 0.8, 0.7, 0.6, 0.5, 0.4),
                 *, recheck: bool = True) -> list[dict]:
    """Pareto front of P_RMS against strain margin, by the ε-constraint method on ``strain_limit_factor``.

    The factor is set to ``fraction`` × the optimum's own utilisation max_k(peak_k / limit_k) — the first value
    (1.0) reproduces the optimum, every smaller one makes the strain constraint bind — warm-started from the
    previous point (:func:`flapopt.ocp.epsilon_constraint`).

    Returns
    -------
    list of dict: ``strain_limit_factor``, ``strain_margin`` (1 − peak/limit, the worse part), ``power_rms_W``
    (NLP), ``success``, ``active_bounds`` — loosest first.
    """
    pars = dict(sol.parameters)
    peaks = problem.peak_strain_nlp(sol)
    use = max(peaks[k] / (problem.strain_limits[k]) for k in peaks)
    factors = [min(1.0, float(f) * use) for f in fractions]
    if any(not (0 < f <= 1.0) for f in fractions):
        raise InputError(f"fractions must lie in (0, 1], got {fractions!r}")
    base = {k: v for k, v in pars.items() if k != "strain_limit_factor"}
    on = (lambda s: problem.recheck(s) if s.converged else None) if recheck else None
    sols = epsilon_constraint(problem.nlp, "strain_limit_factor", factors, start=sol, parameters=base,
                              on_solution=on)
    rows = []
    for s in sols:
        row = {"strain_limit_factor": s.sweep_value, "success": s.success, "status": s.status}
        if s.converged:
            pk = problem.peak_strain_nlp(s)
            row.update(power_rms_W=problem.power_rms_nlp(s),
                       strain_margin=min(1.0 - pk[k] / problem.strain_limits[k] for k in pk),
                       peak_strain=pk, design=problem.design_of(s),
                       active_bounds=[f"{a['name']} ({a['side']})" for a in s.active_bounds])
        rows.append(row)
    return rows


def mass_curve(problem: WingDesignProblem, sol: Solution, thicknesses=None, *, points: int = 9) -> list[dict]:
    """P_RMS against wing mass: the membrane thickness fixed along a grid across the box (strut, kinematics
    re-optimised), continued from ``sol`` (:func:`flapopt.ocp.sweep`).

    Returns
    -------
    list of dict: ``membrane_thickness_m``, ``wing_mass_kg``, ``power_rms_W`` (NLP), ``stable``, ``converged``,
    sorted by thickness.
    """
    if "membrane_thickness" not in problem.design_names:
        raise InputError("mass_curve needs membrane_thickness among the design variables")
    v = next(x for x in problem.source.variables if x.name == "membrane_thickness")
    vals = np.geomspace(v.lower, v.upper, points) if thicknesses is None else np.asarray(thicknesses, float)
    sols = sweep(problem.nlp, "membrane_thickness", vals, start=sol, how="fix",
                 parameters=dict(sol.parameters), ok=lambda r: r.converged)
    rows = []
    for s in sols:
        row = {"membrane_thickness_m": s.sweep_value, "converged": s.converged,
               "stable": bool(s.converged and s.stable)}
        if s.converged:
            row.update(wing_mass_kg=float(s.variables["wing_mass"]), power_rms_W=problem.power_rms_nlp(s),
                       design=problem.design_of(s),
                       natural_frequencies_hz=frequencies_hz(s))
        rows.append(row)
    return rows
