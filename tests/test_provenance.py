"""Results say where they came from: versions, commit, command line, times, CPU count (no host name).

Checked on what is written: a problem script's and ``flapopt hover``'s summary.json (tiny settings),
``flapopt reproduce``'s reproduction.json and REPRODUCTION.md, a batch store's meta table as
``flapopt results`` shows it, and the ``#`` header of trajectories.csv (read back by numpy, csv, pandas
where installed, and flapopt's own reader).
"""

from __future__ import annotations

import datetime
import importlib.metadata
import json
import os
import pathlib
import shutil
import socket
import subprocess
import sys

from flapopt import provenance as pv
from flapopt.cli import main

ROOT = pathlib.Path(__file__).resolve().parents[1]
HAWKMOTH = ROOT / "flapopt" / "data" / "wings" / "hawkmoth-ch5.toml"


def _head() -> str | None:
    if shutil.which("git") is None or not (ROOT / ".git").exists():
        return None
    p = subprocess.run(["git", "-C", str(ROOT), "rev-parse", "HEAD"], capture_output=True, text=True, timeout=30)
    return p.stdout.strip() if p.returncode == 0 else None


def _check(record: dict, *, command_has: tuple[str, ...] = ()) -> None:
    """``record`` is a complete, correct provenance of a run of this checkout."""
    assert tuple(record) == pv.KEYS
    assert record["flapopt"] == importlib.metadata.version("flapopt")
    for dist in ("casadi", "numpy", "scipy"):
        assert record[dist] == importlib.metadata.version(dist), dist
    assert record["ipopt"] and record["ipopt"].count(".") == 2 and record["ipopt"].split(".")[0] == "3"
    assert record["git_commit"] == _head()  # the checkout's HEAD (None outside a git checkout)
    assert record["python"] == ".".join(map(str, sys.version_info[:3]))
    assert record["cpu_count"] == os.cpu_count()
    start = datetime.datetime.fromisoformat(record["start_time"])
    end = datetime.datetime.fromisoformat(record["end_time"])
    assert start.utcoffset() == datetime.timedelta(0) and start <= end  # ISO, UTC, in order
    assert end - start < datetime.timedelta(hours=1)
    for word in command_has:
        assert word in record["command"], (word, record["command"])
    host = socket.gethostname()
    if len(host) >= 4:
        assert host not in json.dumps(record)  # privacy: no host name
    assert str(pathlib.Path.home()) not in json.dumps(record["command"][:1])


def test_the_record_is_complete_and_correct():
    pv.begin(["flapopt", "hover", "--wing", "x.toml"])
    _check(pv.provenance(), command_has=("flapopt", "hover", "--wing"))


def test_outside_a_git_checkout_the_commit_is_none(tmp_path):
    assert pv.git_state(str(tmp_path)) == (None, None)
    (tmp_path / ".git").write_text("gitdir: /nonexistent\n")  # a broken checkout: still no failure
    assert pv.git_state(str(tmp_path)) == (None, None)


def test_version_text():
    text = pv.version_text()
    assert text.startswith(f"flapopt {importlib.metadata.version('flapopt')}")
    assert f"casadi {importlib.metadata.version('casadi')}" in text and f"ipopt {pv.ipopt_version()}" in text


def test_a_script_summary_carries_it(tmp_path):
    out = tmp_path / "hp"
    p = subprocess.run([sys.executable, str(ROOT / "problems" / "hover_power.py"), "--starts", "1", "--intervals",
                        "10", "--no-figures", "--out", str(out), "--json"], capture_output=True, text=True,
                       cwd=ROOT, timeout=300)
    assert p.returncode == 0, p.stderr
    written = json.loads((out / "summary.json").read_text())
    _check(written["provenance"], command_has=("--starts", "--no-figures"))
    assert written["provenance"]["command"][0] == "problems/hover_power.py"  # relative: no home folder
    assert json.loads(p.stdout)["provenance"] == written["provenance"]


def test_flapopt_hover_summary_carries_it(tmp_path, capsys):
    out = tmp_path / "h"
    assert main(["hover", "--wing", str(HAWKMOTH), "--starts", "1", "--intervals", "10", "--no-figures",
                 "--out", str(out)]) == 0
    capsys.readouterr()
    record = json.loads((out / "summary.json").read_text())["provenance"]
    _check(record, command_has=("flapopt", "hover", "--starts"))


def test_reproduction_json_and_md_carry_it(tmp_path):
    from flapopt.studies import reproduce as rp

    pv.begin(["flapopt", "reproduce", "--only", "nothing"])
    md = rp.write_report([], rp.Context(fast=True, out=tmp_path, figures=False)).read_text()
    record = json.loads((tmp_path / "reproduction.json").read_text())["provenance"]
    _check(record, command_has=("reproduce",))
    assert f"CasADi {record['casadi']}" in md and (record["git_commit"] or "unknown") in md


