"""Where every variable and every constraint row of a collocation NLP sits: :class:`Layout`.

One frozen value, built from the declarations of an :class:`~flapopt.ocp.problem.OCP` and the grid
before anything is assembled. The assembly, the interval kernels, the stage-wise form, the transfer
of multipliers between grids and :class:`~flapopt.ocp.solution.Solution` ask it for positions; no
other module computes an offset.

Columns of the decision vector w (scaled values), stage by stage (:data:`STAGE_COLUMNS`)::

    stage k = (x_k, v_k, a_k, X_k, U_k)      k = 0 … N − 1,   then x_N (not periodic) and a_N

``xk`` the node states (nx), ``v`` copy k of the static variables (nv), ``a`` the integral
accumulators (nA), ``X`` the states at the d collocation points (nx d, point-major), ``U`` the
controls there (nu d). Periodic problems share x_N = x_0. Interval k's own variables, the argument
of its kernels, are stage k followed by (x_{k+1}, a_{k+1}) (:data:`INTERVAL_COLUMNS`). The statics
have one copy per interval, linked by equality rows, and integrals in constraints an accumulator, so
that every interval's rows depend on its own variables only: the per-interval kernels, the stage-wise
form and the linear build in N rest on it.

Rows of g, in this order:

1. per interval k (:data:`INTERVAL_ROWS`): collocation defects (nx d, point-major), continuity
   x_end − x_{k+1} (nx), accumulators (nA), path constraints at the collocation points
   (npath d, point-major);
2. ``links`` v_{k+1} − v_k (nv (N − 1), column-major: entry (i, k) at row i + nv k);
3. ``ends``: at t₀ (then t_f where that is not a collocation point) the path constraints and the
   controls that have a finite declared bound (:class:`EndBlock`);
4. ``points``: the point constraints in declaration order (:class:`PointBlock`).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Mapping
from types import MappingProxyType

import casadi as ca
import numpy as np

KINDS = ("state", "control", "variable", "parameter")
"""The kinds of declared symbols; each is stacked in declaration order."""
STAGE_COLUMNS = ("xk", "v", "a", "X", "U")
"""The column blocks of one stage, in their order in w."""
INTERVAL_COLUMNS = (("xk", 0, "xk"), ("v", 0, "v"), ("a", 0, "a"), ("X", 0, "X"), ("U", 0, "U"),
                    ("xk", 1, "xk1"), ("a", 1, "a1"))
"""The local variables z_k of interval k: (block, stage offset, local name), in their order in z_k."""
INTERVAL_ROWS = ("defects", "continuity", "accumulators", "path")
"""The row blocks of one interval, in their order in g."""


def _frozen(a) -> np.ndarray:
    a = np.array(a)
    a.flags.writeable = False
    return a


@dataclasses.dataclass(frozen=True, eq=False)
class Names:
    """Declared names and where their entries sit in the stacked vector of their kind.

    Attributes
    ----------
    slices : mapping kind -> (mapping name -> slice)
        For each of :data:`KINDS`, in declaration order.
    """

    slices: Mapping[str, Mapping[str, slice]]

    @classmethod
    def of(cls, ocp) -> Names:
        out = {}
        for kind in KINDS:
            off, per = 0, {}
            for nm in ocp.names(kind):
                n = ocp.declared(nm).size
                per[nm] = slice(off, off + n)
                off += n
            out[kind] = MappingProxyType(per)
        return cls(MappingProxyType(out))

    def offsets(self, kind: str) -> Mapping[str, slice]:
        """name -> slice of its entries in the stacked vector of ``kind``."""
        return self.slices[kind]

    def size(self, kind: str) -> int:
        return sum(s.stop - s.start for s in self.slices[kind].values())

    def owners(self, kind: str) -> tuple[str, ...]:
        """The name each entry of ``kind`` belongs to, entry by entry."""
        return tuple(nm for nm, s in self.slices[kind].items() for _ in range(s.stop - s.start))

    def labels(self, kind: str) -> tuple[str, ...]:
        """One label per entry: the name for a scalar, ``name[e]`` for entry e of a vector."""
        return tuple(nm if s.stop - s.start == 1 else f"{nm}[{e}]" for nm, s in self.slices[kind].items()
                     for e in range(s.stop - s.start))

    def indices(self, kind: str, names) -> np.ndarray:
        """The entries of ``names`` (a subset of ``kind``), in declaration order."""
        wanted = set(names)
        out = [np.arange(s.start, s.stop) for nm, s in self.slices[kind].items() if nm in wanted]
        return np.concatenate(out).astype(int) if out else np.zeros(0, int)

    def split(self, kind: str, vec: np.ndarray) -> dict:
        """name -> float (scalars) or list of floats, from a stacked vector of ``kind``."""
        vec = np.asarray(vec, float)
        return {nm: float(vec[s][0]) if s.stop - s.start == 1 else [float(v) for v in vec[s]]
                for nm, s in self.slices[kind].items()}


@dataclasses.dataclass(frozen=True, eq=False)
class Columns:
    """The column blocks of w: index arrays into w (read-only).

    Attributes
    ----------
    xk : (nx, N + 1) int
        Node states; periodic problems: ``xk[:, N]`` is ``xk[:, 0]``.
    v : (nv, N) int
        Copies of the static variables, one per interval (only ``v[:, 0]`` carries bounds).
    a : (nA, N + 1) int
        Accumulators of the lifted integrals (``a[:, 0]`` fixed to 0).
    X : (nx, N d) int
        States at the collocation points, column k d + j − 1 at point j of interval k.
    U : (nu, N d) int
        Controls at the collocation points, same columns.
    nw : int
    """

    N: int
    degree: int
    xk: np.ndarray
    v: np.ndarray
    a: np.ndarray
    X: np.ndarray
    U: np.ndarray
    nw: int

    @classmethod
    def build(cls, N: int, degree: int, nx: int, nu: int, nv: int, nA: int, periodic: bool) -> Columns:
        d, off = degree, 0
        size = {"xk": nx, "v": nv, "a": nA, "X": nx * d, "U": nu * d}
        parts: dict = {b: [] for b in STAGE_COLUMNS}

        def take(n):
            nonlocal off
            off += n
            return np.arange(off - n, off)

        for _ in range(N):
            for b in STAGE_COLUMNS:
                idx = take(size[b])
                parts[b].append(idx.reshape(d, -1).T if b in ("X", "U") else idx)  # column j: point j
        parts["xk"].append(parts["xk"][0] if periodic else take(nx))
        parts["a"].append(take(nA))
        blocks = {b: np.concatenate(parts[b], axis=1) if b in ("X", "U") else np.stack(parts[b], axis=1)
                  for b in STAGE_COLUMNS}
        return cls(N, d, *(_frozen(blocks[b].astype(int)) for b in STAGE_COLUMNS), off)

    def block(self, name: str) -> np.ndarray:
        """The index array of one block (:data:`STAGE_COLUMNS`)."""
        if name not in STAGE_COLUMNS:
            raise KeyError(f"no column block {name!r}; blocks: {', '.join(STAGE_COLUMNS)}")
        return getattr(self, name)

    def blocks(self) -> Mapping[str, np.ndarray]:
        return MappingProxyType({b: self.block(b) for b in STAGE_COLUMNS})

    def at(self, name: str, k: int) -> np.ndarray:
        """Columns of block ``name`` at stage k, in their order in z_k (X, U: point-major)."""
        d = self.degree
        if name in ("X", "U"):
            return self.block(name)[:, k * d:(k + 1) * d].ravel(order="F")
        return self.block(name)[:, k]

    def interval_sizes(self) -> dict[str, int]:
        """Local name -> size of each local variable block of z_k (:data:`INTERVAL_COLUMNS`)."""
        return {local: int(self.at(b, 0).size) for b, _, local in INTERVAL_COLUMNS}

    def interval_slices(self) -> dict[str, slice]:
        """Local name -> slice of z_k."""
        out, off = {}, 0
        for local, n in self.interval_sizes().items():
            out[local] = slice(off, off + n)
            off += n
        return out

    def interval_columns(self, at: Callable[[str, int], np.ndarray] | None = None) -> np.ndarray:
        """(nzl, N): where each local variable of interval k sits in a vector.

        ``at(block, stage)`` gives the indices of a block at a stage of that vector (default: this
        layout's own, :meth:`at`); the stage-wise form passes its own."""
        at = at or self.at
        cols = [np.concatenate([np.asarray(at(b, k + s), int) for b, s, _ in INTERVAL_COLUMNS])
                for k in range(self.N)]
        return np.stack(cols, axis=1)


@dataclasses.dataclass(frozen=True, eq=False)
class EndBlock:
    """Rows at one end of the horizon (``label`` "t0" or "tf") that are not collocation points.

    ``kind`` "path": the path constraints (``names`` one per row); "control": the controls with a
    finite declared bound, their values extrapolated to the end (``entries`` their indices in the
    stacked controls)."""

    label: str
    kind: str
    start: int
    size: int
    lower: np.ndarray
    upper: np.ndarray
    names: tuple[str, ...]
    entries: tuple[int, ...] = ()

    @property
    def rows(self) -> np.ndarray:
        return np.arange(self.start, self.start + self.size)


@dataclasses.dataclass(frozen=True, eq=False)
class PointBlock:
    """The rows of one point constraint."""

    name: str
    start: int
    size: int
    lower: np.ndarray
    upper: np.ndarray

    @property
    def rows(self) -> np.ndarray:
        return np.arange(self.start, self.start + self.size)


@dataclasses.dataclass(frozen=True, eq=False)
class Rows:
    """The row blocks of g and their bounds (see the module docstring for the order).

    Attributes
    ----------
    N, degree, nx, nA, nv : int
    path_names : tuple of str
        One per path-constraint entry (``name`` or ``name[j]``); ``npath`` of them.
    path_lower, path_upper : (npath,) arrays
    ends : tuple of EndBlock
    points : tuple of PointBlock
    """

    N: int
    degree: int
    nx: int
    nA: int
    nv: int
    path_names: tuple[str, ...]
    path_lower: np.ndarray
    path_upper: np.ndarray
    ends: tuple[EndBlock, ...]
    points: tuple[PointBlock, ...]

    @property
    def npath(self) -> int:
        return len(self.path_names)

    def local_sizes(self) -> dict[str, int]:
        """Block -> rows per interval (:data:`INTERVAL_ROWS`)."""
        d = self.degree
        return {"defects": self.nx * d, "continuity": self.nx, "accumulators": self.nA, "path": self.npath * d}

    def local(self, block: str) -> slice:
        """Rows of ``block`` within one interval's rows."""
        off = 0
        for b, n in self.local_sizes().items():
            if b == block:
                return slice(off, off + n)
            off += n
        raise KeyError(f"no interval row block {block!r}; blocks: {', '.join(INTERVAL_ROWS)}")

    @property
    def per_interval(self) -> int:
        return sum(self.local_sizes().values())

    @property
    def n_intervals(self) -> int:
        """Rows of the interval blocks (the first rows of g)."""
        return self.N * self.per_interval

    @property
    def n_links(self) -> int:
        return self.nv * (self.N - 1)

    @property
    def ng(self) -> int:
        return self.n_intervals + self.n_links + sum(e.size for e in self.ends) + sum(p.size for p in self.points)

    def rows(self, block: str) -> np.ndarray:
        """Row indices of a block.

        ``"defects"``, ``"continuity"``, ``"accumulators"``, ``"path"``: (rows per interval, N),
        column k for interval k; ``"intervals"``: all of them, (per_interval, N); ``"links"``:
        (nv, N − 1), column k for v_{k+1} − v_k; ``"ends"``, ``"points"``: 1-D.
        """
        P, n_int = self.per_interval, self.n_intervals
        if block in INTERVAL_ROWS or block == "intervals":
            s = slice(0, P) if block == "intervals" else self.local(block)
            return np.arange(s.start, s.stop)[:, None] + P * np.arange(self.N)[None, :]
        if block == "links":
            return (n_int + np.arange(self.n_links)).reshape(max(self.N - 1, 0), self.nv).T
        if block == "ends":
            return np.concatenate([e.rows for e in self.ends]) if self.ends else np.zeros(0, int)
        if block == "points":
            return np.concatenate([p.rows for p in self.points]) if self.points else np.zeros(0, int)
        raise KeyError(f"no row block {block!r}")

    def end(self, label: str, kind: str) -> EndBlock | None:
        return next((e for e in self.ends if e.label == label and e.kind == kind), None)

    def end_signature(self) -> tuple:
        """(label, kind, size) of every end block: equal for two grids whose end rows correspond."""
        return tuple((e.label, e.kind, e.size) for e in self.ends)

    def point(self, name: str) -> PointBlock:
        return next(p for p in self.points if p.name == name)

    def blocks(self) -> list[tuple[str, np.ndarray]]:
        """(name, 1-D rows) of every block, in row order of the non-interval part: they partition g."""
        out = [(b, self.rows(b).ravel()) for b in INTERVAL_ROWS]
        out.append(("links", self.rows("links").ravel()))
        out += [(f"end {e.label} {e.kind}", e.rows) for e in self.ends]
        out += [(f"point {p.name}", p.rows) for p in self.points]
        return out

    def bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """(lbg, ubg): equalities 0 except the path constraints, end rows and point constraints."""
        zero = np.zeros(self.per_interval - self.npath * self.degree)
        lo = [np.tile(np.r_[zero, np.tile(self.path_lower, self.degree)], self.N), np.zeros(self.n_links)]
        hi = [np.tile(np.r_[zero, np.tile(self.path_upper, self.degree)], self.N), np.zeros(self.n_links)]
        for b in (*self.ends, *self.points):
            lo.append(b.lower)
            hi.append(b.upper)
        return np.concatenate(lo), np.concatenate(hi)

    def label(self, r: int) -> tuple[str, str] | None:
        """(name, kind) of an inequality row, as :attr:`Solution.active_bounds` reports it; None for
        the equality blocks (defects, continuity, accumulators, links)."""
        r = int(r)
        if r < self.n_intervals:
            local = r % self.per_interval - self.local("path").start
            return (self.path_names[local % self.npath], "path") if local >= 0 and self.npath else None
        for e in self.ends:
            if e.start <= r < e.start + e.size:
                return f"{e.names[r - e.start]} at {e.label}", "path" if e.kind == "path" else "control"
        for p in self.points:
            if p.start <= r < p.start + p.size:
                return p.name, "point"
        return None


@dataclasses.dataclass(frozen=True, eq=False)
class Layout:
    """Columns, rows, names, scales and integral split of one collocation NLP.

    Attributes
    ----------
    N, degree : int
    grid_offset : float
    periodic : bool
    names : Names
    columns : Columns
    rows : Rows
    xs, us, vs : (nx,), (nu,), (nv,) arrays
        Scales of the stacked states, controls and variables.
    lifted, inline : tuple of int
        Integrals (indices into ``ocp.integrals``) with accumulators, and those summed directly
        into the objective (they enter only the objective, linearly, with constant coefficients).
    Is : (nA,) array
        Scales of the lifted integrals.
    fractions : tuple of float
        Horizon fractions of the point evaluations inside the horizon (:meth:`OCP.at_time`).
    """

    N: int
    degree: int
    grid_offset: float
    periodic: bool
    names: Names
    columns: Columns
    rows: Rows
    xs: np.ndarray
    us: np.ndarray
    vs: np.ndarray
    lifted: tuple[int, ...]
    inline: tuple[int, ...]
    Is: np.ndarray
    fractions: tuple[float, ...] = ()

    @classmethod
    def build(cls, ocp, N: int, scheme, *, grid_offset: float = 0.0, path_at_ends: bool = True) -> Layout:
        names = Names.of(ocp)
        nx, nu, nv = (names.size(k) for k in ("state", "control", "variable"))
        lifted = tuple(k for k, i in enumerate(ocp.integrals) if not _summed_directly(ocp, i))
        inline = tuple(k for k in range(len(ocp.integrals)) if k not in lifted)

        def scales(kind):
            s = [ocp.declared(nm).scale for nm in ocp.names(kind)]
            return _frozen(np.concatenate(s) if s else np.zeros(0))

        columns = Columns.build(N, scheme.degree, nx, nu, nv, len(lifted), ocp.is_periodic)
        rows = _rows(ocp, names, N, scheme, nx, nv, len(lifted), path_at_ends)
        Is = _frozen(np.array([ocp.integrals[k].scale for k in lifted]))
        return cls(N, scheme.degree, float(grid_offset), ocp.is_periodic, names, columns, rows,
                   scales("state"), scales("control"), scales("variable"), lifted, inline, Is,
                   tuple(ocp.sample_fractions))

    @property
    def nx(self) -> int:
        return self.names.size("state")

    @property
    def nu(self) -> int:
        return self.names.size("control")

    @property
    def nv(self) -> int:
        return self.names.size("variable")

    @property
    def nc(self) -> int:
        return self.names.size("parameter")

    @property
    def nA(self) -> int:
        return len(self.lifted)

    @property
    def nI(self) -> int:
        return len(self.lifted) + len(self.inline)


def _rows(ocp, names: Names, N: int, scheme, nx: int, nv: int, nA: int, path_at_ends: bool) -> Rows:
    path = [c for c in ocp.constraints if c.kind == "path"]
    path_names = tuple(c.name if c.expr.numel() == 1 else f"{c.name}[{j}]" for c in path
                       for j in range(int(c.expr.numel())))
    plo = _frozen(np.concatenate([c.lower for c in path]) if path else np.zeros(0))
    phi = _frozen(np.concatenate([c.upper for c in path]) if path else np.zeros(0))
    labels = ["t0"] if ocp.is_periodic or scheme.ends_on_point else ["t0", "tf"]
    if (ocp.is_periodic and scheme.ends_on_point) or not path_at_ends:
        labels = []  # t0 ≡ tf is the last collocation point, or the ends were asked to stay free
    clo = [ocp.declared(nm).lower for nm in ocp.names("control")]
    chi = [ocp.declared(nm).upper for nm in ocp.names("control")]
    clo, chi = (np.concatenate(b) if b else np.zeros(0) for b in (clo, chi))
    fin = np.flatnonzero(np.isfinite(clo) | np.isfinite(chi))
    control_labels = names.labels("control")
    start = N * (nx * scheme.degree + nx + nA + len(path_names) * scheme.degree) + nv * (N - 1)
    ends = []
    for label in labels:
        if path_names:
            ends.append(EndBlock(label, "path", start, len(path_names), plo, phi, path_names))
            start += len(path_names)
        if fin.size:
            ends.append(EndBlock(label, "control", start, int(fin.size), _frozen(clo[fin]), _frozen(chi[fin]),
                                 tuple(control_labels[i] for i in fin), tuple(int(i) for i in fin)))
            start += int(fin.size)
    points = []
    for c in ocp.constraints:
        if c.kind == "point":
            points.append(PointBlock(c.name, start, int(c.expr.numel()), _frozen(c.lower), _frozen(c.upper)))
            start += int(c.expr.numel())
    return Rows(N, scheme.degree, nx, nA, nv, path_names, plo, phi, tuple(ends), tuple(points))


def _summed_directly(ocp, integral) -> bool:
    """Whether an integral enters only the objective, linearly with a coefficient of the parameters only:
    then it is summed over the intervals directly (the objective's Hessian stays block-diagonal and
    carries its curvature from the first iteration); every other integral gets an accumulator (no dense
    constraint rows)."""
    if any(ca.depends_on(c.expr, integral.symbol) for c in ocp.constraints):
        return False
    J = ocp.objective
    if not ca.depends_on(J, integral.symbol):
        return False
    coeff = ca.jacobian(J, integral.symbol)
    others = [ocp.symbols("variable"), ocp.t, ocp._t0, ocp._tf, ocp.boundary_symbols("t0"),
              ocp.boundary_symbols("tf"), ocp.sample_symbols(), *[i.symbol for i in ocp.integrals]]
    return not any(s.numel() and ca.depends_on(coeff, s) for s in others)
