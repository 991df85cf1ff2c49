"""FE modes of a wing as built: membrane plate + leading-edge strut + point masses (Eq. 2.8–2.16).

A :class:`~flapopt.model.wing_definition.WingDefinition` becomes the modal data of the wing
model (ω_k, a_k, b_k of Eq. 2.11–2.12, modal strains of Eq. 2.26–2.28), its mass and inertia
tensor (Eq. 4.8), in one call: :func:`wing_modes`.

Model
-----
* **Membrane**: the Kirchhoff plate of :mod:`flapopt.fem.plate` (Argyris elements, C¹), with
  thickness t(x, y) = t₀ s(x, y) from the definition's distributions: D = E t³/(12(1 − ν²)),
  σ = ρ t.
* **Strut** (the seed's "forewing strut", radial-vein analogue): an Euler–Bernoulli beam with
  Saint-Venant torsion lying on the leading edge, sharing the plate's deflection w. Its bending
  curvature is the plate's w,ss along the edge and its twist rate the derivative of the normal
  slope, w,sn; strain energy ½∫[EI (w,ss)² + GJ (w,sn)²] ds and kinetic energy ½∫m' ẇ² ds,
  integrated on the boundary facets (scikit-fem ``FacetBasis``). EI, GJ ∝ f⁴ and m' ∝ f² with
  the taper f(r/R).

  *Why beams on the edge and not a stiffened strip of plate*: the strut (0.1–1 mm) is far
  narrower than any affordable plate mesh (the element count does not depend on the strut); a
  rod's EI and GJ are exact instead of a plate strip's (which cannot match both of a circular
  section's); and the model stays *affine* in the section and material scales, so the same
  assembled matrices serve every strut diameter and material — the basis of the scaling laws and
  the reduced-order design map in :mod:`flapopt.fem.design_map`. Neglected: the strut's offset
  from the membrane plane and from the edge (d/2), the leading edge's own curvature inside a
  facet (the polygon through the boundary nodes), the strut's rotary inertia (~ m' d²/8).
* **Point masses**: m_p w(p)² in the kinetic energy.
* **Clamp**: the root edge, a root strip or a polygon, as in :func:`flapopt.fem.plate.modal_analysis`.

Scaled form
-----------
With x̂ = x/R, the reference rigidities D₀ = E t₀³/(12(1 − ν²)), σ₀ = ρ t₀ and the strut's EI₀,
GJ₀, m'₀ at f = 1:

    K = (D₀/R²) [K_p + κ_b K_b + κ_t K_t],   M = σ₀R² [M_p + μ M_b + μ_p M_pt],
    κ_b = EI₀/(D₀R), κ_t = GJ₀/(D₀R), μ = m'₀/(σ₀R), μ_p = 1/(σ₀R²),

so ω_k² = D₀/(σ₀R⁴) λ̂_k(κ_b, κ_t, μ, μ_p), a_k = √σ₀ R² â_k(...), and surface strains per unit
modal amplitude scale with (t₀ or strut depth)/(2R³√σ₀). These are the exact scaling laws the
design map uses.
"""

from __future__ import annotations

import dataclasses
import math
from collections import OrderedDict

import numpy as np
from skfem import Basis, BilinearForm, ElementTriArgyris, ElementTriP1, FacetBasis, Functional, LinearForm, MeshTri, asm
from skfem.helpers import dd, ddot, trace

from flapopt.errors import InputError, check_positive
from flapopt.fem.mesh import _seg_distance, check_mesh_elements, mesh_polygon, planform_outline
from flapopt.fem.plate import _clamp_transform, classify, lowest_modes, split_clamped
from flapopt.model.wing import MassProperties, ModalData, Wing, rotate_90
from flapopt.model.wing_definition import WingDefinition, check_thin_membrane, max_chord

__all__ = ["WingFE", "WingModes", "wing_modes", "wing_fe", "elastic_wing", "preset_modal_data", "wing_insect",
           "default_mesh_size", "check_mesh_size",
           "clear_cache", "principal_strain_magnitude"]

CACHE_VERSION = 1
_CACHE_SIZE = 16

STRUT_END_EXCLUSION = 0.05
"""Radius (fraction of R) around a strut end that ends inside the wing, left out of the membrane
peak strain: a stiffener ending on a Kirchhoff plate puts a concentrated force there and the
plate strain is singular (it grows without bound as the mesh is refined)."""


def default_mesh_size(defn: WingDefinition) -> float:
    """min(R, max chord)/12 (m), as :func:`flapopt.fem.plate.modal_analysis`."""
    pf = defn.planform
    cmax = float(np.max(pf.chord(np.linspace(0.0, pf.span, 401))))
    return min(pf.span, cmax) / 12.0


