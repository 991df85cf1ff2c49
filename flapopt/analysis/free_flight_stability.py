"""Floquet stability of a free-flight periodic orbit (body + two wings), with the neutral directions removed.

Monodromy Φ of the full 13 + 4n state of :class:`flapopt.model.free_flight.FreeFlightModel` over one
wingbeat, by **CVODES shooting** with forward sensitivities (the AD Jacobian of the integrator,
:func:`monodromy_cvodes`), quaternion gain k = 0 (the physical equations). The collocation's own monodromy
(:meth:`flapopt.ocp.Collocation.monodromy`) covers the longitudinal subspace the symmetric trim NLP carries
(:func:`collocation_longitudinal`); both are reported.

**Coordinates** (:func:`reduce_monodromy`). The quaternion's 4 components are replaced by three small
inertial rotations δφ_N (about X_N, Y_N, Z_N: δq = ½ (0, δφ_N) ⊗ q) and the norm direction δq ∝ q. Nothing in
the equations depends on the position r_N, on the heading (a rotation about Z_N, the gravity axis) or on |q|
(C(q) is written for q/|q|, q̇ is linear in q). In the order (r_N, δφ_Z, norm | rest) Φ is block upper
triangular: the first block's eigenvalues are the **neutral multipliers** (exactly 1 in exact arithmetic;
their numerical values are reported), the rest — (δφ_X, δφ_Y, v_B, ω_B, modes) — carries the physical ones.
The coupling block ∂rest(T)/∂neutral(0) is reported (≈ 0 to the integrator's accuracy).

**Names.** Each physical eigenvector is named by its dominant body motion: longitudinal surge (u), heave (w),
pitch (θ, q) — lateral sway (v), roll (φ, p), yaw (r) — or a wing mode, with velocities made comparable to
angles by the wingtip speed scale 2π f R and rates by 2π f. An unstable multiplier (|μ| > 1) has a time to
double T ln 2 / ln|μ|. An unstable orbit is a valid trim: ``classification`` says "orbit found, open-loop
unstable".
"""

from __future__ import annotations

import math

import casadi as ca
import numpy as np

from flapopt.analysis import cvodes
from flapopt.analysis.periodic import integrate, integrator
from flapopt.errors import InputError
from flapopt.model.free_flight import FreeFlightModel
from flapopt.model.kinematics import Kinematics

NEUTRAL_TOL = 1e-6
"""|μ − 1| below which a multiplier of the neutral block counts as 1 (CVODES at rtol 1e-10)."""
UNIT_CIRCLE_TOL = 1e-6
"""|μ| within this of 1 is marginal; above, unstable."""
LONG_NAMES = ("surge", "heave", "pitch")
LAT_NAMES = ("sway", "roll", "yaw")


def quaternion_product(a, b):
    a0, av, b0, bv = a[0], np.asarray(a[1:]), b[0], np.asarray(b[1:])
    return np.r_[a0 * b0 - av @ bv, a0 * bv + b0 * av + np.cross(av, bv)]


def quaternion_basis(q) -> np.ndarray:
    """(4, 4): columns δq of small inertial rotations about X_N, Y_N, Z_N (½ (0, e_i) ⊗ q) and the norm, q."""
    q = np.asarray(q, float)
    cols = [0.5 * quaternion_product(np.r_[0.0, e], q) for e in np.eye(3)]
    return np.column_stack([*cols, q])


def monodromy_cvodes(model: FreeFlightModel, right: Kinematics, left: Kinematics, x0, t0: float,
                     period: float) -> tuple[np.ndarray, np.ndarray]:
    """(x(t₀ + T), Φ) of the full state by CVODES with forward sensitivities (AD of the integrator)."""
    rhs = model.rhs(right, left)
    F = integrator(rhs, t0, [t0 + period])
    xs = ca.MX.sym("x0", model.nx)
    xT = F(x0=xs)["xf"]
    G = ca.Function("G", [xs], [xT, ca.jacobian(xT, xs)])
    xT_, Phi = (np.asarray(v, float) for v in cvodes.call(G, np.asarray(x0, float)))
    return xT_.ravel(), Phi


