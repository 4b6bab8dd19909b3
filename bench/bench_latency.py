"""
Benchmark: the controller's state-to-command latency in real time, against a raw echo node.

Two measurements side by side in one run, at each control rate (--rates, default 100 and
500 Hz), each over at least --steps control steps (default 10,000):
  graph   `pnac bringup --real-time` of the two-joint URDF task (config/two_joint_task.yaml
          with its control period set to 1 / rate; three node processes, no recorder): the
          simulator publishes each state on /pnac/step from its wall-clock timer, the
          controller answers on /pnac/command (tagged with the state's episode and step).
  echo    the ceiling: a ticker process publishing a JointState of the same size on a
          steady timer at the same rate and an echo process answering each with a
          Float64MultiArray of the same size, same QoS as /pnac/step and /pnac/command,
          through the same executor (pnac_ros.wire.rclpy_tools.make_executor), after
          half a second of warm-up states that are not counted (WARM_UP_SECONDS).
A probe node in this process receives both the states and the answers and takes its
receive time (time.monotonic_ns) of each; latency = receive time of the answer - receive
time of its state (the probe's own delivery delay is in both terms, the difference is the
answer's path). Reported: p50, p99 and max latency in ms, and the missed control periods:
states whose answer arrived after the next state did (in real time the simulator then
holds the previous command for one more period); of those, the ones after a late state
(the next state followed within half a period: the publisher's timer was late and caught
up, the answer itself was not slow); and the answers slower than one period, whatever the
states did. The learner never delays a command: the
controller answers states on its own; the learner's updates run in another process.
--thread-priority N (default 50; 0 = the normal scheduler) is what a robot's setup gives
the loop (parameters thread_priority / lock_memory, pnac_ros.nodes.realtime): SCHED_FIFO N
and locked memory for the graph's simulator and controller, and the same for the ticker,
the echo and the probe, so the ceiling is measured under the same scheduling; the learner
and bringup stay on the normal scheduler. Where the process may not (no CAP_SYS_NICE),
every side runs normally and the table says so.
The graph runs with authentication on (bringup's default: every state, command and answer
signed and verified); --compare-auth runs the graph four times, without authentication
(--no-auth), with, with and without (ABBA: the first graph run is slowed by its order).
Usage: python bench/bench_latency.py [--rates 100,500] [--steps 10000]
[--thread-priority N] [--compare-auth] [--json] (about 3 minutes on 2 cores with the
defaults).
"""

import argparse
import json
import math
import os
from pathlib import Path
import subprocess
import sys
import tempfile
import threading
import time

import numpy as np
import yaml

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
N_OBS = 7           # two-joint task: q (2), qdot (2), r (2), t / T
# The ticker's states of its first half second are a warm-up (index -1, not counted): the
# echo's first answers are slow while its process warms up (a first run had its first 13
# answers 19-138 ms late), which is the echo's startup, not its steady answer time.
WARM_UP_SECONDS = 0.5
ORDER_ABBA = ('graph_no_auth', 'graph', 'graph_2', 'graph_no_auth_2')
LABELS = {'graph_no_auth': 'noauth', 'graph_2': 'graph2', 'graph_no_auth_2': 'noauth2'}


