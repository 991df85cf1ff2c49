"""Blade-element (quasi-steady) aerodynamics of a rigid flapping wing, seed §4.1.5.

One CasADi implementation (:func:`aero_loads`) serves numeric evaluation, simulation and
NLPs. Because the flow angle is the same at every span station (the velocity of the
reference line is ``r Ω × e_y``, Eq. 4.14), every span integral factors out of the time
loop into the :class:`ShapeIntegrals` of the planform (exact Beta-function values for
the semi-ellipse, QUADPACK otherwise). :func:`blade_element_loads` is an independent,
explicit strip-by-strip numpy sum kept as a cross-check.

Sign decisions (``docs/conventions.md``):

* drag acts *along the relative flow*, i.e. against the wing's motion through the air
  (the seed's Eq. 4.20–4.21 as printed put it along the motion; the printed force is the
  negative of the physical one);
* ``x_le <= x_te`` (see :mod:`flapopt.model.wing`), so Eq. 4.27 is a damping;
* Eq. 4.28–4.29: the extra factor r is dropped (a_z already contains r);
* Eq. 4.32: the translational part of λ_w enters with + sign (the seed's − makes the
  added pitch inertia negative for a large offset x_s).
* Eq. 4.15: the added mass sits at the mid-chord point (x_m, r, 0), whose normal acceleration is
  r(Ω̇_x + Ω_yΩ_z) − x_m Ω̇_y + x_m Ω_xΩ_z. The seed keeps −x_m Ω̇_y and drops the centripetal
  x_m Ω_xΩ_z (zero on the mid-chord axis x_m = 0, not for an offset axis); ``centripetal_added_mass=True``
  adds it, the default keeps the seed's form (``docs/conventions.md``).

Near stroke reversal the relative speed V → 0 and atan2/√ lose their derivatives. The
loads are written without the angle (C_L V² = 2 C_L,max u_t u_n, etc.), and the
remaining 1/V and |·| are regularised with a speed ``eps`` (rad/s, default 1e-6) that
changes values by O(eps²/V²): smooth everywhere, exact to round-off away from reversal.
"""

from __future__ import annotations

import dataclasses
import math

import casadi as ca
import numpy as np

from flapopt.errors import check_finite, check_positive
from flapopt.model.wing import Planform, SemiEllipse


@dataclasses.dataclass(frozen=True)
class AeroCoefficients:
    """Aerodynamic coefficients of Table 4.1 (Whitney & Wood) and the fluid density.

    Parameters
    ----------
    lift_max : C_L,max (-)
    drag_max : C_D,max (-)
    drag_min : C_D,0 (-)
    rotational_damping : C_rd (-)
    fluid_density : ρ_f (kg/m³)
    """

    lift_max: float = 1.8
    drag_max: float = 3.4
    drag_min: float = 0.4
    rotational_damping: float = 5.0
    fluid_density: float = 1.29

    def __post_init__(self):
        for f in dataclasses.fields(self):
            check_finite(f.name, getattr(self, f.name))
        check_positive("fluid_density", self.fluid_density, allow_zero=True)
        check_positive("rotational_damping", self.rotational_damping, allow_zero=True)

    def vacuum(self) -> AeroCoefficients:
        return dataclasses.replace(self, fluid_density=0.0)


@dataclasses.dataclass(frozen=True)
class ShapeIntegrals:
    """Span integrals of the planform that the factorised loads need (SI, powers of m).

    Attributes
    ----------
    r2c, r3c : ∫ r² c dr, ∫ r³ c dr (forces, roll/yaw moments)
    r2c_xle, r2c2 : ∫ r² c x_le dr, ∫ r² c² dr (pitch moment at the centre of pressure)
    rot_damp : ∫ (|x_te| x_te³ − |x_le| x_le³) dr (Eq. 4.27; ≥ 0)
    am_z1, am_z2 : ∫ r (π/4) c² dr, ∫ r² (π/4) c² dr (added mass, Eq. 4.30 / ρ_f)
    am_zw0, am_zw1 : ∫ −(π/4) c² x_m dr, ∫ −(π/4) c² x_m r dr (Eq. 4.31 / ρ_f; x_m mid-chord)
    am_w : ∫ [(π/4) c² x_m² + (π/128) c⁴] dr (Eq. 4.32 / ρ_f, sign corrected)
    am_wt : ∫ (π/4) c² x_m² dr (the translational part of am_w: the centripetal term's pitch moment)
    """

    r2c: float
    r3c: float
    r2c_xle: float
    r2c2: float
    rot_damp: float
    am_z1: float
    am_z2: float
    am_zw0: float
    am_zw1: float
    am_w: float
    am_wt: float

    @classmethod
    def from_planform(cls, p: Planform) -> ShapeIntegrals:
        q = math.pi / 4.0
        xl, xt, xm, c = p.leading_edge, p.trailing_edge, p.mid_chord, p.chord
        rot = p.integrate(lambda r: np.abs(xt(r)) * xt(r) ** 3 - np.abs(xl(r)) * xl(r) ** 3)
        if isinstance(p, SemiEllipse):
            xs, M = p.offset_x, p.chord_moment
            return cls(
                r2c=M(2, 1), r3c=M(3, 1),
                r2c_xle=xs * M(2, 1) - 0.5 * M(2, 2), r2c2=M(2, 2), rot_damp=rot,
                am_z1=q * M(1, 2), am_z2=q * M(2, 2),
                am_zw0=-q * xs * M(0, 2), am_zw1=-q * xs * M(1, 2),
                am_w=q * xs**2 * M(0, 2) + math.pi / 128.0 * M(0, 4), am_wt=q * xs**2 * M(0, 2),
            )
        integ = p.integrate
        return cls(
            r2c=integ(lambda r: r**2 * c(r)), r3c=integ(lambda r: r**3 * c(r)),
            r2c_xle=integ(lambda r: r**2 * c(r) * xl(r)), r2c2=integ(lambda r: r**2 * c(r) ** 2),
            rot_damp=rot,
            am_z1=q * integ(lambda r: r * c(r) ** 2), am_z2=q * integ(lambda r: r**2 * c(r) ** 2),
            am_zw0=-q * integ(lambda r: c(r) ** 2 * xm(r)), am_zw1=-q * integ(lambda r: r * c(r) ** 2 * xm(r)),
            am_w=integ(lambda r: q * c(r) ** 2 * xm(r) ** 2 + math.pi / 128.0 * c(r) ** 4),
            am_wt=integ(lambda r: q * c(r) ** 2 * xm(r) ** 2),
        )


