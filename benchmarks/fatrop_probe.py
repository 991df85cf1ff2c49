"""Probe of the structure-exploiting lever: fatrop against Ipopt + MUMPS on one stage-wise collocation NLP.

flapopt's own problems run on fatrop through :mod:`flapopt.ocp.stagewise` (``solver="fatrop"``;
measured by ``benchmarks/hover_power.py``). This script keeps the solver-only comparison: a
nonlinear pendulum-on-a-cart swing-up (4 states, 1 control, Radau collocation of degree ``d`` on
``N`` intervals, fixed horizon), written once with the variables ordered
``x_0, [X_0, u_0], x_1, …, x_N`` and, per interval, the gap-closing constraint
``x_{k+1} − D·[x_k, X_k] = 0`` first and the collocation equations after it — the layout
fatrop's ``structure_detection="manual"`` needs. The same NLP (same variables, rows, start) goes
to Ipopt (MUMPS) and to fatrop; both with exact Hessians, tolerance 1e-10.

Prints the median solve time of each, the iterations, the time per iteration, the objectives'
relative difference and the speed-up of fatrop over Ipopt.

Usage::

    python benchmarks/fatrop_probe.py [--intervals 40 160] [--degree 3] [--repeats 5] [--json]
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
import time

import casadi as ca
import numpy as np


def stagewise_nlp(n: int, d: int, horizon: float = 3.0):
    """The swing-up NLP in stage-wise order; returns (nlp, bounds, structure)."""
    nx = 4
    C, D, B = (np.asarray(m) for m in ca.collocation_coeff(ca.collocation_points(d, "radau")))

    def rhs(x, u):  # pendulum angle, rate, cart position, velocity; the cart is pushed by u
        return ca.vertcat(x[1], -9.81 * ca.sin(x[0]) - 0.1 * x[1] + u * ca.cos(x[0]), x[3], u - 0.05 * x[3])

    h = horizon / n
    w, lbw, ubw, g, J = [], [], [], [], 0
    xk = ca.SX.sym("x0", nx)
    w.append(xk)
    lbw += [0.0] * nx
    ubw += [0.0] * nx
    for k in range(n):
        Xc, uk = ca.SX.sym(f"X{k}", nx, d), ca.SX.sym(f"u{k}")
        w += [ca.vec(Xc), uk]
        lbw += [-np.inf] * (nx * d) + [-20.0]
        ubw += [np.inf] * (nx * d) + [20.0]
        Z = ca.horzcat(xk, Xc)
        dZ = Z @ C
        colloc = [dZ[:, j] - h * rhs(Xc[:, j], uk) for j in range(d)]
        J += sum(B[j] * h * uk**2 for j in range(d))
        xn = ca.SX.sym(f"x{k + 1}", nx)
        g += [xn - Z @ D, ca.vertcat(*colloc)]  # gap-closing first (x_{k+1} − F), then the stage's equations
        w.append(xn)
        last = k == n - 1
        lbw += [np.pi, 0.0, -np.inf, -np.inf] if last else [-np.inf] * nx
        ubw += [np.pi, 0.0, np.inf, np.inf] if last else [np.inf] * nx
        xk = xn
    nlp = {"x": ca.vertcat(*w), "f": J, "g": ca.vertcat(*g)}
    ng = nlp["g"].numel()
    bounds = {"lbx": lbw, "ubx": ubw, "lbg": np.zeros(ng), "ubg": np.zeros(ng)}
    structure = {"nx": [nx] * (n + 1), "nu": [nx * d + 1] * n + [0], "ng": [nx * d] * n + [0], "N": n}
    return nlp, bounds, structure


def timed(solver, bounds, x0, repeats: int) -> dict:
    solver(x0=x0, **bounds)  # first call: allocation, not timed
    walls, sol = [], None
    for _ in range(repeats):
        t = time.perf_counter()
        sol = solver(x0=x0, **bounds)
        walls.append(time.perf_counter() - t)
    st = solver.stats()
    wall = statistics.median(walls)
    its = int(st.get("iter_count") or 0)
    return {"solve_s": wall, "iterations": its, "per_iteration_ms": 1e3 * wall / max(its, 1),
            "objective": float(sol["f"]), "success": bool(st.get("success"))}


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--intervals", type=int, nargs="+", default=[40, 160])
    p.add_argument("--degree", type=int, default=3)
    p.add_argument("--repeats", type=int, default=5)
    p.add_argument("--json", action="store_true")
    a = p.parse_args(argv)
    if not ca.has_nlpsol("fatrop"):
        print("this CasADi build has no fatrop plugin", file=sys.stderr)
        return 1
    rows = []
    for n in a.intervals:
        nlp, bounds, structure = stagewise_nlp(n, a.degree)
        x0 = np.zeros(nlp["x"].numel())
        ipopt = ca.nlpsol("ipopt", "ipopt", nlp, {"expand": True, "print_time": False, "ipopt.print_level": 0,
                                                   "ipopt.sb": "yes", "ipopt.tol": 1e-10})
        fatrop = ca.nlpsol("fatrop", "fatrop", nlp, {"expand": True, "print_time": False, "fatrop.print_level": 0,
                                                      "fatrop.tol": 1e-10, "structure_detection": "manual",
                                                      **structure})
        ri, rf = timed(ipopt, bounds, x0, a.repeats), timed(fatrop, bounds, x0, a.repeats)
        rows.append({"intervals": n, "degree": a.degree, "variables": int(nlp["x"].numel()), "ipopt": ri,
                     "fatrop": rf, "speedup": ri["solve_s"] / rf["solve_s"],
                     "objective_rel_diff": abs(rf["objective"] / ri["objective"] - 1)})
    if a.json:
        print(json.dumps({"rows": rows}, indent=2))
        return 0
    print(f"{'N':>4s} {'vars':>6s} {'ipopt ms':>9s} {'it':>4s} {'ms/it':>6s} {'fatrop ms':>10s} {'it':>4s} "
          f"{'ms/it':>6s} {'speed-up':>9s} {'obj rel diff':>13s}")
    for r in rows:
        i, f = r["ipopt"], r["fatrop"]
        print(f"{r['intervals']:4d} {r['variables']:6d} {1e3 * i['solve_s']:9.1f} {i['iterations']:4d} "
              f"{i['per_iteration_ms']:6.2f} {1e3 * f['solve_s']:10.1f} {f['iterations']:4d} "
              f"{f['per_iteration_ms']:6.2f} {r['speedup']:8.2f}x {r['objective_rel_diff']:13.1e}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
