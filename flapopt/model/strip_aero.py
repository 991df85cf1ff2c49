"""Blade-element loads of a wing whose hinge moves: strip by strip, Gauss–Legendre over the span.

:func:`flapopt.model.aero.aero_loads` factors every span integral out of the time loop because, with
the hinge fixed, the velocity of the reference line is ``r Ω × e_y`` (Eq. 4.14): the flow angle is the
same at every span station. When the body moves (free flight), the hinge has its own velocity u₀ and
the velocity of the reference line at span station r is (wing frame)

    V(r) = u₀ + Ω × (x_ref e_x + r e_y),       x_ref = 0 in the seed (Eq. 4.14, the y axis),

so the flow angle varies along the span and the integrals no longer factor. Here each Gauss node is a
strip with its own flow, and the strip loads are *the same model* as :mod:`flapopt.model.aero`, with
its coefficients, its regularisation and its sign decisions (``docs/conventions.md``):

* relative flow per strip (u_t, u_n) = (−V_x, −V_z) (Eq. 4.14, 4.16); the spanwise component V_y is
  ignored, as blade-element theory ignores spanwise flow (§4.1.5);
* C_L V² = 2 C_L,max u_t u_n and C_D V² as a polynomial in u_t, u_n (Eq. 4.17–4.19 without the angle);
  drag along the relative flow, lift normal to it (the physical sign of Eq. 4.20–4.21);
* the normal force acts at x_cp = x_le + c |AoA| / 4 (Eq. 4.24–4.25), moments p × dF (Eq. 4.33);
* rotational damping (Eq. 4.26–4.27) depends on ω_y only, not on the translation: it is the exact
  :attr:`~flapopt.model.aero.ShapeIntegrals.rot_damp` of the planform;
* added mass (Eq. 4.28–4.32, sign of 4.32 corrected) from the normal acceleration of the reference
  line, which now includes the hinge's: a_z(r) = a₀,z + r (ω_y ω_z + ω̇_x), minus ω̇_y x_m at the
  mid-chord (Eq. 4.15 with the hinge acceleration a₀);
* 1/V and |·| regularised with the speed ε r at station r (ε in rad/s, as ``aero_loads``: there the
  strip speed is r·√(ω_x² + ω_z²), regularised to r·√(ω_x² + ω_z² + ε²)).

With u₀ = a₀ = 0 and x_ref = 0 every strip integrand is exactly the factorised one, so the only
difference from ``aero_loads`` is the quadrature error. The quadrature is Gauss–Legendre in θ with
r = R sin θ (the substitution of :meth:`flapopt.model.wing.Planform.integrate`): the semi-ellipse's
chord ~ √(R − r) becomes cos θ and the integrands are smooth, so the rule converges spectrally for the
pinned wing. With translation the flow angle can change sign along the span (u_n = 0 at one station):
the pitch-moment integrand has a kink there and convergence becomes algebraic (raise ``order``).
"""

from __future__ import annotations

import math

import casadi as ca
import numpy as np

from flapopt.errors import InputError, check_finite, check_int_range
from flapopt.model.aero import AeroCoefficients, ShapeIntegrals
from flapopt.model.wing import Planform

MAX_ORDER = 400


def span_nodes(planform: Planform, order: int) -> dict[str, np.ndarray]:
    """Gauss–Legendre nodes over the span in θ (r = R sin θ, θ ∈ [0, π/2]) and the strip data there.

    Parameters
    ----------
    planform : Planform
    order : int
        Number of nodes N (2 … 400).

    Returns
    -------
    dict of (N,) arrays: ``r`` (m), ``dr`` = R cos θ w (m, the weights: Σ f(r_i) dr_i ≈ ∫₀ᴿ f dr),
    ``chord``, ``leading_edge``, ``trailing_edge``, ``mid_chord`` (m).
    """
    check_int_range("order", order, 2, MAX_ORDER)
    x, w = np.polynomial.legendre.leggauss(int(order))
    th = 0.25 * math.pi * (x + 1.0)
    R = planform.span
    r = R * np.sin(th)
    dr = R * np.cos(th) * 0.25 * math.pi * w
    return {"r": r, "dr": dr, "chord": np.asarray(planform.chord(r), float),
            "leading_edge": np.asarray(planform.leading_edge(r), float),
            "trailing_edge": np.asarray(planform.trailing_edge(r), float),
            "mid_chord": np.asarray(planform.mid_chord(r), float)}


