"""Power of a flapping wing (seed §5.1.1, Eq. 5.2–5.6).

Definitions (per wing, W):

* ``P_aero = M_aero · Ω`` (Eq. 5.2): work rate of the air on the wing, < 0 on average;
* ``P_inertial = d/dt (T + V)`` (Eq. 5.3), split into the rigid part ``d/dt T_rigid``
  and the elastic part ``d/dt (T_elastic + V)``;
* ``P_damping = Σ 2 ζ_k ω_k q̇_k²``: structural dissipation (not in the seed, which
  writes 5.3 for the undamped wing; with ζ = 0.01 it is small but it is energy the
  drive supplies, so it is included);
* ``P = P_aero − P_inertial − P_damping`` (Eq. 5.4 with damping): the power of the wing
  on the body; the drive supplies −P.

RMS, mean-positive and peak powers are wingbeat statistics of P(t) sampled on an
evenly spaced, endpoint-excluded grid over one period (the periodic trapezoid rule,
spectrally accurate for smooth periodic signals).
"""

from __future__ import annotations

import numpy as np


def total_power(p_aero, p_inertial, p_damping=0.0):
    """P = P_aero − P_inertial − P_damping (Eq. 5.4), W. Works on CasADi expressions and arrays."""
    return p_aero - p_inertial - p_damping


def rms(p: np.ndarray) -> float:
    """√(mean P²) over one period (Eq. 5.5) for samples on an endpoint-excluded uniform grid."""
    p = np.asarray(p, dtype=float)
    return float(np.sqrt(np.mean(p * p)))


def mean_positive(p: np.ndarray) -> float:
    """Mean of the drive power where positive (Berman & Wang's measure), W; ``p`` is drive power."""
    p = np.asarray(p, dtype=float)
    return float(np.mean(np.maximum(p, 0.0)))


def peak(p: np.ndarray) -> float:
    """max |P(t)|, W."""
    return float(np.max(np.abs(np.asarray(p, dtype=float))))


def compliance_ratio(rms_rigid: float, rms_elastic: float) -> float:
    """Λ = P_RMS,rigid / P_RMS,total (Eq. 5.6); > 1 means compliance saves power."""
    return float(rms_rigid / rms_elastic)


def per_body_mass(p_one_wing: float, body_mass: float, n_wings: int = 2) -> float:
    """Power of ``n_wings`` identical wings per total body mass, W/kg."""
    return float(n_wings * p_one_wing / body_mass)
