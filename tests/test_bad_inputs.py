"""Bad input to the non-batch commands (issue 12): ``flapopt``, ``wingbeat``, ``modes``, ``stage``, ``reproduce``.

Every case must: exit with status 2, print exactly one line on stderr that names the offending
option or field, print nothing on stdout, show no traceback, and write no file. The commands
run in-process (``flapopt.cli.main``); a representative subset runs as a real subprocess to
prove the same holds for the installed entry point. The good-input tests at the end check that
the bounds admit the seed's own values.
"""

from __future__ import annotations

import errno
import json
import math
import os
import subprocess
import sys
from pathlib import Path

import pytest

from flapopt.cli import main

MODES = ["modes", "--planform", "semi-ellipse", "--span-mm", "51.9", "--chord-mm", "23.25", "--thickness-um", "41",
         "--density-kg-m3", "1200", "--youngs-modulus-pa", "1e9", "--poisson-ratio", "0"]
"""The Ch. 5 wing of the seed (docs/fem.md)."""


def _modes(**changes) -> list[str]:
    argv = list(MODES)
    for opt, value in changes.items():
        flag = "--" + opt.replace("_", "-")
        if flag in argv:
            argv[argv.index(flag) + 1] = value
        else:
            argv += [flag, value]
    return argv


def _toml(text: str | bytes, name: str = "stage.toml"):
    """A case that writes a stage config into the inputs directory and passes it with --config."""
    def build(d: Path) -> list[str]:
        p = d / name
        p.write_bytes(text if isinstance(text, bytes) else text.encode())
        return ["stage", "design", "--axis", "primary", "--config", str(p)]
    return build


def _wing_file(text: str, name: str = "wing.toml"):
    """A wing definition written into the inputs directory; returns its path."""
    def make(d: Path) -> Path:
        p = d / name
        p.write_text(text)
        return p
    return make


_SHIPPED_WING = (Path(__file__).resolve().parents[1] / "flapopt" / "data" / "wings" / "hawkmoth-ch5.toml").read_text()


def _static(*argv: str):
    return lambda d: list(argv)


def _file(name: str = "file"):
    """Path of a regular file in the inputs directory (for 'path under a file' cases)."""
    def make(d: Path) -> Path:
        p = d / name
        p.write_text("not a directory\n")
        return p
    return make


def _out_under_file(d: Path) -> list[str]:
    return ["reproduce", "--only", "ch2_analytic", "--out", str(_file()(d) / "sub")]


def _out_is_file(d: Path) -> list[str]:
    return ["reproduce", "--only", "ch2_analytic", "--out", str(_file()(d))]


def _report_under_file(d: Path) -> list[str]:
    return ["stage", "design", "--axis", "primary", "--report", str(_file()(d) / "r.html")]


def _report_is_dir(d: Path) -> list[str]:
    return ["stage", "design", "--axis", "primary", "--report", str(d)]


def _plot_missing_dir(d: Path) -> list[str]:
    return _modes(plot=str(d / "no" / "such" / "dir" / "m.png"))


def _plot_is_dir(d: Path) -> list[str]:
    (d / "m.png").mkdir()
    return _modes(plot=str(d / "m.png"))


def _config_is_dir(d: Path) -> list[str]:
    (d / "c.toml").mkdir()
    return ["stage", "design", "--config", str(d / "c.toml")]


_SYS_WRITABLE = os.path.isdir("/sys") and os.access("/sys", os.W_OK)
_read_only_sys = pytest.mark.skipif(not os.path.isdir("/sys"), reason="needs Linux /sys (read-only for root too)")

