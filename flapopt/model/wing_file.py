"""Wing definition files (TOML): load, validate, write (round trip).

A file describes one wing and its flier; units are in the key names (mm, µm, mg, Hz, GPa,
kg/m³), SI inside (:class:`~flapopt.model.wing_definition.WingDefinition`). Example::

    format = 1

    [wing]
    name = "my-wing"
    source = "outline digitised from a photo"
    damping_ratio = 0.01

    [planform]                      # or kind = "semi-ellipse", span_mm, semi_minor_mm | mean_chord_mm, offset_x_mm
    kind = "table"
    r_mm     = [0.0, 10.0, 30.0, 45.0, 50.0]
    x_le_mm  = [0.0, -1.0, -1.5, -1.0, 0.0]
    chord_mm = [12.0, 18.0, 20.0, 14.0, 4.0]   # or x_te_mm = [...]

    [membrane]
    thickness_um = 25.0
    material = "kapton-hn"          # a row of flapopt/data/materials.toml, or an inline [membrane.material]
    spanwise_thickness = { r_over_span = [0.0, 1.0], factor = [1.0, 0.6] }      # optional
    chordwise_thickness = { x_over_chord = [0.0, 1.0], factor = [1.0, 1.0] }    # optional

    [strut]                         # optional: the leading-edge strut / radial vein
    section = "circular"            # circular (diameter_um) | tube (+ wall_um) | rectangular (width_um, thickness_um)
    diameter_um = 500.0
    r_start_over_span = 0.0
    r_end_over_span = 0.9
    material = "cfrp-ud-t300"
    taper = { r_over_span = [0.0, 0.9], factor = [1.0, 0.5] }                   # optional

    [clamp]
    kind = "root"                   # root | root-strip (depth_mm) | polygon (polygon_mm = [[x, y], ...])

    [[point_mass]]                  # optional, repeatable
    name = "sensor"
    x_mm = 2.0
    y_mm = 10.0
    mass_mg = 1.5

    [flier]
    name = "robot"
    body_mass_mg = 1648.0
    flapping_frequency_hz = 25.0

    [aero]                          # optional, defaults: Table 4.1
    lift_max = 1.8
    drag_max = 3.4
    drag_min = 0.4
    rotational_damping = 5.0
    fluid_density_kg_m3 = 1.29

Every malformed file raises :class:`~flapopt.errors.InputError` with ``FILE:section.key``,
what is wrong and what is allowed: missing or unknown keys, wrong types, values out of their
plausible range (a unit slip: a span of 0.05 "mm"), a planform that self-intersects (x_le >
x_te, radii not increasing), a strut or point mass outside the planform.
"""

from __future__ import annotations

import math
import pathlib

import numpy as np

from flapopt.errors import InputError
from flapopt.inputs import loads_toml, read_input_text
from flapopt.model.aero import AeroCoefficients
from flapopt.model.materials import Material, material_from_dict, materials, to_si
from flapopt.model.wing import SemiEllipse
from flapopt.model.wing_definition import (
    CLAMPS,
    FORMAT,
    MG,
    MM,
    SECTIONS,
    UM,
    Clamp,
    FactorTable,
    Flier,
    Membrane,
    PointMass,
    Strut,
    TabulatedPlanform,
    WingDefinition,
    check_planform_stations,
    definition_to_dict,
    validate_definition,
)
from flapopt.outputs import write_text_output

#: Plausible ranges, in the file's units. A value outside is almost always a unit slip.
RANGES = {
    "span_mm": (0.3, 5000.0), "semi_minor_mm": (0.01, 5000.0), "mean_chord_mm": (0.01, 5000.0),
    "offset_x_mm": (-5000.0, 5000.0), "thickness_um": (0.05, 20000.0), "diameter_um": (1.0, 50000.0),
    "wall_um": (0.1, 25000.0), "width_um": (1.0, 50000.0), "depth_mm": (1e-3, 5000.0),
    "mass_mg": (1e-6, 1e7), "body_mass_mg": (1e-3, 1e8), "flapping_frequency_hz": (0.1, 2000.0),
    "damping_ratio": (0.0, 0.99), "factor": (1e-3, 1e3), "lift_max": (0.0, 20.0), "drag_max": (0.0, 20.0),
    "drag_min": (0.0, 20.0), "rotational_damping": (0.0, 50.0), "fluid_density_kg_m3": (0.0, 2000.0),
}

