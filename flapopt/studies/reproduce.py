"""The reproduction registry behind ``flapopt reproduce``: one row per seed claim.

Every study is a function ``study(ctx) -> list[Row]`` registered in :data:`STUDIES`; it may write
figures into ``ctx.out``. :func:`run_studies` runs a selection (with a progress bar), catches a
failing or unavailable study (the row says so, the others still run) and :func:`write_report`
writes ``REPRODUCTION.md`` (one table) and ``reproduction.json``.

A row (:class:`flapopt.studies.verdicts.Row`) carries the seed's value (a number, or the claim in
words), flapopt's value, the difference (flapopt − seed, absolute and relative, for numbers) and
the check that decides its verdict: a tolerance for a seed number, a computed predicate with its
threshold for a qualitative claim, none (``info``) when the seed gives nothing to compare. No
verdict is typed in; the expected ones are the table in ``docs/reproduction.md``.
"""

from __future__ import annotations

import dataclasses
import json
import math
import os
import pathlib
import time
from collections.abc import Callable

import numpy as np

from flapopt.studies.verdicts import (
    Claim,
    Row,
    Tol,
    above,
    all_of,
    below,
    between,
    cell,
    fmt,
    ordered,
    plain,
    quantity_label,
)

__all__ = ["STUDIES", "Context", "Row", "StudyResult", "run_studies", "table", "write_report"]


@dataclasses.dataclass
class Context:
    """``fast``: CI variants (coarser grids); ``out``: output directory; ``figures``: write figures."""

    fast: bool
    out: pathlib.Path
    figures: bool = True


def _dump(path: pathlib.Path, obj) -> None:
    """Write study data as JSON (arrays as lists)."""
    def conv(o):
        if isinstance(o, dict):
            return {str(k): conv(v) for k, v in o.items()}
        if isinstance(o, list | tuple):
            return [conv(v) for v in o]
        if isinstance(o, np.ndarray):
            return o.tolist()
        return plain(o)

    path.write_text(json.dumps(conv(obj), default=float))


def _pct(x) -> str:
    return f"{float(x):.1f} %"


# Tolerances used by several rows, each with the reason for its size.
PHI_GRID = Tol(abs=0.01, why="one step of the seed's Φ grid (0 ≤ Φ ≤ 5 in 500 increments, §5.2.2)")
TABLE_5_2 = Tol(rel=0.02, why="fmincon optimum that §5.2.3 says is not fully converged, printed to 3 digits; "
                              "flapopt's mass properties differ from Table 5.1 by ≤ 1 % (conventions.md)")
FE_FREQUENCY = Tol(rel=0.02, why="two plate FE models of one wing agree to ≲ 1 % (mesh, element); 3 digits printed")
ROUND_OFF = Tol(abs=1e-12, why="an identity: only round-off may remain")


# ----------------------------------------------------------------------------------------------
# Ch. 2
# ----------------------------------------------------------------------------------------------
MINOR_CHANGE = 15.0
"""Percentage points: a share that moves by less is "only a minor change" (Fig. 2.10)."""


