"""The layout of the collocation NLP (flapopt.ocp.layout): its positions are the NLP's own rows and columns
(checked against g evaluated at a random w, each block recomputed here from the scheme), every column and
every row is covered exactly once, and nothing outside its own module writes the attributes of a Collocation
or a Solution (an AST walk over flapopt/)."""

from __future__ import annotations

import ast
import dataclasses
import json
import math
import pathlib

import casadi as ca
import numpy as np
import pytest
from test_ocp_layer import oscillator, path_at_t0_problem

from flapopt.errors import InputError
from flapopt.ocp import OCP, Collocation, Solution, sweep
from flapopt.ocp.stagewise import available

ROOT = pathlib.Path(__file__).resolve().parents[1]
WRITERS = {"Collocation": "flapopt/ocp/transcription.py", "Solution": "flapopt/ocp/solution.py"}
RETIRED = {"_F", "_stage_rows", "_end_rows", "_values", "_n_links", "_n_dyn_rows", "_n_stage_total",
           "_point_constraints", "_path_bounds", "_path", "_nlp", "_nlp_options", "_jac_g", "_f_pointwise",
           "_jac_interval", "_objective_rest", "_inline_coefficients", "_path_needs_z", "nz"}
"""Attributes assembly used to set on a Collocation: none may come back from another module."""
OWNER_NAMES = {"Collocation": {"nlp", "collocation"}, "Solution": {"sol", "solution"}}
"""Variable names that stand for the class in this code base: any attribute written through them counts."""
ALLOWED: set[tuple[str, str]] = set()
"""(module, "base.attr") writes of other objects that merely share an attribute name with a Collocation or
a Solution; add one here, with the reason in a comment, if a test failure is such a case."""


def double_integrator(family="radau"):
    ocp = OCP("mt")
    T = ocp.free_time(guess=3.0, bounds=(0.1, 20.0))
    x = ocp.state("x", start=1.0, end=0.0, guess=lambda t: 1 - t / 3)
    v = ocp.state("v", start=1.0, end=0.0, guess=lambda t: 1 - t / 3)
    u = ocp.control("u", bounds=(-1, 1))
    ocp.set_der(x, v)
    ocp.set_der(v, u)
    ocp.minimize(T)
    return ocp


def vector_problem():
    """Vector symbols, two variables, a path constraint on an integral (expanded NLP), a Mayer term."""
    ocp = OCP("vector")
    ocp.set_horizon(2.0)
    q = ocp.state("q", 2, guess=0.1, start=[0.0, 0.0], scale=[1.0, 2.0])
    u = ocp.control("u", 2, bounds=(-2, 2))
    p = ocp.variable("p", bounds=(0, 5), guess=1.0)
    r = ocp.variable("r", 3, bounds=(-1, 1), guess=0.2)
    ocp.set_der(q, u - p * q + ca.sum1(r))
    Q = ocp.integral(ca.sumsqr(q), name="Q")
    E = ocp.integral(ca.sumsqr(u), name="E")
    ocp.subject_to(q[0] - 0.1 * Q <= 0.8, name="qQ")
    ocp.subject_to(ocp.at_tf(q[1]) == 0.5, name="q1_end")
    ocp.minimize(E + (p - 1) ** 2 + ocp.at_tf(q[0]) ** 2 + ca.sumsqr(r))
    return ocp


CASES = {
    "oscillator": (oscillator, {"grid_offset": 0.3}),
    "oscillator_gauss": (oscillator, {"family": "legendre", "degree": 2}),
    "path_t0": (path_at_t0_problem, {}),
    "min_time_gauss": (lambda: double_integrator(), {"family": "legendre"}),
    "min_time": (double_integrator, {"kernels": "expanded"}),
    "vector": (vector_problem, {}),
}


@pytest.fixture(scope="module", params=list(CASES))
def case(request):
    build, kw = CASES[request.param]
    nlp = build().transcribe(intervals=7, **kw)
    rng = np.random.default_rng(3)
    w = rng.normal(size=nlp.nw)
    c = nlp.parameter_vector()
    P = nlp.assembled.problem
    g = np.asarray(ca.Function("g", [P["x"], P["p"]], [P["g"]])(w, c)).ravel()
    return nlp, w, c, g


