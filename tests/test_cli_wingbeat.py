"""``flapopt wingbeat`` interface."""

import json
import subprocess
import sys

import pytest

from flapopt.cli import main

KEYS = ["lift_to_weight", "mean_force_inertial_N", "mean_moment_inertial_Nm", "power_rms_W",
        "power_rms_rigid_W", "compliance_ratio", "peak_power_per_mass_W_per_kg", "mean_aero_power_W"]


def test_wingbeat_json_rigid(capsys):
    assert main(["wingbeat", "--json", "--n-times", "200"]) == 0
    out = json.loads(capsys.readouterr().out)
    for k in KEYS:
        assert k in out
    assert out["rigid"] and out["compliance_ratio"] == 1.0
    assert len(out["mean_force_inertial_N"]) == 3
    assert out["mean_aero_power_W"] < 0


def test_wingbeat_json_elastic(capsys):
    assert main(["wingbeat", "--preset", "hawkmoth-ch5", "--natural-frequency-hz", "90", "--json",
                 "--n-times", "200"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert "floquet_max_abs" in out and out["floquet_max_abs"] < 1.0
    assert out["natural_frequency_hz"] == [pytest.approx(90.0)]


@pytest.mark.parametrize("args,msg", [
    (["--frequency-hz", "-1"], "--frequency-hz"),
    (["--roll-amplitude-deg", "nan"], "finite"),
    (["--preset", "dragonfly"], "--preset"),
    (["--rigid", "--natural-frequency-hz", "80"], "not allowed"),
    (["--natural-frequency-hz", "0"], "> 0"),
])
def test_wingbeat_bad_arguments_exit_2(args, msg):
    p = subprocess.run([sys.executable, "-m", "flapopt.cli", "wingbeat", *args], capture_output=True, text=True)
    assert p.returncode == 2
    lines = p.stderr.strip().splitlines()
    assert len(lines) == 1 and msg in lines[0]


def test_table_5_2_optimum_is_within_the_bounds(capsys):
    """The seed's own hover optimum (Table 5.2) passes every bound and gives a finite, stable wingbeat."""
    argv = ["wingbeat", "--preset", "hawkmoth-ch5", "--roll-amplitude-deg", "59.5", "--pitch-amplitude-deg", "68.7",
            "--pitch-phase-rad", "1.58", "--deviation-amplitude-deg", "-0.47", "--deviation-phase-rad", "6.2",
            "--natural-frequency-hz", "84.6", "--damping-ratio", "0.01", "--json", "--n-times", "200"]
    assert main(argv) == 0
    cap = capsys.readouterr()
    assert cap.err == ""
    out = json.loads(cap.out)
    assert out["natural_frequency_hz"] == [pytest.approx(84.6)]
    assert out["floquet_stable"]
    # the seed's headline: the elastic wing needs less RMS power than the rigid one (Λ > 1, §5.3)
    assert out["compliance_ratio"] > 1.0


@pytest.mark.parametrize("ratio", [0.01, 100.0])
def test_natural_frequency_ratio_bounds_are_inclusive_and_solvable(ratio, capsys):
    """The extreme allowed Φ = f_n / f, undamped (the integrator's hardest case), still solves."""
    fn = ratio * 25.0
    assert main(["wingbeat", "--preset", "hawkmoth-ch5", "--natural-frequency-hz", repr(fn), "--damping-ratio", "0",
                 "--json", "--n-times", "32"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["natural_frequency_hz"] == [pytest.approx(fn)]


@pytest.mark.parametrize("preset", ["fruitfly", "bumblebee", "hawkmoth-ch4"])
def test_a_wing_never_borrows_another_insects_mode_shape(preset, capsys):
    """Regression: the fruit fly used to get the hawkmoth's Table 5.1 a_1 (P_RMS 79 W against 7.6 µW rigid)."""
    assert main(["wingbeat", "--preset", preset, "--natural-frequency-hz", "200", "--n-times", "32"]) == 2
    cap = capsys.readouterr()
    assert cap.out == ""
    line, = cap.err.strip().splitlines()
    assert f"preset {preset!r} has no modal data" in line and "hawkmoth-ch5" in line


def test_the_preset_damping_is_kept_unless_given(capsys):
    from flapopt.model.presets import preset

    assert main(["wingbeat", "--preset", "hawkmoth-ch5", "--json", "--n-times", "32"]) == 0
    default = json.loads(capsys.readouterr().out)
    zeta = float(preset("hawkmoth-ch5").wing.modes.damping_ratio[0])
    assert main(["wingbeat", "--preset", "hawkmoth-ch5", "--damping-ratio", repr(zeta), "--json",
                 "--n-times", "32"]) == 0
    explicit = json.loads(capsys.readouterr().out)
    assert default["power_rms_W"] == explicit["power_rms_W"]
    assert main(["wingbeat", "--preset", "hawkmoth-ch5", "--damping-ratio", "0.5", "--json", "--n-times", "32"]) == 0
    heavier = json.loads(capsys.readouterr().out)
    assert heavier["power_rms_W"] != default["power_rms_W"]


def test_a_non_finite_result_is_a_runtime_fault_not_nan_json(monkeypatch, capsys):
    """Whatever goes wrong numerically, the JSON never carries NaN: exit 1 and one line naming the field."""
    import flapopt.analysis.wingbeat as wbmod

    real = wbmod.evaluate_wingbeat

    def poisoned(*args, **kwargs):
        wb = real(*args, **kwargs)
        wb.summary["power_rms_W"] = float("nan")
        return wb

    monkeypatch.setattr(wbmod, "evaluate_wingbeat", poisoned)
    assert main(["wingbeat", "--json", "--n-times", "32"]) == 1
    cap = capsys.readouterr()
    assert cap.out == ""
    line, = cap.err.strip().splitlines()
    assert "power_rms_W" in line and "not finite" in line


def test_an_integrator_failure_is_one_line_exit_1(monkeypatch, capsys):
    import flapopt.analysis.wingbeat as wbmod

    def fails(*args, **kwargs):
        raise RuntimeError("Error in Function::call for 'G'\n.../cvodes_interface.cpp:403: CVode returned "
                           "\"CV_TOO_MUCH_WORK\"")

    monkeypatch.setattr(wbmod, "evaluate_wingbeat", fails)
    assert main(["wingbeat", "--preset", "hawkmoth-ch5", "--n-times", "32"]) == 1
    line, = capsys.readouterr().err.strip().splitlines()
    assert "integration" in line and "CV_TOO_MUCH_WORK" in line


def test_a_parametric_resonance_names_the_options_to_change(monkeypatch, capsys):
    import flapopt.analysis.wingbeat as wbmod
    from flapopt.errors import InputError

    def resonant(*args, **kwargs):
        raise InputError("the wing is at a parametric resonance (a Floquet multiplier equals 1)")

    monkeypatch.setattr(wbmod, "evaluate_wingbeat", resonant)
    assert main(["wingbeat", "--preset", "hawkmoth-ch5", "--n-times", "32"]) == 2
    line, = capsys.readouterr().err.strip().splitlines()
    assert "--natural-frequency-hz" in line and "parametric resonance" in line
