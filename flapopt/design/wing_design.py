"""Co-design of the wing structure and the hover kinematics for minimum power.

The hover problem of the seed (Eq. 5.16–5.19, :mod:`flapopt.design.hover`) treats ω₁ as a free knob
with a fixed mode shape; here the knob is the structure itself. Declared on :class:`flapopt.ocp.OCP` by the
hover skeleton (:class:`flapopt.design.skeleton.HoverSkeleton`), the flier, wing and limits in
:class:`WingDesignProblem`'s ``_declare_flier``, ``_declare_wing`` and ``_declare_limits``::

    minimise   P_RMS² = (1/T) ∫ P(t)² dt                         (Eq. 5.16; or mean positive / peak power)
    over       harmonic kinematics α₀, β₀, φ_β, γ₀, φ_γ           (Eq. 5.16)
               structural design variables x_s (membrane thickness, strut diameter, ...) in their box
    subject to ω_k, a_k, m_w, I(4), ε̂_k = structure(x_s)        (design map of the FE; point equalities)
               modal equations (Eq. 5.1, n modes), x(T) = x(0)
               2 ⟨F_up⟩ = (m_fuselage + 2 m_w) g                  (Eq. 5.19 with the wings' own mass)
               Σ_k |q_k(t)| ε̂_k ≤ f_ε · ε_limit                   (membrane and strut, at every node)
               Σ_k |q_k(t)| ŵ_k ≤ δ_peak R                        (peak deflection, at every node; or RMS)
               |amplitudes| ≤ their bounds                       (Eq. 5.18)

ε̂_k is the peak surface strain per unit modal amplitude (Eq. 2.26–2.28) and f_ε the parameter
``strain_limit_factor`` (1: the material's limit; smaller values leave a margin — the ε-constraint
Pareto front of power against strain margin). Σ_k |q_k| ε̂_k ≤ L is imposed exactly as the 2ⁿ linear
constraints Σ_k σ_k q_k ε̂_k ≤ L, σ ∈ {±1}ⁿ (no smoothing of |·|). The peak deflection is bounded the
same way: ŵ_k = max over the wing's points of |φ_k| (the design map's ``deflection``), Σ_k |q_k| ŵ_k ≥
max |w| (equal for one mode), ≤ ``peak_deflection_limit`` × span, :data:`PEAK_DEFLECTION_LIMIT` = 0.1 by
default: the small-deflection validity limit of the linear modal model (``docs/conventions.md``, *Peak
deflection bound*). It is the default (``DesignSpec(deflection_bound="peak")``); the mass-weighted RMS bound
√(Σ_k q_k²/m_w) ≤ δ R of before (:data:`DEFLECTION_LIMIT`, which lets peaks of half the span through) is the
option ``"rms"``, both together ``"both"``.

The modal data are static decision variables tied to the structure by equality constraints, so the
interval kernels (:mod:`flapopt.ocp.kernels`) see only scalars: the design map's polynomial is
evaluated once per iteration (in the point constraints), as one compact call (not term by term in SX,
:func:`flapopt.fem.design_map._polynomial`). The materials' kernels differ only in their constants (the
variable scales, the membrane's strain limit, the power scale), so one compiled library serves them all
(:func:`flapopt.ocp.kernels.lift_constants`).

**Body mass.** The flier's ``body_mass`` in a wing definition is the total mass with two wings of
that definition; the fuselage, m_body − 2 m_w(file), is held and the designed wings are added
(``docs/conventions.md``).

**Success** = Ipopt converged ∧ Floquet-stable (the collocated monodromy of the modal states) ∧ the
re-check (:meth:`WingDesignProblem.recheck`): the designed wing rebuilt from its own definition
(fresh FE assembly and solve on the map's mesh, :func:`flapopt.fem.wing_modes.wing_modes`) and
re-simulated in the time domain with all its modes (CVODES periodic steady state,
:func:`flapopt.analysis.wingbeat.evaluate_wingbeat`) must give the NLP's P_RMS to 1 % and lift = weight
to 1e-4, and its peak strain must respect the limit (to 1 %).
"""

from __future__ import annotations

import dataclasses
import itertools
import math

import casadi as ca
import numpy as np

from flapopt.design.declarations import PARAMETER_RANGES, Flier
from flapopt.design.declarations import natural_frequency_bounds_hz as natural_frequency_bounds_hz_for
from flapopt.design.hover import canonical_harmonic
from flapopt.design.scales import measured, scales_for_flier
from flapopt.design.skeleton import (
    DEG,
    HARMONIC_GUESS,
    WING_POWER_OBJECTIVES,
    HarmonicKinematics,
    HoverSkeleton,
    Loads,
    harmonic_kinematics,
)
from flapopt.design.wing_structure import (
    MapSource,
    RigidSource,
    StiffnessSource,
    default_box,
    material_pair,
    with_materials,
)
from flapopt.errors import InputError, check_choice
from flapopt.model.constants import UP_INERTIAL
from flapopt.model.design_model import DesignWingModel
from flapopt.model.wing import Wing
from flapopt.model.wing_definition import WingDefinition
from flapopt.ocp import OCP, Solution

