"""Kirchhoff-plate modal analysis of a flat wing with scikit-fem (seed Eq. 2.8–2.16, 2.26–2.28).

The seed obtains mode shapes, nodal masses and modal strains from ABAQUS (§2.3.1, Ch. 3 and
§5.2.1). This module computes them with thin-plate (Kirchhoff) finite elements instead, so a
wing description becomes the :class:`flapopt.model.wing.ModalData` of the modal wing model in one call
(:func:`modal_analysis` then :meth:`PlateModes.to_modal_data`).

Model
-----
Out-of-plane deflection ``w(x, y)`` of a flat plate in the wing frame (span along +y from the
root, chord along x, normal z), isotropic material (E, ν), thickness t(x, y) and density
ρ(x, y) (uniform or callables). Bending stiffness ``D = E t³ / (12 (1 − ν²))``; strain energy
``½ ∫ D [(1 − ν) w,αβ w,αβ + ν (Δw)²] dA`` (the Hessian form of scikit-fem's ``ex02``, which
gives the right natural conditions on free edges); kinetic energy ``½ ∫ ρ t ẇ² dA``
(rotary inertia neglected). Elements: Argyris (C¹ quintic, default) or Morley (non-conforming
quadratic), both from scikit-fem; eigenpairs by :func:`lowest_modes`.

Boundary conditions ("what is clamped")
---------------------------------------
``clamp="root"``: w = 0 and ∇w = 0 along the root edge y = 0 (ABAQUS "Encastre" of §2.3.1).
``clamp=polygon``: the elements whose centroid lies in the polygon (m, wing frame) are removed
(they do not move), and the interface between them and the rest of the wing is clamped
(w = 0, ∇w = 0 there). The mesher puts mesh lines on the polygon's edges, so the clamped region
is the polygon ∩ wing up to the curved-boundary approximation. For Argyris the tangential second
derivatives w,tt and w,nt are also zero along the clamp line (they follow from w = ∇w = 0), w,nn
is free; at a corner of the clamp line all second derivatives are fixed.

Outputs per mode (all SI)
-------------------------
ω_k (rad/s); φ_k normalised to the mass, ∫ φ_k φ_l dm = δ_kl (Eq. 2.9; 1/√kg); a_k by
integrating over the element basis (consistent form of Eq. 2.11), and by the nodal-mass sum of
Eq. 2.15 with the seed's "unit-load reaction" nodal masses dm_i = ∫ ρ t N_i dA (N_i the linear
hat functions, what a unit gravity load on linear shells reports); b_k = a_k rotated by +90°
(Eq. 2.12, 2.16); a bending / torsion / chordwise classification; surface strains per unit modal
amplitude at z = +t/2 (Eq. 2.26–2.28): ε_x = −z w,xx, ε_y = −z w,yy, γ_xy = −2 z w,xy
(1/(√kg·m)).

Mode sign: eigenvectors have no sign; each mode is flipped so that its largest nodal
deflection is positive. The seed's Table 5.1 a₁ = −0.55 ê_y √g·cm is the opposite sign.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable

import numpy as np
import scipy.linalg
import scipy.sparse as sp
import scipy.sparse.linalg as sla
from skfem import (
    Basis,
    BilinearForm,
    ElementTriArgyris,
    ElementTriMorley,
    ElementTriP1,
    Functional,
    LinearForm,
    MeshTri,
    asm,
)
from skfem.helpers import dd, ddot, trace

from flapopt.errors import InputError, check_choice, check_positive, check_range
from flapopt.fem.mesh import (
    MAX_ELEMENTS,
    _inside,
    _polygon_area,
    check_mesh_elements,
    mesh_planform,
    mesh_polygon,
    planform_outline,
    rectangle_planform,
    triangle_planform,
)
from flapopt.model.wing import MassProperties, ModalData, Planform, check_thin_plate, rotate_90

__all__ = [
    "PlateModes",
    "modal_analysis",
    "mesh_planform",
    "mesh_polygon",
    "planform_outline",
    "triangle_planform",
    "rectangle_planform",
    "youngs_modulus_for_frequency",
    "frequency_for_youngs_modulus",
]

ELEMENTS = ("argyris", "morley")

Field = float | Callable[[np.ndarray, np.ndarray], np.ndarray]


# ---------------------------------------------------------------------------------------------
# Result
# ---------------------------------------------------------------------------------------------


@dataclasses.dataclass
class PlateModes:
    """Mass-normalised plate modes (Eq. 2.8–2.10) and the quantities derived from them.

    Internally the FE problem is solved in scaled coordinates x̂ = x / L with areal density
    μ̂ = ρ t / μ₀ and D̂ = D / D₀, so ``ω² = λ̂ D₀ / (μ₀ L⁴)`` and ``φ = φ̂ / sqrt(μ₀ L²)``.

    Attributes
    ----------
    natural_frequency : array (n,)
        ω_k (rad/s), ascending.
    points : array (N, 2)
        Mesh vertices (m) of the moving part of the wing.
    triangles : array (M, 3)
    nodal_shape : array (N, n)
        φ_k at the vertices (1/√kg).
    nodal_mass : array (N,)
        dm_i = ∫ ρ t N_i dA (kg), the seed's unit-load reaction masses (Eq. 2.15).
    a : array (n, 2)
        a_k = ∫ φ_k (x, y) dm by the element basis (Eq. 2.11), √kg·m.
    a_nodal : array (n, 2)
        a_k by the nodal sum of Eq. 2.15, √kg·m.
    labels : tuple of str
        "bending", "torsion" or "chordwise" (largest share of the modal mass, see
        :meth:`classify`).
    fractions : array (n, 3)
        Mass shares (bending, torsion, chordwise) of each mode.
    mass : float
        Mass of the moving (meshed) part (kg).
    second_moments : array (3,)
        (∫x² dm, ∫y² dm, ∫xy dm) of the moving part (kg·m²).
    element, youngs_modulus, poisson_ratio : str, float, float
    """

    natural_frequency: np.ndarray
    points: np.ndarray
    triangles: np.ndarray
    nodal_shape: np.ndarray
    nodal_mass: np.ndarray
    a: np.ndarray
    a_nodal: np.ndarray
    labels: tuple
    fractions: np.ndarray
    mass: float
    second_moments: np.ndarray
    element: str
    youngs_modulus: float
    poisson_ratio: float
    clamp_facets: np.ndarray
    _basis: Basis = dataclasses.field(repr=False)
    _dofs: np.ndarray = dataclasses.field(repr=False)
    _scale: tuple = dataclasses.field(repr=False)
    _thickness: Field = dataclasses.field(repr=False)
    _areal_density: Callable = dataclasses.field(repr=False)

    n_modes = property(lambda self: int(self.natural_frequency.size), doc="number of modes n")
    natural_frequency_hz = property(lambda self: self.natural_frequency / (2.0 * math.pi), doc="ω_k/2π (Hz)")

    @property
    def b(self) -> np.ndarray:
        """b_k = a_k rotated by +90° (Eq. 2.12), (n, 2), √kg·m."""
        return rotate_90(self.a)

    @property
    def b_nodal(self) -> np.ndarray:
        """b_k by the nodal sum of Eq. 2.16, (n, 2), √kg·m."""
        xy = self.points
        return np.stack([self.nodal_shape.T @ (-xy[:, 1] * self.nodal_mass),
                         self.nodal_shape.T @ (xy[:, 0] * self.nodal_mass)], axis=1)

    def mass_matrix_check(self, intorder: int | None = None) -> np.ndarray:
        """∫ φ_k φ_l dm (n, n), by quadrature of the interpolated mode fields (Eq. 2.9).

        An independent path from the sparse mass matrix used in the eigensolution: the modes
        are interpolated at the quadrature points of a fresh basis and the products integrated
        with :class:`skfem.Functional`. ``intorder`` changes the quadrature (default: the
        element's); note that scikit-fem's global-monomial Argyris basis carries ~1e-8 relative
        round-off, which shows up when the quadrature differs from the one of the assembly.
        """
        L, mu0, _ = self._scale
        ib = self._basis
        fresh = (Basis(ib.mesh, ib.elem, intorder=intorder) if intorder
                 else Basis(ib.mesh, ib.elem, quadrature=(ib.X, ib.W)))
        mu = self._areal_density

        @Functional
        def prod(w):
            return mu(w.x[0] * L, w.x[1] * L) / mu0 * w["a"] * w["b"]

        fields = [fresh.interpolate(self._dofs[:, k]) for k in range(self.n_modes)]
        G = np.zeros((self.n_modes, self.n_modes))
        for k in range(self.n_modes):
            for j in range(k, self.n_modes):
                G[k, j] = G[j, k] = prod.assemble(fresh, a=fields[k], b=fields[j])
        return G  # φ̂ normalised with μ̂ = ρt/μ₀ over x̂: this is ∫ φ_k φ_l dm in SI

    def strains(self, points) -> np.ndarray:
        """Surface strains per unit modal amplitude at z = +t/2 (Eq. 2.26–2.28).

        Parameters
        ----------
        points : array (p, 2)
            (x, y) in m, inside the moving part of the wing.

        Returns
        -------
        array (n, p, 3)
            (ε_x, ε_y, γ_xy) = −z (w,xx, w,yy, 2 w,xy) with z = t/2, 1/(√kg·m).
        """
        pts = np.atleast_2d(np.asarray(points, dtype=float))
        if pts.ndim != 2 or pts.shape[1] != 2 or not np.all(np.isfinite(pts)):
            raise InputError(f"strain points must be finite, shape (p, 2); got {pts.shape}")
        L, mu0, _ = self._scale
        ib = self._basis
        mesh = ib.mesh
        xs = pts.T / L
        try:
            tind = mesh.element_finder()(xs[0], xs[1])
        except ValueError as exc:
            raise InputError(f"strain points outside the moving part of the wing: {pts.tolist()}") from exc
        tind = np.asarray(tind)
        if np.any(tind < 0):
            raise InputError(f"strain points outside the moving part of the wing: {pts[tind < 0].tolist()}")
        Xref = mesh.mapping().invF(xs[:, :, None], tind=tind)
        out = np.zeros((self.n_modes, pts.shape[0], 3))
        z = 0.5 * _eval_field(self._thickness, pts[:, 0], pts[:, 1])
        fac = 1.0 / (L * L * math.sqrt(mu0 * L * L))
        for j in range(pts.shape[0]):
            cb = Basis(mesh, ib.elem, elements=np.array([tind[j]]),
                       quadrature=(Xref[:, j, :], np.array([1.0])))
            for k in range(self.n_modes):
                H = cb.interpolate(self._dofs[:, k]).hess[:, :, 0, 0] * fac
                out[k, j] = -z[j] * np.array([H[0, 0], H[1, 1], 2.0 * H[0, 1]])
        return out

    def nodal_strains(self) -> np.ndarray:
        """Strains per unit modal amplitude at the vertices, (n, N, 3), 1/(√kg·m).

        Argyris: exact (the Hessian is a nodal degree of freedom). Morley: the element-constant
        Hessian averaged over the elements around each vertex.
        """
        L, mu0, _ = self._scale
        ib = self._basis
        fac = 1.0 / (L * L * math.sqrt(mu0 * L * L))
        N = self.points.shape[0]
        if self.element == "argyris":
            nd = ib.nodal_dofs
            H = np.stack([self._dofs[nd[3]], self._dofs[nd[5]], 2.0 * self._dofs[nd[4]]], axis=-1)
        else:
            cb = Basis(ib.mesh, ib.elem, quadrature=(np.array([[1 / 3], [1 / 3]]), np.array([0.5])))
            H = np.zeros((N, self.n_modes, 3))
            cnt = np.bincount(self.triangles.ravel(), minlength=N)[:, None]
            for k in range(self.n_modes):
                hk = cb.interpolate(self._dofs[:, k]).hess[:, :, :, 0]
                he = np.stack([hk[0, 0], hk[1, 1], 2.0 * hk[0, 1]], axis=-1)
                for c in range(3):
                    H[:, k, c] = np.bincount(self.triangles.ravel(),
                                             np.repeat(he[:, c], 3), minlength=N) / cnt[:, 0]
        z = 0.5 * _eval_field(self._thickness, self.points[:, 0], self.points[:, 1])
        return np.transpose(-z[:, None, None] * H * fac, (1, 0, 2))

    def shape_at(self, points) -> np.ndarray:
        """φ_k at points (p, 2) m → (n, p), 1/√kg."""
        L, mu0, _ = self._scale
        P = self._basis.probes(np.asarray(points, dtype=float).T / L)
        return (P @ self._dofs).T / math.sqrt(mu0 * L * L)

    def to_modal_data(self, *, damping_ratio=0.0, strain_points=None, consistent: bool = True,
                      natural_frequency=None, source: str | None = None) -> ModalData:
        """The model core's :class:`~flapopt.model.wing.ModalData` (a_k consistent or nodal-sum)."""
        eps = None
        if strain_points is not None:
            strain_points = np.atleast_2d(np.asarray(strain_points, dtype=float))
            eps = self.strains(strain_points)
        w = self.natural_frequency if natural_frequency is None else natural_frequency
        return ModalData(
            natural_frequency=np.broadcast_to(np.asarray(w, dtype=float), (self.n_modes,)).copy(),
            damping_ratio=np.broadcast_to(np.asarray(damping_ratio, dtype=float), (self.n_modes,)).copy(),
            a=self.a if consistent else self.a_nodal,
            strain_points=strain_points, modal_strain=eps, labels=tuple(self.labels),
            source=source or f"flapopt.fem.plate {self.element} plate, E = {self.youngs_modulus:.6g} Pa, "
                             f"nu = {self.poisson_ratio:g}, {len(self.triangles)} elements",
        )

    def scaled_to_frequency(self, omega1: float, mode: int = 0) -> tuple[float, np.ndarray]:
        """E and all ω_k when mode ``mode`` is put at ``omega1`` (rad/s) by scaling E (ω ∝ √E)."""
        E = youngs_modulus_for_frequency(omega1, self.natural_frequency[mode], self.youngs_modulus)
        return E, self.natural_frequency * (omega1 / self.natural_frequency[mode])

    def mass_properties(self) -> MassProperties:
        """Mass properties of the *moving* (meshed) part, consistent integration (kg, kg·m²)."""
        sxx, syy, sxy = self.second_moments
        return MassProperties(mass=self.mass, I_xx=syy, I_yy=sxx, I_xy=sxy)


def youngs_modulus_for_frequency(omega_target: float, omega_ref: float, youngs_modulus_ref: float) -> float:
    """E giving ω_target for a plate whose ω is ω_ref at E_ref: E = E_ref (ω_target/ω_ref)².

    Valid when E is uniform over the plate (K ∝ E, M independent of E), as in §5.2.1.
    """
    check_positive("omega_target", omega_target, allow_symbolic=False)
    check_positive("omega_ref", omega_ref, allow_symbolic=False)
    check_positive("youngs_modulus_ref", youngs_modulus_ref, allow_symbolic=False)
    return float(youngs_modulus_ref * (omega_target / omega_ref) ** 2)


def frequency_for_youngs_modulus(youngs_modulus: float, omega_ref: float, youngs_modulus_ref: float) -> float:
    """ω = ω_ref sqrt(E / E_ref) (rad/s), the inverse of :func:`youngs_modulus_for_frequency`."""
    check_positive("youngs_modulus", youngs_modulus, allow_symbolic=False)
    check_positive("omega_ref", omega_ref, allow_symbolic=False)
    check_positive("youngs_modulus_ref", youngs_modulus_ref, allow_symbolic=False)
    return float(omega_ref * math.sqrt(youngs_modulus / youngs_modulus_ref))


# ---------------------------------------------------------------------------------------------
# Assembly and solution
# ---------------------------------------------------------------------------------------------
def _eval_field(f: Field, x, y) -> np.ndarray:
    x = np.asarray(x, dtype=float)
    if callable(f):
        return np.broadcast_to(np.asarray(f(x, np.asarray(y, dtype=float)), dtype=float), x.shape)
    return np.full(x.shape, float(f))


def _stiffness_form(bending: Callable, L: float, D0: float, nu: float) -> BilinearForm:
    @BilinearForm
    def form(u, v, w):
        Hu, Hv = dd(u), dd(v)
        Dh = bending(w.x[0] * L, w.x[1] * L) / D0
        return Dh * ((1.0 - nu) * ddot(Hu, Hv) + nu * trace(Hu) * trace(Hv))
    return form


def _mass_form(areal_density: Callable, L: float, mu0: float) -> BilinearForm:
    @BilinearForm
    def form(u, v, w):
        return areal_density(w.x[0] * L, w.x[1] * L) / mu0 * u * v
    return form


def _moment_form(areal_density: Callable, L: float, mu0: float, which: int) -> LinearForm:
    @LinearForm
    def form(v, w):
        mu = areal_density(w.x[0] * L, w.x[1] * L) / mu0
        return mu * w.x[which] * v if which >= 0 else mu * v
    return form


def _clamp_transform(ib: Basis, element: str, mesh: MeshTri, facets: np.ndarray, *,
                     kink_degrees: float = 15.0):
    """Sparse T (N_dof × N_free) with u = T ũ imposing w = 0, ∇w = 0 on the clamp facets.

    Morley: nodal w and facet normal slope. Argyris: w, w_x, w_y, the facet normal slope, and
    at each clamp node the second derivatives restricted to the direction (w_xx, w_xy, w_yy) ∝
    (n_x², n_x n_y, n_y²) with n the clamp-line normal (w,tt = w,nt = 0); all fixed at corners
    (facets meeting at more than ``kink_degrees``). ``kink_degrees`` ≈ 0 makes the constraint
    exact on a polygonal line (w ≡ 0 and ∇w ≡ 0 on every facet: all second derivatives fixed
    wherever the line bends at all); the default 15° treats a finely resampled curve as smooth.
    """
    nd, fd = ib.nodal_dofs, ib.facet_dofs
    nodes = np.unique(mesh.facets[:, facets])
    fixed = set(nd[0, nodes].tolist()) | set(fd[0, facets].tolist())
    special: list[tuple[np.ndarray, np.ndarray]] = []
    if element == "argyris":
        fixed |= set(nd[1, nodes].tolist()) | set(nd[2, nodes].tolist())
        p = mesh.p
        tang = p[:, mesh.facets[1, facets]] - p[:, mesh.facets[0, facets]]
        tang /= np.linalg.norm(tang, axis=0)
        for node in nodes:
            cols = np.nonzero((mesh.facets[0, facets] == node) | (mesh.facets[1, facets] == node))[0]
            t = tang[:, cols]
            t = t * np.sign(t[0] + 1e-12 * t[1])  # orient consistently before comparing
            tm = t.mean(axis=1)
            cross = np.abs(t[0] * tm[1] - t[1] * tm[0]) / np.linalg.norm(tm)
            dofs3 = nd[[3, 4, 5], node]
            if np.max(cross) > math.sin(math.radians(kink_degrees)):
                fixed |= set(dofs3.tolist())
            else:
                n = np.array([-tm[1], tm[0]]) / np.linalg.norm(tm)
                special.append((dofs3, np.array([n[0] ** 2, n[0] * n[1], n[1] ** 2])))
                fixed |= set(dofs3.tolist())
    N = ib.N
    free = np.setdiff1d(np.arange(N), np.fromiter(fixed, dtype=int))
    rows = [free]
    cols = [np.arange(free.size)]
    vals = [np.ones(free.size)]
    for j, (dofs3, d) in enumerate(special):
        rows.append(dofs3)
        cols.append(np.full(3, free.size + j))
        vals.append(d)
    T = sp.csr_matrix((np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))),
                      shape=(N, free.size + len(special)))
    return T


