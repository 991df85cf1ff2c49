"""Free hover trim: the periodic orbit of body + two wings over one wingbeat, at minimum power.

The body is free (:class:`flapopt.model.free_flight.FreeFlightModel`): its state is periodic — it
oscillates within the beat and returns, so the mean translation and rotation are zero::

    minimise   P_RMS² = (1/T) ∫ P(t)² dt            (P: one wing's power on the body, as the pinned problem)
    subject to the body + wing equations (weight in the body's dynamics), x(T) = x(0),
               r_N(t₀) = 0                            (the orbit's position: a neutral direction, pinned)
    over       harmonic kinematics + the mean stroke angle ᾱ (``roll_mean``), ω₁ (elastic wing)

**Where it plugs in.** :class:`FreeHoverProblem` is a :class:`~flapopt.design.skeleton.HoverSkeleton`
(the contract of ``docs/developer.md``, "Where a new problem class plugs in"): the flier and the
periodicity are the skeleton's; the kinematics family is the harmonic one plus ``roll_mean``
(:class:`HarmonicWithMeanStroke`); ``_declare_wing`` declares the body and the modes; ``_declare_lift``
is overridden to declare nothing (the weight enters the body's equations; a periodic vertical position
*is* lift = weight); ``_declare_limits`` pins the position. Why the mean stroke angle: the centre of
mass lies 0.25 R behind the pivot (seed §4.2.3), so a trim needs a mean pitch moment from the wings,
which the zero-mean harmonic family cannot make (its half-strokes are mirror images).

**Symmetric (left = right) kinematics.** By the mirror symmetry of the model (``docs/free_flight.md``)
a mirror-symmetric state stays mirror-symmetric, so the orbit lies in the longitudinal subspace and the
NLP carries only its states: x, z, (q₀, q₂), (u, w), ω_y and one wing's modes (the left wing's are equal).
The lateral states are exactly zero on the orbit — not an approximation. The full 13 + 4n state is
rebuilt for the stability analysis (:mod:`flapopt.analysis.free_flight_stability`).

**Quaternion norm.** With q̇ = ½ q ⊗ (0, ω) the norm is neutral and the periodic conditions would be
degenerate; the NLP uses the model's Baumgarte gain k = :data:`QUATERNION_GAIN_PER_HZ` × f, which makes
|q| = 1 the only periodic norm (on the orbit the gain term vanishes, so the orbit is the k = 0 orbit).
"""

from __future__ import annotations

import dataclasses
import math

import casadi as ca
import numpy as np

from flapopt.design.declarations import declare_modes
from flapopt.design.hover import HoverProblem, HoverSpec
from flapopt.design.skeleton import (
    ANGLES,
    HarmonicKinematics,
    HoverSkeleton,
    Loads,
    harmonic_kinematics,
)
from flapopt.errors import InputError
from flapopt.model.body import Body, body_of
from flapopt.model.constants import G
from flapopt.model.free_flight import FreeFlightModel
from flapopt.model.kinematics import Harmonic, Kinematics
from flapopt.model.presets import Insect
from flapopt.ocp import OCP, Solution

QUATERNION_GAIN_PER_HZ = 1.0
"""Baumgarte gain of the NLP's quaternion, per Hz of wingbeat: k = f (1/s), norm multiplier e^{−2kT} = e^{−2}."""
LONGITUDINAL = {"position": (0, 2), "quaternion": (3, 5), "velocity": (7, 9), "pitch_rate": (11,)}
"""Indices of the longitudinal states in the full 13 + 4n state of :class:`FreeFlightModel`."""
ROLL_MEAN_BOUND = math.pi / 3


