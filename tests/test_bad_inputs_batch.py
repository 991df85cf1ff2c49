"""Bad input to ``flapopt batch`` and ``flapopt results``: exit 2, one line naming the input, no file.

Every case runs in-process through :func:`flapopt.cli.main`; a subset also as a real
subprocess, to see the exit status and stderr exactly as a shell does.
"""

from __future__ import annotations

import sqlite3
import subprocess
import sys
from pathlib import Path

import pytest

from flapopt.batch import ResultsStore, run_batch
from flapopt.cli import main

PROBLEMS = Path(__file__).with_name("batch_problems.py").resolve()
ROOT = PROBLEMS.parents[1]

GOOD = f"""
problem = "{PROBLEMS}"
[sweep.parameters]
a = [1.0, 2.0]
"""


def _spec(tmp: Path, body: str = GOOD) -> str:
    path = tmp / "spec.toml"
    path.write_text(body if body.lstrip().startswith("problem") else f'problem = "{PROBLEMS}"\n{body}')
    return str(path)


def _foreign_db(path: Path) -> Path:
    with sqlite3.connect(path) as db:
        db.execute("CREATE TABLE people (name TEXT)")
        db.execute("INSERT INTO people VALUES ('ada')")
    return path


def _batch(tmp: Path, body: str = GOOD, *extra: str, store: str | None = None) -> list[str]:
    return ["batch", _spec(tmp, body), "--store", store or str(tmp / "s.sqlite"), "--workers", "1",
            "--no-progress", *extra]


SWEEP = "[sweep.parameters]\n"
# (id, argv builder(tmp) -> list, words the one stderr line must contain)
BATCH = [
    ("sweep-value-not-a-number", lambda t: _batch(t, SWEEP + 'a = ["abc"]\n'), ["a = 'abc'", "finite number"]),
    ("sweep-value-out-of-declared-range", lambda t: _batch(t, SWEEP + "b = [10.0, 0.0]\n"),
     ["sweep point 2 of 2", "b = 0.0", "> 0"]),
    ("params-value-out-of-range", lambda t: _batch(t, "[params]\nb = -1.0\n" + SWEEP + "a = [1.0]\n"),
     ["[params] b = -1.0", "> 0"]),
    ("value-not-among-choices", lambda t: _batch(t, SWEEP + 'inject = ["nonsense"]\n'),
     ["inject = 'nonsense'", "one of 'none'"]),
    ("problem-validate-hook-refuses", lambda t: _batch(t, SWEEP + "sleep_s = [0.5]\n"),
     ["sleep_s = 0.5", "needs inject = 'sleep'"]),
    ("dry-run-checks-values-too", lambda t: ["batch", _spec(t, SWEEP + 'a = [1.0, "abc"]\n'), "--dry-run"],
     ["a = 'abc'"]),
    ("time-limit-inf", lambda t: _batch(t, GOOD, "--time-limit-s", "inf"), ["--time-limit-s", "inf", "finite"]),
    ("time-limit-nan", lambda t: _batch(t, GOOD, "--time-limit-s", "nan"), ["--time-limit-s", "nan"]),
    ("time-limit-zero", lambda t: _batch(t, GOOD, "--time-limit-s", "0"), ["--time-limit-s", "> 0"]),
    ("max-cases-negative", lambda t: _batch(t, GOOD, "--max-cases", "-3"), ["--max-cases", "-3", ">= 1"]),
    ("retries-negative", lambda t: _batch(t, GOOD, "--retries", "-1"), ["--retries", "-1"]),
    ("workers-zero", lambda t: ["batch", _spec(t), "--store", str(t / "s.sqlite"), "--workers", "0"],
     ["--workers", "0"]),
    ("scheduler-not-an-address", lambda t: ["batch", _spec(t), "--store", str(t / "s.sqlite"),
                                            "--scheduler", "notanaddress"],
     ["--scheduler 'notanaddress'", "tcp://HOST:PORT"]),
    ("run-time-limit-inf", lambda t: _batch(t, "[run]\ntime_limit_s = inf\n" + GOOD.split("\n", 2)[2]),
     ["[run] time_limit_s", "inf"]),
    ("run-lease-zero", lambda t: _batch(t, "[run]\nlease_s = 0\n" + GOOD.split("\n", 2)[2]), ["[run] lease_s"]),
    ("problem-default-time-limit-negative",
     lambda t: _batch(t, "[fixed]\ndefault_time_limit_s = -1.0\n" + GOOD.split("\n", 2)[2]),
     ["default_time_limit_s", "-1.0"]),
    ("store-is-a-folder", lambda t: _batch(t, store=str(t)), ["is a directory", str(Path("s.sqlite"))]),
    ("store-under-a-file", lambda t: _batch(t, store=str(Path(_spec(t)) / "s.sqlite")), ["is a file, not a folder"]),
    ("store-is-another-sqlite-database", lambda t: _batch(t, store=str(_foreign_db(t / "people.db"))),
     ["people.db", "not a flapopt results store", "people"]),
    ("store-is-not-sqlite", lambda t: _batch(t, store=str(Path(_spec(t)))), ["not an SQLite database"]),
]


