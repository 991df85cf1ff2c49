"""FE modes of wing definitions (issue 14): presets against Ritz and closed forms, the strut against
Euler–Bernoulli, point masses, the Table 5.1 strut study and ``flapopt wing show``."""

from __future__ import annotations

import dataclasses
import json
import math

import numpy as np
import pytest
import scipy.linalg
from numpy.polynomial import legendre as Lg
from scipy import optimize

from flapopt.cli import main
from flapopt.errors import InputError
from flapopt.fem.plate import modal_analysis
from flapopt.fem.strut_study import hover_strut_study, rigid_strut_frequency, with_strut
from flapopt.fem.wing_modes import elastic_wing, preset_modal_data, wing_fe, wing_modes
from flapopt.model.presets import PRESET_FILES, preset, preset_definition, shipped_wing_files
from flapopt.model.wing import MassProperties
from flapopt.model.wing_file import loads_wing_definition

BETA_L = (1.8751040687, 4.6940911330)


# ---------------------------------------------------------------------------------------------
# An independent Rayleigh–Ritz solution of the clamped semi-elliptic plate
# ---------------------------------------------------------------------------------------------
def ritz_semi_ellipse(R, b, xs, D, sigma, nu, P=9, nq=40):
    """ω (3,) and a (3, 2) of a root-clamped semi-ellipse by Ritz with w = η² P_i(2η − 1) P_j(ξ).

    η = y/R, ξ = (x − x_s)/b; quadrature η = sin θ (rounded tip), ξ ∈ [−√(1 − η²), √(1 − η²)].
    Exact geometry (no polygon), polynomial trial functions: an upper bound on each ω.
    """
    gt, wt = Lg.leggauss(nq)
    th = 0.25 * math.pi * (gt + 1)
    eta, deta = np.sin(th), np.cos(th) * 0.25 * math.pi * wt
    gx, wx = Lg.leggauss(nq)
    s = np.sqrt(1 - eta**2)
    E = np.repeat(eta, nq)
    X = (s[:, None] * gx[None, :]).ravel()
    W = (deta[:, None] * s[:, None] * wx[None, :]).ravel() * R * b

    def leg(k, t, der=0):
        c = np.zeros(k + 1)
        c[k] = 1
        return Lg.legval(t, Lg.legder(c, der) if der else c)

    rows = []
    for i in range(P + 1):
        for j in range(P + 1 - i):
            u = 2 * E - 1
            pe, pe1, pe2 = leg(i, u), 2 * leg(i, u, 1), 4 * leg(i, u, 2)
            px, px1, px2 = leg(j, X), leg(j, X, 1), leg(j, X, 2)
            g, g1, g2 = E**2 * pe, 2 * E * pe + E**2 * pe1, 2 * pe + 4 * E * pe1 + E**2 * pe2
            rows.append((g * px, g2 * px / R**2, g * px2 / b**2, g1 * px1 / (R * b)))
    w, wyy, wxx, wxy = (np.array([r[k] for r in rows]) for k in range(4))
    K = D * ((1 - nu) * ((wxx * W) @ wxx.T + 2 * (wxy * W) @ wxy.T + (wyy * W) @ wyy.T)
             + nu * (((wxx + wyy) * W) @ (wxx + wyy).T))
    M = sigma * (w * W) @ w.T
    lam, V = scipy.linalg.eigh(K, M, subset_by_index=[0, 2])
    a = sigma * np.stack([(w @ (W * (xs + b * X))) @ V, (w @ (W * R * E)) @ V], axis=1)
    return np.sqrt(lam), a


@pytest.fixture(scope="module")
def preset_modes():
    return {name: wing_modes(preset_definition(name), n_modes=3) for name in PRESET_FILES}


