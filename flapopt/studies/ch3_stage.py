"""Ch. 3 predictions for the two-axis rotation stage (Table 3.2 wing, Fig. 3.9–3.16).

The wing (Table 3.2, geometry as assumed in ``docs/fem.md``: an isosceles triangle with its
apex at the rotation point, 11.4 cm span, 3.8 cm chord at the tip, 0.42 mm aluminium, clamped
over y ≤ 1.9 cm) gets its mode shapes, a_k and modal strains from :func:`flapopt.fem.modal_analysis`;
the natural frequencies are the measured 20.0 / 140.6 Hz, as the seed does ("Experimental natural
frequencies are used in the theoretical model", §3.2.1). Offsets shift the wing in its plane
(Appendix C's X_shift, Y_shift): a_k → a_k + d ∫φ_k dm. The wing sits in the Ch. 2 frame (span
along J'', roll about I, pitch about J', yaw in the plane), Eq. 2.14 (``convention="ch2"``).

The strain gauge (uniaxial, spanwise, "near the base", §3.1) is **assumed** at the centreline,
5 mm outboard of the clamp line: (x, y) = (0, 2.4 cm) in the unshifted FE frame; ε_y on the +z
surface.

Two ways to get the strain magnitude at ω, 2ω (|ε| in με):

``"steady"``
    the periodic steady state (``simulate.periodic_steady_state``) with ζ = 0.01 (the seed gives
    no damping for this wing; the undamped steady state does not exist for the yaw cases, whose
    4ω content meets ω₁ = 20 Hz = 4 × 5 Hz), harmonic amplitudes of one period;
``"seed"``
    Appendix C: from rest, undamped, 0–2 s at 1 kHz, FFT zero-padded to 2^nextpow2(L),
    magnitude 2|Y|/L, read at the largest bin within ±0.5 Hz of the frequency.
"""

from __future__ import annotations

import dataclasses
import functools
import math

import numpy as np

from flapopt.analysis.simulate import integrate, periodic_steady_state
from flapopt.model.kinematics import Harmonic, Kinematics
from flapopt.model.wing import MassProperties, ModalData, Wing
from flapopt.model.wing_model import WingModel
from flapopt.progress import progress

TABLE_3_2 = {"youngs_modulus": 68.9e9, "poisson_ratio": 0.33, "density": 2700.0, "chord": 0.038,
             "span": 0.114, "thickness": 0.42e-3}
"""Table 3.2 (SI)."""
CLAMP_Y = 0.019
"""Clamp line "approximately 1.9 cm from the wing base" (m)."""
MEASURED_HZ = (20.0, 140.6)
FE_SEED_HZ = (20.5, 146.0)
GAUGE = (0.0, 0.024)
"""Assumed gauge position in the unshifted FE frame (m)."""
DRIVE_HZ = 5.0
OFFSET_UPRIGHT = (-0.025, 0.0)
"""2.5 cm in −I'' (§3.2.2–3.2.4), m."""
OFFSET_PITCH_YAW = (-0.005, 0.019)
"""Pitch–yaw adapter: 1.9 cm in +J'', 0.5 cm in −I'' (§3.2.5), m."""
DEG = math.pi / 180.0


@functools.cache
def plate_modes(mesh_size: float = 4e-3, n_modes: int = 4):
    """FE modes of the Table 3.2 wing (``flapopt.fem.plate``), Argyris, clamped over y ≤ 1.9 cm."""
    from flapopt.fem.plate import modal_analysis, triangle_planform

    region = np.array([[-1.0, -1.0], [1.0, -1.0], [1.0, CLAMP_Y], [-1.0, CLAMP_Y]])
    p = TABLE_3_2
    return modal_analysis(triangle_planform(p["span"], p["chord"], apex="root"), thickness=p["thickness"],
                          density=p["density"], youngs_modulus=p["youngs_modulus"], poisson_ratio=p["poisson_ratio"],
                          n_modes=n_modes, mesh_size=mesh_size, clamp=region)


def modal_participation(modes) -> np.ndarray:
    """∫φ_k dm (n,) (√kg) by the nodal sum."""
    return modes.nodal_shape.T @ modes.nodal_mass


