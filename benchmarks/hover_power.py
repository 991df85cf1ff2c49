"""Speed of the hover-power optimisation (issues 4 and 13): every row of the issue-13 table, one run.

    python benchmarks/hover_power.py [--json] [--hb-starts 5] [--seed-starts 0] [--baseline-commit 68d0ec6]

Same physics, objective and constraint everywhere (the Table 5.1 hawkmoth, N = 40, d = 3); only ratios
measured in this run count (absolute times on shared machines vary 2–4× between days):

* flapopt's three evaluation paths side by side on the same 20 starts: ``expanded`` (the whole NLP
  expanded to SX, CasADi's derivatives: flapopt 0.1's default path, the baseline), ``interpreted``
  (per-interval kernels in CasADi's virtual machine) and ``compiled`` (the same kernels in C, the
  default);
* the two scipy baselines: SLSQP with finite differences on a harmonic-balance periodic solution
  (Fourier collocation, M = 64), and the seed's method (SLSQP over 50-wingbeat time marching; slow:
  ``--seed-starts``);
* ``fatrop``: the same compiled kernels, the NLP lifted to stage-wise form and solved by fatrop
  (:mod:`flapopt.ocp.stagewise`; other iterates, so a few starts end in other local optima —
  counted); the global search runs its ω₁-free solves on fatrop by default (``solver="auto"``) and
  is also timed with Ipopt only;
* the first use of compiled kernels in an empty cache (the compile), a warm-started ω₁ sweep, the
  20-start global search, the README main job (``problems/hover_power.py``) against the same script
  at ``--baseline-commit`` (flapopt before issue 11–13, extracted with ``git archive``), and the
  Dask overhead (``benchmarks/batch.py``, hover cases).
"""

from __future__ import annotations

import argparse
import json
import math
import os
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import casadi as ca
import numpy as np
from scipy import integrate as si
from scipy import optimize

from flapopt.design.hover import HoverProblem
from flapopt.design.hover_search import global_search
from flapopt.design.hover_sweeps import sweep_natural_frequency
from flapopt.model.constants import UP_INERTIAL, G
from flapopt.model.kinematics import Harmonic, Kinematics

ROOT = Path(__file__).resolve().parents[1]
X_SCALE = np.array([1.0, 1.0, 1.0, 1.0, 1.0, 2 * math.pi * 100])


def kin_function(freq):
    t = ca.SX.sym("t")
    p = ca.SX.sym("p", 5)
    kin = Kinematics(Harmonic(p[0], 0.0, freq), Harmonic(p[1], p[2], freq), Harmonic(p[3], p[4], freq), freq)
    ang, rate, acc = kin.symbolic(t)
    return ca.Function("kin", [t, p], [ang, rate, acc])


class ScipyHover:
    """Objective/constraint evaluations of the hover problem without collocation (methods b and c)."""

    def __init__(self, problem: HoverProblem, c):
        self.model = problem.model
        self.p_ref = problem.scales.power_W  # the objective in the problem's own power scale
        self.c = np.asarray(c, float)
        self.f = float(c[1])
        self.T = 1.0 / self.f
        self.kin = kin_function(self.f)
        t, x, p = ca.SX.sym("t"), ca.SX.sym("x", 2), ca.SX.sym("p", 6)
        ang, rate, acc = self.kin(t, p[:5])
        out = self.model.function(theta=ang, dtheta=rate, ddtheta=acc, q=x[0], dq=x[1], omega_n=p[5], zeta=c[2])
        self.rhs = ca.Function("rhs", [t, x, p], [ca.vertcat(x[1], out["ddq"])])
        self.evals = 0

    def _outputs(self, t, x, p):
        k = self.kin.map(t.size)(t[None, :], np.tile(p[:5, None], (1, t.size)))
        ang, rate, acc = (np.asarray(v).T for v in k)
        out = self.model.evaluate(ang, rate, acc, x[:, :1], x[:, 1:], omega_n=[p[5]], zeta=[self.c[2]])
        return out

    def _metrics(self, t, x, p):
        out = self._outputs(t, x, p)
        P = out["p_total"]
        lift = 2 * float(np.mean(out["force_inertial"] @ UP_INERTIAL)) / self.c[0]
        return float(np.mean(P * P)) / self.p_ref**2, lift - 1.0

    # (b) the seed's method: 50 wingbeats with solve_ivp, last one evaluated
    def time_march(self, xs):
        p = np.asarray(xs) * X_SCALE
        self.evals += 1
        t_last = self.T * (49 + np.arange(200) / 200)
        sol = si.solve_ivp(lambda t, x: np.asarray(self.rhs(t, x, p)).ravel(), (0.0, 50 * self.T), [0.0, 0.0],
                           t_eval=t_last, rtol=1e-7, atol=1e-12)
        if sol.status != 0 or not np.all(np.isfinite(sol.y)) or np.abs(sol.y[0]).max() > 1e-2:
            return 1e6, 1.0  # the wing diverged (unstable ω₁): a penalty, as a time-marching optimiser sees it
        return self._metrics(t_last, sol.y.T, p)

    # (c) harmonic balance: Fourier spectral collocation of the periodic linear modal equation
    def harmonic_balance(self, xs, M: int = 64):
        p = np.asarray(xs) * X_SCALE
        self.evals += 1
        t = self.T * np.arange(M) / M
        D1 = _fourier_diff(M, self.T)
        # the modal equation is linear in (q, q̇): q̈ = a(t) q + b(t) q̇ + f(t), read off the model
        f0 = self._acc(t, p, 0.0, 0.0)
        a = self._acc(t, p, 1e-5, 0.0) - f0
        b = self._acc(t, p, 0.0, 1e-3) - f0
        A = D1 @ D1 - np.diag(a / 1e-5) - np.diag(b / 1e-3) @ D1
        q = np.linalg.solve(A, f0)
        x = np.c_[q, D1 @ q]
        return self._metrics(t, x, p)

    def _acc(self, t, p, q, dq):
        F = self.rhs.map(t.size)
        return np.asarray(F(t[None, :], np.tile([[q], [dq]], (1, t.size)), np.tile(p[:, None], (1, t.size))))[1]


