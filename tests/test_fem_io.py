"""Import/export of nodal FE modal data (flapopt.fem.io): round trips and malformed files."""

from __future__ import annotations

import math

import numpy as np
import pytest

from flapopt.errors import InputError
from flapopt.fem.io import (
    read_abaqus_exports,
    read_csv,
    read_npz,
    write_abaqus_exports,
    write_csv,
    write_npz,
)
from flapopt.fem.plate import modal_analysis, triangle_planform


@pytest.fixture(scope="module")
def wing():
    """A small built-in result: triangular aluminium wing, 3 modes, Argyris."""
    return modal_analysis(triangle_planform(0.06, 0.02), thickness=0.4e-3, density=2700.0, youngs_modulus=69e9,
                          poisson_ratio=0.33, n_modes=3, mesh_size=5e-3)


def _same(imp, r):
    np.testing.assert_allclose(imp.natural_frequency, r.natural_frequency, rtol=1e-14)
    np.testing.assert_allclose(imp.points, r.points, rtol=0, atol=0)
    np.testing.assert_allclose(imp.nodal_mass, r.nodal_mass, rtol=0, atol=0)
    np.testing.assert_allclose(imp.nodal_shape, r.nodal_shape, rtol=0, atol=0)
    scale = np.abs(r.a_nodal).max()  # same sums in another order: round-off relative to |a|
    np.testing.assert_allclose(imp.a, r.a_nodal, rtol=1e-13, atol=1e-14 * scale)
    np.testing.assert_allclose(imp.b, r.b_nodal, rtol=1e-13, atol=1e-14 * scale)
    np.testing.assert_allclose(imp.nodal_strain, r.nodal_strains(), rtol=0, atol=0)


def test_abaqus_round_trip(wing, tmp_path):
    d = write_abaqus_exports(tmp_path / "abq", wing)
    imp = read_abaqus_exports(d)
    _same(imp, wing)
    # into the model core's ModalData: Eq. 2.15 a_k, strains at chosen nodes (the script's `node`)
    md = imp.to_modal_data(strain_nodes=[1, 5])
    ref = wing.to_modal_data(consistent=False, strain_points=wing.points[[0, 4]])
    np.testing.assert_allclose(md.natural_frequency, ref.natural_frequency, rtol=1e-14)
    np.testing.assert_allclose(md.a, ref.a, rtol=1e-13, atol=1e-14 * np.abs(ref.a).max())
    np.testing.assert_allclose(md.b, ref.b, rtol=1e-13, atol=1e-14 * np.abs(ref.a).max())
    np.testing.assert_allclose(md.strain_points, ref.strain_points)
    # point evaluation at a vertex vs the nodal Hessian dofs: equal up to the Argyris basis round-off
    np.testing.assert_allclose(md.modal_strain, ref.modal_strain, rtol=1e-6, atol=1e-9 * np.abs(ref.modal_strain).max())


def test_abaqus_shuffled_nodes_commas_and_frequency_argument(wing, tmp_path):
    d = write_abaqus_exports(tmp_path / "abq", wing)
    lines = (d / "Mode2.txt").read_text().splitlines()
    (d / "Mode2.txt").write_text("** reordered report\n" + "\n".join(lines[::-1]) + "\n")
    geo = (d / "Wing_Geometry.txt").read_text().replace(", ", ",")
    (d / "Wing_Geometry.txt").write_text(geo)
    (d / "Frequencies.txt").unlink()
    imp = read_abaqus_exports(d, natural_frequency_hz=wing.natural_frequency_hz)
    np.testing.assert_allclose(imp.nodal_shape, wing.nodal_shape, rtol=0, atol=0)
    with pytest.raises(InputError, match="Frequencies.txt"):
        read_abaqus_exports(d)