def reduce_monodromy(Phi: np.ndarray, x0, n_modes: int) -> dict:
    """Split Φ (full state, k = 0) into the neutral block and the physical block (module docstring).

    Returns
    -------
    dict: ``neutral_multipliers`` {"position_x/y/z", "heading", "quaternion_norm"} (complex), ``physical``
    (m, m) matrix in the coordinates ``physical_names``, ``coupling`` max |∂rest/∂neutral| (scaled by the
    column's own norm), ``transform`` (nx, nx).
    """
    nx = 13 + 4 * n_modes
    if Phi.shape != (nx, nx):
        raise InputError(f"monodromy must be ({nx}, {nx}), got {Phi.shape}")
    q = np.asarray(x0, float)[3:7]
    q = q / np.linalg.norm(q)
    Tm = np.eye(nx)
    Tm[3:7, 3:7] = quaternion_basis(q)
    Phi_c = np.linalg.solve(Tm, Phi @ Tm)
    # new coordinates: 0-2 r, 3-5 δφ_N (X, Y, Z), 6 norm, 7- v, ω, modes
    neutral = [0, 1, 2, 5, 6]
    rest = [3, 4] + list(range(7, nx))
    names = ["roll_angle_N", "pitch_angle_N", "u", "v", "w", "p", "q", "r"]
    for side in ("right", "left"):
        names += [f"mode{k + 1}_{side}" for k in range(n_modes)] + [f"dmode{k + 1}_{side}" for k in range(n_modes)]
    A = Phi_c[np.ix_(neutral, neutral)]
    C = Phi_c[np.ix_(rest, neutral)]
    D = Phi_c[np.ix_(rest, rest)]
    mu_n = np.linalg.eigvals(A)
    diag = np.diag(A)
    labels = ("position_x", "position_y", "position_z", "heading", "quaternion_norm")
    coupling = float(np.abs(C).max() / max(np.abs(Phi_c).max(), 1e-300))
    return {"neutral_multipliers": dict(zip(labels, diag.astype(complex), strict=True)),
            "neutral_block_eigenvalues": mu_n, "physical": D, "physical_names": names, "coupling": coupling,
            "transform": Tm}


def body_participation(vec: np.ndarray, names, frequency_hz: float, span: float) -> dict:
    """The body motions of an eigenvector (surge, heave, pitch, sway, roll, yaw), each as an angle-like size:
    velocities / (2π f R), rates / (2π f), angles as they are (rad); pitch and roll add angle and rate."""
    om = 2 * math.pi * frequency_hz
    scale = {"u": 1 / (om * span), "v": 1 / (om * span), "w": 1 / (om * span), "p": 1 / om, "q": 1 / om,
             "r": 1 / om, "roll_angle_N": 1.0, "pitch_angle_N": 1.0}
    w = {nm: abs(vec[i]) * scale.get(nm, 0.0) for i, nm in enumerate(names)}
    return {"surge": w["u"], "heave": w["w"], "pitch": w["pitch_angle_N"] + w["q"],
            "sway": w["v"], "roll": w["roll_angle_N"] + w["p"], "yaw": w["r"]}


