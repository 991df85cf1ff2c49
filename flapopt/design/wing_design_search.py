"""Finding the best co-designed wing: multi-start search, map refinement, per-material ranking, trade curves.

The co-design landscape (:mod:`flapopt.design.wing_design`) has many local optima — soft wings whose first
mode lies below the flapping frequency, designs that put the second mode just above the 3ω resonance,
stiff heavy wings — and unstable periodic orbits that look better than all of them. :func:`search`:

1. solves from a grid of designs over the box (log-spaced, the centres of ``levels`` equal cells per
   variable) × a list of start kinematics, in worker processes (:func:`flapopt.ocp.parallel.solve_many`) —
   or, with ``confirm``, from seeded random designs (log-uniform in the box) paired with the start kinematics
   in turn, stopping once the best stable design has been reached by ``confirm`` starts (the same power and
   design to :data:`SAME_DESIGN_RTOL`), at most the grid's number of starts (the rule of
   :func:`flapopt.design.hover_search.global_search`; deterministic for a seed, whatever the workers);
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

:func:`rank_materials` does this for every material pair and ranks them (successful designs by P_RMS first);
:func:`search_report` says how sure the search is (starts run, starts at the best, the best few distinct designs,
the best power against the number of starts) and :func:`references` gives the three rigid references of a
result, each with its Λ.
:func:`strain_front` (ε-constraint on ``strain_limit_factor``, :func:`flapopt.ocp.epsilon_constraint`) and
:func:`mass_curve` (membrane thickness fixed along a grid, :func:`flapopt.ocp.sweep`) are the trade curves
of ``problems/wing_design.py``.
"""

from __future__ import annotations

import dataclasses
import itertools
import math
import os
import time

import numpy as np

from flapopt.design.skeleton import DEG
from flapopt.design.wing_design import WingDesignProblem, summarise
from flapopt.design.wing_structure import MATERIAL_PAIRS
from flapopt.errors import InputError
from flapopt.fem.design_map import progress_bar
from flapopt.ocp import Solution, epsilon_constraint, sweep
from flapopt.ocp.parallel import solve_many
from flapopt.ocp.restoration import give_up_limits

START_KINEMATICS = ({"roll_amplitude": 60 * DEG, "pitch_amplitude": 45 * DEG, "pitch_phase": math.pi / 2},
                    {"roll_amplitude": 60 * DEG, "pitch_amplitude": 60 * DEG, "pitch_phase": math.pi / 2},
                    {"roll_amplitude": 59 * DEG, "pitch_amplitude": 68 * DEG, "pitch_phase": 1.6},
                    {"roll_amplitude": 75 * DEG, "pitch_amplitude": 70 * DEG, "pitch_phase": 1.75})
