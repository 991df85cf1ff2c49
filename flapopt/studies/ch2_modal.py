"""Ch. 2 §2.3–2.4: the modal wing in rotation (forward flight and hover examples).

Data (seed, typed in here; SI inside):

* Table 2.3: ω₁ = 62.5 Hz (spanwise bending), ω₂ = 86.9 Hz (spanwise torsion);
* Table 2.4: a_k in the FE model's units and the normalised a'_k = a_k / 0.7552e-5. The
  responses of Fig. 2.5–2.12 use **a'_k** (as the seed says, "for comparison of modal
  responses"), the strains of Fig. 2.15 use **a_k** (with the Table 2.6 modal strains; the
  products ε_k q_k are dimensionless as long as the FE units are consistent, which the
  magnitude of a_k suggests: √t·m, see ``docs/reproduction.md``);
* Table 2.5: (α₀, β₀, γ₀) = (0.8, 0.5, 0.2) rad forward, (1.0, 0.1, 0.03) rad hover;
* §2.3.2: α = α₀ sin ω_d t, β = β₀ sin ω_d t, γ = γ₀ sin ω_d t, ω_d = 2π·25 rad/s.

The equation of motion is Eq. 2.14 (the library's ``structure.modal_functions(n, "ch2")``,
derived by Lagrange + AD). It is linear in q, so the response to each forcing term of Table 2.1
(``structure.forcing_terms("ch2", ...)``) is integrated separately: one ODE per (mode, term)
with only that term on the right-hand side, all in one CVODES integrator. The time-invariant
variant replaces the stiffness by ω_avg² of Eq. 2.18 (Eq. 2.19).
"""

from __future__ import annotations

import dataclasses
import functools
import math

import casadi as ca
import numpy as np
from scipy import signal

from flapopt.model.kinematics import Kinematics
from flapopt.model.structure import forcing_terms

FLAP_FREQUENCY_HZ = 25.0
"""ω_d = 25 Hz (§2.3.2)."""
TABLE_2_3_HZ = (62.5, 86.9)
"""Table 2.3 paper-wing natural frequencies (Hz)."""
TABLE_2_4_A = np.array([[0.7552e-5, 0.0934e-5], [-0.1728e-5, -0.0033e-5]])
"""Table 2.4 a_k, (I'', J'') components, FE units (consistent with Table 2.6)."""
TABLE_2_4_A_NORMALISED = np.array([[1.0, 0.123], [-0.2289, -0.0044]])
"""Table 2.4 a'_k = a_k / 0.7552e-5."""
TABLE_2_6_STRAIN = np.array([[-256.0, 1577.0, -691.0], [161.0, -96.7, -1710.0]])
"""Table 2.6 modal strains (ε_x, ε_y, τ_xy) per unit q_k at P(x, y), modes 1 and 2."""
FORCING = ("euler", "centrifugal", "coriolis")
"""The Table 2.1 excitation terms."""
FREE = ("free_q", "free_dq")
"""Homogeneous responses with (q, q̇)(0) = (1, 0) and (0, 1) (for initial-condition studies)."""


@dataclasses.dataclass(frozen=True)
class FlightCase:
    """One Table 2.5 regime: amplitudes (rad) of α, β, γ; flap frequency (Hz)."""

    name: str
    roll_amplitude: float
    pitch_amplitude: float
    deviation_amplitude: float
    flap_frequency_hz: float = FLAP_FREQUENCY_HZ

    @property
    def omega_d(self) -> float:
        """ω_d (rad/s)."""
        return 2.0 * math.pi * self.flap_frequency_hz

    def with_deviation(self, gamma0) -> FlightCase:
        """The same regime with γ₀ (rad) replaced (a float or a CasADi symbol)."""
        return dataclasses.replace(self, deviation_amplitude=gamma0)

    def kinematics(self) -> Kinematics:
        """α, β, γ = (α₀, β₀, γ₀) sin ω_d t, no phases (§2.3.2)."""
        return Kinematics.harmonic(roll_amplitude=self.roll_amplitude, pitch_amplitude=self.pitch_amplitude,
                                   pitch_phase=0.0, deviation_amplitude=self.deviation_amplitude,
                                   deviation_phase=0.0, frequency=self.flap_frequency_hz)


