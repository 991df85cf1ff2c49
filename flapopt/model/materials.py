"""Wing materials: the shipped table (``flapopt/data/materials.toml``) and user materials.

Every row carries its ``source`` (datasheet or paper) and an ``uncertainty`` note; the table
is for wing membranes (polyimide and PET films, insect cuticle) and struts or veins
(carbon-fibre composite, vein cuticle, aluminium). Values are SI inside
(:class:`Material`); the TOML rows use the units in their key names (GPa, kg/m³, strain as
a fraction).

The seed (§2.3.1, §5.2.1) treats the membrane as uniform and isotropic with E left
arbitrary; its conclusion (Ch. 5) is that the material alone cannot set the fundamental
frequency and that the leading-edge strut (the radial-vein analogue) should. The table
gives the realistic E, ρ and strain limits that such a design is bounded by.
"""

from __future__ import annotations

import dataclasses
import functools
import math
import tomllib
from importlib import resources

from flapopt.errors import InputError

GPA = 1e9

#: Allowed ranges (SI) of material entries: a value outside is a unit slip or a typo.
RANGES = {
    "youngs_modulus": (1e5, 1.2e12),  # Pa: 0.1 MPa (soft films) ... 1200 GPa (diamond)
    "shear_modulus": (1e4, 6e11),
    "poisson_ratio": (0.0, 0.499),
    "density": (10.0, 25000.0),  # kg/m^3
    "strain_limit": (1e-5, 1.0),
}

_KEYS = {"description", "youngs_modulus_gpa", "youngs_modulus_range_gpa", "poisson_ratio", "shear_modulus_gpa",
         "density_kg_m3", "strain_limit", "source", "uncertainty", "name"}
_REQUIRED = ("youngs_modulus_gpa", "poisson_ratio", "density_kg_m3", "strain_limit", "source")


@dataclasses.dataclass(frozen=True)
class Material:
    """A linear-elastic wing material (SI).

    Parameters
    ----------
    name : str
        Key in the shipped table, or a user name.
    youngs_modulus : float
        E (Pa); along the fibre for composites.
    poisson_ratio : float
        ν (-), in [0, 0.5).
    density : float
        ρ (kg/m³).
    strain_limit : float
        Allowed surface strain (-), e.g. the yield strain.
    source : str
        Where the numbers come from.
    shear_modulus : float, optional
        G (Pa) for twisting a strut; default E / (2 (1 + ν)) (isotropic).
    description, uncertainty : str
    youngs_modulus_range : (float, float), optional
        (lo, hi) in Pa where the literature scatters.
    """

    name: str
    youngs_modulus: float
    poisson_ratio: float
    density: float
    strain_limit: float
    source: str
    shear_modulus: float | None = None
    description: str = ""
    uncertainty: str = ""
    youngs_modulus_range: tuple[float, float] | None = None

    def __post_init__(self):
        if self.shear_modulus is None:
            object.__setattr__(self, "shear_modulus", self.youngs_modulus / (2.0 * (1.0 + self.poisson_ratio)))
        where = f"material {self.name!r}"
        for key in ("youngs_modulus", "shear_modulus", "poisson_ratio", "density", "strain_limit"):
            _check_range(f"{where}: {key}", getattr(self, key), *RANGES[key])
        if not isinstance(self.source, str) or not self.source.strip():
            raise InputError(f"{where}: source must be a non-empty string (where do the numbers come from?)")

    def to_dict(self) -> dict:
        """The TOML row (units in the key names), inverse of :func:`material_from_dict`."""
        d = {"name": self.name}
        if self.description:
            d["description"] = self.description
        d["youngs_modulus_gpa"] = in_units(self.youngs_modulus, GPA)
        if self.youngs_modulus_range is not None:
            d["youngs_modulus_range_gpa"] = [in_units(v, GPA) for v in self.youngs_modulus_range]
        d["poisson_ratio"] = self.poisson_ratio
        iso = self.youngs_modulus / (2.0 * (1.0 + self.poisson_ratio))
        if not math.isclose(self.shear_modulus, iso, rel_tol=1e-12):
            d["shear_modulus_gpa"] = in_units(self.shear_modulus, GPA)
        d["density_kg_m3"] = self.density
        d["strain_limit"] = self.strain_limit
        d["source"] = self.source
        if self.uncertainty:
            d["uncertainty"] = self.uncertainty
        return d