def study_ch2(ctx: Context) -> list[Row]:
    """Ch. 2 §2.3–2.4 (Fig. 2.5–2.8, 2.10–2.12, 2.15) via :mod:`flapopt.studies.ch2_modal`."""
    from flapopt.studies import ch2_modal as m

    r = m.run(ctx.fast)
    if ctx.figures:
        from flapopt.plotting.studies import ch2_figures

        ch2_figures(r, ctx.out, forcing=m.FORCING, omega_1=float(m.modal_vectors()[0][0]), psd=m.psd)
    S = "ch2"
    fw, hv = r["forward"], r["hover"]
    sp = fw["spectra"][0]
    rms = {k: sp[k]["rms"] for k in m.FORCING}
    dom = tuple(sp[k]["dominant_harmonic"] for k in ("softening", "coriolis", "euler"))
    rows = [
        Row(S, "Fig. 2.5 excitation magnitudes, mode 1, forward (RMS, a′·1/s²)", "Euler > Coriolis > centrifugal",
            f"Euler {rms['euler']:.0f}, Coriolis {rms['coriolis']:.0f}, centrifugal {rms['centrifugal']:.0f}",
            ordered({f"RMS {k}": rms[k] for k in ("euler", "coriolis", "centrifugal")})),
        Row(S, "Fig. 2.6 dominant harmonic of stiffness / Coriolis / Euler (× ω_d)", "2 / 2 / 1",
            " / ".join(str(d) for d in dom), Claim(dom == (2, 2, 1), "largest harmonic lines are 2, 2, 1 × ω_d")),
    ]
    h = sp["centrifugal"]["harmonics"]
    rows.append(Row(S, "Fig. 2.6 centrifugal: 3ω_d line / ω_d line", "3ω_d predominant, ω_d lesser",
                    float(h[2] / h[0]), above(h[2] / h[0], 1.0, "3ω_d line / ω_d line"),
                    "3ω_d is the larger line, but barely: the leading term −A_I α̇² sinβ cosβ ∝ cos²ωt sin ωt "
                    "= (sin ωt + sin 3ωt)/4 puts equal weight on both"))
    for k in range(2):
        s = fw["response_shares"][k]
        txt = f"Euler {_pct(s[0])}, centrifugal {_pct(s[1])}, Coriolis {_pct(s[2])}"
        if k == 0:
            rows.append(Row(S, "Fig. 2.7 response shares, mode 1, forward (0–0.5 s)",
                            "Coriolis largest, Euler second, centrifugal minor", txt,
                            ordered({"Coriolis share": s[2], "Euler share": s[0], "centrifugal share": s[1]})))
        else:
            rows.append(Row(S, "Fig. 2.8 response shares, mode 2, forward (0–0.5 s)",
                            "centrifugal significant; Euler, Coriolis comparatively low", txt,
                            Claim(bool(s[1] > max(s[0], s[2])), "centrifugal share > Euler and Coriolis shares"),
                            "with a′₂ = (−0.2289, −0.0044) the Euler term −A_I β̈ (at ω_d) is as large as the "
                            "near-resonant centrifugal one; the three shares come out comparable"))
    beat = Tol(rel=0.02, why="Eq. 2.18 sets cos²β ≈ 1, which moves ω_avg by 0.1 Hz (1 % of the beat); the "
                             "envelope comes from a 1.6 s record")
    rows += [
        Row(S, "beat frequency, mode 1 Coriolis, forward (seed: |ω_avg − 2ω_d|/2π of Eq. 2.18, 2.25)",
            float(fw["beat_frequency_eq_2_25_hz"]), float(fw["beat_frequency_numeric_hz"]), beat,
            "the seed prints no number: its Eq. 2.25 evaluated; flapopt: envelope frequency of the numerical "
            "Eq. 2.14 response", "Hz"),
        Row(S, "beat frequency, mode 2 centrifugal, forward (seed: |ω_avg,2 − 3ω_d|/2π)",
            float(fw["beat_frequency_mode2_hz"]), float(fw["beat_frequency_mode2_numeric_hz"]), beat, "", "Hz"),
        Row(S, "ω_avg mode 1, forward / hover (Eq. 2.18, Hz)", "—",
            f"{fw['omega_avg'][0] / 2 / math.pi:.3f} / {hv['omega_avg'][0] / 2 / math.pi:.3f} (exact average "
            f"{fw['omega_avg_exact'][0] / 2 / math.pi:.3f} / {hv['omega_avg_exact'][0] / 2 / math.pi:.3f})",
            None, "Eq. 2.18 sets cos²β ≈ 1 in the average"),
        Row(S, "Fig. 2.10 Coriolis share at the Table 2.5 point, forward / hover", "substantially larger than others",
            f"{_pct(fw['operating_point_shares'][2])} / {_pct(hv['operating_point_shares'][2])}",
            above(min(fw["operating_point_shares"][2], hv["operating_point_shares"][2]), 50.0,
                  "smaller of the two shares (%)", "'substantially larger': more than the other two terms together")),
    ]
    g, sh = fw["gamma0"], fw["gamma0_shares"][:, 2]
    i1, i3 = int(np.argmin(abs(g - 0.1))), int(np.argmin(abs(g - 0.3)))
    rows.append(Row(S, "Fig. 2.10 forward: Coriolis share at γ₀ = 0.1 / 0.3", "only a minor change",
                    f"{_pct(sh[i1])} / {_pct(sh[i3])}",
                    below(abs(sh[i3] - sh[i1]), MINOR_CHANGE, "change from γ₀ = 0.1 to 0.3 (points)",
                          "'only a minor change' on a 0–100 % scale"),
                    "the Coriolis response is ∝ γ₀ while the Euler one is dominated by its γ₀-free part Ω̇·b, "
                    "so the Coriolis share keeps growing with γ₀"))
    g, sh = hv["gamma0"], hv["gamma0_shares"][:, 2]
    j = [int(np.argmin(abs(g - x))) for x in (0.02, 0.03, 0.3)]
    slope_lo = (sh[j[1]] - sh[j[0]]) / (g[j[1]] - g[j[0]])
    slope_hi = (sh[j[2]] - sh[j[1]]) / (g[j[2]] - g[j[1]])
    rows.append(Row(S, "Fig. 2.10 hover: Coriolis share at γ₀ = 0.02 / 0.03 / 0.3",
                    "rapid decay below 0.03, minor change above", " / ".join(_pct(sh[i]) for i in j),
                    all_of(above(slope_lo / slope_hi, 5.0, "slope on 0.02–0.03 / slope on 0.03–0.3"),
                           below(abs(sh[j[2]] - sh[j[1]]), MINOR_CHANGE, "change from 0.03 to 0.3 (points)"),
                           why="'rapid' = five times steeper; 'minor' on a 0–100 % scale")))
    for name, c in (("forward", fw), ("hover", hv)):
        readings = {"IC in every term": c["ic"]["coriolis_share"],
                    "IC in the Coriolis term only": c["ic_coriolis_reading"]["coriolis_share"]}
        txt = "; ".join(f"{k}: {_pct(a.min())} / {_pct(100 * np.mean(a > 60))}" for k, a in readings.items())
        lo, hi, most = 28.0, 38.0, 50.0
        ok = [bool(lo < a.min() < hi and 100 * np.mean(a > 60) > most) for a in readings.values()]
        rows.append(Row(S, f"Fig. 2.11 {name}: min Coriolis share over the IC box / share of the box above 60 %",
                        "≈ 33 % / most", txt,
                        Claim(any(ok), f"in either IC reading: {lo:g} < min share < {hi:g} % and more than "
                                       f"{most:g} % of the box above 60 %",
                              "'≈ 33 %' = within 5 points; 'most' = more than half"),
                        "the seed does not say which partial response carries the initial condition; "
                        "neither reading gives both numbers (docs/reproduction.md)"))
    d = r["damped"]
    rows.append(Row(S, "Fig. 2.12 beat modulation depth, first / last 0.5 s (ζ = 0.01)", "beat fades over seconds",
                    f"{d['depth_first_0_5s']:.2f} / {d['depth_last_0_5s']:.3f} "
                    f"(late response at 2ω_d: {d['late_harmonics'][1] / d['late_harmonics'].sum():.0%} of the lines)",
                    below(d["depth_last_0_5s"] / d["depth_first_0_5s"], 0.2, "last / first depth",
                          "'fades': at least 80 % of the modulation gone")))
    mx = r["strain"]["max_abs"] * 1e6
    rows.append(Row(S, "Fig. 2.15 largest strain at P (max |ε_x|, |ε_y|, |τ_xy|, με)", "τ_xy largest; ε_x, ε_y small",
                    f"{mx[0]:.0f}, {mx[1]:.0f}, {mx[2]:.0f}",
                    Claim(bool(mx[2] > max(mx[0], mx[1])), "max |τ_xy| > max |ε_x| and max |ε_y|"),
                    "with Table 2.6 (ε_y,1 = 1577, τ_xy,1 = −691) τ_xy can dominate only if |q₂| ≳ |q₁|; "
                    "Tables 2.3–2.4 give |q₂|/|q₁| ≈ 0.07, so ε_y of mode 1 dominates"))
    return rows