def name_mode(vec: np.ndarray, names, frequency_hz: float, span: float, wing_mass: float = 1.0) -> tuple[str, str]:
    """(group, motion) of an eigenvector of the physical block.

    Body components are made comparable as angles: velocities / (2π f R), rates / (2π f); modal
    coordinates as tip angles, q / (√m_w R) and q̇ / (√m_w R 2π f). The group is "wing mode" when the modal
    part dominates (motion "symmetric" or "antisymmetric" by the right/left signs), else "longitudinal"
    (surge u, heave w, pitch θ + q) or "lateral" (sway v, roll φ + p, yaw r) by the largest body motion.
    """
    om = 2 * math.pi * frequency_hz
    motion = body_participation(vec, names, frequency_hz, span)
    ms = 1.0 / (math.sqrt(wing_mass) * span)
    modal = {nm: vec[i] * ms * (1 / om if nm.startswith("dmode") else 1.0) for i, nm in enumerate(names)
             if "mode" in nm}
    if modal and sum(abs(v) for v in modal.values()) > sum(motion.values()):
        right = np.array([v for nm, v in modal.items() if nm.endswith("_right")])
        left = np.array([v for nm, v in modal.items() if nm.endswith("_left")])
        sym = np.linalg.norm(right + left) >= np.linalg.norm(right - left)
        return "wing mode", "symmetric" if sym else "antisymmetric"
    best = max(motion, key=motion.get)
    return ("longitudinal" if best in LONG_NAMES else "lateral"), best


def classify_multipliers(D: np.ndarray, names, period: float, frequency_hz: float, span: float,
                         wing_mass: float = 1.0) -> list[dict]:
    """Eigen-decomposition of the physical block: each multiplier with |μ|, exponent log(μ)/T (1/s), its
    name, and the time to double (s) where |μ| > 1."""
    mu, V = np.linalg.eig(D)
    out = []
    for k in np.argsort(-np.abs(mu)):
        group, name = name_mode(V[:, k], names, frequency_hz, span, wing_mass)
        m = complex(mu[k])
        entry = {"multiplier": [m.real, m.imag], "abs": abs(m),
                 "exponent_per_s": [math.log(abs(m)) / period if m != 0 else -math.inf, math.atan2(m.imag, m.real)
                                    / period], "group": group, "motion": name}
        part = body_participation(V[:, k], names, frequency_hz, span)
        total = sum(part.values())
        if total > 0:
            entry["body_participation"] = {nm: v / total for nm, v in part.items()}
        if abs(m) > 1.0 + UNIT_CIRCLE_TOL:
            entry["time_to_double_s"] = period * math.log(2.0) / math.log(abs(m))
            entry["wingbeats_to_double"] = entry["time_to_double_s"] / period
        out.append(entry)
    return out


def classification(modes: list[dict]) -> str:
    """"orbit found, open-loop unstable", "… marginally stable" or "… open-loop stable"."""
    top = max((m["abs"] for m in modes), default=0.0)
    if top > 1.0 + UNIT_CIRCLE_TOL:
        return "orbit found, open-loop unstable"
    if top >= 1.0 - UNIT_CIRCLE_TOL:
        return "orbit found, marginally stable"
    return "orbit found, open-loop stable"


def floquet_analysis(model: FreeFlightModel, right: Kinematics, left: Kinematics, x0, t0: float,
                     period: float) -> dict:
    """The full Floquet analysis of the orbit through ``x0`` at ``t0`` (module docstring).

    Returns
    -------
    dict: ``closure`` max |x(t₀+T) − x0| per state group (the orbit's periodicity in the time domain),
    ``neutral`` (labels -> [re, im]), ``coupling``, ``modes`` (:func:`classify_multipliers`),
    ``floquet_multipliers`` (all 13 + 4n, [re, im]), ``classification``.
    """
    if model.quaternion_gain != 0.0:
        raise InputError("floquet_analysis takes the model with quaternion_gain = 0 (the norm direction neutral)")
    xT, Phi = monodromy_cvodes(model, right, left, x0, t0, period)
    red = reduce_monodromy(Phi, x0, model.n_modes)
    f = 1.0 / period
    modes = classify_multipliers(red["physical"], red["physical_names"], period, f, model.wing.planform.span,
                                 model.mass_data.mass)
    allmu = np.r_[np.linalg.eigvals(red["physical"]), red["neutral_block_eigenvalues"]]
    d = xT - np.asarray(x0, float)
    sl = model.slices
    closure = {k: float(np.abs(d[sl[k]]).max()) if sl[k].stop > sl[k].start else 0.0
               for k in ("position_inertial", "quaternion", "velocity_body", "omega_body")}
    return {"closure": closure, "x_end": xT,
            "neutral": {k: [v.real, v.imag] for k, v in red["neutral_multipliers"].items()},
            "neutral_identified": all(abs(v - 1.0) <= NEUTRAL_TOL for v in red["neutral_multipliers"].values()),
            "coupling": red["coupling"], "modes": modes,
            "floquet_multipliers": [[float(m.real), float(m.imag)] for m in allmu],
            "classification": classification(modes), "monodromy": Phi}