def principal_strain_magnitude(eps: np.ndarray) -> np.ndarray:
    """max(|ε₁|, |ε₂|) of (ε_x, ε_y, γ_xy) in the last axis: |ε̄| + √(((ε_x − ε_y)/2)² + (γ/2)²)."""
    mean = 0.5 * (eps[..., 0] + eps[..., 1])
    rad = np.sqrt((0.5 * (eps[..., 0] - eps[..., 1])) ** 2 + (0.5 * eps[..., 2]) ** 2)
    return np.abs(mean) + rad


# ---------------------------------------------------------------------------------------------
# Geometry: outline with nodes at the strut ends, strut facets
# ---------------------------------------------------------------------------------------------
def _outline(defn: WingDefinition) -> tuple[list[np.ndarray], np.ndarray | None]:
    """Boundary pieces (CCW) with corners at the strut ends, and the strut's polyline (m)."""
    pieces = planform_outline(defn.planform)
    if defn.strut is None:
        return pieces, None
    le = pieces[-1]  # leading edge, tip -> root, y descending
    r0, r1 = defn.strut_span()
    y = le[:, 1]

    def point(r):
        return np.array([float(defn.planform.leading_edge(r)), r])

    inner = le[(y < r1) & (y > r0)]
    strut = np.vstack([point(r1), inner, point(r0)])
    out = pieces[:-1]
    above = le[y > r1]
    if above.size and r1 < defn.planform.span:
        out.append(np.vstack([above, point(r1)]))
    out.append(strut)
    below = le[y < r0]
    if below.size and r0 > 0.0:
        out.append(np.vstack([point(r0), below]))
    return out, strut


# ---------------------------------------------------------------------------------------------
# Assembled model
# ---------------------------------------------------------------------------------------------
@dataclasses.dataclass
class WingFE:
    """The assembled FE model of a definition's geometry, affine in the structural scales.

    Build with :func:`wing_fe` (cached). Matrices are in the scaled variables of the module
    notes; :meth:`solve` combines them for one set of ratios (κ_b, κ_t, μ, μ_p).

    Attributes
    ----------
    span : float
        R (m), the length scale.
    points, triangles : arrays (N, 2) m, (M, 3)
        Moving part of the mesh.
    strut_nodes : array (S,) int
        Vertices on the strut (empty without one).
    n_dofs : int
    """

    span: float
    points: np.ndarray
    triangles: np.ndarray
    strut_nodes: np.ndarray
    strut_tangent: np.ndarray
    membrane_shape_nodes: np.ndarray
    strut_factor_nodes: np.ndarray
    strain_nodes: np.ndarray
    strut_facets: np.ndarray
    clamp_facets: np.ndarray
    K: dict
    M: dict
    f: dict
    dm: dict
    T: object
    nodal_dofs: np.ndarray
    full_moments: dict
    n_elements: int
    mesh_size: float
    _basis: Basis = dataclasses.field(repr=False)

    @property
    def n_dofs(self) -> int:
        return int(self.T.shape[1])

    def matrices(self, kb: float, kt: float, mu: float, mup: float):
        """Reduced (clamped) K̂, M̂ for the ratios (sparse csc)."""
        K = self.K["p"] + kb * self.K["b"] + kt * self.K["t"]
        M = self.M["p"] + mu * self.M["b"] + mup * self.M["pt"]
        return (self.T.T @ K @ self.T).tocsc(), (self.T.T @ M @ self.T).tocsc()

    def solve(self, kb: float, kt: float, mu: float, mup: float, n_modes: int):
        """λ̂ (n,) and M̂-normalised reduced eigenvectors (n_free, n) for the ratios."""
        return lowest_modes(*self.matrices(kb, kt, mu, mup), n_modes)

    def leading_edge_clamped(self, n_modes: int):
        """λ̂ (n,) of the membrane with w = ∇w = 0 along the strut (the infinitely stiff strut).

        By Rayleigh's principle this bounds ω₁ of *any* strut over the same extent from above:
        every deflection admissible here makes the strut's energies vanish.
        """
        if self.strut_facets.size == 0:
            raise InputError("the wing has no strut: nothing to clamp along the leading edge")
        facets = np.union1d(self.clamp_facets, self.strut_facets)
        # exact on the polygonal edge: w and ∇w vanish on every facet (second derivatives are fixed
        # wherever the edge bends), the space the infinitely stiff strut leaves the membrane
        T = _clamp_transform(self._basis, "argyris", self._basis.mesh, facets, kink_degrees=1e-6)
        return lowest_modes((T.T @ self.K["p"] @ T).tocsc(), (T.T @ self.M["p"] @ T).tocsc(), n_modes,
                            vectors=False)

    def hessian_nodes(self, U: np.ndarray) -> np.ndarray:
        """Nodal (w,xx, w,yy, w,xy) of full-DOF fields U (N_dof, n) in scaled units, (n, N, 3)."""
        nd = self.nodal_dofs
        return np.transpose(np.stack([U[nd[3]], U[nd[5]], U[nd[4]]], axis=-1), (1, 0, 2))