WB = ["wingbeat", "--n-times", "32"]
CASES = [
    # --- flapopt itself
    pytest.param(_static(), "a command is required", id="no-command"),
    pytest.param(_static("fly"), "invalid choice: 'fly'", id="unknown-command"),
    pytest.param(_static("wingbeat", "--bogus"), "--bogus", id="unknown-option"),
    pytest.param(_static("stage"), "subcommand is required: design", id="stage-no-subcommand"),
    pytest.param(_static("stage", "tune"), "invalid choice: 'tune'", id="stage-unknown-subcommand"),
    # --- wingbeat: amplitudes, phases (seed Eq. 5.18 bounds; overflow)
    pytest.param(_static(*WB, "--roll-amplitude-deg", "181"), "--roll-amplitude-deg", id="wb-roll-181"),
    pytest.param(_static(*WB, "--pitch-amplitude-deg", "-540"), "--pitch-amplitude-deg", id="wb-pitch-540"),
    pytest.param(_static(*WB, "--deviation-amplitude-deg", "1e308"), "--deviation-amplitude-deg",
                 id="wb-deviation-overflow"),
    pytest.param(_static(*WB, "--roll-amplitude-deg", "nan"), "--roll-amplitude-deg", id="wb-roll-nan"),
    pytest.param(_static(*WB, "--pitch-amplitude-deg", "inf"), "--pitch-amplitude-deg", id="wb-pitch-inf"),
    pytest.param(_static(*WB, "--pitch-phase-rad", "7"), "--pitch-phase-rad", id="wb-phase-7"),
    pytest.param(_static(*WB, "--deviation-phase-rad", "-1e300"), "--deviation-phase-rad must", id="wb-phase-huge"),
    pytest.param(_static(*WB, "--roll-amplitude-deg", "sixty"), "--roll-amplitude-deg", id="wb-roll-not-a-number"),
    # --- wingbeat: frequencies
    pytest.param(_static(*WB, "--frequency-hz", "0"), "--frequency-hz", id="wb-frequency-0"),
    pytest.param(_static(*WB, "--frequency-hz", "-25"), "--frequency-hz", id="wb-frequency-negative"),
    pytest.param(_static(*WB, "--frequency-hz", "1e-300"), "--frequency-hz", id="wb-frequency-tiny"),
    pytest.param(_static(*WB, "--frequency-hz", "1e12"), "--frequency-hz", id="wb-frequency-huge"),
    pytest.param(_static(*WB, "--preset", "hawkmoth-ch5", "--natural-frequency-hz", "1e7"),
                 "--natural-frequency-hz", id="wb-natural-frequency-1e7"),
    pytest.param(_static(*WB, "--preset", "hawkmoth-ch5", "--natural-frequency-hz", "0.2"),
                 "--natural-frequency-hz", id="wb-natural-frequency-ratio-low"),
    pytest.param(_static(*WB, "--preset", "hawkmoth-ch5", "--natural-frequency-hz", "0"),
                 "--natural-frequency-hz", id="wb-natural-frequency-0"),
    pytest.param(_static(*WB, "--preset", "hawkmoth-ch5", "--natural-frequency-hz", "-84.6"),
                 "--natural-frequency-hz", id="wb-natural-frequency-negative"),
    pytest.param(_static(*WB, "--preset", "hawkmoth-ch5", "--natural-frequency-hz", "nan"),
                 "--natural-frequency-hz", id="wb-natural-frequency-nan"),
    pytest.param(_static(*WB, "--preset", "hawkmoth-ch5", "--frequency-hz", "0.5"), "--natural-frequency-hz 84.6",
                 id="wb-preset-mode-vs-low-flapping-frequency"),
    # --- wingbeat: a preset's own FE modes (never another insect's) keep the Φ = f_n / f bounds
    pytest.param(_static(*WB, "--preset", "fruitfly", "--natural-frequency-hz", "2"), "--natural-frequency-hz",
                 id="wb-fruitfly-own-mode-ratio-low"),
    pytest.param(_static(*WB, "--preset", "bumblebee", "--natural-frequency-hz", "1e6"), "--natural-frequency-hz",
                 id="wb-bumblebee-own-mode-ratio-high"),
    pytest.param(_static(*WB, "--preset", "hawkmoth-ch5", "--modes", "2"), "--modes",
                 id="wb-modes-on-table-5-1-modal-data"),
    pytest.param(_static(*WB, "--preset", "fruitfly", "--modes", "2"), "--modes", id="wb-modes-on-rigid-preset"),
    pytest.param(_static(*WB, "--preset", "fruitfly", "--natural-frequency-hz", "600", "--modes", "0"), "--modes",
                 id="wb-modes-0"),
    pytest.param(_static(*WB, "--preset", "fruitfly", "--natural-frequency-hz", "600", "--modes", "13"), "--modes",
                 id="wb-modes-13"),
    # --- wingbeat --wing FILE
    pytest.param(lambda d: [*WB, "--wing", str(d / "missing.toml")], "--wing", id="wb-wing-file-missing"),
    pytest.param(lambda d: [*WB, "--wing", str(d)], "--wing", id="wb-wing-file-is-a-directory"),
    pytest.param(lambda d: [*WB, "--wing", str(_wing_file("[wing]\nname = 'w'\n")(d))], "--wing",
                 id="wb-wing-file-malformed"),
    pytest.param(lambda d: [*WB, "--wing", str(_wing_file(_SHIPPED_WING)(d)), "--preset", "fruitfly"],
                 "--wing and --preset", id="wb-wing-and-preset"),
    pytest.param(lambda d: [*WB, "--wing", str(_wing_file(_SHIPPED_WING)(d)), "--natural-frequency-hz", "1e5"],
                 "--natural-frequency-hz", id="wb-wing-natural-frequency-ratio"),
    # --- wingbeat: damping
    pytest.param(_static(*WB, "--preset", "hawkmoth-ch5", "--damping-ratio", "-0.01"), "--damping-ratio",
                 id="wb-damping-negative"),
    pytest.param(_static(*WB, "--preset", "hawkmoth-ch5", "--damping-ratio", "1e6"), "--damping-ratio",
                 id="wb-damping-huge"),
    pytest.param(_static(*WB, "--preset", "hawkmoth-ch5", "--damping-ratio", "nan"), "--damping-ratio",
                 id="wb-damping-nan"),
    pytest.param(_static(*WB, "--damping-ratio", "0.1"), "--damping-ratio", id="wb-damping-on-rigid-preset"),
    pytest.param(_static(*WB, "--preset", "hawkmoth-ch5", "--rigid", "--damping-ratio", "0.1"), "--damping-ratio",
                 id="wb-damping-with-rigid"),
    pytest.param(_static(*WB, "--rigid", "--natural-frequency-hz", "80"), "--natural-frequency-hz",
                 id="wb-rigid-and-elastic"),
    # --- wingbeat: samples, preset
    pytest.param(_static("wingbeat", "--n-times", "1000000000"), "--n-times", id="wb-n-times-memory"),
    pytest.param(_static("wingbeat", "--n-times", "15"), "--n-times", id="wb-n-times-15"),
    pytest.param(_static("wingbeat", "--n-times", "-1"), "--n-times", id="wb-n-times-negative"),
    pytest.param(_static("wingbeat", "--n-times", "1e3"), "--n-times", id="wb-n-times-not-int"),
    pytest.param(_static(*WB, "--preset", "dragonfly"), "--preset", id="wb-unknown-preset"),
    pytest.param(_static(*WB, "--preset", ""), "--preset", id="wb-empty-preset"),
    # --- modes: sizes, materials, mesh (memory)
    pytest.param(_static(*_modes(span_mm="-5")), "--span-mm", id="modes-span-negative"),
    pytest.param(_static(*_modes(span_mm="nan")), "--span-mm", id="modes-span-nan"),
    pytest.param(_static(*_modes(span_mm="1e300")), "--span-mm", id="modes-span-overflow"),
    pytest.param(_static(*_modes(chord_mm="0")), "--chord-mm", id="modes-chord-0"),
    pytest.param(_static(*_modes(thickness_um="0")), "--thickness-um", id="modes-thickness-0"),
    pytest.param(_static(*_modes(thickness_um="1e-300")), "--thickness-um", id="modes-thickness-underflow"),
    pytest.param(_static(*_modes(thickness_um="5000")), "--thickness-um", id="modes-thick-plate"),
    pytest.param(_static(*_modes(density_kg_m3="1e300")), "--density-kg-m3", id="modes-density-huge"),
    pytest.param(_static(*_modes(youngs_modulus_pa="-1e9")), "--youngs-modulus-pa must", id="modes-E-negative"),
    pytest.param(_static(*_modes(poisson_ratio="0.5")), "--poisson-ratio", id="modes-poisson-0.5"),
    pytest.param(_static(*_modes(modes="0")), "--modes", id="modes-0-modes"),
    pytest.param(_static(*_modes(modes="51")), "--modes", id="modes-51-modes"),
    pytest.param(_static(*_modes(mesh_size_mm="0")), "--mesh-size-mm", id="modes-mesh-0"),
    pytest.param(_static(*_modes(mesh_size_mm="0.001")), "--mesh-size-mm", id="modes-mesh-hundreds-of-GiB"),
    pytest.param(_static(*_modes(span_mm="10000", mesh_size_mm="1")), "--mesh-size-mm", id="modes-long-span-fine-mesh"),
    pytest.param(_static(*_modes(span_mm="10000", chord_mm="0.01", thickness_um="1")), "--mesh-size-mm",
                 id="modes-needle-wing"),
    pytest.param(_static(*_modes(mesh_size_mm="20")), "--mesh-size-mm", id="modes-mesh-too-coarse"),
    pytest.param(_static(*_modes(planform="rectangle", span_mm="10", chord_mm="10", mesh_size_mm="5", modes="50")),
                 "--modes 50 needs a finer mesh", id="modes-more-modes-than-the-mesh-has"),
    pytest.param(_static(*_modes(plot="modes.pdf")), "--plot", id="modes-plot-not-png"),
    pytest.param(_plot_missing_dir, "--plot", id="modes-plot-missing-dir"),
    pytest.param(_plot_is_dir, "--plot", id="modes-plot-is-dir"),
    pytest.param(_static(*[a if a != "semi-ellipse" else "circle" for a in MODES]), "--planform",
                 id="modes-unknown-planform"),
    # --- stage design: the config file
    pytest.param(_static("stage", "design", "--config", "/nonexistent/stage.toml"), "--config",
                 id="stage-config-missing"),
    pytest.param(_config_is_dir, "--config", id="stage-config-is-dir"),
    pytest.param(_static("stage", "design", "--config", os.devnull), "not a regular file", id="stage-config-device"),
    pytest.param(_toml(b"[primary.motor]\nresistance_ohm = 0.7 # 20 \xb0C\n"), "--config", id="stage-config-latin1"),
    pytest.param(_toml(b"\xff\xfe[\x00p\x00"), "not UTF-8", id="stage-config-utf16"),
    pytest.param(_toml("[primary.motor\nname = 1"), "not valid TOML", id="stage-config-not-toml"),
    pytest.param(_toml('[primary.motor]\nname = "RE 40"\n'), "primary.motor.name", id="stage-unknown-motor"),
    pytest.param(_toml('[secondary.gear]\nname = "GP 42"\nratio = 3.7\n'), "secondary.gear.name",
                 id="stage-unknown-gear"),
    pytest.param(_toml("[primary.motor]\nname = 30\n"), "primary.motor.name", id="stage-motor-name-not-string"),
    pytest.param(_toml("[primary.motor]\nresistance_ohm = 1e300\n"), "primary.motor.resistance_ohm",
                 id="stage-resistance-huge"),
    pytest.param(_toml("[primary.drive]\nsample_rate_hz = 1e300\n"), "primary.drive.sample_rate_hz",
                 id="stage-sample-rate-huge"),
    pytest.param(_toml('[[primary.trajectory]]\nname = "slow"\namplitude_deg = 10.0\nfrequency_hz = 1e-300\n'),
                 "primary.trajectory[0].frequency_hz", id="stage-trajectory-frequency-tiny"),
    pytest.param(_toml('[[primary.trajectory]]\nname = "slow"\namplitude_deg = 10.0\nfrequency_hz = 0.02\n'),
                 "primary.trajectory[0].frequency_hz", id="stage-simulation-too-long"),
    pytest.param(_toml('[[primary.trajectory]]\nname = "t"\namplitude_deg = 10.0\n' * 17), "primary.trajectory",
                 id="stage-too-many-trajectories"),
    pytest.param(_toml("[primary.load]\nclamp_inertia_kgm2 = 1e300\n"), "primary.load.clamp_inertia_kgm2",
                 id="stage-inertia-huge"),
    pytest.param(_toml("[primary.load]\nwing_offset_x_m = -1e9\n"), "primary.load.wing_offset_x_m",
                 id="stage-offset-huge"),
    pytest.param(_toml("[primary.design]\ninteger_ratio = 5\n"), "primary.design.integer_ratio",
                 id="stage-unknown-key"),
    pytest.param(_static("stage", "design", "--axis", "tertiary"), "--axis", id="stage-unknown-axis"),
    # --- stage design: the report path (checked before the design runs)
    pytest.param(_static("stage", "design", "--report", "/nonexistent/dir/r.html"), "--report",
                 id="stage-report-missing-dir"),
    pytest.param(_report_is_dir, "--report", id="stage-report-is-dir"),
    pytest.param(_report_under_file, "--report", id="stage-report-under-file"),
    pytest.param(_static("stage", "design", "--report", "/sys/flapopt-report.html"), "--report",
                 id="stage-report-read-only", marks=_read_only_sys),
    pytest.param(lambda d: ["stage", "design", "--report", str(d / ("r" * 300 + ".html"))], "--report",
                 id="stage-report-name-too-long"),
    pytest.param(lambda d: ["stage", "design", "--config", str(d / ("c" * 300 + ".toml"))], "--config",
                 id="stage-config-name-too-long"),
    # --- reproduce
    pytest.param(lambda d: ["reproduce", "--only", "lift", "--out", str(d / ("o" * 300))], "--out",
                 id="reproduce-out-name-too-long"),
    pytest.param(_out_is_file, "--out", id="reproduce-out-is-file"),
    pytest.param(_out_under_file, "--out", id="reproduce-out-under-file"),
    pytest.param(_static("reproduce", "--only", "ch2_analytic", "--out", "/sys/flapopt-out"), "--out",
                 id="reproduce-out-read-only", marks=_read_only_sys),
    pytest.param(_static("reproduce", "--only", "ch2_analytic", "--out", ""), "--out", id="reproduce-out-empty"),
    pytest.param(_static("reproduce", "--only", "nope"), "--only", id="reproduce-unknown-study"),
    pytest.param(_static("reproduce", "--only", ","), "--only", id="reproduce-only-nothing"),
]


