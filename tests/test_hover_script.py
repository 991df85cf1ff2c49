"""``problems/hover_power.py --json`` and the alternative objectives."""

import json
import math
import pathlib
import subprocess
import sys

import numpy as np
import pytest

from flapopt.design.hover import HoverProblem, HoverSpec, summarise
from flapopt.design.hover_sweeps import pareto_bound, sweep_natural_frequency, sweep_parameter
from flapopt.errors import InputError

ROOT = pathlib.Path(__file__).resolve().parents[1]
KEYS = ["status", "roll_amplitude_deg", "pitch_amplitude_deg", "pitch_phase_rad", "deviation_amplitude_deg",
        "deviation_phase_rad", "natural_frequency_hz", "power_rms_W", "power_rms_rigid_W", "compliance_ratio",
        "peak_power_per_mass_W_per_kg", "lift_to_weight", "floquet_max_abs", "starts", "starts_converged",
        "starts_at_best", "solve_time_median_s", "build_time_s", "iterations_median", "success", "stable",
        "active_bounds", "warnings"]


def test_hover_script_json(tmp_path):
    p = subprocess.run([sys.executable, str(ROOT / "problems" / "hover_power.py"), "--json", "--starts", "3",
                        "--no-plots", "--out", str(tmp_path)], capture_output=True, text=True, timeout=600)
    assert p.returncode == 0, p.stderr
    out = json.loads(p.stdout)
    for k in KEYS:
        assert k in out, k
    assert out["status"] == "Solve_Succeeded" and out["success"] and out["starts"] == 3
    assert out["lift_to_weight"] == pytest.approx(1.0, abs=1e-4)
    assert json.loads((tmp_path / "summary.json").read_text())["power_rms_W"] == out["power_rms_W"]


def test_hover_script_rejects_bad_options():
    p = subprocess.run([sys.executable, str(ROOT / "problems" / "hover_power.py"), "--intervals", "1"],
                       capture_output=True, text=True, timeout=120)
    assert p.returncode == 2 and "--intervals" in p.stderr


@pytest.fixture(scope="module")
def rms_optimum():
    hp = HoverProblem()
    w0 = hp.start(roll_amplitude=math.radians(59), pitch_amplitude=math.radians(68), pitch_phase=1.6,
                  natural_frequency=2 * math.pi * 83)
    return hp, hp.solve(w0)


@pytest.mark.parametrize("objective", ["peak", "mean_positive"])
def test_alternative_objectives_improve_their_own_measure(rms_optimum, objective):
    hp, r = rms_optimum
    alt = HoverProblem(spec=HoverSpec(objective=objective))
    res = alt.solve(r)  # the rms optimum, sampled by name onto the other problem's variables
    assert res.success
    # evaluate both optima with the same measure, re-evaluated in the time domain
    s_alt, s_rms = summarise(alt, res), summarise(hp, r)
    if objective == "peak":
        assert s_alt["peak_power_per_mass_W_per_kg"] <= s_rms["peak_power_per_mass_W_per_kg"] * (1 + 1e-3)
    else:
        assert s_alt["mean_positive_power_W"] <= s_rms["mean_positive_power_W"] * (1 + 1e-3)
    assert np.isfinite(s_alt["power_rms_W"]) and s_alt["power_rms_W"] >= s_rms["power_rms_W"] * (1 - 1e-3)


def test_epsilon_constraint_front_and_frequency_sweep(rms_optimum):
    hp, r = rms_optimum
    front = pareto_bound(hp, r, "pitch_amplitude", np.radians([50.0, 60.0, 66.0]))
    ok = [x for x in front if x["success"]]
    assert len(ok) == 3
    # tightening the pitch bound costs power, and the bound is active (and reported so)
    powers = [x["power_rms_W"] for x in sorted(ok, key=lambda x: x["epsilon"])]
    assert powers[0] > powers[1] > powers[2]
    for x in ok:
        assert abs(x["value"]) == pytest.approx(x["epsilon"], rel=1e-6)
        assert any(a.startswith("pitch_amplitude") for a in x["active_bounds"])
    rows = sweep_parameter(hp, r, "frequency_hz", [25.0, 26.0])
    at_base = [x for x in rows if x["frequency_hz"] == 25.0][0]
    assert at_base["objective"] == pytest.approx(r.objective, rel=1e-8)
    with pytest.raises(InputError, match="name must be one of"):
        sweep_parameter(hp, r, "span", [1.0])


def test_the_split_natural_frequency_sweep_is_one_continuation(rms_optimum):
    """The re-optimised ω₁ sweep runs its two directions in two processes: the same rows as one
    continuation (flapopt.ocp.sweep) through the whole grid, for any number of workers."""
    from flapopt.ocp import sweep

    hp, r = rms_optimum
    grid = np.geomspace(60.0, 120.0, 7)
    one = sweep(hp.nlp, "natural_frequency", 2 * math.pi * grid, start=r, how="fix", parameters=r.parameters,
                ok=lambda x: x.converged)
    for workers in (1, 2):
        rows = sweep_natural_frequency(hp, r, grid, workers=workers)
        assert [x["natural_frequency_hz"] for x in rows] == pytest.approx(grid, rel=1e-12)
        assert [x["objective"] for x in rows] == pytest.approx([s.objective for s in one], rel=1e-10)
        assert [x["iterations"] for x in rows] == [s.iterations for s in one]


def test_free_periodic_kinematics_beat_the_harmonic_optimum(rms_optimum):
    """The harmonic optimum is feasible for the free family (within its rate/acceleration/jerk
    bounds), so the free optimum is no worse; and RMS power can never be below |mean power|."""
    hp, r = rms_optimum
    hf = HoverProblem(spec=HoverSpec(family="free"), intervals=20, ipopt_options={"ipopt.max_iter": 500})
    P = r.variables
    w0 = hf.start(roll_amplitude=P["roll_amplitude"], pitch_amplitude=P["pitch_amplitude"],
                  pitch_phase=P["pitch_phase"], natural_frequency=P["natural_frequency"])
    res = hf.solve(w0)
    assert res.success and res.max_constraint_violation < 1e-8
    assert res.objective < r.objective
    power = hf.ocp.outputs["power"][0]
    mean_square, mean = res.integral(power**2) / res.T, res.integral(power) / res.T
    assert mean_square >= mean**2 * (1 - 1e-9)
    # the angle chain is driven by the jerk: its multipliers are exactly 1 and stability is the modes'
    assert res.stable and res.floquet_max_abs < 1.0
