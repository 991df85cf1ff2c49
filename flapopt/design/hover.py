"""Hover at minimum power: kinematics and natural frequency optimised together (seed §5.2.3).

Problem (Eq. 5.16–5.19), declared on :class:`flapopt.ocp.OCP` by the hover skeleton
(:class:`flapopt.design.skeleton.HoverSkeleton`, read top to bottom in its ``_declare``), the wing
in :meth:`HoverProblem._declare_wing`::

    minimise   P_RMS² = (1/T) ∫ P(t)² dt          (Eq. 5.16; or mean positive / peak power, or a weighted sum)
    subject to 2 ⟨F_up⟩ / (m g) = 1                 (Eq. 5.19: two-wing mean vertical force = weight)
               modal equations (Eq. 5.1), x(T) = x(0)
               |amplitudes| ≤ their bounds, ω₁ in its bounds (Eq. 5.17–5.18)

Kinematics families (``family``, :mod:`flapopt.design.skeleton`):

``"harmonic"``  α₀, β₀, φ_β, γ₀, φ_γ, ω₁ with n = n₀ sin(ωt + φ_n) — the seed's;
``"fourier"``   K harmonics per angle (roll's first cosine fixed to 0 to pin the time origin);
``"free"``      angles are states (θ, θ̇, θ̈) driven by their jerk (controls), periodic, with
               amplitude/rate bounds.

Default bounds (physical, documented in ``docs/success.md``): |α₀|, |β₀| ≤ 90° (a stroke of
at most 180°; beyond it the two wings would cross), |γ₀| ≤ 45°, phases in [−4π, 4π] (room to move
continuously), 1 Hz ≤ ω₁/2π ≤ 500 Hz (:data:`flapopt.design.declarations.DESIGN_BOUNDS`; the seed's
0 Hz bound has no periodic solution: at ω₁ = 0 the modal stiffness is negative over most of the stroke).

A solution is a success only if Ipopt converged, the periodic orbit is Floquet-stable, and the
time-domain re-evaluation (CVODES periodic steady state, :meth:`HoverProblem.recheck`, run by
``solve`` unless ``recheck=False``) agrees with the NLP's lift and power to ``HoverSpec.recheck_rtol``.
"""

from __future__ import annotations

import dataclasses
import math

import casadi as ca
import numpy as np

from flapopt.design.declarations import DESIGN_BOUNDS, declare_modes
from flapopt.design.skeleton import DEG as DEG  # re-exported: the angle unit of the hover problems' starts
from flapopt.design.skeleton import (
    WING_POWER_OBJECTIVES,
    FourierKinematics,
    FreeKinematics,
    HarmonicKinematics,
    HoverSkeleton,
    Loads,
    harmonic_kinematics,
)
from flapopt.errors import InputError, NoPeriodicSolution, check_choice
from flapopt.model import power as pw
from flapopt.model.constants import UP_INERTIAL
from flapopt.model.kinematics import Kinematics
from flapopt.model.presets import Insect
from flapopt.model.wing_model import WingModel
from flapopt.ocp import OCP, Solution

FAMILIES = tuple(c.name for c in (HarmonicKinematics, FourierKinematics, FreeKinematics))
OBJECTIVES = WING_POWER_OBJECTIVES


