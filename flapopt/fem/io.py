"""Import and export of nodal FE modal results (seed Appendix C, Eq. 2.15–2.16).

Three layouts, all read into :class:`ImportedModes` and from there into the model core's
:class:`flapopt.model.wing.ModalData`:

ABAQUS text exports (what the Appendix C Matlab script loads), one directory:

``Wing_Geometry.txt``
    ``node, x, y, z`` per line (the ``*Node`` block of the ``.inp`` file).
``Nodal_Mass.txt``
    ``node, RF3``: reaction force at each node with every DOF fixed under a unit downward
    *gravity* load, i.e. the nodal mass dm_i; the absolute value is taken (script line 150).
``Mode1.txt``, ``Mode2.txt``, …
    ``node, U3, …`` per line: column 2 is the mass-normalised out-of-plane modal displacement
    (script line 156), column 5 the modal strain ε_y (script line 162). The seed does not say
    what the other columns are; by default ε_x and γ_xy are read from columns 4 and 6 (the
    ABAQUS shell order E11, E22, E12 around ε_y = E22 in column 5) and column 3 is ignored.
    Files with only two columns carry no strains. Pass ``columns=`` to change the map.
``Frequencies.txt`` (flapopt's addition; the script types ω_k in by hand, line 72)
    one natural frequency in Hz per line; or pass ``natural_frequency_hz=``.

Separators may be commas and/or blanks; lines starting with ``**`` or ``#`` are comments.
Units: SI (m, kg) unless ``length_scale`` / ``mass_scale`` say otherwise (ABAQUS has none).

NPZ (``numpy.savez``)
    ``nodes_m`` (N, 2), ``nodal_mass_kg`` (N,), ``mode_shapes`` (N, n) in 1/√kg,
    ``natural_frequency_rad_s`` (n,); optional ``node_labels`` (N,) int, ``damping_ratio``
    (n,), ``nodal_strain`` (n, N, 3) in 1/(√kg·m), ``labels`` (n,) str.

CSV (one file)
    Comment lines ``# natural_frequency_hz: f1, f2, …`` (required) and
    ``# damping_ratio: z1, …`` (optional), then a header row
    ``node,x_m,y_m,nodal_mass_kg,phi_1,…,phi_n`` optionally followed by
    ``eps_x_1,eps_y_1,gamma_xy_1,…`` for every mode, then one row per node.

Malformed input (missing columns, node count or label mismatch, non-numeric fields, NaN or
infinite values, modes that are not mass-normalised) raises :class:`InputError` naming the
file, the line and the problem.
"""

from __future__ import annotations

import dataclasses
import math
import os
import re
from pathlib import Path

import numpy as np

from flapopt.errors import InputError
from flapopt.model.wing import ModalData, rotate_90

__all__ = ["ImportedModes", "read_abaqus_exports", "write_abaqus_exports", "read_npz", "write_npz",
           "read_csv", "write_csv", "DEFAULT_COLUMNS"]

DEFAULT_COLUMNS = {"w": 2, "eps_x": 4, "eps_y": 5, "gamma_xy": 6}
"""1-based columns of the ``ModeK.txt`` files (the Matlab script's indices)."""

_SPLIT = re.compile(r"[,\s]+")


