"""Ch. 5 §5.2.2 Example One: a wing rolling in vacuum, α = α₀ sin ωt, β = γ = 0 (Eq. 5.7–5.15).

In τ = ωt, with Φ = ω₁/ω, Eq. 2.14 (= Eq. 5.1 for roll only) becomes (Eq. 5.7)

    q'' + [Φ² − α₀² cos² τ] q = α₀ A_y sin τ.

Three solutions of its periodic steady state:

* time-averaged (Eq. 5.8–5.9): K² = Φ² − α₀²/2, q = α₀ A_y sin τ / (K² − 1);
* perturbation (Eq. 5.10–5.12): q = α₀ A_y [(C₁ + α₀² C₂) sin τ + α₀² C₃ sin 3τ] with
  C₁ = 1/(Φ² − 1), C₂ = C₁²/4, C₃ = C₁/(4(Φ² − 9)); the expansion is in α₀², the residual of
  Eq. 5.7 is O(α₀⁵) (:func:`perturbation_residual_orders` checks it with CasADi AD);
* numeric: :func:`flapopt.analysis.simulate.periodic_steady_state` on the library's Lagrangian model
  (the Table 5.1 wing with a₁ = −0.55 √g·cm ê_y, I_xx = 31.38 g·mm², ``convention="wing"``).

Power (τ-normalised, P̃ = P / ω³, kg·m²): the exact inertial power d(T+V)/dt (Eq. 5.3) of the
Lagrangian model is P̃ = α' [I_xx α'' + A_y q'' + (α' q²)'] (the roll joint torque times α'),
and Eq. 5.13 drops the (α' q²)' part. Eq. 5.14–5.15 print α₀ where α₀² is meant: from Eq. 5.11,
A_y q'' α' = −(α₀²/2) A_y² [(C₁ + α₀²C₂ + 9α₀²C₃) sin 2τ + 9α₀²C₃ sin 4τ] and the 2τ
cancellation is I_xx/A_y² = −[C₁ + α₀²(C₂ + 9C₃)] (:func:`cancellation_phi`).
"""

from __future__ import annotations

import dataclasses
import math

import casadi as ca
import numpy as np
from scipy import optimize

from flapopt.analysis.simulate import integrate, periodic_steady_state
from flapopt.errors import NoPeriodicSolution
from flapopt.model.kinematics import Constant, Harmonic, Kinematics
from flapopt.model.presets import G_MM2, TABLE_5_1_A1, hawkmoth_ch5
from flapopt.model.wing import MassProperties
from flapopt.model.wing_model import WingModel
from flapopt.progress import progress

ALPHA0 = math.radians(10.0)
"""α₀ = 10° (§5.2.2), rad."""
I_XX_TABLE_5_1 = 31.38 * G_MM2
"""Table 5.1 I_xx (kg·m²)."""
A_Y = TABLE_5_1_A1
"""Table 5.1 a₁ = −0.55 √g·cm ê_y (√kg·m)."""
FREQUENCY_HZ = 25.0
N_TAU = 256
"""Samples per period (endpoint excluded: the plain mean is the periodic trapezoid rule)."""


def tau_grid(n: int = N_TAU) -> np.ndarray:
    """τ on [0, 2π), endpoint excluded, (n,)."""
    return 2 * math.pi * np.arange(n) / n


# ------------------------------------------------------------------------------------------
# Approximate solutions
# ------------------------------------------------------------------------------------------
def coefficients(phi, alpha0: float = ALPHA0) -> dict:
    """C₁, C₂, C₃ of Eq. 5.12 and the time-averaged amplitude 1/(K² − 1) (Eq. 5.8–5.9)."""
    phi = np.asarray(phi, float)
    C1 = 1.0 / (phi**2 - 1.0)
    return {"C1": C1, "C2": C1 / 4 * (1.0 / (phi**2 - 1.0)), "C3": C1 / 4 * (1.0 / (phi**2 - 9.0)),
            "avg": 1.0 / (phi**2 - alpha0**2 / 2 - 1.0)}


def q_time_averaged(tau, phi: float, alpha0: float = ALPHA0, A: float = A_Y) -> np.ndarray:
    """Eq. 5.9: (q, q', q'') on τ (3, N), √kg·m."""
    c = coefficients(phi, alpha0)["avg"] * alpha0 * A
    s = np.sin(tau)
    return np.stack([c * s, c * np.cos(tau), -c * s])


