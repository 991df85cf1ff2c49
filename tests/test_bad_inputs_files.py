"""Files the user names (issue 20): input files, output paths, sizes, FE imports, scripts, interrupts.

Every refusal must exit with its status (2 bad input, 1 a fault after the input was accepted),
print exactly one line on stderr that names the input or the path, show no traceback, and leave
the folders it was given as they were (nothing written, nothing clobbered, no temporary file).

Device nodes are private: made with ``os.mknod`` inside ``tmp_path`` with the major/minor numbers
of ``/dev/full`` (1, 7), ``/dev/null`` (1, 3) and ``/dev/zero`` (1, 5); the machine's own ``/dev``
is never written to (a case is skipped where such nodes cannot be made or opened, e.g. not root or
a ``nodev`` mount). FIFOs are made with ``os.mkfifo`` and every case that reads one runs in a
subprocess with a timeout, so that a hang fails the test instead of blocking the suite.
"""

from __future__ import annotations

import os
import pathlib
import signal
import stat
import subprocess
import sys
import time
import warnings

import numpy as np
import pytest
from test_bad_inputs import MODES, _run, _tree

from flapopt.errors import InputError

ROOT = pathlib.Path(__file__).resolve().parents[1]
PROBLEMS = ROOT / "problems"
SHIPPED = ROOT / "flapopt" / "data" / "wings" / "hawkmoth-ch5.toml"
WING = SHIPPED.read_text()
THICK = """format = 1
[wing]
name = "thick"
[planform]
kind = "semi-ellipse"
span_mm = 50.0
semi_minor_mm = 10.0
[membrane]
thickness_um = 20000.0
material = "kapton-hn"
[flier]
body_mass_mg = 100000.0
flapping_frequency_hz = 25.0
"""
"""A 20 mm plate on a 20 mm chord (the issue's case): not thin."""


def _stations(n: int) -> str:
    r = np.linspace(0.0, 50.0, n)
    c = 10.0 + 5.0 * np.sin(np.pi * r / 50.0)
    return (f'format = 1\n[wing]\nname = "w"\n[planform]\nkind = "table"\nr_mm = {r.tolist()}\n'
            f'x_le_mm = {(-c / 2).tolist()}\nchord_mm = {c.tolist()}\n[membrane]\nthickness_um = 20.0\n'
            'material = "kapton-hn"\n[flier]\nbody_mass_mg = 1000.0\nflapping_frequency_hz = 25.0\n')


def _write(d: pathlib.Path, name: str, data) -> pathlib.Path:
    p = d / name
    p.write_bytes(data if isinstance(data, bytes) else data.encode())
    return p


def _char_device(path: pathlib.Path, minor: int) -> pathlib.Path:
    """A private character device (major 1) at ``path``; skip where none can be made and opened."""
    try:
        os.mknod(path, stat.S_IFCHR | 0o666, os.makedev(1, minor))
        os.close(os.open(path, os.O_WRONLY))
    except (OSError, AttributeError) as exc:
        if os.path.lexists(path):
            os.unlink(path)
        pytest.skip(f"cannot make a private character device here ({exc})")
    return path


def _is_char_device(path: pathlib.Path) -> bool:
    return stat.S_ISCHR(os.lstat(path).st_mode)


def _one_line(err: str) -> str:
    lines = [ln for ln in err.splitlines() if ln.strip()]
    assert len(lines) == 1, err
    assert "Traceback" not in err
    return lines[0]


# ---------------------------------------------------------------------------------------------
# 1. Input files, through flapopt (in-process): encodings, nesting, TOML slips, plate and size limits
# ---------------------------------------------------------------------------------------------
def _wing_show(name: str, data, *extra: str):
    return lambda d: ["wing", "show", str(_write(d, name, data)), *extra]


def _stage(name: str, data):
    return lambda d: ["stage", "design", "--axis", "primary", "--config", str(_write(d, name, data))]


