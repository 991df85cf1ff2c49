"""Minimum-time stroke-deviation phase transitions on the full nonlinear two-wing model (free final time).

Model (seed Ch. 4, full nonlinear, no linearisation): two rigid wings at O, roll and pitch continue
their steady harmonic motion, the deviation of each wing is driven through its phase,

    γ_s(t) = γ₀ sin(ω t + θ_s + φ_s(t)),   s ∈ {R, L},

with (φ_s, φ̇_s) states and φ̈_s the controls; θ_s is the instant in the wingbeat at which the
transition starts (a decision variable or fixed). γ̇, γ̈ follow by AD. The body is pinned about its
yaw axis Z_B = X (§4.2.6) and starts at rest:

    I_ZZ,B ω̇_B = [M_aero − M_inertial]_X(right) − [M_aero − M_inertial]_X(left model)

(the left wing is the mirror image, :mod:`flapopt.analysis.steering`). The collocation integrates this in
total-momentum form: with ℓ = (I_ZZ,B ω_B + H_X,R − H_X,L)/I_ZZ,B (body plus wings, rad/s),
ℓ̇ = (M_aero,X,R − M_aero,X,L)/I_ZZ,B and ω_B = ℓ − (H_X,R − H_X,L)/I_ZZ,B, since
∫M_inertial dt = ΔH exactly (Eq. 4.10). The net yaw moment is a small difference of large
per-wing moments, and this form keeps the large oscillating inertial moments out of the
quadrature (at N = 40, d = 3 the final yaw rate is 40× more accurate than in the body-rate form).

The deviation actuator of each wing supplies τ_γ = Q_γ − M_aero,z (inertial generalised force on γ
minus the aerodynamic moment about the deviation axis), bounded |τ_γ| ≤ τ_max at every collocation node; |φ̇_s| ≤ φ̇_max.

States x = (φ_R, φ̇_R, φ_L, φ̇_L, ℓ), controls u = (φ̈_R, φ̈_L), statics p = (T, θ_s, τ_max).
Boundary conditions: the steady wingbeat at φ₀ with the body at rest at t = 0,
φ_s(0) = φ₀, φ̇_s(0) = 0, ω_B(0) = 0, and a steady wingbeat at t = T, φ̇_s(T) = 0, plus

``kind="yaw_rate"`` (a)  φ_R(T) = φ_L(T) (a symmetric wingbeat: no net yaw moment after T, so the
                         yaw rate stays constant) and ω_B(T) = target;
``kind="phase"``    (b)  φ_R(T) = φ_f,R and φ_L(T) = φ_f,L.

Objective: w_T·T/T_wb + w_τ·τ_max/τ_ref + ρ ∫ Σ (φ̈/ω²)² dt/T_wb (ρ small: it removes the singular
arcs of the control-affine problem). Minimum time: w_T = 1 and τ_max fixed at the limit; minimum
peak torque at a given duration: w_τ = 1 and T fixed. Both use one NLP (free-time collocation of
:mod:`flapopt.ocp`; t = 0 is the start of the transition).
"""

from __future__ import annotations

import dataclasses
import math
import time

import casadi as ca
import numpy as np
from scipy.integrate import solve_ivp

from flapopt.analysis.steering import GAMMA0_SEED, SteeringModel, phase_fraction
from flapopt.analysis.transients import I_ZZ_BODY_HAWKMOTH, RAD_S_TO_DEG_S
from flapopt.errors import InputError, check_choice
from flapopt.model.presets import Insect
from flapopt.ocp import OCP, Solution

KINDS = ("yaw_rate", "phase")
TAU_REF = 1e-3  # N·m: torque scale (the seed's quintic peaks at 0.8 mN·m)
MOMENTUM_REF = 10.0  # rad/s: scale of ℓ (body-rate units; the 800 °/s target is 14 rad/s)
_IDX = {"moment_aero_x": 3, "moment_inertial_x": 6, "momentum_x": 9, "actuator_torque": 12}


