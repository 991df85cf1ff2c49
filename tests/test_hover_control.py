"""Hover control of the free flier (flapopt.analysis.free_flight_control, problems/hover_control.py).

Rigid hawkmoth-ch4 wing, N = 12 trim (interpreted kernels), solved once per module. Tolerances:

* control derivatives (AD of the cycle averages) against central differences of the same cycle averages,
  h = 1e-5 rad: relative 1e-6 of each quantity's largest derivative (truncation ~h², round-off ~1e-11 / h);
* the mirror: symmetric inputs give lateral force, roll and yaw moments (and the lateral rows of B) ≤ 1e-12 of
  the largest derivative (round-off), asymmetric inputs no longitudinal ones;
* a closed-loop run is "stable" by ``response_metrics`` (tilt and rate errors of the last beat ≤ 5 % of their
  peaks); the open loop "diverges" (tilt > 60°) within the same number of beats.
"""

import json
import math
import subprocess
import sys
from pathlib import Path

import control
import numpy as np
import pytest
import scipy.linalg

from flapopt.analysis import free_flight_closed_loop as cl
from flapopt.analysis import free_flight_control as fc
from flapopt.analysis.free_flight_stability import averaged_model
from flapopt.design.free_hover import FreeHoverProblem, FreeHoverSpec
from flapopt.design.hover import HoverProblem, HoverSpec
from flapopt.errors import InputError
from flapopt.model.presets import preset

N = 12
ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def solved():
    ins = preset("hawkmoth-ch4")
    hp = HoverProblem(ins, HoverSpec(elastic=False), intervals=N, kernels="interpreted")
    ps = hp.solve()
    fh = FreeHoverProblem(ins, FreeHoverSpec(elastic=False, roll_mean_guess=0.4), intervals=N, kernels="interpreted")
    sol = fh.solve(fh.start(pinned=ps, pinned_problem=hp))
    assert sol.converged
    return fh, sol, fc.trim_from_solution(fh, sol, 64)


@pytest.fixture(scope="module")
def derivatives(solved):
    return fc.control_derivatives(solved[2])


@pytest.fixture(scope="module")
def beat(solved):
    bm = cl.BeatMap(solved[2], fc.DEVIATION_INPUTS, samples_per_beat=16)
    return bm, bm.linearisation()


def test_control_derivatives_match_central_differences(solved, derivatives):
    trim = solved[2]
    names = ("roll_amplitude_sym", "pitch_phase_asym", "deviation_amplitude_sym", "deviation_mean_asym",
             "deviation_quadrature_asym")
    h = 1e-5
    for name in names:
        j = derivatives["inputs"].index(name)
        u = np.zeros(len(fc.ALL_INPUTS))
        u[j] = h
        plus, minus = fc.cycle_averages(trim, fc.ALL_INPUTS, u), fc.cycle_averages(trim, fc.ALL_INPUTS, -u)
        for key, ad in (("force_body", derivatives["force"]), ("moment_body", derivatives["moment"]),
                        ("xi_dot", derivatives["B_extended"])):
            fd = (plus[key] - minus[key]) / (2 * h)
            assert np.allclose(ad[:, j], fd, rtol=1e-6, atol=1e-6 * np.abs(ad).max()), (name, key)
    # the phase of a (nearly) vanishing deviation acts through its quadrature: d/dphi = gamma0 d/dgamma_q, exactly
    g0 = trim.parameters[4]
    for kind in fc.KINDS:
        ph = derivatives["inputs"].index(f"deviation_phase_{kind}")
        qu = derivatives["inputs"].index(f"deviation_quadrature_{kind}")
        assert np.allclose(derivatives["B"][:, ph], g0 * derivatives["B"][:, qu], rtol=1e-10, atol=1e-14)


