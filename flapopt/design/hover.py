"""Hover at minimum power: kinematics and natural frequency optimised together (seed §5.2.3).

Problem (Eq. 5.16–5.19), on the periodic collocation of :mod:`flapopt.ocp.legacy`:

    minimise   P_RMS² = (1/T) ∫ P(t)² dt           (or mean positive / peak power, or a weighted sum)
    subject to 2 ⟨F_up⟩ / (m g) = 1                  (two-wing mean vertical force = weight)
               modal equations (Eq. 5.1) with x(T) = x(0)
               bounds on amplitudes (|·| ≤ 180°) and 1 Hz ≤ ω₁/2π ≤ 500 Hz

Kinematics families (``family``):

``"harmonic"``  p = [α₀, β₀, φ_β, γ₀, φ_γ, ω₁], n = n₀ sin(ωt + φ_n) — the seed's;
``"fourier"``   K harmonics per angle (roll's first cosine fixed to 0 to pin the time origin);
``"free"``      angles are states (θ, θ̇, θ̈) driven by their jerk (controls), periodic, with
               amplitude/rate bounds.

The lower bound of ω₁ is 1 Hz, not the seed's 0 Hz: at ω₁ = 0 the modal stiffness is
negative over most of the stroke and the periodic solution is not defined.
"""

from __future__ import annotations

import dataclasses
import math

import casadi as ca
import numpy as np

from flapopt.errors import InputError, check_choice
from flapopt.model.constants import UP_INERTIAL, G
from flapopt.model.kinematics import Fourier, Harmonic, Kinematics
from flapopt.model.presets import Insect, hawkmoth_ch5
from flapopt.model.wing_model import WingModel
from flapopt.ocp.legacy import OCP, CollocationNLP, CollocationScheme

FAMILIES = ("harmonic", "fourier", "free")
OBJECTIVES = ("rms", "mean_positive", "peak")
P_REF = 0.05  # W, objective scale
Q_REF = 1e-5  # √kg·m, modal amplitude scale
W_REF = 2 * math.pi * 100.0  # rad/s, natural-frequency scale
DEG = math.pi / 180.0


@dataclasses.dataclass(frozen=True)
class HoverSpec:
    """What to optimise. Angles in rad, frequencies in Hz at this edge only where named so."""

    family: str = "harmonic"
    n_harmonics: int = 1
    objective: str | dict = "rms"
    elastic: bool = True
    optimise_natural_frequency: bool = True
    amplitude_bound: float = math.pi
    natural_frequency_bounds_hz: tuple[float, float] = (1.0, 500.0)
    added_mass: bool = True
    rate_bound: float = 250.0  # rad/s, free family (the seed's 60° stroke at 25 Hz peaks at 165 rad/s)
    acceleration_bound: float = 4e4  # rad/s², free family
    jerk_bound: float = 1e7  # rad/s³, free family (the controls)
    smoothing_W: float = 1e-3  # softplus width for mean positive power

    def __post_init__(self):
        check_choice("family", self.family, FAMILIES)
        weights = {self.objective: 1.0} if isinstance(self.objective, str) else dict(self.objective)
        for k, v in weights.items():
            check_choice("objective", k, OBJECTIVES)
            if not (math.isfinite(v) and v >= 0):
                raise InputError(f"objective weight for {k} must be finite and >= 0, got {v!r}")
        lo, hi = self.natural_frequency_bounds_hz
        if not (0 < lo < hi):
            raise InputError(f"natural_frequency_bounds_hz must satisfy 0 < lo < hi, got {(lo, hi)}")
        if self.n_harmonics < 1:
            raise InputError(f"n_harmonics must be >= 1, got {self.n_harmonics}")

    @property
    def weights(self) -> dict:
        return {self.objective: 1.0} if isinstance(self.objective, str) else dict(self.objective)