@dataclasses.dataclass(frozen=True)
class HoverSpec:
    """What to optimise. Angles in rad, frequencies in Hz at this edge only where named so."""

    family: str = "harmonic"
    n_harmonics: int = 1
    objective: str | dict = "rms"
    elastic: bool = True
    optimise_natural_frequency: bool = True
    amplitude_bound: float = math.pi / 2
    deviation_bound: float = math.pi / 4
    natural_frequency_bounds_hz: tuple[float, float] = DESIGN_BOUNDS["natural_frequency_hz"].bounds
    added_mass: bool = True
    rate_bound: float = 250.0  # rad/s, free family (the seed's 60° stroke at 25 Hz peaks at 165 rad/s)
    acceleration_bound: float = 4e4  # rad/s², free family
    jerk_bound: float = 1e7  # rad/s³, free family (the controls)
    smoothing_W: float = 1e-3  # softplus width for mean positive power
    recheck_rtol: float = 1e-3  # time-domain re-evaluation vs NLP: relative tolerance on lift and P_RMS

    def __post_init__(self):
        check_choice("family", self.family, FAMILIES)
        weights = {self.objective: 1.0} if isinstance(self.objective, str) else dict(self.objective)
        if not weights:
            raise InputError("objective must name at least one of " + ", ".join(OBJECTIVES))
        for k, v in weights.items():
            check_choice("objective", k, OBJECTIVES)
            if not (isinstance(v, int | float) and math.isfinite(v) and v >= 0):
                raise InputError(f"objective weight for {k} must be finite and >= 0, got {v!r}")
        lo, hi = self.natural_frequency_bounds_hz
        if not (0 < lo < hi < 1e5):
            raise InputError(f"natural_frequency_bounds_hz must satisfy 0 < lo < hi < 1e5, got {(lo, hi)}")
        if isinstance(self.n_harmonics, bool) or int(self.n_harmonics) != self.n_harmonics or \
                not 1 <= self.n_harmonics <= 20:
            raise InputError(f"n_harmonics must be an integer in 1..20, got {self.n_harmonics}")
        for name, hi_ in (("amplitude_bound", math.pi), ("deviation_bound", math.pi)):
            v = getattr(self, name)
            if not (0 < v <= hi_):
                raise InputError(f"{name} must lie in (0, {hi_:.4g}] rad, got {v!r}")
        for name in ("rate_bound", "acceleration_bound", "jerk_bound", "smoothing_W", "recheck_rtol"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v > 0):
                raise InputError(f"{name} must be finite and > 0, got {v!r}")

    @property
    def weights(self) -> dict:
        return {self.objective: 1.0} if isinstance(self.objective, str) else dict(self.objective)