def _facet_tangent(w):
    n = w.n
    return np.stack([-n[1], n[0]]), n


def _tHt(H, a, b):
    return np.einsum("i...,ij...,j...->...", a, H, b)


def _assemble(defn: WingDefinition, h: float) -> WingFE:
    pf, mem, st = defn.planform, defn.membrane, defn.strut
    L = pf.span
    region = defn.clamp.region(pf)
    region = None if isinstance(region, str) else region
    pieces, strut_line = _outline(defn)
    pts, tri = mesh_polygon(pieces, h, lines=None if region is None else [region])
    full = MeshTri(np.ascontiguousarray(pts.T / L), np.ascontiguousarray(tri.T, dtype=np.int64))
    nu = mem.material.poisson_ratio

    def shape(x, y):  # t/t0 at physical points
        return mem.shape_at(pf, x, y)

    def gfac(y):  # strut section factor
        return st.factor(np.asarray(y) / L) if st is not None else np.ones_like(np.asarray(y))

    def strut_facets(mesh):
        if strut_line is None:
            return np.zeros(0, dtype=int)
        bf = mesh.boundary_facets()
        ends = mesh.p[:, mesh.facets[:, bf]] * L  # (2, 2, F)
        tol = 1e-6 * h
        on = [(_seg_distance(ends[:, j].T, strut_line[:-1], strut_line[1:]) < tol) for j in (0, 1)]
        return bf[on[0] & on[1]]

    # whole-wing mass moments on the full mesh (the clamped part rotates with the wing too)
    p1 = Basis(full, ElementTriP1(), intorder=6)
    moments = {}
    funcs = (lambda x: 1.0 + 0 * x[0], lambda x: x[0] ** 2, lambda x: x[1] ** 2, lambda x: x[0] * x[1])
    for name, fn in zip(("m", "xx", "yy", "xy"), funcs, strict=True):
        @Functional
        def fm(w, fn=fn):
            return shape(w.x[0] * L, w.x[1] * L) * fn(w.x)
        moments.setdefault("p", []).append(fm.assemble(p1) * L**2 * L ** (0 if name == "m" else 2))
    sf_full = strut_facets(full)
    if sf_full.size:
        fbf = FacetBasis(full, ElementTriP1(), facets=sf_full, intorder=8)
        for name, fn in zip(("m", "xx", "yy", "xy"), funcs, strict=True):
            @Functional
            def fs(w, fn=fn):
                return gfac(w.x[1] * L) ** 2 * fn(w.x)
            moments.setdefault("b", []).append(fs.assemble(fbf) * L * L ** (0 if name == "m" else 2))
    else:
        moments["b"] = [0.0] * 4
    pm = defn.point_masses
    moments["pt"] = [sum(p.mass for p in pm), sum(p.mass * p.x**2 for p in pm), sum(p.mass * p.y**2 for p in pm),
                     sum(p.mass * p.x * p.y for p in pm)]
    moments = {k: np.asarray(v, dtype=float) for k, v in moments.items()}

    m, clamp_facets = split_clamped(full, region, L)
    elem = ElementTriArgyris()
    ib = Basis(m, elem, intorder=2 * elem.maxdeg + 2 if (mem.spanwise or mem.chordwise) else None)

    @BilinearForm
    def kp(u, v, w):
        Hu, Hv = dd(u), dd(v)
        return shape(w.x[0] * L, w.x[1] * L) ** 3 * ((1.0 - nu) * ddot(Hu, Hv) + nu * trace(Hu) * trace(Hv))

    @BilinearForm
    def mp(u, v, w):
        return shape(w.x[0] * L, w.x[1] * L) * u * v

    def lin(which, basis, weight):
        @LinearForm
        def form(v, w):
            return weight(w) * w.x[which] * v if which >= 0 else weight(w) * v
        return asm(form, basis)

    def wp(w):
        return shape(w.x[0] * L, w.x[1] * L)

    def wb(w):
        return gfac(w.x[1] * L) ** 2

    K = {"p": asm(kp, ib)}
    M = {"p": asm(mp, ib)}
    f = {"p": np.stack([lin(0, ib, wp), lin(1, ib, wp)])}
    pb = Basis(m, ElementTriP1())
    dm = {"p": lin(-1, pb, wp)}
    sf = strut_facets(m)
    zero = 0 * K["p"]
    strut_nodes = np.zeros(0, dtype=int)
    strut_tangent = np.zeros((0, 2))
    if sf.size:
        fb = FacetBasis(m, elem, facets=sf, intorder=10)

        @BilinearForm
        def kb(u, v, w):
            t, _ = _facet_tangent(w)
            return gfac(w.x[1] * L) ** 4 * _tHt(dd(u), t, t) * _tHt(dd(v), t, t)

        @BilinearForm
        def kt(u, v, w):
            t, n = _facet_tangent(w)
            return gfac(w.x[1] * L) ** 4 * _tHt(dd(u), t, n) * _tHt(dd(v), t, n)

        @BilinearForm
        def mb(u, v, w):
            return gfac(w.x[1] * L) ** 2 * u * v

        K["b"], K["t"], M["b"] = asm(kb, fb), asm(kt, fb), asm(mb, fb)
        f["b"] = np.stack([lin(0, fb, wb), lin(1, fb, wb)])
        dm["b"] = lin(-1, FacetBasis(m, ElementTriP1(), facets=sf, intorder=8), wb)
        strut_nodes = np.unique(m.facets[:, sf])
        tang = m.p[:, m.facets[1, sf]] - m.p[:, m.facets[0, sf]]
        tang = tang / np.linalg.norm(tang, axis=0)
        tang = tang * np.sign(tang[1] + 1e-12)  # orient along +y (root to tip)
        acc = np.zeros((m.p.shape[1], 2))
        for j in (0, 1):
            np.add.at(acc, m.facets[j, sf], tang.T)
        strut_tangent = acc[strut_nodes] / np.linalg.norm(acc[strut_nodes], axis=1, keepdims=True)
    else:
        K["b"] = K["t"] = M["b"] = zero
        f["b"] = np.zeros_like(f["p"])
        dm["b"] = np.zeros_like(dm["p"])
    # point masses: m_p w(p)^2 (probes interpolate the Argyris field at the point)
    M["pt"] = zero
    f["pt"] = np.zeros_like(f["p"])
    dm["pt"] = np.zeros_like(dm["p"])
    if defn.point_masses:
        xy = np.array([[p.x, p.y] for p in defn.point_masses]) / L
        masses = np.array([p.mass for p in defn.point_masses])
        try:
            P = ib.probes(xy.T)
            P1 = pb.probes(xy.T)
        except ValueError as exc:
            raise InputError(f"a point mass lies outside the moving part of the wing (clamped?): {exc}") from None
        M["pt"] = (P.T @ (P.multiply(masses[:, None]))).tocsr()
        f["pt"] = np.stack([P.T @ (masses * xy[:, 0]), P.T @ (masses * xy[:, 1])])
        dm["pt"] = P1.T @ masses
    T = _clamp_transform(ib, "argyris", m, clamp_facets)
    points = m.p.T * L
    keep = np.ones(points.shape[0], dtype=bool)
    if st is not None:  # leave the singular neighbourhood of free strut ends out of the membrane peak
        for frac in (st.r_start, st.r_end):
            r_end = frac * L
            if 0.0 < frac < 1.0:
                end = np.array([float(pf.leading_edge(r_end)), r_end])
                keep &= np.linalg.norm(points - end, axis=1) > STRUT_END_EXCLUSION * L
    return WingFE(span=L, points=points, triangles=m.t.T.copy(), strut_nodes=strut_nodes,
                  strut_tangent=strut_tangent, membrane_shape_nodes=shape(points[:, 0], points[:, 1]),
                  strut_factor_nodes=gfac(points[strut_nodes, 1]) if st is not None else np.zeros(0),
                  strain_nodes=np.nonzero(keep)[0], strut_facets=sf, clamp_facets=clamp_facets,
                  K=K, M=M, f=f, dm=dm, T=T, nodal_dofs=ib.nodal_dofs, full_moments=moments,
                  n_elements=int(m.t.shape[1]), mesh_size=h, _basis=ib)


