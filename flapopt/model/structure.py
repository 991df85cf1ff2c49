"""Wing inertia: the rigid wing (Eq. 4.7–4.10) and the modal elastic wing (Ch. 2, Ch. 5).

The modal equations of motion are not typed in: they are derived here from the kinetic
and potential energies (Eq. 2.6–2.10 with the modal expansion 2.8) by Lagrange's
equation with CasADi AD, for both frame conventions:

``"wing"`` (Ch. 5, Eq. 5.1)
    the frame is fixed to the wing (α, β, γ all rotate it, Ω of Eq. 4.2),
    ``R_n = r₁ + W e_z``;
``"ch2"`` (Ch. 2, Eq. 2.14)
    the frame turns with α, β only (Ω of Eq. 2.1) and the small yaw γ displaces each
    point in-plane, ``R_n = r₁ + γ (−y, x, 0) + W e_z`` (Eq. 2.2–2.4).

With mass-normalised modes the energies need only the in-plane second moments of the
wing, the vectors a_k (b_k = a_k turned by 90°) and ω_k:

T = ½ ∫ |Ṙ_n|² dm,   V = ½ Σ ω_k² q_k²,   damping force −2 ζ_k ω_k q̇_k.

The tests check the derived equations against Eq. 2.14 and Eq. 5.1 as printed.
"""

from __future__ import annotations

import functools

import casadi as ca

from flapopt.errors import check_choice
from flapopt.model.kinematics import angular_velocity, angular_velocity_ch2

CONVENTIONS = ("wing", "ch2")

# --------------------------------------------------------------------------------------
# Rigid wing
# --------------------------------------------------------------------------------------


def rigid_angular_momentum(inertia, omega):
    """H₀ = I₀ Ω (Eq. 4.7), wing frame, kg·m²/s."""
    return ca.mtimes(ca.DM(inertia) if not isinstance(inertia, ca.SX | ca.MX) else inertia, omega)


def rigid_inertial_moment(inertia, omega, omega_dot):
    """M₀ = Ω × I₀Ω + I₀Ω̇ (Eq. 4.9), wing frame, N·m: the moment needed to drive the rigid wing."""
    inertia = ca.DM(inertia) if not isinstance(inertia, ca.SX | ca.MX) else inertia
    return ca.cross(omega, ca.mtimes(inertia, omega)) + ca.mtimes(inertia, omega_dot)


def _vec3(a2):
    return ca.vertcat(a2[0], a2[1], 0)


def _rot90(a2):
    return ca.vertcat(-a2[1], a2[0])


