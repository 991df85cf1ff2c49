"""The collocation NLP in stage-wise form, solved by fatrop (the structure-exploiting interior point
solver that ships with CasADi).

fatrop needs an optimal-control structure: variables ordered ``s_0, u_0, s_1, u_1, …, s_N``,
and per stage first the gap-closing rows ``s_{k+1} − F_k(s_k, u_k) = 0`` (coefficient exactly +1
on ``s_{k+1}``), then the stage's own rows, which may involve ``s_k`` and ``u_k`` only; the
Lagrangian Hessian must be block-diagonal by stage. :class:`~flapopt.ocp.Collocation`'s NLP is
almost that; what couples distant stages is lifted here into carried copies:

* stage state ``s_k = (x_k, v_k, a_k, x0_k, u0_k)`` (``x0``, ``u0``: copies of the start state
  and control, ``k ≥ 1``) and ``s_N`` additionally ``uf_N`` (the end control); the stage
  control ``u_k = (X_k, U_k)`` (collocation states and controls of interval k);
* gap rows: ``x_{k+1} − Σ D_r X_kr`` (the kernel's continuity row with its sign flipped),
  ``v_{k+1} − v_k`` (the statics links), ``a_{k+1} − a_k − ∫_k L / I_s`` (the kernel's
  accumulator row divided by N — by division, so the coefficient of ``a_{k+1}`` is exactly 1),
  and the copy chains; stage rows: the collocation defects and path constraints of interval k
  (and at stage 0 the path constraints at t₀); stage N: the point constraints (integrals, boundary
  values, statics — evaluated on the copies), the periodicity ``x_N − x0_N`` and the objective's
  point part;
* bounds only on the primary variables (the copies are free), so no bound is duplicated.

The interval rows come from the same kernels (compiled or interpreted) as the Ipopt NLP, scattered
into the stage-wise order: the same equations and exact derivatives, other variables. A solution is
mapped back to the Collocation's own vector, multipliers included — ``λ`` of the original
statics links is ``μ_k − μ_{N−1}`` of the lifted ones (the lifted chain carries the point
constraints' sensitivity to the end), every other row keeps its multiplier up to its sign or
scale — so a fatrop solution warm-starts Ipopt like any other.
"""

from __future__ import annotations

import hashlib
import time

import casadi as ca
import numpy as np

from flapopt.errors import InputError
from flapopt.ocp.kernels import FLAGS, _scatter, compile_library
from flapopt.ocp.layout import INTERVAL_ROWS
from flapopt.ocp.solution import Solution

FATROP_DEFAULTS = {"print_level": 0, "tol": 1e-10, "max_iter": 500}


def available() -> bool:
    """Whether this CasADi build has the fatrop plugin."""
    return bool(ca.has_nlpsol("fatrop"))


