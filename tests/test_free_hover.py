"""Free hover trim and its Floquet stability (flapopt.design.free_hover, flapopt.analysis.free_flight_stability).

Small grids (N = 12, rigid hawkmoth-ch4 wing, interpreted kernels: no C compilation) keep the file
under a minute on one core. Tolerances:

* heavy body (fuselage mass and inertia × 1e8, CoM at the pivot, the same weight): RMS power equal to
  the pinned-body optimum on the same grid to ≤ 1e-6 relative (observed 1.6e-9; 1.5e-7 at × 1e6 — the
  difference scales as 1 / mass ratio);
* the trim's orbit re-integrated by CVODES (rtol 1e-10) from the collocated x(t₀): every state group
  within ``TIME_DOMAIN_RTOL`` of its peak-to-peak amplitude (the collocation's own error at N = 12);
* neutral multipliers (position ×3, heading, quaternion norm) = 1 to 1e-6, their coupling to the rest
  ≤ 1e-4;
* lateral states of the symmetric trim ≤ 1e-12 over three wingbeats (round-off).
"""

import dataclasses
import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from flapopt.analysis.free_flight_stability import (
    averaged_model,
    classification,
    collocation_longitudinal,
    floquet_analysis,
    quaternion_basis,
    reduce_monodromy,
)
from flapopt.analysis.periodic import integrate
from flapopt.design.free_hover import FreeHoverProblem, FreeHoverSpec
from flapopt.design.hover import HoverProblem, HoverSpec
from flapopt.errors import InputError
from flapopt.model.body import body_of
from flapopt.model.presets import preset

N = 12
TIME_DOMAIN_RTOL = 2e-3
ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def pinned():
    ins = preset("hawkmoth-ch4")
    hp = HoverProblem(ins, HoverSpec(elastic=False), intervals=N, kernels="interpreted")
    sol = hp.solve()
    assert sol.converged
    return ins, hp, sol


@pytest.fixture(scope="module")
def trim(pinned):
    ins, hp, ps = pinned
    fh = FreeHoverProblem(ins, FreeHoverSpec(elastic=False, roll_mean_guess=0.4), intervals=N, kernels="interpreted")
    sol = fh.solve(fh.start(pinned=ps, pinned_problem=hp))
    return fh, sol


def test_heavy_body_reproduces_the_pinned_optimum(pinned):
    ins, hp, ps = pinned
    heavy = dataclasses.replace(body_of(ins).scaled(1e8), com_body=np.zeros(3))
    fh = FreeHoverProblem(ins, FreeHoverSpec(elastic=False), body=heavy, intervals=N, kernels="interpreted")
    sol = fh.solve(fh.start(pinned=ps, pinned_problem=hp))
    assert sol.converged
    p_pin, p_free = hp.power_rms_nlp(ps), fh.power_rms_nlp(sol)
    assert abs(p_free / p_pin - 1.0) <= 1e-6
    for k in ("roll_amplitude", "pitch_amplitude", "pitch_phase"):
        assert sol.variables[k] == pytest.approx(ps.variables[k], abs=1e-5)
    assert abs(sol.variables["roll_mean"]) <= 1e-8


def test_free_trim_converges_and_its_orbit_is_periodic_in_the_time_domain(trim):
    fh, sol = trim
    assert sol.converged and sol.max_constraint_violation <= 1e-8
    check = fh.recheck(sol, rtol=TIME_DOMAIN_RTOL)
    assert check["passed"], check
    # the body really moves: pitch oscillation of degrees, a forward mean stroke angle balances the CoM offset
    pitch = fh.body_pitch_deg(sol)
    assert pitch["max"] - pitch["min"] > 1.0
    assert sol.variables["roll_mean"] > 0.1
    # the collocation's position multipliers are 1, its quaternion-norm one e^{-2kT}
    col = collocation_longitudinal(fh, sol)
    assert np.allclose(col["position"], 1.0, atol=1e-9)
    assert col["quaternion_norm"].real == pytest.approx(col["quaternion_norm_expected"], rel=1e-4)


def test_floquet_multipliers_separate_the_neutral_directions_and_name_the_rest(trim):
    fh, sol = trim
    kin = fh.kinematics_of(sol)
    t0 = fh.nlp.grid_offset * sol.T / fh.nlp.N
    fa = floquet_analysis(fh.model_at(sol), kin, kin, fh.initial_state(sol), t0, sol.T)
    assert fa["neutral_identified"]
    assert set(fa["neutral"]) == {"position_x", "position_y", "position_z", "heading", "quaternion_norm"}
    assert fa["coupling"] <= 1e-4
    assert len(fa["floquet_multipliers"]) == 13
    groups = [m["group"] for m in fa["modes"]]
    assert groups.count("longitudinal") == 4 and groups.count("lateral") == 4  # symmetric trim: decoupled
    assert fa["classification"] == classification(fa["modes"])
    for m in fa["modes"]:
        if m["abs"] > 1 + 1e-6:
            assert m["time_to_double_s"] == pytest.approx(sol.T * np.log(2) / np.log(m["abs"]))
    # CVODES and collocation agree on the longitudinal multipliers (collocation error at N = 12)
    col = collocation_longitudinal(fh, sol)
    long = sorted((complex(*m["multiplier"]) for m in fa["modes"] if m["group"] == "longitudinal"), key=abs)
    assert np.allclose(sorted(np.abs(col["longitudinal"])), [abs(m) for m in long], rtol=1e-2, atol=1e-3)


