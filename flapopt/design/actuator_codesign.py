"""Actuator–wing co-design: roll driven by an actuator model, optimised with the drive, hinge and wing.

The seed treats the actuator as a periodic source and names the next step (§5.3: the actuator "has
some elasticity … the two systems shall behave as coupled oscillators"). Here roll is a state of the
articulated wing (:mod:`flapopt.model.hinge`), driven by an actuator (:mod:`flapopt.model.actuator`)
whose drive waveform is a K-harmonic voltage V(t) (first cosine pinned to zero: it fixes the time
origin); pitch is the passive hinge of :mod:`flapopt.design.passive_pitch`. Problem::

    minimise   the actuator's power measure (see ``objective``)
    subject to 2 ⟨F_up⟩ / (m g) = 1, the coupled equations periodic (roll, pitch, modes [, current])
               |V| ≤ V_max;  linear: |δ| = |α| / T ≤ δ_max;  DC: |i| ≤ i_max, RMS i ≤ i_cont
    over       the voltage harmonics, k_h, c_h, β_r, ω₁ and
               linear: actuator stiffness k_a (N/m), transmission T (rad/m);
               DC: parallel spring k_s (N·m/rad), and the gear ratio N only when the motor has a gear to
               choose (``DCMotor.gear_ratio_bounds``; else N = ``DCMotor.gear_ratio``, the hardware's)

``objective``: ``"drive_rms"`` — RMS of the actuator's drive power (linear: Θ V δ̇, the electrical power
net of the capacitive reactive term, i.e. *mechanical*; DC: the electrical power V i, copper loss
included); ``"electrical_mean"`` (DC) — the mean electrical power with a regenerative driver;
``"wing_rms"`` — RMS of the power the transmission delivers to the wing (the hover problems' measure).

**The linear design is not unique.** The roll axis sees the actuator only through (k_a, m_a, c_a) / T² and the
force Θ V / T; with c_a = 0 and m_a / T² a fraction of I_xx of order 1e-3, the power depends on k_a / T² (the
roll stiffness K, fixed by the power) and hardly on T: the optimum is a ridge k_a ∝ T² along which the stroke
falls as 1/T and the voltage rises as T, and the first solve stops wherever a bound (the stroke limit) catches
it. :func:`tie_break` makes the design unique by a second, lexicographic solve
(:class:`ActuatorTieBreakProblem`): least actuator utilisation u = max(δ_peak/δ_max, V_peak/V_max) over all the
co-design's variables with P_RMS ≤ (1 + :data:`TIE_BREAK_RTOL`) × the first solve's optimum. It fixes T (and so
k_a = K T²) where the stroke and voltage fractions are equal: the design furthest from both actuator limits.
:func:`ridge_hessian` measures the flat direction (the reduced Hessian in (log T, log k_a)).
"""

from __future__ import annotations

import dataclasses
import math

import casadi as ca
import numpy as np

from flapopt.design.passive_pitch import ArticulatedHover, PassivePitchProblem, PassivePitchSpec
from flapopt.design.skeleton import DEG
from flapopt.design.skeleton import OBJECTIVES as POWER_MEASURES
from flapopt.errors import ComputeError, InputError, check_choice
from flapopt.model.actuator import (
    DCMotor,
    LinearActuator,
    dc_motor_current_rate,
    dc_motor_joint,
    electrical_power,
    fourier_waveform,
    gear_loss,
    linear_actuator_joint,
)
from flapopt.model.presets import Insect
from flapopt.ocp import OCP, Solution

KINDS = ("linear", "dc")
MEASURES = {"drive_rms": ("drive", "rms"), "electrical_mean": ("drive", "mean"), "wing_rms": ("wing", "rms")}
"""The actuator's objectives: (which power, its measure in the registry :data:`flapopt.design.skeleton.OBJECTIVES`)."""
OBJECTIVES = tuple(MEASURES)
TIE_BREAK_RTOL = 1e-4
"""Power window of the tie-break: P_RMS ≤ (1 + this) × the co-design optimum. Ten times below the time-domain
re-check's tolerance (``recheck_rtol`` 1e-3), above the ridge's own spread being resolved by Ipopt (~1e-8)."""
BRANCH_BAND = 2.0
"""The tie-break and the ridge stay on the first stage's local optimum: ω₁ within [ω₁*/this, this × ω₁*]. The
linear co-design has a second local optimum 0.2 % cheaper, the stiff wing (ω₁ at its upper bound), that fails the
30-wingbeat re-simulation at N = 40 (docs/passive_pitch.md); a cold start of the second stage may fall into it."""
ROLL_SHARE = 0.05
"""Smallest share of roll (angle + rate) in a scaled eigenvector for the mode to count as a roll resonance."""


