"""Study speed (issue 23): the studies people run, against a baseline commit in the same run.

Every row is one command a user runs, timed wall-clock from start to exit, once with flapopt at
``--baseline`` (default 419e133, "today's main" of the issue: a ``git archive`` extracted into a
temporary directory and imported from there) and once with this tree, alternately (old, new, then
new, old in the next repeat) so that the machine's load drifts over both alike. Each run gets a
fresh, empty ``FLAPOPT_CACHE`` (cold compiled kernels, FE modes and design maps) and its own output
folder. The child reports which ``flapopt`` it imported (``flapopt.__file__``); a run that imported
the wrong tree is an error, not a number. The new runs use a copy of this tree's ``flapopt/`` and
``problems/`` made at the start (``--no-snapshot``: in place), so edits during a long run do not
leak into it.

Printed: per row the ratio new / old (median over ``--repeat``), the target, met or not, and
the CPU-time ratio (user + system of the whole process tree: what the work costs, whatever the
number of processes), and whether both runs reached the same optima (objectives within ``--rtol``
relative, from each run's ``reproduction.json`` or ``summary.json``). Absolute seconds only with
``--seconds`` or in ``--json``.

Usage::

    nice -n 5 .venv/bin/python benchmarks/studies.py [--rows reproduce-fast,actuator,...] [--repeat 1]
                                                     [--baseline 419e133] [--json] [--seconds]
"""

from __future__ import annotations

import argparse
import json
import math
import os
import platform
import re
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
BASELINE = "419e133"

# name: (command after `python`, target ratio, where the optima are read); "{out}" is the run's output folder
ROWS: dict[str, dict] = {
    "reproduce-fast": {"argv": ["-m", "flapopt.cli", "reproduce", "--fast", "--out", "{out}"], "target": 0.2,
                       "result": "reproduce"},
    "reproduce": {"argv": ["-m", "flapopt.cli", "reproduce", "--out", "{out}"], "target": 0.35,
                  "result": "reproduce"},
    "actuator": {"argv": ["problems/actuator_codesign.py", "--out", "{out}"], "target": 0.5,
                 "result": ("power_rms_W", "dc_motor.electrical_power_mean_W", "transmission_rad_per_m",
                            "actuator_stiffness_N_per_m")},
    "hover_power": {"argv": ["problems/hover_power.py", "--out", "{out}"], "target": 0.7,
                    "result": ("power_rms_W", "power_rms_rigid_W", "natural_frequency_hz", "roll_amplitude_deg",
                               "pitch_amplitude_deg")},
    "wing_design": {"argv": ["problems/wing_design.py", "--out", "{out}"], "target": 0.3,
                    "result": ("power_rms_W", "power_rms_rigid_W", "compliance_ratio")},
    # the baseline's deflection bound was the RMS one (the peak bound is today's default): the same problem
    "wing_design-rms": {"argv": ["problems/wing_design.py", "--out", "{out}"], "target": 0.3,
                        "result": ("power_rms_W", "power_rms_rigid_W", "compliance_ratio"),
                        "new_extra": ["--deflection-bound", "rms"]},
    "passive_pitch": {"argv": ["problems/passive_pitch.py", "--out", "{out}"], "target": 0.5,
                      "result": ("power_rms_W", "hinge_stiffness_Nm_per_rad"),
                      # the baseline had no stability constraint: the same problem is the unconstrained one
                      "new_extra": ["--no-stability-constraint"]},
}
DEFAULT_ROWS = ("reproduce-fast", "reproduce", "actuator", "hover_power")

# the child: record the flapopt it imports, then run the command as `python ...` would
_CHILD = r"""
import json, os, runpy, sys
import flapopt
with open(os.environ["FLAPOPT_BENCH_WHERE"], "w") as f:
    f.write(flapopt.__file__)
argv = json.loads(sys.argv[1])
if argv[0] == "-m":
    sys.argv = [argv[1], *argv[2:]]
    runpy.run_module(argv[1], run_name="__main__", alter_sys=True)
else:
    sys.argv = list(argv)
    sys.path[0] = os.path.dirname(os.path.abspath(argv[0]))
    runpy.run_path(argv[0], run_name="__main__")
"""


def extract(commit: str, dest: Path) -> Path:
    """``git archive commit | tar -x -C dest``; returns ``dest``."""
    dest.mkdir(parents=True, exist_ok=True)
    arch = subprocess.run(["git", "-C", str(ROOT), "archive", commit], capture_output=True, check=True)
    subprocess.run(["tar", "-x", "-C", str(dest)], input=arch.stdout, check=True)
    return dest


def snapshot(dest: Path) -> Path:
    """This tree's ``flapopt/`` and ``problems/`` copied to ``dest``: a run that lasts many minutes
    imports the code as it was when the benchmark started, whatever is edited meanwhile."""
    dest.mkdir(parents=True, exist_ok=True)
    ignore = shutil.ignore_patterns("__pycache__", "*.pyc")
    for part in ("flapopt", "problems"):
        shutil.copytree(ROOT / part, dest / part, ignore=ignore)
    shutil.copy2(ROOT / "pyproject.toml", dest / "pyproject.toml")
    return dest