def _run(argv: list[str], capsys) -> tuple[int, str, str]:
    try:
        code = main(argv)
    except SystemExit as exc:  # argparse's own errors
        code = exc.code
    cap = capsys.readouterr()
    return code, cap.out, cap.err


def _tree(root: Path) -> dict[str, int]:
    return {str(p.relative_to(root)): (p.stat().st_size if p.is_file() else -1) for p in sorted(root.rglob("*"))}


def test_there_are_enough_cases():
    assert len(CASES) >= 45


@pytest.mark.parametrize(("build", "needle"), CASES)
def test_bad_input_is_one_line_exit_2_and_writes_nothing(build, needle, dirs, capsys):
    root, inputs = dirs
    argv = build(inputs)
    before = _tree(root)
    code, out, err = _run(argv, capsys)
    assert code == 2, (out, err)
    lines = err.splitlines()
    assert len(lines) == 1, err
    assert needle in lines[0]
    assert lines[0].startswith("flapopt")
    assert "Traceback" not in out + err
    assert out == ""
    assert _tree(root) == before  # no output file (nor directory) written


SUBPROCESS = ["no-command", "wb-wing-file-malformed", "wb-natural-frequency-1e7", "modes-mesh-hundreds-of-GiB",
              "stage-config-latin1", "reproduce-out-under-file"]


