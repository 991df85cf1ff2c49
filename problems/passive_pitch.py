"""Hover at minimum RMS power with a passive pitch hinge, compared with active pitch (Table 5.2 problem).

    python problems/passive_pitch.py [--intervals 40] [--degree 3] [--stability-margin 0.05 | --no-stability-constraint]
                                     [--out results/passive_pitch] [--json] [--no-figures]

Same insect (Table 5.1 hawkmoth), same objective (P_RMS of the drive, lift = weight), one table: active
pitch (flapopt's hover optimum, the seed's Table 5.2 problem) vs passive pitch, rigid vs elastic wing,
for the Table 5.1 pitch axis (mid-chord, x_s = 0) and for a pitch axis on the root leading edge
(x_s = b, as the Ch. 4 wing). The passive rows are optimised subject to Floquet stability (every multiplier
|μ| ≤ 1 − margin, a constraint of the NLP); ``--no-stability-constraint`` gives the unconstrained optima
(the numbers before 2026-12-20). The headline (top-level JSON keys) is the passive, leading-edge, elastic
optimum; ``comparison`` holds every row. Writes results/passive_pitch/: summary.json, figures.

For batches (flapopt batch) the module exposes ``build_problem(**settings)``.
"""

from __future__ import annotations

import json
import math
import multiprocessing as mp
import os
import signal
import sys

import numpy as np

from flapopt.cli._script import (
    DEGREE_RANGE,
    MAX_INTERVALS,
    MIN_INTERVALS,
    Parser,
    check_intervals,
    figures_flag,
    output_directory,
    run,
    save_figure,
    with_provenance,
    write_text,
)
from flapopt.design.declarations import batch_parameter_info, grid_rules
from flapopt.design.hover import HoverProblem, HoverSpec
from flapopt.design.hover import summarise as hover_summary
from flapopt.design.passive_pitch import (
    AXES,
    PassivePitchProblem,
    PassivePitchSpec,
    hawkmoth_with_axis,
    summarise,
)
from flapopt.model.hinge import ArticulatedWingModel
from flapopt.ocp.parallel import default_workers
from flapopt.plotting import legend_if_any
from flapopt.progress import progress

SEED_TABLE_5_2 = {"configuration": "seed Table 5.2 (active pitch, mid-chord, elastic)", "roll_amplitude_deg": 59.5,
                  "pitch_amplitude_deg": 68.7, "pitch_phase_rad": 1.58, "natural_frequency_hz": 84.6}
STABLE_MID_CHORD_START = {"roll_amplitude": math.radians(62.5), "pitch_amplitude": math.radians(71.0),
                          "pitch_phase": 2.1, "natural_frequency": 2 * math.pi * 300.0, "hinge_damping": 0.0}
"""Start of the mid-chord passive rows with the stability constraint (rad, rad/s, N·m·s/rad; the hinge
stiffness at its lower bound): near the rigid wing's stable optimum. From the unconstrained rows' start
the elastic wing does not converge within 300 iterations; the rigid wing reaches the same optimum from both."""
KERNELS = os.environ.get("FLAPOPT_KERNELS", "interpreted")
"""How the rows' NLPs are evaluated (:mod:`flapopt.ocp.kernels`): each of the eight rows is a problem of its own,
solved once, so compiled kernels would pay ``cc`` eight times for a single solve each. Measured 2026-12-20 on the
2-core machine with a cold cache (load ≈ 4, one process): the default run took 35 s interpreted against 111 s
compiled, with ``--no-stability-constraint`` 16 of its 22 s compiled were the compiler's; both evaluate the same
NLP and gave the same summary bit for bit. ``FLAPOPT_KERNELS=compiled`` compiles (worth it only with a warm
cache)."""
ROW_KEYS = ("success", "power_rms_W", "lift_to_weight", "roll_amplitude_deg", "pitch_amplitude_deg", "pitch_phase_rad",
            "natural_frequency_hz", "hinge_stiffness_Nm_per_rad", "roll_torque_rms_Nm", "floquet_max_abs",
            "active_bounds", "reasons")


