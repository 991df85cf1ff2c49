"""The Ch. 3 stage's DC motor, gear and drive as a wing actuator (:class:`flapopt.model.actuator.DCMotor`).

The co-design problems (:mod:`flapopt.design.actuator_codesign`) sit below the stage in the layer
order, so they take the motor as plain numbers; this adapter reads them from the stage's parameter
set (:mod:`flapopt.stage.params`, with its sources), never re-typed.
"""

from __future__ import annotations

from flapopt.model.actuator import DCMotor
from flapopt.stage.params import StageConfig, default_config


def dc_motor_from_stage(axis: str = "primary", config: StageConfig | None = None, **overrides) -> DCMotor:
    """The motor + gear + drive limits of one stage axis ("primary": RE 30 direct drive, 24 V EPOS2).

    The gear ratio is the axis's own (the primary axis is direct drive, N = 1) and is not designed unless
    ``gear_ratio_bounds`` is passed. ``voltage_max`` is the drive's usable voltage (max duty × supply),
    ``current_continuous`` the lower of the drive's and the motor's continuous ratings (as
    :class:`flapopt.stage.plant.AxisPlant`).
    """
    ax = (config or default_config()).axis(axis)
    m, g, d = ax.motor, ax.gear, ax.drive
    values = dict(resistance=m.resistance, inductance=m.inductance, torque_constant=m.torque_constant,
                  back_emf_constant=m.back_emf_constant, rotor_inertia=m.rotor_inertia,
                  viscous_friction=m.viscous_friction, gear_inertia=g.inertia, gear_efficiency=g.efficiency,
                  gear_ratio=g.ratio,
                  voltage_max=d.max_duty * d.supply_voltage, current_max=d.peak_current,
                  current_continuous=min(d.continuous_current, m.nominal_current), name=f"{m.name} + {g.name}",
                  source=f"flapopt.stage.params ({axis} axis): {m.name}, {g.name}, {d.name}")
    values.update(overrides)
    return DCMotor(**values)