@dataclasses.dataclass(frozen=True)
class TransitionSpec:
    """What transition to optimise (SI: rad, rad/s, s, N·m, kg·m²).

    Parameters
    ----------
    kind : {"yaw_rate", "phase"}
    phi0 : initial deviation phase of both wings (rad); seed: π.
    phif_right, phif_left : final phases for ``kind="phase"`` (rad); seed: 5π/4, 3π/4.
    target_yaw_rate : body yaw rate to reach for ``kind="yaw_rate"`` (rad/s); seed: 800 °/s.
    amplitude : γ₀ (rad).
    phase_rate_bound : |φ̇| bound (rad/s); None: ω/2.
    max_wingbeats : upper bound of T in wingbeats.
    free_start : whether θ_s (start instant, rad of wingbeat phase) is a decision variable.
    body_inertia : I_ZZ,B (kg·m²).
    regularisation : ρ of the objective.
    """

    kind: str = "phase"
    phi0: float = math.pi
    phif_right: float = 1.25 * math.pi
    phif_left: float = 0.75 * math.pi
    target_yaw_rate: float = math.radians(800.0)
    amplitude: float = GAMMA0_SEED
    phase_rate_bound: float | None = None
    max_wingbeats: float = 8.0
    free_start: bool = False
    body_inertia: float = I_ZZ_BODY_HAWKMOTH
    regularisation: float = 1e-4
    aero_eps: float = 1e-6

    def __post_init__(self):
        check_choice("kind", self.kind, KINDS)
        for name in ("phi0", "phif_right", "phif_left", "target_yaw_rate", "amplitude"):
            if not math.isfinite(getattr(self, name)):
                raise InputError(f"{name} must be finite, got {getattr(self, name)!r}")
        if not (self.max_wingbeats > 0 and self.body_inertia > 0 and self.regularisation >= 0):
            raise InputError("max_wingbeats and body_inertia must be > 0 and regularisation >= 0")
        if self.phase_rate_bound is not None and not self.phase_rate_bound > 0:
            raise InputError(f"phase_rate_bound must be > 0, got {self.phase_rate_bound!r}")


