"""Kirchhoff-plate modal analysis (flapopt.fem.plate) against theory and the seed's wings (issue 3)."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from flapopt.cli import main
from flapopt.errors import InputError
from flapopt.fem.plate import (
    DENSE_LIMIT,
    frequency_for_youngs_modulus,
    mesh_planform,
    modal_analysis,
    rectangle_planform,
    triangle_planform,
    youngs_modulus_for_frequency,
)
from flapopt.model.wing import SQRT_G_CM, MassProperties, ModalData, SemiEllipse, rotate_90

# Euler–Bernoulli cantilever roots β_n L (clamped–free).
BETA_L = (1.8751040687, 4.6940911330)

# Aluminium cantilever strip: with ν = 0 a Kirchhoff plate strip clamped at y = 0 and free
# elsewhere has the beam modes w(x, y) = W(y) *exactly* (M_x = D (w_xx + ν w_yy) = 0 and the
# Kirchhoff shear vanish on the long edges), so Euler–Bernoulli is the exact reference.
E_AL, RHO_AL, T_AL = 70e9, 2700.0, 1e-3
L_STRIP, B_STRIP = 0.1, 0.02


def beam_omega(n: int, length: float, E: float, rho: float, t: float) -> float:
    """ω_n = (β_n L)² / L² sqrt(E t² / (12 ρ)) of a clamped–free strip with ν = 0 (rad/s)."""
    return BETA_L[n] ** 2 / length**2 * math.sqrt(E * t**2 / (12.0 * rho))


@pytest.fixture(scope="module")
def strip():
    return modal_analysis(rectangle_planform(L_STRIP, B_STRIP), thickness=T_AL, density=RHO_AL,
                          youngs_modulus=E_AL, poisson_ratio=0.0, n_modes=4, mesh_size=B_STRIP / 2)


@pytest.fixture(scope="module")
def ch5():
    """The Ch. 5 wing: semi-ellipse R = 51.9 mm, c̄ = 18.26 mm, ρ = 1.2 g/cm³, t = 41 µm, ν = 0."""
    pf = SemiEllipse.from_mean_chord(51.9e-3, 18.26e-3)
    return pf, modal_analysis(pf, thickness=41e-6, density=1200.0, youngs_modulus=1e9, poisson_ratio=0.0,
                              n_modes=3, mesh_size=2e-3)


# --------------------------------------------------------------------------------------------
# Cantilever plates against published values
# --------------------------------------------------------------------------------------------
def test_slender_cantilever_matches_euler_bernoulli(strip):
    bend = [k for k, lab in enumerate(strip.labels) if lab == "bending"]
    assert len(bend) >= 2
    for n, k in enumerate(bend[:2]):
        ref = beam_omega(n, L_STRIP, E_AL, RHO_AL, T_AL)
        assert strip.natural_frequency[k] == pytest.approx(ref, rel=1e-6)
    assert "torsion" in strip.labels


def test_morley_cantilever_matches_euler_bernoulli():
    r = modal_analysis(rectangle_planform(L_STRIP, B_STRIP), thickness=T_AL, density=RHO_AL, youngs_modulus=E_AL,
                       poisson_ratio=0.0, n_modes=1, mesh_size=B_STRIP / 2, element="morley", refine=3)
    assert r.natural_frequency[0] == pytest.approx(beam_omega(0, L_STRIP, E_AL, RHO_AL, T_AL), rel=2e-4)


def test_square_cantilever_against_leissa():
    """C-F-F-F square plate, ν = 0.3: λ = ω a² sqrt(ρt/D) of Barton (1951) as tabulated by Leissa
    (NASA SP-160, 1969): 3.492, 8.525, 21.43, 27.33, 31.11. Those are Ritz upper bounds about
    0.6 % above the converged Kirchhoff values, hence the 1 % tolerance (and FE below them)."""
    a = 0.1
    ref = np.array([3.492, 8.525, 21.43, 27.33, 31.11])
    r = modal_analysis(rectangle_planform(a, a), thickness=T_AL, density=RHO_AL, youngs_modulus=E_AL,
                       poisson_ratio=0.3, n_modes=5, mesh_size=a / 4, refine=1)
    D = E_AL * T_AL**3 / (12 * (1 - 0.3**2))
    lam = r.natural_frequency * a * a * math.sqrt(RHO_AL * T_AL / D)
    np.testing.assert_allclose(lam, ref, rtol=1e-2)
    assert np.all(lam < ref)
    assert r.labels[:3] == ("bending", "torsion", "bending")


@pytest.mark.parametrize(("element", "lo", "hi"), [("morley", 1.8, 2.2)])
def test_convergence_order_morley(element, lo, hi):
    """Uniform refinement of the strip: the first-frequency error falls as h^p, p ≈ 2 for Morley."""
    ref = beam_omega(0, L_STRIP, E_AL, RHO_AL, T_AL)
    err = []
    for n in range(4):
        r = modal_analysis(rectangle_planform(L_STRIP, B_STRIP), thickness=T_AL, density=RHO_AL,
                           youngs_modulus=E_AL, poisson_ratio=0.0, n_modes=1, mesh_size=B_STRIP / 2,
                           element=element, refine=n)
        err.append(abs(r.natural_frequency[0] / ref - 1.0))
    p = np.polyfit(np.log(0.5 ** np.arange(4)), np.log(err), 1)[0]
    assert lo < p < hi


def test_convergence_order_argyris_square():
    """Argyris on the square cantilever (corner singularities limit the order): observed order of
    the first frequency from three nested meshes (Richardson), in a range sensible for the element
    with singular corners; and a much smaller error than Morley on the same mesh."""
    a = 0.1
    w = [modal_analysis(rectangle_planform(a, a), thickness=T_AL, density=RHO_AL, youngs_modulus=E_AL,
                        poisson_ratio=0.3, n_modes=1, mesh_size=a / 4, refine=n).natural_frequency[0]
         for n in range(3)]
    p = math.log(abs(w[0] - w[1]) / abs(w[1] - w[2])) / math.log(2.0)
    assert 1.5 < p < 4.0
    assert w[0] > w[1] > w[2]  # conforming element: monotone from above
    morley = modal_analysis(rectangle_planform(a, a), thickness=T_AL, density=RHO_AL, youngs_modulus=E_AL,
                            poisson_ratio=0.3, n_modes=1, mesh_size=a / 4, element="morley", refine=2)
    assert abs(w[2] - w[1]) < 0.1 * abs(morley.natural_frequency[0] - w[2])


# --------------------------------------------------------------------------------------------
# Mass normalisation, a_k and b_k
# --------------------------------------------------------------------------------------------
def test_arpack_solves_are_reproducible_to_the_last_bit():
    """Above the dense limit the eigen-solve is ARPACK's; its start vector is fixed (its default is random).

    Morley at h = 3 mm: 490 free DOFs, beyond DENSE_LIMIT; with the random start the two runs differ."""
    pf = SemiEllipse.from_mean_chord(51.9e-3, 18.26e-3)
    runs = [modal_analysis(pf, thickness=41e-6, density=1200.0, youngs_modulus=1e9, poisson_ratio=0.0, n_modes=3,
                           mesh_size=3e-3, element="morley") for _ in range(2)]
    assert DENSE_LIMIT < 490
    np.testing.assert_array_equal(runs[0].natural_frequency, runs[1].natural_frequency)
    np.testing.assert_array_equal(runs[0].a, runs[1].a)


@pytest.mark.parametrize("element", ["argyris", "morley"])
def test_mass_normalisation(element):
    r = modal_analysis(triangle_planform(0.05, 0.02), thickness=0.2e-3, density=1500.0, youngs_modulus=5e9,
                       n_modes=4, mesh_size=4e-3, element=element)
    G = r.mass_matrix_check()
    assert np.max(np.abs(G - np.eye(4))) < 1e-10
    assert r.nodal_mass.sum() == pytest.approx(r.mass) and r.mass == pytest.approx(1500 * 0.2e-3 * 0.5e-3)


def test_mass_normalisation_varying_thickness_and_higher_quadrature():
    """Spatially varying (linear) t and ρ, assembled exactly; re-integrated with a higher order."""
    def thick(x, y):
        return 0.3e-3 * (1.0 - 0.5 * y / 0.05)

    def dens(x, y):
        return 1200.0 + 300.0 * (x + 0.01) / 0.02

    r = modal_analysis(rectangle_planform(0.05, 0.02), thickness=thick, density=dens, youngs_modulus=3e9,
                       n_modes=3, mesh_size=4e-3, element="morley")
    assert np.max(np.abs(r.mass_matrix_check(intorder=8) - np.eye(3))) < 1e-10
    # thinner tip: higher first frequency than the uniform plate of root thickness and density
    u = modal_analysis(rectangle_planform(0.05, 0.02), thickness=0.3e-3, density=1200.0, youngs_modulus=3e9,
                       n_modes=1, mesh_size=4e-3, element="morley")
    assert r.natural_frequency[0] > u.natural_frequency[0]


def test_b_is_a_rotated_90_degrees(ch5):
    _, r = ch5
    np.testing.assert_allclose(r.b, rotate_90(r.a), rtol=0, atol=0)
    # Eq. 2.16 evaluated as its own nodal sum equals Eq. 2.15 rotated
    np.testing.assert_allclose(r.b_nodal, rotate_90(r.a_nodal), rtol=1e-12, atol=1e-20)
    md = r.to_modal_data()
    np.testing.assert_allclose(md.b[:, 0], -md.a[:, 1])
    np.testing.assert_allclose(md.b[:, 1], md.a[:, 0])


def test_nodal_sum_and_consistent_a_agree_under_refinement():
    pf = SemiEllipse.from_mean_chord(51.9e-3, 18.26e-3)
    diffs = []
    for h in (4e-3, 2e-3, 1e-3):
        r = modal_analysis(pf, thickness=41e-6, density=1200.0, youngs_modulus=1e9, poisson_ratio=0.0,
                           n_modes=2, mesh_size=h, element="morley")
        diffs.append(np.max(np.abs(r.a - r.a_nodal)) / np.max(np.abs(r.a)))
    assert diffs[0] > diffs[1] > diffs[2]
    assert diffs[2] < 1e-3
    assert math.log(diffs[0] / diffs[2], 4.0) > 1.5  # about second order in h


# --------------------------------------------------------------------------------------------
# Strains, classification, clamp regions
# --------------------------------------------------------------------------------------------
def test_strain_of_beam_mode(strip):
    """ε_y = −(t/2) φ'' of the mass-normalised beam mode, γ_xy = ε_x = 0 (ν = 0)."""
    k = 0
    bl = BETA_L[0]
    beta = bl / L_STRIP
    sig = (math.cosh(bl) + math.cos(bl)) / (math.sinh(bl) + math.sin(bl))
    m = RHO_AL * T_AL * L_STRIP * B_STRIP
    y = np.array([0.2, 0.5, 0.8]) * L_STRIP
    d2 = beta**2 * (np.cosh(beta * y) + np.cos(beta * y) - sig * (np.sinh(beta * y) + np.sin(beta * y)))
    eps = strip.strains(np.c_[np.full(3, B_STRIP / 3), y])
    np.testing.assert_allclose(eps[k, :, 1], -0.5 * T_AL * d2 / math.sqrt(m), rtol=1e-5)
    assert np.max(np.abs(eps[k, :, [0, 2]])) < 1e-6 * np.max(np.abs(eps[k, :, 1]))
    # modal strains enter ModalData with the right shape
    md = strip.to_modal_data(strain_points=[[0.0, 0.01]])
    assert md.modal_strain.shape == (4, 1, 3)


def test_clamp_region_equals_shorter_root_clamp():
    """A strip clamped over y <= c behaves as a strip of length L − c clamped at its root."""
    c = 0.02
    region = np.array([[-1.0, -1.0], [1.0, -1.0], [1.0, c], [-1.0, c]])
    r = modal_analysis(rectangle_planform(L_STRIP, B_STRIP), thickness=T_AL, density=RHO_AL, youngs_modulus=E_AL,
                       poisson_ratio=0.0, n_modes=1, mesh_size=B_STRIP / 3, clamp=region)
    assert r.natural_frequency[0] == pytest.approx(beam_omega(0, L_STRIP - c, E_AL, RHO_AL, T_AL), rel=1e-5)
    assert np.all(r.points[:, 1] >= c - 1e-12)
    assert r.mass == pytest.approx(RHO_AL * T_AL * (L_STRIP - c) * B_STRIP, rel=1e-12)


@pytest.mark.parametrize("element, rel", [("argyris", 1e-6), ("morley", 5e-3)])
def test_slanted_clamp_line(element, rel):
    """A strip at 30° to the span axis, clamped over a half-plane across it: still the beam."""
    c, th = 0.02, math.radians(30.0)
    rot = np.array([[math.cos(th), -math.sin(th)], [math.sin(th), math.cos(th)]])
    shift = np.array([0.0, 0.05])
    strip_poly = np.array([[-B_STRIP / 2, -c], [B_STRIP / 2, -c], [B_STRIP / 2, L_STRIP], [-B_STRIP / 2, L_STRIP]])
    region = np.array([[-1.0, -1.0], [1.0, -1.0], [1.0, 0.0], [-1.0, 0.0]]) @ rot.T + shift
    r = modal_analysis(strip_poly @ rot.T + shift, thickness=T_AL, density=RHO_AL, youngs_modulus=E_AL,
                       poisson_ratio=0.0, n_modes=1, mesh_size=B_STRIP / 3, clamp=region, element=element)
    assert r.natural_frequency[0] == pytest.approx(beam_omega(0, L_STRIP, E_AL, RHO_AL, T_AL), rel=rel)
    assert r.mass == pytest.approx(RHO_AL * T_AL * L_STRIP * B_STRIP, rel=1e-12)


def test_youngs_modulus_map(strip):
    E2 = youngs_modulus_for_frequency(2.0 * strip.natural_frequency[0], strip.natural_frequency[0], E_AL)
    assert E2 == pytest.approx(4.0 * E_AL)
    assert frequency_for_youngs_modulus(E2, strip.natural_frequency[0], E_AL) == pytest.approx(
        2.0 * strip.natural_frequency[0])
    again = modal_analysis(rectangle_planform(L_STRIP, B_STRIP), thickness=T_AL, density=RHO_AL, youngs_modulus=E2,
                           poisson_ratio=0.0, n_modes=4, mesh_size=B_STRIP / 2)
    np.testing.assert_allclose(again.natural_frequency, 2.0 * strip.natural_frequency, rtol=1e-9)
    np.testing.assert_allclose(again.a, strip.a, rtol=1e-7, atol=1e-12)


# --------------------------------------------------------------------------------------------
# The seed's wings
# --------------------------------------------------------------------------------------------
def test_ch5_wing_mass_inertia_a1_and_E(ch5):
    pf, r = ch5
    exact = MassProperties.from_planform(pf, areal_density=1200.0 * 41e-6)
    assert r.mass == pytest.approx(exact.mass, rel=2e-3)           # polygonal boundary at h = 2 mm
    assert r.mass == pytest.approx(47e-6, rel=0.02)                  # Table 5.1: m_w = 47 mg
    assert r.second_moments[1] == pytest.approx(31.38e-9, rel=0.01)  # Table 5.1: I_xx = 31.38 g mm²
    assert r.labels[0] == "bending"
    a1 = r.a[0]
    assert abs(a1[0]) < 1e-6 * abs(a1[1])                              # symmetric wing: a_1 along ê_y
    assert abs(a1[1]) / SQRT_G_CM == pytest.approx(0.55, rel=0.02)   # Table 5.1: −0.55 ê_y √g·cm
    E = youngs_modulus_for_frequency(2 * math.pi * 84.6, r.natural_frequency[0], r.youngs_modulus)
    check = modal_analysis(pf, thickness=41e-6, density=1200.0, youngs_modulus=E, poisson_ratio=0.0, n_modes=1,
                           mesh_size=2e-3)
    assert check.natural_frequency_hz[0] == pytest.approx(84.6, rel=1e-9)
    # a flat 41 µm membrane needs an E far above insect cuticle (~1–20 GPa) and above steel
    assert E > 200e9


def test_ch3_aluminium_triangle():
    """Table 3.2 wing, geometry assumed in docs/fem.md: isosceles triangle with its apex at the
    rotation axis, 11.4 cm span, 3.8 cm chord at the tip, clamped over y <= 1.9 cm."""
    region = np.array([[-1.0, -1.0], [1.0, -1.0], [1.0, 0.019], [-1.0, 0.019]])
    r = modal_analysis(triangle_planform(0.114, 0.038, apex="root"), thickness=0.42e-3, density=2700.0,
                       youngs_modulus=68.9e9, poisson_ratio=0.33, n_modes=2, mesh_size=4e-3, clamp=region)
    f1, f2 = r.natural_frequency_hz
    assert r.labels == ("bending", "torsion")
    assert f1 == pytest.approx(20.5, rel=0.15) and f2 == pytest.approx(146.0, rel=0.15)
    assert f1 == pytest.approx(20.0, rel=0.15) and f2 == pytest.approx(140.6, rel=0.20)
    assert f2 / f1 == pytest.approx(146.0 / 20.5, rel=0.05)


@pytest.mark.slow
def test_ch3_sensitivity_to_clamp_line():
    pf = triangle_planform(0.114, 0.038, apex="root")
    f = []
    for yc in (0.017, 0.019, 0.021):
        region = np.array([[-1.0, -1.0], [1.0, -1.0], [1.0, yc], [-1.0, yc]])
        f.append(modal_analysis(pf, thickness=0.42e-3, density=2700.0, youngs_modulus=68.9e9, poisson_ratio=0.33,
                                n_modes=1, mesh_size=3e-3, clamp=region).natural_frequency_hz[0])
    assert f[0] < f[1] < f[2]


# --------------------------------------------------------------------------------------------
# API contract and errors
# --------------------------------------------------------------------------------------------
def test_modal_data_object(ch5):
    _, r = ch5
    md = r.to_modal_data(damping_ratio=0.02)
    assert isinstance(md, ModalData)
    np.testing.assert_allclose(md.natural_frequency, r.natural_frequency)
    np.testing.assert_allclose(md.a, r.a)
    assert md.labels == r.labels and np.all(md.damping_ratio == 0.02)
    assert np.allclose(r.to_modal_data(consistent=False).a, r.a_nodal)


def test_user_polygon_and_mesh():
    poly = np.array([[0.0, 0.0], [0.02, 0.0], [0.015, 0.05], [0.0, 0.04]])
    pts, tri = mesh_planform(poly, 4e-3)
    e1, e2 = pts[tri[:, 1]] - pts[tri[:, 0]], pts[tri[:, 2]] - pts[tri[:, 0]]
    det = e1[:, 0] * e2[:, 1] - e1[:, 1] * e2[:, 0]
    assert np.all(det > 0)  # counter-clockwise, no degenerate element
    # two triangles split along the diagonal (0, 0)–(0.015, 0.05): 0.0005 + 0.0003 m²
    assert 0.5 * det.sum() == pytest.approx(0.5 * 0.02 * 0.05 + 0.5 * 0.015 * 0.04, rel=1e-12)
    r1 = modal_analysis(poly, thickness=1e-4, density=1000.0, youngs_modulus=1e9, n_modes=2, mesh_size=4e-3)
    r2 = modal_analysis(poly, thickness=1e-4, density=1000.0, youngs_modulus=1e9, n_modes=2, mesh=(pts, tri))
    np.testing.assert_allclose(r1.natural_frequency, r2.natural_frequency, rtol=1e-10)


@pytest.mark.parametrize("kwargs, match", [
    (dict(element="quad"), "element"),
    (dict(clamp="tip"), "clamp"),
    (dict(clamp=np.array([[5.0, 5.0], [6.0, 5.0], [6.0, 6.0]])), "no element"),
    (dict(poisson_ratio=0.7), "poisson"),
    (dict(thickness=-1.0), "thickness"),
    (dict(n_modes=0), "n_modes"),
    (dict(mesh_size=1.0), "coarse"),
])
def test_bad_input(kwargs, match):
    args = dict(thickness=1e-3, density=2700.0, youngs_modulus=70e9, n_modes=2, mesh_size=0.01)
    args.update(kwargs)
    with pytest.raises(InputError, match=match):
        modal_analysis(rectangle_planform(0.1, 0.02), **args)


def test_strain_point_outside(strip):
    with pytest.raises(InputError, match="outside"):
        strip.strains([[1.0, 1.0]])


# --------------------------------------------------------------------------------------------
# Command line
# --------------------------------------------------------------------------------------------
CLI = ["modes", "--planform", "rectangle", "--span-mm", "100", "--chord-mm", "20", "--thickness-um", "1000",
       "--density-kg-m3", "2700", "--youngs-modulus-pa", "70e9", "--poisson-ratio", "0", "--modes", "3",
       "--mesh-size-mm", "10"]


def test_cli_json(capsys):
    assert main(CLI + ["--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    for key in ("natural_frequencies_hz", "a_sqrtkg_m", "b_sqrtkg_m", "mass_kg", "classification"):
        assert key in out
    assert out["natural_frequencies_hz"][0] == pytest.approx(beam_omega(0, 0.1, 70e9, 2700, 1e-3) / (2 * math.pi),
                                                             rel=1e-6)
    assert len(out["a_sqrtkg_m"][0]) == 3 and out["mass_kg"] == pytest.approx(2700 * 1e-3 * 0.1 * 0.02)
    a, b = np.array(out["a_sqrtkg_m"]), np.array(out["b_sqrtkg_m"])
    np.testing.assert_allclose(b[:, :2], rotate_90(a[:, :2]))


def test_cli_text_and_plot(tmp_path, capsys):
    png = tmp_path / "modes.png"
    assert main(["modes", "--planform", "semi-ellipse", "--span-mm", "51.9", "--chord-mm", "23.25",
                 "--thickness-um", "41", "--density-kg-m3", "1200", "--youngs-modulus-pa", "1e9",
                 "--modes", "2", "--mesh-size-mm", "4", "--plot", str(png)]) == 0
    text = capsys.readouterr().out
    assert "bending" in text and png.stat().st_size > 1000


@pytest.mark.parametrize("bad", [["--span-mm", "-5"], ["--poisson-ratio", "0.6"], ["--modes", "0"],
                                 ["--plot", "x.pdf"]])
def test_cli_bad_input(bad, capsys):
    args = list(CLI)
    if bad[0] in args:
        i = args.index(bad[0])
        args[i + 1] = bad[1]
    else:
        args += bad
    assert main(args) == 2
    assert "error" in capsys.readouterr().err


def test_cli_bad_planform(capsys):
    args = list(CLI)
    args[args.index("rectangle")] = "circle"
    with pytest.raises(SystemExit) as exc:
        main(args)
    assert exc.value.code == 2