class HoverProblem(HoverSkeleton):
    """The hover-power problem for one insect and spec; built once, solved many times.

    A :class:`~flapopt.design.skeleton.HoverSkeleton` (declaration, starts, solves, reading) whose
    wing is :class:`flapopt.model.wing_model.WingModel` with prescribed kinematics of ``spec.family``.

    Parameters
    ----------
    insect : Insect
        Default: the Table 5.1 hawkmoth with one mode (a₁ = −0.55 √g·cm, ζ = 0.01).
    spec : HoverSpec
    intervals, degree : int
        Collocation grid: N intervals over one wingbeat, Radau degree d.
    ipopt_options : dict, optional
    kernels, compiled
        How the NLP is evaluated (:class:`flapopt.ocp.Collocation`): compiled per-interval kernels by
        default, cached on disk (:mod:`flapopt.ocp.kernels`).

    Attributes
    ----------
    ocp : flapopt.ocp.OCP
        The declared problem (fixed parameters ``body_mass`` kg, ``frequency_hz`` Hz, ``damping_ratio``).
    nlp : flapopt.ocp.Collocation
    """

    name = "hover"

    def __init__(self, insect: Insect | None = None, spec: HoverSpec | None = None, *,
                 intervals: int = 40, degree: int = 3, ipopt_options: dict | None = None,
                 kernels: str | None = None, compiled: bool | None = None):
        wing = self._setup_insect(insect, spec or HoverSpec())
        s = self.spec
        self.model = WingModel(wing, self.insect.coefficients, added_mass=s.added_mass)
        self.n_modes = self.model.n_modes
        self.smoothing_W = s.smoothing_W
        if s.family == "harmonic":
            self.family = HarmonicKinematics(s.amplitude_bound, s.deviation_bound)
        elif s.family == "fourier":
            self.family = FourierKinematics(s.n_harmonics, s.amplitude_bound, s.deviation_bound)
        else:
            self.family = FreeKinematics(s.amplitude_bound, s.deviation_bound, s.rate_bound, s.acceleration_bound,
                                         s.jerk_bound, self.scales)
        self._build(intervals, degree, ipopt_options=ipopt_options, kernels=kernels, compiled=compiled)

    @property
    def objective_weights(self) -> dict:
        return self.spec.weights

    # -- the wing -------------------------------------------------------------------------------
    def _declare_wing(self, ocp: OCP, flier, angles) -> Loads:
        s, n, ins = self.spec, self.n_modes, self.insect
        th, dth, ddth = angles
        # the wing: natural frequency (all modes scale with ω₁, ω ∝ √E) and modal states
        wn, q, dq = declare_modes(ocp, self.model, s, self.scales)
        out = self.model.function(theta=th, dtheta=dth, ddtheta=ddth, q=q, dq=dq, omega_n=wn,
                                  zeta=ca.repmat(flier.damping_ratio, n, 1))
        if n:
            ocp.set_der(q, dq)
            ocp.set_der(dq, out["ddq"])  # Eq. 5.1
        P = out["p_total"]  # Eq. 5.6: aerodynamic + inertial + damping power of one wing
        f_up = ca.dot(out["force_inertial"], ca.DM(UP_INERTIAL))
        ocp.output("power", P, unit="W")
        # the rigid wing on the same kinematics (Λ's reference)
        if n:
            rigid = WingModel(self.model.wing.rigid(), ins.coefficients, added_mass=s.added_mass)
            e = ca.SX(0, 1)
            P_rigid = rigid.function(theta=th, dtheta=dth, ddtheta=ddth, q=e, dq=e, omega_n=e, zeta=e)["p_total"]
        else:
            P_rigid = P
        ocp.output("power_rigid", P_rigid, unit="W")
        ocp.output("vertical_force", f_up, unit="N")
        ocp.output("power_aero", out["p_aero"], unit="W")
        return Loads(P, f_up, flier.mass)

    # -- parameters, starts, solves ------------------------------------------------------------
    def start(self, *, roll_amplitude=None, pitch_amplitude=None, pitch_phase=None, deviation_amplitude=None,
              deviation_phase=None, natural_frequency=None, parameters: dict | None = None,
              periodic_states: bool = True) -> np.ndarray:
        """A start from harmonic kinematics (rad) and ω₁ (rad/s), as an opaque NLP vector for :meth:`solve`.

        A value left None takes :attr:`start_kinematics` (Table 4.1's kinematics, ω₁ = 2π·100 Hz). Modal
        states come from the periodic steady state of these kinematics (the collocation equations
        solved for the states, :meth:`flapopt.ocp.Collocation.consistent_states`; the free family: CVODES)
        or start at zero (``periodic_states=False``).
        """
        v = self._start_values(roll_amplitude=roll_amplitude, pitch_amplitude=pitch_amplitude,
                               pitch_phase=pitch_phase, deviation_amplitude=deviation_amplitude,
                               deviation_phase=deviation_phase, natural_frequency=natural_frequency)
        pars = self.parameters(**(parameters or {}))
        guess = self.family.guess(v, pars["frequency_hz"])
        if "natural_frequency" in self.variable_names:
            guess["natural_frequency"] = v["natural_frequency"]
        free = self.spec.family == "free"
        if free and self.n_modes and periodic_states:
            kin = harmonic_kinematics(v, pars["frequency_hz"])
            guess.update(self._modal_guess(kin, v["natural_frequency"], pars["damping_ratio"]))
        return self._start_vector(guess, pars, consistent=periodic_states and not free and bool(self.n_modes))

    def _modal_guess(self, kin: Kinematics, omega1: float, zeta: float) -> dict:
        """Modal states of the free family's start: the CVODES periodic steady state of ``kin``."""
        from flapopt.analysis.simulate import integrate, periodic_steady_state

        n = self.n_modes
        w0, _ = self.model.modal_parameters()
        wn = omega1 * w0 / w0[0] if self.spec.optimise_natural_frequency else w0
        try:
            per = periodic_steady_state(self.model, kin, omega_n=wn, zeta=zeta)
        except NoPeriodicSolution:
            return {}

        def x_of_t(tt):
            order = np.argsort(tt)
            xs = np.empty((len(tt), 2 * n))
            xs[order] = integrate(self.model, kin, per.x0, np.r_[0.0, np.asarray(tt)[order]], omega_n=wn,
                                  zeta=zeta)[1:]
            return xs

        return {"q": lambda tt: x_of_t(tt)[:, :n], "dq": lambda tt: x_of_t(tt)[:, n:]}

    def solve(self, start=None, *, natural_frequency: float | None = None, fix: dict | None = None,
              **options) -> Solution:
        """One solve (:meth:`HoverSkeleton.solve <flapopt.design.skeleton.HoverSkeleton.solve>`, whose
        options it takes), the time-domain re-check included unless ``recheck=False``.

        Parameters
        ----------
        natural_frequency : float, optional
            Fix ω₁ (rad/s) for this solve; it must lie within the spec's bounds.
        """
        if natural_frequency is not None:
            if "natural_frequency" not in self.variable_names:
                raise InputError("natural_frequency can only be fixed for an elastic wing with ω₁ optimised")
            dcl = self.ocp.declared("natural_frequency")
            if not (math.isfinite(natural_frequency) and dcl.lower[0] <= natural_frequency <= dcl.upper[0]):
                raise InputError(f"natural_frequency must lie in the spec's bounds "
                                 f"{tuple(b / 2 / math.pi for b in (dcl.lower[0], dcl.upper[0]))} Hz, got "
                                 f"{natural_frequency / 2 / math.pi!r} Hz")
            fix = {**(fix or {}), "natural_frequency": natural_frequency}
        return super().solve(start, fix=fix, **options)

    def nlp_summary(self, sol: Solution) -> dict:
        out = super().nlp_summary(sol)
        if "natural_frequency" in sol.variables:
            out["natural_frequency_hz"] = sol.variables["natural_frequency"] / 2 / math.pi
        return out

    # -- reading a solution --------------------------------------------------------------------
    def wing_at(self, sol):
        """The wing with a solution's ω₁ (all modes scaled with it, ω ∝ √E) and damping ratio
        (anything with ``variables`` and ``parameters``)."""
        wing = self.model.wing
        if not self.n_modes:
            return wing
        w0, _ = self.model.modal_parameters()
        w1 = sol.variables.get("natural_frequency", w0[0])
        modes = wing.modes.with_natural_frequency(w1 * w0 / w0[0]).with_damping_ratio(sol.parameters["damping_ratio"])
        return wing.with_modes(modes)

    def compliance_ratio_nlp(self, sol: Solution) -> float:
        """Λ = P_RMS,rigid / P_RMS (Eq. 5.6 measure) by the NLP's quadrature, same kinematics."""
        return self.power_rms_nlp(sol, "power_rigid") / self.power_rms_nlp(sol)

    def recheck(self, sol: Solution, *, n_times: int = 1000) -> dict:
        """Re-evaluate the solution in the time domain and record ``checks["time_domain"]`` on it.

        The optimal kinematics and ω₁ are re-simulated by :func:`flapopt.analysis.wingbeat.evaluate_wingbeat`
        (CVODES periodic steady state, ``n_times`` samples), independently of the collocation; lift
        and P_RMS must agree with the NLP's to ``spec.recheck_rtol`` (relative). Free family: the
        check is the NLP's own lift residual (no closed-form kinematics to re-simulate).
        """
        from flapopt.analysis.wingbeat import evaluate_wingbeat

        tol = self.spec.recheck_rtol
        p_nlp = self.power_rms_nlp(sol)
        if self.spec.family == "free":
            lw = self.lift_to_weight_nlp(sol)
            sol.add_check("time_domain", abs(lw - 1) <= tol, rtol=tol, lift_to_weight_nlp=lw, power_rms_nlp_W=p_nlp,
                          note="free family: NLP quadrature only")
            return {}
        kin = self.kinematics_of(sol)
        wb = evaluate_wingbeat(self.wing_at(sol), kin, self.insect.coefficients,
                               body_mass=sol.parameters["body_mass"], n_times=n_times,
                               added_mass=self.spec.added_mass)
        s = wb.summary
        d_lift = abs(s["lift_to_weight"] - 1.0)
        d_pow = abs(s["power_rms_W"] / p_nlp - 1.0) if p_nlp > 0 else math.inf
        sol.add_check("time_domain", d_lift <= tol and d_pow <= tol, rtol=tol,
                      lift_to_weight=s["lift_to_weight"], power_rms_W=s["power_rms_W"], power_rms_nlp_W=p_nlp,
                      floquet_max_abs_time_domain=s.get("floquet_max_abs", 0.0))
        return s


