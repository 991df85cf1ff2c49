"""Time integration of the modal wing for prescribed kinematics, and its periodic steady state.

For prescribed kinematics the modal equations are linear in x = (q, q̇):
``ẋ = A(t) x + f(t)`` with T-periodic A and f. Over one period,
``x(T) = Φ x(0) + x_p(T)`` with the monodromy matrix Φ; the periodic solution is
``x(0) = (I − Φ)⁻¹ x_p(T)`` (a periodic boundary-value solve, no transient), and the
eigenvalues of Φ are its Floquet multipliers: a multiplier of modulus > 1 means the
periodic orbit is unstable and no time-marching simulation would ever settle on it.

Integration uses CasADi's CVODES interface with forward sensitivities (Φ = ∂x(T)/∂x(0)).
"""

from __future__ import annotations

import dataclasses

import casadi as ca
import numpy as np

from flapopt.analysis import cvodes
from flapopt.errors import InputError, NoPeriodicSolution, check_positive
from flapopt.model.kinematics import Kinematics
from flapopt.model.wing_model import WingModel

_TOL = {"abstol": 1e-13, "reltol": 1e-11, "max_num_steps": 200000}


def modal_ode(model: WingModel, kinematics: Kinematics, omega_n=None, zeta=None) -> dict:
    """The ODE dict {t, x, ode} of x = (q, q̇) for CasADi integrators."""
    n = model.n_modes
    if n == 0:
        raise InputError("the wing has no elastic modes: nothing to integrate (rigid wing)")
    w0, z0 = model.modal_parameters()
    wn = ca.DM(w0 if omega_n is None else np.broadcast_to(omega_n, (n,)))
    ze = ca.DM(z0 if zeta is None else np.broadcast_to(zeta, (n,)))
    t = ca.SX.sym("t")
    x = ca.SX.sym("x", 2 * n)
    ang, rate, acc = kinematics.symbolic(t)
    out = model.function(theta=ang, dtheta=rate, ddtheta=acc, q=x[:n], dq=x[n:], omega_n=wn, zeta=ze)
    return {"t": t, "x": x, "ode": ca.vertcat(x[n:], out["ddq"])}


def integrate(model: WingModel, kinematics: Kinematics, x0, t_out, *, omega_n=None, zeta=None,
              t0: float = 0.0) -> np.ndarray:
    """Integrate x = (q, q̇) from ``x0`` at ``t0`` and return it at times ``t_out`` (N,) → (N, 2n)."""
    t_out = np.asarray(t_out, dtype=float)
    if np.any(np.diff(t_out) <= 0) or t_out[0] < t0:
        raise InputError("t_out must be increasing and not before t0")
    dae = modal_ode(model, kinematics, omega_n, zeta)
    grid = list(t_out) if t_out[0] > t0 else list(t_out[1:])
    F = ca.integrator("F", "cvodes", dae, t0, grid, {**_TOL, **cvodes.OPTIONS})
    xs = np.asarray(cvodes.call(F, x0=np.asarray(x0, float))["xf"], dtype=float).T
    if t_out[0] == t0:
        xs = np.vstack([np.asarray(x0, float)[None, :], xs])
    return xs


@dataclasses.dataclass(frozen=True)
class PeriodicSolution:
    """Periodic steady state of the modal wing over one wingbeat.

    Attributes
    ----------
    x0 : (2n,) state (q, q̇) at t = 0 that repeats after one period
    monodromy : (2n, 2n) Φ
    floquet_multipliers : (2n,) complex eigenvalues of Φ
    period : float (s)
    """

    x0: np.ndarray
    monodromy: np.ndarray
    floquet_multipliers: np.ndarray
    period: float

    @property
    def floquet_max_abs(self) -> float:
        return float(np.max(np.abs(self.floquet_multipliers)))

    @property
    def stable(self) -> bool:
        """True when no multiplier exceeds 1 in modulus (1e-9 slack for the undamped, neutral case)."""
        return self.floquet_max_abs <= 1.0 + 1e-9


def periodic_steady_state(model: WingModel, kinematics: Kinematics, *, omega_n=None, zeta=None) -> PeriodicSolution:
    """Solve x(T) = x(0) for the linear time-periodic modal equations (see module docstring).

    Φ and x_p(T) come from one plain CVODES run of the variational system
    ``[Φ̇, ẋ_p] = [A Φ, A x_p + f]`` from ``[I, 0]`` (2n(2n+1) states, A = ∂ẋ/∂x and f = ẋ(t, 0): exact,
    the equations being linear in x), every column under CVODES's error control. Measured 2026-12-20
    (stage wing, n = 2, one 5 Hz period): 3.7× faster than CasADi's forward sensitivities of the state
    integration (``jacobian(xf, x0)``), whose sensitivities are not error-controlled as tightly: x(0)
    within 6.5e-12 relative of a reltol-1e-13 reference, against 3.0e-8.
    """
    dae = modal_ode(model, kinematics, omega_n, zeta)
    T = kinematics.period
    check_positive("period", T, allow_symbolic=False)
    x, t, n2 = dae["x"], dae["t"], dae["x"].shape[0]
    A = ca.jacobian(dae["ode"], x)
    if ca.depends_on(A, x):  # not linear in x: the variational system would be a linearisation
        raise InputError("periodic_steady_state needs equations linear in (q, dq)")
    f0 = ca.substitute(dae["ode"], x, ca.DM.zeros(n2))
    X = ca.SX.sym("X", n2, n2 + 1)
    ode = ca.vec(ca.horzcat(A @ X[:, :n2], A @ X[:, n2] + f0))
    F = ca.integrator("F", "cvodes", {"t": t, "x": ca.vec(X), "ode": ode}, 0.0, T, {**_TOL, **cvodes.OPTIONS})
    start = np.hstack([np.eye(n2), np.zeros((n2, 1))]).ravel(order="F")
    XT = np.asarray(cvodes.call(F, x0=start)["xf"], float).reshape(n2, n2 + 1, order="F")
    Phi, xp = XT[:, :n2], XT[:, n2]
    A = np.eye(n2) - Phi
    if np.linalg.cond(A) > 1e12:
        raise NoPeriodicSolution("the wing is at a parametric resonance (a Floquet multiplier equals 1): "
                         "no unique periodic solution; change the natural frequency or add damping")
    x0 = np.linalg.solve(A, xp)
    return PeriodicSolution(x0, Phi, np.linalg.eigvals(Phi), T)
