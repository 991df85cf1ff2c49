"""``flapopt wingbeat``: evaluate one wingbeat of a preset with harmonic kinematics."""

from __future__ import annotations

import argparse
import json
import math

from flapopt.errors import InputError, check_finite, check_positive


def register(sub) -> None:
    p = sub.add_parser("wingbeat", help="evaluate one wingbeat of a preset (forces, moments, power)",
                       description="Evaluate one steady wingbeat with harmonic kinematics "
                                   "n = n0 sin(2 pi f t + phi) (seed §4.2.1). Defaults are the seed's.")
    p.add_argument("--preset", default="hawkmoth-ch4",
                   help="hawkmoth-ch4, hawkmoth-ch5, bumblebee or fruitfly (default hawkmoth-ch4)")
    p.add_argument("--roll-amplitude-deg", type=float, default=60.0)
    p.add_argument("--pitch-amplitude-deg", type=float, default=45.0)
    p.add_argument("--pitch-phase-rad", type=float, default=0.5 * math.pi)
    p.add_argument("--deviation-amplitude-deg", type=float, default=0.0)
    p.add_argument("--deviation-phase-rad", type=float, default=0.0)
    p.add_argument("--frequency-hz", type=float, default=None, help="flapping frequency (default: the preset's)")
    g = p.add_mutually_exclusive_group()
    g.add_argument("--natural-frequency-hz", type=float, default=None,
                   help="first-mode natural frequency: makes the wing elastic")
    g.add_argument("--rigid", action="store_true", help="rigid wing (the default except for hawkmoth-ch5)")
    p.add_argument("--damping-ratio", type=float, default=0.01)
    p.add_argument("--no-added-mass", action="store_true")
    p.add_argument("--n-times", type=int, default=1000, help="samples per wingbeat (default 1000)")
    p.add_argument("--json", action="store_true", help="print the summary as JSON")
    p.set_defaults(handler=run)


def _validate(args: argparse.Namespace) -> None:
    for name in ("roll_amplitude_deg", "pitch_amplitude_deg", "pitch_phase_rad", "deviation_amplitude_deg",
                 "deviation_phase_rad", "damping_ratio"):
        check_finite("--" + name.replace("_", "-"), getattr(args, name), allow_symbolic=False)
    if args.frequency_hz is not None:
        check_positive("--frequency-hz", args.frequency_hz, allow_symbolic=False)
    if args.natural_frequency_hz is not None:
        check_positive("--natural-frequency-hz", args.natural_frequency_hz, allow_symbolic=False)
    check_positive("--damping-ratio", args.damping_ratio, allow_zero=True, allow_symbolic=False)
    if args.n_times < 16:
        raise InputError(f"--n-times must be >= 16, got {args.n_times}")


def run(args: argparse.Namespace) -> int:
    _validate(args)
    from flapopt.analysis.wingbeat import evaluate_wingbeat
    from flapopt.model.kinematics import Kinematics
    from flapopt.model.presets import PRESETS, hawkmoth_ch5_modes, preset

    if args.preset not in PRESETS:
        raise InputError(f"--preset must be one of {', '.join(PRESETS)}; got {args.preset!r}")
    insect = preset(args.preset)
    f = args.frequency_hz if args.frequency_hz is not None else insect.frequency
    kin = Kinematics.harmonic(
        roll_amplitude=math.radians(args.roll_amplitude_deg),
        pitch_amplitude=math.radians(args.pitch_amplitude_deg), pitch_phase=args.pitch_phase_rad,
        deviation_amplitude=math.radians(args.deviation_amplitude_deg),
        deviation_phase=args.deviation_phase_rad, frequency=f)
    wing = insect.wing
    if args.rigid:
        wing = wing.rigid()
    elif args.natural_frequency_hz is not None:
        if wing.modes is None:  # a preset without FE modes gets the Table 5.1 mode shape vector
            wing = wing.with_modes(hawkmoth_ch5_modes(args.natural_frequency_hz, args.damping_ratio))
        else:
            wing = wing.with_modes(wing.modes.with_natural_frequency(2 * math.pi * args.natural_frequency_hz)
                                   .with_damping_ratio(args.damping_ratio))
    elif wing.modes is not None:
        wing = wing.with_modes(wing.modes.with_damping_ratio(args.damping_ratio))
    wb = evaluate_wingbeat(wing, kin, insect.coefficients, body_mass=insect.body_mass,
                           n_times=args.n_times, added_mass=not args.no_added_mass)
    summary = {"preset": args.preset, "frequency_hz": f, "rigid": wing.is_rigid, **wb.summary}
    if args.json:
        print(json.dumps(summary, indent=2))
    else:
        for k, v in summary.items():
            print(f"{k:32s} {v}")
    return 0