"""Default start kinematics (rad): Table 4.1's, Table 4.1's stroke with a 60° pitch amplitude, the Table 5.2
optimum, and a wider stroke (the small insects' optima lie there: 75°, 70°)."""
SAME_DESIGN_RTOL = {"power": 1e-6, "design": 1e-4}
"""Two stable solves found the same design when their P_RMS (NLP) agree to ``power`` and every structural design
variable to ``design`` (relative): Ipopt's optima from different starts in one basin agree to ~1e-8 in power
and ~1e-6 in the design (tol 1e-10 in scaled units), distinct local optima of the co-design differ by ≥ 1e-3."""
START_GIVE_UP = {"max_restorations": 6, "max_restoration_iterations": 10}
"""When :func:`search` gives up on a grid or random start (:mod:`flapopt.ocp.restoration`; ``give_up=None`` solves
every start to Ipopt's own end): as Ipopt's restoration phase begins for the 6th time, or when one restoration
phase takes more than 10 iterations. Many cold starts over a design box cannot reach a feasible point (a wing near
or below its resonance deflects beyond the peak bound, and no feasible wing lies between it and the stiff side);
Ipopt takes 40–300 iterations to call them infeasible. Measured 2026-12-21 on the 252 cold starts of the scale
study (fast and full, three insects) and of ``problems/wing_design.py --materials mylar+cfrp``: 121 did not
converge, 648 of the 975 CPU-s of all their solves; 121 of the 131 that converged stayed within both limits, and
each of the other 10 reached a design that starts within the limits reached too, so no search's best design
changed (its count of starts at the best can be lower). The limits save about 40 % of those solves' CPU.
A start within both limits is solved bit for bit as without them (``tests/test_restoration_limit.py``)."""
SWEEP_GIVE_UP = {"max_restorations": 6}
"""When the trade curves (:func:`mass_curve`, :func:`strain_front`, the deflection sensitivity of
``problems/wing_design.py``) give up on a warm-started point: as Ipopt's restoration phase begins for the 6th time. A
curve that marches into an infeasible region (a membrane too thin for the deflection bound, a strain margin no
wing reaches) otherwise spends 200–500 iterations on each point there and on each bisection retry: 166 of the
248 CPU-s of ``problems/wing_design.py --materials mylar+cfrp``'s solves (measured 2026-12-21). Of the 99 warm
solves that converged in that run and in the scale study none had more than one restoration phase (one had a
phase of 14 iterations, so the phase length is not limited here)."""
MASS_CURVE_MAX_ITER = 200
"""Ipopt iterations of one point of :func:`mass_curve` (a warm start from the neighbouring thickness; a point that
fails is retried through bisections of the step). Of the 92 mass-curve solves of ``problems/wing_design.py
--deflection-bound rms`` (five material pairs, measured 2026-12-21) the 34 that failed cost 185 of their 264 CPU-s,
most after 200–500 iterations; the converged ones took 5–177 iterations but three (337–385). With this limit
the run's summary — every mass curve, the design, the references, the strain front — is identical bit for bit,
with the RMS bound and with the default peak bound, and the RMS run took 3 min 36 s instead of 4 min 54 s
(warm caches, two workers)."""
BEST_DESIGNS = 5
"""Distinct designs listed by :func:`search_report` (best first)."""
HARMONIC = ("roll_amplitude", "pitch_amplitude", "pitch_phase", "deviation_amplitude", "deviation_phase")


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
    coarse, coarse_problem : Solution, WingDesignProblem
        The best start at the search's grid and map, before the refinement.
    starts_planned : int
        Starts the search could have run (the grid's number less ``starts_skipped``; fewer ran when ``confirm``
        stopped it).
    confirm : int or None
        The stopping rule's count (None: every planned start ran).
    starts_skipped : int
        Grid or random starts left out by ``min_frequency_ratio`` (:func:`search`).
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
    starts_planned: int = 0
    confirm: int | None = None
    starts_skipped: int = 0

    @property
    def success(self) -> bool:
        return bool(self.best is not None and self.best.success)


STIFF_START_RATIO = 0.8
"""The abstract ω₁ knob's branch runs from the box's stiff end down to this × ω (softer orbits are unstable: the
rule of :func:`flapopt.design.hover_search.global_search`). The grid and random starts keep the whole box: a start
below it can still converge above it — tried 2026-12-20 with the grid inside the branch's range, the hawkmoth's
abstract knob under the peak deflection bound lost its best optimum (ω₁ 126.45 Hz, 0.052217 W, reached only from
the 48.6 Hz grid start) for the 500 Hz bound's 0.052553 W."""


def start_box(problem: WingDesignProblem, parameters: dict | None = None, *, branch: bool = False) -> dict:
    """The box the search's starts are drawn from (SI), {name: (lower, upper)}: the design box; with ``branch``
    the range of the one-knob branch (the natural frequency from :data:`STIFF_START_RATIO` × ω up)."""
    out = {}
    for v in problem.source.variables:
        lo = v.lower
        if branch and v.name == "natural_frequency":
            f = (parameters or problem.parameters())["frequency_hz"]
            lo = min(max(lo, STIFF_START_RATIO * 2 * math.pi * f), v.upper)
        out[v.name] = (lo, v.upper)
    return out


