"""
Benchmark: the controller's state-to-command latency in real time, against a raw echo node.

Measured side by side in one run, at each control rate (--rates, default 100 and 500 Hz),
over at least --steps control steps each (default 10,000):
  graph   `pnac bringup --real-time` of the two-joint URDF task (config/two_joint_task.yaml
          with its control period set to 1 / rate; three node processes, no recorder): the
          simulator publishes each state on /pnac/step from its wall-clock timer, the
          controller answers on /pnac/command (tagged with the state's episode and step).
  echo    the ceiling (bench/latency_echo.py): a ticker publishing a JointState of the same
          size on a steady timer and an echo answering each with a Float64MultiArray of the
          same size, same QoS and executor, after half a second of warm-up states that are
          not counted.
Interleaved: the steps are split into --blocks blocks per side (default 4; a graph block is
whole episodes, and the echo's block has as many states), run one side after the other
in the order echo, graph, then graph, echo, and so on (ABBA), and pooled.
The machine's own speed drifts over minutes (a virtual machine: one side's p99 moved by 5x
between runs of a few minutes), so whole-run measurements one after the other compared the
drift, not the sides; interleaved blocks share it. Reported per block as well: the p99
ratio, the missed periods and the CPU time the hypervisor stole meanwhile (/proc/stat).
A probe node in this process receives both the states and the answers and takes its
receive time (time.monotonic_ns) of each; latency = receive time of the answer - receive
time of its state (the probe's own delivery delay is in both terms, the difference is the
answer's path). Reported: p50, p99 and max latency in ms, and the missed control periods:
states whose answer arrived after the next state did (in real time the simulator then
holds the previous command for one more period); of those, the ones after a late state
(the next state followed within half a period: the publisher's timer was late and caught
up, the answer itself was not slow); and the answers slower than one period, whatever the
states did. The learner never delays a command: the controller answers states on its own;
the learner's updates run in another process.
Targets (issue 29, at 500 Hz): the graph's pooled p99 at most 1.5x the echo's and its
missed periods at most 2x the echo's.
--thread-priority N (default 50; 0 = the normal scheduler) is what a robot's setup gives
the loop (parameters thread_priority / lock_memory, pnac_ros.nodes.realtime): SCHED_FIFO N
and locked memory for the graph's simulator and controller, and the same for the ticker,
the echo and the probe, so the ceiling is measured under the same scheduling; the learner
and bringup stay on the normal scheduler. Where the process may not (no CAP_SYS_NICE),
every side runs normally and the table says so.
The graph runs with authentication on (bringup's default: every state, command and answer
signed and verified); --compare-auth adds a third side, the graph without authentication
(--no-auth), in the blocks' order echo, open, graph, then graph, open, echo.
Usage: python bench/bench_latency.py [--rates 100,500] [--steps 10000] [--blocks 4]
[--thread-priority N] [--compare-auth] [--json] (measured on 2 cores: --rates 500
--blocks 8 in 3.3-3.6 minutes, --rates 500 --compare-auth in 4.2; the 100 Hz blocks take
longer, about 25 s of states each).
"""

import argparse
import json
import math
import os
from pathlib import Path
import subprocess
import sys
import tempfile

import numpy as np
import yaml

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / 'bench'))
from latency_echo import Probe  # noqa: E402,I100 - the benchmark's other file

P99_TARGET = 1.5          # the graph's p99 / the echo's, at most (500 Hz)
MISSED_TARGET = 2.0       # the graph's missed periods / the echo's, at most (500 Hz)
LABELS = {'graph_no_auth': 'open'}


def summarise(states, answers, rate):
    """
    Return the latency statistics (ms) and the missed periods of one measurement.

    Keys are tuples ending in the state's index (-1: the echo's warm-up, left out); states
    whose keys agree in all but the last entry (a block, an episode) follow each other.
    """
    states = {k: t for k, t in states.items() if k[-1] >= 0}
    keys = sorted(k for k in states if k in answers)
    lat = np.array([(answers[k] - states[k]) * 1e-6 for k in keys])
    order = sorted(states)
    nxt = {a: states[b] for a, b in zip(order, order[1:]) if a[:-1] == b[:-1]}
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
            # where: (block, episode, step, the answer's latency ms, the next state's gap ms)
            'missed_at': [(*k, round((answers[k] - states[k]) * 1e-6, 3),
                           round((nxt[k] - states[k]) * 1e-6, 3)) for k in missed[:20]],
            'p50_ms': float(np.percentile(lat, 50)) if len(lat) else math.nan,
            'p99_ms': float(np.percentile(lat, 99)) if len(lat) else math.nan,
            'max_ms': float(lat.max()) if len(lat) else math.nan}


