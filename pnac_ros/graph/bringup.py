"""
`pnac bringup` (also the `bringup` executable): run the ROS graph for one training trial.

Starts the simulator, controller and learner as separate processes (default; each one is
``python -m pnac_ros.nodes.<role> --ros-args --params-file FILE -p ...``) or in this
process on one executor (``--single-process``), prefixes every node's output with its
name, prints one progress line per episode, forwards SIGINT and SIGTERM, and writes
summary.json and the experiment runner's figures into the run folder (never overwriting);
the recorder node writes every topic into run.mcap there (--record FILE elsewhere,
--no-record for none), for `pnac audit`, `pnac replay` and `pnac relearn`. summary.json
holds the learner's deployed gains and every deployment test's certificate (read from its
checkpoint at the end: ``deployed_gains``, ``deployments``).
Exit status: 0 when every episode ran, 1 when a node died or failed, 130 / 143 when
interrupted. With --algorithm nac the controller's gate is turned off (``gate: false``,
said on the console and in summary.json) unless --gate on is given.
"""

from pathlib import Path
import sys

from pnac_ros.graph.summary import ARTEFACTS, BAG, CHECKPOINT, KEY, RUN, STATE

__all__ = ['add_arguments', 'main', 'run_command']


def add_arguments(parser):
    """Options of `pnac bringup`."""
    from pnac_ros.config.command_line import add_out_dir_arguments, positive_float, positive_int
    from pnac_ros.config.params import ALGORITHMS
    from pnac_ros.config.tasks import TASK_FILES, TASKS
    parser.add_argument('--task', choices=sorted(TASKS) + sorted(TASK_FILES), default='ubot')
    parser.add_argument('--task-file', default=None, metavar='FILE',
                        help='a joint task file (your robot; a path or a name in config/): '
                             'replaces --task; parameters default to config/joint.yaml')
    parser.add_argument('--algorithm', choices=ALGORITHMS, default=None,
                        help='pnac, nac, pnac-e or pnac-ps (parameter-space: fixed noise-free '
                        "gains per episode; default: the parameter file's)")
    parser.add_argument('--episodes', type=positive_int, default=None, metavar='N',
                        help="episodes (default: the parameter file's)")
    parser.add_argument('--seed', type=int, default=None, metavar='S',
                        help="seed (default: the parameter file's)")
    parser.add_argument('--trial', type=int, default=0, metavar='T',
                        help='trial index (selects the seeds, as in pnac experiment)')
    parser.add_argument('--params', default=None, metavar='FILE',
                        help='ROS parameter YAML (default config/TASK.yaml)')
    parser.add_argument('--real-time', action='store_true',
                        help='wall-clock control rate with zero-order hold (default: '
                             'deterministic lock-step)')
    parser.add_argument('--single-process', action='store_true',
                        help='run the three nodes in this process on one executor')
    parser.add_argument('--gate', choices=('auto', 'on', 'off'), default='auto',
                        help="the controller's safety gate (auto: off for nac, else on)")
    parser.add_argument('--start-timeout', type=positive_float, default=None, metavar='SEC',
                        help='seconds the nodes wait for each other at startup')
    parser.add_argument('--record', default=None, metavar='FILE.mcap',
                        help=f'record the run into this MCAP bag (default: {BAG} in the run '
                             'folder); an existing file is never replaced')
    parser.add_argument('--no-record', action='store_true', help='do not record a bag')
    parser.add_argument('--respawn', type=int, default=0, metavar='N',
                        help='restart a learner, controller or recorder that dies, up to N '
                             'times in all (the learner resumes from its checkpoint; a '
                             'recorder writes a new segment, run.1.mcap, ..., while the run '
                             'is held at the next episode boundary until it has joined)')
    parser.add_argument('--gains-key', default=None, metavar='FILE',
                        help=f'key file of the gains authentication (default: a new random '
                             f'key in {KEY} in the run folder, mode 0600)')
    parser.add_argument('--foxglove', type=positive_int, nargs='?', const=8765, default=None,
                        metavar='PORT', help='serve the run to Foxglove on a WebSocket '
                                             '(default port 8765; see pnac foxglove)')
    parser.add_argument('--no-auth', action='store_true',
                        help='gains authentication off: any publisher can set the gains')
    parser.add_argument('--no-plant', action='store_true',
                        help='a task file with tune: the controller already runs (a robot): '
                             'start no simulated plant')
    parser.add_argument('--real-time-factor', type=float, default=1.0, metavar='X',
                        help='a task file with tune: the simulated plant runs X times as fast '
                             'as the wall clock (0: as fast as it can)')
    add_out_dir_arguments(parser, 'runs/bringup', ARTEFACTS)