def design_grid(problem: WingDesignProblem, levels: int, parameters: dict | None = None) -> list[dict]:
    """Designs at the centres of ``levels`` equal log-cells per design variable of :func:`start_box` (SI)."""
    if isinstance(levels, bool) or int(levels) != levels or not 1 <= levels <= 12:
        raise InputError(f"levels must be an integer in 1..12, got {levels!r}")
    box = start_box(problem, parameters)
    fr = (np.arange(levels) + 0.5) / levels
    pts = []
    for combo in itertools.product(fr, repeat=len(box)):
        pts.append({k: float(lo * (hi / lo) ** c) for (k, (lo, hi)), c in zip(box.items(), combo, strict=True)})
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
           branch_kinematics=None, confirm: int | None = None, seed: int = 0,
           give_up: dict | None = START_GIVE_UP, min_frequency_ratio: float | None = None,
           recheck: bool = True) -> DesignResult:
    """The best stable co-designed wing of one problem (see the module notes).

    Parameters
    ----------
    problem : WingDesignProblem
    levels : int
        Grid levels per design variable (``levels``ⁿᵛ design starts, each with every start kinematics); with
        ``confirm`` the most starts the search runs (``levels``ⁿᵛ × ``len(kinematics)``).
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
    confirm : int, optional
        Stop once the best stable design has been reached by this many starts (:data:`SAME_DESIGN_RTOL`), after at
        least one start per start kinematics; the starts are then seeded random designs (log-uniform in the box),
        start i with ``kinematics[i % len(kinematics)]``. None (default): the whole grid, in grid order.
    seed : int
        Seed of the random designs (``confirm`` only).
    give_up : dict, optional
        When to give up on a start (:data:`START_GIVE_UP`, the keywords ``max_restorations`` and
        ``max_restoration_iterations`` of :meth:`flapopt.ocp.Collocation.solve`); None: every start runs to Ipopt's
        own end.
    min_frequency_ratio : float, optional
        Leave out the grid (or random) start designs whose first natural frequency, from the design map at the
        start design, is below this × the wingbeat frequency (:func:`stiff_designs`); None (default): every start.
        Under the peak deflection bound a buildable start below resonance almost never becomes feasible
        (:data:`flapopt.studies.scale_study.STIFF_GRID_RATIO` has the data); the abstract knob's can
        (:data:`STIFF_START_RATIO`), so this is a per-study choice, not a default.
    recheck : bool
        Re-check the best design as built (:func:`flapopt.design.wing_design.summarise`: ``summary`` and the
        solution's ``checks["as_built"]``); False leaves ``summary`` None for the caller to fill
        (:func:`rank_materials` runs the re-checks of all pairs in parallel).
    """
    if not refine_factor > 1.0:
        raise InputError(f"refine_factor must be > 1, got {refine_factor!r}")
    if confirm is not None and (isinstance(confirm, bool) or int(confirm) != confirm or confirm < 1):
        raise InputError(f"confirm must be an integer >= 1 or None, got {confirm!r}")
    limits = give_up_limits(give_up)
    t0 = time.perf_counter()
    pars = problem.parameters(**(parameters or {}))
    kinematics = [dict(k) for k in kinematics]
    grid = design_grid(problem, levels, pars)
    if confirm is None or not problem.source.variables:
        tasks = [(dv, dict(k)) for dv in grid for k in kinematics]
    else:
        tasks = [(dv, dict(kinematics[i % len(kinematics)]))
                 for i, dv in enumerate(random_designs(problem, len(grid) * len(kinematics), seed, pars))]
    kept = stiff_designs(problem, [dv for dv, _ in tasks], min_frequency_ratio, pars)
    skipped, tasks = len(tasks) - len(kept), [tasks[i] for i in kept]
    planned = len(tasks)
    minimum = len(kinematics)

    def solve(task):  # the starts are compared by objective and stability; the best is re-checked below
        dv, kin = task
        return problem.solve(problem.start(design=dv, parameters=pars, **kin), parameters=pars, max_iter=max_iter,
                             recheck=False, **limits)

    with progress_bar(f"co-design {problem.material}", total=planned, unit="start") as bar:
        def stop(sols):  # evaluated on the ordered prefix: the outcome depends on the tasks only
            bar.update(1)
            if confirm is None or len(sols) < minimum:
                return False
            recs = [_record(problem, x, *t) for x, t in zip(sols, tasks, strict=False)]
            return _at_best(recs) >= confirm

        sols = solve_many(solve, tasks, nlp=problem.nlp, workers=workers, stop=stop)
    cands = [_record(problem, s, dv, kin) for s, (dv, kin) in zip(sols, tasks, strict=False)]
    if len(problem.source.variables) == 1:
        for kin in (kinematics if branch_kinematics is None else branch_kinematics):
            cands += _branch(problem, pars, dict(kin), branch_points or max(12, 3 * levels), max_iter)
    stable = [c for c in cands if c["stable"]]
    if not stable:
        return DesignResult(problem.material, problem, None, None, cands, 0, time.perf_counter() - t0,
                            starts_planned=planned, confirm=confirm, starts_skipped=skipped)
    best_c = min(stable, key=lambda c: c["objective"])
    best, prob, n_ref = best_c["result"], problem, 0
    coarse = best
    if refine and problem.design == "structure":
        best, prob, n_ref = _refine(problem, best, pars, refine_factor, max_iter, refine_intervals)
    summary = summarise(prob, best, n_times=n_times) if recheck else None
    return DesignResult(problem.material, prob, best, summary, cands, n_ref, time.perf_counter() - t0, coarse,
                        problem, starts_planned=planned, confirm=confirm, starts_skipped=skipped)