def q_perturbation(tau, phi: float, alpha0: float = ALPHA0, A: float = A_Y) -> np.ndarray:
    """Eq. 5.11–5.12: (q, q', q'') on τ (3, N), √kg·m."""
    c = coefficients(phi, alpha0)
    s1 = alpha0 * A * (c["C1"] + alpha0**2 * c["C2"])
    s3 = alpha0 * A * alpha0**2 * c["C3"]
    return np.stack([s1 * np.sin(tau) + s3 * np.sin(3 * tau), s1 * np.cos(tau) + 3 * s3 * np.cos(3 * tau),
                     -s1 * np.sin(tau) - 9 * s3 * np.sin(3 * tau)])


def perturbation_residual_orders(phis=(0.23, 0.7, 1.6, 2.5, 4.0), taus=(0.3, 1.1, 2.0, 4.4),
                                 max_order: int = 6) -> np.ndarray:
    """Taylor coefficients in α₀ at α₀ = 0 of the residual of Eq. 5.7 with q = q_pert / A_y.

    The residual R(τ; Φ, α₀) = q'' + (Φ² − α₀² cos²τ) q − α₀ sin τ is built as a CasADi
    expression of the symbols τ, Φ, α₀ (τ-derivatives by AD) and differentiated k times in
    α₀ by AD, exactly (no finite differences): the k-th coefficient R_k = (1/k!) ∂ᵏR/∂α₀ᵏ|₀.

    Returns
    -------
    array (max_order + 1, len(phis) · len(taus)): |R_k| at the sample points; R₀…R₄ must vanish
    (round-off), R₅ must not: the solution is exact to the stated order and no further.
    """
    tau, phi, al = ca.SX.sym("tau"), ca.SX.sym("phi"), ca.SX.sym("alpha0")
    C1 = 1 / (phi**2 - 1)
    C2, C3 = C1 / 4 / (phi**2 - 1), C1 / 4 / (phi**2 - 9)
    q = al * ((C1 + al**2 * C2) * ca.sin(tau) + al**2 * C3 * ca.sin(3 * tau))
    dq = ca.jacobian(q, tau)
    ddq = ca.jacobian(dq, tau)
    R = ddq + (phi**2 - al**2 * ca.cos(tau) ** 2) * q - al * ca.sin(tau)
    coeffs, d = [], R
    for k in range(max_order + 1):
        coeffs.append(ca.substitute(d, al, 0) / math.factorial(k))
        d = ca.jacobian(d, al)
    f = ca.Function("Rk", [tau, phi], [ca.vertcat(*coeffs)])
    pts = [(t, p) for p in phis for t in taus]
    return np.abs(np.hstack([np.asarray(f(t, p), float) for t, p in pts]))


# ------------------------------------------------------------------------------------------
# Numeric periodic solution (library model)
# ------------------------------------------------------------------------------------------
def wing(I_xx: float = I_XX_TABLE_5_1):
    """Table 5.1 wing, one mode a₁ = −0.55 √g·cm ê_y, with I_xx of Table 5.1 (kg·m²)."""
    w = hawkmoth_ch5(natural_frequency_hz=84.6, damping_ratio=0.0).wing
    m = w.mass
    return dataclasses.replace(w, mass=MassProperties(m.mass, I_xx, m.I_yy, m.I_xy))


def roll_kinematics(alpha0: float = ALPHA0, frequency_hz: float = FREQUENCY_HZ) -> Kinematics:
    """α = α₀ sin ωt, β = γ = 0."""
    return Kinematics(Harmonic(alpha0, 0.0, frequency_hz), Constant(0.0), Constant(0.0), frequency_hz)


