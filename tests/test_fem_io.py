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


# ---------------------------------------------------------------------------------------------
# holes closed for issue 12: every one of these used to load silently or raise a traceback
# ---------------------------------------------------------------------------------------------
def test_abaqus_gap_in_the_mode_numbering_is_refused(wing, tmp_path):
    """Mode1, Mode3 and no Mode2 used to load one mode silently."""
    d = _export(wing, tmp_path)
    (d / "Mode2.txt").unlink()
    with pytest.raises(InputError, match=r"Mode2.txt: file not found, but .*Mode3.txt exists"):
        read_abaqus_exports(d)
    # asking for the one mode explicitly is a choice, not a silent loss
    assert read_abaqus_exports(d, n_modes=1).n_modes == 1


def test_abaqus_frequency_count_must_match_the_mode_files(wing, tmp_path):
    d = _export(wing, tmp_path)
    (d / "Frequencies.txt").write_text((d / "Frequencies.txt").read_text() + "5000.0\n")
    with pytest.raises(InputError, match=r"Frequencies.txt: 4 frequencies for 3 mode files"):
        read_abaqus_exports(d)
    assert read_abaqus_exports(d, n_modes=3).n_modes == 3  # n_modes given: the extra line is for a mode left out


def test_abaqus_duplicated_mode_file_is_refused(wing, tmp_path):
    d = _export(wing, tmp_path)
    (d / "Mode3.txt").write_text((d / "Mode2.txt").read_text())
    with pytest.raises(InputError, match="modes 2 and 3 have the same shape"):
        read_abaqus_exports(d)
    with pytest.raises(InputError, match="modes 2 and 3 have the same shape"):
        read_abaqus_exports(d, normalisation_tolerance=None)


def test_abaqus_modes_that_are_not_mass_orthogonal_are_refused(wing, tmp_path):
    d = _export(wing, tmp_path)
    # mode 2 replaced by (phi_1 + phi_2)/sqrt(2): still unit mass norm, but overlaps mode 1
    t1, t2 = np.loadtxt(d / "Mode1.txt"), np.loadtxt(d / "Mode2.txt")
    t2[:, 1:] = (t1[:, 1:] + t2[:, 1:]) / math.sqrt(2.0)
    np.savetxt(d / "Mode2.txt", t2, fmt=["%d"] + ["%.17g"] * (t2.shape[1] - 1))
    with pytest.raises(InputError, match="modes 1 and 2 are not mass-orthogonal"):
        read_abaqus_exports(d)


@pytest.mark.parametrize(("edit", "match"), [
    (lambda d: (d / "Mode1.txt").write_bytes(b"1 0.5 0.5 0 0 0\n2 0.\xb0 0 0 0 0\n"), r"Mode1.txt, line 2: not UTF-8"),
    (lambda d: (d / "Mode1.txt").write_text(""), r"Mode1.txt: no data lines"),
    (lambda d: (d / "Mode1.txt").write_text("** only a comment\n\n"), r"Mode1.txt: no data lines"),
    (lambda d: (d / "Nodal_Mass.txt").write_text("\n".join(
        f"{ln.split()[0]} 0.0" for ln in (d / "Nodal_Mass.txt").read_text().splitlines()) + "\n"),
     "nodal masses are all zero"),
    (lambda d: (d / "Mode1.txt").write_text("\n".join(
        f"{ln.split()[0]} 0 0 0 0 0" for ln in (d / "Mode1.txt").read_text().splitlines()) + "\n"),
     "mode 1 is zero at every node"),
    (lambda d: (d / "Frequencies.txt").write_text("0\n0\n0\n"), r"Frequencies.txt, line 1: frequency must be > 0"),
    (lambda d: (d / "Mode2.txt").write_text("x" * 10_000 + "\n"), r"non-numeric field 'x{40}…'"),
])
def test_malformed_abaqus_exports_more(wing, tmp_path, edit, match):
    d = _export(wing, tmp_path)
    edit(d)
    with pytest.raises(InputError, match=match):
        read_abaqus_exports(d, normalisation_tolerance=None)


def test_abaqus_non_utf8_in_a_comment_is_harmless_and_a_bom_is_dropped(wing, tmp_path):
    d = _export(wing, tmp_path)
    data = (d / "Mode1.txt").read_bytes()
    (d / "Mode1.txt").write_bytes(b"\xef\xbb\xbf** exported at 20 \xb0C (Latin-1)\n" + data)
    _same(read_abaqus_exports(d), wing)


