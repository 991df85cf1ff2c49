"""``flapopt modes``: natural modes of a clamped flat-plate wing (Kirchhoff plate FE).

Example (the Ch. 5 wing of the seed with E = 1 GPa)::

    flapopt modes --planform semi-ellipse --span-mm 51.9 --chord-mm 23.25 \\
        --thickness-um 41 --density-kg-m3 1200 --youngs-modulus-pa 1e9 --poisson-ratio 0 --json

``--chord-mm`` is the maximum chord: 2b for the semi-ellipse (centred on x = 0), the root chord
for the triangle (apex at the tip, isosceles) and the rectangle. The root edge y = 0 is clamped.
Flag units are mm / µm as named; everything printed is SI (Hz for frequencies).

Allowed input (anything else is refused with exit status 2 before meshing):

* span and chord in [0.01, 10 000] mm; thickness ≥ 0.01 µm and at most a tenth of the smaller of
  span and chord (Kirchhoff thin-plate theory, Eq. 2.8, needs t ≪ the in-plane size);
* density in [0.1, 100 000] kg/m³ and Young's modulus in [10³, 10¹³] Pa (aerogels to osmium, gels
  to diamond; the limits keep E t³ and ρ t clear of overflow and underflow);
* Poisson's ratio in [0, 0.5); 1 to 50 modes;
* mesh size at most half the smaller of span and chord, and a mesh of at most
  :data:`MAX_ELEMENTS` triangles, estimated before meshing as 4 A / (√3 h²) for planform area A
  and mesh size h (the area of an equilateral triangle of side h is √3 h²/4; the estimate is
  within a few per cent of the mesher's count). 20 000 triangles take ≈ 2 GB and ≈ 40 s (the
  default mesh, h = min(span, chord)/12, has ≈ 550 on the seed's wing, ≈ 150 MB and 1.5 s).
"""

from __future__ import annotations

import argparse
import json
import math
import sys

import numpy as np

from flapopt.cli._script import check_png_target, write_png
from flapopt.errors import InputError, check_finite_result, check_int_range

PLANFORMS = ("semi-ellipse", "triangle", "rectangle")
LENGTH_RANGE_MM = (0.01, 10_000.0)
MIN_THICKNESS_UM = 0.01
MAX_THICKNESS_RATIO = 0.1
"""Largest thickness / min(span, chord) for Kirchhoff plate theory (= flapopt.model.wing.THIN_PLATE_RATIO,
kept literal so that ``flapopt --help`` imports no physics; a test keeps the two equal)."""
DENSITY_RANGE = (0.1, 1e5)
YOUNGS_MODULUS_RANGE = (1e3, 1e13)
MAX_MODES = 50
MAX_ELEMENTS = 20_000
"""Largest estimated mesh (triangles) the command builds: ≈ 2 GB of memory, ≈ 40 s
(= flapopt.fem.mesh.MAX_ELEMENTS, kept literal for the help text; a test keeps the two equal)."""
AREA_FACTOR = {"semi-ellipse": math.pi / 4.0, "triangle": 0.5, "rectangle": 1.0}
"""Planform area / (span × maximum chord)."""


