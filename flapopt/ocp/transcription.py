"""Direct collocation of an :class:`~flapopt.ocp.problem.OCP`: :class:`Collocation`, built once, solved many.

Scheme (:mod:`flapopt.ocp.schemes`): N equal intervals of length h = T/N, degree-d orthogonal
collocation on each,

    Σ_r C_rj X_kr = h f(t_kj, X_kj, U_kj),   x_{k+1} = Σ_r D_r X_kr,
    a_{k+1} = a_k + h Σ_j w_j L(t_kj, X_kj, U_kj)          (integral accumulators, a_0 = 0),
    v_{k+1} = v_k                                             (one copy of the statics per interval),

periodic problems share x_N = x_0. Accumulators and per-interval copies of the static variables
keep every row and column of the constraint Jacobian and of the Lagrangian Hessian local to one
interval, so building (sparsity, colouring) is linear in N for every problem; the decision
vector and the constraints are ordered stage by stage.

Scaling: the NLP works with value / scale for every declared symbol and integral. Collocation
defects and accumulator rows are written in scaled units per horizon (the per-interval residual
multiplied by N), so that a defect of 1 means an error of one state scale over the horizon,
independently of N.

``grid_offset`` (periodic problems only) shifts the grid by that fraction of an interval: the
horizon is [δh, δh + T] with δ = grid_offset. Problems whose dynamics have isolated singular
instants (flapping wings reverse their stroke at T/4, 3T/4) use it to keep nodes off them.
"""

from __future__ import annotations

import os
import time
import warnings
from typing import TYPE_CHECKING

import casadi as ca
import numpy as np

from flapopt.errors import CompilerUnavailable, InputError
from flapopt.ocp.assembly import assemble, build_pieces, make_solver, point_symbols
from flapopt.ocp.kernels import MODES, Kernels
from flapopt.ocp.layout import Layout
from flapopt.ocp.ranges import check_parameter_range
from flapopt.ocp.regrid import transfer_multipliers
from flapopt.ocp.restoration import STOPPED_STATUS, RestorationLimit, limit_options, stop_reason
from flapopt.ocp.schemes import CollocationScheme
from flapopt.ocp.solution import Solution

if TYPE_CHECKING:  # the OCP imports this module (OCP.transcribe): no import back at run time
    from flapopt.ocp.problem import OCP

IPOPT_DEFAULTS = {
    "ipopt.print_level": 0, "print_time": False, "ipopt.sb": "yes", "ipopt.tol": 1e-10,
    "ipopt.acceptable_tol": 1e-7, "ipopt.max_iter": 500, "ipopt.mu_strategy": "adaptive",
}
SOLVERS = ("ipopt", "fatrop")
CONTINUE_HORIZON_ON = ("Infeasible_Problem_Detected", "Restoration_Failed", "Error_In_Step_Computation",
                       "Search_Direction_Becomes_Too_Small")
"""Ipopt statuses of a cold free-time solve that send it through the horizon continuation
(:meth:`Collocation._horizon_continuation`); an iteration or time limit does not."""
SOLVE_TIME_LIMIT_S = 600.0
"""Default wall-clock limit of one Ipopt solve (s): a hover solve takes 0.02–2 s, the largest grids a
script accepts a few minutes; past it the solve ends with status ``Maximum_WallTime_Exceeded`` (a
failed result, not a hang). Override per NLP with ``ipopt_options={"ipopt.max_wall_time": s}`` or for
every solve of a process with the environment variable ``FLAPOPT_SOLVE_TIME_LIMIT_S``."""
TIME_LIMIT_ENV = "FLAPOPT_SOLVE_TIME_LIMIT_S"


def solve_time_limit_s() -> float:
    """The wall-clock limit of one solve: ``$FLAPOPT_SOLVE_TIME_LIMIT_S`` or :data:`SOLVE_TIME_LIMIT_S`."""
    raw = os.environ.get(TIME_LIMIT_ENV)
    if raw is None or raw.strip() == "":
        return SOLVE_TIME_LIMIT_S
    try:
        value = float(raw)
    except ValueError:
        value = float("nan")
    if not (1.0 <= value <= 1e7):
        raise InputError(f"environment variable {TIME_LIMIT_ENV} must be a number of seconds in [1, 1e7], got {raw!r}")
    return value
WARM_START_OPTIONS = {"ipopt.warm_start_init_point": "yes", "ipopt.warm_start_bound_push": 1e-9,
                      "ipopt.warm_start_mult_bound_push": 1e-9, "ipopt.mu_init": 1e-6}
# a start from another grid's solution is near the optimum, not at it: the interior-point barrier and the
# push off the bounds stay moderate (docs/transcription.md, "Starting from another grid")
REGRID_START_OPTIONS = {"ipopt.warm_start_init_point": "yes", "ipopt.warm_start_bound_push": 1e-3,
                        "ipopt.warm_start_mult_bound_push": 1e-3, "ipopt.mu_init": 1e-3}


