"""Parameters of the two-axis rotation stage (seed Ch. 3 §3.1), with sources and uncertainty.

Every numeric default is a :class:`Value`-documented field: the value in SI, where it comes
from and how sure we are. :data:`PARAMETER_DOCS` maps ``"group.field"`` to that record; the
HTML report and ``docs/stage.md`` print it. Users override any value from a TOML file
(:func:`load_config`): unknown keys, wrong types and non-physical values raise
:class:`flapopt.errors.InputError` with the key named.

TOML layout (all keys optional)::

    [primary.motor]           # or [secondary.motor]
    resistance_ohm = 0.611
    [primary.gear]
    ratio = 1.0
    [primary.load]
    clamp_inertia_kgm2 = 3e-6
    [primary.drive]
    computation_delay_samples = 1.0
    [primary.design]
    phase_margin_deg = 55.0
    [[primary.trajectory]]    # replaces the default list
    name = "roll"
    amplitude_deg = 60.0
    frequency_hz = 5.0
    wing_axis = "x"
    [targets]
    phase_margin_min_deg = 45.0

A ``name`` in ``[primary.motor]``, ``[primary.gear]`` or ``[primary.drive]`` selects a catalogue
part (:func:`catalogue`: the parts of the two default axes; motors also as ``"RE 30"`` and
``"RE 65"``) with its values; a name not in the catalogue must come with every numeric value of
the part. Numeric values have ranges (``lo``/``hi`` in the field metadata, printed in the error),
and one simulation may take at most :data:`MAX_SIMULATION_STEPS` sub-steps.

Units: the key suffix names the unit (``_ohm``, ``_h``, ``_nm_per_a``, ``_kgm2`` ...); SI
throughout except ``_deg`` and ``_hz`` in user-facing names.
"""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

from flapopt.errors import InputError
from flapopt.inputs import load_toml

TWO_PI = 2.0 * math.pi


def _f(value, unit: str, source: str, uncertainty: str, *, key: str, lo: float | None = 0.0,
       lo_open: bool = True, hi: float | None = None):
    """A documented float field: ``key`` is the TOML name, [lo, hi] the allowed range."""
    return dataclasses.field(default=value, metadata=dict(
        unit=unit, source=source, uncertainty=uncertainty, key=key, lo=lo, lo_open=lo_open, hi=hi))


def _s(value, choices, source: str, *, key: str):
    return dataclasses.field(default=value, metadata=dict(
        unit="-", source=source, uncertainty="choice", key=key, choices=tuple(choices)))


CAT = "maxon catalogue data as quoted in issue 7 / recalled from the maxon programme; not " \
      "re-verified against a datasheet in this work (no web access)"


@dataclasses.dataclass(frozen=True)
class Motor:
    """Brushed DC motor (armature circuit, constants, rotor, friction, ratings)."""

    name: str = "maxon RE 30 60 W 24 V (310007)"
    resistance: float = _f(0.611, "Ohm", CAT, "±10 % (winding temperature: +39 % at 100 °C)",
                           key="resistance_ohm", hi=1e3)
    inductance: float = _f(0.119e-3, "H", CAT, "±20 %", key="inductance_h", hi=1.0)
    torque_constant: float = _f(25.9e-3, "N·m/A", CAT + "; consistent with the seed's nominal point "
                                "8050 rpm / 85.6 mN·m at 24 V (implies 26.0 mN·m/A)", "±5 %",
                                key="torque_constant_nm_per_a", hi=10.0)
    back_emf_constant: float = _f(25.9e-3, "V·s/rad", "= torque constant in SI (energy balance)",
                                  "±5 %", key="back_emf_constant_vs_per_rad", hi=10.0)
    rotor_inertia: float = _f(33.5e-7, "kg·m²", CAT + " (33.5 g·cm²)", "±10 %", key="rotor_inertia_kgm2", hi=1.0)
    coulomb_friction: float = _f(1.1e-3, "N·m", "estimate: half the no-load torque k_t·I_0 "
                                 "(I_0 ≈ 88 mA, recalled catalogue value)", "±100 %",
                                 key="coulomb_friction_nm", lo_open=False, hi=10.0)
    viscous_friction: float = _f(1.3e-6, "N·m·s/rad", "estimate: other half of k_t·I_0 at the "
                                 "no-load speed (≈ 8800 rpm)", "±100 %", key="viscous_friction_nms",
                                 lo_open=False, hi=1.0)
    nominal_current: float = _f(3.44, "A", CAT + " (max. continuous current)", "±5 %",
                                key="nominal_current_a", hi=1e3)
    nominal_voltage: float = _f(24.0, "V", "seed §3.1", "exact (rating)", key="nominal_voltage_v", hi=1e3)


