"""``flapopt batch`` under hostile input and interruption (issue 20, the batch families).

Every refusal: its exit status, exactly one stderr line naming the spec field or the path, no
traceback, no store created.  Families: sizes above the named limits (refused by arithmetic, also
in ``--dry-run``), spec field types, spec files that are not plain UTF-8 TOML (FIFOs and device
nodes are made in the test's own temporary folder, never the machine's ``/dev``), ``[fixed]``
settings refused by a factory's ``fixed_info`` (the scripts' grid sizes), problem code that exits
or raises on import (exit 1), batch success that includes the time-domain re-check, and Ctrl-C /
SIGTERM during a run (one line counting the kept results, workers gone, a clean resume).
"""

from __future__ import annotations

import json
import os
import signal
import sqlite3
import stat
import subprocess
import sys
import time
from pathlib import Path

import pytest

from flapopt.batch import load_results, load_spec, plan
from flapopt.batch.spec import MAX_AXIS_VALUES, MAX_CASES, MAX_POINTS, MAX_SAMPLES, MIN_TIME_LIMIT_S
from flapopt.cli import main

PROBLEMS = Path(__file__).with_name("batch_problems.py").resolve()
ROOT = PROBLEMS.parents[1]
HOVER = ROOT / "problems" / "hover_power.py"
ONE = "[[sweep.cases]]\n"


def _spec(tmp: Path, body: str, *, problem: str | Path = PROBLEMS, name: str = "spec.toml") -> Path:
    path = tmp / name
    path.write_text(f'problem = "{problem}"\n{body}', encoding="utf-8")
    return path


def _run(capsys, tmp: Path, spec, *extra: str) -> tuple[int, str, str]:
    """Run ``flapopt batch`` in-process; return (status, stderr, stdout)."""
    store = tmp / "s.sqlite"
    code = main(["batch", str(spec), "--store", str(store), "--workers", "1", "--no-progress", *extra])
    out = capsys.readouterr()
    return code, out.err, out.out


def _one_line(stderr: str, *words: str, prefix: str = "flapopt batch: error: ") -> str:
    lines = stderr.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in stderr, stderr
    assert lines[0].startswith(prefix), stderr
    for w in words:
        assert w in lines[0], (w, lines[0])
    return lines[0]


def _nothing_written(tmp: Path) -> None:
    assert not any(p.name.startswith("s.sqlite") for p in tmp.iterdir()), sorted(p.name for p in tmp.iterdir())


# -- 1. sizes: refused by arithmetic on the spec, before anything is expanded ---------------------------
SIZES = [
    ("starts", "starts = 2000000000\n" + ONE, ["starts = 2000000000", "2000000000 cases", str(MAX_CASES), "MAX_CASES"]),
    ("starts-times-points", "starts = 20000\n[sweep.parameters]\na = {low = 1, high = 2, num = 100}\n",
     ["starts = 20000", "2000000 cases", "MAX_CASES"]),
    ("range-num", "[sweep.parameters]\na = {low = 1, high = 2, num = 1000000000}\n",
     ["[sweep.parameters] a", "num = 1000000000", str(MAX_AXIS_VALUES), "MAX_AXIS_VALUES"]),
    ("grid-product", "[sweep.parameters]\n" + "".join(f"{c} = {{low = 1, high = 2, num = 18663}}\n" for c in "abc"),
     ["[sweep.parameters]", "18663 x 18663 x 18663", str(18663**3), str(MAX_POINTS), "MAX_POINTS"]),
    ("random-samples", '[sweep]\nmethod = "random"\nsamples = 1000000000000\n[sweep.parameters]\n'
                       "a = {low = 1, high = 2}\n",
     ["[sweep] samples = 1000000000000", str(MAX_SAMPLES), "MAX_SAMPLES"]),
    ("lhs-samples", '[sweep]\nmethod = "lhs"\nsamples = 1000000000000\n[sweep.parameters]\na = {low = 1, high = 2}\n',
     ["[sweep] samples = 1000000000000", "MAX_SAMPLES"]),
    ("run-time-limit-tiny", "[run]\ntime_limit_s = 1e-9\n" + ONE,
     ["[run] time_limit_s = 1e-09", f"minimum of {MIN_TIME_LIMIT_S:g} s", "MIN_TIME_LIMIT_S"]),
    ("run-build-limit-tiny", "[run]\nbuild_time_limit_s = 0.5\n" + ONE,
     ["[run] build_time_limit_s = 0.5", "MIN_TIME_LIMIT_S"]),
    ("run-time-limit-huge", "[run]\ntime_limit_s = 1e300\n" + ONE, ["[run] time_limit_s = 1e+300", "MAX_SECONDS"]),
    ("run-lease-tiny", "[run]\nlease_s = 0.25\n" + ONE, ["[run] lease_s = 0.25", "MIN_LEASE_S"]),
    ("problem-default-limit-tiny", "[fixed]\ndefault_time_limit_s = 1e-9\n" + ONE,
     ["default_time_limit_s = 1e-09", "MIN_TIME_LIMIT_S"]),
]


