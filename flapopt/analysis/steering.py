"""Stroke-deviation steering (seed Ch. 4): order decomposition by AD, averaged moments, two wings.

The full nonlinear rigid-wing model of Ch. 4 (Eq. 4.2–4.34, :class:`flapopt.model.WingModel`)
gives, at one instant and for the right wing, the terms

``force_aero``       aerodynamic force, inertial frame XYZ (N)
``moment_aero``      aerodynamic moment about O, XYZ (N·m)
``moment_inertial``  inertial moment Rᵀ(Ω × I₀Ω + I₀Ω̇) (Eq. 4.9 with 4.3), XYZ (N·m)
``momentum``         angular momentum Rᵀ I₀ Ω (Eq. 4.7 with 4.3), XYZ (kg·m²/s)
``actuator_torque``  the torque the deviation actuator applies about the deviation axis e_z:
                     τ_γ = Q_γ − M_aero·∂Ω/∂γ̇ = Q_γ − M_aero,z (N·m), with Q_γ the Lagrange
                     generalised inertial force on γ (= M₀,z for the rigid wing, since
                     ∂Ω/∂γ̇ = e_z in Eq. 4.2)
``inertial_torque``  Q_γ alone, ``aero_torque`` M_aero,z alone (wing frame).

**Order decomposition** (§4.1.6, Appendix D) is done by automatic differentiation, not by
hand: every term f is evaluated on the scaled deviation (εγ, εγ̇, εγ̈) and its Taylor
coefficients in ε at ε = 0 are taken with CasADi,

    f = f⁽⁰⁾ + f⁽¹⁾ + f⁽²⁾ + …,   f⁽ᵏ⁾ = (1/k!) dᵏf/dεᵏ |₀,

so f⁽⁰⁾ depends on roll and pitch only and f⁽¹⁾ = Σᵢ ∂f/∂γ⁽ⁱ⁾ γ⁽ⁱ⁾ is exactly the first-order
sum of Eq. D.10–D.23 (including the linearised rotation matrix D.9).

**Two wings** (§4.2.3): the left wing flaps as the mirror image of the right wing through the
body's sagittal plane (the X–Z plane of the right-wing frame). With the same angles (α, β, γ_L)
its loads are those of the right-wing model, mirrored: polar vectors (forces) by
diag(1, −1, 1), axial vectors (moments, momenta) by −diag(1, −1, 1) = diag(−1, 1, −1). The body
frame is X_B = −Z (forward), Y_B = Y (the shared pitch axis), Z_B = X (yaw, down; up = −X), see
``docs/steering.md``.

Non-dimensional values (§4.2.3) use τ = ωt and the lead coefficient I_zz:
M̃ = M / (I_zz ω²), H̃ = H / (I_zz ω), J̃ = J / (I_zz ω).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence

import casadi as ca
import numpy as np

from flapopt.errors import InputError, check_choice
from flapopt.model.kinematics import rotation_matrix
from flapopt.model.presets import Insect, hawkmoth_ch4
from flapopt.model.wing_model import OUTPUTS, WingModel

DEG = math.pi / 180.0
GAMMA0_SEED = 10.0 * DEG
"""The seed's stroke-deviation amplitude γ₀ = 10° (Table 4.1), rad."""

TERMS = ("force_aero", "moment_aero", "moment_inertial", "momentum", "actuator_torque",
         "inertial_torque", "aero_torque")
VECTOR_TERMS = TERMS[:4]
AXIAL = {"force_aero": False, "moment_aero": True, "moment_inertial": True, "momentum": True}
_SLICES = {"force_aero": slice(0, 3), "moment_aero": slice(3, 6), "moment_inertial": slice(6, 9),
           "momentum": slice(9, 12), "actuator_torque": 12, "inertial_torque": 13, "aero_torque": 14}
N_FLAT = 15
ORDERS = ("full", "zeroth", "first", "second")

BODY_FROM_INERTIAL = np.array([[0.0, 0.0, -1.0], [0.0, 1.0, 0.0], [1.0, 0.0, 0.0]])
"""(X_B, Y_B, Z_B) components from right-wing (X, Y, Z) components: X_B = −Z, Y_B = Y, Z_B = X."""
MIRROR_POLAR = np.diag([1.0, -1.0, 1.0])
"""Left-wing polar vector (force) in right-wing XYZ components from the right-wing model's output."""
MIRROR_AXIAL = np.diag([-1.0, 1.0, -1.0])
"""Left-wing axial vector (moment, momentum) in right-wing XYZ components from the model's output."""