HOVER = ["hover", "--starts", "1"]
CLI_CASES = [
    pytest.param(_wing_show("u16.toml", WING.encode("utf-16")), ["u16.toml", "UTF-16", "not UTF-8"], id="wing-utf16"),
    pytest.param(_wing_show("latin1.toml", WING.encode() + b"# 20 \xb0C\n"), ["latin1.toml", "line", "0xb0"],
                 id="wing-latin1-comment"),
    pytest.param(_wing_show("deep.toml", WING + "\n[extra]\nx = " + "[" * 20000 + "]" * 20000 + "\n"),
                 ["deep.toml", "nested more than"], id="wing-nested-20000-deep"),
    pytest.param(_wing_show("dup.toml", WING.replace("[clamp]\n", '[clamp]\nkind = "root"\n')),
                 ["dup.toml", "defined twice"], id="wing-duplicate-key"),
    pytest.param(_wing_show("nan.toml", WING.replace("span_mm = 51.9", "span_mm = nan")),
                 ["nan.toml", "[planform] span_mm = nan", "not a finite number"], id="wing-nan"),
    pytest.param(_wing_show("thick.toml", THICK), ["thick.toml:membrane.thickness_um", "not thin"],
                 id="wing-20mm-plate-on-20mm-chord"),
    pytest.param(_wing_show("stations.toml", _stations(100_000)), ["stations.toml:planform.r_mm", "100000", "1000"],
                 id="wing-100000-stations"),
    pytest.param(lambda d: ["wingbeat", "--n-times", "32", "--wing", str(_write(d, "u.toml", WING.encode("utf-16")))],
                 ["--wing", "u.toml", "UTF-16"], id="wingbeat-wing-utf16"),
    pytest.param(lambda d: [*HOVER, "--wing", str(_write(d, "dup.toml", WING + "\n[wing]\nname = 'x'\n"))],
                 ["--wing", "dup.toml", "defined twice"], id="hover-wing-duplicate-table"),
    pytest.param(_stage("deep.toml", "[primary.motor]\nx = " + "[" * 20000 + "]" * 20000 + "\n"),
                 ["--config", "deep.toml", "nested more than"], id="stage-config-nested"),
    pytest.param(_stage("dup.toml", "[primary.motor]\nresistance_ohm = 0.6\nresistance_ohm = 0.7\n"),
                 ["--config", "dup.toml", "defined twice"], id="stage-config-duplicate-key"),
    pytest.param(_stage("nan.toml", "[primary.motor]\nresistance_ohm = nan\n"),
                 ["--config", "[primary.motor] resistance_ohm = nan"], id="stage-config-nan"),
    # --- sizes bounded before any work (named limits; the message shows the value asked for)
    pytest.param(lambda d: [*HOVER, "--wing", str(SHIPPED), "--intervals", "1"], ["--intervals", "2..2000", "1"],
                 id="hover-one-interval"),
    pytest.param(lambda d: [*HOVER, "--wing", str(SHIPPED), "--intervals", "100000"], ["--intervals", "100000"],
                 id="hover-100000-intervals"),
    pytest.param(lambda d: ["wing", "show", str(SHIPPED), "--mesh-size-mm", "0.002"],
                 ["--mesh-size-mm 0.002 mm", "triangles", "20000"], id="wing-show-mesh-2e8-elements"),
    pytest.param(lambda d: [*HOVER, "--wing", str(SHIPPED), "--mesh-size-mm", "0.005"],
                 ["--mesh-size-mm 0.005 mm", "triangles"], id="hover-mesh-9e7-elements"),
    pytest.param(lambda d: ["wingbeat", "--n-times", "32", "--wing", str(SHIPPED), "--mesh-size-mm", "0.005"],
                 ["--mesh-size-mm", "triangles"], id="wingbeat-wing-mesh-9e7-elements"),
    # --- output paths: empty or meaningless values, options that would do nothing
    pytest.param(lambda d: [*HOVER, "--wing", str(SHIPPED), "--out", ""], ["--out", "empty"], id="hover-out-empty"),
    pytest.param(lambda d: [*MODES, "--plot", ""], ["--plot", "empty"], id="modes-plot-empty"),
    pytest.param(lambda d: ["wing", "show", str(SHIPPED), "--figure", " "], ["--figure", "empty"],
                 id="wing-show-figure-blank"),
    pytest.param(lambda d: ["stage", "design", "--report", ""], ["--report", "empty"], id="stage-report-empty"),
    pytest.param(lambda d: ["reproduce", "--list", "--fast"], ["--list", "--fast", "nothing"],
                 id="reproduce-list-with-fast"),
    pytest.param(lambda d: ["reproduce", "--list", "--out", str(d / "o")], ["--list", "--out"],
                 id="reproduce-list-with-out"),
]