def _role(role, rate, steps, seconds, priority):
    """Run the ticker (`steps` states, once echo and probe read it) or the echo process."""
    import rclpy
    from pnac_ros.nodes.realtime import apply_scheduling
    from pnac_ros.wire import qos
    from pnac_ros.wire.rclpy_tools import make_executor
    from rclpy.clock import Clock, ClockType
    from sensor_msgs.msg import JointState
    from std_msgs.msg import Float64MultiArray, MultiArrayDimension
    rclpy.init()
    node = rclpy.create_node(f'bench_{role}')
    apply_scheduling(priority, priority > 0)
    done = []
    if role == 'ticker':
        pub = node.create_publisher(JointState, 'bench/state', qos.STEP)
        msg = JointState(name=[f'v{i}' for i in range(7 + 2 + N_OBS)],
                         position=[0.0] * (7 + 2 + N_OBS))
        count, warm = [0], [int(round(WARM_UP_SECONDS * rate))]

        def tick():
            if count[0] == 0 and pub.get_subscription_count() < 2:
                return                                  # the echo and the probe first
            if warm[0] > 0:                             # warm-up states: index -1
                warm[0] -= 1
                msg.position[1] = -1.0
                pub.publish(msg)
                return
            count[0] += 1
            msg.position[1] = float(count[0])           # the state's index
            pub.publish(msg)
            if count[0] >= steps:
                done.append(True)
        node.create_timer(1.0 / rate, tick, clock=Clock(clock_type=ClockType.STEADY_TIME))
    else:
        pub = node.create_publisher(Float64MultiArray, 'bench/answer', qos.COMMAND)
        answer = Float64MultiArray(data=[0.0, 0.0])
        answer.layout.dim = [MultiArrayDimension(label='', size=2, stride=2)]

        def echo(state):
            answer.layout.dim[0].label = f'answer step={int(state.position[1])}'
            pub.publish(answer)
            if int(state.position[1]) >= steps:
                done.append(True)
        node.create_subscription(JointState, 'bench/state', echo, qos.STEP)
    executor = make_executor()
    executor.add_node(node)
    end = time.monotonic() + seconds
    while time.monotonic() < end and rclpy.ok() and not done:
        executor.spin_once(timeout_sec=0.1)
    executor.spin_once(timeout_sec=0.5)                 # the last answer on its way
    node.destroy_node()
    rclpy.try_shutdown()


class Probe:
    """Receive states and answers on a background executor; keep their receive times."""

    def __init__(self, state_topic, answer_topic, key_of_state, priority):
        import rclpy
        from pnac_ros.nodes.realtime import apply_scheduling
        from pnac_ros.wire import messages, qos
        from pnac_ros.wire.rclpy_tools import make_executor
        from rclpy.context import Context
        from sensor_msgs.msg import JointState
        from std_msgs.msg import Float64MultiArray
        self.context = Context()
        rclpy.init(context=self.context)
        self.node = rclpy.create_node('bench_probe', context=self.context)
        self.states, self.answers = {}, {}
        self._messages = messages

        def on_state(msg):
            self.states.setdefault(key_of_state(msg), time.monotonic_ns())

        def on_answer(msg):
            fields = messages.parse_tag(msg)[1]
            if 'step' in fields:
                self.answers.setdefault((fields.get('episode', 0), fields['step']),
                                        time.monotonic_ns())
        self.node.create_subscription(JointState, state_topic, on_state, qos.STEP)
        self.node.create_subscription(Float64MultiArray, answer_topic, on_answer, qos.COMMAND)
        from diagnostic_msgs.msg import DiagnosticArray
        from pnac_ros.wire.diagnostics import status_values
        self.reports = {}       # status name -> its latest values (the graph's nodes)

        def on_report(msg):
            for status in msg.status:
                self.reports[status.name] = status_values(status)
        self.node.create_subscription(DiagnosticArray, '/diagnostics', on_report,
                                      qos.DIAGNOSTICS)
        self.executor = make_executor(self.context)
        self.executor.add_node(self.node)
        self.stop = threading.Event()
        self.thread = threading.Thread(target=self._spin, daemon=True)
        self.thread.start()
        # Every thread of the probe, not the main one: it starts bringup (SCHED_FIFO is
        # inherited by a child process) and only waits.
        self.scheduling = apply_scheduling(priority, False,
                                           skip=(threading.main_thread().native_id,))

    def _spin(self):
        while not self.stop.is_set():
            self.executor.spin_once(timeout_sec=0.05)

    def close(self):
        """Stop spinning and return (states, answers): key -> receive time in ns."""
        import rclpy
        self.stop.set()
        self.thread.join(timeout=10)
        self.executor.shutdown()
        self.node.destroy_node()
        rclpy.try_shutdown(context=self.context)
        return self.states, self.answers


