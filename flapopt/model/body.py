"""The flier's body (fuselage): mass, inertia tensor, centre of mass and the wing-hinge positions.

Frames (``docs/free_flight.md``; decisions in ``docs/conventions.md``, "Free flight"):

* **Body frame B** (front–right–down): Z_B is the seed's roll axis X (normal to the stroke plane,
  down in hover: up = −X, ``constants.UP_INERTIAL``), Y_B = Y points along the right wing's span at
  zero angles, X_B = −Z forward — the body axes of §4.2.4/§4.2.6 as fixed in
  :mod:`flapopt.analysis.steering`. ``v_body = BODY_FROM_STROKE v_stroke``, where "stroke" is the
  seed's (right-wing) frame XYZ, now fixed to the body.
* **Origin** O: the seed's wing pivot (§4.1.1, "both wings attach to the body at a fixed point O").
  Positions (centre of mass, hinges) are body-frame vectors from O, in m.
* **Mirror**: the left wing is the right wing's mirror image through the sagittal plane X_B–Z_B,
  ``SAGITTAL_MIRROR`` = diag(1, −1, 1) in body components.

The body is the fuselage without the wings: its ``mass`` excludes them (a preset's ``body_mass`` is the
flier's total with both wings, so :func:`body_of` subtracts 2 m_w). The inertia tensor is about the
body's own centre of mass, in body axes.

Data of the presets (:func:`body_of`): the hawkmoth's yaw inertia I_ZZ,B = 2.43e-7 kg·m² is the seed's
(§4.2.6, taken there from Hedrick et al.), its centre of mass lies 0.25 R behind the pivot (§4.2.3, the
seed quoting Cheng et al.: "recessed from the wing axis of rotation by approximately 25 % of the total
wingspan", read as 25 % of the wing length R — decision in ``docs/conventions.md``); the rest are
assumptions, each stated where its number is (:data:`FINENESS_RATIO`, :func:`body_of`).
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from flapopt.errors import InputError, check_finite, check_positive

BODY_FROM_STROKE = np.array([[0.0, 0.0, -1.0], [0.0, 1.0, 0.0], [1.0, 0.0, 0.0]])
"""(X_B, Y_B, Z_B) components from stroke-frame (X, Y, Z) components: X_B = −Z, Y_B = Y, Z_B = X
(the same matrix as ``flapopt.analysis.steering.BODY_FROM_INERTIAL``)."""
SAGITTAL_MIRROR = np.diag([1.0, -1.0, 1.0])
"""Reflection through the body's sagittal plane X_B–Z_B (body components)."""

HAWKMOTH_YAW_INERTIA = 2.43e-7
"""I_ZZ,B of *Manduca sexta* (kg·m²): seed §4.2.6 ("taken from Hedrick et al. [66]"), about the yaw axis Z_B."""
COM_BEHIND_PIVOT = 0.25
"""Centre of mass behind the pivot / wing length R: seed §4.2.3 (Cheng et al.'s hawkmoth), "wingspan" read as R."""
FINENESS_RATIO = 0.25
"""Assumption: body diameter / body length of a prolate-spheroid fuselage (a slender insect body, D/L = 1/4;
not in the seed). Sets the roll inertia, which the seed says has no reliable data (§4.2.6)."""
HAWKMOTH_FUSELAGE_MASS = 1.648e-3 - 2 * 47e-6
"""Seed Table 4.1: flier 1.648 g minus two 47 mg wings (kg); the same numbers as ``presets.hawkmoth_ch4``."""
HAWKMOTH_WING_LENGTH = 51.9e-3
"""Seed Table 4.1: R (m)."""


def _vector(name: str, value, size: int = 3) -> np.ndarray:
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError) as exc:
        raise InputError(f"{name} must be {size} numbers (m), got {value!r}") from exc
    if arr.shape != (size,):
        raise InputError(f"{name} must have shape ({size},), got {arr.shape}")
    check_finite(name, arr, allow_symbolic=False)
    return arr


