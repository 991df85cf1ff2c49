"""Control of the free hover: control derivatives, controllability, a delayed LQR stabiliser, closed loop.

Built on the free hover trim (:mod:`flapopt.design.free_hover`) and its averaged model
(:func:`flapopt.analysis.free_flight_stability.averaged_model`); frames and symbols of ``docs/free_flight.md``,
the design in ``docs/hover_control.md``. All SI (angles and phases in rad).

**Kinematic parameters** of each wing (:data:`WING_PARAMETERS`; the seed's harmonic form, Eq. 5.16 / §4.2.1,
plus the mean stroke angle of the trim and two deviation terms)::

    α = ᾱ + α₀ sin ωt,    β = β₀ sin(ωt + φ_β),    γ = γ̄ + γ₀ sin(ωt + φ_γ) + γ_q cos(ωt + φ_γ).

γ̄ (``deviation_mean``) and γ_q (``deviation_quadrature``) are 0 on the trim. γ_q is the deviation in quadrature
with the trim's: at γ₀ ≠ 0, ∂/∂φ_γ = γ₀ ∂/∂γ_q exactly, and at γ₀ → 0 (the minimum-power trims have |γ₀| ≈ 0.1–0.25°,
where the phase is a polar coordinate at its origin and has no authority) (γ₀, γ_q) remain a regular pair of
deviation actuators: the Cartesian form of the deviation's amplitude and phase. Every input is symmetric
(``<name>_sym``: both wings +δ; the mirror makes equal angles a mirror-symmetric wingbeat) or asymmetric
(``<name>_asym``: right +δ, left −δ).

**Control derivatives** (:func:`control_derivatives`): with the body state frozen on the trim orbit x*(t), the
cycle averages F̄(u) = (1/T) ∫ F(x*, θ(t; u)) dt of the loads on the fuselage and of the averaged state derivative
ξ̇ = B⁺(t) f(t, x*, u) (ξ = (r_N, δφ_N, v_B, ω_B), B(t) the basis of ``averaged_model``), differentiated by CasADi
AD in u at u = 0 (θ̇, θ̈ by AD in t). With Ā of the same basis: ξ̇ = Ā ξ + B̄ u, a ``control.StateSpace``.

**Wingbeat-sampled control** (:func:`blended_discretisation`): the controller sets new parameters u_k at the start
t_k = t₀ + kT of beat k; inside the beat they move from u_{k−1} to u_k by the seed's quintic transient
s(τ) = 10τ³ − 15τ⁴ + 6τ⁵ (Fig. 4.8; θ, θ̇, θ̈ continuous), so ξ_{k+1} = A_d ξ_k + B₀ u_k + B₁ u_{k−1}
(B₀ + B₁ = the zero-order-hold B_d). The state is measured d beats late; the controller knows its own past
inputs, so the design state z_k = (ξ_{k−d}, u_{k−d−1}, …, u_{k−1}) is available and LQR (``control.dlqr``) on it
is realisable (:func:`delay_augmented`, :func:`design_lqr`); or it reads the mean of ξ over a beat
(``measurement="beat_average"``), which is far less sensitive to the sampling phase. :func:`delay_margin` holds
the gain fixed and varies the true delay (fractional delays through the exact intra-beat solution).

**Closed loop in the full model**: :mod:`flapopt.analysis.free_flight_closed_loop` (``BeatMap``: CVODES, both
wings, body free, full 13 + 4n state, beat by beat with the blended parameters; the sampled design model
``sampled_discrete``; ``simulate``; ``closed_loop_floquet``, the per-beat map linearised by forward sensitivities
and closed with the gain and the delay line).
"""

from __future__ import annotations

import dataclasses
import functools
import math

import casadi as ca
import numpy as np
import scipy.linalg

from flapopt.analysis.free_flight_stability import (
    name_mode,
    quaternion_product,
)
from flapopt.errors import InputError, check_int_range, check_positive
from flapopt.model.free_flight import FreeFlightModel

WING_PARAMETERS = ("roll_amplitude", "roll_mean", "pitch_amplitude", "pitch_phase", "deviation_amplitude",
                   "deviation_phase", "deviation_mean", "deviation_quadrature")
"""Per-wing kinematic parameters (rad), module docstring."""
KINDS = ("sym", "asym")
ALL_INPUTS = tuple(f"{p}_{k}" for k in KINDS for p in WING_PARAMETERS)
DEVIATION_INPUTS = ("deviation_amplitude_sym", "deviation_quadrature_sym", "deviation_mean_sym",
                    "deviation_amplitude_asym", "deviation_quadrature_asym", "deviation_mean_asym")
