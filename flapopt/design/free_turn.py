"""Free-body yaw turns on the stroke-deviation actuators: minimum time to a yaw rate, and a heading change.

The body is free in all 6 DOF (:class:`flapopt.model.free_flight.FreeFlightModel`, full 13 + 4n state:
the lateral states are not zero in a turn). Both wings keep their power kinematics (roll, pitch) at the
free hover trim; the deviation of each wing is driven through its phase as in seed Ch. 4 (§4.2.4–4.2.6),

    γ_s(t) = γ₀ sin(ω t + φ_s(t)),   s ∈ {R, L},   (φ_s, φ̇_s) states, φ̈_s the controls,

with the seed's γ₀ = 10° and φ₀ = π (the zero crossing of the mean yaw moment, Fig. 4.6). The trim is
solved with this deviation held (:func:`hover_trim`; the free optimum has γ₀ ≈ 0 and no deviation
authority). The turn starts on the trim orbit at the wingbeat phase 0 (the pinned problem's start
instant θ_s = 0) and is a free-final-time OCP (:class:`FreeTurnProblem`)::

    minimise   T / T_wb + ρ ∫ Σ_s (φ̈_s / ω²)² dt / T_wb
    subject to the body + wing equations, x(0) = x_trim(0), φ_s(0) = φ₀, φ̇_s(0) = 0,
               |τ_γ,s| ≤ τ_max (the deviation drive torque of each wing, every node), |φ̇_s| ≤ ω/2,
               φ̇_s(T) = 0, φ_R(T) = φ_L(T)         (a symmetric wingbeat after T: no net yaw drive)
               kind "yaw_rate":      ω_z,B(T) = 800 °/s  (seed §4.2.6)
               kind "max_yaw_rate":  maximise ω_z,B(T) instead of T (T ≤ max_wingbeats): is 800 °/s reachable?
               kind "heading":       ψ(T) = 90°, ω_z,B(T) = 0   (ψ the heading about Z_N; declared, not yet
                                     solved on a usable grid: see ``docs/free_turn.md``)

**Momentum form.** The collocation carries the body-frame momenta (p, h) = (∂T/∂v, ∂T/∂ω) of body + wings
instead of (v_B, ω_B) (:func:`turn_functions`): their rates hold the aerodynamic and gravity loads only,
the wings' large oscillating inertial loads enter exactly through T (Eq. 4.10 for the free body). It is
the free-body version of the pinned problem's total-momentum form (heavy body, trim kinematics: body-rate
form, 12 intervals, 12 % yaw-rate error against CVODES; momentum form, 10 intervals, 1.3 %).

τ_max follows the pinned problem's rule (:mod:`flapopt.design.phase_transition`: the peak torque of the
seed's quintic π → 5π/4 / 3π/4 in one wingbeat), evaluated on the kinematics in use
(:func:`deviation_torque_limit`): the number of the seed kinematics (0.81 mN·m) is below what the trim's
steady wingbeat alone needs (1.17 mN·m). The pinned-body estimate (:func:`pinned_estimate`) is the same
minimum-time problem with the body pinned about Z_B (impulse–momentum, Eq. 4.10) on the same kinematics
and limit. Every solve is re-checked by CVODES in the model's own body-rate form, with 24 strips
(:meth:`FreeTurnProblem.recheck`). Derivation, choices
and numbers: ``docs/free_turn.md``.
"""

from __future__ import annotations

import dataclasses
import math
import time

import casadi as ca
import numpy as np

from flapopt.analysis import cvodes
from flapopt.analysis.steering import GAMMA0_SEED
from flapopt.analysis.transients import I_ZZ_BODY_HAWKMOTH
from flapopt.errors import ComputeError, InputError, check_choice, check_int_range
from flapopt.model.body import Body
from flapopt.model.free_flight import FreeFlightModel, euler_from_quaternion
from flapopt.model.kinematics import Kinematics
from flapopt.model.presets import Insect, hawkmoth_ch4
from flapopt.ocp import OCP, Solution

KINDS = ("yaw_rate", "max_yaw_rate", "heading")
TARGET_YAW_RATE = math.radians(800.0)
"""The hawkmoth's measured yaw rate (seed §4.2.6, Hedrick et al.), rad/s."""
HEADING_CHANGE = 0.5 * math.pi
TAU_REF = 1e-3  # N·m, torque scale
RATE_REF = 10.0  # rad/s, body-rate scale (800 °/s = 14 rad/s)
VELOCITY_REF = 0.1  # m/s, body-velocity scale (the trim oscillates at ~0.06 m/s)
POSITION_REF = 1e-3  # m
MOMENTUM_SCALES = (1e-4, 1e-5)
"""Scales of p (kg·m/s: 1.6 g × 0.06 m/s) and h (kg·m²/s: the body at 10 rad/s plus the wings' oscillation)."""
COARSE_INTERVALS_PER_BEAT = 6
"""Grid of the coarse solve that starts the study's fine grid."""
RECHECK_RTOL = 2e-2
"""Tolerance of the CVODES re-check: max state error / each group's scale (below)."""
BODY_STATES = ("position", "attitude", "velocity", "omega")
PHASE_STATES = ("phi_right", "phase_rate_right", "phi_left", "phase_rate_left")