def summarise(states, answers, rate):
    """Return the latency statistics (ms) and the missed periods of one measurement."""
    states = {k: t for k, t in states.items() if k[1] >= 0}     # not the echo's warm-up
    keys = sorted(k for k in states if k in answers)
    lat = np.array([(answers[k] - states[k]) * 1e-6 for k in keys])
    order = sorted(states)
    nxt = {a: states[b] for a, b in zip(order, order[1:]) if a[0] == b[0]}
    missed = [k for k in keys if k in nxt and answers[k] > nxt[k]]
    unanswered = sum(1 for k in nxt if k not in answers)
    period_ns = 1e9 / rate
    return {'rate_hz': rate, 'states': len(states), 'answered': len(keys),
            'unanswered': unanswered, 'missed_periods': len(missed),
            # of those, the ones whose state came late: the next state followed it within
            # half a period (the publisher's timer caught up), not a slow answer
            'missed_after_a_late_state': sum(1 for k in missed
                                             if nxt[k] - states[k] < 0.5 * period_ns),
            'answers_slower_than_a_period': int((lat > 1e3 / rate).sum()),
            # where: (episode, step, the answer's latency ms, the next state's gap ms)
            'missed_at': [(k[0], k[1], round((answers[k] - states[k]) * 1e-6, 3),
                           round((nxt[k] - states[k]) * 1e-6, 3)) for k in missed[:20]],
            'p50_ms': float(np.percentile(lat, 50)) if len(lat) else math.nan,
            'p99_ms': float(np.percentile(lat, 99)) if len(lat) else math.nan,
            'max_ms': float(lat.max()) if len(lat) else math.nan}


def measure_echo(rate, steps, env, priority):
    """Run the ticker and echo processes for `steps` states; return the probe's statistics."""
    seconds = 2 * steps / rate + 60.0
    probe = Probe('bench/state', 'bench/answer', lambda m: (0, int(m.position[1])), priority)
    procs = [subprocess.Popen([sys.executable, __file__, '--role', role, '--rate', str(rate),
                               '--steps', str(steps), '--seconds', str(seconds),
                               '--thread-priority', str(priority)], env=env)
             for role in ('echo', 'ticker')]
    try:
        for p in procs:
            p.wait(timeout=seconds + 30)
    finally:
        for p in procs:
            if p.poll() is None:
                p.kill()
    scheduling = probe.scheduling.describe()
    states, answers = probe.close()
    return dict(summarise(states, answers, rate), scheduling=scheduling)


def measure_graph(rate, steps, env, work, priority, auth=True):
    """Run the bringup graph in real time at `rate`; return the probe's statistics."""
    task = yaml.safe_load((ROOT / 'config' / 'two_joint_task.yaml').read_text())
    task['task']['control_period'] = 1.0 / rate
    per_episode = round(task['task']['episode']['duration'] * rate)
    episodes = math.ceil(steps / per_episode)
    path = work / f'two_joint_{rate}.yaml'
    path.write_text(yaml.safe_dump(task))
    params = yaml.safe_load((ROOT / 'config' / 'joint.yaml').read_text())
    for node in ('simulator', 'controller'):
        params.setdefault(node, {}).setdefault('ros__parameters', {}).update(
            thread_priority=priority, lock_memory=priority > 0)
    params_path = work / f'params_{rate}.yaml'
    params_path.write_text(yaml.safe_dump(params))
    from pnac_ros.wire.messages import StepDecoder
    decoder = StepDecoder()

    def key(msg):
        rec = decoder.decode(msg)
        return (rec.episode, rec.step)
    probe = Probe('pnac/step', 'pnac/command', key, priority)
    scheduling = probe.scheduling.describe()
    cmd = [sys.executable, '-m', 'pnac_ros.cli', 'bringup', '--task-file', str(path),
           '--params', str(params_path), '--real-time', '--episodes', str(episodes),
           '--no-record', '--out', str(work / f'run_{rate}_{"auth" if auth else "open"}')] \
        + ([] if auth else ['--no-auth'])
    try:
        done = subprocess.run(cmd, env=env, capture_output=True, text=True,
                              timeout=steps / rate * 3 + 120)
    finally:
        states, answers = probe.close()
    if done.returncode != 0:
        raise RuntimeError(f'bringup failed ({done.returncode}):\n{done.stdout[-3000:]}')
    refused = [line for line in done.stdout.splitlines() if 'refused' in line]
    sim = probe.reports.get('pnac_ros/simulator', {})     # its last report (tick_schedule)
    return dict(summarise(states, answers, rate), scheduling=scheduling,
                refused=refused[:2],
                simulator_late_ticks=sim.get('late ticks (> half a period)'),
                simulator_latest_tick_ms=sim.get('latest tick (ms)'))