@pytest.mark.parametrize(("build", "needles"), CLI_CASES)
def test_bad_file_input_is_one_line_exit_2_and_writes_nothing(build, needles, dirs, capsys):
    root, inputs = dirs
    argv = build(inputs)
    before = _tree(root)
    code, out, err = _run(argv, capsys)
    assert code == 2, (out, err)
    line = _one_line(err)
    assert line.startswith("flapopt")
    for n in needles:
        assert n in line, line
    assert out == ""
    assert _tree(root) == before


def test_the_cases_cover_the_families():
    assert len(CLI_CASES) + len(PROCESS_CASES) + len(FE_CASES) + len(OUTPUT_DEVICE_CASES) >= 40


# ---------------------------------------------------------------------------------------------
# 2. FIFOs and device nodes as inputs, and the problem scripts: real processes with a timeout
# ---------------------------------------------------------------------------------------------
def _fifo(d: pathlib.Path, name: str) -> pathlib.Path:
    p = d / name
    os.mkfifo(p)
    return p


def _zero(d: pathlib.Path, name: str) -> pathlib.Path:
    return _char_device(d / name, 5)  # /dev/zero's numbers: reading it would never end


CLI = [sys.executable, "-m", "flapopt.cli"]
FE_READ = [sys.executable, "-c", (
    "import sys\nfrom flapopt.errors import InputError\nfrom flapopt.fem import io\n"
    "try:\n    getattr(io, sys.argv[1])(sys.argv[2])\n"
    "except InputError as exc:\n    sys.exit(f'fe import: error: {exc}')\n")]
"""A minimal boundary around the FE readers (they have no command): one line, exit 1 on InputError."""


def _abaqus_with_fifo(d: pathlib.Path) -> list[str]:
    folder = d / "abq"
    folder.mkdir()
    _fifo(folder, "Wing_Geometry.txt")
    return [*FE_READ, "read_abaqus_exports", str(folder)]


PROCESS_CASES = [
    pytest.param(lambda d: [*CLI, "wing", "show", str(_fifo(d, "w.toml"))], 2, ["w.toml", "FIFO"], id="wing-fifo"),
    pytest.param(lambda d: [*CLI, "wing", "show", str(_zero(d, "z.toml"))], 2, ["z.toml", "character device"],
                 id="wing-zero-device"),
    pytest.param(lambda d: [*CLI, "hover", "--wing", str(_fifo(d, "w.toml"))], 2, ["--wing", "w.toml", "FIFO"],
                 id="hover-wing-fifo"),
    pytest.param(lambda d: [*CLI, "wingbeat", "--wing", str(_zero(d, "z.toml"))], 2, ["--wing", "character device"],
                 id="wingbeat-wing-zero-device"),
    pytest.param(lambda d: [*CLI, "stage", "design", "--config", str(_fifo(d, "s.toml"))], 2,
                 ["--config", "s.toml", "FIFO"], id="stage-config-fifo"),
    pytest.param(lambda d: [*CLI, "stage", "design", "--config", str(_zero(d, "s.toml"))], 2,
                 ["--config", "character device"], id="stage-config-zero-device"),
    pytest.param(lambda d: [*FE_READ, "read_npz", str(_fifo(d, "m.npz"))], 1, ["m.npz", "FIFO"], id="fe-npz-fifo"),
    pytest.param(lambda d: [*FE_READ, "read_csv", str(_zero(d, "m.csv"))], 1, ["m.csv", "character device"],
                 id="fe-csv-zero-device"),
    pytest.param(_abaqus_with_fifo, 1, ["Wing_Geometry.txt", "FIFO"], id="fe-abaqus-geometry-fifo"),
    # --- the problem scripts: sizes, option names, empty --out, a flier lighter than its wings
    pytest.param(lambda d: [sys.executable, str(PROBLEMS / "hover_power.py"), "--out", ""], 2, ["--out", "empty"],
                 id="hover-power-out-empty"),
    pytest.param(lambda d: [sys.executable, str(PROBLEMS / "trade_study.py"), "--out", ""], 2, ["--out", "empty"],
                 id="trade-study-out-empty"),
    pytest.param(lambda d: [sys.executable, str(PROBLEMS / "hover_power.py"), "--intervals", "100000",
                            "--out", str(d / "out")], 2, ["--intervals", "100000"], id="hover-power-100000-intervals"),
    pytest.param(lambda d: [sys.executable, str(PROBLEMS / "wing_design.py"), "--search-intervals", "1",
                            "--out", str(d / "out")], 2, ["--search-intervals", "got 1"],
                 id="wing-design-search-intervals-1"),
    pytest.param(lambda d: [sys.executable, str(PROBLEMS / "wing_design.py"), "--mesh-size-mm", "0.005",
                            "--out", str(d / "out")], 2, ["--mesh-size-mm 0.005 mm", "triangles"],
                 id="wing-design-huge-mesh"),
    pytest.param(lambda d: [sys.executable, str(PROBLEMS / "wing_design.py"), "--out", str(d / "out"), "--wing",
                            str(_write(d, "light.toml", WING.replace("body_mass_mg = 1648.0", "body_mass_mg = 50.0")))],
                 2, ["--wing", "light.toml", "must exceed its two wings"], id="wing-design-flier-lighter-than-wings"),
    pytest.param(lambda d: [sys.executable, str(PROBLEMS / "wing_design.py"), "--out", str(d / "out"), "--wing",
                            str(_fifo(d, "w.toml"))], 2, ["--wing", "FIFO"], id="wing-design-wing-fifo"),
]