@pytest.mark.parametrize(("body", "words"), [s[1:] for s in SIZES], ids=[s[0] for s in SIZES])
def test_sizes_above_a_limit_are_refused_before_work_starts(tmp_path, capsys, body, words):
    code, err, _ = _run(capsys, tmp_path, _spec(tmp_path, body))
    assert code == 2
    _one_line(err, *words)
    _nothing_written(tmp_path)


def test_cli_time_limit_below_the_minimum_and_a_long_axis_list_are_refused(tmp_path, capsys):
    code, err, _ = _run(capsys, tmp_path, _spec(tmp_path, ONE), "--time-limit-s", "1e-9")
    assert code == 2
    _one_line(err, "--time-limit-s = 1e-09", "MIN_TIME_LIMIT_S")
    values = ", ".join(["1.0"] * (MAX_AXIS_VALUES + 1))
    code, err, _ = _run(capsys, tmp_path, _spec(tmp_path, f"[sweep.parameters]\na = [{values}]\n"))
    assert code == 2
    _one_line(err, "[sweep.parameters] a", f"{MAX_AXIS_VALUES + 1} values", "MAX_AXIS_VALUES")
    _nothing_written(tmp_path)


def test_dry_run_refuses_a_huge_spec_at_once_and_counts_without_expanding(tmp_path, monkeypatch):
    spec = _spec(tmp_path, "starts = 2000000000\n" + ONE)
    res = subprocess.run([sys.executable, "-m", "flapopt.cli", "batch", str(spec), "--dry-run"], cwd=ROOT,
                         capture_output=True, text=True, timeout=120)  # a hang here was the bug
    assert res.returncode == 2
    _one_line(res.stderr, "starts = 2000000000", "MAX_CASES")
    # the counts come from arithmetic on the spec, and they are those of the expansion
    body = "starts = 3\n[sweep.parameters]\na = [1.0, 2.0, 1.0]\nb = {low = 1, high = 2, num = 4}\n"
    info = plan(load_spec(_spec(tmp_path, body, name="g.toml")))
    assert (info["points"], info["cases"]) == (12, 2 * 4 * 3) == (12, len(load_spec(tmp_path / "g.toml").cases()))
    listed = _spec(tmp_path, "starts = 2\n[params]\na = 1.0\n[[sweep.cases]]\n[[sweep.cases]]\na = 1.0\n"
                             "[[sweep.cases]]\na = 2.0\n", name="l.toml")
    info = plan(load_spec(listed))
    assert (info["points"], info["cases"]) == (3, 4) == (3, len(load_spec(listed).cases()))
    from flapopt.batch import spec as spec_module

    def no_expansion(*_a, **_k):
        raise AssertionError("the dry run expanded the cases")

    monkeypatch.setattr(spec_module.BatchSpec, "cases", no_expansion)
    big = _spec(tmp_path, "starts = 10\n[sweep.parameters]\na = {low = 1, high = 2, num = 1000}\n", name="b.toml")
    info = plan(load_spec(big))
    assert info["cases"] == 10_000 and len(info["first_cases"]) == 5


# -- 2. spec field types ------------------------------------------------------------------------------------
TYPES = [
    ("name-integer", "name = 5\n" + ONE, ["spec field name", "string", "5"]),
    ("description-array", "description = [1]\n" + ONE, ["spec field description", "string"]),
    ("starts-string", 'starts = "3"\n' + ONE, ["starts must be an integer", "'3'"]),
    ("starts-float", "starts = 1.5\n" + ONE, ["starts must be an integer", "1.5"]),
    ("seed-negative", "seed = -1\n" + ONE, ["seed must be an integer >= 0", "-1"]),
    ("max-iter-boolean", "max_iter = true\n" + ONE, ["max_iter must be an integer", "True"]),
    ("fixed-not-a-table", "fixed = 3\n" + ONE, ["[fixed] must be a table", "3"]),
    ("params-array", "params = [1]\n" + ONE, ["[params] must be a table"]),
    ("run-string", 'run = "fast"\n' + ONE, ["[run] must be a table"]),
    ("run-retries-string", '[run]\nretries = "2"\n' + ONE, ["[run] retries", "'2'"]),
    ("sweep-not-a-table", "sweep = 3\n", ["[sweep] must be a table"]),
    ("sweep-parameters-array", "[sweep]\nparameters = [1]\n", ["[sweep.parameters] must be a table"]),
    ("sweep-seed-string", '[sweep]\nmethod = "random"\nsamples = 2\nseed = "x"\n[sweep.parameters]\n'
                          "a = {low = 1, high = 2}\n", ["[sweep] seed", "'x'"]),
    ("sweep-num-float", "[sweep.parameters]\na = {low = 1, high = 2, num = 2.5}\n",
     ["[sweep.parameters] a", "num", "2.5"]),
]


