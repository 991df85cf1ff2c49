"""Minimum-time phase-transition benchmark: build and solve times, iterations, mesh convergence.

For both problem kinds of ``flapopt.design.phase_transition`` (a: 800 deg/s and back to a symmetric
wingbeat; b: the seed's phase move π → 5π/4 / 3π/4) under the seed quintic's peak torque, on
N = 20, 40, 80 intervals (Radau, degree 3), reports per grid: build time, solve wall time (median
of ``--repeats`` cold solves), Ipopt iterations, the optimal time, the final yaw rate, and the
independent re-simulation's final yaw rate. Target (issue 5): a few seconds per solve.

Usage::

    python benchmarks/phase_transition.py [--intervals 20 40 80] [--repeats 3] [--json]
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import sys
import time

from flapopt.analysis.transients import RAD_S_TO_DEG_S
from flapopt.design.phase_transition import PhaseTransitionProblem, TransitionSpec


def run(kind: str, n: int, limit: float, repeats: int, kernels: str = "compiled") -> dict:
    t0 = time.perf_counter()
    pb = PhaseTransitionProblem(TransitionSpec(kind=kind), intervals=n, kernels=kernels)
    build = time.perf_counter() - t0
    walls, out = [], None
    for _ in range(repeats):
        t1 = time.perf_counter()
        out = pb.solve(torque_limit=limit)
        walls.append(time.perf_counter() - t1)
    sim = pb.resimulate(out)
    r = out["result"]
    return {"kind": kind, "intervals": n, "kernels": kernels, "objective": r.objective, "status": r.status,
            "build_s": build,
            "solve_wall_s_median": statistics.median(walls), "ipopt_t_proc_s": r.timings.get("t_proc_total_s"),
            "iterations": r.iterations, "transition_wingbeats": out["T"] / pb.T_wb,
            "final_yaw_rate_deg_s": out["final_yaw_rate"] * RAD_S_TO_DEG_S,
            "resimulated_final_yaw_rate_deg_s": sim["final_yaw_rate"] * RAD_S_TO_DEG_S}


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--intervals", type=int, nargs="+", default=[20, 40, 80])
    p.add_argument("--repeats", type=int, default=3)
    p.add_argument("--json", action="store_true")
    a = p.parse_args(argv)
    ref = PhaseTransitionProblem(TransitionSpec(kind="phase"), intervals=10)
    prof, T = ref.quintic_profile(ref.T_wb)
    limit = ref.evaluate_profile(prof, T)["peak_torque"]
    rows = [run(kind, n, limit, a.repeats, kernels) for kind in ("yaw_rate", "phase") for n in a.intervals
            for kernels in ("expanded", "compiled")]
    ratios = {}
    for kind in ("yaw_rate", "phase"):
        for n in a.intervals:
            e, c = (next(r for r in rows if r["kind"] == kind and r["intervals"] == n and r["kernels"] == k)
                    for k in ("expanded", "compiled"))
            ratios[f"{kind}_N{n}"] = {"speedup": e["solve_wall_s_median"] / c["solve_wall_s_median"],
                                      "same_objective": abs(c["objective"] / e["objective"] - 1) <= 1e-8,
                                      "target": 3.0, "met": e["solve_wall_s_median"] / c["solve_wall_s_median"] >= 3.0}
    res = {"torque_limit_Nm": limit, "load_average": os.getloadavg(), "rows": rows, "compiled_vs_expanded": ratios}
    if a.json:
        print(json.dumps(res, indent=2))
    else:
        print(f"torque limit {limit:.4e} N·m, load average {res['load_average'][0]:.2f}")
        print(f"{'kind':9s} {'N':>4s} {'kernels':>9s} {'build s':>8s} {'solve s':>8s} {'iter':>5s} "
              f"{'T/T_wb':>9s} {'yaw deg/s':>10s} {'resim':>10s}")
        for r in rows:
            print(f"{r['kind']:9s} {r['intervals']:4d} {r['kernels']:>9s} {r['build_s']:8.2f} "
                  f"{r['solve_wall_s_median']:8.3f} "
                  f"{r['iterations']:5d} {r['transition_wingbeats']:9.5f} {r['final_yaw_rate_deg_s']:10.3f} "
                  f"{r['resimulated_final_yaw_rate_deg_s']:10.3f}")
        for k, v in ratios.items():
            verdict = "met" if v["met"] else "NOT met"
            print(f"{k:16s} compiled / expanded speed-up {v['speedup']:.2f} (target >= 3: {verdict}), "
                  f"same objective: {v['same_objective']}")
    return 0 if all(r["status"] == "Solve_Succeeded" for r in rows) else 1


if __name__ == "__main__":
    sys.exit(main())
