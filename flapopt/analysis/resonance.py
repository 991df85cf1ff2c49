"""Natural frequencies of a periodic system from its linearisation on the orbit (cycle-averaged Jacobian).

A single-degree estimate such as √(K / I_xx) of a roll actuator ignores what the roll axis drags along:
the pitch rotation it couples to, the added mass of the air and the wing's modes. Linearising the whole
coupled system about its periodic orbit x*(t) gives δẋ = A(t) δx with A = ∂f/∂x (exact, by AD); its
average over the period,

    Ā = (1/T) ∫₀ᵀ ∂f/∂x (t, x*(t)) dt,

is the constant-coefficient system a designer tunes (first-order averaging; the Floquet multipliers of
the same linearisation are the exact per-period answer, :mod:`flapopt.analysis.periodic`). Each complex
pair λ, λ̄ of Ā is an oscillatory mode: natural frequency ω_n = |λ|, damping ratio ζ = −Re λ / |λ|, named
by the state that dominates its eigenvector (states divided by their scales first).
"""

from __future__ import annotations

import math

import casadi as ca
import numpy as np

from flapopt.errors import InputError


def averaged_jacobian(f: ca.Function, times, states) -> np.ndarray:
    """Ā = mean over ``times`` of ∂f/∂x at (t, x*(t)).

    Parameters
    ----------
    f : casadi.Function
        rhs(t, x) → ẋ, (1,), (n,) → (n,).
    times : array (K,)
        Equally spaced times over one period, endpoint excluded (s): the mean is then the trapezoidal
        rule of the periodic integrand, spectrally accurate.
    states : array (K, n)
        The orbit at ``times``.

    Returns
    -------
    ndarray (n, n)
    """
    times = np.asarray(times, float).ravel()
    states = np.asarray(states, float)
    n = f.size1_in(1)
    if states.shape != (times.size, n):
        raise InputError(f"states must have shape ({times.size}, {n}), got {states.shape}")
    if times.size < 8:
        raise InputError(f"times must have at least 8 samples over the period, got {times.size}")
    t, x = ca.MX.sym("t"), ca.MX.sym("x", n)
    jac = ca.Function("averaged_jacobian", [t, x], [ca.jacobian(f(t, x), x)]).map(times.size)
    J = np.asarray(jac(times[None, :], states.T), float)  # (n, n·K), blocks side by side
    return J.reshape(n, times.size, n).mean(axis=1)


def oscillatory_modes(A: np.ndarray, names, scale=None) -> list[dict]:
    """The oscillatory modes of ẋ = A x: natural frequency, damping ratio and dominant state.

    Parameters
    ----------
    A : array (n, n)
    names : sequence of str (n,)
        State names.
    scale : array (n,), optional
        State scales: the eigenvector is compared in x / scale.

    Returns
    -------
    list of dict
        One entry per complex pair (Im λ > 0), by increasing frequency: ``natural_frequency_hz`` |λ|/2π,
        ``damped_frequency_hz`` Im λ/2π, ``damping_ratio``, ``eigenvalue`` [re, im] (1/s), ``dominant_state``
        and ``participation`` (state name → share of the scaled eigenvector's squared modulus).
    """
    A = np.asarray(A, float)
    n = A.shape[0]
    names = list(names)
    if A.shape != (n, n) or len(names) != n:
        raise InputError(f"A must be square with one name per state, got {A.shape} and {len(names)} names")
    sc = np.ones(n) if scale is None else np.asarray(scale, float).ravel()
    lam, V = np.linalg.eig(A)
    out = []
    for k in np.argsort(np.abs(lam)):
        if lam[k].imag <= 1e-9 * max(abs(lam[k]), 1.0):
            continue
        w = np.abs(V[:, k] / sc) ** 2
        w = w / w.sum()
        out.append({"natural_frequency_hz": abs(lam[k]) / (2 * math.pi),
                    "damped_frequency_hz": lam[k].imag / (2 * math.pi),
                    "damping_ratio": -lam[k].real / abs(lam[k]), "eigenvalue": [lam[k].real, lam[k].imag],
                    "dominant_state": names[int(np.argmax(w))],
                    "participation": {nm: float(v) for nm, v in zip(names, w, strict=True)}})
    return out