def study_ch2_analytic(ctx: Context) -> list[Row]:
    """Eq. 2.17–2.21 and Appendix B vs numerical integration (Fig. 2.9)."""
    from flapopt.studies import ch2_analytic as an
    from flapopt.studies.ch2_modal import FORCING, FORWARD, modal_vectors

    r = an.run(ctx.fast)
    if ctx.figures:
        from flapopt.plotting.studies import ch2_analytic_figure

        ch2_analytic_figure(r, ctx.out)
    S = "ch2_analytic"
    fw = r["forward"]
    rows = [
        Row(S, "Fig. 2.9 numeric/analytic peak ratio, mode 1 forward (global / median per wingbeat)",
            "numeric slightly larger at the peaks", f"{fw['peak_ratio']:.3f} / {fw['peak_ratio_local']:.3f}",
            between(fw["peak_ratio_local"], 1.0, 1.15, "median ratio", "'slightly larger': by less than 15 %")),
        Row(S, "Fig. 2.9 NRMSE analytic vs numeric, 0–0.5 s, forward / hover", "agree reasonably well",
            f"{fw['nrmse']:.3f} / {r['hover']['nrmse']:.3f}",
            below(max(fw["nrmse"], r["hover"]["nrmse"]), 0.25, "larger NRMSE",
                  "'reasonably well': the error is under a quarter of the RMS"),
            "the error grows with time as the averaged frequency drifts in phase"),
        Row(S, "Fig. 2.9 error sources: stiffness averaging / Bessel truncation (NRMSE)",
            "both (cos β, sin β approximations and ω_avg)",
            f"{fw['nrmse_lti_vs_numeric']:.3f} / {fw['nrmse_vs_lti']:.3f}",
            all_of(above(fw["nrmse_lti_vs_numeric"], 0.01, "NRMSE of the averaging"),
                   above(fw["nrmse_vs_lti"], 0.01, "NRMSE of the truncation"),
                   why="'both' contribute: each alone ≥ 1 % of the RMS"),
            "Eq. 2.19 integrated with the exact forcing separates the two"),
        Row(S, "Appendix B vs numeric as amplitudes → 0 (NRMSE at scale s)", "—",
            ", ".join(f"s={x['scale']:g}: {x['nrmse']:.4f}" for x in r["scaling"]), None,
            "the approximations are consistent: the error vanishes with the amplitudes"),
    ]
    # every closed form solves its own forcing; Σ T_n equals the Bessel-approximated forcing
    t = np.linspace(0.0, 0.1, 4001)
    w, a = modal_vectors()
    b = an.appendix_b(FORWARD, t, a[0], w[0])
    bf = an.bessel_forcing(FORWARD, t, a[0])
    err = max(float(np.max(np.abs(sum(x[2] for x in b[k]) - bf[k])) / np.max(np.abs(bf[k]))) for k in FORCING)
    rows.append(Row(S, "Appendix B: Σ T_n = Bessel-approximated forcing (max rel. error, 14 terms)", 0.0, err,
                    ROUND_OFF, "with B.62's factor as derived (next row)"))
    # B.62: the factor of C₂(1 − cos 2ωt) that the Euler forcing needs, fitted from the forcing itself
    e = b["euler"]
    rest = bf["euler"] - sum(x[2] for i, x in enumerate(e) if i != 1)
    basis = e[1][1] * (1 - np.cos(2 * FORWARD.omega_d * t))
    factor = float(basis @ rest / (basis @ basis))
    printed = an.EULER_T2_AS_PRINTED * basis
    wrong = float(np.max(np.abs(printed - e[1][2])) / np.max(np.abs(e[1][2])))
    rows.append(Row(S, "B.62 Euler T₂ = k·C₂[1 − cos 2ωt]: k (flapopt: fitted to the Bessel forcing)",
                    an.EULER_T2_AS_PRINTED, factor,
                    Tol(abs=1e-9, why="a rational factor of a closed form: equal up to round-off"),
                    f"seed misprint (docs/conventions.md): −γA_I α̈ cos β = ½C₂(1 − cos 2ωt) and B.63's q₂ solves "
                    f"the ½ form; the printed ¼ is off by {wrong:.0%}"))
    return rows


# ----------------------------------------------------------------------------------------------
# Ch. 3
# ----------------------------------------------------------------------------------------------
def study_ch3_stage(ctx: Context) -> list[Row]:
    """Ch. 3 stage predictions (Fig. 3.9–3.16) and the §3.2 statements."""
    from flapopt.studies import ch3_stage as st

    r = st.run(ctx.fast)
    if ctx.figures:
        from flapopt.plotting.studies import ch3_figures

        ch3_figures(r, ctx.out)
    _dump(ctx.out / "ch3_stage_predictions.json", {k: r[k] for k in ("sweeps", "sweeps_seed_method")})
    S = "ch3_stage"
    f1, f2 = r["fe_hz"]
    rows = [
        Row(S, "Table 3.2 wing f₁ (flapopt.fem.plate, assumed geometry)", 20.5, f1, FE_FREQUENCY,
            "geometry assumed (docs/fem.md): ≈ +0.8 Hz per mm of clamp line; the model uses the measured "
            "20.0 / 140.6 Hz with the FE shapes, as the seed does", "Hz"),
        Row(S, "Table 3.2 wing f₂ (torsion)", 146.0, f2, FE_FREQUENCY, "as f₁", "Hz"),
        Row(S, "Fig. 3.14 static strain at the gauge, wing 60° from vertical", 60.0, r["gravity_60deg_ue"],
            Tol(abs=5.0, why="'nearly 60' has one significant digit (±5 με)"),
            "4 FE modes, FE frequencies, gauge assumed at (0, 2.4 cm): the magnitude scales with the gauge position",
            "με"),
        Row(S, "§3.2.2 roll strain with / without the 2.5 cm −I″ offset", "offset does not affect roll",
            float(r["roll_offset_ratio"]), below(abs(r["roll_offset_ratio"] - 1), 1e-6, "|ratio − 1|",
                                                 "'does not affect': equal up to the solver's round-off"),
            "roll forcing is −α̈ A_J; an offset along I″ changes A_I only"),
        Row(S, "§3.2.2 pitch strain with / without the offset (35°)", "offset significantly increases pitch",
            float(r["pitch_offset_ratio"]), above(r["pitch_offset_ratio"], 3.0, "ratio",
                                                  "'significantly increases': more than threefold"),
            "without offset the symmetric bending mode has A_I ≈ 0"),
        Row(S, "§3.2.3 pitch–roll: |ε(3ω)| / |ε(ω)| at roll 29°, pitch 23°", "minor 3ω (centrifugal)",
            float(r["pitch_roll_3w_over_w"]), below(r["pitch_roll_3w_over_w"], 0.2, "ratio",
                                                    "'minor': under a fifth of the ω line")),
        Row(S, "§3.3 pitch–yaw: |ε(2ω)| / |ε(ω)| at pitch 18°, yaw 29° (measured: 'as much as four times')", 4.0,
            float(r["pitch_yaw_2w_over_w_at_29deg"]),
            Tol(rel=0.5, why="a measured maximum on a rig whose bracket vibrates at 2ω (§3.2.6); gauge assumed"),
            "the seed reports the model over-predicting 2ω in pitch–yaw (§3.2.6); the ω term comes only from the "
            "0.5 cm −I″ adapter offset and is very sensitive to it"),
    ]
    split_why = "the gyroscopic strain moves to the split lines and none is left at 2ω = 10 Hz"
    sp = r["sweeps"]["split_roll_yaw"]["magnitude_ue"][-1]
    rows.append(Row(S, "Fig. 3.16 roll 5 Hz / yaw 3 Hz: |ε| at 2, 8, 10 Hz (yaw 23°)", "gyroscopic lines at 2 and 8 Hz",
                    f"{sp[0]:.1f}, {sp[3]:.1f}, {sp[4]:.2g}",
                    Claim(bool(min(sp[0], sp[3]) > 10 * sp[4]), "min(|ε(2 Hz)|, |ε(8 Hz)|) > 10 |ε(10 Hz)|",
                          split_why),
                    "8 Hz strong; at 2 Hz the Euler term −γα̈A_I nearly cancels the Coriolis term (Coriolis ∝ 3·5, "
                    "Euler ∝ 5²/2 with opposite signs at the difference frequency)"))
    sp = r["sweeps"]["split_pitch_yaw"]["magnitude_ue"][-1]
    rows.append(Row(S, "Fig. 3.16b pitch 5 Hz / yaw 3 Hz: |ε| at 2, 8, 10 Hz (yaw 29°)",
                    "gyroscopic lines at 2 and 8 Hz", f"{sp[0]:.1f}, {sp[3]:.1f}, {sp[4]:.2g}",
                    Claim(bool(min(sp[0], sp[3]) > 10 * sp[4]), "min(|ε(2 Hz)|, |ε(8 Hz)|) > 10 |ε(10 Hz)|",
                          split_why), "as roll–yaw: the 8 Hz line dominates"))
    names = {"pitch": ("Fig. 3.9 pitch 35°", 0), "roll": ("Fig. 3.10 roll 60°", 0),
             "pitch_roll": ("Fig. 3.11 pitch–roll, pitch 23°", 0), "roll_yaw": ("Fig. 3.12 roll–yaw, yaw 23°", 1),
             "pitch_yaw": ("Fig. 3.13 pitch–yaw, yaw 29°", 1)}
    for name, (label, j) in names.items():
        m = r["sweeps"][name]["magnitude_ue"][-1]
        ms = r["sweeps_seed_method"][name]["magnitude_ue"][-1]
        rows.append(Row(S, f"{label}: predicted |ε_y| at ω, 2ω (steady ζ=0.01 / seed method)",
                        "values only in the figure", f"{m[0]:.1f}, {m[1]:.1f} / {ms[0]:.1f}, {ms[1]:.1f}", None,
                        "seed method (Appendix C): from rest, undamped, 2 s FFT; the 5 Hz line leaks between bins"
                        if j == 0 else "", "με"))
    return rows


