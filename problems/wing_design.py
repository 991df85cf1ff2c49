"""Co-design of the wing structure and the hover kinematics: which buildable wing hovers on least power.

    python problems/wing_design.py [--wing FILE] [--materials mylar+cfrp,...] [--levels 4] [--confirm 3] [--seed 0]
                                   [--deflection-bound {peak,rms}] [--json] [--out DIR]

For the wing and flier of a definition file (default: the seed's Table 5.1 hawkmoth,
flapopt/data/wings/hawkmoth-ch5.toml) and every membrane/strut pair of the shipped materials table
(flapopt.design.wing_structure.MATERIAL_PAIRS), minimise P_RMS over the harmonic kinematics and the membrane
thickness and strut diameter (design map of the FE, two modes), with lift = weight including the wings' own
mass, the membrane and strut strain limits, the small-deflection bound (by default the peak deflection <= 0.1
x span at every node, the validity limit of the linear modal model; --deflection-bound rms the mass-weighted
RMS bound of before) and manufacturing minima (flapopt.design.wing_design). Every design is re-built from its
own definition (fresh FE) and re-simulated in the time domain. The baselines are the rigid wing and the seed's
abstract ω₁ knob (the wing's own FE modes, every modulus scaled), optimised with the same constraints; every
design has three rigid references, each with its Λ = P_RMS,reference / P_RMS
(flapopt.design.wing_design_search.references): the reference definition's rigid wing at its optimum, a rigid
wing of the designed wing's mass at its own optimum (the fair comparison) and the same wing made rigid on the
designed kinematics (the seed's Λ).

The search per material stops once its best stable design has been reached by --confirm starts (seeded random
designs in the box, at most --levels² × 4 starts) and reports how many starts found it and the best few designs.

Writes results/wing_design/ (results/wing_design-<wing>[-<pairs>]/ for another --wing or a subset of
--materials, -rms for the RMS deflection bound): summary.json (the best design, the per-material ranking,
the references, the search statistics, the trade curves), designed_wing.toml (the best wing as a definition
file: `flapopt wing show` and `flapopt hover --wing` take it), one designed_<material>.toml per material, and
the figures (P_RMS vs
wing mass per material, the Pareto front of power vs strain margin, the designed wing's mode shapes, the
best power against the number of starts).

For batches (flapopt batch) the module exposes ``build_problem(**settings)``.
"""

from __future__ import annotations

import json
import math
import sys

import numpy as np

from flapopt.cli._script import (
    DEGREE_RANGE,
    MAX_INTERVALS,
    MIN_INTERVALS,
    Parser,
    check_intervals,
    figures_flag,
    load_wing_file,
    output_directory,
    run,
    save_figure,
    variant_folder,
    with_provenance,
    write_text,
)
from flapopt.design.declarations import batch_parameter_info, grid_rules
from flapopt.design.wing_design import (
    DEFLECTION_LIMIT,
    MODES_RANGE,
    PEAK_DEFLECTION_LIMIT,
    DesignSpec,
    WingDesignProblem,
    fuselage_mass,
)
from flapopt.design.wing_design_search import (
    START_KINEMATICS,
    SWEEP_GIVE_UP,
    frequencies_hz,
    join_branches,
    mass_curve,
    parallel_map,
    rank_materials,
    references,
    search,
    search_report,
    strain_front,
    warm_caches,
)
from flapopt.design.wing_structure import MATERIAL_PAIRS
from flapopt.errors import InputError
from flapopt.fem.wing_modes import check_mesh_size
from flapopt.ocp import Solution, sweep
from flapopt.ocp.parallel import default_workers

KINEMATICS = START_KINEMATICS
"""Start kinematics of every search (flapopt.design.wing_design_search.START_KINEMATICS)."""