@dataclasses.dataclass(frozen=True)
class TurnSpec:
    """What turn to optimise (SI: rad, rad/s, N·m).

    Parameters
    ----------
    kind : {"yaw_rate", "max_yaw_rate", "heading"}
    target_yaw_rate : ω_z,B(T) of kind "yaw_rate" (rad/s); seed 800 °/s.
    heading_change : ψ(T) of kind "heading" (rad), in (0, π).
    amplitude : γ₀ (rad), seed 10°.
    phi0 : φ₀ (rad), seed π.
    phase_rate_bound : |φ̇_s| bound (rad/s); None: ω/2 (as the pinned problem).
    max_wingbeats : upper bound of T (wingbeats).
    regularisation : ρ of the objective (as the pinned problem, 1e-4).
    max_tilt : optional bound on the body's tilt, the angle between Z_B and Z_N (rad, in (0, π/2)); None: free.
    """

    kind: str = "yaw_rate"
    target_yaw_rate: float = TARGET_YAW_RATE
    heading_change: float = HEADING_CHANGE
    amplitude: float = GAMMA0_SEED
    phi0: float = math.pi
    phase_rate_bound: float | None = None
    max_wingbeats: float = 12.0
    regularisation: float = 1e-4
    max_tilt: float | None = None

    def __post_init__(self):
        check_choice("kind", self.kind, KINDS)
        for nm in ("target_yaw_rate", "heading_change", "amplitude", "phi0", "max_wingbeats", "regularisation"):
            v = getattr(self, nm)
            if not (isinstance(v, int | float) and math.isfinite(v)):
                raise InputError(f"{nm} must be a finite number, got {v!r}")
        if not 0 < self.heading_change < math.pi:
            raise InputError(f"heading_change must lie in (0, pi) rad, got {self.heading_change!r}")
        if not 0 < self.amplitude <= math.radians(45.0):
            raise InputError(f"amplitude must lie in (0, 45 deg] (rad), got {self.amplitude!r}")
        if not (self.max_wingbeats > 0 and self.regularisation >= 0):
            raise InputError("max_wingbeats must be > 0 and regularisation >= 0")
        tilt = self.max_tilt
        if tilt is not None and not (isinstance(tilt, int | float) and 0 < tilt < 0.5 * math.pi):
            raise InputError(f"max_tilt must lie in (0, pi/2) rad or be None, got {self.max_tilt!r}")
        if self.phase_rate_bound is not None and not (math.isfinite(self.phase_rate_bound)
                                                      and self.phase_rate_bound > 0):
            raise InputError(f"phase_rate_bound must be finite and > 0 rad/s, got {self.phase_rate_bound!r}")


# --------------------------------------------------------------------------------------
# The trim, the torque limit, the pinned estimate
# --------------------------------------------------------------------------------------


def hover_trim(insect: Insect | None = None, *, intervals: int = 40, amplitude: float = GAMMA0_SEED,
               phi0: float = math.pi, body: Body | None = None, weight: float | None = None,
               kernels: str = "interpreted"):
    """The free hover trim (:class:`~flapopt.design.free_hover.FreeHoverProblem`) with the deviation held
    at (γ₀, φ₀), started from the pinned optimum (as ``problems/free_flight.py``).

    Returns
    -------
    (FreeHoverProblem, Solution)
    """
    from flapopt.design.free_hover import FreeHoverProblem, FreeHoverSpec
    from flapopt.design.hover import HoverProblem, HoverSpec

    insect = insect or hawkmoth_ch4()
    elastic = insect.wing.modes is not None
    pinned = HoverProblem(insect, HoverSpec(elastic=elastic), intervals=intervals, kernels=kernels)
    ps = pinned.solve()
    trim = FreeHoverProblem(insect, FreeHoverSpec(elastic=elastic), body=body, weight=weight, intervals=intervals,
                            kernels=kernels)
    fix = {"deviation_amplitude": float(amplitude), "deviation_phase": float(phi0)}
    sol = trim.solve(trim.start(pinned=ps if ps.converged else None, pinned_problem=pinned, **fix), fix=fix)
    return trim, sol


NLP_QUADRATURE_ORDER = 6
"""Gauss strips of the NLP's aerodynamics; the CVODES re-check uses the model's default 24."""


def turn_models(trim, trim_solution: Solution, *, body: Body | None = None, order: int = NLP_QUADRATURE_ORDER,
                weight: float | None = None) -> tuple[FreeFlightModel, FreeFlightModel]:
    """(NLP model, re-check model): the trim's wing (ω₁ of the solution) on ``body`` (default the trim's),
    quaternion gain 0, strips ``order`` for the NLP and 24 for the re-check. ``weight`` (N, default the
    trim's) sets gravity = weight / total mass (a heavier body carries the same weight)."""
    body = trim.body if body is None else body
    if not isinstance(body, Body):
        raise InputError(f"body must be a flapopt.model.body.Body, got {type(body).__name__}")
    check_int_range("order", order, 2, 400)
    wing = trim.wing_at(trim_solution)
    W = trim.weight if weight is None else float(weight)
    g = W / (body.mass + 2.0 * wing.mass.mass)
    kw = {"gravity": g, "added_mass": trim.spec.added_mass}
    return (FreeFlightModel(wing, body, trim.insect.coefficients, order=order, **kw),
            FreeFlightModel(wing, body, trim.insect.coefficients, **kw))


def _transition_problem(insect: Insect, kinematics: Kinematics, spec_kw: dict, **kw):
    from flapopt.design.phase_transition import PhaseTransitionProblem, TransitionSpec

    return PhaseTransitionProblem(TransitionSpec(**spec_kw), dataclasses.replace(insect, kinematics=kinematics), **kw)


def deviation_torque_limit(insect: Insect, kinematics: Kinematics, *, amplitude: float = GAMMA0_SEED,
                           n_times: int = 4001) -> float:
    """τ_max (N·m) by the pinned problem's rule: the peak deviation torque of the seed's quintic transition
    (π → 5π/4 right, π → 3π/4 left over one wingbeat, body pinned; ``problems/phase_transition.py``) on
    ``kinematics`` (roll and pitch; deviation γ₀ = ``amplitude``), at ``n_times`` instants (as
    :meth:`~flapopt.design.phase_transition.PhaseTransitionProblem.evaluate_profile`; Ch. 4 rigid wing,
    τ_γ = Q_γ − M_aero,z of :class:`~flapopt.analysis.steering.SteeringModel`)."""
    from flapopt.analysis.steering import SteeringModel

    model = SteeringModel(dataclasses.replace(insect, kinematics=kinematics))
    angles = wing_angles(kinematics, amplitude, insect.frequency)
    T = 1.0 / insect.frequency
    t = np.linspace(0.0, T, n_times)
    x = t / T
    a = 10 * x**3 - 15 * x**4 + 6 * x**5
    da = (30 * x**2 - 60 * x**3 + 30 * x**4) / T
    dda = (60 * x - 180 * x**2 + 120 * x**3) / T**2
    peak = 0.0
    for delta in (0.25 * math.pi, -0.25 * math.pi):
        th = angles.map(n_times)(t[None, :], math.pi + delta * a[None, :], delta * da[None, :], delta * dda[None, :])
        terms = np.asarray(model.terms.map(n_times)(*th), float)
        peak = max(peak, float(np.abs(terms[12]).max()))
    return peak