def kernel_mode(kernels: str | None = None, compiled: bool | None = None) -> str:
    """The kernel mode a :class:`Collocation` built with these arguments asks for ("compiled", "interpreted" or
    "expanded"; "required" is "compiled"; the default is env ``FLAPOPT_KERNELS``, else "compiled")."""
    if kernels is None and compiled is not None:
        kernels = "compiled" if compiled else "interpreted"
    if kernels is None:
        kernels = os.environ.get("FLAPOPT_KERNELS", "compiled")
    if kernels == "required":
        kernels = "compiled"
    if kernels not in MODES:
        raise InputError(f"kernels must be one of {', '.join(MODES)}, got {kernels!r}")
    return kernels


def _callable_guess(name: str, g, t: np.ndarray, n: int) -> np.ndarray:
    """(n, M) values of a guess callable ``g(t)`` at the M times ``t`` (s), or InputError naming the symbol.

    ``g`` may return a number, an (M,) array (``n`` = 1), (M, n) or (n, M)."""
    try:
        val = np.asarray(g(t), float)
    except Exception as exc:  # noqa: BLE001 - the user's function: its failure is bad input
        raise InputError(f"guess of {name!r}: calling it on an array of {t.size} times failed "
                         f"({type(exc).__name__}: {exc})") from None
    M = t.size
    if val.ndim == 0:
        val = np.full((n, M), float(val))
    elif val.shape == (M,) and n == 1:
        val = val[None, :]
    elif val.shape == (M, n):
        val = val.T
    elif val.shape != (n, M):
        raise InputError(f"guess of {name!r} must return a number, an array of shape ({M},) for a scalar, "
                         f"({M}, {n}) or ({n}, {M}) for times of shape ({M},); got shape {val.shape}")
    if not np.all(np.isfinite(val)):
        raise InputError(f"guess of {name!r} returned non-finite values")
    return val