class NumericSolver:
    """Periodic steady state of Eq. 5.7 via the library's Lagrangian model (SI inside).

    ``damping``: ``None`` (Eq. 5.7, undamped), ``"natural"`` (2ζω₁ q̇, the library's modal
    damping, = 2ζΦ q' in τ) or ``"drive"`` (2ζω q̇ = 2ζ q', damping referred to the drive
    frequency); ``zeta`` its ratio.
    """

    def __init__(self, alpha0: float = ALPHA0, *, I_xx: float = I_XX_TABLE_5_1, damping: str | None = None,
                 zeta: float = 0.01, n_tau: int = N_TAU):
        self.alpha0, self.damping, self.zeta = alpha0, damping, zeta
        self.model = WingModel(wing(I_xx), convention="wing")
        self.kin = roll_kinematics(alpha0)
        self.omega = 2 * math.pi * FREQUENCY_HZ
        self.t = tau_grid(n_tau) / self.omega
        k = self.kin.evaluate(self.t)
        self._kin = k

    def zeta_modal(self, phi: float) -> float:
        if self.damping is None:
            return 0.0
        if self.damping == "natural":
            return self.zeta
        return self.zeta / phi if phi > 0 else 0.0

    def solve(self, phi: float) -> dict:
        """q(τ), q', q'' and the powers (τ-normalised, P/ω³) at Φ; NaN at a parametric resonance."""
        wn, z = [phi * self.omega], [self.zeta_modal(phi)]
        try:
            per = periodic_steady_state(self.model, self.kin, omega_n=wn, zeta=z)
        except NoPeriodicSolution:
            return {"phi": phi, "ok": False}
        x = integrate(self.model, self.kin, per.x0, self.t, omega_n=wn, zeta=z)
        k = self._kin
        o = self.model.evaluate(k["angles"], k["rates"], k["accels"], x[:, :1], x[:, 1:], wn, z)
        w = self.omega
        return {"phi": phi, "ok": True, "q": x[:, 0], "dq_tau": x[:, 1] / w, "ddq_tau": np.ravel(o["ddq"]) / w**2,
                "p_rigid": o["p_rigid"] / w**3, "p_elastic": o["p_elastic"] / w**3,
                "p_damping": o["p_damping"] / w**3, "floquet_max_abs": per.floquet_max_abs}


# ------------------------------------------------------------------------------------------
# Power
# ------------------------------------------------------------------------------------------
def powers(tau, qs, alpha0: float = ALPHA0, I_xx: float = I_XX_TABLE_5_1, A: float = A_Y) -> dict:
    """τ-normalised inertial powers (kg·m²) from (q, q', q'') (3, N).

    ``rigid`` = I_xx α' α''; ``elastic_truncated`` = A_y q'' α' (Eq. 5.13);
    ``elastic_exact`` = A_y q'' α' + α' (α' q²)' (d(T_el + V)/dτ of the Lagrangian model).
    """
    q, dq, ddq = qs
    da, dda = alpha0 * np.cos(tau), -alpha0 * np.sin(tau)
    rig = I_xx * da * dda
    el_tr = A * ddq * da
    el_ex = el_tr + da * (dda * q**2 + 2 * da * q * dq)
    return {"rigid": rig, "elastic_truncated": el_tr, "elastic_exact": el_ex}


def rms(x) -> float:
    return float(np.sqrt(np.mean(np.asarray(x, float) ** 2)))


def sweep(phis, *, alpha0: float = ALPHA0, damping: str | None = None, zeta: float = 0.01,
          include_damping_power: bool = True) -> dict:
    """P_RMS (τ-normalised) and Λ vs Φ for the three methods and both power definitions.

    Returns
    -------
    dict of arrays (len(phis),): ``rms_rigid``; ``rms[method][power]`` and ``lam[method][power]``
    for method ∈ {avg, pert, numeric}, power ∈ {exact, truncated}.
    """
    tau = tau_grid()
    solver = NumericSolver(alpha0, damping=damping, zeta=zeta)
    out = {"phi": np.asarray(phis, float), "rms": {}, "floquet": []}
    rig = powers(tau, q_time_averaged(tau, 0.5, alpha0), alpha0)["rigid"]
    out["rms_rigid"] = rms(rig)
    for m in ("avg", "pert", "numeric"):
        out["rms"][m] = {"exact": [], "truncated": []}
    for phi in progress(phis, "ch5 Example One: Φ sweep", unit="point"):
        for m, fn in (("avg", q_time_averaged), ("pert", q_perturbation)):
            with np.errstate(divide="ignore", invalid="ignore"):
                p = powers(tau, fn(tau, phi, alpha0), alpha0)
            for kind in ("exact", "truncated"):
                out["rms"][m][kind].append(rms(p["rigid"] + p["elastic_" + kind]))
        s = solver.solve(phi)
        if s["ok"]:
            p = powers(tau, (s["q"], s["dq_tau"], s["ddq_tau"]), alpha0)
            damp = s["p_damping"] if include_damping_power else 0.0
            out["rms"]["numeric"]["exact"].append(rms(s["p_rigid"] + s["p_elastic"] + damp))
            out["rms"]["numeric"]["truncated"].append(rms(p["rigid"] + p["elastic_truncated"] + damp))
            out["floquet"].append(s["floquet_max_abs"])
        else:
            out["rms"]["numeric"]["exact"].append(np.nan)
            out["rms"]["numeric"]["truncated"].append(np.nan)
            out["floquet"].append(np.nan)
    out["lam"] = {}
    for m in out["rms"]:
        for kind in out["rms"][m]:
            out["rms"][m][kind] = np.asarray(out["rms"][m][kind])
        out["lam"][m] = {k: out["rms_rigid"] / v for k, v in out["rms"][m].items()}
    out["floquet"] = np.asarray(out["floquet"])
    return out


