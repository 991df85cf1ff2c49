"""The free hover's closed loop in the full flapping model: one wingbeat as a map, beat-by-beat simulation
with the stabiliser, response metrics and the closed-loop Floquet multipliers.

The controller and the design models are in :mod:`flapopt.analysis.free_flight_control` (see its docstring and
``docs/hover_control.md``). Here the full model (:class:`~flapopt.model.free_flight.FreeFlightModel`, both wings,
body free, the 13 + 4n state) is integrated by CVODES one beat at a time with the kinematic parameters blended
from the previous beat's to the next by the seed's quintic (Fig. 4.8), θ̇ and θ̈ by AD in t; the state is
measured against the trim orbit (:func:`measure`: tilt, heading twist, body-frame velocity differences). All SI.
"""

from __future__ import annotations

import math

import casadi as ca
import numpy as np

from flapopt.analysis import cvodes
from flapopt.analysis.free_flight_control import (
    AVERAGE_SAMPLES,
    HoverTrim,
    _angles_and_rates,
    check_inputs,
    input_matrices,
)
from flapopt.analysis.free_flight_stability import (
    classify_multipliers,
    quaternion_basis,
    quaternion_product,
    reduce_monodromy,
)
from flapopt.analysis.steering import phase_fraction
from flapopt.errors import ComputeError, InputError, check_int_range

DECAY_TOL = 0.05
"""A closed-loop run is "stable" if over its last beat the tilt and rate errors are ≤ DECAY_TOL × their peaks."""
SETTLE_FRACTION = 0.05
"""Settling time: the last time the tilt (or rate) error exceeds SETTLE_FRACTION × its peak."""
BEAT_TOL = {"abstol": 1e-12, "reltol": 1e-9, "max_num_steps": 200000}