class Collocation:
    """The collocation NLP of an :class:`OCP` on ``intervals`` intervals; build once, solve many.

    Parameters
    ----------
    ocp : OCP
    intervals : int
        N ≥ 1.
    scheme : CollocationScheme
    grid_offset : float
        Grid shift, a fraction of one interval in [0, 1); periodic problems only.
    ipopt_options : dict, optional
        nlpsol / Ipopt options merged over :data:`IPOPT_DEFAULTS`.
    kernels : {"compiled", "interpreted", "expanded", "required"}, optional
        How the NLP's functions are evaluated (:mod:`flapopt.ocp.kernels`): per-interval kernels
        compiled to C once per structure (default, env ``FLAPOPT_KERNELS``), the same kernels
        interpreted, or the whole NLP expanded to SX (CasADi's own derivatives: the reference the
        kernels are tested against). Without a working C compiler
        "compiled" falls back to "interpreted" with a warning; "required" raises
        :class:`~flapopt.errors.CompilerUnavailable` instead.
    compiled : bool, optional
        Shorthand: True is ``kernels="compiled"``, False ``kernels="interpreted"``.
    path_at_ends : bool
        Impose path constraints and control bounds also at t₀ (and t_f) where these are not
        collocation points, with the control polynomial extrapolated there (default). ``False``
        imposes them at the collocation points only (the problems of ``tests/test_refactor_numbers.py``
        are stated so; the control that a simulation applies may then violate them between t₀ and the
        first point).

    Attributes
    ----------
    layout : Layout
        Where every variable and row sits (:mod:`flapopt.ocp.layout`); ``nx``, ``nw``, ``idx``, … are
        read from it.
    assembled : Assembled
        The NLP Ipopt solves (:class:`flapopt.ocp.assembly.Assembled`); ``ng``, ``lbg``, ``ubg`` are
        read from it.
    kernels : Kernels or None
        The interval kernels (None for the expanded NLP).
    """

    def __init__(self, ocp: OCP, intervals: int = 40, scheme: CollocationScheme | None = None, *,
                 grid_offset: float = 0.0, ipopt_options: dict | None = None, kernels: str | None = None,
                 compiled: bool | str | None = None, path_at_ends: bool = True):
        if isinstance(intervals, bool) or int(intervals) != intervals or intervals < 1:
            raise InputError(f"intervals must be an integer >= 1, got {intervals!r}")
        if not (0.0 <= float(grid_offset) < 1.0):
            raise InputError(f"grid_offset must lie in [0, 1), got {grid_offset!r}")
        if grid_offset and not ocp.is_periodic:
            raise InputError("grid_offset is for periodic problems only (t0 is the start of the horizon)")
        ocp.check()
        self.ocp = ocp
        self.scheme = scheme or CollocationScheme()
        self.path_at_ends = bool(path_at_ends)
        self.options = {**IPOPT_DEFAULTS, "ipopt.max_wall_time": solve_time_limit_s(), **(ipopt_options or {})}
        required = compiled == "required" or kernels == "required"
        mode = kernel_mode(kernels, compiled)
        t0 = time.perf_counter()
        # one copy of the statics per interval in every mode: the expanded NLP needs it for a linear build,
        # and one NLP for all modes gives the same Ipopt path and the same optimum on every path (sharing
        # them in kernel mode is 25 % cheaper per iteration but takes more iterations from common starts)
        self.layout = Layout.build(ocp, int(intervals), self.scheme, grid_offset=float(grid_offset),
                                   path_at_ends=self.path_at_ends)
        pieces = build_pieces(ocp, self.layout, self.scheme)
        self.kernels = None
        self.compile_note = None
        if mode != "expanded" and pieces.path_needs_z:
            mode = "expanded"  # path constraints on integrals or boundary values couple the intervals
            self.compile_note = "expanded: path constraints refer to point values"
        if mode != "expanded":
            try:
                self.kernels = Kernels(self.layout, pieces, mode)
            except CompilerUnavailable as exc:
                if required:
                    raise
                self.compile_note = f"interpreted kernels (fallback): {exc}"
                warnings.warn(f"flapopt: {exc}; using interpreted kernels", RuntimeWarning, stacklevel=2)
                self.kernels = Kernels(self.layout, pieces, "interpreted")
        self.mode = "expanded" if self.kernels is None else self.kernels.mode
        self.assembled = assemble(self.layout, self.scheme, pieces, self.kernels)
        self.floquet_rows = None  # OCP.constrain_floquet(): rows appended after the layout's (flapopt.ocp.floquet)
        if ocp.floquet_constraint is not None:
            from flapopt.ocp.floquet import add_floquet_rows

            self.assembled, self.floquet_rows = add_floquet_rows(self, pieces, self.assembled)
        self._solvers = {(False, None): self._make_solver(warm=False)}
        self._restoration_limits: dict = {}  # solver key -> RestorationLimit (solve(max_restorations=...))
        self._continuing = False  # inside a horizon continuation (no nested one)
        self._samplers: dict = {}  # (key, M) -> (expression, mapped Function): see sampler()
        self._stagewise = None
        self._jac_interval_map = None
        self.build_time = time.perf_counter() - t0

    # ------------------------------------------------------------------------------------
    # sizes and positions: read from the layout and the assembled NLP
    # ------------------------------------------------------------------------------------
    N = property(lambda self: self.layout.N, doc="Intervals.")
    grid_offset = property(lambda self: self.layout.grid_offset, doc="Grid shift, a fraction of one interval.")
    periodic = property(lambda self: self.layout.periodic)
    nx = property(lambda self: self.layout.nx, doc="State entries.")
    nu = property(lambda self: self.layout.nu, doc="Control entries.")
    nv = property(lambda self: self.layout.nv, doc="Static-variable entries.")
    nc = property(lambda self: self.layout.nc, doc="Parameter entries.")
    nI = property(lambda self: self.layout.nI, doc="Integrals.")
    nA = property(lambda self: self.layout.nA, doc="Integrals with accumulators.")
    xs = property(lambda self: self.layout.xs, doc="Scales of the stacked states.")
    us = property(lambda self: self.layout.us, doc="Scales of the stacked controls.")
    vs = property(lambda self: self.layout.vs, doc="Scales of the stacked static variables.")
    Is = property(lambda self: self.layout.Is, doc="Scales of the lifted integrals.")
    lifted = property(lambda self: list(self.layout.lifted), doc="Integrals with accumulators (indices).")
    inline = property(lambda self: list(self.layout.inline), doc="Integrals summed into the objective (indices).")
    nw = property(lambda self: self.layout.columns.nw, doc="Entries of the decision vector w.")
    idx = property(lambda self: self.layout.columns.blocks(), doc="Column blocks of w by name (Columns).")
    ng = property(lambda self: self.assembled.ng, doc="Rows of g.")
    lbg = property(lambda self: self.assembled.lbg)
    ubg = property(lambda self: self.assembled.ubg)

    def _make_solver(self, *, warm: bool | str, max_iter: int | None = None, extra: dict | None = None):
        """An Ipopt instance; ``warm``: False (cold), True (this NLP's own solution) or ``"regrid"``;
        ``extra``: further nlpsol options (the iteration callback of :meth:`solve`'s ``max_restorations``)."""
        return make_solver(self.assembled, {**self.options, **(extra or {})}, warm=bool(warm), max_iter=max_iter,
                           warm_options=REGRID_START_OPTIONS if warm == "regrid" else WARM_START_OPTIONS)

    # ------------------------------------------------------------------------------------
    # bounds, parameters, guesses
    # ------------------------------------------------------------------------------------
    def _declared_bounds(self, kind: str, overrides: dict | None = None):
        o = self.ocp
        lo, hi = [], []
        for nm in o.names(kind):
            dcl = o.declared(nm)
            l, u = dcl.lower, dcl.upper
            if overrides and nm in overrides:
                ov = overrides[nm]
                l = np.broadcast_to(np.asarray(-np.inf if ov[0] is None else ov[0], float), (dcl.size,)).copy()
                u = np.broadcast_to(np.asarray(np.inf if ov[1] is None else ov[1], float), (dcl.size,)).copy()
                slack = 1e-9 * np.maximum(1.0, np.abs(np.r_[dcl.lower, dcl.upper]))  # round-off of the caller
                if np.any(np.isnan(l)) or np.any(np.isnan(u)) or np.any(l < dcl.lower - slack[:dcl.size]) or \
                        np.any(u > dcl.upper + slack[dcl.size:]):
                    rng = ", ".join(f"[{a:g}, {b:g}]" for a, b in zip(dcl.lower, dcl.upper, strict=True))
                    raise InputError(f"bounds of {nm!r} for this solve must lie within its declared range {rng} "
                                     f"{dcl.unit}, got {tuple(ov)!r}")
                l, u = np.clip(l, dcl.lower, dcl.upper), np.clip(u, dcl.lower, dcl.upper)
            lo.append(l)
            hi.append(u)
        return (np.concatenate(lo), np.concatenate(hi)) if lo else (np.zeros(0), np.zeros(0))

    def bounds(self, overrides: dict | None = None) -> tuple[np.ndarray, np.ndarray]:
        """Scaled (lbw, ubw); ``overrides``: name -> (lower, upper) for states, controls, variables."""
        o = self.ocp
        if overrides:
            for nm, pair in overrides.items():
                dcl = o.declared(nm)
                if dcl.kind == "parameter":
                    raise InputError(f"{nm!r} is a fixed parameter: set its value with parameters={{...}}")
                if not isinstance(pair, (tuple, list)) or len(pair) != 2:
                    raise InputError(f"bounds of {nm!r} must be a pair (lower, upper), got {pair!r}")
        lbw, ubw = np.full(self.nw, -np.inf), np.full(self.nw, np.inf)
        for kind, keys, sc in (("state", ("xk", "X"), self.xs), ("control", ("U",), self.us),
                               ("variable", ("v",), self.vs)):
            lo, hi = self._declared_bounds(kind, overrides)
            if not lo.size:
                continue
            for key in keys:
                idx = self.idx[key]
                if kind == "variable":
                    idx = idx[:, :1]  # only the first copy is bounded; the others equal it
                lbw[idx] = (lo / sc)[:, None]
                ubw[idx] = (hi / sc)[:, None]
        if self.nA:
            a0 = self.idx["a"][:, 0]
            lbw[a0] = ubw[a0] = 0.0
        if np.any(lbw > ubw):
            raise InputError("bounds must satisfy lower <= upper")
        return lbw, ubw

    def parameter_vector(self, parameters: dict | None = None) -> np.ndarray:
        """Fixed parameter values (declared defaults overridden by ``parameters``), checked against their ranges."""
        o = self.ocp
        parameters = dict(parameters or {})
        unknown = set(parameters) - set(o.names("parameter"))
        if unknown:
            raise InputError(f"unknown parameter(s) {sorted(unknown)} of {o.name!r}; known: "
                             f"{', '.join(o.names('parameter')) or 'none'}")
        vals = []
        for nm in o.names("parameter"):
            dcl = o.declared(nm)
            val = dcl.value if nm not in parameters else np.asarray(parameters[nm], float).ravel()
            if val.size == 1 and dcl.size > 1:
                val = np.full(dcl.size, val[0])
            if val.size != dcl.size:
                raise InputError(f"parameter {nm!r} must have {dcl.size} values, got {val.size}")
            check_parameter_range(nm, val, dcl.lower, dcl.upper)
            vals.append(val)
        return np.concatenate(vals) if vals else np.zeros(0)

    def node_times(self, T: float) -> tuple[np.ndarray, np.ndarray]:
        """Interval start times (N+1,) and collocation times (N d,), s."""
        h = T / self.N
        tk = (np.arange(self.N + 1) + self.grid_offset) * h
        tc = (tk[:self.N, None] + self.scheme.points[None, :] * h).ravel()
        return tk, tc

    def horizon(self, v_phys: np.ndarray, c: np.ndarray) -> float:
        """T (s) at static variables ``v_phys`` (physical) and parameters ``c``."""
        return float(self.assembled.pieces.horizon(v_phys, c))

    def initial_guess(self, guess: dict | None = None, parameters: dict | None = None) -> np.ndarray:
        """Scaled decision vector from the declared guesses, overridden by ``guess`` (name -> value or
        callable of t for states/controls); integral accumulators made consistent."""
        o = self.ocp
        guess = dict(guess or {})
        for nm in guess:
            o.declared(nm)
        c = self.parameter_vector(parameters)
        w = np.zeros(self.nw)

        def get(nm):
            return guess.get(nm, o.declared(nm).guess)

        vparts = [np.broadcast_to(np.asarray(get(nm), float).ravel(), (o.declared(nm).size,))
                  for nm in o.names("variable")]
        v = np.concatenate(vparts) if vparts else np.zeros(0)
        if self.nv:
            w[self.idx["v"]] = (v / self.vs)[:, None]
        T = self.horizon(v, c)
        tk, tc = self.node_times(T)
        for kind, keys, sc in (("state", (("xk", tk), ("X", tc)), self.xs), ("control", (("U", tc),), self.us)):
            for nm, r in self.layout.names.offsets(kind).items():
                n = r.stop - r.start
                g = get(nm)
                for key, times in keys:
                    idx = self.idx[key][r]
                    if key == "xk" and self.periodic:
                        idx = idx[:, :self.N]  # x_N is x_0
                    tt = times[:idx.shape[1]]
                    if callable(g):
                        val = _callable_guess(nm, g, tt, n)
                    else:
                        val = np.broadcast_to(np.asarray(g, float).reshape(-1, 1) if np.ndim(g) else g, (n, tt.size))
                    w[idx] = val / sc[r, None]
        return self.consistent_integrals(w, c)

    def guess_with(self, sol: Solution, variables: dict | None = None, parameters: dict | None = None) -> np.ndarray:
        """A primal start: solution ``sol`` (of this NLP, or sampled by name from another grid) with some
        static variables replaced (physical values), integral accumulators made consistent."""
        w = self._guess_vector(sol, parameters)
        w = np.array(w, float)
        o = self.ocp
        rows = self.layout.names.offsets("variable")
        for nm, val in (variables or {}).items():
            if nm not in rows:
                raise InputError(f"{nm!r} is not a static variable of {o.name!r}")
            r = rows[nm]
            w[self.idx["v"][r]] = (np.broadcast_to(np.asarray(val, float), (r.stop - r.start,)) / self.vs[r])[:, None]
        return self.consistent_integrals(w, self.parameter_vector(parameters if parameters is not None
                                                                  else sol.parameters))

    def consistent_integrals(self, w: np.ndarray, c) -> np.ndarray:
        """Set the integral accumulators of ``w`` to the quadrature of its trajectory."""
        if not self.nA:
            return w
        w = np.array(w, float)
        quad = self.assembled.values(w, np.asarray(c, float)).quad[self.lifted]
        acc = np.concatenate([np.zeros((self.nA, 1)), np.cumsum(quad, axis=1)], axis=1) / self.Is[:, None]
        w[self.idx["a"]] = acc
        return w

    def consistent_states(self, w0: np.ndarray, c, *, iterations: int = 3) -> np.ndarray:
        """Project the states of ``w0`` onto the collocated dynamics for its statics and controls.

        Newton iterations on the collocation and continuity equations with respect to the states
        only: for dynamics linear in x one step gives the exact collocated solution (e.g. a modal
        wing under prescribed kinematics starts on its own periodic wingbeat). Non-periodic problems
        keep the start state x₀ of ``w0`` (the boundary conditions, not the dynamics, determine it)
        and solve for the states after it.
        """
        if self.nx == 0:
            return self.consistent_integrals(w0, c)
        nodes = self.idx["xk"][:, :self.N] if self.periodic else self.idx["xk"][:, 1:]
        sx = np.sort(np.r_[nodes.ravel(), self.idx["X"].ravel()]).astype(int)
        rows = self._dynamics_rows()
        jac = self.jacobian_function()
        w = np.array(w0, float)
        c = np.asarray(c, float)
        from scipy.sparse import csc_matrix
        from scipy.sparse.linalg import spsolve

        for _ in range(iterations):
            g, J = jac(w, c)
            g = np.asarray(g).ravel()[rows]
            if np.abs(g).max() < 1e-12:
                break
            Js = J.sparsity()
            Jm = csc_matrix((np.asarray(J.nonzeros()).ravel(), Js.row(), Js.colind()), shape=(Js.size1(), Js.size2()))
            w[sx] -= spsolve(Jm[rows][:, sx].tocsc(), g)
        return self.consistent_integrals(w, c)

    def jacobian_function(self) -> ca.Function:
        """(w, c) -> (g, ∂g/∂w): the constraint Jacobian Ipopt uses (kernels), or the solver's own."""
        if self.assembled.jac_g is not None:
            return self.assembled.jac_g
        return self._solvers[(False, None)].get_function("nlp_jac_g")

    def _dynamics_rows(self) -> np.ndarray:
        """Rows of the defects and continuity of every interval, interval by interval."""
        R = self.layout.rows
        return np.concatenate([R.rows("defects"), R.rows("continuity")]).ravel(order="F")

    # ------------------------------------------------------------------------------------
    # solve
    # ------------------------------------------------------------------------------------
    def solve(self, *, parameters: dict | None = None, guess=None, warm: Solution | None = None,
              bounds: dict | None = None, fix: dict | None = None, max_iter: int | None = None,
              solver: str = "ipopt", max_restorations: int | None = None,
              max_restoration_iterations: int | None = None) -> Solution:
        """Solve once.

        Parameters
        ----------
        parameters : dict, optional
            Fixed-parameter values by name (default: the declared values); checked against their
            declared ranges before the solver runs.
        guess : Solution, dict or array, optional
            Primal start: an earlier solution (of this NLP, or of the same problem on another grid —
            then sampled by name), a dict name -> value / callable of t, or a scaled decision vector.
        warm : Solution, optional
            Warm start, primal and dual: a solution of this NLP, or of the same OCP on another grid
            (its trajectories sampled by name, its multipliers carried over with each row's grid
            factor, :func:`flapopt.ocp.regrid.transfer_multipliers`).
        bounds : dict, optional
            name -> (lower, upper), physical units, replacing declared bounds of states, controls
            and variables for this solve.
        fix : dict, optional
            name -> value: variables fixed for this solve (bounds lower = upper = value).
        max_iter : int, optional
            Iteration limit for this solve.
        solver : {"ipopt", "fatrop"}
            ``"fatrop"``: the same NLP lifted to stage-wise form (:mod:`flapopt.ocp.stagewise`) and
            solved by fatrop (kernel modes only; primal start only — ``warm`` contributes its
            primal vector); the Solution is of this NLP either way.
        max_restorations, max_restoration_iterations : int, optional
            Give up (status :data:`flapopt.ocp.restoration.STOPPED_STATUS`, not converged) when Ipopt's
            restoration phase begins for the ``max_restorations``-th time, or when one restoration phase
            takes more than ``max_restoration_iterations`` iterations (:mod:`flapopt.ocp.restoration`): for
            the cold starts of a multi-start search, many of which cannot reach a feasible point. A solve
            within both limits is unaffected, bit for bit. Ipopt only.

        Returns
        -------
        Solution
            Always — a failed solve is a Solution with ``converged=False`` and its status.
        """
        if solver not in SOLVERS:
            raise InputError(f"solver must be one of {', '.join(SOLVERS)}, got {solver!r}")
        for nm, val in (("max_restorations", max_restorations),
                        ("max_restoration_iterations", max_restoration_iterations)):
            if val is not None and (isinstance(val, bool) or not isinstance(val, int) or val < 1):
                raise InputError(f"{nm} must be None or an integer >= 1, got {val!r}")
        limits = None if max_restorations is None and max_restoration_iterations is None else \
            (max_restorations, max_restoration_iterations)
        c = self.parameter_vector(parameters)
        bnd = dict(bounds or {})
        for nm, val in (fix or {}).items():
            if self.ocp.declared(nm).kind != "variable":
                raise InputError(f"fix= takes static variables; {nm!r} is a {self.ocp.declared(nm).kind}")
            bnd[nm] = (val, val)
        lbw, ubw = self.bounds(bnd)
        kind, lam0 = False, None
        if warm is not None:
            if warm.nlp is None or warm.nlp.ocp is not self.ocp or warm.lam_x is None:
                raise InputError("warm= takes a solution of this NLP or of the same OCP on another grid "
                                 "(use guess= for other solutions)")
            if warm.nlp is self:
                kind, w0, lam0 = True, warm.w, (warm.lam_x, warm.lam_g)
            else:
                kind, w0, lam0 = "regrid", self._guess_vector(warm, parameters), transfer_multipliers(self, warm)
        else:
            w0 = self._guess_vector(guess, parameters)
        w0 = self._feasible_start(w0, lbw, ubw, c)
        if solver == "fatrop" and self.floquet_rows is not None:
            raise InputError("solver='fatrop' cannot take the Floquet constraint (its rows couple every interval); "
                             "use Ipopt")
        if solver == "fatrop" and limits is not None:
            raise InputError("max_restorations and max_restoration_iterations are Ipopt limits; use solver='ipopt'")
        if solver == "fatrop":
            return self._solve_fatrop(w0, c, lbw, ubw, max_iter, parameters, bnd)
        sol = self._solve_ipopt(kind, w0, lam0, c, lbw, ubw, max_iter, limits)
        if sol.status in CONTINUE_HORIZON_ON and warm is None and not self._continuing:
            self._continuing = True
            try:
                sol = self._horizon_continuation(sol, w0, parameters, bnd, lbw, ubw, max_iter)
            finally:
                self._continuing = False
        return sol

    def _horizon_continuation(self, failed: Solution, w0, parameters, bnd, lbw, ubw, max_iter) -> Solution:
        """A free-time solve that failed from a cold start, retried with the horizon first fixed.

        Released at once, an interior-point method drives a minimum-time horizon down faster than it
        closes the defects and ends locally infeasible at the lower bound (a double integrator from
        an ordinary guess: ``Infeasible_Problem_Detected`` at T = 0.1 for N = 10–60). Fixed at its
        start value T₀, doubled until the fixed-horizon problem solves (a longer horizon reaches
        more; the upper bound is tried last), the states become feasible; released from there the
        solve converges (32 of 32 cases of ``tests/test_ocp_free_time.py`` against 10 of 32).
        ``stats["horizon_continuation"]`` lists the fixed horizons tried and their statuses.
        """
        name = self.ocp.free_time_name
        if name is None or name not in self.ocp.names("variable"):
            return failed
        j = self.layout.names.offsets("variable")[name].start
        col = self.idx["v"][j, 0]
        lo, hi = lbw[col] * self.vs[j], ubw[col] * self.vs[j]
        if lo == hi:  # the horizon is fixed in this solve: nothing to continue in
            return failed
        T_fix = float(np.clip(w0[col] * self.vs[j], lo, hi))
        tries, trail = [], []
        while T_fix < hi and len(tries) < 12:
            tries.append(T_fix)
            T_fix *= 2.0
        if np.isfinite(hi):
            tries.append(float(hi))
        for T_try in tries:
            fixed = self.solve(parameters=parameters, guess=w0, bounds={**bnd, name: (T_try, T_try)},
                               max_iter=max_iter)
            trail.append({"T_fixed": T_try, "status": fixed.status})
            if fixed.converged:
                released = self.solve(parameters=parameters, guess=fixed, bounds=bnd, max_iter=max_iter)
                trail.append({"T_fixed": None, "status": released.status})
                released.add_stats(horizon_continuation=trail)
                if released.converged:
                    return released
                break
        failed.add_stats(horizon_continuation=trail)
        return failed

    def _solve_ipopt(self, kind, w0, lam0, c, lbw, ubw, max_iter, limits: tuple | None = None) -> Solution:
        if max_iter is not None and int(max_iter) == int(self.options["ipopt.max_iter"]):
            max_iter = None
        key = (kind, None if max_iter is None else int(max_iter))
        extra: dict = {}
        if limits is not None:
            key += (("restoration_limits", *limits),)
        if key not in self._solvers:  # Ipopt options are fixed per solver instance: one per setting
            if limits is not None:
                extra = limit_options(limits[1])
                if limits[0] is not None:
                    p = self.assembled.problem
                    cb = RestorationLimit(p["x"].numel(), p["g"].numel(), p["p"].numel(), limits[0])
                    self._restoration_limits[key] = cb
                    extra["iteration_callback"] = cb
            self._solvers[key] = self._make_solver(warm=key[0], max_iter=max_iter, extra=extra)
        solver = self._solvers[key]
        limit = self._restoration_limits.get(key)
        if limit is not None:
            limit.reset()
        args = {"x0": w0, "p": c, "lbx": lbw, "ubx": ubw, "lbg": self.lbg, "ubg": self.ubg}
        if lam0 is not None:
            args.update(lam_x0=lam0[0], lam_g0=lam0[1])
        t0 = time.perf_counter()
        try:
            sol = solver(**args)
            stats = solver.stats()
        except RuntimeError as exc:  # a failed solve is a result, never a crash
            return Solution.failed(self, f"exception: {exc}", c, w0)
        elapsed = time.perf_counter() - t0
        out = Solution.from_nlp(self, sol, stats, c, lbw, ubw, elapsed)
        if limits is not None:
            if limit is not None:
                out.add_stats(restoration_phases=limit.phases_begun)
            cap = int(self.options["ipopt.max_iter"]) if max_iter is None else int(max_iter)
            why = stop_reason(limit, limits, out.status, out.iterations, cap)
            if why is not None:
                out.mark_failed(STOPPED_STATUS)
                out.add_stats(stopped=why)
        return out

    def _solve_fatrop(self, w0, c, lbw, ubw, max_iter, parameters, bnd) -> Solution:
        """fatrop on the stage-wise form, then Ipopt warm-started from fatrop's primal and dual to verify.

        fatrop's linear algebra picks CPU-specific kernels (blasfeo), so its iterates — and whether it
        converges — differ between machines. Two rules make the result machine-independent:

        * a converged fatrop point is accepted only after Ipopt, warm-started from its primal and dual,
          confirms it (usually 0–2 iterations): the returned optimum is a KKT point to Ipopt's own
          tolerance; if Ipopt does not confirm it, the result is a failed solve;
        * a solve with a fixed static (lb = ub, ``fix=``) is not given to fatrop at all: on some CPUs it
          stalls there (``SOLVER_RET_UNKNOWN`` after ``max_iter``, measured on an AMD EPYC with
          casadi 3.8.2, also with the fixed value as an equality row or a narrow box), so Ipopt solves
          it and ``stats["fatrop_skipped"]`` says why.
        """
        limit = int(self.options["ipopt.max_iter"]) if max_iter is None else int(max_iter)
        if self.nv:
            v = self.idx["v"][:, 0]
            entries = self.layout.names.owners("variable")
            fixed = sorted({entries[i] for i in np.flatnonzero(lbw[v] == ubw[v])})
            if fixed:
                sol = self.solve(parameters=parameters, guess=w0, bounds=bnd, max_iter=limit)
                sol.add_stats(fatrop_skipped=f"fixed static variables ({', '.join(fixed)}) are solved by Ipopt")
                return sol
        first = self.stagewise().solve(w0, c, lbw, ubw, limit)
        if not first.converged:
            return first
        final = self.solve(parameters=parameters, warm=first, bounds=bnd, max_iter=max(limit - first.iterations, 1))
        if not final.converged:  # the fatrop point is no KKT point of this NLP to Ipopt's tolerance
            first.mark_failed(f"fatrop: not verified by Ipopt ({final.status})")
            return first
        final.add_stats(solver="fatrop", verified_by="ipopt", fatrop_iterations=first.iterations,
                        verify_iterations=final.iterations)
        final.count_preceding(first)
        return final

    def sampler(self, key, expr, size: int) -> ca.Function:
        """The mapped function (t, x, u, v, c, point symbols) -> vec(expr) at ``size`` times, built once.

        ``key`` is the name the expression goes by (a state, control or output) or, for an anonymous
        expression, ``None``: then it is cached by identity (the expression object is kept with it).
        """
        o = self.ocp
        # the point symbols grow with every at_time() asked for later: their count is part of the key
        k = (key if key is not None else ("id", id(expr)), int(size), len(o.sample_fractions))
        hit = self._samplers.get(k)
        if hit is None or (key is None and hit[0] is not expr):
            syms = [o.t, o.symbols("state"), o.symbols("control"), o.symbols("variable"), o.symbols("parameter"),
                    *point_symbols(o)]
            if len(self._samplers) > 256:
                self._samplers.clear()
            hit = (expr, ca.Function("sample", syms, [ca.vec(expr)]).map(int(size)))
            self._samplers[k] = hit
        return hit[1]

    def stagewise(self):
        """The stage-wise form of this NLP for fatrop (:class:`flapopt.ocp.stagewise.StagewiseForm`),
        built on first use."""
        if self._stagewise is None:
            from flapopt.ocp.stagewise import StagewiseForm  # built only when fatrop is asked for

            self._stagewise = StagewiseForm(self)
        return self._stagewise

    def evaluate(self, w: np.ndarray, *, parameters: dict | None = None) -> Solution:
        """The collocated trajectory of a start vector, *without optimising*: the states of ``w`` solved
        for its statics and controls (:meth:`consistent_states`), as a Solution with status
        ``"Evaluated"`` (``converged`` is False: it is an evaluation, not an optimum) — e.g. the periodic
        wingbeat of given kinematics, with its integrals and Floquet multipliers."""
        c = self.parameter_vector(parameters)
        lbw, ubw = self.bounds()
        w = self.consistent_states(self._feasible_start(w, np.full(self.nw, -np.inf), np.full(self.nw, np.inf), c),
                                   c)
        g, _ = self.jacobian_function()(w, c)
        f = self.assembled.values(w, c).f
        sol = {"x": w, "lam_x": np.zeros(self.nw), "lam_g": np.zeros(self.ng), "f": f, "g": np.asarray(g).ravel()}
        return Solution.from_nlp(self, sol, {"return_status": "Evaluated", "iter_count": 0}, c, lbw, ubw, 0.0)

    def _feasible_start(self, w0, lbw, ubw, c) -> np.ndarray:
        """Clip to the bounds, then restore the exact relations of the lifted variables: every copy of the
        statics equals the (bounded) first one, and the accumulators are the quadrature of the start."""
        w0 = np.clip(np.asarray(w0, float), lbw, ubw)
        if self.nv:
            v = self.idx["v"]
            w0[v[:, 1:]] = w0[v[:, :1]]
        return self.consistent_integrals(w0, c)

    def _guess_vector(self, guess, parameters) -> np.ndarray:
        if guess is None:
            return self.initial_guess(parameters=parameters)
        if isinstance(guess, Solution):
            if guess.nlp is self:
                return guess.w
            return self.initial_guess(guess.as_guess(), parameters)
        if isinstance(guess, dict):
            return self.initial_guess(guess, parameters)
        w = np.asarray(guess, float).ravel()
        if w.size != self.nw:
            raise InputError(f"guess vector must have {self.nw} entries, got {w.size}")
        return w

    # ------------------------------------------------------------------------------------
    # solution access (used by Solution)
    # ------------------------------------------------------------------------------------
    def trajectory_at(self, w: np.ndarray, k: np.ndarray, s: np.ndarray):
        """Physical states (M, nx) and controls (M, nu) on intervals ``k`` at fractions ``s``."""
        d = self.scheme.degree
        w = np.asarray(w, float)
        XK = w[self.idx["xk"]] * self.xs[:, None]
        X = (w[self.idx["X"]] * self.xs[:, None]).reshape(self.nx, self.N, d) if self.nx else np.zeros((0, self.N, d))
        U = (w[self.idx["U"]] * self.us[:, None]).reshape(self.nu, self.N, d) if self.nu else np.zeros((0, self.N, d))
        Ls = self.scheme.state_basis(s)  # (M, d+1)
        Lu = self.scheme.control_basis(s)  # (M, d)
        Z = np.concatenate([XK[:, k][:, :, None], X[:, k, :]], axis=2)  # (nx, M, d+1)
        x = np.einsum("mr,nmr->mn", Ls, Z)
        u = np.einsum("mr,nmr->mn", Lu, U[:, k, :])
        return x, u

    def monodromy(self, w: np.ndarray, c) -> np.ndarray:
        """Monodromy matrix of the collocated linearised dynamics over one horizon (nx, nx).

        Each interval's collocation equations r(x_k, X_k) = 0 define X_k(x_k); chaining
        x_{k+1} = D·[x_k, X_k] gives Φ (scaled coordinates; the eigenvalues — the Floquet
        multipliers — do not depend on the scaling). The interval Jacobians come from one mapped
        call (the compiled kernel's own Jacobian with kernels).
        """
        N, d, nx = self.N, self.scheme.degree, self.nx
        D = self.scheme.D
        w = np.asarray(w, float)
        c = np.asarray(c, float)
        if self.kernels is not None:
            JX, Jx = self.kernels.defect_jacobians(w, c)
        else:
            pieces = self.assembled.pieces
            if self._jac_interval_map is None:
                self._jac_interval_map = pieces.interval_jacobian.map(N)
            Xs = w[self.idx["X"]]
            Us = w[self.idx["U"]] if self.nu else np.zeros((0, N * d))
            Vs = w[self.idx["v"]] if self.nv else np.zeros((0, N))
            zero_a = np.zeros((self.nA, N))
            z = np.zeros((pieces.nz if pieces.path_needs_z else 0, N))
            jX, jx = self._jac_interval_map(w[self.idx["xk"][:, :N]], Xs, Us, Vs, np.tile(c[:, None], (1, N)), zero_a,
                                            zero_a, np.arange(N)[None, :] + self.grid_offset, float(N), z)
            m = nx * d
            JX = np.asarray(jX).reshape(m, m, N, order="F").transpose(2, 0, 1)  # the map stacks blocks by column
            Jx = np.asarray(jx).reshape(m, nx, N, order="F").transpose(2, 0, 1)
        dX = -np.linalg.solve(JX, Jx).reshape(N, d, nx, nx)  # vec(X) is column-major: blocks per point
        M = D[0] * np.eye(nx)[None] + np.einsum("j,kjab->kab", D[1:], dX)
        Phi = np.eye(nx)
        for k in range(N):
            Phi = M[k] @ Phi
        return Phi