@dataclasses.dataclass(frozen=True)
class Gear:
    """Gearhead between motor and load (ratio N = motor speed / load speed)."""

    name: str = "none (direct drive)"
    ratio: float = _f(1.0, "-", "seed §3.1", "exact", key="ratio", hi=1e4)
    efficiency: float = _f(1.0, "-", "direct drive", "exact", key="efficiency", hi=1.0)
    inertia: float = _f(0.0, "kg·m²", "direct drive (motor side)", "exact", key="inertia_kgm2",
                        lo_open=False, hi=1.0)


@dataclasses.dataclass(frozen=True)
class Load:
    """Rotating load on the axis output: wing, clamp/bracket and (optionally) the primary stage."""

    include_wing: bool = True
    wing_axis: str = _s("x", ("x", "y", "z"), "axis of the wing frame along the stage axis", key="wing_axis")
    wing_offset_x: float = _f(0.0, "m", "seed §3.2.2 (2.5 cm offset for pitch), §3.2.5 (adapter)",
                              "±2 mm", key="wing_offset_x_m", lo=-1.0, lo_open=False, hi=1.0)
    wing_offset_y: float = _f(0.0, "m", "seed §3.2.5 (1.9 cm adapter offset)", "±2 mm",
                              key="wing_offset_y_m", lo=-1.0, lo_open=False, hi=1.0)
    clamp_inertia: float = _f(3.0e-6, "kg·m²", "estimate: two 40×25×6 mm 6061 clamp plates + hub "
                              "about the primary axis", "±100 % (documented estimate)",
                              key="clamp_inertia_kgm2", lo_open=False, hi=1.0)
    carries_primary_stage: bool = False
    primary_stage_inertia: float = _f(1.0e-3, "kg·m²", "estimate: RE 30 (238 g, ≈3 cm off axis) + "
                                      "6061 U-bracket (≈0.4 kg, ≈4 cm radius of gyration) about the "
                                      "secondary axis; used when carries_primary_stage = true",
                                      "±100 % (documented estimate)", key="primary_stage_inertia_kgm2",
                                      lo_open=False, hi=10.0)
    extra_inertia: float = _f(0.0, "kg·m²", "any further rotating load", "user", key="extra_inertia_kgm2",
                              lo_open=False, hi=10.0)
    gravity: bool = False
    aero_model: str = _s("drag", ("drag", "core", "none"), "load torque: flat-plate drag (local), the "
                         "model core's blade-element moments (flapopt.model.aero), or none", key="aero_model")
    drag_coefficient: float = _f(2.0, "-", "flat plate normal to the flow (estimate)", "±50 %",
                                 key="drag_coefficient", lo_open=False, hi=10.0)
    air_density: float = _f(1.2, "kg/m³", "air at 20 °C; 0 for the vacuum runs", "±3 %",
                            key="air_density_kgm3", lo_open=False, hi=10.0)


