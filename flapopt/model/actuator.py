"""Actuators that drive the roll angle: their joint elements for :mod:`flapopt.model.hinge` and their power.

Both enter the articulated wing's Lagrangian as a joint element on roll (reflected inertia J, stiffness
K, damping c, applied torque τ); every function is written in CasADi operations, so design variables
(stiffness, transmission or gear ratio) and the drive may be symbols.

**Linear electromechanical actuator** (the piezoelectric-bimorph class of insect-scale robots): tip
displacement δ, effective mass m_a, short-circuit stiffness k_a, damping c_a, drive force F = Θ V
(Θ: blocked force per volt), a linear transmission α = T δ (T in rad/m, the small-angle four-bar
ratio)::

    ½ m_a δ̇² = ½ (m_a/T²) α̇²,   ½ k_a δ² = ½ (k_a/T²) α²,   Q_α = (Θ V − c_a δ̇) / T.

Its electrical power is V (C_b V̇ + Θ δ̇) = d/dt(½ C_b V²) + Θ V δ̇; the model has no electrical loss,
so the measure used is the *drive power* Θ V δ̇ (electrical power net of the blocked capacitance's
reactive charging power — what a charge-recovering driver must supply).

**DC motor + gear** (the Ch. 3 rotation stage, :mod:`flapopt.stage.plant`: the same equations and, via
:func:`flapopt.stage.wing_drive.dc_motor_from_stage`, the same parameters): motor angle N α, current i::

    L di/dt = V − R i − k_e N α̇,    ½ (J_rotor + J_gear) N² α̇²,   Q_α = e(P_em) N k_t i − b N² α̇,

plus an optional parallel torsion spring k_s on the wing axis (the drive train's elasticity). Its
electrical power is V i (copper loss R i² included; regenerative driver: negative power returns).

**Gear losses are losses in both power directions.** The gear efficiency η acts on the power flow
through the gear, P_em = N k_t i α̇ (the electromagnetic power at the wing's speed): motor → wing
(P_em > 0) the wing gets η P_em, wing → motor (P_em < 0) the motor gets η of the wing's power, i.e.
the wing gives P_em/η. Both are Q = η^s N k_t i with s = sign(P_em); the NLP needs derivatives, so s
is smoothed, e(P) = η^tanh(P/w) (:func:`gear_factor`, width w = ``DCMotor.gear_smoothing``, W). The
gear loss P_em (1 − e(P_em)) is then ≥ 0 at every instant (exactly 0 at P_em = 0), equal to the
sharp model's for |P_em| ≫ w; η = 1 gives e ≡ 1 and the old torque, exactly. Rotor inertia and
viscous friction are reflected without loss (as before): the efficiency acts on the electromagnetic
power only.
"""

from __future__ import annotations

import dataclasses
import math

import casadi as ca

from flapopt.errors import InputError

ASSUMED = ("assumption: a hawkmoth-scale bimorph, scaled from robobee-class values (u_max ≈ 75 mN, "
           "300 µm peak-to-peak stroke, T ≈ 2666 rad/m; robobee3d notes after Jafferis et al. 2016 and "
           "Doshi et al. 2015) so that it can carry the 47 mg wing; not a measured part")


def _positive(name: str, value, *, allow_zero: bool = False) -> None:
    ok = isinstance(value, int | float) and math.isfinite(value) and (value >= 0 if allow_zero else value > 0)
    if not ok:
        raise InputError(f"{name} must be a finite number {'>= 0' if allow_zero else '> 0'}, got {value!r}")


def _range(name: str, bounds) -> None:
    lo, hi = bounds
    if not (math.isfinite(lo) and math.isfinite(hi) and 0 < lo < hi):
        raise InputError(f"{name} must satisfy 0 < lo < hi (finite), got {bounds!r}")


@dataclasses.dataclass(frozen=True)
class LinearActuator:
    """A linear electromechanical (piezoelectric-bimorph class) actuator, SI.

    Attributes
    ----------
    mass : effective tip mass m_a (kg)
    damping : c_a (N·s/m)
    force_per_volt : Θ (N/V)
    voltage_max : |V| limit (V)
    stroke_max : |δ| limit (m, amplitude)
    stiffness_bounds : design range of k_a (N/m)
    transmission_bounds : design range of T (rad/m)
    source : str
    """

    mass: float = 1e-4
    damping: float = 0.0
    force_per_volt: float = 0.04
    voltage_max: float = 250.0
    stroke_max: float = 0.5e-3
    stiffness_bounds: tuple[float, float] = (10.0, 1e6)
    transmission_bounds: tuple[float, float] = (300.0, 3e4)
    source: str = ASSUMED

    def __post_init__(self):
        _positive("mass", self.mass, allow_zero=True)
        _positive("damping", self.damping, allow_zero=True)
        for name in ("force_per_volt", "voltage_max", "stroke_max"):
            _positive(name, getattr(self, name))
        _range("stiffness_bounds", self.stiffness_bounds)
        _range("transmission_bounds", self.transmission_bounds)


def linear_actuator_joint(stiffness, mass, damping, transmission, force) -> dict:
    """Roll-joint element of a linear actuator through α = T δ: (J, K, c, τ) = (m/T², k/T², c/T², F/T).

    Units: kg·m², N·m/rad, N·m·s/rad, N·m from N/m, kg, N·s/m, rad/m, N.
    """
    T2 = transmission * transmission
    return {"inertia": mass / T2, "stiffness": stiffness / T2, "damping": damping / T2, "torque": force / transmission}


