"""Free flight: a rigid body with 6 DOF and two flapping wings (rigid or modal), one CasADi model.

The body (:class:`~flapopt.model.body.Body`) is free; each wing turns about its hinge by its prescribed
Euler angles relative to the body (Eq. 4.2–4.5) and, if elastic, deforms in its modes (Ch. 5 wing-fixed
frame, Eq. 2.6–2.12 / 5.1). The body's motion enters each wing's velocity, so the aerodynamic
(:class:`~flapopt.model.strip_aero.StripAero`) and inertial loads see it. Frames, signs and the mirror
are in ``docs/free_flight.md``; in short (all SI):

* inertial frame N: Z_N down (gravity g e_Z), the body frame B (front–right–down) coincides with N at
  the identity attitude; the stroke frame of the right wing is the seed's XYZ, fixed to the body,
  ``v_body = BODY_FROM_STROKE v_stroke``; the wing frame is ``v_wing = R(θ) v_stroke`` (Eq. 4.3–4.5);
* attitude: unit quaternion q = (q₀, q₁, q₂, q₃), scalar first, body → inertial, ``v_N = C(q) v_B``,
  q̇ = ½ q ⊗ (0, ω_B) (keeps |q| exactly; C(q) is written for q/|q|, so it is a rotation for any q ≠ 0);
* left wing: the mirror image of the right wing through the sagittal plane X_B–Z_B. A left-wing point
  with wing coordinates ρ at angles θ_L sits at ``h_L + S A(θ_L) ρ``, S = diag(1, −1, 1), A = BODY_FROM_STROKE
  Rᵀ; equal angles on both sides are a mirror-symmetric wingbeat.

**Formulation (derived once, by AD).** Lagrange's equations in the body's quasi-velocities
ν = (v, ω) (the body-frame velocity of O and the angular velocity: the Euler–Poincaré / Kirchhoff
form), ordinary Lagrange equations for the modes q and the prescribed angles θ:

    T = ½ m_b |v + ω × c|² + ½ ωᵀ J_b ω + Σ_wings T_w,
    T_w = ½ m_w |u₀|² + u₀ · (Ω × s(q) + ṡ(q̇)) + T_rot(Ω, q, q̇),
    u₀ = Aᵀ (v + ω × h),   Ω = Ω_rel(θ, θ̇) (Eq. 4.2) + Aᵀ ω,   s(q) = (∫x dm, ∫y dm, Σ c_k q_k),

T_rot the Ch. 5 wing energy of :func:`flapopt.model.structure.kinetic_energy` evaluated with the
wing's inertial Ω (at θ = 0 Eq. 4.2 is Ω = θ̇, and the Ch. 5 T depends on θ only through Ω), and
c_k = ∫φ_k dm the modes' first moments. With p = ∂T/∂v, h = ∂T/∂ω:

    d/dt p + ω × p         = F_aero + F_grav
    d/dt h + ω × h + v × p = M_aero + M_grav                          (about O)
    d/dt ∂T/∂q̇ − ∂T/∂q + ω_k² q + 2ζ_kω_k q̇ = Q_grav,q                 (each wing; air does not load modes)
    τ = d/dt ∂T/∂θ̇ − ∂T/∂θ − Q_aero,θ − Q_grav,θ                      (joint torques of the drives)

The generalised aerodynamic forces come from the virtual power P_aero = F·u₀ + M·Ω of each wing's
strip loads (force and moment about its hinge, wing frame), the gravity forces from g_B · p (the
power of gravity). Added mass makes the loads linear in the unknown accelerations (v̇, ω̇, q̈): the
system is linear in them and solved symbolically. ``tests/test_free_flight_model.py`` checks it against
an independent Newton–Euler computation with explicit wing momentum rates (numpy).
"""

from __future__ import annotations

import dataclasses
import math

import casadi as ca
import numpy as np

from flapopt.errors import InputError, check_finite, check_int_range, check_positive
from flapopt.model.aero import AeroCoefficients
from flapopt.model.body import BODY_FROM_STROKE, SAGITTAL_MIRROR, Body
from flapopt.model.constants import G
from flapopt.model.kinematics import Kinematics, angular_velocity, rotation_matrix
from flapopt.model.strip_aero import StripAero
from flapopt.model.structure import kinetic_energy
from flapopt.model.wing import Planform, SemiEllipse, Wing