@dataclasses.dataclass(frozen=True)
class Drive:
    """EPOS2 positioning controller: supply, current limits, current loop, sampling, delay."""

    name: str = "maxon EPOS2 24/5 (367676)"
    supply_voltage: float = _f(24.0, "V", "seed §3.1 (24 V, 5 A supply)", "exact", key="supply_voltage_v", hi=1e3)
    max_duty: float = _f(0.9, "-", "assumed max. PWM modulation of the EPOS2 output stage", "unverified",
                         key="max_duty", hi=1.0)
    continuous_current: float = _f(5.0, "A", "seed §3.1 (5 A nominal)", "exact (rating)",
                                   key="continuous_current_a", hi=1e3)
    peak_current: float = _f(10.0, "A", "EPOS2 24/5 max. output current (recalled hardware "
                             "reference)", "unverified", key="peak_current_a", hi=1e3)
    current_loop_bandwidth: float = _f(1000.0 * TWO_PI, "rad/s", "assumed; EPOS2 current loop is "
                                       "sampled at 10 kHz (recalled)", "unverified, ±50 %",
                                       key="current_loop_bandwidth_hz", hi=1e6 * TWO_PI)
    current_loop_model: str = _s("pi", ("pi", "first_order"), "PI with R/L cancellation, or a "
                                 "first-order lag", key="current_loop_model")
    sample_rate: float = _f(1000.0, "Hz", "seed §3.1 (1 kHz encoder/position loop)", "exact",
                            key="sample_rate_hz", lo=10.0, lo_open=False, hi=1e5)
    computation_delay_samples: float = _f(1.0, "samples", "assumed one-sample computation + "
                                          "output delay", "unverified (0…1 sample)",
                                          key="computation_delay_samples", lo_open=False, hi=5.0)
    substeps: int = 10
    register_scale_p: float = _f(1.0, "register per mA/qc", "placeholder: EPOS2 P-gain register scaling "
                                 "not verified", "unverified", key="register_scale_p", hi=1e12)
    register_scale_i: float = _f(1.0, "register per mA/(qc·s)", "placeholder: EPOS2 I-gain register "
                                 "scaling not verified", "unverified", key="register_scale_i", hi=1e12)
    register_scale_d: float = _f(1.0, "register per mA·s/qc", "placeholder: EPOS2 D-gain register "
                                 "scaling not verified", "unverified", key="register_scale_d", hi=1e12)


@dataclasses.dataclass(frozen=True)
class Encoder:
    counts_per_rev: float = _f(2000.0, "qc/rev", "seed §3.1 (HEDS, 2000 qc/rev, motor shaft)", "exact",
                               key="counts_per_rev", hi=1e9)


@dataclasses.dataclass(frozen=True)
class Design:
    """Synthesis settings of one axis."""

    method: str = _s("loopshape", ("loopshape", "convex"), "issue 7", key="method")
    crossover: float = _f(0.0, "rad/s", "0 = automatic (largest crossover meeting PM and Ms)",
                          "-", key="crossover_hz", lo_open=False)
    phase_margin: float = _f(math.radians(55.0), "rad", "loop-shaping target (pidtune's 60° gives "
                             "f_c 13.4 Hz here; 55° gives 18.7 Hz with 10° to spare on the 45° target)",
                             "-", key="phase_margin_deg", hi=math.radians(89.0))
    integral_ratio: float = _f(5.0, "-", "crossover / integral corner", "-", key="integral_ratio", hi=1e3)
    ms_max: float = _f(1.5, "-", "convex design bound on max|S|", "-", key="ms_max", lo=1.0, hi=100.0)
    mt_max: float = _f(1.3, "-", "convex design bound on max|T|", "-", key="mt_max", lo=1.0, hi=100.0)
    max_count_current: float = _f(0.5, "A", "bound on |C| at Nyquist × one count (quantisation noise)",
                                  "-", key="max_count_current_a", hi=1e3)
    fir_feedforward: bool = False
    fir_taps: int = 16


@dataclasses.dataclass(frozen=True)
class Trajectory:
    """A commanded sinusoid of the axis output, with the wing orientation it is run in."""

    name: str = "roll"
    amplitude: float = _f(math.radians(60.0), "rad", "seed §3.2.2", "-", key="amplitude_deg",
                          hi=math.radians(180.0))
    frequency: float = _f(5.0, "Hz", "seed §3.1", "-", key="frequency_hz", lo=0.01, lo_open=False, hi=100.0)
    wing_axis: str = _s("x", ("x", "y", "z"), "wing axis along the stage axis", key="wing_axis")
    wing_offset_x: float = _f(0.0, "m", "seed §3.2", "±2 mm", key="wing_offset_x_m", lo=-1.0, lo_open=False, hi=1.0)
    wing_offset_y: float = _f(0.0, "m", "seed §3.2", "±2 mm", key="wing_offset_y_m", lo=-1.0, lo_open=False, hi=1.0)


