"""One command line: --version, defaults in every --help, no docstring markup, one figures flag.

Checked on the parsers themselves (in process, no solve): every ``flapopt`` command and subcommand
and every script of ``problems/`` (their ``--help``, through ``main(["--help"])``).
"""

from __future__ import annotations

import argparse
import contextlib
import importlib.util
import io
import json
import pathlib
import re
import subprocess
import sys

import pytest

from flapopt.cli import build_parser

ROOT = pathlib.Path(__file__).resolve().parents[1]
SCRIPTS = sorted(p.name for p in (ROOT / "problems").glob("*.py"))

FIGURES_BY_PATH = {
    "modes": "--plot FILE.png draws the modes only when a path is given",
    "wing show": "--figure PATH.png draws the modes only when a path is given",
    "results": "--plot KIND --out FILE.png: a plot only when asked, of the chosen kind",
    "stage design": "--report FILE.html: an HTML report only when a path is given",
}
"""Commands that make a figure only when given its path: nothing to switch off (no --no-figures)."""

MAKES_FIGURES = {"hover", "reproduce", *(s for s in SCRIPTS if re.search(
    r"savefig|save_figure|flapopt\.plotting", (ROOT / "problems" / s).read_text()))}
"""Commands and scripts that write figures unless told not to (a script that saves one): each takes --no-figures."""


def _parsers() -> dict[str, argparse.ArgumentParser]:
    """Every flapopt (sub)command's parser by its name ("hover", "stage design", ...)."""
    found = {}

    def walk(parser, name):
        found[name] = parser
        for action in parser._actions:
            if isinstance(action, argparse._SubParsersAction):
                for sub, p in action.choices.items():
                    walk(p, f"{name} {sub}".strip())

    walk(build_parser(), "")
    return found


def _script_help(name: str) -> str:
    spec = importlib.util.spec_from_file_location(f"_consistency_{name[:-3]}", ROOT / "problems" / name)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    buf = io.StringIO()
    with contextlib.redirect_stdout(buf), pytest.raises(SystemExit) as exc:
        (getattr(mod, "parse_args", None) or mod.main)(["--help"])
    assert exc.value.code == 0
    return buf.getvalue()


PARSERS = _parsers()


HELPS = {name or "flapopt": p.format_help() for name, p in PARSERS.items()}


@pytest.fixture(scope="module")
def script_helps():
    return {name: _script_help(name) for name in SCRIPTS}


def test_version_names_flapopt_casadi_and_ipopt():
    p = subprocess.run([sys.executable, "-m", "flapopt.cli", "--version"], capture_output=True, text=True,
                       timeout=60, cwd=ROOT)
    assert p.returncode == 0 and p.stderr == ""
    first, second = p.stdout.splitlines()[:2]
    from flapopt.provenance import versions

    v = versions()
    assert first.startswith(f"flapopt {v['flapopt']}")
    assert f"casadi {v['casadi']}" in second and re.search(r"ipopt \d+\.\d+\.\d+", second)


def test_no_docstring_markup_in_any_help(script_helps):
    for name, text in {**HELPS, **script_helps}.items():
        for mark in ("``", ":func:", ":class:", ":mod:", ":data:", ":meth:"):
            assert mark not in text, f"{name} --help shows {mark!r}"


def _defaults_missing(parser: argparse.ArgumentParser) -> list[str]:
    """Options with a default worth saying whose help does not show it."""
    text = parser.format_help().split("options:", 1)[-1]
    missing = []
    for a in parser._actions:
        if not a.option_strings or a.help == argparse.SUPPRESS or isinstance(a, argparse._HelpAction):
            continue
        if a.default is None or a.default is False or a.default is argparse.SUPPRESS:
            continue
        block = re.search(rf"^  (?:-\w, )?{re.escape(a.option_strings[-1])}\b.*?(?=^  -|\Z)", text, re.M | re.S)
        if block is None or "default" not in block.group(0):
            missing.append(a.option_strings[-1])
    return missing


