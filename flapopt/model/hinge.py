"""Articulated wing: Euler angles that are *solved for* (a passive pitch hinge, an actuator-driven roll).

The seed prescribes every rotation. Here any of the three angles may instead be a degree of freedom
whose equation of motion is derived — by Lagrange's equation with CasADi AD, from the same
Lagrangian as the modal equations of :mod:`flapopt.model.structure` — together with the modes::

    L = T_wing(θ, θ̇, q, q̇) + Σ_i ½ J_i θ̇_i²  −  ½ Σ_k ω_k² q_k²  −  Σ_i ½ K_i (θ_i − r_i(t))²

    d/dt ∂L/∂θ̇_i − ∂L/∂θ_i = Q_i^aero − c_i (θ̇_i − ṙ_i) + τ_i + τ_i^req      (i = α, β, γ)
    d/dt ∂L/∂q̇_k − ∂L/∂q_k = −2 ζ_k ω_k q̇_k                                   (Eq. 2.14 / 5.1)

T_wing is :func:`~flapopt.model.structure.kinetic_energy` (Ch. 5 wing-fixed frame, Eq. 2.6–2.12 with
Ω of Eq. 4.2). Every angle has a *joint element*: extra inertia J_i (an actuator's reflected mass),
a spring K_i to a rest angle r_i(t) (the hinge, ½ k_h (β − β_r)²; an actuator's stiffness), a damper
c_i acting on the element's deformation rate θ̇_i − ṙ_i and an applied torque τ_i (a drive). For a
*free* angle τ^req = 0 and the equation is solved for θ̈_i; for a *prescribed* angle θ̈_i is given and
τ^req is the torque a drive must apply there (the roll torque that remains with passive pitch).

The aerodynamic generalised forces are the blade-element moment (:func:`~flapopt.model.aero.aero_loads`,
wing frame, the same quasi-steady, rotational-damping and added-mass terms) projected on the joint
axes, Q^aero = (∂Ω/∂θ̇)ᵀ M_aero: Ω is linear in θ̇, so Σ_i Q_i^aero θ̇_i = M_aero·Ω = P_aero (Eq. 5.2)
exactly (virtual power). Added mass makes Q^aero linear in Ω̇, hence in the unknown accelerations:
the equations are linear in (θ̈_free, q̈) and are solved as such. As in the seed's Ch. 5 model the
air does not load the modes (inertial-elastic wing).

Energy (sign conventions, W): E = T_wing + T_joints + V_modes + V_joints; the drives supply

    P_drive = Σ_prescribed τ_i^req θ̇_i + Σ_i τ_i θ̇_i + Σ_i [K_i (r_i − θ_i) + c_i (ṙ_i − θ̇_i)] ṙ_i
            = dE/dt + D − P_aero,        D = Σ 2ζ_kω_k q̇_k² + Σ_i c_i (θ̇_i − ṙ_i)²,

(the last sum of P_drive is the power of whatever moves a rest angle). With everything prescribed and
no joint elements P_drive = −P of :mod:`flapopt.model.power` (Eq. 5.4).
"""

from __future__ import annotations

import casadi as ca
import numpy as np

from flapopt.errors import InputError
from flapopt.model.aero import AeroCoefficients, ShapeIntegrals, aero_loads, aero_power
from flapopt.model.kinematics import angular_velocity, rotation_matrix
from flapopt.model.structure import kinetic_energy, potential_energy
from flapopt.model.wing import Wing

ANGLES = ("roll", "pitch", "deviation")
JOINT_INPUTS = ("joint_inertia", "joint_stiffness", "rest_angle", "rest_rate", "joint_damping", "joint_torque")
INPUTS = ("theta", "dtheta", "ddtheta", "q", "dq", "omega_n", "zeta", *JOINT_INPUTS)
OUTPUTS = (
    "accelerations", "ddq", "omega_wing", "omega_dot_wing", "force_wing", "moment_wing", "force_inertial",
    "moment_inertial", "gen_force_aero", "torque_required", "energy", "energy_rate", "p_aero", "p_damping",
    "p_joint_damping", "p_required", "p_applied", "p_rest", "p_drive",
)


def free_indices(free) -> tuple[int, ...]:
    """Indices (0 = roll, 1 = pitch, 2 = deviation) of the angles named in ``free``."""
    free = (free,) if isinstance(free, str) else tuple(free)
    bad = [f for f in free if f not in ANGLES]
    if bad or len(set(free)) != len(free):
        raise InputError(f"free angles must be distinct names among {', '.join(ANGLES)}, got {free!r}")
    return tuple(sorted(ANGLES.index(f) for f in free))


