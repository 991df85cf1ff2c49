"""Ch. 2 reproductions: forcing split, Appendix B closed forms, Fig. 2.9, beat, sensitivity studies."""

import dataclasses
import math

import numpy as np
import pytest

from flapopt.analysis.simulate import integrate
from flapopt.model.presets import hawkmoth_ch5
from flapopt.model.wing import ModalData
from flapopt.model.wing_model import WingModel
from flapopt.studies import ch2_analytic as an
from flapopt.studies import ch2_modal as m

T = np.arange(0.0, 0.3, 2e-4)


def _library_response(case, t, x0, mode=0):
    """Eq. 2.14 through the library's Lagrangian model (all three forcing terms at once)."""
    w, a = m.modal_vectors()
    md = ModalData(natural_frequency=[w[mode]], damping_ratio=[0.0], a=[a[mode]])
    model = WingModel(hawkmoth_ch5().wing.with_modes(md), convention="ch2")
    return integrate(model, case.kinematics(), x0, t)[:, 0]


def test_per_term_responses_add_up_to_the_lagrangian_model():
    """Linearity: the three single-term ODEs (structure.forcing_terms) sum to the full Eq. 2.14."""
    r = m.responses(m.FORWARD, T, terms=(*m.FORCING, *m.FREE), modes=(0,))[0]
    ref = _library_response(m.FORWARD, T, [0.0, 0.0])
    assert np.max(np.abs(r["total"] - ref)) < 1e-7 * np.max(np.abs(ref))
    # superposition with an initial condition (used by Fig. 2.11)
    x0 = [0.05, -20.0]
    ref_ic = _library_response(m.FORWARD, T, x0)
    sup = r["total"] + x0[0] * r["free_q"] + x0[1] * r["free_dq"]
    assert np.max(np.abs(sup - ref_ic)) < 1e-7 * np.max(np.abs(ref_ic))


def test_excitation_terms_time_and_frequency_domain():
    """Fig. 2.5–2.6: Euler > Coriolis > centrifugal; stiffness/Coriolis at 2ω_d, Euler at ω_d, centrifugal 3ω_d."""
    fd = m.FLAP_FREQUENCY_HZ
    tp = np.arange(0.0, 20 / fd, 1 / (fd * 200))
    w, a = m.modal_vectors()
    ex = m.excitation(m.FORWARD, tp, a[0])
    rms = {k: np.std(ex[k]) for k in m.FORCING}
    assert rms["euler"] > rms["coriolis"] > rms["centrifugal"]
    dom = {k: int(np.argmax(m.harmonic_content(tp, ex[k], fd, 6))) + 1 for k in (*m.FORCING, "softening")}
    assert dom == {"euler": 1, "coriolis": 2, "softening": 2, "centrifugal": 3}
    # the stiffness term is exactly α̇² cos² β + β̇² (Eq. 2.14)
    k = m.FORWARD.kinematics().evaluate(tp)
    soft = k["rates"][:, 0] ** 2 * np.cos(k["angles"][:, 1]) ** 2 + k["rates"][:, 1] ** 2
    assert np.allclose(ex["softening"], soft, rtol=1e-12, atol=1e-9)
    # PSD peak of the Coriolis term at 2ω_d
    f, p = m.psd(tp, ex["coriolis"])
    assert f[np.argmax(p)] == pytest.approx(2 * fd, abs=0.5)


def test_mode_one_is_dominated_by_coriolis_and_beats_at_eq_2_25():
    tb = np.arange(0.0, 2.0, 5e-4)
    r = m.responses(m.FORWARD, tb, modes=(0,), terms=m.FORCING)[0]
    s = m.shares(np.stack([r[k] for k in m.FORCING]))
    assert s.sum() == pytest.approx(100.0)
    assert s[2] > s[0] > s[1]  # Coriolis > Euler > centrifugal (Fig. 2.7)
    w, _ = m.modal_vectors()
    f_beat = abs(m.omega_avg(m.FORWARD, w)[0] - 2 * m.FORWARD.omega_d) / (2 * math.pi)
    assert m.envelope_frequency(tb, r["coriolis"]) == pytest.approx(f_beat, rel=0.03)


def test_yaw_parameter_sweep_equals_direct_solution_and_coriolis_vanishes_without_yaw():
    g = [0.0, 0.12]
    parts = m.responses_vs_deviation(m.HOVER, T, g, lti=True)
    direct = m.responses(m.HOVER.with_deviation(0.12), T, lti=True, modes=(0,))[0]
    for j, k in enumerate(m.FORCING):
        assert np.allclose(parts[1, j], direct[k], rtol=0, atol=1e-7 * np.max(np.abs(direct["total"])))
    assert np.max(np.abs(parts[0, 2])) == 0.0
    sh = m.shares(parts)
    assert sh[0, 2] == 0.0 and sh[1, 2] > 50.0


