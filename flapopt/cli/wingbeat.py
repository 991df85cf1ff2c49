"""``flapopt wingbeat``: evaluate one wingbeat of a preset or a wing definition file with harmonic kinematics.

Allowed input (anything else is refused with exit status 2 before any integration):

* amplitudes ``--roll/pitch/deviation-amplitude-deg`` in [-180, 180] (the seed's bounds, Eq. 5.18);
* phases ``--pitch/deviation-phase-rad`` in [-2π, 2π] (the seed wraps them into [0, 2π], §5.3);
* ``--frequency-hz`` in [0.1, 2000]: flapping fliers span ≈ 1 Hz (large birds) to ≈ 1000 Hz
  (midges); a decade below and a factor 2 above leave room without overflow at the extremes;
* ``--natural-frequency-hz`` between 0.01 and 100 times the flapping frequency (Φ = ω₁/ω of
  §5.2). The seed studies 0 ≤ Φ ≤ 5 (Fig. 5.2) and ω₁ ≤ 500 Hz = 20 ω (Eq. 5.19). Above, the
  integrator (CVODES, 200 000 steps a period) needs more steps than it may take: undamped, it
  fails near Φ = 1000 and succeeds at Φ = 400, so Φ ≤ 100 keeps a factor 4. Below Φ = 0.01 the
  mode's period is more than 100 wingbeats: the wing has no stiffness to speak of and the linear
  small-deflection model (Eq. 2.14) says nothing;
* ``--damping-ratio`` in [0, 1]: modal damping of a wing structure is light (the seed uses
  ζ = 0.01); ζ = 1 is critical damping, beyond it the mode no longer vibrates;
* ``--n-times`` in [16, 100000]: the seed samples 1000 points a wingbeat; 100 000 takes ≈ 2 s
  and ≈ 0.2 GB, 10⁶ already ≈ 1 GB.

Elastic wings use their own mode shapes; a wing never borrows another insect's. ``hawkmoth-ch5``
keeps its Table 5.1 modal data; every other preset given ``--natural-frequency-hz`` gets the FE
modes of its own definition file (:func:`flapopt.fem.wing_modes.preset_modal_data`: its planform,
membrane and mass, mode 1 put at the frequency by stiffness scaling, ω ∝ √E). ``--wing FILE``
evaluates a wing definition (``docs/wings.md``): its flier, its aerodynamic coefficients and its
own FE modes (``--rigid`` for the rigid wing; ``--natural-frequency-hz`` rescales its stiffness).
``--modes`` sets how many FE modes (presets without modal data, ``--wing``). A non-finite result
is a runtime fault (exit status 1), never a NaN in the output.
"""

from __future__ import annotations

import argparse
import json
import math

from flapopt.errors import ComputeError, InputError, check_finite_result, check_int_range, check_range

MAX_AMPLITUDE_DEG = 180.0
MAX_PHASE_RAD = 2.0 * math.pi
FREQUENCY_RANGE_HZ = (0.1, 2000.0)
FREQUENCY_RATIO_RANGE = (0.01, 100.0)
"""Allowed natural frequency / flapping frequency Φ (see the module notes)."""
DAMPING_RATIO_RANGE = (0.0, 1.0)
N_TIMES_RANGE = (16, 100_000)
MODES_RANGE = (1, 12)
"""FE modes of a wing file or a preset without modal data (the design map's limit, 12)."""
DEFAULT_PRESET = "hawkmoth-ch4"


