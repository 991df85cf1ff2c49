"""The problem layer: declaration by name, solutions by name, solve many, warm starts, continuation."""

import json
import math
import shutil

import casadi as ca
import numpy as np
import pytest

from flapopt.errors import InputError
from flapopt.ocp import OCP, Solution, continuation, epsilon_constraint, sweep


def _require_compiler():
    if shutil.which("cc") is None and shutil.which("gcc") is None:
        pytest.skip("no C compiler on this machine")


def oscillator(zeta=0.05, amplitude=0.5):
    ocp = OCP("oscillator")
    A = ocp.parameter("amplitude", value=amplitude, unit="m", bounds=(0.0, 10.0))
    ocp.set_horizon(2 * math.pi)
    k = ocp.variable("k", bounds=(0.1, 10.0), guess=2.0)
    x, v = ocp.state("x", unit="m"), ocp.state("v", unit="m/s")
    u = ocp.control("u", unit="N")
    ocp.set_der(x, v)
    ocp.set_der(v, u - 2 * zeta * v - k * x)
    ocp.subject_to(ocp.integral(x * ca.sin(ocp.t), name="first_harmonic") == math.pi * A)
    ocp.minimize(ocp.integral(u**2, name="effort"))
    ocp.output("energy", 0.5 * v**2 + 0.5 * k * x**2, unit="J")
    ocp.periodic()
    return ocp


def test_values_samples_and_integrals_by_name(osc):
    nlp, sol = osc
    assert sol.success and sol.converged and sol.stable and sol.status == "Solve_Succeeded"
    assert sol.value("k") == pytest.approx(1.0, rel=1e-5) and sol.variables == {"k": sol.value("k")}
    assert sol.parameters == {"amplitude": 0.5} and sol.value("T") == pytest.approx(2 * math.pi)
    assert sol.integral("first_harmonic") == pytest.approx(math.pi * 0.5, rel=1e-9)
    assert sol.value("effort") == sol.integrals["effort"] == pytest.approx(sol.objective, rel=1e-12)
    t, x = sol.sample("x")
    np.testing.assert_allclose(x, 0.5 * np.sin(t), atol=1e-4)  # x = A sin t at resonance
    t2, x2 = sol.sample("x", np.linspace(0, 4 * math.pi, 50))  # periodic: wrapped
    np.testing.assert_allclose(x2, 0.5 * np.sin(t2), atol=1e-4)
    _, u = sol.sample("u")
    np.testing.assert_allclose(u, 2 * 0.05 * 0.5 * np.cos(t), atol=1e-4)
    # any expression, and the control at t₀
    o = nlp.ocp
    _, e = sol.sample("energy")
    _, e2 = sol.sample(0.5 * o.declared("v").symbol ** 2 + 0.5 * o.declared("k").symbol * o.declared("x").symbol ** 2)
    np.testing.assert_allclose(e, e2, rtol=1e-12)
    assert sol.value(o.at_t0(o.declared("u").symbol)) == pytest.approx(u[0], rel=1e-9)
    assert sol.integral(o.declared("u").symbol ** 2) == pytest.approx(sol.objective, rel=1e-12)
    with pytest.raises(InputError, match="trajectory"):
        sol.value("x")
    with pytest.raises(InputError, match="point expression"):
        sol.value(o.declared("x").symbol)


def test_json_round_trip_detached_and_reattached(osc):
    nlp, sol = osc
    text = sol.to_json()
    d = json.loads(text)
    assert d["success"] and d["stable"] and d["variables"]["k"] == sol.value("k")
    assert d["floquet_max_abs"] == pytest.approx(math.exp(-2 * math.pi * 0.05), rel=1e-6)
    loose = Solution.from_dict(d)
    assert loose.value("k") == sol.value("k") and loose.success and loose.stable
    t, x = loose.sample("x")
    np.testing.assert_allclose(x, sol.sample("x")[1])
    with pytest.raises(InputError):
        loose.sample("x", np.array([0.1]))
    again = Solution.from_dict(d, nlp)
    np.testing.assert_allclose(again.sample("x", np.array([0.3]))[1], sol.sample("x", np.array([0.3]))[1])
    warm = nlp.solve(warm=again)
    assert warm.converged and warm.iterations <= 3


