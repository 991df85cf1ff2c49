"""Batch throughput benchmark: 1000 solves on 1 and 2 local workers and a 2-worker Dask LocalCluster.

Measures, in one run of this script:

* the bare solve time per case (the problem's ``solve()`` called in this process,
  no batch machinery) on a sample of the cases;
* for each backend, the steady-state wall time of the whole batch (workers already
  started and the problem built, as in a long batch) and the wall time including
  start-up (what a user waits for);
* the wall time of the same cases solved bare on two forked processes pulling from a shared
  counter (no sandbox, protocol, store or scheduler): the parallel bare reference, which
  includes the machine's own slowdown when two processes run at once;
* throughput, parallel efficiency ``T1 / (2 T2)``, and the batch overhead per case,
  ``wall * workers / N - bare``, as a fraction of the bare solve time; for Dask also
  its extra cost over the local pool on the same cases; the coordinator's CPU per case.

The backends run interleaved rounds on the same cases (``--rounds``) and the ratios are
medians of per-round ratios, so load from other processes on the machine affects all
backends alike; the load average is printed because a busy machine lowers efficiency.

Targets (issue 6): efficiency >= 85 % on 2 workers, Dask overhead <= 10 % of the bare
solve time per case, 1000 solves <= 60 s.

Usage::

    python benchmarks/batch.py                       # hover problem if present, else Rosenbrock
    python benchmarks/batch.py --problem rosenbrock --n 1000
    python benchmarks/batch.py --problem hover --json
"""

from __future__ import annotations

import os

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):  # same as the workers, before numpy
    os.environ[_var] = "1"

import argparse  # noqa: E402
import json  # noqa: E402
import resource  # noqa: E402
import sqlite3  # noqa: E402
import statistics  # noqa: E402
import subprocess  # noqa: E402
import sys  # noqa: E402
import tempfile  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from flapopt.batch.backends import DaskBackend, LocalBackend  # noqa: E402
from flapopt.batch.problem import build_problem, resolve_reference  # noqa: E402
from flapopt.batch.runner import run_batch  # noqa: E402
from flapopt.batch.spec import parse_spec  # noqa: E402

HOVER = ROOT / "problems" / "hover_power.py"
HOVER_SPEC = ROOT / "problems" / "hover_multistart.toml"


