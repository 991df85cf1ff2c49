"""Declarations the hover-type problems (hover, passive pitch, actuator co-design) make the same way.

The flier's fixed parameters with their allowed ranges and the one-wingbeat horizon, and the wing's
modal states with an optional natural frequency (Eq. 5.1: all modes scale with ω₁, ω ∝ √E): one
place, so that the problems cannot drift apart. Each helper declares in the order the problems
always have, so the NLP (variables, rows, scaling) is what each declared by itself before.
"""

from __future__ import annotations

import math

import casadi as ca

from flapopt.design.scales import Scales
from flapopt.model.presets import Insect
from flapopt.ocp import OCP

REVERSAL_CLEARANCE = 0.37
"""Grid offset (fraction of an interval): harmonic strokes reverse at t = T/4 and 3T/4, where the flow
speed vanishes; with this offset no node falls there for any N (the aerodynamics are regularised there
as well, :mod:`flapopt.model.aero`)."""
PARAMETER_RANGES = {"body_mass": (1e-7, 10.0), "frequency_hz": (0.1, 2000.0), "damping_ratio": (0.0, 1.0)}
"""Allowed physical ranges of the fixed parameters (kg, Hz, –): insects and insect-scale robots."""


def declare_flier(ocp: OCP, insect: Insect):
    """The fixed parameters ``body_mass`` (kg), ``frequency_hz`` (Hz) and ``damping_ratio`` (of the
    first mode; 0 for a rigid wing), and the horizon: one wingbeat, 1/f.

    Returns
    -------
    (m_body, f, zeta) : the parameters' symbols.
    """
    m_body = ocp.parameter("body_mass", value=insect.body_mass, unit="kg", bounds=PARAMETER_RANGES["body_mass"])
    f = ocp.parameter("frequency_hz", value=insect.frequency, unit="Hz", bounds=PARAMETER_RANGES["frequency_hz"])
    zeta0 = float(insect.wing.modes.damping_ratio[0]) if insect.wing.modes is not None else 0.0
    zeta = ocp.parameter("damping_ratio", value=zeta0, bounds=PARAMETER_RANGES["damping_ratio"])
    ocp.set_horizon(1.0 / f)
    return m_body, f, zeta


def declare_modes(ocp: OCP, model, spec, scales: Scales):
    """The natural frequencies (ω₁ a variable in ``spec.natural_frequency_bounds_hz`` if
    ``spec.optimise_natural_frequency``, the others in the wing's own ratios to it) and the modal
    states ``q`` (√kg·m) and ``dq`` (√kg·m/s) of ``model``'s modes.

    Returns
    -------
    (omega_n, q, dq) : (n,) natural frequencies (rad/s) and the states' symbols (empty for a rigid wing).
    """
    n = model.n_modes
    w0, _ = model.modal_parameters()
    wn = ca.DM(w0)
    if n and spec.optimise_natural_frequency:
        lo, hi = spec.natural_frequency_bounds_hz
        w1 = ocp.variable("natural_frequency", unit="rad/s", bounds=(2 * math.pi * lo, 2 * math.pi * hi),
                          scale=scales.natural_frequency, guess=float(w0[0]))
        wn = w1 * ca.DM(w0 / w0[0])
    q = ocp.state("q", n, unit="√kg·m", scale=scales.modal_amplitude) if n else ca.SX(0, 1)
    dq = ocp.state("dq", n, unit="√kg·m/s", scale=scales.modal_rate) if n else ca.SX(0, 1)
    return wn, q, dq
