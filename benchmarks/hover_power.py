"""Benchmark of the hover-power optimisation (issue 4): flapopt vs the seed's method vs plain scipy.

    python benchmarks/hover_power.py [--seed-starts 1] [--hb-starts 5] [--json]

Same physics (flapopt.model.WingModel: the same aerodynamics, modal wing and power), same
objective (mean-square power) and constraint (two-wing mean lift = weight), same starts, one run:

(a) flapopt: periodic LGR collocation (N = 40, d = 3), Ipopt, exact derivatives, built once;
(b) the seed's method in Python: scipy SLSQP with finite-difference gradients; every evaluation
    integrates the modal ODE over 50 wingbeats (ζ = 0.01) with solve_ivp to reach steady state
    and evaluates the last one — slow, so run on ``--seed-starts`` starts only;
(c) plain scipy, best effort: SLSQP with finite-difference gradients on a harmonic-balance
    periodic solution (Fourier spectral collocation of the linear modal equation on M = 64 points,
    one dense solve per evaluation).

Prints medians and ratios measured in this run (timings on a shared machine are noisy).
"""

from __future__ import annotations

import argparse
import json
import math
import statistics
import time

import casadi as ca
import numpy as np
from scipy import integrate as si
from scipy import optimize

from flapopt.design.hover import HoverProblem
from flapopt.design.hover_search import global_search
from flapopt.design.hover_sweeps import sweep_natural_frequency
from flapopt.model.constants import UP_INERTIAL, G
from flapopt.model.kinematics import Harmonic, Kinematics