class HoverProblem:
    """The hover-power NLP for one insect and spec; built once, solved many times.

    Parameters
    ----------
    insect : Insect
        Default: the Table 5.1 hawkmoth with one mode (a₁ = −0.55 √g·cm, ζ = 0.01).
    spec : HoverSpec
    intervals : int
        Collocation intervals N over one wingbeat.
    degree : int
        Collocation degree d (Legendre–Gauss–Radau).
    ipopt_options : dict, optional
        Extra nlpsol/Ipopt options.
    compiled : bool
        Use C-compiled NLP functions, cached on disk (:mod:`flapopt.ocp.compiled`).

    Notes
    -----
    Fixed parameters ``c`` of every solve: (weight N, flapping frequency Hz, ζ).
    """

    C_NAMES = ("weight_N", "frequency_hz", "damping_ratio")

    def __init__(self, insect: Insect | None = None, spec: HoverSpec | None = None, *,
                 intervals: int = 40, degree: int = 3, ipopt_options: dict | None = None, compiled: bool = False):
        self.insect = insect or hawkmoth_ch5()
        self.spec = spec or HoverSpec()
        wing = self.insect.wing
        if self.spec.elastic and wing.modes is None:
            raise InputError("spec.elastic=True needs a wing with modes (e.g. presets.hawkmoth_ch5())")
        if not self.spec.elastic:
            wing = wing.rigid()
        self.model = WingModel(wing, self.insect.coefficients, added_mass=self.spec.added_mass)
        self.n_modes = self.model.n_modes
        self.ocp = self._ocp()
        self.nlp = CollocationNLP(self.ocp, intervals, CollocationScheme(degree), ipopt_options=ipopt_options,
                                  compiled=compiled)

    # -- problem definition --------------------------------------------------------------
    def _p_layout(self):
        s = self.spec
        names, lb, ub, scale = [], [], [], []
        A = s.amplitude_bound
        if s.family == "harmonic":
            names += ["roll_amplitude", "pitch_amplitude", "pitch_phase", "deviation_amplitude", "deviation_phase"]
            lb += [-A, -A, -4 * math.pi, -A, -4 * math.pi]
            ub += [A, A, 4 * math.pi, A, 4 * math.pi]
            scale += [1.0] * 5
        elif s.family == "fourier":
            for ang in ("roll", "pitch", "deviation"):
                names.append(f"{ang}_mean")
                for k in range(1, s.n_harmonics + 1):
                    names += [f"{ang}_cos{k}", f"{ang}_sin{k}"]
            lb += [-A] * len(names)
            ub += [A] * len(names)
            scale += [1.0] * len(names)
        if self.n_modes and s.optimise_natural_frequency:
            names.append("natural_frequency")
            lo, hi = s.natural_frequency_bounds_hz
            lb.append(2 * math.pi * lo)
            ub.append(2 * math.pi * hi)
            scale.append(W_REF)
        if "peak" in s.weights:
            names.append("peak_power")
            lb.append(0.0)
            ub.append(np.inf)
            scale.append(P_REF)
        return names, np.array(lb), np.array(ub), np.array(scale)

    def _angles(self, t, x, p, freq):
        """(θ, θ̇, θ̈) at time t from the family's parameters or states."""
        s = self.spec
        if s.family == "free":
            return x[0:3], x[3:6], x[6:9]
        if s.family == "harmonic":
            kin = Kinematics(Harmonic(p[0], 0.0, freq), Harmonic(p[1], p[2], freq), Harmonic(p[3], p[4], freq), 1.0)
        else:
            K = s.n_harmonics
            prof = []
            for i in range(3):
                o = i * (2 * K + 1)
                cos = [p[o + 1 + 2 * k] for k in range(K)]
                sin = [p[o + 2 + 2 * k] for k in range(K)]
                if i == 0:
                    cos[0] = 0.0  # pin the time origin: roll ∝ sin ωt at first order
                prof.append(Fourier(cos, sin, freq, p[o]))
            kin = Kinematics(*prof, frequency=1.0)
        return kin.symbolic(t)

    def _ocp(self) -> OCP:
        s, n = self.spec, self.n_modes
        names, lbp, ubp, pscale = self._p_layout()
        self.p_names = names
        n_ang = 9 if s.family == "free" else 0
        nx = n_ang + 2 * n
        nu = 3 if s.family == "free" else 0
        t = ca.SX.sym("t")
        x, u = ca.SX.sym("x", nx), ca.SX.sym("u", nu)
        p, c = ca.SX.sym("p", len(names)), ca.SX.sym("c", 3)
        freq, zeta = c[1], c[2]
        th, dth, ddth = self._angles(t, x, p, freq)
        w0, _ = self.model.modal_parameters()
        if n and s.optimise_natural_frequency:
            wn = p[names.index("natural_frequency")] * ca.DM(w0 / w0[0])
        else:
            wn = ca.DM(w0)
        q, dq = x[n_ang:n_ang + n], x[n_ang + n:]
        out = self.model.function(theta=th, dtheta=dth, ddtheta=ddth, q=q, dq=dq, omega_n=wn,
                                  zeta=ca.repmat(zeta, n, 1))
        P = out["p_total"]
        f_up = ca.dot(out["force_inertial"], ca.DM(UP_INERTIAL))
        xdot = []
        if s.family == "free":
            xdot += [dth, ddth, u]
        if n:
            xdot += [dq, out["ddq"]]
        dyn = ca.Function("dyn", [t, x, u, p, c], [ca.vertcat(*xdot) if xdot else ca.SX(0, 1)])
        drive = -P
        sp = s.smoothing_W
        pos = 0.5 * (drive + ca.sqrt(drive * drive + sp * sp))  # smooth max(drive, 0)
        integrands = ca.Function("L", [t, x, u, p, c], [ca.vertcat(P * P, f_up, pos, P)])
        I = ca.SX.sym("I", 4)
        T = ca.SX.sym("T")
        terms = {"rms": I[0] / T / P_REF**2, "mean_positive": I[2] / T / P_REF}
        if "peak" in s.weights:
            terms["peak"] = p[names.index("peak_power")] / P_REF
        J = sum(wt * terms[k] for k, wt in s.weights.items())
        objective = ca.Function("J", [I, p, c, T], [J])
        constraints = ca.Function("h", [I, p, c, T], [2.0 * I[1] / T / c[0] - 1.0])
        period = ca.Function("T", [p, c], [1.0 / c[1]])
        path, lbg, ubg = None, None, None
        if "peak" in s.weights:
            pk = p[names.index("peak_power")]
            path = ca.Function("path", [t, x, u, p, c], [ca.vertcat(P - pk, -P - pk)])
            lbg, ubg = np.full(2, -np.inf), np.zeros(2)
        xscale = np.r_[np.ones(3), np.full(3, 200.0), np.full(3, 5e4)][:n_ang]
        xscale = np.r_[xscale, np.full(n, Q_REF), np.full(n, Q_REF * 300)]
        lbx = ubx = lbu = ubu = None
        if s.family == "free":
            A, Rb, Ab = s.amplitude_bound, s.rate_bound, s.acceleration_bound
            lbx = np.r_[[-A] * 3, [-Rb] * 3, [-Ab] * 3, [-np.inf] * (2 * n)]
            ubx = -lbx
            lbu, ubu = np.full(3, -s.jerk_bound), np.full(3, s.jerk_bound)
        return OCP(nx=nx, nu=nu, dynamics=dyn, integrands=integrands, objective=objective,
                   constraints=constraints, period=period, p_names=names, c_names=self.C_NAMES,
                   lbh=np.zeros(1), ubh=np.zeros(1), lbp=lbp, ubp=ubp, x_scale=xscale,
                   u_scale=np.full(nu, 1e7), p_scale=pscale, path=path, lbg=lbg, ubg=ubg, lbx=lbx, ubx=ubx,
                   lbu=lbu, ubu=ubu)

    # -- helpers -----------------------------------------------------------------------------
    def fixed(self, *, body_mass: float | None = None, frequency_hz: float | None = None,
              damping_ratio: float | None = None) -> np.ndarray:
        """The fixed parameter vector c = (weight N, f Hz, ζ) with the insect's defaults."""
        m = self.insect.body_mass if body_mass is None else body_mass
        f = self.insect.frequency if frequency_hz is None else frequency_hz
        z = (self.insect.wing.modes.damping_ratio[0] if self.insect.wing.modes is not None else 0.0) \
            if damping_ratio is None else damping_ratio
        for name, v in (("body_mass", m), ("frequency_hz", f)):
            if not (math.isfinite(v) and v > 0):
                raise InputError(f"{name} must be finite and > 0, got {v!r}")
        if not (math.isfinite(z) and z >= 0):
            raise InputError(f"damping_ratio must be finite and >= 0, got {z!r}")
        return np.array([m * G, f, z])

    def start(self, *, roll_amplitude=60 * DEG, pitch_amplitude=45 * DEG, pitch_phase=math.pi / 2,
              deviation_amplitude=0.0, deviation_phase=0.0, natural_frequency=2 * math.pi * 100.0,
              c=None, periodic_states: bool = True) -> np.ndarray:
        """Decision vector from harmonic kinematics (rad) and ω₁ (rad/s).

        Modal states come from the periodic steady state of these kinematics
        (``periodic_states=True``: the collocation equations solved for the states, one sparse
        linear solve, see :meth:`CollocationNLP.consistent_states`) or start at zero.
        """
        s = self.spec
        vals = {"roll_amplitude": roll_amplitude, "pitch_amplitude": pitch_amplitude, "pitch_phase": pitch_phase,
                "deviation_amplitude": deviation_amplitude, "deviation_phase": deviation_phase,
                "natural_frequency": natural_frequency, "peak_power": 2 * P_REF}
        if s.family == "fourier":
            for ang, (A, ph) in zip(("roll", "pitch", "deviation"),
                                    ((roll_amplitude, 0.0), (pitch_amplitude, pitch_phase),
                                     (deviation_amplitude, deviation_phase)), strict=True):
                vals[f"{ang}_mean"] = 0.0
                for k in range(1, s.n_harmonics + 1):
                    vals[f"{ang}_cos{k}"] = A * math.sin(ph) if k == 1 else 0.0
                    vals[f"{ang}_sin{k}"] = A * math.cos(ph) if k == 1 else 0.0
        p0 = np.array([vals[k] for k in self.p_names])
        c = self.fixed() if c is None else c
        kin = Kinematics.harmonic(roll_amplitude=roll_amplitude, pitch_amplitude=pitch_amplitude,
                                  pitch_phase=pitch_phase, deviation_amplitude=deviation_amplitude,
                                  deviation_phase=deviation_phase, frequency=float(c[1]))
        free = s.family == "free"
        x_of_t = self._state_guess(kin, natural_frequency, float(c[2]), periodic_states and free)
        u_of_t = (lambda tt: np.zeros((len(tt), 3))) if free else None
        w = self.nlp.initial_guess(p0, x_of_t, u_of_t, c)
        if periodic_states and not free and self.n_modes:
            w = self.nlp.consistent_states(w, c)
        return w

    def _state_guess(self, kin: Kinematics, omega1: float, zeta: float, periodic: bool = True):
        from flapopt.analysis.simulate import integrate, periodic_steady_state

        n = self.n_modes
        per = None
        if n and periodic:
            w0, _ = self.model.modal_parameters()
            wn = omega1 * w0 / w0[0] if self.spec.optimise_natural_frequency else w0
            try:
                per = periodic_steady_state(self.model, kin, omega_n=wn, zeta=zeta)
            except InputError:
                per = None

        def x_of_t(tt):
            parts = []
            if self.spec.family == "free":
                k = kin.evaluate(tt)
                parts += [k["angles"], k["rates"], k["accels"]]
            if n:
                if per is None:
                    parts.append(np.zeros((len(tt), 2 * n)))
                else:
                    order = np.argsort(tt)
                    xs = np.empty((len(tt), 2 * n))
                    tt_sorted = np.asarray(tt)[order]
                    xs[order] = integrate(self.model, kin, per.x0, np.r_[0.0, tt_sorted],
                                          omega_n=wn, zeta=zeta)[1:]
                    parts.append(xs)
            return np.hstack(parts) if parts else np.zeros((len(tt), 0))

        return x_of_t

    def wing_at(self, parameters: dict, c):
        """The wing with the solution's ω₁ (all modes scaled with it, ω ∝ √E) and ζ = c[2]."""
        wing = self.model.wing
        if not self.n_modes:
            return wing
        w0, _ = self.model.modal_parameters()
        w1 = parameters.get("natural_frequency", w0[0])
        return wing.with_modes(wing.modes.with_natural_frequency(w1 * w0 / w0[0]).with_damping_ratio(float(c[2])))

    def kinematics_of(self, parameters: dict, frequency_hz: float) -> Kinematics | None:
        """The optimal kinematics as a :class:`Kinematics` (harmonic/fourier families)."""
        s = self.spec
        P = parameters
        if s.family == "harmonic":
            return Kinematics.harmonic(roll_amplitude=P["roll_amplitude"], pitch_amplitude=P["pitch_amplitude"],
                                       pitch_phase=P["pitch_phase"], deviation_amplitude=P["deviation_amplitude"],
                                       deviation_phase=P["deviation_phase"], frequency=frequency_hz)
        if s.family == "fourier":
            prof = []
            for i, ang in enumerate(("roll", "pitch", "deviation")):
                cos = [P[f"{ang}_cos{k}"] for k in range(1, s.n_harmonics + 1)]
                sin = [P[f"{ang}_sin{k}"] for k in range(1, s.n_harmonics + 1)]
                if i == 0:
                    cos[0] = 0.0
                prof.append(Fourier(cos, sin, frequency_hz, P[f"{ang}_mean"]))
            return Kinematics(*prof, frequency=frequency_hz)
        return None


