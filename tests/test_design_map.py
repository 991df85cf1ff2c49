"""The structural design map (issue 14): a CasADi Function from strut and membrane design variables to
ω_k, a_k, b_k, mass, inertia and peak modal strains, against direct FE, finite differences and the
exact scaling laws."""

from __future__ import annotations

import dataclasses
import math

import casadi as ca
import numpy as np
import pytest

from flapopt.errors import InputError
from flapopt.fem.design_map import (
    DesignMap,
    build_design_map,
    check_design_variables,
    design_variables,
    sized_definition,
)
from flapopt.fem.strut_study import with_strut
from flapopt.fem.wing_modes import wing_modes
from flapopt.model.presets import preset_definition
from flapopt.model.wing import ModalData, Wing
from flapopt.model.wing_model import WingModel

H = 3.5e-3  # coarse mesh: the map is a surrogate of the FE on *this* mesh (FE convergence: test_wing_fem)
BOX = {"strut_diameter": (0.3e-3, 0.55e-3), "membrane_thickness": (35e-6, 50e-6),
       "membrane_youngs_modulus": (2e9, 4e9), "strut_youngs_modulus": (100e9, 170e9),
       "strut_density": (1400.0, 1800.0), "membrane_density": (1100.0, 1300.0)}


@pytest.fixture(scope="module")
def strut_wing():
    return with_strut(preset_definition("hawkmoth-ch5"), "cfrp-ud-t300", 0.4e-3)


@pytest.fixture(scope="module")
def dmap(strut_wing):
    return build_design_map(strut_wing, BOX, n_modes=3, mesh_size=H, cache=False)


def _random_points(dmap, n, seed):
    rng = np.random.default_rng(seed)
    return [{k: math.exp(rng.uniform(math.log(lo), math.log(hi))) for k, (lo, hi) in dmap.bounds.items()}
            for _ in range(n)]


def _a_error(a_map, a_fe):
    """|Δa_k| / |a_k| per mode, up to the mode's sign (eigenvectors have none; the dynamics are
    invariant under φ_k → −φ_k, q_k → −q_k)."""
    return np.array([min(np.linalg.norm(a_map[k] - a_fe[k]), np.linalg.norm(a_map[k] + a_fe[k]))
                     / np.linalg.norm(a_fe[k]) for k in range(a_fe.shape[0])])


def test_function_signature(dmap):
    f = dmap.function
    assert f.name_in() == ["membrane_thickness", "membrane_youngs_modulus", "membrane_density", "strut_diameter",
                           "strut_youngs_modulus", "strut_shear_modulus", "strut_density"]
    assert f.name_out() == ["omega", "a", "b", "mass", "inertia", "membrane_strain", "strut_strain"]
    assert [f.size1_out(i) for i in range(7)] == [3, 6, 6, 1, 4, 3, 3]
    assert set(dmap.bounds) == set(BOX) and dmap.defaults == design_variables(dmap.definition)
    assert dmap.report["coordinates"] == ["kb", "ktr", "mu"]  # strut shear modulus fixed, G/E still varies