@pytest.mark.parametrize(("build", "code", "needles"), PROCESS_CASES)
def test_special_files_and_scripts_in_a_real_process(build, code, needles, tmp_path):
    argv = build(tmp_path)
    before = _tree(tmp_path)
    p = subprocess.run(argv, capture_output=True, text=True, timeout=120, cwd=tmp_path)
    assert p.returncode == code, p.stderr
    line = _one_line(p.stderr)
    for n in needles:
        assert n in line, line
    assert _tree(tmp_path) == before  # not even the --out folder


# ---------------------------------------------------------------------------------------------
# 3. FE import: masses, magnitudes (no overflow warning first), the thin-plate limit on every path
# ---------------------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def plate():
    from flapopt.fem.plate import modal_analysis, triangle_planform

    return modal_analysis(triangle_planform(0.06, 0.02), thickness=0.4e-3, density=2700.0, youngs_modulus=69e9,
                          poisson_ratio=0.33, n_modes=2, mesh_size=6e-3)


def _npz_with(d, modes, **changes):
    from flapopt.fem.io import write_npz

    z = dict(np.load(write_npz(d / "good.npz", modes)))
    z.update(changes)
    np.savez(d / "bad.npz", **z)
    return "read_npz", d / "bad.npz"


def _csv_with(d, modes, edit):
    from flapopt.fem.io import write_csv

    lines = write_csv(d / "m.csv", modes).read_text().splitlines()
    lines = edit(lines)
    (d / "m.csv").write_text("\n".join(lines) + "\n")
    return "read_csv", d / "m.csv"


def _csv_row(i: int, col: int, value: str):
    def edit(lines):
        row = lines[3 + i].split(",")
        row[col] = value
        lines[3 + i] = ",".join(row)
        return lines
    return edit


FE_CASES = [
    pytest.param(lambda d, m: _npz_with(d, m, nodal_mass_kg=-m.nodal_mass), ["nodal_mass_kg", "entry 0", "not > 0"],
                 id="npz-negative-masses"),
    pytest.param(lambda d, m: _npz_with(d, m, nodal_mass_kg=np.r_[0.0, m.nodal_mass[1:]]),
                 ["nodal_mass_kg", "entry 0", "nodal mass 0 kg", "not > 0"], id="npz-one-zero-mass"),
    pytest.param(lambda d, m: _csv_with(d, m, _csv_row(4, 3, "-1e-6")), ["m.csv, line 8", "-1e-06 kg", "not > 0"],
                 id="csv-negative-mass"),
    pytest.param(lambda d, m: _npz_with(d, m, mode_shapes=m.nodal_shape * 1e200), ["mode shapes", "out of range"],
                 id="npz-huge-mode-values"),
    pytest.param(lambda d, m: _csv_with(d, m, _csv_row(2, 4, "1e250")), ["line 6", "1e+250", "out of range"],
                 id="csv-huge-mode-value"),
    pytest.param(lambda d, m: _npz_with(d, m, nodes_m=m.points * 1e120), ["node coordinates", "out of range"],
                 id="npz-huge-coordinates"),
]