DEFLECTION_BOUND = "peak"
"""The script's default deflection bound (DesignSpec's): the peak deflection at every node, the small-deflection
validity limit of the modal model; "rms" is the mass-weighted RMS bound of before (docs/conventions.md)."""
CONFIRM = 3
"""Default --confirm: the best design must be reached by this many starts (hover global search's rule)."""

_OPTIONS = {"deflection_limit": "--deflection-limit", "strain_limit_factor": "--strain-limit-factor",
            "n_modes": "--modes", "peak_deflection_limit": "--peak-deflection-limit-over-span"}
"""DesignSpec field -> the option that sets it (for the messages)."""


def parse_args(argv=None):
    p = Parser(description=__doc__.splitlines()[0])
    p.add_argument("--wing", default=None, help="wing definition (TOML); default the Table 5.1 hawkmoth")
    p.add_argument("--materials", default=",".join(MATERIAL_PAIRS),
                   help=f"comma-separated material pairs among {', '.join(MATERIAL_PAIRS)} (default all)")
    p.add_argument("--levels", type=int, default=4,
                   help="design starts per variable (1..12): at most levels^2 x 4 starts per material")
    p.add_argument("--confirm", type=int, default=CONFIRM,
                   help="stop a material's search once its best stable design has been reached by this many "
                        "starts (same power to 1e-6, same design to 1e-4; seeded random designs); 0 runs the whole "
                        "levels grid in grid order, as before")
    p.add_argument("--seed", type=int, default=0, help="seed of the random design starts (with --confirm)")
    p.add_argument("--intervals", type=int, default=40,
                   help=f"collocation intervals of the result (2..{MAX_INTERVALS})")
    p.add_argument("--search-intervals", type=int, default=20, help="collocation intervals of the search starts")
    p.add_argument("--degree", type=int, default=3, help="Radau collocation degree (1..9)")
    p.add_argument("--modes", type=int, default=2, help="wing modes in the dynamics (1..6); default 2")
    p.add_argument("--mesh-size-mm", type=float, default=3.0, help="FE element size of map and re-check (mm)")
    p.add_argument("--strain-limit-factor", type=float, default=1.0, help="fraction of each strain limit (0, 1]")
    p.add_argument("--deflection-bound", choices=("peak", "rms"), default=DEFLECTION_BOUND,
                   help="peak (default): the peak deflection at every node <= --peak-deflection-limit-over-span x "
                        "span (the small-deflection validity limit of the linear modal model); rms: the mass-weighted "
                        "RMS deflection <= --deflection-limit x span (the bound of before)")
    p.add_argument("--deflection-limit", type=float, default=DEFLECTION_LIMIT,
                   help="mass-weighted RMS deflection / span (with --deflection-bound rms; default 0.15)")
    p.add_argument("--peak-deflection-limit-over-span", type=float, default=PEAK_DEFLECTION_LIMIT,
                   help="peak deflection / span (with --deflection-bound peak, the default; default 0.1)")
    p.add_argument("--workers", type=int, default=None,
                   help="worker processes of the searches (1..64; default every core, FLAPOPT_WORKERS overrides)")
    p.add_argument("--out", default=None,
                   help="output directory (default: results/wing_design; results/wing_design-<wing name> for "
                        "another --wing, -<pairs> appended for a subset of --materials: no variant overwrites "
                        "another's results)")
    figures_flag(p, "skip the figures and the trade curves")
    p.add_argument("--json", action="store_true", help="print the summary as JSON")
    a = p.parse_args(argv)
    if not 1 <= a.levels <= 12:
        p.error(f"--levels must be an integer in 1..12, got {a.levels}")
    check_intervals(p, a.intervals, a.degree)
    check_intervals(p, a.search_intervals, a.degree, option="--search-intervals")
    if not 1 <= a.modes <= 6:
        p.error(f"--modes must be an integer in 1..6, got {a.modes}")
    if a.confirm < 0:
        p.error(f"--confirm must be an integer >= 0, got {a.confirm}")
    if a.workers is None:
        a.workers = min(64, default_workers())
    if not 1 <= a.workers <= 64:
        p.error(f"--workers must be an integer in 1..64, got {a.workers}")
    if not (math.isfinite(a.mesh_size_mm) and a.mesh_size_mm > 0):
        p.error(f"--mesh-size-mm must be a finite number > 0, got {a.mesh_size_mm}")
    pairs = [m.strip() for m in a.materials.split(",") if m.strip()]
    bad = [m for m in pairs if m not in MATERIAL_PAIRS]
    if bad or not pairs:
        p.error(f"--materials must name pairs among {', '.join(MATERIAL_PAIRS)}; got {', '.join(bad) or 'nothing'}")
    a.pairs = pairs
    return a