# ---------------------------------------------------------------------------------------------
# Scales of a definition
# ---------------------------------------------------------------------------------------------
def scales(defn: WingDefinition) -> dict[str, float]:
    """Reference rigidities and the dimensionless ratios of the scaled form (module notes).

    Returns D0 (N·m), sigma0 (kg/m²), EI0, GJ0 (N·m²), m0 (kg/m), depth0 (m, strut depth at
    f = 1), and kb, kt, mu, mup (-).
    """
    mem, st = defn.membrane, defn.strut
    L = defn.planform.span
    E, nu, rho, t0 = mem.material.youngs_modulus, mem.material.poisson_ratio, mem.material.density, mem.thickness
    D0 = E * t0**3 / (12.0 * (1.0 - nu * nu))
    s0 = rho * t0
    out = {"D0": D0, "sigma0": s0, "EI0": 0.0, "GJ0": 0.0, "m0": 0.0, "depth0": 0.0}
    if st is not None:
        sec = st.section_properties()
        out.update(EI0=st.bending_stiffness, GJ0=st.torsional_stiffness, m0=st.line_mass, depth0=sec["depth"])
    out.update(kb=out["EI0"] / (D0 * L), kt=out["GJ0"] / (D0 * L), mu=out["m0"] / (s0 * L), mup=1.0 / (s0 * L * L))
    return out