@dataclasses.dataclass(frozen=True)
class ActuatorSpec(PassivePitchSpec):
    """A :class:`PassivePitchSpec` (hinge, wing, bounds, rechecks) plus the actuator.

    Attributes
    ----------
    kind : {"linear", "dc"}
    linear : LinearActuator
    motor : DCMotor, required for ``kind="dc"`` (e.g. ``flapopt.stage.wing_drive.dc_motor_from_stage()``)
    harmonics : int
        K of the voltage waveform (1..10).
    objective : str or None
        None: ``"drive_rms"`` (linear), ``"electrical_mean"`` (DC).
    stability_margin : float or None
        As :class:`PassivePitchSpec`, but None by default: the co-design's Floquet stability is a verdict of
        the re-check, not a constraint.
    """

    kind: str = "linear"
    # stability is checked after the solve (the time-domain re-check), not constrained: with the Floquet rows
    # the DC co-design from the passive optimum ends in Ipopt's restoration phase (measured 2026-12-20)
    stability_margin: float | None = None
    linear: LinearActuator = LinearActuator()
    motor: DCMotor | None = None
    harmonics: int = 3
    objective: str | None = None

    def __post_init__(self):
        super().__post_init__()
        check_choice("kind", self.kind, KINDS)
        if self.roll_spring:
            raise InputError("roll_spring is for the prescribed-roll baseline: the actuator is the roll spring")
        if self.rest != "constant" or self.deviation:
            raise InputError("the actuator problems use a passive hinge with a constant rest angle and no deviation")
        if self.kind == "dc" and self.motor is None:
            raise InputError("kind='dc' needs motor= (e.g. flapopt.stage.wing_drive.dc_motor_from_stage())")
        if isinstance(self.harmonics, bool) or int(self.harmonics) != self.harmonics or not 1 <= self.harmonics <= 10:
            raise InputError(f"harmonics must be an integer in 1..10, got {self.harmonics!r}")
        if self.objective is not None:
            check_choice("objective", self.objective, OBJECTIVES)
            if self.objective == "electrical_mean" and self.kind != "dc":
                raise InputError("objective 'electrical_mean' needs kind='dc' (the linear actuator has no loss model)")

    @property
    def measure(self) -> str:
        return self.objective or ("drive_rms" if self.kind == "linear" else "electrical_mean")