def test_warm_start_reproduces_the_cold_optimum_in_at_most_3_iterations(osc):
    nlp, sol = osc
    again = nlp.solve(warm=sol)
    assert again.converged and again.iterations <= 3
    assert again.objective == pytest.approx(sol.objective, rel=1e-8)


def test_parameters_are_set_per_solve_without_rebuilding_and_range_checked(osc):
    nlp, sol = osc
    b = nlp.solve(parameters={"amplitude": 1.0}, warm=sol)
    assert b.success and b.objective == pytest.approx(4 * sol.objective, rel=1e-6)  # J ∝ A²
    with pytest.raises(InputError, match="amplitude.*outside its allowed range"):
        nlp.solve(parameters={"amplitude": 20.0})
    with pytest.raises(InputError, match="unknown parameter"):
        nlp.solve(parameters={"mass": 1.0})
    with pytest.raises(InputError, match="finite"):
        nlp.solve(parameters={"amplitude": float("nan")})


def test_fix_bounds_active_bounds_and_warnings(osc):
    nlp, sol = osc
    off = nlp.solve(fix={"k": 2.0}, warm=sol)
    assert off.success and off.value("k") == 2.0 and off.objective > sol.objective
    assert off.active_bounds == []  # a fixed variable is a setting, not a finding
    capped = nlp.solve(bounds={"k": (0.1, 0.8)}, warm=sol)
    # Ipopt relaxes bounds by 1e-8 relative (bound_relax_factor): on the bound means within that
    assert capped.success and capped.value("k") == pytest.approx(0.8, rel=2e-8)
    assert [(a["name"], a["side"]) for a in capped.active_bounds] == [("k", "upper")]
    assert any("active bounds" in w for w in capped.warnings)
    with pytest.raises(InputError, match="fix= takes static variables"):
        nlp.solve(fix={"x": 1.0})
    with pytest.raises(InputError, match="fixed parameter"):
        nlp.solve(bounds={"amplitude": (0, 1)})


@pytest.mark.parametrize("mode", ["expanded", "interpreted", "compiled"])
def test_floquet_multipliers_in_every_kernel_mode(mode):
    sol = oscillator(zeta=0.05).transcribe(intervals=30, kernels=mode).solve()
    assert sol.stable and sol.floquet_max_abs == pytest.approx(math.exp(-2 * math.pi * 0.05), rel=1e-5)


def test_unstable_orbit_is_not_a_success():
    # negative damping: the periodic orbit exists (forced) but no simulation would settle on it
    nlp = oscillator(zeta=-0.05).transcribe(intervals=30)
    sol = nlp.solve()
    assert sol.converged and not sol.stable and not sol.success
    assert sol.floquet_max_abs == pytest.approx(math.exp(2 * math.pi * 0.05), rel=1e-5)
    assert any("unstable" in r for r in sol.reasons)


def test_failed_solve_is_a_solution_with_a_status():
    ocp = OCP("infeasible")
    ocp.set_horizon(1.0)
    x = ocp.state("x", start=0.0, end=10.0)
    u = ocp.control("u", bounds=(-1, 1))
    ocp.set_der(x, u)
    sol = ocp.transcribe(intervals=5, ipopt_options={"ipopt.max_iter": 50}).solve()
    assert not sol.converged and not sol.success and sol.status != "Solve_Succeeded"
    assert sol.reasons and sol.reasons[0].startswith("solver:")
    json.loads(sol.to_json())  # still serialisable


def test_feasibility_problem_and_constant_objective():
    ocp = OCP("feasibility")
    ocp.set_horizon(2.0)
    x = ocp.state("x", start=1.0)
    ocp.set_der(x, -x)
    sol = ocp.transcribe(intervals=10).solve()
    assert sol.success and sol.objective == 0.0
    t, xs = sol.sample("x")
    err_nodes = np.abs(xs / np.exp(-t) - 1).max()
    t, xs = sol.sample("x", "intervals")
    err_ends = np.abs(xs / np.exp(-t) - 1).max()
    # Radau IIA: stage order d = 3 inside the intervals, superconvergent order 2d − 1 = 5 at their ends
    assert err_nodes < 1e-5 and err_ends < 2e-7 and err_ends < err_nodes / 10
    ocp.minimize(3.0)
    assert ocp.transcribe(intervals=10).solve().objective == 3.0


