"""A failing CVODES integration is one line (flapopt.analysis.cvodes): its C-level messages are captured,
the failure is a ComputeError naming CVODES's flag, and nothing reaches the process's stderr."""

from __future__ import annotations

import subprocess
import sys

import casadi as ca
import numpy as np
import pytest

from flapopt.analysis.periodic import integrate, periodic_orbit
from flapopt.errors import ComputeError


def _blow_up():
    t, x = ca.SX.sym("t"), ca.SX.sym("x")
    return ca.Function("f", [t, x], [x**2])  # x' = x², x(0) = 1: x = 1/(1 − t) leaves at t = 1


def test_a_diverging_integration_is_one_compute_error():
    with pytest.raises(ComputeError, match="CVODES CV_TOO_MUCH_WORK") as info:
        integrate(_blow_up(), [1.0], 0.0, [2.0])
    assert "\n" not in str(info.value) and "solver messages" in str(info.value)


def test_a_successful_integration_is_unchanged():
    t, x = ca.SX.sym("t"), ca.SX.sym("x")
    decay = ca.Function("f", [t, x], [-x])
    xs = integrate(decay, [1.0], 0.0, [0.5, 1.0])
    np.testing.assert_allclose(xs.ravel(), np.exp([-0.5, -1.0]), rtol=1e-8)
    orbit = periodic_orbit(ca.Function("g", [t, x], [-x + ca.sin(t)]), [0.0], 0.0, 2 * np.pi)
    assert orbit.floquet_max_abs == pytest.approx(np.exp(-2 * np.pi), rel=1e-6)


def test_nothing_of_cvodes_reaches_stderr():
    code = ("import casadi as ca\nfrom flapopt.analysis.periodic import integrate\n"
            "t, x = ca.SX.sym('t'), ca.SX.sym('x')\n"
            "try:\n    integrate(ca.Function('f', [t, x], [x**2]), [1.0], 0.0, [2.0])\n"
            "except Exception as e:\n    print(type(e).__name__)\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert out.stdout.strip() == "ComputeError"
    assert out.stderr == ""