def register(subparsers) -> None:
    p = subparsers.add_parser("modes", help="natural modes of a clamped plate wing (scikit-fem)",
                              description=__doc__.splitlines()[0])
    lo, hi = LENGTH_RANGE_MM
    p.add_argument("--planform", required=True, choices=PLANFORMS, help="planform shape")
    p.add_argument("--span-mm", type=float, required=True, help=f"span R (mm), in [{lo:g}, {hi:g}]")
    p.add_argument("--chord-mm", type=float, required=True,
                   help=f"maximum chord (mm): 2b, or the root chord; in [{lo:g}, {hi:g}]")
    p.add_argument("--thickness-um", type=float, required=True,
                   help=f"plate thickness t (µm), >= {MIN_THICKNESS_UM:g} and <= min(span, chord)/10 (thin plate)")
    p.add_argument("--density-kg-m3", type=float, required=True,
                   help=f"density ρ (kg/m³), in [{DENSITY_RANGE[0]:g}, {DENSITY_RANGE[1]:g}]")
    p.add_argument("--youngs-modulus-pa", type=float, required=True,
                   help=f"Young's modulus E (Pa), in [{YOUNGS_MODULUS_RANGE[0]:g}, {YOUNGS_MODULUS_RANGE[1]:g}]")
    p.add_argument("--poisson-ratio", type=float, default=0.3, help="ν in [0, 0.5) (default 0.3)")
    p.add_argument("--modes", type=int, default=4, help=f"number of modes, 1 to {MAX_MODES} (default 4)")
    p.add_argument("--mesh-size-mm", type=float, default=None,
                   help="target element size (mm), at most min(span, chord)/2; default min(span, chord)/12; "
                        f"the mesh may have at most {MAX_ELEMENTS} triangles, estimated 4 A / (sqrt(3) h^2) "
                        "for planform area A (≈ 2 GB, 40 s)")
    p.add_argument("--json", action="store_true", help="print the result as JSON")
    p.add_argument("--plot", metavar="FILE.png", default=None,
                   help="draw the mode shapes over the planform (PNG; the directory must exist; a device such "
                        "as /dev/stdout is written through)")
    p.set_defaults(handler=run)


def _planform(args):
    from flapopt.fem.plate import rectangle_planform, triangle_planform
    from flapopt.model.wing import SemiEllipse

    R, C = args.span_mm * 1e-3, args.chord_mm * 1e-3
    if args.planform == "semi-ellipse":
        return SemiEllipse(R, 0.5 * C, 0.0)
    if args.planform == "triangle":
        return triangle_planform(R, C, apex="tip")
    return rectangle_planform(R, C)


def _check(args) -> None:
    """Refuse out-of-range options (module notes) before anything is meshed or solved."""
    lo, hi = LENGTH_RANGE_MM
    for name in ("span_mm", "chord_mm"):
        v = getattr(args, name)
        if not (math.isfinite(v) and lo <= v <= hi):
            raise InputError(f"{_opt(name)} must be a number in [{lo:g}, {hi:g}] mm, got {v!r}")
    t = args.thickness_um
    if not (math.isfinite(t) and MIN_THICKNESS_UM <= t):
        raise InputError(f"--thickness-um must be a number >= {MIN_THICKNESS_UM:g} µm, got {t!r}")
    from flapopt.model.wing import check_thin_plate  # the one thin-plate check of every path that builds a plate

    check_thin_plate("--thickness-um", t * 1e-6, args.span_mm * 1e-3, args.chord_mm * 1e-3)
    for name, (vlo, vhi) in (("density_kg_m3", DENSITY_RANGE), ("youngs_modulus_pa", YOUNGS_MODULUS_RANGE)):
        v = getattr(args, name)
        if not (math.isfinite(v) and vlo <= v <= vhi):
            raise InputError(f"{_opt(name)} must be a number in [{vlo:g}, {vhi:g}], got {v!r}")
    if not (math.isfinite(args.poisson_ratio) and 0.0 <= args.poisson_ratio < 0.5):
        raise InputError(f"--poisson-ratio must lie in [0, 0.5), got {args.poisson_ratio!r}")
    check_int_range("--modes", args.modes, 1, MAX_MODES)
    small = min(args.span_mm, args.chord_mm)
    h = args.mesh_size_mm if args.mesh_size_mm is not None else small / 12.0
    if not (math.isfinite(h) and 0 < h <= 0.5 * small):
        raise InputError(f"--mesh-size-mm must lie in (0, {0.5 * small:g}] (half the smaller of span and chord), "
                         f"got {args.mesh_size_mm!r}")
    from flapopt.fem.mesh import check_mesh_elements  # the limit every FE mesh shares

    check_mesh_elements("--mesh-size-mm", AREA_FACTOR[args.planform] * args.span_mm * args.chord_mm * 1e-6, h * 1e-3)
    if args.plot is not None:
        check_png_target("--plot", args.plot)