def path_at_t0_problem():
    """u ≤ 1 as a path constraint; the unconstrained optimum u = 1.5 − 50 t exceeds it only on [0, 0.01),
    before the first collocation point (t = 0.019 at N = 8, d = 3)."""
    ocp = OCP("path at t0")
    ocp.set_horizon(1.0)
    x = ocp.state("x", start=0.0)
    u = ocp.control("u")
    ocp.set_der(x, u)
    ocp.subject_to(u <= 1.0, name="u <= 1")
    ocp.minimize(0.5 * ocp.integral((u - (1.5 - 50 * ocp.t)) ** 2))
    return ocp


def test_path_constraints_hold_at_t0_too():
    ocp = path_at_t0_problem()
    sol = ocp.transcribe(intervals=8, degree=3).solve()
    t, uu = sol.sample("u")
    assert t[0] == 0.0 and uu[0] <= 1.0 + 1e-7
    assert any(a["name"] == "u <= 1 at t0" for a in sol.active_bounds)
    old = ocp.transcribe(intervals=8, degree=3, path_at_ends=False).solve()
    assert old.sample("u")[1][0] == pytest.approx(1.5, rel=1e-6)  # only the collocation points constrained


def test_declaration_errors_name_what_is_wrong():
    ocp = OCP("bad")
    x = ocp.state("x")
    with pytest.raises(InputError, match="already declared"):
        ocp.state("x")
    with pytest.raises(InputError, match="identifier"):
        ocp.variable("1x")
    with pytest.raises(InputError, match="lower <= upper"):
        ocp.variable("p", bounds=(1, 0))
    with pytest.raises(InputError, match="scale"):
        ocp.variable("q", scale=0.0)
    with pytest.raises(InputError, match="default value"):
        ocp.parameter("c", value=None)
    with pytest.raises(InputError, match="outside its allowed range"):
        ocp.parameter("m", value=-1.0, bounds=(0, None))
    with pytest.raises(InputError, match="comparison"):
        ocp.subject_to(x + 1)
    with pytest.raises(InputError, match="at no particular time"):
        ocp.minimize(x**2)
    with pytest.raises(InputError, match="no derivative"):
        ocp.transcribe(intervals=4)
    ocp.set_der(x, -x)
    with pytest.raises(InputError, match="no horizon"):
        ocp.transcribe(intervals=4)
    ocp.set_horizon(1.0)
    with pytest.raises(InputError, match="grid_offset is for periodic"):
        ocp.transcribe(intervals=4, grid_offset=0.3)
    with pytest.raises(InputError, match="intervals"):
        ocp.transcribe(intervals=0)
    with pytest.raises(InputError, match="horizon T must be finite"):
        ocp.set_horizon(-1.0)


def test_continuation_follows_a_branch_and_refines_failed_steps():
    calls = []

    def step(v, warm):
        calls.append((v, None if warm is None else warm["v"]))
        ok = warm is None or abs(v - warm["v"]) <= 1.0  # steps longer than 1 fail
        return {"v": v, "success": ok}

    rows = continuation(step, [0, 1, 2, 4, -1], anchor=1, refine=2)
    assert [v for v, _ in rows] == [-1, 0, 1, 2, 4]
    assert all(r["success"] for _, r in rows)
    assert (4.0, 3.0) in calls  # 2 → 4 failed, bisected through 3


