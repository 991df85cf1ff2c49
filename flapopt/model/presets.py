"""Named insect presets: wing, body mass, flapping frequency, coefficients, kinematics.

Data only. Sources: seed Table 4.1 (hawkmoth, Ch. 4: x_s = b), Table 5.1 (hawkmoth,
Ch. 5: x_s = 0, one elastic mode), Table 4.2 (bumblebee, fruit fly wings; x_s = b as in
Ch. 4). Mass properties are computed from the planform and the wing mass (the tables'
moments of inertia are listed alongside in ``table_inertia`` for comparison: they differ
by up to 1 % from the planform values, see ``docs/conventions.md``). Body masses of the
bumblebee and fruit fly are not in the seed: they are Berman & Wang (2007, J. Fluid
Mech. 582) values, 175 mg and 0.72 mg, and are marked as such.
"""

from __future__ import annotations

import dataclasses
import math

from flapopt.errors import check_choice
from flapopt.model.aero import AeroCoefficients
from flapopt.model.constants import G
from flapopt.model.kinematics import Kinematics
from flapopt.model.wing import SQRT_G_CM, MassProperties, ModalData, SemiEllipse, Wing

MM = 1e-3
MG = 1e-6
G_MM2 = 1e-9  # g·mm² in kg·m²


@dataclasses.dataclass(frozen=True)
class Insect:
    """One flier: wing, body mass (kg, total, both wings included), f (Hz), coefficients, kinematics."""

    name: str
    wing: Wing
    body_mass: float
    frequency: float
    coefficients: AeroCoefficients
    kinematics: Kinematics
    source: str
    table_inertia: dict = dataclasses.field(default_factory=dict)

    @property
    def weight(self) -> float:
        """m g (N)."""
        return self.body_mass * G


def _kin(freq: float) -> Kinematics:
    # Table 4.1: α₀ = 60°, β₀ = 45°, φ_β = π/2, γ₀ = 0 unless a study sets it.
    return Kinematics.harmonic(roll_amplitude=math.radians(60.0), pitch_amplitude=math.radians(45.0),
                               pitch_phase=0.5 * math.pi, frequency=freq)


def _semi_ellipse_wing(name, R_mm, b_mm, m_mg, offset_x, source, modes=None):
    pf = SemiEllipse(R_mm * MM, b_mm * MM, offset_x * MM)
    return Wing(pf, MassProperties.from_planform(pf, mass=m_mg * MG), modes, name, source)


TABLE_5_1_A1 = -0.55 * SQRT_G_CM
"""Table 5.1: a₁ = −0.55 ê_y read in √g·cm (≈ −1.74e-4 √kg·m), see ``docs/conventions.md``."""


def hawkmoth_ch5_modes(natural_frequency_hz: float = 84.6, damping_ratio: float = 0.01) -> ModalData:
    """The one-mode hawkmoth wing of Ch. 5: a₁ = −0.55 √g·cm ê_y, ζ = 0.01."""
    return ModalData(
        natural_frequency=[2.0 * math.pi * natural_frequency_hz],
        damping_ratio=[damping_ratio],
        a=[[0.0, TABLE_5_1_A1]],
        labels=("bending",),
        source="seed Table 5.1 (a1 = -0.55 sqrt(g)*cm e_y)",
    )


def hawkmoth_ch4() -> Insect:
    wing = _semi_ellipse_wing("hawkmoth-ch4", 51.9, 11.62, 47.0, 11.62, "seed Table 4.1 (x_s = b)")
    return Insect("hawkmoth-ch4", wing, 1.648e-3, 25.0, AeroCoefficients(), _kin(25.0), "seed Table 4.1",
                  {"I_xx": 31.65 * G_MM2, "I_yy": 7.88 * G_MM2, "I_zz": 39.46 * G_MM2, "I_xy": 11.98 * G_MM2})