def random_designs(problem: WingDesignProblem, count: int, seed: int, parameters: dict | None = None) -> list[dict]:
    """``count`` designs drawn log-uniformly in :func:`start_box` (SI), reproducible for a seed."""
    rng = np.random.default_rng(seed)
    box = start_box(problem, parameters)
    return [{k: float(lo * (hi / lo) ** rng.uniform()) for k, (lo, hi) in box.items()} for _ in range(count)]


def stiff_designs(problem: WingDesignProblem, designs: list[dict], min_ratio: float | None,
                  parameters: dict | None = None) -> list[int]:
    """Indices of the designs whose first natural frequency ω₁ (the design map's,
    :meth:`WingDesignProblem.evaluate_structure`) is at least ``min_ratio`` × the wingbeat frequency ω, in their
    order; if none is, those of the highest ω₁ (a search always runs). ``min_ratio`` None: every design.

    Raises
    ------
    InputError
        ``min_ratio`` not a finite number ≥ 0, or a problem without elastic modes (nothing to compare).
    """
    if min_ratio is None:
        return list(range(len(designs)))
    if isinstance(min_ratio, bool) or not isinstance(min_ratio, (int, float)) or not 0.0 <= min_ratio < math.inf:
        raise InputError(f"min_frequency_ratio must be a finite number >= 0 or None, got {min_ratio!r}")
    if not problem.n_modes:
        raise InputError(f"min_frequency_ratio needs a design with elastic modes; {problem.material!r} has none")
    omega = 2 * math.pi * (parameters or problem.parameters())["frequency_hz"]
    seen: dict = {}  # the grid repeats each design once per start kinematics: evaluate the map once per design
    for dv in designs:
        key = tuple(sorted(dv.items()))
        if key not in seen:
            seen[key] = float(problem.evaluate_structure(dv)["omega"][0])
    w1 = np.array([seen[tuple(sorted(dv.items()))] for dv in designs])
    keep = np.flatnonzero(w1 >= min_ratio * omega)
    if not keep.size and w1.size:
        keep = np.flatnonzero(w1 == w1.max())
    return keep.tolist()


def same_design(a: dict, b: dict, rtol: dict = SAME_DESIGN_RTOL) -> bool:
    """Two converged candidates (:func:`search`'s records) found the same design: P_RMS (NLP) and every design
    variable agree to ``rtol`` (relative, :data:`SAME_DESIGN_RTOL`)."""
    if abs(a["power_rms_nlp_W"] - b["power_rms_nlp_W"]) > rtol["power"] * abs(b["power_rms_nlp_W"]):
        return False
    return all(abs(a["design"][k] - v) <= rtol["design"] * abs(v) for k, v in b["design"].items())


def _at_best(cands: list) -> int:
    """Stable candidates at the same design as the best stable one (0 without any)."""
    stable = [c for c in cands if c["stable"]]
    if not stable:
        return 0
    best = min(stable, key=lambda c: c["objective"])
    return sum(same_design(c, best) for c in stable)


def distinct_designs(cands: list, rtol: dict = SAME_DESIGN_RTOL) -> list[dict]:
    """The stable candidates clustered by :func:`same_design`, best first: each cluster's best record and
    ``count`` (starts that reached it), ``first_start`` (index of the first)."""
    out: list[dict] = []
    order = sorted((i for i, c in enumerate(cands) if c["stable"]), key=lambda i: cands[i]["objective"])
    for i in order:
        c = cands[i]
        for o in out:
            if same_design(c, o["record"], rtol):
                o["count"] += 1
                o["first_start"] = min(o["first_start"], i)
                break
        else:
            out.append({"record": c, "count": 1, "first_start": i})
    return out