@pytest.mark.parametrize(("build", "needle"), [c for c in CASES if c.id in SUBPROCESS],
                         ids=[c.id for c in CASES if c.id in SUBPROCESS])
def test_bad_input_from_a_real_process(build, needle, dirs):
    """The same through ``python -m flapopt.cli``: exit 2, one line, no traceback."""
    root, inputs = dirs
    argv = build(inputs)
    before = _tree(root)
    p = subprocess.run([sys.executable, "-m", "flapopt.cli", *argv], capture_output=True, text=True, timeout=120)
    assert p.returncode == 2, p.stderr
    lines = p.stderr.splitlines()
    assert len(lines) == 1 and needle in lines[0], p.stderr
    assert "Traceback" not in p.stdout + p.stderr
    assert _tree(root) == before


# ---------------------------------------------------------------------------------------------
# The error mapping of flapopt/cli/__init__.py: file-system errors and last-resort faults
# ---------------------------------------------------------------------------------------------
@pytest.mark.parametrize(("exc", "code", "words"), [
    (FileNotFoundError(errno.ENOENT, "No such file or directory", "/data/in.toml"), 2, ["'/data/in.toml'", "No such"]),
    (PermissionError(errno.EACCES, "Permission denied", "/root/x"), 2, ["'/root/x'", "Permission denied"]),
    (IsADirectoryError(errno.EISDIR, "Is a directory", "/tmp"), 2, ["'/tmp'", "Is a directory"]),
    (NotADirectoryError(errno.ENOTDIR, "Not a directory", "/etc/hosts/x"), 2, ["'/etc/hosts/x'"]),
    (OSError(errno.EROFS, "Read-only file system", "/usr/x"), 2, ["'/usr/x'", "Read-only"]),
    (OSError(errno.ENAMETOOLONG, "File name too long", "/tmp/" + "a" * 300), 2, ["File name too long"]),
    (OSError(errno.ENOSPC, "No space left on device", "/mnt/full/r.html"), 1, ["'/mnt/full/r.html'", "No space"]),
    (OSError(errno.EIO, "Input/output error", "/mnt/bad"), 1, ["'/mnt/bad'", "Input/output"]),
    (RuntimeError("solver\nexploded\n  deep inside"), 1, ["internal error", "RuntimeError", "solver exploded"]),
    (ZeroDivisionError("float division by zero"), 1, ["internal error", "ZeroDivisionError"]),
    (MemoryError(), 1, ["out of memory"]),
    (KeyboardInterrupt(), 130, ["interrupted"]),
])
def test_escaped_exceptions_become_one_line(monkeypatch, capsys, exc, code, words):
    import flapopt.cli.wingbeat as wb

    def handler(args):
        raise exc

    monkeypatch.setattr(wb, "run", handler)
    assert main(["wingbeat"]) == code
    cap = capsys.readouterr()
    lines = cap.err.splitlines()
    assert len(lines) == 1 and lines[0].startswith("flapopt wingbeat: ")
    for w in words:
        assert w in lines[0]
    assert "Traceback" not in cap.err