class ActuatorCodesignProblem(ArticulatedHover):
    """Roll by an actuator, passive pitch, elastic wing: co-design (module docstring); built once, solved many.

    States: ``roll``, ``roll_rate``, ``pitch``, ``pitch_rate``, ``q``, ``dq`` (+ ``current`` for DC).
    """

    name = "actuator co-design hover"
    free = ("roll", "pitch")
    integral_names = {"mean": "electrical_energy"}
    summary_units = {"actuator_stiffness": ("actuator_stiffness_N_per_m", 1.0),
                     "transmission": ("transmission_rad_per_m", 1.0), "gear_ratio": ("gear_ratio", 1.0),
                     "spring_stiffness": ("spring_stiffness_Nm_per_rad", 1.0)}

    def __init__(self, insect: Insect | None = None, spec: ActuatorSpec | None = None, **kw):
        super().__init__(insect, spec or ActuatorSpec(), **kw)

    # -- declaration ---------------------------------------------------------------------------
    def _angles(self, ocp: OCP, f):
        s = self.spec
        a = ocp.state("roll", unit="rad", bounds=(-s.amplitude_bound, s.amplitude_bound))
        da = ocp.state("roll_rate", unit="rad/s", scale=self.scales.rate)
        b = ocp.state("pitch", unit="rad", bounds=(-s.pitch_bound, s.pitch_bound))
        db = ocp.state("pitch_rate", unit="rad/s", scale=self.scales.rate)
        return ca.vertcat(a, b, 0), ca.vertcat(da, db, 0), ca.DM.zeros(3)

    def _voltage(self, ocp: OCP, f, v_max):
        cos, sin = [0.0], []
        for k in range(1, self.spec.harmonics + 1):
            if k > 1:
                cos.append(ocp.variable(f"voltage_cos{k}", unit="V", bounds=(-v_max, v_max), scale=0.1 * v_max))
            sin.append(ocp.variable(f"voltage_sin{k}", unit="V", bounds=(-v_max, v_max), scale=0.1 * v_max))
        V = fourier_waveform(ocp.t, f, cos, sin)
        ocp.subject_to(V, bounds=(-v_max, v_max), name="|V| <= V_max")
        ocp.output("voltage", V, unit="V")
        return V

    def _joints(self, ocp: OCP, th, dth, f):
        s = self.spec
        hinge = PassivePitchProblem._joints(self, ocp, th, dth, f)  # the pitch hinge, as declared there
        alpha, rate = th[0], dth[0]
        if s.kind == "linear":
            act = s.linear
            V = self._voltage(ocp, f, act.voltage_max)
            sc = self.scales  # per flier (flapopt.design.scales); the hawkmoth's are 1e3 N/m and 3e3 rad/m
            k = ocp.variable("actuator_stiffness", unit="N/m", bounds=act.stiffness_bounds,
                             scale=sc.actuator_stiffness, guess=5.0 * sc.actuator_stiffness)
            T = ocp.variable("transmission", unit="rad/m", bounds=act.transmission_bounds, scale=sc.transmission,
                             guess=sc.transmission)
            el = linear_actuator_joint(k, act.mass, act.damping, T, act.force_per_volt * V)
            ocp.subject_to(alpha - T * act.stroke_max <= 0, name="stroke <= max")
            ocp.subject_to(-alpha - T * act.stroke_max <= 0, name="-stroke <= max")
            ocp.output("stroke", alpha / T, unit="m")
            self._drive = el["torque"] * rate  # Θ V δ̇
        else:
            m = s.motor
            V = self._voltage(ocp, f, m.voltage_max)
            if m.gear_ratio_bounds is None:  # the hardware's ratio: no gear to design
                N = ocp.parameter("gear_ratio", value=m.gear_ratio, bounds=(1e-6, 1e6))
            else:
                N = ocp.variable("gear_ratio", bounds=m.gear_ratio_bounds, guess=m.gear_ratio)
            ks = ocp.variable("spring_stiffness", unit="N·m/rad", bounds=m.spring_bounds,
                              scale=self.scales.spring_stiffness, guess=self.scales.spring_stiffness)
            i = ocp.state("current", unit="A", bounds=(-m.current_max, m.current_max))
            el = dc_motor_joint(m, N, i, ks, roll_rate=rate)
            ocp.output("gear_loss", gear_loss(m, N * m.torque_constant * i * rate), unit="W")
            self._current_rate = dc_motor_current_rate(m, V, i, rate, N)
            self._drive = electrical_power(V, i)
            ms = ocp.integral(i * i, name="current_squared", unit="A²·s", scale=1.0 / self.insect.frequency)
            ocp.subject_to(ms / ocp.T <= m.current_continuous**2, name="RMS current <= continuous")
        self._V, self._el = V, el
        z = ca.SX(0)
        return {**hinge, "joint_inertia": ca.vertcat(el["inertia"], z, z),
                "joint_stiffness": ca.vertcat(el["stiffness"], hinge["joint_stiffness"][1], z),
                "joint_damping": ca.vertcat(el["damping"], hinge["joint_damping"][1], z),
                "joint_torque": ca.vertcat(el["torque"], z, z)}

    def _extra_dynamics(self, ocp: OCP, out):
        if self.spec.kind == "dc":
            self._der(ocp, "current", self._current_rate)
        el, a = self._el, ocp.declared("roll").symbol
        da, dda = ocp.declared("roll_rate").symbol, out["accelerations"][0]
        tau_wing = el["torque"] - el["inertia"] * dda - el["stiffness"] * a - el["damping"] * da
        self._wing = tau_wing * da
        ocp.output("actuator_power", self._drive, unit="W")
        ocp.output("wing_power", self._wing, unit="W")

    def power_expression(self, out):
        """The minimised power (its RMS is reported as ``power_rms_W``): the actuator's drive power, or the wing's."""
        return self._wing if MEASURES[self.spec.measure][0] == "wing" else self._drive

    @property
    def objective_weights(self) -> dict:
        return {MEASURES[self.spec.measure][1]: 1.0}

    # -- reading ---------------------------------------------------------------------------------
    def nlp_summary(self, sol: Solution) -> dict:
        out = super().nlp_summary(sol)
        t = np.arange(256) * sol.T / 256 + sol.value(self.ocp.at_t0(self.ocp.t))
        for name, key in (("voltage", "voltage_max_V"), ("roll", "roll_max_deg")):
            _, v = sol.sample(name, t)
            out[key] = float(np.max(np.abs(v))) * (1 / DEG if name == "roll" else 1.0)
        _, a = sol.sample("roll", t)
        w = 2 * math.pi / sol.T
        c1, s1 = 2 * np.mean(a * np.cos(w * t)), 2 * np.mean(a * np.sin(w * t))
        out["roll_amplitude_deg"] = math.degrees(math.hypot(c1, s1))
        # pitch phase relative to roll (the emerging pitch, comparable with the prescribed-roll problems)
        out["pitch_phase_rad"] = (out["pitch_phase_rad"] - math.atan2(c1, s1)) % (2 * math.pi)
        for name, key in (("actuator_power", "actuator_power"), ("wing_power", "wing_power")):
            _, p = sol.sample(name, t)
            out[f"{key}_rms_W"] = float(np.sqrt(np.mean(p**2)))
            out[f"{key}_mean_W"] = float(np.mean(p))
        P = sol.variables
        I_roll = self.model.inertia[0]
        if self.spec.kind == "linear":
            out["stroke_max_m"] = float(np.max(np.abs(sol.sample("stroke", t)[1])))
            K, J = P["actuator_stiffness"] / P["transmission"] ** 2, self.spec.linear.mass / P["transmission"] ** 2
        else:
            m = self.spec.motor
            _, i = sol.sample("current", t)
            out["current_rms_A"], out["current_max_A"] = float(np.sqrt(np.mean(i**2))), float(np.max(np.abs(i)))
            out["copper_loss_mean_W"] = float(m.resistance * np.mean(i**2))
            _, loss = sol.sample("gear_loss", t)
            out["gear_loss_mean_W"], out["gear_loss_min_W"] = float(np.mean(loss)), float(np.min(loss))
            out["electrical_power_mean_W"] = out["actuator_power_mean_W"]
            N = P["gear_ratio"] if "gear_ratio" in P else sol.parameters["gear_ratio"]
            K, J = P["spring_stiffness"], (m.rotor_inertia + m.gear_inertia) * N**2
        out["roll_natural_frequency_hz"] = math.sqrt(K / (I_roll + J)) / 2 / math.pi
        out.update(self.coupled_resonance(sol))
        return out

    def coupled_resonance(self, sol: Solution, n_times: int = 128) -> dict:
        """Natural frequencies of the coupled system linearised on the orbit (:mod:`flapopt.analysis.resonance`).

        ``roll_natural_frequency_hz`` above is √(K / (I_xx + J)): the roll axis alone. The averaged Jacobian of
        the whole ODE (roll, pitch, modes, current; aerodynamic damping and added mass linearised on the orbit)
        couples it to the pitch rotation and the mode. Returns ``coupled_modes`` (each: natural and damped
        frequency in Hz, damping ratio, participation by state) and ``roll_natural_frequency_coupled_hz``: of the
        modes that move roll (:data:`ROLL_SHARE`), the one that moves the roll angle most (scaled states); None
        when roll has no oscillatory mode (e.g. the DC drive's back-EMF damps it through: an overdamped roll).
        """
        from flapopt.analysis.resonance import averaged_jacobian, oscillatory_modes

        f, _, names, scale = self.ode(sol)
        o = self.ocp
        t = float(sol.value(o.at_t0(o.t))) + np.arange(n_times) * sol.T / n_times
        X = np.concatenate([np.asarray(sol.sample(nm, t)[1], float).reshape(n_times, -1) for nm in names], axis=1)
        modes = oscillatory_modes(averaged_jacobian(f, t, X), names, scale)
        # a mode "of roll" moves roll measurably (angle + rate ≥ ROLL_SHARE of the scaled eigenvector)
        rolls = [m for m in modes if m["participation"].get("roll", 0.0) + m["participation"].get("roll_rate", 0.0)
                 >= ROLL_SHARE]
        roll = max(rolls, key=lambda m: m["participation"]["roll"], default=None)
        return {"coupled_modes": modes,
                "roll_natural_frequency_coupled_hz": roll["natural_frequency_hz"] if roll else None}

    # -- starts ------------------------------------------------------------------------------------
    def start_from(self, passive: Solution, passive_problem: PassivePitchProblem, *, transmission: float = 2666.0,
                   gear_ratio: float | None = None, stiffness: float | None = None, parameters: dict | None = None,
                   iterations: int = 10) -> np.ndarray:
        """A start from a passive-pitch optimum (prescribed harmonic roll): the actuator's stiffness (or
        spring) is fitted to cancel the roll torque's in-phase part, the drive that reproduces that roll
        is computed from the coupled equations and projected on the voltage harmonics (time origin
        shifted so that its first cosine vanishes), then the states are projected on the collocation.
        ``stiffness`` (k_a in N/m, or k_s in N·m/rad for DC) replaces the fitted value (e.g. one to be fixed)."""
        s = self.spec
        pars = self.parameters(**(parameters or passive.parameters))
        M = 256
        T = passive.T
        w = 2 * math.pi / T
        t = np.arange(M) * T / M
        a0 = passive.variables["roll_amplitude"]
        alpha, da, dda = a0 * np.sin(w * t), a0 * w * np.cos(w * t), -a0 * w * w * np.sin(w * t)
        _, tau = passive.sample("roll_torque", t)
        if s.kind == "linear":
            act = s.linear
            J, c = act.mass / transmission**2, act.damping / transmission**2
            K = max(-np.mean((tau + J * dda + c * da) * alpha) / np.mean(alpha**2), 0.0)
            k_a = float(np.clip(K * transmission**2 if stiffness is None else stiffness, *act.stiffness_bounds))
            K = k_a / transmission**2
            V = transmission * (tau + J * dda + K * alpha + c * da) / act.force_per_volt
            statics = {"actuator_stiffness": k_a, "transmission": transmission}
            current = None
        else:
            m = s.motor
            if gear_ratio is None or m.gear_ratio_bounds is None:  # a fixed ratio is the hardware's
                gear_ratio = m.gear_ratio
            J, c = (m.rotor_inertia + m.gear_inertia) * gear_ratio**2, m.viscous_friction * gear_ratio**2
            K = -np.mean((tau + J * dda + c * da) * alpha) / np.mean(alpha**2) if stiffness is None else stiffness
            K = float(np.clip(K, *m.spring_bounds))
            tau_g = tau + J * dda + K * alpha + c * da  # the torque the gear must deliver to the wing
            current = tau_g / (gear_ratio * m.torque_constant)
            for _ in range(20):  # the gear factor depends on the power direction: fixed point
                e = m.gear_efficiency ** np.tanh(gear_ratio * m.torque_constant * current * da / m.gear_smoothing)
                current = tau_g / (e * gear_ratio * m.torque_constant)
            di = _derivative(current, T)
            V = m.inductance * di + m.resistance * current + m.back_emf_constant * gear_ratio * da
            statics = {"spring_stiffness": K} | ({} if m.gear_ratio_bounds is None else {"gear_ratio": gear_ratio})
        Vh = np.fft.rfft(V) / M
        shift = np.angle(1j * Vh[1]) / w  # V₁ = A sin(ωt + φ), φ = ω·shift: the start runs shift later
        tt = np.arange(M) * T / M
        Vs = _interp(V, T, tt - shift)
        Vsh = np.fft.rfft(Vs) / M
        guess = dict(statics)
        for nm in ("hinge_stiffness", "hinge_damping", "rest_angle", "natural_frequency"):
            if nm in self.variable_names:
                guess[nm] = passive.variables[nm]
        for k in range(1, s.harmonics + 1):
            if k > 1:
                guess[f"voltage_cos{k}"] = float(2 * Vsh[k].real)
            guess[f"voltage_sin{k}"] = float(-2 * Vsh[k].imag)
        def shifted(name):
            return lambda tq: passive.sample(name, np.asarray(tq, float) - shift)[1]

        guess["roll"] = lambda tq: a0 * np.sin(w * (np.asarray(tq) - shift))
        guess["roll_rate"] = lambda tq: a0 * w * np.cos(w * (np.asarray(tq) - shift))
        for nm in ("pitch", "pitch_rate", "q", "dq"):
            if nm in self.ocp.names("state"):
                guess[nm] = shifted(nm)
        if current is not None:
            guess["current"] = lambda tq: _interp(current, T, np.asarray(tq) - shift)
        w0 = self.nlp.initial_guess(guess, pars)
        return self.nlp.consistent_states(w0, self.nlp.parameter_vector(pars), iterations=iterations)