@pytest.mark.parametrize(("body", "words"), [t[1:] for t in TYPES], ids=[t[0] for t in TYPES])
def test_spec_fields_of_the_wrong_type_are_refused(tmp_path, capsys, body, words):
    code, err, _ = _run(capsys, tmp_path, _spec(tmp_path, body))
    assert code == 2
    _one_line(err, *words)
    _nothing_written(tmp_path)


def test_problem_that_is_not_a_string_is_refused(tmp_path, capsys):
    path = tmp_path / "p.toml"
    path.write_text("problem = 5\n" + ONE)
    code, err, _ = _run(capsys, tmp_path, path)
    assert code == 2
    _one_line(err, "must name the problem", "an integer 5")


# -- 3. the spec file itself ------------------------------------------------------------------------------
def _utf16(tmp: Path) -> Path:
    path = tmp / "utf16.toml"
    path.write_bytes(f'problem = "{PROBLEMS}"\n{ONE}'.encode("utf-16"))
    return path


def _latin1(tmp: Path) -> Path:
    path = tmp / "latin1.toml"
    path.write_bytes(f'problem = "{PROBLEMS}"\n# caf\xe9\n{ONE}'.encode("latin-1"))
    return path


def _fifo(tmp: Path) -> Path:
    path = tmp / "fifo.toml"
    os.mkfifo(path)  # no writer: reading it naively would block for ever
    return path


def _device(tmp: Path) -> Path:
    path = tmp / "zero.toml"
    try:  # a private copy of /dev/zero's node, in the test's folder
        os.mknod(path, stat.S_IFCHR | 0o600, os.makedev(1, 5))
    except (PermissionError, OSError) as exc:
        pytest.skip(f"cannot make a device node here: {exc}")
    return path


def _deep(tmp: Path) -> Path:
    path = tmp / "deep.toml"
    path.write_text(f'problem = "{PROBLEMS}"\nname = "x"\n[params]\nz = ' + "[" * 20000 + "]" * 20000 + f"\n{ONE}")
    return path


def _duplicate(tmp: Path) -> Path:
    path = tmp / "dup.toml"
    path.write_text(f'problem = "{PROBLEMS}"\nstarts = 2\nstarts = 3\n{ONE}')
    return path


def _folder(tmp: Path) -> Path:
    (tmp / "folder.toml").mkdir()
    return tmp / "folder.toml"


FILES = [
    ("utf-16", _utf16, ["utf16.toml", "UTF-16", "UTF-8"]),
    ("latin-1", _latin1, ["latin1.toml", "line 2", "not UTF-8", "0xe9"]),
    ("fifo", _fifo, ["fifo.toml", "FIFO"]),
    ("device", _device, ["zero.toml", "character device"]),
    ("nested-20000-deep", _deep, ["deep.toml", "nested more than"]),
    ("duplicate-key", _duplicate, ["dup.toml", "defined twice"]),
    ("directory", lambda t: _folder(t), ["folder.toml", "directory"]),
    ("missing", lambda t: t / "nope.toml", ["nope.toml", "not found"]),
]


@pytest.mark.parametrize(("make", "words"), [f[1:] for f in FILES], ids=[f[0] for f in FILES])
def test_spec_files_that_are_not_plain_toml_are_refused_in_one_line(tmp_path, make, words):
    spec = make(tmp_path)
    res = subprocess.run([sys.executable, "-m", "flapopt.cli", "batch", str(spec), "--store",
                          str(tmp_path / "s.sqlite"), "--no-progress"], cwd=ROOT, capture_output=True, text=True,
                         timeout=120)
    assert res.returncode == 2, res.stderr
    _one_line(res.stderr, *words)
    _nothing_written(tmp_path)


