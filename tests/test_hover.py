"""The hover optimum (Table 5.2), mesh convergence, re-simulation, derivatives."""

import math

import casadi as ca
import numpy as np
import pytest

from flapopt.analysis.simulate import integrate, periodic_steady_state
from flapopt.design.hover import HoverProblem, HoverSpec, summarise
from flapopt.design.hover_search import global_search


@pytest.fixture(scope="module")
def elastic():
    return HoverProblem(ipopt_options={"ipopt.max_iter": 150})


@pytest.fixture(scope="module")
def optimum(elastic):
    return global_search(elastic, starts=6, seed=0)


def _near_optimum_start(problem):
    return problem.start(roll_amplitude=math.radians(59), pitch_amplitude=math.radians(68), pitch_phase=1.6,
                         natural_frequency=2 * math.pi * 83)


def test_optimum_against_table_5_2(elastic, optimum):
    search = optimum
    assert search.best is not None and search.best.success
    s = summarise(elastic, search.best)
    assert s["success"] and s["stable"] and s["active_bounds"] == []
    # Table 5.2: α₀ 59.5°, β₀ 68.7°, φ_β 1.58 rad, γ₀ ≈ 0, ω₁ 84.6 Hz, Λ 1.32, 95 W/kg (docs/validation.md)
    assert s["roll_amplitude_deg"] == pytest.approx(59.5, abs=1.0)
    assert s["pitch_amplitude_deg"] == pytest.approx(68.7, abs=1.0)
    assert s["pitch_phase_rad"] == pytest.approx(1.58, abs=0.05)
    assert abs(s["deviation_amplitude_deg"]) < 0.5
    assert s["natural_frequency_hz"] == pytest.approx(84.6, abs=3.0)
    assert s["compliance_ratio"] > 1.3
    assert s["peak_power_per_mass_W_per_kg"] == pytest.approx(95.0, rel=0.1)
    assert s["floquet_max_abs"] < 1.0
    # the best is stable, and the search also met the stiff-wing optimum at the upper bound
    his = [o["parameters"]["natural_frequency"] / 2 / math.pi for o in search.optima]
    assert any(f > 499.0 for f in his)


def test_lift_constraint_feasible_rigid_and_elastic(elastic, optimum):
    search = optimum
    assert search.best.max_constraint_violation <= 1e-8
    rigid = HoverProblem(spec=HoverSpec(elastic=False))
    r = rigid.solve({k: search.best.variables[k] for k in rigid.variable_names})
    assert r.success and r.max_constraint_violation <= 1e-8
    s_el = summarise(elastic, search.best)
    s_rg = summarise(rigid, r)
    # the rigid optimum needs more power than the elastic one: Λ against the rigid optimum > 1
    assert s_rg["power_rms_W"] / s_el["power_rms_W"] > 1.0
    assert s_rg["lift_to_weight"] == pytest.approx(1.0, abs=1e-4)


def test_mesh_convergence_and_order():
    values = {}
    for N in (10, 20, 40, 80):
        hp = HoverProblem(intervals=N, degree=3)
        # the NLP's own convergence (at N = 10 the collocation error exceeds the time-domain re-check's 1e-3)
        r = hp.solve(_near_optimum_start(hp), recheck=False)
        assert r.success
        values[N] = np.r_[r.objective, [r.variables[k] for k in hp.variable_names if "deviation" not in k]]
    rel = np.abs(values[80] - values[40]) / np.abs(values[80])
    assert rel.max() < 1e-4
    e = [np.abs(values[N] - values[80])[0] for N in (10, 20)]
    order = math.log2(e[0] / e[1])
    # LGR degree 3: objective (a quadrature of the state) converges at high order; at least 3
    assert order > 3.0


def test_resimulation_stays_on_the_orbit_and_floquet_agree(elastic, optimum):
    best = optimum.best
    kin = elastic.kinematics_of(best)
    model = elastic.model
    wn, zeta = np.array([best.variables["natural_frequency"]]), np.array([best.parameters["damping_ratio"]])
    t_nodes, q = best.sample("q")
    _, dq = best.sample("dq")
    t0, x0, T = t_nodes[0], np.r_[q[0], dq[0]], best.T
    # independent integrator (CVODES) over 30 wingbeats from the collocated state
    t_out = t0 + T * np.arange(1, 31)
    xs = integrate(model, kin, x0, t_out, omega_n=wn, zeta=zeta, t0=t0)
    scale = np.abs(np.c_[q, dq]).max(axis=0)
    assert np.all(np.abs(xs - x0).max(axis=0) < 1e-4 * scale)
    # and inside the period it follows the collocation polynomial
    tt = t0 + np.linspace(0, T, 37)[1:]
    colloc = np.c_[best.sample("q", tt)[1], best.sample("dq", tt)[1]]
    np.testing.assert_allclose(integrate(model, kin, x0, tt, omega_n=wn, zeta=zeta, t0=t0), colloc,
                               atol=1e-4 * scale.max())
    per = periodic_steady_state(model, kin, omega_n=wn, zeta=zeta)
    assert best.floquet_max_abs == pytest.approx(per.floquet_max_abs, rel=1e-3)