"""The stabiliser's deviation actuators (left/right deviation amplitude and phase in Cartesian form, mean)."""
HEAVE_INPUT = "roll_amplitude_sym"
"""The optional symmetric stroke amplitude (heave)."""
EXTENDED_STATES = ("x_N", "y_N", "z_N", "roll_angle_N", "pitch_angle_N", "heading_N", "u", "v", "w", "p", "q", "r")
BODY_STATES = ("roll_angle_N", "pitch_angle_N", "u", "v", "w", "p", "q", "r")
"""The averaged model's states (= ``free_flight_stability.AVERAGED_STATES``): rad, m/s, rad/s."""
BODY_INDEX = [EXTENDED_STATES.index(s) for s in BODY_STATES]
RANK_TOL = 1e-8
"""Singular values of the scaled per-beat controllability matrix below RANK_TOL × the largest do not count."""
PBH_TOL = 1e-6
"""A mode with σ_min([μI − A_d, B_d]) (scaled) below this is uncontrollable."""
UNSTABLE_TOL = 1e-9
"""A mode of the averaged model is unstable if Re λ T exceeds this (the neutral zeros are ~1e-16)."""
GRAMIAN_BEATS = 20
"""Horizon (wingbeats) of the finite controllability Gramian (the open loop is unstable: no infinite one)."""
BRYSON = {"angle": math.radians(5.0), "velocity": 0.02, "rate": 0.02, "input": math.radians(5.0)}
"""LQR weights by Bryson's rule, the largest wanted excursions: attitude 5°, velocities 0.02 × 2πfR, rates
0.02 × 2πf, every kinematic input 5°."""

# --------------------------------------------------------------------------------------
# The trim and the parametrised kinematics
# --------------------------------------------------------------------------------------


@dataclasses.dataclass(frozen=True)
class HoverTrim:
    """A symmetric free hover orbit for control (SI).

    Attributes
    ----------
    model : FreeFlightModel, quaternion gain 0
    parameters : (8,) trim values of :data:`WING_PARAMETERS` (both wings), rad
    frequency_hz : float
    times : (M,) equally spaced over one period from the grid start t₀ (s)
    states : (M, nx) the orbit at ``times``
    """

    model: FreeFlightModel
    parameters: np.ndarray
    frequency_hz: float
    times: np.ndarray
    states: np.ndarray

    @property
    def period(self) -> float:
        return 1.0 / self.frequency_hz

    @property
    def t0(self) -> float:
        return float(self.times[0])

    @property
    def x0(self) -> np.ndarray:
        return self.states[0]

    @property
    def scales(self) -> dict:
        """Angle 1 rad, velocity 2πfR (m/s), rate 2πf (rad/s): the participation scales of the stability module."""
        om = 2 * math.pi * self.frequency_hz
        return {"angle": 1.0, "velocity": om * self.model.wing.planform.span, "rate": om}

    def state_scale(self, names=BODY_STATES) -> np.ndarray:
        """Scale of each named state (position in R, angles, velocities, rates)."""
        s = self.scales
        R = self.model.wing.planform.span
        kind = {"x_N": R, "y_N": R, "z_N": R, "u": s["velocity"], "v": s["velocity"], "w": s["velocity"],
                "p": s["rate"], "q": s["rate"], "r": s["rate"]}
        return np.array([kind.get(n, 1.0) for n in names])


def trim_from_solution(problem, sol, n_times: int = 128) -> HoverTrim:
    """:class:`HoverTrim` of a converged :class:`~flapopt.design.free_hover.FreeHoverProblem` solution."""
    check_int_range("n_times", n_times, 8, 4096)
    if not sol.converged:
        raise InputError("the trim did not converge: no orbit to control")
    v = sol.variables
    p = np.array([v["roll_amplitude"], v.get("roll_mean", 0.0), v["pitch_amplitude"], v["pitch_phase"],
                  v.get("deviation_amplitude", 0.0), v.get("deviation_phase", 0.0), 0.0, 0.0])
    t0 = problem.nlp.grid_offset * sol.T / problem.nlp.N
    times = t0 + np.linspace(0.0, sol.T, n_times, endpoint=False)
    return HoverTrim(problem.model_at(sol), p, 1.0 / sol.T, times, problem.state_at(sol, times))


