"""One result type for every solve: :class:`SolveResult` (serialises to JSON)."""

from __future__ import annotations

import dataclasses
import json
import math

import numpy as np


def _clean(v):
    if isinstance(v, dict):
        return {str(k): _clean(x) for k, x in v.items()}
    if isinstance(v, (list, tuple)):
        return [_clean(x) for x in v]
    if isinstance(v, np.ndarray):
        return _clean(v.tolist())
    if isinstance(v, (np.floating, float)):
        f = float(v)
        return f if math.isfinite(f) else None
    if isinstance(v, (np.integer,)):
        return int(v)
    if isinstance(v, (np.bool_,)):
        return bool(v)
    return v


@dataclasses.dataclass
class SolveResult:
    """The outcome of one NLP solve.

    Attributes
    ----------
    status : str
        Ipopt's return status (``"Solve_Succeeded"``, ``"Infeasible_Problem_Detected"``, …) or
        ``"exception: …"``.
    success : bool
    objective : float or None
        Objective in the problem's own units (e.g. W² for mean-square power).
    parameters : dict
        Static decision variables by name (SI).
    x : (n,) array
        The full decision vector (for warm starts and stores).
    trajectories : dict
        ``t`` (K,) s and arrays (K, ...) at the collocation nodes.
    outputs : dict
        Scalars derived from the solution (power, lift-to-weight, Floquet multipliers, …).
    iterations : int
    timings : dict
        ``build_s``, ``solve_s`` (wall-clock).
    stats : dict
        Selected solver statistics.
    lam_x, lam_g : arrays
        Multipliers (for warm starts).
    """

    status: str
    success: bool
    objective: float | None
    parameters: dict
    x: np.ndarray
    trajectories: dict = dataclasses.field(default_factory=dict)
    outputs: dict = dataclasses.field(default_factory=dict)
    iterations: int = 0
    timings: dict = dataclasses.field(default_factory=dict)
    stats: dict = dataclasses.field(default_factory=dict)
    lam_x: np.ndarray | None = None
    lam_g: np.ndarray | None = None

    def to_dict(self, *, with_trajectories: bool = True) -> dict:
        d = {
            "status": self.status,
            "success": self.success,
            "objective": self.objective,
            "parameters": self.parameters,
            "x": self.x,
            "outputs": self.outputs,
            "iterations": self.iterations,
            "timings": self.timings,
            "stats": self.stats,
        }
        if with_trajectories:
            d["trajectories"] = self.trajectories
        return _clean(d)

    def to_json(self, **kw) -> str:
        return json.dumps(self.to_dict(**kw))

    @classmethod
    def from_dict(cls, d: dict) -> SolveResult:
        return cls(
            status=d["status"], success=d["success"], objective=d["objective"], parameters=d["parameters"],
            x=np.asarray(d["x"], float), trajectories={k: np.asarray(v) for k, v in d.get("trajectories", {}).items()},
            outputs=d.get("outputs", {}), iterations=d.get("iterations", 0), timings=d.get("timings", {}),
            stats=d.get("stats", {}),
        )

    @classmethod
    def failed(cls, status: str, n: int = 0) -> SolveResult:
        return cls(status=status, success=False, objective=None, parameters={}, x=np.full(n, np.nan))
