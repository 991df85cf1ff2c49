"""Planforms and triangular meshes for the plate FE of :mod:`flapopt.fem.plate`.

Triangle / rectangle planforms, the outline of any :class:`~flapopt.model.wing.Planform`, and a
mesher (triangular lattice + ``scipy.spatial.Delaunay`` with edge recovery, so clamp-polygon
edges become mesh edges).
"""

from __future__ import annotations

import math

import numpy as np
from scipy.spatial import Delaunay

from flapopt.errors import InputError, check_choice, check_positive
from flapopt.model.wing import ChordDistribution, Planform

MAX_ELEMENTS = 20_000
"""Most triangles any plate or wing FE mesh may have, checked on the estimate of
:func:`estimated_elements` before meshing: 20 000 Argyris triangles take ≈ 2 GB and ≈ 40 s (the
default mesh, h = min(span, chord)/12, has ≈ 550 on the seed's wing). ``flapopt modes``, wing
files (``--mesh-size-mm`` of ``wing show``, ``hover``, ``wingbeat``, ``problems/wing_design.py``)
and the library (:func:`mesh_polygon`, :func:`flapopt.fem.plate.modal_analysis` with ``refine``)
share it."""


def estimated_elements(area: float, h: float, refine: int = 0) -> float:
    """Triangles of mesh size ``h`` on ``area`` (m², m): 4 A / (√3 h²), × 4 per uniform refinement.

    The area of an equilateral triangle of side h is √3 h²/4; the mesher's count is within a few
    per cent. Computed from √A / h so that extreme inputs give a large finite number or ``inf``,
    never an overflow warning or NaN.
    """
    ratio = math.sqrt(max(float(area), 0.0)) / float(h)
    return 4.0 * ratio * ratio / math.sqrt(3.0) * 4.0 ** int(refine)


def check_mesh_elements(name: str, area: float, h: float, *, refine: int = 0) -> None:
    """Refuse a mesh of more than :data:`MAX_ELEMENTS` estimated triangles, before any allocation.

    ``name`` is what sets the mesh size (``"--mesh-size-mm"``); the message gives the size asked
    for, the estimated count and the smallest mesh size allowed, in mm.
    """
    n = estimated_elements(area, h, refine)
    if n > MAX_ELEMENTS:
        h_min = h * math.sqrt(n / MAX_ELEMENTS)
        what = f"{h * 1e3:g} mm" + (f" refined {int(refine)} times" if refine else "")
        raise InputError(f"{name} {what} would mesh the {area * 1e6:.4g} mm^2 wing with ≈ {n:.3g} triangles, more "
                         f"than the {MAX_ELEMENTS} allowed (≈ 2 GB); use a mesh size >= {h_min * 1e3:.3g} mm")


# ---------------------------------------------------------------------------------------------
# Planforms and meshing
# ---------------------------------------------------------------------------------------------
def triangle_planform(span: float, root_chord: float, *, apex: str = "tip",
                      offset_x: float = 0.0) -> ChordDistribution:
    """Isosceles triangular planform (centred on x = ``offset_x``).

    Parameters
    ----------
    span : float
        R (m).
    root_chord : float
        For ``apex="tip"`` the chord at the root, c(r) = C (1 − r/R); for ``apex="root"`` the
        chord at the tip, c(r) = C r/R (the orientation assumed for the Ch. 3 aluminium wing).
    apex : {"tip", "root"}
    offset_x : float
        x of the symmetry line (m).
    """
    check_positive("span", span, allow_symbolic=False)
    check_positive("root_chord", root_chord, allow_symbolic=False)
    check_choice("apex", apex, ("tip", "root"))
    if apex == "tip":
        def chord(r):
            return root_chord * np.clip(1.0 - np.asarray(r, dtype=float) / span, 0.0, 1.0)
    else:
        def chord(r):
            return root_chord * np.clip(np.asarray(r, dtype=float) / span, 0.0, 1.0)
    return ChordDistribution(span, chord, lambda r: offset_x - 0.5 * chord(r))