def wing_angles(p, t, frequency_hz: float):
    """(α, β, γ) (3,) of one wing at time t (s) for parameters p (8,) of :data:`WING_PARAMETERS` (CasADi)."""
    w = 2.0 * math.pi * frequency_hz
    ph = w * t + p[5]
    return ca.vertcat(p[1] + p[0] * ca.sin(w * t), p[2] * ca.sin(w * t + p[3]),
                      p[6] + p[4] * ca.sin(ph) + p[7] * ca.cos(ph))


def input_matrices(inputs) -> tuple[np.ndarray, np.ndarray]:
    """(E_right, E_left) (8, m): the per-wing parameter changes of an input vector u (m,)."""
    inputs = check_inputs(inputs)
    E = np.zeros((2, len(WING_PARAMETERS), len(inputs)))
    for j, name in enumerate(inputs):
        par, kind = name.rsplit("_", 1)
        i = WING_PARAMETERS.index(par)
        E[0, i, j] = 1.0
        E[1, i, j] = 1.0 if kind == "sym" else -1.0
    return E[0], E[1]


def check_inputs(inputs) -> tuple[str, ...]:
    inputs = tuple(inputs)
    bad = [n for n in inputs if n not in ALL_INPUTS]
    if bad or not inputs or len(set(inputs)) != len(inputs):
        raise InputError(f"inputs must be distinct names of {list(ALL_INPUTS)}, got {list(inputs)}")
    return inputs


def _angles_and_rates(trim: HoverTrim, pR, pL, tau, t_of_tau):
    """θ, θ̇, θ̈ of both wings as expressions of the local time τ (AD in τ)."""
    out = []
    for p in (pR, pL):
        th = wing_angles(p, t_of_tau, trim.frequency_hz)
        dth = ca.jacobian(th, tau)
        out += [th, dth, ca.jacobian(dth, tau)]
    return out


def control_terms(trim: HoverTrim, inputs) -> ca.Function:
    """``Function(t, x, u) -> (xdot, force_body, moment_body, dxdot/dx, dxdot/du, dF/du, dM/du)`` at constant
    parameters p* + E u (u (m,) rad; loads on the fuselage about O, body axes)."""
    ER, EL = input_matrices(inputs)
    m = ER.shape[1]
    t, x, u = ca.SX.sym("t"), ca.SX.sym("x", trim.model.nx), ca.SX.sym("u", m)
    p = ca.DM(trim.parameters)
    ang = _angles_and_rates(trim, p + ca.mtimes(ca.DM(ER), u), p + ca.mtimes(ca.DM(EL), u), t, t)
    w0, z0 = trim.model.modal_parameters()
    out = trim.model.function(x, *ang, ca.DM(w0), ca.DM(z0))
    names = trim.model.function.name_out()
    f, F, M = (out[names.index(k)] for k in ("xdot", "force_body", "moment_body"))
    return ca.Function("control_terms", [t, x, u],
                       [f, F, M, ca.jacobian(f, x), ca.jacobian(f, u), ca.jacobian(F, u), ca.jacobian(M, u)],
                       ["t", "x", "u"], ["xdot", "force_body", "moment_body", "A", "B", "dF", "dM"])


def _basis(q, qdot, nx: int) -> tuple[np.ndarray, np.ndarray]:
    """B(t), Ḃ(t) (nx, 12) of the extended averaged coordinates (r_N, δφ_N, v_B, ω_B)."""
    B, Bd = np.zeros((nx, 12)), np.zeros((nx, 12))
    B[0:3, 0:3] = np.eye(3)
    for i in range(3):
        e = np.r_[0.0, np.eye(3)[i]]
        B[3:7, 3 + i] = 0.5 * quaternion_product(e, q)
        Bd[3:7, 3 + i] = 0.5 * quaternion_product(e, qdot)
    B[7:13, 6:12] = np.eye(6)
    return B, Bd


