"""What the co-design optimises over: the structure of a wing and its modal data as a CasADi Function.

A *structure source* turns structural design variables into what the modal wing model needs —
ω_k, a_k (Eq. 2.11), the wing mass and inertia (Eq. 4.8) and the peak modal strains of membrane and
strut per unit modal amplitude (Eq. 2.26–2.28) — as one CasADi Function, and turns a design back
into a wing definition (for the fresh-FE re-check and the written file). Two sources:

:class:`MapSource` (``design="structure"``)
    The wing as built: membrane thickness, strut diameter (or any other variables of
    :func:`flapopt.fem.design_map.design_variables`) for a fixed pair of materials of the shipped
    table, through :func:`flapopt.fem.design_map.build_design_map` (FE surrogate, exact derivatives).
:class:`StiffnessSource` (``design="stiffness"``)
    The seed's abstract knob (§5.2.1): the wing's own FE mode shapes with ω₁ free, all moduli
    scaled by one factor (ω ∝ √E exactly, a_k, mass and strains per unit q unchanged).
:class:`RigidSource` (``design="rigid"``)
    The rigid wing with the definition's mass properties: the reference of the power saving.

Material pairs (:data:`MATERIAL_PAIRS`) are the combinations that are built or grown: polymer
films on carbon-fibre or aluminium struts (FWMAV practice; the seed's Ch. 3 test wing is
aluminium) and insect cuticle on a vein. Manufacturing minima (:data:`MANUFACTURING_MINIMUM`) are
assumptions stated in ``docs/conventions.md``.
"""

from __future__ import annotations

import dataclasses
import math

import casadi as ca
import numpy as np

from flapopt.errors import InputError
from flapopt.fem.design_map import (
    UNITS,
    DesignMap,
    build_design_map,
    check_design_variables,
    design_variables,
    sized_definition,
)
from flapopt.fem.strut_study import with_strut
from flapopt.fem.wing_modes import WingModes, wing_modes
from flapopt.model.materials import material
from flapopt.model.wing_definition import WingDefinition

MATERIAL_PAIRS: dict[str, tuple[str, str]] = {
    "mylar+cfrp": ("mylar-pet", "cfrp-ud-t300"),
    "kapton+cfrp": ("kapton-hn", "cfrp-ud-t300"),
    "mylar+aluminium": ("mylar-pet", "aluminium-6061"),
    "kapton+aluminium": ("kapton-hn", "aluminium-6061"),
    "cuticle+vein": ("insect-cuticle", "insect-vein"),
}
"""Membrane / strut pairs of the shipped materials table that make a wing (name -> (membrane, strut))."""

MANUFACTURING_MINIMUM = {"membrane_thickness": {"kapton-hn": 7.5e-6, "mylar-pet": 1.5e-6},
                         "strut_diameter": {"cfrp-ud-t300": 100e-6, "aluminium-6061": 100e-6}}
"""Smallest membrane thickness and strut diameter (m) per material; assumptions (``docs/conventions.md``):
the thinnest Kapton HN (7.5 µm) and Mylar (1.5 µm) films sold, 0.1 mm for carbon-fibre and aluminium
rods. Grown materials (cuticle, vein) have none beyond the design box."""

OUTPUT_NAMES = ("omega", "a", "mass", "inertia", "membrane_strain", "strut_strain", "deflection")
"""The structure Function's outputs; ``deflection`` (n): peak deflection per unit modal amplitude, max over the
wing's points of |φ_k| (1/√kg; :data:`flapopt.fem.design_map.DEFLECTION_OUTPUT`)."""
STRUT_END = 0.9
"""Extent of a strut added to a wing without one (fraction of the span, as the strut study)."""


def material_pair(pair) -> tuple[str, tuple[str, str]]:
    """(name, (membrane, strut)) of a key of :data:`MATERIAL_PAIRS` or a (membrane, strut) pair of table names."""
    from flapopt.model.materials import materials

    if isinstance(pair, str):
        if pair not in MATERIAL_PAIRS:
            raise InputError(f"material pair {pair!r} is not one of {', '.join(MATERIAL_PAIRS)} "
                             "(or give (membrane, strut) names of the materials table)")
        return pair, MATERIAL_PAIRS[pair]
    try:
        mem, st = pair
    except (TypeError, ValueError):
        raise InputError(f"materials must be a pair name or (membrane, strut), got {pair!r}") from None
    table = materials()
    for role, name in (("membrane", mem), ("strut", st)):
        if name not in table:
            raise InputError(f"{role} material {name!r} is not in the materials table ({', '.join(table)})")
    return f"{mem}+{st}", (mem, st)