@pytest.mark.parametrize("name", list(PRESET_FILES))
def test_preset_modes_against_ritz_and_mass_against_closed_form(name, preset_modes):
    d = preset_definition(name)
    res = preset_modes[name]
    pf, m, t = d.planform, d.membrane.material, d.membrane.thickness
    D = m.youngs_modulus * t**3 / (12 * (1 - m.poisson_ratio**2))
    w_ritz, a_ritz = ritz_semi_ellipse(pf.span, pf.semi_minor, pf.offset_x, D, m.density * t, m.poisson_ratio)
    # FE on the polygon through the boundary nodes (h = R/27: 0.1 % of the mass cut off at the tip)
    np.testing.assert_allclose(res.natural_frequency / w_ritz, 1.0, atol=4e-3)
    for k in range(3):
        sgn = np.sign(a_ritz[k] @ res.a[k])
        assert np.linalg.norm(res.a[k] - sgn * a_ritz[k]) <= 4e-3 * np.linalg.norm(a_ritz[k])
    assert res.labels == ("bending", "bending", "torsion")
    # whole-wing mass properties: FE mesh vs the analytic semi-ellipse (Eq. 4.8)
    # (the mesh polygon cuts the rounded tip: −0.1 % of the mass, −0.3 % of ∫y² dm, where y² is largest)
    exact = MassProperties.from_planform(pf, areal_density=m.density * t)
    got = res.mass_properties
    for key, rel in (("mass", 2e-3), ("I_xx", 5e-3), ("I_yy", 2e-3), ("I_zz", 5e-3)):
        assert getattr(got, key) == pytest.approx(getattr(exact, key), rel=rel)
        assert getattr(got, key) < getattr(exact, key)  # an inscribed polygon
    assert got.I_xy == pytest.approx(exact.I_xy, rel=3e-3, abs=1e-6 * exact.I_yy)
    assert d.mass_properties().mass == pytest.approx(exact.mass, rel=1e-13)
    assert np.all(res.strut_strain_peak == 0) and np.all(res.membrane_strain_peak > 0)


def test_ritz_gap_closes_under_refinement(preset_modes):
    """The 0.2 % FE/Ritz gap of the hawkmoth is the polygonal boundary: it shrinks with h."""
    d = preset_definition("hawkmoth-ch5")
    pf, m, t = d.planform, d.membrane.material, d.membrane.thickness
    D = m.youngs_modulus * t**3 / 12
    w_ritz, _ = ritz_semi_ellipse(pf.span, pf.semi_minor, pf.offset_x, D, m.density * t, 0.0, P=11, nq=48)
    coarse = abs(preset_modes["hawkmoth-ch5"].natural_frequency[0] / w_ritz[0] - 1)
    fine = abs(wing_modes(d, n_modes=1, mesh_size=1e-3).natural_frequency[0] / w_ritz[0] - 1)
    assert fine < 0.4 * coarse


def test_plain_plate_equals_the_plate_module(preset_modes):
    """Same mesh, independent assembly code (flapopt.fem.plate.modal_analysis)."""
    d = preset_definition("hawkmoth-ch4")
    res = preset_modes["hawkmoth-ch4"]
    m = d.membrane.material
    ref = modal_analysis(d.planform, thickness=d.membrane.thickness, density=m.density,
                         youngs_modulus=m.youngs_modulus, poisson_ratio=m.poisson_ratio, n_modes=3,
                         mesh_size=res.mesh_size)
    np.testing.assert_allclose(res.natural_frequency, ref.natural_frequency, rtol=1e-9)
    np.testing.assert_allclose(res.a, ref.a, rtol=1e-7, atol=1e-10 * np.abs(ref.a).max())
    np.testing.assert_allclose(res.a_nodal, ref.a_nodal, rtol=1e-7, atol=1e-10 * np.abs(ref.a).max())
    np.testing.assert_allclose(res.membrane_strain, ref.nodal_strains(), rtol=1e-6,
                               atol=1e-7 * np.abs(ref.nodal_strains()).max())
    assert res.mass_properties.mass == pytest.approx(ref.mass, rel=1e-12)