def default_out(defn, args) -> str:
    """``results/wing_design`` for the default run; the wing's name appended for another ``--wing``, the
    material pairs for a subset of ``--materials`` (one folder per variant)."""
    own = args.wing is not None and defn.name != "hawkmoth-ch5"
    subset = sorted(args.pairs) != sorted(MATERIAL_PAIRS)
    bound = args.deflection_bound if args.deflection_bound != DEFLECTION_BOUND else None
    return variant_folder("results/wing_design", wing=defn.name if own else None,
                          materials="+".join(args.pairs) if subset else None, deflection=bound)


def _definition(path):
    from flapopt.model.presets import preset_definition

    if path is None:
        return preset_definition("hawkmoth-ch5")
    return load_wing_file("--wing", path)  # every message names --wing and the file


def _row(res) -> dict:
    s = res.summary
    row = {"material": res.material, "success": res.success, "refinements": res.refinements,
           "starts": len(res.candidates), "starts_stable": sum(c["stable"] for c in res.candidates),
           "wall_time_s": res.wall_time_s}
    if s is not None:
        row.update({k: s[k] for k in ("design", "natural_frequencies_hz", "mode_labels", "frequency_ratio",
                                      "wing_mass_kg", "total_mass_kg", "power_rms_W", "power_rms_rigid_W",
                                      "compliance_ratio", "peak_strain", "strain_limit", "deflection_rms_m",
                                      "deflection_peak_m", "lift_to_weight", "floquet_max_abs", "status", "success",
                                      "active_bounds", "reasons")})
        row["intervals"] = res.problem.nlp.N
        row["map_degrees"] = list(res.problem.source.map.degrees)
    else:
        row["reasons"] = ["no start converged to a stable periodic optimum"]
    return row


def _parameters(args) -> dict:
    return {"strain_limit_factor": args.strain_limit_factor, "deflection_limit": args.deflection_limit,
            "peak_deflection_limit": args.peak_deflection_limit_over_span}


def _reference_options(design, spec, args) -> dict:
    # the rigid wing is solved from the four start kinematics only: interpreted kernels spare a C compile of ~12 s
    return {"design": design, "spec": spec, "intervals": args.intervals, "degree": args.degree,
            "mesh_size": args.mesh_size_mm * 1e-3, **({"kernels": "interpreted"} if design == "rigid" else {})}


def _reference(defn, design, spec, args):
    pb = WingDesignProblem(defn, **_reference_options(design, spec, args))
    return search(pb, levels=args.levels if design == "stiffness" else 1, kinematics=KINEMATICS,
                  workers=args.workers, parameters=_parameters(args))


REFERENCE_KEYS = ("name", "description", "power_rms_W", "compliance_ratio", "wing_mass_kg", "lift_to_weight",
                  "power_rms_nlp_W", "intervals", "success")