def to_si(x, scale: float):
    """x (file units) → SI: divide by 1/scale for scales below 1 (1 mm = x / 1000), else multiply.

    Dividing by an exact power of ten gives the float nearest the decimal value in SI, so
    "500.0" µm reads as the float 500e-6 and writes back as "500.0".
    """
    if scale < 1.0:
        return x / float(round(1.0 / scale))
    return x * scale


def in_units(value: float, scale: float) -> float:
    """The number x in file units with ``to_si(x, scale) == value`` exactly, if one exists.

    Tries ``value / scale`` and its neighbours (one unit in the last place): a definition read
    from a file is written back bit-exactly.
    """
    x = value * float(round(1.0 / scale)) if scale < 1.0 else value / scale
    cand = [x]
    up = down = x
    for _ in range(4):
        up, down = math.nextafter(up, math.inf), math.nextafter(down, -math.inf)
        cand += [up, down]
    for c in cand:
        if to_si(c, scale) == value:
            return c
    return x


def _check_range(what: str, value, lo: float, hi: float) -> None:
    if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
        raise InputError(f"{what} must be a finite number, got {value!r}")
    if not lo <= value <= hi:
        raise InputError(f"{what} = {value!r} is outside [{lo:g}, {hi:g}] (SI); check the units")


def material_from_dict(d: dict, *, name: str | None = None, where: str = "material") -> Material:
    """A :class:`Material` from a TOML row (units in the key names).

    Raises :class:`~flapopt.errors.InputError` naming ``where`` and the key on missing or
    unknown keys and on values out of range.
    """
    if not isinstance(d, dict):
        raise InputError(f"{where} must be a table or the name of a shipped material, got {d!r}")
    unknown = sorted(set(d) - _KEYS)
    if unknown:
        raise InputError(f"{where}: unknown key(s) {', '.join(unknown)}; allowed: {', '.join(sorted(_KEYS))}")
    for k in _REQUIRED:
        if k not in d:
            raise InputError(f"{where}.{k}: missing (required: {', '.join(_REQUIRED)})")
    nm = d.get("name", name)
    if not isinstance(nm, str) or not nm:
        raise InputError(f"{where}.name: a user material needs a non-empty name")

    def num(key, scale=1.0):
        v = d[key]
        if isinstance(v, bool) or not isinstance(v, int | float):
            raise InputError(f"{where}.{key} must be a number, got {v!r}")
        return to_si(float(v), scale)

    rng = d.get("youngs_modulus_range_gpa")
    if rng is not None:
        if (not isinstance(rng, list) or len(rng) != 2 or not all(isinstance(v, int | float) for v in rng)
                or not 0 < rng[0] <= rng[1]):
            raise InputError(f"{where}.youngs_modulus_range_gpa must be [lo, hi] with 0 < lo <= hi, got {rng!r}")
        rng = (to_si(float(rng[0]), GPA), to_si(float(rng[1]), GPA))
    for key in ("source", "description", "uncertainty"):
        if key in d and not isinstance(d[key], str):
            raise InputError(f"{where}.{key} must be a string")
    try:
        return Material(
            name=nm, youngs_modulus=num("youngs_modulus_gpa", GPA), poisson_ratio=num("poisson_ratio"),
            density=num("density_kg_m3"), strain_limit=num("strain_limit"), source=d["source"],
            shear_modulus=num("shear_modulus_gpa", GPA) if "shear_modulus_gpa" in d else None,
            description=d.get("description", ""), uncertainty=d.get("uncertainty", ""), youngs_modulus_range=rng)
    except InputError as exc:
        raise InputError(f"{where}: {exc}") from None


@functools.cache
def materials() -> dict[str, Material]:
    """The shipped table, name → :class:`Material` (read once from ``flapopt/data/materials.toml``)."""
    text = resources.files("flapopt").joinpath("data/materials.toml").read_text(encoding="utf-8")
    table = tomllib.loads(text)
    return {k: material_from_dict(v, name=k, where=f"materials.toml:{k}") for k, v in table.items()}


def material(name: str) -> Material:
    """The shipped material called ``name`` (see :func:`materials`)."""
    table = materials()
    if name not in table:
        raise InputError(f"unknown material {name!r}; shipped materials: {', '.join(table)}")
    return table[name]
