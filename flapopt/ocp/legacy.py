"""Direct collocation of optimal-control problems over one period (or a free final time).

The problem is data (:class:`OCP`: CasADi Functions of ``(t, x, u, p, c)``); the
transcription (:class:`CollocationNLP`) turns it into one Ipopt NLP with exact first
and second derivatives, built once and re-solved with new starts and parameters.

Scheme (:class:`CollocationScheme`): Legendre–Gauss–Radau (default) or Legendre–Gauss
orthogonal collocation of degree d on N equal intervals of [0, T],

    Σ_r C_rj X_kr = h f(t_kj, X_kj, U_kj),   x_{k+1} = Σ_r D_r X_kr,
    ∫ L dt ≈ Σ_k h Σ_j B_j L(t_kj, …),

with periodic boundary conditions ``x_N = x_0`` (the variable is shared) or user boundary
conditions. T is ``period(p, c)``: a fixed parameter for a wingbeat, or a decision
variable (free final time) through p.

Build cost is linear in N: one interval is written once as an SX Function and
``map``-ped over the intervals, then the MX graph is expanded to SX for the solver.

The grid is shifted by a fraction of an interval (``grid_offset``, default 0.37) so that
no collocation node falls on t = T/4, 3T/4, where harmonic strokes reverse and the flow
speed vanishes; the aerodynamics are regularised there as well (:mod:`flapopt.model.aero`).
"""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Sequence

import casadi as ca
import numpy as np

from flapopt.errors import InputError, check_choice
from flapopt.ocp.result import SolveResult