# --------------------------------------------------------------------------------------
# Kinematics with a (possibly time-varying) deviation phase
# --------------------------------------------------------------------------------------


def phase_fraction(shape: str | Callable, s):
    """Fraction of the phase change done at normalised time s ∈ [0, 1] (Fig. 4.8).

    Parameters
    ----------
    shape : {"linear", "quintic"} or callable
        ``"linear"``: s; ``"quintic"``: 10s³ − 15s⁴ + 6s⁵ (zero rate and acceleration at both
        ends); a callable ``shape(s)`` of a CasADi expression must return 0 at 0 and 1 at 1.
    s : CasADi expression
    """
    if callable(shape):
        return shape(s)
    check_choice("shape", shape, ("linear", "quintic"))
    if shape == "linear":
        return s
    return s**3 * (10.0 - 15.0 * s + 6.0 * s * s)


def deviation_kinematics_function(insect: Insect, shape: str | Callable = "quintic") -> ca.Function:
    """Angles of one wing with γ = γ₀ sin[ωt + φ_γ(t)] (§4.2.4); derivatives by AD.

    Roll and pitch are the insect's steady profiles (Table 4.1: α₀ = 60°, β₀ = 45°, φ_β = π/2).
    The phase goes from φ₀ to φ_f over [0, t_tr] with the given shape and is constant outside.

    Returns
    -------
    casadi.Function
        ``(t [s], gamma0 [rad], phi0 [rad], phif [rad], t_tr [s]) -> (theta, dtheta, ddtheta)``,
        each (3,) (rad, rad/s, rad/s²). φ_f = φ₀ gives the steady wingbeat.
    """
    t, g0, p0, pf, ttr = (ca.SX.sym(n) for n in ("t", "gamma0", "phi0", "phif", "t_tr"))
    w = 2.0 * math.pi * insect.frequency
    s = ca.fmin(ca.fmax(t / ttr, 0.0), 1.0)
    phi = p0 + (pf - p0) * phase_fraction(shape, s)
    ang = ca.vertcat(insect.kinematics.roll.expression(t), insect.kinematics.pitch.expression(t),
                     g0 * ca.sin(w * t + phi))
    rate = ca.jacobian(ang, t)
    acc = ca.jacobian(rate, t)
    return ca.Function("deviation_kinematics", [t, g0, p0, pf, ttr], [ang, rate, acc],
                       ["t", "gamma0", "phi0", "phif", "t_tr"], ["theta", "dtheta", "ddtheta"])


# --------------------------------------------------------------------------------------
# The model and its AD order decomposition
# --------------------------------------------------------------------------------------


def _flat_terms(wing_model: WingModel, inertia: np.ndarray, th, dth, ddth):
    e = ca.SX(0, 1)
    res = dict(zip(OUTPUTS, wing_model.function(th, dth, ddth, e, e, e, e), strict=True))
    Rt = rotation_matrix(th[0], th[1], th[2]).T
    om = res["omega_wing"]
    m_in = ca.mtimes(Rt, res["inertial_moment_wing"])
    h = ca.mtimes(Rt, ca.mtimes(ca.DM(inertia), om))
    q_in = res["gen_force"][2]
    m_ae = res["moment_wing"][2]
    return ca.vertcat(res["force_inertial"], res["moment_inertial"], m_in, h, q_in - m_ae, q_in, m_ae)