def minima(phis, values, *, refine=None) -> list[float]:
    """Interior local minima of ``values`` on ``phis`` (NaN-safe), refined by ``refine(phi)`` if given."""
    v = np.asarray(values, float)
    out = []
    for i in range(1, len(v) - 1):
        if np.all(np.isfinite(v[i - 1:i + 2])) and v[i] <= v[i - 1] and v[i] < v[i + 1]:
            if refine is None:
                out.append(float(phis[i]))
            else:
                r = optimize.minimize_scalar(refine, bounds=(phis[i - 1], phis[i + 1]), method="bounded",
                                             options={"xatol": 1e-6})
                out.append(float(r.x))
    return out


def rms_function(method: str, power: str = "exact", *, alpha0: float = ALPHA0, damping: str | None = None,
                 zeta: float = 0.01, include_damping_power: bool = True):
    """Φ → P_RMS (τ-normalised) for one method and power definition (for refining minima)."""
    tau = tau_grid()
    solver = NumericSolver(alpha0, damping=damping, zeta=zeta) if method == "numeric" else None

    def f(phi):
        if method == "numeric":
            s = solver.solve(float(phi))
            if not s["ok"]:
                return np.inf
            p = powers(tau, (s["q"], s["dq_tau"], s["ddq_tau"]), alpha0)
            d = s["p_damping"] if include_damping_power else 0.0
            tot = s["p_rigid"] + s["p_elastic"] + d if power == "exact" else p["rigid"] + p["elastic_truncated"] + d
            return rms(tot)
        fn = q_time_averaged if method == "avg" else q_perturbation
        p = powers(tau, fn(tau, float(phi), alpha0), alpha0)
        return rms(p["rigid"] + p["elastic_" + power])

    return f


def cancellation_phi(reading: str = "alpha0_squared", alpha0: float = ALPHA0, I_xx: float = I_XX_TABLE_5_1,
                     A: float = A_Y) -> float:
    """Φ < 1 where the 2τ terms of Eq. 5.14 cancel (Eq. 5.15).

    ``reading="alpha0_squared"``: I_xx/A_y² = −[C₁ + α₀²(C₂ + 9C₃)] (what Eq. 5.11 gives);
    ``"as_printed"``: −[C₁ + α₀(C₂ + 9C₃)]; ``"leading"``: −C₁.
    """
    e = {"alpha0_squared": alpha0**2, "as_printed": alpha0, "leading": 0.0}[reading]

    def g(phi):
        c = coefficients(phi, alpha0)
        return I_xx / A**2 + c["C1"] + e * (c["C2"] + 9 * c["C3"])

    grid = np.linspace(1e-4, 0.999, 2000)
    v = np.array([g(p) for p in grid])
    i = int(np.flatnonzero(np.sign(v[:-1]) != np.sign(v[1:]))[0])  # the first sign change from Φ = 0
    return float(optimize.brentq(g, grid[i], grid[i + 1]))


def harmonic(tau, x, n: int) -> complex:
    """Complex amplitude of the n-th harmonic, x ≈ Re(c e^{inτ}) summed, i.e. c = 2 mean(x e^{-inτ})."""
    return complex(2 * np.mean(np.asarray(x) * np.exp(-1j * n * np.asarray(tau))))