def register(sub) -> None:
    p = sub.add_parser(
        "wingbeat", help="evaluate one wingbeat of a preset (forces, moments, power)",
        description="Evaluate one steady wingbeat with harmonic kinematics n = n0 sin(2 pi f t + phi) "
                    "(seed §4.2.1). Defaults are the seed's. Out-of-range values are refused (exit 2).")
    p.add_argument("--preset", default=None,
                   help="hawkmoth-ch4 (default), hawkmoth-ch5, bumblebee or fruitfly; a preset's wing is rigid "
                        "unless --natural-frequency-hz is given (then elastic with its own FE modes), except "
                        "hawkmoth-ch5, elastic with its Table 5.1 mode")
    p.add_argument("--wing", metavar="FILE", default=None,
                   help="a wing definition file (TOML, docs/wings.md) instead of a preset: its flier, "
                        "coefficients and own FE modes")
    amp = f"in [-{MAX_AMPLITUDE_DEG:g}, {MAX_AMPLITUDE_DEG:g}] (seed Eq. 5.18)"
    p.add_argument("--roll-amplitude-deg", type=float, default=60.0, help=f"roll amplitude alpha_0, {amp}; default 60")
    p.add_argument("--pitch-amplitude-deg", type=float, default=45.0, help=f"pitch amplitude beta_0, {amp}; default 45")
    p.add_argument("--pitch-phase-rad", type=float, default=0.5 * math.pi,
                   help="pitch phase, in [-2 pi, 2 pi]; default pi/2")
    p.add_argument("--deviation-amplitude-deg", type=float, default=0.0,
                   help=f"stroke-deviation amplitude gamma_0, {amp}; default 0")
    p.add_argument("--deviation-phase-rad", type=float, default=0.0,
                   help="deviation phase, in [-2 pi, 2 pi]; default 0")
    lo, hi = FREQUENCY_RANGE_HZ
    p.add_argument("--frequency-hz", type=float, default=None,
                   help=f"flapping frequency f in [{lo:g}, {hi:g}] Hz (default: the preset's)")
    g = p.add_mutually_exclusive_group()
    rlo, rhi = FREQUENCY_RATIO_RANGE
    g.add_argument("--natural-frequency-hz", type=float, default=None,
                   help=f"first-mode natural frequency, {rlo:g} to {rhi:g} times f (the CVODES integrator's "
                        "reach); makes the wing elastic with its own mode shapes (hawkmoth-ch5: Table 5.1; other "
                        "presets and --wing: the FE modes of their definition, stiffness scaled)")
    g.add_argument("--rigid", action="store_true",
                   help="rigid wing (the default for every preset but hawkmoth-ch5 without "
                        "--natural-frequency-hz; --wing files are elastic unless --rigid)")
    zlo, zhi = DAMPING_RATIO_RANGE
    p.add_argument("--damping-ratio", type=float, default=None,
                   help=f"modal damping ratio zeta in [{zlo:g}, {zhi:g}] (default: the preset's, 0.01); "
                        "elastic wings only")
    mlo, mhi = MODES_RANGE
    p.add_argument("--modes", type=int, default=None,
                   help=f"FE modes of an elastic --wing or preset without modal data, in [{mlo}, {mhi}]; default 1")
    p.add_argument("--mesh-size-mm", type=float, default=None,
                   help="FE element size of those modes (mm); default min(span, max chord)/12")
    p.add_argument("--no-added-mass", action="store_true", help="leave out the added-mass loads")
    nlo, nhi = N_TIMES_RANGE
    p.add_argument("--n-times", type=int, default=1000, help=f"samples per wingbeat, in [{nlo}, {nhi}]; default 1000")
    p.add_argument("--json", action="store_true", help="print the summary as JSON")
    p.set_defaults(handler=run)


