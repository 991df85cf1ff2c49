"""Independent numpy computations for the free-flight tests (not the library's formulation).

* :func:`strip_loads` — explicit strip sum of the blade-element model for a wing with a moving hinge:
  each strip's velocity vector, its angle of attack (arctan2), C_L and C_D of Eq. 4.18–4.19, drag and lift
  unit vectors, the force at the centre of pressure, p × dF (as ``aero.blade_element_loads``, plus u₀, a₀).
* :func:`newton_euler` — the body + wings equations as Newton–Euler with the hinge reactions: each wing's
  linear momentum rate m_w a_cm and angular momentum rate about its moving hinge written out explicitly
  (R, Ṙ, R̈ from the elementary rotations, Ω from R Ṙᵀ), the modal equations by d'Alembert
  (∫ φ_k e_z · (a − g) dm + elastic + damping = 0), the fuselage's Newton and Euler equations about its
  centre of mass. The unknowns (v̇, ω̇, q̈) enter affinely (added mass too), so they are found by probing
  the residual with unit vectors and solving the linear system.
"""

from __future__ import annotations

import numpy as np

from flapopt.model.body import BODY_FROM_STROKE, SAGITTAL_MIRROR

SM = SAGITTAL_MIRROR


def _elem(kind, a):
    c, s = np.cos(a), np.sin(a)
    if kind == "x":
        return (np.array([[1, 0, 0], [0, c, s], [0, -s, c]]), np.array([[0, 0, 0], [0, -s, c], [0, -c, -s]]),
                np.array([[0, 0, 0], [0, -c, -s], [0, s, -c]]))
    if kind == "y":
        return (np.array([[c, 0, -s], [0, 1, 0], [s, 0, c]]), np.array([[-s, 0, -c], [0, 0, 0], [c, 0, -s]]),
                np.array([[-c, 0, s], [0, 0, 0], [-s, 0, -c]]))
    return (np.array([[c, s, 0], [-s, c, 0], [0, 0, 1]]), np.array([[-s, c, 0], [-c, -s, 0], [0, 0, 0]]),
            np.array([[-c, -s, 0], [s, -c, 0], [0, 0, 0]]))


def rotation_and_rates(th, dth, ddth):
    """R = R_z(γ) R_y(β) R_x(α) and its first two time derivatives (numpy, product rule)."""
    parts = []
    for kind, a, da, dda in zip("xyz", th, dth, ddth, strict=True):
        M, M1, M2 = _elem(kind, a)
        parts.append((M, M1 * da, M2 * da * da + M1 * dda))
    (X, Xd, Xdd), (Y, Yd, Ydd), (Z, Zd, Zdd) = parts
    R = Z @ Y @ X
    Rd = Zd @ Y @ X + Z @ Yd @ X + Z @ Y @ Xd
    Rdd = Zdd @ Y @ X + Z @ Ydd @ X + Z @ Y @ Xdd + 2 * (Zd @ Yd @ X + Zd @ Y @ Xd + Z @ Yd @ Xd)
    return R, Rd, Rdd


def _vee(K):
    return np.array([K[2, 1], K[0, 2], K[1, 0]])


def relative_omega(th, dth, ddth):
    """Ω_rel and Ω̇_rel (wing components) from [Ω]× = R Ṙᵀ."""
    R, Rd, Rdd = rotation_and_rates(th, dth, ddth)
    return _vee(R @ Rd.T), _vee(Rd @ Rd.T + R @ Rdd.T), R, Rd


