"""
Profile: where a lock-step control step of the one-process graph goes (not a test).

Runs simulator, controller and learner on one executor (bench_ros.graph, uBot, pnac,
config/ubot.yaml) and times, with perf_counter around each call, every callback by node
and topic (its own time, publishes inside it excluded) and every publish by topic; what is
left of the wall time is the executor and the middleware (waiting, taking, deserialising,
dispatching). Printed per control step, in microseconds, with the calls per step, beside
the raw rclpy ping-pong of bench_ros (one process) measured in the same run.
Usage: python bench/profile_lockstep.py [--episodes N] [--clock-period SEC] [--json]
       [--compare cdr|auth|executor]  (on against off, alternating runs: the reader from
       bytes, the whole loop authenticated, or the EventsExecutor against the
       SingleThreadedExecutor)
"""

import argparse
from collections import defaultdict
import json
import os
from pathlib import Path
import sys
import time

sys.path.insert(0, str(Path(__file__).resolve().parent))
import bench_ros  # noqa: E402,I100 - the benchmark next to this file
from pnac_ros.nodes.runner import GraphNode  # noqa: E402
from rclpy.publisher import Publisher  # noqa: E402


class Timings:
    """Own time and calls of each callback and publish, nested publishes subtracted."""

    def __init__(self):
        self.own, self.calls, self.stack = defaultdict(float), defaultdict(int), []

    def timed(self, key, call, *args):
        """Call `call(*args)`, charging its time less its nested timed calls to `key`."""
        self.stack.append(0.0)
        start = time.perf_counter()
        try:
            return call(*args)
        finally:
            spent = time.perf_counter() - start
            nested = self.stack.pop()
            self.own[key] += spent - nested
            self.calls[key] += 1
            if self.stack:
                self.stack[-1] += spent


def install(timings):
    """Wrap GraphNode callbacks and Publisher.publish; return a function that undoes it."""
    guarded, publish = GraphNode._guarded, Publisher.publish

    def timed_guarded(self, callback, *args, where):
        return timings.timed(f'{self.get_name()}: {where}',
                             lambda *a: guarded(self, callback, *a, where=where), *args)

    def timed_publish(self, msg):
        return timings.timed(f'publish {self.topic_name}', publish, self, msg)

    GraphNode._guarded, Publisher.publish = timed_guarded, timed_publish

    def undo():
        GraphNode._guarded, Publisher.publish = guarded, publish
    return undo


def profile(episodes, clock_period, parameters=None):
    """Return {'steps', 'wall_us', 'rows': [(key, us per step, calls per step)]}."""
    timings = Timings()
    undo = install(timings)
    try:
        steps_per_s, _ = bench_ros.graph('ubot', episodes, 1, clock_period,
                                         parameters=parameters)
    finally:
        undo()
    # bench_ros.graph times from the first state to the last episode end: wall per step.
    wall_us = 1e6 / steps_per_s
    n = control_steps(timings)
    rows = sorted(((k, 1e6 * v / n, timings.calls[k] / n) for k, v in timings.own.items()),
                  key=lambda r: -r[1])
    return {'steps': n, 'wall_us': wall_us, 'rows': rows}


def control_steps(timings):
    """Return the control steps of the run: the simulator's command callbacks."""
    return max(c for k, c in timings.calls.items() if k.startswith('simulator: subscription')
               and 'command' in k)


def compare(episodes, what, repeats=3):
    """
    Return the wall time per step with `what` ('cdr', 'auth', 'executor') off and on.

    'cdr': the reader from serialized bytes (``fast_cdr``) against rclpy's deserialization;
    'auth': the whole loop signed and verified (``gains_key_file``) against no key;
    'executor': rclpy's EventsExecutor (on) against the SingleThreadedExecutor (off,
    PNAC_EXECUTOR=single). The runs alternate (on, off, off, on, ...) so that a drift of
    the machine hits both.
    """
    import statistics
    import tempfile
    from pnac_ros.wire.gains_auth import create_key_file
    with tempfile.TemporaryDirectory() as tmp:
        modes = {'cdr': ({'fast_cdr': True}, {'fast_cdr': False}),
                 'auth': ({'gains_key_file': str(create_key_file(Path(tmp) / 'k'))},
                          {'gains_key_file': ''}),
                 'executor': ({}, {})}[what]
        runs = {'on': [], 'off': []}
        before = os.environ.get('PNAC_EXECUTOR')
        try:
            for i in range(2 * repeats):
                name = ('on', 'off')[(i + i // 2) % 2]
                if what == 'executor':
                    os.environ['PNAC_EXECUTOR'] = 'events' if name == 'on' else 'single'
                sps, _ = bench_ros.graph('ubot', episodes, 1, None,
                                         parameters=modes[name == 'off'])
                runs[name].append(1e6 / sps)
        finally:
            if before is None:
                os.environ.pop('PNAC_EXECUTOR', None)
            else:
                os.environ['PNAC_EXECUTOR'] = before
    on, off = statistics.median(runs['on']), statistics.median(runs['off'])
    return {'what': what, 'us_per_step_on': runs['on'], 'us_per_step_off': runs['off'],
            'median_on': on, 'median_off': off, 'on_over_off': on / off}


def main():
    """Profile and print the table (or JSON)."""
    parser = argparse.ArgumentParser(description=__doc__.split('\n')[1])
    parser.add_argument('--episodes', type=int, default=3)
    parser.add_argument('--clock-period', type=float, default=None, metavar='SEC',
                        help="the simulator's clock_period (default: the parameter's)")
    parser.add_argument('--json', action='store_true')
    parser.add_argument('--compare', choices=('cdr', 'auth', 'executor'), default=None,
                        help='instead of the profile: the wall time per step with the '
                             'reader from bytes (cdr), authentication (auth) or the '
                             'EventsExecutor (executor, against the SingleThreadedExecutor) '
                             'on and off, alternating runs in this one process')
    args = parser.parse_args()
    os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    if args.compare:
        out = compare(args.episodes, args.compare)
        print(json.dumps(out) if args.json else
              f'{args.compare} on: {out["median_on"]:.1f} us/step, off: '
              f'{out["median_off"]:.1f} us/step (median of {len(out["us_per_step_on"])} '
              f'each); on / off = {out["on_over_off"]:.3f}')
        return 0
    ceiling = bench_ros.ping_pong(10000, 1)
    out = profile(args.episodes, args.clock_period)
    out['ping_pong_us'] = 1e6 / ceiling
    if args.json:
        print(json.dumps(out))
        return 0
    print(f'per control step of the one-process lock-step graph ({out["steps"]} steps): '
          f'{out["wall_us"]:.1f} us wall; raw ping-pong round trip {out["ping_pong_us"]:.1f} us')
    print(f'{"own time (publishes inside excluded)":<52} {"us/step":>8} {"calls/step":>10}')
    accounted = 0.0
    for key, us, calls in out['rows']:
        accounted += us
        print(f'{key:<52} {us:>8.1f} {calls:>10.2f}')
    print(f'{"executor + middleware (the rest of the wall time)":<52} '
          f'{out["wall_us"] - accounted:>8.1f}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