_SECTIONS_KEYS = {
    "": {"format", "wing", "planform", "membrane", "strut", "clamp", "point_mass", "flier", "aero"},
    "wing": {"name", "description", "source", "damping_ratio"},
    "planform.semi-ellipse": {"kind", "span_mm", "semi_minor_mm", "mean_chord_mm", "offset_x_mm"},
    "planform.table": {"kind", "r_mm", "chord_mm", "x_te_mm", "x_le_mm"},
    "membrane": {"thickness_um", "material", "spanwise_thickness", "chordwise_thickness"},
    "strut": {"section", "diameter_um", "wall_um", "width_um", "thickness_um", "r_start_over_span",
              "r_end_over_span", "taper", "material"},
    "clamp": {"kind", "depth_mm", "polygon_mm"},
    "point_mass": {"name", "x_mm", "y_mm", "mass_mg"},
    "flier": {"name", "source", "body_mass_mg", "flapping_frequency_hz"},
    "aero": {"lift_max", "drag_max", "drag_min", "rotational_damping", "fluid_density_kg_m3"},
}
_SECTION_DIMS = {"circular": ("diameter_um",), "tube": ("diameter_um", "wall_um"),
                 "rectangular": ("width_um", "thickness_um")}


class _Ctx:
    """Names the file and the key in every message."""

    def __init__(self, source: str):
        self.source = source

    def err(self, key: str, msg: str) -> InputError:
        return InputError(f"{self.source}:{key}: {msg}")

    def table(self, d, key: str, *, required: bool = True) -> dict | None:
        if key not in d:
            if required:
                raise self.err(key, "missing section")
            return None
        if not isinstance(d[key], dict):
            raise self.err(key, f"must be a table, got {type(d[key]).__name__}")
        return d[key]

    def keys(self, d: dict, where: str, allowed_set: str) -> None:
        unknown = sorted(set(d) - _SECTIONS_KEYS[allowed_set])
        if unknown:
            raise self.err(f"{where}.{unknown[0]}" if where else unknown[0],
                           f"unknown key; allowed here: {', '.join(sorted(_SECTIONS_KEYS[allowed_set]))}")

    def number(self, d: dict, key: str, where: str, *, default=None, range_key: str | None = None,
               required: bool = True) -> float | None:
        full = f"{where}.{key}" if where else key
        if key not in d:
            if default is not None or not required:
                return default
            raise self.err(full, "missing (required)")
        v = d[key]
        if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v):
            raise self.err(full, f"must be a finite number, got {v!r}")
        lo, hi = RANGES[range_key or key]
        if not lo <= v <= hi:
            raise self.err(full, f"= {v!r} is outside [{lo:g}, {hi:g}]; check the units (the key says them)")
        return float(v)

    def string(self, d: dict, key: str, where: str, default: str = "") -> str:
        v = d.get(key, default)
        if not isinstance(v, str):
            raise self.err(f"{where}.{key}", f"must be a string, got {v!r}")
        return v

    def array(self, d: dict, key: str, where: str, n: int | None = None) -> np.ndarray:
        full = f"{where}.{key}"
        if key not in d:
            raise self.err(full, "missing (required)")
        v = d[key]
        if not isinstance(v, list) or not all(isinstance(e, int | float) and not isinstance(e, bool) for e in v):
            raise self.err(full, f"must be a list of numbers, got {v!r}")
        a = np.asarray(v, dtype=float)
        if not np.all(np.isfinite(a)):
            raise self.err(full, "must be finite")
        if n is not None and a.size != n:
            raise self.err(full, f"must have {n} entries (one per station), got {a.size}")
        return a