# ---------------------------------------------------------------------------------------------
# Result
# ---------------------------------------------------------------------------------------------
@dataclasses.dataclass
class WingModes:
    """Modes, mass properties and modal strains of a wing definition (SI).

    Attributes
    ----------
    natural_frequency : array (n,)
        ω_k (rad/s), ascending.
    a, a_nodal : arrays (n, 2)
        a_k = ∫ φ_k (x, y) dm (Eq. 2.11) by the element basis, and by the nodal sum of Eq. 2.15
        (√kg·m); membrane, strut and point masses included.
    labels : tuple of str
        "bending", "torsion" or "chordwise" (:func:`flapopt.fem.plate.classify`).
    fractions : array (n, 3)
        Mass shares (bending, torsion, chordwise).
    points, triangles : arrays (N, 2) m, (M, 3)
        Moving part of the mesh.
    nodal_shape : array (N, n)
        φ_k at the vertices (1/√kg), ∫ φ_k φ_l dm = δ_kl (Eq. 2.9).
    nodal_mass : array (N,)
        dm_i (kg) of the moving part (membrane hat-function masses + strut + point masses).
    membrane_strain : array (n, N, 3)
        (ε_x, ε_y, γ_xy) at z = +t/2 per unit q_k at the vertices (1/(√kg·m)), Eq. 2.26–2.28.
    membrane_strain_peak : array (n,)
        max over vertices of max(|ε₁|, |ε₂|) per unit q_k (1/(√kg·m)), leaving out the vertices
        within :data:`STRUT_END_EXCLUSION` · R of a strut end inside the wing (singular there).
    strut_strain_peak : array (n,)
        max over strut vertices of the axial surface strain (depth/2)|w,ss| per unit q_k
        (zeros without a strut).
    mass_properties : MassProperties
        The whole wing's mass and inertia (Eq. 4.8) integrated on the mesh (clamped part included).
    moving_mass : float
        Mass of the moving part (kg).
    mesh_size : float
    n_elements : int
    """

    natural_frequency: np.ndarray
    a: np.ndarray
    a_nodal: np.ndarray
    labels: tuple
    fractions: np.ndarray
    points: np.ndarray
    triangles: np.ndarray
    nodal_shape: np.ndarray
    nodal_mass: np.ndarray
    membrane_strain: np.ndarray
    membrane_strain_peak: np.ndarray
    strut_strain_peak: np.ndarray
    strut_nodes: np.ndarray
    mass_properties: MassProperties
    moving_mass: float
    mesh_size: float
    n_elements: int
    definition: WingDefinition = dataclasses.field(repr=False)
    reduced_vectors: np.ndarray = dataclasses.field(repr=False)

    n_modes = property(lambda self: int(self.natural_frequency.size), doc="number of modes n")
    natural_frequency_hz = property(lambda self: self.natural_frequency / (2.0 * math.pi), doc="ω_k/2π (Hz)")

    @property
    def first_moment(self) -> np.ndarray:
        """c_k = ∫ φ_k dm (√kg), (n,), by the nodal sum: what a rigid translation of the wing excites in
        mode k. It moves a_x with the pitch axis (a_x' = a_x + Δx c_k for an axis moved by Δx) and is the
        modes' linear-momentum coupling of :mod:`flapopt.model.free_flight` (``modal_first_moment``)."""
        return self.nodal_shape.T @ self.nodal_mass

    @property
    def mode_centroid(self) -> np.ndarray:
        """a_k,y / (c_k R) (n,): the spanwise centroid of mode k's modal mass over the span — 0.6554 for a
        chordwise-rigid clamped-free beam mode on the semi-elliptic chord (``BEAM_MODE_CENTROID``)."""
        return self.a[:, 1] / (self.first_moment * self.definition.planform.span)

    @property
    def b(self) -> np.ndarray:
        """b_k = a_k rotated by +90° (Eq. 2.12), (n, 2), √kg·m."""
        return rotate_90(self.a)

    def to_modal_data(self, *, modes=None, damping_ratio=None, natural_frequency=None, strain_nodes=None,
                      source: str | None = None) -> ModalData:
        """The model core's :class:`~flapopt.model.wing.ModalData`.

        Parameters
        ----------
        modes : sequence of int, optional
            Which modes (0-based), default all.
        damping_ratio : float or array, optional
            ζ_k; default the definition's ``damping_ratio``.
        natural_frequency : array, optional
            Replace ω_k (rad/s), e.g. after stiffness scaling.
        strain_nodes : sequence of int, optional
            Vertices whose membrane strains are attached (Eq. 2.26–2.28).
        """
        idx = np.arange(self.n_modes) if modes is None else np.asarray(modes, dtype=int)
        if idx.size == 0 or np.any(idx < 0) or np.any(idx >= self.n_modes):
            raise InputError(f"modes must be indices in [0, {self.n_modes - 1}], got {modes!r}")
        zeta = self.definition.damping_ratio if damping_ratio is None else damping_ratio
        w = self.natural_frequency[idx] if natural_frequency is None else natural_frequency
        pts = eps = None
        if strain_nodes is not None:
            nodes = np.asarray(strain_nodes, dtype=int)
            pts = self.points[nodes]
            eps = self.membrane_strain[idx][:, nodes, :]
        return ModalData(natural_frequency=np.broadcast_to(np.asarray(w, float), (idx.size,)).copy(),
                         damping_ratio=np.broadcast_to(np.asarray(zeta, float), (idx.size,)).copy(),
                         a=self.a[idx], strain_points=pts, modal_strain=eps,
                         labels=tuple(self.labels[i] for i in idx),
                         source=source or f"flapopt.fem.wing_modes: {self.definition.name}, Argyris plate + "
                                          f"leading-edge beam, {self.n_elements} elements")

    def shape_error(self) -> np.ndarray:
        """Σ_i φ_ik φ_il dm_i − δ_kl with the nodal masses (a lumped check of Eq. 2.9), (n, n)."""
        G = self.nodal_shape.T @ (self.nodal_mass[:, None] * self.nodal_shape)
        return G - np.eye(self.n_modes)


