"""`pnac joint-region TASK_FILE`: derive and simulation-check a joint task's safe region."""

import json
from pathlib import Path

__all__ = ['add_arguments', 'run_command']


def add_arguments(parser):
    """Add the command's options to an argparse parser."""
    from pnac_ros.config.command_line import positive_int
    parser.add_argument('task_file', help='the task file (a path or a name in config/)')
    parser.add_argument('--write', metavar='PATH', help='write the safe-region YAML at PATH')
    parser.add_argument('--force', action='store_true',
                        help='with --write: replace PATH if it exists')
    parser.add_argument('--points', type=positive_int, default=8,
                        help='random interior points simulated besides the corners (8)')
    parser.add_argument('--seeds', type=positive_int, default=3,
                        help='seeded episodes per point (3)')
    parser.add_argument('--json', action='store_true', help='print every figure as JSON')


def run_command(args):
    """Derive, check and print the region; write it with --write; 0 if no limit was hit."""
    from pnac_ros.config.command_line import CommandError
    from pnac_ros.config.regions import ConfigError
    if args.write and Path(args.write).exists() and not args.force:
        raise CommandError(f'{args.write} exists; add --force to replace it')
    from pnac_ros.sims.urdf_region import derive, yaml_text
    try:
        d = derive(args.task_file, points=args.points, seeds=args.seeds)
    except (ConfigError, ValueError) as exc:
        raise CommandError(str(exc)) from None
    command = f'pnac joint-region {args.task_file} --points {args.points} --seeds {args.seeds}'
    text = yaml_text(d, command + (f' --write {args.write}' if args.write else ''))
    print(json.dumps(d, indent=1, default=float) if args.json else text, end='')
    if args.write:
        Path(args.write).write_text(text)
        print(f'wrote {args.write}')
    return 0 if d['limit_ends'] == 0 and d['radius'] < 1.0 else 1
