"""Wing kinematics: Euler-angle rotation, angular velocity and angle profiles in time.

Conventions (seed Ch. 4, §4.1.2; ``docs/conventions.md``):

* roll α about the inertial X axis, then pitch β about the once-rotated y axis, then
  stroke deviation γ about the twice-rotated z axis (an intrinsic x–y–z sequence);
* ``v_wing = R v_inertial`` and ``v_inertial = Rᵀ v_wing`` (Eq. 4.3) with
  ``R = R_z(γ) R_y(β) R_x(α)`` (Eq. 4.4–4.5);
* the angular velocity in the wing frame is Eq. 4.2; the Ch. 2 variant (Eq. 2.1) is the
  angular velocity of the frame turned by α and β only, in which the small yaw γ acts
  as an in-plane displacement.

Every function here is written once with CasADi operations, so it accepts floats,
numpy arrays, ``casadi.DM``, ``SX`` or ``MX``; time derivatives of the angle profiles
come from CasADi's automatic differentiation, not from hand-written formulas.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable, Sequence

import casadi as ca
import numpy as np

from flapopt.errors import InputError, check_finite, check_positive

# --------------------------------------------------------------------------------------
# Rotations
# --------------------------------------------------------------------------------------


def rotation_x(a):
    """Passive rotation about x by ``a`` (Eq. 4.5, R_x'')."""
    c, s = ca.cos(a), ca.sin(a)
    return ca.vertcat(ca.horzcat(1, 0, 0), ca.horzcat(0, c, s), ca.horzcat(0, -s, c))


def rotation_y(b):
    """Passive rotation about y by ``b`` (Eq. 4.5, R_y')."""
    c, s = ca.cos(b), ca.sin(b)
    return ca.vertcat(ca.horzcat(c, 0, -s), ca.horzcat(0, 1, 0), ca.horzcat(s, 0, c))


def rotation_z(g):
    """Passive rotation about z by ``g`` (Eq. 4.5, R_z)."""
    c, s = ca.cos(g), ca.sin(g)
    return ca.vertcat(ca.horzcat(c, s, 0), ca.horzcat(-s, c, 0), ca.horzcat(0, 0, 1))


def rotation_matrix(alpha, beta, gamma):
    """R = R_z(γ) R_y(β) R_x(α) (Eq. 4.4), so that ``v_wing = R v_inertial``.

    Returns
    -------
    (3, 3) CasADi matrix of the type of the inputs.
    """
    return ca.mtimes([rotation_z(gamma), rotation_y(beta), rotation_x(alpha)])


def angular_velocity(angles, rates):
    """Angular velocity of the wing frame in wing coordinates (Eq. 4.2).

    Parameters
    ----------
    angles, rates : (3,)
        (α, β, γ) (rad) and (α̇, β̇, γ̇) (rad/s).

    Returns
    -------
    (3,) ``omega_wing`` = (ω_x, ω_y, ω_z) (rad/s).
    """
    _, b, g = angles[0], angles[1], angles[2]
    da, db, dg = rates[0], rates[1], rates[2]
    wx = da * ca.cos(b) * ca.cos(g) + db * ca.sin(g)
    wy = db * ca.cos(g) - da * ca.cos(b) * ca.sin(g)
    wz = dg + da * ca.sin(b)
    return ca.vertcat(wx, wy, wz)


def angular_velocity_ch2(angles, rates):
    """Angular velocity of the frame rotated by α and β only (Eq. 2.1), frame I''J''K''.

    γ does not enter: in the Ch. 2 model it is an in-plane displacement (Eq. 2.3).
    """
    b = angles[1]
    da, db = rates[0], rates[1]
    return ca.vertcat(da * ca.cos(b), db, da * ca.sin(b))


def angular_acceleration(angles, rates, accels, *, convention: str = "wing"):
    """Time derivative of the angular velocity (wing-frame components), by AD.

    Because the frame rotates with Ω, the derivative of the components equals the
    components of the derivative, so this is Ω̇ in the same frame.
    """
    th = ca.SX.sym("th", 3)
    dth = ca.SX.sym("dth", 3)
    d = ca.SX.sym("d", 3)
    om = angular_velocity(th, dth) if convention == "wing" else angular_velocity_ch2(th, dth)
    dom = ca.jtimes(om, ca.vertcat(th, dth), ca.vertcat(dth, d))
    fn = ca.Function("omega_dot", [th, dth, d], [dom])
    return fn(angles, rates, accels)


# --------------------------------------------------------------------------------------
# Angle profiles
# --------------------------------------------------------------------------------------


class AngleProfile:
    """A scalar angle as a function of time, θ(t) (rad).

    Contract: subclasses implement :meth:`expression` returning a CasADi expression of
    the time symbol ``t`` (s) and of the parameters they hold (which may themselves be
    CasADi symbols: decision variables of an NLP). Derivatives are taken by AD.
    """

    def expression(self, t):  # pragma: no cover - abstract
        raise NotImplementedError

    def derivatives(self, t):
        """(θ, θ̇, θ̈) as expressions of the symbol ``t``."""
        th = self.expression(t)
        dth = ca.jacobian(th, t)
        ddth = ca.jacobian(dth, t)
        return th, dth, ddth


@dataclasses.dataclass(frozen=True)
class Harmonic(AngleProfile):
    """θ(t) = offset + amplitude · sin(ω t + phase), ω = 2π·frequency (the seed's form).

    Parameters
    ----------
    amplitude : float or casadi symbol
        (rad)
    phase : float or casadi symbol
        (rad)
    frequency : float or casadi symbol
        (Hz)
    offset : float or casadi symbol
        (rad)
    """

    amplitude: object
    phase: object = 0.0
    frequency: object = 25.0
    offset: object = 0.0

    def __post_init__(self):
        check_finite("amplitude", self.amplitude)
        check_finite("phase", self.phase)
        check_positive("frequency", self.frequency)
        check_finite("offset", self.offset)

    def expression(self, t):
        w = 2.0 * math.pi * self.frequency
        return self.offset + self.amplitude * ca.sin(w * t + self.phase)


@dataclasses.dataclass(frozen=True)
class Fourier(AngleProfile):
    """θ(t) = a₀ + Σ_k [a_k cos(kωt) + b_k sin(kωt)], k = 1..K (truncated Fourier series).

    Parameters
    ----------
    cos_coeffs, sin_coeffs : sequences of length K (rad)
    frequency : float (Hz)
    mean : float (rad)
    """

    cos_coeffs: Sequence
    sin_coeffs: Sequence
    frequency: object = 25.0
    mean: object = 0.0

    def __post_init__(self):
        if len(self.cos_coeffs) != len(self.sin_coeffs):
            raise InputError(
                f"cos_coeffs and sin_coeffs must have the same length (got {len(self.cos_coeffs)} "
                f"and {len(self.sin_coeffs)})"
            )
        check_positive("frequency", self.frequency)

    @property
    def n_harmonics(self) -> int:
        return len(self.cos_coeffs)

    def expression(self, t):
        w = 2.0 * math.pi * self.frequency
        th = self.mean
        for k, (ak, bk) in enumerate(zip(self.cos_coeffs, self.sin_coeffs, strict=True), start=1):
            th = th + ak * ca.cos(k * w * t) + bk * ca.sin(k * w * t)
        return th

    @classmethod
    def from_harmonic(cls, h: Harmonic, n_harmonics: int = 1) -> Fourier:
        """The same harmonic as a K-term series (higher terms zero): a start for Fourier problems."""
        c = [0.0] * n_harmonics
        s = [0.0] * n_harmonics
        c[0] = h.amplitude * math.sin(h.phase)
        s[0] = h.amplitude * math.cos(h.phase)
        return cls(c, s, h.frequency, h.offset)


@dataclasses.dataclass(frozen=True)
class Expression(AngleProfile):
    """Any user function ``fun(t) -> CasADi expression`` (rad), e.g. ``lambda t: 0.2*ca.tanh(5*ca.sin(t))``."""

    fun: Callable

    def expression(self, t):
        return self.fun(t)


@dataclasses.dataclass(frozen=True)
class Constant(AngleProfile):
    value: object = 0.0

    def expression(self, t):
        return self.value + 0.0 * t


@dataclasses.dataclass(frozen=True)
class Kinematics:
    """Roll, pitch and stroke-deviation profiles of one wing over time.

    Parameters
    ----------
    roll, pitch, deviation : AngleProfile
        α(t), β(t), γ(t).
    frequency : float
        Flapping frequency f (Hz): sets the wingbeat period 1/f.
    """

    roll: AngleProfile
    pitch: AngleProfile
    deviation: AngleProfile = Constant(0.0)
    frequency: float = 25.0

    def __post_init__(self):
        check_positive("frequency", self.frequency)

    @property
    def period(self) -> float:
        return 1.0 / self.frequency

    @classmethod
    def harmonic(cls, *, roll_amplitude, pitch_amplitude, pitch_phase=0.5 * math.pi,
                 deviation_amplitude=0.0, deviation_phase=0.0, roll_phase=0.0,
                 frequency=25.0) -> Kinematics:
        """The seed's harmonic kinematics n = n₀ sin(ωt + φ_n) (§4.2.1), angles in rad, f in Hz."""
        return cls(
            Harmonic(roll_amplitude, roll_phase, frequency),
            Harmonic(pitch_amplitude, pitch_phase, frequency),
            Harmonic(deviation_amplitude, deviation_phase, frequency),
            frequency,
        )

    def symbolic(self, t):
        """(angles, rates, accels), each (3,) expressions of the time symbol ``t``."""
        parts = [p.derivatives(t) for p in (self.roll, self.pitch, self.deviation)]
        ang = ca.vertcat(*[p[0] for p in parts])
        rate = ca.vertcat(*[p[1] for p in parts])
        acc = ca.vertcat(*[p[2] for p in parts])
        return ang, rate, acc

    def function(self) -> ca.Function:
        """``Function('kinematics', [t], [angles, rates, accels])`` (requires numeric parameters)."""
        t = ca.SX.sym("t")
        ang, rate, acc = self.symbolic(t)
        return ca.Function("kinematics", [t], [ang, rate, acc], ["t"], ["angles", "rates", "accels"])

    def evaluate(self, t: np.ndarray) -> dict[str, np.ndarray]:
        """Numeric angles, rates, accelerations (N, 3) at times ``t`` (N,) (s)."""
        t = np.atleast_1d(np.asarray(t, dtype=float))
        f = self.function().map(t.size)
        ang, rate, acc = f(t[None, :])
        return {"angles": np.asarray(ang).T, "rates": np.asarray(rate).T, "accels": np.asarray(acc).T}


def wingbeat_times(frequency: float, n: int = 1000, *, periods: float = 1.0) -> np.ndarray:
    """n evenly spaced times over ``periods`` wingbeats, endpoint excluded (s).

    Excluding the endpoint makes the plain mean an exact periodic trapezoid rule.
    """
    check_positive("frequency", frequency, allow_symbolic=False)
    return np.arange(n) * (periods / frequency) / n