FORWARD = FlightCase("forward", 0.8, 0.5, 0.2)
HOVER = FlightCase("hover", 1.0, 0.1, 0.03)
CASES = {"forward": FORWARD, "hover": HOVER}


def modal_vectors(normalised: bool = True) -> tuple[np.ndarray, np.ndarray]:
    """(ω_k (2,) rad/s, a_k (2, 2)) of Tables 2.3–2.4; ``normalised`` selects a'_k."""
    w = 2.0 * math.pi * np.asarray(TABLE_2_3_HZ)
    return w, (TABLE_2_4_A_NORMALISED if normalised else TABLE_2_4_A).copy()


def omega_avg(case: FlightCase, omega_k) -> np.ndarray:
    """ω_avg of Eq. 2.18, √(ω_k² − ½(α₀² + β₀²) ω_d²) (rad/s), for an array of ω_k."""
    w = np.asarray(omega_k, float)
    return np.sqrt(w**2 - 0.5 * (case.roll_amplitude**2 + case.pitch_amplitude**2) * case.omega_d**2)


def omega_avg_exact(case: FlightCase, omega_k, n: int = 4096) -> np.ndarray:
    """√(ω_k² − ⟨α̇² cos² β + β̇²⟩) with the exact time average (rad/s): what Eq. 2.17 intends."""
    kin = case.kinematics().evaluate(np.arange(n) / (n * case.flap_frequency_hz))
    ang, rate = kin["angles"], kin["rates"]
    soft = np.mean(rate[:, 0] ** 2 * np.cos(ang[:, 1]) ** 2 + rate[:, 1] ** 2)
    return np.sqrt(np.asarray(omega_k, float) ** 2 - soft)


@functools.cache
def _forcing_function(a_k: tuple) -> ca.Function:
    th, dth, ddth = (ca.SX.sym(s, 3) for s in ("th", "dth", "ddth"))
    f = forcing_terms("ch2", th, dth, ddth, ca.DM(list(a_k)))
    return ca.Function("forcing", [th, dth, ddth], [f[k] for k in (*FORCING, "softening")])


def excitation(case: FlightCase, t, a_k) -> dict[str, np.ndarray]:
    """Excitation terms of Eq. 2.14 for one mode on times ``t`` (N,) s (Fig. 2.5).

    Returns
    -------
    dict of (N,) arrays: ``euler``, ``centrifugal``, ``coriolis`` (units of a_k / s²) and
    ``softening`` = α̇² cos² β + β̇² (1/s²).
    """
    kin = case.kinematics().evaluate(np.asarray(t, float))
    fn = _forcing_function(tuple(np.asarray(a_k, float))).map(len(kin["angles"]))
    out = fn(kin["angles"].T, kin["rates"].T, kin["accels"].T)
    return {k: np.asarray(v, float).ravel() for k, v in zip((*FORCING, "softening"), out, strict=True)}


def _integrator(case: FlightCase, omega_k, a, terms, *, lti: bool, zeta: float, t_grid, parametric: bool):
    t = ca.SX.sym("t")
    g0 = ca.SX.sym("gamma0") if parametric else None
    kin = (case.with_deviation(g0) if parametric else case).kinematics()
    ang, rate, acc = kin.symbolic(t)
    n, m = len(omega_k), len(terms)
    x = ca.SX.sym("x", 2 * n * m)
    w_avg = omega_avg(case, omega_k) if not parametric or lti else None
    rhs = []
    for k in range(n):
        forces = dict(zip((*FORCING, "softening"), _forcing_function(tuple(a[k]))(ang, rate, acc), strict=True))
        if lti:
            stiff = float(w_avg[k]) ** 2
        else:
            stiff = float(omega_k[k]) ** 2 - forces["softening"]
        for j, term in enumerate(terms):
            i = 2 * (k * m + j)
            f = forces[term] if term in FORCING else 0.0
            rhs += [x[i + 1], -stiff * x[i] - 2.0 * zeta * float(omega_k[k]) * x[i + 1] + f]
    dae = {"t": t, "x": x, "ode": ca.vertcat(*rhs)}
    if parametric:
        dae["p"] = g0
    scale = float(np.max(np.abs(a)))
    opts = {"abstol": 1e-12 * scale, "reltol": 1e-10, "max_num_steps": 10**6}
    return ca.integrator("F", "cvodes", dae, float(t_grid[0]), list(np.asarray(t_grid, float)[1:]), opts)


