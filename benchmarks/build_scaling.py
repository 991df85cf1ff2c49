"""Build time against the number of intervals N (issue 11): linear for every problem.

    python benchmarks/build_scaling.py [--json] [--intervals 40 80 160 320]

Two problems: the periodic damped oscillator with one static stiffness and one integral constraint
(docs/gallery.md, ``resonance``) — quadratic in N in a transcription that shares the statics and sums
the integrals (0.27 / 0.85 / 3.3 / 22 s at N = 40 … 320 before flapopt's lifted form) — and the hover
problem (Table 5.1 hawkmoth). Prints build times and the ratio build(160) / build(40) (target ≤ 5;
linear scaling gives 4) measured in this run; absolute times vary 2–4× between days on shared machines.
"""

from __future__ import annotations

import argparse
import json
import math
import pathlib
import re
import time

import casadi as ca

from flapopt.design.hover import HoverProblem
from flapopt.ocp import OCP

DOC = pathlib.Path(__file__).resolve().parents[1] / "docs" / "gallery.md"


def resonance_factory():
    ns = {"math": math, "ca": ca, "OCP": OCP}
    block = next(b for b in re.findall(r"```python\n(.*?)```", DOC.read_text(), re.S) if "def resonance" in b)
    exec(block, ns)  # noqa: S102 - the gallery's own declaration
    return ns["resonance"]


def timed(build, repeats: int) -> float:
    best = math.inf
    for _ in range(repeats):
        t0 = time.perf_counter()
        build()
        best = min(best, time.perf_counter() - t0)
    return best


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--intervals", type=int, nargs="+", default=[40, 80, 160, 320])
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--json", action="store_true")
    a = ap.parse_args(argv)
    resonance = resonance_factory()
    problems = {}
    for mode in ("compiled", "expanded"):  # the default path, and CasADi's AD of the whole (lifted) NLP
        problems[f"periodic_oscillator_static_and_integral[{mode}]"] = \
            lambda N, m=mode: resonance().transcribe(intervals=N, kernels=m)
        problems[f"hover[{mode}]"] = lambda N, m=mode: HoverProblem(intervals=N, kernels=m)
    report = {}
    for name, build in problems.items():
        times = {N: timed(lambda N=N, build=build: build(N), a.repeats if N <= 160 else 1) for N in a.intervals}
        ratio = times[160] / times[40] if 160 in times and 40 in times else None
        report[name] = {"build_s": times, "ratio_160_over_40": ratio, "target": 5.0,
                        "met": ratio is not None and ratio <= 5.0}
    if a.json:
        print(json.dumps(report, indent=2))
    else:
        for name, r in report.items():
            row = "  ".join(f"N={N}: {t:.3f} s" for N, t in r["build_s"].items())
            print(f"{name:42s} {row}   build(160)/build(40) = {r['ratio_160_over_40']:.2f} (target <= 5, "
                  f"{'met' if r['met'] else 'NOT met'})")
    return 0 if all(r["met"] for r in report.values()) else 1


if __name__ == "__main__":
    raise SystemExit(main())