@dataclasses.dataclass(frozen=True)
class ImportedModes:
    """Nodal modal data of an external FE model (Eq. 2.15–2.16).

    Attributes
    ----------
    node_labels : array (N,) int
    points : array (N, 2)
        Node (x, y) in the wing frame (m).
    nodal_mass : array (N,)
        dm_i (kg).
    nodal_shape : array (N, n)
        φ_{i,k} (1/√kg), normalised to the mass (Eq. 2.9).
    natural_frequency : array (n,)
        ω_k (rad/s).
    nodal_strain : array (n, N, 3) or None
        (ε_x, ε_y, γ_xy) per unit modal amplitude (1/(√kg·m)).
    damping_ratio : array (n,)
    labels : tuple of str
    source : str
    """

    node_labels: np.ndarray
    points: np.ndarray
    nodal_mass: np.ndarray
    nodal_shape: np.ndarray
    natural_frequency: np.ndarray
    nodal_strain: np.ndarray | None = None
    damping_ratio: np.ndarray | None = None
    labels: tuple = ()
    source: str = ""

    @property
    def n_modes(self) -> int:
        return int(self.natural_frequency.size)

    @property
    def a(self) -> np.ndarray:
        """a_k = Σ_i φ_{i,k} (x_i, y_i) dm_i (Eq. 2.15), (n, 2), √kg·m."""
        w = self.nodal_mass[:, None] * self.points
        return self.nodal_shape.T @ w

    @property
    def b(self) -> np.ndarray:
        """b_k = Σ_i φ_{i,k} (−y_i, x_i) dm_i (Eq. 2.16) = a_k rotated by +90°, √kg·m."""
        return rotate_90(self.a)

    @property
    def mass_norm(self) -> np.ndarray:
        """Σ_i φ_{i,k}² dm_i (n,): ≈ 1 for mass-normalised modes (lumped-mass estimate)."""
        return np.einsum("i,ik->k", self.nodal_mass, self.nodal_shape**2)

    def to_modal_data(self, *, strain_nodes=None, damping_ratio=None) -> ModalData:
        """:class:`~flapopt.model.wing.ModalData` with a_k by Eq. 2.15 and strains at ``strain_nodes``.

        Parameters
        ----------
        strain_nodes : sequence of int, optional
            Node *labels* where the modal strains are wanted (the script's ``node``); default
            none.
        damping_ratio : float or array (n,), optional
            Overrides the stored ζ_k (default 0).
        """
        z = damping_ratio if damping_ratio is not None else (
            self.damping_ratio if self.damping_ratio is not None else 0.0)
        pts = eps = None
        if strain_nodes is not None:
            if self.nodal_strain is None:
                raise InputError(f"{self.source}: the files carry no modal strains")
            idx = []
            lookup = {int(v): i for i, v in enumerate(self.node_labels)}
            for lab in np.atleast_1d(strain_nodes):
                if int(lab) not in lookup:
                    raise InputError(f"{self.source}: strain node {int(lab)} is not in the model")
                idx.append(lookup[int(lab)])
            pts = self.points[idx]
            eps = self.nodal_strain[:, idx, :]
        return ModalData(natural_frequency=self.natural_frequency,
                         damping_ratio=np.broadcast_to(np.asarray(z, dtype=float), (self.n_modes,)).copy(),
                         a=self.a, strain_points=pts, modal_strain=eps, labels=tuple(self.labels),
                         source=self.source)


# ---------------------------------------------------------------------------------------------
# text parsing
# ---------------------------------------------------------------------------------------------
def _read_table(path: Path, min_cols: int) -> tuple[np.ndarray, np.ndarray]:
    """Numeric rows of a text export → (array (rows, cols), 1-based line numbers)."""
    if not path.is_file():
        raise InputError(f"{path}: file not found")
    rows, lines, ncol = [], [], None
    with open(path, encoding="utf-8", errors="replace") as fh:
        for ln, raw in enumerate(fh, start=1):
            s = raw.strip()
            if not s or s.startswith("**") or s.startswith("#"):
                continue
            fields = [f for f in _SPLIT.split(s) if f]
            try:
                vals = [float(f) for f in fields]
            except ValueError:
                bad = next(f for f in fields if not _is_float(f))
                raise InputError(f"{path}, line {ln}: non-numeric field {bad!r}") from None
            if not all(math.isfinite(v) for v in vals):
                raise InputError(f"{path}, line {ln}: NaN or infinite value")
            if ncol is None:
                ncol = len(vals)
                if ncol < min_cols:
                    raise InputError(f"{path}, line {ln}: {ncol} columns, at least {min_cols} needed")
            elif len(vals) != ncol:
                raise InputError(f"{path}, line {ln}: {len(vals)} columns, expected {ncol} as on the first line")
            rows.append(vals)
            lines.append(ln)
    if not rows:
        raise InputError(f"{path}: no data lines")
    return np.array(rows), np.array(lines)


def _is_float(s: str) -> bool:
    try:
        float(s)
        return True
    except ValueError:
        return False