# -- columns --------------------------------------------------------------------------------------
def test_every_column_is_used_exactly_once(case):
    nlp, *_ = case
    C = nlp.layout.columns
    xk = C.xk[:, :nlp.N] if nlp.periodic else C.xk
    used = np.concatenate([xk.ravel(), C.v.ravel(), C.a.ravel(), C.X.ravel(), C.U.ravel()])
    assert np.array_equal(np.sort(used), np.arange(nlp.nw))
    if nlp.periodic:
        assert np.array_equal(C.xk[:, nlp.N], C.xk[:, 0])
    # the decision vector is ordered stage by stage: every column of stage k precedes stage k + 1
    for k in range(nlp.N - 1):
        here = np.concatenate([C.at(b, k) for b in ("xk", "v", "a", "X", "U")])
        nxt = np.concatenate([C.at(b, k + 1) for b in ("xk", "v", "a", "X", "U")])
        assert here.max() < nxt.min()


def test_the_kernels_and_the_stagewise_form_take_the_layouts_interval_order(case):
    nlp, *_ = case
    C = nlp.layout.columns
    gather = C.interval_columns()
    sl = C.interval_slices()
    for k in range(nlp.N):
        assert np.array_equal(gather[sl["xk"], k], C.xk[:, k]) and np.array_equal(gather[sl["xk1"], k], C.xk[:, k + 1])
        assert np.array_equal(gather[sl["a1"], k], C.a[:, k + 1]) and np.array_equal(gather[sl["v"], k], C.v[:, k])
        d = nlp.scheme.degree
        assert np.array_equal(gather[sl["X"], k], C.X[:, k * d:(k + 1) * d].ravel(order="F"))
    if nlp.kernels is not None:
        assert np.array_equal(nlp.kernels.gather, gather)
        if nlp.nx and available():
            sf = nlp.stagewise()
            assert np.array_equal(sf.zmap[sf.gather], gather)  # the same variables, in the form's own vector


# -- rows -----------------------------------------------------------------------------------------
def test_row_blocks_partition_g(case):
    nlp, _, _, g = case
    R = nlp.layout.rows
    assert R.ng == nlp.ng == g.size == nlp.lbg.size
    rows = np.concatenate([r for _, r in R.blocks()])
    assert np.array_equal(np.sort(rows), np.arange(nlp.ng)) and rows.size == nlp.ng


def _Z(nlp, w, k):
    """(nx, d + 1) scaled states of interval k: x_k and the collocation points."""
    C, d = nlp.layout.columns, nlp.scheme.degree
    return np.c_[w[C.xk[:, k]], w[C.X[:, k * d:(k + 1) * d]]]


def test_continuity_rows_are_x_end_minus_the_next_node(case):
    nlp, w, _, g = case
    rows = nlp.layout.rows.rows("continuity")
    assert rows.shape == (nlp.nx, nlp.N)
    for k in range(nlp.N):
        x_end = _Z(nlp, w, k) @ nlp.scheme.D
        np.testing.assert_allclose(g[rows[:, k]], x_end - w[nlp.layout.columns.xk[:, k + 1]], rtol=1e-13, atol=1e-13)


def test_links_equal_the_difference_of_successive_static_copies(case):
    nlp, w, _, g = case
    R, C = nlp.layout.rows, nlp.layout.columns
    assert R.rows("links").shape == (nlp.nv, nlp.N - 1)
    np.testing.assert_array_equal(g[R.rows("links")], w[C.v[:, 1:]] - w[C.v[:, :-1]])


def test_end_rows_are_the_controls_extrapolated_to_the_ends(case):
    nlp, w, _, g = case
    L, sch, d = nlp.layout, nlp.scheme, nlp.scheme.degree
    U = w[L.columns.U] * L.us[:, None]
    at = {"t0": U[:, :d] @ sch.control_at_start, "tf": U[:, -d:] @ sch.control_basis(1.0)[0]}
    o = nlp.ocp
    lower = np.concatenate([o.declared(n).lower for n in o.names("control")]) if nlp.nu else np.zeros(0)
    for e in L.rows.ends:
        if e.kind == "control":
            np.testing.assert_allclose(g[e.rows], at[e.label][list(e.entries)], rtol=1e-13, atol=1e-13)
            np.testing.assert_array_equal(nlp.lbg[e.rows], lower[list(e.entries)])
    if nlp.ocp.name == "mt":
        expected = [("t0", "control"), ("tf", "control")] if not sch.ends_on_point else [("t0", "control")]
        assert [(e.label, e.kind) for e in L.rows.ends] == expected