def _modes_from(fe: WingFE, defn: WingDefinition, n_modes: int) -> WingModes:
    s = scales(defn)
    L = fe.span
    lam, V = fe.solve(s["kb"], s["kt"], s["mu"], s["mup"], n_modes)
    U = fe.T @ V
    vert = U[fe.nodal_dofs[0]]
    sgn = np.sign(vert[np.argmax(np.abs(vert), axis=0), np.arange(n_modes)])
    U, V, vert = U * sgn, V * sgn, vert * sgn
    sig = s["sigma0"]
    omega = np.sqrt(np.maximum(lam, 0.0) * s["D0"] / (sig * L**4))
    fvec = fe.f["p"] + s["mu"] * fe.f["b"] + s["mup"] * fe.f["pt"]
    a = math.sqrt(sig) * L * L * (fvec @ U).T
    phi = vert / math.sqrt(sig * L * L)
    dm = sig * L * L * (fe.dm["p"] + s["mu"] * fe.dm["b"]) + fe.dm["pt"]
    a_nodal = np.stack([phi.T @ (fe.points[:, 0] * dm), phi.T @ (fe.points[:, 1] * dm)], axis=1)
    fractions = classify(fe.points, dm, phi)
    names = np.array(["bending", "torsion", "chordwise"])
    H = fe.hessian_nodes(U) / (L**3 * math.sqrt(sig))  # physical w,xx w,yy w,xy per unit q
    z = 0.5 * defn.membrane.thickness * fe.membrane_shape_nodes
    eps = -z[None, :, None] * np.stack([H[..., 0], H[..., 1], 2.0 * H[..., 2]], axis=-1)
    peak = principal_strain_magnitude(eps[:, fe.strain_nodes]).max(axis=1)
    speak = np.zeros(n_modes)
    if fe.strut_nodes.size:
        t = fe.strut_tangent
        Hs = H[:, fe.strut_nodes, :]
        wss = Hs[..., 0] * t[:, 0] ** 2 + 2 * Hs[..., 2] * t[:, 0] * t[:, 1] + Hs[..., 1] * t[:, 1] ** 2
        speak = np.max(0.5 * s["depth0"] * fe.strut_factor_nodes * np.abs(wss), axis=1)
    mo = fe.full_moments
    tot = sig * mo["p"] + s["m0"] * mo["b"] + mo["pt"]
    mp = MassProperties(mass=float(tot[0]), I_xx=float(tot[2]), I_yy=float(tot[1]), I_xy=float(tot[3]))
    return WingModes(natural_frequency=omega, a=a, a_nodal=a_nodal,
                     labels=tuple(names[np.argmax(fractions, axis=1)].tolist()), fractions=fractions,
                     points=fe.points, triangles=fe.triangles, nodal_shape=phi, nodal_mass=dm,
                     membrane_strain=eps, membrane_strain_peak=peak, strut_strain_peak=speak,
                     strut_nodes=fe.strut_nodes, mass_properties=mp, moving_mass=float(dm.sum()),
                     mesh_size=fe.mesh_size, n_elements=fe.n_elements, definition=defn, reduced_vectors=V)