# -- 4. [fixed] settings against the factory's fixed_info (the grid sizes the scripts refuse) -------------
FIXED = [
    ("hover-intervals-1", HOVER, "intervals = 1", ["[fixed] intervals = 1", ">= 2 and <= 2000"]),
    ("hover-intervals-100000", HOVER, "intervals = 100000", ["[fixed] intervals = 100000", "<= 2000"]),
    ("hover-intervals-float", HOVER, "intervals = 40.0", ["[fixed] intervals = 40.0", "an integer"]),
    ("hover-degree-0", HOVER, "degree = 0", ["[fixed] degree = 0", ">= 1 and <= 9"]),
    ("hover-degree-10", HOVER, "degree = 10", ["[fixed] degree = 10", "<= 9"]),
    ("hover-objective", HOVER, 'objective = "speed"', ["[fixed] objective = 'speed'", "one of 'rms'"]),
    ("hover-recheck-rtol", HOVER, "recheck_rtol = 0.0", ["[fixed] recheck_rtol = 0.0", "> 0"]),
    ("hover-unknown-setting", HOVER, "n_intervals = 40", ["unknown [fixed] setting(s) 'n_intervals'", "intervals"]),
    ("passive-pitch-intervals-1", ROOT / "problems" / "passive_pitch.py", "intervals = 1", ["[fixed] intervals = 1"]),
    ("wing-design-modes-7", ROOT / "problems" / "wing_design.py", "modes = 7", ["[fixed] modes = 7", "<= 6"]),
]


@pytest.mark.parametrize(("problem", "setting", "words"), [f[1:] for f in FIXED], ids=[f[0] for f in FIXED])
def test_fixed_settings_the_scripts_refuse_are_refused_before_any_build(tmp_path, capsys, problem, setting, words):
    if not problem.exists():
        raise AssertionError(f"{problem} is missing: the batch factories under test live there")
    code, err, _ = _run(capsys, tmp_path, _spec(tmp_path, f"[fixed]\n{setting}\n{ONE}", problem=problem))
    assert code == 2
    _one_line(err, *words)
    _nothing_written(tmp_path)


# -- 5. problem code that exits or raises on import: a failed batch (exit 1), never exit 0 ----------------
IMPORTS = [
    ("sys-exit-0", "import sys\nsys.exit(0)\n", ["called sys.exit(0) while being imported"]),
    ("sys-exit-3", "import sys\nsys.exit(3)\n", ["called sys.exit(3) while being imported"]),
    ("raises", "raise RuntimeError('no licence server')\n", ["raised RuntimeError while being imported",
                                                            "no licence server"]),
    ("syntax-error", "def build_problem(:\n", ["raised SyntaxError while being imported"]),
    ("missing-import", "import flapopt_no_such_module\n", ["raised ModuleNotFoundError", "flapopt_no_such_module"]),
    ("factory-exits", "import sys\ndef build_problem(**s):\n    sys.exit(4)\n", ["factory", "called sys.exit(4)"]),
]


@pytest.mark.parametrize(("code_text", "words"), [i[1:] for i in IMPORTS], ids=[i[0] for i in IMPORTS])
def test_problem_code_that_exits_or_raises_on_import_fails_the_batch(tmp_path, capsys, code_text, words):
    (tmp_path / "bad_problem.py").write_text(code_text)
    code, err, _ = _run(capsys, tmp_path, _spec(tmp_path, ONE, problem="bad_problem.py"))
    assert code == 1
    _one_line(err, "bad_problem", *words, prefix="flapopt batch: failed: problem failed to load: ")
    _nothing_written(tmp_path)


def test_a_missing_module_reference_is_bad_input_and_solve_calling_sys_exit_is_a_recorded_error(tmp_path, capsys):
    code, err, _ = _run(capsys, tmp_path, _spec(tmp_path, ONE, problem="flapopt_nowhere.sub:factory"))
    assert code == 2
    _one_line(err, "'flapopt_nowhere.sub:factory'", "no module named 'flapopt_nowhere'")
    _nothing_written(tmp_path)
    (tmp_path / "exits.py").write_text(
        "import sys\nclass P:\n    parameters = {}\n    def solve(self, params, **kw):\n        sys.exit(3)\n"
        "def build_problem():\n    return P()\n")
    code, err, out = _run(capsys, tmp_path, _spec(tmp_path, ONE, problem="exits.py"), "--json")
    assert code == 0, err
    [row] = load_results(tmp_path / "s.sqlite", as_frame=False)
    assert row["status"] == "error" and not row["success"] and "solve() called sys.exit(3)" in row["error"]
    assert json.loads(out)["statuses"] == {"error": 1}