DENSE_LIMIT = 400
"""Largest reduced eigenproblem (free degrees of freedom) solved dense; larger ones by ARPACK."""


def lowest_modes(K, M, n_modes: int, *, vectors: bool = True):
    """The ``n_modes`` lowest eigenpairs of K v = λ M v (K, M sparse symmetric, M positive definite).

    Every FE modal solve goes through here (:func:`modal_analysis`, :mod:`flapopt.fem.wing_modes`),
    so they share one method:

    * up to :data:`DENSE_LIMIT` unknowns dense (LAPACK ``eigh``), beyond by ARPACK
      (``eigsh``) in shift-invert mode about σ = 0 from the start vector of ones: ARPACK's
      default start is random, a fixed one makes the modes reproducible to the last bit;
    * a Rayleigh–Ritz clean-up of the computed set (the pencil projected on V), which makes the
      vectors exactly M-orthonormal and K-diagonal.

    Parameters
    ----------
    K, M : scipy.sparse matrix (n, n)
        Stiffness and mass of the free degrees of freedom (clamped ones eliminated).
    n_modes : int
        How many, ``n_modes < n − 1``.
    vectors : bool
        False: the eigenvalues only (ascending), no vectors and no clean-up.

    Returns
    -------
    lam : ndarray (n_modes,)
        Ascending eigenvalues.
    V : ndarray (n, n_modes)
        M-normalised eigenvectors (only with ``vectors``).

    Raises
    ------
    flapopt.errors.InputError
        ``n_modes`` too large for the mesh.
    """
    nfree = K.shape[0]
    if n_modes >= nfree - 1:
        raise InputError(f"n_modes = {n_modes} needs a finer mesh ({nfree} free degrees of freedom)")
    if nfree <= DENSE_LIMIT:
        if not vectors:
            return scipy.linalg.eigh(K.toarray(), M.toarray(), subset_by_index=[0, n_modes - 1], eigvals_only=True)
        lam, V = scipy.linalg.eigh(K.toarray(), M.toarray(), subset_by_index=[0, n_modes - 1])
    else:
        if not vectors:
            return np.sort(sla.eigsh(K, k=n_modes, M=M, sigma=0.0, which="LM", return_eigenvectors=False,
                                     v0=np.ones(nfree)))
        lam, V = sla.eigsh(K, k=n_modes, M=M, sigma=0.0, which="LM", v0=np.ones(nfree))
    lam, Q = scipy.linalg.eigh(V.T @ (K @ V), V.T @ (M @ V))
    V = V @ Q
    return lam, V / np.sqrt(np.einsum("ik,ik->k", V, M @ V))