def main(argv=None) -> int:
    args = parse_args(argv)
    defn = _definition(args.wing)
    try:
        spec = DesignSpec(n_modes=args.modes, strain_limit_factor=args.strain_limit_factor,
                          deflection_limit=args.deflection_limit,
                          peak_deflection_limit=args.peak_deflection_limit_over_span,
                          deflection_bound=args.deflection_bound)
    except InputError as exc:  # the library names its field; say which option sets it
        option = next((o for k, o in _OPTIONS.items() if str(exc).startswith(k)), None)
        raise InputError(f"{option}: {exc}" if option else str(exc)) from None
    # everything that can be refused without a solve is refused before the output folder exists
    try:
        fuselage_mass(defn)  # a flier lighter than its two wings
    except InputError as exc:
        raise InputError(f"--wing {args.wing or '(default hawkmoth-ch5)'}: {exc}") from None
    check_mesh_size(defn, args.mesh_size_mm * 1e-3, "--mesh-size-mm")  # element count, thin plate
    out = output_directory(args.out if args.out is not None else default_out(defn, args))
    pending = {}  # path -> text: the definition files are written with the summary, at the end

    # 0. the design maps, FE modes and compiled kernels of every problem below, built in parallel (disk caches)
    options = {"spec": spec, "intervals": args.search_intervals, "degree": args.degree,
               "mesh_size": args.mesh_size_mm * 1e-3}
    warm_caches(defn, [_reference_options("stiffness", spec, args)] + [{"materials": p, **options} for p in args.pairs],
                workers=args.workers)

    # 1. the baselines: the rigid wing and the abstract ω₁ knob (own FE modes, every modulus scaled)
    rigid = _reference(defn, "rigid", spec, args)
    abstract = _reference(defn, "stiffness", spec, args)
    base = {}
    for name, r in (("rigid_optimum", rigid), ("abstract_optimum", abstract)):
        base[name] = None if r.summary is None else {k: r.summary[k] for k in (
            "power_rms_W", "power_rms_rigid_W", "compliance_ratio", "natural_frequencies_hz", "frequency_ratio",
            "wing_mass_kg", "deflection_rms_m", "success", "status", "active_bounds", "lift_to_weight")}
    p_rigid = base["rigid_optimum"]["power_rms_W"] if base["rigid_optimum"] else math.nan
    p_abs = base["abstract_optimum"]["power_rms_W"] if base["abstract_optimum"] else math.nan

    # 2. every material pair: search (stopped when its best is confirmed), refine, re-check; ranked
    ranking = rank_materials(defn, args.pairs, problem_options=options, warm=False, levels=args.levels,
                             kinematics=KINEMATICS, workers=args.workers, refine_intervals=args.intervals,
                             parameters=_parameters(args), confirm=args.confirm or None, seed=args.seed)
    rows, searches = [], {}
    for res in ranking:
        row = _row(res)
        searches[res.material] = search_report(res)
        row["search"] = {k: v for k, v in searches[res.material].items()
                         if k not in ("best_power_by_start", "power_by_start")}
        if res.summary is not None:
            row["saving_vs_rigid_optimum"] = 1.0 - res.summary["power_rms_W"] / p_rigid
            row["saving_survives_fraction"] = (p_rigid - res.summary["power_rms_W"]) / (p_rigid - p_abs)
            # 3. the three rigid references of this design, each with its Λ
            refs = references(res, rigid, kinematics=KINEMATICS, workers=args.workers)
            row["references"] = {k: None if v is None else {f: v[f] for f in REFERENCE_KEYS} for k, v in refs.items()}
            path = out / f"designed_{res.material.replace('+', '_')}.toml"
            pending[path] = _definition_text(res.problem, res.best)
            row["definition_file"] = str(path)
        rows.append(row)
    best = next((r for r in ranking if r.success), None)
    best_row = next((row for row in rows if best is not None and row["material"] == best.material), None)
    search_stats = _search_summary(searches, best)
    if best is None:
        summary = {"status": "no successful design", "ranking": rows, "baselines": base, "references": None,
                   "search": search_stats}
        with_provenance(summary)
        _write_all(pending)
        write_text(out / "summary.json", json.dumps(summary, indent=2, default=float))
        print(json.dumps(summary, indent=2, default=float) if args.json else "no successful design")
        return 1
    pending[out / "designed_wing.toml"] = _definition_text(best.problem, best.best)
    summary = dict(best.summary)
    summary.update({
        "definition_file": str(out / "designed_wing.toml"),
        "wing": defn.name,
        "reference_wing_mass_kg": defn.mass_properties().mass,
        "references": best_row["references"],
        "baselines": base,
        "search": search_stats,
        "saving_vs_rigid_optimum": 1.0 - best.summary["power_rms_W"] / p_rigid,
        "saving_vs_rigid_optimum_abstract": 1.0 - p_abs / p_rigid,
        "saving_survives_fraction": (p_rigid - best.summary["power_rms_W"]) / (p_rigid - p_abs),
        "ranking": rows,
        "intervals": args.intervals, "search_intervals": args.search_intervals, "degree": args.degree,
        "levels": args.levels, "confirm": args.confirm, "seed": args.seed,
        "strain_limit_factor": args.strain_limit_factor, "deflection_limit": args.deflection_limit,
        "peak_deflection_limit": args.peak_deflection_limit_over_span,
    })

    # 3. trade curves and figures
    if not args.no_figures:
        from flapopt.plotting.modes import mode_shape_figure
        from flapopt.plotting.wing_design import plot_mass_curves, plot_search_convergence, plot_strain_front

        # the trade curves are independent continuations: every one (each direction of a mass curve) in parallel,
        # the longest first (towards thin membranes most solves fail and are retried: 15-65 s against 1-5 s up)
        items = {r.material: (r.coarse_problem, r.coarse) for r in ranking if r.coarse is not None}
        tasks = [("down", m) for m in items] + [("strain", None), ("deflection", None)] + [("up", m) for m in items]

        def trade(task):
            kind, m = task
            if kind == "strain":
                return strain_front(best.problem, best.best)
            if kind == "deflection":
                return _deflection_sensitivity(best.problem, best.best)
            return mass_curve(*items[m], branch=kind)

        parts = dict(zip(tasks, parallel_map(trade, tasks, workers=args.workers), strict=True))
        front = parts["strain", None]
        curves = {m: join_branches(parts["up", m], parts["down", m]) for m in items}
        summary["strain_front"] = front
        summary["mass_curves"] = curves
        summary["deflection_sensitivity"] = parts["deflection", None]
        rmodes = best.problem.source.fresh_modes(best.problem.design_of(best.best))
        figs = [plot_mass_curves(out, curves, references={"rigid optimum (reference wing)": p_rigid,
                                                          "abstract ω₁ optimum (reference wing)": p_abs}),
                plot_strain_front(out, front, best.material),
                plot_search_convergence(out, {m: r["best_power_by_start"] for m, r in searches.items()},
                                        starts={m: r["power_by_start"] for m, r in searches.items()},
                                        confirm=args.confirm or None)]
        ddef = best.problem.definition_at(best.best)
        fig = mode_shape_figure(rmodes, strut=ddef.strut_curve() if ddef.strut is not None else None,
                                point_masses=ddef.point_masses, title=f"{ddef.name} (as built)")
        save_figure(fig, out / "designed_wing_modes.png", dpi=110)
        import matplotlib.pyplot as plt

        plt.close(fig)
        figs.append(str(out / "designed_wing_modes.png"))
        summary["figures"] = figs
    with_provenance(summary)  # versions, commit, command line, times
    text = json.dumps(summary, indent=2, default=_plain)
    table = markdown_table(summary)
    _write_all(pending)  # every file whole or not at all (flapopt.outputs), all after the last solve
    write_text(out / "summary.json", text)
    write_text(out / "table.md", table)
    write_text(out / "solution.json", best.best.to_json())
    if args.json:
        print(text)
    else:
        print(f"{'material':18s} {'success':7s} {'t (um)':>8s} {'d (mm)':>7s} {'f1, f2 (Hz)':>14s} {'m_w (mg)':>9s} "
              f"{'P_RMS (W)':>10s} {'Lambda':>7s} {'saving':>7s}")
        for r in rows:
            if "design" not in r:
                print(f"{r['material']:18s} {'False':7s} {'; '.join(r['reasons'])}")
                continue
            d = r["design"]
            f12 = ", ".join(f"{x:.1f}" for x in r["natural_frequencies_hz"][:2])
            print(f"{r['material']:18s} {r['success']!s:7s} {d.get('membrane_thickness_um', math.nan):8.2f} "
                  f"{d.get('strut_diameter_um', math.nan) / 1e3:7.3f} {f12:>14s} {r['wing_mass_kg'] * 1e6:9.2f} "
                  f"{r['power_rms_W']:10.5f} {r['compliance_ratio']:7.3f} {100 * r['saving_vs_rigid_optimum']:6.1f}%")
        print(f"rigid optimum {p_rigid:.5f} W, abstract-omega_1 optimum {p_abs:.5f} W")
        for key, ref in (summary["references"] or {}).items():
            if ref is not None:
                print(f"{best.material} vs {key:16s} {ref['power_rms_W']:.5f} W, {ref['wing_mass_kg'] * 1e6:.1f} mg: "
                      f"Lambda {ref['compliance_ratio']:.3f}")
        st = summary["search"]
        print(f"search: {st['starts_run']} of {st['starts_planned']} starts run, the best design reached by "
              f"{st['starts_at_best']}")
        print(f"wrote {out}/summary.json and {summary['definition_file']}")
    return 0