def test_sweep_and_epsilon_constraint_on_the_layer(osc):
    nlp, sol = osc
    sols = sweep(nlp, "k", [0.9, 1.0, 1.1, 1.2], start=sol)
    assert [s.sweep_value for s in sols] == [0.9, 1.0, 1.1, 1.2]
    objs = [s.objective for s in sols]
    assert objs[1] < objs[0] and objs[1] < objs[2] < objs[3]
    front = epsilon_constraint(nlp, "k", [1.5, 0.9, 0.7], start=sol, sense="upper")
    assert [s.sweep_value for s in front] == [1.5, 0.9, 0.7]
    assert front[0].objective == pytest.approx(sol.objective, rel=1e-8)
    assert front[1].objective < front[2].objective
    assert front[2].value("k") == pytest.approx(0.7, rel=2e-8)
    amps = sweep(nlp, "amplitude", [0.25, 0.5, 1.0], start=sol)
    for s in amps:  # J ∝ A²
        assert s.objective == pytest.approx(sol.objective * (s.sweep_value / 0.5) ** 2, rel=1e-6)


def test_guess_from_a_solution_on_another_grid(osc):
    nlp, sol = osc
    fine = oscillator().transcribe(intervals=60)
    a = fine.solve(guess=sol)  # sampled by name onto the finer grid
    assert a.success and a.objective == pytest.approx(fine.solve().objective, rel=1e-8)


@pytest.mark.parametrize("family", ["radau", "legendre"])
def test_every_kernel_mode_gives_the_same_solution(tmp_path, monkeypatch, family):
    _require_compiler()
    monkeypatch.setenv("FLAPOPT_CACHE", str(tmp_path))
    ocp = OCP("double integrator")
    T = ocp.free_time(guess=3.0, bounds=(0.1, 10.0))
    x, v = ocp.state("x", start=0.0, end=1.0), ocp.state("v", start=0.0, end=0.0)
    u = ocp.control("u", bounds=(-1.0, 1.0))
    ocp.set_der(x, v)
    ocp.set_der(v, u)
    ocp.subject_to(v <= 0.8, name="speed limit")
    ocp.minimize(T + 1e-3 * ocp.integral(u**2))
    sols = {m: ocp.transcribe(intervals=10, family=family, kernels=m).solve() for m in ("expanded", "interpreted",
                                                                                         "compiled")}
    assert len(list((tmp_path / "kernels").glob("kernels_*.so"))) == 1
    for m, s in sols.items():
        assert s.success, m
        assert s.objective == pytest.approx(sols["expanded"].objective, rel=1e-10), m
        assert s.value("T") == pytest.approx(sols["expanded"].value("T"), rel=1e-9)
        np.testing.assert_allclose(s.w, sols["expanded"].w, rtol=1e-7, atol=1e-9)  # the same NLP, the same path
    # the library is cached by structure, and serves every grid size of the problem
    again = ocp.transcribe(intervals=25, family=family, kernels="compiled")
    assert len(list((tmp_path / "kernels").glob("kernels_*.so"))) == 1
    assert again.kernels.library == sols["compiled"].nlp.kernels.library
    assert again.solve().success


def test_expanded_jacobian_and_hessian_rows_and_columns_stay_local_to_an_interval():
    # the structure behind the linear build of the expanded NLP: no row or column of jac_g or hess_l
    # grows with N (a shared static would be a dense column, a summed integral constraint a dense row)
    def widest(N):
        nlp = oscillator().transcribe(intervals=N, kernels="expanded")
        P = nlp.assembled.problem
        f = ca.Function("g", [P["x"], P["p"]], [P["g"]]).expand()
        Jg = f.sparsity_jac(0, 0)
        lag = ca.Function("L", [P["x"], P["p"]], [P["f"] + ca.dot(ca.MX.ones(nlp.ng), P["g"])]).expand()
        w = ca.SX.sym("w", nlp.nw)
        H = ca.hessian(lag(w, ca.SX.sym("c", nlp.nc)), w)[0].sparsity()
        rows = np.bincount(Jg.row(), minlength=Jg.size1()).max()
        cols = np.diff(np.asarray(Jg.colind())).max()
        hcols = np.diff(np.asarray(H.colind())).max()
        return rows, cols, hcols

    assert widest(10) == widest(40)


def test_kernels_do_not_depend_on_the_grid():
    # with kernels nothing is differentiated per grid: the interval kernels are the same for every N
    a, b = (oscillator().transcribe(intervals=N, kernels="interpreted") for N in (10, 40))
    assert a.kernels.key() == b.kernels.key()
    assert a.nw == oscillator().transcribe(intervals=10, kernels="expanded").nw  # one NLP in every mode