def test_preset_modal_data_is_each_preset_s_own(preset_modes):
    seen = []
    for name in PRESET_FILES:
        md = preset_modal_data(name, n_modes=3)
        res = preset_modes[name]
        np.testing.assert_array_equal(md.a, res.a)
        assert md.damping_ratio.tolist() == [0.01] * 3
        mp = preset(name).wing.mass
        # mass-normalised: a_y² ≤ ∫y² dm (Cauchy–Schwarz), and a₁ carries most of it (a bending mode)
        assert 0.8 * mp.I_xx < md.a[0, 1] ** 2 < mp.I_xx * 1.01
        seen.append(md.a[0].tolist())
    assert len({tuple(v) for v in seen}) == len(seen)  # no preset borrows another's mode vector
    scaled = preset_modal_data("bumblebee", natural_frequency_hz=300.0, n_modes=2)
    base = preset_modes["bumblebee"]
    assert scaled.natural_frequency_hz[0] == pytest.approx(300.0, rel=1e-12)
    assert scaled.natural_frequency[1] / scaled.natural_frequency[0] == pytest.approx(
        base.natural_frequency[1] / base.natural_frequency[0], rel=1e-8)
    np.testing.assert_allclose(scaled.a, base.a[:2], rtol=1e-7)


def test_hawkmoth_ch5_fe_mode_is_table_5_1_mode():
    """The file's FE a₁ against the seed's Table 5.1 a₁ = −0.55 √g·cm ê_y (mode sign arbitrary)."""
    w = elastic_wing(preset_definition("hawkmoth-ch5"), natural_frequency_hz=84.6)
    seed = preset("hawkmoth-ch5").wing.modes
    assert abs(w.modes.a[0, 1]) == pytest.approx(abs(seed.a[0, 1]), rel=0.01)
    assert abs(w.modes.a[0, 0]) < 1e-8 * abs(w.modes.a[0, 1])
    assert w.modes.natural_frequency_hz[0] == pytest.approx(84.6, rel=1e-12)


# ---------------------------------------------------------------------------------------------
# Strut: Euler–Bernoulli limit; point mass: the tip-mass cantilever
# ---------------------------------------------------------------------------------------------
STRIP = """
[wing]
name = "strut-strip"
[planform]
kind = "table"
r_mm = [0.0, 20.0]
x_le_mm = [0.0, 0.0]
chord_mm = [0.5, 0.5]
[membrane]
thickness_um = 10.0
material = "kapton-hn"
[strut]
section = "circular"
diameter_um = 300.0
material = "aluminium-6061"
[flier]
body_mass_mg = 100.0
flapping_frequency_hz = 10.0
"""


def _strip_beam(d):
    """EI and line mass of strut + membrane strip moving with it (kg/m), length (m)."""
    mem = d.membrane
    c = 0.5e-3
    EI = d.strut.bending_stiffness + mem.material.youngs_modulus * mem.thickness**3 / 12 * c
    m = d.strut.line_mass + mem.material.density * mem.thickness * c
    return EI, m, d.planform.span


def test_strut_dominated_strip_is_euler_bernoulli():
    """A 0.3 mm aluminium rod on the edge of a 0.5 mm wide, 10 µm film strip: the strut carries
    the bending, the film adds 3.7 % of the line mass and 4e-6 of EI; the film's own hinge modes
    sit above 8 ω₁, so bending couples to them at O(mass ratio × (ω₁/ω_h)²) ~ 1e-4."""
    d = loads_wing_definition(STRIP)
    res = wing_modes(d, n_modes=2, mesh_size=0.25e-3)
    EI, m, L = _strip_beam(d)
    w_eb = BETA_L[0] ** 2 / L**2 * math.sqrt(EI / m)
    assert res.natural_frequency[0] == pytest.approx(w_eb, rel=2e-4)
    bare = BETA_L[0] ** 2 / L**2 * math.sqrt(d.strut.bending_stiffness / d.strut.line_mass)
    assert abs(res.natural_frequency[0] / bare - 1) > 0.015  # the film's mass is seen
    # root strain of the strut: (d/2) W''(0) of the mass-normalised beam mode, ∫ m W² dy = 1
    bL = BETA_L[0]
    sg = (math.cosh(bL) + math.cos(bL)) / (math.sinh(bL) + math.sin(bL))
    y = np.linspace(0.0, L, 40001)
    k = bL / L
    W = np.cosh(k * y) - np.cos(k * y) - sg * (np.sinh(k * y) - np.sin(k * y))
    amp = 1.0 / math.sqrt(m * np.trapezoid(W**2, y))
    assert res.strut_strain_peak[0] == pytest.approx(0.5 * d.strut.diameter * 2 * amp * k * k, rel=5e-4)
    # a_y of the beam mode: ∫ W y m dy
    assert abs(res.a[0, 1]) == pytest.approx(amp * m * np.trapezoid(W * y, y), rel=5e-4)