# ---------------------------------------------------------------------------------------------
# Reading
# ---------------------------------------------------------------------------------------------
def load_wing_definition(path, *, name: str = "wing file") -> WingDefinition:
    """Read and validate a wing definition file (TOML).

    The file is read under the rules of :mod:`flapopt.inputs`: a regular file (a FIFO or a device
    is refused before anything is read), UTF-8 (a UTF-16 file or a Latin-1 byte is refused naming
    the line and the byte offset), nesting bounded, no duplicate keys, no ``nan``/``inf``.

    Parameters
    ----------
    path : str or os.PathLike
    name : str
        What the file is, for the messages that concern the file as a whole ("--wing").
    """
    p = pathlib.Path(path)
    return loads_wing_definition(read_input_text(name, p), source=str(p))


def loads_wing_definition(text: str, *, source: str = "<string>") -> WingDefinition:
    """Parse and validate a wing definition from TOML text (``source`` names it in errors)."""
    data = loads_toml(source, text)
    return definition_from_dict(data, source=source)


def _factor_table(ctx: _Ctx, d, where: str, s_key: str) -> FactorTable | None:
    if d is None:
        return None
    if not isinstance(d, dict):
        raise ctx.err(where, f"must be an inline table {{ {s_key} = [...], factor = [...] }}")
    unknown = sorted(set(d) - {s_key, "factor"})
    if unknown:
        raise ctx.err(f"{where}.{unknown[0]}", f"unknown key; allowed: {s_key}, factor")
    s = ctx.array(d, s_key, where)
    f = ctx.array(d, "factor", where, n=s.size)
    if s.size < 2 or abs(s[0]) > 1e-12 or abs(s[-1] - 1.0) > 1e-12 or np.any(np.diff(s) <= 0):
        raise ctx.err(f"{where}.{s_key}", f"must increase strictly from 0 to 1 (at least 2 stations), got {s.tolist()}")
    lo, hi = RANGES["factor"]
    if np.any(f < lo) or np.any(f > hi):
        raise ctx.err(f"{where}.factor", f"must lie in [{lo:g}, {hi:g}], got {f.tolist()}")
    return FactorTable(tuple(s.tolist()), tuple(f.tolist()))


def _material(ctx: _Ctx, v, where: str) -> tuple[Material, str | None]:
    if isinstance(v, str):
        table = materials()
        if v not in table:
            raise ctx.err(where, f"unknown material {v!r}; shipped: {', '.join(table)} (or give an inline table)")
        return table[v], v
    if isinstance(v, dict):
        try:
            return material_from_dict(v, where=f"{ctx.source}:{where}"), None
        except InputError as exc:
            raise InputError(str(exc)) from None
    raise ctx.err(where, "missing or not a material name / inline table")


