"""fatrop on the stage-wise form of the collocation NLP (flapopt.ocp.stagewise): the same rows, the
same optimum as Ipopt, multipliers that are the Collocation NLP's own."""

import casadi as ca
import numpy as np
import pytest
from test_ocp_layer import oscillator, path_at_t0_problem

from flapopt.errors import InputError
from flapopt.ocp.stagewise import available

pytestmark = pytest.mark.skipif(not available(), reason="this CasADi build has no fatrop plugin")


def kkt_residual(nlp, sol) -> float:
    """‖∇f + Jᵀλ_g + λ_x‖∞ of the Collocation NLP at a solution (Ipopt's own derivative functions)."""
    solver = nlp._solvers[(False, None)]
    grad = np.asarray(solver.get_function("nlp_grad_f")(sol.w, sol.c)[1]).ravel()
    J = solver.get_function("nlp_jac_g")(sol.w, sol.c)[1]
    return float(np.abs(grad + np.asarray(ca.mtimes(J.T, sol.lam_g)).ravel() + sol.lam_x).max())


def test_lifted_rows_are_the_collocation_rows(osc):
    nlp, _ = osc
    sf = nlp.stagewise()
    rng = np.random.default_rng(0)
    w = rng.normal(size=nlp.nw)
    c = nlp.parameter_vector(None)
    g = np.asarray(sf._g_orig(w, c)).ravel()
    gz = np.asarray(ca.Function("g", [sf.problem["x"], sf.problem["p"]], [sf.problem["g"]])(sf.lift(w), c)).ravel()
    n_st = nlp.N * nlp.kernels.ngl
    # interval rows: the same equations, continuity with its sign flipped and accumulators divided by N
    np.testing.assert_allclose(gz[sf.kernel_row] * sf.div_rows[:, None], g[:n_st].reshape(-1, nlp.N, order="F"),
                               rtol=1e-12, atol=1e-12)
    # statics links and the point constraint
    links = g[nlp.layout.rows.rows("links")]
    np.testing.assert_allclose(gz[sf.link_rows[:, :-1]], links, rtol=1e-12, atol=1e-12)
    point = {kind: row for kind, _, _, row in sf.rest_specs}["point"]
    assert gz[point] == pytest.approx(g[-1], rel=1e-12)
    # the objective is the same function
    f = nlp.assembled.values(w, c).f
    fz = float(ca.Function("f", [sf.problem["x"], sf.problem["p"]], [sf.problem["f"]])(sf.lift(w), c))
    assert fz == pytest.approx(f, rel=1e-12)
    # fatrop's structure: gap-closing rows have the coefficient exactly +1 on s_{k+1}
    J = ca.Function("J", [sf.problem["x"], sf.problem["p"]], [ca.jacobian(sf.problem["g"], sf.problem["x"])])
    Jz = np.asarray(ca.DM(J(sf.lift(w), c)).full())
    for k in range(nlp.N):
        rows = sf.kernel_row[nlp.nx * nlp.scheme.degree:nlp.nx * nlp.scheme.degree + nlp.nx, k]
        cols = sf.st[k + 1]["xk"]
        assert np.array_equal(Jz[np.ix_(rows, cols)], np.eye(nlp.nx))


def test_fatrop_reaches_ipopts_optimum_with_the_collocation_multipliers(osc):
    nlp, ref = osc
    sol = nlp.solve(solver="fatrop")
    assert sol.converged and sol.stats["solver"] == "fatrop"
    assert sol.objective == pytest.approx(ref.objective, rel=1e-8)
    assert sol.variables["k"] == pytest.approx(ref.variables["k"], rel=1e-6)
    assert sol.stable == ref.stable and sol.floquet_max_abs == pytest.approx(ref.floquet_max_abs, rel=1e-6)
    # the multipliers mapped back satisfy the Collocation NLP's own stationarity condition ...
    assert kkt_residual(nlp, sol) < 1e-7
    np.testing.assert_allclose(sol.lam_g, ref.lam_g, rtol=1e-5, atol=1e-6 * np.abs(ref.lam_g).max())
    # ... so Ipopt, warm-started from them, is already at the optimum
    again = nlp.solve(warm=sol)
    assert again.converged and again.iterations <= 2
    assert again.objective == pytest.approx(ref.objective, rel=1e-10)


def test_fatrop_with_rows_at_the_horizon_start():
    ocp = path_at_t0_problem()
    nlp = ocp.transcribe(intervals=8, degree=3)
    ref, sol = nlp.solve(), nlp.solve(solver="fatrop")
    assert sol.converged and sol.objective == pytest.approx(ref.objective, rel=1e-8)
    t, u = sol.sample("u")
    assert t[0] == 0.0 and u[0] <= 1.0 + 1e-7
    assert any(a["name"] == "u <= 1 at t0" for a in sol.active_bounds)
    assert kkt_residual(nlp, sol) < 1e-7


def test_fatrop_on_interpreted_kernels():
    # no compiler needed: the interval kernel stays SX and CasADi differentiates it
    nlp = oscillator().transcribe(intervals=12, kernels="interpreted")
    ref, sol = nlp.solve(), nlp.solve(solver="fatrop")
    assert sol.converged and sol.objective == pytest.approx(ref.objective, rel=1e-8)


def test_fatrop_fixed_variable_and_failed_solve_are_results(osc):
    nlp, ref = osc
    # fixed statics are not given to fatrop (it stalls there on some CPUs): Ipopt solves them, and says so
    fixed = nlp.solve(solver="fatrop", fix={"k": 1.5})
    assert fixed.converged and fixed.variables["k"] == pytest.approx(1.5, abs=1e-12)
    assert fixed.objective == pytest.approx(nlp.solve(fix={"k": 1.5}).objective, rel=1e-8)
    assert "k" in fixed.stats["fatrop_skipped"] and fixed.stats.get("solver") != "fatrop"
    short = nlp.solve(solver="fatrop", max_iter=1, guess={"k": 9.0})
    assert not short.converged and short.status.startswith("fatrop:")