def test_the_mirror_symmetric_inputs_make_no_lateral_loads(solved, derivatives):
    F, M, B = derivatives["force"], derivatives["moment"], derivatives["B"]
    lateral_rows = [fc.BODY_STATES.index(s) for s in ("roll_angle_N", "v", "p", "r")]
    long_rows = [fc.BODY_STATES.index(s) for s in ("pitch_angle_N", "u", "w", "q")]
    for j, name in enumerate(derivatives["inputs"]):
        if name.endswith("_sym"):
            assert abs(F[1, j]) <= 1e-12 * np.abs(F).max()
            assert np.abs(M[[0, 2], j]).max() <= 1e-12 * np.abs(M).max()
            assert np.abs(B[lateral_rows, j]).max() <= 1e-12 * np.abs(B).max()
        else:
            assert np.abs(F[[0, 2], j]).max() <= 1e-12 * np.abs(F).max()
            assert np.abs(B[long_rows, j]).max() <= 1e-12 * np.abs(B).max()
    # and they are not all zero: the deviation changes the pitch moment (symmetric) and roll/yaw (asymmetric)
    j_s, j_a = derivatives["inputs"].index("deviation_amplitude_sym"), derivatives["inputs"].index(
        "deviation_amplitude_asym")
    assert abs(M[1, j_s]) > 1e-3 * np.abs(M).max() and np.abs(M[[0, 2], j_a]).max() > 1e-3 * np.abs(M).max()


def test_averaged_model_discretisation_and_measurement(solved, derivatives):
    fh, sol, trim = solved
    kin = fh.kinematics_of(sol)
    av = averaged_model(trim.model, kin, kin, trim.times, trim.states)  # the stability module's own A
    assert np.allclose(derivatives["A"], av["A"], rtol=1e-10, atol=1e-12 * np.abs(av["A"]).max())
    ss = derivatives["state_space"]
    assert ss.input_labels == list(fc.ALL_INPUTS) and ss.state_labels == list(fc.BODY_STATES)
    B = derivatives["B"][:, :3]
    Ad, B0, B1 = fc.blended_discretisation(derivatives["A"], B, trim.period)
    zoh = control.c2d(control.ss(derivatives["A"], B, np.eye(8), 0), trim.period)
    assert np.allclose(Ad, zoh.A, rtol=1e-10, atol=1e-12) and np.allclose(B0 + B1, zoh.B, rtol=1e-8, atol=1e-12)
    # part of a beat: against Gauss-Legendre quadrature of e^{A(h - tau)} B s(tau / T)
    sigma, T = 0.6, trim.period
    z, w = np.polynomial.legendre.leggauss(40)
    tau, w = 0.5 * sigma * T * (z + 1), 0.5 * sigma * T * w
    s = lambda x: x**3 * (10 - 15 * x + 6 * x * x)  # noqa: E731 - the seed's quintic transient (Fig. 4.8)
    quad = sum(wi * s(ti / T) * scipy.linalg.expm(derivatives["A"] * (sigma * T - ti)) @ B
               for ti, wi in zip(tau, w, strict=True))
    G0 = fc.blended_discretisation(derivatives["A"], B, T, sigma)[1]
    assert np.allclose(G0, quad, rtol=1e-9, atol=1e-12 * np.abs(quad).max())
    # the measurement's Jacobian against central differences of the nonlinear measurement
    x0, h = trim.x0, 1e-7
    fd = np.column_stack([(cl.measure(x0 + h * e, x0)[0] - cl.measure(x0 - h * e, x0)[0]) / (2 * h)
                          for e in np.eye(trim.model.nx)])
    assert np.allclose(cl.measurement_matrix(x0, trim.model.nx), fd, atol=1e-7)


def test_controllability_names_what_symmetric_inputs_cannot_reach(solved, derivatives):
    trim = solved[2]
    _, B12 = fc.select_inputs(derivatives, [n for n in fc.ALL_INPUTS if n.endswith("_sym")])
    c = fc.controllability(trim, derivatives["A_extended"], B12, fc.EXTENDED_STATES)
    assert not c["controllable"] and c["rank"] == 6  # x, z, pitch, u, w, q
    lost = [d for m in c["modes"] for d in m["uncontrollable_directions"]]
    assert {"neutral y position", "neutral heading"} <= set(lost)
    assert all(m["group"] in ("lateral", "neutral") for m in c["modes"] if not m["controllable"])
    B8, B12 = fc.select_inputs(derivatives, fc.DEVIATION_INPUTS)
    full = fc.controllability(trim, derivatives["A_extended"], B12, fc.EXTENDED_STATES)
    assert full["controllable"] and full["unstable_controllable"] and not full["uncontrollable"]
    with pytest.raises(InputError):
        fc.select_inputs(derivatives, ["deviation_amplitude_both"])


