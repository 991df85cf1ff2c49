"""Hover at minimum power with a passive pitch hinge: β solved for, the hinge designed with the stroke.

The seed prescribes every rotation and names the next step itself (§5.3: "the equation of motion for
the pitch angle β should be treated as a variable to be solved for"). Here β is a state of the
Lagrangian equations of :mod:`flapopt.model.hinge` — rigid wing + modes + hinge potential
½ k_h (β − β_r)², hinge damping c_h β̇ — driven by the wing's inertial and blade-element pitching
moments, while roll (and optionally stroke deviation) are prescribed harmonics. Problem::

    minimise   P_RMS² = (1/T) ∫ P_drive(t)² dt       (P_drive: the roll (+ deviation) drive, Eq. 5.4)
    subject to 2 ⟨F_up⟩ / (m g) = 1                    (Eq. 5.19)
               hinge + modal equations, x(T) = x(0)      (states β, β̇, q, q̇)
               |β| ≤ β_max (hinge stops, default 90°), |α₀| ≤ 90°, ω₁ in bounds
    over       α₀ (γ₀, φ_γ), k_h, c_h, β_r, ω₁

``rest="harmonic"`` replaces the constant rest angle by β_r(t) = β₀ sin(ωt + φ_β): a series-elastic
pitch drive whose power counts in P_drive. With a stiff hinge it is the prescribed-pitch problem of
:mod:`flapopt.design.hover` (the limit the tests check).

By default Floquet stability is a constraint of the NLP (``PassivePitchSpec.stability_margin``: every
multiplier |μ| ≤ 1 − margin, :meth:`flapopt.ocp.OCP.constrain_floquet`), so the optimiser looks for stable
orbits instead of walking onto unstable ones. A success is: converged, Floquet-stable (the pitch and
modal states), and ``recheck`` — the periodic orbit found again by CVODES shooting (its own integrator)
with the same lift and power to ``spec.recheck_rtol``, and a 30-wingbeat re-simulation from the
collocated state that stays on the orbit.
"""

from __future__ import annotations

import dataclasses
import math

import casadi as ca
import numpy as np

from flapopt.analysis.periodic import integrate, periodic_orbit, resimulate
from flapopt.design.declarations import DESIGN_BOUNDS, declare_modes
from flapopt.design.skeleton import (
    ANGLES,
    DEG,
    HARMONIC_GUESS,
    START_NATURAL_FREQUENCY,
    HarmonicKinematics,
    HoverSkeleton,
    Loads,
    harmonic_kinematics,
)
from flapopt.errors import InputError, NoPeriodicSolution, check_choice
from flapopt.model.constants import UP_INERTIAL, G
from flapopt.model.hinge import OUTPUTS, ArticulatedWingModel
from flapopt.model.kinematics import Harmonic, Kinematics
from flapopt.model.presets import Insect, hawkmoth_ch5
from flapopt.model.wing import MassProperties, ModalData, SemiEllipse, Wing
from flapopt.ocp import OCP, Solution

RESTS = ("constant", "harmonic")
BEAM_MODE_CENTROID = 0.6553595655420735
"""∫ r φ c dr / ∫ φ c dr / R for the first clamped-free Euler-beam mode on the semi-elliptic chord:
used to move a_x with the pitch axis (:func:`wing_with_axis_offset`, an assumption)."""


