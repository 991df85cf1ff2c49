"""Strain-gauge measurement processing for the two-axis stage (§3.1, §3.1.2, Table 3.1).

* Eq. 3.1: ε = 4V / (BV · GF · AG), quarter bridge, small-strain form, with Table 3.1's
  BV = 5 V, GF = 2.14, AG = 175 (1 V at the amplifier ↔ 2136 με).
* Magnitudes at ω, 2ω: :func:`harmonic_amplitudes` (least-squares fit of cos/sin at the given
  frequencies: no leakage when the record is not a whole number of periods) and
  :func:`fft_magnitude_seed` (Appendix C's FFT, 2|Y|/L on a zero-padded record).
* §3.1.2 baseline: the motor harmonic at 2ω is measured (i) with the primary motor alone at the
  flap frequency and (ii) with both motors, the secondary at the flap frequency and the primary
  at a reduced frequency; their sum is the baseline and "all reported values show the growth of
  the second harmonic peak above this baseline" (:func:`baseline_growth`).
* A plain CSV log (:func:`read_strain_log`): ``#`` comment lines, one header line, comma-separated
  numbers; required columns ``time_s`` and ``voltage_V`` (or ``strain`` already converted);
  any other columns (motor position, current, …) are kept.
"""

from __future__ import annotations

import math
import pathlib

import numpy as np

from flapopt.errors import InputError, check_positive
from flapopt.inputs import read_input_text
from flapopt.outputs import write_text_output

TABLE_3_1 = {"bridge_voltage_V": 5.0, "gauge_factor": 2.14, "amplifier_gain": 175.0}
"""Table 3.1 strain-gauge settings."""
SAMPLING_HZ = 1000.0
"""NI myDAQ sampling rate (§3.1)."""


def strain_from_voltage(voltage, *, bridge_voltage: float = 5.0, gauge_factor: float = 2.14,
                        amplifier_gain: float = 175.0) -> np.ndarray:
    """Eq. 3.1: ε = 4V / (BV·GF·AG) (dimensionless strain) from the amplifier output V (V)."""
    for n, v in (("bridge_voltage", bridge_voltage), ("gauge_factor", gauge_factor),
                 ("amplifier_gain", amplifier_gain)):
        check_positive(n, v, allow_symbolic=False)
    return 4.0 * np.asarray(voltage, float) / (bridge_voltage * gauge_factor * amplifier_gain)


def voltage_from_strain(strain, **settings) -> np.ndarray:
    """Inverse of :func:`strain_from_voltage` (V)."""
    return np.asarray(strain, float) / strain_from_voltage(1.0, **settings)


def harmonic_amplitudes(t, x, freqs_hz) -> np.ndarray:
    """Amplitudes of x at ``freqs_hz`` (k,) by least squares on [1, cos 2πft, sin 2πft, …] (units of x)."""
    t = np.asarray(t, float)
    cols = [np.ones_like(t)]
    for f in freqs_hz:
        cols += [np.cos(2 * math.pi * f * t), np.sin(2 * math.pi * f * t)]
    c, *_ = np.linalg.lstsq(np.stack(cols, 1), np.asarray(x, float), rcond=None)
    return np.hypot(c[1::2], c[2::2])


def fft_magnitude_seed(t, x, freqs_hz, window_hz: float = 0.5) -> np.ndarray:
    """Appendix C: Y = fft(x, NFFT)/L, NFFT = 2^nextpow2(L), |x|(f) = 2|Y|; the largest value
    within ±``window_hz`` of each frequency (units of x)."""
    x = np.asarray(x, float)
    L = len(x)
    fs = 1.0 / (t[1] - t[0])
    nfft = 1 << int(math.ceil(math.log2(L)))
    Y = 2 * np.abs(np.fft.rfft(x, nfft) / L)
    f = np.fft.rfftfreq(nfft, 1.0 / fs)
    return np.array([Y[np.abs(f - f0) <= window_hz].max() for f0 in freqs_hz])


def baseline_growth(measured_2w, primary_alone_2w, secondary_at_flap_2w):
    """§3.1.2: growth of the 2ω peak above the motor-harmonic baseline (same units)."""
    return np.asarray(measured_2w, float) - (np.asarray(primary_alone_2w, float)
                                             + np.asarray(secondary_at_flap_2w, float))