class SteeringModel:
    """The right wing of Ch. 4 (rigid), every term and its order decomposition as CasADi Functions.

    Parameters
    ----------
    insect : Insect
        Default :func:`flapopt.model.presets.hawkmoth_ch4` (Table 4.1, x_s = b). Modes are ignored
        (Ch. 4 wings are rigid).
    added_mass, rotational_damping : bool
        Switch the added-mass and rotational-damping loads (Eq. 4.26–4.32).
    eps : float
        Aerodynamic regularisation speed at stroke reversal (rad/s), see :mod:`flapopt.model.aero`.

    Attributes
    ----------
    terms : casadi.Function
        ``(theta, dtheta, ddtheta) -> flat (15,)``: the full nonlinear terms (layout :data:`TERMS`).
    orders : casadi.Function
        ``(theta, dtheta, ddtheta) -> (full, zeroth, first, second)``, each flat (15,).
    orders1 : casadi.Function
        The same without the (costlier) second order.
    omega : float
        ω = 2πf (rad/s).
    I_zz : float
        Lead coefficient of the non-dimensionalisation (kg·m²).
    """

    def __init__(self, insect: Insect | None = None, *, added_mass: bool = True,
                 rotational_damping: bool = True, eps: float = 1e-6):
        self.insect = insect or hawkmoth_ch4()
        wing = self.insect.wing.rigid()
        self.wing_model = WingModel(wing, self.insect.coefficients, added_mass=added_mass,
                                    rotational_damping=rotational_damping, eps=eps)
        self.inertia = wing.mass.tensor
        self.I_zz = float(wing.mass.I_zz)
        self.omega = 2.0 * math.pi * self.insect.frequency
        th, dth, ddth = (ca.SX.sym(n, 3) for n in ("theta", "dtheta", "ddtheta"))
        full = _flat_terms(self.wing_model, self.inertia, th, dth, ddth)
        self.terms = ca.Function("steering_terms", [th, dth, ddth], [full], ["theta", "dtheta", "ddtheta"],
                                 ["terms"])
        # Taylor coefficients in ε of f(α, β, εγ; α̇, β̇, εγ̇; α̈, β̈, εγ̈) at ε = 0 (AD)
        eps_ = ca.SX.sym("eps")
        sc = ca.vertcat(1.0, 1.0, eps_)
        f_e = self.terms(th * sc, dth * sc, ddth * sc)
        d1 = ca.jacobian(f_e, eps_)
        d2 = ca.jacobian(d1, eps_)
        at0 = lambda ex: ca.substitute(ex, eps_, 0.0)  # noqa: E731
        self.orders = ca.Function("steering_orders", [th, dth, ddth],
                                  [full, at0(f_e), at0(d1), 0.5 * at0(d2)],
                                  ["theta", "dtheta", "ddtheta"], list(ORDERS))
        self.orders1 = ca.Function("steering_orders1", [th, dth, ddth], [full, at0(f_e), at0(d1)],
                                   ["theta", "dtheta", "ddtheta"], list(ORDERS[:3]))
        self._kin = {}

    # -- evaluation --------------------------------------------------------------------
    def kinematics(self, shape: str | Callable = "quintic") -> ca.Function:
        """The cached :func:`deviation_kinematics_function` of this insect for ``shape``."""
        if shape not in self._kin:  # callables are keyed by identity (the dict keeps them alive)
            self._kin[shape] = deviation_kinematics_function(self.insect, shape)
        return self._kin[shape]

    def evaluate(self, angles, rates, accels, orders: Sequence[str] = ORDERS) -> dict:
        """Every term at N instants, by order.

        Parameters
        ----------
        angles, rates, accels : (N, 3)
            (α, β, γ) rad, rad/s, rad/s².
        orders : subset of :data:`ORDERS`

        Returns
        -------
        dict order -> dict term -> array (N, 3) (vectors) or (N,) (torques).
        """
        angles = np.atleast_2d(angles)
        n = angles.shape[0]
        fn = self.orders if "second" in orders else self.orders1
        res = fn.map(n)(angles.T, np.atleast_2d(rates).T, np.atleast_2d(accels).T)
        out = {}
        for name, val in zip(ORDERS, res, strict=False):
            if name in orders:
                out[name] = unflatten(np.asarray(val).T)
        return out

    def wingbeat(self, phase: float, amplitude: float = GAMMA0_SEED, n_times: int = 1000,
                 orders: Sequence[str] = ORDERS) -> tuple[np.ndarray, dict]:
        """One steady wingbeat with γ = γ₀ sin(ωt + φ_γ): times (n,) s and :meth:`evaluate` output.

        The times exclude the endpoint, so plain means are exact periodic trapezoid rules.
        """
        check_amplitude(amplitude)
        t = np.arange(n_times) / (n_times * self.insect.frequency)
        ang, rate, acc = self.kinematics().map(n_times)(t[None, :], amplitude, phase, phase, 1.0)
        return t, self.evaluate(np.asarray(ang).T, np.asarray(rate).T, np.asarray(acc).T, orders)

    # -- non-dimensionalisation (§4.2.3) -------------------------------------------------
    def nondim_moment(self, m):
        """M̃ = M / (I_zz ω²) (τ = ωt, divided by I_zz)."""
        return np.asarray(m) / (self.I_zz * self.omega**2)

    def nondim_momentum(self, h):
        """H̃ = H / (I_zz ω); also the non-dimensional impulse J̃ = J / (I_zz ω)."""
        return np.asarray(h) / (self.I_zz * self.omega)