def test_point_mass_against_tip_mass_cantilever():
    """1 + cos λ cosh λ + λ (M/mL)(cos λ sinh λ − sin λ cosh λ) = 0 for a cantilever with tip mass M."""
    mass_mg = 0.5 * 2700 * math.pi * 0.3e-3**2 / 4 * 20e-3 * 1e6  # half the rod's mass
    text = STRIP + f'[[point_mass]]\nname = "tip"\nx_mm = 0.0\ny_mm = 20.0\nmass_mg = {mass_mg!r}\n'
    d = loads_wing_definition(text)
    res = wing_modes(d, n_modes=1, mesh_size=0.25e-3)
    EI, m, L = _strip_beam(d)
    ratio = d.point_masses[0].mass / (m * L)
    lam = optimize.brentq(lambda x: 1 + math.cos(x) * math.cosh(x)
                          + x * ratio * (math.cos(x) * math.sinh(x) - math.sin(x) * math.cosh(x)), 0.5, 1.875)
    assert res.natural_frequency[0] == pytest.approx(lam**2 / L**2 * math.sqrt(EI / m), rel=5e-4)
    assert d.mass_breakdown()["point_masses"] == pytest.approx(mass_mg * 1e-6, rel=1e-15)
    assert res.mass_properties.mass == pytest.approx(d.mass_properties().mass, rel=1e-9)  # straight edges


def test_square_cantilever_definition_against_leissa():
    """C-F-F-F square, ν = 0.3: λ₁ = ω a² √(ρt/D) = 3.492 (Barton, Leissa NASA SP-160; Ritz, ~0.6 % high)."""
    text = STRIP.replace("r_mm = [0.0, 20.0]", "r_mm = [0.0, 20.0]").replace(
        "chord_mm = [0.5, 0.5]", "chord_mm = [20.0, 20.0]").replace(
        'thickness_um = 10.0\nmaterial = "kapton-hn"', 'thickness_um = 200.0\nmaterial = "aluminium-6061"')
    text = text[:text.index("[strut]")] + text[text.index("[flier]"):]
    d = loads_wing_definition(text.replace("aluminium-6061", "insect-cuticle"))
    res = wing_modes(d, n_modes=2, mesh_size=20e-3 / 12)
    m = d.membrane.material
    D = m.youngs_modulus * 200e-6**3 / (12 * (1 - m.poisson_ratio**2))
    lam = res.natural_frequency * 0.02**2 * math.sqrt(m.density * 200e-6 / D)
    assert m.poisson_ratio == 0.3
    assert lam[0] == pytest.approx(3.492, rel=1.5e-2) and lam[0] < 3.492
    assert lam[1] == pytest.approx(8.525, rel=1.5e-2) and lam[1] < 8.525


