"""Co-design of the wing structure and the hover kinematics (flapopt.design.wing_design, issue 14 phase 2).

Independent computations: the design-variable model against WingModel of the same wing; the abstract
(stiffness-scaled) and rigid designs against HoverProblem, which shares none of the co-design's
declaration; the designed wing re-evaluated from its own definition file (fresh FE) and re-simulated in
the time domain with all its modes (CVODES).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from flapopt.design.hover import HoverProblem, HoverSpec
from flapopt.design.wing_design import DesignSpec, WingDesignProblem
from flapopt.errors import InputError
from flapopt.fem.wing_modes import elastic_wing, wing_insect
from flapopt.model.design_model import DesignWingModel
from flapopt.model.presets import preset_definition
from flapopt.model.wing_model import OUTPUTS, WingModel

KIN = {"roll_amplitude": math.radians(59.0), "pitch_amplitude": math.radians(68.0), "pitch_phase": 1.6}


@pytest.fixture(scope="module")
def hawkmoth():
    return preset_definition("hawkmoth-ch5")


def test_design_model_equals_wing_model_of_the_same_wing(hawkmoth, rng):
    """a_k and the inertia as inputs give WingModel's numbers for that wing, every output (2 FE modes)."""
    wing = elastic_wing(hawkmoth, n_modes=2)
    ref = WingModel(wing, hawkmoth.flier.coefficients)
    dm = DesignWingModel(wing.planform, 2, hawkmoth.flier.coefficients)
    m = wing.mass
    for _ in range(5):
        th, dth, ddth = rng.normal(size=3), 30 * rng.normal(size=3), 3e4 * rng.normal(size=3)
        q, dq = 1e-5 * rng.normal(size=2), 3e-3 * rng.normal(size=2)
        wn, zeta = wing.modes.natural_frequency * (1 + 0.1 * rng.random()), np.array([0.01, 0.03])
        a = ref.function(th, dth, ddth, q, dq, wn, zeta)
        b = dm.function(th, dth, ddth, q, dq, wn, zeta, wing.modes.a.ravel(), [m.I_xx, m.I_yy, m.I_xy, m.I_zz])
        for name, x, y in zip(OUTPUTS, a, b, strict=True):
            x, y = np.asarray(x, float), np.asarray(y, float)
            np.testing.assert_allclose(y, x, rtol=1e-12, atol=1e-13 * max(1.0, np.max(np.abs(x))), err_msg=name)


def test_stiffness_design_is_the_hover_problem(hawkmoth):
    """design='stiffness' (own FE mode, ω₁ free, fuselage + 2 wings = the flier's mass) with the deflection bound
    lifted is the seed's hover problem: HoverProblem on wing_insect(file) gives the same optimum."""
    pb = WingDesignProblem(hawkmoth, design="stiffness", spec=DesignSpec(n_modes=1, deflection_limit=10.0),
                           intervals=20)
    sol = pb.solve(pb.start(design={"natural_frequency": 2 * math.pi * 85.0}, **KIN), recheck=True)
    hp = HoverProblem(insect=wing_insect(hawkmoth, n_modes=1), intervals=20)
    ref = hp.solve(hp.start(natural_frequency=2 * math.pi * 85.0, **KIN))
    assert sol.success and ref.converged
    assert pb.power_rms_nlp(sol) == pytest.approx(hp.power_rms_nlp(ref), rel=1e-8)
    for k in ("roll_amplitude", "pitch_amplitude", "pitch_phase", "natural_frequency"):
        assert sol.variables[k] == pytest.approx(ref.variables[k], rel=1e-7), k
    assert pb.total_mass(sol) == pytest.approx(hawkmoth.flier.body_mass, rel=1e-12)
    assert sol.floquet_max_abs == pytest.approx(ref.floquet_max_abs, rel=1e-6)
    # the time-domain re-check of the stiffness-scaled definition (every modulus × κ): fresh FE, CVODES
    chk = sol.checks["as_built"]
    assert chk["passed"] and chk["natural_frequencies_hz_fe"][0] == pytest.approx(
        sol.variables["natural_frequency"] / 2 / math.pi, rel=1e-9)


def test_rigid_design_is_the_rigid_hover_problem(hawkmoth):
    pb = WingDesignProblem(hawkmoth, design="rigid", intervals=20)
    sol = pb.solve(pb.start(**KIN), recheck=True)
    hp = HoverProblem(insect=wing_insect(hawkmoth, rigid=True), spec=HoverSpec(elastic=False), intervals=20)
    ref = hp.solve(hp.start(**KIN))
    assert sol.success and pb.power_rms_nlp(sol) == pytest.approx(hp.power_rms_nlp(ref), rel=1e-8)


@pytest.mark.parametrize("kwargs, needle", [
    ({"materials": "balsa+steel"}, "material pair"),
    ({"materials": ("kapton-hn", "unobtainium")}, "strut material"),
    ({"design": "magic"}, "design"),
    ({"design": "stiffness", "materials": "mylar+cfrp"}, "design='structure'"),
    ({"box": {"membrane_youngs_modulus": (1e9, 2e9)}, "materials": "mylar+cfrp"}, "material"),
    ({"box": {"strut_diameter": (10e-6, 50e-6)}, "materials": "mylar+cfrp"}, "manufacturing minimum"),
    ({}, "materials"),  # the Table 5.1 membrane is an inline material, not a table row
])
def test_bad_problem_arguments_are_refused(hawkmoth, kwargs, needle):
    with pytest.raises(InputError, match=needle):
        WingDesignProblem(hawkmoth, intervals=4, **kwargs)


def test_a_flier_lighter_than_its_wings_is_refused(hawkmoth):
    import dataclasses

    light = dataclasses.replace(hawkmoth, flier=dataclasses.replace(hawkmoth.flier, body_mass=50e-6))
    with pytest.raises(InputError, match="body mass"):
        WingDesignProblem(light, design="rigid", intervals=4)


@pytest.mark.parametrize("field, value", [("n_modes", 0), ("n_modes", 7), ("strain_limit_factor", 1.5),
                                          ("deflection_limit", 0.0), ("objective", "energy"),
                                          ("amplitude_bound", 4.0), ("power_rtol", -1.0)])
def test_bad_spec_fields_are_refused(field, value):
    with pytest.raises(InputError, match=field):
        DesignSpec(**{field: value})