def _non_utf8(tmp: Path) -> list[str]:
    path = tmp / "latin1.toml"
    text = f'problem = "{PROBLEMS}"\nname = "caf\xe9"\n[sweep.parameters]\na = [1.0]\n'
    path.write_bytes(text.encode("latin-1"))
    return ["batch", str(path), "--store", str(tmp / "s.sqlite")]


BATCH.append(("spec-not-utf8", _non_utf8, ["latin1.toml", "not UTF-8", "0xe9"]))


@pytest.fixture(scope="module")
def store(tmp_path_factory) -> Path:
    """A small finished store to export and plot."""
    folder = tmp_path_factory.mktemp("store")
    spec = folder / "spec.toml"
    spec.write_text(GOOD)
    run_batch(spec, folder / "r.sqlite", workers=1, progress=False)
    return folder / "r.sqlite"


def _empty_store(tmp: Path) -> str:
    ResultsStore(tmp / "empty.sqlite").close()
    return str(tmp / "empty.sqlite")


# (id, argv builder(tmp, store) -> list, words)
RESULTS = [
    ("csv-into-missing-folder", lambda t, s: ["results", s, "--csv", str(t / "nope" / "r.csv")],
     ["--csv", "does not exist"]),
    ("csv-onto-a-folder", lambda t, s: ["results", s, "--csv", str(t)], ["--csv", "is a folder"]),
    ("plot-unknown-param", lambda t, s: ["results", s, "--plot", "objective", "--param", "omega", "--out",
                                         str(t / "p.png")], ["--param", "'omega'", "parameter(s): a"]),
    ("plot-unknown-x", lambda t, s: ["results", s, "--plot", "pareto", "--x", "outputs.nope", "--y", "objective",
                                     "--out", str(t / "p.png")], ["--x", "'outputs.nope'", "outputs.x_first"]),
    ("plot-unknown-y", lambda t, s: ["results", s, "--plot", "pareto", "--x", "objective", "--y", "drag",
                                     "--out", str(t / "p.png")], ["--y", "'drag'"]),
    ("plot-empty-store", lambda t, s: ["results", _empty_store(t), "--plot", "multistart", "--out",
                                       str(t / "p.png")], ["nothing to plot", "empty.sqlite"]),
    ("plot-no-rows-with-status", lambda t, s: ["results", s, "--plot", "multistart", "--status", "nosuch",
                                               "--out", str(t / "p.png")], ["status 'nosuch'"]),
    ("plot-out-not-an-image", lambda t, s: ["results", s, "--plot", "multistart", "--out", str(t / "p.txt")],
     ["--out", "p.txt", "image format", "png"]),
    ("plot-out-without-suffix", lambda t, s: ["results", s, "--plot", "multistart", "--out", str(t / "p")],
     ["--out", "image format"]),
    ("plot-out-into-missing-folder", lambda t, s: ["results", s, "--plot", "multistart", "--out",
                                                   str(t / "no" / "p.png")], ["--out", "does not exist"]),
    ("results-store-is-a-folder", lambda t, s: ["results", str(t)], ["is a directory"]),
    ("results-store-is-another-database", lambda t, s: ["results", str(_foreign_db(t / "people.db"))],
     ["not a flapopt results store", "people"]),
]