def test_modes_are_mass_normalised_with_strut_and_point_mass():
    text = STRIP + '[[point_mass]]\nname = "p"\nx_mm = 0.3\ny_mm = 12.0\nmass_mg = 0.05\n'
    res = wing_modes(loads_wing_definition(text), n_modes=3, mesh_size=0.25e-3)
    fe = wing_fe(res.definition, 0.25e-3)
    _, Mr = fe.matrices(1.0, 1.0, 1.0, 1.0)  # any ratios: check with the wing's own below
    from flapopt.fem.wing_modes import scales

    s = scales(res.definition)
    _, Mr = fe.matrices(s["kb"], s["kt"], s["mu"], s["mup"])
    G = res.reduced_vectors.T @ (Mr @ res.reduced_vectors)
    np.testing.assert_allclose(G, np.eye(3), atol=1e-10)
    assert np.abs(res.shape_error()).max() < 0.05  # lumped nodal masses: O(h²)


def test_cache_reuses_assembly_across_designs():
    d = loads_wing_definition(STRIP)
    a = wing_modes(d, n_modes=2, mesh_size=0.25e-3)
    assert wing_modes(d, n_modes=2, mesh_size=0.25e-3) is a
    thicker = d.with_structure(diameter=350e-6)
    assert wing_fe(thicker, 0.25e-3) is wing_fe(d, 0.25e-3)  # same geometry, same matrices
    b = wing_modes(thicker, n_modes=2, mesh_size=0.25e-3)
    fresh = wing_modes(thicker, n_modes=2, mesh_size=0.25e-3, cache=False)
    np.testing.assert_allclose(b.natural_frequency, fresh.natural_frequency, rtol=1e-12)
    np.testing.assert_allclose(b.a, fresh.a, rtol=1e-10)
    assert b.natural_frequency[0] > a.natural_frequency[0]
    # point masses live in the assembled mass matrix: a heavier one is a new assembly, not a stale one
    light, heavy = (loads_wing_definition(STRIP + f'[[point_mass]]\nx_mm = 0.0\ny_mm = 20.0\nmass_mg = {m}\n')
                    for m in (1.0, 3.0))
    w_light = wing_modes(light, n_modes=1, mesh_size=0.25e-3).natural_frequency[0]
    w_heavy = wing_modes(heavy, n_modes=1, mesh_size=0.25e-3).natural_frequency[0]
    assert w_heavy < w_light
    assert w_heavy == pytest.approx(wing_modes(heavy, n_modes=1, mesh_size=0.25e-3, cache=False)
                                    .natural_frequency[0], rel=1e-12)
    with pytest.raises(InputError, match="n_modes"):
        wing_modes(d, n_modes=0)
    with pytest.raises(InputError, match="too coarse"):
        wing_modes(d, mesh_size=1.0)


# ---------------------------------------------------------------------------------------------
# Table 5.1 hawkmoth: which strut reaches the hover optimum's ω₁ (docs/validation.md)
# ---------------------------------------------------------------------------------------------
H_STUDY = 3e-3


@pytest.fixture(scope="module")
def study():
    return hover_strut_study(mesh_size=H_STUDY)


