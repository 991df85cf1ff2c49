"""``flapopt hover --wing FILE``: the seed's Table 5.2 optimisation for any wing definition."""

from __future__ import annotations

import json
import math
import pathlib
import re
import subprocess
import sys

import pytest

from flapopt.cli import main

ROOT = pathlib.Path(__file__).resolve().parents[1]
HAWKMOTH = ROOT / "flapopt" / "data" / "wings" / "hawkmoth-ch5.toml"
HOVER_POWER_KEYS = {
    "status", "success", "stable", "objective", "power_rms_W", "power_rms_rigid_W", "compliance_ratio",
    "peak_power_per_mass_W_per_kg", "mean_positive_power_W", "lift_to_weight", "lift_constraint_residual",
    "floquet_max_abs", "floquet_max_abs_collocation", "power_rms_nlp_W", "active_bounds", "warnings", "reasons",
    "roll_amplitude_deg", "pitch_amplitude_deg", "pitch_phase_rad", "deviation_amplitude_deg", "deviation_phase_rad",
    "natural_frequency_hz", "starts", "starts_converged", "starts_at_best", "distinct_optima",
    "solve_time_median_s", "iterations_median", "build_time_s", "search_wall_time_s", "rigid_optimum",
    "compliance_ratio_vs_rigid_optimum", "intervals", "degree", "objective_kind",
}
"""The summary keys of ``problems/hover_power.py --json --no-plots`` (checked against its source below)."""


def test_the_key_list_is_the_hover_scripts():
    """Every key above is written by problems/hover_power.py or by the library it calls (summarise, search_report)."""
    text = "".join((ROOT / f).read_text() for f in ("problems/hover_power.py", "flapopt/design/hover.py",
                                                   "flapopt/design/hover_search.py"))
    written = set(re.findall(r'"([a-z_A-Z0-9]+)"\s*:', text))
    assert HOVER_POWER_KEYS <= written, HOVER_POWER_KEYS - written


def test_hover_wing_file_reproduces_the_table_5_2_problem(tmp_path, capsys):
    """The Table 5.1 wing file (its own FE mode): the hover optimum of HoverProblem on wing_insect(file)."""
    from flapopt.design.hover import HoverProblem
    from flapopt.fem.wing_modes import wing_insect

    out = tmp_path / "hover"
    assert main(["hover", "--wing", str(HAWKMOTH), "--starts", "3", "--intervals", "20", "--json",
                 "--out", str(out)]) == 0
    s = json.loads(capsys.readouterr().out)
    assert HOVER_POWER_KEYS <= set(s) and s["success"]
    assert json.loads((out / "summary.json").read_text())["power_rms_W"] == s["power_rms_W"]
    assert (out / "solution.json").is_file()
    hp = HoverProblem(insect=wing_insect(HAWKMOTH), intervals=20)
    ref = hp.solve(hp.start(natural_frequency=2 * math.pi * s["natural_frequency_hz"],
                            roll_amplitude=math.radians(s["roll_amplitude_deg"]),
                            pitch_amplitude=math.radians(s["pitch_amplitude_deg"]), pitch_phase=s["pitch_phase_rad"]))
    assert s["power_rms_nlp_W"] == pytest.approx(hp.power_rms_nlp(ref), rel=1e-7)
    # the seed's optimum: ω₁ just above the 3ω resonance, ω/ω₁ ≈ 0.3, Λ > 1
    assert 0.25 < 25.0 / s["natural_frequency_hz"] < 0.35 and s["compliance_ratio"] > 1.0
    assert s["wing"] == "hawkmoth-ch5" and s["natural_frequency_bounds_hz"] == [1.0, 500.0]


def test_hover_figures_are_optional(tmp_path, capsys):
    out = tmp_path / "fig"
    assert main(["hover", "--wing", str(ROOT / "flapopt" / "data" / "wings" / "fruitfly.toml"), "--starts", "2",
                 "--intervals", "16", "--figures", "--out", str(out)]) == 0
    text = capsys.readouterr().out
    assert "power_rms_W" in text and "wrote" in text
    for name in ("trajectories.csv", "fig5_4_inertial_power.png", "fig5_5_power.png",
                 "fig5_6_natural_frequency_sweep.png"):
        assert (out / name).stat().st_size > 100, name


def _wing(tmp_path, text):
    p = tmp_path / "w.toml"
    p.write_text(text)
    return str(p)


@pytest.mark.parametrize("args, needle", [
    (lambda d: ["--wing", str(d / "missing.toml")], "--wing"),
    (lambda d: ["--wing", str(d)], "--wing"),
    (lambda d: ["--wing", _wing(d, "[wing]\nname = 'x'\n")], "--wing"),
    (lambda d: ["--wing", _wing(d, HAWKMOTH.read_text().replace("span_mm = 51.9", "span_mm = 0.0519"))],
     "span_mm"),
    (lambda d: ["--wing", str(HAWKMOTH), "--starts", "0"], "--starts"),
    (lambda d: ["--wing", str(HAWKMOTH), "--intervals", "1"], "--intervals"),
    (lambda d: ["--wing", str(HAWKMOTH), "--degree", "12"], "--degree"),
    (lambda d: ["--wing", str(HAWKMOTH), "--modes", "0"], "--modes"),
    (lambda d: ["--wing", str(HAWKMOTH), "--mesh-size-mm", "-1"], "--mesh-size-mm"),
    (lambda d: ["--wing", str(HAWKMOTH), "--natural-frequency-bounds-hz", "100", "10"], "--natural-frequency-bounds"),
    (lambda d: ["--wing", str(HAWKMOTH), "--as-built", "--natural-frequency-bounds-hz", "10", "100"], "--as-built"),
    (lambda d: ["--wing", str(HAWKMOTH), "--objective", "energy"], "--objective"),
    (lambda d: ["--wing", str(HAWKMOTH), "--out", str(_file(d) / "sub")], "--out"),
    (lambda d: ["--wing", str(HAWKMOTH), "--mesh-size-mm", "100"], "mesh"),
    (lambda d: [], "--wing"),
])
def test_bad_input_is_one_line_exit_2(args, needle, tmp_path):
    d = tmp_path / "inputs"
    d.mkdir()
    argv = args(d)
    before = sorted(p.name for p in tmp_path.rglob("*"))
    p = subprocess.run([sys.executable, "-m", "flapopt.cli", "hover", *argv], capture_output=True, text=True,
                       cwd=tmp_path, timeout=120)
    assert p.returncode == 2, p.stderr
    lines = p.stderr.strip().splitlines()
    assert len(lines) == 1 and needle in lines[0] and "Traceback" not in p.stderr
    assert p.stdout == ""
    assert sorted(x.name for x in tmp_path.rglob("*")) == before  # nothing written


def _file(d):
    f = d / "file"
    f.write_text("x")
    return f


def test_the_cli_objectives_are_the_design_layers():
    # kept literal in flapopt.cli.hover (no CasADi import for --help): the same tuple as the problem's
    from flapopt.cli import hover as cli_hover
    from flapopt.design.hover import OBJECTIVES

    assert cli_hover.OBJECTIVES == tuple(OBJECTIVES)