# --------------------------------------------------------------------------------------
# Solving and summarising
# --------------------------------------------------------------------------------------


def canonical_harmonic(P: dict) -> dict:
    """Equivalent harmonic parameters with α₀, β₀, γ₀ ≥ 0 and phases in [0, 2π).

    α₀ < 0 is a half-period time shift (all other phases − π); β₀ < 0 or γ₀ < 0 is a phase + π.
    """
    P = dict(P)
    if "roll_amplitude" not in P:
        return P
    if P["roll_amplitude"] < 0:
        P["roll_amplitude"] = -P["roll_amplitude"]
        P["pitch_phase"] -= math.pi
        P["deviation_phase"] -= math.pi
    for amp, ph in (("pitch_amplitude", "pitch_phase"), ("deviation_amplitude", "deviation_phase")):
        if P[amp] < 0:
            P[amp] = -P[amp]
            P[ph] += math.pi
        P[ph] = P[ph] % (2 * math.pi)
    if abs(P["deviation_amplitude"]) < 1e-6:  # the phase of a vanishing deviation is meaningless
        P["deviation_phase"] = 0.0
    return P


def _hz(w):
    return w / (2 * math.pi)


def solve_hover(problem: HoverProblem, w0: np.ndarray, c: np.ndarray, *, natural_frequency: float | None = None,
                warm=None, max_iter: int | None = None):
    """One solve; ``natural_frequency`` (rad/s) fixes ω₁ through its bounds; ``warm`` = previous result."""
    lbp, ubp = np.array(problem.ocp.lbp, float), np.array(problem.ocp.ubp, float)
    if natural_frequency is not None and "natural_frequency" in problem.p_names:
        i = problem.p_names.index("natural_frequency")
        lbp[i] = ubp[i] = natural_frequency
    kw = {}
    if warm is not None and warm.lam_x is not None:
        kw = {"lam_x0": warm.lam_x, "lam_g0": warm.lam_g}
    return problem.nlp.solve(w0, c, lbp=lbp, ubp=ubp, max_iter=max_iter, **kw)