@pytest.mark.parametrize(("make", "needles"), FE_CASES)
def test_fe_import_refuses_before_any_arithmetic(make, needles, plate, tmp_path):
    """One line naming the file and the entry; no numpy overflow warning on the way (warnings are errors)."""
    from flapopt.fem import io

    reader, path = make(tmp_path, plate)
    before = _tree(tmp_path)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        with pytest.raises(InputError) as exc:
            getattr(io, reader)(path)
    msg = str(exc.value)
    assert "\n" not in msg and str(path) in msg
    for n in needles:
        assert n in msg, msg
    assert _tree(tmp_path) == before


@pytest.mark.parametrize("path", ["modal_analysis", "wing_file", "wing_fe", "design_box"])
def test_the_thin_plate_limit_is_one_check_on_every_path(path, tmp_path):
    """20 mm on a 20 mm chord: refused by the library, the wing-file loader, the FE of a definition and a
    design box alike, with flapopt modes' limit (THIN_PLATE_RATIO)."""
    from flapopt.cli.modes import MAX_THICKNESS_RATIO
    from flapopt.model.wing import THIN_PLATE_RATIO

    assert MAX_THICKNESS_RATIO == THIN_PLATE_RATIO
    with pytest.raises(InputError, match="not thin"):
        if path == "modal_analysis":
            from flapopt.fem.plate import modal_analysis, rectangle_planform

            modal_analysis(rectangle_planform(0.05, 0.02), thickness=0.02, density=1000.0, youngs_modulus=1e9)
        elif path == "wing_file":
            from flapopt.model.wing_file import loads_wing_definition

            loads_wing_definition(THICK, source="thick.toml")
        else:
            import dataclasses

            from flapopt.model.presets import preset_definition

            d = preset_definition("hawkmoth-ch5")
            if path == "wing_fe":
                from flapopt.fem.wing_modes import wing_fe

                thick = dataclasses.replace(d, membrane=dataclasses.replace(d.membrane, thickness=0.02))
                wing_fe(thick)
            else:
                from flapopt.fem.design_map import DesignBox

                DesignBox({"membrane_thickness": (1e-5, 0.02)}).full(d)


def test_the_mesh_limit_is_shared_and_checked_before_meshing():
    from flapopt.cli.modes import MAX_ELEMENTS as CLI_MAX
    from flapopt.fem.mesh import MAX_ELEMENTS, mesh_planform
    from flapopt.fem.plate import rectangle_planform

    assert CLI_MAX == MAX_ELEMENTS
    # 2e9 triangles: meshing would ask for terabytes (a MemoryError, not this message)
    with pytest.raises(InputError, match=r"mesh size h 0.001 mm .* ≈ 2.31e\+09 triangles, more than the 20000"):
        mesh_planform(rectangle_planform(0.05, 0.02), 1e-6)


# ---------------------------------------------------------------------------------------------
# 4. Output paths: devices and symlinks written through, never replaced; a full device is exit 1
# ---------------------------------------------------------------------------------------------
QUICK_MODES = [*MODES, "--mesh-size-mm", "4", "--modes", "2"]


def _full(d):
    return _char_device(d / "full.png", 7)


def _null(d):
    return _char_device(d / "null.png", 3)


OUTPUT_DEVICE_CASES = [
    pytest.param(lambda d: [*QUICK_MODES, "--plot", str(_full(d))], 1, "full.png", id="modes-plot-full-device"),
    pytest.param(lambda d: ["wing", "show", str(SHIPPED), "--modes", "1", "--mesh-size-mm", "6", "--figure",
                            str(_full(d))], 1, "full.png", id="wing-show-figure-full-device"),
    pytest.param(lambda d: [*QUICK_MODES, "--plot", str(_null(d))], 0, "null.png", id="modes-plot-null-device"),
]