def _labels(path: Path, table: np.ndarray, lines: np.ndarray) -> np.ndarray:
    lab = table[:, 0]
    bad = np.nonzero(lab != np.round(lab))[0]
    if bad.size:
        raise InputError(f"{path}, line {lines[bad[0]]}: node label {float(lab[bad[0]]):g} is not an integer")
    lab = lab.astype(np.int64)
    _, first, counts = np.unique(lab, return_index=True, return_counts=True)
    if np.any(counts > 1):
        j = np.nonzero(counts > 1)[0][0]
        dup = np.nonzero(lab == lab[first[j]])[0][1]
        raise InputError(f"{path}, line {lines[dup]}: node {lab[dup]} appears twice")
    return lab


def _align(ref_path: Path, ref: np.ndarray, path: Path, lab: np.ndarray, lines: np.ndarray) -> np.ndarray:
    """Row order of ``lab`` matching ``ref``; clear error on count or label mismatch."""
    if lab.size != ref.size:
        raise InputError(f"{path}: {lab.size} nodes, but {ref_path} has {ref.size} (node count mismatch)")
    pos = {int(v): i for i, v in enumerate(lab)}
    missing = [int(v) for v in ref if int(v) not in pos]
    if missing:
        extra = [i for i, v in enumerate(lab) if v not in set(ref.tolist())]
        where = f", line {lines[extra[0]]} has node {lab[extra[0]]}" if extra else ""
        raise InputError(f"{path}: node {missing[0]} of {ref_path} is missing{where}")
    return np.array([pos[int(v)] for v in ref])


def _check_normalised(source: str, norm: np.ndarray, tol: float | None) -> None:
    if tol is None:
        return
    bad = np.nonzero(np.abs(norm - 1.0) > tol)[0]
    if bad.size:
        k = int(bad[0])
        raise InputError(f"{source}: mode {k + 1} is not mass-normalised (sum phi^2 dm = {norm[k]:.4g}, "
                         f"expected 1 +- {tol:g}); select 'normalize with respect to mass matrix' (Sec. 2.3.1)")


def read_abaqus_exports(directory, *, natural_frequency_hz=None, n_modes: int | None = None,
                        columns: dict | None = None, length_scale: float = 1.0, mass_scale: float = 1.0,
                        normalisation_tolerance: float | None = 0.5) -> ImportedModes:
    """Read the Appendix C text exports from ``directory`` (see the module notes).

    Parameters
    ----------
    directory : path
    natural_frequency_hz : sequence of float, optional
        ω_k/2π (Hz); default read from ``Frequencies.txt``.
    n_modes : int, optional
        Number of ``ModeK.txt`` files to read; default all consecutive ones from ``Mode1.txt``.
    columns : dict, optional
        1-based columns in the mode files, keys ``w``, ``eps_x``, ``eps_y``, ``gamma_xy``
        (default :data:`DEFAULT_COLUMNS`).
    length_scale, mass_scale : float
        Multiply coordinates by ``length_scale`` to get m and masses by ``mass_scale`` to get kg;
        mode shapes scale by 1/√mass_scale, strains by 1/(√mass_scale · length_scale).
    normalisation_tolerance : float or None
        Raise if |Σ φ² dm − 1| exceeds it for any mode (None: no check).

    Returns
    -------
    ImportedModes
    """
    d = Path(directory)
    cols = dict(DEFAULT_COLUMNS, **(columns or {}))
    gpath, mpath = d / "Wing_Geometry.txt", d / "Nodal_Mass.txt"
    geo, gl = _read_table(gpath, 3)
    labels = _labels(gpath, geo, gl)
    xy = geo[:, 1:3] * length_scale
    mas, ml = _read_table(mpath, 2)
    order = _align(gpath, labels, mpath, _labels(mpath, mas, ml), ml)
    dm = np.abs(mas[order, 1]) * mass_scale
    if n_modes is None:
        n_modes = 0
        while (d / f"Mode{n_modes + 1}.txt").is_file():
            n_modes += 1
    if n_modes < 1:
        raise InputError(f"{d}: no Mode1.txt found")
    shapes, strains = [], []
    for k in range(1, n_modes + 1):
        p = d / f"Mode{k}.txt"
        tab, tl = _read_table(p, cols["w"])
        o = _align(gpath, labels, p, _labels(p, tab, tl), tl)
        tab = tab[o]
        shapes.append(tab[:, cols["w"] - 1] / math.sqrt(mass_scale))
        need = max(cols["eps_x"], cols["eps_y"], cols["gamma_xy"])
        if tab.shape[1] >= need:
            strains.append(np.stack([tab[:, cols[c] - 1] for c in ("eps_x", "eps_y", "gamma_xy")], axis=1)
                           / (math.sqrt(mass_scale) * length_scale))
        elif tab.shape[1] > cols["w"]:
            raise InputError(f"{p}, line {tl[0]}: {tab.shape[1]} columns, strains need {need}")
    if strains and len(strains) != n_modes:
        raise InputError(f"{d}: some mode files carry strains and some do not")
    if natural_frequency_hz is None:
        fpath = d / "Frequencies.txt"
        if not fpath.is_file():
            raise InputError(f"{d}: give natural_frequency_hz or a Frequencies.txt (one value in Hz per line)")
        ft, fl = _read_table(fpath, 1)
        f = ft[:, -1]
        if f.size < n_modes:
            raise InputError(f"{fpath}: {f.size} frequencies for {n_modes} modes")
        if np.any(f <= 0):
            raise InputError(f"{fpath}, line {fl[np.argmax(f <= 0)]}: frequency must be > 0")
        f = f[:n_modes]
    else:
        f = np.asarray(natural_frequency_hz, dtype=float).ravel()
        if f.size != n_modes or not np.all(np.isfinite(f)) or np.any(f <= 0):
            raise InputError(f"natural_frequency_hz must be {n_modes} positive numbers, got {f.tolist()}")
    out = ImportedModes(node_labels=labels, points=xy, nodal_mass=dm, nodal_shape=np.stack(shapes, axis=1),
                        natural_frequency=2.0 * math.pi * f,
                        nodal_strain=np.stack(strains, axis=0) if strains else None,
                        source=f"ABAQUS text exports in {d}")
    _check_normalised(str(d), out.mass_norm, normalisation_tolerance)
    return out