def floquet_collocation(problem: HoverProblem, result, c) -> float:
    """max |Floquet multiplier| of the collocated modal dynamics (0 for a rigid wing)."""
    if problem.n_modes == 0 or not np.all(np.isfinite(result.x)):
        return 0.0
    return float(np.abs(np.linalg.eigvals(problem.nlp.monodromy(result.x, c))).max())


def summarise(problem: HoverProblem, result, c, *, n_times: int = 1000) -> dict:
    """The seed's numbers at an optimum, re-evaluated independently in the time domain.

    The optimal kinematics and ω₁ are re-simulated by :func:`flapopt.analysis.wingbeat.evaluate_wingbeat`
    (CVODES periodic steady state, 1000 samples), so power, Λ, lift and Floquet multipliers do
    not come from the NLP's own quadrature. Harmonic/Fourier families only.
    """
    from flapopt.analysis.wingbeat import evaluate_wingbeat

    P = canonical_harmonic(result.parameters) if problem.spec.family == "harmonic" else result.parameters
    f = float(c[1])
    kin = problem.kinematics_of(P, f)
    wing = problem.wing_at(P, c)
    body_mass = float(c[0]) / G
    wb = evaluate_wingbeat(wing, kin, problem.insect.coefficients, body_mass=body_mass, n_times=n_times,
                           added_mass=problem.spec.added_mass)
    s = wb.summary
    out = {
        "status": result.status,
        "objective": result.objective,
        "power_rms_W": s["power_rms_W"],
        "power_rms_rigid_W": s["power_rms_rigid_W"],
        "compliance_ratio": s["compliance_ratio"],
        "peak_power_per_mass_W_per_kg": s["peak_power_per_mass_W_per_kg"],
        "mean_positive_power_W": s["mean_positive_power_W"],
        "lift_to_weight": s["lift_to_weight"],
        "lift_constraint_residual": float(result.outputs.get("max_constraint_violation", np.nan)),
        "floquet_max_abs": s.get("floquet_max_abs", 0.0),
        "floquet_max_abs_collocation": floquet_collocation(problem, result, c),
        "power_rms_nlp_W": math.sqrt(max(result.outputs["integrals"][0] / result.outputs["period_s"], 0.0)),
    }
    if problem.spec.family == "harmonic":
        out.update({
            "roll_amplitude_deg": math.degrees(P["roll_amplitude"]),
            "pitch_amplitude_deg": math.degrees(P["pitch_amplitude"]),
            "pitch_phase_rad": P["pitch_phase"],
            "deviation_amplitude_deg": math.degrees(P["deviation_amplitude"]),
            "deviation_phase_rad": P["deviation_phase"],
        })
    if problem.n_modes:
        out["natural_frequency_hz"] = _hz(P.get("natural_frequency", problem.model.modal_parameters()[0][0]))
    return out


