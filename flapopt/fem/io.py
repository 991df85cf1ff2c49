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

Malformed input raises :class:`InputError` naming the file, the line (or NPZ key) and the
problem: missing, empty, unreadable or non-UTF-8 files (a non-UTF-8 byte is tolerated in comment
lines only; a UTF-16 file is refused), a FIFO or a device given as a file (read through
:mod:`flapopt.inputs`: refused before reading, never a hang); in NPZ and CSV files a nodal mass
that is not > 0 (they give the mass itself; ABAQUS's ``RF3`` is a reaction whose absolute value
is taken); any |value| above :data:`MAX_MAGNITUDE`, checked before any arithmetic;
missing, duplicated or unknown columns; node count or label mismatch; duplicated
node labels; non-numeric fields; NaN or infinite values; a gap in the mode numbering
(``Mode1.txt``, ``Mode3.txt`` without ``Mode2.txt``, or ``phi_1, phi_3``); a frequency count
that does not match the mode count; non-positive natural frequencies; negative damping ratios;
a zero total mass; a mode shape that is zero everywhere or repeats another; modes that are not
mass-normalised or not mass-orthogonal (lumped-mass estimate, ``normalisation_tolerance``); in
NPZ files also a ``.npy`` array instead of an archive, pickled (object) arrays, non-numeric
dtypes and shapes that do not fit together.
"""

from __future__ import annotations

import dataclasses
import io
import math
import os
import re
from pathlib import Path

import numpy as np

from flapopt.errors import InputError
from flapopt.inputs import read_input_bytes, strip_bom
from flapopt.model.wing import ModalData, rotate_90
from flapopt.outputs import write_output, write_text_output

__all__ = ["ImportedModes", "read_abaqus_exports", "write_abaqus_exports", "read_npz", "write_npz",
           "read_csv", "write_csv", "DEFAULT_COLUMNS"]

DEFAULT_COLUMNS = {"w": 2, "eps_x": 4, "eps_y": 5, "gamma_xy": 6}
"""1-based columns of the ``ModeK.txt`` files (the Matlab script's indices)."""

MAX_MAGNITUDE = 1e100
"""Largest |value| read from an FE export (coordinates, masses, mode shapes, strains, after the
scales). Checked before any arithmetic: the mass-normalisation check forms Σ φ² dm, which for
values below this stays finite for up to 10⁶ nodes (10²⁰⁰ · 10¹⁰⁰ · 10⁶ < 1.8 · 10³⁰⁸) instead of
overflowing with a numpy warning; no FE model in SI units comes near it."""

SCALE_RANGE = (1e-30, 1e30)
"""Allowed ``length_scale`` and ``mass_scale`` (a unit conversion, not a computation)."""

MAX_NPZ_BYTES = 512 * 1024 * 1024
"""Largest NPZ archive read (it is read into memory whole; 10⁵ nodes × 20 modes with strains ≈ 65 MB)."""

_SPLIT = re.compile(r"[,\s]+")
_META = re.compile(r"#\s*(natural_frequency_hz|damping_ratio)\s*:\s*(.*)$")
_MODE_FILE = re.compile(r"Mode(\d+)\.txt$")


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
        try:
            z = np.asarray(z, dtype=float)
        except (TypeError, ValueError):
            raise InputError(f"damping_ratio must be a number or {self.n_modes} numbers, got {z!r}") from None
        if z.size not in (1, self.n_modes) or not np.all(np.isfinite(z)) or np.any(z < 0):
            raise InputError(f"damping_ratio must be one number or {self.n_modes} numbers, finite and >= 0, "
                             f"got {z.tolist()}")
        pts = eps = None
        if strain_nodes is not None:
            if self.nodal_strain is None:
                raise InputError(f"{self.source}: the files carry no modal strains")
            idx = []
            lookup = {int(v): i for i, v in enumerate(self.node_labels)}
            for lab in np.atleast_1d(strain_nodes):
                if isinstance(lab, str | bytes) or not _is_integer(lab):
                    raise InputError(f"{self.source}: strain node {lab} is not an integer node label")
                if int(lab) not in lookup:
                    raise InputError(f"{self.source}: strain node {int(lab)} is not in the model")
                idx.append(lookup[int(lab)])
            pts = self.points[idx]
            eps = self.nodal_strain[:, idx, :]
        return ModalData(natural_frequency=self.natural_frequency,
                         damping_ratio=np.broadcast_to(z.ravel(), (self.n_modes,)).copy(),
                         a=self.a, strain_points=pts, modal_strain=eps, labels=tuple(self.labels),
                         source=self.source)


# ---------------------------------------------------------------------------------------------
# text parsing
# ---------------------------------------------------------------------------------------------
def _check_file(path: Path) -> None:
    if path.is_dir():
        raise InputError(f"{path}: is a directory, not a file")
    if not os.path.lexists(path):
        raise InputError(f"{path}: file not found")


def _text_lines(path: Path):
    """(1-based line number, text) of a text file, read under the rules of :mod:`flapopt.inputs`.

    Only a regular file is read (a FIFO or a device is refused before reading); a UTF-16/32
    byte-order mark is refused, a UTF-8 one dropped. Decoded as UTF-8 line by line, so a Latin-1
    degree sign in a comment line does no harm while one in a data line is reported with its line,
    not misread.
    """
    _check_file(path)
    data = strip_bom(str(path), read_input_bytes("FE export", path))
    for ln, raw in enumerate(data.splitlines(), start=1):
        try:
            yield ln, raw.decode("utf-8")
        except UnicodeDecodeError as exc:
            if raw.lstrip().startswith((b"**", b"#")) and not _META.match(raw.decode("utf-8", errors="replace")):
                continue
            raise InputError(f"{path}, line {ln}: not UTF-8 text (byte 0x{raw[exc.start]:02x} at column "
                             f"{exc.start + 1})") from None


def _short(field: str) -> str:
    return repr(field if len(field) <= 40 else field[:40] + "…")


def _read_table(path: Path, min_cols: int) -> tuple[np.ndarray, np.ndarray]:
    """Numeric rows of a text export → (array (rows, cols), 1-based line numbers)."""
    rows, lines, ncol = [], [], None
    for ln, raw in _text_lines(path):
        s = raw.strip()
        if not s or s.startswith("**") or s.startswith("#"):
            continue
        fields = [f for f in _SPLIT.split(s) if f]
        try:
            vals = [float(f) for f in fields]
        except ValueError:
            bad = next(f for f in fields if not _is_float(f))
            raise InputError(f"{path}, line {ln}: non-numeric field {_short(bad)}") from None
        if not all(math.isfinite(v) for v in vals):
            raise InputError(f"{path}, line {ln}: NaN or infinite value")
        big = next((v for v in vals if abs(v) > MAX_MAGNITUDE), None)
        if big is not None:
            raise InputError(f"{path}, line {ln}: value {big:g} is out of range (|value| <= {MAX_MAGNITUDE:g})")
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


def _is_integer(v) -> bool:
    try:
        f = float(v)
    except (TypeError, ValueError):
        return False
    return math.isfinite(f) and f == int(f)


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


def _check_magnitudes(source: str, out: ImportedModes) -> None:
    """Refuse any |value| > :data:`MAX_MAGNITUDE` before the checks below multiply them."""
    arrays = {"node coordinates": out.points, "nodal masses": out.nodal_mass, "mode shapes": out.nodal_shape,
              "modal strains": out.nodal_strain}
    for what, v in arrays.items():
        if v is None or v.size == 0:
            continue
        peak = float(np.max(np.abs(v)))  # max and abs never overflow
        if not peak <= MAX_MAGNITUDE:
            raise InputError(f"{source}: {what} reach |value| = {peak:g}, out of range (at most {MAX_MAGNITUDE:g} "
                             "in SI units); check the units and the length_scale / mass_scale")


def _check_positive_masses(source: str, dm: np.ndarray, where) -> None:
    """NPZ and CSV give the nodal mass itself (not a reaction force): every one must be > 0.

    ``where(i)`` names the i-th node (its line or array entry) in the message.
    """
    if not np.any(dm):
        raise InputError(f"{source}: the nodal masses are all zero (total mass must be > 0)")
    bad = np.nonzero(~(dm > 0))[0]
    if bad.size:
        i = int(bad[0])
        raise InputError(f"{source}{where(i)}: nodal mass {float(dm[i]):g} kg is not > 0 ({bad.size} of {dm.size} "
                         "nodes); every node of the FE model carries a positive mass")


def _check_modes(source: str, out: ImportedModes, tol: float | None) -> ImportedModes:
    """Checks every reader makes on what it read (see the module notes); returns ``out``."""
    if out.n_modes < 1:
        raise InputError(f"{source}: no modes")
    if out.nodal_mass.size < 1:
        raise InputError(f"{source}: no nodes")
    _check_magnitudes(source, out)
    w = out.natural_frequency
    if np.any(w <= 0):
        k = int(np.argmax(w <= 0))
        raise InputError(f"{source}: natural frequency of mode {k + 1} is {w[k] / (2 * math.pi):g} Hz; "
                         "every natural frequency must be > 0 (a clamped wing has no rigid-body mode)")
    z = out.damping_ratio
    if z is not None and np.any(z < 0):
        k = int(np.argmax(z < 0))
        raise InputError(f"{source}: damping ratio of mode {k + 1} is {z[k]:g}; must be >= 0")
    if not np.sum(out.nodal_mass) > 0:
        raise InputError(f"{source}: the nodal masses are all zero (total mass must be > 0)")
    phi = out.nodal_shape
    for k in range(out.n_modes):
        if not np.any(phi[:, k]):
            raise InputError(f"{source}: mode {k + 1} is zero at every node")
        for j in range(k):
            if np.array_equal(phi[:, j], phi[:, k]):
                raise InputError(f"{source}: modes {j + 1} and {k + 1} have the same shape (a mode given twice)")
    if tol is not None:
        gram = phi.T @ (out.nodal_mass[:, None] * phi)
        norm = np.diag(gram)
        bad = np.nonzero(np.abs(norm - 1.0) > tol)[0]
        if bad.size:
            k = int(bad[0])
            raise InputError(f"{source}: mode {k + 1} is not mass-normalised (sum phi^2 dm = {norm[k]:.4g}, "
                             f"expected 1 +- {tol:g}); select 'normalize with respect to mass matrix' (Sec. 2.3.1)")
        off = np.abs(gram - np.diag(norm))
        if np.any(off > tol):
            j, k = np.unravel_index(int(np.argmax(off)), off.shape)
            j, k = sorted((int(j), int(k)))
            raise InputError(f"{source}: modes {j + 1} and {k + 1} are not mass-orthogonal (sum phi_j phi_k dm = "
                             f"{gram[j, k]:.4g}, expected 0 +- {tol:g}): a mode repeated or mixed with another?")
    return out


def _check_tolerance(tol) -> None:
    if tol is not None and not (isinstance(tol, int | float) and math.isfinite(tol) and tol >= 0):
        raise InputError(f"normalisation_tolerance must be None or a finite number >= 0, got {tol!r}")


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
    if not d.is_dir():
        raise InputError(f"{d}: {'not a directory' if d.exists() else 'directory not found'}")
    cols = _columns(columns)
    for name, v in (("length_scale", length_scale), ("mass_scale", mass_scale)):
        if isinstance(v, bool) or not isinstance(v, int | float) or not (math.isfinite(v) and v > 0):
            raise InputError(f"{name} must be a finite number > 0, got {v!r}")
        if not SCALE_RANGE[0] <= v <= SCALE_RANGE[1]:
            raise InputError(f"{name} must lie in [{SCALE_RANGE[0]:g}, {SCALE_RANGE[1]:g}] (a unit conversion), "
                             f"got {v!r}")
    _check_tolerance(normalisation_tolerance)
    if n_modes is not None and (isinstance(n_modes, bool) or not isinstance(n_modes, int | np.integer)
                                or n_modes < 1):
        raise InputError(f"n_modes must be None or an integer >= 1, got {n_modes!r}")
    gpath, mpath = d / "Wing_Geometry.txt", d / "Nodal_Mass.txt"
    geo, gl = _read_table(gpath, 3)
    labels = _labels(gpath, geo, gl)
    xy = geo[:, 1:3] * length_scale
    mas, ml = _read_table(mpath, 2)
    order = _align(gpath, labels, mpath, _labels(mpath, mas, ml), ml)
    dm = np.abs(mas[order, 1]) * mass_scale
    auto = n_modes is None
    if auto:
        n_modes = _count_mode_files(d)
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
        if not os.path.lexists(fpath):  # a FIFO or device of that name is refused by the reader, not skipped
            raise InputError(f"{d}: give natural_frequency_hz or a Frequencies.txt (one value in Hz per line)")
        ft, fl = _read_table(fpath, 1)
        f = ft[:, -1]
        # with n_modes given, extra frequencies belong to modes deliberately left out
        if f.size < n_modes or (auto and f.size != n_modes):
            raise InputError(f"{fpath}: {f.size} frequencies for {n_modes} mode files (Mode1.txt … "
                             f"Mode{n_modes}.txt)")
        if np.any(f <= 0):
            raise InputError(f"{fpath}, line {fl[np.argmax(f <= 0)]}: frequency must be > 0")
        f = f[:n_modes]
    else:
        try:
            f = np.asarray(natural_frequency_hz, dtype=float).ravel()
        except (TypeError, ValueError):
            raise InputError(f"natural_frequency_hz must be {n_modes} positive numbers, "
                             f"got {natural_frequency_hz!r}") from None
        if f.size != n_modes or not np.all(np.isfinite(f)) or np.any(f <= 0):
            raise InputError(f"natural_frequency_hz must be {n_modes} positive numbers, got {f.tolist()}")
    out = ImportedModes(node_labels=labels, points=xy, nodal_mass=dm, nodal_shape=np.stack(shapes, axis=1),
                        natural_frequency=2.0 * math.pi * f,
                        nodal_strain=np.stack(strains, axis=0) if strains else None,
                        source=f"ABAQUS text exports in {d}")
    return _check_modes(str(d), out, normalisation_tolerance)


def _columns(columns) -> dict:
    """The column map, checked: known keys, integers >= 2 (column 1 is the node label), distinct."""
    if columns is None:
        return dict(DEFAULT_COLUMNS)
    if not isinstance(columns, dict):
        raise InputError(f"columns must be a dict with keys {', '.join(DEFAULT_COLUMNS)}, got {columns!r}")
    unknown = [k for k in columns if k not in DEFAULT_COLUMNS]
    if unknown:
        raise InputError(f"columns: unknown key {unknown[0]!r}; allowed: {', '.join(DEFAULT_COLUMNS)}")
    cols = dict(DEFAULT_COLUMNS, **columns)
    for k, v in cols.items():
        if isinstance(v, bool) or not isinstance(v, int | np.integer) or v < 2:
            raise InputError(f"columns[{k!r}] must be a 1-based column >= 2 (column 1 is the node label), got {v!r}")
    if len(set(cols.values())) != len(cols):
        raise InputError(f"columns must name distinct columns, got {cols}")
    return cols


def _count_mode_files(d: Path) -> int:
    """Number of consecutive ``ModeK.txt`` from K = 1; a gap in the numbering is an error."""
    # every entry of that name counts: a FIFO or a directory called Mode2.txt is refused by the reader
    # instead of silently ending the mode list at Mode1.txt
    numbers = sorted(int(m.group(1)) for f in d.iterdir() if (m := _MODE_FILE.match(f.name)))
    n = 0
    while n + 1 in numbers:
        n += 1
    if n < 1:
        raise InputError(f"{d}: no Mode1.txt found")
    later = [k for k in numbers if k > n]
    if later:
        raise InputError(f"{d / f'Mode{n + 1}.txt'}: file not found, but {d / f'Mode{later[0]}.txt'} exists; "
                         "mode files must be numbered 1, 2, 3, … without gaps (or pass n_modes)")
    return n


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
    files = {"Wing_Geometry.txt": "".join(f"{int(lab)}, {_fmt(x)}, {_fmt(y)}, 0.\n"
                                          for lab, (x, y) in zip(labels, modes.points, strict=True)),
             # a reaction to a downward load is negative
             "Nodal_Mass.txt": "".join(f"{int(lab)} {_fmt(-m)}\n"
                                       for lab, m in zip(labels, modes.nodal_mass, strict=True))}
    for k in range(modes.n_modes):
        rows = []
        for i, lab in enumerate(labels):
            w = modes.nodal_shape[i, k]
            row = [str(int(lab)), _fmt(w)]
            if strains is not None:
                row += [_fmt(abs(w))] + [_fmt(v) for v in strains[k, i]]
            rows.append(" ".join(row) + "\n")
        files[f"Mode{k + 1}.txt"] = "".join(rows)
    files["Frequencies.txt"] = "".join(_fmt(w / (2.0 * math.pi)) + "\n" for w in modes.natural_frequency)
    for name, text in files.items():  # each whole or not at all (flapopt.outputs)
        write_text_output("FE export", d / name, text)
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

    def write(target: Path) -> None:
        with open(target, "wb") as fh:  # a file object: numpy.savez would append ".npz" to a temporary name
            np.savez(fh, **data)

    write_output("NPZ file", path, write)
    return Path(path)


def read_npz(path, *, normalisation_tolerance: float | None = 0.5) -> ImportedModes:
    """Read the NPZ layout of the module notes."""
    p = Path(path)
    _check_file(p)
    _check_tolerance(normalisation_tolerance)
    data = read_input_bytes("NPZ file", p, max_bytes=MAX_NPZ_BYTES)  # a regular file only, size bounded
    try:
        z = np.load(io.BytesIO(data), allow_pickle=False)
    except Exception as exc:  # noqa: BLE001 - any unreadable file is bad input
        raise InputError(f"{p}: not a readable .npz file ({type(exc).__name__}: {exc})") from exc
    if not isinstance(z, np.lib.npyio.NpzFile):
        raise InputError(f"{p}: a single array (.npy), not an .npz archive; write the layout with "
                         "numpy.savez(path, nodes_m=..., nodal_mass_kg=..., mode_shapes=..., "
                         "natural_frequency_rad_s=...) or flapopt.fem.io.write_npz")
    with z:
        return _npz_modes(p, z, normalisation_tolerance)


def _npz_modes(p: Path, z, tol) -> ImportedModes:
    def get(key, shape, required=True, kinds="iuf"):
        """z[key] checked for dtype kind, finiteness and ``shape`` (None entries: any length)."""
        if key not in z.files:
            if required:
                raise InputError(f"{p}: key {key!r} missing (has {', '.join(z.files) or 'no keys'})")
            return None
        try:
            v = z[key]
        except ValueError as exc:  # object arrays need pickle, which is never enabled for a data file
            raise InputError(f"{p}, key {key!r}: object (pickled) array, which is not loaded for safety; "
                             "store numbers, or fixed-width strings (numpy dtype 'U') for labels") from exc
        except Exception as exc:  # noqa: BLE001 - a damaged member of the archive
            raise InputError(f"{p}, key {key!r}: unreadable ({type(exc).__name__}: {exc})") from exc
        if v.dtype.kind not in kinds:
            want = "numbers" if kinds == "iuf" else ("integers" if kinds == "iu" else "strings")
            raise InputError(f"{p}, key {key!r}: dtype {v.dtype} but {want} are needed")
        if kinds != "U":
            v = np.asarray(v, dtype=float) if kinds == "iuf" else v
            if not np.all(np.isfinite(v)):
                bad = np.argwhere(~np.isfinite(v))[0].tolist()
                raise InputError(f"{p}, key {key!r}, entry {bad}: NaN or infinite value")
        if v.ndim != len(shape) or any(n is not None and n != m for n, m in zip(shape, v.shape, strict=True)):
            want = "(" + ", ".join("*" if n is None else str(n) for n in shape) + ("," if len(shape) == 1 else "") + ")"
            raise InputError(f"{p}, key {key!r}: shape {v.shape}, expected {want}")
        return v

    xy = get("nodes_m", (None, 2))
    n_nodes = xy.shape[0]
    dm = get("nodal_mass_kg", (None,))
    if dm.shape != (n_nodes,):
        raise InputError(f"{p}, key 'nodal_mass_kg': {dm.size} nodes, 'nodes_m' has {n_nodes} (node count mismatch)")
    w = get("natural_frequency_rad_s", (None,))
    n = w.size
    phi = get("mode_shapes", (n_nodes, n))
    eps = get("nodal_strain", (n, n_nodes, 3), required=False)
    lab = get("node_labels", (n_nodes,), required=False, kinds="iu")
    if lab is None:
        lab = np.arange(1, n_nodes + 1)
    else:
        lab = lab.astype(np.int64)
        uniq, counts = np.unique(lab, return_counts=True)
        if np.any(counts > 1):
            raise InputError(f"{p}, key 'node_labels': node {int(uniq[np.argmax(counts > 1)])} appears twice")
    names = get("labels", (n,), required=False, kinds="U")
    names = [] if names is None else [str(v) for v in names.tolist()]
    zeta = get("damping_ratio", (n,), required=False)
    _check_positive_masses(str(p), dm, lambda i: f", key 'nodal_mass_kg', entry {i}")
    out = ImportedModes(node_labels=lab, points=xy, nodal_mass=dm, nodal_shape=phi, natural_frequency=w,
                        nodal_strain=eps, damping_ratio=zeta, labels=tuple(names) if any(names) else (),
                        source=str(p))
    return _check_modes(str(p), out, tol)


def write_csv(path, modes) -> Path:
    """Write the CSV layout of the module notes."""
    strains = modes.nodal_strains() if hasattr(modes, "nodal_strains") else modes.nodal_strain
    n = modes.n_modes
    labels = getattr(modes, "node_labels", None)
    labels = np.arange(1, modes.points.shape[0] + 1) if labels is None else labels
    head = ["node", "x_m", "y_m", "nodal_mass_kg"] + [f"phi_{k + 1}" for k in range(n)]
    if strains is not None:
        head += [f"{c}_{k + 1}" for k in range(n) for c in ("eps_x", "eps_y", "gamma_xy")]
    freqs = ", ".join(_fmt(w / (2 * math.pi)) for w in modes.natural_frequency)
    lines = ["# flapopt modal data, SI units; phi in 1/sqrt(kg), strains in 1/(sqrt(kg) m)",
             f"# natural_frequency_hz: {freqs}", ",".join(head)]
    for i, lab in enumerate(labels):
        row = [str(int(lab)), _fmt(modes.points[i, 0]), _fmt(modes.points[i, 1]), _fmt(modes.nodal_mass[i])]
        row += [_fmt(v) for v in modes.nodal_shape[i]]
        if strains is not None:
            row += [_fmt(v) for k in range(n) for v in strains[k, i]]
        lines.append(",".join(row))
    write_text_output("CSV file", path, "\n".join(lines) + "\n")
    return Path(path)


_CSV_COLUMN = re.compile(r"(phi|eps_x|eps_y|gamma_xy)_([1-9]\d*)$")


def read_csv(path, *, normalisation_tolerance: float | None = 0.5) -> ImportedModes:
    """Read the CSV layout of the module notes."""
    p = Path(path)
    _check_tolerance(normalisation_tolerance)
    meta, header, rows, lines = {}, None, [], []
    for ln, raw in _text_lines(p):
        s = raw.strip()
        if not s:
            continue
        if s.startswith("#"):
            m = _META.match(s)
            if m:
                key = m.group(1)
                if key in meta:
                    raise InputError(f"{p}, line {ln}: a second '# {key}:' line")
                try:
                    vals = np.array([float(v) for v in _SPLIT.split(m.group(2).strip()) if v])
                except ValueError:
                    raise InputError(f"{p}, line {ln}: non-numeric {key}") from None
                if not np.all(np.isfinite(vals)):
                    raise InputError(f"{p}, line {ln}: NaN or infinite {key}")
                meta[key] = vals
            continue
        fields = [f.strip() for f in s.split(",")]
        if header is None:
            header = _csv_header(p, ln, fields)
            continue
        if len(fields) != len(header):
            raise InputError(f"{p}, line {ln}: {len(fields)} columns, header has {len(header)}")
        try:
            vals = [float(f) for f in fields]
        except ValueError:
            bad = next(f for f in fields if not _is_float(f))
            raise InputError(f"{p}, line {ln}: non-numeric field {_short(bad)}") from None
        if not all(math.isfinite(v) for v in vals):
            col = header[next(i for i, v in enumerate(vals) if not math.isfinite(v))]
            raise InputError(f"{p}, line {ln}: NaN or infinite value in column {col!r}")
        big = next((i for i, v in enumerate(vals) if abs(v) > MAX_MAGNITUDE), None)
        if big is not None:
            raise InputError(f"{p}, line {ln}: value {vals[big]:g} in column {header[big]!r} is out of range "
                             f"(|value| <= {MAX_MAGNITUDE:g})")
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
    if any(c.startswith(("eps_", "gamma_")) for c in header):
        missing = [f"{c}_{k + 1}" for k in range(n) for c in ("eps_x", "eps_y", "gamma_xy")
                   if f"{c}_{k + 1}" not in col]
        if missing:
            raise InputError(f"{p}: strain column {missing[0]!r} missing (strains need eps_x_k, eps_y_k, gamma_xy_k "
                             "for every mode)")
        eps = np.stack([np.stack([tab[:, col[f"{c}_{k + 1}"]] for c in ("eps_x", "eps_y", "gamma_xy")], axis=1)
                        for k in range(n)], axis=0)
    zeta = meta.get("damping_ratio")
    if zeta is not None and zeta.size != n:
        raise InputError(f"{p}: {zeta.size} damping ratios for {n} modes")
    dm = tab[:, col["nodal_mass_kg"]]
    _check_positive_masses(str(p), dm, lambda i: f", line {lines[i]}")
    out = ImportedModes(node_labels=lab, points=tab[:, [col["x_m"], col["y_m"]]],
                        nodal_mass=dm,
                        nodal_shape=tab[:, [col[f"phi_{k + 1}"] for k in range(n)]],
                        natural_frequency=2 * math.pi * f, nodal_strain=eps, damping_ratio=zeta, source=str(p))
    return _check_modes(str(p), out, normalisation_tolerance)


def _csv_header(p: Path, ln: int, fields: list[str]) -> list[str]:
    """The header row, checked: required columns, no duplicates, no unknown names, no gaps in k."""
    need = ["node", "x_m", "y_m", "nodal_mass_kg", "phi_1"]
    miss = [c for c in need if c not in fields]
    if miss:
        raise InputError(f"{p}, line {ln}: header lacks column(s) {', '.join(miss)}")
    seen = set()
    modes = {}
    for c in fields:
        if c in seen:
            raise InputError(f"{p}, line {ln}: column {c!r} appears twice")
        seen.add(c)
        m = _CSV_COLUMN.match(c)
        if m:
            modes.setdefault(m.group(1), []).append(int(m.group(2)))
        elif c not in need:
            raise InputError(f"{p}, line {ln}: unknown column {c!r} (allowed: node, x_m, y_m, nodal_mass_kg, "
                             "phi_K, eps_x_K, eps_y_K, gamma_xy_K)")
    n = max(modes["phi"])
    gap = [k for k in range(1, n + 1) if k not in modes["phi"]]
    if gap:
        raise InputError(f"{p}, line {ln}: column 'phi_{gap[0]}' missing but 'phi_{n}' present "
                         "(modes must be numbered 1, 2, … without gaps)")
    extra = [f"{kind}_{k}" for kind, ks in modes.items() for k in ks if k > n]
    if extra:
        raise InputError(f"{p}, line {ln}: column {extra[0]!r} belongs to no mode (only phi_1 … phi_{n})")
    return fields