def _fmt(v) -> str:
    return repr(float(v))


def write_abaqus_exports(directory, modes, *, include_strains: bool = True) -> Path:
    """Write a :class:`~flapopt.fem.PlateModes` or :class:`ImportedModes` in the Appendix C layout.

    Mode files get ``node, U3, |U3|, E11, E22, E12`` (column 3 a placeholder so that ε_y sits
    in column 5 as the seed's script reads it). Returns the directory.
    """
    d = Path(directory)
    os.makedirs(d, exist_ok=True)
    labels = getattr(modes, "node_labels", None)
    n_nodes = modes.points.shape[0]
    labels = np.arange(1, n_nodes + 1) if labels is None else labels
    strains = None
    if include_strains:
        strains = modes.nodal_strains() if hasattr(modes, "nodal_strains") else modes.nodal_strain
    with open(d / "Wing_Geometry.txt", "w") as fh:
        for lab, (x, y) in zip(labels, modes.points, strict=True):
            fh.write(f"{int(lab)}, {_fmt(x)}, {_fmt(y)}, 0.\n")
    with open(d / "Nodal_Mass.txt", "w") as fh:
        for lab, m in zip(labels, modes.nodal_mass, strict=True):
            fh.write(f"{int(lab)} {_fmt(-m)}\n")  # a reaction to a downward load is negative
    for k in range(modes.n_modes):
        with open(d / f"Mode{k + 1}.txt", "w") as fh:
            for i, lab in enumerate(labels):
                w = modes.nodal_shape[i, k]
                row = [str(int(lab)), _fmt(w)]
                if strains is not None:
                    row += [_fmt(abs(w))] + [_fmt(v) for v in strains[k, i]]
                fh.write(" ".join(row) + "\n")
    with open(d / "Frequencies.txt", "w") as fh:
        for w in modes.natural_frequency:
            fh.write(_fmt(w / (2.0 * math.pi)) + "\n")
    return d


