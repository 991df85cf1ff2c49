"""Small CasADi/Ipopt problems for the batch tests and the fallback benchmark.

They follow the problem protocol of ``docs/batch.md``: a factory returns an object with
``parameters`` and ``solve(params, *, start, seed, max_iter, warm_start) -> dict``.

* :func:`rosenbrock` — the chained Rosenbrock function in ``n`` variables with sampled
  starts, plus an ``inject`` parameter for failure injection: ``"raise"`` raises,
  ``"hang"`` sleeps forever, ``"exit"`` calls ``os._exit(3)``, ``"sigkill"`` kills its own
  process, ``"bad_result"`` returns a dict without the protocol keys, ``"sleep"`` sleeps
  ``sleep_s`` before solving (slow cases).  It uses the optional parts of the protocol:
  ``parameter_info`` (b > 0, sleep_s >= 0, inject one of a list), ``validate`` (sleep_s
  only with inject = "sleep") and ``default_time_limit_s`` (the fixed setting of that
  name).  With the fixed setting ``log = PATH`` every solve appends one JSON line to PATH,
  so tests can count how often each case was solved, by whom.
* :func:`tilted_double_well` — two local minima; continuation keeps one branch.
* :func:`circle_tradeoff` — a two-objective toy with an analytic Pareto front for the
  epsilon-constraint helper.
"""

from __future__ import annotations

import json
import os
import random
import signal
import time

import casadi as ca

_BUILDS = [0]
_OPTS = {"ipopt.print_level": 0, "print_time": 0, "ipopt.sb": "yes"}


def _result(solver, sol, t0, outputs=None) -> dict:
    stats = solver.stats()
    return {
        "status": stats["return_status"], "success": bool(stats["success"]), "objective": float(sol["f"]),
        "x": [float(v) for v in sol["x"].full().ravel()], "iterations": int(stats["iter_count"]),
        "solve_time_s": time.perf_counter() - t0, "outputs": outputs or {},
        "lam_g": [float(v) for v in sol["lam_g"].full().ravel()],
    }


INJECT = ["none", "raise", "hang", "exit", "sigkill", "bad_result", "sleep"]


class Rosenbrock:
    """Chained Rosenbrock ``sum b (x[i+1] - x[i]^2)^2 + (a - x[i])^2``, parameters a and b."""

    parameter_info = {
        "b": {"gt": 0, "doc": "curvature of the valley"},
        "inject": {"choices": INJECT},
        "sleep_s": {"ge": 0, "unit": "s"},
        "max_cpu_time": {"gt": 0, "unit": "s"},
    }

    def __init__(self, n: int = 2, max_iter_default: int = 3000, default_time_limit_s: float | None = None,
                 log: str | None = None) -> None:
        self.n = n
        self.log = log
        if default_time_limit_s is not None:
            self.default_time_limit_s = default_time_limit_s
        _BUILDS[0] += 1
        x = ca.MX.sym("x", n)
        p = ca.MX.sym("p", 2)
        f = sum(p[1] * (x[i + 1] - x[i] ** 2) ** 2 + (p[0] - x[i]) ** 2 for i in range(n - 1))
        self._nlp = {"x": x, "p": p, "f": f}
        self._solvers: dict = {}
        self.parameters = {"a": 1.0, "b": 100.0, "inject": "none", "sleep_s": 0.0, "max_cpu_time": 1e6}
        self._max_iter_default = max_iter_default

    def validate(self, params: dict) -> None:
        """Refuse a sleep time without the sleep injection (it would be silently ignored)."""
        if params.get("sleep_s", 0.0) > 0 and params.get("inject", "none") != "sleep":
            raise ValueError(f"sleep_s = {params['sleep_s']!r} needs inject = 'sleep'")

    def builds_seen(self) -> int:
        """How many Rosenbrock problems this process has built (1 when the cache works)."""
        return _BUILDS[0]

    def _solver(self, max_iter: int):
        if max_iter not in self._solvers:
            opts = dict(_OPTS, **{"ipopt.max_iter": max_iter})
            self._solvers[max_iter] = ca.nlpsol("rosen", "ipopt", self._nlp, opts)
        return self._solvers[max_iter]

    def solve(self, params, *, start, seed, max_iter=None, warm_start=None) -> dict:
        p = {**self.parameters, **params}
        if self.log:
            with open(self.log, "a", encoding="utf-8") as fh:  # one short append per solve
                fh.write(json.dumps({"params": params, "start": start, "seed": seed, "pid": os.getpid()}) + "\n")
        inject = p["inject"]
        if inject == "raise":
            raise RuntimeError(f"injected failure (start {start})")
        if inject == "hang":
            time.sleep(10_000)
        if inject == "exit":
            os._exit(3)
        if inject == "sigkill":
            os.kill(os.getpid(), signal.SIGKILL)
        if inject == "bad_result":
            return {"status": "oops"}
        if inject == "sleep":
            time.sleep(float(p["sleep_s"]))
        rng = random.Random(seed)
        x0 = warm_start["x"] if warm_start else [rng.uniform(-2.0, 2.0) for _ in range(self.n)]
        solver = self._solver(max_iter or self._max_iter_default)
        t0 = time.perf_counter()
        sol = solver(x0=x0, p=[p["a"], p["b"]])
        res = _result(solver, sol, t0, {"x0_norm": sum(v * v for v in x0) ** 0.5})
        res["outputs"]["x_first"] = res["x"][0]
        res["outputs"]["omp_threads"] = os.environ.get("OMP_NUM_THREADS")
        res["outputs"]["builds"] = self.builds_seen()
        return res