def sampled_discrete(beat: BeatMap, lin: dict | None = None) -> dict:
    """The per-beat model of the full flapping model sampled at the beat starts, in the averaged coordinates ξ:
    ξ(t_k + σT) = E(σ) ξ_k + G₀(σ) u_k + G₁(σ) u_{k−1} with E = M_σ Φ_σ P, G = M_σ Γ_σ (M_σ the measurement at the
    trim's phase σ, P the state change of ξ at t₀, the wing modes started on their trim motion), from the forward
    sensitivities of :meth:`BeatMap.linearisation`; σ on the grid j / n_sub (``resolution``)."""
    trim = beat.trim
    lin = beat.linearisation() if lin is None else lin
    nx, n = trim.model.nx, beat.n_sub
    M = len(trim.times)
    P = np.zeros((nx, 8))
    P[3:7, 0:2] = quaternion_basis(trim.x0[3:7])[:, 0:2]
    P[7:13, 2:8] = np.eye(6)
    tab = [(np.eye(8), np.zeros((8, beat.m)), np.zeros((8, beat.m)))]
    for j in range(n):
        Mj = measurement_matrix(trim.states[((j + 1) * (M // n)) % M], nx)
        tab.append((Mj @ lin["Phi_j"][j] @ P, Mj @ lin["Gamma_next_j"][j], Mj @ lin["Gamma_prev_j"][j]))

    def partial(sigma):
        j = int(round(sigma * n))
        if abs(j - sigma * n) > 1e-6:
            raise InputError(f"the sampled model has fractions j/{n} of a beat only, got {sigma}")
        return tab[j]

    Ad, B0, B1 = tab[-1]
    return {"kind": "sampled", "Ad": Ad, "B0": B0, "B1": B1, "resolution": 1.0 / n, "partial": partial}



# --------------------------------------------------------------------------------------
# The full model, beat by beat
# --------------------------------------------------------------------------------------


def measure(x, x_ref) -> tuple[np.ndarray, float]:
    """(ξ (8,) of :data:`BODY_STATES`, heading ψ (rad)) of a full state against the trim state at the same phase.

    The attitude error e = q ⊗ q*⁻¹ (inertial) is split into a heading twist about Z_N and a tilt,
    e = q_z(ψ) ⊗ t; ξ's angles are the tilt's rotation vector (X, Y components in the heading frame, the
    small inertial rotations of the averaged model to first order); v, ω are body-frame differences.
    """
    q = np.asarray(x[3:7], float) / np.linalg.norm(x[3:7])
    qr = np.asarray(x_ref[3:7], float) / np.linalg.norm(x_ref[3:7])
    e = quaternion_product(q, np.r_[qr[0], -qr[1:]])
    if e[0] < 0:
        e = -e
    tw = np.array([e[0], 0.0, 0.0, e[3]]) / math.hypot(e[0], e[3])
    t = quaternion_product(np.r_[tw[0], -tw[1:]], e)
    s = np.linalg.norm(t[1:])
    vec = np.zeros(3) if s == 0 else t[1:] * (2.0 * math.atan2(s, t[0]) / s)
    xi = np.r_[vec[:2], np.asarray(x[7:13], float) - np.asarray(x_ref[7:13], float)]
    return xi, 2.0 * math.atan2(tw[3], tw[0])


def measurement_matrix(x_ref, nx: int) -> np.ndarray:
    """∂ξ/∂x (8, nx) of :func:`measure` at the trim state (heading 0)."""
    M = np.zeros((8, nx))
    M[0:2, 3:7] = np.linalg.inv(quaternion_basis(np.asarray(x_ref[3:7], float)))[0:2]
    M[2:8, 7:13] = np.eye(6)
    return M


class BeatMap:
    """One wingbeat of the full model (CVODES) with the parameters blended from u_prev to u_next.

    ``step(x, u_prev, u_next)`` → (states (n_sub, nx) at t₀ + (j/n_sub) T, j = 1..n_sub, relative to the beat's
    start); the beats are identical maps (the kinematics are T-periodic, the blend uses the local time).
    """

    def __init__(self, trim: HoverTrim, inputs, samples_per_beat: int = 16):
        check_int_range("samples_per_beat", samples_per_beat, 1, 1024)
        self.trim, self.inputs = trim, check_inputs(inputs)
        ER, EL = input_matrices(self.inputs)
        m, nx, T = ER.shape[1], trim.model.nx, trim.period
        self.m, self.n_sub = m, samples_per_beat
        tau, x = ca.SX.sym("tau"), ca.SX.sym("x", nx)
        up, un = ca.SX.sym("u_prev", m), ca.SX.sym("u_next", m)
        s = phase_fraction("quintic", tau / T)
        u = up + s * (un - up)
        p = ca.DM(trim.parameters)
        ang = _angles_and_rates(trim, p + ca.mtimes(ca.DM(ER), u), p + ca.mtimes(ca.DM(EL), u), tau, trim.t0 + tau)
        w0, z0 = trim.model.modal_parameters()
        xdot = trim.model.dynamics(x, *ang, ca.DM(w0), ca.DM(z0))
        self.angles = ca.Function("angles", [tau, up, un], [ang[0], ang[3]], ["tau", "u_prev", "u_next"],
                                  ["theta_right", "theta_left"])
        grid = [T * (j + 1) / samples_per_beat for j in range(samples_per_beat)]
        dae = {"t": tau, "x": x, "p": ca.vertcat(up, un), "ode": xdot}
        self.F = ca.integrator("beat", "cvodes", dae, 0.0, grid, {**BEAT_TOL, **cvodes.OPTIONS})
        self.grid = np.array(grid)

    def step(self, x, u_prev, u_next) -> np.ndarray:
        out = cvodes.call(self.F, x0=np.asarray(x, float), p=np.r_[u_prev, u_next])
        return np.asarray(out["xf"], float).T

    def linearisation(self) -> dict:
        """The per-beat map linearised at the trim by CVODES forward sensitivities (AD of the integrator):
        at each output time jT/n_sub (j = 1..n_sub) Φ_j = ∂x/∂x₀, Γ₀_j = ∂x/∂u_next, Γ₁_j = ∂x/∂u_prev; ``Phi``,
        ``Gamma_next``, ``Gamma_prev`` those at T (Φ the monodromy); ``x_end`` x(T)."""
        nx, m, n = self.trim.model.nx, self.m, self.n_sub
        x0, pu = ca.MX.sym("x0", nx), ca.MX.sym("p", 2 * m)
        xf = ca.vec(self.F(x0=x0, p=pu)["xf"])
        G = ca.Function("G", [x0, pu], [xf, ca.jacobian(xf, x0), ca.jacobian(xf, pu)])
        xs, J, Jp = (np.asarray(v, float) for v in cvodes.call(G, self.trim.x0, np.zeros(2 * m)))
        Phi = [J[j * nx:(j + 1) * nx] for j in range(n)]
        G1 = [Jp[j * nx:(j + 1) * nx, :m] for j in range(n)]
        G0 = [Jp[j * nx:(j + 1) * nx, m:] for j in range(n)]
        return {"x_end": xs.ravel()[-nx:], "Phi": Phi[-1], "Gamma_prev": G1[-1], "Gamma_next": G0[-1],
                "Phi_j": Phi, "Gamma_prev_j": G1, "Gamma_next_j": G0}


def simulate(beat: BeatMap, x_start, beats: int, *, gain: dict | None = None, stop_tilt_deg: float = 60.0) -> dict:
    """March the full model ``beats`` wingbeats from ``x_start`` (at t₀), open loop (``gain`` None) or with the
    delayed LQR of :func:`design_lqr` (u_k = −K (ξ_{k−d}, u_{k−d−1}, …, u_{k−1}), ξ by :func:`measure` at the
    beat starts; before t₀ the flier was on the trim: ξ = 0, u = 0). Stops when the tilt error exceeds
    ``stop_tilt_deg`` or CVODES fails (``diverged``).

    Returns
    -------
    dict: ``t`` (K,) s, ``states`` (K, nx), ``theta_right``, ``theta_left`` (K, 3) rad, ``tilt_deg`` (K,),
    ``heading_deg``, ``xi`` (K, 8) errors against the trim at the same phase; ``beat_xi`` (beats+1, 8),
    ``inputs`` (beats, m) rad (u_k of beat k), ``completed`` (beats run), ``diverged``, ``message``.
    """
    check_int_range("beats", beats, 1, 10000)
    trim, m, n_sub = beat.trim, beat.m, beat.n_sub
    M = len(trim.times)
    if M % n_sub:
        raise InputError(f"the trim's {M} samples must be a multiple of samples_per_beat = {n_sub}")
    ref = trim.states[::M // n_sub]  # trim at the phases j T / n_sub
    d, Lc = (gain["delay"], gain["memory"]) if gain else (0, 0)
    avg = bool(gain) and gain["measurement"] == "beat_average"
    if avg and (round(1.0 / gain["resolution"]) if gain["resolution"] else AVERAGE_SAMPLES) != n_sub:
        raise InputError(f"the beat-average design needs samples_per_beat = {AVERAGE_SAMPLES}, got {n_sub}")
    x = np.asarray(x_start, float).copy()
    y_hist, u_hist = [np.zeros(8)] if avg else [], []  # y_k: what the controller reads of beat k
    th0 = beat.angles(0.0, np.zeros(m), np.zeros(m))
    rows = {"t": [trim.t0], "states": [x], "tr": [np.asarray(th0[0], float).ravel()],
            "tl": [np.asarray(th0[1], float).ravel()]}
    diverged, message, k = False, "", 0
    for k in range(beats):
        if not avg:
            y_hist.append(measure(x, ref[0])[0])
        if gain:
            old = [u_hist[i] if i >= 0 else np.zeros(m) for i in range(k - Lc, k)]
            meas = y_hist[k - d] if k - d >= 0 else np.zeros(8)
            u_k = -gain["K_y"] @ meas - gain["K_mem"] @ np.r_[*old]
        else:
            u_k = np.zeros(m)
        u_prev = u_hist[-1] if u_hist else np.zeros(m)
        u_hist.append(u_k)
        try:
            xs = beat.step(x, u_prev, u_k)
        except ComputeError as exc:
            diverged, message = True, f"beat {k}: {exc}"
            break
        for j in range(n_sub):
            th = beat.angles(beat.grid[j], u_prev, u_k)
            rows["t"].append(trim.t0 + k * trim.period + beat.grid[j])
            rows["states"].append(xs[j])
            rows["tr"].append(np.asarray(th[0], float).ravel())
            rows["tl"].append(np.asarray(th[1], float).ravel())
        if avg:
            y_hist.append(np.mean([measure(xs[j], ref[(j + 1) % n_sub])[0] for j in range(n_sub)], axis=0))
        x = xs[-1]
        tilt = math.degrees(np.linalg.norm(measure(x, ref[0])[0][:2]))
        if not np.all(np.isfinite(x)) or tilt > stop_tilt_deg:
            diverged, message = True, f"tilt {tilt:.1f} deg > {stop_tilt_deg} deg after beat {k + 1}"
            k += 1
            break
    else:
        k = beats
    states = np.array(rows["states"])
    xi, head = zip(*(measure(s, ref[i % n_sub]) for i, s in enumerate(states)), strict=True)
    xi = np.array(xi)
    beat_xi = xi[::n_sub]
    return {"t": np.array(rows["t"]), "states": states, "theta_right": np.array(rows["tr"]),
            "theta_left": np.array(rows["tl"]), "xi": xi, "tilt_deg": np.degrees(np.linalg.norm(xi[:, :2], axis=1)),
            "heading_deg": np.degrees(np.array(head)), "beat_xi": beat_xi,
            "inputs": np.array(u_hist[:k]).reshape(-1, m),
            "completed": int(k), "diverged": diverged, "message": message, "closed_loop": gain is not None,
            "inputs_names": beat.inputs, "samples_per_beat": n_sub}


def response_metrics(run: dict, trim: HoverTrim) -> dict:
    """Peak tilt (deg), settling time (s and beats, :data:`SETTLE_FRACTION`), actuator use (peak, RMS, deg) and the
    verdict ("stable": all beats run and the last beat's tilt and rate errors ≤ :data:`DECAY_TOL` × their peaks)."""
    tilt = run["tilt_deg"]
    rate = np.linalg.norm(run["xi"][:, 5:8], axis=1)
    t = run["t"] - run["t"][0]
    n_sub = run["samples_per_beat"]

    def settle(e):
        above = np.nonzero(e > SETTLE_FRACTION * e.max())[0]
        return float(t[min(above[-1] + 1, len(t) - 1)]) if above.size else 0.0

    last = slice(-n_sub - 1, None)
    decayed = bool(tilt[last].max() <= DECAY_TOL * tilt.max() and rate[last].max() <= DECAY_TOL * rate.max())
    full = run["completed"] > 0 and not run["diverged"]
    out = {"peak_tilt_deg": float(tilt.max()), "final_tilt_deg": float(tilt[-1]),
           "peak_rate_error_deg_s": float(np.degrees(rate.max())),
           "final_rate_error_deg_s": float(np.degrees(rate[-1])),
           "heading_drift_deg": float(run["heading_deg"][-1]),
           "position_drift_m": float(np.linalg.norm(run["states"][-1, 0:3] - run["states"][0, 0:3])),
           "beats_run": run["completed"], "diverged": run["diverged"], "message": run["message"],
           "decay_tol": DECAY_TOL, "settle_fraction": SETTLE_FRACTION,
           "verdict": "stable" if (full and decayed) else ("diverged" if run["diverged"] else "not decayed")}
    if full and decayed:
        ts = max(settle(tilt), settle(rate))
        out.update(settling_time_s=ts, settling_beats=ts / trim.period)
    u = run["inputs"]
    if u.size:
        out["actuators"] = {n: {"peak_deg": float(np.degrees(np.abs(u[:, i]).max())),
                                "rms_deg": float(np.degrees(np.sqrt(np.mean(u[:, i] ** 2))))}
                            for i, n in enumerate(run["inputs_names"])}
    return out


def closed_loop_floquet(beat: BeatMap, design: dict | None, lin: dict | None = None) -> dict:
    """Floquet multipliers of the per-beat map of the full model with the delayed LQR (open loop if ``design`` is
    None), linearised at the trim by CVODES forward sensitivities.

    The closed-loop state is (x_k, ξ_{k−1}, …, ξ_{k−d}, u_{k−d−1}, …, u_{k−1}), ξ_j = M x_j
    (:func:`measurement_matrix`). In the coordinates of ``reduce_monodromy`` the neutral directions (position,
    heading, quaternion norm), which the controller does not read, stay a block of their own.

    Returns
    -------
    dict: ``neutral`` (label -> [re, im]), ``neutral_max_deviation`` max |μ − 1|, ``multipliers`` (the rest,
    [re, im], by decreasing |μ|), ``modes`` (named, open loop only), ``max_abs``, ``stable`` (max |μ| < 1),
    ``coupling``.
    """
    trim = beat.trim
    lin = beat.linearisation() if lin is None else lin
    Phi, G0, G1 = lin["Phi"], lin["Gamma_next"], lin["Gamma_prev"]
    nx, m = Phi.shape[0], beat.m
    red = reduce_monodromy(Phi, trim.x0, trim.model.n_modes)
    Tm = red["transform"]
    neutral_idx, rest_idx = [0, 1, 2, 5, 6], [3, 4] + list(range(7, nx))
    out = {"neutral": {k: [v.real, v.imag] for k, v in red["neutral_multipliers"].items()},
           "orbit_closure": float(np.abs(lin["x_end"] - trim.x0).max())}
    if design is None:
        modes = classify_multipliers(red["physical"], red["physical_names"], trim.period, trim.frequency_hz,
                                     trim.model.wing.planform.span, trim.model.mass_data.mass)
        mu = np.array([complex(*md["multiplier"]) for md in modes])
        out.update(modes=modes, coupling=red["coupling"])
    else:
        d, Lc, Ky, Km = design["delay"], design["memory"], design["K_y"], design["K_mem"]
        avg = design["measurement"] == "beat_average"
        Mx = measurement_matrix(trim.x0, nx)
        nY = d + 1 if avg else d  # sample: ξ_{k−1−i}, i < d; beat average: y_{k−i}, i ≤ d
        N = nx + 8 * nY + m * Lc
        ys = [slice(nx + 8 * i, nx + 8 * (i + 1)) for i in range(nY)]
        us = [slice(nx + 8 * nY + m * i, nx + 8 * nY + m * (i + 1)) for i in range(Lc)]  # u_{k−Lc+i}
        meas = np.zeros((8, N))
        if avg:
            meas[:, ys[d]] = np.eye(8)
        elif d == 0:
            meas[:, :nx] = Mx
        else:
            meas[:, ys[d - 1]] = np.eye(8)
        ctrl = -Ky @ meas
        for i in range(Lc):
            ctrl[:, us[i]] -= Km[:, i * m:(i + 1) * m]
        Tcl = np.zeros((N, N))
        Tcl[:nx, :nx] = Phi
        Tcl[:nx] += G0 @ ctrl
        Tcl[:nx, us[-1]] += G1
        if avg:
            M = len(trim.times)
            n = beat.n_sub
            Ms = [measurement_matrix(trim.states[((j + 1) * (M // n)) % M], nx) for j in range(n)]
            Tcl[ys[0], :nx] = sum(Mj @ P for Mj, P in zip(Ms, lin["Phi_j"], strict=True)) / n
            Tcl[ys[0]] += sum(Mj @ G for Mj, G in zip(Ms, lin["Gamma_next_j"], strict=True)) @ ctrl / n
            Tcl[ys[0], us[-1]] += sum(Mj @ G for Mj, G in zip(Ms, lin["Gamma_prev_j"], strict=True)) / n
        elif d:
            Tcl[ys[0], :nx] = Mx
        for i in range(1, nY):
            Tcl[ys[i], ys[i - 1]] = np.eye(8)
        for i in range(Lc - 1):
            Tcl[us[i], us[i + 1]] = np.eye(m)
        Tcl[us[-1]] = ctrl
        Tbig = np.eye(N)
        Tbig[:nx, :nx] = Tm
        Tc = np.linalg.solve(Tbig, Tcl @ Tbig)
        rest = rest_idx + list(range(nx, N))
        out["neutral"] = {lab: [float(Tc[i, i].real), 0.0] for lab, i in
                          zip(("position_x", "position_y", "position_z", "heading", "quaternion_norm"), neutral_idx,
                              strict=True)}
        out["coupling"] = float(np.abs(Tc[np.ix_(rest, neutral_idx)]).max() / np.abs(Tc).max())
        mu = np.linalg.eigvals(Tc[np.ix_(rest, rest)])
        mu = mu[np.argsort(-np.abs(mu))]
        out["neutral_block_eigenvalues"] = [[float(v.real), float(v.imag)]
                                            for v in np.linalg.eigvals(Tc[np.ix_(neutral_idx, neutral_idx)])]
    out["neutral_max_deviation"] = float(max(abs(complex(*v) - 1.0) for v in out["neutral"].values()))
    out["multipliers"] = [[float(v.real), float(v.imag)] for v in mu]
    out["max_abs"] = float(np.abs(mu).max())
    out["stable"] = bool(out["max_abs"] < 1.0)
    return out
