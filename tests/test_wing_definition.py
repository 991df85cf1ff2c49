"""Wing definition files (issue 14): round trip, validation naming the field, materials, mass properties."""

from __future__ import annotations

import math

import numpy as np
import pytest

from flapopt.errors import InputError
from flapopt.model.materials import Material, material, material_from_dict, materials
from flapopt.model.presets import PRESET_FILES, hawkmoth_ch4, insect_from_definition, preset, preset_definition
from flapopt.model.wing import MassProperties, SemiEllipse
from flapopt.model.wing_definition import TabulatedPlanform, section_properties
from flapopt.model.wing_file import (
    definition_to_dict,
    dumps_wing_definition,
    load_wing_definition,
    loads_wing_definition,
    write_wing_definition,
)

FULL = """
format = 1
[wing]
name = "test-wing"
description = "every section used"
source = "tests"
damping_ratio = 0.02

[planform]
kind = "table"
r_mm = [0.0, 10.0, 30.0, 45.0, 50.0]
x_le_mm = [0.0, -1.0, -1.5, -1.0, 0.5]
x_te_mm = [12.0, 17.0, 18.5, 13.0, 4.5]

[membrane]
thickness_um = 25.0
material = "kapton-hn"
spanwise_thickness = { r_over_span = [0.0, 1.0], factor = [1.0, 0.6] }
chordwise_thickness = { x_over_chord = [0.0, 0.5, 1.0], factor = [1.2, 1.0, 0.8] }

[strut]
section = "tube"
diameter_um = 600.0
wall_um = 100.0
r_start_over_span = 0.0
r_end_over_span = 0.8
material = "cfrp-ud-t300"
taper = { r_over_span = [0.0, 1.0], factor = [1.0, 0.5] }

[clamp]
kind = "root-strip"
depth_mm = 1.5

[[point_mass]]
name = "bead"
x_mm = 3.0
y_mm = 5.0
mass_mg = 1.5

[flier]
name = "robot"
source = "tests"
body_mass_mg = 2000.0
flapping_frequency_hz = 30.0

[aero]
lift_max = 1.7
drag_max = 3.3
drag_min = 0.3
rotational_damping = 4.0
fluid_density_kg_m3 = 1.2
"""

MINIMAL = """
[wing]
name = "plate"
[planform]
kind = "semi-ellipse"
span_mm = 50.0
semi_minor_mm = 10.0
[membrane]
thickness_um = 40.0
material = "insect-cuticle"
[flier]
body_mass_mg = 1000.0
flapping_frequency_hz = 25.0
"""


# ---------------------------------------------------------------------------------------------
# Round trip
# ---------------------------------------------------------------------------------------------
def test_round_trip_is_exact(tmp_path):
    d1 = loads_wing_definition(FULL, source="full.toml")
    p = write_wing_definition(d1, tmp_path / "w.toml")
    d2 = load_wing_definition(p)
    assert d2 == d1  # every field, every float to the last bit
    assert dumps_wing_definition(d2) == p.read_text()
    assert d2.digest() == d1.digest()


def test_round_trip_of_inline_material_and_semi_ellipse(tmp_path):
    text = MINIMAL.replace('material = "insect-cuticle"', "").replace(
        "[flier]", '[membrane.material]\nname = "foil"\nyoungs_modulus_gpa = 3.3\npoisson_ratio = 0.31\n'
                   'shear_modulus_gpa = 1.1\ndensity_kg_m3 = 1350.0\nstrain_limit = 0.015\n'
                   'source = "a sheet"\n\n[flier]')
    d1 = loads_wing_definition(text)
    assert d1.membrane.material_ref is None and d1.membrane.material.shear_modulus == pytest.approx(1.1e9, rel=1e-15)
    d2 = load_wing_definition(write_wing_definition(d1, tmp_path / "w.toml"))
    assert d2 == d1


def test_every_shipped_file_round_trips():
    for name in PRESET_FILES:
        d = preset_definition(name)
        assert loads_wing_definition(dumps_wing_definition(d)) == d


def test_units_are_converted_to_si():
    d = loads_wing_definition(FULL)
    assert isinstance(d.planform, TabulatedPlanform)
    assert d.planform.span == pytest.approx(0.05, rel=1e-15)
    assert d.membrane.thickness == pytest.approx(25e-6, rel=1e-15)
    assert d.strut.diameter == pytest.approx(600e-6, rel=1e-15) and d.strut.wall == pytest.approx(1e-4, rel=1e-15)
    assert d.point_masses[0].mass == pytest.approx(1.5e-6, rel=1e-15)
    assert d.flier.body_mass == pytest.approx(2e-3, rel=1e-15)
    assert d.planform.chord(np.array([10e-3]))[0] == pytest.approx(18e-3, rel=1e-12)  # x_te - x_le
    assert d.membrane.material.youngs_modulus == 2.5e9 and d.strut.material.density == 1600.0