BEAM_MODE_CENTROID = 0.6553595655420735
"""∫ r φ c dr / (∫ φ c dr R) of the first clamped-free beam mode on the semi-elliptic chord: the default
c_k = a_k,y / (0.655 R) assumes a chordwise-rigid first bending mode (as ``design.passive_pitch``)."""
SIDES = ("right", "left")
INPUTS = ("x", "theta_right", "dtheta_right", "ddtheta_right", "theta_left", "dtheta_left", "ddtheta_left",
          "omega_n", "zeta")
OUTPUTS = (
    "xdot", "force_body", "moment_body", "force_aero_body", "moment_aero_body", "force_wing_inertial_body",
    "moment_wing_inertial_body", "force_gravity_body", "moment_gravity_body",
    "force_aero_right_wing", "moment_aero_right_wing", "force_aero_left_wing", "moment_aero_left_wing",
    "omega_right_wing", "omega_left_wing", "hinge_velocity_right_wing", "hinge_velocity_left_wing",
    "torque_right", "torque_left", "p_drive_right", "p_drive_left", "p_aero_right", "p_aero_left", "p_damping",
    "energy", "energy_rate", "momentum_inertial", "angular_momentum_inertial",
)


# --------------------------------------------------------------------------------------
# Attitude
# --------------------------------------------------------------------------------------


def skew(v):
    """[v]× (3, 3), so that ``skew(a) @ b = a × b``."""
    return ca.vertcat(ca.horzcat(0, -v[2], v[1]), ca.horzcat(v[2], 0, -v[0]), ca.horzcat(-v[1], v[0], 0))


def quaternion_matrix(q):
    """C(q) (3, 3), body → inertial (``v_inertial = C v_body``), for q = (q₀, q₁, q₂, q₃) scalar first.

    C = I + 2 (q₀ [q_v]× + [q_v]×²) / |q|²: the rotation of the unit quaternion q/|q|, orthogonal for any q ≠ 0.
    """
    qv = ca.vertcat(q[1], q[2], q[3])
    K = skew(qv)
    return ca.DM.eye(3) + 2.0 * (q[0] * K + ca.mtimes(K, K)) / ca.sumsqr(q)


def quaternion_rate(q, omega_body, gain: float = 0.0):
    """q̇ = ½ q ⊗ (0, ω_B) + k (1 − |q|²) q (4,): the first term keeps |q| exactly, the optional gain k (1/s)
    makes |q| = 1 attracting (Baumgarte) for long integrations."""
    w = omega_body
    qd = 0.5 * ca.vertcat(-q[1] * w[0] - q[2] * w[1] - q[3] * w[2],
                          q[0] * w[0] + q[2] * w[2] - q[3] * w[1],
                          q[0] * w[1] + q[3] * w[0] - q[1] * w[2],
                          q[0] * w[2] + q[1] * w[1] - q[2] * w[0])
    return qd + gain * (1.0 - ca.sumsqr(q)) * q if gain else qd


def normalise_quaternion(q) -> np.ndarray:
    """q / |q| with the sign making q₀ ≥ 0 (the same rotation), numpy (4,)."""
    q = np.asarray(q, float).ravel()
    n = float(np.linalg.norm(q))
    if q.shape != (4,) or not np.isfinite(n) or n == 0:
        raise InputError(f"quaternion must be 4 finite numbers, not all zero, got {q.tolist()}")
    return q / n if q[0] >= 0 else -q / n


def quaternion_from_euler(yaw: float, pitch: float, roll: float) -> np.ndarray:
    """Unit quaternion of the aerospace z–y–x sequence (yaw ψ about Z, pitch θ about Y', roll φ about X''), rad."""
    cy, sy = math.cos(0.5 * yaw), math.sin(0.5 * yaw)
    cp, sp = math.cos(0.5 * pitch), math.sin(0.5 * pitch)
    cr, sr = math.cos(0.5 * roll), math.sin(0.5 * roll)
    return np.array([cr * cp * cy + sr * sp * sy, sr * cp * cy - cr * sp * sy,
                     cr * sp * cy + sr * cp * sy, cr * cp * sy - sr * sp * cy])