@dataclasses.dataclass(frozen=True)
class Axis:
    name: str
    motor: Motor
    gear: Gear
    load: Load
    drive: Drive
    encoder: Encoder
    design: Design
    trajectories: tuple[Trajectory, ...]


@dataclasses.dataclass(frozen=True)
class Targets:
    phase_margin_min: float = _f(math.radians(45.0), "rad", "issue 7", "-", key="phase_margin_min_deg",
                                 hi=math.radians(89.0))
    gain_margin_min_db: float = _f(6.0, "dB", "issue 7", "-", key="gain_margin_min_db", hi=60.0)
    ms_max: float = _f(1.6, "-", "issue 7", "-", key="ms_max", lo=1.0, hi=100.0)
    amplitude_error_max_pct: float = _f(1.0, "%", "issue 7", "-", key="amplitude_error_max_pct", hi=100.0)
    phase_error_max: float = _f(math.radians(1.0), "rad", "issue 7", "-", key="phase_error_max_deg", hi=math.pi)


@dataclasses.dataclass(frozen=True)
class StageConfig:
    primary: Axis
    secondary: Axis
    targets: Targets

    def axis(self, name: str) -> Axis:
        return {"primary": self.primary, "secondary": self.secondary}[name]


# --------------------------------------------------------------------------------------
# Defaults
# --------------------------------------------------------------------------------------

def default_primary() -> Axis:
    """Primary axis: RE 30 direct drive carrying the wing clamp (roll, or yaw with adapter)."""
    return Axis(
        name="primary", motor=Motor(), gear=Gear(), load=Load(), drive=Drive(), encoder=Encoder(),
        design=Design(max_count_current=0.5),
        trajectories=(
            Trajectory(name="roll", amplitude=math.radians(60.0), wing_axis="x"),
            Trajectory(name="yaw", amplitude=math.radians(29.0), wing_axis="z",
                       wing_offset_x=-0.005, wing_offset_y=0.019),
        ),
    )


SECONDARY_MOTOR_SOURCE = ("issue 7 estimate for a maxon RE 65 250 W 48 V (part 353297 most likely an "
                          "RE 65; not verified)")


def default_secondary() -> Axis:
    """Secondary axis: RE 65 (assumed) + 3.7:1 planetary gearhead carrying the primary stage."""
    motor = Motor(
        name="maxon RE 65 250 W 48 V (353297, assumed)",
        resistance=0.36, inductance=0.16e-3, torque_constant=0.129, back_emf_constant=0.129,
        rotor_inertia=1380e-7, coulomb_friction=0.02, viscous_friction=5.0e-5,
        nominal_current=5.9, nominal_voltage=48.0,
    )
    gear = Gear(name="maxon planetary gearhead 110408 (GP 81 A 3.7:1 assumed)", ratio=3.7,
                efficiency=0.8, inertia=1.0e-5)
    load = Load(wing_axis="y", wing_offset_x=0.025, clamp_inertia=3.0e-6, carries_primary_stage=True)
    drive = Drive(name="maxon EPOS2 70/10 (375711)", supply_voltage=48.0, continuous_current=10.0,
                  peak_current=25.0)
    return Axis(
        name="secondary", motor=motor, gear=gear, load=load, drive=drive, encoder=Encoder(),
        design=Design(max_count_current=1.0),
        trajectories=(Trajectory(name="pitch", amplitude=math.radians(35.0), wing_axis="y",
                                 wing_offset_x=0.025),),
    )


def default_config() -> StageConfig:
    return StageConfig(primary=default_primary(), secondary=default_secondary(), targets=Targets())