def unflatten(flat: np.ndarray) -> dict:
    """Flat term arrays (N, 15) -> dict term -> (N, 3) or (N,)."""
    flat = np.atleast_2d(flat)
    return {k: flat[:, s] for k, s in _SLICES.items()}


# --------------------------------------------------------------------------------------
# Two wings: mirror symmetry and net loads at O in the body frame (§4.2.3)
# --------------------------------------------------------------------------------------


def to_body(v_inertial: np.ndarray) -> np.ndarray:
    """Right-wing XYZ components (..., 3) -> body (X_B, Y_B, Z_B) components."""
    return np.asarray(v_inertial) @ BODY_FROM_INERTIAL.T


def mirror_left(term: str, v_model: np.ndarray) -> np.ndarray:
    """Left-wing vector in right-wing XYZ components, from the right-wing model evaluated at its angles."""
    M = MIRROR_AXIAL if AXIAL[term] else MIRROR_POLAR
    return np.asarray(v_model) @ M.T


def net_body(term: str, right: np.ndarray, left_model: np.ndarray) -> np.ndarray:
    """Net two-wing load (or momentum) at O, body frame, (..., 3)."""
    return to_body(np.asarray(right) + mirror_left(term, left_model))


def two_wing_averages(model: SteeringModel, phase_right: float, phase_left: float,
                      amplitude: float = GAMMA0_SEED, n_times: int = 1000) -> dict:
    """Wingbeat-averaged net loads at O in the body frame for right/left deviation phases.

    Bilateral changes (φ_R = φ_L) keep the net roll and yaw moments exactly zero and move the
    pitch moment; unilateral or antisymmetric ones (φ_R ≠ φ_L) produce roll/yaw moments.

    Returns
    -------
    dict term -> (3,) body-frame mean (SI), for :data:`VECTOR_TERMS`.
    """
    _, r = model.wingbeat(phase_right, amplitude, n_times, orders=("full",))
    _, l_ = model.wingbeat(phase_left, amplitude, n_times, orders=("full",))
    return {k: net_body(k, r["full"][k], l_["full"][k]).mean(axis=0) for k in VECTOR_TERMS}


# --------------------------------------------------------------------------------------
# Steady studies (Fig. 4.5–4.7, the 0.2 % claim, the linearisation error)
# --------------------------------------------------------------------------------------


def body_forces_wingbeat(model: SteeringModel, phase: float = 0.5 * math.pi, amplitude: float = GAMMA0_SEED,
                         n_times: int = 1000) -> dict:
    """Fig. 4.5: one-wing aerodynamic force in the body frame over a wingbeat, by order.

    Returns
    -------
    dict with ``t_over_T`` (n,) and ``zeroth``, ``first``, ``total`` (n, 3) (N, body frame).
    """
    t, ev = model.wingbeat(phase, amplitude, n_times, orders=("full", "zeroth", "first"))
    return {"t_over_T": t * model.insect.frequency, "zeroth": to_body(ev["zeroth"]["force_aero"]),
            "first": to_body(ev["first"]["force_aero"]), "total": to_body(ev["full"]["force_aero"])}


def phase_sweep(model: SteeringModel, phases: np.ndarray, amplitude: float = GAMMA0_SEED,
                n_times: int = 1000) -> dict:
    """Wingbeat means of every term against φ_γ, by order (Fig. 4.5–4.7 data).

    Returns
    -------
    dict order (full, zeroth, first) -> term -> (n_phases, 3) or (n_phases,) means (SI, right-wing
    XYZ frame), plus ``"deviation"`` = full − zeroth (the stroke-deviation contribution of the full model).
    """
    phases = np.asarray(phases, float)
    orders = ORDERS[:3]
    acc = {o: {k: [] for k in TERMS} for o in (*orders, "deviation")}
    for ph in phases:
        _, ev = model.wingbeat(ph, amplitude, n_times, orders=orders)
        for o in orders:
            for k in TERMS:
                acc[o][k].append(ev[o][k].mean(axis=0))
        for k in TERMS:
            acc["deviation"][k].append((ev["full"][k] - ev["zeroth"][k]).mean(axis=0))
    return {o: {k: np.asarray(v) for k, v in d.items()} for o, d in acc.items()}


