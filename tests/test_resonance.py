"""Natural frequencies from the cycle-averaged linearisation (flapopt.analysis.resonance)."""

from __future__ import annotations

import math

import casadi as ca
import numpy as np
import pytest

from flapopt.analysis.resonance import averaged_jacobian, oscillatory_modes
from flapopt.errors import InputError


def test_two_mass_chain_with_parametric_stiffness_and_forcing_has_the_averaged_frequencies():
    """m ẍ₁ = −k₁(t) x₁ − k₂ (x₁ − x₂) − c ẋ₁ + F cos ωt, m ẍ₂ = −k₂ (x₂ − x₁): the averaged system has
    k₁ → k̄₁ (the cos ωt modulation averages out, the forcing does not enter ∂f/∂x); its modes are the
    eigenvalues of the 2×2 mass-spring problem, computed independently by a generalised eigenproblem."""
    m, k1, k2, c, eps, om = 2e-3, 40.0, 15.0, 1e-3, 0.3, 2 * math.pi * 25
    t, x = ca.SX.sym("t"), ca.SX.sym("x", 4)
    k1t = k1 * (1 + eps * ca.cos(om * t))
    f = ca.Function("f", [t, x], [ca.vertcat(x[2], x[3],
                                             (-k1t * x[0] - k2 * (x[0] - x[1]) - c * x[2] + 0.1 * ca.cos(om * t)) / m,
                                             -k2 * (x[1] - x[0]) / m)])
    T = 2 * math.pi / om
    times = np.linspace(0, T, 64, endpoint=False)
    orbit = 1e-3 * np.stack([np.cos(om * times), np.sin(om * times), 0 * times, 0 * times], axis=1)
    A = averaged_jacobian(f, times, orbit)
    modes = oscillatory_modes(A, ["x1", "x2", "v1", "v2"])
    K = np.array([[k1 + k2, -k2], [-k2, k2]])
    w2 = np.sort(np.linalg.eigvalsh(K / m))
    # light damping: |λ| = ω_n exactly for the undamped part only when c = 0; compare with c = 0 too
    assert len(modes) == 2
    f0 = f  # undamped copy
    g = ca.Function("g", [t, x], [ca.vertcat(*[f0(t, x)[i] + (c * x[2] / m if i == 2 else 0) for i in range(4)])])
    undamped = oscillatory_modes(averaged_jacobian(g, times, orbit), ["x1", "x2", "v1", "v2"])
    assert [u["natural_frequency_hz"] for u in undamped] == pytest.approx(np.sqrt(w2) / 2 / math.pi, rel=1e-12)
    assert all(abs(u["damping_ratio"]) < 1e-12 for u in undamped)
    assert all(mm["damping_ratio"] > 0 for mm in modes)
    assert modes[1]["dominant_state"] in ("x1", "v1")  # the stiff mode moves mass 1 most


def test_bad_input_is_rejected():
    t, x = ca.SX.sym("t"), ca.SX.sym("x", 2)
    f = ca.Function("f", [t, x], [ca.vertcat(x[1], -x[0])])
    with pytest.raises(InputError, match="states"):
        averaged_jacobian(f, np.linspace(0, 1, 16), np.zeros((16, 3)))
    with pytest.raises(InputError, match="at least 8"):
        averaged_jacobian(f, np.linspace(0, 1, 4), np.zeros((4, 2)))
    with pytest.raises(InputError, match="square"):
        oscillatory_modes(np.zeros((2, 3)), ["a", "b"])