def test_oscillator_accumulators_and_point_rows():
    # the lifted integral ∫ x sin t dt: accumulator rows (a_{k+1} − a_k − ∫_k / I_s) N, the point row from a_N I_s
    nlp = oscillator().transcribe(intervals=6, grid_offset=0.3)
    rng = np.random.default_rng(0)
    w, c = rng.normal(size=nlp.nw), nlp.parameter_vector()
    P = nlp.assembled.problem
    g = np.asarray(ca.Function("g", [P["x"], P["p"]], [P["g"]])(w, c)).ravel()
    L, sch, N = nlp.layout, nlp.scheme, nlp.N
    h = 2 * math.pi / N
    C, R = L.columns, L.rows
    j = [i.name for i in nlp.ocp.integrals].index("first_harmonic")
    a = L.lifted.index(j)
    for k in range(N):
        t = (k + L.grid_offset + sch.points) * h
        x = _Z(nlp, w, k)[0, 1:] * L.xs[0]
        quad = h * np.sum(sch.weights * x * np.sin(t))
        expected = (w[C.a[a, k + 1]] - w[C.a[a, k]] - quad / L.Is[a]) * N
        assert g[R.rows("accumulators")[a, k]] == pytest.approx(expected, rel=1e-12, abs=1e-12)
    (point,) = R.points
    # I == π A with A a parameter: the row is I − π A, bounded to [0, 0]
    assert g[point.rows][0] == pytest.approx(w[C.a[a, N]] * L.Is[a] - math.pi * 0.5, rel=1e-13)
    assert nlp.lbg[point.rows][0] == nlp.ubg[point.rows][0] == 0.0


def test_path_rows_and_their_names():
    nlp = path_at_t0_problem().transcribe(intervals=5, degree=3)
    rng = np.random.default_rng(1)
    w = rng.normal(size=nlp.nw)
    P = nlp.assembled.problem
    g = np.asarray(ca.Function("g", [P["x"], P["p"]], [P["g"]])(w, nlp.parameter_vector())).ravel()
    L = nlp.layout
    rows = L.rows.rows("path")  # the constraint is u <= 1: its rows are u at the collocation points
    np.testing.assert_allclose(g[rows], w[L.columns.U].reshape(L.nu * nlp.scheme.degree, nlp.N, order="F")
                               * L.us[0], rtol=1e-13)
    np.testing.assert_array_equal(nlp.ubg[rows], 1.0)
    assert {L.rows.label(r) for r in rows.ravel()} == {("u <= 1", "path")}
    (end,) = L.rows.ends
    assert (end.label, end.kind) == ("t0", "path") and L.rows.label(end.start) == ("u <= 1 at t0", "path")
    assert g[end.rows][0] == pytest.approx(w[L.columns.U[0, :3]] @ nlp.scheme.control_at_start)
    assert L.rows.label(L.rows.rows("defects")[0, 0]) is None