# ---------------------------------------------------------------------------------------------
# Validation: every malformed file names FILE:section.key
# ---------------------------------------------------------------------------------------------
def _edit(old, new, base=FULL):
    assert old in base, old
    return base.replace(old, new)


MALFORMED = [
    # missing keys / sections
    (_edit('name = "test-wing"\n', ""), "wing.name", "missing"),
    (_edit("thickness_um = 25.0\n", "", ), "membrane.thickness_um", "missing"),
    (_edit("body_mass_mg = 2000.0\n", ""), "flier.body_mass_mg", "missing"),
    (MINIMAL.replace("[membrane]\nthickness_um = 40.0\nmaterial = \"insect-cuticle\"\n", ""), "membrane",
     "missing section"),
    # unknown keys
    (_edit("damping_ratio = 0.02", "damping_ratio = 0.02\ncolour = \"red\""), "wing.colour", "unknown key"),
    (_edit("[aero]", "[aero]\nlift_min = 0.1"), "aero.lift_min", "unknown key"),
    (_edit('section = "tube"', 'section = "tube"\nlength_mm = 3.0'), "strut.length_mm", "unknown key"),
    # units / ranges
    (MINIMAL.replace("span_mm = 50.0", "span_mm = 0.05"), "planform.span_mm", "outside"),
    (_edit("thickness_um = 25.0", "thickness_um = 25000000.0"), "membrane.thickness_um", "outside"),
    (_edit("flapping_frequency_hz = 30.0", "flapping_frequency_hz = -30.0"), "flier.flapping_frequency_hz",
     "outside"),
    (_edit("damping_ratio = 0.02", "damping_ratio = 1.5"), "wing.damping_ratio", "outside"),
    (_edit('thickness_um = 25.0', 'thickness_um = "thick"'), "membrane.thickness_um", "number"),
    # planform that self-intersects
    (_edit("x_te_mm = [12.0, 17.0, 18.5, 13.0, 4.5]", "x_te_mm = [12.0, 17.0, -2.0, 13.0, 4.5]"),
     "planform.x_te_mm", "self-intersects"),
    (_edit("r_mm = [0.0, 10.0, 30.0, 45.0, 50.0]", "r_mm = [0.0, 10.0, 30.0, 25.0, 50.0]"), "planform.r_mm",
     "increase"),
    (_edit("r_mm = [0.0, 10.0, 30.0, 45.0, 50.0]", "r_mm = [1.0, 10.0, 30.0, 45.0, 50.0]"), "planform.r_mm",
     "root"),
    (_edit("x_te_mm = [12.0, 17.0, 18.5, 13.0, 4.5]", "x_te_mm = [12.0, 17.0, 18.5]"), "planform.x_te_mm",
     "entries"),
    (_edit("x_te_mm = [12.0, 17.0, 18.5, 13.0, 4.5]", "x_te_mm = [12.0, 17.0, -1.5, 13.0, 4.5]"),
     "planform.x_te_mm", "pinches"),
    # strut outside the planform
    (_edit("r_end_over_span = 0.8", "r_end_over_span = 1.2"), "strut.r_end_over_span", "outside the planform"),
    (_edit("diameter_um = 600.0", "diameter_um = 19000.0").replace("wall_um = 100.0", "wall_um = 1000.0"),
     "strut.diameter_um", "leaves the planform"),
    (_edit("wall_um = 100.0", "wall_um = 400.0"), "strut.wall_um", "half the diameter"),
    (_edit('section = "tube"', 'section = "hexagonal"'), "strut.section", "must be one of"),
    (_edit("wall_um = 100.0", "wall_um = 100.0\nwidth_um = 100.0"), "strut.width_um", "does not apply"),
    (_edit("r_start_over_span = 0.0", "r_start_over_span = 0.9"), "strut.r_end_over_span", "must exceed"),
    # materials
    (_edit('material = "kapton-hn"', 'material = "unobtainium"'), "membrane.material", "unknown material"),
    (_edit('material = "kapton-hn"\n', '[membrane.material]\nname = "x"\nyoungs_modulus_gpa = 2.0\n'
                                       'poisson_ratio = 0.3\ndensity_kg_m3 = 1.4\nstrain_limit = 0.02\n'
                                       'source = "?"\n').replace(
        'spanwise_thickness = { r_over_span = [0.0, 1.0], factor = [1.0, 0.6] }\n'
        'chordwise_thickness = { x_over_chord = [0.0, 0.5, 1.0], factor = [1.2, 1.0, 0.8] }\n', ""),
     "membrane.material", "density"),
    # distributions
    (_edit("factor = [1.0, 0.6] }", "factor = [1.0, 0.0] }"), "membrane.spanwise_thickness.factor", "must lie"),
    (_edit("r_over_span = [0.0, 1.0], factor = [1.0, 0.6]", "r_over_span = [0.0, 0.5], factor = [1.0, 0.6]"),
     "membrane.spanwise_thickness.r_over_span", "from 0 to 1"),
    # clamp and point masses
    (_edit('kind = "root-strip"', 'kind = "glued"'), "clamp.kind", "must be one of"),
    (_edit("depth_mm = 1.5", "depth_mm = 80.0"), "clamp.depth_mm", "smaller than the span"),
    (_edit("x_mm = 3.0", "x_mm = 40.0"), "point_mass[0]", "outside the planform"),
    (_edit("format = 1", "format = 7"), "format", "unsupported"),
]


