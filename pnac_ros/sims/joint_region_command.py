"""`pnac joint-region TASK_FILE`: derive and check a joint task's safe region on the arm."""

import json
from pathlib import Path

__all__ = ['add_arguments', 'run_command']


def add_arguments(parser):
    """Add the command's options to an argparse parser."""
    from pnac_ros.config.command_line import positive_int
    from pnac_ros.config.joint_region import DESIGN
    parser.add_argument('task_file', help='the task file (a path or a name in config/)')
    parser.add_argument('--write', metavar='PATH', help='write the safe-region YAML at PATH')
    parser.add_argument('--force', action='store_true',
                        help='with --write: replace PATH if it exists')
    parser.add_argument('--points', type=positive_int, default=8,
                        help='random interior points simulated besides the corners (8)')
    parser.add_argument('--seeds', type=positive_int, default=3,
                        help='seeded episodes per point (3)')
    parser.add_argument('--velocity-fraction', type=_fraction, default=1.0,
                        help='a joint fails above this fraction of its URDF velocity limit (1)')
    parser.add_argument('--saturation-share', type=_fraction, default=0.1,
                        help='a joint fails at its effort limit in more of the steps (0.1)')
    parser.add_argument('--speed-fraction', type=_fraction, default=DESIGN['speed_fraction'],
                        help="the step-velocity rows' v_d as a fraction of each joint's URDF "
                             f"velocity limit ({DESIGN['speed_fraction']:g}; larger: faster "
                             'gains, less margin for the coupled check)')
    parser.add_argument('--margin', type=_fraction, default=0.5,
                        help='the initial gains pass within this fraction of the bounds (0.5)')
    parser.add_argument('--rounds', type=int, default=4,
                        help='shrinking rounds before the command refuses (4)')
    parser.add_argument('--json', action='store_true', help='print every figure as JSON')


def _fraction(text):
    import argparse
    try:
        x = float(text)
    except ValueError:
        x = float('nan')
    if not 0 < x <= 1:
        raise argparse.ArgumentTypeError(f'expected a number in (0, 1], got {text!r}')
    return x


def run_command(args):
    """Derive, check and print the region; write it with --write; refuse an uncertified one."""
    from pnac_ros.config.command_line import CommandError
    from pnac_ros.config.regions import ConfigError
    if args.write and Path(args.write).exists() and not args.force:
        raise CommandError(f'{args.write} exists; add --force to replace it')
    if args.rounds < 0:
        raise CommandError(f'--rounds: expected >= 0, got {args.rounds}')
    from pnac_ros.config.joint_region import DESIGN, design_at_speed
    from pnac_ros.sims.region_report import yaml_text
    from pnac_ros.sims.urdf_region import derive
    try:
        d = derive(args.task_file, points=args.points, seeds=args.seeds,
                   design=design_at_speed(args.speed_fraction),
                   velocity_fraction=args.velocity_fraction,
                   saturation_share=args.saturation_share, margin=args.margin,
                   rounds=args.rounds)
    except (ConfigError, ValueError) as exc:
        raise CommandError(str(exc)) from None
    options = [f'--points {args.points}', f'--seeds {args.seeds}']
    for key, default in (('velocity_fraction', 1.0), ('saturation_share', 0.1),
                         ('speed_fraction', DESIGN['speed_fraction']), ('margin', 0.5),
                         ('rounds', 4)):
        if getattr(args, key) != default:
            options.append(f'--{key.replace("_", "-")} {getattr(args, key):g}')
    command = f'pnac joint-region {args.task_file} {" ".join(options)}'
    text = yaml_text(d, command + (f' --write {args.write}' if args.write else ''))
    print(json.dumps(d, indent=1, default=_plain) if args.json else text, end='')
    if args.write:
        Path(args.write).write_text(text)
        print(f'wrote {args.write}')
    return 0 if d['radius'] < 1.0 else 1


def _plain(x):
    import numpy as np
    return x.tolist() if isinstance(x, np.ndarray) else float(x)
