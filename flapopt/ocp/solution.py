"""The one result type of every solve: :class:`Solution` — values by name, status, checks, JSON.

What ``success`` means (see ``docs/success.md``)::

    success = converged  and  stable  and  every check passed

``converged``
    Ipopt stopped at a point satisfying its tolerances (``Solve_Succeeded``) or its acceptable
    tolerances (``Solved_To_Acceptable_Level``, with a warning). The raw status is kept.
``stable``
    Periodic problems: every Floquet multiplier of the collocated linearised dynamics (of the
    problem's stability states) has modulus ≤ 1 + :data:`FLOQUET_TOL`; a periodic orbit that no
    simulation could settle on is not a usable answer. Non-periodic problems: True.
``checks``
    Named verdicts added by the layer that built the problem (e.g. a time-domain re-evaluation
    of lift and power against the NLP's quadrature), each with its tolerance and numbers.

``active_bounds`` lists every variable, state, control or inequality constraint that sits on a
bound at the solution: an optimum on a bound is a finding, not a detail.
"""

from __future__ import annotations

import json
import math

import casadi as ca
import numpy as np

from flapopt.errors import InputError

FLOQUET_TOL = 1e-9
ACCEPTABLE = ("Solved_To_Acceptable_Level",)
CONVERGED = ("Solve_Succeeded", *ACCEPTABLE)
BOUND_TOL = 1e-6  # scaled units: a variable this close to a bound is on it


def _clean(v):
    if isinstance(v, dict):
        return {str(k): _clean(x) for k, x in v.items()}
    if isinstance(v, (list, tuple)):
        return [_clean(x) for x in v]
    if isinstance(v, np.ndarray):
        return _clean(v.tolist())
    if isinstance(v, complex):
        return [_clean(v.real), _clean(v.imag)]
    if isinstance(v, (np.floating, float)):
        f = float(v)
        return f if math.isfinite(f) else None
    if isinstance(v, np.integer):
        return int(v)
    if isinstance(v, np.bool_):
        return bool(v)
    return v


def _scalar(a):
    a = np.asarray(a, float).ravel()
    return float(a[0]) if a.size == 1 else a