def main(argv=None):
    """Run the benchmark; print a table (or JSON)."""
    parser = argparse.ArgumentParser(description=__doc__.strip().splitlines()[0])
    parser.add_argument('--rates', default='100,500')
    parser.add_argument('--steps', type=int, default=10000)
    parser.add_argument('--thread-priority', type=int, default=50, metavar='N',
                        help='SCHED_FIFO priority of the loop on both sides (0: normal)')
    parser.add_argument('--json', action='store_true')
    parser.add_argument('--compare-auth', action='store_true',
                        help='also run the graph without authentication (--no-auth), in '
                             "this same run (the graph row is with it, bringup's default)")
    parser.add_argument('--role', choices=('ticker', 'echo'), help=argparse.SUPPRESS)
    parser.add_argument('--rate', type=float, help=argparse.SUPPRESS)
    parser.add_argument('--seconds', type=float, help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    if args.role:
        _role(args.role, args.rate, args.steps, args.seconds, args.thread_priority)
        return 0
    env = dict(os.environ, ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST', PYTHONUNBUFFERED='1')
    env.setdefault('ROS_DOMAIN_ID', '142')
    os.environ.update(ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST',
                      ROS_DOMAIN_ID=env['ROS_DOMAIN_ID'])
    results = []
    with tempfile.TemporaryDirectory(prefix='pnac-latency-') as work:
        for rate in (float(r) for r in args.rates.split(',')):
            echo = measure_echo(rate, args.steps, env, args.thread_priority)
            row = {'rate_hz': rate, 'echo': echo}
            # --compare-auth: without, with, with, without (ABBA), since the first graph
            # run after the echo is the slowest whatever it is (a run of 2026-12-24 with
            # the runs the other way round: p99 0.87 ms without, then 1.08 with; with
            # authentication first it had looked 2.8x dearer)
            for what in (ORDER_ABBA if args.compare_auth else ('graph',)):
                row[what] = measure_graph(rate, args.steps, env, Path(work),
                                          args.thread_priority, auth='no_auth' not in what)
            row['p99_ratio'] = row['graph']['p99_ms'] / echo['p99_ms']
            if args.compare_auth:
                row['auth_p99_ratios'] = [row['graph']['p99_ms'] / row['graph_no_auth']['p99_ms'],
                                          row['graph_2']['p99_ms']
                                          / row['graph_no_auth_2']['p99_ms']]
            results.append(row)
    if args.json:
        print(json.dumps(results, indent=2))
        return 0
    print(f'{"rate":>6} {"what":<6}{"states":>8}{"p50 ms":>9}{"p99 ms":>9}{"max ms":>9}'
          f'{"missed":>8}{"late st":>8}{"slow":>6}{"unanswered":>11}')
    for r in results:
        for what in ORDER_ABBA + ('echo',):
            if what not in r:
                continue
            s = r[what]
            label = LABELS.get(what, what)
            print(f'{r["rate_hz"]:>6.0f} {label:<6}{s["states"]:>8}{s["p50_ms"]:>9.3f}'
                  f'{s["p99_ms"]:>9.3f}{s["max_ms"]:>9.3f}{s["missed_periods"]:>8}'
                  f'{s["missed_after_a_late_state"]:>8}'
                  f'{s["answers_slower_than_a_period"]:>6}{s["unanswered"]:>11}')
        print(f'{"":>6} p99 graph / echo = {r["p99_ratio"]:.2f}; scheduling: '
              f'{r["graph"]["scheduling"]}; simulator: {r["graph"]["simulator_late_ticks"]} '
              f'late ticks, the latest {r["graph"]["simulator_latest_tick_ms"]} ms' + ''.join(
                  f'\n{"":>6} {line.strip()}' for line in r['graph']['refused']))
        if 'auth_p99_ratios' in r:
            print(f'{"":>6} p99 with / without authentication, in the order without-with '
                  'and with-without: ' + ', '.join(f'{x:.2f}' for x in r['auth_p99_ratios']))
        if r['graph']['missed_at']:
            print(f'{"":>6} graph missed at (episode, step, answer ms, next state ms): '
                  + ', '.join(str(m) for m in r['graph']['missed_at']))
    return 0


if __name__ == '__main__':
    sys.exit(main())