def _planform(ctx: _Ctx, d: dict):
    kind = d.get("kind")
    if kind not in ("semi-ellipse", "table"):
        raise ctx.err("planform.kind", f"must be 'semi-ellipse' or 'table', got {kind!r}")
    ctx.keys(d, "planform", f"planform.{kind}")
    if kind == "semi-ellipse":
        R = to_si(ctx.number(d, "span_mm", "planform"), MM)
        has_b, has_c = "semi_minor_mm" in d, "mean_chord_mm" in d
        if has_b == has_c:
            raise ctx.err("planform.semi_minor_mm", "give exactly one of semi_minor_mm or mean_chord_mm")
        b = to_si(ctx.number(d, "semi_minor_mm", "planform") if has_b
                  else 2.0 * ctx.number(d, "mean_chord_mm", "planform") / math.pi, MM)
        xs = to_si(ctx.number(d, "offset_x_mm", "planform", default=0.0), MM)
        return SemiEllipse(R, b, xs)
    if isinstance(d.get("r_mm"), list):  # before any array is built: the count is the cost
        check_planform_stations(f"{ctx.source}:planform.r_mm", len(d["r_mm"]))
    r = ctx.array(d, "r_mm", "planform")
    if r.size < 2:
        raise ctx.err("planform.r_mm", "needs at least 2 stations (root and tip)")
    xl = ctx.array(d, "x_le_mm", "planform", n=r.size)
    if ("chord_mm" in d) == ("x_te_mm" in d):
        raise ctx.err("planform.chord_mm", "give exactly one of chord_mm or x_te_mm")
    if "chord_mm" in d:
        c = ctx.array(d, "chord_mm", "planform", n=r.size)
        bad_key = "chord_mm"
    else:
        c = ctx.array(d, "x_te_mm", "planform", n=r.size) - xl
        bad_key = "x_te_mm"
    if abs(r[0]) > 1e-12:
        raise ctx.err("planform.r_mm", f"must start at the root, r = 0 (got {r[0]!r})")
    if np.any(np.diff(r) <= 0):
        i = int(np.argmax(np.diff(r) <= 0))
        raise ctx.err("planform.r_mm", f"radius must increase strictly (r[{i + 1}] = {r[i + 1]!r} <= r[{i}] = "
                                       f"{r[i]!r}): the outline would fold over itself")
    lo, hi = RANGES["span_mm"]
    if not lo <= r[-1] <= hi:
        raise ctx.err("planform.r_mm", f"tip radius {r[-1]!r} mm is outside [{lo:g}, {hi:g}]; check the units")
    if np.any(c < 0):
        i = int(np.argmax(c < 0))
        raise ctx.err(f"planform.{bad_key}", f"x_le > x_te at r = {r[i]!r} mm (chord {c[i]!r} mm): the planform "
                                             "self-intersects; the leading edge is the edge at smaller x")
    if np.any(c[1:-1] <= 0):
        i = 1 + int(np.argmax(c[1:-1] <= 0))
        raise ctx.err(f"planform.{bad_key}", f"zero chord at the inner station r = {r[i]!r} mm pinches the "
                                             "outline into two pieces")
    if c.max() > 10 * r[-1] or c.max() <= 0:
        raise ctx.err(f"planform.{bad_key}", f"chords {c.tolist()} mm are implausible for a {r[-1]} mm span")
    return TabulatedPlanform(tuple(to_si(r, MM).tolist()), tuple(to_si(c, MM).tolist()),
                             tuple(to_si(xl, MM).tolist()))


