"""Minimum-time phase-transition benchmark: build and solve times, iterations, against flapopt 0.1 in the same run.

For both problem kinds of ``flapopt.design.phase_transition`` (a: 800 deg/s and back to a symmetric
wingbeat; b: the seed's phase move π → 5π/4 / 3π/4) under the seed quintic's peak torque, on
N = 40 intervals (Radau, degree 3) by default, reports per path: build time, solve wall time (median
of ``--repeats`` cold solves), Ipopt iterations, the optimal time, the final yaw rate and the
independent re-simulation's final yaw rate. The paths, all in this run:

* ``0.1``: flapopt at ``--baseline-commit`` (before issues 11-13; its own benchmark, run from a
  ``git archive`` in a subprocess, once before and once after today's paths; the faster of the two
  counts) - the baseline of issue 13's target (>= 3x faster). It solves the problem as it was then
  (torque bound not imposed at t = 0; +0.09 % on the yaw-rate optimum);
* ``expanded``: today's transcription, evaluated like 0.1 (the whole NLP in CasADi's SX VM),
  started from the quintic;
* ``compiled``: compiled per-interval kernels, started from the quintic;
* ``default``: compiled kernels, started from the coarse grid's optimum (``coarse_intervals``).

Usage::

    python benchmarks/phase_transition.py [--intervals 40] [--repeats 3] [--json] [--baseline-commit 68d0ec6]
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from flapopt.analysis.transients import RAD_S_TO_DEG_S
from flapopt.design.phase_transition import PhaseTransitionProblem, TransitionSpec

PATHS = {"expanded": {"kernels": "expanded", "coarse_intervals": None},
         "compiled": {"kernels": "compiled", "coarse_intervals": None},
         "default": {}}
ROOT = Path(__file__).resolve().parents[1]


def run(kind: str, n: int, limit: float, repeats: int, path: str) -> dict:
    t0 = time.perf_counter()
    pb = PhaseTransitionProblem(TransitionSpec(kind=kind), intervals=n, **PATHS[path])
    build = time.perf_counter() - t0
    walls, out = [], None
    for _ in range(repeats):
        t1 = time.perf_counter()
        out = pb.solve(torque_limit=limit)
        walls.append(time.perf_counter() - t1)
    sim = pb.resimulate(out)
    r = out["result"]
    coarse = out.get("coarse") or {}
    return {"kind": kind, "intervals": n, "path": path, "objective": r.objective, "status": r.status,
            "coarse_iterations": coarse.get("iterations") if coarse.get("used") else None,
            "build_s": build,
            "solve_wall_s_median": statistics.median(walls), "ipopt_t_proc_s": r.timings.get("t_proc_total_s"),
            "iterations": r.iterations, "transition_wingbeats": out["T"] / pb.T_wb,
            "final_yaw_rate_deg_s": out["final_yaw_rate"] * RAD_S_TO_DEG_S,
            "resimulated_final_yaw_rate_deg_s": sim["final_yaw_rate"] * RAD_S_TO_DEG_S}


def baseline(commit: str, intervals: list[int], repeats: int) -> dict:
    """Run flapopt's own phase-transition benchmark at ``commit`` (a ``git archive``) in a subprocess."""
    if not shutil.which("git"):
        return {"note": "git not found"}
    with tempfile.TemporaryDirectory() as tmp:
        arch = subprocess.run(["git", "-C", str(ROOT), "archive", commit], capture_output=True)
        if arch.returncode != 0:
            return {"note": f"git archive {commit} failed: {arch.stderr.decode()[:200]}"}
        subprocess.run(["tar", "-x", "-C", tmp], input=arch.stdout, check=True)
        r = subprocess.run([sys.executable, "benchmarks/phase_transition.py", "--intervals", *map(str, intervals),
                            "--repeats", str(repeats), "--json"], capture_output=True, text=True, cwd=tmp,
                           env={**os.environ, "PYTHONPATH": tmp})
        if r.returncode not in (0, 1):
            return {"note": f"baseline benchmark failed: {r.stderr.strip()[-300:]}"}
        return {"commit": commit, "rows": json.loads(r.stdout)["rows"]}


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--intervals", type=int, nargs="+", default=[40])
    p.add_argument("--repeats", type=int, default=3)
    p.add_argument("--baseline-commit", default="68d0ec6", help="flapopt before issues 11-13; '' to skip")
    p.add_argument("--json", action="store_true")
    a = p.parse_args(argv)
    ref = PhaseTransitionProblem(TransitionSpec(kind="phase"), intervals=10)
    prof, T = ref.quintic_profile(ref.T_wb)
    limit = ref.evaluate_profile(prof, T)["peak_torque"]
    # the baseline runs before and after today's paths; the faster of the two counts (load drifts over a
    # run, and the faster baseline gives the smaller, conservative speed-up)
    base = baseline(a.baseline_commit, a.intervals, a.repeats) if a.baseline_commit else {"note": "skipped"}
    rows = [run(kind, n, limit, a.repeats, path) for kind in ("yaw_rate", "phase") for n in a.intervals
            for path in PATHS]
    after = baseline(a.baseline_commit, a.intervals, a.repeats) if base.get("rows") else {}
    for r in base.get("rows", []):
        r2 = next((x for x in after.get("rows", []) if x["kind"] == r["kind"] and x["intervals"] == r["intervals"]),
                  None)
        walls = [r["solve_wall_s_median"]] + ([r2["solve_wall_s_median"]] if r2 else [])
        rows.insert(0, dict(r, path="0.1", objective=None, solve_wall_s_median=min(walls),
                            baseline_walls_before_after_s=walls))
    ratios = {}
    for kind in ("yaw_rate", "phase"):
        for n in a.intervals:
            by = {r["path"]: r for r in rows if r["kind"] == kind and r["intervals"] == n}
            d = by["default"]
            entry = {f"vs_{k}": by[k]["solve_wall_s_median"] / d["solve_wall_s_median"]
                     for k in ("0.1", "expanded", "compiled") if k in by}
            entry["same_objective_all_paths"] = all(abs(by[k]["objective"] / d["objective"] - 1) <= 1e-8
                                                    for k in PATHS)
            if "vs_0.1" in entry:
                entry.update(target=3.0, met=entry["vs_0.1"] >= 3.0)
            ratios[f"{kind}_N{n}"] = entry
    res = {"torque_limit_Nm": limit, "load_average": os.getloadavg(), "baseline": {k: v for k, v in base.items()
                                                                                   if k != "rows"},
           "rows": rows, "speedup_of_default": ratios}
    if a.json:
        print(json.dumps(res, indent=2))
    else:
        print(f"torque limit {limit:.4e} N·m, load average {res['load_average'][0]:.2f}, "
              f"baseline: {res['baseline']}")
        print(f"{'kind':9s} {'N':>4s} {'path':>9s} {'build s':>8s} {'solve s':>8s} {'iter':>9s} "
              f"{'T/T_wb':>9s} {'yaw deg/s':>10s} {'resim':>10s}")
        for r in rows:
            it = f"{r['coarse_iterations']}+{r['iterations']}" if r.get("coarse_iterations") else str(r["iterations"])
            print(f"{r['kind']:9s} {r['intervals']:4d} {r['path']:>9s} {r['build_s']:8.2f} "
                  f"{r['solve_wall_s_median']:8.3f} {it:>9s} {r['transition_wingbeats']:9.5f} "
                  f"{r['final_yaw_rate_deg_s']:10.3f} {r['resimulated_final_yaw_rate_deg_s']:10.3f}")
        for k, v in ratios.items():
            verdict = "" if "met" not in v else f" (target >= 3 vs 0.1: {'met' if v['met'] else 'NOT met'})"
            speed = ", ".join(f"{key[3:]} {val:.2f}x" for key, val in v.items() if key.startswith("vs_"))
            print(f"{k:16s} default path faster than: {speed}{verdict}; "
                  f"same objective on today's paths: {v['same_objective_all_paths']}")
    return 0 if all(r["status"] == "Solve_Succeeded" for r in rows) else 1


if __name__ == "__main__":
    sys.exit(main())