OBJECTIVES = WING_POWER_OBJECTIVES
DESIGNS = ("structure", "stiffness", "rigid")
MODES_RANGE = (1, 6)
"""Modes of a co-designed wing in the dynamics: the strain bound is 2ⁿ linear constraints per node."""
STRAIN_FACTOR_RANGE = PARAMETER_RANGES["strain_limit_factor"]
"""Allowed ``strain_limit_factor`` (-): a margin below the material's limit, never above it."""
DEFLECTION_LIMIT = 0.15
"""Default bound on the mass-weighted RMS deflection √(Σ_k q_k²/m_w), as a fraction of the span (-), imposed with
``deflection_bound`` "rms" or "both" (an option; the default bounds the peak, :data:`PEAK_DEFLECTION_LIMIT`): the
seed's own Table 5.2 optimum deflects 0.127 R by this measure (``docs/conventions.md``)."""
DEFLECTION_LIMIT_RANGE = PARAMETER_RANGES["deflection_limit"]
PEAK_DEFLECTION_LIMIT = 0.10
"""Default bound on the peak deflection max_t Σ_k |q_k| ŵ_k as a fraction of the span (-): the validity limit of
the linear modal model (linear plate/beam theory and loads on the undeformed wing). At a tip deflection of 0.1 L
a cantilever's linear deflection is within about 1 % of the large-deflection (elastica) one and the span
shortens by about 0.6 % (3δ²/5L); beyond it both errors grow quadratically (``docs/conventions.md``)."""
DEFLECTION_BOUNDS = ("peak", "rms", "both")
"""Which deflection bound the co-design imposes: the peak (default), the mass-weighted RMS of before, or both."""


@dataclasses.dataclass(frozen=True)
class DesignSpec:
    """What the co-design optimises (SI; angles in rad).

    Parameters
    ----------
    n_modes : int
        Modes of the wing in the dynamics (2 by default: bending and torsion; ``design="rigid"`` has none).
    objective : {"rms", "mean_positive", "peak"}
    amplitude_bound, deviation_bound : float
        |α₀|, |β₀| ≤ amplitude_bound, |γ₀| ≤ deviation_bound (rad), as :class:`~flapopt.design.hover.HoverSpec`.
    strain_limit_factor : float
        Default of the parameter f_ε (fraction of each material's strain limit allowed).
    deflection_limit : float
        Default of the parameter δ/R: bound on the mass-weighted RMS deflection √(Σ q_k²/m_w) (exact for
        mass-normalised modes, Eq. 2.9) as a fraction of the span; :data:`DEFLECTION_LIMIT`. Imposed with
        ``deflection_bound`` "rms" or "both".
    peak_deflection_limit : float
        Default of the parameter δ_peak/R: bound on the peak deflection Σ_k |q_k| ŵ_k at every node, as a
        fraction of the span; :data:`PEAK_DEFLECTION_LIMIT`. Imposed with ``deflection_bound`` "peak" or "both".
    deflection_bound : {"peak", "rms", "both"}
        :data:`DEFLECTION_BOUNDS`; "peak" by default (the small-deflection validity limit of the modal model);
        "rms" is the bound of before (it lets peaks of half the span through), "both" imposes the two.
    added_mass : bool
    power_rtol, lift_atol, strain_rtol : float
        Re-check tolerances: |P_RMS,td/P_RMS,NLP − 1|, |lift/weight − 1| and the peak strain's excess
        over f_ε·limit (relative).
    smoothing_W : float
        Softplus width of the mean-positive objective (W).
    """

    n_modes: int = 2
    objective: str = "rms"
    amplitude_bound: float = math.pi / 2
    deviation_bound: float = math.pi / 4
    strain_limit_factor: float = 1.0
    deflection_limit: float = DEFLECTION_LIMIT
    peak_deflection_limit: float = PEAK_DEFLECTION_LIMIT
    deflection_bound: str = "peak"
    added_mass: bool = True
    power_rtol: float = 0.01
    lift_atol: float = 1e-4
    strain_rtol: float = 0.01
    smoothing_W: float = 1e-3

    def __post_init__(self):
        check_choice("objective", self.objective, OBJECTIVES)
        lo, hi = MODES_RANGE
        if isinstance(self.n_modes, bool) or int(self.n_modes) != self.n_modes or not lo <= self.n_modes <= hi:
            raise InputError(f"n_modes must be an integer in {lo}..{hi} (2ⁿ strain constraints per node), "
                             f"got {self.n_modes!r}")
        for name, hi in (("amplitude_bound", math.pi), ("deviation_bound", math.pi)):
            v = getattr(self, name)
            if not (isinstance(v, int | float) and 0 < v <= hi):
                raise InputError(f"{name} must lie in (0, {hi:.4g}] rad, got {v!r}")
        lo, hi = STRAIN_FACTOR_RANGE
        if not (isinstance(self.strain_limit_factor, int | float) and lo <= self.strain_limit_factor <= hi):
            raise InputError(f"strain_limit_factor must lie in [{lo:g}, {hi:g}], got {self.strain_limit_factor!r}")
        lo, hi = DEFLECTION_LIMIT_RANGE
        for name in ("deflection_limit", "peak_deflection_limit"):
            v = getattr(self, name)
            if not (isinstance(v, int | float) and lo <= v <= hi):
                raise InputError(f"{name} must lie in [{lo:g}, {hi:g}] (fraction of the span), got {v!r}")
        check_choice("deflection_bound", self.deflection_bound, DEFLECTION_BOUNDS)
        for name in ("power_rtol", "lift_atol", "strain_rtol", "smoothing_W"):
            v = getattr(self, name)
            if not (isinstance(v, int | float) and math.isfinite(v) and v > 0):
                raise InputError(f"{name} must be finite and > 0, got {v!r}")