def _fourier_diff(M, T):
    """First-derivative Fourier spectral matrix on M equispaced points over period T (M even)."""
    h = 2 * math.pi / M
    D = np.array([[0.5 * (-1.0) ** (i - j) / math.tan((i - j) * h / 2) if i != j else 0.0 for j in range(M)]
                  for i in range(M)])
    return D * (2 * math.pi / T)


def slsqp(fun, x0, bounds, maxiter=100):
    cache = {}

    def ev(x):
        key = tuple(np.round(x, 15))
        if key not in cache:
            cache[key] = fun(x)
        return cache[key]

    t0 = time.perf_counter()
    res = optimize.minimize(lambda x: ev(x)[0], x0, method="SLSQP", bounds=bounds,
                            constraints=[{"type": "eq", "fun": lambda x: ev(x)[1]}],
                            options={"maxiter": maxiter, "ftol": 1e-9})
    return res, time.perf_counter() - t0


def _common_starts(hp, n, seed=1):
    rng = np.random.default_rng(seed)
    out = []
    for _ in range(n):
        P = {"roll_amplitude": math.radians(59 + rng.normal(0, 4)),
             "pitch_amplitude": math.radians(68 + rng.normal(0, 4)), "pitch_phase": 1.6 + rng.normal(0, 0.15),
             "deviation_amplitude": math.radians(rng.normal(0, 1)), "deviation_phase": rng.normal(0, 0.15),
             "natural_frequency": 2 * math.pi * 83 * math.exp(rng.normal(0, 0.15))}
        out.append(P)
    return out


def _path(mode: str, starts: list, *, repeats: int = 2, solver: str = "ipopt", hp=None) -> dict:
    t0 = time.perf_counter()
    hp = hp or HoverProblem(ipopt_options={"ipopt.max_iter": 150}, kernels=mode)
    build = time.perf_counter() - t0
    w0s = [hp.start(**P) for P in starts]
    for w in w0s[:2]:
        hp.solve(w, solver=solver)  # warm-up of lazily created pieces
    best = None
    for _ in range(repeats):
        sols = [hp.solve(w, solver=solver) for w in w0s]
        times = [s.timings["solve_s"] for s in sols]
        if best is None or statistics.median(times) < statistics.median(best[0]):
            best = (times, sols)
    times, sols = best
    fun = [s.timings["nlp_functions_s"] for s in sols]
    return {"problem": hp, "build_s": build, "cold_solve_s_median": statistics.median(times),
            "iterations_median": statistics.median(s.iterations for s in sols),
            "function_share": statistics.median(f / t for f, t in zip(fun, times, strict=True)),
            "objectives": [s.objective if s.converged else None for s in sols],
            "floquet_stable": [s.stable for s in sols]}


def _compile_first_use() -> dict:
    with tempfile.TemporaryDirectory() as tmp:
        env = {**os.environ, "FLAPOPT_CACHE": tmp}
        code = ("import time; t=time.perf_counter(); from flapopt.design.hover import HoverProblem; "
                "t1=time.perf_counter(); hp=HoverProblem(kernels='required'); "
                "print(time.perf_counter()-t1, hp.nlp.mode)")
        r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env, cwd=ROOT)
        first, mode = r.stdout.split()
        r2 = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env, cwd=ROOT)
        cached = float(r2.stdout.split()[0])
    return {"first_build_with_compile_s": float(first), "build_from_cache_s": cached, "mode": mode}


