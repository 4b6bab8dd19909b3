"""
Start the simulator, controller and learner, watch them, stop them: the core of bringup.

``run_graph(settings, printer)`` starts the nodes as separate processes (default) or in
this process on one executor (``single_process``), plus the monitor node 'bringup' (which
the simulator waits for, so that no step is missed). It returns (status, exit codes,
monitor, seconds): 'completed' when the simulator finished and the last gains were
published and applied, 'failed' when a node died or failed, 'interrupted' on SIGINT or
SIGTERM (forwarded to every node).
"""

import os
import signal
import time

from pnac_ros.nodes.monitor import MonitorNode
from pnac_ros.wire.gains_auth import GainsKey
from pnac_ros.wire.rclpy_tools import drain, make_executor, StopSignals
import rclpy
from rclpy.context import Context
from rclpy.parameter import Parameter
from rclpy.signals import SignalHandlerOptions

__all__ = ['ROLES', 'node_overrides', 'run_graph']

ROLES = ('recorder', 'controller', 'learner', 'simulator')    # start order: sim waits
STOP_LAST = 'recorder'      # stopped after the others, so that it records every message
RESPAWNABLE = ('learner', 'controller', 'recorder')    # --respawn N restarts these


def roles(s):
    """Return the roles of the run `s` in start order (the recorder only when recording)."""
    return tuple(r for r in ROLES if r != 'recorder' or s.get('bag'))


def node_overrides(s):
    """Return {role: {parameter: value}} for the run settings `s`."""
    common = {'task': s['task'], 'task_file': s.get('task_file') or '', 'seed': s['seed'],
              'trial': s['trial'], 'run_id': s.get('run_id') or ''}
    if s.get('start_timeout'):
        timeouts = {'start_timeout': s['start_timeout']}
    else:
        timeouts = {}
    waiting = ['controller', 'learner', 'bringup'] + (['recorder'] if s.get('bag') else [])
    return {
        'recorder': dict(common, algorithm=s['algorithm'], gate=s['gate'],
                         bag=str(s.get('bag') or ''), params_file=str(s['params_file']),
                         gains_key_file=s.get('gains_key') or ''),
        'controller': dict(common, gate=s['gate'], use_sim_time=True,
                           gains_key_file=s.get('gains_key') or '',
                           state_file=s.get('state_file') or ''),
        # sigma from the run's configuration (the controller reads the same file)
        'learner': dict(common, **timeouts, algorithm=s['algorithm'], use_sim_time=True,
                        **({'sigma': s['sigma']} if 'sigma' in s else {}),
                        gains_key_file=s.get('gains_key') or '',
                        checkpoint_file=str(s.get('checkpoint') or ''),
                        episodes=s['episodes_requested'],     # the plant budget (tests)
                        gains_readers=[n for n in waiting if n != 'learner']),
        'simulator': dict(common, **timeouts, episodes=s['episodes_requested'],
                          real_time=s['mode'] == 'real-time',
                          gains_key_file=s.get('gains_key') or '',
                          wait_for_nodes=waiting)}


def _monitor(ctx, s, printer):
    def episode(k, ret, fell, steps):
        printer.line('bringup', f'episode {k + 1}/{s["episodes_requested"]}: return '
                     f'{ret:.4f}, {steps} steps{", FELL" if fell else ""}')

    def error(name, message):
        printer.line('bringup', f'ERROR from {name}: {message}')
    key = GainsKey.from_file(s['gains_key']).bound(s.get('binding') or '') \
        if s.get('gains_key') else None
    return MonitorNode(s['region'], s['episodes_requested'], episode, error, key=key,
                       context=ctx)


def _finish(executor, monitor, episodes, seconds=5.0):
    end = time.monotonic() + seconds
    while not monitor.complete(episodes) and time.monotonic() < end:
        executor.spin_until_future_complete(monitor.done, timeout_sec=0.05)