def search_report(result: DesignResult, *, best: int = BEST_DESIGNS) -> dict:
    """How sure a :func:`search` is (the ``search`` keys of ``problems/wing_design.py --json``).

    Returns
    -------
    dict: ``starts_run``, ``starts_planned``, ``starts_skipped`` (left out by ``min_frequency_ratio``), ``confirm``,
    ``starts_converged``, ``starts_stable``,
    ``starts_at_best`` (stable starts at the best design, :data:`SAME_DESIGN_RTOL`), ``tolerance``,
    ``best_designs`` (the best ``best`` distinct stable designs at the search's grid and map: material, design
    in m and µm, P_RMS (NLP, W), wing mass, ω_k/2π, starts that reached it, first start), and
    ``best_power_by_start`` (P_RMS of the best stable design so far after each start, NaN before the first: the
    convergence curve; it moves to another design only, not by round-off among starts at one design) and
    ``power_by_start`` (each start's P_RMS, NaN if not stable). "Best" is the least objective (P_RMS for the default
    objective).
    """
    cands = result.candidates
    designs = distinct_designs(cands)
    rows = []
    for d in designs[:best]:
        c = d["record"]
        rows.append({"material": result.material, "design": {**{f"{k}_m": v for k, v in c["design"].items()},
                                                             **{f"{k}_um": 1e6 * v for k, v in c["design"].items()}},
                     "power_rms_nlp_W": c["power_rms_nlp_W"], "wing_mass_kg": c["wing_mass_kg"],
                     "natural_frequencies_hz": c["natural_frequencies_hz"], "floquet_max_abs": c["floquet_max_abs"],
                     "starts": d["count"], "first_start": d["first_start"]})
    curve, cur = [], None
    for c in cands:  # the running best moves only to another (better) design, not by round-off within one
        if c["stable"] and (cur is None or (c["objective"] < cur["objective"] and not same_design(c, cur))):
            cur = c
        curve.append(math.nan if cur is None else cur["power_rms_nlp_W"])
    return {"material": result.material, "starts_run": len(cands), "starts_planned": result.starts_planned,
            "starts_skipped": result.starts_skipped, "confirm": result.confirm,
            "starts_converged": sum(bool(c["converged"]) for c in cands),
            "starts_stable": sum(bool(c["stable"]) for c in cands), "starts_at_best": designs[0]["count"] if designs
            else 0, "tolerance": dict(SAME_DESIGN_RTOL), "best_designs": rows, "best_power_by_start": curve,
            "power_by_start": [c["power_rms_nlp_W"] if c["stable"] else math.nan for c in cands],
            "intervals": result.coarse_problem.nlp.N if result.coarse_problem is not None else result.problem.nlp.N}


REFERENCES = ("reference_rigid", "same_mass_rigid", "frozen_rigid")
"""The three rigid references of a co-designed wing (:func:`references`), the fair comparison second."""