def test_abaqus_units_and_no_strains(wing, tmp_path):
    d = write_abaqus_exports(tmp_path / "abq", wing, include_strains=False)
    mm = tmp_path / "mm"
    mm.mkdir()
    for f in d.iterdir():
        (mm / f.name).write_text(f.read_text())
    geo = np.loadtxt(d / "Wing_Geometry.txt", delimiter=",")
    geo[:, 1:3] *= 1e3
    np.savetxt(mm / "Wing_Geometry.txt", geo, delimiter=", ", fmt=["%d", "%.17g", "%.17g", "%.17g"])
    imp = read_abaqus_exports(mm, length_scale=1e-3)
    np.testing.assert_allclose(imp.points, wing.points, rtol=1e-14, atol=1e-18)
    assert imp.nodal_strain is None
    with pytest.raises(InputError, match="no modal strains"):
        imp.to_modal_data(strain_nodes=[1])


def test_npz_and_csv_round_trip(wing, tmp_path):
    for write, read, name in ((write_npz, read_npz, "m.npz"), (write_csv, read_csv, "m.csv")):
        p = write(tmp_path / name, wing)
        _same(read(p), wing)


def _export(wing, tmp_path):
    return write_abaqus_exports(tmp_path / "abq", wing)


def _edit(path, line_no, new):
    lines = path.read_text().splitlines()
    lines[line_no - 1] = new
    path.write_text("\n".join(lines) + "\n")


@pytest.mark.parametrize(("fname", "line", "text", "match"), [
    ("Mode1.txt", 3, "3 0.1 0.2", r"Mode1.txt, line 3: 3 columns, expected 6"),
    ("Mode2.txt", 4, "4 abc 0 0 0 0", r"Mode2.txt, line 4: non-numeric field 'abc'"),
    ("Nodal_Mass.txt", 2, "2 nan", r"Nodal_Mass.txt, line 2: NaN"),
    ("Wing_Geometry.txt", 5, "1, 0.0, 0.0, 0.", r"Wing_Geometry.txt, line 5: node 1 appears twice"),
    ("Mode3.txt", 2, "2.5 0 0 0 0 0", r"Mode3.txt, line 2: node label 2.5"),
])
def test_malformed_abaqus_files(wing, tmp_path, fname, line, text, match):
    d = _export(wing, tmp_path)
    _edit(d / fname, line, text)
    with pytest.raises(InputError, match=match):
        read_abaqus_exports(d)


def test_node_count_and_label_mismatch(wing, tmp_path):
    d = _export(wing, tmp_path)
    lines = (d / "Nodal_Mass.txt").read_text().splitlines()
    (d / "Nodal_Mass.txt").write_text("\n".join(lines[:-1]) + "\n")
    with pytest.raises(InputError, match="Nodal_Mass.txt: .* nodes, but .*Wing_Geometry.txt has .* mismatch"):
        read_abaqus_exports(d)
    d = write_abaqus_exports(tmp_path / "abq2", wing)
    n = len(wing.points)
    _edit(d / "Mode1.txt", n, f"{n + 100} 0 0 0 0 0")
    with pytest.raises(InputError, match=rf"Mode1.txt: node {n} of .* is missing, line {n} has node {n + 100}"):
        read_abaqus_exports(d)


def test_not_mass_normalised(wing, tmp_path):
    d = _export(wing, tmp_path)
    # ABAQUS's default normalisation (max displacement = 1) instead of the mass matrix
    tab = np.loadtxt(d / "Mode1.txt")
    tab[:, 1] /= np.abs(tab[:, 1]).max()
    np.savetxt(d / "Mode1.txt", tab, fmt="%.17g")
    with pytest.raises(InputError, match="mode 1 is not mass-normalised"):
        read_abaqus_exports(d)
    assert read_abaqus_exports(d, normalisation_tolerance=None).n_modes == 3


def test_missing_files(tmp_path):
    with pytest.raises(InputError, match="Wing_Geometry.txt: file not found"):
        read_abaqus_exports(tmp_path)
    with pytest.raises(InputError, match="file not found"):
        read_npz(tmp_path / "none.npz")
    with pytest.raises(InputError, match="file not found"):
        read_csv(tmp_path / "none.csv")