def _settings(args):
    from pnac_ros.config.command_line import CommandError
    from pnac_ros.config.run_config import load_region
    from pnac_ros.config.params import load_parameters
    from pnac_ros.config.regions import config_path, ConfigError
    from pnac_ros.config.run_binding import binding_of
    from pnac_ros.config.tasks import default_params
    import secrets
    try:
        task = 'file' if args.task_file else args.task
        params_file = config_path(args.params or default_params(args.task, args.task_file))
        p = load_parameters(params_file, overrides={
            'task': task, 'task_file': args.task_file, 'seed': args.seed,
            'algorithm': args.algorithm, 'episodes': args.episodes, 'trial': args.trial})
        spec, region, _ = load_region(p)
        run_id = secrets.token_hex(8)       # in every code of the run: config.run_binding
        binding = binding_of(dict(p, run_id=run_id), spec, region)
    except (ConfigError, ValueError) as exc:
        raise CommandError(str(exc)) from None
    if p['algorithm'] == 'pnac-ps' and args.real_time:
        raise CommandError(f'{params_file}: algorithm pnac-ps runs in lock-step only: in real '
                           "time an episode's first steps run the gains before, so its "
                           'return is not theirs (a ros2_control robot: ros2 run pnac_ros '
                           'param_tuner)')
    gate = {'on': True, 'off': False, 'auto': p['algorithm'] != 'nac'}[args.gate]
    return {'task': p['task'], 'task_file': p['task_file'], 'algorithm': p['algorithm'],
            'seed': p['seed'],
            'trial': p['trial'], 'episodes_requested': p['episodes'], 'gate': gate,
            'mode': 'real-time' if args.real_time else 'lock-step',
            'processes': 'single' if args.single_process else 'multi',
            'params_file': str(params_file), 'start_timeout': args.start_timeout,
            'foxglove': args.foxglove, 'sigma': p['sigma'],
            'run_id': run_id, 'binding': binding, 'region': region}


def _check_record(s, summary, printer):
    """Audit the run's bag against its summary (and key); print and return the verdict."""
    from pnac_ros.bags.audit import audit_bag
    from pnac_ros.bags.reader import BagError
    from pnac_ros.wire.gains_auth import GainsKey
    if not s['bag']:
        return None
    try:
        key = GainsKey.from_file(s['gains_key']) if s['gains_key'] else None   # bound: bag
        r = audit_bag(s.get('bags') or s['bag'], partial=True, key=key, summary=summary)
    except (BagError, ValueError, OSError) as exc:
        printer.line('bringup', f'RECORD CHECK FAILED: the bag cannot be audited: {exc}')
        return {'passed': False, 'problem': str(exc)}
    except Exception as exc:    # noqa: B902 - a bug in the check must not lose summary.json
        import traceback
        printer.line('bringup', 'RECORD CHECK FAILED: the audit raised '
                     f'{type(exc).__name__}: {exc}\n{traceback.format_exc()}')
        return {'passed': False, 'problem': f'the audit raised {type(exc).__name__}: {exc}'}
    rec, auth = r['record'], r['authentication']
    printer.line('bringup', f'record check: {"SAFE" if r["safe"] else "VIOLATION"}, '
                 f'{rec["held"]} of {rec["expected"]} gains messages in the bag'
                 + (f', {len(rec["missing"])} missing, {len(rec["extra"])} extra'
                    if not rec['complete'] else ', complete')
                 + (f', {auth["applied_not_from_learner"]} applied gains not from the learner'
                    if auth else ''))
    for row in (rec['missing'] + rec['extra'])[:5]:
        printer.line('bringup', f'  {"missing" if row in rec["missing"] else "extra"} '
                     f'{row["topic"]} {row["tag"]!r} {row["gains"]}')
    for row in rec['last_words']:
        printer.line('bringup', f'  in the bag only, sent by the learner as it was killed: '
                     f'{row["tag"]!r} (not counted against the record)')
    dep = r['deployment']
    printer.line('bringup', f'deployment check: {dep["messages"]} deployment messages, '
                 f'{dep["certificates"]} certificates, '
                 + ('all inside, certified' if dep['ok'] else 'FAILED'))
    return {k: r[k] for k in ('passed', 'safe', 'record', 'authentication', 'deployment',
                              'problem')}