def rectangle_planform(span: float, chord: float, *, offset_x: float = 0.0) -> ChordDistribution:
    """Rectangular planform x ∈ [offset_x − C/2, offset_x + C/2], y ∈ [0, R] (m)."""
    check_positive("span", span, allow_symbolic=False)
    check_positive("chord", chord, allow_symbolic=False)
    return ChordDistribution(span, lambda r: np.full_like(np.asarray(r, dtype=float), chord),
                             lambda r: np.full_like(np.asarray(r, dtype=float), offset_x - 0.5 * chord))


def planform_outline(planform: Planform, n: int = 2001) -> list[np.ndarray]:
    """Boundary of a planform as polylines (m), counter-clockwise, each of shape (k, 2).

    Pieces: the root edge (y = 0, leading → trailing edge), the trailing edge root → tip, the
    tip edge (if the tip chord is not zero) and the leading edge tip → root. Span stations are
    clustered at the tip (r = R sin θ) to follow rounded tips.
    """
    R = planform.span
    r = R * np.sin(np.linspace(0.0, 0.5 * math.pi, n))
    xl = np.asarray(planform.leading_edge(r), dtype=float)
    xt = np.asarray(planform.trailing_edge(r), dtype=float)
    tol = 1e-9 * R
    pieces = []
    if xt[0] - xl[0] > tol:
        pieces.append(np.array([[xl[0], 0.0], [xt[0], 0.0]]))
    pieces.append(np.c_[xt, r])
    if xt[-1] - xl[-1] > tol:
        pieces.append(np.array([[xt[-1], R], [xl[-1], R]]))
    pieces.append(np.c_[xl, r][::-1])
    return pieces


def _resample(line: np.ndarray, h: float) -> np.ndarray:
    """Points along a polyline at arclength spacing ≤ h, first point kept, last dropped."""
    seg = np.linalg.norm(np.diff(line, axis=0), axis=1)
    s = np.r_[0.0, np.cumsum(seg)]
    k = max(1, int(math.ceil(s[-1] / h - 1e-9)))
    st = np.linspace(0.0, s[-1], k + 1)[:-1]
    return np.c_[np.interp(st, s, line[:, 0]), np.interp(st, s, line[:, 1])]