def strip_loads(nodes, coeffs, u0, a0, om, omd, rot_damp=None, reference_x=0.0):
    """Force and moment about the hinge (wing frame) by the explicit strip sum on the strips ``nodes``."""
    r, dr, c = nodes["r"], nodes["dr"], nodes["chord"]
    xle, xte, xm = nodes["leading_edge"], nodes["trailing_edge"], nodes["mid_chord"]
    rho = coeffs.fluid_density
    ref = np.stack([np.full_like(r, reference_x), r, np.zeros_like(r)], axis=1)
    vel = u0[None, :] + np.cross(om, ref)
    flow = -vel
    aoa = np.arctan2(flow[:, 2], flow[:, 0])
    v2 = flow[:, 0] ** 2 + flow[:, 2] ** 2
    cl = coeffs.lift_max * np.sin(2 * aoa)
    cd = 0.5 * (coeffs.drag_max + coeffs.drag_min) - 0.5 * (coeffs.drag_max - coeffs.drag_min) * np.cos(2 * aoa)
    q = 0.5 * rho * v2 * c * dr
    e_drag = np.stack([np.cos(aoa), np.zeros_like(aoa), np.sin(aoa)], axis=1)
    e_lift = np.stack([-np.sin(aoa), np.zeros_like(aoa), np.cos(aoa)], axis=1)
    dF = (q * cd)[:, None] * e_drag + (q * cl)[:, None] * e_lift
    p = np.stack([xle + c * np.abs(aoa) / 4.0, r, np.zeros_like(r)], axis=1)
    dM = np.cross(p, dF)
    wy = om[1]
    if rot_damp is None:
        rot_damp = np.sum((np.abs(xte) * xte**3 - np.abs(xle) * xle**3) * dr)
    M_rd = np.array([0.0, -rho * coeffs.rotational_damping / 8.0 * wy * abs(wy) * rot_damp, 0.0])
    lam = np.pi * rho * (c / 2.0) ** 2
    a_z = a0[2] + r * (om[1] * om[2] + omd[0])
    fz = -lam * (a_z - omd[1] * xm) * dr
    dF_am = np.stack([np.zeros_like(r), np.zeros_like(r), fz], axis=1)
    dM_am = np.cross(np.stack([xm, r, np.zeros_like(r)], axis=1), dF_am)
    dM_am[:, 1] += -np.pi * rho / 8.0 * (c / 2.0) ** 4 * omd[1] * dr
    return dF.sum(0) + dF_am.sum(0), dM.sum(0) + dM_am.sum(0) + M_rd


def _wing_reactions(model, side, v, w, vd, wd, g_B, th, dth, ddth, q, dq, ddq, wn, zeta):
    """Loads the wing exerts on the body at its hinge (body components, this side's real frame), the modal
    residual and the drive torques, from the wing's explicit momentum rates."""
    md, b = model.mass_data, model.body
    sig = np.eye(3) if side == "right" else SM
    det = 1.0 if side == "right" else -1.0
    h = b.hinge_right_body if side == "right" else SM @ b.hinge_left_body
    v, w, vd, wd, g = sig @ v, det * sig @ w, sig @ vd, det * sig @ wd, sig @ g_B  # mirrored world
    Orel, Orel_d, R, Rd = relative_omega(th, dth, ddth)
    A, Ad = BODY_FROM_STROKE @ R.T, BODY_FROM_STROKE @ Rd.T
    Om = Orel + A.T @ w
    Omd = Orel_d + Ad.T @ w + A.T @ wd
    u0 = A.T @ (v + np.cross(w, h))
    a_h = vd + np.cross(w, v) + np.cross(wd, h) + np.cross(w, np.cross(w, h))
    a0 = A.T @ a_h
    gw = A.T @ g
    m = md.mass
    ck, a = md.modal_first_moment, md.a
    ez = np.array([0.0, 0.0, 1.0])
    s = np.array([md.first_moment[0], md.first_moment[1], ck @ q])
    sd, sdd = np.array([0, 0, ck @ dq]), np.array([0, 0, ck @ ddq])
    a3 = np.column_stack([a, np.zeros(len(q))]) if len(q) else np.zeros((0, 3))
    b3 = np.column_stack([-a[:, 1], a[:, 0], np.zeros(len(q))]) if len(q) else np.zeros((0, 3))
    ixx, iyy, ixy, izz = md.inertia
    I0 = np.array([[ixx, -ixy, 0], [-ixy, iyy, 0], [0, 0, izz]])
    I = I0 + sum(-q[k] * (np.outer(a3[k], ez) + np.outer(ez, a3[k])) for k in range(len(q))) \
        + np.sum(q**2) * (np.eye(3) - np.outer(ez, ez))
    Id = sum(-dq[k] * (np.outer(a3[k], ez) + np.outer(ez, a3[k])) for k in range(len(q))) \
        + 2 * np.dot(q, dq) * (np.eye(3) - np.outer(ez, ez))
    # momenta of the wing (wing components): p = ∫ v dm, H about the moving hinge
    p_w = m * u0 + np.cross(Om, s) + sd
    ma_cm = m * a0 + np.cross(Omd, s) + np.cross(Om, np.cross(Om, s)) + 2 * np.cross(Om, sd) + sdd
    H = np.cross(s, u0) + I @ Om - dq @ b3
    Hd = np.cross(sd, u0) + np.cross(s, a0 - np.cross(Om, u0)) + Id @ Om + I @ Omd - ddq @ b3 + np.cross(Om, H)
    F_a, M_a = strip_loads(model.aero.nodes, model.coefficients, u0, a0, Om, Omd,
                           rot_damp=model.aero.shape.rot_damp if model.aero.rotational_damping else 0.0,
                           reference_x=model.aero.reference_x)
    if not model.aero.added_mass:  # pragma: no cover - the tests use added mass
        raise NotImplementedError
    R_on_wing = ma_cm - F_a - m * gw
    M_on_wing = Hd + np.cross(u0, p_w) - M_a - np.cross(s, gw)
    modal = ddq + 2 * zeta * wn * dq + wn**2 * q + ck * a0[2] - b3 @ Omd + Om[2] * (a3 @ Om) \
        - (Om[0] ** 2 + Om[1] ** 2) * q - ck * gw[2]
    # drive torques: the reaction moment projected on the joint axes, τ = Jᵀ M (J = ∂Ω_rel/∂θ̇)
    J = np.column_stack([relative_omega(th, e, np.zeros(3))[0] for e in np.eye(3)])
    tau = J.T @ M_on_wing
    F_body = sig @ (A @ -R_on_wing)
    M_body = det * sig @ (A @ -M_on_wing)  # about the hinge
    h_real = sig @ h
    return F_body, M_body, h_real, modal, tau, (F_a, M_a)