def references(result: DesignResult, reference_rigid: DesignResult | None, *, kinematics=START_KINEMATICS,
               workers: int | None = 1, n_times: int = 1000) -> dict:
    """The three rigid references of a co-design result, each with its compliance ratio Λ = P_RMS,ref / P_RMS.

    P_RMS is the designed wing's as built (``result.summary["power_rms_W"]``: fresh FE, CVODES); every
    reference's P_RMS is its own time-domain value (CVODES, the rigid wing):

    ``reference_rigid``
        The reference definition's rigid wing (for the hawkmoth the dissertation's Table 5.1 wing, 46.6 mg) at its
        own optimum kinematics (``reference_rigid``: the :func:`search` of ``design="rigid"`` on the reference
        definition). Λ > 1: the designed wing needs less power than the reference wing as the dissertation flies it.
    ``same_mass_rigid``
        A rigid wing with the designed wing's mass and inertia (its definition, the same fuselage, lift = the same
        weight) at *its own* optimum kinematics: the fair comparison — what a designer could build instead at the
        same mass. Searched from the designed wing's kinematics and ``kinematics`` at the result's grid.
    ``frozen_rigid``
        The same wing made rigid on the designed wing's kinematics (the seed's Eq. 5.6 Λ, ``compliance_ratio``).
        These kinematics lift the same weight with the rigid wing (the model's loads are those of the undeformed
        wing; ``lift_to_weight`` is the rigid wing's own, re-simulated), so they are a feasible point of the
        ``same_mass_rigid`` problem: P_same_mass ≤ P_frozen at one grid (``power_rms_nlp_W``).

    Returns
    -------
    dict name -> {``name``, ``description``, ``power_rms_W``, ``compliance_ratio``, ``wing_mass_kg``,
    ``lift_to_weight``, ``power_rms_nlp_W`` (the NLP's, at ``intervals``), ``intervals``, ``success``, and the
    kinematics (deg, rad)}; ``None`` entries where a reference has no successful solve.
    """
    from flapopt.analysis.wingbeat import evaluate_wingbeat
    from flapopt.model.wing import Wing

    if result.summary is None:
        raise InputError("references: the search found no design")
    s, prob, sol = result.summary, result.problem, result.best
    p = s["power_rms_W"]
    out: dict = {}

    def entry(name, description, power, mass, lift, power_nlp, intervals, success, summary=None):
        row = {"name": name, "description": description, "power_rms_W": power, "compliance_ratio": power / p,
               "wing_mass_kg": mass, "lift_to_weight": lift, "power_rms_nlp_W": power_nlp, "intervals": intervals,
               "success": success}
        if summary is not None:
            row.update({k: summary[k] for k in ("roll_amplitude_deg", "pitch_amplitude_deg", "pitch_phase_rad",
                                                "deviation_amplitude_deg", "deviation_phase_rad")})
        return row

    r = reference_rigid
    out["reference_rigid"] = None if r is None or r.summary is None else entry(
        "reference_rigid", f"rigid {prob.reference.name} wing (the reference definition's mass), its own optimum "
        "kinematics", r.summary["power_rms_W"], r.summary["wing_mass_kg"], r.summary["lift_to_weight"],
        r.summary["power_rms_nlp_W"], r.problem.nlp.N, r.success, r.summary)
    designed = prob.definition_at(sol)  # its flier: the fuselage + two designed wings
    # a few solves of a small NLP: interpreted kernels (the compiled ones' numbers to round-off) spare a C compile
    rigid = WingDesignProblem(designed, design="rigid", spec=prob.spec, intervals=prob.nlp.N,
                              degree=prob.nlp.scheme.degree, kernels="interpreted")
    own = {k: float(sol.variables[k]) for k in HARMONIC}
    same = search(rigid, levels=1, kinematics=[own, *kinematics], workers=workers, n_times=n_times,
                  parameters={"damping_ratio": float(sol.parameters["damping_ratio"])})
    out["same_mass_rigid"] = None if same.summary is None else entry(
        "same_mass_rigid", "rigid wing of the designed wing's mass and inertia, its own optimum kinematics (the "
        "fair comparison)", same.summary["power_rms_W"], same.summary["wing_mass_kg"],
        same.summary["lift_to_weight"], same.summary["power_rms_nlp_W"], rigid.nlp.N, same.success, same.summary)
    # the same wing made rigid, frozen kinematics: its lift re-simulated on the rigid wing
    mp = designed.mass_properties()
    wb = evaluate_wingbeat(Wing(designed.planform, mp, None, designed.name), prob.kinematics_of(sol),
                           designed.flier.coefficients, body_mass=s["total_mass_kg"], n_times=n_times,
                           added_mass=prob.spec.added_mass)
    out["frozen_rigid"] = entry(
        "frozen_rigid", "the designed wing made rigid (same mass and inertia) on the designed wing's kinematics",
        s["power_rms_rigid_W"], s["wing_mass_kg"], wb.summary["lift_to_weight"], s["power_rms_rigid_nlp_W"],
        prob.nlp.N, bool(result.success), s)
    return out


def _branch(problem: WingDesignProblem, pars: dict, kin: dict, points: int, max_iter: int) -> list[dict]:
    """The one design variable fixed along a log grid from its upper end down (kinematics re-optimised,
    warm-started), then released from every stable local minimum of that curve."""
    v = problem.source.variables[0]
    low, high = start_box(problem, pars, branch=True)[v.name]
    grid = np.geomspace(high, low, points)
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
    """Re-solve on a design map of a small box around ``sol``'s design (re-centred if it hits its edge), with
    interpreted kernels unless the problem names its own (each refined box is a new NLP solved one to three times:
    its C compile took about 11 s, the solve about 1 s; the two kinds agree to round-off)."""
    full = {v.name: (v.lower, v.upper) for v in problem.source.variables}
    cur, prob, n = sol, problem, 0
    extra = {} if intervals is None else {"intervals": int(intervals)}
    if problem.kernels is None:  # solved once to three times: a C compile would cost more
        extra["kernels"] = "interpreted"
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