def test_nlp_derivatives_match_finite_differences(elastic, rng):
    nlp = elastic.nlp.assembled.problem
    f = ca.Function("f", [nlp["x"], nlp["p"]], [nlp["f"], nlp["g"]])
    J = f.jacobian()
    c = elastic.nlp.parameter_vector()
    w = _near_optimum_start(elastic) * (1 + 0.01 * rng.standard_normal(elastic.nlp.nw))
    jac = J(w, c, *f(w, c))
    dfdw = np.asarray(jac[0].full()).ravel()
    dgdw = np.asarray(jac[2].full())
    for j in rng.choice(elastic.nlp.nw, 12, replace=False):
        h = 1e-6 * max(1.0, abs(w[j]))
        e = np.zeros_like(w)
        e[j] = h
        fp, gp = (np.asarray(v).ravel() for v in f(w + e, c))
        fm, gm = (np.asarray(v).ravel() for v in f(w - e, c))
        assert dfdw[j] == pytest.approx((fp - fm)[0] / (2 * h), rel=1e-5, abs=1e-7)
        np.testing.assert_allclose(dgdw[:, j], (gp - gm) / (2 * h), rtol=1e-5, atol=1e-6 * max(1, np.abs(dgdw).max()))


def test_multistart_is_deterministic(elastic):
    a = global_search(elastic, starts=4, seed=7)
    b = global_search(elastic, starts=4, seed=7)
    assert [x["objective"] for x in a.candidates] == [x["objective"] for x in b.candidates]
    d = global_search(elastic, starts=4, seed=8)
    assert len(d.candidates) == 4


def test_fourier_family_contains_the_harmonic_optimum(elastic, optimum):
    search = optimum
    hf = HoverProblem(spec=HoverSpec(family="fourier", n_harmonics=1))
    P = search.best.variables
    w0 = hf.start(roll_amplitude=P["roll_amplitude"], pitch_amplitude=P["pitch_amplitude"],
                  pitch_phase=P["pitch_phase"], natural_frequency=P["natural_frequency"])
    r = hf.solve(w0)
    assert r.success and r.objective <= search.best.objective * (1 + 1e-9)


def test_bad_hover_inputs_are_rejected():
    from flapopt.errors import InputError

    with pytest.raises(InputError, match="family"):
        HoverSpec(family="chebyshev")
    with pytest.raises(InputError, match="natural_frequency_bounds_hz"):
        HoverSpec(natural_frequency_bounds_hz=(0.0, 10.0))
    with pytest.raises(InputError, match="intervals"):
        HoverProblem(intervals=0)
    hp = HoverProblem(spec=HoverSpec(elastic=False), intervals=4)
    with pytest.raises(InputError, match="body_mass"):
        hp.parameters(body_mass=-1.0)
    with pytest.raises(InputError, match="frequency_hz"):
        hp.parameters(frequency_hz=0.0)
    with pytest.raises(InputError, match="damping_ratio"):
        hp.parameters(damping_ratio=-0.1)
    el = HoverProblem(intervals=4)
    with pytest.raises(InputError, match="natural_frequency"):  # 0.01 Hz is below the spec's 1 Hz bound
        el.solve(natural_frequency=2 * math.pi * 0.01)
    with pytest.raises(InputError, match="natural_frequency"):
        el.solve(natural_frequency=-2 * math.pi * 80)


def test_the_same_optimum_on_every_evaluation_path():
    """Expanded NLP (no kernels), interpreted kernels, compiled kernels: one NLP, the same optimum and
    Floquet verdict from the same start (docs/performance.md)."""
    start = {"roll_amplitude": math.radians(62), "pitch_amplitude": math.radians(66), "pitch_phase": 1.7,
             "natural_frequency": 2 * math.pi * 90}
    sols = {}
    for mode in ("expanded", "interpreted", "compiled"):
        hp = HoverProblem(kernels=mode, intervals=20)
        sols[mode] = (hp, hp.solve(hp.start(**start)))
    ref = sols["expanded"][1]
    assert ref.success
    for mode, (_, s) in sols.items():
        assert s.success and s.stable == ref.stable, mode
        assert s.objective == pytest.approx(ref.objective, rel=1e-8), mode
        assert s.floquet_max_abs == pytest.approx(ref.floquet_max_abs, rel=1e-8), mode
        for k, v in ref.variables.items():
            assert s.variables[k] == pytest.approx(v, rel=1e-6, abs=1e-9), (mode, k)
    assert sols["compiled"][0].nlp.mode in ("compiled", "interpreted")  # interpreted only without a C compiler


def test_an_impossible_hover_is_not_reported_as_a_success():
    # 10 × the body mass cannot hover within a 180° stroke: without the stroke bound the "optimum" is a 360° stroke
    hp = HoverProblem(intervals=20)
    sol = hp.solve(hp.start(roll_amplitude=math.radians(85), pitch_amplitude=math.radians(60),
                            natural_frequency=2 * math.pi * 80), parameters={"body_mass": 10 * 1.648e-3})
    assert not sol.success and sol.reasons
    if sol.converged:  # an optimum can only sit on the stroke bound
        assert any(a["name"] == "roll_amplitude" for a in sol.active_bounds)
    assert abs(sol.variables["roll_amplitude"]) <= math.pi / 2 * (1 + 1e-8)
