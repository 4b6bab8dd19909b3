"""
The `pnac` console script: one registry of subcommands, each living in its own module.

Command contract.  A subcommand is a ``Command(name, module, summary)`` in ``COMMANDS`` (or
added with ``register``).  Its module defines ``add_arguments(parser)`` and
``run_command(args) -> int`` and keeps its module-level imports light (import ROS, plotting
or simulators inside ``run_command``), because every command module is imported to build
the parser.  A module that fails to import disables only its own command, with a clear
message when that command is used.

Errors and output directories: pnac_ros.config.command_line (shared by every subcommand).
"""

import argparse
from dataclasses import dataclass
import importlib
import sys

from pnac_ros.config.command_line import (  # noqa: F401 - re-exported: the face of the commands
    add_out_dir_arguments, CommandError, open_out_dir, positive_float, positive_int,
    quiet_stdout, write_json_and_report, write_new_file)

__all__ = ['Command', 'COMMANDS', 'CommandError', 'add_out_dir_arguments', 'build_parser',
           'main', 'open_out_dir', 'positive_float', 'positive_int', 'quiet_stdout',
           'register', 'write_json_and_report', 'write_new_file']


@dataclass(frozen=True)
class Command:
    """A subcommand: its name, the module implementing it and a one-line summary."""

    name: str
    module: str
    summary: str


COMMANDS = [
    Command('toy', 'pnac_ros.toy.command',
            "the paper's Figure 1 problem: PSG, PNG and PNG-Euclid, table and figure"),
    Command('safe-region', 'pnac_ros.sims.ubot_region',
            'derive, certify and simulation-check the uBot safe region (prints the polytope)'),
    Command('joint-region', 'pnac_ros.sims.joint_region_command',
            "derive and simulation-check a joint task's per-joint PD region (task file)"),
    Command('experiment', 'pnac_ros.experiment.command',
            'train in-process (no ROS): many trials of pnac, nac, pnac-e; records and plots'),
    Command('bringup', 'pnac_ros.graph.bringup',
            'train through the ROS graph (simulator, controller, learner); summary and plots'),
    Command('audit', 'pnac_ros.bags.audit',
            'check every published and applied gain in a bag against the safe region'),
    Command('replay', 'pnac_ros.bags.replay',
            "republish a bag's messages with their timing, QoS and /clock"),
    Command('relearn', 'pnac_ros.bags.relearn',
            "re-run the learner on a bag's transitions; compare with its recorded gains"),
    Command('foxglove', 'pnac_ros.live.foxglove_command',
            'serve the running graph to Foxglove (WebSocket): gains, returns, margins'),
    Command('monitor', 'pnac_ros.live.command',
            'live view of the running graph: topics and rates, gains, margin, diagnostics'),
    Command('operator', 'pnac_ros.live.operator_command',
            'freeze, resume or roll back the running learner (signed with --key)'),
]


def register(command):
    """Add (or replace, by name) a subcommand in the registry."""
    COMMANDS[:] = [c for c in COMMANDS if c.name != command.name] + [command]


def _broken(reason):
    def run_command(args):
        raise CommandError(f'this command is unavailable here: {reason}')
    return run_command


def build_parser():
    """Build the argument parser, one subparser per registered command."""
    from pnac_ros import __version__
    parser = argparse.ArgumentParser(
        prog='pnac', description='Safe online gain tuning with Projected Natural '
                                 'Actor-Critic (PNAC).')
    parser.add_argument('--version', action='version', version=f'pnac {__version__}')
    subparsers = parser.add_subparsers(dest='command', metavar='COMMAND')
    for command in COMMANDS:
        sub = subparsers.add_parser(command.name, help=command.summary,
                                    description=command.summary)
        try:
            module = importlib.import_module(command.module)
            run, add = module.run_command, module.add_arguments
        except (ImportError, AttributeError) as exc:
            sub.set_defaults(run=_broken(f'{command.module}: {exc}'), unavailable=True)
            continue
        add(sub)
        sub.set_defaults(run=run)
    return parser


def main(argv=None):
    """Entry point of the `pnac` console script; returns the exit status."""
    parser = build_parser()
    try:
        args, extra = parser.parse_known_args(argv)
        if extra and not getattr(args, 'unavailable', False):
            parser.error(f'unrecognized arguments: {" ".join(extra)}')
    except SystemExit as exc:           # --help, --version or a usage error
        return exc.code if isinstance(exc.code, int) else 2
    if args.command is None:
        parser.print_help(sys.stderr)
        return 2
    try:
        return int(args.run(args) or 0)
    except CommandError as exc:
        message = str(exc)
    except OSError as exc:
        message = f'{exc.strerror or exc}' + (f': {exc.filename}' if exc.filename else '')
    except KeyboardInterrupt:
        print(f'pnac {args.command}: interrupted', file=sys.stderr)
        return 130
    print(f'pnac {args.command}: error: {message}', file=sys.stderr)
    return 1


if __name__ == '__main__':
    # Re-import under the package name so that commands and main share one CommandError.
    from pnac_ros import cli as _cli
    sys.exit(_cli.main())