def _seg_distance(p: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Distance of points p (N,2) to the segments a→b (S,2 each), min over segments, (N,)."""
    out = np.full(p.shape[0], np.inf)
    d = b - a
    dd_ = np.maximum(np.einsum("ij,ij->i", d, d), 1e-300)
    for i0 in range(0, p.shape[0], 2000):
        q = p[i0:i0 + 2000, None, :] - a[None, :, :]
        t = np.clip(np.einsum("nsj,sj->ns", q, d) / dd_, 0.0, 1.0)
        r = q - t[..., None] * d[None]
        out[i0:i0 + 2000] = np.sqrt(np.min(np.einsum("nsj,nsj->ns", r, r), axis=1))
    return out


def _inside(p: np.ndarray, poly: np.ndarray) -> np.ndarray:
    """Even–odd point-in-polygon test, p (N,2), poly (V,2) closed implicitly; (N,) bool."""
    x, y = p[:, 0][:, None], p[:, 1][:, None]
    x0, y0 = poly[:, 0][None], poly[:, 1][None]
    x1, y1 = np.roll(poly[:, 0], -1)[None], np.roll(poly[:, 1], -1)[None]
    cond = (y0 > y) != (y1 > y)
    with np.errstate(divide="ignore", invalid="ignore"):
        xc = x0 + (y - y0) * (x1 - x0) / (y1 - y0)
    return (np.sum(cond & (x < xc), axis=1) % 2) == 1


def _polygon_area(poly: np.ndarray) -> float:
    x, y = poly[:, 0], poly[:, 1]
    return 0.5 * float(np.dot(x, np.roll(y, -1)) - np.dot(y, np.roll(x, -1)))


def _segment_intersections(a0, a1, b0, b1) -> np.ndarray:
    """Intersection points of segment a0→a1 with segments b0→b1 (S,2); (k, 2)."""
    r = a1 - a0
    s = b1 - b0
    den = r[0] * s[:, 1] - r[1] * s[:, 0]
    ok = np.abs(den) > 1e-14 * (np.linalg.norm(r) * np.linalg.norm(s, axis=1) + 1e-300)
    q = b0 - a0
    with np.errstate(divide="ignore", invalid="ignore"):
        t = (q[:, 0] * s[:, 1] - q[:, 1] * s[:, 0]) / den
        u = (q[:, 0] * r[1] - q[:, 1] * r[0]) / den
    hit = ok & (t >= 0) & (t <= 1) & (u >= 0) & (u <= 1)
    return a0 + t[hit, None] * r


def _det(pts: np.ndarray, tri: np.ndarray) -> np.ndarray:
    """Twice the signed areas of the triangles (M,)."""
    e1, e2 = pts[tri[:, 1]] - pts[tri[:, 0]], pts[tri[:, 2]] - pts[tri[:, 0]]
    return e1[:, 0] * e2[:, 1] - e1[:, 1] * e2[:, 0]


def _crosses(p1, p2, q1, q2) -> np.ndarray:
    """Proper intersection of segment p1→p2 with segments q1→q2 (arrays (K, 2)); (K,) bool."""
    def cr(a, b):
        return a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0]
    d1, d2 = cr(p2 - p1, q1 - p1), cr(p2 - p1, q2 - p1)
    d3, d4 = cr(q2 - q1, p1 - q1), cr(q2 - q1, p2 - q1)
    return (d1 * d2 < 0) & (d3 * d4 < 0)


def _recover_edges(pts: np.ndarray, tri: np.ndarray, segs) -> np.ndarray:
    """Flip edges of the triangulation until every segment (i, j) in ``segs`` is an edge."""
    tri = tri.copy()

    def edges():
        return np.sort(np.concatenate([tri[:, [0, 1]], tri[:, [1, 2]], tri[:, [2, 0]]]), axis=1)

    for a, b in segs:
        for _ in range(500):
            e = edges()
            if np.any((e[:, 0] == min(a, b)) & (e[:, 1] == max(a, b))):
                break
            owner = np.tile(np.arange(len(tri)), 3)
            for k in np.nonzero(_crosses(pts[a], pts[b], pts[e[:, 0]], pts[e[:, 1]]))[0]:
                u, v = e[k]
                ts = owner[(e[:, 0] == u) & (e[:, 1] == v)]
                if len(ts) != 2:
                    continue
                p, q = (next(w for w in tri[t] if w not in (u, v)) for t in ts)
                if _crosses(pts[p], pts[q], pts[u][None], pts[v][None])[0]:  # convex quad: flip
                    tri[ts[0]], tri[ts[1]] = (p, u, q), (q, v, p)
                    break
            else:
                raise InputError("cannot fit the mesh to the clamp region's edges; try another mesh size")
    return tri


def mesh_polygon(pieces: list[np.ndarray], h: float, *,
                 lines: list[np.ndarray] | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Triangulate a polygon with target edge length ``h`` (Delaunay of a lattice).

    Parameters
    ----------
    pieces : list of arrays (k, 2)
        Boundary polylines (m) in order; consecutive pieces share end points; the corners
        between pieces are kept as mesh nodes.
    h : float
        Target element size (m).
    lines : list of arrays (k, 2), optional
        Closed polygons (e.g. a clamp region) whose edges should be mesh lines inside the domain.

    Returns
    -------
    points : array (N, 2)
    triangles : array (M, 3) int, counter-clockwise.
    """
    check_positive("mesh size h", h, allow_symbolic=False)
    outline = np.vstack([p[:-1] for p in pieces])
    check_mesh_elements("mesh size h", abs(_polygon_area(outline)), h)  # before the lattice is allocated
    samples = [_resample(p, h) for p in pieces]
    bnd = np.vstack(samples)
    corner = np.zeros(len(bnd), dtype=bool)
    corner[np.cumsum([0] + [len(q) for q in samples[:-1]])] = True
    a, b = outline, np.roll(outline, -1, axis=0)
    if _polygon_area(outline) <= 0:
        raise InputError("planform outline must be counter-clockwise with positive area")
    extra = []
    for poly in lines or []:
        poly = np.asarray(poly, dtype=float)
        closed = np.vstack([poly, poly[:1]])
        for i in range(len(poly)):
            p0, p1 = closed[i], closed[i + 1]
            pts = _resample(np.array([p0, p1]), h)
            keep = _inside(pts, outline) & (_seg_distance(pts, a, b) > 0.35 * h)
            extra.append(pts[keep])
            for hit in _segment_intersections(p0, p1, a, b):
                # insert the crossing into the ordered boundary, drop close non-corner neighbours
                if np.min(np.linalg.norm(bnd - hit, axis=1)) < 1e-9 * h:
                    corner[np.argmin(np.linalg.norm(bnd - hit, axis=1))] = True
                    continue
                nb = np.roll(bnd, -1, axis=0)
                j = int(np.argmin([_seg_distance(hit[None], bnd[k:k + 1], nb[k:k + 1])[0]
                                   for k in range(len(bnd))]))
                bnd = np.insert(bnd, j + 1, hit, axis=0)
                corner = np.insert(corner, j + 1, True)
                far = (np.linalg.norm(bnd - hit, axis=1) > 0.35 * h) | corner
                bnd, corner = bnd[far], corner[far]
    area = _polygon_area(bnd)
    extra = np.vstack(extra) if extra else np.zeros((0, 2))
    extra = extra[_seg_distance(extra, bnd, bnd) > 0.35 * h]
    lo, hi = outline.min(axis=0), outline.max(axis=0)
    dy = 0.5 * math.sqrt(3.0) * h
    rows = []
    for j, y in enumerate(np.arange(lo[1] + 0.5 * dy, hi[1], dy)):
        xs = np.arange(lo[0] + (0.5 * h if j % 2 else 0.0), hi[0] + h, h)
        rows.append(np.c_[xs, np.full_like(xs, y)])
    lat = np.vstack(rows) if rows else np.zeros((0, 2))
    lat = lat[_inside(lat, outline)]
    lat = lat[_seg_distance(lat, a, b) > 0.5 * h]
    if len(extra):
        lat = lat[_seg_distance(lat, extra, extra) > 0.5 * h]
    pts = np.vstack([bnd, extra, lat])
    tri = Delaunay(pts).simplices
    tri = tri[_inside(pts[tri].mean(axis=1), outline) & (np.abs(_det(pts, tri)) > 1e-10 * h * h)]
    for poly in lines or []:  # make the clamp polygon's edges mesh edges (Lawson flips)
        closed = np.vstack([poly, poly[:1]])
        for p0, p1 in zip(closed[:-1], closed[1:], strict=True):
            on = np.nonzero(_seg_distance(pts, p0[None], p1[None]) < 1e-9 * h)[0]
            on = on[np.argsort((pts[on] - p0) @ (p1 - p0))]
            segs = [(i, j) for i, j in zip(on[:-1], on[1:], strict=True)
                    if _inside(0.5 * (pts[i] + pts[j])[None], outline)[0]]
            tri = _recover_edges(pts, tri, segs)
    det = _det(pts, tri)
    tri[det < 0] = tri[det < 0][:, [0, 2, 1]]
    used, tri = np.unique(tri, return_inverse=True)
    pts, tri = pts[used], tri.reshape(-1, 3)
    mesh_area = 0.5 * np.sum(np.abs(det))
    if abs(mesh_area - area) > 1e-6 * area:
        raise InputError(f"mesh does not fit the outline (area {mesh_area:.6g} vs {area:.6g} m^2): "
                         "the outline is too non-convex for mesh size h; use a smaller h")
    return pts, tri


def mesh_planform(planform: Planform | np.ndarray, h: float, *,
                  lines: list[np.ndarray] | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Mesh a :class:`~flapopt.model.wing.Planform` or a user polygon (V, 2) (m), CCW, root on y = 0."""
    if isinstance(planform, Planform):
        pieces = planform_outline(planform)
    else:
        poly = np.asarray(planform, dtype=float)
        if poly.ndim != 2 or poly.shape[1] != 2 or len(poly) < 3 or not np.all(np.isfinite(poly)):
            raise InputError(f"polygon must be a finite array of shape (V >= 3, 2), got {poly.shape}")
        if _polygon_area(poly) < 0:
            poly = poly[::-1]
        closed = np.vstack([poly, poly[:1]])
        pieces = [closed[i:i + 2] for i in range(len(poly))]
    return mesh_polygon(pieces, h, lines=lines)