# --------------------------------------------------------------------------------------
# Summaries
# --------------------------------------------------------------------------------------


def canonical_harmonic(P: dict) -> dict:
    """Equivalent harmonic parameters with α₀, β₀, γ₀ ≥ 0 and phases in [0, 2π).

    α₀ < 0 is a half-period time shift (all other phases − π); β₀ < 0 or γ₀ < 0 is a phase + π.
    """
    P = dict(P)
    if "roll_amplitude" not in P:
        return P
    if P["roll_amplitude"] < 0:
        P["roll_amplitude"] = -P["roll_amplitude"]
        P["pitch_phase"] -= math.pi
        P["deviation_phase"] -= math.pi
    for amp, ph in (("pitch_amplitude", "pitch_phase"), ("deviation_amplitude", "deviation_phase")):
        if P[amp] < 0:
            P[amp] = -P[amp]
            P[ph] += math.pi
        P[ph] = P[ph] % (2 * math.pi)
    if abs(P["deviation_amplitude"]) < 1e-6:  # the phase of a vanishing deviation is meaningless
        P["deviation_phase"] = 0.0
    return P


def _collocation_numbers(problem: HoverProblem, sol: Solution, n_times: int) -> dict:
    """The summary's numbers from the collocated trajectory itself (the free family: no closed-form
    kinematics to re-simulate); :meth:`HoverProblem.recheck` records its lift check on ``sol``."""
    problem.recheck(sol, n_times=n_times)
    if not np.all(np.isfinite(sol.w)):
        nan = float("nan")
        return dict.fromkeys(("power_rms_W", "power_rms_rigid_W", "compliance_ratio", "peak_power_per_mass_W_per_kg",
                              "mean_positive_power_W", "lift_to_weight"), nan)
    times = np.linspace(0.0, sol.T, n_times, endpoint=False)
    p = np.asarray(sol.sample("power", times)[1], float).ravel()
    p_rigid = np.asarray(sol.sample("power_rigid", times)[1], float).ravel()
    body_mass = sol.parameters["body_mass"]
    return {"power_rms_W": pw.rms(p), "power_rms_rigid_W": pw.rms(p_rigid),
            "compliance_ratio": pw.compliance_ratio(pw.rms(p_rigid), pw.rms(p)),
            "peak_power_per_mass_W_per_kg": pw.per_body_mass(pw.peak(p), body_mass),
            "mean_positive_power_W": pw.mean_positive(-p),
            "lift_to_weight": problem.lift_to_weight_nlp(sol),
            "source": "collocation (free family: no time-domain re-simulation)"}


