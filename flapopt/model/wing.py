"""Wing description: planform, mass properties and modal data (SI units throughout).

Frame: the wing lies in the x–y plane of the wing-fixed frame, the span along +y from
the rotation point O, the chord along x, the normal along z (seed Fig. 4.3). The leading
edge is the edge at *smaller* x: ``x_le(r) <= x_te(r) = x_le(r) + c(r)``. That choice
makes Eq. 4.27 a damping and, with the seed's kinematics (φ_β = π/2, ω_z >= 0), puts the
relative flow along +x, i.e. onto the leading edge (see ``docs/conventions.md``).

Classes
-------
Planform, SemiEllipse, ChordDistribution
    Chord ``c(r)`` and leading edge ``x_le(r)`` with span integrals.
MassProperties
    Mass and the inertia tensor of Eq. 4.8.
ModalData
    Natural frequencies, damping ratios, the vectors a_k, b_k of Eq. 2.11–2.12 and
    modal strains (Eq. 2.26–2.28) for a mass-normalised set of modes (Eq. 2.9).
Wing
    Planform + mass properties + optional modal data.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable

import numpy as np
from scipy import integrate, special

from flapopt.errors import InputError, check_finite, check_positive

THIN_PLATE_RATIO = 0.1
"""Largest membrane thickness / min(span, largest chord): Kirchhoff thin-plate theory (Eq. 2.8)
needs t ≪ the in-plane size; beyond a tenth shear deformation and rotary inertia matter and the
plate's frequencies are too high. Every path that builds a plate checks it with
:func:`check_thin_plate` (``flapopt modes``, wing files, the FE of a definition, design boxes)."""


def check_thin_plate(name: str, thickness: float, span: float, chord: float) -> None:
    """Refuse a plate thicker than :data:`THIN_PLATE_RATIO` × min(span, chord) (all in m).

    Parameters
    ----------
    name : str
        What sets the thickness, for the message (``"--thickness-um"``, ``"wing.toml:membrane.thickness_um"``).
    thickness : float
        The largest thickness of the plate (m), distributions included.
    span, chord : float
        Span and largest chord (m).

    Raises
    ------
    flapopt.errors.InputError
        Naming ``name``, the thickness asked for and the largest allowed (µm).
    """
    limit = THIN_PLATE_RATIO * min(float(span), float(chord))
    if not float(thickness) <= limit:
        raise InputError(f"{name}: a {thickness * 1e6:.6g} um plate is not thin on a {span * 1e3:.4g} x "
                         f"{chord * 1e3:.4g} mm wing (span x largest chord); Kirchhoff plate theory needs at most "
                         f"{THIN_PLATE_RATIO:g} x min(span, chord) = {limit * 1e6:.6g} um")


class Planform:
    """Base class of wing planforms: the contract every planform follows.

    Subclasses provide :meth:`chord` and :meth:`leading_edge` as vectorised numpy
    functions of the span coordinate ``r`` in [0, span] (m); everything else (area,
    span integrals, mass properties) is derived here. Subclasses may override
    :meth:`integrate` with an exact rule.

    Attributes
    ----------
    span : float
        Wing length R (m), from the rotation point to the tip.
    """

    span: float

    def chord(self, r: np.ndarray) -> np.ndarray:  # pragma: no cover - abstract
        """Chord c(r) (m), shape of ``r``."""
        raise NotImplementedError

    def leading_edge(self, r: np.ndarray) -> np.ndarray:  # pragma: no cover - abstract
        """Leading-edge position x_le(r) (m), the edge at smaller x."""
        raise NotImplementedError

    def trailing_edge(self, r: np.ndarray) -> np.ndarray:
        """Trailing-edge position x_te(r) = x_le(r) + c(r) (m)."""
        return self.leading_edge(r) + self.chord(r)

    def mid_chord(self, r: np.ndarray) -> np.ndarray:
        """Mid-chord position (x_le + x_te)/2 (m); the added-mass centre of a strip."""
        return self.leading_edge(r) + 0.5 * self.chord(r)

    # -- span integrals ---------------------------------------------------------------
    def integrate(self, f: Callable[[np.ndarray], np.ndarray]) -> float:
        """∫_0^R f(r) dr by adaptive quadrature in θ with r = R sin θ.

        The substitution removes the square-root behaviour of rounded tips (the
        semi-ellipse chord ~ sqrt(R - r)), so QUADPACK converges to ~1e-13 relative.
        """
        R = self.span

        def g(theta):
            r = R * math.sin(theta)
            return float(f(np.asarray(r))) * R * math.cos(theta)

        val, _ = integrate.quad(g, 0.0, 0.5 * math.pi, epsabs=0.0, epsrel=1e-13, limit=400)
        return val

    def chord_moment(self, n: int, m: int) -> float:
        """∫_0^R r^n c(r)^m dr (m^(n+m+1))."""
        return self.integrate(lambda r: r**n * self.chord(r) ** m)

    @property
    def area(self) -> float:
        """Planform area ∫ c dr (m²)."""
        return self.chord_moment(0, 1)

    @property
    def mean_chord(self) -> float:
        """Mean chord c̄ = area / R (m)."""
        return self.area / self.span


@dataclasses.dataclass(frozen=True)
class SemiEllipse(Planform):
    """Semi-elliptic planform of Eq. 4.6, offset by ``offset_x`` along x.

    ``c(r) = (4 c̄/π) sqrt(1 - r²/R²) = 2 b sqrt(1 - r²/R²)`` with c̄ = π b / 2 (the
    seed prints "c̄ = π/(2b)", a typo: b is the semi-minor axis, Table 4.1 lists
    b = 11.62 mm, c̄ = 18.26 mm). The ellipse's major axis lies at x = x_s, so
    ``x_le = x_s - c/2``; ``x_s = b`` puts the root leading edge on the y axis (Ch. 4),
    ``x_s = 0`` makes the wing symmetric about y (Ch. 5).

    Parameters
    ----------
    span : float
        R (m).
    semi_minor : float
        b (m): half the root chord.
    offset_x : float
        x_s (m).
    """

    span: float
    semi_minor: float
    offset_x: float = 0.0

    def __post_init__(self):
        check_positive("span", self.span, allow_symbolic=False)
        check_positive("semi_minor", self.semi_minor, allow_symbolic=False)
        check_finite("offset_x", self.offset_x, allow_symbolic=False)

    @classmethod
    def from_mean_chord(cls, span: float, mean_chord: float, offset_x: float = 0.0) -> SemiEllipse:
        """Build from R and c̄ (b = 2 c̄ / π)."""
        check_positive("mean_chord", mean_chord, allow_symbolic=False)
        return cls(span, 2.0 * mean_chord / math.pi, offset_x)

    def chord(self, r):
        s = np.clip(np.asarray(r, dtype=float) / self.span, 0.0, 1.0)
        return 2.0 * self.semi_minor * np.sqrt(1.0 - s * s)

    def leading_edge(self, r):
        return self.offset_x - 0.5 * self.chord(r)

    def mid_chord(self, r):
        return np.full_like(np.asarray(r, dtype=float), self.offset_x)

    def chord_moment(self, n: int, m: int) -> float:
        """Exact: ∫_0^R r^n (2b)^m (1 - r²/R²)^(m/2) dr = R^(n+1) (2b)^m B((n+1)/2, m/2+1)/2."""
        return self.span ** (n + 1) * (2.0 * self.semi_minor) ** m * 0.5 * special.beta(
            0.5 * (n + 1), 0.5 * m + 1.0
        )


@dataclasses.dataclass(frozen=True)
class ChordDistribution(Planform):
    """Any planform given by user functions ``chord(r)`` and ``leading_edge(r)``.

    Parameters
    ----------
    span : float
        R (m).
    chord_fn : callable
        r (m, array) -> c(r) (m), non-negative.
    leading_edge_fn : callable, optional
        r -> x_le(r) (m). Default: the chord centred on the y axis, x_le = -c/2.
    """

    span: float
    chord_fn: Callable[[np.ndarray], np.ndarray]
    leading_edge_fn: Callable[[np.ndarray], np.ndarray] | None = None

    def __post_init__(self):
        check_positive("span", self.span, allow_symbolic=False)
        r = np.linspace(0.0, self.span, 101)
        c = np.asarray(self.chord_fn(r), dtype=float)
        if c.shape != r.shape or not np.all(np.isfinite(c)) or np.any(c < 0):
            raise InputError("chord_fn must return finite, non-negative chords of the same shape as r")
        if self.leading_edge_fn is not None:
            x = np.asarray(self.leading_edge_fn(r), dtype=float)
            if x.shape != r.shape or not np.all(np.isfinite(x)):
                raise InputError("leading_edge_fn must return finite values of the same shape as r")

    def chord(self, r):
        return np.asarray(self.chord_fn(np.asarray(r, dtype=float)), dtype=float)

    def leading_edge(self, r):
        if self.leading_edge_fn is None:
            return -0.5 * self.chord(r)
        return np.asarray(self.leading_edge_fn(np.asarray(r, dtype=float)), dtype=float)


@dataclasses.dataclass(frozen=True)
class MassProperties:
    """Mass and inertia about the rotation point O in the wing frame (kg, kg·m²).

    ``I_xx = ∫ y² dm``, ``I_yy = ∫ x² dm``, ``I_xy = ∫ x y dm`` and, for a flat plate,
    ``I_zz = I_xx + I_yy``. The tensor is Eq. 4.8.
    """

    mass: float
    I_xx: float
    I_yy: float
    I_xy: float = 0.0
    I_zz: float | None = None

    def __post_init__(self):
        check_positive("mass", self.mass, allow_symbolic=False)
        check_positive("I_xx", self.I_xx, allow_symbolic=False)
        check_positive("I_yy", self.I_yy, allow_symbolic=False)
        check_finite("I_xy", self.I_xy, allow_symbolic=False)
        if self.I_zz is None:
            object.__setattr__(self, "I_zz", self.I_xx + self.I_yy)
        check_positive("I_zz", self.I_zz, allow_symbolic=False)

    @property
    def tensor(self) -> np.ndarray:
        """I₀ of Eq. 4.8, shape (3, 3), kg·m²."""
        return np.array(
            [[self.I_xx, -self.I_xy, 0.0], [-self.I_xy, self.I_yy, 0.0], [0.0, 0.0, self.I_zz]]
        )

    @property
    def second_moments(self) -> np.ndarray:
        """In-plane second moments [[∫x², ∫xy], [∫xy, ∫y²]] dm, shape (2, 2), kg·m²."""
        return np.array([[self.I_yy, self.I_xy], [self.I_xy, self.I_xx]])

    @classmethod
    def from_planform(cls, planform: Planform, *, mass: float | None = None,
                      areal_density: float | None = None) -> MassProperties:
        """Uniform areal density σ (kg/m²), given directly or as ``mass / area``."""
        if (mass is None) == (areal_density is None):
            raise InputError("give exactly one of mass (kg) or areal_density (kg/m^2)")
        area = planform.area
        sigma = areal_density if areal_density is not None else mass / area
        check_positive("areal_density", sigma, allow_symbolic=False)
        xl, xt = planform.leading_edge, planform.trailing_edge
        m = sigma * area
        ixx = sigma * planform.chord_moment(2, 1)
        if isinstance(planform, SemiEllipse):
            xs = planform.offset_x
            # ∫x² over a strip centred at x_s: c x_s² + c³/12, exact.
            iyy = sigma * (xs**2 * planform.chord_moment(0, 1) + planform.chord_moment(0, 3) / 12.0)
            ixy = sigma * xs * planform.chord_moment(1, 1)
        else:
            iyy = sigma * planform.integrate(lambda r: (xt(r) ** 3 - xl(r) ** 3) / 3.0)
            ixy = sigma * planform.integrate(lambda r: r * (xt(r) ** 2 - xl(r) ** 2) / 2.0)
        return cls(mass=m, I_xx=ixx, I_yy=iyy, I_xy=ixy)


def rotate_90(a: np.ndarray) -> np.ndarray:
    """b = 90° counter-clockwise rotation of in-plane vectors a (Eq. 2.12): (x, y) -> (-y, x)."""
    a = np.asarray(a, dtype=float)
    return np.stack([-a[..., 1], a[..., 0]], axis=-1)


@dataclasses.dataclass(frozen=True)
class ModalData:
    """Mass-normalised elastic modes of the wing (Eq. 2.8–2.12).

    Parameters
    ----------
    natural_frequency : array (n,)
        ω_k (rad/s).
    damping_ratio : array (n,)
        ζ_k (-); modal damping force 2 ζ_k ω_k q̇_k.
    a : array (n, 2)
        In-plane (x, y) components of a_k = ∫ φ_k r e_r dm (Eq. 2.11), √kg·m.
    strain_points : array (p, 2), optional
        Points (x, y) (m) where modal strains are known.
    modal_strain : array (n, p, 3), optional
        (ε_x, ε_y, γ_xy) per unit modal amplitude at each point (1/(√kg·m)) (Eq. 2.26–2.28).
    labels : tuple of str, optional
        Classification of each mode ("bending", "torsion", ...).
    source : str
        Where the data come from.

    Notes
    -----
    b_k (Eq. 2.12) is not stored: it is a_k rotated by +90°, :attr:`b`.
    """

    natural_frequency: np.ndarray
    damping_ratio: np.ndarray
    a: np.ndarray
    strain_points: np.ndarray | None = None
    modal_strain: np.ndarray | None = None
    labels: tuple[str, ...] = ()
    source: str = ""

    def __post_init__(self):
        w = np.atleast_1d(np.asarray(self.natural_frequency, dtype=float))
        z = np.atleast_1d(np.asarray(self.damping_ratio, dtype=float))
        a = np.atleast_2d(np.asarray(self.a, dtype=float))
        n = w.size
        if z.size == 1 and n > 1:
            z = np.full(n, float(z[0]))
        if a.shape != (n, 2):
            raise InputError(f"a must have shape ({n}, 2) (x, y per mode), got {a.shape}")
        check_positive("natural_frequency", w, allow_zero=True, allow_symbolic=False)
        check_positive("damping_ratio", z, allow_zero=True, allow_symbolic=False)
        check_finite("a", a, allow_symbolic=False)
        if z.shape != (n,):
            raise InputError(f"damping_ratio must have {n} entries, got {z.size}")
        object.__setattr__(self, "natural_frequency", w)
        object.__setattr__(self, "damping_ratio", z)
        object.__setattr__(self, "a", a)
        if self.modal_strain is not None:
            pts = np.atleast_2d(np.asarray(self.strain_points, dtype=float))
            eps = np.asarray(self.modal_strain, dtype=float)
            if eps.shape != (n, pts.shape[0], 3):
                raise InputError(f"modal_strain must have shape ({n}, {pts.shape[0]}, 3), got {eps.shape}")
            object.__setattr__(self, "strain_points", pts)
            object.__setattr__(self, "modal_strain", eps)
        if self.labels and len(self.labels) != n:
            raise InputError(f"labels must have {n} entries")

    @property
    def n_modes(self) -> int:
        return int(self.natural_frequency.size)

    @property
    def b(self) -> np.ndarray:
        """b_k = a_k rotated by +90° (Eq. 2.12), shape (n, 2), √kg·m."""
        return rotate_90(self.a)

    @property
    def natural_frequency_hz(self) -> np.ndarray:
        return self.natural_frequency / (2.0 * math.pi)

    def with_natural_frequency(self, omega) -> ModalData:
        """Same mode shapes with new ω_k (rad/s): the seed's stiffness scaling (ω ∝ √E)."""
        return dataclasses.replace(self, natural_frequency=np.broadcast_to(omega, (self.n_modes,)).copy())

    def with_damping_ratio(self, zeta) -> ModalData:
        return dataclasses.replace(self, damping_ratio=np.broadcast_to(zeta, (self.n_modes,)).copy())

    def strain(self, q: np.ndarray) -> np.ndarray:
        """Strains (ε_x, ε_y, γ_xy) at the strain points from modal amplitudes (Eq. 2.26–2.28).

        Parameters
        ----------
        q : array (..., n)
            Modal amplitudes (√kg·m).

        Returns
        -------
        array (..., p, 3)
        """
        if self.modal_strain is None:
            raise InputError("this ModalData has no modal strains")
        return np.einsum("...k,kpc->...pc", np.asarray(q, dtype=float), self.modal_strain)

    def to_dict(self) -> dict:
        d = {
            "natural_frequency_rad_s": self.natural_frequency.tolist(),
            "damping_ratio": self.damping_ratio.tolist(),
            "a_sqrtkg_m": self.a.tolist(),
            "labels": list(self.labels),
            "source": self.source,
        }
        if self.modal_strain is not None:
            d["strain_points_m"] = self.strain_points.tolist()
            d["modal_strain"] = self.modal_strain.tolist()
        return d

    @classmethod
    def from_dict(cls, d: dict) -> ModalData:
        return cls(
            natural_frequency=d["natural_frequency_rad_s"],
            damping_ratio=d["damping_ratio"],
            a=d["a_sqrtkg_m"],
            strain_points=d.get("strain_points_m"),
            modal_strain=d.get("modal_strain"),
            labels=tuple(d.get("labels", ())),
            source=d.get("source", ""),
        )


@dataclasses.dataclass(frozen=True)
class Wing:
    """A wing: planform, mass properties about O and, if elastic, its modes.

    ``modes=None`` is the rigid wing.
    """

    planform: Planform
    mass: MassProperties
    modes: ModalData | None = None
    name: str = "wing"
    source: str = ""

    @property
    def is_rigid(self) -> bool:
        return self.modes is None

    def rigid(self) -> Wing:
        return dataclasses.replace(self, modes=None)

    def with_modes(self, modes: ModalData | None) -> Wing:
        return dataclasses.replace(self, modes=modes)


SQRT_G_CM = math.sqrt(1e-3) * 1e-2
"""One √g·cm in √kg·m (the unit of Table 5.1's a₁ = −0.55 ê_y)."""