def test_initial_condition_readings_bracket_the_zero_ic_share():
    t = np.arange(0.0, 0.3, 5e-4)
    a = m.initial_condition_grid(m.FORWARD, t, n=5)
    b = m.initial_condition_grid(m.FORWARD, t, n=5, reading="coriolis")
    zero = m.shares(np.stack([m.responses(m.FORWARD, t, modes=(0,))[0][k] for k in m.FORCING]))[2]
    assert a["coriolis_share"].min() < zero < b["coriolis_share"].max()
    assert not np.allclose(a["coriolis_share"], b["coriolis_share"])


def test_damping_removes_the_beat():
    t = np.arange(0.0, 3.0, 5e-4)
    q = m.responses(m.FORWARD, t, zeta=0.01, modes=(0,), terms=("coriolis",))[0]["coriolis"]
    early, late = m.modulation_depth(q[t < 0.5]), m.modulation_depth(q[t > 2.5])
    assert early > 0.5 and late < 0.1 * early
    h = m.harmonic_content(t[t > 2.5], q[t > 2.5], m.FLAP_FREQUENCY_HZ, 4)
    assert np.argmax(h) == 1  # forced vibration at 2ω_d only


def test_strains_at_table_2_6_point():
    eps = m.strains(m.FORWARD, T)
    r = m.responses(m.FORWARD, T, normalised=False)
    assert np.allclose(eps[:, 1], 1577.0 * r[0]["total"] - 96.7 * r[1]["total"])
    mx = np.max(np.abs(eps), axis=0)
    assert mx[1] > mx[2] > mx[0]  # ε_y of mode 1 dominates with Tables 2.3–2.6 (the seed says τ_xy)


# ------------------------------------------------------------------------------------------------
# Appendix B
# ------------------------------------------------------------------------------------------------
def test_each_appendix_b_solution_solves_its_ode_from_rest():
    t = np.linspace(0.0, 0.08, 16001)
    dt = t[1] - t[0]
    w, a = m.modal_vectors()
    b = an.appendix_b(m.FORWARD, t, a[0], w[0])
    W = b["omega_avg"]
    n_terms = 0
    for k in m.FORCING:
        for name, _, Tn, q in b[k]:
            qdd = (q[2:] - 2 * q[1:-1] + q[:-2]) / dt**2
            res = qdd + W**2 * q[1:-1] - Tn[1:-1]
            assert np.max(np.abs(res)) < 1e-5 * np.max(np.abs(Tn)), name
            assert q[0] == pytest.approx(0.0, abs=1e-15)
            dq0 = (-3 * q[0] + 4 * q[1] - q[2]) / (2 * dt)
            assert abs(dq0) < 1e-4 * np.max(np.abs(np.diff(q))) / dt, name
            n_terms += 1
    assert n_terms == 14


def test_forcing_split_reproduces_the_bessel_forcing_and_b62_is_a_slip():
    t = np.linspace(0.0, 0.1, 3001)
    w, a = m.modal_vectors()
    for case in (m.FORWARD, m.HOVER):
        b = an.appendix_b(case, t, a[0], w[0])
        bf = an.bessel_forcing(case, t, a[0])
        for k in m.FORCING:
            assert np.allclose(sum(x[2] for x in b[k]), bf[k], rtol=0, atol=1e-12 * np.max(np.abs(bf[k])))
    # B.62 as printed (¼) does not sum to the forcing
    e = b["euler"]
    printed = an.EULER_T2_AS_PRINTED * e[1][1] * (1 - np.cos(2 * m.HOVER.omega_d * t))
    s = sum(x[2] for x in e) - e[1][2] + printed
    assert np.max(np.abs(s - bf["euler"])) > 0.01 * np.max(np.abs(e[1][2]))
    # the Bessel approximation approaches the exact forcing as β₀ → 0
    small = dataclasses.replace(m.FORWARD, pitch_amplitude=0.05)
    ex = m.excitation(small, t, a[0])
    bs = an.bessel_forcing(small, t, a[0])
    err = np.max(np.abs(ex["euler"] - bs["euler"])) / np.max(np.abs(ex["euler"]))
    big = np.max(np.abs(m.excitation(m.FORWARD, t, a[0])["euler"] - an.bessel_forcing(m.FORWARD, t, a[0])["euler"]))
    assert err < 0.01 and err * np.max(np.abs(ex["euler"])) < big


def test_fig_2_9_analytic_and_numeric_agree_as_the_seed_reports():
    """'agree reasonably well, the numeric response slightly larger at the peaks' (§2.3.5)."""
    r = an.compare(m.FORWARD, np.arange(0.0, 0.5, 2e-4))
    assert 1.0 < r["peak_ratio_local"] < 1.10
    assert 1.0 < r["peak_ratio"] < 1.10
    assert r["nrmse"] < 0.25
    assert r["nrmse_vs_lti"] < 0.05 < r["nrmse_lti_vs_numeric"]  # averaging dominates the error
    s = an.amplitude_scaling((0.25, 1.0))
    assert s[0]["nrmse"] < 0.02 and s[0]["nrmse"] < 0.2 * s[1]["nrmse"]