# -- 6. batch success is the problem's own success, time-domain re-check included ---------------------------
@pytest.mark.skipif(not HOVER.exists(), reason="hover problem not present")
def test_hover_batch_success_requires_the_time_domain_recheck(tmp_path, capsys):
    """A converged hover whose re-check cannot agree to 1e-9 is stored as a failure, with the numbers."""
    body = "[params]\nnatural_frequency_hz = 100.0\n[[sweep.cases]]\n"
    for rtol, passed in ((1e-3, True), (1e-9, False)):
        spec = _spec(tmp_path, f"[fixed]\nintervals = 20\nrecheck_rtol = {rtol}\n{body}", problem=HOVER,
                     name=f"h{passed}.toml")
        store = tmp_path / f"h{passed}.sqlite"
        code = main(["batch", str(spec), "--store", str(store), "--workers", "1", "--no-progress", "--json"])
        assert code == 0, capsys.readouterr().err
        capsys.readouterr()
        [row] = load_results(store, as_frame=False)
        out = row["outputs"]
        assert row["status"] == "Solve_Succeeded" and out["converged"] and out["stable"]
        assert out["time_domain_passed"] is passed and row["success"] is passed, out
        assert out["time_domain_rtol"] == rtol and abs(out["time_domain_lift_to_weight"] - 1) < 1e-3
        assert ("check failed: time_domain" in out["reasons"]) is not passed


# -- 7. Ctrl-C and SIGTERM during a run ---------------------------------------------------------------------
SLOW = """
starts = 12
[fixed]
log = "{log}"
[params]
inject = "sleep"
sleep_s = 0.6
[[sweep.cases]]
"""


def _rows(store: Path) -> list[str]:
    try:
        with sqlite3.connect(f"file:{store}?mode=ro", uri=True, timeout=5) as db:
            return [r[0] for r in db.execute("SELECT case_hash FROM results")]
    except sqlite3.OperationalError:
        return []


def _gone(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return True
    try:  # a zombie is gone for our purpose (its parent reaps it)
        return Path(f"/proc/{pid}/stat").read_text().split()[2] == "Z"
    except OSError:
        return True


@pytest.mark.parametrize(("sig", "to_group", "backend"), [
    (signal.SIGINT, True, ["--workers", "2"]),  # a terminal's Ctrl-C reaches the whole process group
    (signal.SIGTERM, False, ["--workers", "2"]),
    (signal.SIGINT, True, ["--dask-local", "2"]),
], ids=["sigint-group-local", "sigterm-local", "sigint-group-dask"])
def test_interrupted_batch_prints_one_line_keeps_results_and_resumes(tmp_path, sig, to_group, backend):
    log = tmp_path / "solves.jsonl"
    spec = _spec(tmp_path, SLOW.format(log=log))
    store = tmp_path / "s.sqlite"
    cmd = [sys.executable, "-m", "flapopt.cli", "batch", str(spec), "--store", str(store), "--no-progress", *backend]
    # the precondition: the signal is not ignored. A shell without job control starts background jobs with SIGINT
    # ignored, and the coordinator keeps a signal the user chose to ignore (flapopt.batch.stopping)
    proc = subprocess.Popen(cmd, cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            start_new_session=True, preexec_fn=lambda: signal.signal(sig, signal.SIG_DFL))
    try:
        deadline = time.time() + 120
        while not _rows(store) and time.time() < deadline and proc.poll() is None:
            time.sleep(0.05)
        assert _rows(store), f"no result stored before the signal ({proc.poll()})"
        (os.killpg if to_group else os.kill)(proc.pid, sig)
        _, err = proc.communicate(timeout=120)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()
    assert proc.returncode == 128 + sig, err
    kept = _rows(store)
    line = _one_line(err, f"interrupted ({signal.Signals(sig).name})", f"{len(kept)} finished results kept",
                     "rerun to resume", prefix="flapopt batch: ")
    assert "of 12 cases" in line and 1 <= len(kept) < 12
    solvers = {json.loads(x)["pid"] for x in log.read_text().splitlines()}
    deadline = time.time() + 10  # killed and reaped by the coordinator before it exits; allow the kernel a moment
    while not all(map(_gone, solvers)) and time.time() < deadline:
        time.sleep(0.05)
    assert all(map(_gone, solvers)), "solver processes outlived the interrupted batch"
    res = subprocess.run([*cmd[:-len(backend)], "--workers", "2", "--json"], cwd=ROOT, capture_output=True,
                         text=True, timeout=300)
    assert res.returncode == 0, res.stderr
    summary = json.loads(res.stdout)
    assert summary["skipped"] == len(kept) and summary["ran"] == 12 - len(kept)
    hashes = _rows(store)
    assert len(hashes) == len(set(hashes)) == 12 and set(hashes) == {c.hash for c in load_spec(spec).cases()}