def test_defect_and_point_rows_of_a_vector_problem():
    nlp = vector_problem().transcribe(intervals=4, degree=2)
    assert nlp.mode == "expanded"  # the path constraint refers to an integral
    L = nlp.layout
    assert L.names.labels("variable") == ("p", "r[0]", "r[1]", "r[2]")
    assert L.names.offsets("variable")["r"] == slice(1, 4) and L.names.owners("variable")[2] == "r"
    assert L.rows.path_names == ("qQ",) and [p.name for p in L.rows.points] == ["q(t0)", "q1_end"]
    rng = np.random.default_rng(2)
    w = rng.normal(size=nlp.nw)
    c = nlp.parameter_vector()
    P = nlp.assembled.problem
    g = np.asarray(ca.Function("g", [P["x"], P["p"]], [P["g"]])(w, c)).ravel()
    # defects, recomputed: N (Σ_r C_rj Z_r − h f(X_j, U_j) / x_s), f = u − p q + Σ r
    sch, N, d, h = nlp.scheme, nlp.N, nlp.scheme.degree, 2.0 / nlp.N
    rows = L.rows.rows("defects")
    for k in range(N):
        v = w[L.columns.v[:, k]] * L.vs  # interval k sees its own copy of the statics
        Z = _Z(nlp, w, k)
        U = w[L.columns.U[:, k * d:(k + 1) * d]] * L.us[:, None]
        for jj in range(1, d + 1):
            f = U[:, jj - 1] - v[0] * Z[:, jj] * L.xs + v[1:].sum()
            expected = N * (Z @ sch.C[:, jj] - h * f / L.xs)
            np.testing.assert_allclose(g[rows[(jj - 1) * 2:jj * 2, k]], expected, rtol=1e-12, atol=1e-12)
    # the end condition q1(tf) = 0.5 is a point row: x_N's second entry, physical
    assert g[L.rows.point("q1_end").rows][0] == pytest.approx(w[L.columns.xk[1, N]] * L.xs[1], rel=1e-13)


# -- the assembled NLP ----------------------------------------------------------------------------
def test_the_assembled_nlp_is_one_frozen_object_with_named_values():
    nlp = oscillator().transcribe(intervals=6)
    with pytest.raises(dataclasses.FrozenInstanceError):
        nlp.assembled.lbg = None
    with pytest.raises(dataclasses.FrozenInstanceError):
        nlp.layout.N = 3
    with pytest.raises(ValueError):
        nlp.layout.columns.xk[0, 0] = 1  # read-only index arrays
    with pytest.raises(TypeError):
        nlp.assembled.problem["g"] = None
    sol = nlp.solve()
    pv = nlp.assembled.values(sol.w, sol.c)
    assert pv._fields == ("v", "I", "b0", "bf", "t0", "T", "f", "quad")
    assert pv.f == pytest.approx(sol.objective, rel=1e-12) and pv.T == pytest.approx(2 * math.pi)
    assert pv.quad.shape == (nlp.nI, nlp.N)
    assert {k: float(pv.I[i]) for i, k in enumerate(i.name for i in nlp.ocp.integrals)} == sol.integrals
    for name in RETIRED:
        assert not hasattr(nlp, name), name


# -- names --------------------------------------------------------------------------------------------
@pytest.mark.parametrize("declare", [
    lambda o: o.output("x", o.declared("x").symbol),  # an output named like a state
    lambda o: o.output("I", o.declared("x").symbol),  # ... like an integral
    lambda o: o.integral(o.declared("x").symbol, name="y"),  # an integral named like an output
    lambda o: o.integral(o.declared("x").symbol, name="I"),  # ... like an integral
    lambda o: o.variable("y"),  # a variable named like an output
    lambda o: o.state("I"),  # a state named like an integral
])
def test_one_name_check_for_every_declaration(declare):
    o = OCP("names")
    x = o.state("x")
    o.integral(x**2, name="I")
    o.output("y", 2 * x)
    with pytest.raises(InputError, match="already declared"):
        declare(o)


@pytest.mark.parametrize("declare", [lambda o: o.state("t"), lambda o: o.output("T", o.t),
                                     lambda o: o.integral(o.t, name="T"), lambda o: o.control("T"),
                                     lambda o: o.output("a b", o.t), lambda o: o.integral(o.t, name="1x")])
def test_reserved_and_non_identifier_names_are_refused_for_every_kind(declare):
    with pytest.raises(InputError, match="reserved|identifier"):
        declare(OCP("names"))


def test_a_static_variable_may_be_the_horizon_T():
    o = OCP("names")
    o.free_time(guess=1.0)
    assert o.resolve("T")[0] == "variable"


# -- Solution: a record with every field real -----------------------------------------------------
def test_sweep_value_is_a_field_of_the_record():
    nlp = oscillator().transcribe(intervals=8)
    sol = nlp.solve()
    assert sol.sweep_value is None
    (s,) = sweep(nlp, "amplitude", [0.6], start=sol)
    assert s.sweep_value == 0.6
    d = json.loads(s.to_json())
    assert d["sweep_value"] == 0.6
    assert Solution.from_dict(d).sweep_value == 0.6 and Solution.from_dict(d, nlp).sweep_value == 0.6
    fields = {f.name for f in dataclasses.fields(Solution)}
    assert {"sweep_value", "summary", "c", "trajectories"} <= fields


