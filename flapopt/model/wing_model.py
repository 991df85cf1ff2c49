"""The assembled wing model at one instant: kinematics state → every load and power.

:class:`WingModel` joins the pieces (Eq. 4.2 kinematics, the blade-element loads of
:mod:`flapopt.model.aero`, the Lagrangian modal wing of :mod:`flapopt.model.structure`, the power of
:mod:`flapopt.model.power`) into one CasADi ``Function`` evaluated pointwise in time. The same
function is mapped over time grids for numeric wingbeats, called inside ODE right-hand
sides for simulation, and inlined into collocation NLPs (with ω_k and ζ_k as inputs so
they can be decision variables).
"""

from __future__ import annotations

import casadi as ca
import numpy as np

from flapopt.errors import check_choice
from flapopt.model.aero import AeroCoefficients, ShapeIntegrals
from flapopt.model.design_model import OUTPUTS, DesignWingModel
from flapopt.model.structure import CONVENTIONS
from flapopt.model.wing import Wing


class WingModel:
    """One wing (rigid or modal) in air, evaluated at one instant.

    Parameters
    ----------
    wing : Wing
    coefficients : AeroCoefficients
    convention : {"wing", "ch2"}
        Frame of the modal equations (see :mod:`flapopt.model.structure`). Aerodynamics always
        use the wing-fixed frame of Eq. 4.2.
    added_mass, rotational_damping : bool
    eps : float
        Regularisation speed of the aerodynamics at stroke reversal (rad/s).

    Attributes
    ----------
    function : casadi.Function
        Inputs ``theta(3), dtheta(3), ddtheta(3), q(n), dq(n), omega_n(n), zeta(n)``;
        outputs :data:`OUTPUTS`: ``ddq`` (n), Ω and Ω̇ (wing frame), aerodynamic
        ``force_wing``/``moment_wing`` and their inertial-frame versions
        (``v_inertial = Rᵀ v_wing``, Eq. 4.3), the rigid inertial moment (Eq. 4.9),
        the generalised forces on (α, β, γ), energies (T_rigid, T_el, V) and the powers.
    """

    def __init__(self, wing: Wing, coefficients: AeroCoefficients | None = None, *,
                 convention: str = "wing", added_mass: bool = True, rotational_damping: bool = True,
                 eps: float = 1e-6):
        check_choice("convention", convention, CONVENTIONS)
        self.wing = wing
        self.coefficients = coefficients if coefficients is not None else AeroCoefficients()
        self.convention = convention
        self.n_modes = 0 if wing.modes is None else wing.modes.n_modes
        self.shape = ShapeIntegrals.from_planform(wing.planform)
        m = wing.mass
        self.inertia = np.array([m.I_xx, m.I_yy, m.I_xy, m.I_zz])
        self.a = np.zeros(0) if wing.modes is None else wing.modes.a.ravel()
        self._opts = {"added_mass": added_mass, "rotational_damping": rotational_damping, "eps": eps}
        self.function = self._build()

    def _build(self) -> ca.Function:
        # the design model with this wing's own a_k and inertia as constants: one implementation
        dm = DesignWingModel(self.wing.planform, self.n_modes, self.coefficients, convention=self.convention,
                             **self._opts)
        n = self.n_modes
        th, dth, ddth = (ca.SX.sym(s, 3) for s in ("theta", "dtheta", "ddtheta"))
        q, dq = ca.SX.sym("q", n), ca.SX.sym("dq", n)
        wn, zeta = ca.SX.sym("omega_n", n), ca.SX.sym("zeta", n)
        outs = dm.function(th, dth, ddth, q, dq, wn, zeta, ca.DM(self.a), ca.DM(self.inertia))
        return ca.Function("wing_model", [th, dth, ddth, q, dq, wn, zeta], list(outs),
                           ["theta", "dtheta", "ddtheta", "q", "dq", "omega_n", "zeta"], list(OUTPUTS))

    def modal_parameters(self) -> tuple[np.ndarray, np.ndarray]:
        """(ω_k, ζ_k) of the wing's modes (empty for a rigid wing)."""
        if self.wing.modes is None:
            return np.zeros(0), np.zeros(0)
        return self.wing.modes.natural_frequency, self.wing.modes.damping_ratio

    def evaluate(self, angles, rates, accels, q=None, dq=None, omega_n=None, zeta=None) -> dict[str, np.ndarray]:
        """Numeric outputs over N instants; inputs (N, 3) and (N, n); returns arrays (N, ...)."""
        angles = np.atleast_2d(angles)
        N = angles.shape[0]
        n = self.n_modes
        q = np.zeros((N, n)) if q is None else np.atleast_2d(q).reshape(N, n)
        dq = np.zeros((N, n)) if dq is None else np.atleast_2d(dq).reshape(N, n)
        w0, z0 = self.modal_parameters()
        omega_n = w0 if omega_n is None else np.broadcast_to(omega_n, (n,))
        zeta = z0 if zeta is None else np.broadcast_to(zeta, (n,))
        f = self.function.map(N)
        res = f(angles.T, np.atleast_2d(rates).T, np.atleast_2d(accels).T, q.T, dq.T,
                np.asarray(omega_n, float), np.asarray(zeta, float))
        out = {}
        for name, val in zip(OUTPUTS, res, strict=True):
            arr = np.asarray(val, dtype=float)
            out[name] = arr.T if arr.shape[0] > 1 else arr.ravel()
        return out
