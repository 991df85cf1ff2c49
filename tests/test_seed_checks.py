"""The seed's headline numbers for prescribed kinematics (§4.2.2 and the Table 5.2 optimum).

Each check is against a number or statement of the seed, with its tolerance stated, or against an
independent computation. flapopt's own outputs are never pinned.
"""

import math

import numpy as np
import pytest

from flapopt.analysis.wingbeat import evaluate_wingbeat
from flapopt.model.kinematics import Kinematics
from flapopt.model.presets import hawkmoth_ch5, preset
from flapopt.studies import reproduce as rp

# Table 4.1 hawkmoth, written out again here so the independent route shares no code with flapopt
SPAN, SEMI_MINOR, OFFSET_X = 51.9e-3, 11.62e-3, 11.62e-3
BODY_MASS, G, RHO = 1.648e-3, 9.81, 1.29
CL_MAX, CD_MAX, CD_0 = 1.8, 3.4, 0.4
FREQ, ROLL, PITCH = 25.0, math.radians(60.0), math.radians(45.0)


def _rotation(a, b):
    """R = R_y(β) R_x(α) (γ = 0) for arrays of angles, (N, 3, 3); v_wing = R v_inertial (Eq. 4.3–4.5)."""
    ca, sa, cb, sb = np.cos(a), np.sin(a), np.cos(b), np.sin(b)
    one, zero = np.ones_like(a), np.zeros_like(a)
    rx = np.stack([np.stack([one, zero, zero], -1), np.stack([zero, ca, sa], -1), np.stack([zero, -sa, ca], -1)], -2)
    ry = np.stack([np.stack([cb, zero, -sb], -1), np.stack([zero, one, zero], -1), np.stack([sb, zero, cb], -1)], -2)
    return ry @ rx


def _omega(t, phase, h=1e-7):
    """Ω in wing components from [Ω]× = R Ṙᵀ, Ṙ by central differences, (N, 3)."""
    def rot(tt):
        return _rotation(ROLL * np.sin(2 * math.pi * FREQ * tt), PITCH * np.sin(2 * math.pi * FREQ * tt + phase))

    W = rot(t) @ np.swapaxes((rot(t + h) - rot(t - h)) / (2 * h), 1, 2)
    return np.stack([W[:, 2, 1], W[:, 0, 2], W[:, 1, 0]], axis=1), rot(t)


def independent_lift_to_weight(phase, added_mass, n=400):
    """Two-wing mean vertical force / weight of the rigid Table 4.1 wing, numpy only.

    Quasi-steady strip forces with the flow angle written out (Eq. 4.16–4.21, drag along the
    relative flow), span integrals of the semi-ellipse c = 2b√(1 − r²/R²) in closed form
    (∫r²c dr = πbR³/8, ∫λr dr = πρb²R²/4, ∫λ dr = 2πρb²R/3 with λ = πρ(c/2)²), added mass on
    the mid-chord line x = x_s (Eq. 4.28–4.31), up = −X (docs/conventions.md).
    """
    t = np.arange(n) / (n * FREQ)
    om, R = _omega(t, phase)
    ut, un = om[:, 2], -om[:, 0]  # chordwise and normal flow per unit span
    aoa, v2 = np.arctan2(un, ut), ut**2 + un**2
    cl = CL_MAX * np.sin(2 * aoa)
    cd = 0.5 * (CD_MAX + CD_0) - 0.5 * (CD_MAX - CD_0) * np.cos(2 * aoa)
    q = 0.5 * RHO * v2 * math.pi * SEMI_MINOR * SPAN**3 / 8
    fx = q * (cd * np.cos(aoa) - cl * np.sin(aoa))
    fz = q * (cd * np.sin(aoa) + cl * np.cos(aoa))
    if added_mass:
        hd = 1e-6
        dom = (_omega(t + hd, phase)[0] - _omega(t - hd, phase)[0]) / (2 * hd)
        lam_r = math.pi * RHO * SEMI_MINOR**2 * SPAN**2 / 4
        lam_0 = 2 * math.pi * RHO * SEMI_MINOR**2 * SPAN / 3
        fz = fz - lam_r * (om[:, 1] * om[:, 2] + dom[:, 0]) + lam_0 * OFFSET_X * dom[:, 1]
    f_wing = np.stack([fx, np.zeros_like(fx), fz], axis=1)
    f_inertial = np.einsum("nji,nj->ni", R, f_wing)  # Rᵀ f
    return float(2 * np.mean(-f_inertial[:, 0]) / (BODY_MASS * G))


