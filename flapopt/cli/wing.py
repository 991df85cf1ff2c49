"""``flapopt wing show FILE``: mass, inertia and FE modes of a wing definition file.

Example (a shipped preset)::

    flapopt wing show flapopt/data/wings/hawkmoth-ch5.toml --modes 4 --figure modes.png
    flapopt wing show my-wing.toml --json

Prints the wing's mass (membrane, strut, point masses), its inertia about the root (Eq. 4.8),
and the first modes: natural frequency (Hz), class (bending / torsion / chordwise), a_k and b_k
(Eq. 2.11–2.12, √kg·m) and the peak modal strains per unit modal amplitude of membrane and
strut (Eq. 2.26–2.28). ``--figure`` draws the mode shapes over the planform (PNG). A malformed
file exits with status 2 and one line naming ``FILE:section.key``.
"""

from __future__ import annotations

import argparse
import json
import math
import sys

import numpy as np

from flapopt.errors import InputError

G_MM2 = 1e-9


def register(subparsers) -> None:
    p = subparsers.add_parser("wing", help="wing definition files: show mass, inertia and FE modes",
                              description=__doc__.splitlines()[0])
    sub = p.add_subparsers(dest="wing_command", metavar="ACTION", parser_class=type(p))
    sub.required = True
    s = sub.add_parser("show", help="mass, inertia and the first FE modes of a wing definition file",
                       description="Mass, inertia and the first FE modes of a wing definition (TOML).")
    s.add_argument("file", metavar="FILE", help="wing definition (.toml), see docs/wings.md")
    s.add_argument("--modes", type=int, default=4, help="number of modes (default 4)")
    s.add_argument("--mesh-size-mm", type=float, default=None,
                   help="FE element size (mm); default min(span, max chord)/12")
    s.add_argument("--json", action="store_true", help="print the result as JSON (SI units, Hz)")
    s.add_argument("--figure", metavar="PATH.png", default=None, help="draw the mode shapes (PNG)")
    s.set_defaults(handler=run)


def _check(args) -> None:
    if not 1 <= args.modes <= 30:
        raise InputError(f"--modes must be between 1 and 30, got {args.modes}")
    if args.mesh_size_mm is not None and not (math.isfinite(args.mesh_size_mm) and args.mesh_size_mm > 0):
        raise InputError(f"--mesh-size-mm must be a finite number > 0, got {args.mesh_size_mm!r}")
    if args.figure is not None:
        from flapopt.cli._script import check_png_target

        check_png_target("--figure", args.figure)  # before the FE work: a typo costs nothing


def summary(defn, res) -> dict:
    """The JSON summary of a definition and its :class:`~flapopt.fem.wing_modes.WingModes` (SI, Hz)."""
    mp = defn.mass_properties()
    pad = np.zeros((res.n_modes, 1))
    return {
        "name": defn.name,
        "source": defn.source,
        "span_m": defn.planform.span,
        "area_m2": defn.planform.area,
        "mass_kg": mp.mass,
        "mass_breakdown_kg": defn.mass_breakdown(),
        "inertia_kg_m2": {"I_xx": mp.I_xx, "I_yy": mp.I_yy, "I_xy": mp.I_xy, "I_zz": mp.I_zz},
        "fe_mass_kg": res.mass_properties.mass,
        "membrane_material": defn.membrane.material.name,
        "strut_material": None if defn.strut is None else defn.strut.material.name,
        "natural_frequencies_hz": res.natural_frequency_hz.tolist(),
        "classification": list(res.labels),
        "mass_share_bending_torsion_chordwise": res.fractions.tolist(),
        "a_sqrtkg_m": np.hstack([res.a, pad]).tolist(),
        "b_sqrtkg_m": np.hstack([res.b, pad]).tolist(),
        "membrane_strain_peak_per_unit_q": res.membrane_strain_peak.tolist(),
        "strut_strain_peak_per_unit_q": res.strut_strain_peak.tolist(),
        "damping_ratio": defn.damping_ratio,
        "body_mass_kg": defn.flier.body_mass,
        "flapping_frequency_hz": defn.flier.frequency,
        "n_elements": res.n_elements,
        "mesh_size_m": res.mesh_size,
        "clamp": defn.clamp.kind,
    }