def stage_modal_data(offset=(0.0, 0.0), *, frequencies_hz=MEASURED_HZ, zeta: float = 0.01,
                     mesh_size: float = 4e-3) -> ModalData:
    """ModalData of the stage wing shifted in its plane, with the modal strain at the gauge.

    Parameters
    ----------
    offset : (2,) in-plane shift (I″, J″) of the wing from the rotation point (m)
    frequencies_hz : natural frequencies (Hz), one per mode kept (default the measured two)
    zeta : modal damping ratio
    mesh_size : FE element size (m)

    Returns
    -------
    ModalData with a (n, 2) √kg·m = a_FE + offset ∫φ dm and modal_strain (n, 1, 3) 1/(√kg·m)
    at :data:`GAUGE` (+ offset).
    """
    r = plate_modes(mesh_size)
    n = len(frequencies_hz)
    d = np.asarray(offset, float)
    a = r.a[:n] + modal_participation(r)[:n, None] * d[None, :]
    eps = r.strains(np.array([GAUGE]))[:n]
    return ModalData(natural_frequency=2 * math.pi * np.asarray(frequencies_hz, float), damping_ratio=[zeta] * n,
                     a=a, strain_points=np.array([GAUGE]) + d, modal_strain=eps, labels=tuple(r.labels[:n]),
                     source="flapopt.fem.plate Table 3.2 wing, measured frequencies")


def _wing(modal: ModalData) -> Wing:
    from flapopt.fem.plate import triangle_planform

    p = TABLE_3_2
    pf = triangle_planform(p["span"], p["chord"], apex="root")
    return Wing(pf, MassProperties.from_planform(pf, areal_density=p["density"] * p["thickness"]), modal, "stage")


@dataclasses.dataclass(frozen=True)
class StageCase:
    """One stage configuration: amplitudes (rad), frequencies (Hz) per axis, offset (m)."""

    name: str
    roll: float = 0.0
    pitch: float = 0.0
    yaw: float = 0.0
    offset: tuple = OFFSET_UPRIGHT
    roll_hz: float = DRIVE_HZ
    pitch_hz: float = DRIVE_HZ
    yaw_hz: float = DRIVE_HZ

    @property
    def period_hz(self) -> float:
        """Frequency of the common period (Hz): the gcd of the three (integer Hz)."""
        return float(math.gcd(*(int(round(f)) for f in (self.roll_hz, self.pitch_hz, self.yaw_hz))))

    def kinematics(self) -> Kinematics:
        return Kinematics(Harmonic(self.roll, 0.0, self.roll_hz), Harmonic(self.pitch, 0.0, self.pitch_hz),
                          Harmonic(self.yaw, 0.0, self.yaw_hz), self.period_hz)


SWEEPS = {
    # name: (base case, swept axis, max amplitude deg, frequencies reported as multiples of 5 Hz)
    "pitch": (StageCase("pitch"), "pitch", 35.0),
    "roll": (StageCase("roll"), "roll", 60.0),
    "pitch_roll": (StageCase("pitch_roll", roll=29 * DEG), "pitch", 23.0),
    "roll_yaw": (StageCase("roll_yaw", roll=29 * DEG), "yaw", 23.0),
    "pitch_yaw": (StageCase("pitch_yaw", pitch=18 * DEG, offset=OFFSET_PITCH_YAW), "yaw", 29.0),
    "split_roll_yaw": (StageCase("split_roll_yaw", roll=29 * DEG, yaw_hz=3.0), "yaw", 23.0),
    "split_pitch_yaw": (StageCase("split_pitch_yaw", pitch=18 * DEG, yaw_hz=3.0, offset=OFFSET_PITCH_YAW),
                        "yaw", 29.0),
}
"""Fig. 3.9–3.13 and 3.16 (amplitudes and offsets as §3.2 states them)."""


