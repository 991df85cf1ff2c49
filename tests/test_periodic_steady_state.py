"""The periodic steady state of the linear modal wing (``analysis.simulate.periodic_steady_state``): its monodromy
and particular solution come from the variational system; checked against two independent computations — CasADi's
forward sensitivities of the state integration, and superposition of plain reltol-1e-13 integrations of the state
(Φ e_j = x(T; e_j) − x(T; 0), the equations being linear) — and against the definition (one period from x(0)
returns to x(0))."""

import casadi as ca
import numpy as np
import pytest

from flapopt.analysis import cvodes
from flapopt.analysis.simulate import integrate, modal_ode, periodic_steady_state
from flapopt.studies import ch3_stage


@pytest.fixture(scope="module")
def stage_case():
    pred = ch3_stage.StagePredictor(mesh_size=6e-3)
    case = ch3_stage.StageCase("roll_pitch", roll=45 * ch3_stage.DEG, pitch=20 * ch3_stage.DEG)
    return pred.model(case.offset), case.kinematics()


def _sensitivities(model, kin, tol):
    """Φ and x_p(T) by CasADi's derivative of the state integrator (the pre-2026-12-20 computation)."""
    dae = modal_ode(model, kin)
    n2 = dae["x"].shape[0]
    F = ca.integrator("F", "cvodes", dae, 0.0, kin.period, {**tol, **cvodes.OPTIONS})
    x0 = ca.MX.sym("x0", n2)
    xT = F(x0=x0)["xf"]
    xp, Phi = ca.Function("G", [x0], [xT, ca.jacobian(xT, x0)])(np.zeros(n2))
    return np.asarray(Phi, float), np.asarray(xp, float).ravel()


def test_monodromy_matches_forward_sensitivities_and_a_tight_reference(stage_case):
    model, kin = stage_case
    per = periodic_steady_state(model, kin)
    n2 = per.x0.size
    Phi_s, xp_s = _sensitivities(model, kin, {"abstol": 1e-13, "reltol": 1e-11, "max_num_steps": 200000})
    scale = np.max(np.abs(Phi_s))
    np.testing.assert_allclose(per.monodromy, Phi_s, rtol=0, atol=1e-6 * scale)
    F = ca.integrator("F", "cvodes", modal_ode(model, kin), 0.0, kin.period,
                      {"abstol": 1e-16, "reltol": 1e-13, "max_num_steps": 2000000, **cvodes.OPTIONS})
    cols = np.asarray(F(x0=np.hstack([np.zeros((n2, 1)), np.eye(n2)]))["xf"], float)  # CasADi maps the columns
    xp_r, Phi_r = cols[:, 0], cols[:, 1:] - cols[:, :1]
    x0_ref = np.linalg.solve(np.eye(n2) - Phi_r, xp_r)
    assert np.max(np.abs(per.x0 - x0_ref)) <= 1e-9 * np.max(np.abs(x0_ref))
    assert per.floquet_max_abs == pytest.approx(np.max(np.abs(np.linalg.eigvals(Phi_r))), rel=1e-8)
    assert per.stable  # ζ = 0.01 on both modes


def test_one_period_from_the_steady_state_returns_to_it(stage_case):
    model, kin = stage_case
    per = periodic_steady_state(model, kin)
    x = integrate(model, kin, per.x0, [0.0, 0.5 * kin.period, kin.period])
    assert np.max(np.abs(x[-1] - per.x0)) <= 1e-9 * np.max(np.abs(per.x0))
    assert np.max(np.abs(x[1] - per.x0)) > 1e-3 * np.max(np.abs(per.x0))  # it moves in between