def test_malformed_npz_and_csv(wing, tmp_path):
    p = write_npz(tmp_path / "m.npz", wing)
    z = dict(np.load(p))
    bad = dict(z, mode_shapes=z["mode_shapes"].copy())
    bad["mode_shapes"][3, 1] = np.nan
    np.savez(tmp_path / "nan.npz", **bad)
    with pytest.raises(InputError, match=r"nan.npz, key 'mode_shapes', entry \[3, 1\]: NaN"):
        read_npz(tmp_path / "nan.npz")
    np.savez(tmp_path / "short.npz", **dict(z, nodal_mass_kg=z["nodal_mass_kg"][:-1]))
    with pytest.raises(InputError, match="node count mismatch"):
        read_npz(tmp_path / "short.npz")
    np.savez(tmp_path / "nokey.npz", **{k: v for k, v in z.items() if k != "nodes_m"})
    with pytest.raises(InputError, match="key 'nodes_m' missing"):
        read_npz(tmp_path / "nokey.npz")

    c = write_csv(tmp_path / "m.csv", wing)
    lines = c.read_text().splitlines()
    lines[5] = lines[5].replace(lines[5].split(",")[2], "x", 1)
    (tmp_path / "bad.csv").write_text("\n".join(lines) + "\n")
    with pytest.raises(InputError, match=r"bad.csv, line 6: non-numeric field 'x'"):
        read_csv(tmp_path / "bad.csv")
    lines = c.read_text().splitlines()
    lines[4] = ",".join(lines[4].split(",")[:-1])
    (tmp_path / "cols.csv").write_text("\n".join(lines) + "\n")
    with pytest.raises(InputError, match=r"cols.csv, line 5: .* columns, header has"):
        read_csv(tmp_path / "cols.csv")
    lines = [ln for ln in c.read_text().splitlines() if "natural_frequency_hz" not in ln]
    (tmp_path / "nofreq.csv").write_text("\n".join(lines) + "\n")
    with pytest.raises(InputError, match="natural_frequency_hz"):
        read_csv(tmp_path / "nofreq.csv")


def test_script_layout_reads_the_seed_columns(tmp_path):
    """A hand-made export in the Appendix C layout: column 2 = U3, column 5 = ε_y."""
    d = tmp_path / "hand"
    d.mkdir()
    (d / "Wing_Geometry.txt").write_text("1, 0.0, 0.01, 0.\n2, 0.01, 0.02, 0.\n3, -0.01, 0.03, 0.\n")
    (d / "Nodal_Mass.txt").write_text("1 -0.1\n2 -0.2\n3 -0.3\n")
    phi = np.array([1.0, 1.5, 1.2])
    phi /= math.sqrt(np.sum(np.array([0.1, 0.2, 0.3]) * phi**2))
    rows = [f"{i + 1} {float(phi[i])!r} 9.9 {10 * i} {100 + i} {-5.0 * i}" for i in range(3)]
    (d / "Mode1.txt").write_text("\n".join(rows) + "\n")
    imp = read_abaqus_exports(d, natural_frequency_hz=[20.0])
    np.testing.assert_allclose(imp.nodal_mass, [0.1, 0.2, 0.3])
    np.testing.assert_allclose(imp.nodal_strain[0, :, 1], [100, 101, 102])
    np.testing.assert_allclose(imp.a[0], [np.sum(phi * np.array([0.0, 0.01, -0.01]) * [0.1, 0.2, 0.3]),
                                          np.sum(phi * np.array([0.01, 0.02, 0.03]) * [0.1, 0.2, 0.3])])
    md = imp.to_modal_data(strain_nodes=[2])
    np.testing.assert_allclose(md.modal_strain[0, 0], [10.0, 101.0, -5.0])
    assert md.natural_frequency[0] == pytest.approx(2 * math.pi * 20.0)
