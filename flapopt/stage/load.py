"""Loads on a stage axis: the Table 3.2 aluminium wing, clamp/bracket inertia, load torques.

The wing is the seed's thin aluminium triangle (Table 3.2: W = 3.8 cm root chord, L = 11.4 cm
span, t = 0.42 mm, ρ = 2700 kg/m³). We assume a right triangle with a straight leading edge
on x = 0 and the root chord on the rotation point (the seed gives no drawing); its inertia
comes from :meth:`flapopt.model.wing.MassProperties.from_planform`, offsets by the parallel-axis
theorem with the planform's first moments.

Load-torque models are pluggable callables ``t (s, shape (n,)) -> torque (N·m, shape (n,))``
on the axis *output* shaft, evaluated along the commanded trajectory. The load inertia itself
is part of the plant (:mod:`flapopt.stage.plant`): for a rotation about one fixed axis the
inertial moment of Eq. 4.9 reduces exactly to J·θ̈ on that axis (Ω × I₀Ω only has components
normal to Ω), so the callables here carry only what is *not* J·θ̈: aerodynamic drag.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable

import numpy as np

from flapopt.model.wing import ChordDistribution, MassProperties

from .params import Axis, Load, Trajectory

#: Table 3.2 of the seed.
WING_CHORD = 0.038  # m
WING_SPAN = 0.114  # m
WING_THICKNESS = 0.42e-3  # m
WING_DENSITY = 2700.0  # kg/m³

LoadTorque = Callable[[np.ndarray], np.ndarray]


def triangle_planform(chord: float = WING_CHORD, span: float = WING_SPAN) -> ChordDistribution:
    """Right-triangle planform: c(r) = W (1 − r/L), leading edge x_le = 0 (assumption)."""
    return ChordDistribution(span=span, chord_fn=lambda r: chord * np.clip(1.0 - r / span, 0.0, None),
                             leading_edge_fn=lambda r: np.zeros_like(r))


@dataclasses.dataclass(frozen=True)
class WingInertia:
    """Mass properties of the aluminium wing about the rotation point.

    Attributes
    ----------
    mass : kg
    props : :class:`~flapopt.model.wing.MassProperties` about O (kg·m²)
    first_moment : (2,) array, ∫x dm and ∫y dm (kg·m)
    planform : the planform
    """

    mass: float
    props: MassProperties
    first_moment: np.ndarray
    planform: ChordDistribution

    def about(self, axis: str, offset_x: float = 0.0, offset_y: float = 0.0) -> float:
        """Moment of inertia about the wing-frame axis through (−offset_x, −offset_y) (kg·m²).

        The wing is shifted by (offset_x, offset_y) away from the stage axis, i.e. a point at
        wing coordinates (x, y) sits at (x + offset_x, y + offset_y) relative to the axis.
        """
        p, (sx, sy), m = self.props, self.first_moment, self.mass
        dx, dy = offset_x, offset_y
        if axis == "x":  # ∫ (y + dy)² dm
            return p.I_xx + 2 * dy * sy + m * dy**2
        if axis == "y":  # ∫ (x + dx)² dm
            return p.I_yy + 2 * dx * sx + m * dx**2
        if axis == "z":
            return p.I_zz + 2 * dx * sx + 2 * dy * sy + m * (dx**2 + dy**2)
        raise ValueError(axis)

    def drag_integral(self, axis: str, offset_x: float = 0.0, offset_y: float = 0.0,
                      n: int = 400) -> float:
        """∫ |d|³ dA (m⁵), d the distance of an area element from an in-plane axis.

        Zero for the normal (z) axis: the plate then moves edge-wise (skin friction neglected).
        """
        if axis == "z":
            return 0.0
        pl = self.planform
        r = (np.arange(n) + 0.5) / n * pl.span
        dr = pl.span / n
        c = pl.chord(r)
        if axis == "x":
            return float(np.sum(np.abs(r + offset_y) ** 3 * c) * dr)
        # axis y: integrate |x + dx|³ over the chord exactly, per strip
        xl, xt = pl.leading_edge(r) + offset_x, pl.trailing_edge(r) + offset_x

        def prim(x):  # ∫ |x|³ dx = x³|x|/4
            return x**3 * np.abs(x) / 4.0

        return float(np.sum(prim(xt) - prim(xl)) * dr)


def aluminium_wing() -> WingInertia:
    """The seed's Table 3.2 wing (mass = ρ t A ≈ 2.46 g)."""
    pl = triangle_planform()
    mass = WING_DENSITY * WING_THICKNESS * pl.area
    props = MassProperties.from_planform(pl, mass=mass)
    sigma = mass / pl.area
    sx = sigma * pl.integrate(lambda r: (pl.trailing_edge(r) ** 2 - pl.leading_edge(r) ** 2) / 2.0)
    sy = sigma * pl.integrate(lambda r: r * pl.chord(r))
    return WingInertia(mass=mass, props=props, first_moment=np.array([sx, sy]), planform=pl)