def warm_caches(definition, options: list[dict], *, workers: int | None = 1) -> None:
    """Build ``WingDesignProblem(definition, **o)`` for every ``o`` in forked worker processes, for what they leave
    on disk: the design maps and FE modes (:mod:`flapopt.cache`) and the compiled kernels. The problems built here
    afterwards load them instead of building them one after another while the other cores wait (a cold hawkmoth
    material pair: about 6 s of design map and 11-16 s of C compile). The material pairs differ only in numbers,
    so their kernels share one library (:func:`flapopt.ocp.kernels.lift_constants`), compiled once by the first
    worker that reaches it. The caches hold exact copies, so the problems are the same as without this; with one
    worker, one problem or no ``fork`` nothing is done.
    """
    import multiprocessing as mp
    import tempfile

    from flapopt.errors import CompilerUnavailable
    from flapopt.ocp.transcription import kernel_mode

    def build(o) -> None:
        if kernel_mode(o.get("kernels")) != "compiled":
            WingDesignProblem(definition, **o)
            return
        # problems that differ only in numbers (the materials) share one library: the first worker to reach a
        # structure compiles it, the others go on to their next problem
        kernels = WingDesignProblem(definition, **{**o, "kernels": "interpreted"}).nlp.kernels
        if kernels is None:
            return
        try:
            os.close(os.open(os.path.join(claims, kernels.key()), os.O_CREAT | os.O_EXCL | os.O_WRONLY))
        except FileExistsError:
            return
        try:
            kernels.build_library()
        except CompilerUnavailable:
            return  # the problem built afterwards falls back to interpreted kernels, and says so

    options = [dict(o) for o in options]
    # without fork parallel_map would build here, and every problem would be built twice
    if len(options) > 1 and workers != 1 and "fork" in mp.get_all_start_methods():
        with tempfile.TemporaryDirectory() as claims:
            parallel_map(build, options, workers=workers)


def _recheck_task(item) -> tuple:
    """(summary, the solution's ``as_built`` check) of ``summarise(problem, best)``: plain data, so a worker process
    can run it (the check is recorded on the parent's solution with :meth:`~flapopt.ocp.Solution.add_check`)."""
    problem, best, n_times = item
    summary = summarise(problem, best, n_times=n_times)
    return summary, best.checks["as_built"]


def rank_materials(definition, pairs=None, *, problem_options: dict | None = None, warm: bool = True,
                   **search_options) -> list:
    """:func:`search` for every material pair (default all of :data:`MATERIAL_PAIRS`), ranked.

    With several ``workers`` (a :func:`search` option) the problems' caches are first warmed in parallel
    (:func:`warm_caches`; ``warm=False`` when the caller has done so), and the as-built re-checks of the best designs
    (fresh FE, CVODES: several seconds each) run in parallel after the searches; the results are those of one
    :func:`search` per pair.

    Returns
    -------
    list of DesignResult: successful designs by increasing P_RMS (time domain), then the rest.
    """
    pairs = list(MATERIAL_PAIRS) if pairs is None else list(pairs)
    if not pairs:
        raise InputError("rank_materials needs at least one material pair")
    workers = search_options.get("workers", 1)
    if warm:
        warm_caches(definition, [{"materials": p, **(problem_options or {})} for p in pairs], workers=workers)
    found = []
    for pair in pairs:
        prob = WingDesignProblem(definition, pair, **(problem_options or {}))
        found.append(search(prob, **{**search_options, "recheck": False}))
    todo = [r for r in found if r.best is not None]
    n_times = search_options.get("n_times", 1000)
    done = iter(parallel_map(_recheck_task, [(r.problem, r.best, n_times) for r in todo], workers=workers))
    out = []
    for r in found:
        if r.best is not None:
            summary, check = next(done)
            r.best.add_check("as_built", check["passed"], **{k: v for k, v in check.items() if k != "passed"})
            r = dataclasses.replace(r, summary=summary)
        out.append(r)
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
                              on_solution=on, give_up=SWEEP_GIVE_UP)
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