def test_compiled_falls_back_cleanly_without_a_compiler(tmp_path, monkeypatch):
    from flapopt.errors import CompilerUnavailable

    monkeypatch.setenv("FLAPOPT_CACHE", str(tmp_path))
    monkeypatch.setenv("PATH", str(tmp_path))  # no cc, no gcc
    monkeypatch.setenv("CC", "no-such-compiler")
    ocp = oscillator()
    with pytest.warns(RuntimeWarning, match="C compiler"):
        nlp = ocp.transcribe(intervals=10, kernels="compiled")
    assert nlp.mode == "interpreted" and "fallback" in nlp.compile_note
    assert nlp.solve().success
    with pytest.raises(CompilerUnavailable):
        ocp.transcribe(intervals=10, kernels="required")


def test_set_up_functions_unoptimised_give_the_same_bits(tmp_path, monkeypatch):
    """The evaluation kernel's Jacobian (called once per solve) is compiled at -O0 beside the -O1 kernels: at random
    points it returns the same bits as the same function compiled at -O1, and as the interpreted kernel."""
    import casadi as ca

    from flapopt.ocp.kernels import compile_library

    _require_compiler()
    monkeypatch.setenv("FLAPOPT_CACHE", str(tmp_path))
    ker = oscillator().transcribe(intervals=10, kernels="interpreted").kernels
    jac = ker.K_eval.jacobian()
    split = ca.external(jac.name(), compile_library([ker.K_eval], "split", setup=[jac]))
    whole = ca.external(jac.name(), compile_library([ker.K_eval, jac], "whole"))
    rng = np.random.default_rng(3)
    for _ in range(5):
        args = [rng.standard_normal(jac.sparsity_in(i).shape) for i in range(jac.n_in())]
        for a, b, c in zip(split(*args), whole(*args), jac(*args), strict=True):
            assert np.array_equal(np.asarray(a), np.asarray(b)) and np.array_equal(np.asarray(a), np.asarray(c))


def test_a_failing_compiler_is_a_clear_error(tmp_path, monkeypatch):
    from flapopt.errors import CompilerUnavailable

    if shutil.which("false") is None:
        pytest.skip("no `false` on this machine")
    monkeypatch.setenv("FLAPOPT_CACHE", str(tmp_path))
    monkeypatch.setenv("CC", "false")
    with pytest.raises(CompilerUnavailable, match="the C compiler failed"):
        oscillator().transcribe(intervals=10, kernels="required")


def test_consistent_states_of_a_non_periodic_problem_keep_the_start_state():
    """x' = −x + u from x₀ = 1 under a given control: the projected states satisfy the collocated dynamics
    (linear: one Newton step), the start state is the guess's own, and the exact solution is matched."""
    ocp = OCP("decay")
    ocp.set_horizon(1.0)
    x = ocp.state("x", start=1.0, guess=0.3)
    u = ocp.control("u", guess=0.5)
    ocp.set_der(x, -x + u)
    ocp.minimize(ocp.integral(u**2))
    nlp = ocp.transcribe(intervals=12)
    c = nlp.parameter_vector()
    w0 = nlp.initial_guess()
    w0[nlp.idx["xk"][0, 0]] = 1.0
    w = nlp.consistent_states(w0, c, iterations=1)
    g, _ = nlp.jacobian_function()(w, c)
    assert np.abs(np.asarray(g).ravel()[nlp._dynamics_rows()]).max() < 1e-12
    assert w[nlp.idx["xk"][0, 0]] == 1.0
    t_end = nlp.node_times(1.0)[0][-1]
    assert w[nlp.idx["xk"][0, -1]] == pytest.approx(0.5 + 0.5 * math.exp(-t_end), rel=1e-6)