def components_at(phi: float, alpha0: float = ALPHA0) -> dict:
    """Fig. 5.3: P_rigid, P_elastic, P_total (τ-normalised, numeric exact power) at Φ and their
    2τ/4τ harmonics; the phase difference between rigid and elastic 2τ components (rad)."""
    tau = tau_grid()
    s = NumericSolver(alpha0).solve(phi)
    tot = s["p_rigid"] + s["p_elastic"]
    hr, he = harmonic(tau, s["p_rigid"], 2), harmonic(tau, s["p_elastic"], 2)
    return {"tau": tau, "rigid": s["p_rigid"], "elastic": s["p_elastic"], "total": tot,
            "rigid_2": abs(hr), "elastic_2": abs(he), "elastic_4": abs(harmonic(tau, s["p_elastic"], 4)),
            "total_2": abs(harmonic(tau, tot, 2)), "phase_difference_2": float(abs(np.angle(he / hr))),
            "rms_ratio_total_to_rigid": rms(tot) / rms(s["p_rigid"])}


def convergence(phi: float, alphas_deg=(2.0, 4.0, 8.0, 16.0)) -> dict:
    """max|q_method − q_numeric| vs α₀ at fixed Φ and the fitted orders (log-log slope).

    Expected: perturbation O(α₀⁵) (the next term of the α₀²-expansion), time-averaged O(α₀³).
    """
    tau = tau_grid()
    err = {"pert": [], "avg": []}
    for ad in alphas_deg:
        a0 = math.radians(ad)
        qn = NumericSolver(a0).solve(phi)["q"]
        err["pert"].append(float(np.max(np.abs(q_perturbation(tau, phi, a0)[0] - qn))))
        err["avg"].append(float(np.max(np.abs(q_time_averaged(tau, phi, a0)[0] - qn))))
    la = np.log(np.radians(alphas_deg))
    return {"alpha0_deg": list(alphas_deg), "error": err,
            "order": {k: float(np.polyfit(la, np.log(v), 1)[0]) for k, v in err.items()}}


def run(fast: bool = False) -> dict:
    """Everything Example One reports (Fig. 5.2–5.3) plus the readings and variants."""
    phis = np.linspace(0.0, 5.0, 51 if fast else 501)
    base = sweep(phis)
    res = {"sweep": base}
    refined = {}
    for m in ("avg", "pert", "numeric"):
        for kind in ("exact", "truncated"):
            f = rms_function(m, kind)
            mins = minima(phis, base["rms"][m][kind], refine=f)
            refined[(m, kind)] = sorted(mins, key=f)
    res["minima"] = {f"{m}/{k}": v for (m, k), v in refined.items()}
    variants = {}
    specs = {"undamped": {}, "zeta_natural": {"damping": "natural"}, "zeta_drive": {"damping": "drive"},
             "zeta_natural_no_damping_power": {"damping": "natural", "include_damping_power": False}}
    lo_grid = np.linspace(0.05, 0.6, 12)
    hi_grid = np.linspace(2.9, 3.05, 16)
    for name, kw in progress(specs.items(), "ch5 Example One: damping variants", total=len(specs), unit="variant"):
        f = rms_function("numeric", "exact", **kw)
        vals_lo = [f(p) for p in lo_grid]
        i = int(np.nanargmin(vals_lo))
        g = optimize.minimize_scalar(f, bounds=(lo_grid[max(i - 1, 0)], lo_grid[min(i + 1, 11)]), method="bounded",
                                     options={"xatol": 1e-6}).x
        vals_hi = [f(p) for p in hi_grid]
        j = int(np.nanargmin(vals_hi))
        h = optimize.minimize_scalar(f, bounds=(hi_grid[max(j - 1, 0)], hi_grid[min(j + 1, 15)]), method="bounded",
                                     options={"xatol": 1e-6}).x
        variants[name] = {"global": float(g), "local": float(h), "lam_global": base["rms_rigid"] / f(g)}
    res["variants"] = variants
    res["cancellation"] = {r: cancellation_phi(r) for r in ("alpha0_squared", "as_printed", "leading")}
    g = res["minima"]["numeric/exact"][0] if res["minima"]["numeric/exact"] else 0.23
    res["components"] = components_at(g)
    res["minima_used"] = g
    res["orders"] = perturbation_residual_orders()
    res["convergence"] = {phi: convergence(phi, (4.0, 8.0, 16.0)) for phi in (0.23, 0.6)}
    return res