X_SCALE = np.array([1.0, 1.0, 1.0, 1.0, 1.0, 2 * math.pi * 100])
P_REF = 0.05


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
        return float(np.mean(P * P)) / P_REF**2, lift - 1.0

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


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seed-starts", type=int, default=1)
    ap.add_argument("--hb-starts", type=int, default=5)
    ap.add_argument("--json", action="store_true")
    ap.add_argument("--compiled", action="store_true",
                    help="also measure flapopt with C-compiled NLP functions (compiles once, minutes, then cached)")
    args = ap.parse_args()
    report = {}
    if args.compiled:
        t0 = time.perf_counter()
        hpc = HoverProblem(ipopt_options={"ipopt.max_iter": 150}, compiled=True)
        t_first = time.perf_counter() - t0
        t0 = time.perf_counter()
        hpc = HoverProblem(ipopt_options={"ipopt.max_iter": 150}, compiled=True)
        t_cached = time.perf_counter() - t0
        global_search(hpc, starts=2, seed=99)
        t0 = time.perf_counter()
        sc = global_search(hpc, starts=20, seed=0)
        t_sc = time.perf_counter() - t0
        conv_c = [x for x in sc.candidates if x["success"]]
        sw = sweep_natural_frequency(hpc, sc.best, np.geomspace(60, 200, 20), with_summary=False)
        report["flapopt_compiled"] = {
            "first_build_with_compile_or_cache_s": t_first, "build_from_cache_s": t_cached,
            "cold_solve_s_median": statistics.median(x["solve_s"] for x in conv_c),
            "global_search_20_starts_s": t_sc,
            "warm_sweep_s_per_point_median": statistics.median(r["solve_s"] for r in sw if r["success"]),
            "best_objective": sc.best.objective,
        }

    # (a) flapopt
    builds = []
    for _ in range(3):
        t0 = time.perf_counter()
        hp = HoverProblem(ipopt_options={"ipopt.max_iter": 150})
        builds.append(time.perf_counter() - t0)
    pars = hp.parameters()
    c = np.array([pars["body_mass"] * G, pars["frequency_hz"], pars["damping_ratio"]])  # weight N, f Hz, ζ
    global_search(hp, starts=2, seed=99)  # warm-up: creates the warm-start solver
    t0 = time.perf_counter()
    search = global_search(hp, starts=20, seed=0)
    t_search = time.perf_counter() - t0
    conv = [x for x in search.candidates if x["success"]]
    # common starts for (a), (b), (c): seeded like the search (perturbed continuation kinematics)
    rng = np.random.default_rng(1)
    base = search.best.variables
    x0s, cold = [], []
    for _ in range(max(args.seed_starts, args.hb_starts, 5)):
        P = {k: base[k] + (math.radians(rng.normal(0, 4)) if "amplitude" in k else rng.normal(0, 0.15))
             for k in ("roll_amplitude", "pitch_amplitude", "pitch_phase", "deviation_amplitude", "deviation_phase")}
        P["natural_frequency"] = base["natural_frequency"] * math.exp(rng.normal(0, 0.15))
        x0s.append(np.array([P[k] for k in hp.variable_names]) / X_SCALE)
        cold.append(hp.solve(hp.start(**P)))
    st = hp.nlp._solvers[(False, None)].stats()
    fun_t = sum(float(st.get(f"t_wall_{k}", 0)) for k in ("nlp_f", "nlp_g", "nlp_grad_f", "nlp_jac_g", "nlp_hess_l"))
    tot_t = cold[-1].timings["solve_s"]
    sweep = sweep_natural_frequency(hp, search.best, np.geomspace(60, 200, 20), with_summary=False)
    warm = [r["solve_s"] for r in sweep if r["success"]]
    a_med = statistics.median(x["solve_s"] for x in conv)
    report["flapopt"] = {
        "build_s_median": statistics.median(builds), "cold_solve_s_median": a_med,
        "cold_solve_common_starts_s_median": statistics.median(r.timings["solve_s"] for r in cold),
        "cold_solve_common_starts_objectives": [r.objective for r in cold],
        "global_search_20_starts_s": t_search, "warm_sweep_s_per_point_median": statistics.median(warm),
        "iterations_median": statistics.median(x["iterations"] for x in conv),
        "last_solve_function_evaluations_s": fun_t, "last_solve_total_s": tot_t,
        "last_solve_ipopt_and_linear_algebra_s": tot_t - fun_t,
        "note_jit": "CasADi JIT (gcc -O1) measured once: solve 21 ms vs 58 ms interpreted, but build 279 s: not used",
        "best_objective": search.best.objective, "floquet": search.best.floquet_max_abs,
    }
    # (b) and (c) from the same starts (in the scaled variables of x = [α₀, β₀, φ_β, γ₀, φ_γ, ω₁])
    sp = ScipyHover(hp, c)
    bounds = [(-math.pi, math.pi), (-math.pi, math.pi), (-4 * math.pi, 4 * math.pi), (-math.pi, math.pi),
              (-4 * math.pi, 4 * math.pi), (2 * math.pi * 1 / X_SCALE[5], 2 * math.pi * 500 / X_SCALE[5])]
    for name, fun, n in (("harmonic_balance_slsqp", sp.harmonic_balance, args.hb_starts),
                         ("seed_method_time_march_slsqp", sp.time_march, args.seed_starts)):
        times, objs, evals = [], [], []
        for x0 in x0s[:n]:
            sp.evals = 0
            res, dt = slsqp(fun, x0, bounds)
            if res.success:
                times.append(dt)
                objs.append(float(res.fun))
            evals.append(sp.evals)
        report[name] = {"starts_run": n, "converged": len(times),
                        "time_per_converged_start_s_median": statistics.median(times) if times else None,
                        "objective_median": statistics.median(objs) if objs else None,
                        "evaluations_median": statistics.median(evals) if evals else None}
    a = report["flapopt"]["cold_solve_common_starts_s_median"]
    for name in ("harmonic_balance_slsqp", "seed_method_time_march_slsqp"):
        t = report[name]["time_per_converged_start_s_median"]
        report[name]["ratio_vs_flapopt"] = (t / a) if t else None
    targets = {"build_s_median": 1.0, "cold_solve_common_starts_s_median": 0.040, "global_search_20_starts_s": 1.5,
               "warm_sweep_s_per_point_median": 0.008}
    report["targets"] = {k: {"value": report["flapopt"][k], "target": v, "met": report["flapopt"][k] <= v}
                         for k, v in targets.items()}
    report["targets"]["speedup_vs_seed_method"] = {"value": report["seed_method_time_march_slsqp"]["ratio_vs_flapopt"],
                                                   "target": 1000}
    report["targets"]["speedup_vs_harmonic_balance"] = {"value": report["harmonic_balance_slsqp"]["ratio_vs_flapopt"],
                                                        "target": 20}
    if args.json:
        print(json.dumps(report, indent=2, default=float))
    else:
        for sec, d in report.items():
            print(f"[{sec}]")
            for k, v in d.items():
                print(f"  {k:48s} {v}")
        print(f"note: the seed's method ran on {args.seed_starts} start(s) only (it is slow).")


if __name__ == "__main__":
    main()
