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
:mod:`flapopt.ocp.legacy`, with ``grid_offset = 0`` so that t = 0 is the start of the transition).
"""

from __future__ import annotations

import dataclasses
import math

import casadi as ca
import numpy as np
from scipy.integrate import solve_ivp

from flapopt.analysis.steering import GAMMA0_SEED, SteeringModel, phase_fraction
from flapopt.analysis.transients import I_ZZ_BODY_HAWKMOTH, RAD_S_TO_DEG_S
from flapopt.errors import InputError, check_choice
from flapopt.model.presets import Insect
from flapopt.ocp.legacy import OCP, CollocationNLP, CollocationScheme

KINDS = ("yaw_rate", "phase")
TAU_REF = 1e-3  # N·m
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
    """

    C_NAMES = ("phi0", "phif_right", "phif_left", "target_yaw_rate", "w_time", "w_torque")
    P_NAMES = ("T", "start_phase", "torque_max")

    def __init__(self, spec: TransitionSpec | None = None, insect: Insect | None = None, *,
                 intervals: int = 40, degree: int = 3, ipopt_options: dict | None = None):
        self.spec = spec or TransitionSpec()
        self.model = SteeringModel(insect, eps=self.spec.aero_eps)
        self.insect = self.model.insect
        self.omega = self.model.omega
        self.T_wb = 1.0 / self.insect.frequency
        self.rate_bound = self.spec.phase_rate_bound or 0.5 * self.omega
        self._build_functions()
        self.ocp = self._ocp()
        opts = {"ipopt.max_iter": 300, **(ipopt_options or {})}
        self.nlp = CollocationNLP(self.ocp, intervals, CollocationScheme(degree), grid_offset=0.0,
                                  ipopt_options=opts)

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

    def _ocp(self) -> OCP:
        s = self.spec
        t, x, u, p, c = (ca.SX.sym("t"), ca.SX.sym("x", 5), ca.SX.sym("u", 2), ca.SX.sym("p", 3),
                         ca.SX.sym("c", len(self.C_NAMES)))
        args = [t, x, u, p, c]
        tau, _ = self.torques(t, x, u, p)
        dyn = ca.Function("dyn", args, [self.rhs_momentum(t, x, u, p)])
        reg = ca.sumsqr(u / self.omega**2) / self.T_wb
        integ = ca.Function("integ", args, [reg])
        path = ca.Function("path", args, [ca.vertcat(tau - p[2], tau + p[2]) / TAU_REF])
        I, T = ca.SX.sym("I", 1), ca.SX.sym("T")
        obj = ca.Function("obj", [I, p, c, T], [c[4] * T / self.T_wb + c[5] * p[2] / TAU_REF + s.regularisation * I[0]])
        cons = ca.Function("cons", [I, p, c, T], [ca.SX(0, 1)])
        x0, xT = ca.SX.sym("x0", 5), ca.SX.sym("xT", 5)
        u0 = ca.DM.zeros(2)  # H does not depend on the accelerations
        w_b0 = x0[4] - self.wing_yaw_momentum(0.0, x0, u0, p)  # body yaw rate ω_B = ℓ − H_wings/I_B
        w_bT = xT[4] - self.wing_yaw_momentum(p[0], xT, u0, p)
        self._yaw_rate_of_state = ca.Function("yaw_rate", [t, x, p], [x[4] - self.wing_yaw_momentum(t, x, u0, p)])
        start = [x0[0] - c[0], x0[1], x0[2] - c[0], x0[3], w_b0, xT[1], xT[3]]
        if s.kind == "yaw_rate":
            end = [xT[0] - xT[2], w_bT - c[3]]
        else:
            end = [xT[0] - c[1], xT[2] - c[2]]
        bnd = ca.vertcat(*start, *end)
        boundary = ca.Function("bnd", [x0, xT, p, c], [bnd])
        period = ca.Function("period", [p, c], [p[0]])
        inf = np.inf
        rb = self.rate_bound
        return OCP(
            nx=5, nu=2, dynamics=dyn, integrands=integ, objective=obj, constraints=cons, period=period,
            p_names=self.P_NAMES, c_names=self.C_NAMES, lbh=np.zeros(0), ubh=np.zeros(0),
            lbp=np.array([0.05 * self.T_wb, -math.pi, 0.0]), ubp=np.array([s.max_wingbeats * self.T_wb, math.pi, inf]),
            x_scale=np.array([1.0, self.omega, 1.0, self.omega, 10.0]), u_scale=np.full(2, self.omega**2),
            p_scale=np.array([self.T_wb, 1.0, TAU_REF]),
            path=path, lbg=np.array([-inf, -inf, 0.0, 0.0]), ubg=np.array([0.0, 0.0, inf, inf]),
            boundary=boundary, lbb=np.zeros(9), ubb=np.zeros(9),
            lbx=np.array([-inf, -rb, -inf, -rb, -inf]), ubx=np.array([inf, rb, inf, rb, inf]),
        )

    # -- the seed's quintic, as a point of the same problem ---------------------------------
    def quintic_profile(self, duration: float, kind: str | None = None):
        """φ_R, φ̇_R, φ̈_R, φ_L, … of a quintic transition as functions of t (arrays), and its duration.

        ``kind="phase"``: φ₀ → φ_f (the seed's transition, Fig. 4.8); ``"yaw_rate"``: a quintic
        out-and-back φ₀ → φ₀ ± Δ → φ₀ in two halves (used as a start), Δ = |φ_f,R − φ₀|.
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
    def fixed(self, w_time: float = 1.0, w_torque: float = 0.0) -> np.ndarray:
        s = self.spec
        return np.array([s.phi0, s.phif_right, s.phif_left, s.target_yaw_rate, w_time, w_torque])

    def initial_guess(self, duration: float, torque_max: float, start_phase: float = 0.0) -> np.ndarray:
        """Start from the quintic (kind b) or a quintic out-and-back (kind a) of the given duration."""
        prof, _ = self.quintic_profile(duration)
        ev = self.evaluate_profile(prof, duration, start_phase)

        def xg(t):
            P = prof(t)
            x = np.stack([P[:, 0], P[:, 1], P[:, 3], P[:, 4], np.zeros(t.size)], axis=1)
            h = np.asarray(self.wing_yaw_momentum.map(t.size)(t[None, :], x.T, np.zeros((2, t.size)),
                                                               np.array([duration, start_phase, 0.0]))).ravel()
            x[:, 4] = np.interp(t, ev["t"], ev["yaw_rate"]) + h
            return x

        ug = lambda t: prof(t)[:, [2, 5]]  # noqa: E731
        return self.nlp.initial_guess([duration, start_phase, torque_max], xg, ug, c=self.fixed())

    def solve(self, *, torque_limit: float | None = None, duration: float | None = None,
              guess_duration: float | None = None, w0: np.ndarray | None = None,
              start_phase: float = 0.0) -> dict:
        """Minimum time under ``torque_limit`` (N·m), or minimum peak torque for a fixed ``duration`` (s).

        Exactly one of ``torque_limit`` and ``duration`` is given.

        Returns
        -------
        dict: ``result`` (SolveResult), ``solution`` (unpacked), ``T``, ``torque_max``, ``start_phase``,
        ``final_yaw_rate`` (rad/s), ``peak_torque`` (N·m, at the nodes), ``node_torque`` (K, 2).
        """
        if (torque_limit is None) == (duration is None):
            raise InputError("give exactly one of torque_limit (minimum time) or duration (minimum torque)")
        o = self.ocp
        lbp, ubp = o.lbp.copy(), o.ubp.copy()
        if not self.spec.free_start:
            lbp[1] = ubp[1] = start_phase
        if torque_limit is not None:
            if not torque_limit > 0:
                raise InputError(f"torque_limit must be > 0 N·m, got {torque_limit!r}")
            lbp[2] = ubp[2] = torque_limit
            c = self.fixed(1.0, 0.0)
            tg = guess_duration or (self.T_wb if self.spec.kind == "phase" else 2.0 * self.T_wb)
            tau_g = torque_limit
        else:
            lbp[0] = ubp[0] = duration
            c = self.fixed(0.0, 1.0)
            tg = duration
            tau_g = 2e-3
        if w0 is None:
            w0 = self.initial_guess(tg, tau_g, start_phase)
            w0[2] = tau_g / TAU_REF
        res = self.nlp.solve(w0, c, lbp=lbp, ubp=ubp)
        return self._package(res, c)

    def _package(self, res, c) -> dict:
        sol = self.nlp.unpack(res.x, c)
        T, theta_s, tmax = (float(v) for v in sol["p"])
        tau, _ = self.torques.map(sol["t"].size)(sol["t"][None, :], sol["x"].T, sol["u"].T, sol["p"])
        tau = np.asarray(tau).T
        # ℓ -> body yaw rate ω_B at the nodes and the interval starts
        sol["yaw_rate"] = np.asarray(self._yaw_rate_of_state.map(sol["t"].size)(
            sol["t"][None, :], sol["x"].T, sol["p"])).ravel()
        ts = sol["t_start"][:sol["x_start"].shape[0]]
        sol["yaw_rate_start"] = np.asarray(self._yaw_rate_of_state.map(ts.size)(
            ts[None, :], sol["x_start"].T, sol["p"])).ravel()
        return {"result": res, "solution": sol, "T": T, "start_phase": theta_s, "torque_max": tmax,
                "final_yaw_rate": float(sol["yaw_rate_start"][-1]), "peak_torque": float(np.abs(tau).max()),
                "node_torque": tau, "success": res.success}

    # -- verification ----------------------------------------------------------------------
    def control_function(self, sol: dict):
        """u(t, k) (2,) on interval k from its node controls: degree-(d−1) Lagrange interpolation.

        With Radau collocation this is exactly the derivative of the collocated φ̇ polynomial.
        """
        N, d = self.nlp.N, self.nlp.scheme.degree
        tau = self.nlp.scheme.nodes[1:]
        h = sol["T"] / N
        U = sol["u"].reshape(N, d, 2)

        def u_of_t(t, k):
            s = t / h - k
            L = np.ones(d)
            for r in range(d):
                for q in range(d):
                    if q != r:
                        L[r] *= (s - tau[q]) / (tau[r] - tau[q])
            return L @ U[k]

        return u_of_t, h

    def resimulate(self, out: dict, rtol: float = 1e-10, atol: float = 1e-10) -> dict:
        """Integrate the ODE with the optimal control by scipy's DOP853, interval by interval.

        An independent check of the collocation: the control is the interpolated node control
        (:meth:`control_function`), the state is integrated from x(0) with adaptive steps.

        It integrates the body-rate form I_B ω̇_B = M_aero,yaw − M_inertial,yaw (the collocation uses
        the total-momentum form), so it also checks the impulse–momentum relation along the solution.

        Returns ``t`` (N+1,) and ``x`` (N+1, 5) = (φ_R, φ̇_R, φ_L, φ̇_L, ω_B) at the interval ends and
        ``final_yaw_rate`` (rad/s).
        """
        sol = out["solution"]
        u_of_t, h = self.control_function(sol)
        p = sol["p"]
        xs = np.array([1.0, self.omega, 1.0, self.omega, 10.0])
        z = np.r_[sol["x_start"][0, :4], sol["yaw_rate_start"][0]] / xs
        ts, zs = [0.0], [z * xs]
        for k in range(self.nlp.N):
            def f(t, zz, k=k):
                return np.asarray(self.rhs(t, zz * xs, u_of_t(t, k), p)).ravel() / xs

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
            "start_phase_rad": out["start_phase"], "iterations": r.iterations,
            "solve_time_s": r.timings.get("solve_s"), "build_time_s": r.timings.get("build_s"),
            "max_constraint_violation": r.outputs.get("max_constraint_violation")}