def _search_summary(searches: dict, best) -> dict:
    """The ``search`` keys of the summary: starts run over every material, the starts at the best design of the
    best material, the best few distinct designs over all materials (at the search's grid and map, before the
    refinement) and each material's own counts."""
    designs = sorted((d for r in searches.values() for d in r["best_designs"]), key=lambda d: d["power_rms_nlp_W"])
    own = searches.get(best.material) if best is not None else None
    any_report = next(iter(searches.values()), {})
    return {"starts_run": sum(r["starts_run"] for r in searches.values()),
            "starts_planned": sum(r["starts_planned"] for r in searches.values()),
            "starts_at_best": own["starts_at_best"] if own else 0, "material": best.material if best else None,
            "confirm": any_report.get("confirm"), "tolerance": any_report.get("tolerance"),
            "intervals": any_report.get("intervals"), "best_designs": designs[:5],
            "per_material": {m: {k: r[k] for k in ("starts_run", "starts_planned", "starts_converged", "starts_stable",
                                                    "starts_at_best", "best_power_by_start", "power_by_start")}
                             for m, r in searches.items()}}


def markdown_table(summary: dict) -> str:
    """The per-material ranking and the baselines as a markdown table (the one in docs/validation.md), and the
    three rigid references of every design."""
    refs = summary["baselines"]
    head = ("| design | membrane | strut | f₁, f₂ (Hz) | ω/ω₁ | wing mass (mg) | P_RMS (W) | Λ (same wing rigid) "
            "| saving vs rigid optimum | peak strain / limit (membrane, strut) | success |")
    lines = [head, "|" + "---|" * 11]
    for name, key in (("rigid wing (reference file)", "rigid_optimum"),
                      ("abstract ω₁ knob (own FE modes, moduli scaled)", "abstract_optimum")):
        r = refs[key]
        if r is None:
            continue
        f = ", ".join(f"{x:.1f}" for x in r["natural_frequencies_hz"][:2]) or "–"
        sav = 1.0 - r["power_rms_W"] / refs["rigid_optimum"]["power_rms_W"]
        lines.append(f"| {name} | – | – | {f} | {r['frequency_ratio']:.3f} | {1e6 * r['wing_mass_kg']:.1f} | "
                     f"{r['power_rms_W']:.4f} | {r['compliance_ratio']:.3f} | {100 * sav:+.1f} % | – | "
                     f"{r['success']} |")
    for r in summary["ranking"]:
        if "design" not in r:
            lines.append(f"| {r['material']} | | | | | | | | | | False: {'; '.join(r['reasons'])} |")
            continue
        d = r["design"]
        f = ", ".join(f"{x:.1f}" for x in r["natural_frequencies_hz"][:2])
        use = ", ".join(f"{r['peak_strain'][k] / r['strain_limit'][k]:.2f}" for k in r["strain_limit"])
        lines.append(f"| {r['material']} | {d['membrane_thickness_um']:.1f} µm | {d['strut_diameter_um'] / 1e3:.3f} mm "
                     f"| {f} | {r['frequency_ratio']:.3f} | {1e6 * r['wing_mass_kg']:.1f} | {r['power_rms_W']:.4f} | "
                     f"{r['compliance_ratio']:.3f} | {100 * r['saving_vs_rigid_optimum']:+.1f} % | {use} | "
                     f"{r['success']} |")
    lines += ["", "| design | wing mass (mg) | P_RMS (W) | reference | its wing mass (mg) | its P_RMS (W) | "
              "Λ = P_ref / P |", "|" + "---|" * 7]
    for r in summary["ranking"]:
        for key, ref in (r.get("references") or {}).items():
            if ref is None:
                lines.append(f"| {r['material']} | | | {key} | | | failed |")
                continue
            lines.append(f"| {r['material']} | {1e6 * r['wing_mass_kg']:.1f} | {r['power_rms_W']:.4f} | {key} | "
                         f"{1e6 * ref['wing_mass_kg']:.1f} | {ref['power_rms_W']:.4f} | "
                         f"{ref['compliance_ratio']:.3f} |")
    return "\n".join(lines) + "\n"


