"""Optimal-control problems declared by name: :class:`OCP`.

One object holds one problem: named states, controls, static decision variables, fixed
parameters (values settable per solve without rebuilding), the horizon (fixed, free, or an
expression of parameters), dynamics, integrals, objective terms, constraints and named outputs —
each as a CasADi SX expression of those names::

    ocp = OCP("double integrator")
    T = ocp.free_time(guess=2.0, bounds=(0.1, 10.0))
    x = ocp.state("x", start=0.0, end=1.0)
    v = ocp.state("v", start=0.0, end=0.0)
    u = ocp.control("u", bounds=(-1.0, 1.0))
    ocp.set_der(x, v)
    ocp.set_der(v, u)
    ocp.minimize(T)
    sol = ocp.transcribe(intervals=20).solve()
    sol.value("T"), sol.sample("u")

Kinds of expressions (decided from what an expression depends on):

*path*   depends on ``t``, states or controls: imposed at every node of the grid, including
         t₀ (and t_f when it is not a collocation point);
*point*  depends only on variables, parameters, the horizon ``T``, integrals
         (:meth:`OCP.integral`) and boundary values (:meth:`OCP.at_t0`, :meth:`OCP.at_tf`):
         imposed once.

The problem knows no transcription: :meth:`OCP.transcribe` builds the collocation NLP
(:class:`flapopt.ocp.transcription.Collocation`), once, to be solved many times.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence

import casadi as ca
import numpy as np

from flapopt.errors import InputError
from flapopt.ocp.layout import KINDS
from flapopt.ocp.ranges import check_parameter_range
from flapopt.ocp.schemes import CollocationScheme
from flapopt.ocp.transcription import Collocation

RESERVED = {"t": "time", "T": "the horizon"}
"""Names :meth:`OCP.resolve` gives a meaning of its own; only a static variable may be called ``T``
(the free horizon of :meth:`OCP.free_time` is one)."""


@dataclasses.dataclass
class Declared:
    """One declared symbol (a state, control, static variable or fixed parameter).

    Attributes
    ----------
    name, kind, unit : str
    symbol : casadi.SX (n, 1)
    lower, upper : (n,) arrays, physical units (for parameters: the allowed physical range).
    scale : (n,) array — the NLP works with value / scale.
    guess : float, array or callable ``guess(t) -> (len(t), n)`` (states and controls).
    value : (n,) array — parameters only: the default value.
    """

    name: str
    kind: str
    symbol: ca.SX
    unit: str
    lower: np.ndarray
    upper: np.ndarray
    scale: np.ndarray
    guess: object
    value: np.ndarray | None = None
    description: str = ""

    @property
    def size(self) -> int:
        return int(self.symbol.numel())


@dataclasses.dataclass
class Constraint:
    """g(·) ∈ [lower, upper]; ``kind`` is ``"path"`` or ``"point"``."""

    name: str
    expr: ca.SX
    lower: np.ndarray
    upper: np.ndarray
    kind: str


@dataclasses.dataclass
class Integral:
    """A symbol standing for ∫_{t₀}^{t_f} integrand dt."""

    name: str
    symbol: ca.SX
    integrand: ca.SX
    unit: str
    scale: float


def _vec(name: str, value, n: int, default: float) -> np.ndarray:
    if value is None:
        return np.full(n, float(default))
    try:
        arr = np.asarray(value, dtype=float).ravel()
    except (TypeError, ValueError) as exc:
        raise InputError(f"{name} must be a number or {n} numbers, got {value!r}") from exc
    if arr.size == 1:
        arr = np.full(n, arr[0])
    if arr.size != n:
        raise InputError(f"{name} must have {n} values, got {arr.size}")
    if np.any(np.isnan(arr)):
        raise InputError(f"{name} must not be NaN, got {value!r}")
    return arr


def _bounds(name: str, bounds, n: int) -> tuple[np.ndarray, np.ndarray]:
    if bounds is None:
        return np.full(n, -np.inf), np.full(n, np.inf)
    if not isinstance(bounds, (tuple, list)) or len(bounds) != 2:
        raise InputError(f"bounds of {name!r} must be a pair (lower, upper), got {bounds!r}")
    lo = _vec(f"lower bound of {name!r}", -np.inf if bounds[0] is None else bounds[0], n, -np.inf)
    hi = _vec(f"upper bound of {name!r}", np.inf if bounds[1] is None else bounds[1], n, np.inf)
    if np.any(lo > hi):
        raise InputError(f"bounds of {name!r} must satisfy lower <= upper, got {bounds!r}")
    return lo, hi


class OCP:
    """An optimal-control problem on one horizon [t₀, t₀ + T], declared by name.

    Parameters
    ----------
    name : str
        Used in messages and results.

    Attributes
    ----------
    t : casadi.SX
        Time (s).
    T : casadi.SX
        The horizon length expression (after :meth:`set_horizon` / :meth:`free_time`).
    """

    def __init__(self, name: str = "ocp"):
        self.name = str(name)
        self.t = ca.SX.sym("t")
        self._decl: dict[str, Declared] = {}
        self._order: dict[str, list[str]] = {k: [] for k in KINDS}
        self._der: dict[str, ca.SX] = {}
        self._integrals: list[Integral] = []
        self._outputs: dict[str, tuple[ca.SX, str]] = {}
        self._constraints: list[Constraint] = []
        self._objective = ca.SX(0.0)
        self._objective_terms = 0
        self._T: ca.SX | None = None
        self._periodic = False
        self._stability_states: list[str] | None = None
        self.floquet_constraint = None  # constrain_floquet(): a flapopt.ocp.floquet.FloquetConstraint
        # boundary placeholders: one symbol per state/control at t0 and tf, created on demand
        self._t0, self._tf = ca.SX.sym("t0"), ca.SX.sym("tf")
        self.free_time_name: str | None = None  # the variable that is the horizon (free_time())
        self._at: dict[tuple, ca.SX] = {}  # (name, "t0" | "tf" | ("s", i)) -> placeholder
        self._fractions: list[float] = []  # horizon fractions of at_time() / at_fraction()

    # ------------------------------------------------------------------------------------
    # declaration
    # ------------------------------------------------------------------------------------
    def _claim(self, kind: str, name) -> str:
        """The one check of a new name of any kind (a symbol, an integral, an output): an identifier,
        not ``t`` (nor ``T`` except for a static variable), used by nothing else of this problem."""
        if not isinstance(name, str) or not name.isidentifier():
            raise InputError(f"{kind} name must be an identifier, got {name!r}")
        if name in RESERVED and not (name == "T" and kind == "variable"):
            raise InputError(f"name {name!r} is reserved for {RESERVED[name]} in problem {self.name!r}")
        if name in self._decl or name in self._outputs or any(i.name == name for i in self._integrals):
            raise InputError(f"name {name!r} is already declared in problem {self.name!r}")
        return name

    def _declare(self, kind: str, name: str, shape: int, *, unit: str, bounds, scale, guess, value=None,
                 description: str = "") -> ca.SX:
        self._claim(kind, name)
        if isinstance(shape, bool) or int(shape) != shape or shape < 1:
            raise InputError(f"shape of {name!r} must be an integer >= 1, got {shape!r}")
        n = int(shape)
        sym = ca.SX.sym(name, n)
        lo, hi = _bounds(name, bounds, n)
        sc = _vec(f"scale of {name!r}", scale, n, 1.0)
        if np.any(~np.isfinite(sc)) or np.any(sc <= 0):
            raise InputError(f"scale of {name!r} must be finite and > 0, got {scale!r}")
        if not callable(guess):
            g = _vec(f"guess of {name!r}", guess, n, 0.0)
            guess = np.clip(g, lo, hi)
        val = None
        if kind == "parameter":
            val = _vec(f"value of {name!r}", value, n, np.nan)
            if value is None:
                raise InputError(f"parameter {name!r} needs a default value")
            check_parameter_range(name, val, lo, hi)
        self._decl[name] = Declared(name, kind, sym, unit, lo, hi, sc, guess, val, description)
        self._order[kind].append(name)
        return sym

    def state(self, name: str, shape: int = 1, *, unit: str = "", bounds=None, scale=1.0, guess=0.0,
              start=None, end=None, description: str = "") -> ca.SX:
        """Declare a state; ``start``/``end`` fix its value at t₀/t_f. Returns its symbol (shape, 1)."""
        x = self._declare("state", name, shape, unit=unit, bounds=bounds, scale=scale, guess=guess,
                          description=description)
        d = self._decl[name]
        for label, value, at in (("start", start, self.at_t0), ("end", end, self.at_tf)):
            if value is None:
                continue
            v = _vec(f"{label} of {name!r}", value, x.numel(), 0.0)
            if np.any(~np.isfinite(v)) or np.any(v < d.lower) or np.any(v > d.upper):
                rng = ", ".join(f"[{a:g}, {b:g}]" for a, b in zip(d.lower, d.upper, strict=True))
                raise InputError(f"{label} of {name!r} = {v.tolist()} lies outside its bounds {rng} {unit}".rstrip())
            self.subject_to(at(x) == v, name=f"{name}({'t0' if label == 'start' else 'tf'})")
        return x

    def control(self, name: str, shape: int = 1, *, unit: str = "", bounds=None, scale=1.0, guess=0.0,
                description: str = "") -> ca.SX:
        """Declare a control (piecewise polynomial of degree d − 1 per interval)."""
        return self._declare("control", name, shape, unit=unit, bounds=bounds, scale=scale, guess=guess,
                             description=description)

    def variable(self, name: str, shape: int = 1, *, unit: str = "", bounds=None, scale=1.0, guess=0.0,
                 description: str = "") -> ca.SX:
        """Declare a static decision variable (a design parameter, constant over the horizon)."""
        return self._declare("variable", name, shape, unit=unit, bounds=bounds, scale=scale, guess=guess,
                             description=description)

    def parameter(self, name: str, shape: int = 1, *, value, unit: str = "", bounds=None,
                  description: str = "") -> ca.SX:
        """Declare a fixed parameter with a default ``value``; ``bounds`` is its allowed physical range.

        Its value can be changed at every solve without rebuilding; a value outside ``bounds`` is
        refused (:class:`~flapopt.errors.InputError`) before the solver runs.
        """
        return self._declare("parameter", name, shape, unit=unit, bounds=bounds, scale=1.0, guess=0.0,
                             value=value, description=description)

    def free_time(self, *, guess: float, bounds=(0.0, None), scale: float | None = None, name: str = "T") -> ca.SX:
        """Free final time: a static variable ``name`` (s) that is the horizon length."""
        lo = 0.0 if bounds is None or bounds[0] is None else bounds[0]
        if lo < 0:
            raise InputError(f"bounds of {name!r} must be >= 0 s, got {bounds!r}")
        hi = math.inf if bounds is None or bounds[1] is None else bounds[1]
        number = isinstance(guess, int | float | np.floating | np.integer) and not isinstance(guess, bool)
        if not (number and math.isfinite(guess) and lo < guess <= hi):
            raise InputError(f"guess of the free time {name!r} must be a number in ({lo:g}, {hi:g}] s, got {guess!r}")
        T = self.variable(name, unit="s", bounds=(lo, None if bounds is None else bounds[1]),
                          scale=guess if scale is None else scale, guess=guess)
        self.set_horizon(T)
        self.free_time_name = name
        return T

    def set_horizon(self, T) -> None:
        """Horizon length T (s): a number, or an expression of variables and parameters."""
        if isinstance(T, (int, float, np.floating, np.integer)):
            if not (math.isfinite(float(T)) and T > 0):
                raise InputError(f"horizon T must be finite and > 0 s, got {T!r}")
            T = ca.SX(float(T))
        T = ca.SX(T)
        if T.numel() != 1:
            raise InputError("horizon T must be a scalar")
        self._check_symbols(T, "the horizon T")
        bad = self._path_symbols()
        if any(ca.depends_on(T, s) for s in bad) or ca.depends_on(T, self._integral_vector()):
            raise InputError("horizon T may depend on variables and parameters only")
        self._T = T

    @property
    def T(self) -> ca.SX:
        if self._T is None:
            raise InputError(f"problem {self.name!r} has no horizon: call set_horizon(T) or free_time()")
        return self._T

    def set_der(self, state, expr) -> None:
        """ẋ = expr for the state (symbol or name)."""
        d = self._get(state, "state")
        e = ca.SX(expr)
        if e.numel() == 1 and d.size > 1:
            e = ca.repmat(e, d.size, 1)
        if e.shape != (d.size, 1) and e.numel() == d.size:
            e = ca.vec(e)
        if e.shape != (d.size, 1):
            raise InputError(f"derivative of {d.name!r} must have {d.size} elements, got {e.shape}")
        if d.name in self._der:
            raise InputError(f"derivative of {d.name!r} is already set")
        self._check_symbols(e, f"the derivative of {d.name!r}")
        self._der[d.name] = e

    def integral(self, expr, *, name: str | None = None, unit: str = "", scale: float = 1.0) -> ca.SX:
        """A symbol for ∫_{t₀}^{t_f} expr dt, usable in objectives, constraints and outputs.

        ``scale`` is the integral's typical magnitude (its accumulator is scaled by it in the NLP).
        """
        e = ca.SX(expr)
        if e.numel() != 1:
            raise InputError("integral() takes a scalar expression")
        if not (math.isfinite(scale) and scale > 0):
            raise InputError(f"scale of an integral must be finite and > 0, got {scale!r}")
        name = self._claim("integral", name or f"integral_{len(self._integrals)}")
        self._check_symbols(e, f"integral {name!r}")
        sym = ca.SX.sym(name)
        self._integrals.append(Integral(name, sym, e, unit, float(scale)))
        return sym

    def at_t0(self, expr) -> ca.SX:
        """``expr`` evaluated at the start of the horizon (states, controls and t replaced)."""
        return self._at_end(expr, "t0")

    def at_tf(self, expr) -> ca.SX:
        """``expr`` evaluated at the end of the horizon."""
        return self._at_end(expr, "tf")

    def at_time(self, expr, t: float) -> ca.SX:
        """``expr`` at the time ``t`` (s) after the horizon start: a point expression (e.g. a state at
        a measurement time, for parameter estimation from sampled data).

        Needs a fixed horizon (a number); for a free horizon use :meth:`at_fraction`. The value is
        the collocation polynomial of the interval that holds ``t`` (the same interpolation as
        :meth:`Solution.sample`), so it is exact at the interval ends and collocation points.
        """
        T = ca.SX(self.T)
        if not T.is_constant():
            raise InputError("at_time() needs a fixed horizon (a number); with a free horizon use "
                             "at_fraction(expr, s), s = t / T in [0, 1]")
        horizon = float(T)
        if isinstance(t, bool) or not isinstance(t, int | float | np.floating | np.integer) or \
                not (math.isfinite(t) and 0.0 <= t <= horizon * (1 + 1e-12)):
            raise InputError(f"at_time(): t must be a number of seconds in [0, {horizon:g}] (the horizon), got {t!r}")
        return self.at_fraction(expr, min(float(t) / horizon, 1.0))

    def at_fraction(self, expr, s: float) -> ca.SX:
        """``expr`` at the fraction ``s`` ∈ [0, 1] of the horizon (t = t₀ + s·T): a point expression;
        works for free horizons too (see :meth:`at_time`)."""
        if isinstance(s, bool) or not isinstance(s, int | float | np.floating | np.integer) or \
                not (math.isfinite(s) and 0.0 <= s <= 1.0):
            raise InputError(f"at_fraction(): s must be a number in [0, 1] (a fraction of the horizon), got {s!r}")
        s = float(s)
        if s not in self._fractions:
            self._fractions.append(s)
        i = self._fractions.index(s)
        e = ca.SX(expr)
        self._check_symbols(e, "at_time() / at_fraction()")
        old, new = [self.t], [self._t0 + s * (self._tf - self._t0)]
        for kind in ("state", "control"):
            for nm in self._order[kind]:
                old.append(self._decl[nm].symbol)
                new.append(self._sample_symbol(nm, i))
        return ca.substitute([e], old, new)[0]

    @property
    def sample_fractions(self) -> tuple[float, ...]:
        """The horizon fractions of :meth:`at_time` / :meth:`at_fraction`, in the order they were asked for."""
        return tuple(self._fractions)

    def _sample_symbol(self, nm: str, i: int) -> ca.SX:
        key = (nm, ("s", i))
        if key not in self._at:
            self._at[key] = ca.SX.sym(f"{nm}_s{i}", self._decl[nm].size)
        return self._at[key]

    def sample_symbols(self) -> ca.SX:
        """Placeholders of (states, controls) at every sample fraction, stacked sample by sample."""
        out = [self._sample_symbol(nm, i) for i in range(len(self._fractions))
               for kind in ("state", "control") for nm in self._order[kind]]
        return ca.vertcat(*out) if out else ca.SX(0, 1)

    def _at_end(self, expr, end: str) -> ca.SX:
        e = ca.SX(expr)
        old, new = [self.t], [self._t0 if end == "t0" else self._tf]
        for kind in ("state", "control"):
            for nm in self._order[kind]:
                key = (nm, end)
                if key not in self._at:
                    self._at[key] = ca.SX.sym(f"{nm}_{end}", self._decl[nm].size)
                old.append(self._decl[nm].symbol)
                new.append(self._at[key])
        return ca.substitute([e], old, new)[0]

    def output(self, name: str, expr, *, unit: str = "") -> ca.SX:
        """A named derived quantity (path or point) for :meth:`Solution.sample` / ``value``."""
        self._claim("output", name)
        e = ca.SX(expr)
        self._check_symbols(e, f"output {name!r}")
        self._outputs[name] = (e, unit)
        return e

    def subject_to(self, constraint, *, bounds=None, name: str | None = None) -> None:
        """Add constraints: a comparison (``g <= 1``, ``g >= lo``, ``g == 0``, elementwise) or an
        expression with ``bounds=(lower, upper)``. Path or point kind follows from the expression."""
        e = ca.SX(constraint)
        name = name or f"constraint_{len(self._constraints)}"
        if bounds is not None:
            lo, hi = _bounds(name, bounds, e.numel())
            self._add_constraint(name, ca.vec(e), lo, hi)
            return
        gs, los, his = [], [], []
        for i in range(e.numel()):
            el = e[i]
            if el.is_op(ca.OP_LE) or el.is_op(ca.OP_LT):
                a, b = el.dep(0), el.dep(1)
                if b.is_constant():
                    gs.append(a), los.append(-np.inf), his.append(float(b))
                elif a.is_constant():
                    gs.append(b), los.append(float(a)), his.append(np.inf)
                else:
                    gs.append(a - b), los.append(-np.inf), his.append(0.0)
            elif el.is_op(ca.OP_EQ):
                a, b = el.dep(0), el.dep(1)
                if b.is_constant():
                    gs.append(a), los.append(float(b)), his.append(float(b))
                elif a.is_constant():
                    gs.append(b), los.append(float(a)), his.append(float(a))
                else:
                    gs.append(a - b), los.append(0.0), his.append(0.0)
            else:
                raise InputError(f"constraint {name!r} must be a comparison (<=, >=, ==) or carry bounds=(lo, hi)")
        self._add_constraint(name, ca.vertcat(*gs), np.array(los), np.array(his))

    def _add_constraint(self, name, g, lo, hi):
        self._check_symbols(g, f"constraint {name!r}")
        kind = self.kind_of(g)
        self._constraints.append(Constraint(name, g, np.asarray(lo, float), np.asarray(hi, float), kind))

    def minimize(self, expr) -> None:
        """Add a term to the objective (a point expression: integrals, boundary values, T, variables)."""
        e = ca.SX(expr)
        if e.numel() != 1:
            raise InputError("the objective must be a scalar")
        self._check_symbols(e, "the objective")
        if self.kind_of(e) == "path":
            raise InputError("an objective term depends on states, controls or t at no particular time: "
                             "wrap it in ocp.integral(), ocp.at_t0() or ocp.at_tf()")
        self._objective = self._objective + e
        self._objective_terms += 1

    def periodic(self, *, stability_states: Sequence[str] | None = None) -> None:
        """x(t_f) = x(t₀) for every state (one shared variable in the NLP).

        ``stability_states``: the states whose Floquet multipliers decide stability (default all).
        Give the states that are driven by the others without feeding back (e.g. a chain of
        integrators driven by a control); their multipliers are exactly 1 and say nothing.
        """
        self._periodic = True
        if stability_states is not None:
            for nm in stability_states:
                self._get(nm, "state")
            self._stability_states = list(stability_states)

    def constrain_floquet(self, *, margin: float = 0.0, states: Sequence[str] | None = None) -> None:
        """Floquet stability as a constraint of the NLP: every multiplier |μ| ≤ 1 − ``margin``.

        The multipliers are those of the collocated monodromy of the period (as ``Solution.floquet_multipliers``),
        bounded through exact (Liénard–Chipart) conditions with exact derivatives
        (:mod:`flapopt.ocp.floquet`). ``states``: the states whose block of the monodromy is
        constrained (default: those of :meth:`periodic`'s ``stability_states``, else all). Needs a
        periodic problem; Ipopt only (fatrop refuses it: the rows couple every interval).
        """
        from flapopt.ocp.floquet import FloquetConstraint

        if states is not None:
            for nm in states:
                self._get(nm, "state")
            states = tuple(states)
        self.floquet_constraint = FloquetConstraint(margin, states)

    # ------------------------------------------------------------------------------------
    # queries
    # ------------------------------------------------------------------------------------
    def _get(self, item, kind: str | None = None) -> Declared:
        if isinstance(item, str):
            name = item
        else:
            name = next((d.name for d in self._decl.values()
                         if d.symbol.numel() == ca.SX(item).numel() and ca.is_equal(d.symbol, ca.SX(item))), None)
        d = self._decl.get(name)
        if d is None or (kind is not None and d.kind != kind):
            known = ", ".join(self._order[kind] if kind else self._decl) or "none"
            raise InputError(f"{item!r} is not a declared {kind or 'name'} of {self.name!r} (known: {known})")
        return d

    def names(self, kind: str) -> list[str]:
        """Declared names of one kind, in declaration order."""
        return list(self._order[kind])

    def declared(self, name: str) -> Declared:
        return self._get(name)

    def resolve(self, name: str) -> tuple[str, ca.SX]:
        """(kind, expression) of any name of this problem — the one name resolver of the OCP layer.

        kind is ``"state"``, ``"control"``, ``"variable"``, ``"parameter"``, ``"output"``,
        ``"integral"`` (its symbol), ``"horizon"`` (``"T"``) or ``"time"`` (``"t"``). An unknown name
        raises :class:`InputError` listing the known ones.
        """
        if not isinstance(name, str):
            raise InputError(f"a name must be a string, got {name!r}")
        if name in self._decl:
            d = self._decl[name]
            return d.kind, d.symbol
        if name in self._outputs:
            return "output", self._outputs[name][0]
        for i in self._integrals:
            if i.name == name:
                return "integral", i.symbol
        if name == "T":
            return "horizon", self.T
        if name == "t":
            return "time", self.t
        known = [*self._decl, *self._outputs, *(i.name for i in self._integrals), "T", "t"]
        raise InputError(f"{name!r} is not a name of problem {self.name!r}; known: {', '.join(known)}")

    @property
    def is_periodic(self) -> bool:
        return self._periodic

    @property
    def integrals(self) -> list[Integral]:
        return list(self._integrals)

    @property
    def constraints(self) -> list[Constraint]:
        return list(self._constraints)

    @property
    def outputs(self) -> dict:
        return dict(self._outputs)

    @property
    def objective(self) -> ca.SX:
        return self._objective

    def symbols(self, kind: str) -> ca.SX:
        """All symbols of one kind stacked, (n, 1)."""
        syms = [self._decl[n].symbol for n in self._order[kind]]
        return ca.vertcat(*syms) if syms else ca.SX(0, 1)

    def _path_symbols(self) -> list[ca.SX]:
        return [self.t, self.symbols("state"), self.symbols("control")]

    def _integral_vector(self) -> ca.SX:
        return ca.vertcat(*[i.symbol for i in self._integrals]) if self._integrals else ca.SX(0, 1)

    def boundary_symbols(self, end: str) -> ca.SX:
        """Placeholders of (states, controls) at ``end`` ("t0" or "tf"), zeros where never used."""
        out = []
        for kind in ("state", "control"):
            for nm in self._order[kind]:
                key = (nm, end)
                if key not in self._at:
                    self._at[key] = ca.SX.sym(f"{nm}_{end}", self._decl[nm].size)
                out.append(self._at[key])
        return ca.vertcat(*out) if out else ca.SX(0, 1)

    def _check_symbols(self, expr, where: str) -> None:
        """Refuse an expression with a symbol that is not declared on this problem (another problem's,
        or a bare ``casadi.SX.sym``): CasADi would only say "free variables" when the NLP is built."""
        e = ca.SX(expr)
        if e.is_constant():
            return
        known = {self.t.element_hash(), self._t0.element_hash(), self._tf.element_hash()}
        syms = [d.symbol for d in self._decl.values()] + [i.symbol for i in self._integrals] + list(self._at.values())
        for s in syms:
            known.update(s[i].element_hash() for i in range(s.numel()))
        unknown = [str(s) for s in ca.symvar(e) if s.element_hash() not in known]
        if unknown:
            raise InputError(f"{where} uses {', '.join(repr(u) for u in unknown[:5])}, not declared on problem "
                             f"{self.name!r}: declare it with state(), control(), variable() or parameter() of this "
                             "problem (symbols of another OCP are not shared)")

    def kind_of(self, expr) -> str:
        """``"path"`` if ``expr`` depends on t, states or controls, else ``"point"``."""
        e = ca.SX(expr)
        return "path" if any(s.numel() and ca.depends_on(e, s) for s in self._path_symbols()) else "point"

    def check(self) -> None:
        """Raise :class:`InputError` if the declaration is incomplete."""
        missing = [n for n in self._order["state"] if n not in self._der]
        if missing:
            raise InputError(f"problem {self.name!r}: no derivative set for state(s) {', '.join(missing)}")
        self.T  # noqa: B018 - raises if no horizon

    def transcribe(self, intervals: int = 40, degree: int = 3, family: str = "radau", **options):
        """The collocation NLP of this problem (:class:`flapopt.ocp.transcription.Collocation`)."""
        return Collocation(self, intervals, CollocationScheme(degree, family), **options)