class PhaseTransitionProblem:
    """The transition NLP for one insect and spec; built once, solved for minimum time or torque.

    Parameters
    ----------
    spec : TransitionSpec
    insect : Insect (default Table 4.1 hawkmoth)
    intervals, degree : collocation grid (N, d)
    path_at_ends : bool
        Torque bound also at t = 0 (default; see :class:`flapopt.ocp.Collocation`).
    kernels : str, optional
        How the NLP is evaluated (:class:`flapopt.ocp.Collocation`).
    coarse_intervals : int or None
        Grid of the coarse solve that starts the fine one (default 10, used when
        ``intervals >= 2 * coarse_intervals``); None: start the fine grid from the quintic.
        The coarse optimum, sampled onto the fine grid by name with its multipliers carried over
        (:mod:`flapopt.ocp.regrid`), is a far better start than the quintic (at N = 40 the phase
        move takes 21 fine iterations, 35 from the coarse primal alone, 89 from the quintic); the
        fine optimum is the same to Ipopt's tolerance (``tests/test_refactor_numbers.py``).
    """

    STATES = ("phi_right", "phase_rate_right", "phi_left", "phase_rate_left", "momentum")

    def __init__(self, spec: TransitionSpec | None = None, insect: Insect | None = None, *,
                 intervals: int = 40, degree: int = 3, ipopt_options: dict | None = None, path_at_ends: bool = True,
                 kernels: str | None = None, coarse_intervals: int | None = 10):
        self.spec = spec or TransitionSpec()
        self.model = SteeringModel(insect, eps=self.spec.aero_eps)
        self.insect = self.model.insect
        self.omega = self.model.omega
        self.T_wb = 1.0 / self.insect.frequency
        self.rate_bound = self.spec.phase_rate_bound or 0.5 * self.omega
        self._build_functions()
        self.ocp = self._declare()
        opts = {"ipopt.max_iter": 300, **(ipopt_options or {})}
        self.nlp = self.ocp.transcribe(intervals, degree, ipopt_options=opts, path_at_ends=path_at_ends,
                                       kernels=kernels)
        if coarse_intervals is not None and not (isinstance(coarse_intervals, int) and coarse_intervals >= 2):
            raise InputError(f"coarse_intervals must be an integer >= 2 or None, got {coarse_intervals!r}")
        self.coarse_nlp = None
        if coarse_intervals is not None and intervals >= 2 * coarse_intervals:
            self.coarse_nlp = self.ocp.transcribe(coarse_intervals, degree, ipopt_options=opts,
                                                  path_at_ends=path_at_ends, kernels=kernels)

    # -- model ---------------------------------------------------------------------------
    def _wing_angles(self, t, theta_s, phi, dphi, ddphi):
        """(θ, θ̇, θ̈) (3,) of one wing at time t with deviation phase state (φ, φ̇, φ̈), by AD."""
        kin = self.insect.kinematics
        tt, ph, dph = ca.SX.sym("tt"), ca.SX.sym("ph"), ca.SX.sym("dph")
        ang = ca.vertcat(kin.roll.expression(tt), kin.pitch.expression(tt),
                         self.spec.amplitude * ca.sin(self.omega * tt + ph))
        z, dz = ca.vertcat(tt, ph), ca.vertcat(1.0, dph)
        rate = ca.jtimes(ang, z, dz)
        ddp = ca.SX.sym("ddp")
        acc = ca.jtimes(rate, ca.vertcat(tt, ph, dph), ca.vertcat(1.0, dph, ddp))
        f = ca.Function("wing_angles", [tt, ph, dph, ddp], [ang, rate, acc])
        return f(t + theta_s / self.omega, phi, dphi, ddphi)

    def _build_functions(self):
        t = ca.SX.sym("t")
        x, u, p = ca.SX.sym("x", 5), ca.SX.sym("u", 2), ca.SX.sym("p", 3)
        loads = []
        for s in (0, 1):
            th = self._wing_angles(t, p[1], x[2 * s], x[2 * s + 1], u[s])
            loads.append(self.model.terms(*th))
        net = lambda key: loads[0][_IDX[key]] - loads[1][_IDX[key]]  # noqa: E731  (left mirrored: X flips)
        yaw = net("moment_aero_x") - net("moment_inertial_x")
        tau = ca.vertcat(loads[0][_IDX["actuator_torque"]], loads[1][_IDX["actuator_torque"]])
        ib = self.spec.body_inertia
        # body-frame yaw rate form (used by the independent re-simulation): I_B ω̇_B = M_yaw
        self.rhs = ca.Function("rhs", [t, x, u, p], [ca.vertcat(x[1], u[0], x[3], u[1], yaw / ib)])
        # total-momentum form (used by the collocation): ℓ = (I_B ω_B + H_wings,yaw)/I_B, ℓ̇ = M_aero,yaw/I_B;
        # the inertial moments then enter exactly through H (Eq. 4.10) instead of by quadrature
        self.rhs_momentum = ca.Function("rhs_momentum", [t, x, u, p],
                                        [ca.vertcat(x[1], u[0], x[3], u[1], net("moment_aero_x") / ib)])
        self.wing_yaw_momentum = ca.Function("wing_yaw_momentum", [t, x, u, p], [net("momentum_x") / ib])
        self.torques = ca.Function("torques", [t, x, u, p], [tau, yaw])

    def _declare(self) -> OCP:
        """The transition problem, top to bottom (see the module docstring)."""
        s, om, rb = self.spec, self.omega, self.rate_bound
        ocp = OCP(f"phase transition ({s.kind})")
        phi0 = ocp.parameter("phi0", value=s.phi0, unit="rad")
        phif_r = ocp.parameter("phif_right", value=s.phif_right, unit="rad")
        phif_l = ocp.parameter("phif_left", value=s.phif_left, unit="rad")
        target = ocp.parameter("target_yaw_rate", value=s.target_yaw_rate, unit="rad/s")
        w_time = ocp.parameter("w_time", value=1.0, bounds=(0.0, None))
        w_torque = ocp.parameter("w_torque", value=0.0, bounds=(0.0, None))
        T = ocp.variable("T", unit="s", bounds=(0.05 * self.T_wb, s.max_wingbeats * self.T_wb), scale=self.T_wb,
                         guess=self.T_wb)
        ocp.set_horizon(T)  # free final time
        # the start instant is periodic: unbounded, so no optimum sits on an artificial bound at ±π
        theta_s = ocp.variable("start_phase", unit="rad")
        tau_max = ocp.variable("torque_max", unit="N·m", bounds=(0.0, None), scale=TAU_REF, guess=TAU_REF)
        phi_r = ocp.state("phi_right", unit="rad")
        dphi_r = ocp.state("phase_rate_right", unit="rad/s", bounds=(-rb, rb), scale=om)
        phi_l = ocp.state("phi_left", unit="rad")
        dphi_l = ocp.state("phase_rate_left", unit="rad/s", bounds=(-rb, rb), scale=om)
        ell = ocp.state("momentum", unit="rad/s", scale=MOMENTUM_REF)  # ℓ = (I_B ω_B + H_wings,yaw)/I_B
        u = ocp.control("phase_acceleration", 2, unit="rad/s²", scale=om**2)
        x = ca.vertcat(phi_r, dphi_r, phi_l, dphi_l, ell)
        p = ca.vertcat(T, theta_s, tau_max)
        t = ocp.t
        for state, rate in zip((phi_r, dphi_r, phi_l, dphi_l, ell), ca.vertsplit(self.rhs_momentum(t, x, u, p)),
                               strict=True):
            ocp.set_der(state, rate)
        tau, _ = self.torques(t, x, u, p)
        ocp.output("actuator_torque", tau, unit="N·m")
        yaw_rate = ell - self.wing_yaw_momentum(t, x, ca.DM.zeros(2), p)  # ω_B = ℓ − H_wings/I_B
        ocp.output("yaw_rate", yaw_rate, unit="rad/s")
        ocp.subject_to((tau - tau_max) / TAU_REF <= 0, name="torque <= torque_max")
        ocp.subject_to((tau + tau_max) / TAU_REF >= 0, name="torque >= -torque_max")
        # the steady wingbeat at φ₀ with the body at rest at t = 0, and a steady wingbeat at t = T
        at0, atf = ocp.at_t0, ocp.at_tf
        ocp.subject_to(at0(phi_r) == phi0, name="phi_right(0)")
        ocp.subject_to(at0(dphi_r) == 0, name="phase_rate_right(0)")
        ocp.subject_to(at0(phi_l) == phi0, name="phi_left(0)")
        ocp.subject_to(at0(dphi_l) == 0, name="phase_rate_left(0)")
        ocp.subject_to(at0(yaw_rate) == 0, name="body at rest")
        ocp.subject_to(atf(dphi_r) == 0, name="phase_rate_right(T)")
        ocp.subject_to(atf(dphi_l) == 0, name="phase_rate_left(T)")
        if s.kind == "yaw_rate":
            ocp.subject_to(atf(phi_r) - atf(phi_l) == 0, name="symmetric wingbeat after T")
            ocp.subject_to(atf(yaw_rate) - target == 0, name="yaw rate reached")
        else:
            ocp.subject_to(atf(phi_r) - phif_r == 0, name="phi_right(T)")
            ocp.subject_to(atf(phi_l) - phif_l == 0, name="phi_left(T)")
        effort = ocp.integral(ca.sumsqr(u / om**2) / self.T_wb, name="effort")
        ocp.minimize(w_time * T / self.T_wb + w_torque * tau_max / TAU_REF + s.regularisation * effort)
        self._yaw_rate_of_state = ca.Function("yaw_rate", [t, x, p],
                                              [x[4] - self.wing_yaw_momentum(t, x, ca.DM.zeros(2), p)])
        return ocp

    # -- the seed's quintic, as a point of the same problem ---------------------------------
    def quintic_profile(self, duration: float, kind: str | None = None, excursion_scale: float = 1.0):
        """φ_R, φ̇_R, φ̈_R, φ_L, … of a quintic transition as functions of t (arrays), and its duration.

        ``kind="phase"``: φ₀ → φ_f (the seed's transition, Fig. 4.8); ``"yaw_rate"``: a quintic
        out-and-back φ₀ → φ₀ ± Δ → φ₀ in two halves (used as a start), Δ = |φ_f,R − φ₀|.
        ``excursion_scale`` multiplies Δ of the out-and-back (a different start for the multistart
        of :mod:`flapopt.design.transition_search`; the phase move always ends at φ_f).
        """
        s_ = self.spec
        kind = kind or s_.kind
        sym = ca.SX.sym("s")
        q = phase_fraction("quintic", sym)
        dq = ca.jacobian(q, sym)
        ddq = ca.jacobian(dq, sym)
        fq = ca.Function("q", [sym], [q, dq, ddq])

        def prof(t, d_r, d_l):
            t = np.asarray(t, float)
            if kind == "phase":
                sc = np.clip(t / duration, 0, 1)
                a, b, c = (np.asarray(v).ravel() for v in fq(sc[None, :]))
                b, c = b / duration, c / duration**2
            else:  # out and back
                d_r, d_l = excursion_scale * d_r, excursion_scale * d_l
                h = 0.5 * duration
                up = t < h
                sc = np.clip(np.where(up, t / h, (t - h) / h), 0, 1)
                a, b, c = (np.asarray(v).ravel() for v in fq(sc[None, :]))
                a = np.where(up, a, 1 - a)
                b = np.where(up, b, -b) / h
                c = np.where(up, c, -c) / h**2
            return np.stack([s_.phi0 + d_r * a, d_r * b, d_r * c, s_.phi0 + d_l * a, d_l * b, d_l * c], axis=1)

        d_r, d_l = s_.phif_right - s_.phi0, s_.phif_left - s_.phi0
        return (lambda t: prof(t, d_r, d_l)), duration

    def evaluate_profile(self, prof, duration: float, start_phase: float = 0.0, n: int = 4001) -> dict:
        """Torques and body yaw rate along a prescribed φ_R(t), φ_L(t) on [0, duration] (trapezoid)."""
        t = np.linspace(0.0, duration, n)
        P = prof(t)
        x = np.stack([P[:, 0], P[:, 1], P[:, 3], P[:, 4], np.zeros(n)], axis=1)
        u = P[:, [2, 5]]
        tau, yaw = (np.asarray(v) for v in self.torques.map(n)(t[None, :], x.T, u.T, np.array([0.0, start_phase, 0.0])))
        yaw = yaw.ravel()
        wB = np.concatenate([[0.0], np.cumsum(0.5 * (yaw[1:] + yaw[:-1]) * np.diff(t))]) / self.spec.body_inertia
        return {"t": t, "phi": P[:, [0, 3]], "torque": tau.T, "yaw_rate": wB,
                "peak_torque": float(np.abs(tau).max()), "final_yaw_rate": float(wB[-1])}

    # -- solving -------------------------------------------------------------------------
    def initial_guess(self, duration: float, torque_max: float, start_phase: float = 0.0,
                      excursion_scale: float = 1.0) -> dict:
        """Start from the quintic (kind b) or a quintic out-and-back (kind a) of the given duration."""
        prof, _ = self.quintic_profile(duration, excursion_scale=excursion_scale)
        ev = self.evaluate_profile(prof, duration, start_phase, n=1001)  # a start: 1001 points resolve it

        def momentum(t):
            P = prof(t)
            x = np.stack([P[:, 0], P[:, 1], P[:, 3], P[:, 4], np.zeros(t.size)], axis=1)
            h = np.asarray(self.wing_yaw_momentum.map(t.size)(t[None, :], x.T, np.zeros((2, t.size)),
                                                               np.array([duration, start_phase, 0.0]))).ravel()
            return np.interp(t, ev["t"], ev["yaw_rate"]) + h

        return {"T": duration, "start_phase": start_phase, "torque_max": torque_max,
                "phi_right": lambda t: prof(t)[:, 0], "phase_rate_right": lambda t: prof(t)[:, 1],
                "phi_left": lambda t: prof(t)[:, 3], "phase_rate_left": lambda t: prof(t)[:, 4],
                "momentum": momentum, "phase_acceleration": lambda t: prof(t)[:, [2, 5]]}

    def solve(self, *, torque_limit: float | None = None, duration: float | None = None,
              guess_duration: float | None = None, start=None, start_phase: float = 0.0,
              excursion_scale: float = 1.0) -> dict:
        """Minimum time under ``torque_limit`` (N·m), or minimum peak torque for a fixed ``duration`` (s).

        Exactly one of ``torque_limit`` and ``duration`` is given.

        Without ``start`` the fine grid starts from the coarse grid's optimum, primal and dual (see
        ``coarse_intervals``), the coarse grid from the quintic; if the coarse solve fails, or the
        fine solve from it does, the fine grid is solved from the quintic instead.

        Returns
        -------
        dict: ``result`` (Solution), ``solution`` (trajectories), ``T``, ``torque_max``, ``start_phase``,
        ``final_yaw_rate`` (rad/s), ``peak_torque`` (N·m, at the nodes), ``node_torque`` (K, 2),
        ``coarse`` (the coarse solve's grid, status, iterations and time, or None), ``solve_s``
        (wall time of all solves of this call, s).
        """
        if (torque_limit is None) == (duration is None):
            raise InputError("give exactly one of torque_limit (minimum time) or duration (minimum torque)")
        fix = {} if self.spec.free_start else {"start_phase": start_phase}
        if torque_limit is not None:
            if not (isinstance(torque_limit, int | float) and math.isfinite(torque_limit) and torque_limit > 0):
                raise InputError(f"torque_limit must be finite and > 0 N·m, got {torque_limit!r}")
            fix["torque_max"] = torque_limit
            weights = {"w_time": 1.0, "w_torque": 0.0}
            tg = guess_duration or (self.T_wb if self.spec.kind == "phase" else 2.0 * self.T_wb)
            tau_g = torque_limit
        else:
            lo, hi = (float(b) for b in (self.ocp.declared("T").lower[0], self.ocp.declared("T").upper[0]))
            if not (isinstance(duration, int | float) and math.isfinite(duration) and lo <= duration <= hi):
                raise InputError(f"duration must lie in [{lo:g}, {hi:g}] s, got {duration!r}")
            fix["T"] = duration
            weights = {"w_time": 0.0, "w_torque": 1.0}
            tg = duration
            tau_g = 2e-3
        t0 = time.perf_counter()
        coarse = None
        if start is None:
            quintic = self.initial_guess(tg, tau_g, start_phase, excursion_scale)
            start = quintic
            if self.coarse_nlp is not None:
                c = self.coarse_nlp.solve(guess=quintic, fix=fix, parameters=weights)
                coarse = {"intervals": self.coarse_nlp.N, "status": c.status, "iterations": c.iterations,
                          "solve_s": c.timings.get("solve_s"), "used": bool(c.converged)}
                if c.converged:
                    start = c
        if coarse is not None and coarse["used"]:  # primal and dual start from the coarse optimum
            sol = self.nlp.solve(warm=start, fix=fix, parameters=weights)
        else:
            sol = self.nlp.solve(guess=start, fix=fix, parameters=weights)
        if coarse is not None and coarse["used"] and not sol.converged:  # never worse than the quintic start
            coarse["used"] = False
            sol = self.nlp.solve(guess=quintic, fix=fix, parameters=weights)
        out = self._package(sol)
        out.update(coarse=coarse, solve_s=time.perf_counter() - t0)
        return out

    def _package(self, sol: Solution) -> dict:
        out = {"result": sol, "success": sol.success}
        if not sol.converged and (sol.w is None or not np.all(np.isfinite(sol.w))):
            return {**out, "solution": None, "T": float("nan"), "start_phase": float("nan"),
                    "torque_max": float("nan"), "final_yaw_rate": float("nan"), "peak_torque": float("nan"),
                    "node_torque": np.zeros((0, 2))}
        o = self.ocp
        states = ca.vertcat(*[o.declared(n).symbol for n in self.STATES])
        yaw = o.outputs["yaw_rate"][0]
        # one evaluation per grid (states, yaw rate, torques, controls side by side)
        t, on_nodes = sol.sample(ca.vertcat(states, yaw, o.outputs["actuator_torque"][0],
                                            o.declared("phase_acceleration").symbol))
        ts, on_ends = sol.sample(ca.vertcat(states, yaw), "intervals")
        x, tau, u = on_nodes[:, :5], on_nodes[:, 6:8], on_nodes[:, 8:10]
        trajectories = {"t": t, "x": x, "u": u, "t_start": ts, "x_start": on_ends[:, :5], "T": sol.T,
                        "yaw_rate": on_nodes[:, 5], "yaw_rate_start": on_ends[:, 5]}
        return {**out, "solution": trajectories, "T": sol.T, "start_phase": sol.variables["start_phase"],
                "torque_max": sol.variables["torque_max"], "final_yaw_rate": float(sol.value(self.ocp.at_tf(
                    self.ocp.outputs["yaw_rate"][0]))), "peak_torque": float(np.abs(tau).max()), "node_torque": tau}

    # -- verification ----------------------------------------------------------------------
    def resimulate(self, out: dict, rtol: float = 1e-10, atol: float = 1e-10) -> dict:
        """Integrate the ODE with the optimal control by scipy's DOP853, interval by interval.

        An independent check of the collocation: the control is the interpolated node control
        (:meth:`control_function`), the state is integrated from x(0) with adaptive steps.

        It integrates the body-rate form I_B ω̇_B = M_aero,yaw − M_inertial,yaw (the collocation uses
        the total-momentum form), so it also checks the impulse–momentum relation along the solution.

        Returns ``t`` (N+1,) and ``x`` (N+1, 5) = (φ_R, φ̇_R, φ_L, φ̇_L, ω_B) at the interval ends and
        ``final_yaw_rate`` (rad/s).
        """
        res, traj = out["result"], out["solution"]
        p = np.array([res.variables["T"], res.variables["start_phase"], res.variables["torque_max"]])
        h = res.T / self.nlp.N
        xs = np.array([1.0, self.omega, 1.0, self.omega, MOMENTUM_REF])
        z = np.r_[traj["x_start"][0, :4], traj["yaw_rate_start"][0]] / xs
        ts, zs = [0.0], [z * xs]
        sch, N, d = self.nlp.scheme, self.nlp.N, self.nlp.scheme.degree
        U = res.sample("phase_acceleration")[1][1:1 + N * d].reshape(N, d, 2)  # node controls per interval
        for k in range(N):
            def f(t, zz, k=k):  # the degree-(d−1) control polynomial of interval k
                u = sch.control_basis(t / h - k)[0] @ U[k]
                return np.asarray(self.rhs(t, zz * xs, u, p)).ravel() / xs

            r = solve_ivp(f, (k * h, (k + 1) * h), z, method="DOP853", rtol=rtol, atol=atol)
            if not r.success:
                raise RuntimeError(f"re-simulation failed on interval {k}: {r.message}")
            z = r.y[:, -1]
            ts.append((k + 1) * h)
            zs.append(z * xs)
        X = np.asarray(zs)
        return {"t": np.asarray(ts), "x": X, "final_yaw_rate": float(X[-1, 4])}


def summarise(problem: PhaseTransitionProblem, out: dict) -> dict:
    """JSON-friendly numbers of one solve (user-facing degrees)."""
    r = out["result"]
    return {"status": r.status, "success": bool(r.success), "transition_time_s": out["T"],
            "transition_wingbeats": out["T"] / problem.T_wb,
            "final_yaw_rate_deg_s": out["final_yaw_rate"] * RAD_S_TO_DEG_S,
            "peak_deviation_torque_Nm": out["peak_torque"], "torque_bound_Nm": out["torque_max"],
            "start_phase_rad": math.remainder(out["start_phase"], 2.0 * math.pi)  # periodic: reported in (−π, π]
            if math.isfinite(out["start_phase"]) else out["start_phase"], "iterations": r.iterations,
            "coarse_start": out.get("coarse"),
            "solve_time_s": out.get("solve_s", r.timings.get("solve_s")), "build_time_s": r.timings.get("build_s"),
            "max_constraint_violation": r.max_constraint_violation, "active_bounds":
                [f"{a['name']} ({a['side']})" for a in r.active_bounds], "reasons": r.reasons}