class ActuatorTieBreakProblem(ActuatorCodesignProblem):
    """The linear co-design's second, lexicographic stage (:func:`tie_break`): least actuator utilisation. ::

        minimise   u
        subject to every constraint of ActuatorCodesignProblem,
                   |δ| ≤ u δ_max,  |V| ≤ u V_max        (u ≤ 1: inside the actuator's limits)
                   P_RMS ≤ power_budget                  (a parameter, W)
        over       the co-design's variables and u

    With the budget (1 + :data:`TIE_BREAK_RTOL`) × the first stage's optimum, this picks one point of the flat
    ridge k_a ∝ T²: stroke ∝ 1/T and voltage ∝ T along it, so the least u is where the two fractions are equal.
    """

    name = "actuator co-design tie-break"

    def __init__(self, insect: Insect | None = None, spec: ActuatorSpec | None = None, **kw):
        spec = spec or ActuatorSpec()
        if spec.kind != "linear" or spec.measure != "drive_rms":
            raise InputError("the tie-break is the linear actuator's, objective 'drive_rms'")
        super().__init__(insect, spec, **kw)

    def _joints(self, ocp: OCP, th, dth, f):
        out = super()._joints(ocp, th, dth, f)
        act = self.spec.linear
        u = ocp.variable("utilisation", bounds=(1e-6, 1.0), guess=0.5)
        T = ocp.declared("transmission").symbol
        for sign, tag in ((1, ""), (-1, "-")):
            ocp.subject_to(sign * th[0] - u * T * act.stroke_max <= 0, name=f"{tag}stroke <= u max")
            ocp.subject_to(sign * self._V - u * act.voltage_max <= 0, name=f"{tag}V <= u V_max")
        self._u = u
        return out

    def _declare_objective(self, ocp: OCP, loads):
        sc = self.power_scale
        ms = POWER_MEASURES["rms"].declare(ocp, loads.power, scale=sc, frequency=self.reference_frequency,
                                           smoothing=self.smoothing_W)  # P_RMS² / sc², as the first stage's
        budget = ocp.parameter("power_budget", value=sc, unit="W", bounds=(1e-12, 1e6))
        ocp.subject_to(ms - (budget / sc) ** 2 <= 0, name="P_RMS <= budget")
        ocp.minimize(self._u)

    def nlp_summary(self, sol: Solution) -> dict:
        out = super().nlp_summary(sol)
        out["utilisation"] = float(sol.variables["utilisation"])
        return out