class StagewiseForm:
    """The stage-wise lifting of one :class:`~flapopt.ocp.Collocation` and its fatrop solvers.

    Parameters
    ----------
    nlp : Collocation
        Built with kernels (``kernels="compiled"`` or ``"interpreted"``); path constraints must
        not refer to point values (integrals, boundary values).
    """

    def __init__(self, nlp):
        if not available():
            raise InputError("solver='fatrop' needs a CasADi build with the fatrop plugin (casadi >= 3.6.4)")
        if nlp.kernels is None:
            raise InputError(f"solver='fatrop' needs kernels='compiled' or 'interpreted' (this NLP is {nlp.mode!r})")
        if nlp.nx == 0:
            raise InputError("solver='fatrop' needs at least one state")
        if nlp.layout.fractions:
            raise InputError("solver='fatrop' does not take point evaluations inside the horizon (at_time / "
                             "at_fraction): they couple distant stages; use solver='ipopt'")
        self.nlp = nlp
        t0 = time.perf_counter()
        self._layout()
        self._rows()
        self._functions()
        self._solvers = {}
        self.build_time = time.perf_counter() - t0

    # -- variables ------------------------------------------------------------------------------
    def _layout(self):
        nlp = self.nlp
        N = nlp.N
        nx, nu, nv, nA = nlp.nx, nlp.nu, nlp.nv, nlp.nA
        C = nlp.layout.columns
        off = 0
        zmap, primary_of = [], []  # z -> w index (-1: computed), and whether z is the primary entry

        def take(n, widx=None, primary=False):
            nonlocal off
            out = np.arange(off, off + n)
            off += n
            zmap.extend(list(widx) if widx is not None else [-1] * n)
            primary_of.extend([primary] * n)
            return out

        self.st, self.nxs, self.nus = [], [], []
        for k in range(N + 1):
            start = off
            last = k == N
            s = {"xk": take(nx, C.at("xk", k), primary=not (last and nlp.periodic)),
                 "v": take(nv, C.at("v", min(k, N - 1)), primary=not last),
                 "a": take(nA, C.at("a", k), primary=True)}
            if k >= 1:
                s["x0"] = take(nx, C.at("xk", 0))
                s["u0"] = take(nu)
            if last:
                s["uf"] = take(nu)
            self.nxs.append(off - start)
            start = off
            if not last:
                s["X"] = take(C.at("X", k).size, C.at("X", k), primary=True)
                s["U"] = take(C.at("U", k).size, C.at("U", k), primary=True)
            self.nus.append(off - start)
            self.st.append(s)
        self.nz = off
        self.zmap = np.asarray(zmap, int)
        prim = np.asarray(primary_of, bool)
        self.primary = np.full(nlp.nw, -1, int)  # w index -> its primary z entry
        self.primary[self.zmap[prim]] = np.flatnonzero(prim)
        if np.any(self.primary < 0):
            raise AssertionError("stage-wise layout leaves a Collocation variable unmapped")
        self.bounded = prim.copy()  # copies are free; only v_0 of the statics carries the bounds
        for k in range(1, N):
            self.bounded[self.st[k]["v"]] = False
        # the local variables of the interval kernels, in z: the layout's order, this form's stages
        self.gather = C.interval_columns(lambda block, k: self.st[k][block])
        assert self.gather.shape[0] == nlp.kernels.nzl

    # -- rows -------------------------------------------------------------------------------------
    def _rows(self):
        """Row order (stage by stage, gap rows first) and where each kernel row and rest row goes."""
        nlp = self.nlp
        N, d = nlp.N, nlp.scheme.degree
        nx, nu, nv = nlp.nx, nlp.nu, nlp.nv
        R = nlp.layout.rows
        ngl = nlp.kernels.ngl
        assert ngl == R.per_interval
        local = {b: np.arange(R.local(b).start, R.local(b).stop) for b in INTERVAL_ROWS}
        # the kernel's local rows divided by: continuity xend − x_{k+1} flipped, accumulators (×N) by N
        self.div_rows = np.ones(ngl)
        self.div_rows[local["continuity"]] = -1.0
        self.div_rows[local["accumulators"]] = float(N)
        self.kernel_row = np.full((ngl, N), -1, int)
        self.rest_specs = []  # (kind, k, size) in row order, for the rest function
        row = 0
        self.ngs = []
        self.link_rows = np.zeros((nv, N), int)
        lo, hi = [], []
        plo, phi = R.path_lower, R.path_upper

        def rest(kind, k, size, lower=None, upper=None):
            nonlocal row
            self.rest_specs.append((kind, k, size, row))
            lo.append(np.zeros(size) if lower is None else lower)
            hi.append(np.zeros(size) if upper is None else upper)
            row += size

        def kernel(local, k, lower=None, upper=None):
            nonlocal row
            self.kernel_row[local, k] = row + np.arange(local.size)
            lo.append(np.zeros(local.size) if lower is None else lower)
            hi.append(np.zeros(local.size) if upper is None else upper)
            row += local.size

        for k in range(N):
            start = row
            kernel(local["continuity"], k)  # x_{k+1}
            self.link_rows[:, k] = row + np.arange(nv)
            rest("link", k, nv)  # v_{k+1}
            kernel(local["accumulators"], k)  # a_{k+1}
            rest("x0", k, nx)
            rest("u0", k, nu)
            if k == N - 1:
                rest("uf", k, nu)
            assert row - start == self.nxs[k + 1]
            start = row
            kernel(local["defects"], k)
            kernel(local["path"], k, np.tile(plo, d), np.tile(phi, d))
            if k == 0:
                for e in R.ends:
                    if e.label == "t0":
                        rest(f"end:{e.kind}:t0", 0, e.size, e.lower, e.upper)
            self.ngs.append(row - start)
        start = row
        for e in R.ends:
            if e.label == "tf":
                rest(f"end:{e.kind}:tf", N, e.size, e.lower, e.upper)
        if R.points:
            rest("point", N, int(sum(p.size for p in R.points)), np.concatenate([p.lower for p in R.points]),
                 np.concatenate([p.upper for p in R.points]))
        if nlp.periodic:
            rest("periodic", N, nx)
        self.ngs.append(row - start)
        self.ng = row
        self.lbg, self.ubg = np.concatenate(lo), np.concatenate(hi)

    # -- functions ----------------------------------------------------------------------------------
    def _rest_function(self):
        """The rows that are not interval kernels (links, copies, ends, points, periodicity) and the
        objective's point part, as one SX function of (z, c)."""
        nlp, sch = self.nlp, self.nlp.scheme
        N, d, nu = nlp.N, sch.degree, nlp.nu
        z, c = ca.SX.sym("z", self.nz), ca.SX.sym("c", nlp.nc)
        S = lambda k, key: z[self.st[k][key].tolist()] if self.st[k][key].size else ca.SX(0, 1)  # noqa: E731
        cas, cb1 = ca.DM(sch.control_at_start), ca.DM(sch.control_basis(1.0)[0])

        def U(k):
            return ca.reshape(S(k, "U"), nu, d) if nu else ca.SX(0, d)

        u0_0 = ca.mtimes(U(0), cas) if nu else ca.SX(0, 1)
        P = nlp.assembled.pieces
        lift_pos = {k: j for j, k in enumerate(nlp.lifted)}

        def points_at(k_v, x0, u0, xf, uf, aN):
            v = S(k_v, "v") * nlp.vs if nlp.nv else ca.SX(0, 1)
            T = P.horizon(v, c)
            ts = nlp.grid_offset * T / N
            I_lift = aN * nlp.Is if nlp.nA else ca.SX(0, 1)
            I_z = ca.vertcat(*[I_lift[lift_pos[k]] if k in lift_pos else ca.SX(0.0) for k in range(nlp.nI)]) \
                if nlp.nI else ca.SX(0, 1)
            b0 = ca.vertcat(x0 * nlp.xs, u0 * nlp.us)  # the order of OCP.boundary_symbols
            bf = ca.vertcat(xf * nlp.xs, uf * nlp.us)
            return v, T, ts, (v, c, I_z, b0, bf, ts, ts + T, ca.SX(0, 1))  # no samples inside (refused above)

        # the point values at the two ends, built once: (v, T, t_start, arguments of the point functions)
        at_start = points_at(0, S(0, "xk"), u0_0, S(0, "xk"), u0_0, S(0, "a"))
        at_end = points_at(N, S(N, "x0"), S(N, "u0"), S(N, "xk"), S(N, "uf"), S(N, "a"))
        ends = {(e.label, e.kind): e for e in nlp.layout.rows.ends}
        rows = []
        for kind, k, _size, _row in self.rest_specs:
            if kind == "link":
                rows.append(S(k + 1, "v") - S(k, "v"))
            elif kind == "x0":
                rows.append(S(k + 1, "x0") - (S(0, "xk") if k == 0 else S(k, "x0")))
            elif kind == "u0":
                rows.append(S(k + 1, "u0") - (u0_0 if k == 0 else S(k, "u0")))
            elif kind == "uf":
                rows.append(S(N, "uf") - (ca.mtimes(U(N - 1), cb1) if nu else ca.SX(0, 1)))
            elif kind == "periodic":
                rows.append(S(N, "xk") - S(N, "x0"))
            elif kind.startswith("end:"):
                _, what, label = kind.split(":")
                if label == "t0":
                    v, T, ts, _ = at_start
                    te, xe, ue = ts, S(0, "xk") * nlp.xs, u0_0 * nlp.us
                else:
                    v, T, ts, _ = at_end
                    te, xe, ue = ts + T, S(N, "xk") * nlp.xs, S(N, "uf") * nlp.us
                if what == "path":
                    rows.append(P.pointwise(te, xe, ue, v, c, ca.DM.zeros(P.nz))[2])
                else:
                    rows.append(ue[list(ends[(label, what)].entries)])
            elif kind == "point":
                rows.append(P.point_g(*at_end[3]))
        J = ca.densify(P.objective_rest(*at_end[3]))
        g = ca.vertcat(*rows) if rows else ca.SX(0, 1)
        self.n_rest = int(g.numel())
        self.R = ca.Function("rest", [z, c], [g, J])
        self.R_jac = ca.Function("rest_jac", [z, c], [ca.jacobian(g, z), ca.gradient(J, z)])
        lam, sig = ca.SX.sym("lam", self.n_rest), ca.SX.sym("sigma")
        self.R_hess = ca.Function("rest_hess", [z, c, sig, lam], [ca.hessian(sig * J + ca.dot(lam, g), z)[0]])
        self.rest_rows = np.concatenate([r + np.arange(s) for _, _, s, r in self.rest_specs]) if self.rest_specs \
            else np.zeros(0, int)

    def _ad_problem(self):
        """The stage-wise NLP (x = z, p = c) as an MX graph around the SX interval kernel: CasADi's AD
        gives its derivatives (interpreted kernels; also the reference the compiled library is tested
        against)."""
        nlp, ker = self.nlp, self.nlp.kernels
        z, c = ca.MX.sym("x", self.nz), ca.MX.sym("p", nlp.nc)
        ins = self._kernel_inputs(z, c)
        g_loc, f_loc = ker.sx["eval"].map(nlp.N, "serial")(*ins)
        g_r, J_r = self.R(z, c)
        return {"x": z, "p": c, "f": ca.sum2(f_loc) + J_r, "g": self._place(ca.vec(g_loc), g_r)}

    def _kernel_inputs(self, z, c):
        nlp, N = self.nlp, self.nlp.N
        Zl = ca.reshape(z[self.gather.ravel(order="F").tolist()], nlp.kernels.nzl, N)
        return Zl, ca.repmat(c, 1, N), ca.DM(np.arange(N) + nlp.grid_offset).T, ca.DM(float(N))

    def _place(self, g_kernel, g_rest):
        """The rows in stage-wise order, by index. The kernel rows are divided by their sign/scale (not
        multiplied: N / N is exactly 1, the coefficient fatrop requires on s_{k+1})."""
        g = ca.MX.zeros(self.ng, 1)
        g[self.kernel_row.ravel(order="F").tolist()] = g_kernel / ca.DM(np.tile(self.div_rows, self.nlp.N))
        if self.n_rest:
            g[self.rest_rows.tolist()] = g_rest
        return g

    def _library(self) -> str:
        """The stage-wise NLP and every function fatrop calls — ``nlp``, ``nlp_f``, ``nlp_g``,
        ``nlp_grad_f``, ``nlp_jac_g``, ``nlp_hess_l`` — compiled into one library (CasADi's solvers
        take the derivative functions of a library oracle from the library itself). They are
        assembled from the interval kernels (their Jacobian and Hessian scattered into the stage-wise
        matrices, as for Ipopt), so no AD runs at solve time and no virtual machine is involved."""
        nlp, ker = self.nlp, self.nlp.kernels
        N = nlp.N
        z, c = ca.MX.sym("x", self.nz), ca.MX.sym("p", nlp.nc)
        ins = self._kernel_inputs(z, c)
        krow = self.kernel_row.ravel(order="F")
        div_g = ca.DM(np.tile(self.div_rows, N))
        jr, jc = (np.asarray(a, int) for a in ker.sp_J.get_triplet())
        Sj = _scatter(self.ng, self.nz, self.kernel_row[jr, :].ravel(order="F"), self.gather[jc, :].ravel(order="F"))
        div_j = ca.DM(np.tile(self.div_rows[jr], N))
        hr, hc = (np.asarray(a, int) for a in ker.sp_H.get_triplet())
        Sh = _scatter(self.nz, self.nz, self.gather[hr, :].ravel(order="F"), self.gather[hc, :].ravel(order="F"))
        Sgf = _scatter(self.nz, 1, self.gather.ravel(order="F"), np.zeros(self.gather.size, int))
        P = ca.DM(ca.Sparsity.triplet(self.ng, self.n_rest, self.rest_rows.tolist(), list(range(self.n_rest))),
                  np.ones(self.n_rest))
        g_r, J_r = self.R(z, c)
        Jz_r, gz_r = self.R_jac(z, c)
        g_loc, f_loc = ker.sx["eval"].map(N, "serial")(*ins)
        f, g = ca.sum2(f_loc) + J_r, self._place(ca.vec(g_loc), g_r)
        _, gf_loc = ker.sx["grad"].map(N, "serial")(*ins)
        grad = ca.densify(Sgf(ca.vec(gf_loc)) + gz_r)
        g2, Jnz, _, _ = ker.sx["jac"].map(N, "serial")(*ins)
        J = Sj(ca.vec(Jnz) / div_j) + ca.mtimes(P, Jz_r)
        lam_f, lam_g = ca.MX.sym("lam_f"), ca.MX.sym("lam_g", self.ng)
        lam_loc = ca.reshape(lam_g[krow.tolist()] / div_g, ker.ngl, N)
        Hnz = ker.sx["hess"].map(N, "serial")(*ins, ca.repmat(lam_f, 1, N), lam_loc)
        H = Sh(ca.vec(Hnz)) + self.R_hess(z, c, lam_f, lam_g[self.rest_rows.tolist()])
        xp = ["x", "p"]
        gamma = lam_f * f + ca.dot(lam_g, g)  # CasADi's set-up asks for this gradient once (by AD of the SX kernel)
        fs = [ca.Function("nlp", [z, c], [f, g], xp, ["f", "g"]),
              ca.Function("nlp_grad", [z, c, lam_f, lam_g], [f, g, ca.gradient(gamma, z), ca.gradient(gamma, c)],
                          [*xp, "lam_f", "lam_g"], ["f", "g", "grad_gamma_x", "grad_gamma_p"]),
              ca.Function("nlp_f", [z, c], [f], xp, ["f"]),
              ca.Function("nlp_g", [z, c], [g], xp, ["g"]),
              ca.Function("nlp_grad_f", [z, c], [grad], xp, ["grad_f_x"]),
              ca.Function("nlp_jac_g", [z, c], [self._place(ca.vec(g2), g_r), J], xp, ["g", "jac_g_x"]),
              ca.Function("nlp_hess_l", [z, c, lam_f, lam_g], [lam_f * grad + ca.mtimes(J.T, lam_g), H],
                          [*xp, "lam_f", "lam_g"], ["grad_gamma_x", "hess_gamma_x_x"])]
        text = "".join(fn.serialize() for fn in fs)
        key = hashlib.sha256((text + ca.__version__ + " ".join(FLAGS)).encode()).hexdigest()[:24]
        self.functions = {fn.name(): fn for fn in fs}  # the same functions, uncompiled (tests compare)
        return compile_library(fs, f"stagewise_{key}")

    def _functions(self):
        nlp = self.nlp
        self._rest_function()
        self.problem = self._ad_problem()
        self.library = self._library() if nlp.kernels.mode == "compiled" else None
        prob = nlp.assembled.problem
        self._g_orig = ca.Function("g_orig", [prob["x"], prob["p"]], [prob["g"]])

    def solver(self, max_iter: int | None = None, options: dict | None = None):
        """A fatrop solver of the stage-wise NLP (one per iteration limit; built on first use)."""
        key = (max_iter, tuple(sorted((options or {}).items())))
        if key not in self._solvers:
            fat = {**FATROP_DEFAULTS, **(options or {})}
            if max_iter is not None:
                fat["max_iter"] = int(max_iter)
            opts = {"structure_detection": "manual", "N": self.nlp.N, "nx": self.nxs, "nu": self.nus, "ng": self.ngs,
                    "fatrop": fat, "print_time": False, "calc_lam_p": False, "calc_lam_x": False}
            self._solvers[key] = ca.nlpsol("fatrop", "fatrop", self.library or self.problem, opts)
        return self._solvers[key]

    # -- maps between the two vectors -------------------------------------------------------------
    def lift(self, w: np.ndarray) -> np.ndarray:
        """z of a Collocation vector w (copies filled in consistently)."""
        nlp, sch = self.nlp, self.nlp.scheme
        w = np.asarray(w, float)
        z = np.zeros(self.nz)
        m = self.zmap >= 0
        z[m] = w[self.zmap[m]]
        if nlp.nu:
            d = sch.degree
            U0 = z[self.st[0]["U"]].reshape(d, nlp.nu).T
            UN = z[self.st[nlp.N - 1]["U"]].reshape(d, nlp.nu).T
            for k in range(1, nlp.N + 1):
                z[self.st[k]["u0"]] = U0 @ sch.control_at_start
            z[self.st[nlp.N]["uf"]] = UN @ sch.control_basis(1.0)[0]
        return z

    def bounds(self, lbw: np.ndarray, ubw: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        lbz, ubz = np.full(self.nz, -np.inf), np.full(self.nz, np.inf)
        b = self.bounded
        lbz[b], ubz[b] = lbw[self.zmap[b]], ubw[self.zmap[b]]
        return lbz, ubz

    def multipliers(self, lam_z: np.ndarray, mu: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(lam_x, lam_g) of the Collocation NLP from the stage-wise multipliers (see module docstring)."""
        nlp = self.nlp
        N = nlp.N
        lam_x = np.asarray(lam_z, float)[self.primary]
        lam_x[~self.bounded[self.primary]] = 0.0
        mu = np.asarray(mu, float)
        R = nlp.layout.rows
        lam_g = np.zeros(nlp.ng)
        lam_g[R.rows("intervals")] = mu[self.kernel_row] / self.div_rows[:, None]
        if R.n_links:
            lam_g[R.rows("links")] = mu[self.link_rows[:, :N - 1]] - mu[self.link_rows[:, N - 1:N]]
        by_kind = {kind: row for kind, _, _, row in self.rest_specs}
        for e in R.ends:
            src = by_kind[f"end:{e.kind}:{e.label}"]
            lam_g[e.rows] = mu[src:src + e.size]
        if R.points:
            src = by_kind["point"]
            rows = R.rows("points")
            lam_g[rows] = mu[src:src + rows.size]
        return lam_x, lam_g

    # -- one solve ------------------------------------------------------------------------------
    def solve(self, w0, c, lbw, ubw, max_iter: int | None = None) -> Solution:
        """Solve from the Collocation start vector ``w0``; a Solution of the Collocation NLP."""
        nlp = self.nlp
        solver = self.solver(max_iter)
        lbz, ubz = self.bounds(lbw, ubw)
        z0 = np.clip(self.lift(w0), lbz, ubz)
        t0 = time.perf_counter()
        try:
            sol = solver(x0=z0, p=c, lbx=lbz, ubx=ubz, lbg=self.lbg, ubg=self.ubg)
            stats = solver.stats()
        except RuntimeError as exc:  # a failed solve is a result, never a crash
            return Solution.failed(nlp, f"exception: {exc}", c, w0)
        elapsed = time.perf_counter() - t0
        z = np.asarray(sol["x"], float).ravel()
        w = z[self.primary]
        lam_x, lam_g = self.multipliers(np.asarray(sol["lam_x"]).ravel(), np.asarray(sol["lam_g"]).ravel())
        g = np.asarray(self._g_orig(w, c), float).ravel()
        st = {k: v for k, v in stats.items() if k.startswith("t_wall_")}
        st["iter_count"] = int(stats.get("iter_count", 0))
        st["return_status"] = "Solve_Succeeded" if stats.get("success") else \
            f"fatrop: {stats.get('unified_return_status', stats.get('return_status'))}"
        st["success"] = bool(stats.get("success"))
        out = Solution.from_nlp(nlp, {"x": w, "lam_x": lam_x, "lam_g": lam_g, "f": float(sol["f"]), "g": g},
                                st, c, lbw, ubw, elapsed)
        out.add_stats(solver="fatrop")
        return out
