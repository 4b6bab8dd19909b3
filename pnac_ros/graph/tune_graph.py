"""
``pnac bringup --task-file F`` for a task file with ``tune:``: tune a running controller.

Started as processes: the recorder (unless --no-record; it records the target's
/parameter_events, the tuner's requests and read-backs, the episodes' trajectories,
/joint_states and the deployment messages), the plant (pnac_ros.nodes.plant, the simulated
joint_trajectory_controller, started at the region's initial gains) unless ``--no-plant``
says the controller already runs (a robot), and, once the recorder reads the tuner's
topics, the param_tuner. The run ends when the tuner does; SIGINT / SIGTERM go to the
tuner first (it sets the deployed gains back), then the others stop. The bag is audited
(pnac_ros.bags.audit: every gain vector the target held, replayed from its
/parameter_events, inside the region) and summary.json holds the tuner's record and the
audit.
"""

import json
from pathlib import Path
import signal
import time

from pnac_ros.graph.processes import NodeProcess
from pnac_ros.wire.rclpy_tools import StopSignals

__all__ = ['run_tune']

TUNE_RECORD = ('/clock', '/joint_states', '/diagnostics', '/parameter_events',
               '/pnac/param_requests', '/pnac/param_readback', '/pnac/deployment',
               '/pnac/deployment_certificate')


def _plant_gains(task, theta0):
    return {param: float(v) for param, v in zip(task.tune.parameters, theta0)}


def _wait_for_reader(topic, seconds, procs):
    """Wait (bounded) until a node subscribes to topic; False if a process died first."""
    import rclpy
    from rclpy.context import Context
    context = Context()
    rclpy.init(args=[], context=context)
    node = rclpy.create_node('bringup_tune', context=context)
    try:
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            if node.count_subscribers(topic) > 0:
                return True
            if any(p.poll() is not None for p in procs):
                return False
            time.sleep(0.05)
        return False
    finally:
        node.destroy_node()
        rclpy.try_shutdown(context=context)


def run_tune(args, task, params_file, out, printer):
    """Run the tuning graph; return (exit code, summary)."""
    from pnac_ros.bags.audit import audit_bag
    from pnac_ros.config.params import load_parameters
    from pnac_ros.config.run_config import load_region
    p = load_parameters(params_file, overrides={'task': 'file', 'task_file': task.source})
    _, region, theta0 = load_region(p)
    episodes = args.episodes or p['episodes']
    seed = p['seed'] if args.seed is None else args.seed
    bag = None if args.no_record else str(args.record or out / 'run.mcap')
    summary_file = out / 'tuner.json'
    common = {'task': 'file', 'task_file': task.source, 'seed': seed, 'trial': args.trial}
    procs, order = {}, []

    def start(role, overrides):
        procs[role] = NodeProcess(role, params_file, dict(common, **overrides), printer)
        order.append(role)
        printer.line('bringup', f'started {role} (pid {procs[role].pid})')

    printer.line('bringup', f'tuning {task.tune.node} ({", ".join(task.tune.parameters)}) '
                 f'through its parameters, {episodes} episodes, seed {seed}')
    code, status = 1, 'failed'
    with StopSignals() as signals:
        try:
            if bag:
                topics = list(TUNE_RECORD) + [task.tune.trajectory_topic] + (
                    [task.reward_topic] if task.reward_topic else [])
                start('recorder', {'bag': bag, 'params_file': str(params_file),
                                   'algorithm': 'pnac-ps', 'record_topics': topics})
                if not _wait_for_reader('/pnac/param_readback', 60, procs.values()):
                    raise RuntimeError('the recorder did not start')
            if not args.no_plant:
                start('plant', dict(_plant_gains(task, theta0),
                                    real_time_factor=args.real_time_factor))
            start('param_tuner', {'episodes': episodes, 'summary_file': str(summary_file),
                                  'wait_for_recorder': bool(bag)})
            tuner = procs['param_tuner']
            while tuner.poll() is None:
                if signals.received is not None:
                    tuner.signal(signals.received)
                    break
                if any(procs[r].poll() is not None for r in order if r != 'param_tuner'):
                    printer.line('bringup', 'a node stopped before the tuner: stopping')
                    tuner.signal(signal.SIGINT)
                    break
                time.sleep(0.1)
            code = tuner.stop(timeout=3 * task.tune.timeout + 10, interrupted=True)
            status = 'interrupted' if signals.received else (
                'completed' if code == 0 else 'failed')
        finally:
            for role in reversed(order):        # the recorder last: it records the restore
                procs[role].stop()
    record = json.loads(summary_file.read_text()) if summary_file.exists() else {}
    summary = dict(record, status=status, tuner_status=record.get('status', 'not started'),
                   tuner_exit_code=code, bag=bag)
    if bag and Path(bag).exists():
        summary['audit'] = audit_bag(bag)
        a = summary['audit']['parameters'] or {}
        printer.line('bringup', f'audit: {a.get("held_vectors_checked", 0)} gain vectors the '
                     f'target held, {len(a.get("outside", []))} outside the region, '
                     f'{len(a.get("unattributed", []))} changes not from the tuner')
    (out / 'summary.json').write_text(json.dumps(summary, indent=1, default=str))
    ok = status == 'completed' and (not bag or summary['audit']['passed'])
    return (0 if ok else 130 if status == 'interrupted' else 1), summary
