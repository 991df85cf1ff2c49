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
