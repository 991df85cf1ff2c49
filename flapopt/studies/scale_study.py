"""The seed's closing conjecture: does the elastic benefit shrink for small insects?

The seed (§5.3): "Researchers conjecture smaller insects benefit only marginally from elastic wings
owing to the reduced inertial costs of flapping", and the benefit is realised for ω/ω₁ ≤ 0.3. For the
hover hawkmoth (Table 5.1), the bumblebee and the fruit fly (Table 4.2, body masses from Berman & Wang
2007 as in the presets), each with the FE modes of its own definition file
(``flapopt/data/wings/*.toml``), three hover optima of :class:`flapopt.design.wing_design.WingDesignProblem`
with the same constraints (lift = weight, strain limits, the small-deflection bound, two modes):

``rigid``      the rigid wing of the definition (the reference);
``abstract``   the seed's knob: the wing's own mode shapes with ω₁ free (every modulus scaled; mass fixed);
``buildable``  membrane thickness and a leading-edge vein diameter of insect cuticle and vein (the
               shipped materials table) in the insect's default box
               (:func:`flapopt.design.wing_structure.default_box`), the wings' own mass carried.

Savings are 1 − P_RMS/P_RMS,rigid optimum; Λ is against the same wing made rigid on the same kinematics.
:func:`run` returns the numbers; :func:`flapopt.studies.reproduce.study_scale` turns them into rows.
"""

from __future__ import annotations

import math

INSECTS = ("hawkmoth-ch5", "bumblebee", "fruitfly")
LABELS = {"hawkmoth-ch5": "hawkmoth", "bumblebee": "bumblebee", "fruitfly": "fruit fly"}
MATERIALS = "cuticle+vein"


def settings(fast: bool) -> dict:
    """Grids of the study: coarse in fast mode (CI), the documented numbers otherwise."""
    if fast:
        return {"intervals": 20, "search_intervals": 16, "levels_abstract": 1, "kinematics_abstract": (1, 3),
                "branch_points": 12, "levels_buildable": 2, "kinematics_buildable": (1,), "refine": True,
                "mesh_divisions": 6, "map_options": {"fit_tol": 1e-2, "max_nodes": 400}, "n_times": 400}
    return {"intervals": 30, "search_intervals": 16, "levels_abstract": 4, "kinematics_abstract": (0, 1, 2, 3),
            "branch_points": 12, "levels_buildable": 3, "kinematics_buildable": (0, 1, 2, 3), "refine": True,
            "mesh_divisions": 10, "map_options": None, "n_times": 1000}


def _mesh(defn, divisions: int) -> float:
    import numpy as np

    pf = defn.planform
    return min(pf.span, float(np.max(pf.chord(np.linspace(0.0, pf.span, 401))))) / divisions


def _row(res, p_rigid: float) -> dict:
    s = res.summary
    if s is None:
        return {"success": False, "reasons": ["no start converged to a stable periodic optimum"]}
    out = {k: s[k] for k in ("power_rms_W", "power_rms_rigid_W", "compliance_ratio", "natural_frequencies_hz",
                             "frequency_ratio", "wing_mass_kg", "reference_wing_mass_kg", "deflection_rms_m",
                             "success", "status", "active_bounds", "design", "lift_to_weight", "reasons")}
    out["saving"] = 1.0 - s["power_rms_W"] / p_rigid
    out["wing_mass_ratio"] = s["wing_mass_kg"] / s["reference_wing_mass_kg"]
    return out


def run(fast: bool = False) -> dict:
    """Per insect: the rigid, abstract and buildable optima (see the module notes).

    Returns
    -------
    dict insect -> {"rigid", "abstract", "buildable": dict of numbers (``power_rms_W`` W, ``saving``,
    ``compliance_ratio``, ``frequency_ratio`` ω/ω₁, ``natural_frequencies_hz``, ``wing_mass_ratio``, ...),
    "inertial_to_aero": RMS inertial / RMS aerodynamic power of the rigid wing at its optimum, "span_m"}
    """
    import numpy as np

    from flapopt.design.wing_design import DesignSpec, WingDesignProblem
    from flapopt.design.wing_design_search import START_KINEMATICS, search
    from flapopt.model.presets import preset_definition

    cfg = settings(fast)
    out = {}
    for name in INSECTS:
        defn = preset_definition(name)
        h = _mesh(defn, cfg["mesh_divisions"])
        spec = DesignSpec()
        rigid = search(WingDesignProblem(defn, design="rigid", spec=spec, intervals=cfg["intervals"]), levels=1,
                       n_times=cfg["n_times"], kinematics=[START_KINEMATICS[i] for i in cfg["kinematics_abstract"]])
        p_rigid = rigid.summary["power_rms_W"]
        abstract = search(WingDesignProblem(defn, design="stiffness", spec=spec, intervals=cfg["intervals"],
                                            mesh_size=h), levels=cfg["levels_abstract"], n_times=cfg["n_times"],
                          kinematics=[START_KINEMATICS[i] for i in cfg["kinematics_abstract"]],
                          branch_points=cfg["branch_points"])
        build = search(WingDesignProblem(defn, MATERIALS, spec=spec, intervals=cfg["search_intervals"], mesh_size=h,
                                         map_options=cfg["map_options"]),
                       levels=cfg["levels_buildable"],
                       kinematics=[START_KINEMATICS[i] for i in cfg["kinematics_buildable"]],
                       refine=cfg["refine"], refine_intervals=cfg["intervals"], n_times=cfg["n_times"])
        # how much of the rigid wing's power is inertial (the conjecture's mechanism)
        pb, sol = rigid.problem, rigid.best
        r = pb.recheck(sol, n_times=cfg["n_times"])["wingbeat"].series
        p_in = np.asarray(r["p_rigid"]) + np.asarray(r["p_elastic"])
        p_aero = np.asarray(r["p_aero"])
        out[name] = {"label": LABELS[name], "span_m": defn.planform.span, "frequency_hz": defn.flier.frequency,
                     "rigid": _row(rigid, p_rigid) | {"saving": 0.0},
                     "abstract": _row(abstract, p_rigid), "buildable": _row(build, p_rigid),
                     "inertial_to_aero": float(math.sqrt(np.mean(p_in**2) / np.mean(p_aero**2)))}
    return out