@pytest.mark.parametrize("text, key, message", MALFORMED, ids=[f"{i:02d}-{m[1]}" for i, m in enumerate(MALFORMED)])
def test_malformed_file_names_the_field(text, key, message):
    with pytest.raises(InputError) as exc:
        loads_wing_definition(text, source="wing.toml")
    msg = str(exc.value)
    assert msg.startswith(f"wing.toml:{key}"), msg
    assert message in msg, msg


def test_invalid_toml_and_missing_file(tmp_path):
    with pytest.raises(InputError, match=r"^wing.toml: not valid TOML"):
        loads_wing_definition("[wing\nname=", source="wing.toml")
    with pytest.raises(InputError, match="cannot read"):
        load_wing_definition(tmp_path / "nope.toml")


def test_root_clamp_needs_a_root_chord():
    text = MINIMAL.replace('kind = "semi-ellipse"\nspan_mm = 50.0\nsemi_minor_mm = 10.0',
                           'kind = "table"\nr_mm = [0.0, 50.0]\nx_le_mm = [0.0, 0.0]\nchord_mm = [0.0, 10.0]')
    with pytest.raises(InputError, match=r"^wing.toml:clamp.kind: 'root' needs a non-zero root chord"):
        loads_wing_definition(text, source="wing.toml")
    ok = loads_wing_definition(text + '[clamp]\nkind = "root-strip"\ndepth_mm = 5.0\n')
    assert ok.clamp.depth == 5e-3


# ---------------------------------------------------------------------------------------------
# Materials
# ---------------------------------------------------------------------------------------------
def test_materials_table_rows_have_sources_and_si_values():
    table = materials()
    assert {"kapton-hn", "mylar-pet", "cfrp-ud-t300", "insect-cuticle", "insect-vein"} <= set(table)
    for name, m in table.items():
        assert m.name == name and len(m.source) > 20 and m.uncertainty
        assert 1e8 < m.youngs_modulus < 1e12 and 100 < m.density < 1e4 and 0 < m.strain_limit < 0.1
    k = material("kapton-hn")
    assert k.youngs_modulus == 2.5e9 and k.density == 1420.0  # datasheet values
    assert k.shear_modulus == pytest.approx(2.5e9 / (2 * 1.34), rel=1e-14)  # isotropic G = E/2(1+nu)
    assert material("cfrp-ud-t300").shear_modulus == 7.17e9  # given, not isotropic
    lo, hi = material("insect-cuticle").youngs_modulus_range
    assert lo < material("insect-cuticle").youngs_modulus < hi


def test_material_rows_round_trip_and_are_validated():
    for m in materials().values():
        assert material_from_dict(m.to_dict()) == m
    with pytest.raises(InputError, match="youngs_modulus"):
        Material("x", youngs_modulus=-1.0, poisson_ratio=0.3, density=1000.0, strain_limit=0.01, source="s")
    with pytest.raises(InputError, match="source"):
        Material("x", youngs_modulus=1e9, poisson_ratio=0.3, density=1000.0, strain_limit=0.01, source=" ")
    with pytest.raises(InputError, match="unknown material"):
        material("balsa")


# ---------------------------------------------------------------------------------------------
# Geometry and mass properties, against closed forms
# ---------------------------------------------------------------------------------------------
def test_semi_ellipse_mass_properties_are_the_analytic_ones():
    d = loads_wing_definition(MINIMAL.replace("semi_minor_mm = 10.0", "semi_minor_mm = 10.0\noffset_x_mm = 4.0"))
    sigma = 1200.0 * 40e-6
    R, b, xs = 0.05, 0.01, 0.004
    mp = d.mass_properties()
    assert mp.mass == pytest.approx(sigma * math.pi * R * b / 2, rel=1e-13)
    assert mp.I_xx == pytest.approx(sigma * math.pi * b * R**3 / 8, rel=1e-12)  # ∫ y² dm
    assert mp.I_yy == pytest.approx(sigma * (math.pi * R * b**3 / 8 + xs**2 * math.pi * R * b / 2), rel=1e-12)
    assert mp.I_xy == pytest.approx(sigma * xs * 2 * b * R**2 / 3, rel=1e-12)  # ∫ x y dm = x_s ∫ y c dy