def fuselage_mass(definition: WingDefinition) -> float:
    """m_body − 2 m_w (kg) of a definition's flier; :class:`InputError` when the wings outweigh the body.

    A check that needs no FE and no NLP, so that a script can make it before it creates anything.
    """
    wings = 2.0 * definition.mass_properties().mass
    m = definition.flier.body_mass - wings
    if not m > 0:
        raise InputError(f"{definition.name}: the flier's body mass {definition.flier.body_mass:g} kg must exceed "
                         f"its two wings ({wings:g} kg)")
    return m


class WingDesignProblem(HoverSkeleton):
    """The co-design problem of one wing and one material pair; built once, solved many times.

    A :class:`~flapopt.design.skeleton.HoverSkeleton` (harmonic kinematics, lift = weight, objective,
    starts, solves) whose flier is the fuselage plus two designed wings, and whose wing is
    :class:`flapopt.model.design_model.DesignWingModel` fed by the structure's modal data.

    Parameters
    ----------
    definition : WingDefinition
        The reference wing and its flier (its body mass includes two of these wings).
    materials : str or (str, str), optional
        A key of :data:`flapopt.design.wing_structure.MATERIAL_PAIRS` or (membrane, strut) table names
        (``design="structure"``); default: the definition's own materials (they must be table rows).
    design : {"structure", "stiffness", "rigid"}
        The wing as built (design map over ``box``), the seed's abstract ω₁ knob (own FE modes, all moduli
        scaled), or the rigid wing of the definition (the reference of the power saving).
    box : dict, optional
        name -> (lo, hi) (SI) of the structural variables; default
        :func:`flapopt.design.wing_structure.default_box` over membrane thickness and strut diameter.
    natural_frequency_bounds_hz : (float, float), optional
        ``design="stiffness"``: bounds of ω₁/2π; default (f/25, 20 f) — (1, 500) Hz at the hawkmoth's 25 Hz.
    spec : DesignSpec
    intervals, degree : int
        Collocation grid (Radau).
    mesh_size : float, optional
        FE element size (m) of the map and the re-check.
    map_options, ipopt_options : dict, optional
    kernels : str, optional
        As :class:`flapopt.ocp.Collocation`.
    """

    name = "wing co-design"
    # the start kinematics of the recorded co-design optima (tests, problems/wing_design.py): a 60° pitch
    # instead of the harmonic family's 45° guess; the start decides which local optimum a solve reaches
    start_kinematics = {**HARMONIC_GUESS, "pitch_amplitude": 60 * DEG}

    def __init__(self, definition: WingDefinition, materials=None, *, design: str = "structure",
                 box: dict | None = None, natural_frequency_bounds_hz=None, spec: DesignSpec | None = None,
                 intervals: int = 40, degree: int = 3, mesh_size: float | None = None,
                 map_options: dict | None = None, ipopt_options: dict | None = None, kernels: str | None = None):
        if not isinstance(definition, WingDefinition):
            raise InputError(f"definition must be a WingDefinition, got {type(definition).__name__}")
        check_choice("design", design, DESIGNS)
        self._options = {"materials": materials, "design": design, "natural_frequency_bounds_hz":
                         natural_frequency_bounds_hz, "spec": spec, "intervals": intervals, "degree": degree,
                         "mesh_size": mesh_size, "map_options": map_options, "ipopt_options": ipopt_options,
                         "kernels": kernels}
        self.spec = spec or DesignSpec()
        self.reference = definition
        self.flier = definition.flier
        self.fuselage_mass = fuselage_mass(definition)
        n = self.spec.n_modes if design != "rigid" else 0
        if design == "structure":
            if materials is None:
                mem = definition.membrane.material_ref
                st = definition.strut.material_ref if definition.strut is not None else None
                if mem is None or st is None:
                    raise InputError("materials: this definition's membrane and strut are not both rows of the "
                                     "materials table; choose a material pair")
                materials = (mem, st)
            self.material, (mem, st) = material_pair(materials)
            defn = with_materials(definition, mem, st)
            box = default_box(defn) if box is None else dict(box)
            self.source = MapSource(defn, box, n_modes=n, mesh_size=mesh_size, map_options=map_options)
        else:
            if materials is not None or box is not None:
                raise InputError(f"materials and box are for design='structure'; design={design!r} keeps the "
                                 "definition's structure")
            if design == "stiffness":
                f = definition.flier.frequency
                b = natural_frequency_bounds_hz or natural_frequency_bounds_hz_for(f)
                self.material = "stiffness-scaled " + definition.membrane.material.name
                self.source = StiffnessSource(definition, b, n_modes=n, mesh_size=mesh_size)
            else:
                self.material = "rigid"
                self.source = RigidSource(definition)
        self.design = design
        self.n_modes = n
        self.definition = self.source.definition
        self.model = DesignWingModel(definition.planform, n, definition.flier.coefficients,
                                     added_mass=self.spec.added_mass)
        self.rigid_model = DesignWingModel(definition.planform, 0, definition.flier.coefficients,
                                           added_mass=self.spec.added_mass)
        self.strain_limits = {}
        if n:
            self.strain_limits["membrane"] = self.definition.membrane.material.strain_limit
            if self.definition.strut is not None:
                self.strain_limits["strut"] = self.definition.strut.material.strain_limit
        self.family = HarmonicKinematics(self.spec.amplitude_bound, self.spec.deviation_bound)
        self.smoothing_W = self.spec.smoothing_W
        self._scales()
        # the objective's power scale is this wing's rigid power, the lift's the definition's flier
        self.power_scale = self.p_ref
        self.reference_mass, self.reference_frequency = self.flier.body_mass, self.flier.frequency
        self._build(intervals, degree, ipopt_options=ipopt_options, kernels=kernels)

    @property
    def kernels(self) -> str | None:
        """The ``kernels`` option the problem was built with (None: :class:`flapopt.ocp.Collocation`'s default)."""
        return self._options["kernels"]

    def with_box(self, box: dict, **changes) -> WingDesignProblem:
        """The same problem (wing, materials, spec, grid) on another design box (``design="structure"``);
        ``changes`` replace constructor options (e.g. ``intervals``)."""
        if self.design != "structure":
            raise InputError("with_box is for design='structure'")
        unknown = sorted(set(changes) - set(self._options))
        if unknown:
            raise InputError(f"with_box: unknown option(s) {', '.join(unknown)}")
        return WingDesignProblem(self.reference, **{**self._options, **changes, "box": box})

    # -- scales of this wing (the NLP works with value / scale) ------------------------------------
    def _scales(self) -> None:
        v0 = {v.name: v.guess for v in self.source.variables}
        out = self.evaluate_structure(v0)
        self._structure0 = out
        f = self.flier.frequency
        a1 = float(np.linalg.norm(out["a"][:2])) if self.n_modes else 0.0
        kin = harmonic_kinematics(HARMONIC_GUESS, f)  # Table 4.1's kinematics
        t = np.linspace(0.0, 1.0 / f, 64, endpoint=False)
        k = kin.evaluate(t)
        e = np.zeros((t.size, 0))
        p = self.rigid_model.function.map(t.size)(k["angles"].T, k["rates"].T, k["accels"].T, e.T, e.T, [], [], [],
                                                  out["inertia"])[-1]
        p_ref = float(np.sqrt(np.mean(np.asarray(p, float) ** 2)))  # rigid wing, Table 4.1 kinematics (W)
        q_ref = 0.06 * a1  # √kg·m: the Table 5.1 optimum's amplitude ≈ 0.06 |a₁|
        fl = self.flier
        # one scaling system (flapopt.design.scales): the flier's scales, power and modes measured on this wing
        self.scales = measured(scales_for_flier(fl.body_mass, self.reference.planform.span, float(out["mass"][0]),
                                                fl.coefficients.fluid_density, f),
                               power_W=p_ref, modal_amplitude=q_ref, modal_rate=4 * math.pi * f * q_ref)

    @property
    def p_ref(self) -> float:
        """The power scale (W): this wing's rigid P_RMS on Table 4.1's kinematics (``scales.power_W``)."""
        return self.scales.power_W

    @property
    def q_ref(self) -> float:
        """The modal amplitude scale (√kg·m, ``scales.modal_amplitude``)."""
        return self.scales.modal_amplitude

    @property
    def dq_ref(self) -> float:
        """The modal rate scale (√kg·m/s, ``scales.modal_rate``)."""
        return self.scales.modal_rate

    def evaluate_structure(self, values: dict) -> dict[str, np.ndarray]:
        """The structure's outputs (SI) at design values: omega (n) rad/s, a (2n) √kg·m, mass kg,
        inertia (4) kg·m², membrane_strain and strut_strain (n) per unit q."""
        res = self.source.function(**{v.name: values.get(v.name, v.guess) for v in self.source.variables})
        return {k: np.asarray(res[k], float).ravel() for k in res}

    # -- the problem: flier, wing and limits of the skeleton's declaration ---------------------------
    @property
    def objective_weights(self) -> dict:
        return {self.spec.objective: 1.0}

    def _declare_flier(self, ocp: OCP) -> Flier:
        """The fixed parameters: frequency, fuselage mass (the wings are designed), ζ, f_ε, δ/R; one wingbeat."""
        s, fl = self.spec, self.flier
        f = ocp.parameter("frequency_hz", value=fl.frequency, unit="Hz", bounds=PARAMETER_RANGES["frequency_hz"])
        self._fuselage = ocp.parameter("fuselage_mass", value=self.fuselage_mass, unit="kg",
                                       bounds=PARAMETER_RANGES["fuselage_mass"])
        zeta = ocp.parameter("damping_ratio", value=self.definition.damping_ratio,
                             bounds=PARAMETER_RANGES["damping_ratio"])
        self._strain_factor = ocp.parameter("strain_limit_factor", value=s.strain_limit_factor,
                                            bounds=PARAMETER_RANGES["strain_limit_factor"])
        self._deflection = ocp.parameter("deflection_limit", value=s.deflection_limit,
                                         bounds=PARAMETER_RANGES["deflection_limit"])
        self._peak_deflection = ocp.parameter("peak_deflection_limit", value=s.peak_deflection_limit,
                                              bounds=PARAMETER_RANGES["deflection_limit"])
        ocp.set_horizon(1.0 / f)
        return Flier(f, zeta)

    def _declare_wing(self, ocp: OCP, flier: Flier, angles) -> Loads:
        """The structure's design variables and the modal data they give (point equalities), the modal
        states and dynamics; the wings' mass is carried too."""
        n = self.n_modes
        th, dth, ddth = angles
        x = [ocp.variable(v.name, unit=v.unit, bounds=(v.lower, v.upper), scale=v.scale, guess=v.guess)
             for v in self.source.variables]
        st = self.source.function.call(x)
        out0 = self._structure0
        sizes = {"omega": n, "a": 2 * n, "mass": 1, "inertia": 4, "membrane_strain": n, "strut_strain": n,
                 "deflection": n}
        units = {"omega": "rad/s", "a": "√kg·m", "mass": "kg", "inertia": "kg·m²", "membrane_strain": "1/(√kg·m)",
                 "strut_strain": "1/(√kg·m)", "deflection": "1/√kg"}
        names = {"omega": "omega", "a": "modal_a", "mass": "wing_mass", "inertia": "inertia",
                 "membrane_strain": "membrane_strain_per_q", "strut_strain": "strut_strain_per_q",
                 "deflection": "deflection_per_q"}
        mv = {}
        for i, key in enumerate(("omega", "a", "mass", "inertia", "membrane_strain", "strut_strain", "deflection")):
            if (key == "strut_strain" and "strut" not in self.strain_limits) or (not n and key not in ("mass",
                                                                                                       "inertia")):
                continue
            if key == "deflection" and self.spec.deflection_bound == "rms":
                continue  # the RMS option: the NLP of before, no peak-deflection variable
            val = out0[key]
            scale = np.maximum(np.abs(val), 1e-3 * max(float(np.max(np.abs(val))), 1e-300))
            mv[key] = ocp.variable(names[key], sizes[key], unit=units[key], scale=scale, guess=val,
                                   bounds=(0.0, None) if key in ("omega", "mass") else None)
            ocp.subject_to((mv[key] - st[i]) / ca.DM(scale) == 0, name=f"{names[key]} = structure")
        self._modal = mv
        e = ca.SX(0, 1)
        q = ocp.state("q", n, unit="√kg·m", scale=self.q_ref) if n else e
        dq = ocp.state("dq", n, unit="√kg·m/s", scale=self.dq_ref) if n else e
        out = self.model.function(theta=th, dtheta=dth, ddtheta=ddth, q=q, dq=dq, omega_n=mv.get("omega", e),
                                  zeta=ca.repmat(flier.damping_ratio, n, 1), a=mv.get("a", e), inertia=mv["inertia"])
        if n:
            ocp.set_der(q, dq)
            ocp.set_der(dq, out["ddq"])  # Eq. 5.1 with the designed ω_k, a_k, inertia
        P = out["p_total"]  # Eq. 5.6: aerodynamic + inertial + damping power of one wing
        f_up = ca.dot(out["force_inertial"], ca.DM(UP_INERTIAL))
        P_rigid = self.rigid_model.function(theta=th, dtheta=dth, ddtheta=ddth, q=e, dq=e, omega_n=e, zeta=e, a=e,
                                            inertia=mv["inertia"])["p_total"]
        ocp.output("power", P, unit="W")
        ocp.output("power_rigid", P_rigid, unit="W")  # the same wing made rigid (same mass), same kinematics
        ocp.output("vertical_force", f_up, unit="N")
        ocp.output("power_aero", out["p_aero"], unit="W")
        m_total = self._fuselage + 2.0 * mv["mass"]  # Eq. 5.19 with the wings' own mass
        ocp.output("total_mass", m_total, unit="kg")
        return Loads(P, f_up, m_total)

    def _declare_limits(self, ocp: OCP, loads: Loads) -> None:
        """Strains Σ|q_k| ε̂_k ≤ f_ε ε_limit (as 2ⁿ sign patterns, scaled by the limit; Eq. 2.26–2.28) and
        small deflections: the peak Σ|q_k| ŵ_k ≤ δ_peak R (2ⁿ sign patterns, at every node) and/or the
        mass-weighted RMS ∫ w² dm = Σ q_k² (mass-normalised modes, Eq. 2.9) ≤ (δ R)² m_w (``deflection_bound``)."""
        n, mv = self.n_modes, self._modal
        q = ocp.declared("q").symbol if n else ca.SX(0, 1)
        signs = np.array(list(itertools.product((1.0, -1.0), repeat=n)))
        for part, lim in self.strain_limits.items():
            eps = mv["membrane_strain" if part == "membrane" else "strut_strain"]
            g = ca.mtimes(ca.DM(signs), q * eps) / lim
            ocp.subject_to(g - self._strain_factor <= 0, name=f"{part} strain <= limit")
            ocp.output(f"{part}_strain", ca.dot(ca.fabs(q), eps), unit="-")
        if n:
            R = self.definition.planform.span
            kind = self.spec.deflection_bound
            if kind in ("rms", "both"):
                ocp.subject_to(ca.sumsqr(q) / (mv["mass"] * R * R) - self._deflection**2 <= 0,
                               name="deflection <= limit")
            ocp.output("deflection_rms", ca.sqrt(ca.sumsqr(q) / mv["mass"]), unit="m")
            if kind in ("peak", "both"):
                w = mv["deflection"]
                ocp.subject_to(ca.mtimes(ca.DM(signs), q * w) / R - self._peak_deflection <= 0,
                               name="peak deflection <= limit")
                ocp.output("deflection_peak", ca.dot(ca.fabs(q), w), unit="m")

    # -- starts and solves --------------------------------------------------------------------------
    @property
    def design_names(self) -> list[str]:
        return [v.name for v in self.source.variables]

    def start(self, *, design: dict | None = None, roll_amplitude=None, pitch_amplitude=None, pitch_phase=None,
              deviation_amplitude=None, deviation_phase=None, parameters: dict | None = None) -> np.ndarray:
        """A start vector: harmonic kinematics (rad; None: :attr:`start_kinematics`), design values (SI; default
        the box centre), the modal data of that design and the periodic modal states of those kinematics
        (collocation equations solved)."""
        kin = self._start_values(roll_amplitude=roll_amplitude, pitch_amplitude=pitch_amplitude,
                                 pitch_phase=pitch_phase, deviation_amplitude=deviation_amplitude,
                                 deviation_phase=deviation_phase)
        pars = self.parameters(**(parameters or {}))
        dv = {v.name: v.guess for v in self.source.variables}
        for k, val in (design or {}).items():
            if k not in dv:
                raise InputError(f"design: {k!r} is not a design variable ({', '.join(dv)})")
            dv[k] = float(val)
        st = self.evaluate_structure(dv)
        guess = {**self.family.guess(kin, pars["frequency_hz"]), **dv, "wing_mass": st["mass"],
                 "inertia": st["inertia"]}
        if self.n_modes:
            guess.update(omega=st["omega"], modal_a=st["a"], membrane_strain_per_q=st["membrane_strain"])
        if "strut" in self.strain_limits:
            guess["strut_strain_per_q"] = st["strut_strain"]
        if self.n_modes and self.spec.deflection_bound != "rms":
            guess["deflection_per_q"] = st["deflection"]
        return self._start_vector(guess, pars, consistent=bool(self.n_modes))

    # -- reading a solution -------------------------------------------------------------------------
    def design_of(self, sol) -> dict[str, float]:
        """The structural design values (SI) of a solution."""
        return {k: float(sol.variables[k]) for k in self.design_names}

    def carried_mass(self, sol) -> float:
        return self.total_mass(sol)

    def total_mass(self, sol) -> float:
        """Fuselage + two designed wings (kg)."""
        return float(sol.parameters["fuselage_mass"] + 2.0 * sol.variables["wing_mass"])

    def peak_strain_nlp(self, sol: Solution) -> dict[str, float]:
        """max over the nodes of Σ_k |q_k| ε̂_k (-), membrane and strut."""
        return {part: float(np.max(sol.sample(f"{part}_strain")[1])) for part in self.strain_limits}

    def peak_deflection_nlp(self, sol: Solution) -> float:
        """max over the nodes of Σ_k |q_k| ŵ_k (m): the NLP's peak deflection (0 without modes; needs the peak
        bound, ``deflection_bound`` "peak" or "both")."""
        if not self.n_modes:
            return 0.0
        return float(np.max(sol.sample("deflection_peak")[1]))

    def definition_at(self, sol, *, name: str | None = None) -> WingDefinition:
        """The designed wing as a definition: the solution's structure, its flier's body mass the fuselage plus
        the two designed wings (so the file is the flier as designed)."""
        defn = self.source.definition_at(self.design_of(sol))
        total = float(sol.parameters["fuselage_mass"]) + 2.0 * defn.mass_properties().mass
        flier = dataclasses.replace(defn.flier, body_mass=total,
                                    source=f"{defn.flier.source}; body mass = fuselage "
                                           f"{sol.parameters['fuselage_mass'] * 1e6:.6g} mg + two designed wings")
        design = ", ".join(f"{k} = {v:.6g} m" if k != "natural_frequency" else f"omega_1 = {v / 2 / math.pi:.6g} Hz"
                           for k, v in self.design_of(sol).items())
        return dataclasses.replace(
            defn, flier=flier, name=name or f"{self.reference.name}-{self.material.replace('+', '-')}-design",
            description=f"co-designed with flapopt.design.wing_design ({self.material}: {design})",
            source=f"flapopt.design.wing_design from {self.reference.name}")

    def recheck(self, sol: Solution, *, n_times: int = 1000) -> dict:
        """Rebuild the designed wing from its own definition and re-simulate it; record ``checks["as_built"]``.

        Fresh FE (assembly and eigen-solve, no cache, the map's mesh) of :meth:`definition_at` (design
        "stiffness": of the definition, every ω_k × √κ), all n modes, the definition's own mass properties
        and the fuselage plus two such wings, and CVODES (periodic steady state, ``n_times``
        samples; :func:`flapopt.analysis.wingbeat.evaluate_wingbeat`) on the optimal kinematics. Passes when
        |P_RMS/P_RMS,NLP − 1| ≤ ``power_rtol``, |lift/weight − 1| ≤ ``lift_atol`` and the time-domain
        peak of Σ|q_k| ε_k (FE strains) ≤ f_ε ε_limit (1 + ``strain_rtol``).
        """
        from flapopt.analysis.wingbeat import evaluate_wingbeat

        spec = self.spec
        values = self.design_of(sol)
        defn = self.source.check_definition(values)
        res = self.source.fresh_modes(values)
        zeta = float(sol.parameters["damping_ratio"])
        modes = None if res is None else res.to_modal_data(damping_ratio=zeta)
        wing = Wing(defn.planform, defn.mass_properties(), modes, defn.name)
        body = float(sol.parameters["fuselage_mass"]) + 2.0 * defn.mass_properties().mass
        wb = evaluate_wingbeat(wing, self.kinematics_of(sol), defn.flier.coefficients, body_mass=body,
                               n_times=n_times, added_mass=spec.added_mass)
        s = wb.summary
        peak, deflection = {}, {}
        if res is not None:
            q = wb.series["q"]
            peak["membrane"] = float(np.max(np.abs(q) @ res.membrane_strain_peak))
            if "strut" in self.strain_limits:
                peak["strut"] = float(np.max(np.abs(q) @ res.strut_strain_peak))
            m = defn.mass_properties().mass
            deflection = {"rms_m": float(np.sqrt(np.max(np.sum(q * q, axis=1)) / m)),
                          "peak_m": float(np.max(np.abs(q @ res.nodal_shape.T)))}
        f_eps = float(sol.parameters["strain_limit_factor"])
        strain_ok = all(peak[k] <= f_eps * lim * (1 + spec.strain_rtol) for k, lim in self.strain_limits.items())
        p_nlp = self.power_rms_nlp(sol)
        d_pow = abs(s["power_rms_W"] / p_nlp - 1.0) if p_nlp > 0 else math.inf
        d_lift = abs(s["lift_to_weight"] - 1.0)
        w_nlp = np.asarray(sol.variables.get("omega", []), float).ravel()
        sol.add_check("as_built", bool(d_pow <= spec.power_rtol and d_lift <= spec.lift_atol and strain_ok),
                      power_rtol=spec.power_rtol, lift_atol=spec.lift_atol, strain_rtol=spec.strain_rtol,
                      power_rms_W=s["power_rms_W"], power_rms_nlp_W=p_nlp, lift_to_weight=s["lift_to_weight"],
                      peak_strain=peak, deflection=deflection,
                      natural_frequencies_hz_fe=[] if res is None else res.natural_frequency_hz.tolist(),
                      natural_frequencies_hz_nlp=(w_nlp / 2 / math.pi).tolist(),
                      wing_mass_kg_definition=defn.mass_properties().mass,
                      wing_mass_kg_nlp=float(sol.variables["wing_mass"]),
                      floquet_max_abs_time_domain=s.get("floquet_max_abs", 0.0),
                      fe_elements=None if res is None else res.n_elements)
        return {"wingbeat": wb, "modes": res, "definition": defn, "peak_strain": peak, "deflection": deflection}


