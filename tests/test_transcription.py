"""Generic transcription: free final time against a closed-form optimum, quadrature order."""

import casadi as ca
import numpy as np
import pytest

from flapopt.errors import InputError
from flapopt.ocp.legacy import OCP, CollocationNLP, CollocationScheme


def _double_integrator(distance=1.0, u_max=1.0):
    t, x, u, p, c = ca.SX.sym("t"), ca.SX.sym("x", 2), ca.SX.sym("u"), ca.SX.sym("p"), ca.SX.sym("c", 0)
    I, T = ca.SX.sym("I", 1), ca.SX.sym("T")
    x0, xT = ca.SX.sym("x0", 2), ca.SX.sym("xT", 2)
    return OCP(
        nx=2, nu=1,
        dynamics=ca.Function("f", [t, x, u, p, c], [ca.vertcat(x[1], u)]),
        integrands=ca.Function("L", [t, x, u, p, c], [u * u]),
        objective=ca.Function("J", [I, p, c, T], [T + 1e-6 * I[0]]),
        constraints=ca.Function("h", [I, p, c, T], [ca.SX(0, 1)]),
        period=ca.Function("T", [p, c], [p[0]]),
        p_names=["final_time"], c_names=[], lbh=np.zeros(0), ubh=np.zeros(0),
        lbp=np.array([0.1]), ubp=np.array([10.0]),
        boundary=ca.Function("b", [x0, xT, p, c], [ca.vertcat(x0, xT - ca.DM([distance, 0.0]))]),
        lbb=np.zeros(4), ubb=np.zeros(4), lbu=np.array([-u_max]), ubu=np.array([u_max]),
    )


def test_free_final_time_bang_bang_matches_closed_form():
    # rest-to-rest over distance d with |u| <= a: T* = 2 sqrt(d / a)
    d, a = 1.0, 1.0
    nlp = CollocationNLP(_double_integrator(d, a), intervals=40, scheme=CollocationScheme(3), grid_offset=0.0)
    w0 = nlp.initial_guess([3.0])
    r = nlp.solve(w0, [])
    assert r.success
    assert r.parameters["final_time"] == pytest.approx(2.0 * np.sqrt(d / a), rel=1e-3)
    sol = nlp.unpack(r.x, [])
    assert np.abs(sol["u"]).max() <= a * (1 + 1e-6)
    # the bound is active almost everywhere (bang-bang)
    assert np.mean(np.abs(sol["u"]) > 0.99 * a) > 0.9


@pytest.mark.parametrize("family", ["radau", "legendre"])
def test_quadrature_order(family):
    f = np.cos
    exact = np.sin(2.0)
    errs = []
    for N in (4, 8):
        sch = CollocationScheme(3, family)
        _, _, B = sch.matrices()
        tau = sch.nodes
        h = 2.0 / N
        errs.append(abs(sum(h * B @ f((k + tau) * h) for k in range(N)) - exact))
    order = np.log2(errs[0] / errs[1])
    assert order > (4.5 if family == "radau" else 5.5)  # 2d−1 = 5 (Radau), 2d = 6 (Gauss)


def test_scheme_validation():
    with pytest.raises(InputError, match="family"):
        CollocationScheme(3, "chebyshev")
    with pytest.raises(InputError, match="degree"):
        CollocationScheme(0)


def test_compiled_nlp_gives_the_same_solution(tmp_path, monkeypatch):
    import shutil

    if shutil.which("cc") is None and shutil.which("gcc") is None:
        pytest.skip("no C compiler")
    monkeypatch.setenv("FLAPOPT_CACHE", str(tmp_path))
    plain = CollocationNLP(_double_integrator(), intervals=10, grid_offset=0.0)
    comp = CollocationNLP(_double_integrator(), intervals=10, grid_offset=0.0, compiled=True)
    libs = list(tmp_path.glob("nlp_*.so"))
    assert len(libs) == 1
    a = plain.solve(plain.initial_guess([3.0]), [])
    b = comp.solve(comp.initial_guess([3.0]), [])
    assert a.success and b.success
    assert b.parameters["final_time"] == pytest.approx(a.parameters["final_time"], rel=1e-10)
    # a second build of the same structure loads the cached library instead of compiling
    again = CollocationNLP(_double_integrator(), intervals=10, grid_offset=0.0, compiled=True)
    assert again._library == comp._library and len(list(tmp_path.glob("nlp_*.so"))) == 1