class ArticulatedWingModel:
    """One wing (rigid or modal) with some Euler angles free, at one instant (see module docstring).

    Parameters
    ----------
    wing : Wing
    coefficients : AeroCoefficients, optional
    free : sequence of {"roll", "pitch", "deviation"}
        The angles solved for; the others are prescribed (their θ̈ is an input).
    added_mass, rotational_damping : bool
    eps : float
        Regularisation speed of the aerodynamics at stroke reversal (rad/s).

    Attributes
    ----------
    function : casadi.Function
        Inputs :data:`INPUTS` — ``theta, dtheta`` (3) rad, rad/s; ``ddtheta`` (3) rad/s², the entries
        of free angles ignored; ``q, dq`` (n) √kg·m, √kg·m/s; ``omega_n`` (n) rad/s; ``zeta`` (n);
        per angle (3 each): ``joint_inertia`` kg·m², ``joint_stiffness`` N·m/rad, ``rest_angle`` rad,
        ``rest_rate`` rad/s, ``joint_damping`` N·m·s/rad, ``joint_torque`` N·m.
        Outputs :data:`OUTPUTS` — ``accelerations`` θ̈ (3, free entries solved), ``ddq`` (n), Ω, Ω̇ (wing frame),
        aerodynamic ``force_wing``/``moment_wing`` and their inertial-frame versions, ``gen_force_aero``
        (3) N·m, ``torque_required`` (3) N·m (zero at free angles), ``energy`` (T_rigid, T_elastic,
        T_joints, V_modes, V_joints) J, ``energy_rate`` dE/dt W, and the powers (W) of the module
        docstring: ``p_aero``, ``p_damping`` (modal), ``p_joint_damping``, ``p_required``,
        ``p_applied``, ``p_rest``, ``p_drive`` (their sum).
    """

    def __init__(self, wing: Wing, coefficients: AeroCoefficients | None = None, *, free=("pitch",),
                 added_mass: bool = True, rotational_damping: bool = True, eps: float = 1e-6,
                 centripetal_added_mass: bool = False):
        self.wing = wing
        self.coefficients = coefficients if coefficients is not None else AeroCoefficients()
        self.free = free_indices(free)
        self.n_modes = 0 if wing.modes is None else wing.modes.n_modes
        self.shape = ShapeIntegrals.from_planform(wing.planform)
        m = wing.mass
        self.inertia = np.array([m.I_xx, m.I_yy, m.I_xy, m.I_zz])
        self.a = np.zeros((0, 2)) if wing.modes is None else np.asarray(wing.modes.a, float).reshape(-1, 2)
        self._opts = {"added_mass": added_mass, "rotational_damping": rotational_damping, "eps": eps}
        if centripetal_added_mass:  # the full mid-chord acceleration (flapopt.model.aero); default: the seed's
            self._opts["centripetal_added_mass"] = True
        self.function = self._build()

    def modal_parameters(self) -> tuple[np.ndarray, np.ndarray]:
        """(ω_k, ζ_k) of the wing's modes (empty for a rigid wing)."""
        if self.wing.modes is None:
            return np.zeros(0), np.zeros(0)
        return self.wing.modes.natural_frequency, self.wing.modes.damping_ratio

    def _build(self) -> ca.Function:
        n, free = self.n_modes, self.free
        th, dth, ddth_in = (ca.SX.sym(s, 3) for s in ("theta", "dtheta", "ddtheta"))
        q, dq = ca.SX.sym("q", n), ca.SX.sym("dq", n)
        wn, zeta = ca.SX.sym("omega_n", n), ca.SX.sym("zeta", n)
        J, K, r, dr, c, tau = (ca.SX.sym(s, 3) for s in JOINT_INPUTS)
        acc_free = ca.SX.sym("acc_free", len(free))
        ddq_u = ca.SX.sym("ddq", n)
        ddth = ca.vertcat(*[acc_free[free.index(i)] if i in free else ddth_in[i] for i in range(3)])
        a = ca.DM(self.a) if n else ca.SX(0, 2)
        # the Lagrangian: wing (Eq. 2.6-2.12, wing-fixed frame) + joint elements + modal stiffness
        T_w = kinetic_energy("wing", th, dth, q, dq, a, ca.DM(self.inertia))
        T_j = 0.5 * ca.sum1(J * dth**2)
        V_m = potential_energy(q, wn) if n else ca.SX(0)
        V_j = 0.5 * ca.sum1(K * (th - r) ** 2)
        T, V = T_w + T_j, V_m + V_j
        x, xdot = ca.vertcat(th, dth, q, dq), ca.vertcat(dth, ddth, dq, ddq_u)

        def ddt(expr):
            return ca.jtimes(expr, x, xdot)

        # Euler-Lagrange left-hand sides, angles then modes
        lhs_th = ddt(ca.gradient(T, dth)) - ca.gradient(T, th) + ca.gradient(V, th)
        lhs_q = (ddt(ca.gradient(T, dq)) - ca.gradient(T, q) + ca.gradient(V, q) + 2.0 * zeta * wn * dq) if n \
            else ca.SX(0, 1)
        # aerodynamic generalised forces Q = (dΩ/dθ̇)ᵀ M_aero (virtual power)
        om = angular_velocity(th, dth)
        dom = ca.jtimes(om, ca.vertcat(th, dth), ca.vertcat(dth, ddth))
        force, moment = aero_loads(om, dom, self.shape, self.coefficients, **self._opts)
        Q_aero = ca.mtimes(ca.jacobian(om, dth).T, moment)
        Q_joint = -c * (dth - dr) + tau
        resid_th = lhs_th - Q_aero - Q_joint  # = τ^req at prescribed angles, 0 at free ones
        unknown = ca.vertcat(acc_free, ddq_u)
        eqs = ca.vertcat(*[resid_th[i] for i in free], lhs_q)
        if unknown.numel():
            M = ca.jacobian(eqs, unknown)
            r0 = ca.substitute(eqs, unknown, ca.SX.zeros(unknown.numel()))
            sol = -ca.solve(M, r0) if unknown.numel() > 1 else -r0 / M
            sub = lambda e: ca.substitute(e, unknown, sol)  # noqa: E731
        else:
            sub = lambda e: e  # noqa: E731
        ddth_s, ddq_s = sub(ddth), sub(ddq_u)
        dom_s, force_s, moment_s = sub(dom), sub(force), sub(moment)
        tau_req = sub(resid_th)
        tau_req = ca.vertcat(*[0 if i in free else tau_req[i] for i in range(3)])
        Q_aero_s = sub(Q_aero)
        # energies and powers
        T_rig = ca.substitute(T_w, ca.vertcat(q, dq), ca.SX.zeros(2 * n)) if n else T_w
        energy = ca.vertcat(T_rig, T_w - T_rig, T_j, V_m, V_j)
        E = T + V
        e_rate = sub(ca.jtimes(E, ca.vertcat(x, r), ca.vertcat(xdot, dr)))
        p_aero = aero_power(moment_s, om)
        p_damp = ca.sum1(2.0 * zeta * wn * dq**2) if n else ca.SX(0)
        p_jdamp = ca.sum1(c * (dth - dr) ** 2)
        p_req = ca.dot(tau_req, dth)
        p_app = ca.dot(tau, dth)
        p_rest = ca.dot(K * (r - th) + c * (dr - dth), dr)
        p_drive = p_req + p_app + p_rest
        Rt = rotation_matrix(th[0], th[1], th[2]).T
        outs = [ddth_s, ddq_s, om, dom_s, force_s, moment_s, ca.mtimes(Rt, force_s), ca.mtimes(Rt, moment_s),
                Q_aero_s, tau_req, energy, e_rate, p_aero, p_damp, p_jdamp, p_req, p_app, p_rest, p_drive]
        outs = ca.cse(outs)
        return ca.Function("articulated_wing", [th, dth, ddth_in, q, dq, wn, zeta, J, K, r, dr, c, tau], outs,
                           list(INPUTS), list(OUTPUTS))

    def evaluate(self, **inputs) -> dict[str, np.ndarray]:
        """Numeric outputs at one instant; missing inputs are zero (modal ω_k, ζ_k: the wing's)."""
        w0, z0 = self.modal_parameters()
        defaults = {"omega_n": w0, "zeta": z0}
        args = {}
        for name in INPUTS:
            size = self.n_modes if name in ("q", "dq", "omega_n", "zeta") else 3
            val = inputs.get(name, defaults.get(name, np.zeros(size)))
            args[name] = np.broadcast_to(np.asarray(val, float), (size,)).copy()
        unknown = set(inputs) - set(INPUTS)
        if unknown:
            raise InputError(f"unknown input(s) {sorted(unknown)}; known: {', '.join(INPUTS)}")
        res = self.function(**args)
        return {k: np.asarray(v, float).ravel() for k, v in res.items()}