def _deflection_sensitivity(problem: WingDesignProblem, sol: Solution) -> list[dict]:
    """P_RMS of the best material as its deflection bound is lifted (warm-started continuation): the parameter
    ``peak_deflection_limit`` under the peak bound (the default; "both": the peak one), ``deflection_limit`` under
    the RMS bound; each entry's ``deflection_limit`` is the swept limit / span and ``parameter`` its name."""
    name = "deflection_limit" if problem.spec.deflection_bound == "rms" else "peak_deflection_limit"
    base = float(sol.parameters[name])
    vals = [base * f for f in (1.0, 1.5, 2.0, 3.0, 5.0)]
    sols = sweep(problem.nlp, name, vals, start=sol, parameters=dict(sol.parameters), ok=lambda r: r.converged,
                 give_up=SWEEP_GIVE_UP)
    return [{"parameter": name, "deflection_limit": s.sweep_value, "converged": s.converged,
             "stable": bool(s.converged and s.stable),
             "power_rms_W": problem.power_rms_nlp(s) if s.converged else None,
             "design": problem.design_of(s) if s.converged else None,
             "natural_frequencies_hz": frequencies_hz(s) if s.converged else None} for s in sols]


def _definition_text(problem, sol) -> str:
    from flapopt.model.wing_file import dumps_wing_definition

    return dumps_wing_definition(problem.definition_at(sol))