def test_against_direct_fe_at_held_out_points(dmap):
    """≤ 0.5 % in ω_k, ≤ 1 % in a_k, b_k, mass and inertia, against a fresh FE assembly and solve."""
    worst = np.zeros(6)
    for v in _random_points(dmap, 6, seed=11):
        out = dmap.evaluate(**v)
        defn = dmap.definition_at(**v)
        fe = wing_modes(defn, n_modes=3, mesh_size=H, cache=False)
        w_err = np.abs(out["omega"] / fe.natural_frequency - 1)
        a_err = _a_error(out["a"].reshape(-1, 2), fe.a)
        b_err = _a_error(out["b"].reshape(-1, 2), fe.b)
        mp = fe.mass_properties
        m_err = abs(out["mass"][0] / mp.mass - 1)
        i_err = np.abs(out["inertia"] / np.array([mp.I_xx, mp.I_yy, mp.I_xy, mp.I_zz]) - 1)
        assert np.all(w_err <= 5e-3) and np.all(a_err <= 1e-2) and np.all(b_err <= 1e-2)
        assert m_err <= 1e-2 and np.all(i_err <= 1e-2)
        # the map's mass and inertia are the exact quadrature of the definition (the FE mesh cuts the tip)
        ex = defn.mass_properties()
        np.testing.assert_allclose(out["inertia"], [ex.I_xx, ex.I_yy, ex.I_xy, ex.I_zz], rtol=1e-12)
        assert out["mass"][0] == pytest.approx(ex.mass, rel=1e-12)
        np.testing.assert_allclose(out["membrane_strain"], fe.membrane_strain_peak, rtol=2e-2)
        np.testing.assert_allclose(out["strut_strain"], fe.strut_strain_peak, rtol=2e-2)
        worst = np.maximum(worst, [w_err.max(), a_err.max(), b_err.max(), m_err, i_err.max(),
                                   np.max(np.abs(out["strut_strain"] / fe.strut_strain_peak - 1))])
    # the build's own error estimate (interpolation vs Rayleigh–Ritz, Rayleigh–Ritz vs FE) is honest
    last = dmap.report["fit_history"][-1]
    assert worst[0] <= 10 * (last["omega"] + max(dmap.report["rb_max_omega_error"])) + 1e-6


def test_ad_gradients_against_finite_differences_of_the_map(dmap):
    f = dmap.function
    names = f.name_in()
    v = _random_points(dmap, 1, seed=3)[0]
    x0 = np.array([v.get(k, dmap.defaults[k]) for k in names])
    xs = ca.SX.sym("x", len(names))
    outs = ca.vertcat(*f.call([xs[i] for i in range(len(names))]))
    J = ca.Function("J", [xs], [ca.jacobian(outs, xs)])(x0).full()
    F = ca.Function("F", [xs], [outs])
    for i, k in enumerate(names):
        if k not in dmap.bounds:
            continue
        hstep = 1e-6 * x0[i]
        xp, xm = x0.copy(), x0.copy()
        xp[i] += hstep
        xm[i] -= hstep
        fd = (F(xp).full().ravel() - F(xm).full().ravel()) / (2 * hstep)
        scale = np.abs(F(x0).full().ravel()) / x0[i] + 1e-30
        np.testing.assert_allclose(J[:, i] / scale, fd / scale, atol=1e-6, err_msg=k)


def test_map_gradients_against_fe_finite_differences(dmap):
    """d ln ω_k / d ln x and d a_k / d ln x of the map against central differences of direct FE."""
    v = _random_points(dmap, 1, seed=5)[0]
    names = dmap.function.name_in()
    xs = [ca.SX.sym(k) for k in names]
    out = dmap.function(*xs)
    lw = ca.log(out[0])
    vals = [v.get(k, dmap.defaults[k]) for k in names]
    for k in ("strut_diameter", "membrane_thickness", "strut_youngs_modulus"):
        i = names.index(k)
        g_w = ca.Function("g", xs, [ca.jacobian(lw, xs[i]) * xs[i]])(*vals).full().ravel()
        g_a = ca.Function("g", xs, [ca.jacobian(out[1], xs[i]) * xs[i]])(*vals).full().ravel()
        step = 1e-3
        fe = {}
        for sgn in (1, -1):
            fe[sgn] = wing_modes(dmap.definition_at(**{**v, k: v[k] * math.exp(sgn * step)}), n_modes=3,
                                 mesh_size=H, cache=False)
        fd_w = (np.log(fe[1].natural_frequency) - np.log(fe[-1].natural_frequency)) / (2 * step)
        a_p = fe[1].a * np.sign(np.sum(fe[1].a * dmap.evaluate(**v)["a"].reshape(-1, 2), axis=1))[:, None]
        a_m = fe[-1].a * np.sign(np.sum(fe[-1].a * dmap.evaluate(**v)["a"].reshape(-1, 2), axis=1))[:, None]
        fd_a = ((a_p - a_m) / (2 * step)).ravel()
        np.testing.assert_allclose(g_w, fd_w, atol=2e-4, err_msg=k)  # elasticities are O(0.1–1)
        a_scale = np.repeat(np.linalg.norm(fe[1].a, axis=1), 2)
        np.testing.assert_allclose(g_a / a_scale, fd_a / a_scale, atol=2e-3, err_msg=k)


