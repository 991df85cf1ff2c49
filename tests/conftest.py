import numpy as np
import pytest


@pytest.fixture
def rng():
    return np.random.default_rng(20261213)


@pytest.fixture(scope="module")
def osc():
    """The periodic oscillator of ``test_ocp_layer`` on 30 intervals and its Ipopt optimum."""
    from test_ocp_layer import oscillator

    nlp = oscillator().transcribe(intervals=30)
    return nlp, nlp.solve()


@pytest.fixture
def dirs(tmp_path, monkeypatch):
    """``inputs`` for the files a case needs; the commands run in an empty ``work`` directory."""
    inputs, work = tmp_path / "inputs", tmp_path / "work"
    inputs.mkdir()
    work.mkdir()
    monkeypatch.chdir(work)
    return tmp_path, inputs


def casadi_has_call_nodes() -> bool:
    """Whether this CasADi keeps a never-inlined Function called from SX as a call node (recent versions; 3.6.5
    inlines it, so the compact design map is the inlined series there)."""
    import casadi as ca

    x, m = ca.SX.sym("x"), ca.MX.sym("m")
    f = ca.Function("f", [x], [ca.Function("g", [m], [ca.sin(m)], {"never_inline": True})(x)])
    return getattr(ca, "OP_CALL", None) in [f.instruction_id(k) for k in range(f.n_instructions())]