def actuator_fractions(sol: Solution, actuator: LinearActuator) -> tuple[float, float]:
    """(δ_peak / δ_max, V_peak / V_max) of a converged linear co-design solution (its summary's peaks)."""
    return sol.summary["stroke_max_m"] / actuator.stroke_max, sol.summary["voltage_max_V"] / actuator.voltage_max


def ridge_start(problem: ActuatorCodesignProblem, sol: Solution, transmission: float,
                stiffness: float | None = None, **extra) -> np.ndarray:
    """A start of ``problem`` from ``sol`` moved along the ridge to T = ``transmission`` (rad/m): k_a × (T/T₀)²
    (or ``stiffness``, N/m), the voltage harmonics × T/T₀, everything else and the states as in ``sol``.

    On the ridge the roll sees the same stiffness K = k_a/T² and torque Θ V/T, so this is ``sol``'s orbit up to the
    reflected mass: a start next to the optimum at that T, where a warm start from ``sol`` itself (a large step in
    T) may wander to the other local optimum (the stiff wing, ω₁ at its bound). ``extra``: further variables.
    """
    r = transmission / float(sol.variables["transmission"])
    guess = {k: v * r if k.startswith("voltage_") else v for k, v in sol.variables.items()}
    guess["transmission"] = transmission
    guess["actuator_stiffness"] = float(sol.variables["actuator_stiffness"]) * r * r if stiffness is None else stiffness
    guess.update(extra)
    for nm in problem.ocp.names("state"):
        guess[nm] = lambda tq, nm=nm: sol.sample(nm, np.asarray(tq, float))[1]
    pars = problem.parameters(**{k: v for k, v in sol.parameters.items() if k in problem.ocp.names("parameter")})
    return problem.nlp.initial_guess(guess, pars)