def test_no_leading_edge_strut_lifts_the_table_5_1_membrane_to_83_hz(study):
    d = preset_definition("hawkmoth-ch5")
    bound = study["rigid_strut_hz"]
    freqs = [wing_modes(with_strut(d, "cfrp-ud-t300", dd), n_modes=1, mesh_size=H_STUDY).natural_frequency_hz[0]
             for dd in (0.1e-3, 0.3e-3, 1e-3, 3e-3)]
    assert np.all(np.diff(freqs) > 0) and max(freqs) <= bound * (1 + 1e-9)  # Rayleigh bound
    assert freqs[-1] == pytest.approx(bound, rel=1e-3)  # a 3 mm rod is effectively rigid
    res = study["table_5_1_membrane"]
    assert [r.material for r in res] == ["cfrp-ud-t300", "insect-vein", "aluminium-6061"]
    assert not any(r.reachable for r in res) and all(r.natural_frequency_hz < 83.07 for r in res)
    assert all(r.rigid_strut_hz == pytest.approx(bound, rel=1e-12) for r in res)  # whatever the material
    # the bound is the LE-clamped membrane: ω ∝ √E of the membrane exactly, and ∝ t
    stiff = d.with_structure(membrane_material=dataclasses.replace(d.membrane.material, youngs_modulus=12e9))
    assert rigid_strut_frequency(with_strut(stiff, "insect-vein", 1e-4), mesh_size=H_STUDY) == pytest.approx(
        bound * 2.0, rel=1e-9)
    E_need, t_need = study["membrane_modulus_needed"], study["membrane_thickness_needed"]
    assert bound * math.sqrt(E_need / 3e9) == pytest.approx(83.07, rel=1e-12)
    thick = d.with_structure(membrane_thickness=t_need)
    assert rigid_strut_frequency(with_strut(thick, "insect-vein", 1e-4), mesh_size=H_STUDY) == pytest.approx(
        83.07, rel=1e-9)
    # without a strut: the seed's "back-calculated" E of a flat uniform plate
    assert study["plate_modulus_for_target"] == pytest.approx(
        3e9 * (83.07 / study["plate_frequency_hz"]) ** 2, rel=1e-12)
    assert 7e11 < study["plate_modulus_for_target"] < 8e11


def test_strut_sizing_with_a_stiffer_membrane(study):
    d = preset_definition("hawkmoth-ch5")
    d20 = d.with_structure(membrane_material=dataclasses.replace(d.membrane.material, youngs_modulus=20e9))
    res = study["stiff_membrane"]
    assert study["membrane_modulus_needed"] < study["stiff_membrane_modulus"] == 20e9
    for r in res:
        assert r.reachable and r.natural_frequency_hz == pytest.approx(83.07, rel=1e-8)
        wd = with_strut(d20, r.material, r.diameter)
        check = wing_modes(wd, n_modes=1, mesh_size=H_STUDY, cache=False)  # fresh assembly
        assert check.natural_frequency_hz[0] == pytest.approx(83.07, rel=1e-8)
        # strut mass = ρ π d²/4 × arc length of the leading edge to 0.9 R
        R, b = d.planform.span, d.planform.semi_minor
        y = np.linspace(0.0, 0.9 * R, 200001)
        ds = np.sqrt(1 + (b * y / (R * np.sqrt(R**2 - y**2))) ** 2)
        rho = wd.strut.material.density
        assert r.strut_mass == pytest.approx(rho * math.pi * r.diameter**2 / 4 * np.trapezoid(ds, y), rel=1e-7)
        assert r.mass_penalty == pytest.approx(r.strut_mass / d.mass_breakdown()["membrane"], rel=1e-12)
    cfrp, vein, alu = res
    # EI = E π d⁴/64 sets the size: CFRP (135 GPa) and aluminium (69 GPa) need similar d, vein (10 GPa) a
    # thicker one; per unit stiffness CFRP is the lightest
    assert cfrp.diameter < alu.diameter < vein.diameter
    assert cfrp.strut_mass < alu.strut_mass < vein.strut_mass


# ---------------------------------------------------------------------------------------------
# flapopt wing show
# ---------------------------------------------------------------------------------------------
@pytest.mark.parametrize("path", shipped_wing_files(), ids=lambda p: p.name)
def test_wing_show_json_on_each_shipped_file(path, capsys):
    assert main(["wing", "show", str(path), "--json", "--modes", "3"]) == 0
    out = json.loads(capsys.readouterr().out)
    d = loads_wing_definition(path.read_text())
    res = wing_modes(d, n_modes=3)
    assert out["name"] == d.name and len(out["natural_frequencies_hz"]) == 3
    np.testing.assert_allclose(out["natural_frequencies_hz"], res.natural_frequency_hz, rtol=1e-12)
    np.testing.assert_allclose(np.array(out["a_sqrtkg_m"])[:, :2], res.a, rtol=1e-12)
    np.testing.assert_allclose(np.array(out["b_sqrtkg_m"])[:, :2], res.b, rtol=1e-12)
    assert out["mass_kg"] == pytest.approx(d.mass_properties().mass, rel=1e-14)
    assert out["inertia_kg_m2"]["I_zz"] == pytest.approx(out["inertia_kg_m2"]["I_xx"] + out["inertia_kg_m2"]["I_yy"])
    assert set(out["classification"]) <= {"bending", "torsion", "chordwise"}