# ---------------------------------------------------------------------------------------------
# Cached entry points
# ---------------------------------------------------------------------------------------------
_FE_CACHE: OrderedDict = OrderedDict()
_MODES_CACHE: OrderedDict = OrderedDict()


def clear_cache() -> None:
    """Forget the in-process FE caches."""
    _FE_CACHE.clear()
    _MODES_CACHE.clear()


def _remember(cache: OrderedDict, key, value):
    cache[key] = value
    cache.move_to_end(key)
    while len(cache) > _CACHE_SIZE:
        cache.popitem(last=False)
    return value


def geometry_key(defn: WingDefinition, mesh_size: float) -> tuple:
    """What the assembled matrices depend on: geometry, distributions, ν of the membrane, clamp,
    point masses, strut extent and taper, mesh size — not t₀, E, ρ or the strut's size."""
    c = defn.canonical()
    mem = dict(c["membrane"])
    mem.pop("thickness_um")
    mat = mem.pop("material")
    nu = (mat if isinstance(mat, dict) else defn.membrane.material.to_dict())["poisson_ratio"]
    strut = None
    if "strut" in c:
        strut = {k: v for k, v in c["strut"].items() if k in ("r_start_over_span", "r_end_over_span", "taper")}
    pm = [(p["x_mm"], p["y_mm"], p["mass_mg"]) for p in c.get("point_mass", [])]  # M_pt holds the masses
    import json

    return (CACHE_VERSION, json.dumps([c["planform"], mem, nu, strut, c["clamp"], pm], sort_keys=True),
            float(mesh_size))


def check_mesh_size(defn: WingDefinition, mesh_size: float | None, name: str = "mesh_size") -> float:
    """The mesh size (m) for ``defn``, checked before any meshing; ``name`` is the option that set it.

    Refuses a non-positive size, one coarser than half the smaller of span and largest chord, and
    one that would give more than :data:`flapopt.fem.mesh.MAX_ELEMENTS` triangles. Also checks the
    membrane against the thin-plate limit (:func:`flapopt.model.wing.check_thin_plate`), the same
    check as ``flapopt modes`` and the wing-file loader.
    """
    h = default_mesh_size(defn) if mesh_size is None else mesh_size
    if isinstance(h, bool) or not isinstance(h, int | float | np.floating) or not (math.isfinite(h) and h > 0):
        raise InputError(f"{name} must be a finite number > 0, got {h!r}")
    h = float(h)
    pf = defn.planform
    cmax = max_chord(pf)
    if h > 0.5 * min(pf.span, cmax):
        raise InputError(f"{name} {h * 1e3:g} mm is too coarse for a {pf.span * 1e3:g} x {cmax * 1e3:g} mm wing "
                         f"(at most half of the smaller, {0.5 * min(pf.span, cmax) * 1e3:g} mm)")
    check_mesh_elements(name, pf.area, h)
    check_thin_membrane(defn, f"{defn.name}: membrane thickness")
    return h


def wing_fe(defn: WingDefinition, mesh_size: float | None = None) -> WingFE:
    """The assembled (cached in-process) FE model of the definition's geometry."""
    h = check_mesh_size(defn, mesh_size)
    key = geometry_key(defn, h)
    if key in _FE_CACHE:
        _FE_CACHE.move_to_end(key)
        return _FE_CACHE[key]
    return _remember(_FE_CACHE, key, _assemble(defn, h))


