"""The ``flapopt batch`` / ``flapopt results`` command line: dry runs, exit codes, export."""

from __future__ import annotations

import csv
import json
import subprocess
import sys
from pathlib import Path

import pytest

from flapopt.cli import main

PROBLEMS = Path(__file__).with_name("batch_problems.py").resolve()
ROOT = PROBLEMS.parents[1]

SPEC = f"""
problem = "{PROBLEMS}"
name = "cli"
starts = 2
[sweep]
method = "lhs"
samples = 3
seed = 11
[sweep.parameters]
a = {{low = 0.5, high = 1.5}}
"""


def _cli(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "flapopt.cli", *args], cwd=ROOT, capture_output=True, text=True,
                          timeout=120)


def test_dry_run_json_counts_cases_and_stored_ones(tmp_path, capsys):
    spec = tmp_path / "s.toml"
    spec.write_text(SPEC)
    assert main(["batch", str(spec), "--dry-run", "--json"]) == 0
    info = json.loads(capsys.readouterr().out)
    assert info["cases"] == 6 and info["points"] == 3 and info["starts"] == 2
    assert info["parameters"] == ["a"] and info["pending"] == 6 and info["done"] == 0
    store = tmp_path / "s.sqlite"
    assert main(["batch", str(spec), "--store", str(store), "--workers", "1", "--no-progress",
                 "--max-cases", "4", "--json"]) == 0
    summary = json.loads(capsys.readouterr().out)
    assert summary["ran"] == 4 and summary["succeeded"] == 4
    assert main(["batch", str(spec), "--store", str(store), "--dry-run", "--json"]) == 0
    info = json.loads(capsys.readouterr().out)
    assert info["done"] == 4 and info["pending"] == 2


@pytest.mark.parametrize(
    ("body", "message"),
    [
        ('problem = "x.py"\n[sweep\n', "not valid TOML"),
        (SPEC.replace("a = {", "alpha = {"), "unknown parameter(s) 'alpha'"),
        (SPEC.replace("samples = 3", "samples = 0"), "sweep is empty or invalid"),
        (f'problem = "{PROBLEMS}"\n[sweep.parameters]\na = []\n', "sweep is empty"),
        ('problem = "nowhere/missing.py"\n[sweep.parameters]\na = [1]\n', "not found"),
    ],
)
def test_bad_input_exits_2_with_one_clear_line(tmp_path, body, message):
    spec = tmp_path / "bad.toml"
    spec.write_text(body)
    res = _cli("batch", str(spec), "--store", str(tmp_path / "bad.sqlite"), "--no-progress")
    assert res.returncode == 2, res.stderr
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("flapopt batch: error:") and message in lines[0], res.stderr
    assert not (tmp_path / "bad.sqlite").exists()


def test_conflicting_backends_and_missing_store_exit_2(tmp_path):
    spec = tmp_path / "s.toml"
    spec.write_text(SPEC)
    res = _cli("batch", str(spec), "--store", "x.sqlite", "--workers", "2", "--dask-local", "2")
    assert res.returncode == 2 and "not allowed with argument" in res.stderr
    res = _cli("batch", str(spec))
    assert res.returncode == 2 and "--store" in res.stderr
    res = _cli("results", str(tmp_path / "none.sqlite"), "--json")
    assert res.returncode == 2 and "does not exist" in res.stderr


def test_batch_with_failures_exits_0_and_results_export(tmp_path):
    fail = tmp_path / "f.toml"
    fail.write_text(f'problem = "{PROBLEMS}"\n[[sweep.cases]]\ninject = "raise"\n[[sweep.cases]]\na = 2.0\n')
    store = tmp_path / "r.sqlite"
    res = _cli("batch", str(fail), "--store", str(store), "--workers", "2", "--no-progress")
    assert res.returncode == 0, res.stderr
    assert "failed           1" in res.stdout and "error" in res.stdout  # summary table
    res = _cli("results", str(store), "--json")
    assert res.returncode == 0
    rows = json.loads(res.stdout)["rows"]
    assert sorted(r["status"] for r in rows) == ["Solve_Succeeded", "error"]
    assert {"case", "status", "objective", "params", "outputs", "iterations", "casadi_version"} <= set(rows[0])
    assert "x" not in rows[0]
    out = tmp_path / "r.csv"
    res = _cli("results", str(store), "--csv", str(out), "--with-x")
    assert res.returncode == 0
    with open(out, newline="") as fh:
        table = list(csv.DictReader(fh))
    assert len(table) == 2 and "params.a" in table[0] and "outputs.x_first" in table[0]
    ok = next(r for r in table if r["status"] == "Solve_Succeeded")
    assert json.loads(ok["x"]) == pytest.approx([2.0, 4.0], abs=1e-6)
    assert {r["case"] for r in table} == {r["case"] for r in rows}


HOVER_SPEC = ROOT / "problems" / "hover_multistart.toml"


@pytest.mark.skipif(not (ROOT / "problems" / "hover_power.py").exists(), reason="hover problem not present")
def test_hover_example_spec_dry_run_and_first_cases(tmp_path, capsys):
    from flapopt.batch import load_results

    assert main(["batch", str(HOVER_SPEC), "--dry-run", "--json"]) == 0
    info = json.loads(capsys.readouterr().out)
    assert info["cases"] >= 40 and info["parameters"] == ["natural_frequency_hz"]
    store = tmp_path / "hover.sqlite"
    assert main(["batch", str(HOVER_SPEC), "--store", str(store), "--workers", "2", "--max-cases", "4",
                 "--no-progress", "--json"]) == 0
    rows = load_results(store, as_frame=False)
    assert len(rows) == 4 and all(r["success"] for r in rows), [r["status"] for r in rows]
    for r in rows:
        assert r["outputs"]["natural_frequency_hz"] == pytest.approx(r["params"]["natural_frequency_hz"])
        assert r["objective"] > 0 and r["outputs"]["power_rms_W"] > 0