def branch_bounds(ap: ActuatorCodesignProblem, sol: Solution, band: float = BRANCH_BAND) -> dict:
    """``bounds=`` that hold a solve on ``sol``'s local optimum: ω₁ within [ω₁/band, band ω₁] ∩ its design range."""
    lo, hi = (2 * math.pi * f for f in ap.spec.natural_frequency_bounds_hz)
    w = float(sol.variables["natural_frequency"])
    return {"natural_frequency": (max(lo, w / band), min(hi, w * band))}


def tie_break(ap: ActuatorCodesignProblem, sol: Solution, tb: ActuatorTieBreakProblem, *,
              rtol: float = TIE_BREAK_RTOL) -> tuple[Solution, dict]:
    """The unique linear design: :class:`ActuatorTieBreakProblem` with the budget (1 + ``rtol``) P*.

    P* is ``sol``'s P_RMS (the first stage, an optimum of ``ap``). The start is ``sol`` moved along the ridge
    (:func:`ridge_start`) to the T where its stroke and voltage fractions are equal (T* √(δ-fraction /
    V-fraction): they scale as 1/T and T), or if that fails ``ap`` re-optimised there; the solve is held on
    ``sol``'s local optimum (:func:`branch_bounds`).
    Returns the second stage's solution and a record: the rule, the
    tolerance, both powers, u, the fractions and which design variables the tie-break fixes.
    """
    act = ap.spec.linear
    P_star = ap.power_rms_nlp(sol)
    rs, rv = actuator_fractions(sol, act)
    T0 = float(sol.variables["transmission"])
    Tc = float(np.clip(T0 * math.sqrt(rs / rv), *act.transmission_bounds))
    pars = tb.parameters(**sol.parameters, power_budget=(1 + rtol) * P_star)
    band, u0 = branch_bounds(ap, sol), min(math.sqrt(rs * rv), 1.0)
    out = tb.solve(ridge_start(tb, sol, Tc, utilisation=u0), parameters=pars, bounds=band)
    if not out.converged:  # from the first stage re-optimised at Tc instead
        ridge = solve_on_ridge(ap, sol, {"transmission": Tc}, band)
        if ridge.converged:
            out = tb.solve(ridge_start(tb, ridge, Tc, utilisation=u0), parameters=pars, bounds=band)
    info = {"rule": "least actuator utilisation u = max(stroke/stroke_max, |V|/V_max) over every co-design "
                    "variable, subject to the co-design's constraints and P_RMS <= (1 + tolerance) P*, on the "
                    "first stage's local optimum (natural frequency within the band)",
            "branch_band": BRANCH_BAND,
            "branch_natural_frequency_hz": [b / 2 / math.pi for b in branch_bounds(ap, sol)["natural_frequency"]],
            "power_tolerance_rel": rtol, "power_optimum_W": P_star, "converged": out.converged}
    if out.converged:
        P = tb.power_rms_nlp(out)
        f_s, f_v = actuator_fractions(out, act)
        info.update(power_rms_W=P, power_excess_rel=P / P_star - 1, utilisation=float(out.variables["utilisation"]),
                    stroke_fraction=f_s, voltage_fraction=f_v,
                    roll_stiffness_Nm_per_rad=out.variables["actuator_stiffness"] / out.variables["transmission"] ** 2)
    info["fixed_by_power"] = ["roll stiffness K = k_a / T^2", "voltage waveform times 1/T (the roll torque)",
                              "hinge_stiffness", "hinge_damping", "rest_angle", "natural_frequency"]
    info["fixed_by_tie_break"] = ["transmission (T: stroke/stroke_max = |V|/V_max)", "actuator_stiffness (= K T^2)",
                                  "the voltage scale (V proportional to T)"]
    return out, info


