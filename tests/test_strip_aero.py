"""Strip aerodynamics of a wing with a moving hinge (flapopt.model.strip_aero)."""

import math

import casadi as ca
import numpy as np
import pytest
from free_flight_reference import strip_loads

from flapopt.errors import InputError
from flapopt.model.aero import AeroCoefficients, ShapeIntegrals, aero_loads, blade_element_loads
from flapopt.model.presets import preset
from flapopt.model.strip_aero import StripAero, span_nodes, strip_aero_loads
from flapopt.model.wing import ChordDistribution, SemiEllipse

PLANFORMS = {
    "hawkmoth-ch4": preset("hawkmoth-ch4").wing.planform,
    "hawkmoth-ch5": preset("hawkmoth-ch5").wing.planform,
    "taper": ChordDistribution(0.05, lambda r: 0.02 * (1 - 0.6 * r / 0.05), lambda r: -0.004 - 0.0 * r),
}


def _num(f, *args):
    return [np.asarray(v, float).ravel() for v in f(*args)]


def _states(rng, n, translating=True):
    for _ in range(n):
        om, omd = rng.normal(size=3) * 100.0, rng.normal(size=3) * 1e4
        u0 = rng.normal(size=3) * 2.0 if translating else np.zeros(3)
        a0 = rng.normal(size=3) * 300.0 if translating else np.zeros(3)
        yield u0, a0, om, omd


def _rel(a, b):
    return float(np.abs(a - b).max() / np.abs(b).max())


@pytest.mark.parametrize("name", ["hawkmoth-ch4", "hawkmoth-ch5"])
def test_zero_hinge_velocity_reproduces_the_factorised_loads(name, rng):
    pf, co = PLANFORMS[name], AeroCoefficients()
    sh = ShapeIntegrals.from_planform(pf)
    o, od = ca.SX.sym("o", 3), ca.SX.sym("od", 3)
    factorised = ca.Function("f", [o, od], list(aero_loads(o, od, sh, co)))
    strips = {k: StripAero(pf, co, order=k).function() for k in (4, 8, 24)}
    worst = dict.fromkeys(strips, 0.0)
    for u0, a0, om, omd in _states(rng, 30, translating=False):
        F0, M0 = _num(factorised, om, omd)
        for k, f in strips.items():
            F, M = _num(f, u0, a0, om, omd)
            worst[k] = max(worst[k], _rel(F, F0), _rel(M, M0))
    assert worst[24] <= 1e-8  # spectral in θ: 24 nodes reach round-off for the semi-ellipse
    assert worst[4] > worst[8] > worst[24]  # and it converges with the order


def test_zero_hinge_velocity_agrees_with_the_explicit_blade_sum(rng):
    pf, co = PLANFORMS["hawkmoth-ch4"], AeroCoefficients()
    f = StripAero(pf, co).function()
    om, omd = rng.normal(size=(5, 3)) * 100.0, rng.normal(size=(5, 3)) * 1e4
    Fb, Mb = blade_element_loads(pf, co, om, omd, n_elements=2000)
    for i in range(5):
        F, M = _num(f, np.zeros(3), np.zeros(3), om[i], omd[i])
        assert _rel(F, Fb[i]) <= 1e-6 and _rel(M, Mb[i]) <= 1e-6


@pytest.mark.parametrize("name", list(PLANFORMS))
@pytest.mark.parametrize("reference_x", [0.0, 2e-3])
def test_translating_wing_equals_an_independent_strip_sum_on_the_same_nodes(name, reference_x, rng):
    pf, co = PLANFORMS[name], AeroCoefficients()
    sa = StripAero(pf, co, order=20, reference_x=reference_x)
    f = sa.function()
    for u0, a0, om, omd in _states(rng, 20):
        F, M = _num(f, u0, a0, om, omd)
        Fs, Ms = strip_loads(sa.nodes, co, u0, a0, om, omd, rot_damp=sa.shape.rot_damp, reference_x=reference_x)
        assert _rel(F, Fs) <= 1e-12 and _rel(M, Ms) <= 1e-12