def study_ch3_measurement(ctx: Context) -> list[Row]:
    """Eq. 3.1, magnitudes, §3.1.2 baseline and CSV logs: a synthetic round trip."""
    from flapopt.studies import ch3_measurement as me

    r = me.run(ctx.fast, workdir=ctx.out / "measurement_example")
    S = "ch3_measurement"
    return [
        Row(S, "Eq. 3.1 with Table 3.1: strain per volt (seed: 4/(BV·GF·AG))", 4 / (5 * 2.14 * 175),
            float(me.strain_from_voltage(1.0)), Tol(rel=1e-12, why="the same formula: round-off only"),
            "1 V at the amplifier = 2136.8 με", "1/V"),
        Row(S, "synthetic CSV round trip: |ε(ω)| recovered (reference: the synthetic 120 με)", r["true_omega_ue"],
            r["omega_ue"], Tol(rel=0.01, why="1 με RMS white noise on the synthetic record"),
            "120 με at 5 Hz + noise, written as voltage, read back", "με"),
        Row(S, "synthetic: 2ω growth above the §3.1.2 baseline", "— (synthetic truth 15 με)", r["two_omega_growth_ue"],
            None, "the magnitude subtraction ignores the motor harmonic's phase", "με"),
    ]


# ----------------------------------------------------------------------------------------------
# Ch. 5 Example One
# ----------------------------------------------------------------------------------------------
def _eq_5_14_exponent(ex, phi: float = 0.6) -> float:
    """Exponent n of α₀ in the correction terms of Eq. 5.14, computed from Eq. 5.11 as printed.

    The 2τ coefficient of A_y q″α′ is −(α₀²/2)A_y²[C₁ + α₀ⁿ(C₂ + 9C₃)]; with the powers of
    q_perturbation at α₀ and 2α₀, n = log₂ of the ratio of the bracket minus C₁.
    """
    tau = ex.tau_grid()
    c = ex.coefficients(phi)
    r = []
    for a0 in (ex.ALPHA0, 2 * ex.ALPHA0):
        p = ex.powers(tau, ex.q_perturbation(tau, phi, a0), a0)["elastic_truncated"]
        s2 = -ex.harmonic(tau, p, 2).imag  # coefficient of sin 2τ
        r.append(-2 * s2 / (a0**2 * ex.A_Y**2) - c["C1"])
    return float(math.log2(r[1] / r[0]))