def test_a_full_disk_is_a_runtime_fault_exit_1(tmp_path, capsys):
    """/dev/full accepts the open and fails the write with ENOSPC: one line naming the file, exit 1."""
    if not os.path.exists("/dev/full"):
        pytest.skip("needs /dev/full")
    png = tmp_path / "full.png"
    png.symlink_to("/dev/full")
    code, out, err = _run(_modes(mesh_size_mm="4", modes="2", plot=str(png)), capsys)
    assert code == 1
    line, = err.splitlines()
    assert str(png) in line and "No space left" in line
    assert "Traceback" not in out + err


@pytest.mark.skipif(os.geteuid() == 0 if hasattr(os, "geteuid") else True, reason="root ignores permissions")
def test_read_only_directory_for_a_normal_user(tmp_path, capsys):
    ro = tmp_path / "ro"
    ro.mkdir()
    ro.chmod(0o555)
    try:
        code, _, err = _run(["reproduce", "--only", "ch2_analytic", "--out", str(ro / "out")], capsys)
    finally:
        ro.chmod(0o755)
    assert code == 2 and "--out" in err and len(err.splitlines()) == 1


# ---------------------------------------------------------------------------------------------
# Good input: the bounds admit the seed's own values
# ---------------------------------------------------------------------------------------------
@pytest.mark.parametrize("preset", ["hawkmoth-ch4", "hawkmoth-ch5", "bumblebee", "fruitfly"])
def test_every_preset_runs_with_its_defaults(preset, capsys):
    code, out, err = _run(["wingbeat", "--preset", preset, "--json", "--n-times", "64"], capsys)
    assert code == 0, err
    s = json.loads(out)
    assert s["preset"] == preset and all(math.isfinite(v) for v in s["mean_force_inertial_N"])