def modal_analysis(planform: Planform | np.ndarray, *, thickness: Field, density: Field,
                   youngs_modulus: float, poisson_ratio: float = 0.3, n_modes: int = 4,
                   mesh_size: float | None = None, element: str = "argyris", clamp="root",
                   refine: int = 0, mesh: tuple[np.ndarray, np.ndarray] | None = None) -> PlateModes:
    """Natural modes of a clamped Kirchhoff plate wing (Eq. 2.8–2.16).

    Parameters
    ----------
    planform : Planform or array (V, 2)
        A :class:`~flapopt.model.wing.Planform` (semi-ellipse, chord distribution, …) or a user
        polygon (m) in the wing frame with the root on y = 0.
    thickness, density : float or callable (x, y) -> array
        t (m) and ρ (kg/m³), uniform or spatially varying (x, y in m).
    youngs_modulus : float
        E (Pa), uniform.
    poisson_ratio : float
        ν ∈ [0, 0.5).
    n_modes : int
        Number of lowest modes.
    mesh_size : float, optional
        Target element size h (m); default min(R, max chord) / 12.
    element : {"argyris", "morley"}
    clamp : "root" or array (q, 2)
        Clamp the root edge y = 0, or the polygon region (m) (see the module notes).
    refine : int
        Uniform refinements of the mesh (skfem ``refined``) after meshing; curved edges stay
        the coarse polygon (for convergence studies on polygonal planforms).
    mesh : (points (N, 2), triangles (M, 3)), optional
        A user mesh (m) instead of the built-in mesher.

    Returns
    -------
    PlateModes

    Raises
    ------
    flapopt.errors.InputError
        Before any meshing: a plate thicker than the thin-plate limit
        (:func:`flapopt.model.wing.check_thin_plate`, as ``flapopt modes`` and wing files), a mesh of
        more than :data:`flapopt.fem.mesh.MAX_ELEMENTS` estimated triangles (``refine`` included).
    """
    check_choice("element", element, ELEMENTS)
    check_positive("youngs_modulus", youngs_modulus, allow_symbolic=False)
    check_range("poisson_ratio", poisson_ratio, 0.0, 0.499)
    if int(n_modes) != n_modes or n_modes < 1:
        raise InputError(f"n_modes must be a positive integer, got {n_modes!r}")
    n_modes = int(n_modes)
    for name, f in (("thickness", thickness), ("density", density)):
        if not callable(f):
            check_positive(name, f, allow_symbolic=False)
    if isinstance(planform, Planform):
        span = planform.span
        cmax = float(np.max(planform.chord(np.linspace(0, span, 401))))
    else:
        poly = np.asarray(planform, dtype=float)
        span = float(np.ptp(poly[:, 1])) if poly.ndim == 2 else 1.0
        cmax = float(np.ptp(poly[:, 0])) if poly.ndim == 2 else 1.0
    L = float(span)
    region = None
    if isinstance(clamp, str):
        check_choice("clamp", clamp, ("root",))
    else:
        region = np.asarray(clamp, dtype=float)
        if region.ndim != 2 or region.shape[1] != 2 or len(region) < 3 or not np.all(np.isfinite(region)):
            raise InputError(f"clamp must be 'root' or a polygon of shape (q >= 3, 2) in m, got {region.shape}")
    if isinstance(refine, bool) or int(refine) != refine or not 0 <= refine <= 8:
        raise InputError(f"refine must be an integer in [0, 8], got {refine!r}")
    if not callable(thickness):  # the thin-plate limit, the same check as flapopt modes and wing files
        check_thin_plate("thickness", float(thickness), span, cmax)
    if mesh is None:
        h = mesh_size if mesh_size is not None else min(span, cmax) / 12.0
        check_positive("mesh_size", h, allow_symbolic=False)
        if h > 0.5 * min(span, cmax):
            raise InputError(f"mesh_size {h:g} m is too coarse for a {span:g} x {cmax:g} m wing")
        area = planform.area if isinstance(planform, Planform) else abs(_polygon_area(np.asarray(planform, float)))
        check_mesh_elements("mesh_size", area, h, refine=int(refine))  # before any allocation
        pts, tri = mesh_planform(planform, h, lines=None if region is None else [region])
    else:
        pts, tri = (np.asarray(v) for v in mesh)
        if pts.ndim != 2 or pts.shape[1] != 2 or tri.ndim != 2 or tri.shape[1] != 3:
            raise InputError("mesh must be (points (N, 2), triangles (M, 3))")
        if tri.shape[0] * 4 ** int(refine) > MAX_ELEMENTS:
            raise InputError(f"mesh: {tri.shape[0]} triangles refined {int(refine)} times is more than the "
                             f"{MAX_ELEMENTS} allowed (≈ 2 GB)")
    if callable(thickness):  # a distribution: its largest value on the mesh nodes
        check_thin_plate("thickness", float(np.max(_eval_field(thickness, pts[:, 0], pts[:, 1]))), span, cmax)
    m = MeshTri(np.ascontiguousarray(pts.T / L), np.ascontiguousarray(tri.T, dtype=np.int64))
    if refine:
        m = m.refined(int(refine))
    m, clamp_facets = split_clamped(m, region, L)

    def areal(x, y):
        return _eval_field(density, x, y) * _eval_field(thickness, x, y)

    E, nu = float(youngs_modulus), float(poisson_ratio)

    def bending(x, y):  # D = E t³ / (12 (1 − ν²))
        return E * _eval_field(thickness, x, y) ** 3 / (12.0 * (1.0 - nu * nu))

    xc = m.p[:, m.t].mean(axis=1) * L
    mu0 = float(np.mean(areal(xc[0], xc[1])))
    D0 = float(np.mean(bending(xc[0], xc[1])))
    if not (mu0 > 0 and D0 > 0 and np.all(areal(xc[0], xc[1]) > 0)):
        raise InputError("thickness and density must be positive over the wing")
    elem = ElementTriArgyris() if element == "argyris" else ElementTriMorley()
    # variable t or ρ: two more quadrature degrees (exact for linear t and ρ in the mass matrix)
    ib = Basis(m, elem, intorder=2 * elem.maxdeg + 2) if callable(thickness) or callable(density) else Basis(m, elem)
    K = asm(_stiffness_form(bending, L, D0, nu), ib)
    M = asm(_mass_form(areal, L, mu0), ib)
    T = _clamp_transform(ib, element, m, clamp_facets)
    Kr, Mr = (T.T @ K @ T).tocsc(), (T.T @ M @ T).tocsc()
    lam, V = lowest_modes(Kr, Mr, n_modes)
    U = T @ V
    vert = U[ib.nodal_dofs[0]]
    sgn = np.sign(vert[np.argmax(np.abs(vert), axis=0), np.arange(n_modes)])
    U, vert = U * sgn, vert * sgn
    omega = np.sqrt(np.maximum(lam, 0.0) * D0 / (mu0 * L**4))
    sq = math.sqrt(mu0 * L * L)
    fx = asm(_moment_form(areal, L, mu0, 0), ib)
    fy = asm(_moment_form(areal, L, mu0, 1), ib)
    a = np.stack([fx @ U, fy @ U], axis=1) * L * L * mu0 * L / sq
    p1 = Basis(m, ElementTriP1())
    dm = asm(_moment_form(areal, L, mu0, -1), p1) * mu0 * L * L
    points = m.p.T * L
    phi = vert / sq
    a_nodal = np.stack([phi.T @ (points[:, 0] * dm), phi.T @ (points[:, 1] * dm)], axis=1)
    sec = _consistent_moments(m, areal, L, mu0)
    fractions = classify(points, dm, phi)
    names = np.array(["bending", "torsion", "chordwise"])
    labels = tuple(names[np.argmax(fractions, axis=1)].tolist())
    return PlateModes(
        natural_frequency=omega, points=points, triangles=m.t.T.copy(), nodal_shape=phi, nodal_mass=dm,
        a=a, a_nodal=a_nodal, labels=labels, fractions=fractions, mass=float(np.sum(dm)),
        second_moments=sec, element=element, youngs_modulus=E, poisson_ratio=nu,
        clamp_facets=m.facets[:, clamp_facets].T.copy(), _basis=ib, _dofs=U, _scale=(L, mu0, D0),
        _thickness=thickness, _areal_density=areal,
    )


