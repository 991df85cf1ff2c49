"""Declarations the hover-type problems (hover, wing co-design, passive pitch, actuator co-design) make the same way.

The fixed parameters with their allowed ranges and units, the default ranges of the design variables
the problems share, the one-wingbeat horizon, and the wing's modal states with an optional natural
frequency (Eq. 5.1: all modes scale with ω₁, ω ∝ √E): one place, so that the problems cannot drift
apart. Each helper declares in the order the problems always have, so the NLP (variables, rows,
scaling) is the one each problem declared by itself.

The batch factories of ``problems/*.py`` generate their ``parameter_info`` and the grid part of
``FIXED_INFO`` from these tables (:func:`batch_parameter_info`, :func:`grid_rules`) instead of writing the
ranges again.
"""

from __future__ import annotations

import dataclasses
import math

import casadi as ca

from flapopt.design.scales import Scales
from flapopt.errors import InputError
from flapopt.model.presets import Insect
from flapopt.ocp import OCP

REVERSAL_CLEARANCE = 0.37
"""Grid offset (fraction of an interval): harmonic strokes reverse at t = T/4 and 3T/4, where the flow
speed vanishes; with this offset no node falls there for any N (the aerodynamics are regularised there
as well, :mod:`flapopt.model.aero`)."""


@dataclasses.dataclass(frozen=True)
class Quantity:
    """An allowed range lo ≤ value ≤ hi (SI, or the unit named) with what the value is.

    Attributes
    ----------
    bounds : (float, float)
    unit : str
        Empty for dimensionless values.
    doc : str
        One line: what the value is.
    """

    bounds: tuple[float, float]
    unit: str = ""
    doc: str = ""

    def rule(self, doc: str | None = None) -> dict:
        """The batch rule (``docs/batch.md``) of a number in this range; ``doc`` replaces :attr:`doc`."""
        lo, hi = self.bounds
        rule = {"type": "number", "ge": lo, "le": hi}
        if self.unit:
            rule["unit"] = self.unit
        if doc or self.doc:
            rule["doc"] = doc or self.doc
        return rule


MASS_RANGE_KG = (1e-7, 10.0)
"""Masses of a flier or of its fuselage (kg): 0.1 mg (the smallest insects) to 10 kg (the largest robots)."""

PARAMETERS = {
    "body_mass": Quantity(MASS_RANGE_KG, "kg", "the flier's mass, two wings included"),
    "fuselage_mass": Quantity(MASS_RANGE_KG, "kg", "the flier's mass without its two wings"),
    "frequency_hz": Quantity((0.1, 2000.0), "Hz", "flapping frequency"),
    "damping_ratio": Quantity((0.0, 1.0), "", "modal damping ratio (of the first mode)"),
    "strain_limit_factor": Quantity((1e-4, 1.0), "", "fraction of each strain limit"),
    "deflection_limit": Quantity((1e-3, 10.0), "", "mass-weighted RMS deflection / span"),
}
"""The fixed parameters of the hover-type problems: allowed physical ranges (insects and insect-scale
robots), units and meaning. A strain-limit factor above 1 would allow more than the material's limit;
a deflection limit is a fraction of the span."""

PARAMETER_RANGES = {name: q.bounds for name, q in PARAMETERS.items()}
"""name -> (lo, hi) of :data:`PARAMETERS`: the ``bounds=`` of each ``ocp.parameter``."""


def natural_frequency_bounds_hz(frequency_hz: float) -> tuple[float, float]:
    """Default bounds of ω₁/2π for a flier flapping at ``frequency_hz``: (f/25, 20 f) Hz.

    Below f/25 the modal stiffness is negative over most of the stroke (no periodic solution; the
    seed's 0 Hz bound has none); above 20 f the wing is rigid for the dynamics, so nothing is
    gained by a stiffer one.
    """
    return frequency_hz / 25.0, 20.0 * frequency_hz


