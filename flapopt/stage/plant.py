"""Per-axis plant: DC motor + drive current loop + gear + load, sampled at the drive rate.

Coordinates are on the *motor shaft* (where the encoder sits): θ (rad), ω (rad/s). The load
angle is θ/N. Continuous model, PI current loop (``current_loop_model = "pi"``)::

    J θ̈ = k_t i − b ω − τ_c sgn ω − τ_d          (τ_d: load torque on the motor side)
    L di/dt = V − R i − k_e ω
    V = K_p,c (i_ref − i) + K_i,c z,  ż = i_ref − i    (K_p,c = L ω_c, K_i,c = R ω_c)

with J = J_rotor + J_gear + J_load / (N² η) and τ_d = −τ_load / (N η). The first-order model
replaces the electrical part by di/dt = ω_c (i_ref − i). The linear model drops the Coulomb
term; the nonlinear simulation (:mod:`.simulate`) keeps it and saturates V at
``max_duty × supply_voltage``.

The discrete model maps the current command i_ref[k] (held by a ZOH, applied after the
computation delay τ = d·T_s) to the *sampled* motor angle θ[k]. The delay is realised exactly
(fractional part included) by splitting the ZOH interval, see :func:`discretize`.
"""

from __future__ import annotations

import dataclasses
import functools
import math

import control as ct
import numpy as np
from scipy.linalg import expm

from .load import load_inertia
from .params import Axis, Trajectory