def check_inertia_tensor(name: str, inertia) -> np.ndarray:
    """Return ``inertia`` as a (3, 3) array if it is a physical inertia tensor, else raise InputError.

    Physical: finite, symmetric (to 1e-12 relative), positive definite, and its principal moments obey
    the triangle inequality I₁ + I₂ ≥ I₃ (a real mass distribution; equality for a flat plate).
    """
    try:
        J = np.asarray(inertia, dtype=float)
    except (TypeError, ValueError) as exc:
        raise InputError(f"{name} must be a 3x3 array (kg·m^2), got {inertia!r}") from exc
    if J.shape != (3, 3):
        raise InputError(f"{name} must have shape (3, 3) (kg·m^2), got {J.shape}")
    check_finite(name, J, allow_symbolic=False)
    scale = float(np.max(np.abs(J)))
    if not scale > 0 or not np.allclose(J, J.T, rtol=0.0, atol=1e-12 * scale):
        raise InputError(f"{name} must be symmetric and non-zero, got {J.tolist()}")
    J = 0.5 * (J + J.T)
    ev = np.linalg.eigvalsh(J)
    if ev[0] <= 0:
        raise InputError(f"{name} must be positive definite (principal moments {ev.tolist()} kg·m^2)")
    if ev[0] + ev[1] < ev[2] * (1.0 - 1e-9):
        raise InputError(f"{name}: principal moments {ev.tolist()} kg·m^2 violate I1 + I2 >= I3 "
                         "(no mass distribution has them)")
    return J


@dataclasses.dataclass(frozen=True)
class Body:
    """The fuselage of a flier (everything but the wings), body frame B with origin at the pivot O.

    Parameters
    ----------
    mass : float
        Fuselage mass m_b (kg), wings excluded.
    inertia_body : (3, 3) array
        Inertia tensor about the fuselage's centre of mass, body axes (kg·m²).
    com_body : (3,) array
        Centre of mass, from O (m).
    hinge_right_body, hinge_left_body : (3,) arrays
        Wing hinges (the rotation points O of the wing frames), from O (m). The seed has both at O.
    name, source : str
        What it is and where each number comes from.
    """

    mass: float
    inertia_body: np.ndarray
    com_body: np.ndarray = dataclasses.field(default_factory=lambda: np.zeros(3))
    hinge_right_body: np.ndarray = dataclasses.field(default_factory=lambda: np.zeros(3))
    hinge_left_body: np.ndarray = dataclasses.field(default_factory=lambda: np.zeros(3))
    name: str = "body"
    source: str = ""

    def __post_init__(self):
        check_positive("mass", self.mass, allow_symbolic=False)
        object.__setattr__(self, "mass", float(self.mass))
        object.__setattr__(self, "inertia_body", check_inertia_tensor("inertia_body", self.inertia_body))
        for f in ("com_body", "hinge_right_body", "hinge_left_body"):
            object.__setattr__(self, f, _vector(f, getattr(self, f)))

    @property
    def is_symmetric(self) -> bool:
        """Mirror-symmetric about the sagittal plane: CoM in it, I_xy = I_yz = 0, hinges mirror images."""
        J, tol = self.inertia_body, 1e-12
        scale_j = float(np.max(np.abs(J)))
        scale_p = max(float(np.max(np.abs(np.concatenate([self.com_body, self.hinge_right_body])))), 1e-300)
        return (abs(self.com_body[1]) <= tol * scale_p and abs(J[0, 1]) <= tol * scale_j
                and abs(J[1, 2]) <= tol * scale_j
                and np.allclose(self.hinge_left_body, SAGITTAL_MIRROR @ self.hinge_right_body, rtol=0,
                                atol=tol * scale_p))

    def scaled(self, mass_factor: float, inertia_factor: float | None = None) -> Body:
        """The same body with its mass × ``mass_factor`` and inertia × ``inertia_factor`` (default the same)."""
        check_positive("mass_factor", mass_factor, allow_symbolic=False)
        k = mass_factor if inertia_factor is None else inertia_factor
        check_positive("inertia_factor", k, allow_symbolic=False)
        return dataclasses.replace(self, mass=self.mass * mass_factor, inertia_body=self.inertia_body * k,
                                   name=f"{self.name} (mass x{mass_factor:g}, inertia x{k:g})")

    def to_dict(self) -> dict:
        """SI values for JSON output (``mass_kg``, ``inertia_body_kg_m2``, ``com_body_m``, hinges in m)."""
        return {"name": self.name, "source": self.source, "mass_kg": self.mass,
                "inertia_body_kg_m2": self.inertia_body.tolist(), "com_body_m": self.com_body.tolist(),
                "hinge_right_body_m": self.hinge_right_body.tolist(),
                "hinge_left_body_m": self.hinge_left_body.tolist()}

    @classmethod
    def from_dict(cls, d: dict) -> Body:
        """Inverse of :meth:`to_dict`."""
        try:
            return cls(d["mass_kg"], d["inertia_body_kg_m2"], d.get("com_body_m", np.zeros(3)),
                       d.get("hinge_right_body_m", np.zeros(3)), d.get("hinge_left_body_m", np.zeros(3)),
                       d.get("name", "body"), d.get("source", ""))
        except KeyError as exc:
            raise InputError(f"body data lack {exc.args[0]!r}") from exc