def hawkmoth_ch5(natural_frequency_hz: float | None = 84.6, damping_ratio: float = 0.01) -> Insect:
    """Table 5.1 hawkmoth (x_s = 0); ``natural_frequency_hz=None`` gives the rigid wing."""
    modes = None if natural_frequency_hz is None else hawkmoth_ch5_modes(natural_frequency_hz, damping_ratio)
    wing = _semi_ellipse_wing("hawkmoth-ch5", 51.9, 11.62, 47.0, 0.0, "seed Table 5.1 (x_s = 0)", modes)
    return Insect("hawkmoth-ch5", wing, 1.648e-3, 25.0, AeroCoefficients(), _kin(25.0), "seed Table 5.1",
                  {"I_xx": 31.38 * G_MM2, "I_yy": 1.57 * G_MM2, "I_zz": 32.95 * G_MM2, "I_xy": 0.0})


def bumblebee() -> Insect:
    wing = _semi_ellipse_wing("bumblebee", 13.2, 2.54, 0.46, 2.54, "seed Table 4.2 (x_s = b)")
    return Insect("bumblebee", wing, 175e-6, 116.0, AeroCoefficients(), _kin(116.0),
                  "seed Table 4.2; body mass 175 mg from Berman & Wang (2007), not in the seed",
                  {"I_xx": 0.0201 * G_MM2, "I_yy": 0.0022 * G_MM2, "I_zz": 0.0222 * G_MM2, "I_xy": 0.0048 * G_MM2})


def fruitfly() -> Insect:
    wing = _semi_ellipse_wing("fruitfly", 2.02, 0.4265, 8.6e-4, 0.4265, "seed Table 4.2 (x_s = b)")
    return Insect("fruitfly", wing, 0.72e-6, 254.0, AeroCoefficients(), _kin(254.0),
                  "seed Table 4.2; body mass 0.72 mg from Berman & Wang (2007), not in the seed",
                  {"I_xx": 8.60e-7 * G_MM2, "I_yy": 1.82e-7 * G_MM2, "I_zz": 1.04e-7 * G_MM2, "I_xy": 2.99e-7 * G_MM2})


PRESETS = {
    "hawkmoth-ch4": hawkmoth_ch4,
    "hawkmoth-ch5": hawkmoth_ch5,
    "bumblebee": bumblebee,
    "fruitfly": fruitfly,
}


def preset(name: str) -> Insect:
    """The preset called ``name`` (one of :data:`PRESETS`)."""
    check_choice("preset", name, PRESETS)
    return PRESETS[name]()


# ---------------------------------------------------------------------------------------------
# The same fliers as wing definition files (flapopt/data/wings/*.toml): planform, membrane,
# material and clamp, so that their FE modes come from their own planform and mass
# (flapopt.fem.wing_modes.preset_modal_data). The Insect objects above stay as they are: the
# Table 5.1 hover reproduction keeps the seed's own modal data.
# ---------------------------------------------------------------------------------------------
PRESET_FILES = {
    "hawkmoth-ch4": "hawkmoth-ch4.toml",
    "hawkmoth-ch5": "hawkmoth-ch5.toml",
    "bumblebee": "bumblebee.toml",
    "fruitfly": "fruitfly.toml",
}


def shipped_wing_files() -> list:
    """Paths of every wing definition shipped in ``flapopt/data/wings`` (presets and examples)."""
    from importlib import resources

    root = resources.files("flapopt").joinpath("data/wings")
    return sorted((p for p in root.iterdir() if p.name.endswith(".toml")), key=lambda p: p.name)


def preset_definition(name: str):
    """The :class:`~flapopt.model.wing_definition.WingDefinition` of preset ``name`` (shipped TOML)."""
    from importlib import resources

    from flapopt.model.wing_file import loads_wing_definition

    check_choice("preset", name, PRESET_FILES)
    res = resources.files("flapopt").joinpath("data/wings", PRESET_FILES[name])
    return loads_wing_definition(res.read_text(encoding="utf-8"), source=f"flapopt/data/wings/{PRESET_FILES[name]}")


def insect_from_definition(defn, wing: Wing | None = None) -> Insect:
    """An :class:`Insect` from a wing definition: its flier, coefficients and the Table 4.1
    harmonic kinematics at its flapping frequency; ``wing`` defaults to the rigid wing with the
    definition's mass properties."""
    fl = defn.flier
    return Insect(defn.name, wing if wing is not None else defn.rigid_wing(), fl.body_mass, fl.frequency,
                  fl.coefficients, _kin(fl.frequency), fl.source or defn.source)