def test_table_5_2_hover_optimum_and_the_seeds_natural_frequency_bound(capsys):
    """Table 5.2 kinematics; Eq. 5.19's 0…500 Hz bound on ω₁ lies inside the allowed range at 25 Hz."""
    table = ["wingbeat", "--preset", "hawkmoth-ch5", "--roll-amplitude-deg", "59.5", "--pitch-amplitude-deg", "68.7",
             "--pitch-phase-rad", "1.58", "--deviation-amplitude-deg", "-0.47", "--deviation-phase-rad", "6.2",
             "--json", "--n-times", "64"]
    for fn in ("84.6", "500"):
        code, out, err = _run([*table, "--natural-frequency-hz", fn], capsys)
        assert code == 0, err
        assert json.loads(out)["natural_frequency_hz"] == [pytest.approx(float(fn))]


def test_modes_defaults_on_the_seeds_wing(capsys, tmp_path):
    png = tmp_path / "m.png"
    code, out, err = _run([*MODES, "--json", "--plot", str(png)], capsys)
    assert code == 0, err
    res = json.loads(out)
    from flapopt.cli.modes import estimated_elements
    # the pre-meshing estimate that guards memory is close to the mesher's count
    est = estimated_elements("semi-ellipse", 51.9, 23.25, min(51.9, 23.25) / 12)
    assert abs(est - res["n_elements"]) < 0.1 * res["n_elements"]
    assert png.stat().st_size > 1000


