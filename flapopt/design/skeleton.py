"""The hover skeleton: what every periodic hover-type problem declares, starts, solves and reads the same way.

One wingbeat of a flier whose two wings carry its weight on average, at minimum power::

    minimise   a power measure of P(t)                  (objective registry: rms, mean_positive, peak, mean)
    subject to 2 ⟨F_up⟩ = m g                            (Eq. 5.19, "lift = weight")
               the wing's dynamics, x(T) = x(0)          (supplied by the problem)
    over       the kinematics of a family and the problem's own design variables

:class:`HoverSkeleton` is the base class; its docstring is the contract a problem class fulfils.
The pieces it is built from are declared here once and shared, as objects, by every problem:

* the harmonic kinematics variables with one default guess (:data:`HARMONIC_VARIABLES`,
  :data:`HARMONIC_GUESS`) and the kinematics families with their guess and read-back helpers
  (:class:`HarmonicKinematics`, :class:`FourierKinematics`, :class:`FreeKinematics`);
* the objective registry (:data:`OBJECTIVES`) and the choices a wing-power problem offers
  (:data:`WING_POWER_OBJECTIVES`);
* the flier, the modes and the fixed-parameter ranges (:mod:`flapopt.design.declarations`).
"""

from __future__ import annotations

import dataclasses
import math
import types
from collections.abc import Callable

import casadi as ca
import numpy as np

from flapopt.design.declarations import REVERSAL_CLEARANCE, Flier, declare_flier
from flapopt.design.scales import scales_for
from flapopt.errors import InputError
from flapopt.model.constants import G
from flapopt.model.kinematics import Fourier, Harmonic, Kinematics
from flapopt.model.presets import Insect, hawkmoth_ch5
from flapopt.ocp import OCP, Solution

DEG = math.pi / 180.0
ANGLES = ("roll", "pitch", "deviation")
PHASE_BOUND = 4 * math.pi
"""|phase| bound (rad): two turns either way, so a phase can move continuously past ±π while Ipopt iterates."""


# --------------------------------------------------------------------------------------------------
# Kinematics families
# --------------------------------------------------------------------------------------------------

@dataclasses.dataclass(frozen=True)
class HarmonicVariable:
    """One static variable of the harmonic kinematics n = n₀ sin(ωt + φ_n) (rad)."""

    name: str
    angle: str  # "roll", "pitch" or "deviation"
    kind: str  # "amplitude" or "phase"
    guess: float


HARMONIC_VARIABLES = (
    HarmonicVariable("roll_amplitude", "roll", "amplitude", 60 * DEG),
    HarmonicVariable("pitch_amplitude", "pitch", "amplitude", 45 * DEG),
    HarmonicVariable("pitch_phase", "pitch", "phase", math.pi / 2),
    HarmonicVariable("deviation_amplitude", "deviation", "amplitude", 0.0),
    HarmonicVariable("deviation_phase", "deviation", "phase", 0.0),
)
"""The harmonic variables in declaration order; roll has no phase (it fixes the time origin)."""

HARMONIC_GUESS = types.MappingProxyType({v.name: v.guess for v in HARMONIC_VARIABLES})
"""The one default guess of the harmonic kinematics (rad): Table 4.1's α₀ = 60°, β₀ = 45°, φ_β = 90°, no deviation."""

START_NATURAL_FREQUENCY = 2 * math.pi * 100.0
"""Default start of ω₁ (rad/s): 100 Hz, four times the reference flier's 25 Hz wingbeat (ω/ω₁ ≈ 0.25, the
seed's ≤ 0.3 rule, §5.3)."""


def harmonic_kinematics(values, frequency_hz: float) -> Kinematics:
    """The harmonic kinematics of ``values`` (the names of :data:`HARMONIC_VARIABLES`; missing ones 0)."""
    return Kinematics.harmonic(**{v.name: values.get(v.name, 0.0) for v in HARMONIC_VARIABLES},
                               frequency=frequency_hz)