def parse_args(argv=None):
    p = Parser(description=__doc__.splitlines()[0])
    p.add_argument("--intervals", type=int, default=40, help="collocation intervals (2..2000)")
    p.add_argument("--degree", type=int, default=3, help="Radau collocation degree (1..9)")
    p.add_argument("--stability-margin", type=float, default=PassivePitchSpec.stability_margin,
                   help="passive rows: every Floquet multiplier |mu| <= 1 - margin, a constraint of the NLP "
                   "(0 <= margin < 1)")
    p.add_argument("--no-stability-constraint", action="store_true",
                   help="passive rows without the stability constraint (unstable optima are then reported as failures)")
    p.add_argument("--workers", type=int, default=None,
                   help="processes for the independent rows (default: the machine's cores, env FLAPOPT_WORKERS; "
                   "1: one after the other)")
    p.add_argument("--out", default="results/passive_pitch", help="output directory")
    figures_flag(p, "skip the figures")
    p.add_argument("--json", action="store_true", help="print the summary as JSON")
    a = p.parse_args(argv)
    check_intervals(p, a.intervals, a.degree)
    if not (math.isfinite(a.stability_margin) and 0.0 <= a.stability_margin < 1.0):
        p.error(f"--stability-margin must lie in [0, 1), got {a.stability_margin!r}")
    a.margin = None if a.no_stability_constraint else a.stability_margin
    if a.workers is not None and a.workers < 1:
        p.error(f"--workers must be >= 1, got {a.workers}")
    a.workers = default_workers() if a.workers is None else a.workers
    return a


def active_row(axis: str, elastic: bool, intervals: int, degree: int) -> tuple[dict, object, object]:
    ins = hawkmoth_with_axis(axis)
    hp = HoverProblem(ins, HoverSpec(elastic=elastic), intervals=intervals, degree=degree,
                      ipopt_options={"ipopt.max_iter": 300}, kernels=KERNELS)
    sol = hp.solve(hp.start(roll_amplitude=math.radians(60), pitch_amplitude=math.radians(68), pitch_phase=1.6,
                            natural_frequency=2 * math.pi * 84.6))
    s = hover_summary(hp, sol) if sol.converged else {"success": False, "reasons": sol.reasons}
    if sol.converged:  # the roll torque that an actuator supplies along the optimum (pitch driven too)
        wing = hp.wing_at(sol)
        am = ArticulatedWingModel(wing, ins.coefficients, free=())
        t = np.arange(200) * sol.T / 200
        ev = hp.kinematics_of(sol).evaluate(t)
        n = am.n_modes
        q = np.atleast_2d(sol.sample("q", t)[1]).reshape(200, n) if n else np.zeros((200, 0))
        dq = np.atleast_2d(sol.sample("dq", t)[1]).reshape(200, n) if n else np.zeros((200, 0))
        w = wing.modes.natural_frequency if n else np.zeros(0)
        z = wing.modes.damping_ratio if n else np.zeros(0)
        res = am.function.map(200)(theta=ev["angles"].T, dtheta=ev["rates"].T, ddtheta=ev["accels"].T, q=q.T, dq=dq.T,
                                   omega_n=w, zeta=z)  # the other inputs (joint elements) zero
        tau = np.asarray(res["torque_required"], float).T  # (200, 3)
        s["roll_torque_rms_Nm"] = float(np.sqrt(np.mean(tau[:, 0] ** 2)))
        s["pitch_torque_rms_Nm"] = float(np.sqrt(np.mean(tau[:, 1] ** 2)))
    s["configuration"] = f"active pitch, {axis.replace('_', '-')} axis, {'elastic' if elastic else 'rigid'}"
    return s, hp, sol


def passive_row(axis: str, elastic: bool, intervals: int, degree: int,
                margin: float | None = PassivePitchSpec.stability_margin) -> tuple[dict, object, object]:
    spec = PassivePitchSpec(elastic=elastic, stability_margin=margin)
    pp = PassivePitchProblem(hawkmoth_with_axis(axis), spec, intervals=intervals, degree=degree,
                             ipopt_options={"ipopt.max_iter": 300}, kernels=KERNELS)
    if margin is not None and axis == "mid_chord":  # near the stable orbit (see STABLE_MID_CHORD_START)
        start = {**STABLE_MID_CHORD_START, "hinge_stiffness": spec.hinge_stiffness_bounds[0]}
    else:
        start = {"roll_amplitude": math.radians(50 if axis == "leading_edge" else 60),
                 "pitch_amplitude": math.radians(65), "pitch_phase": 1.6, "natural_frequency": 2 * math.pi * 84.6}
    sol = pp.solve(pp.start(**start))
    s = summarise(pp, sol)
    s["configuration"] = f"passive pitch, {axis.replace('_', '-')} axis, {'elastic' if elastic else 'rigid'}"
    return s, pp, sol


ROWS = tuple((kind, axis, elastic) for axis in AXES for elastic in (True, False) for kind in ("active", "passive"))
"""The comparison's rows (kind, axis, elastic), in table order."""
HEADLINE = (("active", "leading_edge", True), ("passive", "leading_edge", True))
"""Rows solved in this process: plotted, and the passive one is the headline whose solution is saved."""
_JOB: dict = {}