@pytest.mark.parametrize(("build", "code", "name"), OUTPUT_DEVICE_CASES)
def test_a_device_target_is_written_through_never_replaced(build, code, name, dirs, capsys):
    root, inputs = dirs
    argv = build(inputs)
    before = _tree(root)
    got, out, err = _run(argv, capsys)
    assert got == code, err
    if code:
        line = _one_line(err)
        assert name in line and "No space left" in line and "failed" in line
    else:
        assert err == ""
    assert _is_char_device(inputs / name)  # still the device, not a regular file
    assert _tree(root) == before  # no temporary file left beside it


def test_a_symlink_to_stdout_prints_the_figure(tmp_path):
    """``--plot link.png`` with link.png -> /dev/stdout: the PNG arrives on stdout, the link stays a link."""
    link = tmp_path / "link.png"
    link.symlink_to("/dev/stdout")
    p = subprocess.run([*CLI, *QUICK_MODES, "--plot", str(link)], capture_output=True, timeout=120, cwd=tmp_path)
    assert p.returncode == 0, p.stderr
    assert b"\x89PNG\r\n\x1a\n" in p.stdout
    assert link.is_symlink() and sorted(q.name for q in tmp_path.iterdir()) == ["link.png"]


def test_a_symlink_to_a_file_keeps_the_link_and_replaces_the_file_whole(tmp_path, capsys):
    target = tmp_path / "real.png"
    target.write_bytes(b"old")
    link = tmp_path / "link.png"
    link.symlink_to(target)
    code, _, err = _run([*QUICK_MODES, "--plot", str(link)], capsys)
    assert code == 0, err
    assert link.is_symlink() and target.read_bytes().startswith(b"\x89PNG")
    assert sorted(q.name for q in tmp_path.iterdir()) == ["link.png", "real.png"]


def test_library_writers_on_a_full_device_raise_naming_the_path(plate, tmp_path):
    from flapopt.fem.io import write_csv
    from flapopt.model.presets import preset_definition
    from flapopt.model.wing_file import write_wing_definition

    full = _char_device(tmp_path / "full", 7)
    for write in (lambda: write_csv(full, plate), lambda: write_wing_definition(preset_definition("bumblebee"), full)):
        with pytest.raises(OSError, match="No space left") as exc:
            write()
        assert exc.value.filename == str(full)
        assert _is_char_device(full)
    assert sorted(q.name for q in tmp_path.iterdir()) == ["full"]


# ---------------------------------------------------------------------------------------------
# 5. Interrupts at the boundary: one line, 128 + signal number, nothing left behind
# ---------------------------------------------------------------------------------------------
def _default_sigint():  # a background shell may have SIGINT ignored; Python then never raises it
    signal.signal(signal.SIGINT, signal.SIG_DFL)


INTERRUPTS = [
    pytest.param([sys.executable, str(PROBLEMS / "hover_power.py"), "--intervals", "1000", "--starts", "1000",
                  "--no-plots"], signal.SIGINT, id="hover-power-sigint"),
    pytest.param([sys.executable, str(PROBLEMS / "hover_power.py"), "--intervals", "1000", "--starts", "1000",
                  "--no-plots"], signal.SIGTERM, id="hover-power-sigterm"),
    pytest.param([*CLI, "hover", "--wing", str(SHIPPED), "--intervals", "1000", "--starts", "1000"], signal.SIGTERM,
                 id="flapopt-hover-sigterm"),
]


@pytest.mark.parametrize(("argv", "sig"), INTERRUPTS)
def test_an_interrupt_is_one_line_and_the_conventional_status(argv, sig, tmp_path):
    """Signalled once the run has made its output folder (the solves are under way, a long grid)."""
    out = tmp_path / "out"
    p = subprocess.Popen([*argv, "--out", str(out)], cwd=tmp_path, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                         text=True, preexec_fn=_default_sigint)
    try:
        deadline = time.monotonic() + 120
        while not out.exists() and p.poll() is None and time.monotonic() < deadline:
            time.sleep(0.05)
        assert p.poll() is None, p.communicate()[1]
        time.sleep(0.5)
        p.send_signal(sig)
        _, err = p.communicate(timeout=120)
    finally:
        if p.poll() is None:
            p.kill()
    assert p.returncode == 128 + sig, err
    line = _one_line(err)
    assert f"interrupted ({signal.Signals(sig).name})" in line
    assert not out.exists()  # the folder the run created, and what it wrote, are gone