def rosenbrock(n: int = 2, default_time_limit_s: float | None = None, log: str | None = None) -> Rosenbrock:
    """Factory of the chained Rosenbrock problem in ``n`` variables."""
    return Rosenbrock(n, default_time_limit_s=default_time_limit_s, log=log)


build_problem = rosenbrock  # lets this file be used as a script reference too


class TiltedDoubleWell:
    """``min (x^2 - 1)^2 + c x``: minima near x = -1 and x = +1; c tilts which is global."""

    parameters = {"c": 0.0}

    def __init__(self) -> None:
        x = ca.MX.sym("x")
        c = ca.MX.sym("c")
        self._solver = ca.nlpsol("well", "ipopt", {"x": x, "p": c, "f": (x**2 - 1) ** 2 + c * x}, _OPTS)

    def solve(self, params, *, start, seed, max_iter=None, warm_start=None) -> dict:
        x0 = warm_start["x"] if warm_start else [random.Random(seed).uniform(-1.5, 1.5)]
        t0 = time.perf_counter()
        sol = self._solver(x0=x0, p=params.get("c", 0.0))
        return _result(self._solver, sol, t0, {"x": float(sol["x"])})


def tilted_double_well() -> TiltedDoubleWell:
    """Factory of :class:`TiltedDoubleWell`."""
    return TiltedDoubleWell()


class CircleTradeoff:
    """``min f1 = (x-1)^2 + (y-1)^2`` subject to ``f2 = x^2 + y^2 <= eps``.

    On the front the optimum is ``t (1, 1)`` with ``t = sqrt(eps / 2)``, so
    ``f1 = 2 (1 - t)^2`` for ``eps < 2``.
    """

    parameters = {"eps": 1e9}

    def __init__(self) -> None:
        z = ca.MX.sym("z", 2)
        eps = ca.MX.sym("eps")
        f2 = z[0] ** 2 + z[1] ** 2
        nlp = {"x": z, "p": eps, "f": (z[0] - 1) ** 2 + (z[1] - 1) ** 2, "g": f2 - eps}
        self._solver = ca.nlpsol("circle", "ipopt", nlp, _OPTS)
        self._f2 = ca.Function("f2", [z], [f2])

    def solve(self, params, *, start, seed, max_iter=None, warm_start=None) -> dict:
        rng = random.Random(seed)
        x0 = warm_start["x"] if warm_start else [rng.uniform(-1, 0), rng.uniform(-1, 0)]
        t0 = time.perf_counter()
        sol = self._solver(x0=x0, p=params.get("eps", 1e9), ubg=0)
        res = _result(self._solver, sol, t0)
        res["outputs"] = {"f2": float(self._f2(sol["x"]))}
        return res


def circle_tradeoff() -> CircleTradeoff:
    """Factory of :class:`CircleTradeoff`."""
    return CircleTradeoff()


def broken_factory(**settings):
    """A factory that always raises (problem build failure)."""
    raise ValueError(f"cannot build with {settings}")