def summarise(problem: WingDesignProblem, sol: Solution, *, n_times: int = 1000) -> dict:
    """The co-design's numbers at an optimum, the as-built re-check run (:meth:`WingDesignProblem.recheck`).

    Power, Λ, lift, strains and the Floquet multipliers come from the re-check of the designed wing
    (fresh FE, CVODES), the NLP's own values alongside (``*_nlp``); the verdicts (``success``,
    ``status``, ``active_bounds``, ``reasons``) come with them.
    """
    r = problem.recheck(sol, n_times=n_times)
    s, res, defn = r["wingbeat"].summary, r["modes"], r["definition"]
    P = canonical_harmonic(sol.variables)
    design = {}
    for k, v in problem.design_of(sol).items():
        if k == "natural_frequency":
            design["natural_frequency_hz"] = v / 2 / math.pi
            design["stiffness_factor"] = problem.source.stiffness_factor({k: v})
        else:
            design[f"{k}_m"] = v
            design[f"{k}_um"] = v * 1e6
    mb = defn.mass_breakdown()
    f = sol.parameters["frequency_hz"]
    w1 = float(res.natural_frequency_hz[0]) if res is not None else math.inf
    limits = {k: v * sol.parameters["strain_limit_factor"] for k, v in problem.strain_limits.items()}
    return {
        "material": problem.material,
        "membrane_material": defn.membrane.material.name,
        "strut_material": None if defn.strut is None else defn.strut.material.name,
        "design_kind": problem.design,
        "design": design,
        "natural_frequencies_hz": [] if res is None else res.natural_frequency_hz.tolist(),
        "mode_labels": [] if res is None else list(res.labels),
        "frequency_ratio": f / w1,  # ω/ω₁ (the seed's ≤ 0.3 rule, §5.3); 0 for the rigid wing
        "wing_mass_kg": mb["total"],
        "wing_mass_breakdown_kg": mb,
        "reference_wing_mass_kg": problem.reference.mass_properties().mass,
        "total_mass_kg": float(sol.parameters["fuselage_mass"]) + 2.0 * mb["total"],
        "fuselage_mass_kg": float(sol.parameters["fuselage_mass"]),
        "power_rms_W": s["power_rms_W"],
        "power_rms_rigid_W": s["power_rms_rigid_W"],
        "compliance_ratio": s["compliance_ratio"],
        "power_rms_nlp_W": problem.power_rms_nlp(sol),
        "power_rms_rigid_nlp_W": problem.power_rms_nlp(sol, "power_rigid"),
        "peak_power_per_mass_W_per_kg": s["peak_power_per_mass_W_per_kg"],
        "mean_positive_power_W": s["mean_positive_power_W"],
        "peak_strain": r["peak_strain"],
        "peak_strain_nlp": problem.peak_strain_nlp(sol),
        "strain_limit": limits,
        "strain_margin": {k: 1.0 - r["peak_strain"][k] / limits[k] for k in limits},
        "deflection_rms_m": r["deflection"].get("rms_m", 0.0),
        "deflection_peak_m": r["deflection"].get("peak_m", 0.0),
        "deflection_limit_m": float(sol.parameters["deflection_limit"]) * problem.definition.planform.span,
        "deflection_bound": problem.spec.deflection_bound,
        "peak_deflection_limit_m": float(sol.parameters["peak_deflection_limit"]) * problem.definition.planform.span,
        "deflection_peak_nlp_m": (problem.peak_deflection_nlp(sol) if problem.spec.deflection_bound != "rms"
                                  else None),
        "lift_to_weight": s["lift_to_weight"],
        "floquet_max_abs": s.get("floquet_max_abs", 0.0),
        "floquet_max_abs_collocation": sol.floquet_max_abs,
        "roll_amplitude_deg": math.degrees(P["roll_amplitude"]),
        "pitch_amplitude_deg": math.degrees(P["pitch_amplitude"]),
        "pitch_phase_rad": P["pitch_phase"],
        "deviation_amplitude_deg": math.degrees(P["deviation_amplitude"]),
        "deviation_phase_rad": P["deviation_phase"],
        "status": sol.status,
        "success": sol.success,
        "stable": sol.stable,
        "active_bounds": [f"{a['name']} ({a['side']})" for a in sol.active_bounds],
        "checks": sol.checks,
        "reasons": sol.reasons,
        "warnings": list(sol.warnings),
        "objective": sol.objective,
        "mesh_size_m": problem.source.mesh_size,
        "n_modes": problem.n_modes,
    }