def newton_euler(model, x, right, left, omega_n, zeta):
    """(xdot, force_body, moment_body about O, torques, aero loads) of the model's state by Newton–Euler."""
    sl, b, n = model.slices, model.body, model.n_modes
    x = np.asarray(x, float)
    quat, v, w = x[sl["quaternion"]], x[sl["velocity_body"]], x[sl["omega_body"]]
    q0, qv = quat[0], quat[1:] / np.linalg.norm(quat)
    q0 = q0 / np.linalg.norm(quat)
    K = np.array([[0, -qv[2], qv[1]], [qv[2], 0, -qv[0]], [-qv[1], qv[0], 0]])
    C = np.eye(3) + 2 * (q0 * K + K @ K)
    g_B = C.T @ np.array([0, 0, model.gravity])
    qs = {"right": x[sl["q_right"]], "left": x[sl["q_left"]]}
    dqs = {"right": x[sl["dq_right"]], "left": x[sl["dq_left"]]}
    kins = {"right": right, "left": left}
    c, J = b.com_body, b.inertia_body

    def residual(U):
        vd, wd = U[:3], U[3:6]
        ddq = {"right": U[6:6 + n], "left": U[6 + n:6 + 2 * n]}
        F_tot, M_c, modal, extra = np.zeros(3), np.zeros(3), [], {}
        for s in ("right", "left"):
            F, M, h, mod, tau, aero = _wing_reactions(model, s, v, w, vd, wd, g_B, *kins[s], qs[s], dqs[s],
                                                      ddq[s], omega_n, zeta)
            F_tot += F
            M_c += np.cross(h - c, F) + M
            modal.append(mod)
            extra[s] = (F, M, h, tau, aero)
        a_c = vd + np.cross(w, v) + np.cross(wd, c) + np.cross(w, np.cross(w, c))
        r_lin = b.mass * a_c - F_tot - b.mass * g_B
        r_rot = J @ wd + np.cross(w, J @ w) - M_c
        return np.concatenate([r_lin, r_rot, *modal]), extra, b.mass * a_c

    nu = 6 + 2 * n
    r0 = residual(np.zeros(nu))[0]
    Jm = np.column_stack([residual(e)[0] - r0 for e in np.eye(nu)])
    U = np.linalg.solve(Jm, -r0)
    _, extra, f_body = residual(U)
    m_body = np.cross(c, f_body) + J @ U[3:6] + np.cross(w, J @ w)  # about O: the fuselage's own momentum rate
    xdot = np.concatenate([C @ v, 0.5 * np.array([-qv @ w, *(q0 * w + np.cross(qv, w))]) * np.linalg.norm(quat),
                           U[:6], dqs["right"], U[6:6 + n], dqs["left"], U[6 + n:]])
    return {"xdot": xdot, "force_body": f_body, "moment_body": m_body,
            "torque_right": extra["right"][3], "torque_left": extra["left"][3],
            "aero_right": extra["right"][4], "aero_left": extra["left"][4]}