def kinetic_energy(convention, theta, dtheta, q, dq, a, inertia):
    """Kinetic energy T of the wing (Eq. 2.6 with Eq. 2.8–2.12), J.

    Parameters
    ----------
    convention : {"wing", "ch2"}
    theta, dtheta : (3,) angles (rad) and rates (rad/s)
    q, dq : (n,) modal amplitudes (√kg·m) and rates
    a : (n, 2) in-plane a_k (√kg·m)
    inertia : (4,) (I_xx, I_yy, I_xy, I_zz) (kg·m²), I_xx = ∫y² dm, I_yy = ∫x² dm, I_xy = ∫xy dm
    """
    ixx, iyy, ixy, izz = inertia[0], inertia[1], inertia[2], inertia[3]
    n = q.shape[0]
    if convention == "wing":
        om = angular_velocity(theta, dtheta)
        I0 = ca.vertcat(ca.horzcat(ixx, -ixy, 0), ca.horzcat(-ixy, iyy, 0), ca.horzcat(0, 0, izz))
        T = 0.5 * ca.dot(om, ca.mtimes(I0, om))
        for k in range(n):
            ak = _vec3(a[k, :])
            bk = _vec3(_rot90(a[k, :]))
            T += -om[2] * q[k] * ca.dot(om, ak) - dq[k] * ca.dot(om, bk)
    else:
        om = angular_velocity_ch2(theta, dtheta)
        g, dg = theta[2], dtheta[2]
        # in-plane second moments of ρ = (1 + γJ) r₁ (Eq. 2.2–2.3)
        S = ca.vertcat(ca.horzcat(iyy, ixy), ca.horzcat(ixy, ixx))
        P = ca.vertcat(ca.horzcat(1, -g), ca.horzcat(g, 1))
        Sg = ca.mtimes([P, S, P.T])
        tr = Sg[0, 0] + Sg[1, 1]
        Ig = ca.vertcat(ca.horzcat(tr - Sg[0, 0], -Sg[0, 1], 0), ca.horzcat(-Sg[1, 0], tr - Sg[1, 1], 0),
                        ca.horzcat(0, 0, tr))
        izz0 = ixx + iyy
        T = 0.5 * ca.dot(om, ca.mtimes(Ig, om)) + dg * om[2] * izz0 + 0.5 * dg * dg * izz0
        for k in range(n):
            ak = _vec3(a[k, :])
            bk = _vec3(_rot90(a[k, :]))
            T += -om[2] * q[k] * ca.dot(om, ak + g * bk) - dg * q[k] * ca.dot(om, ak)
            T += dq[k] * ca.dot(om, g * ak - bk)
    T += 0.5 * (om[0] ** 2 + om[1] ** 2) * ca.sumsqr(q) + 0.5 * ca.sumsqr(dq)
    return T


def potential_energy(q, omega_n):
    """V = ½ Σ ω_k² q_k² (Eq. 2.7 with 2.10), J."""
    return 0.5 * ca.sum1(omega_n**2 * q**2)


@functools.cache
def modal_functions(n_modes: int, convention: str = "wing") -> dict[str, ca.Function]:
    """CasADi Functions of the modal wing derived by Lagrange's equation with AD.

    All functions take the inputs
    ``theta(3), dtheta(3), ddtheta(3), q(n), dq(n), omega_n(n) [rad/s], zeta(n), a(2n)
    [(a_1x, a_1y, a_2x, ...)], inertia(4)``.

    Returns
    -------
    dict with
        ``accel``: q̈ (n) solving d/dt ∂T/∂q̇ − ∂T/∂q + ∂V/∂q = −2ζωq̇;
        ``energy``: (T_rigid, T_elastic, V) (3);
        ``energy_rate``: (dT_rigid/dt, d(T_el + V)/dt) (2) along the motion, q̈ from ``accel``;
        ``gen_force``: Q_θ (3) = d/dt ∂T/∂θ̇ − ∂T/∂θ, the torques on the Euler-angle joints;
        ``damping_power``: Σ 2 ζ_k ω_k q̇_k² (1), W.
    """
    check_choice("convention", convention, CONVENTIONS)
    n = n_modes
    th, dth, ddth = (ca.SX.sym(s, 3) for s in ("theta", "dtheta", "ddtheta"))
    q, dq, ddq = (ca.SX.sym(s, n) for s in ("q", "dq", "ddq"))
    wn, zeta = ca.SX.sym("omega_n", n), ca.SX.sym("zeta", n)
    a_flat = ca.SX.sym("a", 2 * n)
    inertia = ca.SX.sym("inertia", 4)
    a = ca.reshape(a_flat, 2, n).T if n > 0 else ca.SX(0, 2)
    T = kinetic_energy(convention, th, dth, q, dq, a, inertia)
    V = potential_energy(q, wn) if n > 0 else ca.SX(0)
    x = ca.vertcat(th, dth, q, dq)

    def ddt(expr, qdd):
        return ca.jtimes(expr, x, ca.vertcat(dth, ddth, dq, qdd))

    inputs = [th, dth, ddth, q, dq, wn, zeta, a_flat, inertia]
    names = ["theta", "dtheta", "ddtheta", "q", "dq", "omega_n", "zeta", "a", "inertia"]
    if n > 0:
        dT_ddq = ca.gradient(T, dq)
        resid = ddt(dT_ddq, ddq) - ca.gradient(T, q) + ca.gradient(V, q) + 2.0 * zeta * wn * dq
        M = ca.jacobian(resid, ddq)
        r0 = ca.substitute(resid, ddq, ca.SX.zeros(n))
        qdd = -ca.solve(M, r0) if n > 1 else -r0 / M
        qdd = ca.simplify(qdd) if n == 1 else qdd
    else:
        qdd = ca.SX(0, 1)
    T_rig = ca.substitute(T, ca.vertcat(q, dq), ca.SX.zeros(2 * n)) if n > 0 else T
    T_el = T - T_rig
    energy = ca.vertcat(T_rig, T_el, V)
    rate = ca.vertcat(ddt(T_rig, qdd), ddt(T_el + V, qdd)) if n > 0 else ca.vertcat(ddt(T_rig, ca.SX(0, 1)), 0)
    Q = ddt(ca.gradient(T, dth), qdd if n > 0 else ca.SX(0, 1)) - ca.gradient(T, th)
    damp = ca.sum1(2.0 * zeta * wn * dq**2) if n > 0 else ca.SX(0)
    mk = lambda nm, out, on: ca.Function(nm, inputs, [out], names, [on])  # noqa: E731
    return {
        "accel": mk("modal_accel", qdd, "ddq"),
        "energy": mk("energy", energy, "energy"),
        "energy_rate": mk("energy_rate", rate, "rate"),
        "gen_force": mk("gen_force", Q, "Q"),
        "damping_power": mk("damping_power", damp, "P_damp"),
    }