@pytest.mark.parametrize(("kwargs", "match"), [
    (dict(length_scale=0.0), "length_scale must be a finite number > 0"),
    (dict(mass_scale=-1.0), "mass_scale must be a finite number > 0"),
    (dict(mass_scale=float("nan")), "mass_scale"),
    (dict(n_modes=0), "n_modes must be None or an integer >= 1"),
    (dict(n_modes=1.5), "n_modes"),
    (dict(columns={"w": 1}), r"columns\['w'\] must be a 1-based column >= 2"),
    (dict(columns={"u3": 2}), "columns: unknown key 'u3'"),
    (dict(columns={"eps_y": 4}), "distinct columns"),
    (dict(normalisation_tolerance=-0.1), "normalisation_tolerance"),
    (dict(natural_frequency_hz=["a", "b", "c"]), "natural_frequency_hz must be 3 positive numbers"),
    (dict(natural_frequency_hz=[1.0, float("nan"), 3.0]), "natural_frequency_hz must be 3 positive numbers"),
])
def test_abaqus_reader_arguments_are_checked(wing, tmp_path, kwargs, match):
    d = _export(wing, tmp_path)
    with pytest.raises(InputError, match=match):
        read_abaqus_exports(d, **kwargs)


def test_abaqus_directory_must_exist(tmp_path):
    with pytest.raises(InputError, match="directory not found"):
        read_abaqus_exports(tmp_path / "nowhere")
    (tmp_path / "f").write_text("x")
    with pytest.raises(InputError, match="not a directory"):
        read_abaqus_exports(tmp_path / "f")


def _npz(tmp_path, wing, name="bad.npz", **changes):
    z = dict(np.load(write_npz(tmp_path / "good.npz", wing)))
    z.update(changes)
    z = {k: v for k, v in z.items() if v is not None}
    np.savez(tmp_path / name, **z)
    return tmp_path / name


@pytest.mark.parametrize(("changes", "match"), [
    (lambda z: dict(natural_frequency_rad_s=np.zeros(3)), "natural frequency of mode 1 is 0 Hz"),
    (lambda z: dict(natural_frequency_rad_s=-z["natural_frequency_rad_s"]), "natural frequency of mode 1"),
    (lambda z: dict(natural_frequency_rad_s=np.r_[z["natural_frequency_rad_s"][:2], np.inf]),
     r"key 'natural_frequency_rad_s', entry \[2\]: NaN or infinite"),
    (lambda z: dict(labels=np.array([{"a": 1}, None, 3], dtype=object)), r"key 'labels': object \(pickled\) array"),
    (lambda z: dict(labels=np.array(["bending", "torsion"])), r"key 'labels': shape \(2,\), expected \(3,\)"),
    (lambda z: dict(damping_ratio=np.array([0.01, 0.02])), r"key 'damping_ratio': shape \(2,\), expected \(3,\)"),
    (lambda z: dict(damping_ratio=np.array([0.01, -0.02, 0.0])), "damping ratio of mode 2 is -0.02"),
    (lambda z: dict(node_labels=np.r_[1, 1, np.arange(3, z["nodes_m"].shape[0] + 1)]), "node 1 appears twice"),
    (lambda z: dict(node_labels=z["nodes_m"][:, 0]), r"key 'node_labels': dtype float64 but integers"),
    (lambda z: dict(mode_shapes=z["mode_shapes"][:, :2]), r"key 'mode_shapes': shape \(\d+, 2\), expected"),
    (lambda z: dict(mode_shapes=z["mode_shapes"].astype(complex)), "key 'mode_shapes': dtype complex128"),
    (lambda z: dict(nodes_m=z["nodes_m"].astype(str)), "key 'nodes_m': dtype <U"),
    (lambda z: dict(nodes_m=z["nodes_m"][:, :1]), r"key 'nodes_m': shape \(\d+, 1\), expected \(\*, 2\)"),
    (lambda z: dict(nodal_mass_kg=np.zeros_like(z["nodal_mass_kg"])), "nodal masses are all zero"),
    (lambda z: dict(mode_shapes=z["mode_shapes"][:, [0, 0, 2]]), "modes 1 and 2 have the same shape"),
    (lambda z: dict(nodal_strain=z["nodal_strain"][:, :, :2]), r"key 'nodal_strain': shape"),
])
def test_malformed_npz_more(wing, tmp_path, changes, match):
    z = dict(np.load(write_npz(tmp_path / "good.npz", wing)))
    p = _npz(tmp_path, wing, **changes(z))
    with pytest.raises(InputError, match=match):
        read_npz(p)