def estimated_elements(planform: str, span_mm: float, chord_mm: float, h_mm: float) -> float:
    """Triangles the mesher makes for mesh size ``h_mm``: 4 A / (√3 h²) (equilateral lattice,
    :func:`flapopt.fem.mesh.estimated_elements`)."""
    from flapopt.fem.mesh import estimated_elements as estimate

    return estimate(AREA_FACTOR[planform] * span_mm * chord_mm, h_mm)


def _opt(name: str) -> str:
    return "--" + name.replace("_", "-")


def run(args: argparse.Namespace) -> int:
    _check(args)
    from flapopt.fem.plate import modal_analysis
    from flapopt.model.wing import MassProperties

    pf = _planform(args)
    t = args.thickness_um * 1e-6
    try:
        res = modal_analysis(pf, thickness=t, density=args.density_kg_m3, youngs_modulus=args.youngs_modulus_pa,
                             poisson_ratio=args.poisson_ratio, n_modes=args.modes,
                             mesh_size=None if args.mesh_size_mm is None else args.mesh_size_mm * 1e-3)
    except InputError as exc:  # the library names its own parameters; say which option to change
        msg = str(exc)
        if msg.startswith("n_modes"):
            raise InputError(f"--modes {args.modes} {msg.split(' ', 3)[-1]}: lower --modes or refine "
                             "--mesh-size-mm") from exc
        if "mesh" in msg:
            raise InputError(f"--mesh-size-mm: {msg}") from exc
        raise
    exact = MassProperties.from_planform(pf, areal_density=args.density_kg_m3 * t)
    pad = np.zeros((res.n_modes, 1))
    out = {
        "planform": args.planform,
        "natural_frequencies_hz": res.natural_frequency_hz.tolist(),
        "a_sqrtkg_m": np.hstack([res.a, pad]).tolist(),
        "b_sqrtkg_m": np.hstack([res.b, pad]).tolist(),
        "a_nodal_sqrtkg_m": np.hstack([res.a_nodal, pad]).tolist(),
        "classification": list(res.labels),
        "mass_share_bending_torsion_chordwise": res.fractions.tolist(),
        "mass_kg": res.mass,
        "mass_exact_planform_kg": exact.mass,
        "I_xx_kg_m2": float(res.second_moments[1]),
        "I_yy_kg_m2": float(res.second_moments[0]),
        "element": res.element,
        "n_elements": int(res.triangles.shape[0]),
        "clamp": "root edge y = 0: w = 0, grad w = 0",
    }
    check_finite_result("the modal analysis", out)
    if args.plot:
        _plot(res, args.plot)
        out["plot"] = args.plot
    if args.json:
        sys.stdout.write(json.dumps(out, indent=2, allow_nan=False) + "\n")
        return 0
    print(f"{args.planform} wing: mass {res.mass * 1e6:.4g} mg (exact planform {exact.mass * 1e6:.4g} mg), "
          f"I_xx {res.second_moments[1]:.4g} kg m^2, {res.element} elements: {res.triangles.shape[0]}")
    print(f"{'k':>3} {'f (Hz)':>12} {'class':>10} {'a_x (sqrt(kg) m)':>18} {'a_y (sqrt(kg) m)':>18}")
    for k in range(res.n_modes):
        print(f"{k + 1:>3} {res.natural_frequency_hz[k]:>12.5g} {res.labels[k]:>10} "
              f"{res.a[k, 0]:>18.5g} {res.a[k, 1]:>18.5g}")
    if args.plot:
        print(f"mode shapes drawn in {args.plot}")
    return 0


def _plot(res, path: str) -> None:
    import matplotlib.pyplot as plt

    from flapopt.plotting.modes import mode_shape_figure

    fig = mode_shape_figure(res, mesh=True)
    try:
        write_png("--plot", fig, path)  # an OSError here (disk full) is a runtime fault: the CLI says so, exit 1
    finally:
        plt.close(fig)