def test_exact_scaling_laws_of_the_membrane_only_wing():
    """No strut: ω ∝ √(E/ρ) t, a ∝ √(ρt), mass ∝ ρt — exact, the map has no fitted part."""
    d = preset_definition("hawkmoth-ch5")
    m = build_design_map(d, {"membrane_thickness": (20e-6, 80e-6), "membrane_youngs_modulus": (1e9, 9e9),
                             "membrane_density": (900.0, 1500.0)}, n_modes=3, mesh_size=H, cache=False)
    assert m.report["coordinates"] == [] and m.degrees == ()
    assert m.labels == ("bending", "bending", "torsion")  # a bending and a torsion mode in the map
    ref = wing_modes(d, n_modes=3, mesh_size=H)
    t, E, rho = 60e-6, 7e9, 1000.0
    out = m.evaluate(membrane_thickness=t, membrane_youngs_modulus=E, membrane_density=rho)
    t0, E0, r0 = 41e-6, 3e9, 1200.0
    np.testing.assert_allclose(out["omega"], ref.natural_frequency * math.sqrt(E / E0 * r0 / rho) * t / t0,
                               rtol=1e-10)
    np.testing.assert_allclose(out["a"].reshape(-1, 2), ref.a * math.sqrt(rho * t / (r0 * t0)), rtol=1e-9,
                               atol=1e-9 * np.abs(ref.a).max())
    assert out["mass"][0] == pytest.approx(d.mass_properties().mass * rho * t / (r0 * t0), rel=1e-12)
    # strain per unit q: ε ∝ t / √(ρ t)
    np.testing.assert_allclose(out["membrane_strain"], ref.membrane_strain_peak * (t / t0) / math.sqrt(
        rho * t / (r0 * t0)), rtol=1e-9)
    np.testing.assert_array_equal(out["strut_strain"], np.zeros(3))


def test_stiffness_and_density_invariances(dmap, strut_wing):
    """Scaling every E (and G) by c scales ω by √c and leaves a_k alone: only ratios enter."""
    v = dict(dmap.defaults)
    v.update(membrane_youngs_modulus=2.5e9, strut_youngs_modulus=120e9)
    base = dmap.evaluate(**v)
    fe0 = wing_modes(dmap.definition_at(**v), n_modes=3, mesh_size=H)
    c = 1.44
    v2 = {**v, "membrane_youngs_modulus": 2.5e9 * c, "strut_youngs_modulus": 120e9 * c,
          "strut_shear_modulus": v["strut_shear_modulus"] * c}
    fe2 = wing_modes(dmap.definition_at(**v2), n_modes=3, mesh_size=H)
    np.testing.assert_allclose(fe2.natural_frequency, fe0.natural_frequency * 1.2, rtol=1e-9)
    np.testing.assert_allclose(fe2.a, fe0.a, rtol=1e-7, atol=1e-9 * np.abs(fe0.a).max())
    assert np.all(np.abs(base["omega"] / fe0.natural_frequency - 1) < 5e-3)


def test_map_feeds_the_wing_model(dmap, strut_wing):
    out = dmap.evaluate()
    modes = ModalData(natural_frequency=out["omega"], damping_ratio=0.01, a=out["a"].reshape(-1, 2))
    mp = strut_wing.mass_properties()
    np.testing.assert_allclose(out["inertia"], [mp.I_xx, mp.I_yy, mp.I_xy, mp.I_zz], rtol=1e-12)
    wm = WingModel(Wing(strut_wing.planform, mp, modes), convention="wing")
    res = wm.evaluate(np.zeros((1, 3)), np.array([[10.0, 0.0, 0.0]]), np.zeros((1, 3)))
    assert np.all(np.isfinite(res["ddq"]))
    # a_y² ≤ I_xx (Cauchy–Schwarz for mass-normalised modes) for every mode of the map
    a = out["a"].reshape(-1, 2)
    assert np.sum(a[:, 1] ** 2) < out["inertia"][0]