def test_translating_wing_converges_with_the_quadrature_order(rng):
    """With translation the flow angle may flip along the span: algebraic convergence (≈ N⁻³), checked
    against a 100 000-strip midpoint sum of the independent strip model."""
    pf, co = PLANFORMS["hawkmoth-ch4"], AeroCoefficients()
    N = 100_000
    e = np.linspace(0.0, 0.5 * math.pi, N + 1)
    th = 0.5 * (e[1:] + e[:-1])
    r = pf.span * np.sin(th)
    fine = {"r": r, "dr": pf.span * np.cos(th) * np.diff(e), "chord": pf.chord(r), "leading_edge": pf.leading_edge(r),
            "trailing_edge": pf.trailing_edge(r), "mid_chord": pf.mid_chord(r)}
    fs = {k: StripAero(pf, co, order=k).function() for k in (16, 64)}
    err = {k: 0.0 for k in fs}
    for u0, a0, om, omd in _states(rng, 6):
        Fr, Mr = strip_loads(fine, co, u0, a0, om, omd)
        for k, f in fs.items():
            F, M = _num(f, u0, a0, om, omd)
            err[k] = max(err[k], _rel(F, Fr), _rel(M, Mr))
    assert err[64] <= 2e-6 and err[64] < err[16]


def test_pure_translation_is_a_flat_plate_at_zero_incidence():
    """Ω = 0, hinge moving along −x at U: flow along +x onto the leading edge, AoA = 0: only drag
    ½ ρ U² C_D,0 A along +x, no lift; the moment is that force's arm about the hinge."""
    pf, co = SemiEllipse(0.05, 0.01, 0.01), AeroCoefficients()
    U = 3.0
    F, M = _num(StripAero(pf, co, order=32).function(), np.array([-U, 0, 0]), np.zeros(3), np.zeros(3), np.zeros(3))
    drag = 0.5 * co.fluid_density * U**2 * co.drag_min * pf.area
    assert F == pytest.approx([drag, 0.0, 0.0], rel=1e-12, abs=1e-12 * drag)
    # m_z = −∫ r dF_x: the drag's moment about the hinge, arm ∫ r c dr / A
    assert M[2] == pytest.approx(-drag * pf.chord_moment(1, 1) / pf.area, rel=1e-12)
    assert abs(M[0]) <= 1e-12 * abs(M[2]) and abs(M[1]) <= 1e-12 * abs(M[2])


def test_added_mass_sees_the_hinge_acceleration():
    pf, co = SemiEllipse(0.05, 0.01, 0.0), AeroCoefficients()
    f = StripAero(pf, co, order=32).function()
    a = 100.0
    F, _ = _num(f, np.zeros(3), np.array([0.0, 0.0, a]), np.zeros(3), np.zeros(3))
    lam = math.pi / 4 * co.fluid_density * pf.chord_moment(0, 2)  # ∫ π ρ (c/2)² dr
    assert F[2] == pytest.approx(-lam * a, rel=1e-12)


def test_loads_work_on_mx_and_dm_and_the_one_call_form():
    pf = PLANFORMS["hawkmoth-ch5"]
    args = [ca.DM([0.1, 0.2, 0.3]), ca.DM([1.0, 2.0, 3.0]), ca.DM([50.0, 5.0, 80.0]), ca.DM([1e3, 2e3, 3e3])]
    F_dm, M_dm = strip_aero_loads(pf, None, *args)
    syms = [ca.MX.sym(f"a{i}", 3) for i in range(4)]
    F_mx, M_mx = strip_aero_loads(pf, None, *syms)
    F2, M2 = ca.Function("f", syms, [F_mx, M_mx])(*args)
    assert np.allclose(np.asarray(F2), np.asarray(F_dm), rtol=1e-14, atol=0)
    assert np.allclose(np.asarray(M2), np.asarray(M_dm), rtol=1e-14, atol=0)


def test_nodes_integrate_the_planform():
    pf = PLANFORMS["hawkmoth-ch4"]
    nd = span_nodes(pf, 24)
    assert np.sum(nd["chord"] * nd["dr"]) == pytest.approx(pf.area, rel=1e-13)
    assert np.sum(nd["r"] ** 2 * nd["chord"] * nd["dr"]) == pytest.approx(pf.chord_moment(2, 1), rel=1e-13)


@pytest.mark.parametrize("kwargs, word", [
    ({"order": 1}, "order"), ({"order": 401}, "order"), ({"order": 2.5}, "order"), ({"eps": 0.0}, "eps"),
    ({"eps": float("nan")}, "eps"), ({"reference_x": float("inf")}, "reference_x"),
])
def test_bad_options_are_input_errors(kwargs, word):
    with pytest.raises(InputError, match=word):
        StripAero(PLANFORMS["hawkmoth-ch4"], **kwargs)


def test_bad_planform_and_coefficients_are_input_errors():
    with pytest.raises(InputError, match="planform"):
        StripAero("ellipse")
    with pytest.raises(InputError, match="coefficients"):
        StripAero(PLANFORMS["taper"], {"lift_max": 1.8})