class HarmonicWithMeanStroke(HarmonicKinematics):
    """The seed's harmonic family plus a mean stroke (roll) angle ᾱ: α = ᾱ + α₀ sin ωt (rad).

    Positive ᾱ turns the wing about the stroke-plane normal toward −Z (forward, X_B): it moves the
    centre of lift ahead of the pivot.
    """

    name = "harmonic+mean"

    def declare(self, ocp: OCP, f):
        th = self.declare_variables(ocp)
        mean = ocp.variable("roll_mean", unit="rad", bounds=(-ROLL_MEAN_BOUND, ROLL_MEAN_BOUND), guess=0.0)
        parts = [Harmonic(th.get(f"{ang}_amplitude", 0.0), th.get(f"{ang}_phase", 0.0), f,
                          mean if ang == "roll" else 0.0) for ang in ANGLES]
        return Kinematics(*parts, 1.0).symbolic(ocp.t)

    def declare_variables(self, ocp: OCP) -> dict:
        """The harmonic variables (name -> symbol)."""
        return {v.name: ocp.variable(v.name, unit="rad", bounds=self._bounds(v), guess=v.guess) for v in self.variables}

    def guess(self, start: dict, frequency_hz: float) -> dict:
        return {**super().guess(start, frequency_hz), "roll_mean": start.get("roll_mean", 0.0)}

    def read(self, values, frequency_hz: float) -> Kinematics:
        base = harmonic_kinematics(values, frequency_hz)
        roll = dataclasses.replace(base.roll, offset=values.get("roll_mean", 0.0))
        return dataclasses.replace(base, roll=roll)


@dataclasses.dataclass(frozen=True)
class FreeHoverSpec(HoverSpec):
    """:class:`~flapopt.design.hover.HoverSpec` plus the body options.

    Attributes
    ----------
    quadrature_order : int
        Gauss–Legendre strips of the aerodynamics (:class:`~flapopt.model.strip_aero.StripAero`).
    roll_mean_guess : float
        Start of the mean stroke angle (rad).
    """

    quadrature_order: int = 12
    roll_mean_guess: float = 0.0


