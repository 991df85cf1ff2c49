"""Free-hover trim against the pinned hover solve, in the same run: build and solve times, iterations.

For one preset, on N intervals (Radau, degree 3): the pinned-body ``HoverProblem`` (cold solve from its
default start) and the free-body ``FreeHoverProblem`` (solve from the pinned optimum, the time-domain
re-check not timed), each ``--repeats`` times; the median wall time of a solve, the build time and the
Ipopt iterations. Kernels: interpreted for both (``--kernels``), as ``problems/free_flight.py``.

Usage::

    python benchmarks/free_hover.py [--preset hawkmoth-ch5] [--intervals 40] [--repeats 3] [--json]
"""

from __future__ import annotations

import argparse
import json
import statistics
import time

from flapopt.design.free_hover import FreeHoverProblem, FreeHoverSpec
from flapopt.design.hover import HoverProblem, HoverSpec
from flapopt.model.presets import PRESETS, preset


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--preset", default="hawkmoth-ch5", choices=sorted(PRESETS))
    p.add_argument("--intervals", type=int, default=40)
    p.add_argument("--repeats", type=int, default=3)
    p.add_argument("--kernels", default="interpreted", choices=["compiled", "interpreted", "expanded"])
    p.add_argument("--json", action="store_true")
    a = p.parse_args()
    ins = preset(a.preset)
    elastic = ins.wing.modes is not None
    rows = []
    t0 = time.perf_counter()
    pinned = HoverProblem(ins, HoverSpec(elastic=elastic), intervals=a.intervals, kernels=a.kernels)
    build = time.perf_counter() - t0
    walls, ps = [], None
    for _ in range(a.repeats):
        t1 = time.perf_counter()
        ps = pinned.solve(recheck=False)
        walls.append(time.perf_counter() - t1)
    rows.append({"problem": "pinned hover", "build_s": build, "solve_wall_s_median": statistics.median(walls),
                 "iterations": ps.iterations, "status": ps.status, "power_rms_W": pinned.power_rms_nlp(ps)})
    t0 = time.perf_counter()
    free = FreeHoverProblem(ins, FreeHoverSpec(elastic=elastic, roll_mean_guess=0.4), intervals=a.intervals,
                            kernels=a.kernels)
    build = time.perf_counter() - t0
    start = free.start(pinned=ps, pinned_problem=pinned)
    walls, fs = [], None
    for _ in range(a.repeats):
        t1 = time.perf_counter()
        fs = free.solve(start, recheck=False)
        walls.append(time.perf_counter() - t1)
    rows.append({"problem": "free hover trim", "build_s": build, "solve_wall_s_median": statistics.median(walls),
                 "iterations": fs.iterations, "status": fs.status, "power_rms_W": free.power_rms_nlp(fs)})
    out = {"preset": a.preset, "intervals": a.intervals, "kernels": a.kernels, "rows": rows,
           "free_over_pinned_solve_time": rows[1]["solve_wall_s_median"] / rows[0]["solve_wall_s_median"]}
    if a.json:
        print(json.dumps(out, indent=1))
    else:
        for r in rows:
            print(f"{r['problem']:18s} build {r['build_s']:7.2f} s  solve {r['solve_wall_s_median']:7.3f} s  "
                  f"{r['iterations']:3d} it  P_RMS {r['power_rms_W']:.6g} W  {r['status']}")
        print(f"free / pinned solve time: {out['free_over_pinned_solve_time']:.1f}")


if __name__ == "__main__":
    main()
