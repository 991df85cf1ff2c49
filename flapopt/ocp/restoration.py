"""Give up on a cold start that keeps falling into, or stays in, Ipopt's restoration phase.

A start from which no feasible point is reachable (a point of local infeasibility lies between it and
the feasible set) costs Ipopt many iterations before it says so: its filter line search fails again
and again, each failure sends it into the (dearer) feasibility restoration phase, and only when the
restoration itself stalls does it return ``Infeasible_Problem_Detected``. Multi-start searches over a
design box meet such starts all the time (a wing below its resonance cannot meet a deflection bound).

:class:`RestorationLimit` is an Ipopt iteration callback that counts the restoration phases of one
solve and stops it (Ipopt's ``User_Requested_Stop``) when the ``phases``-th begins; Ipopt's own
``max_resto_iter`` bounds the iterations of one phase (:func:`limit_options`). Both only read the
iterates, so a solve within the limits takes exactly the path it takes without them — the same
iterates and the same optimum, bit for bit (``tests/test_restoration_limit.py``).

How a restoration phase is seen: CasADi calls the callback once per Ipopt iteration, in either mode.
Ipopt reports a restoration phase's first iteration at the iterate where the regular line search
failed, with the multipliers of the original constraints reset to zero, and the first regular
iteration after it at the phase's last iterate, again with zero multipliers (Ipopt re-initialises
them). So a phase shows as two *boundaries* — calls whose primal point repeats the previous call's
and whose constraint multipliers are all exactly zero — and the n-th boundary with n odd begins a
phase. (Regular iterations of a problem with constraints do not repeat their point with all-zero
multipliers. A restart of the restoration from within, which Ipopt marks ``R`` in its log, is a
boundary too and may count one phase more.)
"""

from __future__ import annotations

import casadi as ca
import numpy as np

__all__ = ["GIVE_UP_KEYS", "STOPPED_STATUS", "RestorationLimit", "give_up_limits", "limit_options", "stop_reason"]

GIVE_UP_KEYS = ("max_restorations", "max_restoration_iterations")
"""The keywords of a ``give_up`` dict (:meth:`flapopt.ocp.Collocation.solve`'s limits)."""
STOPPED_STATUS = "Restoration_Limit_Reached"
"""Status of a solve this callback stopped (a failed solve: not converged)."""


class RestorationLimit(ca.Callback):
    """Ipopt ``iteration_callback`` that stops a solve when its ``phases``-th restoration phase begins.

    Parameters
    ----------
    nx, ng, np_ : int
        Sizes of the NLP's decision vector, constraint vector and parameter vector.
    phases : int
        Restoration phases allowed: the solve stops as the ``phases``-th begins (≥ 1).

    Attributes
    ----------
    boundaries : int
        Restoration-phase boundaries seen in the current solve (its start and its end count one each).
    phases_begun : int
        Restoration phases begun in the current solve, ``(boundaries + 1) // 2``.
    stopped : bool
        True when this callback stopped the current solve.
    """

    def __init__(self, nx: int, ng: int, np_: int, phases: int):
        ca.Callback.__init__(self)
        self._sizes = {"x": nx, "f": 1, "g": ng, "lam_x": nx, "lam_g": ng, "lam_p": np_}
        self.max_phases = int(phases)
        self.reset()
        self.construct("restoration_limit", {})

    def reset(self) -> None:
        """Forget the previous solve (call before each solve)."""
        self._last = None
        self.boundaries = 0
        self.stopped = False

    @property
    def phases_begun(self) -> int:
        return (self.boundaries + 1) // 2

    # -- the Callback interface ------------------------------------------------------------------------------
    def get_n_in(self) -> int:
        return ca.nlpsol_n_out()

    def get_n_out(self) -> int:
        return 1

    def get_name_in(self, i: int) -> str:
        return ca.nlpsol_out(i)

    def get_name_out(self, i: int) -> str:  # noqa: ARG002 - one output
        return "ret"

    def get_sparsity_in(self, i: int) -> ca.Sparsity:
        n = self._sizes.get(ca.nlpsol_out(i), 0)
        return ca.Sparsity.dense(n, 1) if n else ca.Sparsity(0, 0)

    def eval(self, arg):
        x = np.asarray(arg[0], float).ravel()
        repeat = self._last is not None and np.array_equal(x, self._last)
        self._last = x
        if repeat and self._sizes["g"] and not np.any(np.asarray(arg[4], float)):
            self.boundaries += 1
            if self.boundaries % 2 == 1 and self.phases_begun >= self.max_phases:
                self.stopped = True
                return [1]
        return [0]


def limit_options(iterations: int | None) -> dict:
    """The Ipopt option that bounds one restoration phase to ``iterations`` successive iterations (None: no bound);
    Ipopt ends such a solve with ``Maximum_Iterations_Exceeded`` before its iteration limit."""
    return {} if iterations is None else {"ipopt.max_resto_iter": int(iterations)}


def stop_reason(callback: RestorationLimit | None, limits: tuple, status: str, iterations: int,
                max_iter: int) -> str | None:
    """Why a solve with ``limits`` = (max_restorations, max_restoration_iterations) was stopped by them, or None.

    ``callback`` is the solve's :class:`RestorationLimit` (None without a phase limit); Ipopt ends a phase that is
    too long with ``Maximum_Iterations_Exceeded`` before ``max_iter``, the solve's iteration limit."""
    if callback is not None and callback.stopped:
        return f"restoration phase {callback.phases_begun} began (max_restorations {limits[0]})"
    if limits[1] is not None and status == "Maximum_Iterations_Exceeded" and iterations < max_iter:
        return f"a restoration phase took more than {limits[1]} iterations (max_restoration_iterations)"
    return None


def give_up_limits(give_up: dict | None) -> dict:
    """``give_up`` (None or a dict of :data:`GIVE_UP_KEYS`) as keywords of ``Collocation.solve``; other keys are
    refused."""
    from flapopt.errors import InputError

    limits = dict(give_up or {})
    if set(limits) - set(GIVE_UP_KEYS):
        raise InputError(f"give_up takes {' and '.join(GIVE_UP_KEYS)}, got {sorted(limits)}")
    return limits
