"""The Floquet-stability constraint of the OCP layer (flapopt.ocp.floquet, OCP.constrain_floquet).

Checked against independent computations: the monodromy of the rows against scipy's integration of
the variational equations, the conditions against numpy's eigenvalues, the rows' Jacobian and
Hessian against finite differences, and the constrained optimum of a passive-pitch hover against
the CVODES re-check's own multipliers.
"""

from __future__ import annotations

import math

import casadi as ca
import numpy as np
import pytest
from scipy.integrate import solve_ivp

from flapopt.errors import InputError
from flapopt.ocp import OCP
from flapopt.ocp.floquet import stability_conditions

DAMPING, PUMP = 0.05, 0.4  # 1/s, 1/s²: x'' + c x' + (a + b cos t) x = cos t


def mathieu(margin=None, intervals=40, kernels=None):
    """A forced damped Mathieu oscillator whose stiffness a is pulled into the first instability tongue
    (a ≈ 1/4): the unconstrained optimum is Floquet-unstable. No physics: a test problem."""
    o = OCP("mathieu")
    o.set_horizon(2 * math.pi)
    a = o.variable("a", bounds=(0.0, 2.0), guess=0.3)
    x, v = o.state("x"), o.state("v")
    o.set_der(x, v)
    o.set_der(v, -DAMPING * v - (a + PUMP * ca.cos(o.t)) * x + ca.cos(o.t))
    o.minimize((a - 0.25) ** 2 + 1e-3 * o.integral(x**2))
    o.periodic()
    if margin is not None:
        o.constrain_floquet(margin=margin)
    return o.transcribe(intervals, 3, kernels=kernels)


def variational_monodromy(a: float) -> np.ndarray:
    """Φ of y' = [[0, 1], [−(a + b cos t), −c]] y over [0, 2π] by scipy (DOP853, rtol 1e-12)."""
    def rhs(t, y):
        Y = y.reshape(2, 2)
        A = np.array([[0.0, 1.0], [-(a + PUMP * math.cos(t)), -DAMPING]])
        return (A @ Y).ravel()
    r = solve_ivp(rhs, (0.0, 2 * math.pi), np.eye(2).ravel(), method="DOP853", rtol=1e-12, atol=1e-14)
    assert r.success
    return r.y[:, -1].reshape(2, 2)


@pytest.fixture(scope="module")
def constrained():
    nlp = mathieu(0.05)
    return nlp, nlp.solve()


def test_conditions_are_exact_for_the_spectral_radius():
    """All rows > 0 iff every eigenvalue of A lies in the open unit disc, for random A of n = 1 … 6
    with spectral radii spread around 1 (numpy's eigenvalues decide)."""
    rng = np.random.default_rng(1)
    for n in range(1, 7):
        S = ca.SX.sym("A", n, n)
        g, _ = stability_conditions(S)
        f = ca.Function("g", [S], [g])
        wrong, inside = [], 0
        for _ in range(300):
            A = rng.standard_normal((n, n))
            A *= rng.uniform(0.5, 1.5) / np.abs(np.linalg.eigvals(A)).max()
            rho = np.abs(np.linalg.eigvals(A)).max()
            ok = bool(np.all(np.asarray(f(A)).ravel() > 0))
            if ok != (rho < 1):
                wrong.append(rho)
            inside += rho < 1
        assert not wrong, (n, wrong)
        assert 50 < inside < 250  # both sides sampled


def test_rows_monodromy_is_the_variational_equations_and_the_post_solve_one(constrained):
    nlp, sol = constrained
    Phi = nlp.floquet_rows.monodromy(sol.w, sol.c)
    assert Phi == pytest.approx(nlp.monodromy(sol.w, sol.c), abs=1e-12)  # the post-solve analysis
    ref = variational_monodromy(sol.variables["a"])
    assert np.abs(Phi - ref).max() < 1e-7  # Radau d = 3, N = 40: the collocation's own error