def euler_from_quaternion(q) -> np.ndarray:
    """(yaw, pitch, roll) (rad) of :func:`quaternion_from_euler` from a quaternion (for reports; singular at
    pitch = ±90°, which the state never uses)."""
    q0, q1, q2, q3 = normalise_quaternion(q)
    roll = math.atan2(2 * (q0 * q1 + q2 * q3), 1 - 2 * (q1 * q1 + q2 * q2))
    pitch = math.asin(max(-1.0, min(1.0, 2 * (q0 * q2 - q3 * q1))))
    yaw = math.atan2(2 * (q0 * q3 + q1 * q2), 1 - 2 * (q2 * q2 + q3 * q3))
    return np.array([yaw, pitch, roll])


# --------------------------------------------------------------------------------------
# Wing mass data
# --------------------------------------------------------------------------------------


def planform_first_moment(planform: Planform, mass: float) -> np.ndarray:
    """(∫x dm, ∫y dm) (kg·m) of a uniform plate of ``mass`` (kg) on ``planform`` (the density of
    :meth:`flapopt.model.wing.MassProperties.from_planform`)."""
    sigma = mass / planform.area
    if isinstance(planform, SemiEllipse):
        return np.array([mass * planform.offset_x, sigma * planform.chord_moment(1, 1)])
    c, xm = planform.chord, planform.mid_chord
    return np.array([sigma * planform.integrate(lambda r: c(r) * xm(r)), sigma * planform.chord_moment(1, 1)])


@dataclasses.dataclass(frozen=True)
class WingMassData:
    """What the free-flight Lagrangian needs of one wing (SI, wing frame, about its hinge).

    Attributes
    ----------
    mass : kg
    first_moment : (2,) (∫x dm, ∫y dm), kg·m
    inertia : (4,) (I_xx, I_yy, I_xy, I_zz), kg·m² (Eq. 4.8)
    a : (n, 2) a_k (Eq. 2.11), √kg·m
    modal_first_moment : (n,) c_k = ∫φ_k dm, √kg
    """

    mass: float
    first_moment: np.ndarray
    inertia: np.ndarray
    a: np.ndarray
    modal_first_moment: np.ndarray

    @classmethod
    def from_wing(cls, wing: Wing, first_moment=None, modal_first_moment=None) -> WingMassData:
        """From a :class:`~flapopt.model.wing.Wing`. Defaults: the uniform-plate first moment
        (:func:`planform_first_moment`) and c_k = a_k,y / (:data:`BEAM_MODE_CENTROID` R) — both assumptions;
        pass measured or FE values where known. Σ c_k² ≤ m_w (Bessel, mass-normalised modes) is checked."""
        m = wing.mass
        n = 0 if wing.modes is None else wing.modes.n_modes
        s = planform_first_moment(wing.planform, m.mass) if first_moment is None else first_moment
        s = np.asarray(s, float)
        if s.shape != (2,):
            raise InputError(f"first_moment must be (∫x dm, ∫y dm), shape (2,), got {s.shape}")
        check_finite("first_moment", s, allow_symbolic=False)
        a = np.zeros((0, 2)) if n == 0 else np.asarray(wing.modes.a, float).reshape(n, 2)
        if modal_first_moment is None:
            c = a[:, 1] / (BEAM_MODE_CENTROID * wing.planform.span)
        else:
            c = np.atleast_1d(np.asarray(modal_first_moment, float))
        if c.shape != (n,):
            raise InputError(f"modal_first_moment must have {n} entries (one per mode), got shape {c.shape}")
        check_finite("modal_first_moment", c, allow_symbolic=False)
        if float(np.sum(c * c)) > m.mass * (1.0 + 1e-12):
            raise InputError(f"modal_first_moment: sum c_k^2 = {float(np.sum(c * c)):.4g} kg exceeds the wing mass "
                             f"{m.mass:.4g} kg (impossible for mass-normalised modes)")
        return cls(float(m.mass), s, np.array([m.I_xx, m.I_yy, m.I_xy, m.I_zz]), a, c)


# --------------------------------------------------------------------------------------
# The model
# --------------------------------------------------------------------------------------