def _gains_key(args, out):
    """Return the key file of the run ('' without authentication), checked or created."""
    from pnac_ros.config.command_line import CommandError
    from pnac_ros.wire.gains_auth import create_key_file, load_key
    if args.no_auth:
        return ''
    if args.gains_key:
        try:
            load_key(args.gains_key)
        except ValueError as exc:
            raise CommandError(f'--gains-key: {exc}') from None
        return str(Path(args.gains_key).resolve())
    return str(create_key_file(out / KEY).resolve())


def run_command(args):
    """Run the graph, print progress, write summary.json and the figures."""
    from pnac_ros.config.command_line import CommandError, open_out_dir
    from pnac_ros.graph.launch import run_graph
    from pnac_ros.graph.processes import Printer
    from pnac_ros.graph.summary import (add_deployment, build_summary, write_outputs,
                                        write_run_file)
    from pnac_ros.config.regions import ConfigError
    if args.task_file:
        from pnac_ros.config.task_file import load_task_file
        try:
            task = load_task_file(args.task_file)
        except ConfigError as exc:
            raise CommandError(str(exc)) from None
        if task.tune is not None:
            return _run_tune(args, task)
    s = _settings(args)
    if args.record and not args.no_record and Path(args.record).exists():
        raise CommandError(f'--record {args.record}: the file exists; not overwritten')
    out = open_out_dir(args)
    s['bag'] = None if args.no_record else str(args.record or out / BAG)
    s['checkpoint'], s['respawn'] = str(out / CHECKPOINT), max(args.respawn, 0)
    s['gains_key'] = _gains_key(args, out)
    s['state_file'] = str(out / STATE)
    write_run_file(out, s)
    printer = Printer()
    printer.line('bringup', f'{s["task"]}, {s["algorithm"]}, {s["episodes_requested"]} '
                 f'episodes, seed {s["seed"]}, trial {s["trial"]}, {s["mode"]}, '
                 f'{s["processes"]}-process, parameters {s["params_file"]}, run id '
                 f'{s["run_id"]} ({out / RUN})')
    printer.line('bringup', f'recording {s["bag"]}' if s['bag'] else 'not recording')
    printer.line('bringup', f'gains authentication on: key file {s["gains_key"]}'
                 if s['gains_key'] else 'WARNING: gains authentication OFF (--no-auth): any '
                 'publisher on /pnac/gains can set the gains')
    if not s['gate']:
        printer.line('bringup', 'WARNING: safety gate OFF (controller gate: false); gains '
                     'outside the safe region reach the plant')
    try:
        status, codes, monitor, seconds = run_graph(s, printer)
    except ConfigError as exc:
        raise CommandError(str(exc)) from None
    run = {k: v for k, v in s.items() if k != 'region'}
    run['out'] = str(out)
    summary = build_summary(monitor, run, status, codes, seconds)
    add_deployment(summary, s['checkpoint'], s['region'])
    summary['record_check'] = _check_record(s, summary, printer)
    written = write_outputs(out, summary, s['region'])
    printer.line('bringup', f'{status}: {summary["episodes"]} episodes, {summary["falls"]} '
                 f'falls, {summary["steps_per_second"]:.0f} steps/s, gate '
                 f'{"on" if s["gate"] else "OFF"}, published gains all inside: '
                 f'{summary["all_published_inside_region"]}, applied gains all inside: '
                 f'{summary["all_applied_inside_region"]}')
    bag = [b for b in s.get('bags') or [s['bag']] if b and Path(b).exists()]
    printer.line('bringup', f'wrote {", ".join([str(out / w) for w in written] + bag)}')
    if status == 'interrupted':
        return codes.get('bringup', 130)
    check = summary['record_check']
    return 0 if status == 'completed' and (check is None or check['passed']) else 1


def _run_tune(args, task):
    """Tune the controller the task file names (pnac_ros.graph.tune_graph)."""
    from pnac_ros.config.command_line import open_out_dir
    from pnac_ros.config.regions import config_path
    from pnac_ros.graph.processes import Printer
    from pnac_ros.graph.tune_graph import run_tune
    out = open_out_dir(args)
    params = config_path(args.params or 'joint.yaml')
    code, _ = run_tune(args, task, params, out, Printer())
    return code


def main(argv=None):
    """Entry point of the `bringup` executable (same options as `pnac bringup`)."""
    import argparse

    from pnac_ros.config.command_line import CommandError
    parser = argparse.ArgumentParser(prog='bringup', description=__doc__.strip().split(
        '\n')[0])
    add_arguments(parser)
    args = parser.parse_args(argv)
    try:
        return run_command(args)
    except CommandError as exc:
        print(f'bringup: error: {exc}', file=sys.stderr)
        return 1


if __name__ == '__main__':
    sys.exit(main())