def collocation_longitudinal(problem, sol) -> dict:
    """Multipliers of the collocation's monodromy (the longitudinal states of the symmetric trim NLP).

    The NLP carries (x, z, q₀, q₂, u, w, ω_y, modes) with the Baumgarte gain k: the positions' multipliers are
    1 (neutral), the norm direction's e^{−2kT} (by construction, identified by its eigenvector ∝ (q₀, q₂)).
    """
    nlp = problem.nlp
    Phi_s = nlp.monodromy(sol.w, sol.c)
    S = np.diag(nlp.xs)
    Phi = S @ Phi_s @ np.linalg.inv(S)
    names = nlp.layout.names
    ip = names.indices("state", ["position"])
    iq = names.indices("state", ["attitude"])
    rest = [i for i in range(nlp.nx) if i not in set(ip) | set(iq)]
    q = np.asarray(problem.initial_state(sol)[[3, 5]], float)
    q = q / np.linalg.norm(q)
    Tm = np.eye(nlp.nx)
    Tm[np.ix_(iq, iq)] = np.array([[-0.5 * q[1], q[0]], [0.5 * q[0], q[1]]])  # (pitch about Y_N, norm)
    Phi_c = np.linalg.solve(Tm, Phi @ Tm)
    neutral = list(ip) + [iq[1]]
    phys = [iq[0]] + rest
    mu_phys = np.linalg.eigvals(Phi_c[np.ix_(phys, phys)])
    k = problem.model.quaternion_gain
    return {"position": [complex(Phi_c[i, i]) for i in ip], "quaternion_norm": complex(Phi_c[iq[1], iq[1]]),
            "quaternion_norm_expected": math.exp(-2 * k * sol.T),
            "longitudinal": mu_phys[np.argsort(-np.abs(mu_phys))],
            "coupling": float(np.abs(Phi_c[np.ix_(phys, neutral)]).max() / np.abs(Phi_c).max())}


def time_domain_recheck(problem, sol, *, rtol: float = 1e-4) -> dict:
    """Integrate the full model (k = 0, both wings, body free) by CVODES over one wingbeat from the collocated
    x(t₀) and compare with the collocated orbit: the end state with the start (periodicity) and the states at
    8 interior times with the collocation, relative to each state group's amplitude on the orbit."""
    model = problem.model_at(sol)
    kin = problem.kinematics_of(sol)
    T = sol.T
    t0 = problem.nlp.grid_offset * T / problem.nlp.N
    x0 = problem.initial_state(sol)
    times = t0 + T * np.arange(1, 9) / 8.0
    xs = integrate(model.rhs(kin, kin), x0, t0, times)
    xc = problem.state_at(sol, times - T * (times >= t0 + T - 1e-15))
    xc[-1] = x0
    sl = model.slices
    err = {}
    grid = problem.state_at(sol, np.linspace(0, T, 64, endpoint=False))
    for k in ("position_inertial", "quaternion", "velocity_body", "omega_body"):
        amp = max(float(np.ptp(grid[:, sl[k]], axis=0).max()), 1e-300)
        err[k] = float(np.abs(xs[:, sl[k]] - xc[:, sl[k]]).max() / amp)
    worst = max(err.values())
    return {"passed": bool(worst <= rtol), "rtol": rtol, "relative_error": err, "max_relative_error": worst,
            "lateral_max": float(np.abs(xs[:, [1, 4, 6, 8, 10, 12]]).max()),
            "note": "CVODES (rtol 1e-10) from the collocated x(t0), errors / each group's peak-to-peak on the orbit"}