def pinned_estimate(insect: Insect, kinematics: Kinematics, *, torque_limit: float,
                    target_yaw_rate: float = TARGET_YAW_RATE, body_inertia: float = I_ZZ_BODY_HAWKMOTH,
                    intervals: int = 40, amplitude: float = GAMMA0_SEED, phi0: float = math.pi) -> dict:
    """The pinned-body minimum time to ``target_yaw_rate`` (:class:`~flapopt.design.phase_transition.
    PhaseTransitionProblem`, kind "yaw_rate": Ch. 4 impulse–momentum, body pinned about Z_B) on ``kinematics``.

    Returns :func:`flapopt.design.phase_transition.summarise` plus ``time_s``.
    """
    from flapopt.design.phase_transition import summarise as summarise_transition

    p = _transition_problem(insect, kinematics, {"kind": "yaw_rate", "target_yaw_rate": target_yaw_rate,
                                                 "body_inertia": body_inertia, "amplitude": amplitude,
                                                 "phi0": phi0}, intervals=intervals)
    out = p.solve(torque_limit=torque_limit)
    res = summarise_transition(p, out)
    res["time_s"] = out["T"]
    res["phase_right_end_rad"] = float(out["solution"]["x"][-1, 0]) if out["solution"] is not None else None
    return res


# --------------------------------------------------------------------------------------
# The free turn
# --------------------------------------------------------------------------------------


def wing_angles(kinematics: Kinematics, amplitude: float, frequency: float) -> ca.Function:
    """``(t, φ, φ̇, φ̈) -> (θ, θ̇, θ̈)`` (3,) of one wing: the held roll and pitch of ``kinematics``, the
    deviation γ = γ₀ sin(ωt + φ(t)) (seed §4.2.4) with the phase as a state; derivatives by AD."""
    om = 2.0 * math.pi * frequency
    tt, ph, dph, ddp = (ca.SX.sym(n) for n in ("t", "phi", "dphi", "ddphi"))
    ang = ca.vertcat(kinematics.roll.expression(tt), kinematics.pitch.expression(tt), amplitude * ca.sin(om * tt + ph))
    rate = ca.jtimes(ang, ca.vertcat(tt, ph), ca.vertcat(1.0, dph))
    acc = ca.jtimes(rate, ca.vertcat(tt, ph, dph), ca.vertcat(1.0, dph, ddp))
    return ca.Function("wing_angles", [tt, ph, dph, ddp], [ang, rate, acc], ["t", "phi", "dphi", "ddphi"],
                       ["theta", "dtheta", "ddtheta"])


def turn_functions(model: FreeFlightModel, kinematics: Kinematics, *, amplitude: float, frequency: float,
                   omega_n=None, zeta=None) -> dict:
    """The turn's ODE in two forms, its torques and momenta, both wings driven through their deviation phases.

    z = (x (nx: r_N, q, v_B, ω_B, modes), φ_R, φ̇_R, φ_L, φ̇_L) is the model's own state plus the phases;
    y is z with (v_B, ω_B) replaced by the body-frame momenta (p, h) = (∂T/∂v, ∂T/∂ω) of body + wings about O,
    whose rates carry the aerodynamic and gravity loads only (the wings' large inertial loads enter through T):

        ṗ = F_aero + F_grav − ω × p,     ḣ = M_aero + M_grav − ω × h − v × p,     (v, ω) = A⁻¹ ((p, h) − b),

    A = ∂²T/∂ν², b = ∂T/∂ν at ν = 0 (T is quadratic in ν = (v, ω)). u = (φ̈_R, φ̈_L) rad/s².

    Returns
    -------
    dict of casadi.Function: ``rhs (t, z, u) -> zdot`` (the model's form, used by CVODES), ``rhs_momentum
    (t, y, u) -> ydot`` (used by the collocation), ``torques (t, z, u) -> (τ_γ,R, τ_γ,L)`` N·m, ``momenta
    (t, z) -> (p, h)`` (6,) kg·m/s, kg·m²/s, ``velocities (t, y) -> (v, ω)`` (6,).
    """
    nx = model.nx
    w0, z0 = model.modal_parameters()
    wn = ca.DM(np.asarray(w0 if omega_n is None else omega_n, float))
    zt = ca.DM(np.asarray(z0 if zeta is None else zeta, float))
    angles = wing_angles(kinematics, amplitude, frequency)
    t, z, u = ca.SX.sym("t"), ca.SX.sym("z", nx + 4), ca.SX.sym("u", 2)
    right = angles(t, z[nx], z[nx + 1], u[0])
    left = angles(t, z[nx + 2], z[nx + 3], u[1])
    out = model.function(x=z[:nx], theta_right=right[0], dtheta_right=right[1], ddtheta_right=right[2],
                         theta_left=left[0], dtheta_left=left[1], ddtheta_left=left[2], omega_n=wn, zeta=zt)
    zdot = ca.vertcat(out["xdot"], z[nx + 1], u[0], z[nx + 3], u[1])
    tau = ca.vertcat(out["torque_right"][2], out["torque_left"][2])
    nu = z[7:13]
    mom = ca.gradient(out["energy"][0], nu)  # T depends on (x, θ, θ̇), not on u
    mom = ca.substitute(mom, u, ca.DM.zeros(2))
    loads = ca.vertcat(out["force_aero_body"] + out["force_gravity_body"],
                       out["moment_aero_body"] + out["moment_gravity_body"])
    f = {"rhs": ca.Function("turn_rhs", [t, z, u], [zdot], ["t", "z", "u"], ["zdot"]),
         "torques": ca.Function("deviation_torques", [t, z, u], [tau], ["t", "z", "u"], ["tau"]),
         "momenta": ca.Function("momenta", [t, z], [mom], ["t", "z"], ["momenta"])}
    A = ca.jacobian(mom, nu)
    b = ca.substitute(mom, nu, ca.DM.zeros(6))
    y = ca.SX.sym("y", nx + 4)
    rest = {"t": t, "z": ca.vertcat(y[:7], ca.DM.zeros(6), y[13:])}
    Ay, by = (ca.Function("ab", [t, z], [A, b])(rest["t"], rest["z"]))
    # the same diagonal scaling as the model's mass matrix (m, m L, m L² -> O(1)) before the symbolic solve
    sm, L = math.sqrt(model.total_mass), model.wing.planform.span
    Dg = ca.DM([1 / sm] * 3 + [1 / (sm * L)] * 3)
    nu_y = Dg * ca.solve(ca.mtimes([ca.diag(Dg), Ay, ca.diag(Dg)]), Dg * (y[7:13] - by))
    z_y = ca.vertcat(y[:7], nu_y, y[13:])
    zd, ld = ca.Function("zl", [t, z, u], [zdot, loads])(t, z_y, u)
    p, h, v, w = y[7:10], y[10:13], nu_y[:3], nu_y[3:]
    ydot = ca.vertcat(zd[:7], ld[:3] - ca.cross(w, p), ld[3:] - ca.cross(w, h) - ca.cross(v, p), zd[13:])
    f["rhs_momentum"] = ca.Function("turn_rhs_momentum", [t, y, u], [ydot], ["t", "y", "u"], ["ydot"])
    f["velocities"] = ca.Function("velocities", [t, y], [nu_y], ["t", "y"], ["velocities"])
    return f