def test_every_stage_default_passes_its_own_bounds():
    """Writing every default back as a TOML override (names included) is accepted and changes nothing."""
    import dataclasses

    from flapopt.stage import params

    cfg = params.default_config()
    data = {"targets": {f.metadata["key"]: params.from_si(f.metadata, getattr(cfg.targets, f.name))
                        for f in dataclasses.fields(cfg.targets) if "key" in f.metadata}}
    for ax in (cfg.primary, cfg.secondary):
        table = {}
        for group in ("motor", "gear", "load", "drive", "encoder", "design"):
            part = getattr(ax, group)
            table[group] = {f.metadata.get("key", f.name): (params.from_si(f.metadata, getattr(part, f.name))
                                                            if "key" in f.metadata else getattr(part, f.name))
                            for f in dataclasses.fields(part)}
        table["trajectory"] = [{f.metadata.get("key", f.name): (params.from_si(f.metadata, getattr(t, f.name))
                                                                if "key" in f.metadata else getattr(t, f.name))
                                for f in dataclasses.fields(t)} for t in ax.trajectories]
        data[ax.name] = table
    new = params.apply_overrides(cfg, data)
    for ax_new, ax_old in ((new.primary, cfg.primary), (new.secondary, cfg.secondary)):
        for group in ("motor", "gear", "load", "drive", "encoder", "design"):
            for f in dataclasses.fields(getattr(ax_old, group)):
                a, b = getattr(getattr(ax_new, group), f.name), getattr(getattr(ax_old, group), f.name)
                assert a == pytest.approx(b, rel=1e-12) if isinstance(b, float) else a == b, (group, f.name)


def test_a_catalogue_motor_name_brings_its_values():
    """name = "RE 65" on the primary axis gives the RE 65's values, not the RE 30's under a new name."""
    from flapopt.stage import params

    cfg = params.apply_overrides(params.default_config(), {"primary": {"motor": {"name": "RE 65"}}})
    re65 = params.default_secondary().motor
    assert cfg.primary.motor == re65
    custom = {"name": "my motor", **{k: 1.0 for k in params._numeric_keys(re65)}}
    assert params.apply_overrides(params.default_config(), {"primary": {"motor": custom}}).primary.motor.name == \
        "my motor"


def test_reproduce_creates_a_nested_out_directory(tmp_path, monkeypatch, capsys):
    import flapopt.studies.reproduce as rp

    monkeypatch.setattr(rp, "STUDIES", {"one": ("one", lambda ctx: [rp.Row("one", "x", "a claim", 1.0)])})
    out = tmp_path / "a" / "b" / "c"
    code, _, err = _run(["reproduce", "--only", "one", "--out", str(out), "--no-figures"], capsys)
    assert code == 0, err
    assert (out / "REPRODUCTION.md").is_file()
    assert not [p for p in out.iterdir() if p.name.startswith(".flapopt-write-test")]


def test_reproduce_json_has_null_for_a_value_a_study_could_not_compute(tmp_path, monkeypatch, capsys):
    import flapopt.studies.reproduce as rp

    monkeypatch.setattr(rp, "STUDIES", {"one": ("one", lambda ctx: [rp.Row("one", "x", "a claim", float("nan"))])})
    code, out, err = _run(["reproduce", "--only", "one", "--out", str(tmp_path), "--no-figures", "--json"], capsys)
    assert code == 0, err
    assert "NaN" not in out
    assert json.loads(out)[0]["flapopt"] is None