def split_clamped(m: MeshTri, region: np.ndarray | None, L: float) -> tuple[MeshTri, np.ndarray]:
    """The moving part of a (scaled, x̂ = x/L) mesh and its clamped facets.

    ``region=None``: clamp the root edge y = 0 (the whole mesh moves). Otherwise the elements
    whose centroid lies in the polygon ``region`` (m) are removed and the facets they share with
    the rest are returned. Raises :class:`InputError` if nothing, or everything, is clamped.
    """
    if region is not None:
        c = m.p[:, m.t].mean(axis=1).T * L
        inreg = _inside(c, region)
        if not np.any(inreg):
            raise InputError("the clamp region contains no element of the wing")
        if np.all(inreg):
            raise InputError("the clamp region covers the whole wing")
        rem = m.t[:, inreg]
        rem_edges = {tuple(e) for e in np.sort(np.hstack([rem[[0, 1]], rem[[1, 2]], rem[[0, 2]]]), axis=0).T}
        used, kept = np.unique(m.t[:, ~inreg], return_inverse=True)
        m = MeshTri(np.ascontiguousarray(m.p[:, used]), np.ascontiguousarray(kept.reshape(3, -1)))
        glob = np.sort(used[m.facets], axis=0)  # facets of the moving part shared with clamped elements
        clamp_facets = np.nonzero([tuple(e) in rem_edges for e in glob.T])[0]
    else:
        on_root = (np.abs(m.p[1, m.facets[0]]) < 1e-9) & (np.abs(m.p[1, m.facets[1]]) < 1e-9)
        clamp_facets = np.intersect1d(np.nonzero(on_root)[0], m.boundary_facets())
    if clamp_facets.size == 0:
        raise InputError("nothing is clamped: no mesh edge on the root y = 0 or on the clamp region boundary")
    return m, clamp_facets