@dataclasses.dataclass(frozen=True)
class PassivePitchSpec:
    """What to optimise (SI; angles in rad).

    Attributes
    ----------
    elastic, optimise_natural_frequency : bool
    pitch_bound : float
        Hinge stops |β| ≤ pitch_bound (rad, default 90°): a bound on the state, reported when active.
    amplitude_bound, deviation_bound : float
        |α₀|, |γ₀| (rad).
    deviation : bool
        Optimise a harmonic stroke deviation (γ₀, φ_γ); else γ = 0.
    rest : {"constant", "harmonic"}
    hinge_stiffness_bounds, hinge_damping_bounds, rest_angle_bounds : (lo, hi)
        N·m/rad, N·m·s/rad, rad.
    natural_frequency_bounds_hz : (lo, hi)
    added_mass : bool
    centripetal_added_mass : bool
        Add the centripetal x_m Ω_xΩ_z to the added mass's mid-chord acceleration (zero on the mid-chord
        axis); False (default): the seed's Eq. 4.15 form (docs/conventions.md, "Centripetal added mass").
    roll_spring : bool
        A linear roll spring k_r (``roll_spring_stiffness``, N·m/rad, rest at α = 0) in parallel with the roll
        drive, designed with the rest: the best-spring baseline of the actuator co-design. False (default):
        no spring, the NLP of before.
    roll_spring_bounds : (lo, hi)
        N·m/rad; lo = 0 admits "no spring".
    stability_margin : float or None
        Floquet stability inside the NLP (:meth:`flapopt.ocp.OCP.constrain_floquet`): every multiplier of
        the pitch and modal states |μ| ≤ 1 − stability_margin (default 0.05). None: no constraint (the
        optimiser may end on an unstable orbit, which then fails the stability verdict; the numbers
        before 2026-12-20).
    recheck_rtol : float
        Time domain vs NLP: relative tolerance on lift and P_RMS.
    drift_tol : float
        30-wingbeat re-simulation: allowed drift of the state at every period end (state-scale units:
        β in rad, β̇ in 200 rad/s, q in 1e-5 √kg·m, q̇ in 3e-3 √kg·m/s).
    """

    elastic: bool = True
    optimise_natural_frequency: bool = True
    pitch_bound: float = math.pi / 2
    amplitude_bound: float = math.pi / 2
    deviation: bool = False
    deviation_bound: float = math.pi / 4
    rest: str = "constant"
    hinge_stiffness_bounds: tuple[float, float] = DESIGN_BOUNDS["hinge_stiffness"].bounds
    hinge_damping_bounds: tuple[float, float] = DESIGN_BOUNDS["hinge_damping"].bounds
    rest_angle_bounds: tuple[float, float] = DESIGN_BOUNDS["rest_angle"].bounds
    natural_frequency_bounds_hz: tuple[float, float] = DESIGN_BOUNDS["natural_frequency_hz"].bounds
    added_mass: bool = True
    centripetal_added_mass: bool = False
    roll_spring: bool = False
    roll_spring_bounds: tuple[float, float] = (0.0, 1.0)
    stability_margin: float | None = 0.05
    recheck_rtol: float = 1e-3
    drift_tol: float = 1e-3

    def __post_init__(self):
        check_choice("rest", self.rest, RESTS)
        for name, hi in (("pitch_bound", math.pi), ("amplitude_bound", math.pi), ("deviation_bound", math.pi)):
            v = getattr(self, name)
            if not (isinstance(v, int | float) and 0 < v <= hi):
                raise InputError(f"{name} must lie in (0, {hi:.4g}] rad, got {v!r}")
        for name, lo_min in (("hinge_stiffness_bounds", 0.0), ("hinge_damping_bounds", 0.0),
                             ("rest_angle_bounds", -math.pi), ("natural_frequency_bounds_hz", 0.0),
                             ("roll_spring_bounds", 0.0)):
            lo, hi = getattr(self, name)
            if not (math.isfinite(lo) and math.isfinite(hi) and lo_min <= lo < hi):
                raise InputError(f"{name} must be finite with {lo_min:g} <= lo < hi, got {(lo, hi)}")
        if self.hinge_stiffness_bounds[0] <= 0:
            raise InputError("hinge_stiffness_bounds must have lo > 0 N·m/rad (a hinge without a spring has no "
                             "periodic orbit to stabilise)")
        m = self.stability_margin
        if m is not None and (isinstance(m, bool) or not isinstance(m, int | float) or not 0 <= m < 1):
            raise InputError(f"stability_margin must be None or a number in [0, 1), got {m!r}")
        for name in ("recheck_rtol", "drift_tol"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v > 0):
                raise InputError(f"{name} must be finite and > 0, got {v!r}")


