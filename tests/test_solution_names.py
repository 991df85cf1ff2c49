"""One name resolver (OCP.resolve) behind Solution.value / sample / integral / rms: unknown names are
InputErrors naming the known ones; sampling functions are cached by name on the NLP that owns them."""

from __future__ import annotations

import math

import numpy as np
import pytest

from flapopt.errors import InputError


def test_unknown_names_are_input_errors_listing_the_known(osc):
    nlp, sol = osc
    for call in (sol.integral, sol.sample, sol.value, sol.rms):
        with pytest.raises(InputError, match="'nope' is not a .*known: .*k"):
            call("nope")
    with pytest.raises(InputError, match="integral over the horizon"):
        sol.sample("effort")


def test_resolve_knows_every_kind(osc):
    nlp, _ = osc
    o = nlp.ocp
    kinds = {nm: o.resolve(nm)[0] for nm in ("x", "u", "k", "amplitude", "energy", "effort", "T", "t")}
    assert kinds == {"x": "state", "u": "control", "k": "variable", "amplitude": "parameter", "energy": "output",
                     "effort": "integral", "T": "horizon", "t": "time"}


def test_rms_is_the_quadrature_of_the_square_and_sampling_is_cached_by_name(osc):
    nlp, sol = osc
    # x = A sin t at resonance: RMS = A / sqrt(2)
    assert sol.rms("x") == pytest.approx(0.5 / math.sqrt(2), rel=1e-5)
    assert sol.rms("u") ** 2 * sol.T == pytest.approx(sol.integral("effort"), rel=1e-9)
    sol.sample("energy")
    first = nlp.sampler("energy", None, 1 + nlp.N * nlp.scheme.degree)
    sol.sample("energy")
    assert nlp.sampler("energy", None, 1 + nlp.N * nlp.scheme.degree) is first
    t, e = sol.sample("energy")
    assert np.ptp(e) < 1e-3 * e.mean()  # x = A sin t, v = A cos t, k = 1: ½v² + ½kx² = ½A² throughout
