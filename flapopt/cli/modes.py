"""``flapopt modes``: natural modes of a clamped flat-plate wing (Kirchhoff plate FE).

Example (the Ch. 5 wing of the seed with E = 1 GPa)::

    flapopt modes --planform semi-ellipse --span-mm 51.9 --chord-mm 23.25 \\
        --thickness-um 41 --density-kg-m3 1200 --youngs-modulus-pa 1e9 --poisson-ratio 0 --json

``--chord-mm`` is the maximum chord: 2b for the semi-ellipse (centred on x = 0), the root chord
for the triangle (apex at the tip, isosceles) and the rectangle. The root edge y = 0 is clamped.
Flag units are mm / µm as named; everything printed is SI (Hz for frequencies).
"""

from __future__ import annotations

import argparse
import json
import math
import sys

import numpy as np

from flapopt.errors import InputError

PLANFORMS = ("semi-ellipse", "triangle", "rectangle")


def register(subparsers) -> None:
    p = subparsers.add_parser("modes", help="natural modes of a clamped plate wing (scikit-fem)",
                              description=__doc__.splitlines()[0])
    p.add_argument("--planform", required=True, choices=PLANFORMS)
    p.add_argument("--span-mm", type=float, required=True, help="span R (mm)")
    p.add_argument("--chord-mm", type=float, required=True, help="maximum chord (mm): 2b, or the root chord")
    p.add_argument("--thickness-um", type=float, required=True, help="plate thickness t (µm)")
    p.add_argument("--density-kg-m3", type=float, required=True, help="density ρ (kg/m³)")
    p.add_argument("--youngs-modulus-pa", type=float, required=True, help="Young's modulus E (Pa)")
    p.add_argument("--poisson-ratio", type=float, default=0.3, help="ν (default 0.3)")
    p.add_argument("--modes", type=int, default=4, help="number of modes (default 4)")
    p.add_argument("--mesh-size-mm", type=float, default=None,
                   help="target element size (mm); default min(span, chord)/12")
    p.add_argument("--json", action="store_true", help="print the result as JSON")
    p.add_argument("--plot", metavar="FILE.png", default=None, help="draw the mode shapes over the planform")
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
    for name in ("span_mm", "chord_mm", "thickness_um", "density_kg_m3", "youngs_modulus_pa"):
        v = getattr(args, name)
        if not (math.isfinite(v) and v > 0):
            raise InputError(f"--{name.replace('_', '-')} must be a finite number > 0, got {v!r}")
    if args.mesh_size_mm is not None and not (math.isfinite(args.mesh_size_mm) and args.mesh_size_mm > 0):
        raise InputError(f"--mesh-size-mm must be > 0, got {args.mesh_size_mm!r}")
    if not (math.isfinite(args.poisson_ratio) and 0.0 <= args.poisson_ratio < 0.5):
        raise InputError(f"--poisson-ratio must lie in [0, 0.5), got {args.poisson_ratio!r}")
    if not 1 <= args.modes <= 50:
        raise InputError(f"--modes must be between 1 and 50, got {args.modes}")
    if args.plot is not None and not args.plot.lower().endswith(".png"):
        raise InputError(f"--plot must name a .png file, got {args.plot!r}")


def run(args: argparse.Namespace) -> int:
    _check(args)
    from flapopt.fem.plate import modal_analysis
    from flapopt.model.wing import MassProperties

    pf = _planform(args)
    t = args.thickness_um * 1e-6
    res = modal_analysis(pf, thickness=t, density=args.density_kg_m3, youngs_modulus=args.youngs_modulus_pa,
                         poisson_ratio=args.poisson_ratio, n_modes=args.modes,
                         mesh_size=None if args.mesh_size_mm is None else args.mesh_size_mm * 1e-3)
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
    if args.plot:
        _plot(res, args.plot)
        out["plot"] = args.plot
    if args.json:
        sys.stdout.write(json.dumps(out, indent=2) + "\n")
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
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.tri import Triangulation

    n = res.n_modes
    cols = min(n, 4)
    rows = int(math.ceil(n / cols))
    fig, axes = plt.subplots(rows, cols, figsize=(3.2 * cols, 3.6 * rows), squeeze=False)
    tri = Triangulation(res.points[:, 0] * 1e3, res.points[:, 1] * 1e3, res.triangles)
    for k, ax in enumerate(axes.ravel()):
        if k >= n:
            ax.axis("off")
            continue
        phi = res.nodal_shape[:, k]
        lim = float(np.max(np.abs(phi)))
        cs = ax.tricontourf(tri, phi, levels=21, cmap="RdBu_r", vmin=-lim, vmax=lim)
        ax.tricontour(tri, phi, levels=[0.0], colors="k", linewidths=0.8)
        ax.triplot(tri, color="0.6", linewidth=0.2)
        ax.set_aspect("equal")
        ax.set_title(f"mode {k + 1}: {res.natural_frequency_hz[k]:.4g} Hz\n{res.labels[k]}", fontsize=9)
        ax.set_xlabel("x (mm)")
        ax.set_ylabel("y (mm)")
        fig.colorbar(cs, ax=ax, shrink=0.7, label="phi (1/sqrt(kg))")
    fig.tight_layout()
    try:
        fig.savefig(path, dpi=110)
    except OSError as exc:
        raise InputError(f"--plot: cannot write {path!r} ({exc})") from exc
    finally:
        plt.close(fig)
