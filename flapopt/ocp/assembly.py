"""Assembly of the collocation NLP of a :class:`~flapopt.ocp.transcription.Collocation`.

Rows of g, in this order (every block local to one interval except the last three):

1. per interval k: collocation defects, continuity x_{k+1} − Σ D_r X_kr, integral accumulators,
   path constraints at its collocation points;
2. statics links v_{k+1} − v_k (k < N − 1);
3. path constraints and control bounds at the horizon ends that are not collocation points;
4. point constraints (boundary values, integrals, variables).

The objective is the point part (integrals that enter only the objective linearly set to zero)
plus Σ_k c_i(p) ∫_k L_i of those integrals. The interval block is one SX Function of the
interval's own variables; :mod:`flapopt.ocp.kernels` compiles it with its exact derivatives.
"""

from __future__ import annotations

import casadi as ca
import numpy as np

from flapopt.errors import InputError


def build_interval(nlp) -> None:
    """The interval function ``nlp._F``: (x_k, X, U, v, c, a_k, a_{k+1}, s, N, z) -> (defects, x_end, acc,
    path, quad), with t_k = s h and h = T(v, c)/N (s and N are inputs so one function serves every grid)."""
    o, sch = nlp.ocp, nlp.scheme
    d, C, D, wq = sch.degree, sch.C, sch.D, sch.weights
    nx, nu, nv, nc, nI, nA = nlp.nx, nlp.nu, nlp.nv, nlp.nc, nlp.nI, nlp.nA
    t, xsym, usym, vsym, csym = nlp._substitutions()
    z = ca.vertcat(*nlp._point_symbols())
    nlp.nz = int(z.numel())
    f_expr = ca.vertcat(*[o._der[n] for n in o.names("state")]) if nx else ca.SX(0, 1)
    L_expr = ca.vertcat(*[i.integrand for i in o.integrals]) if nI else ca.SX(0, 1)
    path = [c for c in o.constraints if c.kind == "path"]
    g_path = ca.vertcat(*[c.expr for c in path]) if path else ca.SX(0, 1)
    nlp._path = path
    nlp._path_bounds = (np.concatenate([c.lower for c in path]) if path else np.zeros(0),
                        np.concatenate([c.upper for c in path]) if path else np.zeros(0))
    # the path constraints may refer to point symbols (integrals, boundary values): pass z only then
    nlp._path_needs_z = bool(g_path.numel()) and ca.depends_on(g_path, z)
    nlp._f_pointwise = ca.Function("pointwise", [t, xsym, usym, vsym, csym, z], [f_expr, L_expr, g_path])
    xk, X, U = ca.SX.sym("xk", nx), ca.SX.sym("X", nx, d), ca.SX.sym("U", nu, d)
    v, c, a0, a1 = ca.SX.sym("v", nv), ca.SX.sym("c", nc), ca.SX.sym("a0", nA), ca.SX.sym("a1", nA)
    s, n_int = ca.SX.sym("s"), ca.SX.sym("N")
    zz = ca.SX.sym("z", nlp.nz if nlp._path_needs_z else 0)
    vp = v * nlp.vs
    T = ca.substitute([o.T], [vsym, csym], [vp, c])[0]
    h = T / n_int
    tk = s * h
    Z = ca.horzcat(xk, X)
    zarg = zz if nlp._path_needs_z else ca.DM.zeros(nlp.nz)
    defects, quad, paths = [], 0, []
    for j in range(1, d + 1):
        fj, Lj, gj = nlp._f_pointwise(tk + sch.nodes[j] * h, X[:, j - 1] * nlp.xs, U[:, j - 1] * nlp.us, vp, c,
                                      zarg)
        defects.append(ca.mtimes(Z, C[:, j]) - h * fj / nlp.xs)
        quad = quad + h * wq[j - 1] * Lj
        paths.append(gj)
    # defects and accumulators in scale units per horizon: the per-interval residual × N
    defect = ca.vertcat(*defects) * n_int
    xend = ca.mtimes(Z, D)
    acc = (a1 - a0 - quad[nlp.lifted] / nlp.Is) * n_int if nA else ca.SX(0, 1)
    g_int = ca.vertcat(*paths) if paths else ca.SX(0, 1)
    ins = [xk, X, U, v, c, a0, a1, s, n_int, zz]
    nlp._F = ca.Function("interval", ins, ca.cse([defect, xend, acc, g_int, quad if nI else ca.SX(0, 1)]))
    nlp._jac_interval = ca.Function("jac_interval", ins, [ca.jacobian(defect, ca.vec(X)), ca.jacobian(defect, xk)])
    # the objective: point part + Σ c_i(p) I_i over the integrals summed directly
    I_syms = [i.symbol for i in o.integrals]
    inline_syms = [I_syms[k] for k in nlp.inline]
    nlp._objective_rest = ca.substitute([o.objective], inline_syms, [ca.SX(0)] * len(inline_syms))[0] \
        if inline_syms else o.objective
    coeff = ca.vertcat(*[ca.jacobian(o.objective, s_) for s_ in inline_syms]) if inline_syms else ca.SX(0, 1)
    nlp._inline_coefficients = ca.Function("inline_coefficients", [csym], [coeff])