def test_wing_show_text_and_figure(tmp_path, capsys):
    fig = tmp_path / "modes.png"
    path = [p for p in shipped_wing_files() if p.name == "example-robot-wing.toml"][0]
    assert main(["wing", "show", str(path), "--modes", "3", "--figure", str(fig)]) == 0
    text = capsys.readouterr().out
    assert "example-robot-wing" in text and "strut" in text and "f (Hz)" in text
    assert fig.stat().st_size > 10_000 and fig.read_bytes()[:4] == b"\x89PNG"


@pytest.mark.parametrize("args, msg", [
    (["--modes", "0"], "--modes"),
    (["--figure", "x.pdf"], "--figure"),
    (["--mesh-size-mm", "-1"], "--mesh-size-mm"),
])
def test_wing_show_bad_options(args, msg, capsys):
    path = str(shipped_wing_files()[0])
    assert main(["wing", "show", path, *args]) == 2
    err = capsys.readouterr().err
    assert msg in err and err.count("\n") == 1


def test_wing_show_malformed_file_is_one_line(tmp_path, capsys):
    bad = tmp_path / "bad.toml"
    bad.write_text(STRIP.replace("r_mm = [0.0, 20.0]", "r_mm = [0.0, 20.0, 10.0]").replace(
        "x_le_mm = [0.0, 0.0]", "x_le_mm = [0.0, 0.0, 0.0]").replace("chord_mm = [0.5, 0.5]", "chord_mm = [1, 1, 1]"))
    assert main(["wing", "show", str(bad)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and f"{bad}:planform.r_mm" in err and "Traceback" not in err
    assert main(["wing", "show", str(tmp_path / "missing.toml")]) == 2
    assert "cannot read" in capsys.readouterr().err


# ---------------------------------------------------------------------------------------------
# docs/wings.md §3: the example robot wing and the rigid wing
# ---------------------------------------------------------------------------------------------
def test_tutorial_example_robot_wing_against_the_rigid_wing():
    from flapopt.analysis.wingbeat import evaluate_wingbeat
    from flapopt.model.materials import material
    from flapopt.model.presets import insect_from_definition

    path = [p for p in shipped_wing_files() if p.name == "example-robot-wing.toml"][0]
    defn = loads_wing_definition(path.read_text())
    robot = insect_from_definition(defn)
    floppy = evaluate_wingbeat(elastic_wing(defn), robot.kinematics, robot.coefficients, body_mass=robot.body_mass)
    assert elastic_wing(defn).modes.natural_frequency_hz[0] < defn.flier.frequency
    assert not floppy.summary["floquet_stable"]  # centrifugal softening: ω₁² < α̇² cos²β + β̇² part of the beat
    stiffer = defn.with_structure(membrane_thickness=50e-6, membrane_material=material("mylar-pet"))
    robot = insect_from_definition(stiffer)
    rigid = evaluate_wingbeat(robot.wing, robot.kinematics, robot.coefficients, body_mass=robot.body_mass)
    el = evaluate_wingbeat(elastic_wing(stiffer), robot.kinematics, robot.coefficients, body_mass=robot.body_mass)
    assert el.summary["floquet_stable"] and el.summary["natural_frequency_hz"][0] == pytest.approx(38.0, abs=0.1)
    assert el.summary["lift_to_weight"] == pytest.approx(rigid.summary["lift_to_weight"], rel=1e-12)
    assert el.summary["power_rms_rigid_W"] == pytest.approx(rigid.summary["power_rms_W"], rel=1e-9)
    assert 0.9 < el.summary["compliance_ratio"] < 0.96  # compliance costs power at ω/ω₁ = 0.66


def test_wing_insect_for_the_wingbeat_command():
    from flapopt.fem.wing_modes import wing_insect

    path = [p for p in shipped_wing_files() if p.name == "bumblebee.toml"][0]
    ins = wing_insect(str(path), natural_frequency_hz=300.0, damping_ratio=0.02)
    assert ins.name == "bumblebee" and ins.frequency == 116.0 and ins.body_mass == pytest.approx(175e-6)
    assert ins.wing.modes.natural_frequency_hz[0] == pytest.approx(300.0) and ins.wing.modes.damping_ratio[0] == 0.02
    np.testing.assert_allclose(ins.wing.modes.a, preset_modal_data("bumblebee").a, rtol=1e-12)
    assert wing_insect(preset_definition("bumblebee"), rigid=True).wing.is_rigid
    with pytest.raises(InputError, match="cannot read"):
        wing_insect("/nonexistent/wing.toml")


def test_thickness_distributions_against_the_plate_module():
    """Spanwise and chordwise thickness tables: same as modal_analysis with t(x, y) as a callable."""
    from flapopt.model.wing_definition import FactorTable

    d = preset_definition("hawkmoth-ch4")
    mem = dataclasses.replace(d.membrane, spanwise=FactorTable((0.0, 0.5, 1.0), (1.3, 1.0, 0.6)),
                              chordwise=FactorTable((0.0, 1.0), (1.2, 0.8)))
    dt = dataclasses.replace(d, membrane=mem)
    h = 3e-3
    res = wing_modes(dt, n_modes=3, mesh_size=h)
    m = mem.material
    ref = modal_analysis(dt.planform, thickness=lambda x, y: mem.thickness_at(dt.planform, x, y), density=m.density,
                         youngs_modulus=m.youngs_modulus, poisson_ratio=m.poisson_ratio, n_modes=3, mesh_size=h)
    np.testing.assert_allclose(res.natural_frequency, ref.natural_frequency, rtol=1e-9)
    np.testing.assert_allclose(res.a, ref.a, rtol=1e-7)
    # a root-heavy taper raises ω₁ above the uniform plate of the same mass
    uni = wing_modes(d.with_structure(membrane_thickness=d.membrane.thickness * dt.mass_properties().mass
                                      / d.mass_properties().mass), n_modes=1, mesh_size=h)
    assert res.natural_frequency[0] > uni.natural_frequency[0]
    assert res.mass_properties.mass == pytest.approx(dt.mass_properties().mass, rel=3e-3)


def test_first_moment_and_mode_centroid_of_the_fe_modes():
    """c_k = ∫φ_k dm of mass-normalised modes: Σ c_k² ≤ moving mass (Bessel: the projection of the
    constant 1 on orthonormal modes); the strip's bending mode has the clamped-free beam's ∫ m W dy; the
    hawkmoth's first mode sits near the beam centroid 0.6554 that the passive-pitch axis shift assumes."""
    d = loads_wing_definition(STRIP)
    res = wing_modes(d, n_modes=2, mesh_size=0.25e-3)
    assert np.sum(res.first_moment**2) <= res.moving_mass * (1 + 1e-9)
    EI, m, L = _strip_beam(d)
    bL = BETA_L[0]
    sg = (math.cosh(bL) + math.cos(bL)) / (math.sinh(bL) + math.sin(bL))
    y = np.linspace(0.0, L, 40001)
    k = bL / L
    W = np.cosh(k * y) - np.cos(k * y) - sg * (np.sinh(k * y) - np.sin(k * y))
    amp = 1.0 / math.sqrt(m * np.trapezoid(W**2, y))
    assert abs(res.first_moment[0]) == pytest.approx(amp * m * np.trapezoid(W, y), rel=1e-3)
    moth = wing_modes(preset_definition("hawkmoth-ch5"), n_modes=1)
    assert moth.mode_centroid[0] == pytest.approx(0.6554, rel=0.01)