def wing_modes(defn: WingDefinition, *, n_modes: int = 4, mesh_size: float | None = None,
               cache: bool = True) -> WingModes:
    """FE modes of a wing definition (Argyris plate + leading-edge beam + point masses).

    Parameters
    ----------
    defn : WingDefinition
    n_modes : int
        Number of lowest modes.
    mesh_size : float, optional
        Target element size h (m); default :func:`default_mesh_size`.
    cache : bool
        Reuse results in this process, keyed by the definition's SHA-256
        (:meth:`~flapopt.model.wing_definition.WingDefinition.digest`) and the settings; the
        assembled matrices are reused across designs of the same geometry.

    Returns
    -------
    WingModes
    """
    if isinstance(n_modes, bool) or int(n_modes) != n_modes or n_modes < 1:
        raise InputError(f"n_modes must be a positive integer, got {n_modes!r}")
    h = check_mesh_size(defn, mesh_size)  # also for cache=False, which assembles directly
    key = (CACHE_VERSION, defn.digest(), int(n_modes), h)
    if cache and key in _MODES_CACHE:
        _MODES_CACHE.move_to_end(key)
        return _MODES_CACHE[key]
    fe = wing_fe(defn, h) if cache else _assemble(defn, h)
    res = _modes_from(fe, defn, int(n_modes))
    return _remember(_MODES_CACHE, key, res) if cache else res


def elastic_wing(defn: WingDefinition, *, n_modes: int = 1, natural_frequency_hz: float | None = None,
                 damping_ratio: float | None = None, mesh_size: float | None = None) -> Wing:
    """The elastic :class:`~flapopt.model.wing.Wing` of a definition: exact mass properties and
    the FE modes of its own planform and mass.

    ``natural_frequency_hz`` puts mode 1 there by stiffness scaling (all E multiplied by the same
    factor: ω ∝ √E exactly, shapes and a_k unchanged, as in §5.2.1).
    """
    res = wing_modes(defn, n_modes=n_modes, mesh_size=mesh_size)
    w = None
    if natural_frequency_hz is not None:
        check_positive("natural_frequency_hz", natural_frequency_hz, allow_symbolic=False)
        w = res.natural_frequency * (2 * math.pi * natural_frequency_hz / res.natural_frequency[0])
    modes = res.to_modal_data(damping_ratio=damping_ratio, natural_frequency=w)
    return Wing(defn.planform, defn.mass_properties(), modes, defn.name, defn.source or "wing definition")


def preset_modal_data(name: str, *, n_modes: int = 1, natural_frequency_hz: float | None = None,
                      damping_ratio: float | None = None, mesh_size: float | None = None) -> ModalData:
    """FE modal data of a preset from its own definition file (its planform, membrane and mass).

    For elastic runs of any preset (e.g. ``flapopt wingbeat --preset bumblebee
    --natural-frequency-hz 300``): ``natural_frequency_hz`` puts mode 1 there by stiffness
    scaling (ω ∝ √E, a_k unchanged, §5.2.1); otherwise the frequencies are those of the file's
    material. The Table 5.1 hover keeps the seed's own a₁ (:func:`flapopt.model.presets.hawkmoth_ch5`).
    """
    from flapopt.model.presets import preset_definition

    return elastic_wing(preset_definition(name), n_modes=n_modes, natural_frequency_hz=natural_frequency_hz,
                        damping_ratio=damping_ratio, mesh_size=mesh_size).modes


def wing_insect(definition, *, rigid: bool = False, n_modes: int = 1, natural_frequency_hz: float | None = None,
                damping_ratio: float | None = None, mesh_size: float | None = None):
    """The :class:`~flapopt.model.presets.Insect` of a wing definition (a path or a definition).

    For ``flapopt wingbeat --wing FILE``: the file's flier and coefficients, Table 4.1 harmonic
    kinematics at its flapping frequency, and its wing — rigid, or with its own FE modes
    (``natural_frequency_hz`` puts mode 1 there by stiffness scaling; ``damping_ratio`` overrides
    the file's ζ).
    """
    from flapopt.model.presets import insect_from_definition
    from flapopt.model.wing_file import load_wing_definition

    defn = definition if isinstance(definition, WingDefinition) else load_wing_definition(definition)
    wing = defn.rigid_wing() if rigid else elastic_wing(
        defn, n_modes=n_modes, natural_frequency_hz=natural_frequency_hz, damping_ratio=damping_ratio,
        mesh_size=mesh_size)
    return insect_from_definition(defn, wing)