@pytest.mark.parametrize("name", [n for n in PARSERS if n])
def test_every_command_help_shows_its_defaults(name):
    assert _defaults_missing(PARSERS[name]) == [], name
    if name == "hover":
        assert "(default: 20)" in HELPS["hover"] and "(default: 40)" in HELPS["hover"]


def test_every_script_help_shows_its_defaults(script_helps):
    for name, text in script_helps.items():
        if "--out" in text:
            assert re.search(r"--out OUT\s+output directory \(default: results/", " ".join(text.split())), name
    assert "(default: 20)" in script_helps["hover_power.py"]


def test_one_figures_flag_everywhere(script_helps):
    helps = {**HELPS, **script_helps}
    for name in MAKES_FIGURES:
        assert "--no-figures" in helps[name], f"{name} writes figures but has no --no-figures"
    for name, text in helps.items():
        for old in ("--no-plots", "--figures "):
            assert old not in text, f"{name} --help still shows {old.strip()}"
        if name not in MAKES_FIGURES and name not in FIGURES_BY_PATH:
            assert "--no-figures" not in text
    assert set(FIGURES_BY_PATH) <= set(helps)


def test_old_figure_spellings_are_hidden_aliases():
    from flapopt.cli import build_parser

    p = build_parser()
    assert p.parse_args(["hover", "--wing", "w.toml"]).no_figures is False  # figures by default
    assert p.parse_args(["hover", "--wing", "w.toml", "--no-figures"]).no_figures is True
    assert p.parse_args(["hover", "--wing", "w.toml", "--figures"]).no_figures is False  # the old opt-in
    assert p.parse_args(["reproduce", "--no-plots"]).no_figures is True
    spec = importlib.util.spec_from_file_location("_consistency_hp", ROOT / "problems" / "hover_power.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    assert mod.parse_args(["--no-plots"]).no_figures is True and mod.parse_args([]).no_figures is False


def test_the_hover_commands_explain_the_early_stop(script_helps):
    for text in (HELPS["hover"], script_helps["hover_power.py"]):
        flat = " ".join(text.split())
        assert "stops early" in flat and "3 converged, Floquet-stable solves reach the same best objective" in flat


# -- output folders: one per variant, a rerun replaces its own, --out wins ----------------------------------

HAWKMOTH = ROOT / "flapopt" / "data" / "wings" / "hawkmoth-ch5.toml"


def test_default_folders_differ_per_variant():
    from flapopt.cli.hover import default_out

    p = build_parser()

    def folder(*extra):
        return default_out("moth", p.parse_args(["hover", "--wing", "w.toml", *extra]))

    names = {folder(), folder("--as-built"), folder("--objective", "peak"), folder("--modes", "2"),
             folder("--as-built", "--objective", "peak")}
    assert len(names) == 5 and folder() == "results/hover/moth"
    assert folder("--as-built") == "results/hover/moth-as-built"
    assert folder("--starts", "3", "--intervals", "16") == folder()  # the same command at another resolution
    from flapopt.cli._script import variant_folder

    assert variant_folder("results/hover_power", objective=None) == "results/hover_power"
    assert variant_folder("results/hover_power", objective="mean_positive") == "results/hover_power-mean-positive"


def test_the_wing_design_folders_differ_per_variant():
    spec = importlib.util.spec_from_file_location("_consistency_wd", ROOT / "problems" / "wing_design.py")
    wd = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(wd)
    pair = list(wd.MATERIAL_PAIRS)[0]
    fly = str(ROOT / "flapopt" / "data" / "wings" / "fruitfly.toml")

    def folder(*argv):
        args = wd.parse_args(list(argv))
        return wd.default_out(wd._definition(args.wing), args)

    assert folder() == "results/wing_design" == folder("--levels", "2")
    assert folder("--materials", pair) == f"results/wing_design-{pair}"
    assert folder("--wing", fly) == "results/wing_design-fruitfly"
    assert folder("--wing", fly, "--materials", pair) == f"results/wing_design-fruitfly-{pair}"


def test_variants_never_overwrite_each_other_and_a_rerun_replaces_its_own(tmp_path, monkeypatch, capsys):
    from flapopt.cli import main

    monkeypatch.chdir(tmp_path)
    tiny = ["hover", "--wing", str(HAWKMOTH), "--starts", "1", "--intervals", "10"]
    bounds = ["--natural-frequency-bounds-hz", "60", "200"]  # one start finds the stable optimum in them
    assert main([*tiny, *bounds]) == 0  # with its figures
    plain = tmp_path / "results" / "hover" / "hawkmoth-ch5"
    assert (plain / "fig5_5_power.png").is_file() and (plain / "trajectories.csv").is_file()
    (plain / "notes.txt").write_text("mine")  # not the command's: never touched
    first = json.loads((plain / "summary.json").read_text())
    text = capsys.readouterr().out  # the required and the as-built natural frequency, named as such
    assert "natural_frequency_required_hz" in text and "natural_frequency_as_built_hz" in text
    assert "natural_frequency_hz " not in text
    assert first["natural_frequency_required_hz"] == first["natural_frequency_hz"] >= 60.0
    assert first["natural_frequency_as_built_hz"] != first["natural_frequency_required_hz"]
    assert main([*tiny, *bounds, "--objective", "mean_positive", "--no-figures"]) == 0  # another variant
    other = tmp_path / "results" / "hover" / "hawkmoth-ch5-mean-positive"
    assert json.loads((other / "summary.json").read_text())["objective_kind"] == "mean_positive"
    assert json.loads((plain / "summary.json").read_text()) == first  # the other variant untouched
    assert main([*tiny, *bounds, "--no-figures"]) == 0  # the same variant again: its own results replaced
    again = json.loads((plain / "summary.json").read_text())
    assert again["provenance"]["start_time"] > first["provenance"]["start_time"] and again["objective_kind"] == "rms"
    assert sorted(f.name for f in plain.iterdir()) == ["notes.txt", "solution.json", "summary.json"]
    mine = tmp_path / "mine"
    assert main([*tiny, *bounds, "--no-figures", "--out", str(mine)]) == 0  # --out wins
    assert (mine / "summary.json").is_file()
    assert sorted(p.name for p in (tmp_path / "results" / "hover").iterdir()) == ["hawkmoth-ch5",
                                                                                 "hawkmoth-ch5-mean-positive"]
    capsys.readouterr()


# -- units in the API ------------------------------------------------------------------------------------------

def test_a_solution_names_the_unit_of_every_value(tmp_path):
    from flapopt.design.hover import HoverProblem
    from flapopt.errors import InputError
    from flapopt.ocp import Solution

    hp = HoverProblem(intervals=8)
    sol = hp.solve(hp.start())
    assert sol.unit("natural_frequency") == "rad/s" and sol.unit("roll_amplitude") == "rad"
    assert sol.unit("T") == "s" and sol.unit("t") == "s" and sol.unit("body_mass") == "kg"
    assert sol.unit("frequency_hz") == "Hz" and sol.unit("power") == "W" and sol.unit("vertical_impulse") == "N·s"
    assert sol.unit("q") == "√kg·m" and sol.unit("damping_ratio") == ""
    rows = {r["name"]: r for r in sol.table()}
    assert set(rows) == {*sol.variables, *sol.parameters, *sol.integrals, "T"}
    assert rows["natural_frequency"]["value"] == sol.value("natural_frequency")
    assert rows["natural_frequency"]["unit"] == "rad/s" and rows["T"]["value"] == sol.T
    loaded = Solution.from_dict(json.loads(sol.to_json()))  # without its problem: the units came along
    assert loaded.unit("natural_frequency") == "rad/s" and loaded.table() == sol.table()
    with pytest.raises(InputError, match="omega"):
        sol.unit("omega")
    assert "rad/s" in Solution.value.__doc__ and "rad/s" in Solution.sample.__doc__