def forcing_terms(convention, theta, dtheta, ddtheta, a):
    """The excitation of one mode split as in Table 2.1: Euler, centrifugal, Coriolis.

    ``"ch2"`` (Eq. 2.14): −Ω̇·(γa − b), −(K''·Ω)[Ω·(a + γb)], −2γ̇ Ω·a;
    ``"wing"`` (Eq. 5.1): Ω̇·b, −ω_z Ω·a, 0.

    Parameters
    ----------
    a : (2,) in-plane a_k (√kg·m)

    Returns
    -------
    dict of scalar expressions ``euler``, ``centrifugal``, ``coriolis`` and the
    centrifugal softening ``softening`` = Ω_x² + Ω_y² (1/s²) of the stiffness term.
    """
    check_choice("convention", convention, CONVENTIONS)
    a3 = _vec3(a)
    b3 = _vec3(_rot90(a))
    if convention == "wing":
        om = angular_velocity(theta, dtheta)
        dom = ca.jtimes(om, ca.vertcat(theta, dtheta), ca.vertcat(dtheta, ddtheta)) \
            if isinstance(theta, ca.SX) else _num_omega_dot(convention, theta, dtheta, ddtheta)
        return {"euler": ca.dot(dom, b3), "centrifugal": -om[2] * ca.dot(om, a3), "coriolis": 0 * om[0],
                "softening": om[0] ** 2 + om[1] ** 2}
    om = angular_velocity_ch2(theta, dtheta)
    dom = ca.jtimes(om, ca.vertcat(theta, dtheta), ca.vertcat(dtheta, ddtheta)) \
        if isinstance(theta, ca.SX) else _num_omega_dot(convention, theta, dtheta, ddtheta)
    g, dg = theta[2], dtheta[2]
    return {
        "euler": -ca.dot(dom, g * a3 - b3),
        "centrifugal": -om[2] * ca.dot(om, a3 + g * b3),
        "coriolis": -2.0 * dg * ca.dot(om, a3),
        "softening": om[0] ** 2 + om[1] ** 2,
    }


def _num_omega_dot(convention, theta, dtheta, ddtheta):
    from flapopt.model.kinematics import angular_acceleration

    return angular_acceleration(theta, dtheta, ddtheta, convention=convention)