def _x0(n, terms):
    x0 = np.zeros(2 * n * len(terms))
    for k in range(n):
        for j, term in enumerate(terms):
            i = 2 * (k * len(terms) + j)
            if term == "free_q":
                x0[i] = 1.0
            elif term == "free_dq":
                x0[i + 1] = 1.0
    return x0


def _unpack(xs, n, terms):
    out = []
    for k in range(n):
        d = {}
        for j, term in enumerate(terms):
            i = 2 * (k * len(terms) + j)
            d[term] = xs[:, i]
            d["d" + term] = xs[:, i + 1]
        out.append(d)
    return out


def responses(case: FlightCase, t, *, normalised: bool = True, lti: bool = False, zeta: float = 0.0,
              modes=(0, 1), terms=FORCING) -> list[dict[str, np.ndarray]]:
    """Modal responses to each forcing term from rest (Eq. 2.14, or Eq. 2.19 with ``lti``).

    Parameters
    ----------
    case : FlightCase
    t : (N,) increasing times (s), t[0] is the start (zero initial conditions there)
    normalised : use a'_k (True) or a_k (False) of Table 2.4
    lti : replace the time-varying stiffness by ω_avg² (Eq. 2.18–2.19)
    zeta : modal damping ratio (damping force 2ζω_k q̇)
    modes : indices into Tables 2.3–2.4
    terms : subset of :data:`FORCING` and :data:`FREE`

    Returns
    -------
    list (one per mode) of dicts: ``term`` → q (N,), ``"d" + term`` → q̇ (N,), and ``total`` (the
    sum over the forcing terms present; units of a_k · s²·(1/s²) = units of a_k).
    """
    w, a = modal_vectors(normalised)
    w, a = w[list(modes)], a[list(modes)]
    t = np.asarray(t, float)
    F = _integrator(case, w, a, tuple(terms), lti=lti, zeta=zeta, t_grid=t, parametric=False)
    x0 = _x0(len(w), terms)
    xs = np.vstack([x0[None, :], np.asarray(F(x0=x0)["xf"], float).T])
    out = _unpack(xs, len(w), terms)
    for d in out:
        d["total"] = sum(d[k] for k in terms if k in FORCING)
    return out


def responses_vs_deviation(case: FlightCase, t, gamma0s, *, lti: bool = True, mode: int = 0,
                           normalised: bool = True) -> np.ndarray:
    """Responses to each forcing term for a list of γ₀ (Fig. 2.10), one integrator with γ₀ a parameter.

    Returns
    -------
    array (len(gamma0s), 3, N): q for (euler, centrifugal, coriolis).
    """
    w, a = modal_vectors(normalised)
    w, a = w[[mode]], a[[mode]]
    F = _integrator(case, w, a, FORCING, lti=lti, zeta=0.0, t_grid=t, parametric=True)
    out = []
    x0 = np.zeros(6)
    for g in gamma0s:
        xs = np.vstack([x0[None, :], np.asarray(F(x0=x0, p=float(g))["xf"], float).T])
        out.append(xs[:, 0::2].T)
    return np.array(out)


def shares(parts: np.ndarray) -> np.ndarray:
    """Contribution of each partial response (k, N): ‖q_i‖² / Σ_j ‖q_j‖² (%).

    The seed (§2.4.1) divides "the square sum of each partial response" by "the square sum of
    the total response"; we read the denominator as the sum over the partial responses, so the
    shares add to 100 % (the reading under which "all three … approximately equal" is "about
    33 %", §2.4.2).
    """
    e = np.sum(np.asarray(parts, float) ** 2, axis=-1)
    return 100.0 * e / np.sum(e, axis=-1, keepdims=True)