class Solution:
    """The outcome of one solve of a :class:`~flapopt.ocp.transcription.Collocation`.

    Attributes
    ----------
    status : str
        The solver's raw return status (or ``"exception: …"``).
    converged, stable, success : bool
        See the module docstring.
    objective : float or None
    variables, parameters, integrals : dict
        name -> float (or list for vector symbols), physical units.
    T : float
        Horizon length (s).
    floquet_multipliers : (n,) complex array (periodic problems; empty otherwise)
    active_bounds : list of dict
        ``name``, ``kind``, ``side`` ("lower"/"upper"), ``bound``, ``nodes`` (trajectories: how many nodes).
    warnings : list of str
    checks : dict
        name -> {"passed": bool, ...details}.
    iterations : int
    timings : dict
        ``build_s``, ``solve_s``, ``nlp_functions_s`` (wall-clock).
    stats : dict
        Selected solver statistics.
    """

    def __init__(self):
        self.nlp = None
        self.problem_name = ""
        self.status = "unknown"
        self.converged = False
        self.objective = None
        self.variables: dict = {}
        self.parameters: dict = {}
        self.integrals: dict = {}
        self.T = float("nan")
        self.floquet_multipliers = np.zeros(0, complex)
        self.periodic = False
        self.active_bounds: list = []
        self.warnings: list = []
        self.checks: dict = {}
        self.iterations = 0
        self.timings: dict = {}
        self.stats: dict = {}
        self.max_constraint_violation = float("nan")
        self.summary: dict = {}
        self.w = None
        self.lam_x = None
        self.lam_g = None
        self._c = None
        self._points = None
        self._nodes: dict = {}

    # ------------------------------------------------------------------------------------
    # construction
    # ------------------------------------------------------------------------------------
    @classmethod
    def from_nlp(cls, nlp, sol: dict, stats: dict, c: np.ndarray, lbw, ubw, elapsed: float) -> Solution:
        self = cls()
        self.nlp = nlp
        o = nlp.ocp
        self.problem_name = o.name
        self.periodic = nlp.periodic
        self.status = str(stats.get("return_status", "unknown"))
        self.converged = self.status in CONVERGED
        if self.status in ACCEPTABLE:
            self.warnings.append("solved to Ipopt's acceptable tolerances only")
        self.w = np.asarray(sol["x"], float).ravel()
        self.lam_x = np.asarray(sol["lam_x"], float).ravel()
        self.lam_g = np.asarray(sol["lam_g"], float).ravel()
        self._c = np.asarray(c, float)
        f = float(sol["f"])
        self.objective = f if math.isfinite(f) else None
        self.iterations = int(stats.get("iter_count", 0))
        self.timings = {"build_s": nlp.build_time, "solve_s": elapsed,
                        "t_proc_total_s": float(stats.get("t_proc_total", np.nan)),
                        "nlp_functions_s": sum(float(stats.get(f"t_wall_{k}", 0.0)) for k in
                                               ("nlp_f", "nlp_g", "nlp_grad_f", "nlp_jac_g", "nlp_hess_l"))}
        self.stats = {k: stats[k] for k in ("return_status", "iter_count", "success") if k in stats}
        g = np.asarray(sol["g"], float).ravel()
        viol = np.maximum(nlp.lbg - g, 0) + np.maximum(g - nlp.ubg, 0)
        self.max_constraint_violation = float(viol.max()) if viol.size else 0.0
        self._fill_values()
        self._fill_floquet()
        self._fill_active(g, lbw, ubw)
        return self

    @classmethod
    def failed(cls, nlp, status: str, c, w0) -> Solution:
        self = cls()
        self.nlp = nlp
        self.problem_name = nlp.ocp.name
        self.periodic = nlp.periodic
        self.status = status
        self._c = np.asarray(c, float)
        self.w = np.full(nlp.nw, np.nan)
        self.parameters = _named(nlp.ocp, "parameter", self._c)
        return self

    def _fill_values(self):
        nlp, o = self.nlp, self.nlp.ocp
        v0, I, b0, bf, t0, T, _J, _q = (np.asarray(x, float) for x in nlp._values(self.w, self._c))
        self._points = {"v": v0.ravel(), "I": I.ravel(), "b0": b0.ravel(), "bf": bf.ravel(),
                        "t0": float(t0.ravel()[0]), "T": float(T.ravel()[0])}
        self.T = float(T.ravel()[0])
        self.variables = _named(o, "variable", v0.ravel())
        self.parameters = _named(o, "parameter", self._c)
        self.integrals = {i.name: float(I.ravel()[k]) for k, i in enumerate(o.integrals)}

    def _fill_floquet(self):
        nlp, o = self.nlp, self.nlp.ocp
        if not nlp.periodic or nlp.nx == 0 or not np.all(np.isfinite(self.w)):
            return
        Phi = nlp.monodromy(self.w, self._c)
        sel = o._stability_states
        if sel is not None:
            idx, off = [], 0
            for nm in o.names("state"):
                n = o.declared(nm).size
                if nm in sel:
                    idx.extend(range(off, off + n))
                off += n
            Phi = Phi[np.ix_(idx, idx)]
        self.floquet_multipliers = np.linalg.eigvals(Phi) if Phi.size else np.zeros(0, complex)

    def _fill_active(self, g, lbw, ubw):
        nlp, o = self.nlp, self.nlp.ocp
        w = self.w
        out = []
        for kind, keys in (("variable", ("v",)), ("state", ("xk", "X")), ("control", ("U",))):
            off = 0
            for nm in o.names(kind):
                dcl = o.declared(nm)
                for e in range(dcl.size):
                    row = off + e
                    cols = np.concatenate([nlp.idx[k][row] if k != "v" else nlp.idx[k][row, :1] for k in keys])
                    if kind == "variable" and lbw[cols[0]] == ubw[cols[0]]:
                        continue  # a fixed variable is a setting, not a finding
                    for side, b in (("lower", lbw), ("upper", ubw)):
                        bv = b[cols]
                        fin = np.isfinite(bv)
                        hit = fin & (np.abs(w[cols] - bv) <= BOUND_TOL * np.maximum(1.0, np.abs(bv)))
                        if hit.any():
                            label = nm if dcl.size == 1 else f"{nm}[{e}]"
                            out.append({"name": label, "kind": kind, "side": side,
                                        "bound": float(bv[hit][0] * _scale_of(nlp, kind, row)),
                                        "nodes": int(hit.sum()) if kind != "variable" else None})
                off += dcl.size
        # inequality constraints on a bound
        ineq = nlp.lbg < nlp.ubg
        for side, b in (("lower", nlp.lbg), ("upper", nlp.ubg)):
            hit = ineq & np.isfinite(b) & (np.abs(g - b) <= 1e-7 + BOUND_TOL * np.abs(b))
            if hit.any():
                for name, kind, count, first in _constraint_names(nlp, np.flatnonzero(hit)):
                    out.append({"name": name, "kind": kind, "side": side, "bound": float(b[first]), "nodes": count})
        self.active_bounds = out
        if out:
            self.warnings.append("active bounds: " + ", ".join(f"{a['name']} ({a['side']})" for a in out))

    def _fill_nodes(self):
        """States, controls and path outputs at the nodes, for JSON and detached solutions."""
        t, vals = self.sample_all()
        self._nodes = {"t": t, **vals}

    # ------------------------------------------------------------------------------------
    # verdicts
    # ------------------------------------------------------------------------------------
    @property
    def floquet_max_abs(self) -> float:
        return float(np.abs(self.floquet_multipliers).max()) if self.floquet_multipliers.size else 0.0

    @property
    def stable(self) -> bool:
        if not self.periodic:
            return True
        if self.nlp is not None and self.nlp.nx == 0:
            return True
        return bool(self.floquet_multipliers.size) and self.floquet_max_abs <= 1.0 + FLOQUET_TOL

    @property
    def success(self) -> bool:
        return bool(self.converged and self.stable and all(c.get("passed", False) for c in self.checks.values()))

    def add_check(self, name: str, passed: bool, **details) -> None:
        """Record a named verdict (with its tolerance and numbers) that ``success`` requires."""
        self.checks[name] = {"passed": bool(passed), **details}
        if not passed:
            self.warnings.append(f"check failed: {name}")

    @property
    def reasons(self) -> list[str]:
        """Why ``success`` is False (empty when it is True)."""
        out = []
        if not self.converged:
            out.append(f"solver: {self.status}")
        if not self.stable:
            out.append(f"unstable periodic orbit (max |Floquet multiplier| = {self.floquet_max_abs:.6g} > 1)")
        out += [f"check failed: {k}" for k, c in self.checks.items() if not c.get("passed", False)]
        return out

    # ------------------------------------------------------------------------------------
    # values by name
    # ------------------------------------------------------------------------------------
    def _require(self):
        if self.nlp is None:
            raise InputError("this solution was loaded from JSON without its problem: only stored names are "
                             "available (attach it with Solution.from_dict(d, nlp))")
        if self.w is None or not np.all(np.isfinite(self.w)):
            raise InputError(f"the solve failed ({self.status}): it has no values")

    def value(self, item):
        """Value of a time-independent quantity: a variable, parameter, ``"T"``, an integral, a point output,
        or any point expression (e.g. ``ocp.at_t0(u)``)."""
        if isinstance(item, str):
            for store in (self.variables, self.parameters, self.integrals):
                if item in store:
                    return store[item]
            if item == "T":
                return self.T
            if item == "objective":
                return self.objective
            if self.nlp is None:
                if item in self._nodes:
                    raise InputError(f"{item!r} is a trajectory: use sample({item!r})")
                raise InputError(f"{item!r} is not stored in this solution")
            o = self.nlp.ocp
            if item in o.outputs:
                expr = o.outputs[item][0]
            else:
                dcl = o.declared(item)
                raise InputError(f"{item!r} is a {dcl.kind} trajectory: use sample({item!r}) or "
                                 f"value(ocp.at_t0(...)) / value(ocp.at_tf(...))")
        else:
            expr = item if isinstance(item, ca.SX) else ca.SX(item)
        self._require()
        o = self.nlp.ocp
        if o.kind_of(expr) == "path":
            raise InputError("value() takes a point expression; this one depends on t, states or controls: "
                             "use sample()")
        return _scalar(self._point_function(expr)(*self._point_args()))

    def integral(self, item) -> float:
        """∫ over the horizon of a declared integral (by name) or of any path expression (same quadrature)."""
        if isinstance(item, str) and item in self.integrals:
            return self.integrals[item]
        if isinstance(item, str) and self.nlp is None:
            raise InputError(f"{item!r} is not a stored integral of this solution (stored: "
                             f"{', '.join(self.integrals) or 'none'})")
        self._require()
        return self._quadrature(*self._expression(item))

    def rms(self, item: str) -> float:
        """√(∫ item² dt / T) of a named path quantity (an output, state or control), by the same
        quadrature as :meth:`integral` (e.g. P_RMS of the output ``"power"``, Eq. 5.6)."""
        self._require()
        key, expr = self._expression(item)
        return math.sqrt(max(self._quadrature(f"{key}**2", ca.SX(expr) ** 2) / self.T, 0.0))

    def _quadrature(self, key, expr) -> float:
        nlp = self.nlp
        k = np.repeat(np.arange(nlp.N), nlp.scheme.degree)
        s = np.tile(nlp.scheme.points, nlp.N)
        vals = self._evaluate(expr, k, s, key)
        h = self.T / nlp.N
        return float(h * np.sum(np.tile(nlp.scheme.weights, nlp.N) * vals.reshape(nlp.N * nlp.scheme.degree, -1)[:, 0]))

    def sample(self, item, grid="nodes", *, refine: int = 1):
        """(t, values) of a state, control, output or any expression on a grid.

        Parameters
        ----------
        item : str or casadi.SX
        grid : {"nodes", "intervals"} or array of times (s)
            ``"nodes"``: t₀ and every collocation point (and t_f if not one); ``"intervals"``: the
            interval ends, ``refine`` equally spaced points per interval; an array: those times
            (wrapped into the horizon for periodic problems).

        Returns
        -------
        t : (M,) array, s
        values : (M,) array for scalars, (M, n) otherwise
        """
        if self.nlp is None:
            if isinstance(item, str) and item in self._nodes and (isinstance(grid, str) and grid == "nodes"):
                return np.asarray(self._nodes["t"]), np.asarray(self._nodes[item])
            raise InputError("a solution loaded from JSON can only sample stored names on grid='nodes'")
        self._require()
        key, expr = self._expression(item)
        k, s, t = self._grid(grid, refine)
        vals = self._evaluate(expr, k, s, key)
        return t, (vals[:, 0] if vals.shape[1] == 1 else vals)

    def sample_all(self, grid="nodes"):
        """(t, {name: values}) for every state, control and path output on a grid."""
        o = self.nlp.ocp
        k, s, t = self._grid(grid, 1)
        out = {}
        for nm in (*o.names("state"), *o.names("control"), *[n for n in o.outputs
                                                            if o.kind_of(o.outputs[n][0]) == "path"]):
            v = self._evaluate(o.resolve(nm)[1], k, s, nm)
            out[nm] = v[:, 0] if v.shape[1] == 1 else v
        return t, out

    def as_guess(self) -> dict:
        """name -> value / callable of t: a start for the same problem on another grid."""
        o = self.nlp.ocp
        g = {nm: self.variables[nm] for nm in o.names("variable")}
        for nm in (*o.names("state"), *o.names("control")):
            g[nm] = (lambda tt, nm=nm: self.sample(nm, np.asarray(tt, float))[1])
        return g

    # internals -----------------------------------------------------------------------------
    def _grid(self, grid, refine):
        nlp = self.nlp
        N, pts = nlp.N, nlp.scheme.points
        h = self.T / N
        t0 = self._points["t0"]
        if isinstance(grid, str):
            if grid == "nodes":
                k = np.r_[0, np.repeat(np.arange(N), pts.size)]
                s = np.r_[0.0, np.tile(pts, N)]
                if not nlp.scheme.ends_on_point:
                    k, s = np.r_[k, N - 1], np.r_[s, 1.0]
            elif grid == "intervals":
                m = max(int(refine), 1)
                frac = np.arange(m) / m
                k = np.r_[np.repeat(np.arange(N), m), N - 1]
                s = np.r_[np.tile(frac, N), 1.0]
            else:
                raise InputError(f"grid must be 'nodes', 'intervals' or an array of times, got {grid!r}")
            return k, s, t0 + (k + s) * h
        t = np.atleast_1d(np.asarray(grid, float))
        if not np.all(np.isfinite(t)):
            raise InputError("sample times must be finite")
        rel = (t - t0) / h
        if nlp.periodic:
            rel = np.mod(rel, N)
        elif np.any(rel < -1e-9) or np.any(rel > N + 1e-9):
            raise InputError(f"sample times must lie in the horizon [{t0:g}, {t0 + self.T:g}] s")
        k = np.clip(np.floor(rel).astype(int), 0, N - 1)
        return k, rel - k, t

    def _point_args(self):
        P = self._points
        return [P["v"] * 1.0, self._c, P["I"], P["b0"], P["bf"], P["t0"], P["t0"] + P["T"]]

    def _point_function(self, expr):
        o = self.nlp.ocp
        syms = [o.symbols("variable"), o.symbols("parameter"), *self.nlp._point_symbols()]
        return ca.Function("point_value", syms, [expr])

    def _expression(self, item):
        """(cache key, expression) of a name (resolved by :meth:`OCP.resolve`) or an expression (key None)."""
        if isinstance(item, str):
            kind, expr = self.nlp.ocp.resolve(item)
            if kind == "integral":
                raise InputError(f"{item!r} is an integral over the horizon, a single value: use value({item!r})")
            return item, expr
        return None, item if isinstance(item, ca.SX) else ca.SX(item)

    def _evaluate(self, expr, k, s, key=None) -> np.ndarray:
        nlp = self.nlp
        x, u = nlp.trajectory_at(self.w, k, s)
        h = self.T / nlp.N
        t = self._points["t0"] + (k + s) * h
        f = nlp.sampler(key, expr, t.size)
        P = self._point_args()
        res = f(t[None, :], x.T, u.T, P[0], P[1], P[2], P[3], P[4], P[5], P[6])
        return np.asarray(res, float).T

    def to_record(self) -> dict:
        """The flat record of the batch protocol (``docs/batch.md``): status, success, objective, ``x``
        (the static variables in declaration order), iterations, solve time and scalar ``outputs``
        (variables, parameters, integrals, ``T``, Floquet, and the problem's ``summary``)."""
        outputs = {}
        for store in (self.variables, self.parameters, self.integrals):
            outputs.update({k: v for k, v in store.items() if isinstance(v, float)})
        outputs.update(T=self.T, stable=self.stable, converged=self.converged,
                       max_constraint_violation=self.max_constraint_violation,
                       active_bounds=", ".join(f"{a['name']} ({a['side']})" for a in self.active_bounds))
        if self.periodic:
            outputs["floquet_max_abs"] = self.floquet_max_abs
        outputs.update(self.summary)
        xs = []
        for v in self.variables.values():
            xs.extend(v if isinstance(v, list) else [v])
        outputs["reasons"] = "; ".join(self.reasons)
        return {"status": self.status, "success": self.success, "objective": self.objective, "x": xs,
                "iterations": self.iterations, "solve_time_s": self.timings.get("solve_s"), "outputs": outputs}

    # ------------------------------------------------------------------------------------
    # JSON
    # ------------------------------------------------------------------------------------
    def to_dict(self, *, with_trajectories: bool = True, with_vectors: bool = True) -> dict:
        d = {
            "problem": self.problem_name, "status": self.status, "converged": self.converged,
            "success": self.success, "stable": self.stable, "reasons": self.reasons,
            "objective": self.objective, "T": self.T, "variables": self.variables,
            "parameters": self.parameters, "integrals": self.integrals,
            "floquet_max_abs": self.floquet_max_abs if self.periodic else None,
            "floquet_multipliers": [[float(m.real), float(m.imag)] for m in self.floquet_multipliers],
            "periodic": self.periodic, "active_bounds": self.active_bounds, "warnings": self.warnings,
            "checks": self.checks, "iterations": self.iterations, "timings": self.timings, "stats": self.stats,
            "max_constraint_violation": self.max_constraint_violation, "summary": self.summary,
        }
        if with_trajectories:
            if not self._nodes and self.nlp is not None and self.w is not None and np.all(np.isfinite(self.w)):
                self._fill_nodes()
            d["trajectories"] = self._nodes
        if with_vectors:
            d["w"] = self.w
            d["lam_x"] = self.lam_x
            d["lam_g"] = self.lam_g
            d["c"] = self._c
        return _clean(d)

    def to_json(self, **kw) -> str:
        return json.dumps(self.to_dict(**kw), allow_nan=False)

    @classmethod
    def from_dict(cls, d: dict, nlp=None) -> Solution:
        """A solution from :meth:`to_dict`; with ``nlp`` (the same problem and grid) fully re-attached."""
        self = cls()
        self.problem_name = d.get("problem", "")
        self.status = d["status"]
        self.converged = bool(d["converged"])
        self.objective = d.get("objective")
        self.T = float("nan") if d.get("T") is None else float(d["T"])
        self.variables = dict(d.get("variables", {}))
        self.parameters = dict(d.get("parameters", {}))
        self.integrals = dict(d.get("integrals", {}))
        self.floquet_multipliers = np.array([complex(a, b) for a, b in d.get("floquet_multipliers", [])])
        self.periodic = bool(d.get("periodic", False))
        self.active_bounds = list(d.get("active_bounds", []))
        self.warnings = list(d.get("warnings", []))
        self.checks = dict(d.get("checks", {}))
        self.iterations = int(d.get("iterations", 0))
        self.timings = dict(d.get("timings", {}))
        self.stats = dict(d.get("stats", {}))
        self.max_constraint_violation = d.get("max_constraint_violation")
        self.summary = dict(d.get("summary", {}))
        self._nodes = {k: np.asarray(v, float) for k, v in (d.get("trajectories") or {}).items()}
        for key in ("w", "lam_x", "lam_g"):
            if d.get(key) is not None:
                setattr(self, key, np.array([np.nan if v is None else v for v in d[key]], float))
        self._c = None if d.get("c") is None else np.asarray(d["c"], float)
        if nlp is not None:
            if self.w is None or self.w.size != nlp.nw:
                raise InputError(f"this solution does not belong to that NLP ({nlp.nw} variables expected)")
            self.nlp = nlp
            if np.all(np.isfinite(self.w)):
                self._fill_values()
        return self

    def __repr__(self) -> str:
        return (f"Solution({self.problem_name!r}, status={self.status!r}, success={self.success}, "
                f"objective={self.objective!r}, iterations={self.iterations})")