def definition_from_dict(data: dict, *, source: str = "<dict>") -> WingDefinition:
    """Validate a parsed TOML dict and build the :class:`WingDefinition` (errors name ``source:key``)."""
    ctx = _Ctx(source)
    if not isinstance(data, dict):
        raise InputError(f"{source}: a wing definition must be a TOML table")
    ctx.keys(data, "", "")
    fmt = data.get("format", FORMAT)
    if fmt != FORMAT:
        raise ctx.err("format", f"unsupported format {fmt!r}; this flapopt reads format {FORMAT}")
    wing = ctx.table(data, "wing")
    ctx.keys(wing, "wing", "wing")
    name = ctx.string(wing, "name", "wing")
    if not name:
        raise ctx.err("wing.name", "missing (required, a non-empty string)")
    zeta = ctx.number(wing, "damping_ratio", "wing", default=0.01)

    pf = _planform(ctx, ctx.table(data, "planform"))

    mem_d = ctx.table(data, "membrane")
    ctx.keys(mem_d, "membrane", "membrane")
    mat, ref = _material(ctx, mem_d.get("material"), "membrane.material")
    membrane = Membrane(
        thickness=to_si(ctx.number(mem_d, "thickness_um", "membrane"), UM), material=mat, material_ref=ref,
        spanwise=_factor_table(ctx, mem_d.get("spanwise_thickness"), "membrane.spanwise_thickness", "r_over_span"),
        chordwise=_factor_table(ctx, mem_d.get("chordwise_thickness"), "membrane.chordwise_thickness",
                                "x_over_chord"))

    strut = None
    st_d = ctx.table(data, "strut", required=False)
    if st_d is not None:
        ctx.keys(st_d, "strut", "strut")
        sec = st_d.get("section")
        if sec not in SECTIONS:
            raise ctx.err("strut.section", f"must be one of {', '.join(SECTIONS)}, got {sec!r}")
        dims = {}
        for k in ("diameter_um", "wall_um", "width_um", "thickness_um"):
            if k in st_d and k not in _SECTION_DIMS[sec]:
                raise ctx.err(f"strut.{k}", f"does not apply to a {sec} section (it takes "
                                            f"{', '.join(_SECTION_DIMS[sec])})")
        for k in _SECTION_DIMS[sec]:
            rk = "width_um" if k == "thickness_um" else k
            dims[k] = to_si(ctx.number(st_d, k, "strut", range_key=rk), UM)
        if sec == "tube" and not dims["wall_um"] <= 0.5 * dims["diameter_um"]:
            raise ctx.err("strut.wall_um", f"wall {dims['wall_um'] / UM:g} um exceeds half the diameter "
                                           f"({dims['diameter_um'] / UM / 2:g} um)")
        smat, sref = _material(ctx, st_d.get("material"), "strut.material")
        r0 = _fraction(ctx, st_d, "r_start_over_span", 0.0)
        r1 = _fraction(ctx, st_d, "r_end_over_span", 1.0)
        if not r0 < r1:
            raise ctx.err("strut.r_end_over_span", f"must exceed r_start_over_span ({r0:g}), got {r1:g}")
        strut = Strut(section=sec, material=smat, material_ref=sref, r_start=r0, r_end=r1,
                      diameter=dims.get("diameter_um"), wall=dims.get("wall_um"), width=dims.get("width_um"),
                      thickness=dims.get("thickness_um"),
                      taper=_factor_table(ctx, st_d.get("taper"), "strut.taper", "r_over_span"))

    cl_d = ctx.table(data, "clamp", required=False) or {"kind": "root"}
    ctx.keys(cl_d, "clamp", "clamp")
    kind = cl_d.get("kind", "root")
    if kind not in CLAMPS:
        raise ctx.err("clamp.kind", f"must be one of {', '.join(CLAMPS)}, got {kind!r}")
    if kind == "root":
        clamp = Clamp("root")
    elif kind == "root-strip":
        clamp = Clamp("root-strip", depth=to_si(ctx.number(cl_d, "depth_mm", "clamp"), MM))
    else:
        poly = cl_d.get("polygon_mm")
        ok = (isinstance(poly, list) and len(poly) >= 3 and all(isinstance(p, list) and len(p) == 2 and all(
            isinstance(v, int | float) and not isinstance(v, bool) and math.isfinite(v) for v in p) for p in poly))
        if not ok:
            raise ctx.err("clamp.polygon_mm", "must be a list of at least 3 [x, y] points in mm")
        clamp = Clamp("polygon", polygon=tuple((to_si(float(x), MM), to_si(float(y), MM)) for x, y in poly))
    for k in ("depth_mm", "polygon_mm"):
        if k in cl_d and not (k == "depth_mm" and kind == "root-strip" or k == "polygon_mm" and kind == "polygon"):
            raise ctx.err(f"clamp.{k}", f"does not apply to clamp kind {kind!r}")

    pms = data.get("point_mass", [])
    if not isinstance(pms, list) or not all(isinstance(p, dict) for p in pms):
        raise ctx.err("point_mass", "must be an array of tables [[point_mass]]")
    points = []
    for i, p in enumerate(pms):
        where = f"point_mass[{i}]"
        ctx.keys(p, where, "point_mass")
        x = to_si(ctx.number(p, "x_mm", where, range_key="offset_x_mm"), MM)
        y = to_si(ctx.number(p, "y_mm", where, range_key="offset_x_mm"), MM)
        points.append(PointMass(x, y, to_si(ctx.number(p, "mass_mg", where, range_key="mass_mg"), MG),
                                ctx.string(p, "name", where)))

    fl = ctx.table(data, "flier")
    ctx.keys(fl, "flier", "flier")
    ae = ctx.table(data, "aero", required=False) or {}
    ctx.keys(ae, "aero", "aero")
    d0 = AeroCoefficients()
    coeffs = AeroCoefficients(
        lift_max=ctx.number(ae, "lift_max", "aero", default=d0.lift_max),
        drag_max=ctx.number(ae, "drag_max", "aero", default=d0.drag_max),
        drag_min=ctx.number(ae, "drag_min", "aero", default=d0.drag_min),
        rotational_damping=ctx.number(ae, "rotational_damping", "aero", default=d0.rotational_damping),
        fluid_density=ctx.number(ae, "fluid_density_kg_m3", "aero", default=d0.fluid_density))
    flier = Flier(body_mass=to_si(ctx.number(fl, "body_mass_mg", "flier"), MG),
                  frequency=ctx.number(fl, "flapping_frequency_hz", "flier"), coefficients=coeffs,
                  name=ctx.string(fl, "name", "flier"), source=ctx.string(fl, "source", "flier"))

    defn = WingDefinition(name=name, planform=pf, membrane=membrane, flier=flier, strut=strut, clamp=clamp,
                          point_masses=tuple(points), damping_ratio=zeta,
                          description=ctx.string(wing, "description", "wing"),
                          source=ctx.string(wing, "source", "wing"))
    validate_definition(defn, source=source)
    return defn