def _files(folder: Path) -> dict:
    return {p: (p.stat().st_size, p.stat().st_mtime_ns) for p in folder.rglob("*")}


def _check(code: int, err: str, words: list[str], command: str) -> None:
    assert code == 2, err
    assert "Traceback" not in err
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert lines[0].startswith(f"flapopt {command}: error: "), lines[0]
    for word in words:
        assert word in lines[0], (word, lines[0])


@pytest.mark.parametrize(("argv", "words"), [pytest.param(a, w, id=i) for i, a, w in BATCH])
def test_batch_bad_input_exits_2_with_one_line_and_writes_nothing(tmp_path, capsys, argv, words):
    args = argv(tmp_path)
    before = _files(tmp_path)
    foreign = (tmp_path / "people.db").read_bytes() if (tmp_path / "people.db").exists() else None
    code = main(args)
    _check(code, capsys.readouterr().err, words, "batch")
    assert _files(tmp_path) == before  # no store, no journal, nothing changed
    if foreign is not None:
        assert (tmp_path / "people.db").read_bytes() == foreign


@pytest.mark.parametrize(("argv", "words"), [pytest.param(a, w, id=i) for i, a, w in RESULTS])
def test_results_bad_input_exits_2_with_one_line_and_writes_nothing(tmp_path, capsys, store, argv, words):
    args = argv(tmp_path, str(store))
    before = _files(tmp_path)
    code = main(args)
    _check(code, capsys.readouterr().err, words, "results")
    after = _files(tmp_path)
    # reading a WAL store may leave SQLite's -wal/-shm next to it; nothing else appears
    assert {p for p in after if not p.name.endswith(("-wal", "-shm"))} == set(before)


SUBPROCESS = ["time-limit-inf", "max-cases-negative", "scheduler-not-an-address", "spec-not-utf8",
              "store-is-another-sqlite-database", "sweep-value-not-a-number"]


@pytest.mark.parametrize(("argv", "words"), [pytest.param(a, w, id=i) for i, a, w in BATCH if i in SUBPROCESS])
def test_batch_bad_input_as_a_real_command(tmp_path, argv, words):
    args = argv(tmp_path)
    before = _files(tmp_path)
    res = subprocess.run([sys.executable, "-m", "flapopt.cli", *args], cwd=ROOT, capture_output=True, text=True,
                         timeout=120)
    _check(res.returncode, res.stderr, words, "batch")
    assert res.stdout == "" and _files(tmp_path) == before


@pytest.mark.parametrize(("argv", "words"),
                         [pytest.param(a, w, id=i) for i, a, w in RESULTS if i in ("csv-into-missing-folder",
                                                                                  "plot-out-not-an-image")])
def test_results_bad_input_as_a_real_command(tmp_path, store, argv, words):
    res = subprocess.run([sys.executable, "-m", "flapopt.cli", *argv(tmp_path, str(store))], cwd=ROOT,
                         capture_output=True, text=True, timeout=120)
    _check(res.returncode, res.stderr, words, "results")
    assert not list(tmp_path.iterdir())


def test_a_rerun_after_refused_options_solves_every_case(tmp_path, capsys):
    """Refused options mark nothing: no case is 'crashed' or skipped on the next run."""
    for bad in (["--time-limit-s", "inf"], ["--max-cases", "-3"]):
        assert main(_batch(tmp_path, GOOD, *bad)) == 2
    assert main(_batch(tmp_path, GOOD, "--json")) == 0
    with ResultsStore(tmp_path / "s.sqlite", readonly=True) as db:
        assert sorted(r["status"] for r in db.rows()) == ["Solve_Succeeded"] * 2
    capsys.readouterr()