#: Documentation of the defaults that differ per axis (the field metadata documents the rest).
AXIS_NOTES = {
    ("secondary", "motor"): SECONDARY_MOTOR_SOURCE + "; R 0.36 Ω ±10 %, L 0.16 mH ±20 %, "
    "k_t 0.129 N·m/A (issue range 0.123–0.129; the seed's 3340 rpm at 722 mN·m and 48 V implies "
    "≈0.13), rotor 1380 g·cm² ±5 %, Coulomb 20 mN·m and viscous 5e-5 N·m·s/rad are estimates ±100 %, "
    "nominal current 5.9 A = 722 mN·m / k_t + I_0.",
    ("secondary", "gear"): "ratio 3.7 (seed §3.1; §3.1.1 says 3.8 — set ratio = 3.8 to test it), "
    "efficiency 0.8 ±0.1 and gearhead inertia 100 g·cm² ±100 % are assumptions for a one-stage "
    "planetary head (part 110408 not verified); backlash is not modelled.",
    ("secondary", "load"): "carries_primary_stage = true: the primary stage (RE 30 238 g ≈3 cm off "
    "axis, U-bracket ≈0.4 kg with ≈4 cm radius of gyration, primary_stage_inertia 1.0e-3 kg·m²) rides "
    "on the secondary axis: documented estimate ±100 %; the wing pitches about its span axis with the "
    "seed's 2.5 cm offset (§3.2.2).",
    ("primary", "load"): "roll: the wing turns about its chord-wise x axis through the root; yaw "
    "(pitch-yaw configuration, §3.2.5): about the normal z axis with the adapter offsets 1.9 cm (J'' "
    "taken as y) and −0.5 cm (I'' taken as x) — the mapping of I''/J'' to the wing frame is our "
    "assumption.",
    ("secondary", "drive"): "EPOS2 70/10: 48 V supply, 10 A continuous (seed §3.1), 25 A peak "
    "(recalled, unverified).",
}


# --------------------------------------------------------------------------------------
# TOML overrides
# --------------------------------------------------------------------------------------

_GROUPS = {"motor": Motor, "gear": Gear, "load": Load, "drive": Drive, "encoder": Encoder,
           "design": Design}

#: Short names accepted for the catalogue motors (``name = "RE 65"``).
MOTOR_ALIASES = {"RE 30": "maxon RE 30 60 W 24 V (310007)", "RE 65": "maxon RE 65 250 W 48 V (353297, assumed)"}


def catalogue() -> dict[str, dict[str, object]]:
    """Known parts by group and full name: the motors, gears and drives of the two default axes.

    A ``name`` in the TOML selects the part's catalogue values (the table's other keys override
    them); a name not in the catalogue is a custom part and must give every numeric value, so a
    name never silently carries another part's numbers.
    """
    parts = {"motor": {}, "gear": {}, "drive": {}}
    for axis in (default_primary(), default_secondary()):
        for group, known in parts.items():
            part = getattr(axis, group)
            known[part.name] = part
    return parts


def _numeric_keys(obj) -> list[str]:
    return [f.metadata["key"] for f in dataclasses.fields(obj) if "key" in f.metadata and "choices" not in f.metadata]


def _named_part(group: str, current, table: dict, where: str):
    """The part a table's ``name`` selects (see :func:`catalogue`), before the table's overrides."""
    name = table["name"]
    if not isinstance(name, str):
        raise InputError(f"{where}.name must be a string, got {name!r}")
    known = catalogue()[group]
    full = MOTOR_ALIASES.get(name, name) if group == "motor" else name
    if full in known:
        return known[full], {**table, "name": full}
    missing = [k for k in _numeric_keys(current) if k not in table]
    if missing:
        names = list(known) + (list(MOTOR_ALIASES) if group == "motor" else [])
        raise InputError(f"{where}.name {name!r} is not a known {group}; known: {'; '.join(names)}. "
                         f"For another {group} give all its values as well (missing: {', '.join(missing)})")
    return current, table


def _to_si(meta: dict, value: float) -> float:
    key = meta["key"]
    if key.endswith("_deg"):
        return math.radians(value)
    if key.endswith("_hz") and meta["unit"] == "rad/s":
        return TWO_PI * value
    return value


def from_si(meta: dict, value: float) -> float:
    """Convert an SI field value to the user-facing unit of its TOML key."""
    key = meta["key"]
    if key.endswith("_deg"):
        return math.degrees(value)
    if key.endswith("_hz") and meta["unit"] == "rad/s":
        return value / TWO_PI
    return value