def run_once(tree: Path, row: str, scratch: Path, tag: str) -> dict:
    """One timed run of ``row`` with flapopt imported from ``tree``; cold cache, own output folder."""
    out, cache, where = scratch / f"{tag}-out", scratch / f"{tag}-cache", scratch / f"{tag}-where"
    for p in (out, cache):
        shutil.rmtree(p, ignore_errors=True)
    cache.mkdir(parents=True)
    argv = [a.replace("{out}", str(out)) for a in ROWS[row]["argv"]]
    if tag.startswith("new"):  # options the baseline lacks that make the new run the baseline's problem
        argv += ROWS[row].get("new_extra", [])
    env = {**os.environ, "PYTHONPATH": str(tree), "FLAPOPT_CACHE": str(cache), "FLAPOPT_BENCH_WHERE": str(where),
           "FLAPOPT_PROGRESS": "0", "MPLBACKEND": "Agg"}
    t0, c0 = time.perf_counter(), _children_cpu()
    r = subprocess.run([sys.executable, "-c", _CHILD, json.dumps(argv)], cwd=tree, env=env, capture_output=True,
                       text=True)
    wall, cpu = time.perf_counter() - t0, _children_cpu() - c0
    imported = where.read_text() if where.exists() else ""
    if not imported.startswith(str(tree.resolve())):
        raise RuntimeError(f"{row} ({tag}) imported flapopt from {imported or 'nowhere'}, not {tree}")
    return {"seconds": wall, "cpu_s": cpu, "returncode": r.returncode, "optima": optima(row, out),
            "stderr_tail": r.stderr.strip()[-400:] if r.returncode else ""}


def _children_cpu() -> float:
    """User + system CPU seconds of every finished child (and its children) so far."""
    import resource

    r = resource.getrusage(resource.RUSAGE_CHILDREN)
    return r.ru_utime + r.ru_stime


def _leaf(d, path: str):
    for k in path.split("."):
        if not isinstance(d, dict) or k not in d:
            return None
        d = d[k]
    return d


def optima(row: str, out: Path) -> dict:
    """What must be the same in both runs: the reproduction rows' flapopt values, or summary keys."""
    spec = ROWS[row]["result"]
    if spec == "reproduce":
        f = out / "reproduction.json"
        if not f.exists():
            return {}
        rows = json.loads(f.read_text())["rows"]
        return {f"{r['study']}: {r['quantity']}": r["flapopt"] for r in rows} | {
            f"{r['study']}: {r['quantity']} [verdict]": r["status"] for r in rows}
    f = out / "summary.json"
    if not f.exists():
        return {}
    s = json.loads(f.read_text())
    return {k: _leaf(s, k) for k in spec}


_NUMBER = re.compile(r"[-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?")


def _same(a, b, rtol: float, atol: float) -> bool:
    """Equal, or numbers within ``rtol`` relative or ``atol`` absolute (a value that is zero up to noise,
    e.g. γ₀ ≈ 1e-15 deg at the hover optimum); a text row compares its numbers the same way."""
    if isinstance(a, int | float) and isinstance(b, int | float) and not isinstance(a, bool):
        if not (math.isfinite(a) and math.isfinite(b)):
            return (a != a and b != b) or a == b
        return abs(a - b) <= max(rtol * max(abs(a), abs(b)), atol)
    if isinstance(a, list) and isinstance(b, list) and len(a) == len(b):
        return all(_same(x, y, rtol, atol) for x, y in zip(a, b, strict=True))
    if isinstance(a, str) and isinstance(b, str) and a != b and _NUMBER.sub("#", a) == _NUMBER.sub("#", b):
        x, y = ([float(v) for v in _NUMBER.findall(t)] for t in (a, b))
        return all(abs(u - v) <= max(rtol * max(abs(u), abs(v)), atol) for u, v in zip(x, y, strict=True))
    return a == b


def compare(old: dict, new: dict, rtol: float, atol: float = 0.0) -> dict:
    """Keys on which the two runs differ (beyond ``rtol`` / ``atol`` for numbers), and the largest relative
    difference."""
    keys = sorted(set(old) | set(new))
    differ = [k for k in keys if not _same(old.get(k), new.get(k), rtol, atol)]
    rel = [abs(old[k] - new[k]) / max(abs(old[k]), abs(new[k]), 1e-300) for k in keys
           if isinstance(old.get(k), float) and isinstance(new.get(k), float) and old[k] != new[k]
           and math.isfinite(old[k]) and math.isfinite(new[k])]
    return {"compared": len(keys), "differ": differ, "max_rel": max(rel, default=0.0),
            "same": not differ and bool(keys)}