def measure_echo(rate, steps, env, priority):
    """Run the ticker and echo processes for `steps` states; return (states, answers, info)."""
    seconds = 2 * steps / rate + 60.0
    probe = Probe('bench/state', 'bench/answer', lambda m: (0, int(m.position[1])), priority)
    procs = [subprocess.Popen([sys.executable, str(ROOT / 'bench' / 'latency_echo.py'),
                               '--role', role, '--rate', str(rate), '--steps', str(steps),
                               '--seconds', str(seconds), '--thread-priority', str(priority)],
                              env=env)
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
    return states, answers, {'scheduling': scheduling}


def graph_task(rate, steps):
    """Return (the task file's contents at `rate`, its episodes, their states) for `steps`."""
    task = yaml.safe_load((ROOT / 'config' / 'two_joint_task.yaml').read_text())
    task['task']['control_period'] = 1.0 / rate
    per_episode = round(task['task']['episode']['duration'] * rate)
    episodes = math.ceil(steps / per_episode)
    return task, episodes, episodes * (per_episode + 1)       # states 0 .. T of each


def measure_graph(rate, steps, env, work, priority, auth=True, name='graph'):
    """Run the bringup graph in real time at `rate`; return (states, answers, info)."""
    task, episodes, _ = graph_task(rate, steps)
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
    out = Path(tempfile.mkdtemp(prefix=f'run_{rate:g}_{name}_', dir=work)) / 'run'
    cmd = [sys.executable, '-m', 'pnac_ros.cli', 'bringup', '--task-file', str(path),
           '--params', str(params_path), '--real-time', '--episodes', str(episodes),
           '--no-record', '--out', str(out)] + ([] if auth else ['--no-auth'])
    try:
        done = subprocess.run(cmd, env=env, capture_output=True, text=True,
                              timeout=steps / rate * 3 + 120)
    finally:
        states, answers = probe.close()
    if done.returncode != 0:
        raise RuntimeError(f'bringup failed ({done.returncode}):\n{done.stdout[-3000:]}')
    refused = [line for line in done.stdout.splitlines() if 'refused' in line]
    sim = probe.reports.get('pnac_ros/simulator', {})     # its last report (tick_schedule)
    return states, answers, {'scheduling': scheduling, 'refused': refused[:2],
                             'simulator_late_ticks': sim.get('late ticks (> half a period)'),
                             'simulator_latest_tick_ms': sim.get('latest tick (ms)')}


def steal_ms():
    """Return the machine's stolen CPU time so far in ms (/proc/stat), None where unknown."""
    try:
        fields = Path('/proc/stat').read_text().splitlines()[0].split()
        return int(fields[8]) * 1000.0 / os.sysconf('SC_CLK_TCK')
    except (OSError, IndexError, ValueError):
        return None


def block_orders(sides, blocks):
    """Return the sides' order in each block: as given, then reversed, and so on (ABBA)."""
    return [list(sides) if b % 2 == 0 else list(reversed(sides)) for b in range(blocks)]


def pool(parts, rate):
    """Pool one side's blocks [(states, answers, info)]: the statistics of all and of each."""
    states, answers = {}, {}
    for b, (s, a, _) in enumerate(parts):
        states.update({(b,) + k: t for k, t in s.items()})
        answers.update({(b,) + k: t for k, t in a.items()})
    out = summarise(states, answers, rate)
    each = [summarise(s, a, rate) for s, a, _ in parts]
    out['block_p99_ms'] = [block['p99_ms'] for block in each]
    out['block_missed'] = [block['missed_periods'] for block in each]
    infos = [info for _, _, info in parts]
    out['scheduling'] = infos[0]['scheduling']
    # the CPU time the hypervisor took from this machine during each block (where known)
    out['block_steal_ms'] = [info.get('steal_ms') for info in infos]
    if 'refused' in infos[0]:
        out['refused'] = [line for info in infos for line in info['refused']][:2]
        late = [info['simulator_late_ticks'] for info in infos]
        out['simulator_late_ticks'] = None if None in late else sum(int(x) for x in late)
        out['simulator_latest_tick_ms'] = [
            None if info['simulator_latest_tick_ms'] is None
            else round(float(info['simulator_latest_tick_ms']), 2) for info in infos]
    return out


def measure_rate(rate, steps, blocks, sides, env, work, priority):
    """Measure every side at `rate` in interleaved blocks; return the row of the rate."""
    # the echo ticks as many states as a graph block has (whole episodes), so the missed
    # periods of the two are counts over the same number of states
    want = math.ceil(steps / blocks)
    per_block = graph_task(rate, want)[2]
    parts = {side: [] for side in sides}
    for order in block_orders(sides, blocks):
        for side in order:
            before = steal_ms()
            if side == 'echo':
                part = measure_echo(rate, per_block, env, priority)
            else:
                part = measure_graph(rate, want, env, work, priority,
                                     auth=side == 'graph', name=side)
            after = steal_ms()
            part[2]['steal_ms'] = None if before is None else round(after - before)
            parts[side].append(part)
    row = {'rate_hz': rate, 'blocks': blocks}
    row.update({side: pool(parts[side], rate) for side in sides})
    echo, graph = row['echo'], row['graph']
    row['p99_ratio'] = graph['p99_ms'] / echo['p99_ms']
    row['missed_ratio'] = (graph['missed_periods'] + 1) / (echo['missed_periods'] + 1)
    row['block_p99_ratios'] = [g / e for g, e in zip(graph['block_p99_ms'],
                                                     echo['block_p99_ms'])]
    if 'graph_no_auth' in row:
        row['auth_p99_ratio'] = graph['p99_ms'] / row['graph_no_auth']['p99_ms']
    return row


def main(argv=None):
    """Run the benchmark; print a table (or JSON)."""
    parser = argparse.ArgumentParser(description=__doc__.strip().splitlines()[0])
    parser.add_argument('--rates', default='100,500')
    parser.add_argument('--steps', type=int, default=10000)
    parser.add_argument('--blocks', type=int, default=4,
                        help='interleaved blocks per side (ABBA), pooled')
    parser.add_argument('--thread-priority', type=int, default=50, metavar='N',
                        help='SCHED_FIFO priority of the loop on both sides (0: normal)')
    parser.add_argument('--json', action='store_true')
    parser.add_argument('--compare-auth', action='store_true',
                        help='also run the graph without authentication (--no-auth), in '
                             "this same run (the graph row is with it, bringup's default)")
    args = parser.parse_args(argv)
    if args.blocks < 1:
        parser.error(f'--blocks must be at least 1, not {args.blocks}')
    env = dict(os.environ, ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST', PYTHONUNBUFFERED='1')
    env.setdefault('ROS_DOMAIN_ID', '142')
    os.environ.update(ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST',
                      ROS_DOMAIN_ID=env['ROS_DOMAIN_ID'])
    sides = ('echo', 'graph_no_auth', 'graph') if args.compare_auth else ('echo', 'graph')
    with tempfile.TemporaryDirectory(prefix='pnac-latency-') as work:
        results = [measure_rate(float(r), args.steps, args.blocks, sides, env, Path(work),
                                args.thread_priority) for r in args.rates.split(',')]
    if args.json:
        print(json.dumps(results, indent=2))
        return 0
    print(_table(results))
    return 0


def _table(results):
    """Format the rows of every rate as text."""
    lines = [f'{"rate":>6} {"what":<6}{"states":>8}{"p50 ms":>9}{"p99 ms":>9}{"max ms":>9}'
             f'{"missed":>8}{"late st":>8}{"slow":>6}{"unanswered":>11}']
    for r in results:
        for what in ('graph_no_auth', 'graph', 'echo'):
            if what not in r:
                continue
            s = r[what]
            lines.append(f'{r["rate_hz"]:>6.0f} {LABELS.get(what, what):<6}{s["states"]:>8}'
                         f'{s["p50_ms"]:>9.3f}{s["p99_ms"]:>9.3f}{s["max_ms"]:>9.3f}'
                         f'{s["missed_periods"]:>8}{s["missed_after_a_late_state"]:>8}'
                         f'{s["answers_slower_than_a_period"]:>6}{s["unanswered"]:>11}')
        g = r['graph']
        lines.append(f'{"":>6} p99 graph / echo = {r["p99_ratio"]:.2f} (target <= '
                     f'{P99_TARGET}), missed (graph + 1) / (echo + 1) = '
                     f'{r["missed_ratio"]:.2f} (target <= {MISSED_TARGET}); per block '
                     'p99 graph / echo: ' + ', '.join(f'{x:.2f}' for x in r['block_p99_ratios']))
        for what in ('graph', 'echo'):
            lines.append(f'{"":>6} {what} per block: missed {r[what]["block_missed"]}, '
                         f'stolen CPU ms {r[what]["block_steal_ms"]}')
        lines.append(f'{"":>6} scheduling: {g["scheduling"]}; simulator: '
                     f'{g["simulator_late_ticks"]} late ticks, the latest per block '
                     f'{g["simulator_latest_tick_ms"]} ms' + ''.join(
                         f'\n{"":>6} {line.strip()}' for line in g['refused']))
        if 'auth_p99_ratio' in r:
            lines.append(f'{"":>6} p99 with / without authentication: '
                         f'{r["auth_p99_ratio"]:.2f}')
        if g['missed_at']:
            lines.append(f'{"":>6} graph missed at (block, episode, step, answer ms, next '
                         'state ms): ' + ', '.join(str(m) for m in g['missed_at']))
    return '\n'.join(lines)


if __name__ == '__main__':
    sys.exit(main())