def _multi(ctx, executor, monitor, s, printer, signals):
    from pnac_ros.graph.processes import NodeProcess
    overrides = node_overrides(s)
    procs, respawns = {}, 0

    def start(role):
        if role == 'recorder' and role in procs:    # a respawn: a new segment, run held
            overrides[role]['bag'] = _segment(s)
            monitor.hold(True)
            pending.append(overrides[role]['bag'])
        procs[role] = NodeProcess(role, s['params_file'], overrides[role], printer,
                                  env=s.get('env'))
        printer.line('bringup', f'started {role} (pid {procs[role].pid})')
    pending = []
    try:
        status = 'running'
        for role in roles(s):
            start(role)
            gate = (_RECORDING_GATES if s.get('bag') else _GATES).get(role)
            if gate and not _wait_gate(executor, monitor, procs[role], s, gate[0]):
                printer.line('bringup', gate[1])
                status = 'failed'
                break
        while status == 'running':
            executor.spin_until_future_complete(monitor.done, timeout_sec=0.1)
            if pending and _recorder_joined(monitor, pending[-1]):
                printer.line('bringup', f'recorder recording {pending.pop()}: hold released')
                monitor.hold(False)
            codes = {r: p.poll() for r, p in procs.items()}
            if signals.received:
                status = 'interrupted'
            elif any(c is not None and (c != 0 or r != 'simulator') for r, c in codes.items()):
                dead = [f'{r} (exit {c})' for r, c in codes.items() if c is not None]
                printer.line('bringup', f'node died: {", ".join(dead)}')
                if codes.get('learner') is not None:    # wall ns, and the newest gains
                    s.setdefault('learner_deaths', []).append(time.time_ns())   # heard
                    s.setdefault('learner_deaths_heard', []).append(monitor.last_seq)
                again = [r for r, c in codes.items() if c is not None and r in RESPAWNABLE]
                if len(again) == len(dead) and respawns + len(again) <= s.get('respawn', 0):
                    respawns += len(again)
                    for role in again:
                        start(role)
                    printer.line('bringup', f'respawned {", ".join(again)} ({respawns} of '
                                 f'{s["respawn"]} respawns used)')
                else:
                    status = 'failed'
            elif codes['simulator'] == 0:
                _finish(executor, monitor, s['episodes_requested'])
                status = 'completed'
    finally:
        codes = _stop(procs, last=STOP_LAST)
        _take_the_rest(executor, monitor)
    return status, codes


def _take_the_rest(executor, monitor, seconds=5.0, quiet=0.1, clock=time.monotonic):
    """
    Handle what the stopped nodes sent last (the gains and answers of their shutdown).

    Every writer is gone, so whatever reaches the monitor is queued already: handle
    callbacks until none is left (bounded), so that summary.json lists every message. The
    queue is empty when a spin_once waits its whole `quiet` timeout without a callback; a
    callback the monitor does not count (a matched event of a reader going away) is not
    the end (it was: a CI run's summary lacked the controller's last answer).
    """
    end = clock() + seconds
    while clock() < end:
        before, start = monitor.handled, clock()
        executor.spin_once(timeout_sec=quiet)
        if monitor.handled == before and clock() - start >= quiet:
            return


def _segment(s):
    """Return the next bag segment of the run (run.1.mcap, run.2.mcap, ...); keep the list."""
    from pathlib import Path
    first = Path(s['bag'])
    s.setdefault('bags', [str(first)])
    path = first.with_name(f'{first.stem}.{len(s["bags"])}{first.suffix}')
    s['bags'].append(str(path))
    return str(path)


def _recorder_joined(monitor, bag):
    """Return True once the recorder writing `bag` holds the latest gains and answer."""
    values = monitor.statuses.get('pnac_ros/recorder', {})
    return values.get('bag') == bag and {'/pnac/gains', '/pnac/applied_gains'} <= set(
        values.get('topics recorded', '').split())


def _subscribed(monitor):
    """Return True once the recorder subscribes to every topic it records by default."""
    from pnac_ros.config.params import PARAMETERS
    return all('recorder' in {i.node_name for i in monitor.get_subscriptions_info_by_topic(t)}
               for t in PARAMETERS['record_topics'].default)


def _monitor_has_startup(monitor):
    """Return True once this process's monitor has the controller's first latched messages."""
    return bool(monitor.applied) and monitor.published_region is not None


def _recorder_has_startup(monitor):
    """Return True once the monitor and the recorder have the controller's startup messages."""
    topics = monitor.statuses.get('pnac_ros/recorder', {}).get('topics recorded', '').split()
    return _monitor_has_startup(monitor) and {'/pnac/applied_gains',
                                              '/pnac/safe_region'} <= set(topics)