def test_solver_choice_is_checked():
    nlp = oscillator().transcribe(intervals=6)
    with pytest.raises(InputError, match="solver must be one of ipopt, fatrop"):
        nlp.solve(solver="snopt")
    expanded = oscillator().transcribe(intervals=6, kernels="expanded")
    with pytest.raises(InputError, match="kernels="):
        expanded.solve(solver="fatrop")


def test_hover_optimum_is_the_same_with_fatrop():
    from flapopt.design.hover import HoverProblem

    hp = HoverProblem()
    # near the best optimum (from far away the two solvers' iterates may settle in different local optima)
    w0 = hp.start(roll_amplitude=np.radians(59), pitch_amplitude=np.radians(68), pitch_phase=1.6,
                  natural_frequency=2 * np.pi * 83)
    ref = hp.solve(w0)
    sol = hp.solve(w0, solver="fatrop")
    assert ref.success and sol.success
    assert sol.objective == pytest.approx(ref.objective, rel=1e-8)
    assert sol.stable == ref.stable
    assert sol.summary["power_rms_W"] == pytest.approx(ref.summary["power_rms_W"], rel=1e-8)
    assert kkt_residual(hp.nlp, sol) < 1e-6


def test_compiled_library_functions_are_casadis_derivatives(osc):
    # the hand-assembled Jacobian, gradient and Hessian of the compiled library against CasADi's AD of the
    # same stage-wise NLP (an independent computation of every derivative fatrop uses)
    nlp, _ = osc
    sf = nlp.stagewise()
    assert sf.library is not None  # compiled kernels: fatrop runs on the compiled library
    rng = np.random.default_rng(1)
    z, c = rng.normal(size=sf.nz), nlp.parameter_vector(None)
    lam_f, lam_g = 0.7, rng.normal(size=sf.ng)
    P = sf.problem
    L = lam_f * P["f"] + ca.dot(lam_g, P["g"])
    ref = ca.Function("ref", [P["x"], P["p"]], [ca.jacobian(P["g"], P["x"]), ca.gradient(P["f"], P["x"]),
                                                 ca.hessian(L, P["x"])[0], ca.gradient(L, P["x"])])
    J, gf, H, gl = (np.asarray(ca.DM(v).full()) for v in ref(z, c))
    lib = {name: ca.external(name, sf.library) for name in ("nlp_jac_g", "nlp_grad_f", "nlp_hess_l")}
    np.testing.assert_allclose(ca.DM(lib["nlp_jac_g"](z, c)[1]).full(), J, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(np.asarray(lib["nlp_grad_f"](z, c)).ravel(), gf.ravel(), rtol=1e-12, atol=1e-12)
    gl2, H2 = lib["nlp_hess_l"](z, c, lam_f, lam_g)
    np.testing.assert_allclose(ca.DM(H2).full(), H, rtol=1e-10, atol=1e-10)
    np.testing.assert_allclose(np.asarray(gl2).ravel(), gl.ravel(), rtol=1e-10, atol=1e-10)


def test_global_search_finds_the_same_best_with_either_solver():
    from flapopt.design.hover import HoverProblem
    from flapopt.design.hover_search import global_search

    hp = HoverProblem()
    a = global_search(hp, starts=6, seed=0, solver="fatrop")  # opt-in: the ω₁-free solves on fatrop
    b = global_search(hp, starts=6, seed=0)  # default ("auto"): Ipopt, the same answer on every machine
    assert a.best.objective == pytest.approx(b.best.objective, rel=1e-8)
    assert a.best.stable and b.best.stable
    on_fatrop = [c["result"] for c in a.candidates if c["result"].stats.get("solver") == "fatrop"]
    assert on_fatrop and all(r.stats["verified_by"] == "ipopt" for r in on_fatrop)
    assert not any(c["result"].stats.get("solver") == "fatrop" for c in b.candidates)


def test_hover_batch_factory_runs_cold_cases_on_fatrop():
    import importlib.util
    import pathlib

    path = pathlib.Path(__file__).resolve().parents[1] / "problems" / "hover_power.py"
    spec = importlib.util.spec_from_file_location("hover_power_script", path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    with pytest.raises(InputError, match="solver must be one of ipopt, fatrop"):
        mod.build_problem(solver="knitro")
    fat, ipo = mod.build_problem(solver="fatrop"), mod.build_problem()
    a, b = (p.solve({}, start=1, seed=3) for p in (fat, ipo))  # ω₁ free: on fatrop, verified by Ipopt
    assert a.converged and a.stats.get("solver") == "fatrop" and a.stats["verified_by"] == "ipopt"
    assert b.converged and b.stats.get("solver") is None
    # from one start the two solvers may reach different local optima; what fatrop returns is an optimum of the
    # same NLP: stationary (Ipopt's own derivative functions), and Ipopt started at it stays there
    assert kkt_residual(ipo.problem.nlp, a) < 1e-6
    assert ipo.problem.nlp.solve(guess=a.w, parameters=a.parameters).objective == pytest.approx(a.objective, rel=1e-8)
    fixed = fat.solve({"natural_frequency_hz": 90.0}, start=1, seed=3)  # a fixed ω₁ is Ipopt's
    assert fixed.converged and "natural_frequency" in fixed.stats["fatrop_skipped"]
    warm = fat.solve({"natural_frequency_hz": 95.0}, start=1, seed=3, warm_start=a)  # warm steps stay on Ipopt
    assert warm.converged and warm.stats.get("solver") is None