def _along_orbit(trim: HoverTrim, inputs, u=None, *, jacobians: bool = True) -> list[dict]:
    fn = control_terms(trim, inputs)
    if not jacobians:
        ins = fn.mx_in()
        fn = ca.Function("loads", ins, fn.call(ins)[:3])
    M = len(trim.times)
    u = np.zeros(fn.size1_in(2)) if u is None else np.asarray(u, float)
    res = fn.map(M)(trim.times[None, :], trim.states.T, np.tile(u[:, None], (1, M)))
    if not jacobians:
        f, F, Mo = (np.asarray(r, float) for r in res)
        return [{"f": f[:, k], "F": F[:, k], "M": Mo[:, k]} for k in range(M)]
    f, F, Mo, A, B, dF, dM = (np.asarray(r, float) for r in res)
    nx, m = trim.model.nx, len(u)
    return [{"f": f[:, k], "F": F[:, k], "M": Mo[:, k], "A": A[:, k * nx:(k + 1) * nx],
             "B": B[:, k * m:(k + 1) * m], "dF": dF[:, k * m:(k + 1) * m], "dM": dM[:, k * m:(k + 1) * m]}
            for k in range(M)]


def cycle_averages(trim: HoverTrim, inputs, u) -> dict:
    """The cycle averages at constant inputs u (m,) rad, body frozen on the orbit: ``force_body`` (3,) N,
    ``moment_body`` (3,) N·m, ``xi_dot`` (12,) (1/T) ∫ B⁺ f dt in :data:`EXTENDED_STATES` units per second."""
    rows = _along_orbit(trim, inputs, u, jacobians=False)
    xi = [np.linalg.pinv(_basis(x[3:7], r["f"][3:7], trim.model.nx)[0]) @ r["f"]
          for r, x in zip(rows, trim.states, strict=True)]
    return {"force_body": np.mean([r["F"] for r in rows], axis=0),
            "moment_body": np.mean([r["M"] for r in rows], axis=0), "xi_dot": np.mean(xi, axis=0)}


def control_derivatives(trim: HoverTrim, inputs=ALL_INPUTS) -> dict:
    """Averaged model with control derivatives, by AD of the cycle averages along the orbit (module docstring).

    Returns
    -------
    dict: ``inputs``; ``force`` (3, m) N/rad and ``moment`` (3, m) N·m/rad, the derivatives of the cycle-averaged
    loads on the fuselage (body axes, about O); ``A_extended`` (12, 12), ``B_extended`` (12, m) in
    :data:`EXTENDED_STATES`; ``A`` (8, 8), ``B`` (8, m) on :data:`BODY_STATES` (A equal to
    ``averaged_model``'s); ``state_space`` (control.StateSpace, named states and inputs, C = I);
    ``mean_force_body``, ``mean_moment_body`` (the trim's cycle averages: not 0, the fuselage's momentum rate in
    the rotating body frame keeps an ω × p part).
    """
    import control

    inputs = check_inputs(inputs)
    rows = _along_orbit(trim, inputs)
    nx = trim.model.nx
    As, Bs = [], []
    for r, x in zip(rows, trim.states, strict=True):
        Bm, Bd = _basis(x[3:7], r["f"][3:7], nx)
        P = np.linalg.pinv(Bm)
        As.append(P @ (r["A"] @ Bm - Bd))
        Bs.append(P @ r["B"])
    A12, B12 = np.mean(As, axis=0), np.mean(Bs, axis=0)
    A, B = A12[np.ix_(BODY_INDEX, BODY_INDEX)], B12[BODY_INDEX]
    ss = control.ss(A, B, np.eye(8), np.zeros((8, len(inputs))), states=list(BODY_STATES), inputs=list(inputs),
                    outputs=list(BODY_STATES), name="averaged_hover")
    return {"inputs": inputs, "force": np.mean([r["dF"] for r in rows], axis=0),
            "moment": np.mean([r["dM"] for r in rows], axis=0), "A_extended": A12, "B_extended": B12,
            "A": A, "B": B, "state_space": ss, "mean_force_body": np.mean([r["F"] for r in rows], axis=0),
            "mean_moment_body": np.mean([r["M"] for r in rows], axis=0)}


def select_inputs(derivatives: dict, inputs) -> tuple[np.ndarray, np.ndarray]:
    """(B (8, m'), B_extended (12, m')) of a subset of the computed inputs."""
    idx = [derivatives["inputs"].index(n) for n in check_inputs(inputs)]
    return derivatives["B"][:, idx], derivatives["B_extended"][:, idx]


# --------------------------------------------------------------------------------------
# Wingbeat discretisation with the quintic blend, controllability
# --------------------------------------------------------------------------------------


QUINTIC = (0.0, 0.0, 0.0, 10.0, -15.0, 6.0)
"""Coefficients of s(τ) = 10τ³ − 15τ⁴ + 6τ⁵ in powers of τ (``steering.phase_fraction("quintic")``, Fig. 4.8)."""