def _check_value(where: str, meta: dict, value):
    if "choices" in meta:
        if value not in meta["choices"]:
            raise InputError(f"{where} must be one of {', '.join(meta['choices'])}; got {value!r}")
        return value
    if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
        raise InputError(f"{where} must be a finite number, got {value!r}")
    lo, hi = meta.get("lo"), meta.get("hi")
    v = float(value)
    if lo is not None and (v < lo or (meta.get("lo_open", True) and v == lo)):
        op = ">" if meta.get("lo_open", True) else ">="
        raise InputError(f"{where} must be {op} {lo}, got {value!r}")
    si = _to_si(meta, v)
    if hi is not None and si > hi * (1 + 1e-12):
        raise InputError(f"{where} must be <= {from_si(meta, hi):g}, got {value!r}")
    return si


def _override(obj, table: dict, where: str):
    """Return ``obj`` with the fields named in ``table`` (TOML keys) replaced, validated."""
    fields = {}
    for f in dataclasses.fields(obj):
        key = f.metadata.get("key", f.name)
        fields[key] = f
    changes = {}
    for key, value in table.items():
        if key not in fields:
            allowed = ", ".join(sorted(fields))
            raise InputError(f"unknown key {where}.{key}; allowed: {allowed}")
        f = fields[key]
        if "key" in f.metadata:
            changes[f.name] = _check_value(f"{where}.{key}", f.metadata, value)
        elif f.type in ("str",):
            if not isinstance(value, str):
                raise InputError(f"{where}.{key} must be a string, got {value!r}")
            changes[f.name] = value
        elif f.type in ("bool",):
            if not isinstance(value, bool):
                raise InputError(f"{where}.{key} must be true or false, got {value!r}")
            changes[f.name] = value
        elif f.type in ("int",):
            if isinstance(value, bool) or not isinstance(value, int) or not 1 <= value <= 256:
                raise InputError(f"{where}.{key} must be an integer in [1, 256], got {value!r}")
            changes[f.name] = value
        else:  # pragma: no cover - all fields are covered above
            raise InputError(f"{where}.{key} cannot be set")
    return dataclasses.replace(obj, **changes)


def apply_overrides(config: StageConfig, data: dict) -> StageConfig:
    """Apply a parsed TOML mapping to ``config`` with strict validation (see module doc)."""
    if not isinstance(data, dict):
        raise InputError("configuration must be a TOML table")
    new = {}
    for top, table in data.items():
        if top not in ("primary", "secondary", "targets"):
            raise InputError(f"unknown section [{top}]; allowed: primary, secondary, targets")
        if not isinstance(table, dict):
            raise InputError(f"[{top}] must be a table")
        if top == "targets":
            new["targets"] = _override(config.targets, table, "targets")
            continue
        axis = config.axis(top)
        parts = {}
        for group, sub in table.items():
            where = f"{top}.{group}"
            if group == "trajectory":
                if not isinstance(sub, list) or not sub or not all(isinstance(t, dict) for t in sub):
                    raise InputError(f"{where} must be a non-empty array of tables [[{where}]]")
                if len(sub) > MAX_TRAJECTORIES:
                    raise InputError(f"{where}: {len(sub)} trajectories, at most {MAX_TRAJECTORIES} per axis "
                                     "(each is simulated)")
                parts["trajectories"] = tuple(_override(Trajectory(), t, f"{where}[{i}]")
                                              for i, t in enumerate(sub))
            elif group in _GROUPS:
                if not isinstance(sub, dict):
                    raise InputError(f"[{where}] must be a table")
                base = getattr(axis, group)
                if group in ("motor", "gear", "drive") and "name" in sub:
                    base, sub = _named_part(group, base, sub, where)
                parts[group] = _override(base, sub, where)
            else:
                raise InputError(f"unknown section [{where}]; allowed: {', '.join(_GROUPS)}, trajectory")
        new[top] = dataclasses.replace(axis, **parts)
    config = dataclasses.replace(config, **new)
    validate(config)
    return config