@dataclasses.dataclass(frozen=True)
class DCMotor:
    """A brushed DC motor with gearhead and drive limits (SI, motor side).

    Attributes
    ----------
    resistance, inductance : R (Ω), L (H)
    torque_constant, back_emf_constant : k_t (N·m/A), k_e (V·s/rad)
    rotor_inertia, gear_inertia : kg·m² (motor side)
    viscous_friction : b (N·m·s/rad, motor side)
    gear_efficiency : η, applied to the power flow through the gear in both directions (module docstring)
    gear_smoothing : w (W), the power over which the efficiency's direction switch is smoothed
    voltage_max, current_max, current_continuous : V, A (peak), A (RMS)
    gear_ratio : N = motor speed / wing speed of the hardware (1: direct drive), used when the ratio is not
        designed
    gear_ratio_bounds : design range of N when the hardware has a gear to choose; None (default): N is fixed
        at ``gear_ratio`` (a co-design may not invent a perfect massless gear the drive does not have)
    spring_bounds : design range of the parallel spring k_s (N·m/rad)
    """

    resistance: float
    inductance: float
    torque_constant: float
    back_emf_constant: float
    rotor_inertia: float
    viscous_friction: float = 0.0
    gear_inertia: float = 0.0
    gear_efficiency: float = 1.0
    gear_smoothing: float = 1e-4
    voltage_max: float = 24.0
    current_max: float = 10.0
    current_continuous: float = 5.0
    gear_ratio: float = 1.0
    gear_ratio_bounds: tuple[float, float] | None = None
    spring_bounds: tuple[float, float] = (1e-6, 10.0)
    name: str = ""
    source: str = ""

    def __post_init__(self):
        for name in ("resistance", "inductance", "torque_constant", "back_emf_constant", "rotor_inertia",
                     "voltage_max", "current_max", "current_continuous"):
            _positive(name, getattr(self, name))
        _positive("viscous_friction", self.viscous_friction, allow_zero=True)
        _positive("gear_inertia", self.gear_inertia, allow_zero=True)
        _positive("gear_smoothing", self.gear_smoothing)
        if not (isinstance(self.gear_efficiency, int | float) and 0 < self.gear_efficiency <= 1):
            raise InputError(f"gear_efficiency must lie in (0, 1], got {self.gear_efficiency!r}")
        _positive("gear_ratio", self.gear_ratio)
        if self.gear_ratio_bounds is not None:
            _range("gear_ratio_bounds", self.gear_ratio_bounds)
        _range("spring_bounds", self.spring_bounds)


def gear_factor(motor: DCMotor, power):
    """e(P) = η^tanh(P/w): the gear's torque factor at electromagnetic power P (W); η = 1 gives 1.

    P > 0 (motor drives the wing): → η; P < 0 (the wing back-drives the motor): → 1/η; e(0) = 1.
    Written in CasADi operations (floats give a CasADi DM; ``float()`` it).
    """
    if motor.gear_efficiency == 1.0:
        return 1.0
    return ca.exp(math.log(motor.gear_efficiency) * ca.tanh(power / motor.gear_smoothing))


def gear_loss(motor: DCMotor, power):
    """P (1 − e(P)) ≥ 0 (W): the power the gear dissipates at electromagnetic power P (W)."""
    return power * (1.0 - gear_factor(motor, power))


def dc_motor_joint(motor: DCMotor, gear_ratio, current, spring=0.0, roll_rate=None) -> dict:
    """Roll-joint element of a geared DC motor: J = (J_r + J_g) N², K = k_s, c = b N², τ = e N k_t i.

    e = :func:`gear_factor` of the electromagnetic power N k_t i α̇ (``roll_rate`` α̇ needed when η < 1);
    η = 1: τ = N k_t i, the element of before. ``"em_power"``: N k_t i α̇ (None without ``roll_rate``).
    """
    N2 = gear_ratio * gear_ratio
    tau_em = gear_ratio * motor.torque_constant * current
    em = None if roll_rate is None else tau_em * roll_rate
    if motor.gear_efficiency == 1.0:
        torque = motor.gear_efficiency * tau_em
    elif em is None:
        raise InputError("dc_motor_joint needs roll_rate= when gear_efficiency < 1 (the loss depends on the "
                         "power direction)")
    else:
        torque = gear_factor(motor, em) * tau_em
    return {"inertia": (motor.rotor_inertia + motor.gear_inertia) * N2, "stiffness": spring,
            "damping": motor.viscous_friction * N2, "torque": torque, "em_power": em}


def dc_motor_current_rate(motor: DCMotor, voltage, current, roll_rate, gear_ratio):
    """di/dt = (V − R i − k_e N α̇) / L (A/s): the armature circuit of :mod:`flapopt.stage.plant`."""
    return (voltage - motor.resistance * current - motor.back_emf_constant * gear_ratio * roll_rate) / motor.inductance


def electrical_power(voltage, current):
    """V i (W)."""
    return voltage * current


def fourier_waveform(t, frequency, cos, sin, mean=0.0):
    """x(t) = mean + Σ_k a_k cos(2πk f t) + b_k sin(2πk f t) (a drive waveform; CasADi or floats)."""
    w = 2 * math.pi * frequency
    x = mean
    for k, (a, b) in enumerate(zip(cos, sin, strict=True), start=1):
        x = x + a * ca.cos(k * w * t) + b * ca.sin(k * w * t)
    return x