class HarmonicKinematics:
    """The seed's family (Eq. 5.16): n = n₀ sin(ωt + φ_n) for the angles in ``angles``, the others zero.

    Parameters
    ----------
    amplitude_bound, deviation_bound : float
        |α₀|, |β₀| ≤ amplitude_bound, |γ₀| ≤ deviation_bound (rad).
    angles : tuple of str
        The angles the family prescribes (a passive-pitch problem solves for pitch instead).
    """

    name = "harmonic"

    def __init__(self, amplitude_bound: float, deviation_bound: float, angles: tuple[str, ...] = ANGLES):
        self.amplitude_bound, self.deviation_bound, self.angles = amplitude_bound, deviation_bound, tuple(angles)
        self.variables = tuple(v for v in HARMONIC_VARIABLES if v.angle in self.angles)

    def _bounds(self, v: HarmonicVariable) -> tuple[float, float]:
        if v.kind == "phase":
            return -PHASE_BOUND, PHASE_BOUND
        b = self.deviation_bound if v.angle == "deviation" else self.amplitude_bound
        return -b, b

    def declare(self, ocp: OCP, f):
        """Declare the variables; (θ, θ̇, θ̈) (3,) expressions of ``ocp.t`` at frequency ``f`` (Hz)."""
        sym = {v.name: ocp.variable(v.name, unit="rad", bounds=self._bounds(v), guess=v.guess) for v in self.variables}
        parts = [Harmonic(sym.get(f"{ang}_amplitude", 0.0), sym.get(f"{ang}_phase", 0.0), f) for ang in ANGLES]
        return Kinematics(*parts, 1.0).symbolic(ocp.t)

    def guess(self, start: dict, frequency_hz: float) -> dict:
        """The variables' start values from harmonic ``start`` values (rad)."""
        return {v.name: start[v.name] for v in self.variables}

    def read(self, values, frequency_hz: float) -> Kinematics:
        """The kinematics of a solution's (or a dict of) variables."""
        return harmonic_kinematics(values, frequency_hz)

    def stability_states(self, n_modes: int):
        """The states whose Floquet multipliers decide stability: all (None)."""
        return None


class FourierKinematics:
    """K harmonics per angle: n = n̄ + Σ_k (c_k cos kωt + s_k sin kωt); roll's first cosine pinned to 0
    (it fixes the time origin)."""

    name = "fourier"

    def __init__(self, n_harmonics: int, amplitude_bound: float, deviation_bound: float):
        self.n_harmonics, self.amplitude_bound, self.deviation_bound = n_harmonics, amplitude_bound, deviation_bound

    def declare(self, ocp: OCP, f):
        prof = []
        for i, ang in enumerate(ANGLES):
            bound = self.deviation_bound if ang == "deviation" else self.amplitude_bound
            mean = ocp.variable(f"{ang}_mean", unit="rad", bounds=(-bound, bound))
            cos, sin = [], []
            for k in range(1, self.n_harmonics + 1):
                cos.append(ocp.variable(f"{ang}_cos{k}", unit="rad", bounds=(-bound, bound)))
                sin.append(ocp.variable(f"{ang}_sin{k}", unit="rad", bounds=(-bound, bound)))
            if i == 0:
                cos[0] = 0.0  # pin the time origin: roll ∝ sin ωt at first order
            prof.append(Fourier(cos, sin, f, mean))
        return Kinematics(*prof, frequency=1.0).symbolic(ocp.t)

    def guess(self, start: dict, frequency_hz: float) -> dict:
        """The first harmonics of the harmonic ``start`` (A sin(ωt + φ) = A sin φ cos ωt + A cos φ sin ωt)."""
        out = {}
        for ang in ANGLES:
            A, ph = start[f"{ang}_amplitude"], start.get(f"{ang}_phase", 0.0)
            out[f"{ang}_mean"] = 0.0
            for k in range(1, self.n_harmonics + 1):
                out[f"{ang}_cos{k}"] = A * math.sin(ph) if k == 1 else 0.0
                out[f"{ang}_sin{k}"] = A * math.cos(ph) if k == 1 else 0.0
        return out

    def read(self, values, frequency_hz: float) -> Kinematics:
        prof = []
        for i, ang in enumerate(ANGLES):
            cos = [values[f"{ang}_cos{k}"] for k in range(1, self.n_harmonics + 1)]
            sin = [values[f"{ang}_sin{k}"] for k in range(1, self.n_harmonics + 1)]
            if i == 0:
                cos[0] = 0.0
            prof.append(Fourier(cos, sin, frequency_hz, values[f"{ang}_mean"]))
        return Kinematics(*prof, frequency=frequency_hz)

    def stability_states(self, n_modes: int):
        return None