def _validate(args: argparse.Namespace) -> None:
    """Checks that need no preset: ranges of every numeric option (see the module notes)."""
    for name in ("roll_amplitude_deg", "pitch_amplitude_deg", "deviation_amplitude_deg"):
        check_range(_opt(name), getattr(args, name), -MAX_AMPLITUDE_DEG, MAX_AMPLITUDE_DEG)
    for name in ("pitch_phase_rad", "deviation_phase_rad"):
        v = getattr(args, name)
        if not (math.isfinite(v) and abs(v) <= MAX_PHASE_RAD):
            raise InputError(f"{_opt(name)} must lie in [-2 pi, 2 pi] (wrap the phase), got {v!r}")
    if args.frequency_hz is not None:
        check_range("--frequency-hz", args.frequency_hz, *FREQUENCY_RANGE_HZ)
    if args.natural_frequency_hz is not None and not (math.isfinite(args.natural_frequency_hz)
                                                      and args.natural_frequency_hz > 0):
        raise InputError(f"--natural-frequency-hz must be a finite number > 0, got {args.natural_frequency_hz!r}")
    if args.damping_ratio is not None:
        check_range("--damping-ratio", args.damping_ratio, *DAMPING_RATIO_RANGE)
    check_int_range("--n-times", args.n_times, *N_TIMES_RANGE)
    if args.modes is not None:
        check_int_range("--modes", args.modes, *MODES_RANGE)
    if args.mesh_size_mm is not None and not (math.isfinite(args.mesh_size_mm) and args.mesh_size_mm > 0):
        raise InputError(f"--mesh-size-mm must be a finite number > 0, got {args.mesh_size_mm!r}")
    if args.wing is not None and args.preset is not None:
        raise InputError("--wing and --preset are exclusive: give a wing definition file or a preset")


def _opt(name: str) -> str:
    return "--" + name.replace("_", "-")


def _check_ratio(fn_hz: float, f_hz: float, whose: str) -> None:
    lo, hi = FREQUENCY_RATIO_RANGE
    ratio = fn_hz / f_hz
    if not lo <= ratio <= hi:
        raise InputError(
            f"--natural-frequency-hz {fn_hz:g}{whose} is {ratio:.4g} times the flapping frequency {f_hz:g} Hz; "
            f"allowed {lo:g} to {hi:g} times (--natural-frequency-hz in [{lo * f_hz:g}, {hi * f_hz:g}] Hz "
            "at this --frequency-hz)")


def _wing(args: argparse.Namespace, insect, f_hz: float):
    """The wing the options ask for; refuses modal options a preset cannot honour."""
    wing = insect.wing
    if args.rigid:
        if args.damping_ratio is not None:
            raise InputError("--damping-ratio applies to an elastic wing; it cannot be used with --rigid")
        if args.modes is not None or args.mesh_size_mm is not None:
            raise InputError("--modes / --mesh-size-mm apply to an elastic wing; they cannot be used with --rigid")
        return wing.rigid()
    if args.natural_frequency_hz is not None and args.wing is None:
        _check_ratio(args.natural_frequency_hz, f_hz, "")
        if wing.modes is None:  # the preset's own FE modes (its definition file), never another insect's
            from flapopt.fem.wing_modes import check_mesh_size, preset_modal_data
            from flapopt.model.presets import preset_definition

            check_mesh_size(preset_definition(args.preset), _mesh(args), "--mesh-size-mm")

            modes = preset_modal_data(args.preset, n_modes=args.modes or 1,
                                      natural_frequency_hz=args.natural_frequency_hz,
                                      damping_ratio=args.damping_ratio, mesh_size=_mesh(args))
            for fn in modes.natural_frequency_hz[1:]:
                _check_ratio(float(fn), f_hz, f" (mode of preset {args.preset!r})")
            return wing.with_modes(modes)
        if args.modes is not None or args.mesh_size_mm is not None:
            raise InputError(f"--modes / --mesh-size-mm: preset {args.preset!r} has its own modal data "
                             f"({wing.modes.n_modes} mode(s), {wing.modes.source}); they are for FE modes")
        modes = wing.modes.with_natural_frequency(2 * math.pi * args.natural_frequency_hz)
        if args.damping_ratio is not None:
            modes = modes.with_damping_ratio(args.damping_ratio)
        return wing.with_modes(modes)
    if wing.modes is None:
        if args.damping_ratio is not None:
            raise InputError(f"--damping-ratio applies to an elastic wing; preset {args.preset!r} is rigid "
                             "(give --natural-frequency-hz for its own FE modes)")
        if args.mesh_size_mm is not None:
            raise InputError(f"--mesh-size-mm applies to FE modes; preset {args.preset!r} is rigid "
                             "(give --natural-frequency-hz for its own FE modes)")
        if args.modes is not None:
            raise InputError(f"--modes applies to an elastic wing; preset {args.preset!r} is rigid "
                             "(give --natural-frequency-hz for its own FE modes)")
        return wing
    if (args.modes is not None or args.mesh_size_mm is not None) and args.wing is None:
        raise InputError(f"--modes / --mesh-size-mm: preset {args.preset!r} has its own modal data "
                         f"({wing.modes.n_modes} mode(s), {wing.modes.source}); --modes is for FE modes")
    whose = f" (wing file {args.wing!r})" if args.wing is not None else f" (preset {args.preset!r})"
    for fn in wing.modes.natural_frequency_hz:
        _check_ratio(float(fn), f_hz, whose)
    if args.damping_ratio is not None and args.wing is None:
        wing = wing.with_modes(wing.modes.with_damping_ratio(args.damping_ratio))
    return wing