def psd(t, x, *, remove_mean: bool = True) -> tuple[np.ndarray, np.ndarray]:
    """Periodogram PSD (Fig. 2.6) of a uniformly sampled signal: (f Hz, PSD units²/Hz).

    The offset at ω = 0 is removed first (§2.3.3: "neglected").
    """
    x = np.asarray(x, float)
    fs = 1.0 / (t[1] - t[0])
    f, p = signal.periodogram(x - x.mean() if remove_mean else x, fs=fs, window="hann", scaling="density")
    return f, p


def harmonic_content(t, x, f0: float, n_max: int = 6) -> np.ndarray:
    """Amplitudes of the harmonics 1..n_max of f0 (Hz) by least squares on whole periods, shape (n_max,)."""
    t = np.asarray(t, float)
    cols = [np.ones_like(t)]
    for n in range(1, n_max + 1):
        cols += [np.cos(2 * math.pi * n * f0 * t), np.sin(2 * math.pi * n * f0 * t)]
    c, *_ = np.linalg.lstsq(np.stack(cols, 1), np.asarray(x, float), rcond=None)
    return np.hypot(c[1::2], c[2::2])


def envelope_frequency(t, q) -> float:
    """Frequency (Hz) of the beat envelope: the dominant frequency of |hilbert(q − mean)|."""
    q = np.asarray(q, float) - np.mean(q)
    env = np.abs(signal.hilbert(q))
    n = len(env)
    env = env[n // 10: n - n // 10]
    nfft = 1 << 18
    f, p = signal.periodogram(env - env.mean(), fs=1.0 / (t[1] - t[0]), window="hann", nfft=nfft)
    lo = f > 0.5
    return float(f[lo][np.argmax(p[lo])])


def modulation_depth(q) -> float:
    """(max − min)/(max + min) of the Hilbert envelope of q − mean, edges trimmed (0 = no beat)."""
    q = np.asarray(q, float) - np.mean(q)
    env = np.abs(signal.hilbert(q))
    n = len(env)
    env = env[n // 8: n - n // 8]
    return float((env.max() - env.min()) / (env.max() + env.min()))


def initial_condition_grid(case: FlightCase, t, n: int = 21, mode: int = 0, reading: str = "each") -> dict:
    """Coriolis share over the box of initial conditions of Fig. 2.11 (time-varying Eq. 2.14).

    The box is q_min ≤ q(0) ≤ q_max, q̇_min ≤ q̇(0) ≤ q̇_max of the zero-IC total response. The
    seed does not say which partial response carries the initial condition. ``reading="each"``:
    every partial response is solved with it (extreme initial conditions then make the three
    shares approach 33 % each, as §2.4.2 says); ``reading="coriolis"``: only the Coriolis
    response carries it (the others start from rest). By linearity
    q_i(t; x₀) = q_i(t; 0) + q(0) h₁(t) + q̇(0) h₂(t) with the homogeneous solutions h₁, h₂.

    Returns
    -------
    dict: ``q0`` (n,), ``dq0`` (n,), ``coriolis_share`` (n, n) % (rows q0, columns dq0).
    """
    r = responses(case, t, terms=(*FORCING, *FREE), modes=(mode,))[0]
    q0s = np.linspace(r["total"].min(), r["total"].max(), n)
    dtot = sum(r["d" + k] for k in FORCING)
    dq0s = np.linspace(dtot.min(), dtot.max(), n)
    parts = np.stack([r[k] for k in FORCING])  # (3, N)
    Q0, DQ0 = np.meshgrid(q0s, dq0s, indexing="ij")
    free = Q0[..., None] * r["free_q"] + DQ0[..., None] * r["free_dq"]  # (n, n, N)
    carry = np.ones(3) if reading == "each" else np.array([0.0, 0.0, 1.0])
    allp = parts[None, None, :, :] + carry[None, None, :, None] * free[:, :, None, :]
    s = shares(allp)
    return {"q0": q0s, "dq0": dq0s, "coriolis_share": s[..., 2]}


def strains(case: FlightCase, t) -> np.ndarray:
    """(ε_x, ε_y, τ_xy) at the Table 2.6 point from q₁, q₂ (a_k of Table 2.4, zero IC), (N, 3)."""
    r = responses(case, t, normalised=False)
    q = np.stack([r[0]["total"], r[1]["total"]], axis=1)
    return q @ TABLE_2_6_STRAIN


def run(fast: bool = False) -> dict:
    """All Ch. 2 numerical studies; returns the numbers the report and the figures need."""
    fd = FLAP_FREQUENCY_HZ
    wd = 2 * math.pi * fd
    fs = 5000.0 if fast else 10000.0
    t = np.arange(0.0, 0.5, 1.0 / fs)
    w, _ = modal_vectors()
    res: dict = {"t": t}
    for name, case in CASES.items():
        c = {"omega_avg": omega_avg(case, w), "omega_avg_exact": omega_avg_exact(case, w)}
        # excitation terms over 40 wingbeats for the PSD (Fig. 2.5-2.6)
        tp = np.arange(0.0, 40.0 / fd, 1.0 / (20 * 2 * fd * 6))
        ex = [excitation(case, tp, a) for a in modal_vectors()[1]]
        c["excitation_t"], c["excitation"] = tp, ex
        dom = []
        for k, e in enumerate(ex):
            d = {}
            for term in (*FORCING, "softening"):
                x = (w[k] ** 2 - e[term]) if term == "softening" else e[term]
                h = harmonic_content(tp, x, fd, 6)
                d[term] = {"dominant_harmonic": int(np.argmax(h) + 1), "harmonics": h,
                           "rms": float(np.sqrt(np.mean((x - x.mean()) ** 2)))}
            dom.append(d)
        c["spectra"] = dom
        r = responses(case, t)
        c["responses"] = r
        c["response_shares"] = [shares(np.stack([rk[term] for term in FORCING])) for rk in r]
        tb = np.arange(0.0, 2.0, 1.0 / 2000.0)
        rb = responses(case, tb, terms=("coriolis", "centrifugal"))
        c["beat_frequency_numeric_hz"] = envelope_frequency(tb, rb[0]["coriolis"])
        c["beat_frequency_eq_2_25_hz"] = abs(c["omega_avg"][0] - 2 * wd) / (2 * math.pi)
        c["beat_frequency_mode2_numeric_hz"] = envelope_frequency(tb, rb[1]["centrifugal"])
        c["beat_frequency_mode2_hz"] = abs(c["omega_avg"][1] - 3 * wd) / (2 * math.pi)
        # Fig. 2.10: contribution vs γ0 (LTI Eq. 2.19, zero IC)
        g = np.unique(np.r_[np.linspace(0.0, 0.3, 16 if fast else 31), 0.01, 0.02, 0.03, 0.1, 0.2])
        parts = responses_vs_deviation(case, t, g)
        c["gamma0"], c["gamma0_shares"] = g, shares(parts)
        op = responses_vs_deviation(case, t, [case.deviation_amplitude])
        c["operating_point_shares"] = shares(op)[0]
        # Fig. 2.11: initial conditions
        c["ic"] = initial_condition_grid(case, t, n=11 if fast else 21)
        c["ic_coriolis_reading"] = initial_condition_grid(case, t, n=11 if fast else 21, reading="coriolis")
        res[name] = c
    # Fig. 2.12: damped Coriolis response, forward flight, several seconds
    td = np.arange(0.0, 2.0 if fast else 5.0, 1.0 / 2000.0)
    rd = responses(FORWARD, td, zeta=0.01, modes=(0,), terms=("coriolis",))[0]["coriolis"]
    early = rd[td < 0.5]
    late = rd[td >= td[-1] - 0.5]
    res["damped"] = {"t": td, "q": rd, "depth_first_0_5s": modulation_depth(early),
                     "depth_last_0_5s": modulation_depth(late),
                     "late_harmonics": harmonic_content(td[td >= td[-1] - 0.5], late, fd, 4)}
    # Fig. 2.15: strains at P
    eps = strains(FORWARD, t)
    res["strain"] = {"t": t, "eps": eps, "max_abs": np.max(np.abs(eps), axis=0)}
    return res