class FreeKinematics:
    """Angles as states (θ, θ̇, θ̈) driven by their jerk (the controls), periodic, with amplitude, rate,
    acceleration and jerk bounds (rad, rad/s, rad/s², rad/s³); ``scales`` give the states' scales."""

    name = "free"

    def __init__(self, amplitude_bound: float, deviation_bound: float, rate_bound: float,
                 acceleration_bound: float, jerk_bound: float, scales):
        self.amplitude_bound, self.deviation_bound = amplitude_bound, deviation_bound
        self.rate_bound, self.acceleration_bound, self.jerk_bound = rate_bound, acceleration_bound, jerk_bound
        self.scales = scales

    def declare(self, ocp: OCP, f):
        A, Ad, sc = self.amplitude_bound, self.deviation_bound, self.scales
        th = ocp.state("angles", 3, unit="rad", bounds=([-A, -A, -Ad], [A, A, Ad]))
        dth = ocp.state("rates", 3, unit="rad/s", bounds=(-self.rate_bound, self.rate_bound), scale=sc.rate)
        ddth = ocp.state("accelerations", 3, unit="rad/s²", bounds=(-self.acceleration_bound, self.acceleration_bound),
                         scale=sc.acceleration)
        jerk = ocp.control("jerk", 3, unit="rad/s³", bounds=(-self.jerk_bound, self.jerk_bound), scale=sc.jerk)
        ocp.set_der(th, dth)
        ocp.set_der(dth, ddth)
        ocp.set_der(ddth, jerk)
        return th, dth, ddth

    def guess(self, start: dict, frequency_hz: float) -> dict:
        """The angle states along the harmonic kinematics of ``start``."""
        kin = harmonic_kinematics(start, frequency_hz)
        return {"angles": lambda tt: kin.evaluate(tt)["angles"], "rates": lambda tt: kin.evaluate(tt)["rates"],
                "accelerations": lambda tt: kin.evaluate(tt)["accels"]}

    def read(self, values, frequency_hz: float) -> None:
        """None: the angles are a collocated trajectory, not a closed form."""
        return None

    def stability_states(self, n_modes: int):
        """The modes: the angle chain is driven by the jerk, its multipliers are exactly 1 and say nothing."""
        return ["q", "dq"] if n_modes else None


# --------------------------------------------------------------------------------------------------
# Objective registry
# --------------------------------------------------------------------------------------------------

@dataclasses.dataclass(frozen=True)
class Objective:
    """A power measure of one wingbeat, as an objective term of order 1.

    ``declare(ocp, P, *, scale, frequency, smoothing, name)`` declares what the measure needs on
    ``ocp`` (an integral, or a variable and its constraints) and returns the term; ``scale`` is
    the power's typical magnitude (W), ``frequency`` the reference flier's (Hz; the integrals'
    scales are per wingbeat), ``smoothing`` a width (W), ``name`` the integral's name (None: the
    measure's own).
    """

    name: str
    doc: str
    declare: Callable = dataclasses.field(repr=False)


def _rms(ocp, P, *, scale, frequency, smoothing, name=None):
    ms = ocp.integral(P * P, name=name or "power_squared", unit="W²·s", scale=scale**2 / frequency)
    return ms / ocp.T / scale**2


def _mean_positive(ocp, P, *, scale, frequency, smoothing, name=None):
    drive = -P  # P is the wing's power on the body (Eq. 5.4): the drive supplies −P
    pos = 0.5 * (drive + ca.sqrt(drive * drive + smoothing**2))  # smooth max(drive, 0)
    return ocp.integral(pos, name=name or "positive_power", unit="J", scale=scale / frequency) / ocp.T / scale


def _peak(ocp, P, *, scale, frequency, smoothing, name=None):
    pk = ocp.variable(name or "peak_power", unit="W", bounds=(0.0, None), scale=scale, guess=2 * scale)
    ocp.subject_to(P - pk <= 0, name="power <= peak")
    ocp.subject_to(-P - pk <= 0, name="-power <= peak")
    return pk / scale


def _mean(ocp, P, *, scale, frequency, smoothing, name=None):
    return ocp.integral(P, name=name or "energy", unit="J", scale=scale / frequency) / ocp.T / scale


OBJECTIVES = types.MappingProxyType({
    "rms": Objective("rms", "P_RMS² = (1/T) ∫ P² dt (Eq. 5.16)", _rms),
    "mean_positive": Objective("mean_positive", "(1/T) ∫ max(−P, 0) dt, smoothed: the drive cannot store energy",
                               _mean_positive),
    "peak": Objective("peak", "max |P| (a variable bounding ±P at every node)", _peak),
    "mean": Objective("mean", "(1/T) ∫ P dt: the mean of a drive's own power (a regenerative driver)", _mean),
})
"""Every power measure, in the order their integrals and variables are declared when several are weighted."""