def test_save_load_and_disk_cache(dmap, strut_wing, tmp_path, monkeypatch):
    p = dmap.save(tmp_path / "map.npz")
    back = DesignMap.load(p)
    v = _random_points(dmap, 1, seed=8)[0]
    for k, val in dmap.evaluate(**v).items():
        np.testing.assert_array_equal(back.evaluate(**v)[k], val)
    assert back.labels == dmap.labels and back.bounds == dmap.bounds
    monkeypatch.setenv("FLAPOPT_CACHE", str(tmp_path))
    box = {"strut_diameter": (0.35e-3, 0.45e-3)}
    first = build_design_map(strut_wing, box, n_modes=2, mesh_size=H)
    files = list((tmp_path / "design_maps").glob("*.npz"))
    assert len(files) == 1
    second = build_design_map(strut_wing, box, n_modes=2, mesh_size=H)
    np.testing.assert_array_equal(second.coefficients, first.coefficients)
    with pytest.raises(InputError, match="not a flapopt design map"):
        (tmp_path / "junk.npz").write_bytes(b"junk")
        DesignMap.load(tmp_path / "junk.npz")


def test_bad_boxes_and_values(dmap, strut_wing):
    with pytest.raises(InputError, match="unknown variable 'strut_wall'"):
        build_design_map(strut_wing, {"strut_wall": (1e-5, 2e-5)}, cache=False)
    with pytest.raises(InputError, match="0 < lo <= hi"):
        build_design_map(strut_wing, {"strut_diameter": (5e-4, 3e-4)}, cache=False)
    with pytest.raises(InputError, match="leaves the planform"):
        build_design_map(strut_wing, {"strut_diameter": (3e-4, 2e-2)}, cache=False)
    with pytest.raises(InputError, match="n_modes"):
        build_design_map(strut_wing, {"strut_diameter": (3e-4, 5e-4)}, n_modes=0, cache=False)
    with pytest.raises(InputError, match="outside the map's box"):
        dmap.evaluate(strut_diameter=1e-3)
    with pytest.raises(InputError, match="unknown design variable"):
        dmap.evaluate(strut_width=1e-3)
    with pytest.raises(InputError, match="this wing has"):
        build_design_map(dataclasses.replace(strut_wing, strut=None), {"strut_diameter": (3e-4, 5e-4)},
                         cache=False)


def test_one_check_of_design_variable_names(strut_wing):
    """check_design_variables is the one check; sized_definition keeps the materials by name."""
    with pytest.raises(InputError, match="design box: unknown variable 'strut_wall'; this wing has"):
        check_design_variables(strut_wing, ["strut_wall"], where="design box")
    with pytest.raises(InputError, match="unknown design variables 'a', 'b'; this wing has"):
        check_design_variables(strut_wing, {"a": 1, "b": 2, "strut_diameter": 1e-4})
    with pytest.raises(InputError, match="'membrane_density' change a material"):
        check_design_variables(strut_wing, ["membrane_density"], sizes_only=True)
    assert check_design_variables(strut_wing, ["strut_diameter"], sizes_only=True) == design_variables(strut_wing)
    new = sized_definition(strut_wing, {"membrane_thickness": 30e-6, "strut_diameter": 5e-4})
    assert (new.membrane.thickness, new.strut.diameter) == (30e-6, 5e-4)
    assert new.membrane.material == strut_wing.membrane.material and new.strut.material_ref == "cfrp-ud-t300"
    assert new.membrane.material_ref == strut_wing.membrane.material_ref
    with pytest.raises(InputError, match="change a material"):
        sized_definition(strut_wing, {"strut_density": 1500.0})


