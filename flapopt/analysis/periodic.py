"""Time-domain checks of periodic optima of any ODE ẋ = f(t, x): CVODES integration, shooting, re-simulation.

Used to re-check collocation optima independently of the collocation (its own integrator, its own
periodic solve): :func:`periodic_orbit` solves x(t₀ + T) = x(t₀) by Newton's method with CVODES
forward sensitivities (the monodromy matrix Φ, whose eigenvalues are the Floquet multipliers), and
:func:`resimulate` marches many periods from a given state and reports how far the trajectory
drifts from it at every period end.
"""

from __future__ import annotations

import dataclasses

import casadi as ca
import numpy as np

from flapopt.analysis import cvodes
from flapopt.errors import InputError, NoPeriodicSolution

TOL = {"abstol": 1e-12, "reltol": 1e-10, "max_num_steps": 500000}
STALL_TOL = 1e-6
"""Largest (scaled) shooting residual accepted when Newton stalls at the integrator's accuracy."""


def _check_rhs(rhs: ca.Function) -> int:
    if rhs.n_in() != 2 or rhs.n_out() != 1 or rhs.size1_in(0) != 1:
        raise InputError("rhs must be a casadi.Function (t, x) -> xdot")
    return int(rhs.size1_in(1))


def integrator(rhs: ca.Function, t0: float, times) -> ca.Function:
    """CVODES integrator of ``rhs`` from ``t0`` to each of ``times`` (s): x0 -> xf (nx, len(times))."""
    nx = _check_rhs(rhs)
    t, x = ca.SX.sym("t"), ca.SX.sym("x", nx)
    dae = {"t": t, "x": x, "ode": rhs(t, x)}
    return ca.integrator("F", "cvodes", dae, float(t0), [float(v) for v in np.atleast_1d(times)],
                         {**TOL, **cvodes.OPTIONS})


def integrate(rhs: ca.Function, x0, t0: float, times) -> np.ndarray:
    """x at ``times`` (increasing, > t0), shape (len(times), nx)."""
    times = np.atleast_1d(np.asarray(times, float))
    if np.any(np.diff(times) <= 0) or times[0] <= t0:
        raise InputError("times must be increasing and after t0")
    F = integrator(rhs, t0, times)
    return np.asarray(cvodes.call(F, x0=np.asarray(x0, float))["xf"], float).T


@dataclasses.dataclass(frozen=True)
class Orbit:
    """A periodic orbit found by shooting: x0 at t₀, monodromy Φ, Floquet multipliers, Newton residual."""

    x0: np.ndarray
    monodromy: np.ndarray
    floquet_multipliers: np.ndarray
    residual: float
    iterations: int

    @property
    def floquet_max_abs(self) -> float:
        return float(np.max(np.abs(self.floquet_multipliers))) if self.floquet_multipliers.size else 0.0


def periodic_orbit(rhs: ca.Function, x0, t0: float, period: float, *, scale=None, tol: float = 1e-8,
                   max_iter: int = 12) -> Orbit:
    """Solve x(t₀ + T) = x(t₀) by Newton's method from ``x0`` (CVODES with forward sensitivities).

    ``scale`` (nx,) makes the residual dimensionless (default 1); converged when its max-norm ≤ ``tol``,
    or when Newton has stalled at the integrator's own accuracy (two steps without halving the residual)
    below ``STALL_TOL`` — stiff orbits (a stiff hinge) cannot be closed below CVODES's noise.
    Raises :class:`~flapopt.errors.NoPeriodicSolution` if Newton does not converge.
    """
    nx = _check_rhs(rhs)
    F = integrator(rhs, t0, [t0 + period])
    xs = ca.MX.sym("x0", nx)
    xT = F(x0=xs)["xf"]
    G = ca.Function("G", [xs], [xT, ca.jacobian(xT, xs)])
    sc = np.ones(nx) if scale is None else np.asarray(scale, float)
    x = np.asarray(x0, float).copy()
    res = np.inf
    history = []
    for it in range(1, max_iter + 1):
        xT_, Phi = (np.asarray(v, float) for v in cvodes.call(G, x))
        r = xT_.ravel() - x
        res = float(np.max(np.abs(r / sc)))
        history.append(res)
        stalled = len(history) >= 3 and history[-1] > 0.5 * history[-3]
        if res <= tol or (stalled and res <= STALL_TOL):
            return Orbit(x, Phi, np.linalg.eigvals(Phi), res, it)
        A = Phi - np.eye(nx)
        try:
            x = x - np.linalg.solve(A, r)
        except np.linalg.LinAlgError as exc:
            raise NoPeriodicSolution("the monodromy matrix has a multiplier 1: no isolated periodic orbit") from exc
    raise NoPeriodicSolution(f"shooting did not converge in {max_iter} Newton steps (residual {res:.3g})")


def resimulate(rhs: ca.Function, x0, t0: float, period: float, beats: int, *, scale=None) -> dict:
    """March ``beats`` periods from ``x0`` at ``t0``; the drift |x(t₀ + kT) − x0| / scale at each period end.

    Returns
    -------
    dict with ``states`` (beats, nx) at the period ends, ``drift`` (beats,) max-norm in scale units,
    ``max_drift``, ``final_drift``.
    """
    if int(beats) != beats or beats < 1:
        raise InputError(f"beats must be an integer >= 1, got {beats!r}")
    nx = _check_rhs(rhs)
    sc = np.ones(nx) if scale is None else np.asarray(scale, float)
    xs = integrate(rhs, x0, t0, t0 + period * np.arange(1, int(beats) + 1))
    drift = np.max(np.abs((xs - np.asarray(x0, float)[None, :]) / sc[None, :]), axis=1)
    return {"states": xs, "drift": drift, "max_drift": float(drift.max()), "final_drift": float(drift[-1])}