# ---------------------------------------------------------------------------------------------
# NPZ and CSV
# ---------------------------------------------------------------------------------------------
def write_npz(path, modes) -> Path:
    """Write the NPZ layout of the module notes (from PlateModes or ImportedModes)."""
    strains = modes.nodal_strains() if hasattr(modes, "nodal_strains") else modes.nodal_strain
    data = dict(nodes_m=modes.points, nodal_mass_kg=modes.nodal_mass, mode_shapes=modes.nodal_shape,
                natural_frequency_rad_s=modes.natural_frequency,
                labels=np.array(list(modes.labels) or [""] * modes.n_modes))
    if strains is not None:
        data["nodal_strain"] = strains
    if getattr(modes, "node_labels", None) is not None:
        data["node_labels"] = modes.node_labels
    np.savez(path, **data)
    return Path(path)


def read_npz(path, *, normalisation_tolerance: float | None = 0.5) -> ImportedModes:
    """Read the NPZ layout of the module notes."""
    p = Path(path)
    if not p.is_file():
        raise InputError(f"{p}: file not found")
    try:
        z = np.load(p, allow_pickle=False)
    except Exception as exc:  # noqa: BLE001 - any unreadable file is bad input
        raise InputError(f"{p}: not a readable .npz file ({exc})") from exc

    def get(key, ndim, required=True):
        if key not in z.files:
            if required:
                raise InputError(f"{p}: key {key!r} missing (has {', '.join(z.files)})")
            return None
        v = z[key]
        if key != "labels":
            try:
                v = np.asarray(v, dtype=float)
            except ValueError as exc:
                raise InputError(f"{p}, key {key!r}: non-numeric data") from exc
            if not np.all(np.isfinite(v)):
                bad = np.argwhere(~np.isfinite(v))[0].tolist()
                raise InputError(f"{p}, key {key!r}, entry {bad}: NaN or infinite value")
        if v.ndim != ndim:
            raise InputError(f"{p}, key {key!r}: expected {ndim} dimensions, got shape {v.shape}")
        return v

    xy = get("nodes_m", 2)
    dm = get("nodal_mass_kg", 1)
    phi = get("mode_shapes", 2)
    w = get("natural_frequency_rad_s", 1)
    n_nodes, n = xy.shape[0], w.size
    if xy.shape[1] != 2:
        raise InputError(f"{p}, key 'nodes_m': shape {xy.shape}, expected (N, 2)")
    if dm.shape != (n_nodes,):
        raise InputError(f"{p}, key 'nodal_mass_kg': {dm.size} nodes, 'nodes_m' has {n_nodes} (node count mismatch)")
    if phi.shape != (n_nodes, n):
        raise InputError(f"{p}, key 'mode_shapes': shape {phi.shape}, expected ({n_nodes}, {n})")
    eps = get("nodal_strain", 3, required=False)
    if eps is not None and eps.shape != (n, n_nodes, 3):
        raise InputError(f"{p}, key 'nodal_strain': shape {eps.shape}, expected ({n}, {n_nodes}, 3)")
    lab = get("node_labels", 1, required=False)
    lab = np.arange(1, n_nodes + 1) if lab is None else lab.astype(np.int64)
    names = z["labels"].tolist() if "labels" in z.files else []
    zeta = get("damping_ratio", 1, required=False)
    out = ImportedModes(node_labels=lab, points=xy, nodal_mass=np.abs(dm), nodal_shape=phi, natural_frequency=w,
                        nodal_strain=eps, damping_ratio=zeta, labels=tuple(s for s in names) if any(names) else (),
                        source=str(p))
    _check_normalised(str(p), out.mass_norm, normalisation_tolerance)
    return out


def write_csv(path, modes) -> Path:
    """Write the CSV layout of the module notes."""
    strains = modes.nodal_strains() if hasattr(modes, "nodal_strains") else modes.nodal_strain
    n = modes.n_modes
    labels = getattr(modes, "node_labels", None)
    labels = np.arange(1, modes.points.shape[0] + 1) if labels is None else labels
    head = ["node", "x_m", "y_m", "nodal_mass_kg"] + [f"phi_{k + 1}" for k in range(n)]
    if strains is not None:
        head += [f"{c}_{k + 1}" for k in range(n) for c in ("eps_x", "eps_y", "gamma_xy")]
    with open(path, "w") as fh:
        fh.write("# flapopt modal data, SI units; phi in 1/sqrt(kg), strains in 1/(sqrt(kg) m)\n")
        freqs = ", ".join(_fmt(w / (2 * math.pi)) for w in modes.natural_frequency)
        fh.write(f"# natural_frequency_hz: {freqs}\n")
        fh.write(",".join(head) + "\n")
        for i, lab in enumerate(labels):
            row = [str(int(lab)), _fmt(modes.points[i, 0]), _fmt(modes.points[i, 1]), _fmt(modes.nodal_mass[i])]
            row += [_fmt(v) for v in modes.nodal_shape[i]]
            if strains is not None:
                row += [_fmt(v) for k in range(n) for v in strains[k, i]]
            fh.write(",".join(row) + "\n")
    return Path(path)