def test_rectangular_strut_section_map_against_fe():
    """The rectangular section (J by Roark's series, both orientations through fmax/fmin) on a strip."""
    text = """
[wing]
name = "bar-strip"
[planform]
kind = "table"
r_mm = [0.0, 20.0]
x_le_mm = [0.0, 0.0]
chord_mm = [2.0, 2.0]
[membrane]
thickness_um = 20.0
material = "kapton-hn"
[strut]
section = "rectangular"
width_um = 400.0
thickness_um = 200.0
material = "cfrp-ud-t300"
[flier]
body_mass_mg = 100.0
flapping_frequency_hz = 10.0
"""
    from flapopt.model.wing_file import loads_wing_definition

    d = loads_wing_definition(text)
    h = 0.5e-3
    m = build_design_map(d, {"strut_width": (0.3e-3, 0.5e-3), "strut_thickness": (0.15e-3, 0.35e-3)}, n_modes=2,
                         mesh_size=h, cache=False)
    assert m.function.name_in()[3:5] == ["strut_width", "strut_thickness"]
    for v in ({"strut_width": 0.45e-3, "strut_thickness": 0.2e-3},
              {"strut_width": 0.32e-3, "strut_thickness": 0.34e-3}):
        out = m.evaluate(**v)
        fe = wing_modes(m.definition_at(**v), n_modes=2, mesh_size=h, cache=False)
        assert np.all(np.abs(out["omega"] / fe.natural_frequency - 1) <= 5e-3)
        assert np.all(_a_error(out["a"].reshape(-1, 2), fe.a) <= 1e-2)
        np.testing.assert_allclose(out["strut_strain"], fe.strut_strain_peak, rtol=2e-2)


def test_chebyshev_lobatto_grids_are_nested_bit_for_bit():
    """The build reuses every reduced solve of a grid in the finer ones: the nodes of degree p are those of degree
    2p at even indices, exactly (the reuse is keyed by the node's floats)."""
    from flapopt.fem.design_map import _cheb_nodes

    for p in (1, 2, 4, 8, 16, 32, 64, 128, 256):
        fine, coarse = _cheb_nodes(2 * p), _cheb_nodes(p)
        assert np.array_equal(fine[::2], coarse)
        assert not np.isin(fine[1::2], coarse).any()


def test_map_build_progress_goes_to_stderr(strut_wing, capsys, monkeypatch):
    """FLAPOPT_PROGRESS=1: a tqdm bar on stderr, nothing on stdout (so --json output stays JSON); 0: silent."""
    box = {"strut_diameter": (0.35e-3, 0.45e-3)}
    for flag in ("1", "0"):
        monkeypatch.setenv("FLAPOPT_PROGRESS", flag)
        build_design_map(strut_wing, box, n_modes=2, mesh_size=5e-3, cache=False)
        out, err = capsys.readouterr()
        assert out == ""
        assert ("design map" in err) == (flag == "1")


def test_compact_polynomial_is_the_inlined_series(dmap):
    """The map's polynomials are compact Functions called from the SX graphs (one sparse product, not one SX
    instruction per term): the values and first and second derivatives of the map and of its peak deflection are
    those of the series written out term by term in SX (the same coefficients summed in another order)."""
    from conftest import casadi_has_call_nodes

    inline = dmap._build_functions(inline=True)
    assert dmap.deflection_function is not None
    for compact, ref in zip((dmap.function, dmap.deflection_function), inline, strict=True):
        assert compact.n_instructions() < ref.n_instructions() / 100 or not casadi_has_call_nodes()
        names = compact.name_in()
        # derivatives in log coordinates x = x0 exp(s), comparable across variables of very different size
        s, x0 = ca.SX.sym("s", len(names)), ca.SX.sym("x0", len(names))
        x = x0 * ca.exp(s)
        n_out = sum(compact.numel_out(i) for i in range(compact.n_out()))
        lam = ca.DM(np.random.default_rng(7).standard_normal(n_out))
        derived = []
        for f in (compact, ref):
            outs = ca.vertcat(*f.call([x[i] for i in range(len(names))]))
            derived.append(ca.Function("d", [s, x0], [outs, ca.jacobian(outs, s),
                                                      ca.hessian(ca.dot(lam, outs), s)[0]]))
        for v in _random_points(dmap, 8, seed=11):
            at = (np.zeros(len(names)), np.array([v.get(k, dmap.defaults[k]) for k in names]))
            for a, b in zip(derived[0](*at), derived[1](*at), strict=True):
                a, b = a.full(), b.full()
                assert np.all(np.isfinite(a)) and np.any(a != 0)
                np.testing.assert_allclose(a, b, rtol=1e-10, atol=1e-12 * np.max(np.abs(b)))