@dataclasses.dataclass(frozen=True)
class AxisPlant:
    """Lumped physical parameters of one axis (SI, motor side).

    Attributes
    ----------
    J : total inertia on the motor shaft (kg·m²)
    J_load : load inertia on the output (kg·m²)
    b : viscous friction (N·m·s/rad), tau_c : Coulomb friction (N·m), motor side
    kt, ke : torque (N·m/A) and back-EMF (V·s/rad) constants
    R, L : armature resistance (Ω) and inductance (H)
    N, eta : gear ratio and efficiency
    wc : current-loop bandwidth (rad/s); current_model : "pi" | "first_order"
    Ts : sample time (s); delay : computation delay (s), a multiple of Ts/substeps
    substeps : simulation sub-steps per sample
    q : encoder quantum (rad, motor shaft)
    v_max : usable voltage (V); i_max : drive peak current (A)
    """

    J: float
    J_load: float
    b: float
    tau_c: float
    kt: float
    ke: float
    R: float
    L: float
    N: float
    eta: float
    wc: float
    current_model: str
    Ts: float
    delay: float
    substeps: int
    q: float
    v_max: float
    i_max: float
    i_cont: float
    i_nominal: float

    @classmethod
    def from_axis(cls, axis: Axis, trajectory: Trajectory | None = None, **overrides) -> AxisPlant:
        """Build from the parameter set; ``trajectory`` selects the wing orientation."""
        m, g, d = axis.motor, axis.gear, axis.drive
        jl = load_inertia(axis.load, trajectory)
        J = m.rotor_inertia + g.inertia + jl / (g.ratio**2 * g.efficiency)
        Ts = 1.0 / d.sample_rate
        h = Ts / d.substeps
        delay = round(d.computation_delay_samples * Ts / h) * h
        p = cls(J=J, J_load=jl, b=m.viscous_friction, tau_c=m.coulomb_friction, kt=m.torque_constant,
                ke=m.back_emf_constant, R=m.resistance, L=m.inductance, N=g.ratio, eta=g.efficiency,
                wc=d.current_loop_bandwidth, current_model=d.current_loop_model, Ts=Ts, delay=delay,
                substeps=d.substeps, q=2 * math.pi / axis.encoder.counts_per_rev,
                v_max=d.max_duty * d.supply_voltage, i_max=d.peak_current,
                i_cont=min(d.continuous_current, m.nominal_current), i_nominal=m.nominal_current)
        return dataclasses.replace(p, **overrides) if overrides else p

    def idealized(self) -> AxisPlant:
        """Friction-free, delay-free plant with an (almost) ideal current loop."""
        return dataclasses.replace(self, b=0.0, tau_c=0.0, delay=0.0, current_model="first_order",
                                   wc=1e3 / self.Ts)

    # -- continuous model -------------------------------------------------------------
    @property
    def current_gains(self) -> tuple[float, float]:
        """(K_p,c in V/A, K_i,c in V/(A·s)) of the PI current loop."""
        return self.L * self.wc, self.R * self.wc

    def continuous(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """(A, B, C, D): inputs [i_ref (A), τ_d (N·m)], outputs [θ (rad), V (V)].

        States: PI model [θ, ω, i, z]; first-order model [θ, ω, i].
        """
        J, b, kt, ke, R, L, wc = self.J, self.b, self.kt, self.ke, self.R, self.L, self.wc
        if self.current_model == "pi":
            kp, ki = self.current_gains
            A = np.array([[0, 1, 0, 0], [0, -b / J, kt / J, 0],
                          [0, -ke / L, -(R + kp) / L, ki / L], [0, 0, -1, 0]], float)
            B = np.array([[0, 0], [0, -1 / J], [kp / L, 0], [1, 0]], float)
            C = np.array([[1, 0, 0, 0], [0, 0, -kp, ki]], float)
            D = np.array([[0, 0], [kp, 0]], float)
        else:
            A = np.array([[0, 1, 0], [0, -b / J, kt / J], [0, 0, -wc]], float)
            B = np.array([[0, 0], [0, -1 / J], [wc, 0]], float)
            # V = L di/dt + R i + k_e ω
            C = np.array([[1, 0, 0], [0, ke, R - L * wc]], float)
            D = np.array([[0, 0], [L * wc, 0]], float)
        return A, B, C, D

    def discrete(self) -> ct.StateSpace:
        """Discrete i_ref[k] → θ[k] with ZOH and the computation delay (python-control)."""
        Ad, Bd, Cd, Dd = self.discrete_matrices()
        return ct.ss(Ad, Bd, Cd, Dd, self.Ts)

    def discrete_matrices(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """(A_d, B_d, C_d, D_d) of :meth:`discrete` (cached; the plant is immutable)."""
        return self._discrete_cache

    @functools.cached_property
    def _discrete_cache(self):
        A, B, C, _ = self.continuous()
        return discretize(A, B[:, :1], C[:1], self.Ts, self.delay)

    def frequency_response(self, w: np.ndarray) -> np.ndarray:
        """P(e^{jωT_s}) of the discrete model at ω (rad/s), shape of ``w`` (rad/A)."""
        Ad, Bd, Cd, Dd = self.discrete_matrices()
        w = np.asarray(w, float)
        z = np.exp(1j * w.ravel() * self.Ts)
        n = Ad.shape[0]
        M = z[:, None, None] * np.eye(n)[None] - Ad[None]
        rhs = np.broadcast_to(Bd.astype(complex), (z.size, n, 1))
        x = np.linalg.solve(M, rhs)[:, :, 0]
        return (x @ Cd[0] + Dd[0, 0]).reshape(w.shape)

    # -- feed-forward physics -----------------------------------------------------------
    @property
    def ideal_ff(self) -> tuple[float, float]:
        """Ideal (velocity, acceleration) feed-forward on the motor shaft: (b/k_t, J/k_t).

        Units A/(rad/s) and A/(rad/s²). With the PI current loop (K_i,c = R ω_c) the loop's
        integrator has to build up the back-EMF voltage k_e ω, so the current falls short of
        the command by ≈ k_e ω̇/(R ω_c) + i̇/ω_c; the first part is an acceleration term added
        here, the second is the lag the feed-forward lead covers.
        """
        ka = self.J / self.kt
        if self.current_model == "pi" and self.R > 0 and self.wc > 0:
            ka += self.ke / (self.R * self.wc)
        return self.b / self.kt, ka

    @property
    def coulomb_ff(self) -> float:
        """Coulomb feed-forward current τ_c / k_t (A)."""
        return self.tau_c / self.kt


def int_expm(A: np.ndarray, B: np.ndarray, t: float) -> tuple[np.ndarray, np.ndarray]:
    """(e^{At}, ∫₀ᵗ e^{Aσ} dσ B) by one block matrix exponential."""
    n, m = B.shape
    M = np.zeros((n + m, n + m))
    M[:n, :n] = A
    M[:n, n:] = B
    E = expm(M * t)
    return E[:n, :n], E[:n, n:]


def discretize(A, B, C, Ts: float, delay: float):
    """Exact ZOH discretisation of (A, B, C) with an input delay ``delay`` ≥ 0 (s).

    With τ = m T_s + f (0 ≤ f < T_s) the input held over [kT_s, (k+1)T_s) is u[k−m−1] on the
    first f seconds and u[k−m] after, so ``x⁺ = Φx + Γ₀u[k−m] + Γ₁u[k−m−1]`` with
    Γ₀ = ∫₀^{T−f} e^{Aσ}dσ B and Γ₁ = e^{A(T−f)} ∫₀^f e^{Aσ}dσ B. The delayed inputs are
    states of a shift register appended after x.

    Returns
    -------
    Ad, Bd, Cd, Dd : discrete matrices, states [x, u[k−1], …, u[k−n_d]].
    """
    A, B, C = (np.atleast_2d(np.asarray(a, float)) for a in (A, B, C))
    n = A.shape[0]
    m = int(math.floor(delay / Ts + 1e-9))
    f = delay - m * Ts
    if f < 1e-12 * Ts:
        f = 0.0
    Phi, _ = int_expm(A, B, Ts)
    if f > 0:
        E, G = int_expm(A, B, Ts - f)
        _, G1 = int_expm(A, B, f)
        G0, G1 = G, E @ G1
        nd = m + 1
    else:
        _, G0 = int_expm(A, B, Ts)
        G1 = np.zeros_like(G0)
        nd = m
    N = n + nd
    Ad = np.zeros((N, N))
    Bd = np.zeros((N, 1))
    Ad[:n, :n] = Phi

    def feed(j, G):  # add G·u[k−j]
        if j == 0:
            Bd[:n] += G
        else:
            Ad[:n, n + j - 1:n + j] += G

    feed(m, G0)
    if f > 0:
        feed(m + 1, G1)
    if nd > 0:
        Bd[n, 0] = 1.0
        for j in range(1, nd):
            Ad[n + j, n + j - 1] = 1.0
    Cd = np.zeros((C.shape[0], N))
    Cd[:, :n] = C
    Dd = np.zeros((C.shape[0], 1))
    return Ad, Bd, Cd, Dd
