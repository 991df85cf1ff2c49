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