def _main_job(commit: str | None) -> dict:
    out = {}
    with tempfile.TemporaryDirectory() as tmp:
        t0 = time.perf_counter()
        r = subprocess.run([sys.executable, str(ROOT / "problems" / "hover_power.py"), "--json", "--out",
                            str(Path(tmp) / "new")], capture_output=True, text=True, cwd=ROOT)
        out["wall_s"] = time.perf_counter() - t0
        out["ok"] = r.returncode == 0
        if out["ok"]:
            s = json.loads(r.stdout)
            out["objective"] = s["objective"]
        if commit and shutil.which("git"):
            old = Path(tmp) / "old"
            old.mkdir()
            arch = subprocess.run(["git", "-C", str(ROOT), "archive", commit], capture_output=True)
            if arch.returncode == 0:
                subprocess.run(["tar", "-x", "-C", str(old)], input=arch.stdout, check=True)
                env = {**os.environ, "PYTHONPATH": str(old)}
                t0 = time.perf_counter()
                r = subprocess.run([sys.executable, str(old / "problems" / "hover_power.py"), "--json", "--out",
                                    str(Path(tmp) / "old_out")], capture_output=True, text=True, cwd=old, env=env)
                out["baseline_wall_s"] = time.perf_counter() - t0
                out["baseline_ok"] = r.returncode == 0
                if r.returncode == 0:
                    out["baseline_objective"] = json.loads(r.stdout)["objective"]
            else:
                out["baseline_note"] = f"git archive {commit} failed: {arch.stderr.decode()[:200]}"
    return out


def _dask_overhead(n: int) -> dict:
    r = subprocess.run([sys.executable, str(ROOT / "benchmarks" / "batch.py"), "--problem", "hover", "--n", str(n),
                        "--json"], capture_output=True, text=True, cwd=ROOT)
    if r.returncode not in (0, 1):
        return {"note": f"benchmarks/batch.py failed: {r.stderr.strip()[-300:]}"}
    try:
        return json.loads(r.stdout)
    except json.JSONDecodeError:
        return {"note": "benchmarks/batch.py printed no JSON"}