def with_materials(defn: WingDefinition, membrane: str, strut: str, *, strut_diameter: float | None = None,
                   r_end: float = STRUT_END) -> WingDefinition:
    """The definition with its membrane and strut made of table materials (a circular strut to ``r_end`` R is
    added if it has none; its section and extent are kept otherwise)."""
    mem = dataclasses.replace(defn.membrane, material=material(membrane), material_ref=membrane)
    new = dataclasses.replace(defn, membrane=mem)
    if new.strut is None:
        d = strut_diameter if strut_diameter is not None else 0.01 * defn.planform.span
        return with_strut(new, strut, d, r_end=r_end)
    st = dataclasses.replace(new.strut, material=material(strut), material_ref=strut)
    return dataclasses.replace(new, strut=st)


def default_box(defn: WingDefinition, variables=("membrane_thickness", "strut_diameter")) -> dict:
    """Design box (SI) scaled to the wing: membrane thickness t_ref/3 … 4 t_ref, strut diameter
    0.2 % … 3 % of the span (for the hawkmoth 0.10 … 1.56 mm), other variables ×/÷ 2."""
    cur = check_design_variables(defn, variables)
    R = defn.planform.span
    box = {}
    for k in variables:
        if k == "membrane_thickness":
            box[k] = (cur[k] / 3.0, 4.0 * cur[k])
        elif k == "strut_diameter":
            box[k] = (2e-3 * R, 3e-2 * R)
        else:
            box[k] = (cur[k] / 2.0, cur[k] * 2.0)
    return box


@dataclasses.dataclass
class DesignVariable:
    """One structural decision variable: ``name`` (SI ``unit``), bounds and a start value."""

    name: str
    unit: str
    lower: float
    upper: float
    guess: float

    @property
    def scale(self) -> float:
        return math.sqrt(self.lower * self.upper) if self.lower > 0 else max(abs(self.upper), 1.0)


class MapSource:
    """The wing as built, through a design map (see the module notes).

    Parameters
    ----------
    definition : WingDefinition
        The wing with its materials (and strut) set; its structural values are the map's defaults.
    box : dict
        name -> (lo, hi) (SI) of the design variables; clipped below by :data:`MANUFACTURING_MINIMUM`.
    n_modes : int
    mesh_size : float, optional
        FE element size (m) of the map and of the fresh-FE re-check.
    map_options : dict, optional
        More options of :func:`flapopt.fem.design_map.build_design_map` (``fit_tol``, ``cache``, ...).
    """

    kind = "structure"

    def __init__(self, definition: WingDefinition, box: dict, *, n_modes: int = 2, mesh_size: float | None = None,
                 map_options: dict | None = None):
        self.definition = definition
        mins = _manufacturing_minima(definition)
        clipped = {}
        for k, (lo, hi) in box.items():
            lo = max(float(lo), mins.get(k, 0.0))
            if not lo < float(hi):
                raise InputError(f"design box: {k} upper bound {hi:g} {UNITS.get(k, '')} is below the manufacturing "
                                 f"minimum {lo:g} {UNITS.get(k, '')}")
            clipped[k] = (lo, float(hi))
        cur = design_variables(definition)
        mid = {k: math.sqrt(lo * hi) for k, (lo, hi) in clipped.items()}
        centre = dataclasses.replace(definition) if not mid else sized_definition(definition, mid)
        self.map: DesignMap = build_design_map(centre, clipped, n_modes=n_modes, mesh_size=mesh_size,
                                               **(map_options or {}))
        self.n_modes = n_modes
        self.mesh_size = self.map.mesh_size
        self.variables = [DesignVariable(k, UNITS[k], lo, hi, mid[k]) for k, (lo, hi) in clipped.items()]
        syms = [ca.SX.sym(v.name) for v in self.variables]
        args = {**{k: ca.SX(val) for k, val in cur.items()}, **{v.name: s for v, s in zip(self.variables, syms,
                                                                                            strict=True)}}
        res = self.map.function(**args)
        if self.map.deflection_function is None:
            raise InputError("the design map has no peak-deflection output (saved before it existed): rebuild it")
        w_peak = self.map.deflection_function(**args)["deflection"]
        outs = [res["omega"], res["a"], res["mass"], res["inertia"], res["membrane_strain"], res["strut_strain"],
                w_peak]
        self.function = ca.Function("structure", syms, outs, [v.name for v in self.variables], list(OUTPUT_NAMES))
        self.labels = self.map.labels

    def definition_at(self, values: dict) -> WingDefinition:
        """The wing definition at design values (SI), materials kept by name."""
        return sized_definition(self.definition, values)

    def check_definition(self, values: dict) -> WingDefinition:
        """The definition whose planform and mass properties the re-check uses: the designed wing."""
        return self.definition_at(values)

    def fresh_modes(self, values: dict) -> WingModes:
        """FE modes of the designed wing's definition from a fresh assembly (no cache), on the map's mesh."""
        return wing_modes(self.definition_at(values), n_modes=self.n_modes, mesh_size=self.mesh_size, cache=False)


