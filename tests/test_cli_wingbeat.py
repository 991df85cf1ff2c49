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


def test_the_fruit_fly_gets_its_own_mode_shape(capsys):
    """Regression: the fruit fly used to get the hawkmoth's Table 5.1 a_1 (P_RMS 79 W against 7.6 µW rigid).

    Now ``--natural-frequency-hz`` on a preset without modal data uses the FE modes of the preset's own
    definition file: the same numbers as an independent evaluation with those modes, and an RMS power of the
    order of the rigid wing's (µW), never the hawkmoth's watts.
    """
    import math

    from flapopt.analysis.wingbeat import evaluate_wingbeat
    from flapopt.fem.wing_modes import wing_modes
    from flapopt.model.kinematics import Kinematics
    from flapopt.model.presets import preset, preset_definition

    assert main(["wingbeat", "--preset", "fruitfly", "--natural-frequency-hz", "200", "--json", "--n-times", "200"]) \
        == 0
    out = json.loads(capsys.readouterr().out)
    assert not out["rigid"] and out["natural_frequency_hz"] == [pytest.approx(200.0)]
    assert 1e-6 < out["power_rms_W"] < 1e-4 and 0.2 < out["power_rms_W"] / out["power_rms_rigid_W"] < 5.0
    # the mode shape is the fruit fly's: FE of flapopt/data/wings/fruitfly.toml, stiffness-scaled to 200 Hz
    res = wing_modes(preset_definition("fruitfly"), n_modes=1)
    modes = res.to_modal_data(natural_frequency=[2 * math.pi * 200.0])
    ins = preset("fruitfly")
    assert abs(modes.a[0, 1]) < 1e-2 * abs(preset("hawkmoth-ch5").wing.modes.a[0, 1])  # 2 mm vs 52 mm wings
    kin = Kinematics.harmonic(roll_amplitude=math.radians(60), pitch_amplitude=math.radians(45),
                              pitch_phase=math.pi / 2, frequency=ins.frequency)
    ref = evaluate_wingbeat(ins.wing.with_modes(modes), kin, ins.coefficients, body_mass=ins.body_mass,
                            n_times=200).summary
    assert out["power_rms_W"] == pytest.approx(ref["power_rms_W"], rel=1e-9)
    assert out["floquet_max_abs"] == pytest.approx(ref["floquet_max_abs"], rel=1e-9)
    # the problem it fixes: the hawkmoth's a_1 on the fruit fly's wing gives a power of another order
    hawk = ins.wing.with_modes(preset("hawkmoth-ch5").wing.modes.with_natural_frequency(2 * math.pi * 200.0))
    borrowed = evaluate_wingbeat(hawk, kin, ins.coefficients, body_mass=ins.body_mass, n_times=200).summary
    assert borrowed["power_rms_W"] > 100 * out["power_rms_W"]


@pytest.mark.parametrize("preset", ["bumblebee", "hawkmoth-ch4"])
def test_every_preset_has_elastic_runs_with_its_own_modes(preset, capsys):
    assert main(["wingbeat", "--preset", preset, "--natural-frequency-hz", "300", "--modes", "2", "--json",
                 "--n-times", "64"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["natural_frequency_hz"][0] == pytest.approx(300.0) and len(out["natural_frequency_hz"]) == 2
    assert out["natural_frequency_hz"][1] > 300.0


def test_wing_file_runs_with_its_own_modes(capsys):
    """``--wing FILE``: the file's flier and its own FE modes, the same as wing_insect + evaluate_wingbeat."""
    from flapopt.analysis.wingbeat import evaluate_wingbeat
    from flapopt.fem.wing_modes import wing_insect

    path = "flapopt/data/wings/hawkmoth-ch5.toml"
    assert main(["wingbeat", "--wing", path, "--natural-frequency-hz", "84.6", "--json", "--n-times", "200"]) == 0
    out = json.loads(capsys.readouterr().out)
    ins = wing_insect(path, natural_frequency_hz=84.6)
    ref = evaluate_wingbeat(ins.wing, ins.kinematics, ins.coefficients, body_mass=ins.body_mass, n_times=200).summary
    assert out["wing"] == "hawkmoth-ch5" and out["preset"] is None and out["wing_file"] == path
    assert out["power_rms_W"] == pytest.approx(ref["power_rms_W"], rel=1e-12)
    assert out["natural_frequency_hz"] == [pytest.approx(84.6)]
    assert main(["wingbeat", "--wing", path, "--rigid", "--json", "--n-times", "200"]) == 0
    rigid = json.loads(capsys.readouterr().out)
    assert rigid["rigid"] and rigid["power_rms_W"] == pytest.approx(ref["power_rms_rigid_W"], rel=1e-12)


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
