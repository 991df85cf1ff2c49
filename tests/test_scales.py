"""Scales of the hover-type problems follow the flier (``flapopt.design.scales``): of the order of its
solution, exactly the reference values for the Table 5.1 hawkmoth, and small fliers converge as tightly
as the hawkmoth does."""

from __future__ import annotations

import dataclasses
import math

import pytest

from flapopt.design.hover import HoverProblem, HoverSpec
from flapopt.design.passive_pitch import hawkmoth_with_axis
from flapopt.design.scales import REFERENCE, scales_for
from flapopt.model.presets import hawkmoth_ch5, preset

START = {"roll_amplitude": math.radians(60), "pitch_amplitude": math.radians(55), "pitch_phase": 1.6}
TIGHT = {"ipopt.tol": 1e-14, "ipopt.acceptable_tol": 1e-14, "ipopt.max_iter": 3000}


def test_the_reference_flier_keeps_the_reference_scales_exactly():
    """The hawkmoth's NLP (and every number pinned on it) does not change."""
    for insect in (hawkmoth_ch5(), preset("hawkmoth-ch4"), hawkmoth_with_axis()):
        assert dataclasses.asdict(scales_for(insect)) == REFERENCE


@pytest.mark.parametrize("name", ["fruitfly", "bumblebee", "hawkmoth-ch5"])
def test_rigid_hover_optimum_is_as_tight_for_small_fliers(name):
    """The fruit fly (P_RMS ≈ 8 µW) against a solve to 1e-14: with the hawkmoth's 0.05 W power scale its
    objective was 3e-8 and Ipopt stopped 1.2e-4 rad short in roll amplitude (2e-7 in P_RMS)."""
    ins = preset(name)
    hp = HoverProblem(ins, HoverSpec(elastic=False))
    tight = HoverProblem(ins, HoverSpec(elastic=False), ipopt_options=TIGHT)
    sol, ref = hp.solve(hp.start(**START)), tight.solve(tight.start(**START))
    assert sol.converged and ref.converged
    p, p_ref = (hp.scales.power_W * math.sqrt(s.objective) for s in (sol, ref))
    assert p == pytest.approx(p_ref, rel=1e-9)
    assert abs(sol.variables["roll_amplitude"] - ref.variables["roll_amplitude"]) < 1e-8
    assert 1 / 3 < p / hp.scales.power_W < 3  # the power scale is of the order of the optimum


@pytest.mark.parametrize("name", ["fruitfly", "bumblebee", "hawkmoth-ch4"])
def test_torque_like_scales_follow_power_over_frequency(name):
    """Hinge, spring and actuator scales per flier: stiffness · 2πf / power and damping · (2πf)² / power are
    the same dimensionless numbers for every flier (torque per radian ∝ P/f); the transmission is hardware."""
    ref, ins = hawkmoth_ch5(), preset(name)
    s, s0 = scales_for(ins), scales_for(ref)
    for key in ("hinge_stiffness", "spring_stiffness", "actuator_stiffness"):
        g = getattr(s, key) * ins.frequency / s.power_W
        g0 = getattr(s0, key) * ref.frequency / s0.power_W
        assert g == pytest.approx(g0, rel=1e-12), key
    assert s.hinge_damping * ins.frequency**2 / s.power_W == pytest.approx(
        s0.hinge_damping * ref.frequency**2 / s0.power_W, rel=1e-12)
    assert s.transmission == s0.transmission
    if name == "fruitfly":  # 8 µW at 254 Hz against 0.05 W at 25 Hz: the hinge scale moves by ~1e-5
        assert s.hinge_stiffness < 1e-3 * s0.hinge_stiffness


def test_the_wing_co_design_uses_the_same_scaling_system():
    """One scaling system: the co-design's scales are a :class:`Scales` of ``flapopt.design.scales`` — the flier's
    (:func:`scales_for_flier`, the same numbers as :func:`scales_for` of the preset) with power and modes measured
    on its own start wing — and its NLP keeps the values it was built with (rigid P_RMS on Table 4.1's kinematics,
    0.06 |a₁|, 4π f · that)."""
    import numpy as np

    from flapopt.design.scales import Scales, scales_for_flier
    from flapopt.design.wing_design import DesignSpec, WingDesignProblem
    from flapopt.model.presets import preset_definition

    defn = preset_definition("hawkmoth-ch5")
    ins = hawkmoth_ch5()
    fl = scales_for_flier(ins.body_mass, ins.wing.planform.span, ins.wing.mass.mass, ins.coefficients.fluid_density,
                          ins.frequency)
    assert dataclasses.asdict(fl) == REFERENCE
    pb = WingDesignProblem(defn, design="stiffness", spec=DesignSpec(n_modes=1), intervals=6, mesh_size=8e-3,
                           kernels="interpreted")
    sc = pb.scales
    assert isinstance(sc, Scales)
    measured = {"power_W", "modal_amplitude", "modal_rate"}
    flier = scales_for_flier(defn.flier.body_mass, defn.planform.span, float(pb._structure0["mass"][0]),
                             defn.flier.coefficients.fluid_density, defn.flier.frequency)
    assert {k: v for k, v in dataclasses.asdict(sc).items() if k not in measured} == \
        {k: v for k, v in dataclasses.asdict(flier).items() if k not in measured}
    a1 = float(np.linalg.norm(pb._structure0["a"][:2]))
    assert sc.modal_amplitude == 0.06 * a1 and sc.modal_rate == 4 * math.pi * defn.flier.frequency * (0.06 * a1)
    assert pb.power_scale == sc.power_W == pb.p_ref and 0.01 < sc.power_W < 0.2  # the hawkmoth's ≈ 0.05 W