def study_ch5_example_one(ctx: Context) -> list[Row]:
    """§5.2.2 Example One: minima, readings of Eq. 5.13–5.15, damping variants, coefficient checks."""
    from flapopt.studies import ch5_example_one as ex

    r = ex.run(ctx.fast)
    if ctx.figures:
        from flapopt.plotting.studies import ch5_figures

        ch5_figures(r, ctx.out)
    sw = r["sweep"]
    _dump(ctx.out / "ch5_example_one_sweep.json", {"phi": sw["phi"], "rms_rigid": sw["rms_rigid"], "rms": sw["rms"],
                                                   "lam": sw["lam"]})
    S = "ch5_example_one"
    mn = r["minima"]
    v = r["variants"]
    glob = lambda key: mn[key][0] if mn[key] else float("nan")  # noqa: E731
    loc = [x for x in mn["numeric/exact"] if x > 2]
    damped = "the seed's numeric solution has ζ = 0.01 (§5.2.2) without saying how it enters Eq. 5.7"
    rows = [
        Row(S, "global minimum of P_RMS, numeric, exact power d(T+V)/dt (Eq. 5.3)", 0.23, glob("numeric/exact"),
            PHI_GRID, "the O(q²) power term α′(α′q²)′ dropped in Eq. 5.13 is of the same order as the α₀² terms "
                      f"kept in q; with it the minimum moves to lower Φ (perturbation {glob('pert/exact'):.4f}, "
                      f"time-averaged {glob('avg/exact'):.4f}; docs/conventions.md)", "Φ"),
        Row(S, "global minimum, numeric, truncated power Eq. 5.13", 0.23, glob("numeric/truncated"), PHI_GRID,
            "the seed's 0.23 is the truncated-power minimum", "Φ"),
        Row(S, "global minimum, perturbation (5.11), truncated power", 0.23, glob("pert/truncated"), PHI_GRID, "",
            "Φ"),
        Row(S, "global minimum, time-averaged (5.9), truncated power", 0.23, glob("avg/truncated"), PHI_GRID, "",
            "Φ"),
        Row(S, "local minimum near Φ = 3, numeric, undamped", 2.99, loc[0] if loc else float("nan"), PHI_GRID,
            "just below the 3τ superharmonic resonance √(9 + α₀²/2) ≈ 3.0025, one grid step above the seed's "
            f"value; {damped}", "Φ"),
        Row(S, "local minimum with ζ = 0.01 as 2ζω₁q̇ (the library's modal damping)", 2.99,
            v["zeta_natural"]["local"], PHI_GRID, damped, "Φ"),
        Row(S, "local minimum with ζ = 0.01 as 2ζωq̇ (referred to the drive)", 2.99, v["zeta_drive"]["local"],
            PHI_GRID, damped, "Φ"),
        Row(S, "global minimum with ζ = 0.01 as 2ζω₁q̇ (exact power)", 0.23, v["zeta_natural"]["global"], PHI_GRID,
            f"exact power, as the first row; damping power excluded: "
            f"{v['zeta_natural_no_damping_power']['global']:.4f}; undamped: {v['undamped']['global']:.4f}", "Φ"),
        Row(S, "global minimum with ζ = 0.01 as 2ζωq̇ (exact power)", 0.23, v["zeta_drive"]["global"], PHI_GRID,
            "exact power, as the first row", "Φ"),
        Row(S, "Λ at the global minimum (numeric, exact, undamped / ζ as 2ζωq̇)", "Λ maximal there",
            f"{v['undamped']['lam_global']:.1f} / {v['zeta_drive']['lam_global']:.1f}", None,
            "near-perfect cancellation of the rigid 2τ power"),
        Row(S, "Eq. 5.15 root, α₀² reading", 0.23, r["cancellation"]["alpha0_squared"], PHI_GRID,
            f"leading order (−C₁ only): {r['cancellation']['leading']:.4f}", "Φ"),
        Row(S, "Eq. 5.15 root, as printed (α₀)", 0.23, r["cancellation"]["as_printed"], PHI_GRID,
            "seed misprint (docs/conventions.md): the printed exponent does not give the seed's own minimum", "Φ"),
        Row(S, "Eq. 5.14–5.15 exponent of α₀ in the correction terms (flapopt: computed from Eq. 5.11)", 1.0,
            _eq_5_14_exponent(ex), Tol(abs=1e-6, why="an integer exponent, computed up to round-off"),
            "seed misprint (docs/conventions.md): from Eq. 5.11, "
            "A_y q″α′ = −(α₀²/2)A_y²[(C₁ + α₀²C₂ + 9α₀²C₃) sin 2τ + 9α₀²C₃ sin 4τ]"),
    ]
    # Eq. 5.13 power of each method at Φ = 0.23 itself (not the nearest sweep point)
    at = {k: ex.rms_function(k, "truncated")(0.23) for k in ("avg", "pert", "numeric")}
    dev = {k: abs(at[k] / at["numeric"] - 1) for k in ("avg", "pert")}
    rows.append(Row(S, "P_RMS at Φ = 0.23 (Eq. 5.13) vs numeric: time-averaged / perturbation (rel. difference)",
                    "only perturbation and numeric agree quantitatively", f"{dev['avg']:.0%} / {dev['pert']:.1%}",
                    all_of(below(dev["pert"], 0.05, "perturbation"), above(dev["avg"], 0.05, "time-averaged"),
                           why="'quantitative agreement': within 5 % of the numeric P_RMS")))
    c = r["components"]
    rows += [
        Row(S, "Fig. 5.3 phase between rigid and elastic 2τ power", math.pi, c["phase_difference_2"],
            Tol(abs=0.1, why="'a π phase difference' read off Fig. 5.3 (0.1 rad ≈ 6°)"), "", "rad"),
        Row(S, "Fig. 5.3 P_RMS,total / P_RMS,rigid at the minimum", "elastic almost entirely negates rigid",
            c["rms_ratio_total_to_rigid"], below(c["rms_ratio_total_to_rigid"], 0.1, "ratio",
                                                 "'almost entirely': less than 10 % is left")),
    ]
    o = r["orders"].max(axis=1)
    rows.append(Row(S, "Eq. 5.11 remainder: max |Taylor coeff. of the Eq. 5.7 residual| of order 0–2 / 0–4 / 5 "
                       "(CasADi AD)", "O(α₀³) remainder", f"{o[:3].max():.1e} / {o[:5].max():.1e} / {o[5]:.3f}",
                    below(o[:3].max(), 1e-12, "max |R₀…R₂|", "an O(α₀³) remainder needs orders 0–2 to vanish; "
                                                             "round-off is ~1e-16"),
                    "the bound holds but is not sharp: orders 3 and 4 vanish too, the expansion is in α₀² and the "
                    "remainder O(α₀⁵)"))
    for phi, cv in r["convergence"].items():
        rows.append(Row(S, f"fitted error order in α₀ at Φ = {phi} (perturbation / time-averaged)",
                        "O(α₀³) remainder (Eq. 5.11)", f"{cv['order']['pert']:.2f} / {cv['order']['avg']:.2f}",
                        above(cv["order"]["pert"], 2.7, "perturbation order",
                              "O(α₀³) bounds the error by α₀³; 0.3 slack for a three-point log-log fit"),
                        "α₀ = 4°, 8°, 16°; the perturbation's order is 5 (expansion in α₀²), the time-averaged "
                        "solution's 3"))
    return rows


# ----------------------------------------------------------------------------------------------
# Headlines of the library's own problems (hover, lift, FE, steering, scale)
# ----------------------------------------------------------------------------------------------
def study_hover(ctx: Context) -> list[Row]:
    """Table 5.2 optimum, Λ and W/kg (the library calls of ``problems/hover_power.py``)."""
    from flapopt.design.hover import HoverProblem, HoverSpec, summarise
    from flapopt.design.hover_search import global_search

    # fast: interpreted kernels (no compiler run for a handful of solves; the same NLP, docs/performance.md)
    hp = HoverProblem(spec=HoverSpec(), intervals=20 if ctx.fast else 40, degree=3,
                      ipopt_options={"ipopt.max_iter": 150}, kernels="interpreted" if ctx.fast else None)
    search = global_search(hp, starts=2 if ctx.fast else 6, seed=0)
    if search.best is None:
        return [Row("hover", "Table 5.2 optimum", "found", "no stable optimum",
                    Claim(False, "a stable optimum is found"), "global_search returned none")]
    s = summarise(hp, search.best, n_times=400 if ctx.fast else 1000)
    S = "hover"
    return [
        Row(S, "Table 5.2 α₀", 59.5, s["roll_amplitude_deg"], TABLE_5_2, "", "deg"),
        Row(S, "Table 5.2 β₀", 68.7, s["pitch_amplitude_deg"], TABLE_5_2, "", "deg"),
        Row(S, "Table 5.2 φ_β", 1.58, s["pitch_phase_rad"], TABLE_5_2, "", "rad"),
        Row(S, "Table 5.2 γ₀", -0.47, s["deviation_amplitude_deg"],
            Tol(abs=1.0, why="the seed's 'near-zero value', which shrinks as its optimizer tolerances are reduced"),
            "flapopt's optimum has γ₀ = 0", "deg"),
        Row(S, "Table 5.2 ω₁", 84.6, s["natural_frequency_hz"], TABLE_5_2, "", "Hz"),
        Row(S, "§5.2.3 compliance ratio Λ", 1.32, s["compliance_ratio"],
            Tol(rel=0.05, why="Λ falls ≈ 0.04 per Hz of ω₁ here: the 2 % allowed on ω₁ (1.7 Hz) moves it ≈ 5 %"),
            "Λ is steep in ω₁ above the 3ω resonance; at the seed's own optimum flapopt gives 1.42, ζ = 0.05 "
            "would give 1.32 (docs/validation.md)"),
        Row(S, "§5.2.3 P_max per body mass (2 wings, peak |P|)", 95.0, s["peak_power_per_mass_W_per_kg"],
            Tol(rel=0.05, why="a peak of |P(t)|, 2 digits; peaks move more than RMS values (at the seed's own "
                              "optimum flapopt gives 98–99 W/kg)"),
            "peak reading of P_max (docs/conventions.md)", "W/kg"),
        Row(S, "lift / weight at the optimum (hover)", 1.0, s["lift_to_weight"],
            Tol(abs=1e-3, why="the NLP's equality constraint, re-evaluated on 400 / 1000 samples"), "hover constraint"),
    ]