def solve_on_ridge(ap: ActuatorCodesignProblem, base: Solution, fix: dict, bounds: dict) -> Solution:
    """``ap`` at ``fix`` from :func:`ridge_start` off ``base``; if that does not converge, warm from ``base``."""
    # a start next to the optimum converges in tens of iterations: more means it wanders, and the warm one decides
    s = ap.solve(ridge_start(ap, base, fix["transmission"], fix.get("actuator_stiffness")), fix=fix, bounds=bounds,
                 max_iter=100, recheck=False)
    return s if s.converged else ap.solve(warm=base, fix=fix, bounds=bounds, recheck=False)


def ridge_samples(ap: ActuatorCodesignProblem, sol: Solution, transmissions, *, reference_W: float) -> list[dict]:
    """The ridge: the co-design re-optimised at each fixed T (k_a and the rest free), from :func:`ridge_start`
    (from ``sol`` itself at its own T, or when that fails), on ``sol``'s local optimum (:func:`branch_bounds`).

    Each row: T, k_a, K = k_a/T², P_RMS and its excess over ``reference_W``, the stroke and voltage fractions,
    u (their max) and ω₁ (Hz); only T and ``converged`` for a solve that did not converge.
    """
    act = ap.spec.linear
    T0 = float(sol.variables["transmission"])
    band = branch_bounds(ap, sol)
    rows = []
    for T in map(float, transmissions):
        # at sol's own T its primal-dual point (a cold primal start on an active stroke limit can wander off)
        s = ap.solve(warm=sol, fix={"transmission": T}, bounds=band, recheck=False) \
            if math.isclose(T, T0, rel_tol=1e-9) else solve_on_ridge(ap, sol, {"transmission": T}, band)
        row = {"transmission_rad_per_m": T, "converged": s.converged}
        if s.converged:
            P, (f_s, f_v) = ap.power_rms_nlp(s), actuator_fractions(s, act)
            k = float(s.variables["actuator_stiffness"])
            row.update(actuator_stiffness_N_per_m=k, roll_stiffness_Nm_per_rad=k / T**2, power_rms_W=P,
                       power_excess_rel=P / reference_W - 1, stroke_fraction=f_s, voltage_fraction=f_v,
                       utilisation=max(f_s, f_v),
                       natural_frequency_hz=float(s.variables["natural_frequency"]) / 2 / math.pi)
        rows.append(row)
    return rows