def test_delay_design_and_its_margins(solved, derivatives, beat):
    trim = solved[2]
    bm, lin = beat
    B8, _ = fc.select_inputs(derivatives, fc.DEVIATION_INPUTS)
    design = fc.design_lqr(trim, fc.averaged_discrete(trim, derivatives["A"], B8), 1)
    # the delayed closed loop at the design delay has the LQR's own multipliers (and zeros)
    mu = np.linalg.eigvals(fc.delayed_closed_loop(design, 1.0))
    assert fc.spectral_radius(fc.delayed_closed_loop(design, 1.0)) == pytest.approx(
        np.abs(design["closed_loop_multipliers"]).max(), rel=1e-9)
    assert np.sum(np.abs(mu) > 1e-9) >= len(design["closed_loop_multipliers"]) - 6
    margin = fc.delay_margin(design)
    assert margin["stable_at_design"] and margin["upper"] >= 1.0 and 1 in margin["integers"]
    # on the full model's own beat map, the design for one beat of delay is stable with that delay (Floquet)
    sampled = fc.design_lqr(trim, cl.sampled_discrete(bm, lin), 1)
    fl = cl.closed_loop_floquet(bm, sampled, lin)
    assert fl["stable"] and fl["neutral_max_deviation"] <= 1e-6 and fl["coupling"] <= 1e-4
    assert fl["max_abs"] == pytest.approx(np.abs(sampled["closed_loop_multipliers"]).max(), rel=1e-6)
    # reading the mean state of a beat instead of a phase-locked sample: the same loop, a wider delay margin
    avg = fc.design_lqr(trim, cl.sampled_discrete(bm, lin), 1, measurement="beat_average")
    fa = cl.closed_loop_floquet(bm, avg, lin)
    assert fa["stable"] and fa["max_abs"] == pytest.approx(np.abs(avg["closed_loop_multipliers"]).max(), rel=1e-6)
    assert fc.spectral_radius(fc.delayed_closed_loop(avg, 1.0)) == pytest.approx(fa["max_abs"], rel=1e-6)
    wide, narrow = fc.delay_margin(avg, max_delay=3.0), fc.delay_margin(sampled, max_delay=3.0)
    assert wide["lower"] < 1.0 < wide["upper"] and wide["upper"] - wide["lower"] > narrow["upper"] - narrow["lower"]


def test_closed_loop_damps_a_pitch_kick_that_the_open_loop_cannot(solved, beat):
    trim = solved[2]
    bm, lin = beat
    gain = fc.design_lqr(trim, cl.sampled_discrete(bm, lin), 1, measurement="beat_average")
    x = trim.x0.copy()
    x[11] += 0.01 * 2 * math.pi * trim.frequency_hz
    beats = 24
    closed = cl.response_metrics(cl.simulate(bm, x, beats, gain=gain), trim)
    opened = cl.response_metrics(cl.simulate(bm, x, beats), trim)
    assert closed["verdict"] == "stable" and closed["final_tilt_deg"] <= 0.05 * closed["peak_tilt_deg"]
    assert opened["verdict"] == "diverged" and opened["peak_tilt_deg"] > 5 * closed["peak_tilt_deg"]
    assert closed["actuators"]["deviation_amplitude_sym"]["peak_deg"] > 0
    assert closed["actuators"]["deviation_mean_asym"]["peak_deg"] <= 1e-6  # the mirror: no lateral action


def test_script_prints_json_only(tmp_path):
    out = tmp_path / "hc"
    res = subprocess.run([sys.executable, str(ROOT / "problems" / "hover_control.py"), "--intervals", "12",
                          "--beats", "2", "--no-figures", "--no-turn", "--json", "--out", str(out)],
                         capture_output=True, text=True, cwd=ROOT, timeout=600)
    assert res.returncode == 0, res.stderr[-2000:]
    data = json.loads(res.stdout)
    assert "[hover_control]" in res.stderr and "[hover_control]" not in res.stdout
    assert data["trim"]["converged"] and len(data["floquet"]["open_loop"]["multipliers"]) == 8
    assert all(len(p) == 2 for p in data["floquet"]["closed_loop"]["multipliers"])
    assert (out / "summary.json").exists() and (out / "trajectories.csv").exists()
    bad = subprocess.run([sys.executable, str(ROOT / "problems" / "hover_control.py"), "--beats", "0"],
                         capture_output=True, text=True, cwd=ROOT)
    assert bad.returncode == 2 and len(bad.stderr.strip().splitlines()) == 1