def test_npz_that_is_not_an_archive(wing, tmp_path):
    np.save(tmp_path / "a.npy", wing.nodal_shape)
    with pytest.raises(InputError, match=r"a single array \(.npy\), not an .npz archive"):
        read_npz(tmp_path / "a.npy")
    (tmp_path / "t.npz").write_text("hello")
    with pytest.raises(InputError, match="not a readable .npz file"):
        read_npz(tmp_path / "t.npz")
    (tmp_path / "e.npz").write_bytes(b"")
    with pytest.raises(InputError, match="not a readable .npz file"):
        read_npz(tmp_path / "e.npz")
    with pytest.raises(InputError, match="is a directory"):
        read_npz(tmp_path)


def _csv_lines(wing, tmp_path):
    return write_csv(tmp_path / "good.csv", wing).read_text().splitlines()


@pytest.mark.parametrize(("edit", "match"), [
    (lambda ls: [ls[0], "# natural_frequency_hz: 0, 0, 0"] + ls[2:], r"all must be > 0"),
    (lambda ls: [ls[0], "# natural_frequency_hz: nan, 1, 2"] + ls[2:], r"line 2: NaN or infinite natural_frequency_hz"),
    (lambda ls: ls[:2] + ["# natural_frequency_hz: 1, 2, 3"] + ls[2:], r"line 3: a second '# natural_frequency_hz:'"),
    (lambda ls: ls[:2] + ["# damping_ratio: 0.01, -1, 0"] + ls[2:], "damping ratio of mode 2 is -1"),
    (lambda ls: ls[:2] + ["# damping_ratio: inf, 0, 0"] + ls[2:], "NaN or infinite damping_ratio"),
    (lambda ls: ls[:2] + [ls[2].replace("phi_2", "phi_7")] + ls[3:], r"column 'phi_2' missing but 'phi_7' present"),
    (lambda ls: ls[:2] + [ls[2].replace("phi_2", "phi_1")] + ls[3:], r"column 'phi_1' appears twice"),
    (lambda ls: ls[:2] + [ls[2].replace("x_m", "x_mm")] + ls[3:], r"header lacks column\(s\) x_m"),
    (lambda ls: ls[:2] + [ls[2] + ",z_m"] + [r + ",0" for r in ls[3:]], "unknown column 'z_m'"),
    (lambda ls: ls[:2] + [ls[2].replace("eps_y_3", "eps_y_4")] + ls[3:], "column 'eps_y_4' belongs to no mode"),
    (lambda ls: ls[:2] + [",".join(c for c in ls[2].split(",") if c != "gamma_xy_2")]
     + [",".join(v for i, v in enumerate(r.split(",")) if ls[2].split(",")[i] != "gamma_xy_2") for r in ls[3:]],
     "strain column 'gamma_xy_2' missing"),
    (lambda ls: ls[:3] + [ls[3]] + ls[3:], "appears twice"),
    (lambda ls: ls[:3], "no header or no data rows"),
    (lambda ls: [], "no header or no data rows"),
])
def test_malformed_csv_more(wing, tmp_path, edit, match):
    (tmp_path / "bad.csv").write_text("\n".join(edit(_csv_lines(wing, tmp_path))) + "\n")
    with pytest.raises(InputError, match=match):
        read_csv(tmp_path / "bad.csv")


def test_csv_non_utf8_and_binary_files(wing, tmp_path):
    lines = _csv_lines(wing, tmp_path)
    data = "\n".join(lines).encode()
    (tmp_path / "latin.csv").write_bytes(data.replace(b"node,", b"n\xf6de,", 1))
    with pytest.raises(InputError, match=r"latin.csv, line 3: not UTF-8 text \(byte 0xf6 at column 2\)"):
        read_csv(tmp_path / "latin.csv")
    with open(tmp_path / "zip.csv", "wb") as fh:  # an archive under a .csv name
        np.savez(fh, a=np.arange(3))
    with pytest.raises(InputError, match=r"zip.csv, line \d+: not UTF-8"):
        read_csv(tmp_path / "zip.csv")


def test_to_modal_data_arguments_are_checked(wing, tmp_path):
    imp = read_npz(write_npz(tmp_path / "m.npz", wing))
    with pytest.raises(InputError, match="damping_ratio must be one number or 3 numbers"):
        imp.to_modal_data(damping_ratio=[0.01, 0.02])
    with pytest.raises(InputError, match="damping_ratio"):
        imp.to_modal_data(damping_ratio=-0.1)
    with pytest.raises(InputError, match="strain node 1.5 is not an integer"):
        imp.to_modal_data(strain_nodes=[1.5])
    assert imp.to_modal_data(damping_ratio=0.02).damping_ratio.tolist() == [0.02] * 3
