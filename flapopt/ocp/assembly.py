"""Assembly of the collocation NLP of a :class:`~flapopt.ocp.transcription.Collocation`.

:func:`build_pieces` turns the declarations into the SX functions the NLP is made of (one interval
block, the point terms); :func:`assemble` lays them out on the grid in the order of the
:class:`~flapopt.ocp.layout.Layout` — rows per interval (defects, continuity, accumulators, path),
statics links, end rows, point rows — and returns the frozen :class:`Assembled` NLP.

The objective is the point part (integrals that enter only the objective linearly set to zero)
plus Σ_k c_i(p) ∫_k L_i of those integrals. The interval block is one SX Function of the
interval's own variables; :mod:`flapopt.ocp.kernels` compiles it with its exact derivatives.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from types import MappingProxyType
from typing import NamedTuple

import casadi as ca
import numpy as np

from flapopt.errors import InputError
from flapopt.ocp.layout import INTERVAL_ROWS, Layout


def substitutions(ocp) -> list:
    """[t, states, controls, variables, parameters] of an OCP, the arguments of its path expressions."""
    return [ocp.t, ocp.symbols("state"), ocp.symbols("control"), ocp.symbols("variable"), ocp.symbols("parameter")]


def point_symbols(ocp) -> list:
    """[integrals, boundary values at t₀, at t_f, t₀, t_f, values at the sample fractions]: the symbols
    a point expression may use besides variables and parameters."""
    I = ca.vertcat(*[i.symbol for i in ocp.integrals]) if ocp.integrals else ca.SX(0, 1)
    return [I, ocp.boundary_symbols("t0"), ocp.boundary_symbols("tf"), ocp._t0, ocp._tf, ocp.sample_symbols()]


def sample_positions(fractions, N: int) -> tuple[np.ndarray, np.ndarray]:
    """(interval k, fraction within it) of each horizon fraction s ∈ [0, 1]; s = 1 is the end of the last."""
    pos = np.asarray(fractions, float) * N
    k = np.minimum(np.floor(pos), N - 1).astype(int)
    return k, pos - k


def sample_values(XK, X, U, scheme, N: int, xs, us, fractions):
    """(states, controls) at the sample fractions, stacked sample by sample (the order of
    :meth:`OCP.sample_symbols`), from the interval polynomials: linear in the decision variables."""
    if not fractions:
        return ca.MX(0, 1)
    d = scheme.degree
    ks, ss = sample_positions(fractions, N)
    out = []
    for k, s in zip(ks, ss, strict=True):
        Ls = ca.DM(scheme.state_basis(np.array([s])).T)  # (d+1, 1)
        Z = ca.horzcat(XK[:, k], X[:, k * d:(k + 1) * d])
        out.append(ca.mtimes(Z, Ls) * xs)
        if U.shape[0]:
            out.append(ca.mtimes(U[:, k * d:(k + 1) * d], ca.DM(scheme.control_basis(np.array([s])).T)) * us)
    return ca.vertcat(*out)


@dataclasses.dataclass(frozen=True, eq=False)
class Pieces:
    """The SX functions one collocation NLP is assembled from.

    Attributes
    ----------
    interval : casadi.Function
        (x_k, X, U, v, c, a_k, a_{k+1}, s, N, z) -> (defects (nx d), x_end (nx), accumulators (nA),
        path (npath d), quadratures (nI)), all scaled, with t_k = s h and h = T(v, c)/N (s and N
        are inputs, so one function serves every grid).
    interval_jacobian : casadi.Function
        The same inputs -> (∂defects/∂vec X (nx d, nx d), ∂defects/∂x_k (nx d, nx)).
    pointwise : casadi.Function
        (t, x, u, v, c, z) -> (ẋ, integrands, path constraints), physical units.
    horizon : casadi.Function
        (v, c) -> T.
    point_g : casadi.Function or None
        (v, c, I, b₀, b_f, t₀, t_f) -> the point constraints (None without any).
    objective_rest : casadi.Function
        The same inputs -> the objective with the directly summed integrals set to zero.
    inline_coefficients : casadi.Function
        c -> the objective's coefficients of the directly summed integrals.
    path_needs_z : bool
        The path constraints refer to point symbols (then z is passed; no kernels).
    nz : int
        Size of the stacked point symbols z.
    """

    interval: ca.Function
    interval_jacobian: ca.Function
    pointwise: ca.Function
    horizon: ca.Function
    point_g: ca.Function | None
    objective_rest: ca.Function
    inline_coefficients: ca.Function
    path_needs_z: bool
    nz: int


class PointValues(NamedTuple):
    """The time-independent values of one decision vector (:meth:`Assembled.values`), physical units."""

    v: np.ndarray  # (nv,) static variables
    I: np.ndarray  # (nI,) integrals  # noqa: E741
    b0: np.ndarray  # states then controls at t₀
    bf: np.ndarray  # ... at t_f
    t0: float
    T: float
    f: float  # the objective
    quad: np.ndarray  # (nI, N) each integral's quadrature over each interval


@dataclasses.dataclass(frozen=True, eq=False)
class Assembled:
    """The assembled NLP of one Collocation: what Ipopt solves.

    Attributes
    ----------
    problem : mapping
        ``{"x": w, "p": c, "f": f, "g": g}`` (MX), rows in the order of ``layout.rows``.
    options : mapping
        nlpsol options that belong to the NLP: the derivative functions (kernels), or
        ``expand`` (the expanded NLP).
    lbg, ubg : (ng,) arrays
    pieces : Pieces
    values_function : casadi.Function
        (w, c) -> the named outputs of :class:`PointValues`.
    jac_g : casadi.Function or None
        (w, c) -> (g, ∂g/∂w) from the kernels; None for the expanded NLP (the solver's own).
    """

    problem: Mapping
    options: Mapping
    lbg: np.ndarray
    ubg: np.ndarray
    pieces: Pieces
    values_function: ca.Function
    jac_g: ca.Function | None

    @property
    def ng(self) -> int:
        return int(self.lbg.size)

    def values(self, w, c) -> PointValues:
        """The point values of a decision vector ``w`` (nw,) at parameters ``c`` (nc,)."""
        out = self.values_function(w=w, c=c)
        a = {k: np.asarray(out[k], float) for k in PointValues._fields}
        return PointValues(a["v"].ravel(), a["I"].ravel(), a["b0"].ravel(), a["bf"].ravel(), float(a["t0"].ravel()[0]),
                           float(a["T"].ravel()[0]), float(a["f"].ravel()[0]), a["quad"])


def build_pieces(ocp, layout: Layout, scheme) -> Pieces:
    """The interval function and the point functions of ``ocp`` on ``layout``'s sizes and scales."""
    o, sch, L = ocp, scheme, layout
    d, C, D, wq = sch.degree, sch.C, sch.D, sch.weights
    nx, nu, nv, nc, nI, nA = L.nx, L.nu, L.nv, L.nc, L.nI, L.nA
    t, xsym, usym, vsym, csym = substitutions(o)
    z = ca.vertcat(*point_symbols(o))
    nz = int(z.numel())
    f_expr = ca.vertcat(*[o._der[n] for n in o.names("state")]) if nx else ca.SX(0, 1)
    L_expr = ca.vertcat(*[i.integrand for i in o.integrals]) if nI else ca.SX(0, 1)
    path = [c for c in o.constraints if c.kind == "path"]
    g_path = ca.vertcat(*[c.expr for c in path]) if path else ca.SX(0, 1)
    # the path constraints may refer to point symbols (integrals, boundary values): pass z only then
    needs_z = bool(g_path.numel()) and ca.depends_on(g_path, z)
    pointwise = ca.Function("pointwise", [t, xsym, usym, vsym, csym, z], [f_expr, L_expr, g_path])
    xk, X, U = ca.SX.sym("xk", nx), ca.SX.sym("X", nx, d), ca.SX.sym("U", nu, d)
    v, c, a0, a1 = ca.SX.sym("v", nv), ca.SX.sym("c", nc), ca.SX.sym("a0", nA), ca.SX.sym("a1", nA)
    s, n_int = ca.SX.sym("s"), ca.SX.sym("N")
    zz = ca.SX.sym("z", nz if needs_z else 0)
    vp = v * L.vs
    T = ca.substitute([o.T], [vsym, csym], [vp, c])[0]
    h = T / n_int
    tk = s * h
    Z = ca.horzcat(xk, X)
    zarg = zz if needs_z else ca.DM.zeros(nz)
    defects, quad, paths = [], 0, []
    for j in range(1, d + 1):
        fj, Lj, gj = pointwise(tk + sch.nodes[j] * h, X[:, j - 1] * L.xs, U[:, j - 1] * L.us, vp, c, zarg)
        defects.append(ca.mtimes(Z, C[:, j]) - h * fj / L.xs)
        quad = quad + h * wq[j - 1] * Lj
        paths.append(gj)
    # defects and accumulators in scale units per horizon: the per-interval residual × N
    defect = ca.vertcat(*defects) * n_int
    xend = ca.mtimes(Z, D)
    acc = (a1 - a0 - quad[list(L.lifted)] / L.Is) * n_int if nA else ca.SX(0, 1)
    g_int = ca.vertcat(*paths) if paths else ca.SX(0, 1)
    ins = [xk, X, U, v, c, a0, a1, s, n_int, zz]
    F = ca.Function("interval", ins, ca.cse([defect, xend, acc, g_int, quad if nI else ca.SX(0, 1)]))
    jac = ca.Function("jac_interval", ins, [ca.jacobian(defect, ca.vec(X)), ca.jacobian(defect, xk)])
    # the objective: point part + Σ c_i(p) I_i over the integrals summed directly
    I_syms = [i.symbol for i in o.integrals]
    inline_syms = [I_syms[k] for k in L.inline]
    rest = ca.substitute([o.objective], inline_syms, [ca.SX(0)] * len(inline_syms))[0] if inline_syms \
        else o.objective
    coeff = ca.vertcat(*[ca.jacobian(o.objective, s_) for s_ in inline_syms]) if inline_syms else ca.SX(0, 1)
    pargs = [vsym, csym, *point_symbols(o)]
    pts = [cc for cc in o.constraints if cc.kind == "point"]
    point_g = ca.Function("point_g", pargs, [ca.vertcat(*[cc.expr for cc in pts])]) if pts else None
    return Pieces(F, jac, pointwise, ca.Function("T", [vsym, csym], [o.T]), point_g,
                  ca.Function("objective_rest", pargs, [rest]),
                  ca.Function("inline_coefficients", [csym], [coeff]), bool(needs_z), nz)


def _take(w, idx: np.ndarray):
    """The entries ``idx`` (m, n) of the MX vector ``w`` as an (m, n) matrix."""
    return ca.reshape(w[idx.ravel(order="F").tolist()], idx.shape[0], idx.shape[1]) if idx.size \
        else ca.MX(idx.shape[0], idx.shape[1])


def assemble(layout: Layout, scheme, pieces: Pieces, kernels=None) -> Assembled:
    """The NLP on the grid of ``layout``: graph, bounds of g, the value function and (with kernels)
    Ipopt's derivative functions."""
    L, sch, P = layout, scheme, pieces
    N, d = L.N, sch.degree
    nu, nv, nc, nI, nA = L.nu, L.nv, L.nc, L.nI, L.nA
    w, c = ca.MX.sym("w", L.columns.nw), ca.MX.sym("c", nc)
    XK, V, A, X, U = (_take(w, L.columns.block(b)) for b in ("xk", "v", "a", "X", "U"))
    v0 = V[:, 0] * L.vs if nv else ca.MX(0, 1)
    T = P.horizon(v0, c)
    t_start = L.grid_offset * T / N
    x0, xf = XK[:, 0] * L.xs, XK[:, N] * L.xs
    u0 = ca.mtimes(U[:, :d], ca.DM(sch.control_at_start)) * L.us if nu else ca.MX(0, 1)
    uf = ca.mtimes(U[:, (N - 1) * d:], ca.DM(sch.control_basis(1.0)[0])) * L.us if nu else ca.MX(0, 1)
    I_lift = A[:, N] * L.Is if nA else ca.MX(0, 1)
    lift_pos = {k: j for j, k in enumerate(L.lifted)}
    # constraints only ever see lifted integrals: the inline ones are placeholders (0) there
    I_z = ca.vertcat(*[I_lift[lift_pos[k]] if k in lift_pos else ca.MX(0.0) for k in range(nI)]) if nI \
        else ca.MX(0, 1)
    b0, bf = ca.vertcat(x0, u0), ca.vertcat(xf, uf)  # the order of OCP.boundary_symbols
    smp = sample_values(XK, X, U, sch, N, L.xs, L.us, L.fractions)
    zval = ca.vertcat(I_z, b0, bf, t_start, t_start + T, smp)
    s = ca.DM(np.arange(N) + L.grid_offset).T
    zin = ca.repmat(zval, 1, N) if P.path_needs_z else ca.MX(0, N)
    defect, xend, acc, g_int, quad = P.interval.map(N, "serial")(XK[:, :N], X, U, V, ca.repmat(c, 1, N), A[:, :N],
                                                                 A[:, 1:], s, ca.DM(float(N)), zin)
    per_interval = {"defects": defect, "continuity": xend - XK[:, 1:], "accumulators": acc, "path": g_int}
    g_stage = ca.vec(ca.vertcat(*[per_interval[b] for b in INTERVAL_ROWS]))
    totals = ca.sum2(quad) if nI else ca.MX(0, 1)
    I = ca.vertcat(*[I_lift[lift_pos[k]] if k in lift_pos else totals[k] for k in range(nI)]) if nI \
        else ca.MX(0, 1)
    rest = []
    if L.rows.n_links:
        rest.append(ca.vec(V[:, 1:] - V[:, :-1]))
    # path constraints (and control bounds) at the horizon ends that are not collocation points
    at_end = {"t0": (t_start, x0, u0), "tf": (t_start + T, xf, uf)}
    zarg = zval if P.path_needs_z else ca.DM.zeros(P.nz)
    for e in L.rows.ends:
        te, xe, ue = at_end[e.label]
        rest.append(P.pointwise(te, xe, ue, v0, c, zarg)[2] if e.kind == "path" else ue[list(e.entries)])
    pvals = (v0, c, I_z, b0, bf, t_start, t_start + T, smp)
    if P.point_g is not None:
        rest.append(P.point_g(*pvals))
    J_rest = ca.densify(P.objective_rest(*pvals))
    coeff = P.inline_coefficients(c)
    f_stage = ca.dot(coeff, totals[list(L.inline)]) if L.inline else 0
    g_rest = ca.vertcat(*rest) if rest else ca.MX(0, 1)
    lbg, ubg = L.rows.bounds()
    if g_stage.numel() + g_rest.numel() != L.rows.ng:
        raise AssertionError("the assembled rows do not match the layout's row blocks")
    J_all = J_rest + f_stage
    values = ca.Function("values", [w, c], [v0, I, b0, bf, t_start, T, J_all, quad], ["w", "c"],
                         list(PointValues._fields))

    def done(problem, options, jac_g=None):
        return Assembled(MappingProxyType(problem), MappingProxyType(options), lbg, ubg, P, values, jac_g)

    if kernels is None:
        return done({"x": w, "p": c, "f": J_all, "g": ca.vertcat(g_stage, g_rest)}, {"expand": True})
    # with kernels: the intervals from (compiled) kernels, the rest differentiated by CasADi. The rows and the
    # objective of the rest are separate functions: an SX function evaluates every output whichever are used, and
    # the rows (a design map's polynomial, say) can be most of the work while Ipopt's f and ∇f need only the
    # objective's share
    R_g = ca.Function("rest_g", [w, c], [g_rest]).expand()
    R_f = ca.Function("rest_f", [w, c], [J_rest]).expand()
    lam_r = ca.MX.sym("lam_rest", g_rest.numel())
    sig = ca.MX.sym("sigma")
    R_jac = ca.Function("rest_jac", [w, c], [ca.jacobian(g_rest, w)]).expand()
    R_grad = ca.Function("rest_grad", [w, c], [ca.gradient(J_rest, w)]).expand()
    R_hess = ca.Function("rest_hess", [w, c, sig, lam_r],
                         [ca.triu(ca.hessian(sig * J_rest + ca.dot(lam_r, g_rest), w)[0])]).expand()
    gs, fs = kernels.stage_eval(w, c)
    gr, jr = R_g(w, c), R_f(w, c)
    problem = {"x": w, "p": c, "f": fs + jr, "g": ca.vertcat(gs, gr)}
    gs2, Js, _, _ = kernels.stage_jacobian(w, c)
    fs2, gfs = kernels.stage_gradient(w, c)
    Jr, gfr = R_jac(w, c), R_grad(w, c)
    jac_g = ca.Function("nlp_jac_g", [w, c], [ca.vertcat(gs2, gr), ca.vertcat(Js, Jr)], ["x", "p"], ["g", "jac_g_x"])
    grad_f = ca.Function("nlp_grad_f", [w, c], [fs2 + jr, gfs + gfr], ["x", "p"], ["f", "grad_f_x"])
    lam_f, lam_g = ca.MX.sym("lam_f"), ca.MX.sym("lam_g", L.rows.ng)
    n_st = L.rows.n_intervals
    H = kernels.stage_hessian(w, c, lam_f, lam_g[:n_st]) + R_hess(w, c, lam_f, lam_g[n_st:])
    hess = ca.Function("nlp_hess_l", [w, c, lam_f, lam_g], [ca.triu(H)], ["x", "p", "lam_f", "lam_g"],
                       ["hess_gamma_x_x"])
    # calc_lam_p=False: no sensitivities w.r.t. the parameters, which would need derivatives of the kernels
    # through CasADi's own AD (lam_p is not used by flapopt)
    options = {"jac_g": jac_g, "grad_f": grad_f, "hess_lag": hess, "calc_lam_p": False, "calc_lam_x": False}
    return done(problem, options, jac_g)


def make_solver(assembled: Assembled, options: dict, *, warm: bool, max_iter: int | None = None,
                warm_options: dict | None = None):
    """An Ipopt instance of the assembled NLP with ``options`` (the Collocation's) and, warm, ``warm_options``."""
    opts = {**options, **assembled.options}
    if max_iter is not None:
        opts["ipopt.max_iter"] = int(max_iter)
    if warm:
        opts.update(warm_options or {})
    try:
        return ca.nlpsol("nlp", "ipopt", dict(assembled.problem), opts)
    except RuntimeError as exc:  # an unknown Ipopt option is the caller's mistake
        if "option" in str(exc).lower():
            raise InputError(f"ipopt_options: {str(exc).splitlines()[-1]}") from exc
        raise