def read_strain_log(path, **settings) -> dict[str, np.ndarray]:
    """Read a plain CSV log (see module docstring); returns columns and ``strain`` (Eq. 3.1).

    Raises
    ------
    InputError
        naming the file and line for a missing header or column, a non-numeric field, a ragged
        row, fewer than 8 samples or non-increasing time.
    """
    p = pathlib.Path(path)
    text = read_input_text("strain log", p)  # a regular UTF-8 file only (flapopt.inputs): no FIFO, no device
    header, rows = None, []
    for i, line in enumerate(text.splitlines(), start=1):
        s = line.strip()
        if not s or s.startswith("#"):
            continue
        fields = [f.strip() for f in s.split(",")]
        if header is None:
            header = fields
            if "time_s" not in header or not ({"voltage_V", "strain"} & set(header)):
                raise InputError(f"{p}:{i}: header must name time_s and voltage_V (or strain), got {fields}")
            continue
        if len(fields) != len(header):
            raise InputError(f"{p}:{i}: {len(fields)} fields, the header has {len(header)}")
        try:
            rows.append([float(f) for f in fields])
        except ValueError as exc:
            raise InputError(f"{p}:{i}: non-numeric field ({exc})") from exc
    if header is None:
        raise InputError(f"{p}: no header line")
    data = np.array(rows, float).reshape(-1, len(header))
    if len(data) < 8:
        raise InputError(f"{p}: need at least 8 samples, got {len(data)}")
    if not np.all(np.isfinite(data)):
        raise InputError(f"{p}: NaN or inf in the data")
    out = {h: data[:, j] for j, h in enumerate(header)}
    if np.any(np.diff(out["time_s"]) <= 0):
        raise InputError(f"{p}: time_s must increase")
    if "strain" not in out:
        out["strain"] = strain_from_voltage(out["voltage_V"], **settings)
    return out


def write_strain_log(path, t, voltage, extra: dict | None = None) -> None:
    """Write a log in the format :func:`read_strain_log` reads."""
    cols = {"time_s": np.asarray(t, float), "voltage_V": np.asarray(voltage, float), **(extra or {})}
    lines = ["# flapopt strain log: amplifier output voltage, Table 3.1 settings", ",".join(cols)]
    arr = np.stack(list(cols.values()), 1)
    lines += [",".join(f"{v:.10g}" for v in row) for row in arr]
    write_text_output("strain log", path, "\n".join(lines) + "\n")  # whole or not at all


def process_log(path, drive_hz: float, *, baseline_logs: tuple | None = None, **settings) -> dict:
    """Magnitudes (με) at ω and 2ω of a log; with ``baseline_logs`` = (primary alone, secondary at
    the flap frequency) the §3.1.2 growth of the 2ω peak above the baseline."""
    check_positive("drive_hz", drive_hz, allow_symbolic=False)
    d = read_strain_log(path, **settings)
    m = 1e6 * harmonic_amplitudes(d["time_s"], d["strain"], [drive_hz, 2 * drive_hz])
    out = {"omega_ue": float(m[0]), "two_omega_ue": float(m[1]), "samples": len(d["time_s"])}
    if baseline_logs is not None:
        b = [1e6 * harmonic_amplitudes(x["time_s"], x["strain"], [2 * drive_hz])[0]
             for x in (read_strain_log(q, **settings) for q in baseline_logs)]
        out["baseline_2omega_ue"] = float(sum(b))
        out["two_omega_growth_ue"] = float(baseline_growth(m[1], b[0], b[1]))
    return out


def synthetic_record(strain_fn, duration: float = 4.0, *, fs: float = SAMPLING_HZ, motor_2w: float = 0.0,
                     drive_hz: float = 5.0, noise: float = 0.0, seed: int = 0):
    """(t, V) of a synthetic amplifier record: strain_fn(t) plus a motor harmonic of amplitude
    ``motor_2w`` (strain) at 2·drive_hz and white noise (strain RMS), converted by Eq. 3.1."""
    t = np.arange(0.0, duration, 1.0 / fs)
    rng = np.random.default_rng(seed)
    e = strain_fn(t) + motor_2w * np.cos(2 * math.pi * 2 * drive_hz * t + 0.3) + noise * rng.standard_normal(t.size)
    return t, voltage_from_strain(e)


def run(fast: bool = False, workdir=None) -> dict:
    """A round trip: predicted-like strain + motor harmonic + noise → voltage → CSV → magnitudes."""
    import tempfile

    d = pathlib.Path(workdir) if workdir else pathlib.Path(tempfile.mkdtemp(prefix="flapopt_h8_"))
    d.mkdir(parents=True, exist_ok=True)
    w, g, motor, prim, sec = 120e-6, 15e-6, 6e-6, 4e-6, 2e-6
    f = 5.0

    def strain(t):
        return w * np.sin(2 * math.pi * f * t) + g * np.cos(2 * math.pi * 2 * f * t)

    logs = []
    for name, fn, m2 in (("run", strain, motor), ("primary_alone", lambda t: 0 * t, prim),
                         ("secondary_at_flap", lambda t: 0 * t, sec)):
        t, v = synthetic_record(fn, 2.0 if fast else 4.0, motor_2w=m2, noise=1e-6)
        p = d / f"{name}.csv"
        write_strain_log(p, t, v)
        logs.append(p)
    out = process_log(logs[0], f, baseline_logs=(logs[1], logs[2]))
    out.update({"true_omega_ue": w * 1e6, "true_two_omega_ue": 1e6 * abs(g + motor * np.exp(0.3j)),
                "volts_per_microstrain": float(voltage_from_strain(1e-6)), "dir": str(d)})
    return out