def vertical_force_share(model: SteeringModel, phases: np.ndarray, amplitude: float = GAMMA0_SEED,
                         n_times: int = 1000) -> dict:
    """The 0.2 % claim (§4.2.2): deviation share of the mean vertical force over all φ_γ.

    Up is −X (``docs/conventions.md``). Returns ``max_share_first`` = max_φ |⟨F⁽¹⁾_up⟩| / |⟨F_up⟩|,
    ``max_share_deviation`` = the same with the full-model deviation part (full − zeroth), the
    share arrays (n_phases,) and the zeroth-order two-wing lift-to-weight.
    """
    sw = phase_sweep(model, phases, amplitude, n_times)
    up_total = -sw["full"]["force_aero"][:, 0]
    s1 = np.abs(-sw["first"]["force_aero"][:, 0]) / np.abs(up_total)
    sd = np.abs(-sw["deviation"]["force_aero"][:, 0]) / np.abs(up_total)
    lw = 2.0 * float(-sw["zeroth"]["force_aero"][0, 0]) / model.insect.weight
    return {"phases": phases, "share_first": s1, "share_deviation": sd, "max_share_first": float(s1.max()),
            "max_share_deviation": float(sd.max()), "lift_to_weight_zeroth": lw}


def linearisation_error(model: SteeringModel, phases: np.ndarray, amplitude: float = GAMMA0_SEED,
                        n_times: int = 400) -> dict:
    """Error of the first-order model against the full nonlinear model at amplitude γ₀.

    For each term f: ``rel_deviation`` = max|f − f⁽⁰⁾ − f⁽¹⁾| / max|f − f⁽⁰⁾| (error of the linearised
    stroke-deviation contribution) and ``rel_total`` = max|f − f⁽⁰⁾ − f⁽¹⁾| / max|f| (error of the
    linearised model), maxima over time, components and the given phases; ``rel_mean`` =
    max|⟨f − f⁽⁰⁾⟩ − ⟨f⁽¹⁾⟩| / max|⟨f − f⁽⁰⁾⟩| for the wingbeat means (Fig. 4.6–4.7).
    """
    out = {}
    num = {k: 0.0 for k in TERMS}
    dev = {k: 0.0 for k in TERMS}
    tot = {k: 0.0 for k in TERMS}
    mean_err = {k: 0.0 for k in TERMS}
    mean_dev = {k: 0.0 for k in TERMS}
    for ph in np.atleast_1d(phases):
        _, ev = model.wingbeat(float(ph), amplitude, n_times, orders=("full", "zeroth", "first"))
        for k in TERMS:
            f, f0, f1 = ev["full"][k], ev["zeroth"][k], ev["first"][k]
            num[k] = max(num[k], float(np.abs(f - f0 - f1).max()))
            dev[k] = max(dev[k], float(np.abs(f - f0).max()))
            tot[k] = max(tot[k], float(np.abs(f).max()))
            mean_err[k] = max(mean_err[k], float(np.abs((f - f0 - f1).mean(axis=0)).max()))
            mean_dev[k] = max(mean_dev[k], float(np.abs((f - f0).mean(axis=0)).max()))
    for k in TERMS:
        significant = mean_dev[k] > 1e-9 * tot[k]  # means that vanish (inertial moments) have no relative error
        out[k] = {"rel_deviation": num[k] / dev[k], "rel_total": num[k] / tot[k],
                  "rel_mean": mean_err[k] / mean_dev[k] if significant else None}
    return out


def check_amplitude(amplitude: float) -> float:
    """Validate a deviation amplitude γ₀ (rad): 0 ≤ γ₀ < π/2."""
    a = float(amplitude)
    if not (math.isfinite(a) and 0.0 <= a < 0.5 * math.pi):
        raise InputError(f"deviation amplitude must be in [0, pi/2) rad, got {amplitude!r}")
    return a
