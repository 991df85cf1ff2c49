"""Every solve has a wall-clock limit (flapopt.ocp.transcription.SOLVE_TIME_LIMIT_S, overridable): a solve
that runs past it ends as a failed result with Ipopt's status, never a hang; a bad override is refused."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest
from test_ocp_layer import oscillator

from flapopt.errors import InputError
from flapopt.ocp.transcription import SOLVE_TIME_LIMIT_S, TIME_LIMIT_ENV, solve_time_limit_s

ROOT = Path(__file__).resolve().parents[1]


def test_the_default_limit_is_in_every_nlp_and_can_be_overridden(monkeypatch):
    monkeypatch.delenv(TIME_LIMIT_ENV, raising=False)
    assert oscillator().transcribe(intervals=6).options["ipopt.max_wall_time"] == SOLVE_TIME_LIMIT_S
    monkeypatch.setenv(TIME_LIMIT_ENV, "42")
    assert solve_time_limit_s() == 42.0
    nlp = oscillator().transcribe(intervals=6)
    assert nlp.options["ipopt.max_wall_time"] == 42.0
    own = oscillator().transcribe(intervals=6, ipopt_options={"ipopt.max_wall_time": 7.0})
    assert own.options["ipopt.max_wall_time"] == 7.0


def test_a_solve_past_its_limit_is_a_failed_result():
    nlp = oscillator().transcribe(intervals=40, ipopt_options={"ipopt.max_wall_time": 1e-9})
    sol = nlp.solve()
    assert not sol.converged and not sol.success
    assert sol.status == "Maximum_WallTime_Exceeded"
    assert oscillator().transcribe(intervals=40).solve().converged  # the limit, not the problem, stopped it


@pytest.mark.parametrize("bad", ["0", "-5", "abc", "nan", "inf", "0.5"])
def test_a_bad_override_is_refused_naming_the_variable(monkeypatch, bad):
    monkeypatch.setenv(TIME_LIMIT_ENV, bad)
    with pytest.raises(InputError, match=TIME_LIMIT_ENV):
        solve_time_limit_s()


def test_a_script_refuses_a_bad_override_with_one_line(tmp_path):
    env = {**os.environ, TIME_LIMIT_ENV: "never"}
    cmd = [sys.executable, str(ROOT / "problems" / "hover_power.py"), "--starts", "1", "--no-plots",
           "--out", str(tmp_path / "o")]
    out = subprocess.run(cmd, capture_output=True, text=True, env=env, timeout=300)
    assert out.returncode == 2
    lines = out.stderr.strip().splitlines()
    assert len(lines) == 1 and TIME_LIMIT_ENV in lines[0] and "Traceback" not in out.stderr
