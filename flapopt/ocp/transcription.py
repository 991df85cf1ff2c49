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

import time

import casadi as ca
import numpy as np

from flapopt.errors import InputError
from flapopt.ocp.problem import OCP, _check_range
from flapopt.ocp.schemes import CollocationScheme
from flapopt.ocp.solution import Solution

IPOPT_DEFAULTS = {
    "ipopt.print_level": 0, "print_time": False, "ipopt.sb": "yes", "ipopt.tol": 1e-10,
    "ipopt.acceptable_tol": 1e-7, "ipopt.max_iter": 500, "ipopt.mu_strategy": "adaptive",
}
WARM_START_OPTIONS = {"ipopt.warm_start_init_point": "yes", "ipopt.warm_start_bound_push": 1e-9,
                      "ipopt.warm_start_mult_bound_push": 1e-9, "ipopt.mu_init": 1e-6}
BOUND_TOL = 1e-6  # a variable within this many scale units of a bound is "at" it (reported active)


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
    compiled : bool
        Evaluate the NLP from C compiled once per structure (:mod:`flapopt.ocp.compiled`).
    path_at_ends : bool
        Impose path constraints and control bounds also at t₀ (and t_f) where these are not
        collocation points, with the control polynomial extrapolated there (default). ``False``
        imposes them at the collocation points only (flapopt ≤ 0.1; the control that a simulation
        applies may then violate them between t₀ and the first point).
    """

    def __init__(self, ocp: OCP, intervals: int = 40, scheme: CollocationScheme | None = None, *,
                 grid_offset: float = 0.0, ipopt_options: dict | None = None, compiled: bool = False,
                 path_at_ends: bool = True):
        if isinstance(intervals, bool) or int(intervals) != intervals or intervals < 1:
            raise InputError(f"intervals must be an integer >= 1, got {intervals!r}")
        if not (0.0 <= float(grid_offset) < 1.0):
            raise InputError(f"grid_offset must lie in [0, 1), got {grid_offset!r}")
        if grid_offset and not ocp.is_periodic:
            raise InputError("grid_offset is for periodic problems only (t0 is the start of the horizon)")
        ocp.check()
        self.ocp = ocp
        self.N = int(intervals)
        self.scheme = scheme or CollocationScheme()
        self.grid_offset = float(grid_offset)
        self.path_at_ends = bool(path_at_ends)
        self.options = {**IPOPT_DEFAULTS, **(ipopt_options or {})}
        t0 = time.perf_counter()
        self._sizes()
        self._layout()
        self._build()
        self._library = None
        if compiled:
            from flapopt.ocp.compiled import compiled_library

            self._library = str(compiled_library(lambda: self._make_solver(warm=False), self._nlp))
        self._solvers = {(False, None): self._make_solver(warm=False)}
        self.build_time = time.perf_counter() - t0

    # ------------------------------------------------------------------------------------
    # layout
    # ------------------------------------------------------------------------------------
    def _sizes(self):
        o = self.ocp
        self.nx, self.nu = int(o.symbols("state").numel()), int(o.symbols("control").numel())
        self.nv, self.nc = int(o.symbols("variable").numel()), int(o.symbols("parameter").numel())
        self.nI = len(o.integrals)
        self.periodic = o.is_periodic
        cat = lambda kind: np.concatenate([o.declared(n).scale for n in o.names(kind)]) \
            if o.names(kind) else np.zeros(0)  # noqa: E731
        self.xs, self.us, self.vs = cat("state"), cat("control"), cat("variable")
        # integrals that enter only the objective, linearly with constant coefficients, are summed over the
        # intervals directly (the objective's Hessian stays block-diagonal and carries their curvature from
        # the first iteration); every other integral gets an accumulator (no dense constraint rows)
        self.lifted = [k for k, i in enumerate(o.integrals) if not self._inline(i)]
        self.nA = len(self.lifted)
        self.Is = np.array([o.integrals[k].scale for k in self.lifted])

    def _inline(self, integral) -> bool:
        o = self.ocp
        if any(ca.depends_on(c.expr, integral.symbol) for c in o.constraints):
            return False
        J = o.objective
        if not ca.depends_on(J, integral.symbol):
            return False
        coeff = ca.jacobian(J, integral.symbol)
        others = [o.symbols("variable"), o.t, o._t0, o._tf, o.boundary_symbols("t0"), o.boundary_symbols("tf"),
                  *[i.symbol for i in o.integrals]]
        return not any(s.numel() and ca.depends_on(coeff, s) for s in others)

    def _layout(self):
        """Stage-wise index arrays: stage k = (x_k, v_k, a_k, X_k, U_k); then x_N (not periodic), a_N."""
        N, d = self.N, self.scheme.degree
        nx, nu, nv, nI = self.nx, self.nu, self.nv, self.nA
        off = 0

        def take(n):
            nonlocal off
            idx = np.arange(off, off + n)
            off += n
            return idx

        xk, v, a, X, U = [], [], [], [], []
        for _ in range(N):
            xk.append(take(nx))
            v.append(take(nv))
            a.append(take(nI))
            X.append(take(nx * d).reshape(d, nx).T)  # column j: the state at collocation point j
            U.append(take(nu * d).reshape(d, nu).T)
        xk.append(xk[0] if self.periodic else take(nx))
        a.append(take(nI))
        self.nw = off
        self.idx = {"xk": np.stack(xk, axis=1), "v": np.stack(v, axis=1), "a": np.stack(a, axis=1),
                    "X": np.concatenate(X, axis=1), "U": np.concatenate(U, axis=1)}

    def _take(self, w, key):
        idx = self.idx[key]
        return ca.reshape(w[idx.ravel(order="F").tolist()], idx.shape[0], idx.shape[1]) if idx.size \
            else ca.MX(idx.shape[0], idx.shape[1])

    # ------------------------------------------------------------------------------------
    # build
    # ------------------------------------------------------------------------------------
    def _substitutions(self):
        o = self.ocp
        return [o.t, o.symbols("state"), o.symbols("control"), o.symbols("variable"), o.symbols("parameter")]

    def _point_symbols(self):
        o = self.ocp
        I = ca.vertcat(*[i.symbol for i in o.integrals]) if o.integrals else ca.SX(0, 1)
        return [I, o.boundary_symbols("t0"), o.boundary_symbols("tf"), o._t0, o._tf]

    def _build(self):
        o, N, sch = self.ocp, self.N, self.scheme
        d, C, D, wq = sch.degree, sch.C, sch.D, sch.weights
        nx, nu, nv, nc, nI = self.nx, self.nu, self.nv, self.nc, self.nI
        t, xsym, usym, vsym, csym = self._substitutions()
        zsyms = self._point_symbols()
        z = ca.vertcat(*zsyms)
        self.nz = int(z.numel())
        T_expr = o.T
        f_expr = ca.vertcat(*[o._der[n] for n in o.names("state")]) if nx else ca.SX(0, 1)
        L_expr = ca.vertcat(*[i.integrand for i in o.integrals]) if nI else ca.SX(0, 1)
        path = [c for c in o.constraints if c.kind == "path"]
        g_path = ca.vertcat(*[c.expr for c in path]) if path else ca.SX(0, 1)
        self._path_bounds = (np.concatenate([c.lower for c in path]) if path else np.zeros(0),
                             np.concatenate([c.upper for c in path]) if path else np.zeros(0))
        # the path constraints may refer to point symbols (integrals, boundary values): pass z only then
        self._path_needs_z = bool(g_path.numel()) and ca.depends_on(g_path, z)
        # pointwise functions of physical quantities
        base = [t, xsym, usym, vsym, csym]
        self._f_pointwise = ca.Function("pointwise", [*base, z], [f_expr, L_expr, g_path])
        # one interval, scaled inputs
        xk, X, U = ca.SX.sym("xk", nx), ca.SX.sym("X", nx, d), ca.SX.sym("U", nu, d)
        nA = self.nA
        v, c, a0, a1 = ca.SX.sym("v", nv), ca.SX.sym("c", nc), ca.SX.sym("a0", nA), ca.SX.sym("a1", nA)
        tk, zz = ca.SX.sym("tk"), ca.SX.sym("z", self.nz if self._path_needs_z else 0)
        vp = v * self.vs
        T = ca.substitute([T_expr], [vsym, csym], [vp, c])[0]
        h = T / N
        Z = ca.horzcat(xk, X)
        zarg = zz if self._path_needs_z else ca.DM.zeros(self.nz)
        defects, quad, paths = [], 0, []
        for j in range(1, d + 1):
            tj = tk + sch.nodes[j] * h
            fj, Lj, gj = self._f_pointwise(tj, X[:, j - 1] * self.xs, U[:, j - 1] * self.us, vp, c, zarg)
            defects.append(ca.mtimes(Z, C[:, j]) - h * fj / self.xs)
            quad = quad + h * wq[j - 1] * Lj
            paths.append(gj)
        defect = ca.vertcat(*defects) * N
        xend = ca.mtimes(Z, D)
        acc = (a1 - a0 - quad[self.lifted] / self.Is) * N if nA else ca.SX(0, 1)
        g_int = ca.vertcat(*paths) if paths else ca.SX(0, 1)
        ins = [xk, X, U, v, c, a0, a1, tk, zz]
        outs = ca.cse([defect, xend, acc, g_int, quad if nI else ca.SX(0, 1)])
        self._F = ca.Function("interval", ins, outs)
        self._jac_interval = ca.Function("jac_interval", ins, [ca.jacobian(defect, ca.vec(X)),
                                                               ca.jacobian(defect, xk)])
        self._assemble(T_expr)

    def _assemble(self, T_expr):
        o, N, sch = self.ocp, self.N, self.scheme
        d = sch.degree
        nu, nv, nc, nI, nA = self.nu, self.nv, self.nc, self.nI, self.nA
        w = ca.MX.sym("w", self.nw)
        c = ca.MX.sym("c", nc)
        XK = self._take(w, "xk")
        V = self._take(w, "v")
        A = self._take(w, "a")
        X = self._take(w, "X")
        U = self._take(w, "U")
        v0 = V[:, 0] * self.vs if nv else ca.MX(0, 1)
        _, _, _, vsym, csym = self._substitutions()
        T = ca.Function("T", [vsym, csym], [T_expr])(v0, c)
        h = T / N
        t_start = self.grid_offset * h
        tks = (ca.DM(np.arange(N)).T + self.grid_offset) * h
        # boundary values (physical) and the point symbols
        x0 = XK[:, 0] * self.xs
        xf = XK[:, N] * self.xs
        u0 = ca.mtimes(U[:, :d], ca.DM(sch.control_at_start)) * self.us if nu else ca.MX(0, 1)
        uf = ca.mtimes(U[:, (N - 1) * d:], ca.DM(sch.control_basis(1.0)[0])) * self.us if nu else ca.MX(0, 1)
        I_lift = A[:, N] * self.Is if nA else ca.MX(0, 1)
        lift_pos = {k: j for j, k in enumerate(self.lifted)}
        # constraints only ever see lifted integrals: the inline ones are placeholders (0) there
        I_z = ca.vertcat(*[I_lift[lift_pos[k]] if k in lift_pos else ca.MX(0.0) for k in range(nI)]) if nI \
            else ca.MX(0, 1)
        b0, bf = self._boundary_vector(x0, u0), self._boundary_vector(xf, uf)
        zval = ca.vertcat(I_z, b0, bf, t_start, t_start + T)
        Fm = self._F.map(N, "serial")
        zin = ca.repmat(zval, 1, N) if self._path_needs_z else ca.MX(0, N)
        defect, xend, acc, g_int, quad = Fm(XK[:, :N], X, U, V, ca.repmat(c, 1, N), A[:, :N], A[:, 1:],
                                            tks, zin)
        totals = ca.sum2(quad) if nI else ca.MX(0, 1)
        I = ca.vertcat(*[I_lift[lift_pos[k]] if k in lift_pos else totals[k] for k in range(nI)]) if nI \
            else ca.MX(0, 1)
        cont = xend - XK[:, 1:]
        link = V[:, 1:] - V[:, :-1] if nv else None
        # stage-wise rows: defects, continuity, accumulators, statics link (not after the last interval),
        # path constraints of interval k
        plo, phi = self._path_bounds
        n_def, n_cont, n_acc = int(defect.shape[0]), int(cont.shape[0]), int(acc.shape[0])
        g, lbg, ubg = [], [], []
        for k in range(N):
            parts = [defect[:, k], cont[:, k]]
            if nA:
                parts.append(acc[:, k])
            if nv and k < N - 1:
                parts.append(link[:, k])
            if g_int.shape[0]:
                parts.append(g_int[:, k])
            g.append(ca.vertcat(*parts))
            n_eq = n_def + n_cont + n_acc + (nv if k < N - 1 else 0)
            lbg.append(np.r_[np.zeros(n_eq), np.tile(plo, d)])
            ubg.append(np.r_[np.zeros(n_eq), np.tile(phi, d)])
        names = []
        self._stage_rows = int(n_def + n_cont + n_acc + nv + d * plo.size)
        self._n_dyn_rows = (n_def, n_cont)
        # path constraints (and control bounds) at the horizon ends that are not collocation points
        ends = [("t0", t_start, x0, u0)]
        if not self.periodic and not sch.ends_on_point:
            ends.append(("tf", t_start + T, xf, uf))
        if (self.periodic and sch.ends_on_point) or not self.path_at_ends:
            ends = []  # t0 ≡ tf is the last collocation point
        self._end_rows = []
        for label, te, xe, ue in ends:
            zarg = zval if self._path_needs_z else ca.DM.zeros(self.nz)
            _, _, ge = self._f_pointwise(te, xe, ue, v0, c, zarg)
            if ge.numel():
                g.append(ge)
                lbg.append(plo)
                ubg.append(phi)
                self._end_rows.append((label, "path", int(ge.numel())))
            if nu:
                lo, hi = self._declared_bounds("control")
                fin = np.isfinite(lo) | np.isfinite(hi)
                if fin.any():
                    g.append(ue[np.flatnonzero(fin).tolist()])
                    lbg.append(lo[fin])
                    ubg.append(hi[fin])
                    self._end_rows.append((label, "control", int(fin.sum())))
        # point constraints and the objective
        pts = [cc for cc in o.constraints if cc.kind == "point"]
        psyms = self._point_symbols()
        pargs = [vsym, csym, *psyms]
        if pts:
            gp = ca.vertcat(*[cc.expr for cc in pts])
            g.append(ca.Function("point_g", pargs, [gp])(v0, c, I, b0, bf, t_start, t_start + T))
            lbg.append(np.concatenate([cc.lower for cc in pts]))
            ubg.append(np.concatenate([cc.upper for cc in pts]))
            names.extend(cc.name for cc in pts)
        self._point_constraints = pts
        J = ca.densify(ca.Function("objective", pargs, [o.objective])(v0, c, I, b0, bf, t_start, t_start + T))
        gall = ca.vertcat(*g) if g else ca.MX(0, 1)
        self._nlp = {"x": w, "p": c, "f": J, "g": gall}
        self.lbg = np.concatenate(lbg) if lbg else np.zeros(0)
        self.ubg = np.concatenate(ubg) if ubg else np.zeros(0)
        self.ng = int(gall.numel())
        self._values = ca.Function("values", [w, c], [v0, I, b0, bf, t_start, T, J, quad]).expand()

    def _boundary_vector(self, x, u):
        """(states, controls) in the order of :meth:`OCP.boundary_symbols`."""
        o = self.ocp
        out, ox, ou = [], 0, 0
        for nm in o.names("state"):
            n = o.declared(nm).size
            out.append(x[ox:ox + n])
            ox += n
        for nm in o.names("control"):
            n = o.declared(nm).size
            out.append(u[ou:ou + n])
            ou += n
        return ca.vertcat(*out) if out else ca.MX(0, 1)

    def _make_solver(self, *, warm: bool, max_iter: int | None = None):
        opts = dict(self.options)
        opts["expand"] = True
        if max_iter is not None:
            opts["ipopt.max_iter"] = int(max_iter)
        if warm:
            opts.update(WARM_START_OPTIONS)
        if self._library is not None:
            opts.pop("expand", None)
            return ca.nlpsol("nlp", "ipopt", self._library, opts)
        return ca.nlpsol("nlp", "ipopt", self._nlp, opts)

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
            _check_range(nm, val, dcl.lower, dcl.upper)
            vals.append(val)
        return np.concatenate(vals) if vals else np.zeros(0)

    def node_times(self, T: float) -> tuple[np.ndarray, np.ndarray]:
        """Interval start times (N+1,) and collocation times (N d,), s."""
        h = T / self.N
        tk = (np.arange(self.N + 1) + self.grid_offset) * h
        tc = (tk[:self.N, None] + self.scheme.points[None, :] * h).ravel()
        return tk, tc

    def horizon(self, v_phys: np.ndarray, c: np.ndarray) -> float:
        o = self.ocp
        return float(ca.Function("T", [o.symbols("variable"), o.symbols("parameter")], [o.T])(v_phys, c))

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
            off = 0
            for nm in o.names(kind):
                n = o.declared(nm).size
                g = get(nm)
                for key, times in keys:
                    idx = self.idx[key][off:off + n]
                    if key == "xk" and self.periodic:
                        idx = idx[:, :self.N]  # x_N is x_0
                    tt = times[:idx.shape[1]]
                    if callable(g):
                        val = np.asarray(g(tt), float).reshape(tt.size, n).T
                    else:
                        val = np.broadcast_to(np.asarray(g, float).reshape(-1, 1) if np.ndim(g) else g, (n, tt.size))
                    w[idx] = val / sc[off:off + n, None]
                off += n
        return self.consistent_integrals(w, c)

    def guess_with(self, sol: Solution, variables: dict | None = None, parameters: dict | None = None) -> np.ndarray:
        """A primal start: solution ``sol`` (of this NLP, or sampled by name from another grid) with some
        static variables replaced (physical values), integral accumulators made consistent."""
        w = self._guess_vector(sol, parameters)
        w = np.array(w, float)
        o = self.ocp
        off = 0
        rows = {}
        for nm in o.names("variable"):
            rows[nm] = slice(off, off + o.declared(nm).size)
            off += o.declared(nm).size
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
        quad = np.asarray(self._values(w, np.asarray(c, float))[7])[self.lifted]
        acc = np.concatenate([np.zeros((self.nA, 1)), np.cumsum(quad, axis=1)], axis=1) / self.Is[:, None]
        w[self.idx["a"]] = acc
        return w

    def consistent_states(self, w0: np.ndarray, c, *, iterations: int = 3) -> np.ndarray:
        """Project the states of ``w0`` onto the collocated dynamics for its statics and controls.

        Newton iterations on the collocation and continuity equations with respect to the states
        only: for dynamics linear in x one step gives the exact collocated solution (e.g. a modal
        wing under prescribed kinematics starts on its own periodic wingbeat).
        """
        if self.nx == 0:
            return self.consistent_integrals(w0, c)
        if not hasattr(self, "_proj"):
            sx = np.sort(np.r_[self.idx["xk"][:, :self.N].ravel(), self.idx["X"].ravel(),
                               [] if self.periodic else self.idx["xk"][:, self.N]]).astype(int)
            rows = self._dynamics_rows()
            G = ca.Function("g_dyn", [self._nlp["x"], self._nlp["p"]], [self._nlp["g"][rows.tolist()]]).expand()
            ws, cs = ca.SX.sym("w", self.nw), ca.SX.sym("c", self.nc)
            g = G(ws, cs)
            self._proj = (ca.Function("proj", [ws, cs], [g, ca.jacobian(g, ws[sx.tolist()])]), sx)
        fn, sx = self._proj
        w = np.array(w0, float)
        c = np.asarray(c, float)
        from scipy.sparse import csc_matrix
        from scipy.sparse.linalg import spsolve

        for _ in range(iterations):
            g, J = fn(w, c)
            g = np.asarray(g).ravel()
            if np.abs(g).max() < 1e-12:
                break
            Js = J.sparsity()
            Jm = csc_matrix((np.asarray(J.nonzeros()), Js.row(), Js.colind()), shape=(Js.size1(), Js.size2()))
            w[sx] -= spsolve(Jm, g)
        return self.consistent_integrals(w, c)

    def _dynamics_rows(self) -> np.ndarray:
        nd, nc_ = self._n_dyn_rows
        stage = np.arange(nd + nc_)
        rows = [k * self._stage_rows + stage for k in range(self.N)]
        return np.concatenate(rows)

    # ------------------------------------------------------------------------------------
    # solve
    # ------------------------------------------------------------------------------------
    def solve(self, *, parameters: dict | None = None, guess=None, warm: Solution | None = None,
              bounds: dict | None = None, fix: dict | None = None, max_iter: int | None = None) -> Solution:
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
            Warm start, primal and dual, from a solution of this NLP.
        bounds : dict, optional
            name -> (lower, upper), physical units, replacing declared bounds of states, controls
            and variables for this solve.
        fix : dict, optional
            name -> value: variables fixed for this solve (bounds lower = upper = value).
        max_iter : int, optional
            Ipopt iteration limit for this solve.

        Returns
        -------
        Solution
            Always — a failed solve is a Solution with ``converged=False`` and its status.
        """
        c = self.parameter_vector(parameters)
        bnd = dict(bounds or {})
        for nm, val in (fix or {}).items():
            if self.ocp.declared(nm).kind != "variable":
                raise InputError(f"fix= takes static variables; {nm!r} is a {self.ocp.declared(nm).kind}")
            bnd[nm] = (val, val)
        lbw, ubw = self.bounds(bnd)
        if warm is not None:
            if warm.nlp is not self or warm.lam_x is None:
                raise InputError("warm= takes a solution of this same NLP (use guess= for other solutions)")
            w0 = warm.w
        else:
            w0 = self._guess_vector(guess, parameters)
        w0 = self._feasible_start(w0, lbw, ubw, c)
        if max_iter is not None and int(max_iter) == int(self.options["ipopt.max_iter"]):
            max_iter = None
        key = (warm is not None, None if max_iter is None else int(max_iter))
        if key not in self._solvers:  # Ipopt options are fixed per solver instance: one per setting
            self._solvers[key] = self._make_solver(warm=key[0], max_iter=max_iter)
        solver = self._solvers[key]
        args = {"x0": w0, "p": c, "lbx": lbw, "ubx": ubw, "lbg": self.lbg, "ubg": self.ubg}
        if warm is not None:
            args.update(lam_x0=warm.lam_x, lam_g0=warm.lam_g)
        t0 = time.perf_counter()
        try:
            sol = solver(**args)
            stats = solver.stats()
        except RuntimeError as exc:  # a failed solve is a result, never a crash
            return Solution.failed(self, f"exception: {exc}", c, w0)
        elapsed = time.perf_counter() - t0
        return Solution.from_nlp(self, sol, stats, c, lbw, ubw, elapsed)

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
        multipliers — do not depend on the scaling).
        """
        N, d, nx = self.N, self.scheme.degree, self.nx
        D = self.scheme.D
        w = np.asarray(w, float)
        c = np.asarray(c, float)
        v0 = w[self.idx["v"][:, 0]] if self.nv else np.zeros(0)
        T = self.horizon(v0 * self.vs, c)
        h = T / N
        zero_a = np.zeros(self.nA)
        z = np.zeros(self.nz if self._path_needs_z else 0)
        Phi = np.eye(nx)
        for k in range(N):
            Xk = w[self.idx["X"][:, k * d:(k + 1) * d]]
            Uk = w[self.idx["U"][:, k * d:(k + 1) * d]] if self.nu else np.zeros((0, d))
            vk = w[self.idx["v"][:, k]] if self.nv else np.zeros(0)
            JX, Jx = (np.asarray(m) for m in self._jac_interval(w[self.idx["xk"][:, k]], Xk, Uk, vk, c, zero_a,
                                                                  zero_a, (k + self.grid_offset) * h, z))
            dX = -np.linalg.solve(JX, Jx).reshape(d, nx, nx)  # vec(X) is column-major: blocks per point
            Mk = D[0] * np.eye(nx) + sum(D[j + 1] * dX[j] for j in range(d))
            Phi = Mk @ Phi
        return Phi