def _lift_maximum(lift, phases) -> tuple[float, float]:
    """(φ_β, lift) of the maximum of ``lift(φ_β)``: the best grid point refined by a bounded search."""
    from scipy import optimize

    v = np.array([lift(p) for p in phases])
    i, step = int(np.argmax(v)), phases[1] - phases[0]
    res = optimize.minimize_scalar(lambda p: -lift(p), bounds=(phases[i] - step, phases[i] + step),
                                   method="bounded", options={"xatol": 1e-4})
    return (float(res.x), float(-res.fun)) if -res.fun >= v[i] else (float(phases[i]), float(v[i]))


def study_lift(ctx: Context) -> list[Row]:
    """§4.2.2 lift-to-weight vs pitch phase (hawkmoth-ch4, rigid), with and without added mass."""
    from flapopt.analysis.wingbeat import evaluate_wingbeat
    from flapopt.model.kinematics import Kinematics
    from flapopt.model.presets import preset

    ins = preset("hawkmoth-ch4")
    phases = np.linspace(0.0, 2 * math.pi, 12 if ctx.fast else 24, endpoint=False)

    def lift(ph, am):
        kin = Kinematics.harmonic(roll_amplitude=math.radians(60), pitch_amplitude=math.radians(45),
                                  pitch_phase=ph, frequency=25.0)
        return evaluate_wingbeat(ins.wing, kin, ins.coefficients, body_mass=ins.body_mass, n_times=400,
                                 added_mass=am, with_rigid_reference=False).summary["lift_to_weight"]

    best = {am: _lift_maximum(lambda p, am=am: lift(p, am), phases) for am in (False, True)}
    S = "lift"
    lw_tol = Tol(abs=0.01, why="'25 % greater than the weight' is a statement to the percent (twice its rounding)")
    ph_tol = Tol(abs=0.3, why="'in the neighbourhood of π/2', taken as within 0.3 rad (17°)")
    reading = ("the seed does not say whether its mean vertical force includes added mass; its 1.25 lies "
               f"between {best[False][1]:.3f} (without) and {best[True][1]:.3f} (with) "
               "(docs/validation.md, docs/conventions.md)")
    return [
        Row(S, "§4.2.2 max mean vertical force / weight, no added mass", 1.25, best[False][1], lw_tol, reading),
        Row(S, "§4.2.2 max mean vertical force / weight, with added mass", 1.25, best[True][1], lw_tol, reading),
        Row(S, "§4.2.2 φ_β of the maximum, no added mass", math.pi / 2, best[False][0], ph_tol,
            "without added mass the sweep is symmetric about π/2", "rad"),
        Row(S, "§4.2.2 φ_β of the maximum, with added mass", math.pi / 2, best[True][0], ph_tol,
            "the added-mass force shifts the optimum phase later", "rad"),
    ]


def study_fem(ctx: Context) -> list[Row]:
    """Ch. 5 wing modes by :func:`flapopt.fem.modal_analysis` against Table 5.1."""
    from flapopt.fem.plate import modal_analysis
    from flapopt.model.wing import SQRT_G_CM, SemiEllipse

    h = 4e-3 if ctx.fast else 2e-3
    pf = SemiEllipse.from_mean_chord(51.9e-3, 18.26e-3)
    r = modal_analysis(pf, thickness=41e-6, density=1200.0, youngs_modulus=1e9, poisson_ratio=0.0, n_modes=3,
                       mesh_size=h, element="argyris")
    E, _ = r.scaled_to_frequency(2 * math.pi * 84.6)
    S = "fem"
    return [
        Row(S, "Ch. 5 wing |a₁| (Table 5.1)", 0.55, float(abs(r.a[0, 1]) / SQRT_G_CM),
            Tol(rel=0.02, why="Table 5.1 prints 2 digits (±1 %); the FE mesh (h ≤ 4 mm) adds ≲ 1 %"),
            f"sign is the mode sign; h = {h * 1e3:g} mm", "√g·cm"),
        Row(S, "Ch. 5 wing I_xx", 31.38, float(r.second_moments[1] * 1e9),
            Tol(rel=0.02, why="Table 5.1 and the exact planform differ by 0.9 % (conventions.md); the meshed curved "
                              "edge loses ≲ 1.3 % at h = 4 mm"), "meshed planform", "g·mm²"),
        Row(S, "Ch. 5 wing first mode", "bending", r.labels[0],
            Claim(r.labels[0] == "bending", "FE first mode classified as bending")),
        Row(S, "E for ω₁ = 84.6 Hz", "back-calculated, not given", f"{E / 1e9:.0f} GPa", None,
            "not a membrane material: an equivalent bending stiffness (docs/fem.md)"),
    ]


def study_steering(ctx: Context) -> list[Row]:
    """Fig. 4.6/4.7/4.9/4.11 key values via ``flapopt.analysis.steering`` and ``transients``."""
    from flapopt.analysis import steering as stg
    from flapopt.analysis import transients as tr

    return _steering_rows(stg, tr, ctx)