def _flow(omega):
    """Relative-flow components per unit span, (u_t, u_n) = (ω_z, −ω_x) (Eq. 4.14, 4.16)."""
    return omega[2], -omega[0]


def angle_of_attack(omega):
    """AoA = atan2(−ω_x, ω_z) (Eq. 4.16, with atan2 as the seed's Matlab code)."""
    ut, un = _flow(omega)
    return ca.atan2(un, ut)


def aero_loads(omega, omega_dot, shape: ShapeIntegrals, coeffs: AeroCoefficients, *,
               added_mass: bool = True, rotational_damping: bool = True, eps: float = 1e-6,
               centripetal_added_mass: bool = False):
    """Aerodynamic force and moment about O on one wing, wing frame (Eq. 4.17–4.34).

    Parameters
    ----------
    omega, omega_dot : (3,)
        Ω and Ω̇ in wing coordinates (rad/s, rad/s²).
    shape : ShapeIntegrals
    coeffs : AeroCoefficients
    added_mass, rotational_damping : bool
        Switch the added-mass (4.28–4.32) and rotational-damping (4.26–4.27) terms.
    eps : float
        Regularisation speed (rad/s) for 1/V and |·| at stroke reversal.
    centripetal_added_mass : bool
        Add x_m Ω_xΩ_z to the mid-chord point's normal acceleration (the full acceleration of the
        point; module docstring). False: the seed's Eq. 4.15 form.

    Returns
    -------
    force_wing, moment_wing : (3,) CasADi expressions (N, N·m).
    """
    rho = coeffs.fluid_density
    ut, un = _flow(omega)
    v2 = ut * ut + un * un
    v_eps = ca.sqrt(v2 + eps * eps)
    # C_L V² and C_D V² without the angle (Eq. 4.18–4.19 with sin 2a, cos 2a expanded)
    cl_v2 = 2.0 * coeffs.lift_max * ut * un
    d_mean = 0.5 * (coeffs.drag_max + coeffs.drag_min)
    d_amp = 0.5 * (coeffs.drag_max - coeffs.drag_min)
    cd_v2 = d_mean * v2 - d_amp * (ut * ut - un * un)
    # along-chord and normal load per (½ ρ r² c dr): drag along the flow, lift normal to it
    nx = (cd_v2 * ut - cl_v2 * un) / v_eps
    nz = (cd_v2 * un + cl_v2 * ut) / v_eps
    half_rho = 0.5 * rho
    fx = half_rho * shape.r2c * nx
    fz = half_rho * shape.r2c * nz
    mx = half_rho * shape.r3c * nz
    mz = -half_rho * shape.r3c * nx
    # centre of pressure x_cp = x_le + c |AoA|/4 (Eq. 4.24–4.25): |AoA| = atan2(|u_n|, u_t)
    abs_aoa = ca.atan2(ca.sqrt(un * un + eps * eps), ut)
    my = -half_rho * nz * (shape.r2c_xle + 0.25 * abs_aoa * shape.r2c2)
    if rotational_damping:
        wy = omega[1]
        my = my - rho * coeffs.rotational_damping / 8.0 * wy * ca.sqrt(wy * wy + eps * eps) * shape.rot_damp
    if added_mass:
        az_r = omega[1] * omega[2] + omega_dot[0]  # a_z / r of Eq. 4.15
        wy_dot = omega_dot[1]
        fz = fz - rho * (az_r * shape.am_z1 + wy_dot * shape.am_zw0)
        mx = mx - rho * (az_r * shape.am_z2 + wy_dot * shape.am_zw1)
        my = my - rho * (az_r * shape.am_zw1 + wy_dot * shape.am_w)
        if centripetal_added_mass:  # a_z += x_m Ω_x Ω_z: enters where −x_m Ω̇_y does, with the opposite sign
            wxz = omega[0] * omega[2]
            fz = fz + rho * wxz * shape.am_zw0
            mx = mx + rho * wxz * shape.am_zw1
            my = my + rho * wxz * shape.am_wt
    force = ca.vertcat(fx, 0.0 * fx, fz)
    moment = ca.vertcat(mx, my, mz)
    return force, moment