class FreeHoverProblem(HoverSkeleton):
    """Free-body hover at minimum power (module docstring); built once, solved many times.

    Parameters
    ----------
    insect : Insect, optional
        Default: the Table 5.1 hawkmoth (as :class:`~flapopt.design.hover.HoverProblem`).
    spec : FreeHoverSpec
    body : Body, optional
        Default :func:`flapopt.model.body.body_of` of the insect.
    weight : float, optional
        The weight the orbit carries (N); default the flier's: insect.body_mass × g. Gravity in the model
        is weight / (m_b + 2 m_w), so a heavier body (the pinned limit) can carry the same weight.
    intervals, degree, ipopt_options, kernels, compiled
        As :class:`~flapopt.design.hover.HoverProblem`.

    Attributes
    ----------
    model : FreeFlightModel
        With the Baumgarte gain of the NLP.
    """

    name = "free_hover"

    def __init__(self, insect: Insect | None = None, spec: FreeHoverSpec | None = None, *, body: Body | None = None,
                 weight: float | None = None, intervals: int = 40, degree: int = 3, ipopt_options: dict | None = None,
                 kernels: str | None = None, compiled: bool | None = None):
        spec = spec or FreeHoverSpec()
        if not isinstance(spec, FreeHoverSpec):
            raise InputError(f"spec must be a FreeHoverSpec, got {type(spec).__name__}")
        if spec.family != "harmonic":
            raise InputError("FreeHoverProblem takes the harmonic family (plus the mean stroke angle) only")
        wing = self._setup_insect(insect, spec)
        self.body = body if body is not None else body_of(self.insect)
        if not isinstance(self.body, Body):
            raise InputError(f"body must be a flapopt.model.body.Body, got {type(self.body).__name__}")
        if not self.body.is_symmetric:
            raise InputError("the symmetric free hover needs a mirror-symmetric body (Body.is_symmetric)")
        self.weight = self.insect.body_mass * G if weight is None else float(weight)
        if not (math.isfinite(self.weight) and self.weight > 0):
            raise InputError(f"weight must be finite and > 0 N, got {weight!r}")
        self.gravity = self.weight / (self.body.mass + 2.0 * wing.mass.mass)  # FreeFlightModel.total_mass
        self.model = FreeFlightModel(wing, self.body, self.insect.coefficients, gravity=self.gravity,
                                     order=spec.quadrature_order, added_mass=spec.added_mass,
                                     quaternion_gain=QUATERNION_GAIN_PER_HZ * self.insect.frequency)
        self.n_modes = self.model.n_modes
        self.smoothing_W = spec.smoothing_W
        self.family = HarmonicWithMeanStroke(spec.amplitude_bound, spec.deviation_bound)
        self.start_kinematics = {**self.start_kinematics, "roll_mean": spec.roll_mean_guess}
        self.body_scales = self._body_scales()
        self._build(intervals, degree, ipopt_options=ipopt_options, kernels=kernels, compiled=compiled)

    @property
    def objective_weights(self) -> dict:
        return self.spec.weights

    def _body_scales(self) -> dict:
        """Typical magnitudes of the body's oscillation (SI): velocity ~ a/ω, pitch rate ~ (W R / J)/ω."""
        om = 2 * math.pi * self.insect.frequency
        m = self.model.total_mass
        b, md = self.body, self.model.mass_data
        J = b.inertia_body[1, 1] + b.mass * float(b.com_body @ b.com_body) + 2 * md.inertia[0]
        v = self.weight / m / om
        w = self.weight * self.insect.wing.planform.span / J / om
        return {"position": v / om, "velocity": v, "pitch_rate": w}

    # -- the body and the wings ------------------------------------------------------------------------
    def full_state(self, long, q, dq):
        """The full 13 + 4n state from the longitudinal one (lateral states 0, left modes = right)."""
        z = ca.SX(0)
        return ca.vertcat(long[0], z, long[1], long[2], z, long[3], z, long[4], z, long[5], z, long[6], z,
                          q, dq, q, dq)

    def _declare_wing(self, ocp: OCP, flier, angles) -> Loads:
        s, sc = self.spec, self.body_scales
        th, dth, ddth = angles
        wn, q, dq = declare_modes(ocp, self.model, s, self.scales)
        pos = ocp.state("position", 2, unit="m", scale=sc["position"], description="(x_N, z_N) of the pivot O")
        quat = ocp.state("attitude", 2, unit="", bounds=(-1.5, 1.5), guess=[1.0, 0.0],
                         description="(q0, q2) of the quaternion (pitch about Y_B)")
        vel = ocp.state("velocity", 2, unit="m/s", scale=sc["velocity"], description="(u, w) of O, body axes")
        rate = ocp.state("pitch_rate", 1, unit="rad/s", scale=sc["pitch_rate"], description="omega_y, body axes")
        long = ca.vertcat(pos, quat, vel, rate)
        x = self.full_state(long, q, dq)
        zeta = ca.repmat(flier.damping_ratio, self.n_modes, 1)
        out = self.model.function(x=x, theta_right=th, dtheta_right=dth, ddtheta_right=ddth, theta_left=th,
                                  dtheta_left=dth, ddtheta_left=ddth, omega_n=wn, zeta=zeta)
        xd = out["xdot"]
        ocp.set_der(pos, ca.vertcat(xd[0], xd[2]))
        ocp.set_der(quat, ca.vertcat(xd[3], xd[5]))
        ocp.set_der(vel, ca.vertcat(xd[7], xd[9]))
        ocp.set_der(rate, xd[11])
        n = self.n_modes
        if n:
            sl = self.model.slices
            ocp.set_der(q, xd[sl["q_right"]])
            ocp.set_der(dq, xd[sl["dq_right"]])
        P = -out["p_drive_right"]  # one wing's power on the body (the pinned problem's sign, Eq. 5.4)
        ocp.output("power", P, unit="W")
        ocp.output("power_aero", out["p_aero_right"], unit="W")
        ocp.output("lateral_force", out["force_body"][1], unit="N")
        ocp.output("roll_yaw_moment", ca.vertcat(out["moment_body"][0], out["moment_body"][2]), unit="N·m")
        ocp.output("quaternion_norm", ca.sumsqr(quat), unit="")
        self._position = pos
        return Loads(P, -out["force_aero_body"][2], flier.mass)

    def _declare_lift(self, ocp: OCP, loads: Loads) -> None:
        """Nothing: the weight is in the body's equations; periodic z_N is lift = weight on average."""

    def _declare_limits(self, ocp: OCP, loads: Loads) -> None:
        ocp.subject_to(ocp.at_t0(self._position) == 0, name="position(t0) = 0")

    # -- starts, solves ---------------------------------------------------------------------------------
    def start(self, *, roll_amplitude=None, pitch_amplitude=None, pitch_phase=None, deviation_amplitude=None,
              deviation_phase=None, roll_mean=None, natural_frequency=None, parameters: dict | None = None,
              pinned: Solution | None = None, pinned_problem: HoverProblem | None = None) -> np.ndarray:
        """A start vector: harmonic kinematics (rad), ᾱ, ω₁ (rad/s); body at rest, level, modes at zero.

        ``pinned`` (a solution of ``pinned_problem``, a :class:`HoverProblem` on the same wing) gives the
        kinematics, ω₁ and the modal trajectory — the pinned-body optimum as the start.
        """
        given = {"roll_amplitude": roll_amplitude, "pitch_amplitude": pitch_amplitude, "pitch_phase": pitch_phase,
                 "deviation_amplitude": deviation_amplitude, "deviation_phase": deviation_phase,
                 "roll_mean": roll_mean, "natural_frequency": natural_frequency}
        guess = {}
        if pinned is not None:
            for k in ("roll_amplitude", "pitch_amplitude", "pitch_phase", "deviation_amplitude", "deviation_phase",
                      "natural_frequency"):
                if given[k] is None and k in pinned.variables:
                    given[k] = pinned.variables[k]
            if self.n_modes and pinned_problem is not None:
                guess["q"] = lambda tt: np.asarray(pinned.sample("q", tt)[1], float)
                guess["dq"] = lambda tt: np.asarray(pinned.sample("dq", tt)[1], float)
        v = self._start_values(**given)
        pars = self.parameters(**(parameters or {}))
        guess.update(self.family.guess(v, pars["frequency_hz"]))
        if "natural_frequency" in self.variable_names:
            guess["natural_frequency"] = v["natural_frequency"]
        guess["attitude"] = [1.0, 0.0]
        return self._start_vector(guess, pars, consistent=False)

    def recheck(self, sol: Solution, **options) -> dict:
        """The time-domain re-check of :func:`flapopt.analysis.free_flight_stability.time_domain_recheck`
        (CVODES from the collocated x(t₀), one wingbeat, tolerance ``spec.recheck_rtol`` unless ``rtol`` is given),
        recorded as ``checks["time_domain"]``."""
        from flapopt.analysis.free_flight_stability import time_domain_recheck

        options.setdefault("rtol", self.spec.recheck_rtol)
        r = time_domain_recheck(self, sol, **options)
        sol.add_check("time_domain", r["passed"], **{k: v for k, v in r.items() if k != "passed"})
        return r

    # -- reading a solution -----------------------------------------------------------------------------
    def wing_at(self, sol):
        """The wing with a solution's ω₁ (all modes scaled with it) and damping ratio."""
        return HoverProblem.wing_at(self, sol)

    def model_at(self, sol, *, quaternion_gain: float = 0.0) -> FreeFlightModel:
        """The free-flight model of a solution's wing (ω₁), with ``quaternion_gain`` (default 0: the physical
        equations, the norm neutral)."""
        s = self.spec
        return FreeFlightModel(self.wing_at(sol), self.body, self.insect.coefficients, gravity=self.gravity,
                               order=s.quadrature_order, added_mass=s.added_mass, quaternion_gain=quaternion_gain)

    def initial_state(self, sol: Solution) -> np.ndarray:
        """The full 13 + 4n state at the grid's start t₀ (s), from the collocation."""
        t0 = self.nlp.grid_offset * sol.T / self.nlp.N
        return self.state_at(sol, np.array([t0]))[0]

    def state_at(self, sol: Solution, times) -> np.ndarray:
        """Full states (len(times), 13 + 4n) of the collocated orbit."""
        times = np.atleast_1d(np.asarray(times, float))
        parts = {nm: np.asarray(sol.sample(nm, times)[1], float).reshape(len(times), -1)
                 for nm in ("position", "attitude", "velocity", "pitch_rate")}
        n = self.n_modes
        out = np.zeros((len(times), self.model.nx))
        out[:, [0, 2]] = parts["position"]
        out[:, [3, 5]] = parts["attitude"]
        out[:, [7, 9]] = parts["velocity"]
        out[:, 11] = parts["pitch_rate"][:, 0]
        if n:
            sl = self.model.slices
            qv = np.asarray(sol.sample("q", times)[1], float).reshape(len(times), n)
            dqv = np.asarray(sol.sample("dq", times)[1], float).reshape(len(times), n)
            for side in ("right", "left"):
                out[:, sl[f"q_{side}"]] = qv
                out[:, sl[f"dq_{side}"]] = dqv
        return out

    def body_pitch_deg(self, sol: Solution, n_times: int = 200) -> dict:
        """Mean, min and max body pitch (degrees, nose up > 0) over the orbit."""
        tt = np.linspace(0.0, sol.T, n_times, endpoint=False) + self.nlp.grid_offset * sol.T / self.nlp.N
        a = np.asarray(sol.sample("attitude", tt)[1], float).reshape(n_times, 2)
        pitch = np.degrees(2.0 * np.arctan2(a[:, 1], a[:, 0]))
        return {"mean": float(pitch.mean()), "min": float(pitch.min()), "max": float(pitch.max())}