MAX_TRAJECTORIES = 16
"""Most ``[[axis.trajectory]]`` tables per axis (each one is a full tracking simulation)."""
MAX_SIMULATION_STEPS = 1_000_000
"""Most sub-steps one simulated run may take (≈ 25 s; the default 5 Hz roll takes 12 000)."""
TRACKING_PERIODS = 6
"""Periods one tracking simulation covers (1 lead-in + 3 settling + 2 evaluated, evaluate.tracking)."""
SWEEP_SECONDS = 1.2
"""Longest loop-gain sweep run: 1 s settling + 2 periods at 10 Hz (evaluate.cross_checks)."""


def validate(config: StageConfig) -> None:
    """Cross-field checks (impossible targets, inconsistent design bounds)."""
    t = config.targets
    if t.ms_max <= 1.0:
        raise InputError(f"targets.ms_max must be > 1 (|S| >= 1 somewhere for any loop), got {t.ms_max}")
    for ax in (config.primary, config.secondary):
        d = ax.design
        if d.mt_max <= 1.0:
            raise InputError(f"{ax.name}.design.mt_max must be > 1, got {d.mt_max}")
        nyq = 0.5 * ax.drive.sample_rate * TWO_PI
        if d.crossover >= 0.5 * nyq:
            raise InputError(f"{ax.name}.design.crossover_hz must be < sample_rate_hz/4 "
                             f"({0.25 * ax.drive.sample_rate:g} Hz), got {d.crossover / TWO_PI:g}")
        sub_rate = ax.drive.sample_rate * ax.drive.substeps
        for i, tr in enumerate(ax.trajectories):
            if tr.frequency * 4 >= ax.drive.sample_rate:
                raise InputError(f"{ax.name}.trajectory '{tr.name}': frequency_hz must be < "
                                 f"sample_rate_hz/4")
            steps = TRACKING_PERIODS / tr.frequency * sub_rate
            if steps > MAX_SIMULATION_STEPS:
                f_min = TRACKING_PERIODS * sub_rate / MAX_SIMULATION_STEPS
                raise InputError(
                    f"{ax.name}.trajectory[{i}].frequency_hz = {tr.frequency:g} needs {steps:.3g} simulation "
                    f"sub-steps ({TRACKING_PERIODS} periods at sample_rate_hz x substeps = {sub_rate:g}/s), more "
                    f"than {MAX_SIMULATION_STEPS}; use frequency_hz >= {f_min:.3g} or fewer samples")
        if SWEEP_SECONDS * sub_rate > MAX_SIMULATION_STEPS:
            raise InputError(f"{ax.name}.drive: sample_rate_hz x substeps = {sub_rate:g}/s needs more than "
                             f"{MAX_SIMULATION_STEPS} simulation sub-steps for the {SWEEP_SECONDS:g} s loop-gain "
                             "sweep; lower sample_rate_hz or substeps")
        if ax.drive.peak_current < ax.drive.continuous_current:
            raise InputError(f"{ax.name}.drive.peak_current_a must be >= continuous_current_a")


def load_config(path: str | Path | None, *, name: str = "config file") -> StageConfig:
    """Default configuration, overridden by the TOML file ``path`` (if given).

    The file is read under the rules of :mod:`flapopt.inputs` (a regular file, UTF-8, nesting
    bounded, no duplicate keys, no ``nan``/``inf``). Every problem with it (missing, a directory,
    a FIFO or device, unreadable, not UTF-8, not TOML, a bad key or value) raises
    :class:`InputError` whose message starts with ``name`` and the path.
    """
    config = default_config()
    if path is None:
        return config
    data = load_toml(name, path)
    try:
        return apply_overrides(config, data)
    except InputError as exc:
        raise InputError(f"{name} {str(path)!r}: {exc}") from exc


def parameter_table(obj) -> list[dict]:
    """Rows (key, value in user units, unit, source, uncertainty) of a parameter group."""
    rows = []
    for f in dataclasses.fields(obj):
        if "key" not in f.metadata:
            continue
        m = f.metadata
        val = getattr(obj, f.name)
        unit = m["unit"]
        if m["key"].endswith("_deg"):
            unit = "deg"
        elif m["key"].endswith("_hz"):
            unit = "Hz"
        shown = from_si(m, val) if not isinstance(val, str) else val
        rows.append(dict(key=m["key"], value=shown, unit=unit, source=m["source"],
                         uncertainty=m["uncertainty"]))
    return rows