def sweep_natural_frequency(problem: HoverProblem, base, c, grid_hz, *, reoptimise: bool = True,
                            with_summary: bool = True) -> list[dict]:
    """P_RMS and Λ versus ω₁ (Fig. 5.6).

    ``reoptimise=False``: kinematics held at ``base`` (a solve result), the wingbeat re-evaluated
    at each ω₁; ``reoptimise=True``: kinematics re-optimised at each ω₁ with ω₁ fixed, a
    warm-started continuation (primal and dual) from the optimum outwards in both
    directions, so the sweep stays on the optimum's branch.

    Returns
    -------
    list of dicts (sorted by ω₁): ``natural_frequency_hz``, ``power_rms_W``, ``compliance_ratio``,
    ``floquet_max_abs``, ``success``, ``solve_s``.
    """
    grid = np.sort(np.asarray(grid_hz, float))
    rows = []
    if not reoptimise:
        for f1 in grid:
            P = dict(base.parameters)
            P["natural_frequency"] = 2 * math.pi * f1
            fake = dataclasses.replace(base, parameters=P)
            s = summarise(problem, fake, c, n_times=400)
            rows.append({"natural_frequency_hz": float(f1), "power_rms_W": s["power_rms_W"],
                         "compliance_ratio": s["compliance_ratio"], "floquet_max_abs": s["floquet_max_abs"],
                         "success": True, "solve_s": 0.0})
        return rows
    f_opt = _hz(base.parameters["natural_frequency"])
    up = [f for f in grid if f >= f_opt]
    down = [f for f in grid[::-1] if f < f_opt]
    for branch in (up, down):
        prev = base
        for f1 in branch:
            res = solve_hover(problem, prev.x, c, natural_frequency=2 * math.pi * f1, warm=prev)
            row = {"natural_frequency_hz": float(f1), "success": res.success,
                   "solve_s": res.timings.get("solve_s", float("nan")), "iterations": res.iterations,
                   "objective": res.objective}
            if res.success:
                prev = res
                row["power_rms_W"] = math.sqrt(res.outputs["integrals"][0] / res.outputs["period_s"])
                row["floquet_max_abs"] = floquet_collocation(problem, res, c)
                if with_summary:
                    row["compliance_ratio"] = summarise(problem, res, c, n_times=400)["compliance_ratio"]
            rows.append(row)
    rows.sort(key=lambda r: r["natural_frequency_hz"])
    return rows