def flapopt_lift_to_weight(phase, added_mass):
    ins = preset("hawkmoth-ch4")
    kin = Kinematics.harmonic(roll_amplitude=ROLL, pitch_amplitude=PITCH, pitch_phase=phase, frequency=FREQ)
    return evaluate_wingbeat(ins.wing, kin, ins.coefficients, body_mass=ins.body_mass, n_times=400,
                             added_mass=added_mass, with_rigid_reference=False).summary["lift_to_weight"]


@pytest.mark.parametrize("added_mass", [False, True])
def test_section_4_2_2_lift_by_an_independent_route(added_mass):
    """flapopt's factorised CasADi loads = the written-out numpy computation at any phase.

    Tolerance 1e-6: both sum the same 400 samples; only the finite-difference Ω of the numpy route
    (h = 1e-7 s, ≈ 1e-9 relative) and Ω̇ (h = 1e-6 s) differ.
    """
    for phase in (0.3, math.pi / 2, 2.0, 4.4):
        assert flapopt_lift_to_weight(phase, added_mass) == pytest.approx(
            independent_lift_to_weight(phase, added_mass), rel=1e-6)


def test_section_4_2_2_lift_to_weight_sweep(tmp_path):
    """Seed §4.2.2: the maximum mean vertical force is ≈ 1.25 × weight, near φ_β = π/2.

    flapopt's reported maxima (the ``lift`` rows of ``flapopt reproduce``) are checked against a
    brute-force maximum of the independent route over 360 phases, and the seed's 1.25 must lie
    between the two readings (without / with added mass), since the seed does not say which it used.
    """
    rows = {r.quantity: r.flapopt for r in rp.study_lift(rp.Context(fast=True, out=tmp_path, figures=False))}
    phases = np.linspace(0.0, 2 * math.pi, 360, endpoint=False)
    for am, label in ((False, "no added mass"), (True, "with added mass")):
        grid = np.array([independent_lift_to_weight(p, am) for p in phases])
        i = int(np.argmax(grid))
        # the grid maximum is below the true one by ≤ ½|f″|(π/360)² ≈ 4e-5 (|f″| ≈ 1); the search stops at 1e-4 rad
        assert rows[f"§4.2.2 max mean vertical force / weight, {label}"] == pytest.approx(grid[i], rel=1e-4)
        assert rows[f"§4.2.2 φ_β of the maximum, {label}"] == pytest.approx(phases[i], abs=2 * math.pi / 360)
    # the seed's 1.25 lies between the two readings
    no_am = rows["§4.2.2 max mean vertical force / weight, no added mass"]
    with_am = rows["§4.2.2 max mean vertical force / weight, with added mass"]
    assert no_am < 1.25 < with_am
    # without added mass φ_β enters only through sin β: the sweep is symmetric about π/2 and peaks there
    for d in (0.2, 0.7):
        assert flapopt_lift_to_weight(math.pi / 2 + d, False) == pytest.approx(
            flapopt_lift_to_weight(math.pi / 2 - d, False), rel=1e-9)
    assert rows["§4.2.2 φ_β of the maximum, no added mass"] == pytest.approx(math.pi / 2, abs=1e-3)


def test_table_5_2_optimum_is_a_hover_point_with_the_seed_power():
    """At the seed's optimum (Table 5.2): lift = weight, P_max ≈ 95 W/kg (two wings), and the Fig. 5.6
    statements: Λ > 1 for ω₁ ≥ 84.6 Hz, tending to 1 as the wing stiffens.

    Tolerances: lift ±0.01 (an optimum that §5.2.3 says is not fully converged, with kinematics
    printed to 3 digits, whose rounding alone moves lift by ≈ 0.2 %); P_max ±5 % (a peak of |P(t)|
    given to 2 digits, the reproduction's tolerance).
    """
    kin = Kinematics.harmonic(roll_amplitude=math.radians(59.5), pitch_amplitude=math.radians(68.7),
                              pitch_phase=1.58, deviation_amplitude=math.radians(-0.47), deviation_phase=6.2)
    lam = []
    for f1 in (84.6, 100.0, 200.0, 400.0):
        ins = hawkmoth_ch5(f1)
        s = evaluate_wingbeat(ins.wing, kin, ins.coefficients, body_mass=ins.body_mass).summary
        assert s["floquet_stable"]
        lam.append(s["compliance_ratio"])
        if f1 == 84.6:
            assert s["lift_to_weight"] == pytest.approx(1.0, abs=0.01)
            assert s["peak_power_per_mass_W_per_kg"] == pytest.approx(95.0, rel=0.05)
    excess = np.array(lam) - 1
    assert np.all(excess > 0)  # "in the range where ω₁ ≥ 84.6 Hz, the compliance power ratio is greater than one"
    assert np.all(np.diff(excess) < 0) and excess[-1] < 0.1 * excess[0]  # "asymptotically approaches one"