def make_spec(problem: str, n: int):
    """Return a spec of about ``n`` cases: starts x a small sweep of one parameter."""
    if problem == "rosenbrock":
        points = 10
        data = {"problem": str(ROOT / "tests" / "batch_problems.py"), "name": "bench-rosenbrock",
                "fixed": {"n": 50}, "starts": max(1, n // points),
                "sweep": {"parameters": {"a": {"low": 1.0, "high": 1.5, "num": points}}}}
        return parse_spec(data, base_dir=ROOT)
    import tomllib

    data = tomllib.loads(HOVER_SPEC.read_text())
    points = len(parse_spec(data, base_dir=HOVER_SPEC.parent).points())
    data["starts"] = max(1, -(-n // points))
    data["name"] = "bench-hover"
    data.get("run", {}).pop("time_limit_s", None)
    return parse_spec(data, base_dir=HOVER_SPEC.parent)


def bare_times(problem, spec, cases) -> list[float]:
    """Solve ``cases`` with ``problem`` in this process (no batch machinery); return their wall times."""
    times = []
    for case in cases:
        t = time.perf_counter()
        problem.solve(dict(case.params), start=case.start, seed=case.seed, max_iter=spec.max_iter, warm_start=None)
        times.append(time.perf_counter() - t)
    return times


def _bare_worker(problem, spec, cases, counter, conn) -> None:
    busy = 0.0
    while True:
        with counter.get_lock():
            i = counter.value
            counter.value += 1
        if i >= len(cases):
            break
        case = cases[i]
        t = time.perf_counter()
        problem.solve(dict(case.params), start=case.start, seed=case.seed, max_iter=spec.max_iter, warm_start=None)
        busy += time.perf_counter() - t
    conn.send(busy)
    conn.close()


def bare_parallel(problem, spec, cases, workers: int = 2) -> float:
    """Wall time of ``cases`` solved bare by ``workers`` forked processes pulling from a shared counter.

    No batch machinery (no sandbox, pipe protocol, store or scheduler): what the same solves
    cost on the same cores, including the machine's own slowdown when two processes run at once.
    """
    import multiprocessing as mp

    ctx = mp.get_context("fork")
    counter = ctx.Value("i", 0)
    pipes = [ctx.Pipe(duplex=False) for _ in range(workers)]
    t = time.perf_counter()
    procs = [ctx.Process(target=_bare_worker, args=(problem, spec, cases, counter, w)) for _, w in pipes]
    for pr in procs:
        pr.start()
    for (r, _), pr in zip(pipes, procs, strict=True):
        r.recv()
        pr.join()
    return time.perf_counter() - t


def start_backend(spec, factory, tmp: Path, label: str):
    """Create a backend, start its workers and build the problem there (on a throw-away store)."""
    t0 = time.perf_counter()
    backend = factory()
    warm = parse_spec({**_raw(spec), "name": "warmup", "seed": spec.seed + 10_000,
                       "starts": max(1, 2 * backend.workers)}, base_dir=spec.base_dir)
    run_batch(warm, tmp / f"{label}-warm.sqlite", backend=backend, progress=False, validate=False,
              max_cases=4 * backend.workers)
    return backend, time.perf_counter() - t0


def timed_round(spec, backend, store: Path, cases: int) -> dict:
    """Run the next ``cases`` pending cases of the spec on ``backend``; return the timings."""
    ru = resource.getrusage(resource.RUSAGE_SELF)
    t = time.perf_counter()
    summary = run_batch(spec, store, backend=backend, progress=False, validate=False, max_cases=cases)
    wall = time.perf_counter() - t
    ru2 = resource.getrusage(resource.RUSAGE_SELF)
    cpu = (ru2.ru_utime - ru.ru_utime) + (ru2.ru_stime - ru.ru_stime)
    with sqlite3.connect(store) as db:  # the solve() calls of this round, timed inside the workers
        calls = [t for (t,) in db.execute("SELECT call_time_s FROM results ORDER BY rowid DESC LIMIT ?",
                                          (summary.ran,)) if t is not None]
    return {"wall_s": wall, "cases": summary.ran, "failed": summary.failed, "coordinator_cpu_s": cpu,
            "sum_call_s": sum(calls),
            "median_solve_s": summary.median_solve_s, "median_overhead_s": summary.median_overhead_s}


_SPIN = ("import time\nt = time.perf_counter()\ns = 0\nfor i in range(6_000_000):\n    s += i\n"
         "print(time.perf_counter() - t)")


def machine_ceiling() -> float:
    """Parallel efficiency of two pure-Python CPU loops on this machine right now (1.0 = two free cores)."""
    def run(k: int) -> float:
        procs = [subprocess.Popen([sys.executable, "-c", _SPIN], stdout=subprocess.PIPE, text=True)
                 for _ in range(k)]
        return max(float(p.communicate()[0]) for p in procs)

    one = min(run(1) for _ in range(2))
    two = min(run(2) for _ in range(2))
    return one / two


def _raw(spec) -> dict:
    raw = {"problem": spec.problem, "fixed": spec.fixed, "params": spec.params, "sweep": spec.sweep,
           "starts": spec.starts, "seed": spec.seed}
    if spec.max_iter is not None:
        raw["max_iter"] = spec.max_iter
    return raw


def main(argv: list[str] | None = None) -> int:
    """Run the benchmark and print (or dump as JSON) the measurements."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--problem", choices=("auto", "hover", "rosenbrock"), default="auto",
                        help="auto: the hover problem when problems/hover_power.py exists, else Rosenbrock")
    parser.add_argument("--n", type=int, default=1000, help="solves per backend (default 1000)")
    parser.add_argument("--bare-sample", type=int, default=None,
                        help="cases solved bare (in-process) for the reference time (default: all of them)")
    parser.add_argument("--rounds", type=int, default=10,
                        help="interleaved rounds (each backend runs n/rounds cases per round; ratios per round)")
    parser.add_argument("--skip-dask", action="store_true")
    parser.add_argument("--dask-without-stream", action="store_true",
                        help="also run Dask without the per-case result channel (label dask-2-nostream)")
    parser.add_argument("--json", action="store_true", help="print the results as JSON")
    args = parser.parse_args(argv)
    problem = args.problem
    if problem == "auto":
        problem = "hover" if HOVER.exists() and HOVER_SPEC.exists() else "rosenbrock"
    spec = make_spec(problem, args.n)
    n = min(args.n, len(spec.cases()))
    rounds = max(1, min(args.rounds, n))
    per_round = [n // rounds + (k < n % rounds) for k in range(rounds)]
    labels = ["local-1", "local-2"] + ([] if args.skip_dask else ["dask-2"]) + \
        (["dask-2-nostream"] if args.dask_without_stream and not args.skip_dask else [])
    factories = {"local-1": lambda: LocalBackend(1), "local-2": lambda: LocalBackend(2),
                 "dask-2": lambda: DaskBackend(local_workers=2),
                 "dask-2-nostream": lambda: DaskBackend(local_workers=2, stream=False)}
    load_before = os.getloadavg()
    ceiling_before = machine_ceiling()
    bare_problem = build_problem(resolve_reference(spec.problem, spec.base_dir), spec.fixed)
    all_cases = spec.cases()
    rec = {label: [] for label in labels}
    bare_rounds: list[list[float]] = []
    bare2_walls: list[float] = []  # the round's cases, bare, on two forked processes
    backends, startup = {}, {}
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        try:
            for label in labels:
                if not label.startswith("dask"):
                    backends[label], startup[label] = start_backend(spec, factories[label], tmp, label)
            done = 0
            for k, m in enumerate(per_round):
                # bare reference on a sample of this round's cases, then every backend on the same cases
                bare_n = n if args.bare_sample is None else args.bare_sample
                sample = all_cases[done:done + m][:: max(1, m // max(1, bare_n // rounds))]
                bare_rounds.append(bare_times(bare_problem, spec, sample))
                bare2_walls.append(bare_parallel(bare_problem, spec, all_cases[done:done + m]))
                order = labels if k % 2 == 0 else labels[::-1]  # alternate to spread background load
                for label in order:
                    if label.startswith("dask"):  # a fresh cluster per round: an idle one would load the others
                        backends[label], t_up = start_backend(spec, factories[label], tmp, f"{label}-{k}")
                        startup[label] = max(startup.get(label, 0.0), t_up)
                    rec[label].append(timed_round(spec, backends[label], tmp / f"{label}.sqlite", m))
                    if label.startswith("dask"):
                        backends.pop(label).close()
                done += m
        finally:
            for b in backends.values():
                b.close()
    bare_means = [statistics.fmean(b) for b in bare_rounds]
    bare_all = [t for b in bare_rounds for t in b]
    bare_mean = statistics.median(bare_means)
    workers = {"local-1": 1, "local-2": 2, "dask-2": 2, "dask-2-nostream": 2}
    runs = []
    for label in labels:
        rs = rec[label]
        wall = sum(r["wall_s"] for r in rs)
        cases = sum(r["cases"] for r in rs)
        eff = [rec["local-1"][k]["wall_s"] / (workers[label] * r["wall_s"]) for k, r in enumerate(rs)]
        ovh = [(r["wall_s"] * workers[label] / r["cases"] - bare_means[k]) / bare_means[k] for k, r in enumerate(rs)]
        runs.append({
            "label": label, "workers": workers[label], "cases": cases,
            "failed": sum(r["failed"] for r in rs), "wall_s": wall, "startup_s": startup[label],
            "wall_with_startup_s": wall + startup[label], "throughput": cases / wall,
            "efficiency": statistics.median(eff), "efficiency_rounds": eff, "efficiency_best_round": max(eff),
            "overhead_vs_bare_best_round": min(ovh),
            "overhead_per_case_s": statistics.median(ovh) * bare_mean, "overhead_vs_bare": statistics.median(ovh),
            "median_solve_in_worker_s": statistics.median(r["median_solve_s"] or 0 for r in rs),
            "median_worker_overhead_s": statistics.median(r["median_overhead_s"] or 0 for r in rs),
            "coordinator_cpu_per_case_s": sum(r["coordinator_cpu_s"] for r in rs) / cases,
            # machinery overhead: worker-seconds per case not spent inside solve()
            "machinery_overhead_per_case_s": (wall * workers[label] - sum(r["sum_call_s"] for r in rs)) / cases,
            "mean_call_s": sum(r["sum_call_s"] for r in rs) / cases,
        })
    if "dask-2" in rec:  # Dask's own cost: dask-2 against local-2 on the same cases, per round
        extra = [(d["wall_s"] - l["wall_s"]) * 2 / d["cases"] / bare_means[k]
                 for k, (d, l) in enumerate(zip(rec["dask-2"], rec["local-2"], strict=True))]
        by_label = {r["label"]: r for r in runs}
        by_label["dask-2"]["extra_vs_local2_over_bare"] = statistics.median(extra)
    for r in runs:  # against the same cases solved bare on as many forked processes, same round
        if r["workers"] == 2:
            r["overhead_vs_bare_parallel"] = statistics.median(
                rec[r["label"]][k]["wall_s"] / bare2_walls[k] - 1 for k in range(rounds))
    by = {r["label"]: r for r in runs}
    bare_med = statistics.median(bare_all)
    result = {"problem": problem, "cases": n, "rounds": rounds, "bare_median_s": bare_med, "bare_mean_s": bare_mean,
              "bare_serial_estimate_s": bare_mean * n, "bare_parallel_wall_s": sum(bare2_walls),
              "bare_parallel_efficiency": statistics.median(
                  bare_means[k] * per_round[k] / (2 * bare2_walls[k]) for k in range(rounds)),
              "runs": runs, "cpus": os.cpu_count(),
              "loadavg_before": load_before, "loadavg_after": os.getloadavg(),
              "machine_ceiling_before": ceiling_before, "machine_ceiling_after": machine_ceiling(),
              "targets": {"efficiency_2_workers": ">= 0.85", "dask_overhead_vs_bare": "<= 0.10",
                          "wall_1000_solves_s": "<= 60"}}
    if args.json:
        print(json.dumps(result, indent=2))
        return 0
    print(f"problem: {problem}   cases per backend: {n} in {rounds} interleaved rounds   cpus: {os.cpu_count()}"
          f"   load avg before/after: {load_before[0]:.2f} / {result['loadavg_after'][0]:.2f}")
    print(f"machine check, 2 CPU-bound processes vs 1: {ceiling_before:.0%} before, "
          f"{result['machine_ceiling_after']:.0%} after (other load on the machine caps the efficiency)")
    print(f"bare solve (in-process, {len(bare_all)} cases): median {bare_med * 1e3:.2f} ms, "
          f"mean {bare_mean * 1e3:.2f} ms  -> serial estimate {bare_mean * n:.1f} s")
    head = (f"{'backend':<9} {'wall s':>8} {'+startup':>9} {'cases/s':>8} {'effic.':>7} {'ovh/case':>9} "
            f"{'ovh/bare':>9} {'med solve':>10} {'med ovh':>8} {'coord cpu':>10}")
    print(head)
    print("-" * len(head))
    for r in runs:
        print(f"{r['label']:<9} {r['wall_s']:8.2f} {r['wall_with_startup_s']:9.2f} {r['throughput']:8.1f} "
              f"{r['efficiency']:7.1%} {r['overhead_per_case_s'] * 1e3:7.2f}ms {r['overhead_vs_bare']:9.1%} "
              f"{r['median_solve_in_worker_s'] * 1e3:8.2f}ms {r['median_worker_overhead_s'] * 1e3:6.2f}ms "
              f"{r['coordinator_cpu_per_case_s'] * 1e3:8.2f}ms")
    l2 = by["local-2"]
    print("(efficiency and overhead: medians over rounds of per-round ratios; wall: sum over rounds)")
    for r in runs:
        print(f"{r['label']}: machinery overhead {r['machinery_overhead_per_case_s'] * 1e3:.2f} ms per case = "
              f"{r['machinery_overhead_per_case_s'] / r['mean_call_s']:.1%} of its mean solve() call "
              f"({r['mean_call_s'] * 1e3:.2f} ms, timed in the worker)")
    print(f"\nparallel efficiency, 2 local workers: {l2['efficiency']:.1%} median over rounds, "
          f"{l2['efficiency_best_round']:.1%} in the least disturbed round (target >= 85 %)")
    if "dask-2" in by:
        d2 = by["dask-2"]
        print(f"Dask overhead per case: {d2['overhead_per_case_s'] * 1e3:.2f} ms = {d2['overhead_vs_bare']:.1%} "
              f"of the bare solve, {d2['overhead_vs_bare_best_round']:.1%} in the least disturbed round "
              f"(target <= 10 %)")
        print(f"Dask overhead against the same cases solved bare on 2 forked processes "
              f"({result['bare_parallel_wall_s']:.2f} s in all, efficiency {result['bare_parallel_efficiency']:.1%} "
              f"of the serial bare solves): {d2['overhead_vs_bare_parallel']:.1%} (target <= 10 %); "
              f"local-2: {l2['overhead_vs_bare_parallel']:.1%}")
        print(f"Dask extra over local-2, same cases: {d2['extra_vs_local2_over_bare']:.1%} of the bare solve; "
              f"Dask/local-2 wall ratio {d2['wall_s'] / l2['wall_s']:.3f}")
    best = min(runs, key=lambda r: r["wall_with_startup_s"])
    print(f"{n} solves: {best['wall_with_startup_s']:.1f} s with start-up on {best['label']} (target <= 60 s)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