class StiffnessSource:
    """The wing's own FE modes with ω₁ free (all moduli × κ, ω ∝ √E; see the module notes).

    Parameters
    ----------
    definition : WingDefinition
    bounds_hz : (float, float)
        Bounds of ω₁/2π (Hz).
    n_modes : int
    mesh_size : float, optional
    """

    kind = "stiffness"

    def __init__(self, definition: WingDefinition, bounds_hz: tuple[float, float], *, n_modes: int = 2,
                 mesh_size: float | None = None):
        self.definition = definition
        self.n_modes = n_modes
        self.modes = wing_modes(definition, n_modes=n_modes, mesh_size=mesh_size)
        self.mesh_size = self.modes.mesh_size
        lo, hi = (2 * math.pi * float(b) for b in bounds_hz)
        if not 0 < lo < hi:
            raise InputError(f"natural-frequency bounds must satisfy 0 < lo < hi (Hz), got {bounds_hz!r}")
        w = self.modes.natural_frequency
        self.variables = [DesignVariable("natural_frequency", "rad/s", lo, hi, min(max(w[0], lo), hi))]
        w1 = ca.SX.sym("natural_frequency")
        mp = definition.mass_properties()
        st = self.modes.strut_strain_peak if definition.strut is not None else np.zeros(n_modes)
        outs = [w1 * ca.DM(w / w[0]), ca.DM(self.modes.a.ravel()), ca.DM(mp.mass),
                ca.DM([mp.I_xx, mp.I_yy, mp.I_xy, mp.I_zz]), ca.DM(self.modes.membrane_strain_peak), ca.DM(st),
                ca.DM(np.max(np.abs(self.modes.nodal_shape), axis=0))]
        self.function = ca.Function("structure", [w1], outs, ["natural_frequency"], list(OUTPUT_NAMES))
        self.labels = self.modes.labels

    def stiffness_factor(self, values: dict) -> float:
        """κ = (ω₁/ω₁,ref)²: the factor on every modulus (-)."""
        return (values["natural_frequency"] / self.modes.natural_frequency[0]) ** 2

    def definition_at(self, values: dict) -> WingDefinition:
        """The definition with every modulus × κ (InputError if a modulus leaves the materials' range)."""
        kappa = self.stiffness_factor(values)
        d = self.definition
        mm = d.membrane.material
        mem = dataclasses.replace(d.membrane, material=dataclasses.replace(
            mm, name=f"{mm.name} (E x {kappa:.4g})", youngs_modulus=kappa * mm.youngs_modulus,
            shear_modulus=kappa * mm.shear_modulus, youngs_modulus_range=None), material_ref=None)
        st = d.strut
        if st is not None:
            sm = st.material
            st = dataclasses.replace(st, material=dataclasses.replace(
                sm, name=f"{sm.name} (E x {kappa:.4g})", youngs_modulus=kappa * sm.youngs_modulus,
                shear_modulus=kappa * sm.shear_modulus, youngs_modulus_range=None), material_ref=None)
        return dataclasses.replace(d, membrane=mem, strut=st)

    def check_definition(self, values: dict) -> WingDefinition:
        """The definition (mass properties do not depend on the moduli)."""
        return self.definition

    def fresh_modes(self, values: dict) -> WingModes:
        """Fresh FE modes of the definition (no cache) with every ω_k × √κ (exact: the FE is linear in E)."""
        res = wing_modes(self.definition, n_modes=self.n_modes, mesh_size=self.mesh_size, cache=False)
        return dataclasses.replace(res, natural_frequency=res.natural_frequency * math.sqrt(
            self.stiffness_factor(values)))


class RigidSource:
    """The rigid wing of a definition (no modes, no design variables): mass and inertia only."""

    kind = "rigid"

    def __init__(self, definition: WingDefinition):
        self.definition = definition
        self.n_modes = 0
        self.mesh_size = None
        self.variables: list = []
        mp = definition.mass_properties()
        e = ca.DM(0, 1)
        outs = [e, e, ca.DM(mp.mass), ca.DM([mp.I_xx, mp.I_yy, mp.I_xy, mp.I_zz]), e, e, e]
        self.function = ca.Function("structure", [], outs, [], list(OUTPUT_NAMES))
        self.labels = ()

    def definition_at(self, values: dict) -> WingDefinition:
        return self.definition

    def check_definition(self, values: dict) -> WingDefinition:
        return self.definition

    def fresh_modes(self, values: dict):
        return None


def _manufacturing_minima(defn: WingDefinition) -> dict:
    out = {}
    mref = defn.membrane.material_ref
    if mref in MANUFACTURING_MINIMUM["membrane_thickness"]:
        out["membrane_thickness"] = MANUFACTURING_MINIMUM["membrane_thickness"][mref]
    if defn.strut is not None and defn.strut.material_ref in MANUFACTURING_MINIMUM["strut_diameter"]:
        out["strut_diameter"] = MANUFACTURING_MINIMUM["strut_diameter"][defn.strut.material_ref]
    return out
