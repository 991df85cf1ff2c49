"""The seed's headline numbers for prescribed kinematics (§4.2.2 and the Table 5.2 optimum)."""

import math

import numpy as np
import pytest

from flapopt.analysis.wingbeat import evaluate_wingbeat
from flapopt.model.kinematics import Kinematics
from flapopt.model.presets import hawkmoth_ch5, preset


def lift_sweep(added_mass: bool, n_phase: int = 24):
    ins = preset("hawkmoth-ch4")
    phases = np.linspace(0.0, 2 * math.pi, n_phase, endpoint=False)
    lw = []
    for ph in phases:
        kin = Kinematics.harmonic(roll_amplitude=math.radians(60), pitch_amplitude=math.radians(45),
                                  pitch_phase=ph, frequency=25.0)
        wb = evaluate_wingbeat(ins.wing, kin, ins.coefficients, body_mass=ins.body_mass, n_times=400,
                               added_mass=added_mass, with_rigid_reference=False)
        lw.append(wb.summary["lift_to_weight"])
    return phases, np.array(lw)


def test_section_4_2_2_lift_to_weight_sweep():
    """Seed: mean vertical force ≈ 1.25 × weight, maximal near φ_β = π/2 (docs/validation.md)."""
    ph, lw_no_am = lift_sweep(False)
    _, lw_am = lift_sweep(True)
    # without added mass the sweep is symmetric about π/2 and peaks there
    assert ph[np.argmax(lw_no_am)] == pytest.approx(math.pi / 2, abs=0.3)
    assert lw_no_am.max() == pytest.approx(1.164, abs=0.01)
    # added mass adds lift and moves the maximum later in phase
    assert lw_am.max() > lw_no_am.max()
    assert math.pi / 2 - 0.3 < ph[np.argmax(lw_am)] < math.pi / 2 + 0.8
    # the seed's 1.25 lies between the two readings
    assert lw_no_am.max() < 1.25 < lw_am.max()


def test_table_5_2_optimum_is_a_hover_point_with_the_seed_power():
    """At the seed's optimum (Table 5.2) lift = weight and peak power ≈ 95 W/kg (two wings)."""
    ins = hawkmoth_ch5(84.6)
    kin = Kinematics.harmonic(roll_amplitude=math.radians(59.5), pitch_amplitude=math.radians(68.7),
                              pitch_phase=1.58, deviation_amplitude=math.radians(-0.47), deviation_phase=6.2)
    s = evaluate_wingbeat(ins.wing, kin, ins.coefficients, body_mass=ins.body_mass).summary
    assert s["lift_to_weight"] == pytest.approx(1.0, abs=0.01)
    assert s["peak_power_per_mass_W_per_kg"] == pytest.approx(95.0, rel=0.05)
    assert s["compliance_ratio"] > 1.2
    assert s["floquet_stable"]
