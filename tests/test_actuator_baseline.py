"""The linear actuator design's tie-break (a flat ridge k_a ∝ T² made unique) and the best-spring baseline."""

import dataclasses
import math

import numpy as np
import pytest

from flapopt.design.actuator_codesign import (
    BASELINE_STARTS,
    TIE_BREAK_RTOL,
    ActuatorCodesignProblem,
    ActuatorSpec,
    ActuatorTieBreakProblem,
    actuator_fractions,
    branch_bounds,
    ridge_hessian,
    ridge_samples,
    roll_spring_baseline,
    solve_on_ridge,
    tie_break,
)
from flapopt.design.passive_pitch import PassivePitchProblem, PassivePitchSpec, wing_with_axis_offset
from flapopt.errors import InputError
from flapopt.model.presets import hawkmoth_ch5

OPTS = {"ipopt.max_iter": 500}
PLAIN_START = {"roll_amplitude": math.radians(50), "pitch_amplitude": math.radians(65), "pitch_phase": 1.6,
               "natural_frequency": 2 * math.pi * 84.6}


def _le_moth():
    moth = hawkmoth_ch5()
    return dataclasses.replace(moth, wing=wing_with_axis_offset(moth.wing, 11.62e-3))


@pytest.fixture(scope="module")
def plain():
    """The prescribed-roll (passive-pitch) optimum: the co-design's start and the plain baseline (on the
    leading edge the Floquet constraint is inactive there, so it is solved without its rows)."""
    pp = PassivePitchProblem(_le_moth(), PassivePitchSpec(stability_margin=None), ipopt_options=OPTS)
    ps = pp.solve(pp.start(**PLAIN_START))
    assert ps.success
    return pp, ps


@pytest.fixture(scope="module")
def linear(plain):
    """First stage (least RMS drive power) and the tie-break of the linear co-design."""
    pp, ps = plain
    ap = ActuatorCodesignProblem(_le_moth(), ActuatorSpec(kind="linear"), ipopt_options=OPTS)
    sol = ap.solve(ap.start_from(ps, pp))
    assert sol.success, sol.reasons
    tb = ActuatorTieBreakProblem(_le_moth(), ActuatorSpec(kind="linear"), ipopt_options=OPTS)
    tsol, info = tie_break(ap, sol, tb)
    assert tsol.success, tsol.reasons
    P = tsol.variables
    fix = {"transmission": P["transmission"], "actuator_stiffness": P["actuator_stiffness"]}
    anchor = solve_on_ridge(ap, sol, fix, branch_bounds(ap, sol))
    assert anchor.converged
    return ap, sol, tb, tsol, info, anchor


def test_tie_break_keeps_the_optimum_power_and_picks_the_least_utilised_design_on_the_ridge(linear):
    ap, sol, tb, tsol, info, anchor = linear
    act = ap.spec.linear
    P_star = ap.power_rms_nlp(sol)
    P = tb.power_rms_nlp(tsol)
    # the power is the optimum's to the stated tolerance (the budget met to Ipopt's constraint tolerance, 1e-8
    # relative), and no lower than it (the first stage is the optimum)
    assert P <= (1 + TIE_BREAK_RTOL) * P_star * (1 + 1e-8)
    assert P >= P_star * (1 - 1e-7)
    assert info["power_rms_W"] == P and info["power_optimum_W"] == P_star
    # the rule's optimum: the stroke and voltage fractions equal (stroke ∝ 1/T, V ∝ T along the ridge), u = both
    f_s, f_v = actuator_fractions(tsol, act)
    u = tsol.variables["utilisation"]
    assert f_s == pytest.approx(f_v, rel=1e-3) and u == pytest.approx(max(f_s, f_v), rel=1e-3)
    # the first stage sits on the stroke limit; the tie-break moves T, keeps K = k_a / T² (to the power window)
    assert actuator_fractions(sol, act)[0] == pytest.approx(1.0, abs=1e-3) and u < 0.5
    K0 = sol.variables["actuator_stiffness"] / sol.variables["transmission"] ** 2
    assert info["roll_stiffness_Nm_per_rad"] == pytest.approx(K0, rel=0.02)
    assert "transmission" in info["fixed_by_tie_break"][0] and "actuator_stiffness" in info["fixed_by_tie_break"][1]
    # every sampled ridge design (T fixed, all else re-optimised) inside the power window uses its actuator more
    T = tsol.variables["transmission"]
    rows = ridge_samples(ap, sol, T * np.array([0.5, 0.7, 1.4, 2.0]), reference_W=P_star)
    inside = [r for r in rows if r["converged"] and r["power_excess_rel"] <= TIE_BREAK_RTOL]
    assert len(inside) >= 3  # the ridge is flat: the rule decides, not the power
    assert all(r["utilisation"] >= u * (1 - 1e-6) for r in inside)
    assert all(abs(r["roll_stiffness_Nm_per_rad"] / K0 - 1) < 1e-2 for r in inside)
    # on the first stage's branch (the flexible wing), not the stiff-wing local optimum's
    assert all(r["natural_frequency_hz"] < 1.5 * sol.variables["natural_frequency"] / 2 / math.pi for r in inside)


def test_reduced_hessian_is_null_along_k_a_proportional_to_t_squared(linear):
    ap, *_, anchor = linear
    h = ridge_hessian(ap, anchor)
    assert h["hessian"] is not None
    small, large = h["eigenvalues"]
    assert large > 1.0  # across the ridge: K = k_a / T² detunes the roll oscillator
    assert abs(small) / large < 1e-3 and h["near_null_angle_to_ridge_deg"] < 1.0


def test_best_roll_spring_baseline_cannot_cost_more_and_a_vanishing_spring_is_the_plain_baseline(plain, linear):
    pp, ps = plain
    P_plain = pp.power_rms_nlp(ps)
    qp = PassivePitchProblem(_le_moth(), PassivePitchSpec(roll_spring=True, stability_margin=None), ipopt_options=OPTS)
    # k_r = 0 from the plain baseline's start: the plain NLP (the spring variable held at zero)
    z = qp.solve(qp.start(**PLAIN_START), fix={"roll_spring_stiffness": 0.0}, recheck=False)
    assert z.converged and qp.power_rms_nlp(z) == pytest.approx(P_plain, rel=1e-7)
    # the default start and one more (two of the script's eight)
    qs, rows = roll_spring_baseline(qp, starts=(BASELINE_STARTS[1], BASELINE_STARTS[2]))
    assert qs.success, qs.reasons
    P_spring = qp.power_rms_nlp(qs)
    assert P_spring <= P_plain * (1 + 1e-9)  # a free extra spring cannot hurt (k_r = 0 is admissible)
    assert qs.variables["roll_spring_stiffness"] > 0 and P_spring < 0.9 * P_plain
    assert P_spring == pytest.approx(min(r["power_rms_W"] for r in rows if r["stable_with_margin"]), rel=1e-9)
    # the actuator's saving against this baseline is smaller than against the plain one, and still positive
    ap, _, tb, tsol, *_ = linear
    P_act = tb.power_rms_nlp(tsol)
    assert 0 < 1 - P_act / P_spring < 1 - P_act / P_plain


def test_roll_spring_options_are_checked():
    with pytest.raises(InputError, match="roll_spring_bounds"):
        PassivePitchSpec(roll_spring_bounds=(-1.0, 1.0))
    with pytest.raises(InputError, match="tie-break"):
        ActuatorTieBreakProblem(_le_moth(), ActuatorSpec(kind="linear", objective="wing_rms"))