WING_POWER_OBJECTIVES = ("rms", "mean_positive", "peak")
"""The measures a problem offers on the wing's power P (hover, wing co-design). ``"mean"`` is not among
them: the mean of P is minus the mean dissipation, so minimising it would maximise the power spent."""


# --------------------------------------------------------------------------------------------------
# The skeleton
# --------------------------------------------------------------------------------------------------

@dataclasses.dataclass(frozen=True)
class Loads:
    """What a problem's wing hands to the skeleton (:meth:`HoverSkeleton._declare_wing`).

    Attributes
    ----------
    power : casadi.SX
        The power whose measure is minimised (W), as ``output`` :attr:`HoverSkeleton.power_output`.
    vertical_force : casadi.SX
        F_up of one wing (N).
    mass : casadi.SX
        The mass the two wings carry (kg).
    """

    power: ca.SX
    vertical_force: ca.SX
    mass: ca.SX


class HoverSkeleton:
    """Base class of the hover-type problems: one periodic wingbeat, lift = weight, minimum power.

    A problem class supplies the physics; the skeleton declares, starts, solves and reads. Built
    once (the NLP is transcribed in the constructor), solved many times.

    **A subclass supplies** (set in ``__init__`` before calling :meth:`_build`):

    ``name`` : str
        The OCP's name (class attribute).
    ``family``
        A kinematics family (:class:`HarmonicKinematics`, ...) or None when every angle is a state.
    ``n_modes`` : int
    ``power_scale``, ``reference_mass``, ``reference_frequency`` : float
        W, kg, Hz: the scales of the objective and of the lift integral (:meth:`_setup_insect` sets
        them for an :class:`~flapopt.model.presets.Insect`).
    ``_declare_wing(ocp, flier, angles) -> Loads``
        The wing's variables, states and dynamics (``ocp.set_der``) and its outputs.
    ``recheck(sol, **options) -> dict``
        The problem's own checks, recorded with ``sol.add_check``: an independent re-evaluation
        that decides, with convergence and stability, whether the optimum is a usable answer.
    ``start(*, <kinematics>, ..., parameters=None) -> numpy.ndarray``
        A start vector for :meth:`solve` (see *Starts* below).

    and may override ``_declare_flier`` (default: :func:`~flapopt.design.declarations.declare_flier`
    on ``self.insect``), ``_declare_kinematics`` (default: ``family.declare``), ``_declare_limits``
    (extra constraints after lift = weight), ``objective_weights`` (default ``{"rms": 1.0}``),
    ``integral_names``, ``power_output`` and ``nlp_summary``.

    **Declaration order** (:meth:`_declare`, the order of the NLP's variables and rows): flier
    (fixed parameters, horizon 1/f) → kinematics → wing → lift = weight (integral
    ``vertical_impulse``) → limits → objective (:data:`OBJECTIVES`) → periodicity → the Floquet constraint
    when ``spec.stability_margin`` is set (:meth:`_declare_stability`).

    **Starts.** ``start()`` takes the kinematics as keywords named as the family's variables (rad;
    the harmonic ones for every family); a keyword left None takes the class's
    ``start_kinematics`` (:data:`HARMONIC_GUESS` and :data:`START_NATURAL_FREQUENCY` unless the class
    says otherwise, and why). It returns an opaque NLP vector whose states are projected on the
    collocated dynamics (:meth:`flapopt.ocp.Collocation.consistent_states`).

    **Solves.** :meth:`solve` returns a :class:`~flapopt.ocp.Solution` whose ``success`` is
    converged ∧ Floquet-stable ∧ every check of :meth:`recheck`. ``recheck=True`` is the default
    so that ``success`` means what it says; a search that solves many times and keeps one result
    passes ``recheck=False`` and re-checks the one it keeps (the problems' ``summarise`` do).

    Attributes
    ----------
    ocp : flapopt.ocp.OCP
    nlp : flapopt.ocp.Collocation
    """

    name = "hover"
    family = None
    n_modes = 0
    start_kinematics = types.MappingProxyType({**HARMONIC_GUESS, "natural_frequency": START_NATURAL_FREQUENCY})
    integral_names = types.MappingProxyType({})  # measure -> its integral's name, where not the measure's own
    power_output = "power"
    smoothing_W = 1e-3  # W: softplus width of the mean-positive measure

    # -- construction --------------------------------------------------------------------------------
    def _setup_insect(self, insect: Insect | None, spec):
        """The common start of a problem on an :class:`Insect` (default: the Table 5.1 hawkmoth):
        its wing (rigid unless ``spec.elastic``, which needs modal data) and its scales."""
        self.insect = insect or hawkmoth_ch5()
        self.spec = spec
        wing = self.insect.wing
        if spec.elastic and wing.modes is None:
            raise InputError(f"spec.elastic=True needs a wing with modal data; {self.insect.name!r} has none")
        if not spec.elastic:
            wing = wing.rigid()
        self.scales = scales_for(self.insect)  # typical magnitudes of this flier (flapopt.design.scales)
        self.power_scale = self.scales.power_W
        self.reference_mass, self.reference_frequency = self.insect.body_mass, self.insect.frequency
        return wing

    def _build(self, intervals: int, degree: int, **options) -> None:
        """Declare the problem and transcribe it (``options``: of :class:`flapopt.ocp.Collocation`)."""
        self.ocp = self._declare()
        self.nlp = self.ocp.transcribe(intervals, degree, grid_offset=REVERSAL_CLEARANCE, **options)

    # -- the problem, top to bottom --------------------------------------------------------------------
    def _declare(self) -> OCP:
        ocp = OCP(self.name)
        flier = self._declare_flier(ocp)
        angles = self._declare_kinematics(ocp, flier)
        loads = self._declare_wing(ocp, flier, angles)
        self._declare_lift(ocp, loads)
        self._declare_limits(ocp, loads)
        self._declare_objective(ocp, loads)
        ocp.periodic(stability_states=self.family.stability_states(self.n_modes) if self.family else None)
        self._declare_stability(ocp)
        return ocp

    def _declare_stability(self, ocp: OCP) -> None:
        """The Floquet constraint |μ| ≤ 1 − margin (:meth:`flapopt.ocp.OCP.constrain_floquet`) when the spec
        has a ``stability_margin`` that is not None (passive pitch by default; none for the others)."""
        margin = getattr(self.spec, "stability_margin", None)
        if margin is not None:
            ocp.constrain_floquet(margin=float(margin))

    def _declare_flier(self, ocp: OCP) -> Flier:
        return declare_flier(ocp, self.insect)

    def _declare_kinematics(self, ocp: OCP, flier: Flier):
        return self.family.declare(ocp, flier.frequency)

    def _declare_wing(self, ocp: OCP, flier: Flier, angles) -> Loads:  # pragma: no cover - abstract
        raise NotImplementedError

    def _declare_lift(self, ocp: OCP, loads: Loads) -> None:
        """Eq. 5.19: two wings carry the mass on average, 2 ⟨F_up⟩ / (m g) = 1."""
        lift = ocp.integral(loads.vertical_force, name="vertical_impulse", unit="N·s",
                            scale=0.5 * self.reference_mass * G / self.reference_frequency)
        ocp.subject_to(2.0 * lift / ocp.T / (loads.mass * G) == 1.0, name="lift = weight")

    def _declare_limits(self, ocp: OCP, loads: Loads) -> None:
        """Constraints after lift = weight (none by default)."""

    @property
    def objective_weights(self) -> dict:
        """Measure name (:data:`OBJECTIVES`) -> weight of the minimised sum."""
        return {"rms": 1.0}

    def _declare_objective(self, ocp: OCP, loads: Loads) -> None:
        weights = self.objective_weights
        terms = {name: obj.declare(ocp, loads.power, scale=self.power_scale, frequency=self.reference_frequency,
                                   smoothing=self.smoothing_W, name=self.integral_names.get(name))
                 for name, obj in OBJECTIVES.items() if name in weights}
        ocp.minimize(sum(w * terms[k] for k, w in weights.items()))

    # -- parameters, starts, solves --------------------------------------------------------------------
    @property
    def variable_names(self) -> list[str]:
        """The static variables (those ``fix=`` and ``bounds=`` of :meth:`solve` take)."""
        return self.ocp.names("variable")

    def parameters(self, **values) -> dict:
        """Fixed-parameter values by name, the declared defaults where None; range-checked (InputError)."""
        names = self.ocp.names("parameter")
        unknown = sorted(set(values) - set(names))
        if unknown:
            raise InputError(f"unknown parameter(s) {unknown}; known: {', '.join(names)}")
        out = {k: float(self.ocp.declared(k).value[0]) if values.get(k) is None else values[k] for k in names}
        self.nlp.parameter_vector(out)  # raises InputError naming the parameter and its range
        return out

    def _start_values(self, **given) -> dict:
        """The start values: ``given`` where not None, else :attr:`start_kinematics`."""
        return {**self.start_kinematics, **{k: v for k, v in given.items() if v is not None}}

    def _start_vector(self, guess: dict, pars: dict, *, consistent: bool = True, iterations: int | None = None):
        """The NLP vector of ``guess`` (names -> values or callables of t), states projected on the dynamics."""
        w = self.nlp.initial_guess(guess, pars)
        if not consistent:
            return w
        extra = {} if iterations is None else {"iterations": iterations}
        return self.nlp.consistent_states(w, self.nlp.parameter_vector(pars), **extra)

    def start(self, **kinematics) -> np.ndarray:  # pragma: no cover - abstract
        raise NotImplementedError

    def solve(self, start=None, *, parameters: dict | None = None, warm: Solution | None = None,
              fix: dict | None = None, bounds: dict | None = None, max_iter: int | None = None,
              recheck: bool = True, solver: str = "ipopt", max_restorations: int | None = None,
              max_restoration_iterations: int | None = None) -> Solution:
        """One solve.

        Parameters
        ----------
        start : array (from :meth:`start`), Solution or dict, optional
            Default: ``start()`` at these parameters (unless ``warm``).
        parameters : dict, optional
            Fixed-parameter values by name (:meth:`parameters`).
        warm : Solution, optional
            Primal–dual warm start from a solution of this problem.
        fix : dict, optional
            Static variables held at the values given for this solve.
        bounds : dict, optional
            Static variables' bounds for this solve.
        recheck : bool
            Run :meth:`recheck` on a converged solve (default True: ``success`` includes it).
        solver : {"ipopt", "fatrop"}
            ``"fatrop"``: the stage-wise form (:mod:`flapopt.ocp.stagewise`, primal start only).
        max_restorations, max_restoration_iterations : int, optional
            Give up when Ipopt's restoration phase begins this many times or one phase takes more iterations
            (:meth:`flapopt.ocp.Collocation.solve`: a multi-start search's cold starts).
        """
        pars = self.parameters(**(parameters or {}))
        for nm in (fix or {}):
            if nm not in self.variable_names:
                raise InputError(f"fix= takes the static variables {', '.join(self.variable_names)}; got {nm!r}")
        if start is None and warm is None:
            start = self.start(parameters=pars)
        sol = self.nlp.solve(parameters=pars, guess=start, warm=warm, fix=fix, bounds=bounds, max_iter=max_iter,
                             solver=solver, max_restorations=max_restorations,
                             max_restoration_iterations=max_restoration_iterations)
        if sol.converged:
            sol.summary.update(self.nlp_summary(sol))
            if recheck:
                self.recheck(sol)
        return sol

    def recheck(self, sol: Solution, **options) -> dict:  # pragma: no cover - abstract
        raise NotImplementedError

    # -- reading a solution ----------------------------------------------------------------------------
    def nlp_summary(self, sol: Solution) -> dict:
        """The numbers a converged solve adds to ``sol.summary`` (the NLP's own, no re-evaluation)."""
        return {"power_rms_W": self.power_rms_nlp(sol)}

    def power_rms_nlp(self, sol: Solution, output: str | None = None) -> float:
        """RMS (W) of ``output`` (default :attr:`power_output`) by the NLP's own quadrature."""
        return sol.rms(output or self.power_output)

    def carried_mass(self, sol) -> float:
        """The mass the wings carry at a solution (kg)."""
        return float(sol.parameters["body_mass"])

    def lift_to_weight_nlp(self, sol: Solution) -> float:
        """2 ⟨F_up⟩ / (m g) by the NLP's quadrature (1 at a feasible point)."""
        return 2 * sol.integral("vertical_impulse") / sol.T / (self.carried_mass(sol) * G)

    def kinematics_of(self, sol, frequency_hz: float | None = None) -> Kinematics | None:
        """The prescribed kinematics of a solution (anything with ``variables`` and ``parameters``) or of
        a dict of variables at ``frequency_hz``; None when the angles are states."""
        if self.family is None:
            return None
        if hasattr(sol, "variables"):
            values, f = sol.variables, sol.parameters["frequency_hz"] if frequency_hz is None else frequency_hz
        else:
            values, f = dict(sol), self.reference_frequency if frequency_hz is None else frequency_hz
        return self.family.read(values, f)