def wing_with_axis_offset(wing: Wing, offset_x: float, mode_centroid: float = BEAM_MODE_CENTROID) -> Wing:
    """The same semi-elliptic wing with its pitch axis moved: the ellipse's major axis at x = ``offset_x`` (m).

    Mass properties follow from the planform (Eq. 4.8). The modes keep ω_k, ζ_k and a_y; a_x = ∫ x φ dm
    moves by offset · ∫ φ dm, with ∫ φ dm = a_y / (``mode_centroid`` · R): by default 0.6554, a chordwise-rigid
    first bending mode (clamped-free beam shape on the semi-elliptic chord) — an assumption, stated in
    docs/passive_pitch.md; :func:`fe_mode_centroid` gives the FE value of the wing's own mesh.
    """
    if not (isinstance(mode_centroid, int | float) and math.isfinite(mode_centroid) and 0 < mode_centroid <= 1):
        raise InputError(f"mode_centroid must be a number in (0, 1], got {mode_centroid!r}")
    pf = wing.planform
    if not isinstance(pf, SemiEllipse):
        raise InputError("wing_with_axis_offset needs a semi-elliptic planform")
    if not math.isfinite(offset_x) or abs(offset_x) > 2 * pf.semi_minor:
        raise InputError(f"offset_x must be finite with |offset_x| <= 2 b = {2 * pf.semi_minor:g} m, got {offset_x!r}")
    new = SemiEllipse(pf.span, pf.semi_minor, offset_x)
    mass = MassProperties.from_planform(new, mass=wing.mass.mass)
    modes = wing.modes
    if modes is not None:
        a = np.array(modes.a, float)
        shift = offset_x - pf.offset_x
        a[:, 0] = a[:, 0] + shift * a[:, 1] / (mode_centroid * pf.span)
        modes = ModalData(modes.natural_frequency, modes.damping_ratio, a, labels=modes.labels,
                          source=modes.source + f"; a_x moved with the pitch axis to x_s = {offset_x:g} m (assumed)")
    return Wing(new, mass, modes, wing.name + f"-axis{offset_x * 1e3:.2f}mm", wing.source)


AXES = {"mid_chord": 0.0, "leading_edge": 11.62e-3}
"""Pitch-axis positions x_s (m) of the comparison: Table 5.1's mid-chord line; the root leading edge (x_s = b)."""


MODE_CENTROIDS = ("beam", "fe")
"""Where the first mode's centroid a_y / (∫φ dm R) comes from: the beam-mode assumption, or the FE mode."""


def fe_mode_centroid(mode: int = 0) -> float:
    """a_y / (c R) of the Table 5.1 wing's FE mode (its own definition file and mesh,
    :attr:`flapopt.fem.wing_modes.WingModes.mode_centroid`): 0.6537 for mode 1 against the beam's 0.6554."""
    from flapopt.fem.wing_modes import wing_modes
    from flapopt.model.presets import preset_definition

    return float(wing_modes(preset_definition("hawkmoth-ch5"), n_modes=mode + 1).mode_centroid[mode])


def hawkmoth_with_axis(axis: str = "leading_edge", mode_centroid: str = "beam") -> Insect:
    """The Table 5.1 hawkmoth with its pitch axis at one of :data:`AXES` (:func:`wing_with_axis_offset`), the
    mode's first moment from the beam assumption (default, the documented results) or the FE mode (``"fe"``)."""
    check_choice("axis", axis, AXES)
    check_choice("mode_centroid", mode_centroid, MODE_CENTROIDS)
    moth = hawkmoth_ch5()
    if AXES[axis] == 0:
        return moth
    centroid = BEAM_MODE_CENTROID if mode_centroid == "beam" else fe_mode_centroid()
    return dataclasses.replace(moth, wing=wing_with_axis_offset(moth.wing, AXES[axis], centroid))