class FreeTurnProblem:
    """The free-body turn NLP (module docstring); built once, solved many times.

    Parameters
    ----------
    model : FreeFlightModel
        Body + wings (its quaternion gain is used as given; 0 for the physical equations).
    kinematics : Kinematics
        The power kinematics held (roll, pitch; the deviation's own harmonic is replaced by the phase drive).
    initial_state : (nx,) array
        x(0), the trim orbit's state at the wingbeat phase 0 (:meth:`FreeHoverProblem.state_at`).
    torque_limit : float
        τ_max (N·m) of each deviation drive.
    spec : TurnSpec
    frequency : float
        f (Hz) of the wingbeat.
    intervals : int
        Collocation intervals over the whole (free) horizon.
    coarse_intervals : int, optional
        A coarse grid solved first from the start given to :meth:`solve`; its optimum, primal and dual,
        starts the fine grid (:mod:`flapopt.ocp.regrid`), as the pinned problem's ``coarse_intervals``.
    recheck_model : FreeFlightModel, optional
        The model of the CVODES re-check (default ``model``; the study passes 24 strips).
    degree, kernels, ipopt_options
        As :meth:`flapopt.ocp.OCP.transcribe`.
    omega_n, zeta : (n,) arrays, optional
        Modal parameters (default the model wing's).
    """

    def __init__(self, model: FreeFlightModel, kinematics: Kinematics, initial_state, torque_limit: float,
                 spec: TurnSpec | None = None, *, frequency: float, intervals: int = 40, degree: int = 3,
                 kernels: str | None = "interpreted", ipopt_options: dict | None = None, omega_n=None, zeta=None,
                 recheck_model: FreeFlightModel | None = None, coarse_intervals: int | None = None):
        if not isinstance(model, FreeFlightModel):
            raise InputError(f"model must be a FreeFlightModel, got {type(model).__name__}")
        if not isinstance(kinematics, Kinematics):
            raise InputError(f"kinematics must be a Kinematics, got {type(kinematics).__name__}")
        self.spec = spec or TurnSpec()
        if not isinstance(self.spec, TurnSpec):
            raise InputError(f"spec must be a TurnSpec, got {type(self.spec).__name__}")
        x0 = np.asarray(initial_state, float).ravel()
        if x0.shape != (model.nx,) or not np.all(np.isfinite(x0)):
            raise InputError(f"initial_state must be {model.nx} finite numbers, got shape {x0.shape}")
        if not (isinstance(torque_limit, int | float) and math.isfinite(torque_limit) and 0 < torque_limit <= 1.0):
            raise InputError(f"torque_limit must be finite and in (0, 1] N·m, got {torque_limit!r}")
        if not (isinstance(frequency, int | float) and math.isfinite(frequency) and frequency > 0):
            raise InputError(f"frequency must be finite and > 0 Hz, got {frequency!r}")
        check_int_range("intervals", intervals, 2, 2000)
        self.model, self.kinematics, self.x0 = model, kinematics, x0
        self.torque_limit = float(torque_limit)
        self.frequency = float(frequency)
        self.omega = 2.0 * math.pi * self.frequency
        self.T_wb = 1.0 / self.frequency
        self.rate_bound = self.spec.phase_rate_bound or 0.5 * self.omega
        w0, z0 = model.modal_parameters()
        self.omega_n = np.asarray(w0 if omega_n is None else omega_n, float)
        self.zeta = np.asarray(z0 if zeta is None else zeta, float)
        fn = {"kinematics": kinematics, "amplitude": self.spec.amplitude, "frequency": self.frequency,
              "omega_n": self.omega_n, "zeta": self.zeta}
        self.functions = turn_functions(model, **fn)
        self.rhs, self.torques = self.functions["rhs"], self.functions["torques"]
        if recheck_model is not None and (not isinstance(recheck_model, FreeFlightModel)
                                          or recheck_model.nx != model.nx):
            raise InputError("recheck_model must be a FreeFlightModel with the same state as model")
        self.recheck_model = recheck_model or model
        self.recheck_rhs = turn_functions(recheck_model, **fn)["rhs"] if recheck_model is not None else self.rhs
        self.ocp = self._declare()
        opts = {"ipopt.max_iter": 500, **(ipopt_options or {})}
        t0 = time.perf_counter()
        self.nlp = self.ocp.transcribe(intervals, degree, ipopt_options=opts, kernels=kernels)
        self.coarse_nlp = None
        if coarse_intervals is not None:
            check_int_range("coarse_intervals", coarse_intervals, 2, intervals)
            self.coarse_nlp = self.ocp.transcribe(coarse_intervals, degree, ipopt_options=opts, kernels=kernels)
        self.build_s = time.perf_counter() - t0

    def _declare(self) -> OCP:
        """The turn, top to bottom (module docstring)."""
        s, om, rb, m = self.spec, self.omega, self.rate_bound, self.model
        sl, x0 = m.slices, self.x0
        ocp = OCP(f"free turn ({s.kind})")
        guess_T = (2.0 if s.kind == "yaw_rate" else 6.0) * self.T_wb
        T = ocp.free_time(guess=min(guess_T, s.max_wingbeats * self.T_wb), bounds=(0.05 * self.T_wb,
                          s.max_wingbeats * self.T_wb), scale=self.T_wb)
        tau_max = ocp.parameter("torque_max", value=self.torque_limit, unit="N·m", bounds=(0.0, 1.0))
        target = ocp.parameter("target_yaw_rate", value=s.target_yaw_rate, unit="rad/s")
        heading = ocp.parameter("heading_change", value=s.heading_change, unit="rad", bounds=(0.0, math.pi))
        pos = ocp.state("position", 3, unit="m", scale=POSITION_REF, start=x0[sl["position_inertial"]],
                        description="r_N of the pivot O")
        quat = ocp.state("attitude", 4, unit="", bounds=(-1.5, 1.5), start=x0[sl["quaternion"]],
                         guess=list(x0[sl["quaternion"]]), description="quaternion, body -> inertial")
        z0 = np.r_[x0, s.phi0, 0.0, s.phi0, 0.0]
        p0 = np.asarray(self.functions["momenta"](0.0, z0), float).ravel()
        lin = ocp.state("momentum", 3, unit="kg·m/s", scale=MOMENTUM_SCALES[0], start=p0[:3],
                        description="p = dT/dv, body + wings, body axes")
        ang = ocp.state("angular_momentum", 3, unit="kg·m²/s", scale=MOMENTUM_SCALES[1], start=p0[3:],
                        description="h = dT/domega about O, body + wings, body axes")
        parts = [pos, quat, lin, ang]
        if m.n_modes:
            modes = ocp.state("modes", 4 * m.n_modes, unit="sqrt(kg)*m", scale=1e-5, start=x0[13:],
                              description="(q_R, dq_R, q_L, dq_L)")
            parts.append(modes)
        phases = [ocp.state("phi_right", unit="rad", start=s.phi0),
                  ocp.state("phase_rate_right", unit="rad/s", bounds=(-rb, rb), scale=om, start=0.0, end=0.0),
                  ocp.state("phi_left", unit="rad", start=s.phi0),
                  ocp.state("phase_rate_left", unit="rad/s", bounds=(-rb, rb), scale=om, start=0.0, end=0.0)]
        u = ocp.control("phase_acceleration", 2, unit="rad/s²", scale=om**2)
        z = ca.vertcat(*parts, *phases)
        zdot = self.functions["rhs_momentum"](ocp.t, z, u)
        nu = self.functions["velocities"](ocp.t, z)
        ocp.output("velocity", nu[:3], unit="m/s")
        rate = ocp.output("omega", nu[3:], unit="rad/s")
        z = ca.vertcat(z[:7], nu, z[13:])  # the model's state for the torques
        i = 0
        for sym in (*parts, *phases):
            n = sym.numel()
            ocp.set_der(sym, zdot[i:i + n])
            i += n
        tau = self.torques(ocp.t, z, u)
        ocp.output("deviation_torque", tau, unit="N·m")
        ocp.subject_to((tau - tau_max) / TAU_REF <= 0, name="torque <= torque_max")
        ocp.subject_to((tau + tau_max) / TAU_REF >= 0, name="torque >= -torque_max")
        q = quat
        psi = ca.atan2(2 * (q[0] * q[3] + q[1] * q[2]), q[0]**2 + q[1]**2 - q[2]**2 - q[3]**2)
        ocp.output("heading", psi, unit="rad")
        cos_tilt = 1.0 - 2.0 * (q[1]**2 + q[2]**2) / ca.sumsqr(q)  # (C(q))_zz: Z_B · Z_N
        ocp.output("cos_tilt", cos_tilt, unit="")
        if s.max_tilt is not None:
            ocp.subject_to(cos_tilt - math.cos(s.max_tilt) >= 0, name="tilt <= max_tilt")
        ocp.output("yaw_rate", rate[2], unit="rad/s")
        ocp.subject_to(ocp.at_tf(phases[0]) - ocp.at_tf(phases[2]) == 0, name="symmetric wingbeat after T")
        objective = T / self.T_wb
        if s.kind == "yaw_rate":
            ocp.subject_to(ocp.at_tf(rate[2]) - target == 0, name="yaw rate reached")
        elif s.kind == "max_yaw_rate":
            objective = -ocp.at_tf(rate[2]) / RATE_REF
        else:
            ocp.subject_to(ocp.at_tf(psi) - heading == 0, name="heading reached")
            ocp.subject_to(ocp.at_tf(rate[2]) == 0, name="yaw rate zero at T")
        effort = ocp.integral(ca.sumsqr(u / om**2) / self.T_wb, name="effort")
        ocp.minimize(objective + s.regularisation * effort)
        return ocp

    # -- starts and solves --------------------------------------------------------------------
    def guess_from(self, times, states, controls, duration: float) -> dict:
        """A start (name -> callable of t) from sampled trajectories: ``states`` (M, nx + 4) of z and
        ``controls`` (M, 2) at ``times`` (M,) s, horizon ``duration`` (s)."""
        times, Z, U = (np.asarray(a, float) for a in (times, states, controls))
        nx = self.model.nx

        def col(a, b):
            return lambda t: np.stack([np.interp(np.asarray(t, float), times, Z[:, j]) for j in range(a, b)], 1)

        mom = np.asarray(self.functions["momenta"].map(len(times))(times[None, :], Z.T), float).T
        g = {"T": float(duration), "position": col(0, 3), "attitude": col(3, 7),
             "momentum": lambda t: np.stack([np.interp(np.asarray(t, float), times, mom[:, j]) for j in range(3)], 1),
             "angular_momentum": lambda t: np.stack([np.interp(np.asarray(t, float), times, mom[:, j])
                                                     for j in range(3, 6)], 1),
             "phase_acceleration": lambda t: np.stack([np.interp(np.asarray(t, float), times, U[:, j])
                                                       for j in range(2)], 1)}
        if self.model.n_modes:
            g["modes"] = col(13, nx)
        for j, nm in enumerate(PHASE_STATES):
            g[nm] = (lambda t, j=j: np.interp(np.asarray(t, float), times, Z[:, nx + j]))
        return g

    def simulated_guess(self, phase_profile, duration: float, n_times: int = 200) -> dict:
        """A consistent start: the full model integrated by CVODES from x(0) under a prescribed phase profile
        ``phase_profile(t) -> (M, 6)`` (φ_R, φ̇_R, φ̈_R, φ_L, φ̇_L, φ̈_L), for ``duration`` (s)."""
        t = np.linspace(0.0, duration, n_times)
        P = np.asarray(phase_profile(t), float)
        nx = self.model.nx
        ts, tt = ca.SX.sym("t"), ca.SX.sym("z", nx)
        # the phases are prescribed: integrate the body with the interpolated profile (linear interpolation)
        lut = [ca.interpolant(f"p{j}", "linear", [t], P[:, j]) for j in range(6)]
        ph = [lut[j](ts) for j in range(6)]
        zz = ca.vertcat(tt, ph[0], ph[1], ph[3], ph[4])
        f = ca.Function("f", [ts, tt], [self.rhs(ts, zz, ca.vertcat(ph[2], ph[5]))[:nx]])
        from flapopt.analysis.periodic import integrate

        X = np.vstack([self.x0, integrate(f, self.x0, 0.0, t[1:])])
        Z = np.column_stack([X, P[:, 0], P[:, 1], P[:, 3], P[:, 4]])
        return self.guess_from(t, Z, P[:, [2, 5]], duration)

    def solve(self, *, guess=None, warm: Solution | None = None, recheck: bool = True,
              recheck_rtol: float = RECHECK_RTOL, parameters: dict | None = None) -> Solution:
        """One solve (Ipopt); a failed solve is a Solution with its status. ``recheck`` adds the CVODES
        re-check (``checks["time_domain"]``, tolerance ``recheck_rtol``) to a converged one."""
        coarse = None
        if self.coarse_nlp is not None and warm is None:
            c = self.coarse_nlp.solve(guess=guess, parameters=parameters)
            coarse = {"intervals": self.coarse_nlp.N, "status": c.status, "iterations": c.iterations,
                      "solve_s": c.timings.get("solve_s"), "used": bool(c.converged)}
            if c.converged:  # its optimum, multipliers included, starts the fine grid (flapopt.ocp.regrid)
                warm, guess = c, None
        sol = self.nlp.solve(guess=guess, warm=warm, parameters=parameters)
        if coarse is not None:
            sol.add_stats(coarse=coarse)
        if sol.converged and recheck:
            try:
                r = self.recheck(sol, rtol=recheck_rtol)
                sol.add_check("time_domain", r["passed"], **{k: v for k, v in r.items() if k != "passed"})
            except ComputeError as exc:
                sol.add_check("time_domain", False, error=str(exc))
        return sol

    # -- reading and re-checking ----------------------------------------------------------------
    def states_of(self, sol: Solution, times) -> np.ndarray:
        """z (len(times), nx + 4) of the collocated solution at ``times`` (s)."""
        times = np.atleast_1d(np.asarray(times, float))
        names = [*BODY_STATES, *(["modes"] if self.model.n_modes else []), *PHASE_STATES]  # velocity, omega: outputs
        cols = [np.asarray(sol.sample(nm, times)[1], float).reshape(len(times), -1) for nm in names]
        return np.hstack(cols)

    def recheck(self, sol: Solution, *, rtol: float = RECHECK_RTOL) -> dict:
        """Integrate the full model (body free, both wings) by CVODES (rtol 1e-10) from x(0) with the optimal
        control (each interval's control polynomial through its node values), interval by interval, and
        compare the states at the interval ends with the collocation: errors / scales (position 1 mm,
        quaternion 1, velocity :data:`VELOCITY_REF`, body rates and yaw rate: max |ω| on the solution,
        phases 1 rad, phase rates ω). Also reports the final yaw rate and heading of the simulation."""
        nlp, sch = self.nlp, self.nlp.scheme
        N, d, h = nlp.N, sch.degree, sol.T / nlp.N
        nx = self.model.nx
        s, zs, tk, hh = ca.SX.sym("s"), ca.SX.sym("z", nx + 4), ca.SX.sym("tk"), ca.SX.sym("h")
        U = ca.SX.sym("U", d, 2)
        pts = sch.points
        basis = [ca.DM(1.0)] if d == 1 else [
            np.prod([(s - pts[m]) / (pts[j] - pts[m]) for m in range(d) if m != j]) for j in range(d)]
        u = sum((basis[j] * U[j, :].T for j in range(d)), ca.SX.zeros(2))
        dae = {"t": s, "x": zs, "p": ca.vertcat(tk, hh, ca.vec(U)), "ode": hh * self.recheck_rhs(tk + s * hh, zs, u)}
        F = ca.integrator("turn", "cvodes", dae, 0.0, 1.0, {"abstol": 1e-12, "reltol": 1e-10,
                                                           "max_num_steps": 200000, **cvodes.OPTIONS})
        Un = np.asarray(sol.sample("phase_acceleration")[1], float)[1:1 + N * d].reshape(N, d, 2)
        z = self.states_of(sol, [0.0])[0]
        sim = [z]
        for k in range(N):
            p = np.r_[k * h, h, Un[k].ravel(order="F")]
            z = np.asarray(cvodes.call(F, x0=z, p=p)["xf"], float).ravel()
            sim.append(z)
        sim = np.asarray(sim)
        t_end = np.arange(N + 1) * h
        col = self.states_of(sol, t_end)
        w_scale = max(float(np.abs(col[:, 10:13]).max()), RATE_REF * 1e-3)
        scales = {"position": (slice(0, 3), POSITION_REF), "attitude": (slice(3, 7), 1.0),
                  "velocity": (slice(7, 10), VELOCITY_REF), "omega": (slice(10, 13), w_scale),
                  "phases": (slice(nx, nx + 4), np.array([1.0, self.omega, 1.0, self.omega]))}
        err = {k: float(np.max(np.abs(sim[:, sl_] - col[:, sl_]) / sc)) for k, (sl_, sc) in scales.items()}
        worst = max(err.values())
        q_end = sim[-1, 3:7]
        return {"passed": bool(worst <= rtol), "rtol": rtol, "relative_error": err, "max_relative_error": worst,
                "final_yaw_rate_rad_s": float(sim[-1, 12]), "final_heading_rad": float(euler_from_quaternion(q_end)[0]),
                "quaternion_norm_error": float(np.abs(np.linalg.norm(sim[:, 3:7], axis=1) - 1).max()),
                "note": "CVODES (rtol 1e-10) from x(0) with the optimal control polynomials; errors at the "
                        "interval ends / each group's scale"}

    def trajectories(self, sol: Solution, refine: int = 4) -> dict:
        """Time histories (arrays) on the interval grid with ``refine`` points per interval: ``t`` (s),
        ``yaw_rate`` (rad/s, ω_z,B), ``heading``, ``pitch``, ``roll`` (rad, z–y–x Euler angles), ``torque``
        (M, 2) N·m, ``phi`` (M, 2) rad, ``velocity_body`` (M, 3) m/s, ``position_inertial`` (M, 3) m."""
        t, _ = sol.sample("yaw_rate", "intervals", refine=refine)
        z = self.states_of(sol, t)
        eul = np.array([euler_from_quaternion(q) for q in z[:, 3:7]])
        tau = np.asarray(sol.sample("deviation_torque", "intervals", refine=refine)[1], float)
        nx = self.model.nx
        return {"t": t, "yaw_rate": z[:, 12], "omega_body": z[:, 10:13], "heading": np.unwrap(eul[:, 0]),
                "pitch": eul[:, 1], "roll": eul[:, 2], "torque": tau, "phi": z[:, [nx, nx + 2]],
                "velocity_body": z[:, 7:10], "position_inertial": z[:, 0:3]}