def test_lifted_constants_give_the_same_bits_and_one_library_serves_problems_differing_in_numbers(tmp_path,
                                                                                                  monkeypatch):
    """Compiled kernels take their numeric constants as an input (kernels.lift_constants): the lifted kernels give the
    same bits as the originals, problems that differ only in numbers share one library (the key hashes operations,
    not values), and the compiled solves are those of the interpreted kernels, bit for bit."""
    from flapopt.ocp.kernels import lift_constants

    _require_compiler()
    monkeypatch.setenv("FLAPOPT_CACHE", str(tmp_path))
    interpreted = {z: oscillator(zeta=z).transcribe(intervals=10, kernels="interpreted") for z in (0.05, 0.07, 0.0)}
    keys = {z: nlp.kernels.key() for z, nlp in interpreted.items()}
    assert keys[0.05] == keys[0.07] != keys[0.0]  # ζ = 0 removes the damping term: other operations
    rng = np.random.default_rng(5)
    for name, f in interpreted[0.07].kernels.sx.items():
        lifted, values = lift_constants(f)
        assert lifted.n_in() == f.n_in() + 1 and values.numel() > 0, name
        for _ in range(3):
            args = [rng.standard_normal(f.sparsity_in(i).shape) for i in range(f.n_in())]
            for a, b in zip(f.call(args), lifted.call([*args, values]), strict=True):
                assert np.array_equal(np.asarray(a), np.asarray(b)), name
    for z in (0.05, 0.07):
        compiled = oscillator(zeta=z).transcribe(intervals=10, kernels="compiled")
        assert compiled.mode == "compiled"
        a, b = compiled.solve(), interpreted[z].solve()
        assert a.success and a.objective == b.objective and np.array_equal(a.w, b.w)
    assert len(list((tmp_path / "kernels").glob("kernels_*.so"))) == 1


def test_a_second_build_reads_the_structure_index_instead_of_lifting(tmp_path, monkeypatch):
    """The structure key and constants of compiled kernels are kept in the cache's index by a hash of the kernels with
    their numbers: a second build of the same problem neither lifts (a Python pass over every instruction) nor
    compiles, and solves to the same bits; a damaged index entry is rebuilt."""
    from flapopt.ocp import kernels

    _require_compiler()
    monkeypatch.setenv("FLAPOPT_CACHE", str(tmp_path))
    first = oscillator().transcribe(intervals=10, kernels="compiled")
    index = list((tmp_path / "kernels").glob("structure_*.json"))
    assert len(index) == 1
    real = kernels.lift_constants

    def refuse(f):
        raise AssertionError("lifted again")

    monkeypatch.setattr(kernels, "lift_constants", refuse)
    second = oscillator().transcribe(intervals=10, kernels="compiled")
    assert second.kernels.library == first.kernels.library
    a, b = first.solve(), second.solve()
    assert a.success and a.objective == b.objective and np.array_equal(a.w, b.w)
    data = json.loads(index[0].read_text())
    data["constants"]["flapopt_kernel_hess"] = data["constants"]["flapopt_kernel_hess"][:-1]
    index[0].write_text(json.dumps(data))
    with pytest.raises(AssertionError, match="lifted again"):
        oscillator().transcribe(intervals=10, kernels="compiled")
    monkeypatch.setattr(kernels, "lift_constants", real)
    third = oscillator().transcribe(intervals=10, kernels="compiled")
    assert third.solve().objective == a.objective


def test_lifting_a_function_with_call_nodes_keeps_its_constants():
    """An SX function that calls another function (a call node, as the design map's polynomial is) is not walked:
    its constants input is empty and it returns the original's values."""
    from conftest import casadi_has_call_nodes

    from flapopt.ocp.kernels import lift_constants

    if not casadi_has_call_nodes():
        pytest.skip("this CasADi inlines never-inlined Functions called from SX (no call nodes)")
    x, m = ca.SX.sym("x", 2), ca.MX.sym("m", 2)
    inner = ca.Function("inner", [m], [ca.sin(m) * 3.0], {"never_inline": True})
    f = ca.Function("f", [x], [inner(x) * 2.5 + 1.5])
    lifted, values = lift_constants(f)
    assert values.numel() == 0 and lifted.n_in() == 2
    x0 = np.array([0.3, 0.4])
    assert np.array_equal(np.asarray(lifted(x0, values)), np.asarray(f(x0)))