def run(args: argparse.Namespace) -> int:
    _check(args)
    from flapopt.fem.wing_modes import check_mesh_size, wing_modes
    from flapopt.model.wing_file import load_wing_definition

    defn = load_wing_definition(args.file)
    h = None if args.mesh_size_mm is None else args.mesh_size_mm * 1e-3
    check_mesh_size(defn, h, "--mesh-size-mm")  # element count, before any meshing
    try:
        res = wing_modes(defn, n_modes=args.modes, mesh_size=h)
    except InputError as exc:  # the library names n_modes; say which option to change
        if str(exc).startswith("n_modes"):
            raise InputError(f"--modes {args.modes}: {exc}; lower --modes or refine --mesh-size-mm") from None
        raise
    out = summary(defn, res)
    out["file"] = args.file
    if args.figure:
        plot_modes(defn, res, args.figure)
        out["figure"] = args.figure
    if args.json:
        sys.stdout.write(json.dumps(out, indent=2) + "\n")
        return 0
    mb = out["mass_breakdown_kg"]
    I = out["inertia_kg_m2"]
    print(f"{defn.name}: span {defn.planform.span * 1e3:.4g} mm, area {defn.planform.area * 1e6:.4g} mm^2, "
          f"membrane {defn.membrane.thickness * 1e6:.4g} um {defn.membrane.material.name}"
          + ("" if defn.strut is None else f", strut {defn.strut.section} {defn.strut.material.name}"))
    print(f"mass {mb['total'] * 1e6:.5g} mg (membrane {mb['membrane'] * 1e6:.5g}, strut {mb['strut'] * 1e6:.5g}, "
          f"point masses {mb['point_masses'] * 1e6:.5g}); FE mesh {res.mass_properties.mass * 1e6:.5g} mg")
    print(f"inertia about the root (g mm^2): I_xx {I['I_xx'] / G_MM2:.5g}, I_yy {I['I_yy'] / G_MM2:.5g}, "
          f"I_xy {I['I_xy'] / G_MM2:.5g}, I_zz {I['I_zz'] / G_MM2:.5g}")
    print(f"{res.n_elements} Argyris elements, h = {res.mesh_size * 1e3:.3g} mm, clamp: {defn.clamp.kind}")
    print(f"{'k':>2} {'f (Hz)':>10} {'class':>9} {'a_x':>11} {'a_y':>11} {'b_x':>11} {'b_y':>11}"
          f" {'eps_mem/q':>10} {'eps_strut/q':>11}   (a, b in sqrt(kg) m; strains per unit q)")
    for k in range(res.n_modes):
        print(f"{k + 1:>2} {res.natural_frequency_hz[k]:>10.5g} {res.labels[k]:>9} {res.a[k, 0]:>11.4e} "
              f"{res.a[k, 1]:>11.4e} {res.b[k, 0]:>11.4e} {res.b[k, 1]:>11.4e} "
              f"{res.membrane_strain_peak[k]:>10.4g} {res.strut_strain_peak[k]:>11.4g}")
    if args.figure:
        print(f"mode shapes drawn in {args.figure}")
    return 0


def plot_modes(defn, res, path: str) -> None:
    """Mode shapes φ_k over the planform, nodal lines, the strut and point masses (PNG)."""
    import matplotlib.pyplot as plt

    from flapopt.cli._script import write_png
    from flapopt.plotting.modes import mode_shape_figure

    fig = mode_shape_figure(res, strut=defn.strut_curve() if defn.strut is not None else None,
                            point_masses=defn.point_masses, title=defn.name)
    try:  # whole or not at all, a device written through; a full disk: one line naming it, exit 1
        write_png("--figure", fig, path)
    finally:
        plt.close(fig)