def read_csv(path, *, normalisation_tolerance: float | None = 0.5) -> ImportedModes:
    """Read the CSV layout of the module notes."""
    p = Path(path)
    if not p.is_file():
        raise InputError(f"{p}: file not found")
    meta, header, rows, lines = {}, None, [], []
    with open(p, encoding="utf-8", errors="replace") as fh:
        for ln, raw in enumerate(fh, start=1):
            s = raw.strip()
            if not s:
                continue
            if s.startswith("#"):
                m = re.match(r"#\s*(natural_frequency_hz|damping_ratio)\s*:\s*(.*)$", s)
                if m:
                    try:
                        meta[m.group(1)] = np.array([float(v) for v in _SPLIT.split(m.group(2).strip()) if v])
                    except ValueError:
                        raise InputError(f"{p}, line {ln}: non-numeric {m.group(1)}") from None
                continue
            fields = [f.strip() for f in s.split(",")]
            if header is None:
                header = fields
                need = ["node", "x_m", "y_m", "nodal_mass_kg", "phi_1"]
                miss = [c for c in need if c not in header]
                if miss:
                    raise InputError(f"{p}, line {ln}: header lacks column(s) {', '.join(miss)}")
                continue
            if len(fields) != len(header):
                raise InputError(f"{p}, line {ln}: {len(fields)} columns, header has {len(header)}")
            try:
                vals = [float(f) for f in fields]
            except ValueError:
                bad = next(f for f in fields if not _is_float(f))
                raise InputError(f"{p}, line {ln}: non-numeric field {bad!r}") from None
            if not all(math.isfinite(v) for v in vals):
                col = header[next(i for i, v in enumerate(vals) if not math.isfinite(v))]
                raise InputError(f"{p}, line {ln}: NaN or infinite value in column {col!r}")
            rows.append(vals)
            lines.append(ln)
    if header is None or not rows:
        raise InputError(f"{p}: no header or no data rows")
    if "natural_frequency_hz" not in meta:
        raise InputError(f"{p}: missing '# natural_frequency_hz: ...' line")
    tab = np.array(rows)
    col = {c: i for i, c in enumerate(header)}
    n = 0
    while f"phi_{n + 1}" in col:
        n += 1
    f = meta["natural_frequency_hz"]
    if f.size != n or np.any(f <= 0):
        raise InputError(f"{p}: {f.size} natural frequencies for {n} mode columns (all must be > 0)")
    lab = _labels(p, tab[:, [col["node"]]], np.array(lines))
    eps = None
    if "eps_x_1" in col:
        try:
            eps = np.stack([np.stack([tab[:, col[f"{c}_{k + 1}"]] for c in ("eps_x", "eps_y", "gamma_xy")], axis=1)
                            for k in range(n)], axis=0)
        except KeyError as exc:
            raise InputError(f"{p}: strain column {exc.args[0]!r} missing") from None
    zeta = meta.get("damping_ratio")
    if zeta is not None and zeta.size != n:
        raise InputError(f"{p}: {zeta.size} damping ratios for {n} modes")
    out = ImportedModes(node_labels=lab, points=tab[:, [col["x_m"], col["y_m"]]],
                        nodal_mass=np.abs(tab[:, col["nodal_mass_kg"]]),
                        nodal_shape=tab[:, [col[f"phi_{k + 1}"] for k in range(n)]],
                        natural_frequency=2 * math.pi * f, nodal_strain=eps, damping_ratio=zeta, source=str(p))
    _check_normalised(str(p), out.mass_norm, normalisation_tolerance)
    return out