class FreeFlightModel:
    """Body + two mirror-image wings in free flight, at one instant (module docstring).

    Parameters
    ----------
    wing : Wing
        The right wing (rigid or with n modes); the left wing is its mirror image.
    body : Body
    coefficients : AeroCoefficients, optional
        ``fluid_density = 0`` is vacuum.
    gravity : float
        g (m/s²) along +Z_N (down); 0 switches gravity off.
    order : int
        Gauss–Legendre nodes over the span of the strip aerodynamics (:class:`StripAero`).
    added_mass, rotational_damping, eps, reference_x
        As :class:`~flapopt.model.strip_aero.StripAero`.
    first_moment, modal_first_moment
        As :meth:`WingMassData.from_wing`.
    quaternion_gain : float
        k (1/s) of :func:`quaternion_rate`, default 0.

    Attributes
    ----------
    n_modes : int
        n per wing.
    nx : int
        13 + 4n; the state x = (``position_inertial`` (3) m, of O in N; ``quaternion`` (4); ``velocity_body``
        (3) m/s, of O, body components; ``omega_body`` (3) rad/s; ``q_right``, ``dq_right``, ``q_left``,
        ``dq_left`` (n each) √kg·m, √kg·m/s), :attr:`slices`.
    function : casadi.Function
        Inputs :data:`INPUTS` (x; per wing θ, θ̇, θ̈ (3) rad, rad/s, rad/s² relative to the body; ``omega_n`` (n)
        rad/s, ``zeta`` (n), both wings), outputs :data:`OUTPUTS`: ``xdot``; the loads on the fuselage
        (body frame, N and N·m about O): ``force_body`` = aero + wing inertial reactions + gravity (body and
        wings), and each part; each wing's aero loads about its hinge (its wing frame), its Ω and hinge
        velocity (wing frame); ``torque_*`` (3) N·m the drives apply on (α, β, γ); powers (W): ``p_drive_*``
        = τ·θ̇, ``p_aero_*`` = F·u₀ + M·Ω (< 0: dissipation), ``p_damping`` (modal); ``energy`` (T, V_elastic,
        V_gravity) J and ``energy_rate`` d(T + V)/dt W (AD along xdot); ``momentum_inertial`` (kg·m/s) and
        ``angular_momentum_inertial`` (kg·m²/s, about the origin of N), body + wings.
    dynamics : casadi.Function
        The same inputs, output ``xdot`` only.
    """

    def __init__(self, wing: Wing, body: Body, coefficients: AeroCoefficients | None = None, *,
                 gravity: float = G, order: int = 24, added_mass: bool = True, rotational_damping: bool = True,
                 eps: float = 1e-6, reference_x: float = 0.0, first_moment=None, modal_first_moment=None,
                 quaternion_gain: float = 0.0):
        if not isinstance(wing, Wing):
            raise InputError(f"wing must be a flapopt.model.wing.Wing, got {type(wing).__name__}")
        if not isinstance(body, Body):
            raise InputError(f"body must be a flapopt.model.body.Body, got {type(body).__name__}")
        check_positive("gravity", gravity, allow_zero=True, allow_symbolic=False)
        check_positive("quaternion_gain", quaternion_gain, allow_zero=True, allow_symbolic=False)
        check_int_range("order", order, 2, 400)
        self.wing, self.body = wing, body
        self.coefficients = coefficients if coefficients is not None else AeroCoefficients()
        self.gravity = float(gravity)
        self.quaternion_gain = float(quaternion_gain)
        self.aero = StripAero(wing.planform, self.coefficients, order=order, added_mass=added_mass,
                              rotational_damping=rotational_damping, eps=eps, reference_x=reference_x)
        self.mass_data = WingMassData.from_wing(wing, first_moment, modal_first_moment)
        self.n_modes = n = self.mass_data.a.shape[0]
        self.nx = 13 + 4 * n
        names = [("position_inertial", 3), ("quaternion", 4), ("velocity_body", 3), ("omega_body", 3),
                 ("q_right", n), ("dq_right", n), ("q_left", n), ("dq_left", n)]
        self.slices, i = {}, 0
        for nm, k in names:
            self.slices[nm] = slice(i, i + k)
            i += k
        self.function, self.dynamics = self._build()

    @property
    def total_mass(self) -> float:
        """Fuselage + two wings (kg)."""
        return self.body.mass + 2.0 * self.mass_data.mass

    def modal_parameters(self) -> tuple[np.ndarray, np.ndarray]:
        """(ω_k, ζ_k) of the wing's modes (empty for a rigid wing)."""
        if self.wing.modes is None:
            return np.zeros(0), np.zeros(0)
        return self.wing.modes.natural_frequency, self.wing.modes.damping_ratio

    # -- one wing, in its own (for the left wing: mirrored) body coordinates -----------------------
    def _wing(self, v, w, hinge, th, dth, q, dq):
        md = self.mass_data
        A = ca.mtimes(ca.DM(BODY_FROM_STROKE), rotation_matrix(th[0], th[1], th[2]).T)  # wing -> body
        u0 = ca.mtimes(A.T, v + ca.cross(w, ca.DM(hinge)))
        Om = angular_velocity(th, dth) + ca.mtimes(A.T, w)
        cq = ca.dot(ca.DM(md.modal_first_moment), q) if self.n_modes else 0
        cdq = ca.dot(ca.DM(md.modal_first_moment), dq) if self.n_modes else 0
        s = ca.vertcat(md.first_moment[0], md.first_moment[1], cq)
        sd = ca.vertcat(0, 0, cdq)
        a = ca.DM(md.a) if self.n_modes else ca.SX(0, 2)
        T_rot = kinetic_energy("wing", ca.SX.zeros(3), Om, q, dq, a, ca.DM(md.inertia))
        T = 0.5 * md.mass * ca.sumsqr(u0) + ca.dot(u0, ca.cross(Om, s) + sd) + T_rot
        first = md.mass * ca.DM(hinge) + ca.mtimes(A, s)  # ∫ p dm about O, body components
        return {"T": T, "u0": u0, "Om": Om, "first": first}

    def _build(self) -> tuple[ca.Function, ca.Function]:
        n, b = self.n_modes, self.body
        x = ca.SX.sym("x", self.nx)
        sl = self.slices
        r_N, quat, v, w = x[sl["position_inertial"]], x[sl["quaternion"]], x[sl["velocity_body"]], x[sl["omega_body"]]
        q = {"right": x[sl["q_right"]], "left": x[sl["q_left"]]}
        dq = {"right": x[sl["dq_right"]], "left": x[sl["dq_left"]]}
        th = {s: ca.SX.sym(f"theta_{s}", 3) for s in SIDES}
        dth = {s: ca.SX.sym(f"dtheta_{s}", 3) for s in SIDES}
        ddth = {s: ca.SX.sym(f"ddtheta_{s}", 3) for s in SIDES}
        wn, zeta = ca.SX.sym("omega_n", n), ca.SX.sym("zeta", n)
        vd, wd = ca.SX.sym("vdot", 3), ca.SX.sym("wdot", 3)
        ddq = {s: ca.SX.sym(f"ddq_{s}", n) for s in SIDES}
        C = quaternion_matrix(quat)
        g_B = ca.mtimes(C.T, ca.DM([0.0, 0.0, self.gravity]))
        Sm = ca.DM(SAGITTAL_MIRROR)
        hinge = {"right": b.hinge_right_body, "left": SAGITTAL_MIRROR @ b.hinge_left_body}
        # each wing sees the body velocities of its own side: the left wing those of the mirror image
        side_v = {"right": (v, w), "left": (ca.mtimes(Sm, v), -ca.mtimes(Sm, w))}
        wings = {s: self._wing(*side_v[s], hinge[s], th[s], dth[s], q[s], dq[s]) for s in SIDES}
        c_b, J_b = ca.DM(b.com_body), ca.DM(b.inertia_body)
        T_b = 0.5 * b.mass * ca.sumsqr(v + ca.cross(w, c_b)) + 0.5 * ca.dot(w, ca.mtimes(J_b, w))
        T_w = wings["right"]["T"] + wings["left"]["T"]
        T = T_b + T_w
        z = ca.vertcat(v, w, *[ca.vertcat(th[s], dth[s], q[s], dq[s]) for s in SIDES])
        zd = ca.vertcat(vd, wd, *[ca.vertcat(dth[s], ddth[s], dq[s], ddq[s]) for s in SIDES])

        def D(e):
            return ca.jtimes(e, z, zd)

        nu = ca.vertcat(v, w)
        # aerodynamics: strip loads of each wing, generalised forces by virtual power F·u0 + M·Ω
        Q_a_nu = ca.SX.zeros(6)
        Q_a_th, loads, p_aero = {}, {}, {}
        for s in SIDES:
            u0, Om = wings[s]["u0"], wings[s]["Om"]
            a0 = D(u0) + ca.cross(Om, u0)
            F, M = self.aero.loads(u0, a0, Om, D(Om))
            loads[s] = (F, M)
            Q_a_nu += ca.mtimes(ca.jacobian(u0, nu).T, F) + ca.mtimes(ca.jacobian(Om, nu).T, M)
            Q_a_th[s] = ca.mtimes(ca.jacobian(Om, dth[s]).T, M)
            p_aero[s] = ca.dot(F, u0) + ca.dot(M, Om)
        # gravity: generalised forces from its power g_B · p (p = ∫ v dm, body components)
        p, h = ca.gradient(T, v), ca.gradient(T, w)
        P_g = ca.dot(g_B, p)
        Q_g_nu = ca.gradient(P_g, nu)
        res = [D(p) + ca.cross(w, p) - Q_a_nu[:3] - Q_g_nu[:3],
               D(h) + ca.cross(w, h) + ca.cross(v, p) - Q_a_nu[3:] - Q_g_nu[3:]]
        if n:
            for s in SIDES:
                res.append(D(ca.gradient(T, dq[s])) - ca.gradient(T, q[s]) + wn**2 * q[s]
                           + 2.0 * zeta * wn * dq[s] - ca.gradient(P_g, dq[s]))
        tau = {s: D(ca.gradient(T, dth[s])) - ca.gradient(T, th[s]) - Q_a_th[s] - ca.gradient(P_g, dth[s])
               for s in SIDES}
        unknown = ca.vertcat(vd, wd, ddq["right"], ddq["left"])
        resid = ca.vertcat(*res)
        Mm = ca.jacobian(resid, unknown)
        r0 = ca.substitute(resid, unknown, ca.SX.zeros(unknown.numel()))
        # symmetric scaling D M D (m, m L, m L², √m, √m L, 1 → O(1)) before the symbolic QR: unscaled,
        # the mass matrix of a hawkmoth with modes has cond ~ 1e7 and the symbolic solve loses digits
        sm, L = math.sqrt(self.total_mass), self.wing.planform.span
        Dg = ca.DM([1 / sm] * 3 + [1 / (sm * L)] * 3 + [1.0] * (2 * n))
        Dm = ca.diag(Dg)
        sol = Dg * ca.solve(ca.mtimes([Dm, Mm, Dm]), -Dg * r0)
        # loads on the fuselage: aero + gravity + the wings' inertial reactions −(d/dt of their momenta)
        p_w, h_w = ca.gradient(T_w, v), ca.gradient(T_w, w)
        f_wi = -(D(p_w) + ca.cross(w, p_w))
        m_wi = -(D(h_w) + ca.cross(w, h_w) + ca.cross(v, p_w))
        # energy and momenta
        first_B = b.mass * c_b + wings["right"]["first"] + ca.mtimes(Sm, wings["left"]["first"])
        V_el = 0.5 * sum(ca.sum1(wn**2 * q[s] ** 2) for s in SIDES) if n else ca.SX(0)
        V_g = -self.gravity * (self.total_mass * r_N[2]) - ca.dot(g_B, first_B)
        E = T + V_el + V_g
        p_damp = sum(ca.sum1(2.0 * zeta * wn * dq[s] ** 2) for s in SIDES) if n else ca.SX(0)
        P_N = ca.mtimes(C, p)
        H_N = ca.mtimes(C, h) + ca.cross(r_N, P_N)
        qdot = quaternion_rate(quat, w, self.quaternion_gain)
        xdot = ca.vertcat(ca.mtimes(C, v), qdot, vd, wd, *[ca.vertcat(dq[s], ddq[s]) for s in SIDES])
        outs = [xdot, Q_a_nu[:3] + Q_g_nu[:3] + f_wi, Q_a_nu[3:] + Q_g_nu[3:] + m_wi, Q_a_nu[:3], Q_a_nu[3:],
                f_wi, m_wi, Q_g_nu[:3], Q_g_nu[3:], *loads["right"], *loads["left"],
                wings["right"]["Om"], wings["left"]["Om"], wings["right"]["u0"], wings["left"]["u0"],
                tau["right"], tau["left"], ca.dot(tau["right"], dth["right"]), ca.dot(tau["left"], dth["left"]),
                p_aero["right"], p_aero["left"], p_damp, ca.vertcat(T, V_el, V_g), ca.SX(0), P_N, H_N]
        outs = ca.substitute(outs, [unknown], [sol])
        # d(T + V)/dt along the solved motion (AD): T, V depend on x and on the prescribed angles
        xs = ca.vertcat(x, *[ca.vertcat(th[s], dth[s]) for s in SIDES])
        xs_dot = ca.vertcat(outs[0], *[ca.vertcat(dth[s], ddth[s]) for s in SIDES])
        outs[OUTPUTS.index("energy_rate")] = ca.jtimes(E, xs, xs_dot)
        outs = ca.cse(outs)
        ins = [x, th["right"], dth["right"], ddth["right"], th["left"], dth["left"], ddth["left"], wn, zeta]
        return (ca.Function("free_flight", ins, outs, list(INPUTS), list(OUTPUTS)),
                ca.Function("free_flight_dynamics", ins, [outs[0]], list(INPUTS), ["xdot"]))

    # -- conveniences ---------------------------------------------------------------------------
    def state(self, *, position_inertial=(0, 0, 0), quaternion=(1, 0, 0, 0), velocity_body=(0, 0, 0),
              omega_body=(0, 0, 0), q_right=None, dq_right=None, q_left=None, dq_left=None) -> np.ndarray:
        """The state vector x (nx,) from its named parts (defaults: at rest, identity attitude, modes at 0)."""
        x = np.zeros(self.nx)
        parts = {"position_inertial": position_inertial, "quaternion": quaternion, "velocity_body": velocity_body,
                 "omega_body": omega_body, "q_right": q_right, "dq_right": dq_right, "q_left": q_left,
                 "dq_left": dq_left}
        for name, val in parts.items():
            if val is None:
                continue
            sl = self.slices[name]
            arr = np.atleast_1d(np.asarray(val, float))
            if arr.shape != (sl.stop - sl.start,):
                raise InputError(f"{name} must have {sl.stop - sl.start} entries, got shape {arr.shape}")
            check_finite(name, arr, allow_symbolic=False)
            x[sl] = arr
        x[self.slices["quaternion"]] = normalise_quaternion(x[self.slices["quaternion"]])
        return x

    def evaluate(self, x, right, left, omega_n=None, zeta=None) -> dict[str, np.ndarray]:
        """Numeric outputs at one instant.

        Parameters
        ----------
        x : (nx,) state
        right, left : tuples (θ, θ̇, θ̈) of (3,) arrays (rad, rad/s, rad/s²)
        omega_n, zeta : (n,), default the wing's modes

        Returns
        -------
        dict name -> 1-D array (:data:`OUTPUTS`).
        """
        x = np.asarray(x, float).ravel()
        if x.shape != (self.nx,):
            raise InputError(f"x must have {self.nx} entries (13 + 4 n), got {x.size}")
        for name, kin in (("right", right), ("left", left)):
            if len(kin) != 3 or any(np.shape(k) != (3,) for k in kin):
                raise InputError(f"{name} must be (theta, dtheta, ddtheta), each 3 numbers")
            check_finite(name, np.asarray(kin, float), allow_symbolic=False)
        w0, z0 = self.modal_parameters()
        wn = w0 if omega_n is None else np.broadcast_to(np.asarray(omega_n, float), (self.n_modes,))
        zt = z0 if zeta is None else np.broadcast_to(np.asarray(zeta, float), (self.n_modes,))
        res = self.function(x, *right, *left, wn, zt)
        return {k: np.asarray(v, float).ravel() for k, v in zip(OUTPUTS, res, strict=True)}

    def rhs(self, right: Kinematics, left: Kinematics, omega_n=None, zeta=None) -> ca.Function:
        """``Function('rhs', [t, x], [xdot])`` for prescribed kinematics of both wings (numeric parameters)."""
        if not isinstance(right, Kinematics) or not isinstance(left, Kinematics):
            raise InputError("right and left must be flapopt.model.kinematics.Kinematics")
        t, x = ca.SX.sym("t"), ca.SX.sym("x", self.nx)
        w0, z0 = self.modal_parameters()
        wn = ca.DM(w0 if omega_n is None else omega_n)
        zt = ca.DM(z0 if zeta is None else zeta)
        xdot = self.dynamics(x, *right.symbolic(t), *left.symbolic(t), wn, zt)
        return ca.Function("rhs", [t, x], [xdot], ["t", "x"], ["xdot"])