def _wing_file_insect(args: argparse.Namespace):
    """The Insect of ``--wing FILE``: its flier and its own FE modes (``wing_insect``)."""
    from flapopt.cli._script import load_wing_file
    from flapopt.fem.wing_modes import check_mesh_size, wing_insect

    defn = load_wing_file("--wing", args.wing)
    if args.natural_frequency_hz is not None:
        f = args.frequency_hz if args.frequency_hz is not None else defn.flier.frequency
        _check_ratio(args.natural_frequency_hz, f, "")
    if not args.rigid:
        check_mesh_size(defn, _mesh(args), "--mesh-size-mm")  # element count, before any meshing
    return _load(defn, lambda d: wing_insect(d, rigid=args.rigid, n_modes=args.modes or 1,
                                             natural_frequency_hz=args.natural_frequency_hz,
                                             damping_ratio=args.damping_ratio, mesh_size=_mesh(args)))


def _mesh(args):
    return None if args.mesh_size_mm is None else args.mesh_size_mm * 1e-3


def _load(path, fn):
    try:
        return fn(path)
    except InputError as exc:
        raise InputError(f"--wing {exc}") from None


def run(args: argparse.Namespace) -> int:
    _validate(args)
    from flapopt.analysis.wingbeat import evaluate_wingbeat
    from flapopt.model.kinematics import Kinematics
    from flapopt.model.presets import PRESETS, preset

    if args.wing is not None:
        insect = _wing_file_insect(args)
    else:
        args.preset = DEFAULT_PRESET if args.preset is None else args.preset
        if args.preset not in PRESETS:
            raise InputError(f"--preset must be one of {', '.join(PRESETS)}; got {args.preset!r}")
        insect = preset(args.preset)
    f = args.frequency_hz if args.frequency_hz is not None else insect.frequency
    wing = _wing(args, insect, f)
    kin = Kinematics.harmonic(
        roll_amplitude=math.radians(args.roll_amplitude_deg),
        pitch_amplitude=math.radians(args.pitch_amplitude_deg), pitch_phase=args.pitch_phase_rad,
        deviation_amplitude=math.radians(args.deviation_amplitude_deg),
        deviation_phase=args.deviation_phase_rad, frequency=f)
    try:
        wb = evaluate_wingbeat(wing, kin, insect.coefficients, body_mass=insect.body_mass,
                               n_times=args.n_times, added_mass=not args.no_added_mass)
    except InputError as exc:  # e.g. a parametric resonance: say which options change it
        raise InputError(f"--natural-frequency-hz / --damping-ratio: {exc}") from exc
    except RuntimeError as exc:  # CVODES gave up: allowed input, failed computation
        last = [ln for ln in str(exc).splitlines() if ln.strip()][-1:] or [type(exc).__name__]
        raise ComputeError(f"time integration of the elastic wing failed: {last[0].strip()}") from exc
    summary = {"preset": args.preset, "frequency_hz": f, "rigid": wing.is_rigid, **wb.summary}
    if args.wing is not None:
        summary.update(wing_file=str(args.wing), wing=insect.name)
    check_finite_result("the wingbeat summary", summary)
    if args.json:
        print(json.dumps(summary, indent=2, allow_nan=False))
    else:
        for k, v in summary.items():
            print(f"{k:32s} {v}")
    return 0
