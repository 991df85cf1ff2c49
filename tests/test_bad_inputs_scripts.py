"""Problem scripts refuse bad input with one line on stderr and exit status 2, before any work."""

import pathlib
import subprocess
import sys

import pytest

ROOT = pathlib.Path(__file__).resolve().parents[1]
HOVER, PHASE, TRADE = (str(ROOT / "problems" / f) for f in ("hover_power.py", "phase_transition.py",
                                                            "trade_study.py"))


def _file(tmp):
    f = tmp / "a_file"
    f.write_text("x")
    return f


CASES = [
    (HOVER, ["--seed", "-1"], "--seed"),
    (HOVER, ["--intervals", "200000"], "--intervals"),
    (HOVER, ["--intervals", "1"], "--intervals"),
    (HOVER, ["--degree", "12"], "--degree"),
    (HOVER, ["--starts", "0"], "--starts"),
    (HOVER, ["--starts", "abc"], "--starts"),
    (HOVER, ["--objective", "speed"], "--objective"),
    (HOVER, ["--out", "{file}"], "--out"),
    (HOVER, ["--out", "{file}/sub"], "--out"),
    (PHASE, ["--phase-rate-bound-rad-s", "-1"], "--phase-rate-bound-rad-s"),
    (PHASE, ["--phase-rate-bound-rad-s", "nan"], "--phase-rate-bound-rad-s"),
    (PHASE, ["--torque-limit-Nm", "nan"], "--torque-limit-Nm"),
    (PHASE, ["--torque-limit-Nm", "0"], "--torque-limit-Nm"),
    (PHASE, ["--target-yaw-rate-deg-s", "inf"], "--target-yaw-rate-deg-s"),
    (PHASE, ["--intervals", "100000"], "--intervals"),
    (PHASE, ["--out", "{file}"], "--out"),
    (TRADE, ["--out", "{file}"], "--out"),
]


@pytest.mark.parametrize("script,args,names", CASES, ids=[f"{pathlib.Path(s).stem}{' '.join(a)}" for s, a, _ in CASES])
def test_bad_script_input_is_one_line_exit_2(tmp_path, script, args, names):
    f = _file(tmp_path)
    args = [a.replace("{file}", str(f)) for a in args]
    before = sorted(p.name for p in tmp_path.rglob("*"))
    extra = [] if "--out" in args else ["--out", str(tmp_path / "out")]
    p = subprocess.run([sys.executable, script, *args, *extra], capture_output=True, text=True, timeout=120,
                       cwd=tmp_path)
    assert p.returncode == 2, p.stderr
    assert "Traceback" not in p.stderr + p.stdout
    lines = [ln for ln in p.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1 and names in lines[0], p.stderr
    assert sorted(q.name for q in tmp_path.rglob("*")) == before  # nothing written