def test_symmetric_trim_has_no_lateral_drift(trim):
    fh, sol = trim
    kin = fh.kinematics_of(sol)
    m = fh.model_at(sol)
    t0 = fh.nlp.grid_offset * sol.T / fh.nlp.N
    xs = integrate(m.rhs(kin, kin), fh.initial_state(sol), t0, t0 + sol.T * np.linspace(0.1, 3.0, 30))
    assert np.abs(xs[:, [1, 4, 6, 8, 10, 12]]).max() <= 1e-12  # y, q1, q3, v_y, ω_x, ω_z
    tt = np.linspace(0.0, sol.T, 50, endpoint=False)
    f_y = np.abs(np.asarray(sol.sample("lateral_force", tt)[1], float)).max()
    assert f_y <= 1e-12 * fh.weight


def test_averaged_model_against_finite_differences_of_the_cycle_average(trim):
    fh, sol = trim
    kin = fh.kinematics_of(sol)
    m = fh.model_at(sol)
    t0 = fh.nlp.grid_offset * sol.T / fh.nlp.N
    tt = t0 + np.linspace(0.0, sol.T, 64, endpoint=False)
    xs = fh.state_at(sol, tt)
    av = averaged_model(m, kin, kin, tt, xs)
    assert av["state_space"].nstates == 8
    assert np.allclose(np.sort_complex(np.linalg.eigvals(av["state_space"].A)), np.sort_complex(av["eigenvalues"]))
    # the (v, ω) block, where the coordinates are the state's own: central differences of the cycle average
    rhs = m.rhs(kin, kin)
    idx = [7, 8, 9, 10, 11, 12]
    for j, k in enumerate(idx):
        h = 1e-6 * (1.0 if k < 10 else 10.0)
        plus, minus = xs.copy(), xs.copy()
        plus[:, k] += h
        minus[:, k] -= h
        fp = np.mean([np.asarray(rhs(t, x), float).ravel()[idx] for t, x in zip(tt, plus, strict=True)], axis=0)
        fm = np.mean([np.asarray(rhs(t, x), float).ravel()[idx] for t, x in zip(tt, minus, strict=True)], axis=0)
        fd = (fp - fm) / (2 * h)
        assert np.allclose(av["A"][2:, 2 + j], fd, rtol=1e-5, atol=1e-6 * np.abs(av["A"][2:, 2:]).max())
    # symmetric trim: the averaged model decouples too
    groups = [md["group"] for md in av["modes"]]
    assert groups.count("longitudinal") == 4 and groups.count("lateral") == 4


def test_reduction_helpers_and_bad_inputs(pinned):
    q = np.array([0.9, 0.1, 0.3, -0.2])
    q /= np.linalg.norm(q)
    B = quaternion_basis(q)
    assert np.linalg.matrix_rank(B) == 4 and np.allclose(B[:, 3], q)
    assert np.allclose(B[:, :3].T @ q, 0.0, atol=1e-15)  # rotations are tangent to |q| = 1
    red = reduce_monodromy(np.eye(13), np.r_[0, 0, 0, q, np.zeros(6)], 0)
    assert all(abs(v - 1) <= 1e-14 for v in red["neutral_multipliers"].values()) and red["coupling"] <= 1e-15
    with pytest.raises(InputError, match="monodromy"):
        reduce_monodromy(np.eye(12), np.r_[0, 0, 0, q, np.zeros(6)], 0)
    ins, _, _ = pinned
    with pytest.raises(InputError, match="FreeHoverSpec"):
        FreeHoverProblem(ins, HoverSpec(elastic=False), intervals=4)
    with pytest.raises(InputError, match="weight"):
        FreeHoverProblem(ins, FreeHoverSpec(elastic=False), weight=-1.0, intervals=4)


def test_script_json_runs(tmp_path):
    cmd = [sys.executable, str(ROOT / "problems" / "free_flight.py"), "--preset", "hawkmoth-ch4", "--intervals",
           str(N), "--out", str(tmp_path / "ff"), "--json"]
    r = subprocess.run(cmd, capture_output=True, text=True, timeout=300, cwd=ROOT)
    assert r.returncode == 0, r.stderr
    s = json.loads(r.stdout)
    assert s["classification"].startswith("orbit found")
    assert all(len(m) == 2 for m in s["floquet"]["floquet_multipliers"])
    assert {"mass_kg", "inertia_body_kg_m2", "com_body_m", "hinge_right_body_m"} <= set(s["body"])
    assert s["pinned_optimum"]["power_rms_W"] > 0 and s["trim"]["power_rms_W"] > 0
    assert json.loads((tmp_path / "ff" / "summary.json").read_text())["classification"] == s["classification"]
    # the orbit file: provenance header, body states and both wings' angles; it closes over the period
    from flapopt.plotting.hover import read_trajectories

    cols, record = read_trajectories(tmp_path / "ff" / "trajectories.csv")
    assert record["command"] and record["flapopt"]
    assert {"position_inertial_z_m", "quaternion_0", "pitch_rad", "omega_body_y_rad_s", "right_roll_rad",
            "left_deviation_rad"} <= set(cols)
    q = np.stack([cols[f"quaternion_{i}"] for i in range(4)], axis=1)
    # the collocated quaternion, sampled between the nodes of N = 12: |q| = 1 to the interpolation error
    assert np.max(np.abs(np.linalg.norm(q, axis=1) - 1.0)) < 1e-4
    assert np.max(np.abs(cols["omega_body_x_rad_s"])) < 1e-9  # symmetric trim: no roll rate
    for name in ("orbit.png", "floquet_multipliers.png"):
        assert (tmp_path / "ff" / name).stat().st_size > 1000
    bad = subprocess.run([*cmd[:2], "--intervals", "0"], capture_output=True, text=True, timeout=60, cwd=ROOT)
    assert bad.returncode == 2 and len(bad.stderr.strip().splitlines()) == 1