def spheroid_inertia(mass: float, length: float, diameter: float, inclination: float = 0.0) -> np.ndarray:
    """Inertia tensor (kg·m², body axes, about its centre) of a solid prolate spheroid.

    Semi-axes a = L/2 along its long axis, b = D/2: I_long = 2 m b²/5, I_transverse = m (a² + b²)/5.
    The long axis lies along X_B, turned nose-up by ``inclination`` (rad) about Y_B (toward −Z_B).

    Parameters
    ----------
    mass : kg
    length, diameter : m (diameter ≤ length)
    inclination : rad
    """
    check_positive("mass", mass, allow_symbolic=False)
    check_positive("length", length, allow_symbolic=False)
    check_positive("diameter", diameter, allow_symbolic=False)
    check_finite("inclination", inclination, allow_symbolic=False)
    if diameter > length:
        raise InputError(f"diameter ({diameter!r} m) must not exceed length ({length!r} m) for a prolate spheroid")
    a, b = 0.5 * length, 0.5 * diameter
    J0 = np.diag([0.4 * mass * b * b, 0.2 * mass * (a * a + b * b), 0.2 * mass * (a * a + b * b)])
    c, s = math.cos(inclination), math.sin(inclination)
    Ry = np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])  # active: e_x -> (c, 0, -s), nose up
    return Ry @ J0 @ Ry.T


def spheroid_length_for_inertia(mass: float, transverse_inertia: float, fineness: float = FINENESS_RATIO) -> float:
    """Length L (m) of the prolate spheroid of ``mass`` (kg) and diameter/length ``fineness`` whose transverse
    moment m (a² + b²)/5 is ``transverse_inertia`` (kg·m²)."""
    check_positive("mass", mass, allow_symbolic=False)
    check_positive("transverse_inertia", transverse_inertia, allow_symbolic=False)
    if not 0 < fineness <= 1:
        raise InputError(f"fineness must lie in (0, 1], got {fineness!r}")
    a = math.sqrt(5.0 * transverse_inertia / (mass * (1.0 + fineness**2)))
    return 2.0 * a


HAWKMOTH_BODY_LENGTH = spheroid_length_for_inertia(HAWKMOTH_FUSELAGE_MASS, HAWKMOTH_YAW_INERTIA)
"""Length (m) of the assumed spheroid fuselage whose yaw inertia is the seed's 2.43e-7 kg·m² (≈ 54 mm)."""
BODY_LENGTH_RATIO = HAWKMOTH_BODY_LENGTH / HAWKMOTH_WING_LENGTH
"""Body length / wing length of the hawkmoth spheroid (≈ 1.05); other fliers are assumed geometrically similar."""


