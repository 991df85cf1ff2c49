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

import dataclasses
import json
import math

import numpy as np

from flapopt.errors import InputError
from flapopt.ocp.view import SolutionView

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


@dataclasses.dataclass(eq=False, repr=False)
class Solution:
    """The outcome of one solve of a :class:`~flapopt.ocp.transcription.Collocation`.

    A record — every field below but ``nlp`` is serialised by :meth:`to_dict` and restored by
    :meth:`from_dict`. What needs the NLP (:meth:`value`, :meth:`sample`, :meth:`integral`,
    :meth:`rms`) is its :attr:`view`, a :class:`~flapopt.ocp.view.SolutionView` bound to the record and
    its NLP (detached, stored names only, when the record was loaded without one). Fields change
    only through its methods (:meth:`add_check`, :meth:`add_stats`, :meth:`mark_failed`,
    :meth:`count_preceding`, :meth:`record_sweep_value`); the problem's
    ``summary`` dict is the one place callers add their own numbers.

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
    summary : dict
        Scalar numbers the problem class adds (e.g. ``power_rms_W``).
    sweep_value : float or None
        The value of the swept quantity this solution belongs to (:func:`flapopt.ocp.sweep`).
    w, lam_x, lam_g : (nw,), (nw,), (ng,) arrays or None
        Decision vector and multipliers, scaled (CasADi's sign convention).
    c : (nc,) array or None
        The parameter vector of the solve.
    trajectories : dict
        ``"t"`` and every state, control and path output at the nodes (filled for JSON; a detached
        solution samples from it).
    units : dict
        name -> unit of every declared name, output and integral, ``"T"`` and ``"t"`` (filled from the
        problem, kept in JSON): see :meth:`unit` and :meth:`table`.
    nlp : Collocation or None
        The NLP this solution is a view on (None when loaded from JSON without it).
    """

    problem_name: str = ""
    status: str = "unknown"
    converged: bool = False
    objective: float | None = None
    variables: dict = dataclasses.field(default_factory=dict)
    parameters: dict = dataclasses.field(default_factory=dict)
    integrals: dict = dataclasses.field(default_factory=dict)
    T: float = float("nan")
    floquet_multipliers: np.ndarray = dataclasses.field(default_factory=lambda: np.zeros(0, complex))
    periodic: bool = False
    active_bounds: list = dataclasses.field(default_factory=list)
    warnings: list = dataclasses.field(default_factory=list)
    checks: dict = dataclasses.field(default_factory=dict)
    iterations: int = 0
    timings: dict = dataclasses.field(default_factory=dict)
    stats: dict = dataclasses.field(default_factory=dict)
    max_constraint_violation: float = float("nan")
    summary: dict = dataclasses.field(default_factory=dict)
    sweep_value: float | None = None
    w: np.ndarray | None = None
    lam_x: np.ndarray | None = None
    lam_g: np.ndarray | None = None
    c: np.ndarray | None = None
    trajectories: dict = dataclasses.field(default_factory=dict)
    units: dict = dataclasses.field(default_factory=dict)
    nlp: object = dataclasses.field(default=None, repr=False)
    # the view's own: the point values of w on its NLP (recomputed on attaching, never serialised)
    _points: dict | None = dataclasses.field(default=None, init=False, repr=False)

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
        self.c = np.asarray(c, float)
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
        self.c = np.asarray(c, float)
        self.w = np.full(nlp.nw, np.nan)
        self.parameters = nlp.layout.names.split("parameter", self.c)
        return self

    def _fill_values(self):
        nlp, o = self.nlp, self.nlp.ocp
        pv = nlp.assembled.values(self.w, self.c)
        self._points = {"v": pv.v, "I": pv.I, "b0": pv.b0, "bf": pv.bf, "t0": pv.t0, "T": pv.T}
        self.T = pv.T
        self.variables = nlp.layout.names.split("variable", pv.v)
        self.parameters = nlp.layout.names.split("parameter", self.c)
        self.integrals = {i.name: float(pv.I[k]) for k, i in enumerate(o.integrals)}

    def _fill_floquet(self):
        nlp, o = self.nlp, self.nlp.ocp
        if not nlp.periodic or nlp.nx == 0 or not np.all(np.isfinite(self.w)):
            return
        Phi = nlp.monodromy(self.w, self.c)
        sel = o._stability_states
        if sel is not None:
            idx = nlp.layout.names.indices("state", sel)
            Phi = Phi[np.ix_(idx, idx)]
        self.floquet_multipliers = np.linalg.eigvals(Phi) if Phi.size else np.zeros(0, complex)

    def _fill_active(self, g, lbw, ubw):
        L = self.nlp.layout
        w, C = self.w, L.columns
        out = []
        for kind, keys, scale in (("variable", ("v",), L.vs), ("state", ("xk", "X"), L.xs), ("control", ("U",), L.us)):
            for row, label in enumerate(L.names.labels(kind)):
                cols = np.concatenate([C.block(k)[row] if k != "v" else C.v[row, :1] for k in keys])
                if kind == "variable" and lbw[cols[0]] == ubw[cols[0]]:
                    continue  # a fixed variable is a setting, not a finding
                for side, b in (("lower", lbw), ("upper", ubw)):
                    bv = b[cols]
                    fin = np.isfinite(bv)
                    hit = fin & (np.abs(w[cols] - bv) <= BOUND_TOL * np.maximum(1.0, np.abs(bv)))
                    if hit.any():
                        out.append({"name": label, "kind": kind, "side": side, "bound": float(bv[hit][0] * scale[row]),
                                    "nodes": int(hit.sum()) if kind != "variable" else None})
        # inequality constraints on a bound
        lbg, ubg = self.nlp.lbg, self.nlp.ubg
        ineq = lbg < ubg
        for side, b in (("lower", lbg), ("upper", ubg)):
            hit = ineq & np.isfinite(b) & (np.abs(g - b) <= 1e-7 + BOUND_TOL * np.abs(b))
            if hit.any():
                for name, kind, count, first in _constraint_names(L.rows, np.flatnonzero(hit)):
                    out.append({"name": name, "kind": kind, "side": side, "bound": float(b[first]), "nodes": count})
        self.active_bounds = out
        if out:
            self.warnings.append("active bounds: " + ", ".join(f"{a['name']} ({a['side']})" for a in out))

    def _fill_nodes(self):
        """States, controls and path outputs at the nodes, for JSON and detached solutions."""
        t, vals = self.sample_all()
        self.trajectories = {"t": t, **vals}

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

    def add_stats(self, **stats) -> None:
        """Add solver statistics (how the result was reached: a continuation, a second solver)."""
        self.stats.update(stats)

    def mark_failed(self, status: str) -> None:
        """Declare this result not converged, with the reason as its status (e.g. an optimum another
        solver did not confirm)."""
        self.status = str(status)
        self.converged = False

    def count_preceding(self, first: Solution) -> None:
        """Count the iterations and solve time of a solve this one continued from (a fatrop solve that
        this Ipopt solve verified), so the result reports the whole cost."""
        self.iterations += first.iterations
        self.timings["solve_s"] = first.timings.get("solve_s", 0.0) + self.timings.get("solve_s", 0.0)

    def record_sweep_value(self, value: float) -> None:
        """The value of the swept quantity (parameter, fixed variable, bound) this solution was solved at."""
        self.sweep_value = float(value)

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
    # values by name: the view on the NLP (flapopt.ocp.view)
    # ------------------------------------------------------------------------------------
    @property
    def view(self) -> SolutionView:
        """This record's view on its NLP (:class:`~flapopt.ocp.view.SolutionView`; detached without one)."""
        return SolutionView(self, self.nlp)

    def value(self, item):
        """See :meth:`flapopt.ocp.view.SolutionView.value`."""
        return self.view.value(item)

    def integral(self, item) -> float:
        """See :meth:`flapopt.ocp.view.SolutionView.integral`."""
        return self.view.integral(item)

    def rms(self, item: str) -> float:
        """See :meth:`flapopt.ocp.view.SolutionView.rms`."""
        return self.view.rms(item)

    def sample(self, item, grid="nodes", *, refine: int = 1):
        """See :meth:`flapopt.ocp.view.SolutionView.sample`."""
        return self.view.sample(item, grid, refine=refine)

    def sample_all(self, grid="nodes"):
        """See :meth:`flapopt.ocp.view.SolutionView.sample_all`."""
        return self.view.sample_all(grid)

    def as_guess(self) -> dict:
        """See :meth:`flapopt.ocp.view.SolutionView.as_guess`."""
        return self.view.as_guess()

    def unit(self, name: str) -> str:
        """The unit of a named value, as the problem declared it: a state, control, variable, parameter,
        output or integral, ``"T"`` and ``"t"`` (``"s"``); ``""`` for a dimensionless one and for
        ``"objective"`` (the problem's scaled cost). Angles are ``"rad"``, angular rates ``"rad/s"``:
        e.g. ``unit("natural_frequency")`` is ``"rad/s"`` (ω₁, not Hz; the summaries' ``*_hz`` keys are
        Hz). Works on a solution loaded from JSON too (the units are stored with it)."""
        if not isinstance(name, str):
            raise InputError(f"a name must be a string, got {name!r}")
        units = self._units()
        if name == "objective":
            return ""
        if name not in units:
            known = ", ".join(units) or "none"
            raise InputError(f"{name!r} is not a name of this solution's problem (known: {known})")
        return units[name]

    def _units(self) -> dict:
        if not self.units and self.nlp is not None:
            o = self.nlp.ocp
            units = {n: o.declared(n).unit for kind in ("state", "control", "variable", "parameter")
                     for n in o.names(kind)}
            units.update({n: u for n, (_, u) in o.outputs.items()})
            units.update({i.name: i.unit for i in o.integrals})
            units.update(T="s", t="s")
            self.units = units
        return self.units

    def table(self) -> list[dict]:
        """The static values as rows ``{"name", "kind", "value", "unit"}``: every variable, parameter and
        integral, then ``T`` (angles in rad and rates in rad/s as declared; convert for display)."""
        rows = []
        for kind, store in (("variable", self.variables), ("parameter", self.parameters),
                            ("integral", self.integrals)):
            rows.extend({"name": n, "kind": kind, "value": v, "unit": self._units().get(n, "")}
                        for n, v in store.items())
        rows.append({"name": "T", "kind": "horizon", "value": self.T, "unit": "s"})
        return rows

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
            "sweep_value": self.sweep_value, "units": self._units(),
        }
        if with_trajectories:
            if not self.trajectories and self.nlp is not None and self.w is not None and np.all(np.isfinite(self.w)):
                self._fill_nodes()
            d["trajectories"] = self.trajectories
        if with_vectors:
            d["w"] = self.w
            d["lam_x"] = self.lam_x
            d["lam_g"] = self.lam_g
            d["c"] = self.c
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
        self.sweep_value = None if d.get("sweep_value") is None else float(d["sweep_value"])
        self.trajectories = {k: np.asarray(v, float) for k, v in (d.get("trajectories") or {}).items()}
        self.units = dict(d.get("units") or {})
        for key in ("w", "lam_x", "lam_g"):
            if d.get(key) is not None:
                setattr(self, key, np.array([np.nan if v is None else v for v in d[key]], float))
        self.c = None if d.get("c") is None else np.asarray(d["c"], float)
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


def _constraint_names(rows, which: np.ndarray):
    """(name, kind, count, first row) of inequality rows, grouped by name (:meth:`Rows.label`): a path
    constraint's rows of all intervals together; an end row is named with its end (``"u at t0"``)."""
    counts: dict = {}
    first: dict = {}
    for r in which:
        key = rows.label(r)
        if key is None:
            continue  # equalities (defects, continuity, accumulators, links)
        counts[key] = counts.get(key, 0) + 1
        first.setdefault(key, int(r))
    return [(n, k, c, first[(n, k)]) for (n, k), c in counts.items()]


for _name in ("value", "integral", "rms", "sample", "sample_all", "as_guess"):  # one text per method
    getattr(Solution, _name).__doc__ = getattr(SolutionView, _name).__doc__
del _name