def _fraction(ctx: _Ctx, d: dict, key: str, default: float) -> float:
    v = d.get(key, default)
    if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v):
        raise ctx.err(f"strut.{key}", f"must be a number, got {v!r}")
    if not 0.0 <= v <= 1.0:
        raise ctx.err(f"strut.{key}", f"= {v!r} puts the strut outside the planform (allowed: [0, 1] of the span)")
    return float(v)


# ---------------------------------------------------------------------------------------------
# Writing
# ---------------------------------------------------------------------------------------------
def _toml_value(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        if not math.isfinite(v):
            raise InputError(f"cannot write the non-finite number {v!r}")
        return repr(v)
    if isinstance(v, str):
        return '"' + v.replace("\\", "\\\\").replace('"', '\\"').replace("\n", "\\n") + '"'
    if isinstance(v, list | tuple):
        return "[" + ", ".join(_toml_value(e) for e in v) + "]"
    if isinstance(v, dict):
        return "{ " + ", ".join(f"{k} = {_toml_value(e)}" for k, e in v.items()) + " }"
    raise InputError(f"cannot write a {type(v).__name__} to TOML")


def dumps_wing_definition(defn: WingDefinition) -> str:
    """The TOML text of a definition (floats written with ``repr``: reading back is exact)."""
    d = definition_to_dict(defn)
    lines = [f"# flapopt wing definition (format {FORMAT}); units are in the key names", f"format = {d.pop('format')}"]
    for section, body in d.items():
        rows = body if isinstance(body, list) else [body]
        for row in rows:
            lines.append("")
            lines.append(f"[[{section}]]" if isinstance(body, list) else f"[{section}]")
            subtables = {}
            for k, v in row.items():
                if isinstance(v, dict) and section in ("membrane", "strut") and k == "material":
                    subtables[k] = v
                else:
                    lines.append(f"{k} = {_toml_value(v)}")
            for k, v in subtables.items():
                lines.append("")
                lines.append(f"[{section}.{k}]")
                lines.extend(f"{kk} = {_toml_value(vv)}" for kk, vv in v.items())
    return "\n".join(lines) + "\n"


def write_wing_definition(defn: WingDefinition, path, *, name: str = "wing definition") -> pathlib.Path:
    """Write ``defn`` as TOML to ``path``; :func:`load_wing_definition` reads back an equal definition.

    Written through :func:`flapopt.outputs.write_text_output`: a regular file whole or not at all
    (temporary file + rename), a device or FIFO written through. A bad path is an
    :class:`~flapopt.errors.InputError`; a write error (a full disk) an ``OSError`` naming the path.
    """
    p = pathlib.Path(path)
    write_text_output(name, p, dumps_wing_definition(defn))
    return p
