"""Orthogonal collocation schemes on one interval τ ∈ [0, 1], in a numerically stable basis.

A scheme of degree d has the interval start τ₀ = 0 and d collocation points τ₁ < … < τ_d:
the Legendre–Gauss–Radau points (``"radau"``, τ_d = 1) or the Legendre–Gauss points
(``"legendre"``, all interior). The state on an interval is the degree-d Lagrange polynomial
through (τ₀, …, τ_d); the control is the degree-(d−1) polynomial through (τ₁, …, τ_d).

Everything is computed from the barycentric form of the Lagrange basis (Berrut & Trefethen,
SIAM Review 46, 2004) — never from monomial coefficients, whose conditioning grows
exponentially with the degree — and integrals of the basis by Gauss–Legendre quadrature that is
exact for its degree.

Quadrature: ∫₀¹ g dτ ≈ Σ_j w_j g(τ_j) over the collocation points only, with w the weights of
the interpolatory rule on (τ₁ … τ_d): exact for polynomials of degree 2d − 2 (Radau) and 2d − 1
(Gauss). (A rule on (τ₀ … τ_d) whose τ₀ weight is dropped is wrong for Radau d = 1, where that
weight is ½.)
"""

from __future__ import annotations

import dataclasses
import functools

import casadi as ca
import numpy as np

from flapopt.errors import InputError, check_choice

FAMILIES = ("radau", "legendre")


def barycentric_weights(nodes: np.ndarray) -> np.ndarray:
    """Barycentric weights λ_r = 1 / Π_{s≠r} (τ_r − τ_s), normalised to max |λ| = 1."""
    nodes = np.asarray(nodes, float)
    diff = nodes[:, None] - nodes[None, :]
    np.fill_diagonal(diff, 1.0)
    lam = 1.0 / np.prod(diff, axis=1)
    return lam / np.abs(lam).max()


def lagrange_basis(nodes: np.ndarray, s) -> np.ndarray:
    """ℓ_r(s) of the Lagrange basis on ``nodes``, shape (len(s), len(nodes)) (barycentric form)."""
    nodes = np.asarray(nodes, float)
    s = np.atleast_1d(np.asarray(s, float))
    lam = barycentric_weights(nodes)
    diff = s[:, None] - nodes[None, :]
    exact = diff == 0.0
    diff[exact] = 1.0
    terms = lam[None, :] / diff
    with np.errstate(divide="ignore", invalid="ignore"):  # rows with s on a node are replaced below
        L = terms / terms.sum(axis=1, keepdims=True)
    rows = exact.any(axis=1)
    L[rows] = exact[rows].astype(float)  # s on a node: the basis is the unit vector there
    return L


def differentiation_matrix(nodes: np.ndarray) -> np.ndarray:
    """M[i, r] = ℓ_r'(τ_i) on ``nodes`` (barycentric differentiation, rows sum to zero exactly)."""
    nodes = np.asarray(nodes, float)
    lam = barycentric_weights(nodes)
    n = nodes.size
    M = np.zeros((n, n))
    for i in range(n):
        for r in range(n):
            if r != i:
                M[i, r] = (lam[r] / lam[i]) / (nodes[i] - nodes[r])
        M[i, i] = -M[i].sum()
    return M


def basis_integrals(nodes: np.ndarray) -> np.ndarray:
    """∫₀¹ ℓ_r dτ of the Lagrange basis on ``nodes`` (Gauss–Legendre, exact for the degree)."""
    n = len(nodes)
    x, w = np.polynomial.legendre.leggauss(n)  # exact to degree 2n − 1 ≥ n − 1
    s = 0.5 * (x + 1.0)
    return 0.5 * w @ lagrange_basis(nodes, s)


@dataclasses.dataclass(frozen=True)
class CollocationScheme:
    """Collocation of degree ``degree`` (1–9) of family ``"radau"`` (default) or ``"legendre"``.

    Attributes (all computed once, cached)
    --------------------------------------
    nodes : (d+1,)  τ₀ = 0 and the collocation points.
    C : (d+1, d+1)  C[r, j] = ℓ_r'(τ_j): Σ_r C[r, j] X_r is h·ẋ at τ_j.
    D : (d+1,)      D[r] = ℓ_r(1): the state at the interval end.
    weights : (d,)  quadrature weights on the collocation points.
    """

    degree: int = 3
    family: str = "radau"

    def __post_init__(self):
        check_choice("family", self.family, FAMILIES)
        if isinstance(self.degree, bool) or int(self.degree) != self.degree or not 1 <= int(self.degree) <= 9:
            raise InputError(f"degree must be an integer in 1..9, got {self.degree!r}")
        object.__setattr__(self, "degree", int(self.degree))

    @functools.cached_property
    def nodes(self) -> np.ndarray:
        return np.r_[0.0, ca.collocation_points(self.degree, self.family)]

    @property
    def points(self) -> np.ndarray:
        """The collocation points τ₁ … τ_d, shape (d,)."""
        return self.nodes[1:]

    @functools.cached_property
    def C(self) -> np.ndarray:
        return differentiation_matrix(self.nodes).T

    @functools.cached_property
    def D(self) -> np.ndarray:
        return lagrange_basis(self.nodes, 1.0)[0]

    @functools.cached_property
    def weights(self) -> np.ndarray:
        return basis_integrals(self.points)

    @functools.cached_property
    def control_at_start(self) -> np.ndarray:
        """(d,) extrapolation of the control polynomial to τ = 0 (used at t₀)."""
        return self.control_basis(0.0)[0]

    @property
    def exactness(self) -> int:
        """Highest polynomial degree the quadrature integrates exactly."""
        return 2 * self.degree - (2 if self.family == "radau" else 1)

    @property
    def ends_on_point(self) -> bool:
        """Whether τ = 1 is a collocation point (Radau): then tf is a collocation node."""
        return self.family == "radau"

    def state_basis(self, s) -> np.ndarray:
        """ℓ_r(s) of the state polynomial, shape (len(s), d+1)."""
        return lagrange_basis(self.nodes, s)

    def control_basis(self, s) -> np.ndarray:
        """Lagrange basis of the control polynomial through the collocation points, (len(s), d)."""
        if self.degree == 1:
            return np.ones((np.atleast_1d(s).size, 1))
        return lagrange_basis(self.points, s)

    def matrices(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(C, D, B) with B (d+1,) the quadrature weights padded with B[0] = 0."""
        return self.C, self.D, np.r_[0.0, self.weights]