def _row(value, target, sense="<="):
    met = None if value is None else (value <= target if sense == "<=" else value >= target)
    return {"value": value, "target": target, "sense": sense, "met": met}


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--hb-starts", type=int, default=5)
    ap.add_argument("--seed-starts", type=int, default=0, help="starts of the seed's (slow) method")
    ap.add_argument("--starts", type=int, default=20, help="common starts of the cold-solve comparison")
    ap.add_argument("--baseline-commit", default="68d0ec6", help="flapopt before issues 11-13 (main-job baseline)")
    ap.add_argument("--dask-cases", type=int, default=200)
    ap.add_argument("--skip-main-job", action="store_true")
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()
    report = {"load_average": os.getloadavg()}
    starts = None
    paths = {}
    for mode in ("expanded", "interpreted", "compiled"):
        if starts is None:
            starts = _common_starts(HoverProblem(kernels="interpreted"), args.starts)
        paths[mode] = _path(mode, starts)
    hp = paths["compiled"]["problem"]
    # the same compiled kernels, the stage-wise form solved by fatrop (flapopt.ocp.stagewise)
    paths["fatrop"] = _path("compiled", starts, solver="fatrop", hp=hp)
    paths["fatrop"]["build_s"] = hp.nlp.stagewise().build_time
    base = paths["expanded"]
    for mode, r in paths.items():
        objs = np.array([np.nan if o is None else o for o in r["objectives"]])
        ref = np.array([np.nan if o is None else o for o in base["objectives"]])
        r["max_objective_deviation_vs_expanded"] = float(np.nanmax(np.abs(objs / ref - 1)))
        r["starts_at_the_expanded_optimum"] = int(np.sum(np.abs(objs / ref - 1) <= 1e-8))
        r["same_floquet_verdicts"] = r["floquet_stable"] == base["floquet_stable"]
        report[f"flapopt_{mode}"] = {k: v for k, v in r.items() if k != "problem"}
    cold = paths["compiled"]["cold_solve_s_median"]
    # warm-started sweep and the global search, on the default (compiled) path
    searches = {}
    for solver in ("auto", "ipopt"):  # the default (ω₁-free solves on fatrop where available) and Ipopt only
        global_search(hp, starts=20, seed=0, solver=solver)
        t0 = time.perf_counter()
        res = global_search(hp, starts=20, seed=0, solver=solver)
        searches[solver] = (res, time.perf_counter() - t0)
    search, t_search = searches["auto"]
    search_i, t_search_i = searches["ipopt"]
    sweep = sweep_natural_frequency(hp, search.best, np.geomspace(60, 200, 20))
    warm = statistics.median(r["solve_s"] for r in sweep if r["success"])
    report["flapopt_compiled"].update({"warm_sweep_s_per_point_median": warm, "global_search_20_starts_s": t_search,
                                       "global_search_starts_run": search.starts,
                                       "best_objective": search.best.objective,
                                       "floquet": search.best.floquet_max_abs})
    report["flapopt_compiled"].update({"global_search_ipopt_only_20_starts_s": t_search_i,
                                       "global_search_ipopt_only_same_best": abs(
                                           search_i.best.objective / search.best.objective - 1) <= 1e-8})
    cold_f = paths["fatrop"]["cold_solve_s_median"]
    report["compile"] = _compile_first_use()
    # the scipy baselines from the same starts (in the scaled variables of x = [α₀, β₀, φ_β, γ₀, φ_γ, ω₁])
    pars = hp.parameters()
    c = np.array([pars["body_mass"] * G, pars["frequency_hz"], pars["damping_ratio"]])  # weight N, f Hz, ζ
    sp = ScipyHover(hp, c)
    x0s = [np.array([P[k] for k in hp.variable_names]) / X_SCALE for P in starts]
    bounds = [(-math.pi, math.pi), (-math.pi, math.pi), (-4 * math.pi, 4 * math.pi), (-math.pi, math.pi),
              (-4 * math.pi, 4 * math.pi), (2 * math.pi * 1 / X_SCALE[5], 2 * math.pi * 500 / X_SCALE[5])]
    for name, fun, n in (("harmonic_balance_slsqp", sp.harmonic_balance, args.hb_starts),
                         ("seed_method_time_march_slsqp", sp.time_march, args.seed_starts)):
        times, objs = [], []
        for x0 in x0s[:n]:
            res, dt = slsqp(fun, x0, bounds)
            if res.success:
                times.append(dt)
                objs.append(float(res.fun))
        t = statistics.median(times) if times else None
        report[name] = {"starts_run": n, "converged": len(times), "time_per_converged_start_s_median": t,
                        "objective_median": statistics.median(objs) if objs else None,
                        "ratio_vs_flapopt": (t / cold) if t else None}
    if not args.skip_main_job:
        report["main_job"] = _main_job(args.baseline_commit)
    if args.dask_cases > 0:
        report["dask"] = _dask_overhead(args.dask_cases)
    mj = report.get("main_job", {})
    runs = {r["label"]: r for r in (report.get("dask") or {}).get("runs", [])}
    dask_over = runs.get("dask-2", {}).get("overhead_vs_bare")
    report["table"] = {
        "cold_solve_vs_default_path": _row(cold / base["cold_solve_s_median"], 1 / 3),
        "cold_solve_fatrop_vs_default_path": _row(cold_f / base["cold_solve_s_median"], 1 / 3),
        "harmonic_balance_slowdown": _row(report["harmonic_balance_slsqp"]["ratio_vs_flapopt"], 20.0, ">="),
        "harmonic_balance_slowdown_vs_fatrop": _row(report["harmonic_balance_slsqp"]["ratio_vs_flapopt"] * cold / cold_f
                                                    if report["harmonic_balance_slsqp"]["ratio_vs_flapopt"] else None,
                                                    20.0, ">="),
        "warm_sweep_point_vs_cold": _row(warm / cold, 0.15),
        "global_search_in_cold_solves": _row(t_search / cold, 15.0),
        "global_search_ipopt_only_in_cold_solves": _row(t_search_i / cold, 15.0),
        "build_vs_default_path": _row(report["compile"]["build_from_cache_s"] / base["build_s"], 0.5),
        "first_use_compile_s": _row(report["compile"]["first_build_with_compile_s"], 15.0),
        "main_job_vs_baseline": _row(mj["wall_s"] / mj["baseline_wall_s"] if mj.get("baseline_wall_s") else None,
                                     0.3),
        "dask_overhead_fraction": _row(dask_over, 0.10),
        # the same cases solved bare on two forked processes: what Dask adds beyond the machine's own
        # two-process slowdown (benchmarks/batch.py)
        "dask_overhead_vs_parallel_bare": _row(runs.get("dask-2", {}).get("overhead_vs_bare_parallel"), 0.10),
    }
    if args.json:
        print(json.dumps(report, indent=2, default=float))
    else:
        for sec, d in report.items():
            print(f"[{sec}]")
            if isinstance(d, dict):
                for k, v in d.items():
                    print(f"  {k:48s} {v}")
            else:
                print(f"  {d}")


if __name__ == "__main__":
    main()
