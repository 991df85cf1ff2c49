"""A solution's view on its NLP: values, samples and integrals by name.

:class:`~flapopt.ocp.solution.Solution` is the record of one solve (every field serialisable); this
view is bound to the record and to the :class:`~flapopt.ocp.transcription.Collocation` it came from,
and evaluates what the record does not store — any point expression, any path expression on any
grid, quadratures — through the NLP's layout, assembled functions and samplers. A record loaded
from JSON without its NLP gets a detached view: stored names only.
"""

from __future__ import annotations

import math

import casadi as ca
import numpy as np

from flapopt.errors import InputError
from flapopt.ocp.assembly import point_symbols, sample_positions

__all__ = ["SolutionView"]


def _scalar(a):
    a = np.asarray(a, float).ravel()
    return float(a[0]) if a.size == 1 else a


class SolutionView:
    """The view of ``record`` (a :class:`~flapopt.ocp.solution.Solution`) on ``nlp`` (or ``None``).

    Parameters
    ----------
    record : Solution
    nlp : Collocation or None
    """

    def __init__(self, record, nlp) -> None:
        self.record = record
        self.nlp = nlp

    def _require(self):
        if self.nlp is None:
            raise InputError("this solution was loaded from JSON without its problem: only stored names are "
                             "available (attach it with Solution.from_dict(d, nlp))")
        if self.record.w is None or not np.all(np.isfinite(self.record.w)):
            raise InputError(f"the solve failed ({self.record.status}): it has no values")

    def value(self, item):
        """Value of a time-independent quantity: a variable, parameter, ``"T"``, an integral, a point output,
        or any point expression (e.g. ``ocp.at_t0(u)``), in the unit the problem declared for it
        (:meth:`unit`): angles in rad, rates and ω₁ (``"natural_frequency"``) in rad/s, not Hz."""
        if isinstance(item, str):
            for store in (self.record.variables, self.record.parameters, self.record.integrals):
                if item in store:
                    return store[item]
            if item == "T":
                return self.record.T
            if item == "objective":
                return self.record.objective
            if self.nlp is None:
                if item in self.record.trajectories:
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
        if isinstance(item, str) and item in self.record.integrals:
            return self.record.integrals[item]
        if isinstance(item, str) and self.nlp is None:
            raise InputError(f"{item!r} is not a stored integral of this solution (stored: "
                             f"{', '.join(self.record.integrals) or 'none'})")
        self._require()
        return self._quadrature(*self._expression(item))

    def rms(self, item: str) -> float:
        """√(∫ item² dt / T) of a named path quantity (an output, state or control), by the same
        quadrature as :meth:`integral` (e.g. P_RMS of the output ``"power"``, Eq. 5.6)."""
        self._require()
        key, expr = self._expression(item)
        return math.sqrt(max(self._quadrature(f"{key}**2", ca.SX(expr) ** 2) / self.record.T, 0.0))

    def _quadrature(self, key, expr) -> float:
        nlp = self.nlp
        k = np.repeat(np.arange(nlp.N), nlp.scheme.degree)
        s = np.tile(nlp.scheme.points, nlp.N)
        vals = self._evaluate(expr, k, s, key)
        h = self.record.T / nlp.N
        return float(h * np.sum(np.tile(nlp.scheme.weights, nlp.N) * vals.reshape(nlp.N * nlp.scheme.degree, -1)[:, 0]))

    def sample(self, item, grid="nodes", *, refine: int = 1):
        """(t, values) of a state, control, output or any expression on a grid, in its declared unit
        (:meth:`unit`: angles in rad, angular rates in rad/s).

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
            stored = self.record.trajectories
            if isinstance(item, str) and item in stored and (isinstance(grid, str) and grid == "nodes"):
                return np.asarray(stored["t"]), np.asarray(stored[item])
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
        g = {nm: self.record.variables[nm] for nm in o.names("variable")}
        for nm in (*o.names("state"), *o.names("control")):
            g[nm] = (lambda tt, nm=nm: self.sample(nm, np.asarray(tt, float))[1])
        return g

    # internals -----------------------------------------------------------------------------
    def _grid(self, grid, refine):
        nlp = self.nlp
        N, pts = nlp.N, nlp.scheme.points
        h = self.record.T / N
        t0 = self.record._points["t0"]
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
            raise InputError(f"sample times must lie in the horizon [{t0:g}, {t0 + self.record.T:g}] s")
        k = np.clip(np.floor(rel).astype(int), 0, N - 1)
        return k, rel - k, t

    def _point_args(self):
        P = self.record._points
        return [P["v"] * 1.0, self.record.c, P["I"], P["b0"], P["bf"], P["t0"], P["t0"] + P["T"],
                self._sample_point_values()]

    def _sample_point_values(self) -> np.ndarray:
        """(states, controls) at the problem's sample fractions (:meth:`OCP.at_time`), stacked per sample —
        all of them, also those asked for after the NLP was built (a value to read, not an NLP input)."""
        fr = self.nlp.ocp.sample_fractions
        if not fr:
            return np.zeros(0)
        k, s = sample_positions(fr, self.nlp.N)
        x, u = self.nlp.trajectory_at(self.record.w, k, s)
        return np.concatenate([x, u], axis=1).ravel()

    def _point_function(self, expr):
        o = self.nlp.ocp
        syms = [o.symbols("variable"), o.symbols("parameter"), *point_symbols(o)]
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
        x, u = nlp.trajectory_at(self.record.w, k, s)
        h = self.record.T / nlp.N
        t = self.record._points["t0"] + (k + s) * h
        f = nlp.sampler(key, expr, t.size)
        P = self._point_args()
        res = f(t[None, :], x.T, u.T, *P)
        return np.asarray(res, float).T