def summarise(problem: FreeTurnProblem, sol: Solution, pinned: dict | None = None) -> dict:
    """JSON-serialisable numbers of one turn (degrees and ms only in names that say so).

    ``pinned`` (from :func:`pinned_estimate`) adds the comparison ``time_free_over_pinned``.
    """
    r = sol.checks.get("time_domain", {})
    out = {"kind": problem.spec.kind, "status": sol.status, "converged": bool(sol.converged),
           "success": bool(sol.converged and r.get("passed", False)), "iterations": sol.iterations,
           "solve_time_s": sol.timings.get("solve_s"), "build_time_s": problem.build_s,
           "intervals": problem.nlp.N, "degree": problem.nlp.scheme.degree,
           "nlp_variables": int(problem.nlp.layout.columns.nw), "nlp_constraints": int(problem.nlp.layout.rows.ng),
           "torque_limit_Nm": problem.torque_limit, "phase_rate_bound_rad_s": problem.rate_bound,
           "active_bounds": [f"{a['name']} ({a['side']}, {a.get('nodes', 1)} nodes)" for a in sol.active_bounds],
           "max_constraint_violation": sol.max_constraint_violation,
           "recheck": {k: v for k, v in r.items() if k != "note"}, "coarse": sol.stats.get("coarse")}
    if not sol.converged:
        return out
    tr = problem.trajectories(sol)
    out["time_s"] = sol.T
    out["time_wingbeats"] = sol.T / problem.T_wb
    out["final_yaw_rate_deg_s"] = math.degrees(float(tr["yaw_rate"][-1]))
    out["peak_yaw_rate_deg_s"] = math.degrees(float(np.abs(tr["yaw_rate"]).max()))
    out["final_heading_deg"] = math.degrees(float(tr["heading"][-1]))
    if sol.T >= problem.T_wb:
        psi_back = float(np.interp(sol.T - problem.T_wb, tr["t"], tr["heading"]))
        out["mean_heading_rate_last_beat_deg_s"] = math.degrees(float(tr["heading"][-1]) - psi_back) / problem.T_wb
    tau_nodes = np.asarray(sol.sample("deviation_torque")[1], float)
    out["peak_torque_Nm"] = [float(v) for v in np.abs(tau_nodes).max(axis=0)]
    out["peak_torque_between_nodes_Nm"] = float(np.abs(tr["torque"]).max())
    for nm in ("pitch", "roll"):
        a = tr[nm] - tr[nm][0]
        out[f"{nm}_excursion_deg"] = [math.degrees(float(a.min())), math.degrees(float(a.max()))]
    out["lateral_velocity_max_m_s"] = float(np.abs(tr["velocity_body"][:, 1]).max())
    pos = tr["position_inertial"]
    out["position_drift_m"] = [float(v) for v in pos[-1] - pos[0]]
    dphi = tr["phi"] - problem.spec.phi0
    out["phase_change_end_rad"] = [float(v) for v in dphi[-1]]
    denom = max(float(np.abs(dphi).max()), 1e-12)
    out["antisymmetry_defect"] = float(np.abs(dphi[:, 0] + dphi[:, 1]).max() / denom)
    if pinned is not None and pinned.get("time_s") is not None and math.isfinite(pinned["time_s"]):
        out["pinned_time_s"] = pinned["time_s"]
        out["time_free_over_pinned"] = sol.T / pinned["time_s"]
    return out