@dataclasses.dataclass(frozen=True)
class CollocationScheme:
    """Collocation nodes τ_0 = 0 < τ_1 < … < τ_d, matrices C (d+1, d+1), D (d+1,), B (d+1,)."""

    degree: int = 3
    family: str = "radau"

    def __post_init__(self):
        check_choice("family", self.family, ("radau", "legendre"))
        if not (1 <= int(self.degree) <= 9):
            raise InputError(f"degree must be an integer in 1..9, got {self.degree!r}")

    @property
    def nodes(self) -> np.ndarray:
        return np.r_[0.0, ca.collocation_points(self.degree, self.family)]

    def matrices(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(C, D, B): C[r, j] = dℓ_r/dτ(τ_j), D[r] = ℓ_r(1), B[r] = ∫₀¹ ℓ_r dτ."""
        tau = self.nodes
        d = self.degree
        C = np.zeros((d + 1, d + 1))
        D = np.zeros(d + 1)
        B = np.zeros(d + 1)
        for r in range(d + 1):
            p = np.poly1d([1.0])
            for s in range(d + 1):
                if s != r:
                    p *= np.poly1d([1.0, -tau[s]]) / (tau[r] - tau[s])
            D[r] = p(1.0)
            dp = np.polyder(p)
            C[r, :] = dp(tau)
            B[r] = np.polyint(p)(1.0)
        return C, D, B

    def lagrange_basis(self, s: np.ndarray) -> np.ndarray:
        """ℓ_r(s) for s in [0, 1], shape (len(s), d+1)."""
        tau = self.nodes
        s = np.atleast_1d(s)
        L = np.ones((s.size, tau.size))
        for r in range(tau.size):
            for q in range(tau.size):
                if q != r:
                    L[:, r] *= (s - tau[q]) / (tau[r] - tau[q])
        return L


@dataclasses.dataclass
class OCP:
    """An optimal-control problem as data. Every Function takes ``(t, x, u, p, c)``.

    Parameters
    ----------
    dynamics : Function -> (nx,) ẋ in physical time.
    integrands : Function -> (nI,) integrated over [0, T].
    objective : Function (I, p, c, T) -> scalar; ``I`` the integrals.
    constraints : Function (I, p, c, T) -> (nh,), with ``lbh``, ``ubh``.
    period : Function (p, c) -> T (s).
    path : Function -> (ng,), with ``lbg``, ``ubg``, imposed at the collocation nodes.
    boundary : "periodic" or Function (x0, xT, p, c) -> (nb,), with ``lbb``, ``ubb``.
    x_scale, u_scale, p_scale : typical magnitudes; the NLP works with x / x_scale etc.
    p_names, c_names : names of static decision variables and fixed parameters.
    lbp, ubp, lbu, ubu, lbx, ubx : default bounds (physical units).
    """

    nx: int
    nu: int
    dynamics: ca.Function
    integrands: ca.Function
    objective: ca.Function
    constraints: ca.Function
    period: ca.Function
    p_names: Sequence[str]
    c_names: Sequence[str]
    lbh: np.ndarray
    ubh: np.ndarray
    lbp: np.ndarray
    ubp: np.ndarray
    x_scale: np.ndarray | None = None
    u_scale: np.ndarray | None = None
    p_scale: np.ndarray | None = None
    path: ca.Function | None = None
    lbg: np.ndarray | None = None
    ubg: np.ndarray | None = None
    boundary: object = "periodic"
    lbb: np.ndarray | None = None
    ubb: np.ndarray | None = None
    lbx: np.ndarray | None = None
    ubx: np.ndarray | None = None
    lbu: np.ndarray | None = None
    ubu: np.ndarray | None = None

    @property
    def np(self) -> int:
        return len(self.p_names)

    @property
    def nc(self) -> int:
        return len(self.c_names)


IPOPT_DEFAULTS = {
    "ipopt.print_level": 0, "print_time": False, "ipopt.sb": "yes", "ipopt.tol": 1e-10,
    "ipopt.acceptable_tol": 1e-7, "ipopt.max_iter": 500, "ipopt.mu_strategy": "adaptive",
}


class CollocationNLP:
    """The NLP of an :class:`OCP` on N intervals of degree-d collocation; build once, solve many.

    Parameters
    ----------
    ocp : OCP
    intervals : int
        N ≥ 2.
    scheme : CollocationScheme
    grid_offset : float, optional
        Shift of the grid as a fraction of one interval (see module docstring); default 0.37
        for periodic problems and 0 otherwise (so x₀ is the state at t = 0).
    ipopt_options : dict
        Extra nlpsol options (merged over :data:`IPOPT_DEFAULTS`).
    compiled : bool
        Evaluate the NLP functions from C compiled once per problem structure and cached on
        disk (:mod:`flapopt.ocp.compiled`): ~2.5× faster solves, minutes to compile the first time.
    """

    def __init__(self, ocp: OCP, intervals: int = 40, scheme: CollocationScheme | None = None, *,
                 grid_offset: float | None = None, ipopt_options: dict | None = None, compiled: bool = False):
        if int(intervals) != intervals or intervals < 2:
            raise InputError(f"intervals must be an integer >= 2, got {intervals!r}")
        self.ocp = ocp
        self.N = int(intervals)
        self.scheme = scheme or CollocationScheme()
        if grid_offset is None:  # periodic problems: keep nodes off the stroke reversals; else start at t = 0
            grid_offset = 0.37 if isinstance(ocp.boundary, str) else 0.0
        self.grid_offset = float(grid_offset)
        self.options = {**IPOPT_DEFAULTS, **(ipopt_options or {})}
        t0 = time.perf_counter()
        self._build()
        self._library = None
        if compiled:
            from flapopt.ocp.compiled import compiled_library

            self._library = str(compiled_library(lambda: self._make_solver(warm=False), self._nlp))
        self._solvers = {(False, None): self._make_solver(warm=False)}
        self.build_time = time.perf_counter() - t0

    # -- layout ------------------------------------------------------------------------
    def _scales(self):
        o = self.ocp
        xs = np.ones(o.nx) if o.x_scale is None else np.asarray(o.x_scale, float)
        us = np.ones(o.nu) if o.u_scale is None else np.asarray(o.u_scale, float)
        ps = np.ones(o.np) if o.p_scale is None else np.asarray(o.p_scale, float)
        return xs, us, ps

    def _interval_function(self) -> ca.Function:
        o, d = self.ocp, self.scheme.degree
        C, D, B = self.scheme.matrices()
        tau = self.scheme.nodes
        xs, us, ps = self._scales()
        xk = ca.SX.sym("xk", o.nx)
        X = ca.SX.sym("X", o.nx, d)
        U = ca.SX.sym("U", o.nu, d)
        p = ca.SX.sym("p", o.np)
        c = ca.SX.sym("c", o.nc)
        tk, h = ca.SX.sym("tk"), ca.SX.sym("h")
        P = p * ps
        Z = ca.horzcat(xk, X)
        res, quad, path = [], 0, []
        for j in range(1, d + 1):
            tj = tk + tau[j] * h
            xj, uj = X[:, j - 1] * xs, U[:, j - 1] * us
            f = o.dynamics(tj, xj, uj, P, c)
            res.append(ca.mtimes(Z, C[:, j]) - h * f / xs)
            quad = quad + h * B[j] * o.integrands(tj, xj, uj, P, c)
            if o.path is not None:
                path.append(o.path(tj, xj, uj, P, c))
        res = ca.vertcat(*res) * (self.N / 1.0)
        xend = ca.mtimes(Z, D)
        outs = ca.cse([res, xend, quad, ca.vertcat(*path) if path else ca.SX(0, 1)])
        self._jac_interval = ca.Function("jac_int", [xk, X, U, p, c, tk, h],
                                         [ca.jacobian(res, ca.vec(X)), ca.jacobian(res, xk)])
        return ca.Function("interval", [xk, X, U, p, c, tk, h], outs)

    def _build(self):
        o, N, d = self.ocp, self.N, self.scheme.degree
        F = self._interval_function()
        self._F = F
        periodic = isinstance(o.boundary, str)
        if periodic and o.boundary != "periodic":
            raise InputError(f"boundary must be 'periodic' or a Function, got {o.boundary!r}")
        self.periodic = periodic
        n_starts = N if periodic else N + 1
        self.layout = {"p": (0, o.np)}
        off = o.np
        self.layout["xk"] = (off, off + o.nx * n_starts)
        off += o.nx * n_starts
        self.layout["X"] = (off, off + o.nx * d * N)
        off += o.nx * d * N
        self.layout["U"] = (off, off + o.nu * d * N)
        off += o.nu * d * N
        self.nw = off
        w = ca.MX.sym("w", self.nw)
        c = ca.MX.sym("c", o.nc)
        p = w[0:o.np]
        xk = ca.reshape(w[slice(*self.layout["xk"])], o.nx, n_starts)
        X = ca.reshape(w[slice(*self.layout["X"])], o.nx, d * N)
        U = ca.reshape(w[slice(*self.layout["U"])], o.nu, d * N) if o.nu else ca.MX(0, d * N)
        T = o.period(p * self._scales()[2], c)
        h = T / N
        tks = (ca.DM(np.arange(N)).T + self.grid_offset) * h
        Fm = F.map(N, "serial")
        Xs = ca.horzsplit(X, list(range(0, d * N + 1, d)))
        Us = ca.horzsplit(U, list(range(0, d * N + 1, d))) if o.nu else [ca.MX(0, d)] * N
        res, xend, quad, path = Fm(xk[:, :N], ca.horzcat(*Xs), ca.horzcat(*Us), ca.repmat(p, 1, N),
                                   ca.repmat(c, 1, N), tks, ca.repmat(h, 1, N))
        nxt = ca.horzcat(xk[:, 1:N], xk[:, 0]) if periodic else xk[:, 1:N + 1]
        I = ca.sum2(quad)
        Pphys = p * self._scales()[2]
        g = [ca.vec(res), ca.vec(xend - nxt)]
        lbg = [np.zeros(o.nx * d * N), np.zeros(o.nx * N)]
        ubg = [np.zeros(o.nx * d * N), np.zeros(o.nx * N)]
        h_int = o.constraints(I, Pphys, c, T)
        g.append(h_int)
        lbg.append(np.asarray(o.lbh, float).ravel())
        ubg.append(np.asarray(o.ubh, float).ravel())
        if o.path is not None and path.numel():
            g.append(ca.vec(path))
            lbg.append(np.tile(np.asarray(o.lbg, float).ravel(), d * N))
            ubg.append(np.tile(np.asarray(o.ubg, float).ravel(), d * N))
        if not periodic:
            xs = self._scales()[0]
            g.append(o.boundary(xk[:, 0] * xs, xk[:, N] * xs, Pphys, c))
            lbg.append(np.asarray(o.lbb, float).ravel())
            ubg.append(np.asarray(o.ubb, float).ravel())
        self._g_sizes = [int(gi.numel()) for gi in g]
        J = o.objective(I, Pphys, c, T)
        self._nlp = {"x": w, "p": c, "f": J, "g": ca.vertcat(*g)}
        self.lbg = np.concatenate(lbg)
        self.ubg = np.concatenate(ubg)
        self._integrals = ca.Function("integrals", [w, c], [I, T])

    def _make_solver(self, *, warm: bool, max_iter: int | None = None):
        opts = dict(self.options)
        opts["expand"] = True
        if max_iter is not None:
            opts["ipopt.max_iter"] = int(max_iter)
        if warm:
            opts.update({"ipopt.warm_start_init_point": "yes", "ipopt.warm_start_bound_push": 1e-9,
                         "ipopt.warm_start_mult_bound_push": 1e-9, "ipopt.mu_init": 1e-6})
        if self._library is not None:
            opts.pop("expand", None)
            return ca.nlpsol("nlp", "ipopt", self._library, opts)
        return ca.nlpsol("nlp", "ipopt", self._nlp, opts)

    # -- bounds and guesses ----------------------------------------------------------------
    def bounds(self, lbp=None, ubp=None) -> tuple[np.ndarray, np.ndarray]:
        o = self.ocp
        xs, us, ps = self._scales()
        lbw, ubw = np.full(self.nw, -np.inf), np.full(self.nw, np.inf)
        lbw[:o.np] = np.asarray(o.lbp if lbp is None else lbp, float) / ps
        ubw[:o.np] = np.asarray(o.ubp if ubp is None else ubp, float) / ps
        for key in ("xk", "X") if o.nx else ():
            a, b = self.layout[key]
            n = (b - a) // o.nx
            if o.lbx is not None:
                lbw[a:b] = np.tile(np.asarray(o.lbx, float) / xs, n)
            if o.ubx is not None:
                ubw[a:b] = np.tile(np.asarray(o.ubx, float) / xs, n)
        if o.nu:
            a, b = self.layout["U"]
            n = (b - a) // o.nu
            if o.lbu is not None:
                lbw[a:b] = np.tile(np.asarray(o.lbu, float) / us, n)
            if o.ubu is not None:
                ubw[a:b] = np.tile(np.asarray(o.ubu, float) / us, n)
        return lbw, ubw

    def initial_guess(self, p0, x_of_t=None, u_of_t=None, c=None) -> np.ndarray:
        """Decision vector from static values ``p0`` (physical) and optional state/control guesses.

        ``x_of_t(t) -> (len(t), nx)`` and ``u_of_t`` are evaluated at the nodes (physical units).
        """
        o = self.ocp
        xs, us, ps = self._scales()
        w = np.zeros(self.nw)
        w[:o.np] = np.asarray(p0, float) / ps
        if x_of_t is not None or u_of_t is not None:
            T = float(o.period(np.asarray(p0, float), np.zeros(o.nc) if c is None else c))
            t_start, t_col = self.node_times(T)
            if x_of_t is not None and o.nx:
                a, b = self.layout["xk"]
                n = (b - a) // o.nx
                w[a:b] = (np.asarray(x_of_t(t_start[:n])) / xs).ravel()
                a, b = self.layout["X"]
                w[a:b] = (np.asarray(x_of_t(t_col)) / xs).ravel()
            if u_of_t is not None and o.nu:
                a, b = self.layout["U"]
                w[a:b] = (np.asarray(u_of_t(t_col)) / us).ravel()
        return w

    def consistent_states(self, w0: np.ndarray, c, *, iterations: int = 3) -> np.ndarray:
        """Project the states of ``w0`` onto the collocated dynamics for its static values and controls.

        Newton iterations on the collocation and continuity equations with respect to the
        states only (p and u held): for dynamics linear in x — the modal wing under prescribed
        kinematics — one step gives the exact periodic collocated solution, so a start from
        any kinematics begins on its own steady wingbeat (the cheap analogue of the seed's
        50-wingbeat integration).
        """
        o = self.ocp
        if o.nx == 0:
            return np.asarray(w0, float)
        if not hasattr(self, "_proj"):
            a, b = self.layout["xk"][0], self.layout["X"][1]
            n_dyn = o.nx * self.scheme.degree * self.N + o.nx * self.N
            G = ca.Function("g_dyn", [self._nlp["x"], self._nlp["p"]], [self._nlp["g"][:n_dyn]]).expand()
            w_s, c_s = ca.SX.sym("w", self.nw), ca.SX.sym("c", o.nc)
            x_s = ca.SX.sym("x", b - a)
            g = G(ca.vertcat(w_s[:a], x_s, w_s[b:]), c_s)
            self._proj = (ca.Function("proj", [ca.vertcat(w_s[:a], w_s[b:]), x_s, c_s],
                                      [g, ca.jacobian(g, x_s)]), a, b)
        fn, a, b = self._proj
        w = np.array(w0, float)
        c = np.asarray(c, float)
        for _ in range(iterations):
            g, J = fn(np.r_[w[:a], w[b:]], w[a:b], c)
            g = np.asarray(g).ravel()
            if np.abs(g).max() < 1e-12:
                break
            from scipy.sparse import csc_matrix
            from scipy.sparse.linalg import spsolve

            Js = J.sparsity()
            Jm = csc_matrix((np.asarray(J.nonzeros()), Js.row(), Js.colind()), shape=(Js.size1(), Js.size2()))
            w[a:b] -= spsolve(Jm, g)
        return w

    def node_times(self, T: float) -> tuple[np.ndarray, np.ndarray]:
        """Interval start times (N or N+1,) and collocation times (N d,), s."""
        h = T / self.N
        tk = (np.arange(self.N + 1) + self.grid_offset) * h
        tau = self.scheme.nodes[1:]
        tc = (tk[:self.N, None] + tau[None, :] * h).ravel()
        return tk, tc

    # -- solve -----------------------------------------------------------------------
    def solve(self, w0: np.ndarray, c, *, lbp=None, ubp=None, lam_x0=None, lam_g0=None,
              max_iter: int | None = None) -> SolveResult:
        """Solve from ``w0`` with fixed parameters ``c``; multipliers given → warm start."""
        o = self.ocp
        c = np.asarray(c, float).ravel()
        if c.size != o.nc or not np.all(np.isfinite(c)):
            raise InputError(f"c must be {o.nc} finite values ({', '.join(o.c_names)}), got {c!r}")
        lbw, ubw = self.bounds(lbp, ubp)
        w0 = np.clip(np.asarray(w0, float), lbw, ubw)
        warm = lam_x0 is not None and lam_g0 is not None
        if max_iter is not None and int(max_iter) == int(self.options["ipopt.max_iter"]):
            max_iter = None
        key = (warm, None if max_iter is None else int(max_iter))
        if key not in self._solvers:  # Ipopt options are fixed per solver instance: one per setting
            self._solvers[key] = self._make_solver(warm=warm, max_iter=max_iter)
        solver = self._solvers[key]
        args = {"x0": w0, "p": c, "lbx": lbw, "ubx": ubw, "lbg": self.lbg, "ubg": self.ubg}
        if warm:
            args.update(lam_x0=lam_x0, lam_g0=lam_g0)
        t0 = time.perf_counter()
        try:
            sol = solver(**args)
            stats = solver.stats()
        except RuntimeError as exc:  # a failed solve is a result, never a crash
            return SolveResult.failed(f"exception: {exc}", self.nw)
        elapsed = time.perf_counter() - t0
        w = np.asarray(sol["x"], float).ravel()
        xs, us, ps = self._scales()
        pars = dict(zip(o.p_names, (w[:o.np] * ps).tolist(), strict=True))
        I, T = self._integrals(w, c)
        g = np.asarray(sol["g"], float).ravel()
        viol = np.maximum(self.lbg - g, 0) + np.maximum(g - self.ubg, 0)
        return SolveResult(
            status=stats.get("return_status", "unknown"), success=bool(stats.get("success", False)),
            objective=float(sol["f"]), parameters=pars, x=w,
            outputs={"integrals": np.asarray(I).ravel().tolist(), "period_s": float(T),
                     "max_constraint_violation": float(viol.max()) if viol.size else 0.0},
            iterations=int(stats.get("iter_count", 0)),
            timings={"build_s": self.build_time, "solve_s": elapsed,
                     "t_proc_total_s": float(stats.get("t_proc_total", np.nan)),
                     "t_wall_nlp_f_s": _nlp_time(stats)},
            stats={k: stats[k] for k in ("return_status", "iter_count", "success") if k in stats},
            lam_x=np.asarray(sol["lam_x"], float).ravel(), lam_g=np.asarray(sol["lam_g"], float).ravel(),
        )

    # -- solution access -------------------------------------------------------------------
    def unpack(self, w: np.ndarray, c) -> dict[str, np.ndarray]:
        """Physical states at interval starts and collocation nodes, controls, times."""
        o, N, d = self.ocp, self.N, self.scheme.degree
        xs, us, ps = self._scales()
        T = float(self._integrals(w, np.asarray(c, float))[1])
        a, b = self.layout["xk"]
        xk = w[a:b].reshape(-1, o.nx) * xs
        a, b = self.layout["X"]
        X = w[a:b].reshape(N * d, o.nx) * xs
        a, b = self.layout["U"]
        U = w[a:b].reshape(N * d, o.nu) * us if o.nu else np.zeros((N * d, 0))
        tk, tc = self.node_times(T)
        return {"T": T, "t_start": tk, "x_start": xk, "t": tc, "x": X, "u": U, "p": w[:o.np] * ps}

    def interpolate(self, w: np.ndarray, c, t: np.ndarray) -> np.ndarray:
        """States at times ``t`` (wrapped into one period when periodic) from the collocation polynomials."""
        o, N, d = self.ocp, self.N, self.scheme.degree
        sol = self.unpack(w, c)
        h = sol["T"] / N
        xk = sol["x_start"]
        X = sol["x"].reshape(N, d, o.nx)
        t = np.atleast_1d(np.asarray(t, float))
        s = (t - self.grid_offset * h) / h
        if self.periodic:
            s = np.mod(s, N)
        k = np.clip(np.floor(s).astype(int), 0, N - 1)
        frac = s - k
        L = self.scheme.lagrange_basis(frac)
        Z = np.concatenate([xk[k % xk.shape[0]][:, None, :], X[k]], axis=1)
        return np.einsum("ir,irn->in", L, Z)

    def monodromy(self, w: np.ndarray, c) -> np.ndarray:
        """Discrete monodromy matrix of the collocated linearised dynamics over one period.

        Each interval's collocation equations r(x_k, X_k) = 0 define X_k(x_k); chaining
        x_{k+1} = D·X_k over the intervals gives Φ (scaled coordinates; eigenvalues, the
        Floquet multipliers, do not depend on the scaling).
        """
        o, N, d = self.ocp, self.N, self.scheme.degree
        _, D, _ = self.scheme.matrices()
        a, b = self.layout["xk"]
        xk = w[a:b].reshape(-1, o.nx).T
        a, b = self.layout["X"]
        X = w[a:b].reshape(N * d, o.nx).T
        a, b = self.layout["U"]
        U = w[a:b].reshape(N * d, o.nu).T if o.nu else np.zeros((0, N * d))
        p = w[:o.np]
        T = float(self._integrals(w, np.asarray(c, float))[1])
        h = T / N
        Phi = np.eye(o.nx)
        for k in range(N):
            Xk = X[:, k * d:(k + 1) * d]
            Uk = U[:, k * d:(k + 1) * d]
            JX, Jx = (np.asarray(v) for v in self._jac_interval(xk[:, k], Xk, Uk, p, c, (k + self.grid_offset) * h, h))
            dX = -np.linalg.solve(JX, Jx)  # (nx d, nx), vec is column-major: X[:, j] blocks
            dX = dX.reshape(d, o.nx, o.nx)
            Mk = D[0] * np.eye(o.nx) + sum(D[j + 1] * dX[j] for j in range(d))
            Phi = Mk @ Phi
        return Phi


def _nlp_time(stats: dict) -> float:
    tot = 0.0
    for key in ("nlp_f", "nlp_g", "nlp_grad_f", "nlp_jac_g", "nlp_hess_l"):
        tot += float(stats.get(f"t_wall_{key}", 0.0))
    return tot