def test_a_batch_store_keeps_it_and_results_shows_it(tmp_path):
    from flapopt.batch.store import ResultsStore

    store = tmp_path / "s.sqlite"
    cli = [sys.executable, "-m", "flapopt.cli"]
    for _ in range(2):  # created once, two runs
        p = subprocess.run([*cli, "batch", str(ROOT / "problems" / "hover_multistart.toml"), "--store", str(store),
                            "--max-cases", "1", "--workers", "1", "--no-progress"], capture_output=True, text=True,
                           cwd=tmp_path, timeout=300)
        assert p.returncode == 0, p.stderr
    with ResultsStore(store, readonly=True) as db:
        prov = db.provenance()
    _check(prov["created"], command_has=("batch", "--store"))
    assert len(prov["runs"]) == 2
    for run in prov["runs"]:
        _check(run, command_has=("batch", "--max-cases"))
    assert prov["runs"][0]["end_time"] <= prov["runs"][1]["start_time"]
    shown = subprocess.run([*cli, "results", str(store), "--json"], capture_output=True, text=True, timeout=120)
    assert shown.returncode == 0 and json.loads(shown.stdout)["provenance"] == prov
    table = subprocess.run([*cli, "results", str(store)], capture_output=True, text=True, timeout=120).stdout
    first = table.splitlines()[0]
    assert first.startswith(f"provenance: created by flapopt {prov['created']['flapopt']}")
    assert "2 run(s)" in first and f"Ipopt {prov['created']['ipopt']}" in first


def test_trajectories_csv_starts_with_it_and_stays_readable(tmp_path):
    """The trajectories file of hover_power.py / flapopt hover: provenance as ``#`` lines, then a CSV that
    numpy, csv and pandas (``comment="#"``) read, and flapopt's own reader skips the comments."""
    import csv
    import math

    import numpy as np

    from flapopt.analysis.wingbeat import evaluate_wingbeat
    from flapopt.model.kinematics import Kinematics
    from flapopt.model.presets import hawkmoth_ch5
    from flapopt.plotting.hover import read_trajectories, trajectory_columns, write_trajectories

    moth = hawkmoth_ch5(natural_frequency_hz=84.6)
    kin = Kinematics.harmonic(roll_amplitude=math.radians(59.5), pitch_amplitude=math.radians(68.7),
                              pitch_phase=1.58, frequency=25.0)
    kw = {"body_mass": moth.body_mass, "n_times": 40, "with_rigid_reference": False}
    el = evaluate_wingbeat(moth.wing, kin, moth.coefficients, **kw)
    rg = evaluate_wingbeat(moth.wing.rigid(), kin, moth.coefficients, **kw)
    pv.begin(["problems/hover_power.py", "--starts", "2"])
    path = tmp_path / "trajectories.csv"
    write_trajectories(path, el, rg)
    lines = path.read_text().splitlines()
    header = [line for line in lines if line.startswith("#")]
    assert lines[: len(header)] == header and len(header) == 1 + len(pv.KEYS)  # the comments come first
    record = pv.read_comment_header(lines)
    _check(record, command_has=("problems/hover_power.py", "--starts"))
    assert record["command"] == ["problems/hover_power.py", "--starts", "2"]  # JSON: exact types back
    assert record["cpu_count"] == os.cpu_count() and isinstance(record["git_dirty"], bool | None)
    expected = trajectory_columns(el, rg)
    # numpy: the comment lines and the names row skipped
    data = np.loadtxt(path, delimiter=",", comments="#", skiprows=len(header) + 1)
    assert data.shape == (40, len(expected))
    named = np.genfromtxt([line for line in lines if not line.startswith("#")], delimiter=",", names=True)
    assert list(named.dtype.names) == list(expected)
    # csv after the comments, and flapopt's reader
    rows = list(csv.DictReader(line for line in lines if not line.startswith("#")))
    assert list(rows[0]) == list(expected) and len(rows) == 40
    cols, back = read_trajectories(path)
    assert back == record
    for name, values in expected.items():
        np.testing.assert_allclose(cols[name], values, rtol=1e-9, atol=1e-300, err_msg=name)
        np.testing.assert_allclose(named[name], values, rtol=1e-9, atol=1e-300, err_msg=name)
    np.testing.assert_allclose(data[:, 0], el.t, rtol=1e-9)
    try:
        import pandas
    except ImportError:
        pandas = None
    if pandas is not None:
        frame = pandas.read_csv(path, comment="#")
        assert list(frame.columns) == list(expected) and len(frame) == 40
    # atomic: a second write replaces the file whole, no temporary file left beside it
    write_trajectories(path, el, rg, provenance={**record, "command": ["x"]})
    assert pv.read_comment_header(path.read_text().splitlines())["command"] == ["x"]
    assert [p.name for p in tmp_path.iterdir()] == ["trajectories.csv"]


def test_a_comment_header_round_trips_any_record():
    record = {**pv.provenance(["prog", "a b", 'quote"d', "ünï"]), "git_commit": None}
    text = pv.comment_header(record)
    assert all(line.startswith("# ") for line in text.splitlines()) and text.isascii()
    assert pv.read_comment_header(text.splitlines() + ["t_s,x", "0,1"]) == record
    assert pv.read_comment_header(["t_s,x", "# flapopt: \"0\""]) == {}  # a header only at the start