def load_inertia(load: Load, trajectory: Trajectory | None = None) -> float:
    """Total load inertia on the axis output (kg·m²): wing + clamp + carried stage."""
    j = load.clamp_inertia + load.extra_inertia
    if load.carries_primary_stage:
        j += load.primary_stage_inertia
    if load.include_wing:
        axis, dx, dy = load.wing_axis, load.wing_offset_x, load.wing_offset_y
        if trajectory is not None:
            axis, dx, dy = trajectory.wing_axis, trajectory.wing_offset_x, trajectory.wing_offset_y
        j += aluminium_wing().about(axis, dx, dy)
    return j


def drag_torque_model(axis: Axis, trajectory: Trajectory) -> LoadTorque:
    """Quasi-steady flat-plate drag moment on the output, −½ρC_D θ̇|θ̇| ∫|d|³dA (N·m).

    It opposes the motion, so the torque the *motor* must supply is its negative; the
    callable returns the moment the air exerts on the wing (sign convention of a load).
    """
    ld = axis.load
    if not ld.include_wing or ld.air_density == 0.0 or ld.drag_coefficient == 0.0:
        return zero_torque
    k = 0.5 * ld.air_density * ld.drag_coefficient * aluminium_wing().drag_integral(
        trajectory.wing_axis, trajectory.wing_offset_x, trajectory.wing_offset_y)
    w = 2 * math.pi * trajectory.frequency
    a = trajectory.amplitude

    def torque(t):
        rate = a * w * np.cos(w * np.asarray(t, float))
        return -k * rate * np.abs(rate)

    return torque


def gravity_torque_model(axis: Axis, trajectory: Trajectory, g: float = 9.81) -> LoadTorque:
    """Gravity moment of the wing for a horizontal stage axis with the wing upright at θ = 0.

    τ_g = m g d sin θ_ref(t) (N·m), d the distance of the wing's centre of mass from the axis
    (in-plane, from the first moments and offsets). Upright means the moment pushes the wing
    away from vertical (destabilising); the seed's vertical-wing runs (§3.2.2) are of this kind.
    Only the wing is included (the clamp is assumed balanced).
    """
    w = aluminium_wing()
    sx, sy = w.first_moment
    m = w.mass
    ax_, dx, dy = trajectory.wing_axis, trajectory.wing_offset_x, trajectory.wing_offset_y
    if ax_ == "x":
        d = sy / m + dy
    elif ax_ == "y":
        d = sx / m + dx
    else:
        d = math.hypot(sx / m + dx, sy / m + dy)
    wf = 2 * math.pi * trajectory.frequency
    a = trajectory.amplitude

    def torque(t):
        return m * g * d * np.sin(a * np.sin(wf * np.asarray(t, float)))

    return torque


def inertial_torque_model(inertia: float, trajectory: Trajectory) -> LoadTorque:
    """Torque J·θ̈_ref(t) (N·m) a load of inertia J needs along the commanded sinusoid.

    Exact for a rotation about one fixed axis (Eq. 4.9 projected on that axis). The plant
    carries the inertia itself; this callable is for torque budgets and cross-checks.
    """
    wf = 2 * math.pi * trajectory.frequency
    a = trajectory.amplitude

    def torque(t):
        return -inertia * a * wf**2 * np.sin(wf * np.asarray(t, float))

    return torque


def combine(*models: LoadTorque | None) -> LoadTorque:
    """Sum of load-torque models (``None`` entries are skipped)."""
    ms = [m for m in models if m is not None]
    if not ms:
        return zero_torque

    def torque(t):
        return sum(m(t) for m in ms)

    return torque


def zero_torque(t: np.ndarray) -> np.ndarray:
    """No external load torque."""
    return np.zeros_like(np.asarray(t, dtype=float))


def core_aero_torque_model(axis: Axis, trajectory: Trajectory) -> LoadTorque | None:
    """Aerodynamic moment about the stage axis from the model core's blade-element model.

    Uses :func:`flapopt.model.aero.blade_element_loads` (numpy) with the Table 4.1 coefficients for a
    single-axis rotation Ω = θ̇ e_axis (wing frame). Returns ``None`` if the core module is not
    importable. Offsets are ignored here (the core model rotates about O).
    """
    try:
        from flapopt.model.aero import AeroCoefficients, blade_element_loads
    except Exception:  # pragma: no cover - core not available
        return None
    pl = triangle_planform()
    coeffs = AeroCoefficients(fluid_density=axis.load.air_density)
    idx = "xyz".index(trajectory.wing_axis)
    w = 2 * math.pi * trajectory.frequency
    a = trajectory.amplitude
    # tabulate one period, interpolate periodically
    tt = np.linspace(0.0, 1.0 / trajectory.frequency, 65)[:-1]
    om = np.zeros((tt.size, 3))
    omd = np.zeros((tt.size, 3))
    om[:, idx] = a * w * np.cos(w * tt)
    omd[:, idx] = -a * w**2 * np.sin(w * tt)
    _, moment = blade_element_loads(pl, coeffs, om, omd, n_elements=200)
    m_axis = moment[:, idx]
    period = 1.0 / trajectory.frequency

    def torque(t):
        return np.interp(np.mod(np.asarray(t, float), period), np.append(tt, period),
                         np.append(m_axis, m_axis[0]))

    return torque