def aero_power(moment_wing, omega):
    """P_aero = M_aero · Ω (Eq. 5.2), W. Negative when the air takes energy from the wing."""
    return ca.dot(moment_wing, omega)


# --------------------------------------------------------------------------------------
# Independent cross-check: explicit blade-element sum (numpy)
# --------------------------------------------------------------------------------------


def blade_element_loads(planform: Planform, coeffs: AeroCoefficients, omega: np.ndarray,
                        omega_dot: np.ndarray, *, n_elements: int = 1000, added_mass: bool = True,
                        rotational_damping: bool = True,
                        centripetal_added_mass: bool = False) -> tuple[np.ndarray, np.ndarray]:
    """Strip-by-strip sum of the same blade-element model, numpy only.

    Each of ``n_elements`` strips (equal steps in θ with r = R sin θ, midpoints, so the
    rounded tip is resolved) gets its own velocity ``Ω × (0, r, 0)``, its own
    AoA = atan2 of its flow, its coefficients, the force at its centre of pressure and
    its damping and added-mass loads; moments are ``p × dF`` summed over strips.

    Parameters
    ----------
    omega, omega_dot : (N, 3) wing-frame Ω, Ω̇.

    Returns
    -------
    force_wing, moment_wing : (N, 3)
    """
    omega = np.atleast_2d(np.asarray(omega, float))
    omega_dot = np.atleast_2d(np.asarray(omega_dot, float))
    R = planform.span
    th_edges = np.linspace(0.0, 0.5 * np.pi, n_elements + 1)
    th = 0.5 * (th_edges[1:] + th_edges[:-1])
    r = R * np.sin(th)
    dr = R * np.cos(th) * np.diff(th_edges)
    c = planform.chord(r)
    xle = planform.leading_edge(r)
    xte = planform.trailing_edge(r)
    xm = planform.mid_chord(r)
    rho = coeffs.fluid_density
    force = np.zeros((omega.shape[0], 3))
    moment = np.zeros((omega.shape[0], 3))
    for i, (w, wd) in enumerate(zip(omega, omega_dot, strict=True)):
        # velocity of each strip's reference point (0, r, 0): V = Ω × r e_y (Eq. 4.14)
        vel = np.cross(w, np.stack([np.zeros_like(r), r, np.zeros_like(r)], axis=1))
        flow = -vel  # air relative to the wing
        aoa = np.arctan2(flow[:, 2], flow[:, 0])
        v2 = flow[:, 0] ** 2 + flow[:, 2] ** 2
        cl = coeffs.lift_max * np.sin(2 * aoa)
        cd = 0.5 * (coeffs.drag_max + coeffs.drag_min) - 0.5 * (coeffs.drag_max - coeffs.drag_min) * np.cos(2 * aoa)
        q = 0.5 * rho * v2 * c * dr
        e_drag = np.stack([np.cos(aoa), np.zeros_like(aoa), np.sin(aoa)], axis=1)
        e_lift = np.stack([-np.sin(aoa), np.zeros_like(aoa), np.cos(aoa)], axis=1)
        dF = (q * cd)[:, None] * e_drag + (q * cl)[:, None] * e_lift
        xcp = xle + c * np.abs(aoa) / 4.0
        p = np.stack([xcp, r, np.zeros_like(r)], axis=1)
        dM = np.cross(p, dF)
        if rotational_damping:
            wy = w[1]
            dM[:, 1] += -rho * coeffs.rotational_damping / 8.0 * wy * abs(wy) * (
                np.abs(xte) * xte**3 - np.abs(xle) * xle**3) * dr
        if added_mass:
            lam = np.pi * rho * (c / 2.0) ** 2
            a_z = r * (w[1] * w[2] + wd[0])
            # normal acceleration of the mid-chord point, plate added mass there
            a_m = a_z - wd[1] * xm + (xm * w[0] * w[2] if centripetal_added_mass else 0.0)
            fz_am = -lam * a_m * dr
            dF_am = np.stack([np.zeros_like(r), np.zeros_like(r), fz_am], axis=1)
            dM_am = np.cross(np.stack([xm, r, np.zeros_like(r)], axis=1), dF_am)
            dM_am[:, 1] += -np.pi * rho / 8.0 * (c / 2.0) ** 4 * wd[1] * dr
            dF = dF + dF_am
            dM = dM + dM_am
        force[i] = dF.sum(axis=0)
        moment[i] = dM.sum(axis=0)
    return force, moment