def _polynomial_response(A, B, period: float, h: float, coefficients) -> np.ndarray:
    """∫₀^h e^{A(h−τ)} B p(τ/T) dτ for the polynomial p = Σ c_k τ^k, exactly, by one matrix exponential of the
    system driven by the chain w_k = (τ/T)^k (ẇ_k = k w_{k−1} / T; Van Loan's construction)."""
    n, m = B.shape
    K = len(coefficients)
    Mx = np.zeros((n + K * m, n + K * m))
    Mx[:n, :n] = A
    for k, c in enumerate(coefficients):
        Mx[:n, n + k * m:n + (k + 1) * m] = c * B
        if k:
            Mx[n + k * m:n + (k + 1) * m, n + (k - 1) * m:n + k * m] = (k / period) * np.eye(m)
    return scipy.linalg.expm(Mx * h)[:n, n:n + m]


def blended_discretisation(A, B, period: float, fraction: float = 1.0):
    """(E, G₀, G₁) of ξ(t_k + σT) = E ξ_k + G₀ u_k + G₁ u_{k−1} with the quintic blend (σ = ``fraction``).

    E = e^{AσT}, G₀ = ∫₀^{σT} e^{A(σT−τ)} B s(τ/T) dτ, G₁ the same with 1 − s (exact, :func:`_polynomial_response`).
    At σ = 1: (A_d, B₀, B₁), B₀ + B₁ the zero-order hold.
    """
    A, B = np.asarray(A, float), np.asarray(B, float)
    h = fraction * period
    E = scipy.linalg.expm(A * h)
    G0 = _polynomial_response(A, B, period, h, QUINTIC)
    G1 = _polynomial_response(A, B, period, h, (1.0,)) - G0
    return E, G0, G1


def controllability(trim: HoverTrim, A, B, names=BODY_STATES) -> dict:
    """Controllability of the per-beat (zero-order-hold) averaged model in scaled states (lengths / R,
    velocities / 2πfR, rates / 2πf, inputs rad): Kalman rank with :data:`RANK_TOL`, PBH per mode with
    :data:`PBH_TOL`, smallest singular value of the :data:`GRAMIAN_BEATS`-beat Gramian.

    Returns
    -------
    dict: ``rank``, ``n``, ``controllable``, ``singular_values``, ``gramian_min_singular_value``,
    ``gramian_condition``, ``modes``: per eigenvalue of A (1/s) its multiplier per beat, name, PBH value and
    ``controllable``; ``uncontrollable`` (names of the modes below PBH_TOL).
    """
    S = trim.state_scale(names)
    As, Bs = np.asarray(A, float) * S[None, :] / S[:, None], np.asarray(B, float) / S[:, None]
    n = As.shape[0]
    Ad, B0, B1 = blended_discretisation(As, Bs, trim.period)
    Bd = B0 + B1
    C = np.hstack([np.linalg.matrix_power(Ad, k) @ Bd for k in range(n)])
    sv = np.linalg.svd(C, compute_uv=False)
    rank = int(np.sum(sv > RANK_TOL * sv[0]))
    W = sum(np.linalg.matrix_power(Ad, k) @ Bd @ Bd.T @ np.linalg.matrix_power(Ad, k).T
            for k in range(GRAMIAN_BEATS))
    wsv = np.linalg.svd(W, compute_uv=False)
    ev, V = np.linalg.eig(As)
    modes = []
    for k in np.argsort(-ev.real):
        mu = np.exp(ev[k] * trim.period)
        vec = V[:, k] * S  # back to physical units for naming
        group, motion = _name(vec, names, trim, ev[k])
        U_k, sv_k, _ = np.linalg.svd(np.hstack([mu * np.eye(n) - Ad, Bd]))
        lost = _lost_directions(U_k[:, sv_k <= PBH_TOL], names, group, motion)
        modes.append({"eigenvalue_per_s": [float(ev[k].real), float(ev[k].imag)],
                      "multiplier_per_beat": [float(mu.real), float(mu.imag)], "group": group, "motion": motion,
                      "pbh_min_singular_value": float(sv_k[-1]), "controllable": bool(sv_k[-1] > PBH_TOL),
                      "uncontrollable_directions": lost,
                      "unstable": bool(ev[k].real * trim.period > UNSTABLE_TOL)})
    return {"n": n, "rank": rank, "controllable": rank == n, "rank_tol": RANK_TOL, "pbh_tol": PBH_TOL,
            "singular_values": sv.tolist(), "gramian_beats": GRAMIAN_BEATS,
            "gramian_min_singular_value": float(wsv[-1]), "gramian_condition": float(wsv[0] / wsv[-1]),
            "modes": modes,
            "uncontrollable": list(dict.fromkeys(d for m in modes for d in m["uncontrollable_directions"])),
            "unstable_controllable": all(m["controllable"] for m in modes if m["unstable"])}