# After starting a role, before the next one: what the monitor (and the recorder) must have,
# so that neither misses a latched message that a later node's answer would replace.
_GATES = {
    'recorder': (_subscribed, 'the recorder did not subscribe to its topics'),
    'controller': (_monitor_has_startup, "bringup did not receive the controller's startup "
                   'messages (applied gains, safe region)'),
}
_RECORDING_GATES = dict(_GATES, controller=(_recorder_has_startup, (
    "bringup or the recorder did not receive the controller's startup messages")))


def _wait_gate(executor, monitor, proc, s, condition):
    """Spin until condition(monitor) holds; False on start_timeout or if `proc` exits."""
    from pnac_ros.config.params import PARAMETERS
    end = time.monotonic() + (s.get('start_timeout') or PARAMETERS['start_timeout'].default)
    while time.monotonic() < end and proc.poll() is None:
        if condition(monitor):
            return True
        executor.spin_once(timeout_sec=0.05)
    return False


def _stop(procs, last=None):
    """Stop every process (SIGINT to all at once, then wait), `last` after the others."""
    first = {r: p for r, p in procs.items() if r != last}
    for p in first.values():
        p.signal(signal.SIGINT)
    codes = {r: p.stop(interrupted=True) for r, p in first.items()}
    if last in procs:
        codes[last] = procs[last].stop()
    return codes


def _single(ctx, executor, monitor, s, printer, signals):
    from pnac_ros.nodes.controller import ControllerNode
    from pnac_ros.nodes.learner import LearnerNode
    from pnac_ros.nodes.recorder import RecorderNode
    from pnac_ros.nodes.simulator import SimulatorNode
    overrides = node_overrides(s)
    classes = {'controller': ControllerNode, 'learner': LearnerNode,
               'simulator': SimulatorNode, 'recorder': RecorderNode}
    nodes = {}
    try:
        for role in roles(s):
            nodes[role] = classes[role](context=ctx, parameter_overrides=[
                Parameter(k, value=v) for k, v in overrides[role].items()])
            executor.add_node(nodes[role])
        sim, status = nodes['simulator'], 'running'
        while status == 'running':
            executor.spin_until_future_complete(sim.done, timeout_sec=0.1)
            if signals.received:
                status = 'interrupted'
            elif any(n.exit_code for n in nodes.values()):
                status = 'failed'
            elif sim.exit_code == 0:
                _finish(executor, monitor, s['episodes_requested'])
                if 'recorder' in nodes:
                    drain(executor, RecorderNode.DRAIN_SECONDS, nodes['recorder'].drained)
                status = 'completed'
    finally:
        codes = {r: n.exit_code for r, n in nodes.items()}
        for node in nodes.values():
            executor.remove_node(node)
            node.destroy_node()
    return status, codes


def _foxglove(ctx, s, printer):
    """Return the Foxglove bridge of ``--foxglove PORT`` (or None)."""
    if not s.get('foxglove'):
        return None
    from pnac_ros.live.foxglove_bridge import FoxgloveBridge
    bridge = FoxgloveBridge(s['region'], s['foxglove'], context=ctx)
    printer.line('bringup', f'Foxglove WebSocket on ws://127.0.0.1:{bridge.port} '
                            '(layout: docs/foxglove/pnac_layout.json)')
    return bridge


def run_graph(s, printer):
    """Run the graph for the settings `s`; return (status, exit codes, monitor, seconds)."""
    if s['processes'] == 'single':
        os.environ.setdefault('RCUTILS_CONSOLE_OUTPUT_FORMAT',
                              '{name} | [{severity}] [{time}]: {message}')
        args = ['--ros-args', '--params-file', str(s['params_file'])]
    else:
        args = []
    ctx = Context()
    rclpy.init(args=args, context=ctx, signal_handler_options=SignalHandlerOptions.NO)
    executor = make_executor(ctx)
    monitor = _monitor(ctx, s, printer)
    executor.add_node(monitor)
    bridge = _foxglove(ctx, s, printer)
    if bridge is not None:
        executor.add_node(bridge)
    start = time.monotonic()
    try:
        with StopSignals() as signals:
            run = _single if s['processes'] == 'single' else _multi
            status, codes = run(ctx, executor, monitor, s, printer, signals)
            if status == 'interrupted':
                status_signal = signal.Signals(signals.received).name
                printer.line('bringup', f'{status_signal}: stopped every node')
                codes['bringup'] = 128 + signals.received
        return status, codes, monitor, time.monotonic() - start
    finally:
        executor.shutdown()
        monitor.destroy_node()
        if bridge is not None:
            bridge.destroy_node()
        rclpy.try_shutdown(context=ctx)