class ArticulatedHover(HoverSkeleton):
    """The hover skeleton with solved-for angles: wing, lift, power, periodicity, rechecks.

    A :class:`~flapopt.design.skeleton.HoverSkeleton` whose wing is
    :class:`~flapopt.model.hinge.ArticulatedWingModel`. Subclasses declare the angles (:meth:`_angles`)
    and joint elements (:meth:`_joints`), and may add dynamics (:meth:`_extra_dynamics`) and choose the
    minimised power (:meth:`power_expression`, :attr:`objective_weights`). ``self._rhs`` collects every
    state's derivative by name (the re-check integrates them).
    """

    name = "articulated hover"
    free: tuple[str, ...] = ()
    power_output = "minimised_power"

    def __init__(self, insect: Insect | None, spec, *, intervals: int = 40, degree: int = 3,
                 ipopt_options: dict | None = None, kernels: str | None = None, compiled: bool | None = None):
        wing = self._setup_insect(insect, spec)
        self.model = ArticulatedWingModel(wing, self.insect.coefficients, free=self.free, added_mass=spec.added_mass,
                                          centripetal_added_mass=spec.centripetal_added_mass)
        self.n_modes = self.model.n_modes
        self._rhs: dict[str, ca.SX] = {}
        self._out: dict = {}
        self._build(intervals, degree, ipopt_options=ipopt_options, kernels=kernels, compiled=compiled)

    # -- declaration ---------------------------------------------------------------------------
    def _der(self, ocp: OCP, x, expr):
        ocp.set_der(x, expr)
        self._rhs[ocp.declared(x).name] = ca.SX(expr)

    def _declare_kinematics(self, ocp: OCP, flier):
        return self._angles(ocp, flier.frequency)

    def _declare_wing(self, ocp: OCP, flier, angles) -> Loads:
        s, n = self.spec, self.n_modes
        th, dth, ddth = angles
        f = flier.frequency
        wn, q, dq = declare_modes(ocp, self.model, s, self.scales)
        joints = self._joints(ocp, th, dth, f)
        out = self.model.function(theta=th, dtheta=dth, ddtheta=ddth, q=q, dq=dq, omega_n=wn,
                                  zeta=ca.repmat(flier.damping_ratio, n, 1), **joints)
        self._out = out
        for i, ang in enumerate(ANGLES):
            if ang in self.free:
                self._der(ocp, ang, ocp.declared(f"{ang}_rate").symbol)
                self._der(ocp, f"{ang}_rate", out["accelerations"][i])
        if n:
            self._der(ocp, q, dq)
            self._der(ocp, dq, out["ddq"])
        self._extra_dynamics(ocp, out)
        f_up = ca.dot(out["force_inertial"], ca.DM(UP_INERTIAL))
        ocp.output("drive_power", out["p_drive"], unit="W")
        ocp.output("vertical_force", f_up, unit="N")
        ocp.output("power_aero", out["p_aero"], unit="W")
        ocp.output("roll_torque", out["torque_required"][0] + joints["joint_torque"][0], unit="N·m")
        ocp.output("pitch_angle", th[1], unit="rad")
        P = self.power_expression(out)
        ocp.output("minimised_power", P, unit="W")  # its RMS: power_rms_nlp
        return Loads(P, f_up, flier.mass)

    def power_expression(self, out):
        """The power whose RMS is minimised (W): the drives' power P_drive."""
        return out["p_drive"]

    def _extra_dynamics(self, ocp: OCP, out):
        pass

    def _angles(self, ocp: OCP, f):  # pragma: no cover - abstract
        raise NotImplementedError

    def _joints(self, ocp: OCP, th, dth, f):  # pragma: no cover - abstract
        raise NotImplementedError

    # -- reading a solution ----------------------------------------------------------------------
    def kinematics_of(self, sol, frequency_hz: float | None = None) -> None:
        """None: the pitch (and the actuator's roll) are states, solved for."""
        return None

    def nlp_summary(self, sol: Solution) -> dict:
        out = {"power_rms_W": self.power_rms_nlp(sol), "lift_to_weight": self.lift_to_weight_nlp(sol),
               "floquet_max_abs": sol.floquet_max_abs}
        if "natural_frequency" in sol.variables:
            out["natural_frequency_hz"] = sol.variables["natural_frequency"] / 2 / math.pi
        t, beta = sol.sample("pitch_angle", np.arange(256) * sol.T / 256 + sol.value(self.ocp.at_t0(self.ocp.t)))
        omega = 2 * math.pi / sol.T
        c1, s1 = (2 * np.mean(beta * np.cos(omega * t)), 2 * np.mean(beta * np.sin(omega * t)))
        out["pitch_amplitude_deg"] = math.degrees(math.hypot(c1, s1))  # first harmonic β₀ sin(ωt + φ_β)
        out["pitch_phase_rad"] = math.atan2(c1, s1) % (2 * math.pi)
        out["pitch_max_deg"] = math.degrees(float(np.max(np.abs(beta))))
        out["pitch_mean_deg"] = math.degrees(float(np.mean(beta)))
        _, tau = sol.sample("roll_torque", t)
        out["roll_torque_rms_Nm"] = float(np.sqrt(np.mean(tau**2)))
        out["roll_torque_max_Nm"] = float(np.max(np.abs(tau)))
        out["active_bounds"] = active_bounds(sol)
        fr = self.nlp.floquet_rows
        if fr is not None:
            out["stability_margin"] = float(fr.spec.margin)
        return out

    def ode(self, sol: Solution) -> tuple[ca.Function, ca.Function, list[str], np.ndarray]:
        """(rhs(t, x), outputs(t, x) → (P, F_up), state names, state scales) at a solution's statics."""
        o = self.ocp
        names = o.names("state")
        x = o.symbols("state")
        rhs = ca.vertcat(*[self._rhs[nm] for nm in names])
        P = self.power_expression(self._out)
        f_up = ca.dot(self._out["force_inertial"], ca.DM(UP_INERTIAL))
        v, p = o.symbols("variable"), o.symbols("parameter")
        vv = np.concatenate([np.atleast_1d(sol.variables[nm]) for nm in o.names("variable")]) if o.names("variable") \
            else np.zeros(0)
        pp = np.concatenate([np.atleast_1d(sol.parameters[nm]) for nm in o.names("parameter")])
        sub = lambda e: ca.substitute([e], [v, p], [ca.DM(vv), ca.DM(pp)])[0]  # noqa: E731
        f = ca.Function("rhs", [o.t, x], [sub(rhs)])
        g = ca.Function("outputs", [o.t, x], [ca.vertcat(sub(P), sub(f_up))])
        scale = np.concatenate([o.declared(nm).scale for nm in names])
        return f, g, names, scale

    def recheck(self, sol: Solution, *, beats: int = 30) -> dict:
        """Time-domain verdicts on ``sol`` (``checks["time_domain"]``, ``checks["resimulation"]``).

        1. CVODES shooting finds the periodic orbit from the collocated x(t₀); its one-period lift and
           P_RMS (CVODES quadratures) must agree with the NLP's to ``spec.recheck_rtol``, and its Floquet
           multipliers must have modulus < 1.
        2. ``beats`` wingbeats marched from the collocated x(t₀) must stay within ``spec.drift_tol``
           (state-scale units) of it at every period end.
        """
        s, o = self.spec, self.ocp
        f, g, names, scale = self.ode(sol)
        t0 = float(sol.value(o.at_t0(o.t)))
        x0 = np.concatenate([np.atleast_1d(sol.value(o.at_t0(o.declared(nm).symbol))) for nm in names])
        T = sol.T
        info: dict = {}
        try:
            orb = periodic_orbit(f, x0, t0, T, scale=scale)
        except NoPeriodicSolution as exc:
            sol.add_check("time_domain", False, reason=str(exc))
            return info
        # one period of the orbit with quadratures ∫P² and ∫F_up
        t, xa = ca.SX.sym("t"), ca.SX.sym("xa", orb.x0.size + 2)
        xs = xa[:orb.x0.size]
        og = g(t, xs)
        aug = ca.Function("aug", [t, xa], [ca.vertcat(f(t, xs), og[0] ** 2, og[1])])
        end = integrate(aug, np.r_[orb.x0, 0.0, 0.0], t0, [t0 + T])[0]
        p_rms = math.sqrt(max(end[-2] / T, 0.0))
        lw = 2 * end[-1] / T / (sol.parameters["body_mass"] * G)
        p_nlp = self.power_rms_nlp(sol)
        lw_nlp = sol.summary.get("lift_to_weight", 1.0)
        d_p, d_l = abs(p_rms / p_nlp - 1.0), abs(lw / lw_nlp - 1.0)
        ok = d_p <= s.recheck_rtol and d_l <= s.recheck_rtol and orb.floquet_max_abs < 1.0
        info.update(power_rms_W=p_rms, lift_to_weight=lw, floquet_max_abs=orb.floquet_max_abs,
                    orbit_distance=float(np.max(np.abs((orb.x0 - x0) / scale))))
        sol.add_check("time_domain", ok, rtol=s.recheck_rtol, power_rms_nlp_W=p_nlp, **info)
        if beats:
            rs = resimulate(f, x0, t0, T, beats, scale=scale)
            info.update(resimulation_max_drift=rs["max_drift"], resimulation_beats=beats)
            sol.add_check("resimulation", rs["max_drift"] <= s.drift_tol, beats=beats, tol=s.drift_tol,
                          max_drift=rs["max_drift"], final_drift=rs["final_drift"])
        sol.summary.update({f"time_domain_{k}": v for k, v in info.items()})
        return info