def sweep_fixed(problem: HoverProblem, base, c, name: str, values) -> list[dict]:
    """Re-optimise along a fixed parameter (``"frequency_hz"``, ``"body_mass"`` or ``"damping_ratio"``).

    Warm-started continuation outwards from the value in ``c`` (where ``base`` was solved), both
    directions, so the solutions stay on the base optimum's branch. Rows: the value, success,
    objective, P_RMS (NLP quadrature), ω₁ (Hz, elastic wings), Floquet max |μ|, solve time.
    """
    index = {"body_mass": 0, "frequency_hz": 1, "damping_ratio": 2}
    if name not in index:
        raise InputError(f"name must be one of {', '.join(index)}, got {name!r}")
    c0 = np.asarray(c, float)
    here = c0[0] / G if name == "body_mass" else c0[index[name]]
    vals = np.sort(np.asarray(values, float))
    rows = []
    for branch in ([v for v in vals if v >= here], [v for v in vals[::-1] if v < here]):
        prev = base
        for v in branch:
            ci = c0.copy()
            ci[index[name]] = v * G if name == "body_mass" else v
            res = solve_hover(problem, prev.x, ci, warm=prev)
            row = {name: float(v), "success": res.success, "objective": res.objective,
                   "solve_s": res.timings.get("solve_s", float("nan")), "iterations": res.iterations}
            if res.success:
                prev = res
                row["power_rms_W"] = math.sqrt(max(res.outputs["integrals"][0], 0.0) / res.outputs["period_s"])
                row["floquet_max_abs"] = floquet_collocation(problem, res, ci)
                if "natural_frequency" in res.parameters:
                    row["natural_frequency_hz"] = _hz(res.parameters["natural_frequency"])
                row["parameters"] = canonical_harmonic(res.parameters)
            rows.append(row)
    rows.sort(key=lambda r: r[name])
    return rows