def similar_body(total_mass: float, wing_mass: float, wing_length: float, *, name: str = "body",
                 source: str = "") -> Body:
    """A fuselage geometrically similar to the hawkmoth's (an assumption for fliers without body data).

    Prolate spheroid along X_B of length :data:`BODY_LENGTH_RATIO` × R and diameter/length
    :data:`FINENESS_RATIO`, mass ``total_mass − 2 wing_mass``, centre of mass :data:`COM_BEHIND_PIVOT` × R
    behind the pivot, both hinges at O (seed §4.1.1).

    Parameters
    ----------
    total_mass : kg, the flier with both wings
    wing_mass : kg, one wing
    wing_length : m, R
    """
    check_positive("total_mass", total_mass, allow_symbolic=False)
    check_positive("wing_mass", wing_mass, allow_symbolic=False)
    check_positive("wing_length", wing_length, allow_symbolic=False)
    m = total_mass - 2.0 * wing_mass
    if not m > 0:
        raise InputError(f"total_mass ({total_mass!r} kg) must exceed the two wings (2 x {wing_mass!r} kg)")
    L = BODY_LENGTH_RATIO * wing_length
    J = spheroid_inertia(m, L, FINENESS_RATIO * L)
    com = np.array([-COM_BEHIND_PIVOT * wing_length, 0.0, 0.0])
    return Body(m, J, com, np.zeros(3), np.zeros(3), name, source)


def body_of(insect) -> Body:
    """The fuselage of a flier (anything with ``name``, ``body_mass``, ``wing.mass.mass``, ``wing.planform.span``,
    e.g. a :class:`flapopt.model.presets.Insect`).

    * Hawkmoths (name starting ``"hawkmoth"``): yaw and pitch inertia I_ZZ,B = I_YY,B = 2.43e-7 kg·m² (seed
      §4.2.6; pitch = yaw is the assumption of an axisymmetric body along X_B, §4.2.6 "the insect body is
      coincident with the X_B axis"); roll inertia of the spheroid of that transverse moment with
      diameter/length 1/4 (assumed); centre of mass 0.25 R behind the pivot on X_B (seed §4.2.3).
    * Any other flier: :func:`similar_body` (geometric similarity with the hawkmoth: an assumption).

    Both hinges are at the pivot O (seed §4.1.1).
    """
    try:
        name, total, m_w, R = insect.name, insect.body_mass, insect.wing.mass.mass, insect.wing.planform.span
    except AttributeError as exc:
        raise InputError("body_of needs a flier with name, body_mass, wing.mass.mass and wing.planform.span") from exc
    if str(name).startswith("hawkmoth"):
        m = total - 2.0 * m_w
        if not m > 0:
            raise InputError(f"body_mass ({total!r} kg) must exceed the two wings (2 x {m_w!r} kg)")
        L = spheroid_length_for_inertia(m, HAWKMOTH_YAW_INERTIA)
        J = spheroid_inertia(m, L, FINENESS_RATIO * L)
        src = ("seed: I_ZZ,B = 2.43e-7 kg m^2 (sec. 4.2.6), CoM 0.25 R behind the pivot (sec. 4.2.3), hinges at O "
               "(sec. 4.1.1); assumed: I_YY,B = I_ZZ,B and the roll inertia of a prolate spheroid, D/L = 1/4")
        return Body(m, J, np.array([-COM_BEHIND_PIVOT * R, 0.0, 0.0]), np.zeros(3), np.zeros(3),
                    f"{name} body", src)
    src = (f"assumed: geometrically similar to the hawkmoth body (spheroid L = {BODY_LENGTH_RATIO:.3f} R, D/L = 1/4, "
           "CoM 0.25 R behind the pivot); hinges at O (seed sec. 4.1.1)")
    return similar_body(total, m_w, R, name=f"{name} body", source=src)