class PassivePitchProblem(ArticulatedHover):
    """Hover with a passive pitch hinge (see the module docstring); built once, solved many times.

    Parameters
    ----------
    insect : Insect
        Default: the Table 5.1 hawkmoth (x_s = 0: the pitch axis on the mid-chord line).
    spec : PassivePitchSpec
    intervals, degree : int
    ipopt_options : dict, optional

    Static variables: ``roll_amplitude`` (rad), [``deviation_amplitude``, ``deviation_phase`` (rad)],
    ``hinge_stiffness`` (N·m/rad), ``hinge_damping`` (N·m·s/rad), ``rest_angle`` (rad) — or
    ``rest_amplitude``, ``rest_phase`` (rad) with ``rest="harmonic"`` — and ``natural_frequency`` (rad/s).
    States: ``pitch`` (rad), ``pitch_rate`` (rad/s), ``q``, ``dq``.
    """

    name = "passive pitch hover"
    free = ("pitch",)
    # the start of the recorded passive-pitch optima (tests, problems/passive_pitch.py): the guessed pitch
    # 60° rather than the harmonic family's 45°; the start decides which local optimum a solve reaches
    start_kinematics = {**HARMONIC_GUESS, "pitch_amplitude": 60 * DEG, "natural_frequency": START_NATURAL_FREQUENCY}

    def __init__(self, insect: Insect | None = None, spec: PassivePitchSpec | None = None, **kw):
        spec = spec or PassivePitchSpec()
        # roll (and the stroke deviation) prescribed harmonics; pitch is solved for (_angles)
        self.family = HarmonicKinematics(spec.amplitude_bound, spec.deviation_bound,
                                         angles=("roll", "deviation") if spec.deviation else ("roll",))
        super().__init__(insect, spec, **kw)

    def _angles(self, ocp: OCP, f):
        s = self.spec
        ang, rate, acc = self.family.declare(ocp, f)
        b = ocp.state("pitch", unit="rad", bounds=(-s.pitch_bound, s.pitch_bound))
        db = ocp.state("pitch_rate", unit="rad/s", scale=self.scales.rate)
        return (ca.vertcat(ang[0], b, ang[2]), ca.vertcat(rate[0], db, rate[2]), ca.vertcat(acc[0], 0, acc[2]))

    def _joints(self, ocp: OCP, th, dth, f):
        s = self.spec
        k_ref, c_ref = self.scales.hinge_stiffness, self.scales.hinge_damping  # per flier (design.scales)
        k = ocp.variable("hinge_stiffness", unit="N·m/rad", bounds=s.hinge_stiffness_bounds, scale=k_ref,
                         guess=k_ref)
        c = ocp.variable("hinge_damping", unit="N·m·s/rad", bounds=s.hinge_damping_bounds, scale=c_ref)
        if s.rest == "constant":
            r = ocp.variable("rest_angle", unit="rad", bounds=s.rest_angle_bounds)
            dr = 0.0
        else:
            b0 = ocp.variable("rest_amplitude", unit="rad", bounds=(-math.pi / 2, math.pi / 2), guess=45 * DEG)
            pb = ocp.variable("rest_phase", unit="rad", bounds=(-4 * math.pi, 4 * math.pi), guess=math.pi / 2)
            r, dr, _ = Harmonic(b0, pb, f).derivatives(ocp.t)
        z = ca.SX(0)
        # a parallel roll spring stores ½ k_r α² through the joint potential: P_drive then carries k_r α α̇
        kr = ocp.variable("roll_spring_stiffness", unit="N·m/rad", bounds=s.roll_spring_bounds,
                          scale=self.scales.spring_stiffness, guess=0.0) if s.roll_spring else z
        return {"joint_inertia": ca.DM.zeros(3), "joint_stiffness": ca.vertcat(kr, k, z),
                "rest_angle": ca.vertcat(z, r, z), "rest_rate": ca.vertcat(z, dr, z),
                "joint_damping": ca.vertcat(z, c, z), "joint_torque": ca.DM.zeros(3)}

    def start(self, *, roll_amplitude=None, pitch_amplitude=None, pitch_phase=None, deviation_amplitude=None,
              deviation_phase=None, natural_frequency=None, hinge_stiffness=None, hinge_damping=None,
              rest_angle=0.0, parameters: dict | None = None, iterations: int = 8) -> np.ndarray:
        """A start: harmonic roll (and deviation) (rad), a guessed pitch β₀ sin(ωt + φ_β) (rad), ω₁ (rad/s);
        None: :attr:`start_kinematics`.

        Without ``hinge_stiffness`` the hinge is fitted: the pitch torque that the guessed (prescribed)
        pitch needs, τ_β(t) from :class:`~flapopt.model.hinge.ArticulatedWingModel`, is least-squares
        fitted by −k_h (β − β_r) − c_h β̇ (k_h, c_h clipped into their bounds). The states are then
        projected onto the collocated dynamics (Newton on the collocation equations).
        """
        s = self.spec
        v = self._start_values(roll_amplitude=roll_amplitude, pitch_amplitude=pitch_amplitude, pitch_phase=pitch_phase,
                               deviation_amplitude=deviation_amplitude, deviation_phase=deviation_phase,
                               natural_frequency=natural_frequency)
        pars = self.parameters(**(parameters or {}))
        kin = harmonic_kinematics(v, pars["frequency_hz"])
        if hinge_stiffness is None:
            hinge_stiffness, hinge_damping, rest_angle = self.fit_hinge(kin)
        vals = {"hinge_stiffness": float(np.clip(hinge_stiffness, *s.hinge_stiffness_bounds)),
                "hinge_damping": float(np.clip(hinge_damping or 0.0, *s.hinge_damping_bounds)),
                "rest_angle": rest_angle, "rest_amplitude": v["pitch_amplitude"], "rest_phase": v["pitch_phase"],
                "natural_frequency": v["natural_frequency"]}
        guess = {**self.family.guess(v, pars["frequency_hz"]), **{k: vals[k] for k in self.variable_names if k in vals}}
        guess["pitch"] = lambda tt: kin.evaluate(tt)["angles"][:, 1]
        guess["pitch_rate"] = lambda tt: kin.evaluate(tt)["rates"][:, 1]
        return self._start_vector(guess, pars, iterations=iterations)

    def fit_hinge(self, kin: Kinematics, n: int = 200) -> tuple[float, float, float]:
        """(k_h, c_h, β_r) of the linear hinge that best supplies the pitch torque of prescribed ``kin``
        (rigid wing loads; least squares over ``n`` instants)."""
        full = ArticulatedWingModel(self.model.wing.rigid(), self.insect.coefficients, free=(),
                                    added_mass=self.spec.added_mass,
                                    centripetal_added_mass=self.spec.centripetal_added_mass)
        ev = kin.evaluate(np.arange(n) / n / kin.frequency)
        F = full.function.map(n)
        z3 = np.zeros((3, n))
        res = F(ev["angles"].T, ev["rates"].T, ev["accels"].T, np.zeros((0, n)), np.zeros((0, n)), np.zeros(0),
                np.zeros(0), z3, z3, z3, z3, z3, z3)
        tau = np.asarray(res[OUT_INDEX["torque_required"]], float)[1]
        b, db = ev["angles"][:, 1], ev["rates"][:, 1]
        A = np.c_[-b, np.ones(n), -db]
        (k, kr, c), *_ = np.linalg.lstsq(A, tau, rcond=None)
        k = max(k, self.spec.hinge_stiffness_bounds[0])
        return float(k), float(max(c, 0.0)), float(np.clip(kr / k, *self.spec.rest_angle_bounds))


