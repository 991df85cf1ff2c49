"""The seed's closing conjecture: does the elastic benefit shrink for small insects?

The seed (§5.3): "Researchers conjecture smaller insects benefit only marginally from elastic wings
owing to the reduced inertial costs of flapping", and the benefit is realised for ω/ω₁ ≤ 0.3. For the
hover hawkmoth (Table 5.1), the bumblebee and the fruit fly (Table 4.2, body masses from Berman & Wang
2007 as in the presets), each with the FE modes of its own definition file
(``flapopt/data/wings/*.toml``), three hover optima of :class:`flapopt.design.wing_design.WingDesignProblem`
with the same constraints (lift = weight, strain limits, the small-deflection bound, two modes). The
deflection bound is :class:`~flapopt.design.wing_design.DesignSpec`'s default: the peak deflection ≤ 0.1 R at
every node (the validity limit of the linear modal model; the RMS bound of before is ``deflection_bound="rms"``):

``rigid``      the rigid wing of the definition (the reference);
``abstract``   the seed's knob: the wing's own mode shapes with ω₁ free (every modulus scaled; mass fixed);
``buildable``  membrane thickness and a leading-edge vein diameter of insect cuticle and vein (the
               shipped materials table) in the insect's default box
               (:func:`flapopt.design.wing_structure.default_box`), the wings' own mass carried; the search
               starts from the grid designs above resonance only (:data:`STIFF_GRID_RATIO`).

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
                             "deflection_peak_m", "deflection_bound", "peak_deflection_limit_m", "success", "status",
                             "active_bounds", "design", "lift_to_weight", "reasons")}
    out["saving"] = 1.0 - s["power_rms_W"] / p_rigid
    out["wing_mass_ratio"] = s["wing_mass_kg"] / s["reference_wing_mass_kg"]
    return out


def deflection_notes(entry: dict) -> tuple[str, str]:
    """The deflection bound of one insect's abstract optimum in words, and that optimum's ω₁/ω and peak deflection
    (the explanations of the scale study's rows in :func:`flapopt.studies.reproduce.study_scale`)."""
    d, span = entry["abstract"], entry["span_m"]
    peak = d.get("deflection_bound", "rms") != "rms"  # DesignSpec's default: the peak bound
    bound = (f"peak deflection <= {d.get('peak_deflection_limit_m', math.nan) / span:.2g} R at every node (the "
             "modal model's validity limit)" if peak else "the mass-weighted RMS deflection bound")
    at = (f"ω₁ = {1 / (d.get('frequency_ratio') or math.nan):.2f} ω at a peak deflection of "
          f"{d.get('deflection_peak_m', math.nan) / span:.3f} R; {bound}")
    return bound, at + ("; the seed's own Table 5.2 optimum lies outside it (docs/conventions.md)" if peak else "")


KERNELS = "interpreted"
"""How the study's NLPs are evaluated (``flapopt.ocp.kernels``). Every problem here has a kernel of its
own (each insect, each design kind, each refined box) that compiled kernels would pay ``cc`` for
before its first solve; the study solves each problem 3–100 times. Measured on one insect (the
hawkmoth, ``--fast``, one process, 2026-12-20 under a load of ~9 on 2 cores): compiling the abstract
problem's kernel took 108 s, all 31 solves of the insect together 20 s. Interpreted kernels are
about 3× slower per solve and compile nothing; both evaluate the same NLP (same variables, rows and
scaling, ``docs/performance.md``), so the optima agree to round-off."""


STIFF_GRID_RATIO = 1.0
"""The buildable search starts only from grid designs whose first natural frequency (design map) is at least this ×
the wingbeat frequency (``min_frequency_ratio`` of :func:`flapopt.design.wing_design_search.search`). Under the
peak deflection bound a wing below its resonance deflects beyond 0.1 R, and stiffening it to feasibility crosses
the resonance, where the deflection peaks; Ipopt then ends in its restoration phase. Measured 2026-12-21 on every
buildable grid start of this study (three insects, fast and full: 120 starts, with the search's give-up limits):
of the 84 starts with ω₁ < ω one converged (the hawkmoth's at ω₁ = 0.88 ω, to the design that four starts above
resonance reached too); of the 36 with ω₁ ≥ ω, 22 converged, and for each insect and variant the start of the
best objective is among them, so the study's numbers stay the same bit for bit. The starts left out had cost
191 of the full study's 355 solve CPU-s. The abstract knob keeps its whole grid: there a start below
resonance can reach the best optimum (:data:`flapopt.design.wing_design_search.STIFF_START_RATIO`)."""


def insect(name: str, fast: bool = False, deflection_bound: str | None = None) -> dict:
    """The rigid, abstract and buildable optima of one insect (one entry of :func:`run`); ``deflection_bound``
    replaces DesignSpec's default (the peak bound), e.g. "rms" for the bound of before."""
    import numpy as np

    from flapopt.design.wing_design import DesignSpec, WingDesignProblem
    from flapopt.design.wing_design_search import START_KINEMATICS, search
    from flapopt.model.presets import preset_definition

    cfg = settings(fast)
    defn = preset_definition(name)
    h = _mesh(defn, cfg["mesh_divisions"])
    # the default deflection bound: the peak at every node, the modal model's validity limit
    spec = DesignSpec() if deflection_bound is None else DesignSpec(deflection_bound=deflection_bound)
    rigid = search(WingDesignProblem(defn, design="rigid", spec=spec, intervals=cfg["intervals"],
                                     kernels=KERNELS), levels=1,
                   n_times=cfg["n_times"], kinematics=[START_KINEMATICS[i] for i in cfg["kinematics_abstract"]])
    p_rigid = rigid.summary["power_rms_W"]
    abstract = search(WingDesignProblem(defn, design="stiffness", spec=spec, intervals=cfg["intervals"],
                                        mesh_size=h, kernels=KERNELS), levels=cfg["levels_abstract"],
                      n_times=cfg["n_times"], kinematics=[START_KINEMATICS[i] for i in cfg["kinematics_abstract"]],
                      branch_points=cfg["branch_points"])
    build = search(WingDesignProblem(defn, MATERIALS, spec=spec, intervals=cfg["search_intervals"], mesh_size=h,
                                     map_options=cfg["map_options"], kernels=KERNELS),
                   levels=cfg["levels_buildable"],
                   kinematics=[START_KINEMATICS[i] for i in cfg["kinematics_buildable"]],
                   refine=cfg["refine"], refine_intervals=cfg["intervals"], n_times=cfg["n_times"],
                   min_frequency_ratio=STIFF_GRID_RATIO)
    # how much of the rigid wing's power is inertial (the conjecture's mechanism)
    pb, sol = rigid.problem, rigid.best
    r = pb.recheck(sol, n_times=cfg["n_times"])["wingbeat"].series
    p_in = np.asarray(r["p_rigid"]) + np.asarray(r["p_elastic"])
    p_aero = np.asarray(r["p_aero"])
    return {"label": LABELS[name], "span_m": defn.planform.span, "frequency_hz": defn.flier.frequency,
            "rigid": _row(rigid, p_rigid) | {"saving": 0.0},
            "abstract": _row(abstract, p_rigid), "buildable": _row(build, p_rigid),
            "inertial_to_aero": float(math.sqrt(np.mean(p_in**2) / np.mean(p_aero**2)))}


def run(fast: bool = False, *, workers: int | None = None, progress: bool | None = None,
        deflection_bound: str | None = None) -> dict:
    """Per insect: the rigid, abstract and buildable optima (see the module notes); ``deflection_bound`` as
    :func:`insect` (None: DesignSpec's default, the peak bound; ``flapopt reproduce`` runs the default).

    The insects are independent: with more than one core (``workers``, default
    :func:`flapopt.ocp.parallel.default_workers`) each runs in a forked process of its own, all at
    once (three processes on two cores still overlap one's compiler with another's solves); the
    numbers are the same for any ``workers``.

    Returns
    -------
    dict insect -> {"rigid", "abstract", "buildable": dict of numbers (``power_rms_W`` W, ``saving``,
    ``compliance_ratio``, ``frequency_ratio`` ω/ω₁, ``natural_frequencies_hz``, ``wing_mass_ratio``, ...),
    "inertial_to_aero": RMS inertial / RMS aerodynamic power of the rigid wing at its optimum, "span_m"}
    """
    from flapopt.ocp.parallel import default_workers
    from flapopt.progress import progress as bar
    from flapopt.studies.runner import run_forked

    workers = default_workers() if workers is None else max(1, int(workers))
    procs = len(INSECTS) if workers > 1 else 1
    with bar(total=len(INSECTS), desc="scale study", unit="insect", enabled=progress) as b:
        res = run_forked([lambda n=n: insect(n, fast, deflection_bound) for n in INSECTS], workers=procs,
                         on_done=lambda i, _: b.update(1))
    return dict(zip(INSECTS, res, strict=True))