class StripAero:
    """Blade-element loads of one wing with a moving hinge, by Gauss–Legendre strips (module docstring).

    Parameters
    ----------
    planform : Planform
    coefficients : AeroCoefficients, optional
    order : int
        Gauss–Legendre nodes over the span (2 … 400), default 24.
    added_mass, rotational_damping : bool
        Switch the added-mass (Eq. 4.28–4.32) and rotational-damping (Eq. 4.26–4.27) terms.
    eps : float
        Regularisation (rad/s): the strip speed at station r is regularised with ε r, as in
        :func:`~flapopt.model.aero.aero_loads`.
    reference_x : float
        Chordwise position x_ref (m, wing frame) of the line whose velocity sets each strip's flow;
        0 is the seed's reference line, the y axis (Eq. 4.14).

    Attributes
    ----------
    nodes : dict
        :func:`span_nodes` of the planform.
    shape : ShapeIntegrals
        The planform's exact span integrals (the rotational damping uses ``rot_damp``).
    """

    def __init__(self, planform: Planform, coefficients: AeroCoefficients | None = None, *, order: int = 24,
                 added_mass: bool = True, rotational_damping: bool = True, eps: float = 1e-6,
                 reference_x: float = 0.0):
        if not isinstance(planform, Planform):
            raise InputError(f"planform must be a flapopt.model.wing.Planform, got {type(planform).__name__}")
        if coefficients is not None and not isinstance(coefficients, AeroCoefficients):
            raise InputError(f"coefficients must be an AeroCoefficients, got {type(coefficients).__name__}")
        check_finite("eps", eps, allow_symbolic=False)
        if not eps > 0:
            raise InputError(f"eps must be > 0 rad/s (the regularisation speed), got {eps!r}")
        check_finite("reference_x", reference_x, allow_symbolic=False)
        self.planform = planform
        self.coefficients = coefficients if coefficients is not None else AeroCoefficients()
        self.order = int(check_int_range("order", order, 2, MAX_ORDER))
        self.added_mass = bool(added_mass)
        self.rotational_damping = bool(rotational_damping)
        self.eps = float(eps)
        self.reference_x = float(reference_x)
        self.nodes = span_nodes(planform, self.order)
        self.shape = ShapeIntegrals.from_planform(planform)

    def loads(self, hinge_velocity_wing, hinge_acceleration_wing, omega_wing, omega_dot_wing):
        """Aerodynamic force and moment about the hinge, wing frame.

        Parameters
        ----------
        hinge_velocity_wing, hinge_acceleration_wing : (3,)
            Inertial velocity u₀ (m/s) and acceleration a₀ (m/s²) of the hinge O, wing components.
        omega_wing, omega_dot_wing : (3,)
            Inertial angular velocity Ω (rad/s) and its rate Ω̇ (rad/s²) of the wing, wing components.

        Returns
        -------
        force_wing, moment_wing : (3,) CasADi expressions (N, N·m) of the type of the inputs (SX/MX/DM).
        """
        u0, a0, om, omd = hinge_velocity_wing, hinge_acceleration_wing, omega_wing, omega_dot_wing
        nd, co = self.nodes, self.coefficients
        r, dr, c = ca.DM(nd["r"]), ca.DM(nd["dr"]), ca.DM(nd["chord"])
        x_le, x_m = ca.DM(nd["leading_edge"]), ca.DM(nd["mid_chord"])
        rho, eps, xr = co.fluid_density, self.eps, self.reference_x
        # relative flow of each strip: −V with V = u0 + Ω × (x_ref, r, 0)  (Eq. 4.14 with the hinge)
        ut = r * om[2] - u0[0]
        un = -r * om[0] - u0[2] + xr * om[1]
        v2 = ut * ut + un * un
        reg2 = (eps * r) ** 2
        v_eps = ca.sqrt(v2 + reg2)
        cl_v2 = 2.0 * co.lift_max * ut * un
        d_mean = 0.5 * (co.drag_max + co.drag_min)
        d_amp = 0.5 * (co.drag_max - co.drag_min)
        cd_v2 = d_mean * v2 - d_amp * (ut * ut - un * un)
        # strip loads per ½ρ c dr: drag along the flow, lift normal to it (conventions.md)
        q = 0.5 * rho * c * dr
        fx_i = q * (cd_v2 * ut - cl_v2 * un) / v_eps
        fz_i = q * (cd_v2 * un + cl_v2 * ut) / v_eps
        abs_aoa = ca.atan2(ca.sqrt(un * un + reg2), ut)
        x_cp = x_le + 0.25 * c * abs_aoa
        fx = ca.sum1(fx_i)
        fz = ca.sum1(fz_i)
        mx = ca.sum1(r * fz_i)
        my = -ca.sum1(x_cp * fz_i)
        mz = -ca.sum1(r * fx_i)
        if self.rotational_damping:
            wy = om[1]
            my = my - rho * co.rotational_damping / 8.0 * wy * ca.sqrt(wy * wy + eps * eps) * self.shape.rot_damp
        if self.added_mass:
            lam = 0.25 * math.pi * rho * c * c * dr  # λ_z dr (Eq. 4.30)
            a_z = a0[2] + r * (om[1] * om[2] + omd[0])  # reference-line normal acceleration (Eq. 4.15 + hinge)
            fz_am = -lam * (a_z - omd[1] * x_m)
            fz = fz + ca.sum1(fz_am)
            mx = mx + ca.sum1(r * fz_am)
            my = my - ca.sum1(x_m * fz_am) - math.pi * rho / 128.0 * omd[1] * ca.sum1(c**4 * dr)
        return ca.vertcat(fx, 0.0 * fx, fz), ca.vertcat(mx, my, mz)

    def function(self) -> ca.Function:
        """``Function('strip_aero', [u0, a0, omega, omega_dot], [force_wing, moment_wing])`` (SX inside)."""
        args = [ca.SX.sym(s, 3) for s in ("hinge_velocity_wing", "hinge_acceleration_wing", "omega_wing",
                                          "omega_dot_wing")]
        F, M = self.loads(*args)
        return ca.Function("strip_aero", args, [F, M],
                           ["hinge_velocity_wing", "hinge_acceleration_wing", "omega_wing", "omega_dot_wing"],
                           ["force_wing", "moment_wing"])


def strip_aero_loads(planform: Planform, coefficients: AeroCoefficients | None, hinge_velocity_wing,
                     hinge_acceleration_wing, omega_wing, omega_dot_wing, **options):
    """One-call form of :meth:`StripAero.loads` (``options`` as :class:`StripAero`)."""
    return StripAero(planform, coefficients, **options).loads(hinge_velocity_wing, hinge_acceleration_wing,
                                                              omega_wing, omega_dot_wing)
