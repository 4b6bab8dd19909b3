"""
Benchmark: lock-step steps/s through the ROS graph against a raw rclpy ping-pong (not a test).

Measured side by side in this run, on this machine, with rclpy's EventsExecutor:
  ceiling   round trips/s of a bare ping-pong of the same message types: a JointState the
            size of a /pnac/step record out, a one-element Float64MultiArray back; one
            process (both nodes on one executor) and two processes;
  graph     lock-step control steps/s of simulator + controller + learner (uBot, pnac,
            config/ubot.yaml), all in one process, and as three processes (the simulator
            here, controller and learner as `python -m pnac_ros.nodes.X`); timed from the
            first state to the simulator's last episode end (startup excluded);
  ratio     median graph / median ceiling over --repeat interleaved runs (target >= 0.5);
  RTF       real-time factor per task in lock-step, multi-process: sim time / wall time.
Method: no separate warm-up; discovery and startup are excluded instead (the ping-pong is
timed from its first send, 0.5 s after both ends matched, to its last answer; the graph
from the simulator's first state to its last episode end); --repeat interleaved runs
(ceiling, then graph, so that both see the same machine), medians reported.
Usage: python bench/bench_ros.py [--episodes N] [--round-trips N] [--repeat R]
       [--clock-period SEC] [--json]
"""

import argparse
import json
import os
from pathlib import Path
import signal
import statistics
import subprocess
import sys
import time

try:
    import pnac_ros
except ImportError:                 # a source checkout that is not installed
    sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
    import pnac_ros
from pnac_ros.nodes.realtime import apply_scheduling, reset_scheduling
from pnac_ros.nodes.runner import make_executor, spin_nodes
from pnac_ros.wire import messages, qos
import rclpy
from rclpy.context import Context
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.task import Future
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray

ROOT = Path(__file__).resolve().parents[1]
CONFIG = ROOT / 'config'
NAMES = messages.step_names(1, 6)       # the uBot's /pnac/step layout


class Ping(Node):
    """Send a step-sized JointState, wait for the answer, repeat `n` times."""

    def __init__(self, n, **kwargs):
        super().__init__('ping', **kwargs)
        self.n, self.count, self.done = n, 0, Future()
        self.encoder = messages.StepEncoder(NAMES)
        self.pub = self.create_publisher(JointState, 'bench/state', qos.STEP)
        self.sub = self.create_subscription(Float64MultiArray, 'bench/command', self.answer,
                                            qos.COMMAND)

    def send(self):
        """Publish one state."""
        self.pub.publish(self.encoder.encode(messages.time_msg(self.count), 0, self.count,
                                             0.0, (0, 0, 0, 1), [0.0], [0.0] * 6))

    def answer(self, msg):
        """Count a round trip; send the next state or finish."""
        self.count += 1
        if self.count >= self.n:
            self.done.set_result(True)
        else:
            self.send()


class Pong(Node):
    """Answer every state with a one-element Float64MultiArray."""

    def __init__(self, **kwargs):
        super().__init__('pong', **kwargs)
        self.msg = messages.array_message([0.0], 'command')
        self.pub = self.create_publisher(Float64MultiArray, 'bench/command', qos.COMMAND)
        self.create_subscription(JointState, 'bench/state', self.reply, qos.STEP)

    def reply(self, msg):
        """Answer one state."""
        self.pub.publish(messages.array_message([msg.position[1]], 'command', self.msg))


def _wait(executor, predicate, timeout=30.0):
    end = time.monotonic() + timeout
    while not predicate():
        if time.monotonic() > end:
            raise RuntimeError('timed out waiting for discovery')
        executor.spin_once(timeout_sec=0.05)


def _env():
    """Return the children's environment: they import the same pnac_ros as this script."""
    env = os.environ.copy()
    here = str(Path(pnac_ros.__file__).resolve().parents[1])
    env['PYTHONPATH'] = os.pathsep.join(p for p in (here, env.get('PYTHONPATH')) if p)
    return env


def _fifo(priority):
    """Put every thread of this process on SCHED_FIFO `priority` (0: the normal one)."""
    error = ('; '.join(apply_scheduling(priority, False).refused) if priority else
             reset_scheduling())
    if error:
        raise RuntimeError(f'--thread-priority {priority}: {error}')


def ping_pong(n, processes, priority=0):
    """Return round trips per second of the bare ping-pong."""
    ctx = Context()
    rclpy.init(context=ctx)
    executor, child = make_executor(ctx), None
    ping = Ping(n, context=ctx)
    executor.add_node(ping)
    pong = None
    if processes == 1:
        pong = Pong(context=ctx)
        executor.add_node(pong)
    else:
        child = subprocess.Popen([sys.executable, __file__, '--pong', '--thread-priority',
                                  str(priority)], env=_env())
    try:
        _fifo(priority)
        _wait(executor, lambda: ping.pub.get_subscription_count() > 0
              and ping.sub.get_publisher_count() > 0)
        time.sleep(0.5)
        start = time.perf_counter()
        ping.send()
        while not ping.done.done():
            executor.spin_until_future_complete(ping.done, timeout_sec=1.0)
        return ping.count / (time.perf_counter() - start)
    finally:
        _fifo(0)
        if child is not None:
            child.send_signal(signal.SIGINT)
            child.wait(10)
        executor.shutdown()
        for node in (ping, pong):
            if node is not None:
                node.destroy_node()
        rclpy.try_shutdown(context=ctx)