def _steering_rows(stg, tr, ctx: Context) -> list[Row]:
    m = stg.SteeringModel()
    n = 200 if ctx.fast else 1000
    ph = np.linspace(0.0, 2 * math.pi, 8 if ctx.fast else 16, endpoint=False)
    sw = stg.phase_sweep(m, ph, n_times=n)
    Mf = m.nondim_moment(sw["first"]["moment_aero"])
    Hf = m.nondim_momentum(sw["full"]["momentum"])
    i_pi = int(np.argmin(abs(ph - math.pi)))
    share = stg.vertical_force_share(m, ph, n_times=n)
    yaw = tr.two_wing_yaw_rate(m, math.pi, 1.25 * math.pi, 0.75 * math.pi, n_sub=50 if ctx.fast else 200)
    imp = tr.impulse_sweep(m, 0.0, np.linspace(0, 2 * math.pi, 5 if ctx.fast else 9), 1.0,
                           n_sub=50 if ctx.fast else 200)
    j_in, j_aero = np.abs(imp["inertial_nd"][:, 0]).max(), np.abs(imp["aero_nd"][:, 0]).max()
    mx_max = np.abs(Mf[:, 0]).max()
    S = "steering"
    return [
        Row(S, "Fig. 4.6 first-order mean M̃_Z (max over φ_γ)", 0.0, float(np.abs(Mf[:, 2]).max()),
            Tol(abs=1e-9, why="'average to zero over the entire range of φ_γ': zero by symmetry, round-off only")),
        Row(S, "Fig. 4.6 M̃_X at φ_γ = π", "zero crossing at π", float(Mf[i_pi, 0]),
            below(abs(Mf[i_pi, 0]) / mx_max, 0.01, "|M̃_X(π)| / max |M̃_X|", "a zero read off Fig. 4.6: 1 % of the "
                                                                             "curve's amplitude"),
            f"max |M̃_X| = {mx_max:.3f}, M̃_Y(π) = {Mf[i_pi, 1]:.3f}"),
        Row(S, "Fig. 4.7 max |mean H̃| over φ_γ", "—", float(np.abs(Hf).max()), None),
        Row(S, "§4.2.2 deviation share of mean vertical force (full model, max over φ_γ)", "maximally 0.2 %",
            share["max_share_deviation"], below(share["max_share_deviation"], 0.0025, "max share",
                                                "'maximally 0.2 %' has one digit: up to 0.25 %"),
            "first order exactly 0; any share is O(γ₀²) (docs/steering.md)"),
        Row(S, "Fig. 4.9 max |first-order yaw impulse J̃_X| (N = 1), inertial / aero", "comparable",
            f"inertial {j_in:.3f}, aero {j_aero:.3f}", between(j_in / j_aero, 0.5, 2.0, "inertial / aero",
                                                               "'comparable': within a factor 2")),
        Row(S, "§4.2.6 body yaw rate, two wings π → 5π/4 / 3π/4, 1 wingbeat", 800.0, math.degrees(yaw["total"]),
            Tol(rel=0.1, why="read off Fig. 4.11 at 'approximately 5π/4 / 3π/4'"),
            "docs/steering.md: about 70–75 % of the seed's number", "deg/s"),
    ]


def _scale_text(d: dict, keys=("compliance_ratio", "saving", "frequency_ratio")) -> str:
    if not d.get("success") and d.get("saving") is None:
        return "no stable design found"
    parts = {"compliance_ratio": f"Λ {d['compliance_ratio']:.3f}", "saving": f"saving {100 * d['saving']:+.1f} %",
             "frequency_ratio": f"ω/ω₁ {d['frequency_ratio']:.3f}",
             "wing_mass_ratio": f"wing mass ×{d.get('wing_mass_ratio', math.nan):.2f}"}
    text = ", ".join(parts[k] for k in keys)
    return text if d.get("success") else text + " (not a success: " + "; ".join(d.get("reasons", ["?"])) + ")"


def study_scale(ctx: Context) -> list[Row]:
    """§5.3 closing conjecture: the elastic benefit for the hawkmoth, the bumblebee and the fruit fly
    (:mod:`flapopt.studies.scale_study`)."""
    from flapopt.studies import scale_study as sc

    r = sc.run(ctx.fast)
    _dump(ctx.out / "scale_study.json", r)
    if ctx.figures:
        from flapopt.plotting.wing_design import plot_scale_study

        plot_scale_study(ctx.out, [v | {"insect": v["label"]} for v in r.values()])
    S = "scale"
    names = list(sc.INSECTS)
    lab = {n: r[n]["label"] for n in names}
    sav = {f"saving ({lab[n]})": r[n]["abstract"].get("saving", math.nan) for n in names}
    ia = {f"inertial / aero ({lab[n]})": r[n]["inertial_to_aero"] for n in names}
    big, small = r[names[0]]["abstract"].get("saving", math.nan), r[names[-1]]["abstract"].get("saving", math.nan)
    bound, at_moth = sc.deflection_notes(r[names[0]])
    rows = [
        Row(S, "§5.3 conjecture: power saving of the best elastic wing vs the rigid optimum (own FE modes, ω₁ free), "
               "hawkmoth / bumblebee / fruit fly", "smaller insects benefit only marginally",
            " / ".join(f"{100 * v:.1f} %" for v in sav.values()),
            all_of(ordered(sav), below(small / big, 0.5, "fruit fly saving / hawkmoth saving"),
                   why="'only marginally': under half the hawkmoth's saving, and smaller with size"),
            "the abstract knob: mode shapes and mass of each wing's own definition file, every modulus scaled; "
            f"{bound}"),
        Row(S, "§5.3 mechanism: RMS inertial / RMS aerodynamic power of the rigid wing at its optimum",
            "inertial exceeds aerodynamic at large scales, similar in small insects",
            " / ".join(f"{v:.2f}" for v in ia.values()),
            all_of(ordered(ia), above(ia[f"inertial / aero ({lab[names[0]]})"], 1.0, "hawkmoth ratio"),
                   why="'exceed': ratio above 1 for the hawkmoth, falling with size")),
        Row(S, "§5.3 ω/ω₁ at the hawkmoth's best elastic wing (own FE modes, ω₁ free)", 0.3,
            r[names[0]]["abstract"].get("frequency_ratio", math.nan),
            Tol(abs=0.03, why="the seed's threshold has one digit; its own Table 5.2 optimum has 25/84.6 = 0.296"),
            at_moth),
    ]
    for n in names:
        rows.append(Row(S, f"{lab[n]}: best elastic wing, own FE modes, ω₁ free (Λ, saving, ω/ω₁)", "—",
                        _scale_text(r[n]["abstract"]), None, "Λ against the same wing rigid on the same kinematics"))
    for n in names:
        rows.append(Row(S, f"{lab[n]}: buildable wing, {sc.MATERIALS} (Λ, saving, ω/ω₁, mass)", "—",
                        _scale_text(r[n]["buildable"], ("compliance_ratio", "saving", "frequency_ratio",
                                                        "wing_mass_ratio")), None,
                        "membrane thickness and leading-edge vein diameter co-designed; the wings' own mass carried"))
    return rows


StudyFn = Callable[[Context], list]
STUDIES: dict[str, tuple[str, StudyFn]] = {
    "ch2": ("Ch. 2 modal wing: excitation, responses, beat, sensitivity, strains", study_ch2),
    "ch2_analytic": ("Ch. 2 / App. B analytic vs numeric (Fig. 2.9)", study_ch2_analytic),
    "ch3_stage": ("Ch. 3 two-axis stage predictions", study_ch3_stage),
    "ch3_measurement": ("Ch. 3 measurement processing", study_ch3_measurement),
    "ch5_example_one": ("Ch. 5.2.2 Example One", study_ch5_example_one),
    "hover": ("Table 5.2 hover optimum", study_hover),
    "lift": ("§4.2.2 lift", study_lift),
    "fem": ("FE modes", study_fem),
    "steering": ("Ch. 4 steering, Fig. 4.6/4.7/4.9/4.11", study_steering),
    "scale": ("§5.3 conjecture: elastic benefit vs insect size, abstract and buildable wings", study_scale),
}


@dataclasses.dataclass
class StudyResult:
    name: str
    status: str  # ok, skipped, failed; "not finished" in a partial report
    seconds: float
    rows: list
    message: str = ""