def assemble(nlp, kernels=None) -> None:
    """The NLP graph (``nlp._nlp``), bounds of g, the value function and (with kernels) Ipopt's derivative
    functions."""
    o, N, sch = nlp.ocp, nlp.N, nlp.scheme
    d = sch.degree
    nu, nv, nc, nI, nA = nlp.nu, nlp.nv, nlp.nc, nlp.nI, nlp.nA
    w, c = ca.MX.sym("w", nlp.nw), ca.MX.sym("c", nc)
    XK, V, A, X, U = (nlp._take(w, k) for k in ("xk", "v", "a", "X", "U"))
    v0 = V[:, 0] * nlp.vs if nv else ca.MX(0, 1)
    _, _, _, vsym, csym = nlp._substitutions()
    T = ca.Function("T", [vsym, csym], [o.T])(v0, c)
    t_start = nlp.grid_offset * T / N
    x0, xf = XK[:, 0] * nlp.xs, XK[:, N] * nlp.xs
    u0 = ca.mtimes(U[:, :d], ca.DM(sch.control_at_start)) * nlp.us if nu else ca.MX(0, 1)
    uf = ca.mtimes(U[:, (N - 1) * d:], ca.DM(sch.control_basis(1.0)[0])) * nlp.us if nu else ca.MX(0, 1)
    I_lift = A[:, N] * nlp.Is if nA else ca.MX(0, 1)
    lift_pos = {k: j for j, k in enumerate(nlp.lifted)}
    # constraints only ever see lifted integrals: the inline ones are placeholders (0) there
    I_z = ca.vertcat(*[I_lift[lift_pos[k]] if k in lift_pos else ca.MX(0.0) for k in range(nI)]) if nI \
        else ca.MX(0, 1)
    b0, bf = nlp._boundary_vector(x0, u0), nlp._boundary_vector(xf, uf)
    zval = ca.vertcat(I_z, b0, bf, t_start, t_start + T)
    s = ca.DM(np.arange(N) + nlp.grid_offset).T
    zin = ca.repmat(zval, 1, N) if nlp._path_needs_z else ca.MX(0, N)
    defect, xend, acc, g_int, quad = nlp._F.map(N, "serial")(XK[:, :N], X, U, V, ca.repmat(c, 1, N), A[:, :N],
                                                              A[:, 1:], s, ca.DM(float(N)), zin)
    cont = xend - XK[:, 1:]
    g_stage = ca.vec(ca.vertcat(defect, cont, acc, g_int))
    totals = ca.sum2(quad) if nI else ca.MX(0, 1)
    I = ca.vertcat(*[I_lift[lift_pos[k]] if k in lift_pos else totals[k] for k in range(nI)]) if nI \
        else ca.MX(0, 1)
    plo, phi = nlp._path_bounds
    n_def, n_cont, n_acc = int(defect.shape[0]), int(cont.shape[0]), int(acc.shape[0])
    nlp._stage_rows = int(n_def + n_cont + n_acc + d * plo.size)
    nlp._n_dyn_rows = (n_def, n_cont)
    stage_lo = np.r_[np.zeros(n_def + n_cont + n_acc), np.tile(plo, d)]
    stage_hi = np.r_[np.zeros(n_def + n_cont + n_acc), np.tile(phi, d)]
    rest, lbg, ubg = [], [np.tile(stage_lo, N)], [np.tile(stage_hi, N)]
    linked = nv and N > 1
    if linked:
        rest.append(ca.vec(V[:, 1:] - V[:, :-1]))
        lbg.append(np.zeros(nv * (N - 1)))
        ubg.append(np.zeros(nv * (N - 1)))
    nlp._n_links = nv * (N - 1) if linked else 0
    # path constraints (and control bounds) at the horizon ends that are not collocation points
    ends = [("t0", t_start, x0, u0)]
    if not nlp.periodic and not sch.ends_on_point:
        ends.append(("tf", t_start + T, xf, uf))
    if (nlp.periodic and sch.ends_on_point) or not nlp.path_at_ends:
        ends = []  # t0 ≡ tf is the last collocation point, or the old behaviour was asked for
    nlp._end_rows = []
    for label, te, xe, ue in ends:
        zarg = zval if nlp._path_needs_z else ca.DM.zeros(nlp.nz)
        _, _, ge = nlp._f_pointwise(te, xe, ue, v0, c, zarg)
        if ge.numel():
            rest.append(ge)
            lbg.append(plo)
            ubg.append(phi)
            nlp._end_rows.append((label, "path", int(ge.numel())))
        if nu:
            lo, hi = nlp._declared_bounds("control")
            fin = np.isfinite(lo) | np.isfinite(hi)
            if fin.any():
                rest.append(ue[np.flatnonzero(fin).tolist()])
                lbg.append(lo[fin])
                ubg.append(hi[fin])
                nlp._end_rows.append((label, "control", int(fin.sum())))
    pts = [cc for cc in o.constraints if cc.kind == "point"]
    pargs = [vsym, csym, *nlp._point_symbols()]
    pvals = (v0, c, I_z, b0, bf, t_start, t_start + T)
    if pts:
        rest.append(ca.Function("point_g", pargs, [ca.vertcat(*[cc.expr for cc in pts])])(*pvals))
        lbg.append(np.concatenate([cc.lower for cc in pts]))
        ubg.append(np.concatenate([cc.upper for cc in pts]))
    nlp._point_constraints = pts
    J_rest = ca.densify(ca.Function("objective_rest", pargs, [nlp._objective_rest])(*pvals))
    coeff = nlp._inline_coefficients(c)
    f_stage = ca.dot(coeff, totals[nlp.inline]) if nlp.inline else 0
    g_rest = ca.vertcat(*rest) if rest else ca.MX(0, 1)
    nlp.lbg, nlp.ubg = np.concatenate(lbg), np.concatenate(ubg)
    nlp.ng = int(nlp.lbg.size)
    nlp._n_stage_total = N * nlp._stage_rows
    J_all = J_rest + f_stage
    nlp._values = ca.Function("values", [w, c], [v0, I, b0, bf, t_start, T, J_all, quad])
    if kernels is None:
        nlp._nlp = {"x": w, "p": c, "f": J_all, "g": ca.vertcat(g_stage, g_rest)}
        nlp._nlp_options = {"expand": True}
        return
    # with kernels: the intervals from (compiled) kernels, the rest differentiated by CasADi
    R = ca.Function("rest", [w, c], [g_rest, J_rest]).expand()
    lam_r = ca.MX.sym("lam_rest", g_rest.numel())
    sig = ca.MX.sym("sigma")
    R_jac = ca.Function("rest_jac", [w, c], [ca.jacobian(g_rest, w), ca.gradient(J_rest, w)]).expand()
    R_hess = ca.Function("rest_hess", [w, c, sig, lam_r],
                         [ca.triu(ca.hessian(sig * J_rest + ca.dot(lam_r, g_rest), w)[0])]).expand()
    gs, fs = kernels.stage_eval(w, c)
    gr, jr = R(w, c)
    nlp._nlp = {"x": w, "p": c, "f": fs + jr, "g": ca.vertcat(gs, gr)}
    gs2, Js, _, _ = kernels.stage_jacobian(w, c)
    fs2, gfs = kernels.stage_gradient(w, c)
    Jr, gfr = R_jac(w, c)
    jac_g = ca.Function("nlp_jac_g", [w, c], [ca.vertcat(gs2, gr), ca.vertcat(Js, Jr)], ["x", "p"], ["g", "jac_g_x"])
    grad_f = ca.Function("nlp_grad_f", [w, c], [fs2 + jr, gfs + gfr], ["x", "p"], ["f", "grad_f_x"])
    lam_f, lam_g = ca.MX.sym("lam_f"), ca.MX.sym("lam_g", nlp.ng)
    n_st = nlp._n_stage_total
    H = kernels.stage_hessian(w, c, lam_f, lam_g[:n_st]) + R_hess(w, c, lam_f, lam_g[n_st:])
    hess = ca.Function("nlp_hess_l", [w, c, lam_f, lam_g], [ca.triu(H)], ["x", "p", "lam_f", "lam_g"],
                       ["hess_gamma_x_x"])
    # calc_lam_p=False: no sensitivities w.r.t. the parameters, which would need derivatives of the kernels
    # through CasADi's own AD (lam_p is not used by flapopt)
    nlp._nlp_options = {"jac_g": jac_g, "grad_f": grad_f, "hess_lag": hess, "calc_lam_p": False,
                         "calc_lam_x": False}
    nlp._jac_g = jac_g


def make_solver(nlp, *, warm: bool, max_iter: int | None = None, warm_options: dict | None = None):
    opts = {**nlp.options, **nlp._nlp_options}
    if max_iter is not None:
        opts["ipopt.max_iter"] = int(max_iter)
    if warm:
        opts.update(warm_options or {})
    try:
        return ca.nlpsol("nlp", "ipopt", nlp._nlp, opts)
    except RuntimeError as exc:  # an unknown Ipopt option is the caller's mistake
        if "option" in str(exc).lower():
            raise InputError(f"ipopt_options: {str(exc).splitlines()[-1]}") from exc
        raise
