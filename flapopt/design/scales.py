"""Typical magnitudes of a hover problem for one insect: the NLP works with value / scale.

Scales shape Ipopt's path and its stopping test, not the optimum — as long as they are of the order
of the solution. Fixed at the Table 5.1 hawkmoth's values they are not for other fliers: a fruit
fly's P_RMS (≈ 8 µW) against a 0.05 W power scale makes the objective ≈ 3·10⁻⁸, and Ipopt stops
with the roll amplitude 1.2·10⁻⁴ rad short of the optimum (2·10⁻⁷ in P_RMS), where the hawkmoth
and the bumblebee are converged to 10⁻¹⁰. So the scales are the hawkmoth's, multiplied by how the
magnitudes move between fliers:

* power: the actuator-disk (Froude) induced power (mg)^{3/2} / √(2 ρ π R²) — the weight W = mg,
  span R, fluid density ρ;
* modal amplitude: a tip deflection proportional to the span of a wing of mass m_w, q ∝ √m_w R
  (the modal coordinates are mass-normalised, √kg·m); modal rates and angle rates ∝ f,
  accelerations ∝ f², jerks ∝ f³; the natural frequency ∝ f;
* torque-like quantities (the passive hinge's stiffness N·m/rad, a parallel roll spring, an
  actuator's linear stiffness seen through a fixed transmission): the drive torque per radian,
  ∝ power / f; damping (N·m·s/rad) ∝ power / f²; the transmission ratio (rad/m) is the actuator's
  hardware and does not scale with the flier.

Each factor is a ratio to the same expression evaluated for the reference flier
(:func:`flapopt.model.presets.hawkmoth_ch5`), so for it the scales are exactly the reference values
below and its NLP is unchanged.

Every problem holds one :class:`Scales`: the hover-type problems :func:`scales_for` their insect; the wing
co-design (:class:`flapopt.design.wing_design.WingDesignProblem`), which designs the wing's mass and modes,
takes :func:`scales_for_flier` of its definition's flier with the power and modal magnitudes
:func:`measured` on its own start wing (its rigid P_RMS on Table 4.1's kinematics, 0.06 |a₁|) — the
values its NLP was built with before the two systems were one.
"""

from __future__ import annotations

import dataclasses
import functools
import math

from flapopt.model.constants import G
from flapopt.model.presets import Insect, hawkmoth_ch5

REFERENCE = {"power_W": 0.05, "modal_amplitude": 1e-5, "modal_rate": 300.0 * 1e-5,
             "natural_frequency": 2 * math.pi * 100.0, "rate": 200.0, "acceleration": 5e4, "jerk": 1e7,
             "hinge_stiffness": 1e-4, "hinge_damping": 1e-7, "spring_stiffness": 1e-2, "actuator_stiffness": 1e3,
             "transmission": 3e3}
"""The reference flier's scales (SI): P_RMS ≈ 0.05 W, modal amplitude at the optimum, modal rate ≈ amplitude ·
2π·50 Hz, ω₁ ≈ 2π·100 Hz, the angle derivatives of a 25 Hz wingbeat (rad/s, rad/s², rad/s³), the passive
pitch hinge (N·m/rad, N·m·s/rad), a parallel roll spring (N·m/rad), an actuator's linear stiffness (N/m) and
its transmission ratio (rad/m) — the values the passive-pitch and actuator problems were built with."""


@dataclasses.dataclass(frozen=True)
class Scales:
    """Scales of one flier (SI units; see the module docstring)."""

    power_W: float
    modal_amplitude: float  # √kg·m
    modal_rate: float  # √kg·m/s
    natural_frequency: float  # rad/s
    rate: float  # rad/s
    acceleration: float  # rad/s²
    jerk: float  # rad/s³
    hinge_stiffness: float  # N·m/rad
    hinge_damping: float  # N·m·s/rad
    spring_stiffness: float  # N·m/rad
    actuator_stiffness: float  # N/m
    transmission: float  # rad/m


def _magnitudes(insect: Insect) -> tuple[float, float, float]:
    """(induced power W, deflection amplitude √kg·m, frequency Hz), up to constant factors."""
    return _flier_magnitudes(insect.body_mass, insect.wing.planform.span, insect.wing.mass.mass,
                             insect.coefficients.fluid_density, insect.frequency)


def _flier_magnitudes(body_mass: float, span: float, wing_mass: float, fluid_density: float | None,
                      frequency: float) -> tuple[float, float, float]:
    W = body_mass * G
    rho = fluid_density or 1.0  # a vacuum has no induced power: keep the mass scaling
    power = W ** 1.5 / math.sqrt(2.0 * rho * math.pi * span * span)
    return power, math.sqrt(wing_mass) * span, frequency


@functools.lru_cache(maxsize=1)
def _reference() -> tuple[float, float, float]:
    return _magnitudes(hawkmoth_ch5())


def scales_for(insect: Insect) -> Scales:
    """The scales of ``insect``'s hover problem: the reference values times the flier's ratios."""
    return _scaled(*_magnitudes(insect))


def scales_for_flier(body_mass: float, span: float, wing_mass: float, fluid_density: float | None,
                     frequency: float) -> Scales:
    """:func:`scales_for` from the flier's numbers (kg, m, kg, kg/m³, Hz) — for problems that hold no
    :class:`~flapopt.model.presets.Insect` (a wing definition's flier, the co-design)."""
    return _scaled(*_flier_magnitudes(body_mass, span, wing_mass, fluid_density, frequency))


def measured(base: Scales, *, power_W: float, modal_amplitude: float, modal_rate: float) -> Scales:
    """``base`` with the power and modal magnitudes a problem measured on its own wing instead of the flier
    formulas. The wing co-design does: its wing mass and modes are what it designs, so the formulas' √m_w R and
    the induced power of the flier would describe the start wing no better than its own rigid power on Table
    4.1's kinematics and 0.06 |a₁| (:meth:`flapopt.design.wing_design.WingDesignProblem` builds these)."""
    return dataclasses.replace(base, power_W=float(power_W), modal_amplitude=float(modal_amplitude),
                               modal_rate=float(modal_rate))


def _scaled(p: float, q: float, f: float) -> Scales:
    p0, q0, f0 = _reference()
    rp, rq, rf = p / p0, q / q0, f / f0
    rt = rp / rf  # torque per radian
    ref = REFERENCE
    return Scales(power_W=ref["power_W"] * rp, modal_amplitude=ref["modal_amplitude"] * rq,
                  modal_rate=ref["modal_rate"] * rq * rf, natural_frequency=ref["natural_frequency"] * rf,
                  rate=ref["rate"] * rf, acceleration=ref["acceleration"] * rf ** 2, jerk=ref["jerk"] * rf ** 3,
                  hinge_stiffness=ref["hinge_stiffness"] * rt, hinge_damping=ref["hinge_damping"] * rt / rf,
                  spring_stiffness=ref["spring_stiffness"] * rt, actuator_stiffness=ref["actuator_stiffness"] * rt,
                  transmission=ref["transmission"])