def _lost_directions(W, names, group, motion) -> list[str]:
    """Names of the uncontrollable directions, W (n, k) the left null vectors of [μI − A_d, B_d] (scaled): at a
    neutral multiplier the k position / heading coordinates with the largest rows of W, otherwise the mode's
    own name (k times)."""
    k = W.shape[1]
    if group != "neutral" or not k:
        return [f"{group} {motion}"] * k
    rows = {nm: float(np.linalg.norm(W[i])) for i, nm in enumerate(names) if nm in ("x_N", "y_N", "z_N", "heading_N")}
    best = sorted(rows, key=rows.get, reverse=True)[:k]
    return ["neutral heading" if nm == "heading_N" else f"neutral {nm[0]} position" for nm in best]


def _name(vec, names, trim: HoverTrim, eigenvalue: complex) -> tuple[str, str]:
    """(group, motion) of an eigenvector (physical units): a zero eigenvalue is a neutral direction named by its
    largest position (/ R) or heading component, any other by its body motion (:func:`name_mode`)."""
    if abs(eigenvalue) * trim.period < 1e-9 and any(n in names for n in ("x_N", "heading_N")):
        R = trim.model.wing.planform.span
        parts = {n: abs(vec[i]) / (R if n != "heading_N" else 1.0) for i, n in enumerate(names)
                 if n in ("x_N", "y_N", "z_N", "heading_N")}
        best = max(parts, key=parts.get)
        return "neutral", "heading" if best == "heading_N" else f"{best[0]} position"
    idx = [i for i, n in enumerate(names) if n in BODY_STATES]
    return name_mode(vec[idx], [names[i] for i in idx], trim.frequency_hz, trim.model.wing.planform.span)


# --------------------------------------------------------------------------------------
# Delay-augmented LQR and the delay margin
# --------------------------------------------------------------------------------------


def delay_augmented(Ad, B0, B1, delay: int) -> tuple[np.ndarray, np.ndarray]:
    """(Φ, Γ) of z_{k+1} = Φ z_k + Γ u_k, z_k = (ξ_{k−d}, u_{k−d−1}, …, u_{k−1}) (n + (d+1)m)."""
    check_int_range("delay", delay, 0, 50)
    n, m = B0.shape
    d = int(delay)
    N = n + (d + 1) * m
    Phi, Gam = np.zeros((N, N)), np.zeros((N, m))
    slot = [n + i * m for i in range(d + 1)]  # u_{k−d−1+i}
    Phi[:n, :n] = Ad
    Phi[:n, slot[0]:slot[0] + m] = B1
    if d >= 1:
        Phi[:n, slot[1]:slot[1] + m] = B0
    else:
        Gam[:n] = B0
    for i in range(d):
        Phi[slot[i]:slot[i] + m, slot[i + 1]:slot[i + 1] + m] = np.eye(m)
    Gam[slot[d]:slot[d] + m] = np.eye(m)
    return Phi, Gam


def lqr_weights(trim: HoverTrim, m: int, bryson: dict | None = None) -> tuple[np.ndarray, np.ndarray]:
    """(Q (8, 8), R (m, m)) by Bryson's rule with :data:`BRYSON` (or ``bryson``) in physical units."""
    b = {**BRYSON, **(bryson or {})}
    s = trim.scales
    lim = np.array([b["angle"]] * 2 + [b["velocity"] * s["velocity"]] * 3 + [b["rate"] * s["rate"]] * 3)
    return np.diag(1.0 / lim**2), np.eye(m) / b["input"] ** 2


def averaged_discrete(trim: HoverTrim, A, B) -> dict:
    """The per-beat model of the averaged ξ̇ = A ξ + B u with the quintic blend (:func:`blended_discretisation`):
    ``Ad``, ``B0``, ``B1``, ``partial(σ)`` → (E, G₀, G₁) for a fraction σ of a beat, ``resolution`` 0 (any σ)."""
    A, B = np.asarray(A, float), np.asarray(B, float)
    Ad, B0, B1 = blended_discretisation(A, B, trim.period)
    return {"kind": "averaged", "Ad": Ad, "B0": B0, "B1": B1, "resolution": 0.0,
            "partial": functools.lru_cache(maxsize=4096)(lambda sigma: blended_discretisation(A, B, trim.period,
                                                                                              sigma))}


