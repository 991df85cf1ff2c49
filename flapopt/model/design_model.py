"""The wing model at one instant with the structure as inputs: a_k, inertia (and so the design) symbolic.

:class:`~flapopt.model.wing_model.WingModel` bakes a wing's a_k (Eq. 2.11) and inertia tensor (Eq. 4.8)
into its Function as constants. A co-design optimisation (``flapopt.design.wing_design``) changes them
with the structural design variables (strut diameter, membrane thickness, materials), so
:class:`DesignWingModel` takes them as inputs. It is assembled from the same functions as
``WingModel`` — one implementation of each equation:

* Ω, Ω̇ of Eq. 4.2 (:func:`flapopt.model.kinematics.angular_velocity`, Ω̇ by AD);
* the blade-element loads of Eq. 4.11–4.34 (:func:`flapopt.model.aero.aero_loads`; the planform and
  so the aerodynamics do not depend on the structure) and P_aero = M·Ω (Eq. 5.2);
* the Lagrangian modal wing (Eq. 5.1, 2.14) and its energy rates
  (:func:`flapopt.model.structure.modal_functions`, whose Functions already take ``a`` and ``inertia``);
* M₀ = Ω × I₀Ω + I₀Ω̇ (Eq. 4.9, :func:`flapopt.model.structure.rigid_inertial_moment`) with the tensor
  I₀ of Eq. 4.8 assembled from (I_xx, I_yy, I_xy, I_zz) as in
  :func:`flapopt.model.structure.kinetic_energy`;
* P = P_aero − P_inertial − P_damping (Eq. 5.4, :func:`flapopt.model.power.total_power`).

The wing mass enters the problem only through the lift constraint (the body carries two wings), so it
is not an input here. ``tests/test_wing_design.py`` checks the Function against ``WingModel`` of the
same wing to round-off.
"""

from __future__ import annotations

import casadi as ca

from flapopt.errors import InputError, check_choice
from flapopt.model.aero import AeroCoefficients, ShapeIntegrals, aero_loads, aero_power
from flapopt.model.kinematics import angular_velocity, rotation_matrix
from flapopt.model.power import total_power
from flapopt.model.structure import CONVENTIONS, modal_functions, rigid_inertial_moment
from flapopt.model.wing import Planform

INPUTS = ("theta", "dtheta", "ddtheta", "q", "dq", "omega_n", "zeta", "a", "inertia")
OUTPUTS = (
    "ddq", "omega_wing", "omega_dot_wing", "force_wing", "moment_wing", "force_inertial",
    "moment_inertial", "inertial_moment_wing", "gen_force", "energy", "p_aero", "p_rigid",
    "p_elastic", "p_damping", "p_total",
)


def inertia_tensor(inertia) -> ca.SX:
    """I₀ of Eq. 4.8 (3, 3) from (I_xx, I_yy, I_xy, I_zz) (kg·m²).

    [[I_xx, −I_xy, 0], [−I_xy, I_yy, 0], [0, 0, I_zz]], as in :func:`flapopt.model.structure.kinetic_energy`.
    """
    ixx, iyy, ixy, izz = inertia[0], inertia[1], inertia[2], inertia[3]
    return ca.vertcat(ca.horzcat(ixx, -ixy, 0), ca.horzcat(-ixy, iyy, 0), ca.horzcat(0, 0, izz))


class DesignWingModel:
    """One wing (rigid or with n modes) of a given planform in air, its structure as inputs.

    Parameters
    ----------
    planform : Planform
        The outline (sets the aerodynamics: :class:`~flapopt.model.aero.ShapeIntegrals`).
    n_modes : int
        Number of modes n (0: the rigid wing).
    coefficients : AeroCoefficients, optional
    convention : {"wing", "ch2"}
        Frame of the modal equations (:mod:`flapopt.model.structure`).
    added_mass, rotational_damping : bool
    eps : float
        Regularisation speed of the aerodynamics at stroke reversal (rad/s).

    Attributes
    ----------
    function : casadi.Function
        Inputs :data:`INPUTS`: ``theta(3)`` rad, ``dtheta(3)`` rad/s, ``ddtheta(3)`` rad/s², ``q(n)`` √kg·m,
        ``dq(n)`` √kg·m/s, ``omega_n(n)`` rad/s, ``zeta(n)``, ``a(2n)`` √kg·m as (a_1x, a_1y, a_2x, …),
        ``inertia(4)`` (I_xx, I_yy, I_xy, I_zz) kg·m² about the root. Outputs
        :data:`OUTPUTS` (``WingModel`` is this model with the wing's own a and inertia as constants).
    """

    def __init__(self, planform: Planform, n_modes: int, coefficients: AeroCoefficients | None = None, *,
                 convention: str = "wing", added_mass: bool = True, rotational_damping: bool = True,
                 eps: float = 1e-6):
        check_choice("convention", convention, CONVENTIONS)
        if isinstance(n_modes, bool) or int(n_modes) != n_modes or not 0 <= n_modes <= 12:
            raise InputError(f"n_modes must be an integer in [0, 12], got {n_modes!r}")
        self.planform = planform
        self.n_modes = int(n_modes)
        self.coefficients = coefficients if coefficients is not None else AeroCoefficients()
        self.convention = convention
        self.shape = ShapeIntegrals.from_planform(planform)
        self._opts = {"added_mass": added_mass, "rotational_damping": rotational_damping, "eps": eps}
        self.function = self._build()

    def _build(self) -> ca.Function:
        n = self.n_modes
        th, dth, ddth = (ca.SX.sym(s, 3) for s in ("theta", "dtheta", "ddtheta"))
        q, dq = ca.SX.sym("q", n), ca.SX.sym("dq", n)
        wn, zeta = ca.SX.sym("omega_n", n), ca.SX.sym("zeta", n)
        a, inertia = ca.SX.sym("a", 2 * n), ca.SX.sym("inertia", 4)
        fns = modal_functions(n, self.convention)
        args = [th, dth, ddth, q, dq, wn, zeta, a, inertia]
        ddq = fns["accel"](*args)
        energy = fns["energy"](*args)
        rate = fns["energy_rate"](*args)
        gen = fns["gen_force"](*args)
        p_damp = fns["damping_power"](*args)
        om = angular_velocity(th, dth)
        dom = ca.jtimes(om, ca.vertcat(th, dth), ca.vertcat(dth, ddth))
        force, moment = aero_loads(om, dom, self.shape, self.coefficients, **self._opts)
        Rt = rotation_matrix(th[0], th[1], th[2]).T
        inert = rigid_inertial_moment(inertia_tensor(inertia), om, dom)
        p_aero = aero_power(moment, om)
        p_rig, p_el = rate[0], rate[1]
        p_tot = total_power(p_aero, p_rig + p_el, p_damp)
        outs = [ddq, om, dom, force, moment, ca.mtimes(Rt, force), ca.mtimes(Rt, moment), inert, gen,
                energy, p_aero, p_rig, p_el, p_damp, p_tot]
        outs = ca.cse(outs)
        return ca.Function("design_wing_model", args, outs, list(INPUTS), list(OUTPUTS))