DESIGN_BOUNDS = {
    "natural_frequency_hz": Quantity(natural_frequency_bounds_hz(25.0), "Hz", "first natural frequency ω₁/2π"),
    "hinge_stiffness": Quantity((1e-7, 1e-1), "N·m/rad", "pitch-hinge stiffness"),
    "hinge_damping": Quantity((0.0, 1e-4), "N·m·s/rad", "pitch-hinge damping"),
    "rest_angle": Quantity((-math.pi / 2, math.pi / 2), "rad", "pitch-hinge rest angle"),
}
"""Default ranges of the shared design variables (the specs' defaults): ω₁ at the Table 5.1 hawkmoth's
25 Hz by :func:`natural_frequency_bounds_hz` (1–500 Hz), and the passive-pitch hinge (a hinge
without a spring has no periodic orbit to stabilise, hence k_h > 0)."""


def batch_parameter_info(**fields) -> dict[str, dict]:
    """A batch problem's ``parameter_info`` generated from these declarations.

    Parameters
    ----------
    **fields
        batch parameter name -> a key of :data:`PARAMETERS` or :data:`DESIGN_BOUNDS`, a
        :class:`Quantity`, or a pair (either of these, doc) whose doc replaces the declared one.

    Returns
    -------
    dict
        name -> rule (``type``, ``ge``, ``le``, ``unit``, ``doc``; see ``docs/batch.md``).
    """
    out = {}
    for name, spec in fields.items():
        source, doc = spec if isinstance(spec, tuple) else (spec, None)
        if isinstance(source, str):
            if source not in PARAMETERS and source not in DESIGN_BOUNDS:
                raise InputError(f"batch_parameter_info: {source!r} is not a declared range "
                                 f"({', '.join([*PARAMETERS, *DESIGN_BOUNDS])})")
            source = PARAMETERS.get(source) or DESIGN_BOUNDS[source]
        out[name] = source.rule(doc)
    return out


def grid_rules(intervals: tuple[int, int], degrees: tuple[int, int]) -> dict[str, dict]:
    """The ``[fixed]`` rules of the collocation grid (``intervals``, ``degree``) a batch factory takes:
    the same ranges as the scripts' own ``--intervals`` / ``--degree``."""
    return {"intervals": {"type": "integer", "ge": intervals[0], "le": intervals[1], "doc": "collocation intervals"},
            "degree": {"type": "integer", "ge": degrees[0], "le": degrees[1], "doc": "Radau collocation degree"}}


@dataclasses.dataclass(frozen=True)
class Flier:
    """The flier's symbols a hover problem's declaration hands on (:func:`declare_flier`).

    Attributes
    ----------
    frequency : casadi.SX
        Flapping frequency f (Hz); the horizon is 1/f.
    damping_ratio : casadi.SX
        ζ of the modes.
    mass : casadi.SX or None
        The body mass the wings carry (kg), when it is a parameter; a problem whose mass depends on
        its design (the co-designed wings) forms it itself.
    """

    frequency: ca.SX
    damping_ratio: ca.SX
    mass: ca.SX | None = None


def declare_flier(ocp: OCP, insect: Insect) -> Flier:
    """The fixed parameters ``body_mass`` (kg), ``frequency_hz`` (Hz) and ``damping_ratio`` (of the
    first mode; 0 for a rigid wing), and the horizon: one wingbeat, 1/f."""
    m_body = ocp.parameter("body_mass", value=insect.body_mass, unit="kg", bounds=PARAMETER_RANGES["body_mass"])
    f = ocp.parameter("frequency_hz", value=insect.frequency, unit="Hz", bounds=PARAMETER_RANGES["frequency_hz"])
    zeta0 = float(insect.wing.modes.damping_ratio[0]) if insect.wing.modes is not None else 0.0
    zeta = ocp.parameter("damping_ratio", value=zeta0, bounds=PARAMETER_RANGES["damping_ratio"])
    ocp.set_horizon(1.0 / f)
    return Flier(f, zeta, m_body)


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