def summarise(problem: FreeHoverProblem, sol: Solution) -> dict:
    """The trim's numbers: status, power, kinematics (degrees at this edge), body pitch and oscillation.

    ``valid_trim`` is converged ∧ the time-domain re-check passed; it does not ask for stability (an unstable
    orbit is a valid trim: :func:`flapopt.analysis.free_flight_stability.classification` says so).
    ``Solution.success`` keeps its meaning (it also asks for a stable orbit) and is False for an unstable trim.
    """
    P = dict(sol.variables)
    recheck = sol.checks.get("time_domain", {})
    out = {"status": sol.status, "converged": sol.converged, "objective": sol.objective,
           "valid_trim": bool(sol.converged and recheck.get("passed", False)),
           "power_rms_W": problem.power_rms_nlp(sol), "iterations": sol.iterations,
           "solve_s": sol.timings.get("solve_s"), "build_s": sol.timings.get("build_s"),
           "max_constraint_violation": sol.max_constraint_violation,
           "active_bounds": [f"{a['name']} ({a['side']})" for a in sol.active_bounds],
           "checks": sol.checks}
    for k in ("roll_amplitude", "pitch_amplitude", "deviation_amplitude", "roll_mean"):
        if k in P:
            out[f"{k}_deg"] = math.degrees(P[k])
    for k in ("pitch_phase", "deviation_phase"):
        if k in P:
            out[f"{k}_rad"] = P[k]
    if "natural_frequency" in P:
        out["natural_frequency_hz"] = P["natural_frequency"] / 2 / math.pi
    if sol.converged:
        out["body_pitch_deg"] = problem.body_pitch_deg(sol)
        tt = np.linspace(0.0, sol.T, 200, endpoint=False)
        pos = np.asarray(sol.sample("position", tt)[1], float).reshape(200, 2)
        out["position_excursion_m"] = (pos.max(axis=0) - pos.min(axis=0)).tolist()
        lat = np.abs(np.asarray(sol.sample("lateral_force", tt)[1], float)).max()
        out["max_lateral_force_N"] = float(lat)
    return out