def _named(o, kind: str, vec: np.ndarray) -> dict:
    out, off = {}, 0
    for nm in o.names(kind):
        n = o.declared(nm).size
        val = vec[off:off + n]
        out[nm] = float(val[0]) if n == 1 else [float(v) for v in val]
        off += n
    return out


def _scale_of(nlp, kind: str, row: int) -> float:
    return float({"variable": nlp.vs, "state": nlp.xs, "control": nlp.us}[kind][row])


def _constraint_names(nlp, rows: np.ndarray):
    """(name, kind, count, first row) for constraint rows (path rows of all intervals grouped by constraint).

    Row order (:mod:`flapopt.ocp.assembly`): interval blocks, statics links, end rows, point rows. The
    end rows of kind ``control`` bound the controls' values at an end (those with a finite bound, in
    declaration order): each is named by its control (``"u at t0"``).
    """
    path = nlp._path
    npath = sum(int(c.expr.numel()) for c in path)
    n_eq_stage = nlp._stage_rows - nlp.scheme.degree * npath
    counts: dict = {}
    first: dict = {}
    o = nlp.ocp
    clo, chi = nlp._declared_bounds("control") if nlp.nu else (np.zeros(0), np.zeros(0))
    entries = [nm if o.declared(nm).size == 1 else f"{nm}[{e}]" for nm in o.names("control")
               for e in range(o.declared(nm).size)]
    bounded = [entries[i] for i in np.flatnonzero(np.isfinite(clo) | np.isfinite(chi))]

    def add(key, row):
        counts[key] = counts.get(key, 0) + 1
        first.setdefault(key, int(row))

    for r in rows:
        if r < nlp._n_stage_total:
            local = r % nlp._stage_rows - n_eq_stage
            if local >= 0 and npath:
                add((_path_name(path, int(local) % npath), "path"), r)
            continue
        r2 = r - nlp._n_stage_total - nlp._n_links
        if r2 < 0:
            continue  # statics links are equalities
        for label, kind, n in nlp._end_rows:
            if r2 < n:
                name = _path_name(path, r2) if kind == "path" else bounded[r2]
                add((f"{name} at {label}", "path" if kind == "path" else "control"), r)
                break
            r2 -= n
        else:
            off = 0
            for c in nlp._point_constraints:
                n = int(c.expr.numel())
                if off <= r2 < off + n:
                    add((c.name, "point"), r)
                off += n
    return [(n, k, c, first[(n, k)]) for (n, k), c in counts.items()]


def _path_name(path, j: int) -> str:
    off = 0
    for c in path:
        n = int(c.expr.numel())
        if off <= j < off + n:
            return c.name if n == 1 else f"{c.name}[{j - off}]"
        off += n
    return "path"