def solve_row(key, intervals: int, degree: int, margin) -> tuple[dict, object, object]:
    """(summary, problem, solution) of one row ``key`` = (kind, axis, elastic)."""
    kind, axis, elastic = key
    if kind == "active":
        return active_row(axis, elastic, intervals, degree)
    return passive_row(axis, elastic, intervals, degree, margin)


def _row_summary(key) -> dict:
    return solve_row(key, *_JOB["settings"])[0]


def _ignore_sigint() -> None:  # Ctrl-C is the parent's: it terminates the pool
    signal.signal(signal.SIGINT, signal.SIG_IGN)


def solve_rows(intervals: int, degree: int, margin, workers: int, then=None) -> dict:
    """key -> (summary, problem, solution) for every row of :data:`ROWS`.

    The rows are independent solves from fixed starts: all but :data:`HEADLINE` run in ``workers``
    forked processes while this process solves the headline rows, so the optima are those of a
    sequential run (problem and solution are None for the rows of a worker). ``then(done)`` is
    called once the headline rows are solved, while the workers still run (the figures)."""
    settings = (intervals, degree, margin)
    rest = [k for k in ROWS if k not in HEADLINE]
    done: dict = {}
    bar = lambda: progress(total=len(ROWS), desc="passive pitch rows", unit="row")  # noqa: E731
    if workers <= 1 or "fork" not in mp.get_all_start_methods():
        with bar() as b:
            for key in ROWS:
                done[key] = solve_row(key, *settings)
                b.update(1)
        if then is not None:
            then(done)
        return done
    _JOB["settings"] = settings
    try:  # the workers are forked before the bar exists (no tqdm thread or lock is copied)
        with mp.get_context("fork").Pool(min(workers, len(rest)), initializer=_ignore_sigint) as pool:
            pending = pool.map_async(_row_summary, rest, chunksize=1)
            with bar() as b:
                for key in HEADLINE:
                    done[key] = solve_row(key, *settings)
                    b.update(1)
                if then is not None:
                    then(done)
                for key, s in zip(rest, pending.get(), strict=True):
                    done[key] = (s, None, None)
                    b.update(1)
    finally:
        _JOB.clear()
    return done


def main(argv=None) -> int:
    args = parse_args(argv)
    out = output_directory(args.out)
    figures: list = []

    def draw(done):  # only the headline rows are drawn: while the other rows are still solved
        if not args.no_figures:
            figures.append(plot(out, done))

    done = solve_rows(args.intervals, args.degree, args.margin, args.workers, then=draw)
    keep = {key: done[key] for key in ROWS}
    rows = [SEED_TABLE_5_2] + [{"configuration": s["configuration"], **{k: s.get(k) for k in ROW_KEYS}}
                               for s, _, _ in keep.values()]
    head, pp, sol = keep[("passive", "leading_edge", True)]
    summary = dict(head)
    summary["comparison"] = rows
    summary["intervals"], summary["degree"] = args.intervals, args.degree
    summary["stability_margin"] = args.margin  # None: the passive rows without the Floquet constraint
    summary["units"] = {"power_rms_W": "W (one wing)", "hinge_stiffness_Nm_per_rad": "N·m/rad",
                        "hinge_damping_Nms_per_rad": "N·m·s/rad", "rest_angle_deg": "deg", "pitch_phase_rad":
                        "rad, β ≈ β₀ sin(ωt + φ_β) with roll α₀ sin ωt", "roll_torque_rms_Nm": "N·m"}
    if not args.no_figures:
        summary["figures"] = figures
    with_provenance(summary)  # versions, commit, command line, times
    write_text(out / "summary.json", json.dumps(summary, indent=2, default=float))  # whole or not at all
    write_text(out / "solution.json", sol.to_json())
    if args.json:
        print(json.dumps(summary, indent=2, default=float))
    else:
        for r in rows:
            print(f"{r['configuration']:48s} P_RMS={r.get('power_rms_W')!s:.8s} W  success={r.get('success')}  "
                  f"beta0={r.get('pitch_amplitude_deg')!s:.6s} deg  Floquet={r.get('floquet_max_abs')!s:.6s}")
        print(f"wrote {out}/summary.json")
    return 0