NOT_FINISHED = "not finished"
LONGEST_FIRST = ("scale", "ch3_stage", "ch5_example_one", "ch2", "hover")
"""Start order when the studies run in parallel: the long ones first, so that none is left running alone."""


def run_one(name: str, ctx: Context) -> StudyResult:
    """One study; an unavailable module (ImportError) is ``skipped``, an exception ``failed`` (with the message)."""
    t0 = time.perf_counter()
    try:
        rows = STUDIES[name][1](ctx)
        return StudyResult(name, "ok", time.perf_counter() - t0, rows)
    except ImportError as exc:
        return StudyResult(name, "skipped", time.perf_counter() - t0, [], f"not available: {exc}")
    except Exception as exc:  # noqa: BLE001 - one study's failure must not stop the report
        return StudyResult(name, "failed", time.perf_counter() - t0, [], f"{type(exc).__name__}: {exc}")


def run_studies(names, ctx: Context, *, progress: bool | None = None, workers: int | None = None,
                report: bool = False) -> list[StudyResult]:
    """Run the named studies; a failing or unavailable one is reported in its result, the others still run.

    Parameters
    ----------
    names : sequence of str
        Keys of :data:`STUDIES`; the results come back in this order.
    ctx : Context
    progress : bool, optional
        A bar on stderr (one step per study); None: :func:`flapopt.progress.enabled` (on for a terminal,
        ``FLAPOPT_PROGRESS``).
    workers : int, optional
        Studies at a time, each in a forked process (:mod:`flapopt.studies.runner`; long ones first);
        default :func:`flapopt.ocp.parallel.default_workers`, 1: one after the other in this process.
        The rows are the same for any value.
    report : bool
        Keep ``REPRODUCTION.md`` / ``reproduction.json`` current: written at the start (every study
        ``not finished``) and after each study, so that a run killed at any point leaves a report
        of what finished; an interrupted run (Ctrl-C, SIGTERM) writes it before re-raising.
    """
    from flapopt.ocp.parallel import default_workers
    from flapopt.progress import progress as bar
    from flapopt.studies.runner import preload, run_forked

    ctx.out.mkdir(parents=True, exist_ok=True)
    names = list(names)
    workers = default_workers() if workers is None else max(1, int(workers))
    if workers > 1 and len(names) > 1:  # what every study's process would import again
        preload(("flapopt.studies.ch2_modal", "flapopt.design.wing_design", "flapopt.fem.plate"), figures=ctx.figures)
    order = sorted(names, key=lambda n: LONGEST_FIRST.index(n) if n in LONGEST_FIRST else len(LONGEST_FIRST)) \
        if workers > 1 else names
    done: dict[str, StudyResult] = {}

    def current() -> list[StudyResult]:
        return [done.get(n) or StudyResult(n, NOT_FINISHED, 0.0, [], "the run ended before this study finished")
                for n in names]

    if report:
        write_report(current(), ctx)
    running: list[str] = []
    with bar(total=len(names), desc="reproduce", unit="study", enabled=progress) as b:
        def started(i):
            running.append(order[i])
            b.set_postfix_str("running " + ", ".join(running))

        def finished(i, res):
            done[order[i]] = res
            running.remove(order[i])
            b.set_postfix_str("running " + ", ".join(running) if running else f"{order[i]} {res.status}")
            b.update(1)
            if report:
                write_report(current(), ctx)

        try:
            run_forked([lambda n=n: run_one(n, ctx) for n in order], workers=workers, on_done=finished,
                       on_start=started)
        except BaseException:
            if report:
                write_report(current(), ctx)
            raise
    return current()


def table(results: list[StudyResult]) -> list[dict]:
    """All rows as dicts (the ``--json`` output)."""
    return [r.to_dict() for res in results for r in res.rows]


def write_report(results: list[StudyResult], ctx: Context) -> pathlib.Path:
    """Write ``REPRODUCTION.md`` and ``reproduction.json`` into ``ctx.out``; returns the .md path."""
    counts = {}
    for res in results:
        for r in res.rows:
            counts[r.status] = counts.get(r.status, 0) + 1
    open_ = [r.name for r in results if r.status == NOT_FINISHED]
    lines = ["# flapopt reproduction of the seed", "",
             f"Generated by `flapopt reproduce{' --fast' if ctx.fast else ''}`. One row per seed claim; "
             "`difference` = flapopt − seed for numbers. The verdict comes from the row's test: a tolerance on "
             "a seed number (agrees if |Δ| is within it), a computed predicate for a qualitative claim, "
             "`info` where the seed gives nothing to compare. Expected verdicts and details: "
             "`docs/reproduction.md`.", "",
             "Verdicts: " + (", ".join(f"{counts[k]} {k}" for k in sorted(counts)) or "none yet") + ".", "",
             *([f"**Partial report**: {len(results) - len(open_)} of {len(results)} studies finished; not finished: "
                f"{', '.join(open_)} (the run was interrupted or killed, or is still running).", ""] if open_ else []),
             "| study | quantity | seed | flapopt | difference | test | why this test | verdict | explanation |",
             "|---|---|---|---|---|---|---|---|---|"]
    for res in results:
        if res.status != "ok":
            lines.append(f"| {res.name} | (study {res.status}) | | | | | | {res.status} | {cell(res.message)} |")
        for r in res.rows:
            cells = [r.study, quantity_label(r), fmt(r.seed), fmt(r.flapopt), r.difference, r.test, r.why,
                     r.status, r.explanation]
            lines.append("| " + " | ".join(cell(c) for c in cells) + " |")
    lines += ["", "| study | status | time (s) |", "|---|---|---|"]
    lines += [f"| {r.name} | {r.status} | {r.seconds:.1f} |" for r in results]
    figs = sorted(p.name for p in ctx.out.glob("*.png"))
    if figs:
        lines += ["", "Figures: " + ", ".join(f"[{f}]({f})" for f in figs)]
    from flapopt.provenance import provenance

    prov = provenance()
    lines += ["", f"flapopt {prov['flapopt']} (commit {prov['git_commit'] or 'unknown'}), CasADi {prov['casadi']}, "
              f"Ipopt {prov['ipopt']}; `{' '.join(prov['command'])}`, {prov['start_time']} to {prov['end_time']}, "
              f"{prov['cpu_count']} CPUs."]
    md = ctx.out / "REPRODUCTION.md"
    _atomic_write(md, "\n".join(lines) + "\n")
    _atomic_write(ctx.out / "reproduction.json", json.dumps(
        {"provenance": prov, "fast": ctx.fast, "complete": not open_,
         "studies": [{"name": r.name, "status": r.status, "seconds": r.seconds,
                                        "message": r.message} for r in results], "rows": table(results)},
        indent=1, default=float))
    return md


def _atomic_write(path: pathlib.Path, text: str) -> None:
    """Write ``text`` to ``path`` whole or not at all (the report is rewritten while studies run)."""
    part = path.with_name(f".{path.name}.{os.getpid()}.part")
    part.write_text(text)
    os.replace(part, path)