def epsilon_constraint(problem: HoverProblem, base, c, name: str, bounds) -> list[dict]:
    """Pareto front of (objective, |p_name|) by the ε-constraint method.

    For each ε in ``bounds`` the static variable ``name`` (e.g. ``"pitch_amplitude"``, rad, or
    ``"natural_frequency"``, rad/s) is bounded by |·| ≤ ε and the problem re-solved, warm-started
    from the previous ε in decreasing order (tightening from the unconstrained optimum ``base``).
    """
    if name not in problem.p_names:
        raise InputError(f"name must be one of {', '.join(problem.p_names)}, got {name!r}")
    i = problem.p_names.index(name)
    rows, prev = [], base
    for eps in sorted(np.asarray(bounds, float), reverse=True):
        lbp, ubp = np.array(problem.ocp.lbp, float), np.array(problem.ocp.ubp, float)
        ubp[i] = min(ubp[i], eps)
        lbp[i] = max(lbp[i], -eps) if lbp[i] < 0 else lbp[i]
        x0 = prev.x.copy()
        x0[i] = np.clip(x0[i], lbp[i] / problem.ocp.p_scale[i], ubp[i] / problem.ocp.p_scale[i])
        res = problem.nlp.solve(x0, c, lbp=lbp, ubp=ubp, lam_x0=prev.lam_x, lam_g0=prev.lam_g)
        row = {"epsilon": float(eps), "success": res.success, "objective": res.objective}
        if res.success:
            prev = res
            row["power_rms_W"] = math.sqrt(max(res.outputs["integrals"][0], 0.0) / res.outputs["period_s"])
            row["value"] = res.parameters[name]
            row["floquet_max_abs"] = floquet_collocation(problem, res, c)
        rows.append(row)
    return rows