def plot(out, keep) -> str:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(3, 1, figsize=(7, 8), sharex=True)
    for (kind, axis, elastic), (_, prob, sol) in keep.items():
        if axis != "leading_edge" or not elastic or sol is None or not sol.converged:
            continue
        t = np.linspace(0, sol.T, 300, endpoint=False) + float(sol.value(prob.ocp.at_t0(prob.ocp.t)))
        if kind == "passive":
            _, beta = sol.sample("pitch", t)
            _, p = sol.sample("drive_power", t)
            _, tau = sol.sample("roll_torque", t)
        else:
            kin = prob.kinematics_of(sol).evaluate(t)
            beta = kin["angles"][:, 1]
            _, p = sol.sample("power", t)
            p, tau = -p, np.full_like(t, np.nan)
        ax[0].plot(t * 1e3, np.degrees(beta), label=f"{kind} pitch")
        ax[1].plot(t * 1e3, p, label=kind)
        if kind == "passive":  # the active problem prescribes the pitch: it has no roll-torque output here
            ax[2].plot(t * 1e3, tau * 1e3, label=kind)
    ax[0].set_ylabel("β (deg)")
    ax[1].set_ylabel("drive power (W)")
    ax[2].set_ylabel("roll torque (mN·m)")
    ax[2].set_xlabel("t (ms)")
    for a in ax:
        legend_if_any(a)
        a.grid(True, alpha=0.3)
    fig.suptitle("Leading-edge axis, elastic wing: active vs passive pitch")
    path = out / "passive_vs_active.png"
    fig.tight_layout()
    save_figure(fig, path, dpi=120)
    plt.close(fig)
    return str(path)


# -- batch interface (flapopt batch) -----------------------------------------------------------------------

#: The ``[fixed]`` settings of ``build_problem``, checked by flapopt batch before the problem is built.
FIXED_INFO = {
    **grid_rules((MIN_INTERVALS, MAX_INTERVALS), DEGREE_RANGE),
    "axis": {"type": "string", "choices": sorted(AXES)},
    "elastic": {"type": "boolean"},
}


class _BatchPassivePitch:
    """The passive-pitch problem in the batch protocol: ``solve(params, start=, seed=, ...) -> Solution``.

    A case succeeds as the script's optimum does, re-checks included (``recheck=True``: the
    time-domain re-evaluation and the 30-wingbeat re-simulation).
    """

    parameters = {"frequency_hz": 25.0, "body_mass_kg": 1.648e-3, "damping_ratio": 0.01,
                  "hinge_stiffness_Nm_per_rad": None}
    # the ranges are the problem's own declarations (flapopt.design.declarations): k_h within the spec's default
    parameter_info = batch_parameter_info(
        frequency_hz="frequency_hz", body_mass_kg="body_mass", damping_ratio="damping_ratio",
        hinge_stiffness_Nm_per_rad=("hinge_stiffness", "fixed hinge stiffness (None: optimised)"))
    default_time_limit_s = 120.0  # a solve takes ~1 s plus the 30-beat re-simulation

    def __init__(self, intervals: int = 40, degree: int = 3, axis: str = "leading_edge", elastic: bool = True):
        self.problem = PassivePitchProblem(hawkmoth_with_axis(axis), PassivePitchSpec(elastic=elastic),
                                           intervals=intervals, degree=degree, ipopt_options={"ipopt.max_iter": 300})

    def solve(self, params: dict, *, start: int = 0, seed: int = 0, max_iter=None, warm_start=None):
        unknown = set(params) - set(self.parameters)
        if unknown:
            raise ValueError(f"unknown parameter(s): {sorted(unknown)}; allowed: {sorted(self.parameters)}")
        pp = self.problem
        pars = pp.parameters(body_mass=params.get("body_mass_kg"), frequency_hz=params.get("frequency_hz"),
                             damping_ratio=params.get("damping_ratio"))
        rng = np.random.default_rng([seed, start])
        k = params.get("hinge_stiffness_Nm_per_rad")
        w0 = pp.start(roll_amplitude=math.radians(rng.uniform(40, 65)),
                      pitch_amplitude=math.radians(rng.uniform(50, 75)), pitch_phase=rng.uniform(1.3, 1.9),
                      natural_frequency=2 * math.pi * rng.uniform(60, 150),
                      parameters=pars)
        return pp.solve(w0, parameters=pars, fix=None if k is None else {"hinge_stiffness": k}, max_iter=max_iter,
                        recheck=True)


def build_problem(**settings):
    """Factory for ``flapopt batch``: settings ``intervals``, ``degree``, ``axis`` (leading_edge | mid_chord),
    ``elastic`` (see :data:`FIXED_INFO`)."""
    return _BatchPassivePitch(**settings)


build_problem.fixed_info = FIXED_INFO


if __name__ == "__main__":
    sys.exit(run(main))