def ridge_hessian(ap: ActuatorCodesignProblem, anchor: Solution, *, step_along: float = 0.3,
                  step_across: float = 0.03) -> dict:
    """Reduced Hessian of P_RMS / P_anchor in (ln T, ln k_a) at ``anchor`` (a solution of ``ap`` with both fixed).

    Central differences in the rotated basis d = (1, 2)/√5 (the ridge k_a ∝ T², K = k_a/T² constant) and
    e = (−2, 1)/√5 (ln K), steps ``step_along`` and ``step_across``: so the stiff curvature across the ridge does
    not leak into the flat one through the truncation error. 8 solves from :func:`ridge_start` or warm (hinge, drive
    and ω₁ re-optimised each, on ``anchor``'s local optimum: :func:`branch_bounds`). Returns the Hessian in
    (d, e) and in (ln T, ln k_a), its eigenvalues (ascending |λ|), the near-null eigenvector in (ln T, ln k_a),
    its angle to d (deg) and |λ_min| / |λ_max|; ``hessian`` None when a solve fails.
    """
    T, k = float(anchor.variables["transmission"]), float(anchor.variables["actuator_stiffness"])
    P0 = ap.power_rms_nlp(anchor)
    d, e = np.array([1.0, 2.0]) / math.sqrt(5), np.array([-2.0, 1.0]) / math.sqrt(5)
    hd, he = step_along, step_across
    f = {(0, 0): 1.0}
    for i, j in ((1, 0), (-1, 0), (0, 1), (0, -1), (1, 1), (1, -1), (-1, 1), (-1, -1)):
        x = i * hd * d + j * he * e
        Tx, kx = T * math.exp(x[0]), k * math.exp(x[1])
        s = solve_on_ridge(ap, anchor, {"transmission": Tx, "actuator_stiffness": kx}, branch_bounds(ap, anchor))
        if not s.converged:
            return {"steps": [hd, he], "hessian": None, "failed_at": x.tolist()}
        f[i, j] = ap.power_rms_nlp(s) / P0
    cross = (f[1, 1] - f[1, -1] - f[-1, 1] + f[-1, -1]) / (4 * hd * he)
    Hr = np.array([[(f[1, 0] - 2 + f[-1, 0]) / hd**2, cross], [cross, (f[0, 1] - 2 + f[0, -1]) / he**2]])
    R = np.column_stack([d, e])
    H = R @ Hr @ R.T
    lam, vec = np.linalg.eigh(H)
    order = np.argsort(np.abs(lam))
    lam, vec = lam[order], vec[:, order]
    null = vec[:, 0] * np.sign(vec[0, 0] or 1.0)
    cosang = min(abs(float(null @ d)), 1.0)
    return {"steps": [hd, he], "basis": {"d": d.tolist(), "e": e.tolist()}, "hessian_ridge_basis": Hr.tolist(),
            "coordinates": ["ln transmission", "ln actuator_stiffness"], "hessian": H.tolist(),
            "eigenvalues": lam.tolist(), "near_null_direction": null.tolist(),
            "near_null_angle_to_ridge_deg": math.degrees(math.acos(cosang)),
            "eigenvalue_ratio": abs(lam[0]) / abs(lam[1]) if lam[1] else None}


BASELINE_STARTS = tuple((a * DEG, b * DEG, ph) for a in (40, 50, 60, 70) for b, ph in ((65, 1.6), (45, math.pi / 2)))
"""(roll amplitude, guessed pitch amplitude, guessed pitch phase) of the best-spring baseline's starts (rad):
the passive-pitch optimum's start (50°, 65°, 1.6) among them; the spring baseline has several local optima."""


def roll_spring_baseline(problem: PassivePitchProblem, *, starts=BASELINE_STARTS, natural_frequency: float =
                         2 * math.pi * 84.6, margin: float = 0.05) -> tuple[Solution, list[dict]]:
    """Prescribed roll with its best parallel roll spring: the comparable baseline of the actuator co-design.

    ``problem`` is a :class:`PassivePitchProblem` with ``PassivePitchSpec(roll_spring=True)``: k_r, roll
    amplitude, hinge and ω₁ optimised together for least P_RMS of the roll drive. Solved from each of
    ``starts`` (ω₁ start ``natural_frequency``, rad/s) without the re-checks; the least P_RMS among the converged
    orbits with Floquet max |μ| ≤ 1 − ``margin`` (the plain baseline's constraint, so the relaxation's optimum is
    also the constrained one's) is re-solved warm with them. Returns that solution and a row per start.
    """
    rows, best = [], None
    for roll, pitch, phase in starts:
        s = problem.solve(problem.start(roll_amplitude=roll, pitch_amplitude=pitch, pitch_phase=phase,
                                        natural_frequency=natural_frequency), recheck=False)
        ok = s.converged and s.floquet_max_abs <= 1 - margin
        rows.append({"start_roll_amplitude_deg": roll / DEG, "start_pitch_amplitude_deg": pitch / DEG,
                     "start_pitch_phase_rad": phase, "converged": s.converged, "stable_with_margin": bool(ok),
                     "power_rms_W": problem.power_rms_nlp(s) if s.converged else None,
                     "roll_spring_stiffness_Nm_per_rad": float(s.variables["roll_spring_stiffness"])})
        if ok and (best is None or problem.power_rms_nlp(s) < problem.power_rms_nlp(best)):
            best = s
    if best is None:
        raise ComputeError("no start of the roll-spring baseline converged to a stable orbit")
    return problem.solve(warm=best), rows


def _interp(values: np.ndarray, period: float, t) -> np.ndarray:
    """Trigonometric interpolation of uniform samples of a periodic signal at times ``t``."""
    M = values.size
    c = np.fft.rfft(values) / M
    k = np.arange(c.size)
    ph = np.exp(2j * math.pi * np.outer(np.atleast_1d(t) / period, k))
    wts = np.where((k == 0) | ((M % 2 == 0) & (k == M // 2)), 1.0, 2.0)
    return (ph * (wts * c)).real.sum(axis=1)


def _derivative(values: np.ndarray, period: float) -> np.ndarray:
    """Spectral time derivative of uniform samples of a periodic signal."""
    M = values.size
    c = np.fft.rfft(values)
    k = np.arange(c.size)
    d = 1j * 2 * math.pi * k / period * c
    if M % 2 == 0:
        d[-1] = 0.0
    return np.fft.irfft(d, M)
