"""Evaluate one steady wingbeat of a wing with prescribed kinematics.

:func:`evaluate_wingbeat` returns a :class:`Wingbeat`: time series over one period (the
elastic wing on its periodic steady state, see :mod:`flapopt.analysis.simulate`) and the summary
of the seed's quantities (lift-to-weight, mean forces and moments, RMS and peak power,
compliance ratio Λ, Floquet multipliers).

"Up" is −X of the wing's inertial frame: the roll axis X is normal to the stroke plane,
and with the physical drag sign the seed's kinematics (φ_β = π/2) lift the wing along
−X (``docs/conventions.md``). ``vertical_force = −F_X``.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from flapopt.analysis.simulate import integrate, periodic_steady_state
from flapopt.model import power as pw
from flapopt.model.aero import AeroCoefficients
from flapopt.model.constants import UP_INERTIAL, G
from flapopt.model.kinematics import Kinematics, wingbeat_times
from flapopt.model.wing import Wing
from flapopt.model.wing_model import WingModel


@dataclasses.dataclass
class Wingbeat:
    """One evaluated wingbeat: ``t`` (N,) s, ``series`` of arrays (N, ...), ``summary`` dict."""

    t: np.ndarray
    series: dict
    summary: dict


def evaluate_wingbeat(wing: Wing, kinematics: Kinematics, coefficients: AeroCoefficients | None = None, *,
                      body_mass: float, n_times: int = 1000, added_mass: bool = True,
                      rotational_damping: bool = True, convention: str = "wing",
                      with_rigid_reference: bool = True) -> Wingbeat:
    """Evaluate one wingbeat (see module docstring).

    Parameters
    ----------
    wing : Wing (rigid if ``wing.modes`` is None)
    kinematics : Kinematics
    coefficients : AeroCoefficients
    body_mass : float
        Total insect mass (kg) for lift-to-weight and power per mass (two wings).
    n_times : int
        Samples over the period (endpoint excluded).

    Returns
    -------
    Wingbeat
    """
    model = WingModel(wing, coefficients, convention=convention, added_mass=added_mass,
                      rotational_damping=rotational_damping)
    t = wingbeat_times(kinematics.frequency, n_times)
    kin = kinematics.evaluate(t)
    n = model.n_modes
    floquet = None
    if n > 0:
        per = periodic_steady_state(model, kinematics)
        x = integrate(model, kinematics, per.x0, t)
        q, dq = x[:, :n], x[:, n:]
        floquet = per
    else:
        q = dq = None
    out = model.evaluate(kin["angles"], kin["rates"], kin["accels"], q, dq)
    series = {**kin, **out}
    if n > 0:
        series["q"], series["dq"] = q, dq
    p = out["p_total"]
    weight = body_mass * G
    f_mean = out["force_inertial"].mean(axis=0)
    summary = {
        "lift_to_weight": float(2.0 * (f_mean @ UP_INERTIAL) / weight),
        "mean_force_inertial_N": f_mean.tolist(),
        "mean_moment_inertial_Nm": out["moment_inertial"].mean(axis=0).tolist(),
        "mean_aero_power_W": float(out["p_aero"].mean()),
        "mean_inertial_power_W": float((out["p_rigid"] + out["p_elastic"]).mean()),
        "mean_damping_power_W": float(out["p_damping"].mean()),
        "power_rms_W": pw.rms(p),
        "peak_power_W": pw.peak(p),
        "mean_positive_power_W": pw.mean_positive(-p),
        "peak_power_per_mass_W_per_kg": pw.per_body_mass(pw.peak(p), body_mass),
        "power_rms_per_mass_W_per_kg": pw.per_body_mass(pw.rms(p), body_mass),
    }
    if n > 0:
        summary["floquet_max_abs"] = floquet.floquet_max_abs
        summary["floquet_stable"] = floquet.stable
        summary["natural_frequency_hz"] = wing.modes.natural_frequency_hz.tolist()
    if with_rigid_reference:
        if n > 0:
            rigid = evaluate_wingbeat(wing.rigid(), kinematics, coefficients, body_mass=body_mass,
                                      n_times=n_times, added_mass=added_mass,
                                      rotational_damping=rotational_damping, with_rigid_reference=False)
            summary["power_rms_rigid_W"] = rigid.summary["power_rms_W"]
        else:
            summary["power_rms_rigid_W"] = summary["power_rms_W"]
        summary["compliance_ratio"] = pw.compliance_ratio(summary["power_rms_rigid_W"], summary["power_rms_W"])
    return Wingbeat(t, series, summary)