def _consistent_moments(m: MeshTri, areal: Callable, L: float, mu0: float) -> np.ndarray:
    """(∫x² dm, ∫y² dm, ∫xy dm) of the mesh by quadrature (kg·m²)."""
    out = []
    basis = Basis(m, ElementTriP1(), intorder=6)
    for f in (lambda x: x[0] ** 2, lambda x: x[1] ** 2, lambda x: x[0] * x[1]):
        @Functional
        def func(w, f=f):
            return areal(w.x[0] * L, w.x[1] * L) / mu0 * f(w.x)
        out.append(func.assemble(basis) * mu0 * L**4)
    return np.array(out)


def classify(points: np.ndarray, nodal_mass: np.ndarray, phi: np.ndarray, n_strips: int = 24) -> np.ndarray:
    """Mass shares (bending, torsion, chordwise) of each mode, (n, 3).

    The wing is cut into spanwise strips; in each strip φ is fitted by least squares (weights
    dm_i) as h + θ (x − x̄): the heave part h carries the spanwise *bending* share Σ dm h², the
    rotation part θ (x − x̄) the *torsion* share, the rest (camber-like chordwise bending) the
    *chordwise* share. The shares sum to 1 (mass-normalised modes, nodal masses of Eq. 2.15).
    """
    y = points[:, 1]
    edges = np.linspace(y.min(), y.max(), n_strips + 1)
    idx = np.clip(np.searchsorted(edges, y, side="right") - 1, 0, n_strips - 1)
    n = phi.shape[1]
    B = np.zeros(n)
    Tq = np.zeros(n)
    tot = np.einsum("i,ik->k", nodal_mass, phi**2)
    for s in range(n_strips):
        sel = idx == s
        w = nodal_mass[sel]
        if w.sum() <= 0:
            continue
        x = points[sel, 0]
        xb = np.sum(w * x) / w.sum()
        dx = x - xb
        f = phi[sel]
        hbar = (w @ f) / w.sum()
        Ixx = np.sum(w * dx * dx)
        theta = (w * dx) @ f / Ixx if Ixx > 0 else np.zeros(n)
        B += w.sum() * hbar**2
        Tq += Ixx * theta**2
    B, Tq = B / tot, Tq / tot
    return np.stack([B, Tq, np.clip(1.0 - B - Tq, 0.0, None)], axis=1)