OUT_INDEX = {name: i for i, name in enumerate(OUTPUTS)}
FLOQUET_ACTIVE_TOL = 1e-6
"""|μ| within this of 1 − margin: the Floquet constraint is reported active (``floquet (upper)``)."""


def active_bounds(sol: Solution) -> list[str]:
    """The active bounds of a solution as ``"name (side)"``, the Floquet constraint's included
    (``"floquet (upper)"``: max |μ| on 1 − margin, :meth:`flapopt.ocp.OCP.constrain_floquet`)."""
    out = [f"{a['name']} ({a['side']})" for a in sol.active_bounds]
    fr = sol.nlp.floquet_rows if sol.nlp is not None else None
    if fr is not None and sol.floquet_multipliers.size and \
            sol.floquet_max_abs >= fr.spec.radius - FLOQUET_ACTIVE_TOL:
        out.append("floquet (upper)")
    return out


def summarise(problem: ArticulatedHover, sol: Solution) -> dict:
    """Status, verdicts, the design variables with units and the emerging pitch (see docs/passive_pitch.md)."""
    out = {"status": sol.status, "success": sol.success, "stable": sol.stable, "reasons": sol.reasons,
           "objective": sol.objective, "warnings": list(sol.warnings)}
    out.update({k: v for k, v in sol.summary.items()})
    out["active_bounds"] = active_bounds(sol)
    P = sol.variables
    units = {"roll_amplitude": ("roll_amplitude_deg", 1 / DEG),
             "deviation_amplitude": ("deviation_amplitude_deg", 1 / DEG),
             "deviation_phase": ("deviation_phase_rad", 1.0),
             "hinge_stiffness": ("hinge_stiffness_Nm_per_rad", 1.0),
             "hinge_damping": ("hinge_damping_Nms_per_rad", 1.0),
             "rest_angle": ("rest_angle_deg", 1 / DEG),
             "rest_amplitude": ("rest_amplitude_deg", 1 / DEG),
             "rest_phase": ("rest_phase_rad", 1.0),
             "roll_spring_stiffness": ("roll_spring_stiffness_Nm_per_rad", 1.0)}
    units.update(getattr(problem, "summary_units", {}))
    for k, (name, fac) in units.items():
        if k in P:
            out[name] = P[k] * fac
    if out.get("roll_amplitude_deg", 0.0) < 0:  # half-period shift: same orbit
        out["roll_amplitude_deg"] = -out["roll_amplitude_deg"]
        if "pitch_phase_rad" in out:  # the emerging pitch is summarised only for a converged solve
            out["pitch_phase_rad"] = (out["pitch_phase_rad"] + math.pi) % (2 * math.pi)
    return out
