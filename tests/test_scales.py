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