def summarise(problem: HoverProblem, sol: Solution, *, n_times: int = 1000) -> dict:
    """The seed's numbers at an optimum, re-evaluated independently in the time domain.

    Runs :meth:`HoverProblem.recheck` (CVODES, ``n_times`` samples) so power, Λ, lift and the
    Floquet multipliers do not come from the NLP's own quadrature; the verdicts (``success``,
    ``stable``, ``active_bounds``, ``warnings``) come with them. Harmonic/Fourier families; the free
    family (angles as controls, no closed form to re-simulate) reports the collocated trajectory's own
    numbers, sampled at ``n_times`` points, and says so in ``numbers_from``.
    """
    s = problem.recheck(sol, n_times=n_times) if problem.spec.family != "free" else _collocation_numbers(
        problem, sol, n_times)
    harmonic = problem.spec.family == "harmonic"
    P = canonical_harmonic(sol.variables) if harmonic else dict(sol.variables)
    out = {
        "status": sol.status,
        "success": sol.success,
        "stable": sol.stable,
        "objective": sol.objective,
        "power_rms_W": s["power_rms_W"],
        "power_rms_rigid_W": s["power_rms_rigid_W"],
        "compliance_ratio": s["compliance_ratio"],
        "peak_power_per_mass_W_per_kg": s["peak_power_per_mass_W_per_kg"],
        "mean_positive_power_W": s["mean_positive_power_W"],
        "lift_to_weight": s["lift_to_weight"],
        "lift_constraint_residual": sol.max_constraint_violation,
        "floquet_max_abs": s.get("floquet_max_abs", 0.0),
        "floquet_max_abs_collocation": sol.floquet_max_abs,
        "power_rms_nlp_W": problem.power_rms_nlp(sol),
        "active_bounds": [f"{a['name']} ({a['side']})" for a in sol.active_bounds],
        "warnings": list(sol.warnings),
        "reasons": sol.reasons,
        "numbers_from": s.get("source", "time-domain re-simulation (CVODES)"),
    }
    if harmonic:
        out.update({
            "roll_amplitude_deg": math.degrees(P["roll_amplitude"]),
            "pitch_amplitude_deg": math.degrees(P["pitch_amplitude"]),
            "pitch_phase_rad": P["pitch_phase"],
            "deviation_amplitude_deg": math.degrees(P["deviation_amplitude"]),
            "deviation_phase_rad": P["deviation_phase"],
        })
    if problem.n_modes:
        out["natural_frequency_hz"] = P.get("natural_frequency", problem.model.modal_parameters()[0][0]) / 2 / math.pi
    return out