# --------------------------------------------------------------------------------------
# The study a problem script calls
# --------------------------------------------------------------------------------------


def _quintic_out_and_back(phi0: float, delta: float, duration: float):
    """φ_R = φ₀ + Δ s(t), φ_L = φ₀ − Δ s(t), s a quintic up over the first half and down over the second."""
    def prof(t):
        t = np.asarray(t, float)
        h = 0.5 * duration
        up = t < h
        x = np.clip(np.where(up, t / h, (t - h) / h), 0.0, 1.0)
        a = 10 * x**3 - 15 * x**4 + 6 * x**5
        b = (30 * x**2 - 60 * x**3 + 30 * x**4) / h
        c = (60 * x - 180 * x**2 + 120 * x**3) / h**2
        a, b, c = np.where(up, a, 1 - a), np.where(up, b, -b), np.where(up, c, -c)
        return np.stack([phi0 + delta * a, delta * b, delta * c, phi0 - delta * a, -delta * b, -delta * c], 1)
    return prof


def yaw_turn_study(insect: Insect | None = None, *, intervals_per_beat: int = 20, horizon_wingbeats: float = 3.0,
                   trim_intervals: int = 40, pinned_intervals: int = 40, kernels: str = "interpreted") -> dict:
    """The free-body yaw turn of ``docs/free_turn.md`` on the trim of ``insect``, compared with the pinned body.

    Steps: the hover trim with the Ch. 4 deviation held (:func:`hover_trim`); τ_max by the pinned rule
    (:func:`deviation_torque_limit`); the pinned minimum time to 800 °/s (:func:`pinned_estimate`); the free
    body's largest yaw rate ω_z,B(T) at a symmetric-wingbeat end within ``horizon_wingbeats`` (kind
    "max_yaw_rate": it decides whether 800 °/s is reachable at all); if it is, the free minimum time to
    800 °/s, else the pinned minimum time to the free body's best rate. Every free solve is re-checked by CVODES.

    Parameters
    ----------
    insect : Insect, optional
        Default the Ch. 4 hawkmoth (:func:`~flapopt.model.presets.hawkmoth_ch4`, rigid wing).
    intervals_per_beat : int
        Collocation intervals per wingbeat of the horizon bound (20: re-check error ≈ 1 %).
    horizon_wingbeats : float
        Upper bound of the free horizon (wingbeats), in (0.5, 12].
    trim_intervals, pinned_intervals : int
        Grids of the hover trim and of the pinned estimate.
    kernels : str
        CasADi kernels (:meth:`flapopt.ocp.OCP.transcribe`).

    Returns
    -------
    dict (JSON-serialisable): ``trim``; ``torque_limit_Nm``; ``pinned`` (to 800 °/s); ``max_yaw_rate``
    (:func:`summarise` of the free solve); ``yaw_rate`` (free minimum time to 800 °/s, or ``{"status":
    "unreachable", ...}``); ``pinned_to_free_best`` (pinned time to the free best rate, when unreachable);
    ``time_to_target_free_over_pinned`` (None when unreachable); ``wall_s``.
    """
    check_int_range("intervals_per_beat", intervals_per_beat, 2, 200)
    check_int_range("trim_intervals", trim_intervals, 2, 2000)
    check_int_range("pinned_intervals", pinned_intervals, 2, 2000)
    if not (isinstance(horizon_wingbeats, int | float) and 0.5 < horizon_wingbeats <= 12.0):
        raise InputError(f"horizon_wingbeats must lie in (0.5, 12], got {horizon_wingbeats!r}")
    insect = insect or hawkmoth_ch4()
    if not isinstance(insect, Insect):
        raise InputError(f"insect must be a flapopt.model.presets.Insect, got {type(insect).__name__}")
    t_start = time.perf_counter()
    trim, tsol = hover_trim(insect, intervals=trim_intervals, kernels=kernels)
    out = {"insect": insect.name, "trim": {"status": tsol.status, "converged": bool(tsol.converged),
                                           "power_rms_W": trim.power_rms_nlp(tsol) if tsol.converged else None,
                                           "variables_deg": {k: math.degrees(v) for k, v in tsol.variables.items()
                                                             if k != "natural_frequency"},
                                           "recheck_passed": bool(tsol.checks.get("time_domain", {}).get("passed"))}}
    if not tsol.converged:
        out["wall_s"] = time.perf_counter() - t_start
        return out
    kin = trim.kinematics_of(tsol)
    x0 = trim.state_at(tsol, np.array([0.0]))[0]
    limit = deviation_torque_limit(insect, kin)
    out["torque_limit_Nm"] = limit
    out["torque_limit_seed_kinematics_Nm"] = deviation_torque_limit(insect, insect.kinematics)
    out["pinned"] = pinned_estimate(insect, kin, torque_limit=limit, intervals=pinned_intervals)
    model, full = turn_models(trim, tsol)
    f = insect.frequency
    N = max(4, int(math.ceil(intervals_per_beat * horizon_wingbeats)))
    D = horizon_wingbeats / f
    spec = TurnSpec(kind="max_yaw_rate", max_wingbeats=horizon_wingbeats)
    Nc = max(4, int(math.ceil(COARSE_INTERVALS_PER_BEAT * horizon_wingbeats)))
    best = FreeTurnProblem(model, kin, x0, limit, spec, frequency=f, intervals=N, kernels=kernels,
                           recheck_model=full, coarse_intervals=Nc)
    sol = best.solve(guess=best.simulated_guess(_quintic_out_and_back(math.pi, 0.25 * math.pi, D), D))
    out["max_yaw_rate"] = summarise(best, sol)
    out["time_to_target_free_over_pinned"] = None
    if not sol.converged:
        out["wall_s"] = time.perf_counter() - t_start
        return out
    w_best = float(sol.value(best.ocp.at_tf(best.ocp.outputs["yaw_rate"][0])))
    if w_best >= TARGET_YAW_RATE:
        prob = FreeTurnProblem(model, kin, x0, limit, TurnSpec(kind="yaw_rate", max_wingbeats=horizon_wingbeats),
                               frequency=f, intervals=N, kernels=kernels, recheck_model=full)
        res = summarise(prob, prob.solve(guess=sol.as_guess()), out["pinned"])
        out["yaw_rate"] = res
        out["time_to_target_free_over_pinned"] = res.get("time_free_over_pinned")
    else:
        out["yaw_rate"] = {"status": "unreachable", "target_yaw_rate_deg_s": math.degrees(TARGET_YAW_RATE),
                           "max_reachable_yaw_rate_deg_s": math.degrees(w_best),
                           "horizon_bound_wingbeats": horizon_wingbeats}
        out["pinned_to_free_best"] = pinned_estimate(insect, kin, torque_limit=limit, intervals=pinned_intervals,
                                                     target_yaw_rate=w_best)
    out["wall_s"] = time.perf_counter() - t_start
    return out