MAX_INTEGER_DELAY = 6
"""The integer delays (beats) :func:`delay_margin` checks one by one (and the script redesigns for)."""
MEASUREMENTS = ("sample", "beat_average")
"""``sample``: ξ at a beat start (phase-locked); ``beat_average``: the mean of ξ over the :data:`AVERAGE_SAMPLES`
samples of one beat, ending at a beat start."""
AVERAGE_SAMPLES = 16


def _beat_average(discrete: dict) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(Ē, Ḡ₀, Ḡ₁) of y_k = (1/n) Σ_{j=1..n} ξ(t_{k−1} + jT/n) = Ē ξ_{k−1} + Ḡ₀ u_{k−1} + Ḡ₁ u_{k−2}."""
    n = round(1.0 / discrete["resolution"]) if discrete["resolution"] else AVERAGE_SAMPLES
    parts = [discrete["partial"](j / n) for j in range(1, n + 1)]
    return tuple(np.mean([p[i] for p in parts], axis=0) for i in range(3))


def design_lqr(trim: HoverTrim, discrete: dict, delay: int, bryson: dict | None = None,
               measurement: str = "sample") -> dict:
    """Discrete LQR (``control.dlqr``) on a per-beat model (:func:`averaged_discrete`, :func:`sampled_discrete`)
    augmented with the delay line (:func:`delay_augmented`); Q on ξ, R on u_k by Bryson (:func:`lqr_weights`).

    ``measurement`` (:data:`MEASUREMENTS`): with ``sample`` the controller reads ξ_{k−d} and designs on
    z_k = (ξ_{k−d}, u_{k−d−1}, …, u_{k−1}); with ``beat_average`` it reads y_{k−d}, the mean of ξ over beat k−d−1,
    designs with one beat more of delay and recovers ξ_{k−d−1} = Ē⁻¹ (y_{k−d} − Ḡ₀ u_{k−d−1} − Ḡ₁ u_{k−d−2})
    (:func:`_beat_average`). Either way the law is u_k = −K_y y − K_mem (u_{k−L}, …, u_{k−1}).

    Returns
    -------
    dict: ``K`` (m, 8 + (d'+1)m) of the augmented design (d' = d or d + 1), ``K_state`` (m, 8) its part on ξ,
    ``K_y`` (m, 8), ``K_mem`` (m, L m), ``memory`` L, ``measurement``, ``Q``, ``R``, the model's ``Ad``, ``B0``,
    ``B1``, ``partial``, ``resolution``, ``closed_loop_multipliers`` (complex, of the design model), ``delay`` d,
    ``kind``.
    """
    import control

    if measurement not in MEASUREMENTS:
        raise InputError(f"measurement must be one of {list(MEASUREMENTS)}, got {measurement!r}")
    check_int_range("delay", delay, 0, 50)
    Ad, B0, B1 = discrete["Ad"], discrete["B0"], discrete["B1"]
    m = B0.shape[1]
    d_design = int(delay) + (measurement == "beat_average")
    Phi, Gam = delay_augmented(Ad, B0, B1, d_design)
    Q, R = lqr_weights(trim, m, bryson)
    Qa = np.zeros_like(Phi)
    Qa[:8, :8] = Q
    K, _, ev = control.dlqr(Phi, Gam, Qa, R)
    K = np.asarray(K, float)
    ev = np.asarray(ev, complex)
    K_y, K_mem = K[:, :8].copy(), K[:, 8:].copy()  # memory slot i: u_{k−L+i}, L = d_design + 1
    if measurement == "beat_average":
        Eb, Gb0, Gb1 = _beat_average(discrete)
        K_y = K[:, :8] @ np.linalg.inv(Eb)
        K_mem[:, 0:m] -= K_y @ Gb1
        K_mem[:, m:2 * m] -= K_y @ Gb0
    return {**discrete, "K": K, "K_state": K[:, :8], "K_y": K_y, "K_mem": K_mem, "memory": d_design + 1,
            "measurement": measurement, "Q": Q, "R": R, "delay": int(delay),
            "closed_loop_multipliers": ev[np.argsort(-np.abs(ev))]}


def delayed_closed_loop(design: dict, true_delay: float) -> np.ndarray:
    """The design model's closed loop per beat with the design's gain and a true measurement delay D (beats, ≥ 0).

    State (ξ_k, …, ξ_{k−L}, u_{k−1}, …, u_{k−L−1}); each sample ξ(t_k − D'T) for fractional D' from the exact
    intra-beat solution of the design's model (``partial(1 − frac(D'))``); the beat average shifted by D.
    """
    check_positive("true_delay", true_delay, allow_zero=True, allow_symbolic=False)
    Ad, B0, B1 = design["Ad"], design["B0"], design["B1"]
    n, m = B0.shape
    avg = design["measurement"] == "beat_average"
    n_avg = (round(1.0 / design["resolution"]) if design["resolution"] else AVERAGE_SAMPLES) if avg else 1
    Lc = design["memory"]
    L = max(int(math.floor(true_delay + 1.0 + 1e-12)) + 2, Lc)
    N = n * (L + 1) + m * (L + 1)

    def xi(i):
        return slice(n * i, n * (i + 1))

    def uu(i):  # u_{k−i}, i ≥ 1
        o = n * (L + 1) + m * (i - 1)
        return slice(o, o + m)

    meas = np.zeros((n, N))
    for i in range(n_avg):  # samples ξ(t_k − DT − iT/n_avg) (one for "sample")
        Dp = true_delay + i / n_avg
        j = int(math.floor(Dp + 1e-9))
        frac = Dp - j
        if frac < 1e-9:
            meas[:, xi(j)] += np.eye(n) / n_avg
        else:
            E, G0, G1 = design["partial"](1.0 - frac)
            meas[:, xi(j + 1)] += E / n_avg
            meas[:, uu(j + 1)] += G0 / n_avg
            meas[:, uu(j + 2)] += G1 / n_avg
    ctrl = -design["K_y"] @ meas  # u_k as a row block on X_k
    for i in range(Lc):  # memory slot i: u_{k−Lc+i}
        ctrl[:, uu(Lc - i)] -= design["K_mem"][:, i * m:(i + 1) * m]
    T = np.zeros((N, N))
    T[xi(0)] = Ad @ np.eye(n, N) + B0 @ ctrl
    T[xi(0), uu(1)] += B1
    for i in range(1, L + 1):
        T[xi(i), xi(i - 1)] = np.eye(n)
    T[uu(1)] = ctrl
    for i in range(2, L + 2):
        T[uu(i), uu(i - 1)] = np.eye(m)
    return T


def spectral_radius(M: np.ndarray) -> float:
    return float(np.max(np.abs(np.linalg.eigvals(M))))


def delay_margin(design: dict, max_delay: float = 10.0, step: float = 0.05) -> dict:
    """The interval of true delays (beats) around the design delay in which the design model's closed loop is
    stable (spectral radius < 1), from a scan refined by bisection to 1e-3 beat (the averaged model with a
    sample) or on the grid j / 16 (the sampled model, and any beat-average design); the integer delays tolerated."""
    check_positive("max_delay", max_delay, allow_symbolic=False)
    d = design["delay"]
    res = design["resolution"] or (1.0 / AVERAGE_SAMPLES if design["measurement"] == "beat_average" else 0.0)
    step = res if res else step

    def stable(D):
        return spectral_radius(delayed_closed_loop(design, D)) < 1.0

    if not stable(d):
        return {"design_delay": d, "stable_at_design": False, "lower": None, "upper": None, "integers": []}

    def edge(direction):
        D = float(d)
        while True:
            nxt = D + direction * step
            if nxt < 0.0:
                return 0.0
            if nxt > max_delay:
                return math.inf
            if not stable(nxt):
                lo, hi = D, nxt
                while not res and abs(hi - lo) > 1e-3:
                    mid = 0.5 * (lo + hi)
                    lo, hi = (mid, hi) if stable(mid) else (lo, mid)
                return lo
            D = nxt

    up, lo = edge(+1), edge(-1)
    ints = [k for k in range(0, int(min(max_delay, MAX_INTEGER_DELAY)) + 1) if stable(float(k))]
    return {"design_delay": d, "stable_at_design": True, "lower": lo, "upper": up, "integers": ints,
            "spectral_radius_at_design": spectral_radius(delayed_closed_loop(design, d)),
            "resolution_beats": res or 1e-3, "model": design.get("kind"),
            "note": "true measurement delay in wingbeats, gain fixed; upper = inf means stable up to max_delay"}
