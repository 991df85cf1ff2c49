"""Prescribed stroke-deviation phase transients: impulses, scaling, body yaw rate (seed §4.2.4–4.2.6).

The phase goes from φ₀ to φ_f over N wingbeats, γ = γ₀ sin[ωt + φ_γ(t)] (linear, quintic or a
user shape, :func:`flapopt.analysis.steering.phase_fraction`). Impulses J = ∫₀^{NT} M dt are computed
with composite Gauss–Legendre quadrature (``n_sub`` sub-intervals per wingbeat, 5 nodes each),
accurate to round-off for the smooth inertial terms, so the impulse–momentum relation

    ∫ M_inertial dt = ΔH_wing   (the inertial-frame form of Eq. 4.10)

holds to solver precision. The moment the wing exerts on the body at O is
M_total = M_aero − M_inertial (§4.1.4), so ∫ M_total dt = ΔH_body; with the body pinned about
Z_B = X (§4.2.6), ω_Z,B = J_total,X / I_ZZ,B after a transient started from rest.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence

import numpy as np

from flapopt.analysis.steering import GAMMA0_SEED, ORDERS, TERMS, SteeringModel, check_amplitude, mirror_left, unflatten
from flapopt.errors import InputError
from flapopt.model.presets import Insect

I_ZZ_BODY_HAWKMOTH = 2.43e-7
"""Hawkmoth body yaw moment of inertia I_ZZ,B (kg·m², Hedrick et al., seed §4.2.6)."""
RAD_S_TO_DEG_S = 180.0 / math.pi


def gauss_grid(duration: float, n_intervals: int, n_nodes: int = 5) -> tuple[np.ndarray, np.ndarray]:
    """Composite Gauss–Legendre nodes and weights on [0, duration] (s), each (n_intervals·n_nodes,)."""
    x, w = np.polynomial.legendre.leggauss(n_nodes)
    h = duration / n_intervals
    a = np.arange(n_intervals)[:, None] * h
    return (a + 0.5 * h * (x + 1.0)[None, :]).ravel(), np.tile(0.5 * h * w, n_intervals)


def transient_impulses(model: SteeringModel, phi0: float, phif: float, wingbeats: float = 1.0,
                       shape: str | Callable = "quintic", amplitude: float = GAMMA0_SEED,
                       n_sub: int = 200) -> dict:
    """Impulses of every term over one transient φ₀ → φ_f in N wingbeats, by order.

    Parameters
    ----------
    model : SteeringModel
    phi0, phif : float
        Initial and final deviation phase (rad).
    wingbeats : float
        N > 0; the transient lasts N/f seconds and starts at ωt = 0.
    shape : "linear", "quintic" or callable (see :func:`flapopt.analysis.steering.phase_fraction`)
    amplitude : float
        γ₀ (rad).
    n_sub : int
        Gauss sub-intervals per wingbeat (5 nodes each).

    Returns
    -------
    dict with ``J`` = order -> term -> (3,) or scalar impulse (N·m·s; for ``momentum`` the
    integral of H, kg·m²) for orders ``full, zeroth, first, deviation`` (= full − zeroth);
    ``H0``/``HT`` = order -> (3,) wing angular momentum in the steady wingbeats just before and after
    (kg·m²/s), ``H0_inner``/``HT_inner`` just inside the transient, and ``impulsive_inertial`` =
    their difference, the impulse of the Dirac torques of a shape whose rate jumps at the ends (zero
    for the quintic; the linear shape of Fig. 4.8 has them), ``duration_s``.
    """
    if not (wingbeats > 0 and math.isfinite(wingbeats)):
        raise InputError(f"wingbeats must be a positive number, got {wingbeats!r}")
    check_amplitude(amplitude)
    T = wingbeats / model.insect.frequency
    t, w = gauss_grid(T, max(1, int(round(n_sub * wingbeats))))
    kin = model.kinematics(shape)
    ang, rate, acc = kin.map(t.size)(t[None, :], amplitude, phi0, phif, T)
    res = model.orders1.map(t.size)(ang, rate, acc)
    J = {}
    for name, val in zip(ORDERS[:3], res, strict=True):
        J[name] = unflatten((np.asarray(val) @ w)[None, :])
    J["deviation"] = {k: J["full"][k] - J["zeroth"][k] for k in TERMS}
    J = {o: {k: np.squeeze(v) for k, v in d.items()} for o, d in J.items()}
    # H just before and after the transient (steady wingbeats at φ₀ and φ_f) and just inside it;
    # they differ when the phase rate jumps (linear shape): an impulsive torque the integral misses
    e = 1e-12
    tt = np.array([[0.0, e * T, (1 - e) * T, T]])
    a0, r0, c0 = kin.map(4)(tt, amplitude, phi0, phif, T)
    sa, sr, sc = kin.map(2)(np.array([[0.0, T]]), amplitude, np.array([[phi0, phif]]), np.array([[phi0, phif]]), T)
    ev = model.evaluate(np.asarray(a0).T, np.asarray(r0).T, np.asarray(c0).T, orders=ORDERS[:3])
    es = model.evaluate(np.asarray(sa).T, np.asarray(sr).T, np.asarray(sc).T, orders=ORDERS[:3])
    H0 = {o: es[o]["momentum"][0] for o in ORDERS[:3]}
    HT = {o: es[o]["momentum"][1] for o in ORDERS[:3]}
    H0_in = {o: ev[o]["momentum"][1] for o in ORDERS[:3]}
    HT_in = {o: ev[o]["momentum"][2] for o in ORDERS[:3]}
    imp = {o: (HT[o] - HT_in[o]) + (H0_in[o] - H0[o]) for o in ORDERS[:3]}
    return {"J": J, "H0": H0, "HT": HT, "H0_inner": H0_in, "HT_inner": HT_in, "impulsive_inertial": imp,
            "duration_s": T}


def impulse_sweep(model: SteeringModel, phi0: float, phif: Sequence[float], wingbeats: float = 1.0,
                  shape: str | Callable = "quintic", amplitude: float = GAMMA0_SEED, n_sub: int = 200,
                  order: str = "first") -> dict:
    """Fig. 4.9 / 4.10 / 4.11 data: aerodynamic, inertial and total impulses against φ_f.

    Returns
    -------
    dict with ``phif`` (n,), ``aero``, ``inertial``, ``total`` (n, 3) impulses (N·m·s, right-wing
    XYZ frame; total = aero − inertial, the impulse on the body) and their non-dimensional forms
    ``*_nd`` = J / (I_zz ω), for the given ``order`` (``first``: the linearised terms of the seed;
    ``deviation``: full − zeroth of the nonlinear model; ``full``).
    """
    phif = np.asarray(phif, float)
    aero, iner = [], []
    for pf in phif:
        J = transient_impulses(model, phi0, float(pf), wingbeats, shape, amplitude, n_sub)["J"][order]
        aero.append(J["moment_aero"])
        iner.append(J["moment_inertial"])
    aero, iner = np.asarray(aero), np.asarray(iner)
    out = {"phif": phif, "aero": aero, "inertial": iner, "total": aero - iner}
    for k in ("aero", "inertial", "total"):
        out[k + "_nd"] = model.nondim_momentum(out[k])
    return out


def yaw_rate_sweep(model: SteeringModel, phif: Sequence[float], phi0: float = math.pi, wingbeats: float = 1.0,
                   body_inertia: float = I_ZZ_BODY_HAWKMOTH, order: str = "first", **kw) -> dict:
    """Fig. 4.11: body yaw rate after the transient from one wing, aero and inertial parts (rad/s).

    The body is pinned about Z_B = X and starts at rest: ω_Z,B = J_X / I_ZZ,B with J the impulse of
    M_aero (``aero``), of −M_inertial (``inertial``) and of their sum (``total``).
    """
    sw = impulse_sweep(model, phi0, phif, wingbeats, order=order, **kw)
    return {"phif": sw["phif"], "aero": sw["aero"][:, 0] / body_inertia,
            "inertial": -sw["inertial"][:, 0] / body_inertia, "total": sw["total"][:, 0] / body_inertia}


def two_wing_yaw_rate(model: SteeringModel, phi0: float, phif_right: float, phif_left: float,
                      wingbeats: float = 1.0, shape: str | Callable = "quintic",
                      body_inertia: float = I_ZZ_BODY_HAWKMOTH, amplitude: float = GAMMA0_SEED,
                      n_sub: int = 200) -> dict:
    """Body yaw rate right after a two-wing transient (full nonlinear model), rad/s.

    The left wing is the mirror image (:func:`flapopt.analysis.steering.mirror_left`), so the net yaw
    impulse is J_X(right) − J_X(left model). Returns ``total``, ``aero``, ``inertial`` yaw rates
    (body from rest), the same from the first-order terms (``*_first``) and the peak actuator torque
    |τ_γ| of either wing during the transient (N·m).
    """
    out = {}
    r = transient_impulses(model, phi0, phif_right, wingbeats, shape, amplitude, n_sub)["J"]
    l_ = transient_impulses(model, phi0, phif_left, wingbeats, shape, amplitude, n_sub)["J"]
    for o, suffix in (("full", ""), ("first", "_first")):
        a = r[o]["moment_aero"] + mirror_left("moment_aero", l_[o]["moment_aero"])
        i = r[o]["moment_inertial"] + mirror_left("moment_inertial", l_[o]["moment_inertial"])
        out["aero" + suffix] = float(a[0]) / body_inertia
        out["inertial" + suffix] = -float(i[0]) / body_inertia
        out["total" + suffix] = float(a[0] - i[0]) / body_inertia
    out["peak_actuator_torque_Nm"] = max(peak_actuator_torque(model, phi0, pf, wingbeats, shape, amplitude)
                                         for pf in (phif_right, phif_left))
    return out


def peak_actuator_torque(model: SteeringModel, phi0: float, phif: float, wingbeats: float = 1.0,
                         shape: str | Callable = "quintic", amplitude: float = GAMMA0_SEED,
                         n_times: int = 2000, steady_wingbeats: float = 0.0) -> float:
    """max |τ_γ(t)| over the transient [0, N/f] (and ``steady_wingbeats`` before and after it), N·m."""
    f = model.insect.frequency
    T = wingbeats / f
    pad = steady_wingbeats / f
    t = np.linspace(-pad, T + pad, int(n_times * (wingbeats + 2 * steady_wingbeats)) + 1)
    ang, rate, acc = model.kinematics(shape).map(t.size)(t[None, :], amplitude, phi0, phif, T)
    full = np.asarray(model.terms.map(t.size)(ang, rate, acc)).T
    return float(np.abs(unflatten(full)["actuator_torque"]).max())


def scaling_study(insects: Sequence[Insect], phif: Sequence[float], phi0: float = 0.0, wingbeats: float = 1.0,
                  amplitude: float = GAMMA0_SEED, n_sub: int = 200) -> dict:
    """Fig. 4.10: max|J_inertial|/max|J_aero| and rms ratios per axis versus wing length R.

    Same kinematics (Table 4.1 amplitudes) and coefficients for every insect, each at its own
    frequency; first-order impulses, N wingbeats.

    Returns
    -------
    dict with ``names``, ``R_m`` (n,), ``max_ratio`` and ``rms_ratio`` (n, 3) (X, Y, Z).
    """
    names, R, mx, rms = [], [], [], []
    for ins in insects:
        m = SteeringModel(ins)
        sw = impulse_sweep(m, phi0, phif, wingbeats, amplitude=amplitude, n_sub=n_sub)
        ai, aa = np.abs(sw["inertial"]), np.abs(sw["aero"])
        names.append(ins.name)
        R.append(ins.wing.planform.span)
        mx.append(ai.max(axis=0) / aa.max(axis=0))
        rms.append(np.sqrt((ai**2).mean(axis=0)) / np.sqrt((aa**2).mean(axis=0)))
    return {"names": names, "R_m": np.asarray(R), "max_ratio": np.asarray(mx), "rms_ratio": np.asarray(rms)}