def _write_all(pending: dict) -> None:
    for path, text in pending.items():
        write_text(path, text)


def _plain(o):
    if isinstance(o, np.ndarray):
        return o.tolist()
    if isinstance(o, np.generic):
        return o.item()
    return float(o)


# -- batch interface (flapopt batch): build once per worker, solve many ------------------------------

#: The ``[fixed]`` settings of ``build_problem``, checked by flapopt batch before the problem is built:
#: the ranges of the script's own options.
FIXED_INFO = {
    "materials": {"type": "string", "choices": list(MATERIAL_PAIRS)},
    "wing": {"type": "string", "doc": "wing definition file (default: the Table 5.1 hawkmoth)"},
    **grid_rules((MIN_INTERVALS, MAX_INTERVALS), DEGREE_RANGE),
    "modes": {"type": "integer", "ge": MODES_RANGE[0], "le": MODES_RANGE[1], "doc": "wing modes in the dynamics"},
    "mesh_size_mm": {"type": "number", "gt": 0.0, "unit": "mm", "doc": "FE element size"},
    "box": {"type": "table", "doc": "design variable -> [lo, hi] (SI)"},
}


class _BatchWingDesign:
    """The co-design in the batch protocol: ``solve(params, start=, seed=, ...) -> Solution``.

    A case succeeds as the script's designs do: converged and confirmed by the as-built re-check
    (``recheck=True``: the wing rebuilt from its own definition, fresh FE, re-simulated).
    """

    parameters = {"strain_limit_factor": 1.0, "deflection_limit": DEFLECTION_LIMIT,
                  "peak_deflection_limit": PEAK_DEFLECTION_LIMIT, "damping_ratio": 0.01}
    # the ranges are the problem's own declarations (flapopt.design.declarations); the peak bound (the default
    # spec's) shares the RMS one's range, a fraction of the span
    parameter_info = batch_parameter_info(strain_limit_factor="strain_limit_factor",
                                          deflection_limit="deflection_limit",
                                          peak_deflection_limit=("deflection_limit", "peak deflection / span"),
                                          damping_ratio="damping_ratio")
    default_time_limit_s = 300.0  # a cold co-design solve takes ~1 s at N = 20; 400 iterations a few s at N = 40

    def __init__(self, materials: str = "mylar+cfrp", wing: str | None = None, intervals: int = 40, degree: int = 3,
                 modes: int = 2, mesh_size_mm: float = 3.0, box: dict | None = None):
        if materials not in MATERIAL_PAIRS:
            raise ValueError(f"materials must be one of {', '.join(MATERIAL_PAIRS)}, got {materials!r}")
        box = None if box is None else {k: (float(v[0]), float(v[1])) for k, v in box.items()}
        self.problem = WingDesignProblem(_definition(wing), materials, spec=DesignSpec(n_modes=modes), box=box,
                                         intervals=intervals, degree=degree, mesh_size=mesh_size_mm * 1e-3)

    def solve(self, params: dict, *, start: int = 0, seed: int = 0, max_iter=None, warm_start=None):
        unknown = set(params) - set(self.parameters)
        if unknown:
            raise ValueError(f"unknown co-design parameter(s): {sorted(unknown)}; allowed: {sorted(self.parameters)}")
        pb = self.problem
        pars = pb.parameters(**{k: params.get(k) for k in self.parameters})
        warm = warm_start if isinstance(warm_start, Solution) and warm_start.nlp is pb.nlp else None
        w0 = None
        if warm is None:
            rng = np.random.default_rng([seed, start])
            design = {v.name: float(v.lower * (v.upper / v.lower) ** rng.uniform(0.1, 0.9))
                      for v in pb.source.variables}
            w0 = pb.start(design=design, roll_amplitude=math.radians(rng.uniform(50, 70)),
                          pitch_amplitude=math.radians(rng.uniform(45, 70)), pitch_phase=rng.uniform(1.4, 1.8),
                          parameters=pars)
        return pb.solve(w0, parameters=pars, warm=warm, max_iter=max_iter, recheck=True)


def build_problem(**settings):
    """Factory for ``flapopt batch``: settings ``materials``, ``wing``, ``intervals``, ``degree``, ``modes``,
    ``mesh_size_mm``, ``box`` (variable -> [lo, hi], SI; see :data:`FIXED_INFO`)."""
    return _BatchWingDesign(**settings)


build_problem.fixed_info = FIXED_INFO


if __name__ == "__main__":
    sys.exit(run(main))