# -- nobody else writes a Collocation's or a Solution's attributes --------------------------------------------
def _attribute_sets() -> dict[str, set[str]]:
    nlp = oscillator().transcribe(intervals=4, kernels="interpreted")
    props = lambda cls: {n for n, v in vars(cls).items() if isinstance(v, property)}  # noqa: E731
    return {"Collocation": set(vars(nlp)) | props(Collocation) | RETIRED,
            "Solution": {f.name for f in dataclasses.fields(Solution)} | props(Solution)}


def _writes(tree: ast.AST):
    """(line, base expression, attribute) of every attribute written, deleted or set by setattr-like calls."""
    for node in ast.walk(tree):
        targets = []
        if isinstance(node, ast.Assign):
            targets = node.targets
        elif isinstance(node, (ast.AugAssign, ast.AnnAssign)):
            targets = [node.target]
        elif isinstance(node, ast.Delete):
            targets = node.targets
        for t in targets:
            for a in ast.walk(t):
                if isinstance(a, ast.Attribute) and isinstance(a.ctx, (ast.Store, ast.Del)):
                    yield a.lineno, a.value, a.attr
                if isinstance(a, ast.Subscript) and isinstance(a.ctx, ast.Store) and \
                        isinstance(a.value, ast.Attribute) and a.value.attr == "__dict__":
                    yield a.lineno, a.value.value, None
        if isinstance(node, ast.Call) and node.args:
            f = node.func
            name = f.id if isinstance(f, ast.Name) else f.attr if isinstance(f, ast.Attribute) else ""
            if name in ("setattr", "delattr", "__setattr__", "__delattr__"):
                obj, key = node.args[0], node.args[1] if len(node.args) > 1 else None
                yield node.lineno, obj, key.value if isinstance(key, ast.Constant) else None


def violations(source: str, module: str, sets: dict[str, set[str]]) -> list[str]:
    out = []
    for line, base, attr in _writes(ast.parse(source)):
        if isinstance(base, ast.Name) and base.id == "self":
            continue  # an object's own attributes
        text = ast.unparse(base)
        last = base.attr if isinstance(base, ast.Attribute) else base.id if isinstance(base, ast.Name) else ""
        for cls, names in sets.items():
            if module == WRITERS[cls] or (module, f"{text}.{attr}") in ALLOWED:
                continue
            if attr is None or attr in names or last in OWNER_NAMES[cls]:
                out.append(f"{module}:{line}: {text}.{attr or '<computed>'} may be a {cls} attribute: only "
                           f"{WRITERS[cls]} writes those (add a method there)")
    return out


def test_the_ast_check_sees_the_ways_of_writing_an_attribute():
    sets = {"Collocation": {"_stage_rows", "layout"}, "Solution": {"sweep_value", "status"}}
    bad = ["nlp._stage_rows = 3", "self.nlp.anything = 1", "x.layout = 2", "setattr(nlp, 'x', 1)",
           "object.__setattr__(problem.nlp, 'layout', 1)", "sol.sweep_value = 1.0", "first.status = 'x'",
           "res.sweep_value += 1", "nlp.__dict__['cache'] = 1", "a, sol.status = 1, 2", "del nlp.layout"]
    for src in bad:
        assert violations(src, "flapopt/design/x.py", sets), src
    for src in ["self.status = 1", "self.layout = 2", "row['status'] = 1", "sol.summary['x'] = 1",
                "object.__setattr__(self, 'layout', 1)", "summary.failed = 3"]:
        assert not violations(src, "flapopt/design/x.py", sets), src
    assert not violations("nlp.layout = 1", "flapopt/ocp/transcription.py", {"Collocation": {"layout"}})


def test_no_module_writes_a_collocations_or_a_solutions_attributes():
    sets = _attribute_sets()
    found = []
    for path in sorted((ROOT / "flapopt").rglob("*.py")):
        module = path.relative_to(ROOT).as_posix()
        found += violations(path.read_text(encoding="utf-8"), module, sets)
    assert not found, "\n".join(found)