def test_distributions_strut_and_point_masses_add_up():
    d = loads_wing_definition(FULL)
    mb = d.mass_breakdown()
    # strut: rho * A(f) along the leading edge, f = 1 - 0.5 r/R, A ∝ f², arc length by the table's slopes
    st, pf = d.strut, d.planform
    A0 = section_properties("tube", diameter=600e-6, wall=100e-6)["A"]
    r = np.linspace(0.0, 0.8 * pf.span, 200001)
    slope = np.gradient(pf.leading_edge(r), r)
    integrand = 1600.0 * A0 * (1 - 0.5 * r / pf.span) ** 2 * np.sqrt(1 + slope**2)
    assert mb["strut"] == pytest.approx(np.trapezoid(integrand, r), rel=1e-6)
    assert mb["point_masses"] == pytest.approx(1.5e-6, rel=1e-15)
    # membrane: brute-force 2-D midpoint sum of rho t(x, y) over the planform
    ny, nx = 1200, 400
    y = (np.arange(ny) + 0.5) / ny * pf.span
    xi = (np.arange(nx) + 0.5) / nx
    c = pf.chord(y)
    x = pf.leading_edge(y)[:, None] + xi[None, :] * c[:, None]
    t = d.membrane.thickness_at(pf, x, np.broadcast_to(y[:, None], x.shape))
    m_brute = np.sum(1420.0 * t * (c / nx)[:, None]) * pf.span / ny
    assert mb["membrane"] == pytest.approx(m_brute, rel=2e-5)
    assert st.r_end == 0.8 and mb["total"] == pytest.approx(sum(v for k, v in mb.items() if k != "total"))


def test_section_properties_closed_forms():
    c = section_properties("circular", diameter=2.0)
    assert c["I"] == pytest.approx(math.pi / 4) and c["J"] == pytest.approx(math.pi / 2)
    t = section_properties("tube", diameter=2.0, wall=0.5)
    assert t["A"] == pytest.approx(math.pi * (4 - 1) / 4) and t["I"] == pytest.approx(math.pi * 15 / 64)
    r = section_properties("rectangular", width=4.0, thickness=1.0)
    assert r["I"] == pytest.approx(4 / 12)
    assert r["J"] == pytest.approx(4 * (1 - 0.63 / 4 + 0.052 / 4**5) / 3)  # Roark's series
    assert section_properties("rectangular", width=1.0, thickness=4.0)["J"] == pytest.approx(r["J"])


@pytest.mark.parametrize("name", list(PRESET_FILES))
def test_presets_as_definition_files_match_the_seed_tables(name):
    d = preset_definition(name)
    ins = preset(name)
    mp = d.mass_properties()
    # wing mass: Table 4.1/4.2 (47, 0.46, 8.6e-4 mg) from t = m/(rho A); Ch. 5: the seed's rho t A = 46.6 mg
    assert mp.mass == pytest.approx(ins.wing.mass.mass, rel=8e-3 if name == "hawkmoth-ch5" else 1e-4)
    exact = MassProperties.from_planform(ins.wing.planform, mass=mp.mass)
    assert mp.I_xx == pytest.approx(exact.I_xx, rel=1e-3) and mp.I_yy == pytest.approx(exact.I_yy, rel=1e-3)
    assert d.flier.body_mass == ins.body_mass and d.flier.frequency == ins.frequency
    assert d.flier.coefficients == ins.coefficients
    assert isinstance(d.planform, SemiEllipse) and d.strut is None and d.clamp.kind == "root"
    assert d.planform.span == ins.wing.planform.span


def test_insect_from_definition_is_the_preset_flier():
    ins = insect_from_definition(preset_definition("hawkmoth-ch4"))
    ref = hawkmoth_ch4()
    assert ins.body_mass == ref.body_mass and ins.frequency == ref.frequency
    assert ins.kinematics == ref.kinematics and ins.wing.is_rigid
    assert ins.wing.mass.I_xy == pytest.approx(ref.wing.mass.I_xy, rel=1e-4)


def test_with_structure_validates():
    d = loads_wing_definition(FULL)
    d2 = d.with_structure(diameter=500e-6, membrane_thickness=30e-6)
    assert d2.strut.diameter == 500e-6 and d2.membrane.thickness == 30e-6 and d2.digest() != d.digest()
    with pytest.raises(InputError, match="leaves the planform"):
        d.with_structure(diameter=19e-3, wall=1e-3)
    assert definition_to_dict(d2)["strut"]["diameter_um"] == 500.0
