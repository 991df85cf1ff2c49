"""A wing as built: planform, membrane, leading-edge strut, clamp, point masses and its flier.

:class:`WingDefinition` is the in-memory form of a wing definition file (TOML, read and
written by :mod:`flapopt.model.wing_file`). Everything here is SI; the file uses the units in
its key names. The wing is the seed's flat, thin wing (Ch. 2, §5.2.1) in the wing frame (span
along +y from the root, chord along x, leading edge at smaller x), extended to what a built wing has:

* a membrane of thickness ``t(r, ξ) = t₀ f_span(r/R) f_chord(ξ)``, ξ = (x − x_le)/c, and a
  material (E, ν, ρ, strain limit, source) — :class:`Membrane`;
* an optional leading-edge strut (the radial-vein analogue of the seed's conclusion) running
  along the leading edge from ``r_start`` to ``r_end``: a solid rod, a tube or a rectangular
  bar whose section scales along the span with ``taper(r/R)`` — :class:`Strut`;
* a clamp (root edge, root strip or polygon) and point masses.

Mass properties (Eq. 4.8) are integrated here by quadrature over the exact planform, the strut
curve and the point masses (:meth:`WingDefinition.mass_properties`), independently of the
plate FE of :mod:`flapopt.fem.wing_modes`, which is checked against them.

The checks that need the whole wing (:func:`validate_definition`) and the canonical dict
(:func:`definition_to_dict`, the file's layout) are here, not in the file module: a definition
validates and names itself (:meth:`WingDefinition.with_structure`, :meth:`WingDefinition.digest`),
and the file module only reads and writes, so imports run one way (file → definition).
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import math

import numpy as np
from scipy import integrate

from flapopt.errors import InputError
from flapopt.model.aero import AeroCoefficients
from flapopt.model.materials import Material, in_units
from flapopt.model.wing import MassProperties, Planform, SemiEllipse, Wing, check_thin_plate

FORMAT = 1
"""Layout version of a wing definition file and of :func:`definition_to_dict` (the file's dict)."""
MM, UM, MG = 1e-3, 1e-6, 1e-6
"""The file's units (mm, µm, mg) in SI."""

MAX_PLANFORM_STATIONS = 1000
"""Most stations of a tabulated planform. A digitised outline has tens to a few hundred; the
mass-property quadrature costs grow with the square of the count (1000 stations: ≈ 20 s, 10⁵ would
take days), so a larger table is refused before any work (``docs/conventions.md``, *Input files*)."""

SECTIONS = ("circular", "tube", "rectangular")
CLAMPS = ("root", "root-strip", "polygon")

_GL_X, _GL_W = np.polynomial.legendre.leggauss(8)


@dataclasses.dataclass(frozen=True)
class FactorTable:
    """Piecewise-linear factor f(s) on s ∈ [0, 1] (a thickness or section distribution).

    Parameters
    ----------
    s : tuple of float
        Stations, strictly increasing from 0 to 1 (fraction of the span or of the chord).
    factor : tuple of float
        f at the stations, > 0 (multiplies the reference thickness or section size).
    """

    s: tuple[float, ...]
    factor: tuple[float, ...]

    def __call__(self, s) -> np.ndarray:
        return np.interp(np.asarray(s, dtype=float), self.s, self.factor)

    def breakpoints(self, lo: float = 0.0, hi: float = 1.0) -> np.ndarray:
        """Stations inside [lo, hi] together with lo and hi (for piecewise quadrature)."""
        s = np.asarray(self.s)
        return np.unique(np.r_[lo, s[(s > lo) & (s < hi)], hi])


def _piecewise_gauss(f, breaks: np.ndarray) -> float:
    """∫ f over [breaks[0], breaks[-1]], 8-point Gauss–Legendre on each piece (f vectorised)."""
    total = 0.0
    for a, b in zip(breaks[:-1], breaks[1:], strict=True):
        x = 0.5 * (b - a) * _GL_X + 0.5 * (a + b)
        total += 0.5 * (b - a) * float(np.dot(_GL_W, f(x)))
    return total


@dataclasses.dataclass(frozen=True)
class TabulatedPlanform(Planform):
    """Planform from an outline table: chord c(r) and leading edge x_le(r), linear in between.

    What a wing photo's outline gives: at span stations r_i the leading- and trailing-edge
    positions. ``r`` starts at the root (0) and ends at the tip (R), strictly increasing;
    c ≥ 0, and c > 0 except possibly at the first and last station (a pointed root or tip).

    Parameters
    ----------
    r, chord_values, x_le_values : tuple of float
        Stations (m), chords (m), leading-edge x (m).
    """

    r: tuple[float, ...]
    chord_values: tuple[float, ...]
    x_le_values: tuple[float, ...]

    def __post_init__(self):
        check_planform_stations("r", len(self.r))
        if not len(self.r) == len(self.chord_values) == len(self.x_le_values) or len(self.r) < 2:
            raise InputError(f"a tabulated planform needs r, chord_values and x_le_values of one length >= 2, got "
                             f"{len(self.r)}, {len(self.chord_values)}, {len(self.x_le_values)}")

    @property
    def span(self) -> float:  # type: ignore[override]
        return float(self.r[-1])

    def chord(self, r):
        return np.interp(np.asarray(r, dtype=float), self.r, self.chord_values)

    def leading_edge(self, r):
        return np.interp(np.asarray(r, dtype=float), self.r, self.x_le_values)

    def integrate(self, f) -> float:
        """∫_0^R f(r) dr, Gauss–Legendre on each table segment (exact for polynomials ≤ 15 in r)."""
        return _piecewise_gauss(lambda x: np.array([float(f(np.asarray(v))) for v in x]), np.asarray(self.r))


def check_planform_stations(name: str, n: int) -> None:
    """Refuse a planform table of more than :data:`MAX_PLANFORM_STATIONS` stations (``name`` the key)."""
    if n > MAX_PLANFORM_STATIONS:
        raise InputError(f"{name}: {n} planform stations, more than the {MAX_PLANFORM_STATIONS} allowed "
                         "(resample the outline: a few hundred stations describe any wing)")


def max_chord(planform: Planform) -> float:
    """The largest chord (m): exact for tables, sampled at 401 stations otherwise (as the FE's default mesh)."""
    if isinstance(planform, TabulatedPlanform):
        return float(max(planform.chord_values))
    return float(np.max(planform.chord(np.linspace(0.0, planform.span, 401))))


def check_thin_membrane(defn: WingDefinition, name: str = "membrane.thickness_um",
                        thickness: float | None = None) -> None:
    """The thin-plate limit (:func:`flapopt.model.wing.check_thin_plate`) for a definition's membrane.

    ``thickness`` replaces the reference thickness t₀ (a design value); the distributions'
    largest factors apply either way.
    """
    mem = defn.membrane
    t = mem.max_thickness if thickness is None else mem.max_thickness * float(thickness) / mem.thickness
    check_thin_plate(name, t, defn.planform.span, max_chord(defn.planform))


def leading_edge_slope(planform: Planform, r) -> np.ndarray:
    """dx_le/dr (-) of a planform: exact for semi-ellipses and tables, central differences otherwise."""
    r = np.asarray(r, dtype=float)
    if isinstance(planform, SemiEllipse):
        s = np.clip(r / planform.span, 0.0, 1.0 - 1e-15)
        return planform.semi_minor * s / (planform.span * np.sqrt(1.0 - s * s))
    if isinstance(planform, TabulatedPlanform):
        rr = np.asarray(planform.r)
        slope = np.diff(planform.x_le_values) / np.diff(rr)
        idx = np.clip(np.searchsorted(rr, r, side="right") - 1, 0, slope.size - 1)
        return slope[idx]
    h = 1e-6 * planform.span
    return (planform.leading_edge(r + h) - planform.leading_edge(r - h)) / (2 * h)


@dataclasses.dataclass(frozen=True)
class Membrane:
    """The wing membrane: reference thickness t₀ (m), material, optional distributions.

    ``t(r, ξ) = t₀ · spanwise(r/R) · chordwise(ξ)`` with ξ = (x − x_le(r)) / c(r) ∈ [0, 1].
    ``material_ref`` is the shipped-table name when the file named the material (the writer
    writes the name back), ``None`` for an inline material.
    """

    thickness: float
    material: Material
    spanwise: FactorTable | None = None
    chordwise: FactorTable | None = None
    material_ref: str | None = None

    def thickness_at(self, planform: Planform, x, y) -> np.ndarray:
        """t(x, y) (m) at points of the planform (shape of x)."""
        x, y = np.asarray(x, dtype=float), np.asarray(y, dtype=float)
        t = np.full(np.broadcast(x, y).shape, self.thickness)
        if self.spanwise is not None:
            t = t * self.spanwise(y / planform.span)
        if self.chordwise is not None:
            c = np.maximum(planform.chord(y), 1e-300)
            t = t * self.chordwise(np.clip((x - planform.leading_edge(y)) / c, 0.0, 1.0))
        return t

    def shape_at(self, planform: Planform, x, y) -> np.ndarray:
        """t / t₀ (-)."""
        return self.thickness_at(planform, x, y) / self.thickness

    @property
    def max_thickness(self) -> float:
        """The largest thickness anywhere (m): t₀ × the largest factors (the tables are piecewise linear)."""
        t = self.thickness
        for table in (self.spanwise, self.chordwise):
            if table is not None:
                t *= max(table.factor)
        return float(t)


@dataclasses.dataclass(frozen=True)
class Strut:
    """A leading-edge strut (radial-vein analogue), modelled as an Euler–Bernoulli beam with
    Saint-Venant torsion lying on the leading edge of the membrane.

    Parameters
    ----------
    section : {"circular", "tube", "rectangular"}
    material : Material
    diameter : float, optional
        Outer diameter d (m): circular and tube.
    wall : float, optional
        Wall thickness (m) of the tube, 0 < wall ≤ d/2.
    width, thickness : float, optional
        Rectangular bar: width in the wing plane and thickness normal to it (m).
    r_start, r_end : float
        Extent along the span as fractions of R, 0 ≤ r_start < r_end ≤ 1.
    taper : FactorTable, optional
        Factor on every section dimension along the span (s = r/R); EI, GJ ∝ f⁴, m' ∝ f².
    material_ref : str, optional
        Shipped-table name of the material if the file named it.

    Notes
    -----
    Section properties at factor 1 (bending out of the wing plane): circular A = πd²/4,
    I = πd⁴/64, J = 2I; tube with d_i = d − 2 wall: A = π(d² − d_i²)/4, I = π(d⁴ − d_i⁴)/64, J = 2I;
    rectangle w × h: A = wh, I = wh³/12, J = β a b³ with a = max(w, h), b = min(w, h),
    β = (1 − 0.630 b/a + 0.052 (b/a)⁵)/3 (Roark's thin-rectangle series). Torsional stiffness
    GJ uses the material's shear modulus (G12 for fibre composites).
    """

    section: str
    material: Material
    diameter: float | None = None
    wall: float | None = None
    width: float | None = None
    thickness: float | None = None
    r_start: float = 0.0
    r_end: float = 1.0
    taper: FactorTable | None = None
    material_ref: str | None = None

    # -- section at factor 1 ------------------------------------------------------------
    def section_properties(self) -> dict[str, float]:
        """A (m²), I (m⁴), J (m⁴), footprint width in the plane (m) and depth normal to it (m)."""
        return section_properties(self.section, diameter=self.diameter, wall=self.wall, width=self.width,
                                  thickness=self.thickness)

    @property
    def bending_stiffness(self) -> float:
        """EI at taper factor 1 (N·m²)."""
        return self.material.youngs_modulus * self.section_properties()["I"]

    @property
    def torsional_stiffness(self) -> float:
        """GJ at taper factor 1 (N·m²)."""
        return self.material.shear_modulus * self.section_properties()["J"]

    @property
    def line_mass(self) -> float:
        """m' = ρA at taper factor 1 (kg/m)."""
        return self.material.density * self.section_properties()["A"]

    def factor(self, s) -> np.ndarray:
        """Section scale factor f(r/R) (-)."""
        s = np.asarray(s, dtype=float)
        return np.ones_like(s) if self.taper is None else self.taper(s)


def section_properties(section: str, *, diameter=None, wall=None, width=None, thickness=None) -> dict:
    """Area A (m²), second moment I (m⁴) about the in-plane axis, torsion constant J (m⁴),
    in-plane footprint width and out-of-plane depth (m) of a strut section (see :class:`Strut`).

    Works on floats and on CasADi symbols (the design map differentiates through it).
    """
    pi = math.pi
    if section == "circular":
        d = diameter
        return {"A": pi * d**2 / 4, "I": pi * d**4 / 64, "J": pi * d**4 / 32, "width": d, "depth": d}
    if section == "tube":
        d, di = diameter, diameter - 2 * wall
        return {"A": pi * (d**2 - di**2) / 4, "I": pi * (d**4 - di**4) / 64, "J": pi * (d**4 - di**4) / 32,
                "width": d, "depth": d}
    if section == "rectangular":
        w, h = width, thickness
        if isinstance(w, int | float) and isinstance(h, int | float):
            a, b = (w, h) if w >= h else (h, w)
        else:  # CasADi symbols: the longer and the shorter side by fmax/fmin
            import casadi as ca
            a, b = ca.fmax(w, h), ca.fmin(w, h)
        beta = (1.0 - 0.630 * b / a + 0.052 * (b / a) ** 5) / 3.0
        return {"A": w * h, "I": w * h**3 / 12, "J": beta * a * b**3, "width": w, "depth": h}
    raise InputError(f"strut section must be one of {', '.join(SECTIONS)}; got {section!r}")


@dataclasses.dataclass(frozen=True)
class Clamp:
    """What is clamped: ``"root"`` (the edge y = 0), ``"root-strip"`` (all of y ≤ depth, m) or
    ``"polygon"`` (the region inside ``polygon`` (V, 2), m). See :mod:`flapopt.fem.plate`."""

    kind: str = "root"
    depth: float | None = None
    polygon: tuple[tuple[float, float], ...] | None = None

    def region(self, planform: Planform):
        """``"root"`` or the clamp polygon (V, 2) in m for :func:`flapopt.fem.plate.modal_analysis`."""
        if self.kind == "root":
            return "root"
        if self.kind == "polygon":
            return np.asarray(self.polygon, dtype=float)
        r = np.linspace(0.0, planform.span, 401)
        lo = float(np.min(planform.leading_edge(r)))
        hi = float(np.max(planform.trailing_edge(r)))
        pad = 0.1 * (hi - lo) + 1e-3 * planform.span
        return np.array([[lo - pad, -pad], [hi + pad, -pad], [hi + pad, self.depth], [lo - pad, self.depth]])


@dataclasses.dataclass(frozen=True)
class PointMass:
    """A concentrated mass (kg) at (x, y) (m) on the wing, e.g. a sensor or a glue joint."""

    x: float
    y: float
    mass: float
    name: str = ""


@dataclasses.dataclass(frozen=True)
class Flier:
    """The insect or robot the wing belongs to: body mass (kg, total), flapping frequency (Hz)."""

    body_mass: float
    frequency: float
    coefficients: AeroCoefficients = dataclasses.field(default_factory=AeroCoefficients)
    name: str = ""
    source: str = ""


@dataclasses.dataclass(frozen=True)
class WingDefinition:
    """One wing as built and its flier (SI). Read and write with :mod:`flapopt.model.wing_file`.

    Parameters
    ----------
    name : str
    planform : SemiEllipse or TabulatedPlanform
    membrane : Membrane
    flier : Flier
    strut : Strut, optional
    clamp : Clamp
    point_masses : tuple of PointMass
    damping_ratio : float
        Modal damping ζ (-) given to every mode (Table 5.1: 0.01).
    description, source : str
    """

    name: str
    planform: Planform
    membrane: Membrane
    flier: Flier
    strut: Strut | None = None
    clamp: Clamp = dataclasses.field(default_factory=Clamp)
    point_masses: tuple[PointMass, ...] = ()
    damping_ratio: float = 0.01
    description: str = ""
    source: str = ""

    # -- geometry ------------------------------------------------------------------------
    def areal_density(self, x, y) -> np.ndarray:
        """σ(x, y) = ρ t(x, y) of the membrane (kg/m²)."""
        return self.membrane.material.density * self.membrane.thickness_at(self.planform, x, y)

    def strut_span(self) -> tuple[float, float]:
        """(r₀, r₁) of the strut in m (``(0, 0)`` without a strut)."""
        if self.strut is None:
            return (0.0, 0.0)
        R = self.planform.span
        return (self.strut.r_start * R, self.strut.r_end * R)

    def strut_curve(self, n: int = 200) -> np.ndarray:
        """Points (n, 2) (m) along the strut's centre line: the leading edge from r₀ to r₁."""
        r0, r1 = self.strut_span()
        r = np.linspace(r0, r1, n)
        return np.c_[self.planform.leading_edge(r), r]

    # -- mass properties (Eq. 4.8) by quadrature, independent of the FE ------------------
    def _membrane_moments(self) -> np.ndarray:
        """(∫1, ∫x², ∫y², ∫xy) σ dA of the membrane (kg, kg·m²)."""
        pf, mem = self.planform, self.membrane
        rho, t0 = mem.material.density, mem.thickness
        xi_breaks = mem.chordwise.breakpoints() if mem.chordwise is not None else np.array([0.0, 1.0])

        def strip(r, k):
            r = float(r)
            c = float(pf.chord(r))
            if c <= 0.0:
                return 0.0
            xl = float(pf.leading_edge(r))
            fs = float(mem.spanwise(r / pf.span)) if mem.spanwise is not None else 1.0

            def g(xi):
                x = xl + xi * c
                fc = mem.chordwise(xi) if mem.chordwise is not None else 1.0
                return fc * (1.0, x * x, r * r, x * r)[k] * np.ones_like(xi)
            return rho * t0 * fs * c * _piecewise_gauss(g, xi_breaks)

        breaks = np.asarray(pf.r) if isinstance(pf, TabulatedPlanform) else np.array([0.0, pf.span])
        if mem.spanwise is not None:
            breaks = np.unique(np.r_[breaks, np.asarray(mem.spanwise.s) * pf.span])
        out = []
        for k in range(4):
            # absolute tolerance on the scale of the mass moment (I_xy may vanish by symmetry)
            tol = 0.0 if k == 0 else 1e-13 * out[0] * pf.span**2
            out.append(sum(_quad_strip(lambda r, k=k: strip(r, k), a, b, pf, tol)
                           for a, b in zip(breaks[:-1], breaks[1:], strict=True)))
        return np.array(out)

    def _strut_moments(self) -> np.ndarray:
        """(∫1, ∫x², ∫y², ∫xy) m' ds along the strut (kg, kg·m²)."""
        if self.strut is None:
            return np.zeros(4)
        pf, st = self.planform, self.strut
        r0, r1 = self.strut_span()
        m0 = st.line_mass

        def f(r, k):
            x = float(pf.leading_edge(r))
            ds = math.sqrt(1.0 + float(leading_edge_slope(pf, r)) ** 2)
            g2 = float(st.factor(r / pf.span)) ** 2
            return m0 * g2 * ds * (1.0, x * x, r * r, x * r)[k]

        pts = []
        if isinstance(pf, TabulatedPlanform):
            pts += [v for v in pf.r if r0 < v < r1]
        if st.taper is not None:
            pts += [v * pf.span for v in st.taper.s if r0 < v * pf.span < r1]
        return np.array([integrate.quad(f, r0, r1, args=(k,), points=sorted(pts) or None, epsabs=0.0,
                                        epsrel=1e-12, limit=400)[0] for k in range(4)])

    def _point_moments(self) -> np.ndarray:
        out = np.zeros(4)
        for p in self.point_masses:
            out += p.mass * np.array([1.0, p.x * p.x, p.y * p.y, p.x * p.y])
        return out

    def mass_breakdown(self) -> dict[str, float]:
        """Masses (kg) of membrane, strut, point masses and the total."""
        mm, ms, mp = self._membrane_moments()[0], self._strut_moments()[0], self._point_moments()[0]
        return {"membrane": float(mm), "strut": float(ms), "point_masses": float(mp), "total": float(mm + ms + mp)}

    def mass_properties(self) -> MassProperties:
        """Mass and inertia about the root O (Eq. 4.8) of membrane + strut + point masses.

        ``I_xx = ∫y² dm``, ``I_yy = ∫x² dm``, ``I_xy = ∫xy dm``, ``I_zz = I_xx + I_yy`` (flat wing;
        the strut's own section inertia about its axis, ~ m' d²/8, is neglected as in the
        Euler–Bernoulli model).
        """
        m, sxx, syy, sxy = self._membrane_moments() + self._strut_moments() + self._point_moments()
        return MassProperties(mass=float(m), I_xx=float(syy), I_yy=float(sxx), I_xy=float(sxy))

    def rigid_wing(self) -> Wing:
        """The rigid :class:`~flapopt.model.wing.Wing` (planform + mass properties, no modes)."""
        return Wing(self.planform, self.mass_properties(), None, self.name, self.source or "wing definition")

    # -- identity ------------------------------------------------------------------------
    def canonical(self) -> dict:
        """A JSON-able dict of every number that defines the wing (for hashing and comparison)."""
        return definition_to_dict(self)

    def digest(self) -> str:
        """SHA-256 of :meth:`canonical` (hex): the cache key of FE results."""
        blob = json.dumps(self.canonical(), sort_keys=True, separators=(",", ":"), default=repr)
        return hashlib.sha256(blob.encode()).hexdigest()

    def with_structure(self, *, membrane_thickness: float | None = None, membrane_material: Material | None = None,
                       strut: Strut | None = None, **strut_changes) -> WingDefinition:
        """A copy with new structural values (SI): membrane thickness or material, a new strut,
        or changed strut fields (``diameter=``, ``wall=``, ``width=``, ``thickness=``, ``material=``)."""
        mem = self.membrane
        if membrane_thickness is not None:
            mem = dataclasses.replace(mem, thickness=float(membrane_thickness))
        if membrane_material is not None:
            mem = dataclasses.replace(mem, material=membrane_material, material_ref=None)
        st = strut if strut is not None else self.strut
        if strut_changes:
            if st is None:
                raise InputError("this wing has no strut to change; pass strut=Strut(...)")
            if "material" in strut_changes:
                strut_changes["material_ref"] = None
            st = dataclasses.replace(st, **strut_changes)
        new = dataclasses.replace(self, membrane=mem, strut=st)
        validate_definition(new)
        return new


# -- checks that need the whole wing, and the canonical dict ------------------------------
def _err(source: str, key: str, msg: str) -> InputError:
    return InputError(f"{source}:{key}: {msg}")


def _inside_planform(pf, x: float, y: float) -> bool:
    if not 0.0 <= y <= pf.span:
        return False
    return float(pf.leading_edge(y)) <= x <= float(pf.trailing_edge(y))


def validate_definition(defn: WingDefinition, *, source: str = "wing definition") -> None:
    """Geometric checks that need the whole wing: strut and point masses inside the planform,
    clamp consistent with the planform. Raises :class:`~flapopt.errors.InputError`."""
    pf = defn.planform
    R = pf.span
    st = defn.strut
    if st is not None:
        sec = section_properties(st.section, diameter=st.diameter, wall=st.wall, width=st.width,
                                 thickness=st.thickness)
        r = np.linspace(st.r_start * R, st.r_end * R, 401)
        need = sec["width"] * st.factor(r / R)
        have = pf.chord(r)
        if np.any(need > have + 1e-15):
            i = int(np.argmax(need - have))
            key = {"circular": "diameter_um", "tube": "diameter_um", "rectangular": "width_um"}[st.section]
            raise _err(source, f"strut.{key}",
                       f"the strut ({need[i] * 1e3:.4g} mm wide) is wider than the local chord {have[i] * 1e3:.4g} mm "
                       f"at r = {r[i] * 1e3:.4g} mm: it leaves the planform (shorten it with r_end_over_span or make "
                       "it thinner)")
    for i, p in enumerate(defn.point_masses):
        if not _inside_planform(pf, p.x, p.y):
            raise _err(source, f"point_mass[{i}]", f"({p.x * 1e3:g}, {p.y * 1e3:g}) mm lies outside the planform")
    check_thin_membrane(defn, f"{source}:membrane.thickness_um")
    if defn.clamp.kind == "root" and float(pf.chord(0.0)) <= 0.0:
        raise _err(source, "clamp.kind", "'root' needs a non-zero root chord; use root-strip or polygon")
    if defn.clamp.kind == "root-strip" and not defn.clamp.depth < R:
        raise _err(source, "clamp.depth_mm", f"must be smaller than the span ({R * 1e3:g} mm)")
    if defn.clamp.kind == "polygon":
        poly = np.asarray(defn.clamp.polygon)
        x, y = poly[:, 0], poly[:, 1]
        area = 0.5 * abs(float(np.dot(x, np.roll(y, -1)) - np.dot(y, np.roll(x, -1))))
        if area <= 0:
            raise _err(source, "clamp.polygon_mm", "polygon has zero area")


def _mm(v):
    return [in_units(float(x), MM) for x in v] if isinstance(v, list | tuple | np.ndarray) else in_units(float(v), MM)


def definition_to_dict(defn: WingDefinition) -> dict:
    """The file's dict (units in key names): what :mod:`flapopt.model.wing_file` writes and
    :meth:`WingDefinition.digest` hashes; :func:`flapopt.model.wing_file.definition_from_dict`
    inverts it exactly.

    It lives beside the definition rather than in the file module so that a definition can name
    itself (:meth:`WingDefinition.canonical`) without importing the reader.
    """
    out: dict = {"format": FORMAT}
    w = {"name": defn.name}
    if defn.description:
        w["description"] = defn.description
    if defn.source:
        w["source"] = defn.source
    w["damping_ratio"] = defn.damping_ratio
    out["wing"] = w
    pf = defn.planform
    if isinstance(pf, SemiEllipse):
        out["planform"] = {"kind": "semi-ellipse", "span_mm": _mm(pf.span), "semi_minor_mm": _mm(pf.semi_minor),
                           "offset_x_mm": _mm(pf.offset_x)}
    elif isinstance(pf, TabulatedPlanform):
        out["planform"] = {"kind": "table", "r_mm": _mm(pf.r), "x_le_mm": _mm(pf.x_le_values),
                           "chord_mm": _mm(pf.chord_values)}
    else:
        raise InputError(f"cannot write a {type(pf).__name__} planform; use SemiEllipse or TabulatedPlanform")
    mem = defn.membrane
    m = {"thickness_um": in_units(mem.thickness, UM), "material": mem.material_ref or mem.material.to_dict()}
    if mem.spanwise is not None:
        m["spanwise_thickness"] = {"r_over_span": list(mem.spanwise.s), "factor": list(mem.spanwise.factor)}
    if mem.chordwise is not None:
        m["chordwise_thickness"] = {"x_over_chord": list(mem.chordwise.s), "factor": list(mem.chordwise.factor)}
    out["membrane"] = m
    st = defn.strut
    if st is not None:
        s = {"section": st.section}
        for k, attr in (("diameter_um", "diameter"), ("wall_um", "wall"), ("width_um", "width"),
                        ("thickness_um", "thickness")):
            if getattr(st, attr) is not None:
                s[k] = in_units(getattr(st, attr), UM)
        s["r_start_over_span"] = st.r_start
        s["r_end_over_span"] = st.r_end
        if st.taper is not None:
            s["taper"] = {"r_over_span": list(st.taper.s), "factor": list(st.taper.factor)}
        s["material"] = st.material_ref or st.material.to_dict()
        out["strut"] = s
    cl = defn.clamp
    out["clamp"] = {"kind": cl.kind}
    if cl.kind == "root-strip":
        out["clamp"]["depth_mm"] = _mm(cl.depth)
    elif cl.kind == "polygon":
        out["clamp"]["polygon_mm"] = [[_mm(x), _mm(y)] for x, y in cl.polygon]
    if defn.point_masses:
        out["point_mass"] = [{"name": p.name, "x_mm": _mm(p.x), "y_mm": _mm(p.y), "mass_mg": in_units(p.mass, MG)}
                             for p in defn.point_masses]
    fl = defn.flier
    out["flier"] = {"name": fl.name, "source": fl.source, "body_mass_mg": in_units(fl.body_mass, MG),
                    "flapping_frequency_hz": fl.frequency}
    c = fl.coefficients
    out["aero"] = {"lift_max": c.lift_max, "drag_max": c.drag_max, "drag_min": c.drag_min,
                   "rotational_damping": c.rotational_damping, "fluid_density_kg_m3": c.fluid_density}
    return out


def _quad_strip(f, a: float, b: float, pf: Planform, epsabs: float = 0.0) -> float:
    """∫_a^b f(r) dr; with a rounded tip at b = R (semi-ellipse) substitute r = R sin θ."""
    if isinstance(pf, SemiEllipse) and b >= pf.span * (1 - 1e-12):
        R = pf.span
        ta = math.asin(min(1.0, a / R))
        val, _ = integrate.quad(lambda th: f(R * math.sin(th)) * R * math.cos(th), ta, 0.5 * math.pi,
                                epsabs=epsabs, epsrel=1e-12, limit=400)
        return val
    val, _ = integrate.quad(f, a, b, epsabs=epsabs, epsrel=1e-12, limit=400)
    return val
