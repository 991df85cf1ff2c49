"""Which leading-edge strut gives a wing a target fundamental frequency, and what it weighs.

The seed's hover optimum (Table 5.2) wants ω₁ ≈ 83–85 Hz for the Table 5.1 hawkmoth; the
uniform 41 µm plate of §5.2.1 needs E ≈ 774 GPa for that (``docs/fem.md``), and the seed's
conclusion is that the geometry and material of the leading-edge strut, not the membrane
material, should set it. :func:`strut_for_frequency` tests that with the FE of
:mod:`flapopt.fem.wing_modes`: for each strut material it finds the diameter that puts ω₁ at
the target, or shows that none can, with the bound of :func:`rigid_strut_frequency`.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
from scipy import optimize

from flapopt.errors import InputError, check_positive
from flapopt.fem.wing_modes import scales, wing_fe, wing_modes
from flapopt.model.materials import material
from flapopt.model.wing_definition import Strut, WingDefinition

STRUT_MATERIALS = ("cfrp-ud-t300", "insect-vein", "aluminium-6061")


@dataclasses.dataclass(frozen=True)
class StrutResult:
    """One strut material's answer (SI; frequencies in Hz as named).

    Attributes
    ----------
    material : str
    reachable : bool
        Whether a diameter in the searched range puts ω₁ at the target.
    diameter : float or None
        That diameter (m), None if unreachable.
    natural_frequency_hz : float
        ω₁/2π at ``diameter`` (or at the largest diameter tried if unreachable).
    largest_diameter : float
        Largest diameter tried (m): the widest strut that fits the planform or the range cap.
    strut_mass, wing_mass, membrane_mass : float
        kg, at ``diameter`` (or the largest diameter).
    mass_penalty : float
        strut mass / membrane mass (-).
    rigid_strut_hz : float
        Upper bound on ω₁ for any strut of this extent (:func:`rigid_strut_frequency`).
    label : str
        Classification of mode 1 at the result.
    """

    material: str
    reachable: bool
    diameter: float | None
    natural_frequency_hz: float
    largest_diameter: float
    strut_mass: float
    wing_mass: float
    membrane_mass: float
    mass_penalty: float
    rigid_strut_hz: float
    label: str


def with_strut(defn: WingDefinition, material_name: str, diameter: float, *, r_end: float = 0.9,
               section: str = "circular") -> WingDefinition:
    """The definition with a leading-edge strut (root to ``r_end`` R) of a shipped material."""
    if section != "circular":
        raise InputError("the strut study sizes circular struts (section='circular')")
    return defn.with_structure(strut=Strut("circular", material(material_name), diameter=float(diameter),
                                           r_start=0.0, r_end=float(r_end), material_ref=material_name))


def rigid_strut_frequency(defn: WingDefinition, *, mesh_size: float | None = None) -> float:
    """ω₁/2π (Hz) of the membrane clamped along the strut: the limit of an infinitely stiff strut.

    Rayleigh's principle makes it an upper bound on ω₁ for every strut over the same extent, of
    any size and material (deflections with w = ∇w = 0 on the strut leave the strut's strain and
    kinetic energies at zero). It scales as √(E/ρ)·t of the membrane (pure plate).
    """
    if defn.strut is None:
        raise InputError("rigid_strut_frequency needs a wing with a strut (its extent is clamped)")
    fe = wing_fe(defn, mesh_size)
    s = scales(defn)
    lam = fe.leading_edge_clamped(1)[0]
    return math.sqrt(lam * s["D0"] / (s["sigma0"] * fe.span**4)) / (2 * math.pi)


def strut_for_frequency(defn: WingDefinition, target_hz: float, *, materials=STRUT_MATERIALS,
                        r_end: float = 0.9, diameter_range: tuple[float, float] = (20e-6, 3e-3),
                        mesh_size: float | None = None) -> list[StrutResult]:
    """For each strut material, the circular leading-edge strut diameter giving ω₁ = target.

    Parameters
    ----------
    defn : WingDefinition
        The wing (its own strut, if any, is replaced).
    target_hz : float
        Target first natural frequency (Hz).
    materials : sequence of str
        Rows of the shipped materials table.
    r_end : float
        Strut extent, root to ``r_end`` · R.
    diameter_range : (float, float)
        Search range (m); the upper end is cut to the widest strut that fits the planform.
    mesh_size : float, optional
        FE element size (m).

    Returns
    -------
    list of StrutResult
    """
    check_positive("target_hz", target_hz, allow_symbolic=False)
    d_lo, d_hi = (float(v) for v in diameter_range)
    if not 0 < d_lo < d_hi:
        raise InputError(f"diameter_range must be 0 < lo < hi (m), got {diameter_range!r}")
    pf = defn.planform
    r = np.linspace(0.0, r_end * pf.span, 401)
    d_fit = float(np.min(pf.chord(r)))  # the strut must stay inside the planform
    d_hi = min(d_hi, 0.999 * d_fit)
    plain = dataclasses.replace(defn, strut=None)
    membrane_mass = plain.mass_breakdown()["membrane"]
    out = []
    for name in materials:
        def f1(d, name=name):
            res = wing_modes(with_strut(defn, name, d, r_end=r_end), n_modes=1, mesh_size=mesh_size)
            return float(res.natural_frequency_hz[0]), res

        bound = rigid_strut_frequency(with_strut(defn, name, d_lo, r_end=r_end), mesh_size=mesh_size)
        f_hi, res_hi = f1(d_hi)
        reachable = f1(d_lo)[0] <= target_hz <= f_hi
        if reachable:
            u = optimize.brentq(lambda u: f1(math.exp(u))[0] - target_hz, math.log(d_lo), math.log(d_hi),
                                xtol=1e-10, rtol=1e-10)
            d = math.exp(u)
            f, res = f1(d)
        else:
            d, f, res = None, f_hi, res_hi
        wd = with_strut(defn, name, d if d is not None else d_hi, r_end=r_end)
        mb = wd.mass_breakdown()
        out.append(StrutResult(material=name, reachable=reachable, diameter=d, natural_frequency_hz=f,
                               largest_diameter=d_hi, strut_mass=mb["strut"], wing_mass=mb["total"],
                               membrane_mass=membrane_mass, mass_penalty=mb["strut"] / membrane_mass,
                               rigid_strut_hz=bound, label=res.labels[0]))
    return out


def membrane_modulus_for_rigid_strut(defn: WingDefinition, target_hz: float, *, r_end: float = 0.9,
                                     mesh_size: float | None = None) -> float:
    """The membrane E (Pa) whose rigid-strut bound equals the target: E (target / bound)².

    Below it no leading-edge strut of this extent reaches the target (ω of the clamped membrane
    ∝ √E exactly); above it one can (the strut must still be stiff enough).
    """
    d = with_strut(defn, STRUT_MATERIALS[0], 1e-4, r_end=r_end) if defn.strut is None else defn
    bound = rigid_strut_frequency(d, mesh_size=mesh_size)
    return defn.membrane.material.youngs_modulus * (target_hz / bound) ** 2


def hover_strut_study(*, target_hz: float = 83.07, mesh_size: float | None = 2e-3,
                      stiff_membrane_modulus: float = 20e9) -> dict:
    """The numbers of ``docs/validation.md`` ("Wings as built"), for the Table 5.1 hawkmoth.

    Parameters
    ----------
    target_hz : float
        ω₁/2π of the hover optimum (Table 5.2 reproduction: 83.07 Hz).
    mesh_size : float
        FE element size (m).
    stiff_membrane_modulus : float
        Membrane E (Pa) of the second scenario: the upper end of the insect-cuticle range.

    Returns
    -------
    dict with ``plate_modulus_for_target`` (Pa, no strut: the 774 GPa finding at 84.6 Hz),
    ``rigid_strut_hz`` (bound for any strut to 0.9 R on the Table 5.1 membrane),
    ``membrane_modulus_needed`` (Pa), ``membrane_thickness_needed`` (m, at the file's E),
    ``table_5_1_membrane`` and ``stiff_membrane`` (lists of :class:`StrutResult`).
    """
    from flapopt.model.presets import preset_definition

    d = preset_definition("hawkmoth-ch5")
    plain = wing_modes(d, n_modes=1, mesh_size=mesh_size)
    E0 = d.membrane.material.youngs_modulus
    bound = rigid_strut_frequency(with_strut(d, STRUT_MATERIALS[0], 1e-4), mesh_size=mesh_size)
    stiff = d.with_structure(membrane_material=dataclasses.replace(d.membrane.material,
                                                                   youngs_modulus=stiff_membrane_modulus))
    return {
        "target_hz": target_hz,
        "plate_frequency_hz": float(plain.natural_frequency_hz[0]),
        "plate_modulus_for_target": E0 * (target_hz / plain.natural_frequency_hz[0]) ** 2,
        "rigid_strut_hz": bound,
        "membrane_modulus_needed": E0 * (target_hz / bound) ** 2,
        "membrane_thickness_needed": d.membrane.thickness * target_hz / bound,
        "table_5_1_membrane": strut_for_frequency(d, target_hz, mesh_size=mesh_size),
        "stiff_membrane_modulus": stiff_membrane_modulus,
        "stiff_membrane": strut_for_frequency(stiff, target_hz, mesh_size=mesh_size),
    }