class StagePredictor:
    """Strain at the gauge for stage cases (see module docstring); caches the models per offset."""

    def __init__(self, *, zeta: float = 0.01, mesh_size: float = 4e-3, frequencies_hz=MEASURED_HZ):
        self.zeta, self.mesh_size, self.freqs = zeta, mesh_size, frequencies_hz
        self._models = {}

    def model(self, offset) -> WingModel:
        key = tuple(offset)
        if key not in self._models:
            md = stage_modal_data(offset, frequencies_hz=self.freqs, zeta=self.zeta, mesh_size=self.mesh_size)
            self._models[key] = WingModel(_wing(md), convention="ch2")
        return self._models[key]

    def strain_steady(self, case: StageCase, n: int = 400) -> tuple[np.ndarray, np.ndarray]:
        """(t (n,), ε_y (n,)) over one common period of the periodic steady state."""
        m = self.model(case.offset)
        kin = case.kinematics()
        per = periodic_steady_state(m, kin)
        t = np.arange(n) / (n * case.period_hz)
        x = integrate(m, kin, per.x0, t)
        return t, m.wing.modes.strain(x[:, :m.n_modes])[:, 0, 1]

    def strain_from_rest(self, case: StageCase, duration: float = 2.0, fs: float = 1000.0):
        """(t, ε_y) from rest, undamped (Appendix C), sampled at ``fs``."""
        m = self.model(case.offset)
        t = np.arange(0.0, duration + 0.5 / fs, 1.0 / fs)
        x = integrate(m, case.kinematics(), np.zeros(2 * m.n_modes), t, zeta=np.zeros(m.n_modes))
        return t, m.wing.modes.strain(x[:, :m.n_modes])[:, 0, 1]

    def magnitudes(self, case: StageCase, freqs_hz, method: str = "steady") -> np.ndarray:
        """|ε_y| at the gauge (με), shape (len(freqs_hz),), at the frequencies ``freqs_hz`` (Hz).

        ``method``: ``"steady"`` (periodic steady state, harmonic fit) or ``"seed"`` (Appendix C).
        """
        from flapopt.studies.ch3_measurement import fft_magnitude_seed, harmonic_amplitudes

        if method == "steady":
            t, e = self.strain_steady(case)
            return 1e6 * harmonic_amplitudes(t, e, freqs_hz)
        t, e = self.strain_from_rest(case)
        return 1e6 * fft_magnitude_seed(t, e, freqs_hz)

    def sweep(self, name: str, n: int = 12, method: str = "steady") -> dict:
        """Magnitudes vs the swept amplitude for one of :data:`SWEEPS`.

        Returns
        -------
        dict: ``amplitude_deg`` (n,), ``axis``, ``frequencies_hz`` (k,), ``magnitude_ue`` (n, k) με.
        """
        base, axis, top = SWEEPS[name]
        amps = np.linspace(0.0, top, n)
        if name.startswith("split"):
            freqs = (2.0, 3.0, 5.0, 8.0, 10.0)
        else:
            freqs = (DRIVE_HZ, 2 * DRIVE_HZ, 3 * DRIVE_HZ)
        rows = [self.magnitudes(dataclasses.replace(base, **{axis: a * DEG}), freqs, method) for a in amps]
        return {"amplitude_deg": amps, "axis": axis, "frequencies_hz": freqs, "magnitude_ue": np.array(rows)}


def gravity_static_strain(angle_deg: float = 60.0, *, mesh_size: float = 4e-3) -> float:
    """Static ε_y (με) at the gauge of the wing tilted ``angle_deg`` from vertical under gravity
    (Fig. 3.14): q_k = g sin θ ∫φ_k dm / ω_k² over all FE modes, FE frequencies."""
    r = plate_modes(mesh_size)
    q = 9.81 * math.sin(math.radians(angle_deg)) * modal_participation(r) / r.natural_frequency**2
    return float(1e6 * abs(q @ r.strains(np.array([GAUGE]))[:, 0, 1]))


def run(fast: bool = False) -> dict:
    """All Ch. 3 predictions (see :data:`SWEEPS`) and the checks of the seed's statements."""
    h = 6e-3 if fast else 4e-3
    n = 4 if fast else 12
    r = plate_modes(h)
    pred = StagePredictor(mesh_size=h)
    out = {"fe_hz": r.natural_frequency_hz[:2].tolist(), "fe_labels": list(r.labels[:2]),
           "gravity_60deg_ue": gravity_static_strain(60.0, mesh_size=h), "sweeps": {}, "sweeps_seed_method": {}}
    for name in progress(SWEEPS, "ch3 stage sweeps", unit="sweep"):
        out["sweeps"][name] = pred.sweep(name, n)
        if not name.startswith("split"):
            out["sweeps_seed_method"][name] = pred.sweep(name, n, method="seed")
    # statements of §3.2 checked on the model
    roll60 = StageCase("roll", roll=60 * DEG)
    out["roll_offset_ratio"] = float(pred.magnitudes(roll60, [DRIVE_HZ])[0]
                                     / pred.magnitudes(dataclasses.replace(roll60, offset=(0.0, 0.0)), [DRIVE_HZ])[0])
    pitch35 = StageCase("pitch", pitch=35 * DEG)
    out["pitch_offset_ratio"] = float(pred.magnitudes(pitch35, [DRIVE_HZ])[0]
                                      / pred.magnitudes(dataclasses.replace(pitch35, offset=(0.0, 0.0)), [DRIVE_HZ])[0])
    pr = out["sweeps"]["pitch_roll"]["magnitude_ue"][-1]
    out["pitch_roll_3w_over_w"] = float(pr[2] / pr[0])
    py = out["sweeps"]["pitch_yaw"]["magnitude_ue"][-1]
    out["pitch_yaw_2w_over_w_at_29deg"] = float(py[1] / py[0])
    sp = out["sweeps"]["split_roll_yaw"]["magnitude_ue"][-1]
    out["split_lines_hz"] = [f for f, m in zip((2.0, 3.0, 5.0, 8.0, 10.0), sp, strict=True) if m > 0.05 * sp.max()]
    out["split_10hz_over_8hz"] = float(sp[4] / sp[3])
    return out