AVERAGED_STATES = ("roll_angle_N", "pitch_angle_N", "u", "v", "w", "p", "q", "r")
"""The averaged model's states: small inertial rotations about X_N, Y_N (rad), v_B (m/s), ω_B (rad/s)."""


def averaged_model(model: FreeFlightModel, right: Kinematics, left: Kinematics, times, states) -> dict:
    """Wingbeat-averaged stability derivatives of the body, by AD of the cycle average, as a ``control.StateSpace``.

    Along the orbit x*(t), the body perturbation ξ = (δφ_X, δφ_Y, δv_B, δω_B) maps to the full state by
    δx = B(t) ξ (B: the inertial rotations ½ (0, e_i) ⊗ q*(t) in the quaternion block, identity for v, ω;
    position, heading and norm are the neutral directions and left out, the modes are held on their trim
    motion — quasi-static). Then ξ̇ = A(t) ξ with A(t) = B⁺ (∂f/∂x B − Ḃ), ∂f/∂x by CasADi AD, and the averaged
    model is ξ̇ = Ā ξ, Ā = (1/T) ∫ A dt (the rectangle rule on ``times``, spectrally accurate for a periodic
    integrand). No finite differences.

    Parameters
    ----------
    times : (M,) equally spaced over one period (s)
    states : (M, nx) the orbit at ``times``

    Returns
    -------
    dict: ``A`` (8, 8), ``state_space`` (control.StateSpace with B = C = I, D = 0: the inputs are direct
    disturbances of each averaged state), ``eigenvalues`` (complex, by decreasing real part), ``modes``
    (each eigenvalue with the body motion its eigenvector carries, :func:`name_mode`), ``states``
    (:data:`AVERAGED_STATES`).
    """
    import control

    t, x = ca.SX.sym("t"), ca.SX.sym("x", model.nx)
    rhs = model.rhs(right, left)
    f = rhs(t, x)
    jac = ca.Function("body_jacobian", [t, x], [ca.jacobian(f, x), f])
    idx_v = [7, 8, 9, 10, 11, 12]
    As = []
    for tt, xx in zip(np.asarray(times, float), np.asarray(states, float), strict=True):
        J, fx = (np.asarray(v, float) for v in jac(tt, xx))
        q, qd = xx[3:7], fx.ravel()[3:7]
        B = np.zeros((model.nx, 8))
        Bd = np.zeros((model.nx, 8))
        for i in range(2):
            e = np.r_[0.0, np.eye(3)[i]]
            B[3:7, i] = 0.5 * quaternion_product(e, q)
            Bd[3:7, i] = 0.5 * quaternion_product(e, qd)
        for j, k in enumerate(idx_v):
            B[k, 2 + j] = 1.0
        As.append(np.linalg.pinv(B) @ (J @ B - Bd))
    A = np.mean(As, axis=0)
    ss = control.StateSpace(A, np.eye(8), np.eye(8), np.zeros((8, 8)))
    ev, V = np.linalg.eig(A)
    order = np.argsort(-ev.real)
    f_hz = 1.0 / (float(times[1]) - float(times[0])) / len(times)
    modes = []
    for k in order:
        group, motion = name_mode(V[:, k], AVERAGED_STATES, f_hz, model.wing.planform.span)
        modes.append({"eigenvalue_per_s": [float(ev[k].real), float(ev[k].imag)], "group": group, "motion": motion})
    return {"A": A, "state_space": ss, "eigenvalues": ev[order], "modes": modes, "states": AVERAGED_STATES}