def mass_curve(problem: WingDesignProblem, sol: Solution, thicknesses=None, *, points: int = 9,
               branch: str = "both") -> list[dict]:
    """P_RMS against wing mass: the membrane thickness fixed along a grid across the box (strut, kinematics
    re-optimised), continued from ``sol`` (:func:`flapopt.ocp.sweep`), each point within
    :data:`MASS_CURVE_MAX_ITER` iterations (a failed point is retried by bisection of the step).

    The continuation marches up and down from the grid value nearest to ``sol``'s thickness (the anchor), each
    direction warm-started from the anchor's solve; ``branch="up"`` / ``"down"`` returns one direction only (with
    the anchor): the two are independent, so :func:`mass_curves` runs them in parallel with the same results.

    Returns
    -------
    list of dict: ``membrane_thickness_m``, ``wing_mass_kg``, ``power_rms_W`` (NLP), ``stable``, ``converged``,
    sorted by thickness.
    """
    if "membrane_thickness" not in problem.design_names:
        raise InputError("mass_curve needs membrane_thickness among the design variables")
    if branch not in ("both", "up", "down"):
        raise InputError(f"branch must be 'both', 'up' or 'down', got {branch!r}")
    v = next(x for x in problem.source.variables if x.name == "membrane_thickness")
    vals = np.geomspace(v.lower, v.upper, points) if thicknesses is None else np.asarray(thicknesses, float)
    anchor = float(vals[np.argmin(np.abs(vals - float(sol.variables["membrane_thickness"])))])
    if branch == "up":
        vals = vals[vals >= anchor]
    elif branch == "down":
        vals = vals[vals <= anchor]
    sols = sweep(problem.nlp, "membrane_thickness", vals, start=sol, how="fix", anchor=anchor,
                 parameters=dict(sol.parameters), ok=lambda r: r.converged, give_up=SWEEP_GIVE_UP,
                 max_iter=MASS_CURVE_MAX_ITER)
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


def mass_curves(items: dict, *, workers: int | None = 1, points: int = 9) -> dict:
    """:func:`mass_curve` of several problems, both directions of each in parallel (:func:`parallel_map`).

    Parameters
    ----------
    items : dict
        name -> (problem, solution).

    Returns
    -------
    dict name -> rows, the same rows as ``mass_curve(problem, solution)`` (each direction is its own continuation
    from the anchor, as there).
    """
    # the longest first: towards thin membranes most solves fail and are retried (15-65 s against 1-5 s up)
    tasks = [(name, b) for b in ("down", "up") for name in items]
    parts = dict(zip(tasks, parallel_map(lambda t: mass_curve(*items[t[0]], points=points, branch=t[1]), tasks,
                                         workers=workers), strict=True))
    return {name: join_branches(parts[name, "up"], parts[name, "down"]) for name in items}


def join_branches(up: list[dict], down: list[dict]) -> list[dict]:
    """The rows of ``mass_curve(..., branch="up")`` and ``"down"`` as one curve sorted by thickness (the anchor,
    in both, once: the same solve)."""
    return sorted(down[:-1] + up, key=lambda r: r["membrane_thickness_m"])


_MAP_JOB: dict = {}


def _map_run(i: int):
    return _MAP_JOB["fn"](_MAP_JOB["tasks"][i])


def parallel_map(fn, tasks, *, workers: int | None = 1) -> list:
    """``[fn(task) for task in tasks]`` in forked worker processes (results in task order), for work whose results
    are plain data (rows of numbers) rather than one :class:`~flapopt.ocp.Solution`
    (:func:`flapopt.ocp.parallel.solve_many` for those). The workers inherit the built problems; without ``fork``
    or with one worker the tasks run here."""
    import multiprocessing as mp

    from flapopt.ocp.parallel import default_workers, worker_signals

    tasks = list(tasks)
    workers = default_workers() if workers is None else max(1, int(workers))
    if workers == 1 or len(tasks) <= 1 or "fork" not in mp.get_all_start_methods():
        return [fn(t) for t in tasks]
    _MAP_JOB.update(fn=fn, tasks=tasks)
    try:
        with mp.get_context("fork").Pool(min(workers, len(tasks)), initializer=worker_signals) as pool:
            return list(pool.imap(_map_run, range(len(tasks))))
    finally:
        _MAP_JOB.clear()