def machine() -> str:
    cpu = platform.processor() or "?"
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else math.nan
    return f"{cpu}, {os.cpu_count()} CPUs, Python {platform.python_version()}, load {load:.2f}"


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--rows", default=",".join(DEFAULT_ROWS), help=f"comma-separated among {', '.join(ROWS)}")
    p.add_argument("--repeat", type=int, default=1, help="old/new pairs per row (the median ratio counts)")
    p.add_argument("--baseline", default=BASELINE, help="the commit timed against (git archive)")
    p.add_argument("--rtol", type=float, default=1e-8, help="relative tolerance of 'same optima'")
    p.add_argument("--atol", type=float, default=1e-6,
                   help="absolute tolerance (in each value's unit) for values that are zero up to noise")
    p.add_argument("--seconds", action="store_true", help="also print the absolute wall times")
    p.add_argument("--json", action="store_true", help="print everything as JSON")
    p.add_argument("--partial", default=None, metavar="FILE",
                   help="write the results so far to FILE (JSON) after every row, for a run that may be stopped")
    p.add_argument("--new-tree", default=None,
                   help="time this tree as the new one instead (e.g. a git archive of HEAD with one change's files "
                        "copied in, to leave out other uncommitted work)")
    p.add_argument("--no-snapshot", dest="snapshot", action="store_false",
                   help="run this tree in place instead of a copy made at the start")
    a = p.parse_args(argv)
    rows = [r.strip() for r in a.rows.split(",") if r.strip()]
    bad = [r for r in rows if r not in ROWS]
    if bad or a.repeat < 1:
        p.error(f"--rows must name rows among {', '.join(ROWS)} (got {', '.join(bad)}); --repeat >= 1")
    results = {}
    with tempfile.TemporaryDirectory(prefix="flapopt-studies-") as tmp:
        scratch = Path(tmp)
        old_tree = extract(a.baseline, scratch / "baseline")
        new_tree = Path(a.new_tree).resolve() if a.new_tree else snapshot(scratch / "new") if a.snapshot else ROOT
        trees = {"old": old_tree, "new": new_tree}
        for row in rows:
            runs = {"old": [], "new": []}
            for i in range(a.repeat):
                for tag in (("old", "new") if i % 2 == 0 else ("new", "old")):
                    runs[tag].append(run_once(trees[tag], row, scratch / row, f"{tag}{i}"))
                    last = runs[tag][-1]
                    print(f"  {row} {tag} run {i + 1}: exit {last['returncode']}, {last['seconds']:.0f} s wall, "
                          f"{last['cpu_s']:.0f} s CPU", file=sys.stderr, flush=True)
            told = statistics.median(r["seconds"] for r in runs["old"])
            tnew = statistics.median(r["seconds"] for r in runs["new"])
            cmp = compare(runs["old"][0]["optima"], runs["new"][0]["optima"], a.rtol, a.atol)
            ratio = tnew / told
            cpu_ratio = statistics.median(r["cpu_s"] for r in runs["new"]) / max(
                statistics.median(r["cpu_s"] for r in runs["old"]), 1e-9)
            results[row] = {"ratio": ratio, "cpu_ratio": cpu_ratio,
                            "target": ROWS[row]["target"], "met": ratio <= ROWS[row]["target"],
                            "same_optima": cmp["same"], "compared": cmp["compared"], "differ": cmp["differ"],
                            "max_rel_difference": cmp["max_rel"], "old_s": told, "new_s": tnew,
                            "returncodes": {k: [r["returncode"] for r in v] for k, v in runs.items()},
                            "errors": [r["stderr_tail"] for v in runs.values() for r in v if r["stderr_tail"]]}
            if a.partial:
                Path(a.partial).write_text(json.dumps({"machine": machine(), "baseline": a.baseline,
                                                       "rows": results}, indent=1, default=float))
    info = {"date": time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime()), "machine": machine(),
            "baseline": a.baseline, "new_tree": str(new_tree), "repeat": a.repeat, "rows": results}
    if a.json:
        print(json.dumps(info, indent=1, default=float))
        return 0
    print(f"{info['date']}; {info['machine']}; baseline {a.baseline}; {a.repeat} pair(s) per row")
    print(f"{'row':16s} {'new/old':>8s} {'target':>7s} {'met':>4s} {'CPU new/old':>11s}  same optima")
    for row, r in results.items():
        same = "yes" if r["same_optima"] else f"no ({len(r['differ'])} of {r['compared']} differ)"
        secs = f"   {r['old_s']:.1f} s -> {r['new_s']:.1f} s" if a.seconds else ""
        print(f"{row:16s} {r['ratio']:8.2f} {r['target']:7.2f} {'yes' if r['met'] else 'no':>4s} "
              f"{r['cpu_ratio']:11.2f}  {same}{secs}")
        for k in r["differ"][:8]:
            print(f"    differs: {k}")
        for e in r["errors"]:
            print(f"    error: {e}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