def graph(task, episodes, processes, clock_period=None, priority=0, parameters=None):
    """
    Return (steps/s, sim seconds / wall seconds) of the lock-step graph.

    `clock_period` None leaves the simulator's parameter at its default. `priority` > 0:
    the simulator (this process) and the controller on SCHED_FIFO, the learner not.
    `parameters`: values for every node (e.g. ``fast_cdr``, ``gains_key_file``).
    """
    from pnac_ros.graph.processes import ros_arguments
    from pnac_ros.nodes.simulator import SimulatorNode
    params = CONFIG / f'{task}.yaml'
    parameters = dict(parameters or {})
    ctx = Context()
    rclpy.init(args=ros_arguments(params, parameters), context=ctx)
    executor, nodes, children = make_executor(ctx), [], []
    common = {'task': task, 'use_sim_time': True}
    if processes == 1:
        from pnac_ros.nodes.controller import ControllerNode
        from pnac_ros.nodes.learner import LearnerNode
        nodes = [ControllerNode(context=ctx), LearnerNode(context=ctx)]
    else:
        for role in ('controller', 'learner'):
            extra = {'thread_priority': priority} if role == 'controller' else {}
            cmd = [sys.executable, '-m', f'pnac_ros.nodes.{role}'] + ros_arguments(
                params, dict(common, **extra, **parameters))
            children.append(subprocess.Popen(cmd, env=_env(),
                                             stdout=subprocess.DEVNULL))
    overrides = [Parameter('episodes', value=episodes), Parameter('task', value=task)]
    if clock_period is not None:
        overrides.append(Parameter('clock_period', value=clock_period))
    sim = SimulatorNode(context=ctx, parameter_overrides=overrides)
    nodes.append(sim)
    for node in nodes:
        executor.add_node(node)
    try:
        _fifo(priority)             # after the children started: the learner stays normal
        while sim.phase == 'starting':
            executor.spin_once(timeout_sec=0.05)
        start = time.perf_counter()
        spin_nodes(executor, [sim], context=ctx)
        wall = time.perf_counter() - start
        if sim.exit_code != 0:
            raise RuntimeError(f'simulator failed: {sim.message}')
        return sim.sim_steps / wall, sim.sim_steps * sim.dt_ns * 1e-9 / wall
    finally:
        _fifo(0)
        for child in children:
            child.send_signal(signal.SIGINT)
        for child in children:
            child.wait(10)
        executor.shutdown()
        for node in nodes:
            node.destroy_node()
        rclpy.try_shutdown(context=ctx)


def _pong_main(priority):
    rclpy.init()
    node = Pong()
    _fifo(priority)
    executor = make_executor()
    executor.add_node(node)
    try:
        spin_nodes(executor, [], until=lambda: False)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        node.destroy_node()
        rclpy.try_shutdown()


def main():
    """Measure and print the table (or JSON)."""
    parser = argparse.ArgumentParser(description=__doc__.split('\n')[1])
    parser.add_argument('--episodes', type=int, default=3, help='uBot episodes per run')
    parser.add_argument('--round-trips', type=int, default=10000)
    parser.add_argument('--repeat', type=int, default=3, help='runs per figure (median)')
    parser.add_argument('--clock-period', type=float, default=None, metavar='SEC',
                        help="the simulator's clock_period (default: the parameter's)")
    parser.add_argument('--thread-priority', type=int, default=0, metavar='N',
                        help='SCHED_FIFO N for both ends of the ping-pong and for the '
                        "graph's simulator and controller (the learner stays normal; in one "
                        'process everything); 0 = the normal scheduler (default)')
    parser.add_argument('--json', action='store_true')
    parser.add_argument('--pong', action='store_true', help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.pong:
        return _pong_main(args.thread_priority)
    os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    out = {}
    for processes, label in ((1, 'one process'), (3, 'multi-process')):
        ceilings, graphs, rtfs = [], [], []
        for _ in range(args.repeat):        # interleaved, so that both see the same load
            ceilings.append(ping_pong(args.round_trips, 1 if processes == 1 else 2,
                                      args.thread_priority))
            steps, rtf = graph('ubot', args.episodes, processes, args.clock_period,
                               args.thread_priority)
            graphs.append(steps)
            rtfs.append(rtf)
        ceiling, steps = statistics.median(ceilings), statistics.median(graphs)
        out[label] = {'ceiling_round_trips_per_s': ceiling, 'graph_steps_per_s': steps,
                      'ratio': steps / ceiling, 'real_time_factor': statistics.median(rtfs),
                      'ceilings': ceilings, 'graphs': graphs}
    out['real_time_factor_multi_process'] = {
        'ubot': out['multi-process']['real_time_factor'],
        'arm': graph('arm', 5 * args.episodes, 3, args.clock_period)[1]}
    if args.json:
        print(json.dumps(out))
        return 0
    print(f'{"":<14} {"ceiling rt/s":>13} {"graph steps/s":>14} {"ratio":>6} {"RTF":>6}')
    for label in ('one process', 'multi-process'):
        r = out[label]
        print(f'{label:<14} {r["ceiling_round_trips_per_s"]:>13.0f} '
              f'{r["graph_steps_per_s"]:>14.0f} {r["ratio"]:>6.2f} '
              f'{r["real_time_factor"]:>6.1f}')
    rtf = out['real_time_factor_multi_process']
    print(f'real-time factor (lock-step, multi-process): ubot {rtf["ubot"]:.1f}, '
          f'arm {rtf["arm"]:.1f}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