def test_rows_derivatives_match_finite_differences():
    nlp = mathieu(0.05, intervals=12)
    fr = nlp.floquet_rows
    w, c, lam = ca.MX.sym("w", nlp.nw), ca.MX.sym("c", nlp.nc), ca.MX.sym("lam", fr.size)
    f = ca.Function("f", [w, c, lam], list(fr.expressions(w, c, lam)))
    rng = np.random.default_rng(0)
    w0 = nlp.solve().w + 1e-2 * rng.standard_normal(nlp.nw)
    c0, l0 = nlp.parameter_vector(), rng.standard_normal(fr.size)
    _, J, H = (np.asarray(ca.DM(x)) for x in f(w0, c0, l0))
    H = H + np.triu(H, 1).T
    eps, Jfd, Hfd = 1e-6, np.zeros_like(J), np.zeros_like(H)
    for i in range(nlp.nw):
        e = np.zeros(nlp.nw)
        e[i] = eps
        gp, Jp, _ = f(w0 + e, c0, l0)
        gm, Jm, _ = f(w0 - e, c0, l0)
        Jfd[:, i] = np.asarray(gp - gm).ravel() / (2 * eps)
        Hfd[:, i] = l0 @ np.asarray(ca.DM(Jp - Jm)) / (2 * eps)
    assert np.abs(J).max() > 0.1 and np.abs(H).max() > 0.1
    assert np.abs(J - Jfd).max() < 1e-7 * np.abs(J).max()
    assert np.abs(H - Hfd).max() < 1e-7 * np.abs(H).max()


def test_unconstrained_optimum_is_unstable_and_the_constrained_one_sits_on_the_margin(constrained):
    free = mathieu().solve()
    assert free.converged and free.floquet_max_abs > 2.0
    assert np.abs(np.linalg.eigvals(variational_monodromy(free.variables["a"]))).max() > 2.0
    nlp, sol = constrained
    assert sol.converged and sol.stable
    assert sol.floquet_max_abs == pytest.approx(0.95, abs=1e-6)  # active
    assert sol.objective > free.objective
    # the multipliers of the integrated variational equations at the optimum's stiffness
    assert np.abs(np.linalg.eigvals(variational_monodromy(sol.variables["a"]))).max() == pytest.approx(0.95, abs=1e-6)
    # the rows are appended after the layout's; the expanded NLP (CasADi's own derivatives) agrees
    assert nlp.ng == mathieu().ng + nlp.floquet_rows.size == nlp.layout.rows.ng + nlp.floquet_rows.size
    ex = mathieu(0.05, kernels="expanded").solve()
    assert ex.converged and ex.variables["a"] == pytest.approx(sol.variables["a"], rel=1e-8)


def test_refusals():
    o = OCP("not periodic")
    o.set_horizon(1.0)
    x = o.state("x", start=0.0)
    o.set_der(x, -x)
    o.constrain_floquet(margin=0.1)
    with pytest.raises(InputError, match="periodic"):
        o.transcribe(4)
    for bad in (-0.1, 1.0, float("nan"), True):
        with pytest.raises(InputError, match="margin"):
            OCP("m").constrain_floquet(margin=bad)
    with pytest.raises(InputError, match="fatrop"):
        mathieu(0.05, intervals=4).solve(solver="fatrop")


def test_passive_pitch_on_the_mid_chord_axis_is_stable_when_asked_and_the_time_domain_agrees():
    """The rigid mid-chord passive-pitch optimum is Floquet-unstable (|μ| ≈ 30); with the constraint the
    optimum lies on it (|μ| = 0.95), lifts the weight and CVODES shooting finds the same multipliers."""
    from flapopt.design.passive_pitch import PassivePitchProblem, PassivePitchSpec

    free = PassivePitchProblem(spec=PassivePitchSpec(elastic=False, stability_margin=None))
    start = {"roll_amplitude": math.radians(60), "pitch_amplitude": math.radians(65), "pitch_phase": 1.6}
    f = free.solve(free.start(**start), recheck=False)
    assert f.converged and f.floquet_max_abs > 10
    pp = PassivePitchProblem(spec=PassivePitchSpec(elastic=False, stability_margin=0.05))
    sol = pp.solve(pp.start(**start))
    assert sol.success, sol.reasons
    assert sol.floquet_max_abs == pytest.approx(0.95, abs=1e-6)  # on the constraint
    rows = slice(pp.nlp.layout.rows.ng, pp.nlp.ng)  # the Floquet rows, after the layout's
    assert np.abs(sol.lam_g[rows]).max() > 1e-6  # ... with a multiplier: active, not just touching
    td = sol.checks["time_domain"]
    assert td["floquet_max_abs"] <= 1.0 and td["floquet_max_abs"] == pytest.approx(0.95, abs=1e-3)
    assert sol.summary["lift_to_weight"] == pytest.approx(1.0, abs=1e-8)
    assert sol.checks["resimulation"]["passed"]
    assert sol.summary["power_rms_W"] > free.power_rms_nlp(f)  # stability costs power here
