"""Progress bars (flapopt.progress), forked study pieces (flapopt.studies.runner) and partial reports.

Bars go to stderr only and follow one rule (a terminal, or FLAPOPT_PROGRESS=1/0); ``--json`` stdout
stays valid JSON with them forced on; a reproduce run that ends early leaves a report marking what
finished; forked pieces give the results of the serial run, in task order.
"""

import io
import json
import os
import subprocess
import sys
import time

import pytest

from flapopt import progress as pg
from flapopt.studies import reproduce as rp
from flapopt.studies import runner
from flapopt.studies import verdicts as vd


class _Tty(io.StringIO):
    def isatty(self):
        return True


@pytest.mark.parametrize("env, tty, explicit, on", [
    (None, False, None, False), (None, True, None, True), ("1", False, None, True), ("0", True, None, False),
    ("0", True, True, True), ("1", False, False, False), ("yes", True, None, True),
])
def test_the_rule(env, tty, explicit, on, monkeypatch):
    if env is None:
        monkeypatch.delenv(pg.ENV, raising=False)
    else:
        monkeypatch.setenv(pg.ENV, env)
    monkeypatch.setattr(sys, "stderr", _Tty() if tty else io.StringIO())
    assert pg.enabled(explicit) is on


def test_bars_write_to_stderr_only(monkeypatch, capsys):
    monkeypatch.setenv(pg.ENV, "1")
    assert list(pg.progress(range(3), "counting", unit="n")) == [0, 1, 2]
    with pg.phase("a phase"):
        pass
    with pg.progress(total=2, desc="by hand") as bar:
        bar.update(2)
    out, err = capsys.readouterr()
    assert out == ""
    assert "counting" in err and "a phase" in err and "by hand" in err


def test_disabled_bars_print_nothing(monkeypatch, capsys):
    monkeypatch.setenv(pg.ENV, "0")
    assert list(pg.progress([1, 2], "quiet")) == [1, 2]
    with pg.phase("quiet phase"), pg.progress(total=1, desc="quiet") as bar:
        bar.update(1)
        bar.set_postfix_str("x")
    assert capsys.readouterr() == ("", "")


def test_progress_imports_nothing_from_flapopt():
    code = ("import sys; import flapopt.progress; "
            "print(sorted(m for m in sys.modules if m.startswith('flapopt') and m != 'flapopt.progress'))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert json.loads(out.replace("'", '"')) == ["flapopt"]  # the package itself, nothing of its layers


def test_json_stdout_stays_valid_with_progress_forced_on(tmp_path):
    """A cheap command with FLAPOPT_PROGRESS=1 and stderr not a terminal: the bar is on stderr."""
    env = {**os.environ, "FLAPOPT_PROGRESS": "1"}
    r = subprocess.run([sys.executable, "-m", "flapopt.cli", "reproduce", "--only", "ch3_measurement,fem", "--fast",
                        "--no-figures", "--json", "--out", str(tmp_path)], capture_output=True, text=True, env=env,
                       timeout=600)
    assert r.returncode == 0, r.stderr
    rows = json.loads(r.stdout)  # the whole of stdout is the JSON table
    assert {x["study"] for x in rows} == {"ch3_measurement", "fem"}
    assert "reproduce" in r.stderr and "study" in r.stderr  # the bar, on stderr
    quiet = subprocess.run([sys.executable, "-m", "flapopt.cli", "reproduce", "--only", "ch3_measurement", "--fast",
                            "--no-figures", "--json", "--out", str(tmp_path / "q")], capture_output=True, text=True,
                           env={**os.environ, "FLAPOPT_PROGRESS": "0"}, timeout=600)
    assert quiet.returncode == 0 and "reproduce" not in quiet.stderr


def _studies(monkeypatch):
    def good(ctx):
        return [rp.Row("good", "x", 2.0, 2.0, vd.Tol(abs=0.1, why="w"))]

    def other(ctx):
        return [rp.Row("other", "y", "claim", "text", vd.Claim(True, "it holds"))]

    def interrupted(ctx):
        time.sleep(1.0)  # "good" has finished by then, whatever the order of the forked studies
        raise KeyboardInterrupt

    monkeypatch.setattr(rp, "STUDIES", {"good": ("", good), "other": ("", other), "stop": ("", interrupted)})


@pytest.mark.parametrize("workers", [1, 2])
def test_an_interrupted_run_leaves_a_report_of_what_finished(workers, tmp_path, monkeypatch):
    _studies(monkeypatch)
    ctx = rp.Context(fast=True, out=tmp_path, figures=False)
    (tmp_path / "REPRODUCTION.md").write_text("an old report that claims everything\n")
    with pytest.raises((KeyboardInterrupt, runner.TaskFailed)):
        rp.run_studies(["good", "stop", "other"], ctx, progress=False, workers=workers, report=True)
    md = (tmp_path / "REPRODUCTION.md").read_text()
    rep = json.loads((tmp_path / "reproduction.json").read_text())
    assert "an old report" not in md and "Partial report" in md
    status = {s["name"]: s["status"] for s in rep["studies"]}
    assert status["good"] == "ok" and status["stop"] == rp.NOT_FINISHED
    assert rep["complete"] is False
    assert "| good | x |" in md


def test_a_killed_run_leaves_a_report_at_every_point(tmp_path, monkeypatch):
    """The report exists from the start (every study not finished) and is rewritten after each study,
    so a SIGKILL at any moment leaves one; here the file is read back inside the second study."""
    seen = {}

    def first(ctx):
        return [rp.Row("first", "x", 1.0, 1.0, vd.Tol(abs=0.1, why="w"))]

    def second(ctx):
        seen["json"] = json.loads((ctx.out / "reproduction.json").read_text())
        return []

    monkeypatch.setattr(rp, "STUDIES", {"first": ("", first), "second": ("", second)})
    ctx = rp.Context(fast=True, out=tmp_path, figures=False)
    res = rp.run_studies(["first", "second"], ctx, progress=False, workers=1, report=True)
    assert [s["status"] for s in seen["json"]["studies"]] == ["ok", rp.NOT_FINISHED]
    assert [r.status for r in res] == ["ok", "ok"]
    assert json.loads((tmp_path / "reproduction.json").read_text())["complete"] is True
    assert "Partial report" not in (tmp_path / "REPRODUCTION.md").read_text()


def _square(i):
    return i * i


def test_forked_results_in_task_order_for_any_workers():
    tasks = [lambda i=i: _square(i) for i in range(5)]
    seen = []
    assert runner.run_forked(tasks, workers=1) == [0, 1, 4, 9, 16]
    assert runner.run_forked(tasks, workers=3, on_done=lambda i, r: seen.append(i)) == [0, 1, 4, 9, 16]
    assert sorted(seen) == list(range(5))
    job = runner.start_forked(lambda: os.getpid())
    assert job.result() != os.getpid()


def test_a_failing_forked_task():
    def bad():
        raise ValueError("no")

    out = runner.run_forked([lambda: 1, bad], workers=2, errors="return")
    assert out[0] == 1 and isinstance(out[1], runner.TaskFailed) and "ValueError: no" in str(out[1])
    with pytest.raises(runner.TaskFailed, match="ValueError"):
        runner.run_forked([bad, lambda: 1], workers=2)
    with pytest.raises(runner.TaskFailed, match="ValueError"):
        runner.start_forked(bad).result()
